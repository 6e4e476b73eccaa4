//! Scenarios the bridge must pass on its own target (feature `selftest`): the on-target test
//! binary (`boards/mps2-an386/tests/on_target.rs`) runs them on the emulated Cortex-M4F and
//! prints "N passed, N failed"; the host tests run the same ones. Each scripts a host and
//! three servos around a [`Bridge`] on an injected clock, with no allocation.

use crate::servos::{Read, Replies, Reply, read};
use crate::{Bridge, State};
use nod_core::joint::{Direction, Joint};
use nod_core::link::{
    Config, MAX_FRAME, Mode, Reason, Receiver, ToBridge, ToHost, VERSION, encode,
};
use nod_core::protocol::{Parser, encode_status, instruction as ins};
use nod_core::servo::Model;
use nod_core::shaper::{self, Idle};
use nod_core::units::{DegPerSec, DegPerSec2, Degrees, Ticks};

/// A scenario: Ok, or what went wrong.
pub type Scenario = fn() -> Result<(), &'static str>;

/// Every scenario, by name.
pub const ALL: &[(&str, Scenario)] = &[
    (
        "link frames round-trip and damage is counted",
        link_round_trip,
    ),
    (
        "goals stay within the limits whatever the host asks",
        limits_hold,
    ),
    (
        "a silent host makes the head ease to neutral",
        host_watchdog,
    ),
    ("a silent servo is a fault naming it", silent_servo),
    (
        "Sync Read replies are read by their length",
        replies_by_length,
    ),
];

fn check(ok: bool, what: &'static str) -> Result<(), &'static str> {
    if ok { Ok(()) } else { Err(what) }
}

/// robot.toml's default head, as the host sends it.
pub fn config() -> Config {
    let j = |id, lim: f32, v: f32, a: f32| Joint {
        id,
        model: Model::Xm430W350,
        direction: Direction::Normal,
        zero_offset: Ticks(2048),
        min: Degrees(-lim),
        max: Degrees(lim),
        max_velocity: DegPerSec(v),
        max_acceleration: DegPerSec2(a),
    };
    Config {
        shaper: shaper::Config {
            joints: [
                j(2, 23.5, 120.0, 800.0),
                j(1, 60.0, 150.0, 1200.0),
                j(3, 20.0, 100.0, 600.0),
            ],
            control_rate_hz: 100.0,
            gain: [1.0; 3],
            smoothing_s: 0.01,
            deadband: Degrees(0.088),
            neutral: [Degrees(0.0); 3],
            ease_s: 1.5,
            idle: Idle {
                enabled: true,
                amplitude: Degrees(0.8),
                period_s: 4.0,
                after_silence_s: 2.0,
            },
        },
        host_watchdog_ms: 100,
        telemetry_hz: 50,
        torque_off_on_fault: true,
        bus_watchdog_ms: 100,
        reply_timeout_ms: 8,
        silent_reads: 10,
    }
}

/// The host's side of the link: numbered frames.
pub(crate) struct Host {
    /// The last sequence number sent.
    pub(crate) seq: u16,
}

impl Host {
    /// Sends `msg` to the bridge at `now_ms`.
    pub(crate) fn send(&mut self, b: &mut Bridge, msg: ToBridge, now_ms: u32) {
        self.seq = self.seq.wrapping_add(1);
        let mut out = [0u8; MAX_FRAME];
        if let Ok(n) = encode(self.seq, &msg, &mut out) {
            for &x in &out[..n] {
                b.host_byte(x, now_ms);
            }
        }
    }

    /// Sends the target `deg` (the speaker talking) at `now_ms`.
    pub(crate) fn setpoint(&mut self, b: &mut Bridge, deg: [f32; 3], now_ms: u32) {
        let msg = ToBridge::Setpoint {
            t_ms: now_ms,
            deg,
            speech: true,
        };
        self.send(b, msg, now_ms);
    }
}

/// Three servos that are where they were last sent (`answer[k]` false: joint k is gone).
struct Servos {
    at: [i32; 3],
    answer: [bool; 3],
}

impl Servos {
    /// One cycle at `now_ms`: the bridge's packets go to the servos, which answer its read.
    fn cycle(&mut self, b: &mut Bridge, now_ms: u32) {
        let mut parser = Parser::new();
        let mut goal = None;
        let mut read_len = None;
        b.cycle(now_ms, |bytes| {
            for &x in bytes {
                if let Ok(Some(f)) = parser.feed(x) {
                    let p = parser.params(&f);
                    if f.instruction == ins::SYNC_WRITE && p.len() >= 19 && p[..2] == [116, 0] {
                        goal = Some(core::array::from_fn(|k| {
                            let r = &p[4 + 5 * k + 1..4 + 5 * k + 5];
                            i32::from_le_bytes([r[0], r[1], r[2], r[3]])
                        }));
                    }
                    if f.instruction == ins::SYNC_READ && p.len() >= 4 {
                        read_len = Some(usize::from(u16::from_le_bytes([p[2], p[3]])));
                    }
                }
            }
        });
        if let Some(g) = goal {
            self.at = g;
        }
        let Some(len) = read_len else { return };
        for (k, id) in [2u8, 1, 3].into_iter().enumerate() {
            if !self.answer[k] {
                continue;
            }
            let mut data = [0u8; 21];
            let at = if len == 21 { 6 } else { 0 };
            if len >= 4 {
                data[at..at + 4].copy_from_slice(&self.at[k].to_le_bytes());
            }
            let mut out = [0u8; 64];
            let mut scratch = [0u8; 32];
            if let Ok(n) = encode_status(&mut out, id, 0, &data[..len.min(21)], &mut scratch) {
                for &x in &out[..n] {
                    b.servo_byte(x, now_ms + 1);
                }
            }
        }
    }
}

/// A configured bridge, started at rest at 0° on every joint, at 1000 ms.
fn running() -> Result<(Bridge, Host, Servos), &'static str> {
    let mut b = Bridge::new();
    let mut h = Host { seq: 0 };
    let mut s = Servos {
        at: [2048; 3],
        answer: [true; 3],
    };
    h.send(&mut b, ToBridge::Config(config()), 0);
    check(b.state() == State::Ready, "configured")?;
    s.cycle(&mut b, 990);
    h.send(&mut b, ToBridge::Start, 1000);
    check(b.state() == State::Running, "started")?;
    Ok((b, h, s))
}

