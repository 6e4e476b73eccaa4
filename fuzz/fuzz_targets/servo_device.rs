//! Any bytes sent to the simulated servos (the device side of the protocol): no panic, and
//! every reply they send is a well-formed status packet. The first byte chooses raw bytes or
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
    let mut parser = Parser::new();
    let mut frames = 0;
    for &b in &out {
        if let Ok(Some(f)) = parser.feed(b) {
            assert_eq!(f.instruction, instruction::STATUS);
            frames += 1;
        }
    }
    assert_eq!(frames, bus.reply_ends.len(), "every reply parses back");
});
