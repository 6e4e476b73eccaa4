//! `robot.toml`: the robot's joints, bus and motion settings, read into [`nod_core`]'s types.
//!
//! A missing file means the default, which is [`DEFAULT_TOML`] itself — the same commented
//! text `nod config init` writes, so the documentation and the defaults cannot drift apart.
//! Unknown keys and wrong types are refused by the parser (with line, column and key); values
//! out of range by [`nod_core::shaper::Config::validate`] and the bus checks here, naming the
//! key and the allowed range.

use nod_core::Axis;
use nod_core::joint::{Direction, Joint};
use nod_core::servo::Model;
use nod_core::shaper::{self, Idle};
use nod_core::units::{DegPerSec, DegPerSec2, Degrees, Ticks};
use std::path::{Path, PathBuf};

/// The default configuration, with comments: a typical pan-tilt-roll head of three XM430-W350
/// on a U2D2 at 1 Mbps.
pub const DEFAULT_TOML: &str = include_str!("robot.default.toml");

/// The file commands read when no `--robot` is given (in the working directory).
pub const DEFAULT_PATH: &str = "robot.toml";

/// The range each joint (pitch, yaw, roll) of the built-in head can physically reach, degrees:
/// a robot.toml's `hard_min_deg`/`hard_max_deg` when it gives none. The simulated head's
/// joints stop at its MJCF's ranges (±0.8, ±1.75, ±0.6 rad: ±45.8°, ±100.3°, ±34.4°), just
/// outside these (a test reads them from `sim/head.xml`).
pub const BUILT_IN_HARD_RANGE_DEG: [(f32, f32); 3] =
    [(-45.0, 45.0), (-100.0, 100.0), (-34.0, 34.0)];

/// Baud rates the X series supports (register 8 values 0–7).
pub const BAUD_RATES: [u32; 8] = [
    9_600, 57_600, 115_200, 1_000_000, 2_000_000, 3_000_000, 4_000_000, 4_500_000,
];

#[derive(Debug, Clone, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    control_rate_hz: f32,
    bus: Bus,
    joints: Joints,
    motion: Motion,
}

/// Serial bus settings.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bus {
    /// A serial device path, or `"auto"` to find a U2D2/FTDI adapter by USB id.
    pub port: String,
    /// Baud rate (one of [`BAUD_RATES`]).
    pub baud_rate: u32,
    /// Servo Return Delay Time, µs (0–508, in steps of 2).
    pub return_delay_time_us: u32,
    /// Servo Bus Watchdog, ms (0 = off; 20..=2540 in steps of 20): a servo whose host goes
    /// silent this long stops by itself.
    #[serde(default = "default_watchdog_ms")]
    pub watchdog_ms: u32,
    /// How long a servo's reply may take beyond its transfer time, ms (1..=500): then it is
    /// asked again.
    #[serde(default = "default_reply_timeout_ms")]
    pub reply_timeout_ms: u32,
    /// How often a servo that did not answer is asked again before it counts as lost (0..=5).
    #[serde(default = "default_retries")]
    pub retries: u8,
    /// Through a safety bridge: how long the bridge waits for the servos' replies to a read,
    /// ms (1..=50).
    #[serde(default = "default_bridge_reply_timeout_ms")]
    pub bridge_reply_timeout_ms: u8,
    /// Through a safety bridge: how many reads in a row a servo may miss while the head moves
    /// before the bridge eases the head out (2..=100).
    #[serde(default = "default_bridge_silent_reads")]
    pub bridge_silent_reads: u8,
    /// What the servos do once the head has eased to neutral at the end (or after Ctrl-C).
    #[serde(default = "default_at_end")]
    pub at_end: Torque,
    /// What the healthy servos do after a fault, once eased to neutral.
    #[serde(default = "default_on_fault")]
    pub on_fault: Torque,
    /// What `port` leads to: the servos themselves, or a safety bridge in front of them.
    #[serde(default)]
    pub link: Link,
}

/// What the bus port leads to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Link {
    /// The servos' bus (a U2D2 or another USB-TTL adapter): nod is the bus master.
    #[default]
    Direct,
    /// A safety bridge's link (`firmware/`): the bridge is the bus master and enforces the
    /// limits and a watchdog next to the servos.
    Bridge,
}

/// Torque handling at the end of a run or after a fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Torque {
    /// Keep torque on: the head holds its pose.
    Hold,
    /// Turn torque off: the head goes limp (a pitch joint may then sag).
    TorqueOff,
}

fn default_watchdog_ms() -> u32 {
    100
}

fn default_reply_timeout_ms() -> u32 {
    34
}

