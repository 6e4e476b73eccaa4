"""A robot app in a few lines: text to speech with espeak-ng (Debian's `espeak-ng`), its WAV
stream played as it is produced and the simulated head moving with it on the playback clock
(a robot's with `nod.Head(robot="robot.toml")`), as `espeak-ng --stdout TEXT | nod speak -`.

    .venv/bin/python examples/tts_head.py "Hello, I am a robot with a head that moves."
"""

from __future__ import annotations

import subprocess
import sys

import nod


def speak(text: str, head: nod.Head) -> dict:
    # espeak-ng writes a WAV stream to stdout as it synthesises: its header's lengths are
    # placeholders, which nod reads as "until the stream ends".
    tts = subprocess.Popen(["espeak-ng", "--stdout", text], stdout=subprocess.PIPE)
    assert tts.stdout is not None
    try:
        summary = head.speak_stream(tts.stdout)
    finally:
        tts.stdout.close()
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
