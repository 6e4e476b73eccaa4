//! Model files: versioned, self-describing JSON.
//!
//! A file holds its format name and version, the feature configuration the model expects, the
//! normalisation, the architecture, the weights (flat, with an FNV-1a checksum of their bytes so
//! an edited or damaged file is caught), what it was trained on (corpus, clips, command, seed)
//! and its evaluation figures. Loading checks all of it before a model is used.

use super::mlp::{Mlp, Shape};
use super::train::{Mode, Normalisation, TrainConfig, Trained};
use crate::corpus::Angles;
use crate::features::{FEATURE_DIM, FeatureConfig, FrontEnd};
use std::path::{Path, PathBuf};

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

/// The hidden layer's activation as the file names it: none for a linear readout.
fn hidden_activation(hidden: usize) -> &'static str {
    if hidden == 0 { "none" } else { "tanh" }
}

/// The `format` field of every nod model file.
pub const FORMAT: &str = "nod-model";
/// The version this build reads and writes.
pub const VERSION: u32 = 1;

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

#[derive(serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Architecture {
    inputs: usize,
    hidden: usize,
    outputs: usize,
    hidden_activation: String,
    output_activation: String,
}

#[derive(serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct FileV1 {
    format: String,
    version: u32,
    features: FeatureConfig,
    normalisation: Normalisation,
    architecture: Architecture,
    weights: Vec<f32>,
    weights_fnv1a64: String,
    training: Provenance,
    evaluation: Option<serde_json::Value>,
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
}

/// A model file that cannot be used, and why.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// Cannot read or write the file.
    #[error("model {path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// OS error.
        error: std::io::Error,
    },
    /// Not JSON, or truncated.
    #[error("model {path}: not a readable model file ({detail})")]
    Parse {
        /// The file.
        path: PathBuf,
        /// serde_json's message (line, column).
        detail: String,
    },
    /// Another format, or another version of this one.
    #[error("model {path}: format {found} is not {FORMAT} version {VERSION}")]
    Incompatible {
        /// The file.
        path: PathBuf,
        /// What the file says it is.
        found: String,
    },
    /// Fields disagree with each other (sizes, activations, checksum).
    #[error("model {path}: {detail}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
}

