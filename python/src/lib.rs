//! nod for Python (`import nod`): the same stages as the command line — features, the model,
//! the shaper and the servo bus — for a robot application written in Python. The Python side
//! (`python/nod/__init__.py`) converts inputs and documents the API; this is the extension it
//! wraps (`nod._nod`).

use nod::bus::control::{Plan, Summary, WallClock, run, run_with};
use nod::bus::jog;
use nod::bus::servos::Servos;
use nod::features::extract;
use nod::live::{LiveStats, LiveTargets};
use nod::model::{Bundled, Predictor};
use nod::motion::Trajectory;
use nod::robot::{Link, Robot};
use nod_core::Axis;
use nod_core::units::Degrees;
use numpy::{PyArray1, PyArray2, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

mod speaker;

pyo3::create_exception!(
    _nod,
    NodError,
    pyo3::exceptions::PyRuntimeError,
    "What nod refused or what went wrong on the head, with nod's own message."
);

fn err(e: impl std::fmt::Display) -> PyErr {
    NodError::new_err(e.to_string())
}

/// The samples of a 1-D float32 array, with the rate checked as a WAV's is.
fn checked<'a>(a: &'a PyReadonlyArray1<'_, f32>, rate: u32) -> PyResult<&'a [f32]> {
    if !(8_000..=384_000).contains(&rate) {
        return Err(PyValueError::new_err(format!(
            "rate must be 8000..=384000 Hz, not {rate}"
        )));
    }
    let s = a
        .as_slice()
        .map_err(|e| PyValueError::new_err(format!("samples: {e}")))?;
    if let Some(x) = s.iter().find(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "samples must be finite, not {x}"
        )));
    }
    Ok(s)
}

fn rows<'py>(py: Python<'py>, v: &[Vec<f32>]) -> PyResult<Bound<'py, PyArray2<f32>>> {
    if v.is_empty() {
        return Ok(PyArray2::zeros(py, [0, 3], false));
    }
    PyArray2::from_vec2(py, v).map_err(err)
}

/// A model: a network or a trajectory-HMM system, from a file or bundled.
#[pyclass(module = "nod._nod", frozen)]
struct Model {
    inner: Predictor,
}

#[pymethods]
impl Model {
    /// The model file at `path` (either kind).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        Predictor::load(&path)
            .map(|inner| Self { inner })
            .map_err(err)
    }

    /// A bundled model: "default" (files), "live" (no lookahead) or "paper" (the paper's
    /// 42-80-3 network).
    #[staticmethod]
    fn bundled(name: &str) -> PyResult<Self> {
        let which = match name {
            "default" => Bundled::Default,
            "live" => Bundled::Live,
            "paper" => Bundled::Paper,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "no bundled model `{name}`: default, live or paper"
                )));
            }
        };
        let inner = which.model().map(Predictor::Network).map_err(err)?;
        Ok(Self { inner })
    }

    /// "network" or "trajectory-HMM".
    #[getter]
    fn kind(&self) -> &'static str {
        self.inner.kind()
    }
}

/// 16 kHz speech of `samples` at `rate`.
fn speech(a: &PyReadonlyArray1<'_, f32>, rate: u32) -> PyResult<Vec<f32>> {
    nod::audio::to_model_rate(checked(a, rate)?, rate).map_err(err)
}

/// A WAV file's samples mixed to mono (float32 in [-1, 1]) and its rate, as nod reads it.
#[pyfunction]
fn read_wav<'py>(py: Python<'py>, path: PathBuf) -> PyResult<(Bound<'py, PyArray1<f32>>, u32)> {
    let mut reader = nod::audio::WavReader::open(&path).map_err(err)?;
    let rate = reader.info().sample_rate_hz;
    let mut mono = Vec::new();
    while reader.read_mono(1 << 16, &mut mono).map_err(err)? > 0 {}
    Ok((PyArray1::from_vec(py, mono), rate))
}

