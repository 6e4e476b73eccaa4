//! The streaming front end: push 16 kHz samples in any chunk sizes, pull finished frames.
//!
//! Frame `k` is the 25 ms window starting at sample `160k`; its time is the window's centre,
//! `(160k + 200) / 16000` s. A frame exists when its whole window is inside the signal (HTK's
//! convention: `⌊(N − 400) / 160⌋ + 1` frames). The pitch window (three periods of the pitch
//! floor) is centred on the same time and reads zeros past either end.
//!
//! Frame `k` is released once [`FeatureStream::release_after_samples`]`(k)` samples have been
//! pushed: its own windows plus [`FeatureConfig::lookahead_frames`] frames of context (Viterbi
//! lag, log-F0 bridging, smoothing, deltas). Every stage decides from sample positions only, so
//! the frames are identical for every chunking of the input, and [`extract`] (the batch API,
//! through [`super::ParallelStream`]'s two threads) gives the same frames for the whole signal.

use super::assemble::Assembly;
use super::config::{ConfigError, FeatureConfig};
use super::tracks::{CepstrumTrack, INT16_SCALE, PitchTrack};
use super::{FEATURE_DIM, HOP_SAMPLES, N_MFCC, WINDOW_SAMPLES};

/// One analysed frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// Frame number, from 0.
    pub index: u64,
    /// c1..c12 before smoothing (HTK MFCC).
    pub mfcc: [f32; N_MFCC],
    /// ln of the raw frame energy.
    pub log_energy: f32,
    /// F0 in Hz, 0 where unvoiced.
    pub f0_hz: f32,
    /// The tracker's voicing decision.
    pub voiced: bool,
    /// The 42 model features: 14 statics (smoothed c1..c12, log energy, log F0 bridged through
    /// unvoiced frames), their deltas, their delta-deltas — or, on the prosody front end, the
    /// prosody filter bank's 42 outputs ([`super::prosody`]).
    pub features: [f32; FEATURE_DIM],
}

impl Frame {
    /// Time of the window centre, seconds.
    pub fn time_s(&self) -> f64 {
        frame_time_s(self.index)
    }
}

/// Time of frame `index`'s window centre, seconds.
pub fn frame_time_s(index: u64) -> f64 {
    (index as f64 * HOP_SAMPLES as f64 + WINDOW_SAMPLES as f64 / 2.0) / 16_000.0
}

/// What can go wrong feeding the stream.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FeatureError {
    /// A sample is NaN or infinite.
    #[error("sample {index} is {value}, not a finite number")]
    NonFinite {
        /// Sample index in the stream (0-based, 16 kHz).
        index: u64,
        /// The value.
        value: f32,
    },
    /// `push` after `finish`.
    #[error("samples pushed after the stream was finished")]
    AfterFinish,
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The pitch worker of a [`super::ParallelStream`] could not start or stopped.
    #[error("the pitch analysis thread failed: {0}")]
    Worker(String),
}

/// Streaming feature extractor (see the module docs for the timing contract).
pub struct FeatureStream {
    received: u64,
    finished: bool,
    scaled: Vec<f32>,
    cepstra: CepstrumTrack,
    pitch: PitchTrack,
    assembly: Assembly,
    lookahead_frames: usize,
}

impl FeatureStream {
    /// A stream with the given settings.
    pub fn new(cfg: &FeatureConfig) -> Result<Self, FeatureError> {
        cfg.validate()?;
        Ok(Self {
            received: 0,
            finished: false,
            scaled: Vec::with_capacity(4096),
            cepstra: CepstrumTrack::new(),
            pitch: PitchTrack::new(cfg),
            assembly: Assembly::new(cfg),
            lookahead_frames: cfg.lookahead_frames(),
        })
    }

    /// Frames of context a frame waits for (see [`FeatureConfig::lookahead_frames`]).
    pub fn lookahead_frames(&self) -> usize {
        self.lookahead_frames
    }

    /// Samples that must have been pushed before frame `index` is released.
    pub fn release_after_samples(&self, index: u64) -> u64 {
        self.pitch
            .analysis_needs(index + self.lookahead_frames() as u64)
    }

    /// Feeds 16 kHz mono samples in [-1, 1].
    pub fn push(&mut self, samples: &[f32]) -> Result<(), FeatureError> {
        scale_into(samples, self.received, self.finished, &mut self.scaled)?;
        self.received += samples.len() as u64;
        let assembly = &mut self.assembly;
        // Cepstra first: a frame's pitch decision never comes before its cepstrum.
        self.cepstra
            .push(&self.scaled, &mut |k, cep| assembly.cepstrum(k, cep));
        self.pitch.push(&self.scaled, &mut |f0| assembly.pitch(f0));
        assembly.drain();
        Ok(())
    }

    /// Marks the end of the input; the remaining frames become available to [`Self::pop`].
    pub fn finish(&mut self) {
        if self.finished {
            return;
        }
        self.finished = true;
        let assembly = &mut self.assembly;
        self.pitch.finish(&mut |f0| assembly.pitch(f0));
        assembly.finish();
        assembly.drain();
    }

    /// The next finished frame, if any.
    pub fn pop(&mut self) -> Option<Frame> {
        self.assembly.pop()
    }

    /// Input samples currently buffered (bounded, whatever the stream's length).
    pub fn buffered_samples(&self) -> usize {
        self.cepstra.buffered_samples() + self.pitch.buffered_samples()
    }
}

/// Checks `samples` (the stream's `received` so far) and writes them into `out` in 16-bit units.
pub(super) fn scale_into(
    samples: &[f32],
    received: u64,
    finished: bool,
    out: &mut Vec<f32>,
) -> Result<(), FeatureError> {
    if finished {
        return Err(FeatureError::AfterFinish);
    }
    if let Some(i) = samples.iter().position(|s| !s.is_finite()) {
        return Err(FeatureError::NonFinite {
            index: received + i as u64,
            value: samples[i],
        });
    }
    out.clear();
    out.extend(samples.iter().map(|s| s * INT16_SCALE));
    Ok(())
}

/// Batch extraction: [`super::ParallelStream`] fed with the whole signal. Chunks keep the
/// buffers small (and in cache); by construction the frames do not depend on the chunking, nor
/// on the threads.
pub fn extract(samples: &[f32], cfg: &FeatureConfig) -> Result<Vec<Frame>, FeatureError> {
    let mut stream = super::ParallelStream::new(cfg)?;
    let mut frames = Vec::with_capacity(samples.len() / HOP_SAMPLES + 1);
    for chunk in samples.chunks(4096) {
        stream.push(chunk)?;
        frames.extend(std::iter::from_fn(|| stream.pop()));
    }
    stream.finish()?;
    frames.extend(std::iter::from_fn(|| stream.pop()));
    Ok(frames)
}
