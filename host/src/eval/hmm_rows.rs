//! The trajectory-HMM rows of `nod eval` (the paper's section 2): per fold, the training clips
//! are labelled under each scheme ([`crate::labels`]), one HMM per class is trained
//! ([`crate::hmm::system`]), and each test clip's head motion is generated from the class
//! sequence recognised from its audio (`hmm-<scheme>`) or from its reference classes with
//! durations by forced alignment on the audio (`hmm-<scheme>-true`, the upper bound the paper
//! reports). The insertion penalty is chosen per scheme and fold on training clips
//! ([`INSERTION_PENALTIES`]). Recognition rates: the share of reference units whose frames are
//! mostly recognised as their class, and the share of frames recognised as their unit's class.

use crate::corpus::{Angles, Clip};
use crate::hmm::system::{self, System, TrainingUnit};
use crate::labels::{self, Labelling, Scheme};

/// The schemes, in row order.
pub const SCHEMES: [Scheme; 3] = [Scheme::Hand4, Scheme::Hand6, Scheme::Kmeans8];

/// The paper's recognition rates (units), for the table: 4, 6 and k-means 8 classes.
pub const PAPER_RATES: [(Scheme, f64); 3] = [
    (Scheme::Hand4, 0.5551),
    (Scheme::Hand6, 0.5062),
    (Scheme::Kmeans8, 0.4709),
];

/// The rows' names.
pub fn names() -> Vec<String> {
    SCHEMES
        .iter()
        .flat_map(|s| {
            [
                format!("hmm-{}", s.name()),
                format!("hmm-{}-true", s.name()),
            ]
        })
        .collect()
}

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

    fn add(&mut self, o: &Recognition) {
        self.units += o.units;
        self.units_correct += o.units_correct;
        self.frames += o.frames;
        self.frames_correct += o.frames_correct;
    }
}

/// One fold's trained systems, one per scheme (`None` where labelling or training failed).
pub struct Fold {
    systems: Vec<Option<(Labelling, System)>>,
}

/// Trains every scheme's system on `train`; `progress` hears what could not be trained.
pub fn train_fold(train: &[&Clip], seed: u64, progress: &mut dyn FnMut(&str)) -> Fold {
    let obs: Vec<Vec<Vec<f64>>> = train.iter().map(|c| system::observations(c)).collect();
    let systems = SCHEMES
        .iter()
        .map(|&scheme| {
            let l = match labels::label_clips(train, scheme, seed) {
                Ok(l) => l,
                Err(e) => {
                    progress(&format!("hmm-{}: {e}", scheme.name()));
                    return None;
                }
            };
            let units: Vec<TrainingUnit<'_>> = l
                .units
                .iter()
                .filter_map(|u| {
                    let i = train.iter().position(|c| c.name == u.clip)?;
                    Some(TrainingUnit {
                        obs: &obs[i][u.span.start..u.span.end.min(obs[i].len())],
                        class: &u.class,
                    })
                })
                .collect();
            match system::train(&units, &l.classes) {
                Ok(mut s) => {
                    tune_insertion(&mut s, &l, train, &obs);
                    Some((l, s))
                }
                Err(e) => {
                    progress(&format!("hmm-{}: {e}", scheme.name()));
                    None
                }
            }
        })
        .collect();
    Fold { systems }
}

/// Insertion penalties tried, log units per class entry.
pub const INSERTION_PENALTIES: [f64; 5] = [-20.0, -10.0, -5.0, 0.0, 5.0];

/// Chooses the insertion penalty with the best unit recognition on every fourth training clip
/// (training clips only: the test clips never choose it).
fn tune_insertion(sys: &mut System, l: &Labelling, train: &[&Clip], obs: &[Vec<Vec<f64>>]) {
    let mut best = (f64::MIN, 0.0);
    for &p in &INSERTION_PENALTIES {
        sys.insertion_log = p;
        let mut r = Recognition::default();
        for (i, clip) in train.iter().enumerate().step_by(4) {
            let path = sys.recognise(&obs[i]);
            r.add(&count(sys, &path, &labels::units_of(&[clip], l)));
        }
        let rate = r.unit_rate().unwrap_or(0.0);
        if rate > best.0 {
            best = (rate, p);
        }
    }
    sys.insertion_log = best.1;
}

/// Recognition counts of a recognised path against reference units.
fn count(sys: &System, path: &[(usize, usize)], reference: &[labels::Unit]) -> Recognition {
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

/// One test clip's predictions per row, and its recognition counts per scheme.
pub fn predict(fold: &Fold, clip: &Clip) -> (Vec<(String, Vec<Angles>)>, Vec<Recognition>) {
    let obs = system::observations(clip);
    let mut rows = Vec::new();
    let mut rec = Vec::new();
    for (scheme, trained) in SCHEMES.iter().zip(&fold.systems) {
        let Some((l, sys)) = trained else {
            rec.push(Recognition::default());
            continue;
        };
        let path = sys.recognise(&obs);
        let reference = labels::units_of(&[clip], l);
        let r = count(sys, &path, &reference);
        let mut true_path = path.clone();
        for u in &reference {
            let (a, b) = (u.span.start, u.span.end.min(path.len()));
            let want = sys.classes.iter().position(|c| c == &u.class);
            // The true-label path: the unit's class, its states by forced alignment (the
            // recognised path stays where the class has no model or the unit is too short).
            if a < b
                && let Some(c) = want
                && let Some(states) = sys.align(c, &obs[a..b])
            {
                for (t, s) in states.into_iter().enumerate() {
                    true_path[a + t] = (c, s);
                }
            }
        }
        rows.push((format!("hmm-{}", scheme.name()), sys.generate(&path)));
        rows.push((
            format!("hmm-{}-true", scheme.name()),
            sys.generate(&true_path),
        ));
        rec.push(r);
    }
    (rows, rec)
}

/// Adds one clip's counts to the totals.
pub fn add(totals: &mut [Recognition], clip: &[Recognition]) {
    for (t, c) in totals.iter_mut().zip(clip) {
        t.add(c);
    }
}
