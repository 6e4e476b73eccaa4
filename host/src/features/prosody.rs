//! nod's prosody filter bank: a causal front end that summarises how loud, voiced and high the
//! voice has been over the last few milliseconds to the last second.
//!
//! Head motion follows the phrase more than the phoneme: the head rises as a phrase starts,
//! settles through it, nods on stressed syllables and stills in pauses. Frame-wise spectra (the
//! paper's MFCCs) mostly describe which phoneme is spoken and who speaks; on a small
//! multi-speaker corpus a network learns the speakers from them, not the motion. So the bank
//! keeps six speaker-normalised signals per frame —
//!
//! 0. log energy relative to a slowly decaying peak (gain- and distance-independent loudness),
//! 1. the pitch tracker's voicing decision (0/1),
//! 2. speech activity: within 35 dB of that peak, with a 50 ms hangover (0/1),
//! 3. energy rises, `max(ΔE, 0)` (syllable onsets),
//! 4. energy falls, `max(−ΔE, 0)` (syllable and phrase ends),
//! 5. log F0 relative to the speaker's running mean on voiced frames (0 when unvoiced),
//! 6. log energy relative to the speaker's running mean over speech frames (vocal effort) —
//!
//! and runs each through exponential moving averages with time constants of
//! [`TIME_CONSTANTS_FRAMES`] (10 ms to 1 s): 7 × 6 = 42 features, as many as the paper's, all
//! causal. Both running means forget with a horizon (3 s of voicing, 10 s of speech), so a
//! new speaker or a new microphone gain is learnt within seconds. It is a fixed recurrent filter bank: the model on top only has to weigh it.

use super::FEATURE_DIM;
use super::viterbi::Decision;

/// Time constants of the moving averages, frames (1 = the signal itself).
pub const TIME_CONSTANTS_FRAMES: [f32; 6] = [1.0, 3.0, 8.0, 20.0, 50.0, 100.0];
/// Signals per frame, before averaging.
pub const N_SIGNALS: usize = 7;
/// Names of the signals, in feature order.
pub const SIGNAL_NAMES: [&str; N_SIGNALS] = [
    "rel_energy",
    "voiced",
    "speech",
    "rise",
    "fall",
    "rel_log_f0",
    "level",
];

/// ln units per frame the loudness peak decays (4.3 dB/s): a speaker who moves away or speaks
/// softer is re-normalised within seconds, a pause of a second barely moves it.
const PEAK_DECAY_PER_FRAME: f32 = 0.01;
/// Speech: within 35 dB of the peak, in ln energy units.
const SPEECH_RANGE: f32 = 35.0 / 4.343;
/// Frames a speech decision is held after the energy falls below the range.
const HANGOVER_FRAMES: u32 = 5;
/// Voiced frames after which the speaker's mean log F0 becomes a 3 s moving average.
const F0_MEMORY_FRAMES: u32 = 300;
/// Speech frames after which the speaker's mean log energy becomes a 10 s moving average.
const LEVEL_MEMORY_FRAMES: u32 = 1000;

/// Causal speech activity from the frame log energy: within 35 dB of a slowly decaying peak,
/// held for 50 ms. Used by the bank and by the live pipeline's stillness flag.
#[derive(Debug, Clone, Copy)]
pub struct SpeechGate {
    peak: f32,
    hangover: u32,
}

impl Default for SpeechGate {
    fn default() -> Self {
        Self {
            peak: f32::MIN,
            hangover: 0,
        }
    }
}

impl SpeechGate {
    /// Takes the next frame's ln energy; returns (speech, energy relative to the peak).
    pub fn push(&mut self, log_energy: f32) -> (bool, f32) {
        self.peak = (self.peak - PEAK_DECAY_PER_FRAME).max(log_energy);
        if log_energy > self.peak - SPEECH_RANGE {
            self.hangover = HANGOVER_FRAMES;
        } else {
            self.hangover = self.hangover.saturating_sub(1);
        }
        (self.hangover > 0, log_energy - self.peak)
    }
}

/// The bank's state (fixed size: pushing a frame never allocates).
#[derive(Debug, Clone)]
pub struct ProsodyBank {
    gate: SpeechGate,
    prev_energy: Option<f32>,
    mean_log_f0: f32,
    voiced_seen: u32,
    mean_level: Option<f32>,
    speech_seen: u32,
    averages: [[f32; N_SIGNALS]; TIME_CONSTANTS_FRAMES.len()],
    started: bool,
}

impl ProsodyBank {
    /// A bank that has heard nothing; `default_f0_hz` starts the speaker's mean F0.
    pub fn new(default_f0_hz: f32) -> Self {
        Self {
            gate: SpeechGate::default(),
            prev_energy: None,
            mean_log_f0: default_f0_hz.ln(),
            voiced_seen: 0,
            mean_level: None,
            speech_seen: 0,
            averages: [[0.0; N_SIGNALS]; TIME_CONSTANTS_FRAMES.len()],
            started: false,
        }
    }

