//! Any bytes as a trajectory CSV: parsed, then shaped and reported within the limits.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Ok(traj) = nod::motion::file::parse(data, Path::new("fuzz.csv")) else {
        return;
    };
    // Long spans are bounded by the parser; keep each run quick here.
    if traj.time_s.last().is_some_and(|&t| t > 60.0) {
        return;
    }
    let robot = nod::robot::Robot::load(None).expect("default robot");
    let cfg = robot.shaper;
    let shaped = nod::motion::shape(&traj, &cfg, [0.0; 3]);
    for s in &shaped.setpoints {
        for (k, j) in cfg.joints.iter().enumerate() {
            assert!(s[k] >= j.min.0 - 1e-3 && s[k] <= j.max.0 + 1e-3, "{s:?}");
        }
    }
    let _ = nod::motion::report(&traj, &shaped);
});
