//! A shaped move of the head to a pose and holding it there: what `nod jog` and the Python
//! package's `Head.jog` / `Head.neutral` do. The same limits as speech (angle, speed,
//! acceleration), easing in from the present pose: no jump.

use super::servos::BusError;
use super::servos::Servos;
use crate::robot::Robot;
use nod_core::shaper::{self, Idle, Shaper};
use nod_core::units::Degrees;
use std::time::{Duration, Instant};

/// How close a setpoint must come to its goal, degrees, for the move to be done.
const ARRIVED_DEG: f32 = 0.05;

/// The shaper without smoothing, gain or idle motion: the goal as given, within the limits.
pub fn config(robot: &Robot) -> shaper::Config {
    let mut cfg = robot.shaper;
    cfg.idle = Idle {
        enabled: false,
        ..cfg.idle
    };
    cfg.smoothing_s = 0.0;
    cfg.gain = [1.0; 3];
    cfg.neutral = [Degrees(0.0); 3];
    cfg
}

/// Where the head is, degrees.
pub fn present(servos: &mut Servos) -> Result<[Degrees; 3], BusError> {
    let (ticks, _) = servos.present()?;
    let joints = *servos.joints();
    Ok(std::array::from_fn(|k| joints[k].to_degrees(ticks[k])))
}

/// Moves the head from where it is to `goal(here)` (each joint clamped to its limits) through
/// the shaper, torque on, one goal packet per control period: on the wall clock when `paced`,
/// as fast as the bus goes otherwise (a lockstep simulated head, where each goal packet is a
/// period). Returns the goal it went to.
pub fn move_to(
    servos: &mut Servos,
    robot: &Robot,
    goal: impl FnOnce([Degrees; 3]) -> [Degrees; 3],
    paced: bool,
) -> Result<[Degrees; 3], BusError> {
    let joints = robot.shaper.joints;
    let (ticks, _) = servos.present()?;
    let here: [Degrees; 3] = std::array::from_fn(|k| joints[k].to_degrees(ticks[k]));
    let wanted = goal(here);
    let goal: [Degrees; 3] = std::array::from_fn(|k| joints[k].clamp(wanted[k]));
    let cfg = config(robot);
    let mut shaper = Shaper::new(cfg);
    let dt = f64::from(shaper.dt());
    servos.write_goals(ticks, [true; 3])?;
    servos.set_torque(&joints.map(|j| j.id), true)?;
    shaper.start(0.0, here);
    let start = Instant::now();
    let limit_s = f64::from(cfg.ease_s) + 10.0;
    for k in 1.. {
        let t = k as f64 * dt;
        let o = shaper.step(t as f32, goal, true);
        servos.write_goals(
            std::array::from_fn(|j| joints[j].to_ticks(o.setpoint[j])),
            [true; 3],
        )?;
        let arrived = (0..3).all(|j| (o.setpoint[j].0 - goal[j].0).abs() < ARRIVED_DEG);
        if arrived || t > limit_s {
            break;
        }
        if paced {
            let due = start + Duration::from_secs_f64(t);
            std::thread::sleep(due.saturating_duration_since(Instant::now()));
        }
    }
    Ok(goal)
}
