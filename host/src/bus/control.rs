//! The control loop: at the control rate, one shaped setpoint per joint goes out in one Sync
//! Write; present positions come back by Sync Read every cycle, and current, temperature and
//! hardware errors at a lower rate. Motion starts from the present position and ends eased to
//! neutral; a fault eases the healthy joints to neutral before the error is returned. Time
//! comes from a [`Clock`], so tests run the same loop in lockstep with the simulator.
//!
//! Nothing on the loop allocates except the preallocated timing record.

use super::servos::{BusError, Servos};
use crate::motion::Trajectory;
use crate::robot::Torque;
use nod_core::shaper::{self, Phase, Shaper};
use nod_core::units::{Degrees, Ticks};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Where the loop's time comes from.
pub trait Clock {
    /// Seconds since the loop started.
    fn now_s(&self) -> f64;
    /// Returns at `t_s` (or at once if that has passed).
    fn wait_until(&mut self, t_s: f64);
    /// Like [`Clock::wait_until`], but returns false after about `limit_s` of wall time if
    /// `t_s` has not come: a clock that follows the sound stands still while the sound does,
    /// and the loop must keep talking to the servos meanwhile (their Bus Watchdog).
    fn wait_until_within(&mut self, t_s: f64, _limit_s: f64) -> bool {
        self.wait_until(t_s);
        true
    }
    /// Whether this clock is the wall's (a loop on it asks for real-time scheduling), not a
    /// lockstep one that waits for the loop.
    fn real_time(&self) -> bool {
        true
    }
}

impl<C: Clock + ?Sized> Clock for Box<C> {
    fn now_s(&self) -> f64 {
        (**self).now_s()
    }
    fn wait_until(&mut self, t_s: f64) {
        (**self).wait_until(t_s);
    }
    fn wait_until_within(&mut self, t_s: f64, limit_s: f64) -> bool {
        (**self).wait_until_within(t_s, limit_s)
    }
    fn real_time(&self) -> bool {
        (**self).real_time()
    }
}

/// The wall clock: sleeps, then spins the last stretch (thread sleeps overshoot).
#[derive(Debug, Clone, Copy)]
pub struct WallClock {
    start: Instant,
}

impl WallClock {
    /// Time 0 is now.
    pub fn start() -> Self {
        Self {
            start: Instant::now(),
        }
    }
}

impl Clock for WallClock {
    fn now_s(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    fn wait_until(&mut self, t_s: f64) {
        sleep_until(self.start + Duration::from_secs_f64(t_s.max(0.0)));
    }
}

/// Returns at `deadline`: sleeps, then spins the last stretch (thread sleeps overshoot).
pub fn sleep_until(deadline: Instant) {
    loop {
        let now = Instant::now();
        let Some(left) = deadline.checked_duration_since(now) else {
            return;
        };
        if left > Duration::from_micros(500) {
            std::thread::sleep(left - Duration::from_micros(300));
        } else {
            std::hint::spin_loop();
        }
    }
}

/// On a real-time clock, asks for real-time scheduling for the calling thread (the loop's)
/// and says what it got.
pub fn loop_scheduling(clock: &impl Clock) -> Option<crate::sched::Scheduling> {
    clock
        .real_time()
        .then(|| crate::sched::promote("the control loop", crate::sched::CONTROL))
}

/// Lockstep time: waiting only moves the clock; the simulator advances one control period per
/// goal packet, so both clocks agree and the run is as fast as the machine.
#[derive(Debug, Clone, Copy, Default)]
pub struct StepClock {
    t_s: f64,
}

impl Clock for StepClock {
    fn now_s(&self) -> f64 {
        self.t_s
    }

    fn wait_until(&mut self, t_s: f64) {
        self.t_s = self.t_s.max(t_s);
    }

