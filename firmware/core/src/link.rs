//! The link between `nod` on the host and the safety bridge next to the servos (issue 16):
//! framing shared by both ends.
//!
//! A frame carries its direction's tag (so a frame is never read as one of the other
//! direction's, e.g. on a looped-back line), a sequence number (u16, little-endian), one message
//! (`postcard`, which must fill the rest exactly) and a CRC-32C of all that (little-endian),
//! COBS-encoded and ended by a 0x00 byte, so a receiver that
//! joins mid-stream or loses bytes finds the next frame at the next 0x00. A [`Receiver`] acts only
//! on frames that decode whole and are newer than the last one it took (serial-number
//! arithmetic, so the count wraps); every other frame is dropped and counted by why. Nothing
//! allocates: frames are built in and read from fixed buffers.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// The link's protocol version, exchanged in [`ToBridge::Hello`] / [`ToHost::Hello`].
pub const VERSION: u16 = 2;

/// The largest message, bytes of `postcard` encoding ([`ToHost::Status`] is the largest).
pub const MAX_MESSAGE: usize = 256;

/// Tag + sequence number + message + CRC.
const MAX_RAW: usize = 3 + MAX_MESSAGE + 4;

/// A message of one direction of the link.
pub trait Message: Serialize + DeserializeOwned {
    /// The first byte of this direction's frames.
    const TAG: u8;
    /// Whether this message opens a new session, whose sequence numbers start afresh (a host
    /// that restarted counts from 1, which a receiver that heard a long session before would
    /// otherwise drop as stale).
    fn opens_session(&self) -> bool {
        false
    }
}

/// The largest frame on the wire: the COBS encoding of the above and its 0x00.
pub const MAX_FRAME: usize = cobs::max_encoding_length(MAX_RAW) + 1;

/// CRC-32C (Castagnoli), as iSCSI uses it.
const CRC: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISCSI);

/// Host → bridge.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ToBridge {
    /// The host's link version; the bridge answers with its own.
    Hello {
        /// [`VERSION`] of the host.
        version: u16,
    },
    /// Where the head should be at `t_ms` of the host's clock (pitch, yaw, roll, degrees).
    Setpoint {
        /// Host time, milliseconds.
        t_ms: u32,
        /// Head angles, degrees.
        deg: [f32; 3],
        /// Whether the speaker is talking (the shaper's idle sway comes in silence).
        speech: bool,
    },
    /// Torque on, follow the setpoints.
    Start,
    /// Ease to neutral, then hold.
    Stop,
    /// Torque off.
    TorqueOff,
    /// The robot's settings (from `robot.toml`): the bridge shapes with them and refuses to
    /// start without them. (Variants are only ever added at the end: their index is on the
    /// wire.)
    Config(Config),
    /// Asks for a [`ToHost::Status`].
    Status,
}

/// What the bridge needs of `robot.toml`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Config {
    /// Joints (IDs, models, mounting, limits), control rate and motion settings: the bridge runs
    /// the same shaper on them.
    pub shaper: crate::shaper::Config,
    /// The host may be silent this long before the bridge eases the head to neutral, ms.
    pub host_watchdog_ms: u32,
    /// Telemetry frames per second.
    pub telemetry_hz: u16,
    /// After easing out on a host or servo fault: hold (false) or torque off (true).
    pub torque_off_on_fault: bool,
    /// The servos' own Bus Watchdog, ms (0 = off; 20..=2540): if the bridge itself goes
    /// silent on the servo bus this long, each servo stops where it is.
    pub bus_watchdog_ms: u16,
    /// How long the servos' replies to a read may take before those still owed count as
    /// missed, ms (1..=50).
    pub reply_timeout_ms: u8,
    /// How many reads in a row a servo may miss while the head moves before it is a fault
    /// (2..=100).
    pub silent_reads: u8,
}

impl Message for ToBridge {
    const TAG: u8 = 0xB1;
    fn opens_session(&self) -> bool {
        matches!(self, ToBridge::Hello { .. })
    }
}

/// Bridge → host.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ToHost {
    /// The bridge's link version.
    Hello {
        /// [`VERSION`] of the bridge.
        version: u16,
    },
    /// The servos' state, at a fixed rate.
    Telemetry(Telemetry),
    /// The answer to [`ToBridge::Status`].
    Status(Status),
}

/// What the bridge holds: its settings and its latest telemetry.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Status {
    /// The link version.
    pub version: u16,
    /// The settings it runs on (None until the host sent them).
    pub config: Option<Config>,
    /// Its state and counters now.
    pub telemetry: Telemetry,
}

