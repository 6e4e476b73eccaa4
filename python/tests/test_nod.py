"""nod for Python against the nod command line and the simulated head (`make test` runs this
with the package built and installed into .venv by scripts/setup)."""

from __future__ import annotations

import csv
import io
import math
import os
import pathlib
import signal
import subprocess
import threading
import _thread

import numpy as np
import pytest

import nod

ROOT = pathlib.Path(__file__).resolve().parents[2]
WAV = ROOT / "assets" / "speech" / "arctic_a0007.wav"
NOD = os.environ.get("NOD_BIN", str(ROOT / "target" / "release" / "nod"))


def cli(*args: str) -> list[list[str]]:
    out = subprocess.run([NOD, *args], check=True, capture_output=True, text=True).stdout
    return list(csv.reader(io.StringIO(out)))[1:]


def speech() -> tuple[np.ndarray, int]:
    return nod._nod.read_wav(str(WAV))


def test_features_are_bit_identical_to_nod_features():
    samples, rate = speech()
    ours = nod.features(samples, rate)
    theirs = np.array([[np.float32(v) for v in row[1:]] for row in cli("features", str(WAV))])
    assert ours.dtype == np.float32 and ours.shape == theirs.shape and ours.shape[1] == 42
    # `nod features` prints the shortest text that reads back as the same float32.
    assert np.array_equal(ours, theirs)


def test_predictions_are_bit_identical_to_nod_predict(tmp_path):
    samples, rate = speech()
    paper = str(ROOT / "assets/model/nod-paper.json")
    for model, flags in [(None, []), (nod.Model.bundled("paper"), ["--model", paper])]:
        ours = nod.predict(samples, rate, model)
        out = tmp_path / "t.npy"
        subprocess.run([NOD, "predict", str(WAV), *flags, "-o", str(out)], check=True,
                       capture_output=True)
        theirs = np.load(out)
        assert ours.shape == (theirs.shape[0], 3)
        # The CLI's float32 angles, stored as float64: the same bits once narrowed back.
        assert np.array_equal(theirs[:, 1:].astype(np.float32), ours)
        # And its CSV prints them to 4 decimals.
        printed = cli("predict", str(WAV), *flags)
        assert [[f"{v:.4f}" for v in row] for row in ours.tolist()] == [r[1:] for r in printed]
        assert np.std(ours[:, 0]) > 0.1, "the head moves"


def test_int16_samples_are_read_as_a_wav_reads_them():
    samples, rate = speech()
    as_int = np.round(samples * 32768.0).clip(-32768, 32767).astype(np.int16)
    assert np.array_equal(nod.features(as_int, rate), nod.features(samples, rate))


def test_a_model_file_loads_and_a_bad_one_is_a_clear_error(tmp_path):
    m = nod.Model.load(str(ROOT / "assets/model/nod-live.json"))
    assert m.kind == "network"
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    with pytest.raises(nod.NodError, match="bad.json"):
        nod.Model.load(str(bad))
    with pytest.raises(nod.NodError):
        nod.Model.load(str(tmp_path / "missing.json"))
    with pytest.raises(ValueError, match="default, live or paper"):
        nod.Model.bundled("best")


def test_bad_input_raises_with_the_reason():
    samples, rate = speech()
    with pytest.raises(ValueError, match="1-D"):
        nod.features(np.zeros((10, 2), np.float32), 16000)
    with pytest.raises(ValueError, match="8000..=384000"):
        nod.predict(samples, 100)
    with pytest.raises(ValueError, match="finite"):
        nod.predict(np.array([0.0, math.nan], np.float32), 16000)
    with pytest.raises(ValueError, match="float or int16"):
        nod.features(np.array(["a"]), 16000)
    with pytest.raises(ValueError, match="sim=True"):
        nod.Head()
    with pytest.raises(nod.NodError, match="no-such.toml"):
        nod.Head(robot="no-such.toml")
    with nod.Head(sim=True) as head:
        with pytest.raises(ValueError, match="rate is needed"):
            head.speak(samples)
        with pytest.raises(ValueError, match="WAV file's own"):
            head.speak(str(WAV), 16000)
        with pytest.raises(ValueError, match="8000..=192000"):
            nod.Listener(head, rate=100)
        # The file model plays its pitch ahead of the voice: live audio refuses it, with why.
        with pytest.raises(nod.NodError, match="ms ahead of the voice"):
            nod.Listener(head, model=nod.Model.bundled("default"))
        # A refused listener leaves the head usable.
        assert len(head.present()) == 3


