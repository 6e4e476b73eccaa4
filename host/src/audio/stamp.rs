//! When the audio being played is heard: the playback callback's stamps, shared without locks.
//!
//! The callback publishes, each time it runs, which frame of the clip it starts and when that
//! frame will be heard (the latest stamp: what the head follows). An underrun delays everything
//! after it, so a single latest stamp cannot say when an earlier stretch was heard; the callback
//! also keeps the stamp that starts each stretch of steady playback (a [`History`] of at most
//! [`HISTORY_LEN`] jumps, preallocated), which is what a sync measurement must use.

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

/// When the frame `frame` (of the clip) is heard, as nanoseconds after a base instant.
#[derive(Debug)]
pub(super) struct Stamp {
    seq: AtomicU64,
    frame: AtomicU64,
    heard_ns: AtomicU64,
}

impl Stamp {
    pub(super) fn new() -> Self {
        Self {
            seq: AtomicU64::new(0),
            frame: AtomicU64::new(0),
            heard_ns: AtomicU64::new(0),
        }
    }

    /// A seqlock write: a reader never sees a frame with another callback's time.
    pub(super) fn publish(&self, frame: u64, heard_ns: u64) {
        self.seq.fetch_add(1, Ordering::AcqRel);
        self.frame.store(frame, Ordering::Release);
        self.heard_ns.store(heard_ns, Ordering::Release);
        self.seq.fetch_add(1, Ordering::AcqRel);
    }

    /// The latest (frame, heard_ns), or None before the first callback.
    pub(super) fn read(&self) -> Option<(u64, u64)> {
        loop {
            let s0 = self.seq.load(Ordering::Acquire);
            if s0 == 0 {
                return None;
            }
            let f = self.frame.load(Ordering::Acquire);
            let h = self.heard_ns.load(Ordering::Acquire);
            if s0.is_multiple_of(2) && self.seq.load(Ordering::Acquire) == s0 {
                return Some((f, h));
            }
            std::hint::spin_loop();
        }
    }
}

/// Jumps kept; later ones are counted but not kept (a clip with this many underruns is not in
/// sync anyway, and the count says so).
pub(super) const HISTORY_LEN: usize = 256;

/// A stamp that differs from what the previous one predicts by more than this starts a new
/// stretch. Callback wake-up jitter on a loaded machine stays well below it; an underrun of one
/// JACK period (5.3 ms at 256 frames, 48 kHz) does not.
pub(super) const JUMP_NS: u64 = 4_000_000;

/// The stamps that start each stretch of steady playback. One writer (the callback), any number
/// of readers; entries below `len` are never written again.
#[derive(Debug)]
pub(super) struct History {
    len: AtomicUsize,
    jumps: AtomicU64,
    frames: [AtomicU64; HISTORY_LEN],
    heard_ns: [AtomicU64; HISTORY_LEN],
}

impl History {
    pub(super) fn new() -> Self {
        Self {
            len: AtomicUsize::new(0),
            jumps: AtomicU64::new(0),
            frames: std::array::from_fn(|_| AtomicU64::new(0)),
            heard_ns: std::array::from_fn(|_| AtomicU64::new(0)),
        }
    }

    /// Records a stretch's first stamp (the callback's side: no allocation, no lock).
    fn push(&self, frame: u64, heard_ns: u64) {
        let n = self.len.load(Ordering::Relaxed);
        if n > 0 {
            self.jumps.fetch_add(1, Ordering::Relaxed);
        }
        if n < HISTORY_LEN {
            self.frames[n].store(frame, Ordering::Relaxed);
            self.heard_ns[n].store(heard_ns, Ordering::Relaxed);
            // Release: a reader that sees the new length sees the entry.
            self.len.store(n + 1, Ordering::Release);
        }
    }

    /// Jumps of the playback clock after its first stamp (underruns, device stalls).
    pub(super) fn jumps(&self) -> u64 {
        self.jumps.load(Ordering::Relaxed)
    }

    /// When frame `frame` was (or will be) heard, ns after the base: from the stamp of the
    /// stretch it was played in. None before the first callback.
    pub(super) fn heard_ns(&self, frame: f64, rate_hz: u32) -> Option<f64> {
        let n = self.len.load(Ordering::Acquire);
        let mut best = None;
        for i in 0..n {
            let f = self.frames[i].load(Ordering::Relaxed);
            // The first stretch also covers frames before it (negative offsets).
            if i == 0 || f as f64 <= frame {
                best = Some((f, self.heard_ns[i].load(Ordering::Relaxed)));
            }
        }
        let (f, h) = best?;
        Some(h as f64 + (frame - f as f64) * 1e9 / f64::from(rate_hz))
    }

