#!/usr/bin/env python3
"""A text-to-speech engine's stream, from a WAV file: writes it to standard output as a TTS writes
to a pipe (a WAV header whose sizes are placeholders, or raw PCM), in chunks, at a chosen pace,
optionally stalling mid-sentence as a TTS that falls behind real time does.

    tts_feed.py SPEECH.wav [--speed 1.0] [--chunk-ms 20] [--stall-at-s 1.2 --stall-ms 300]
                [--raw] [--size 0xFFFFFFFF]

--speed: seconds of speech written per second (1 = real time, 0 = all at once).
--stall-at-s / --stall-ms: after that much of the speech, write nothing for that long.
--raw: the PCM alone (s16le at the file's rate), no header.
--size: the data and RIFF sizes the header declares (0 and 0xFFFFFFFF are what pipes get).
--first-byte-file: write there when the first byte of sound went out (CLOCK_MONOTONIC, s).
--wait-for FILE:TEXT: after the header, write no sound until FILE holds TEXT (nod's "ready":
the latency measured is then the stream's, not nod's start-up).
Standard library only: the feeder is part of the test's instrument, not of nod.
"""
import argparse
import struct
import sys
import time
import wave


def header(rate, channels, size):
    riff = size if size in (0, 0xFFFFFFFF) else size + 36
    return (b"RIFF" + struct.pack("<I", riff) + b"WAVEfmt " +
            struct.pack("<IHHIIHH", 16, 1, channels, rate, rate * channels * 2, channels * 2, 16) +
            b"data" + struct.pack("<I", size))


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("wav")
    p.add_argument("--speed", type=float, default=1.0)
    p.add_argument("--chunk-ms", type=float, default=20.0)
    p.add_argument("--stall-at-s", type=float)
    p.add_argument("--stall-ms", type=float, default=0.0)
    p.add_argument("--raw", action="store_true")
    p.add_argument("--size", type=lambda s: int(s, 0), default=0xFFFFFFFF)
    p.add_argument("--first-byte-file")
    p.add_argument("--wait-for")
    a = p.parse_args()
    with wave.open(a.wav) as w:
        if w.getsampwidth() != 2:
            raise SystemExit(f"{a.wav}: 16-bit PCM only")
        rate, channels = w.getframerate(), w.getnchannels()
        pcm = w.readframes(w.getnframes())
    out = sys.stdout.buffer
    if not a.raw:
        out.write(header(rate, channels, a.size))
        out.flush()
    if a.wait_for:
        path, text = a.wait_for.split(":", 1)
        give_up = time.monotonic() + 60
        while True:
            try:
                if text in open(path, errors="replace").read():
                    break
            except FileNotFoundError:
                pass
            if time.monotonic() > give_up:
                raise SystemExit(f"tts_feed: {path} never said {text!r}")
            time.sleep(0.002)
    frame = 2 * channels
    step = max(1, int(rate * a.chunk_ms / 1000)) * frame
    t0 = time.monotonic()
    stalled = False
    for at in range(0, len(pcm), step):
        written_s = at / frame / rate
        if a.stall_at_s is not None and not stalled and written_s >= a.stall_at_s:
            stalled = True
            time.sleep(a.stall_ms / 1000)
            t0 += a.stall_ms / 1000  # the rest of the schedule comes that much later
        if a.speed > 0:
            due = t0 + written_s / a.speed
            wait = due - time.monotonic()
            if wait > 0:
                time.sleep(wait)
        try:
            if at == 0 and a.first_byte_file:
                with open(a.first_byte_file, "w") as f:
                    f.write(f"{time.clock_gettime(time.CLOCK_MONOTONIC):.6f}\n")
            out.write(pcm[at:at + step])
            out.flush()
        except BrokenPipeError:
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
