//! The motion shaper: predicted head angles in, servo setpoints out, at the control rate.
//!
//! Per axis and per control tick, in this order:
//! 1. **input check**: NaN or ±inf → the last good value is held and `input_fault` flagged;
//! 2. **gain** around the neutral pose (the amplitude knob; 0 = a true still mode);
//! 3. **idle**: after `idle.after_silence_s` without speech a slow breathing-like sway fades in
//!    (pitch, a little roll and yaw), and fades out when speech returns, so the head neither
//!    freezes nor snaps back;
//! 4. **ease-in**: for `ease_s` after [`Shaper::start`] the target blends (smoothstep) from the
//!    present pose to the shaped target;
//! 5. **smoothing**: a one-pole low-pass with time constant `smoothing_s` (at low frequencies it
//!    delays by about `smoothing_s`; `robot.toml`'s default is 10 ms);
//! 6. **clamp** to the joint's angle limits;
//! 7. **deadband**: the commanded target moves only when it would change by at least
//!    `deadband` (default one tick, 0.088°), so the servos do not buzz on sub-tick changes;
//! 8. **velocity and acceleration limits**: the setpoint moves toward the commanded target at
//!    most at the joint's velocity, changes its velocity by at most acceleration × dt per tick,
//!    and never moves faster than it could stop from before the target or a joint limit
//!    (discrete-time braking bound), so it never overshoots a limit.
//!
//! [`Shaper::stop`] eases out: the target becomes the neutral pose at once and step 8 brings the
//! head there with a trapezoidal profile; [`Config::validate`] makes sure `ease_s` is long
//! enough for that from anywhere in the range, moving at full speed the wrong way.

use crate::Axis;
use crate::joint::Joint;
use crate::units::{Degrees, Ticks};
use micromath::F32Ext;

/// Idle motion settings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Idle {
    /// On or off.
    pub enabled: bool,
    /// Sway amplitude on pitch (roll and yaw get 30 % and 20 % of it).
    pub amplitude: Degrees,
    /// Sway period, seconds.
    pub period_s: f32,
    /// Silence before the sway starts fading in, seconds.
    pub after_silence_s: f32,
}

/// Shaper settings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Config {
    /// Pitch, yaw, roll joints.
    pub joints: [Joint; 3],
    /// Setpoints per second.
    pub control_rate_hz: f32,
    /// Amplitude gain per axis around neutral.
    pub gain: [f32; 3],
    /// One-pole smoothing time constant, seconds (0 = off).
    pub smoothing_s: f32,
    /// Smallest change of the commanded target.
    pub deadband: Degrees,
    /// Neutral pose.
    pub neutral: [Degrees; 3],
    /// Ease-in / ease-out time, seconds.
    pub ease_s: f32,
    /// Idle motion.
    pub idle: Idle,
}

/// A setting outside its allowed range: `key` (with the axis for joint settings), the value and
/// the range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConfigError {
    /// The axis, for per-joint settings.
    pub axis: Option<Axis>,
    /// Setting name as in `robot.toml`.
    pub key: &'static str,
    /// The value given.
    pub value: f32,
    /// Smallest allowed.
    pub min: f32,
    /// Largest allowed.
    pub max: f32,
}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self.axis {
            Some(a) => write!(f, "joints.{}.{}", a.name(), self.key)?,
            None => write!(f, "{}", self.key)?,
        }
        write!(
            f,
            " = {} is outside the allowed range {}..={}",
            self.value, self.min, self.max
        )
    }
}

/// Time to bring an axis from anywhere in its range, even moving at full speed away, to any
/// other point, with the joint's velocity and acceleration limits (plus two control ticks).
pub fn ease_time_needed(j: &Joint, control_rate_hz: f32) -> f32 {
    let (v, a) = (j.max_velocity.0, j.max_acceleration.0);
    let d = j.max.0 - j.min.0 + v * v / (2.0 * a);
    let travel = if d >= v * v / a {
        d / v + v / a
    } else {
        2.0 * sqrt(d / a)
    };
    travel + v / a + 2.0 / control_rate_hz
}

