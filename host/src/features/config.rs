//! Feature-extraction settings, stored in model files so a model always sees the features it was
//! trained on.

/// Settings of the acoustic front end. `Default` is nod's standard configuration.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
#[non_exhaustive]
pub struct FeatureConfig {
    /// Half-width, in frames, of the binomial kernel that smooths c1..c12 (0 = no smoothing).
    pub mfcc_smoothing_half_width: usize,
    /// HTK regression window Θ for deltas and delta-deltas.
    pub delta_window: usize,
    /// Lowest F0 searched, Hz.
    pub pitch_floor_hz: f32,
    /// Highest F0 searched, Hz.
    pub pitch_ceiling_hz: f32,
    /// Frames the Viterbi pitch path may look ahead before a frame's F0 is final.
    pub viterbi_lag_frames: usize,
    /// Longest unvoiced gap, in frames, bridged by linear interpolation of log F0; beyond it the
    /// last value is held until the next voiced frame comes into view.
    pub f0_bridge_frames: usize,
    /// Log F0 used before the first voiced frame, Hz.
    pub default_f0_hz: f32,
    /// Boersma's silence threshold (fraction of the peak amplitude seen so far).
    pub silence_threshold: f32,
    /// Boersma's voicing threshold (normalised autocorrelation).
    pub voicing_threshold: f32,
    /// Boersma's octave cost (per octave, favours high candidates).
    pub octave_cost: f32,
    /// Viterbi cost of an octave jump between consecutive frames.
    pub octave_jump_cost: f32,
    /// Viterbi cost of a voiced/unvoiced transition.
    pub voiced_unvoiced_cost: f32,
    /// What the model sees: the paper's 42 features, or nod's prosody filter bank.
    #[serde(default)]
    pub front_end: FrontEnd,
    /// Prosody and blend front ends only: frames of the bank's output a frame's features look ahead (its
    /// features are the bank's output that many frames later).
    #[serde(default)]
    pub prosody_lookahead_frames: usize,
}

/// The model's inputs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FrontEnd {
    /// The paper's: 14 statics (smoothed c1..c12, log energy, log F0), deltas, delta-deltas.
    #[default]
    Paper,
    /// nod's causal prosody filter bank (see [`super::prosody`]): 7 loudness, voicing and
    /// intonation signals, each through 6 exponential moving averages.
    Prosody,
    /// The bank's slower four averages (80 ms to 1 s, its features 14..42, in place) with the
    /// frame's own spectrum in front: c1..c12, log energy and log F0 (held through unvoiced
    /// frames), unsmoothed, no lookahead of their own (see [`super::prosody::BLEND_STATICS`]).
    Blend,
}

impl FrontEnd {
    /// Whether its features hold the prosody bank (and with it the speech activity a neck is
    /// gated by).
    pub fn has_bank(self) -> bool {
        matches!(self, Self::Prosody | Self::Blend)
    }
}

impl Default for FeatureConfig {
    fn default() -> Self {
        Self {
            mfcc_smoothing_half_width: 2,
            delta_window: 2,
            pitch_floor_hz: 60.0,
            pitch_ceiling_hz: 500.0,
            viterbi_lag_frames: 5,
            f0_bridge_frames: 10,
            default_f0_hz: 120.0,
            // Praat's "To Pitch (ac)" defaults.
            silence_threshold: 0.03,
            voicing_threshold: 0.45,
            octave_cost: 0.01,
            octave_jump_cost: 0.35,
            voiced_unvoiced_cost: 0.14,
            front_end: FrontEnd::Paper,
            prosody_lookahead_frames: 0,
        }
    }
}

impl FeatureConfig {
    /// The low-latency front end for live audio: no MFCC smoothing, a one-frame delta window,
    /// a one-frame Viterbi lag and log F0 held (not bridged) through unvoiced gaps — 3 frames
    /// of lookahead instead of 19. A model must be trained on it (`nod train --low-latency`).
    pub fn low_latency() -> Self {
        Self {
            mfcc_smoothing_half_width: 0,
            delta_window: 1,
            viterbi_lag_frames: 1,
            f0_bridge_frames: 0,
            ..Self::default()
        }
    }

    /// The prosody filter bank for files: 100 ms of lookahead in all (a one-frame Viterbi lag,
    /// then 9 frames of the bank's output), which the head motion, lagging the voice, rewards.
    pub fn prosody() -> Self {
        Self {
            front_end: FrontEnd::Prosody,
            mfcc_smoothing_half_width: 0,
            viterbi_lag_frames: 1,
            f0_bridge_frames: 0,
            prosody_lookahead_frames: 9,
            ..Self::default()
        }
    }

    /// The prosody filter bank for live audio: no lookahead at all (the pitch path decides each
    /// frame as it comes) and Praat's default pitch floor of 75 Hz, whose 40 ms window releases
    /// a frame 5 ms sooner than the 60 Hz floor's 50 ms.
    pub fn prosody_live() -> Self {
        Self {
            front_end: FrontEnd::Prosody,
            mfcc_smoothing_half_width: 0,
            viterbi_lag_frames: 0,
            pitch_floor_hz: 75.0,
            f0_bridge_frames: 0,
            prosody_lookahead_frames: 0,
            ..Self::default()
        }
    }
}

