"""A robot app in a few lines: text to speech with espeak-ng (Debian's `espeak-ng`), its audio
fed to nod as it is produced, the simulated head moving with it (a robot's with
`nod.Head(robot="robot.toml")`).

    .venv/bin/python examples/tts_head.py "Hello, I am a robot with a head that moves."
"""

from __future__ import annotations

import io
import subprocess
import sys
import wave

import numpy as np

import nod


def speak(text: str, head: nod.Head) -> dict:
    # espeak-ng writes a WAV (22.05 kHz, 16-bit mono) to stdout as it synthesises.
    tts = subprocess.Popen(["espeak-ng", "--stdout", text], stdout=subprocess.PIPE)
    assert tts.stdout is not None
    header = tts.stdout.read(44)  # the RIFF header: rate and format, then PCM as it comes
    with wave.open(io.BytesIO(header + b"\0\0"), "rb") as w:
        rate, width, channels = w.getframerate(), w.getsampwidth(), w.getnchannels()
    if (width, channels) != (2, 1):
        raise SystemExit(f"espeak-ng gave {channels} channels of {8 * width}-bit audio")
    with nod.Listener(head, rate=rate) as listener:
        print(f"tts_head: {rate} Hz from espeak-ng, {listener.latency_ms:.0f} ms of lookahead")
        while chunk := tts.stdout.read(4096):
            pcm = np.frombuffer(chunk[: len(chunk) // 2 * 2], dtype="<i2")
            listener.feed(pcm)
        summary = listener.close()
    if tts.wait() != 0:
        raise SystemExit(f"espeak-ng failed ({tts.returncode})")
    return summary


def main() -> None:
    text = " ".join(sys.argv[1:]) or "Hello. I am a robot, and my head moves while I speak."
    with nod.Head(sim=True) as head:
        s = speak(text, head)
    peak = ", ".join(f"{a:.1f}°" for a in s["peak_deg"])
    print(f"tts_head: {s['duration_s']:.2f} s, {s['setpoints']} setpoints, peak pitch/yaw/roll {peak}")


if __name__ == "__main__":
    main()
