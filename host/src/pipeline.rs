//! Where the stages meet for a whole file: speech → features → model → a trajectory, or a
//! trajectory CSV read as it is. `nod limits` and `nod speak` both take either.

use crate::audio::{AudioError, SpeechFile};
use crate::eval::metrics::speech_frames;
use crate::features::{FeatureError, extract};
use crate::model::{Bundled, ModelError, Predictor, load_or};
use crate::motion::Trajectory;
use crate::motion::file::{self, TrajectoryError};
use std::path::Path;

/// Why no trajectory could be had from an input.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// The speech file.
    #[error(transparent)]
    Audio(#[from] AudioError),
    /// Feature extraction.
    #[error(transparent)]
    Features(#[from] FeatureError),
    /// The model.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The trajectory file.
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
}

/// The head motion `model` predicts for 16 kHz speech, with speech activity per frame.
pub fn predict(model: &Predictor, samples: &[f32]) -> Result<Trajectory, FeatureError> {
    let frames = extract(samples, model.features())?;
    let features: Vec<_> = frames.iter().map(|f| f.features).collect();
    let energy: Vec<f32> = frames.iter().map(|f| f.log_energy).collect();
    Ok(Trajectory {
        time_s: frames.iter().map(|f| f.time_s()).collect(),
        angles: model.predict_smoothed(&features),
        speech: speech_frames(&energy),
    })
}

/// A trajectory from a `.wav` (predicted by the model at `model`, or the bundled default) or
/// from a trajectory CSV (any other name; a `--model` with it is refused, since it would do
/// nothing).
pub fn trajectory(path: &Path, model: Option<&Path>) -> Result<Trajectory, InputError> {
    let is_wav = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("wav"));
    if !is_wav {
        if let Some(m) = model {
            return Err(ModelError::Invalid {
                path: m.to_path_buf(),
                detail: format!(
                    "not used: {} is a trajectory, not speech (only a .wav is predicted)",
                    path.display()
                ),
            }
            .into());
        }
        return Ok(file::read_csv(path)?);
    }
    let model = load_or(model, Bundled::Default)?;
    let audio = SpeechFile::read_all(path)?;
    Ok(predict(&model, &audio)?)
}
