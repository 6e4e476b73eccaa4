//! How a trajectory moves, whatever it is paired with: speed, acceleration and jerk at the head
//! tracker's 25 Hz, their histograms and the Hellinger distance between them (the GENEA
//! challenges' numerical evaluation), and motion beats (EMAGE/BEAT).
//!
//! The recorded motion is tracked at 25 Hz and linearly interpolated to 100 Hz; derivatives of
//! the interpolation would be zero inside each 40 ms and spike at the knots. So every method
//! is differentiated the same way, on every 4th frame (25 Hz), by central differences of the
//! 3-D angle vector, in degrees per second (²,³), and only where all the frames a difference
//! uses are valid.

use crate::corpus::Angles;

/// 100 Hz frames per kinematic sample.
pub const STEP: usize = 4;
/// Seconds per kinematic sample.
pub const DT_S: f64 = STEP as f64 / 100.0;

/// Speed histogram: 60 bins of 2 °/s from 0, the last open-ended.
const SPEED_BIN: f64 = 2.0;
/// Acceleration histogram: 60 bins of 25 °/s² from 0, the last open-ended.
const ACCEL_BIN: f64 = 25.0;
/// Bins per histogram.
const BINS: usize = 60;

/// Magnitudes of the derivatives of a trajectory at 25 Hz.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Kinematics {
    /// Angular speed, °/s.
    pub speed: Vec<f64>,
    /// Angular acceleration, °/s².
    pub accel: Vec<f64>,
    /// Jerk, °/s³.
    pub jerk: Vec<f64>,
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// The derivatives of `x` (100 Hz, degrees) where `valid` holds.
pub fn kinematics(x: &[Angles], valid: &[bool]) -> Kinematics {
    let n = x.len().min(valid.len());
    let at = |j: usize| -> Option<[f64; 3]> {
        let i = j * STEP;
        (i < n && valid[i]).then(|| std::array::from_fn(|k| f64::from(x[i][k])))
    };
    let samples = n.div_ceil(STEP);
    let mut k = Kinematics::default();
    for j in 1..samples {
        let (Some(a), Some(b)) = (at(j - 1), at(j)) else {
            continue;
        };
        if let Some(c) = at(j + 1) {
            k.speed
                .push(norm(std::array::from_fn(|d| (c[d] - a[d]) / (2.0 * DT_S))));
            k.accel.push(norm(std::array::from_fn(|d| {
                (c[d] - 2.0 * b[d] + a[d]) / (DT_S * DT_S)
            })));
            if let Some(e) = at(j + 2) {
                k.jerk.push(norm(std::array::from_fn(|d| {
                    (e[d] - 3.0 * c[d] + 3.0 * b[d] - a[d]) / (DT_S * DT_S * DT_S)
                })));
            }
        }
    }
    k
}

/// A normalised histogram of non-negative values with `BINS` bins of `width`.
fn histogram(values: &[f64], width: f64) -> Option<[f64; BINS]> {
    if values.is_empty() {
        return None;
    }
    let mut h = [0.0; BINS];
    for v in values {
        h[((v / width) as usize).min(BINS - 1)] += 1.0;
    }
    let total = values.len() as f64;
    Some(h.map(|c| c / total))
}

/// Hellinger distance √(1 − Σ √(p q)) of two normalised histograms: 0 = the same, 1 = disjoint.
pub fn hellinger(p: &[f64], q: &[f64]) -> f64 {
    let bc: f64 = p.iter().zip(q).map(|(a, b)| (a * b).sqrt()).sum();
    (1.0 - bc.min(1.0)).max(0.0).sqrt()
}

/// Hellinger distances of the speed and the acceleration histograms of `a` against `b`.
pub fn hellinger_speed_accel(a: &Kinematics, b: &Kinematics) -> (Option<f64>, Option<f64>) {
    let h = |x: &[f64], y: &[f64], w| Some(hellinger(&histogram(x, w)?, &histogram(y, w)?));
    (
        h(&a.speed, &b.speed, SPEED_BIN),
        h(&a.accel, &b.accel, ACCEL_BIN),
    )
}

