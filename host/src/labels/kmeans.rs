//! k-means of head poses: k-means++ seeding (Arthur & Vassilvitskii 2007, seeded ChaCha8), then
//! Lloyd's iterations until no point changes cluster. Checked against scikit-learn's `KMeans`
//! from the same initial centroids (`tests/labels.rs`, fixture script beside it).
//!
//! Written here rather than taken from `linfa-clustering`: that crate brings its own ndarray
//! and linfa stack for 60 lines of arithmetic on 3-D points.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

/// Most Lloyd iterations (scikit-learn's default).
pub const MAX_ITERATIONS: usize = 300;

fn dist2(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum()
}

/// The index of the centroid nearest `p` (the first on ties, as scikit-learn).
pub fn nearest(p: &[f64; 3], centroids: &[[f64; 3]]) -> usize {
    let mut best = (0, f64::INFINITY);
    for (i, c) in centroids.iter().enumerate() {
        let d = dist2(p, c);
        if d < best.1 {
            best = (i, d);
        }
    }
    best.0
}

/// k-means++ initial centroids: the first uniformly, each next with probability proportional
/// to the squared distance to the nearest chosen one. Fewer than `k` distinct points give as
/// many centroids as there are distinct points.
pub fn seed_plus_plus(points: &[[f64; 3]], k: usize, seed: u64) -> Vec<[f64; 3]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut unit = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
    let Some(first) = points.get((unit() * points.len() as f64) as usize) else {
        return vec![];
    };
    let mut centroids = vec![*first];
    let mut d: Vec<f64> = points.iter().map(|p| dist2(p, first)).collect();
    while centroids.len() < k {
        let total: f64 = d.iter().sum();
        if total <= 0.0 {
            break;
        }
        let mut target = unit() * total;
        let mut pick = points.len() - 1;
        for (i, w) in d.iter().enumerate() {
            if target < *w {
                pick = i;
                break;
            }
            target -= w;
        }
        let c = points[pick];
        centroids.push(c);
        for (di, p) in d.iter_mut().zip(points) {
            *di = di.min(dist2(p, &c));
        }
    }
    centroids
}

/// Lloyd's iterations from `init`: the final centroids and each point's cluster. A cluster that
/// loses every point keeps its centroid.
pub fn lloyd(points: &[[f64; 3]], init: &[[f64; 3]]) -> (Vec<[f64; 3]>, Vec<usize>) {
    let mut centroids = init.to_vec();
    let mut labels: Vec<usize> = points.iter().map(|p| nearest(p, &centroids)).collect();
    for _ in 0..MAX_ITERATIONS {
        let mut sum = vec![[0.0f64; 3]; centroids.len()];
        let mut count = vec![0usize; centroids.len()];
        for (p, &l) in points.iter().zip(&labels) {
            for k in 0..3 {
                sum[l][k] += p[k];
            }
            count[l] += 1;
        }
        for (c, (s, &n)) in centroids.iter_mut().zip(sum.iter().zip(&count)) {
            if n > 0 {
                *c = s.map(|v| v / n as f64);
            }
        }
        let next: Vec<usize> = points.iter().map(|p| nearest(p, &centroids)).collect();
        if next == labels {
            break;
        }
        labels = next;
    }
    (centroids, labels)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn three_blobs_are_found_from_plus_plus_seeds() {
        let centres = [[-10.0, 0.0, 0.0], [0.0, 10.0, 0.0], [0.0, 0.0, 10.0]];
        let points: Vec<[f64; 3]> = (0..300)
            .map(|i| {
                let c = centres[i % 3];
                let j = (i / 3) as f64;
                [
                    c[0] + (j * 0.37).sin(),
                    c[1] + (j * 0.73).cos(),
                    c[2] + (j * 0.11).sin(),
                ]
            })
            .collect();
        let init = seed_plus_plus(&points, 3, 7);
        assert_eq!(init, seed_plus_plus(&points, 3, 7), "seeded");
        let (c, labels) = lloyd(&points, &init);
        for centre in centres {
            assert!(c.iter().any(|x| dist2(x, &centre) < 1.0), "{c:?}");
        }
        assert!((0..300).all(|i| labels[i] == labels[i % 3]));
        assert_eq!(
            seed_plus_plus(&[[1.0; 3]; 5], 8, 1).len(),
            1,
            "one distinct point"
        );
        assert!(seed_plus_plus(&[], 8, 1).is_empty());
    }
}
