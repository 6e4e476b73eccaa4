//! One simulated servo's firmware: Protocol 2.0 instructions against its control table.

use crate::profile::{Profile, TICKS_PER_S_PER_VELOCITY_UNIT};
use crate::table::{self, Access, TABLE_BYTES, addr};
use nod_core::protocol::{BROADCAST_ID, Frame, encode_status, instruction as ins};
use nod_core::servo::Model;

/// Status error codes (the reply's error byte).
pub mod error {
    /// Result fail.
    pub const RESULT_FAIL: u8 = 0x01;
    /// Unknown instruction.
    pub const INSTRUCTION: u8 = 0x02;
    /// Data range (address outside the table).
    pub const DATA_RANGE: u8 = 0x04;
    /// Wrong parameter length.
    pub const DATA_LENGTH: u8 = 0x05;
    /// Value outside the entry's limits.
    pub const DATA_LIMIT: u8 = 0x06;
    /// Read-only entry, or EEPROM while torque is on.
    pub const ACCESS: u8 = 0x07;
    /// Bit set while Hardware Error Status is non-zero.
    pub const ALERT: u8 = 0x80;
}

/// A simulated X-series servo.
#[derive(Debug, Clone)]
pub struct Servo {
    model: Model,
    table: [u8; TABLE_BYTES],
    registered: Option<(u16, Vec<u8>)>,
    profile: Profile,
    /// Seconds since the last packet addressed to this servo (for Bus Watchdog).
    since_packet_s: f64,
    goal_written: bool,
}

/// Where the servo's output shaft is (from the physics), in the servo's own ticks.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Shaft {
    /// Position, ticks (not yet quantised).
    pub position_ticks: f64,
    /// Velocity, ticks per second.
    pub velocity_ticks_per_s: f64,
}

/// The motor behind the firmware, per model (datasheet figures at the nominal voltage).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motor {
    /// Stall torque, N·m.
    pub stall_torque_nm: f64,
    /// Stall current, A.
    pub stall_current_a: f64,
    /// Present Current unit, A (`None`: the model reports Present Load in 0.1 % instead).
    pub current_unit_a: Option<f64>,
}

impl Motor {
    /// The datasheet figures of `model`.
    pub fn of(model: Model) -> Self {
        match model {
            Model::Xm430W350 => Self {
                stall_torque_nm: 4.1,
                stall_current_a: 2.3,
                current_unit_a: Some(0.00269),
            },
            Model::Xl430W250 => Self {
                stall_torque_nm: 1.4,
                stall_current_a: 1.3,
                current_unit_a: None,
            },
            Model::Xl330M288 => Self {
                stall_torque_nm: 0.52,
                stall_current_a: 1.47,
                current_unit_a: Some(0.001),
            },
        }
    }

    /// Stiffness of the position loop, N·m per radian, for a Position P Gain. The XM430's
    /// factory gain (800) gives MuJoCo Menagerie's fitted 21.1 N·m/rad; other models scale with
    /// their stall torque.
    pub fn stiffness_nm_per_rad(&self, p_gain: i64) -> f64 {
        21.1 * (p_gain as f64 / 800.0) * (self.stall_torque_nm / 4.1)
    }
}

/// Ticks per radian of the X series (4096 per turn).
pub const TICKS_PER_RAD: f64 = 4096.0 / core::f64::consts::TAU;

/// Bus Watchdog's value once it has fired (-1 as a byte).
const WATCHDOG_TRIPPED: i64 = 0xFF;

/// A control-table value from its little-endian bytes at `a` (1 and 2 bytes unsigned except
/// the signed currents, 4 bytes signed).
fn decode(a: u16, b: &[u8]) -> i64 {
    match *b {
        [x] => i64::from(x),
        [x, y] if table::is_signed(a) => i64::from(i16::from_le_bytes([x, y])),
        [x, y] => i64::from(u16::from_le_bytes([x, y])),
        [x, y, z, w] => i64::from(i32::from_le_bytes([x, y, z, w])),
        _ => 0,
    }
}

fn u16_at(p: &[u8], i: usize) -> Option<u16> {
    Some(u16::from_le_bytes([*p.get(i)?, *p.get(i + 1)?]))
}

impl Servo {
    /// A servo of `model` with factory settings and ID `id`.
    pub fn new(model: Model, id: u8) -> Self {
        let mut s = Self {
            model,
            table: table::defaults(model),
            registered: None,
            profile: Profile::at(2048.0),
            since_packet_s: 0.0,
            goal_written: false,
        };
        s.table[usize::from(addr::ID)] = id;
        s
    }

    /// Its ID.
    pub fn id(&self) -> u8 {
        self.table[usize::from(addr::ID)]
    }

