//! The control loop when time misbehaves, on the simulated head over its pty (real-time clock,
//! so its Bus Watchdog counts wall time as a servo's does): a clock that stands still (the
//! sound stalled) makes the loop hold its goals and keep the servos' watchdog fed; a host that
//! goes silent for longer than the watchdog is told, and the head stays safe.
//!
//! Each body has an `#[ignore]`d hardware twin (`…_on_hardware`), run on the robot at
//! `NOD_PORT` with
//! `NOD_PORT=/dev/ttyUSB0 cargo test --release --features sim --test speak_stall -- --ignored`.

mod support;

use nod::bus::control::{RunError, Summary, WallClock, run};
use nod::bus::servos::BusError;
use nod::robot::{Robot, Torque};
use nod_sim::server::{Clock, Options, Server};
use nod_sim::world::World;
use std::sync::atomic::AtomicBool;
use support::head::{Rig, assert_safe, plan, robot, wild_trajectory};

/// The simulated head on the real-time clock: its Bus Watchdog counts wall time, as a real
/// servo's does.
fn realtime_sim(robot: &Robot) -> Server {
    let world = World::new(robot.shaper.joints).expect("head");
    let options = Options {
        clock: Clock::RealTime,
        ..Options::default()
    };
    Server::start(world, options).expect("simulator")
}

/// The wall clock, standing still for `stall_s` once loop time reaches `at_s` (as the playback
/// clock does while the sound stalls). `tell` says so a period at a time; without it the wait
/// just takes that long (a clock that knows nothing of the watchdog).
struct Stalling {
    wall: WallClock,
    at_s: f64,
    stall_s: f64,
    tell: bool,
}

impl nod::bus::control::Clock for Stalling {
    fn now_s(&self) -> f64 {
        let t = self.wall.now_s();
        if t < self.at_s {
            t
        } else {
            (t - self.stall_s).max(self.at_s)
        }
    }
    fn wait_until(&mut self, t: f64) {
        let shifted = if t < self.at_s { t } else { t + self.stall_s };
        self.wall.wait_until(shifted);
    }
    fn wait_until_within(&mut self, t: f64, limit_s: f64) -> bool {
        if !self.tell {
            self.wait_until(t);
            return true;
        }
        let shifted = if t < self.at_s { t } else { t + self.stall_s };
        if shifted - self.wall.now_s() > limit_s {
            self.wall.wait_until(self.wall.now_s() + limit_s);
            return false;
        }
        self.wall.wait_until(shifted);
        true
    }
}

/// The wild trajectory on the rig on the wall clock (the simulated head in real time: its
/// Bus Watchdog counts wall time, as a real servo's does), its clock standing still for
/// 300 ms at 1 s (`tell`: as [`Stalling`]).
fn run_through_a_stall(rig: &Rig, tell: bool) -> (Robot, Result<Summary, RunError>) {
    let robot = robot();
    assert!(robot.bus.watchdog_ms > 0 && robot.bus.watchdog_ms < 300);
    let traj = wild_trajectory();
    let mut servos = nod::bus::servos::Servos::for_robot(&rig.port(), &robot).expect("open");
    let mut clock = Stalling {
        wall: WallClock::start(),
        at_s: 1.0,
        stall_s: 0.3,
        tell,
    };
    let stop = AtomicBool::new(false);
    let plan = plan(&robot, &traj, Torque::Hold);
    let r = run(&mut servos, &plan, &mut clock, &stop);
    (robot, r)
}

fn while_the_clock_stands_still_the_loop_holds(rig: &Rig) -> Summary {
    let (robot, r) = run_through_a_stall(rig, true);
    let s = r.expect("a stalled sound is not a fault");
    // 300 ms at 100 Hz, give or take the period the stall starts in (fewer when sleeps overshoot
    // on a busy machine).
    assert!(
        (20..=31).contains(&s.held_periods),
        "held {} periods",
        s.held_periods
    );
    assert_eq!(rig.watchdogs_fired(&robot), vec![false; 3]);
    // Holding kept the bus busy: no silence near the 100 ms watchdog.
    assert!(
        s.max_silence_s < 0.05,
        "longest silence {} s",
        s.max_silence_s
    );
    assert_safe(&robot, &s);
    s
}

#[test]
fn while_the_clock_stands_still_the_loop_holds_and_the_watchdog_stays_quiet() {
    let rig = Rig::Sim(realtime_sim(&robot()));
    let s = while_the_clock_stands_still_the_loop_holds(&rig);
    // Every goal packet sent was taken (a servo the watchdog stopped refuses them).
    let Rig::Sim(server) = &rig else {
        unreachable!()
    };
    assert_eq!(server.goal_arrivals().len() as u64, s.setpoints);
}

#[test]
#[ignore = "needs a robot: NOD_PORT=/dev/ttyUSB0 cargo test --release --features sim --test speak_stall -- --ignored"]
fn while_the_clock_stands_still_the_loop_holds_on_hardware() {
    while_the_clock_stands_still_the_loop_holds(&Rig::hardware());
}

fn a_host_silent_for_longer_than_the_watchdog_is_told(rig: &Rig) {
    let (robot, r) = run_through_a_stall(rig, false);
    let e = r.expect_err("the servos stopped taking goals");
    assert!(
        matches!(e.error, BusError::WatchdogFired { .. }),
        "{}",
        e.error
    );
    assert!(
        e.error.to_string().contains("Bus Watchdog fired"),
        "{}",
        e.error
    );
    assert!(rig.watchdogs_fired(&robot).iter().all(|&f| f));
    // The summary shows the silence that did it.
    assert!(
        (0.29..0.6).contains(&e.summary.max_silence_s),
        "longest silence {} s",
        e.summary.max_silence_s
    );
    // Found within a few health turns of the silence (health reads every 10 cycles).
    assert!(
        e.summary.duration_s < 1.0 + 0.3 + 0.4,
        "noticed at {} s",
        e.summary.duration_s
    );
    assert_safe(&robot, &e.summary);
}

#[test]
fn a_host_silent_for_longer_than_the_watchdog_is_told_and_the_head_stays_safe() {
    a_host_silent_for_longer_than_the_watchdog_is_told(&Rig::Sim(realtime_sim(&robot())));
}

#[test]
#[ignore = "needs a robot: NOD_PORT=/dev/ttyUSB0 cargo test --release --features sim --test speak_stall -- --ignored"]
fn a_host_silent_for_longer_than_the_watchdog_is_told_on_hardware() {
    a_host_silent_for_longer_than_the_watchdog_is_told(&Rig::hardware());
}
