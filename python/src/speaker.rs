//! Speech spoken as it arrives, from Python (`nod.Speaker`, `Head.speak_stream`): the sound
//! played, held back by the lookahead, and the head moved on its playback clock, as `nod speak
//! -` does ([`nod::spoken`]). The bytes go through a pipe to the same stream reader the command
//! line uses, so a WAV stream's header, raw PCM and bad input are handled alike.

use super::{Head, Model, err, interruptible, live_model, summary, take_head};
use nod::audio::clock::PlaybackClock;
use nod::audio::incoming::{Format, Incoming};
use nod::audio::stream::Encoding;
use nod::bus::control::{Plan, Summary, run_with};
use nod::bus::servos::Servos;
use nod::model::Predictor;
use nod::motion::Trajectory;
use nod::robot::Robot;
use nod::spoken::{Hold, Spoken, silence_on_stop};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::Duration;

/// What the speaking thread gives back: the servos, and the run's summary or what went wrong.
type Spoke = (Servos, Result<Summary, String>);

/// How the run ended, once it has: the summary's dict, or nod's message.
type Ended = Result<Py<PyAny>, String>;

/// What a speaker is told at its start.
struct Setup {
    robot: Robot,
    model: Predictor,
    format: Format,
    hold: Hold,
    device: Option<String>,
    wait: Duration,
    lead_s: f64,
}

/// Speech fed as it is synthesised, played and spoken with the head.
#[pyclass(module = "nod._nod", frozen)]
pub struct Speaker {
    head: Py<Head>,
    stop: Arc<AtomicBool>,
    input: Mutex<Option<std::io::PipeWriter>>,
    thread: Mutex<Option<JoinHandle<Spoke>>>,
    ended: Mutex<Option<Ended>>,
    hold_ms: f64,
}

/// The stream layout `format` names, at `rate`.
fn stream_format(format: &str, rate: Option<u32>) -> PyResult<Format> {
    let raw = |encoding| match rate {
        Some(rate_hz) => Ok(Format::Raw { encoding, rate_hz }),
        None => Err(PyValueError::new_err(format!(
            "raw PCM ({format}) needs its rate (Hz)"
        ))),
    };
    match format {
        "wav" if rate.is_some() => Err(PyValueError::new_err(
            "rate is for raw PCM: a WAV stream's header says its rate",
        )),
        "wav" => Ok(Format::Wav),
        "s16le" => raw(Encoding::S16le),
        "f32le" => raw(Encoding::F32le),
        other => Err(PyValueError::new_err(format!(
            "format `{other}`: \"wav\", \"s16le\" or \"f32le\""
        ))),
    }
}

#[pymethods]
impl Speaker {
    /// Starts speaking, on `head`, what is fed (`format`: "wav" for a WAV stream whose header
    /// says its rate, "s16le" or "f32le" for raw mono PCM at `rate`). The sound plays on
    /// `audio_device` (default: the system's output), held back `lookahead_ms` (default and
    /// least: what the model reads ahead); the bundled live model unless `model`.
    #[new]
    #[pyo3(signature = (head, format, rate=None, lookahead_ms=None, model=None, audio_device=None, wait_s=30.0, lead_ms=60.0))]
    #[allow(clippy::too_many_arguments, reason = "Python's keyword arguments")]
    fn new(
        py: Python<'_>,
        head: Py<Head>,
        format: &str,
        rate: Option<u32>,
        lookahead_ms: Option<f64>,
        model: Option<&Model>,
        audio_device: Option<String>,
        wait_s: f64,
        lead_ms: f64,
    ) -> PyResult<Self> {
        let format = stream_format(format, rate)?;
        if !(0.1..=3600.0).contains(&wait_s) {
            return Err(PyValueError::new_err(format!(
                "wait_s must be 0.1..=3600 s, not {wait_s}"
            )));
        }
        if !(-1000.0..=1000.0).contains(&lead_ms) {
            return Err(PyValueError::new_err(format!(
                "lead_ms must be within ±1000 ms, not {lead_ms}"
            )));
        }
        let model = live_model(model, true)?;
        let hold = nod::spoken::hold_for(&model, lookahead_ms)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let (robot, servos) = take_head(py, &head)?;
        let (reader, writer) = std::io::pipe().map_err(err)?;
        let stop = Arc::new(AtomicBool::new(false));
        let setup = Setup {
            robot,
            model,
            format,
            hold,
            device: audio_device,
            wait: Duration::from_secs_f64(wait_s),
            lead_s: lead_ms / 1000.0,
        };
        let flag = Arc::clone(&stop);
        let thread = std::thread::spawn(move || {
            let mut servos = servos;
            let r = speak(&mut servos, &setup, reader, &flag);
            (servos, r)
        });
        Ok(Self {
            head,
            stop,
            input: Mutex::new(Some(writer)),
            thread: Mutex::new(Some(thread)),
            ended: Mutex::new(None),
            hold_ms: hold.hold_s * 1000.0,
        })
    }

