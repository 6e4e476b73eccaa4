//! Maximum-likelihood parameter generation with dynamic features (Tokuda et al. 2000): the
//! smooth trajectory c whose static, Δ and ΔΔ features are most likely under per-frame
//! Gaussians — (Wᵀ U⁻¹ W) c = Wᵀ U⁻¹ μ, W the stacked windows, U the diagonal variances. The
//! windows are HTS's: static [1], Δ [−½, 0, ½], ΔΔ [1, −2, 1]; a window reaching past either end
//! of the sequence loses its outside taps (as a zero-padded signal would). WᵀU⁻¹W is banded
//! (two diagonals either side), so the solve is a banded LDLᵀ in O(T).

/// The windows: offsets −1, 0, +1.
const WINDOWS: [[f64; 3]; 3] = [[0.0, 1.0, 0.0], [-0.5, 0.0, 0.5], [1.0, -2.0, 1.0]];

/// Per frame, the means and variances of (static, Δ, ΔΔ) of one dimension.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameGaussian {
    /// Means of static, Δ, ΔΔ.
    pub mean: [f64; 3],
    /// Variances of static, Δ, ΔΔ (positive).
    pub var: [f64; 3],
}

/// The generated trajectory of one dimension (`None` for an empty input or a non-positive
/// variance).
pub fn generate(frames: &[FrameGaussian]) -> Option<Vec<f64>> {
    let mut work = Workspace::with_capacity(frames.len());
    let mut out = vec![0.0; frames.len()];
    work.solve(frames, &mut out).then_some(out)
}

/// Buffers of the banded solve, allocated once: [`Workspace::solve`] allocates nothing for
/// inputs up to its capacity (the streaming decoder calls it every frame).
#[derive(Debug, Clone)]
pub struct Workspace {
    /// P = WᵀU⁻¹W in band form: p[t][k] = P[t][t + k], k = 0..=2.
    p: Vec<[f64; 3]>,
    /// The diagonal of the LDLᵀ factorisation.
    d: Vec<f64>,
    /// l[t][k-1] = L[t][t - k].
    l: Vec<[f64; 2]>,
}

impl Workspace {
    /// Buffers for up to `frames` frames (more grow them).
    pub fn with_capacity(frames: usize) -> Self {
        Self {
            p: Vec::with_capacity(frames),
            d: Vec::with_capacity(frames),
            l: Vec::with_capacity(frames),
        }
    }

    /// Writes the trajectory of `frames` into `out` (its first `frames.len()` values); false
    /// (and `out` unspecified) for an empty input, a non-positive variance, or an `out` too
    /// short.
    pub fn solve(&mut self, frames: &[FrameGaussian], out: &mut [f64]) -> bool {
        let n = frames.len();
        if n == 0
            || out.len() < n
            || frames
                .iter()
                .any(|f| f.var.iter().any(|v| v.is_nan() || *v <= 0.0))
        {
            return false;
        }
        let (p, d, l) = (&mut self.p, &mut self.d, &mut self.l);
        p.clear();
        p.resize(n, [0.0; 3]);
        d.clear();
        d.resize(n, 0.0);
        l.clear();
        l.resize(n, [0.0; 2]);
        // r = WᵀU⁻¹μ, built in `out`.
        let r = &mut out[..n];
        r.fill(0.0);
        for (t, f) in frames.iter().enumerate() {
            for (w, win) in WINDOWS.iter().enumerate() {
                let prec = 1.0 / f.var[w];
                // Taps of this window at frame t that fall inside the sequence.
                let mut taps = [(0usize, 0.0f64); 3];
                let mut count = 0;
                for (k, &a) in win.iter().enumerate() {
                    let i = t as isize + k as isize - 1;
                    if a != 0.0 && (0..n as isize).contains(&i) {
                        taps[count] = (i as usize, a);
                        count += 1;
                    }
                }
                for &(i, a) in &taps[..count] {
                    r[i] += a * prec * f.mean[w];
                    for &(j, b) in &taps[..count] {
                        if j >= i {
                            p[i][j - i] += a * b * prec;
                        }
                    }
                }
            }
        }
        // Banded LDLᵀ: P = L D Lᵀ with L unit lower triangular of bandwidth 2.
        for t in 0..n {
            let mut dt = p[t][0];
            for k in 1..=2.min(t) {
                dt -= l[t][k - 1].powi(2) * d[t - k];
            }
            if dt.is_nan() || dt <= 0.0 {
                return false;
            }
            d[t] = dt;
            for k in 1..=2 {
                if t + k >= n {
                    break;
                }
                // L[t+k][t] = (P[t][t+k] − Σ_{m} L[t+k][m] D[m] L[t][m]) / D[t], m < t in band.
                let mut v = p[t][k];
                if k == 1 && t >= 1 {
                    v -= l[t + 1][1] * d[t - 1] * l[t][0];
                }
                l[t + k][k - 1] = v / dt;
            }
        }
        // Forward (L y = r), diagonal, backward (Lᵀ c = z), in place.
        let y = r;
        for t in 0..n {
            for k in 1..=2.min(t) {
                y[t] -= l[t][k - 1] * y[t - k];
            }
        }
        for t in 0..n {
            y[t] /= d[t];
        }
        for t in (0..n).rev() {
            for k in 1..=2 {
                if t + k < n {
                    y[t] -= l[t + k][k - 1] * y[t + k];
                }
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_means_with_zero_dynamics_give_the_constant() {
        let f = FrameGaussian {
            mean: [2.5, 0.0, 0.0],
            var: [1.0, 1.0, 1.0],
        };
        let c = generate(&vec![f; 50]).expect("solve");
        // The edges lose taps, so only the interior is exactly the constant.
        assert!(c[5..45].iter().all(|v| (v - 2.5).abs() < 0.05), "{c:?}");
        assert_eq!(generate(&[]), None);
        let bad = FrameGaussian {
            mean: [0.0; 3],
            var: [1.0, 0.0, 1.0],
        };
        assert_eq!(generate(&[bad; 4]), None);
    }

    #[test]
    fn a_step_in_the_static_means_comes_out_smooth() {
        let frames: Vec<FrameGaussian> = (0..60)
            .map(|t| FrameGaussian {
                mean: [if t < 30 { 0.0 } else { 10.0 }, 0.0, 0.0],
                var: [1.0, 0.5, 0.5],
            })
            .collect();
        let c = generate(&frames).expect("solve");
        let max_step = c
            .windows(2)
            .map(|w| (w[1] - w[0]).abs())
            .fold(0.0, f64::max);
        assert!(max_step < 3.0, "smooth: largest step {max_step}");
        assert!(c[10] < 2.0 && c[50] > 8.0, "{c:?}");
    }
}
