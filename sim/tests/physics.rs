//! The simulated head moves like a head driven by XM430 servos: physics under the servos'
//! position loop, the servo's trapezoid on a real joint, torque off, faults, replay.

mod common;

use common::joints;
use nod_core::protocol::{Parser, encode, instruction as ins};
use nod_sim::faults::Event;
use nod_sim::table::addr;
use nod_sim::world::World;

/// Sends one instruction; returns the reply packets' (id, error, data).
fn send(w: &mut World, id: u8, inst: u8, params: &[u8]) -> Vec<(u8, u8, Vec<u8>)> {
    let mut bytes = [0u8; 256];
    let n = encode(&mut bytes, id, inst, params).expect("encode");
    let mut out = Vec::new();
    w.receive(&bytes[..n], &mut out);
    let mut p = Parser::new();
    let mut replies = Vec::new();
    for &b in &out {
        if let Ok(Some(f)) = p.feed(b) {
            let d = p.params(&f);
            replies.push((f.id, d[0], d[1..].to_vec()));
        }
    }
    replies
}

fn write(w: &mut World, id: u8, a: u16, v: &[u8]) {
    let mut params = a.to_le_bytes().to_vec();
    params.extend_from_slice(v);
    let r = send(w, id, ins::WRITE, &params);
    assert_eq!(r, vec![(id, 0, vec![])], "write {a} on {id}");
}

fn torque_on(w: &mut World) {
    for id in [1, 2, 3] {
        write(w, id, addr::TORQUE_ENABLE, &[1]);
    }
}

fn goal(w: &mut World, id: u8, ticks: i32) {
    write(w, id, addr::GOAL_POSITION, &ticks.to_le_bytes());
}

#[test]
fn a_step_rises_like_an_xm430_with_a_head_on_it() {
    let mut w = World::new(joints()).expect("head");
    torque_on(&mut w);
    w.advance(0.5);
    // 0.5 rad ≈ 326 ticks yaw step, no profile: the position loop alone.
    goal(&mut w, 1, 2048 - 326);
    let start = w.time_s();
    let mut trace = Vec::new();
    while w.time_s() - start < 1.0 {
        w.advance(0.002);
        trace.push((w.time_s() - start, w.angles_deg()[1]));
    }
    let target = 326.0 * 360.0 / 4096.0;
    let t10 = trace
        .iter()
        .find(|(_, a)| *a >= 0.1 * target)
        .expect("10 %")
        .0;
    let t90 = trace
        .iter()
        .find(|(_, a)| *a >= 0.9 * target)
        .expect("90 %")
        .0;
    let peak = trace.iter().map(|(_, a)| *a).fold(f64::MIN, f64::max);
    let overshoot = (peak - target) / target;
    eprintln!(
        "rise {:.0} ms, overshoot {:.1} %",
        (t90 - t10) * 1e3,
        overshoot * 100.0
    );
    assert!(
        (0.05..0.3).contains(&(t90 - t10)),
        "rise time {t90} - {t10}"
    );
    assert!(overshoot < 0.2, "overshoot {overshoot}");
    let end = trace.last().expect("samples").1;
    assert!(
        (end - target).abs() < 0.5,
        "settles on the goal: {end} vs {target}"
    );
    // Present Position is the simulated joint, quantised to ticks.
    let present = w.bus().servo(1).expect("yaw").get(addr::PRESENT_POSITION);
    let expected =
        (2048.0 - w.head().angle_rad(nod_core::Axis::Yaw) * 4096.0 / std::f64::consts::TAU).round();
    assert_eq!(present, expected as i64);
}

