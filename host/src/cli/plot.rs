//! `nod eval --plot DIR`: per test clip, predicted against real pitch/yaw/roll (like the paper's
//! Fig. 4), and charts of the table per method: CCA beside its control, the speech-locked
//! gains, and the distances of how it moves to how the real head moves.

use anyhow::{Context, Result};
use nod::eval::Report;
use nod::features::frame_time_s;
use nod::plot::{Panel, Series, bars, panels};
use plotters::style::RGBColor;
use std::path::Path;

const REAL: RGBColor = RGBColor(0, 0, 0);
const COLORS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
];

/// Draws the plots of a report into `dir`.
pub fn draw(r: &Report, dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let shown: Vec<_> = r
        .methods
        .iter()
        .filter(|m| ["bp", "bp-paper", "linear", "wobbler"].contains(&m.name.as_str()))
        .collect();
    for (c, (clip, truth, _)) in r.truth.iter().enumerate() {
        let time: Vec<f64> = (0..truth.len() as u64).map(frame_time_s).collect();
        let axis = |x: &[[f32; 3]], k: usize| -> Vec<f32> { x.iter().map(|a| a[k]).collect() };
        let real: Vec<Vec<f32>> = (0..3).map(|k| axis(truth, k)).collect();
        let predicted: Vec<Vec<Vec<f32>>> = shown
            .iter()
            .map(|m| (0..3).map(|k| axis(&m.trajectories[c], k)).collect())
            .collect();
        let figure: Vec<Panel> = ["pitch (°)", "yaw (°)", "roll (°)"]
            .iter()
            .enumerate()
            .map(|(k, label)| Panel {
                label,
                series: std::iter::once(Series {
                    label: "real",
                    values: &real[k],
                    color: REAL,
                })
                .chain(
                    shown
                        .iter()
                        .zip(&predicted)
                        .zip(COLORS)
                        .map(|((m, p), color)| Series {
                            label: &m.name,
                            values: &p[k],
                            color,
                        }),
                )
                .collect(),
                limits: vec![],
                spans: vec![],
            })
            .collect();
        panels(
            &dir.join(format!("{clip}.png")),
            &format!("{clip}: predicted and real head rotation"),
            &time,
            &figure,
        )?;
    }
    let names: Vec<String> = r.methods.iter().map(|m| m.name.clone()).collect();
    let get = |f: &dyn Fn(&nod::eval::metrics::Scores) -> Option<f64>| -> Vec<f64> {
        r.methods
            .iter()
            .map(|m| f(&m.mean).unwrap_or(f64::NAN))
            .collect()
    };
    bars(
        &dir.join("table.png"),
        &format!("{} — CCA and its control", r.protocol),
        &names,
        &[
            ("CCA", get(&|s| s.cca), COLORS[0]),
            ("CCA, played backwards", get(&|s| s.cca_control), COLORS[1]),
        ],
    )?;
    bars(
        &dir.join("gains.png"),
        &format!("{} — speech-locked gains over the controls", r.protocol),
        &names,
        &[
            ("sync gain (CCA)", get(&|s| s.sync_gain), COLORS[0]),
            ("beat gain", get(&|s| s.beat_gain), COLORS[1]),
            ("pitch r", get(&|s| s.r[0]), COLORS[2]),
        ],
    )?;
    bars(
        &dir.join("distribution.png"),
        &format!(
            "{} — how it moves: distances to the real motion",
            r.protocol
        ),
        &names,
        &[
            ("Hellinger, speed", get(&|s| s.hellinger_speed), COLORS[0]),
            (
                "Hellinger, acceleration",
                get(&|s| s.hellinger_accel),
                COLORS[1],
            ),
            (
                "Fréchet / 100",
                r.methods
                    .iter()
                    .map(|m| m.frechet.map_or(f64::NAN, |v| v / 100.0))
                    .collect(),
                COLORS[3],
            ),
        ],
    )?;
    Ok(())
}
