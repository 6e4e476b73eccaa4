"""The example robot app (examples/tts_head.py): espeak-ng's WAV stream, played as it is
produced, moves the simulated head; every sample of it is heard once, in order."""

from __future__ import annotations

import io
import pathlib
import re
import subprocess
import sys
import wave

import numpy as np

from conftest import JACK_RATE, played

ROOT = pathlib.Path(__file__).resolve().parents[2]
TEXT = "Hello. My head moves while I speak."


def test_text_to_speech_is_played_as_it_comes_and_moves_the_simulated_head(sound, tmp_path):
    rec = tmp_path / "played.wav"
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "tts_head.py"), TEXT],
        check=True, capture_output=True, text=True, timeout=120, env=sound(rec),
    ).stdout
    peaks = [float(x) for x in re.search(r"peak pitch/yaw/roll (.*)", out).group(1).replace("°", "").split(", ")]
    assert max(peaks) > 0.5, out
    # What espeak-ng says for the same text (deterministic), at the device's rate.
    wav = subprocess.run(["espeak-ng", "--stdout", TEXT], check=True, capture_output=True).stdout
    i = wav.index(b"data") + 8
    with wave.open(io.BytesIO(wav[:i] + b"\0\0"), "rb") as w:
        assert (w.getframerate(), w.getsampwidth(), w.getnchannels()) == (JACK_RATE, 2, 1)
    said = np.frombuffer(wav[i:len(wav) - (len(wav) - i) % 2], dtype="<i2")
    heard = played(rec)
    # The device plays silence while the stream is awaited, and again if the TTS falls
    # behind (a pause): apart from silence, what was heard is what espeak-ng said.
    assert heard.any(), "something was heard"
    assert np.array_equal(heard[heard != 0], said[said != 0]), (
        "bit-exact: nothing dropped, doubled or changed"
    )
