//! A classifier two-sample test: can a classifier tell a method's motion from a person's,
//! window by window? 0.5 is motion a classifier cannot tell from the real; 1.0 is motion any
//! viewer could pick out. The number the other measures cannot give: one signal driving three
//! joints, a metronome, a head that never rests all show here whatever the per-clip scores.
//!
//! Both motions are taken alike: at the tracker's 25 Hz (every 4th 100 Hz frame), each clip's
//! valid stretches low-passed at [`LOWPASS_HZ`] (by FFT: the spectrum above is zeroed), then
//! cut into 4 s windows (hop 2 s) valid throughout. Per window ([`DIM`] statistics): per axis
//! the log standard deviation, log mean |speed|, log mean |acceleration| and the log power in
//! three bands under 3 Hz; the share of samples where the head is still (speed under
//! [`STILL_DEG_S`]); the three pairwise correlations between the axes.
//!
//! The classifier is bagged decision trees (smartcore's trees; each on a bootstrap of the rows
//! and half of the statistics, as scikit-learn's `BaggingClassifier(max_features=0.5)`), its
//! score a window's share of votes. Cross-validated by clip ([`FOLDS`] folds, a clip's windows
//! of both kinds in the same fold), the AUC over every out-of-fold score.

use crate::corpus::Angles;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use realfft::RealFftPlanner;
use smartcore::linalg::basic::matrix::DenseMatrix;
use smartcore::tree::decision_tree_classifier::{
    DecisionTreeClassifier, DecisionTreeClassifierParameters,
};

/// 100 Hz frames per 25 Hz sample.
const STEP: usize = super::kinematics::STEP;
/// Seconds per 25 Hz sample.
const DT_S: f64 = super::kinematics::DT_S;
/// Samples per window (4 s) and between windows (2 s).
const WINDOW: usize = 100;
const HOP: usize = 50;
/// The low-pass corner, Hz: motion above it is tracker noise or jitter, not what a viewer
/// reads as the head's movement.
pub const LOWPASS_HZ: f64 = 3.0;
/// Speed under which the head is still, °/s.
pub const STILL_DEG_S: f64 = 5.0;
/// Statistics per window.
pub const DIM: usize = 22;
/// The bands' DFT bins (0.25 Hz each over 4 s): 0.25–0.75, 1–1.75 and 2–3 Hz.
const BANDS: [(usize, usize); 3] = [(1, 3), (4, 7), (8, 12)];
/// Cross-validation folds (clips).
pub const FOLDS: usize = 5;
/// Trees in the bag.
const TREES: usize = 60;

/// The statistics of every valid window of one clip's motion (100 Hz, degrees).
pub fn windows(x: &[Angles], valid: &[bool]) -> Vec<[f64; DIM]> {
    let n = x.len().min(valid.len());
    let samples: Vec<Option<[f64; 3]>> = (0..n)
        .step_by(STEP)
        .map(|i| valid[i].then(|| std::array::from_fn(|k| f64::from(x[i][k]))))
        .collect();
    let mut out = Vec::new();
    // Each valid stretch on its own: a gap is not motion.
    let mut i = 0;
    while i < samples.len() {
        let start = i;
        while i < samples.len() && samples[i].is_some() {
            i += 1;
        }
        if i - start >= WINDOW {
            let stretch: Vec<[f64; 3]> = samples[start..i].iter().flatten().copied().collect();
            out.extend(stretch_windows(&lowpass(&stretch)));
        }
        i += 1;
    }
    out
}

/// `x` (25 Hz) with its spectrum above [`LOWPASS_HZ`] zeroed, each axis.
fn lowpass(x: &[[f64; 3]]) -> Vec<[f64; 3]> {
    let n = x.len();
    let mut planner = RealFftPlanner::<f64>::new();
    let (fwd, inv) = (planner.plan_fft_forward(n), planner.plan_fft_inverse(n));
    let keep = (LOWPASS_HZ * n as f64 * DT_S).floor() as usize;
    let mut out = vec![[0.0; 3]; n];
    for k in 0..3 {
        let mut v: Vec<f64> = x.iter().map(|s| s[k]).collect();
        let mut spectrum = fwd.make_output_vec();
        // Lengths match the plans: these cannot fail.
        if fwd.process(&mut v, &mut spectrum).is_err() {
            return x.to_vec();
        }
        for c in spectrum.iter_mut().skip(keep + 1) {
            *c = realfft::num_complex::Complex::new(0.0, 0.0);
        }
        // The inverse takes a real signal's spectrum: its DC (and an even length's Nyquist)
        // bin real, which rounding may have made not quite.
        spectrum[0].im = 0.0;
        if let (0, Some(last)) = (n % 2, spectrum.last_mut()) {
            last.im = 0.0;
        }
        if inv.process(&mut spectrum, &mut v).is_err() {
            return x.to_vec();
        }
        for (o, s) in out.iter_mut().zip(&v) {
            o[k] = s / n as f64;
        }
    }
    out
}

