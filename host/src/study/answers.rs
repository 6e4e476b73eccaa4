//! A rater's answers, as the study page saves them, and what makes them usable: the same
//! study, a rater it has, every video of that rater's playlist rated in order on both scales,
//! and a check value that still matches (an edited file is refused, not scored).

use super::{Key, StudyError};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The answers files' format tag.
pub const FORMAT: &str = "nod-study-answers/1";

/// One rating.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Answer {
    /// The video's code.
    pub code: String,
    /// Naturalness, 1–5.
    pub natural: u8,
    /// "Moves with the voice", 1–5.
    pub sync: u8,
}

/// A rater's answers file.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Answers {
    /// [`FORMAT`].
    pub format: String,
    /// The study's id.
    pub study: String,
    /// The rater, 1-based (the playlist they were shown).
    pub rater: usize,
    /// The ratings in the order shown, the practice video first.
    pub answers: Vec<Answer>,
    /// [`check`] of the above, as 8 lower-case hex digits.
    pub check: String,
}

/// The check value of answers: CRC-32 (ISO-HDLC, as zlib's) of
/// `study|rater|code:natural:sync|…` (the page computes the same).
pub fn check(study: &str, rater: usize, answers: &[Answer]) -> String {
    let mut text = format!("{study}|{rater}");
    for a in answers {
        text += &format!("|{}:{}:{}", a.code, a.natural, a.sync);
    }
    format!(
        "{:08x}",
        crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(text.as_bytes())
    )
}

impl Answers {
    /// Parses and checks `text` against `key` (`path` names it in errors).
    pub fn parse(text: &str, key: &Key, path: &Path) -> Result<Self, StudyError> {
        let bad = |detail: String| StudyError::Answers {
            path: path.to_path_buf(),
            detail,
        };
        let a: Self = serde_json::from_str(text)
            .map_err(|e| bad(format!("not a nod study answers file ({e})")))?;
        if a.format != FORMAT {
            return Err(bad(format!("format `{}`, expected `{FORMAT}`", a.format)));
        }
        if a.study != key.study {
            return Err(bad(format!(
                "answers to study {}, not to this one ({}): scored against the wrong key, \
                 they would be unblinded wrongly",
                a.study, key.study
            )));
        }
        if a.check != check(&a.study, a.rater, &a.answers) {
            return Err(bad(
                "its check value does not match its content: the file was edited after the \
                 page saved it"
                    .into(),
            ));
        }
        let Some(list) = a.rater.checked_sub(1).and_then(|r| key.playlists.get(r)) else {
            return Err(bad(format!(
                "rater {} is not one of the study's 1..={}",
                a.rater,
                key.playlists.len()
            )));
        };
        let codes: Vec<&str> = a.answers.iter().map(|x| x.code.as_str()).collect();
        if codes != list.iter().map(String::as_str).collect::<Vec<_>>() {
            return Err(bad(format!(
                "{} answers that are not rater {}'s playlist of {} videos in its order",
                codes.len(),
                a.rater,
                list.len()
            )));
        }
        if let Some(x) = a
            .answers
            .iter()
            .find(|x| !(1..=5).contains(&x.natural) || !(1..=5).contains(&x.sync))
        {
            return Err(bad(format!(
                "video {}: ratings {} and {} (the scales are 1–5)",
                x.code, x.natural, x.sync
            )));
        }
        Ok(a)
    }

    /// Reads and checks the answers file at `path`.
    pub fn read(path: &Path, key: &Key) -> Result<Self, StudyError> {
        let text = std::fs::read_to_string(path).map_err(|error| StudyError::Io {
            path: path.to_path_buf(),
            error,
        })?;
        Self::parse(&text, key, path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_check_is_zlibs_crc32_of_the_line() {
        let a = [Answer {
            code: "ab".into(),
            natural: 4,
            sync: 2,
        }];
        // zlib.crc32(b"s1|2|ab:4:2") (Python).
        assert_eq!(check("s1", 2, &a), "00119024");
    }
}
