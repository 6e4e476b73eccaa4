//! Serving the simulated bus on a pseudo-terminal, as a U2D2 would: clients open the pty's
//! slave path at any baud rate and speak Protocol 2.0 to it.
//!
//! Two clocks. Real time: physics follows the wall clock. Lockstep: physics stands still
//! except for one control period after each packet that writes a Goal Position (and whatever
//! [`Server::advance`] asks for), so a run replayed with the same packets gives the same
//! telemetry, as fast as the host can send.

use crate::faults::{Fate, Faults, Wire};
use crate::table::addr;
use crate::world::{TELEMETRY_HEADER, World};
use serial2::SerialPort;
use std::io::Write;
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How simulated time advances.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Clock {
    /// Physics follows the wall clock.
    RealTime,
    /// Physics advances `period_s` after each packet that writes a Goal Position.
    Lockstep {
        /// Simulated seconds per goal-writing packet (the host's control period).
        period_s: f64,
    },
}

/// How the server behaves.
pub struct Options {
    /// The clock.
    pub clock: Clock,
    /// Emulate wire time: replies arrive after the request's and their own transfer time at
    /// the servos' Baud Rate, plus each servo's Return Delay Time.
    pub wire_timing: bool,
    /// Faults to inject.
    pub faults: Faults,
    /// Where to write telemetry CSV (commanded vs simulated angles), if anywhere.
    pub telemetry: Option<Box<dyn Write + Send>>,
    /// Where to log each goal packet as it comes off the wire, if anywhere: CSV of the
    /// system's monotonic clock (`CLOCK_MONOTONIC`, seconds; other processes, e.g. a JACK
    /// client recording the speech, can stamp their records on the same clock) and each
    /// joint's Goal Position after the packet, ticks.
    pub goal_log: Option<Box<dyn Write + Send>>,
    /// Run on the serving thread before it serves: nod asks for real-time scheduling there,
    /// so that the simulated servos answer in time on a busy computer, as real ones do.
    pub on_start: Option<fn()>,
}

/// The header of the goal log ([`Options::goal_log`]).
pub const GOAL_LOG_HEADER: &str = "monotonic_s,pitch_goal_ticks,yaw_goal_ticks,roll_goal_ticks";

/// The system's monotonic clock, seconds (the clock `Instant` reads, as an absolute value).
pub fn monotonic_s() -> f64 {
    let t = rustix::time::clock_gettime(rustix::time::ClockId::Monotonic);
    t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9
}

impl Default for Options {
    fn default() -> Self {
        Self {
            clock: Clock::RealTime,
            wire_timing: false,
            faults: Faults::none(),
            telemetry: None,
            goal_log: None,
            on_start: None,
        }
    }
}

/// Goal-packet arrival times kept (for sync): 87 minutes at 100 Hz, 8 MiB reserved (pages
/// are only touched as they fill), enough for an hour-long soak run.
pub const MAX_ARRIVALS: usize = 1 << 19;

/// A real-time serving thread this late (it polls every millisecond) was itself not running.
pub const SIM_STALL_S: f64 = 0.020;

/// Why serving stopped abnormally.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    /// The pseudo-terminal could not be made or failed.
    #[error("pseudo-terminal: {0}")]
    Pty(#[from] std::io::Error),
    /// The serving thread panicked.
    #[error("the simulator thread panicked")]
    Panicked,
}

/// What the server saw, for tests and the summary line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Stats {
    /// Bytes received from the host.
    pub bytes_in: u64,
    /// Reply packets produced by the servos.
    pub replies: u64,
    /// Replies a fault dropped, delayed, corrupted or prefixed with noise.
    pub faulted: u64,
    /// Damaged packets the servos ignored.
    pub rejected: u64,
    /// True if a `port-gone` fault closed the port.
    pub port_gone: bool,
}

/// A simulated bus served on a pty, on its own thread.
pub struct Server {
    path: PathBuf,
    world: Arc<Mutex<World>>,
    arrivals: Arc<Mutex<Vec<Instant>>>,
    stop: Arc<AtomicBool>,
    lockstep: bool,
    thread: Option<JoinHandle<Result<Stats, ServerError>>>,
}

/// Sleeps until `deadline`, spinning for the last stretch (thread sleeps overshoot by tens of
/// microseconds, which wire timing at 1 Mbps cannot afford).
fn sleep_until(deadline: Instant) {
    loop {
        let now = Instant::now();
        let Some(left) = deadline.checked_duration_since(now) else {
            return;
        };
        if left > Duration::from_micros(300) {
            std::thread::sleep(left - Duration::from_micros(200));
        } else {
            std::hint::spin_loop();
        }
    }
}

