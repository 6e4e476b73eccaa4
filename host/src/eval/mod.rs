//! `nod eval`: the paper's table for every method, under a stated protocol.
//!
//! Protocols: the manifest's split (train clips → test clips), or K-fold over clips (clips in
//! name order, fold `i` tests every clip whose index ≡ i mod K; K = number of clips is
//! leave-one-clip-out). Per clip, then averaged over clips, as the paper.

pub mod baselines;
pub mod cca;
pub mod frechet;
pub mod hmm_rows;
pub mod kinematics;
pub mod metrics;
pub mod neck_rows;
pub mod nested;
pub mod onsets;
pub mod report;
pub mod two_sample;

use crate::corpus::{Angles, Clip, Corpus, Split};
use crate::features::FeatureConfig;
use crate::model::Model;
use crate::model::neck::NeckConfig;
use crate::model::train::{Mode, TrainConfig, TrainError, train};
use metrics::{Reference, Scores, average, score, standard_error};

/// How clips are split into training and test.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Protocol {
    /// The manifest's train/test split.
    ManifestSplit,
    /// K-fold over clips.
    Folds(usize),
    /// One fold per speaker: every clip of the test speaker is held out.
    Speakers,
    /// One fold per source (MANIFEST.tsv's `group`: the recording collection): every clip of
    /// the test source is held out, so no recording, tracker or style of it is trained on.
    Sources,
}

/// What to evaluate.
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct EvalConfig {
    /// The protocol.
    pub protocol: Protocol,
    /// Train networks per fold (otherwise `model` is used for `bp`).
    pub train: bool,
    /// Training settings for `bp`; `bp-paper` uses the same with [`Mode::Paper`].
    pub training: TrainConfig,
    /// Seed for baselines and shift controls.
    pub seed: u64,
    /// The front end the corpus was loaded with (trained models record it).
    pub features: FeatureConfig,
    /// The neck of the `linear-neck` method (trained on a prosody front end).
    pub neck: NeckConfig,
    /// The corner frequency of the `linear-texture` method's pause texture (`linear-neck` with
    /// a texture fitted per fold on the training clips, as `nod train --texture-hz` does);
    /// `None`: no such row.
    pub texture_hz: Option<f32>,
    /// The stillness the texture is fitted to, as a share of the training heads'
    /// ([`crate::model::texture::fit`]).
    pub texture_of_real: f64,
    /// The pitch advance of the `linear-advance` row, milliseconds
    /// ([`crate::model::advance`]); `None`: no such row.
    pub pitch_advance_ms: Option<u32>,
    /// The taps of the `linear-taps` rows' pitch readout, frames, and the pitch advance after
    /// their neck, milliseconds ([`crate::model::taps`]); `None`: no such rows.
    pub pitch_taps: Option<(Vec<i32>, u32)>,
    /// The accents of the `linear-accent` row, added to the last tapped row
    /// ([`crate::model::accent`]); `None`, or no taps: no such row.
    pub accent: Option<crate::model::accent::AccentConfig>,
    /// The `nested` row ([`nested`]): per fold, a recipe chosen on this many inner folds of its
    /// training sources; `None`: no such row.
    pub nested: Option<usize>,
    /// The `nested` row's candidates: only those that read the voice no further ahead than
    /// this, ms (the features' lookahead included); `None`: every one.
    pub max_lookahead_ms: Option<u32>,
}

impl EvalConfig {
    /// An evaluation under `protocol`.
    pub fn new(protocol: Protocol, train: bool, training: TrainConfig, seed: u64) -> Self {
        Self {
            protocol,
            train,
            training,
            seed,
            features: FeatureConfig::default(),
            neck: NeckConfig::DEFAULT,
            texture_hz: Some(crate::model::texture::DEFAULT_HZ),
            texture_of_real: crate::model::texture::DEFAULT_OF_REAL,
            pitch_advance_ms: Some(crate::model::advance::DEFAULT_MS),
            pitch_taps: Some((
                crate::model::taps::DEFAULT_FRAMES.to_vec(),
                crate::model::taps::DEFAULT_ADVANCE_MS,
            )),
            accent: Some(crate::model::accent::AccentConfig::DEFAULT),
            nested: None,
            max_lookahead_ms: None,
        }
    }

