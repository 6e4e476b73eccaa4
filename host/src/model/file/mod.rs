//! Model files: versioned, self-describing JSON.
//!
//! A file holds its format name and version, the feature configuration the model expects, the
//! normalisation, the architecture, the weights (flat), what it was trained on (corpus, clips,
//! command, seed) and its evaluation figures, and a CRC-64 of all of that, so an edited or
//! damaged file is caught whichever field was touched. Loading checks every field (shapes,
//! finiteness, ranges, with checked arithmetic) before a model is used.
//!
//! Here: the model in memory and its prediction; in `disk.rs`, the file's JSON form, writing
//! it and reading it back checked.

use super::accent::{self, AccentConfig};
use super::advance;
use super::mlp::Mlp;
use super::neck::{Neck, NeckConfig};
use super::taps::PitchTaps;
use super::texture::TextureConfig;
use super::train::{Mode, Normalisation, TrainConfig, Trained};
use crate::corpus::Angles;
use crate::features::{FEATURE_DIM, FeatureConfig, FrontEnd};

mod disk;

/// Frames of the centred moving average in [`Model::predict_smoothed`] (21 = ±100 ms).
pub const OUTPUT_SMOOTHING_FRAMES: usize = 21;

/// Centred moving average over `width` frames (edges use the frames available).
pub fn moving_average(x: &[Angles], width: usize) -> Vec<Angles> {
    if width <= 1 {
        return x.to_vec();
    }
    let (n, half) = (x.len(), width / 2);
    (0..n)
        .map(|i| {
            let w = &x[i.saturating_sub(half)..(i + half + 1).min(n)];
            std::array::from_fn(|k| w.iter().map(|a| a[k]).sum::<f32>() / w.len() as f32)
        })
        .collect()
}

/// The `format` field of every nod model file.
pub const FORMAT: &str = "nod-model";
/// The version this build reads and writes (2: the checksum covers the whole content).
pub const VERSION: u32 = 2;

/// Most hidden units a model file may declare (the paper's network has 80).
pub const MAX_HIDDEN_UNITS: usize = 4096;
/// Largest magnitude of a weight, an input mean or an input deviation in a model file.
pub const MAX_PARAMETER: f32 = 1e6;
/// Largest output mean or deviation, degrees: a head angle's whole range.
pub const MAX_OUTPUT_DEG: f32 = 180.0;
/// Smallest input deviation (training floors deviations at 1e-6).
pub const MIN_INPUT_STD: f32 = 1e-6;

/// Where a model came from.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Provenance {
    /// Corpus directory as given.
    pub corpus: String,
    /// Clips fitted on.
    pub fit_clips: Vec<String>,
    /// Clips used for early stopping.
    pub validation_clips: Vec<String>,
    /// The command line that trained it.
    pub command: String,
    /// Seed.
    pub seed: u64,
    /// Training mode.
    pub mode: Mode,
    /// Epochs run.
    pub epochs_run: usize,
    /// Epoch whose weights were kept.
    pub best_epoch: usize,
}

/// A trained model, ready to predict.
#[derive(Debug, Clone)]
pub struct Model {
    /// The features it expects.
    pub features: FeatureConfig,
    /// Input and output normalisation.
    pub normalisation: Normalisation,
    /// The network.
    pub net: Mlp,
    /// Provenance.
    pub training: Provenance,
    /// Evaluation figures recorded with it.
    pub evaluation: Option<serde_json::Value>,
    /// The neck its output goes through ([`super::neck`]; prosody front ends only).
    pub neck: Option<NeckConfig>,
    /// How far ahead of the voice its pitch is played, milliseconds ([`super::advance`]; files
    /// only: live audio refuses a model with one).
    pub pitch_advance_ms: u32,
    /// The pitch readout over feature taps that replaces the network's pitch
    /// ([`super::taps`]; files only).
    pub pitch_taps: Option<PitchTaps>,
    /// The beats it gives stressed syllables ([`super::accent`]; files only).
    pub accent: Option<AccentConfig>,
}

impl Model {
    /// Wraps a training result with its provenance.
    pub fn from_trained(
        t: Trained,
        features: &FeatureConfig,
        corpus: &str,
        command: &str,
        cfg: TrainConfig,
    ) -> Self {
        Self {
            features: features.clone(),
            normalisation: t.normalisation,
            net: t.net,
            training: Provenance {
                corpus: corpus.to_string(),
                fit_clips: t.fit_clips,
                validation_clips: t.validation_clips,
                command: command.to_string(),
                seed: cfg.seed,
                mode: cfg.mode,
                epochs_run: t.epochs_run,
                best_epoch: t.best_epoch,
            },
            evaluation: None,
            neck: None,
            pitch_advance_ms: 0,
            pitch_taps: None,
            accent: None,
        }
    }