    /// Feeds the stream's next bytes (any cut). Blocks, without the GIL, while the sound is
    /// far enough ahead of what plays (memory stays bounded). After `stop` they are discarded;
    /// once the speech has ended for another reason, its error is raised.
    fn feed_bytes(&self, py: Python<'_>, data: &[u8]) -> PyResult<()> {
        if self.stop.load(Ordering::Acquire) {
            return Ok(());
        }
        // Ended already (no speech in time, a bad stream): say why rather than take more.
        let ended = (self.thread.lock().unwrap_or_else(PoisonError::into_inner))
            .as_ref()
            .is_none_or(JoinHandle::is_finished);
        if ended {
            return Err(self.why_ended(py)?);
        }
        let written = {
            let mut input = self.input.lock().unwrap_or_else(PoisonError::into_inner);
            let Some(pipe) = input.as_mut() else {
                return Err(err("the speaker's input has ended"));
            };
            interruptible(py, &self.stop, || pipe.write_all(data))?
        };
        match written {
            Ok(()) => Ok(()),
            // The reader has gone: the speech ended (stopped, a bad stream, the servos).
            Err(_) if self.stop.load(Ordering::Acquire) => Ok(()),
            Err(_) => Err(self.why_ended(py)?),
        }
    }

    /// Ends the input: the head finishes with the sound, eases to neutral, and the Head is
    /// free again. Returns the run's summary (the same one when called again).
    fn end(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.input
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .take();
        self.finish(py)?.map_err(err)
    }

    /// Stops at once (someone interrupted the robot): the sound ends within a callback, the
    /// rest of the input is discarded, the head eases to neutral. From any thread; `end`
    /// then returns the summary.
    fn stop(&self) {
        self.stop.store(true, Ordering::Release);
    }

    /// How long the sound is held back before it plays, milliseconds.
    #[getter]
    fn latency_ms(&self) -> f64 {
        self.hold_ms
    }
}

impl Speaker {
    /// Why nothing more is taken, once the speech has ended: its error, or that it is over
    /// (a WAV header's declared length all played).
    fn why_ended(&self, py: Python<'_>) -> PyResult<PyErr> {
        Ok(match self.finish(py)? {
            Ok(_) => err(
                "the speech has ended (its WAV header's length is all played): nothing \
                 more is taken",
            ),
            Err(why) => err(why),
        })
    }

    /// Waits for the speaking thread (Ctrl-C stops it), gives the servos back to the head and
    /// keeps how the run ended.
    fn finish(&self, py: Python<'_>) -> PyResult<Ended> {
        let thread = self
            .thread
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .take();
        if let Some(thread) = thread {
            // Joined into a slot: after a Ctrl-C (which stops the run) the servos still go
            // back to the head before the interrupt is raised.
            let mut joined = None;
            let waited = interruptible(py, &self.stop, || joined = Some(thread.join()));
            let ended = match joined {
                Some(Ok((servos, result))) => {
                    self.head.borrow_mut(py).servos = Some(servos);
                    result.and_then(|s| summary(py, &s).map_err(|e| e.to_string()))
                }
                _ => Err("the speaker's control loop panicked".into()),
            };
            *self.ended.lock().unwrap_or_else(PoisonError::into_inner) = Some(ended);
            waited?;
        }
        let ended = self.ended.lock().unwrap_or_else(PoisonError::into_inner);
        Ok(match ended.as_ref() {
            Some(Ok(s)) => Ok(s.clone_ref(py)),
            Some(Err(e)) => Err(e.clone()),
            None => Err("the speaker did not run".into()),
        })
    }
}

impl Drop for Speaker {
    fn drop(&mut self) {
        // Dropped without end: the sound stops and the head is eased out, never left mid-motion.
        self.stop.store(true, Ordering::Release);
        self.input
            .get_mut()
            .unwrap_or_else(PoisonError::into_inner)
            .take();
        if let Some(t) = self
            .thread
            .get_mut()
            .unwrap_or_else(PoisonError::into_inner)
            .take()
        {
            let _ = t.join();
        }
    }
}

/// The speaking thread: waits for the stream's header, plays it and moves the head with it.
fn speak(
    servos: &mut Servos,
    setup: &Setup,
    reader: std::io::PipeReader,
    stop: &Arc<AtomicBool>,
) -> Result<Summary, String> {
    let incoming = match Incoming::open(
        move || Ok(reader),
        "the speech fed to the Speaker",
        setup.format,
        setup.wait,
        stop,
    ) {
        Ok(i) => i,
        // Stopped before any speech came (whatever the input did after): nothing moved.
        Err(_) if stop.load(Ordering::Acquire) => {
            return Ok(Summary {
                interrupted: true,
                ..Summary::default()
            });
        }
        Err(e) => return Err(e.to_string()),
    };
    if stop.load(Ordering::Acquire) {
        return Ok(Summary {
            interrupted: true,
            ..Summary::default()
        });
    }
    let Spoken {
        playback,
        mut live,
        ending,
    } = nod::spoken::start(incoming, &setup.model, setup.hold, setup.device.as_deref())
        .map_err(|e| e.to_string())?;
    let watching = silence_on_stop(&playback, stop);
    let empty = Trajectory::default();
    let mut plan = Plan::for_robot(&setup.robot, &empty);
    plan.lead_s = setup.lead_s;
    let run = run_with(
        servos,
        &plan,
        &mut live,
        &mut PlaybackClock::new(&playback),
        stop,
    );
    watching.store(true, Ordering::Release);
    let s = run.map_err(|e| e.error.to_string())?;
    match ending.early() {
        Some(why) if !s.interrupted => Err(format!("{why}; the head eased to neutral")),
        _ => Ok(s),
    }
}
