//! `nod listen [--audio-device NAME | --stdin [--rate HZ] | --input PIPE] [--robot] [--sim]`:
//! live speech → streaming features → network → shaper → bus, with the smallest lookahead the
//! features allow. `--stdin` / `--input` take raw signed 16-bit little-endian mono PCM, so a
//! robot's text-to-speech can play its audio and pipe the same samples to nod.

use super::connect::{Head, Target, open_head};
use anyhow::{Context, Result, bail};
use nod::audio::capture::{from_reader, microphone};
use nod::bus::control::{Plan, WallClock};
use nod::hmm::stream::{DEFAULT_LAG_FRAMES, MAX_LAG_FRAMES};
use nod::live::LiveTargets;
use nod::model::Predictor;
use nod::motion::Trajectory;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Arguments of `nod listen`.
#[derive(clap::Args)]
pub struct Args {
    /// Microphone (its name or id; default: the system's default input).
    #[arg(long, value_name = "NAME")]
    audio_device: Option<String>,
    /// Read raw s16le mono PCM from standard input instead of a microphone.
    #[arg(long, conflicts_with_all = ["audio_device", "input"])]
    stdin: bool,
    /// Read raw s16le mono PCM from this file or named pipe.
    #[arg(long, value_name = "PATH", conflicts_with = "audio_device")]
    input: Option<PathBuf>,
    /// Sample rate of the raw PCM, Hz.
    #[arg(long, default_value_t = 16_000)]
    rate: u32,
    #[command(flatten)]
    target: Target,
    /// Model file, a network or a trajectory-HMM system (default: the bundled live model,
    /// prosody bank without lookahead). An HMM decides each frame --hmm-lag frames late.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Frames a trajectory-HMM model waits before deciding a frame (latency against agreement
    /// with whole-utterance recognition: BENCHMARKS.md); default 50 (0.5 s).
    #[arg(long, value_name = "FRAMES")]
    hmm_lag: Option<usize>,
    /// Stop after this many seconds (default: at the end of the input, or Ctrl-C).
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Write each frame's (smoothed) prediction here: `frame,pitch_deg,yaw_deg,roll_deg`.
    #[arg(long, value_name = "CSV")]
    targets_out: Option<PathBuf>,
}

/// Runs the command.
pub fn run(args: &Args) -> Result<()> {
    let (robot, dest) = args.target.resolve()?;
    let model = nod::model::load_or(args.model.as_deref(), nod::model::Bundled::Live)?;
    let hmm_lag = match (&model, args.hmm_lag) {
        (Predictor::Network(_), Some(_)) => bail!(
            "--hmm-lag: the model is a network, which decides every frame as it arrives (the lag \
             is for trajectory-HMM models)"
        ),
        (_, Some(lag)) if lag > MAX_LAG_FRAMES => {
            bail!("--hmm-lag must be 0..={MAX_LAG_FRAMES} frames, not {lag}")
        }
        (_, lag) => lag.unwrap_or(DEFAULT_LAG_FRAMES),
    };
    if !(8_000..=192_000).contains(&args.rate) {
        bail!("--rate must be 8000..=192000 Hz, not {}", args.rate);
    }
    // Before the head or the microphone is opened: a model that cannot run live moves nothing.
    nod::live::check_model(&model)?;
    let mut head = open_head(&robot, &dest, false)?;
    let source = if args.stdin {
        from_reader(std::io::stdin(), args.rate)
    } else if let Some(p) = &args.input {
        let f = std::fs::File::open(p).with_context(|| format!("opening {}", p.display()))?;
        from_reader(f, args.rate)
    } else {
        microphone(args.audio_device.as_deref())?
    };
    let mut live = LiveTargets::with_lag(source, &model, args.targets_out.is_some(), hmm_lag)?;
    let empty = Trajectory::default();
    let plan = Plan::for_robot(&robot, &empty);
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))
        .context("installing the Ctrl-C handler")?;
    if let Some(d) = args.duration {
        let flag = Arc::clone(&stop);
        std::thread::spawn(move || {
            std::thread::sleep(std::time::Duration::from_secs_f64(d.max(0.0)));
            flag.store(true, Ordering::Relaxed);
        });
    }
    eprintln!(
        "nod listen: {} → {} ({} frames of feature lookahead{}); Ctrl-C to stop",
        if args.stdin {
            "standard input".to_string()
        } else if let Some(p) = &args.input {
            p.display().to_string()
        } else {
            "the microphone".to_string()
        },
        match &head {
            Head::Direct(c) if c.sim.is_some() => "the simulated head",
            h => h.path(),
        },
        model.features().lookahead_frames(),
        match live.lag_frames() {
            0 => String::new(),
            lag => format!(", then {lag} frames of {} decoder lag", model.kind()),
        }
    );
    let result = head.run_with(&plan, &mut live, &mut WallClock::start(), &stop);
    let mut hops = live.stats.hop_s.clone();
    hops.sort_by(f64::total_cmp);
    let median_us = hops.get(hops.len() / 2).map_or(0.0, |h| h * 1e6);
    let (input_errors, input_lost) = live.input_errors();
    eprintln!(
        "nod listen: {} frames, {} samples dropped, {input_errors} input errors, processing median {median_us:.1} µs per hop",
        live.stats.frames,
        live.dropped()
    );
    if let Some(p) = &args.targets_out {
        let mut out = super::output::Output::create(Some(p))?;
        let w = out.writer();
        writeln!(w, "frame,pitch_deg,yaw_deg,roll_deg")?;
        for (i, a) in &live.stats.predictions {
            writeln!(w, "{i},{:.4},{:.4},{:.4}", a[0], a[1], a[2])?;
        }
        out.commit()?;
    }
    match result {
        Ok(_) if input_lost => bail!(
            "the audio input went away after {} frames ({input_errors} errors); the head eased to neutral",
            live.stats.frames
        ),
        Ok(s) => {
            eprintln!(
                "nod listen: {:.2} s, {} setpoints, {} bus errors retried, longest bus silence {:.1} ms{}",
                s.duration_s,
                s.setpoints,
                s.retries,
                s.max_silence_s * 1e3,
                if s.interrupted { " (stopped)" } else { "" }
            );
            Ok(())
        }
        Err(e) => bail!("{} (the other joints eased to neutral)", e.error),
    }
}
