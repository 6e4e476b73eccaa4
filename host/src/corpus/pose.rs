//! The head-rotation CSV: `frame,time_s,pitch_deg,yaw_deg,roll_deg,valid` at 25 frames/s.

use super::{Angles, Bracket, bracket, lerp};
use crate::csvfile::{for_each_row, number};
use std::path::Path;

const COLUMNS: [&str; 6] = [
    "frame",
    "time_s",
    "pitch_deg",
    "yaw_deg",
    "roll_deg",
    "valid",
];

/// A head track.
#[derive(Debug, Clone)]
pub struct Pose {
    /// Row times, seconds (increasing).
    pub times_s: Vec<f64>,
    /// Angles per row, degrees.
    pub angles: Vec<Angles>,
    /// Tracker validity per row.
    pub valid: Vec<bool>,
}

impl Pose {
    /// Duration covered: the last row's time plus one row period.
    pub fn duration_s(&self) -> f64 {
        match self.times_s.as_slice() {
            [] => 0.0,
            [only] => only + 0.04,
            [.., a, b] => b + (b - a),
        }
    }

    /// Angles at time `t` (linear between rows) and whether both rows around it are valid.
    /// Outside the track the nearest row is held and the frame is invalid.
    pub fn at(&self, t: f64) -> (Angles, bool) {
        match bracket(&self.times_s, t) {
            Bracket::Empty => ([0.0; 3], false),
            Bracket::Before => (self.angles[0], false),
            Bracket::After(last) => (
                self.angles[last],
                t <= self.duration_s() && self.valid[last],
            ),
            Bracket::Between(i, w) => (
                lerp(self.angles[i], self.angles[i + 1], w),
                self.valid[i] && self.valid[i + 1],
            ),
        }
    }
}

/// Reads and checks a head-track CSV; the error says which line and column is wrong.
pub fn read_pose(path: &Path) -> Result<Pose, String> {
    parse_pose(std::fs::File::open(path).map_err(|e| e.to_string())?)
}

/// Parses and checks head-track CSV from `file`.
pub fn parse_pose(file: impl std::io::Read) -> Result<Pose, String> {
    let mut pose = Pose {
        times_s: vec![],
        angles: vec![],
        valid: vec![],
    };
    for_each_row(file, &COLUMNS, |_, r| {
        let num = |c: usize| -> Result<f64, String> {
            let v = number(r, c, COLUMNS[c])?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(format!("{} is {v}", COLUMNS[c]))
            }
        };
        let t = num(1)?;
        if pose.times_s.last().is_some_and(|&last| t <= last) {
            return Err(format!("time_s {t} does not increase"));
        }
        let angles = [num(2)? as f32, num(3)? as f32, num(4)? as f32];
        let valid = match &r[5] {
            "1" => true,
            "0" => false,
            other => return Err(format!("valid = {other:?}, expected 0 or 1")),
        };
        pose.times_s.push(t);
        pose.angles.push(angles);
        pose.valid.push(valid);
        Ok(())
    })
    .map_err(|e| e.to_string())?;
    Ok(pose)
}
