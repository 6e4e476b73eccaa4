//! `nod jog JOINT (--to DEG | --step DEG) [--robot] [--port P] [--sim]`: moves one joint,
//! within its limits and speeds, and prints where it is — for finding each joint's zero,
//! direction and limits. The other joints hold where they are; torque stays on.

use super::connect::{Target, connect};
use anyhow::{Result, bail};
use nod_core::Axis;
use nod_core::shaper::{Idle, Shaper};
use nod_core::units::Degrees;
use std::time::{Duration, Instant};

/// Arguments of `nod jog`.
#[derive(clap::Args)]
pub struct Args {
    /// pitch, yaw or roll.
    joint: String,
    /// Go to this head angle, degrees.
    #[arg(long, allow_hyphen_values = true, conflicts_with = "step", value_parser = finite_degrees)]
    to: Option<f32>,
    /// Move by this many degrees from where the joint is.
    #[arg(long, allow_hyphen_values = true, value_parser = finite_degrees)]
    step: Option<f32>,
    #[command(flatten)]
    target: Target,
}

/// An angle on the command line: a finite number of degrees (NaN and infinities are refused,
/// since no joint can go there).
fn finite_degrees(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(v) => Err(format!("{v} is not a finite angle")),
        Err(_) => Err(format!("`{s}` is not a number of degrees")),
    }
}

/// Runs the command.
pub fn run(args: &Args) -> Result<()> {
    let (robot, dest) = args.target.resolve()?;
    let Some(axis) = Axis::ALL.into_iter().find(|a| a.name() == args.joint) else {
        bail!("unknown joint `{}`: pitch, yaw or roll", args.joint);
    };
    let i = axis as usize;
    // A simulated head runs in lockstep: each goal packet is one control period.
    let mut c = connect(&robot, &dest, true)?;
    c.servos.check_ready()?;
    let (present, _) = c.servos.present()?;
    let joints = robot.shaper.joints;
    let here: [Degrees; 3] = std::array::from_fn(|k| joints[k].to_degrees(present[k]));
    let wanted = match (args.to, args.step) {
        (Some(to), _) => to,
        (None, Some(step)) => here[i].0 + step,
        (None, None) => here[i].0,
    };
    let target = joints[i].clamp(Degrees(wanted));
    if target.0 != wanted {
        eprintln!(
            "nod jog: {wanted:.1}° is outside {}'s limits {:.1}..{:.1}° (less load_margin_deg); going to {:.1}°",
            axis.name(),
            joints[i].min.0,
            joints[i].max.0,
            target.0
        );
    }
    // The shaper without smoothing or idle motion, easing in from the present pose: the same
    // limits as speech, no jump.
    let mut cfg = robot.shaper;
    cfg.idle = Idle {
        enabled: false,
        ..cfg.idle
    };
    cfg.smoothing_s = 0.0;
    cfg.gain = [1.0; 3];
    cfg.neutral = [Degrees(0.0); 3];
    let mut shaper = Shaper::new(cfg);
    let dt = f64::from(shaper.dt());
    c.servos.write_goals(present, [true; 3])?;
    let ids = joints.map(|j| j.id);
    c.servos.set_torque(&ids, true)?;
    shaper.start(0.0, here);
    let mut goal = here;
    goal[i] = target;
    let start = Instant::now();
    let limit_s = f64::from(cfg.ease_s) + 10.0;
    for k in 1.. {
        let t = k as f64 * dt;
        let o = shaper.step(t as f32, goal, true);
        let ticks = std::array::from_fn(|k| joints[k].to_ticks(o.setpoint[k]));
        c.servos.write_goals(ticks, [true; 3])?;
        if (o.setpoint[i].0 - target.0).abs() < 0.05 || t > limit_s {
            break;
        }
        if !c.is_lockstep() {
            let due = start + Duration::from_secs_f64(t);
            std::thread::sleep(due.saturating_duration_since(Instant::now()));
        }
    }
    // Let the servo settle, then report where it is.
    let settle = Duration::from_millis(300);
    c.settle(settle);
    let (now, _) = c.servos.present()?;
    let at = joints[i].to_degrees(now[i]);
    let limits = robot
        .limits
        .map(|(lo, hi)| (f64::from(lo.0), f64::from(hi.0)));
    let mut past = [0.0; 3];
    past[i] = nod::bus::control::past_limit(f64::from(at.0), limits[i]);
    super::speak::report_past_limits("nod jog", past);
    println!(
        "{} (ID {}): present {:.2}° = {} ticks (commanded {:.2}°)",
        axis.name(),
        joints[i].id,
        at.0,
        now[i].0,
        target.0
    );
    Ok(())
}