fn link_round_trip() -> Result<(), &'static str> {
    let mut rx = Receiver::<ToBridge>::new();
    let msgs = [
        ToBridge::Hello { version: VERSION },
        ToBridge::Setpoint {
            t_ms: 123_456,
            deg: [1.5, -60.0, f32::MIN_POSITIVE],
            speech: true,
        },
        ToBridge::Config(config()),
        ToBridge::Start,
        ToBridge::Stop,
        ToBridge::TorqueOff,
        ToBridge::Status,
    ];
    let mut out = [0u8; MAX_FRAME];
    for (k, m) in msgs.iter().enumerate() {
        let n = encode(k as u16 + 1, m, &mut out).map_err(|_| "encode")?;
        let got = out[..n].iter().find_map(|&x| rx.push(x));
        check(got == Some((k as u16 + 1, *m)), "a frame read back as sent")?;
    }
    let n = encode(99, &ToBridge::Stop, &mut out).map_err(|_| "encode")?;
    out[2] ^= 0x40;
    check(
        out[..n].iter().all(|&x| rx.push(x).is_none()),
        "a damaged frame is not taken",
    )?;
    check(rx.dropped.damaged == 1, "and is counted")
}

fn limits_hold() -> Result<(), &'static str> {
    let (mut b, mut h, mut s) = running()?;
    let c = config();
    for k in 0..400u32 {
        let now = 1010 + 10 * k;
        let wild = [90.0, -170.0, if k % 2 == 0 { f32::NAN } else { 1e30 }];
        h.setpoint(&mut b, wild, now);
        s.cycle(&mut b, now);
        for (j, t) in c.shaper.joints.iter().zip(s.at) {
            let deg = j.to_degrees(Ticks(t)).0;
            check(
                deg >= j.min.0 - 0.09 && deg <= j.max.0 + 0.09,
                "a goal outside the limits",
            )?;
        }
    }
    let pitch = c.shaper.joints[0];
    check(
        pitch.to_degrees(Ticks(s.at[0])).0 > pitch.max.0 - 0.2,
        "it went to the limit",
    )
}

