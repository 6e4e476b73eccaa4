//! Driving the servos end to end: the Dynamixel backend and the control loop against the
//! simulated head over its pty (lockstep), and — with `NOD_PORT=/dev/ttyUSB0` — the same test
//! bodies against a real robot configured by `NOD_ROBOT` (default: the built-in robot.toml).
//! Every fault the simulator can inject: no panic, no setpoint outside a limit, no jump, a
//! clear error, and the head ends at neutral, holding or limp as configured.

use nod::bus::control::{RunError, StepClock, Summary, WallClock, run};
use nod::bus::servos::BusError;
use nod::robot::{Robot, Torque};
use nod_sim::server::{Clock, Options, Server};
use nod_sim::table::addr;
use nod_sim::world::World;
use std::sync::atomic::AtomicBool;
use support::head::{
    assert_ends_at_neutral, assert_safe, drive, open, plan, robot, sim, wild_trajectory, with_fault,
};

/// The test body shared by the simulated head and a real robot.
fn full_run_is_safe_and_ends_at_neutral(port: &str, lockstep: bool) -> Summary {
    let robot = robot();
    let s = drive(&robot, port, lockstep, Torque::Hold).expect("a clean run");
    assert_safe(&robot, &s);
    assert_ends_at_neutral(&robot, &s, &[0, 1, 2]);
    let limited = s.time_at_limit_s.iter().filter(|t| **t > 0.1).count();
    assert!(
        limited >= 2,
        "the wild input reaches the limits: {:?}",
        s.time_at_limit_s
    );
    for i in 0..3 {
        assert!(
            s.final_present_deg[i].abs() < 3.0,
            "present at the end: {:?}",
            s.final_present_deg
        );
    }
    s
}

#[test]
fn a_run_on_the_simulated_head_is_safe_and_ends_at_neutral_then_limp() {
    let robot = robot();
    let server = sim(&robot, [0.0; 3], "");
    let s = full_run_is_safe_and_ends_at_neutral(&server.path().display().to_string(), true);
    assert_eq!(s.retries, 0);
    assert!(s.setpoints > 300, "{} setpoints", s.setpoints);
    let world = server.world();
    // Default at_end = "torque-off".
    for j in robot.shaper.joints {
        let servo = world.bus().servo(j.id).expect("servo");
        assert_eq!(
            servo.get(addr::TORQUE_ENABLE),
            0,
            "servo {} limp at the end",
            j.id
        );
    }
}

#[test]
fn a_run_on_the_real_robot_when_nod_port_is_set() {
    let Some(port) = std::env::var_os("NOD_PORT") else {
        eprintln!(
            "skipped: NOD_PORT is not set (set it to the robot's serial port to run this on hardware)"
        );
        return;
    };
    let s = full_run_is_safe_and_ends_at_neutral(&port.to_string_lossy(), false);
    eprintln!(
        "real robot: {} setpoints, {} retries",
        s.setpoints, s.retries
    );
}

#[test]
fn motion_starts_from_where_the_head_is() {
    let robot = robot();
    let server = sim(&robot, [-10.0, 30.0, 8.0], "");
    let s = drive(
        &robot,
        &server.path().display().to_string(),
        true,
        Torque::Hold,
    )
    .expect("run");
    for i in 0..3 {
        let first = s.setpoints_deg[0][i];
        assert!(
            (first - s.start_present_deg[i]).abs() < 1.5,
            "axis {i}: first setpoint {first} vs present {}",
            s.start_present_deg[i]
        );
    }
    assert!(
        (s.start_present_deg[1] - 30.0).abs() < 0.2,
        "{:?}",
        s.start_present_deg
    );
    assert_safe(&robot, &s);
}

#[test]
fn ctrl_c_eases_to_neutral_before_torque_off() {
    let robot = robot();
    let server = sim(&robot, [0.0; 3], "");
    let traj = wild_trajectory();
    let mut servos = open(&robot, &server);
    let stop = AtomicBool::new(false);
    struct StopAt<'a>(StepClock, &'a AtomicBool);
    impl nod::bus::control::Clock for StopAt<'_> {
        fn now_s(&self) -> f64 {
            self.0.now_s()
        }
        fn wait_until(&mut self, t: f64) {
            self.0.wait_until(t);
            if t >= 1.2 {
                self.1.store(true, std::sync::atomic::Ordering::Relaxed);
            }
        }
    }
    let s = run(
        &mut servos,
        &plan(&robot, &traj, Torque::Hold),
        &mut StopAt(StepClock::default(), &stop),
        &stop,
    )
    .expect("run");
    assert!(s.interrupted);
    assert!(s.duration_s < 3.0, "stopped early: {}", s.duration_s);
    assert_safe(&robot, &s);
    assert_ends_at_neutral(&robot, &s, &[0, 1, 2]);
}

