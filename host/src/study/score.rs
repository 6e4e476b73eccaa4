//! Unblinding and scoring: raters who fail an attention check are dropped (and said why), then
//! per method the mean opinion score on both scales with a 95 % bootstrap interval over raters
//! and clips, and Wilcoxon signed-rank tests between every two methods (paired by rater and
//! clip), Holm-corrected over all pairs of a scale.

use super::answers::Answers;
use super::stats::{self, Cells};
use super::{Key, Kind};
use serde::Serialize;

/// The most the two ratings of a repeated video may differ on the naturalness scale.
pub const REPEAT_TOLERANCE: u8 = 1;

/// Bootstrap resamples for each interval.
pub const RESAMPLES: usize = 10_000;

/// The two scales.
pub const SCALES: [&str; 2] = ["natural", "sync"];

/// A rater left out, and why.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Dropped {
    /// The rater (1-based).
    pub rater: usize,
    /// Which check failed, in words.
    pub reason: String,
}

/// One method's scores.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MethodScore {
    /// The method.
    pub method: String,
    /// Ratings that went in (per scale the same).
    pub ratings: usize,
    /// Mean opinion score per scale.
    pub mos: [f64; 2],
    /// 95 % interval per scale.
    pub ci: [(f64, f64); 2],
}

/// A test between two methods on one scale.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Pair {
    /// The scale ([`SCALES`]).
    pub scale: &'static str,
    /// First method.
    pub a: String,
    /// Second method.
    pub b: String,
    /// Pairs that differ.
    pub n: usize,
    /// The signed-rank statistic (the smaller rank sum).
    pub statistic: f64,
    /// Two-sided p.
    pub p: f64,
    /// Holm-adjusted p over the scale's pairs.
    pub p_holm: f64,
}

/// The outcome.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scores {
    /// The study's id.
    pub study: String,
    /// Raters whose answers were scored.
    pub raters: Vec<usize>,
    /// Raters left out.
    pub dropped: Vec<Dropped>,
    /// Per method, in the study's order.
    pub methods: Vec<MethodScore>,
    /// Every two methods, per scale.
    pub pairs: Vec<Pair>,
}

/// Why a rater fails the attention checks (`None`: they pass).
fn attention(key: &Key, a: &Answers) -> Option<String> {
    let rating = |kind: Kind, clip: usize, method: usize| {
        a.answers.iter().find(|x| {
            key.video(&x.code)
                .is_some_and(|v| v.kind == kind && v.clip == clip && v.method == method)
        })
    };
    for v in &key.videos {
        let (Some(shown), Some(original)) = (
            rating(v.kind, v.clip, v.method),
            rating(Kind::Rated, v.clip, v.method),
        ) else {
            continue;
        };
        match v.kind {
            Kind::Repeat if shown.natural.abs_diff(original.natural) > REPEAT_TOLERANCE => {
                return Some(format!(
                    "rated the same video {} and {} for naturalness (more than {REPEAT_TOLERANCE} apart)",
                    original.natural, shown.natural
                ));
            }
            Kind::OffSync if shown.sync >= original.sync => {
                return Some(format!(
                    "rated a motion played backwards {} for moving with the voice, not below \
                     the same motion played forwards ({})",
                    shown.sync, original.sync
                ));
            }
            _ => {}
        }
    }
    None
}

/// Scores `answers` (each already checked against `key`); `seed` seeds the bootstrap.
pub fn score(key: &Key, answers: &[Answers], seed: u64) -> Result<Scores, super::StudyError> {
    let mut seen = std::collections::HashSet::new();
    if let Some(a) = answers.iter().find(|a| !seen.insert(a.rater)) {
        return Err(super::StudyError::Design(format!(
            "two answer files of rater {}: keep one",
            a.rater
        )));
    }
    let mut kept: Vec<&Answers> = Vec::new();
    let mut dropped = Vec::new();
    for a in answers {
        match attention(key, a) {
            Some(reason) => dropped.push(Dropped {
                rater: a.rater,
                reason,
            }),
            None => kept.push(a),
        }
    }
    kept.sort_by_key(|a| a.rater);
    let rated = key.rated_clips();
    // cells[method][scale][rater][clip]
    let cells: Vec<[Cells; 2]> = (0..key.methods.len())
        .map(|m| {
            std::array::from_fn(|s| {
                kept.iter()
                    .map(|a| {
                        (rated.iter().copied())
                            .map(|c| {
                                a.answers
                                    .iter()
                                    .find(|x| {
                                        key.video(&x.code).is_some_and(|v| {
                                            v.kind == Kind::Rated && v.clip == c && v.method == m
                                        })
                                    })
                                    .map(|x| f64::from([x.natural, x.sync][s]))
                            })
                            .collect()
                    })
                    .collect()
            })
        })
        .collect();
    let methods = (key.methods.iter().zip(&cells).enumerate())
        .map(|(m, (name, c))| MethodScore {
            method: name.clone(),
            ratings: c[0].iter().flatten().flatten().count(),
            mos: std::array::from_fn(|s| stats::mean(&c[s]).unwrap_or(f64::NAN)),
            ci: std::array::from_fn(|s| {
                stats::bootstrap_ci(&c[s], 0.95, RESAMPLES, seed ^ (m as u64 * 2 + s as u64))
                    .unwrap_or((f64::NAN, f64::NAN))
            }),
        })
        .collect();
    let mut pairs = Vec::new();
    for (s, scale) in SCALES.iter().enumerate() {
        let first = pairs.len();
        for a in 0..key.methods.len() {
            for b in a + 1..key.methods.len() {
                let (mut x, mut y) = (Vec::new(), Vec::new());
                for (ra, rb) in cells[a][s].iter().zip(&cells[b][s]) {
                    for (va, vb) in ra.iter().zip(rb) {
                        if let (Some(va), Some(vb)) = (va, vb) {
                            x.push(*va);
                            y.push(*vb);
                        }
                    }
                }
                let w = stats::wilcoxon(&x, &y);
                pairs.push(Pair {
                    scale,
                    a: key.methods[a].clone(),
                    b: key.methods[b].clone(),
                    n: w.n,
                    statistic: w.statistic,
                    p: w.p,
                    p_holm: 0.0,
                });
            }
        }
        let p: Vec<f64> = pairs[first..].iter().map(|x| x.p).collect();
        for (pair, adj) in pairs[first..].iter_mut().zip(stats::holm(&p)) {
            pair.p_holm = adj;
        }
    }
    Ok(Scores {
        study: key.study.clone(),
        raters: kept.iter().map(|a| a.rater).collect(),
        dropped,
        methods,
        pairs,
    })
}
