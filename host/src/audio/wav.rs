//! WAV decoding with hound: any integer or float PCM layout to mono `f32` in [-1, 1].

use super::AudioError;
use std::fs::File;
use std::io::BufReader;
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

/// Streams a WAV file's frames, mixed to mono.
pub struct WavReader {
    path: PathBuf,
    inner: hound::WavReader<BufReader<File>>,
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
        Ok(Self {
            path: owned(),
            inner,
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
        if self.info.is_float {
            let mut samples = self.inner.samples::<f32>();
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
            let mut samples = self.inner.samples::<i32>();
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
