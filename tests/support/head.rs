//! The simulated head for the control-loop tests: a lockstep head with faults, the client on
//! its pty, the wild trajectory that overshoots every limit, and the checks every run must pass.

use nod::bus::control::{Plan, RunError, StepClock, Summary, WallClock, run};
use nod::bus::servos::Servos;
use nod::motion::Trajectory;
use nod::robot::{Robot, Torque};
use nod_sim::faults::Faults;
use nod_sim::server::{Clock, Options, Server};
use nod_sim::world::World;
use std::sync::atomic::AtomicBool;

pub fn robot() -> Robot {
    let path = std::env::var_os("NOD_ROBOT").map(std::path::PathBuf::from);
    Robot::load(path.as_deref()).expect("robot.toml")
}

/// 3 s of speech-driven targets that overshoot every limit (±80° yaw, ±40° pitch, ±30° roll).
pub fn wild_trajectory() -> Trajectory {
    let n = 300;
    let time_s: Vec<f64> = (0..n).map(|k| k as f64 * 0.01).collect();
    let angles = time_s
        .iter()
        .map(|t| {
            let w = std::f64::consts::TAU * 0.7 * t;
            [
                40.0 * w.sin(),
                80.0 * (0.8 * w).sin(),
                30.0 * (1.3 * w).cos(),
            ]
            .map(|a| a as f32)
        })
        .collect();
    Trajectory {
        time_s,
        angles,
        speech: vec![true; n],
    }
}

pub fn plan<'a>(robot: &Robot, trajectory: &'a Trajectory, on_fault: Torque) -> Plan<'a> {
    Plan {
        trajectory,
        shaper: robot.shaper,
        at_end: robot.bus.at_end,
        on_fault,
        health_every: 10,
        lead_s: 0.0,
        ..Plan::for_robot(robot, trajectory)
    }
}

/// The simulated head, optionally posed and with faults, in lockstep.
pub fn sim(robot: &Robot, pose_deg: [f64; 3], faults: &str) -> Server {
    let mut world = World::new(robot.shaper.joints).expect("head");
    world.place_deg(pose_deg);
    let mut f = Faults::none();
    f.add_spec(faults).expect("fault spec");
    let options = Options {
        clock: Clock::Lockstep {
            period_s: 1.0 / f64::from(robot.shaper.control_rate_hz),
        },
        faults: f,
        ..Options::default()
    };
    Server::start(world, options).expect("simulator")
}

/// The dynamixel2 client on the simulator's pty.
pub fn open(robot: &Robot, server: &Server) -> Servos {
    let port = server.path().display().to_string();
    Servos::for_robot(&port, robot).expect("open")
}

/// Checks that hold for every run, faulty or not: inside the limits, within the velocity limit
/// from one setpoint to the next, starting at the present pose.
pub fn assert_safe(robot: &Robot, s: &Summary) {
    let dt = 1.0 / f64::from(robot.shaper.control_rate_hz);
    let joints = robot.shaper.joints;
    let mut prev = s.start_present_deg;
    for (k, sp) in s.setpoints_deg.iter().enumerate() {
        for i in 0..3 {
            let j = joints[i];
            assert!(
                sp[i] >= f64::from(j.min.0) - 1e-3 && sp[i] <= f64::from(j.max.0) + 1e-3,
                "setpoint {k} axis {i}: {} outside {:?}..{:?}",
                sp[i],
                j.min,
                j.max
            );
            let step = (sp[i] - prev[i]).abs();
            let allowed = f64::from(j.max_velocity.0) * dt + 0.1;
            assert!(
                step <= allowed,
                "jump at setpoint {k} axis {i}: {step}° > {allowed}°"
            );
        }
        prev = *sp;
    }
}

pub fn assert_ends_at_neutral(robot: &Robot, s: &Summary, axes: &[usize]) {
    let last = s.setpoints_deg.last().expect("setpoints");
    for &i in axes {
        let n = f64::from(robot.shaper.neutral[i].0);
        assert!(
            (last[i] - n).abs() < 0.1,
            "axis {i} ends at {} not neutral {n}",
            last[i]
        );
    }
}

