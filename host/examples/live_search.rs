//! Why the bundled live model reads its pitch from the frame alone (issue 14), re-measurable
//! with one command:
//!
//! ```sh
//! cargo run --release --example live_search -- ../shared/corpus
//! ```
//!
//! Live audio has no future to read, so the file model's pitch taps ahead
//! ([`nod::model::taps`]) are out; taps that look back are not. Per leave-one-speaker-out fold,
//! the live recipe (`nod train --features blend-live --linear --texture-hz 1`: the blended ridge
//! readout on the live bank, the default neck, the pause texture) with its pitch read through
//! each set of past taps, as `nod train --pitch-taps` fits them, the texture fitted after them.
//! The speakers (sorted by name) are split in halves as the other searches do: the even half
//! tunes, the odd half reports. The rule, on the tuning half alone: the taps of the highest
//! pitch r, kept only if the report half agrees.

use nod::corpus::Clip;
use nod::eval::metrics::average;
use nod::features::FeatureConfig;
use nod::model::train::{RIDGE_LAMBDA, ridge_blocks};
use nod::model::{Model, taps, texture};
use search::line;

mod search;

/// Tap sets tried, frames of 10 ms before the frame predicted (`None`: the frame's readout).
const TAPS: [Option<&[i32]>; 5] = [
    None,
    Some(&[-25, 0]),
    Some(&[-50, -25, 0]),
    Some(&[-100, -50, 0]),
    Some(&[-75, -50, -25, 0]),
];

/// The live recipe fitted on `clips`, its pitch read through `frames`, then its texture.
fn recipe(clips: &[&Clip], base: &Model, frames: Option<&[i32]>) -> Model {
    let blocks = ridge_blocks(base.features.front_end, RIDGE_LAMBDA);
    let fitted = frames.map(|f| taps::fit(clips, f, &base.normalisation, &blocks).expect("fit"));
    let m = base.clone().with_pitch_taps(fitted).expect("checked taps");
    let t = texture::fit(&m, clips, texture::DEFAULT_HZ, texture::DEFAULT_OF_REAL);
    m.with_texture(t.map(|t| t.texture))
}

fn main() {
    let features = FeatureConfig::blend_live();
    let corpus = search::load("live_search", features.clone());
    let scores = search::leave_one_speaker_out(&corpus, &features, &|clips, base| {
        (TAPS.iter())
            .map(|frames| recipe(clips, base, *frames))
            .collect()
    });
    let name = |t: usize| TAPS[t].map_or("no taps".into(), |f| format!("taps {f:?}"));
    let pitch_r = |t: usize, half: usize| average(&scores[t][half]).r[0].unwrap_or(f64::MIN);
    let best = |half: usize| {
        (0..TAPS.len())
            .max_by(|&a, &b| pitch_r(a, half).total_cmp(&pitch_r(b, half)))
            .expect("taps")
    };
    for half in [0, 1] {
        search::half_heading(half);
        for (t, s) in scores.iter().enumerate() {
            println!("{}", line(&name(t), &s[half]));
        }
    }
    println!(
        "\nhighest pitch r on the tuning half: {}; on the report half: {}",
        name(best(0)),
        name(best(1))
    );
}
