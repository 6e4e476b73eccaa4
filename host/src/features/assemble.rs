//! From per-frame analyses to model features: each frame's cepstrum paired with its pitch
//! decision, then smoothing, log-F0 bridging and HTK deltas (or the prosody bank), each stage
//! waiting for exactly the context it reads.

use super::config::{FeatureConfig, FrontEnd};
use super::context::Context;
use super::mfcc::Cepstrum;
use super::prosody::{BLEND_STATICS, ProsodyBank};
use super::stream::Frame;
use super::viterbi::Decision;
use super::{FEATURE_DIM, N_MFCC, N_STATIC};
use std::collections::VecDeque;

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

/// The stages after analysis, fed cepstra and pitch decisions (both in frame order, decisions
/// never ahead of cepstra).
pub struct Assembly {
    cfg: FeatureConfig,
    smoothing: Vec<f32>,
    awaiting_pitch: VecDeque<(u64, Cepstrum)>,
    raw: Context<Raw>,
    statics: Context<(Raw, Statics)>,
    deltas: Context<(Raw, Statics, Statics)>,
    prev_log_f0: Option<f32>,
    bank: ProsodyBank,
    /// Each frame's bank output and (blend front end) its statics.
    banked: Context<(Raw, [f32; FEATURE_DIM], Statics)>,
    out: VecDeque<Frame>,
}

impl Assembly {
    /// Empty stages for `cfg` (already validated).
    pub fn new(cfg: &FeatureConfig) -> Self {
        let s = cfg.mfcc_smoothing_half_width;
        let ahead = s.max(cfg.f0_bridge_frames);
        let theta = cfg.delta_window;
        Self {
            smoothing: binomial(2 * s),
            awaiting_pitch: VecDeque::with_capacity(cfg.viterbi_lag_frames + 2),
            raw: Context::new(s, ahead),
            statics: Context::new(theta, theta),
            deltas: Context::new(theta, theta),
            prev_log_f0: None,
            bank: ProsodyBank::new(cfg.default_f0_hz),
            banked: Context::new(0, cfg.prosody_lookahead_frames),
            out: VecDeque::new(),
            cfg: cfg.clone(),
        }
    }

    /// Frame `index`'s cepstrum.
    pub fn cepstrum(&mut self, index: u64, cep: Cepstrum) {
        self.awaiting_pitch.push_back((index, cep));
    }

    /// The next frame's pitch decision.
    pub fn pitch(&mut self, f0: Decision) {
        let (index, cep) = self
            .awaiting_pitch
            .pop_front()
            .expect("a frame's cepstrum comes before its pitch decision");
        self.raw.push(Raw { index, cep, f0 });
    }

    /// Every decision has come: the last frames repeat as context.
    pub fn finish(&mut self) {
        self.raw.finish();
    }

    /// The next finished frame, if any.
    pub fn pop(&mut self) -> Option<Frame> {
        self.out.pop_front()
    }

    /// Runs every stage as far as its context allows.
    pub fn drain(&mut self) {
        if self.cfg.front_end.has_bank() {
            return self.drain_bank();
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

    /// The prosody and blend front ends: each raw frame through the bank; a frame's features
    /// are the bank's output `prosody_lookahead_frames` later (the last one repeats at the
    /// end), the blend's statics the frame's own.
    fn drain_bank(&mut self) {
        let blend = self.cfg.front_end == FrontEnd::Blend;
        while self.raw.ready() {
            let raw = *self.raw.get(0);
            let features = self.bank.push(raw.cep.log_energy, raw.f0);
            // The raw context looks neither back nor ahead here (no smoothing, no bridging).
            let statics = if blend {
                self.statics_now()
            } else {
                [0.0; N_STATIC]
            };
            self.banked.push((raw, features, statics));
            self.raw.advance();
        }
        if self.raw.drained() {
            self.banked.finish();
        }
        while self.banked.ready() {
            let (raw, _, statics) = *self.banked.get(0);
            let mut features = self
                .banked
                .get(self.cfg.prosody_lookahead_frames as isize)
                .1;
            if blend {
                features[..BLEND_STATICS].copy_from_slice(&statics);
            }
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