impl Config {
    /// Checks every setting; the first one out of range is reported.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let check = |axis, key, value: f32, min: f32, max: f32| {
            if value >= min && value <= max {
                Ok(())
            } else {
                Err(ConfigError {
                    axis,
                    key,
                    value,
                    min,
                    max,
                })
            }
        };
        check(None, "control_rate_hz", self.control_rate_hz, 10.0, 1000.0)?;
        check(None, "motion.smoothing_s", self.smoothing_s, 0.0, 1.0)?;
        check(None, "motion.deadband_deg", self.deadband.0, 0.0, 2.0)?;
        check(
            None,
            "motion.idle.amplitude_deg",
            self.idle.amplitude.0,
            0.0,
            10.0,
        )?;
        check(None, "motion.idle.period_s", self.idle.period_s, 1.0, 30.0)?;
        check(
            None,
            "motion.idle.after_silence_s",
            self.idle.after_silence_s,
            0.0,
            10.0,
        )?;
        for (axis, (j, (g, n))) in Axis::ALL
            .into_iter()
            .zip(self.joints.iter().zip(self.gain.iter().zip(&self.neutral)))
        {
            let a = Some(axis);
            check(a, "min_deg", j.min.0, -180.0, 180.0)?;
            check(a, "max_deg", j.max.0, j.min.0 + 0.5, 180.0)?;
            check(
                a,
                "max_velocity_deg_s",
                j.max_velocity.0,
                1.0,
                j.model.max_speed().0,
            )?;
            check(
                a,
                "max_acceleration_deg_s2",
                j.max_acceleration.0,
                10.0,
                20_000.0,
            )?;
            check(
                a,
                "zero_offset_ticks",
                j.zero_offset.0 as f32,
                0.0,
                j.model.ticks_per_turn() as f32 - 1.0,
            )?;
            // In position mode the servo holds 0..ticks_per_turn - 1: with this zero offset and
            // direction, only the angles between those ends can be commanded at all.
            let ends = [
                j.to_degrees(Ticks(0)).0,
                j.to_degrees(Ticks(j.model.ticks_per_turn() - 1)).0,
            ];
            let (lo, hi) = (ends[0].min(ends[1]), ends[0].max(ends[1]));
            check(a, "min_deg", j.min.0, lo, hi)?;
            check(a, "max_deg", j.max.0, lo, hi)?;
            check(a, "id", f32::from(j.id), 0.0, 252.0)?;
            check(a, "gain", *g, 0.0, 5.0)?;
            check(a, "neutral_deg", n.0, j.min.0, j.max.0)?;
        }
        let needed = self
            .joints
            .iter()
            .map(|j| ease_time_needed(j, self.control_rate_hz))
            .fold(0.0, f32::max);
        check(None, "motion.ease_s", self.ease_s, needed, 30.0)?;
        Ok(())
    }
}

/// What the shaper is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Not started (holds its pose).
    Stopped,
    /// Blending in from the pose it started at.
    EasingIn,
    /// Following the input.
    Running,
    /// Going to neutral.
    EasingOut,
}

/// One setpoint and what happened making it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Output {
    /// Setpoints, degrees (pitch, yaw, roll).
    pub setpoint: [Degrees; 3],
    /// An input value was NaN or infinite and was replaced by the last good one.
    pub input_fault: bool,
    /// Per axis: the setpoint is at an angle limit.
    pub at_limit: [bool; 3],
    /// The phase after this step.
    pub phase: Phase,
}

#[derive(Debug, Clone, Copy, Default)]
struct AxisState {
    pos: f32,
    vel: f32,
    filtered: f32,
    commanded: f32,
    last_good: f32,
}

