//! What a board gives the bridge, as `embedded-io` / `embedded-hal` 1.0 traits: a UART to the
//! host, a UART to the servos, and the direction pin of a half-duplex TTL bus (high while the
//! bridge transmits); and the loop body every board runs with its millisecond clock.

use crate::Bridge;
use embedded_hal::digital::OutputPin;
use embedded_io::{Read, ReadReady, Write, WriteReady};
use nod_core::link::MAX_FRAME;

/// A board's ports.
pub struct Board<H, S, D> {
    /// The host link.
    pub host: H,
    /// The servo bus.
    pub servos: S,
    /// The servo bus's direction: high transmits, low receives (a full-duplex or auto-direction
    /// adapter takes a pin that does nothing).
    pub direction: D,
}

/// Port errors seen (each is counted and the loop goes on: a UART error is a lost byte, which
/// the link and the Dynamixel framing already survive).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PortErrors {
    /// Reading or writing the host link.
    pub host: u32,
    /// Reading or writing the servo bus, or switching its direction.
    pub servos: u32,
}

/// The bridge, its board and the loop's state.
pub struct Runner<H, S, D> {
    /// The logic.
    pub bridge: Bridge,
    /// The ports.
    pub board: Board<H, S, D>,
    /// What went wrong on them.
    pub errors: PortErrors,
    /// The frame going to the host, and how much of it went.
    frame: [u8; MAX_FRAME],
    frame_len: usize,
    frame_sent: usize,
}

/// Every byte waiting on `port`, to `take` (stops at the first error, counted).
fn drain<P: Read + ReadReady>(port: &mut P, errors: &mut u32, mut take: impl FnMut(u8)) {
    let mut b = [0u8; 1];
    loop {
        match port.read_ready() {
            Ok(true) => {}
            Ok(false) => return,
            Err(_) => {
                *errors += 1;
                return;
            }
        }
        match port.read(&mut b) {
            Ok(1) => take(b[0]),
            Ok(_) => return,
            Err(_) => {
                *errors += 1;
                return;
            }
        }
    }
}

impl<H, S, D> Runner<H, S, D>
where
    H: Read + ReadReady + Write + WriteReady,
    S: Read + ReadReady + Write,
    D: OutputPin,
{
    /// A bridge on `board`, its servo bus set to receive.
    pub fn new(mut board: Board<H, S, D>) -> Self {
        let mut errors = PortErrors::default();
        if board.direction.set_low().is_err() {
            errors.servos += 1;
        }
        Self {
            bridge: Bridge::new(),
            board,
            errors,
            frame: [0; MAX_FRAME],
            frame_len: 0,
            frame_sent: 0,
        }
    }

    /// One pass of the loop at `now_ms`: what the UARTs received, the control cycle when due
    /// (the direction pin high while its packets go out), and as much of a frame for the host
    /// as its UART takes now. Never waits for the host: a host link that stalls (a USB host
    /// that stopped reading) delays telemetry, never the servos' cycle.
    pub fn poll(&mut self, now_ms: u32) {
        let (bridge, board, errors) = (&mut self.bridge, &mut self.board, &mut self.errors);
        drain(&mut board.host, &mut errors.host, |b| {
            bridge.host_byte(b, now_ms)
        });
        drain(&mut board.servos, &mut errors.servos, |b| {
            bridge.servo_byte(b, now_ms)
        });
        if bridge.due(now_ms) {
            let mut failed = board.direction.set_high().is_err();
            let servos = &mut board.servos;
            bridge.cycle(now_ms, |p| failed |= servos.write_all(p).is_err());
            failed |= servos.flush().is_err();
            failed |= board.direction.set_low().is_err();
            errors.servos += u32::from(failed);
        }
        if self.frame_sent == self.frame_len
            && let Some(n) = bridge.host_frame(now_ms, &mut self.frame)
        {
            (self.frame_len, self.frame_sent) = (n, 0);
        }
        while self.frame_sent < self.frame_len {
            let sent = match board.host.write_ready() {
                Ok(true) => board
                    .host
                    .write(&self.frame[self.frame_sent..self.frame_len]),
                Ok(false) => break,
                Err(e) => Err(e),
            };
            match sent {
                Ok(n) => self.frame_sent += n.max(1),
                Err(_) => {
                    // The rest of the frame is lost; the host's receiver drops what came.
                    errors.host += 1;
                    self.frame_sent = self.frame_len;
                }
            }
        }
    }
}
