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
//! the frames are identical for every chunking of the input, and [`extract`] (the batch API) is
//! this stream fed in one piece.

use super::config::{ConfigError, FeatureConfig, FrontEnd};
use super::context::Context;
use super::decimate::{Decimator, HALF_TAPS};
use super::kernels::max_abs;
use super::mfcc::{Cepstrum, Mfcc};
use super::pitch::{Candidates, PitchAnalyzer};
use super::prosody::ProsodyBank;
use super::viterbi::{Decision, PathCosts, Viterbi};
use super::{FEATURE_DIM, HOP_SAMPLES, N_MFCC, N_STATIC, WINDOW_SAMPLES};
use std::collections::VecDeque;

/// 16-bit full scale: HTK's energies are in these units.
const INT16_SCALE: f32 = 32_768.0;
/// The silence reference (Praat: the whole file's peak) is the running peak, but never below
/// −12 dBFS, the peak of normalised speech: otherwise, before the first loud syllable, quiet
/// background sound would be judged against itself and voiced. Measured on the corpus against
/// Praat: voicing agreement 95.4 % with a −50 dBFS floor, 95.7 % with −12 dBFS.
const PEAK_FLOOR: f32 = 0.25 * INT16_SCALE;
/// Let consumed input pile up this far before compacting the buffers.
const COMPACT_AFTER: usize = 8192;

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
}

#[derive(Clone, Copy)]
struct Raw {
    index: u64,
    cep: Cepstrum,
    f0: Decision,
}

impl Raw {
    fn frame(&self, features: [f32; FEATURE_DIM]) -> Frame {
        Frame {
            index: self.index,
            mfcc: self.cep.mfcc,
            log_energy: self.cep.log_energy,
            f0_hz: self.f0.unwrap_or(0.0),
            voiced: self.f0.is_some(),
            features,
        }
    }
}

type Statics = [f32; N_STATIC];

/// Streaming feature extractor (see the module docs for the timing contract).
pub struct FeatureStream {
    cfg: FeatureConfig,
    x: Vec<f32>,
    x_start: u64,
    received: u64,
    finished: bool,
    dec: Vec<f32>,
    dec_start: u64,
    peak: f32,
    peak_upto: u64,
    next_frame: u64,
    mfcc: Mfcc,
    pitch: PitchAnalyzer,
    decimator: Decimator,
    viterbi: Viterbi,
    cands: Candidates,
    mfcc_window: [f32; WINDOW_SAMPLES],
    pitch_window: Vec<f32>,
    smoothing: Vec<f32>,
    awaiting_pitch: VecDeque<(u64, Cepstrum)>,
    raw: Context<Raw>,
    statics: Context<(Raw, Statics)>,
    deltas: Context<(Raw, Statics, Statics)>,
    prev_log_f0: Option<f32>,
    bank: ProsodyBank,
    banked: Context<(Raw, [f32; FEATURE_DIM])>,
    out: VecDeque<Frame>,
}

impl FeatureStream {
    /// A stream with the given settings.
    pub fn new(cfg: &FeatureConfig) -> Result<Self, FeatureError> {
        cfg.validate()?;
        let pitch = PitchAnalyzer::new(
            cfg.pitch_floor_hz,
            cfg.pitch_ceiling_hz,
            cfg.voicing_threshold,
            cfg.octave_cost,
        );
        let viterbi = Viterbi::new(PathCosts {
            lag: cfg.viterbi_lag_frames,
            ceiling_hz: cfg.pitch_ceiling_hz,
            silence_threshold: cfg.silence_threshold,
            voicing_threshold: cfg.voicing_threshold,
            octave_cost: cfg.octave_cost,
            octave_jump_cost: cfg.octave_jump_cost,
            voiced_unvoiced_cost: cfg.voiced_unvoiced_cost,
        });
        let s = cfg.mfcc_smoothing_half_width;
        let ahead = s.max(cfg.f0_bridge_frames);
        let theta = cfg.delta_window;
        Ok(Self {
            pitch_window: vec![0.0; pitch.span()],
            smoothing: binomial(2 * s),
            x: Vec::with_capacity(4 * COMPACT_AFTER),
            x_start: 0,
            received: 0,
            finished: false,
            dec: Vec::with_capacity(4 * COMPACT_AFTER),
            dec_start: 0,
            peak: PEAK_FLOOR,
            peak_upto: 0,
            next_frame: 0,
            mfcc: Mfcc::new(),
            pitch,
            decimator: Decimator::new(),
            viterbi,
            cands: Candidates::default(),
            mfcc_window: [0.0; WINDOW_SAMPLES],
            awaiting_pitch: VecDeque::with_capacity(cfg.viterbi_lag_frames + 2),
            raw: Context::new(s, ahead),
            statics: Context::new(theta, theta),
            deltas: Context::new(theta, theta),
            prev_log_f0: None,
            bank: ProsodyBank::new(cfg.default_f0_hz),
            banked: Context::new(0, cfg.prosody_lookahead_frames),
            out: VecDeque::new(),
            cfg: cfg.clone(),
        })
    }