fn host_watchdog() -> Result<(), &'static str> {
    let (mut b, mut h, mut s) = running()?;
    for k in 0..100u32 {
        h.setpoint(&mut b, [15.0, 30.0, 10.0], 1010 + 10 * k);
        s.cycle(&mut b, 1010 + 10 * k);
    }
    // Silent from 2000 ms on; the watchdog allows 100 ms, the ease 1.5 s.
    let mut limp_at = None;
    for k in 0..300u32 {
        let now = 2010 + 10 * k;
        s.cycle(&mut b, now);
        if now <= 2100 && b.state() != State::Running {
            return Err("eased out before the watchdog's time");
        }
        if let State::Limp(why) = b.state() {
            check(why == Reason::HostSilent, "the reason is the silent host")?;
            limp_at = Some(now);
            break;
        }
    }
    let at = limp_at.ok_or("never went limp")?;
    check(at <= 2000 + 100 + 1500 + 30, "eased out within ease_s")?;
    check(s.at == [2048; 3], "at neutral")?;
    let mut out = [0u8; MAX_FRAME];
    let n = b.host_frame(at, &mut out).ok_or("telemetry due")?;
    let mut rx = Receiver::<ToHost>::new();
    match out[..n].iter().find_map(|&x| rx.push(x)) {
        Some((_, ToHost::Telemetry(t))) => check(
            t.watchdog_fired && t.mode == Mode::Limp && t.eased_out == Some(Reason::HostSilent),
            "telemetry says why",
        ),
        _ => Err("no telemetry"),
    }
}

fn silent_servo() -> Result<(), &'static str> {
    let (mut b, mut h, mut s) = running()?;
    for k in 0..50u32 {
        h.setpoint(&mut b, [5.0, 5.0, 5.0], 1010 + 10 * k);
        s.cycle(&mut b, 1010 + 10 * k);
        if k == 20 {
            s.answer[1] = false; // yaw goes
        }
    }
    match b.state() {
        State::EasingOut(Reason::ServoSilent { joint: 1 })
        | State::Limp(Reason::ServoSilent { joint: 1 }) => Ok(()),
        _ => Err("the yaw servo's silence is not the fault"),
    }
}

fn replies_by_length() -> Result<(), &'static str> {
    let ids = [2u8, 1, 3];
    let mut r = Replies::default();
    let mut parser = Parser::new();
    let mut asked = 0;
    for what in [Read::Present, Read::Health, Read::HardwareError] {
        for &x in read(ids, what).bytes() {
            if let Ok(Some(f)) = parser.feed(x) {
                asked += usize::from(f.instruction == ins::SYNC_READ);
            }
        }
    }
    check(asked == 3, "three Sync Reads")?;
    let mut data = [0u8; 21];
    data[..2].copy_from_slice(&(-9i16).to_le_bytes());
    data[6..10].copy_from_slice(&3000i32.to_le_bytes());
    data[20] = 55;
    let mut out = [0u8; 64];
    let mut scratch = [0u8; 32];
    let n = encode_status(&mut out, 3, 0, &data, &mut scratch).map_err(|_| "status")?;
    let got = out[..n].iter().find_map(|&x| r.push(ids, x));
    match got {
        Some(Reply::Present {
            joint: 2,
            ticks: Ticks(3000),
            health: Some(h),
            ..
        }) => check(h.current_raw == -9 && h.temperature_c == 55, "health read"),
        _ => Err("the health block is not read as sent"),
    }
}
