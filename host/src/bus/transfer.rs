//! Instruction/reply transfers on top of dynamixel2's framing, robust to a noisy bus: replies
//! are matched to the servo they come from (a late reply from an earlier request is skipped,
//! not mistaken for the current one, as dynamixel2's helpers do), damaged packets are skipped,
//! and the retry policy is one retry after a timeout, two after damaged replies.

use super::error::{BusError, BusStats, write_error};
use dynamixel2::ReadError;
use dynamixel2::instructions::instruction_id::{READ, SYNC_READ};
use dynamixel2::instructions::packet_id::BROADCAST;
use std::time::{Duration, Instant};

/// Whether an I/O error is the port itself failing (as opposed to a quiet bus).
fn port_failure(e: &std::io::Error) -> bool {
    !matches!(
        e.kind(),
        std::io::ErrorKind::TimedOut
            | std::io::ErrorKind::WouldBlock
            | std::io::ErrorKind::Interrupted
    )
}

/// How waiting for replies ended, for the ones that did not come.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Shortfall {
    /// Nothing wrong arrived: the servo was silent.
    Silent,
    /// Damaged packets arrived meanwhile.
    Damaged,
}

/// The bus beneath the servo layer: framing by dynamixel2, and which joint each ID is (for
/// the errors).
pub(super) struct Link {
    pub(super) bus: dynamixel2::Bus<Vec<u8>, Vec<u8>>,
    axes: [(u8, &'static str); 3],
    pub(super) stats: BusStats,
    last_sent: Option<Instant>,
}

impl Link {
    pub(super) fn new(
        bus: dynamixel2::Bus<Vec<u8>, Vec<u8>>,
        axes: [(u8, &'static str); 3],
    ) -> Self {
        Self {
            bus,
            axes,
            stats: BusStats::default(),
            last_sent: None,
        }
    }

    /// Forgets when the last packet went out.
    pub(super) fn restart_silence(&mut self) {
        self.last_sent = None;
    }

    /// Notes that a packet is going out now (for [`BusStats::max_silence_us`]).
    pub(super) fn note_sent(&mut self) {
        let now = Instant::now();
        if let Some(prev) = self.last_sent {
            let us = now.duration_since(prev).as_micros() as u64;
            self.stats.max_silence_us = self.stats.max_silence_us.max(us);
        }
        self.last_sent = Some(now);
    }

    fn ids(&self) -> [u8; 3] {
        self.axes.map(|a| a.0)
    }

    pub(super) fn axis_of(&self, id: u8) -> &'static str {
        self.axes
            .iter()
            .find(|a| a.0 == id)
            .map_or("unknown joint", |a| a.1)
    }

    /// Sends one instruction packet.
    fn send(&mut self, id: u8, instruction: u8, params: &[u8]) -> Result<(), BusError> {
        let axis = self.axis_of(id);
        self.note_sent();
        self.bus
            .write_instruction(id, instruction, params.len(), |b| b.copy_from_slice(params))
            .map_err(|e| write_error(e, id, axis))
    }

    /// How long to wait for `n` replies of `len` parameters: their transfer time at the baud
    /// rate plus the 34 ms ROBOTIS's SDK and dynamixel2 allow.
    fn reply_window(&self, n: usize, len: usize) -> Duration {
        let bits = (n * (11 + len) * 10) as f64;
        Duration::from_secs_f64(bits / f64::from(self.bus.baud_rate()) + 0.034)
    }

    /// Collects `N`-byte replies from `ids` into `out` until all came or the window closed.
    /// Packets from other IDs (late replies) and damaged packets are skipped.
    fn collect<const N: usize>(
        &mut self,
        ids: &[u8],
        out: &mut [Option<([u8; N], bool)>],
    ) -> Result<Option<Shortfall>, BusError> {
        let deadline = Instant::now() + self.reply_window(ids.len(), N);
        let mut damaged = false;
        while out.iter().any(Option::is_none) {
            // dynamixel2 0.9.1 panics on a status packet too short to hold its error byte
            // (LEN = 3: slicing 9..8 in `read_status_response_deadline`); noise on a real bus
            // can look like one. The packet is consumed before the panic, so it is caught
            // here and counted as a damaged reply (tests/bus_guard.rs holds both sides).
            let bus = &mut self.bus;
            let read = std::panic::catch_unwind(std::panic::AssertUnwindSafe(move || {
                bus.read_status_response_deadline(deadline).map(|p| {
                    let data = <[u8; N]>::try_from(p.parameters()).ok();
                    (p.packet_id(), data, p.alert())
                })
            }));
            let Ok(read) = read else {
                damaged = true;
                continue;
            };
            match read {
                Ok((id, data, alert)) => {
                    let k = ids.iter().position(|&i| i == id);
                    match (k, data) {
                        (Some(k), Some(d)) if out[k].is_none() => out[k] = Some((d, alert)),
                        _ => self.stats.stale += 1,
                    }
                }
                Err(ReadError::Io(e)) if port_failure(&e) => return Err(BusError::PortGone(e)),
                Err(ReadError::Io(_)) => break,
                Err(ReadError::MotorError(m)) => {
                    // A refusal, from the first servo still owed a reply (the packet's ID is
                    // not exposed with the error).
                    let id = ids[out.iter().position(Option::is_none).unwrap_or(0)];
                    return Err(BusError::Protocol {
                        id,
                        axis: self.axis_of(id),
                        detail: format!("status error {}", m.error_number()),
                    });
                }
                Err(_) => damaged = true,
            }
        }
        Ok(match (out.iter().any(Option::is_none), damaged) {
            (false, _) => None,
            (true, false) => Some(Shortfall::Silent),
            (true, true) => Some(Shortfall::Damaged),
        })
    }

    /// One instruction to servo `id` and its `N`-byte reply, with the retry policy: a timeout
    /// once, damaged replies twice. Returns the data and the reply's alert bit.
    pub(super) fn transfer<const N: usize>(
        &mut self,
        id: u8,
        instruction: u8,
        params: &[u8],
    ) -> Result<([u8; N], bool), BusError> {
        let (mut silent, mut damaged) = (0, 0);
        loop {
            self.send(id, instruction, params)?;
            let mut got = [None];
            let axis = self.axis_of(id);
            let (again, error) = match self.collect::<N>(&[id], &mut got)? {
                None => return got[0].ok_or(BusError::Silent { id, axis }),
                Some(Shortfall::Silent) => {
                    silent += 1;
                    (silent <= 1, BusError::Silent { id, axis })
                }
                Some(Shortfall::Damaged) => {
                    damaged += 1;
                    let detail = "bad checksum or framing".to_string();
                    (damaged <= 2, BusError::Damaged { id, axis, detail })
                }
            };
            if !again {
                return Err(error);
            }
            self.stats.retries += 1;
        }
    }

    /// A Sync Read of `N` bytes at `address` from every joint; a reply that did not come is
    /// then read on its own (with retries). Fixed-size buffers: no allocation.
    pub(super) fn sync_read_block<const N: usize>(
        &mut self,
        address: u16,
    ) -> Result<([[u8; N]; 3], [bool; 3]), BusError> {
        let ids = self.ids();
        let a = address.to_le_bytes();
        let params = [a[0], a[1], N as u8, 0, ids[0], ids[1], ids[2]];
        self.send(BROADCAST, SYNC_READ, &params)?;
        let mut got = [None::<([u8; N], bool)>; 3];
        self.collect::<N>(&ids, &mut got)?;
        let mut out = ([[0; N]; 3], [false; 3]);
        for (i, g) in got.into_iter().enumerate() {
            let (d, alert) = match g {
                Some(x) => x,
                None => {
                    self.stats.retries += 1;
                    self.transfer::<N>(ids[i], READ, &[a[0], a[1], N as u8, 0])?
                }
            };
            out.0[i] = d;
            out.1[i] = alert;
        }
        Ok(out)
    }
}
