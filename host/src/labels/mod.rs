//! Head-motion classes: labelling a corpus's head motion into units of a class, as the paper's
//! trajectory-HMM systems need. The paper's classes were hand-labelled; nod's come from the
//! documented rules in [`rules`] and [`segment`] (hand4, hand6) or from k-means of head poses
//! ([`kmeans`]), and are named as approximations of the paper's.

pub mod kmeans;
pub mod rules;
pub mod segment;

use crate::corpus::{Angles, Clip, Corpus};
use crate::eval::kinematics::STEP;
use crate::features::frame_time_s;

/// A labelling scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scheme {
    /// V, ∞, /, P (after Graf et al.).
    Hand4,
    /// ZZ, UZ, ZU, DZ, UU, PA.
    Hand6,
    /// Eight k-means clusters of head poses.
    Kmeans8,
}

impl Scheme {
    /// Its name, as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Hand4 => "hand4",
            Self::Hand6 => "hand6",
            Self::Kmeans8 => "kmeans8",
        }
    }
}

/// Clusters of [`Scheme::Kmeans8`].
pub const KMEANS_CLASSES: usize = 8;
/// Shortest run of one k-means class that makes a unit, seconds (shorter runs join the one
/// before: a pose passed through is not a pose held).
pub const MIN_POSE_RUN_S: f64 = 0.2;

/// One unit of a clip's head motion.
#[derive(Debug, Clone, PartialEq)]
pub struct Unit {
    /// The clip.
    pub clip: String,
    /// Frames `start..end` of the clip's 100 Hz grid.
    pub span: segment::Span,
    /// Start, seconds (the first frame's time).
    pub start_s: f64,
    /// End, seconds (the last frame's time plus one frame).
    pub end_s: f64,
    /// Its class.
    pub class: String,
}

/// A corpus labelled under one scheme.
#[derive(Debug, Clone)]
pub struct Labelling {
    /// The scheme.
    pub scheme: Scheme,
    /// The units, clip by clip in corpus order.
    pub units: Vec<Unit>,
    /// The class names in the scheme's order.
    pub classes: Vec<String>,
    /// k-means: the centroid of each class, degrees (pitch, yaw, roll).
    pub centroids: Vec<[f64; 3]>,
}

/// Why a corpus could not be labelled.
#[derive(Debug, thiserror::Error)]
pub enum LabelError {
    /// No clip has enough tracked head motion.
    #[error("no clip has tracked head motion to label")]
    NoMotion,
    /// k-means needs at least as many distinct poses as classes.
    #[error(
        "k-means of {KMEANS_CLASSES} classes needs {KMEANS_CLASSES} distinct head poses; the corpus has {0}"
    )]
    TooFewPoses(usize),
}

fn unit(clip: &str, span: segment::Span, class: &str) -> Unit {
    Unit {
        clip: clip.to_string(),
        span,
        start_s: frame_time_s(span.start as u64),
        end_s: frame_time_s(span.end as u64 - 1) + 0.01,
        class: class.to_string(),
    }
}

/// Labels every clip of `corpus` under `scheme` (`seed`: the k-means++ seeding).
pub fn label(corpus: &Corpus, scheme: Scheme, seed: u64) -> Result<Labelling, LabelError> {
    let clips: Vec<&Clip> = corpus.clips.iter().collect();
    label_clips(&clips, scheme, seed)
}

/// Labels `clips` under `scheme`; k-means is fitted on these clips.
pub fn label_clips(clips: &[&Clip], scheme: Scheme, seed: u64) -> Result<Labelling, LabelError> {
    let mut centroids = Vec::new();
    if scheme == Scheme::Kmeans8 {
        let poses: Vec<[f64; 3]> = clips
            .iter()
            .flat_map(|c| samples(&c.angles, &c.valid).map(|(_, p)| p))
            .collect();
        let init = kmeans::seed_plus_plus(&poses, KMEANS_CLASSES, seed);
        if init.len() < KMEANS_CLASSES {
            return Err(if poses.is_empty() {
                LabelError::NoMotion
            } else {
                LabelError::TooFewPoses(init.len())
            });
        }
        let (mut c, _) = kmeans::lloyd(&poses, &init);
        // Named in a fixed order (by pitch, then yaw), whatever the seeding found first.
        c.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
        centroids = c;
    }
    let classes = match scheme {
        Scheme::Hand4 => rules::HAND4.iter().map(|s| s.to_string()).collect(),
        Scheme::Hand6 => rules::HAND6.iter().map(|s| s.to_string()).collect(),
        Scheme::Kmeans8 => (1..=KMEANS_CLASSES).map(|i| format!("k{i}")).collect(),
    };
    let mut l = Labelling {
        scheme,
        units: vec![],
        classes,
        centroids,
    };
    l.units = units_of(clips, &l);
    if l.units.is_empty() {
        return Err(LabelError::NoMotion);
    }
    Ok(l)
}

