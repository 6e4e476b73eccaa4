//! `nod study make --corpus DIR --methods real,default,… [--clips N] [--seconds S] [--raters R]
//! [--seed S] [--robot robot.toml] -o STUDY/`: renders every clip × method with the simulated
//! head (same camera, framing and length; every method's motion through the same shaper and
//! limits, `real` too) and writes the study. Nothing is left behind if it fails: the study is
//! made in a hidden folder beside STUDY and moved there when complete.

use crate::cli::render::{parse_telemetry, render};
use crate::cli::sim::{Sink, world_for};
use anyhow::{Context, Result, bail};
use nod::bus::control::{Plan, StepClock, run as run_loop};
use nod::bus::servos::Servos;
use nod::corpus::{self, Angles, Clip, LoadOptions};
use nod::eval::metrics::speech_frames;
use nod::features::frame_time_s;
use nod::motion::Trajectory;
use nod::robot::Robot;
use nod::study::methods::{self, Sources};
use nod::study::{KEY_FORMAT, KEY_PATH, Key, Kind, design, page};
use nod::web::Token;
use nod_sim::faults::Faults;
use nod_sim::render::Look;
use nod_sim::server::{self, Server};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use std::fs::Permissions;
use std::io::Write;
use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// Arguments of `nod study make`.
#[derive(clap::Args)]
pub struct Args {
    /// The corpus (NAME.wav + NAME.csv per clip, as `nod eval` reads).
    #[arg(long, value_name = "DIR")]
    corpus: PathBuf,
    /// Methods to compare, comma-separated (real, default, live, paper, wobbler, random,
    /// random-smooth-0.2s, random-smooth-1s, still, hmm-hand4, hmm-hand6, hmm-kmeans8).
    #[arg(long, value_delimiter = ',', required = true)]
    methods: Vec<String>,
    /// How many clips (drawn at random, seeded, among those at least --seconds long).
    #[arg(long, default_value_t = 8)]
    clips: usize,
    /// Seconds of each clip shown (from its start).
    #[arg(long, default_value_t = 8.0)]
    seconds: f64,
    /// How many raters' playlists (each its own order).
    #[arg(long, default_value_t = 10)]
    raters: usize,
    /// Seed of the clip draw, the codes, the playlists and the random baselines.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Robot configuration whose limits and gains shape every method's motion (default:
    /// ./robot.toml when there is one, else the built-in default; a named file must exist).
    #[arg(long, value_name = "robot.toml")]
    robot: Option<PathBuf>,
    /// Picture size.
    #[arg(long, default_value = "640x480", value_parser = crate::cli::render::parse_size)]
    size: (u32, u32),
    /// Fast visual settings (no shadows, no multisampling).
    #[arg(long)]
    fast: bool,
    /// The study folder to create (must not exist yet).
    #[arg(short, long, value_name = "STUDY")]
    output: PathBuf,
}

