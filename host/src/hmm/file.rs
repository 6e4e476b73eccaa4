//! Trajectory-HMM model files (`nod train --method hmm-…`): versioned, self-describing JSON like
//! the network's, with its own format name, so neither kind can be mistaken for the other.
//!
//! A file holds the feature configuration, the labelling the classes came from (scheme,
//! segmentation and rule thresholds, k-means centroids), the class models (per state: the
//! probability of staying, the means and variances of the 42 audio and 9 head dimensions), the
//! insertion penalty, the training provenance and a CRC-64 of all of it. Loading checks every
//! field before the model is used.

use super::Hmm;
use super::corpus::TrainedScheme;
use super::system::{self, DIM, HEAD_DIM, STATES, System};
use crate::corpus::Angles;
use crate::features::{FEATURE_DIM, FeatureConfig};
use crate::labels::{self, Scheme, rules, segment};
use crate::model::ModelError;
use crate::model::envelope::{parse_envelope, read_text, verify_checksum, with_checksum};
use std::path::Path;

/// The `format` field of a trajectory-HMM model file.
pub const FORMAT: &str = "nod-hmm";
/// The version this build reads and writes.
pub const VERSION: u32 = 1;
/// Most classes a file may declare (the schemes have 4, 6 and 8).
pub const MAX_CLASSES: usize = 64;
/// Largest magnitude of a mean or a variance in a file.
pub const MAX_PARAMETER: f64 = 1e6;
/// Largest magnitude of the insertion penalty, log units (its exponential must stay finite;
/// training tries −20 to +5).
pub const MAX_INSERTION_LOG: f64 = 100.0;
/// Smallest variance in a file (training floors variances there too), so that every
/// log-density stays finite.
pub const MIN_VARIANCE: f64 = 1e-12;

/// The rules the classes were labelled by, as this build applied them (a record for the
/// reader; prediction needs only the models).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabelRules {
    /// The scheme: hand4, hand6 or kmeans8.
    pub scheme: String,
    /// Unit boundaries: speed below this, °/s.
    pub low_speed_deg_s: f64,
    /// Shortest unit, s.
    pub min_unit_s: f64,
    /// Longest unit, s.
    pub max_unit_s: f64,
    /// Displacement or range that counts as clear motion, °.
    pub clear_motion_deg: f64,
    /// Peak speed of a quick move, °/s.
    pub quick_deg_s: f64,
    /// Share of the largest displacement within which a unit has returned.
    pub return_fraction: f64,
    /// Overshoot past the start, °.
    pub overshoot_deg: f64,
    /// Range of a large nod or shake, °.
    pub large_deg: f64,
    /// Head back from the clip's median pitch, °.
    pub head_back_deg: f64,
    /// Shortest run of one k-means class, s.
    pub min_pose_run_s: f64,
    /// k-means: each class's pose (pitch, yaw, roll), °.
    pub centroids_deg: Vec<[f64; 3]>,
}

impl LabelRules {
    fn of(scheme: Scheme, centroids: &[[f64; 3]]) -> Self {
        Self {
            scheme: scheme.name().into(),
            low_speed_deg_s: segment::LOW_SPEED_DEG_S,
            min_unit_s: segment::MIN_UNIT_S,
            max_unit_s: segment::MAX_UNIT_S,
            clear_motion_deg: rules::CLEAR_MOTION_DEG,
            quick_deg_s: rules::QUICK_DEG_S,
            return_fraction: rules::RETURN_FRACTION,
            overshoot_deg: rules::OVERSHOOT_DEG,
            large_deg: rules::LARGE_DEG,
            head_back_deg: rules::HEAD_BACK_DEG,
            min_pose_run_s: labels::MIN_POSE_RUN_S,
            centroids_deg: centroids.to_vec(),
        }
    }
}

/// Where an HMM model came from.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HmmProvenance {
    /// Corpus directory as given.
    pub corpus: String,
    /// Clips trained on.
    pub clips: Vec<String>,
    /// The command line that trained it.
    pub command: String,
    /// Seed (k-means++).
    pub seed: u64,
    /// Units trained on.
    pub units: usize,
    /// Units left out for being shorter than a class model.
    pub skipped_units: usize,
    /// Training stretches' log-likelihood before each embedded pass.
    pub embedded_log_likelihood: Vec<f64>,
}

