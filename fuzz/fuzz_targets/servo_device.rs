//! Any bytes sent to the simulated servos (the device side of the protocol): no panic, and
//! every reply they send is a well-formed status packet from the servo that sent it. The first byte chooses raw bytes or
//! packets built with a valid CRC from the rest (so instructions reach the servos' logic).
#![no_main]
mod packets;
use libfuzzer_sys::fuzz_target;
use nod_core::protocol::{Parser, instruction};
use nod_core::servo::Model;
use nod_sim::bus::Bus;
use nod_sim::servo::Servo;

fuzz_target!(|data: &[u8]| {
    let mut bus = Bus::new(vec![
        Servo::new(Model::Xm430W350, 1),
        Servo::new(Model::Xm430W350, 2),
        Servo::new(Model::Xl430W250, 3),
    ]);
    let Some((mode, bytes)) = packets::input_bytes(data) else {
        return;
    };
    let mut out = Vec::new();
    for chunk in bytes.chunks(usize::from(mode >> 1).max(1)) {
        bus.receive(chunk, &mut out);
        bus.tick(0.001);
    }
    // Each reply on its own is one well-formed status packet from the servo that sent it. A
    // Fast Sync Read reply (from the broadcast ID) is left out: as on real servos it is not
    // byte-stuffed, so a general parser need not read it. So are inputs that gave two servos
    // one ID: their replies collide into garbage on purpose (seeds/duplicate_ids_collide.bin).
    if bus.collisions > 0 {
        return;
    }
    let mut start = 0;
    for &(id, end) in &bus.reply_ends {
        let reply = &out[start..end];
        start = end;
        if id == nod_core::protocol::BROADCAST_ID {
            continue;
        }
        let mut parser = Parser::new();
        let frames: Vec<_> = reply
            .iter()
            .filter_map(|&b| parser.feed(b).ok().flatten())
            .collect();
        assert_eq!(frames.len(), 1, "reply {reply:02X?}");
        assert_eq!(
            (frames[0].id, frames[0].instruction),
            (id, instruction::STATUS)
        );
    }
});
