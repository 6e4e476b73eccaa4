//! The models built into the binary, and the one choice every command makes: the file the
//! user named, or a bundled model.

use super::{Model, ModelError, Predictor};
use std::path::Path;

/// The default model (prosody bank with 100 ms lookahead, linear readout), trained on
/// ../shared/corpus as the README says.
const DEFAULT_JSON: &str = include_str!("../../../assets/model/nod-default.json");

/// The live model (prosody bank without lookahead, linear readout) for `nod listen`.
const LIVE_JSON: &str = include_str!("../../../assets/model/nod-live.json");

/// The paper's 42-80-3 network on its own features, trained as the README says.
const PAPER_JSON: &str = include_str!("../../../assets/model/nod-paper.json");

/// Which bundled model a command falls back to when none is named.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Bundled {
    /// For files: `nod predict`, `limits`, `speak`, `eval`.
    Default,
    /// For live audio: `nod listen`.
    Live,
    /// The paper's network (`nod study make`'s `paper` method; elsewhere by its path).
    Paper,
}

impl Bundled {
    /// The bundled model itself.
    pub fn model(self) -> Result<Model, ModelError> {
        let (json, name) = match self {
            Self::Default => (DEFAULT_JSON, "(bundled default model)"),
            Self::Live => (LIVE_JSON, "(bundled live model)"),
            Self::Paper => (PAPER_JSON, "(bundled paper network)"),
        };
        Model::from_json(json, Path::new(name))
    }
}

/// The model at `path`, of either kind (an error if it cannot be used, never a silent
/// fallback), or the bundled network when no path was given.
pub fn load_or(path: Option<&Path>, fallback: Bundled) -> Result<Predictor, ModelError> {
    match path {
        Some(p) => Predictor::load(p),
        None => fallback.model().map(Predictor::Network),
    }
}
