//! The control loop through the safety bridge: the same [`Plan`], targets and clock as the
//! direct loop ([`super::control`]), but the bridge is the servos' bus master. nod sends it the
//! robot's settings, Start, one target per control period (the bridge shapes it with the same
//! shaper and limits, on its own clock) and Stop; the bridge's telemetry fills the summary.
//!
//! A fault the bridge reports (a servo that refused, raised its alert bit or went silent) is
//! the same [`BusError`] the direct loop returns for it; the bridge has eased the head to
//! neutral by itself, as the direct loop does. Nothing on the loop allocates except the
//! preallocated records.

use super::bridge::{Bridge, reason};
use super::control::{Clock, Plan, RunError, Summary, Targets, past_limit};
use super::servos::BusError;
use crate::robot::Torque;
use nod_core::Axis;
use nod_core::link::{Config, Mode, Reason, Telemetry, ToBridge};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Telemetry frames per second the bridge is asked for.
pub const TELEMETRY_HZ: u16 = 50;

/// The bridge's host watchdog when robot.toml turns the servos' Bus Watchdog off (0): the
/// bridge always guards against a silent host.
pub const DEFAULT_HOST_WATCHDOG_MS: u32 = 500;

/// The bridge's settings for `plan`.
pub fn config(plan: &Plan<'_>) -> Config {
    Config {
        shaper: plan.shaper,
        host_watchdog_ms: if plan.watchdog_ms == 0 {
            DEFAULT_HOST_WATCHDOG_MS
        } else {
            plan.watchdog_ms
        },
        telemetry_hz: TELEMETRY_HZ,
        torque_off_on_fault: plan.on_fault == Torque::TorqueOff,
        bus_watchdog_ms: plan.watchdog_ms.min(2540) as u16,
        reply_timeout_ms: plan.bridge_reads.0,
        silent_reads: plan.bridge_reads.1,
    }
}

/// Appends while there is room (the records are sized before the loop).
fn record<T>(v: &mut Vec<T>, x: T) {
    if v.len() < v.capacity() {
        v.push(x);
    }
}

/// The error a reason from the bridge stands for, and the joint it names. `longest_gap_s`:
/// the longest nod went without sending the bridge a frame, which tells a host watchdog that
/// fired because nod was starved from one that fired because frames were lost.
pub fn fault(
    plan: &Plan<'_>,
    r: Reason,
    t: &Telemetry,
    longest_gap_s: f64,
) -> (BusError, Option<usize>) {
    let servo = |j: u8| {
        let j = usize::from(j).min(2);
        (plan.shaper.joints[j].id, Axis::ALL[j].name(), j)
    };
    match r {
        Reason::ServoSilent { joint } => {
            let (id, axis, j) = servo(joint);
            let tries = plan.bridge_reads.1;
            (
                BusError::Silent {
                    id,
                    axis,
                    tries,
                    late_ms: 0,
                },
                Some(j),
            )
        }
        Reason::ServoAlert { joint } => {
            let (id, axis, j) = servo(joint);
            let status = t.hardware_error[j];
            (BusError::Hardware { id, axis, status }, Some(j))
        }
        Reason::ServoRefused { joint, code } => {
            let (id, axis, j) = servo(joint);
            let detail = format!("refused a packet from the bridge (status error {code})");
            (BusError::Protocol { id, axis, detail }, Some(j))
        }
        Reason::HostSilent => {
            let gap_ms = longest_gap_s * 1e3;
            let watchdog_ms = config(plan).host_watchdog_ms;
            let why = if gap_ms >= f64::from(watchdog_ms) {
                format!(
                    "nod's loop was late by {:.0} ms (its longest silence on the link, against \
                     the bridge's {watchdog_ms} ms watchdog): the computer is too busy for the \
                     control loop (README: \"Timing on a busy computer\")",
                    gap_ms - 1e3 / f64::from(plan.shaper.control_rate_hz)
                )
            } else {
                format!(
                    "nod sent on time (its longest silence {gap_ms:.0} ms, the watchdog \
                     {watchdog_ms} ms): frames were lost on the link"
                )
            };
            let detail = format!("the bridge eased the head out: {}; {why}", reason(r));
            (BusError::Bridge { detail }, None)
        }
        Reason::Asked => (
            BusError::Bridge {
                detail: format!("the bridge eased the head out: {}", reason(r)),
            },
            None,
        ),
    }
}

/// What the loop learns from telemetry.
struct Watch<'p, 'a> {
    plan: &'p Plan<'a>,
    summary: Summary,
    last_ms: Option<u32>,
    /// The bridge's count of missed servo replies at the first telemetry of the run.
    missed_at_start: Option<u64>,
}

