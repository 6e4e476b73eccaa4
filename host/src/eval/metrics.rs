//! Scores of a predicted head trajectory against the recorded one, per clip.
//!
//! The paper's: MSE on standardised angles (each axis divided by the training set's standard
//! deviation, the units the network works in), RMSE in degrees, CCA (first canonical
//! correlation of the 3-D trajectories at 100 Hz), Pearson r per angle — on the frames where the
//! tracker saw the face. And what keeps them honest, each with its source:
//! - `cca_control`: the CCA of the same prediction played backwards against the truth. It has
//!   the prediction's spectrum and continuity but no alignment with the speech, so a smooth
//!   curve unrelated to the speech scores `sync_gain` = CCA − control ≈ 0 (tested below). The
//!   circular shift used before put a jump at the wrap point, which by itself lowers the CCA of
//!   smooth curves (+0.064 on 5 s clips for 1 s-smoothed random curves);
//! - `beat_consistency` (EMAGE/BEAT's beat-consistency score): the mean over the audio's onsets
//!   ([`super::onsets`], librosa's algorithm) of exp(−d²/2σ²), d the distance to the nearest
//!   motion beat ([`super::kinematics::motion_beats_s`]), σ = [`BEAT_SIGMA_S`]; its control is
//!   the same with the motion played backwards, and `beat_gain` the difference;
//! - `hellinger_speed`, `hellinger_accel` (GENEA's numerical evaluation): the Hellinger distance
//!   of the 25 Hz speed and acceleration histograms against the clip's real motion; `jerk` the
//!   mean jerk, °/s³ ([`super::kinematics`]);
//! - `stillness_ratio`: mean angular speed in non-speech frames over that in speech frames
//!   (1 = no difference; real heads are stiller in pauses);
//! - `onset_alignment` (Reachy Mini's experiments): the share of speech onsets followed by a
//!   motion onset within −100..+300 ms, over the same share with the motion shifted at random
//!   (25 shifts): 1.0 = chance;
//! - `amplitude_ratio` and `velocity_ratio`: the prediction's standard deviation (median over
//!   axes) and mean 25 Hz angular speed over the real motion's (1 = as lively as the speaker);
//! - `axis_coupling`: the mean |Pearson r| between the prediction's own axes (pitch–yaw,
//!   pitch–roll, yaw–roll) on the valid frames — one signal driving three joints scores near 1,
//!   a person's head about a third; `axis_corr_error` the mean |r_pred − r_real| over the three
//!   pairs, how far the axes' relations are from the speaker's (0 = the same).
//!
//! Over clips, every score is averaged arithmetically except the amplitude and velocity ratios,
//! which are averaged geometrically.
//!
//! Speech frames: log energy within 35 dB of the clip's 95th percentile, with 50 ms of hangover
//! either side.

use super::cca::first_canonical_correlation;
use super::kinematics::{self, Kinematics};
use crate::corpus::Angles;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

/// Frames per second of every trajectory here.
const RATE_HZ: f64 = 100.0;
/// Shortest shift of the onset-alignment control.
const MIN_SHIFT_FRAMES: usize = 200;
/// σ of the beat-consistency kernel, seconds. EMAGE uses 0.3 s on 30 fps body motion; a head's
/// beats come at the syllable-to-phrase scale and 0.3 s would count nearly every onset as near
/// some beat, so nod uses a third of it.
pub const BEAT_SIGMA_S: f64 = 0.1;

/// Number of per-clip scores.
pub const N_SCORES: usize = 21;

/// Names of the scores, as in the JSON.
pub const SCORE_NAMES: [&str; N_SCORES] = [
    "mse",
    "rmse_deg",
    "cca",
    "cca_control",
    "sync_gain",
    "r_pitch",
    "r_yaw",
    "r_roll",
    "beat_consistency",
    "beat_control",
    "beat_gain",
    "hellinger_speed",
    "hellinger_accel",
    "jerk_deg_s3",
    "stillness_ratio",
    "onset_alignment",
    "amplitude_ratio",
    "velocity_ratio",
    "speed_deg_s",
    "axis_coupling",
    "axis_corr_error",
];

