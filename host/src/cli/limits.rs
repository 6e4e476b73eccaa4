//! `nod limits IN.wav|TRAJ.csv [--robot robot.toml] [-o SHAPED.csv] [--plot OUT.png]`: the tool
//! for tuning servo limits — how shaping and the limits change a trajectory.

use super::output::Output;
use super::table::{ANGLE_COLUMNS, Cell, Table};
use anyhow::Result;
use nod::motion::{report, shape};
use nod::pipeline;
use nod::plot::{Panel, Series, panels};
use nod::robot::Robot;
use nod_core::Axis;
use plotters::style::RGBColor;
use std::path::PathBuf;

/// Arguments of `nod limits`.
#[derive(clap::Args)]
pub struct Args {
    /// Speech (WAV, predicted with the bundled or --model network) or a trajectory CSV
    /// (`time_s,pitch_deg,yaw_deg,roll_deg`, as `nod predict` writes).
    input: PathBuf,
    /// Robot configuration (default: ./robot.toml when there is one, else the built-in
    /// default; a named file must exist).
    #[arg(long, value_name = "robot.toml")]
    robot: Option<PathBuf>,
    /// Model for WAV input (default: the bundled model).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Write the shaped setpoints here (`time_s,pitch_deg,yaw_deg,roll_deg`, control rate):
    /// CSV, or NumPy by the extension (.npy, .npz).
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Draw raw against shaped angles per axis, with the limits, into this PNG.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Write the report as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
}

/// Runs the command.
pub fn run(args: &Args) -> Result<()> {
    let robot = Robot::find(args.robot.as_deref())?;
    let traj = pipeline::trajectory(&args.input, args.model.as_deref())?;
    let cfg = robot.shaper;
    let shaped = shape(&traj, &cfg, cfg.neutral.map(|d| d.0));
    let rep = report(&traj, &shaped);
    println!(
        "{}: {:.2} s, {} setpoints at {} Hz, {} non-finite inputs held",
        args.input.display(),
        traj.time_s.last().copied().unwrap_or(0.0),
        shaped.setpoints.len(),
        cfg.control_rate_hz,
        shaped.input_faults
    );
    println!("axis   limits(°)        at limit  peak °/s in→out   peak °/s² in→out   delay");
    for (axis, (r, j)) in Axis::ALL.iter().zip(rep.iter().zip(&cfg.joints)) {
        println!(
            "{:<6} {:>6.1}..{:<6.1}  {:>6.1} %  {:>7.1} → {:<6.1}  {:>8.0} → {:<6.0}  {}",
            axis.name(),
            j.min.0,
            j.max.0,
            100.0 * r.at_limit_share,
            r.peak_velocity_in,
            r.peak_velocity_out,
            r.peak_acceleration_in,
            r.peak_acceleration_out,
            r.delay_ms.map_or("—".into(), |d| format!("{d:.1} ms"))
        );
    }
    if let Some(path) = &args.output {
        let mut table = Table::create(Some(path), ANGLE_COLUMNS.map(String::from).to_vec())?;
        for (t, s) in shaped.time_s.iter().zip(&shaped.setpoints) {
            let row = [
                Cell::Time(*t),
                Cell::Fixed4(s[0]),
                Cell::Fixed4(s[1]),
                Cell::Fixed4(s[2]),
            ];
            table.row(&row)?;
        }
        table.commit()?;
    }
    if let Some(path) = &args.json {
        let axes: serde_json::Map<String, serde_json::Value> = Axis::ALL
            .iter()
            .zip(&rep)
            .map(|(a, r)| (a.name().to_string(), serde_json::Value::Object(r.to_json())))
            .collect();
        let mut out = Output::create(Some(path))?;
        writeln!(
            out.writer(),
            "{}",
            serde_json::json!({ "input": args.input.display().to_string(), "setpoints": shaped.setpoints.len(), "input_faults": shaped.input_faults, "axes": axes })
        )?;
        out.commit()?;
    }
    if let Some(path) = &args.plot {
        let raw: Vec<Vec<f32>> = (0..3)
            .map(|k| shaped.time_s.iter().map(|&t| traj.at(t).0[k]).collect())
            .collect();
        let out: Vec<Vec<f32>> = (0..3)
            .map(|k| shaped.setpoints.iter().map(|s| s[k]).collect())
            .collect();
        let figure: Vec<Panel> = Axis::ALL
            .iter()
            .enumerate()
            .map(|(k, a)| Panel {
                label: a.name(),
                series: vec![
                    Series {
                        label: "raw (°)",
                        values: &raw[k],
                        color: RGBColor(160, 160, 160),
                    },
                    Series {
                        label: "shaped (°)",
                        values: &out[k],
                        color: RGBColor(31, 119, 180),
                    },
                ],
                limits: vec![cfg.joints[k].min.0, cfg.joints[k].max.0],
                spans: vec![],
            })
            .collect();
        panels(
            path,
            &format!("{}: raw and shaped, limits in red", args.input.display()),
            &shaped.time_s,
            &figure,
        )?;
    }
    Ok(())
}
