//! The Dynamixel backend: the three joints' servos over `dynamixel2`, on a real serial port or
//! the simulated head's pty (the same code path). Replies are matched to servos by ID
//! (`bus::transfer`), every ID of a Sync Read is checked, and a reply that fails is read
//! again on its own, so one timeout is retried before a servo counts as lost.

use super::error::write_error;
pub use super::error::{BusError, BusStats, LATE_NOTE_MS, hardware_error_names};
use super::transfer::Link;
pub use super::transfer::Timing;
use dynamixel2::instructions::SyncWriteData;
use dynamixel2::instructions::instruction_id::{PING, WRITE};
use nod_core::Axis;
use nod_core::joint::Joint;
use nod_core::units::Ticks;

/// Control-table addresses used by the host (X series).
pub mod addr {
    /// Return Delay Time (1 byte, 2 µs).
    pub const RETURN_DELAY_TIME: u16 = 9;
    /// Operating Mode (1 byte).
    pub const OPERATING_MODE: u16 = 11;
    /// Velocity Limit (4 bytes, 0.229 rpm).
    pub const VELOCITY_LIMIT: u16 = 44;
    /// Max Position Limit (4 bytes, ticks).
    pub const MAX_POSITION_LIMIT: u16 = 48;
    /// Min Position Limit (4 bytes, ticks).
    pub const MIN_POSITION_LIMIT: u16 = 52;
    /// Torque Enable (1 byte).
    pub const TORQUE_ENABLE: u16 = 64;
    /// Hardware Error Status (1 byte).
    pub const HARDWARE_ERROR_STATUS: u16 = 70;
    /// Bus Watchdog (1 byte, 20 ms).
    pub const BUS_WATCHDOG: u16 = 98;
    /// Profile Acceleration (4 bytes).
    pub const PROFILE_ACCELERATION: u16 = 108;
    /// Profile Velocity (4 bytes).
    pub const PROFILE_VELOCITY: u16 = 112;
    /// Goal Position (4 bytes, ticks).
    pub const GOAL_POSITION: u16 = 116;
    /// Present Current / Load (2 bytes, signed).
    pub const PRESENT_CURRENT: u16 = 126;
    /// Present Position (4 bytes, ticks, signed).
    pub const PRESENT_POSITION: u16 = 132;
    /// Present Temperature (1 byte, °C).
    pub const PRESENT_TEMPERATURE: u16 = 146;
}

/// The three joints' servos on one bus.
pub struct Servos {
    link: Link,
    joints: [Joint; 3],
}

impl std::fmt::Debug for Servos {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Servos")
            .field("stats", &self.link.stats)
            .finish()
    }
}

impl Servos {
    /// Opens `port` at `baud` for these joints (pitch, yaw, roll).
    pub fn open(port: &str, baud: u32, joints: [Joint; 3]) -> Result<Self, BusError> {
        let bus = dynamixel2::Bus::open(port, baud).map_err(|error| BusError::Open {
            port: port.to_string(),
            error,
        })?;
        let axes = std::array::from_fn(|i| (joints[i].id, Axis::ALL[i].name()));
        Ok(Self {
            link: Link::new(bus, axes),
            joints,
        })
    }

    /// Opens the bus robot.toml describes, with its reply timeout and retries.
    pub fn for_robot(port: &str, robot: &crate::robot::Robot) -> Result<Self, BusError> {
        let mut s = Self::open(port, robot.bus.baud_rate, robot.shaper.joints)?;
        s.link.timing = robot.bus.timing();
        Ok(s)
    }

    /// How long replies are waited for and how often asked again.
    pub fn set_timing(&mut self, timing: Timing) {
        self.link.timing = timing;
    }

    /// Counts the longest silence from now on (a run's start: the time before it, with the
    /// watchdog not yet armed, does not count).
    pub fn restart_silence_count(&mut self) {
        self.link.stats.max_silence_us = 0;
        self.link.restart_silence();
    }

    /// The bus's counters so far.
    pub fn stats(&self) -> BusStats {
        self.link.stats
    }

    /// The joints.
    pub fn joints(&self) -> &[Joint; 3] {
        &self.joints
    }

