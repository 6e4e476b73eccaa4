//! `robot.toml`, `nod config` and `nod limits` through the real binary: every shaped setpoint
//! stays inside the configured limits whatever the input, and bad configurations are named.

mod support;
use support::{nod, parse_csv, s, sample_wav};

#[test]
fn config_init_writes_the_default_and_does_not_overwrite() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("robot.toml");
    assert!(nod(&["config", "init", "-o", s(&path)]).status.success());
    assert_eq!(
        std::fs::read_to_string(&path).expect("written"),
        nod::robot::DEFAULT_TOML
    );
    let again = nod(&["config", "init", "-o", s(&path)]);
    assert_eq!(again.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&again.stderr).contains("use --force"));
    let check = nod(&["config", "check", "--robot", s(&path)]);
    let text = String::from_utf8_lossy(&check.stdout);
    assert!(
        check.status.success() && text.contains("yaw") && text.contains("ID   1 XM430-W350"),
        "{text}"
    );
}

#[test]
fn a_bad_robot_toml_is_refused_naming_the_key() {
    let dir = tempfile::tempdir().expect("tmp");
    let traj = dir.path().join("t.csv");
    std::fs::write(
        &traj,
        "time_s,pitch_deg,yaw_deg,roll_deg\n0.0,0,0,0\n0.01,1,1,1\n",
    )
    .expect("csv");
    for (from, to, needle) in [
        (
            "max_deg = 25.0",
            "max_deg = 25.0\nmax_torque = 3",
            "unknown field `max_torque`",
        ),
        (
            "min_deg = -60.0",
            "min_deg = 70.0",
            "joints.yaw.max_deg = 60 is outside the allowed range 70.5..=180",
        ),
        (
            "max_velocity_deg_s = 100.0",
            "max_velocity_deg_s = 900.0",
            "joints.roll.max_velocity_deg_s = 900 is outside the allowed range 1..=276",
        ),
        ("ease_s = 1.5", "ease_s = \"slow\"", "ease_s"),
        (
            "zero_offset_ticks = 2048",
            "zero_offset_ticks = 0",
            "joints.pitch.min_deg = -25 is outside the allowed range 0..=359.9",
        ),
    ] {
        let robot = dir.path().join("robot.toml");
        std::fs::write(&robot, nod::robot::DEFAULT_TOML.replacen(from, to, 1)).expect("toml");
        let out = nod(&["limits", s(&traj), "--robot", s(&robot)]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{err}");
        assert!(
            err.contains(needle) && err.contains("robot.toml"),
            "{needle}: {err}"
        );
    }
}

#[test]
fn any_trajectory_is_shaped_inside_the_limits() {
    let dir = tempfile::tempdir().expect("tmp");
    let traj = dir.path().join("wild.csv");
    let mut csv = String::from("time_s,pitch_deg,yaw_deg,roll_deg\n");
    for i in 0..600 {
        let t = f64::from(i) * 0.01;
        let (p, y, r) = match i {
            100..=110 => ("NaN".to_string(), "inf".to_string(), "-inf".to_string()),
            200..=260 => ("90".into(), "-500".into(), "1e30".into()),
            _ => (
                format!("{}", 40.0 * (t * 9.0).sin()),
                format!("{}", 80.0 * (t * 3.0).cos()),
                format!("{}", if i % 2 == 0 { 30 } else { -30 }),
            ),
        };
        csv += &format!("{t:.2},{p},{y},{r}\n");
    }
    std::fs::write(&traj, csv).expect("csv");
    let (shaped, json, plot) = (
        dir.path().join("shaped.csv"),
        dir.path().join("r.json"),
        dir.path().join("p.png"),
    );
    let out = nod(&[
        "limits",
        s(&traj),
        "-o",
        s(&shaped),
        "--json",
        s(&json),
        "--plot",
        s(&plot),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // 11 non-finite rows; the tick after the last one still interpolates with it: 12 held.
    assert!(String::from_utf8_lossy(&out.stdout).contains("12 non-finite inputs held"));
    let robot = nod::robot::Robot::load(None).expect("default");
    let (_, rows) = parse_csv(&std::fs::read_to_string(&shaped).expect("shaped"));
    assert!(rows.len() > 600);
    let dt = 1.0 / f64::from(robot.shaper.control_rate_hz);
    for (k, j) in robot.shaper.joints.iter().enumerate() {
        let (lo, hi, v, a) = (
            f64::from(j.min.0),
            f64::from(j.max.0),
            f64::from(j.max_velocity.0),
            f64::from(j.max_acceleration.0),
        );
        let mut prev_v = 0.0;
        for w in rows.windows(2) {
            let (x0, x1) = (w[0][k + 1], w[1][k + 1]);
            assert!(
                x1.is_finite() && x1 >= lo - 1e-3 && x1 <= hi + 1e-3,
                "axis {k}: {x1}"
            );
            // The CSV rounds to 1e-4°, so speeds carry up to 0.02 °/s of rounding.
            let speed = (x1 - x0) / dt;
            assert!(speed.abs() <= v * 1.001 + 0.02, "axis {k}: {speed} °/s");
            assert!(
                ((speed - prev_v) / dt).abs() <= a * 1.001 + 4.0,
                "axis {k}: {} °/s²",
                (speed - prev_v) / dt
            );
            prev_v = speed;
        }
        // Eases out to neutral at the end.
        assert!(
            (rows.last().expect("rows")[k + 1] - f64::from(robot.shaper.neutral[k].0)).abs() < 1e-3
        );
    }
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&json).expect("json")).expect("parse");
    assert_eq!(r["input_faults"], 12);
    for axis in ["pitch", "yaw", "roll"] {
        let a = &r["axes"][axis];
        assert!(
            a["at_limit_share"].as_f64().expect("share") > 0.01,
            "{axis} reaches its limits"
        );
        assert!(
            a["peak_velocity_in_deg_s"]
                .as_f64()
                .expect("peak")
                .is_finite(),
            "{axis}"
        );
        // Pitch follows within the 500 ms window despite the NaN rows. Yaw and roll are driven
        // far past their limits (±80° and ±30° square waves, 1e30): a delay is reported only
        // where the correlation peaks inside the window, never its edge (500 ms) or beyond.
        let delay = a["delay_ms"].as_f64();
        if axis == "pitch" {
            assert!(delay.is_some(), "pitch: {}", a["delay_ms"]);
        }
        assert!(
            delay.is_none_or(|d| (0.0..500.0).contains(&d)),
            "{axis}: {}",
            a["delay_ms"]
        );
    }
    assert!(
        r["axes"]["yaw"]["peak_velocity_out_deg_s"]
            .as_f64()
            .expect("peak")
            <= 150.0 * 1.001
    );
    assert!(plot.exists());
}

#[test]
fn speech_in_gives_a_report_with_a_measured_delay() {
    let out = nod(&["limits", s(&sample_wav())]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    for axis in ["pitch", "yaw", "roll"] {
        let line = text
            .lines()
            .find(|l| l.starts_with(axis))
            .expect("axis line");
        let ms: f64 = line
            .rsplit(' ')
            .nth(1)
            .expect("delay")
            .parse()
            .expect("number");
        assert!((0.0..100.0).contains(&ms), "{axis}: {ms} ms");
    }
}

#[test]
fn a_limit_past_the_hard_range_is_refused_by_every_command() {
    let dir = tempfile::tempdir().expect("tmp");
    let robot = dir.path().join("robot.toml");
    let wide = nod::robot::DEFAULT_TOML
        .replacen("min_deg = -60.0", "min_deg = -179.0", 1)
        .replacen("max_deg = 60.0", "max_deg = 179.0", 1);
    std::fs::write(&robot, wide).expect("toml");
    let traj = dir.path().join("t.csv");
    std::fs::write(&traj, "time_s,pitch_deg,yaw_deg,roll_deg\n0.0,0,0,0\n").expect("csv");
    let r = s(&robot);
    let wav = sample_wav();
    for args in [
        vec!["config", "check", "--robot", r],
        vec!["config", "apply", "--robot", r, "--port", "/dev/null"],
        vec!["limits", s(&traj), "--robot", r],
        vec!["speak", s(&wav), "--robot", r, "--no-audio"],
        vec!["tune", "--robot", r, "--port", "0"],
    ] {
        let err = support::run_err(&args);
        assert!(
            err.contains("joints.yaw.min_deg = -179 is outside the joint's hard range -100..=100"),
            "{args:?}: {err}"
        );
    }
}
