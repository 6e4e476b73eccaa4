//! The rule-based classes of a unit — documented approximations of the paper's hand labels.
//!
//! **hand4** (after Graf et al. 2002), from the unit's start pose p₀, its angles a(t) and speed:
//! - `P` no clear motion: the largest displacement |a(t) − p₀| stays under
//!   [`CLEAR_MOTION_DEG`], or the speed never reaches [`QUICK_DEG_S`];
//! - otherwise, with d the direction of the largest displacement D: the unit *returns* when it
//!   ends within [`RETURN_FRACTION`]·D of p₀, and *overshoots* when, after the peak, its
//!   position along d goes past the start by [`OVERSHOOT_DEG`];
//! - `∞` returns and overshoots; `V` returns; `/` does not return.
//!
//! **hand6**, from the unit's range (max − min) per axis and its mean pitch against the clip's
//! median pitch (pitch + is chin down), first match wins:
//! - `DZ` head back: mean pitch at least [`HEAD_BACK_DEG`] above the chin-up side of the median;
//! - `UU` nod and shake together, large: pitch and yaw ranges both ≥ [`LARGE_DEG`];
//! - `UZ` nod only: pitch range ≥ [`CLEAR_MOTION_DEG`] and the largest of the three;
//! - `ZU` turn or tilt without a nod: yaw or roll range ≥ [`CLEAR_MOTION_DEG`], pitch range
//!   below it;
//! - `ZZ` upright, no clear motion: every range below [`CLEAR_MOTION_DEG`];
//! - `PA` the rest.

use crate::corpus::Angles;

/// Displacement or range that counts as clear motion, degrees.
pub const CLEAR_MOTION_DEG: f64 = 2.0;
/// Peak speed that makes a move quick, °/s.
pub const QUICK_DEG_S: f64 = 10.0;
/// A unit returns when it ends within this share of its largest displacement.
pub const RETURN_FRACTION: f64 = 0.5;
/// How far past the start a return must go to overshoot, degrees.
pub const OVERSHOOT_DEG: f64 = 1.0;
/// Range per axis that makes a nod or shake large, degrees.
pub const LARGE_DEG: f64 = 4.0;
/// How far the head must be tilted back (chin up) from the clip's median pitch, degrees.
pub const HEAD_BACK_DEG: f64 = 4.0;

/// The hand4 classes.
pub const HAND4: [&str; 4] = ["V", "∞", "/", "P"];
/// The hand6 classes.
pub const HAND6: [&str; 6] = ["ZZ", "UZ", "ZU", "DZ", "UU", "PA"];

fn vec3(a: &Angles) -> [f64; 3] {
    std::array::from_fn(|k| f64::from(a[k]))
}

/// The hand4 class of the unit `x` (100 Hz angles, every frame valid).
pub fn hand4(x: &[Angles]) -> &'static str {
    let Some(first) = x.first() else {
        return "P";
    };
    let p0 = vec3(first);
    let disp: Vec<[f64; 3]> = x
        .iter()
        .map(|a| {
            let v = vec3(a);
            std::array::from_fn(|k| v[k] - p0[k])
        })
        .collect();
    let norm = |v: &[f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let (peak_i, peak) = disp
        .iter()
        .enumerate()
        .map(|(i, d)| (i, norm(d)))
        .fold((0, 0.0), |best, c| if c.1 > best.1 { c } else { best });
    let speed_max = x
        .windows(4)
        .map(|w| {
            let (a, b) = (vec3(&w[0]), vec3(&w[3]));
            norm(&std::array::from_fn(|k| b[k] - a[k])) / 0.03
        })
        .fold(0.0, f64::max);
    if peak < CLEAR_MOTION_DEG || speed_max < QUICK_DEG_S {
        return "P";
    }
    let dir: [f64; 3] = std::array::from_fn(|k| disp[peak_i][k] / peak);
    let along = |d: &[f64; 3]| d[0] * dir[0] + d[1] * dir[1] + d[2] * dir[2];
    let end = disp.last().map_or(0.0, norm);
    let returns = end <= RETURN_FRACTION * peak;
    let overshoots = disp[peak_i..].iter().any(|d| along(d) <= -OVERSHOOT_DEG);
    match (returns, overshoots) {
        (true, true) => "∞",
        (true, false) => "V",
        _ => "/",
    }
}

