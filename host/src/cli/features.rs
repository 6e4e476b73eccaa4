//! `nod features IN.wav [-o OUT.csv] [--raw]`.

use super::feature_set::FeatureSet;
use super::output::Output;
use anyhow::{Context, Result};
use nod::audio::SpeechFile;
use nod::features::{FeatureStream, Frame, FrontEnd, feature_names};
use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `nod features`.
#[derive(clap::Args)]
pub struct Args {
    /// Input WAV file (any rate, any channel count, 8/16/24/32-bit PCM or 32-bit float).
    input: PathBuf,
    /// Output CSV (standard output if omitted).
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Write `time_s,c1..c12,log_energy,f0_hz,voiced` (unsmoothed, F0 0 where unvoiced)
    /// instead of the 42 model features.
    #[arg(long)]
    raw: bool,
    /// Front end: standard, low-latency, prosody (the filter bank, 100 ms lookahead) or
    /// prosody-live (the filter bank for `nod listen`).
    #[arg(long, value_enum, default_value_t = FeatureSet::Standard)]
    features: FeatureSet,
}

/// Runs the command.
pub fn run(args: &Args) -> Result<()> {
    let started = Instant::now();
    let mut file = SpeechFile::open(&args.input)?;
    let mut stream = FeatureStream::new(&args.features.config())?;
    let mut out = Output::create(args.output.as_deref())?;
    let w = out.writer();
    write_header(w, args.raw, args.features)?;
    let mut chunk = Vec::new();
    let (mut frames, mut voiced) = (0u64, 0u64);
    let mut emit = |stream: &mut FeatureStream, w: &mut dyn Write| -> Result<()> {
        while let Some(f) = stream.pop() {
            frames += 1;
            voiced += u64::from(f.voiced);
            write_frame(w, &f, args.raw)?;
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
        emit(&mut stream, w)?;
    }
    stream.finish();
    emit(&mut stream, w)?;
    out.commit()?;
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

fn write_header(w: &mut dyn Write, raw: bool, set: FeatureSet) -> Result<()> {
    if raw {
        write!(w, "time_s")?;
        for i in 1..=12 {
            write!(w, ",c{i}")?;
        }
        writeln!(w, ",log_energy,f0_hz,voiced")?;
    } else {
        write!(w, "time_s")?;
        let names: Vec<String> = match set.config().front_end {
            FrontEnd::Paper => feature_names().to_vec(),
            FrontEnd::Prosody => nod::features::prosody::feature_names().collect(),
        };
        for name in names {
            write!(w, ",{name}")?;
        }
        writeln!(w)?;
    }
    Ok(())
}

fn write_frame(w: &mut dyn Write, f: &Frame, raw: bool) -> Result<()> {
    write!(w, "{:.4}", f.time_s())?;
    if raw {
        for c in f.mfcc {
            write!(w, ",{c}")?;
        }
        writeln!(w, ",{},{},{}", f.log_energy, f.f0_hz, u8::from(f.voiced))?;
    } else {
        for v in f.features {
            write!(w, ",{v}")?;
        }
        writeln!(w)?;
    }
    Ok(())
}
