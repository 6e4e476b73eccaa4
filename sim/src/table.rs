//! The X-series control table entries a head controller uses (ROBOTIS e-manual, XM430-W350 /
//! XL430-W250 / XL330-M288): address, size, access, area, default and allowed range.

use nod_core::servo::Model;

/// Who may write an entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    /// Read-only.
    Read,
    /// Read and write.
    ReadWrite,
}

/// One control-table entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Entry {
    /// Address.
    pub addr: u16,
    /// Size in bytes (1, 2 or 4).
    pub size: u16,
    /// Name as in the e-manual.
    pub name: &'static str,
    /// Access.
    pub access: Access,
    /// In EEPROM (writable only with torque off).
    pub eeprom: bool,
    /// Factory default.
    pub default: i64,
    /// Smallest value a write may set.
    pub min: i64,
    /// Largest value a write may set.
    pub max: i64,
}

const fn rw(
    addr: u16,
    size: u16,
    name: &'static str,
    eeprom: bool,
    default: i64,
    min: i64,
    max: i64,
) -> Entry {
    Entry {
        addr,
        size,
        name,
        access: Access::ReadWrite,
        eeprom,
        default,
        min,
        max,
    }
}

const fn ro(addr: u16, size: u16, name: &'static str, eeprom: bool, default: i64) -> Entry {
    Entry {
        addr,
        size,
        name,
        access: Access::Read,
        eeprom,
        default,
        min: i64::MIN,
        max: i64::MAX,
    }
}

/// Addresses used by name elsewhere.
pub mod addr {
    /// Model Number.
    pub const MODEL_NUMBER: u16 = 0;
    /// ID.
    pub const ID: u16 = 7;
    /// Return Delay Time.
    pub const RETURN_DELAY_TIME: u16 = 9;
    /// Max Position Limit.
    pub const MAX_POSITION_LIMIT: u16 = 48;
    /// Min Position Limit.
    pub const MIN_POSITION_LIMIT: u16 = 52;
    /// Torque Enable.
    pub const TORQUE_ENABLE: u16 = 64;
    /// Status Return Level.
    pub const STATUS_RETURN_LEVEL: u16 = 68;
    /// Registered Instruction.
    pub const REGISTERED_INSTRUCTION: u16 = 69;
    /// Hardware Error Status.
    pub const HARDWARE_ERROR_STATUS: u16 = 70;
    /// Goal Position.
    pub const GOAL_POSITION: u16 = 116;
    /// Present Position.
    pub const PRESENT_POSITION: u16 = 132;
    /// Present Velocity.
    pub const PRESENT_VELOCITY: u16 = 128;
    /// Moving.
    pub const MOVING: u16 = 122;
    /// Profile Acceleration.
    pub const PROFILE_ACCELERATION: u16 = 108;
    /// Profile Velocity.
    pub const PROFILE_VELOCITY: u16 = 112;
    /// Baud Rate.
    pub const BAUD_RATE: u16 = 8;
    /// Operating Mode.
    pub const OPERATING_MODE: u16 = 11;
    /// Shutdown (which hardware errors turn the torque off).
    pub const SHUTDOWN: u16 = 63;
    /// Position P Gain.
    pub const POSITION_P_GAIN: u16 = 84;
    /// Bus Watchdog.
    pub const BUS_WATCHDOG: u16 = 98;
    /// Present Current (Present Load on the XL430).
    pub const PRESENT_CURRENT: u16 = 126;
    /// Present Temperature.
    pub const PRESENT_TEMPERATURE: u16 = 146;
    /// Velocity Trajectory.
    pub const VELOCITY_TRAJECTORY: u16 = 136;
    /// Position Trajectory.
    pub const POSITION_TRAJECTORY: u16 = 140;
    /// Goal PWM.
    pub const GOAL_PWM: u16 = 100;
    /// Goal Current.
    pub const GOAL_CURRENT: u16 = 102;
    /// Goal Velocity.
    pub const GOAL_VELOCITY: u16 = 104;
    /// Realtime Tick (milliseconds, wrapping at 32767).
    pub const REALTIME_TICK: u16 = 120;
    /// Present PWM.
    pub const PRESENT_PWM: u16 = 124;
    /// PWM Limit.
    pub const PWM_LIMIT: u16 = 36;
    /// Homing Offset.
    pub const HOMING_OFFSET: u16 = 20;
}

