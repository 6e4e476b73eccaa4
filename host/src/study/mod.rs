//! A blinded listening test of head motion, as the paper's (10 listeners rated a head driven by
//! each method on a 5-point naturalness scale): what a study is, the raters' playlists, the
//! page they rate on, their answers and the scores.
//!
//! A study is a folder: `index.html` and `videos/CODE.mp4` are what raters see (each video
//! named only by a random code); `private/key.json` says which code is which clip and method,
//! and is never served. `nod study make` renders it, `nod study serve` serves it and collects
//! answers into `answers/`, `nod study score` unblinds and scores them.

pub mod answers;
pub mod methods;
pub mod page;
pub mod score;
pub mod stats;

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The key's format tag.
pub const KEY_FORMAT: &str = "nod-study-key/1";

/// Where the key lives inside a study folder.
pub const KEY_PATH: &str = "private/key.json";

/// What a video is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// Shown first to show the rater the task; not scored.
    Practice,
    /// A clip × method: scored.
    Rated,
    /// A rated video shown again under another code: a rater whose two ratings of it differ
    /// by more than [`score::REPEAT_TOLERANCE`] is dropped.
    Repeat,
    /// A clip's real motion played backwards in time (its liveliness kept, its link to the
    /// voice gone): a rater who does not rate it as moving with the voice less than the same
    /// motion played forwards is dropped.
    OffSync,
}

/// One video of the study.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Video {
    /// The random code it is named by (`videos/CODE.mp4`).
    pub code: String,
    /// Index into [`Key::clips`].
    pub clip: usize,
    /// Index into [`Key::methods`] (for [`Kind::OffSync`]: `real`, played backwards).
    pub method: usize,
    /// What it is for.
    pub kind: Kind,
}

/// Everything about a study that raters must not see.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Key {
    /// [`KEY_FORMAT`].
    pub format: String,
    /// The study's id, which every answers file carries.
    pub study: String,
    /// The seed it was made with.
    pub seed: u64,
    /// The clips' names: the rated ones, then the practice video's, which is never rated.
    pub clips: Vec<String>,
    /// The methods, as given to `nod study make`.
    pub methods: Vec<String>,
    /// Seconds of each clip shown.
    pub seconds: f64,
    /// The robot description the motion was shaped with (`None`: the default).
    pub robot: Option<PathBuf>,
    /// Every video.
    pub videos: Vec<Video>,
    /// Per rater, the codes in the order shown (the practice video first).
    pub playlists: Vec<Vec<String>>,
    /// Per rater, the secret in their link (`?rater=N&token=…`) without which the server
    /// takes no answers as theirs (128 random bits as hex; none in a study made before).
    #[serde(default)]
    pub tokens: Vec<String>,
}

