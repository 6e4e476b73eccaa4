//! When the audio being played is heard: the playback callback's stamps, shared without locks.
//!
//! The callback publishes, each time it runs, which frame of the clip it starts and when that
//! frame will be heard (the latest stamp: what the head follows). An underrun delays everything
//! after it, so a single latest stamp cannot say when an earlier stretch was heard; the callback
//! also keeps the stamp that starts each stretch of steady playback (a [`History`] of at most
//! [`HISTORY_LEN`] jumps, preallocated), which is what a sync measurement must use.

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

/// One callback's stamp: it ran `at_ns` after a base instant, handed frames `frame..end` of
/// the clip to the device, and `frame` is heard `heard_ns` after the base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Heard {
    pub(super) frame: u64,
    pub(super) end: u64,
    pub(super) heard_ns: u64,
    pub(super) at_ns: u64,
}

/// The latest [`Heard`], published by the callback through a seqlock of atomics.
#[derive(Debug)]
pub(super) struct Stamp {
    seq: AtomicU64,
    frame: AtomicU64,
    end: AtomicU64,
    heard_ns: AtomicU64,
    at_ns: AtomicU64,
}

impl Stamp {
    pub(super) fn new() -> Self {
        Self {
            seq: AtomicU64::new(0),
            frame: AtomicU64::new(0),
            end: AtomicU64::new(0),
            heard_ns: AtomicU64::new(0),
            at_ns: AtomicU64::new(0),
        }
    }

    /// A seqlock write: a reader never sees a frame with another callback's time.
    pub(super) fn publish(&self, h: Heard) {
        self.seq.fetch_add(1, Ordering::AcqRel);
        self.frame.store(h.frame, Ordering::Release);
        self.end.store(h.end, Ordering::Release);
        self.heard_ns.store(h.heard_ns, Ordering::Release);
        self.at_ns.store(h.at_ns, Ordering::Release);
        self.seq.fetch_add(1, Ordering::AcqRel);
    }

