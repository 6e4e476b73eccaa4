//! Instruction/reply transfers on top of dynamixel2's framing, robust to a noisy bus: replies
//! are matched to the servo they come from by the ID in the status packet (a late reply from
//! an earlier request is skipped, not mistaken for the current one, as dynamixel2's helpers
//! do), damaged packets are skipped, and the retry policy is one retry after a timeout, two
//! after damaged replies.
//!
//! A status packet does not say which request it answers, so a reply that missed its
//! request's window could be taken for the answer to the next request to the same servo.
//! Reads are tagged instead: each asks for 0–3 bytes more than it needs, the count advancing
//! whenever a window closes with a reply missing, and only a reply of the current length is
//! accepted. A reply more than [`READ_TAGS`] − 1 missed windows late would still pass; a write's
//! or ping's acknowledgement carries no tag (nod neither writes nor pings on the control loop).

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

/// How many read lengths the tags cycle through (a read asks for up to `READ_TAGS − 1` extra
/// bytes; every control-table block nod reads has that many bytes after it).
pub(super) const READ_TAGS: u8 = 4;

/// How long nod reads on after a reply window that closed while its thread was not running.
const GRACE: Duration = Duration::from_millis(2);

/// A thread that returns this much after a window's deadline was not running at it, µs (on
/// time, the read returns within a few tens of µs of it).
const LATE_BY_US: u64 = 1000;

/// The most parameters an untagged instruction nod sends has (a Write of 8 bytes).
const MAX_PARAMS: usize = 10;

/// The name of a status packet's error code (Protocol 2.0, "Status Packet").
fn status_error_name(code: u8) -> &'static str {
    match code {
        0x01 => "result fail",
        0x02 => "instruction error",
        0x03 => "CRC error",
        0x04 => "data range error",
        0x05 => "data length error",
        0x06 => "data limit error",
        0x07 => "access error",
        _ => "unknown error",
    }
}

/// How waiting for replies ended, for the ones that did not come.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Shortfall {
    /// Nothing wrong arrived: the servo was silent.
    Silent,
    /// Damaged packets arrived meanwhile.
    Damaged,
}

/// How long nod waits for replies and how often it asks again: robot.toml's `[bus]`
/// `reply_timeout_ms` and `retries`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Timing {
    /// How long a reply may take beyond its transfer time at the baud rate.
    pub reply_timeout: Duration,
    /// Requests sent again after a reply that did not come, before the servo counts as lost.
    pub retries: u8,
}

impl Default for Timing {
    /// 34 ms, as ROBOTIS's SDK and dynamixel2 allow (twice a USB adapter's default 16 ms
    /// latency timer, and more than the simulated head's longest reply under load), and one
    /// retry.
    fn default() -> Self {
        Self {
            reply_timeout: Duration::from_millis(34),
            retries: 1,
        }
    }
}

