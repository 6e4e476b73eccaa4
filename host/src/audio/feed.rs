//! The audio callback's side of playback: what it plays from (a whole clip, or a stream's ring
//! as it fills), the frames it hands the device, and the stamps it publishes for the playback
//! clock. Everything here runs on cpal's thread: it allocates nothing, takes no lock and logs
//! nothing.

use super::stamp::{Callback, Heard, History, JumpDetector, Stamp};
use cpal::traits::DeviceTrait;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

/// How often a stream made the sound wait, and for how long in all.
#[derive(Debug, Default)]
pub(super) struct Pauses {
    pub(super) count: AtomicU64,
    pub(super) frames: AtomicU64,
}

/// The sound in the device's sample format.
pub(super) enum Pcms {
    I16(Pcm<i16>),
    F32(Pcm<f32>),
}

/// A sample the device takes, from nod's float samples.
pub(super) trait FromF32: Copy {
    fn from_f32(v: f32) -> Self;
}

impl FromF32 for i16 {
    /// Bit-exact for samples that came from 16-bit integers.
    fn from_f32(v: f32) -> Self {
        (v * 32768.0).round().clamp(-32768.0, 32767.0) as i16
    }
}

impl FromF32 for f32 {
    fn from_f32(v: f32) -> Self {
        v
    }
}

/// Builds the output stream whose callback is `feed`'s.
pub(super) fn output_stream<T: cpal::SizedSample + FromF32 + Send + Sync + 'static>(
    dev: &cpal::Device,
    config: cpal::StreamConfig,
    mut feed: Feed<T>,
    silence: T,
    errors: &Arc<AtomicU64>,
) -> Result<cpal::Stream, cpal::Error> {
    let errors = Arc::clone(errors);
    let mut pace = Pace::default();
    let (scheduling, rate, channels) = (
        Arc::clone(&feed.links.scheduling),
        feed.links.rate_hz,
        feed.links.channels.max(1),
    );
    dev.build_output_stream::<T, _, _>(
        config,
        move |out, info| {
            // On cpal's own thread, once the device is seen to pace its callbacks: an
            // underrun under load is a gap in the sound (see `sched::AUDIO`). Quietly: this thread must
            // not print; nod speak reports it.
            if let Some(paced) = pace.note(out.len() / channels, rate) {
                let got = match paced {
                    true => crate::sched::promote_quietly(crate::sched::AUDIO).max(1),
                    false => 1,
                };
                scheduling.store(got, Ordering::Relaxed);
            }
            feed.fill(out, info, silence)
        },
        // Counted, not logged: this may run on the audio thread. `nod speak` reports the count.
        move |_e: cpal::Error| {
            errors.fetch_add(1, Ordering::Relaxed);
        },
        None,
    )
}

/// Whether a device paces its callbacks, from its first [`Pace::CALLBACKS`]: a sink that takes
/// sound as fast as it comes (a file, a null device) would spin a core at real-time priority,
/// so only a paced one's callback thread asks for it.
#[derive(Debug, Default)]
pub(super) struct Pace {
    pub(super) callbacks: u32,
    pub(super) frames: u64,
    pub(super) first: Option<Instant>,
}

impl Pace {
    pub(super) const CALLBACKS: u32 = 8;

    /// Notes a callback of `frames` at `rate`; once, after the first few: whether they came
    /// at least half as slowly as their sound lasts.
    fn note(&mut self, frames: usize, rate: u32) -> Option<bool> {
        let now = Instant::now();
        let first = *self.first.get_or_insert(now);
        self.callbacks = self.callbacks.saturating_add(1);
        if self.callbacks > Self::CALLBACKS {
            return None;
        }
        // The first callback's sound is not waited for (the device's buffer is filling).
        if self.callbacks > 1 {
            self.frames += frames as u64;
        }
        if self.callbacks < Self::CALLBACKS {
            return None;
        }
        let sound_s = self.frames as f64 / f64::from(rate.max(1));
        Some(now.duration_since(first).as_secs_f64() >= sound_s / 2.0)
    }
}

/// What the callback shares with the rest: where it publishes, and when time 0 was.
#[derive(Clone)]
pub(super) struct Links {
    pub(super) channels: usize,
    pub(super) rate_hz: u32,
    pub(super) stamp: Arc<Stamp>,
    pub(super) history: Arc<History>,
    pub(super) finished: Arc<AtomicBool>,
    pub(super) starved: Arc<AtomicBool>,
    pub(super) pauses: Arc<Pauses>,
    pub(super) frames: Arc<AtomicU64>,
    pub(super) silenced: Arc<AtomicBool>,
    /// The callback thread's SCHED_FIFO priority: 0 not yet known, 1 normal scheduling.
    pub(super) scheduling: Arc<std::sync::atomic::AtomicU8>,
    pub(super) base: Instant,
}

