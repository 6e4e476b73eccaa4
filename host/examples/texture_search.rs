//! The pause texture's corner frequency (issue 14), re-measurable with one command:
//!
//! ```sh
//! cargo run --release --example texture_search -- ../shared/corpus
//! ```
//!
//! Per leave-one-speaker-out fold: the default file recipe (`nod train --features blend
//! --linear`, default neck), then its pause texture fitted on the fold's training clips
//! ([`nod::model::texture::fit`]) at each corner frequency, or none. The speakers (sorted by
//! name) are split in halves as `model_search` does: read the odd half's figures as the report,
//! the even half's as tuning.

use nod::corpus::Clip;
use nod::eval::metrics::score;
use nod::features::FeatureConfig;
use nod::model::Model;
use nod::model::texture;
use search::line;

mod search;

/// Corner frequencies tried, Hz (0: no texture).
const HZ: [f32; 5] = [0.0, 0.5, 1.0, 2.0, 3.0];

fn main() {
    let features = FeatureConfig::blend();
    let corpus = search::load("texture_search", features.clone());
    let speakers = search::speakers(&corpus);
    // scores[hz][half], real[half]
    let mut scores = vec![[Vec::new(), Vec::new()]; HZ.len()];
    let mut real = [Vec::new(), Vec::new()];
    for (i, who) in speakers.iter().enumerate() {
        let train_clips: Vec<&Clip> = corpus.clips.iter().filter(|c| c.speaker != *who).collect();
        let base = search::default_recipe(&train_clips, &features);
        let models: Vec<Model> = HZ
            .iter()
            .map(|&hz| {
                let t = (hz > 0.0)
                    .then(|| texture::fit(&base, &train_clips, hz, 1.0))
                    .flatten()
                    .map(|f| f.texture);
                base.clone().with_texture(t)
            })
            .collect();
        if i < 2 {
            let deg = |m: &Model| m.neck.and_then(|n| n.texture).map(|t| t.deg[0]);
            eprintln!(
                "{who}: pitch texture, degrees: {:?}",
                models.iter().map(deg).collect::<Vec<_>>()
            );
        }
        for clip in corpus.clips.iter().filter(|c| c.speaker == *who) {
            let r = search::reference(clip);
            for (h, m) in models.iter().enumerate() {
                scores[h][i % 2].push(score(&m.predict_smoothed(&clip.features), &r, 1));
            }
            real[i % 2].push(score(&clip.angles, &r, 1));
        }
    }
    for half in [1, 0] {
        search::half_heading(half);
        for (h, hz) in HZ.iter().enumerate() {
            println!("{}", line(&format!("{hz} Hz"), &scores[h][half]));
        }
        println!("{}", line("real", &real[half]));
    }
}
