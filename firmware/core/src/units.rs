//! Units as types: an angle in degrees, radians or servo ticks is a different type, so one can
//! never be sent where another is expected. Conversions between degrees and ticks need a joint's
//! calibration ([`crate::joint::Joint`]), so they live there.

use core::ops::{Add, Mul, Neg, Sub};

macro_rules! unit {
    ($(#[$doc:meta])* $name:ident, $inner:ty) => {
        $(#[$doc])*
        #[derive(
            Debug, Clone, Copy, PartialEq, PartialOrd, Default, serde::Serialize, serde::Deserialize,
        )]
        pub struct $name(pub $inner);

        impl Add for $name {
            type Output = Self;
            fn add(self, o: Self) -> Self {
                Self(self.0 + o.0)
            }
        }

        impl Sub for $name {
            type Output = Self;
            fn sub(self, o: Self) -> Self {
                Self(self.0 - o.0)
            }
        }

        impl Neg for $name {
            type Output = Self;
            fn neg(self) -> Self {
                Self(-self.0)
            }
        }
    };
}

unit!(
    /// An angle in degrees.
    Degrees,
    f32
);
unit!(
    /// An angle in radians.
    Radians,
    f32
);
unit!(
    /// Angular velocity, degrees per second.
    DegPerSec,
    f32
);
unit!(
    /// Angular acceleration, degrees per second squared.
    DegPerSec2,
    f32
);
unit!(
    /// A servo position in encoder ticks (Dynamixel Goal/Present Position).
    Ticks,
    i32
);

impl Mul<f32> for Degrees {
    type Output = Degrees;
    fn mul(self, k: f32) -> Degrees {
        Degrees(self.0 * k)
    }
}

impl From<Degrees> for Radians {
    fn from(d: Degrees) -> Radians {
        Radians(d.0 * (core::f32::consts::PI / 180.0))
    }
}

impl From<Radians> for Degrees {
    fn from(r: Radians) -> Degrees {
        Degrees(r.0 * (180.0 / core::f32::consts::PI))
    }
}

impl Degrees {
    /// True unless NaN or infinite.
    pub fn is_finite(self) -> bool {
        self.0.is_finite()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn degrees_and_radians_round_trip() {
        let r: Radians = Degrees(90.0).into();
        assert!((r.0 - core::f32::consts::FRAC_PI_2).abs() < 1e-6);
        let d: Degrees = Radians(core::f32::consts::PI).into();
        assert!((d.0 - 180.0).abs() < 1e-4);
        assert_eq!(Degrees(2.0) - Degrees(0.5), Degrees(1.5));
        assert_eq!(-Ticks(3), Ticks(-3));
    }
}