    /// Frames of context a frame waits for (see [`FeatureConfig::lookahead_frames`]).
    pub fn lookahead_frames(&self) -> usize {
        self.cfg.lookahead_frames()
    }

    /// Samples that must have been pushed before frame `index` is released.
    pub fn release_after_samples(&self, index: u64) -> u64 {
        self.analysis_needs(index + self.lookahead_frames() as u64)
    }

    /// Samples frame `index`'s own analysis reads (the end of its pitch window, plus the
    /// decimation filter's reach).
    fn analysis_needs(&self, index: u64) -> u64 {
        let span = self.pitch.span() as u64;
        2 * (index * (HOP_SAMPLES as u64 / 2) + WINDOW_SAMPLES as u64 / 4 + span / 2 - 1)
            + HALF_TAPS as u64
            + 1
    }

    /// Feeds 16 kHz mono samples in [-1, 1].
    pub fn push(&mut self, samples: &[f32]) -> Result<(), FeatureError> {
        if self.finished {
            return Err(FeatureError::AfterFinish);
        }
        if let Some(i) = samples.iter().position(|s| !s.is_finite()) {
            return Err(FeatureError::NonFinite {
                index: self.received + i as u64,
                value: samples[i],
            });
        }
        self.x.extend(samples.iter().map(|s| s * INT16_SCALE));
        self.received += samples.len() as u64;
        while self.received >= self.analysis_needs(self.next_frame) {
            self.analyse_next();
        }
        self.drain_stages();
        self.compact();
        Ok(())
    }

    /// Marks the end of the input; the remaining frames become available to [`Self::pop`].
    pub fn finish(&mut self) {
        if self.finished {
            return;
        }
        self.finished = true;
        while (self.next_frame * HOP_SAMPLES as u64 + WINDOW_SAMPLES as u64) <= self.received {
            self.analyse_next();
        }
        let (viterbi, awaiting, raw) = (&mut self.viterbi, &mut self.awaiting_pitch, &mut self.raw);
        viterbi.finish(&mut |f0| {
            if let Some((index, cep)) = awaiting.pop_front() {
                raw.push(Raw { index, cep, f0 });
            }
        });
        self.raw.finish();
        self.drain_stages();
    }

    /// The next finished frame, if any.
    pub fn pop(&mut self) -> Option<Frame> {
        self.out.pop_front()
    }

    /// Input samples currently buffered (bounded, whatever the stream's length).
    pub fn buffered_samples(&self) -> usize {
        self.x.len() + self.dec.len()
    }

    fn sample(&self, i: i64) -> f32 {
        if i < 0 || i as u64 >= self.received {
            0.0
        } else {
            self.x[(i as u64 - self.x_start) as usize]
        }
    }

    /// Makes sure the decimated signal exists up to index `end` (exclusive).
    fn decimate_until(&mut self, end: u64) {
        let have = self.dec_start + self.dec.len() as u64;
        if end <= have {
            return;
        }
        // Decimated sample j reads x[2j - HALF_TAPS ..= 2j + HALF_TAPS].
        let lo = 2 * have as i64 - HALF_TAPS as i64;
        let hi = 2 * (end as i64 - 1) + HALF_TAPS as i64;
        if lo >= self.x_start as i64 && (hi as u64) < self.received {
            let a = (lo as u64 - self.x_start) as usize;
            let b = (hi as u64 - self.x_start) as usize;
            self.decimator.run(&self.x[a..=b], &mut self.dec);
        } else {
            // Near either end of the signal: read through the zero padding.
            let mut win = [0.0f32; 2 * HALF_TAPS + 1];
            for j in have..end {
                let first = 2 * j as i64 - HALF_TAPS as i64;
                for (k, w) in win.iter_mut().enumerate() {
                    *w = self.sample(first + k as i64);
                }
                self.dec.push(self.decimator.apply(&win));
            }
        }
    }

