//! Driving the servos end to end: the Dynamixel backend and the control loop against the
//! simulated head over its pty (lockstep), every fault the simulator can inject: no panic, no
//! setpoint outside a limit, no jump, a clear error, and the head ends at neutral, holding or
//! limp as configured.
//!
//! Every test body that can run on a robot has an `#[ignore]`d hardware twin (`…_on_hardware`),
//! the same body on the robot at `NOD_PORT` (configured by `NOD_ROBOT`, default the built-in
//! robot.toml), run with
//! `NOD_PORT=/dev/ttyUSB0 cargo test --release --features sim --test speak -- --ignored`.
//! Simulated only, for a reason: the injected faults (retries, a lost or overloaded servo, the
//! port going away, the fault report of `nod speak`), `--render` and `--telemetry` (simulator
//! outputs), a port that does not exist, the default head's gravity sag, and servos set up to
//! refuse goals (that test rewrites the servos' position limits behind nod's back). A stalled
//! clock and a silent host: `tests/speak_stall.rs`.

use nod::bus::control::{StepClock, Summary, WallClock, run};
use nod::bus::servos::BusError;
use nod::robot::Torque;
use nod_sim::table::addr;
use std::sync::atomic::AtomicBool;
use support::head::{
    Rig, assert_ends_at_neutral, assert_safe, drive, open, plan, robot, sim, wild_trajectory,
    with_fault,
};

/// A clean run of the wild trajectory: inside the limits, no jump, ends at neutral.
fn full_run_is_safe_and_ends_at_neutral(rig: &Rig) -> Summary {
    let robot = robot();
    let s = drive(&robot, &rig.port(), rig.is_lockstep(), Torque::Hold).expect("a clean run");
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
    let rig = Rig::lockstep(&robot);
    let s = full_run_is_safe_and_ends_at_neutral(&rig);
    assert_eq!(s.retries, 0);
    assert!(s.setpoints > 300, "{} setpoints", s.setpoints);
    let Rig::Sim(server) = &rig else {
        unreachable!()
    };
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
#[ignore = "needs a robot: NOD_PORT=/dev/ttyUSB0 cargo test --release --features sim --test speak -- --ignored"]
fn a_run_is_safe_and_ends_at_neutral_on_hardware() {
    let s = full_run_is_safe_and_ends_at_neutral(&Rig::hardware());
    eprintln!(
        "real robot: {} setpoints, {} retries",
        s.setpoints, s.retries
    );
}

/// The first setpoint is where the head is: no jump at the start.
fn motion_starts_from_where_the_head_is(rig: &Rig) -> Summary {
    let robot = robot();
    let s = drive(&robot, &rig.port(), rig.is_lockstep(), Torque::Hold).expect("run");
    for i in 0..3 {
        let first = s.setpoints_deg[0][i];
        assert!(
            (first - s.start_present_deg[i]).abs() < 1.5,
            "axis {i}: first setpoint {first} vs present {}",
            s.start_present_deg[i]
        );
    }
    assert_safe(&robot, &s);
    s
}

#[test]
fn motion_starts_from_where_the_simulated_head_is() {
    let robot = robot();
    let s = motion_starts_from_where_the_head_is(&Rig::Sim(sim(&robot, [-10.0, 30.0, 8.0], "")));
    assert!(
        (s.start_present_deg[1] - 30.0).abs() < 0.2,
        "{:?}",
        s.start_present_deg
    );
}

#[test]
#[ignore = "needs a robot: NOD_PORT=/dev/ttyUSB0 cargo test --release --features sim --test speak -- --ignored"]
fn motion_starts_from_where_the_head_is_on_hardware() {
    motion_starts_from_where_the_head_is(&Rig::hardware());
}

/// Ctrl-C 1.2 s in: the run stops early, eased to neutral, safe.
fn ctrl_c_eases_to_neutral_before_torque_off(rig: &Rig) {
    let robot = robot();
    let traj = wild_trajectory();
    let mut servos = nod::bus::servos::Servos::for_robot(&rig.port(), &robot).expect("open");
    let stop = AtomicBool::new(false);
    struct StopAt<'a, C>(C, &'a AtomicBool);
    impl<C: nod::bus::control::Clock> nod::bus::control::Clock for StopAt<'_, C> {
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
    let plan = plan(&robot, &traj, Torque::Hold);
    let s = if rig.is_lockstep() {
        run(
            &mut servos,
            &plan,
            &mut StopAt(StepClock::default(), &stop),
            &stop,
        )
    } else {
        run(
            &mut servos,
            &plan,
            &mut StopAt(WallClock::start(), &stop),
            &stop,
        )
    }
    .expect("run");
    assert!(s.interrupted);
    assert!(s.duration_s < 3.0, "stopped early: {}", s.duration_s);
    assert_safe(&robot, &s);
    assert_ends_at_neutral(&robot, &s, &[0, 1, 2]);
}

