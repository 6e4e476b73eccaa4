//! Trajectory CSV files (`time_s,pitch_deg,yaw_deg,roll_deg`, as `nod predict` writes), read
//! with the `csv` crate and checked before anything is shaped.

use super::Trajectory;
use std::path::{Path, PathBuf};

/// The header every trajectory file starts with.
pub const HEADER: [&str; 4] = ["time_s", "pitch_deg", "yaw_deg", "roll_deg"];

/// The longest trajectory nod shapes, seconds (4 h). Shaping is done at the control rate over
/// the whole span, so a time stamp far in the future would otherwise mean unbounded work.
pub const MAX_DURATION_S: f64 = 4.0 * 3600.0;

/// Why a trajectory file was refused. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum TrajectoryError {
    /// The file could not be read.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// OS error.
        error: std::io::Error,
    },
    /// The first line is not the trajectory header.
    #[error("{path}: header is {found:?}, expected time_s,pitch_deg,yaw_deg,roll_deg")]
    Header {
        /// The file.
        path: PathBuf,
        /// What the first line holds.
        found: String,
    },
    /// A row is not four numbers, or its time is not finite and increasing within range.
    #[error("{path}: line {line}: {detail}")]
    Row {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: u64,
        /// What is wrong.
        detail: String,
    },
    /// No data rows.
    #[error("{path}: no rows")]
    Empty {
        /// The file.
        path: PathBuf,
    },
}

/// Reads a trajectory CSV. Angles may be NaN or infinite (the shaper holds the last good value
/// and counts them); times must be finite, increasing and within `0..=`[`MAX_DURATION_S`].
pub fn read_csv(path: &Path) -> Result<Trajectory, TrajectoryError> {
    let file = std::fs::File::open(path).map_err(|error| TrajectoryError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    parse(file, path)
}

/// Parses trajectory CSV from `input` (`path` names it in errors).
pub fn parse(input: impl std::io::Read, path: &Path) -> Result<Trajectory, TrajectoryError> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(input);
    let owned = || path.to_path_buf();
    let row_error = |line: u64, detail: String| TrajectoryError::Row {
        path: owned(),
        line,
        detail,
    };
    let mut t = Trajectory::default();
    let mut record = csv::StringRecord::new();
    let mut header_seen = false;
    loop {
        match reader.read_record(&mut record) {
            Ok(false) => break,
            Ok(true) => {}
            Err(e) => {
                let line = e.position().map_or(0, csv::Position::line);
                return Err(match e.into_kind() {
                    csv::ErrorKind::Io(error) => TrajectoryError::Io {
                        path: owned(),
                        error,
                    },
                    csv::ErrorKind::Utf8 { .. } => row_error(line, "not UTF-8 text".into()),
                    other => row_error(line, format!("{other:?}")),
                });
            }
        }
        let line = record.position().map_or(0, csv::Position::line);
        if !header_seen {
            if record.iter().ne(HEADER) {
                return Err(TrajectoryError::Header {
                    path: owned(),
                    found: record.iter().collect::<Vec<_>>().join(","),
                });
            }
            header_seen = true;
            continue;
        }
        if record.len() == 1 && record[0].is_empty() {
            continue;
        }
        if record.len() != 4 {
            return Err(row_error(
                line,
                format!("{} fields, expected 4", record.len()),
            ));
        }
        let mut v = [0.0f64; 4];
        for (slot, field) in v.iter_mut().zip(record.iter()) {
            *slot = field
                .parse()
                .map_err(|_| row_error(line, format!("{field:?} is not a number")))?;
        }
        let time = v[0];
        if !(0.0..=MAX_DURATION_S).contains(&time) {
            return Err(row_error(
                line,
                format!("time_s = {time} is outside 0..={MAX_DURATION_S} s"),
            ));
        }
        if t.time_s.last().is_some_and(|&last| time <= last) {
            return Err(row_error(
                line,
                format!("time_s = {time} does not increase"),
            ));
        }
        t.time_s.push(time);
        t.angles.push([v[1] as f32, v[2] as f32, v[3] as f32]);
        t.speech.push(true);
    }
    if !header_seen {
        return Err(TrajectoryError::Header {
            path: owned(),
            found: String::new(),
        });
    }
    if t.time_s.is_empty() {
        return Err(TrajectoryError::Empty { path: owned() });
    }
    Ok(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse_str(s: &str) -> Result<Trajectory, TrajectoryError> {
        parse(s.as_bytes(), Path::new("t.csv"))
    }

    #[test]
    fn rows_are_read_with_non_finite_angles_kept() {
        let t = parse_str("time_s,pitch_deg,yaw_deg,roll_deg\n0,1,2,3\n0.01, NaN ,inf,-4\n\n")
            .expect("parses");
        assert_eq!(t.time_s, [0.0, 0.01]);
        assert_eq!(t.angles[0], [1.0, 2.0, 3.0]);
        assert!(t.angles[1][0].is_nan() && t.angles[1][1].is_infinite());
    }

    #[test]
    fn every_bad_row_is_refused_with_its_line() {
        let head = "time_s,pitch_deg,yaw_deg,roll_deg\n";
        let cases = [
            ("0,1,2\n", "line 2: 3 fields"),
            ("0,1,2,x\n", "line 2: \"x\" is not a number"),
            ("0,1,2,3\n0,1,2,3\n", "line 3: time_s = 0 does not increase"),
            ("NaN,1,2,3\n", "time_s = NaN is outside"),
            (
                "0,1,2,3\n1e9,1,2,3\n",
                "line 3: time_s = 1000000000 is outside 0..=14400",
            ),
            ("-1,1,2,3\n", "time_s = -1 is outside"),
            ("", "t.csv: no rows"),
        ];
        for (body, needle) in cases {
            let e = parse_str(&format!("{head}{body}"))
                .expect_err(needle)
                .to_string();
            assert!(e.contains(needle), "{needle}: {e}");
        }
        let e = parse_str("t,p\n0,1\n").expect_err("header").to_string();
        assert!(e.contains("header is \"t,p\""), "{e}");
        assert!(matches!(parse_str(""), Err(TrajectoryError::Header { .. })));
        let e = parse(&[0xffu8, 0xfe, b'\n'][..], Path::new("t.csv")).expect_err("utf8");
        assert!(e.to_string().contains("not UTF-8"), "{e}");
    }
}
