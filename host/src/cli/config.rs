//! `nod config init [-o robot.toml] [--force]`: writes the commented default configuration.
//! `nod config check`: reads one back. `nod config apply`: writes it into the servos.

use super::connect::{Target, connect};
use anyhow::{Result, bail};
use nod::bus::servos::{Servos, addr};
use nod::robot::{DEFAULT_TOML, Robot};
use nod_core::Axis;
use std::path::PathBuf;

/// `nod config …`
#[derive(clap::Subcommand)]
pub enum Command {
    /// Write the commented default robot.toml for a typical pan-tilt-roll head.
    Init {
        /// Where to write it.
        #[arg(short, long, default_value = "robot.toml")]
        output: PathBuf,
        /// Replace an existing file.
        #[arg(long)]
        force: bool,
    },
    /// Write robot.toml's settings into the servos (torque off first) and read them back:
    /// position mode, Return Delay Time, position limits, velocity limit, Bus Watchdog.
    Apply {
        #[command(flatten)]
        target: Target,
    },
    /// Check a robot.toml and print what it configures.
    Check {
        /// The file (default: ./robot.toml when there is one, else the built-in default; a
        /// named file must exist).
        #[arg(long, value_name = "robot.toml")]
        robot: Option<PathBuf>,
    },
}

/// Runs the command.
pub fn run(cmd: &Command) -> Result<()> {
    match cmd {
        Command::Init { output, force } => {
            if output.exists() && !force {
                bail!("{} exists; use --force to replace it", output.display());
            }
            let mut out = super::output::Output::create(Some(output))?;
            out.writer().write_all(DEFAULT_TOML.as_bytes())?;
            out.commit()?;
            eprintln!("nod: wrote {}", output.display());
        }
        Command::Apply { target } => {
            let (robot, dest) = target.resolve()?;
            let mut c = connect(&robot, &dest, false)?;
            c.servos.check_models()?;
            apply(&mut c.servos, &robot)?;
            eprintln!("nod: configured and verified 3 servos on {}", c.path);
        }
        Command::Check { robot } => {
            let r = Robot::find(robot.as_deref())?;
            let source = r
                .source
                .as_ref()
                .map_or("the built-in default".to_string(), |p| {
                    p.display().to_string()
                });
            println!(
                "{source}: bus {} at {} baud, {} Hz control",
                r.bus.port, r.bus.baud_rate, r.shaper.control_rate_hz
            );
            for (axis, j) in nod_core::Axis::ALL.iter().zip(&r.shaper.joints) {
                println!(
                    "  {:<5} ID {:>3} {} {:?}, {:.1}..{:.1}°, ≤ {:.0}°/s, ≤ {:.0}°/s²",
                    axis.name(),
                    j.id,
                    j.model.name(),
                    j.direction,
                    j.min.0,
                    j.max.0,
                    j.max_velocity.0,
                    j.max_acceleration.0
                );
            }
        }
    }
    Ok(())
}

/// One control-table value to write: address, size in bytes, value, name.
type Setting = (u16, u16, i64, &'static str);

/// The control-table values robot.toml asks of each joint.
pub fn settings(robot: &Robot) -> Result<[Vec<Setting>; 3]> {
    let mut out: [Vec<Setting>; 3] = Default::default();
    for (i, j) in robot.shaper.joints.iter().enumerate() {
        let (a, b) = (j.to_ticks(j.min).0, j.to_ticks(j.max).0);
        let (lo, hi) = (a.min(b), a.max(b));
        if lo < 0 || hi > 4095 {
            bail!(
                "joints.{}: the limits {:.1}..{:.1}° are ticks {lo}..{hi}, outside the servo's 0..4095; adjust zero_offset_ticks",
                Axis::ALL[i].name(),
                j.min.0,
                j.max.0
            );
        }
        // The servo's own velocity limit: 10 % above the shaper's, as a backstop.
        let velocity_units = (f64::from(j.max_velocity.0) * 1.1 / (0.229 * 6.0)).ceil() as i64;
        out[i] = vec![
            (addr::OPERATING_MODE, 1, 3, "Operating Mode (position)"),
            (
                addr::RETURN_DELAY_TIME,
                1,
                i64::from(robot.bus.return_delay_time_us / 2),
                "Return Delay Time",
            ),
            (
                addr::MIN_POSITION_LIMIT,
                4,
                i64::from(lo),
                "Min Position Limit",
            ),
            (
                addr::MAX_POSITION_LIMIT,
                4,
                i64::from(hi),
                "Max Position Limit",
            ),
            (
                addr::VELOCITY_LIMIT,
                4,
                velocity_units.min(1023),
                "Velocity Limit",
            ),
            (
                addr::BUS_WATCHDOG,
                1,
                i64::from(robot.bus.watchdog_ms / 20),
                "Bus Watchdog",
            ),
        ];
    }
    Ok(out)
}

/// Torque off, write every setting, read each back; errors name the servo and the register.
pub fn apply(servos: &mut Servos, robot: &Robot) -> Result<()> {
    let all = settings(robot)?;
    for (i, j) in robot.shaper.joints.iter().enumerate() {
        servos.set_torque(&[j.id], false)?;
        for &(address, size, value, name) in &all[i] {
            let bytes = value.to_le_bytes();
            servos.write(j.id, address, &bytes[..usize::from(size)])?;
            let back = servos.read_value(j.id, address, size)?;
            if back != value {
                bail!(
                    "servo {} ({}): {name} reads back {back} after writing {value}",
                    j.id,
                    Axis::ALL[i].name()
                );
            }
            println!(
                "{:<5} ID {:>3}  {name:<26} {value}",
                Axis::ALL[i].name(),
                j.id
            );
        }
    }
    Ok(())
}
