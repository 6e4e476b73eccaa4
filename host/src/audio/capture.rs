//! Live audio in: a microphone through cpal, or raw 16-bit PCM from standard input or a named
//! pipe (a robot's own text-to-speech). Either way, samples land in a lock-free ring (`rtrb`)
//! that the processing thread drains; the audio callback only copies into it.

use cpal::traits::{DeviceTrait, HostTrait, StreamTrait};
use std::io::Read;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// Seconds of audio the ring holds before new samples are dropped.
const RING_SECONDS: usize = 60;

/// Why live audio could not start.
#[derive(Debug, thiserror::Error)]
pub enum CaptureError {
    /// No input device.
    #[error("no audio input device found (use --stdin to read raw PCM instead)")]
    NoDevice,
    /// No input device of that name.
    #[error("no audio input device named `{0}`")]
    UnknownDevice(String),
    /// The device failed.
    #[error("audio input `{device}`: {detail}")]
    Device {
        /// The device.
        device: String,
        /// cpal's message.
        detail: String,
    },
}

/// A running source: where the samples go, at what rate, and whether it has ended.
pub struct Source {
    /// Mono samples in [-1, 1].
    pub samples: rtrb::Consumer<f32>,
    /// Their rate, Hz.
    pub rate: u32,
    /// Set when the input ends (end of stream; never for a microphone).
    pub ended: Arc<AtomicBool>,
    /// Samples dropped: a microphone's when the ring was full, a reader's once nothing takes
    /// them any more.
    pub dropped: Arc<AtomicU64>,
    /// Errors the device or the reader reported (cpal's error callback, failed reads).
    pub errors: Arc<AtomicU64>,
    /// Set when the input went away (an unplugged microphone, a failed read): the input has
    /// then also `ended`, and the command reports it as an error.
    pub lost: Arc<AtomicBool>,
    /// Take the samples no faster than their rate (a pipe may deliver a whole clip at once;
    /// the head should still move with it as it would be heard).
    pub paced: bool,
    /// What is producing them (kept alive while the source runs).
    _keep: Keep,
}

/// Held only to keep the producer alive (dropping a stream stops it).
enum Keep {
    Stream(#[allow(dead_code)] cpal::Stream),
    Thread(#[allow(dead_code)] std::thread::JoinHandle<()>),
}

impl Source {
    /// A source that a reader thread of the caller's fills (a speech stream's,
    /// [`super::incoming`]), taken no faster than its rate.
    pub(super) fn from_thread(
        samples: rtrb::Consumer<f32>,
        rate: u32,
        ended: Arc<AtomicBool>,
        errors: Arc<AtomicU64>,
        lost: Arc<AtomicBool>,
        thread: std::thread::JoinHandle<()>,
    ) -> Self {
        Self {
            samples,
            rate,
            ended,
            dropped: Arc::new(AtomicU64::new(0)),
            errors,
            lost,
            paced: true,
            _keep: Keep::Thread(thread),
        }
    }
}

impl std::fmt::Debug for Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Source").field("rate", &self.rate).finish()
    }
}

/// Raw signed 16-bit little-endian mono PCM at `rate` from `input` (stdin, a pipe, a file),
/// read on a thread of its own. When the ring is full the thread waits (the writer is held
/// back); nothing is dropped while the pipeline takes the samples.
pub fn from_reader(mut input: impl Read + Send + 'static, rate: u32) -> Source {
    let (mut tx, rx) = rtrb::RingBuffer::new(RING_SECONDS * rate as usize);
    let ended = Arc::new(AtomicBool::new(false));
    let dropped = Arc::new(AtomicU64::new(0));
    let errors = Arc::new(AtomicU64::new(0));
    let lost = Arc::new(AtomicBool::new(false));
    let (e, d, errs, gone) = (
        Arc::clone(&ended),
        Arc::clone(&dropped),
        Arc::clone(&errors),
        Arc::clone(&lost),
    );
    let thread = std::thread::spawn(move || {
        let mut buf = [0u8; 4096];
        let mut odd: Option<u8> = None;
        loop {
            let n = match input.read(&mut buf) {
                Ok(0) => break,
                Ok(n) => n,
                Err(err) if err.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(_) => {
                    errs.fetch_add(1, Ordering::Relaxed);
                    gone.store(true, Ordering::Release);
                    break;
                }
            };
            let mut bytes = buf[..n].iter().copied();
            loop {
                let lo = match odd.take() {
                    Some(b) => b,
                    None => match bytes.next() {
                        Some(b) => b,
                        None => break,
                    },
                };
                let Some(hi) = bytes.next() else {
                    odd = Some(lo);
                    break;
                };
                let v = f32::from(i16::from_le_bytes([lo, hi])) / 32768.0;
                // A pipe can wait (not a real-time thread): a writer faster than real time,
                // such as a TTS rendering a whole sentence at once, is held back by the full
                // ring rather than losing audio. Only a consumer that is gone drops it.
                while tx.push(v).is_err() {
                    if tx.is_abandoned() {
                        d.fetch_add(1, Ordering::Relaxed);
                        break;
                    }
                    std::thread::sleep(std::time::Duration::from_millis(2));
                }
            }
        }
        e.store(true, Ordering::Release);
    });
    Source {
        samples: rx,
        rate,
        ended,
        dropped,
        errors,
        lost,
        paced: true,
        _keep: Keep::Thread(thread),
    }
}