impl Message for ToHost {
    const TAG: u8 = 0x4B;
}

/// Where the bridge is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Mode {
    /// No configuration yet: nothing moves.
    #[default]
    Unconfigured,
    /// Configured, torque off, waiting for Start.
    Ready,
    /// Following the host's setpoints.
    Running,
    /// Easing to neutral.
    EasingOut,
    /// Holding neutral, torque on.
    Holding,
    /// Torque off.
    Limp,
}

/// What the bridge reports at its telemetry rate.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Telemetry {
    /// Bridge time, milliseconds.
    pub t_ms: u32,
    /// Where the bridge is.
    pub mode: Mode,
    /// The last goal the bridge sent each joint, degrees (NaN before the first).
    pub goal_deg: [f32; 3],
    /// Control cycles run since the last Start (each one Sync Write of goals while moving).
    pub cycles: u32,
    /// Present angles (pitch, yaw, roll), degrees (NaN until read).
    pub present_deg: [f32; 3],
    /// Present Temperature, °C.
    pub temperature_c: [u8; 3],
    /// Present Current (Present Load on the XL430), raw.
    pub current_raw: [i16; 3],
    /// Hardware Error Status.
    pub hardware_error: [u8; 3],
    /// Whether the bridge's host watchdog has fired (the host went silent).
    pub watchdog_fired: bool,
    /// Damaged packets read off the servo bus.
    pub bus_damaged: u32,
    /// Sync Read replies each servo did not give in time, since the bridge booted.
    pub missed_replies: [u32; 3],
    /// Why the head eased out, since it last started (None while it follows the host).
    pub eased_out: Option<Reason>,
    /// Frames from the host the bridge dropped, by why.
    pub dropped: Dropped,
}

/// Why the bridge eased the head to neutral.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Reason {
    /// The host sent Stop.
    Asked,
    /// The host was silent for longer than its watchdog allows.
    HostSilent,
    /// A servo refused a packet (its status error code).
    ServoRefused {
        /// Which joint (0 pitch, 1 yaw, 2 roll).
        joint: u8,
        /// The status error code.
        code: u8,
    },
    /// A servo's reply carried the alert bit (a hardware error).
    ServoAlert {
        /// Which joint.
        joint: u8,
    },
    /// A servo stopped answering the Sync Read of present positions.
    ServoSilent {
        /// Which joint.
        joint: u8,
    },
}

/// Frames dropped by a [`Receiver`], by why.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Dropped {
    /// Not COBS, shorter than a sequence number and a CRC, or a wrong CRC (a truncated or
    /// corrupted frame).
    pub damaged: u32,
    /// Longer than [`MAX_FRAME`].
    pub too_long: u32,
    /// A CRC that matched around a message this side does not take (the other direction's, or
    /// one it cannot decode exactly).
    pub malformed: u32,
    /// Not newer than the last frame taken: a duplicate or a reordered frame.
    pub stale: u32,
}

/// Why a frame could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EncodeError {
    /// The message encodes to more than [`MAX_MESSAGE`] bytes.
    TooLarge,
}

/// The two ends speak different versions of the link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VersionMismatch {
    /// This side's [`VERSION`].
    pub ours: u16,
    /// The other side's.
    pub theirs: u16,
}

impl core::fmt::Display for VersionMismatch {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "the bridge speaks link version {}, this nod speaks {}: flash the firmware built with this nod",
            self.theirs, self.ours
        )
    }
}

/// Checks the other side's [`VERSION`].
pub fn check_version(theirs: u16) -> Result<(), VersionMismatch> {
    if theirs == VERSION {
        Ok(())
    } else {
        Err(VersionMismatch {
            ours: VERSION,
            theirs,
        })
    }
}

/// Builds the frame of `msg` with sequence number `seq` into `out`; returns its length
/// (0x00 included).
pub fn encode<T: Message>(
    seq: u16,
    msg: &T,
    out: &mut [u8; MAX_FRAME],
) -> Result<usize, EncodeError> {
    let mut raw = [0u8; MAX_RAW];
    raw[0] = T::TAG;
    raw[1..3].copy_from_slice(&seq.to_le_bytes());
    let n = postcard::to_slice(msg, &mut raw[3..3 + MAX_MESSAGE])
        .map_err(|_| EncodeError::TooLarge)?
        .len();
    let crc = CRC.checksum(&raw[..3 + n]);
    raw[3 + n..7 + n].copy_from_slice(&crc.to_le_bytes());
    let len = cobs::try_encode(&raw[..7 + n], &mut out[..MAX_FRAME - 1])
        .map_err(|_| EncodeError::TooLarge)?;
    out[len] = 0;
    Ok(len + 1)
}