/// The windows of one low-passed valid stretch.
fn stretch_windows(x: &[[f64; 3]]) -> Vec<[f64; DIM]> {
    let mut planner = RealFftPlanner::<f64>::new();
    let fft = planner.plan_fft_forward(WINDOW);
    let mut out = Vec::new();
    let mut start = 0;
    while start + WINDOW <= x.len() {
        let w = &x[start..start + WINDOW];
        start += HOP;
        let mut f = [0.0; DIM];
        let mut centred = [[0.0; WINDOW]; 3];
        for k in 0..3 {
            let v: Vec<f64> = w.iter().map(|s| s[k]).collect();
            let m = v.iter().sum::<f64>() / WINDOW as f64;
            for (c, a) in centred[k].iter_mut().zip(&v) {
                *c = a - m;
            }
            let var = centred[k].iter().map(|a| a * a).sum::<f64>() / WINDOW as f64;
            let speed: Vec<f64> = v.windows(2).map(|p| (p[1] - p[0]) / DT_S).collect();
            let accel: Vec<f64> = speed.windows(2).map(|p| (p[1] - p[0]) / DT_S).collect();
            let mean_abs = |s: &[f64]| s.iter().map(|a| a.abs()).sum::<f64>() / s.len() as f64;
            f[6 * k] = (var.sqrt() + 0.01).ln();
            f[6 * k + 1] = (mean_abs(&speed) + 0.1).ln();
            f[6 * k + 2] = (mean_abs(&accel) + 1.0).ln();
            let mut buf = centred[k].to_vec();
            let mut spectrum = fft.make_output_vec();
            if fft.process(&mut buf, &mut spectrum).is_ok() {
                for (b, (lo, hi)) in BANDS.iter().enumerate() {
                    let p: f64 = spectrum[*lo..=*hi].iter().map(|c| c.norm_sqr()).sum();
                    f[6 * k + 3 + b] = (p / WINDOW as f64 + 1e-4).ln();
                }
            }
        }
        let still = w
            .windows(2)
            .filter(|p| {
                let d: f64 = (0..3).map(|k| (p[1][k] - p[0][k]).powi(2)).sum();
                d.sqrt() / DT_S < STILL_DEG_S
            })
            .count();
        f[18] = still as f64 / (WINDOW - 1) as f64;
        for (j, (a, b)) in [(0, 1), (0, 2), (1, 2)].into_iter().enumerate() {
            f[19 + j] = correlation(&centred[a], &centred[b]);
        }
        out.push(f);
    }
    out
}

/// Pearson r of two centred series (0 when either is flat).
fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let ab: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let aa: f64 = a.iter().map(|x| x * x).sum();
    let bb: f64 = b.iter().map(|y| y * y).sum();
    if aa <= 1e-12 || bb <= 1e-12 {
        0.0
    } else {
        ab / (aa * bb).sqrt()
    }
}

/// The area under the ROC curve of `scores` for telling `positive` from the rest: the
/// probability that a positive scores above a negative, ties counted half (Mann–Whitney, with
/// average ranks; as scikit-learn's `roc_auc_score`). None without both kinds.
pub fn auc(scores: &[f64], positive: &[bool]) -> Option<f64> {
    let mut order: Vec<usize> = (0..scores.len()).collect();
    order.sort_by(|&a, &b| scores[a].total_cmp(&scores[b]));
    let mut rank_sum = 0.0;
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && scores[order[j + 1]] == scores[order[i]] {
            j += 1;
        }
        // Ranks i+1 ..= j+1, averaged over the tie.
        let rank = (i + j) as f64 / 2.0 + 1.0;
        rank_sum += order[i..=j].iter().filter(|&&k| positive[k]).count() as f64 * rank;
        i = j + 1;
    }
    let pos = positive.iter().filter(|p| **p).count() as f64;
    let neg = positive.len() as f64 - pos;
    (pos > 0.0 && neg > 0.0).then(|| (rank_sum - pos * (pos + 1.0) / 2.0) / (pos * neg))
}

/// Per clip, the windows of the real motion and of the method's.
pub type ClipWindows = (Vec<[f64; DIM]>, Vec<[f64; DIM]>);

/// The cross-validated AUC of telling the method's windows from the real ones, `clips` in
/// fold order (clip i in fold i mod [`FOLDS`]); None with fewer than two clips with windows.
pub fn test(clips: &[ClipWindows], seed: u64) -> Option<f64> {
    let used: Vec<&ClipWindows> = clips
        .iter()
        .filter(|(r, m)| !r.is_empty() && !m.is_empty())
        .collect();
    if used.len() < 2 {
        return None;
    }
    let folds = FOLDS.min(used.len());
    let (mut scores, mut positive) = (Vec::new(), Vec::new());
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for f in 0..folds {
        let (mut x, mut y) = (Vec::new(), Vec::new());
        let (mut test_x, mut test_y) = (Vec::new(), Vec::new());
        for (i, (real, method)) in used.iter().enumerate() {
            let (xs, ys) = match i % folds == f {
                true => (&mut test_x, &mut test_y),
                false => (&mut x, &mut y),
            };
            for w in real.iter() {
                xs.push(w.to_vec());
                ys.push(false);
            }
            for w in method.iter() {
                xs.push(w.to_vec());
                ys.push(true);
            }
        }
        let votes = bagged_votes(&x, &y, &test_x, &mut rng)?;
        scores.extend(votes);
        positive.extend(test_y);
    }
    auc(&scores, &positive)
}

