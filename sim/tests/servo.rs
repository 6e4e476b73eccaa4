//! The simulated servo answers as the e-manual says a real one does.

use nod_core::protocol::{Parser, encode, instruction as ins};
use nod_core::servo::Model;
use nod_sim::servo::{Servo, error};
use nod_sim::table::addr;

/// Sends one instruction to `servo`; returns (error byte, data) of each reply.
fn ask(servo: &mut Servo, id: u8, inst: u8, params: &[u8]) -> Vec<(u8, Vec<u8>)> {
    let mut bytes = [0u8; 512];
    let n = encode(&mut bytes, id, inst, params).expect("encode");
    let (mut p, mut reply) = (Parser::new(), Vec::new());
    let frame = bytes[..n]
        .iter()
        .find_map(|&b| p.feed(b).ok().flatten())
        .expect("frame");
    servo.handle(&frame, p.params(&frame), &mut reply);
    let mut q = Parser::new();
    let mut out = Vec::new();
    for &b in &reply {
        if let Ok(Some(f)) = q.feed(b) {
            let d = q.params(&f);
            out.push((d[0], d[1..].to_vec()));
        }
    }
    out
}

#[test]
fn ping_reports_the_real_model_number() {
    for (model, number) in [
        (Model::Xm430W350, 1020u16),
        (Model::Xl430W250, 1060),
        (Model::Xl330M288, 1200),
    ] {
        let mut s = Servo::new(model, 3);
        let r = ask(&mut s, 3, ins::PING, &[]);
        assert_eq!(
            r,
            vec![(0, vec![(number & 0xFF) as u8, (number >> 8) as u8, 48])]
        );
        assert_eq!(
            ask(&mut s, 0xFE, ins::PING, &[]).len(),
            1,
            "broadcast ping is answered"
        );
        assert!(
            ask(&mut s, 4, ins::PING, &[]).is_empty(),
            "other IDs are ignored"
        );
    }
}

#[test]
fn write_read_and_their_errors() {
    let mut s = Servo::new(Model::Xm430W350, 1);
    assert_eq!(
        ask(&mut s, 1, ins::WRITE, &[116, 0, 0x00, 0x08, 0, 0]),
        vec![(0, vec![])]
    );
    assert_eq!(
        ask(&mut s, 1, ins::READ, &[116, 0, 4, 0]),
        vec![(0, vec![0x00, 0x08, 0, 0])]
    );
    // Out of the position limits, read-only, part of an entry, undefined address, wrong
    // length, unknown instruction (Protocol 2.0 "Status Packet" error table).
    assert_eq!(
        ask(&mut s, 1, ins::WRITE, &[116, 0, 0x00, 0x10, 0, 0]),
        vec![(error::DATA_LIMIT, vec![])]
    );
    assert_eq!(
        ask(&mut s, 1, ins::WRITE, &[132, 0, 1, 0, 0, 0]),
        vec![(error::ACCESS, vec![])]
    );
    assert_eq!(
        ask(&mut s, 1, ins::WRITE, &[117, 0, 1]),
        vec![(error::DATA_LENGTH, vec![])]
    );
    assert_eq!(
        ask(&mut s, 1, ins::WRITE, &[150, 0, 1]),
        vec![(error::ACCESS, vec![])]
    );
    assert_eq!(
        ask(&mut s, 1, ins::READ, &[116, 0]),
        vec![(error::DATA_LENGTH, vec![])]
    );
    assert_eq!(
        ask(&mut s, 1, 0x77, &[]),
        vec![(error::INSTRUCTION, vec![])]
    );
}

#[test]
fn eeprom_is_locked_while_torque_is_on() {
    let mut s = Servo::new(Model::Xm430W350, 1);
    assert_eq!(
        ask(
            &mut s,
            1,
            ins::WRITE,
            &[addr::RETURN_DELAY_TIME as u8, 0, 0]
        ),
        vec![(0, vec![])]
    );
    assert_eq!(
        ask(&mut s, 1, ins::WRITE, &[addr::TORQUE_ENABLE as u8, 0, 1]),
        vec![(0, vec![])]
    );
    assert_eq!(
        ask(
            &mut s,
            1,
            ins::WRITE,
            &[addr::RETURN_DELAY_TIME as u8, 0, 10]
        ),
        vec![(error::ACCESS, vec![])]
    );
    assert_eq!(s.get(addr::RETURN_DELAY_TIME), 0);
}

