//! The bridge against a scripted host and three scripted servos, on an injected clock.

use super::*;
use crate::selftest::Host;
use nod_core::link::{Reason, encode};
use nod_core::protocol::{Parser, encode_status, instruction as ins};
use nod_core::units::{DegPerSec, DegPerSec2};
use std::vec::Vec;

mod servo_reads;

/// robot.toml's default head (the self-tests'), without smoothing, deadband or idle sway, every
/// joint at 120 °/s and 800 °/s² and pitch at ±25°: figures these tests can reckon with.
fn config() -> Config {
    let mut c = crate::selftest::config();
    for (j, lim) in c.shaper.joints.iter_mut().zip([25.0, 60.0, 20.0]) {
        j.min = Degrees(-lim);
        j.max = Degrees(lim);
        j.max_velocity = DegPerSec(120.0);
        j.max_acceleration = DegPerSec2(800.0);
    }
    c.shaper.smoothing_s = 0.0;
    c.shaper.deadband = Degrees(0.0);
    c.shaper.idle.enabled = false;
    c
}

/// What one cycle put on the servo bus, decoded: (instruction, params) per packet.
fn cycle(b: &mut Bridge, now_ms: u32) -> Vec<(u8, Vec<u8>)> {
    let mut bytes = Vec::new();
    b.cycle(now_ms, |p| bytes.extend_from_slice(p));
    let mut parser = Parser::new();
    let mut out = Vec::new();
    for &x in &bytes {
        if let Ok(Some(f)) = parser.feed(x) {
            out.push((f.instruction, parser.params(&f).to_vec()));
        }
    }
    out
}

/// The goal ticks of a cycle's Sync Write of Goal Position (116), if it sent one.
fn goals(packets: &[(u8, Vec<u8>)]) -> Option<[i32; 3]> {
    packets
        .iter()
        .find(|(i, p)| *i == ins::SYNC_WRITE && p[..2] == [116, 0])
        .map(|(_, p)| {
            core::array::from_fn(|k| {
                let r = &p[4 + 5 * k + 1..4 + 5 * k + 5];
                i32::from_le_bytes([r[0], r[1], r[2], r[3]])
            })
        })
}

/// Torque Enable written by a cycle's Sync Write (64), if any.
fn torque(packets: &[(u8, Vec<u8>)]) -> Option<u8> {
    packets
        .iter()
        .find(|(i, p)| *i == ins::SYNC_WRITE && p[..2] == [64, 0])
        .map(|(_, p)| p[5])
}

/// The three servos answer a Sync Read with these positions (and `error` from roll).
fn answer(b: &mut Bridge, ticks: [i32; 3], roll_error: u8, now_ms: u32) {
    for (id, (t, e)) in [2u8, 1, 3].iter().zip(ticks.iter().zip([0, 0, roll_error])) {
        let mut out = [0u8; 32];
        let mut scratch = [0u8; 8];
        let data = t.to_le_bytes();
        let d: &[u8] = if e & 0x7F == 0 { &data } else { &[] };
        let n = encode_status(&mut out, *id, e, d, &mut scratch).expect("status");
        for &x in &out[..n] {
            b.servo_byte(x, now_ms);
        }
    }
}

/// A cycle whose Sync Read the servos answer, as if each were where it was last sent (its
/// goal this cycle, else 2048). Returns the cycle's packets.
fn answered(b: &mut Bridge, now_ms: u32) -> Vec<(u8, Vec<u8>)> {
    let p = cycle(b, now_ms);
    let at = goals(&p).unwrap_or([2048; 3]);
    answer(b, at, 0, now_ms + 1);
    p
}

/// A setpoint at neutral from the host, then an [`answered`] cycle.
fn fed(b: &mut Bridge, h: &mut Host, now_ms: u32) -> Vec<(u8, Vec<u8>)> {
    h.setpoint(b, [0.0; 3], now_ms);
    answered(b, now_ms)
}

