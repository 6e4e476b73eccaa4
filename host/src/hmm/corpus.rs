//! Training a scheme's trajectory-HMM system on labelled clips, as `nod train --method hmm-…`
//! and every fold of `nod eval` do: the clips are labelled under the scheme
//! ([`crate::labels`]; k-means fitted on these clips only), one HMM per class is trained
//! ([`super::system::train`]), and the insertion penalty is chosen on every fourth of these
//! clips ([`INSERTION_PENALTIES`]). Recognition rates: the share of reference units whose
//! frames are mostly recognised as their class, and the share of frames recognised as their
//! unit's class.

use super::parallel_map;
use super::system::{self, System, SystemError, TrainingClip};
use crate::corpus::Clip;
use crate::labels::{self, LabelError, Labelling, Scheme};

/// Recognition counts, summed over test clips.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Recognition {
    /// Reference units.
    pub units: usize,
    /// Reference units mostly recognised as their class.
    pub units_correct: usize,
    /// Frames inside reference units.
    pub frames: usize,
    /// Of those, recognised as their unit's class.
    pub frames_correct: usize,
}

impl Recognition {
    /// Units correctly recognised, 0..1.
    pub fn unit_rate(&self) -> Option<f64> {
        (self.units > 0).then(|| self.units_correct as f64 / self.units as f64)
    }

    /// Frames correctly recognised, 0..1.
    pub fn frame_rate(&self) -> Option<f64> {
        (self.frames > 0).then(|| self.frames_correct as f64 / self.frames as f64)
    }

    /// Adds another's counts.
    pub fn add(&mut self, o: &Recognition) {
        self.units += o.units;
        self.units_correct += o.units_correct;
        self.frames += o.frames;
        self.frames_correct += o.frames_correct;
    }
}

/// A scheme's trained system and the labelling it was trained on.
pub struct TrainedScheme {
    /// The training clips' labelling (its k-means centroids label new clips).
    pub labelling: Labelling,
    /// The class models.
    pub system: System,
}

/// Why a scheme could not be trained.
#[derive(Debug, thiserror::Error)]
pub enum SchemeError {
    /// Labelling the clips.
    #[error(transparent)]
    Labels(#[from] LabelError),
    /// Training the models.
    #[error(transparent)]
    System(#[from] SystemError),
}

/// Trains `scheme`'s system on `train` (`obs`: each clip's [`system::observations`]).
pub fn train_scheme(
    train: &[&Clip],
    obs: &[Vec<Vec<f64>>],
    scheme: Scheme,
    seed: u64,
) -> Result<TrainedScheme, SchemeError> {
    let l = labels::label_clips(train, scheme, seed)?;
    let clips: Vec<TrainingClip<'_>> = train
        .iter()
        .zip(obs)
        .map(|(c, o)| TrainingClip {
            obs: o,
            units: (l.units.iter())
                .filter(|u| u.clip == c.name)
                .map(|u| (u.span, u.class.as_str()))
                .collect(),
        })
        .collect();
    let mut system = system::train(&clips, &l.classes)?;
    tune_insertion(&mut system, &l, train, obs);
    Ok(TrainedScheme {
        labelling: l,
        system,
    })
}

/// Insertion penalties tried, log units per class entry.
pub const INSERTION_PENALTIES: [f64; 5] = [-20.0, -10.0, -5.0, 0.0, 5.0];

/// Chooses the insertion penalty with the best unit recognition on every fourth training clip
/// (training clips only: the test clips never choose it).
fn tune_insertion(sys: &mut System, l: &Labelling, train: &[&Clip], obs: &[Vec<Vec<f64>>]) {
    let mut best = (f64::MIN, 0.0);
    // Every fourth clip with its units (already labelled: the training clips are in `l`).
    let tuning: Vec<(usize, Vec<labels::Unit>)> = (0..train.len())
        .step_by(4)
        .map(|i| {
            let units = (l.units.iter())
                .filter(|u| u.clip == train[i].name)
                .cloned()
                .collect();
            (i, units)
        })
        .collect();
    for &p in &INSERTION_PENALTIES {
        sys.insertion_log = p;
        let sys = &*sys;
        let mut r = Recognition::default();
        for c in parallel_map(&tuning, |(i, units)| {
            count(sys, &sys.recognise(&obs[*i]), units)
        }) {
            r.add(&c);
        }
        let rate = r.unit_rate().unwrap_or(0.0);
        if rate > best.0 {
            best = (rate, p);
        }
    }
    sys.insertion_log = best.1;
}

/// Recognition counts of a recognised path against reference units.
pub fn count(sys: &System, path: &[(usize, usize)], reference: &[labels::Unit]) -> Recognition {
    let mut r = Recognition::default();
    for u in reference {
        let (a, b) = (u.span.start, u.span.end.min(path.len()));
        if a >= b {
            continue;
        }
        let want = sys.classes.iter().position(|c| c == &u.class);
        let hits = path[a..b].iter().filter(|(c, _)| Some(*c) == want).count();
        r.units += 1;
        r.units_correct += usize::from(2 * hits > b - a);
        r.frames += b - a;
        r.frames_correct += hits;
    }
    r
}
