"""The example robot app (examples/tts_head.py): espeak-ng's speech, fed to nod as it is
produced, moves the simulated head."""

from __future__ import annotations

import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_text_to_speech_moves_the_simulated_head():
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "tts_head.py"), "Hello. My head moves while I speak."],
        check=True, capture_output=True, text=True, timeout=120,
    ).stdout
    assert "Hz from espeak-ng" in out, out
    peaks = [float(x) for x in re.search(r"peak pitch/yaw/roll (.*)", out).group(1).replace("°", "").split(", ")]
    assert max(peaks) > 0.5, out
