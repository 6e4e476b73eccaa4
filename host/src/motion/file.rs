//! Trajectory CSV files (`time_s,pitch_deg,yaw_deg,roll_deg`, as `nod predict` writes), read
//! with the `csv` crate and checked before anything is shaped.

use super::Trajectory;
use crate::csvfile::{CsvError, for_each_row, number};
use std::path::{Path, PathBuf};

/// The header every trajectory file starts with.
pub const HEADER: [&str; 4] = ["time_s", "pitch_deg", "yaw_deg", "roll_deg"];

/// The longest trajectory nod shapes, seconds (4 h). Shaping is done at the control rate over
/// the whole span, so a time stamp far in the future would otherwise mean unbounded work.
pub const MAX_DURATION_S: f64 = 4.0 * 3600.0;

/// Why a trajectory file was refused: the file and what is wrong with it.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {error}")]
pub struct TrajectoryError {
    /// The file.
    pub path: PathBuf,
    /// What is wrong (line and field where it applies).
    pub error: CsvError,
}

/// Reads a trajectory CSV. Angles may be NaN or infinite (the shaper holds the last good value
/// and counts them); times must be finite, increasing and within `0..=`[`MAX_DURATION_S`].
pub fn read_csv(path: &Path) -> Result<Trajectory, TrajectoryError> {
    let file = std::fs::File::open(path).map_err(|error| TrajectoryError {
        path: path.to_path_buf(),
        error: CsvError::Io(error),
    })?;
    parse(file, path)
}

/// Parses trajectory CSV from `input` (`path` names it in errors).
pub fn parse(input: impl std::io::Read, path: &Path) -> Result<Trajectory, TrajectoryError> {
    let mut t = Trajectory::default();
    for_each_row(input, &HEADER, |_, r| {
        let time = number(r, 0, "time_s")?;
        if !(0.0..=MAX_DURATION_S).contains(&time) {
            return Err(format!("time_s = {time} is outside 0..={MAX_DURATION_S} s"));
        }
        if t.time_s.last().is_some_and(|&last| time <= last) {
            return Err(format!("time_s = {time} does not increase"));
        }
        let angle = |i| number(r, i, HEADER[i]).map(|v| v as f32);
        t.angles.push([angle(1)?, angle(2)?, angle(3)?]);
        t.time_s.push(time);
        t.speech.push(true);
        Ok(())
    })
    .map_err(|error| TrajectoryError {
        path: path.to_path_buf(),
        error,
    })?;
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
            ("0,1,2,x\n", "line 2: roll_deg = \"x\" is not a number"),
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
        assert!(matches!(
            parse_str(""),
            Err(TrajectoryError {
                error: CsvError::Header { .. },
                ..
            })
        ));
        let e = parse(&[0xffu8, 0xfe, b'\n'][..], Path::new("t.csv")).expect_err("utf8");
        assert!(e.to_string().contains("not UTF-8"), "{e}");
    }
}