fn default_retries() -> u8 {
    1
}

fn default_bridge_reply_timeout_ms() -> u8 {
    8
}

fn default_bridge_silent_reads() -> u8 {
    10
}

impl Bus {
    /// The direct path's reply timeout and retries.
    pub fn timing(&self) -> crate::bus::servos::Timing {
        crate::bus::servos::Timing {
            reply_timeout: std::time::Duration::from_millis(u64::from(self.reply_timeout_ms)),
            retries: self.retries,
        }
    }
}

fn default_at_end() -> Torque {
    Torque::TorqueOff
}

fn default_on_fault() -> Torque {
    Torque::Hold
}

#[derive(Debug, Clone, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Joints {
    pitch: JointFile,
    yaw: JointFile,
    roll: JointFile,
}

#[derive(Debug, Clone, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct JointFile {
    id: u8,
    model: String,
    direction: String,
    zero_offset_ticks: i32,
    min_deg: f32,
    max_deg: f32,
    #[serde(default)]
    load_margin_deg: f32,
    hard_min_deg: Option<f32>,
    hard_max_deg: Option<f32>,
    max_velocity_deg_s: f32,
    max_acceleration_deg_s2: f32,
}

#[derive(Debug, Clone, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct PerAxis {
    pitch: f32,
    yaw: f32,
    roll: f32,
}

#[derive(Debug, Clone, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Motion {
    gain: PerAxis,
    smoothing_s: f32,
    deadband_deg: f32,
    neutral_deg: PerAxis,
    ease_s: f32,
    idle: IdleFile,
}

#[derive(Debug, Clone, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct IdleFile {
    enabled: bool,
    amplitude_deg: f32,
    period_s: f32,
    after_silence_s: f32,
}

/// A robot: its bus and the shaper configuration (joints, rate, motion).
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    /// Where it was read from (`None` = the built-in default).
    pub source: Option<PathBuf>,
    /// The serial bus.
    pub bus: Bus,
    /// Joints, control rate and motion settings. Each joint's `min`..`max` is the range nod
    /// commands: `robot.toml`'s limits less the joint's `load_margin_deg`.
    pub shaper: shaper::Config,
    /// `robot.toml`'s angle limits per joint (pitch, yaw, roll), where the joint itself must
    /// stay: a head sagging under load may go past what was commanded, never past these.
    pub limits: [(Degrees, Degrees); 3],
    /// What the mechanism allows per joint (`hard_min_deg`, `hard_max_deg`): every limit lies
    /// inside it. Changed only by editing robot.toml by hand, never by `nod tune`'s page.
    pub hard: [(Degrees, Degrees); 3],
}

/// Why a robot configuration was refused.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    /// The file could not be read.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// OS error.
        error: std::io::Error,
    },
    /// Not valid TOML, an unknown key, a missing key or a wrong type (the parser's message
    /// shows the line and the key).
    #[error("{path}: {detail}")]
    Parse {
        /// The file.
        path: String,
        /// toml's message.
        detail: String,
    },
    /// A value outside its range.
    #[error("{path}: {detail}")]
    Range {
        /// The file.
        path: String,
        /// Key, value and allowed range.
        detail: String,
    },
}

impl Robot {
    /// Reads `path`, or the built-in default when `path` is `None`. A named file that does not
    /// exist is an error, never the default.
    pub fn load(path: Option<&Path>) -> Result<Self, RobotError> {
        match path {
            Some(p) => {
                let text = std::fs::read_to_string(p).map_err(|error| RobotError::Io {
                    path: p.to_path_buf(),
                    error,
                })?;
                Self::parse(&text, Some(p))
            }
            None => Self::parse(DEFAULT_TOML, None),
        }
    }

    /// The robot a command drives: `explicit` (`--robot`, which must exist), else
    /// [`DEFAULT_PATH`] in the working directory when there is one, else the built-in default.
    pub fn find(explicit: Option<&Path>) -> Result<Self, RobotError> {
        match explicit {
            Some(p) => Self::load(Some(p)),
            None if Path::new(DEFAULT_PATH).exists() => Self::load(Some(Path::new(DEFAULT_PATH))),
            None => Self::load(None),
        }
    }

