//! `nod tune`'s logic, apart from its page and server: the settings a person tunes while
//! watching the head ([`Tunables`]), written back into robot.toml with its comments kept
//! ([`Tunables::write_into`]); what shaping does to a clip under them ([`Preview`]); and the
//! lock-free link between the page's requests and the control loop ([`live`]).

pub mod live;

use crate::motion::{AxisReport, Shaped, Trajectory, report, shape};
use crate::robot::{DEFAULT_TOML, Robot, RobotError};
use nod_core::Axis;
use nod_core::shaper;
use nod_core::units::Degrees;
use std::path::Path;
use toml_edit::{DocumentMut, Item, Value};

/// One joint's tunable settings, as robot.toml spells them.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointTunables {
    /// `joints.<axis>.min_deg`.
    pub min_deg: f32,
    /// `joints.<axis>.max_deg`.
    pub max_deg: f32,
    /// `joints.<axis>.load_margin_deg`.
    pub load_margin_deg: f32,
    /// `joints.<axis>.max_velocity_deg_s`.
    pub max_velocity_deg_s: f32,
    /// `joints.<axis>.max_acceleration_deg_s2`.
    pub max_acceleration_deg_s2: f32,
    /// `motion.gain.<axis>`.
    pub gain: f32,
    /// `motion.neutral_deg.<axis>`.
    pub neutral_deg: f32,
}

/// `motion.idle`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdleTunables {
    /// `motion.idle.enabled`.
    pub enabled: bool,
    /// `motion.idle.amplitude_deg`.
    pub amplitude_deg: f32,
    /// `motion.idle.period_s`.
    pub period_s: f32,
    /// `motion.idle.after_silence_s`.
    pub after_silence_s: f32,
}

/// Everything `nod tune` lets a person change: per joint its limits and motion, and the
/// shaping shared by all joints. IDs, models, directions, offsets and the bus are not here:
/// they are set once with `nod scan` / `nod jog` and an editor, not while the head moves.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tunables {
    /// Pitch, yaw, roll.
    pub joints: [JointTunables; 3],
    /// `motion.smoothing_s`.
    pub smoothing_s: f32,
    /// `motion.deadband_deg`.
    pub deadband_deg: f32,
    /// `motion.ease_s`.
    pub ease_s: f32,
    /// `motion.idle`.
    pub idle: IdleTunables,
}

impl Tunables {
    /// The settings of `robot` as its robot.toml gives them (limits before the load margin).
    pub fn of(robot: &Robot) -> Self {
        let cfg = &robot.shaper;
        Self {
            joints: std::array::from_fn(|k| {
                let j = &cfg.joints[k];
                let (lo, hi) = robot.limits[k];
                JointTunables {
                    min_deg: lo.0,
                    max_deg: hi.0,
                    load_margin_deg: j.min.0 - lo.0,
                    max_velocity_deg_s: j.max_velocity.0,
                    max_acceleration_deg_s2: j.max_acceleration.0,
                    gain: cfg.gain[k],
                    neutral_deg: cfg.neutral[k].0,
                }
            }),
            smoothing_s: cfg.smoothing_s,
            deadband_deg: cfg.deadband.0,
            ease_s: cfg.ease_s,
            idle: IdleTunables {
                enabled: cfg.idle.enabled,
                amplitude_deg: cfg.idle.amplitude.0,
                period_s: cfg.idle.period_s,
                after_silence_s: cfg.idle.after_silence_s,
            },
        }
    }

    /// Writes these settings into a robot.toml document, changing only their values: every
    /// comment, blank line and other key stays as it was. A zero load margin is not added to
    /// a joint that had none.
    pub fn write_into(&self, doc: &mut DocumentMut) {
        let root = doc.as_item_mut();
        for (axis, j) in Axis::ALL.iter().zip(&self.joints) {
            let name = axis.name();
            if let Some(joint) = child(root, &["joints", name]) {
                set(joint, "min_deg", j.min_deg);
                set(joint, "max_deg", j.max_deg);
                let had_margin = joint
                    .as_table_like()
                    .is_some_and(|t| t.contains_key("load_margin_deg"));
                if j.load_margin_deg != 0.0 || had_margin {
                    set(joint, "load_margin_deg", j.load_margin_deg);
                }
                set(joint, "max_velocity_deg_s", j.max_velocity_deg_s);
                set(joint, "max_acceleration_deg_s2", j.max_acceleration_deg_s2);
            }
            if let Some(gain) = child(root, &["motion", "gain"]) {
                set(gain, name, j.gain);
            }
            if let Some(neutral) = child(root, &["motion", "neutral_deg"]) {
                set(neutral, name, j.neutral_deg);
            }
        }
        if let Some(motion) = child(root, &["motion"]) {
            set(motion, "smoothing_s", self.smoothing_s);
            set(motion, "deadband_deg", self.deadband_deg);
            set(motion, "ease_s", self.ease_s);
        }
        if let Some(idle) = child(root, &["motion", "idle"]) {
            let enabled = self.idle.enabled;
            if value_of(idle, "enabled").and_then(Value::as_bool) != Some(enabled) {
                replace(idle, "enabled", Value::from(enabled));
            }
            set(idle, "amplitude_deg", self.idle.amplitude_deg);
            set(idle, "period_s", self.idle.period_s);
            set(idle, "after_silence_s", self.idle.after_silence_s);
        }
    }