impl Watch<'_, '_> {
    fn note(&mut self, t: &Telemetry) {
        let dt = self
            .last_ms
            .map_or(0.0, |at| f64::from(t.t_ms.wrapping_sub(at)) / 1000.0);
        self.last_ms = Some(t.t_ms);
        // The bridge reads the servos: a reply it missed is what a retry is on the direct path.
        let missed: u64 = t.missed_replies.iter().map(|&m| u64::from(m)).sum();
        let at_start = *self.missed_at_start.get_or_insert(missed);
        let s = &mut self.summary;
        s.retries = missed.saturating_sub(at_start);
        for k in 0..3 {
            let goal = f64::from(t.goal_deg[k]);
            if goal.is_finite() {
                s.peak_deg[k] = s.peak_deg[k].max(goal.abs());
                let j = &self.plan.shaper.joints[k];
                let at_limit = (goal - f64::from(j.min.0)).abs() < 0.01
                    || (goal - f64::from(j.max.0)).abs() < 0.01;
                if at_limit {
                    s.time_at_limit_s[k] += dt;
                }
            }
            let present = f64::from(t.present_deg[k]);
            if present.is_finite() {
                s.final_present_deg[k] = present;
                s.past_limit_deg[k] =
                    s.past_limit_deg[k].max(past_limit(present, self.plan.limits_deg[k]));
            }
            s.peak_temperature_c[k] = s.peak_temperature_c[k].max(t.temperature_c[k]);
            s.peak_current_raw[k] = s.peak_current_raw[k].max(t.current_raw[k].unsigned_abs());
        }
    }
}

/// Runs `plan` through the bridge: settings, Start at the present pose, a target per period,
/// Stop, and torque per `plan.at_end`. `stop` (Ctrl-C) starts the ease-out early.
pub fn run_with(
    link: &mut Bridge,
    plan: &Plan<'_>,
    targets: &mut dyn Targets,
    clock: &mut impl Clock,
    stop: &AtomicBool,
) -> Result<Summary, RunError> {
    let mut w = Watch {
        plan,
        summary: Summary {
            scheduling: super::control::loop_scheduling(clock),
            ..Summary::default()
        },
        last_ms: None,
        missed_at_start: None,
    };
    let fail = |error, summary, joint| RunError {
        error,
        summary: Box::new(summary),
        joint,
    };
    let ready = match link.configure(config(plan)) {
        Ok(t) => t,
        Err(e) => {
            let joint = match &e {
                BusError::Silent { id, .. } => plan.shaper.joints.iter().position(|j| j.id == *id),
                _ => None,
            };
            return Err(fail(e, w.summary, joint));
        }
    };
    w.summary.start_present_deg = ready.present_deg.map(f64::from);
    w.summary.final_present_deg = w.summary.start_present_deg;
    let started = link.send(&ToBridge::Start).and_then(|()| {
        link.wait_for(Duration::from_millis(500), "the bridge started", |t| {
            t.mode == Mode::Running || t.eased_out.is_some()
        })
    });
    match started {
        Err(e) => return Err(fail(e, w.summary, None)),
        Ok(t) => {
            if let Some(r) = t.eased_out {
                let (e, joint) = self::fault(plan, r, &t, w.summary.max_silence_s);
                return Err(fail(e, w.summary, joint));
            }
        }
    }
    let dt = 1.0 / f64::from(plan.shaper.control_rate_hz);
    let t0 = clock.now_s();
    w.summary.start_s = t0;
    let expected = ((targets.end_s().min(600.0) + 2.0) / dt) as usize + 16;
    w.summary.periods_s.reserve(expected);
    w.summary.setpoints_deg.reserve(expected);
    // What a hold repeats before the first setpoint (the sound not started yet): the pose
    // the head is at, which asks for no motion.
    let mut last = ToBridge::Setpoint {
        t_ms: 0,
        deg: ready.present_deg,
        speech: false,
    };
    let mut last_write: Option<Instant> = None;
    // The longest silence on the link (what the bridge's host watchdog sees of nod).
    let mut last_frame = Instant::now();
    let mut silence = |w: &mut Watch<'_, '_>| {
        let now = Instant::now();
        let gap = now.duration_since(last_frame).as_secs_f64();
        w.summary.max_silence_s = w.summary.max_silence_s.max(gap);
        last_frame = now;
    };
    let mut fault = None;
    let mut k: u64 = 0;
    loop {
        k += 1;
        let t = k as f64 * dt;
        // A clock that stands still (the sound stalled): the last target again, so the
        // bridge's watchdog sees a live host.
        while !clock.wait_until_within(t0 + t, dt) {
            w.summary.held_periods += 1;
            if let Err(e) = link.send(&last) {
                return Err(fail(e, w.summary, None));
            }
            silence(&mut w);
        }
        match link.poll() {
            Ok(Some(tel)) => {
                w.note(&tel);
                targets.observe(tel.goal_deg, tel.present_deg.map(f64::from));
                if let Some(r) = tel.eased_out {
                    fault = Some(r);
                } else if tel.mode != Mode::Running {
                    let e = BusError::Bridge {
                        detail: format!("the bridge stopped following ({:?})", tel.mode),
                    };
                    return Err(fail(e, w.summary, None));
                }
            }
            Ok(None) => {}
            Err(e) => return Err(fail(e, w.summary, None)),
        }
        let wants_stop = stop.load(Ordering::Relaxed);
        if t > targets.end_s() || wants_stop || fault.is_some() {
            w.summary.interrupted = wants_stop;
            w.summary.duration_s = t;
            break;
        }
        let (target, speech) = targets.at(t + plan.lead_s);
        last = ToBridge::Setpoint {
            t_ms: (t * 1000.0) as u32,
            deg: target,
            speech,
        };
        let now = Instant::now();
        if let Some(prev) = last_write {
            record(
                &mut w.summary.periods_s,
                now.duration_since(prev).as_secs_f64(),
            );
        }
        last_write = Some(now);
        if let Err(e) = link.send(&last) {
            return Err(fail(e, w.summary, None));
        }
        silence(&mut w);
        w.summary.setpoints += 1;
        record(&mut w.summary.setpoints_deg, target.map(f64::from));
        w.summary.duration_s = t;
    }
    finish(link, w, fault)
}