/// Bits per second for a Baud Rate register value.
fn baud(register: i64) -> f64 {
    match register {
        0 => 9_600.0,
        1 => 57_600.0,
        2 => 115_200.0,
        3 => 1_000_000.0,
        4 => 2_000_000.0,
        5 => 3_000_000.0,
        6 => 4_000_000.0,
        _ => 4_500_000.0,
    }
}

fn lock(world: &Mutex<World>) -> MutexGuard<'_, World> {
    world.lock().unwrap_or_else(PoisonError::into_inner)
}

impl Server {
    /// Serves `world` on a new pseudo-terminal.
    pub fn start(world: World, mut options: Options) -> Result<Self, ServerError> {
        let (master, slave) = SerialPort::pair()?;
        let path = std::fs::read_link(format!("/proc/self/fd/{}", slave.as_raw_fd()))?;
        if let Some(t) = options.telemetry.as_mut() {
            writeln!(t, "{TELEMETRY_HEADER}")?;
        }
        if let Some(g) = options.goal_log.as_mut() {
            writeln!(g, "{GOAL_LOG_HEADER}")?;
        }
        let world = Arc::new(Mutex::new(world));
        let stop = Arc::new(AtomicBool::new(false));
        let arrivals = Arc::new(Mutex::new(Vec::with_capacity(MAX_ARRIVALS)));
        let (w, s, a) = (Arc::clone(&world), Arc::clone(&stop), Arc::clone(&arrivals));
        let lockstep = matches!(options.clock, Clock::Lockstep { .. });
        let thread = std::thread::Builder::new()
            .name("nod-sim".into())
            .spawn(move || {
                if let Some(f) = options.on_start {
                    f();
                }
                serve(master, slave, &w, &s, &a, options)
            })?;
        Ok(Self {
            path,
            world,
            arrivals,
            stop,
            lockstep,
            thread: Some(thread),
        })
    }