    /// The settings as the page shows them, every number as typed (see [`decimal`]).
    pub fn to_json(&self) -> serde_json::Value {
        let shown = serde_json::to_string(self).unwrap_or_default();
        serde_json::from_str(&shown).unwrap_or_default()
    }

    /// robot.toml `base` (its text) with these settings, and the robot it describes: checked
    /// as any robot.toml is (`path` names it in errors), so a value out of range is refused
    /// with its key and range.
    pub fn apply_to(&self, base: &str, path: Option<&Path>) -> Result<(String, Robot), TuneError> {
        let mut doc: DocumentMut = base.parse().map_err(|e: toml_edit::TomlError| {
            TuneError::Base(e.to_string().trim_end().to_string())
        })?;
        self.write_into(&mut doc);
        let text = doc.to_string();
        let robot = Robot::parse(&text, path)?;
        Ok((text, robot))
    }
}

/// The table (or inline table) at `path` below `item`. robot.toml was checked when it was
/// read, so every table the settings live in is there.
fn child<'a>(item: &'a mut Item, path: &[&str]) -> Option<&'a mut Item> {
    path.iter()
        .try_fold(item, |at, key| at.as_table_like_mut()?.get_mut(key))
}

fn value_of<'a>(table: &'a Item, key: &str) -> Option<&'a Value> {
    table.as_table_like()?.get(key)?.as_value()
}

/// Sets `key` in a table (or inline table) to a number, unless it already holds it: an
/// unchanged setting keeps its text (`0.010` stays `0.010`). A new number is written as the
/// shortest decimal that reads back as `x` (0.1, not 0.10000000149).
fn set(table: &mut Item, key: &str, x: f32) {
    let old = value_of(table, key).and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)));
    if old.is_some_and(|o| o as f32 == x) {
        return;
    }
    replace(table, key, Value::from(decimal(x)));
}

/// `x` as the f64 of its shortest decimal (0.01, not 0.009999999776482582): how a setting
/// typed as 0.01 is written to a file or shown on a page.
pub fn decimal(x: f32) -> f64 {
    x.to_string().parse().unwrap_or(f64::from(x))
}

/// Replaces the value in place, so the key, the comments above it and the spacing around the
/// value stay; a missing key is added at the end of its table.
fn replace(table: &mut Item, key: &str, value: Value) {
    let Some(t) = table.as_table_like_mut() else {
        return;
    };
    match t.get_mut(key).and_then(Item::as_value_mut) {
        Some(old) => {
            let decor = old.decor().clone();
            *old = value;
            *old.decor_mut() = decor;
        }
        None => {
            t.insert(key, Item::Value(value));
        }
    }
}

