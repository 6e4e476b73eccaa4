//! `nod labels --corpus DIR --scheme hand4|hand6|kmeans8 [-o labels.csv] [--plot DIR]`: the
//! corpus's head motion cut into units and classed, for a person to inspect and correct.

use super::output::Output;
use anyhow::{Context, Result};
use nod::corpus::{self, LoadOptions};
use nod::features::frame_time_s;
use nod::labels::{Labelling, Scheme, histogram, label, write_csv};
use nod::plot::{Panel, Series, panels};
use plotters::style::RGBColor;
use std::path::{Path, PathBuf};

/// The schemes, as the command line names them.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum SchemeArg {
    /// V, ∞, /, P (after Graf et al.): move and return, overshoot, no return, no motion.
    Hand4,
    /// ZZ, UZ, ZU, DZ, UU, PA: still, nod, turn or tilt, head back, nod and shake, other.
    Hand6,
    /// Eight k-means clusters of head poses (k1 … k8, by pitch).
    Kmeans8,
}

impl From<SchemeArg> for Scheme {
    fn from(s: SchemeArg) -> Self {
        match s {
            SchemeArg::Hand4 => Scheme::Hand4,
            SchemeArg::Hand6 => Scheme::Hand6,
            SchemeArg::Kmeans8 => Scheme::Kmeans8,
        }
    }
}

/// Arguments of `nod labels`.
#[derive(clap::Args)]
pub struct Args {
    /// Corpus directory (NAME.wav + NAME.csv, optional MANIFEST.tsv).
    #[arg(long)]
    corpus: PathBuf,
    /// Labelling scheme.
    #[arg(long, value_enum)]
    scheme: SchemeArg,
    /// Where to write the units (`clip,start_s,end_s,class`; standard output if omitted).
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Draw each clip's angles with its units shaded by class into this directory.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Seed of the k-means++ initialisation.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

const CLASS_COLORS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

/// Runs the command.
pub fn run(args: &Args) -> Result<()> {
    let corpus = corpus::load(&args.corpus, &LoadOptions::default())?;
    let labelling = label(&corpus, args.scheme.into(), args.seed)?;
    let mut out = Output::create(args.output.as_deref())?;
    write_csv(&labelling, out.writer()).context("writing the units")?;
    out.commit()?;
    let total = labelling.units.len().max(1);
    eprintln!(
        "nod: {} units in {} clips, scheme {}",
        labelling.units.len(),
        corpus.clips.len(),
        labelling.scheme.name()
    );
    eprintln!("class   units  share   seconds");
    for (class, n, seconds) in histogram(&labelling) {
        eprintln!(
            "{class:<6} {n:>6} {:>5.1} % {seconds:>9.1}",
            100.0 * n as f64 / total as f64
        );
    }
    for (class, c) in labelling.classes.iter().zip(&labelling.centroids) {
        eprintln!(
            "{class}: pitch {:.1}°, yaw {:.1}°, roll {:.1}° (from the clip's mean pose)",
            c[0], c[1], c[2]
        );
    }
    if let Some(dir) = &args.plot {
        draw(&corpus, &labelling, dir)?;
    }
    Ok(())
}

fn draw(corpus: &corpus::Corpus, l: &Labelling, dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let color = |class: &str| {
        let i = l.classes.iter().position(|c| c == class).unwrap_or(0);
        CLASS_COLORS[i % CLASS_COLORS.len()]
    };
    let key: Vec<String> = l
        .classes
        .iter()
        .enumerate()
        .map(|(i, c)| {
            format!(
                "{c} = {}",
                [
                    "blue", "orange", "green", "red", "purple", "brown", "pink", "grey"
                ][i % 8]
            )
        })
        .collect();
    for clip in &corpus.clips {
        let time: Vec<f64> = (0..clip.angles.len() as u64).map(frame_time_s).collect();
        let spans: Vec<(f64, f64, RGBColor)> = l
            .units
            .iter()
            .filter(|u| u.clip == clip.name)
            .map(|u| (u.start_s, u.end_s, color(&u.class)))
            .collect();
        let axis: Vec<Vec<f32>> = (0..3)
            .map(|k| clip.angles.iter().map(|a| a[k]).collect())
            .collect();
        let names = ["pitch (°)", "yaw (°)", "roll (°)"];
        let figure: Vec<Panel<'_>> = (0..3)
            .map(|k| Panel {
                label: names[k],
                series: vec![Series {
                    label: "real",
                    values: &axis[k],
                    color: RGBColor(0, 0, 0),
                }],
                limits: vec![],
                spans: spans.clone(),
            })
            .collect();
        panels(
            &dir.join(format!("{}.png", clip.name)),
            &format!(
                "{}: {} units ({})",
                clip.name,
                l.scheme.name(),
                key.join(", ")
            ),
            &time,
            &figure,
        )?;
    }
    Ok(())
}
