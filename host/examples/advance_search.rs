//! A lead for issue 14's pitch r, re-measurable with one command:
//!
//! ```sh
//! cargo run --release --example advance_search -- ../shared/corpus
//! ```
//!
//! Per leave-one-speaker-out fold, the default file recipe (`nod train --features blend
//! --linear`, default neck) with its trajectory (every axis, or the pitch alone) advanced by a
//! number of frames: the output for time t is the one the model gives at t + advance (the last
//! frame held at the end). A file's
//! whole audio is known before the head moves, so an advance costs a file nothing; live audio
//! cannot have one. The speakers (sorted by name) are split in halves as `model_search` does:
//! read the odd half's figures as the report, the even half's as tuning.

use nod::corpus::{Angles, Clip};
use nod::eval::metrics::score;
use nod::features::FeatureConfig;
use search::line;

mod search;

/// Advances tried, frames of 10 ms.
const ADVANCES: [usize; 7] = [0, 10, 20, 30, 40, 50, 60];

/// `x` with the axes in `axes` advanced by `by` frames.
fn advanced(x: &[Angles], by: usize, axes: &[usize]) -> Vec<Angles> {
    let last = x.len().saturating_sub(1);
    (0..x.len())
        .map(|t| {
            let mut a = x[t];
            for &k in axes {
                a[k] = x[(t + by).min(last)][k];
            }
            a
        })
        .collect()
}

/// What is advanced: every axis, or the pitch alone.
const AXES: [(&str, &[usize]); 2] = [("all", &[0, 1, 2]), ("pitch", &[0])];

fn main() {
    let features = FeatureConfig::blend();
    let corpus = search::load("advance_search", features.clone());
    let speakers = search::speakers(&corpus);
    // scores[axes][advance][half]
    let mut scores = vec![vec![[Vec::new(), Vec::new()]; ADVANCES.len()]; AXES.len()];
    for (i, who) in speakers.iter().enumerate() {
        let train_clips: Vec<&Clip> = corpus.clips.iter().filter(|c| c.speaker != *who).collect();
        let model = search::default_recipe(&train_clips, &features);
        for clip in corpus.clips.iter().filter(|c| c.speaker == *who) {
            let r = search::reference(clip);
            let out = model.predict_smoothed(&clip.features);
            for (x, (_, axes)) in AXES.iter().enumerate() {
                for (a, &by) in ADVANCES.iter().enumerate() {
                    scores[x][a][i % 2].push(score(&advanced(&out, by, axes), &r, 1));
                }
            }
        }
    }
    for half in [1, 0] {
        search::half_heading(half);
        for (x, (name, _)) in AXES.iter().enumerate() {
            for (a, by) in ADVANCES.iter().enumerate() {
                let label = format!("{name} advanced {} ms", by * 10);
                println!("{}", line(&label, &scores[x][a][half]));
            }
        }
    }
}
