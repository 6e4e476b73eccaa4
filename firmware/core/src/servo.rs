//! Dynamixel X-series models a head is built from (ROBOTIS e-manual figures).

use crate::units::DegPerSec;

/// A servo model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Model {
    /// XM430-W350 (model number 1020): 46 rpm no-load at 12 V, 4.1 N·m stall.
    Xm430W350,
    /// XL430-W250 (model number 1060): 57 rpm no-load at 11.1 V.
    Xl430W250,
    /// XL330-M288 (model number 1200): 103 rpm no-load at 5 V.
    Xl330M288,
}

impl Model {
    /// Every model nod knows.
    pub const ALL: [Model; 3] = [Model::Xm430W350, Model::Xl430W250, Model::Xl330M288];

    /// The Model Number register value.
    pub fn number(self) -> u16 {
        match self {
            Model::Xm430W350 => 1020,
            Model::Xl430W250 => 1060,
            Model::Xl330M288 => 1200,
        }
    }

    /// The name as in the e-manual and `robot.toml`.
    pub fn name(self) -> &'static str {
        match self {
            Model::Xm430W350 => "XM430-W350",
            Model::Xl430W250 => "XL430-W250",
            Model::Xl330M288 => "XL330-M288",
        }
    }

    /// The model with this Model Number register value.
    pub fn from_number(n: u16) -> Option<Model> {
        Model::ALL.into_iter().find(|m| m.number() == n)
    }

    /// Looks a model up by name (case-insensitive) or model number.
    pub fn parse(s: &str) -> Option<Model> {
        Model::ALL
            .into_iter()
            .find(|m| m.name().eq_ignore_ascii_case(s) || s.parse::<u16>().ok() == Some(m.number()))
    }

    /// Encoder ticks per full turn (all X-series: 4096, 0.088° per tick).
    pub fn ticks_per_turn(self) -> i32 {
        4096
    }

    /// No-load speed at rated voltage: the ceiling for any velocity limit.
    pub fn max_speed(self) -> DegPerSec {
        let rpm = match self {
            Model::Xm430W350 => 46.0,
            Model::Xl430W250 => 57.0,
            Model::Xl330M288 => 103.0,
        };
        DegPerSec(rpm * 6.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn models_parse_by_name_or_number() {
        assert_eq!(Model::parse("xm430-w350"), Some(Model::Xm430W350));
        assert_eq!(Model::parse("1200"), Some(Model::Xl330M288));
        assert_eq!(Model::parse("AX-12"), None);
        assert_eq!(Model::Xl430W250.max_speed(), DegPerSec(342.0));
    }
}