impl Links {
    /// Fresh links for `frames` of sound (u64::MAX: a stream, until it ends), time 0 now.
    pub(super) fn new(channels: usize, rate_hz: u32, frames: u64) -> Self {
        Self {
            channels,
            rate_hz,
            stamp: Arc::new(Stamp::new()),
            history: Arc::new(History::new()),
            finished: Arc::new(AtomicBool::new(false)),
            starved: Arc::new(AtomicBool::new(false)),
            pauses: Arc::new(Pauses::default()),
            frames: Arc::new(AtomicU64::new(frames)),
            silenced: Arc::new(AtomicBool::new(false)),
            scheduling: Arc::default(),
            base: Instant::now(),
        }
    }
}

/// What the callback plays from.
pub(super) enum Pcm<T> {
    /// A whole clip, converted before the stream started.
    Clip(Arc<[T]>),
    /// A stream, as it arrives.
    Ring(Ring),
}

/// A stream's ring, and whether the sound is playing from it or waiting for it to fill.
pub(super) struct Ring {
    pub(super) rx: rtrb::Consumer<f32>,
    /// Frames to gather before playing, and again after running out.
    pub(super) hold: usize,
    pub(super) playing: bool,
    /// Whether any of it has played yet (the wait for the first sound is not a pause).
    pub(super) started: bool,
    /// Whether the last callback ran short of it.
    pub(super) waiting: bool,
    pub(super) ended: Arc<AtomicBool>,
}

impl Ring {
    /// How many of `want` frames to play now; `None` once the stream has ended (the callback
    /// plays what is left, then silence that counts as frames, as a clip's after its end: the
    /// clock runs on rather than jumping by the rest of the callback).
    pub(super) fn take(&mut self, want: usize) -> Option<usize> {
        // `ended` first: the reader sets it after its last push, so all of it is then here.
        if self.ended.load(Ordering::Acquire) {
            return None;
        }
        let there = self.rx.slots();
        if !self.playing && there >= self.hold {
            self.playing = true;
        }
        if !self.playing {
            return Some(0);
        }
        let n = there.min(want);
        if n < want {
            // Ran out mid-speech: gather the hold again rather than stutter.
            self.playing = false;
        }
        Some(n)
    }
}

/// The callback's state: the sound, where it is, and the published stamps.
pub(super) struct Feed<T> {
    pub(super) pcm: Pcm<T>,
    pub(super) next: u64,
    pub(super) links: Links,
    pub(super) jumps: JumpDetector,
}

impl<T: FromF32> Feed<T> {
    pub(super) fn new(pcm: Pcm<T>, links: Links) -> Self {
        Self {
            pcm,
            next: 0,
            links,
            jumps: JumpDetector::default(),
        }
    }

    /// The audio callback: copy, publish the stamps; nothing else (real-time path).
    pub(super) fn fill(&mut self, out: &mut [T], info: &cpal::OutputCallbackInfo, silence: T) {
        let channels = self.links.channels.max(1);
        let want = out.len() / channels;
        if self.links.silenced.load(Ordering::Acquire) {
            self.silence(out, info, want, silence);
            return;
        }
        // Frames of the sound handed to the device now (silence past its end counts: the
        // clock runs on after the last word as it did during it).
        let handed = match &mut self.pcm {
            Pcm::Clip(_) => want,
            Pcm::Ring(r) => r.take(want).unwrap_or(want),
        };
        self.stamp(info, handed);
        let mut frames = out.chunks_mut(channels);
        match &mut self.pcm {
            Pcm::Clip(pcm) => {
                for (i, f) in frames.by_ref().enumerate() {
                    f.fill(pcm.get(self.next as usize + i).copied().unwrap_or(silence));
                }
                if self.next + want as u64 >= pcm.len() as u64 {
                    self.links.finished.store(true, Ordering::Release);
                }
            }
            Pcm::Ring(r) => {
                let ended = r.ended.load(Ordering::Acquire);
                let from_ring = handed.min(r.rx.slots());
                if let Ok(chunk) = r.rx.read_chunk(from_ring) {
                    // The chunk first: zip asks its left side first, and a frame taken
                    // from the output for a sample that is not there would go unfilled.
                    for (v, f) in chunk.into_iter().zip(frames.by_ref()) {
                        f.fill(T::from_f32(v));
                    }
                }
                let waiting = handed < want && !ended;
                r.started |= from_ring > 0;
                if waiting && r.started {
                    let p = &self.links.pauses;
                    if !r.waiting {
                        p.count.fetch_add(1, Ordering::Relaxed);
                    }
                    p.frames
                        .fetch_add((want - handed) as u64, Ordering::Relaxed);
                }
                r.waiting = waiting;
                self.links.starved.store(waiting, Ordering::Release);
                if ended && r.rx.is_empty() && !self.links.finished.load(Ordering::Relaxed) {
                    let end = self.next + from_ring as u64;
                    self.links.frames.store(end, Ordering::Release);
                    self.links.finished.store(true, Ordering::Release);
                }
            }
        }
        for f in frames {
            f.fill(silence);
        }
        self.next += handed as u64;
    }