    /// The same, on a corpus loaded with `features`.
    pub fn with_features(mut self, features: FeatureConfig) -> Self {
        self.features = features;
        self
    }
}

/// One method's averaged scores and its per-clip scores.
#[derive(Debug, Clone)]
pub struct MethodResult {
    /// Method name (`bp`, `bp-paper`, `random`, …).
    pub name: String,
    /// Mean over clips.
    pub mean: Scores,
    /// Standard error of each mean over clips.
    pub se: Scores,
    /// Fréchet distance of its windowed motion statistics to the real motion's, pooled over
    /// the test clips ([`frechet`]).
    pub frechet: Option<f64>,
    /// Mean absolute difference between two samples for the same audio, degrees (TalkSHOW's
    /// diversity; 0 for a deterministic method).
    pub diversity_deg: Option<f64>,
    /// How well a classifier tells its 4 s windows from the real motion's, cross-validated by
    /// clip: AUC, 0.5 indistinguishable ([`two_sample`]).
    pub two_sample_auc: Option<f64>,
    /// Per test clip: name and scores.
    pub clips: Vec<(String, Scores)>,
    /// Per test clip: the predicted trajectory (degrees, 100 Hz), for plots.
    pub trajectories: Vec<Vec<Angles>>,
}

/// The evaluation's outcome.
#[derive(Debug, Clone)]
pub struct Report {
    /// Protocol in words.
    pub protocol: String,
    /// Number of test clips.
    pub clips: usize,
    /// Methods in table order.
    pub methods: Vec<MethodResult>,
    /// Test clips in order, with their real trajectories and validity.
    pub truth: Vec<(String, Vec<Angles>, Vec<bool>)>,
    /// Class recognition of the HMM rows per scheme, summed over test clips (when trained).
    pub recognition: Vec<(crate::labels::Scheme, crate::hmm::corpus::Recognition)>,
    /// The `nested` row's choice per fold: the fold's held-out clips and the choice.
    pub nested: Vec<(Vec<String>, nested::Choice)>,
}

/// Why an evaluation cannot run.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// Nothing to test or nothing to train on.
    #[error("{0}")]
    Protocol(String),
    /// Training failed.
    #[error("training fold {fold}: {error}")]
    Train {
        /// Fold number.
        fold: usize,
        /// The error.
        error: TrainError,
    },
}

/// Training-range statistics of a fold.
struct FoldStats {
    lo: Angles,
    hi: Angles,
    mean: Angles,
    std: [f32; 3],
}

fn fold_stats(clips: &[&Clip]) -> FoldStats {
    let valid = || {
        clips.iter().flat_map(|c| {
            c.angles
                .iter()
                .zip(&c.valid)
                .filter(|(_, v)| **v)
                .map(|(a, _)| *a)
        })
    };
    let mut s = FoldStats {
        lo: [f32::MAX; 3],
        hi: [f32::MIN; 3],
        mean: [0.0; 3],
        std: [0.0; 3],
    };
    let n = valid().count().max(1) as f64;
    let mut sum = [0.0f64; 3];
    for a in valid() {
        for k in 0..3 {
            s.lo[k] = s.lo[k].min(a[k]);
            s.hi[k] = s.hi[k].max(a[k]);
            sum[k] += f64::from(a[k]);
        }
    }
    let mean: [f64; 3] = std::array::from_fn(|k| sum[k] / n);
    let mut var = [0.0f64; 3];
    for a in valid() {
        for k in 0..3 {
            var[k] += (f64::from(a[k]) - mean[k]).powi(2) / n;
        }
    }
    s.mean = std::array::from_fn(|k| mean[k] as f32);
    s.std = std::array::from_fn(|k| var[k].sqrt() as f32);
    s
}

