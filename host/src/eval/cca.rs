//! First canonical correlation of two 3-D trajectories: the largest correlation between any
//! linear combination of one and any of the other. Computed as the largest singular value of
//! Lx⁻¹ Sxy Ly⁻ᵀ (Cholesky factors of the covariances, nalgebra), via the symmetric
//! eigen-solve of MᵀM. Axes without variance are left out; with none left it is undefined.

use nalgebra::{DMatrix, SymmetricEigen};

type M3 = [[f64; 3]; 3];

/// First canonical correlation of `a` and `b` (same length), or `None` if either is constant.
pub fn first_canonical_correlation(a: &[[f64; 3]], b: &[[f64; 3]]) -> Option<f64> {
    let n = a.len().min(b.len());
    if n < 3 {
        return None;
    }
    let mean = |x: &[[f64; 3]]| -> [f64; 3] {
        let mut m = [0.0; 3];
        for r in &x[..n] {
            for k in 0..3 {
                m[k] += r[k] / n as f64;
            }
        }
        m
    };
    let (ma, mb) = (mean(a), mean(b));
    let cov = |x: &[[f64; 3]], mx: [f64; 3], y: &[[f64; 3]], my: [f64; 3]| -> M3 {
        let mut c = [[0.0; 3]; 3];
        for (rx, ry) in x[..n].iter().zip(&y[..n]) {
            for i in 0..3 {
                for j in 0..3 {
                    c[i][j] += (rx[i] - mx[i]) * (ry[j] - my[j]);
                }
            }
        }
        c
    };
    let (saa, sbb, sab) = (cov(a, ma, a, ma), cov(b, mb, b, mb), cov(a, ma, b, mb));
    // An axis is constant when its spread is rounding noise next to its values (a mean summed
    // in floating point leaves ~1e-16 of residue on a constant).
    let keep = |s: &M3, m: &[f64; 3]| -> Vec<usize> {
        (0..3)
            .filter(|&i| s[i][i] / n as f64 > 1e-18 * (1.0 + m[i] * m[i]))
            .collect()
    };
    let (ka, kb) = (keep(&saa, &ma), keep(&sbb, &mb));
    if ka.is_empty() || kb.is_empty() {
        return None;
    }
    let sub =
        |s: &M3, r: &[usize], c: &[usize]| DMatrix::from_fn(r.len(), c.len(), |i, j| s[r[i]][c[j]]);
    let la = sub(&saa, &ka, &ka).cholesky()?.unpack();
    let lb = sub(&sbb, &kb, &kb).cholesky()?.unpack();
    // M = La⁻¹ Sab Lb⁻ᵀ; its largest singular value is the first canonical correlation.
    let left = la.solve_lower_triangular(&sub(&sab, &ka, &kb))?;
    let m = lb.solve_lower_triangular(&left.transpose())?.transpose();
    let largest = SymmetricEigen::new(m.transpose() * &m)
        .eigenvalues
        .iter()
        .copied()
        .fold(0.0, f64::max);
    Some(largest.max(0.0).sqrt().min(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identical_and_linearly_related_trajectories_correlate_fully() {
        let a: Vec<[f64; 3]> = (0..200)
            .map(|i| {
                let t = f64::from(i) * 0.05;
                [t.sin(), (1.7 * t).cos(), (0.3 * t).sin() * t]
            })
            .collect();
        let b: Vec<[f64; 3]> = a
            .iter()
            .map(|r| [2.0 * r[1] - r[0], 0.5 * r[2], r[0] + 3.0])
            .collect();
        assert!((first_canonical_correlation(&a, &a).expect("cca") - 1.0).abs() < 1e-9);
        assert!((first_canonical_correlation(&a, &b).expect("cca") - 1.0).abs() < 1e-9);
    }

    #[test]
    fn constant_trajectories_have_no_canonical_correlation() {
        let a = vec![[1.0, 2.0, 3.0]; 50];
        // A constant whose summed mean is not exact in binary is still a constant.
        let tenth = vec![[0.1, -7.3, 1e3 / 3.0]; 4001];
        let moving: Vec<[f64; 3]> = (0..4001).map(|i| [f64::from(i).sin(), 0.0, 1.0]).collect();
        assert_eq!(first_canonical_correlation(&tenth, &moving), None);
        let b: Vec<[f64; 3]> = (0..50).map(|i| [f64::from(i), 0.0, 1.0]).collect();
        assert_eq!(first_canonical_correlation(&a, &b), None);
        // One varying axis each: |Pearson r| of those axes.
        let c: Vec<[f64; 3]> = (0..50)
            .map(|i| [0.0, (f64::from(i) * 0.3).sin(), 0.0])
            .collect();
        let r = first_canonical_correlation(&b, &c).expect("cca");
        assert!(r > 0.0 && r < 1.0);
    }
}
