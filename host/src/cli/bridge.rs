//! `nod bridge status [--robot robot.toml] [--port P]`: what the safety bridge on robot.toml's
//! link (or `--port`) runs: its link version, the settings it holds, its state and counters.

use anyhow::{Result, bail};
use nod::bus::bridge::{Bridge, reason};
use nod::robot::{Link, Robot};
use nod_core::Axis;
use std::path::PathBuf;

/// `nod bridge` subcommands.
#[derive(clap::Subcommand)]
pub enum Command {
    /// Print the bridge's version, settings and counters.
    Status(StatusArgs),
}

/// Arguments of `nod bridge status`.
#[derive(clap::Args)]
pub struct StatusArgs {
    /// Robot configuration (its bus.port, with bus.link = "bridge").
    #[arg(long, value_name = "robot.toml")]
    robot: Option<PathBuf>,
    /// The bridge's link port, overriding robot.toml's.
    #[arg(long)]
    port: Option<String>,
}

/// Runs the command.
pub fn run(cmd: &Command) -> Result<()> {
    let Command::Status(args) = cmd;
    let robot = Robot::find(args.robot.as_deref())?;
    let port = match (&args.port, robot.bus.link) {
        (Some(p), _) => p.clone(),
        (None, Link::Bridge) => robot.bus.port.clone(),
        (None, Link::Direct) => bail!(
            "robot.toml's bus.link is \"direct\": name the bridge's port with --port, or set \
             bus.link = \"bridge\" and its bus.port"
        ),
    };
    let mut link = Bridge::open(&port, robot.bus.baud_rate)?;
    let s = link.status()?;
    let t = s.telemetry;
    println!("bridge on {port}: link version {}", s.version);
    match s.config {
        None => println!("settings: none yet (nothing moves until nod sends robot.toml's)"),
        Some(c) => {
            println!(
                "settings: {} Hz control, host watchdog {} ms, servo Bus Watchdog {} ms, servo \
                 replies waited {} ms (a servo lost after {} missed reads), telemetry {} Hz, after \
                 a fault {}",
                c.shaper.control_rate_hz,
                c.host_watchdog_ms,
                c.bus_watchdog_ms,
                c.reply_timeout_ms,
                c.silent_reads,
                c.telemetry_hz,
                if c.torque_off_on_fault {
                    "torque off"
                } else {
                    "hold"
                }
            );
            for (a, j) in Axis::ALL.iter().zip(c.shaper.joints) {
                println!(
                    "  {}: ID {} {}, {:.1}..{:.1}°, ≤ {:.0}°/s, ≤ {:.0}°/s²",
                    a.name(),
                    j.id,
                    j.model.name(),
                    j.min.0,
                    j.max.0,
                    j.max_velocity.0,
                    j.max_acceleration.0
                );
            }
        }
    }
    println!(
        "state: {:?}{}",
        t.mode,
        t.eased_out
            .map_or(String::new(), |r| format!(" ({})", reason(r)))
    );
    println!(
        "present: {}",
        Axis::ALL
            .iter()
            .zip(t.present_deg)
            .map(|(a, d)| format!("{} {d:.2}°", a.name()))
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!(
        "servos: temperatures {:?} °C, currents {:?}, hardware errors {:?}",
        t.temperature_c, t.current_raw, t.hardware_error
    );
    let d = t.dropped;
    println!(
        "counters: {} cycles since start, watchdog {}, host frames dropped: {} damaged, {} too long, {} malformed, {} stale; {} damaged servo replies, replies missed {:?}",
        t.cycles,
        if t.watchdog_fired {
            "fired"
        } else {
            "not fired"
        },
        d.damaged,
        d.too_long,
        d.malformed,
        d.stale,
        t.bus_damaged,
        t.missed_replies
    );
    Ok(())
}
