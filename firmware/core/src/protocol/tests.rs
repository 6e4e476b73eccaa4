//! Golden vectors from the ROBOTIS e-manual, the official SDK's own bytes (fixture made by
//! `tests/fixtures/dynamixel/make_sdk_packets.py`), and properties of the parser.

use super::*;
use proptest::prelude::*;
use std::vec::Vec;

fn encoded(id: u8, inst: u8, params: &[u8]) -> Vec<u8> {
    let mut out = [0u8; 4096];
    let n = encode(&mut out, id, inst, params).expect("encode");
    out[..n].to_vec()
}

fn parse_all(bytes: &[u8]) -> Vec<(Frame, Vec<u8>)> {
    let mut p = Parser::new();
    let mut frames = Vec::new();
    for &b in bytes {
        if let Ok(Some(f)) = p.feed(b) {
            frames.push((f, p.params(&f).to_vec()));
        }
    }
    frames
}

#[test]
fn e_manual_golden_vectors() {
    // Ping ID 1, ping broadcast, factory reset ID 1 (parameter 0x01).
    assert_eq!(
        encoded(1, instruction::PING, &[]),
        [0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x01, 0x19, 0x4E]
    );
    assert_eq!(
        encoded(0xFE, instruction::PING, &[]),
        [0xFF, 0xFF, 0xFD, 0x00, 0xFE, 0x03, 0x00, 0x01, 0x31, 0x42]
    );
    assert_eq!(
        encoded(1, instruction::FACTORY_RESET, &[0x01]),
        [
            0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x04, 0x00, 0x06, 0x01, 0xA1, 0xE6
        ]
    );
    // The ping reply of ID 1: model 0x0406, firmware 0x26.
    let pong = [
        0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x55, 0x00, 0x06, 0x04, 0x26, 0x65, 0x5D,
    ];
    let mut scratch = [0u8; 16];
    let mut out = [0u8; 32];
    let n = encode_status(&mut out, 1, 0, &[0x06, 0x04, 0x26], &mut scratch).expect("status");
    assert_eq!(&out[..n], pong);
    let frames = parse_all(&pong);
    assert_eq!(frames.len(), 1);
    assert_eq!(
        (frames[0].0.id, frames[0].0.instruction),
        (1, instruction::STATUS)
    );
    assert_eq!(frames[0].1, [0x00, 0x06, 0x04, 0x26]);
}

#[test]
fn matches_the_official_sdk_byte_for_byte() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/fixtures/dynamixel/sdk_packets.json"
    ))
    .expect("fixture");
    // A minimal reader for the fixture's flat integer arrays (no JSON crate in a no_std core).
    let cases: Vec<&str> = text.split("\"name\"").skip(1).collect();
    assert_eq!(cases.len(), 8);
    for case in cases {
        let field = |key: &str| -> Vec<u8> {
            let start = case.find(&std::format!("\"{key}\"")).expect("key");
            let rest = &case[start + key.len() + 3..];
            let rest = rest.trim_start();
            if let Some(list) = rest.strip_prefix('[') {
                let end = list.find(']').expect("list end");
                list[..end]
                    .split(',')
                    .filter(|s| !s.trim().is_empty())
                    .map(|s| s.trim().parse().expect("byte"))
                    .collect()
            } else {
                let end = rest
                    .find(|c: char| !c.is_ascii_digit())
                    .expect("number end");
                std::vec![rest[..end].parse().expect("number")]
            }
        };
        let (id, inst, params, sdk) = (
            field("id")[0],
            field("instruction")[0],
            field("params"),
            field("bytes"),
        );
        assert_eq!(
            encoded(id, inst, &params),
            sdk,
            "{}",
            &case[..40.min(case.len())]
        );
        let frames = parse_all(&sdk);
        assert_eq!(frames.len(), 1);
        assert_eq!(
            (frames[0].0.id, frames[0].0.instruction, &frames[0].1),
            (id, inst, &params)
        );
    }
}

#[test]
fn byte_stuffing_follows_the_e_manual_rule() {
    // FF FF FD inside the parameters gains an FD; the parser removes it again.
    let params = [0xAA, 0xFF, 0xFF, 0xFD, 0x01, 0xFF, 0xFF, 0xFD];
    let bytes = encoded(3, instruction::WRITE, &params);
    let body = &bytes[7..bytes.len() - 2];
    assert_eq!(
        body,
        [
            0x03, 0xAA, 0xFF, 0xFF, 0xFD, 0xFD, 0x01, 0xFF, 0xFF, 0xFD, 0xFD
        ]
    );
    assert_eq!(
        u16::from_le_bytes([bytes[5], bytes[6]]) as usize,
        body.len() + 2
    );
    assert_eq!(parse_all(&bytes)[0].1, params);
}

#[test]
fn a_damaged_packet_is_refused_and_the_next_one_found() {
    let mut bytes = encoded(1, instruction::PING, &[]);
    bytes[8] ^= 0x01;
    let mut p = Parser::new();
    let errors: Vec<_> = bytes.iter().filter_map(|&b| p.feed(b).err()).collect();
    assert!(matches!(errors[..], [ParseError::Crc { .. }]));
    let good = encoded(2, instruction::READ, &[132, 0, 4, 0]);
    let found: Vec<_> = good
        .iter()
        .filter_map(|&b| p.feed(b).ok().flatten())
        .collect();
    assert_eq!(found.len(), 1);
    assert_eq!(found[0].id, 2);
}

proptest! {
    #[test]
    fn never_panics_and_finds_the_packet_after_any_garbage(
        garbage in prop::collection::vec(any::<u8>(), 0..300),
        id in 0u8..0xFD,
        inst in any::<u8>(),
        params in prop::collection::vec(any::<u8>(), 0..64),
    ) {
        let packet = encoded(id, inst, &params);
        let mut stream = garbage.clone();
        stream.extend(&packet);
        let frames = parse_all(&stream);
        // Garbage can contain packets of its own, but the last frame is ours.
        let (f, p) = frames.last().expect("a frame");
        prop_assert_eq!((f.id, f.instruction, p.as_slice()), (id, inst, params.as_slice()));
    }

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..2000)) {
        let mut p = Parser::new();
        for b in bytes {
            let _ = p.feed(b);
        }
    }
}

#[test]
fn the_crc_continues_across_chunks_as_over_the_whole() {
    let ping = [0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x01];
    assert_eq!(crc16(0, &ping), 0x4E19, "the e-manual's ping example");
    for split in 0..=ping.len() {
        let (a, b) = ping.split_at(split);
        assert_eq!(crc16(crc16(0, a), b), 0x4E19, "split at {split}");
    }
}
