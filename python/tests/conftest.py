"""A paced sound device for the tests that play sound (the build machines have no sound card):
a JACK server on its dummy driver, and ALSA's file plugin in front of it recording what was
played, as tests/audio.rs does for the command line."""

from __future__ import annotations

import os
import pathlib
import subprocess
from typing import Callable, Iterator

import numpy as np
import pytest

CONF = """pcm.!default {{
    type plug
    slave.pcm "tofile"
}}
pcm.tofile {{
    type file
    slave.pcm "jackout"
    file "{wav}"
    format "wav"
}}
pcm.jackout {{
    type jack
    playback_ports {{
        0 system:playback_1
    }}
}}
"""

# espeak-ng's rate: its stream then plays unresampled, so the recording can be bit-exact.
JACK_RATE = 22050


@pytest.fixture(scope="session")
def sound(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Callable[[pathlib.Path], dict[str, str]]]:
    """A function giving, for a WAV path, the environment under which a child process's
    default sound output records into that file (JACK at 22.05 kHz, paced)."""
    d = tmp_path_factory.mktemp("sound")
    name = f"nod-py-{os.getpid()}"
    server = subprocess.Popen(
        ["jackd", "-n", name, "--no-realtime", "-d", "dummy", "-r", str(JACK_RATE), "-p", "256"],
        env={**os.environ, "JACK_NO_AUDIO_RESERVATION": "1"},
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    try:
        ready = subprocess.run(["jack_wait", "-s", name, "-w", "-t", "20"],
                               capture_output=True, text=True)
        assert "available" in ready.stdout, f"JACK server {name} did not come up: {ready.stdout}"

        def env(wav: pathlib.Path) -> dict[str, str]:
            conf = d / f"{wav.stem}.conf"
            conf.write_text(CONF.format(wav=wav))
            return {**os.environ, "ALSA_CONFIG_PATH": str(conf), "JACK_DEFAULT_SERVER": name}

        yield env
    finally:
        server.terminate()
        server.wait()


def played(wav: pathlib.Path) -> np.ndarray:
    """What the file plugin recorded, as 16-bit integers (JACK's floats, which the plugin
    labels as 32-bit integers; each was an integer sample over 32768)."""
    b = wav.read_bytes()
    start = b.index(b"data") + 8
    n = (len(b) - start) // 4
    return np.round(np.frombuffer(b[start:start + 4 * n], dtype="<f4") * 32768.0).astype(np.int16)
