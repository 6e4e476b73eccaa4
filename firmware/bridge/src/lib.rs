//! The safety bridge next to the servos (issue 16): a microcontroller between `nod` and the
//! Dynamixel bus that keeps the head safe whatever the host does. This crate is its
//! board-independent logic: no I/O, no clock, no allocation. [`Bridge`] takes the bytes the UARTs
//! received ([`Bridge::host_byte`], [`Bridge::servo_byte`]), runs the control cycle
//! ([`Bridge::cycle`], which hands it the servo packets to send) and says what to send the host
//! ([`Bridge::host_frame`]), always on a millisecond clock it is given; [`board::Runner`] is the
//! loop around it over `embedded-io` UARTs and an `embedded-hal` direction pin, so a board is
//! only its ports and its clock, and every behaviour runs in host tests.
//!
//! What it enforces, on its own clock: the same shaper as the host (angle, velocity and
//! acceleration limits whatever the host sends), goals := present before torque on (no jump),
//! the servos' own Bus Watchdog armed at every start, and a host watchdog: a host silent for
//! longer than `host_watchdog_ms` while the head moves makes it ease to neutral, then hold or
//! go limp, and telemetry says why until the host starts it again. A servo that refuses,
//! raises its alert bit or stops answering is a fault the same way.
//!
//! Cycles are paced by the host's setpoints while they come (a setpoint goes out on the servo
//! bus as soon as it arrives, at most one cycle per half period, so the shaper's steps stay
//! about a period apart), and by the bridge's own clock otherwise: a late host costs at most
//! half a period before the bridge steps on its own.
#![no_std]

#[cfg(test)]
extern crate std;

pub mod board;
#[cfg(any(test, feature = "selftest"))]
pub mod selftest;
pub mod servos;
#[cfg(test)]
mod tests;

use nod_core::link::{
    self, Config, MAX_FRAME, Mode, Reason, Receiver, Telemetry, ToBridge, ToHost,
};
use nod_core::shaper::{Phase, Shaper};
use nod_core::units::{Degrees, Ticks};
use servos::{Packet, Read, Replies, Reply};

// How long a read's replies may take ([`Config::reply_timeout_ms`]) and how many reads in a
// row a servo may miss ([`Config::silent_reads`]) come from robot.toml: the bus is half
// duplex, so a cycle waits up to the timeout for replies still owed (a real bus at 1 Mbps
// answers three reads in well under 1 ms; QEMU passes bytes one at a time, far slower), and a
// read missed now and then (a reply cut by noise) is no fault.

/// The slow-rate read (current and temperature) comes every this many cycles.
const HEALTH_EVERY: u32 = 10;

/// Why the head eased out.
pub type Why = Reason;

/// Where the bridge is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    /// No [`Config`] yet: nothing moves.
    Unconfigured,
    /// Configured, torque off, waiting for Start.
    Ready,
    /// Following the host's setpoints.
    Running,
    /// Easing to neutral.
    EasingOut(Why),
    /// Holding neutral (torque on).
    Holding(Why),
    /// Torque off.
    Limp(Why),
}

/// The bridge's logic.
#[derive(Debug, Clone)]
pub struct Bridge {
    rx: Receiver<ToBridge>,
    config: Option<Config>,
    shaper: Option<Shaper>,
    state: State,
    target: [Degrees; 3],
    last_host_ms: Option<u32>,
    run_start_ms: u32,
    speech: bool,
    setpoint_pending: bool,
    last_setpoint_ms: Option<u32>,
    last_cycle_ms: Option<u32>,
    cycles: u32,
    goal: [f32; 3],
    present: [Option<Ticks>; 3],
    unanswered: [u8; 3],
    healthy: [bool; 3],
    owed: [bool; 3],
    missed: [u32; 3],
    read_at_ms: u32,
    temperature_c: [u8; 3],
    current_raw: [i16; 3],
    hardware_error: [u8; 3],
    read_hardware_error: bool,
    reads: u32,
    replies: Replies,
    pending: heapless::Vec<Packet, 4>,
    hello_due: bool,
    status_due: bool,
    tx_seq: u16,
    next_telemetry_ms: u32,
}

impl Default for Bridge {
    fn default() -> Self {
        Self::new()
    }
}

