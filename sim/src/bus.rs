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
    /// Replies garbled because several servos share their ID.
    pub collisions: u64,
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
            collisions: 0,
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
        match (f.id, f.instruction) {
            (BROADCAST_ID, ins::FAST_SYNC_READ) => {
                let (a, len) = (u16_at(p, 0), u16_at(p, 2));
                let ids = p.get(4..).unwrap_or_default();
                let records: Vec<(u8, u16, u16)> = match (a, len) {
                    (Some(a), Some(len)) => ids.iter().map(|&id| (id, a, len)).collect(),
                    _ => Vec::new(),
                };
                self.fast_read(&records, out);
                return;
            }
            (BROADCAST_ID, ins::FAST_BULK_READ) => {
                let records: Vec<(u8, u16, u16)> = p
                    .chunks_exact(5)
                    .filter_map(|r| Some((r[0], u16_at(r, 1)?, u16_at(r, 3)?)))
                    .collect();
                self.fast_read(&records, out);
                return;
            }
            _ => {}
        }
        let mut order: Vec<u8> = match (f.id, f.instruction) {
            (BROADCAST_ID, ins::SYNC_READ) => p.get(4..).unwrap_or_default().to_vec(),
            (BROADCAST_ID, ins::BULK_READ) => p.chunks_exact(5).map(|r| r[0]).collect(),
            (BROADCAST_ID, _) => {
                let mut ids: Vec<u8> = self.servos.iter().map(Servo::id).collect();
                ids.sort_unstable();
                ids
            }
            (id, _) => vec![id],
        };
        dedup_keeping_order(&mut order);
        for id in order {
            // Every servo with this ID acts on the packet; their replies overlap on the wire.
            let mut replies = Vec::new();
            for s in self.servos.iter_mut().filter(|s| s.id() == id) {
                let mut r = Vec::new();
                s.handle(f, p, &mut r);
                if !r.is_empty() {
                    replies.push(r);
                }
            }
            self.collisions += u64::from(replies.len() > 1);
            if let Some(reply) = collide(replies) {
                out.extend_from_slice(&reply);
                self.reply_ends.push((id, out.len()));
            }
        }
        let mut wrote_goal = false;
        for s in &mut self.servos {
            wrote_goal |= s.take_goal_written();
        }
        self.goal_packets += u64::from(wrote_goal);
    }

    /// Fast Sync / Fast Bulk Read: the listed servos (`id`, address, length) answer together
    /// in one status packet from the broadcast ID, each adding `error, id, data` and a CRC of
    /// the packet so far; the last servo's CRC is the packet's. As on real servos, this
    /// packet is not byte-stuffed.
    fn fast_read(&mut self, records: &[(u8, u16, u16)], out: &mut Vec<u8>) {
        let parts: Vec<(u8, u8, Vec<u8>)> = records
            .iter()
            .filter_map(|&(id, a, len)| {
                let s = self.servo_mut(id)?;
                s.fast_read(a, len).map(|(e, d)| (e, id, d))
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

fn u16_at(p: &[u8], i: usize) -> Option<u16> {
    Some(u16::from_le_bytes([*p.get(i)?, *p.get(i + 1)?]))
}

/// Removes repeated IDs (a Sync Read listing one twice gets one reply).
fn dedup_keeping_order(ids: &mut Vec<u8>) {
    let mut seen = [false; 256];
    ids.retain(|&id| !std::mem::replace(&mut seen[usize::from(id)], true));
}

/// What the wire carries when several servos send at once: their bytes overlap, never in
/// perfect step. The TTL bus idles high and a driven 0 wins, so each later reply is taken as
/// starting one bit time after the first (each byte shifted up a bit, the start bit's 0
/// coming in at bit 0) and ANDed with it; the result fails its framing or CRC, as real
/// collisions do, even when the servos sent identical bytes.
fn collide(replies: Vec<Vec<u8>>) -> Option<Vec<u8>> {
    replies.into_iter().reduce(|mut a, b| {
        if b.len() > a.len() {
            a.resize(b.len(), 0xFF);
        }
        for (x, y) in a.iter_mut().zip(b.iter().map(|y| y << 1)) {
            *x &= y;
        }
        a
    })
}