#[test]
fn with_a_profile_the_joint_follows_the_trapezoid() {
    let mut w = World::new(joints()).expect("head");
    torque_on(&mut w);
    // Profile Velocity 50 (11.45 rpm = 68.7 °/s), Acceleration 20 (4291.5 rev/min² = 429 °/s²).
    write(&mut w, 1, addr::PROFILE_ACCELERATION, &20u32.to_le_bytes());
    write(&mut w, 1, addr::PROFILE_VELOCITY, &50u32.to_le_bytes());
    // Yaw (no gravity about its axis; mounted reversed, so +40° is 455 ticks down).
    goal(&mut w, 1, 2048 - 455);
    let (mut peak_speed, mut worst_lag) = (0.0f64, 0.0f64);
    let mut last = w.angles_deg()[1];
    let mut at = Vec::new();
    for _ in 0..1000 {
        w.advance(0.002);
        let now = w.angles_deg()[1];
        at.push(now);
        peak_speed = peak_speed.max((now - last) / 0.002);
        last = now;
        let s = w.bus().servo(1).expect("yaw");
        let trajectory = (2048 - s.get(addr::POSITION_TRAJECTORY)) as f64 * 360.0 / 4096.0;
        worst_lag = worst_lag.max((trajectory - now).abs());
    }
    let vmax = 50.0 * 0.229 * 6.0;
    eprintln!("peak {peak_speed:.1} °/s (profile {vmax:.1}), worst lag {worst_lag:.2}°");
    // Cruise: from 20° to 32° the joint moves at the profile speed.
    let i20 = at.iter().position(|a| *a >= 20.0).expect("20°");
    let i32 = at.iter().position(|a| *a >= 32.0).expect("32°");
    let cruise = 12.0 / ((i32 - i20) as f64 * 0.002);
    eprintln!("cruise {cruise:.1} °/s");
    assert!(
        (cruise - vmax).abs() < 0.05 * vmax,
        "cruise {cruise} vs {vmax}"
    );
    // A P-only position loop (the factory gains) lags a ramp by damping × speed / stiffness
    // ≈ 3.5° and catches up after the acceleration phase.
    assert!(
        peak_speed < vmax * 1.25,
        "peak speed {peak_speed} vs {vmax}"
    );
    assert!(
        worst_lag < 5.0,
        "the joint tracks the trajectory: {worst_lag}°"
    );
    assert!((last - 39.99).abs() < 0.2, "arrives: {last}");
    assert_eq!(w.bus().servo(1).expect("yaw").get(addr::MOVING), 0);
}

#[test]
fn gravity_sags_pitch_a_little_and_torque_off_drops_it() {
    let mut w = World::new(joints()).expect("head");
    torque_on(&mut w);
    w.advance(1.0);
    let held = w.angles_deg()[0];
    assert!(
        held.abs() > 0.05 && held.abs() < 3.0,
        "holds near 0 with a small sag: {held}°"
    );
    write(&mut w, 2, addr::TORQUE_ENABLE, &[0]);
    w.advance(3.0);
    let limp = w.angles_deg()[0];
    // The head's centre of mass is forward of the pitch axis: limp, it slowly nods forward
    // against the gear train's damping.
    assert!(limp > 8.0, "a limp pitch joint falls forward: {limp}°");
}

#[test]
fn an_overload_turns_the_torque_off_and_sets_the_alert_bit() {
    let mut w = World::new(joints()).expect("head");
    torque_on(&mut w);
    w.schedule(&[(0.5, Event::Overload(2))]);
    w.advance(1.0);
    let s = w.bus().servo(2).expect("pitch");
    assert_eq!(s.get(addr::HARDWARE_ERROR_STATUS), 0x20);
    assert_eq!(s.get(addr::TORQUE_ENABLE), 0);
    let r = send(&mut w, 2, ins::PING, &[]);
    assert_eq!(r[0].1 & 0x80, 0x80, "replies carry the alert bit");
    // Reboot clears it; torque stays off until enabled again.
    assert_eq!(send(&mut w, 2, ins::REBOOT, &[]), vec![(2, 0, vec![])]);
    let s = w.bus().servo(2).expect("pitch");
    assert_eq!(s.get(addr::HARDWARE_ERROR_STATUS), 0);
    assert_eq!(s.get(addr::TORQUE_ENABLE), 0);
}

