//! Firmware in the loop: `nod sim --bridge` runs the bridge's release firmware in QEMU as the
//! bus master of the simulated head, and nod drives it through the link as a robot builder's
//! robot.toml would (`bus.link = "bridge"`): nod → link → firmware → Dynamixel bus → MuJoCo.

mod support;

use nod::bus::bridge::Bridge;
use nod::bus::bridged;
use nod::bus::control::{Clock, Plan, WallClock};
use nod::motion::Trajectory;
use nod::robot::Robot;
use nod_core::link::{Mode, ToBridge};
use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};
use support::parse_csv;

/// QEMU takes a core: one chain at a time.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// `nod sim --bridge` in a temporary folder holding a robot.toml that points at its link.
struct Chain {
    sim: Child,
    dir: tempfile::TempDir,
    link: String,
    _one: std::sync::MutexGuard<'static, ()>,
}

impl Chain {
    fn start(faults: &[&str]) -> Self {
        let one = ONE_AT_A_TIME
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let dir = tempfile::tempdir().expect("tempdir");
        let mut sim = Command::new(env!("CARGO_BIN_EXE_nod"))
            .current_dir(dir.path())
            .args(["sim", "--bridge", "--duration", "60"])
            .args(["--telemetry", "telemetry.csv", "--goal-log", "goals.csv"])
            .args(faults.iter().flat_map(|f| ["--fault", f]))
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("nod sim runs");
        let mut line = String::new();
        std::io::BufReader::new(sim.stdout.take().expect("stdout"))
            .read_line(&mut line)
            .expect("nod sim prints the link");
        let link = line.trim().to_string();
        assert!(link.starts_with("/dev/pts/"), "link port `{link}`");
        let toml = nod::robot::DEFAULT_TOML
            .replacen("port = \"auto\"", &format!("port = \"{link}\""), 1)
            .replacen("link = \"direct\"", "link = \"bridge\"", 1);
        std::fs::write(dir.path().join("robot.toml"), toml).expect("robot.toml");
        Self {
            sim,
            dir,
            link,
            _one: one,
        }
    }

    fn robot(&self) -> Robot {
        Robot::find(Some(&self.dir.path().join("robot.toml"))).expect("robot.toml")
    }

    fn nod(&self, args: &[&str]) -> Output {
        Command::new(env!("CARGO_BIN_EXE_nod"))
            .current_dir(self.dir.path())
            .args(args)
            .output()
            .expect("nod runs")
    }

    /// Stops the simulator (Ctrl-C, so it writes its logs) and returns its folder.
    fn stop(mut self) -> (tempfile::TempDir, PathBuf) {
        let pid = self.sim.id().to_string();
        let _ = Command::new("kill").args(["-INT", &pid]).status();
        let _ = self.sim.wait();
        let path = self.dir.path().to_path_buf();
        let dir = std::mem::replace(&mut self.dir, tempfile::tempdir().expect("tempdir"));
        (dir, path)
    }
}

impl Drop for Chain {
    /// A test that failed leaves no simulator (and its QEMU) running to load the next ones.
    fn drop(&mut self) {
        if matches!(self.sim.try_wait(), Ok(None)) {
            let _ = self.sim.kill();
            let _ = self.sim.wait();
        }
    }
}

/// Rows of the simulator's telemetry whose goals are all commanded: (time, goals, present).
fn commanded(csv: &Path) -> Vec<(f64, [f64; 3], [f64; 3])> {
    let text = std::fs::read_to_string(csv).expect("telemetry");
    let (_, rows) = parse_csv(&text);
    rows.into_iter()
        .filter(|r| r[1..4].iter().all(|g| g.is_finite()))
        .map(|r| (r[0], [r[1], r[2], r[3]], [r[4], r[5], r[6]]))
        .collect()
}

/// Asserts every commanded goal lies within the joints' limits, from the first one inside
/// them (a head that sagged while limp starts outside and is brought back at the speed limits),
/// and returns the largest |goal| per joint.
fn assert_within_limits(robot: &Robot, rows: &[(f64, [f64; 3], [f64; 3])]) -> [f64; 3] {
    let joints = robot.shaper.joints;
    let inside = |goal: &[f64; 3]| {
        goal.iter()
            .zip(&joints)
            .all(|(g, j)| *g >= f64::from(j.min.0) - 0.1 && *g <= f64::from(j.max.0) + 0.1)
    };
    let first = rows
        .iter()
        .position(|r| inside(&r.1))
        .expect("a goal inside the limits");
    let mut reached = [0.0f64; 3];
    for (t, goal, _) in &rows[first..] {
        assert!(inside(goal), "{goal:?} at {t} s");
        for (r, g) in reached.iter_mut().zip(goal) {
            *r = r.max(g.abs());
        }
    }
    reached
}

