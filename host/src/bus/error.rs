//! What can go wrong on the bus, each error naming the servo and its joint, and the bus's
//! counters. Shared by the servo layer ([`super::servos`]) and the transfers beneath it.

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
    /// A servo's Bus Watchdog fired: nod was silent on the bus for longer than it allows, and
    /// the servo now holds its position and refuses goals.
    #[error(
        "servo {id} ({axis}): its Bus Watchdog fired (nod was silent on the bus for longer than \
         robot.toml's watchdog_ms); it holds its position and refuses goals until re-armed"
    )]
    WatchdogFired {
        /// Its ID.
        id: u8,
        /// Its joint.
        axis: &'static str,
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
    /// A servo's own settings would make it refuse nod's goals (silently: a Sync Write has no
    /// reply), so nothing is moved.
    #[error("servo {id} ({axis}): {detail}; `nod config apply` writes robot.toml's settings")]
    NotConfigured {
        /// Its ID.
        id: u8,
        /// Its joint.
        axis: &'static str,
        /// Which setting, its value and what robot.toml needs.
        detail: String,
    },
    /// The safety bridge did not answer Hello.
    #[error(
        "{port}: no safety bridge answered within {waited_ms} ms (robot.toml's bus.link is \
         \"bridge\"): is the firmware running on that port (`nod sim --bridge` prints its port)?"
    )]
    BridgeSilent {
        /// The link's port.
        port: String,
        /// How long nod waited.
        waited_ms: u64,
    },
    /// The bridge speaks another link version.
    #[error("{0}")]
    BridgeVersion(nod_core::link::VersionMismatch),
    /// The bridge did not do what it was asked, or eased the head out by itself.
    #[error("safety bridge: {detail}")]
    Bridge {
        /// What happened.
        detail: String,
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

/// Counters for the summary.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct BusStats {
    /// Replies that failed once and were retried.
    pub retries: u64,
    /// Status packets that arrived for no pending request (late replies), skipped.
    pub stale: u64,
    /// Goal-position Sync Writes sent.
    pub setpoints: u64,
    /// The longest silence between two packets nod sent, µs: what a servo's Bus Watchdog
    /// sees of the host (a loaded machine shows here first).
    pub max_silence_us: u64,
}

/// A failed write: the port's fault, except a packet too large for the buffer.
pub(super) fn write_error(e: dynamixel2::WriteError, id: u8, axis: &'static str) -> BusError {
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