def test_a_simulated_head_speaks_jogs_and_returns_to_neutral():
    with nod.Head(sim=True) as head:
        s = head.speak(str(WAV), audio=False)
        assert s["setpoints"] > 300 and not s["interrupted"]
        assert max(s["peak_deg"]) > 1.0, f"the head moved: {s}"
        went = head.jog("yaw", 12.0)
        assert went == 12.0
        assert abs(head.present()[1] - 12.0) < 1.0
        assert head.jog("pitch", 500.0) < 500.0, "clamped to the joint's limit"
        head.neutral()
        assert all(abs(a) < 1.5 for a in head.present()), head.present()
        with pytest.raises(ValueError, match="pitch, yaw or roll"):
            head.jog("nose", 1.0)
    with pytest.raises(nod.NodError, match="closed"):
        head.present()


def test_an_interrupted_speech_leaves_the_head_eased_to_neutral():
    samples, rate = speech()
    with nod.Head(sim=True) as head:
        # Ctrl-C 1.5 s into the sentence, as a user's would arrive. A process started in the
        # background inherits SIGINT ignored, and Python then leaves it ignored, so that
        # interrupt_main does nothing (seen 2026-12-22: speak ran to the end under
        # `setsid nohup make test &`); an interactive Python handles it, as here.
        previous = signal.signal(signal.SIGINT, signal.default_int_handler)
        timer = threading.Timer(1.5, _thread.interrupt_main)
        try:
            timer.start()
            with pytest.raises(KeyboardInterrupt):
                head.speak(samples, rate, audio=False)
        finally:
            timer.cancel()
            signal.signal(signal.SIGINT, previous)
        # Eased to neutral: within the gravity sag a held pitch shows (sim/README.md).
        assert all(abs(a) < 2.0 for a in head.present()), head.present()


def test_chunks_of_any_size_move_the_head_as_one_feed():
    samples, rate = speech()
    # 22.05 kHz, as many TTS engines produce.
    t = np.arange(int(len(samples) * 22050 / rate)) / 22050
    resampled = np.interp(t, np.arange(len(samples)) / rate, samples).astype(np.float32)

    def listen(chunks):
        with nod.Head(sim=True) as head:
            listener = nod.Listener(head, rate=22050)
            assert listener.latency_ms >= 0.0
            for c in chunks:
                listener.feed(c)
            summary = listener.close()
            assert summary["setpoints"] > 100
            return listener.predictions()

    whole = listen([resampled])
    rng = np.random.default_rng(7)
    cuts = np.sort(rng.integers(0, len(resampled), 40))
    pieces = listen(np.split(resampled, cuts))
    assert whole.shape[0] > 300
    assert np.array_equal(whole, pieces)


def test_nod_features_numpy_files_load_in_numpy_as_the_package_gives_them(tmp_path):
    samples, rate = speech()
    ours = nod.features(samples, rate)
    npy, npz = tmp_path / "f.npy", tmp_path / "f.npz"
    for out in (npy, npz):
        subprocess.run([NOD, "features", str(WAV), "-o", str(out)], check=True, capture_output=True)
    table = np.load(npy)
    assert table.dtype == np.float64 and table.shape == (ours.shape[0], 43)
    assert np.array_equal(table[:, 1:].astype(np.float32), ours)
    z = np.load(npz)
    assert z.files[0] == "time_s" and len(z.files) == 43
    assert np.array_equal(z["c1"].astype(np.float32), ours[:, 0])
    assert np.array_equal(z["dd_log_f0"].astype(np.float32), ours[:, 41])
    assert np.allclose(z["time_s"], table[:, 0])
