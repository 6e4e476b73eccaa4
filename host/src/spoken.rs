//! Where the stages meet for speech spoken as it arrives (`nod speak -`, Python's `Speaker`):
//! the stream's reader feeds the sound device and the live pipeline, and the head follows the
//! playback clock. The sound is held back before it plays so that the model can read the
//! voice ahead of what is heard.

use crate::audio::incoming::{Ending, Incoming, IncomingError};
use crate::audio::playback::{Playback, PlaybackError};
use crate::live::{LiveError, LiveTargets};
use crate::model::Predictor;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// The most a stream's sound may be held back, ms.
pub const MAX_LOOKAHEAD_MS: f64 = 5000.0;

/// How long the sound of a stream is held back, and how far ahead of it the model reads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hold {
    /// Sound gathered before it plays (and again after it runs short), seconds.
    pub hold_s: f64,
    /// How far ahead of the sound being heard the model reads, seconds: its features'.
    pub read_ahead_s: f64,
}

/// Why a stream could not be spoken.
#[derive(Debug, thiserror::Error)]
pub enum SpokenError {
    /// A lookahead outside 0..=[`MAX_LOOKAHEAD_MS`].
    #[error("the lookahead must be 0..={MAX_LOOKAHEAD_MS} ms, not {0}")]
    LookaheadRange(f64),
    /// Less lookahead than the model reads.
    #[error(
        "a lookahead of {asked_ms} ms: the model reads {need_ms:.0} ms of the voice ahead of each frame; hold the sound back at least that long"
    )]
    LookaheadShort {
        /// What was asked.
        asked_ms: f64,
        /// What the model needs.
        need_ms: f64,
    },
    /// The sound device.
    #[error(transparent)]
    Playback(#[from] PlaybackError),
    /// The stream.
    #[error(transparent)]
    Incoming(#[from] IncomingError),
    /// The live pipeline (a model that cannot run on a stream).
    #[error(transparent)]
    Live(#[from] LiveError),
}

/// The hold for `model` when `lookahead_ms` is asked for (None: what the model reads ahead).
pub fn hold_for(model: &Predictor, lookahead_ms: Option<f64>) -> Result<Hold, SpokenError> {
    let need_s = model.features().lookahead_frames() as f64
        / f64::from(crate::features::FRAME_RATE_HZ)
        + f64::from(crate::live::read_ahead_ms(model)) / 1000.0;
    let hold_s = match lookahead_ms {
        Some(ms) if !(0.0..=MAX_LOOKAHEAD_MS).contains(&ms) => {
            return Err(SpokenError::LookaheadRange(ms));
        }
        Some(ms) if ms / 1000.0 < need_s - 1e-9 => {
            return Err(SpokenError::LookaheadShort {
                asked_ms: ms,
                need_ms: need_s * 1000.0,
            });
        }
        Some(ms) => ms / 1000.0,
        None => need_s,
    };
    Ok(Hold {
        hold_s,
        read_ahead_s: need_s,
    })
}

/// A stream being spoken: its sound (whose clock the head follows), the targets the live
/// pipeline makes of it, and how it ended.
pub struct Spoken<'m> {
    /// The sound.
    pub playback: Playback,
    /// The head's targets.
    pub live: LiveTargets<'m>,
    /// Whether the stream ended early, after the run.
    pub ending: Ending,
}

/// Starts speaking `incoming` (its header read) with `model`, the sound on `device` (None:
/// the default output) held back by `hold`; returns once the device plays (silence until the
/// sound comes), so its start-up is not in the first word's latency.
pub fn start<'m>(
    incoming: Incoming,
    model: &'m Predictor,
    hold: Hold,
    device: Option<&str>,
) -> Result<Spoken<'m>, SpokenError> {
    let (playback, player) = Playback::start_stream(incoming.spec().rate_hz, device, hold.hold_s)?;
    let (source, ending) = incoming.start(player)?;
    let mut live = LiveTargets::held(source, model, false)?;
    live.read_ahead(hold.read_ahead_s);
    // A device that does not call back within a second is the playback clock's to handle.
    playback.wait_running(Duration::from_secs(1));
    Ok(Spoken {
        playback,
        live,
        ending,
    })
}

/// How often [`silence_on_stop`] looks at the stop flag: the sound ends within a callback of
/// this (a person interrupting the robot should not hear it go on).
const STOP_POLL: Duration = Duration::from_millis(2);

/// Silences `playback` as soon as `stop` is set (Ctrl-C, a `stop` command, Python's
/// `Speaker.stop`), watching until the returned flag is set.
pub fn silence_on_stop(playback: &Playback, stop: &Arc<AtomicBool>) -> Arc<AtomicBool> {
    let done = Arc::new(AtomicBool::new(false));
    let (silencer, stop, finished) = (playback.silencer(), Arc::clone(stop), Arc::clone(&done));
    std::thread::spawn(move || {
        while !finished.load(Ordering::Acquire) {
            if stop.load(Ordering::Acquire) {
                silencer.silence();
                return;
            }
            std::thread::sleep(STOP_POLL);
        }
    });
    done
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hold_is_at_least_what_the_model_reads_ahead() {
        let live = crate::model::Bundled::Live
            .model()
            .expect("bundled live model");
        let model = Predictor::Network(live);
        let need_ms = model.features().lookahead_frames() as f64 * 10.0;
        let h = hold_for(&model, None).expect("default");
        assert_eq!(h.hold_s * 1000.0, need_ms);
        assert_eq!(h.read_ahead_s, h.hold_s);
        let h = hold_for(&model, Some(need_ms + 200.0)).expect("more");
        assert!((h.hold_s * 1000.0 - need_ms - 200.0).abs() < 1e-9);
        assert_eq!(h.read_ahead_s * 1000.0, need_ms);
        assert!(matches!(
            hold_for(&model, Some(-1.0)),
            Err(SpokenError::LookaheadRange(_))
        ));
        assert!(matches!(
            hold_for(&model, Some(MAX_LOOKAHEAD_MS + 1.0)),
            Err(SpokenError::LookaheadRange(_))
        ));
        // The paper's network reads its deltas ahead: less than that is refused.
        let paper = Predictor::Network(crate::model::Bundled::Paper.model().expect("paper"));
        let need_ms = paper.features().lookahead_frames() as f64 * 10.0;
        assert!(need_ms > 0.0);
        assert_eq!(
            hold_for(&paper, None).expect("default").hold_s * 1000.0,
            need_ms
        );
        assert!(matches!(
            hold_for(&paper, Some(need_ms - 10.0)),
            Err(SpokenError::LookaheadShort { .. })
        ));
    }
}
