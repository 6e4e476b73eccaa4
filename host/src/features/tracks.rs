//! The two analyses every frame needs, each on its own copy of the signal: the cepstrum of the
//! 25 ms window, and the pitch decision (decimation, running peak, Boersma's candidates, the
//! fixed-lag Viterbi path). They share nothing but sample positions, so they can run in one
//! thread ([`super::FeatureStream`]) or two ([`super::ParallelStream`]) with identical results.

use super::config::FeatureConfig;
use super::decimate::{Decimator, HALF_TAPS};
use super::kernels::max_abs;
use super::mfcc::{Cepstrum, Mfcc};
use super::pitch::{Candidates, PitchAnalyzer};
use super::viterbi::{Decision, PathCosts, Viterbi};
use super::{HOP_SAMPLES, WINDOW_SAMPLES};

/// 16-bit full scale: HTK's energies are in these units.
pub const INT16_SCALE: f32 = 32_768.0;
/// The silence reference (Praat: the whole file's peak) is the running peak, but never below
/// −12 dBFS, the peak of normalised speech: otherwise, before the first loud syllable, quiet
/// background sound would be judged against itself and voiced. Measured on the corpus against
/// Praat: voicing agreement 95.4 % with a −50 dBFS floor, 95.7 % with −12 dBFS.
const PEAK_FLOOR: f32 = 0.25 * INT16_SCALE;
/// Let consumed input pile up this far before compacting the buffers.
const COMPACT_AFTER: usize = 8192;

/// Frames whose whole 25 ms window lies within `received` samples (HTK's count).
fn whole_windows(received: u64) -> u64 {
    if received < WINDOW_SAMPLES as u64 {
        0
    } else {
        (received - WINDOW_SAMPLES as u64) / HOP_SAMPLES as u64 + 1
    }
}

/// Cepstra of every whole window, in frame order, as soon as the window is in.
pub struct CepstrumTrack {
    x: Vec<f32>,
    x_start: u64,
    next_frame: u64,
    mfcc: Mfcc,
    window: [f32; WINDOW_SAMPLES],
}

impl CepstrumTrack {
    /// An empty track.
    pub fn new() -> Self {
        Self {
            x: Vec::with_capacity(4 * COMPACT_AFTER),
            x_start: 0,
            next_frame: 0,
            mfcc: Mfcc::new(),
            window: [0.0; WINDOW_SAMPLES],
        }
    }

    /// Feeds samples (already in 16-bit units) and hands over each frame they complete.
    pub fn push(&mut self, scaled: &[f32], out: &mut impl FnMut(u64, Cepstrum)) {
        self.x.extend_from_slice(scaled);
        let received = self.x_start + self.x.len() as u64;
        while self.next_frame < whole_windows(received) {
            let start = (self.next_frame * HOP_SAMPLES as u64 - self.x_start) as usize;
            self.window
                .copy_from_slice(&self.x[start..start + WINDOW_SAMPLES]);
            out(self.next_frame, self.mfcc.compute(&self.window));
            self.next_frame += 1;
        }
        let drop = (self.next_frame * HOP_SAMPLES as u64 - self.x_start) as usize;
        if drop >= COMPACT_AFTER {
            self.x.drain(..drop);
            self.x_start += drop as u64;
        }
    }

    /// Samples held.
    pub fn buffered_samples(&self) -> usize {
        self.x.len()
    }
}

/// Pitch decisions in frame order, each `viterbi_lag_frames` after its frame was analysed.
pub struct PitchTrack {
    x: Vec<f32>,
    x_start: u64,
    dec: Vec<f32>,
    dec_start: u64,
    peak: f32,
    peak_upto: u64,
    next_frame: u64,
    pitch: PitchAnalyzer,
    decimator: Decimator,
    viterbi: Viterbi,
    cands: Candidates,
    window: Vec<f32>,
}

