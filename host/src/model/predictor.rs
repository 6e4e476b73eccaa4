//! Either kind of model a command can be given: the network (`nod-model` files and the bundled
//! models) or a trajectory-HMM system (`nod-hmm` files, [`crate::hmm::file`]). The file's
//! `format` field says which; anything else is refused naming both.

use super::{Model, ModelError, envelope, file};
use crate::corpus::Angles;
use crate::features::{FEATURE_DIM, FeatureConfig};
use crate::hmm::file::{self as hmm_file, HmmModel};
use std::path::Path;

/// A loaded model of either kind.
// One per command or listener, never in a collection: its size costs nothing worth a box.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum Predictor {
    /// A network (frame by frame).
    Network(Model),
    /// A trajectory-HMM system (recognition over the input, then MLPG).
    Hmm(HmmModel),
}

impl Predictor {
    /// Reads and checks a model file of either kind.
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        Self::from_json(&envelope::read_text(path)?, path)
    }

    /// Parses and checks model JSON of either kind (`path` only names it in errors).
    pub fn from_json(text: &str, path: &Path) -> Result<Self, ModelError> {
        let value = serde_json::from_str::<serde_json::Value>(text).ok();
        let field = |k: &str| value.as_ref().and_then(|v| v.get(k)).cloned();
        let format = field("format").and_then(|f| f.as_str().map(String::from));
        match format.as_deref() {
            Some(hmm_file::FORMAT) => Ok(Self::Hmm(HmmModel::from_json(text, path)?)),
            Some(file::FORMAT) | None => Ok(Self::Network(Model::from_json(text, path)?)),
            Some(other) => Err(ModelError::Incompatible {
                path: path.to_path_buf(),
                found: format!(
                    "{other} version {}",
                    field("version").map_or("(none)".into(), |v| v.to_string())
                ),
                expected: format!(
                    "{} version {} or {} version {}",
                    file::FORMAT,
                    file::VERSION,
                    hmm_file::FORMAT,
                    hmm_file::VERSION
                ),
            }),
        }
    }

    /// The features it expects.
    pub fn features(&self) -> &FeatureConfig {
        match self {
            Self::Network(m) => &m.features,
            Self::Hmm(m) => &m.features,
        }
    }

    /// Head angles for each feature frame, as files get them: the network's output under the
    /// model stage's smoothing ([`Model::predict_smoothed`]), or the HMM system's MLPG
    /// trajectory (smooth by construction).
    pub fn predict_smoothed(&self, features: &[[f32; FEATURE_DIM]]) -> Vec<Angles> {
        match self {
            Self::Network(m) => m.predict_smoothed(features),
            Self::Hmm(m) => m.predict(features),
        }
    }

    /// What kind it is, for messages.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Network(_) => "network",
            Self::Hmm(_) => "trajectory-HMM",
        }
    }
}