#[test]
fn transient_faults_are_retried_and_the_run_completes() {
    let robot = robot();
    for spec in [
        "drop=0.03,seed=1",
        "crc=0.03,seed=2",
        "garbage=0.05,seed=3",
        "late=0.01:60,seed=4",
    ] {
        let (r, _server) = with_fault(spec);
        let s = r.unwrap_or_else(|e| panic!("{spec}: {e}"));
        // Noise before a reply is skipped by the client's framing; the others cost a retry.
        assert!(
            s.retries > 0 || spec.starts_with("garbage"),
            "{spec}: faults retried"
        );
        assert_safe(&robot, &s);
        assert_ends_at_neutral(&robot, &s, &[0, 1, 2]);
    }
}

#[test]
fn a_lost_or_failing_servo_stops_the_run_and_the_others_ease_to_neutral_and_hold() {
    let robot = robot();
    for (spec, id, what) in [
        ("vanish=3@1.0", 3u8, "does not answer"),
        ("overload=2@1.0", 2, "overload"),
        ("overheat=1@1.5", 1, "overheating"),
    ] {
        let (r, server) = with_fault(spec);
        let e = r.expect_err(spec);
        let msg = e.error.to_string();
        assert!(
            msg.contains(&format!("servo {id}")) && msg.contains(what),
            "{spec}: {msg}"
        );
        let failed = robot.shaper.joints.iter().position(|j| j.id == id);
        assert_eq!(e.joint, failed, "{spec}");
        assert_safe(&robot, &e.summary);
        let healthy: Vec<usize> = (0..3).filter(|i| Some(*i) != failed).collect();
        assert_ends_at_neutral(&robot, &e.summary, &healthy);
        assert!(e.summary.duration_s < 3.0, "{spec}: stopped early");
        // on_fault = hold: the healthy servos keep their torque, holding neutral.
        let world = server.world();
        for &i in &healthy {
            let j = robot.shaper.joints[i];
            let s = world.bus().servo(j.id).expect("servo");
            assert_eq!(
                s.get(addr::TORQUE_ENABLE),
                1,
                "{spec}: servo {} holds",
                j.id
            );
            let goal = j.to_degrees(nod_core::units::Ticks(s.get(addr::GOAL_POSITION) as i32));
            assert!(
                goal.0.abs() < 0.1,
                "{spec}: servo {} holds neutral, goal {goal:?}",
                j.id
            );
        }
    }
}

#[test]
fn on_fault_torque_off_leaves_the_healthy_servos_limp() {
    let robot = robot();
    let server = sim(&robot, [0.0; 3], "vanish=3@1.0");
    let e = drive(
        &robot,
        &server.path().display().to_string(),
        true,
        Torque::TorqueOff,
    )
    .expect_err("fault");
    assert!(matches!(e.error, BusError::Silent { id: 3, .. }));
    let world = server.world();
    for id in [1u8, 2] {
        assert_eq!(
            world
                .bus()
                .servo(id)
                .expect("servo")
                .get(addr::TORQUE_ENABLE),
            0
        );
    }
}

#[test]
fn the_port_going_away_stops_at_once_with_a_clear_error() {
    let robot = robot();
    let (r, _server) = with_fault("port-gone@1.0");
    let e = r.expect_err("port gone");
    assert!(matches!(e.error, BusError::PortGone(_)), "{}", e.error);
    assert!(
        e.error.to_string().contains("serial port went away"),
        "{}",
        e.error
    );
    assert_eq!(e.joint, None);
    assert_safe(&robot, &e.summary);
    assert!(
        (e.summary.duration_s - 1.0).abs() < 0.05,
        "{}",
        e.summary.duration_s
    );
}

mod support;

/// The README's main command: `nod speak` with no flags (bundled sample, bundled model, the
/// simulated head) — here in lockstep so the test is quick — prints its summary.
#[test]
fn nod_speak_with_no_robot_drives_the_simulated_head_and_prints_a_summary() {
    let dir = tempfile::tempdir().expect("tempdir");
    let telemetry = dir.path().join("t.csv");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_nod"))
        .current_dir(dir.path())
        .args(["speak", "--lockstep", "--telemetry", "t.csv"])
        .output()
        .expect("nod runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("simulated head:") && err.contains("setpoints"),
        "{err}"
    );
    assert!(
        err.contains("peak angles pitch") && err.contains("time at limits"),
        "{err}"
    );
    let csv = std::fs::read_to_string(&telemetry).expect("telemetry");
    let (_, rows) = support::parse_csv(&csv);
    let moved = rows.iter().map(|r| r[5].abs()).fold(0.0f64, f64::max);
    assert!(moved > 1.0, "the simulated head turned: peak yaw {moved}°");
    let last = rows.last().expect("rows");
    assert!(
        last[1..4].iter().all(|a| a.abs() < 0.1),
        "ends commanded at neutral: {last:?}"
    );
}

