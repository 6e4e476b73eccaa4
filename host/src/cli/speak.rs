//! `nod speak [IN.wav | - | --input PIPE] [--robot robot.toml] [--sim] [--render OUT.mp4]`:
//! speech in, a moving head out. Features → network → shaper → bus, on the simulated head when
//! no robot is configured (or with `--sim`), on the robot's servos otherwise. A file is spoken
//! with its whole trajectory; a stream (a TTS writing to a pipe) is played as it arrives and
//! the live pipeline moves the head on the same playback clock ([`voice`]).

use super::connect::{Destination, Target, open_head};
use anyhow::{Context, Result, bail};
use nod::audio::clock::PlaybackClock;
use nod::audio::playback::Playback;
use nod::bus::control::{Clock, Plan, RunError, StepClock, Summary, WallClock};
use nod_core::Axis;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

#[cfg(feature = "sim")]
mod simulated;
mod voice;

use voice::{StreamFormat, Voice};

/// The simulated head's half of `nod speak`.
#[cfg(feature = "sim")]
use simulated::run_sim as run_simulated;

/// Without the `sim` feature there is no simulated head to speak on.
#[cfg(not(feature = "sim"))]
fn run_simulated<'a>(
    _: &Args,
    _: &nod::robot::Robot,
    _: Voice<'a>,
    _: &mut Plan<'a>,
    _: &Arc<AtomicBool>,
    _: f64,
) -> Result<()> {
    Err(super::connect::no_sim())
}

/// Arguments of `nod speak`.
#[derive(clap::Args)]
pub struct Args {
    /// Speech (WAV), or `-`: a stream on standard input, played as it arrives (`tts … | nod
    /// speak -`). Default: the bundled sample.
    input: Option<PathBuf>,
    /// Speech as a stream from this file or named pipe (played as it arrives, like `-`).
    #[arg(long = "input", value_name = "PATH", conflicts_with = "input")]
    stream_input: Option<PathBuf>,
    /// A stream's layout: a WAV stream (its length may be unknown) or raw mono PCM.
    #[arg(long, value_enum, default_value_t = StreamFormat::Wav)]
    format: StreamFormat,
    /// Raw PCM's sample rate, Hz (a WAV stream's header says its own).
    #[arg(long, value_name = "HZ")]
    rate: Option<u32>,
    /// Hold a stream's sound back this long before it plays (and after it runs short), ms.
    /// Default and least: what the model reads ahead of each frame (its features' lookahead).
    #[arg(long, value_name = "MS")]
    lookahead_ms: Option<f64>,
    /// A named pipe: a `stop` line written there ends the speech as Ctrl-C does (the sound
    /// within a callback, the head eased to neutral), for a dialogue system whose listener
    /// hears the person interrupt.
    #[arg(long, value_name = "FIFO")]
    control: Option<PathBuf>,
    /// How long to wait for a stream's header (then nothing has moved), and how long it may
    /// then send nothing, its first sound included, before nod gives up on it and eases the
    /// head to neutral, seconds [default: 30].
    #[arg(long, value_name = "S")]
    wait_s: Option<f64>,
    #[command(flatten)]
    target: Target,
    /// Model file (default: the bundled model).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Write a video of the simulated head with the speech (needs the simulated head).
    #[arg(long, value_name = "OUT.mp4")]
    render: Option<PathBuf>,
    /// Write the simulated head's telemetry (commanded vs simulated angles) as CSV.
    #[arg(long, value_name = "CSV")]
    telemetry: Option<PathBuf>,
    /// Simulated head in lockstep: as fast as possible, deterministic (for tests and previews).
    /// Faster than the sound can play, so the sound is not played (and says so).
    #[arg(long)]
    lockstep: bool,
    /// Faults to inject into the simulated head (as `nod sim --fault`).
    #[arg(long, value_name = "SPEC")]
    fault: Vec<String>,
    /// Drive the simulated head through the safety bridge's firmware, running in QEMU as the
    /// simulated bus's master (as `nod sim --bridge`; needs `make firmware`).
    #[arg(long, conflicts_with = "lockstep")]
    bridge: bool,
    /// The bridge firmware's ELF (default: what `make firmware` builds).
    #[arg(long, value_name = "ELF", requires = "bridge")]
    firmware: Option<PathBuf>,
    /// Do not play the speech: move the head on the wall clock.
    #[arg(long)]
    no_audio: bool,
    /// Audio output device (its name or id; default: the system's default output).
    #[arg(long, value_name = "NAME", conflicts_with_all = ["no_audio", "lockstep"])]
    audio_device: Option<String>,
    /// With audio on the simulated head: write, per setpoint, when its goal reached the servos
    /// against when the matching audio was heard (CSV), and print the offset statistics.
    #[arg(long, value_name = "CSV", conflicts_with_all = ["no_audio", "lockstep"])]
    sync_log: Option<PathBuf>,
    /// Schedule on the wall clock from the moment playback starts instead of the playback
    /// clock (the naive way; for comparing sync).
    #[arg(long, hide = true, conflicts_with_all = ["no_audio", "lockstep"])]
    wall_clock: bool,
    /// Move the head this many milliseconds ahead of the sound, to make up for shaping and the
    /// servos' response (with audio only).
    #[arg(
        long,
        value_name = "MS",
        default_value_t = 60.0,
        allow_hyphen_values = true,
        conflicts_with_all = ["no_audio", "lockstep"]
    )]
    lead_ms: f64,
    /// Latency the output adds after what the device reports to nod, milliseconds: the sound
    /// is heard that much later than ALSA's timestamps say (JACK's own playback latency
    /// through ALSA's jack plugin — `jack_lsp -l` shows it —, a Bluetooth sink's; measure it
    /// with scripts/sync_external.py). The head waits for it.
    #[arg(
        long,
        value_name = "MS",
        default_value_t = 0.0,
        value_parser = latency_ms,
        conflicts_with_all = ["no_audio", "lockstep"]
    )]
    output_latency_ms: f64,
}