/// Runs the command.
pub fn run(args: &Args) -> Result<()> {
    methods::check(&args.methods)?;
    if args.clips == 0 || args.raters == 0 {
        bail!("--clips and --raters must be at least 1");
    }
    if !(1.0..=60.0).contains(&args.seconds) {
        bail!("--seconds must be 1..=60, not {}", args.seconds);
    }
    if args.output.exists() {
        bail!(
            "{} exists: a study is made into a new folder (its key must match its videos)",
            args.output.display()
        );
    }
    let robot = Robot::find(args.robot.as_deref())?;
    let corpus = corpus::load(&args.corpus, &LoadOptions::default())?;
    let long_enough: Vec<usize> = (0..corpus.clips.len())
        .filter(|&i| corpus.clips[i].audio.len() as f64 / 16_000.0 >= args.seconds)
        .collect();
    // The rated clips, then the practice video's (a clip no rater rates).
    let shown = args.clips + 1;
    if long_enough.len() < shown {
        bail!(
            "{}: {} of its {} clips last at least {} s, --clips {} and the practice video need {shown}",
            args.corpus.display(),
            long_enough.len(),
            corpus.clips.len(),
            args.seconds,
            args.clips
        );
    }
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let mut pool = long_enough;
    let mut chosen = Vec::new();
    while chosen.len() < shown {
        let k = (rng.next_u64() % pool.len() as u64) as usize;
        chosen.push(pool.swap_remove(k));
    }
    let sources = Sources::new(&corpus, &chosen, &args.methods, args.seed)?;
    let (videos, playlists) = design(args.clips, &args.methods, args.raters, args.seed)?;
    let tokens = (0..args.raters)
        .map(|_| Token::random().map(|t| t.as_str().to_string()))
        .collect::<Result<_, _>>()
        .context("drawing the raters' tokens from the OS")?;
    let key = Key {
        format: KEY_FORMAT.into(),
        study: study_id(args, &corpus.clips, &chosen),
        seed: args.seed,
        clips: chosen
            .iter()
            .map(|&i| corpus.clips[i].name.clone())
            .collect(),
        methods: args.methods.clone(),
        seconds: args.seconds,
        robot: robot.source.clone(),
        videos,
        playlists,
        tokens,
    };

    let parent = match args.output.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let work = tempfile::Builder::new()
        .prefix(".nod-study-")
        .tempdir_in(&parent)
        .with_context(|| format!("creating a folder in {}", parent.display()))?;
    let dir = work.path();
    for sub in ["videos", "private/audio"] {
        std::fs::create_dir_all(dir.join(sub))?;
    }
    // The key and the raters' tokens are the study's secret, whatever the umask.
    std::fs::set_permissions(dir.join("private"), Permissions::from_mode(0o700))?;
    let look = Look {
        width: args.size.0,
        height: args.size.1,
        fast: args.fast,
    };
    let frames = (args.seconds * 100.0).round() as usize;
    let copied = |v: &&nod::study::Video| v.kind == Kind::Repeat;
    let total = key.videos.iter().filter(|v| !copied(v)).count();
    let mut done = 0;
    // Rated videos first, so the repeated video can be copied from its original.
    let order = (key.videos.iter().filter(|v| !copied(v))).chain(key.videos.iter().filter(copied));
    for v in order {
        let clip = &corpus.clips[chosen[v.clip]];
        let method = &key.methods[v.method];
        let out = dir.join("videos").join(format!("{}.mp4", v.code));
        // The same pictures under another code: copied, not rendered again.
        if copied(&v) {
            let original = key
                .videos
                .iter()
                .find(|o| o.kind == Kind::Rated && (o.clip, o.method) == (v.clip, v.method))
                .context("the repeated video")?;
            std::fs::copy(
                dir.join("videos").join(format!("{}.mp4", original.code)),
                &out,
            )?;
            continue;
        }
        let mut angles = sources.motion(method, clip)?;
        angles.truncate(frames);
        if v.kind == Kind::OffSync {
            angles.reverse();
        }
        let wav = dir.join("private/audio").join(format!("{}.wav", clip.name));
        if !wav.exists() {
            write_window(&wav, &clip.audio, args.seconds)?;
        }
        done += 1;
        eprintln!(
            "nod study: video {done} of {total}: {} × {method}{}",
            clip.name,
            if v.kind == Kind::OffSync {
                " (played backwards: the attention check)"
            } else {
                ""
            }
        );
        film(
            &robot,
            &trajectory(clip, angles),
            args.seconds,
            &wav,
            &out,
            look,
        )
        .with_context(|| format!("rendering {} × {method}", clip.name))?;
    }
    std::fs::remove_dir_all(dir.join("private/audio"))?;
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(dir.join(KEY_PATH))?
        .write_all(serde_json::to_string_pretty(&key)?.as_bytes())?;
    std::fs::write(dir.join("index.html"), page::html(&key))?;
    std::fs::create_dir_all(dir.join("answers"))?;
    let kept = work.keep();
    std::fs::rename(&kept, &args.output)
        .with_context(|| format!("moving {} to {}", kept.display(), args.output.display()))?;
    println!(
        "nod study: {} ({} clips × {} methods and a practice clip, {} raters): raters see \
         {}/index.html and {}/videos/ (`nod study serve` prints each rater's link); the key is \
         {}/{KEY_PATH} (private)",
        key.study,
        args.clips,
        key.methods.len(),
        args.raters,
        args.output.display(),
        args.output.display(),
        args.output.display()
    );
    Ok(())
}