/// How to run the hardware twins of the tests (they are `#[ignore]`d without a robot).
pub const ON_HARDWARE: &str = "needs a robot: NOD_PORT=/dev/ttyUSB0 [NOD_ROBOT=robot.toml] \
     cargo test --release --features sim --test speak --test speak_stall -- --ignored";

/// Where a test body runs: the simulated head, or the robot on `NOD_PORT` (configured by
/// `NOD_ROBOT`, default the built-in robot.toml).
pub enum Rig {
    /// The simulated head, served in-process.
    Sim(Server),
    /// A real robot's serial port.
    Robot(String),
}

impl Rig {
    /// The simulated head at rest, in lockstep.
    pub fn lockstep(robot: &Robot) -> Self {
        Self::Sim(sim(robot, [0.0; 3], ""))
    }

    /// The robot on `NOD_PORT`; a hardware twin run without it fails saying how to run it.
    pub fn hardware() -> Self {
        let port = std::env::var("NOD_PORT").unwrap_or_else(|_| panic!("{ON_HARDWARE}"));
        Self::Robot(port)
    }

    /// The serial port to open.
    pub fn port(&self) -> String {
        match self {
            Self::Sim(server) => server.path().display().to_string(),
            Self::Robot(port) => port.clone(),
        }
    }

    /// Whether time is simulated (lockstep).
    pub fn is_lockstep(&self) -> bool {
        matches!(self, Self::Sim(s) if s.is_lockstep())
    }

    /// The `nod` arguments that drive this rig from the command line (`--sim`, or the robot's
    /// port and its robot.toml).
    pub fn cli(&self) -> Vec<String> {
        match self {
            Self::Sim(_) => vec!["--sim".into()],
            Self::Robot(port) => {
                let mut a = vec!["--port".to_string(), port.clone()];
                if let Ok(r) = std::env::var("NOD_ROBOT") {
                    a.extend(["--robot".to_string(), r]);
                }
                a
            }
        }
    }

    /// Which joints' Bus Watchdog has fired: the simulated servos' state, or read over the
    /// bus from the real ones.
    pub fn watchdogs_fired(&self, robot: &Robot) -> Vec<bool> {
        match self {
            Self::Sim(server) => {
                let world = server.world();
                robot
                    .shaper
                    .joints
                    .iter()
                    .map(|j| world.bus().servo(j.id).expect("servo").watchdog_tripped())
                    .collect()
            }
            Self::Robot(port) => {
                let mut servos = Servos::for_robot(port, robot).expect("open");
                robot
                    .shaper
                    .joints
                    .iter()
                    .map(|j| servos.read_value(j.id, 98, 1).expect("Bus Watchdog") == 0xFF)
                    .collect()
            }
        }
    }
}

/// Runs the wild trajectory on `port`, in lockstep (simulated) or on the wall clock (real).
pub fn drive(
    robot: &Robot,
    port: &str,
    lockstep: bool,
    on_fault: Torque,
) -> Result<Summary, RunError> {
    let traj = wild_trajectory();
    let mut servos = Servos::for_robot(port, robot).expect("open");
    servos.check_models().expect("the configured models answer");
    let stop = AtomicBool::new(false);
    let p = plan(robot, &traj, on_fault);
    if lockstep {
        run(&mut servos, &p, &mut StepClock::default(), &stop)
    } else {
        run(&mut servos, &p, &mut WallClock::start(), &stop)
    }
}

/// One fault scenario: the run's result, the summary, and the simulator at the end.
pub fn with_fault(spec: &str) -> (Result<Summary, RunError>, Server) {
    let robot = robot();
    let server = sim(&robot, [0.0; 3], spec);
    let r = drive(
        &robot,
        &server.path().display().to_string(),
        true,
        Torque::Hold,
    );
    (r, server)
}
