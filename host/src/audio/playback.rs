//! Playing speech aloud with cpal, and the playback clock the head follows.
//!
//! The whole clip is converted to the device's rate, channels and sample format before the
//! stream starts; the callback only copies the next samples and publishes when its first frame
//! will be heard (cpal's `OutputCallbackInfo` timestamps: playback − callback is the output
//! delay). It allocates nothing, takes no lock and logs nothing: the mapping is published
//! through a seqlock of atomics.

use super::Resampler;
use super::feed::{Feed, FromF32, Links, Pauses, Pcm, Pcms, Ring, output_stream};
use super::stamp::{Heard, HeardNs, History, Stamp};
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
    /// A stream has not delivered it yet (the speech is being synthesised): the sound pauses
    /// for as long, and the head waits for it, however long that is.
    Awaited,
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
    /// Waiting for a stream: what the callback last saw, and how the pauses went.
    starved: Arc<AtomicBool>,
    pauses: Arc<Pauses>,
    /// Set to end the sound at once ([`Silencer`]).
    silenced: Arc<AtomicBool>,
    scheduling: Arc<std::sync::atomic::AtomicU8>,
    /// A stream's end, once its reader saw it (None for a clip).
    input_ended: Option<Arc<AtomicBool>>,
    base: Instant,
    rate: u32,
    device: String,
    /// Frames of sound: a clip's length; a stream's once it has ended (u64::MAX before).
    frames: Arc<AtomicU64>,
}

/// Ends a playback's sound ([`Playback::silencer`]).
#[derive(Debug, Clone)]
pub struct Silencer(pub(super) Arc<AtomicBool>);

impl Silencer {
    /// Silence from the next callback on.
    pub fn silence(&self) {
        self.0.store(true, Ordering::Release);
    }
}