/// An id no other study shares: the settings, the clips and the time it was made.
fn study_id(args: &Args, clips: &[Clip], chosen: &[usize]) -> String {
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    let mut text = format!(
        "{}|{}|{}|{now}",
        args.seed,
        args.methods.join(","),
        args.seconds
    );
    for &i in chosen {
        text += &format!("|{}", clips[i].name);
    }
    let crc = crc::Crc::<u64>::new(&crc::CRC_64_ECMA_182).checksum(text.as_bytes());
    format!("{:012x}", crc >> 16)
}

/// The clip's frames with `angles`, and its speech activity.
fn trajectory(clip: &Clip, angles: Vec<Angles>) -> Trajectory {
    let n = angles.len();
    let mut speech = speech_frames(&clip.log_energy);
    speech.resize(n, false);
    Trajectory {
        time_s: (0..n as u64).map(frame_time_s).collect(),
        angles,
        speech,
    }
}

/// The first `seconds` of 16 kHz `audio` as a 16-bit WAV.
fn write_window(path: &Path, audio: &[f32], seconds: f64) -> Result<()> {
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: 16_000,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut w = hound::WavWriter::create(path, spec)?;
    let n = ((seconds * 16_000.0) as usize).min(audio.len());
    for s in &audio[..n] {
        w.write_sample((s.clamp(-1.0, 1.0) * 32767.0) as i16)?;
    }
    w.finalize()?;
    Ok(())
}

/// `trajectory` through `robot`'s shaper onto the simulated head (lockstep, over its bus as a
/// robot is driven), filmed for `seconds` with the speech in `wav`.
fn film(
    robot: &Robot,
    trajectory: &Trajectory,
    seconds: f64,
    wav: &Path,
    out: &Path,
    look: Look,
) -> Result<()> {
    let plan = Plan::for_robot(robot, trajectory);
    let period_s = 1.0 / f64::from(robot.shaper.control_rate_hz);
    let sink = Sink::default();
    let options = server::Options {
        clock: server::Clock::Lockstep { period_s },
        wire_timing: false,
        faults: Faults::none(),
        telemetry: Some(Box::new(sink.clone())),
        goal_log: None,
        on_start: None,
    };
    let sim = Server::start(world_for(robot)?, options)?;
    let path = sim.path().display().to_string();
    let result = Servos::for_robot(&path, robot).and_then(|mut s| {
        s.check_ready()?;
        run_loop(
            &mut s,
            &plan,
            &mut StepClock::default(),
            &AtomicBool::new(false),
        )
        .map_err(|e| e.error)
    });
    sim.stop()?;
    result?;
    let telemetry = sink.take();
    let mut rows = parse_telemetry(
        &String::from_utf8_lossy(&telemetry),
        "the simulated head's telemetry",
    )?;
    // Every video shows the same stretch: from the sound's start to `seconds`.
    rows.retain(|r| r.0 <= seconds);
    let first = rows.first().map_or([0.0; 3], |r| r.1);
    let last = rows.last().map_or(first, |r| r.1);
    if rows.first().is_none_or(|r| r.0 > 0.0) {
        rows.insert(0, (0.0, first));
    }
    if rows.last().is_some_and(|r| r.0 < seconds) {
        rows.push((seconds, last));
    }
    render(&rows, out, Some(wav), None, 30, look)?;
    Ok(())
}