    fn analyse_next(&mut self) {
        let k = self.next_frame;
        let start = (k * HOP_SAMPLES as u64 - self.x_start) as usize;
        self.mfcc_window
            .copy_from_slice(&self.x[start..start + WINDOW_SAMPLES]);
        let cep = self.mfcc.compute(&self.mfcc_window);

        let peak_end = self.analysis_needs(k).min(self.received);
        if peak_end > self.peak_upto {
            let (a, b) = (self.peak_upto - self.x_start, peak_end - self.x_start);
            self.peak = self.peak.max(max_abs(&self.x[a as usize..b as usize]));
            self.peak_upto = peak_end;
        }

        let span = self.pitch_window.len() as i64;
        let centre = (k * HOP_SAMPLES as u64 / 2) as i64 + WINDOW_SAMPLES as i64 / 4;
        let first = centre - span / 2;
        self.decimate_until((first + span) as u64);
        // Before the signal's start the window reads zeros.
        let lead = (-first).clamp(0, span) as usize;
        self.pitch_window[..lead].fill(0.0);
        let from = (first + lead as i64) as u64 - self.dec_start;
        let n = self.pitch_window.len() - lead;
        self.pitch_window[lead..].copy_from_slice(&self.dec[from as usize..from as usize + n]);
        self.pitch
            .analyze(&self.pitch_window, self.peak, &mut self.cands);
        self.awaiting_pitch.push_back((k, cep));
        if let Some(f0) = self.viterbi.push(&self.cands)
            && let Some((index, cep)) = self.awaiting_pitch.pop_front()
        {
            self.raw.push(Raw { index, cep, f0 });
        }
        self.next_frame += 1;
    }

    fn drain_stages(&mut self) {
        if self.cfg.front_end == FrontEnd::Prosody {
            return self.drain_prosody();
        }
        while self.raw.ready() {
            let s = self.statics_now();
            self.statics.push((*self.raw.get(0), s));
            self.raw.advance();
        }
        if self.raw.drained() {
            self.statics.finish();
        }
        while self.statics.ready() {
            let (raw, s) = *self.statics.get(0);
            let d = regression(self.cfg.delta_window, |o| &self.statics.get(o).1);
            self.deltas.push((raw, s, d));
            self.statics.advance();
        }
        if self.statics.drained() {
            self.deltas.finish();
        }
        while self.deltas.ready() {
            let (raw, s, d) = *self.deltas.get(0);
            let dd = regression(self.cfg.delta_window, |o| &self.deltas.get(o).2);
            let mut features = [0.0; FEATURE_DIM];
            features[..N_STATIC].copy_from_slice(&s);
            features[N_STATIC..2 * N_STATIC].copy_from_slice(&d);
            features[2 * N_STATIC..].copy_from_slice(&dd);
            self.out.push_back(raw.frame(features));
            self.deltas.advance();
        }
    }

    /// The prosody front end: each raw frame through the bank; a frame's features are the
    /// bank's output `prosody_lookahead_frames` later (the last one repeats at the end).
    fn drain_prosody(&mut self) {
        while self.raw.ready() {
            let raw = *self.raw.get(0);
            let features = self.bank.push(raw.cep.log_energy, raw.f0);
            self.banked.push((raw, features));
            self.raw.advance();
        }
        if self.raw.drained() {
            self.banked.finish();
        }
        while self.banked.ready() {
            let raw = self.banked.get(0).0;
            let features = self
                .banked
                .get(self.cfg.prosody_lookahead_frames as isize)
                .1;
            self.out.push_back(raw.frame(features));
            self.banked.advance();
        }
    }

