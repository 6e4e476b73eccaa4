//! WAV decoding with hound: any integer or float PCM layout to mono `f32` in [-1, 1].

use super::AudioError;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

/// Sample rates nod reads, Hz: from telephone speech (8 kHz) to studio rates (384 kHz). Below
/// 8 kHz a recording holds too little of speech's spectrum for the features to mean anything.
pub const RATE_RANGE_HZ: std::ops::RangeInclusive<u32> = 8_000..=384_000;

/// The largest float sample magnitude accepted: 1000 × full scale (+60 dB). Float WAVs may go
/// past ±1 (unnormalised mixes), but a value this far out is a damaged file, and far larger
/// ones (1e38) would overflow the energy sums to infinity.
pub const MAX_FLOAT_SAMPLE: f32 = 1000.0;

/// What a WAV header declares.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WavInfo {
    /// Sample rate in Hz.
    pub sample_rate_hz: u32,
    /// Channel count (≥ 1).
    pub channels: u16,
    /// Bits per sample.
    pub bits_per_sample: u16,
    /// `true` for IEEE float samples.
    pub is_float: bool,
    /// Frames (samples per channel) the header declares.
    pub frames: u64,
}

impl WavInfo {
    /// Declared duration in seconds.
    pub fn duration_s(&self) -> f64 {
        self.frames as f64 / f64::from(self.sample_rate_hz)
    }
}

/// Where the samples come from.
enum Samples {
    /// Through hound, sample by sample: every layout.
    Hound(hound::WavReader<BufReader<File>>),
    /// 16-bit integer PCM in 2-byte containers (nearly every speech file), read as bytes in
    /// blocks from where hound's header parsing left the file: a quarter of `nod features`'
    /// time went to hound's per-sample reads.
    Pcm16 {
        data: BufReader<File>,
        bytes: Vec<u8>,
    },
}

/// Streams a WAV file's frames, mixed to mono.
pub struct WavReader {
    path: PathBuf,
    samples: Samples,
    info: WavInfo,
    /// Full scale of the integer format, so samples land in [-1, 1].
    int_scale: f32,
    frames_read: u64,
}

impl WavReader {
    /// Opens `path` and validates its header.
    pub fn open(path: &Path) -> Result<Self, AudioError> {
        let owned = || path.to_path_buf();
        let meta = std::fs::metadata(path).map_err(|error| AudioError::Io {
            path: owned(),
            error,
        })?;
        if meta.len() == 0 {
            return Err(AudioError::Empty { path: owned() });
        }
        let inner = hound::WavReader::open(path).map_err(|e| match e {
            hound::Error::IoError(error) if is_short_read(&error) => AudioError::NotWav {
                path: owned(),
                detail: "the file ends inside the header",
            },
            hound::Error::IoError(error) => AudioError::Io {
                path: owned(),
                error,
            },
            hound::Error::FormatError("file contains zero channels") => {
                AudioError::ZeroChannels { path: owned() }
            }
            // hound reads IEEE float only at 32 bits; other widths are valid WAVs nod cannot read.
            hound::Error::FormatError("bits per sample is not 32") => AudioError::Unsupported {
                path: owned(),
                detail: "float samples wider or narrower than 32 bits".to_string(),
            },
            hound::Error::FormatError(detail) => AudioError::NotWav {
                path: owned(),
                detail,
            },
            other => AudioError::Unsupported {
                path: owned(),
                detail: other.to_string(),
            },
        })?;
        let spec = inner.spec();
        let is_float = spec.sample_format == hound::SampleFormat::Float;
        if spec.channels == 0 {
            return Err(AudioError::ZeroChannels { path: owned() });
        }
        if spec.sample_rate == 0 {
            return Err(AudioError::ZeroSampleRate { path: owned() });
        }
        if !RATE_RANGE_HZ.contains(&spec.sample_rate) {
            return Err(AudioError::Rate {
                path: owned(),
                rate_hz: spec.sample_rate,
            });
        }
        let supported = if is_float {
            spec.bits_per_sample == 32
        } else {
            matches!(spec.bits_per_sample, 8 | 16 | 24 | 32)
        };
        if !supported {
            return Err(AudioError::Unsupported {
                path: owned(),
                detail: format!(
                    "{}-bit {}",
                    spec.bits_per_sample,
                    if is_float { "float" } else { "integer" }
                ),
            });
        }
        let info = WavInfo {
            sample_rate_hz: spec.sample_rate,
            channels: spec.channels,
            bits_per_sample: spec.bits_per_sample,
            is_float,
            frames: u64::from(inner.duration()),
        };
        let int_scale = (1u64 << (spec.bits_per_sample - 1)) as f32;
        let pcm16 = !is_float
            && spec.bits_per_sample == 16
            && block_align(path).is_some_and(|b| b == 2 * spec.channels);
        let samples = if pcm16 {
            Samples::Pcm16 {
                data: inner.into_inner(),
                bytes: Vec::new(),
            }
        } else {
            Samples::Hound(inner)
        };
        Ok(Self {
            path: owned(),
            samples,
            info,
            int_scale,
            frames_read: 0,
        })
    }