/// The shaper (one per head). Deterministic: time is an argument.
#[derive(Debug, Clone)]
pub struct Shaper {
    cfg: Config,
    dt: f32,
    alpha: f32,
    axes: [AxisState; 3],
    phase: Phase,
    phase_start_s: f32,
    ease_from: [f32; 3],
    silence_s: f32,
    idle_weight: f32,
}

const IDLE_SHARE: [f32; 3] = [1.0, 0.2, 0.3];

/// √x to float precision: micromath's estimate (a few per cent off) refined by two Newton
/// steps. The braking bound below is a safety limit; an approximate root lets the head brake
/// harder than its acceleration limit.
fn sqrt(x: f32) -> f32 {
    let mut y = F32Ext::sqrt(x);
    if y > 0.0 {
        y = 0.5 * (y + x / y);
        y = 0.5 * (y + x / y);
    }
    y
}

/// Largest speed `v` such that the tick-by-tick stop — `v`, `v − a·dt`, `v − 2a·dt`, … while
/// positive — covers at most `d`. For `v` in `[k·a·dt, (k+1)·a·dt)` that distance is
/// `dt·((k+1)·v − a·dt·k(k+1)/2)`, linear in `v`, so the bound is solved exactly on its segment
/// (found from the continuous estimate). Exactness matters: moving at the bound leaves exactly
/// enough room to slow by `a·dt` next tick, so limits hold without ever braking harder.
pub fn braking_speed(d: f32, a: f32, dt: f32) -> f32 {
    if d <= 0.0 {
        return 0.0;
    }
    let adt = a * dt;
    let estimate = sqrt(0.25 + 2.0 * d / (adt * dt)) - 0.5;
    let mut k = if estimate > 0.0 { estimate as i32 } else { 0 };
    for _ in 0..4 {
        let kf = k as f32;
        let v = (d / dt + adt * kf * (kf + 1.0) * 0.5) / (kf + 1.0);
        if v < kf * adt && k > 0 {
            k -= 1;
        } else if v > (kf + 1.0) * adt {
            k += 1;
        } else {
            return v;
        }
    }
    // Rounding kept the segment search from settling: the continuous bound minus one step is safe.
    (adt * estimate - adt).max(0.0).min(d / dt)
}

fn smoothstep(x: f32) -> f32 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