    /// The largest jump, ms (0 without any): how far one stretch moved against the previous one.
    pub(super) fn largest_jump_ms(&self, rate_hz: u32) -> f64 {
        let n = self.len.load(Ordering::Acquire);
        (1..n)
            .map(|i| {
                let (f0, h0) = (
                    self.frames[i - 1].load(Ordering::Relaxed),
                    self.heard_ns[i - 1].load(Ordering::Relaxed),
                );
                let (f1, h1) = (
                    self.frames[i].load(Ordering::Relaxed),
                    self.heard_ns[i].load(Ordering::Relaxed),
                );
                let predicted = h0 as f64 + (f1 - f0) as f64 * 1e9 / f64::from(rate_hz);
                (h1 as f64 - predicted).abs() * 1e-6
            })
            .fold(0.0, f64::max)
    }
}

/// The callback's side of the history: the last stamp, to see when the next one jumps.
#[derive(Debug, Default)]
pub(super) struct JumpDetector {
    last: Option<(u64, u64)>,
}

impl JumpDetector {
    /// Notes this callback's stamp; records it in `history` when it starts a new stretch.
    pub(super) fn note(&mut self, history: &History, frame: u64, heard_ns: u64, rate_hz: u32) {
        let jumped = match self.last {
            None => true,
            Some((f0, h0)) => {
                let predicted = h0 as i128
                    + (i128::from(frame) - i128::from(f0)) * 1_000_000_000 / i128::from(rate_hz);
                (i128::from(heard_ns) - predicted).unsigned_abs() > u128::from(JUMP_NS)
            }
        };
        if jumped {
            history.push(frame, heard_ns);
            self.last = Some((frame, heard_ns));
        }
        // Within a stretch the reference stays its first stamp: slow drift accumulates until it
        // too counts as a jump, rather than creeping past unrecorded.
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RATE: u32 = 16_000;
    /// Frames per callback and its length in ns at RATE.
    const PERIOD: u64 = 160;
    const PERIOD_NS: u64 = 10_000_000;

    #[test]
    fn steady_callbacks_keep_one_stretch_and_jitter_is_not_a_jump() {
        let h = History::new();
        let mut d = JumpDetector::default();
        for k in 0..100u64 {
            // ±1 ms wake-up jitter.
            let jitter = if k % 2 == 1 { 1_000_000 } else { 0 };
            d.note(&h, k * PERIOD, 50_000_000 + k * PERIOD_NS + jitter, RATE);
        }
        assert_eq!(h.jumps(), 0);
        assert_eq!(h.largest_jump_ms(RATE), 0.0);
        // Frame 8000 (0.5 s in) is heard 0.5 s after the first frame.
        let ns = h.heard_ns(8000.0, RATE).expect("stamped");
        assert!((ns - 550_000_000.0).abs() < 1.0, "{ns}");
    }

    #[test]
    fn an_underrun_splits_the_clip_into_stretches_heard_at_their_own_times() {
        let h = History::new();
        let mut d = JumpDetector::default();
        assert!(
            h.heard_ns(0.0, RATE).is_none(),
            "nothing before the first callback"
        );
        for k in 0..100u64 {
            // From callback 40 on, everything is heard 100 ms later (an underrun).
            let late = if k >= 40 { 100_000_000 } else { 0 };
            d.note(&h, k * PERIOD, k * PERIOD_NS + late, RATE);
        }
        assert_eq!(h.jumps(), 1);
        assert!((h.largest_jump_ms(RATE) - 100.0).abs() < 1e-6);
        // Before the underrun: the first stretch's time; after it: 100 ms later.
        let before = h.heard_ns(39.0 * PERIOD as f64, RATE).expect("stamped");
        let after = h.heard_ns(40.0 * PERIOD as f64, RATE).expect("stamped");
        assert!((before - 390_000_000.0).abs() < 1.0, "{before}");
        assert!((after - 500_000_000.0).abs() < 1.0, "{after}");
    }

    #[test]
    fn slow_drift_is_recorded_once_it_adds_up_and_the_history_is_bounded() {
        let h = History::new();
        let mut d = JumpDetector::default();
        // 0.5 ms of drift per callback: a jump every 9 callbacks (4.5 ms > 4 ms).
        for k in 0..20u64 {
            d.note(&h, k * PERIOD, k * (PERIOD_NS + 500_000), RATE);
        }
        assert_eq!(h.jumps(), 2);
        let h = History::new();
        let mut d = JumpDetector::default();
        for k in 0..(HISTORY_LEN as u64 + 10) {
            // Every callback 10 ms later than the one before predicts.
            d.note(&h, k * PERIOD, k * 2 * PERIOD_NS, RATE);
        }
        assert_eq!(h.jumps(), HISTORY_LEN as u64 + 9, "every jump counted");
        assert!(
            h.heard_ns(1e9, RATE).is_some(),
            "the kept ones still answer"
        );
    }
}
