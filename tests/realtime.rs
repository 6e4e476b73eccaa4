//! Nothing allocates on the real-time paths: the control loop (the real
//! `bus::control::run_with`: its clocks, holds while the clock stands still, the slow-read
//! rotation, Sync Write and Sync Read over the simulated head's pty) and a live-audio hop
//! (ring → features → network), each in steady state. `allocation-counter` counts this
//! thread's allocations (the simulator's thread, standing in for the servos, is not counted).
//! The loop is measured by difference: a run twice as long makes the same allocations (its
//! start and end), so each of the extra 300 cycles made none. (The audio callbacks have unit
//! tests of their own.)

mod support;

use nod::audio::capture::from_reader;
use nod::bus::control::{Clock, StepClock, Summary, Targets, WallClock, run};
use nod::live::LiveTargets;
use nod::model::Model;
use nod::motion::Trajectory;
use nod::robot::Torque;
use nod_sim::server::{Clock as SimClock, Options, Server};
use nod_sim::world::World;
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// The lockstep clock, standing still for 20 periods once, a second in (as the playback
/// clock does when the sound stalls): the loop holds its goals meanwhile.
struct Stalling {
    clock: StepClock,
    stalls: u32,
}

impl Clock for Stalling {
    fn now_s(&self) -> f64 {
        self.clock.now_s()
    }
    fn wait_until(&mut self, t_s: f64) {
        self.clock.wait_until(t_s);
    }
    fn wait_until_within(&mut self, t_s: f64, _limit_s: f64) -> bool {
        if t_s >= 1.0 && self.stalls > 0 {
            self.stalls -= 1;
            return false;
        }
        self.clock.wait_until(t_s);
        true
    }
    fn real_time(&self) -> bool {
        false
    }
}

/// `seconds` of the wild speech trajectory (overshooting every limit).
fn trajectory(seconds: f64) -> Trajectory {
    let wild = support::head::wild_trajectory();
    let n = (seconds * 100.0) as usize;
    Trajectory {
        time_s: (0..n).map(|k| k as f64 * 0.01).collect(),
        angles: (0..n).map(|k| wild.angles[k % wild.angles.len()]).collect(),
        speech: vec![true; n],
    }
}

/// The real control loop over the simulated head for `seconds` of speech: its summary and
/// the allocations this thread made during the run.
fn measured_run(seconds: f64, clock: &mut impl Clock, sim_clock: SimClock) -> (Summary, u64) {
    let robot = support::head::robot();
    let server = Server::start(
        World::new(robot.shaper.joints).expect("head"),
        Options {
            clock: sim_clock,
            ..Options::default()
        },
    )
    .expect("simulator");
    let mut servos = support::head::open(&robot, &server);
    let trajectory = trajectory(seconds);
    let plan = support::head::plan(&robot, &trajectory, Torque::Hold);
    let mut summary = None;
    let info = allocation_counter::measure(|| {
        summary = Some(run(&mut servos, &plan, clock, &AtomicBool::new(false)).expect("run"));
    });
    (summary.expect("ran"), info.count_total)
}

#[test]
fn the_control_loop_does_not_allocate_in_steady_state() {
    let lockstep = SimClock::Lockstep { period_s: 0.01 };
    let stalling = || Stalling {
        clock: StepClock::default(),
        stalls: 20,
    };
    let (short, a) = measured_run(3.0, &mut stalling(), lockstep);
    let (long, b) = measured_run(6.0, &mut stalling(), lockstep);
    assert_eq!(
        (short.held_periods, long.held_periods),
        (20, 20),
        "the hold path ran"
    );
    assert!(
        long.peak_temperature_c.iter().all(|&t| t > 0)
            && long.peak_current_raw.iter().any(|&c| c > 0),
        "the slow reads ran: {:?} {:?}",
        long.peak_temperature_c,
        long.peak_current_raw
    );
    assert!(a > 0, "the count sees the run's start and end: {a}");
    assert_same_allocations((&short, a), (&long, b), 300);
}

/// The longer run made at least `extra` more setpoints, and no more allocations.
fn assert_same_allocations(short: (&Summary, u64), long: (&Summary, u64), extra: u64) {
    assert!(
        long.0.setpoints >= short.0.setpoints + extra,
        "{} vs {} setpoints",
        long.0.setpoints,
        short.0.setpoints
    );
    assert_eq!(
        long.1, short.1,
        "allocations in {extra} more cycles of the control loop"
    );
}

#[test]
fn the_control_loop_does_not_allocate_on_the_wall_clock() {
    let (short, a) = measured_run(1.0, &mut WallClock::start(), SimClock::RealTime);
    let (long, b) = measured_run(3.0, &mut WallClock::start(), SimClock::RealTime);
    assert_same_allocations((&short, a), (&long, b), 150);
}

/// The counter itself sees an allocation on this thread.
#[test]
fn the_counter_sees_an_allocation() {
    let info = allocation_counter::measure(|| {
        std::hint::black_box(vec![1u8; 64]);
    });
    assert_eq!(info.count_total, 1);
}

#[test]
fn a_live_audio_hop_does_not_allocate() {
    let wav = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/speech/arctic_a0007.wav");
    let bytes: Vec<u8> = hound::WavReader::open(&wav)
        .expect("sample")
        .samples::<i16>()
        .map(|s| s.expect("sample"))
        .flat_map(i16::to_le_bytes)
        .collect();
    let model = Model::from_json(
        include_str!("../assets/model/nod-live.json"),
        Path::new("bundled"),
    )
    .expect("model");
    let source = from_reader(std::io::Cursor::new(bytes), 16_000);
    std::thread::sleep(std::time::Duration::from_millis(200));
    let model = nod::model::Predictor::Network(model);
    let mut live = LiveTargets::new(source, &model, false).expect("pipeline");
    for k in 1..=100 {
        live.at(f64::from(k) * 0.01);
    }
    let info = allocation_counter::measure(|| {
        for k in 101..=350 {
            std::hint::black_box(live.at(f64::from(k) * 0.01));
        }
    });
    assert_eq!(info.count_total, 0, "allocations in 250 live hops");
    assert!(live.stats.frames > 300, "{} frames", live.stats.frames);
}
