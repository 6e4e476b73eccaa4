//! The simulated bus served on a pseudo-terminal, driven by the real `dynamixel2` client
//! exactly as a U2D2 would be: instructions, lockstep time, telemetry and every wire fault.

mod common;

use common::joints;
use dynamixel2::Bus;
use dynamixel2::instructions::SyncWriteData;
use nod_sim::faults::Faults;
use nod_sim::server::{Clock, Options, Server};
use nod_sim::table::addr;
use nod_sim::world::World;
use std::io::Write;
use std::sync::{Arc, Mutex};

const IDS: [u8; 3] = [2, 1, 3];

fn serve(options: Options) -> Server {
    Server::start(World::new(joints()).expect("head"), options).expect("server")
}

fn lockstep(faults: &str) -> Options {
    let mut f = Faults::none();
    f.add_spec(faults).expect("fault spec");
    Options {
        clock: Clock::Lockstep { period_s: 0.01 },
        faults: f,
        ..Options::default()
    }
}

fn client(server: &Server) -> Bus<Vec<u8>, Vec<u8>> {
    Bus::open(server.path(), 1_000_000).expect("open the pty like a U2D2")
}

/// A shared buffer standing in for a telemetry file.
#[derive(Clone, Default)]
struct Sink(Arc<Mutex<Vec<u8>>>);
impl Write for Sink {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0.lock().expect("sink").extend_from_slice(b);
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

fn sync_write_goals(bus: &mut Bus<Vec<u8>, Vec<u8>>, ticks: [u32; 3]) {
    let data: Vec<_> = IDS
        .iter()
        .zip(ticks)
        .map(|(&motor_id, t)| SyncWriteData {
            motor_id,
            data: t.to_le_bytes(),
        })
        .collect();
    bus.sync_write(addr::GOAL_POSITION, 4, &data)
        .expect("sync write");
}

/// Present positions by Sync Read, checking every ID (the `_cb` form: see dynamixel.md).
fn sync_read_present(bus: &mut Bus<Vec<u8>, Vec<u8>>) -> Vec<Result<u32, String>> {
    let mut got = Vec::new();
    bus.sync_read_u32_cb(&IDS, addr::PRESENT_POSITION, |r| {
        got.push(r.map(|r| r.data).map_err(|e| e.to_string()))
    })
    .expect("sync read sent");
    got
}

#[test]
fn dynamixel2_pings_scans_reads_and_writes_over_the_pty() {
    let server = serve(lockstep(""));
    let mut bus = client(&server);
    for id in IDS {
        let p = bus.ping(id).expect("ping").data;
        assert_eq!((p.model, p.firmware), (1020, 48), "XM430-W350 on ID {id}");
    }
    let mut found: Vec<u8> = bus
        .scan()
        .expect("scan")
        .into_iter()
        .map(|r| r.expect("reply").motor_id)
        .collect();
    found.sort_unstable();
    assert_eq!(found, vec![1, 2, 3]);
    assert!(bus.ping(9).is_err(), "no servo 9");
    // EEPROM (Return Delay Time) is writable with torque off, locked with torque on.
    bus.write_u8(1, addr::RETURN_DELAY_TIME, 0).expect("RDT");
    assert_eq!(
        bus.read_u8(1, addr::RETURN_DELAY_TIME).expect("read").data,
        0
    );
    bus.write_u8(1, addr::TORQUE_ENABLE, 1).expect("torque on");
    let refused = bus
        .write_u8(1, addr::RETURN_DELAY_TIME, 10)
        .expect_err("EEPROM write with torque on is refused");
    assert!(refused.to_string().contains('7'), "access error: {refused}");
    drop(bus);
    let stats = server.stop().expect("stop");
    assert!(stats.replies >= 10);
}

#[test]
fn sync_write_moves_the_head_and_sync_read_sees_it_in_lockstep() {
    let sink = Sink::default();
    let mut options = lockstep("");
    options.telemetry = Some(Box::new(sink.clone()));
    let server = serve(options);
    let mut bus = client(&server);
    for id in IDS {
        bus.write_u8(id, addr::TORQUE_ENABLE, 1).expect("torque on");
    }
    // 100 cycles of 10 ms: pitch +10°, yaw to the robot's right +20° (reversed), roll −5°.
    let target = [2048 + 114, 2048 - 228, 2048 - 57];
    for _ in 0..100 {
        sync_write_goals(&mut bus, target);
        let present = sync_read_present(&mut bus);
        assert!(present.iter().all(Result::is_ok), "{present:?}");
    }
    let present: Vec<u32> = sync_read_present(&mut bus)
        .into_iter()
        .map(|r| r.expect("present"))
        .collect();
    for (p, t) in present.iter().zip(target) {
        assert!((*p as i64 - t as i64).abs() <= 12, "{p} vs {t}");
    }
    let time = server.world().time_s();
    assert!(
        (time - 1.0).abs() < 0.003,
        "lockstep: 100 goal packets = 1 s, got {time}"
    );
    let angles = server.world().angles_deg();
    assert!((angles[1] - 20.0).abs() < 0.5, "yaw {angles:?}");
    drop(bus);
    server.stop().expect("stop");
    let csv = String::from_utf8(sink.0.lock().expect("sink").clone()).expect("utf-8");
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows[0], nod_sim::world::TELEMETRY_HEADER);
    assert!(rows.len() >= 100, "{} rows", rows.len());
    let last: Vec<f64> = rows[rows.len() - 1]
        .split(',')
        .map(|v| v.parse().expect("number"))
        .collect();
    assert!(
        (last[2] - 20.04).abs() < 0.1,
        "commanded yaw in the CSV: {}",
        last[2]
    );
    assert!(
        (last[5] - 20.0).abs() < 0.5,
        "simulated yaw in the CSV: {}",
        last[5]
    );
}

