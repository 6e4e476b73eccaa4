//! Guards on the bus layer's framing: nod builds on dynamixel2 0.9.1 with three fixes
//! (`vendor/dynamixel2/NOD-PATCH.md`). Each fix is held here against an independent
//! implementation (`nod-core`'s protocol code), over a real pseudo-terminal:
//! - byte stuffing: every instruction nod sends is framed byte for byte as `nod-core` frames
//!   it, and every reply `nod-core` frames is read back intact, for any parameters (upstream
//!   0.9.1 misses `FF FF FF FD` in both directions);
//! - a refusal names the servo whose status packet carried it;
//! - a status packet too short for its error byte is a damaged packet, not a panic;
//! - a late reply is never taken for the answer to a later request (nod's read tags).

use nod::bus::servos::{BusError, Servos, Timing};
use nod::robot::Robot;
use nod_core::protocol::{Parser, encode, encode_status, instruction as ins};
use proptest::prelude::*;
use std::io::Read;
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

/// Reads exactly `n` bytes from the master end.
fn take(master: &mut serial2::SerialPort, n: usize) -> Vec<u8> {
    master
        .set_read_timeout(Duration::from_millis(500))
        .expect("timeout");
    let mut got = vec![0u8; n];
    master.read_exact(&mut got).expect("the packet's bytes");
    got
}

/// `nod-core`'s framing of an instruction.
fn framed(id: u8, instruction: u8, params: &[u8]) -> Vec<u8> {
    let mut out = vec![0u8; 2 * params.len() + 16];
    let n = encode(&mut out, id, instruction, params).expect("encode");
    out.truncate(n);
    out
}

/// Parameters dense in the bytes stuffing is about.
fn params(max: usize) -> impl Strategy<Value = Vec<u8>> {
    proptest::collection::vec(
        prop_oneof![3 => Just(0xFFu8), 2 => Just(0xFDu8), 1 => Just(0x00u8), 2 => any::<u8>()],
        0..max,
    )
}

/// The instructions nod sends (`bus::transfer`, `bus::servos`, `nod scan`, `config apply`).
const NOD_INSTRUCTIONS: [u8; 5] = [
    ins::PING,
    ins::READ,
    ins::WRITE,
    ins::SYNC_READ,
    ins::SYNC_WRITE,
];

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn every_instruction_is_framed_as_nod_core_frames_it(
        id in 0u8..=252,
        k in 0..NOD_INSTRUCTIONS.len(),
        p in params(40),
    ) {
        let (mut master, path) = pty();
        let mut bus = dynamixel2::Bus::open(&path, 1_000_000).expect("bus");
        let instruction = NOD_INSTRUCTIONS[k];
        bus.write_instruction(id, instruction, p.len(), |b| b.copy_from_slice(&p))
            .expect("write");
        let want = framed(id, instruction, &p);
        prop_assert_eq!(take(&mut master, want.len()), want);
    }

    #[test]
    fn goal_sync_writes_are_framed_as_nod_core_frames_them(goals in proptest::array::uniform3(any::<i32>())) {
        let (mut master, path) = pty();
        let robot = Robot::load(None).expect("default robot");
        let joints = robot.shaper.joints;
        let mut servos = Servos::open(&path, 1_000_000, joints).expect("open");
        servos
            .write_goals(goals.map(nod_core::units::Ticks), [true; 3])
            .expect("sync write");
        let mut p = vec![116, 0, 4, 0];
        for (j, g) in joints.iter().zip(goals) {
            p.push(j.id);
            p.extend_from_slice(&g.to_le_bytes());
        }
        let want = framed(0xFE, ins::SYNC_WRITE, &p);
        prop_assert_eq!(take(&mut master, want.len()), want);
    }

    #[test]
    fn every_reply_is_unstuffed_to_what_the_servo_sent(id in 0u8..=252, p in params(40)) {
        let (mut master, path) = pty();
        let mut bus = dynamixel2::Bus::open(&path, 1_000_000).expect("bus");
        let mut out = vec![0u8; 2 * p.len() + 16];
        let mut scratch = vec![0u8; p.len() + 1];
        let n = encode_status(&mut out, id, 0, &p, &mut scratch).expect("encode");
        std::io::Write::write_all(&mut master, &out[..n]).expect("reply");
        let got = bus
            .read_status_response_deadline(Instant::now() + Duration::from_millis(500))
            .expect("a valid reply");
        prop_assert_eq!(got.packet_id(), id);
        prop_assert_eq!(got.parameters(), &p[..]);
    }
}

