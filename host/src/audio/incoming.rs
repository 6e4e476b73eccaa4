//! Speech arriving as a text-to-speech engine synthesises it (a pipe, a FIFO, a file read as a
//! stream): read on a thread of its own, decoded, and handed to the player (at the device's
//! rate) and to the model (at the stream's own) through lock-free rings. While a ring is full
//! the reader waits, which holds the writer back: memory stays bounded however long the speech.

use super::capture::Source;
use super::playback::Player;
use super::stream::{Decoder, Encoding, StreamError, StreamSpec, check_layout, read_wav_header};
use super::{AudioError, Resampler};
use std::io::Read;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use std::time::{Duration, Instant};

/// How the stream's bytes are laid out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// A WAV stream: its header says (its length may be a placeholder).
    Wav,
    /// Headerless mono PCM at a rate.
    Raw {
        /// The samples' layout.
        encoding: Encoding,
        /// Their rate, Hz.
        rate_hz: u32,
    },
}

/// Why a stream could not be spoken.
#[derive(Debug, thiserror::Error)]
pub enum IncomingError {
    /// Its header or data.
    #[error("{what}: {error}")]
    Stream {
        /// Where it came from.
        what: String,
        /// What was wrong.
        error: StreamError,
    },
    /// Nothing (or no header) came in time.
    #[error(
        "{what}: no speech arrived in {wait_s} s (a text-to-speech engine writes its sound there; --wait-s sets how long nod waits)"
    )]
    Silent {
        /// Where it was awaited.
        what: String,
        /// How long nod waited.
        wait_s: f64,
    },
    /// Stopped (Ctrl-C, `--control`) while the header was awaited.
    #[error("{what}: stopped while waiting for speech")]
    Stopped {
        /// Where it was awaited.
        what: String,
    },
    /// The player's rate cannot be reached from the stream's.
    #[error(transparent)]
    Resampler(#[from] AudioError),
}

/// Seconds of the stream the model's ring holds: more than the player's, which is drained
/// ahead of it by the device's buffer, so the player's ring is the one that holds the reader.
const MODEL_RING_S: usize = 30;

/// What the reader says once the stream has shown what it is.
type Ready = Result<StreamSpec, IncomingError>;

/// The sinks the reader fills once the player is open.
struct Sinks {
    player: Player,
    model: rtrb::Producer<f32>,
    resampler: Option<Resampler>,
}

/// What the reader and the watch share with the rest.
#[derive(Debug, Default)]
struct Shared {
    ended: Arc<AtomicBool>,
    errors: Arc<AtomicU64>,
    lost: Arc<AtomicBool>,
    /// Since when the reader has been waiting for bytes, ns after `base` (+1: 0 = it is not
    /// reading); the watch ends a stream silent too long. Time spent waiting for room in the
    /// rings is the writer being held back, not silence.
    reading_since_ns: AtomicU64,
    /// Why the stream ended early, in words (read after the run).
    reason: Mutex<Option<String>>,
}

impl Shared {
    fn give_up(&self, why: String) {
        if let Ok(mut r) = self.reason.lock() {
            r.get_or_insert(why);
        }
        self.errors.fetch_add(1, Ordering::Relaxed);
        self.lost.store(true, Ordering::Release);
        self.ended.store(true, Ordering::Release);
    }
}

/// A stream whose header has come, not yet playing.
pub struct Incoming {
    spec: StreamSpec,
    what: String,
    wait: Duration,
    base: Instant,
    shared: Arc<Shared>,
    sinks: mpsc::SyncSender<Sinks>,
    thread: std::thread::JoinHandle<()>,
}

impl std::fmt::Debug for Incoming {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Incoming")
            .field("what", &self.what)
            .field("spec", &self.spec)
            .finish()
    }
}

/// The stream's end of a run, for the summary.
#[derive(Debug, Clone)]
pub struct Ending {
    shared: Arc<Shared>,
}