/// One clip's scores (`None` where a measure is undefined, e.g. CCA of a constant).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Scores {
    /// MSE on standardised angles.
    pub mse: Option<f64>,
    /// RMSE, degrees.
    pub rmse_deg: Option<f64>,
    /// First canonical correlation.
    pub cca: Option<f64>,
    /// CCA of the prediction played backwards.
    pub cca_control: Option<f64>,
    /// CCA minus its control: the speech-locked part.
    pub sync_gain: Option<f64>,
    /// Pearson r per axis (pitch, yaw, roll).
    pub r: [Option<f64>; 3],
    /// Beat consistency of the audio onsets with the motion beats.
    pub beat_consistency: Option<f64>,
    /// The same with the motion played backwards.
    pub beat_control: Option<f64>,
    /// Beat consistency minus its control.
    pub beat_gain: Option<f64>,
    /// Hellinger distance of the speed histograms (prediction vs real).
    pub hellinger_speed: Option<f64>,
    /// Hellinger distance of the acceleration histograms.
    pub hellinger_accel: Option<f64>,
    /// Mean jerk, °/s³.
    pub jerk_deg_s3: Option<f64>,
    /// Motion in non-speech over motion in speech.
    pub stillness_ratio: Option<f64>,
    /// Onset alignment against chance (1.0 = chance).
    pub onset_alignment: Option<f64>,
    /// Standard deviation over the real one's.
    pub amplitude_ratio: Option<f64>,
    /// Mean angular speed over the real one's.
    pub velocity_ratio: Option<f64>,
    /// Mean angular speed, °/s (25 Hz).
    pub speed_deg_s: Option<f64>,
    /// Mean |r| between the prediction's axes.
    pub axis_coupling: Option<f64>,
    /// Mean |r_pred − r_real| over the axis pairs.
    pub axis_corr_error: Option<f64>,
}

impl Scores {
    /// The scores in [`SCORE_NAMES`] order.
    pub fn values(&self) -> [Option<f64>; N_SCORES] {
        [
            self.mse,
            self.rmse_deg,
            self.cca,
            self.cca_control,
            self.sync_gain,
            self.r[0],
            self.r[1],
            self.r[2],
            self.beat_consistency,
            self.beat_control,
            self.beat_gain,
            self.hellinger_speed,
            self.hellinger_accel,
            self.jerk_deg_s3,
            self.stillness_ratio,
            self.onset_alignment,
            self.amplitude_ratio,
            self.velocity_ratio,
            self.speed_deg_s,
            self.axis_coupling,
            self.axis_corr_error,
        ]
    }

    /// Scores from values in [`SCORE_NAMES`] order.
    pub fn from_values(v: [Option<f64>; N_SCORES]) -> Self {
        Self {
            mse: v[0],
            rmse_deg: v[1],
            cca: v[2],
            cca_control: v[3],
            sync_gain: v[4],
            r: [v[5], v[6], v[7]],
            beat_consistency: v[8],
            beat_control: v[9],
            beat_gain: v[10],
            hellinger_speed: v[11],
            hellinger_accel: v[12],
            jerk_deg_s3: v[13],
            stillness_ratio: v[14],
            onset_alignment: v[15],
            amplitude_ratio: v[16],
            velocity_ratio: v[17],
            speed_deg_s: v[18],
            axis_coupling: v[19],
            axis_corr_error: v[20],
        }
    }

    /// The score named `name` (one of [`SCORE_NAMES`]).
    pub fn get(&self, name: &str) -> Option<f64> {
        let i = SCORE_NAMES.iter().position(|n| *n == name)?;
        self.values()[i]
    }
}

/// What a clip's predictions are scored against, computed once per clip.
#[derive(Debug, Clone)]
pub struct Reference<'a> {
    /// The recorded angles, degrees.
    pub truth: &'a [Angles],
    /// Whether the tracker saw the face.
    pub valid: &'a [bool],
    /// Speech frames.
    pub speech: Vec<bool>,
    /// The audio's onsets, seconds.
    pub onsets_s: Vec<f64>,
    /// The training set's deviation per axis (standardises the MSE).
    pub train_std: [f32; 3],
    /// The real motion's derivatives.
    truth_kinematics: Kinematics,
}