    /// The header.
    pub fn info(&self) -> &WavInfo {
        &self.info
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Appends up to `max_frames` mono frames to `out`; returns how many (0 at the end).
    pub fn read_mono(
        &mut self,
        max_frames: usize,
        out: &mut Vec<f32>,
    ) -> Result<usize, AudioError> {
        let remaining = self.info.frames - self.frames_read;
        let frames = (max_frames as u64).min(remaining) as usize;
        let channels = usize::from(self.info.channels);
        let inv_channels = 1.0 / f32::from(self.info.channels);
        let start_len = out.len();
        let inner = match &mut self.samples {
            Samples::Hound(inner) => inner,
            Samples::Pcm16 { data, bytes } => {
                let wanted = frames * channels * 2;
                bytes.resize(wanted, 0);
                let got = read_full(data, bytes).map_err(|error| AudioError::Io {
                    path: self.path.clone(),
                    error,
                })?;
                let frame_bytes = channels * 2;
                let scale = inv_channels / self.int_scale;
                out.extend(
                    bytes[..got - got % frame_bytes]
                        .chunks_exact(frame_bytes)
                        .map(|f| {
                            let sum: i32 = f
                                .chunks_exact(2)
                                .map(|b| i32::from(i16::from_le_bytes([b[0], b[1]])))
                                .sum();
                            sum as f32 * scale
                        }),
                );
                let read = (got / frame_bytes) as u64;
                if got < wanted {
                    return Err(AudioError::Truncated {
                        path: self.path.clone(),
                        declared_frames: self.info.frames,
                        read_frames: self.frames_read + read,
                    });
                }
                self.frames_read += read;
                return Ok(out.len() - start_len);
            }
        };
        if self.info.is_float {
            let mut samples = inner.samples::<f32>();
            for f in 0..frames {
                let mut sum = 0.0f32;
                for ch in 0..channels {
                    let v = next_sample(
                        samples.next(),
                        &self.path,
                        &self.info,
                        self.frames_read + f as u64,
                    )?;
                    if !v.is_finite() || v.abs() > MAX_FLOAT_SAMPLE {
                        return Err(AudioError::NonFinite {
                            path: self.path.clone(),
                            frame: self.frames_read + f as u64,
                            channel: ch as u16,
                            value: v,
                        });
                    }
                    sum += v;
                }
                out.push(sum * inv_channels);
            }
        } else {
            let scale = inv_channels / self.int_scale;
            let mut samples = inner.samples::<i32>();
            for f in 0..frames {
                let mut sum = 0i64;
                for _ in 0..channels {
                    let v = next_sample(
                        samples.next(),
                        &self.path,
                        &self.info,
                        self.frames_read + f as u64,
                    )?;
                    sum += i64::from(v);
                }
                out.push(sum as f32 * scale);
            }
        }
        self.frames_read += frames as u64;
        Ok(out.len() - start_len)
    }
}

/// Reads until `buf` is full or the file ends; returns how many bytes were read.
fn read_full(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut got = 0;
    while got < buf.len() {
        match r.read(&mut buf[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(got)
}

/// The fmt chunk's block alignment (bytes per frame), read from the file's chunk list: hound
/// keeps the container size to itself, and 16 valid bits may sit in a wider container.
fn block_align(path: &Path) -> Option<u16> {
    let mut f = BufReader::new(File::open(path).ok()?);
    let mut riff = [0u8; 12];
    f.read_exact(&mut riff).ok()?;
    if &riff[..4] != b"RIFF" || &riff[8..] != b"WAVE" {
        return None;
    }
    // The fmt chunk comes before the data; a few other chunks may precede it.
    for _ in 0..64 {
        let mut head = [0u8; 8];
        f.read_exact(&mut head).ok()?;
        let len = u32::from_le_bytes([head[4], head[5], head[6], head[7]]);
        if &head[..4] == b"fmt " {
            let mut fmt = [0u8; 14];
            f.read_exact(&mut fmt).ok()?;
            return Some(u16::from_le_bytes([fmt[12], fmt[13]]));
        }
        // Chunks are padded to an even length.
        std::io::copy(
            &mut (&mut f).take(u64::from(len) + u64::from(len % 2)),
            &mut std::io::sink(),
        )
        .ok()?;
    }
    None
}

/// Unwraps one sample from hound's iterator, turning a short read into a `Truncated` error.
fn next_sample<T>(
    sample: Option<Result<T, hound::Error>>,
    path: &Path,
    info: &WavInfo,
    frame: u64,
) -> Result<T, AudioError> {
    match sample {
        Some(Ok(v)) => Ok(v),
        Some(Err(hound::Error::IoError(error))) if !is_short_read(&error) => Err(AudioError::Io {
            path: path.to_path_buf(),
            error,
        }),
        _ => Err(AudioError::Truncated {
            path: path.to_path_buf(),
            declared_frames: info.frames,
            read_frames: frame,
        }),
    }
}

/// hound reports data ending early as `Other("Failed to read enough bytes.")`, std as
/// `UnexpectedEof`.
fn is_short_read(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::UnexpectedEof | std::io::ErrorKind::Other
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A WAV of `frames` frames of a two-channel ramp, 16-bit; and its mono mix.
    fn write(path: &Path, frames: i32) -> Vec<f32> {
        let spec = hound::WavSpec {
            channels: 2,
            sample_rate: 16_000,
            bits_per_sample: 16,
            sample_format: hound::SampleFormat::Int,
        };
        let mut w = hound::WavWriter::create(path, spec).expect("writer");
        let mut mono = Vec::new();
        for i in 0..frames {
            let (l, r) = ((i * 37 % 65_536 - 32_768) as i16, (-i * 11 % 30_000) as i16);
            w.write_sample(l).expect("l");
            w.write_sample(r).expect("r");
            mono.push((f32::from(l) + f32::from(r)) * 0.5 / 32_768.0);
        }
        w.finalize().expect("finalize");
        mono
    }

    fn read_all(path: &Path, chunk: usize) -> (Result<(), AudioError>, Vec<f32>) {
        let mut r = WavReader::open(path).expect("open");
        let mut out = Vec::new();
        loop {
            match r.read_mono(chunk, &mut out) {
                Ok(0) => return (Ok(()), out),
                Ok(_) => {}
                Err(e) => return (Err(e), out),
            }
        }
    }

    #[test]
    fn sixteen_bit_files_read_in_blocks_as_hound_reads_them() {
        let dir = tempfile::tempdir().expect("dir");
        let path = dir.path().join("plain.wav");
        let want = write(&path, 5_000);
        // hound's own samples, mixed the same way.
        let hound: Vec<i16> = hound::WavReader::open(&path)
            .expect("hound")
            .samples::<i16>()
            .map(|s| s.expect("sample"))
            .collect();
        let mixed: Vec<f32> = hound
            .chunks_exact(2)
            .map(|f| (i32::from(f[0]) + i32::from(f[1])) as f32 * (0.5 / 32_768.0))
            .collect();
        assert_eq!(mixed, want);
        let fast = WavReader::open(&path).expect("open");
        assert!(matches!(fast.samples, Samples::Pcm16 { .. }));
        for chunk in [1, 999, 4096, 10_000] {
            let (done, got) = read_all(&path, chunk);
            assert!(done.is_ok(), "{done:?}");
            assert_eq!(got, want, "{chunk}");
        }
    }

    #[test]
    fn the_frame_size_is_read_past_other_chunks() {
        let dir = tempfile::tempdir().expect("dir");
        let path = dir.path().join("junk.wav");
        let mut b = b"RIFF\0\0\0\0WAVE".to_vec();
        // An odd-length chunk (padded) before fmt.
        b.extend_from_slice(b"JUNK\x03\0\0\0abc\0");
        b.extend_from_slice(b"fmt \x10\0\0\0");
        for v in [1u16, 2] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b.extend_from_slice(&16_000u32.to_le_bytes());
        b.extend_from_slice(&(16_000u32 * 8).to_le_bytes());
        b.extend_from_slice(&8u16.to_le_bytes());
        b.extend_from_slice(&16u16.to_le_bytes());
        std::fs::write(&path, &b).expect("write");
        assert_eq!(block_align(&path), Some(8));
        std::fs::write(&path, b"RIFX").expect("write");
        assert_eq!(block_align(&path), None);
    }

    #[test]
    fn a_cut_sixteen_bit_file_is_truncated_at_the_last_whole_frame() {
        let dir = tempfile::tempdir().expect("dir");
        let path = dir.path().join("cut.wav");
        let want = write(&path, 1_000);
        let len = std::fs::metadata(&path).expect("len").len();
        // Half a frame and 10 frames short.
        let f = std::fs::OpenOptions::new()
            .write(true)
            .open(&path)
            .expect("open");
        f.set_len(len - 42).expect("cut");
        let (e, got) = read_all(&path, 256);
        match e {
            Err(AudioError::Truncated {
                declared_frames: 1_000,
                read_frames: 989,
                ..
            }) => {}
            other => panic!("{other:?}"),
        }
        assert_eq!(got, want[..989]);
    }
}
