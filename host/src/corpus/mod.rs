//! Speech + head-rotation corpora: `NAME.wav` + `NAME.csv` pairs, head angles brought onto the
//! 100 Hz feature frames.
//!
//! A corpus is a directory holding the pairs directly or in `clips/`, with an optional
//! `MANIFEST.tsv` whose `clip` and `split` columns say which clips are `train` and which `test`
//! (without one, every clip is an evaluation clip). A CSV has the columns
//! `frame,time_s,pitch_deg,yaw_deg,roll_deg,valid` at 25 frames/s. Each angle is linearly
//! interpolated at every feature frame's time; a frame is valid when both rows around it are.
//!
//! Per-clip mean removal is on by default: each clip's zero is its tracker's frontal pose, not a
//! calibrated neutral, and trackers and speakers differ, so absolute angles are not comparable
//! across clips (the corpus README says the same).

mod pose;

use crate::audio::{AudioError, SpeechFile};
use crate::features::{FEATURE_DIM, FeatureConfig, FeatureError, extract};
use std::path::{Path, PathBuf};

pub use pose::{Pose, parse_pose, read_pose};

/// Head angles in degrees: pitch (+ chin down), yaw (+ toward the speaker's right), roll.
pub type Angles = [f32; 3];

/// Where `t` falls in an increasing time axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bracket {
    /// The axis is empty.
    Empty,
    /// Before the first sample.
    Before,
    /// At or after the last sample.
    After(usize),
    /// Between samples `i` and `i + 1`, at fraction `w` of the way.
    Between(usize, f32),
}

/// Locates `t` on `times` (increasing) for linear interpolation.
pub fn bracket(times: &[f64], t: f64) -> Bracket {
    let n = times.len();
    match times.partition_point(|&x| x <= t) {
        _ if n == 0 => Bracket::Empty,
        0 => Bracket::Before,
        i if i == n => Bracket::After(n - 1),
        i => Bracket::Between(
            i - 1,
            ((t - times[i - 1]) / (times[i] - times[i - 1])) as f32,
        ),
    }
}

/// Linear interpolation between two poses.
pub fn lerp(a: Angles, b: Angles, w: f32) -> Angles {
    std::array::from_fn(|k| a[k] + w * (b[k] - a[k]))
}

/// Largest difference allowed between the audio's and the head track's durations.
pub const MAX_LENGTH_MISMATCH_S: f64 = 0.2;

/// Which part of an experiment a clip belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Split {
    /// Training clip (manifest says `train`).
    Train,
    /// Test clip (manifest says `test`).
    Test,
    /// No manifest: an evaluation clip.
    Eval,
}

/// One clip on the 100 Hz frame grid.
#[derive(Debug, Clone)]
pub struct Clip {
    /// File stem.
    pub name: String,
    /// Speaker from the manifest, or the clip name.
    pub speaker: String,
    /// The source recording collection from the manifest's `group` column (clips of one
    /// group share recordings, tracker and style): `None` without that column.
    pub group: Option<String>,
    /// Manifest split.
    pub split: Split,
    /// 16 kHz mono audio.
    pub audio: Vec<f32>,
    /// The 42 features per frame.
    pub features: Vec<[f32; FEATURE_DIM]>,
    /// Voicing per frame (from the F0 tracker).
    pub voiced: Vec<bool>,
    /// Log energy per frame.
    pub log_energy: Vec<f32>,
    /// Head angles per frame, degrees (clip mean removed when asked).
    pub angles: Vec<Angles>,
    /// Whether the tracker saw the face around each frame.
    pub valid: Vec<bool>,
    /// The clip's mean pose that was removed (zeros when not removed).
    pub removed_mean: Angles,
}

#[cfg(test)]
impl Clip {
    /// A clip for unit tests: `features` and `angles` frame by frame, every frame valid and
    /// voiced at log energy 0, its own speaker, no audio.
    pub(crate) fn synthetic(
        name: &str,
        features: Vec<[f32; FEATURE_DIM]>,
        angles: Vec<Angles>,
    ) -> Self {
        let n = features.len();
        Self {
            name: name.into(),
            speaker: name.into(),
            group: None,
            split: Split::Train,
            audio: vec![],
            features,
            voiced: vec![true; n],
            log_energy: vec![0.0; n],
            angles,
            valid: vec![true; n],
            removed_mean: [0.0; 3],
        }
    }
}

impl Clip {
    /// Features and head angles of the frames where the tracker saw the face.
    pub fn valid_frames(&self) -> impl Iterator<Item = (&[f32; FEATURE_DIM], &Angles)> {
        self.features
            .iter()
            .zip(&self.angles)
            .zip(&self.valid)
            .filter(|(_, v)| **v)
            .map(|(fa, _)| fa)
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.features.len()
    }

    /// True for a clip without frames.
    pub fn is_empty(&self) -> bool {
        self.features.is_empty()
    }
}

/// A loaded corpus.
#[derive(Debug, Clone)]
pub struct Corpus {
    /// The directory it came from.
    pub root: PathBuf,
    /// Clips in name order.
    pub clips: Vec<Clip>,
    /// Whether a manifest gave splits.
    pub has_manifest: bool,
}