impl Shaper {
    /// A stopped shaper at the neutral pose. `cfg` should have passed [`Config::validate`].
    pub fn new(cfg: Config) -> Self {
        let dt = 1.0 / cfg.control_rate_hz;
        let alpha = if cfg.smoothing_s > 0.0 {
            dt / (cfg.smoothing_s + dt)
        } else {
            1.0
        };
        let mut axes = [AxisState::default(); 3];
        for (a, n) in axes.iter_mut().zip(&cfg.neutral) {
            *a = AxisState {
                pos: n.0,
                vel: 0.0,
                filtered: n.0,
                commanded: n.0,
                last_good: n.0,
            };
        }
        Self {
            cfg,
            dt,
            alpha,
            axes,
            phase: Phase::Stopped,
            phase_start_s: 0.0,
            ease_from: [0.0; 3],
            silence_s: 0.0,
            idle_weight: 0.0,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Seconds between setpoints.
    pub fn dt(&self) -> f32 {
        self.dt
    }

    /// Starts from the head's present pose (read from the servos), at rest. A joint found
    /// outside its limits (a limp head that sagged) is brought back inside at its speed and
    /// acceleration limits, never snapped there, and never moved further out.
    pub fn start(&mut self, now_s: f32, present: [Degrees; 3]) {
        for (a, p) in self.axes.iter_mut().zip(&present) {
            let p = if p.is_finite() { p.0 } else { a.pos };
            *a = AxisState {
                pos: p,
                vel: 0.0,
                filtered: p,
                commanded: p,
                last_good: p,
            };
        }
        self.ease_from = core::array::from_fn(|k| self.axes[k].pos);
        self.phase = Phase::EasingIn;
        self.phase_start_s = now_s;
    }

    /// Begins easing out to the neutral pose.
    pub fn stop(&mut self, now_s: f32) {
        if self.phase != Phase::Stopped {
            self.phase = Phase::EasingOut;
            self.phase_start_s = now_s;
        }
    }

    /// One control tick at time `now_s`, toward `target` (degrees), with `speech` telling
    /// whether the speaker is talking (for the idle motion).
    pub fn step(&mut self, now_s: f32, target: [Degrees; 3], speech: bool) -> Output {
        let dt = self.dt;
        let mut input_fault = false;
        if speech {
            self.silence_s = 0.0;
        } else {
            self.silence_s += dt;
        }
        let idle_on =
            self.cfg.idle.enabled && !speech && self.silence_s >= self.cfg.idle.after_silence_s;
        self.idle_weight = (self.idle_weight + if idle_on { dt } else { -dt }).clamp(0.0, 1.0);
        let sway = F32Ext::sin(2.0 * core::f32::consts::PI * now_s / self.cfg.idle.period_s);
        if self.phase == Phase::EasingIn && now_s - self.phase_start_s >= self.cfg.ease_s {
            self.phase = Phase::Running;
        }
        let ease = smoothstep((now_s - self.phase_start_s) / self.cfg.ease_s.max(dt));
        let mut at_limit = [false; 3];
        for k in 0..3 {
            let j = self.cfg.joints[k];
            let n = self.cfg.neutral[k].0;
            let a = &mut self.axes[k];
            let mut x = target[k].0;
            if x.is_finite() {
                a.last_good = x;
            } else {
                x = a.last_good;
                input_fault = true;
            }
            x = n + self.cfg.gain[k] * (x - n);
            x += self.idle_weight * IDLE_SHARE[k] * self.cfg.idle.amplitude.0 * sway;
            match self.phase {
                Phase::Stopped => x = a.pos,
                Phase::EasingIn => x = self.ease_from[k] + ease * (x - self.ease_from[k]),
                Phase::Running => {}
                Phase::EasingOut => x = n,
            }
            if self.phase == Phase::EasingOut || self.phase == Phase::Stopped {
                a.filtered = x;
            } else {
                a.filtered += self.alpha * (x - a.filtered);
            }
            let f = a.filtered.clamp(j.min.0, j.max.0);
            if self.phase == Phase::EasingOut || (f - a.commanded).abs() >= self.cfg.deadband.0 {
                a.commanded = f;
            }
            let (vmax, amax) = (j.max_velocity.0, j.max_acceleration.0);
            let err = a.commanded - a.pos;
            let toward = braking_speed(err.abs(), amax, dt)
                .min(vmax)
                .min(err.abs() / dt);
            let desired = if err >= 0.0 { toward } else { -toward };
            let mut v = desired.clamp(a.vel - amax * dt, a.vel + amax * dt);
            // Never faster than it could stop before a joint limit.
            v = v
                .min(braking_speed(j.max.0 - a.pos, amax, dt))
                .max(-braking_speed(a.pos - j.min.0, amax, dt));
            a.vel = v;
            // Outside the limits only while coming back from a start outside them.
            let (lo, hi) = (j.min.0.min(a.pos), j.max.0.max(a.pos));
            a.pos = (a.pos + v * dt).clamp(lo, hi);
            at_limit[k] = a.pos <= j.min.0 + 1e-4 || a.pos >= j.max.0 - 1e-4;
        }
        if self.phase == Phase::EasingOut
            && self
                .axes
                .iter()
                .zip(&self.cfg.neutral)
                .all(|(a, n)| (a.pos - n.0).abs() < 1e-4 && a.vel.abs() < 1e-3)
        {
            self.phase = Phase::Stopped;
        }
        Output {
            setpoint: core::array::from_fn(|k| Degrees(self.axes[k].pos)),
            input_fault,
            at_limit,
            phase: self.phase,
        }
    }
}

#[cfg(test)]
mod tests;