    /// The latest stamp, or None before the first callback.
    pub(super) fn read(&self) -> Option<Heard> {
        loop {
            let s0 = self.seq.load(Ordering::Acquire);
            if s0 == 0 {
                return None;
            }
            let h = Heard {
                frame: self.frame.load(Ordering::Acquire),
                end: self.end.load(Ordering::Acquire),
                heard_ns: self.heard_ns.load(Ordering::Acquire),
                at_ns: self.at_ns.load(Ordering::Acquire),
            };
            if s0.is_multiple_of(2) && self.seq.load(Ordering::Acquire) == s0 {
                return Some(h);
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

/// When a frame was heard, as far as the stamps can tell ([`History::heard_ns`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum HeardNs {
    /// No callback yet.
    Unknown,
    /// Then, ns after the base.
    At(f64),
    /// It was queued in the device when the clock jumped: heard either on the old time or
    /// the new one, which the stamps cannot tell apart.
    Ambiguous,
}

/// The stamps that start each stretch of steady playback. One writer (the callback), any number
/// of readers; entries below `len` are never written again.
#[derive(Debug)]
pub(super) struct History {
    len: AtomicUsize,
    jumps: AtomicU64,
    /// The first frame of the callback that saw the jump.
    frames: [AtomicU64; HISTORY_LEN],
    /// When it is heard.
    heard_ns: [AtomicU64; HISTORY_LEN],
    /// Frames before it that were queued in the device (the ambiguous ones).
    queued: [AtomicU64; HISTORY_LEN],
}

impl History {
    pub(super) fn new() -> Self {
        Self {
            len: AtomicUsize::new(0),
            jumps: AtomicU64::new(0),
            frames: std::array::from_fn(|_| AtomicU64::new(0)),
            heard_ns: std::array::from_fn(|_| AtomicU64::new(0)),
            queued: std::array::from_fn(|_| AtomicU64::new(0)),
        }
    }

    /// Records a stretch's first stamp (the callback's side: no allocation, no lock).
    fn push(&self, frame: u64, heard_ns: u64, queued: u64) {
        let n = self.len.load(Ordering::Relaxed);
        if n > 0 {
            self.jumps.fetch_add(1, Ordering::Relaxed);
        }
        if n < HISTORY_LEN {
            self.frames[n].store(frame, Ordering::Relaxed);
            self.heard_ns[n].store(heard_ns, Ordering::Relaxed);
            self.queued[n].store(queued, Ordering::Relaxed);
            // Release: a reader that sees the new length sees the entry.
            self.len.store(n + 1, Ordering::Release);
        }
    }

    fn entry(&self, i: usize) -> (u64, u64) {
        (
            self.frames[i].load(Ordering::Relaxed),
            self.heard_ns[i].load(Ordering::Relaxed),
        )
    }

    /// Jumps of the playback clock after its first stamp (underruns, device stalls).
    pub(super) fn jumps(&self) -> u64 {
        self.jumps.load(Ordering::Relaxed)
    }

    /// When frame `frame` was (or will be) heard: from the stamp of the stretch it was played
    /// in.
    pub(super) fn heard_ns(&self, frame: f64, rate_hz: u32) -> HeardNs {
        let n = self.len.load(Ordering::Acquire);
        let mut best = None;
        for i in 0..n {
            let (f, h) = self.entry(i);
            let queued = self.queued[i].load(Ordering::Relaxed) as f64;
            // The first stretch also covers frames before it (negative offsets).
            if i == 0 || f as f64 <= frame {
                best = Some((f, h));
            } else if f as f64 - queued <= frame {
                return HeardNs::Ambiguous;
            } else {
                break; // stretches start at increasing frames
            }
        }
        match best {
            None => HeardNs::Unknown,
            Some((f, h)) => HeardNs::At(h as f64 + (frame - f as f64) * 1e9 / f64::from(rate_hz)),
        }
    }

    /// The largest jump, ms (0 without any): how far one stretch moved against the previous one.
    pub(super) fn largest_jump_ms(&self, rate_hz: u32) -> f64 {
        let n = self.len.load(Ordering::Acquire);
        (1..n)
            .map(|i| {
                let ((f0, h0), (f1, h1)) = (self.entry(i - 1), self.entry(i));
                let predicted = h0 as f64 + (f1 as f64 - f0 as f64) * 1e9 / f64::from(rate_hz);
                (h1 as f64 - predicted).abs() * 1e-6
            })
            .fold(0.0, f64::max)
    }
}

/// A jump smaller than this leaves no frame ambiguous: whichever time a queued frame was heard
/// on, the two differ by less than this (well inside the 10 ms sync goal). JACK reports its
/// delay in periods (5.3 ms), so larger jitter than that is taken for a real jump.
pub(super) const AMBIGUOUS_NS: u64 = 10_000_000;

/// The callback's side of the history: the last stamp, to see when the next one jumps.
#[derive(Debug, Default)]
pub(super) struct JumpDetector {
    last: Option<(u64, u64)>,
}

impl JumpDetector {
    /// Notes this callback's stamp; records it in `history` when it starts a new stretch.
    ///
    /// The frames queued in the device ahead of this callback's first frame, as the device
    /// reports now, are ambiguous after a large jump: after a freeze they were heard on the new
    /// time; after an underrun the device reports nothing queued, as it had played them all on
    /// the old one.
    pub(super) fn note(&mut self, history: &History, at: Callback, rate_hz: u32) {
        let Callback {
            frame,
            heard_ns,
            now_ns,
        } = at;
        let jump_ns = match self.last {
            None => None,
            Some((f0, h0)) => {
                let predicted = h0 as i128
                    + (i128::from(frame) - i128::from(f0)) * 1_000_000_000 / i128::from(rate_hz);
                Some((i128::from(heard_ns) - predicted).unsigned_abs())
            }
        };
        let queued_ns = match jump_ns {
            Some(j) if j <= u128::from(JUMP_NS) => return,
            Some(j) if j > u128::from(AMBIGUOUS_NS) => heard_ns.saturating_sub(now_ns),
            _ => 0,
        };
        let queued = (u128::from(queued_ns) * u128::from(rate_hz) / 1_000_000_000) as u64;
        history.push(frame, heard_ns, queued);
        // Within a stretch the reference stays its first stamp: slow drift accumulates until it
        // too counts as a jump, rather than creeping past unrecorded.
        self.last = Some((frame, heard_ns));
    }
}

/// One callback, as the jump detector sees it (ns after the base instant).
#[derive(Debug, Clone, Copy)]
pub(super) struct Callback {
    /// The first frame it hands to the device.
    pub(super) frame: u64,
    /// When that frame is heard.
    pub(super) heard_ns: u64,
    /// When the callback ran.
    pub(super) now_ns: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    const RATE: u32 = 16_000;
    /// Frames per callback and its length in ns at RATE.
    const PERIOD: u64 = 160;
    const PERIOD_NS: u64 = 10_000_000;

    /// A callback with nothing queued before its first frame (heard as it runs).
    fn at(frame: u64, heard_ns: u64) -> Callback {
        Callback {
            frame,
            heard_ns,
            now_ns: heard_ns,
        }
    }

    #[test]
    fn the_sound_queued_when_the_clock_jumped_is_left_ambiguous() {
        let h = History::new();
        let mut d = JumpDetector::default();
        const QUEUED_NS: u64 = 30_000_000;
        for k in 0..60u64 {
            // From callback 40 on, the device froze for 100 ms with 30 ms queued in it.
            let now_ns = k * PERIOD_NS + if k >= 40 { 100_000_000 } else { 0 };
            let cb = Callback {
                frame: k * PERIOD,
                heard_ns: now_ns + QUEUED_NS,
                now_ns,
            };
            d.note(&h, cb, RATE);
        }
        assert_eq!(h.jumps(), 1);
        // Before the 30 ms (480 frames) queued ahead of callback 40: the old time.
        let old = h.heard_ns(5919.0, RATE);
        assert_eq!(old, HeardNs::At(369_937_500.0 + QUEUED_NS as f64));
        // The queued ones: either; from callback 40's first frame on, 100 ms late.
        assert_eq!(h.heard_ns(5920.0, RATE), HeardNs::Ambiguous);
        assert_eq!(h.heard_ns(6399.0, RATE), HeardNs::Ambiguous);
        assert_eq!(
            h.heard_ns(6400.0, RATE),
            HeardNs::At(400_000_000.0 + 100_000_000.0 + QUEUED_NS as f64)
        );
    }

    #[test]
    fn after_an_underrun_or_a_small_jump_no_frame_is_ambiguous() {
        const QUEUED_NS: u64 = 30_000_000;
        // (jump at callback 40, what the device reports queued from then on)
        for (jump_ns, queued_after) in [(100_000_000, 0), (6_000_000, QUEUED_NS)] {
            let h = History::new();
            let mut d = JumpDetector::default();
            for k in 0..60u64 {
                let now_ns = k * PERIOD_NS + if k >= 40 { jump_ns } else { 0 };
                let queued = if k >= 40 { queued_after } else { QUEUED_NS };
                let cb = Callback {
                    frame: k * PERIOD,
                    heard_ns: now_ns + queued,
                    now_ns,
                };
                d.note(&h, cb, RATE);
            }
            assert_eq!(h.jumps(), 1, "jump {jump_ns}");
            for frame in [5919.0, 6000.0, 6399.0, 6400.0] {
                assert!(
                    matches!(h.heard_ns(frame, RATE), HeardNs::At(_)),
                    "jump {jump_ns}, frame {frame}"
                );
            }
        }
    }

    #[test]
    fn steady_callbacks_keep_one_stretch_and_jitter_is_not_a_jump() {
        let h = History::new();
        let mut d = JumpDetector::default();
        for k in 0..100u64 {
            // ±1 ms wake-up jitter.
            let jitter = if k % 2 == 1 { 1_000_000 } else { 0 };
            d.note(
                &h,
                at(k * PERIOD, 50_000_000 + k * PERIOD_NS + jitter),
                RATE,
            );
        }
        assert_eq!(h.jumps(), 0);
        assert_eq!(h.largest_jump_ms(RATE), 0.0);
        // Frame 8000 (0.5 s in) is heard 0.5 s after the first frame.
        assert_eq!(h.heard_ns(8000.0, RATE), HeardNs::At(550_000_000.0));
    }

    #[test]
    fn an_underrun_splits_the_clip_into_stretches_heard_at_their_own_times() {
        let h = History::new();
        let mut d = JumpDetector::default();
        assert!(
            h.heard_ns(0.0, RATE) == HeardNs::Unknown,
            "nothing before the first callback"
        );
        for k in 0..100u64 {
            // From callback 40 on, everything is heard 100 ms later (an underrun).
            let late = if k >= 40 { 100_000_000 } else { 0 };
            d.note(&h, at(k * PERIOD, k * PERIOD_NS + late), RATE);
        }
        assert_eq!(h.jumps(), 1);
        assert!((h.largest_jump_ms(RATE) - 100.0).abs() < 1e-6);
        // Before the underrun: the first stretch's time; after it: 100 ms later.
        let before = h.heard_ns(39.0 * PERIOD as f64, RATE);
        let after = h.heard_ns(40.0 * PERIOD as f64, RATE);
        assert_eq!(before, HeardNs::At(390_000_000.0));
        assert_eq!(after, HeardNs::At(500_000_000.0));
    }

    #[test]
    fn slow_drift_is_recorded_once_it_adds_up_and_the_history_is_bounded() {
        let h = History::new();
        let mut d = JumpDetector::default();
        // 0.5 ms of drift per callback: a jump every 9 callbacks (4.5 ms > 4 ms).
        for k in 0..20u64 {
            d.note(&h, at(k * PERIOD, k * (PERIOD_NS + 500_000)), RATE);
        }
        assert_eq!(h.jumps(), 2);
        let h = History::new();
        let mut d = JumpDetector::default();
        for k in 0..(HISTORY_LEN as u64 + 10) {
            // Every callback 10 ms later than the one before predicts.
            d.note(&h, at(k * PERIOD, k * 2 * PERIOD_NS), RATE);
        }
        assert_eq!(h.jumps(), HISTORY_LEN as u64 + 9, "every jump counted");
        assert!(
            matches!(h.heard_ns(1e9, RATE), HeardNs::At(_)),
            "the kept ones still answer"
        );
    }
}