    /// Parses `robot.toml` text (`path` names it in errors).
    pub fn parse(text: &str, path: Option<&Path>) -> Result<Self, RobotError> {
        let name = path.map_or_else(
            || "built-in default robot.toml".to_string(),
            |p| p.display().to_string(),
        );
        let f: File = toml::from_str(text).map_err(|e| RobotError::Parse {
            path: name.clone(),
            detail: e.to_string().trim_end().to_string(),
        })?;
        let range = |detail: String| RobotError::Range {
            path: name.clone(),
            detail,
        };
        let joint = |axis: &str, j: &JointFile| -> Result<Joint, RobotError> {
            let model = Model::parse(&j.model).ok_or_else(|| {
                range(format!(
                    "joints.{axis}.model = {:?} is not one of XM430-W350, XL430-W250, XL330-M288",
                    j.model
                ))
            })?;
            let direction = match j.direction.as_str() {
                "normal" => Direction::Normal,
                "reversed" => Direction::Reversed,
                other => {
                    return Err(range(format!(
                        "joints.{axis}.direction = {other:?} is not \"normal\" or \"reversed\""
                    )));
                }
            };
            Ok(Joint {
                id: j.id,
                model,
                direction,
                zero_offset: Ticks(j.zero_offset_ticks),
                min: Degrees(j.min_deg),
                max: Degrees(j.max_deg),
                max_velocity: DegPerSec(j.max_velocity_deg_s),
                max_acceleration: DegPerSec2(j.max_acceleration_deg_s2),
            })
        };
        let joints = [
            joint("pitch", &f.joints.pitch)?,
            joint("yaw", &f.joints.yaw)?,
            joint("roll", &f.joints.roll)?,
        ];
        let files = [&f.joints.pitch, &f.joints.yaw, &f.joints.roll];
        let mut hard = [(Degrees(0.0), Degrees(0.0)); 3];
        for (k, (axis, file)) in Axis::ALL.iter().zip(files).enumerate() {
            hard[k] = hard_range(axis.name(), file, BUILT_IN_HARD_RANGE_DEG[k]).map_err(range)?;
        }
        let axes = |p: &PerAxis| [p.pitch, p.yaw, p.roll];
        let mut cfg = shaper::Config {
            joints,
            control_rate_hz: f.control_rate_hz,
            gain: axes(&f.motion.gain),
            smoothing_s: f.motion.smoothing_s,
            deadband: Degrees(f.motion.deadband_deg),
            neutral: axes(&f.motion.neutral_deg).map(Degrees),
            ease_s: f.motion.ease_s,
            idle: Idle {
                enabled: f.motion.idle.enabled,
                amplitude: Degrees(f.motion.idle.amplitude_deg),
                period_s: f.motion.idle.period_s,
                after_silence_s: f.motion.idle.after_silence_s,
            },
        };
        cfg.validate().map_err(|e| range(e.to_string()))?;
        // Then each joint is commanded its load margin inside the limits just checked.
        for ((axis, j), file) in Axis::ALL.iter().zip(&mut cfg.joints).zip(files) {
            let margin = file.load_margin_deg;
            if !(0.0..=10.0).contains(&margin) || j.max.0 - j.min.0 - 2.0 * margin < 0.5 {
                return Err(range(format!(
                    "joints.{}.load_margin_deg = {margin} is outside 0..=10, or leaves less \
                     than 0.5° between min_deg + margin and max_deg - margin",
                    axis.name()
                )));
            }
            j.min.0 += margin;
            j.max.0 -= margin;
        }
        cfg.validate().map_err(|e| range(e.to_string()))?;
        let ids = [joints[0].id, joints[1].id, joints[2].id];
        if ids[0] == ids[1] || ids[1] == ids[2] || ids[0] == ids[2] {
            return Err(range(format!(
                "joints.*.id = {ids:?}: each joint needs its own servo ID"
            )));
        }
        if !BAUD_RATES.contains(&f.bus.baud_rate) {
            return Err(range(format!(
                "bus.baud_rate = {} is not one of {BAUD_RATES:?}",
                f.bus.baud_rate
            )));
        }
        if f.bus.watchdog_ms > 2540 || !f.bus.watchdog_ms.is_multiple_of(20) {
            return Err(range(format!(
                "bus.watchdog_ms = {} is outside 0..=2540 (multiples of 20 ms; 0 = off)",
                f.bus.watchdog_ms
            )));
        }
        if f.bus.return_delay_time_us > 508 || !f.bus.return_delay_time_us.is_multiple_of(2) {
            return Err(range(format!(
                "bus.return_delay_time_us = {} is outside 0..=508 (even: 2 µs units)",
                f.bus.return_delay_time_us
            )));
        }
        let timing = [
            ("reply_timeout_ms", f.bus.reply_timeout_ms, 1..=500),
            ("retries", u32::from(f.bus.retries), 0..=5),
            (
                "bridge_reply_timeout_ms",
                u32::from(f.bus.bridge_reply_timeout_ms),
                1..=50,
            ),
            (
                "bridge_silent_reads",
                u32::from(f.bus.bridge_silent_reads),
                2..=100,
            ),
        ];
        for (key, value, allowed) in timing {
            if !allowed.contains(&value) {
                return Err(range(format!(
                    "bus.{key} = {value} is outside {}..={}",
                    allowed.start(),
                    allowed.end()
                )));
            }
        }
        if f.bus.port.is_empty() {
            return Err(range("bus.port is empty: a device path or \"auto\"".into()));
        }
        if f.bus.link == Link::Bridge && f.bus.port == "auto" {
            return Err(range(
                "bus.port = \"auto\" finds a U2D2, not a safety bridge: with bus.link = \
                 \"bridge\" name the bridge's port (`nod sim --bridge` prints it)"
                    .into(),
            ));
        }
        let limits = |j: &JointFile| (Degrees(j.min_deg), Degrees(j.max_deg));
        Ok(Self {
            source: path.map(Path::to_path_buf),
            bus: f.bus,
            shaper: cfg,
            limits: [
                limits(&f.joints.pitch),
                limits(&f.joints.yaw),
                limits(&f.joints.roll),
            ],
            hard,
        })
    }
}

