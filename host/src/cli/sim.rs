//! `nod sim [--robot robot.toml] [--lockstep-ms P] [--wire-timing] [--fault SPEC]…
//! [--telemetry OUT.csv] [--duration S] [--bridge [--firmware ELF]]`: serves the simulated
//! head's bus on a pty and prints its path, for any Dynamixel client (nod itself, ROBOTIS's
//! SDK) to open as a U2D2. With `--bridge`, the safety bridge's firmware runs in QEMU on that
//! bus, and the path printed is the bridge's link: nod → link → firmware → bus → MuJoCo.

use anyhow::{Context, Result};
use nod::robot::Robot;
use nod_sim::faults::Faults;
use nod_sim::server::{Clock, Options, Server};
use nod_sim::world::World;
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Arguments of `nod sim`.
#[derive(clap::Args)]
pub struct Args {
    /// Robot configuration: servo IDs, models, mounting, baud rate, Return Delay Time
    /// (default: ./robot.toml when there is one, else the built-in default; a named file must
    /// exist).
    #[arg(long, value_name = "robot.toml")]
    robot: Option<PathBuf>,
    /// Lockstep clock: physics advances this many milliseconds after each packet that writes
    /// a Goal Position, and stands still otherwise (default: real time).
    #[arg(long, value_name = "MS")]
    lockstep_ms: Option<f64>,
    /// Emulate wire time at the configured baud rate and Return Delay Time.
    #[arg(long)]
    wire_timing: bool,
    /// Inject faults: drop=P, late=P:MS, crc=P, garbage=P, vanish=ID@T, overload=ID@T,
    /// overheat=ID@T, port-gone@T, seed=N (comma-separated or repeated).
    #[arg(long, value_name = "SPEC")]
    fault: Vec<String>,
    /// Write commanded vs simulated joint angles here (CSV, every 10 ms of simulated time).
    #[arg(long, value_name = "CSV")]
    telemetry: Option<PathBuf>,
    /// Log each goal packet's arrival here (CSV: CLOCK_MONOTONIC seconds and each joint's
    /// Goal Position), for measuring sync from outside nod.
    #[arg(long, value_name = "CSV")]
    goal_log: Option<PathBuf>,
    /// Stop after this many seconds of wall time (default: until Ctrl-C).
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Put the safety bridge's firmware (in QEMU) between the printed port and the simulated
    /// bus: drive it with robot.toml's `bus.link = "bridge"` and that port.
    #[arg(long, conflicts_with = "lockstep_ms")]
    bridge: bool,
    /// The bridge firmware's ELF (default: what `make firmware` builds).
    #[arg(long, value_name = "ELF", requires = "bridge")]
    firmware: Option<PathBuf>,
}

/// Telemetry collected in memory from an in-process simulator.
#[derive(Clone, Default)]
pub struct Sink(Arc<std::sync::Mutex<Vec<u8>>>);

impl Sink {
    /// Everything written so far.
    pub fn take(&self) -> Vec<u8> {
        std::mem::take(
            &mut *self
                .0
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner),
        )
    }
}