/// The bus beneath the servo layer: framing by dynamixel2, and which joint each ID is (for
/// the errors).
pub(super) struct Link {
    pub(super) bus: dynamixel2::Bus<Vec<u8>, Vec<u8>>,
    pub(super) timing: Timing,
    axes: [(u8, &'static str); 3],
    pub(super) stats: BusStats,
    last_sent: Option<Instant>,
    /// How late this thread was at the close of the last reply window, µs.
    late_us: u64,
    /// Extra bytes the next read asks for (below [`READ_TAGS`]).
    tag: u8,
}

impl Link {
    pub(super) fn new(
        bus: dynamixel2::Bus<Vec<u8>, Vec<u8>>,
        axes: [(u8, &'static str); 3],
    ) -> Self {
        Self {
            bus,
            timing: Timing::default(),
            axes,
            stats: BusStats::default(),
            last_sent: None,
            late_us: 0,
            tag: 0,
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
    /// rate plus the reply timeout.
    fn reply_window(&self, n: usize, len: usize) -> Duration {
        let bits = (n * (11 + len) * 10) as f64;
        Duration::from_secs_f64(bits / f64::from(self.bus.baud_rate())) + self.timing.reply_timeout
    }

    /// Collects `N`-byte replies from `ids` into `out` until all came or the window closed;
    /// a reply must hold `N + extra` parameters, of which the first `N` are kept. Packets from
    /// other IDs, of another length (late replies) and damaged packets are skipped. A window
    /// that closes with a reply missing advances the read tag.
    fn collect<const N: usize>(
        &mut self,
        ids: &[u8],
        extra: usize,
        out: &mut [Option<([u8; N], bool)>],
    ) -> Result<Option<Shortfall>, BusError> {
        let asked = Instant::now();
        let mut deadline = asked + self.reply_window(ids.len(), N + extra);
        let (mut damaged, mut graced) = (false, false);
        self.late_us = 0;
        while out.iter().any(Option::is_none) {
            let read = self.bus.read_status_response_deadline(deadline).map(|p| {
                let params = p.parameters();
                let data = (params.len() == N + extra)
                    .then(|| <[u8; N]>::try_from(&params[..N]).ok())
                    .flatten();
                (p.packet_id(), data, p.alert())
            });
            match read {
                Ok((id, data, alert)) => {
                    let k = ids.iter().position(|&i| i == id);
                    match (k, data) {
                        (Some(k), Some(d)) if out[k].is_none() => {
                            out[k] = Some((d, alert));
                            let us = asked.elapsed().as_micros() as u64;
                            self.stats.max_reply_us = self.stats.max_reply_us.max(us);
                        }
                        _ => self.stats.stale += 1,
                    }
                }
                Err(ReadError::Io(e)) if port_failure(&e) => return Err(BusError::PortGone(e)),
                Err(ReadError::Io(_)) => {
                    // dynamixel2 gives up at the deadline without reading what the OS already
                    // holds: if this thread was not running then (a busy computer), a reply
                    // may be waiting. Read once more, briefly, before calling it missing.
                    let now = Instant::now();
                    let late = now.saturating_duration_since(deadline).as_micros() as u64;
                    self.late_us = self.late_us.max(late);
                    self.stats.max_late_us = self.stats.max_late_us.max(late);
                    if graced || late < LATE_BY_US {
                        break;
                    }
                    graced = true;
                    deadline = now + GRACE;
                }
                Err(ReadError::MotorError(m)) => {
                    // A refusal names its sender; one from a servo no longer owed a reply
                    // answers an earlier request.
                    let id = m.packet_id;
                    match ids.iter().position(|&i| i == id) {
                        Some(k) if out[k].is_none() => {
                            let code = m.error_number();
                            return Err(BusError::Protocol {
                                id,
                                axis: self.axis_of(id),
                                detail: format!(
                                    "status error {code} ({})",
                                    status_error_name(code)
                                ),
                            });
                        }
                        _ => self.stats.stale += 1,
                    }
                }
                Err(_) => damaged = true,
            }
        }
        let missing = out.iter().any(Option::is_none);
        if missing {
            self.tag = (self.tag + 1) % READ_TAGS;
        }
        Ok(match (missing, damaged) {
            (false, _) => None,
            (true, false) => Some(Shortfall::Silent),
            (true, true) => Some(Shortfall::Damaged),
        })
    }

    /// One instruction to servo `id` and its `N`-byte reply (untagged), with the retry policy.
    /// Returns the data and the reply's alert bit.
    pub(super) fn transfer<const N: usize>(
        &mut self,
        id: u8,
        instruction: u8,
        params: &[u8],
    ) -> Result<([u8; N], bool), BusError> {
        let mut p = [0u8; MAX_PARAMS];
        let p = p
            .get_mut(..params.len())
            .ok_or_else(|| BusError::Protocol {
                id,
                axis: self.axis_of(id),
                detail: format!("an instruction with {} parameters", params.len()),
            })?;
        p.copy_from_slice(params);
        self.exchange::<N>(id, instruction, p, false)
    }

    /// Reads `N` bytes at `address` of servo `id`, tagged, with the retry policy.
    pub(super) fn read<const N: usize>(
        &mut self,
        id: u8,
        address: u16,
    ) -> Result<([u8; N], bool), BusError> {
        let a = address.to_le_bytes();
        self.exchange::<N>(id, READ, &mut [a[0], a[1], N as u8, 0], true)
    }

    /// The retry loop: a timeout retried `timing.retries` times, damaged replies twice. A
    /// `tagged` read's length (its third parameter) is set for the current tag on every attempt.
    fn exchange<const N: usize>(
        &mut self,
        id: u8,
        instruction: u8,
        params: &mut [u8],
        tagged: bool,
    ) -> Result<([u8; N], bool), BusError> {
        let (mut silent, mut damaged, mut late) = (0u8, 0u8, 0u64);
        let axis = self.axis_of(id);
        loop {
            let extra = if tagged { self.tag } else { 0 };
            if tagged {
                params[2] = N as u8 + extra;
            }
            self.send(id, instruction, params)?;
            let mut got = [None];
            let shortfall = self.collect::<N>(&[id], usize::from(extra), &mut got)?;
            let silence = |tries: u8, late_us: u64| BusError::Silent {
                id,
                axis,
                tries,
                late_ms: (late_us / 1000) as u32,
            };
            let (again, error) = match shortfall {
                None => return got[0].ok_or(silence(1, 0)),
                Some(Shortfall::Silent) => {
                    silent += 1;
                    late = late.max(self.late_us);
                    (
                        silent <= self.timing.retries,
                        silence(silent + damaged, late),
                    )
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

    /// A Sync Read of `N` bytes at `address` from every joint, tagged; a reply that did not
    /// come is then read on its own (with retries). Fixed-size buffers: no allocation.
    pub(super) fn sync_read_block<const N: usize>(
        &mut self,
        address: u16,
    ) -> Result<([[u8; N]; 3], [bool; 3]), BusError> {
        let ids = self.ids();
        let a = address.to_le_bytes();
        let tag = self.tag;
        let params = [a[0], a[1], N as u8 + tag, 0, ids[0], ids[1], ids[2]];
        self.send(BROADCAST, SYNC_READ, &params)?;
        let mut got = [None::<([u8; N], bool)>; 3];
        self.collect::<N>(&ids, usize::from(tag), &mut got)?;
        let mut out = ([[0; N]; 3], [false; 3]);
        for (i, g) in got.into_iter().enumerate() {
            let (d, alert) = match g {
                Some(x) => x,
                None => {
                    self.stats.retries += 1;
                    self.read::<N>(ids[i], address)?
                }
            };
            out.0[i] = d;
            out.1[i] = alert;
        }
        Ok(out)
    }
}
