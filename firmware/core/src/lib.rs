//! nod's `#![no_std]` core, written once for the host and the microcontroller next to the servos:
//! units that cannot be mixed up, servo models, joint calibration (degrees ↔ ticks) and the
//! motion shaper that turns predicted angles into safe servo setpoints.
//!
//! Nothing here allocates, reads a clock or touches hardware: time is an argument, so every
//! behaviour is deterministic and testable on the host in milliseconds.
#![no_std]

#[cfg(test)]
extern crate std;

pub mod joint;
pub mod link;
pub mod protocol;
pub mod servo;
pub mod shaper;
pub mod units;

/// Head axes, in the order every `[T; 3]` here uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    /// Nod (+ chin down).
    Pitch = 0,
    /// Turn (+ toward the robot's right).
    Yaw = 1,
    /// Tilt.
    Roll = 2,
}

impl Axis {
    /// All axes, in array order.
    pub const ALL: [Axis; 3] = [Axis::Pitch, Axis::Yaw, Axis::Roll];

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Axis::Pitch => "pitch",
            Axis::Yaw => "yaw",
            Axis::Roll => "roll",
        }
    }
}