impl Bridge {
    /// A bridge that has heard nothing yet.
    pub fn new() -> Self {
        Self {
            rx: Receiver::new(),
            config: None,
            shaper: None,
            state: State::Unconfigured,
            target: [Degrees(0.0); 3],
            last_host_ms: None,
            run_start_ms: 0,
            speech: false,
            setpoint_pending: false,
            last_setpoint_ms: None,
            last_cycle_ms: None,
            cycles: 0,
            goal: [f32::NAN; 3],
            present: [None; 3],
            unanswered: [0; 3],
            healthy: [true; 3],
            owed: [false; 3],
            missed: [0; 3],
            read_at_ms: 0,
            temperature_c: [0; 3],
            current_raw: [0; 3],
            hardware_error: [0; 3],
            read_hardware_error: false,
            reads: 0,
            replies: Replies::default(),
            pending: heapless::Vec::new(),
            hello_due: false,
            status_due: false,
            tx_seq: 0,
            next_telemetry_ms: 0,
        }
    }

    /// Where it is.
    pub fn state(&self) -> State {
        self.state
    }

    /// Milliseconds between control cycles: the configured control rate's period (10 ms
    /// until configured).
    pub fn period_ms(&self) -> u32 {
        self.config
            .map_or(10, |c| (1000.0 / c.shaper.control_rate_hz) as u32)
            .max(1)
    }

    /// Whether the control cycle is due at `now_ms`: at once for a setpoint that arrived
    /// while the host paces the cycles (half a period after the last cycle at the earliest),
    /// else a period after the last one (half a period more while the host paces, so a host a
    /// little late still sets the beat).
    /// Never while the servos are still answering the last read (half duplex), for up to
    /// [`Config::reply_timeout_ms`].
    pub fn due(&self, now_ms: u32) -> bool {
        let Some(last) = self.last_cycle_ms else {
            return true;
        };
        let timeout = self.config.map_or(8, |c| u32::from(c.reply_timeout_ms));
        if self.owed.iter().any(|&o| o) && now_ms.wrapping_sub(self.read_at_ms) < timeout {
            return false;
        }
        let since = now_ms.wrapping_sub(last);
        let p = self.period_ms();
        let paced = self.state == State::Running
            && self
                .last_setpoint_ms
                .is_some_and(|at| now_ms.wrapping_sub(at) <= 2 * p);
        if paced {
            (self.setpoint_pending && 2 * since >= p) || 2 * since >= 3 * p
        } else {
            since >= p
        }
    }

    fn ids(&self) -> Option<[u8; 3]> {
        Some(self.config?.shaper.joints.map(|j| j.id))
    }

    fn secs(&self, now_ms: u32) -> f32 {
        now_ms.wrapping_sub(self.run_start_ms) as f32 / 1000.0
    }

    /// One byte from the host, received at `now_ms`.
    pub fn host_byte(&mut self, b: u8, now_ms: u32) {
        let Some((_, msg)) = self.rx.push(b) else {
            return;
        };
        self.last_host_ms = Some(now_ms);
        match msg {
            ToBridge::Hello { .. } => self.hello_due = true,
            ToBridge::Status => self.status_due = true,
            ToBridge::Config(c) => self.configure(c),
            ToBridge::Setpoint { deg, speech, .. } => {
                self.target = deg.map(Degrees);
                self.speech = speech;
                self.setpoint_pending = true;
                self.last_setpoint_ms = Some(now_ms);
            }
            ToBridge::Start => self.start(now_ms),
            ToBridge::Stop => self.ease_out(now_ms, Why::Asked),
            ToBridge::TorqueOff => {
                if let Some(ids) = self.ids() {
                    if self.pending.is_full() {
                        self.pending.clear();
                    }
                    // Room was made above. Every servo: the host asked.
                    let _ = self.pending.push(servos::torque(ids, false, [true; 3]));
                    self.state = State::Limp(Why::Asked);
                }
            }
        }
    }

    /// Takes a configuration while the head is not moving (a valid one only).
    fn configure(&mut self, c: Config) {
        let moving = matches!(self.state, State::Running | State::EasingOut(_));
        let reads_ok =
            (1..=50).contains(&c.reply_timeout_ms) && (2..=100).contains(&c.silent_reads);
        if moving || c.shaper.validate().is_err() || c.telemetry_hz == 0 || !reads_ok {
            return;
        }
        self.config = Some(c);
        self.shaper = Some(Shaper::new(c.shaper));
        if self.state == State::Unconfigured {
            self.state = State::Ready;
        }
    }