/// Why tuned settings could not become a robot.
#[derive(Debug, thiserror::Error)]
pub enum TuneError {
    /// The robot.toml being tuned is not TOML (it was read and checked before, so this means
    /// it changed on disk).
    #[error("robot.toml is not valid TOML: {0}")]
    Base(String),
    /// A setting out of range (the key and its range are named).
    #[error(transparent)]
    Robot(#[from] RobotError),
}

/// The text a robot was read from: its file, or the built-in default.
pub fn source_text(robot: &Robot) -> std::io::Result<String> {
    match &robot.source {
        Some(p) => std::fs::read_to_string(p),
        None => Ok(DEFAULT_TOML.to_string()),
    }
}

/// The shaper of a tuning session's live head: the robot's limits, speeds, deadband and
/// neutral pose, with gain 1, no smoothing and no idle motion, so a target is the pose
/// itself. A clip is played as setpoints already shaped with the whole configuration
/// ([`Preview`]): through this shaper they pass unchanged, within the limits the servos were
/// given.
pub fn live_config(robot: &Robot) -> shaper::Config {
    let mut cfg = robot.shaper;
    cfg.idle.enabled = false;
    cfg.smoothing_s = 0.0;
    cfg.gain = [1.0; 3];
    cfg
}

/// What shaping does to a clip under some settings: the raw and shaped angles and the
/// `nod limits` report.
#[derive(Debug, Clone)]
pub struct Preview {
    /// The setpoints at the control rate, easing in from and out to neutral.
    pub shaped: Shaped,
    /// The raw angles at the setpoints' times.
    pub raw: Vec<[f32; 3]>,
    /// Per axis: time at the limits, peak speeds and accelerations, added delay.
    pub report: [AxisReport; 3],
}

impl Preview {
    /// Shapes `clip` as `robot` would, from its neutral pose.
    pub fn new(clip: &Trajectory, robot: &Robot) -> Self {
        let cfg = &robot.shaper;
        let shaped = shape(clip, cfg, cfg.neutral.map(|d: Degrees| d.0));
        let raw = shaped.time_s.iter().map(|&t| clip.at(t).0).collect();
        let report = report(clip, &shaped);
        Self {
            shaped,
            raw,
            report,
        }
    }

