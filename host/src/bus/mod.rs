//! The servo bus stage: finding the adapter ([`port`]), the Dynamixel backend ([`servos`]) and
//! the control loop that streams shaped setpoints to it ([`control`]). The same code drives a
//! real robot and the simulated head (whose bus is a pty).

pub mod control;
mod error;
pub mod port;
pub mod servos;
mod transfer;