#[derive(serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct ClassFile {
    name: String,
    /// Per state, the probability of staying (the rest moves on; from the last state: leaves).
    stay: Vec<f64>,
    means: Vec<Vec<f64>>,
    vars: Vec<Vec<f64>>,
}

#[derive(serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct FileV1 {
    format: String,
    version: u32,
    features: FeatureConfig,
    labels: LabelRules,
    /// What each observation holds, for the reader.
    observation: String,
    states: usize,
    insertion_log: f64,
    classes: Vec<ClassFile>,
    training: HmmProvenance,
    #[serde(default, skip_serializing, rename = "checksum_crc64")]
    _checksum_crc64: String,
}

const OBSERVATION: &str = "42 audio features (the model's feature configuration), then the \
    head stream: pitch, yaw, roll (degrees, each clip's mean removed), their deltas and \
    delta-deltas (windows [-1/2, 0, 1/2] and [1, -2, 1]); recognition weights the head stream 0";

/// A trained trajectory-HMM model, ready to predict.
#[derive(Debug, Clone)]
pub struct HmmModel {
    /// The features it expects.
    pub features: FeatureConfig,
    /// How its classes were labelled.
    pub labels: LabelRules,
    /// The class models and insertion penalty.
    pub system: System,
    /// Provenance.
    pub training: HmmProvenance,
}

impl HmmModel {
    /// Wraps a scheme trained on `clips` of `corpus` (`command`: the command line that did it).
    pub fn from_trained(
        features: &FeatureConfig,
        trained: TrainedScheme,
        corpus: &str,
        clips: Vec<String>,
        command: &str,
        seed: u64,
    ) -> Self {
        let (l, system) = (trained.labelling, trained.system);
        Self {
            features: features.clone(),
            labels: LabelRules::of(l.scheme, &l.centroids),
            training: HmmProvenance {
                corpus: corpus.into(),
                clips,
                command: command.into(),
                seed,
                units: l.units.len() - system.skipped_units,
                skipped_units: system.skipped_units,
                embedded_log_likelihood: system.embedded_log_likelihood.clone(),
            },
            system,
        }
    }

    /// Head angles (degrees, pitch/yaw/roll) for each feature frame: the class sequence
    /// recognised over the whole input, then MLPG.
    pub fn predict(&self, features: &[[f32; FEATURE_DIM]]) -> Vec<Angles> {
        let obs = system::audio_observations(features);
        let path = self.system.recognise(&obs);
        if path.len() != features.len() {
            // No path at all: loading's checks keep every density and transition finite, so
            // this is an empty input.
            return vec![[0.0; 3]; features.len()];
        }
        self.system.generate(&path)
    }

    /// Writes the model atomically.
    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        let io = |error| ModelError::Io {
            path: path.to_path_buf(),
            error,
        };
        let classes = (self.system.classes.iter())
            .zip(&self.system.models)
            .map(|(name, m)| ClassFile {
                name: name.clone(),
                stay: (0..m.states()).map(|s| m.trans[s][s]).collect(),
                means: m.means.clone(),
                vars: m.vars.clone(),
            })
            .collect();
        let file = FileV1 {
            format: FORMAT.into(),
            version: VERSION,
            features: self.features.clone(),
            labels: self.labels.clone(),
            observation: OBSERVATION.into(),
            states: STATES,
            insertion_log: self.system.insertion_log,
            classes,
            training: self.training.clone(),
            _checksum_crc64: String::new(),
        };
        let text = with_checksum(&file).map_err(|e| io(std::io::Error::other(e)))?;
        crate::files::AtomicFile::write_whole(path, text.as_bytes()).map_err(|e| io(e.error))
    }

    /// Reads and checks a model file.
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        Self::from_json(&read_text(path)?, path)
    }

    /// Parses and checks model JSON (`path` only names it in errors).
    pub fn from_json(text: &str, path: &Path) -> Result<Self, ModelError> {
        let value = parse_envelope(text, path, FORMAT, VERSION)?;
        let checksum = verify_checksum(&value, path);
        let file: FileV1 = serde_json::from_value(value).map_err(|e| ModelError::Parse {
            path: path.to_path_buf(),
            detail: e.to_string(),
        })?;
        checksum?;
        let invalid = |detail: String| ModelError::Invalid {
            path: path.to_path_buf(),
            detail,
        };
        file.features
            .validate()
            .map_err(|e| invalid(format!("feature configuration: {e}")))?;
        let system = checked_system(&file).map_err(invalid)?;
        Ok(Self {
            features: file.features,
            labels: file.labels,
            system,
            training: file.training,
        })
    }
}

