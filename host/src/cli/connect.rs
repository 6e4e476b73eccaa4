//! Which robot a command drives and opening its bus: a serial port (`--port`, else
//! robot.toml's; `auto` = discovery), or an in-process simulated head on a pty (`--sim`, or no
//! robot configured and no port given). A port the user names is always the real bus.

use super::sim::world_for;
use anyhow::Result;
use nod::bus::port;
use nod::bus::servos::Servos;
use nod::robot::Robot;
use nod_sim::server::{Options, Server};
use std::path::PathBuf;

/// Which robot a command drives (the options speak, listen, scan, jog and config apply share).
#[derive(clap::Args)]
pub struct Target {
    /// Robot configuration (default: ./robot.toml when there is one, else the built-in
    /// default; a named file must exist).
    #[arg(long, value_name = "robot.toml")]
    pub robot: Option<PathBuf>,
    /// Drive the simulated head even when a robot is configured.
    #[arg(long, conflicts_with = "port")]
    pub sim: bool,
    /// Serial port, overriding robot.toml's bus.port ("auto" finds a U2D2 / FTDI adapter).
    /// Always the real bus: with no robot.toml, the built-in default robot on this port.
    #[arg(long)]
    pub port: Option<String>,
}

/// Where a command's setpoints go.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Destination {
    /// The simulated head.
    Sim,
    /// A serial port as given (`auto` not yet resolved).
    Port(String),
}

impl Target {
    /// The robot and where to drive it.
    pub fn resolve(&self) -> Result<(Robot, Destination)> {
        let robot = Robot::find(self.robot.as_deref())?;
        let dest = match (&self.port, self.sim) {
            (_, true) => Destination::Sim,
            (Some(p), false) => Destination::Port(p.clone()),
            (None, false) if robot.source.is_some() => Destination::Port(robot.bus.port.clone()),
            (None, false) => Destination::Sim,
        };
        Ok((robot, dest))
    }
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

/// Opens the bus at `dest` for `robot` (a simulated one run with `options`).
pub fn connect(robot: &Robot, dest: &Destination, options: Options) -> Result<Connection> {
    match dest {
        Destination::Sim => {
            let server = Server::start(world_for(robot)?, options)?;
            let path = server.path().display().to_string();
            let servos = Servos::open(&path, robot.bus.baud_rate, robot.shaper.joints)?;
            Ok(Connection {
                servos,
                sim: Some(server),
                path,
            })
        }
        Destination::Port(p) => {
            let path = port::resolve(p)?;
            let servos = Servos::open(&path, robot.bus.baud_rate, robot.shaper.joints)?;
            Ok(Connection {
                servos,
                sim: None,
                path,
            })
        }
    }
}
