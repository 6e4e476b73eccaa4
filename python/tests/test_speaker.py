"""nod.Speaker and Head.speak_stream: speech played as it arrives with the head in step, as
`nod speak -` does; stopped from another thread; bad streams refused with nod's reason."""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys
import time

import numpy as np
import pytest

import nod
from conftest import JACK_RATE, played

ROOT = pathlib.Path(__file__).resolve().parents[2]
WAV = ROOT / "assets" / "speech" / "arctic_a0007.wav"

# Run in a child: the sound device is the one its environment names (ALSA reads that once).
STOPPED = """
import json, sys, threading, time
import numpy as np
import nod
samples, rate = nod._nod.read_wav(sys.argv[1])
speech = np.tile(samples, 4)  # about 12 s
with nod.Head(sim=True) as head:
    speaker = nod.Speaker(head, rate=rate)
    try:
        speaker.feed(np.array([0.0, np.nan], dtype=np.float32))
        refused = None
    except ValueError as e:
        refused = str(e)
    speaker.stop()
    speaker.end()
    t0 = time.monotonic()
    stop_at = {}
    def interrupt():
        stop_at["s"] = time.monotonic() - t0
        head.stop()
    timer = threading.Timer(1.5, interrupt)
    timer.start()
    # Chunks of 20 ms, as a TTS gives them, at its own rate (faster than real time).
    chunks = np.array_split(speech, len(speech) // 320)
    s = head.speak_stream(chunks, rate=rate)
    took = time.monotonic() - t0
    print(json.dumps({"summary": s, "stop_s": stop_at["s"], "took_s": took, "refused": refused,
                      "present": head.present(), "rate": rate, "fed": len(speech)}))
"""


def test_a_stream_stopped_from_another_thread_ends_its_sound_and_eases_to_neutral(sound, tmp_path):
    rec = tmp_path / "played.wav"
    out = subprocess.run([sys.executable, "-c", STOPPED, str(WAV)], check=True,
                         capture_output=True, text=True, timeout=120, env=sound(rec))
    r = json.loads(out.stdout.strip().splitlines()[-1])
    assert "finite" in (r["refused"] or ""), r
    assert r["summary"]["interrupted"], r
    # The rest of the input was discarded, not played out: the call returned long before the
    # 12 s of speech could have been heard.
    assert r["took_s"] < 6.0, r
    assert all(abs(a) < 2.0 for a in r["present"]), r
    heard = played(rec)
    loud = np.flatnonzero(np.abs(heard) > 300)
    assert len(loud), "the speech was heard"
    # Heard from its start, and ended by the stop: at most the time to the stop (the sound
    # began after it was fed) plus a second's slack for the device's start and the stop's
    # callback, of the 12 s fed. (The sound is resampled to JACK's rate: no bit-exactness.)
    heard_s = (loud[-1] - loud[0]) / JACK_RATE
    assert heard_s < r["stop_s"] + 1.0, (heard_s, r)
    assert heard_s > 0.5, (heard_s, r)


def test_bad_streams_are_refused_with_the_reason_and_the_head_stays_usable():
    with nod.Head(sim=True) as head:
        with pytest.raises(nod.NodError, match="not a WAV stream"):
            head.speak_stream(iter_bytes(b"this is not a RIFF header at all, just text"))
        # A truncated header: the stream ends inside it.
        with pytest.raises(nod.NodError, match="inside its WAV header"):
            head.speak_stream(iter_bytes(b"RIFF\0\0\0\0WAVEfmt "))
        with pytest.raises(ValueError, match="needs its rate"):
            nod.Speaker(head, format="s16le")
        with pytest.raises(ValueError, match="format `mp3`"):
            nod.Speaker(head, format="mp3", rate=16000)
        with pytest.raises(ValueError, match="rate is for raw PCM"):
            nod.Speaker(head, format="wav", rate=16000)
        with pytest.raises(ValueError, match="lookahead must be 0..=5000 ms"):
            nod.Speaker(head, rate=16000, lookahead_ms=-5)
        # No speech within wait_s: refused before the head moved.
        speaker = nod.Speaker(head, format="wav", wait_s=0.3)
        time.sleep(1.0)
        with pytest.raises(nod.NodError, match="no speech arrived in 0.3 s"):
            speaker.feed_bytes(b"RIFF")
        with pytest.raises(nod.NodError, match="no speech arrived in 0.3 s"):
            speaker.end()
        # Stopped while its header is awaited: nothing moved, and nothing is wrong.
        speaker = nod.Speaker(head, format="wav")
        with pytest.raises(ValueError, match="use feed_bytes"):
            speaker.feed(np.zeros(160, dtype=np.float32))
        speaker.stop()
        s = speaker.end()
        assert s["interrupted"] and s["setpoints"] == 0, s
        # After all that, the head is the caller's again.
        assert len(head.present()) == 3


class iter_bytes:
    """A file-like giving `data` and then its end."""

    def __init__(self, data: bytes) -> None:
        self.data = data

    def read(self, n: int) -> bytes:
        out, self.data = self.data[:n], self.data[n:]
        return out
