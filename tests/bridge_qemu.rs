//! The bridge firmware as built for a real board (`firmware/boards/mps2-an386`, `make
//! firmware`), on QEMU's emulated MPS2-AN386 (Cortex-M4F): its UART0 is the host link, its
//! UART1 the servo bus, each on a Unix socket. The real binary answers the link's handshake,
//! takes robot.toml's settings, and then runs its control cycle (one Sync Read of the present
//! positions each) and its telemetry on its own TIMER0 clock.

use nod_core::link::{self, Config, MAX_FRAME, Receiver, ToBridge, ToHost, encode};
use nod_core::protocol::{Parser, instruction as ins};
use std::io::{Read, Write};
use std::os::unix::net::UnixStream;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

fn firmware() -> PathBuf {
    let elf = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../target/thumbv7em-none-eabihf/release/nod-bridge-mps2-an386");
    assert!(
        elf.exists(),
        "{} is missing: `make firmware` builds it",
        elf.display()
    );
    elf
}

/// QEMU running the firmware, and its two UARTs.
struct Board {
    qemu: Child,
    host: UnixStream,
    _dir: tempfile::TempDir,
}

impl Drop for Board {
    fn drop(&mut self) {
        let _ = self.qemu.kill();
        let _ = self.qemu.wait();
    }
}

fn connect(path: &std::path::Path) -> UnixStream {
    let start = Instant::now();
    loop {
        match UnixStream::connect(path) {
            Ok(s) => return s,
            Err(e) if start.elapsed() < Duration::from_secs(10) => {
                let _ = e;
                std::thread::sleep(Duration::from_millis(20));
            }
            Err(e) => panic!("QEMU's {}: {e}", path.display()),
        }
    }
}

/// Boots the firmware; the servo UART's bytes are collected into the returned buffer (QEMU
/// stalls a UART nobody reads).
fn boot() -> (Board, Arc<Mutex<Vec<u8>>>) {
    let dir = tempfile::tempdir().expect("tempdir");
    let sock = |n: &str| dir.path().join(format!("{n}.sock"));
    let chardev = |id: &str| {
        format!(
            "socket,id={id},path={},server=on,wait=on",
            sock(id).display()
        )
    };
    let qemu = Command::new("qemu-system-arm")
        .args(["-M", "mps2-an386", "-nographic", "-monitor", "none"])
        .args(["-chardev", &chardev("u0"), "-chardev", &chardev("u1")])
        .args(["-serial", "chardev:u0", "-serial", "chardev:u1", "-kernel"])
        .arg(firmware())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("qemu-system-arm (scripts/setup installs it)");
    let host = connect(&sock("u0"));
    let mut servo = connect(&sock("u1"));
    let bytes = Arc::new(Mutex::new(Vec::new()));
    let sink = Arc::clone(&bytes);
    std::thread::spawn(move || {
        let mut buf = [0u8; 4096];
        while let Ok(n) = servo.read(&mut buf) {
            if n == 0 {
                break;
            }
            sink.lock().expect("lock").extend_from_slice(&buf[..n]);
        }
    });
    (
        Board {
            qemu,
            host,
            _dir: dir,
        },
        bytes,
    )
}

fn send(board: &mut Board, seq: u16, msg: ToBridge) {
    let mut out = [0u8; MAX_FRAME];
    let n = encode(seq, &msg, &mut out).expect("encode");
    board.host.write_all(&out[..n]).expect("to the bridge");
}

/// The host link's frames for `for_`.
fn frames(board: &mut Board, for_: Duration) -> Vec<ToHost> {
    let mut rx = Receiver::<ToHost>::new();
    let mut got = Vec::new();
    let until = Instant::now() + for_;
    board
        .host
        .set_read_timeout(Some(Duration::from_millis(20)))
        .expect("timeout");
    let mut buf = [0u8; 256];
    while Instant::now() < until {
        if let Ok(n) = board.host.read(&mut buf) {
            got.extend(buf[..n].iter().filter_map(|&b| rx.push(b)).map(|(_, m)| m));
        }
    }
    got
}

fn sync_reads(bytes: &[u8]) -> usize {
    let mut p = Parser::new();
    bytes
        .iter()
        .filter_map(|&b| p.feed(b).ok().flatten())
        .filter(|f| f.instruction == ins::SYNC_READ)
        .count()
}

#[test]
fn the_bridge_firmware_on_an_emulated_cortex_m4_answers_configures_and_keeps_time() {
    let (mut board, servo) = boot();
    send(
        &mut board,
        1,
        ToBridge::Hello {
            version: link::VERSION,
        },
    );
    let got = frames(&mut board, Duration::from_millis(1500));
    assert_eq!(
        got.first(),
        Some(&ToHost::Hello {
            version: link::VERSION
        }),
        "{got:?}"
    );
    assert_eq!(
        sync_reads(&servo.lock().expect("lock")),
        0,
        "unconfigured: the bus is quiet"
    );
    let robot = nod::robot::Robot::load(None).expect("default robot");
    let config = Config {
        shaper: robot.shaper,
        host_watchdog_ms: robot.bus.watchdog_ms,
        telemetry_hz: 50,
        torque_off_on_fault: true,
        bus_watchdog_ms: 100,
        reply_timeout_ms: robot.bus.bridge_reply_timeout_ms,
        silent_reads: robot.bus.bridge_silent_reads,
    };
    send(&mut board, 2, ToBridge::Config(config));
    let start = Instant::now();
    let got = frames(&mut board, Duration::from_millis(1000));
    let wall_s = start.elapsed().as_secs_f64();
    let telemetry = got
        .iter()
        .filter(|m| matches!(m, ToHost::Telemetry(_)))
        .count();
    let reads = sync_reads(&servo.lock().expect("lock"));
    // 100 Hz cycles and 50 Hz telemetry on TIMER0's clock, which QEMU runs at wall time.
    let rate = |n: usize| n as f64 / wall_s;
    assert!(
        (70.0..=130.0).contains(&rate(reads)),
        "{reads} Sync Reads in {wall_s:.2} s"
    );
    assert!(
        (30.0..=70.0).contains(&rate(telemetry)),
        "{telemetry} telemetry frames in {wall_s:.2} s"
    );
    // The servos never answered: nothing moved, no goal was written.
    let mut p = Parser::new();
    let writes = servo
        .lock()
        .expect("lock")
        .iter()
        .filter_map(|&b| p.feed(b).ok().flatten())
        .filter(|f| f.instruction == ins::SYNC_WRITE)
        .count();
    assert_eq!(writes, 0);
}