/// Each test row's share of [`TREES`] trees voting it positive, each tree fitted on a
/// bootstrap of the training rows and a random half of the statistics.
fn bagged_votes(
    x: &[Vec<f64>],
    y: &[bool],
    test_x: &[Vec<f64>],
    rng: &mut ChaCha8Rng,
) -> Option<Vec<f64>> {
    if !(y.iter().any(|p| *p) && y.iter().any(|p| !*p)) || test_x.is_empty() {
        return None;
    }
    let mut votes = vec![0.0; test_x.len()];
    let take = DIM / 2;
    for _ in 0..TREES {
        // A random half of the statistics (partial Fisher–Yates), sorted for locality.
        let mut features: Vec<usize> = (0..DIM).collect();
        for i in 0..take {
            let j = i + (rng.next_u64() as usize) % (DIM - i);
            features.swap(i, j);
        }
        let mut features = features[..take].to_vec();
        features.sort_unstable();
        let rows: Vec<usize> = (0..x.len())
            .map(|_| (rng.next_u64() as usize) % x.len())
            .collect();
        let labels: Vec<u32> = rows.iter().map(|&r| u32::from(y[r])).collect();
        // A bootstrap of one class only teaches nothing: skipped (it does not vote).
        if !(labels.contains(&0) && labels.contains(&1)) {
            continue;
        }
        let pick = |r: &Vec<f64>| features.iter().map(|&c| r[c]).collect::<Vec<f64>>();
        let train = DenseMatrix::from_2d_vec(&rows.iter().map(|&r| pick(&x[r])).collect()).ok()?;
        let tree = DecisionTreeClassifier::fit(
            &train,
            &labels,
            DecisionTreeClassifierParameters::default(),
        )
        .ok()?;
        let test = DenseMatrix::from_2d_vec(&test_x.iter().map(pick).collect()).ok()?;
        let said: Vec<u32> = tree.predict(&test).ok()?;
        for (v, s) in votes.iter_mut().zip(said) {
            *v += f64::from(s);
        }
    }
    Some(votes.into_iter().map(|v| v / TREES as f64).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auc_counts_ties_half_and_needs_both_kinds() {
        assert_eq!(
            auc(&[0.1, 0.4, 0.35, 0.8], &[false, false, true, true]),
            Some(0.75)
        );
        assert_eq!(auc(&[0.5, 0.5], &[false, true]), Some(0.5));
        assert_eq!(auc(&[1.0, 0.0], &[false, true]), Some(0.0));
        assert_eq!(auc(&[0.3, 0.2], &[true, true]), None);
    }

    /// A head that turns and nods with one signal (the axes in lockstep), against a head whose
    /// axes move apart: the test tells them apart; the real motion against itself, not.
    #[test]
    fn lockstep_motion_is_told_from_independent_axes_and_the_real_from_itself_is_not() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut noise = move || (rng.next_u64() as f64 / u64::MAX as f64) - 0.5;
        let clip = |lockstep: bool, noise: &mut dyn FnMut() -> f64| -> Vec<Angles> {
            // A smoothed random walk per axis at 25 Hz, each sample held for four 100 Hz
            // frames: 40 s.
            let mut a = [0.0f32; 3];
            let mut v = [0.0f32; 3];
            (0..1000)
                .flat_map(|_| {
                    let shared = noise() as f32;
                    for k in 0..3 {
                        let kick = if lockstep { shared } else { noise() as f32 };
                        v[k] = 0.97 * v[k] + 0.2 * kick;
                        a[k] = 0.95 * a[k] + v[k];
                    }
                    [a; 4]
                })
                .collect()
        };
        let valid = vec![true; 4000];
        let clips: Vec<ClipWindows> = (0..8)
            .map(|_| {
                let real = windows(&clip(false, &mut noise), &valid);
                let method = windows(&clip(true, &mut noise), &valid);
                (real, method)
            })
            .collect();
        assert!(clips.iter().all(|(r, m)| r.len() >= 15 && m.len() >= 15));
        let told = test(&clips, 1).expect("an AUC");
        assert!(told > 0.9, "lockstep told apart: AUC {told}");
        let same: Vec<ClipWindows> = clips.iter().map(|(r, _)| (r.clone(), r.clone())).collect();
        // The same windows under both labels reach the same leaves: every score tied.
        assert_eq!(test(&same, 1), Some(0.5));
    }
}
