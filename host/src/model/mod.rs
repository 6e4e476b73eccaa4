//! The model stage: features in, head angles out, frame by frame.
//!
//! What the bundled models are today (chosen by `nod eval --nested` on leave-one-source-out,
//! [`crate::eval::nested`]): a linear readout of the blend front end ([`ridge`], [`train`]),
//! its pitch played ahead for files ([`advance`]), through the [`neck`] (speech gate, a share of
//! the readout per axis, a motion [`texture`] kept while talking, spring-damper). The paper's
//! 42-80-3 back-propagation network ([`mlp`], trained by scaled conjugate gradient, [`scg`]) is
//! the `nod-paper` model. Stages that lost the nested choice stay loadable for model files that
//! use them, not recommended: the tapped pitch readout ([`taps`]), the accents ([`accent`]) and
//! the texture of the pauses alone. Model files ([`file`], [`envelope`]) hold all of it.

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