/// The run upstream 0.9.1 gets wrong, named (the property tests reach it by chance only).
#[test]
fn a_run_of_three_ff_before_fd_is_stuffed_and_unstuffed() {
    let (mut master, path) = pty();
    let mut bus = dynamixel2::Bus::open(&path, 1_000_000).expect("bus");
    let p = [0x14, 0x00, 0xFF, 0xFF, 0xFF, 0xFD];
    bus.write_instruction(1, ins::WRITE, p.len(), |b| b.copy_from_slice(&p))
        .expect("write");
    let want = framed(1, ins::WRITE, &p);
    assert_eq!(&want[8..15], &[0x14, 0x00, 0xFF, 0xFF, 0xFF, 0xFD, 0xFD]);
    assert_eq!(take(&mut master, want.len()), want);
    // And the servo's side: nod-core's parser reads back what was meant.
    let mut parser = Parser::new();
    let frame = want
        .iter()
        .find_map(|&b| parser.feed(b).ok().flatten())
        .expect("a frame");
    assert_eq!(parser.params(&frame), &p);
}

#[test]
fn a_refusal_carries_the_id_of_the_servo_that_sent_it() {
    let (mut master, path) = pty();
    let mut bus = dynamixel2::Bus::open(&path, 1_000_000).expect("bus");
    let mut out = [0u8; 32];
    let mut scratch = [0u8; 8];
    let n = encode_status(&mut out, 7, 0x06, &[], &mut scratch).expect("encode");
    std::io::Write::write_all(&mut master, &out[..n]).expect("reply");
    match bus.read_status_response_deadline(Instant::now() + Duration::from_millis(500)) {
        Err(dynamixel2::ReadError::MotorError(m)) => {
            assert_eq!((m.packet_id, m.error_number()), (7, 6));
        }
        other => panic!("a refusal from servo 7, got {other:?}"),
    }
}

