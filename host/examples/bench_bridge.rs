//! Bridge latency and watchdog reaction, measured from outside nod (scripts/bench_bridge runs
//! it; BENCHMARKS.md has the figures).
//!
//! `cargo run --release --features sim --example bench_bridge -- [N]`: starts `nod sim
//! --bridge --goal-log` (the release firmware in QEMU on the simulated bus) and, as the peer,
//! `nod sim --goal-log` (the simulated bus alone). On each, N setpoints go out at 100 Hz,
//! each one's send time taken on CLOCK_MONOTONIC; the simulator logs on the same clock when
//! each goal packet arrived on the servo bus. Latency = the first goal arrival after each
//! send − the send. Through the bridge the setpoint is a link frame that the firmware turns
//! into a Sync Write; directly it is nod's own Sync Write. The pty has no wire time (the
//! simulator runs without --wire-timing), so both figures are beyond the wire time.
//!
//! Then the host goes silent with the head held off neutral: the bridge's watchdog reaction
//! is the first goal that moves toward neutral, minus the last setpoint, minus the
//! configured watchdog time.

use nod::bus::bridge::Bridge;
use nod::bus::bridged;
use nod::bus::control::Plan;
use nod::bus::servos::Servos;
use nod::motion::Trajectory;
use nod::robot::Robot;
use nod_core::link::{Mode, ToBridge};
use nod_sim::server::monotonic_s;
use std::io::BufRead;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn nod_bin() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/release/nod")
}

/// `nod sim` with a goal log; its printed port.
fn sim(dir: &Path, bridge: bool) -> (Child, String) {
    let mut c = Command::new(nod_bin());
    c.current_dir(dir)
        .args(["sim", "--duration", "120", "--goal-log", "goals.csv"]);
    if bridge {
        c.arg("--bridge");
    }
    let mut child = c
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("target/release/nod (cargo build --release --features sim)");
    let mut line = String::new();
    std::io::BufReader::new(child.stdout.take().expect("stdout"))
        .read_line(&mut line)
        .expect("port");
    (child, line.trim().to_string())
}

fn stop(mut child: Child) {
    let _ = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status();
    let _ = child.wait();
}

/// Goal packets' arrival times (CLOCK_MONOTONIC s) and pitch goals (ticks).
fn arrivals(dir: &Path) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(dir.join("goals.csv")).expect("goal log");
    text.lines()
        .skip(1)
        .filter_map(|l| {
            let mut f = l.split(',');
            Some((f.next()?.parse().ok()?, f.next()?.parse().ok()?))
        })
        .collect()
}

/// For each send, ms until the first goal packet at or after it.
fn latencies_ms(sends: &[f64], goals: &[(f64, f64)]) -> Vec<f64> {
    sends
        .iter()
        .filter_map(|&s| goals.iter().find(|g| g.0 >= s).map(|g| (g.0 - s) * 1e3))
        .collect()
}

fn summary(name: &str, mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    println!(
        "{name}: {} setpoints, latency median {:.3} ms, p95 {:.3} ms, max {:.3} ms",
        v.len(),
        q(0.5),
        q(0.95),
        q(1.0)
    );
    q(0.5)
}

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(500);
    let robot = Robot::parse(nod::robot::DEFAULT_TOML, None).expect("default robot");
    let empty = Trajectory::default();
    let plan = Plan::for_robot(&robot, &empty);
    let period = Duration::from_millis(10);

    // Through the bridge.
    let dir = tempfile::tempdir().expect("tempdir");
    let (child, link) = sim(dir.path(), true);
    let mut b = Bridge::open(&link, robot.bus.baud_rate).expect("bridge");
    b.configure(bridged::config(&plan)).expect("configure");
    b.send(&ToBridge::Start).expect("start");
    b.wait_for(Duration::from_secs(1), "running", |t| {
        t.mode == Mode::Running
    })
    .expect("running");
    let mut sends = Vec::with_capacity(n);
    let start = Instant::now();
    for k in 0..n {
        let deg = [10.0 * (k as f32 * 0.02).sin(), 0.0, 0.0];
        let t = monotonic_s();
        b.send(&ToBridge::Setpoint {
            t_ms: (k * 10) as u32,
            deg,
            speech: true,
        })
        .expect("send");
        sends.push(t);
        let _ = b.poll();
        std::thread::sleep(
            (start + period * (k as u32 + 1)).saturating_duration_since(Instant::now()),
        );
    }
    // Hold off neutral, then go silent.
    let mut silent_from = 0.0;
    for k in 0..150u32 {
        silent_from = monotonic_s();
        b.send(&ToBridge::Setpoint {
            t_ms: (n as u32 + k) * 10,
            deg: [10.0, 0.0, 0.0],
            speech: true,
        })
        .expect("send");
        let _ = b.poll();
        std::thread::sleep(period);
    }
    std::thread::sleep(Duration::from_millis(600));
    drop(b);
    stop(child);
    let goals = arrivals(dir.path());
    let bridged_median = summary("through the bridge (QEMU)", latencies_ms(&sends, &goals));
    let held = goals
        .iter()
        .rev()
        .find(|g| g.0 < silent_from)
        .map(|g| g.1)
        .expect("a held goal");
    let moved = goals
        .iter()
        .find(|g| g.0 > silent_from && (g.1 - held).abs() >= 1.0)
        .expect("the ease-out");
    let reaction_ms = (moved.0 - silent_from) * 1e3 - f64::from(plan.watchdog_ms);
    println!(
        "watchdog: the first goal toward neutral {:.1} ms after the last setpoint, {reaction_ms:.1} ms past the {} ms watchdog ({:.2} control periods)",
        (moved.0 - silent_from) * 1e3,
        plan.watchdog_ms,
        reaction_ms / 10.0
    );

    // The peer: nod's own Sync Write on the simulated bus.
    let dir = tempfile::tempdir().expect("tempdir");
    let (child, port) = sim(dir.path(), false);
    let mut servos = Servos::for_robot(&port, &robot).expect("bus");
    let mut sends = Vec::with_capacity(n);
    let start = Instant::now();
    for k in 0..n {
        let deg = nod_core::units::Degrees(10.0 * (k as f32 * 0.02).sin());
        let ticks = [
            robot.shaper.joints[0].to_ticks(deg),
            robot.shaper.joints[1].to_ticks(nod_core::units::Degrees(0.0)),
            robot.shaper.joints[2].to_ticks(nod_core::units::Degrees(0.0)),
        ];
        let t = monotonic_s();
        servos.write_goals(ticks, [true; 3]).expect("write");
        sends.push(t);
        std::thread::sleep(
            (start + period * (k as u32 + 1)).saturating_duration_since(Instant::now()),
        );
    }
    drop(servos);
    stop(child);
    let direct_median = summary("direct (peer)", latencies_ms(&sends, &arrivals(dir.path())));
    println!(
        "bridge − direct median: {:.3} ms",
        bridged_median - direct_median
    );
}
