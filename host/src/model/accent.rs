//! Accents: the head's beat on a stressed syllable.
//!
//! A readout of the voice's summaries moves the head with the phrase, but its turning points
//! fall anywhere: nothing in a low-pass readout marks the syllable the voice stresses. People's
//! head beats (the ends of nods and turns, where the head's speed has a minimum) come on
//! stressed syllables, the onsets EMAGE/BEAT score gestures against. So a model may mark the
//! voice's strongest energy rises and give each a beat:
//!
//! 1. **detection**: an accent is a frame where the prosody bank's energy rise averaged over
//!    80 ms ([`RISE_FEATURE`], ln energy per frame) is the largest within ±[`SPACING_FRAMES`],
//!    at least `threshold`, while the bank's 200 ms speech activity says the voice is on;
//! 2. **delay**: the beat lands `delay_ms` after the rise peaks (the rise's 80 ms average peaks
//!    before the syllable's onset as an onset detector marks it, and the stress is on the
//!    vowel that follows);
//! 3. **hold**: around each beat, within ±`hold_ms`, the motion is drawn towards its pose at
//!    the beat with the weight `w(u) = (1 + cos(π u / hold))/2`: its speed falls to zero at
//!    the beat and it catches up after, so it keeps its course and its amplitude;
//! 4. **nod** (optional): `nod_deg · w(u)` added to the pitch, a small nod whose turning point
//!    is the beat.
//!
//! The stage reads up to [`lookahead_ms`] ahead of a frame it changes (the ±400 ms that decide
//! an accent, and the hold that leads into its beat), so an accented model is for files: live
//! audio refuses it ([`crate::live::check_model`]).

use crate::corpus::Angles;
use crate::features::FEATURE_DIM;
use crate::features::prosody::{BLEND_STATICS, N_SIGNALS, TIME_CONSTANTS_FRAMES};

/// Feature index of the prosody bank's energy rise averaged over 8 frames (80 ms), on both
/// front ends that hold the bank.
pub const RISE_FEATURE: usize = 2 * N_SIGNALS + 3;
const _: () = assert!(
    TIME_CONSTANTS_FRAMES[2] == 8.0 && RISE_FEATURE >= BLEND_STATICS && RISE_FEATURE < FEATURE_DIM
);
/// Feature index of the bank's 200 ms speech activity (the neck's gate).
const SPEECH_FEATURE: usize = super::neck::GATE_FEATURE;

/// Frames either side within which an accent is the strongest rise (400 ms apart at least: the
/// syllable-to-phrase scale of head beats, not every syllable).
pub const SPACING_FRAMES: usize = 40;
/// The longest hold either side of an accent, milliseconds (half the spacing, so holds never
/// overlap).
pub const MAX_HOLD_MS: u32 = (SPACING_FRAMES as u32 / 2) * 10;
/// The largest nod, degrees.
pub const MAX_NOD_DEG: f32 = 10.0;
/// The longest delay of a beat after its rise, milliseconds.
pub const MAX_DELAY_MS: u32 = 100;

/// An accent stage's settings (stored in a model file).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AccentConfig {
    /// The least 80 ms energy rise that is an accent, ln energy per frame.
    pub threshold: f32,
    /// Half-width of the hold around an accent, milliseconds (whole frames, 10..=[`MAX_HOLD_MS`]).
    pub hold_ms: u32,
    /// The nod added to the pitch at an accent, degrees (0: the hold alone).
    pub nod_deg: f32,
    /// How long after the rise's peak the beat lands, milliseconds (whole frames,
    /// 0..=[`MAX_DELAY_MS`]).
    pub delay_ms: u32,
}

impl AccentConfig {
    /// The bundled file model's accents (`nod train --accents`): chosen by
    /// the former `beat_search`, since removed, on half of the corpus's speakers (README "Accents").
    pub const DEFAULT: Self = Self {
        threshold: 0.3,
        hold_ms: 160,
        nod_deg: 2.0,
        delay_ms: 80,
    };

