//! `nod scan [--port P] [--sim] [--all-rates]`: which servos answer, at which baud rate —
//! a broadcast ping (every ID at once) at each common rate.

use super::connect::{Target, connect, wants_sim};
use anyhow::Result;
use nod::robot::Robot;
use nod_core::servo::Model;
use nod_sim::server::Options;

/// Arguments of `nod scan`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    target: Target,
    /// Keep scanning the other rates after one has answered.
    #[arg(long)]
    all_rates: bool,
}

/// Common rates, most likely first: nod's default, the factory default, then the rest.
const RATES: [u32; 8] = [
    1_000_000, 57_600, 115_200, 2_000_000, 3_000_000, 4_000_000, 4_500_000, 9_600,
];

/// Runs the command.
pub fn run(args: &Args) -> Result<()> {
    let robot = Robot::load(Some(&args.target.robot))?;
    let mut c = connect(
        &robot,
        args.target.port.as_deref(),
        args.target.sim,
        Options::default(),
    )?;
    if wants_sim(&robot, args.target.sim) {
        eprintln!("nod scan: the simulated head (a pty ignores the baud rate)");
    }
    let mut found_any = false;
    for rate in RATES {
        c.servos
            .raw()
            .set_baud_rate(rate)
            .map_err(|e| anyhow::anyhow!("{}: setting {rate} baud: {e}", c.path))?;
        let replies = c.servos.raw().scan()?;
        let mut found: Vec<_> = replies.into_iter().filter_map(Result::ok).collect();
        found.sort_by_key(|r| r.motor_id);
        for r in &found {
            let model = Model::from_number(r.data.model).map_or_else(
                || format!("model number {}", r.data.model),
                |m| m.name().to_string(),
            );
            println!(
                "{rate:>7} baud  ID {:>3}  {model:<12} firmware {}",
                r.motor_id, r.data.firmware
            );
        }
        found_any |= !found.is_empty();
        if found_any && !args.all_rates {
            break;
        }
    }
    if !found_any {
        anyhow::bail!("no servo answered on {} at any of {RATES:?} baud", c.path);
    }
    Ok(())
}