fn fnv1a64(weights: &[f32]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in weights.iter().flat_map(|w| w.to_le_bytes()) {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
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
        }
    }

    /// Predicted head angles (degrees, pitch/yaw/roll) for each feature frame.
    pub fn predict(&self, features: &[[f32; FEATURE_DIM]]) -> Vec<Angles> {
        let n = &self.normalisation;
        let x = ndarray::Array2::from_shape_fn((features.len(), FEATURE_DIM), |(r, c)| {
            (features[r][c] - n.input_mean[c]) / n.input_std[c]
        });
        let y = self.net.forward(x.view());
        y.rows()
            .into_iter()
            .map(|r| std::array::from_fn(|k| r[k] * n.output_std[k] + n.output_mean[k]))
            .collect()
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
    /// the servo limits would have to absorb it, lagging the motion. The prosody filter bank is
    /// smooth by construction and its lookahead already spent, so its output is left as is.
    pub fn predict_smoothed(&self, features: &[[f32; FEATURE_DIM]]) -> Vec<Angles> {
        match self.features.front_end {
            FrontEnd::Paper => moving_average(&self.predict(features), OUTPUT_SMOOTHING_FRAMES),
            FrontEnd::Prosody => self.predict(features),
        }
    }

    /// Writes the model atomically (a temporary file renamed into place).
    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        let io = |error| ModelError::Io {
            path: path.to_path_buf(),
            error,
        };
        let weights: Vec<f32> = self.net.params().iter().map(|&v| v as f32).collect();
        let shape = self.net.shape();
        let file = FileV1 {
            format: FORMAT.to_string(),
            version: VERSION,
            features: self.features.clone(),
            normalisation: self.normalisation.clone(),
            architecture: Architecture {
                inputs: shape.inputs,
                hidden: shape.hidden,
                outputs: shape.outputs,
                hidden_activation: hidden_activation(shape.hidden).into(),
                output_activation: "linear".into(),
            },
            weights_fnv1a64: fnv1a64(&weights),
            weights,
            training: self.training.clone(),
            evaluation: self.evaluation.clone(),
        };
        let text = serde_json::to_string_pretty(&file).map_err(|e| io(std::io::Error::other(e)))?;
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        let mut tmp = tempfile::NamedTempFile::new_in(dir).map_err(io)?;
        std::io::Write::write_all(&mut tmp, text.as_bytes()).map_err(io)?;
        tmp.persist(path).map_err(|e| io(e.error))?;
        Ok(())
    }

    /// Reads and checks a model file.
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        let text = std::fs::read_to_string(path).map_err(|error| ModelError::Io {
            path: path.to_path_buf(),
            error,
        })?;
        Self::from_json(&text, path)
    }

    /// Parses and checks model JSON (`path` only names it in errors).
    pub fn from_json(text: &str, path: &Path) -> Result<Self, ModelError> {
        let owned = || path.to_path_buf();
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| ModelError::Parse {
                path: owned(),
                detail: e.to_string(),
            })?;
        let format = value
            .get("format")
            .and_then(|v| v.as_str())
            .unwrap_or("(none)");
        let version = value.get("version").and_then(|v| v.as_u64());
        if format != FORMAT || version != Some(u64::from(VERSION)) {
            return Err(ModelError::Incompatible {
                path: owned(),
                found: format!(
                    "{format} version {}",
                    version.map_or("(none)".into(), |v| v.to_string())
                ),
            });
        }
        let file: FileV1 = serde_json::from_value(value).map_err(|e| ModelError::Parse {
            path: owned(),
            detail: e.to_string(),
        })?;
        let invalid = |detail: String| ModelError::Invalid {
            path: owned(),
            detail,
        };
        let a = &file.architecture;
        if a.inputs != FEATURE_DIM || a.outputs != 3 {
            return Err(invalid(format!(
                "architecture {}-{}-{} is not 42-H-3",
                a.inputs, a.hidden, a.outputs
            )));
        }
        if a.hidden_activation != hidden_activation(a.hidden) || a.output_activation != "linear" {
            return Err(invalid(format!(
                "activations {}/{} are not {}/linear",
                a.hidden_activation,
                a.output_activation,
                hidden_activation(a.hidden)
            )));
        }
        let shape = Shape {
            inputs: a.inputs,
            hidden: a.hidden,
            outputs: a.outputs,
        };
        if file.weights.len() != shape.params() {
            return Err(invalid(format!(
                "{} weights, a 42-{}-3 network has {}",
                file.weights.len(),
                a.hidden,
                shape.params()
            )));
        }
        if let Some(i) = file.weights.iter().position(|w| !w.is_finite()) {
            return Err(invalid(format!("weight {i} is {}", file.weights[i])));
        }
        if fnv1a64(&file.weights) != file.weights_fnv1a64 {
            return Err(invalid(
                "the weights do not match their checksum (damaged or edited)".into(),
            ));
        }
        let n = &file.normalisation;
        let sizes_ok = n.input_mean.len() == FEATURE_DIM
            && n.input_std.len() == FEATURE_DIM
            && n.output_mean.len() == 3
            && n.output_std.len() == 3;
        let all = n
            .input_mean
            .iter()
            .chain(&n.input_std)
            .chain(&n.output_mean)
            .chain(&n.output_std);
        if !sizes_ok
            || all.clone().any(|v| !v.is_finite())
            || n.input_std.iter().chain(&n.output_std).any(|s| *s <= 0.0)
        {
            return Err(invalid(
                "normalisation has wrong sizes, non-finite values or non-positive deviations"
                    .into(),
            ));
        }
        file.features
            .validate()
            .map_err(|e| invalid(format!("feature configuration: {e}")))?;
        let params: Vec<f64> = file.weights.iter().map(|&w| f64::from(w)).collect();
        let net = Mlp::from_params(shape, &params)
            .ok_or_else(|| invalid("weights do not fit the shape".into()))?;
        Ok(Self {
            features: file.features,
            normalisation: file.normalisation,
            net,
            training: file.training,
            evaluation: file.evaluation,
        })
    }
}
