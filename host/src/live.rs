//! The live pipeline: samples from a [`Source`] → 16 kHz → streaming features → the model,
//! frame by frame (the network with causal smoothing, or a trajectory-HMM system through its
//! fixed-lag decoder, [`crate::hmm::stream`]) → targets for the control loop. It runs on the
//! control thread, never in an audio callback; its buffers are allocated up front.

use crate::audio::Resampler;
use crate::audio::capture::Source;
use crate::bus::control::Targets;
use crate::features::prosody::SpeechGate;
use crate::features::{FEATURE_DIM, FeatureStream, FrontEnd};
use crate::hmm::stream::{DEFAULT_LAG_FRAMES, StreamDecoder};
use crate::model::neck::Neck;
use crate::model::{Model, Predictor, accent, advance};
use std::sync::atomic::Ordering;
use std::time::Instant;

/// Frames of the causal moving average on the paper network's output: 5 frames (20 ms of group
/// delay). Files get a centred 21-frame window; live audio has no future to look at, and every
/// frame of smoothing here is latency. A model on the prosody filter bank is smooth by
/// construction and gets none ([`smoothing_frames`]); its neck, if it has one, is causal and
/// runs here as it does on files.
pub const LIVE_SMOOTHING_FRAMES: usize = 5;

/// Frames of live output smoothing for `model`: 1 (none) on the prosody front end and for a
/// trajectory-HMM system (MLPG is smooth by construction).
pub fn smoothing_frames(model: &Predictor) -> usize {
    match (model, model.features().front_end) {
        (Predictor::Network(_), FrontEnd::Paper) => LIVE_SMOOTHING_FRAMES,
        _ => 1,
    }
}

/// The model stage, frame by frame.
// One per pipeline, never in a collection: its size costs nothing worth a box.
#[allow(clippy::large_enum_variant)]
enum Engine<'m> {
    /// The network, its causal moving average and neck, then its pitch advance.
    Network {
        model: &'m Model,
        hidden: Vec<f32>,
        history: [[f32; 3]; LIVE_SMOOTHING_FRAMES],
        filled: usize,
        width: usize,
        neck: Option<Neck>,
        advance: Advance,
    },
    /// A trajectory-HMM system's fixed-lag decoder.
    Hmm(Box<StreamDecoder<'m>>),
}

impl<'m> Engine<'m> {
    fn new(model: &'m Predictor, hmm_lag_frames: usize) -> Self {
        match model {
            Predictor::Network(m) => Self::Network {
                model: m,
                hidden: vec![0.0; m.hidden_units()],
                history: [[0.0; 3]; LIVE_SMOOTHING_FRAMES],
                filled: 0,
                width: smoothing_frames(model),
                neck: m.neck.map(|n| Neck::new(n, m.rest())),
                advance: Advance::new((m.pitch_advance_ms / advance::FRAME_MS) as usize),
            },
            Predictor::Hmm(h) => Self::Hmm(Box::new(StreamDecoder::new(&h.system, hmm_lag_frames))),
        }
    }

    /// Frame `index`'s features in; the angles of the frame decided now, if one is (for an
    /// HMM, the frame its lag before).
    fn step(&mut self, index: u64, features: &[f32; FEATURE_DIM]) -> Option<[f32; 3]> {
        match self {
            Self::Network {
                model,
                hidden,
                history,
                filled,
                width,
                neck,
                advance,
            } => {
                let y = model.predict_one(features, hidden);
                history[(index as usize) % *width] = y;
                *filled = (*filled + 1).min(*width);
                let mut sum = [0.0f32; 3];
                for h in &history[..*filled] {
                    for k in 0..3 {
                        sum[k] += h[k];
                    }
                }
                let smoothed = sum.map(|s| s / *filled as f32);
                advance.push(match neck.as_mut() {
                    Some(neck) => neck.step(smoothed, features),
                    None => smoothed,
                })
            }
            Self::Hmm(d) => d.push(features),
        }
    }

    /// Frames between a feature frame and the decision on it (0 for a network).
    fn lag_frames(&self) -> usize {
        match self {
            Self::Network { advance, .. } => advance.frames,
            Self::Hmm(d) => d.lag_frames(),
        }
    }

