//! How the default model's settings were chosen, re-measurable with one command:
//!
//! ```sh
//! cargo run --release --example model_search -- ../shared/corpus
//! ```
//!
//! Leave-one-speaker-out over the corpus with the prosody front end: for every ridge penalty
//! and neck, the exact product path (`ridge::fit`, `Model::with_neck`, `predict_smoothed`) is
//! scored with `nod eval`'s metrics. The speakers (sorted by name) are split in two halves:
//! settings are chosen on the even-numbered speakers' folds only, and the odd-numbered
//! speakers' folds report them, so the reported figure was not tuned on. The choice is the
//! best mean rank over the issue's goal measures at once (sync gain, pitch r, beat gain,
//! Hellinger speed and acceleration, amplitude ratio and stillness closest to the real
//! motion's): a setting must follow the speech and move like a head.

use nod::corpus::Clip;
use nod::eval::metrics::{Reference, Scores, average, score};
use nod::features::FeatureConfig;
use nod::model::Model;
use nod::model::neck::NeckConfig;
use nod::model::train::TrainConfig;
use search::line;

mod search;

const LAMBDAS: [f64; 4] = [0.05, 1.0, 10.0, 100.0];
const NECKS: [Option<(f32, f32)>; 8] = [
    None,
    Some((1.0, 0.2)),
    Some((1.5, 0.2)),
    Some((2.0, 0.2)),
    Some((3.0, 0.2)),
    Some((4.0, 0.2)),
    Some((6.0, 0.2)),
    Some((1.5, 0.5)),
];

fn main() {
    let features = FeatureConfig::prosody();
    let corpus = search::load("model_search", features.clone());
    let speakers = search::speakers(&corpus);
    // scores[lambda][neck][half]
    let mut scores = vec![vec![[Vec::new(), Vec::new()]; NECKS.len()]; LAMBDAS.len()];
    // Onsets and the real motion's kinematics once per clip, not once per setting.
    let references: Vec<Reference<'_>> = corpus.clips.iter().map(search::reference).collect();
    let real: Vec<Scores> = corpus
        .clips
        .iter()
        .zip(&references)
        .map(|(c, r)| score(&c.angles, r, 1))
        .collect();
    for (i, who) in speakers.iter().enumerate() {
        let train: Vec<&Clip> = corpus.clips.iter().filter(|c| c.speaker != *who).collect();
        for (l, &lambda) in LAMBDAS.iter().enumerate() {
            let fitted = nod::model::ridge::fit(&train, lambda).expect("ridge fit");
            let base = Model::from_trained(fitted, &features, "", "", TrainConfig::default());
            for (k, neck) in NECKS.iter().enumerate() {
                let m = base
                    .clone()
                    .with_neck(neck.map(|(natural_hz, pause_gain)| NeckConfig {
                        natural_hz,
                        pause_gain,
                        texture: None,
                    }));
                for (test, r) in corpus.clips.iter().zip(&references) {
                    if test.speaker == *who {
                        let s = score(&m.predict_smoothed(&test.features), r, 1);
                        scores[l][k][i % 2].push(s);
                    }
                }
            }
        }
    }
    let real_still = average(&real).stillness_ratio.unwrap_or(1.0);
    let goals = |s: &[Scores]| -> [f64; 7] {
        let m = average(s);
        let v = |x: Option<f64>| x.unwrap_or(f64::NAN);
        [
            -v(m.sync_gain),
            -v(m.r[0]),
            -v(m.beat_gain),
            v(m.hellinger_speed),
            v(m.hellinger_accel),
            v(m.amplitude_ratio).ln().abs(),
            (v(m.stillness_ratio) / real_still).ln().abs(),
        ]
    };
    let settings: Vec<(usize, usize)> = (0..LAMBDAS.len())
        .flat_map(|l| (0..NECKS.len()).map(move |k| (l, k)))
        .collect();
    let costs: Vec<[f64; 7]> = settings
        .iter()
        .map(|&(l, k)| goals(&scores[l][k][0]))
        .collect();
    let mean_rank = |i: usize| -> f64 {
        (0..7)
            .map(|g| costs.iter().filter(|c| c[g] < costs[i][g]).count() as f64)
            .sum::<f64>()
            / 7.0
    };
    let best_index = (0..settings.len())
        .min_by(|&a, &b| mean_rank(a).total_cmp(&mean_rank(b)))
        .unwrap_or(0);
    let best = (
        mean_rank(best_index),
        settings[best_index].0,
        settings[best_index].1,
    );
    for half in [0, 1] {
        search::half_heading(half);
        println!("leave-one-speaker-out folds");
        for (l, lambda) in LAMBDAS.iter().enumerate() {
            for (k, neck) in NECKS.iter().enumerate() {
                let name = match neck {
                    Some((hz, g)) => format!("λ {lambda} neck {hz} Hz / {g}"),
                    None => format!("λ {lambda} no neck"),
                };
                println!("{}", line(&name, &scores[l][k][half]));
            }
        }
    }
    let (_, l, k) = best;
    println!(
        "\nchosen on the tuning half (mean rank {:.2} of {}): λ {} neck {:?}\n{}\n{}",
        best.0,
        settings.len(),
        LAMBDAS[l],
        NECKS[k],
        line("  its report-half figure", &scores[l][k][1]),
        line("  real motion, all clips", &real)
    );
}
