//! `nod scan [--port P] [--sim] [--all-rates]`: which servos answer, at which baud rate —
//! a broadcast ping (every ID at once) at each common rate.

use super::connect::{Destination, Target, connect};
use anyhow::Result;
use nod_core::servo::Model;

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
    let (robot, dest) = args.target.resolve()?;
    let mut c = connect(&robot, &dest, false)?;
    if dest == Destination::Sim {
        eprintln!("nod scan: the simulated head (a pty ignores the baud rate)");
    }
    let mut found_any = false;
    let mut reply_errors = 0usize;
    for (k, rate) in RATES.into_iter().enumerate() {
        c.servos
            .raw()
            .set_baud_rate(rate)
            .map_err(|e| anyhow::anyhow!("{}: setting {rate} baud: {e}", c.path))?;
        let replies = c.servos.raw().scan()?;
        let mut found = Vec::new();
        for reply in replies {
            match reply {
                Ok(r) => found.push(r),
                // A garbled or failed reply means something answered that nod could not read
                // (two servos with one ID, a wrong rate, noise): say so, never drop it.
                Err(e) => {
                    reply_errors += 1;
                    eprintln!("nod scan: {rate} baud: a reply that could not be read: {e}");
                }
            }
        }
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
            if let Some(rest) = RATES.get(k + 1..).filter(|r| !r.is_empty()) {
                eprintln!(
                    "nod scan: stopped at the first rate that answered; {rest:?} baud not scanned (--all-rates scans them)"
                );
            }
            break;
        }
    }
    if !found_any {
        anyhow::bail!(
            "no servo answered on {} at any of {RATES:?} baud{}",
            c.path,
            if reply_errors > 0 {
                format!(" ({reply_errors} replies could not be read)")
            } else {
                String::new()
            }
        );
    }
    Ok(())
}