    /// Why these settings cannot be used, if they cannot.
    pub fn check(&self) -> Result<(), String> {
        if !(self.threshold.is_finite() && self.threshold > 0.0 && self.threshold <= 10.0) {
            return Err(format!(
                "accent threshold {} is outside (0, 10] ln energy per frame",
                self.threshold
            ));
        }
        if !(10..=MAX_HOLD_MS).contains(&self.hold_ms) || !self.hold_ms.is_multiple_of(10) {
            return Err(format!(
                "accent hold {} ms is not a whole number of 10 ms frames in 10..={MAX_HOLD_MS}",
                self.hold_ms
            ));
        }
        if self.delay_ms > MAX_DELAY_MS || !self.delay_ms.is_multiple_of(10) {
            return Err(format!(
                "accent delay {} ms is not a whole number of 10 ms frames in 0..={MAX_DELAY_MS}",
                self.delay_ms
            ));
        }
        if !(self.nod_deg.is_finite() && self.nod_deg.abs() <= MAX_NOD_DEG) {
            return Err(format!(
                "accent nod {}° is outside ±{MAX_NOD_DEG}°",
                self.nod_deg
            ));
        }
        Ok(())
    }

    /// Why these settings cannot be a model's on `front_end`, if they cannot: out of range, or
    /// a front end without the bank's energy rises to mark accents by.
    pub fn check_on(&self, front_end: crate::features::FrontEnd) -> Result<(), String> {
        self.check()?;
        if !front_end.has_bank() {
            return Err(
                "accents need the prosody or blend front end (its energy rises mark them)".into(),
            );
        }
        Ok(())
    }

    fn hold_frames(&self) -> usize {
        (self.hold_ms / 10) as usize
    }
}

/// The accents of `features` (frame indices, ascending) with rises of at least `threshold`.
pub fn detect(features: &[[f32; FEATURE_DIM]], threshold: f32) -> Vec<usize> {
    let rise: Vec<f32> = features.iter().map(|f| f[RISE_FEATURE]).collect();
    let n = rise.len();
    (0..n)
        .filter(|&t| {
            let r = rise[t];
            let window = t.saturating_sub(SPACING_FRAMES)..(t + SPACING_FRAMES + 1).min(n);
            // Ties go to the earliest frame, so a plateau gives one accent.
            r >= threshold
                && features[t][SPEECH_FEATURE] > 0.5
                && window
                    .clone()
                    .all(|u| rise[u] < r || (rise[u] == r && u >= t))
        })
        .collect()
}

/// The hold's weight `u` frames from an accent, for a hold of `hold` frames.
fn weight(u: isize, hold: usize) -> f32 {
    let x = u as f32 / hold as f32;
    0.5 * (1.0 + (std::f32::consts::PI * x).cos())
}

/// Gives each accent of `features` its beat in `motion`, in place (see the module's help).
pub fn apply(cfg: &AccentConfig, motion: &mut [Angles], features: &[[f32; FEATURE_DIM]]) {
    let n = motion.len().min(features.len());
    let delay = (cfg.delay_ms / 10) as usize;
    let beats: Vec<usize> = (detect(&features[..n], cfg.threshold).iter())
        .map(|a| a + delay)
        .collect();
    apply_at(cfg, motion, &beats);
}

/// Gives `motion` a beat at each of `beats` (frames, ascending, at least twice the hold
/// apart), in place: `cfg`'s hold and nod, its threshold and delay unused.
pub fn apply_at(cfg: &AccentConfig, motion: &mut [Angles], beats: &[usize]) {
    let n = motion.len();
    let hold = cfg.hold_frames();
    for &a in beats.iter().filter(|&&a| a < n) {
        let at = motion[a];
        let start = a.saturating_sub(hold);
        let window = &mut motion[start..(a + hold + 1).min(n)];
        for (t, pose) in (start..).zip(window) {
            let w = weight(t as isize - a as isize, hold);
            for (v, goal) in pose.iter_mut().zip(at) {
                *v += w * (goal - *v);
            }
            pose[0] += cfg.nod_deg * w;
        }
    }
}