impl Ending {
    /// Why the stream ended before its end (it went silent for too long, a read failed, a
    /// sample was not a sound), if it did.
    pub fn early(&self) -> Option<String> {
        self.shared.reason.lock().ok().and_then(|r| r.clone())
    }
}

impl Incoming {
    /// Starts reading what `open` opens (called `what` in messages; opened on the reading
    /// thread, as a FIFO's opening waits for its writer) as `format`; returns once its header
    /// has come (at once for raw PCM), so a stream that is not speech is refused before the
    /// head moves, and the head and the sound device are ready when the sound comes. Waits
    /// `wait` for the header, and later ends a stream that sends nothing for as long (its first
    /// sound included: a TTS takes a while to start, not for ever).
    pub fn open<R: Read>(
        open: impl FnOnce() -> std::io::Result<R> + Send + 'static,
        what: &str,
        format: Format,
        wait: Duration,
        stop: &AtomicBool,
    ) -> Result<Self, IncomingError> {
        let base = Instant::now();
        let shared = Arc::new(Shared::default());
        let (ready_tx, ready_rx) = mpsc::sync_channel::<Ready>(1);
        let (sinks_tx, sinks_rx) = mpsc::sync_channel::<Sinks>(1);
        let reader = Reader {
            what: what.to_string(),
            base,
            shared: Arc::clone(&shared),
        };
        let thread = std::thread::Builder::new()
            .name("nod-speech-in".into())
            .spawn(move || match open() {
                Ok(input) => reader.run(input, format, &ready_tx, &sinks_rx),
                Err(e) => {
                    let _ = ready_tx.send(Err(IncomingError::Stream {
                        what: reader.what,
                        error: StreamError::Io(e),
                    }));
                }
            })
            .map_err(|e| IncomingError::Stream {
                what: what.to_string(),
                error: StreamError::Io(e),
            })?;
        let until = base + wait;
        let spec = loop {
            match ready_rx.recv_timeout(Duration::from_millis(20)) {
                Ok(r) => break r?,
                Err(mpsc::RecvTimeoutError::Timeout)
                    if Instant::now() < until && !stop.load(Ordering::Relaxed) => {}
                Err(_) if stop.load(Ordering::Relaxed) => {
                    return Err(IncomingError::Stopped {
                        what: what.to_string(),
                    });
                }
                Err(_) => {
                    return Err(IncomingError::Silent {
                        what: what.to_string(),
                        wait_s: wait.as_secs_f64(),
                    });
                }
            }
        };
        Ok(Self {
            spec,
            what: what.to_string(),
            wait,
            base,
            shared,
            sinks: sinks_tx,
            thread,
        })
    }

    /// What the stream carries.
    pub fn spec(&self) -> StreamSpec {
        self.spec
    }

    /// Feeds `player` and returns the model's [`Source`] of the same sound, and the handle
    /// that says, after the run, whether the stream ended early.
    pub fn start(self, player: Player) -> Result<(Source, Ending), IncomingError> {
        let rate = self.spec.rate_hz;
        let resampler = match player.rate_hz == rate {
            true => None,
            false => Some(Resampler::new(rate)?),
        };
        let (model, rx) = rtrb::RingBuffer::new(MODEL_RING_S * rate as usize);
        let watch = Watch {
            shared: Arc::clone(&self.shared),
            player_ended: Arc::clone(&player.ended),
            base: self.base,
            wait: self.wait,
        };
        // The reader is waiting for these; were it gone, the source ends at once.
        let _ = self.sinks.send(Sinks {
            player,
            model,
            resampler,
        });
        std::thread::Builder::new()
            .name("nod-speech-watch".into())
            .spawn(move || watch.run())
            .map_err(|e| IncomingError::Stream {
                what: self.what.clone(),
                error: StreamError::Io(e),
            })?;
        let s = &self.shared;
        let source = Source::from_thread(
            rx,
            rate,
            Arc::clone(&s.ended),
            Arc::clone(&s.errors),
            Arc::clone(&s.lost),
            self.thread,
        );
        Ok((
            source,
            Ending {
                shared: self.shared,
            },
        ))
    }
}

