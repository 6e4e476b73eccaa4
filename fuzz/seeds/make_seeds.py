#!/usr/bin/env python3
"""Writes the fuzzers' seed inputs (fuzz/seeds/TARGET/): small valid examples of each format,
from which libFuzzer mutates. Inputs a fuzzer once failed on are kept there as they came
(servo_device/fast_sync_read_unstuffed.bin: a Fast Sync Read reply is not byte-stuffed, which
the harness once wrongly expected; servo_device/duplicate_ids_collide.bin: it gives two servos
one ID, whose replies collide on purpose). robot_toml and model_json take the bundled files as they are:
    cp host/src/robot.default.toml fuzz/seeds/robot_toml/robot.toml
    cp assets/model/nod-live.json assets/model/nod-default.json fuzz/seeds/model_json/
"""
import math
import pathlib
import struct

D = pathlib.Path(__file__).resolve().parent


def wav(name, rate, channels, bits, fmt, samples):
    if fmt == 3:
        data = b"".join(struct.pack("<f", s) for s in samples)
    elif bits == 8:
        data = bytes(int(128 + 127 * s) for s in samples)
    else:
        data = b"".join(struct.pack("<h", int(32767 * s)) for s in samples)
    block = channels * bits // 8
    header = (b"RIFF" + struct.pack("<I", 36 + len(data)) + b"WAVEfmt "
              + struct.pack("<IHHIIHH", 16, fmt, channels, rate, rate * block, block, bits)
              + b"data" + struct.pack("<I", len(data)))
    (D / "wav" / name).write_bytes(header + data)


def crc(data):
    """Dynamixel's CRC-16 (polynomial 0x8005, initial 0), as the e-manual's update_crc."""
    c = 0
    for b in data:
        c ^= b << 8
        for _ in range(8):
            c = ((c << 1) ^ 0x8005) & 0xFFFF if c & 0x8000 else (c << 1) & 0xFFFF
    return c


def packet(ident, instruction, params):
    body = bytes([instruction]) + bytes(params)
    p = bytes([0xFF, 0xFF, 0xFD, 0x00, ident]) + struct.pack("<H", len(body) + 2) + body
    return p + struct.pack("<H", crc(p))


assert packet(1, 1, []) == bytes([0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x01, 0x19, 0x4E])
sine = [0.3 * math.sin(i * 0.2) for i in range(1600)]
wav("pcm16_mono_16k.wav", 16000, 1, 16, 1, sine)
wav("pcm8_stereo_8k.wav", 8000, 2, 8, 1, sine[:800])
wav("float_mono_44k.wav", 44100, 1, 32, 3, sine)


def wav_stream(name, cut, rate, channels, bits, fmt, data, riff_len, data_len, extra=b""):
    """A stream as a TTS writes it to a pipe: placeholder lengths, perhaps a chunk before the
    data; the first byte picks the pieces the fuzz target cuts the data into."""
    block = channels * bits // 8
    header = (b"RIFF" + struct.pack("<I", riff_len) + b"WAVEfmt "
              + struct.pack("<IHHIIHH", 16, fmt, channels, rate, rate * block, block, bits)
              + extra + b"data" + struct.pack("<I", data_len))
    (D / "wav_stream" / name).write_bytes(bytes([cut]) + header + data)


(D / "wav_stream").mkdir(exist_ok=True)
pcm16 = b"".join(struct.pack("<h", int(32767 * s)) for s in sine[:400])
wav_stream("espeak_placeholder.bin", 3, 22050, 1, 16, 1, pcm16, 0x7FFFF024, 0x7FFFF000)
wav_stream("unknown_zero_stereo.bin", 5, 16000, 2, 16, 1, pcm16 + b"\x01", 0, 0)
wav_stream("float_ffffffff_list.bin", 0, 48000, 1, 32, 3,
           b"".join(struct.pack("<f", s) for s in sine[:200]), 0xFFFFFFFF, 0xFFFFFFFF,
           extra=b"LIST" + struct.pack("<I", 4) + b"INFO")
