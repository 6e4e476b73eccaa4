//! What each method of a study moves the head with, for one clip: the same names as `nod
//! eval`'s rows, degrees at the clip's 100 Hz frames.

use super::StudyError;
use crate::corpus::{Angles, Clip, Corpus};
use crate::eval::{baselines, hmm_rows};
use crate::model::{Bundled, Predictor};

/// The methods a study can show.
pub const METHODS: [&str; 12] = [
    "real",
    "default",
    "live",
    "paper",
    "wobbler",
    "random",
    "random-smooth-0.2s",
    "random-smooth-1s",
    "still",
    "hmm-hand4",
    "hmm-hand6",
    "hmm-kmeans8",
];

/// The methods' motion sources, ready to run on any clip of the corpus.
pub struct Sources {
    default: Predictor,
    live: Predictor,
    paper: Predictor,
    hmm: Option<hmm_rows::Fold>,
    lo: Angles,
    hi: Angles,
    seed: u64,
}

/// `methods` checked: known, each once.
pub fn check(methods: &[String]) -> Result<(), StudyError> {
    for (i, m) in methods.iter().enumerate() {
        if !METHODS.contains(&m.as_str()) {
            return Err(StudyError::Design(format!(
                "unknown method `{m}`: one of {}",
                METHODS.join(", ")
            )));
        }
        if methods[..i].contains(m) {
            return Err(StudyError::Design(format!("method `{m}` is named twice")));
        }
    }
    Ok(())
}

impl Sources {
    /// Sources for `methods` on `corpus`. The HMM systems are trained on the clips not in
    /// `study_clips` (none of the study's sentences seen in training); the random baselines
    /// move within the range of the corpus's real motion.
    pub fn new(
        corpus: &Corpus,
        study_clips: &[usize],
        methods: &[String],
        seed: u64,
    ) -> Result<Self, StudyError> {
        check(methods)?;
        let model = |b: Bundled| {
            b.model()
                .map(Predictor::Network)
                .map_err(|e| StudyError::Design(e.to_string()))
        };
        let hmm = if methods.iter().any(|m| m.starts_with("hmm-")) {
            let train: Vec<&Clip> = (corpus.clips.iter().enumerate())
                .filter(|(i, _)| !study_clips.contains(i))
                .map(|(_, c)| c)
                .collect();
            if train.is_empty() {
                return Err(StudyError::Design(
                    "the hmm methods are trained on the corpus's clips outside the study: \
                     none are left (use fewer --clips)"
                        .into(),
                ));
            }
            Some(hmm_rows::train_fold(&train, seed, &mut |_| {}))
        } else {
            None
        };
        let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
        for c in &corpus.clips {
            for (a, _) in c.angles.iter().zip(&c.valid).filter(|(_, v)| **v) {
                for k in 0..3 {
                    lo[k] = lo[k].min(a[k]);
                    hi[k] = hi[k].max(a[k]);
                }
            }
        }
        Ok(Self {
            default: model(Bundled::Default)?,
            live: model(Bundled::Live)?,
            paper: model(Bundled::Paper)?,
            hmm,
            lo,
            hi,
            seed,
        })
    }

    /// `method`'s angles for `clip`, one per frame of the clip (the real motion's untracked
    /// frames NaN: the shaper holds the last good pose through them).
    pub fn motion(&self, method: &str, clip: &Clip) -> Result<Vec<Angles>, StudyError> {
        let n = clip.angles.len();
        let predict = |p: &Predictor| -> Result<Vec<Angles>, StudyError> {
            let t = crate::pipeline::predict(p, &clip.audio)
                .map_err(|e| StudyError::Design(format!("clip {}: {e}", clip.name)))?;
            Ok(t.angles)
        };
        let seed = self.seed;
        let mut out = match method {
            "real" => (clip.angles.iter().zip(&clip.valid))
                .map(|(a, v)| if *v { *a } else { [f32::NAN; 3] })
                .collect(),
            "default" => predict(&self.default)?,
            "live" => predict(&self.live)?,
            "paper" => predict(&self.paper)?,
            "wobbler" => baselines::wobbler(&clip.audio, n, seed),
            "random" => baselines::random(n, self.lo, self.hi, 0, seed),
            "random-smooth-0.2s" => baselines::random(n, self.lo, self.hi, 20, seed),
            "random-smooth-1s" => baselines::random(n, self.lo, self.hi, 100, seed),
            "still" => vec![[0.0; 3]; n],
            m if m.starts_with("hmm-") => {
                let fold = self.hmm.as_ref().ok_or_else(|| {
                    StudyError::Design(format!("{m}: no HMM systems were trained"))
                })?;
                let (rows, _) = hmm_rows::predict(fold, clip);
                rows.into_iter()
                    .find(|(name, _)| name == m)
                    .map(|(_, a)| a)
                    .ok_or_else(|| {
                        StudyError::Design(format!("{m}: its system could not be trained"))
                    })?
            }
            m => return Err(StudyError::Design(format!("unknown method `{m}`"))),
        };
        // A front end may differ from the corpus's by a frame at the end: the last one holds.
        let last = out.last().copied().unwrap_or([0.0; 3]);
        out.resize(n, last);
        Ok(out)
    }
}