#[test]
fn status_return_level_and_broadcast_rules() {
    let mut s = Servo::new(Model::Xm430W350, 1);
    ask(
        &mut s,
        1,
        ins::WRITE,
        &[addr::STATUS_RETURN_LEVEL as u8, 0, 1],
    );
    assert!(
        ask(&mut s, 1, ins::WRITE, &[65, 0, 1]).is_empty(),
        "level 1: no reply to writes"
    );
    assert_eq!(
        ask(&mut s, 1, ins::READ, &[65, 0, 1, 0]),
        vec![(0, vec![1])]
    );
    ask(
        &mut s,
        1,
        ins::WRITE,
        &[addr::STATUS_RETURN_LEVEL as u8, 0, 0],
    );
    assert!(
        ask(&mut s, 1, ins::READ, &[65, 0, 1, 0]).is_empty(),
        "level 0: only pings"
    );
    assert_eq!(ask(&mut s, 1, ins::PING, &[]).len(), 1);
    assert!(
        ask(&mut s, 0xFE, ins::WRITE, &[65, 0, 0]).is_empty(),
        "broadcast writes are silent"
    );
    assert_eq!(s.get(65), 0);
}

#[test]
fn registered_write_waits_for_action_and_sync_bulk_address_each_servo() {
    let mut s = Servo::new(Model::Xm430W350, 2);
    ask(&mut s, 2, ins::REG_WRITE, &[116, 0, 0x10, 0x08, 0, 0]);
    assert_eq!(
        (
            s.get(addr::GOAL_POSITION),
            s.get(addr::REGISTERED_INSTRUCTION)
        ),
        (0, 1)
    );
    assert!(ask(&mut s, 0xFE, ins::ACTION, &[]).is_empty());
    assert_eq!(
        (
            s.get(addr::GOAL_POSITION),
            s.get(addr::REGISTERED_INSTRUCTION)
        ),
        (0x0810, 0)
    );
    ask(
        &mut s,
        0xFE,
        ins::SYNC_WRITE,
        &[116, 0, 4, 0, 1, 1, 0, 0, 0, 2, 0x20, 0x08, 0, 0],
    );
    assert_eq!(s.get(addr::GOAL_POSITION), 0x0820);
    assert_eq!(
        ask(&mut s, 0xFE, ins::SYNC_READ, &[116, 0, 4, 0, 1, 2, 3]),
        vec![(0, vec![0x20, 0x08, 0, 0])]
    );
    assert!(ask(&mut s, 0xFE, ins::SYNC_READ, &[116, 0, 4, 0, 1, 3]).is_empty());
    ask(
        &mut s,
        0xFE,
        ins::BULK_WRITE,
        &[1, 65, 0, 1, 0, 1, 2, 65, 0, 1, 0, 1],
    );
    assert_eq!(
        ask(&mut s, 0xFE, ins::BULK_READ, &[2, 65, 0, 1, 0]),
        vec![(0, vec![1])]
    );
}

#[test]
fn hardware_errors_raise_the_alert_bit_until_reboot_and_factory_reset_restores_defaults() {
    let mut s = Servo::new(Model::Xl330M288, 5);
    s.set(addr::HARDWARE_ERROR_STATUS, 0x20);
    assert_eq!(ask(&mut s, 5, ins::PING, &[])[0].0, error::ALERT);
    assert_eq!(ask(&mut s, 5, ins::REBOOT, &[]), vec![(0, vec![])]);
    // Protocol 2.0 "Reboot": the servo restarts, deaf until it has booted.
    assert!(
        ask(&mut s, 5, ins::PING, &[]).is_empty(),
        "silent while booting"
    );
    s.tick(nod_sim::servo::BOOT_S);
    assert_eq!(ask(&mut s, 5, ins::PING, &[])[0].0, 0);
    ask(&mut s, 5, ins::WRITE, &[44, 0, 100, 0, 0, 0]);
    ask(&mut s, 5, ins::FACTORY_RESET, &[0x01]);
    assert_eq!((s.get(44), s.id()), (445, 5), "defaults back, ID kept");
}