/// A configured, started bridge at rest at 2048 ticks (0°) on every joint, at 1000 ms.
fn running() -> (Bridge, Host) {
    let mut b = Bridge::new();
    let mut h = Host { seq: 0 };
    h.send(&mut b, ToBridge::Config(config()), 0);
    assert_eq!(b.state(), State::Ready);
    cycle(&mut b, 990);
    answer(&mut b, [2048; 3], 0, 995);
    h.send(&mut b, ToBridge::Start, 1000);
    assert_eq!(b.state(), State::Running);
    (b, h)
}

#[test]
fn the_on_target_scenarios_pass_on_the_host_too() {
    for (name, scenario) in crate::selftest::ALL {
        scenario().unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}

/// The e-manual's own Sync Read example (Protocol 2.0, "Sync Read": Present Position of IDs 1
/// and 2), byte for byte: the bridge reads its two status packets as the e-manual says (166 and
/// 2079 ticks).
#[test]
fn the_e_manuals_sync_read_replies_are_read_as_it_says() {
    let replies = [
        0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x08, 0x00, 0x55, 0x00, 0xA6, 0x00, 0x00, 0x00, 0x8C, 0xC0,
        0xFF, 0xFF, 0xFD, 0x00, 0x02, 0x08, 0x00, 0x55, 0x00, 0x1F, 0x08, 0x00, 0x00, 0xBA, 0xBE,
    ];
    let mut r = servos::Replies::default();
    let got: Vec<Reply> = replies
        .iter()
        .filter_map(|&b| r.push([1, 2, 3], b))
        .collect();
    let present = |joint, t| Reply::Present {
        joint,
        ticks: Ticks(t),
        alert: false,
        health: None,
    };
    assert_eq!(got, [present(0, 166), present(1, 2079)]);
    assert_eq!(r.damaged, 0);
}

#[test]
fn nothing_moves_before_a_valid_configuration_and_start() {
    let mut b = Bridge::new();
    let mut h = Host { seq: 0 };
    h.send(&mut b, ToBridge::Start, 0);
    assert!(
        cycle(&mut b, 10).is_empty(),
        "unconfigured: no packet at all"
    );
    let mut bad = config();
    bad.shaper.joints[0].max = Degrees(-40.0);
    h.send(&mut b, ToBridge::Config(bad), 20);
    assert_eq!(
        b.state(),
        State::Unconfigured,
        "an invalid config is refused"
    );
    h.send(&mut b, ToBridge::Config(config()), 30);
    h.send(&mut b, ToBridge::Start, 40);
    assert_eq!(
        b.state(),
        State::Ready,
        "no start before the present positions are known"
    );
    let p = cycle(&mut b, 50);
    assert!(goals(&p).is_none() && torque(&p).is_none());
    assert!(p.iter().any(|(i, _)| *i == ins::SYNC_READ));
}

#[test]
fn it_starts_where_the_head_is_then_torque_on_and_follows_within_the_limits() {
    let (mut b, mut h) = running();
    let first = cycle(&mut b, 1010);
    assert_eq!(goals(&first), Some([2048; 3]), "goals := present first");
    assert_eq!(torque(&first), Some(1), "then torque on");
    // The host asks for far beyond every limit: the bridge's shaper holds them.
    let mut max_pitch = 0;
    for k in 0..300u32 {
        let now = 1020 + 10 * k;
        h.setpoint(&mut b, [90.0, -170.0, f32::NAN], now);
        let g = goals(&answered(&mut b, now)).expect("goals every cycle");
        max_pitch = max_pitch.max(g[0]);
        // ±25° pitch = ±284 ticks, ±60° yaw = ±683, ±20° roll = ±228 around 2048.
        assert!((2048 - 285..=2048 + 285).contains(&g[0]), "{g:?}");
        assert!((2048 - 683..=2048 + 683).contains(&g[1]), "{g:?}");
        assert!((2048 - 228..=2048 + 228).contains(&g[2]), "{g:?}");
    }
    assert!(max_pitch >= 2048 + 280, "it went to the limit: {max_pitch}");
}

#[test]
fn a_silent_host_makes_it_ease_to_neutral_then_go_limp_and_say_why() {
    let (mut b, mut h) = running();
    for k in 0..50u32 {
        let now = 1010 + 10 * k;
        h.setpoint(&mut b, [20.0, 40.0, 10.0], now);
        answered(&mut b, now);
    }
    // The host goes silent at 1500 ms; the watchdog allows 100 ms.
    let mut went_limp = None;
    let mut last = [0; 3];
    for k in 0..200u32 {
        let now = 1510 + 10 * k;
        let p = answered(&mut b, now);
        if let Some(g) = goals(&p) {
            last = g;
        }
        if torque(&p) == Some(0) {
            went_limp = Some(now);
            break;
        }
        if now <= 1600 {
            assert_eq!(b.state(), State::Running, "within the watchdog at {now}");
        }
    }
    assert_eq!(b.state(), State::Limp(Reason::HostSilent));
    let at = went_limp.expect("torque off after easing out");
    assert!(
        (1600..=1600 + 1500 + 30).contains(&at),
        "eased out within ease_s: {at}"
    );
    assert_eq!(last, [2048; 3], "at neutral before going limp");
    let mut out = [0u8; MAX_FRAME];
    let n = b.host_frame(at, &mut out).expect("telemetry due");
    let mut rx = Receiver::<ToHost>::new();
    let msg = out[..n].iter().find_map(|&x| rx.push(x)).expect("a frame");
    match msg.1 {
        ToHost::Telemetry(t) => {
            assert!(t.watchdog_fired);
            assert_eq!(t.eased_out, Some(Reason::HostSilent));
        }
        other => panic!("telemetry, got {other:?}"),
    }
    // Back: a new Start from where the head is clears it.
    answer(&mut b, [2048; 3], 0, at + 5);
    h.send(&mut b, ToBridge::Start, at + 10);
    assert_eq!(b.state(), State::Running);
}

#[test]
fn a_servo_that_refuses_makes_the_others_ease_out_and_is_left_alone() {
    let (mut b, mut h) = running();
    for k in 0..30 {
        h.setpoint(&mut b, [10.0, 20.0, 5.0], 1010 + 10 * k);
        answered(&mut b, 1010 + 10 * k);
    }
    h.setpoint(&mut b, [10.0, 20.0, 5.0], 1310);
    answer(&mut b, [2048; 3], 0x07, 1311);
    assert_eq!(
        b.state(),
        State::EasingOut(Reason::ServoRefused { joint: 2, code: 7 })
    );
    // From then on the goals and the final torque off go to pitch (ID 2) and yaw (ID 1) only,
    // as the host's own loop leaves a failed servo alone.
    let ids_of = |p: &[(u8, Vec<u8>)], address: u8| -> Option<Vec<u8>> {
        let (_, q) = p
            .iter()
            .find(|(i, q)| *i == ins::SYNC_WRITE && q[..2] == [address, 0])?;
        let size = usize::from(q[2]);
        Some(q[4..].chunks(1 + size).map(|c| c[0]).collect())
    };
    let mut limp = None;
    for k in 0..300u32 {
        let now = 1320 + 10 * k;
        let p = cycle(&mut b, now);
        answer(&mut b, [2048; 3], 0, now + 1);
        if let Some(ids) = ids_of(&p, 116) {
            assert_eq!(ids, [2, 1], "goals at {now}");
        }
        if let Some(ids) = ids_of(&p, 64) {
            limp = Some(ids);
            break;
        }
    }
    assert_eq!(limp.expect("torque off after the ease"), [2, 1]);
    assert_eq!(
        b.state(),
        State::Limp(Reason::ServoRefused { joint: 2, code: 7 })
    );
}

/// Sync Reads a cycle sent: (address, length).
fn reads(packets: &[(u8, Vec<u8>)]) -> Vec<(u16, u16)> {
    packets
        .iter()
        .filter(|(i, _)| *i == ins::SYNC_READ)
        .map(|(_, p)| {
            (
                u16::from_le_bytes([p[0], p[1]]),
                u16::from_le_bytes([p[2], p[3]]),
            )
        })
        .collect()
}

/// One servo's status reply with `data`, to the bridge.
fn reply(b: &mut Bridge, id: u8, error: u8, data: &[u8], now_ms: u32) {
    let mut out = [0u8; 64];
    let mut scratch = [0u8; 32];
    let n = encode_status(&mut out, id, error, data, &mut scratch).expect("status");
    for &x in &out[..n] {
        b.servo_byte(x, now_ms);
    }
}

/// The telemetry frame due at `now_ms`.
fn telemetry_at(b: &mut Bridge, now_ms: u32) -> Telemetry {
    let mut out = [0u8; MAX_FRAME];
    let n = b.host_frame(now_ms, &mut out).expect("telemetry due");
    let mut rx = Receiver::<ToHost>::new();
    match out[..n]
        .iter()
        .find_map(|&x| rx.push(x))
        .expect("a frame")
        .1
    {
        ToHost::Telemetry(t) => t,
        other => panic!("telemetry, got {other:?}"),
    }
}

#[test]
fn start_clears_then_arms_the_bus_watchdog_before_goals_and_torque() {
    let (mut b, _) = running();
    let p = cycle(&mut b, 1010);
    let writes: Vec<(u16, u8)> = p
        .iter()
        .filter(|(i, _)| *i == ins::SYNC_WRITE)
        .map(|(_, q)| (u16::from_le_bytes([q[0], q[1]]), q[5]))
        .collect();
    // 98 Bus Watchdog: 0 (clears a fired one), then 100 ms / 20; goals := present; torque on;
    // then the cycle's shaped goals.
    assert_eq!(
        writes[..4],
        [(98, 0), (98, 5), (116, 0x00), (64, 1)],
        "{writes:?}"
    );
    assert_eq!(writes[4].0, 116);
    // Only at start.
    assert!(
        reads(&cycle(&mut b, 1020)).len() == 1,
        "one Sync Read per cycle"
    );
}

#[test]
fn setpoints_pace_the_cycles_and_its_own_clock_takes_over_when_they_stop() {
    let (mut b, mut h) = running();
    let setpoint = |h: &mut Host, b: &mut Bridge, now| h.setpoint(b, [1.0; 3], now);
    answered(&mut b, 1000);
    // A setpoint 3 ms after a cycle waits for half a period; one 5 ms after goes out at once.
    setpoint(&mut h, &mut b, 1003);
    assert!(!b.due(1004));
    assert!(b.due(1005));
    answered(&mut b, 1005);
    // While the host paces, a late setpoint is waited for up to half a period more.
    setpoint(&mut h, &mut b, 1015);
    answered(&mut b, 1015);
    assert!(!b.due(1025) && !b.due(1029));
    assert!(b.due(1030));
    answered(&mut b, 1030);
    // The host gone for over two periods: the bridge's own period.
    assert!(!b.due(1039));
    assert!(b.due(1040));
    // Half duplex: while the servos owe replies to the last read, nothing goes out, for up
    // to 8 ms; then the cycle runs and counts them as missed.
    cycle(&mut b, 1040);
    setpoint(&mut h, &mut b, 1045);
    assert!(
        !b.due(1046),
        "a setpoint, half a period gone, but replies owed"
    );
    reply(&mut b, 2, 0, &2048i32.to_le_bytes(), 1046);
    assert!(!b.due(1047), "two replies still owed");
    assert!(b.due(1048), "the replies' time is up");
}

#[test]
fn damaged_and_replayed_frames_are_not_acted_on() {
    let (mut b, _) = running();
    cycle(&mut b, 1010);
    // A Stop with a broken CRC, then a replayed old frame (sequence 1): nothing happens.
    let mut out = [0u8; MAX_FRAME];
    let n = encode(10, &ToBridge::Stop, &mut out).expect("encode");
    out[1] ^= 0x10;
    for &x in &out[..n] {
        b.host_byte(x, 1015);
    }
    let n = encode(1, &ToBridge::TorqueOff, &mut out).expect("encode");
    for &x in &out[..n] {
        b.host_byte(x, 1016);
    }
    assert_eq!(b.state(), State::Running);
    let d = b.rx.dropped;
    assert_eq!((d.damaged, d.stale), (1, 1));
}

#[test]
fn hello_is_answered_with_the_link_version() {
    let mut b = Bridge::new();
    let mut h = Host { seq: 0 };
    h.send(
        &mut b,
        ToBridge::Hello {
            version: link::VERSION,
        },
        0,
    );
    let mut out = [0u8; MAX_FRAME];
    let n = b.host_frame(1, &mut out).expect("hello");
    let mut rx = Receiver::<ToHost>::new();
    let (_, msg) = out[..n].iter().find_map(|&x| rx.push(x)).expect("frame");
    assert_eq!(
        msg,
        ToHost::Hello {
            version: link::VERSION
        }
    );
    assert!(
        b.host_frame(2, &mut out).is_none(),
        "no telemetry unconfigured"
    );
}

mod runner {
    use super::*;
    use crate::board::{Board, Runner};
    use core::cell::RefCell;
    use std::collections::VecDeque;
    use std::rc::Rc;

    #[derive(Debug, Clone, Copy, PartialEq)]
    enum Event {
        Pin(bool),
        ServoWrite,
        ServoFlush,
    }

    type Log = Rc<RefCell<Vec<Event>>>;

    /// A UART: bytes to receive, bytes sent; servo writes are logged; a transmitter that is
    /// not ready takes nothing.
    struct Port {
        rx: VecDeque<u8>,
        tx: Vec<u8>,
        log: Option<Log>,
        tx_ready: bool,
    }
    impl embedded_io::WriteReady for Port {
        fn write_ready(&mut self) -> Result<bool, Self::Error> {
            Ok(self.tx_ready)
        }
    }

    impl embedded_io::ErrorType for Port {
        type Error = core::convert::Infallible;
    }
    impl embedded_io::Read for Port {
        fn read(&mut self, buf: &mut [u8]) -> Result<usize, Self::Error> {
            let n = buf.len().min(self.rx.len());
            for b in buf.iter_mut().take(n) {
                *b = self.rx.pop_front().expect("byte");
            }
            Ok(n)
        }
    }
    impl embedded_io::ReadReady for Port {
        fn read_ready(&mut self) -> Result<bool, Self::Error> {
            Ok(!self.rx.is_empty())
        }
    }
    impl embedded_io::Write for Port {
        fn write(&mut self, buf: &[u8]) -> Result<usize, Self::Error> {
            if let Some(l) = &self.log {
                l.borrow_mut().push(Event::ServoWrite);
            }
            self.tx.extend_from_slice(buf);
            Ok(buf.len())
        }
        fn flush(&mut self) -> Result<(), Self::Error> {
            if let Some(l) = &self.log {
                l.borrow_mut().push(Event::ServoFlush);
            }
            Ok(())
        }
    }

    struct Pin(Log);
    impl embedded_hal::digital::ErrorType for Pin {
        type Error = core::convert::Infallible;
    }
    impl embedded_hal::digital::OutputPin for Pin {
        fn set_low(&mut self) -> Result<(), Self::Error> {
            self.0.borrow_mut().push(Event::Pin(false));
            Ok(())
        }
        fn set_high(&mut self) -> Result<(), Self::Error> {
            self.0.borrow_mut().push(Event::Pin(true));
            Ok(())
        }
    }

    /// How many Sync Reads these bytes on the servo bus hold.
    fn sync_reads(bytes: &[u8]) -> usize {
        let mut p = Parser::new();
        bytes
            .iter()
            .filter_map(|&b| p.feed(b).ok().flatten())
            .filter(|f| f.instruction == ins::SYNC_READ)
            .count()
    }

    fn port(log: Option<Log>) -> Port {
        Port {
            rx: VecDeque::new(),
            tx: Vec::new(),
            log,
            tx_ready: true,
        }
    }

    #[test]
    fn the_loop_routes_the_ports_and_turns_the_bus_around_for_each_cycle() {
        let log: Log = Rc::default();
        let mut r = Runner::new(Board {
            host: port(None),
            servos: port(Some(Rc::clone(&log))),
            direction: Pin(Rc::clone(&log)),
        });
        let mut out = [0u8; MAX_FRAME];
        let mut seq = 0;
        for msg in [
            ToBridge::Hello {
                version: link::VERSION,
            },
            ToBridge::Config(config()),
        ] {
            seq += 1;
            let n = encode(seq, &msg, &mut out).expect("encode");
            r.board.host.rx.extend(&out[..n]);
        }
        r.poll(0);
        // The bus set to receive at start; then one cycle: high, its packets, flushed, low.
        let events = log.borrow().clone();
        assert_eq!(events.first(), Some(&Event::Pin(false)));
        let cycle = &events[1..];
        assert_eq!(cycle.first(), Some(&Event::Pin(true)));
        assert_eq!(
            &cycle[cycle.len() - 2..],
            [Event::ServoFlush, Event::Pin(false)]
        );
        assert!(
            cycle[1..cycle.len() - 2]
                .iter()
                .all(|e| *e == Event::ServoWrite)
        );
        // The Sync Read went out; the Hello's answer went to the host.
        let reads = sync_reads(&r.board.servos.tx);
        assert_eq!(reads, 1);
        let mut rx = Receiver::<ToHost>::new();
        let first = r.board.host.tx.iter().find_map(|&b| rx.push(b));
        assert_eq!(
            first.map(|(_, m)| m),
            Some(ToHost::Hello {
                version: link::VERSION
            })
        );
        // Not due again before its period.
        r.poll(5);
        assert_eq!(log.borrow().len(), events.len());
        r.poll(10);
        assert!(log.borrow().len() > events.len());
        assert_eq!(r.errors, crate::board::PortErrors::default());
    }

    #[test]
    fn a_host_that_stops_reading_never_holds_up_the_servos() {
        let mut r = Runner::new(Board {
            host: port(None),
            servos: port(None),
            direction: NoPin,
        });
        let mut out = [0u8; MAX_FRAME];
        let n = encode(1, &ToBridge::Config(config()), &mut out).expect("encode");
        r.board.host.rx.extend(&out[..n]);
        r.board.host.tx_ready = false;
        for k in 0..100u32 {
            r.poll(10 * k);
        }
        assert!(
            r.board.host.tx.is_empty(),
            "nothing forced onto a stalled link"
        );
        let reads = sync_reads(&r.board.servos.tx);
        assert_eq!(reads, 100, "a cycle every period all the same");
        // The link drains again: whole frames come, the first one whole.
        r.board.host.tx_ready = true;
        r.poll(1000);
        let mut rx = Receiver::<ToHost>::new();
        let frames = r.board.host.tx.iter().filter_map(|&b| rx.push(b)).count();
        assert_eq!((frames, rx.dropped.damaged), (1, 0));
    }

    struct NoPin;
    impl embedded_hal::digital::ErrorType for NoPin {
        type Error = core::convert::Infallible;
    }
    impl embedded_hal::digital::OutputPin for NoPin {
        fn set_low(&mut self) -> Result<(), Self::Error> {
            Ok(())
        }
        fn set_high(&mut self) -> Result<(), Self::Error> {
            Ok(())
        }
    }
}