use super::device_name;

/// The capture callback's whole work (real-time path): each frame's channels averaged to mono
/// (as WAV files are), in any sample format, into the ring; when the ring is full, the sample
/// is counted as dropped. No allocation, no lock.
pub fn push_frames<T>(
    tx: &mut rtrb::Producer<f32>,
    data: &[T],
    channels: usize,
    dropped: &AtomicU64,
) where
    T: cpal::Sample,
    f32: cpal::FromSample<T>,
{
    let scale = 1.0 / channels.max(1) as f32;
    for frame in data.chunks(channels.max(1)) {
        let sum: f32 = frame.iter().map(|v| v.to_sample::<f32>()).sum();
        if tx.push(sum * scale).is_err() {
            dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// What the error callback records (real-time path: two atomics, nothing else).
#[derive(Clone)]
struct Health {
    errors: Arc<AtomicU64>,
    lost: Arc<AtomicBool>,
    ended: Arc<AtomicBool>,
}

impl Health {
    fn on_error(&self, e: &cpal::Error) {
        use cpal::ErrorKind as K;
        self.errors.fetch_add(1, Ordering::Relaxed);
        if matches!(e.kind(), K::DeviceNotAvailable | K::StreamInvalidated) {
            self.lost.store(true, Ordering::Release);
            self.ended.store(true, Ordering::Release);
        }
    }
}

/// An input stream of samples of type `T`, mixed to mono into `tx`.
fn input_stream<T>(
    dev: &cpal::Device,
    config: cpal::StreamConfig,
    mut tx: rtrb::Producer<f32>,
    dropped: Arc<AtomicU64>,
    health: Health,
) -> Result<cpal::Stream, cpal::Error>
where
    T: cpal::SizedSample + Send + 'static,
    f32: cpal::FromSample<T>,
{
    let channels = usize::from(config.channels).max(1);
    dev.build_input_stream::<T, _, _>(
        config,
        move |data, _| push_frames(&mut tx, data, channels, &dropped),
        move |e| health.on_error(&e),
        None,
    )
}

/// The default (or named) microphone, mono (its first channel), at 16 kHz when it offers it.
pub fn microphone(name: Option<&str>) -> Result<Source, CaptureError> {
    let host = cpal::default_host();
    let dev = match name {
        None => host.default_input_device().ok_or(CaptureError::NoDevice)?,
        Some(n) => host
            .input_devices()
            .map_err(|e| CaptureError::Device {
                device: n.to_string(),
                detail: e.to_string(),
            })?
            .find(|d| {
                device_name(d) == n || d.id().map(|i| i.to_string()).ok().as_deref() == Some(n)
            })
            .ok_or_else(|| CaptureError::UnknownDevice(n.to_string()))?,
    };
    let device = device_name(&dev);
    let err = |detail: String| CaptureError::Device {
        device: device.clone(),
        detail: format!("{detail} (use --stdin to read raw PCM instead)"),
    };
    let ranges: Vec<_> = dev
        .supported_input_configs()
        .map_err(|e| err(e.to_string()))?
        .collect();
    let want = super::MODEL_RATE_HZ;
    // 16 kHz in the device's own format when it offers it (no resampling), 16-bit first.
    let at_16k = |r: &&cpal::SupportedStreamConfigRange| {
        r.min_sample_rate() <= want && want <= r.max_sample_rate()
    };
    let pick = ranges
        .iter()
        .filter(at_16k)
        .min_by_key(|r| r.sample_format() != cpal::SampleFormat::I16)
        .map(|r| r.with_sample_rate(want))
        .or_else(|| dev.default_input_config().ok())
        .ok_or_else(|| err("no usable input configuration".into()))?;
    let rate = pick.sample_rate();
    let (tx, rx) = rtrb::RingBuffer::new(RING_SECONDS * rate as usize);
    let dropped = Arc::new(AtomicU64::new(0));
    let health = Health {
        errors: Arc::new(AtomicU64::new(0)),
        lost: Arc::new(AtomicBool::new(false)),
        ended: Arc::new(AtomicBool::new(false)),
    };
    let (d, h, config) = (Arc::clone(&dropped), health.clone(), pick.config());
    use cpal::SampleFormat as F;
    let stream = match pick.sample_format() {
        F::I8 => input_stream::<i8>(&dev, config, tx, d, h),
        F::I16 => input_stream::<i16>(&dev, config, tx, d, h),
        F::I24 => input_stream::<cpal::I24>(&dev, config, tx, d, h),
        F::I32 => input_stream::<i32>(&dev, config, tx, d, h),
        F::I64 => input_stream::<i64>(&dev, config, tx, d, h),
        F::U8 => input_stream::<u8>(&dev, config, tx, d, h),
        F::U16 => input_stream::<u16>(&dev, config, tx, d, h),
        F::U24 => input_stream::<cpal::U24>(&dev, config, tx, d, h),
        F::U32 => input_stream::<u32>(&dev, config, tx, d, h),
        F::U64 => input_stream::<u64>(&dev, config, tx, d, h),
        F::F32 => input_stream::<f32>(&dev, config, tx, d, h),
        F::F64 => input_stream::<f64>(&dev, config, tx, d, h),
        other => return Err(err(format!("its sample format {other} is not PCM"))),
    }
    .map_err(|e| err(e.to_string()))?;
    stream.play().map_err(|e| err(e.to_string()))?;
    Ok(Source {
        samples: rx,
        rate,
        ended: health.ended,
        dropped,
        errors: health.errors,
        lost: health.lost,
        paced: false,
        _keep: Keep::Stream(stream),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_capture_callback_neither_allocates_nor_blocks() {
        let (mut tx, mut rx) = rtrb::RingBuffer::new(8);
        let dropped = AtomicU64::new(0);
        let data: [i16; 12] = [100, -2, 200, -4, 300, -6, 400, -8, 500, -10, 600, -12];
        assert_no_alloc::assert_no_alloc(|| {
            push_frames(&mut tx, &data, 2, &dropped);
            push_frames(&mut tx, &data, 2, &dropped);
        });
        let got: Vec<f32> = std::iter::from_fn(|| rx.pop().ok()).collect();
        assert_eq!(got.len(), 8, "the ring's capacity");
        assert_eq!(got[0], 49.0 / 32768.0, "the channels averaged");
        assert_eq!(got[6], 49.0 / 32768.0, "second callback, first frame");
        assert_eq!(
            dropped.load(Ordering::Relaxed),
            4,
            "the rest counted as dropped"
        );
    }

    #[test]
    fn every_pcm_format_is_mixed_to_the_same_mono_signal() {
        let (mut tx, mut rx) = rtrb::RingBuffer::new(16);
        let dropped = AtomicU64::new(0);
        push_frames(&mut tx, &[0.5f32, -0.25, 0.25], 3, &dropped);
        push_frames(&mut tx, &[16384i16, 0], 2, &dropped);
        push_frames(&mut tx, &[0.5f64], 1, &dropped);
        push_frames(&mut tx, &[192u8, 128], 2, &dropped);
        push_frames(&mut tx, &[1i32 << 30], 1, &dropped);
        let got: Vec<f32> = std::iter::from_fn(|| rx.pop().ok()).collect();
        let want = [0.5 / 3.0, 0.25, 0.5, 0.25, 0.5];
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-6, "{got:?}");
        }
    }

    /// A reader whose second read fails, as a pipe whose writer crashed may.
    struct Failing(u8);
    impl Read for Failing {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            self.0 += 1;
            if self.0 == 1 {
                buf[..4].copy_from_slice(&[0, 64, 0, 192]);
                Ok(4)
            } else {
                Err(std::io::Error::other("broken"))
            }
        }
    }

    #[test]
    fn a_failed_read_is_counted_and_marks_the_input_lost() {
        let mut src = from_reader(Failing(0), 16_000);
        while !src.ended.load(Ordering::Acquire) {
            std::thread::yield_now();
        }
        assert!(src.lost.load(Ordering::Acquire));
        assert_eq!(src.errors.load(Ordering::Relaxed), 1);
        assert_eq!(src.samples.pop(), Ok(0.5));
        assert_eq!(src.samples.pop(), Ok(-0.5));
        let clean = from_reader(std::io::Cursor::new(vec![0u8; 4]), 16_000);
        while !clean.ended.load(Ordering::Acquire) {
            std::thread::yield_now();
        }
        assert!(!clean.lost.load(Ordering::Acquire));
    }

    #[test]
    fn a_reader_faster_than_real_time_is_held_back_not_dropped() {
        // 3 s of PCM at 1 kHz into a 60 s ring would fit; make the ring small by rate: 1 Hz
        // holds 60 samples, and 200 are written at once.
        let pcm: Vec<u8> = (0..200i16).flat_map(|v| v.to_le_bytes()).collect();
        let mut src = from_reader(std::io::Cursor::new(pcm), 1);
        let mut got = Vec::new();
        while got.len() < 200 {
            match src.samples.pop() {
                Ok(v) => got.push((v * 32768.0).round() as i16),
                Err(_) => std::thread::sleep(std::time::Duration::from_millis(1)),
            }
        }
        assert_eq!(got, (0..200).collect::<Vec<i16>>());
        assert_eq!(src.dropped.load(Ordering::Relaxed), 0);
    }
}