/// Statistics for a fold with no training clips (a given model on a corpus without a
/// manifest): the model's own output normalisation, its range that of a uniform distribution
/// with the model's deviation (mean ± √3·σ), so the random baselines move as much as the model
/// was trained to.
fn model_stats(m: &Model) -> FoldStats {
    let n = &m.normalisation;
    let half: [f32; 3] = std::array::from_fn(|k| 3f32.sqrt() * n.output_std[k]);
    FoldStats {
        lo: std::array::from_fn(|k| n.output_mean[k] - half[k]),
        hi: std::array::from_fn(|k| n.output_mean[k] + half[k]),
        mean: std::array::from_fn(|k| n.output_mean[k]),
        std: std::array::from_fn(|k| n.output_std[k]),
    }
}

/// Training and test clips per fold.
type Folds<'c> = Vec<(Vec<&'c Clip>, Vec<&'c Clip>)>;

/// One fold per value of `key` (sorted), its clips held out; `flag` and `column` name the
/// protocol and the manifest column in the error when there are fewer than two values.
fn leave_one_out<'c>(
    corpus: &'c Corpus,
    flag: &str,
    column: &str,
    key: impl Fn(&Clip) -> Option<&str>,
) -> Result<Folds<'c>, EvalError> {
    let mut values: Vec<&str> = corpus.clips.iter().filter_map(&key).collect();
    values.sort_unstable();
    values.dedup();
    if values.len() < 2 {
        return Err(EvalError::Protocol(format!(
            "{flag}: needs clips of at least 2 {column}s (MANIFEST.tsv `{column}`)"
        )));
    }
    Ok(values
        .iter()
        .map(|v| {
            let (test, train) = corpus.clips.iter().partition(|c| key(c) == Some(*v));
            (train, test)
        })
        .collect())
}

