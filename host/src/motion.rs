//! Motion shaping over a whole trajectory (for `nod limits`, and offline runs of the same
//! [`nod_core::shaper::Shaper`] the control loop uses), and what it did to the motion.

use crate::corpus::{Angles, Bracket, bracket, lerp};
use nod_core::shaper::{Config, Phase, Shaper};
use nod_core::units::Degrees;

pub mod file;

/// Head angles at 100 Hz with the speech activity at each frame.
#[derive(Debug, Clone, Default)]
pub struct Trajectory {
    /// Frame times, seconds (increasing).
    pub time_s: Vec<f64>,
    /// Angles, degrees.
    pub angles: Vec<Angles>,
    /// Whether the speaker is talking.
    pub speech: Vec<bool>,
}

impl Trajectory {
    /// Linear interpolation at `t` (held outside the trajectory).
    pub fn at(&self, t: f64) -> (Angles, bool) {
        match bracket(&self.time_s, t) {
            Bracket::Empty => ([0.0; 3], false),
            Bracket::Before => (self.angles[0], self.speech[0]),
            Bracket::After(last) => (self.angles[last], self.speech[last]),
            Bracket::Between(i, w) => (lerp(self.angles[i], self.angles[i + 1], w), self.speech[i]),
        }
    }
}

/// Setpoints at the control rate.
#[derive(Debug, Clone, Default)]
pub struct Shaped {
    /// Setpoint times, seconds.
    pub time_s: Vec<f64>,
    /// Setpoints, degrees.
    pub setpoints: Vec<Angles>,
    /// Per setpoint and axis: at an angle limit.
    pub at_limit: Vec<[bool; 3]>,
    /// Setpoints whose input was NaN or infinite.
    pub input_faults: usize,
    /// Index of the first setpoint after the input ended (the ease-out follows).
    pub stop_index: usize,
    /// Index of the first setpoint after the ease-in (where the shaper tracks its input).
    pub tracking_index: usize,
}

/// Shapes `traj` from the `present` pose, then eases out to neutral. Work is bounded: a
/// trajectory is shaped for at most [`file::MAX_DURATION_S`].
pub fn shape(traj: &Trajectory, cfg: &Config, present: Angles) -> Shaped {
    let mut s = Shaper::new(*cfg);
    let dt = f64::from(s.dt());
    s.start(0.0, present.map(Degrees));
    let end = traj
        .time_s
        .last()
        .copied()
        .filter(|t| t.is_finite())
        .unwrap_or(0.0)
        .clamp(0.0, file::MAX_DURATION_S);
    let mut out = Shaped::default();
    let mut i = 0u64;
    loop {
        let t = (i + 1) as f64 * dt;
        i += 1;
        let running = t <= end;
        if !running && out.stop_index == 0 {
            out.stop_index = out.setpoints.len();
            s.stop(t as f32);
        }
        let (target, speech) = traj.at(t);
        let o = s.step(t as f32, target.map(Degrees), speech);
        out.time_s.push(t);
        out.setpoints.push(o.setpoint.map(|d| d.0));
        out.at_limit.push(o.at_limit);
        out.input_faults += usize::from(o.input_fault);
        if o.phase == Phase::EasingIn {
            out.tracking_index = out.setpoints.len();
        }
        if !running && (o.phase == Phase::Stopped || t > end + 2.0 * f64::from(cfg.ease_s) + 1.0) {
            break;
        }
    }
    out
}

/// What shaping did to one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisReport {
    /// Share of the running time spent at an angle limit.
    pub at_limit_share: f64,
    /// Peak speed of the input, deg/s.
    pub peak_velocity_in: f64,
    /// Peak speed of the setpoints, deg/s.
    pub peak_velocity_out: f64,
    /// Peak acceleration of the input, deg/s².
    pub peak_acceleration_in: f64,
    /// Peak acceleration of the setpoints, deg/s².
    pub peak_acceleration_out: f64,
    /// Delay of the setpoints behind the input, ms (cross-correlation peak over the part the
    /// shaper tracks: after the ease-in, before the ease-out), if measurable.
    pub delay_ms: Option<f64>,
}

