//! Trajectory-HMM prediction for live audio: a fixed-lag Viterbi decoder and a sliding-window
//! MLPG, frame by frame, allocating nothing after construction.
//!
//! Recognition over a whole utterance ([`super::system::System::recognise`]) decides each
//! frame's class and state from every frame after it too, so a file gets the whole input as
//! lookahead. Live audio cannot wait for the end: after frame t arrives, the best path ending
//! at t is traced back `lag` frames and its state at t − lag is final (the standard fixed-lag
//! decision; a later frame can no longer change it). The head angles of frame t − lag are then
//! MLPG's over a window of the last [`HISTORY_FRAMES`] final states and the `lag` tentative
//! ones after them, so the motion is smooth across decisions. Output lags the audio by `lag`
//! frames (plus the features' own lookahead).

use super::Densities;
use super::mlpg::{FrameGaussian, Workspace};
use super::system::{STATES, System};
use crate::corpus::Angles;
use crate::features::FEATURE_DIM;

/// Final states kept before the decided frame in MLPG's window (1 s: far longer than the
/// trajectories' smoothing reaches, so the window's start does not show in its output).
pub const HISTORY_FRAMES: usize = 100;
/// The decoder's default lag, frames (see the README's HMM section for how the lag trades
/// latency against agreement with whole-utterance recognition).
pub const DEFAULT_LAG_FRAMES: usize = 50;
/// The longest lag `nod listen` accepts, frames (5 s).
pub const MAX_LAG_FRAMES: usize = 500;

/// The fixed-lag decoder.
pub struct StreamDecoder<'m> {
    sys: &'m System,
    densities: Densities,
    /// Per state, its predecessors and the log-probabilities of coming from them.
    into: Vec<Vec<(usize, f64)>>,
    log_start: Vec<f64>,
    delta: Vec<f64>,
    next: Vec<f64>,
    obs: Vec<f64>,
    /// Back pointers of the last `lag + 1` frames, frame t in row t % (lag + 1).
    back: Vec<Vec<u32>>,
    lag: usize,
    frames: u64,
    /// Between [`StreamDecoder::finish`]'s first call and its `None`.
    flushing: bool,
    /// Final states of the last [`HISTORY_FRAMES`] decided frames, oldest first once full.
    history: Vec<usize>,
    /// The traced-back tentative states, newest first.
    trace: Vec<usize>,
    /// The window's states, then its per-axis Gaussians and trajectory.
    window: Vec<usize>,
    gauss: Vec<FrameGaussian>,
    out: Vec<f64>,
    work: Workspace,
}

impl<'m> StreamDecoder<'m> {
    /// A decoder deciding each frame `lag` frames after it arrived (`lag` ≥ 0).
    pub fn new(sys: &'m System, lag: usize) -> Self {
        let hmm = sys.audio_loop();
        let n = hmm.states();
        let into = (0..n)
            .map(|j| {
                (0..n)
                    .filter(|&i| hmm.trans[i][j] > 0.0)
                    .map(|i| (i, hmm.trans[i][j].ln()))
                    .collect()
            })
            .collect();
        let window = HISTORY_FRAMES + lag;
        Self {
            sys,
            densities: Densities::new(&hmm, &[]),
            into,
            log_start: hmm.start.iter().map(|p| p.ln()).collect(),
            delta: vec![0.0; n],
            next: vec![0.0; n],
            obs: vec![0.0; FEATURE_DIM],
            back: vec![vec![0; n]; lag + 1],
            lag,
            frames: 0,
            flushing: false,
            history: Vec::with_capacity(HISTORY_FRAMES),
            trace: Vec::with_capacity(lag),
            window: Vec::with_capacity(window),
            gauss: Vec::with_capacity(window),
            out: vec![0.0; window],
            work: Workspace::with_capacity(window),
        }
    }

    /// Frames between a frame's arrival and its decision.
    pub fn lag_frames(&self) -> usize {
        self.lag
    }

    /// Takes the next frame's features; returns the head angles of the frame `lag` frames
    /// back once there is one.
    pub fn push(&mut self, features: &[f32; FEATURE_DIM]) -> Option<Angles> {
        for (o, &f) in self.obs.iter_mut().zip(features) {
            *o = f64::from(f);
        }
        let n = self.delta.len();
        let row = (self.frames % (self.lag as u64 + 1)) as usize;
        for j in 0..n {
            let b = self.densities.log_density(j, &self.obs);
            if self.frames == 0 {
                self.next[j] = self.log_start[j] + b;
                continue;
            }
            let (mut best, mut from) = (f64::NEG_INFINITY, 0);
            for &(i, lt) in &self.into[j] {
                let v = self.delta[i] + lt;
                if v > best {
                    (best, from) = (v, i);
                }
            }
            self.next[j] = best + b;
            self.back[row][j] = from as u32;
        }
        // Scores relative to the best, so they never drift out of range on a long stream.
        let top = self.next.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        for (d, v) in self.delta.iter_mut().zip(&self.next) {
            *d = v - top;
        }
        self.frames += 1;
        if self.frames <= self.lag as u64 {
            return None;
        }
        Some(self.decide())
    }

    /// The rest of the stream after its last frame, one frame per call, oldest first: the
    /// frames still within the lag, decided along the best path ending at the last frame (as
    /// whole-utterance recognition would). `None` once they are all out; the next push starts
    /// a new stream.
    pub fn finish(&mut self) -> Option<Angles> {
        if !self.flushing {
            let pending = self.lag.min(self.frames as usize);
            self.trace_back(pending);
            self.flushing = true;
        }
        match self.trace.pop() {
            Some(s) => Some(self.settle(s)),
            None => {
                self.flushing = false;
                self.frames = 0;
                self.history.clear();
                None
            }
        }
    }

