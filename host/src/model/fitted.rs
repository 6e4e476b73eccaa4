//! What fitting a model produces, shared by the network's training ([`super::train`]) and the
//! closed-form linear readout ([`super::ridge`]): the normalisation, the result, the errors.

use super::mlp::Mlp;
use ndarray::Array2;

/// z-normalisation of inputs and outputs.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Normalisation {
    /// Input means.
    pub input_mean: Vec<f32>,
    /// Input standard deviations (never below 1e-6).
    pub input_std: Vec<f32>,
    /// Output means, degrees (pitch, yaw, roll).
    pub output_mean: Vec<f32>,
    /// Output standard deviations, degrees.
    pub output_std: Vec<f32>,
}

impl Normalisation {
    pub(super) fn of(x: &Array2<f32>, t: &Array2<f32>) -> Self {
        let stats = |a: &Array2<f32>| -> (Vec<f32>, Vec<f32>) {
            a.columns()
                .into_iter()
                .map(|c| {
                    let n = c.len().max(1) as f64;
                    let m = c.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
                    let v = c.iter().map(|&v| (f64::from(v) - m).powi(2)).sum::<f64>() / n;
                    (m as f32, (v.sqrt() as f32).max(1e-6))
                })
                .unzip()
        };
        let (input_mean, input_std) = stats(x);
        let (output_mean, output_std) = stats(t);
        Self {
            input_mean,
            input_std,
            output_mean,
            output_std,
        }
    }

    pub(super) fn apply(a: &mut Array2<f32>, mean: &[f32], std: &[f32]) {
        for mut row in a.rows_mut() {
            for ((v, m), s) in row.iter_mut().zip(mean).zip(std) {
                *v = (*v - m) / s;
            }
        }
    }
}

/// What training produced.
#[derive(Debug, Clone)]
pub struct Trained {
    /// The network.
    pub net: Mlp,
    /// Its normalisation.
    pub normalisation: Normalisation,
    /// Epochs run.
    pub epochs_run: usize,
    /// The epoch whose weights were kept.
    pub best_epoch: usize,
    /// Clips used for fitting.
    pub fit_clips: Vec<String>,
    /// Clips held out for validation.
    pub validation_clips: Vec<String>,
}

/// Why training could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrainError {
    /// No valid frames to fit.
    #[error("no training frames: every clip is empty or its head track invalid")]
    NoFrames,
    /// Settings out of range.
    #[error("training setting `{key}` = {value} is outside {allowed}")]
    Setting {
        /// Name.
        key: &'static str,
        /// Value.
        value: f64,
        /// Allowed range.
        allowed: &'static str,
    },
    /// The loss became NaN or infinite.
    #[error("training diverged at epoch {epoch} (loss {loss})")]
    Diverged {
        /// Epoch.
        epoch: usize,
        /// The loss.
        loss: f64,
    },
}