#[test]
fn ctrl_c_eases_the_simulated_head_to_neutral_before_torque_off() {
    ctrl_c_eases_to_neutral_before_torque_off(&Rig::lockstep(&robot()));
}

#[test]
#[ignore = "needs a robot: NOD_PORT=/dev/ttyUSB0 cargo test --release --features sim --test speak -- --ignored"]
fn ctrl_c_eases_to_neutral_before_torque_off_on_hardware() {
    ctrl_c_eases_to_neutral_before_torque_off(&Rig::hardware());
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
/// `nod speak` on the rig (`extra` arguments after its target): it succeeds and prints the
/// summary; returns its stderr.
fn nod_speak_prints_a_summary(rig: &Rig, dir: &std::path::Path, extra: &[&str]) -> String {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_nod"))
        .current_dir(dir)
        .arg("speak")
        .args(rig.cli())
        .args(extra)
        .output()
        .expect("nod runs");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("setpoints") && err.contains("bus errors retried"),
        "{err}"
    );
    assert!(
        err.contains("peak angles pitch") && err.contains("time at limits"),
        "{err}"
    );
    err
}

#[test]
fn nod_speak_with_no_robot_drives_the_simulated_head_and_prints_a_summary() {
    let dir = tempfile::tempdir().expect("tempdir");
    let telemetry = dir.path().join("t.csv");
    let rig = Rig::lockstep(&robot());
    let err = nod_speak_prints_a_summary(&rig, dir.path(), &["--lockstep", "--telemetry", "t.csv"]);
    assert!(err.contains("simulated head:"), "{err}");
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
#[ignore = "needs a robot: NOD_PORT=/dev/ttyUSB0 cargo test --release --features sim --test speak -- --ignored"]
fn nod_speak_drives_the_robot_and_prints_a_summary_on_hardware() {
    let dir = tempfile::tempdir().expect("tempdir");
    nod_speak_prints_a_summary(&Rig::hardware(), dir.path(), &["--no-audio"]);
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

/// `nod ARGS… <rig>`.
fn nod_on(rig: &Rig, args: &[&str]) -> std::process::Output {
    let target = rig.cli();
    let mut all: Vec<&str> = args.to_vec();
    all.extend(target.iter().map(String::as_str));
    support::nod(&all)
}

/// `nod scan`, `nod config apply` and `nod jog` on the rig.
fn scan_config_apply_and_jog(rig: &Rig) {
    let robot = robot();
    let out = nod_on(rig, &["scan"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    for j in robot.shaper.joints {
        assert!(
            text.contains(&format!("ID {:>3}  {}", j.id, j.model.name())),
            "{text}"
        );
    }
    let out = nod_on(rig, &["config", "apply"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let yaw = robot.shaper.joints[1];
    let (a, b) = (yaw.to_ticks(yaw.min).0, yaw.to_ticks(yaw.max).0);
    assert!(
        text.contains(&format!(
            "yaw   ID {:>3}  Min Position Limit {:>12}",
            yaw.id,
            a.min(b)
        )),
        "{text}"
    );
    assert!(
        text.contains(&format!("Bus Watchdog {:>15}", robot.bus.watchdog_ms / 20)),
        "{text}"
    );
    // Halfway to yaw's upper limit, and well past pitch's.
    let half = format!("{:.1}", yaw.max.0 / 2.0);
    let out = nod_on(rig, &["jog", "yaw", "--to", &half]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let present = jogged_to(&out);
    assert!(
        (present - f64::from(yaw.max.0) / 2.0).abs() < 0.5,
        "{present}"
    );
    let out = nod_on(rig, &["jog", "pitch", "--step", "-90"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("outside pitch's limits"), "{err}");
    let out = nod_on(rig, &["jog", "elbow", "--to", "3"]);
    assert!(!out.status.success());
}

#[test]
fn scan_config_apply_and_jog_work_on_the_simulated_head() {
    // Each command gets a fresh simulated head of its own (`--sim`).
    scan_config_apply_and_jog(&Rig::lockstep(&robot()));
}

#[test]
#[ignore = "needs a robot: NOD_PORT=/dev/ttyUSB0 cargo test --release --features sim --test speak -- --ignored"]
fn scan_config_apply_and_jog_on_hardware() {
    scan_config_apply_and_jog(&Rig::hardware());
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

/// Ctrl-C on the real binary 1.5 s in: the summary says so, exit status 0; returns stderr.
fn ctrl_c_on_nod_speak(rig: &Rig, dir: &std::path::Path, extra: &[&str]) -> String {
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_nod"))
        .current_dir(dir)
        .args(["speak", "--no-audio"])
        .args(rig.cli())
        .args(extra)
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
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{err}");
    assert!(err.contains("(interrupted)"), "{err}");
    err
}

#[test]
fn ctrl_c_on_nod_speak_eases_out_and_exits_cleanly() {
    let dir = tempfile::tempdir().expect("tempdir");
    ctrl_c_on_nod_speak(
        &Rig::lockstep(&robot()),
        dir.path(),
        &["--telemetry", "t.csv"],
    );
    let csv = std::fs::read_to_string(dir.path().join("t.csv")).expect("telemetry");
    let last: Vec<f64> = support::parse_csv(&csv).1.pop().expect("rows");
    assert!(
        last[1..4].iter().all(|a| a.abs() < 0.1),
        "eased to neutral: {last:?}"
    );
}

#[test]
#[ignore = "needs a robot: NOD_PORT=/dev/ttyUSB0 cargo test --release --features sim --test speak -- --ignored"]
fn ctrl_c_on_nod_speak_eases_out_and_exits_cleanly_on_hardware() {
    let dir = tempfile::tempdir().expect("tempdir");
    ctrl_c_on_nod_speak(&Rig::hardware(), dir.path(), &[]);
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

/// `nod speak` on the wall clock asks for real-time scheduling and says what it got: as a user
/// who may have it (root here) SCHED_FIFO 40; as one who may not (`nobody`), normal
/// scheduling, said once with how to grant it.
#[test]
fn a_real_time_run_says_what_scheduling_its_loop_had() {
    let speak = |user: Option<&str>| {
        let mut cmd = match user {
            Some(u) => {
                let mut c = std::process::Command::new("runuser");
                c.args(["-u", u, "--", env!("CARGO_BIN_EXE_nod")]);
                c
            }
            None => std::process::Command::new(env!("CARGO_BIN_EXE_nod")),
        };
        let out = cmd
            .current_dir(std::env::temp_dir())
            .args(["speak", "--sim", "--no-audio"])
            .arg(support::sample_wav())
            .output()
            .expect("nod runs");
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(out.status.success(), "{err}");
        err
    };
    let root = support::is_root();
    let err = speak(None);
    let refused = "real-time scheduling refused";
    if root {
        assert!(
            err.contains("the control loop ran with real-time (SCHED_FIFO 40)"),
            "{err}"
        );
        assert!(!err.contains(refused), "{err}");
    }
    let err = if root { speak(Some("nobody")) } else { err };
    if root || err.contains(refused) {
        assert!(
            err.contains("the control loop ran with normal scheduling"),
            "{err}"
        );
        assert_eq!(err.matches(refused).count(), 1, "said once: {err}");
        assert!(
            err.contains("rtprio") && err.contains("CAP_SYS_NICE"),
            "{err}"
        );
    }
}