#[test]
fn the_bus_watchdog_stops_a_servo_whose_host_went_silent() {
    let mut w = World::new(joints()).expect("head");
    torque_on(&mut w);
    write(&mut w, 1, addr::BUS_WATCHDOG, &[5]); // 100 ms
    write(&mut w, 1, addr::PROFILE_VELOCITY, &[30, 0, 0, 0]);
    goal(&mut w, 1, 2048 - 600);
    w.advance(0.3);
    let s = w.bus().servo(1).expect("yaw");
    assert!(s.watchdog_tripped(), "watchdog fired");
    let stopped_at = s.get(addr::GOAL_POSITION);
    assert!(
        stopped_at > 2048 - 600 && stopped_at < 2048,
        "stopped on the way: {stopped_at}"
    );
    let mut params = addr::GOAL_POSITION.to_le_bytes().to_vec();
    params.extend_from_slice(&2048i32.to_le_bytes());
    assert_eq!(
        send(&mut w, 1, ins::WRITE, &params)[0].1,
        0x04,
        "goal refused"
    );
    write(&mut w, 1, addr::BUS_WATCHDOG, &[0]);
    assert_eq!(
        send(&mut w, 1, ins::WRITE, &params)[0].1,
        0,
        "accepted after reset"
    );
}

#[test]
fn a_vanished_servo_neither_answers_nor_hears() {
    let mut w = World::new(joints()).expect("head");
    torque_on(&mut w);
    w.schedule(&[(0.1, Event::Vanish(3))]);
    w.advance(0.2);
    assert!(send(&mut w, 3, ins::PING, &[]).is_empty());
    assert_eq!(send(&mut w, 0xFE, ins::PING, &[]).len(), 2);
}

#[test]
fn telemetry_records_what_was_commanded_or_nothing() {
    let mut w = World::new(joints()).expect("head");
    w.advance(0.02);
    // Before torque on, no goal was commanded (the factory Goal Position is 0 ticks = −180°).
    assert_eq!(w.goal_deg(), [None; 3]);
    torque_on(&mut w);
    goal(&mut w, 3, 2048 + 114);
    w.schedule(&[(w.time_s() + 0.05, Event::Vanish(3))]);
    w.advance(0.2);
    // Roll vanished after its goal of +10°: that stays its goal (it hears no other).
    let g = w.goal_deg();
    assert!(g.iter().all(Option::is_some), "{g:?}");
    assert!((g[2].expect("roll") - 10.02).abs() < 0.01, "{g:?}");
    let rows = w.take_samples();
    assert!(
        rows[0].csv().contains(",,,"),
        "no goals in row 0: {}",
        rows[0].csv()
    );
    let last = rows.last().expect("rows").csv();
    assert!(
        last.split(',').nth(3).is_some_and(|r| r == "10.020"),
        "{last}"
    );
}

/// The same packets at the same simulated times give the same telemetry, bit for bit.
#[test]
fn a_replayed_run_gives_the_same_telemetry() {
    let run = || {
        let mut w = World::new(joints()).expect("head");
        torque_on(&mut w);
        for k in 0..200 {
            let t = k as f64 * 0.01;
            let yaw = 2048 + (300.0 * (t * 3.0).sin()) as i32;
            let pitch = 2048 + (150.0 * (t * 5.0).sin()) as i32;
            goal(&mut w, 1, yaw);
            goal(&mut w, 2, pitch);
            w.advance(0.01);
        }
        w.take_samples().iter().map(|s| s.csv()).collect::<Vec<_>>()
    };
    let (a, b) = (run(), run());
    assert_eq!(a.len(), 201);
    assert_eq!(a, b);
    // And the head really moved.
    assert_ne!(a[50], a[150]);
}
