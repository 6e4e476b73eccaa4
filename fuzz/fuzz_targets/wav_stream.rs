//! Any bytes as a speech stream (`nod speak -`): a WAV stream's header, then its data cut
//! into pieces of the sizes the first byte picks, as a pipe delivers them. A clear error or
//! finite samples, and the pieces decode to exactly what the whole decodes to.
#![no_main]
use libfuzzer_sys::fuzz_target;
use nod::audio::stream::{Decoder, read_wav_header};

fuzz_target!(|data: &[u8]| {
    let Some((&cut, rest)) = data.split_first() else {
        return;
    };
    let mut r = rest;
    let Ok(spec) = read_wav_header(&mut r) else {
        return;
    };
    let mut whole = Vec::new();
    let whole_ok = Decoder::new(spec).push(r, &mut whole).is_ok();
    let mut pieces = Vec::new();
    let mut d = Decoder::new(spec);
    let mut pieces_ok = true;
    for piece in r.chunks(usize::from(cut) % 7 + 1) {
        if d.push(piece, &mut pieces).is_err() {
            pieces_ok = false;
            break;
        }
    }
    assert_eq!(whole_ok, pieces_ok, "{spec:?}: the cut changed the verdict");
    if whole_ok {
        assert_eq!(whole.len(), pieces.len(), "{spec:?}");
        for (a, b) in whole.iter().zip(&pieces) {
            assert!(
                a.is_finite() && a.to_bits() == b.to_bits(),
                "{spec:?}: {a} / {b}"
            );
        }
        // Frames: the data's whole frames (up to a declared length).
        let frame = spec.encoding.bytes() * usize::from(spec.channels);
        let bytes = spec.data_bytes.map_or(r.len(), |n| {
            r.len().min(usize::try_from(n).unwrap_or(usize::MAX))
        });
        assert_eq!(whole.len(), bytes / frame, "{spec:?}");
    }
});