impl<'a> Reference<'a> {
    /// The reference of one clip, from its audio and frame log energy.
    pub fn new(
        truth: &'a [Angles],
        valid: &'a [bool],
        log_energy: &[f32],
        audio: &[f32],
        train_std: [f32; 3],
    ) -> Self {
        let onsets_s = super::onsets::onset_times_s(audio);
        Self::from_parts(truth, valid, speech_frames(log_energy), onsets_s, train_std)
    }

    /// The reference with the speech frames and audio onsets given.
    pub fn from_parts(
        truth: &'a [Angles],
        valid: &'a [bool],
        speech: Vec<bool>,
        onsets_s: Vec<f64>,
        train_std: [f32; 3],
    ) -> Self {
        Self {
            truth,
            valid,
            speech,
            onsets_s,
            train_std,
            truth_kinematics: kinematics::kinematics(truth, valid),
        }
    }
}

/// Speech frames of a clip from its per-frame log energy.
pub fn speech_frames(log_energy: &[f32]) -> Vec<bool> {
    if log_energy.is_empty() {
        return vec![];
    }
    let mut sorted = log_energy.to_vec();
    sorted.sort_by(f32::total_cmp);
    let p95 = sorted[(sorted.len() - 1) * 95 / 100];
    let threshold = p95 - 35.0 / 4.343;
    let raw: Vec<bool> = log_energy.iter().map(|&e| e > threshold).collect();
    let n = raw.len();
    (0..n)
        .map(|i| raw[i.saturating_sub(5)..(i + 6).min(n)].iter().any(|&v| v))
        .collect()
}

fn pearson(a: &[f64], b: &[f64]) -> Option<f64> {
    let n = a.len() as f64;
    if a.len() < 3 {
        return None;
    }
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma).powi(2);
        sbb += (y - mb).powi(2);
    }
    (saa > 0.0 && sbb > 0.0).then(|| sab / (saa * sbb).sqrt())
}

/// Population standard deviation (0 for no values).
pub(crate) fn std_dev(a: &[f64]) -> f64 {
    let n = a.len().max(1) as f64;
    let m = a.iter().sum::<f64>() / n;
    (a.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n).sqrt()
}

/// Mean angular speed in the frames `speech` marks false over that in the frames it marks
/// true (the module's `stillness_ratio`); `None` without both kinds of frame or motion in speech.
pub fn stillness_ratio(x: &[Angles], speech: &[bool]) -> Option<f64> {
    let n = x.len().min(speech.len());
    let sp = speed(&x[..n]);
    let mean_where = |want: bool| -> Option<f64> {
        let v: Vec<f64> = (0..n)
            .filter(|&i| speech[i] == want)
            .map(|i| sp[i])
            .collect();
        kinematics::mean(&v)
    };
    match (mean_where(false), mean_where(true)) {
        (Some(quiet), Some(talk)) if talk > 0.0 => Some(quiet / talk),
        _ => None,
    }
}

/// Angular speed per frame, degrees per second (0 for the first frame).
fn speed(x: &[Angles]) -> Vec<f64> {
    std::iter::once(0.0)
        .chain(x.windows(2).map(|w| {
            let d: f64 = (0..3).map(|k| f64::from(w[1][k] - w[0][k]).powi(2)).sum();
            d.sqrt() * RATE_HZ
        }))
        .collect()
}

