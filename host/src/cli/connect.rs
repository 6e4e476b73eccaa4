//! Which robot a command drives and opening its bus: a serial port (`--port`, else
//! robot.toml's; `auto` = discovery), or an in-process simulated head on a pty (`--sim`, or no
//! robot configured and no port given). A port the user names is always the real bus, or the
//! safety bridge's link when robot.toml's `bus.link` is `"bridge"`.

use anyhow::{Result, bail};
use nod::bus::bridge::Bridge;
use nod::bus::control::{Clock, Plan, RunError, Summary, Targets};
use nod::bus::port;
use nod::bus::servos::Servos;
use nod::robot::{Link, Robot};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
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

/// The head a run drives: its servos' bus, or a safety bridge in front of them.
#[allow(
    clippy::large_enum_variant,
    reason = "one per process, opened once: the link's fixed buffers stay inline"
)]
pub enum Head {
    /// nod is the bus master (a U2D2, or the simulated head).
    Direct(Connection),
    /// The bridge is.
    Bridge(Bridge),
}

impl Head {
    /// The port's path.
    pub fn path(&self) -> &str {
        match self {
            Head::Direct(c) => &c.path,
            Head::Bridge(b) => b.path(),
        }
    }

    /// Runs `plan` with targets from `targets` on this head.
    pub fn run_with(
        &mut self,
        plan: &Plan<'_>,
        targets: &mut dyn Targets,
        clock: &mut impl Clock,
        stop: &AtomicBool,
    ) -> Result<Summary, RunError> {
        match self {
            Head::Direct(c) => {
                nod::bus::control::run_with(&mut c.servos, plan, targets, clock, stop)
            }
            Head::Bridge(b) => nod::bus::bridged::run_with(b, plan, targets, clock, stop),
        }
    }
}

/// Opens the head at `dest`: through the safety bridge when robot.toml's `bus.link` says so
/// and a port is the destination (the simulated head is always driven directly), else as
/// [`connect`] does, then checks the servos are set up as robot.toml says.
pub fn open_head(robot: &Robot, dest: &Destination, lockstep: bool) -> Result<Head> {
    match (dest, robot.bus.link) {
        (Destination::Port(p), Link::Bridge) => {
            Ok(Head::Bridge(Bridge::open(p, robot.bus.baud_rate)?))
        }
        (Destination::Sim, Link::Bridge) => {
            eprintln!(
                "nod: --sim drives the simulated head directly, not through robot.toml's bridge \
                 (`nod sim --bridge` puts the firmware in between)"
            );
            open_direct(robot, dest, lockstep)
        }
        _ => open_direct(robot, dest, lockstep),
    }
}

fn open_direct(robot: &Robot, dest: &Destination, lockstep: bool) -> Result<Head> {
    let mut c = connect_any(robot, dest, lockstep)?;
    c.servos.check_ready()?;
    Ok(Head::Direct(c))
}

/// Opens the bus at `dest` for `robot`; a simulated head runs in lockstep (one control period
/// per goal packet) when `lockstep`, else in real time. Refused for a bridge's link: the
/// commands that use this talk to the servos themselves.
pub fn connect(robot: &Robot, dest: &Destination, lockstep: bool) -> Result<Connection> {
    if robot.bus.link == Link::Bridge && matches!(dest, Destination::Port(_)) {
        bail!(
            "robot.toml's bus.link is \"bridge\": this command talks to the servos themselves, \
             which the bridge masters; connect their bus directly (bus.link = \"direct\" and \
             the U2D2's port), or use --sim"
        );
    }
    connect_any(robot, dest, lockstep)
}

fn connect_any(robot: &Robot, dest: &Destination, lockstep: bool) -> Result<Connection> {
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
                on_start: super::sim::realtime_bus(&clock),
                clock,
                ..Options::default()
            };
            let server = Server::start(super::sim::world_for(robot)?, options)?;
            let path = server.path().display().to_string();
            let servos = Servos::for_robot(&path, robot)?;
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
            let servos = Servos::for_robot(&path, robot)?;
            Ok(Connection {
                servos,
                sim: None,
                path,
            })
        }
    }
}