/// How to load a corpus.
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct LoadOptions {
    /// Subtract each clip's mean pose (default on).
    pub remove_mean: bool,
    /// Feature settings.
    pub features: FeatureConfig,
}

impl Default for LoadOptions {
    fn default() -> Self {
        Self {
            remove_mean: true,
            features: FeatureConfig::default(),
        }
    }
}

/// A problem with a corpus, naming the clip (or file) and what is wrong.
#[derive(Debug, thiserror::Error)]
pub enum CorpusError {
    /// The directory cannot be listed.
    #[error("corpus {dir}: {error}")]
    Dir {
        /// The directory.
        dir: PathBuf,
        /// The OS error.
        error: std::io::Error,
    },
    /// No WAV files found.
    #[error("corpus {dir}: no NAME.wav clips found (looked in it and in its clips/ folder)")]
    NoClips {
        /// The directory.
        dir: PathBuf,
    },
    /// A clip's head-motion CSV is missing.
    #[error("clip {clip}: {csv} is missing")]
    MissingCsv {
        /// Clip name.
        clip: String,
        /// The expected path.
        csv: PathBuf,
    },
    /// A problem inside a clip's CSV.
    #[error("clip {clip}: {csv}: {detail}")]
    Csv {
        /// Clip name.
        clip: String,
        /// The CSV.
        csv: PathBuf,
        /// What is wrong (line, column).
        detail: String,
    },
    /// Audio and head track differ in length by more than [`MAX_LENGTH_MISMATCH_S`].
    #[error(
        "clip {clip}: the audio lasts {audio_s:.2} s but the head track {pose_s:.2} s (more than 0.2 s apart)"
    )]
    LengthMismatch {
        /// Clip name.
        clip: String,
        /// Audio duration.
        audio_s: f64,
        /// Head-track duration.
        pose_s: f64,
    },
    /// The clip's audio cannot be read.
    #[error("clip {clip}: {error}")]
    Audio {
        /// Clip name.
        clip: String,
        /// The audio error.
        error: AudioError,
    },
    /// Feature extraction failed.
    #[error("clip {clip}: {error}")]
    Features {
        /// Clip name.
        clip: String,
        /// The feature error.
        error: FeatureError,
    },
    /// A problem in MANIFEST.tsv.
    #[error("{manifest}: {detail}")]
    Manifest {
        /// The manifest.
        manifest: PathBuf,
        /// What is wrong.
        detail: String,
    },
}

/// Loads every clip of the corpus at `dir`.
pub fn load(dir: &Path, opts: &LoadOptions) -> Result<Corpus, CorpusError> {
    let clips_dir = if dir.join("clips").is_dir() {
        dir.join("clips")
    } else {
        dir.to_path_buf()
    };
    let mut names: Vec<String> = std::fs::read_dir(&clips_dir)
        .map_err(|error| CorpusError::Dir {
            dir: clips_dir.clone(),
            error,
        })?
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "wav"))
        .filter_map(|p| p.file_stem().and_then(|s| s.to_str()).map(str::to_string))
        .collect();
    names.sort();
    if names.is_empty() {
        return Err(CorpusError::NoClips {
            dir: dir.to_path_buf(),
        });
    }
    let manifest = read_manifest(&dir.join("MANIFEST.tsv"))?;
    if let Some(rows) = &manifest
        && let Some(ManifestRow { clip: missing, .. }) =
            rows.iter().find(|r| !names.contains(&r.clip))
    {
        return Err(CorpusError::Manifest {
            manifest: dir.join("MANIFEST.tsv"),
            detail: format!(
                "clip {missing} is listed but {} has no {missing}.wav",
                clips_dir.display()
            ),
        });
    }
    let mut clips = Vec::with_capacity(names.len());
    for name in names {
        let entry = manifest
            .as_ref()
            .and_then(|m| m.iter().find(|e| e.clip == name));
        let (split, speaker, group) = match (&manifest, entry) {
            (None, _) => (Split::Eval, name.clone(), None),
            (Some(_), Some(row)) => (row.split, row.speaker.clone(), row.group.clone()),
            (Some(_), None) => {
                return Err(CorpusError::Manifest {
                    manifest: dir.join("MANIFEST.tsv"),
                    detail: format!("clip {name} has a WAV file but no manifest row"),
                });
            }
        };
        let mut clip = load_clip(&clips_dir, &name, split, speaker, opts)?;
        clip.group = group;
        clips.push(clip);
    }
    Ok(Corpus {
        root: dir.to_path_buf(),
        clips,
        has_manifest: manifest.is_some(),
    })
}

/// One row of a manifest.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ManifestRow {
    /// The clip's file stem.
    pub clip: String,
    /// Train or test.
    pub split: Split,
    /// Its speaker (the clip's name without a `speaker` column).
    pub speaker: String,
    /// Its source recording collection (`group` column), if the manifest has one.
    pub group: Option<String>,
}

/// The rows of a manifest.
pub type ManifestRows = Vec<ManifestRow>;