fn shifts(n: usize, count: usize, seed: u64) -> Vec<usize> {
    if n < 2 * MIN_SHIFT_FRAMES + 1 {
        return if n >= 4 { vec![n / 2] } else { vec![] };
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let span = (n - 2 * MIN_SHIFT_FRAMES) as u64;
    (0..count)
        .map(|_| MIN_SHIFT_FRAMES + (rng.next_u64() % span) as usize)
        .collect()
}

/// CCA of `pred` (read from `at(i)`) against `truth` on the valid frames.
fn cca_on_valid(pred: impl Fn(usize) -> Angles, truth: &[Angles], valid: &[bool]) -> Option<f64> {
    let n = truth.len().min(valid.len());
    let (mut a, mut b) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for i in (0..n).filter(|&i| valid[i]) {
        let p = pred(i);
        a.push([f64::from(p[0]), f64::from(p[1]), f64::from(p[2])]);
        let t = truth[i];
        b.push([f64::from(t[0]), f64::from(t[1]), f64::from(t[2])]);
    }
    first_canonical_correlation(&a, &b)
}

/// Onsets of `x`'s motion: smoothed speed crossing its 70th percentile after ≥ 100 ms below.
fn motion_onsets(x: &[Angles]) -> Vec<usize> {
    let s = speed(x);
    let n = s.len();
    let smooth: Vec<f64> = (0..n)
        .map(|i| {
            let w = &s[i.saturating_sub(2)..(i + 3).min(n)];
            w.iter().sum::<f64>() / w.len() as f64
        })
        .collect();
    let mut sorted = smooth.clone();
    sorted.sort_by(f64::total_cmp);
    let Some(&threshold) = sorted.get(n.saturating_sub(1) * 70 / 100) else {
        return vec![];
    };
    let mut onsets = Vec::new();
    let mut below = 0usize;
    for (i, &v) in smooth.iter().enumerate() {
        if v > threshold {
            if below >= 10 {
                onsets.push(i);
            }
            below = 0;
        } else {
            below += 1;
        }
    }
    onsets
}

fn onset_hits(speech_onsets: &[usize], motion: &[bool], shift: usize) -> f64 {
    let n = motion.len();
    let hits = speech_onsets
        .iter()
        .filter(|&&o| (0..40).any(|d| motion[(o + n + d + shift - 10) % n]))
        .count();
    hits as f64 / speech_onsets.len().max(1) as f64
}

/// EMAGE's beat consistency: mean over `onsets` of exp(−d²/2σ²), d the distance to the
/// nearest of `beats` (0 when there are no beats; `None` without onsets).
pub fn beat_consistency(onsets_s: &[f64], beats_s: &[f64], sigma_s: f64) -> Option<f64> {
    if onsets_s.is_empty() {
        return None;
    }
    let score = |o: f64| -> f64 {
        beats_s
            .iter()
            .map(|b| (-(o - b).powi(2) / (2.0 * sigma_s * sigma_s)).exp())
            .fold(0.0, f64::max)
    };
    Some(onsets_s.iter().map(|&o| score(o)).sum::<f64>() / onsets_s.len() as f64)
}

/// The circular shifts of the onset-alignment control for a clip of `n` frames (25, drawn with
/// `seed`).
pub fn control_shifts(n: usize, seed: u64) -> Vec<usize> {
    shifts(n, 25, seed ^ 0x0a5e7)
}

/// Onset alignment of `pred` with the speech onsets of `speech`: the share of onsets followed
/// by a motion onset, over the same share with the motion circularly shifted by each of
/// `shifts` (chance).
pub fn onset_alignment(pred: &[Angles], speech: &[bool], shifts: &[usize]) -> Option<f64> {
    let n = pred.len().min(speech.len());
    let speech_onsets: Vec<usize> = (20..n)
        .filter(|&i| speech[i] && speech[i - 20..i].iter().all(|s| !s))
        .collect();
    if speech_onsets.is_empty() {
        return None;
    }
    let mut motion = vec![false; n];
    for o in motion_onsets(&pred[..n]) {
        motion[o] = true;
    }
    let hit = onset_hits(&speech_onsets, &motion, 0);
    let chance: Vec<f64> = shifts
        .iter()
        .map(|&s| onset_hits(&speech_onsets, &motion, s))
        .collect();
    let chance = chance.iter().sum::<f64>() / chance.len().max(1) as f64;
    (chance > 0.0).then(|| hit / chance)
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(v[n / 2]),
        _ => Some(0.5 * (v[n / 2 - 1] + v[n / 2])),
    }
}

fn gain(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    Some(a? - b?)
}

