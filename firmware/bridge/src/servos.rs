//! The bridge as Dynamixel Protocol 2.0 master: the packets it sends the three servos (one Sync
//! Write of goals, one Sync Read of present positions per cycle, torque on and off) and what it
//! takes from their replies. Fixed buffers, nothing allocated.

use nod_core::protocol::{self, BROADCAST_ID, Parser, instruction as ins};
use nod_core::units::Ticks;

/// Goal Position.
const GOAL_POSITION: u16 = 116;
/// Present Position.
const PRESENT_POSITION: u16 = 132;
/// Torque Enable.
const TORQUE_ENABLE: u16 = 64;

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

fn sync_write(address: u16, size: usize, ids: [u8; 3], data: [[u8; 4]; 3]) -> Packet {
    let mut p = [0u8; 4 + 3 * 5];
    p[..2].copy_from_slice(&address.to_le_bytes());
    p[2..4].copy_from_slice(&(size as u16).to_le_bytes());
    let mut n = 4;
    for (id, d) in ids.iter().zip(data) {
        p[n] = *id;
        p[n + 1..n + 1 + size].copy_from_slice(&d[..size]);
        n += 1 + size;
    }
    Packet::build(BROADCAST_ID, ins::SYNC_WRITE, &p[..n])
}

/// One Sync Write of the three goal positions.
pub fn goals(ids: [u8; 3], ticks: [Ticks; 3]) -> Packet {
    sync_write(GOAL_POSITION, 4, ids, ticks.map(|t| t.0.to_le_bytes()))
}

/// Torque on or off on all three, in one Sync Write.
pub fn torque(ids: [u8; 3], on: bool) -> Packet {
    sync_write(TORQUE_ENABLE, 1, ids, [[u8::from(on), 0, 0, 0]; 3])
}

/// The Sync Read of the three present positions.
pub fn read_present(ids: [u8; 3]) -> Packet {
    let a = PRESENT_POSITION.to_le_bytes();
    Packet::build(
        BROADCAST_ID,
        ins::SYNC_READ,
        &[a[0], a[1], 4, 0, ids[0], ids[1], ids[2]],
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
    },
    /// Joint `joint` refused (its status error code).
    Refused {
        /// Which joint.
        joint: usize,
        /// The error code (without the alert bit).
        code: u8,
    },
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
        let d: [u8; 4] = data.try_into().ok()?;
        Some(Reply::Present {
            joint,
            ticks: Ticks(i32::from_le_bytes(d)),
            alert: error & 0x80 != 0,
        })
    }
}