impl FeatureConfig {
    /// The blend front end for files: the prosody bank's settings and lookahead, and the
    /// frame's spectrum.
    pub fn blend() -> Self {
        Self {
            front_end: FrontEnd::Blend,
            ..Self::prosody()
        }
    }

    /// The blend front end for live audio: the live bank's settings, no lookahead.
    pub fn blend_live() -> Self {
        Self {
            front_end: FrontEnd::Blend,
            ..Self::prosody_live()
        }
    }
}

/// A setting out of its allowed range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("feature setting `{key}` = {value} is outside {allowed}")]
pub struct ConfigError {
    /// The setting's name.
    pub key: &'static str,
    /// The value given.
    pub value: f64,
    /// The allowed range, in words.
    pub allowed: &'static str,
}

impl FeatureConfig {
    /// Checks every setting against its allowed range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let check = |key, value: f64, ok: bool, allowed| {
            if ok {
                Ok(())
            } else {
                Err(ConfigError {
                    key,
                    value,
                    allowed,
                })
            }
        };
        let f = |v: f32| f64::from(v);
        check(
            "mfcc_smoothing_half_width",
            self.mfcc_smoothing_half_width as f64,
            self.mfcc_smoothing_half_width <= 10,
            "0..=10",
        )?;
        check(
            "delta_window",
            self.delta_window as f64,
            (1..=5).contains(&self.delta_window),
            "1..=5",
        )?;
        check(
            "pitch_floor_hz",
            f(self.pitch_floor_hz),
            (40.0..=200.0).contains(&self.pitch_floor_hz),
            "40..=200 Hz",
        )?;
        check(
            "pitch_ceiling_hz",
            f(self.pitch_ceiling_hz),
            self.pitch_ceiling_hz <= 1000.0 && self.pitch_ceiling_hz > 1.5 * self.pitch_floor_hz,
            "1.5 × pitch_floor_hz ..= 1000 Hz",
        )?;
        check(
            "viterbi_lag_frames",
            self.viterbi_lag_frames as f64,
            self.viterbi_lag_frames <= 100,
            "0..=100",
        )?;
        check(
            "f0_bridge_frames",
            self.f0_bridge_frames as f64,
            self.f0_bridge_frames <= 100,
            "0..=100",
        )?;
        check(
            "default_f0_hz",
            f(self.default_f0_hz),
            (self.pitch_floor_hz..=self.pitch_ceiling_hz).contains(&self.default_f0_hz),
            "pitch_floor_hz..=pitch_ceiling_hz",
        )?;
        check(
            "prosody_lookahead_frames",
            self.prosody_lookahead_frames as f64,
            self.prosody_lookahead_frames <= 100,
            "0..=100",
        )?;
        let paper_only = self.front_end == FrontEnd::Paper
            || (self.mfcc_smoothing_half_width == 0 && self.f0_bridge_frames == 0);
        check(
            "mfcc_smoothing_half_width + f0_bridge_frames",
            (self.mfcc_smoothing_half_width + self.f0_bridge_frames) as f64,
            paper_only,
            "0 with the prosody and blend front ends (they read neither)",
        )?;
        for (key, v) in [
            ("silence_threshold", self.silence_threshold),
            ("voicing_threshold", self.voicing_threshold),
            ("octave_cost", self.octave_cost),
            ("octave_jump_cost", self.octave_jump_cost),
            ("voiced_unvoiced_cost", self.voiced_unvoiced_cost),
        ] {
            check(key, f(v), (0.0..=1.0).contains(&v), "0..=1")?;
        }
        Ok(())
    }

    /// Frames of future context a frame needs before it is final (see [`super::FeatureStream`]):
    /// the Viterbi lag, then the wider of smoothing and log-F0 bridging, then two regression
    /// windows (deltas of deltas). On the prosody front end: the Viterbi lag, then the bank's
    /// lookahead.
    pub fn lookahead_frames(&self) -> usize {
        if self.front_end.has_bank() {
            // The blend's statics are the frame's own: no lookahead beyond the bank's.
            return self.viterbi_lag_frames + self.prosody_lookahead_frames;
        }
        self.viterbi_lag_frames
            + self.mfcc_smoothing_half_width.max(self.f0_bridge_frames)
            + 2 * self.delta_window
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_low_latency_preset_is_valid_and_looks_three_frames_ahead() {
        let c = FeatureConfig::low_latency();
        assert!(c.validate().is_ok());
        assert_eq!(c.lookahead_frames(), 3);
        assert_eq!(FeatureConfig::default().lookahead_frames(), 19);
    }

    #[test]
    fn default_is_valid() {
        assert_eq!(FeatureConfig::default().validate(), Ok(()));
    }

    #[test]
    fn out_of_range_names_the_key() {
        let c = FeatureConfig {
            pitch_ceiling_hz: 70.0,
            ..FeatureConfig::default()
        };
        let e = c.validate().expect_err("ceiling too low");
        assert_eq!(e.key, "pitch_ceiling_hz");
        assert!(e.to_string().contains("pitch_ceiling_hz"));
        let c = FeatureConfig {
            voicing_threshold: f32::NAN,
            ..FeatureConfig::default()
        };
        assert_eq!(c.validate().expect_err("nan").key, "voicing_threshold");
    }
}
