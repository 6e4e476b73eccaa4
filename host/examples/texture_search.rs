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

use nod::corpus::{self, Clip, LoadOptions};
use nod::eval::metrics::{Reference, Scores, average, score, standard_error};
use nod::features::FeatureConfig;
use nod::model::Model;
use nod::model::neck::NeckConfig;
use nod::model::texture;
use nod::model::train::{Mode, TrainConfig, train};

/// Corner frequencies tried, Hz (0: no texture).
const HZ: [f32; 5] = [0.0, 0.5, 1.0, 2.0, 3.0];

fn line(name: &str, s: &[Scores]) -> String {
    let (m, e) = (average(s), standard_error(s));
    let f = |v: Option<f64>| v.map_or("—".into(), |x| format!("{x:.3}"));
    format!(
        "{name:<8} sync {}±{}  r_pitch {}  beat {}  amp {}  H_speed {}  H_accel {}  still {}",
        f(m.sync_gain),
        f(e.sync_gain),
        f(m.r[0]),
        f(m.beat_gain),
        f(m.amplitude_ratio),
        f(m.hellinger_speed),
        f(m.hellinger_accel),
        f(m.stillness_ratio)
    )
}

fn main() {
    let Some(dir) = std::env::args().nth(1) else {
        eprintln!("usage: texture_search CORPUS_DIR");
        std::process::exit(2);
    };
    let features = FeatureConfig::blend();
    let mut opts = LoadOptions::default();
    opts.features = features.clone();
    let corpus = corpus::load(std::path::Path::new(&dir), &opts).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(1);
    });
    let mut speakers: Vec<&str> = corpus.clips.iter().map(|c| c.speaker.as_str()).collect();
    speakers.sort_unstable();
    speakers.dedup();
    let mut cfg = TrainConfig::default();
    cfg.mode = Mode::Ridge;
    cfg.front_end = features.front_end;
    // scores[hz][half], real[half]
    let mut scores = vec![[Vec::new(), Vec::new()]; HZ.len()];
    let mut real = [Vec::new(), Vec::new()];
    for (i, who) in speakers.iter().enumerate() {
        let train_clips: Vec<&Clip> = corpus.clips.iter().filter(|c| c.speaker != *who).collect();
        let trained = train(&train_clips, &cfg, &mut |_| {}).expect("ridge fit");
        let base = Model::from_trained(trained, &features, "", "", cfg)
            .with_neck(Some(NeckConfig::DEFAULT));
        let models: Vec<Model> = HZ
            .iter()
            .map(|&hz| {
                let t = (hz > 0.0)
                    .then(|| texture::fit(&base, &train_clips, hz))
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
            let r = Reference::new(
                &clip.angles,
                &clip.valid,
                &clip.log_energy,
                &clip.audio,
                [1.0; 3],
            );
            for (h, m) in models.iter().enumerate() {
                scores[h][i % 2].push(score(&m.predict_smoothed(&clip.features), &r, 1));
            }
            real[i % 2].push(score(&clip.angles, &r, 1));
        }
    }
    for half in [1, 0] {
        println!(
            "\n{} half (speakers {}):",
            ["tuning", "report"][half],
            ["0, 2, 4, …", "1, 3, 5, …"][half]
        );
        for (h, hz) in HZ.iter().enumerate() {
            println!("{}", line(&format!("{hz} Hz"), &scores[h][half]));
        }
        println!("{}", line("real", &real[half]));
    }
}