/// Mean of a series (`None` when empty).
pub fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// Motion beats, seconds: local minima of the 25 Hz speed (strictly below the two samples on
/// either side) that end real motion — the speed reached [`BEAT_MIN_PEAK_DEG_S`] within the
/// previous 0.4 s. Where the head holds still, nothing counts as a beat.
pub fn motion_beats_s(x: &[Angles], valid: &[bool]) -> Vec<f64> {
    let n = x.len().min(valid.len());
    let samples = n.div_ceil(STEP);
    // Speed at sample j (central difference), or None across invalid frames.
    let speed: Vec<Option<f64>> = (0..samples)
        .map(|j| {
            let (a, c) = (j.checked_sub(1)? * STEP, (j + 1) * STEP);
            (c < n && valid[a] && valid[c] && valid[j * STEP]).then(|| {
                norm(std::array::from_fn(|d| {
                    f64::from(x[c][d] - x[a][d]) / (2.0 * DT_S)
                }))
            })
        })
        .collect();
    const ORDER: usize = 2;
    const LOOKBACK: usize = 10; // 0.4 s at 25 Hz
    let mut beats = Vec::new();
    for j in ORDER..samples.saturating_sub(ORDER) {
        let Some(v) = speed[j] else { continue };
        let minimum = (1..=ORDER)
            .all(|o| matches!((speed[j - o], speed[j + o]), (Some(l), Some(r)) if v < l && v < r));
        let moved = speed[j.saturating_sub(LOOKBACK)..j]
            .iter()
            .flatten()
            .any(|&s| s >= BEAT_MIN_PEAK_DEG_S);
        if minimum && moved {
            beats.push((j * STEP) as f64 / 100.0);
        }
    }
    beats
}

/// The speed a head must reach before a speed minimum counts as a beat, °/s.
pub const BEAT_MIN_PEAK_DEG_S: f64 = 5.0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_of_a_ramp_and_a_parabola() {
        let ramp: Vec<Angles> = (0..400).map(|i| [i as f32 * 0.1, 0.0, 0.0]).collect();
        let k = kinematics(&ramp, &[true; 400]);
        assert!(k.speed.iter().all(|s| (s - 10.0).abs() < 1e-4), "10 °/s");
        assert!(k.accel.iter().all(|a| a.abs() < 1e-2));
        let parabola: Vec<Angles> = (0..400)
            .map(|i| {
                let t = i as f32 / 100.0;
                [0.0, 5.0 * t * t, 0.0]
            })
            .collect();
        let k = kinematics(&parabola, &[true; 400]);
        assert!(k.accel.iter().all(|a| (a - 10.0).abs() < 0.05), "10 °/s²");
        assert!(k.jerk.iter().all(|j| j.abs() < 2.0));
        let mut valid = vec![true; 400];
        valid[200] = false;
        assert!(kinematics(&ramp, &valid).speed.len() < k.speed.len());
    }

    #[test]
    fn hellinger_is_zero_for_the_same_and_one_for_disjoint() {
        assert!(hellinger(&[0.5, 0.5], &[0.5, 0.5]).abs() < 1e-12);
        assert!((hellinger(&[1.0, 0.0], &[0.0, 1.0]) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn beats_end_moves_and_a_still_head_has_none() {
        // A nod every second: the speed falls to zero at each turn (on a 25 Hz sample).
        let x: Vec<Angles> = (0..1000)
            .map(|i| {
                let t = i as f32 / 100.0;
                [5.0 * (std::f32::consts::PI * (t + 0.02)).sin(), 0.0, 0.0]
            })
            .collect();
        let b = motion_beats_s(&x, &[true; 1000]);
        assert!(b.len() >= 8, "{b:?}");
        assert!(
            b.iter()
                .all(|t| ((t - 0.48) - (t - 0.48).round()).abs() < 0.05),
            "{b:?}"
        );
        assert!(motion_beats_s(&[[1.0; 3]; 1000], &[true; 1000]).is_empty());
    }
}
