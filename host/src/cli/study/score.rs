//! `nod study score STUDY/ [ANSWERS.json…] [--json OUT] [--plot OUT.png]`: unblinds the
//! answers (every file checked against the key; by default STUDY/answers/*.json), drops raters
//! who fail the attention checks, and prints per method the MOS with a 95 % interval and the
//! pairwise tests.

use anyhow::{Result, bail};
use nod::study::answers::Answers;
use nod::study::score::{SCALES, Scores, score};
use nod::study::{Key, StudyError};
use std::path::{Path, PathBuf};

/// Arguments of `nod study score`.
#[derive(clap::Args)]
pub struct Args {
    /// The study folder.
    study: PathBuf,
    /// Answers files (default: every .json in STUDY/answers/).
    answers: Vec<PathBuf>,
    /// Write the scores as JSON.
    #[arg(long, value_name = "OUT.json")]
    json: Option<PathBuf>,
    /// Draw the MOS per method with its interval, both scales (PNG).
    #[arg(long, value_name = "OUT.png")]
    plot: Option<PathBuf>,
    /// Seed of the bootstrap.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

fn collected(dir: &Path) -> Result<Vec<PathBuf>> {
    let folder = dir.join("answers");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&folder)
        .map_err(|error| StudyError::Io {
            path: folder.clone(),
            error,
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    files.sort();
    Ok(files)
}

/// Runs the command.
pub fn run(args: &Args) -> Result<()> {
    let key = Key::load(&args.study)?;
    let files = if args.answers.is_empty() {
        collected(&args.study)?
    } else {
        args.answers.clone()
    };
    if files.is_empty() {
        bail!(
            "no answers: name the files, or collect them in {}",
            args.study.join("answers").display()
        );
    }
    let answers = files
        .iter()
        .map(|f| Answers::read(f, &key))
        .collect::<Result<Vec<_>, _>>()?;
    let s = score(&key, &answers, args.seed)?;
    print!("{}", table(&s));
    if let Some(p) = &args.json {
        nod::files::AtomicFile::write_whole(p, serde_json::to_string_pretty(&s)?.as_bytes())?;
    }
    if let Some(p) = &args.plot {
        let names: Vec<String> = s.methods.iter().map(|m| m.method.clone()).collect();
        let series: Vec<(&str, Vec<f64>, plotters::style::RGBColor)> = (SCALES.iter())
            .zip([
                plotters::style::RGBColor(70, 110, 180),
                plotters::style::RGBColor(230, 140, 40),
            ])
            .enumerate()
            .map(|(k, (name, c))| (*name, s.methods.iter().map(|m| m.mos[k]).collect(), c))
            .collect();
        let intervals: Vec<Vec<(f64, f64)>> = (0..SCALES.len())
            .map(|k| s.methods.iter().map(|m| m.ci[k]).collect())
            .collect();
        nod::plot::bars_with_intervals(
            p,
            &format!("MOS per method, 95 % intervals ({} raters)", s.raters.len()),
            &names,
            &series,
            &intervals,
        )?;
    }
    Ok(())
}

/// The scores as text.
fn table(s: &Scores) -> String {
    let mut out = format!(
        "study {}: {} raters scored{}\n",
        s.study,
        s.raters.len(),
        if s.dropped.is_empty() {
            String::new()
        } else {
            format!(", {} dropped", s.dropped.len())
        }
    );
    for d in &s.dropped {
        out += &format!("  rater {} dropped: {}\n", d.rater, d.reason);
    }
    out += &format!(
        "{:<20} {:>7}  {:>6} {:>15}  {:>6} {:>15}\n",
        "method", "ratings", "natural", "95 %", "sync", "95 %"
    );
    for m in &s.methods {
        out += &format!(
            "{:<20} {:>7}  {:>6.2} [{:>5.2}, {:>5.2}]  {:>6.2} [{:>5.2}, {:>5.2}]\n",
            m.method, m.ratings, m.mos[0], m.ci[0].0, m.ci[0].1, m.mos[1], m.ci[1].0, m.ci[1].1
        );
    }
    out +=
        "pairwise (Wilcoxon signed-rank, paired by rater and clip; p Holm-corrected per scale):\n";
    for p in &s.pairs {
        out += &format!(
            "  {:<7} {} vs {}: n {}, W {:.1}, p {:.4}, p_holm {:.4}\n",
            p.scale, p.a, p.b, p.n, p.statistic, p.p, p.p_holm
        );
    }
    out
}
