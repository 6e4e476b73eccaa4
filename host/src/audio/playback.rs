//! Playing speech aloud with cpal, and the playback clock the head follows.
//!
//! The whole clip is converted to the device's rate, channels and sample format before the
//! stream starts; the callback only copies the next samples and publishes when its first frame
//! will be heard (cpal's `OutputCallbackInfo` timestamps: playback − callback is the output
//! delay). It allocates nothing, takes no lock and logs nothing: the mapping is published
//! through a seqlock of atomics.

use super::Resampler;
use super::stamp::{Callback, Heard, HeardNs, History, JumpDetector, Stamp};
use cpal::traits::{DeviceTrait, HostTrait, StreamTrait};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Why audio could not be played.
#[derive(Debug, thiserror::Error)]
pub enum PlaybackError {
    /// No output device at all.
    #[error("no audio output device found (use --no-audio to move the head without sound)")]
    NoDevice,
    /// No output device of that name.
    #[error("no audio output device named `{name}`; devices: {available}")]
    UnknownDevice {
        /// The name asked for.
        name: String,
        /// What there is.
        available: String,
    },
    /// The device refused every configuration tried, or failed to start.
    #[error("audio device `{device}`: {detail} (use --no-audio to move the head without sound)")]
    Device {
        /// The device.
        device: String,
        /// cpal's message.
        detail: String,
    },
}

/// When a second of the clip will be heard ([`Playback::due`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Due {
    /// The device has not called back yet.
    NotStarted,
    /// The device has it and will play it then.
    At(Instant),
    /// Not handed to the device yet: the next callback will say.
    NotHanded {
        /// When the sound handed over so far has all been heard.
        runs_out: Instant,
    },
}

/// When a second of the clip was heard ([`Playback::heard_at`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WhenHeard {
    /// The device has not called back yet.
    NotStarted,
    /// Then.
    At(Instant),
    /// It was queued in the device when the playback clock jumped: heard on the old time
    /// (an underrun) or the new one (a frozen device), which the device's stamps do not tell.
    Ambiguous,
}

/// A clip playing on an output device.
pub struct Playback {
    _stream: cpal::Stream,
    stamp: Arc<Stamp>,
    history: Arc<History>,
    errors: Arc<AtomicU64>,
    finished: Arc<AtomicBool>,
    base: Instant,
    rate: u32,
    device: String,
    frames: u64,
}

impl std::fmt::Debug for Playback {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Playback")
            .field("device", &self.device)
            .field("rate", &self.rate)
            .finish()
    }
}

use super::device_name;

/// The output device called `name` (its description or id), or the default one.
fn pick_device(name: Option<&str>) -> Result<cpal::Device, PlaybackError> {
    let host = cpal::default_host();
    let Some(name) = name else {
        return host.default_output_device().ok_or(PlaybackError::NoDevice);
    };
    let devices: Vec<cpal::Device> = host
        .output_devices()
        .map(Iterator::collect)
        .unwrap_or_default();
    let id = |d: &cpal::Device| d.id().map(|i| i.to_string()).unwrap_or_default();
    if let Some(d) = devices
        .iter()
        .find(|d| device_name(d) == name || id(d) == name)
    {
        return Ok(d.clone());
    }
    let available = devices
        .iter()
        .map(device_name)
        .collect::<Vec<_>>()
        .join(", ");
    Err(PlaybackError::UnknownDevice {
        name: name.to_string(),
        available: if available.is_empty() {
            "none".into()
        } else {
            available
        },
    })
}