    /// Starts from where the head is: the Bus Watchdog cleared and armed, goals := present,
    /// then torque on. Refused until every joint's present position is known, and for a servo
    /// that has stopped answering (as long as a running head would take to call it a fault:
    /// one late reply on a busy bus is none).
    fn start(&mut self, now_ms: u32) {
        let (Some(c), Some(ids)) = (self.config, self.ids()) else {
            return;
        };
        let [Some(a), Some(b), Some(d)] = self.present else {
            return;
        };
        if let Some(joint) = self.unanswered.iter().position(|&n| n >= c.silent_reads) {
            // Refused, and why: the host hears it in the telemetry.
            let joint = joint as u8;
            self.state = State::Limp(Why::ServoSilent { joint });
            return;
        }
        let present = [a, b, d];
        self.run_start_ms = now_ms;
        let deg = core::array::from_fn(|k| c.shaper.joints[k].to_degrees(present[k]));
        self.target = deg;
        let mut shaper = Shaper::new(c.shaper);
        shaper.start(0.0, deg);
        self.shaper = Some(shaper);
        self.pending.clear();
        for p in [
            servos::bus_watchdog(ids, 0),
            servos::bus_watchdog(ids, c.bus_watchdog_ms),
            servos::goals(ids, present, [true; 3]),
            servos::torque(ids, true, [true; 3]),
        ] {
            // Four packets, four places.
            let _ = self.pending.push(p);
        }
        self.cycles = 0;
        self.healthy = [true; 3];
        self.state = State::Running;
    }

    /// Begins the ease to neutral, for the first reason only: a fault that repeats every cycle
    /// (a servo still silent) must not restart the ease, or it would never end.
    /// A servo's fault leaves that servo alone from then on (as the host's loop does): the
    /// healthy joints ease out, and only they are turned off after.
    fn ease_out(&mut self, now_ms: u32, why: Why) {
        if self.state != State::Running {
            return;
        }
        if let Why::ServoRefused { joint, .. }
        | Why::ServoAlert { joint }
        | Why::ServoSilent { joint } = why
            && let Some(h) = self.healthy.get_mut(usize::from(joint))
        {
            *h = false;
        }
        let t = self.secs(now_ms);
        if let Some(s) = self.shaper.as_mut() {
            s.stop(t);
        }
        self.state = State::EasingOut(why);
    }

    /// One byte from the servo bus.
    pub fn servo_byte(&mut self, b: u8, now_ms: u32) {
        let Some(ids) = self.ids() else { return };
        match self.replies.push(ids, b) {
            Some(Reply::Present {
                joint,
                ticks,
                alert,
                health,
            }) => {
                self.present[joint] = Some(ticks);
                self.unanswered[joint] = 0;
                self.owed[joint] = false;
                if let Some(h) = health {
                    self.current_raw[joint] = h.current_raw;
                    self.temperature_c[joint] = h.temperature_c;
                }
                if alert {
                    self.read_hardware_error = true;
                    let joint = joint as u8;
                    self.ease_out(now_ms, Why::ServoAlert { joint });
                }
            }
            Some(Reply::HardwareError { joint, status }) => {
                self.unanswered[joint] = 0;
                self.owed[joint] = false;
                self.hardware_error[joint] = status;
            }
            Some(Reply::Refused { joint, code }) => {
                self.owed[joint] = false;
                let joint = joint as u8;
                self.ease_out(now_ms, Why::ServoRefused { joint, code })
            }
            None => {}
        }
    }