/// Runs the evaluation. `model` is used for `bp` when not training; `progress` hears about
/// each fold.
pub fn evaluate(
    corpus: &Corpus,
    model: Option<&Model>,
    cfg: &EvalConfig,
    progress: &mut dyn FnMut(&str),
) -> Result<Report, EvalError> {
    neck_rows::check(cfg)?;
    let n = corpus.clips.len();
    let folds: Folds<'_> = match cfg.protocol {
        Protocol::ManifestSplit => {
            let train: Vec<&Clip> = corpus
                .clips
                .iter()
                .filter(|c| c.split == Split::Train)
                .collect();
            let test: Vec<&Clip> = corpus
                .clips
                .iter()
                .filter(|c| c.split != Split::Train)
                .collect();
            vec![(train, test)]
        }
        Protocol::Folds(k) => {
            if k < 2 || k > n {
                return Err(EvalError::Protocol(format!(
                    "--folds {k}: needs 2..={n} (the number of clips)"
                )));
            }
            (0..k)
                .map(|f| {
                    let in_fold = |i: &usize| i % k == f;
                    let pick = |test: bool| -> Vec<&Clip> {
                        corpus
                            .clips
                            .iter()
                            .enumerate()
                            .filter(|(i, _)| in_fold(i) == test)
                            .map(|(_, c)| c)
                            .collect()
                    };
                    (pick(false), pick(true))
                })
                .collect()
        }
        Protocol::Speakers => leave_one_out(corpus, "--by-speaker", "speaker", |c| {
            Some(c.speaker.as_str())
        })?,
        Protocol::Sources => {
            if let Some(c) = corpus.clips.iter().find(|c| c.group.is_none()) {
                return Err(EvalError::Protocol(format!(
                    "--by-source: clip {} has no source: the corpus's MANIFEST.tsv needs a \
                     `group` column (the recording collection each clip comes from)",
                    c.name
                )));
            }
            leave_one_out(corpus, "--by-source", "group", |c| c.group.as_deref())?
        }
    };
    if folds.iter().any(|(_, test)| test.is_empty()) {
        return Err(EvalError::Protocol(if corpus.has_manifest {
            "MANIFEST.tsv marks no clip `test`: mark some, or use --folds K or --by-speaker".into()
        } else {
            "no test clips".into()
        }));
    }
    let needs_training = cfg.train
        || matches!(
            cfg.protocol,
            Protocol::Folds(_) | Protocol::Speakers | Protocol::Sources
        )
        || model.is_none();
    if needs_training && folds.iter().any(|(train, _)| train.is_empty()) {
        return Err(EvalError::Protocol(if corpus.has_manifest {
            "no training clips: MANIFEST.tsv marks no clip `train` (or use --folds K)".into()
        } else {
            "no training clips: a corpus without a manifest is evaluated with --model (every \
             clip a test clip), --folds K or --by-speaker"
                .into()
        }));
    }
    // A given model without a hidden layer is the linear readout, and named so.
    let given_linear = !needs_training && model.is_some_and(|m| m.hidden_units() == 0);
    let main = if given_linear { "linear" } else { "bp" };
    // The given model's output stage as the pipeline runs it: the paper front end's moving
    // average, or a prosody model's neck; trained `bp` gets the moving average.
    let given_neck = !needs_training && model.is_some_and(|m| m.neck.is_some());
    let smooth = match (given_linear, given_neck) {
        (true, true) => "linear-neck",
        (false, true) => "bp-neck",
        (true, false) => "linear-smooth",
        (false, false) => "bp-smooth",
    };
    let prosody = cfg.features.front_end.has_bank();
    let mut names: Vec<&str> = vec![main];
    let given_prosody_without_neck = !needs_training && !given_neck && prosody;
    if !given_prosody_without_neck {
        names.push(smooth);
    }
    let hmm_names = hmm_rows::names();
    if needs_training {
        names.extend(["bp-paper", "linear"]);
        if prosody {
            names.extend(neck_rows::names(cfg));
            names.extend(cfg.nested.map(|_| "nested"));
        }
        // The paper's HMM systems model its own audio features.
        if !prosody {
            names.extend(hmm_names.iter().map(String::as_str));
        }
    }
    names.extend([
        "random",
        "random-smooth-0.2s",
        "random-smooth-1s",
        "still",
        "wobbler",
        "real",
    ]);
    let mut results: Vec<MethodResult> = names
        .iter()
        .map(|m| MethodResult {
            name: m.to_string(),
            mean: Scores::default(),
            se: Scores::default(),
            frechet: None,
            diversity_deg: None,
            two_sample_auc: None,
            clips: vec![],
            trajectories: vec![],
        })
        .collect();
    let mut truth = Vec::new();
    let mut diversity: Vec<Vec<Option<f64>>> = vec![vec![]; results.len()];
    let mut windows: std::collections::HashMap<String, Vec<[f64; frechet::DIM]>> =
        Default::default();
    let mut real_windows = Vec::new();
    let with_hmm = needs_training && !prosody;
    let mut recognition = vec![crate::hmm::corpus::Recognition::default(); hmm_rows::SCHEMES.len()];
    let mut chosen = Vec::new();
    for (f, (train_clips, test_clips)) in folds.iter().enumerate() {
        progress(&format!(
            "fold {}/{}: {} training clips, {} test clips",
            f + 1,
            folds.len(),
            train_clips.len(),
            test_clips.len()
        ));
        let stats = match (train_clips.is_empty(), model) {
            (true, Some(m)) if !needs_training => {
                progress(
                    "no training clips: the baselines and the MSE scale use the model's output statistics",
                );
                model_stats(m)
            }
            _ => fold_stats(train_clips),
        };
        let trained = |mode: Mode| -> Result<Model, EvalError> {
            let mut t = cfg.training;
            t.mode = mode;
            t.front_end = cfg.features.front_end;
            let tr = train(train_clips, &t, &mut |_| {})
                .map_err(|error| EvalError::Train { fold: f + 1, error })?;
            Ok(Model::from_trained(tr, &cfg.features, "", "nod eval", t))
        };
        let bp = if needs_training {
            trained(Mode::EarlyStopping)?
        } else {
            model
                .cloned()
                .ok_or_else(|| EvalError::Protocol("no model".into()))?
        };
        let (bp_paper, linear) = if needs_training {
            (Some(trained(Mode::Paper)?), Some(trained(Mode::Ridge)?))
        } else {
            (None, None)
        };
        let mut neck_models = match &linear {
            Some(m) if prosody => neck_rows::models(m, cfg, train_clips, f + 1)?,
            _ => vec![],
        };
        if let (Some(k), Some(m), true) = (cfg.nested, &linear, prosody) {
            let choice = nested::choose(train_clips, cfg, k, f + 1)?;
            progress(&format!(
                "fold {}: nested choice {}",
                f + 1,
                choice.recipe.name()
            ));
            neck_models.push(("nested", choice.recipe.build(m, train_clips, cfg, f + 1)?));
            let held_out = test_clips.iter().map(|c| c.name.clone()).collect();
            chosen.push((held_out, choice));
        }
        let hmm_fold = with_hmm.then(|| hmm_rows::train_fold(train_clips, cfg.seed, progress));
        for clip in test_clips {
            let reference = Reference::new(
                &clip.angles,
                &clip.valid,
                &clip.log_energy,
                &clip.audio,
                stats.std,
            );
            let n = clip.len();
            let seed = cfg.seed ^ hash(&clip.name);
            let bp_pred = bp.predict(&clip.features);
            let hmm_preds = match &hmm_fold {
                Some(fold) => {
                    let (rows, rec) = hmm_rows::predict(fold, clip);
                    hmm_rows::add(&mut recognition, &rec);
                    rows
                }
                None => vec![],
            };
            for (r, div) in results.iter_mut().zip(&mut diversity) {
                let neck_model = (neck_models.iter()).find(|(name, _)| *name == r.name.as_str());
                let predict = |seed: u64| -> Option<Vec<Angles>> {
                    Some(match r.name.as_str() {
                        n if n == main => bp_pred.clone(),
                        _ if neck_model.is_some() => neck_model?.1.predict_smoothed(&clip.features),
                        n if n == smooth && given_neck => bp.predict_smoothed(&clip.features),
                        n if n == smooth => crate::model::file::moving_average(
                            &bp_pred,
                            crate::model::file::OUTPUT_SMOOTHING_FRAMES,
                        ),
                        "bp-paper" => bp_paper.as_ref()?.predict(&clip.features),
                        "linear" => linear.as_ref()?.predict(&clip.features),
                        "random" => baselines::random(n, stats.lo, stats.hi, 0, seed),
                        "random-smooth-0.2s" => baselines::random(n, stats.lo, stats.hi, 20, seed),
                        "random-smooth-1s" => baselines::random(n, stats.lo, stats.hi, 100, seed),
                        "still" => vec![stats.mean; n],
                        "wobbler" => baselines::wobbler(&clip.audio, n, seed),
                        n if n.starts_with("hmm-") => {
                            hmm_preds.iter().find(|(name, _)| name == n)?.1.clone()
                        }
                        _ => clip.angles.clone(),
                    })
                };
                let pred = predict(seed).unwrap_or_default();
                let stochastic = matches!(
                    r.name.as_str(),
                    "random" | "random-smooth-0.2s" | "random-smooth-1s" | "wobbler"
                );
                div.push(if stochastic {
                    let other = predict(seed ^ DIVERSITY_SEED).unwrap_or_default();
                    mean_abs_difference(&pred, &other, &clip.valid)
                } else {
                    Some(0.0)
                });
                let s = score(&pred, &reference, seed);
                r.clips.push((clip.name.clone(), s));
                windows
                    .entry(r.name.clone())
                    .or_default()
                    .extend(frechet::window_stats(&pred, &clip.valid));
                r.trajectories.push(pred);
            }
            real_windows.extend(frechet::window_stats(&clip.angles, &clip.valid));
            truth.push((clip.name.clone(), clip.angles.clone(), clip.valid.clone()));
        }
    }
    let real_two_sample: Vec<_> = truth
        .iter()
        .map(|(_, angles, valid)| two_sample::windows(angles, valid))
        .collect();
    for (r, div) in results.iter_mut().zip(&diversity) {
        let clips: Vec<two_sample::ClipWindows> = real_two_sample
            .iter()
            .zip(&r.trajectories)
            .zip(&truth)
            .map(|((real, pred), (_, _, valid))| (real.clone(), two_sample::windows(pred, valid)))
            .collect();
        r.two_sample_auc = two_sample::test(&clips, cfg.seed);
        let per_clip: Vec<Scores> = r.clips.iter().map(|(_, s)| *s).collect();
        r.mean = average(&per_clip);
        r.se = standard_error(&per_clip);
        r.frechet = windows
            .get(&r.name)
            .and_then(|w| frechet::standardised_frechet(w, &real_windows));
        let d: Vec<f64> = div.iter().flatten().copied().collect();
        r.diversity_deg = kinematics::mean(&d);
    }
    let protocol = match cfg.protocol {
        Protocol::ManifestSplit if needs_training => {
            "manifest split, networks trained on the train clips".to_string()
        }
        Protocol::ManifestSplit => "manifest split, given model".to_string(),
        Protocol::Folds(k) if k == n => format!("leave-one-clip-out ({k} folds)"),
        Protocol::Folds(k) => format!("{k}-fold over clips"),
        Protocol::Speakers => format!("leave-one-speaker-out ({} folds)", folds.len()),
        Protocol::Sources => format!("leave-one-source-out ({} folds)", folds.len()),
    };
    Ok(Report {
        protocol,
        clips: truth.len(),
        methods: results,
        truth,
        recognition: if with_hmm {
            hmm_rows::SCHEMES.iter().copied().zip(recognition).collect()
        } else {
            vec![]
        },
        nested: chosen,
    })
}