    /// The model with its output going through `neck` (a prosody front end's speech activity
    /// drives the neck's gate, so a model on the paper's features cannot have one).
    pub fn with_neck(mut self, neck: Option<NeckConfig>) -> Self {
        self.neck = neck.filter(|_| self.features.front_end.has_bank());
        self
    }

    /// The model with `texture` in its neck's pauses ([`super::texture`]); a model without a
    /// neck stays as it is.
    pub fn with_texture(mut self, texture: Option<TextureConfig>) -> Self {
        if let Some(neck) = self.neck.as_mut() {
            neck.texture = texture;
        }
        self
    }

    /// The model with its pitch played `ms` ahead ([`super::advance`]), or why it cannot be.
    pub fn with_pitch_advance(mut self, ms: u32) -> Result<Self, String> {
        advance::check(ms)?;
        self.pitch_advance_ms = ms;
        Ok(self)
    }

    /// The model with its pitch read by `taps` ([`super::taps`]), or why it cannot be.
    pub fn with_pitch_taps(mut self, taps: Option<PitchTaps>) -> Result<Self, String> {
        if let Some(t) = &taps {
            t.check()?;
        }
        self.pitch_taps = taps;
        Ok(self)
    }

    /// The model with `accent`'s beats on stressed syllables ([`super::accent`]; a model on
    /// the paper's features cannot have them), or why it cannot be.
    pub fn with_accent(mut self, accent: Option<AccentConfig>) -> Result<Self, String> {
        if let Some(a) = &accent {
            a.check_on(self.features.front_end)?;
        }
        self.accent = accent;
        Ok(self)
    }

    /// Predicted head angles (degrees, pitch/yaw/roll) for each feature frame: the network's
    /// output, its pitch replaced by the tapped readout's if the model has one.
    pub fn predict(&self, features: &[[f32; FEATURE_DIM]]) -> Vec<Angles> {
        let n = &self.normalisation;
        let x = ndarray::Array2::from_shape_fn((features.len(), FEATURE_DIM), |(r, c)| {
            (features[r][c] - n.input_mean[c]) / n.input_std[c]
        });
        let y = self.net.forward(x.view());
        let mut out: Vec<Angles> = y
            .rows()
            .into_iter()
            .map(|r| std::array::from_fn(|k| r[k] * n.output_std[k] + n.output_mean[k]))
            .collect();
        if let Some(taps) = &self.pitch_taps {
            taps.apply(n, features, &mut out);
        }
        out
    }

    /// One frame's prediction without allocating: `hidden` is scratch of
    /// [`Model::hidden_units`] values (for live audio).
    pub fn predict_one(&self, features: &[f32; FEATURE_DIM], hidden: &mut [f32]) -> Angles {
        let n = &self.normalisation;
        let x: [f32; FEATURE_DIM] =
            std::array::from_fn(|c| (features[c] - n.input_mean[c]) / n.input_std[c]);
        let mut y = [0.0f32; 3];
        self.net.forward_one(&x, hidden, &mut y);
        std::array::from_fn(|k| y[k] * n.output_std[k] + n.output_mean[k])
    }

    /// Hidden units of the network.
    pub fn hidden_units(&self) -> usize {
        self.net.shape().hidden
    }

    /// The prediction under the model stage's output smoothing: for the paper's features, a
    /// centred moving average of [`OUTPUT_SMOOTHING_FRAMES`] (±100 ms of look-ahead). The
    /// frame-wise network jitters from frame to frame, far faster than a head moves; left in,
    /// the servo limits would have to absorb it, lagging the motion. The prosody filter bank's
    /// lookahead is already spent, so its output goes through the model's causal neck, if it
    /// has one.
    pub fn predict_smoothed(&self, features: &[[f32; FEATURE_DIM]]) -> Vec<Angles> {
        self.smooth(&self.predict(features), features, self.neck)
    }

    /// The output stage of [`Model::predict_smoothed`] on the network's output `raw`, with
    /// `neck` in place of the model's own (the pause texture's fit tries necks on one
    /// prediction), then the pitch advance and the accents.
    pub(crate) fn smooth(
        &self,
        raw: &[Angles],
        features: &[[f32; FEATURE_DIM]],
        neck: Option<NeckConfig>,
    ) -> Vec<Angles> {
        let mut out = match (self.features.front_end, neck) {
            (FrontEnd::Paper, _) => moving_average(raw, OUTPUT_SMOOTHING_FRAMES),
            (FrontEnd::Prosody | FrontEnd::Blend, Some(neck)) => {
                Neck::apply(neck, self.rest(), raw, features)
            }
            (FrontEnd::Prosody | FrontEnd::Blend, None) => raw.to_vec(),
        };
        advance::apply(&mut out, self.pitch_advance_ms);
        if let Some(a) = &self.accent {
            accent::apply(a, &mut out, features);
        }
        out
    }

    /// The pose the model rests at: its output mean, degrees.
    pub fn rest(&self) -> Angles {
        let m = &self.normalisation.output_mean;
        std::array::from_fn(|k| m[k])
    }
}
