//! Acoustic features at 100 frames/s: HTK MFCC, log energy and F0, with deltas — the 42 inputs
//! of the paper's network.
//!
//! # Frames
//! 25 ms windows (400 samples at 16 kHz) every 10 ms (160 samples). `time_s` of frame `k` is the
//! centre of its window, `(160k + 200) / 16000` s. Only whole windows count: a signal of `N`
//! samples has `⌊(N − 400)/160⌋ + 1` frames (none below 400 samples).
//!
//! # The 42 features
//! 14 statics — smoothed c1..c12, log energy, log F0 — then their deltas, then their
//! delta-deltas, HTK regression with window Θ = 2 (edges repeat the first/last frame). See
//! [`mfcc`] for every HTK option chosen.
//!
//! *Smoothed MFCC.* The paper does not define it. nod smooths c1..c12 over time with a 5-tap
//! binomial kernel (1 4 6 4 1)/16 — a discrete Gaussian of σ = 1 frame, zero phase. Frame-to-frame
//! MFCC jitter (window position against pitch pulses) carries nothing about head motion, which
//! lives below ~5 Hz; the kernel's gain cos⁴(πf/100 Hz) is 0.5 at 18 Hz and 0.88 at 8 Hz, so the
//! syllable rate (3–8 Hz) passes, for 2 frames of look-ahead. Energy and F0 are not smoothed: energy
//! onsets are what head motion aligns to, and F0 is already smoothed by the Viterbi path.
//!
//! *Log F0.* The F0 tracker (Boersma's autocorrelation method with Praat's default costs, a
//! fixed-lag Viterbi path; see [`pitch`] and [`viterbi`]) gives F0 on voiced frames. For the
//! model, log F0 is made continuous: through an unvoiced gap it moves linearly from the last
//! voiced value to the next one when the next is within `f0_bridge_frames` (10 = 100 ms), and
//! holds the last value otherwise; before the first voiced frame it is ln 120 Hz.
//!
//! # The prosody front end
//! With [`FrontEnd::Prosody`] a frame's 42 features are instead nod's causal prosody filter bank
//! ([`prosody`]): loudness, voicing and intonation signals through moving averages of 10 ms to
//! 1 s, with a configurable lookahead.
//!
//! # Streaming
//! [`FeatureStream`] takes samples in any chunking and releases each frame after a fixed,
//! documented lookahead. [`ParallelStream`] gives the same frames with the pitch analysis on a
//! second thread, for files; [`extract`] is that stream fed at once, so batch and stream agree
//! exactly.

mod assemble;
mod config;
mod context;
mod decimate;
mod kernels;
pub mod mfcc;
mod parallel;
pub mod pitch;
pub mod prosody;
mod stream;
mod tracks;
pub mod viterbi;

pub use config::{ConfigError, FeatureConfig, FrontEnd};
pub use parallel::ParallelStream;
pub use stream::{FeatureError, FeatureStream, Frame, extract, frame_time_s};

/// Samples per analysis window (25 ms at 16 kHz).
pub const WINDOW_SAMPLES: usize = 400;
/// Samples per hop (10 ms at 16 kHz).
pub const HOP_SAMPLES: usize = 160;
/// Frames per second.
pub const FRAME_RATE_HZ: u32 = 100;
/// Cepstral coefficients kept (c1..c12).
pub const N_MFCC: usize = 12;
/// Static features per frame: 12 MFCC, log energy, log F0.
pub const N_STATIC: usize = N_MFCC + 2;
/// Model features per frame.
pub const FEATURE_DIM: usize = 3 * N_STATIC;

/// Column names of the 42 features, in order.
pub fn feature_names() -> [String; FEATURE_DIM] {
    let statics: Vec<String> = (1..=N_MFCC)
        .map(|i| format!("c{i}"))
        .chain(["log_energy".to_string(), "log_f0".to_string()])
        .collect();
    std::array::from_fn(|i| {
        let prefix = ["", "d_", "dd_"][i / N_STATIC];
        format!("{prefix}{}", statics[i % N_STATIC])
    })
}