#[test]
fn nod_speak_reports_a_fault_clearly_and_renders_only_in_simulation() {
    let out = support::nod(&["speak", "--lockstep", "--fault", "overload=2@1.0"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("servo 2 (pitch) reports a hardware error: overload")
            && err.contains("the other joints eased to neutral"),
        "{err}"
    );
    let dir = tempfile::tempdir().expect("tempdir");
    let toml = dir.path().join("robot.toml");
    std::fs::write(&toml, nod::robot::DEFAULT_TOML).expect("write");
    let out = support::nod(&[
        "speak",
        "--robot",
        toml.to_str().expect("utf-8"),
        "--render",
        "x.mp4",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("add --sim"));
}

#[test]
fn nod_speak_render_writes_a_video_with_the_speech() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mp4 = dir.path().join("head.mp4");
    let out = support::nod(&[
        "speak",
        "--lockstep",
        "--render",
        mp4.to_str().expect("utf-8"),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let probe = std::process::Command::new("ffprobe")
        .args([
            "-v",
            "error",
            "-show_entries",
            "stream=codec_type",
            "-of",
            "csv=p=0",
        ])
        .arg(&mp4)
        .output()
        .expect("ffprobe");
    let streams = String::from_utf8_lossy(&probe.stdout);
    assert!(
        streams.contains("video") && streams.contains("audio"),
        "{streams}"
    );
}

#[test]
fn scan_config_apply_and_jog_work_on_the_simulated_head() {
    let out = support::nod(&["scan", "--sim"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    for id in [1, 2, 3] {
        assert!(
            text.contains(&format!("ID   {id}  XM430-W350   firmware 48")),
            "{text}"
        );
    }
    let out = support::nod(&["config", "apply", "--sim"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Default yaw limits ±60° around 2048 on a normal mount: 2048 ∓ 683 ticks.
    assert!(
        text.contains("yaw   ID   1  Min Position Limit         1365"),
        "{text}"
    );
    assert!(
        text.contains("yaw   ID   1  Max Position Limit         2731"),
        "{text}"
    );
    assert!(text.contains("Bus Watchdog               5"), "{text}");
    let out = support::nod(&["jog", "yaw", "--to", "30", "--sim"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let present = jogged_to(&out);
    assert!((present - 30.0).abs() < 0.5, "{text}");
    let out = support::nod(&["jog", "pitch", "--step", "-90", "--sim"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("outside pitch's limits"), "{err}");
    let out = support::nod(&["jog", "elbow", "--to", "3", "--sim"]);
    assert!(!out.status.success());
}

/// The jogged joint's present angle, from `nod jog`'s line.
fn jogged_to(out: &std::process::Output) -> f64 {
    let text = String::from_utf8_lossy(&out.stdout);
    text.split("present ")
        .nth(1)
        .and_then(|s| s.split('°').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("present angle in {text}"))
}

#[test]
fn a_sagging_pitch_is_reported_and_the_load_margin_keeps_it_within_its_limit() {
    // Without a margin the head, held at its 25° limit, sags past it under gravity: said so.
    let dir = tempfile::tempdir().expect("tempdir");
    let toml = dir.path().join("robot.toml");
    let no_margin =
        nod::robot::DEFAULT_TOML.replace("load_margin_deg = 1.5", "load_margin_deg = 0.0");
    assert_ne!(no_margin, nod::robot::DEFAULT_TOML);
    std::fs::write(&toml, no_margin).expect("write");
    let robot = toml.to_str().expect("utf-8");
    let out = support::nod(&["jog", "pitch", "--to", "25", "--sim", "--robot", robot]);
    let err = String::from_utf8_lossy(&out.stderr);
    let at = jogged_to(&out);
    assert!(at > 25.5, "sagged past the limit: {at}°");
    assert!(
        err.contains("pitch went") && err.contains("past its limit under load"),
        "{err}"
    );
    // The default robot keeps 1.5° in hand: the same jog stops inside the limit, silently.
    let out = support::nod(&["jog", "pitch", "--to", "25", "--sim"]);
    let err = String::from_utf8_lossy(&out.stderr);
    let at = jogged_to(&out);
    assert!((23.5..=25.0).contains(&at), "held within the limit: {at}°");
    assert!(!err.contains("past its limit"), "{err}");
}

#[test]
fn a_real_port_that_does_not_exist_is_a_clear_error() {
    let dir = tempfile::tempdir().expect("tempdir");
    let toml = dir.path().join("robot.toml");
    std::fs::write(
        &toml,
        nod::robot::DEFAULT_TOML.replace("port = \"auto\"", "port = \"/dev/nod-no-such-port\""),
    )
    .expect("write");
    let out = support::nod(&[
        "speak",
        "--no-audio",
        "--robot",
        toml.to_str().expect("utf-8"),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("/dev/nod-no-such-port: cannot open the serial port"),
        "{err}"
    );
}

/// Ctrl-C on the real binary: the head eases to neutral, the summary says so, exit status 0.
#[test]
fn ctrl_c_on_nod_speak_eases_out_and_exits_cleanly() {
    let dir = tempfile::tempdir().expect("tempdir");
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_nod"))
        .current_dir(dir.path())
        .args(["speak", "--no-audio", "--telemetry", "t.csv"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("nod speak starts");
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let killed = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill");
    assert!(killed.success());
    let out = child.wait_with_output().expect("exits");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("(interrupted)"), "{err}");
    let csv = std::fs::read_to_string(dir.path().join("t.csv")).expect("telemetry");
    let last: Vec<f64> = support::parse_csv(&csv).1.pop().expect("rows");
    assert!(
        last[1..4].iter().all(|a| a.abs() < 0.1),
        "eased to neutral: {last:?}"
    );
}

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

fn watchdogs_fired(server: &Server, robot: &Robot) -> Vec<bool> {
    let world = server.world();
    robot
        .shaper
        .joints
        .iter()
        .map(|j| world.bus().servo(j.id).expect("servo").watchdog_tripped())
        .collect()
}

/// The wild trajectory on the real-time simulated head, its clock standing still for 300 ms
/// at 1 s (`tell`: as [`Stalling`]).
fn run_through_a_stall(tell: bool) -> (Robot, Server, Result<Summary, RunError>) {
    let robot = robot();
    assert!(robot.bus.watchdog_ms > 0 && robot.bus.watchdog_ms < 300);
    let server = realtime_sim(&robot);
    let traj = wild_trajectory();
    let mut servos = open(&robot, &server);
    let mut clock = Stalling {
        wall: WallClock::start(),
        at_s: 1.0,
        stall_s: 0.3,
        tell,
    };
    let stop = AtomicBool::new(false);
    let plan = plan(&robot, &traj, Torque::Hold);
    let r = run(&mut servos, &plan, &mut clock, &stop);
    (robot, server, r)
}

#[test]
fn while_the_clock_stands_still_the_loop_holds_and_the_watchdog_stays_quiet() {
    let (robot, server, r) = run_through_a_stall(true);
    let s = r.expect("a stalled sound is not a fault");
    // 300 ms at 100 Hz, give or take the period the stall starts in (fewer when sleeps overshoot
    // on a busy machine).
    assert!(
        (20..=31).contains(&s.held_periods),
        "held {} periods",
        s.held_periods
    );
    assert_eq!(watchdogs_fired(&server, &robot), vec![false; 3]);
    // Holding kept the bus busy: no silence near the 100 ms watchdog.
    assert!(
        s.max_silence_s < 0.05,
        "longest silence {} s",
        s.max_silence_s
    );
    // Every goal packet sent was taken (a servo the watchdog stopped refuses them).
    assert_eq!(server.goal_arrivals().len() as u64, s.setpoints);
    assert_safe(&robot, &s);
}

#[test]
fn a_host_silent_for_longer_than_the_watchdog_is_told_and_the_head_stays_safe() {
    let (robot, server, r) = run_through_a_stall(false);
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
    assert!(watchdogs_fired(&server, &robot).iter().all(|&f| f));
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
fn servos_that_would_refuse_the_goals_are_named_before_anything_moves() {
    let robot = robot();
    let server = sim(&robot, [0.0; 3], "");
    let mut servos = open(&robot, &server);
    servos
        .check_ready()
        .expect("factory settings take every goal");
    let pitch = robot.shaper.joints[0].id;
    // A Min Position Limit above robot.toml's min_deg: the servo would drop those goals
    // without a reply, so the run must not start.
    servos
        .write(pitch, addr::MIN_POSITION_LIMIT, &2000i32.to_le_bytes())
        .expect("EEPROM write with torque off");
    let e = servos
        .check_ready()
        .expect_err("limits narrower than robot.toml's");
    assert!(
        matches!(e, BusError::NotConfigured { id, .. } if id == pitch),
        "{e}"
    );
    let text = e.to_string();
    assert!(
        text.contains("(pitch): its Position Limits are 2000..4095 ticks")
            && text.contains("nod config apply"),
        "{text}"
    );
    servos
        .write(pitch, addr::MIN_POSITION_LIMIT, &0i32.to_le_bytes())
        .expect("write");
    servos
        .write(pitch, addr::OPERATING_MODE, &[1])
        .expect("velocity mode");
    let text = servos.check_ready().expect_err("velocity mode").to_string();
    assert!(
        text.contains("Operating Mode is 1, not position control"),
        "{text}"
    );
}