#[test]
fn a_servo_with_a_profile_follows_the_trapezoid_to_its_goal() {
    let mut s = Servo::new(Model::Xm430W350, 1);
    // Profile Acceleration 20, Profile Velocity 100, torque on, goal 2048 → 3548.
    ask(
        &mut s,
        1,
        ins::WRITE,
        &[addr::PROFILE_ACCELERATION as u8, 0, 20, 0, 0, 0],
    );
    ask(
        &mut s,
        1,
        ins::WRITE,
        &[addr::PROFILE_VELOCITY as u8, 0, 100, 0, 0, 0],
    );
    ask(&mut s, 1, ins::WRITE, &[addr::TORQUE_ENABLE as u8, 0, 1]);
    ask(&mut s, 1, ins::WRITE, &[116, 0, 0xDC, 0x0D, 0, 0]);
    let mut positions = Vec::new();
    for _ in 0..2000 {
        s.tick(0.001);
        let r = ask(
            &mut s,
            1,
            ins::READ,
            &[addr::PRESENT_POSITION as u8, 0, 4, 0],
        );
        positions.push(i32::from_le_bytes(r[0].1[..4].try_into().expect("4 bytes")));
    }
    assert_eq!(*positions.last().expect("ticks"), 0x0DDC);
    assert_eq!(s.get(addr::MOVING), 0);
    // Velocity 100 units = 1563 ticks/s: the middle of the move is at full speed, and it takes
    // about 1500/1563 + 0.32 s.
    let mid = positions[700] - positions[600];
    assert!(
        (150..=160).contains(&mid),
        "ticks per 0.1 s at cruise: {mid}"
    );
    let arrive = positions
        .iter()
        .position(|&p| p == 0x0DDC)
        .expect("arrives");
    assert!((1200..1350).contains(&arrive), "arrived after {arrive} ms");
}

proptest::proptest! {
    #[test]
    fn any_instruction_and_parameters_are_handled_without_panicking(
        id in proptest::prelude::prop_oneof![proptest::prelude::Just(1u8), proptest::prelude::Just(0xFE), 0u8..0xFD],
        inst in proptest::prelude::any::<u8>(),
        params in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..200),
    ) {
        let mut s = Servo::new(Model::Xm430W350, 1);
        let replies = ask(&mut s, id, inst, &params);
        proptest::prop_assert!(replies.len() <= 1);
        proptest::prop_assert_eq!(s.get(addr::MODEL_NUMBER), 1020, "read-only entries stay");
    }
}

#[test]
fn realtime_tick_counts_milliseconds_and_wraps_at_32767() {
    // e-manual "Realtime Tick (120)": 0 ~ 32,767 ms.
    let mut s = Servo::new(Model::Xm430W350, 1);
    for _ in 0..250 {
        s.tick(0.002);
    }
    assert_eq!(s.get(addr::REALTIME_TICK), 500);
    for _ in 0..16_384 {
        s.tick(0.002);
    }
    assert_eq!(s.get(addr::REALTIME_TICK), (500 + 32_768) % 32_768);
}

#[test]
fn clear_works_only_standing_still_and_with_its_key() {
    // Protocol 2.0 "Clear": option 0x01 then 0x44 0x58 0x4C 0x22; refused while moving.
    let mut s = Servo::new(Model::Xm430W350, 1);
    ask(&mut s, 1, ins::WRITE, &[addr::OPERATING_MODE as u8, 0, 4]);
    ask(&mut s, 1, ins::WRITE, &[addr::TORQUE_ENABLE as u8, 0, 1]);
    ask(&mut s, 1, ins::WRITE, &[112, 0, 50, 0, 0, 0]); // Profile Velocity
    ask(&mut s, 1, ins::WRITE, &[116, 0, 0x00, 0x30, 0, 0]); // 12288: three turns
    s.tick(0.01);
    let clear = [0x01, 0x44, 0x58, 0x4C, 0x22];
    assert_eq!(
        ask(&mut s, 1, ins::CLEAR, &clear),
        vec![(error::RESULT_FAIL, vec![])],
        "moving"
    );
    for _ in 0..4000 {
        s.tick(0.005);
    }
    assert_eq!(s.get(addr::PRESENT_POSITION), 12288);
    assert_eq!(
        ask(&mut s, 1, ins::CLEAR, &[0x01, 0, 0, 0, 0]),
        vec![(error::DATA_RANGE, vec![])],
        "wrong key"
    );
    assert_eq!(ask(&mut s, 1, ins::CLEAR, &clear), vec![(0, vec![])]);
    assert_eq!(s.get(addr::PRESENT_POSITION), 0);
    assert_eq!(
        s.get(addr::GOAL_POSITION),
        0,
        "the goal moves with it: no jump"
    );
    s.tick(0.01);
    assert_eq!(s.get(addr::PRESENT_POSITION), 0, "and stays cleared");
}