impl PitchTrack {
    /// An empty track with `cfg`'s pitch settings (`cfg` already validated).
    pub fn new(cfg: &FeatureConfig) -> Self {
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
        Self {
            window: vec![0.0; pitch.span()],
            x: Vec::with_capacity(4 * COMPACT_AFTER),
            x_start: 0,
            dec: Vec::with_capacity(4 * COMPACT_AFTER),
            dec_start: 0,
            peak: PEAK_FLOOR,
            peak_upto: 0,
            next_frame: 0,
            pitch,
            decimator: Decimator::new(),
            viterbi,
            cands: Candidates::default(),
        }
    }

    /// Samples frame `index`'s analysis reads (the end of its pitch window, plus the
    /// decimation filter's reach).
    pub fn analysis_needs(&self, index: u64) -> u64 {
        let span = self.pitch.span() as u64;
        2 * (index * (HOP_SAMPLES as u64 / 2) + WINDOW_SAMPLES as u64 / 4 + span / 2 - 1)
            + HALF_TAPS as u64
            + 1
    }

    /// Feeds samples (already in 16-bit units) and hands over the decisions they complete.
    pub fn push(&mut self, scaled: &[f32], out: &mut impl FnMut(Decision)) {
        self.x.extend_from_slice(scaled);
        while self.received() >= self.analysis_needs(self.next_frame) {
            self.analyse_next(out);
        }
        self.compact();
    }

    /// The end of the signal: analyses the remaining whole windows and flushes the path.
    pub fn finish(&mut self, out: &mut impl FnMut(Decision)) {
        while self.next_frame < whole_windows(self.received()) {
            self.analyse_next(out);
        }
        self.viterbi.finish(out);
    }

    /// Samples held (input and decimated).
    pub fn buffered_samples(&self) -> usize {
        self.x.len() + self.dec.len()
    }

    /// Samples pushed so far.
    fn received(&self) -> u64 {
        self.x_start + self.x.len() as u64
    }

    fn sample(&self, i: i64) -> f32 {
        if i < 0 || i as u64 >= self.received() {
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
        if lo >= self.x_start as i64 && (hi as u64) < self.received() {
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

    fn analyse_next(&mut self, out: &mut impl FnMut(Decision)) {
        let k = self.next_frame;
        let peak_end = self.analysis_needs(k).min(self.received());
        if peak_end > self.peak_upto {
            let (a, b) = (self.peak_upto - self.x_start, peak_end - self.x_start);
            self.peak = self.peak.max(max_abs(&self.x[a as usize..b as usize]));
            self.peak_upto = peak_end;
        }
        let span = self.window.len() as i64;
        let centre = (k * HOP_SAMPLES as u64 / 2) as i64 + WINDOW_SAMPLES as i64 / 4;
        let first = centre - span / 2;
        self.decimate_until((first + span) as u64);
        // Before the signal's start the window reads zeros.
        let lead = (-first).clamp(0, span) as usize;
        self.window[..lead].fill(0.0);
        let from = (first + lead as i64) as u64 - self.dec_start;
        let n = self.window.len() - lead;
        self.window[lead..].copy_from_slice(&self.dec[from as usize..from as usize + n]);
        self.pitch.analyze(&self.window, self.peak, &mut self.cands);
        if let Some(f0) = self.viterbi.push(&self.cands) {
            out(f0);
        }
        self.next_frame += 1;
    }

    fn compact(&mut self) {
        let keep_x = (2 * (self.dec_start + self.dec.len() as u64))
            .saturating_sub(HALF_TAPS as u64)
            .min(self.peak_upto);
        let drop = keep_x.saturating_sub(self.x_start) as usize;
        if drop >= COMPACT_AFTER {
            self.x.drain(..drop);
            self.x_start += drop as u64;
        }
        let span = self.window.len() as u64;
        let keep_dec = (self.next_frame * HOP_SAMPLES as u64 / 2 + WINDOW_SAMPLES as u64 / 4)
            .saturating_sub(span / 2);
        let drop = keep_dec.saturating_sub(self.dec_start) as usize;
        if drop >= COMPACT_AFTER {
            self.dec.drain(..drop);
            self.dec_start += drop as u64;
        }
    }
}
