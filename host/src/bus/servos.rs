//! The Dynamixel backend: the three joints' servos over `dynamixel2`, on a real serial port or
//! the simulated head's pty (the same code path). Every multi-servo read uses the `_cb` forms
//! and checks each ID (dynamixel2 0.9.1 hides errors otherwise); a reply that fails is read
//! again on its own once, so one timeout is retried before a servo counts as lost.

use dynamixel2::instructions::SyncWriteData;
use dynamixel2::{ReadError, TransferError};
use nod_core::Axis;
use nod_core::joint::Joint;
use nod_core::servo::Model;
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

/// What went wrong on the bus, naming the servo.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The port could not be opened.
    #[error("{port}: cannot open the serial port: {error}")]
    Open {
        /// The port.
        port: String,
        /// OS error.
        error: std::io::Error,
    },
    /// A servo did not answer, also on the retry.
    #[error("servo {id} ({axis}) does not answer (no reply after one retry)")]
    Silent {
        /// Its ID.
        id: u8,
        /// Its joint.
        axis: &'static str,
    },
    /// A servo reports a hardware error (Hardware Error Status bits).
    #[error("servo {id} ({axis}) reports a hardware error: {}", hardware_error_names(*.status))]
    Hardware {
        /// Its ID.
        id: u8,
        /// Its joint.
        axis: &'static str,
        /// Hardware Error Status.
        status: u8,
    },
    /// A servo's reply arrived damaged (bad CRC, wrong ID or length), also on the retry.
    #[error("servo {id} ({axis}): damaged reply: {detail}")]
    Damaged {
        /// Its ID.
        id: u8,
        /// Its joint.
        axis: &'static str,
        /// What was wrong with it.
        detail: String,
    },
    /// A servo refused an instruction (its status error code), or the packet could not be
    /// built.
    #[error("servo {id} ({axis}): {detail}")]
    Protocol {
        /// Its ID.
        id: u8,
        /// Its joint.
        axis: &'static str,
        /// What it said.
        detail: String,
    },
    /// The servo at an ID is another model than `robot.toml` says.
    #[error("servo {id} ({axis}) is model number {found}, but robot.toml says {expected}")]
    WrongModel {
        /// Its ID.
        id: u8,
        /// Its joint.
        axis: &'static str,
        /// Model number it reports.
        found: u16,
        /// The configured model.
        expected: &'static str,
    },
    /// The serial port failed (unplugged adapter, closed pty).
    #[error("the serial port went away: {0}")]
    PortGone(std::io::Error),
}

/// Names of the Hardware Error Status bits that are set.
pub fn hardware_error_names(status: u8) -> String {
    let names = [
        (0x01, "input voltage"),
        (0x04, "overheating"),
        (0x08, "motor encoder"),
        (0x10, "electrical shock"),
        (0x20, "overload"),
    ];
    let set: Vec<&str> = names
        .iter()
        .filter(|(bit, _)| status & bit != 0)
        .map(|(_, n)| *n)
        .collect();
    if set.is_empty() {
        format!("status 0x{status:02X}")
    } else {
        set.join(", ")
    }
}

/// Slow-rate health of one servo.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Health {
    /// Present Current (or Load) raw value.
    pub current_raw: i16,
    /// Present Temperature, °C.
    pub temperature_c: u8,
    /// Hardware Error Status.
    pub hardware_error: u8,
}

/// Counters for the summary.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct BusStats {
    /// Replies that failed once and were retried.
    pub retries: u64,
    /// Goal-position Sync Writes sent.
    pub setpoints: u64,
}

/// The three joints' servos on one bus.
pub struct Servos {
    bus: dynamixel2::Bus<Vec<u8>, Vec<u8>>,
    joints: [Joint; 3],
    /// Counters.
    pub stats: BusStats,
}

impl std::fmt::Debug for Servos {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Servos")
            .field("stats", &self.stats)
            .finish()
    }
}

/// Whether an error is the port itself failing (as opposed to one servo's reply).
fn port_failure(e: &std::io::Error) -> bool {
    !matches!(
        e.kind(),
        std::io::ErrorKind::TimedOut
            | std::io::ErrorKind::WouldBlock
            | std::io::ErrorKind::Interrupted
    )
}

