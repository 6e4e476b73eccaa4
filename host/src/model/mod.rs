//! The model stage: the paper's 42-80-3 back-propagation network, its training (scaled
//! conjugate gradient), model files, and prediction.

pub mod accent;
pub mod advance;
pub mod bundled;
pub mod envelope;
pub mod file;
pub mod fitted;
pub mod mlp;
pub mod neck;
pub mod predictor;
pub mod ridge;
pub mod scg;
pub mod taps;
pub mod texture;
pub mod train;

pub use bundled::{Bundled, load_or};
pub use envelope::ModelError;
pub use file::Model;
pub use predictor::Predictor;
