//! The simulated robot: servos on their bus driving the MuJoCo head. Each physics step runs
//! every servo's firmware against its joint (present position from the simulated joint,
//! quantised to ticks) and applies the torque its position loop asks for.

use crate::bus::Bus;
use crate::faults::Event;
use crate::head::{Head, HeadError};
use crate::servo::{Servo, Shaft, TICKS_PER_RAD};
use crate::table::addr;
use nod_core::Axis;
use nod_core::joint::{Direction, Joint};
use nod_core::units::Ticks;

/// One telemetry sample: commanded (Goal Position) and simulated joint angles, head degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Simulated time, seconds.
    pub time_s: f64,
    /// Goal Position of each axis' servo, as a head angle (pitch, yaw, roll); `None` until a
    /// goal is commanded (a servo's factory Goal Position is no command). A vanished servo
    /// keeps the goal it last heard.
    pub goal_deg: [Option<f64>; 3],
    /// The simulated joint angles (pitch, yaw, roll).
    pub present_deg: [f64; 3],
}

/// The CSV header of [`Sample`] rows.
pub const TELEMETRY_HEADER: &str =
    "time_s,pitch_goal_deg,yaw_goal_deg,roll_goal_deg,pitch_deg,yaw_deg,roll_deg";

impl Sample {
    /// The sample as a CSV row (no newline).
    /// A goal not yet commanded is an empty field.
    pub fn csv(&self) -> String {
        let [gp, gy, gr] = self
            .goal_deg
            .map(|g| g.map_or(String::new(), |d| format!("{d:.3}")));
        let [p, y, r] = self.present_deg;
        format!("{:.3},{gp},{gy},{gr},{p:.3},{y:.3},{r:.3}", self.time_s)
    }
}

/// The simulated robot head.
#[derive(Debug)]
pub struct World {
    bus: Bus,
    head: Head,
    joints: [Joint; 3],
    events: Vec<(f64, Event)>,
    vanished: Vec<Servo>,
    pending_s: f64,
    telemetry_period_s: f64,
    next_sample_s: f64,
    samples: Vec<Sample>,
    port_gone: bool,
}

fn sign(j: &Joint) -> f64 {
    match j.direction {
        Direction::Normal => 1.0,
        Direction::Reversed => -1.0,
    }
}

impl World {
    /// A head whose servos are mounted as `joints` say (pitch, yaw, roll: IDs, models,
    /// direction and zero offset), resting at 0°, servos at factory settings with torque off.
    pub fn new(joints: [Joint; 3]) -> Result<Self, HeadError> {
        let head = Head::new()?;
        let servos = joints
            .iter()
            .map(|j| {
                let mut s = Servo::new(j.model, j.id);
                s.set(addr::PRESENT_POSITION, i64::from(j.zero_offset.0));
                s
            })
            .collect();
        let mut w = Self {
            bus: Bus::new(servos),
            head,
            joints,
            events: Vec::new(),
            vanished: Vec::new(),
            pending_s: 0.0,
            telemetry_period_s: 0.01,
            next_sample_s: 0.0,
            samples: Vec::new(),
            port_gone: false,
        };
        w.physics_step(0.0);
        Ok(w)
    }

    /// The servos' bus.
    pub fn bus(&self) -> &Bus {
        &self.bus
    }

    /// The servos' bus, mutably (to set servo registers from the simulation's side).
    pub fn bus_mut(&mut self) -> &mut Bus {
        &mut self.bus
    }

    /// The head's physics.
    pub fn head(&self) -> &Head {
        &self.head
    }

    /// The head's physics, mutably (for rendering).
    pub fn head_mut(&mut self) -> &mut Head {
        &mut self.head
    }

    /// The joints the servos are mounted as.
    pub fn joints(&self) -> &[Joint; 3] {
        &self.joints
    }

    /// Simulated time, seconds.
    pub fn time_s(&self) -> f64 {
        self.head.time_s()
    }

    /// Schedules servo faults at simulated times.
    pub fn schedule(&mut self, events: &[(f64, Event)]) {
        self.events.extend_from_slice(events);
        self.events.sort_by(|a, b| a.0.total_cmp(&b.0));
    }

    /// True once a scheduled `PortGone` has happened.
    pub fn port_gone(&self) -> bool {
        self.port_gone
    }

