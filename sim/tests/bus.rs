//! Three simulated servos on one bus answer in the order real servos do.

use nod_core::protocol::{Parser, encode, instruction as ins};
use nod_core::servo::Model;
use nod_sim::bus::Bus;
use nod_sim::servo::Servo;

fn packet(id: u8, inst: u8, params: &[u8]) -> Vec<u8> {
    let mut out = [0u8; 256];
    let n = encode(&mut out, id, inst, params).expect("encode");
    out[..n].to_vec()
}

/// Sends `bytes`; returns (replying ID, data after the error byte) for each reply.
fn send(bus: &mut Bus, bytes: &[u8]) -> Vec<(u8, Vec<u8>)> {
    let mut reply = Vec::new();
    bus.receive(bytes, &mut reply);
    let mut p = Parser::new();
    let mut out = Vec::new();
    for &b in &reply {
        if let Ok(Some(f)) = p.feed(b) {
            out.push((f.id, p.params(&f)[1..].to_vec()));
        }
    }
    out
}

fn head() -> Bus {
    Bus::new(vec![
        Servo::new(Model::Xm430W350, 3),
        Servo::new(Model::Xm430W350, 1),
        Servo::new(Model::Xl330M288, 2),
    ])
}

#[test]
fn broadcast_ping_answers_in_id_order() {
    let mut bus = head();
    let ids: Vec<u8> = send(&mut bus, &packet(0xFE, ins::PING, &[]))
        .iter()
        .map(|r| r.0)
        .collect();
    assert_eq!(ids, [1, 2, 3]);
}

#[test]
fn sync_write_then_sync_read_in_the_requested_order() {
    let mut bus = head();
    for id in [1, 2, 3] {
        send(&mut bus, &packet(id, ins::WRITE, &[64, 0, 1]));
    }
    let goals = [
        1u8, 0x00, 0x08, 0, 0, 2, 0x10, 0x08, 0, 0, 3, 0x20, 0x08, 0, 0,
    ];
    let mut params = vec![116, 0, 4, 0];
    params.extend(goals);
    assert!(send(&mut bus, &packet(0xFE, ins::SYNC_WRITE, &params)).is_empty());
    let replies = send(
        &mut bus,
        &packet(0xFE, ins::SYNC_READ, &[116, 0, 4, 0, 3, 1, 2]),
    );
    assert_eq!(replies.iter().map(|r| r.0).collect::<Vec<_>>(), [3, 1, 2]);
    assert_eq!(replies[0].1, [0x20, 0x08, 0, 0]);
    // Without profiles the servos step to their goals on the next tick.
    bus.tick(0.01);
    assert_eq!(bus.servo(2).expect("servo 2").get(132), 0x0810);
}

#[test]
fn garbage_and_damaged_packets_are_skipped() {
    let mut bus = head();
    let mut bytes = vec![0x00, 0xFF, 0x13, 0xFF, 0xFF, 0xFD];
    let mut bad = packet(1, ins::PING, &[]);
    bad[8] ^= 0xFF;
    bytes.extend(bad);
    bytes.extend(packet(2, ins::PING, &[]));
    let replies = send(&mut bus, &bytes);
    assert_eq!(replies.iter().map(|r| r.0).collect::<Vec<_>>(), [2]);
    assert!(bus.rejected >= 1);
}

#[test]
fn servos_sharing_an_id_garble_each_others_replies() {
    // Both act on a unicast write; their replies collide (no valid packet comes back).
    let mut bus = Bus::new(vec![
        Servo::new(Model::Xm430W350, 1),
        Servo::new(Model::Xm430W350, 1),
        Servo::new(Model::Xm430W350, 2),
    ]);
    assert!(send(&mut bus, &packet(1, ins::PING, &[])).is_empty());
    assert!(send(&mut bus, &packet(1, ins::WRITE, &[65, 0, 1])).is_empty());
    assert_eq!(bus.servo(1).map(|s| s.get(65)), Some(1));
    let ids: Vec<u8> = send(&mut bus, &packet(0xFE, ins::PING, &[]))
        .iter()
        .map(|r| r.0)
        .collect();
    assert_eq!(ids, vec![2], "only the servo with its own ID is heard");
}

#[test]
fn fast_bulk_read_joins_every_listed_servos_block_in_one_packet() {
    let mut bus = head();
    let mut reply = Vec::new();
    // ID 1: Present Position (4 bytes); ID 3: Present Temperature (1 byte).
    bus.receive(
        &packet(
            0xFE,
            ins::FAST_BULK_READ,
            &[1, 132, 0, 4, 0, 3, 146, 0, 1, 0],
        ),
        &mut reply,
    );
    let mut p = Parser::new();
    let frames: Vec<_> = reply
        .iter()
        .filter_map(|&b| p.feed(b).ok().flatten())
        .collect();
    assert_eq!(frames.len(), 1, "one packet");
    let d = p.params(&frames[0]).to_vec();
    // error, id, 4 bytes, crc (2) | error, id, 1 byte (its crc is the packet's).
    assert_eq!((d[0], d[1]), (0, 1));
    assert_eq!(i32::from_le_bytes([d[2], d[3], d[4], d[5]]), 2048);
    assert_eq!((d[8], d[9], d[10]), (0, 3, 30));
}