/// The class models of a parsed file, every field checked.
fn checked_system(file: &FileV1) -> Result<System, String> {
    if file.states != STATES {
        return Err(format!(
            "states = {}: this build's class models have {STATES}",
            file.states
        ));
    }
    if !(1..=MAX_CLASSES).contains(&file.classes.len()) {
        return Err(format!(
            "{} classes: a model has 1..={MAX_CLASSES}",
            file.classes.len()
        ));
    }
    if !(file.insertion_log.is_finite() && file.insertion_log.abs() <= MAX_INSERTION_LOG) {
        return Err(format!(
            "insertion_log = {} is outside ±{MAX_INSERTION_LOG}",
            file.insertion_log
        ));
    }
    let mut models = Vec::new();
    for c in &file.classes {
        let at = |what: &str| format!("class {:?}: {what}", c.name);
        if c.name.is_empty() || file.classes.iter().filter(|o| o.name == c.name).count() > 1 {
            return Err(at("the name is empty or repeated"));
        }
        if c.stay.len() != STATES || c.means.len() != STATES || c.vars.len() != STATES {
            return Err(at(&format!(
                "stay, means and vars need {STATES} states each"
            )));
        }
        if let Some(s) = c.stay.iter().position(|p| !(0.0..1.0).contains(p)) {
            return Err(at(&format!("stay[{s}] = {} is outside 0..1", c.stay[s])));
        }
        for (s, (m, v)) in c.means.iter().zip(&c.vars).enumerate() {
            if m.len() != DIM || v.len() != DIM {
                return Err(at(&format!(
                    "state {s} has {} means and {} variances, not {DIM} ({FEATURE_DIM} audio + {HEAD_DIM} head)",
                    m.len(),
                    v.len()
                )));
            }
            if let Some(d) = m.iter().position(|x| x.is_nan() || x.abs() > MAX_PARAMETER) {
                return Err(at(&format!(
                    "state {s} mean {d} = {} is outside ±{MAX_PARAMETER}",
                    m[d]
                )));
            }
            if let Some(d) = v
                .iter()
                .position(|x| x.is_nan() || *x <= 0.0 || *x > MAX_PARAMETER)
            {
                return Err(at(&format!(
                    "state {s} variance {d} = {} is outside {MIN_VARIANCE:e}..={MAX_PARAMETER:e}",
                    v[d]
                )));
            }
        }
        let mut m = Hmm::left_to_right(STATES, 0.5, &[0.0; DIM], &[1.0; DIM]);
        for (s, &p) in c.stay.iter().enumerate() {
            m.trans[s][s] = p;
            if s + 1 < STATES {
                m.trans[s][s + 1] = 1.0 - p;
            } else {
                m.exit[s] = 1.0 - p;
            }
        }
        m.means = c.means.clone();
        m.vars = c.vars.clone();
        models.push(m);
    }
    Ok(System {
        classes: file.classes.iter().map(|c| c.name.clone()).collect(),
        models,
        insertion_log: file.insertion_log,
        skipped_units: file.training.skipped_units,
        embedded_log_likelihood: file.training.embedded_log_likelihood.clone(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hmm::system::fixtures::{system, unit};
    use crate::model::Predictor;
    use crate::model::envelope::{CHECKSUM_KEY, content_checksum};

    fn model() -> HmmModel {
        HmmModel {
            features: FeatureConfig::default(),
            labels: LabelRules::of(Scheme::Hand4, &[]),
            system: system(),
            training: HmmProvenance {
                corpus: "synthetic".into(),
                clips: vec!["a".into()],
                command: "test".into(),
                seed: 1,
                units: 20,
                skipped_units: 0,
                embedded_log_likelihood: vec![],
            },
        }
    }

    fn saved() -> serde_json::Value {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("h.json");
        model().save(&path).expect("save");
        serde_json::from_str(&std::fs::read_to_string(&path).expect("read")).expect("json")
    }

    fn signed(f: impl Fn(&mut serde_json::Value)) -> String {
        let mut v = saved();
        f(&mut v);
        v[CHECKSUM_KEY] = content_checksum(&v).into();
        v.to_string()
    }

    fn refused(text: &str) -> String {
        HmmModel::from_json(text, Path::new("h.json"))
            .expect_err("refused")
            .to_string()
    }

    fn speech() -> Vec<[f32; FEATURE_DIM]> {
        let mut obs = unit(true, 30, 0.3);
        obs.extend(unit(false, 30, 0.9));
        obs.iter()
            .map(|x| std::array::from_fn(|d| x[d] as f32))
            .collect()
    }

    #[test]
    fn a_saved_model_loads_and_predicts_the_same() {
        let m = model();
        let text = saved().to_string();
        let back = HmmModel::from_json(&text, Path::new("h.json")).expect("loads");
        assert_eq!(back.system.classes, m.system.classes);
        assert_eq!(back.predict(&speech()), m.predict(&speech()));
        assert_eq!(back.labels.scheme, "hand4");
        assert_eq!(back.labels.clear_motion_deg, rules::CLEAR_MOTION_DEG);
        match Predictor::from_json(&text, Path::new("h.json")).expect("either kind") {
            Predictor::Hmm(h) => assert_eq!(h.predict(&speech()), m.predict(&speech())),
            Predictor::Network(_) => panic!("an HMM file read as a network"),
        }
    }

    #[test]
    fn damaged_or_impossible_files_are_refused_naming_the_field() {
        let mut edited = saved();
        edited["classes"][0]["means"][0][0] = 5.0.into();
        assert!(refused(&edited.to_string()).contains("does not match its checksum"));
        type Edit = Box<dyn Fn(&mut serde_json::Value)>;
        let cases: Vec<(Edit, &str)> = vec![
            (Box::new(|v| v["states"] = 6.into()), "states = 6"),
            (
                Box::new(|v| v["classes"][0]["stay"][2] = 1.0.into()),
                "stay[2] = 1",
            ),
            (
                Box::new(|v| v["classes"][1]["vars"][3][44] = 0.0.into()),
                "variance 44 = 0 is outside 1e-12..=1e6",
            ),
            (
                Box::new(|v| v["classes"][0]["means"][6][0] = 1e9.into()),
                "mean 0 = 1000000000",
            ),
            (
                Box::new(|v| {
                    v["classes"][0]["means"][1]
                        .as_array_mut()
                        .expect("row")
                        .pop();
                }),
                "50 means",
            ),
            (
                Box::new(|v| v["classes"] = serde_json::json!([])),
                "0 classes",
            ),
            (
                Box::new(|v| v["classes"][1]["name"] = "up".into()),
                "empty or repeated",
            ),
            (
                Box::new(|v| v["insertion_log"] = 1e9.into()),
                "insertion_log",
            ),
            (Box::new(|v| v["extra"] = 1.into()), "unknown field"),
            (
                Box::new(|v| v["version"] = 2.into()),
                "is not nod-hmm version 1",
            ),
        ];
        for (edit, want) in cases {
            let msg = refused(&signed(edit));
            assert!(msg.contains(want), "want {want:?}: {msg}");
        }
        let other = serde_json::json!({"format": "onnx", "version": 1}).to_string();
        let msg = Predictor::from_json(&other, Path::new("m.json"))
            .expect_err("refused")
            .to_string();
        assert!(
            msg.contains("onnx version 1 is not nod-model version 2 or nod-hmm version 1"),
            "{msg}"
        );
    }
}