/// A failed write: the port's fault, except a packet too large for the buffer.
fn write_error(e: dynamixel2::WriteError, id: u8, axis: &'static str) -> BusError {
    match e {
        dynamixel2::WriteError::Write(e) | dynamixel2::WriteError::DiscardBuffer(e) => {
            BusError::PortGone(e)
        }
        other => BusError::Protocol {
            id,
            axis,
            detail: other.to_string(),
        },
    }
}

impl Servos {
    /// Opens `port` at `baud` for these joints (pitch, yaw, roll).
    pub fn open(port: &str, baud: u32, joints: [Joint; 3]) -> Result<Self, BusError> {
        let bus = dynamixel2::Bus::open(port, baud).map_err(|error| BusError::Open {
            port: port.to_string(),
            error,
        })?;
        Ok(Self {
            bus,
            joints,
            stats: BusStats::default(),
        })
    }

    /// The joints.
    pub fn joints(&self) -> &[Joint; 3] {
        &self.joints
    }

    fn ids(&self) -> [u8; 3] {
        self.joints.map(|j| j.id)
    }

    fn axis_of(&self, id: u8) -> &'static str {
        self.joints
            .iter()
            .position(|j| j.id == id)
            .map_or("unknown joint", |i| Axis::ALL[i].name())
    }

    /// Classifies a failed transfer with servo `id`.
    fn transfer_error(&self, id: u8, e: TransferError) -> BusError {
        let axis = self.axis_of(id);
        match e {
            TransferError::WriteError(w) => write_error(w, id, axis),
            TransferError::ReadError(r) => self.read_error(id, r),
        }
    }

    fn read_error(&self, id: u8, e: ReadError) -> BusError {
        let axis = self.axis_of(id);
        match e {
            ReadError::Io(e) if port_failure(&e) => BusError::PortGone(e),
            ReadError::Io(_) => BusError::Silent { id, axis },
            ReadError::MotorError(m) => BusError::Protocol {
                id,
                axis,
                detail: format!("status error {}", m.error_number()),
            },
            other => BusError::Damaged {
                id,
                axis,
                detail: other.to_string(),
            },
        }
    }

    /// Runs one transfer with servo `id`, retrying what a noisy bus explains: a timeout once,
    /// a damaged reply (the servo is there) twice. A refusal or a failed port is final.
    fn retrying<T>(
        &mut self,
        id: u8,
        mut transfer: impl FnMut(&mut dynamixel2::Bus<Vec<u8>, Vec<u8>>) -> Result<T, TransferError>,
    ) -> Result<T, BusError> {
        let (mut silent, mut damaged) = (0, 0);
        loop {
            let e = match transfer(&mut self.bus) {
                Ok(v) => return Ok(v),
                Err(e) => self.transfer_error(id, e),
            };
            let again = match e {
                BusError::Silent { .. } => {
                    silent += 1;
                    silent <= 1
                }
                BusError::Damaged { .. } => {
                    damaged += 1;
                    damaged <= 2
                }
                _ => false,
            };
            if !again {
                return Err(e);
            }
            self.stats.retries += 1;
        }
    }

    /// Reads `count` bytes at `address` from one servo (with retries). Returns the data and
    /// the reply's alert bit.
    fn read_one(&mut self, id: u8, address: u16, count: u16) -> Result<(Vec<u8>, bool), BusError> {
        self.retrying(id, |bus| bus.read(id, address, count))
            .map(|r| (r.data, r.alert))
    }

    /// Writes `data` at `address` of one servo (with retries), checking its status reply.
    pub fn write(&mut self, id: u8, address: u16, data: &[u8]) -> Result<(), BusError> {
        self.retrying(id, |bus| bus.write(id, address, data))
            .map(|_| ())
    }

    /// Reads a 1-, 2- or 4-byte little-endian value (sign-extended for 4 bytes).
    pub fn read_value(&mut self, id: u8, address: u16, size: u16) -> Result<i64, BusError> {
        let (d, _) = self.read_one(id, address, size)?;
        Ok(match *d.as_slice() {
            [a] => i64::from(a),
            [a, b] => i64::from(i16::from_le_bytes([a, b])),
            [a, b, c, e] => i64::from(i32::from_le_bytes([a, b, c, e])),
            _ => {
                return Err(BusError::Protocol {
                    id,
                    axis: self.axis_of(id),
                    detail: format!("expected {size} bytes, got {}", d.len()),
                });
            }
        })
    }

    /// Pings each joint's servo and checks it is the configured model.
    pub fn check_models(&mut self) -> Result<[u8; 3], BusError> {
        let mut firmware = [0; 3];
        for (i, j) in self.joints.into_iter().enumerate() {
            let p = self.retrying(j.id, |bus| bus.ping(j.id))?.data;
            if p.model != j.model.number() {
                return Err(BusError::WrongModel {
                    id: j.id,
                    axis: Axis::ALL[i].name(),
                    found: p.model,
                    expected: j.model.name(),
                });
            }
            firmware[i] = p.firmware;
        }
        Ok(firmware)
    }

    /// Torque on or off for the servos with these IDs.
    pub fn set_torque(&mut self, ids: &[u8], on: bool) -> Result<(), BusError> {
        for &id in ids {
            self.write(id, addr::TORQUE_ENABLE, &[u8::from(on)])?;
        }
        Ok(())
    }

    /// A Sync Read of `N` bytes at `address` from every joint, every ID checked; a failed
    /// reply is read again on its own (with retries). Fixed-size buffers: no allocation.
    fn sync_read_block<const N: usize>(
        &mut self,
        address: u16,
    ) -> Result<([[u8; N]; 3], [bool; 3]), BusError> {
        let ids = self.ids();
        let mut got = [None::<([u8; N], bool)>; 3];
        let mut port_error = None;
        let sent = self.bus.sync_read_cb(&ids, address, N as u16, |r| match r {
            Ok(r) => {
                let i = ids.iter().position(|&id| id == r.motor_id);
                if let (Some(i), Ok(d)) = (i, <[u8; N]>::try_from(r.data)) {
                    got[i] = Some((d, r.alert));
                }
            }
            Err(ReadError::Io(e)) if port_failure(&e) => port_error = Some(e),
            Err(_) => {}
        });
        if let Err(e) = sent {
            return Err(write_error(e, ids[0], self.axis_of(ids[0])));
        }
        if let Some(e) = port_error {
            return Err(BusError::PortGone(e));
        }
        let mut out = ([[0; N]; 3], [false; 3]);
        for (i, g) in got.into_iter().enumerate() {
            let (d, alert) = match g {
                Some(x) => x,
                None => {
                    self.stats.retries += 1;
                    let (d, alert) = self.read_one(ids[i], address, N as u16)?;
                    let d = <[u8; N]>::try_from(d.as_slice()).map_err(|_| BusError::Damaged {
                        id: ids[i],
                        axis: self.axis_of(ids[i]),
                        detail: format!("expected {N} bytes, got {}", d.len()),
                    })?;
                    (d, alert)
                }
            };
            out.0[i] = d;
            out.1[i] = alert;
        }
        Ok(out)
    }

    /// Present positions (pitch, yaw, roll), and each reply's alert bit.
    pub fn present(&mut self) -> Result<([Ticks; 3], [bool; 3]), BusError> {
        let (d, alert) = self.sync_read_block::<4>(addr::PRESENT_POSITION)?;
        Ok((d.map(|b| Ticks(i32::from_le_bytes(b))), alert))
    }

    /// Present Current (Present Load on the XL430) of every joint, raw.
    ///
    /// The slow-rate values are read one register at a time: a block spanning Present
    /// Velocity would often hold `FF FF FD` (−1 then a position ending in 0xFD), which needs
    /// byte stuffing, and dynamixel2 0.9.1 does not unstuff `FF FF FF FD FD` correctly.
    pub fn currents(&mut self) -> Result<[i16; 3], BusError> {
        let (d, _) = self.sync_read_block::<2>(addr::PRESENT_CURRENT)?;
        Ok(d.map(i16::from_le_bytes))
    }

    /// Present Temperature of every joint, °C.
    pub fn temperatures(&mut self) -> Result<[u8; 3], BusError> {
        let (d, _) = self.sync_read_block::<1>(addr::PRESENT_TEMPERATURE)?;
        Ok(d.map(|b| b[0]))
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
        self.bus
            .sync_write(addr::GOAL_POSITION, 4, &data[..n])
            .map_err(|e| write_error(e, 0xFE, "all joints"))?;
        self.stats.setpoints += 1;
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

    /// The model of joint `i`.
    pub fn model(&self, i: usize) -> Model {
        self.joints[i].model
    }

    /// Direct access for `scan` and `config apply`.
    pub fn raw(&mut self) -> &mut dynamixel2::Bus<Vec<u8>, Vec<u8>> {
        &mut self.bus
    }
}