/// A joint's hard range (the file's, else `built_in`), checked, with its limits inside it.
fn hard_range(
    axis: &str,
    j: &JointFile,
    built_in: (f32, f32),
) -> Result<(Degrees, Degrees), String> {
    let lo = j.hard_min_deg.unwrap_or(built_in.0);
    let hi = j.hard_max_deg.unwrap_or(built_in.1);
    if !(lo.is_finite() && hi.is_finite() && -180.0 <= lo && lo < hi && hi <= 180.0) {
        return Err(format!(
            "joints.{axis}.hard_min_deg..hard_max_deg = {lo}..{hi} is not a range within \
             -180..=180"
        ));
    }
    for (key, v) in [("min_deg", j.min_deg), ("max_deg", j.max_deg)] {
        if !(lo..=hi).contains(&v) {
            return Err(format!(
                "joints.{axis}.{key} = {v} is outside the joint's hard range {lo}..={hi} \
                 (joints.{axis}.hard_min_deg/hard_max_deg: what the frame allows; widen it \
                 only by editing robot.toml by hand)"
            ));
        }
    }
    Ok((Degrees(lo), Degrees(hi)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with(edit: (&str, &str)) -> Result<Robot, RobotError> {
        assert!(DEFAULT_TOML.contains(edit.0), "{}", edit.0);
        Robot::parse(
            &DEFAULT_TOML.replacen(edit.0, edit.1, 1),
            Some(Path::new("robot.toml")),
        )
    }

    #[test]
    fn the_default_parses_and_a_named_missing_file_is_an_error() {
        let r = Robot::load(None).expect("default");
        assert_eq!(r, Robot::parse(DEFAULT_TOML, None).expect("default"));
        let e = Robot::load(Some(Path::new("/nonexistent/typo.toml"))).expect_err("missing");
        assert!(e.to_string().starts_with("/nonexistent/typo.toml: "), "{e}");
        let e = Robot::find(Some(Path::new("/nonexistent/typo.toml"))).expect_err("missing");
        assert!(matches!(e, RobotError::Io { .. }), "{e}");
        assert_eq!(r.bus.baud_rate, 1_000_000);
        assert_eq!(r.shaper.joints.map(|j| j.id), [2, 1, 3]);
        assert_eq!(r.shaper.control_rate_hz, 100.0);
        // Pitch is commanded 1.5° inside its ±25° limits (its load margin).
        assert_eq!(r.limits[0], (Degrees(-25.0), Degrees(25.0)));
        assert_eq!(
            (r.shaper.joints[0].min, r.shaper.joints[0].max),
            (Degrees(-23.5), Degrees(23.5))
        );
    }

    #[test]
    fn errors_name_the_key_and_the_allowed_range() {
        let cases = [
            (
                ("max_deg = 25.0", "max_deg = -40.0"),
                "joints.pitch.max_deg = -40 is outside the allowed range",
            ),
            (
                ("smoothing_s = 0.010", "smoothing_s = 3.0"),
                "motion.smoothing_s = 3 is outside the allowed range 0..=1",
            ),
            (
                ("baud_rate = 1000000", "baud_rate = 12345"),
                "bus.baud_rate = 12345 is not one of",
            ),
            (
                ("model = \"XM430-W350\"", "model = \"MX-28\""),
                "joints.pitch.model = \"MX-28\" is not one of",
            ),
            (
                ("direction = \"normal\"", "direction = \"sideways\""),
                "joints.pitch.direction",
            ),
            (
                ("ease_s = 1.5", "ease_s = 0.1"),
                "motion.ease_s = 0.1 is outside the allowed range",
            ),
            (
                ("control_rate_hz = 100", "control_rate_hz = 100\nspeed = 3"),
                "unknown field `speed`",
            ),
            (("min_deg = -25.0", "min_deg = \"low\""), "min_deg"),
            (
                ("return_delay_time_us = 0", "return_delay_time_us = 3"),
                "bus.return_delay_time_us = 3 is outside 0..=508",
            ),
            (("id = 1", "id = 2"), "each joint needs its own servo ID"),
            (
                ("reply_timeout_ms = 34", "reply_timeout_ms = 0"),
                "bus.reply_timeout_ms = 0 is outside 1..=500",
            ),
            (
                ("retries = 1", "retries = 6"),
                "bus.retries = 6 is outside 0..=5",
            ),
            (
                (
                    "bridge_reply_timeout_ms = 8",
                    "bridge_reply_timeout_ms = 51",
                ),
                "bus.bridge_reply_timeout_ms = 51 is outside 1..=50",
            ),
            (
                ("bridge_silent_reads = 10", "bridge_silent_reads = 1"),
                "bus.bridge_silent_reads = 1 is outside 2..=100",
            ),
            (
                ("load_margin_deg = 1.5", "load_margin_deg = -1.0"),
                "joints.pitch.load_margin_deg = -1 is outside 0..=10",
            ),
            (
                ("max_deg = 25.0", "max_deg = 46.0"),
                "joints.pitch.max_deg = 46 is outside the joint's hard range -45..=45",
            ),
            (
                ("min_deg = -60.0", "min_deg = -179.0"),
                "joints.yaw.min_deg = -179 is outside the joint's hard range -100..=100",
            ),
            (
                ("hard_max_deg = 45.0", "hard_max_deg = 20.0"),
                "joints.pitch.max_deg = 25 is outside the joint's hard range -45..=20",
            ),
            (
                ("hard_min_deg = -45.0", "hard_min_deg = 50.0"),
                "joints.pitch.hard_min_deg..hard_max_deg = 50..45 is not a range",
            ),
        ];
        // A margin that leaves no commanded range.
        let narrow = DEFAULT_TOML
            .replacen("min_deg = -25.0", "min_deg = -5.0", 1)
            .replacen("max_deg = 25.0", "max_deg = 5.0", 1)
            .replacen("load_margin_deg = 1.5", "load_margin_deg = 4.9", 1);
        let e = Robot::parse(&narrow, None).expect_err("no range left");
        assert!(
            e.to_string().contains("joints.pitch.load_margin_deg = 4.9"),
            "{e}"
        );
        for ((from, to), needle) in cases {
            let e = with((from, to)).expect_err(needle).to_string();
            assert!(
                e.contains(needle) && e.starts_with("robot.toml: "),
                "{needle}: {e}"
            );
        }
    }

    #[test]
    fn the_built_in_hard_range_is_inside_the_simulated_heads_joint_stops() {
        // The MJCF's own numbers: `<joint name="yaw" … range="-1.75 1.75"/>`, radians.
        let mjcf = include_str!("../../sim/head.xml");
        let robot = Robot::load(None).expect("default");
        for (k, axis) in Axis::ALL.iter().enumerate() {
            let at = mjcf
                .find(&format!("<joint name=\"{}\"", axis.name()))
                .expect("joint");
            let line = &mjcf[at..at + mjcf[at..].find("/>").expect("end")];
            let range = line.split("range=\"").nth(1).expect("range");
            let stops: Vec<f32> = range[..range.find('"').expect("quote")]
                .split_whitespace()
                .map(|r| r.parse::<f32>().expect("radians").to_degrees())
                .collect();
            let (lo, hi) = robot.hard[k];
            assert_eq!(
                (lo.0, hi.0),
                BUILT_IN_HARD_RANGE_DEG[k],
                "the default file states the built-in range"
            );
            // Inside the stops, and less than a degree short of them.
            assert!(
                stops[0] <= lo.0 && lo.0 < stops[0] + 1.0,
                "{axis:?}: {stops:?}"
            );
            assert!(
                stops[1] - 1.0 < hi.0 && hi.0 <= stops[1],
                "{axis:?}: {stops:?}"
            );
        }
        // A file without the keys gets the built-in range.
        let bare: String = DEFAULT_TOML
            .lines()
            .filter(|l| !l.starts_with("hard_"))
            .collect::<Vec<_>>()
            .join("\n");
        assert_eq!(Robot::parse(&bare, None).expect("bare").hard, robot.hard);
    }
}
