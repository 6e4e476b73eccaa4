//! The bridge as Dynamixel Protocol 2.0 master: the packets it sends the three servos (one Sync
//! Write of goals and one Sync Read per cycle, torque on and off, the Bus Watchdog) and what it
//! takes from their replies. Fixed buffers, nothing allocated.
//!
//! The cycle's Sync Read is of Present Position alone (4 bytes) or, at the slow rate, of the
//! block from Present Current to Present Temperature (126..=146, 21 bytes: current, position
//! and temperature in one read, so the slow reads cost one longer reply, not another
//! turnaround), or of Hardware Error Status after a reply raised its alert bit. A reply says
//! which by its length, so nothing has to remember what was asked.

use nod_core::protocol::{self, BROADCAST_ID, Parser, instruction as ins};
use nod_core::units::Ticks;

/// Goal Position.
const GOAL_POSITION: u16 = 116;
/// Present Position.
const PRESENT_POSITION: u16 = 132;
/// Torque Enable.
const TORQUE_ENABLE: u16 = 64;
/// Hardware Error Status.
const HARDWARE_ERROR: u16 = 70;
/// Bus Watchdog (units of 20 ms; 0 clears a fired one).
const BUS_WATCHDOG: u16 = 98;
/// Present Current (Present Load on the XL430): the start of the slow-rate block.
const PRESENT_CURRENT: u16 = 126;
/// The slow-rate block's length: Present Current up to Present Temperature (146).
const HEALTH_LEN: usize = 21;

/// The longest packet the bridge sends (a Sync Write of three 4-byte goals, every byte stuffed).
pub const MAX_PACKET: usize = 64;

/// One packet for the servo bus.
#[derive(Debug, Clone, Copy)]
pub struct Packet {
    bytes: [u8; MAX_PACKET],
    len: usize,
}

impl Packet {
    /// Its bytes.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes[..self.len]
    }

    fn build(id: u8, instruction: u8, params: &[u8]) -> Self {
        let mut bytes = [0u8; MAX_PACKET];
        // The parameters are at most 4 + 3 × 5 bytes: always fits.
        let len = protocol::encode(&mut bytes, id, instruction, params).unwrap_or(0);
        Self { bytes, len }
    }
}

/// A Sync Write of `size` bytes at `address` to the servos of `ids` that are `to`.
fn sync_write(
    address: u16,
    size: usize,
    ids: [u8; 3],
    data: [[u8; 4]; 3],
    to: [bool; 3],
) -> Packet {
    let mut p = [0u8; 4 + 3 * 5];
    p[..2].copy_from_slice(&address.to_le_bytes());
    p[2..4].copy_from_slice(&(size as u16).to_le_bytes());
    let mut n = 4;
    for ((id, d), _) in ids.iter().zip(data).zip(to).filter(|(_, to)| *to) {
        p[n] = *id;
        p[n + 1..n + 1 + size].copy_from_slice(&d[..size]);
        n += 1 + size;
    }
    Packet::build(BROADCAST_ID, ins::SYNC_WRITE, &p[..n])
}

/// One Sync Write of the goal positions of the servos that are `to`.
pub fn goals(ids: [u8; 3], ticks: [Ticks; 3], to: [bool; 3]) -> Packet {
    sync_write(GOAL_POSITION, 4, ids, ticks.map(|t| t.0.to_le_bytes()), to)
}

/// Torque on or off on the servos that are `to`, in one Sync Write.
pub fn torque(ids: [u8; 3], on: bool, to: [bool; 3]) -> Packet {
    sync_write(TORQUE_ENABLE, 1, ids, [[u8::from(on), 0, 0, 0]; 3], to)
}

/// The Bus Watchdog of all three set to `ms` (rounded down to its 20 ms units; 0 clears a
/// fired watchdog and turns it off).
pub fn bus_watchdog(ids: [u8; 3], ms: u16) -> Packet {
    let units = (ms / 20).min(127) as u8;
    sync_write(BUS_WATCHDOG, 1, ids, [[units, 0, 0, 0]; 3], [true; 3])
}

/// What a cycle's Sync Read asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Read {
    /// Present Position.
    Present,
    /// Present Current through Present Temperature (position included).
    Health,
    /// Hardware Error Status.
    HardwareError,
}

/// The Sync Read of `what` from the three.
pub fn read(ids: [u8; 3], what: Read) -> Packet {
    let (address, len) = match what {
        Read::Present => (PRESENT_POSITION, 4),
        Read::Health => (PRESENT_CURRENT, HEALTH_LEN as u16),
        Read::HardwareError => (HARDWARE_ERROR, 1),
    };
    let a = address.to_le_bytes();
    let l = len.to_le_bytes();
    Packet::build(
        BROADCAST_ID,
        ins::SYNC_READ,
        &[a[0], a[1], l[0], l[1], ids[0], ids[1], ids[2]],
    )
}

/// What a servo's reply said.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reply {
    /// Joint `joint`'s present position.
    Present {
        /// Which joint (0 pitch, 1 yaw, 2 roll).
        joint: usize,
        /// Its position.
        ticks: Ticks,
        /// The reply's alert bit (a hardware error).
        alert: bool,
        /// Present Current and Temperature, when the slow-rate block was read.
        health: Option<Health>,
    },
    /// Joint `joint`'s Hardware Error Status.
    HardwareError {
        /// Which joint.
        joint: usize,
        /// Its bits.
        status: u8,
    },
    /// Joint `joint` refused (its status error code).
    Refused {
        /// Which joint.
        joint: usize,
        /// The error code (without the alert bit).
        code: u8,
    },
}

/// A servo's current and temperature.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Health {
    /// Present Current (Present Load on the XL430), raw.
    pub current_raw: i16,
    /// Present Temperature, °C.
    pub temperature_c: u8,
}

/// Reads the servos' replies off the bus.
#[derive(Debug, Clone, Default)]
pub struct Replies {
    parser: Parser,
    /// Damaged packets seen.
    pub damaged: u32,
}

impl Replies {
    /// One byte off the servo bus; a reply of one of `ids` when one ends.
    pub fn push(&mut self, ids: [u8; 3], b: u8) -> Option<Reply> {
        let frame = match self.parser.feed(b) {
            Ok(Some(f)) => f,
            Ok(None) => return None,
            Err(_) => {
                self.damaged += 1;
                return None;
            }
        };
        if frame.instruction != ins::STATUS {
            return None; // our own packet echoed on a half-duplex line
        }
        let joint = ids.iter().position(|&i| i == frame.id)?;
        let p = self.parser.params(&frame);
        let (&error, data) = p.split_first()?;
        let code = error & 0x7F;
        if code != 0 {
            return Some(Reply::Refused { joint, code });
        }
        let alert = error & 0x80 != 0;
        let position = |at: usize| {
            let d: [u8; 4] = data.get(at..at + 4)?.try_into().ok()?;
            Some(Ticks(i32::from_le_bytes(d)))
        };
        match data.len() {
            1 => Some(Reply::HardwareError {
                joint,
                status: data[0],
            }),
            4 => Some(Reply::Present {
                joint,
                ticks: position(0)?,
                alert,
                health: None,
            }),
            HEALTH_LEN => Some(Reply::Present {
                joint,
                // Position at 132, 6 bytes into the block; temperature its last byte.
                ticks: position(6)?,
                alert,
                health: Some(Health {
                    current_raw: i16::from_le_bytes([data[0], data[1]]),
                    temperature_c: data[HEALTH_LEN - 1],
                }),
            }),
            _ => None,
        }
    }
}
