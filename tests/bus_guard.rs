//! Guards against a known bug in dynamixel2 0.9.1, found by the `status_packets` fuzzer
//! (scripts/fuzz): a status packet whose LEN is 3 (no room for its error byte) makes
//! `Bus::read_status_response_deadline` panic (slice 9..8). Noise on a real bus can look like
//! one, so nod's bus layer catches it and treats it as a damaged reply.

use nod::bus::servos::{BusError, Servos};
use nod::robot::Robot;
use std::os::fd::AsRawFd;
use std::time::{Duration, Instant};

/// Dynamixel's CRC-16 over `p`, appended.
fn with_crc(mut p: Vec<u8>) -> Vec<u8> {
    let crc = nod_core::protocol::crc16(0, &p);
    p.extend_from_slice(&crc.to_le_bytes());
    p
}

/// A status packet from `id` with LEN = 3: the instruction and the CRC, no error byte.
fn too_short_status(id: u8) -> Vec<u8> {
    with_crc(vec![0xFF, 0xFF, 0xFD, 0x00, id, 0x03, 0x00, 0x55])
}

/// A pseudo-terminal: the master end and the slave's path.
fn pty() -> (serial2::SerialPort, String) {
    let (master, slave) = serial2::SerialPort::pair().expect("pty");
    let path = std::fs::read_link(format!("/proc/self/fd/{}", slave.as_raw_fd()))
        .expect("pty path")
        .display()
        .to_string();
    std::mem::forget(slave); // keep the pty open for the test's life
    (master, path)
}

/// When this fails, dynamixel2 no longer panics on the packet and the guard in
/// `bus/transfer.rs` can go.
#[test]
fn dynamixel2_still_panics_on_a_status_packet_without_an_error_byte() {
    let (master, path) = pty();
    let mut bus = dynamixel2::Bus::open(&path, 1_000_000).expect("bus");
    master.write_all(&too_short_status(1)).expect("write");
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let _ = bus.read_status_response_deadline(Instant::now() + Duration::from_millis(200));
    }));
    assert!(outcome.is_err(), "dynamixel2 0.9.1 panics here");
}

#[test]
fn a_too_short_status_packet_is_a_damaged_reply_not_a_crash() {
    let (mut master, path) = pty();
    let robot = Robot::load(None).expect("default robot");
    let joints = robot.shaper.joints;
    let mut servos = Servos::open(&path, robot.bus.baud_rate, joints).expect("open");
    // The host pings the pitch servo; a "servo" answers with the malformed packet, every time.
    let id = joints[0].id;
    let answer = std::thread::spawn(move || {
        let mut buf = [0u8; 64];
        let mut answered = 0;
        master
            .set_read_timeout(Duration::from_millis(500))
            .expect("timeout");
        while let Ok(n) = master.read(&mut buf) {
            if n == 0 {
                break;
            }
            master.write_all(&too_short_status(id)).expect("reply");
            answered += 1;
        }
        answered
    });
    let e = servos.check_models().expect_err("no valid reply ever came");
    assert!(
        matches!(e, BusError::Damaged { id: i, .. } if i == id),
        "a damaged reply from servo {id}, not a panic: {e}"
    );
    drop(servos);
    assert!(answer.join().expect("answering thread") >= 1);
}