    /// Sets how often telemetry is sampled (seconds of simulated time; 0 = never).
    pub fn set_telemetry_period(&mut self, period_s: f64) {
        self.telemetry_period_s = period_s;
    }

    /// Takes the telemetry recorded so far.
    pub fn take_samples(&mut self) -> Vec<Sample> {
        std::mem::take(&mut self.samples)
    }

    /// The simulated joint angles, head degrees (pitch, yaw, roll).
    pub fn angles_deg(&self) -> [f64; 3] {
        Axis::ALL.map(|a| self.head.angle_rad(a).to_degrees())
    }

    /// Each axis' commanded Goal Position as a head angle (`None`: nothing commanded yet).
    pub fn goal_deg(&self) -> [Option<f64>; 3] {
        self.joints.map(|j| {
            let servo = self
                .bus
                .servo(j.id)
                .or_else(|| self.vanished.iter().find(|s| s.id() == j.id))?;
            let ticks = Ticks(servo.commanded_goal()?.round() as i32);
            Some(f64::from(j.to_degrees(ticks).0))
        })
    }

    /// Places the head at these angles (pitch, yaw, roll, head degrees), at rest.
    pub fn place_deg(&mut self, angles: [f64; 3]) {
        self.head.place(angles.map(f64::to_radians));
        self.physics_step(0.0);
    }

    /// Host bytes in; the servos' replies appended to `out`.
    pub fn receive(&mut self, bytes: &[u8], out: &mut Vec<u8>) {
        self.bus.receive(bytes, out);
    }

    /// Advances physics and servo firmware by `dt_s` seconds of simulated time (in whole
    /// physics steps; the remainder carries over to the next call).
    pub fn advance(&mut self, dt_s: f64) {
        let step = self.head.timestep_s();
        self.pending_s += dt_s;
        while self.pending_s >= step * 0.5 {
            self.pending_s -= step;
            self.run_events();
            self.physics_step(step);
        }
    }

    fn run_events(&mut self) {
        let now = self.time_s();
        while let Some(&(t, e)) = self.events.first() {
            if t > now {
                break;
            }
            self.events.remove(0);
            match e {
                Event::Vanish(id) => {
                    if let Some(s) = self.bus.remove(id) {
                        self.vanished.push(s);
                    }
                }
                Event::Overload(id) => self.hardware_error(id, 0x20, None),
                Event::Overheat(id) => self.hardware_error(id, 0x04, Some(85)),
                Event::PortGone => self.port_gone = true,
            }
        }
    }

    fn hardware_error(&mut self, id: u8, bits: u8, temperature: Option<i64>) {
        if let Some(s) = self.bus.servo_mut(id) {
            s.raise_hardware_error(bits);
            if let Some(t) = temperature {
                s.set(addr::PRESENT_TEMPERATURE, t);
            }
        }
    }

    /// Runs every servo's firmware once for `dt` and steps MuJoCo with the torques; `dt` = 0
    /// only refreshes the servos' present values.
    fn physics_step(&mut self, dt: f64) {
        let mut torque = [0.0; 3];
        for (i, j) in self.joints.iter().enumerate() {
            let axis = Axis::ALL[i];
            let k = sign(j) * TICKS_PER_RAD;
            let shaft = Shaft {
                position_ticks: f64::from(j.zero_offset.0) + k * self.head.angle_rad(axis),
                velocity_ticks_per_s: k * self.head.velocity_rad_s(axis),
            };
            // A vanished servo keeps running its firmware; it just cannot hear or answer.
            let servo = match self.bus.servo_mut(j.id) {
                Some(s) => Some(s),
                None => self.vanished.iter_mut().find(|s| s.id() == j.id),
            };
            if let Some(s) = servo {
                torque[i] = sign(j) * s.step(dt, Some(shaft));
            }
        }
        if dt > 0.0 {
            self.head.step(torque);
        }
        if self.telemetry_period_s > 0.0 && self.time_s() + 1e-9 >= self.next_sample_s {
            self.next_sample_s += self.telemetry_period_s;
            self.samples.push(Sample {
                time_s: self.time_s(),
                goal_deg: self.goal_deg(),
                present_deg: self.angles_deg(),
            });
        }
    }
}
