//! Dynamixel Protocol 2.0 packets: CRC-16, byte stuffing, encoding, and a streaming parser that
//! never panics and finds the next valid packet after any garbage.
//!
//! Packet: `FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAMS… | CRC_L CRC_H`, where `LEN` counts
//! INST, the (stuffed) parameters and the CRC, and the CRC (polynomial 0x8005, initial value 0,
//! as the e-manual's `update_crc`) covers everything before it. Inside INST..PARAMS every
//! `FF FF FD` is followed by an extra `FD` (byte stuffing) so the header cannot appear there.
//! A status packet is a packet with INST = 0x55 whose first parameter is the error byte.

/// Header bytes.
pub const HEADER: [u8; 4] = [0xFF, 0xFF, 0xFD, 0x00];
/// The broadcast ID.
pub const BROADCAST_ID: u8 = 0xFE;
/// Largest parameter block this parser accepts (after unstuffing).
pub const MAX_PARAMS: usize = 1024;

/// Instruction codes.
pub mod instruction {
    /// Ping.
    pub const PING: u8 = 0x01;
    /// Read.
    pub const READ: u8 = 0x02;
    /// Write.
    pub const WRITE: u8 = 0x03;
    /// Registered write.
    pub const REG_WRITE: u8 = 0x04;
    /// Action (execute registered writes).
    pub const ACTION: u8 = 0x05;
    /// Factory reset.
    pub const FACTORY_RESET: u8 = 0x06;
    /// Reboot.
    pub const REBOOT: u8 = 0x08;
    /// Clear (the multi-turn position count, or errors).
    pub const CLEAR: u8 = 0x10;
    /// Status (a reply).
    pub const STATUS: u8 = 0x55;
    /// Sync read.
    pub const SYNC_READ: u8 = 0x82;
    /// Sync write.
    pub const SYNC_WRITE: u8 = 0x83;
    /// Fast sync read.
    pub const FAST_SYNC_READ: u8 = 0x8A;
    /// Bulk read.
    pub const BULK_READ: u8 = 0x92;
    /// Bulk write.
    pub const BULK_WRITE: u8 = 0x93;
    /// Fast bulk read.
    pub const FAST_BULK_READ: u8 = 0x9A;
}

/// Dynamixel's CRC: CRC-16/UMTS (polynomial 0x8005, initial 0, not reflected, no final xor).
const CRC: crc::Crc<u16> = crc::Crc::<u16>::new(&crc::CRC_16_UMTS);

/// CRC-16 (polynomial 0x8005, MSB first) continuing from `crc` over `bytes`.
pub fn crc16(crc: u16, bytes: &[u8]) -> u16 {
    // Not reflected and no final xor: the register is the CRC, so continuing from a
    // previous value is starting the digest with it.
    let mut digest = CRC.digest_with_initial(crc);
    digest.update(bytes);
    digest.finalize()
}

/// Encoding failed: the output buffer is too small or the ID is not addressable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EncodeError {
    /// `out` holds fewer bytes than the packet needs.
    BufferTooSmall,
    /// IDs 0xFD and 0xFF cannot be addressed.
    InvalidId,
}

/// Writes a packet (`instruction` then `params`, stuffed) into `out`; returns its length.
pub fn encode(
    out: &mut [u8],
    id: u8,
    instruction: u8,
    params: &[u8],
) -> Result<usize, EncodeError> {
    if id == 0xFD || id == 0xFF {
        return Err(EncodeError::InvalidId);
    }
    let mut n = 0usize;
    for b in HEADER {
        put(out, &mut n, b)?;
    }
    put(out, &mut n, id)?;
    put(out, &mut n, 0)?;
    put(out, &mut n, 0)?;
    // Body: instruction + params, with an FD inserted after every FF FF FD.
    let mut run = 0u8; // how many of FF FF FD have just been written
    for &b in core::iter::once(&instruction).chain(params) {
        put(out, &mut n, b)?;
        run = match (run, b) {
            (0 | 1, 0xFF) => run + 1,
            (2, 0xFF) => 2,
            (2, 0xFD) => {
                put(out, &mut n, 0xFD)?;
                0
            }
            _ => 0,
        };
    }
    let len = (n - 7 + 2) as u16;
    out[5..7].copy_from_slice(&len.to_le_bytes());
    let crc = crc16(0, &out[..n]);
    put(out, &mut n, (crc & 0xFF) as u8)?;
    put(out, &mut n, (crc >> 8) as u8)?;
    Ok(n)
}

fn put(out: &mut [u8], n: &mut usize, b: u8) -> Result<(), EncodeError> {
    *out.get_mut(*n).ok_or(EncodeError::BufferTooSmall)? = b;
    *n += 1;
    Ok(())
}

/// A status (reply) packet into `out`: `error` then `params`.
pub fn encode_status(
    out: &mut [u8],
    id: u8,
    error: u8,
    params: &[u8],
    scratch: &mut [u8],
) -> Result<usize, EncodeError> {
    let body = scratch
        .get_mut(..params.len() + 1)
        .ok_or(EncodeError::BufferTooSmall)?;
    body[0] = error;
    body[1..].copy_from_slice(params);
    encode(out, id, instruction::STATUS, body)
}