/// The reading thread's state.
struct Reader {
    what: String,
    base: Instant,
    shared: Arc<Shared>,
}

impl Reader {
    fn run(
        self,
        mut input: impl Read,
        format: Format,
        ready: &mpsc::SyncSender<Ready>,
        sinks: &mpsc::Receiver<Sinks>,
    ) {
        let fail = |error: StreamError| IncomingError::Stream {
            what: self.what.clone(),
            error,
        };
        let spec = match format {
            Format::Wav => read_wav_header(&mut input),
            Format::Raw { encoding, rate_hz } => {
                let spec = StreamSpec {
                    rate_hz,
                    channels: 1,
                    encoding,
                    data_bytes: None,
                };
                check_layout(&spec).map(|()| spec)
            }
        };
        let spec = match spec {
            Ok(s) => s,
            Err(e) => {
                let _ = ready.send(Err(fail(e)));
                return;
            }
        };
        if ready.send(Ok(spec)).is_err() {
            return;
        }
        let Ok(mut sinks) = sinks.recv() else { return };
        let mut decoder = Decoder::new(spec);
        let mut buf = vec![0u8; 8192];
        let (mut mono, mut played) = (Vec::with_capacity(buf.len()), Vec::new());
        let mut sound = false;
        loop {
            let n = match self.read(&mut input, &mut buf) {
                Ok(0) if !sound => {
                    self.shared
                        .give_up(format!("{}: the stream ended before any sound", self.what));
                    break;
                }
                Ok(0) => break,
                Ok(n) => n,
                Err(e) => {
                    self.shared
                        .give_up(format!("{}: reading failed: {e}", self.what));
                    break;
                }
            };
            sound = true;
            mono.clear();
            if let Err(e) = decoder.push(&buf[..n], &mut mono) {
                self.shared.give_up(format!("{}: {e}", self.what));
                break;
            }
            if !self.hand_over(&mut sinks, &mono, &mut played) || decoder.complete() {
                break;
            }
        }
        if let Some(r) = sinks.resampler.as_mut() {
            played.clear();
            if r.finish(&mut played).is_ok() {
                push_all(&mut sinks.player.tx, &played);
            }
        }
        // After the last push: the player and the model take `ended` to mean all is there.
        sinks.player.ended.store(true, Ordering::Release);
        self.shared.ended.store(true, Ordering::Release);
    }

    /// The decoded samples to the model and (at its rate) the player; false once neither
    /// takes them any more.
    fn hand_over(&self, sinks: &mut Sinks, mono: &[f32], played: &mut Vec<f32>) -> bool {
        let model = push_all(&mut sinks.model, mono);
        let player = match sinks.resampler.as_mut() {
            None => push_all(&mut sinks.player.tx, mono),
            Some(r) => {
                played.clear();
                r.push(mono, played).is_ok() && push_all(&mut sinks.player.tx, played)
            }
        };
        model || player
    }

    /// Reads what is there (at least a byte, or 0 at the end), the watch timing the wait;
    /// retries interrupted reads.
    fn read(&self, input: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
        let since = self.base.elapsed().as_nanos() as u64 + 1;
        self.shared.reading_since_ns.store(since, Ordering::Release);
        let r = loop {
            match input.read(buf) {
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                r => break r,
            }
        };
        self.shared.reading_since_ns.store(0, Ordering::Release);
        r
    }
}

/// Pushes every sample, waiting while the ring is full (this is not a real-time thread: a
/// writer faster than real time is held back, nothing is lost); false if its reader is gone.
fn push_all(tx: &mut rtrb::Producer<f32>, samples: &[f32]) -> bool {
    let mut rest = samples;
    while !rest.is_empty() {
        if tx.is_abandoned() {
            return false;
        }
        let n = tx.slots().min(rest.len());
        if n == 0 {
            std::thread::sleep(Duration::from_millis(2));
            continue;
        }
        if let Ok(mut chunk) = tx.write_chunk(n) {
            let (a, b) = chunk.as_mut_slices();
            let (ra, rb) = rest[..n].split_at(a.len());
            a.copy_from_slice(ra);
            b.copy_from_slice(rb);
            chunk.commit_all();
        }
        rest = &rest[n..];
    }
    true
}