/// The units of `clips` under an existing labelling's scheme (and its k-means centroids): how
/// test clips are labelled with what was fitted on training clips.
pub fn units_of(clips: &[&Clip], fitted: &Labelling) -> Vec<Unit> {
    let mut units = Vec::new();
    for c in clips {
        match fitted.scheme {
            Scheme::Hand4 | Scheme::Hand6 => {
                let mut pitch: Vec<f64> = c
                    .angles
                    .iter()
                    .zip(&c.valid)
                    .filter(|(_, v)| **v)
                    .map(|(a, _)| f64::from(a[0]))
                    .collect();
                pitch.sort_by(f64::total_cmp);
                let median = pitch.get(pitch.len() / 2).copied().unwrap_or(0.0);
                for span in segment::segment(&c.angles, &c.valid) {
                    let x = &c.angles[span.start..span.end];
                    let class = match fitted.scheme {
                        Scheme::Hand4 => rules::hand4(x),
                        _ => rules::hand6(x, median),
                    };
                    units.push(unit(&c.name, span, class));
                }
            }
            Scheme::Kmeans8 => {
                for (span, class) in pose_runs(&c.angles, &c.valid, &fitted.centroids) {
                    units.push(unit(&c.name, span, &format!("k{}", class + 1)));
                }
            }
        }
    }
    units
}

/// The valid 25 Hz samples of a clip: (frame, pose).
fn samples<'a>(
    angles: &'a [Angles],
    valid: &'a [bool],
) -> impl Iterator<Item = (usize, [f64; 3])> + 'a {
    (0..angles.len().min(valid.len()))
        .step_by(STEP)
        .filter(|&i| valid[i])
        .map(|i| (i, std::array::from_fn(|k| f64::from(angles[i][k]))))
}

/// Runs of one nearest centroid over the valid samples (a lost stretch ends a run); runs shorter
/// than [`MIN_POSE_RUN_S`] join the run before them (the first joins the next).
fn pose_runs(
    angles: &[Angles],
    valid: &[bool],
    centroids: &[[f64; 3]],
) -> Vec<(segment::Span, usize)> {
    let n = angles.len().min(valid.len());
    let mut runs: Vec<(segment::Span, usize)> = Vec::new();
    for (i, p) in samples(angles, valid) {
        let class = kmeans::nearest(&p, centroids);
        let end = (i + STEP).min(n);
        match runs.last_mut() {
            Some((span, c)) if *c == class && span.end == i => span.end = end,
            _ => runs.push((segment::Span { start: i, end }, class)),
        }
    }
    let min = (MIN_POSE_RUN_S * 100.0) as usize;
    let mut merged: Vec<(segment::Span, usize)> = Vec::new();
    for (span, class) in runs {
        match merged.last_mut() {
            // Contiguous and too short on either side: one unit, the longer run's class.
            Some((prev, pc))
                if prev.end == span.start
                    && (span.end - span.start < min || prev.end - prev.start < min) =>
            {
                if span.end - span.start > prev.end - prev.start {
                    *pc = class;
                }
                prev.end = span.end;
            }
            _ => merged.push((span, class)),
        }
    }
    merged
}

/// Units and seconds per class, in the scheme's class order.
pub fn histogram(l: &Labelling) -> Vec<(String, usize, f64)> {
    l.classes
        .iter()
        .map(|c| {
            let of: Vec<&Unit> = l.units.iter().filter(|u| &u.class == c).collect();
            (
                c.clone(),
                of.len(),
                of.iter().map(|u| u.end_s - u.start_s).sum(),
            )
        })
        .collect()
}

/// Writes the units as CSV: `clip,start_s,end_s,class` (quoted where a clip name needs it).
pub fn write_csv(l: &Labelling, out: &mut dyn std::io::Write) -> Result<(), csv::Error> {
    let mut w = csv::Writer::from_writer(out);
    w.write_record(["clip", "start_s", "end_s", "class"])?;
    for u in &l.units {
        w.write_record([
            u.clip.as_str(),
            &format!("{:.3}", u.start_s),
            &format!("{:.3}", u.end_s),
            u.class.as_str(),
        ])?;
    }
    w.flush()?;
    Ok(())
}