    /// The next frame's ln energy and F0 decision; returns its 42 features (all seven signals
    /// at 10 ms, then at 30 ms, ...).
    pub fn push(&mut self, log_energy: f32, f0: Decision) -> [f32; FEATURE_DIM] {
        let (speech, relative) = self.gate.push(log_energy);
        let delta = self.prev_energy.map_or(0.0, |p| log_energy - p);
        self.prev_energy = Some(log_energy);
        let log_f0 = match f0 {
            Some(hz) => {
                let l = hz.ln();
                self.voiced_seen = (self.voiced_seen + 1).min(F0_MEMORY_FRAMES);
                self.mean_log_f0 += (l - self.mean_log_f0) / self.voiced_seen as f32;
                l - self.mean_log_f0
            }
            None => 0.0,
        };
        let level = self.mean_level.get_or_insert(log_energy);
        if speech {
            self.speech_seen = (self.speech_seen + 1).min(LEVEL_MEMORY_FRAMES);
            *level += (log_energy - *level) / self.speech_seen as f32;
        }
        let level = log_energy - *level;
        let signals = [
            relative,
            f32::from(u8::from(f0.is_some())),
            f32::from(u8::from(speech)),
            delta.max(0.0),
            (-delta).max(0.0),
            log_f0,
            level,
        ];
        let mut out = [0.0; FEATURE_DIM];
        for ((avg, tau), chunk) in self
            .averages
            .iter_mut()
            .zip(TIME_CONSTANTS_FRAMES)
            .zip(out.chunks_exact_mut(N_SIGNALS))
        {
            for ((a, s), o) in avg.iter_mut().zip(signals).zip(chunk) {
                *a = if self.started { *a + (s - *a) / tau } else { s };
                *o = *a;
            }
        }
        self.started = true;
        out
    }
}

/// Column names of the bank's 42 features, in order (`rel_energy@10ms`, ...).
pub fn feature_names() -> impl Iterator<Item = String> {
    TIME_CONSTANTS_FRAMES.iter().flat_map(|tau| {
        SIGNAL_NAMES
            .iter()
            .map(move |s| format!("{s}@{}ms", (tau * 10.0) as u32))
    })
}

/// Features of the blend front end taken from the frame's spectrum: the paper's 14 statics, in
/// place of the bank's two fastest averages (10 and 30 ms), which the statics' energy and F0
/// already hold.
pub const BLEND_STATICS: usize = super::N_STATIC;
const _: () = assert!(BLEND_STATICS == 2 * N_SIGNALS);

/// Column names of the blend front end's 42 features: the paper's statics, then the bank's
/// features from [`BLEND_STATICS`] on.
pub fn blend_feature_names() -> impl Iterator<Item = String> {
    super::feature_names()
        .into_iter()
        .take(BLEND_STATICS)
        .chain(feature_names().skip(BLEND_STATICS))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bank_has_the_papers_width() {
        assert_eq!(N_SIGNALS * TIME_CONSTANTS_FRAMES.len(), FEATURE_DIM);
        assert_eq!(feature_names().count(), FEATURE_DIM);
    }

    #[test]
    fn a_step_in_loudness_reaches_each_average_at_its_own_pace() {
        let mut bank = ProsodyBank::new(120.0);
        for _ in 0..50 {
            bank.push(10.0, None);
        }
        // 10 ln units louder: the peak jumps with it, so the relative energy stays 0, but the
        // rise signal (3) fires once and decays in each average with its time constant.
        let first = bank.push(20.0, None);
        assert_eq!(first[3], 10.0); // τ = 1 frame: the signal itself
        assert!((first[N_SIGNALS + 3] - 10.0 / 3.0).abs() < 1e-5);
        let mut last = first;
        for _ in 0..20 {
            last = bank.push(20.0, None);
        }
        assert_eq!(last[3], 0.0);
        // After 20 more frames the 200 ms average has decayed by (1 − 1/20)^20.
        let expect = 10.0 / 20.0 * (1.0f32 - 1.0 / 20.0).powi(20);
        assert!((last[3 * N_SIGNALS + 3] - expect).abs() < 1e-4);
    }

    #[test]
    fn silence_after_speech_ends_the_speech_signal_after_the_hangover() {
        let mut gate = SpeechGate::default();
        assert!(gate.push(20.0).0);
        let held: Vec<bool> = (0..7).map(|_| gate.push(0.0).0).collect();
        assert_eq!(held, [true, true, true, true, false, false, false]);
        let (_, rel) = gate.push(0.0);
        assert!(rel < -19.0);
    }

    #[test]
    fn a_louder_microphone_changes_nothing() {
        let (mut quiet, mut loud) = (ProsodyBank::new(120.0), ProsodyBank::new(120.0));
        for k in 0..500 {
            let e = if (k / 40) % 3 == 2 {
                3.0
            } else {
                12.0 + (k as f32 / 5.0).sin()
            };
            let f0 = (k % 7 > 2).then_some(150.0);
            let (a, b) = (quiet.push(e, f0), loud.push(e + 4.0, f0));
            for (x, y) in a.iter().zip(&b) {
                assert!((x - y).abs() < 1e-3, "frame {k}: {x} vs {y}");
            }
        }
    }

    #[test]
    fn intonation_is_relative_to_the_speakers_own_mean() {
        let mut low = ProsodyBank::new(120.0);
        let mut high = ProsodyBank::new(120.0);
        let (mut a, mut b) = ([0.0; FEATURE_DIM], [0.0; FEATURE_DIM]);
        for k in 0..400 {
            let wobble = if (k / 20) % 2 == 0 { 1.1 } else { 1.0 / 1.1 };
            a = low.push(10.0, Some(100.0 * wobble));
            b = high.push(10.0, Some(220.0 * wobble));
        }
        // A speaker an octave higher with the same melody looks alike once the mean is learnt.
        assert!((a[5] - b[5]).abs() < 0.01, "{} vs {}", a[5], b[5]);
        assert!(a[5].abs() > 0.05);
        assert_eq!(a[1], 1.0);
    }
}
