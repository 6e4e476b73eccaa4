//! What `nod speak` says: a WAV file (its whole trajectory computed first, with the file
//! model's lookahead) or speech streaming in as a TTS synthesises it (`nod speak -`, `--input
//! PIPE`: played as it arrives, the head moved by the live pipeline on the same playback
//! clock).

use super::Args;
use anyhow::{Result, bail};
use nod::audio::WavReader;
use nod::audio::incoming::{Ending, Format, Incoming};
use nod::audio::playback::Playback;
use nod::audio::stream::Encoding;
use nod::bus::control::{Plan, Targets};
use nod::live::LiveTargets;
use nod::model::Predictor;
use nod::motion::Trajectory;
use nod::spoken::{Hold, Spoken, silence_on_stop};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// How long a stream's first sound is waited for, and how long it may go silent (`--wait-s`):
/// longer than a dialogue system's slowest reply is synthesised, short enough that a hung TTS
/// does not hold the head for ever.
const DEFAULT_WAIT_S: f64 = 30.0;

/// How a stream's bytes are laid out (`--format`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum StreamFormat {
    /// A WAV stream (its length may be unknown: 0 or 0xFFFFFFFF, as TTS tools write to pipes).
    Wav,
    /// Raw signed 16-bit little-endian mono PCM (needs --rate).
    S16le,
    /// Raw 32-bit float little-endian mono PCM (needs --rate).
    F32le,
}

/// The speech: a file, or a stream still arriving.
pub enum Voice<'m> {
    /// A WAV file, spoken with its trajectory.
    File(PathBuf),
    /// A stream whose header has come.
    Stream {
        /// Its reader.
        incoming: Incoming,
        /// The live model that moves the head with it.
        model: &'m Predictor,
        /// How long the sound is held back, and how far ahead the model reads.
        hold: Hold,
    },
}

impl Voice<'_> {
    /// The file, if it is one (`--render` puts its sound in the video).
    #[cfg_attr(not(feature = "sim"), allow(dead_code))]
    pub fn file(&self) -> Option<&Path> {
        match self {
            Self::File(p) => Some(p),
            Self::Stream { .. } => None,
        }
    }
}

/// Where the stream comes from, if `args` name one: `-` (standard input) or `--input PATH`.
pub fn stream_source(args: &Args) -> Option<(String, Option<PathBuf>)> {
    match (&args.input, &args.stream_input) {
        (Some(p), None) if p.as_os_str() == "-" => Some(("standard input".into(), None)),
        (_, Some(p)) => Some((p.display().to_string(), Some(p.clone()))),
        _ => None,
    }
}

/// Refuses a stream's flags given with a file: they would be ignored.
pub fn refuse_stream_flags(args: &Args) -> Result<()> {
    let given = [
        (args.format != StreamFormat::Wav, "--format"),
        (args.rate.is_some(), "--rate"),
        (args.lookahead_ms.is_some(), "--lookahead-ms"),
        (args.wait_s.is_some(), "--wait-s"),
    ];
    if let Some((_, flag)) = given.iter().find(|(g, _)| *g) {
        bail!(
            "{flag} is for a stream (`nod speak -` or --input PATH); a WAV file's header says \
             what it holds, and all of it is there"
        );
    }
    Ok(())
}

/// The model a stream is spoken with (the bundled live model unless `--model`), checked
/// before the stream is awaited: a model that cannot run on a stream moves nothing.
pub fn stream_model(args: &Args) -> Result<Predictor> {
    for (given, flag, why) in [
        (
            args.no_audio,
            "--no-audio",
            "nod listen --stdin moves the head from a stream without playing it",
        ),
        (
            args.lockstep,
            "--lockstep",
            "a stream plays as it arrives, not faster",
        ),
        (
            args.render.is_some(),
            "--render",
            "the video is made from a file: save the stream and speak the file",
        ),
    ] {
        if given {
            bail!("{flag} does not go with a stream: {why}");
        }
    }
    let model = nod::model::load_or(args.model.as_deref(), nod::model::Bundled::Live)?;
    nod::live::check_held(&model)?;
    Ok(model)
}

/// Opens the stream named by `source` and waits for its header (up to `--wait-s`), so a stream
/// that is not speech is refused before the head moves.
pub fn open_stream<'m>(
    args: &Args,
    (what, path): (String, Option<PathBuf>),
    model: &'m Predictor,
    stop: &AtomicBool,
) -> Result<Voice<'m>> {
    let hold = nod::spoken::hold_for(model, args.lookahead_ms)
        .map_err(|e| anyhow::anyhow!("--lookahead-ms: {e}"))?;
    let format = match (args.format, args.rate) {
        (StreamFormat::Wav, Some(_)) => {
            bail!("--rate is for raw PCM: a WAV stream's header says its rate")
        }
        (StreamFormat::Wav, None) => Format::Wav,
        (_, None) => bail!("raw PCM needs its rate: add --rate HZ"),
        (f, Some(rate_hz)) => Format::Raw {
            encoding: match f {
                StreamFormat::S16le => Encoding::S16le,
                _ => Encoding::F32le,
            },
            rate_hz,
        },
    };
    let wait_s = args.wait_s.unwrap_or(DEFAULT_WAIT_S);
    if !(0.1..=3600.0).contains(&wait_s) {
        bail!("--wait-s must be 0.1..=3600 s, not {wait_s}");
    }
    eprintln!("nod speak: waiting for speech on {what} (up to {wait_s:.0} s)");
    let wait = Duration::from_secs_f64(wait_s);
    let incoming = match path {
        None => Incoming::open(|| Ok(std::io::stdin()), &what, format, wait, stop)?,
        Some(p) => Incoming::open(move || std::fs::File::open(p), &what, format, wait, stop)?,
    };
    Ok(Voice::Stream {
        incoming,
        model,
        hold,
    })
}

