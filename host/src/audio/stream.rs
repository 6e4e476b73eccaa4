//! Speech as it is synthesised: a WAV stream whose header cannot know the length (TTS tools
//! writing to a pipe put 0, 0xFFFFFFFF or espeak-ng's 0x7FFFF000 there) or raw PCM, decoded
//! to mono `f32` chunk by chunk as the bytes arrive.
//!
//! hound reads files, not pipes: it trusts the declared length, which a stream does not have.
//! The header parsing here is the few chunks a stream needs (RIFF, fmt, data, others skipped).

use super::RATE_RANGE_HZ;
use std::io::Read;

/// How the samples are stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    /// Unsigned 8-bit (WAV's only 8-bit layout).
    U8,
    /// Signed 16-bit little-endian.
    S16le,
    /// Signed 24-bit little-endian, in 3 bytes.
    S24le,
    /// Signed 32-bit little-endian.
    S32le,
    /// IEEE float, 32-bit little-endian.
    F32le,
}

impl Encoding {
    /// Bytes per sample.
    pub fn bytes(self) -> usize {
        match self {
            Self::U8 => 1,
            Self::S16le => 2,
            Self::S24le => 3,
            Self::S32le | Self::F32le => 4,
        }
    }

    /// One sample from its bytes, full scale ±1.
    fn decode(self, b: &[u8]) -> f32 {
        match self {
            Self::U8 => (f32::from(b[0]) - 128.0) / 128.0,
            Self::S16le => f32::from(i16::from_le_bytes([b[0], b[1]])) / 32768.0,
            Self::S24le => (i32::from_le_bytes([0, b[0], b[1], b[2]]) >> 8) as f32 / 8_388_608.0,
            Self::S32le => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f32 / 2_147_483_648.0,
            Self::F32le => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
        }
    }
}

/// What a stream carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StreamSpec {
    /// Sample rate, Hz.
    pub rate_hz: u32,
    /// Interleaved channels, mixed to mono.
    pub channels: u16,
    /// The samples' layout.
    pub encoding: Encoding,
    /// Bytes of sound the header declares, when it is a real length (None: until the stream
    /// ends, the placeholder a TTS writing to a pipe puts there).
    pub data_bytes: Option<u64>,
}

/// What was wrong with a stream.
#[derive(Debug, thiserror::Error)]
pub enum StreamError {
    /// Reading failed.
    #[error("reading the speech stream: {0}")]
    Io(#[from] std::io::Error),
    /// It ended before its header did.
    #[error("the speech stream ended inside its WAV header (after {0} bytes)")]
    EndedInHeader(u64),
    /// Not a WAV stream, or a damaged header.
    #[error("not a WAV stream: {0}")]
    NotWav(String),
    /// A layout nod does not read.
    #[error("the WAV stream's samples are {0}; nod reads 8/16/24/32-bit PCM and 32-bit float")]
    Unsupported(String),
    /// A rate outside [`RATE_RANGE_HZ`], or no channels.
    #[error(
        "the stream declares {rate_hz} Hz and {channels} channels; nod reads 8000..=384000 Hz, 1 or more channels"
    )]
    Layout {
        /// Declared rate.
        rate_hz: u32,
        /// Declared channels.
        channels: u16,
    },
    /// A float sample that is not a sound.
    #[error("sample {index} of the stream holds {value}, not a finite sample within ±1000")]
    NonFinite {
        /// Which sample (interleaved, from the start of the data).
        index: u64,
        /// Its value.
        value: f32,
    },
}

/// Declared lengths a stream writes when it cannot know (0, RIFF's maximum, espeak-ng's
/// 0x7FFFF000 and anything near 2 GiB): read until the stream ends.
fn placeholder(len: u32) -> bool {
    len == 0 || len >= 0x7FFF_0000
}