/// Stop (unless the bridge already eased out on a fault), wait for the head to reach neutral,
/// then torque as the plan says.
fn finish(
    link: &mut Bridge,
    mut w: Watch<'_, '_>,
    fault: Option<Reason>,
) -> Result<Summary, RunError> {
    let plan = w.plan;
    let ease = Duration::from_secs_f64(f64::from(plan.shaper.ease_s) * 2.0 + 2.0);
    let mut result = Ok(());
    if fault.is_none() {
        result = link.send(&ToBridge::Stop);
    }
    let mut end = None;
    if result.is_ok() {
        let deadline = Instant::now() + ease;
        while Instant::now() < deadline {
            match link.poll() {
                Ok(Some(t)) => {
                    w.note(&t);
                    if matches!(t.mode, Mode::Holding | Mode::Limp) {
                        end = Some(t);
                        break;
                    }
                }
                Ok(None) => std::thread::sleep(Duration::from_millis(1)),
                Err(e) => {
                    result = Err(e);
                    break;
                }
            }
        }
    }
    let fail = |error, summary, joint| RunError {
        error,
        summary: Box::new(summary),
        joint,
    };
    if let Err(e) = result {
        return Err(fail(e, w.summary, None));
    }
    let Some(end) = end else {
        let e = BusError::Bridge {
            detail: format!(
                "the head did not reach neutral within {} ms",
                ease.as_millis()
            ),
        };
        return Err(fail(e, w.summary, None));
    };
    if let Some(r) = fault.or(end.eased_out.filter(|&r| r != Reason::Asked)) {
        let (e, joint) = self::fault(plan, r, &end, w.summary.max_silence_s);
        return Err(fail(e, w.summary, joint));
    }
    if plan.at_end == Torque::TorqueOff && end.mode == Mode::Holding {
        let off = link.send(&ToBridge::TorqueOff).and_then(|()| {
            link.wait_for(Duration::from_millis(500), "torque off", |t| {
                t.mode == Mode::Limp
            })
        });
        if let Err(e) = off {
            return Err(fail(e, w.summary, None));
        }
    }
    Ok(w.summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A host watchdog that fired says whose fault it was: nod's own silence on the link
    /// (starved), or frames lost while nod sent on time.
    #[test]
    fn a_host_watchdog_fault_says_whether_nod_was_late() {
        let robot = crate::robot::Robot::load(None).expect("default robot");
        let empty = crate::motion::Trajectory::default();
        let plan = Plan::for_robot(&robot, &empty);
        let t = Telemetry::default();
        let (late, _) = fault(&plan, Reason::HostSilent, &t, 0.150);
        let late = late.to_string();
        assert!(late.contains("nod's loop was late by 140 ms"), "{late}");
        assert!(late.contains("100 ms watchdog"), "{late}");
        let (lost, _) = fault(&plan, Reason::HostSilent, &t, 0.012);
        let lost = lost.to_string();
        assert!(lost.contains("frames were lost"), "{lost}");
        assert!(!lost.contains("late"), "{lost}");
    }
}
