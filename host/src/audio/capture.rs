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
    /// Samples dropped because the ring was full.
    pub dropped: Arc<AtomicU64>,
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

impl std::fmt::Debug for Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Source").field("rate", &self.rate).finish()
    }
}

/// Raw signed 16-bit little-endian mono PCM at `rate` from `input` (stdin, a pipe, a file),
/// read on a thread of its own.
pub fn from_reader(mut input: impl Read + Send + 'static, rate: u32) -> Source {
    let (mut tx, rx) = rtrb::RingBuffer::new(RING_SECONDS * rate as usize);
    let ended = Arc::new(AtomicBool::new(false));
    let dropped = Arc::new(AtomicU64::new(0));
    let (e, d) = (Arc::clone(&ended), Arc::clone(&dropped));
    let thread = std::thread::spawn(move || {
        let mut buf = [0u8; 4096];
        let mut odd: Option<u8> = None;
        loop {
            let n = match input.read(&mut buf) {
                Ok(0) | Err(_) => break,
                Ok(n) => n,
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
                if tx.push(v).is_err() {
                    d.fetch_add(1, Ordering::Relaxed);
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
        paced: true,
        _keep: Keep::Thread(thread),
    }
}

use super::device_name;

/// The capture callback's whole work (real-time path): each frame's first channel into the
/// ring; when the ring is full, the sample is counted as dropped. No allocation, no lock.
pub fn push_frames<T: Copy>(
    tx: &mut rtrb::Producer<f32>,
    data: &[T],
    channels: usize,
    dropped: &AtomicU64,
    to_f32: impl Fn(T) -> f32,
) {
    for frame in data.chunks(channels) {
        if tx.push(to_f32(frame[0])).is_err() {
            dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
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
    let pick = ranges
        .iter()
        .filter(|r| r.sample_format() == cpal::SampleFormat::I16)
        .find(|r| r.min_sample_rate() <= want && want <= r.max_sample_rate())
        .map(|r| r.with_sample_rate(want))
        .or_else(|| dev.default_input_config().ok())
        .ok_or_else(|| err("no usable input configuration".into()))?;
    let rate = pick.sample_rate();
    let channels = usize::from(pick.channels()).max(1);
    let (mut tx, rx) = rtrb::RingBuffer::new(RING_SECONDS * rate as usize);
    let dropped = Arc::new(AtomicU64::new(0));
    let d = Arc::clone(&dropped);
    let on_error = |_e: cpal::Error| {};
    let stream = match pick.sample_format() {
        cpal::SampleFormat::I16 => dev.build_input_stream::<i16, _, _>(
            pick.config(),
            move |data, _| push_frames(&mut tx, data, channels, &d, |v| f32::from(v) / 32768.0),
            on_error,
            None,
        ),
        _ => dev.build_input_stream::<f32, _, _>(
            pick.config(),
            move |data, _| push_frames(&mut tx, data, channels, &d, |v| v),
            on_error,
            None,
        ),
    }
    .map_err(|e| err(e.to_string()))?;
    stream.play().map_err(|e| err(e.to_string()))?;
    Ok(Source {
        samples: rx,
        rate,
        ended: Arc::new(AtomicBool::new(false)),
        dropped,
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
        let data: [i16; 12] = [100, -1, 200, -2, 300, -3, 400, -4, 500, -5, 600, -6];
        assert_no_alloc::assert_no_alloc(|| {
            push_frames(&mut tx, &data, 2, &dropped, |v| f32::from(v) / 32768.0);
            push_frames(&mut tx, &data, 2, &dropped, |v| f32::from(v) / 32768.0);
        });
        let got: Vec<f32> = std::iter::from_fn(|| rx.pop().ok()).collect();
        assert_eq!(got.len(), 8, "the ring's capacity");
        assert_eq!(got[0], 100.0 / 32768.0);
        assert_eq!(got[6], 100.0 / 32768.0, "second callback, first frame");
        assert_eq!(
            dropped.load(Ordering::Relaxed),
            4,
            "the rest counted as dropped"
        );
    }
}
