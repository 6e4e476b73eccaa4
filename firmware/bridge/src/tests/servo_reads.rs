//! The bridge's servo reads: a servo that goes silent, robot.toml's reply timeout and silent
//! reads, and the slow-rate health reads.

use super::*;

#[test]
fn a_servo_that_stops_answering_makes_the_head_ease_out_naming_it() {
    let (mut b, mut h) = running();
    for k in 0..20 {
        fed(&mut b, &mut h, 1010 + 10 * k);
    }
    assert_eq!(b.state(), State::Running);
    // Roll (ID 3) vanishes: pitch and yaw still answer.
    for k in 20..31u32 {
        let now = 1010 + 10 * k;
        h.setpoint(&mut b, [0.0; 3], now);
        cycle(&mut b, now);
        if b.state() == State::Running {
            reply(&mut b, 2, 0, &2048i32.to_le_bytes(), now + 1);
            reply(&mut b, 1, 0, &2048i32.to_le_bytes(), now + 1);
        }
    }
    // At neutral already, so the ease-out ends at once and the bridge goes limp.
    assert_eq!(
        b.state(),
        State::Limp(Reason::ServoSilent { joint: 2 }),
        "ten Sync Reads unanswered, then the fault"
    );
}

/// robot.toml's `bridge_silent_reads` and `bridge_reply_timeout_ms` are the bridge's: with 3
/// reads allowed, the third unanswered read is the fault (not the second); with a 20 ms reply
/// timeout a cycle waits for owed replies that long (not 8 ms); out-of-range values are refused.
#[test]
fn the_reply_timeout_and_the_silent_reads_come_from_the_config() {
    let mut c = config();
    c.silent_reads = 3;
    c.reply_timeout_ms = 20;
    let mut b = Bridge::new();
    let mut h = Host { seq: 0 };
    h.send(&mut b, ToBridge::Config(c), 0);
    cycle(&mut b, 990);
    answer(&mut b, [2048; 3], 0, 995);
    h.send(&mut b, ToBridge::Start, 1000);
    assert_eq!(b.state(), State::Running);
    // Pitch and yaw answer, roll is silent; each cycle waits 20 ms for it.
    let mut now = 1010;
    for missed in 1..=3 {
        h.setpoint(&mut b, [0.0; 3], now);
        cycle(&mut b, now);
        reply(&mut b, 2, 0, &2048i32.to_le_bytes(), now + 1);
        reply(&mut b, 1, 0, &2048i32.to_le_bytes(), now + 1);
        assert!(!b.due(now + 19), "a reply is still owed: wait 20 ms");
        assert!(b.due(now + 20));
        now += 20;
        // This cycle counted the misses of the reads before it.
        assert_eq!(b.state(), State::Running, "{} reads missed", missed - 1);
    }
    h.setpoint(&mut b, [0.0; 3], now);
    cycle(&mut b, now);
    assert_eq!(
        b.state(),
        State::Limp(Reason::ServoSilent { joint: 2 }),
        "the third read missed"
    );
    for (timeout, reads) in [(0, 10), (51, 10), (8, 1), (8, 101)] {
        let mut c = config();
        c.reply_timeout_ms = timeout;
        c.silent_reads = reads;
        let mut b = Bridge::new();
        Host { seq: 0 }.send(&mut b, ToBridge::Config(c), 0);
        assert_eq!(
            b.state(),
            State::Unconfigured,
            "{timeout} ms, {reads} reads refused"
        );
    }
}

#[test]
fn slow_reads_bring_current_and_temperature_and_an_alert_brings_the_hardware_error() {
    let (mut b, mut h) = running();
    let mut health = None;
    for k in 0..12u32 {
        let now = 1010 + 10 * k;
        h.setpoint(&mut b, [0.0; 3], now);
        let p = cycle(&mut b, now);
        let r = reads(&p);
        assert_eq!(r.len(), 1);
        if r[0] == (126, 21) {
            health = Some(now);
            // Current −7, position 2100 (6 bytes in), temperature 41 °C (last byte).
            for id in [2u8, 1, 3] {
                let mut d = [0u8; 21];
                d[..2].copy_from_slice(&(-7i16).to_le_bytes());
                d[6..10].copy_from_slice(&2100i32.to_le_bytes());
                d[20] = 41 + id;
                reply(&mut b, id, 0, &d, now + 1);
            }
        } else {
            assert_eq!(r[0], (132, 4));
            answer(&mut b, [2048; 3], 0, now + 1);
        }
    }
    let at = health.expect("a slow read within 10 cycles");
    let t = telemetry_at(&mut b, at + 2);
    assert_eq!(t.temperature_c, [43, 42, 44]);
    assert_eq!(t.current_raw, [-7; 3]);
    // Yaw's reply raises the alert bit: the head eases out and the next read asks why.
    let now = 1200;
    fed(&mut b, &mut h, 1190);
    cycle(&mut b, now);
    reply(&mut b, 2, 0, &2048i32.to_le_bytes(), now + 1);
    reply(&mut b, 1, 0x80, &2048i32.to_le_bytes(), now + 1);
    assert_eq!(b.state(), State::EasingOut(Reason::ServoAlert { joint: 1 }));
    let p = cycle(&mut b, now + 10);
    assert_eq!(reads(&p), [(70, 1)]);
    reply(&mut b, 1, 0x80, &[0x20], now + 11);
    assert_eq!(telemetry_at(&mut b, now + 12).hardware_error, [0, 0x20, 0]);
}
