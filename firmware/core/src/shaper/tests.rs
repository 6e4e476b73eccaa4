//! The shaper's guarantees, as properties over any input, and its behaviours as examples.

use super::*;
use crate::joint::Direction;
use crate::servo::Model;
use crate::units::{DegPerSec, DegPerSec2, Ticks};
use proptest::prelude::*;
use std::vec::Vec;

fn joint(min: f32, max: f32, v: f32, a: f32) -> Joint {
    Joint {
        id: 1,
        model: Model::Xm430W350,
        direction: Direction::Normal,
        zero_offset: Ticks(2048),
        min: Degrees(min),
        max: Degrees(max),
        max_velocity: DegPerSec(v),
        max_acceleration: DegPerSec2(a),
    }
}

fn config() -> Config {
    Config {
        joints: [
            joint(-25.0, 25.0, 120.0, 800.0),
            joint(-60.0, 60.0, 150.0, 800.0),
            joint(-20.0, 20.0, 100.0, 600.0),
        ],
        control_rate_hz: 100.0,
        gain: [1.0; 3],
        smoothing_s: 0.015,
        deadband: Degrees(0.088),
        neutral: [Degrees(0.0); 3],
        ease_s: 1.5,
        idle: Idle {
            enabled: true,
            amplitude: Degrees(0.8),
            period_s: 4.0,
            after_silence_s: 0.3,
        },
    }
}

/// Runs `targets` through a started shaper; returns the setpoints (including the start pose).
fn run(cfg: Config, start: [f32; 3], targets: &[[f32; 3]], speech: &[bool]) -> Vec<[f32; 3]> {
    let mut s = Shaper::new(cfg);
    s.start(0.0, start.map(Degrees));
    let mut out = std::vec![start];
    for (i, t) in targets.iter().enumerate() {
        let o = s.step(
            (i + 1) as f32 * s.dt(),
            t.map(Degrees),
            speech[i % speech.len()],
        );
        out.push(o.setpoint.map(|d| d.0));
    }
    out
}

