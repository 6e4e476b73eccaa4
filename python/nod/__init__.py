"""nod: natural head motion for a robot while it speaks, predicted from the speech audio.

The same stages as the ``nod`` command line, for a robot application written in Python::

    import nod
    angles = nod.predict(samples, 16000)          # frames x 3: pitch, yaw, roll in degrees, 100 Hz
    with nod.Head(sim=True) as head:              # or nod.Head(robot="robot.toml")
        head.speak(samples, 16000, audio=False)   # moves the head with the speech
        head.speak_stream(tts.stdout)             # a TTS's WAV stream: played as it comes
        listener = nod.Listener(head, rate=22050) # audio your app plays itself
        listener.feed(chunk)                      # any chunk size
        listener.close()

Samples are 1-D arrays: float in [-1, 1], or int16 (scaled by 1/32768 as a WAV's are).
Errors nod reports are :class:`NodError` (a ``RuntimeError``) carrying nod's message; bad
arguments are ``ValueError``.
"""

from __future__ import annotations

import threading
from typing import Any, BinaryIO, Iterable, Literal, Optional, Union

import numpy as np
import numpy.typing as npt

from . import _nod

__all__ = ["NodError", "Model", "Head", "Listener", "Speaker", "features", "predict"]

NodError = _nod.NodError
Model = _nod.Model

Samples = Union[npt.ArrayLike, "np.ndarray[Any, Any]"]


def _float32(samples: Samples) -> "np.ndarray[Any, np.dtype[np.float32]]":
    """Samples as contiguous mono float32 in [-1, 1] (int16 scaled as a WAV's are)."""
    a = np.asarray(samples)
    if a.ndim != 1:
        raise ValueError(f"samples must be one channel (a 1-D array), not shape {a.shape}")
    if a.dtype == np.int16:
        return np.ascontiguousarray(a.astype(np.float32) * np.float32(1.0 / 32768.0))
    if not np.issubdtype(a.dtype, np.floating):
        raise ValueError(f"samples must be float or int16, not {a.dtype}")
    return np.ascontiguousarray(a, dtype=np.float32)


def features(samples: Samples, rate: int) -> "np.ndarray[Any, np.dtype[np.float32]]":
    """The paper's 42 acoustic features per 10 ms frame (frames x 42), as ``nod features``
    gives for the same samples in a WAV file."""
    return _nod.features(_float32(samples), int(rate))


def predict(
    samples: Samples, rate: int, model: Optional[Model] = None
) -> "np.ndarray[Any, np.dtype[np.float32]]":
    """Head pitch, yaw and roll in degrees per 10 ms frame (frames x 3), as ``nod predict``
    gives (the bundled default model unless ``model`` is given)."""
    return _nod.predict(_float32(samples), int(rate), model)


class Head:
    """A head: ``Head(sim=True)`` the simulated one (robot.toml's joints when ``robot`` is
    given), ``Head(robot="robot.toml")`` that robot's servos on its ``bus.port``. Every motion
    goes through the shaper within the joints' limits; closing lets go of the head."""

    def __init__(self, robot: Optional[str] = None, sim: bool = False) -> None:
        self._inner = _nod.Head(robot, sim)
        # The Speaker driving the head now, for stop() from another thread.
        self._speaking: Optional["Speaker"] = None
        self._lock = threading.Lock()

    def speak(
        self,
        speech: Union[str, Samples],
        rate: Optional[int] = None,
        audio: bool = True,
        model: Optional[Model] = None,
    ) -> dict[str, Any]:
        """Moves the head with ``speech`` (a WAV file's path, or samples at ``rate`` Hz),
        playing it on the default output when ``audio``. Returns the run's summary. Ctrl-C
        eases the head to neutral, then raises KeyboardInterrupt."""
        if isinstance(speech, str):
            if rate is not None:
                raise ValueError("rate is the WAV file's own: give it only with samples")
            samples, rate = _nod.read_wav(speech)
        elif rate is None:
            raise ValueError("rate is needed with samples (Hz)")
        else:
            samples = _float32(speech)
        return self._inner.speak(samples, int(rate), audio, model)

    def speak_stream(
        self,
        source: Union[BinaryIO, Iterable[Samples]],
        rate: Optional[int] = None,
        format: Optional[Literal["wav", "s16le", "f32le"]] = None,
        lookahead_ms: Optional[float] = None,
        model: Optional[Model] = None,
        audio_device: Optional[str] = None,
        wait_s: float = 30.0,
        chunk_bytes: int = 4096,
    ) -> dict[str, Any]:
        """Speaks speech as it arrives, as ``nod speak -`` does: ``source`` is a binary
        file-like (a TTS's stdout: a WAV stream unless ``format`` says raw PCM at ``rate``) or
        an iterable of sample chunks at ``rate`` Hz. The sound plays as it comes, held back
        ``lookahead_ms``; the head moves on its playback clock. Returns the run's summary
        (``interrupted`` after :meth:`stop` or Ctrl-C, the head then eased to neutral)."""
        reads = hasattr(source, "read")
        if format is None:
            format = ("wav" if rate is None else "s16le") if reads else "f32le"
        if not reads and format != "f32le":
            raise ValueError("chunks of samples are fed as float32: give format only with a file-like")
        with Speaker(self, format, rate, lookahead_ms, model, audio_device, wait_s) as speaker:
            if reads:
                while data := source.read(chunk_bytes):  # type: ignore[union-attr]
                    speaker.feed_bytes(data)
            else:
                for chunk in source:  # type: ignore[union-attr]
                    speaker.feed(chunk)
            return speaker.end()

    def stop(self) -> None:
        """Stops the speech the head is speaking (:meth:`speak_stream`, a :class:`Speaker`),
        from any thread: the sound ends within a callback, the head eases to neutral. Nothing
        happens when it is not speaking a stream."""
        with self._lock:
            speaking = self._speaking
        if speaking is not None:
            speaking.stop()

    def jog(self, joint: Literal["pitch", "yaw", "roll"], deg: float) -> float:
        """Moves one joint to ``deg`` within its limits and speeds, the others holding;
        returns where it was sent (clamped to its limits)."""
        return float(self._inner.jog(joint, float(deg)))

    def neutral(self) -> None:
        """Moves the head to its neutral pose within its limits and speeds."""
        self._inner.neutral()

    def present(self) -> tuple[float, float, float]:
        """Where the head is: pitch, yaw and roll in degrees."""
        return self._inner.present()

    def close(self) -> None:
        """Lets go of the head (and stops the simulated one). Safe to call twice."""
        self._inner.close()

    def __enter__(self) -> "Head":
        return self

    def __exit__(self, *exc: object) -> Literal[False]:
        self.close()
        return False