/// The sound playing, and where the head's targets come from. Dropped, it stops watching for
/// a stop.
pub struct Started<'m> {
    /// The sound (None with --no-audio or --lockstep).
    pub playback: Option<Playback>,
    /// A stream's live pipeline and its ending.
    live: Option<(LiveTargets<'m>, Ending)>,
    trajectory: &'m Trajectory,
    /// Set when the run is over: the watch on the stop flag ends.
    done: Arc<AtomicBool>,
}

impl Drop for Started<'_> {
    fn drop(&mut self) {
        self.done.store(true, Ordering::Release);
    }
}

/// `--control FIFO`: a `stop` line written there ends the speech as Ctrl-C does (a dialogue
/// system's barge-in: the person interrupts the robot). Read on a thread of its own, reopened
/// after each writer closes it.
pub fn control(path: &Path, stop: &Arc<AtomicBool>) -> Result<()> {
    use std::io::BufRead;
    use std::os::unix::fs::FileTypeExt;
    let kind = std::fs::metadata(path)
        .map_err(|e| anyhow::anyhow!("--control {}: {e}", path.display()))?
        .file_type();
    if !kind.is_fifo() {
        bail!(
            "--control {}: not a named pipe (make one with `mkfifo {}`)",
            path.display(),
            path.display()
        );
    }
    let (path, stop) = (path.to_path_buf(), Arc::clone(stop));
    std::thread::spawn(move || {
        let mut warned = false;
        loop {
            let Ok(f) = std::fs::File::open(&path) else {
                return;
            };
            for line in std::io::BufReader::new(f).lines() {
                let Ok(line) = line else { break };
                match line.trim() {
                    "stop" => stop.store(true, Ordering::Release),
                    "" => {}
                    other if !warned => {
                        warned = true;
                        eprintln!("nod speak: --control: `{other}` is not a command (`stop` is)");
                    }
                    _ => {}
                }
            }
        }
    });
    Ok(())
}

impl<'m> Started<'m> {
    /// No sound: the file's trajectory on the wall (or lockstep) clock.
    fn silent(trajectory: &'m Trajectory) -> Self {
        Self {
            playback: None,
            live: None,
            trajectory,
            done: Arc::new(AtomicBool::new(true)),
        }
    }

    /// The targets the loop follows (the file's trajectory or the stream's live pipeline), and
    /// the sound whose clock it follows.
    pub fn parts(&mut self) -> (&mut dyn Targets, Option<&Playback>) {
        let targets: &mut dyn Targets = match &mut self.live {
            Some((live, _)) => live,
            None => &mut self.trajectory,
        };
        (targets, self.playback.as_ref())
    }

    /// After the run: how the stream went, and an error if it ended early.
    pub fn report(&self) -> Result<()> {
        if let (Some(p), Some(_)) = (&self.playback, &self.live) {
            let (pauses, paused_s) = p.pauses();
            if pauses > 0 {
                eprintln!(
                    "nod speak: the speech paused {pauses} times waiting for the stream \
                     ({paused_s:.2} s in all); the head waited with it"
                );
            }
        }
        match &self.live {
            Some((_, ending)) => match ending.early() {
                Some(why) => bail!("{why}; the head eased to neutral"),
                None => Ok(()),
            },
            None => Ok(()),
        }
    }
}

/// Starts playing `voice` unless told not to, and sets the plan's lead when it plays; the
/// sound ends as soon as `stop` is set.
pub fn start<'m>(
    args: &Args,
    voice: Voice<'m>,
    plan: &mut Plan<'m>,
    stop: &Arc<AtomicBool>,
) -> Result<Started<'m>> {
    // Sound heard later than the device says: moving the same lead ahead of it means
    // sampling the targets that much less far ahead of the device's clock.
    let lead_s = (args.lead_ms - args.output_latency_ms) / 1000.0;
    let device = args.audio_device.as_deref();
    let trajectory = plan.trajectory;
    match voice {
        Voice::File(input) => {
            if args.no_audio {
                return Ok(Started::silent(trajectory));
            }
            if args.lockstep {
                eprintln!(
                    "nod speak: --lockstep runs faster than real time: the sound is not played"
                );
                return Ok(Started::silent(trajectory));
            }
            let mut reader = WavReader::open(&input)?;
            let rate = reader.info().sample_rate_hz;
            let mut mono = Vec::new();
            while reader.read_mono(1 << 16, &mut mono)? > 0 {}
            let p = Playback::start(&mono, rate, device)?;
            eprintln!("nod speak: playing {} on `{}`", input.display(), p.device());
            plan.lead_s = lead_s;
            Ok(Started {
                done: silence_on_stop(&p, stop),
                playback: Some(p),
                live: None,
                trajectory,
            })
        }
        Voice::Stream {
            incoming,
            model,
            hold,
        } => {
            let spec = incoming.spec();
            let Spoken {
                playback: p,
                live,
                ending,
            } = nod::spoken::start(incoming, model, hold, device)?;
            eprintln!(
                "nod speak: ready: the stream ({} Hz, {} channel{}) plays on `{}` as it arrives, held back {:.0} ms",
                spec.rate_hz,
                spec.channels,
                if spec.channels == 1 { "" } else { "s" },
                p.device(),
                hold.hold_s * 1000.0
            );
            plan.lead_s = lead_s;
            Ok(Started {
                done: silence_on_stop(&p, stop),
                playback: Some(p),
                live: Some((live, ending)),
                trajectory,
            })
        }
    }
}
