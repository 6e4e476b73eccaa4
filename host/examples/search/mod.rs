//! What the search examples share: the corpus from the command line, its speakers in the order
//! that splits them into halves, and one line of scores.

use nod::corpus::{self, Clip, Corpus, LoadOptions};
use nod::eval::metrics::{Reference, Scores, average, score, standard_error};
use nod::features::FeatureConfig;
use nod::model::Model;
use nod::model::neck::NeckConfig;
use nod::model::train::{Mode, TrainConfig, train};

/// The corpus named by the first argument, loaded with `features`; exits with the usage or the
/// error otherwise.
pub fn load(example: &str, features: FeatureConfig) -> Corpus {
    let Some(dir) = std::env::args().nth(1) else {
        eprintln!("usage: {example} CORPUS_DIR");
        std::process::exit(2);
    };
    let mut opts = LoadOptions::default();
    opts.features = features;
    corpus::load(std::path::Path::new(&dir), &opts).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(1);
    })
}

/// The corpus's speakers sorted by name: fold `i` tunes when `i` is even and reports when odd.
pub fn speakers(corpus: &Corpus) -> Vec<&str> {
    let mut speakers: Vec<&str> = corpus.clips.iter().map(|c| c.speaker.as_str()).collect();
    speakers.sort_unstable();
    speakers.dedup();
    speakers
}

/// Prints the heading of a half of the speakers: 0 tunes (speakers 0, 2, 4, …), 1 reports.
pub fn half_heading(half: usize) {
    println!(
        "\n{} half (speakers {}):",
        ["tuning", "report"][half],
        ["0, 2, 4, …", "1, 3, 5, …"][half]
    );
}

/// The default file recipe (`nod train --features blend --linear`: the blended ridge readout and
/// the default neck) trained on `clips`, which were loaded with `features`.
#[allow(dead_code)] // not every search trains the default recipe
pub fn default_recipe(clips: &[&Clip], features: &FeatureConfig) -> Model {
    let mut cfg = TrainConfig::default();
    cfg.mode = Mode::Ridge;
    cfg.front_end = features.front_end;
    let trained = train(clips, &cfg, &mut |_| {}).expect("ridge fit");
    Model::from_trained(trained, features, "", "", cfg).with_neck(Some(NeckConfig::DEFAULT))
}

/// The clip's reference for scoring, in degrees.
pub fn reference(clip: &Clip) -> Reference<'_> {
    Reference::new(
        &clip.angles,
        &clip.valid,
        &clip.log_energy,
        &clip.audio,
        [1.0; 3],
    )
}

/// The goal measures of issue 14 over `s`, with standard errors where they decide.
pub fn line(name: &str, s: &[Scores]) -> String {
    let (m, e) = (average(s), standard_error(s));
    let f = |v: Option<f64>| v.map_or("—".into(), |x| format!("{x:.3}"));
    format!(
        "{name:<28} sync {}±{}  r_pitch {}±{}  beat {}±{}  amp {}  vel {}  H_speed {}  H_accel {}  still {}",
        f(m.sync_gain),
        f(e.sync_gain),
        f(m.r[0]),
        f(e.r[0]),
        f(m.beat_gain),
        f(e.beat_gain),
        f(m.amplitude_ratio),
        f(m.velocity_ratio),
        f(m.hellinger_speed),
        f(m.hellinger_accel),
        f(m.stillness_ratio)
    )
}

/// Per fold, for every speaker's clips, `variants(train clips, base recipe)`'s models scored;
/// returns scores[variant][half].
#[allow(dead_code)] // not every search compares variants fold by fold
pub fn leave_one_speaker_out(
    corpus: &Corpus,
    features: &FeatureConfig,
    variants: &dyn Fn(&[&Clip], &Model) -> Vec<Model>,
) -> Vec<[Vec<Scores>; 2]> {
    let mut scores: Vec<[Vec<Scores>; 2]> = Vec::new();
    for (i, who) in speakers(corpus).iter().enumerate() {
        let train_clips: Vec<&Clip> = corpus.clips.iter().filter(|c| c.speaker != *who).collect();
        let models = variants(&train_clips, &default_recipe(&train_clips, features));
        scores.resize_with(models.len(), Default::default);
        for clip in corpus.clips.iter().filter(|c| c.speaker == *who) {
            let r = reference(clip);
            for (s, m) in scores.iter_mut().zip(&models) {
                s[i % 2].push(score(&m.predict_smoothed(&clip.features), &r, 1));
            }
        }
        eprint!(".");
    }
    eprintln!();
    scores
}
