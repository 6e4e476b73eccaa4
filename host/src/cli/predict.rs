//! `nod predict IN.wav [--model M] [-o TRAJ.csv]`: head angles at 100 Hz.

use super::output::Output;
use anyhow::Result;
use nod::audio::SpeechFile;
use nod::features::{extract, frame_time_s};
use nod::model::Model;
use std::path::{Path, PathBuf};

/// The default model, trained on ../shared/corpus (README says how), built into the binary.
const DEFAULT_MODEL: &str = include_str!("../../../assets/model/nod-default.json");

/// Arguments of `nod predict`.
#[derive(clap::Args)]
pub struct Args {
    /// Input WAV file.
    input: PathBuf,
    /// Model file (default: the bundled model).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Output CSV (standard output if omitted).
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// The network's frame-wise output, without the model stage's output smoothing.
    #[arg(long)]
    unsmoothed: bool,
}

/// The bundled live model (prosody bank without lookahead, linear readout; README).
const LIVE_MODEL: &str = include_str!("../../../assets/model/nod-live.json");

/// The model at `path`, or the bundled live one (for `nod listen`).
pub fn load_live_model(path: Option<&Path>) -> Result<Model> {
    load_or_bundled(path, LIVE_MODEL, "(bundled live model)")
}

/// The model at `path`, or the bundled default one.
pub fn load_model(path: Option<&Path>) -> Result<Model> {
    load_or_bundled(path, DEFAULT_MODEL, "(bundled default model)")
}

fn load_or_bundled(path: Option<&Path>, bundled: &str, name: &str) -> Result<Model> {
    Ok(match path {
        Some(p) => Model::load(p)?,
        None => Model::from_json(bundled, Path::new(name))?,
    })
}

/// Runs the command.
pub fn run(args: &Args) -> Result<()> {
    let model = load_model(args.model.as_deref())?;
    let audio = SpeechFile::read_all(&args.input)?;
    let frames = extract(&audio, &model.features)?;
    let features: Vec<_> = frames.iter().map(|f| f.features).collect();
    let angles = if args.unsmoothed {
        model.predict(&features)
    } else {
        model.predict_smoothed(&features)
    };
    let mut out = Output::create(args.output.as_deref())?;
    let w = out.writer();
    writeln!(w, "time_s,pitch_deg,yaw_deg,roll_deg")?;
    for (f, a) in frames.iter().zip(&angles) {
        writeln!(
            w,
            "{:.4},{:.4},{:.4},{:.4}",
            frame_time_s(f.index),
            a[0],
            a[1],
            a[2]
        )?;
    }
    out.commit()
}