    /// Raw value of the entry at `a` (sign-extended for 4-byte entries).
    pub fn get(&self, a: u16) -> i64 {
        let Some(e) = table::entry(a) else { return 0 };
        decode(a, &self.table[usize::from(a)..usize::from(a + e.size)])
    }

    /// Sets an entry directly (the simulation's side: present position, errors…).
    pub fn set(&mut self, a: u16, v: i64) {
        if let Some(e) = table::entry(a) {
            let bytes = (v as i32).to_le_bytes();
            self.table[usize::from(a)..usize::from(a + e.size)]
                .copy_from_slice(&bytes[..usize::from(e.size)]);
        }
    }

    /// Advances an ideal servo by `dt` seconds: the shaft follows the profile exactly (no
    /// physics). Present Position then equals Position Trajectory.
    pub fn tick(&mut self, dt: f64) {
        self.step(dt, None);
    }

    /// Runs the firmware for `dt` seconds against the shaft the physics reports (`None`: an
    /// ideal shaft on the trajectory). Returns the motor torque, N·m, to apply until the next
    /// step: the position loop toward the profile's trajectory, limited to the stall torque,
    /// zero with torque off.
    pub fn step(&mut self, dt: f64, shaft: Option<Shaft>) -> f64 {
        self.since_packet_s += dt;
        self.run_watchdog();
        let shutdown = self.get(addr::SHUTDOWN) & self.get(addr::HARDWARE_ERROR_STATUS);
        if shutdown != 0 {
            self.set(addr::TORQUE_ENABLE, 0);
        }
        // Only position control is simulated; other operating modes leave the motor limp.
        let position_mode = matches!(self.get(addr::OPERATING_MODE), 3 | 4);
        let torque_on = self.get(addr::TORQUE_ENABLE) == 1 && position_mode;
        if torque_on {
            let goal = self.get(addr::GOAL_POSITION) as f64;
            let pv = self.get(addr::PROFILE_VELOCITY).max(0) as u32;
            let pa = self.get(addr::PROFILE_ACCELERATION).max(0) as u32;
            self.profile.step(goal, pv, pa, dt);
            self.set(addr::MOVING, i64::from(!self.profile.arrived(goal)));
        }
        let shaft = shaft.unwrap_or(Shaft {
            position_ticks: self.profile.position,
            velocity_ticks_per_s: self.profile.velocity,
        });
        if !torque_on {
            // A limp servo's trajectory restarts from wherever the shaft is.
            self.profile = Profile::at(shaft.position_ticks);
            self.set(addr::MOVING, 0);
        }
        let motor = Motor::of(self.model);
        let torque_nm = if torque_on {
            let error_rad = (self.profile.position - shaft.position_ticks) / TICKS_PER_RAD;
            let k = motor.stiffness_nm_per_rad(self.get(addr::POSITION_P_GAIN));
            (k * error_rad).clamp(-motor.stall_torque_nm, motor.stall_torque_nm)
        } else {
            0.0
        };
        let current = match motor.current_unit_a {
            Some(unit) => torque_nm / motor.stall_torque_nm * motor.stall_current_a / unit,
            None => torque_nm / motor.stall_torque_nm * 1000.0,
        };
        let per_unit = TICKS_PER_S_PER_VELOCITY_UNIT;
        self.set(
            addr::POSITION_TRAJECTORY,
            self.profile.position.round() as i64,
        );
        self.set(
            addr::VELOCITY_TRAJECTORY,
            (self.profile.velocity / per_unit).round() as i64,
        );
        self.set(addr::PRESENT_POSITION, shaft.position_ticks.round() as i64);
        self.set(
            addr::PRESENT_VELOCITY,
            (shaft.velocity_ticks_per_s / per_unit).round() as i64,
        );
        self.set(addr::PRESENT_CURRENT, current.round() as i64);
        torque_nm
    }

    /// Bus Watchdog (e-manual): with torque on and a non-zero value, silence longer than
    /// value × 20 ms stops the servo where it is and sets the register to -1 (0xFF), after
    /// which Goal Position writes are refused until the host writes 0.
    fn run_watchdog(&mut self) {
        let wd = self.get(addr::BUS_WATCHDOG);
        let torque_on = self.get(addr::TORQUE_ENABLE) == 1;
        if (1..=127).contains(&wd) && torque_on && self.since_packet_s > wd as f64 * 0.020 {
            self.set(addr::BUS_WATCHDOG, WATCHDOG_TRIPPED);
            self.set(addr::GOAL_POSITION, self.profile.position.round() as i64);
            self.profile.velocity = 0.0;
        }
    }