/// Reads exactly `buf.len()` bytes; `EndedInHeader` if the stream ends first.
fn header_bytes(r: &mut impl Read, buf: &mut [u8], read: &mut u64) -> Result<(), StreamError> {
    let mut got = 0;
    while got < buf.len() {
        match r.read(&mut buf[got..]) {
            Ok(0) => return Err(StreamError::EndedInHeader(*read + got as u64)),
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e.into()),
        }
    }
    *read += got as u64;
    Ok(())
}

/// Reads a WAV stream's header up to its `data` chunk's first byte.
pub fn read_wav_header(r: &mut impl Read) -> Result<StreamSpec, StreamError> {
    let mut read = 0u64;
    let mut riff = [0u8; 12];
    header_bytes(r, &mut riff, &mut read)?;
    if &riff[0..4] != b"RIFF" || &riff[8..12] != b"WAVE" {
        return Err(StreamError::NotWav(format!(
            "it starts with {:?}, not RIFF…WAVE (raw PCM needs --format s16le or f32le and --rate)",
            String::from_utf8_lossy(&riff[0..4])
        )));
    }
    let mut fmt: Option<(u16, u16, u32, u16)> = None;
    loop {
        let mut head = [0u8; 8];
        header_bytes(r, &mut head, &mut read)?;
        let len = u32::from_le_bytes([head[4], head[5], head[6], head[7]]);
        match &head[0..4] {
            b"fmt " => {
                if !(16..=1024).contains(&len) {
                    return Err(StreamError::NotWav(format!("a fmt chunk of {len} bytes")));
                }
                let mut body = vec![0u8; len as usize + (len as usize & 1)];
                header_bytes(r, &mut body, &mut read)?;
                let u16_at = |i: usize| u16::from_le_bytes([body[i], body[i + 1]]);
                let mut tag = u16_at(0);
                // WAVE_FORMAT_EXTENSIBLE: the real format is the sub-format GUID's first word.
                if tag == 0xFFFE && len >= 40 {
                    tag = u16_at(24);
                }
                let rate = u32::from_le_bytes([body[4], body[5], body[6], body[7]]);
                fmt = Some((tag, u16_at(2), rate, u16_at(14)));
            }
            b"data" => {
                let Some((tag, channels, rate_hz, bits)) = fmt else {
                    return Err(StreamError::NotWav(
                        "its data comes before its fmt chunk".into(),
                    ));
                };
                let encoding = match (tag, bits) {
                    (1, 8) => Encoding::U8,
                    (1, 16) => Encoding::S16le,
                    (1, 24) => Encoding::S24le,
                    (1, 32) => Encoding::S32le,
                    (3, 32) => Encoding::F32le,
                    (1, b) => return Err(StreamError::Unsupported(format!("{b}-bit integers"))),
                    (3, b) => return Err(StreamError::Unsupported(format!("{b}-bit floats"))),
                    (t, _) => {
                        return Err(StreamError::Unsupported(format!("format tag {t:#06x}")));
                    }
                };
                let spec = StreamSpec {
                    rate_hz,
                    channels,
                    encoding,
                    data_bytes: (!placeholder(len)).then_some(u64::from(len)),
                };
                check_layout(&spec)?;
                return Ok(spec);
            }
            _ => {
                // LIST, fact, …: skipped. A header of more than a megabyte is not speech.
                if read + u64::from(len) > 1 << 20 {
                    return Err(StreamError::NotWav(format!(
                        "no data chunk in its first megabyte (a {:?} chunk of {len} bytes)",
                        String::from_utf8_lossy(&head[0..4])
                    )));
                }
                let mut skip = vec![0u8; len as usize + (len as usize & 1)];
                header_bytes(r, &mut skip, &mut read)?;
            }
        }
    }
}

/// Refuses a rate or channel count nod does not read.
pub fn check_layout(spec: &StreamSpec) -> Result<(), StreamError> {
    if spec.channels == 0 || !RATE_RANGE_HZ.contains(&spec.rate_hz) {
        return Err(StreamError::Layout {
            rate_hz: spec.rate_hz,
            channels: spec.channels,
        });
    }
    Ok(())
}