    /// After the input's end, the next frame still undecided (oldest first), if any.
    fn finish(&mut self) -> Option<[f32; 3]> {
        match self {
            Self::Network { advance, .. } => advance.finish(),
            Self::Hmm(d) => d.finish(),
        }
    }
}

/// A network's pitch advance on a stream ([`crate::model::advance`]): frame `i`'s decision
/// waits for frame `i + frames`, whose pitch it takes; yaw and roll are its own. At the end the
/// last frames hold the last pitch, as a file's do, so a held stream plays what the file would.
#[derive(Debug)]
struct Advance {
    frames: usize,
    /// The last `frames + 1` outputs (frame i at i % len).
    ring: Vec<[f32; 3]>,
    pushed: u64,
    /// After the input's end: the next frame to decide.
    next: Option<u64>,
}

impl Advance {
    fn new(frames: usize) -> Self {
        Self {
            frames,
            ring: vec![[0.0; 3]; frames + 1],
            pushed: 0,
            next: None,
        }
    }

    /// The next frame's output in; the frame decided now, if one is.
    fn push(&mut self, y: [f32; 3]) -> Option<[f32; 3]> {
        let len = self.ring.len() as u64;
        self.ring[(self.pushed % len) as usize] = y;
        self.pushed += 1;
        let decided = self.pushed.checked_sub(self.frames as u64 + 1)?;
        let old = self.ring[(decided % len) as usize];
        Some([y[0], old[1], old[2]])
    }

    /// After the input's end, the next frame still undecided, with the last pitch.
    fn finish(&mut self) -> Option<[f32; 3]> {
        let len = self.ring.len() as u64;
        let next = *self
            .next
            .get_or_insert(self.pushed.saturating_sub(self.frames as u64));
        if next >= self.pushed {
            return None;
        }
        self.next = Some(next + 1);
        let last = self.ring[((self.pushed - 1) % len) as usize];
        let own = self.ring[(next % len) as usize];
        Some([last[0], own[1], own[2]])
    }
}

/// Why the live pipeline could not start.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// The source's rate cannot be resampled.
    #[error(transparent)]
    Audio(#[from] crate::audio::AudioError),
    /// The model's feature configuration.
    #[error(transparent)]
    Features(#[from] crate::features::FeatureError),
    /// The model reads the voice ahead of each frame: files only.
    #[error("the model {what}, for files only: {without}")]
    FilesOnly {
        /// What the model does, in words.
        what: String,
        /// What the source takes instead.
        without: &'static str,
    },
}

/// Whether `model` can run on live audio: a model that plays its pitch ahead of the voice
/// ([`crate::model::advance`]), reads it through taps ([`crate::model::taps`]) or places beats
/// on the accents it finds ahead ([`crate::model::accent`]) cannot, and is refused rather than
/// played without them.
pub fn check_model(model: &Predictor) -> Result<(), LiveError> {
    refuse(model, false)
}

/// Whether `model` can run on a stream whose sound is held back before it plays (`nod speak
/// -`): its pitch advance can, the hold covering it ([`read_ahead_ms`]); taps and accents
/// cannot.
pub fn check_held(model: &Predictor) -> Result<(), LiveError> {
    refuse(model, true)
}

/// How far ahead of a frame `model` reads the voice beyond its features' lookahead: its pitch
/// advance, ms (0 for a trajectory-HMM system).
pub fn read_ahead_ms(model: &Predictor) -> u32 {
    match model {
        Predictor::Network(m) => m.pitch_advance_ms,
        Predictor::Hmm(_) => 0,
    }
}

fn refuse(model: &Predictor, held: bool) -> Result<(), LiveError> {
    let Predictor::Network(m) = model else {
        return Ok(());
    };
    let advance = m.pitch_advance_ms;
    let what = match (&m.pitch_taps, &m.accent) {
        (Some(t), _) => format!(
            "reads its pitch through taps at {:?} frames ({} ms ahead of the voice)",
            t.frames,
            t.lookahead_frames() * 10
        ),
        (None, Some(a)) => format!(
            "places beats on accents it finds up to {} ms ahead of the voice",
            accent::lookahead_ms(a)
        ),
        (None, None) if advance > 0 && !held => format!(
            "plays its pitch {advance} ms ahead of the voice (a stream held back that long can: \
             `nod speak -`)"
        ),
        (None, None) => return Ok(()),
    };
    let without = if held {
        "a stream takes a model trained without --pitch-taps and --accents"
    } else {
        "live audio takes a model trained without --pitch-advance-ms, --pitch-taps and \
         --accents (the bundled live model)"
    };
    Err(LiveError::FilesOnly { what, without })
}

/// What the live pipeline did, for the summary and the latency figures.
#[derive(Debug, Clone, Default)]
pub struct LiveStats {
    /// Frames predicted.
    pub frames: u64,
    /// Wall time per processed 10 ms hop (resampling, features, network), seconds; the first
    /// 10 minutes (preallocated, never grown on the control loop).
    pub hop_s: Vec<f64>,
    /// Each frame's prediction: (frame index, smoothed angles); the first 10 minutes.
    pub predictions: Vec<(u64, [f32; 3])>,
    /// Frames the model has decided (behind [`LiveStats::frames`] by an HMM decoder's lag).
    pub decided: u64,
    /// The speech flag that went out with each kept prediction.
    pub speech: Vec<bool>,
}

/// Targets from live audio.
pub struct LiveTargets<'m> {
    source: Source,
    engine: Engine<'m>,
    flushed: bool,
    resampler: Option<Resampler>,
    features: FeatureStream,
    raw: Vec<f32>,
    resampled: Vec<f32>,
    latest: [f32; 3],
    speech: bool,
    /// Speech activity of the frames not yet decided (frame i at i % len), so the target's
    /// speech flag belongs to the same frame as its angles.
    speech_ring: Vec<bool>,
    gate: SpeechGate,
    end_s: f64,
    keep_predictions: bool,
    taken: u64,
    /// How far past the loop's time a paced source is read, seconds.
    read_ahead_s: f64,
    /// What happened.
    pub stats: LiveStats,
}

