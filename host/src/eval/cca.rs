//! First canonical correlation of two 3-D trajectories: the largest correlation between any
//! linear combination of one and any of the other. Computed as the largest singular value of
//! Lx⁻¹ Sxy Ly⁻ᵀ (Cholesky factors of the covariances), via a Jacobi eigen-solve of the 3×3
//! symmetric matrix MᵀM. Axes without variance are left out; with none left it is undefined.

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
    let sub = |s: &M3, r: &[usize], c: &[usize]| -> Vec<Vec<f64>> {
        r.iter()
            .map(|&i| c.iter().map(|&j| s[i][j]).collect())
            .collect()
    };
    let la = cholesky(&sub(&saa, &ka, &ka))?;
    let lb = cholesky(&sub(&sbb, &kb, &kb))?;
    // M = La⁻¹ Sab Lb⁻ᵀ
    let sab = sub(&sab, &ka, &kb);
    let left = forward_solve(&la, &sab);
    let m_t = forward_solve(&lb, &transpose(&left));
    let m = transpose(&m_t);
    let mtm: Vec<Vec<f64>> = (0..kb.len())
        .map(|i| {
            (0..kb.len())
                .map(|j| (0..ka.len()).map(|k| m[k][i] * m[k][j]).sum())
                .collect()
        })
        .collect();
    let largest = jacobi_eigenvalues(mtm).into_iter().fold(0.0, f64::max);
    Some(largest.max(0.0).sqrt().min(1.0))
}

fn transpose(a: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let (r, c) = (a.len(), a.first().map_or(0, Vec::len));
    (0..c).map(|j| (0..r).map(|i| a[i][j]).collect()).collect()
}

pub(crate) fn cholesky(s: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let n = s.len();
    let mut l = vec![vec![0.0; n]; n];
    for i in 0..n {
        for j in 0..=i {
            let sum: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
            if i == j {
                let d = s[i][i] - sum;
                if d <= 0.0 {
                    return None;
                }
                l[i][j] = d.sqrt();
            } else {
                l[i][j] = (s[i][j] - sum) / l[j][j];
            }
        }
    }
    Some(l)
}

/// Solves L X = B for lower-triangular L.
pub(crate) fn forward_solve(l: &[Vec<f64>], b: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let n = l.len();
    let cols = b.first().map_or(0, Vec::len);
    let mut x = vec![vec![0.0; cols]; n];
    for c in 0..cols {
        for i in 0..n {
            let sum: f64 = (0..i).map(|k| l[i][k] * x[k][c]).sum();
            x[i][c] = (b[i][c] - sum) / l[i][i];
        }
    }
    x
}

/// Eigenvalues of a small symmetric matrix (cyclic Jacobi rotations).
fn jacobi_eigenvalues(mut a: Vec<Vec<f64>>) -> Vec<f64> {
    let n = a.len();
    for _ in 0..100 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i][j] * a[i][j])
            .sum();
        if off < 1e-24 {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                if a[p][q].abs() < 1e-300 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                // A ← Jᵀ A J: rotate columns p, q, then rows p, q.
                for row in a.iter_mut() {
                    let (akp, akq) = (row[p], row[q]);
                    row[p] = c * akp - s * akq;
                    row[q] = s * akp + c * akq;
                }
                let (row_p, row_q) = (a[p].clone(), a[q].clone());
                for (k, (apk, aqk)) in row_p.into_iter().zip(row_q).enumerate() {
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
            }
        }
    }
    (0..n).map(|i| a[i][i]).collect()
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
