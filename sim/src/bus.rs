//! Several simulated servos on one half-duplex bus: bytes in, reply bytes out, in the order real
//! servos answer — a broadcast ping by ascending ID, a sync read in the order of the IDs it
//! lists, a bulk read in the order of its records.

use crate::servo::Servo;
use nod_core::protocol::{BROADCAST_ID, Frame, HEADER, Parser, crc16, instruction as ins};

/// The servos sharing a bus, and the parser framing what the host sends.
#[derive(Debug, Clone)]
pub struct Bus {
    servos: Vec<Servo>,
    parser: Parser,
    /// Damaged packets seen (CRC or length errors), which servos ignore.
    pub rejected: u64,
    /// Instruction packets that wrote a Goal Position.
    pub goal_packets: u64,
    /// Where each reply appended by [`Bus::receive`] ends in its output, and who sent it.
    pub reply_ends: Vec<(u8, usize)>,
}

impl Bus {
    /// A bus with these servos.
    pub fn new(servos: Vec<Servo>) -> Self {
        Self {
            servos,
            parser: Parser::new(),
            rejected: 0,
            goal_packets: 0,
            reply_ends: Vec::new(),
        }
    }

    /// The servo with `id`.
    pub fn servo(&self, id: u8) -> Option<&Servo> {
        self.servos.iter().find(|s| s.id() == id)
    }

    /// The servo with `id`, mutably (for the simulation's side).
    pub fn servo_mut(&mut self, id: u8) -> Option<&mut Servo> {
        self.servos.iter_mut().find(|s| s.id() == id)
    }

    /// Takes the servo with `id` off the bus (it no longer hears or answers).
    pub fn remove(&mut self, id: u8) -> Option<Servo> {
        let i = self.servos.iter().position(|s| s.id() == id)?;
        Some(self.servos.remove(i))
    }

    /// Keeps the next `dt` seconds off every servo's Bus Watchdog (time the simulator itself
    /// was not running, while the host's bytes waited for it).
    pub fn pause_watchdogs(&mut self, dt: f64) {
        for s in &mut self.servos {
            s.pause_watchdog(dt);
        }
    }

    /// Advances every servo's motion by `dt` seconds.
    pub fn tick(&mut self, dt: f64) {
        for s in &mut self.servos {
            s.tick(dt);
        }
    }

    /// Takes bytes from the host; appends the servos' replies to `out`.
    pub fn receive(&mut self, bytes: &[u8], out: &mut Vec<u8>) {
        for &b in bytes {
            match self.parser.feed(b) {
                Ok(Some(frame)) => {
                    let params = self.parser.params(&frame).to_vec();
                    self.dispatch(&frame, &params, out);
                }
                Ok(None) => {}
                Err(_) => self.rejected += 1,
            }
        }
    }

    fn dispatch(&mut self, f: &Frame, p: &[u8], out: &mut Vec<u8>) {
        if f.instruction == ins::STATUS {
            return; // another device's reply on the wire
        }
        if (f.id, f.instruction) == (BROADCAST_ID, ins::FAST_SYNC_READ) {
            self.fast_sync_read(p, out);
            return;
        }
        let order: Vec<u8> = match (f.id, f.instruction) {
            (BROADCAST_ID, ins::SYNC_READ) => p.get(4..).unwrap_or_default().to_vec(),
            (BROADCAST_ID, ins::BULK_READ) => p.chunks_exact(5).map(|r| r[0]).collect(),
            (BROADCAST_ID, _) => {
                let mut ids: Vec<u8> = self.servos.iter().map(Servo::id).collect();
                ids.sort_unstable();
                ids
            }
            (id, _) => vec![id],
        };
        for id in order {
            if let Some(s) = self.servo_mut(id) {
                let before = out.len();
                s.handle(f, p, out);
                if out.len() > before {
                    self.reply_ends.push((id, out.len()));
                }
            }
        }
        let mut wrote_goal = false;
        for s in &mut self.servos {
            wrote_goal |= s.take_goal_written();
        }
        self.goal_packets += u64::from(wrote_goal);
    }

    /// Fast Sync Read: the listed servos answer together in one status packet from the
    /// broadcast ID, each adding `error, id, data` and a CRC of the packet so far; the last
    /// servo's CRC is the packet's. As on real servos, this packet is not byte-stuffed.
    fn fast_sync_read(&mut self, p: &[u8], out: &mut Vec<u8>) {
        let ids = p.get(4..).unwrap_or_default().to_vec();
        let parts: Vec<(u8, u8, Vec<u8>)> = ids
            .iter()
            .filter_map(|&id| {
                let s = self.servo_mut(id)?;
                s.fast_read(p).map(|(e, d)| (e, id, d))
            })
            .collect();
        if parts.is_empty() {
            return;
        }
        let body: usize = parts.iter().map(|(_, _, d)| d.len() + 4).sum();
        // Length = instruction + blocks (the last one's CRC is the packet CRC).
        let length = (1 + body) as u16;
        let start = out.len();
        out.extend_from_slice(&HEADER);
        out.push(BROADCAST_ID);
        out.extend_from_slice(&length.to_le_bytes());
        out.push(ins::STATUS);
        for (err, id, data) in parts {
            out.push(err);
            out.push(id);
            out.extend_from_slice(&data);
            let crc = crc16(0, &out[start..]);
            out.extend_from_slice(&crc.to_le_bytes());
        }
        self.reply_ends.push((BROADCAST_ID, out.len()));
    }
}
