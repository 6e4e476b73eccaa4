//! Fréchet distance of windowed motion statistics, generated against real, with no pairing of
//! clips: does the method move *like* heads move, whatever it is paired with?
//!
//! Each clip is cut into 2 s windows (hop 1 s) at the tracker's 25 Hz, keeping the windows
//! where the real track is valid throughout. Per window and axis: the window's mean angle
//! relative to the clip's mean (drift), log standard deviation, log mean speed and the log
//! power in four bands of the window's spectrum (0.5, 1–1.5, 2–3.5 and 4–12.5 Hz, Hann window,
//! mean removed): 21 statistics. The statistics are standardised with the real windows' mean
//! and deviation, then the Fréchet (2-Wasserstein) distance of the two Gaussians fitted to the
//! windows, ‖μ₁−μ₂‖² + Tr(Σ₁+Σ₂−2(Σ₁^½Σ₂Σ₁^½)^½), as FID/FGD compute it (checked against
//! `scipy.linalg.sqrtm` in `tests/metrics.rs`). FGD uses an autoencoder's features; nod uses
//! these explicit ones so the number can be read.

use super::kinematics::STEP;
use crate::corpus::Angles;
use nalgebra::{DMatrix, DVector};

/// Samples (25 Hz) per window.
const WINDOW: usize = 50;
/// Samples between windows.
const HOP: usize = 25;
/// Statistics per window.
pub const DIM: usize = 21;
/// DFT bins (0.5 Hz each) of the four bands.
const BANDS: [(usize, usize); 4] = [(1, 1), (2, 3), (4, 7), (8, 25)];

/// The statistics of every full-valid window of one clip.
pub fn window_stats(x: &[Angles], valid: &[bool]) -> Vec<[f64; DIM]> {
    let n = x.len().min(valid.len());
    let samples: Vec<Option<[f64; 3]>> = (0..n)
        .step_by(STEP)
        .map(|i| valid[i].then(|| std::array::from_fn(|k| f64::from(x[i][k]))))
        .collect();
    let present: Vec<[f64; 3]> = samples.iter().flatten().copied().collect();
    if present.is_empty() {
        return vec![];
    }
    let clip_mean: [f64; 3] =
        std::array::from_fn(|k| present.iter().map(|s| s[k]).sum::<f64>() / present.len() as f64);
    let hann: Vec<f64> = (0..WINDOW)
        .map(|i| 0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / WINDOW as f64).cos())
        .collect();
    let mut out = Vec::new();
    let mut start = 0;
    while start + WINDOW <= samples.len() {
        let w: Option<Vec<[f64; 3]>> = samples[start..start + WINDOW].iter().copied().collect();
        start += HOP;
        let Some(w) = w else { continue };
        let mut f = [0.0; DIM];
        for k in 0..3 {
            let v: Vec<f64> = w.iter().map(|s| s[k]).collect();
            let m = v.iter().sum::<f64>() / WINDOW as f64;
            let var = v.iter().map(|a| (a - m).powi(2)).sum::<f64>() / WINDOW as f64;
            let speed = v.windows(2).map(|p| (p[1] - p[0]).abs()).sum::<f64>()
                / ((WINDOW - 1) as f64 * super::kinematics::DT_S);
            f[k] = m - clip_mean[k];
            f[3 + k] = (var.sqrt() + 0.01).ln();
            f[6 + k] = (speed + 0.1).ln();
            let power = |bin: usize| -> f64 {
                let (mut re, mut im) = (0.0, 0.0);
                for (i, a) in v.iter().enumerate() {
                    let phase = std::f64::consts::TAU * (bin * i) as f64 / WINDOW as f64;
                    re += (a - m) * hann[i] * phase.cos();
                    im -= (a - m) * hann[i] * phase.sin();
                }
                (re * re + im * im) / WINDOW as f64
            };
            for (b, (lo, hi)) in BANDS.iter().enumerate() {
                f[9 + 4 * k + b] = ((*lo..=*hi).map(power).sum::<f64>() + 1e-4).ln();
            }
        }
        out.push(f);
    }
    out
}

