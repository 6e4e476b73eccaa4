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
//! and a host watchdog: a host silent for longer than `host_watchdog_ms` while the head moves
//! makes it ease to neutral, then hold or go limp, and telemetry says why until the host starts
//! it again. A servo that refuses or raises its alert bit is a fault the same way. (Not yet:
//! the slow-rate reads of temperature, current and Hardware Error Status, the servos' own Bus
//! Watchdog, and the board binaries; telemetry reports those fields as 0.)
#![no_std]

#[cfg(test)]
extern crate std;

pub mod board;
pub mod servos;
#[cfg(test)]
mod tests;

use nod_core::link::{self, Config, MAX_FRAME, Reason, Receiver, Telemetry, ToBridge, ToHost};
use nod_core::shaper::{Phase, Shaper};
use nod_core::units::{Degrees, Ticks};
use servos::{Packet, Replies, Reply};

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
    present: [Option<Ticks>; 3],
    replies: Replies,
    pending: Option<Packet>,
    hello_due: bool,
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
            present: [None; 3],
            replies: Replies::default(),
            pending: None,
            hello_due: false,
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
            ToBridge::Config(c) => self.configure(c),
            ToBridge::Setpoint { deg, .. } => self.target = deg.map(Degrees),
            ToBridge::Start => self.start(now_ms),
            ToBridge::Stop => self.ease_out(now_ms, Why::Asked),
            ToBridge::TorqueOff => {
                if let Some(ids) = self.ids() {
                    self.pending = Some(servos::torque(ids, false));
                    self.state = State::Limp(Why::Asked);
                }
            }
        }
    }

    /// Takes a configuration while the head is not moving (a valid one only).
    fn configure(&mut self, c: Config) {
        let moving = matches!(self.state, State::Running | State::EasingOut(_));
        if moving || c.shaper.validate().is_err() || c.telemetry_hz == 0 {
            return;
        }
        self.config = Some(c);
        self.shaper = Some(Shaper::new(c.shaper));
        if self.state == State::Unconfigured {
            self.state = State::Ready;
        }
    }

    /// Starts from where the head is: goals := present, then torque on. Refused until every
    /// joint's present position is known.
    fn start(&mut self, now_ms: u32) {
        let (Some(c), Some(ids)) = (self.config, self.ids()) else {
            return;
        };
        let [Some(a), Some(b), Some(d)] = self.present else {
            return;
        };
        let present = [a, b, d];
        self.run_start_ms = now_ms;
        let deg = core::array::from_fn(|k| c.shaper.joints[k].to_degrees(present[k]));
        self.target = deg;
        let mut shaper = Shaper::new(c.shaper);
        shaper.start(0.0, deg);
        self.shaper = Some(shaper);
        self.pending = Some(servos::goals(ids, present));
        self.state = State::Running;
    }

    fn ease_out(&mut self, now_ms: u32, why: Why) {
        if !matches!(self.state, State::Running | State::EasingOut(_)) {
            return;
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
            }) => {
                self.present[joint] = Some(ticks);
                if alert {
                    let joint = joint as u8;
                    self.ease_out(now_ms, Why::ServoAlert { joint });
                }
            }
            Some(Reply::Refused { joint, code }) => {
                let joint = joint as u8;
                self.ease_out(now_ms, Why::ServoRefused { joint, code })
            }
            None => {}
        }
    }

    /// The control cycle at `now_ms`: hands `send` the packets for the servo bus (at most a
    /// torque or start packet, the goals, and the Sync Read of present positions).
    pub fn cycle(&mut self, now_ms: u32, mut send: impl FnMut(&[u8])) {
        let (Some(c), Some(ids)) = (self.config, self.ids()) else {
            return;
        };
        let silent = self
            .last_host_ms
            .is_none_or(|at| now_ms.wrapping_sub(at) > c.host_watchdog_ms);
        if self.state == State::Running && silent {
            self.ease_out(now_ms, Why::HostSilent);
        }
        if let Some(p) = self.pending.take() {
            send(p.bytes());
            if self.state == State::Running {
                // Goals := present went first; now torque on.
                send(servos::torque(ids, true).bytes());
            }
        }
        let t = self.secs(now_ms);
        if let (State::Running | State::EasingOut(_), Some(shaper)) = (self.state, &mut self.shaper)
        {
            let o = shaper.step(t, self.target, true);
            let ticks = core::array::from_fn(|k| c.shaper.joints[k].to_ticks(o.setpoint[k]));
            send(servos::goals(ids, ticks).bytes());
            if let (State::EasingOut(why), Phase::Stopped) = (self.state, o.phase) {
                self.state = if c.torque_off_on_fault && why != Why::Asked {
                    send(servos::torque(ids, false).bytes());
                    State::Limp(why)
                } else {
                    State::Holding(why)
                };
            }
        }
        send(servos::read_present(ids).bytes());
    }

    /// The next frame for the host at `now_ms`, if one is due: the answer to its Hello, or
    /// telemetry at the configured rate.
    pub fn host_frame(&mut self, now_ms: u32, out: &mut [u8; MAX_FRAME]) -> Option<usize> {
        let msg = if core::mem::take(&mut self.hello_due) {
            ToHost::Hello {
                version: link::VERSION,
            }
        } else {
            let c = self.config?;
            if now_ms.wrapping_sub(self.next_telemetry_ms) > u32::MAX / 2 {
                return None; // not due yet
            }
            self.next_telemetry_ms = now_ms.wrapping_add(1000 / u32::from(c.telemetry_hz));
            ToHost::Telemetry(self.telemetry(now_ms, &c))
        };
        self.tx_seq = self.tx_seq.wrapping_add(1);
        link::encode(self.tx_seq, &msg, out).ok()
    }

    fn telemetry(&self, now_ms: u32, c: &Config) -> Telemetry {
        let present_deg = core::array::from_fn(|k| {
            self.present[k].map_or(f32::NAN, |t| c.shaper.joints[k].to_degrees(t).0)
        });
        let why = match self.state {
            State::EasingOut(w) | State::Holding(w) | State::Limp(w) => Some(w),
            _ => None,
        };
        Telemetry {
            t_ms: now_ms,
            present_deg,
            watchdog_fired: why == Some(Why::HostSilent),
            eased_out: why,
            dropped: self.rx.dropped,
            ..Telemetry::default()
        }
    }
}