/// Whether sequence number `a` comes after `b` (RFC 1982 serial-number arithmetic: within half
/// the range ahead, so the count wraps).
pub fn newer(a: u16, b: u16) -> bool {
    a != b && a.wrapping_sub(b) < 0x8000
}

/// Takes bytes off the link and yields the messages of the frames that decode whole and are
/// newer than the last one taken.
#[derive(Debug, Clone)]
pub struct Receiver<T> {
    buf: [u8; MAX_FRAME],
    len: usize,
    overflow: bool,
    last: Option<u16>,
    /// What was dropped so far.
    pub dropped: Dropped,
    _message: core::marker::PhantomData<T>,
}

impl<T> Default for Receiver<T> {
    fn default() -> Self {
        Self {
            buf: [0; MAX_FRAME],
            len: 0,
            overflow: false,
            last: None,
            dropped: Dropped::default(),
            _message: core::marker::PhantomData,
        }
    }
}

impl<T: Message> Receiver<T> {
    /// A receiver that has taken nothing yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Forgets the last sequence number taken (after a reconnection, a restarted peer counts
    /// from anywhere).
    pub fn resync(&mut self) {
        self.last = None;
    }

    /// One byte off the link; at the end of a frame, its sequence number and message if it is
    /// taken.
    pub fn push(&mut self, byte: u8) -> Option<(u16, T)> {
        if byte != 0 {
            match self.buf.get_mut(self.len) {
                Some(slot) => {
                    *slot = byte;
                    self.len += 1;
                }
                None => self.overflow = true,
            }
            return None;
        }
        let (len, overflow) = (self.len, self.overflow);
        self.len = 0;
        self.overflow = false;
        if overflow {
            self.dropped.too_long += 1;
            return None;
        }
        if len == 0 {
            return None; // delimiters between frames
        }
        let Ok(n) = cobs::decode_in_place(&mut self.buf[..len]) else {
            self.dropped.damaged += 1;
            return None;
        };
        if n < 7 {
            self.dropped.damaged += 1;
            return None;
        }
        let (body, crc) = self.buf[..n].split_at(n - 4);
        if CRC.checksum(body).to_le_bytes() != crc {
            self.dropped.damaged += 1;
            return None;
        }
        let msg = match postcard::take_from_bytes::<T>(&body[3..]) {
            Ok((msg, [])) if body[0] == T::TAG => msg,
            _ => {
                self.dropped.malformed += 1;
                return None;
            }
        };
        let seq = u16::from_le_bytes([body[1], body[2]]);
        if !msg.opens_session() && self.last.is_some_and(|last| !newer(seq, last)) {
            self.dropped.stale += 1;
            return None;
        }
        self.last = Some(seq);
        Some((seq, msg))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::vec::Vec;

    fn frame<T: Message>(seq: u16, msg: &T) -> Vec<u8> {
        let mut out = [0u8; MAX_FRAME];
        let n = encode(seq, msg, &mut out).expect("encode");
        out[..n].to_vec()
    }

    fn feed<T: Message>(rx: &mut Receiver<T>, bytes: &[u8]) -> Vec<(u16, T)> {
        bytes.iter().filter_map(|&b| rx.push(b)).collect()
    }

    fn config() -> Config {
        use crate::joint::{Direction, Joint};
        use crate::units::{DegPerSec, DegPerSec2, Degrees, Ticks};
        let j = |id| Joint {
            id,
            model: crate::servo::Model::Xl430W250,
            direction: Direction::Reversed,
            zero_offset: Ticks(-4095),
            min: Degrees(-25.5),
            max: Degrees(25.5),
            max_velocity: DegPerSec(120.0),
            max_acceleration: DegPerSec2(800.0),
        };
        Config {
            shaper: crate::shaper::Config {
                joints: [j(250), j(251), j(252)],
                control_rate_hz: 100.0,
                gain: [1.0, 0.5, 5.0],
                smoothing_s: 0.01,
                deadband: Degrees(0.1),
                neutral: [Degrees(-1.0), Degrees(0.0), Degrees(1.0)],
                ease_s: 1.5,
                idle: crate::shaper::Idle {
                    enabled: true,
                    amplitude: Degrees(1.0),
                    period_s: 4.0,
                    after_silence_s: 2.0,
                },
            },
            host_watchdog_ms: 200,
            telemetry_hz: 50,
            torque_off_on_fault: true,
            bus_watchdog_ms: 100,
            reply_timeout_ms: 8,
            silent_reads: 10,
        }
    }

    fn telemetry() -> ToHost {
        ToHost::Telemetry(Telemetry {
            t_ms: u32::MAX,
            mode: Mode::EasingOut,
            goal_deg: [1.0, -0.5, -3.5],
            cycles: u32::MAX,
            present_deg: [-25.0, 60.0, f32::MIN_POSITIVE],
            temperature_c: [30, 85, 255],
            current_raw: [i16::MIN, 0, i16::MAX],
            hardware_error: [0, 0x20, 0xFF],
            watchdog_fired: true,
            bus_damaged: u32::MAX,
            missed_replies: [u32::MAX; 3],
            eased_out: Some(Reason::ServoRefused { joint: 2, code: 7 }),
            dropped: Dropped {
                // Every counter at its longest varint: the largest telemetry there is.
                damaged: u32::MAX,
                too_long: u32::MAX - 1,
                malformed: u32::MAX - 2,
                stale: u32::MAX - 3,
            },
        })
    }

    #[test]
    fn every_message_makes_the_round_trip_and_fits() {
        let mut rx = Receiver::<ToBridge>::new();
        let msgs = [
            ToBridge::Hello { version: VERSION },
            ToBridge::Setpoint {
                t_ms: 123_456,
                deg: [1.5, -60.0, 0.0],
                speech: true,
            },
            ToBridge::Config(config()),
            ToBridge::Start,
            ToBridge::Stop,
            ToBridge::TorqueOff,
            ToBridge::Status,
        ];
        for (k, m) in msgs.iter().enumerate() {
            let f = frame(k as u16, m);
            assert!(f.len() <= MAX_FRAME);
            assert_eq!(f.iter().filter(|&&b| b == 0).count(), 1, "one delimiter");
            assert_eq!(feed(&mut rx, &f), [(k as u16, *m)]);
        }
        let mut up = Receiver::<ToHost>::new();
        assert_eq!(feed(&mut up, &frame(7, &telemetry())), [(7, telemetry())]);
        let ToHost::Telemetry(t) = telemetry() else {
            unreachable!()
        };
        let status = ToHost::Status(Status {
            version: VERSION,
            config: Some(config()),
            telemetry: t,
        });
        assert!(
            frame(8, &status).len() <= MAX_FRAME,
            "the largest message fits"
        );
        assert_eq!(feed(&mut up, &frame(8, &status)), [(8, status)]);
        assert_eq!(rx.dropped, Dropped::default());
        assert_eq!(up.dropped, Dropped::default());
    }

    #[test]
    fn truncated_corrupted_and_foreign_frames_are_dropped_and_counted() {
        let mut rx = Receiver::<ToBridge>::new();
        let good = frame(1, &ToBridge::Start);
        // Truncated: the frame loses its middle, the delimiter still comes.
        let mut cut = good.clone();
        cut.drain(2..4);
        assert!(feed(&mut rx, &cut).is_empty());
        // Corrupted: one bit flipped.
        let mut flipped = good.clone();
        flipped[1] ^= 0x04;
        assert!(feed(&mut rx, &flipped).is_empty());
        assert_eq!(rx.dropped.damaged, 2);
        // The other direction's frame, with a valid CRC (a looped-back line).
        assert!(feed(&mut rx, &frame(2, &telemetry())).is_empty());
        assert!(feed(&mut rx, &frame(3, &ToHost::Hello { version: VERSION })).is_empty());
        assert_eq!(rx.dropped.malformed, 2);
        // Noise longer than any frame, then a good frame: only the good one is taken.
        let mut bytes = std::vec![0x55u8; MAX_FRAME + 10];
        bytes.push(0);
        bytes.extend_from_slice(&good);
        assert_eq!(feed(&mut rx, &bytes), [(1, ToBridge::Start)]);
        assert_eq!(rx.dropped.too_long, 1);
    }

    #[test]
    fn duplicated_and_reordered_frames_are_never_acted_on() {
        let mut rx = Receiver::<ToBridge>::new();
        let at = |t_ms| ToBridge::Setpoint {
            t_ms,
            deg: [0.0; 3],
            speech: false,
        };
        let mut bytes = Vec::new();
        for seq in [10u16, 11, 11, 13, 12, 14] {
            bytes.extend(frame(seq, &at(u32::from(seq))));
        }
        let taken: Vec<u16> = feed(&mut rx, &bytes).iter().map(|(s, _)| *s).collect();
        assert_eq!(taken, [10, 11, 13, 14]);
        assert_eq!(rx.dropped.stale, 2);
    }

    #[test]
    fn a_hello_opens_a_new_session_counted_afresh() {
        let mut rx = Receiver::<ToBridge>::new();
        let mut bytes = frame(900, &ToBridge::Stop);
        // A new host: Hello from 1, then its frames.
        bytes.extend(frame(1, &ToBridge::Hello { version: VERSION }));
        bytes.extend(frame(2, &ToBridge::Start));
        bytes.extend(frame(2, &ToBridge::Start));
        let taken: Vec<u16> = feed(&mut rx, &bytes).iter().map(|(s, _)| *s).collect();
        assert_eq!(taken, [900, 1, 2]);
        assert_eq!(rx.dropped.stale, 1, "the duplicate");
    }

    #[test]
    fn sequence_numbers_wrap() {
        assert!(newer(0, u16::MAX) && newer(5, 65_530) && !newer(65_530, 5));
        let mut rx = Receiver::<ToBridge>::new();
        let mut bytes = Vec::new();
        for seq in [u16::MAX - 1, u16::MAX, 0, 1] {
            bytes.extend(frame(seq, &ToBridge::Stop));
        }
        assert_eq!(feed(&mut rx, &bytes).len(), 4);
        rx.resync();
        assert_eq!(feed(&mut rx, &frame(0, &ToBridge::Stop)).len(), 1);
    }

    #[test]
    fn a_version_mismatch_says_what_to_do() {
        assert!(check_version(VERSION).is_ok());
        let e = check_version(VERSION + 1).expect_err("mismatch");
        let text = std::format!("{e}");
        assert!(
            text.contains(&std::format!("link version {}", VERSION + 1)) && text.contains("flash"),
            "{text}"
        );
    }

    /// Frames built by an independent implementation (fuzz/seeds/make_seeds.py: its own COBS,
    /// CRC-32C and postcard bytes) are read as meant.
    #[test]
    fn frames_from_the_python_seed_writer_are_read_as_meant() {
        let bytes = include_bytes!("../../../fuzz/seeds/link_frames/session.bin");
        let mut rx = Receiver::<ToBridge>::new();
        let taken: Vec<ToBridge> = feed(&mut rx, bytes).into_iter().map(|(_, m)| m).collect();
        assert_eq!(
            taken,
            [
                ToBridge::Hello { version: 1 },
                ToBridge::Start,
                ToBridge::Setpoint {
                    t_ms: 10,
                    deg: [1.5, -20.0, 0.0],
                    speech: true,
                },
            ]
        );
        assert_eq!((rx.dropped.stale, rx.dropped.malformed), (1, 1));
        let mut up = Receiver::<ToHost>::new();
        let taken: Vec<ToHost> = feed(&mut up, bytes).into_iter().map(|(_, m)| m).collect();
        assert_eq!(taken, [ToHost::Hello { version: 1 }]);
    }

    proptest! {
        #[test]
        fn any_bytes_are_taken_or_dropped_never_a_panic(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
            let mut rx = Receiver::<ToBridge>::new();
            let taken = feed(&mut rx, &bytes).len() as u32;
            let d = rx.dropped;
            let frames = bytes.iter().filter(|&&b| b == 0).count() as u32;
            prop_assert!(taken + d.damaged + d.too_long + d.malformed + d.stale <= frames);
        }

        #[test]
        fn frames_survive_any_split_of_the_stream(seqs in proptest::collection::vec(any::<u16>(), 1..20)) {
            let mut rx = Receiver::<ToBridge>::new();
            let mut bytes = Vec::new();
            let mut want = Vec::new();
            let mut last: Option<u16> = None;
            for s in seqs {
                bytes.extend(frame(s, &ToBridge::Setpoint { t_ms: u32::from(s), deg: [f32::from(s); 3], speech: s % 2 == 0 }));
                if last.is_none_or(|l| newer(s, l)) {
                    want.push(s);
                    last = Some(s);
                }
            }
            let got: Vec<u16> = feed(&mut rx, &bytes).iter().map(|(s, _)| *s).collect();
            prop_assert_eq!(got, want);
        }
    }
}