/// The 42 features per 10 ms frame of `samples` (float32 in [-1, 1]) at `rate` Hz, as
/// `nod features` gives for the same samples in a WAV.
#[pyfunction]
fn features<'py>(
    py: Python<'py>,
    samples: PyReadonlyArray1<'py, f32>,
    rate: u32,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let audio = speech(&samples, rate)?;
    let frames = py
        .detach(|| extract(&audio, &nod::features::FeatureConfig::default()))
        .map_err(err)?;
    let v: Vec<Vec<f32>> = frames.iter().map(|f| f.features.to_vec()).collect();
    PyArray2::from_vec2(py, &v).map_err(err)
}

/// The model given, or the bundled default (for files).
fn model_or_default(model: Option<&Model>) -> PyResult<std::borrow::Cow<'_, Predictor>> {
    match model {
        Some(m) => Ok(std::borrow::Cow::Borrowed(&m.inner)),
        None => (Bundled::Default.model())
            .map(|m| std::borrow::Cow::Owned(Predictor::Network(m)))
            .map_err(err),
    }
}

fn trajectory(py: Python<'_>, model: &Predictor, audio: &[f32]) -> PyResult<Trajectory> {
    py.detach(|| nod::pipeline::predict(model, audio))
        .map_err(err)
}

/// Pitch, yaw and roll in degrees per 10 ms frame for `samples` at `rate` Hz, as `nod
/// predict` gives (the bundled default model unless `model` is given).
#[pyfunction]
#[pyo3(signature = (samples, rate, model=None))]
fn predict<'py>(
    py: Python<'py>,
    samples: PyReadonlyArray1<'py, f32>,
    rate: u32,
    model: Option<&Model>,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let audio = speech(&samples, rate)?;
    let t = trajectory(py, &*model_or_default(model)?, &audio)?;
    let v: Vec<Vec<f32>> = t.angles.iter().map(|a| a.to_vec()).collect();
    rows(py, &v)
}

/// Runs `work` on a thread of its own with the GIL released, checking for Ctrl-C meanwhile: on
/// an interrupt `stop` is set (the loop eases the head to neutral), the work finishes, and the
/// interrupt is raised.
fn interruptible<T: Send>(
    py: Python<'_>,
    stop: &AtomicBool,
    work: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    let mut interrupted = None;
    let out = py.detach(|| {
        std::thread::scope(|s| {
            let h = s.spawn(work);
            while !h.is_finished() {
                if interrupted.is_none()
                    && let Err(e) = Python::attach(|py| py.check_signals())
                {
                    stop.store(true, Ordering::Relaxed);
                    interrupted = Some(e);
                }
                std::thread::sleep(Duration::from_millis(10));
            }
            h.join()
        })
    });
    match (out, interrupted) {
        (_, Some(e)) => Err(e),
        (Ok(v), None) => Ok(v),
        (Err(_), None) => Err(err("the control loop panicked")),
    }
}

fn summary(py: Python<'_>, s: &Summary) -> PyResult<Py<PyAny>> {
    let d = pyo3::types::PyDict::new(py);
    d.set_item("duration_s", s.duration_s)?;
    d.set_item("setpoints", s.setpoints)?;
    d.set_item("retries", s.retries)?;
    d.set_item("max_silence_ms", s.max_silence_s * 1e3)?;
    d.set_item("interrupted", s.interrupted)?;
    d.set_item("peak_deg", s.peak_deg.to_vec())?;
    d.set_item("final_present_deg", s.final_present_deg.to_vec())?;
    d.set_item("past_limit_deg", s.past_limit_deg.to_vec())?;
    Ok(d.into_any().unbind())
}

/// A head: the simulated one, or a robot's servos on robot.toml's bus.
#[pyclass(module = "nod._nod", unsendable)]
struct Head {
    robot: Robot,
    servos: Option<Servos>,
    #[allow(dead_code, reason = "held: dropping it stops the simulated head")]
    sim: Option<nod_sim::server::Server>,
}

