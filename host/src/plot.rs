//! PNG figures (plotters, bitmap backend): stacked per-axis time series and grouped bars.
//! Text uses DejaVu Sans from the system (Debian `fonts-dejavu-core`, installed by the set-up).

use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

const FONT_PATHS: [&str; 2] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
];

/// Why a figure could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// No usable font.
    #[error("no font for plots: install fonts-dejavu-core (looked for {})", FONT_PATHS.join(", "))]
    NoFont,
    /// Drawing or writing failed.
    #[error("{path}: {detail}")]
    Draw {
        /// The figure.
        path: PathBuf,
        /// plotters' message.
        detail: String,
    },
}

fn font() -> Result<(), PlotError> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = DONE.get_or_init(|| {
        FONT_PATHS.iter().any(|p| {
            std::fs::read(p).ok().is_some_and(|bytes| {
                // plotters keeps fonts for the process's life; so does this one copy.
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok()
            })
        })
    });
    if *ok { Ok(()) } else { Err(PlotError::NoFont) }
}

/// One line of a panel.
pub struct Series<'a> {
    /// Legend label.
    pub label: &'a str,
    /// Values, one per time.
    pub values: &'a [f32],
    /// Colour.
    pub color: RGBColor,
}

/// One panel: a y label, its series and optional horizontal limit lines.
pub struct Panel<'a> {
    /// Y-axis label.
    pub label: &'a str,
    /// Lines.
    pub series: Vec<Series<'a>>,
    /// Horizontal lines (e.g. angle limits).
    pub limits: Vec<f32>,
    /// Shaded time spans behind the lines: start and end (seconds) and colour.
    pub spans: Vec<(f64, f64, RGBColor)>,
}

fn draw_err(path: &Path) -> impl Fn(String) -> PlotError + '_ {
    move |detail| PlotError::Draw {
        path: path.to_path_buf(),
        detail,
    }
}

/// Stacked panels sharing the time axis.
pub fn panels(
    path: &Path,
    title: &str,
    time_s: &[f64],
    panels: &[Panel<'_>],
) -> Result<(), PlotError> {
    font()?;
    let err = draw_err(path);
    let root = BitMapBackend::new(path, (1200, 300 * panels.len() as u32 + 40)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let root = root
        .titled(title, ("sans-serif", 22))
        .map_err(|e| err(e.to_string()))?;
    let areas = root.split_evenly((panels.len(), 1));
    let (t0, t1) = (
        time_s.first().copied().unwrap_or(0.0),
        time_s.last().copied().unwrap_or(1.0).max(1e-3),
    );
    for (area, panel) in areas.iter().zip(panels) {
        let values = panel
            .series
            .iter()
            .flat_map(|s| s.values.iter().copied())
            .chain(panel.limits.iter().copied());
        let (lo, hi) = values
            .filter(|v| v.is_finite())
            .fold((f32::MAX, f32::MIN), |(a, b), v| (a.min(v), b.max(v)));
        let (lo, hi) = if lo < hi {
            (lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
        } else {
            (-1.0, 1.0)
        };
        let mut chart = ChartBuilder::on(area)
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(t0..t1, lo..hi)
            .map_err(|e| err(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .y_desc(panel.label)
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|e| err(e.to_string()))?;
        for &(a, b, color) in &panel.spans {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(a, lo), (b, hi)],
                    color.mix(0.25).filled(),
                )))
                .map_err(|e| err(e.to_string()))?;
        }
        for limit in &panel.limits {
            chart
                .draw_series(LineSeries::new(
                    [(t0, *limit), (t1, *limit)],
                    RED.stroke_width(1),
                ))
                .map_err(|e| err(e.to_string()))?;
        }
        for s in &panel.series {
            let color = s.color;
            chart
                .draw_series(LineSeries::new(
                    time_s.iter().zip(s.values).map(|(t, v)| (*t, *v)),
                    color.stroke_width(2),
                ))
                .map_err(|e| err(e.to_string()))?
                .label(s.label)
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(|e| err(e.to_string()))?;
    }
    root.present().map_err(|e| err(e.to_string()))
}

/// Grouped bars: one group per category, one bar per series.
pub fn bars(
    path: &Path,
    title: &str,
    categories: &[String],
    series: &[(&str, Vec<f64>, RGBColor)],
) -> Result<(), PlotError> {
    bars_with_intervals(path, title, categories, series, &[])
}

/// Grouped bars with an interval drawn over each (`intervals[series][category]`; an empty
/// slice draws none).
pub fn bars_with_intervals(
    path: &Path,
    title: &str,
    categories: &[String],
    series: &[(&str, Vec<f64>, RGBColor)],
    intervals: &[Vec<(f64, f64)>],
) -> Result<(), PlotError> {
    font()?;
    let err = draw_err(path);
    let root = BitMapBackend::new(path, (1200, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let tops = intervals.iter().flat_map(|i| i.iter().map(|r| r.1));
    let all = (series.iter().flat_map(|s| s.1.iter().copied()))
        .chain(tops)
        .filter(|v| v.is_finite());
    let (lo, hi) = all.fold((0.0f64, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
    let n = categories.len().max(1);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..n as f64, lo.min(0.0)..(hi * 1.1).max(0.1))
        .map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    // Category names under each group (tick labels would fall between groups).
    let base = lo.min(0.0);
    chart
        .draw_series(categories.iter().enumerate().map(|(i, c)| {
            Text::new(
                c.clone(),
                (i as f64 + 0.1, base),
                ("sans-serif", 13).into_font(),
            )
        }))
        .map_err(|e| err(e.to_string()))?;
    let width = 0.8 / series.len().max(1) as f64;
    for (k, (label, values, color)) in series.iter().enumerate() {
        let color = *color;
        chart
            .draw_series(
                values
                    .iter()
                    .enumerate()
                    .filter(|(_, v)| v.is_finite())
                    .map(|(i, v)| {
                        let x0 = i as f64 + 0.1 + k as f64 * width;
                        Rectangle::new([(x0, 0.0), (x0 + width * 0.9, *v)], color.filled())
                    }),
            )
            .map_err(|e| err(e.to_string()))?
            .label(*label)
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], color.filled()));
        if let Some(ranges) = intervals.get(k) {
            chart
                .draw_series(
                    (ranges.iter().enumerate())
                        .filter(|(_, r)| r.0.is_finite() && r.1.is_finite())
                        .map(|(i, r)| {
                            let x = i as f64 + 0.1 + (k as f64 + 0.45) * width;
                            PathElement::new(vec![(x, r.0), (x, r.1)], BLACK.stroke_width(2))
                        }),
                )
                .map_err(|e| err(e.to_string()))?;
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    root.present().map_err(|e| err(e.to_string()))
}
