//! How the bundled file model's tapped pitch readout, its advance and its pause texture were
//! chosen (issue 14), re-measurable with one command:
//!
//! ```sh
//! cargo run --release --example tap_search -- ../shared/corpus
//! ```
//!
//! Per leave-one-speaker-out fold, the default file recipe (`nod train --features blend
//! --linear`, default neck) with its pitch read through feature taps ([`nod::model::taps`], as
//! `nod train --pitch-taps` fits them) and played ahead after the neck (`--pitch-advance-ms`).
//! The speakers (sorted by name) are split in halves as the other searches do: the even half
//! tunes, the odd half reports. Two steps, each chosen on the tuning half alone:
//! 1. taps and advance, without texture: the highest pitch r;
//! 2. for those, the 1 Hz pause texture fitted to a share of the training heads' stillness
//!    (`--texture-stillness`): the smallest share whose stillness is within 25 % of the real.

use nod::corpus::Clip;
use nod::eval::metrics::{Scores, average, score};
use nod::features::FeatureConfig;
use nod::model::train::{RIDGE_LAMBDA, ridge_blocks};
use nod::model::{Model, taps, texture};
use search::line;

mod search;

/// Tap sets tried, frames of 10 ms from the frame predicted (`None`: the frame's readout).
const TAPS: [Option<&[i32]>; 8] = [
    None,
    Some(&[50]),
    Some(&[0, 50]),
    Some(&[0, 25, 50]),
    Some(&[0, 25, 50, 75]),
    Some(&[-25, 0, 25, 50]),
    Some(&[-25, 0, 25, 50, 75]),
    Some(&[-50, -25, 0, 25, 50]),
];
/// Pitch advances tried after the neck, milliseconds.
const ADVANCES_MS: [u32; 5] = [0, 150, 250, 350, 500];
/// Texture stillness targets tried, shares of the training heads' (0: no texture).
const SHARES: [f64; 6] = [0.0, 0.6, 0.7, 0.8, 0.9, 1.0];

/// `base` with its pitch read through `frames` fitted on `clips`, once per advance of `ms`.
fn tapped(base: &Model, clips: &[&Clip], frames: Option<&[i32]>, ms: &[u32]) -> Vec<Model> {
    let blocks = ridge_blocks(base.features.front_end, RIDGE_LAMBDA);
    let fitted = frames.map(|f| taps::fit(clips, f, &base.normalisation, &blocks).expect("fit"));
    let with_taps = base.clone().with_pitch_taps(fitted).expect("checked taps");
    (ms.iter())
        .map(|&ms| {
            with_taps
                .clone()
                .with_pitch_advance(ms)
                .expect("a checked advance")
        })
        .collect()
}

fn main() {
    let features = FeatureConfig::blend();
    let corpus = search::load("tap_search", features.clone());
    let grid: Vec<(Option<&[i32]>, u32)> = TAPS
        .iter()
        .flat_map(|&t| ADVANCES_MS.iter().map(move |&ms| (t, ms)))
        .collect();
    let name = |(t, ms): (Option<&[i32]>, u32)| match t {
        None => format!("no taps, +{ms} ms"),
        Some(f) => format!("{f:?} +{ms} ms"),
    };
    // In grid order: every advance of a tap set after each other.
    let step1 = search::leave_one_speaker_out(&corpus, &features, &|clips, base| {
        (TAPS.iter())
            .flat_map(|&t| tapped(base, clips, t, &ADVANCES_MS))
            .collect()
    });
    let pitch_r = |s: &[Scores]| average(s).r[0].unwrap_or(f64::MIN);
    let best = (0..grid.len())
        .max_by(|&a, &b| pitch_r(&step1[a][0]).total_cmp(&pitch_r(&step1[b][0])))
        .expect("a grid");
    let (frames, ms) = grid[best];
    let step2 = search::leave_one_speaker_out(&corpus, &features, &|clips, base| {
        let m = tapped(base, clips, frames, &[ms]).remove(0);
        SHARES
            .iter()
            .map(|&share| {
                let t = (share > 0.0)
                    .then(|| texture::fit(&m, clips, texture::DEFAULT_HZ, share))
                    .flatten();
                m.clone().with_texture(t.map(|t| t.texture))
            })
            .collect()
    });
    // The real heads' stillness on the tuning half, from the same clips' scores' reference.
    let real_still = real_stillness(&corpus, 0);
    let share = (0..SHARES.len()).filter(|&k| SHARES[k] > 0.0).find(|&k| {
        average(&step2[k][0])
            .stillness_ratio
            .is_some_and(|s| s >= 0.75 * real_still)
    });
    for half in [0, 1] {
        search::half_heading(half);
        for (k, g) in grid.iter().enumerate() {
            println!("{}", line(&name(*g), &step1[k][half]));
        }
        println!(
            "chosen {}; its pause texture fitted to a share of the real stillness:",
            name(grid[best])
        );
        for (k, s) in SHARES.iter().enumerate() {
            println!("{}", line(&format!("  share {s}"), &step2[k][half]));
        }
        println!(
            "real stillness on this half: {:.3}",
            real_stillness(&corpus, half)
        );
    }
    println!(
        "\nchosen on the tuning half: {}, texture share {}",
        name(grid[best]),
        share.map_or("none within 25 %".into(), |k| SHARES[k].to_string())
    );
}

/// The mean stillness ratio of the real heads over the clips of `half`'s speakers.
fn real_stillness(corpus: &nod::corpus::Corpus, half: usize) -> f64 {
    let speakers = search::speakers(corpus);
    let s: Vec<Scores> = (corpus.clips.iter())
        .filter(|c| {
            speakers
                .iter()
                .position(|w| *w == c.speaker)
                .is_some_and(|i| i % 2 == half)
        })
        .map(|c| score(&c.angles, &search::reference(c), 1))
        .collect();
    average(&s).stillness_ratio.unwrap_or(f64::NAN)
}