impl Head {
    fn servos(&mut self) -> PyResult<&mut Servos> {
        self.servos
            .as_mut()
            .ok_or_else(|| err("the head is closed (or a Listener is driving it)"))
    }
}

#[pymethods]
impl Head {
    /// `Head(robot="robot.toml")` drives that robot's servos on its bus.port;
    /// `Head(sim=True)` the simulated head (with robot.toml's joints when given).
    #[new]
    #[pyo3(signature = (robot=None, sim=false))]
    fn new(py: Python<'_>, robot: Option<PathBuf>, sim: bool) -> PyResult<Self> {
        let robot = match &robot {
            Some(p) => Robot::load(Some(p.as_path())).map_err(err)?,
            None if sim => Robot::load(None).map_err(err)?,
            None => {
                return Err(PyValueError::new_err(
                    "Head needs robot=\"robot.toml\" (a robot's servos) or sim=True",
                ));
            }
        };
        if !sim && robot.bus.link == Link::Bridge {
            return Err(err(
                "robot.toml's bus.link is \"bridge\": the Python package drives the servos' \
                 bus directly; use `nod speak` / `nod listen` through a bridge",
            ));
        }
        py.detach(|| {
            let (path, sim) = if sim {
                let world = nod::simulated::world_for(&robot).map_err(err)?;
                let server =
                    nod_sim::server::Server::start(world, Default::default()).map_err(err)?;
                (server.path().display().to_string(), Some(server))
            } else {
                (nod::bus::port::resolve(&robot.bus.port).map_err(err)?, None)
            };
            let mut servos = Servos::for_robot(&path, &robot).map_err(err)?;
            servos.check_ready().map_err(err)?;
            Ok(Self {
                robot,
                servos: Some(servos),
                sim,
            })
        })
    }

    /// Moves the head with `samples` (float32 speech at `rate` Hz), the sound played on the
    /// default output when `audio`; returns the run's summary. Ctrl-C eases the head to
    /// neutral, then raises KeyboardInterrupt.
    #[pyo3(signature = (samples, rate, audio=true, model=None))]
    fn speak(
        &mut self,
        py: Python<'_>,
        samples: PyReadonlyArray1<'_, f32>,
        rate: u32,
        audio: bool,
        model: Option<&Model>,
    ) -> PyResult<Py<PyAny>> {
        let mono = checked(&samples, rate)?.to_vec();
        let audio16 = nod::audio::to_model_rate(&mono, rate).map_err(err)?;
        let t = trajectory(py, &*model_or_default(model)?, &audio16)?;
        let robot = self.robot.clone();
        let servos = self.servos()?;
        let stop = AtomicBool::new(false);
        let result = interruptible(py, &stop, || {
            let mut plan = Plan::for_robot(&robot, &t);
            if audio {
                let p = nod::audio::playback::Playback::start(&mono, rate, None)
                    .map_err(|e| e.to_string())?;
                plan.lead_s = 0.06;
                let mut clock = nod::audio::clock::PlaybackClock::new(&p);
                run(servos, &plan, &mut clock, &stop).map_err(|e| e.error.to_string())
            } else {
                run(servos, &plan, &mut WallClock::start(), &stop).map_err(|e| e.error.to_string())
            }
        })?;
        let s = result.map_err(err)?;
        summary(py, &s)
    }

    /// Moves `joint` ("pitch", "yaw" or "roll") to `deg` within its limits and speeds, the
    /// others holding; returns where it went (degrees, after clamping to its limits).
    fn jog(&mut self, py: Python<'_>, joint: &str, deg: f32) -> PyResult<f32> {
        let Some(axis) = Axis::ALL.into_iter().find(|a| a.name() == joint) else {
            return Err(PyValueError::new_err(format!(
                "unknown joint `{joint}`: pitch, yaw or roll"
            )));
        };
        if !deg.is_finite() {
            return Err(PyValueError::new_err(format!(
                "{deg} is not a finite angle"
            )));
        }
        let i = axis as usize;
        let robot = self.robot.clone();
        let servos = self.servos()?;
        let goal = py
            .detach(|| {
                jog::move_to(
                    servos,
                    &robot,
                    |mut g| {
                        g[i] = Degrees(deg);
                        g
                    },
                    true,
                )
            })
            .map_err(err)?;
        Ok(goal[i].0)
    }