/// The hand6 class of the unit `x`, given the clip's median pitch.
pub fn hand6(x: &[Angles], clip_median_pitch_deg: f64) -> &'static str {
    if x.is_empty() {
        return "ZZ";
    }
    let range = |k: usize| {
        let (lo, hi) = x.iter().fold((f64::MAX, f64::MIN), |(lo, hi), a| {
            (lo.min(f64::from(a[k])), hi.max(f64::from(a[k])))
        });
        hi - lo
    };
    let (pitch, yaw, roll) = (range(0), range(1), range(2));
    let mean_pitch = x.iter().map(|a| f64::from(a[0])).sum::<f64>() / x.len() as f64;
    if mean_pitch <= clip_median_pitch_deg - HEAD_BACK_DEG {
        "DZ"
    } else if pitch >= LARGE_DEG && yaw >= LARGE_DEG {
        "UU"
    } else if pitch >= CLEAR_MOTION_DEG && pitch >= yaw && pitch >= roll {
        "UZ"
    } else if yaw.max(roll) >= CLEAR_MOTION_DEG && pitch < CLEAR_MOTION_DEG {
        "ZU"
    } else if pitch.max(yaw).max(roll) < CLEAR_MOTION_DEG {
        "ZZ"
    } else {
        "PA"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 1 s unit on one axis: `f(phase)` degrees, phase 0..1.
    fn unit(axis: usize, f: impl Fn(f32) -> f32) -> Vec<Angles> {
        (0..100)
            .map(|i| {
                let mut a = [0.0; 3];
                a[axis] = f(i as f32 / 99.0);
                a
            })
            .collect()
    }

    #[test]
    fn hand4_tells_the_four_shapes_apart() {
        let pi = std::f32::consts::PI;
        assert_eq!(hand4(&unit(0, |p| 6.0 * (pi * p).sin())), "V");
        // Out, back past the start by 2°, and home again.
        let overshoot = |p: f32| (if p < 0.5 { 6.0 } else { 2.0 }) * (2.0 * pi * p).sin();
        assert_eq!(hand4(&unit(1, overshoot)), "∞");
        assert_eq!(hand4(&unit(0, |p| 12.0 * p)), "/");
        assert_eq!(hand4(&unit(0, |p| 0.5 * p)), "P");
        // Large but slow: 3° over 10 s never reaches 10 °/s.
        let slow: Vec<Angles> = (0..1000).map(|i| [i as f32 * 0.003, 0.0, 0.0]).collect();
        assert_eq!(hand4(&slow), "P");
        assert_eq!(hand4(&[]), "P");
    }

    #[test]
    fn hand6_follows_its_rules_in_order() {
        let pi = std::f32::consts::PI;
        let nod = |amp: f32| move |p: f32| amp * (pi * p).sin();
        assert_eq!(hand6(&unit(0, nod(3.0)), 0.0), "UZ");
        assert_eq!(hand6(&unit(1, nod(3.0)), 0.0), "ZU");
        assert_eq!(hand6(&unit(2, nod(3.0)), 0.0), "ZU");
        assert_eq!(hand6(&unit(0, nod(1.0)), 0.0), "ZZ");
        assert_eq!(hand6(&unit(0, |_| -6.0), 0.0), "DZ", "chin up, held");
        let both: Vec<Angles> = (0..100)
            .map(|i| {
                let s = (pi * i as f32 / 99.0).sin();
                [5.0 * s, 5.0 * s, 0.0]
            })
            .collect();
        assert_eq!(hand6(&both, 0.0), "UU");
        let mixed: Vec<Angles> = (0..100)
            .map(|i| {
                let s = (pi * i as f32 / 99.0).sin();
                [2.5 * s, 3.0 * s, 0.0]
            })
            .collect();
        assert_eq!(
            hand6(&mixed, 0.0),
            "PA",
            "a nod smaller than the turn, both clear"
        );
    }
}
