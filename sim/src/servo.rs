//! One simulated servo's firmware: Protocol 2.0 instructions against its control table.

use crate::profile::{Profile, TICKS_PER_S_PER_VELOCITY_UNIT};
use crate::table::{self, Access, TABLE_BYTES, addr};
use nod_core::protocol::{BROADCAST_ID, Frame, encode_status, instruction as ins};
use nod_core::servo::Model;

/// Status error codes (the reply's error byte), as Protocol 2.0's "Status Packet" section
/// defines them.
pub mod error {
    /// Result fail: the instruction could not be carried out (Clear while moving, Action
    /// with nothing registered).
    pub const RESULT_FAIL: u8 = 0x01;
    /// Undefined instruction.
    pub const INSTRUCTION: u8 = 0x02;
    /// A value outside the entry's own minimum/maximum (e.g. Operating Mode 2), or a goal
    /// written while Bus Watchdog has fired ("Range Error", e-manual "Bus Watchdog (98)").
    pub const DATA_RANGE: u8 = 0x04;
    /// Wrong parameter count, or a write covering part of an entry.
    pub const DATA_LENGTH: u8 = 0x05;
    /// A goal beyond its limit entry (Goal Position outside Min/Max Position Limit, Goal
    /// Velocity beyond ±Velocity Limit, Goal Current / PWM beyond their limits).
    pub const DATA_LIMIT: u8 = 0x06;
    /// A read-only or undefined address, or EEPROM while torque is on.
    pub const ACCESS: u8 = 0x07;
    /// Bit set while Hardware Error Status is non-zero.
    pub const ALERT: u8 = 0x80;
}

/// How long a servo is silent after REBOOT, seconds. Not an e-manual figure (it gives
/// none): nod's assumption, so that a client that does not wait for the servo to come back
/// fails here as it would on a real bus.
pub const BOOT_S: f64 = 0.5;

/// Extended Position Mode's Goal Position range, ticks (e-manual "Goal Position (116)").
const EXTENDED_GOAL_TICKS: i64 = 1_048_575;