/// A packet the parser has framed and checked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame {
    /// Sender (status) or addressee (instruction).
    pub id: u8,
    /// Instruction byte (0x55 for a status).
    pub instruction: u8,
    /// Unstuffed parameter bytes now in [`Parser::params`].
    pub params_len: usize,
}

/// Something wrong with the bytes (the parser has already resynchronised).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParseError {
    /// The CRC does not match.
    Crc {
        /// CRC in the packet.
        received: u16,
        /// CRC of the bytes.
        computed: u16,
    },
    /// `LEN` is below 3 or the parameters would exceed [`MAX_PARAMS`].
    Length(u16),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    Header(usize),
    Id,
    Len(usize),
    Body,
}

/// Raw bytes of the longest packet the parser takes: every parameter byte stuffed, plus the
/// header, ID, length, instruction and CRC.
const MAX_RAW: usize = MAX_PARAMS * 2 + 16;

/// Streaming parser: feed bytes one at a time; fixed buffers (`heapless`), no allocation.
#[derive(Debug, Clone)]
pub struct Parser {
    state: State,
    id: u8,
    len: u16,
    /// Raw bytes from the header on (for the CRC).
    raw: heapless::Vec<u8, MAX_RAW>,
    params: heapless::Vec<u8, MAX_PARAMS>,
}

impl Default for Parser {
    fn default() -> Self {
        Self::new()
    }
}

impl Parser {
    /// A parser waiting for a header.
    pub fn new() -> Self {
        Self {
            state: State::Header(0),
            id: 0,
            len: 0,
            raw: heapless::Vec::new(),
            params: heapless::Vec::new(),
        }
    }

    /// The last frame's unstuffed parameters.
    pub fn params(&self, frame: &Frame) -> &[u8] {
        &self.params[..frame.params_len.min(self.params.len())]
    }

    fn restart(&mut self) {
        self.state = State::Header(0);
        self.raw.clear();
    }

    /// Takes one byte; returns a frame when one is complete and valid.
    pub fn feed(&mut self, b: u8) -> Result<Option<Frame>, ParseError> {
        match self.state {
            State::Header(k) => {
                if b == HEADER[k] {
                    self.raw.truncate(k);
                    self.push_raw(b);
                    self.state = if k == 3 {
                        State::Id
                    } else {
                        State::Header(k + 1)
                    };
                } else {
                    // A mismatch may itself start a header (FF FF FF FD 00…).
                    self.state = match (k, b) {
                        (2, 0xFF) => State::Header(2),
                        (_, 0xFF) => State::Header(1),
                        _ => State::Header(0),
                    };
                    // The header bytes matched so far are all FF: keep as many as now count.
                    let kept = match self.state {
                        State::Header(m) => m,
                        _ => 0,
                    };
                    self.raw.clear();
                    for _ in 0..kept {
                        self.push_raw(0xFF);
                    }
                }
                Ok(None)
            }
            State::Id => {
                self.id = b;
                self.push_raw(b);
                self.state = State::Len(0);
                Ok(None)
            }
            State::Len(0) => {
                self.len = u16::from(b);
                self.push_raw(b);
                self.state = State::Len(1);
                Ok(None)
            }
            State::Len(_) => {
                self.len |= u16::from(b) << 8;
                self.push_raw(b);
                if self.len < 3 || usize::from(self.len) > MAX_RAW - 7 {
                    let len = self.len;
                    self.restart();
                    return Err(ParseError::Length(len));
                }
                self.state = State::Body;
                Ok(None)
            }
            State::Body => {
                self.push_raw(b);
                if self.raw.len() < 7 + usize::from(self.len) {
                    return Ok(None);
                }
                let end = self.raw.len();
                let received = u16::from_le_bytes([self.raw[end - 2], self.raw[end - 1]]);
                let computed = crc16(0, &self.raw[..end - 2]);
                let result = if received != computed {
                    Err(ParseError::Crc { received, computed })
                } else {
                    self.unstuff(end - 2)
                };
                self.restart();
                result
            }
        }
    }

    fn push_raw(&mut self, b: u8) {
        // The length check above keeps every packet within MAX_RAW; a full buffer drops
        // the byte (the CRC then fails) rather than overrun.
        let _ = self.raw.push(b);
    }

    /// Removes stuffing from raw[7..end] into instruction + params.
    fn unstuff(&mut self, end: usize) -> Result<Option<Frame>, ParseError> {
        let body = &self.raw[7..end];
        let Some((&instruction, rest)) = body.split_first() else {
            return Err(ParseError::Length(self.len));
        };
        self.params.clear();
        let mut run = if instruction == 0xFF { 1u8 } else { 0 };
        for &b in rest {
            if run == 3 && b == 0xFD {
                run = 0;
                continue; // the stuffed byte
            }
            if self.params.push(b).is_err() {
                return Err(ParseError::Length(self.len));
            }
            run = match (run, b) {
                (0 | 1, 0xFF) => run + 1,
                (2, 0xFF) => 2,
                (2, 0xFD) => 3,
                _ => 0,
            };
        }
        Ok(Some(Frame {
            id: self.id,
            instruction,
            params_len: self.params.len(),
        }))
    }
}

#[cfg(test)]
mod tests;