impl<'m> LiveTargets<'m> {
    /// The pipeline over `source` with `model`; `keep_predictions` records every frame's
    /// output (for tests and `--targets-out`). An HMM decides each frame
    /// [`DEFAULT_LAG_FRAMES`] after it.
    pub fn new(
        source: Source,
        model: &'m Predictor,
        keep_predictions: bool,
    ) -> Result<Self, LiveError> {
        Self::with_lag(source, model, keep_predictions, DEFAULT_LAG_FRAMES)
    }

    /// The pipeline over a stream whose sound is held back before it plays ([`check_held`]):
    /// a network with a pitch advance decides each frame once the advance's frame has come, so
    /// the stream must be read that much further ahead ([`LiveTargets::read_ahead`]).
    pub fn held(
        source: Source,
        model: &'m Predictor,
        keep_predictions: bool,
    ) -> Result<Self, LiveError> {
        check_held(model)?;
        Self::unchecked(source, model, keep_predictions, DEFAULT_LAG_FRAMES)
    }

    /// As [`LiveTargets::new`], an HMM deciding each frame `hmm_lag_frames` after it (a
    /// network ignores it: it decides every frame as it arrives).
    pub fn with_lag(
        source: Source,
        model: &'m Predictor,
        keep_predictions: bool,
        hmm_lag_frames: usize,
    ) -> Result<Self, LiveError> {
        check_model(model)?;
        Self::unchecked(source, model, keep_predictions, hmm_lag_frames)
    }

    fn unchecked(
        source: Source,
        model: &'m Predictor,
        keep_predictions: bool,
        hmm_lag_frames: usize,
    ) -> Result<Self, LiveError> {
        let engine = Engine::new(model, hmm_lag_frames);
        let resampler = if source.rate == crate::audio::MODEL_RATE_HZ {
            None
        } else {
            Some(Resampler::new(source.rate)?)
        };
        let chunk = source.rate as usize; // one second per drain at most
        Ok(Self {
            resampler,
            features: FeatureStream::new(model.features())?,
            raw: Vec::with_capacity(chunk),
            resampled: Vec::with_capacity(2 * chunk),
            speech_ring: vec![false; engine.lag_frames() + 1],
            engine,
            flushed: false,
            latest: [0.0; 3],
            speech: false,
            gate: SpeechGate::default(),
            end_s: f64::INFINITY,
            keep_predictions,
            taken: 0,
            read_ahead_s: 0.0,
            stats: LiveStats {
                hop_s: Vec::with_capacity(600 * 100),
                predictions: Vec::with_capacity(if keep_predictions { 600 * 100 } else { 0 }),
                speech: Vec::with_capacity(if keep_predictions { 600 * 100 } else { 0 }),
                ..LiveStats::default()
            },
            source,
        })
    }

