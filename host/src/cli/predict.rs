//! `nod predict IN.wav [--model M] [-o TRAJ.csv|TRAJ.npy|TRAJ.npz]`: head angles at 100 Hz.

use super::table::{ANGLE_COLUMNS, Cell, Table};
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
    /// Output: CSV, or NumPy by the extension (.npy, .npz). Standard output (CSV) if omitted.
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
    let mut table = Table::create(
        args.output.as_deref(),
        ANGLE_COLUMNS.map(String::from).to_vec(),
    )?;
    for (f, a) in frames.iter().zip(&angles) {
        let t = Cell::Time(frame_time_s(f.index));
        table.row(&[
            t,
            Cell::Fixed4(a[0]),
            Cell::Fixed4(a[1]),
            Cell::Fixed4(a[2]),
        ])?;
    }
    table.commit()
}
