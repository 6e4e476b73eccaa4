#!/usr/bin/env python3
"""Audio-to-motion sync of `nod speak`, measured from outside nod: what the sound device actually
played, recorded by a JACK client with JACK's frame times, against when each goal packet reached
the simulated servos (`nod sim --goal-log`), both on the system's monotonic clock. Nothing here
comes from nod's own timestamps.

    sync_external.py record OUT.npz            # until SIGINT/SIGTERM; JACK_DEFAULT_SERVER names the server
    sync_external.py sound-end --recording REC.npz --after STOPPED_AT    # a stop's latency
    sync_external.py offsets --wav SPEECH.wav --recording REC.npz --goals RUN.csv \
        --reference REF.csv [--period-ms 10] [--settle-s 2] [--csv OUT.csv] [--first-byte F]

record: a JACK client whose input is connected to every port feeding system:playback_1 (the
sound nod plays through ALSA's jack plugin, as the device receives it), storing each cycle's
samples with its frame time and when the recorder woke in it (CLOCK_MONOTONIC), and
system:playback's latency (when a cycle's sound is heard, after the cycle starts).

offsets: the speech file is located in the recording chunk by chunk (0.2 s, by cross-correlation
with the file resampled to JACK's rate; a freeze shifts the chunks after it), giving when each
moment of the file was heard. Which moment of the file a goal packet is for comes from its content:
a reference run of the same speech (`nod speak --no-audio` on a `nod sim --goal-log`), whose k-th
setpoint is the trajectory at k × period by the control loop's definition, is matched to the run's
goals by the time shift that fits them best (after the ease-in); setpoint k of the run is then for
file time k × period + shift. Offset = arrival − heard; prints JSON.
"""
import argparse
import json
import signal
import sys
import time

import numpy as np

CHUNK_S = 0.02


def jack_lib():
    import cffi
    import jack

    ffi = cffi.FFI()
    ffi.cdef("""
    typedef struct { uint32_t min; uint32_t max; } jack_latency_range_t;
    uint64_t jack_get_time(void);
    int jack_get_cycle_times(void *client, uint32_t *current_frames, uint64_t *current_usecs,
                             uint64_t *next_usecs, float *period_usecs);
    void jack_port_get_latency_range(void *port, int mode, jack_latency_range_t *range);
    """)
    lib = ffi.dlopen("libjack.so.0")

    def ptr(obj):
        return ffi.cast("void*", int(jack._ffi.cast("uintptr_t", obj._ptr)))

    return jack, ffi, lib, ptr


def clock_offset_s(lib):
    """CLOCK_MONOTONIC − JACK's clock, seconds (median of back-to-back readings)."""
    d = []
    for _ in range(50):
        a = time.clock_gettime_ns(time.CLOCK_MONOTONIC)
        j = lib.jack_get_time()
        b = time.clock_gettime_ns(time.CLOCK_MONOTONIC)
        d.append((a + b) / 2e9 - j / 1e6)
    return float(np.median(d))


def record(out):
    jack, ffi, lib, ptr = jack_lib()
    client = jack.Client("nod-sync-recorder", no_start_server=True)
    port = client.inports.register("in")
    rate = client.samplerate
    cp = ptr(client)
    frames, usecs, wake, blocks = [], [], [], []
    f, cu, nu, pu = (ffi.new("uint32_t*"), ffi.new("uint64_t*"), ffi.new("uint64_t*"),
                     ffi.new("float*"))

    @client.set_process_callback
    def process(n):
        wake.append(time.clock_gettime_ns(time.CLOCK_MONOTONIC))
        lib.jack_get_cycle_times(cp, f, cu, nu, pu)
        frames.append(f[0])
        usecs.append(cu[0])
        blocks.append(port.get_array().copy())

    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    before = clock_offset_s(lib)
    client.activate()
    print("recording", flush=True)
    connected = set()
    while not stop:
        # Whatever feeds the first playback channel (nod plays mono on both).
        for p in client.get_all_connections("system:playback_1"):
            if p.name not in connected:
                try:
                    client.connect(p, port)
                except jack.JackError:
                    # Gone between the listing and the connection: a client that opened the
                    # device only to see what it takes (nod probes its period so) and played
                    # nothing.
                    continue
                connected.add(p.name)
        time.sleep(0.005)
    client.deactivate()
    playback = client.get_port_by_name("system:playback_1")
    r = ffi.new("jack_latency_range_t*")
    lib.jack_port_get_latency_range(ptr(playback), 1, r)  # JackPlaybackLatency
    after = clock_offset_s(lib)
    client.close()
    np.savez(out, frames=np.array(frames, dtype=np.int64), usecs=np.array(usecs, dtype=np.int64),
             wake_ns=np.array(wake, dtype=np.int64),
             samples=np.concatenate(blocks) if blocks else np.zeros(0, np.float32),
             block=len(blocks[0]) if blocks else 0, rate=rate,
             latency_frames=r.max, offset_before_s=before, offset_after_s=after)