impl AxisReport {
    /// The report as `nod limits --json` writes it, each quantity named with its unit.
    pub fn to_json(&self) -> serde_json::Map<String, serde_json::Value> {
        let serde_json::Value::Object(m) = serde_json::json!({
            "at_limit_share": self.at_limit_share,
            "peak_velocity_in_deg_s": self.peak_velocity_in,
            "peak_velocity_out_deg_s": self.peak_velocity_out,
            "peak_acceleration_in_deg_s2": self.peak_acceleration_in,
            "peak_acceleration_out_deg_s2": self.peak_acceleration_out,
            "delay_ms": self.delay_ms,
        }) else {
            unreachable!("an object literal")
        };
        m
    }
}

/// Below this range of motion (degrees, end to end) an input axis counts as still, and the
/// shaper's delay on it is undefined.
pub const MIN_MOVEMENT_DEG: f64 = 0.01;

/// Peak speed and acceleration by finite differences, skipping non-finite samples.
fn peaks(x: &[f64], dt: f64) -> (f64, f64) {
    let v: Vec<f64> = x.windows(2).map(|w| (w[1] - w[0]) / dt).collect();
    let finite_max = |it: &mut dyn Iterator<Item = f64>| {
        it.filter(|x| x.is_finite())
            .fold(0.0f64, |m, x| m.max(x.abs()))
    };
    let a = finite_max(&mut v.windows(2).map(|w| (w[1] - w[0]) / dt));
    (finite_max(&mut v.iter().copied()), a)
}

/// Pearson correlation of `a` against `b` delayed by `lag`, over pairs where both are finite
/// (non-finite inputs are held by the shaper, not followed).
fn correlation_at(a: &[f64], b: &[f64], lag: usize) -> f64 {
    let n = a.len().min(b.len().saturating_sub(lag));
    let pairs: Vec<(f64, f64)> = a[..n]
        .iter()
        .zip(b.iter().skip(lag))
        .filter(|(p, q)| p.is_finite() && q.is_finite())
        .map(|(p, q)| (*p, *q))
        .collect();
    let m = pairs.len();
    if m < 10 {
        return f64::NAN;
    }
    let mx = pairs.iter().map(|p| p.0).sum::<f64>() / m as f64;
    let my = pairs.iter().map(|p| p.1).sum::<f64>() / m as f64;
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (p, q) in &pairs {
        sxy += (p - mx) * (q - my);
        sxx += (p - mx).powi(2);
        syy += (q - my).powi(2);
    }
    // Below this variance (deg²) a series is flat up to rounding, and its correlation noise.
    const FLAT: f64 = 1e-9;
    if sxx > FLAT * m as f64 && syy > FLAT * m as f64 {
        sxy / (sxx * syy).sqrt()
    } else {
        f64::NAN
    }
}

/// Delay of `output` behind `input` (same sampling `dt`): the lag of the largest correlation
/// within 0..=500 ms, refined to a fraction of a sample by a parabola through its neighbours.
///
/// `None` when no delay is defined: the input does not move (less than
/// [`MIN_MOVEMENT_DEG`] from end to end), too few samples overlap, or the peak lies on the
/// search window's far edge (the true delay, if any, is longer than the window).
pub fn delay_ms(input: &[f64], output: &[f64], dt: f64) -> Option<f64> {
    if !(dt.is_finite() && dt > 0.0) {
        return None;
    }
    let finite = input.iter().copied().filter(|x| x.is_finite());
    let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
        (lo.min(x), hi.max(x))
    });
    // Also true when no sample is finite (hi - lo is then -inf).
    if hi - lo < MIN_MOVEMENT_DEG {
        return None;
    }
    let max_lag = (0.5 / dt) as usize;
    let c: Vec<f64> = (0..=max_lag)
        .map(|l| correlation_at(input, output, l))
        .collect();
    let (best, &peak) = c
        .iter()
        .enumerate()
        .filter(|(_, v)| v.is_finite())
        .max_by(|a, b| a.1.total_cmp(b.1))?;
    if best == max_lag {
        return None;
    }
    let frac = if best > 0 {
        let (l, r) = (c[best - 1], c[best + 1]);
        let d = l - 2.0 * peak + r;
        if d < 0.0 { 0.5 * (l - r) / d } else { 0.0 }
    } else {
        0.0
    };
    Some((best as f64 + frac) * dt * 1000.0)
}

