//! The pitch advance: a file model plays its pitch ahead of the voice that drives it.
//!
//! The readout's inputs are averages over 80 ms to 1 s of the voice, and the neck is a low-pass,
//! so the predicted nod arrives after the stressed word; people nod around it, often just
//! before. Measured under leave-one-speaker-out (the former `advance_search`, since removed), the predicted
//! pitch correlates best with the real one when it is played 400–500 ms earlier; turns and
//! tilts do not gain from it (advancing every axis loses the sync gain), so only the pitch is
//! moved.
//!
//! A file's audio is all there before the head moves, so an advance costs a file no delay. Live
//! audio has no future to take it from: a live pipeline refuses a model that has one
//! ([`crate::live::check_model`]) rather than play it unadvanced.

use crate::corpus::Angles;

/// Milliseconds per model frame.
pub const FRAME_MS: u32 = 10;
/// The advance of `nod eval`'s `linear-advance` row (the advance alone), milliseconds:
/// chosen by the former `advance_search`, since removed, on half of the corpus's speakers (README "The pitch
/// advance").
pub const DEFAULT_MS: u32 = 500;
/// The largest advance a model file may hold, milliseconds.
pub const MAX_MS: u32 = 1000;

/// Why `ms` cannot be a model's pitch advance, if it cannot: a whole number of frames up to
/// [`MAX_MS`].
pub fn check(ms: u32) -> Result<(), String> {
    if ms > MAX_MS {
        return Err(format!("{ms} ms is more than {MAX_MS} ms"));
    }
    if !ms.is_multiple_of(FRAME_MS) {
        return Err(format!(
            "{ms} ms is not a whole number of {FRAME_MS} ms frames"
        ));
    }
    Ok(())
}

/// Plays the pitch of `motion` `ms` earlier, in place: frame t gets the pitch of frame t + the
/// advance, and the last frames hold the last pitch (the head does not return to rest before
/// the file ends). Yaw and roll are untouched. `ms` is a checked advance ([`check`]).
pub fn apply(motion: &mut [Angles], ms: u32) {
    let by = (ms / FRAME_MS) as usize;
    let n = motion.len();
    if by == 0 || n == 0 {
        return;
    }
    for t in 0..n {
        motion[t][0] = motion[(t + by).min(n - 1)][0];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pitch_alone_moves_ahead_and_the_end_holds() {
        let motion: Vec<Angles> = (0..10).map(|t| [t as f32, -(t as f32), 2.0]).collect();
        let mut ahead = motion.clone();
        apply(&mut ahead, 30);
        for t in 0..10 {
            assert_eq!(ahead[t][0], (t + 3).min(9) as f32, "frame {t}");
            assert_eq!(ahead[t][1..], motion[t][1..], "yaw and roll, frame {t}");
        }
        let mut same = motion.clone();
        apply(&mut same, 0);
        assert_eq!(same, motion);
        // More advance than frames: every frame holds the last pitch.
        let mut short = motion[..2].to_vec();
        apply(&mut short, 500);
        assert_eq!([short[0][0], short[1][0]], [1.0, 1.0]);
        apply(&mut [], 500);
    }

    #[test]
    fn only_whole_frames_up_to_a_second_are_accepted() {
        for ms in [0, 10, 500, MAX_MS] {
            assert_eq!(check(ms), Ok(()), "{ms}");
        }
        assert!(
            check(405)
                .expect_err("refused")
                .contains("whole number of 10 ms")
        );
        assert!(
            check(1010)
                .expect_err("refused")
                .contains("more than 1000 ms")
        );
    }
}