def read_goals(path):
    rows = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return rows[:, 0], rows[:, 1:].astype(np.int64)


def cycle_starts(rec):
    """When each recorded cycle started, CLOCK_MONOTONIC seconds. JACK's own cycle times
    (jack_get_cycle_times) are its delay-locked loop's estimate, which a frozen server throws off
    for seconds; so each cycle is stamped when the recorder ran in it, and the start taken as
    the earliest wake-up (less its frames' time) among the 50 cycles around it (a wake-up comes
    at the start or later), within the stretch since the last jump of more than 5 ms."""
    wake = rec["wake_ns"] / 1e9
    frames = rec["frames"].astype(np.float64)
    v = wake - frames / float(rec["rate"])
    cut = np.concatenate([[0], np.nonzero(np.abs(np.diff(v)) > 0.005)[0] + 1, [len(v)]])
    base = np.empty_like(v)
    for a, b in zip(cut[:-1], cut[1:]):
        for c in range(a, b):
            base[c] = v[max(a, c - 25):min(b, c + 26)].min()
    return base + frames / float(rec["rate"])


def loud_windows(x, n, loud):
    """How many n-sample windows of x are louder (RMS) than `loud`."""
    w = x[:len(x) // n * n].reshape(-1, n)
    return int(np.sum(np.sqrt(np.mean(w ** 2, axis=1)) > loud))


def heard_times(wav, rec):
    """(file time, monotonic time it was heard, match score) of each located stretch of the
    file: 0.2 s chunks found anywhere in the recording, then 20 ms pieces found within 0.4 s
    of their chunk's place (a freeze moves everything after it: the pieces find where). And
    the recording's loud 20 ms windows over the file's: 1 when nothing was dropped or doubled
    (pauses add silence, not speech). And the file times of the pieces loud enough to be
    located: what could have been found."""
    import soundfile
    from scipy.signal import correlate, resample_poly

    x, sr = soundfile.read(wav, dtype="float32")
    if x.ndim > 1:
        x = x[:, 0]
    rate = int(rec["rate"])
    y = resample_poly(x, rate, sr).astype(np.float64)
    s = rec["samples"].astype(np.float64)
    block = int(rec["block"])
    latency_s = float(rec["latency_frames"]) / rate
    energy = np.concatenate([[0.0], np.cumsum(s ** 2)])
    loud = np.sqrt(np.mean(y ** 2)) * 0.3

    def locate(start, n, lo, hi):
        """Where y[start:start+n] is in s[lo:hi+n], and how well it matches."""
        piece = y[start:start + n]
        if np.sqrt(np.mean(piece ** 2)) < loud:
            return None  # silence locates nothing
        lo, hi = max(0, lo), min(len(s) - n, hi)
        if hi <= lo:
            return None
        c = correlate(s[lo:hi + n], piece, mode="valid", method="fft")
        norm = np.sqrt((energy[lo + n:hi + n + 1] - energy[lo:hi + 1]) * np.sum(piece ** 2))
        score = c / np.maximum(norm, 1e-12)
        i = int(np.argmax(score))
        return (lo + i, float(score[i])) if score[i] >= 0.9 else None

    starts = cycle_starts(rec)

    def heard(i):
        cycle, within = divmod(i, block)
        return starts[cycle] + within / rate + latency_s

    big, small, window = int(0.2 * rate), int(0.02 * rate), int(0.4 * rate)
    out = []
    locatable = [p / rate for start in range(0, len(y) - big, big)
                 for p in range(start, start + big, small)
                 if np.sqrt(np.mean(y[p:p + small] ** 2)) >= loud]
    for start in range(0, len(y) - big, big):
        found = locate(start, big, 0, len(s))
        if found is None:
            continue
        lag = found[0] - start
        for p in range(start, start + big, small):
            f = locate(p, small, p + lag - window, p + lag + window)
            if f is not None:
                out.append((p / rate, heard(f[0]), f[1]))
    loud_ratio = loud_windows(s, small, loud) / max(1, loud_windows(y, small, loud))
    return out, loud_ratio, np.array(locatable)


def content_shift(run, ref, period, settle_s):
    """The time shift s (seconds) with run[k] ≈ ref at k × period + s, by least squares over
    0.1 ms steps within ±150 ms, after the first `settle_s` (the ease-in from wherever the
    head was differs between runs); and the RMS residual in ticks at that shift."""
    t = np.arange(len(ref)) * period
    k0 = int(settle_s / period)
    n = min(len(run), len(ref)) - int(0.2 / period)
    tk = np.arange(k0, n) * period
    best = None
    for s in np.arange(-0.15, 0.15 + 1e-9, 1e-4):
        interp = np.stack([np.interp(tk + s, t, ref[:, d]) for d in range(3)], axis=1)
        err = float(np.sqrt(np.mean((run[k0:n] - interp) ** 2)))
        if best is None or err < best[1]:
            best = (float(s), err)
    return best


def offsets(a):
    rec = np.load(a.recording)
    located, loud_ratio, locatable = heard_times(a.wav, rec)
    if not located:
        raise SystemExit("the speech was not found in the recording")
    t_run, g_run = read_goals(a.goals)
    _, g_ref = read_goals(a.reference)
    period = a.period_ms / 1000.0
    shift_s, residual = content_shift(g_run[1:], g_ref[1:], period, a.settle_s)
    chunk_t = np.array([c[0] for c in located])
    chunk_heard = np.array([c[1] for c in located])
    # A stretch heard sooner after the one before than the file has between them: sound
    # skipped (dropped). Pauses only make the gap longer. Beside stress-ng the located times
    # jitter by more than 5 ms (a wall-clock run, which drops nothing, showed one "skip" at
    # 5 ms): 15 ms is less than the smallest drop a player can make (a 16 ms callback).
    gaps = np.diff(chunk_heard) - np.diff(chunk_t)
    skips = int(np.sum(gaps < -0.015))
    soonest_ms = float(1e3 * gaps.min()) if len(gaps) else 0.0
    rows = []
    possible = 0
    # Row 0 is the start (goals := present); setpoint k (row k) carries the motion the
    # reference has for file time k × period + shift.
    for k in range(1, len(g_run)):
        tau = k * period + shift_s
        i = int(np.searchsorted(locatable, tau, side="right")) - 1
        possible += int(i >= 0 and tau - locatable[i] <= CHUNK_S)
        j = int(np.searchsorted(chunk_t, tau, side="right")) - 1
        if j < 0 or tau - chunk_t[j] > CHUNK_S:
            continue  # in silence or an unlocated stretch: when it was heard is not known
        heard = chunk_heard[j] + (tau - chunk_t[j])
        rows.append((tau, (t_run[k] - heard) * 1e3))
    if a.csv:
        with open(a.csv, "w") as f:
            f.write("audio_s,arrival_minus_heard_ms\n")
            for tau, o in rows:
                f.write(f"{tau:.3f},{o:.3f}\n")
    v = np.array([r[1] for r in rows])
    result = {
        "setpoints": len(v),
        # Setpoints whose moment of the file is loud enough to be located: the measure's most.
        "setpoints_possible": possible,
        "goal_packets": len(g_run),
        "content_shift_ms": 1e3 * shift_s,
        "content_residual_ticks": residual,
        "chunks_located": len(located),
        "loud_ratio": loud_ratio,
        # When the file's first moment was heard (from its first located stretch) after the
        # stream's first byte of sound was written, if the feeder said when that was.
        "first_sound_ms": (1e3 * (chunk_heard[0] - chunk_t[0] - float(open(a.first_byte).read()))
                           if a.first_byte else None),
        "skips": skips,
        "soonest_ms": soonest_ms,
        "clock_drift_ms": 1e3 * (float(rec["offset_after_s"]) - float(rec["offset_before_s"])),
        "latency_frames": int(rec["latency_frames"]),
    }
    if len(v):
        result.update(mean_ms=float(v.mean()), median_ms=float(np.median(v)),
                      abs_p95_ms=float(np.percentile(np.abs(v), 95)))
    print(json.dumps(result))


def sound_end(a):
    """When the last loud 20 ms of the recording was heard after the moment in --after (a file
    holding CLOCK_MONOTONIC seconds: when nod was told to stop)."""
    rec = np.load(a.recording)
    s = rec["samples"].astype(np.float64)
    rate, block = int(rec["rate"]), int(rec["block"])
    # The last sample of speech: louder than a tenth of its peak (to within a pitch period;
    # 20 ms windows would add up to 20 ms).
    loud = np.nonzero(np.abs(s) > 0.1 * np.abs(s).max())[0] if len(s) else []
    if not len(loud):
        raise SystemExit("nothing loud in the recording")
    last = int(loud[-1])
    starts = cycle_starts(rec)
    cycle, within = divmod(last, block)
    heard = starts[cycle] + within / rate + float(rec["latency_frames"]) / rate
    print(json.dumps({"sound_end_ms": 1e3 * (heard - float(open(a.after).read()))}))


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record")
    r.add_argument("out")
    o = sub.add_parser("offsets")
    o.add_argument("--wav", required=True)
    o.add_argument("--recording", required=True)
    o.add_argument("--goals", required=True)
    o.add_argument("--reference", required=True)
    o.add_argument("--period-ms", type=float, default=10.0)
    o.add_argument("--settle-s", type=float, default=2.0)
    o.add_argument("--csv")
    o.add_argument("--first-byte", help="a file holding when a stream's first byte was written")
    e = sub.add_parser("sound-end")
    e.add_argument("--recording", required=True)
    e.add_argument("--after", required=True)
    a = p.parse_args()
    if a.cmd == "record":
        record(a.out)
    elif a.cmd == "sound-end":
        sound_end(a)
    else:
        offsets(a)


if __name__ == "__main__":
    sys.exit(main())
