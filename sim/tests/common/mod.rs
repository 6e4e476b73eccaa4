//! Shared set-up of the simulated head's tests.
#![allow(dead_code)]

use nod_core::joint::{Direction, Joint};
use nod_core::servo::Model;
use nod_core::units::{DegPerSec, DegPerSec2, Degrees, Ticks};

/// The default robot's mounting: pitch ID 2, yaw ID 1 (reversed), roll ID 3, centred at 2048.
pub fn joints() -> [Joint; 3] {
    let j = |id, direction| Joint {
        id,
        model: Model::Xm430W350,
        direction,
        zero_offset: Ticks(2048),
        min: Degrees(-60.0),
        max: Degrees(60.0),
        max_velocity: DegPerSec(150.0),
        max_acceleration: DegPerSec2(1200.0),
    };
    [
        j(2, Direction::Normal),
        j(1, Direction::Reversed),
        j(3, Direction::Normal),
    ]
}