    /// The preview as the page draws it: at most `points` samples per curve (every n-th, the
    /// extremes of each stretch kept so a clipped peak still shows), the limits the shaper
    /// commands, and the report.
    pub fn to_json(&self, robot: &Robot, points: usize) -> serde_json::Value {
        let n = self.shaped.time_s.len();
        let step = n.div_ceil(points.max(1)).max(1);
        let pick = |series: &dyn Fn(usize) -> f32| -> Vec<f64> {
            (0..n)
                .step_by(step)
                .map(|i| {
                    let end = (i + step).min(n);
                    let (lo, hi) = (i..end)
                        .map(series)
                        .fold((f32::MAX, f32::MIN), |(a, b), x| (a.min(x), b.max(x)));
                    let mid = series(i);
                    // The stretch's extreme farthest from its first sample.
                    decimal(if (hi - mid).abs() > (mid - lo).abs() {
                        hi
                    } else {
                        lo
                    })
                })
                .collect()
        };
        let axes: Vec<serde_json::Value> = (0..3)
            .map(|k| {
                let j = &robot.shaper.joints[k];
                let mut axis = self.report[k].to_json();
                axis.extend([
                    ("axis".into(), Axis::ALL[k].name().into()),
                    ("raw".into(), pick(&|i| self.raw[i][k]).into()),
                    (
                        "shaped".into(),
                        pick(&|i| self.shaped.setpoints[i][k]).into(),
                    ),
                    ("commanded_min_deg".into(), decimal(j.min.0).into()),
                    ("commanded_max_deg".into(), decimal(j.max.0).into()),
                ]);
                serde_json::Value::Object(axis)
            })
            .collect();
        let times: Vec<f64> = self.shaped.time_s.iter().copied().step_by(step).collect();
        serde_json::json!({ "time_s": times, "axes": axes })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn default_robot() -> Robot {
        Robot::load(None).expect("default")
    }

    #[test]
    fn unchanged_settings_write_back_the_same_text() {
        let robot = default_robot();
        let (text, back) = Tunables::of(&robot)
            .apply_to(DEFAULT_TOML, None)
            .expect("valid");
        assert_eq!(text, DEFAULT_TOML);
        assert_eq!(back, robot);
    }

    #[test]
    fn edits_change_only_their_values_and_keep_every_comment() {
        let robot = default_robot();
        let mut t = Tunables::of(&robot);
        t.joints[0].max_deg = 12.5;
        t.joints[1].load_margin_deg = 2.0;
        t.joints[2].gain = 0.1;
        t.idle.enabled = false;
        t.smoothing_s = 0.05;
        let (text, back) = t.apply_to(DEFAULT_TOML, None).expect("valid");
        for line in DEFAULT_TOML
            .lines()
            .filter(|l| l.trim_start().starts_with('#'))
        {
            assert!(text.contains(line), "lost the comment `{line}`");
        }
        assert!(text.contains("max_deg = 12.5\n"), "{text}");
        assert!(text.contains("roll = 0.1 }"), "{text}");
        assert!(text.contains("smoothing_s = 0.05\n"), "{text}");
        assert!(text.contains("enabled = false\n"), "{text}");
        // Yaw had no margin: it is added, the other joints keep theirs or none.
        let margins = |t: &str| t.matches("load_margin_deg = ").count();
        assert_eq!(margins(&text), margins(DEFAULT_TOML) + 1, "{text}");
        let yaw = &text
            [text.find("[joints.yaw]").expect("yaw")..text.find("[joints.roll]").expect("roll")];
        assert!(yaw.contains("load_margin_deg = 2.0\n"), "{yaw}");
        assert_eq!(back.limits[0].1, Degrees(12.5));
        assert_eq!(back.shaper.joints[0].max, Degrees(11.0));
        assert_eq!(back.shaper.joints[1].max, Degrees(58.0));
        assert_eq!(back.shaper.gain[2], 0.1);
        assert!(!back.shaper.idle.enabled);
        assert_eq!(Tunables::of(&back), t);
        // Only the edited lines differ: four changed, one added.
        let new: Vec<&str> = text.lines().filter(|l| !DEFAULT_TOML.contains(l)).collect();
        assert_eq!(
            new,
            [
                "max_deg = 12.5",
                "load_margin_deg = 2.0",
                "gain = { pitch = 1.0, yaw = 1.0, roll = 0.1 }",
                "smoothing_s = 0.05",
                "enabled = false"
            ]
        );
        assert_eq!(text.lines().count(), DEFAULT_TOML.lines().count() + 1);
    }

    #[test]
    fn a_value_out_of_range_is_refused_with_its_key() {
        let mut t = Tunables::of(&default_robot());
        t.joints[0].max_deg = -40.0;
        let e = t
            .apply_to(DEFAULT_TOML, Some(Path::new("robot.toml")))
            .expect_err("out of range");
        assert!(
            e.to_string()
                .contains("joints.pitch.max_deg = -40 is outside the allowed range"),
            "{e}"
        );
        let e = Tunables::of(&default_robot())
            .apply_to("[joints", None)
            .expect_err("not toml");
        assert!(matches!(e, TuneError::Base(_)), "{e}");
    }

    #[test]
    fn the_live_shaper_passes_a_pose_through_and_keeps_the_limits() {
        let mut robot = default_robot();
        robot.shaper.gain = [0.0; 3];
        robot.shaper.neutral[1] = Degrees(5.0);
        let cfg = live_config(&robot);
        assert_eq!(cfg.gain, [1.0; 3]);
        assert_eq!(cfg.neutral, robot.shaper.neutral);
        assert_eq!(cfg.joints, robot.shaper.joints);
        assert!(!cfg.idle.enabled && cfg.smoothing_s == 0.0);
    }

    #[test]
    fn a_tighter_limit_changes_the_preview_and_holds_in_it() {
        let clip = Trajectory {
            time_s: (0..600).map(|i| f64::from(i) * 0.01).collect(),
            angles: (0..600)
                .map(|i| {
                    let x = (f64::from(i) * 0.02).sin() as f32;
                    [10.0 * x, 20.0 * x, 5.0 * x]
                })
                .collect(),
            speech: vec![true; 600],
        };
        let robot = default_robot();
        let wide = Preview::new(&clip, &robot);
        let mut t = Tunables::of(&robot);
        t.joints[0].max_deg = 4.0;
        let (_, tight_robot) = t.apply_to(DEFAULT_TOML, None).expect("valid");
        let tight = Preview::new(&clip, &tight_robot);
        let peak = |p: &Preview| {
            p.shaped
                .setpoints
                .iter()
                .map(|s| s[0])
                .fold(f32::MIN, f32::max)
        };
        assert!(peak(&wide) > 9.0, "{}", peak(&wide));
        assert!(peak(&tight) <= 2.5 + 1e-4, "{}", peak(&tight));
        assert!(tight.report[0].at_limit_share > wide.report[0].at_limit_share);
        let json = tight.to_json(&tight_robot, 100);
        let shaped = json["axes"][0]["shaped"].as_array().expect("series");
        assert!(shaped.len() <= 100 && shaped.len() > 50, "{}", shaped.len());
        let drawn = shaped
            .iter()
            .filter_map(|v| v.as_f64())
            .fold(f64::MIN, f64::max);
        assert!((drawn - f64::from(peak(&tight))).abs() < 1e-3, "{drawn}");
        assert_eq!(json["axes"][0]["commanded_max_deg"], 2.5);
    }
}