    /// Statics of the raw window's current frame.
    fn statics_now(&mut self) -> Statics {
        let mut s = [0.0; N_STATIC];
        let half = self.cfg.mfcc_smoothing_half_width as isize;
        for (o, w) in (-half..=half).zip(&self.smoothing) {
            for (acc, c) in s[..N_MFCC].iter_mut().zip(&self.raw.get(o).cep.mfcc) {
                *acc += w * c;
            }
        }
        s[N_MFCC] = self.raw.get(0).cep.log_energy;
        s[N_MFCC + 1] = self.log_f0_now();
        s
    }

    /// Log F0, continuous: voiced frames give ln F0; unvoiced frames move linearly towards the
    /// next voiced frame when it is within `f0_bridge_frames`, and hold otherwise.
    fn log_f0_now(&mut self) -> f32 {
        let value = if let Some(f) = self.raw.get(0).f0 {
            f.ln()
        } else {
            let target = (1..=self.cfg.f0_bridge_frames)
                .find_map(|j| self.raw.ahead(j).and_then(|r| r.f0).map(|f| (j, f.ln())));
            match (self.prev_log_f0, target) {
                (Some(p), Some((j, t))) => p + (t - p) / (j as f32 + 1.0),
                (None, Some((_, t))) => t,
                (Some(p), None) => p,
                (None, None) => self.cfg.default_f0_hz.ln(),
            }
        };
        self.prev_log_f0 = Some(value);
        value
    }

    fn compact(&mut self) {
        let keep_x = (self.next_frame * HOP_SAMPLES as u64)
            .min((2 * (self.dec_start + self.dec.len() as u64)).saturating_sub(HALF_TAPS as u64))
            .min(self.peak_upto);
        let drop = keep_x.saturating_sub(self.x_start) as usize;
        if drop >= COMPACT_AFTER {
            self.x.drain(..drop);
            self.x_start += drop as u64;
        }
        let span = self.pitch_window.len() as u64;
        let keep_dec = (self.next_frame * HOP_SAMPLES as u64 / 2 + WINDOW_SAMPLES as u64 / 4)
            .saturating_sub(span / 2);
        let drop = keep_dec.saturating_sub(self.dec_start) as usize;
        if drop >= COMPACT_AFTER {
            self.dec.drain(..drop);
            self.dec_start += drop as u64;
        }
    }
}

/// HTK regression coefficients: Σθ θ (x[t+θ] − x[t−θ]) / (2 Σθ θ²).
fn regression<'a>(window: usize, at: impl Fn(isize) -> &'a Statics) -> Statics {
    let mut d = [0.0; N_STATIC];
    let norm = 2.0 * (1..=window).map(|t| (t * t) as f32).sum::<f32>();
    for t in 1..=window as isize {
        let (ahead, behind) = (at(t), at(-t));
        for ((v, a), b) in d.iter_mut().zip(ahead).zip(behind) {
            *v += t as f32 * (a - b);
        }
    }
    for v in &mut d {
        *v /= norm;
    }
    d
}

/// Normalised binomial kernel of `order + 1` taps (a discrete Gaussian).
fn binomial(order: usize) -> Vec<f32> {
    let mut k = vec![1.0f64];
    for _ in 0..order {
        let mut next = vec![0.0; k.len() + 1];
        for (i, v) in k.iter().enumerate() {
            next[i] += v;
            next[i + 1] += v;
        }
        k = next;
    }
    let sum: f64 = k.iter().sum();
    k.iter().map(|v| (v / sum) as f32).collect()
}

/// Batch extraction: the stream fed with the whole signal. Chunks keep the stream's buffers
/// small (and in cache); by construction the frames do not depend on the chunking.
pub fn extract(samples: &[f32], cfg: &FeatureConfig) -> Result<Vec<Frame>, FeatureError> {
    let mut stream = FeatureStream::new(cfg)?;
    let mut frames = Vec::with_capacity(samples.len() / HOP_SAMPLES + 1);
    for chunk in samples.chunks(4096) {
        stream.push(chunk)?;
        frames.extend(std::iter::from_fn(|| stream.pop()));
    }
    stream.finish();
    frames.extend(std::iter::from_fn(|| stream.pop()));
    Ok(frames)
}