/// An output latency: 0 to 1000 ms.
fn latency_ms(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if (0.0..=1000.0).contains(&v) => Ok(v),
        Ok(v) => Err(format!("{v} ms is outside 0..=1000")),
        Err(_) => Err(format!("`{s}` is not a number of milliseconds")),
    }
}

fn print_summary(s: &Summary, period_s: Option<f64>, target: &str) {
    let peaks = Axis::ALL
        .iter()
        .zip(s.peak_deg)
        .map(|(a, p)| format!("{} {p:.1}°", a.name()))
        .collect::<Vec<_>>()
        .join(", ");
    let limits = Axis::ALL
        .iter()
        .zip(s.time_at_limit_s)
        .map(|(a, t)| format!("{} {t:.2} s", a.name()))
        .collect::<Vec<_>>()
        .join(", ");
    eprintln!(
        "nod speak: {target}: {:.2} s, {} setpoints, {} bus errors retried, longest bus silence {:.1} ms, {}{}",
        s.duration_s,
        s.setpoints,
        s.retries,
        s.max_silence_s * 1e3,
        match period_s {
            Some(p) => format!(
                "setpoint period jitter p99 {:.2} ms",
                s.jitter_percentile_s(p, 99.0) * 1e3
            ),
            None => "lockstep clock".into(),
        },
        if s.interrupted { " (interrupted)" } else { "" }
    );
    if let Some(sched) = &s.scheduling {
        eprintln!("nod speak: the control loop ran with {sched}");
    }
    if s.max_reply_s > 0.0 {
        eprintln!(
            "nod speak: the longest servo reply took {:.1} ms (robot.toml's bus.reply_timeout_ms \
             must cover it, plus the transfer time)",
            s.max_reply_s * 1e3
        );
    }
    if s.max_late_s * 1e3 >= f64::from(nod::bus::servos::LATE_NOTE_MS) {
        eprintln!(
            "nod speak: nod's loop was late by up to {:.0} ms at the close of a reply window: the \
             computer is busy (README: \"Timing on a busy computer\")",
            s.max_late_s * 1e3
        );
    }
    if s.held_periods > 0 {
        eprintln!(
            "nod speak: held the goals for {} control periods while the sound stood still",
            s.held_periods
        );
    }
    let temps = s
        .peak_temperature_c
        .iter()
        .map(|t| format!("{t}"))
        .collect::<Vec<_>>()
        .join("/");
    eprintln!(
        "nod speak: peak angles {peaks}; time at limits {limits}; peak temperatures {temps} °C"
    );
    report_past_limits("nod speak", s.past_limit_deg);
}

/// Says which joints went past their `robot.toml` limits (more than 0.05°, a tick's worth)
/// and what keeps them inside.
pub fn report_past_limits(who: &str, past_deg: [f64; 3]) {
    for (a, past) in Axis::ALL.iter().zip(past_deg) {
        if past > 0.05 {
            eprintln!(
                "{who}: {} went {past:.2}° past its limit under load; robot.toml's \
                 joints.{}.load_margin_deg keeps commands that far inside the limits",
                a.name(),
                a.name()
            );
        }
    }
}