/// The manifest at `path`, or `None` when there is none.
fn read_manifest(path: &Path) -> Result<Option<ManifestRows>, CorpusError> {
    match std::fs::File::open(path) {
        Ok(f) => parse_manifest(f, path).map(Some),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        // A manifest that is there but cannot be read is not the absence of one.
        Err(e) => Err(CorpusError::Manifest {
            manifest: path.to_path_buf(),
            detail: format!("cannot be read: {e}"),
        }),
    }
}

/// Parses a tab-separated manifest (`clip`, `split`, optionally `speaker` and `group` columns) from
/// `file` (`path` names it in errors): every row a clip named once, `train` or `test`.
pub fn parse_manifest(file: impl std::io::Read, path: &Path) -> Result<ManifestRows, CorpusError> {
    let err = |detail: String| CorpusError::Manifest {
        manifest: path.to_path_buf(),
        detail,
    };
    let mut reader = csv::ReaderBuilder::new()
        .delimiter(b'\t')
        .flexible(true)
        .from_reader(file);
    let header = reader
        .headers()
        .map_err(|e| err(format!("cannot be read: {e}")))?
        .clone();
    let col = |name: &str| header.iter().position(|h| h.trim() == name);
    let (Some(c_clip), Some(c_split)) = (col("clip"), col("split")) else {
        return Err(err("needs `clip` and `split` columns".into()));
    };
    let c_speaker = col("speaker");
    let c_group = col("group");
    let mut rows: ManifestRows = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| err(format!("cannot be read: {e}")))?;
        let line = record.position().map_or(0, csv::Position::line);
        if record.iter().all(|f| f.trim().is_empty()) {
            continue;
        }
        let get = |c: usize| record.get(c).map_or("", str::trim);
        let clip = get(c_clip);
        if clip.is_empty() {
            return Err(err(format!("line {line}: no clip name")));
        }
        if rows.iter().any(|r| r.clip == clip) {
            return Err(err(format!("line {line}: clip {clip} is listed twice")));
        }
        let split = match get(c_split) {
            "train" => Split::Train,
            "test" => Split::Test,
            other => {
                return Err(err(format!(
                    "line {line}: split {other:?} is not train or test"
                )));
            }
        };
        let speaker = match c_speaker.map(get) {
            Some("") => return Err(err(format!("line {line}: clip {clip} has no speaker"))),
            Some(who) => who.to_string(),
            None => clip.to_string(),
        };
        let group = match c_group.map(get) {
            Some("") => return Err(err(format!("line {line}: clip {clip} has no group"))),
            g => g.map(str::to_string),
        };
        rows.push(ManifestRow {
            clip: clip.to_string(),
            split,
            speaker,
            group,
        });
    }
    Ok(rows)
}

fn load_clip(
    dir: &Path,
    name: &str,
    split: Split,
    speaker: String,
    opts: &LoadOptions,
) -> Result<Clip, CorpusError> {
    let csv = dir.join(format!("{name}.csv"));
    if !csv.exists() {
        return Err(CorpusError::MissingCsv {
            clip: name.to_string(),
            csv,
        });
    }
    let pose = read_pose(&csv).map_err(|detail| CorpusError::Csv {
        clip: name.to_string(),
        csv: csv.clone(),
        detail,
    })?;
    let audio = SpeechFile::read_all(&dir.join(format!("{name}.wav"))).map_err(|error| {
        CorpusError::Audio {
            clip: name.to_string(),
            error,
        }
    })?;
    let audio_s = audio.len() as f64 / 16_000.0;
    if (audio_s - pose.duration_s()).abs() > MAX_LENGTH_MISMATCH_S {
        return Err(CorpusError::LengthMismatch {
            clip: name.to_string(),
            audio_s,
            pose_s: pose.duration_s(),
        });
    }
    let frames = extract(&audio, &opts.features).map_err(|error| CorpusError::Features {
        clip: name.to_string(),
        error,
    })?;
    let (mut angles, valid): (Vec<Angles>, Vec<bool>) =
        frames.iter().map(|f| pose.at(f.time_s())).unzip();
    let mut removed_mean = [0.0f32; 3];
    if opts.remove_mean {
        let n = valid.iter().filter(|v| **v).count().max(1) as f64;
        for (axis, m) in removed_mean.iter_mut().enumerate() {
            let sum: f64 = angles
                .iter()
                .zip(&valid)
                .filter(|(_, v)| **v)
                .map(|(a, _)| f64::from(a[axis]))
                .sum();
            *m = (sum / n) as f32;
        }
        for a in &mut angles {
            for (v, m) in a.iter_mut().zip(&removed_mean) {
                *v -= m;
            }
        }
    }
    Ok(Clip {
        name: name.to_string(),
        speaker,
        group: None,
        split,
        voiced: frames.iter().map(|f| f.voiced).collect(),
        log_energy: frames.iter().map(|f| f.log_energy).collect(),
        features: frames.iter().map(|f| f.features).collect(),
        audio,
        angles,
        valid,
        removed_mean,
    })
}
