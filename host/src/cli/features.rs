//! `nod features IN.wav [-o OUT.csv|OUT.npy|OUT.npz] [--raw]`.

use super::feature_set::FeatureSet;
use super::table::{Cell, Table};
use anyhow::{Context, Result};
use nod::audio::SpeechFile;
use nod::features::{Frame, FrontEnd, ParallelStream, feature_names};
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `nod features`.
#[derive(clap::Args)]
pub struct Args {
    /// Input WAV file (any rate, any channel count, 8/16/24/32-bit PCM or 32-bit float).
    input: PathBuf,
    /// Output: CSV, or NumPy by the extension (.npy: frames × columns; .npz: one array per
    /// column, named as the CSV header). Standard output (CSV) if omitted.
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Write `time_s,c1..c12,log_energy,f0_hz,voiced` (unsmoothed, F0 0 where unvoiced)
    /// instead of the 42 model features.
    #[arg(long)]
    raw: bool,
    /// Front end: standard, low-latency, prosody (the filter bank, 100 ms lookahead),
    /// prosody-live (the filter bank for `nod listen`), blend (the bank beside the frame's
    /// spectrum: the default model's) or blend-live (the live model's).
    #[arg(long, value_enum, default_value_t = FeatureSet::Standard)]
    features: FeatureSet,
}

/// Runs the command.
pub fn run(args: &Args) -> Result<()> {
    let started = Instant::now();
    let mut file = SpeechFile::open(&args.input)?;
    let mut stream = ParallelStream::new(&args.features.config())?;
    let mut table = Table::create(args.output.as_deref(), header(args.raw, args.features))?;
    let mut chunk = Vec::new();
    let (mut frames, mut voiced) = (0u64, 0u64);
    let mut cells = Vec::with_capacity(64);
    let mut emit = |stream: &mut ParallelStream, table: &mut Table| -> Result<()> {
        while let Some(f) = stream.pop() {
            frames += 1;
            voiced += u64::from(f.voiced);
            row(&mut cells, &f, args.raw);
            table.row(&cells)?;
        }
        Ok(())
    };
    let mut samples = 0u64;
    while file.next_chunk(&mut chunk)? {
        let at = samples;
        stream
            .push(&chunk)
            .with_context(|| format!("{}: at 16 kHz sample {at}", args.input.display()))?;
        samples += chunk.len() as u64;
        emit(&mut stream, &mut table)?;
    }
    stream.finish()?;
    emit(&mut stream, &mut table)?;
    table.commit()?;
    eprintln!(
        "nod: {}: {:.2} s of audio, {frames} frames, {:.0} % voiced, {:.3} s",
        args.input.display(),
        samples as f64 / 16_000.0,
        if frames > 0 {
            100.0 * voiced as f64 / frames as f64
        } else {
            0.0
        },
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The columns: time, then the 12 MFCC, energy, F0 and voicing (`raw`) or the front end's
/// features.
fn header(raw: bool, set: FeatureSet) -> Vec<String> {
    let mut names = vec!["time_s".to_string()];
    if raw {
        names.extend((1..=12).map(|i| format!("c{i}")));
        names.extend(["log_energy", "f0_hz", "voiced"].map(String::from));
    } else {
        match set.config().front_end {
            FrontEnd::Paper => names.extend(feature_names()),
            FrontEnd::Prosody => names.extend(nod::features::prosody::feature_names()),
            FrontEnd::Blend => names.extend(nod::features::prosody::blend_feature_names()),
        }
    }
    names
}

/// A frame's cells, in [`header`]'s order.
fn row(cells: &mut Vec<Cell>, f: &Frame, raw: bool) {
    cells.clear();
    cells.push(Cell::Time(f.time_s()));
    if raw {
        cells.extend(f.mfcc.iter().map(|&c| Cell::F32(c)));
        cells.extend([
            Cell::F32(f.log_energy),
            Cell::F32(f.f0_hz),
            Cell::Int(i64::from(f.voiced)),
        ]);
    } else {
        cells.extend(f.features.iter().map(|&v| Cell::F32(v)));
    }
}