    /// The control cycle at `now_ms`: hands `send` the packets for the servo bus (the start
    /// or torque packets when due, the goals, and one Sync Read).
    pub fn cycle(&mut self, now_ms: u32, mut send: impl FnMut(&[u8])) {
        self.last_cycle_ms = Some(now_ms);
        self.setpoint_pending = false;
        let (Some(c), Some(ids)) = (self.config, self.ids()) else {
            return;
        };
        // The last read's replies that never came.
        for k in 0..3 {
            if core::mem::take(&mut self.owed[k]) {
                self.unanswered[k] = self.unanswered[k].saturating_add(1);
                self.missed[k] = self.missed[k].wrapping_add(1);
            }
        }
        let silent = self
            .last_host_ms
            .is_none_or(|at| now_ms.wrapping_sub(at) > c.host_watchdog_ms);
        if self.state == State::Running && silent {
            self.ease_out(now_ms, Why::HostSilent);
        }
        // The one silent longest: when a stall (noise on the bus, a busy bus master) also
        // holds up the others' replies, the servo that went first is still named.
        let (longest, &missed) = self
            .unanswered
            .iter()
            .enumerate()
            .rev()
            .max_by_key(|(_, n)| **n)
            .unwrap_or((0, &0));
        if missed >= c.silent_reads {
            let joint = longest as u8;
            self.ease_out(now_ms, Why::ServoSilent { joint });
        }
        for p in &self.pending {
            send(p.bytes());
        }
        self.pending.clear();
        let t = self.secs(now_ms);
        if let (State::Running | State::EasingOut(_), Some(shaper)) = (self.state, &mut self.shaper)
        {
            let o = shaper.step(t, self.target, self.speech);
            self.goal = o.setpoint.map(|d| d.0);
            self.cycles = self.cycles.wrapping_add(1);
            let ticks = core::array::from_fn(|k| c.shaper.joints[k].to_ticks(o.setpoint[k]));
            if self.healthy.iter().any(|&h| h) {
                send(servos::goals(ids, ticks, self.healthy).bytes());
            }
            if let (State::EasingOut(why), Phase::Stopped) = (self.state, o.phase) {
                self.state = if c.torque_off_on_fault && why != Why::Asked {
                    send(servos::torque(ids, false, self.healthy).bytes());
                    State::Limp(why)
                } else {
                    State::Holding(why)
                };
            }
        }
        self.reads = self.reads.wrapping_add(1);
        let what = if core::mem::take(&mut self.read_hardware_error) {
            Read::HardwareError
        } else if self.reads.is_multiple_of(HEALTH_EVERY) {
            Read::Health
        } else {
            Read::Present
        };
        send(servos::read(ids, what).bytes());
        self.owed = [true; 3];
        self.read_at_ms = now_ms;
    }

    /// The next frame for the host at `now_ms`, if one is due: the answer to its Hello or
    /// status request, or telemetry at the configured rate.
    pub fn host_frame(&mut self, now_ms: u32, out: &mut [u8; MAX_FRAME]) -> Option<usize> {
        let msg = if core::mem::take(&mut self.hello_due) {
            ToHost::Hello {
                version: link::VERSION,
            }
        } else if core::mem::take(&mut self.status_due) {
            ToHost::Status(link::Status {
                version: link::VERSION,
                config: self.config,
                telemetry: self.telemetry(now_ms),
            })
        } else {
            let c = self.config?;
            if now_ms.wrapping_sub(self.next_telemetry_ms) > u32::MAX / 2 {
                return None; // not due yet
            }
            self.next_telemetry_ms = now_ms.wrapping_add(1000 / u32::from(c.telemetry_hz));
            ToHost::Telemetry(self.telemetry(now_ms))
        };
        self.tx_seq = self.tx_seq.wrapping_add(1);
        link::encode(self.tx_seq, &msg, out).ok()
    }

    fn telemetry(&self, now_ms: u32) -> Telemetry {
        let present_deg = core::array::from_fn(|k| match (self.present[k], self.config) {
            (Some(t), Some(c)) => c.shaper.joints[k].to_degrees(t).0,
            _ => f32::NAN,
        });
        let (mode, why) = match self.state {
            State::Unconfigured => (Mode::Unconfigured, None),
            State::Ready => (Mode::Ready, None),
            State::Running => (Mode::Running, None),
            State::EasingOut(w) => (Mode::EasingOut, Some(w)),
            State::Holding(w) => (Mode::Holding, Some(w)),
            State::Limp(w) => (Mode::Limp, Some(w)),
        };
        Telemetry {
            t_ms: now_ms,
            mode,
            goal_deg: self.goal,
            cycles: self.cycles,
            present_deg,
            temperature_c: self.temperature_c,
            current_raw: self.current_raw,
            hardware_error: self.hardware_error,
            watchdog_fired: why == Some(Why::HostSilent),
            bus_damaged: self.replies.damaged,
            missed_replies: self.missed,
            eased_out: why,
            dropped: self.rx.dropped,
        }
    }
}
