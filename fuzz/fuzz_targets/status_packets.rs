//! Any bytes arriving where nod's host side waits for servo replies (dynamixel2's status
//! reader, as the bus layer uses it): a packet or an error, never a panic or a hang. The first
//! byte chooses raw bytes or packets built with a valid CRC from the rest.
#![no_main]
mod packets;
use libfuzzer_sys::fuzz_target;
use std::io::Write;
use std::sync::Mutex;
use std::time::{Duration, Instant};

static PORTS: Mutex<Option<(serial2::SerialPort, dynamixel2::Bus<Vec<u8>, Vec<u8>>)>> =
    Mutex::new(None);

fuzz_target!(|data: &[u8]| {
    let mut guard = PORTS
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let (master, bus) = guard.get_or_insert_with(|| {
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
    // Read until the bytes are used up (then a timeout); every outcome is fine but a panic
    // (0.9.1's panic on a status packet with LEN = 3 is fixed in nod's patched copy,
    // vendor/dynamixel2/NOD-PATCH.md).
    for _ in 0..64 {
        match bus.read_status_response_deadline(deadline) {
            Ok(p) => {
                let _ = (p.packet_id(), p.parameters().len(), p.alert());
            }
            Err(dynamixel2::ReadError::Io(_)) => break,
            Err(_) => {}
        }
    }
    // Leave nothing for the next input.
    let _ = bus.read_status_response_deadline(Instant::now());
});