/// Why a study cannot be made, read or scored.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// A file cannot be read or written.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        error: std::io::Error,
    },
    /// The key is not a study key.
    #[error("{path}: not a nod study key ({detail})")]
    Key {
        /// The key file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
    /// A study that cannot be made as asked.
    #[error("{0}")]
    Design(String),
    /// An answers file that cannot be used.
    #[error("{path}: {detail}")]
    Answers {
        /// The answers file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
}

impl Key {
    /// The key of the study folder `dir`.
    pub fn load(dir: &Path) -> Result<Self, StudyError> {
        let path = dir.join(KEY_PATH);
        let text = std::fs::read_to_string(&path).map_err(|error| StudyError::Io {
            path: path.clone(),
            error,
        })?;
        let key: Self = serde_json::from_str(&text).map_err(|e| StudyError::Key {
            path: path.clone(),
            detail: e.to_string(),
        })?;
        key.check()
            .map_err(|detail| StudyError::Key { path, detail })?;
        Ok(key)
    }

    /// Indices within range, every playlist made of known codes.
    fn check(&self) -> Result<(), String> {
        if self.format != KEY_FORMAT {
            return Err(format!("format `{}`, expected `{KEY_FORMAT}`", self.format));
        }
        for v in &self.videos {
            if v.clip >= self.clips.len() || v.method >= self.methods.len() {
                return Err(format!("video {} names no clip or method", v.code));
            }
        }
        let tokens_ok = self
            .tokens
            .iter()
            .all(|t| crate::web::Token::parse(t).is_some());
        if !self.tokens.is_empty() && (self.tokens.len() != self.playlists.len() || !tokens_ok) {
            return Err(format!(
                "{} rater tokens for {} raters, or one that is not 32 hex digits",
                self.tokens.len(),
                self.playlists.len()
            ));
        }
        for (r, list) in self.playlists.iter().enumerate() {
            if let Some(c) = list.iter().find(|c| self.video(c).is_none()) {
                return Err(format!(
                    "rater {}'s playlist names unknown video {c}",
                    r + 1
                ));
            }
        }
        Ok(())
    }

    /// The video named `code`.
    pub fn video(&self, code: &str) -> Option<&Video> {
        self.videos.iter().find(|v| v.code == code)
    }

    /// The clips that are rated (not the practice clip).
    pub fn rated_clips(&self) -> Vec<usize> {
        (0..self.clips.len())
            .filter(|&c| {
                self.videos
                    .iter()
                    .any(|v| v.kind == Kind::Rated && v.clip == c)
            })
            .collect()
    }
}

/// The videos and playlists of a study of `clips` × `methods` for `raters` raters, seeded.
///
/// Every rater sees the practice video (clip `clips`, one more than the rated ones, under the
/// first method: a rater's first try, never rated, shows none of the rated videos), then every
/// clip × method once, one of them again (a repeat, never right after itself), and one clip's
/// real motion played backwards (when `real` is among the methods), in their own shuffled
/// order. Codes are 10 random hex digits.
pub fn design(
    clips: usize,
    methods: &[String],
    raters: usize,
    seed: u64,
) -> Result<(Vec<Video>, Vec<Vec<String>>), StudyError> {
    if clips == 0 || methods.is_empty() || raters == 0 {
        return Err(StudyError::Design(
            "a study needs at least one clip, one method and one rater".into(),
        ));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut codes = std::collections::HashSet::new();
    let mut code = |rng: &mut ChaCha8Rng| loop {
        let c = format!("{:010x}", rng.next_u64() >> 24);
        if codes.insert(c.clone()) {
            return c;
        }
    };
    let mut videos = vec![Video {
        code: code(&mut rng),
        clip: clips,
        method: 0,
        kind: Kind::Practice,
    }];
    for clip in 0..clips {
        for method in 0..methods.len() {
            videos.push(Video {
                code: code(&mut rng),
                clip,
                method,
                kind: Kind::Rated,
            });
        }
    }
    let rated: Vec<usize> = (1..videos.len()).collect();
    let real = methods.iter().position(|m| m == "real");
    if let Some(method) = real {
        let clip = (rng.next_u64() % clips as u64) as usize;
        videos.push(Video {
            code: code(&mut rng),
            clip,
            method,
            kind: Kind::OffSync,
        });
    }
    // The repeat: another code for one rated video, the same pictures.
    let repeated = rated[(rng.next_u64() % rated.len() as u64) as usize];
    let (clip, method) = (videos[repeated].clip, videos[repeated].method);
    videos.push(Video {
        code: code(&mut rng),
        clip,
        method,
        kind: Kind::Repeat,
    });
    let repeat = videos.len() - 1;
    let off_sync = real.map(|_| videos.len() - 2);
    let playlists = (0..raters)
        .map(|_| {
            let mut order: Vec<usize> = rated.clone();
            order.extend(off_sync);
            shuffle(&mut order, &mut rng);
            // The repeat goes somewhere after its original, not right after it.
            let at = order.iter().position(|&v| v == repeated).unwrap_or(0);
            let lo = (at + 2).min(order.len());
            let slot = lo + (rng.next_u64() % (order.len() - lo + 1) as u64) as usize;
            order.insert(slot, repeat);
            std::iter::once(0)
                .chain(order)
                .map(|v| videos[v].code.clone())
                .collect()
        })
        .collect();
    Ok((videos, playlists))
}

/// Fisher–Yates.
fn shuffle(v: &mut [usize], rng: &mut ChaCha8Rng) {
    for i in (1..v.len()).rev() {
        let j = (rng.next_u64() % (i as u64 + 1)) as usize;
        v.swap(i, j);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn methods() -> Vec<String> {
        ["real", "default", "wobbler"].map(String::from).to_vec()
    }

    #[test]
    fn every_rater_sees_every_clip_and_method_once_plus_the_checks() {
        let (videos, lists) = design(2, &methods(), 4, 7).expect("design");
        assert_eq!(videos.len(), 1 + 6 + 2);
        // The practice clip is a third one, rated nowhere.
        assert_eq!((videos[0].kind, videos[0].clip), (Kind::Practice, 2));
        assert!(videos[1..].iter().all(|v| v.clip < 2));
        for list in &lists {
            assert_eq!(list.len(), 1 + 6 + 2, "{list:?}");
            assert_eq!(list[0], videos[0].code, "practice first");
            let kinds = |k: Kind| {
                list.iter()
                    .filter(|c| videos.iter().any(|v| &v.code == *c && v.kind == k))
                    .count()
            };
            assert_eq!(
                (
                    kinds(Kind::Rated),
                    kinds(Kind::Repeat),
                    kinds(Kind::OffSync)
                ),
                (6, 1, 1)
            );
            let repeat = videos
                .iter()
                .find(|v| v.kind == Kind::Repeat)
                .expect("repeat");
            let original = videos
                .iter()
                .find(|v| {
                    v.kind == Kind::Rated && (v.clip, v.method) == (repeat.clip, repeat.method)
                })
                .expect("original");
            let pos = |c: &str| list.iter().position(|x| x == c).expect("listed");
            assert!(pos(&repeat.code) >= pos(&original.code) + 2, "{list:?}");
        }
        assert_ne!(lists[0], lists[1], "each rater has an own order");
        assert_eq!(
            design(2, &methods(), 4, 7).expect("again").1,
            lists,
            "seeded"
        );
    }

    #[test]
    fn without_real_motion_there_is_no_off_sync_check() {
        let (videos, _) = design(1, &["default".into()], 1, 1).expect("design");
        assert!(videos.iter().all(|v| v.kind != Kind::OffSync));
        assert!(design(0, &methods(), 1, 1).is_err());
    }
}
