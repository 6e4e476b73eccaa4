//! Issue 6's goals, measured on this machine (`cargo bench -p nod --bench control_loop`):
//! - a 100 Hz control loop over the simulated bus (real-time clock, no wire timing): setpoint
//!   period jitter p99 ≤ 2 ms; peer in the same run: a bare loop on the same clock that only
//!   waits (no bus, no shaper);
//! - with wire-timing emulation at 1 Mbps and Return Delay Time 0: a full cycle ≤ 1.5 ms;
//!   peer: the wire time of its bytes, 0.91 ms.

use nod::bus::control::{Clock, Plan, Summary, WallClock, run};
use nod::bus::servos::Servos;
use nod::motion::Trajectory;
use nod::robot::{Robot, Torque};
use nod_sim::server::{Options, Server};
use nod_sim::table::addr;
use nod_sim::world::World;
use std::sync::atomic::AtomicBool;

const SECONDS: usize = 20;

fn percentile(v: &[f64], p: f64) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    v[(((v.len() - 1) as f64) * p / 100.0).round() as usize]
}

/// Speech-like motion: a few slow sines per axis, all inside the limits.
fn trajectory() -> Trajectory {
    let n = SECONDS * 100;
    let time_s: Vec<f64> = (0..n).map(|k| k as f64 * 0.01).collect();
    let angles = time_s
        .iter()
        .map(|t| {
            [
                8.0 * (t * 5.1).sin() + 3.0 * (t * 11.3).sin(),
                20.0 * (t * 1.7).sin(),
                6.0 * (t * 3.2).cos(),
            ]
            .map(|a| a as f32)
        })
        .collect();
    Trajectory {
        time_s,
        angles,
        speech: vec![true; n],
    }
}

fn drive(robot: &Robot, wire_timing: bool) -> Summary {
    let mut world = World::new(robot.shaper.joints).expect("head");
    for j in robot.shaper.joints {
        let s = world.bus_mut().servo_mut(j.id).expect("servo");
        s.set(addr::BAUD_RATE, 3); // 1 Mbps
        s.set(addr::RETURN_DELAY_TIME, 0);
    }
    let server = Server::start(
        world,
        Options {
            wire_timing,
            ..Options::default()
        },
    )
    .expect("simulator");
    let path = server.path().display().to_string();
    let mut servos = Servos::open(&path, 1_000_000, robot.shaper.joints).expect("open");
    let traj = trajectory();
    let plan = Plan {
        trajectory: &traj,
        shaper: robot.shaper,
        at_end: Torque::Hold,
        on_fault: Torque::Hold,
        health_every: 10,
        lead_s: 0.0,
        ..Plan::for_robot(robot, &traj)
    };
    let stop = AtomicBool::new(false);
    let s = run(&mut servos, &plan, &mut WallClock::start(), &stop).expect("run");
    drop(servos);
    server.stop().expect("stop");
    s
}

fn main() {
    let robot = Robot::load(None).expect("default robot");
    let period = 1.0 / f64::from(robot.shaper.control_rate_hz);
    let s = drive(&robot, false);
    let jitter: Vec<f64> = s
        .periods_s
        .iter()
        .map(|p| (p - period).abs() * 1e3)
        .collect();
    // Peer: the same clock, waiting only.
    let mut clock = WallClock::start();
    let mut last = std::time::Instant::now();
    let mut peer = Vec::with_capacity(SECONDS * 100);
    for k in 1..=(SECONDS * 100) {
        clock.wait_until(k as f64 * period);
        let now = std::time::Instant::now();
        peer.push((now.duration_since(last).as_secs_f64() - period).abs() * 1e3);
        last = now;
    }
    peer.remove(0);
    let cycle: Vec<f64> = s.cycles_s.iter().map(|c| c * 1e3).collect();
    println!(
        "control_loop/100hz_sim_no_wire_timing: {} periods, jitter median {:.3} ms, p99 {:.3} ms, max {:.3} ms; cycle median {:.3} ms, p99 {:.3} ms",
        jitter.len(),
        percentile(&jitter, 50.0),
        percentile(&jitter, 99.0),
        percentile(&jitter, 100.0),
        percentile(&cycle, 50.0),
        percentile(&cycle, 99.0)
    );
    println!(
        "control_loop/peer_wait_only: {} periods, jitter median {:.3} ms, p99 {:.3} ms, max {:.3} ms",
        peer.len(),
        percentile(&peer, 50.0),
        percentile(&peer, 99.0),
        percentile(&peer, 100.0)
    );
    let w = drive(&robot, true);
    // Cycle k (from 1) also reads temperature when k % 10 == 0, current when k % 10 == 5.
    let (mut plain, mut slow) = (Vec::new(), Vec::new());
    for (i, c) in w.cycles_s.iter().enumerate() {
        let k = i + 1;
        if k % 10 == 0 || k % 10 == 5 {
            slow.push(c * 1e3);
        } else {
            plain.push(c * 1e3);
        }
    }
    let jitter: Vec<f64> = w
        .periods_s
        .iter()
        .map(|p| (p - period).abs() * 1e3)
        .collect();
    // Sync Write 29 + Sync Read 17 + 3 × 15 reply bytes, 10 bits each, at 1 Mbps; a slow
    // read adds 17 + 3 × 12 (temperature) or 3 × 13 (current) bytes.
    let wire_ms = 91.0 * 10.0 / 1e6 * 1e3;
    println!(
        "control_loop/100hz_sim_wire_timing_1mbps_rdt0: full cycle median {:.3} ms, p99 {:.3} ms, max {:.3} ms (wire time {wire_ms:.2} ms); {} cycles",
        percentile(&plain, 50.0),
        percentile(&plain, 99.0),
        percentile(&plain, 100.0),
        plain.len()
    );
    println!(
        "control_loop/100hz_sim_wire_timing_1mbps_rdt0_with_slow_read: cycle median {:.3} ms, p99 {:.3} ms (wire time 1.44-1.47 ms); {} cycles; period jitter p99 over all {:.3} ms",
        percentile(&slow, 50.0),
        percentile(&slow, 99.0),
        slow.len(),
        percentile(&jitter, 99.0)
    );
}