/// Scores `pred` (degrees, 100 Hz) against a clip's reference; `seed` drives the
/// onset-alignment control.
pub fn score(pred: &[Angles], reference: &Reference<'_>, seed: u64) -> Scores {
    let Reference {
        truth,
        valid,
        speech,
        onsets_s,
        train_std,
        truth_kinematics,
    } = reference;
    let n = pred
        .len()
        .min(truth.len())
        .min(valid.len())
        .min(speech.len());
    let (pred, truth, valid, speech) = (&pred[..n], &truth[..n], &valid[..n], &speech[..n]);
    let idx: Vec<usize> = (0..n).filter(|&i| valid[i]).collect();
    if idx.len() < 3 {
        return Scores::default();
    }
    let axis =
        |x: &[Angles], k: usize| -> Vec<f64> { idx.iter().map(|&i| f64::from(x[i][k])).collect() };
    let (mut se_std, mut se_deg) = (0.0, 0.0);
    for &i in &idx {
        for k in 0..3 {
            let e = f64::from(pred[i][k] - truth[i][k]);
            se_deg += e * e;
            se_std += (e / f64::from(train_std[k].max(1e-6))).powi(2);
        }
    }
    let m = (3 * idx.len()) as f64;
    let cca = cca_on_valid(|i| pred[i], truth, valid);
    let cca_control = cca_on_valid(|i| pred[n - 1 - i], truth, valid);
    let stillness_ratio = stillness_ratio(pred, speech);
    // Derivatives where the real track is valid, so both sides cover the same frames.
    let k = kinematics::kinematics(pred, valid);
    let (hellinger_speed, hellinger_accel) =
        kinematics::hellinger_speed_accel(&k, truth_kinematics);
    let all = vec![true; n];
    let beats = kinematics::motion_beats_s(pred, &all);
    let reversed: Vec<Angles> = pred.iter().rev().copied().collect();
    let beats_reversed = kinematics::motion_beats_s(&reversed, &all);
    let beat = beat_consistency(onsets_s, &beats, BEAT_SIGMA_S);
    let beat_control = beat_consistency(onsets_s, &beats_reversed, BEAT_SIGMA_S);
    let amp: Vec<f64> = (0..3)
        .filter_map(|k| {
            let t = std_dev(&axis(truth, k));
            (t > 0.0).then(|| std_dev(&axis(pred, k)) / t)
        })
        .collect();
    let speed_pred = kinematics::mean(&k.speed);
    let speed_truth = kinematics::mean(&truth_kinematics.speed);
    let pairs = |x: &[Angles]| AXIS_PAIRS.map(|(a, b)| pearson(&axis(x, a), &axis(x, b)));
    let (pred_pairs, truth_pairs) = (pairs(pred), pairs(truth));
    let mean3 = |v: [Option<f64>; 3]| -> Option<f64> {
        Some(
            v.iter()
                .map(|x| x.ok_or(()))
                .sum::<Result<f64, ()>>()
                .ok()?
                / 3.0,
        )
    };
    Scores {
        mse: Some(se_std / m),
        rmse_deg: Some((se_deg / m).sqrt()),
        cca,
        cca_control,
        sync_gain: gain(cca, cca_control),
        r: std::array::from_fn(|k| pearson(&axis(pred, k), &axis(truth, k))),
        beat_consistency: beat,
        beat_control,
        beat_gain: gain(beat, beat_control),
        hellinger_speed,
        hellinger_accel,
        jerk_deg_s3: kinematics::mean(&k.jerk),
        stillness_ratio,
        onset_alignment: onset_alignment(pred, speech, &control_shifts(n, seed)),
        amplitude_ratio: median(amp),
        velocity_ratio: match (speed_pred, speed_truth) {
            (Some(p), Some(t)) if t > 0.0 => Some(p / t),
            _ => None,
        },
        speed_deg_s: speed_pred,
        axis_coupling: mean3(pred_pairs.map(|r| r.map(f64::abs))),
        axis_corr_error: mean3(std::array::from_fn(|i| {
            Some((pred_pairs[i]? - truth_pairs[i]?).abs())
        })),
    }
}