impl Playback {
    /// Starts playing `mono` (samples at `rate` Hz, in [-1, 1]) on `device` (None = default).
    /// The clip's own rate is used when the device takes it (bit-exact for 16-bit input);
    /// otherwise it is resampled to 16 kHz.
    pub fn start(mono: &[f32], rate: u32, device: Option<&str>) -> Result<Self, PlaybackError> {
        let dev = pick_device(device)?;
        let name = device_name(&dev);
        let err = |detail: String| PlaybackError::Device {
            device: name.clone(),
            detail,
        };
        let ranges: Vec<_> = dev
            .supported_output_configs()
            .map_err(|e| err(e.to_string()))?
            .collect();
        // 16-bit at the clip's rate first, then float; then 16 kHz.
        let mut chosen = None;
        'search: for want in [rate, super::MODEL_RATE_HZ] {
            for format in [cpal::SampleFormat::I16, cpal::SampleFormat::F32] {
                for r in &ranges {
                    if r.sample_format() == format
                        && r.min_sample_rate() <= want
                        && want <= r.max_sample_rate()
                    {
                        chosen = Some((r.with_sample_rate(want), want));
                        break 'search;
                    }
                }
            }
        }
        let (supported, play_rate) = chosen
            .ok_or_else(|| err(format!("takes neither {rate} Hz nor 16 kHz, as i16 or f32")))?;
        let samples: Vec<f32> = if play_rate == rate {
            mono.to_vec()
        } else {
            let mut r = Resampler::new(rate).map_err(|e| err(e.to_string()))?;
            let mut out = Vec::new();
            r.push(mono, &mut out).map_err(|e| err(e.to_string()))?;
            r.finish(&mut out).map_err(|e| err(e.to_string()))?;
            out
        };
        let channels = usize::from(supported.channels());
        let format = supported.sample_format();
        let mut config = supported.config();
        if let cpal::SupportedBufferSize::Range { min, max } = *supported.buffer_size() {
            // Short callbacks: the device's stamps then say when each stretch is heard to
            // within a callback, and a device that stops calling back is noticed as soon (an
            // ALSA default can hand a third of a second per callback, all of it scheduled
            // blind if the sound server freezes meanwhile).
            let want = play_rate * CALLBACK_MS / 1000;
            config.buffer_size = cpal::BufferSize::Fixed(want.clamp(min, max.max(min)));
        }
        let frames = samples.len() as u64;
        let links = Links {
            channels,
            rate_hz: play_rate,
            stamp: Arc::new(Stamp::new()),
            history: Arc::new(History::new()),
            finished: Arc::new(AtomicBool::new(false)),
            base: Instant::now(),
        };
        let errors = Arc::new(AtomicU64::new(0));
        let stream = match format {
            cpal::SampleFormat::I16 => {
                let pcm: Arc<[i16]> = samples
                    .iter()
                    .map(|s| (s * 32768.0).round().clamp(-32768.0, 32767.0) as i16)
                    .collect();
                output_stream(&dev, config, Feed::new(pcm, links.clone()), 0, &errors)
            }
            _ => output_stream(
                &dev,
                config,
                Feed::new(samples.into(), links.clone()),
                0.0,
                &errors,
            ),
        }
        .map_err(|e| err(e.to_string()))?;
        stream.play().map_err(|e| err(e.to_string()))?;
        Ok(Self {
            _stream: stream,
            stamp: links.stamp,
            history: links.history,
            errors,
            finished: links.finished,
            base: links.base,
            rate: play_rate,
            device: name,
            frames,
        })
    }

    /// The device's name.
    pub fn device(&self) -> &str {
        &self.device
    }

    /// Seconds of the clip heard at `at` (negative before it starts; None before the first
    /// callback). Never beyond what was handed to the device: while the sound stalls, so does
    /// this.
    pub fn position_s(&self, at: Instant) -> Option<f64> {
        let h = self.stamp.read()?;
        let now_ns = at.duration_since(self.base).as_nanos() as f64;
        let rate = f64::from(self.rate);
        let frame = h.frame as f64 + (now_ns - h.heard_ns as f64) * 1e-9 * rate;
        Some(frame.min(h.end as f64) / rate)
    }

    fn instant_from(&self, h: &Heard, t_s: f64) -> Instant {
        let dt = t_s - h.frame as f64 / f64::from(self.rate);
        let ns = h.heard_ns as f64 + dt * 1e9;
        self.base + Duration::from_nanos(ns.max(0.0) as u64)
    }

    /// When the clip's second `t_s` will be heard, as far as the device knows: see [`Due`].
    ///
    /// A device that stopped calling back (a frozen sound server) has stopped playing what it
    /// was handed: its stamps no longer say when the queued sound will be heard (measured from
    /// outside, it is heard as much later as the freeze lasts). Once the callbacks are
    /// [`stalled`] the queued sound counts as not handed, so the head waits for the device.
    pub fn due(&self, t_s: f64) -> Due {
        self.due_at(t_s, Instant::now())
    }

    fn due_at(&self, t_s: f64, now: Instant) -> Due {
        let Some(h) = self.stamp.read() else {
            return Due::NotStarted;
        };
        let rate = f64::from(self.rate);
        let now_ns = now.saturating_duration_since(self.base).as_nanos() as u64;
        if stalled(&h, now_ns, self.rate) && t_s * rate > h.frame as f64 {
            return Due::NotHanded {
                runs_out: self.base + Duration::from_nanos(h.at_ns),
            };
        }
        if t_s * rate <= h.end as f64 {
            Due::At(self.instant_from(&h, t_s))
        } else {
            Due::NotHanded {
                runs_out: self.instant_from(&h, h.end as f64 / rate),
            }
        }
    }

    /// When the clip's second `t_s` was heard, from the stamp of the stretch of playback it was
    /// in: unlike the latest stamp ([`Playback::due`]), right for audio played before an
    /// underrun delayed the rest.
    pub fn heard_at(&self, t_s: f64) -> WhenHeard {
        match self.history.heard_ns(t_s * f64::from(self.rate), self.rate) {
            HeardNs::Unknown => WhenHeard::NotStarted,
            HeardNs::Ambiguous => WhenHeard::Ambiguous,
            HeardNs::At(ns) => WhenHeard::At(self.base + Duration::from_nanos(ns.max(0.0) as u64)),
        }
    }

    /// How often the playback clock jumped (underruns, stalls), and the largest jump, ms.
    pub fn clock_jumps(&self) -> (u64, f64) {
        (
            self.history.jumps(),
            self.history.largest_jump_ms(self.rate),
        )
    }

    /// Errors the device reported while playing (cpal's error callback).
    pub fn stream_errors(&self) -> u64 {
        self.errors.load(Ordering::Relaxed)
    }

    /// True once every sample has been handed to the device.
    pub fn finished(&self) -> bool {
        self.finished.load(Ordering::Acquire)
    }

    /// The clip's length, seconds.
    pub fn duration_s(&self) -> f64 {
        self.frames as f64 / f64::from(self.rate)
    }
}