    /// The best path's states of the last `count` frames into `trace`, newest first; returns
    /// the state of the frame before them.
    fn trace_back(&mut self, count: usize) -> usize {
        let rows = self.lag as u64 + 1;
        let mut s = (0..self.delta.len())
            .max_by(|&a, &b| self.delta[a].total_cmp(&self.delta[b]))
            .unwrap_or(0);
        self.trace.clear();
        for k in 0..count as u64 {
            self.trace.push(s);
            s = self.back[((self.frames - 1 - k) % rows) as usize][s] as usize;
        }
        s
    }

    /// Traces the best path back over the lag and fixes its oldest state.
    fn decide(&mut self) -> Angles {
        let decided = self.trace_back(self.lag);
        self.settle(decided)
    }

    /// Makes `decided` the next final state and generates its frame's angles, with the
    /// tentative states in `trace` (newest first) after it in the window.
    fn settle(&mut self, decided: usize) -> Angles {
        if self.history.len() == HISTORY_FRAMES {
            self.history.copy_within(1.., 0);
            self.history.pop();
        }
        self.history.push(decided);
        self.window.clear();
        self.window.extend_from_slice(&self.history);
        self.window.extend(self.trace.iter().rev());
        let at = self.history.len() - 1;
        std::array::from_fn(|k| self.generate_axis(k, at) as f32)
    }

    /// The final (class, state) of the last decided frame.
    pub fn last_decided(&self) -> Option<(usize, usize)> {
        self.history.last().map(|&s| (s / STATES, s % STATES))
    }

    /// MLPG of axis `k` over the window; its value at `at`.
    fn generate_axis(&mut self, k: usize, at: usize) -> f64 {
        self.gauss.clear();
        for &state in &self.window {
            let (c, s) = (state / STATES, state % STATES);
            let (m, v) = (&self.sys.models[c].means[s], &self.sys.models[c].vars[s]);
            let d = |w: usize| FEATURE_DIM + 3 * w + k;
            self.gauss.push(FrameGaussian {
                mean: [m[d(0)], m[d(1)], m[d(2)]],
                var: [v[d(0)], v[d(1)], v[d(2)]],
            });
        }
        if self.work.solve(&self.gauss, &mut self.out) {
            self.out[at]
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hmm::system::fixtures::{system, unit};

    fn features(obs: &[Vec<f64>]) -> Vec<[f32; FEATURE_DIM]> {
        obs.iter()
            .map(|x| std::array::from_fn(|d| x[d] as f32))
            .collect()
    }

    /// up, down, up: 90 frames.
    fn speech() -> Vec<[f32; FEATURE_DIM]> {
        let mut obs = unit(true, 30, 0.3);
        obs.extend(unit(false, 30, 0.9));
        obs.extend(unit(true, 30, 1.7));
        features(&obs)
    }

    fn stream(sys: &System, lag: usize, x: &[[f32; FEATURE_DIM]]) -> (Vec<Angles>, Vec<usize>) {
        let mut d = StreamDecoder::new(sys, lag);
        let (mut angles, mut classes) = (vec![], vec![]);
        for f in x {
            if let Some(a) = d.push(f) {
                angles.push(a);
                classes.push(d.last_decided().expect("decided").0);
            }
        }
        while let Some(a) = d.finish() {
            angles.push(a);
        }
        (angles, classes)
    }

    #[test]
    fn fixed_lag_decisions_follow_whole_utterance_recognition() {
        let sys = system();
        let x = speech();
        let offline = sys.recognise(&crate::hmm::system::audio_observations(&x));
        for lag in [0, 10, 50] {
            let (angles, classes) = stream(&sys, lag, &x);
            assert_eq!(
                angles.len(),
                x.len(),
                "every frame comes out once, lag {lag}"
            );
            let agree = (classes.iter().zip(&offline))
                .filter(|(a, b)| **a == b.0)
                .count();
            assert!(
                agree + 3 >= classes.len(),
                "lag {lag}: {agree} of {} decided frames agree",
                classes.len()
            );
        }
    }

    #[test]
    fn streamed_motion_approaches_whole_utterance_mlpg_as_the_lag_grows() {
        let sys = system();
        let x = speech();
        let offline = sys.generate(&sys.recognise(&crate::hmm::system::audio_observations(&x)));
        let range = offline.iter().map(|a| a[0]).fold(f32::MIN, f32::max)
            - offline.iter().map(|a| a[0]).fold(f32::MAX, f32::min);
        assert!(range > 1.0, "the motion moves: {range}");
        let worst: Vec<f32> = [10, 30, 60, 90]
            .iter()
            .map(|&lag| {
                let (streamed, _) = stream(&sys, lag, &x);
                (streamed.iter().zip(&offline))
                    .flat_map(|(a, b)| (0..3).map(move |k| (a[k] - b[k]).abs()))
                    .fold(0.0f32, f32::max)
            })
            .collect();
        eprintln!("{worst:?} of {range}");
        assert!(worst.windows(2).all(|w| w[1] <= w[0] + 1e-4), "{worst:?}");
        assert!(
            worst[3] < 1e-3 * range,
            "a lag past the end is the whole utterance: {worst:?}"
        );
    }

    #[test]
    fn pushing_frames_allocates_nothing() {
        let sys = system();
        let x = speech();
        let mut d = StreamDecoder::new(&sys, 20);
        let mut out = 0;
        assert_no_alloc::assert_no_alloc(|| {
            for f in &x {
                out += usize::from(d.push(f).is_some());
            }
            while d.finish().is_some() {
                out += 1;
            }
        });
        assert_eq!(out, x.len());
    }
}