    /// Keeps the next `dt` seconds of steps off the Bus Watchdog's count of silence.
    pub fn pause_watchdog(&mut self, dt: f64) {
        self.since_packet_s -= dt.max(0.0);
    }

    /// True once Bus Watchdog has stopped the servo.
    pub fn watchdog_tripped(&self) -> bool {
        self.get(addr::BUS_WATCHDOG) == WATCHDOG_TRIPPED
    }

    /// Raises hardware error bits (Hardware Error Status); with them in Shutdown, the servo
    /// turns its torque off at the next step until rebooted.
    pub fn raise_hardware_error(&mut self, bits: u8) {
        let now = self.table[usize::from(addr::HARDWARE_ERROR_STATUS)];
        self.table[usize::from(addr::HARDWARE_ERROR_STATUS)] = now | bits;
    }

    fn error_byte(&self, code: u8) -> u8 {
        code | if self.table[usize::from(addr::HARDWARE_ERROR_STATUS)] != 0 {
            error::ALERT
        } else {
            0
        }
    }

    /// Checks that writing `data` at `a` is allowed: whole entries, writable, in range.
    fn check_write(&self, a: u16, data: &[u8]) -> Result<(), u8> {
        let end = usize::from(a) + data.len();
        if data.is_empty() || end > TABLE_BYTES {
            return Err(error::DATA_LENGTH);
        }
        let torque = self.table[usize::from(addr::TORQUE_ENABLE)] != 0;
        let mut at = a;
        while usize::from(at) < end {
            let e = table::entry(at).ok_or(error::DATA_RANGE)?;
            let off = usize::from(at - a);
            let bytes = data
                .get(off..off + usize::from(e.size))
                .ok_or(error::DATA_LENGTH)?;
            if e.access == Access::Read || (e.eeprom && torque) {
                return Err(error::ACCESS);
            }
            let v = decode(at, bytes);
            if at == addr::GOAL_POSITION && self.watchdog_tripped() {
                return Err(error::DATA_RANGE);
            }
            let (lo, hi) = if at == addr::GOAL_POSITION {
                (
                    self.get(addr::MIN_POSITION_LIMIT),
                    self.get(addr::MAX_POSITION_LIMIT),
                )
            } else {
                (e.min, e.max)
            };
            if v < lo || v > hi {
                return Err(error::DATA_LIMIT);
            }
            at += e.size;
        }
        Ok(())
    }

    fn write(&mut self, a: u16, data: &[u8]) -> Result<(), u8> {
        self.check_write(a, data)?;
        let was_on = self.get(addr::TORQUE_ENABLE) == 1;
        self.table[usize::from(a)..usize::from(a) + data.len()].copy_from_slice(data);
        let end = a + data.len() as u16;
        if !was_on
            && self.get(addr::TORQUE_ENABLE) == 1
            && a <= addr::TORQUE_ENABLE
            && end > addr::TORQUE_ENABLE
        {
            // Torque on holds where the shaft is: no jump toward a stale goal.
            let lo = self.get(addr::MIN_POSITION_LIMIT);
            let hi = self.get(addr::MAX_POSITION_LIMIT);
            let here = self.get(addr::PRESENT_POSITION).clamp(lo, hi);
            self.set(addr::GOAL_POSITION, here);
        }
        if a <= addr::GOAL_POSITION && end > addr::GOAL_POSITION {
            self.goal_written = true;
        }
        Ok(())
    }

    /// True once since the last call that Goal Position was written (for lockstep clocks).
    pub fn take_goal_written(&mut self) -> bool {
        std::mem::take(&mut self.goal_written)
    }

    fn read(&self, a: u16, len: u16) -> Result<&[u8], u8> {
        let (a, len) = (usize::from(a), usize::from(len));
        self.table
            .get(a..a + len)
            .filter(|_| len > 0)
            .ok_or(error::DATA_RANGE)
    }

    /// This servo's part of a Fast Sync Read (`None`: not listed, or silent): error byte and
    /// data, to be joined into one packet by the bus.
    pub fn fast_read(&mut self, p: &[u8]) -> Option<(u8, Vec<u8>)> {
        let (a, len) = (u16_at(p, 0)?, u16_at(p, 2)?);
        if !p.get(4..)?.contains(&self.id()) {
            return None;
        }
        self.since_packet_s = 0.0;
        Some(match self.read(a, len) {
            Ok(d) => (self.error_byte(0), d.to_vec()),
            Err(e) => (self.error_byte(e), vec![]),
        })
    }