/// The audio handed to the device per callback, when it lets nod choose, milliseconds.
const CALLBACK_MS: u32 = 32;

/// Whether the device has missed its callbacks: none for three times the length of sound the
/// last one handed over, plus 10 ms of scheduling slack (a healthy device calls back about
/// once per such length).
fn stalled(h: &Heard, now_ns: u64, rate: u32) -> bool {
    let handed_ns = (h.end - h.frame) * 1_000_000_000 / u64::from(rate.max(1));
    now_ns > h.at_ns + 3 * handed_ns + 10_000_000
}

/// Builds the output stream whose callback is `feed`'s.
fn output_stream<T: cpal::SizedSample + Copy + Send + Sync + 'static>(
    dev: &cpal::Device,
    config: cpal::StreamConfig,
    mut feed: Feed<T>,
    silence: T,
    errors: &Arc<AtomicU64>,
) -> Result<cpal::Stream, cpal::Error> {
    let errors = Arc::clone(errors);
    dev.build_output_stream::<T, _, _>(
        config,
        move |out, info| feed.fill(out, info, silence),
        // Counted, not logged: this may run on the audio thread. `nod speak` reports the count.
        move |_e: cpal::Error| {
            errors.fetch_add(1, Ordering::Relaxed);
        },
        None,
    )
}

/// What the callback shares with the rest: where it publishes, and when time 0 was.
#[derive(Clone)]
struct Links {
    channels: usize,
    rate_hz: u32,
    stamp: Arc<Stamp>,
    history: Arc<History>,
    finished: Arc<AtomicBool>,
    base: Instant,
}

/// The callback's state: the clip, where it is, and the published stamps.
struct Feed<T> {
    pcm: Arc<[T]>,
    next: usize,
    links: Links,
    jumps: JumpDetector,
}

impl<T: Copy> Feed<T> {
    fn new(pcm: Arc<[T]>, links: Links) -> Self {
        Self {
            pcm,
            next: 0,
            links,
            jumps: JumpDetector::default(),
        }
    }

    /// The audio callback: copy, publish the stamps; nothing else (real-time path).
    fn fill(&mut self, out: &mut [T], info: &cpal::OutputCallbackInfo, silence: T) {
        let l = &self.links;
        let ts = info.timestamp();
        let delay = ts.playback.saturating_duration_since(ts.callback);
        let now = Instant::now().duration_since(l.base);
        let (now_ns, heard_ns) = (now.as_nanos() as u64, (now + delay).as_nanos() as u64);
        let frame = self.next as u64;
        let end = frame + (out.len() / l.channels.max(1)) as u64;
        l.stamp.publish(Heard {
            frame,
            end,
            heard_ns,
            at_ns: now_ns,
        });
        let at = Callback {
            frame,
            heard_ns,
            now_ns,
        };
        self.jumps.note(&l.history, at, l.rate_hz);
        for samples in out.chunks_mut(l.channels.max(1)) {
            let v = self.pcm.get(self.next).copied().unwrap_or(silence);
            samples.fill(v);
            self.next += 1;
        }
        if self.next >= self.pcm.len() {
            l.finished.store(true, Ordering::Release);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_device_is_stalled_once_three_callbacks_are_overdue() {
        // 512 frames at 16 kHz = 32 ms per callback; the last one ran at 1 s.
        let h = Heard {
            frame: 16_000,
            end: 16_512,
            heard_ns: 1_100_000_000,
            at_ns: 1_000_000_000,
        };
        assert!(!stalled(&h, 1_000_000_000, 16_000));
        assert!(!stalled(
            &h,
            1_000_000_000 + 3 * 32_000_000 + 9_000_000,
            16_000
        ));
        assert!(stalled(
            &h,
            1_000_000_000 + 3 * 32_000_000 + 11_000_000,
            16_000
        ));
    }

    #[test]
    fn the_playback_callback_neither_allocates_nor_blocks_and_publishes_its_clock() {
        let pcm: Arc<[i16]> = (0..1000).map(|i| i as i16).collect();
        let links = Links {
            channels: 2,
            rate_hz: 16_000,
            stamp: Arc::new(Stamp::new()),
            history: Arc::new(History::new()),
            finished: Arc::new(AtomicBool::new(false)),
            base: Instant::now(),
        };
        let (stamp, finished, history) = (
            Arc::clone(&links.stamp),
            Arc::clone(&links.finished),
            Arc::clone(&links.history),
        );
        let mut feed = Feed::new(pcm, links);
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
}
