//! Nothing allocates on the real-time paths: a control cycle (shaper step, Sync Write of the
//! goals, Sync Read of the present positions over the simulated head's pty) and a live-audio
//! hop (ring → features → network), each run in steady state inside `assert_no_alloc`, which
//! aborts the test on any allocation in this thread. (The audio callbacks have unit tests of
//! their own.) The simulator's thread is not checked: it stands in for the servos.

use nod::audio::capture::from_reader;
use nod::bus::control::Targets;
use nod::bus::servos::Servos;
use nod::live::LiveTargets;
use nod::model::Model;
use nod::robot::Robot;
use nod_core::shaper::Shaper;
use nod_core::units::{Degrees, Ticks};
use nod_sim::server::{Clock, Options, Server};
use nod_sim::world::World;
use std::path::Path;

#[global_allocator]
static ALLOCATOR: assert_no_alloc::AllocDisabler = assert_no_alloc::AllocDisabler;

#[test]
fn a_control_cycle_does_not_allocate() {
    let robot = Robot::load(None).expect("default robot");
    let server = Server::start(
        World::new(robot.shaper.joints).expect("head"),
        Options {
            clock: Clock::Lockstep { period_s: 0.01 },
            ..Options::default()
        },
    )
    .expect("simulator");
    let mut servos = Servos::open(
        &server.path().display().to_string(),
        robot.bus.baud_rate,
        robot.shaper.joints,
    )
    .expect("open");
    let joints = robot.shaper.joints;
    let (present, _) = servos.present().expect("present");
    servos
        .set_torque(&joints.map(|j| j.id), true)
        .expect("torque");
    let mut shaper = Shaper::new(robot.shaper);
    shaper.start(
        0.0,
        std::array::from_fn(|i| joints[i].to_degrees(present[i])),
    );
    let mut cycle = |k: u32| {
        let t = k as f32 * 0.01;
        let target = [
            Degrees(10.0 * (t * 3.0).sin()),
            Degrees(20.0 * t.sin()),
            Degrees(0.0),
        ];
        let o = shaper.step(t, target, true);
        let goals: [Ticks; 3] = std::array::from_fn(|i| joints[i].to_ticks(o.setpoint[i]));
        servos.write_goals(goals, [true; 3]).expect("sync write");
        let (p, alerts) = servos.present().expect("sync read");
        std::hint::black_box((p, alerts));
        if k.is_multiple_of(10) {
            std::hint::black_box(servos.temperatures().expect("temperatures"));
        }
    };
    for k in 1..=20 {
        cycle(k);
    }
    assert_no_alloc::assert_no_alloc(|| {
        for k in 21..=300 {
            cycle(k);
        }
    });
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
    assert_no_alloc::assert_no_alloc(|| {
        for k in 101..=350 {
            std::hint::black_box(live.at(f64::from(k) * 0.01));
        }
    });
    assert!(live.stats.frames > 300, "{} frames", live.stats.frames);
}