/// How far ahead of a frame the accent stage reads to change it, milliseconds: the spacing
/// window that decides an accent, and the hold that leads into its beat.
pub fn lookahead_ms(cfg: &AccentConfig) -> u32 {
    SPACING_FRAMES as u32 * 10 + cfg.hold_ms
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Frames of speech whose 80 ms rise is `rise[t]`.
    fn features(rise: &[f32]) -> Vec<[f32; FEATURE_DIM]> {
        rise.iter()
            .map(|&r| {
                let mut f = [0.0; FEATURE_DIM];
                f[RISE_FEATURE] = r;
                f[SPEECH_FEATURE] = 1.0;
                f
            })
            .collect()
    }

    #[test]
    fn an_accent_is_the_strongest_rise_around_it_in_speech() {
        let mut rise = vec![0.1f32; 300];
        rise[50] = 0.5;
        rise[70] = 0.4; // within 40 frames of a stronger one
        rise[120] = 0.35;
        rise[200] = 0.25; // below the threshold
        rise[260] = 0.6;
        rise[261] = 0.6; // a plateau counts once
        let mut f = features(&rise);
        assert_eq!(detect(&f, 0.3), vec![50, 120, 260]);
        f[120][SPEECH_FEATURE] = 0.0;
        assert_eq!(detect(&f, 0.3), vec![50, 260], "no accent out of speech");
        assert!(detect(&features(&[0.1; 300]), 0.3).is_empty());
    }

    #[test]
    fn the_beat_stops_the_motion_at_its_frame_and_keeps_its_course() {
        let cfg = AccentConfig {
            threshold: 0.3,
            hold_ms: 100,
            nod_deg: 0.0,
            delay_ms: 50,
        };
        let mut rise = vec![0.0f32; 200];
        rise[95] = 0.5;
        let ramp: Vec<Angles> = (0..200).map(|t| [0.1 * t as f32; 3]).collect();
        let mut m = ramp.clone();
        apply(&cfg, &mut m, &features(&rise));
        let beat = 100usize;
        for t in 0..200usize {
            if t.abs_diff(beat) >= 10 {
                assert_eq!(m[t], ramp[t], "frame {t} is outside the hold");
            }
        }
        assert_eq!(m[beat], ramp[beat], "the beat is on the course");
        let speed = |t: usize| (m[t + 1][1] - m[t - 1][1]).abs() / 0.02;
        assert!(speed(beat) < 0.5, "speed at the beat {} °/s", speed(beat));
        assert!(
            (speed(beat - 7) > 9.0) && (speed(beat + 7) > 9.0),
            "it catches up"
        );
        let nodding = AccentConfig {
            nod_deg: 2.0,
            ..cfg
        };
        let mut n = ramp.clone();
        apply(&nodding, &mut n, &features(&rise));
        assert!(
            (n[beat][0] - ramp[beat][0] - 2.0).abs() < 1e-5,
            "a 2° nod at the beat"
        );
        assert_eq!(n[beat][1..], m[beat][1..], "the nod is on the pitch only");
    }

    #[test]
    fn beats_at_the_ends_of_a_clip_stay_inside_it() {
        let mut rise = vec![0.0f32; 30];
        rise[0] = 0.5;
        let mut m = vec![[1.0f32; 3]; 30];
        apply(&AccentConfig::DEFAULT, &mut m, &features(&rise));
        assert!(m.iter().all(|a| a.iter().all(|v| v.is_finite())));
        // A beat delayed past the last frame changes nothing.
        let mut rise = vec![0.0f32; 30];
        rise[29] = 0.5;
        let mut m = vec![[1.0f32; 3]; 30];
        apply(&AccentConfig::DEFAULT, &mut m, &features(&rise));
        assert!(m[..29].iter().all(|a| *a == [1.0; 3]));
    }

    #[test]
    fn a_model_file_keeps_its_accents_checked_and_under_its_checksum() {
        use crate::model::Model;
        use crate::model::envelope::{CHECKSUM_KEY, content_checksum};
        use std::path::Path;
        let bundled = (crate::model::Bundled::Default.model().expect("bundled"))
            .with_accent(Some(AccentConfig::DEFAULT))
            .expect("accents");
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("m.json");
        bundled.save(&path).expect("save");
        let text = std::fs::read_to_string(&path).expect("read");
        assert_eq!(Model::load(&path).expect("loads").accent, bundled.accent);
        let value: serde_json::Value = serde_json::from_str(&text).expect("json");
        let load = |v: &serde_json::Value| Model::from_json(&v.to_string(), Path::new("m.json"));
        let mut edited = value.clone();
        edited["accent"]["nod_deg"] = 5.0.into();
        let e = load(&edited).expect_err("edited").to_string();
        assert!(e.contains("does not match its checksum"), "{e}");
        let mut wild = value.clone();
        wild["accent"]["hold_ms"] = 500.into();
        wild[CHECKSUM_KEY] = content_checksum(&wild).into();
        let e = load(&wild).expect_err("out of range").to_string();
        assert!(e.contains("accent: accent hold 500 ms"), "{e}");
        // The paper's features have no energy rises to find accents by: refused when asked
        // for, and in a file that claims them.
        let paper = crate::model::Bundled::Paper.model().expect("paper");
        let e = (paper.clone().with_accent(Some(AccentConfig::DEFAULT))).expect_err("paper");
        assert!(e.contains("prosody or blend front end"), "{e}");
        paper.save(&path).expect("save");
        let mut claimed: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).expect("read")).expect("json");
        claimed["accent"] = value["accent"].clone();
        claimed[CHECKSUM_KEY] = content_checksum(&claimed).into();
        let e = load(&claimed).expect_err("paper").to_string();
        assert!(
            e.contains("accent: accents need the prosody or blend front end"),
            "{e}"
        );
    }

    #[test]
    fn settings_out_of_range_are_refused_with_the_reason() {
        assert!(AccentConfig::DEFAULT.check().is_ok());
        let bad = [
            (
                AccentConfig {
                    threshold: 0.0,
                    ..AccentConfig::DEFAULT
                },
                "threshold",
            ),
            (
                AccentConfig {
                    threshold: f32::NAN,
                    ..AccentConfig::DEFAULT
                },
                "threshold",
            ),
            (
                AccentConfig {
                    hold_ms: 0,
                    ..AccentConfig::DEFAULT
                },
                "hold",
            ),
            (
                AccentConfig {
                    hold_ms: 210,
                    ..AccentConfig::DEFAULT
                },
                "hold",
            ),
            (
                AccentConfig {
                    hold_ms: 105,
                    ..AccentConfig::DEFAULT
                },
                "hold",
            ),
            (
                AccentConfig {
                    delay_ms: 110,
                    ..AccentConfig::DEFAULT
                },
                "delay",
            ),
            (
                AccentConfig {
                    delay_ms: 5,
                    ..AccentConfig::DEFAULT
                },
                "delay",
            ),
            (
                AccentConfig {
                    nod_deg: 11.0,
                    ..AccentConfig::DEFAULT
                },
                "nod",
            ),
            (
                AccentConfig {
                    nod_deg: f32::INFINITY,
                    ..AccentConfig::DEFAULT
                },
                "nod",
            ),
        ];
        for (cfg, word) in bad {
            let e = cfg.check().expect_err("refused");
            assert!(e.contains(word), "{e}");
        }
    }
}