#[test]
fn a_status_packet_without_an_error_byte_is_damaged_and_the_next_one_is_read() {
    let (mut master, path) = pty();
    let mut bus = dynamixel2::Bus::open(&path, 1_000_000).expect("bus");
    let mut bytes = too_short_status(1);
    let mut out = [0u8; 32];
    let mut scratch = [0u8; 8];
    let n = encode_status(&mut out, 2, 0, &[9], &mut scratch).expect("encode");
    bytes.extend_from_slice(&out[..n]);
    std::io::Write::write_all(&mut master, &bytes).expect("write");
    let deadline = Instant::now() + Duration::from_millis(500);
    assert!(matches!(
        bus.read_status_response_deadline(deadline),
        Err(dynamixel2::ReadError::InvalidMessage(_))
    ));
    let next = bus
        .read_status_response_deadline(deadline)
        .expect("the next packet");
    assert_eq!((next.packet_id(), next.parameters()), (2, &[9u8][..]));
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
            std::io::Write::write_all(&mut master, &too_short_status(id)).expect("reply");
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

/// A "servo" that answers the k-th Read with the value 1000 + k, `late_ms(k)` late; it returns
/// how many Reads it was sent.
fn answering(
    mut master: serial2::SerialPort,
    id: u8,
    late_ms: fn(i32) -> u64,
) -> std::thread::JoinHandle<i32> {
    std::thread::spawn(move || {
        master
            .set_read_timeout(Duration::from_millis(800))
            .expect("timeout");
        let mut parser = Parser::new();
        let mut buf = [0u8; 64];
        let mut k = 0i32;
        while let Ok(n) = master.read(&mut buf) {
            if n == 0 {
                break;
            }
            for &b in &buf[..n] {
                let Ok(Some(frame)) = parser.feed(b) else {
                    continue;
                };
                let p = parser.params(&frame).to_vec();
                if frame.instruction != ins::READ {
                    continue;
                }
                // Answer with as many bytes as asked: the first 4 the value, the rest 0.
                let mut data = vec![0u8; usize::from(p[2])];
                data[..4].copy_from_slice(&(1000 + k).to_le_bytes());
                std::thread::sleep(Duration::from_millis(late_ms(k)));
                let mut out = [0u8; 64];
                let mut scratch = [0u8; 16];
                let n = encode_status(&mut out, id, 0, &data, &mut scratch).expect("encode");
                std::io::Write::write_all(&mut master, &out[..n]).expect("reply");
                k += 1;
            }
        }
        k
    })
}

#[test]
fn a_late_reply_is_not_taken_for_the_answer_to_the_retry() {
    let (master, path) = pty();
    let robot = Robot::load(None).expect("default robot");
    let joints = robot.shaper.joints;
    let mut servos = Servos::open(&path, robot.bus.baud_rate, joints).expect("open");
    let id = joints[0].id;
    // The first reply 60 ms late: past nod's 34 ms window, while its retry is under way.
    let servo = answering(master, id, |k| if k == 0 { 60 } else { 0 });
    // Request 0 times out; its reply (1000) arrives during the retry (request 1, 1001).
    let v = servos.read_value(id, 132, 4).expect("the retry's answer");
    assert_eq!(v, 1001, "the retry's own reply, not the late one");
    assert_eq!(
        servos.stats().stale,
        1,
        "the late reply is counted as stale"
    );
    drop(servos);
    servo.join().expect("servo thread");
}

/// robot.toml's `reply_timeout_ms` and `retries` are what the bus waits and how often it asks:
/// a servo that always answers 40 ms late is lost after 1 + retries requests with a 5 ms
/// timeout (the error says how many), and is read with a 100 ms one.
#[test]
fn the_reply_timeout_and_the_retries_are_robot_tomls() {
    let robot = Robot::load(None).expect("default robot");
    let id = robot.shaper.joints[0].id;
    let slow = |_| 40;
    let (master, path) = pty();
    let servo = answering(master, id, slow);
    let mut servos = Servos::for_robot(&path, &robot).expect("open");
    let timing = |ms, retries| Timing {
        reply_timeout: Duration::from_millis(ms),
        retries,
    };
    servos.set_timing(timing(5, 2));
    let start = Instant::now();
    let e = servos
        .read_value(id, 132, 4)
        .expect_err("every reply is late");
    let waited = start.elapsed();
    assert!(
        matches!(e, BusError::Silent { id: i, tries: 3, .. } if i == id),
        "three tries, then lost: {e}"
    );
    assert!(e.to_string().contains("no reply in 3 tries"), "{e}");
    assert!(
        waited < Duration::from_millis(3 * 34),
        "three 5 ms windows, not the default 34 ms ones: {waited:?}"
    );
    drop(servos);
    assert_eq!(
        servo.join().expect("servo thread"),
        3,
        "three requests sent"
    );
    let (master, path) = pty();
    let servo = answering(master, id, slow);
    let mut servos = Servos::for_robot(&path, &robot).expect("open");
    servos.set_timing(timing(100, 0));
    assert_eq!(servos.read_value(id, 132, 4).expect("within 100 ms"), 1000);
    drop(servos);
    assert_eq!(servo.join().expect("servo thread"), 1);
}

#[test]
fn a_refusal_in_a_sync_read_names_the_servo_that_refused() {
    let (mut master, path) = pty();
    let robot = Robot::load(None).expect("default robot");
    let joints = robot.shaper.joints;
    let mut servos = Servos::open(&path, robot.bus.baud_rate, joints).expect("open");
    let (pitch, yaw, roll) = (joints[0].id, joints[1].id, joints[2].id);
    // The Sync Read lists pitch, yaw, roll; roll refuses first (access error), before the
    // others answer: the refusal is roll's, not that of the first servo still owed a reply.
    let servo = std::thread::spawn(move || {
        master
            .set_read_timeout(Duration::from_millis(800))
            .expect("timeout");
        let mut parser = Parser::new();
        let mut buf = [0u8; 64];
        'wait: while let Ok(n) = master.read(&mut buf) {
            for &b in &buf[..n] {
                let Ok(Some(frame)) = parser.feed(b) else {
                    continue;
                };
                if frame.instruction != ins::SYNC_READ {
                    continue;
                }
                let len = usize::from(parser.params(&frame)[2]);
                let mut out = Vec::new();
                for (id, error) in [(roll, 0x07), (pitch, 0), (yaw, 0)] {
                    let data = if error == 0 { vec![0u8; len] } else { vec![] };
                    let mut o = [0u8; 64];
                    let mut scratch = [0u8; 16];
                    let n = encode_status(&mut o, id, error, &data, &mut scratch).expect("encode");
                    out.extend_from_slice(&o[..n]);
                }
                std::io::Write::write_all(&mut master, &out).expect("replies");
                break 'wait;
            }
        }
        master // kept open until joined: a closed master end fails the reads
    });
    let e = servos.present().expect_err("roll refused");
    assert!(
        matches!(&e, BusError::Protocol { id, axis: "roll", .. } if *id == roll),
        "{e}"
    );
    assert!(e.to_string().contains("access error"), "{e}");
    servo.join().expect("servo thread");
}