wav_stream("declared_short.bin", 1, 8000, 1, 24, 1, b"\x00\x10\x20" * 50, 36 + 90, 90)
(D / "trajectory_csv" / "short.csv").write_text(
    "time_s,pitch_deg,yaw_deg,roll_deg\n0,1,2,3\n0.01,NaN,2,3\n\n0.5,30,-70,inf\n")
(D / "corpus_files" / "pose.csv").write_text(
    "frame,time_s,pitch_deg,yaw_deg,roll_deg,valid\n0,0.000,1.0,2.0,3.0,1\n1,0.040,1.5,2.0,3.0,0\n")
(D / "corpus_files" / "manifest.tsv").write_text(
    "clip\tspeaker\tsplit\nplain\ta\ttrain\nquiet\tb\ttest\n")
# servo_device and status_packets: a first byte picks raw bytes (even; here in chunks of 7)
# or packets the harness encodes itself from [id, instruction, length, params...] (odd).
(D / "servo_device" / "ping_read_write.bin").write_bytes(bytes([0x0E])
    + packet(1, 0x01, []) + packet(2, 0x02, [132, 0, 4, 0]) + packet(3, 0x03, [64, 0, 1])
    + packet(0xFE, 0x82, [132, 0, 4, 0, 1, 2, 3])
    + packet(0xFE, 0x83, [116, 0, 4, 0, 1, 0, 8, 0, 0, 2, 0, 8, 0, 0]))
(D / "servo_device" / "structured.bin").write_bytes(bytes([
    1, 1, 1, 0, 2, 2, 4, 132, 0, 4, 0, 0xFE, 0x82, 7, 132, 0, 4, 0, 1, 2, 3, 1, 3, 3, 64, 0, 1,
    0xFE, 0x83, 14, 116, 0, 4, 0, 1, 0, 8, 0, 0, 2, 0, 8, 0, 0, 1, 8, 0, 0xFE, 6, 1, 0xFF]))
(D / "status_packets" / "structured.bin").write_bytes(bytes([
    1, 1, 0x55, 4, 0, 6, 4, 38, 2, 0x55, 5, 0x80, 0, 8, 0, 0, 3, 0x55, 1, 4]))
(D / "status_packets" / "replies.bin").write_bytes(bytes([0x0E])
    + packet(1, 0x55, [0, 0x06, 0x04, 0x26]) + packet(2, 0x55, [0x80, 0, 8, 0, 0])
    + packet(3, 0x55, [0x04]))


def crc32c(data):
    c = 0xFFFFFFFF
    for b in data:
        c ^= b
        for _ in range(8):
            c = (c >> 1) ^ (0x82F63B78 if c & 1 else 0)
    return c ^ 0xFFFFFFFF


def cobs(data):
    out, block = bytearray(), bytearray()
    for b in data:
        if b == 0:
            out += bytes([len(block) + 1]) + block
            block = bytearray()
        else:
            block.append(b)
            if len(block) == 254:
                out += bytes([255]) + block
                block = bytearray()
    return bytes(out + bytes([len(block) + 1]) + block)


def link_frame(tag, seq, message):
    """A host-bridge link frame (nod_core::link): tag, sequence, postcard message, CRC-32C."""
    raw = bytes([tag]) + struct.pack("<H", seq) + message
    return cobs(raw + struct.pack("<I", crc32c(raw))) + b"\0"


assert crc32c(b"123456789") == 0xE3069283  # CRC-32C's check value
# Host to bridge (tag 0xB1): Hello {version 1}, Start, a Setpoint {t_ms 10, deg, speech}, a
# duplicate;
# bridge to host (0x4B): Hello.
(D / "link_frames").mkdir(exist_ok=True)
(D / "link_frames" / "session.bin").write_bytes(
    link_frame(0xB1, 0, bytes([0, 1])) + link_frame(0xB1, 1, bytes([2]))
    + link_frame(0xB1, 2, bytes([1, 10]) + struct.pack("<3f?", 1.5, -20.0, 0.0, True))
    + link_frame(0xB1, 2, bytes([3])) + link_frame(0x4B, 0, bytes([0, 1])))