fn any_value() -> impl Strategy<Value = f32> {
    prop_oneof![
        6 => -200.0f32..200.0,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => Just(1e30f32),
        1 => Just(-1e30f32),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn every_setpoint_is_finite_inside_limits_and_within_speed_and_acceleration(
        targets in prop::collection::vec([any_value(), any_value(), any_value()], 1..400),
        start in [-100.0f32..100.0, -100.0f32..100.0, -100.0f32..100.0],
        speech in prop::collection::vec(any::<bool>(), 1..20),
        gain in 0.0f32..3.0,
    ) {
        let mut cfg = config();
        cfg.gain = [gain; 3];
        let out = run(cfg, start, &targets, &speech);
        let dt = 1.0 / cfg.control_rate_hz;
        for (k, j) in cfg.joints.iter().enumerate() {
            // From the raw start pose: a start outside the limits comes back inside at the
            // speed and acceleration limits, never further out, and stays inside after.
            let pos: Vec<f32> = out[1..].iter().map(|p| p[k]).collect();
            let outside = |p: f32| (p - j.max.0).max(j.min.0 - p).max(0.0);
            let mut prev = (start[k], 0.0f32);
            let mut was_outside = outside(start[k]);
            for &p in &pos {
                prop_assert!(p.is_finite());
                prop_assert!(outside(p) <= was_outside + 1e-4, "axis {} at {} went further out", k, p);
                was_outside = outside(p);
                let v = (p - prev.0) / dt;
                prop_assert!(v.abs() <= j.max_velocity.0 * 1.001 + 1e-3, "axis {} speed {}", k, v);
                prop_assert!((v - prev.1).abs() <= j.max_acceleration.0 * dt * 1.001 + 1e-2, "axis {} accel {}", k, (v - prev.1) / dt);
                prev = (p, v);
            }
        }
    }

    #[test]
    fn easing_out_reaches_neutral_within_the_configured_time(
        targets in prop::collection::vec([-200.0f32..200.0, -200.0f32..200.0, -200.0f32..200.0], 1..200),
        start in [-30.0f32..30.0, -60.0f32..60.0, -20.0f32..20.0],
    ) {
        let cfg = config();
        let mut s = Shaper::new(cfg);
        s.start(0.0, start.map(Degrees));
        let dt = s.dt();
        let mut t = 0.0;
        for x in &targets {
            t += dt;
            s.step(t, x.map(Degrees), true);
        }
        s.stop(t);
        let stop_at = t;
        let mut last = [0.0f32; 3];
        while t < stop_at + cfg.ease_s {
            t += dt;
            last = s.step(t, [Degrees(99.0); 3], true).setpoint.map(|d| d.0);
        }
        for (k, v) in last.iter().enumerate() {
            prop_assert!((v - cfg.neutral[k].0).abs() < 1e-3, "axis {} at {} after easing out", k, v);
        }
        prop_assert_eq!(s.phase(), Phase::Stopped);
    }
}

#[test]
fn nan_holds_the_last_good_value_and_is_flagged() {
    let mut s = Shaper::new(config());
    s.start(0.0, [Degrees(0.0); 3]);
    let mut t = 0.0;
    for _ in 0..300 {
        t += 0.01;
        s.step(t, [Degrees(10.0); 3], true);
    }
    let before = s.step(t + 0.01, [Degrees(10.0); 3], true);
    let o = s.step(
        t + 0.02,
        [Degrees(f32::NAN), Degrees(f32::INFINITY), Degrees(10.0)],
        true,
    );
    assert!(o.input_fault && !before.input_fault);
    assert!((o.setpoint[0].0 - 10.0).abs() < 0.1 && (o.setpoint[1].0 - 10.0).abs() < 0.1);
}

#[test]
fn sub_deadband_changes_do_not_move_the_servo() {
    let mut s = Shaper::new(config());
    s.start(0.0, [Degrees(5.0); 3]);
    let mut t = 0.0;
    let mut last = None;
    for i in 0..500 {
        t += 0.01;
        let wiggle = 0.03 * if i % 2 == 0 { 1.0 } else { -1.0 };
        let o = s.step(t, [Degrees(5.0 + wiggle); 3], true);
        if i > 200 {
            if let Some(prev) = last {
                assert_eq!(o.setpoint, prev, "sub-tick wiggle moved the head");
            }
            last = Some(o.setpoint);
        }
    }
}

#[test]
fn starts_from_the_present_pose_without_a_jump() {
    let cfg = config();
    let out = run(cfg, [20.0, -40.0, 10.0], &[[0.0; 3]; 10], &[true]);
    for k in 0..3 {
        assert!(
            (out[1][k] - out[0][k]).abs() < 0.1,
            "first step from the present pose: {:?}",
            &out[..2]
        );
    }
}

#[test]
fn limits_are_never_exceeded_and_reported() {
    let mut s = Shaper::new(config());
    s.start(0.0, [Degrees(0.0); 3]);
    let mut o = s.step(0.01, [Degrees(90.0); 3], true);
    for i in 2..400 {
        o = s.step(i as f32 * 0.01, [Degrees(90.0); 3], true);
    }
    assert_eq!(o.setpoint, [Degrees(25.0), Degrees(60.0), Degrees(20.0)]);
    assert_eq!(o.at_limit, [true; 3]);
}

#[test]
fn idle_sways_in_silence_only() {
    let mut s = Shaper::new(config());
    s.start(0.0, [Degrees(0.0); 3]);
    let mut t = 0.0;
    let (mut talk, mut quiet) = (0.0f32, 0.0f32);
    for i in 0..1200 {
        t += 0.01;
        let speech = i < 400;
        let o = s.step(t, [Degrees(0.0); 3], speech);
        if (200..400).contains(&i) {
            talk = talk.max(o.setpoint[0].0.abs());
        }
        if i > 800 {
            quiet = quiet.max(o.setpoint[0].0.abs());
        }
    }
    assert_eq!(talk, 0.0);
    assert!(quiet > 0.5 && quiet <= 0.8 + 1e-3, "{quiet}");
}

#[test]
fn config_errors_name_the_key_and_the_range() {
    let mut c = config();
    c.joints[1].max = Degrees(-70.0);
    let e = c.validate().expect_err("max below min");
    assert_eq!((e.axis, e.key), (Some(Axis::Yaw), "max_deg"));
    assert_eq!(
        std::format!("{e}"),
        "joints.yaw.max_deg = -70 is outside the allowed range -59.5..=180"
    );
    let mut c = config();
    c.ease_s = 0.2;
    assert_eq!(c.validate().expect_err("short ease").key, "motion.ease_s");
    let mut c = config();
    c.joints[0].max_velocity = DegPerSec(1000.0);
    assert_eq!(
        c.validate().expect_err("too fast").key,
        "max_velocity_deg_s"
    );
    assert_eq!(config().validate(), Ok(()));
}

#[test]
fn limits_the_servo_cannot_reach_with_its_zero_offset_are_refused() {
    let mut c = config();
    c.joints[0].zero_offset = Ticks(0);
    let e = c.validate().expect_err("negative angles below tick 0");
    assert_eq!(
        (e.axis, e.key, e.value),
        (Some(Axis::Pitch), "min_deg", -25.0)
    );
    assert_eq!(e.min, 0.0);
    c.joints[0].direction = Direction::Reversed;
    let e = c
        .validate()
        .expect_err("reversed: positive angles below tick 0");
    assert_eq!((e.key, e.value), ("max_deg", 25.0));
    let mut c = config();
    c.joints[1].zero_offset = Ticks(4095 - 600);
    assert_eq!(c.validate().expect_err("past tick 4095").key, "max_deg");
}

#[test]
fn refined_sqrt_is_exact_to_float_precision() {
    for i in 1..10_000 {
        let x = i as f32 * 0.37;
        assert!((sqrt(x) - x.sqrt()).abs() <= 2e-6 * x.sqrt(), "{x}");
    }
    assert!(sqrt(0.0) < 1e-19);
}

#[test]
fn braking_from_the_bound_stops_within_the_distance_at_the_acceleration_limit() {
    let (a, dt) = (600.0f32, 0.01f32);
    for i in 1..2000 {
        let d = i as f32 * 0.013;
        let mut v = braking_speed(d, a, dt);
        let mut left = d;
        while v > 0.0 {
            left -= v * dt;
            assert!(left >= -1e-4, "d {d}: overshoot {left}");
            let next = braking_speed(left, a, dt);
            assert!(
                next >= v - a * dt - 1e-3,
                "d {d}: must brake harder ({v} → {next})"
            );
            v = (v - a * dt).max(0.0).min(next);
        }
    }
}