/// The axis pairs whose correlations are compared: pitch–yaw, pitch–roll, yaw–roll.
const AXIS_PAIRS: [(usize, usize); 3] = [(0, 1), (0, 2), (1, 2)];

/// Scores that are ratios of the prediction's liveliness to the speaker's (1 = as lively):
/// averaged geometrically, since a mean of ratios is dominated by the clips whose denominator
/// is smallest (a nearly still speaker makes any moving prediction look many times too
/// lively). The stillness and onset ratios can be 0 on a clip and stay arithmetic.
const RATIOS: [&str; 2] = ["amplitude_ratio", "velocity_ratio"];

/// The values of score `i` over clips, on the scale they are averaged on (log for ratios, so a
/// ratio of 0 — a still head — makes the geometric mean 0).
fn averaged_values(all: &[Scores], i: usize) -> (Vec<f64>, bool) {
    let ratio = RATIOS.contains(&SCORE_NAMES[i]);
    let v = all
        .iter()
        .filter_map(|s| s.values()[i])
        .filter(|v| !ratio || *v >= 0.0)
        .map(|v| if ratio { v.ln() } else { v })
        .collect();
    (v, ratio)
}

/// Mean of each score over clips, skipping undefined values; ratios geometrically.
pub fn average(all: &[Scores]) -> Scores {
    Scores::from_values(std::array::from_fn(|i| {
        let (v, ratio) = averaged_values(all, i);
        kinematics::mean(&v).map(|m| if ratio { m.exp() } else { m })
    }))
}