    fn real_time(&self) -> bool {
        false
    }
}

/// Where the loop's targets come from: a precomputed trajectory, or a live pipeline.
pub trait Targets {
    /// Target angles (degrees) and whether the speaker is talking, at loop time `t_s`.
    fn at(&mut self, t_s: f64) -> ([f32; 3], bool);
    /// The last time with targets (∞ while a live source is still running).
    fn end_s(&self) -> f64;
    /// What the head did: the setpoint sent and the present angles read, degrees (each period
    /// the direct loop reads the servos' positions; each telemetry frame through a bridge).
    /// For a live display.
    fn observe(&mut self, _setpoint_deg: [f32; 3], _present_deg: [f64; 3]) {}
}

impl Targets for &Trajectory {
    fn at(&mut self, t_s: f64) -> ([f32; 3], bool) {
        Trajectory::at(self, t_s)
    }
    fn end_s(&self) -> f64 {
        self.time_s.last().copied().unwrap_or(0.0)
    }
}

/// Appends to a record only while it has room: the records are allocated before the loop
/// starts, and a run longer than they were sized for keeps its first stretch rather than
/// allocating on the control loop.
fn record<T>(v: &mut Vec<T>, x: T) {
    if v.len() < v.capacity() {
        v.push(x);
    }
}

/// What to run.
#[derive(Debug, Clone, Copy)]
pub struct Plan<'a> {
    /// Target angles and speech activity over time.
    pub trajectory: &'a Trajectory,
    /// Joints, control rate and motion settings.
    pub shaper: shaper::Config,
    /// Torque handling at the end.
    pub at_end: Torque,
    /// Torque handling of the healthy joints after a fault.
    pub on_fault: Torque,
    /// Read current and temperature every this many cycles (in turns; hardware errors show in
    /// every reply's alert bit).
    pub health_every: u32,
    /// How far ahead of the clock the trajectory is sampled, seconds: with audio, the head's
    /// shaping and servo lag, so it moves with the sound rather than after it.
    pub lead_s: f64,
    /// Bus Watchdog to arm, ms (0 = off). Cleared first: a watchdog that fired after the last
    /// run would otherwise make the servos ignore every goal.
    pub watchdog_ms: u32,
    /// Through a safety bridge: its wait for the servos' replies to a read, ms, and how many
    /// reads in a row a servo may miss (robot.toml's `bridge_reply_timeout_ms`,
    /// `bridge_silent_reads`).
    pub bridge_reads: (u8, u8),
    /// Where each joint must stay, degrees (`robot.toml`'s limits, which the shaper's
    /// commanded range lies within): how far present positions go past them is reported.
    pub limits_deg: [(f64, f64); 3],
}

impl<'a> Plan<'a> {
    /// The plan `robot.toml` describes for `trajectory`: its shaper, torque handling and Bus
    /// Watchdog; current at 10 Hz, temperature and (when armed) Bus Watchdog at 5 Hz each; no
    /// lead.
    pub fn for_robot(robot: &crate::robot::Robot, trajectory: &'a Trajectory) -> Self {
        Self {
            trajectory,
            shaper: robot.shaper,
            at_end: robot.bus.at_end,
            on_fault: robot.bus.on_fault,
            health_every: (robot.shaper.control_rate_hz / 10.0).round().max(1.0) as u32,
            lead_s: 0.0,
            watchdog_ms: robot.bus.watchdog_ms,
            bridge_reads: (
                robot.bus.bridge_reply_timeout_ms,
                robot.bus.bridge_silent_reads,
            ),
            limits_deg: robot
                .limits
                .map(|(lo, hi)| (f64::from(lo.0), f64::from(hi.0))),
        }
    }
}

/// What happened, for the summary line and the tests.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Summary {
    /// Seconds from the first to the last setpoint.
    pub duration_s: f64,
    /// Sync Writes of goal positions sent.
    pub setpoints: u64,
    /// Replies retried after a timeout or a damaged packet.
    pub retries: u64,
    /// Largest |setpoint| per axis, degrees.
    pub peak_deg: [f64; 3],
    /// Time each axis spent at an angle limit, seconds.
    pub time_at_limit_s: [f64; 3],
    /// Stopped early by the user (Ctrl-C).
    pub interrupted: bool,
    /// Intervals between successive Sync Writes, seconds (the first 10 minutes or so; the
    /// records below are bounded the same way).
    pub periods_s: Vec<f64>,
    /// Bus time of each full cycle (Sync Write of goals, Sync Read of present positions and
    /// any health reads), seconds.
    pub cycles_s: Vec<f64>,
    /// Present position at the end, degrees (the last one read).
    pub final_present_deg: [f64; 3],
    /// Every setpoint sent, degrees (pitch, yaw, roll), one per cycle.
    pub setpoints_deg: Vec<[f64; 3]>,
    /// Present position before motion started, degrees.
    pub start_present_deg: [f64; 3],
    /// Loop time of the first cycle's start (cycle k runs at `start_s + k × period`).
    pub start_s: f64,
    /// Highest Present Temperature seen per joint, °C.
    pub peak_temperature_c: [u8; 3],
    /// Largest |Present Current| (Present Load on the XL430) seen per joint, raw units.
    pub peak_current_raw: [u16; 3],
    /// Control periods the loop held its last goals, waiting for a clock that stood still (the
    /// sound stalled or had not started), reading present positions to keep the servos'
    /// watchdog fed.
    pub held_periods: u64,
    /// The longest silence between two packets to the servos, seconds (through a safety
    /// bridge: between two frames to the bridge, which is what its host watchdog sees).
    pub max_silence_s: f64,
    /// The longest a servo's reply took, seconds (0 through a bridge, which reads the servos
    /// itself): what robot.toml's `reply_timeout_ms` must cover.
    pub max_reply_s: f64,
    /// The most nod's thread was late at the close of a reply window, seconds: how far a busy
    /// computer held the loop up.
    pub max_late_s: f64,
    /// The loop thread's scheduling (`None` on a lockstep clock, which asks for none).
    pub scheduling: Option<crate::sched::Scheduling>,
    /// How far each joint's present position went past its limit, degrees (0: never).
    pub past_limit_deg: [f64; 3],
}

