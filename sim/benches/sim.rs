//! The simulated head's goals (issue 5), each beside a peer measured in the same run:
//! - a 3-servo Sync Write + Sync Read cycle over the pty (dynamixel2 client) ≤ 50 µs without
//!   wire-timing emulation; with it, the wire time at 1 Mbps and Return Delay Time 0
//!   (peer: a bare pty round trip of the same byte counts through an echo thread);
//! - physics + servo firmware ≥ 100× real time in lockstep (peer: MuJoCo stepping the same
//!   model with no firmware);
//! - rendering ≥ 100 frames/s at 320×240 with fast settings (peer: default settings).

use criterion::{Criterion, criterion_group, criterion_main};
use dynamixel2::Bus;
use dynamixel2::instructions::SyncWriteData;
use nod_core::joint::{Direction, Joint};
use nod_core::protocol::{encode, instruction as ins};
use nod_core::servo::Model;
use nod_core::units::{DegPerSec, DegPerSec2, Degrees, Ticks};
use nod_sim::head::Head;
use nod_sim::render::{Camera, Look};
use nod_sim::server::{Clock, Options, Server};
use nod_sim::table::addr;
use nod_sim::world::World;
use serial2::SerialPort;
use std::hint::black_box;
use std::time::Duration;

const IDS: [u8; 3] = [2, 1, 3];

fn joints() -> [Joint; 3] {
    let j = |id| Joint {
        id,
        model: Model::Xm430W350,
        direction: Direction::Normal,
        zero_offset: Ticks(2048),
        min: Degrees(-60.0),
        max: Degrees(60.0),
        max_velocity: DegPerSec(150.0),
        max_acceleration: DegPerSec2(1200.0),
    };
    [j(2), j(1), j(3)]
}

fn world() -> World {
    let mut w = World::new(joints()).expect("head");
    for id in IDS {
        let s = w.bus_mut().servo_mut(id).expect("servo");
        s.set(addr::BAUD_RATE, 3);
        s.set(addr::RETURN_DELAY_TIME, 0);
        s.set(addr::TORQUE_ENABLE, 1);
        s.set(addr::GOAL_POSITION, 2048);
    }
    w
}

fn cycle(bus: &mut Bus<Vec<u8>, Vec<u8>>, k: u32) {
    let goal = 2048 + (k % 64);
    let data = IDS.map(|motor_id| SyncWriteData {
        motor_id,
        data: goal.to_le_bytes(),
    });
    bus.sync_write(addr::GOAL_POSITION, 4, &data)
        .expect("sync write");
    let mut ok = 0;
    bus.sync_read_u32_cb(&IDS, addr::PRESENT_POSITION, |r| ok += u32::from(r.is_ok()))
        .expect("sync read");
    assert_eq!(ok, 3);
}

fn bus_cycle(c: &mut Criterion) {
    let mut g = c.benchmark_group("pty");
    for (name, wire_timing) in [
        ("cycle_3_servos", false),
        ("cycle_3_servos_wire_1mbps", true),
    ] {
        let server = Server::start(
            world(),
            Options {
                clock: Clock::RealTime,
                wire_timing,
                ..Options::default()
            },
        )
        .expect("server");
        let mut bus = Bus::open(server.path(), 1_000_000).expect("open");
        let mut k = 0;
        g.bench_function(name, |b| {
            b.iter(|| {
                k += 1;
                cycle(&mut bus, k)
            })
        });
        drop(bus);
        server.stop().expect("stop");
    }
    // The simulator's own share: the same two packets handled in-process, no pty.
    let mut w = world();
    let (mut sw, mut sr) = ([0u8; 64], [0u8; 64]);
    let mut params = vec![116, 0, 4, 0];
    for id in IDS {
        params.push(id);
        params.extend_from_slice(&2048u32.to_le_bytes());
    }
    let nw = encode(&mut sw, 0xFE, ins::SYNC_WRITE, &params).expect("encode");
    let nr = encode(&mut sr, 0xFE, ins::SYNC_READ, &[132, 0, 4, 0, 2, 1, 3]).expect("encode");
    let mut out = Vec::with_capacity(256);
    g.bench_function("in_process_cycle_3_servos", |b| {
        b.iter(|| {
            out.clear();
            w.receive(&sw[..nw], &mut out);
            w.receive(&sr[..nr], &mut out);
            assert_eq!(out.len(), 45);
        })
    });
    // Peer: the same bytes (29 + 17 out, 45 back) through a pty and a thread that answers.
    let (master, slave) = SerialPort::pair().expect("pty");
    let echo = std::thread::spawn(move || {
        let mut buf = [0u8; 64];
        let mut got = 0;
        loop {
            match master.read(&mut buf) {
                Ok(0) | Err(_) => return,
                Ok(n) => got += n,
            }
            if got >= 46 {
                got -= 46;
                if master.write_all(&[0u8; 45]).is_err() {
                    return;
                }
            }
        }
    });
    let mut buf = [0u8; 64];
    g.bench_function("peer_bare_pty_round_trip", |b| {
        b.iter(|| {
            slave.write_all(&[1u8; 29]).expect("write");
            slave.write_all(&[1u8; 17]).expect("write");
            let mut got = 0;
            while got < 45 {
                got += slave.read(&mut buf).expect("read");
            }
        })
    });
    drop(slave);
    let _ = echo.join();
    g.finish();
}

fn physics(c: &mut Criterion) {
    let mut g = c.benchmark_group("physics");
    g.sample_size(20);
    g.measurement_time(Duration::from_secs(8));
    let mut w = world();
    let mut k = 0u32;
    g.bench_function("lockstep_1s_simulated", |b| {
        b.iter(|| {
            // One second of 100 Hz goals: a ±10° sine on every joint.
            for _ in 0..100 {
                k += 1;
                let goal = 2048 + (114.0 * (f64::from(k) * 0.05).sin()) as i64;
                for id in IDS {
                    w.bus_mut()
                        .servo_mut(id)
                        .expect("servo")
                        .set(addr::GOAL_POSITION, goal);
                }
                w.advance(0.01);
            }
            black_box(w.angles_deg())
        })
    });
    let mut head = Head::new().expect("head");
    let steps = (1.0 / head.timestep_s()).round() as usize;
    g.bench_function("peer_mujoco_only_1s", |b| {
        b.iter(|| {
            for i in 0..steps {
                let t = if i % 200 < 100 { 0.5 } else { -0.5 };
                head.step([t, t, t]);
            }
            black_box(head.time_s())
        })
    });
    g.finish();
}

fn render(c: &mut Criterion) {
    let mut g = c.benchmark_group("render");
    g.sample_size(20);
    for (name, fast) in [
        ("frame_320x240_fast", true),
        ("peer_frame_320x240_default", false),
    ] {
        let mut cam = Camera::new(Look {
            width: 320,
            height: 240,
            fast,
        })
        .expect("renderer");
        let mut k = 0.0f64;
        g.bench_function(name, |b| {
            b.iter(|| {
                k += 0.1;
                black_box(
                    cam.frame([5.0 * k.sin(), 20.0 * k.cos(), 0.0])
                        .expect("frame")[0],
                )
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bus_cycle, physics, render);
criterion_main!(benches);