impl Write for Sink {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .extend_from_slice(b);
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// The simulated robot of `robot` ([`nod::simulated::world_for`]).
pub fn world_for(robot: &Robot) -> Result<World> {
    nod::simulated::world_for(robot).context("loading the simulated head")
}

/// Runs the command.
pub fn run(args: &Args) -> Result<()> {
    let robot = Robot::find(args.robot.as_deref())?;
    let mut faults = Faults::none();
    for spec in &args.fault {
        faults.add_spec(spec)?;
    }
    let create = |p: &Option<PathBuf>| -> Result<Option<Box<dyn Write + Send>>> {
        Ok(match p {
            Some(p) => Some(Box::new(std::io::BufWriter::new(
                std::fs::File::create(p).with_context(|| format!("creating {}", p.display()))?,
            ))),
            None => None,
        })
    };
    let telemetry = create(&args.telemetry)?;
    let goal_log = create(&args.goal_log)?;
    let clock = match args.lockstep_ms {
        Some(ms) if ms > 0.0 && ms.is_finite() => Clock::Lockstep {
            period_s: ms / 1000.0,
        },
        Some(ms) => {
            anyhow::bail!("--lockstep-ms must be a positive number of milliseconds, not {ms}")
        }
        None => Clock::RealTime,
    };
    let options = Options {
        on_start: realtime_bus(&clock),
        clock,
        wire_timing: args.wire_timing,
        faults,
        telemetry,
        goal_log,
    };
    let server = Server::start(world_for(&robot)?, options)?;
    let joints = robot.shaper.joints;
    let mut bridge = match args.bridge {
        true => {
            let elf = args
                .firmware
                .clone()
                .unwrap_or_else(super::qemu::default_firmware);
            let fw = super::qemu::Firmware::start(&elf, server.path())?;
            Some((fw, elf))
        }
        false => None,
    };
    // Before the path is printed: whoever reads it may stop the simulator at once, and a
    // process started in the background by a script inherits SIGINT ignored until a handler is
    // installed.
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))
        .context("installing the Ctrl-C handler")?;
    match &bridge {
        Some((fw, _)) => println!("{}", fw.link()),
        None => println!("{}", server.path().display()),
    }
    std::io::stdout().flush()?;
    if let Some((_, elf)) = &bridge {
        eprintln!(
            "nod sim: the port above is the link to the safety bridge ({}), which runs in QEMU \
             as the bus master of the simulated bus {} (robot.toml: bus.link = \"bridge\", \
             bus.port = that path)",
            elf.display(),
            server.path().display()
        );
    }
    std::io::stdout().flush()?;
    eprintln!(
        "nod sim: 3 simulated servos (pitch ID {} {}, yaw ID {} {}, roll ID {} {}) at {} bps on the {}; {}",
        joints[0].id,
        joints[0].model.name(),
        joints[1].id,
        joints[1].model.name(),
        joints[2].id,
        joints[2].model.name(),
        robot.bus.baud_rate,
        if bridge.is_some() {
            "simulated bus"
        } else {
            "pty above"
        },
        match args.duration {
            Some(s) => format!("stopping after {s} s"),
            None => "Ctrl-C to stop".into(),
        }
    );
    let start = Instant::now();
    while !stop.load(Ordering::Relaxed)
        && server.is_running()
        && bridge.as_mut().is_none_or(|(b, _)| b.is_running())
        && args
            .duration
            .is_none_or(|d| start.elapsed().as_secs_f64() < d)
    {
        std::thread::sleep(Duration::from_millis(20));
    }
    let bridge_died = bridge.as_mut().is_some_and(|(b, _)| !b.is_running());
    drop(bridge);
    let sim_s = server.world().time_s();
    let stats = server.stop()?;
    eprintln!(
        "nod sim: stopped after {:.2} s simulated; {} bytes in, {} replies ({} faulted), {} damaged packets ignored{}",
        sim_s,
        stats.bytes_in,
        stats.replies,
        stats.faulted,
        stats.rejected,
        if stats.port_gone {
            "; the port went away (fault)"
        } else {
            ""
        }
    );
    if bridge_died {
        anyhow::bail!("QEMU running the bridge firmware stopped");
    }
    Ok(())
}

/// What a simulated bus on `clock` runs first: on the wall clock, a request for real-time
/// scheduling (simulated servos that a busy computer slows would fail where real ones do not);
/// in lockstep, nothing (time waits for the loop).
pub fn realtime_bus(clock: &Clock) -> Option<fn()> {
    fn promote() {
        nod::sched::promote("the simulated servo bus", nod::sched::BUS);
    }
    matches!(clock, Clock::RealTime).then_some(promote as fn())
}
