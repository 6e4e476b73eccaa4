//! The trajectory-HMM rows of `nod eval` (the paper's section 2): per fold, the training clips
//! are labelled under each scheme ([`crate::labels`]), one HMM per class is trained
//! ([`crate::hmm::system`]), and each test clip's head motion is generated from the class
//! sequence recognised from its audio (`hmm-<scheme>`) or from its reference classes with
//! durations by forced alignment on the audio (`hmm-<scheme>-true`, the upper bound the paper
//! reports). Training, the insertion penalty (chosen per scheme and fold on training clips) and
//! the recognition rates: [`crate::hmm::corpus`].

use crate::corpus::{Angles, Clip};
use crate::hmm::corpus::{self, Recognition, count};
use crate::hmm::system::{self, System};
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

/// One fold's trained systems, one per scheme (`None` where labelling or training failed).
pub struct Fold {
    systems: Vec<Option<(Labelling, System)>>,
}

/// Trains every scheme's system on `train`; `progress` hears what could not be trained.
pub fn train_fold(train: &[&Clip], seed: u64, progress: &mut dyn FnMut(&str)) -> Fold {
    let obs: Vec<Vec<Vec<f64>>> = train.iter().map(|c| system::observations(c)).collect();
    let systems = SCHEMES
        .iter()
        .map(
            |&scheme| match corpus::train_scheme(train, &obs, scheme, seed) {
                Ok(t) => Some((t.labelling, t.system)),
                Err(e) => {
                    progress(&format!("hmm-{}: {e}", scheme.name()));
                    None
                }
            },
        )
        .collect();
    Fold { systems }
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