    /// Handles an instruction addressed to anyone; appends this servo's reply packet (if it
    /// replies) to `reply`.
    pub fn handle(&mut self, f: &Frame, p: &[u8], reply: &mut Vec<u8>) {
        let me = self.id();
        let unicast = f.id == me;
        if !unicast && f.id != BROADCAST_ID {
            return;
        }
        self.since_packet_s = 0.0;
        let level = self.table[usize::from(addr::STATUS_RETURN_LEVEL)];
        // What to answer: None = silence; Some((error, data)).
        let answer: Option<(u8, Vec<u8>)> = match f.instruction {
            ins::PING => {
                let mut d = self.model.number().to_le_bytes().to_vec();
                d.push(self.table[6]);
                Some((0, d))
            }
            ins::READ => match (u16_at(p, 0), u16_at(p, 2), p.len()) {
                (Some(a), Some(len), 4) if unicast && level >= 1 => Some(match self.read(a, len) {
                    Ok(d) => (0, d.to_vec()),
                    Err(e) => (e, vec![]),
                }),
                (_, _, n) if unicast && level >= 1 && n != 4 => Some((error::DATA_LENGTH, vec![])),
                _ => None,
            },
            ins::WRITE | ins::REG_WRITE => {
                let result = match u16_at(p, 0) {
                    None => Err(error::DATA_LENGTH),
                    Some(a) if f.instruction == ins::WRITE => self.write(a, &p[2..]),
                    Some(a) => self.check_write(a, &p[2..]).map(|()| {
                        self.registered = Some((a, p[2..].to_vec()));
                        self.table[usize::from(addr::REGISTERED_INSTRUCTION)] = 1;
                    }),
                };
                (unicast && level == 2).then(|| (result.err().unwrap_or(0), vec![]))
            }
            ins::ACTION => {
                let result = match self.registered.take() {
                    Some((a, d)) => self.write(a, &d),
                    None => Err(error::RESULT_FAIL),
                };
                self.table[usize::from(addr::REGISTERED_INSTRUCTION)] = 0;
                (unicast && level == 2).then(|| (result.err().unwrap_or(0), vec![]))
            }
            ins::REBOOT => {
                // RAM comes back with its defaults; EEPROM is kept.
                let fresh = table::defaults(self.model);
                let ram = usize::from(addr::TORQUE_ENABLE)..TABLE_BYTES;
                self.table[ram.clone()].copy_from_slice(&fresh[ram]);
                self.registered = None;
                (unicast && level == 2).then(|| (0, vec![]))
            }
            ins::FACTORY_RESET => {
                let keep_id = matches!(p.first(), Some(0x01 | 0x02));
                let (id, baud) = (self.table[usize::from(addr::ID)], self.table[8]);
                self.table = table::defaults(self.model);
                if keep_id {
                    self.table[usize::from(addr::ID)] = id;
                }
                if p.first() == Some(&0x02) {
                    self.table[8] = baud;
                }
                (unicast && level == 2).then(|| (0, vec![]))
            }
            ins::SYNC_WRITE => {
                if let (Some(a), Some(len)) = (u16_at(p, 0), u16_at(p, 2)) {
                    let len = usize::from(len);
                    for rec in p[4..].chunks_exact(len + 1).filter(|r| r[0] == me) {
                        let _ = self.write(a, &rec[1..]);
                    }
                }
                None
            }
            ins::SYNC_READ => match (u16_at(p, 0), u16_at(p, 2)) {
                (Some(a), Some(len)) if p[4..].contains(&me) => Some(match self.read(a, len) {
                    Ok(d) => (0, d.to_vec()),
                    Err(e) => (e, vec![]),
                }),
                _ => None,
            },
            ins::BULK_READ => {
                p.chunks_exact(5)
                    .find(|r| r[0] == me)
                    .map(|r| match (u16_at(r, 1), u16_at(r, 3)) {
                        (Some(a), Some(len)) => match self.read(a, len) {
                            Ok(d) => (0, d.to_vec()),
                            Err(e) => (e, vec![]),
                        },
                        _ => (error::DATA_LENGTH, vec![]),
                    })
            }
            ins::BULK_WRITE => {
                let mut rest = p;
                while let (Some(&id), Some(a), Some(len)) =
                    (rest.first(), u16_at(rest, 1), u16_at(rest, 3))
                {
                    let end = 5 + usize::from(len);
                    let Some(data) = rest.get(5..end) else { break };
                    if id == me {
                        let _ = self.write(a, data);
                    }
                    rest = &rest[end..];
                }
                None
            }
            _ => unicast.then(|| (error::INSTRUCTION, vec![])),
        };
        if let Some((code, data)) = answer {
            let mut out = [0u8; 2 * TABLE_BYTES + 32];
            let mut scratch = [0u8; TABLE_BYTES + 8];
            if let Ok(n) = encode_status(&mut out, me, self.error_byte(code), &data, &mut scratch) {
                reply.extend_from_slice(&out[..n]);
            }
        }
    }
}