    /// Moves the head to its neutral pose (robot.toml's), within its limits and speeds.
    fn neutral(&mut self, py: Python<'_>) -> PyResult<()> {
        let robot = self.robot.clone();
        let neutral = robot.shaper.neutral;
        let servos = self.servos()?;
        py.detach(|| jog::move_to(servos, &robot, |_| neutral, true))
            .map_err(err)?;
        Ok(())
    }

    /// Where the head is: pitch, yaw and roll in degrees.
    fn present(&mut self) -> PyResult<(f32, f32, f32)> {
        let p = jog::present(self.servos()?).map_err(err)?;
        Ok((p[0].0, p[1].0, p[2].0))
    }

    /// Lets go of the head (and stops the simulated one). Idempotent.
    fn close(&mut self) {
        self.servos = None;
        self.sim = None;
    }
}

/// The model for live speech: `model`, or the bundled live model; refused if it cannot run on
/// live audio, or (`held`: a stream whose sound is held back, a `Speaker`'s) on such a stream.
fn live_model(model: Option<&Model>, held: bool) -> PyResult<Predictor> {
    let model = match model {
        Some(m) => m.inner.clone(),
        None => Bundled::Live.model().map(Predictor::Network).map_err(err)?,
    };
    if held {
        nod::live::check_held(&model).map_err(err)?;
    } else {
        nod::live::check_model(&model).map_err(err)?;
    }
    Ok(model)
}

/// The head's robot and its servos, taken for a listener or a speaker until it gives them back.
fn take_head(py: Python<'_>, head: &Py<Head>) -> PyResult<(Robot, Servos)> {
    let mut h = head.borrow_mut(py);
    let servos = (h.servos.take()).ok_or_else(|| err("the head is closed or busy"))?;
    Ok((h.robot.clone(), servos))
}

/// What the listener's control thread gives back.
type Finished = (Servos, Result<Summary, String>, LiveStats);

/// Live speech a robot already has (its TTS output) moves the head as it comes.
#[pyclass(module = "nod._nod", unsendable)]
struct Listener {
    head: Py<Head>,
    pcm: Option<std::io::PipeWriter>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<Finished>>,
    latency_ms: f64,
    stats: Option<LiveStats>,
}

