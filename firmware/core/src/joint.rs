//! One joint's calibration and limits: how its degrees map to its servo's ticks.

use crate::servo::Model;
use crate::units::{DegPerSec, DegPerSec2, Degrees, Ticks};

/// Which way the servo turns for a positive head angle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Direction {
    /// Positive angle = increasing ticks.
    Normal,
    /// Positive angle = decreasing ticks (servo mounted the other way round).
    Reversed,
}

/// A joint: servo, calibration and limits.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Joint {
    /// Dynamixel ID on the bus.
    pub id: u8,
    /// Servo model.
    pub model: Model,
    /// Mounting direction.
    pub direction: Direction,
    /// Ticks at which the head angle is 0° (2048 = the servo's centre).
    pub zero_offset: Ticks,
    /// Lowest head angle.
    pub min: Degrees,
    /// Highest head angle.
    pub max: Degrees,
    /// Velocity limit.
    pub max_velocity: DegPerSec,
    /// Acceleration limit.
    pub max_acceleration: DegPerSec2,
}

impl Joint {
    /// Degrees per tick for this joint's servo.
    pub fn degrees_per_tick(&self) -> f32 {
        360.0 / self.model.ticks_per_turn() as f32
    }

    fn sign(&self) -> f32 {
        match self.direction {
            Direction::Normal => 1.0,
            Direction::Reversed => -1.0,
        }
    }

    /// The servo position for a head angle (rounded to the nearest tick).
    pub fn to_ticks(&self, angle: Degrees) -> Ticks {
        let t = self.sign() * angle.0 / self.degrees_per_tick();
        // Round half away from zero without std.
        let rounded = if t >= 0.0 {
            (t + 0.5) as i32
        } else {
            (t - 0.5) as i32
        };
        Ticks(self.zero_offset.0 + rounded)
    }

    /// The head angle for a servo position.
    pub fn to_degrees(&self, ticks: Ticks) -> Degrees {
        Degrees(self.sign() * (ticks.0 - self.zero_offset.0) as f32 * self.degrees_per_tick())
    }

    /// `angle` clamped into `[min, max]`.
    pub fn clamp(&self, angle: Degrees) -> Degrees {
        Degrees(angle.0.clamp(self.min.0, self.max.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn joint(direction: Direction) -> Joint {
        Joint {
            id: 1,
            model: Model::Xm430W350,
            direction,
            zero_offset: Ticks(2048),
            min: Degrees(-30.0),
            max: Degrees(30.0),
            max_velocity: DegPerSec(120.0),
            max_acceleration: DegPerSec2(600.0),
        }
    }

    #[test]
    fn ticks_follow_direction_offset_and_resolution() {
        let n = joint(Direction::Normal);
        assert_eq!(n.to_ticks(Degrees(0.0)), Ticks(2048));
        assert_eq!(n.to_ticks(Degrees(90.0)), Ticks(3072));
        assert_eq!(n.to_ticks(Degrees(-90.0)), Ticks(1024));
        assert_eq!(
            n.to_ticks(Degrees(0.05)),
            Ticks(2049),
            "0.05° rounds to one tick (0.088°)"
        );
        assert_eq!(n.to_ticks(Degrees(0.04)), Ticks(2048));
        let r = joint(Direction::Reversed);
        assert_eq!(r.to_ticks(Degrees(90.0)), Ticks(1024));
        assert_eq!(r.to_degrees(Ticks(1024)), Degrees(90.0));
        for t in [0, 1000, 2048, 2049, 4095] {
            assert_eq!(n.to_ticks(n.to_degrees(Ticks(t))), Ticks(t));
            assert_eq!(r.to_ticks(r.to_degrees(Ticks(t))), Ticks(t));
        }
        assert_eq!(n.clamp(Degrees(45.0)), Degrees(30.0));
        assert!((n.degrees_per_tick() - 0.087_890_625).abs() < 1e-9);
    }
}
