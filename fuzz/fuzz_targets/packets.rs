//! Fuzzer input read as packets to encode with a valid CRC, so mutations reach past the
//! checksum: records of `[id, instruction, length, params…]`, with an occasional raw byte run.

/// Encodes `data`'s records as instruction packets (or raw bytes, for a record whose
/// instruction is 0xFF) into `out`.
pub fn packets(data: &[u8], out: &mut Vec<u8>) {
    let mut rest = data;
    let mut buf = [0u8; 600];
    while let [id, instruction, len, tail @ ..] = rest {
        let n = usize::from(*len).min(tail.len()).min(255);
        let (params, next) = tail.split_at(n);
        if *instruction == 0xFF {
            out.extend_from_slice(params);
        } else if let Ok(m) = nod_core::protocol::encode(&mut buf, *id, *instruction, params) {
            out.extend_from_slice(&buf[..m]);
        }
        rest = next;
    }
}

/// The bytes a fuzzer input stands for: its first byte is the mode (even: the rest as raw
/// bytes; odd: the rest as [`packets`] records) and is returned with them.
pub fn input_bytes(data: &[u8]) -> Option<(u8, Vec<u8>)> {
    let (&mode, rest) = data.split_first()?;
    let mut bytes = Vec::new();
    if mode & 1 == 0 {
        bytes.extend_from_slice(rest);
    } else {
        packets(rest, &mut bytes);
    }
    Some((mode, bytes))
}
