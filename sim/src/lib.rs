//! nod's simulated head: three Dynamixel X servos on a simulated bus driving a MuJoCo
//! pan-tilt-roll head, served on a pseudo-terminal so every client — nod itself, ROBOTIS's SDK —
//! talks to it as to a real U2D2.
//!
//! Layers, bottom up: [`table`] and [`servo`] are the servo firmware (control table, Protocol
//! 2.0 instructions, [`profile`] generator, position loop); [`bus`] puts servos on one byte
//! stream; [`head`] is the MuJoCo model; [`world`] joins them; [`faults`] injects what goes
//! wrong on real buses; [`server`] serves it all on a pty with a lockstep or real-time clock.

pub mod bus;
pub mod faults;
pub mod head;
pub mod profile;
pub mod render;
pub mod server;
pub mod servo;
pub mod table;
pub mod world;