fn text(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn speak_through_the_bridge_moves_the_simulated_head_as_the_direct_path_does() {
    let chain = Chain::start(&[]);
    let bridged = chain.nod(&["speak", "--no-audio"]);
    assert!(bridged.status.success(), "{}", text(&bridged));
    assert!(text(&bridged).contains(&chain.link), "{}", text(&bridged));
    let status = chain.nod(&["bridge", "status"]);
    let said = String::from_utf8_lossy(&status.stdout).into_owned();
    assert!(status.status.success(), "{}", text(&status));
    let version = format!("link version {}", nod_core::link::VERSION);
    assert!(said.contains(&version), "{said}");
    assert!(
        said.contains("servo replies waited 8 ms (a servo lost after 10 missed reads)"),
        "robot.toml's bridge_reply_timeout_ms and bridge_silent_reads: {said}"
    );
    assert!(said.contains("state: Limp (eased out as asked)"), "{said}");
    let (_keep, dir) = chain.stop();
    let via_bridge = commanded(&dir.join("telemetry.csv"));
    // The same speech on the simulated head, driven directly.
    let direct_dir = tempfile::tempdir().expect("tempdir");
    let direct_csv = direct_dir.path().join("direct.csv");
    let direct = Command::new(env!("CARGO_BIN_EXE_nod"))
        .current_dir(direct_dir.path())
        .args(["speak", "--sim", "--no-audio", "--telemetry"])
        .arg(&direct_csv)
        .output()
        .expect("nod runs");
    assert!(direct.status.success(), "{}", text(&direct));
    let direct = commanded(&direct_csv);
    // Past the ease-in (1.5 s; the two heads start from different poses), each goal the
    // bridge sent lies within a tick of the direct path's: between its goals one control
    // period before and after, give or take the 0.088° deadband.
    let t0 = |rows: &[(f64, [f64; 3], [f64; 3])]| rows[0].0;
    let window: Vec<&(f64, [f64; 3], [f64; 3])> = direct
        .iter()
        .filter(|r| (2.0..3.8).contains(&(r.0 - t0(&direct))))
        .collect();
    assert!(window.len() > 150, "{} rows", window.len());
    let mismatch = |lag: usize| -> f64 {
        window
            .iter()
            .filter_map(|r| {
                let i = direct.iter().position(|d| d.0 == r.0)?;
                let b = via_bridge.get(i + lag)?;
                Some(
                    (0..3)
                        .map(|k| {
                            let near = &direct[i.saturating_sub(1)..(i + 2).min(direct.len())];
                            let lo = near.iter().map(|d| d.1[k]).fold(f64::INFINITY, f64::min);
                            let hi = near
                                .iter()
                                .map(|d| d.1[k])
                                .fold(f64::NEG_INFINITY, f64::max);
                            (lo - b.1[k]).max(b.1[k] - hi).max(0.0)
                        })
                        .fold(0.0, f64::max),
                )
            })
            .fold(0.0, f64::max)
    };
    // The bridge's run starts later on the simulator's clock: find where its rows line up.
    let lag0 = (0..via_bridge.len().saturating_sub(direct.len()).max(1) + 400)
        .min_by(|&a, &b| mismatch(a).total_cmp(&mismatch(b)))
        .expect("a lag");
    let worst = mismatch(lag0);
    assert!(worst <= 0.1, "worst {worst}° off at the best alignment");
}

#[test]
fn a_host_killed_mid_motion_leaves_the_bridge_to_ease_the_head_to_neutral() {
    let chain = Chain::start(&[]);
    let robot = chain.robot();
    let mut speak = Command::new(env!("CARGO_BIN_EXE_nod"))
        .current_dir(chain.dir.path())
        .args(["speak", "--no-audio"])
        .stderr(Stdio::null())
        .spawn()
        .expect("nod speak");
    std::thread::sleep(Duration::from_millis(2500));
    let killed = nod_sim::server::monotonic_s();
    speak.kill().expect("SIGKILL");
    let _ = speak.wait();
    // The bridge says why once it has eased out.
    let deadline = Instant::now() + Duration::from_secs(5);
    let said = loop {
        let o = chain.nod(&["bridge", "status"]);
        let said = String::from_utf8_lossy(&o.stdout).into_owned();
        if said.contains("state: Holding") || said.contains("state: Limp") {
            break said;
        }
        assert!(
            Instant::now() < deadline,
            "still moving: {said}{}",
            text(&o)
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(
        said.contains("its watchdog fired: the host went silent")
            && said.contains("watchdog fired"),
        "{said}"
    );
    let (_keep, dir) = chain.stop();
    let goals = std::fs::read_to_string(dir.join("goals.csv")).expect("goal log");
    let (_, rows) = parse_csv(&goals);
    let last = rows.last().expect("goals");
    // The last goal: neutral, within watchdog + ease_s + two control periods of the kill, and
    // 0.1 s for a shared machine (the bridge's ease counts its own cycles, which QEMU may run
    // late; scripts/bench_bridge measures the watchdog's reaction itself).
    let took = last[0] - killed;
    let allowed = f64::from(robot.bus.watchdog_ms) / 1000.0 + f64::from(robot.shaper.ease_s) + 0.02;
    assert!(
        took <= allowed + 0.1,
        "eased out {took:.3} s after the kill (allowed {allowed:.3} + 0.1)"
    );
    assert_eq!(&last[1..4], [2048.0; 3], "at neutral");
    assert_within_limits(&robot, &commanded(&dir.join("telemetry.csv")));
}

#[test]
fn corrupted_link_bytes_are_dropped_and_counted_and_no_goal_leaves_the_limits() {
    let chain = Chain::start(&[]);
    let robot = chain.robot();
    let mut link = Bridge::open(&chain.link, robot.bus.baud_rate).expect("the bridge answers");
    let empty = Trajectory::default();
    let plan = Plan::for_robot(&robot, &empty);
    link.configure(bridged::config(&plan)).expect("configured");
    link.send(&ToBridge::Start).expect("start");
    let mut noise = 0x1234_5678u32;
    let start = Instant::now();
    let mut k = 0u32;
    while start.elapsed() < Duration::from_secs(3) {
        k += 1;
        // Far past every limit, and between the frames noise and damaged copies.
        let wild = [90.0 * (k as f32 * 0.05).sin(), -170.0, 45.0];
        link.send(&ToBridge::Setpoint {
            t_ms: k * 10,
            deg: wild,
            speech: true,
        })
        .expect("send");
        let mut junk = [0u8; 24];
        for b in &mut junk {
            noise ^= noise << 13;
            noise ^= noise >> 17;
            noise ^= noise << 5;
            *b = noise as u8;
        }
        junk[23] = 0;
        link.send_raw(&junk).expect("noise");
        link.poll().expect("poll");
        std::thread::sleep(Duration::from_millis(10));
    }
    link.send(&ToBridge::Stop).expect("stop");
    let end = link
        .wait_for(Duration::from_secs(5), "eased out", |t| {
            t.mode == Mode::Holding
        })
        .expect("holding neutral");
    assert!(end.dropped.damaged > 100, "{:?}", end.dropped);
    drop(link);
    let (_keep, dir) = chain.stop();
    let rows = commanded(&dir.join("telemetry.csv"));
    assert!(rows.len() > 300);
    let reached = assert_within_limits(&robot, &rows);
    // It did follow: yaw went to its limit, as far as it may.
    let yaw = robot.shaper.joints[1];
    assert!(reached[1] >= f64::from(yaw.max.0) - 0.5, "{reached:?}");
}

#[test]
fn a_servo_that_vanishes_is_the_same_clear_fault_as_on_the_direct_path() {
    // Mid-motion (the chain is up within ~1 s of simulated time, the speech lasts 4 s), and
    // from the start: at 0 s, not "early", since how soon nod gets moving after the chain is
    // up is the machine's speed (a run that was quick at it moved for 0.24 s before a servo
    // that vanished at 0.2 s was missed).
    for vanish in ["vanish=3@3.0", "vanish=3@0"] {
        let chain = Chain::start(&[vanish]);
        let o = chain.nod(&["speak", "--no-audio"]);
        assert!(!o.status.success());
        let said = text(&o);
        assert!(
            said.contains("servo 3 (roll) does not answer")
                && said.contains("the other joints eased to neutral"),
            "{vanish}: {said}"
        );
        let still = said.contains(" s, 0 setpoints");
        assert_eq!(still, vanish.ends_with("@0"), "{vanish}: {said}");
        drop(chain.stop());
    }
    // The direct path says the same.
    let dir = tempfile::tempdir().expect("tempdir");
    let direct = Command::new(env!("CARGO_BIN_EXE_nod"))
        .current_dir(dir.path())
        .args(["speak", "--sim", "--no-audio", "--fault", "vanish=3@2.0"])
        .output()
        .expect("nod runs");
    assert!(
        text(&direct).contains("servo 3 (roll) does not answer"),
        "{}",
        text(&direct)
    );
}

#[test]
fn listen_and_jog_work_through_the_bridge() {
    let chain = Chain::start(&[]);
    // Live speech from raw PCM (the bundled sample, 16 kHz): the head follows as it comes.
    let pcm: Vec<u8> = support::sample_i16()
        .iter()
        .flat_map(|s| s.to_le_bytes())
        .collect();
    let raw = chain.dir.path().join("speech.raw");
    std::fs::write(&raw, pcm).expect("pcm");
    let o = chain.nod(&["listen", "--input", "speech.raw"]);
    let said = text(&o);
    assert!(o.status.success(), "{said}");
    assert!(said.contains(&chain.link), "{said}");
    let setpoints: u64 = said
        .split(" setpoints")
        .next()
        .and_then(|s| s.rsplit(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{said}"));
    assert!(setpoints > 300, "{said}");
    // Jog: the bridge takes the yaw there and nod reports where it is.
    let o = chain.nod(&["jog", "yaw", "--to", "20"]);
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "{}", text(&o));
    let present: f64 = out
        .split("present ")
        .nth(1)
        .and_then(|r| r.split('°').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{out}"));
    assert!((present - 20.0).abs() < 1.0, "{out}");
    assert!(text(&o).contains("eases back to neutral"), "{}", text(&o));
    // Commands that talk to the servos themselves refuse a bridge's link, saying why.
    let o = chain.nod(&["scan"]);
    assert!(!o.status.success());
    assert!(text(&o).contains("bus.link is \"bridge\""), "{}", text(&o));
}

#[test]
fn speak_sim_bridge_is_the_whole_chain_in_one_command() {
    let _one = ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let dir = tempfile::tempdir().expect("tempdir");
    let csv = dir.path().join("telemetry.csv");
    let o = Command::new(env!("CARGO_BIN_EXE_nod"))
        .current_dir(dir.path())
        .args(["speak", "--sim", "--bridge", "--no-audio", "--telemetry"])
        .arg(&csv)
        .output()
        .expect("nod runs");
    let said = text(&o);
    assert!(o.status.success(), "{said}");
    assert!(said.contains("simulated head through the bridge"), "{said}");
    let rows = commanded(&csv);
    let robot = Robot::parse(nod::robot::DEFAULT_TOML, None).expect("robot");
    let reached = assert_within_limits(&robot, &rows);
    assert!(
        reached.iter().any(|&d| d > 2.0),
        "the head moved: {reached:?}"
    );
    // What cannot be measured through the bridge is refused, not faked.
    let o = Command::new(env!("CARGO_BIN_EXE_nod"))
        .current_dir(dir.path())
        .args(["speak", "--sim", "--bridge", "--sync-log", "s.csv"])
        .output()
        .expect("nod runs");
    assert!(!o.status.success());
    assert!(text(&o).contains("bench_bridge"), "{}", text(&o));
}

/// The wall clock, standing still for its first `stall_left` periods (as the playback clock
/// does until the sound starts), then running on from where it stood.
struct Stalling {
    wall: WallClock,
    stalled_s: f64,
    stall_left: u32,
}

impl Clock for Stalling {
    fn now_s(&self) -> f64 {
        self.wall.now_s() - self.stalled_s
    }
    fn wait_until(&mut self, t_s: f64) {
        self.wall.wait_until(t_s + self.stalled_s);
    }
    fn wait_until_within(&mut self, t_s: f64, limit_s: f64) -> bool {
        if self.stall_left == 0 {
            self.wait_until(t_s);
            return true;
        }
        self.stall_left -= 1;
        std::thread::sleep(Duration::from_secs_f64(limit_s));
        self.stalled_s += limit_s;
        false
    }
}

#[test]
fn a_clock_that_stands_still_before_the_first_setpoint_keeps_the_bridge_fed_and_still() {
    let chain = Chain::start(&[]);
    let robot = chain.robot();
    let mut link = Bridge::open(&chain.link, robot.bus.baud_rate).expect("the bridge answers");
    let trajectory = support::head::wild_trajectory();
    let plan = support::head::plan(&robot, &trajectory, nod::robot::Torque::Hold);
    let mut clock = Stalling {
        wall: WallClock::start(),
        stalled_s: 0.0,
        stall_left: 30,
    };
    let stop = std::sync::atomic::AtomicBool::new(false);
    // 300 ms standing still, three times the bridge's host watchdog: the loop repeats the
    // head's own pose meanwhile, so the bridge neither eases out nor moves.
    let s = bridged::run_with(&mut link, &plan, &mut &trajectory, &mut clock, &stop)
        .expect("a clean run through the stall");
    assert_eq!(s.held_periods, 30);
    assert!(s.setpoints > 100, "{}", s.setpoints);
    let status = link.status().expect("status");
    assert_eq!(
        status.telemetry.eased_out,
        Some(nod_core::link::Reason::Asked)
    );
    assert!(!status.telemetry.watchdog_fired);
}