/// The Clear instruction's fixed parameters after its option byte (Protocol 2.0 "Clear").
const CLEAR_KEY: [u8; 4] = [0x44, 0x58, 0x4C, 0x22];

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
    /// Whether Goal Position holds a commanded value (written, or set by torque on) rather
    /// than the factory 0.
    commanded: bool,
    /// Seconds of boot left after REBOOT (silent meanwhile).
    boot_s: f64,
    /// Milliseconds since power-on (Realtime Tick counts them modulo 32768).
    uptime_ms: f64,
    /// Whole turns taken off Present Position by Clear, ticks.
    cleared_ticks: f64,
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
            commanded: false,
            boot_s: 0.0,
            uptime_ms: 0.0,
            cleared_ticks: 0.0,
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
        let size = match (table::entry(a), table::indirect::address_slot(a)) {
            (Some(e), _) => e.size,
            (None, Some(_)) => 2,
            (None, None) => return 0,
        };
        decode(a, &self.table[usize::from(a)..usize::from(a + size)])
    }

    /// Goal Position as a shaft position (without Homing Offset and Clear), ticks, if it
    /// holds a commanded value (written by a host, or set by torque on); `None` while it
    /// holds the factory value.
    pub fn commanded_goal(&self) -> Option<f64> {
        let offset = self.get(addr::HOMING_OFFSET) as f64 - self.cleared_ticks;
        self.commanded
            .then(|| self.get(addr::GOAL_POSITION) as f64 - offset)
    }

    /// True while the servo boots after REBOOT (it hears nothing).
    pub fn booting(&self) -> bool {
        self.boot_s > 0.0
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
        self.boot_s = (self.boot_s - dt).max(0.0);
        self.uptime_ms += dt * 1000.0;
        self.set(addr::REALTIME_TICK, (self.uptime_ms as i64) % 32768);
        // Present Position = actual position + Homing Offset (e-manual "Homing Offset
        // (20)"), counted from where Clear last put it.
        let offset = self.get(addr::HOMING_OFFSET) as f64 - self.cleared_ticks;
        let shaft = shaft.map(|s| Shaft {
            position_ticks: s.position_ticks + offset,
            ..s
        });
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
        // The drive's duty cycle, taken as proportional to the torque (full PWM Limit at
        // stall): an approximation, without the back-EMF term.
        let pwm = torque_nm / motor.stall_torque_nm * self.get(addr::PWM_LIMIT) as f64;
        self.set(addr::PRESENT_PWM, pwm.round() as i64);
        torque_nm
    }

    /// Bus Watchdog (e-manual "Bus Watchdog (98)"): with torque on and a non-zero value,
    /// silence longer than value × 20 ms stops the servo where it is and sets the register to
    /// -1 (0xFF), after which goal writes (PWM, Current, Velocity, Position) are refused with
    /// a range error until the host writes 0.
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

    /// Where a write of `data` at `a` lands: Indirect Data bytes are redirected to the
    /// addresses their Indirect Address entries hold; consecutive addresses form one segment.
    fn segments(&self, a: u16, data: &[u8]) -> Vec<(u16, Vec<u8>)> {
        let mut out: Vec<(u16, Vec<u8>)> = Vec::new();
        for (k, &b) in data.iter().enumerate() {
            let at = a + k as u16;
            let to = match table::indirect::data_slot(at) {
                Some(n) => self.get(table::indirect::address_of(n)) as u16,
                None => at,
            };
            match out.last_mut() {
                Some((start, bytes)) if *start + bytes.len() as u16 == to => bytes.push(b),
                _ => out.push((to, vec![b])),
            }
        }
        out
    }

    /// Checks that writing `data` at `a` is allowed: the whole write, or nothing.
    fn check_write(&self, a: u16, data: &[u8]) -> Result<(), u8> {
        if data.is_empty() {
            return Err(error::DATA_LENGTH);
        }
        if usize::from(a) + data.len() > TABLE_BYTES {
            return Err(error::ACCESS);
        }
        self.segments(a, data)
            .iter()
            .try_for_each(|(at, bytes)| self.check_segment(*at, bytes))
    }

    /// Checks a direct write: whole entries, writable, each value in its range and limits.
    fn check_segment(&self, a: u16, data: &[u8]) -> Result<(), u8> {
        let end = usize::from(a) + data.len();
        let torque = self.table[usize::from(addr::TORQUE_ENABLE)] != 0;
        let mut at = a;
        while usize::from(at) < end {
            let (size, access, eeprom, lo, hi) =
                match (table::entry(at), table::indirect::address_slot(at)) {
                    (Some(e), _) => (e.size, e.access, e.eeprom, e.min, e.max),
                    (None, Some(_)) => {
                        let t = table::indirect::TARGETS;
                        (2, Access::ReadWrite, false, *t.start(), *t.end())
                    }
                    (None, None)
                        if table::ENTRIES
                            .iter()
                            .any(|e| e.addr < at && at < e.addr + e.size) =>
                    {
                        return Err(error::DATA_LENGTH);
                    }
                    (None, None) => return Err(error::ACCESS),
                };
            let off = usize::from(at - a);
            let bytes = data
                .get(off..off + usize::from(size))
                .ok_or(error::DATA_LENGTH)?;
            if access == Access::Read || (eeprom && torque) {
                return Err(error::ACCESS);
            }
            let v = decode(at, bytes);
            self.check_value(at, v, lo, hi)?;
            at += size;
        }
        Ok(())
    }

    /// The value rules of one entry (e-manual, each entry's "Range").
    fn check_value(&self, at: u16, v: i64, lo: i64, hi: i64) -> Result<(), u8> {
        let goal = matches!(
            at,
            addr::GOAL_PWM | addr::GOAL_CURRENT | addr::GOAL_VELOCITY | addr::GOAL_POSITION
        );
        if goal && self.watchdog_tripped() {
            return Err(error::DATA_RANGE);
        }
        if at == addr::OPERATING_MODE && !table::valid_operating_mode(v) {
            return Err(error::DATA_RANGE);
        }
        if at == addr::GOAL_POSITION {
            // Extended Position Mode ignores the position limits.
            if self.get(addr::OPERATING_MODE) == 4 {
                return if v.abs() <= EXTENDED_GOAL_TICKS {
                    Ok(())
                } else {
                    Err(error::DATA_RANGE)
                };
            }
            let (min, max) = (
                self.get(addr::MIN_POSITION_LIMIT),
                self.get(addr::MAX_POSITION_LIMIT),
            );
            return if (min..=max).contains(&v) {
                Ok(())
            } else {
                Err(error::DATA_LIMIT)
            };
        }
        if let Some(&(_, limit)) = table::GOAL_LIMITS.iter().find(|g| g.0 == at)
            && v.abs() > self.get(limit)
        {
            return Err(error::DATA_LIMIT);
        }
        if v < lo || v > hi {
            return Err(error::DATA_RANGE);
        }
        Ok(())
    }

    fn write(&mut self, a: u16, data: &[u8]) -> Result<(), u8> {
        self.check_write(a, data)?;
        for (at, bytes) in self.segments(a, data) {
            self.write_segment(at, &bytes);
        }
        Ok(())
    }

    fn write_segment(&mut self, a: u16, data: &[u8]) {
        let was_on = self.get(addr::TORQUE_ENABLE) == 1;
        self.table[usize::from(a)..usize::from(a) + data.len()].copy_from_slice(data);
        let end = a + data.len() as u16;
        let covers = |x: u16| a <= x && end > x;
        if !was_on && self.get(addr::TORQUE_ENABLE) == 1 && covers(addr::TORQUE_ENABLE) {
            // Torque on holds where the shaft is: no jump toward a stale goal.
            let here = self.get(addr::PRESENT_POSITION);
            let here = if self.get(addr::OPERATING_MODE) == 4 {
                here
            } else {
                here.clamp(
                    self.get(addr::MIN_POSITION_LIMIT),
                    self.get(addr::MAX_POSITION_LIMIT),
                )
            };
            self.set(addr::GOAL_POSITION, here);
            self.commanded = true;
        }
        if covers(addr::GOAL_POSITION) {
            self.goal_written = true;
            self.commanded = true;
        }
    }

    /// True once since the last call that Goal Position was written (for lockstep clocks).
    pub fn take_goal_written(&mut self) -> bool {
        std::mem::take(&mut self.goal_written)
    }

    /// `len` bytes from `a`; Indirect Data bytes read the address their Indirect Address
    /// holds. Reserved bytes between entries read 0, as a block read across them does on a
    /// real servo.
    fn read(&self, a: u16, len: u16) -> Result<Vec<u8>, u8> {
        if len == 0 {
            return Err(error::DATA_LENGTH);
        }
        if usize::from(a) + usize::from(len) > TABLE_BYTES {
            return Err(error::ACCESS);
        }
        Ok((a..a + len)
            .map(|at| {
                let from = match table::indirect::data_slot(at) {
                    Some(n) => self.get(table::indirect::address_of(n)) as usize,
                    None => usize::from(at),
                };
                self.table[from]
            })
            .collect())
    }

    /// Whether Status Return Level `level` lets this servo answer `instruction` (e-manual
    /// "Status Return Level (68)": 0 answers PING only, 1 also the read instructions, 2 all).
    /// The level is the one in force when the instruction arrived: a write that changes it is
    /// answered, or not, by the old level.
    fn answers(level: u8, instruction: u8) -> bool {
        let read = matches!(
            instruction,
            ins::READ | ins::SYNC_READ | ins::BULK_READ | ins::FAST_SYNC_READ | ins::FAST_BULK_READ
        );
        match level {
            0 => instruction == ins::PING,
            1 => instruction == ins::PING || read,
            _ => true,
        }
    }

    /// This servo's part of a Fast Sync or Fast Bulk Read of `len` bytes at `a` (`None`:
    /// booting, or Status Return Level 0): error byte and data, to be joined into one packet
    /// by the bus.
    pub fn fast_read(&mut self, a: u16, len: u16) -> Option<(u8, Vec<u8>)> {
        if self.booting() {
            return None;
        }
        self.since_packet_s = 0.0;
        let level = self.table[usize::from(addr::STATUS_RETURN_LEVEL)];
        if !Self::answers(level, ins::FAST_SYNC_READ) {
            return None;
        }
        Some(match self.read(a, len) {
            Ok(d) => (self.error_byte(0), d),
            Err(e) => (self.error_byte(e), vec![]),
        })
    }

    /// Clear (Protocol 2.0 "Clear", option 0x01): Present Position back within one turn
    /// (0–4095), only while the servo stands still.
    fn clear(&mut self, p: &[u8]) -> Result<(), u8> {
        if p.len() != 5 || p[0] != 0x01 || p[1..] != CLEAR_KEY {
            return Err(error::DATA_RANGE);
        }
        if self.get(addr::MOVING) != 0 {
            return Err(error::RESULT_FAIL);
        }
        let turns = self.get(addr::PRESENT_POSITION).div_euclid(4096);
        let ticks = (turns * 4096) as f64;
        self.cleared_ticks += ticks;
        self.profile.position -= ticks;
        self.set(
            addr::GOAL_POSITION,
            self.get(addr::GOAL_POSITION) - turns * 4096,
        );
        self.set(
            addr::PRESENT_POSITION,
            self.get(addr::PRESENT_POSITION) - turns * 4096,
        );
        self.set(
            addr::POSITION_TRAJECTORY,
            self.get(addr::POSITION_TRAJECTORY) - turns * 4096,
        );
        Ok(())
    }

    /// Handles an instruction addressed to anyone; appends this servo's reply packet (if it
    /// replies) to `reply`.
    pub fn handle(&mut self, f: &Frame, p: &[u8], reply: &mut Vec<u8>) {
        let me = self.id();
        let unicast = f.id == me;
        if (!unicast && f.id != BROADCAST_ID) || self.booting() {
            return;
        }
        self.since_packet_s = 0.0;
        let level = self.table[usize::from(addr::STATUS_RETURN_LEVEL)];
        let read_reply = |s: &Self, a: Option<u16>, len: Option<u16>| match (a, len) {
            (Some(a), Some(len)) => Some(match s.read(a, len) {
                Ok(d) => (0, d),
                Err(e) => (e, vec![]),
            }),
            _ => Some((error::DATA_LENGTH, vec![])),
        };
        // What to answer: None = silence; Some((error, data)).
        let answer: Option<(u8, Vec<u8>)> = match f.instruction {
            ins::PING => {
                let mut d = self.model.number().to_le_bytes().to_vec();
                d.push(self.table[6]);
                Some((0, d))
            }
            ins::READ if unicast && p.len() == 4 => read_reply(self, u16_at(p, 0), u16_at(p, 2)),
            ins::READ if unicast => Some((error::DATA_LENGTH, vec![])),
            ins::READ => None,
            ins::WRITE | ins::REG_WRITE => {
                let result = match u16_at(p, 0) {
                    None => Err(error::DATA_LENGTH),
                    Some(a) if f.instruction == ins::WRITE => self.write(a, &p[2..]),
                    Some(a) => self.check_write(a, &p[2..]).map(|()| {
                        self.registered = Some((a, p[2..].to_vec()));
                        self.table[usize::from(addr::REGISTERED_INSTRUCTION)] = 1;
                    }),
                };
                unicast.then(|| (result.err().unwrap_or(0), vec![]))
            }
            ins::ACTION => {
                let result = match self.registered.take() {
                    Some((a, d)) => self.write(a, &d),
                    None => Err(error::RESULT_FAIL),
                };
                self.table[usize::from(addr::REGISTERED_INSTRUCTION)] = 0;
                unicast.then(|| (result.err().unwrap_or(0), vec![]))
            }
            ins::REBOOT => {
                // RAM comes back with its defaults; EEPROM is kept. The reply goes out
                // before the servo goes quiet for its boot.
                let fresh = table::defaults(self.model);
                let ram = usize::from(addr::TORQUE_ENABLE)..TABLE_BYTES;
                self.table[ram.clone()].copy_from_slice(&fresh[ram]);
                self.registered = None;
                self.commanded = false;
                self.boot_s = BOOT_S;
                // The absolute encoder is read afresh: Present Position back within a turn.
                self.cleared_ticks = 0.0;
                unicast.then(|| (0, vec![]))
            }
            // Protocol 2.0 "Factory Reset": a broadcast with option 0xFF (reset everything,
            // ID included) is not executed, or every servo would become ID 1.
            ins::FACTORY_RESET if f.id == BROADCAST_ID && p.first() == Some(&0xFF) => None,
            ins::FACTORY_RESET => {
                let option = p.first().copied();
                let result = if matches!(option, Some(0x01 | 0x02 | 0xFF)) {
                    let (id, baud) = (self.table[usize::from(addr::ID)], self.table[8]);
                    self.table = table::defaults(self.model);
                    if option != Some(0xFF) {
                        self.table[usize::from(addr::ID)] = id;
                    }
                    if option == Some(0x02) {
                        self.table[8] = baud;
                    }
                    self.commanded = false;
                    Ok(())
                } else {
                    Err(error::DATA_RANGE)
                };
                unicast.then(|| (result.err().unwrap_or(0), vec![]))
            }
            ins::CLEAR => {
                let result = self.clear(p);
                unicast.then(|| (result.err().unwrap_or(0), vec![]))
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
            ins::SYNC_READ => p
                .get(4..)
                .filter(|ids| ids.contains(&me))
                .and_then(|_| read_reply(self, u16_at(p, 0), u16_at(p, 2))),
            ins::BULK_READ => p
                .chunks_exact(5)
                .find(|r| r[0] == me)
                .and_then(|r| read_reply(self, u16_at(r, 1), u16_at(r, 3))),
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
        if let Some((code, data)) = answer.filter(|_| Self::answers(level, f.instruction)) {
            let mut out = [0u8; 2 * TABLE_BYTES + 32];
            let mut scratch = [0u8; TABLE_BYTES + 8];
            if let Ok(n) = encode_status(&mut out, me, self.error_byte(code), &data, &mut scratch) {
                reply.extend_from_slice(&out[..n]);
            }
        }
    }
}