    /// Silenced: silence that counts as frames (the clock runs on), a stream's sound taken and
    /// discarded as it comes (its writer is not held back by a ring nobody plays from).
    fn silence(&mut self, out: &mut [T], info: &cpal::OutputCallbackInfo, want: usize, silence: T) {
        self.stamp(info, want);
        out.fill(silence);
        if let Pcm::Ring(r) = &mut self.pcm {
            if let Ok(chunk) = r.rx.read_chunk(r.rx.slots()) {
                chunk.commit_all();
            }
            r.waiting = false;
            self.links.starved.store(false, Ordering::Release);
        }
        self.next += want as u64;
    }

    /// Publishes which frames this callback hands over and when the first is heard.
    fn stamp(&mut self, info: &cpal::OutputCallbackInfo, handed: usize) {
        let l = &self.links;
        let ts = info.timestamp();
        let delay = ts.playback.saturating_duration_since(ts.callback);
        let now = Instant::now().duration_since(l.base);
        let (now_ns, heard_ns) = (now.as_nanos() as u64, (now + delay).as_nanos() as u64);
        let frame = self.next;
        l.stamp.publish(Heard {
            frame,
            end: frame + handed as u64,
            heard_ns,
            at_ns: now_ns,
        });
        // A callback that hands nothing (a stream being waited for) starts no stretch: the
        // next one that plays does, as a jump.
        if handed > 0 {
            let at = Callback {
                frame,
                heard_ns,
                now_ns,
            };
            self.jumps.note(&l.history, at, l.rate_hz);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::playback::Silencer;
    use super::super::stamp::HeardNs;
    use super::*;
    use std::time::Duration;

    #[test]
    fn the_playback_callback_neither_allocates_nor_blocks_and_publishes_its_clock() {
        let pcm: Arc<[i16]> = (0..1000).map(|i| i as i16).collect();
        let links = Links::new(2, 16_000, 1000);
        let (stamp, finished, history) = (
            Arc::clone(&links.stamp),
            Arc::clone(&links.finished),
            Arc::clone(&links.history),
        );
        let mut feed = Feed::new(Pcm::Clip(pcm), links);
        let at = cpal::StreamInstant::from_nanos(1_000_000);
        let later = cpal::StreamInstant::from_nanos(21_000_000);
        let info = cpal::OutputCallbackInfo::new(cpal::OutputStreamTimestamp {
            callback: at,
            playback: later,
        });
        let mut out = [0i16; 512];
        assert_no_alloc::assert_no_alloc(|| {
            feed.fill(&mut out, &info, 0);
            feed.fill(&mut out, &info, 0);
        });
        // Interleaved stereo: each frame carries the sample on both channels.
        assert_eq!(&out[..4], &[256, 256, 257, 257]);
        let Heard {
            frame,
            end,
            heard_ns,
            ..
        } = stamp.read().expect("published");
        assert_eq!(frame, 256, "the second callback started at frame 256");
        assert_eq!(end, 512, "and handed 256 frames to the device");
        // Heard 20 ms (playback − callback) after the callback ran.
        assert!(heard_ns >= 20_000_000, "{heard_ns}");
        assert!(
            matches!(history.heard_ns(256.0, 16_000), HeardNs::At(_)),
            "the latest stretch is kept"
        );
        assert!(!finished.load(Ordering::Acquire));
        for _ in 0..3 {
            feed.fill(&mut out, &info, 0);
        }
        assert!(finished.load(Ordering::Acquire));
        assert!(out[250..].iter().all(|s| *s == 0), "silence after the clip");
    }

    #[test]
    fn only_a_device_that_paces_its_callbacks_is_seen_as_paced() {
        let mut unpaced = Pace::default();
        let seen: Vec<_> = (0..20).filter_map(|_| unpaced.note(512, 16_000)).collect();
        assert_eq!(
            seen,
            [false],
            "decided once: callbacks as fast as they can come"
        );
        let mut paced = Pace::default();
        let mut seen = Vec::new();
        for _ in 0..Pace::CALLBACKS {
            // 2 ms of sound a callback, 2 ms apart: paced as a real device paces them.
            std::thread::sleep(Duration::from_millis(2));
            seen.extend(paced.note(32, 16_000));
        }
        assert_eq!(seen, [true]);
    }

    /// Links for a feed under test, mono at 16 kHz.
    fn test_links() -> Links {
        Links::new(1, 16_000, u64::MAX)
    }

    #[test]
    fn a_stream_plays_once_its_hold_has_come_and_waits_when_it_runs_short() {
        let (mut tx, rx) = rtrb::RingBuffer::new(1000);
        let ended = Arc::new(AtomicBool::new(false));
        let links = test_links();
        let (stamp, starved, pauses, frames, finished) = (
            Arc::clone(&links.stamp),
            Arc::clone(&links.starved),
            Arc::clone(&links.pauses),
            Arc::clone(&links.frames),
            Arc::clone(&links.finished),
        );
        let ring = Ring {
            rx,
            hold: 150,
            playing: false,
            started: false,
            waiting: false,
            ended: Arc::clone(&ended),
        };
        let mut feed = Feed::new(Pcm::Ring(ring), links);
        let at = cpal::StreamInstant::from_nanos(1_000_000);
        let info = cpal::OutputCallbackInfo::new(cpal::OutputStreamTimestamp {
            callback: at,
            playback: at,
        });
        let mut out = [1i16; 100];
        let mut push = |n: usize, from: usize| {
            for i in from..from + n {
                tx.push(i as f32 / 32768.0).expect("room");
            }
        };
        push(100, 0);
        let mut fill = |out: &mut [i16]| {
            assert_no_alloc::assert_no_alloc(|| feed.fill(out, &info, 0));
        };
        fill(&mut out);
        assert!(
            out.iter().all(|s| *s == 0),
            "held back: 100 of 150 frames came"
        );
        assert_eq!(stamp.read().map(|h| (h.frame, h.end)), Some((0, 0)));
        assert!(
            starved.load(Ordering::Acquire),
            "the clock waits for the stream"
        );
        push(100, 100);
        fill(&mut out);
        assert_eq!(out[0], 0);
        assert_eq!(out[99], 99);
        assert!(!starved.load(Ordering::Acquire));
        // 100 left, then 50 more: the next callback plays them all; then it runs short.
        fill(&mut out);
        assert_eq!((out[0], out[99]), (100, 199));
        push(50, 200);
        fill(&mut out);
        assert_eq!(
            (out[0], out[49], out[50]),
            (200, 249, 0),
            "what came, then silence"
        );
        assert_eq!(stamp.read().map(|h| (h.frame, h.end)), Some((200, 250)));
        assert!(starved.load(Ordering::Acquire));
        assert_eq!(pauses.count.load(Ordering::Relaxed), 1);
        // Short of the hold again: still waiting, the same pause.
        push(100, 250);
        fill(&mut out);
        assert!(out.iter().all(|s| *s == 0), "gathering the hold again");
        assert_eq!(pauses.count.load(Ordering::Relaxed), 1);
        assert_eq!(pauses.frames.load(Ordering::Relaxed), 150);
        // The stream ends: what is there plays, then silence as after a clip.
        ended.store(true, Ordering::Release);
        fill(&mut out);
        assert_eq!((out[0], out[99]), (250, 349));
        assert_eq!(frames.load(Ordering::Acquire), 350, "its length, now known");
        assert!(finished.load(Ordering::Acquire));
        assert!(
            !starved.load(Ordering::Acquire),
            "an ended stream is not waited for"
        );
        fill(&mut out);
        assert_eq!(stamp.read().map(|h| (h.frame, h.end)), Some((350, 450)));
        assert!(out.iter().all(|s| *s == 0));
    }

    #[test]
    fn silenced_the_sound_stops_at_the_next_callback_and_the_stream_is_drained() {
        let (mut tx, rx) = rtrb::RingBuffer::new(1000);
        let links = test_links();
        let (stamp, silenced) = (Arc::clone(&links.stamp), Arc::clone(&links.silenced));
        let ring = Ring {
            rx,
            hold: 1,
            playing: false,
            started: false,
            waiting: false,
            ended: Arc::new(AtomicBool::new(false)),
        };
        let mut feed = Feed::new(Pcm::Ring(ring), links);
        let at = cpal::StreamInstant::from_nanos(1_000_000);
        let info = cpal::OutputCallbackInfo::new(cpal::OutputStreamTimestamp {
            callback: at,
            playback: at,
        });
        for i in 0..900 {
            tx.push(0.5 + i as f32 * 1e-4).expect("room");
        }
        let mut out = [0i16; 100];
        feed.fill(&mut out, &info, 0);
        assert!(out.iter().all(|s| *s > 0), "playing");
        Silencer(silenced).silence();
        assert_no_alloc::assert_no_alloc(|| feed.fill(&mut out, &info, 0));
        assert!(out.iter().all(|s| *s == 0), "silent from the next callback");
        assert_eq!(
            tx.slots(),
            1000,
            "what was still to play was taken and discarded"
        );
        assert_eq!(
            stamp.read().map(|h| (h.frame, h.end)),
            Some((100, 200)),
            "and the clock runs on through the silence"
        );
    }
}