/// Bytes to mono samples, whatever the bytes' cut: a frame split between two reads is kept
/// until its other part comes.
#[derive(Debug)]
pub struct Decoder {
    spec: StreamSpec,
    carry: Vec<u8>,
    samples: u64,
    /// Bytes of data left when the header declared a real length.
    left: Option<u64>,
}

impl Decoder {
    /// A decoder for `spec`'s samples.
    pub fn new(spec: StreamSpec) -> Self {
        Self {
            carry: Vec::with_capacity(spec.encoding.bytes() * usize::from(spec.channels)),
            spec,
            samples: 0,
            left: spec.data_bytes,
        }
    }

    /// Whether the declared data has all come (always false for a stream of unknown length).
    pub fn complete(&self) -> bool {
        self.left == Some(0)
    }

    /// Appends the mono frames in `bytes` (and in what an earlier call left) to `out`. Bytes
    /// past a declared length are ignored (chunks after the data).
    pub fn push(&mut self, mut bytes: &[u8], out: &mut Vec<f32>) -> Result<(), StreamError> {
        if let Some(left) = &mut self.left {
            let take = (*left).min(bytes.len() as u64) as usize;
            bytes = &bytes[..take];
            *left -= take as u64;
        }
        let frame = self.spec.encoding.bytes() * usize::from(self.spec.channels);
        if !self.carry.is_empty() {
            let need = (frame - self.carry.len()).min(bytes.len());
            self.carry.extend_from_slice(&bytes[..need]);
            bytes = &bytes[need..];
            if self.carry.len() < frame {
                return Ok(());
            }
            decode_frames(self.spec, &mut self.samples, &self.carry, out)?;
            self.carry.clear();
        }
        let whole = bytes.len() - bytes.len() % frame;
        decode_frames(self.spec, &mut self.samples, &bytes[..whole], out)?;
        self.carry.extend_from_slice(&bytes[whole..]);
        Ok(())
    }
}

