//! Any text as robot.toml: a robot whose every setting is in range, or a clear error.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(robot) = nod::robot::Robot::parse(text, None) {
        assert_eq!(robot.shaper.validate(), Ok(()));
    }
});