fn mean_cov(rows: &[[f64; DIM]]) -> (DVector<f64>, DMatrix<f64>) {
    let n = rows.len() as f64;
    let mean = DVector::from_fn(DIM, |d, _| rows.iter().map(|r| r[d]).sum::<f64>() / n);
    let mut cov = DMatrix::zeros(DIM, DIM);
    for r in rows {
        let c = DVector::from_fn(DIM, |d, _| r[d] - mean[d]);
        cov += &c * c.transpose();
    }
    (mean, cov / (n - 1.0).max(1.0))
}

/// Square root of a symmetric positive semi-definite matrix (negative eigenvalues from
/// rounding are taken as 0).
fn sqrt_psd(m: &DMatrix<f64>) -> DMatrix<f64> {
    let e = m.clone().symmetric_eigen();
    let root = DMatrix::from_diagonal(&e.eigenvalues.map(|v| v.max(0.0).sqrt()));
    &e.eigenvectors * root * e.eigenvectors.transpose()
}

/// Fréchet distance between Gaussians fitted to `a` and `b` (at least 2 rows each).
pub fn frechet_distance(a: &[[f64; DIM]], b: &[[f64; DIM]]) -> Option<f64> {
    if a.len() < 2 || b.len() < 2 {
        return None;
    }
    let (ma, ca) = mean_cov(a);
    let (mb, cb) = mean_cov(b);
    let ra = sqrt_psd(&ca);
    let inner = &ra * &cb * &ra;
    let cross = sqrt_psd(&((&inner + inner.transpose()) * 0.5)).trace();
    let d = (ma - mb).norm_squared() + ca.trace() + cb.trace() - 2.0 * cross;
    d.is_finite().then_some(d.max(0.0))
}

/// [`frechet_distance`] after standardising both sets with `real`'s mean and deviation.
pub fn standardised_frechet(generated: &[[f64; DIM]], real: &[[f64; DIM]]) -> Option<f64> {
    if real.len() < 2 {
        return None;
    }
    let (m, c) = mean_cov(real);
    let scale = |rows: &[[f64; DIM]]| -> Vec<[f64; DIM]> {
        rows.iter()
            .map(|r| std::array::from_fn(|d| (r[d] - m[d]) / c[(d, d)].sqrt().max(1e-9)))
            .collect()
    };
    frechet_distance(&scale(generated), &scale(real))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(seed: u64, n: usize, shift: f64) -> Vec<[f64; DIM]> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                std::array::from_fn(|_| {
                    s = s
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    ((s >> 11) as f64 / (1u64 << 53) as f64) + shift
                })
            })
            .collect()
    }

    #[test]
    fn the_same_set_is_at_zero_and_a_shift_adds_its_square() {
        let a = rows(1, 300, 0.0);
        assert!(frechet_distance(&a, &a).expect("fd") < 1e-6);
        let b: Vec<[f64; DIM]> = a.iter().map(|r| r.map(|v| v + 0.5)).collect();
        let d = frechet_distance(&a, &b).expect("fd");
        assert!((d - 0.25 * DIM as f64).abs() < 1e-6, "{d}");
        assert_eq!(frechet_distance(&a[..1], &b), None);
    }

    #[test]
    fn windows_need_a_valid_track_throughout() {
        let x: Vec<Angles> = (0..1000)
            .map(|i| [(i as f32 * 0.01).sin(), 0.0, 0.0])
            .collect();
        assert_eq!(window_stats(&x, &[true; 1000]).len(), 9);
        let mut valid = vec![true; 1000];
        valid[500] = false;
        assert!(window_stats(&x, &valid).len() < 9);
        assert!(window_stats(&x, &[false; 1000]).is_empty());
    }
}
