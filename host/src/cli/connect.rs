//! Which robot a command drives and opening its bus: a serial port (`--port`, else
//! robot.toml's; `auto` = discovery), or an in-process simulated head on a pty (`--sim`, or no
//! robot configured and no port given). A port the user names is always the real bus.

use anyhow::Result;
use nod::bus::port;
use nod::bus::servos::Servos;
use nod::robot::Robot;
use std::path::PathBuf;
use std::time::Duration;

/// The in-process simulated head serving a bus.
#[cfg(feature = "sim")]
pub type SimHead = nod_sim::server::Server;
/// Built without the simulator: there is never a simulated head.
#[cfg(not(feature = "sim"))]
pub enum SimHead {}

/// The refusal of a build without the simulator, for a command that would need it.
#[cfg(not(feature = "sim"))]
pub fn no_sim() -> anyhow::Error {
    anyhow::anyhow!(
        "this nod was built without the simulated head (cargo feature `sim`): name the robot's \
         serial port with --port or in robot.toml, or build nod with `--features sim`"
    )
}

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
    pub sim: Option<SimHead>,
    /// The port's path.
    pub path: String,
}

impl Connection {
    /// Lets `d` pass for the head: simulated time in lockstep, else the wall clock.
    pub fn settle(&self, d: Duration) {
        match &self.sim {
            #[cfg(feature = "sim")]
            Some(s) if s.is_lockstep() => s.advance(d.as_secs_f64()),
            _ => std::thread::sleep(d),
        }
    }

    /// Whether time only passes when told ([`Connection::settle`]): a lockstep simulated head.
    pub fn is_lockstep(&self) -> bool {
        match &self.sim {
            #[cfg(feature = "sim")]
            Some(s) => s.is_lockstep(),
            _ => false,
        }
    }
}

/// Opens the bus at `dest` for `robot`; a simulated head runs in lockstep (one control period
/// per goal packet) when `lockstep`, else in real time.
pub fn connect(robot: &Robot, dest: &Destination, lockstep: bool) -> Result<Connection> {
    match dest {
        #[cfg(feature = "sim")]
        Destination::Sim => {
            use nod_sim::server::{Clock, Options, Server};
            let clock = if lockstep {
                Clock::Lockstep {
                    period_s: 1.0 / f64::from(robot.shaper.control_rate_hz),
                }
            } else {
                Clock::RealTime
            };
            let options = Options {
                clock,
                ..Options::default()
            };
            let server = Server::start(super::sim::world_for(robot)?, options)?;
            let path = server.path().display().to_string();
            let servos = Servos::open(&path, robot.bus.baud_rate, robot.shaper.joints)?;
            Ok(Connection {
                servos,
                sim: Some(server),
                path,
            })
        }
        #[cfg(not(feature = "sim"))]
        Destination::Sim => {
            let _ = lockstep;
            Err(no_sim())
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
