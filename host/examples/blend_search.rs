//! A lead for the default model (issue 14), re-measurable with one command:
//!
//! ```sh
//! cargo run --release --example blend_search -- ../shared/corpus
//! ```
//!
//! Per leave-one-speaker-out fold, two ridge readouts (balanced over clips, as
//! `nod train --linear`): one on the prosody features (λ 1, the default model's), one on the
//! paper's low-latency features (λ 10); their raw outputs are blended, w · prosody +
//! (1 − w) · paper, and go through a neck (the default, or a higher pause gain). Every input
//! has at most 100 ms of lookahead. The speakers (sorted by name) are split in halves as
//! `model_search` does: read the odd half's figures as the report, the even half's as tuning.

use nod::corpus::Clip;
use nod::eval::metrics::{Reference, score};
use nod::features::FeatureConfig;
use nod::model::Model;
use nod::model::neck::{Neck, NeckConfig};
use nod::model::ridge::fit;
use nod::model::train::TrainConfig;
use search::line;

mod search;

/// Shares of the prosody readout in the blend.
const W: [f32; 7] = [1.0, 0.8, 0.6, 0.4, 0.3, 0.2, 0.0];
/// Pause gains of the neck.
const PAUSE_GAINS: [f32; 2] = [0.2, 0.8];

fn readout(clips: &[&Clip], lambda: f64, features: &FeatureConfig) -> Model {
    let fitted = fit(clips, lambda).expect("ridge fit");
    Model::from_trained(fitted, features, "", "", TrainConfig::default())
}

fn main() {
    let (pf, mf) = (FeatureConfig::prosody(), FeatureConfig::low_latency());
    let (pc, mc) = (
        search::load("blend_search", pf.clone()),
        search::load("blend_search", mf.clone()),
    );
    let speakers = search::speakers(&pc);
    let refs: Vec<Reference<'_>> = (pc.clips.iter()).map(search::reference).collect();
    // scores[pause gain][w][half]
    let mut scores = vec![vec![[Vec::new(), Vec::new()]; W.len()]; PAUSE_GAINS.len()];
    for (i, who) in speakers.iter().enumerate() {
        let held_out = |c: &&Clip| c.speaker != *who;
        let prosody = readout(
            &pc.clips.iter().filter(held_out).collect::<Vec<_>>(),
            1.0,
            &pf,
        );
        let paper = readout(
            &mc.clips.iter().filter(held_out).collect::<Vec<_>>(),
            10.0,
            &mf,
        );
        for ((p, m), r) in pc.clips.iter().zip(&mc.clips).zip(&refs) {
            if p.speaker != *who {
                continue;
            }
            assert_eq!(p.name, m.name, "both corpora list the clips in one order");
            let (a, b) = (prosody.predict(&p.features), paper.predict(&m.features));
            for (g, &pause_gain) in PAUSE_GAINS.iter().enumerate() {
                let neck = NeckConfig {
                    pause_gain,
                    ..NeckConfig::DEFAULT
                };
                for (k, &w) in W.iter().enumerate() {
                    // The two front ends may differ by a frame at the end: the last one holds.
                    let blend: Vec<[f32; 3]> = (0..a.len())
                        .map(|t| {
                            let bt = b[t.min(b.len().saturating_sub(1))];
                            std::array::from_fn(|j| w * a[t][j] + (1.0 - w) * bt[j])
                        })
                        .collect();
                    let out = Neck::apply(neck, prosody.rest(), &blend, &p.features);
                    scores[g][k][i % 2].push(score(&out, r, 1));
                }
            }
        }
    }
    for half in [1, 0] {
        search::half_heading(half);
        for (g, gain) in PAUSE_GAINS.iter().enumerate() {
            for (k, w) in W.iter().enumerate() {
                let name = format!("w {w} pause gain {gain}");
                println!("{}", line(&name, &scores[g][k][half]));
            }
        }
    }
}