/// How far `angle` lies outside `lo..=hi` (0 inside).
pub fn past_limit(angle: f64, (lo, hi): (f64, f64)) -> f64 {
    (angle - hi).max(lo - angle).max(0.0)
}

impl Summary {
    /// Takes the bus's counters.
    fn note_bus(&mut self, servos: &Servos) {
        let stats = servos.stats();
        self.retries = stats.retries;
        self.setpoints = stats.setpoints;
        self.max_silence_s = stats.max_silence_us as f64 * 1e-6;
        self.max_reply_s = stats.max_reply_us as f64 * 1e-6;
        self.max_late_s = stats.max_late_us as f64 * 1e-6;
    }

    /// Records one setpoint: its angles, the peaks, the time at a limit.
    fn add_setpoint(&mut self, o: &nod_core::shaper::Output, dt: f64) {
        record(&mut self.setpoints_deg, o.setpoint.map(|d| f64::from(d.0)));
        for i in 0..3 {
            let a = f64::from(o.setpoint[i].0);
            self.peak_deg[i] = self.peak_deg[i].max(a.abs());
            if o.at_limit[i] {
                self.time_at_limit_s[i] += dt;
            }
        }
    }

    /// The p-th percentile (0..=100) of |period − nominal|, seconds.
    pub fn jitter_percentile_s(&self, nominal_s: f64, p: f64) -> f64 {
        let mut d: Vec<f64> = self
            .periods_s
            .iter()
            .map(|x| (x - nominal_s).abs())
            .collect();
        if d.is_empty() {
            return 0.0;
        }
        d.sort_by(f64::total_cmp);
        let i = ((p / 100.0) * (d.len() - 1) as f64).round() as usize;
        d[i.min(d.len() - 1)]
    }
}

/// A run that ended in a fault: the error, and what happened until then.
#[derive(Debug, thiserror::Error)]
#[error("{error}")]
pub struct RunError {
    /// The fault.
    pub error: BusError,
    /// The run until the fault (including the ease-out of the healthy joints).
    pub summary: Box<Summary>,
    /// Which joint failed (None: the bus itself).
    pub joint: Option<usize>,
}

/// Which joint a bus error concerns.
fn joint_of(servos: &Servos, e: &BusError) -> Option<usize> {
    let id = match e {
        BusError::Silent { id, .. }
        | BusError::Hardware { id, .. }
        | BusError::WatchdogFired { id, .. }
        | BusError::Damaged { id, .. }
        | BusError::Protocol { id, .. }
        | BusError::WrongModel { id, .. }
        | BusError::NotConfigured { id, .. } => *id,
        BusError::Open { .. }
        | BusError::PortGone(_)
        | BusError::BridgeSilent { .. }
        | BusError::BridgeVersion(_)
        | BusError::Bridge { .. } => return None,
    };
    servos.joints().iter().position(|j| j.id == id)
}

fn to_degrees(servos: &Servos, t: [Ticks; 3]) -> [Degrees; 3] {
    std::array::from_fn(|i| servos.joints()[i].to_degrees(t[i]))
}

/// Runs `plan` on `servos`: torque on at the present pose, the trajectory, ease out, torque per
/// `plan.at_end`. `stop` (Ctrl-C) starts the ease-out early.
pub fn run(
    servos: &mut Servos,
    plan: &Plan<'_>,
    clock: &mut impl Clock,
    stop: &AtomicBool,
) -> Result<Summary, RunError> {
    let mut trajectory = plan.trajectory;
    run_with(servos, plan, &mut trajectory, clock, stop)
}