/// Seed offset of the second sample a stochastic method's diversity is measured with.
const DIVERSITY_SEED: u64 = 0xd1e5_17e5;

/// Mean over valid frames and axes of |a − b|, degrees.
/// The spread between two samples of a method for the same audio: the mean over valid frames
/// of the mean |difference| per axis, degrees (the `diversity_deg` column).
pub fn mean_abs_difference(a: &[Angles], b: &[Angles], valid: &[bool]) -> Option<f64> {
    let d: Vec<f64> = a
        .iter()
        .zip(b)
        .zip(valid)
        .filter(|(_, v)| **v)
        .map(|((x, y), _)| (0..3).map(|k| f64::from((x[k] - y[k]).abs())).sum::<f64>() / 3.0)
        .collect();
    kinematics::mean(&d)
}

/// A stable per-clip seed offset (FNV-1a of the name).
fn hash(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn corpus(groups: &[Option<&str>]) -> Corpus {
        let clips = groups
            .iter()
            .enumerate()
            .map(|(i, g)| {
                let mut c =
                    Clip::synthetic(&format!("c{i}"), vec![[0.0; 42]; 4], vec![[0.0; 3]; 4]);
                c.group = g.map(str::to_string);
                c
            })
            .collect();
        Corpus {
            root: std::path::PathBuf::new(),
            clips,
            has_manifest: true,
        }
    }

    /// Leave-one-source-out: a fold per source, its clips all held out and none trained on.
    #[test]
    fn a_source_is_held_out_whole() {
        let c = corpus(&[Some("grid"), Some("hdtf"), Some("grid"), Some("tv")]);
        let folds =
            leave_one_out(&c, "--by-source", "group", |c| c.group.as_deref()).expect("two sources");
        let names = |v: &[&Clip]| v.iter().map(|c| c.name.clone()).collect::<Vec<_>>();
        let got: Vec<_> = folds
            .iter()
            .map(|(tr, te)| (names(tr), names(te)))
            .collect();
        assert_eq!(
            got,
            [
                (
                    vec!["c1".into(), "c3".into()],
                    vec!["c0".into(), "c2".into()]
                ),
                (
                    vec!["c0".into(), "c2".into(), "c3".into()],
                    vec!["c1".into()]
                ),
                (
                    vec!["c0".into(), "c1".into(), "c2".into()],
                    vec!["c3".into()]
                ),
            ]
        );
        let one = corpus(&[Some("grid"), Some("grid")]);
        let e = leave_one_out(&one, "--by-source", "group", |c| c.group.as_deref());
        assert!(e.is_err_and(|e| e.to_string().contains("at least 2 groups")));
    }
}