/// The player's end of a stream ([`Playback::start_stream`]): push mono samples at `rate_hz`
/// into `tx`, then set `ended`.
pub struct Player {
    /// Samples at the device's rate, in [-1, 1].
    pub tx: rtrb::Producer<f32>,
    /// The device's rate, Hz: the stream's own, or 16 kHz when the device does not take it.
    pub rate_hz: u32,
    /// Set once the stream has ended and everything is in `tx`.
    pub ended: Arc<AtomicBool>,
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
        let out = Output::open(rate, device, CALLBACK_MS)?;
        let samples: Vec<f32> = if out.rate == rate {
            mono.to_vec()
        } else {
            let err = |e: crate::audio::AudioError| out.error(e.to_string());
            let mut r = Resampler::new(rate).map_err(err)?;
            let mut v = Vec::new();
            r.push(mono, &mut v).map_err(err)?;
            r.finish(&mut v).map_err(err)?;
            v
        };
        let frames = samples.len() as u64;
        let pcm = match out.format {
            cpal::SampleFormat::I16 => Pcms::I16(Pcm::Clip(
                samples.iter().map(|s| i16::from_f32(*s)).collect(),
            )),
            _ => Pcms::F32(Pcm::Clip(samples.into())),
        };
        out.play(pcm, frames, None)
    }

    /// Starts playing a stream of sound at `rate` Hz as it arrives ([`Player`]): silence until
    /// `hold_s` of it (and at least a callback's worth) has come, or all of it, and again
    /// whenever it runs out before its end (the playback clock then stands still and the head
    /// waits: nothing is skipped).
    pub fn start_stream(
        rate: u32,
        device: Option<&str>,
        hold_s: f64,
    ) -> Result<(Self, Player), PlaybackError> {
        let out = Output::open(rate, device, STREAM_CALLBACK_MS)?;
        let (tx, rx) = rtrb::RingBuffer::new(STREAM_RING_S * out.rate as usize);
        let ended = Arc::new(AtomicBool::new(false));
        let ring = || Ring {
            rx,
            // At least a callback's worth: less, and the first callbacks after each wait
            // would each run short and wait again (a stutter at every start).
            hold: ((hold_s.max(0.0) * f64::from(out.rate)).round() as usize)
                .max((out.rate * STREAM_CALLBACK_MS / 1000) as usize),
            playing: false,
            started: false,
            waiting: false,
            ended: Arc::clone(&ended),
        };
        let pcm = match out.format {
            cpal::SampleFormat::I16 => Pcms::I16(Pcm::Ring(ring())),
            _ => Pcms::F32(Pcm::Ring(ring())),
        };
        let rate_hz = out.rate;
        let p = out.play(pcm, u64::MAX, Some(Arc::clone(&ended)))?;
        Ok((p, Player { tx, rate_hz, ended }))
    }

    /// The SCHED_FIFO priority the device's callbacks run at (None: normal scheduling, or no
    /// callback yet).
    pub fn callback_priority(&self) -> Option<u8> {
        match self.scheduling.load(Ordering::Relaxed) {
            0 | 1 => None,
            p => Some(p),
        }
    }

    /// A handle that ends the sound from any thread (someone interrupts the robot): the next
    /// callback plays silence, and a stream's sound still to come is taken and discarded. The
    /// playback clock runs on through the silence, so the head can ease to neutral on it.
    pub fn silencer(&self) -> Silencer {
        Silencer(Arc::clone(&self.silenced))
    }

    /// Waits up to `limit` for the device's first callback; whether it came (a stream's
    /// first sound then plays within a callback of arriving, not after the device's start-up).
    pub fn wait_running(&self, limit: Duration) -> bool {
        let until = Instant::now() + limit;
        while self.stamp.read().is_none() {
            if Instant::now() > until {
                return false;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        true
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
        let input_open = self
            .input_ended
            .as_ref()
            .is_some_and(|e| !e.load(Ordering::Acquire));
        if input_open && self.starved.load(Ordering::Acquire) && t_s * rate > h.end as f64 {
            return Due::Awaited;
        }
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

    /// The clip's length, seconds (a stream's once it has ended; infinite before).
    pub fn duration_s(&self) -> f64 {
        match self.frames.load(Ordering::Acquire) {
            u64::MAX => f64::INFINITY,
            n => n as f64 / f64::from(self.rate),
        }
    }

    /// How often a stream ran out mid-speech and the sound waited for it, and how long it
    /// waited in all, seconds (the wait for its first sound not counted).
    pub fn pauses(&self) -> (u64, f64) {
        (
            self.pauses.count.load(Ordering::Relaxed),
            self.pauses.frames.load(Ordering::Relaxed) as f64 / f64::from(self.rate),
        )
    }
}

/// Seconds of a stream the player's ring holds: a TTS faster than real time is held back by
/// it (a reader waits while it is full), so memory stays bounded however long the speech.
const STREAM_RING_S: usize = 20;

/// An output device opened for a rate: the configuration chosen, not yet playing.
struct Output {
    dev: cpal::Device,
    name: String,
    config: cpal::StreamConfig,
    format: cpal::SampleFormat,
    channels: usize,
    rate: u32,
}

impl Output {
    /// The device for sound at `rate`: 16-bit at that rate first, then float; then 16 kHz.
    fn open(rate: u32, device: Option<&str>, callback_ms: u32) -> Result<Self, PlaybackError> {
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
        let mut config = supported.config();
        if let cpal::SupportedBufferSize::Range { min, max } = *supported.buffer_size() {
            // Short callbacks: the device's stamps then say when each stretch is heard to
            // within a callback, and a device that stops calling back is noticed as soon (an
            // ALSA default can hand a third of a second per callback, all of it scheduled
            // blind if the sound server freezes meanwhile).
            let want = play_rate * callback_ms / 1000;
            config.buffer_size = cpal::BufferSize::Fixed(want.clamp(min, max.max(min)));
            // A device may list a period it then refuses: ALSA's plug over JACK at 22.05 kHz
            // refused 705 frames, having listed it. Tried first; refused, the device chooses.
            let builds = match supported.sample_format() {
                cpal::SampleFormat::I16 => builds::<i16>(&dev, config),
                _ => builds::<f32>(&dev, config),
            };
            if !builds {
                config.buffer_size = cpal::BufferSize::Default;
            }
        }
        Ok(Self {
            dev,
            name,
            channels: usize::from(supported.channels()),
            format: supported.sample_format(),
            config,
            rate: play_rate,
        })
    }

    fn error(&self, detail: String) -> PlaybackError {
        PlaybackError::Device {
            device: self.name.clone(),
            detail,
        }
    }

    /// Starts the stream on `pcm` (`frames` long, u64::MAX for a stream until it ends).
    fn play(
        self,
        pcm: Pcms,
        frames: u64,
        input_ended: Option<Arc<AtomicBool>>,
    ) -> Result<Playback, PlaybackError> {
        let links = Links::new(self.channels, self.rate, frames);
        let errors = Arc::new(AtomicU64::new(0));
        let stream = match pcm {
            Pcms::I16(pcm) => output_stream(
                &self.dev,
                self.config,
                Feed::new(pcm, links.clone()),
                0,
                &errors,
            ),
            Pcms::F32(pcm) => output_stream(
                &self.dev,
                self.config,
                Feed::new(pcm, links.clone()),
                0.0,
                &errors,
            ),
        }
        .map_err(|e| self.error(e.to_string()))?;
        stream.play().map_err(|e| self.error(e.to_string()))?;
        Ok(Playback {
            _stream: stream,
            stamp: links.stamp,
            history: links.history,
            errors,
            finished: links.finished,
            starved: links.starved,
            pauses: links.pauses,
            silenced: links.silenced,
            scheduling: links.scheduling,
            input_ended,
            base: links.base,
            rate: self.rate,
            device: self.name,
            frames: links.frames,
        })
    }
}

/// Whether `dev` builds an output stream of `T` samples on `config` (not started).
fn builds<T: cpal::SizedSample + Send + 'static>(
    dev: &cpal::Device,
    config: cpal::StreamConfig,
) -> bool {
    dev.build_output_stream::<T, _, _>(
        config,
        |out: &mut [T], _| out.fill(T::EQUILIBRIUM),
        |_| {},
        None,
    )
    .is_ok()
}

/// The audio handed to the device per callback, when it lets nod choose, milliseconds: a
/// file's. The device queues two callbacks' worth, which is latency only a stream feels.
const CALLBACK_MS: u32 = 32;

/// A stream's callbacks, milliseconds: its first word is heard up to two of them after it
/// arrives (measured from outside with 32 ms: 56–71 ms of overhead; the goal is 40), and a stop
/// ends the sound as late. 10 ms was refused by ALSA's plug over JACK (its period is 256
/// frames at 48 kHz), and the device's own default then queued 700 ms.
const STREAM_CALLBACK_MS: u32 = 16;

/// Whether the device has missed its callbacks: none for three times the length of sound the
/// last one handed over, plus 10 ms of scheduling slack (a healthy device calls back about
/// once per such length).
fn stalled(h: &Heard, now_ns: u64, rate: u32) -> bool {
    let handed_ns = (h.end - h.frame) * 1_000_000_000 / u64::from(rate.max(1));
    now_ns > h.at_ns + 3 * handed_ns + 10_000_000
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
}
