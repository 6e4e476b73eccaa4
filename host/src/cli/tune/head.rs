//! The head's side of `nod tune`: one thread owns the bus and runs the command line's control
//! loop ([`nod::bus::control::run_with`]: the Bus Watchdog armed, health read, faults eased
//! out) with targets from the page. Writing settings into the servos ends a run (the head
//! eases to neutral), writes them with torque off as `nod config apply` does, and starts the
//! next run from where the head is: no jump.

use super::super::config;
use super::super::connect::Connection;
use anyhow::{Result, anyhow};
use nod::bus::control::{Plan, WallClock};
use nod::motion::Trajectory;
use nod::robot::{Robot, Torque};
use nod::tune::live::{LiveTargets, Remote, Watch, link};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;

/// What the head is doing, for the page.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Mode {
    /// Following the page.
    Running,
    /// Easing to neutral and writing settings into the servos.
    Applying,
    /// Stopped on a fault (the message names the servo); restart nod tune.
    Fault(String),
}

enum Control {
    Apply(Box<Robot>, Sender<Result<(), String>>),
    Quit,
}

/// The running head.
pub struct Head {
    remote: Mutex<Remote>,
    watch: Watch,
    stop: Arc<AtomicBool>,
    control: Mutex<Sender<Control>>,
    mode: Arc<Mutex<Mode>>,
    thread: Mutex<Option<JoinHandle<Result<()>>>>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Starts driving the head on `c` as `robot` says, holding its neutral pose.
pub fn start(c: Connection, robot: Robot) -> Result<Head> {
    let dt = 1.0 / f64::from(robot.shaper.control_rate_hz);
    let (remote, targets) = link(dt, robot.shaper.neutral.map(|d| d.0));
    let stop = Arc::new(AtomicBool::new(false));
    let mode = Arc::new(Mutex::new(Mode::Running));
    let (control, requests) = channel();
    let thread = {
        let (stop, mode) = (Arc::clone(&stop), Arc::clone(&mode));
        std::thread::Builder::new()
            .name("nod-tune-head".into())
            .spawn(move || work(c, robot, targets, &stop, &requests, &mode))?
    };
    Ok(Head {
        watch: remote.watch(),
        remote: Mutex::new(remote),
        stop,
        control: Mutex::new(control),
        mode,
        thread: Mutex::new(Some(thread)),
    })
}

impl Head {
    /// The page's side of the control loop.
    pub fn remote(&self) -> MutexGuard<'_, Remote> {
        lock(&self.remote)
    }

    /// A reader of the present pose, for the view.
    #[cfg_attr(not(feature = "sim"), allow(dead_code))]
    pub fn present_source(&self) -> Watch {
        self.watch.clone()
    }

    /// What the head is doing.
    pub fn mode(&self) -> Mode {
        lock(&self.mode).clone()
    }

    /// Eases the head to neutral, writes `robot`'s settings into the servos and follows the
    /// page again with them. Blocks until done (a few seconds: the ease takes `ease_s`).
    pub fn apply(&self, robot: Robot) -> Result<(), String> {
        let (reply, answer) = channel();
        lock(&self.control)
            .send(Control::Apply(Box::new(robot), reply))
            .map_err(|_| "the head has stopped".to_string())?;
        self.stop.store(true, Ordering::Relaxed);
        answer
            .recv()
            .map_err(|_| "the head stopped while applying".to_string())?
    }

    /// Eases the head to neutral, sets its torque as robot.toml's `at_end` says and waits for
    /// the thread.
    pub fn finish(&self) -> Result<()> {
        let _ = lock(&self.control).send(Control::Quit);
        self.stop.store(true, Ordering::Relaxed);
        match lock(&self.thread).take() {
            Some(t) => t
                .join()
                .map_err(|_| anyhow!("the head's thread panicked"))?,
            None => Ok(()),
        }
    }
}

fn set(mode: &Mutex<Mode>, m: Mode) {
    *lock(mode) = m;
}

fn work(
    mut c: Connection,
    mut robot: Robot,
    mut targets: LiveTargets,
    stop: &AtomicBool,
    requests: &Receiver<Control>,
    mode: &Mutex<Mode>,
) -> Result<()> {
    let empty = Trajectory::default();
    loop {
        // Between runs the head holds neutral: the settings of the next run bound its moves.
        let plan = Plan {
            shaper: nod::tune::live_config(&robot),
            at_end: Torque::Hold,
            ..Plan::for_robot(&robot, &empty)
        };
        let run = nod::bus::control::run_with(
            &mut c.servos,
            &plan,
            &mut targets,
            &mut WallClock::start(),
            stop,
        );
        if let Err(e) = run {
            let joint = e.joint.map_or(String::new(), |j| {
                format!(" ({} joint)", nod_core::Axis::ALL[j].name())
            });
            let why = format!("{}{joint}", e.error);
            eprintln!("nod tune: the head stopped: {why}");
            set(mode, Mode::Fault(why.clone()));
            while let Ok(Control::Apply(_, reply)) = requests.recv() {
                let _ = reply.send(Err(format!("the head stopped on a fault: {why}")));
            }
            return Err(anyhow!("the head stopped: {why}"));
        }
        stop.store(false, Ordering::Relaxed);
        match requests.recv() {
            Ok(Control::Apply(new, reply)) => {
                set(mode, Mode::Applying);
                let written = c
                    .servos
                    .retune(new.shaper.joints)
                    .map_err(anyhow::Error::from)
                    .and_then(|()| config::apply(&mut c.servos, &new))
                    .and_then(|()| Ok(c.servos.check_ready()?));
                let answer = match written {
                    Ok(_) => {
                        robot = *new;
                        Ok(())
                    }
                    Err(e) => {
                        // Some registers may hold the new values: the old ones back, or stop.
                        let why = format!("{e:#}");
                        let restored = c
                            .servos
                            .retune(robot.shaper.joints)
                            .map_err(anyhow::Error::from)
                            .and_then(|()| config::apply(&mut c.servos, &robot));
                        if let Err(back) = restored {
                            let fault = format!("{why}; and restoring the old settings: {back:#}");
                            set(mode, Mode::Fault(fault.clone()));
                            let _ = reply.send(Err(fault.clone()));
                            return Err(anyhow!(fault));
                        }
                        Err(why)
                    }
                };
                let neutral = robot.shaper.neutral.map(|d| d.0);
                targets.set_neutral(neutral);
                targets.hold(neutral);
                set(mode, Mode::Running);
                let _ = reply.send(answer);
            }
            Ok(Control::Quit) | Err(_) => break,
        }
    }
    if robot.bus.at_end == Torque::TorqueOff {
        c.servos
            .set_torque(&robot.shaper.joints.map(|j| j.id), false)?;
    }
    Ok(())
}