    /// The pty path clients open (like `/dev/ttyUSB0` for a U2D2).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The simulated world (locked while the guard lives).
    pub fn world(&self) -> MutexGuard<'_, World> {
        lock(&self.world)
    }

    /// When each packet that wrote a Goal Position was taken off the wire, in order (for
    /// measuring audio-to-motion sync); the first [`MAX_ARRIVALS`] of them.
    pub fn goal_arrivals(&self) -> Vec<Instant> {
        self.arrivals
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }

    /// Whether it runs in lockstep (time passes per goal packet and by [`Server::advance`]).
    pub fn is_lockstep(&self) -> bool {
        self.lockstep
    }

    /// Advances simulated time (for a lockstep host that also waits between cycles).
    pub fn advance(&self, dt_s: f64) {
        self.world().advance(dt_s);
    }

    /// True while the serving thread runs.
    pub fn is_running(&self) -> bool {
        self.thread.as_ref().is_some_and(|t| !t.is_finished())
    }

    /// Stops serving; returns what the server saw.
    pub fn stop(mut self) -> Result<Stats, ServerError> {
        self.stop.store(true, Ordering::Relaxed);
        match self.thread.take() {
            Some(t) => t.join().map_err(|_| ServerError::Panicked)?,
            None => Ok(Stats::default()),
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn serve(
    mut master: SerialPort,
    slave: SerialPort,
    world: &Mutex<World>,
    stop: &AtomicBool,
    arrivals: &Mutex<Vec<Instant>>,
    mut options: Options,
) -> Result<Stats, ServerError> {
    let timeout = match options.clock {
        Clock::RealTime => Duration::from_millis(1),
        Clock::Lockstep { .. } => Duration::from_millis(20),
    };
    let mut wire = Wire::new(options.faults.clone());
    {
        let mut w = lock(world);
        w.schedule(&options.faults.events);
        if options.telemetry.is_none() {
            // Nobody takes the samples: do not keep them.
            w.set_telemetry_period(0.0);
        }
    }
    let mut stats = Stats::default();
    let (mut buf, mut out) = ([0u8; 4096], Vec::with_capacity(4096));
    let start = Instant::now();
    let t0 = lock(world).time_s();
    let mut bus_free = start;
    master.set_read_timeout(timeout)?;
    while !stop.load(Ordering::Relaxed) {
        let mut n = match master.read(&mut buf) {
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => 0,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => 0,
            Err(e) => return Err(e.into()),
        };
        let arrived = Instant::now();
        out.clear();
        let (ends, link) = {
            let mut w = lock(world);
            // The serving thread polls every millisecond; a lag past SIM_STALL_S means it was
            // not running (a loaded machine). Bytes that waited in the pty meanwhile came
            // while nobody listened, and a real servo is always listening: for the Bus
            // Watchdog the stall did not happen (its time stands still). A host that really
            // goes silent is still seen, by the polls that come back empty.
            if options.clock == Clock::RealTime {
                let lag = t0 + start.elapsed().as_secs_f64() - w.time_s();
                if lag > SIM_STALL_S {
                    // What waited while this thread was not running (it may have stalled
                    // right after a poll that found nothing).
                    if let Ok(more) = master.read(&mut buf[n..]) {
                        n += more;
                    }
                    if n > 0 {
                        w.bus_mut().pause_watchdogs(lag);
                    }
                }
                w.advance(lag);
            }
            w.bus_mut().reply_ends.clear();
            for byte in buf[..n].chunks(1) {
                let goals = w.bus().goal_packets;
                w.receive(byte, &mut out);
                if w.bus().goal_packets != goals {
                    // Bounded: a long session keeps its first ~11 minutes at 100 Hz.
                    let mut a = arrivals.lock().unwrap_or_else(PoisonError::into_inner);
                    if a.len() < a.capacity() {
                        a.push(Instant::now());
                    }
                    drop(a);
                    if let Some(g) = options.goal_log.as_mut() {
                        let t = monotonic_s();
                        let ticks = w.joints().map(|j| {
                            w.bus().servo(j.id).map_or(String::new(), |s| {
                                s.get(crate::table::addr::GOAL_POSITION).to_string()
                            })
                        });
                        writeln!(g, "{t:.6},{},{},{}", ticks[0], ticks[1], ticks[2])?;
                    }
                    // Lockstep time moves right after the goal packet, before what follows.
                    if let Clock::Lockstep { period_s } = options.clock {
                        w.advance(period_s);
                    }
                }
            }
            stats.rejected = w.bus().rejected;
            if let Some(t) = options.telemetry.as_mut() {
                for s in w.take_samples() {
                    writeln!(t, "{}", s.csv())?;
                }
            }
            if w.port_gone() {
                stats.port_gone = true;
                break;
            }
            let ends = std::mem::take(&mut w.bus_mut().reply_ends);
            // Baud Rate and each replier's Return Delay Time, for wire timing.
            let first = w.joints()[0].id;
            let bps = w
                .bus()
                .servo(first)
                .map_or(1e6, |s| baud(s.get(addr::BAUD_RATE)));
            let rdt: Vec<(u8, f64)> = ends
                .iter()
                .map(|&(id, _)| {
                    let d = w
                        .bus()
                        .servo(id)
                        .map_or(0, |s| s.get(addr::RETURN_DELAY_TIME));
                    (id, d as f64 * 2e-6)
                })
                .collect();
            (ends, (bps, rdt))
        };
        stats.bytes_in += n as u64;
        let byte_s = 10.0 / link.0;
        let mut due = bus_free.max(arrived) + Duration::from_secs_f64(n as f64 * byte_s);
        if !options.wire_timing && options.faults.is_empty() {
            // Nothing to delay or damage: one write for all replies.
            stats.replies += ends.len() as u64;
            master.write_all(&out)?;
            continue;
        }
        let mut from = 0;
        for (k, &(_, end)) in ends.iter().enumerate() {
            let packet = &out[from..end];
            from = end;
            stats.replies += 1;
            if options.wire_timing {
                due += Duration::from_secs_f64(link.1[k].1 + packet.len() as f64 * byte_s);
                sleep_until(due);
            }
            match wire.fate() {
                Fate::Deliver => master.write_all(packet)?,
                Fate::Drop => stats.faulted += 1,
                Fate::Late(s) => {
                    stats.faulted += 1;
                    std::thread::sleep(Duration::from_secs_f64(s));
                    master.write_all(packet)?;
                }
                Fate::Corrupt => {
                    stats.faulted += 1;
                    let mut bad = packet.to_vec();
                    if let Some(last) = bad.last_mut() {
                        *last ^= 0x5A;
                    }
                    master.write_all(&bad)?;
                }
                Fate::AfterGarbage(noise) => {
                    stats.faulted += 1;
                    master.write_all(&noise)?;
                    master.write_all(packet)?;
                }
            }
        }
        if options.wire_timing {
            bus_free = due;
        }
    }
    if let Some(t) = options.telemetry.as_mut() {
        for s in lock(world).take_samples() {
            writeln!(t, "{}", s.csv())?;
        }
        t.flush()?;
    }
    drop((master, slave));
    Ok(stats)
}
