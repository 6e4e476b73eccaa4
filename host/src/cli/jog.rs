//! `nod jog JOINT (--to DEG | --step DEG) [--robot] [--port P] [--sim]`: moves one joint,
//! within its limits and speeds, and prints where it is — for finding each joint's zero,
//! direction and limits. The other joints hold where they are; torque stays on. Through a
//! safety bridge the joint is held while nod runs, then eased to neutral: a bridge never
//! leaves a head posed by a host that went away.

use super::connect::{Destination, Target, connect};
use anyhow::{Result, bail};
use nod::bus::bridge::Bridge;
use nod::bus::bridged;
use nod::bus::control::Plan;
use nod::motion::Trajectory;
use nod::robot::{Link, Robot};
use nod_core::Axis;
use nod_core::link::{Mode, ToBridge};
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
    if let (Destination::Port(p), Link::Bridge) = (&dest, robot.bus.link) {
        return jog_bridged(args, &robot, p, i);
    }
    // A simulated head runs in lockstep: each goal packet is one control period.
    let mut c = connect(&robot, &dest, true)?;
    c.servos.check_ready()?;
    let joints = robot.shaper.joints;
    let here = nod::bus::jog::present(&mut c.servos)?;
    let target = target_of(args, &robot, i, here[i]);
    let paced = !c.is_lockstep();
    nod::bus::jog::move_to(
        &mut c.servos,
        &robot,
        |mut goal| {
            goal[i] = target;
            goal
        },
        paced,
    )?;
    // Let the servo settle, then report where it is.
    c.settle(SETTLE);
    let (now, _) = c.servos.present()?;
    report(
        &robot,
        i,
        joints[i].to_degrees(now[i]),
        Some(now[i].0),
        target,
    );
    Ok(())
}

/// How long the servo settles before its position is reported.
const SETTLE: Duration = Duration::from_millis(300);

/// Where the joint is asked to go from `here`, within its limits (saying so when clamped).
fn target_of(args: &Args, robot: &Robot, i: usize, here: Degrees) -> Degrees {
    let joints = robot.shaper.joints;
    let axis = Axis::ALL[i];
    let wanted = match (args.to, args.step) {
        (Some(to), _) => to,
        (None, Some(step)) => here.0 + step,
        (None, None) => here.0,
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
    target
}

/// Prints where joint `i` is (and its ticks, when read directly), and how far past its limit.
fn report(robot: &Robot, i: usize, at: Degrees, ticks: Option<i32>, target: Degrees) {
    let axis = Axis::ALL[i];
    let limits = robot
        .limits
        .map(|(lo, hi)| (f64::from(lo.0), f64::from(hi.0)));
    let mut past = [0.0; 3];
    past[i] = nod::bus::control::past_limit(f64::from(at.0), limits[i]);
    super::speak::report_past_limits("nod jog", past);
    let ticks = ticks.map_or(String::new(), |t| format!(" = {t} ticks"));
    println!(
        "{} (ID {}): present {:.2}°{ticks} (commanded {:.2}°)",
        axis.name(),
        robot.shaper.joints[i].id,
        at.0,
        target.0
    );
}

/// The jog through a safety bridge: the bridge shapes and sends the goals; nod sends the
/// target each period (which keeps the bridge's watchdog fed) until the joint is there and
/// settled, reports, then asks the bridge to ease to neutral.
fn jog_bridged(args: &Args, robot: &Robot, port: &str, i: usize) -> Result<()> {
    let mut link = Bridge::open(port, robot.bus.baud_rate)?;
    let plan_cfg = nod::bus::jog::config(robot);
    let empty = Trajectory::default();
    let plan = Plan {
        shaper: plan_cfg,
        ..Plan::for_robot(robot, &empty)
    };
    let ready = link.configure(bridged::config(&plan))?;
    let here = ready.present_deg.map(Degrees);
    let target = target_of(args, robot, i, here[i]);
    let mut goal = here;
    goal[i] = target;
    link.send(&ToBridge::Start)?;
    link.wait_for(Duration::from_millis(500), "the bridge started", |t| {
        t.mode == Mode::Running
    })?;
    let period = Duration::from_secs_f64(1.0 / f64::from(plan_cfg.control_rate_hz));
    let limit = Duration::from_secs_f64(f64::from(plan_cfg.ease_s) + 10.0);
    let start = Instant::now();
    let mut arrived: Option<Instant> = None;
    let mut k = 0u32;
    // The longest nod went without a frame to the bridge (what its host watchdog sees).
    let (mut sent_at, mut longest_gap_s) = (Instant::now(), 0.0f64);
    while arrived.is_none_or(|at| at.elapsed() < SETTLE) && start.elapsed() < limit {
        k += 1;
        longest_gap_s = longest_gap_s.max(sent_at.elapsed().as_secs_f64());
        sent_at = Instant::now();
        link.send(&ToBridge::Setpoint {
            t_ms: k * period.as_millis() as u32,
            deg: goal.map(|d| d.0),
            speech: true,
        })?;
        if let Some(t) = link.poll()? {
            if let Some(r) = t.eased_out {
                let (e, _) = bridged::fault(&plan, r, &t, longest_gap_s);
                bail!("{e} (the bridge eased the head to neutral)");
            }
            if arrived.is_none() && (t.goal_deg[i] - target.0).abs() < 0.05 {
                arrived = Some(Instant::now());
            }
        }
        std::thread::sleep((start + period * k).saturating_duration_since(Instant::now()));
    }
    let at = link.latest().map_or(f32::NAN, |t| t.present_deg[i]);
    report(robot, i, Degrees(at), None, target);
    link.send(&ToBridge::Stop)?;
    eprintln!(
        "nod jog: through the bridge, the head eases back to neutral when nod lets go (a bridge \
         holds no pose for a host that went away)"
    );
    link.wait_for(
        Duration::from_secs_f64(f64::from(plan_cfg.ease_s) * 2.0 + 2.0),
        "eased to neutral",
        |t| matches!(t.mode, Mode::Holding | Mode::Limp),
    )?;
    Ok(())
}
