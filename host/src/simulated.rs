//! The simulated head a robot description stands for (cargo feature `sim`): what `nod sim`,
//! `nod speak --sim`, `nod study make` and the Python package's `Head(sim=True)` all drive.

use crate::robot::{BAUD_RATES, Robot};
use nod_sim::head::HeadError;
use nod_sim::table::addr;
use nod_sim::world::World;

/// The simulated robot of `robot`: its servos mounted as configured, with the bus settings
/// `nod config apply` would have written (baud rate, Return Delay Time).
pub fn world_for(robot: &Robot) -> Result<World, HeadError> {
    let mut world = World::new(robot.shaper.joints)?;
    let baud_register = BAUD_RATES
        .iter()
        .position(|&b| b == robot.bus.baud_rate)
        .unwrap_or(3) as i64;
    for j in &robot.shaper.joints {
        if let Some(s) = world.bus_mut().servo_mut(j.id) {
            s.set(addr::BAUD_RATE, baud_register);
            s.set(
                addr::RETURN_DELAY_TIME,
                i64::from(robot.bus.return_delay_time_us / 2),
            );
        }
    }
    Ok(world)
}
