//! `nod predict IN.wav [--model M] [-o TRAJ.csv]`: head angles at 100 Hz.

use super::output::Output;
use anyhow::{Result, bail};
use nod::audio::SpeechFile;
use nod::features::{extract, frame_time_s};
use nod::model::{Bundled, Predictor, load_or};
use std::path::PathBuf;

/// Arguments of `nod predict`.
#[derive(clap::Args)]
pub struct Args {
    /// Input WAV file.
    input: PathBuf,
    /// Model file, a network or a trajectory-HMM system (default: the bundled model).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Output CSV (standard output if omitted).
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// The network's frame-wise output, without the model stage's output smoothing.
    #[arg(long)]
    unsmoothed: bool,
}

/// Runs the command.
pub fn run(args: &Args) -> Result<()> {
    let model = load_or(args.model.as_deref(), Bundled::Default)?;
    let audio = SpeechFile::read_all(&args.input)?;
    let frames = extract(&audio, model.features())?;
    let features: Vec<_> = frames.iter().map(|f| f.features).collect();
    let angles = match (&model, args.unsmoothed) {
        (Predictor::Network(m), true) => m.predict(&features),
        (Predictor::Hmm(_), true) => bail!(
            "--unsmoothed: a trajectory-HMM model has no output smoothing to leave out (its \
             MLPG trajectory is smooth by construction)"
        ),
        (m, false) => m.predict_smoothed(&features),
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