#[pymethods]
impl Listener {
    /// Starts driving `head` from the audio fed at `rate` Hz (the bundled live model unless
    /// `model` is given).
    #[new]
    #[pyo3(signature = (head, rate=16000, model=None))]
    fn new(py: Python<'_>, head: Py<Head>, rate: u32, model: Option<&Model>) -> PyResult<Self> {
        if !(8_000..=192_000).contains(&rate) {
            return Err(PyValueError::new_err(format!(
                "rate must be 8000..=192000 Hz, not {rate}"
            )));
        }
        let model = live_model(model, false)?;
        let (robot, servos) = take_head(py, &head)?;
        let (reader, writer) = std::io::pipe().map_err(err)?;
        let lookahead = model.features().lookahead_frames();
        let smoothing = nod::live::smoothing_frames(&model);
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let thread = std::thread::spawn(move || {
            let mut servos = servos;
            let source = nod::audio::capture::from_reader(reader, rate);
            let mut live = match LiveTargets::new(source, &model, true) {
                Ok(l) => {
                    let _ = ready_tx.send(Ok(l.lag_frames()));
                    l
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e.to_string()));
                    return (servos, Err(String::new()), LiveStats::default());
                }
            };
            let empty = Trajectory::default();
            let plan = Plan::for_robot(&robot, &empty);
            let r = run_with(
                &mut servos,
                &plan,
                &mut live,
                &mut WallClock::start(),
                &flag,
            )
            .map_err(|e| e.error.to_string());
            (servos, r, std::mem::take(&mut live.stats))
        });
        let lag = match ready_rx.recv() {
            Ok(Ok(lag)) => lag,
            failed => {
                // The servos go back to the head it was started with.
                if let Ok((servos, _, _)) = thread.join() {
                    head.borrow_mut(py).servos = Some(servos);
                }
                return Err(err(match failed {
                    Ok(Err(e)) => e,
                    _ => "the listener did not start".into(),
                }));
            }
        };
        Ok(Self {
            head,
            pcm: Some(writer),
            stop,
            thread: Some(thread),
            latency_ms: (lookahead + (smoothing - 1) / 2 + lag) as f64 * 10.0,
            stats: None,
        })
    }

    /// Feeds a chunk of float32 samples in [-1, 1] (any length). Blocks, without the GIL,
    /// while the pipeline is a few seconds behind (the audio is taken at its own pace).
    fn feed(&mut self, py: Python<'_>, chunk: PyReadonlyArray1<'_, f32>) -> PyResult<()> {
        let s = chunk
            .as_slice()
            .map_err(|e| PyValueError::new_err(format!("chunk: {e}")))?;
        if let Some(x) = s.iter().find(|x| !x.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "samples must be finite, not {x}"
            )));
        }
        let bytes: Vec<u8> = s
            .iter()
            .flat_map(|x| ((x.clamp(-1.0, 1.0) * 32767.0).round() as i16).to_le_bytes())
            .collect();
        let pcm = self
            .pcm
            .as_mut()
            .ok_or_else(|| err("the listener is closed"))?;
        py.detach(|| pcm.write_all(&bytes)).map_err(err)
    }

    /// The audio a frame's motion waits for, milliseconds: the features' lookahead, the live
    /// smoothing's delay and an HMM decoder's lag (processing and the bus come on top).
    #[getter]
    fn latency_ms(&self) -> f64 {
        self.latency_ms
    }

    /// Ends the input; the head finishes what was fed, eases to neutral, and the Head is free
    /// again. Returns the run's summary. Ctrl-C stops it at once (eased to neutral).
    fn close(&mut self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.pcm = None;
        let Some(thread) = self.thread.take() else {
            return Err(err("the listener is already closed"));
        };
        let stop = Arc::clone(&self.stop);
        let joined = interruptible(py, &stop, || thread.join());
        let (servos, result, stats) = match joined {
            Ok(Ok(f)) => f,
            Ok(Err(_)) => return Err(err("the listener's control loop panicked")),
            Err(e) => return Err(e),
        };
        self.head.borrow_mut(py).servos = Some(servos);
        self.stats = Some(stats);
        let s = result.map_err(err)?;
        summary(py, &s)
    }

    /// Each frame's prediction so far kept (after `close`): frames × 3, degrees.
    fn predictions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let stats = self
            .stats
            .as_ref()
            .ok_or_else(|| err("close the listener first"))?;
        let v: Vec<Vec<f32>> = stats.predictions.iter().map(|(_, a)| a.to_vec()).collect();
        rows(py, &v)
    }
}

impl Drop for Listener {
    fn drop(&mut self) {
        // A listener dropped without close: the head is eased out, never left mid-motion.
        self.pcm = None;
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The extension module.
#[pymodule]
fn _nod(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(features, m)?)?;
    m.add_function(wrap_pyfunction!(predict, m)?)?;
    m.add_function(wrap_pyfunction!(read_wav, m)?)?;
    m.add_class::<Model>()?;
    m.add_class::<Head>()?;
    m.add_class::<Listener>()?;
    m.add_class::<speaker::Speaker>()?;
    m.add("NodError", m.py().get_type::<NodError>())?;
    Ok(())
}
