//! Audio input: WAV files streamed as 16 kHz mono `f32` in [-1, 1], the rate the features use.
//!
//! Every format `hound` reads (8/16/24/32-bit integer, 32-bit float, any rate, any channel count)
//! is accepted. Channels are averaged to mono, then resampled with `rubato`'s FFT resampler. The
//! file is read in bounded chunks, so a file of any length is processed in constant memory.

pub mod capture;
pub mod clock;
mod feed;
pub mod incoming;
pub mod playback;
mod resample;
mod stamp;
pub mod stream;
mod wav;

pub use resample::Resampler;
pub use wav::{MAX_FLOAT_SAMPLE, RATE_RANGE_HZ, WavInfo, WavReader};

use std::path::{Path, PathBuf};

/// An audio device's human-readable name (what `--audio-device` matches).
fn device_name(d: &cpal::Device) -> String {
    use cpal::traits::DeviceTrait;
    d.description()
        .map(|x| x.name().to_string())
        .unwrap_or_else(|_| "unnamed device".into())
}

/// The sample rate every later stage works at.
pub const MODEL_RATE_HZ: u32 = 16_000;

/// Frames read from the file per chunk (bounded memory for any file length).
const CHUNK_FRAMES: usize = 8192;

/// What went wrong reading audio. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum AudioError {
    /// The file could not be opened or read from the operating system's side.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error (part of the message, not a separate cause).
        error: std::io::Error,
    },
    /// The file is empty (zero bytes).
    #[error("{path}: the file is empty")]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// The bytes are not a WAV file hound understands.
    #[error("{path}: not a valid WAV file: {detail}")]
    NotWav {
        /// The file.
        path: PathBuf,
        /// hound's description of the problem.
        detail: &'static str,
    },
    /// The header declares no channels.
    #[error("{path}: the WAV header declares zero channels")]
    ZeroChannels {
        /// The file.
        path: PathBuf,
    },
    /// The header declares a sample rate of zero.
    #[error("{path}: the WAV header declares a sample rate of 0 Hz")]
    ZeroSampleRate {
        /// The file.
        path: PathBuf,
    },
    /// A sample rate outside [`wav::RATE_RANGE_HZ`].
    #[error("{path}: the sample rate is {rate_hz} Hz; nod reads 8000..=384000 Hz")]
    Rate {
        /// The file.
        path: PathBuf,
        /// What the header declares.
        rate_hz: u32,
    },
    /// A sample encoding nod does not read (e.g. ADPCM, 64-bit float).
    #[error("{path}: unsupported sample format ({detail}); use 8/16/24/32-bit PCM or 32-bit float")]
    Unsupported {
        /// The file.
        path: PathBuf,
        /// What the header declares.
        detail: String,
    },
    /// The data ends before the length the header declares.
    #[error(
        "{path}: truncated: the header declares {declared_frames} frames but the data ends after {read_frames}"
    )]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Frames the header declares.
        declared_frames: u64,
        /// Frames actually present.
        read_frames: u64,
    },
    /// A float sample is NaN, infinite, or beyond ±[`wav::MAX_FLOAT_SAMPLE`].
    #[error(
        "{path}: frame {frame}, channel {channel} holds {value}, not a finite sample within ±1000 (full scale is ±1)"
    )]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// Frame index (0-based).
        frame: u64,
        /// Channel index (0-based).
        channel: u16,
        /// The offending value.
        value: f32,
    },
    /// The resampler could not be built for this rate.
    #[error("resampling {from_hz} Hz to {MODEL_RATE_HZ} Hz: {detail}")]
    Resampler {
        /// Input rate.
        from_hz: u32,
        /// rubato's message.
        detail: String,
    },
}

/// Mono samples at `rate_hz` as the 16 kHz the features take, through the resampler a WAV file
/// of those samples goes through (it works in fixed blocks, so the result is the same however
/// the input was cut): the same features as the file would give.
pub fn to_model_rate(mono: &[f32], rate_hz: u32) -> Result<Vec<f32>, AudioError> {
    let mut resampler = Resampler::new(rate_hz)?;
    let mut out =
        Vec::with_capacity(mono.len() * MODEL_RATE_HZ as usize / rate_hz.max(1) as usize + 1);
    resampler.push(mono, &mut out)?;
    resampler.finish(&mut out)?;
    Ok(out)
}

/// A WAV file delivered as 16 kHz mono chunks.
pub struct SpeechFile {
    reader: WavReader,
    resampler: Resampler,
    mono: Vec<f32>,
    done: bool,
}

impl SpeechFile {
    /// Opens and validates the header of `path`.
    pub fn open(path: &Path) -> Result<Self, AudioError> {
        let reader = WavReader::open(path)?;
        let resampler = Resampler::new(reader.info().sample_rate_hz)?;
        Ok(Self {
            reader,
            resampler,
            mono: Vec::with_capacity(CHUNK_FRAMES),
            done: false,
        })
    }

    /// The file's header.
    pub fn info(&self) -> &WavInfo {
        self.reader.info()
    }

    /// The path the file was opened from.
    pub fn path(&self) -> &Path {
        self.reader.path()
    }

    /// Replaces `out` with the next chunk of 16 kHz samples. Returns `false` once the file is
    /// exhausted (and `out` is then empty). The total length is the input length times
    /// 16000 / rate, rounded to the nearest sample.
    pub fn next_chunk(&mut self, out: &mut Vec<f32>) -> Result<bool, AudioError> {
        out.clear();
        while out.is_empty() && !self.done {
            self.mono.clear();
            let n = self.reader.read_mono(CHUNK_FRAMES, &mut self.mono)?;
            if n == 0 {
                self.done = true;
                self.resampler.finish(out)?;
            } else {
                self.resampler.push(&self.mono, out)?;
            }
        }
        Ok(!out.is_empty())
    }

    /// Reads the whole file into memory (for clips; use [`SpeechFile::next_chunk`] for streams).
    pub fn read_all(path: &Path) -> Result<Vec<f32>, AudioError> {
        let mut file = Self::open(path)?;
        let mut all = Vec::new();
        let mut chunk = Vec::new();
        while file.next_chunk(&mut chunk)? {
            all.extend_from_slice(&chunk);
        }
        Ok(all)
    }
}
