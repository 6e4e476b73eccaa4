//! nod: natural head motion for a robot while it speaks, predicted from the speech audio.
//!
//! The pipeline, one module per stage: [`audio`] (WAV files → 16 kHz mono) → [`features`]
//! (42 acoustic features at 100 Hz) → model → motion shaping → servo bus.

pub mod audio;
pub mod bus;
pub mod corpus;
pub mod csvfile;
pub mod eval;
pub mod features;
pub mod files;
pub mod hmm;
pub mod labels;
pub mod live;
pub mod model;
pub mod motion;
pub mod pipeline;
pub mod plot;
pub mod robot;
pub mod sched;
#[cfg(feature = "sim")]
pub mod simulated;
pub mod spoken;
pub mod study;
pub mod tune;
pub mod web;

/// In this crate's unit tests, allocation inside `assert_no_alloc` scopes panics: the audio
/// callbacks are checked to allocate nothing.
#[cfg(test)]
#[global_allocator]
static ALLOCATOR: assert_no_alloc::AllocDisabler = assert_no_alloc::AllocDisabler;
