//! `nod sim` serves the simulated head like a U2D2: ROBOTIS's official Python SDK pings,
//! reads, writes, sync-writes, sync-reads and fast-sync-reads it through the pty the command
//! prints, and the telemetry CSV shows the head following the SDK's goals.

mod support;

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};

/// `nod sim ARGS…` started in the background; returns it and the pty path it printed.
fn start_sim(args: &[&str]) -> (Child, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_nod"))
        .arg("sim")
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("nod sim starts");
    let mut line = String::new();
    let stdout = child.stdout.take().expect("stdout");
    BufReader::new(stdout)
        .read_line(&mut line)
        .expect("path line");
    (child, line.trim().to_string())
}

/// Ctrl-C, as a user would stop it; returns its stderr.
fn interrupt(child: Child) -> String {
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill");
    assert!(status.success());
    let out = child.wait_with_output().expect("nod sim exits");
    assert!(out.status.success(), "nod sim exit status {:?}", out.status);
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn python() -> std::path::PathBuf {
    let p = support::root().join(".venv/bin/python");
    assert!(
        p.exists(),
        "{} is missing: run scripts/setup (it installs dynamixel-sdk)",
        p.display()
    );
    p
}

#[test]
fn the_official_sdk_drives_the_simulated_head_through_the_pty() {
    let dir = tempfile::tempdir().expect("tempdir");
    let telemetry = dir.path().join("telemetry.csv");
    let (child, path) = start_sim(&[
        "--lockstep-ms",
        "10",
        "--telemetry",
        telemetry.to_str().expect("utf-8"),
    ]);
    assert!(path.starts_with("/dev/pts/"), "prints the pty path: {path}");
    let sdk = Command::new(python())
        .arg(support::root().join("tests/sdk/sdk_session.py"))
        .arg(&path)
        .output()
        .expect("python runs");
    let log = interrupt(child);
    assert!(
        sdk.status.success(),
        "SDK session failed: {}",
        String::from_utf8_lossy(&sdk.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&sdk.stdout).expect("JSON");
    for id in ["1", "2", "3"] {
        assert_eq!(v["ping"][id], serde_json::json!([1020, 0, 0]), "ping {id}");
    }
    assert_eq!(v["broadcast_ping"], serde_json::json!([1, 2, 3]));
    assert_eq!(v["rdt_write"], serde_json::json!([0, 0]));
    assert_eq!(v["rdt_read"], serde_json::json!([0, 0, 0]));
    assert_eq!(v["stuffed_write"], serde_json::json!([0, 0]));
    assert_eq!(
        v["stuffed_read"],
        serde_json::json!([[255, 255, 255, 255, 253, 0, 0, 0], 0, 0]),
        "a payload with FF FF FD survives stuffing both ways"
    );
    assert_eq!(
        v["eeprom_torque_on"],
        serde_json::json!([0, 7]),
        "access error"
    );
    assert_eq!(v["sync_failures"], 0);
    assert_eq!(v["fast_sync_read_result"], 0);
    for id in ["1", "2", "3"] {
        let goal = v["goal"][id].as_i64().expect("goal");
        let seen = v["sync_read"][id].as_i64().expect("present");
        // Pitch carries the head against gravity: the P-only loop sags it a few ticks.
        assert!((seen - goal).abs() <= 12, "ID {id}: {seen} vs goal {goal}");
        assert_eq!(
            v["fast_sync_read"][id], v["sync_read"][id],
            "fast = plain sync read"
        );
    }
    assert!(log.contains("stopped after 1.00 s simulated"), "{log}");
    let csv = std::fs::read_to_string(&telemetry).expect("telemetry written");
    let (_, rows) = support::parse_csv(&csv);
    assert!(rows.len() >= 100, "{} telemetry rows", rows.len());
    // Before the SDK turned torque on, no goal was commanded: none is recorded (a servo's
    // factory Goal Position, 0 ticks, would read as −180°).
    assert!(
        rows[0][1..4].iter().all(|g| g.is_nan()),
        "row 0: {:?}",
        rows[0]
    );
    let last = rows.last().expect("rows");
    // yaw: goal 2048 - 228 ticks on the default (normal) mount = -20.04°.
    assert!((last[2] + 20.04).abs() < 0.01, "commanded yaw {}", last[2]);
    assert!((last[5] + 20.04).abs() < 0.5, "simulated yaw {}", last[5]);
}

/// Every check `tests/sdk/emanual_checks.py` makes, each an e-manual behaviour (the script
/// cites the section beside it).
const EMANUAL_CHECKS: [&str; 19] = [
    "gain_defaults",
    "indirect_address_defaults",
    "goal_pwm",
    "goal_current",
    "goal_velocity",
    "goal_position_limits",
    "operating_mode_values",
    "extended_position_mode",
    "error_codes",
    "indirect_address_and_data",
    "realtime_tick",
    "present_pwm",
    "bus_watchdog_locks_every_goal",
    "status_return_level_0",
    "fast_bulk_read",
    "clear_multi_turn",
    "reboot_takes_its_boot_time",
    "broadcast_factory_reset_all_is_ignored",
    "duplicate_ids_collide",
];

#[test]
fn the_simulated_servos_behave_as_the_e_manual_says_to_the_official_sdk() {
    // The real-time clock: boot time, Realtime Tick and Bus Watchdog count wall time.
    let (child, path) = start_sim(&[]);
    let sdk = Command::new(python())
        .arg(support::root().join("tests/sdk/emanual_checks.py"))
        .arg(&path)
        .output()
        .expect("python runs");
    interrupt(child);
    assert!(
        sdk.status.success(),
        "SDK checks failed to run: {}",
        String::from_utf8_lossy(&sdk.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&sdk.stdout).expect("JSON");
    let checks = v.as_array().expect("a list of checks");
    let names: Vec<&str> = checks.iter().filter_map(|c| c["name"].as_str()).collect();
    assert_eq!(names, EMANUAL_CHECKS, "every check ran, in order");
    let failed: Vec<String> = checks
        .iter()
        .filter(|c| c["ok"] != serde_json::json!(true))
        .map(|c| format!("{} ({}): {}", c["name"], c["section"], c["detail"]))
        .collect();
    assert!(
        failed.is_empty(),
        "unlike the e-manual:\n{}",
        failed.join("\n")
    );
}

#[test]
fn bad_fault_specs_and_clock_settings_are_refused_clearly() {
    let out = support::nod(&["sim", "--fault", "drop=2"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("fault `drop=2`") && err.contains("0..=1"),
        "{err}"
    );
    let out = support::nod(&["sim", "--lockstep-ms", "0"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--lockstep-ms"));
}

#[test]
fn nod_render_makes_a_video_from_telemetry_and_refuses_bad_telemetry() {
    let dir = tempfile::tempdir().expect("tempdir");
    let csv = dir.path().join("t.csv");
    let mut text = String::from(nod_sim::world::TELEMETRY_HEADER);
    for k in 0..=50 {
        let t = f64::from(k) * 0.02;
        let yaw = 20.0 * (t * 4.0).sin();
        text.push_str(&format!("\n{t:.3},0,{yaw:.3},0,0,{yaw:.3},0"));
    }
    std::fs::write(&csv, &text).expect("write");
    let mp4 = dir.path().join("head.mp4");
    let frames = dir.path().join("frames");
    let wav = support::sample_wav();
    let out = support::nod(&[
        "render",
        csv.to_str().expect("utf-8"),
        "-o",
        mp4.to_str().expect("utf-8"),
        "--audio",
        wav.to_str().expect("utf-8"),
        "--frames",
        frames.to_str().expect("utf-8"),
        "--fps",
        "10",
        "--size",
        "160x120",
        "--fast",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(std::fs::metadata(&mp4).expect("mp4").len() > 1000);
    assert_eq!(std::fs::read_dir(&frames).expect("frames").count(), 11);

    std::fs::write(
        &csv,
        format!("{}\n0.0,1,2,3\n", nod_sim::world::TELEMETRY_HEADER),
    )
    .expect("write");
    let bad = dir.path().join("bad.mp4");
    let out = support::nod(&[
        "render",
        csv.to_str().expect("utf-8"),
        "-o",
        bad.to_str().expect("utf-8"),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("line 2: 4 fields, expected 7"), "{err}");
    assert!(!bad.exists(), "nothing written");
}