/// [`run`] with targets from `targets` instead of `plan.trajectory` (a live pipeline).
pub fn run_with(
    servos: &mut Servos,
    plan: &Plan<'_>,
    targets: &mut dyn Targets,
    clock: &mut impl Clock,
    stop: &AtomicBool,
) -> Result<Summary, RunError> {
    let mut summary = Summary {
        scheduling: loop_scheduling(clock),
        ..Summary::default()
    };
    let present = match start(servos, plan) {
        Ok(p) => p,
        Err(e) => {
            let j = joint_of(servos, &e);
            return Err(fail(e, summary, j, servos));
        }
    };
    let mut shaper = Shaper::new(plan.shaper);
    let dt = f64::from(shaper.dt());
    let t0 = clock.now_s();
    summary.start_s = t0;
    shaper.start(0.0, to_degrees(servos, present));
    let tail = 2.0 * f64::from(plan.shaper.ease_s) + 2.0;
    // Records for up to 10 minutes are allocated up front; a longer run keeps its start.
    let expected = ((targets.end_s().min(600.0) + tail) / dt) as usize + 16;
    summary.periods_s.reserve(expected);
    summary.setpoints_deg.reserve(expected);
    summary.cycles_s.reserve(expected);
    let mut end = Ending {
        active: [true; 3],
        fault: None,
        last_present: to_degrees(servos, present).map(|d| f64::from(d.0)),
    };
    summary.start_present_deg = end.last_present;
    let mut stopping = false;
    let mut last_write: Option<Instant> = None;
    let mut k: u64 = 0;
    loop {
        k += 1;
        let t = k as f64 * dt;
        if let Err(e) = hold_until_due(servos, clock, t0 + t, dt, &mut summary) {
            return Err(fail(e, summary, None, servos));
        }
        let end_s = targets.end_s();
        let wants_stop = stop.load(Ordering::Relaxed) && !stopping;
        if (t > end_s || wants_stop || end.fault.is_some()) && !stopping {
            stopping = true;
            summary.interrupted = wants_stop;
            shaper.stop(t as f32);
        }
        let (target, speech) = targets.at(t + plan.lead_s);
        let o = shaper.step(t as f32, target.map(Degrees), speech);
        let goals: [Ticks; 3] = std::array::from_fn(|i| servos.joints()[i].to_ticks(o.setpoint[i]));
        let now = Instant::now();
        if let Some(prev) = last_write {
            record(
                &mut summary.periods_s,
                now.duration_since(prev).as_secs_f64(),
            );
        }
        last_write = Some(now);
        if let Err(e) = servos.write_goals(goals, end.active) {
            summary.duration_s = t;
            return Err(fail(e, summary, None, servos));
        }
        summary.add_setpoint(&o, dt);
        summary.duration_s = t;
        if o.phase == Phase::Stopped || t > end_s + tail {
            break;
        }
        if end.fault.is_some() {
            // Open loop while the healthy joints ease out: a lost servo would stall each read.
            continue;
        }
        let checked = check_health(servos, plan, k, &mut summary, &mut end.last_present);
        record(&mut summary.cycles_s, now.elapsed().as_secs_f64());
        match checked {
            Ok(()) => targets.observe(o.setpoint.map(|d| d.0), end.last_present),
            Err(e @ BusError::PortGone(_)) => return Err(fail(e, summary, None, servos)),
            Err(e) => {
                let j = joint_of(servos, &e);
                if let Some(i) = j {
                    end.active[i] = false;
                }
                end.fault = Some((e, j));
            }
        }
    }
    finish(servos, plan, end, summary)
}

/// The run's error with what it did until then.
fn fail(error: BusError, mut summary: Summary, joint: Option<usize>, servos: &Servos) -> RunError {
    summary.note_bus(servos);
    RunError {
        error,
        summary: Box::new(summary),
        joint,
    }
}

/// Start from where the head is: the Bus Watchdog re-armed, goals := present, then torque
/// on. No jump. Returns the present positions.
fn start(servos: &mut Servos, plan: &Plan<'_>) -> Result<[Ticks; 3], BusError> {
    let ids = servos.joints().map(|j| j.id);
    servos.restart_silence_count();
    let (present, _) = servos.present()?;
    let watchdog = (plan.watchdog_ms / 20).min(127) as u8;
    for &id in &ids {
        servos.write(id, super::servos::addr::BUS_WATCHDOG, &[0])?;
        servos.write(id, super::servos::addr::BUS_WATCHDOG, &[watchdog])?;
    }
    servos.write_goals(present, [true; 3])?;
    servos.set_torque(&ids, true)?;
    Ok(present)
}

