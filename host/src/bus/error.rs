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
    /// A servo did not answer, also on the retries. When nod's own thread was late at the
    /// close of a reply window (a busy computer), the message says so: the servo may be fine.
    #[error("servo {id} ({axis}) does not answer (no reply in {tries} tries){}", late_note(*.late_ms))]
    Silent {
        /// Its ID.
        id: u8,
        /// Its joint.
        axis: &'static str,
        /// Requests sent (1 + robot.toml's `retries`).
        tries: u8,
        /// How late nod's thread was at the close of the last reply window, ms (0: on time).
        late_ms: u32,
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

/// How late nod's own thread may be at the close of a reply window before an error blames
/// the computer rather than only the servo, ms.
pub const LATE_NOTE_MS: u32 = 5;

/// The part of a message that says nod itself was starved.
fn late_note(late_ms: u32) -> String {
    if late_ms < LATE_NOTE_MS {
        return String::new();
    }
    format!(
        "; nod's loop was late by {late_ms} ms when the reply window closed: the computer is \
         too busy for the control loop (README: \"Timing on a busy computer\")"
    )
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
    /// The longest a reply took to come, from its request, µs: what robot.toml's
    /// `reply_timeout_ms` must cover on this machine and adapter.
    pub max_reply_us: u64,
    /// The most nod's thread was late at the close of a reply window, µs (a busy computer).
    pub max_late_us: u64,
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A servo lost while nod's own thread was late says the computer is too busy; one lost
    /// on time does not blame the computer.
    #[test]
    fn a_lost_servo_says_when_nod_itself_was_late() {
        let lost = |late_ms| BusError::Silent {
            id: 3,
            axis: "roll",
            tries: 2,
            late_ms,
        };
        let on_time = lost(0).to_string();
        assert_eq!(
            on_time,
            "servo 3 (roll) does not answer (no reply in 2 tries)"
        );
        let late = lost(140).to_string();
        assert!(late.starts_with(&on_time), "{late}");
        assert!(late.contains("nod's loop was late by 140 ms"), "{late}");
        assert!(!lost(LATE_NOTE_MS - 1).to_string().contains("late"));
    }
}