    /// The same servos with other limits (angle, velocity, acceleration): what a tuned
    /// robot.toml changes. Another ID, model, direction or zero offset is another joint, refused.
    pub fn retune(&mut self, joints: [Joint; 3]) -> Result<(), BusError> {
        for (i, (old, new)) in self.joints.iter().zip(&joints).enumerate() {
            let same = (old.id, old.model, old.direction, old.zero_offset)
                == (new.id, new.model, new.direction, new.zero_offset);
            if !same {
                return Err(BusError::NotConfigured {
                    id: old.id,
                    axis: Axis::ALL[i].name(),
                    detail: "robot.toml now names another servo (ID, model, direction or \
                             zero offset changed): open the bus again"
                        .into(),
                });
            }
        }
        self.joints = joints;
        Ok(())
    }

    /// Reads a 1-, 2- or 4-byte little-endian value (signed for 2 and 4 bytes).
    pub fn read_value(&mut self, id: u8, address: u16, size: u16) -> Result<i64, BusError> {
        Ok(match size {
            1 => i64::from(self.link.read::<1>(id, address)?.0[0]),
            2 => i64::from(i16::from_le_bytes(self.link.read::<2>(id, address)?.0)),
            4 => i64::from(i32::from_le_bytes(self.link.read::<4>(id, address)?.0)),
            _ => {
                return Err(BusError::Protocol {
                    id,
                    axis: self.link.axis_of(id),
                    detail: format!("cannot read a {size}-byte value"),
                });
            }
        })
    }

    /// Writes `data` (at most 8 bytes) at `address` of one servo, checking its status reply.
    pub fn write(&mut self, id: u8, address: u16, data: &[u8]) -> Result<(), BusError> {
        let mut p = [0u8; 10];
        let Some(body) = p.get_mut(2..2 + data.len()) else {
            return Err(BusError::Protocol {
                id,
                axis: self.link.axis_of(id),
                detail: format!("cannot write {} bytes at once (at most 8)", data.len()),
            });
        };
        body.copy_from_slice(data);
        p[..2].copy_from_slice(&address.to_le_bytes());
        self.link
            .transfer::<0>(id, WRITE, &p[..2 + data.len()])
            .map(|_| ())
    }

    /// Pings each joint's servo and checks it is the configured model.
    pub fn check_models(&mut self) -> Result<[u8; 3], BusError> {
        let mut firmware = [0; 3];
        for (i, j) in self.joints.into_iter().enumerate() {
            let (p, _) = self.link.transfer::<3>(j.id, PING, &[])?;
            let model = u16::from_le_bytes([p[0], p[1]]);
            if model != j.model.number() {
                return Err(BusError::WrongModel {
                    id: j.id,
                    axis: Axis::ALL[i].name(),
                    found: model,
                    expected: j.model.name(),
                });
            }
            firmware[i] = p[2];
        }
        Ok(firmware)
    }

    /// Everything checked before a command moves the head: [`Servos::check_models`], then
    /// [`Servos::check_settings`].
    pub fn check_ready(&mut self) -> Result<[u8; 3], BusError> {
        let firmware = self.check_models()?;
        self.check_settings()?;
        Ok(firmware)
    }

    /// Checks that each servo will take every goal inside robot.toml's limits: position mode
    /// (3, or extended position 4), and its Min/Max Position Limit around the joint's limits.
    /// A servo refuses a goal outside its own limits without a word on a Sync Write, so this
    /// is checked before anything moves.
    pub fn check_settings(&mut self) -> Result<(), BusError> {
        for (i, j) in self.joints.into_iter().enumerate() {
            let axis = Axis::ALL[i].name();
            let not_configured = |detail: String| BusError::NotConfigured {
                id: j.id,
                axis,
                detail,
            };
            let mode = self.read_value(j.id, addr::OPERATING_MODE, 1)?;
            if mode != 3 && mode != 4 {
                return Err(not_configured(format!(
                    "Operating Mode is {mode}, not position control (3)"
                )));
            }
            if mode == 4 {
                continue; // Extended Position Mode does not use the position limits.
            }
            let lo = self.read_value(j.id, addr::MIN_POSITION_LIMIT, 4)?;
            let hi = self.read_value(j.id, addr::MAX_POSITION_LIMIT, 4)?;
            let (a, b) = (j.to_ticks(j.min).0, j.to_ticks(j.max).0);
            let (need_lo, need_hi) = (i64::from(a.min(b)), i64::from(a.max(b)));
            if lo > need_lo || hi < need_hi {
                return Err(not_configured(format!(
                    "its Position Limits are {lo}..{hi} ticks, but robot.toml's {:.1}..{:.1}° need {need_lo}..{need_hi}",
                    j.min.0, j.max.0
                )));
            }
        }
        Ok(())
    }