class Speaker:
    """Speaks on ``head`` speech fed as a TTS synthesises it, as ``nod speak -`` does: the
    sound played on the default output (or ``audio_device``) as it arrives, held back
    ``lookahead_ms`` (default and least: what the model reads ahead), the head on its playback
    clock, a pause in the input a pause in both. ``format`` "wav" takes a WAV stream (its
    header says the rate; the length may be unknown), "s16le"/"f32le" raw mono PCM at
    ``rate``; :meth:`feed` takes float samples ("f32le", the default with a ``rate``). The
    head is the speaker's until :meth:`end`."""

    def __init__(
        self,
        head: Head,
        format: Optional[Literal["wav", "s16le", "f32le"]] = None,
        rate: Optional[int] = None,
        lookahead_ms: Optional[float] = None,
        model: Optional[Model] = None,
        audio_device: Optional[str] = None,
        wait_s: float = 30.0,
        lead_ms: float = 60.0,
    ) -> None:
        if format is None:
            format = "wav" if rate is None else "f32le"
        self._format = format
        self._inner = _nod.Speaker(
            head._inner, format, None if rate is None else int(rate), lookahead_ms, model,
            audio_device, float(wait_s), float(lead_ms),
        )
        self._head = head
        self._summary: Optional[dict[str, Any]] = None
        with head._lock:
            head._speaking = self

    def feed(self, chunk: Samples) -> None:
        """Feeds float samples (format "f32le"); blocks, without the GIL, while the sound is
        far enough ahead of what plays. Discarded after :meth:`stop`."""
        if self._format != "f32le":
            raise ValueError(f"feed takes samples (format \"f32le\"); this speaker reads {self._format}: use feed_bytes")
        a = _float32(chunk)
        if not np.isfinite(a).all():
            raise ValueError("samples must be finite")
        self._inner.feed_bytes(a.astype("<f4", copy=False).tobytes())

    def feed_bytes(self, data: bytes) -> None:
        """Feeds the stream's next bytes, cut anywhere (a WAV stream's header first)."""
        self._inner.feed_bytes(bytes(data))

    def stop(self) -> None:
        """Stops at once, from any thread (the person interrupted the robot): the sound ends
        within a callback, what is still fed is discarded, the head eases to neutral."""
        self._inner.stop()

    @property
    def latency_ms(self) -> float:
        """How long the sound is held back before it plays, milliseconds."""
        return float(self._inner.latency_ms)

    def end(self) -> dict[str, Any]:
        """Ends the input: the sound plays out, the head eases to neutral and is free again.
        Returns the run's summary (the same one when called again)."""
        if self._summary is None:
            try:
                self._summary = self._inner.end()
            finally:
                with self._head._lock:
                    if self._head._speaking is self:
                        self._head._speaking = None
        return self._summary

    def __enter__(self) -> "Speaker":
        return self

    def __exit__(self, *exc: object) -> Literal[False]:
        if exc[0] is not None:
            # An exception (Ctrl-C among them) on its way out: the speech stops, the head is
            # eased out and free again, and that exception is the one to see.
            self.stop()
            try:
                self.end()
            except (NodError, KeyboardInterrupt):
                pass
        else:
            self.end()
        return False


class Listener:
    """Moves ``head`` with live speech the application already has (its TTS output), fed in
    chunks of any size at ``rate`` Hz. The head is the listener's until :meth:`close`."""

    def __init__(self, head: Head, rate: int = 16000, model: Optional[Model] = None) -> None:
        self._inner = _nod.Listener(head._inner, int(rate), model)
        self._summary: Optional[dict[str, Any]] = None

    def feed(self, chunk: Samples) -> None:
        """Feeds samples; blocks (without the GIL) while the head is a few seconds behind."""
        self._inner.feed(_float32(chunk))

    @property
    def latency_ms(self) -> float:
        """Audio a frame's motion waits for: feature lookahead, smoothing and decoder lag."""
        return float(self._inner.latency_ms)

    def close(self) -> dict[str, Any]:
        """Ends the input: the head finishes what was fed, eases to neutral and is free again.
        Returns the run's summary (the same one when called again)."""
        if self._summary is None:
            self._summary = self._inner.close()
        return self._summary

    def predictions(self) -> "np.ndarray[Any, np.dtype[np.float32]]":
        """Each frame's prediction (frames x 3, degrees), after :meth:`close`."""
        return self._inner.predictions()

    def __enter__(self) -> "Listener":
        return self

    def __exit__(self, *exc: object) -> Literal[False]:
        try:
            self.close()
        except NodError:
            # An exception already on its way out is the one to see.
            if exc[0] is None:
                raise
        return False


