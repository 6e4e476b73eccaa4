//! Any bytes arriving where nod's host side waits for servo replies (dynamixel2's status
//! reader, as the bus layer uses it): a packet or an error, never a panic or a hang. The first
//! byte chooses raw bytes or packets built with a valid CRC from the rest.
#![no_main]
mod packets;
use libfuzzer_sys::fuzz_target;
use std::io::Write;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Whether a panic is dynamixel2 0.9.1's known one: a status packet with LEN = 3.
fn is_known(at: &std::panic::Location<'_>) -> bool {
    at.file().ends_with("dynamixel2-0.9.1/src/bus.rs") && at.line() == 302
}

static PORTS: Mutex<Option<(serial2::SerialPort, dynamixel2::Bus<Vec<u8>, Vec<u8>>)>> =
    Mutex::new(None);

fuzz_target!(|data: &[u8]| {
    let mut guard = PORTS
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let (master, bus) = guard.get_or_insert_with(|| {
        // libFuzzer's hook aborts on any panic: the known one unwinds to the catch below.
        let libfuzzer_hook = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !info.location().is_some_and(is_known) {
                libfuzzer_hook(info);
            }
        }));
        let (master, slave) = serial2::SerialPort::pair().expect("pty");
        let path = std::fs::read_link(format!(
            "/proc/self/fd/{}",
            std::os::fd::AsRawFd::as_raw_fd(&slave)
        ))
        .expect("pty path");
        let bus = dynamixel2::Bus::open(&path, 1_000_000).expect("bus");
        (master, bus)
    });
    let Some((_, bytes)) = packets::input_bytes(data) else {
        return;
    };
    let _ = master.write_all(&bytes);
    // The bytes are already waiting in the pty: a short deadline only ends the last read.
    let deadline = Instant::now() + Duration::from_micros(200);
    // Read until the bytes are used up (then a timeout); every outcome is fine but a panic,
    // except the one known panic nod's bus layer catches (tests/bus_guard.rs).
    for _ in 0..64 {
        let read = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            match bus.read_status_response_deadline(deadline) {
                Ok(p) => {
                    let _ = (p.packet_id(), p.parameters().len(), p.alert());
                    true
                }
                Err(dynamixel2::ReadError::Io(_)) => false,
                Err(_) => true,
            }
        }));
        match read {
            Ok(true) => {}
            Ok(false) => break,
            Err(_) => {} // the known panic (any other aborted in the hook)
        }
    }
    // Leave nothing for the next input.
    let _ = bus.read_status_response_deadline(Instant::now());
});