/// Per-axis report of `shaped` against its input `traj`.
pub fn report(traj: &Trajectory, shaped: &Shaped) -> [AxisReport; 3] {
    let dt_out = shaped
        .time_s
        .get(1)
        .zip(shaped.time_s.first())
        .map_or(0.01, |(b, a)| b - a);
    let dt_in = traj
        .time_s
        .get(1)
        .zip(traj.time_s.first())
        .map_or(0.01, |(b, a)| b - a);
    let running = shaped.stop_index.max(1).min(shaped.setpoints.len());
    let tracking = shaped.tracking_index.min(running);
    std::array::from_fn(|k| {
        let input: Vec<f64> = traj.angles.iter().map(|a| f64::from(a[k])).collect();
        let output: Vec<f64> = shaped.setpoints.iter().map(|a| f64::from(a[k])).collect();
        let resampled: Vec<f64> = shaped.time_s[..running]
            .iter()
            .map(|&t| f64::from(traj.at(t).0[k]))
            .collect();
        let (vi, ai) = peaks(&input, dt_in);
        let (vo, ao) = peaks(&output, dt_out);
        AxisReport {
            at_limit_share: shaped.at_limit[..running].iter().filter(|l| l[k]).count() as f64
                / running as f64,
            peak_velocity_in: vi,
            peak_velocity_out: vo,
            peak_acceleration_in: ai,
            peak_acceleration_out: ao,
            // The ease-in blends from the present pose by design; on a smooth input it would
            // dominate the correlation and read as delay.
            delay_ms: delay_ms(&resampled[tracking..], &output[tracking..running], dt_out),
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delay_of_a_shifted_signal_is_found_to_a_fraction_of_a_sample() {
        let x: Vec<f64> = (0..2000)
            .map(|i| (f64::from(i) * 0.05).sin() + (f64::from(i) * 0.013).cos())
            .collect();
        let shifted: Vec<f64> = std::iter::repeat_n(x[0], 3)
            .chain(x.iter().copied())
            .take(2000)
            .collect();
        let d = delay_ms(&x, &shifted, 0.01).expect("delay");
        assert!((d - 30.0).abs() < 1.0, "{d}");
        assert!(delay_ms(&x, &x, 0.01).expect("delay").abs() < 0.5);
    }

    #[test]
    fn no_delay_is_defined_for_short_flat_or_out_of_window_input() {
        // Shorter than the 500 ms window: no panic; a delay where enough samples overlap.
        for n in [0, 1, 9, 30, 49, 50, 51] {
            let x: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
            let d = delay_ms(&x, &x, 0.01);
            assert_eq!(d.is_some(), n >= 10, "{n} samples: {d:?}");
        }
        let flat = vec![5.0; 500];
        let ramp: Vec<f64> = (0..500).map(|i| f64::from(i) * 1e-3).collect();
        assert_eq!(delay_ms(&flat, &ramp, 0.01), None);
        assert_eq!(delay_ms(&ramp, &flat, 0.01), None);
        // A 1 s delay is outside the 500 ms window: the peak sits on its edge.
        let x: Vec<f64> = (0..2000).map(|i| (f64::from(i) * 0.01).sin()).collect();
        let late: Vec<f64> = std::iter::repeat_n(0.0, 100)
            .chain(x.iter().copied())
            .collect();
        assert_eq!(delay_ms(&x, &late, 0.01), None);
        assert_eq!(delay_ms(&x, &x, 0.0), None);
    }

    #[test]
    fn shaping_and_reporting_never_panic_on_tiny_trajectories() {
        let cfg = crate::robot::Robot::load(None).expect("default").shaper;
        for n in [1usize, 2, 30, 49] {
            let traj = Trajectory {
                time_s: (0..n).map(|i| i as f64 * 0.01).collect(),
                angles: (0..n).map(|i| [i as f32 * 0.1; 3]).collect(),
                speech: vec![true; n],
            };
            let shaped = shape(&traj, &cfg, [0.0; 3]);
            let r = report(&traj, &shaped);
            assert!(r.iter().all(|a| a.at_limit_share.is_finite()), "{n}");
        }
    }

    #[test]
    fn a_far_future_time_stamp_is_shaped_for_a_bounded_span() {
        let traj = Trajectory {
            time_s: vec![0.0, 1e9],
            angles: vec![[0.0; 3]; 2],
            speech: vec![true; 2],
        };
        let cfg = crate::robot::Robot::load(None).expect("default").shaper;
        let n = shape(&traj, &cfg, [0.0; 3]).setpoints.len() as f64;
        assert!(
            n <= (file::MAX_DURATION_S + 10.0) * f64::from(cfg.control_rate_hz),
            "{n}"
        );
    }
}