/// Standard error of each mean over clips (sample deviation / √n; `None` below 2 clips); for
/// ratios that of the geometric mean (delta method: mean × standard error of the logs).
pub fn standard_error(all: &[Scores]) -> Scores {
    Scores::from_values(std::array::from_fn(|i| {
        let (v, ratio) = averaged_values(all, i);
        if v.len() < 2 {
            return None;
        }
        let n = v.len() as f64;
        let m = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
        let se = (var / n).sqrt();
        let se = if ratio { m.exp() * se } else { se };
        se.is_finite().then_some(se)
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wave(n: usize, f: f32, phase: f32) -> Vec<Angles> {
        (0..n)
            .map(|i| {
                let t = i as f32 / 100.0;
                [
                    (f * t + phase).sin() * 3.0,
                    (0.7 * f * t).cos() * 2.0,
                    (1.3 * f * t + 1.0).sin(),
                ]
            })
            .collect()
    }

    #[test]
    fn a_perfect_prediction_scores_perfectly_and_beats_its_control() {
        let truth = wave(3000, 1.1, 0.0);
        let valid = vec![true; 3000];
        let speech = vec![true; 3000];
        let r = Reference::from_parts(&truth, &valid, speech, vec![1.0, 5.0, 20.0], [1.0; 3]);
        let s = score(&truth, &r, 1);
        assert_eq!(s.mse, Some(0.0));
        assert!((s.cca.expect("cca") - 1.0).abs() < 1e-9);
        assert!(s.cca_control.expect("control") < 0.9);
        assert!(s.sync_gain.expect("gain") > 0.1);
        assert_eq!(s.hellinger_speed, Some(0.0));
        assert_eq!(s.hellinger_accel, Some(0.0));
        assert!((s.velocity_ratio.expect("speed") - 1.0).abs() < 1e-9);
        assert!(s.r.iter().all(|r| (r.expect("r") - 1.0).abs() < 1e-9));
        assert!((s.amplitude_ratio.expect("amp") - 1.0).abs() < 1e-9);
    }

    #[test]
    fn a_constant_prediction_has_no_cca_and_unit_mse_in_standard_units() {
        let truth = wave(1000, 2.0, 0.3);
        let still = vec![[0.0; 3]; 1000];
        let valid = vec![true; 1000];
        let std: [f32; 3] = std::array::from_fn(|k| {
            std_dev(&truth.iter().map(|a| f64::from(a[k])).collect::<Vec<_>>()) as f32
        });
        let r = Reference::from_parts(&truth, &valid, vec![true; 1000], vec![], std);
        let s = score(&still, &r, 1);
        assert_eq!(s.cca, None);
        assert!((s.mse.expect("mse") - 1.0).abs() < 0.02, "{:?}", s.mse);
        assert_eq!(s.velocity_ratio, Some(0.0));
        assert_eq!(s.beat_consistency, None, "no onsets");
        assert!(
            s.hellinger_speed.expect("speed") > 0.9,
            "a still head moves unlike a real one"
        );
    }

    #[test]
    fn stillness_ratio_sees_motion_only_in_speech() {
        let n = 2000;
        let speech: Vec<bool> = (0..n).map(|i| (i / 200) % 2 == 0).collect();
        let moving: Vec<Angles> = (0..n)
            .map(|i| {
                if speech[i] {
                    [((i as f32) * 0.2).sin(), 0.0, 0.0]
                } else {
                    [0.0; 3]
                }
            })
            .collect();
        let valid = vec![true; n];
        let r = Reference::from_parts(&moving, &valid, speech, vec![], [1.0; 3]);
        let s = score(&moving, &r, 2);
        assert!(s.stillness_ratio.expect("ratio") < 0.1);
    }

    /// Mean and standard error of a sample.
    fn mean_se(v: &[f64]) -> (f64, f64) {
        let n = v.len() as f64;
        let m = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
        (m, (var / n).sqrt())
    }

    #[test]
    fn smooth_random_curves_gain_nothing_over_the_control() {
        // Two independent 1 s-smoothed random curves per trial, on 5 s clips (where the
        // circular-shift control was most biased), and onsets at random times.
        let (n, trials) = (500, 400);
        let (lo, hi) = ([-5.0; 3], [5.0; 3]);
        let (mut sync, mut beat, mut circular) = (vec![], vec![], vec![]);
        let valid = vec![true; n];
        for t in 0..trials {
            let pred = super::super::baselines::random(n, lo, hi, 100, 2 * t);
            let truth = super::super::baselines::random(n, lo, hi, 100, 2 * t + 1);
            let onsets: Vec<f64> =
                super::super::baselines::random(n / 50, [0.0; 3], [5.0; 3], 0, t)
                    .iter()
                    .map(|a| f64::from(a[0]))
                    .collect();
            let r = Reference::from_parts(&truth, &valid, vec![true; n], onsets, [1.0; 3]);
            let s = score(&pred, &r, t);
            sync.push(s.sync_gain.expect("gain"));
            beat.push(s.beat_gain.expect("beat gain"));
            let cca = s.cca.expect("cca");
            let shifted = cca_on_valid(|i| pred[(i + n / 2) % n], &truth, &valid).expect("cca");
            circular.push(cca - shifted);
        }
        let (m, se) = mean_se(&sync);
        assert!(m.abs() < 2.5 * se, "sync gain {m:.4} ± {se:.4}");
        let (m, se) = mean_se(&beat);
        assert!(m.abs() < 2.5 * se, "beat gain {m:.4} ± {se:.4}");
        // The control this replaced would have credited the curves with sync.
        let (m, se) = mean_se(&circular);
        assert!(m > 4.0 * se, "circular-shift gain {m:.4} ± {se:.4}");
    }

    #[test]
    fn ratios_average_geometrically_and_the_rest_arithmetically() {
        let clip = |ratio: f64, cca: f64| Scores {
            amplitude_ratio: Some(ratio),
            cca: Some(cca),
            ..Scores::default()
        };
        let all = [clip(4.0, 0.2), clip(0.25, 0.4)];
        let m = average(&all);
        assert!((m.amplitude_ratio.expect("ratio") - 1.0).abs() < 1e-12);
        assert!((m.cca.expect("cca") - 0.3).abs() < 1e-12);
        assert!(standard_error(&all).cca.expect("se") > 0.0);
    }

    #[test]
    fn speech_detection_follows_energy_with_hangover() {
        let e: Vec<f32> = (0..100)
            .map(|i| if (40..60).contains(&i) { 20.0 } else { 5.0 })
            .collect();
        let s = speech_frames(&e);
        assert!(!s[30] && s[36] && s[50] && s[64] && !s[70]);
    }
}
