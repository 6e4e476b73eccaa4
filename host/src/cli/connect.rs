//! Opening the servo bus for a command: the robot's port (`--port`, or robot.toml's, `auto` =
//! discovery), or an in-process simulated head on a pty (`--sim`, or no robot.toml).

use super::sim::world_for;
use anyhow::Result;
use nod::bus::port;
use nod::bus::servos::Servos;
use nod::robot::Robot;
use nod_sim::server::{Options, Server};
use std::path::PathBuf;

/// Which robot a command drives (the options speak, listen, scan and jog share).
#[derive(clap::Args)]
pub struct Target {
    /// Robot configuration (missing = the built-in default, on the simulated head).
    #[arg(long, default_value = "robot.toml")]
    pub robot: PathBuf,
    /// Drive the simulated head even when a robot is configured.
    #[arg(long)]
    pub sim: bool,
    /// Serial port, overriding robot.toml's bus.port ("auto" finds a U2D2 / FTDI adapter).
    #[arg(long)]
    pub port: Option<String>,
}

/// An open bus, with the simulator serving it when simulated.
pub struct Connection {
    /// The servos.
    pub servos: Servos,
    /// The simulated head, when the bus is simulated.
    pub sim: Option<Server>,
    /// The port's path.
    pub path: String,
}

/// Whether a command drives the simulated head: asked for, or no robot configured.
pub fn wants_sim(robot: &Robot, sim: bool) -> bool {
    sim || robot.source.is_none()
}

/// Opens the bus `robot` describes (or a simulated one with `options`).
pub fn connect(
    robot: &Robot,
    port_override: Option<&str>,
    sim: bool,
    options: Options,
) -> Result<Connection> {
    if wants_sim(robot, sim) {
        let server = Server::start(world_for(robot)?, options)?;
        let path = server.path().display().to_string();
        let servos = Servos::open(&path, robot.bus.baud_rate, robot.shaper.joints)?;
        return Ok(Connection {
            servos,
            sim: Some(server),
            path,
        });
    }
    let path = port::resolve(port_override.unwrap_or(&robot.bus.port))?;
    let servos = Servos::open(&path, robot.bus.baud_rate, robot.shaper.joints)?;
    Ok(Connection {
        servos,
        sim: None,
        path,
    })
}
