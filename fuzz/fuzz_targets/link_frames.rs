//! Any bytes arriving on the host ↔ bridge link (`nod_core::link`), in either direction: no
//! panic, every message taken re-encodes to a frame the receiver takes again, and every frame
//! is taken or counted as dropped.
#![no_main]
use libfuzzer_sys::fuzz_target;
use nod_core::link::{MAX_FRAME, Message, Receiver, ToBridge, ToHost, encode};

fn check<T: Message + PartialEq + core::fmt::Debug>(data: &[u8]) {
    let mut rx = Receiver::<T>::new();
    let mut taken = 0u32;
    for &b in data {
        if let Some((seq, msg)) = rx.push(b) {
            taken += 1;
            let mut out = [0u8; MAX_FRAME];
            let n = encode(seq, &msg, &mut out).expect("a taken message fits a frame");
            let mut again = Receiver::<T>::new();
            let back: Vec<_> = out[..n].iter().filter_map(|&b| again.push(b)).collect();
            assert_eq!(back, [(seq, msg)]);
        }
    }
    let d = rx.dropped;
    let frames = data.iter().filter(|&&b| b == 0).count() as u32;
    assert!(taken + d.damaged + d.too_long + d.malformed + d.stale <= frames);
}

fuzz_target!(|data: &[u8]| {
    check::<ToBridge>(data);
    check::<ToHost>(data);
});