/// Whole frames of `bytes` to mono; `samples` counts the samples decoded so far (to name a bad
/// one).
fn decode_frames(
    spec: StreamSpec,
    samples: &mut u64,
    bytes: &[u8],
    out: &mut Vec<f32>,
) -> Result<(), StreamError> {
    let width = spec.encoding.bytes();
    let channels = usize::from(spec.channels);
    let scale = 1.0 / channels as f32;
    for f in bytes.chunks_exact(width * channels) {
        let mut sum = 0.0f32;
        for s in f.chunks_exact(width) {
            let v = spec.encoding.decode(s);
            if !v.is_finite() || v.abs() > super::MAX_FLOAT_SAMPLE {
                return Err(StreamError::NonFinite {
                    index: *samples,
                    value: v,
                });
            }
            *samples += 1;
            sum += v;
        }
        out.push(sum * scale);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A WAV header as a TTS writes it to a pipe: the sizes are placeholders.
    fn header(rate: u32, channels: u16, tag: u16, bits: u16, data_len: u32) -> Vec<u8> {
        let mut h = b"RIFF".to_vec();
        h.extend(0x7FFF_F024u32.to_le_bytes());
        h.extend(b"WAVEfmt ");
        h.extend(16u32.to_le_bytes());
        h.extend(tag.to_le_bytes());
        h.extend(channels.to_le_bytes());
        h.extend(rate.to_le_bytes());
        h.extend((rate * u32::from(channels) * u32::from(bits / 8)).to_le_bytes());
        h.extend((channels * bits / 8).to_le_bytes());
        h.extend(bits.to_le_bytes());
        h.extend(b"LIST");
        h.extend(4u32.to_le_bytes());
        h.extend(b"INFO");
        h.extend(b"data");
        h.extend(data_len.to_le_bytes());
        h
    }

    #[test]
    fn a_pipe_header_has_no_length_and_a_file_header_has_one() {
        for placeholder in [0, 0x7FFF_F000, 0xFFFF_FFFF] {
            let h = header(22_050, 1, 1, 16, placeholder);
            let spec = read_wav_header(&mut h.as_slice()).expect("header");
            assert_eq!(spec.rate_hz, 22_050);
            assert_eq!(spec.encoding, Encoding::S16le);
            assert_eq!(spec.data_bytes, None, "{placeholder:#x}");
        }
        let h = header(16_000, 2, 3, 32, 8000);
        let spec = read_wav_header(&mut h.as_slice()).expect("header");
        assert_eq!(
            (spec.channels, spec.encoding, spec.data_bytes),
            (2, Encoding::F32le, Some(8000))
        );
    }

    #[test]
    fn bad_headers_say_what_is_wrong() {
        let h = header(22_050, 1, 1, 16, 0);
        let e = read_wav_header(&mut &h[..30]).expect_err("refused");
        assert!(matches!(e, StreamError::EndedInHeader(30)), "{e}");
        let e = read_wav_header(&mut &b"\x01\x02\x03\x04 raw pcm bytes"[..]).expect_err("refused");
        assert!(e.to_string().contains("--format s16le"), "{e}");
        let e = read_wav_header(&mut header(22_050, 1, 2, 4, 0).as_slice()).expect_err("refused");
        assert!(e.to_string().contains("format tag 0x0002"), "{e}");
        let e = read_wav_header(&mut header(4_000, 1, 1, 16, 0).as_slice()).expect_err("refused");
        assert!(e.to_string().contains("4000 Hz"), "{e}");
        let e = read_wav_header(&mut header(16_000, 0, 1, 16, 0).as_slice()).expect_err("refused");
        assert!(matches!(e, StreamError::Layout { channels: 0, .. }), "{e}");
    }

    #[test]
    fn frames_cut_anywhere_decode_as_a_whole() {
        let spec = StreamSpec {
            rate_hz: 16_000,
            channels: 2,
            encoding: Encoding::S16le,
            data_bytes: None,
        };
        let bytes: Vec<u8> = (0..400i16).flat_map(|i| (i * 50).to_le_bytes()).collect();
        let mut whole = Vec::new();
        Decoder::new(spec).push(&bytes, &mut whole).expect("decode");
        assert_eq!(whole.len(), 200);
        assert_eq!(whole[1], (100.0 + 150.0) / 2.0 / 32768.0);
        for cut in [1, 3, 7, 64] {
            let mut d = Decoder::new(spec);
            let mut parts = Vec::new();
            for c in bytes.chunks(cut) {
                d.push(c, &mut parts).expect("decode");
            }
            assert_eq!(parts, whole, "cut every {cut} bytes");
        }
    }

    #[test]
    fn a_declared_length_ends_the_data_and_bad_floats_are_refused() {
        let spec = StreamSpec {
            rate_hz: 16_000,
            channels: 1,
            encoding: Encoding::F32le,
            data_bytes: Some(8),
        };
        let mut d = Decoder::new(spec);
        let mut out = Vec::new();
        let bytes: Vec<u8> = [0.5f32, -0.25, 0.75]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        d.push(&bytes, &mut out).expect("decode");
        assert_eq!(out, [0.5, -0.25], "a chunk after the data is not sound");
        assert!(d.complete());
        let mut d = Decoder::new(StreamSpec {
            data_bytes: None,
            ..spec
        });
        let e = d
            .push(&f32::NAN.to_le_bytes(), &mut out)
            .expect_err("refused");
        assert!(matches!(e, StreamError::NonFinite { index: 0, .. }), "{e}");
        for (enc, b, want) in [
            (Encoding::U8, vec![0u8], -1.0),
            (Encoding::S24le, vec![0, 0, 0x80], -1.0),
            (Encoding::S32le, vec![0, 0, 0, 0x40], 0.5),
        ] {
            let mut d = Decoder::new(StreamSpec {
                encoding: enc,
                data_bytes: None,
                ..spec
            });
            let mut out = Vec::new();
            d.push(&b, &mut out).expect("decode");
            assert_eq!(out, [want], "{enc:?}");
        }
    }
}
