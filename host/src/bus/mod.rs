//! The servo bus stage: finding the adapter ([`port`]), the Dynamixel backend ([`servos`]) and
//! the control loop that streams shaped setpoints to it ([`control`]); or, with a safety
//! bridge between nod and the servos, the link to it ([`bridge`]) and the loop that streams
//! targets through it ([`bridged`]). The same code drives a real robot and the simulated head
//! (whose bus is a pty).

pub mod bridge;
pub mod bridged;
pub mod control;
mod error;
pub mod jog;
pub mod port;
pub mod servos;
mod transfer;