/// Ends a stream that has sent nothing for `wait` (a text-to-speech engine that hung): the
/// sound stops waiting for it, and so does the head, which eases to neutral.
struct Watch {
    shared: Arc<Shared>,
    player_ended: Arc<AtomicBool>,
    base: Instant,
    wait: Duration,
}

impl Watch {
    fn run(self) {
        let s = &self.shared;
        while !s.ended.load(Ordering::Acquire) {
            std::thread::sleep(Duration::from_millis(50));
            let since = s.reading_since_ns.load(Ordering::Acquire);
            let quiet = match since {
                0 => Duration::ZERO,
                ns => self
                    .base
                    .elapsed()
                    .saturating_sub(Duration::from_nanos(ns - 1)),
            };
            if quiet > self.wait && !s.ended.load(Ordering::Acquire) {
                s.give_up(format!(
                    "the stream sent nothing for {:.0} s (--wait-s)",
                    self.wait.as_secs_f64()
                ));
                self.player_ended.store(true, Ordering::Release);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pushing_waits_for_room_and_stops_when_nobody_reads() {
        let (mut tx, mut rx) = rtrb::RingBuffer::new(4);
        let reader = std::thread::spawn(move || {
            let mut got = Vec::new();
            while got.len() < 10 {
                if let Ok(v) = rx.pop() {
                    got.push(v);
                }
            }
            got
        });
        let samples: Vec<f32> = (0..10).map(|i| i as f32).collect();
        assert!(push_all(&mut tx, &samples), "all of it, four at a time");
        assert_eq!(reader.join().expect("reader"), samples);
        assert!(!push_all(&mut tx, &samples), "its reader is gone");
    }

    #[test]
    fn a_stream_that_is_not_speech_is_refused_before_anything_plays() {
        let wait = Duration::from_secs(5);
        let no = AtomicBool::new(false);
        let e = Incoming::open(|| Ok(&b"hello"[..]), "test", Format::Wav, wait, &no)
            .expect_err("refused");
        assert!(e.to_string().contains("ended inside its WAV header"), "{e}");
        let slow = Format::Raw {
            encoding: Encoding::S16le,
            rate_hz: 1_000,
        };
        let e = Incoming::open(|| Ok(&b"\0\0"[..]), "test", slow, wait, &no).expect_err("refused");
        assert!(e.to_string().contains("1000 Hz"), "{e}");
    }

    #[test]
    fn a_stream_that_sends_nothing_is_refused_after_the_wait() {
        // A pipe whose writer stays open and silent.
        let (rx, tx) = std::io::pipe().expect("pipe");
        let t0 = Instant::now();
        let wait = Duration::from_millis(200);
        let no = AtomicBool::new(false);
        let e =
            Incoming::open(move || Ok(rx), "stdin", Format::Wav, wait, &no).expect_err("refused");
        drop(tx);
        assert!(matches!(e, IncomingError::Silent { .. }), "{e}");
        assert!(t0.elapsed() >= Duration::from_millis(200));
        // Told to stop meanwhile, it stops waiting.
        let (rx, _tx) = std::io::pipe().expect("pipe");
        let stop = AtomicBool::new(true);
        let long = Duration::from_secs(60);
        let t0 = Instant::now();
        let e =
            Incoming::open(move || Ok(rx), "stdin", Format::Wav, long, &stop).expect_err("stopped");
        assert!(matches!(e, IncomingError::Stopped { .. }), "{e}");
        assert!(t0.elapsed() < Duration::from_secs(5));
    }
}