/// The entries (identical layout on the three models; defaults that differ are set per model).
/// Indirect Address / Data are not listed here: see [`indirect`].
pub const ENTRIES: [Entry; 52] = [
    ro(0, 2, "Model Number", true, 1020),
    ro(2, 4, "Model Information", true, 0),
    ro(6, 1, "Firmware Version", true, 48),
    rw(7, 1, "ID", true, 1, 0, 252),
    rw(8, 1, "Baud Rate", true, 1, 0, 7),
    rw(9, 1, "Return Delay Time", true, 250, 0, 254),
    rw(10, 1, "Drive Mode", true, 0, 0, 13),
    // The allowed values are 0, 1, 3, 4, 5 and 16 ([`valid_operating_mode`]).
    rw(11, 1, "Operating Mode", true, 3, 0, 16),
    rw(12, 1, "Secondary ID", true, 255, 0, 255),
    rw(13, 1, "Protocol Type", true, 2, 1, 2),
    rw(20, 4, "Homing Offset", true, 0, -1_044_479, 1_044_479),
    rw(24, 4, "Moving Threshold", true, 10, 0, 1023),
    rw(31, 1, "Temperature Limit", true, 80, 0, 100),
    rw(32, 2, "Max Voltage Limit", true, 160, 60, 160),
    rw(34, 2, "Min Voltage Limit", true, 95, 60, 160),
    rw(36, 2, "PWM Limit", true, 885, 0, 885),
    rw(38, 2, "Current Limit", true, 1193, 0, 1193),
    rw(44, 4, "Velocity Limit", true, 200, 0, 1023),
    rw(48, 4, "Max Position Limit", true, 4095, 0, 4095),
    rw(52, 4, "Min Position Limit", true, 0, 0, 4095),
    rw(63, 1, "Shutdown", true, 52, 0, 255),
    rw(64, 1, "Torque Enable", false, 0, 0, 1),
    rw(65, 1, "LED", false, 0, 0, 1),
    rw(68, 1, "Status Return Level", false, 2, 0, 2),
    ro(69, 1, "Registered Instruction", false, 0),
    ro(70, 1, "Hardware Error Status", false, 0),
    rw(76, 2, "Velocity I Gain", false, 1920, 0, 16383),
    rw(78, 2, "Velocity P Gain", false, 100, 0, 16383),
    rw(80, 2, "Position D Gain", false, 0, 0, 16383),
    rw(82, 2, "Position I Gain", false, 0, 0, 16383),
    rw(84, 2, "Position P Gain", false, 800, 0, 16383),
    rw(88, 2, "Feedforward 2nd Gain", false, 0, 0, 16383),
    rw(90, 2, "Feedforward 1st Gain", false, 0, 0, 16383),
    rw(98, 1, "Bus Watchdog", false, 0, 0, 127),
    // The goals' ranges follow the limit entries ([`goal_limit`]); these are the widest.
    rw(100, 2, "Goal PWM", false, 0, -885, 885),
    rw(102, 2, "Goal Current", false, 0, -1193, 1193),
    rw(104, 4, "Goal Velocity", false, 0, -1023, 1023),
    rw(108, 4, "Profile Acceleration", false, 0, 0, 32767),
    rw(112, 4, "Profile Velocity", false, 0, 0, 32767),
    rw(116, 4, "Goal Position", false, 0, -1_048_575, 1_048_575),
    ro(120, 2, "Realtime Tick", false, 0),
    ro(122, 1, "Moving", false, 0),
    ro(123, 1, "Moving Status", false, 0),
    ro(124, 2, "Present PWM", false, 0),
    ro(126, 2, "Present Current", false, 0),
    ro(128, 4, "Present Velocity", false, 0),
    ro(132, 4, "Present Position", false, 2048),
    ro(136, 4, "Velocity Trajectory", false, 0),
    ro(140, 4, "Position Trajectory", false, 2048),
    ro(144, 2, "Present Input Voltage", false, 120),
    ro(146, 1, "Present Temperature", false, 30),
    ro(147, 1, "Backup Ready", false, 0),
];

