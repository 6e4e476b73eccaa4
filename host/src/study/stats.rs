//! The statistics of a listening test: means, a two-way bootstrap over raters and clips, the
//! Wilcoxon signed-rank test and Holm's correction. Checked against SciPy and NumPy by
//! `tests/fixtures/study/make_stats_fixture.py`.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

/// Ratings of one method, one cell per rater × clip (`None`: that rater did not rate it).
pub type Cells = Vec<Vec<Option<f64>>>;

/// The mean of every rating in `cells` (`None` if there is none).
pub fn mean(cells: &Cells) -> Option<f64> {
    let all: Vec<f64> = cells.iter().flatten().flatten().copied().collect();
    (!all.is_empty()).then(|| all.iter().sum::<f64>() / all.len() as f64)
}

/// A two-sided percentile interval of the mean, `level` (e.g. 0.95), from `resamples`
/// resamples that draw raters and clips with replacement, independently (the two ways a
/// listening test's sample varies: another panel, other sentences). Seeded: the same inputs
/// give the same interval.
pub fn bootstrap_ci(cells: &Cells, level: f64, resamples: usize, seed: u64) -> Option<(f64, f64)> {
    let raters = cells.len();
    let clips = cells.first().map_or(0, Vec::len);
    if raters == 0 || clips == 0 || mean(cells).is_none() || resamples == 0 {
        return None;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut pick = |n: usize| (rng.next_u64() % n as u64) as usize;
    let mut means = Vec::with_capacity(resamples);
    while means.len() < resamples {
        let rs: Vec<usize> = (0..raters).map(|_| pick(raters)).collect();
        let cs: Vec<usize> = (0..clips).map(|_| pick(clips)).collect();
        let (mut sum, mut n) = (0.0, 0usize);
        for &r in &rs {
            for &c in &cs {
                if let Some(v) = cells[r][c] {
                    sum += v;
                    n += 1;
                }
            }
        }
        // A draw of only unrated cells says nothing: drawn again.
        if n > 0 {
            means.push(sum / n as f64);
        }
    }
    means.sort_by(f64::total_cmp);
    let q = |p: f64| means[((p * (means.len() - 1) as f64).round() as usize).min(means.len() - 1)];
    let tail = (1.0 - level) / 2.0;
    Some((q(tail), q(1.0 - tail)))
}

/// A Wilcoxon signed-rank test of paired ratings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wilcoxon {
    /// Pairs that differ (equal pairs are dropped, Wilcoxon's own treatment of zeros).
    pub n: usize,
    /// The smaller of the positive and negative rank sums (SciPy's two-sided statistic).
    pub statistic: f64,
    /// The normal approximation's z of the positive rank sum, with the tie correction.
    pub z: f64,
    /// Two-sided p-value (1 when no pair differs).
    pub p: f64,
}

/// Wilcoxon's signed-rank test of `x` against `y` (paired), two-sided, by the normal
/// approximation with the variance corrected for ties and no continuity correction: SciPy's
/// `wilcoxon(x, y, zero_method="wilcox", correction=False, method="approx")`. Ratings on a
/// 5-point scale are full of ties, where the exact distribution does not apply.
pub fn wilcoxon(x: &[f64], y: &[f64]) -> Wilcoxon {
    let d: Vec<f64> = x
        .iter()
        .zip(y)
        .map(|(a, b)| a - b)
        .filter(|d| *d != 0.0)
        .collect();
    let n = d.len();
    if n == 0 {
        return Wilcoxon {
            n,
            statistic: 0.0,
            z: 0.0,
            p: 1.0,
        };
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| d[a].abs().total_cmp(&d[b].abs()));
    let mut ranks = vec![0.0; n];
    let mut ties = 0.0;
    let mut i = 0;
    while i < n {
        let mut j = i;
        while j + 1 < n && d[order[j + 1]].abs() == d[order[i]].abs() {
            j += 1;
        }
        // Tied magnitudes share the mean of their ranks (1-based).
        let rank = (i + j) as f64 / 2.0 + 1.0;
        for &k in &order[i..=j] {
            ranks[k] = rank;
        }
        let t = (j - i + 1) as f64;
        ties += t * t * t - t;
        i = j + 1;
    }
    let plus: f64 = (0..n).filter(|&k| d[k] > 0.0).map(|k| ranks[k]).sum();
    let total = (n * (n + 1)) as f64 / 2.0;
    let nf = n as f64;
    let mean = nf * (nf + 1.0) / 4.0;
    let var = nf * (nf + 1.0) * (2.0 * nf + 1.0) / 24.0 - ties / 48.0;
    let z = if var > 0.0 {
        (plus - mean) / var.sqrt()
    } else {
        0.0
    };
    Wilcoxon {
        n,
        statistic: plus.min(total - plus),
        z,
        p: (2.0 * normal_sf(z.abs())).min(1.0),
    }
}

/// P(Z > z) for a standard normal Z.
fn normal_sf(z: f64) -> f64 {
    0.5 * statrs::function::erf::erfc(z / std::f64::consts::SQRT_2)
}

/// Holm's step-down adjustment of `p` (family-wise error), in the given order.
pub fn holm(p: &[f64]) -> Vec<f64> {
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&a, &b| p[a].total_cmp(&p[b]));
    let mut out = vec![0.0; m];
    let mut running: f64 = 0.0;
    for (rank, &k) in order.iter().enumerate() {
        running = running.max(((m - rank) as f64 * p[k]).min(1.0));
        out[k] = running;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holm_by_hand() {
        // m = 3, sorted 0.01, 0.03, 0.04: 0.01·3 = 0.03, 0.03·2 = 0.06, 0.04·1 → held at 0.06
        // (the adjusted values never fall).
        let adj = holm(&[0.04, 0.01, 0.03]);
        let want = [0.06, 0.03, 0.06];
        for (a, w) in adj.iter().zip(want) {
            assert!((a - w).abs() < 1e-12, "{adj:?}");
        }
    }

    #[test]
    fn wilcoxon_without_differences_is_no_evidence() {
        let w = wilcoxon(&[3.0, 4.0], &[3.0, 4.0]);
        assert_eq!((w.n, w.p), (0, 1.0));
    }

    #[test]
    fn wilcoxon_ranks_ties_together() {
        // |d| = 1, 1, 2: ranks 1.5, 1.5, 3; all positive → the negative sum, 0, is the statistic.
        let w = wilcoxon(&[2.0, 3.0, 5.0], &[1.0, 2.0, 3.0]);
        assert_eq!((w.n, w.statistic), (3, 0.0));
        assert!(w.z > 0.0 && w.p < 1.0);
    }

    #[test]
    fn a_constant_table_has_a_point_interval() {
        let cells: Cells = vec![vec![Some(4.0); 3]; 4];
        assert_eq!(bootstrap_ci(&cells, 0.95, 200, 1), Some((4.0, 4.0)));
        assert_eq!(mean(&cells), Some(4.0));
        assert_eq!(bootstrap_ci(&vec![vec![None; 2]; 2], 0.95, 10, 1), None);
    }
}