#[test]
fn dropped_replies_time_out_and_corrupt_ones_are_rejected() {
    let server = serve(lockstep("drop=1"));
    let mut bus = client(&server);
    let e = bus.ping(1).expect_err("no reply");
    assert!(e.to_string().to_lowercase().contains("timed out"), "{e}");
    drop(bus);
    assert_eq!(server.stop().expect("stop").faulted, 1);

    let server = serve(lockstep("crc=1"));
    let mut bus = client(&server);
    let e = bus.ping(1).expect_err("bad CRC");
    assert!(e.to_string().to_lowercase().contains("checksum"), "{e}");
}

#[test]
fn noise_before_replies_and_late_replies_are_survivable() {
    let server = serve(lockstep("garbage=1,seed=3"));
    let mut bus = client(&server);
    for _ in 0..20 {
        assert_eq!(bus.ping(2).expect("framed after noise").data.model, 1020);
    }
    drop(bus);
    assert_eq!(server.stop().expect("stop").faulted, 20);

    // 60 ms late: beyond dynamixel2's 34 ms allowance, so the first read times out and the
    // stale reply is discarded by the next transfer.
    let server = serve(lockstep("late=1:60"));
    let mut bus = client(&server);
    assert!(bus.ping(2).is_err(), "late reply times out");
}

#[test]
fn a_vanished_servo_goes_silent_and_the_port_can_go_away() {
    let server = serve(lockstep("vanish=1@0.05,port-gone@0.2"));
    let mut bus = client(&server);
    for id in IDS {
        bus.write_u8(id, addr::TORQUE_ENABLE, 1).expect("torque on");
    }
    for _ in 0..10 {
        sync_write_goals(&mut bus, [2048; 3]);
    }
    let present = sync_read_present(&mut bus);
    assert!(present[0].is_ok() && present[1].is_err(), "{present:?}");
    // The port goes at the 20th period. The server may get there while the client's later
    // writes are still in the pty's buffer or after: a write to the gone port is an I/O
    // error, never a hang.
    for _ in 0..20 {
        let data: Vec<_> = IDS
            .iter()
            .map(|&motor_id| SyncWriteData {
                motor_id,
                data: 2048u32.to_le_bytes(),
            })
            .collect();
        match bus.sync_write(addr::GOAL_POSITION, 4, &data) {
            Ok(()) => {}
            Err(dynamixel2::WriteError::Write(_) | dynamixel2::WriteError::DiscardBuffer(_)) => {
                break;
            }
            Err(e) => panic!("sync write: {e}"),
        }
    }
    // The port is gone: reads fail (no hang), and the server says why it stopped.
    assert!(bus.ping(2).is_err());
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(2);
    while server.is_running() && std::time::Instant::now() < deadline {
        std::thread::yield_now();
    }
    assert!(server.stop().expect("stop").port_gone);
}

#[test]
fn real_time_clock_follows_the_wall_clock() {
    let server = serve(Options::default());
    let t0 = std::time::Instant::now();
    let s0 = server.world().time_s();
    std::thread::sleep(std::time::Duration::from_millis(300));
    let (dt_sim, dt_wall) = (server.world().time_s() - s0, t0.elapsed().as_secs_f64());
    assert!(
        (dt_sim - dt_wall).abs() < 0.05,
        "sim {dt_sim} s vs wall {dt_wall} s"
    );
}

/// Lockstep over the pty: the same client session twice gives byte-identical telemetry.
#[test]
fn a_lockstep_session_replayed_over_the_pty_gives_the_same_telemetry() {
    let session = || {
        let sink = Sink::default();
        let mut options = lockstep("");
        options.telemetry = Some(Box::new(sink.clone()));
        let server = serve(options);
        let mut bus = client(&server);
        for id in IDS {
            bus.write_u8(id, addr::TORQUE_ENABLE, 1).expect("torque on");
        }
        for k in 0..150 {
            let t = f64::from(k) * 0.01;
            let yaw = (2048.0 + 300.0 * (t * 3.0).sin()) as u32;
            let pitch = (2048.0 + 120.0 * (t * 5.0).sin()) as u32;
            sync_write_goals(&mut bus, [pitch, yaw, 2048]);
            assert!(sync_read_present(&mut bus).iter().all(Result::is_ok));
        }
        drop(bus);
        server.stop().expect("stop");
        sink.0.lock().expect("sink").clone()
    };
    let (a, b) = (session(), session());
    assert!(a.len() > 150 * 40, "{} bytes of telemetry", a.len());
    assert_eq!(a, b);
}
