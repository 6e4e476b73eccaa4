//! `nod render TELEMETRY.csv -o OUT.mp4 [--audio IN.wav] [--frames DIR] [--fps N]
//! [--size WxH] [--fast]`: a video of the simulated head replaying its telemetry (the
//! simulated joint angles `nod sim --telemetry` writes), with the speech muxed in.

use anyhow::{Context, Result, bail};
use nod::motion::file::MAX_DURATION_S;
use nod_sim::render::{Camera, Look, Video};
use nod_sim::world::TELEMETRY_HEADER;
use std::path::{Path, PathBuf};

/// Arguments of `nod render`.
#[derive(clap::Args)]
pub struct Args {
    /// Telemetry CSV written by `nod sim --telemetry`.
    telemetry: PathBuf,
    /// The MP4 to write.
    #[arg(short, long)]
    output: PathBuf,
    /// Speech to mux in (the WAV the head moved to).
    #[arg(long)]
    audio: Option<PathBuf>,
    /// Also write every frame as PNG into this folder.
    #[arg(long)]
    frames: Option<PathBuf>,
    /// Frames per second.
    #[arg(long, default_value_t = 30)]
    fps: u32,
    /// Picture size.
    #[arg(long, default_value = "640x480", value_parser = parse_size)]
    size: (u32, u32),
    /// Fast visual settings (no shadows, no multisampling).
    #[arg(long)]
    fast: bool,
}

/// A picture size, `WIDTHxHEIGHT`.
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once('x')
        .ok_or("expected WIDTHxHEIGHT, e.g. 640x480")?;
    let n = |v: &str| {
        v.parse::<u32>()
            .map_err(|_| format!("`{v}` is not a pixel count"))
    };
    Ok((n(w)?, n(h)?))
}

/// Simulated angles over time from a telemetry CSV.
pub fn read_telemetry(path: &Path) -> Result<Vec<(f64, [f64; 3])>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    parse_telemetry(&text, &path.display().to_string())
}

/// Simulated angles over time from telemetry CSV text (`name` says where it came from):
/// finite numbers, times that never go back and span at most [`MAX_DURATION_S`].
pub fn parse_telemetry(text: &str, name: &str) -> Result<Vec<(f64, [f64; 3])>> {
    let header: Vec<&str> = TELEMETRY_HEADER.split(',').collect();
    let mut rows: Vec<(f64, [f64; 3])> = Vec::new();
    nod::csvfile::for_each_row(text.as_bytes(), &header, |_, r| {
        let mut v = [0.0f64; 7];
        for (i, slot) in v.iter_mut().enumerate() {
            // A goal column is empty until that servo's goal is commanded.
            if (1..=3).contains(&i) && r.get(i) == Some("") {
                continue;
            }
            *slot = nod::csvfile::number(r, i, header[i])?;
            if !slot.is_finite() {
                return Err(format!("{} is {slot}", header[i]));
            }
        }
        if rows.last().is_some_and(|last| v[0] < last.0) {
            return Err(format!("time {} goes back", v[0]));
        }
        if rows.first().is_some_and(|first| v[0] - first.0 > MAX_DURATION_S) {
            return Err(format!(
                "time {} s is more than {MAX_DURATION_S} s after the first row: nod renders at most that much",
                v[0]
            ));
        }
        rows.push((v[0], [v[4], v[5], v[6]]));
        Ok(())
    })
    .with_context(|| format!("{name}: not usable nod telemetry"))?;
    Ok(rows)
}

/// The angles at time `t`, linearly between samples.
fn at(rows: &[(f64, [f64; 3])], t: f64) -> [f64; 3] {
    let i = rows.partition_point(|r| r.0 <= t);
    match (i.checked_sub(1).and_then(|j| rows.get(j)), rows.get(i)) {
        (Some(a), Some(b)) if b.0 > a.0 => {
            let f = (t - a.0) / (b.0 - a.0);
            std::array::from_fn(|k| a.1[k] + f * (b.1[k] - a.1[k]))
        }
        (Some(a), _) => a.1,
        (None, Some(b)) => b.1,
        (None, None) => [0.0; 3],
    }
}

/// Renders `rows` into `output` (and PNG frames), as `nod render` and `nod speak --render` do.
pub fn render(
    rows: &[(f64, [f64; 3])],
    output: &Path,
    audio: Option<&Path>,
    frames: Option<&Path>,
    fps: u32,
    look: Look,
) -> Result<usize> {
    if fps == 0 || fps > 240 {
        bail!("--fps must be 1..=240, not {fps}");
    }
    if let Some(d) = frames {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    let mut camera = Camera::new(look)?;
    let mut video = Video::start(output, look, fps, audio)?;
    let (t0, t1) = (rows[0].0, rows[rows.len() - 1].0);
    let n = ((t1 - t0) * f64::from(fps)).floor() as usize + 1;
    for k in 0..n {
        let t = t0 + k as f64 / f64::from(fps);
        video.push(camera.frame(at(rows, t))?)?;
        if let Some(d) = frames {
            camera.save_png(&d.join(format!("frame_{k:05}.png")))?;
        }
    }
    video.finish()?;
    Ok(n)
}

/// Runs the command.
pub fn run(args: &Args) -> Result<()> {
    let rows = read_telemetry(&args.telemetry)?;
    let look = Look {
        width: args.size.0,
        height: args.size.1,
        fast: args.fast,
    };
    let n = render(
        &rows,
        &args.output,
        args.audio.as_deref(),
        args.frames.as_deref(),
        args.fps,
        look,
    )?;
    eprintln!(
        "nod: wrote {} ({n} frames at {} fps)",
        args.output.display(),
        args.fps
    );
    Ok(())
}