    /// Reads a paced source `s` seconds past the loop's time: a stream whose sound is held
    /// back before it plays has that much of the voice to come, and the model's frame for the
    /// sound being heard needs its features' lookahead of it.
    pub fn read_ahead(&mut self, s: f64) {
        self.read_ahead_s = s.max(0.0);
    }

    /// Frames between a feature frame and the model's decision on it: the HMM decoder's lag,
    /// 0 for a network.
    pub fn lag_frames(&self) -> usize {
        self.engine.lag_frames()
    }

    /// Samples dropped because the pipeline fell behind.
    pub fn dropped(&self) -> u64 {
        self.source.dropped.load(Ordering::Relaxed)
    }

    /// Errors the input reported, and whether it went away (then the targets ended with it).
    pub fn input_errors(&self) -> (u64, bool) {
        (
            self.source.errors.load(Ordering::Relaxed),
            self.source.lost.load(Ordering::Acquire),
        )
    }

    /// Takes what arrived and runs it through; returns how many frames came out.
    fn pump(&mut self, t_s: f64) -> usize {
        let started = Instant::now();
        self.raw.clear();
        let mut n = self.source.samples.slots().min(self.raw.capacity());
        if self.source.paced {
            let due = ((t_s + self.read_ahead_s).max(0.0) * f64::from(self.source.rate)) as u64;
            n = n.min(due.saturating_sub(self.taken) as usize);
        }
        self.taken += n as u64;
        if let Ok(chunk) = self.source.samples.read_chunk(n) {
            let (a, b) = chunk.as_slices();
            self.raw.extend_from_slice(a);
            self.raw.extend_from_slice(b);
            chunk.commit_all();
        }
        let ended = self.source.ended.load(Ordering::Acquire) && self.source.samples.is_empty();
        let input: &[f32] = match self.resampler.as_mut() {
            Some(r) => {
                self.resampled.clear();
                let ok = r.push(&self.raw, &mut self.resampled).is_ok();
                if ended && ok {
                    let _ = r.finish(&mut self.resampled);
                }
                &self.resampled
            }
            None => &self.raw,
        };
        if !input.is_empty() && self.features.push(input).is_err() {
            self.end_s = self.end_s.min(t_s);
        }
        if ended && self.end_s.is_infinite() {
            self.features.finish();
            self.end_s = t_s;
        }
        let mut frames = 0;
        while let Some(f) = self.features.pop() {
            frames += 1;
            let ring = self.speech_ring.len();
            self.speech_ring[f.index as usize % ring] = self.gate.push(f.log_energy).0;
            if let Some(y) = self.engine.step(f.index, &f.features) {
                self.emit(y);
            }
        }
        if self.end_s.is_finite() && !self.flushed {
            self.flushed = true;
            while let Some(y) = self.engine.finish() {
                self.emit(y);
            }
        }
        self.stats.frames += frames as u64;
        if frames > 0 {
            let per_hop = started.elapsed().as_secs_f64() / frames as f64;
            if self.stats.hop_s.len() < self.stats.hop_s.capacity() {
                self.stats.hop_s.push(per_hop);
            }
        }
        frames
    }
}

impl LiveTargets<'_> {
    /// The next frame's decided angles become the target, with that frame's speech activity
    /// (frames are decided in order, so the count so far is its index).
    fn emit(&mut self, y: [f32; 3]) {
        let index = self.stats.decided;
        self.latest = y;
        self.speech = self.speech_ring[index as usize % self.speech_ring.len()];
        if self.keep_predictions && self.stats.predictions.len() < self.stats.predictions.capacity()
        {
            self.stats.predictions.push((index, y));
            self.stats.speech.push(self.speech);
        }
        self.stats.decided += 1;
    }
}

impl Targets for LiveTargets<'_> {
    fn at(&mut self, t_s: f64) -> ([f32; 3], bool) {
        self.pump(t_s);
        (self.latest, self.speech)
    }

    fn end_s(&self) -> f64 {
        self.end_s
    }
}