/// Waits for the period due at `due_s`, holding the goals while the clock says it has not
/// come. Holding, not sleeping: silence on the bus longer than the watchdog would stop the
/// servos for good. A read changes no goal (each goal packet stays one setpoint). Each false
/// return took a period of wall time, and a clock must not stand still forever (the playback
/// clock falls back to the wall clock), so even Ctrl-C waits here: an ease-out run faster
/// than real time would break the shaper's speed limits. Only a lost port ends the hold: any
/// other fault shows again in the next cycle's reads, which handle it.
fn hold_until_due(
    servos: &mut Servos,
    clock: &mut impl Clock,
    due_s: f64,
    dt: f64,
    summary: &mut Summary,
) -> Result<(), BusError> {
    while !clock.wait_until_within(due_s, dt) {
        summary.held_periods += 1;
        if let Err(e @ BusError::PortGone(_)) = servos.present() {
            return Err(e);
        }
    }
    Ok(())
}

/// The steady state's reads after each goal: present positions every cycle, and one of the
/// slow-rate reads (watchdog, temperature, current) in turn, then the hardware error of any
/// servo that raised its alert bit.
fn check_health(
    servos: &mut Servos,
    plan: &Plan<'_>,
    k: u64,
    summary: &mut Summary,
    last_present: &mut [f64; 3],
) -> Result<(), BusError> {
    let ids = servos.joints().map(|j| j.id);
    let (p, alerts) = servos.present()?;
    *last_present = to_degrees(servos, p).map(|d| f64::from(d.0));
    for ((peak, &angle), &limits) in summary
        .past_limit_deg
        .iter_mut()
        .zip(last_present.iter())
        .zip(&plan.limits_deg)
    {
        *peak = peak.max(past_limit(angle, limits));
    }
    // The slow-rate reads take turns, so no cycle carries more than one of them. An armed
    // watchdog takes every other temperature turn: a servo it stopped refuses goals without a
    // word (Sync Write has no reply), so it must be asked.
    let every = u64::from(plan.health_every.max(2));
    let watchdog_turn = plan.watchdog_ms > 0 && (k / every) % 2 == 1;
    if k.is_multiple_of(every) && watchdog_turn {
        if let Some(i) = servos.watchdog_fired()? {
            return Err(BusError::WatchdogFired {
                id: ids[i],
                axis: nod_core::Axis::ALL[i].name(),
            });
        }
    } else if k.is_multiple_of(every) {
        let t = servos.temperatures()?;
        for (peak, t) in summary.peak_temperature_c.iter_mut().zip(t) {
            *peak = (*peak).max(t);
        }
    } else if k % every == every / 2 {
        let c = servos.currents()?;
        for (peak, c) in summary.peak_current_raw.iter_mut().zip(c) {
            *peak = (*peak).max(c.unsigned_abs());
        }
    }
    // Every reply carries the alert bit; the register says which error it is.
    match servos.hardware_error(alerts)? {
        Some((i, status)) => Err(BusError::Hardware {
            id: ids[i],
            axis: nod_core::Axis::ALL[i].name(),
            status,
        }),
        None => Ok(()),
    }
}

/// How the loop ended: which joints are still driven, the fault if any, where the head was.
struct Ending {
    active: [bool; 3],
    fault: Option<(BusError, Option<usize>)>,
    last_present: [f64; 3],
}

/// After the ease-out: where the healthy joints ended, read one by one (this also makes sure
/// every goal sent has been taken by the bus before torque is handled), then torque as the
/// plan says for a clean end or a fault.
fn finish(
    servos: &mut Servos,
    plan: &Plan<'_>,
    mut end: Ending,
    mut summary: Summary,
) -> Result<Summary, RunError> {
    let ids = servos.joints().map(|j| j.id);
    for i in (0..3).filter(|&i| end.active[i]) {
        if let Ok(v) = servos.read_value(ids[i], super::servos::addr::PRESENT_POSITION, 4) {
            end.last_present[i] = f64::from(servos.joints()[i].to_degrees(Ticks(v as i32)).0);
        }
    }
    summary.final_present_deg = end.last_present;
    let healthy: Vec<u8> = (0..3).filter(|&i| end.active[i]).map(|i| ids[i]).collect();
    let torque = if end.fault.is_some() {
        plan.on_fault
    } else {
        plan.at_end
    };
    if torque == Torque::TorqueOff
        && let Err(e) = servos.set_torque(&healthy, false)
        && end.fault.is_none()
    {
        let j = joint_of(servos, &e);
        return Err(fail(e, summary, j, servos));
    }
    match end.fault {
        Some((error, joint)) => Err(fail(error, summary, joint, servos)),
        None => {
            summary.note_bus(servos);
            Ok(summary)
        }
    }
}