/// Runs the command.
pub fn run_cmd(args: &Args) -> Result<()> {
    let (robot, dest) = args.target.resolve()?;
    let use_sim = dest == Destination::Sim;
    if !use_sim
        && (args.render.is_some()
            || args.telemetry.is_some()
            || args.lockstep
            || args.sync_log.is_some())
    {
        bail!(
            "--render, --telemetry, --lockstep and --sync-log need the simulated head: add --sim"
        );
    }
    if !use_sim && !args.fault.is_empty() {
        bail!("--fault injects faults into the simulated head: add --sim");
    }
    if !use_sim && args.bridge {
        bail!(
            "--bridge puts the firmware between nod and the simulated head: add --sim (a \
             robot's bridge is robot.toml's bus.link = \"bridge\")"
        );
    }
    if !(-1000.0..=1000.0).contains(&args.lead_ms) {
        bail!("--lead-ms must be within ±1000 ms, not {}", args.lead_ms);
    }
    // Ctrl-C and --control first: a stop while a stream is awaited counts too.
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))
        .context("installing the Ctrl-C handler")?;
    if let Some(fifo) = &args.control {
        voice::control(fifo, &stop)?;
    }
    // The stream's model, and its wait for the header, come before the head moves.
    let (stream_model, file_trajectory, empty);
    let (voice, trajectory) = match voice::stream_source(args) {
        Some(source) => {
            stream_model = voice::stream_model(args)?;
            empty = nod::motion::Trajectory::default();
            (
                voice::open_stream(args, source, &stream_model, &stop)?,
                &empty,
            )
        }
        None => {
            voice::refuse_stream_flags(args)?;
            let input = match &args.input {
                Some(p) => p.clone(),
                None => bundled_speech()?,
            };
            file_trajectory = nod::pipeline::trajectory(&input, args.model.as_deref())?;
            (Voice::File(input), &file_trajectory)
        }
    };
    let mut plan = Plan::for_robot(&robot, trajectory);
    let period_s = 1.0 / f64::from(robot.shaper.control_rate_hz);

    if !use_sim {
        let mut head = open_head(&robot, &dest, false)?;
        let mut started = voice::start(args, voice, &mut plan, &stop)?;
        let (targets, playback) = started.parts();
        let result = head.run_with(&plan, targets, &mut clock(args, playback), &stop);
        report_audio(playback);
        let shown = finish(result, Some(period_s), head.path());
        return shown.and(started.report());
    }

    run_simulated(args, &robot, voice, &mut plan, &stop, period_s)
}

/// Says when the sound did not play smoothly: the head followed it, but the listener heard a gap.
fn report_audio(playback: Option<&Playback>) {
    let Some(p) = playback else { return };
    let (jumps, largest_ms) = p.clock_jumps();
    // A stream's pauses move the clock too; they are reported as pauses.
    let jumps = jumps.saturating_sub(p.pauses().0);
    let errors = p.stream_errors();
    if jumps > 0 || errors > 0 {
        eprintln!(
            "nod speak: the audio clock jumped {jumps} times (largest {largest_ms:.1} ms: \
             underruns or a stalled device; the head followed the sound), {errors} device errors \
             (an underrun pauses the sound: the listener heard a gap, nothing was lost)"
        );
    }
    match p.callback_priority() {
        Some(prio) => {
            eprintln!("nod speak: the sound's callbacks ran with real-time (SCHED_FIFO {prio})")
        }
        None => eprintln!(
            "nod speak: the sound's callbacks ran with normal scheduling: on a busy computer the \
             device may underrun (README: \"Timing on a busy computer\")"
        ),
    }
}

/// The loop's clock: the playback clock with audio, else lockstep or the wall clock.
fn clock<'a>(args: &Args, audio: Option<&'a Playback>) -> Box<dyn Clock + 'a> {
    match audio {
        Some(_) if args.wall_clock => Box::new(WallClock::start()),
        Some(p) => Box::new(PlaybackClock::new(p)),
        None if args.lockstep => Box::new(StepClock::default()),
        None => Box::new(WallClock::start()),
    }
}

fn finish(result: Result<Summary, RunError>, period_s: Option<f64>, target: &str) -> Result<()> {
    match result {
        Ok(s) => {
            print_summary(&s, period_s, target);
            Ok(())
        }
        Err(e) => {
            print_summary(&e.summary, period_s, target);
            let what = match e.joint {
                Some(_) => "the other joints eased to neutral",
                None => "stopped",
            };
            bail!("{} ({what})", e.error)
        }
    }
}

/// The bundled speech sample, when no speech is named (it is only in a source checkout).
pub fn bundled_speech() -> Result<PathBuf> {
    let sample =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/speech/arctic_a0007.wav");
    if !sample.exists() {
        bail!("no speech given: name a WAV file (the bundled sample is only in a source checkout)");
    }
    Ok(sample)
}