    /// Torque on or off for the servos with these IDs.
    pub fn set_torque(&mut self, ids: &[u8], on: bool) -> Result<(), BusError> {
        for &id in ids {
            self.write(id, addr::TORQUE_ENABLE, &[u8::from(on)])?;
        }
        Ok(())
    }

    /// Present positions (pitch, yaw, roll), and each reply's alert bit.
    pub fn present(&mut self) -> Result<([Ticks; 3], [bool; 3]), BusError> {
        let (d, alert) = self.link.sync_read_block::<4>(addr::PRESENT_POSITION)?;
        Ok((d.map(|b| Ticks(i32::from_le_bytes(b))), alert))
    }

    /// Present Current (Present Load on the XL430) of every joint, raw.
    ///
    pub fn currents(&mut self) -> Result<[i16; 3], BusError> {
        let (d, _) = self.link.sync_read_block::<2>(addr::PRESENT_CURRENT)?;
        Ok(d.map(i16::from_le_bytes))
    }

    /// Present Temperature of every joint, °C.
    pub fn temperatures(&mut self) -> Result<[u8; 3], BusError> {
        let (d, _) = self.link.sync_read_block::<1>(addr::PRESENT_TEMPERATURE)?;
        Ok(d.map(|b| b[0]))
    }

    /// The first joint whose Bus Watchdog has fired (it reads −1 then).
    pub fn watchdog_fired(&mut self) -> Result<Option<usize>, BusError> {
        let (d, _) = self.link.sync_read_block::<1>(addr::BUS_WATCHDOG)?;
        Ok(d.iter().position(|b| b[0] == 0xFF))
    }

    /// One Sync Write of goal positions to the joints marked `active`.
    pub fn write_goals(&mut self, goals: [Ticks; 3], active: [bool; 3]) -> Result<(), BusError> {
        // The active joints first, then a slice of them: no allocation on the control loop.
        let mut data: [SyncWriteData<[u8; 4]>; 3] = std::array::from_fn(|_| SyncWriteData {
            motor_id: 0,
            data: [0u8; 4],
        });
        let mut n = 0;
        for i in (0..3).filter(|&i| active[i]) {
            data[n] = SyncWriteData {
                motor_id: self.joints[i].id,
                data: goals[i].0.to_le_bytes(),
            };
            n += 1;
        }
        if n == 0 {
            return Ok(());
        }
        self.link.note_sent();
        self.link
            .bus
            .sync_write(addr::GOAL_POSITION, 4, &data[..n])
            .map_err(|e| write_error(e, 0xFE, "all joints"))?;
        self.link.stats.setpoints += 1;
        Ok(())
    }

    /// The first joint whose servo reports a hardware error.
    pub fn hardware_error(&mut self, alerts: [bool; 3]) -> Result<Option<(usize, u8)>, BusError> {
        for (i, &alert) in alerts.iter().enumerate() {
            if alert {
                let id = self.joints[i].id;
                let status = self.read_value(id, addr::HARDWARE_ERROR_STATUS, 1)? as u8;
                if status != 0 {
                    return Ok(Some((i, status)));
                }
            }
        }
        Ok(None)
    }

    /// Direct access for `scan` and `config apply`.
    pub fn raw(&mut self) -> &mut dynamixel2::Bus<Vec<u8>, Vec<u8>> {
        &mut self.link.bus
    }
}