/// The table's size in bytes (Indirect Data 56 at 661 is the last entry).
pub const TABLE_BYTES: usize = 662;

/// Indirect Address 1–56 and Indirect Data 1–56 (e-manual "Indirect Address, Indirect
/// Data"): Indirect Data *n* reads and writes the byte at the address Indirect Address *n*
/// holds (a RAM address, 64–661; factory: its own Indirect Data's address).
pub mod indirect {
    /// The two banks: (first Indirect Address, first Indirect Data, first *n* − 1).
    const BANKS: [(u16, u16, u16); 2] = [(168, 224, 0), (578, 634, 28)];
    /// Entries per bank.
    const PER_BANK: u16 = 28;
    /// Addresses an Indirect Address may hold.
    pub const TARGETS: core::ops::RangeInclusive<i64> = 64..=661;

    /// The index (0-based) of the Indirect Address entry starting at `addr`.
    pub fn address_slot(addr: u16) -> Option<u16> {
        BANKS.iter().find_map(|&(a, _, n0)| {
            (a..a + 2 * PER_BANK)
                .contains(&addr)
                .then(|| n0 + (addr - a) / 2)
                .filter(|_| (addr - a).is_multiple_of(2))
        })
    }

    /// The index (0-based) of the Indirect Data byte at `addr`.
    pub fn data_slot(addr: u16) -> Option<u16> {
        BANKS
            .iter()
            .find_map(|&(_, d, n0)| (d..d + PER_BANK).contains(&addr).then(|| n0 + addr - d))
    }

    /// The address of slot `n`'s Indirect Address entry.
    pub fn address_of(n: u16) -> u16 {
        let (a, _, n0) = BANKS[usize::from(n / PER_BANK)];
        a + 2 * (n - n0)
    }

    /// The address of slot `n`'s Indirect Data byte (its Indirect Address's factory value).
    pub fn data_of(n: u16) -> u16 {
        let (_, d, n0) = BANKS[usize::from(n / PER_BANK)];
        d + n - n0
    }

    /// The number of slots.
    pub const SLOTS: u16 = 2 * PER_BANK;
}

/// Whether `mode` is an Operating Mode the X series has (e-manual "Operating Mode (11)":
/// 0 current, 1 velocity, 3 position, 4 extended position, 5 current-based position,
/// 16 PWM).
pub fn valid_operating_mode(mode: i64) -> bool {
    matches!(mode, 0 | 1 | 3 | 4 | 5 | 16)
}

/// The limit entry that bounds a goal (e-manual: Goal PWM within ±PWM Limit, Goal Current
/// within ±Current Limit, Goal Velocity within ±Velocity Limit), as (goal, limit address).
pub const GOAL_LIMITS: [(u16, u16); 3] = [(100, 36), (102, 38), (104, 44)];

/// Whether the 2-byte entry at `addr` is signed (Goal PWM, Goal Current, Present PWM,
/// Present Current / Load).
pub fn is_signed(addr: u16) -> bool {
    matches!(addr, 100 | 102 | 124 | 126)
}

/// The entry starting at `addr`.
pub fn entry(addr: u16) -> Option<&'static Entry> {
    ENTRIES.iter().find(|e| e.addr == addr)
}

/// Factory defaults for `model` (Model Number, limits and speeds differ between models).
pub fn defaults(model: Model) -> [u8; TABLE_BYTES] {
    let mut t = [0u8; TABLE_BYTES];
    for e in &ENTRIES {
        let v = match (e.addr, model) {
            (addr::MODEL_NUMBER, m) => i64::from(m.number()),
            (44, Model::Xl330M288) => 445,
            (44, Model::Xl430W250) => 265,
            _ => e.default,
        };
        let bytes = (v as i32).to_le_bytes();
        t[usize::from(e.addr)..usize::from(e.addr + e.size)]
            .copy_from_slice(&bytes[..usize::from(e.size)]);
    }
    for n in 0..indirect::SLOTS {
        let a = usize::from(indirect::address_of(n));
        t[a..a + 2].copy_from_slice(&indirect::data_of(n).to_le_bytes());
    }
    t
}
