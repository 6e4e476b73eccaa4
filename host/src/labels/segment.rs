//! Cutting a clip's head motion into units: the stretches between the moments the head nearly
//! stops.
//!
//! A head gesture (a nod, a turn, a tilt) starts and ends with the head almost still, so the
//! units are bounded by pauses: stretches where the 25 Hz angular speed (smoothed over 3
//! samples) stays below [`LOW_SPEED_DEG_S`] for at least 120 ms — the turning point of a nod
//! is slow only for an instant and stays inside its unit. A pause of at least [`MIN_UNIT_S`]
//! is a unit of stillness of its own; a shorter one is cut in its middle. Stretches the
//! tracker lost bound units too. Units shorter than [`MIN_UNIT_S`] are merged into their
//! neighbour and units longer than [`MAX_UNIT_S`] are split at their slowest point until they
//! fit: single gestures last 0.3–2 s, and an HMM per class needs units of comparable length. Fixed windows aligned to speech phrases were the alternative;
//! they would cut through gestures, and the labels are about the motion.

use crate::corpus::Angles;
use crate::eval::kinematics::STEP;

/// Speed below which a local minimum is a boundary, °/s.
pub const LOW_SPEED_DEG_S: f64 = 8.0;
/// Shortest unit, seconds.
pub const MIN_UNIT_S: f64 = 0.3;
/// Longest unit, seconds.
pub const MAX_UNIT_S: f64 = 2.0;

/// A unit: frames `start..end` of the clip's 100 Hz grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Span {
    /// First frame.
    pub start: usize,
    /// One past the last frame.
    pub end: usize,
}

impl Span {
    /// Its length, seconds.
    pub fn duration_s(&self) -> f64 {
        (self.end - self.start) as f64 / 100.0
    }
}

/// Smoothed 25 Hz speed at each sample (`None` across invalid frames).
fn speeds(angles: &[Angles], valid: &[bool]) -> Vec<Option<f64>> {
    let n = angles.len().min(valid.len());
    let samples = n.div_ceil(STEP);
    let raw: Vec<Option<f64>> = (0..samples)
        .map(|j| {
            let (a, c) = (j.checked_sub(1)? * STEP, (j + 1) * STEP);
            (c < n && valid[a] && valid[c]).then(|| {
                let d: f64 = (0..3)
                    .map(|k| f64::from(angles[c][k] - angles[a][k]).powi(2))
                    .sum();
                d.sqrt() / (2.0 * STEP as f64 / 100.0)
            })
        })
        .collect();
    (0..samples)
        .map(|j| {
            let w: Option<Vec<f64>> = raw[j.saturating_sub(1)..(j + 2).min(samples)]
                .iter()
                .copied()
                .collect();
            w.map(|w| w.iter().sum::<f64>() / w.len() as f64)
        })
        .collect()
}

/// The units of one clip, in order; frames the tracker lost belong to none.
pub fn segment(angles: &[Angles], valid: &[bool]) -> Vec<Span> {
    let speed = speeds(angles, valid);
    let samples = speed.len();
    let n = angles.len().min(valid.len());
    // Valid runs of samples, then boundaries inside each at slow local minima.
    let mut units = Vec::new();
    let mut j = 0;
    while j < samples {
        if speed[j].is_none() {
            j += 1;
            continue;
        }
        let run_start = j;
        while j < samples && speed[j].is_some() {
            j += 1;
        }
        let run: Vec<f64> = speed[run_start..j].iter().flatten().copied().collect();
        let mut cuts = vec![0];
        let mut i = 0;
        while i < run.len() {
            if run[i] >= LOW_SPEED_DEG_S {
                i += 1;
                continue;
            }
            let slow_start = i;
            while i < run.len() && run[i] < LOW_SPEED_DEG_S {
                i += 1;
            }
            let len = i - slow_start;
            if len >= MIN_SAMPLES {
                // A pause long enough to be a unit of stillness of its own.
                cuts.extend([slow_start, i]);
            } else if len >= PAUSE_SAMPLES {
                cuts.push(slow_start + len / 2);
            }
        }
        cuts.retain(|&c| c > 0 && c < run.len());
        cuts.insert(0, 0);
        cuts.dedup();
        cuts.push(run.len());
        let mut spans: Vec<(usize, usize)> = cuts.windows(2).map(|w| (w[0], w[1])).collect();
        merge_short(&mut spans);
        let mut fitted = Vec::new();
        for s in spans {
            split_long(s, &run, &mut fitted);
        }
        for (a, b) in fitted {
            let (start, end) = ((run_start + a) * STEP, ((run_start + b) * STEP).min(n));
            if end > start {
                units.push(Span { start, end });
            }
        }
    }
    units
}

const MIN_SAMPLES: usize = (MIN_UNIT_S * 100.0) as usize / STEP;
/// Slow samples in a row that make a pause (120 ms): the turning point of a nod is slow for
/// an instant, not for this long.
const PAUSE_SAMPLES: usize = 3;
const MAX_SAMPLES: usize = (MAX_UNIT_S * 100.0) as usize / STEP;

/// Merges spans shorter than the minimum into the previous span (the first into the next).
fn merge_short(spans: &mut Vec<(usize, usize)>) {
    let mut i = 0;
    while spans.len() > 1 && i < spans.len() {
        if spans[i].1 - spans[i].0 >= MIN_SAMPLES {
            i += 1;
            continue;
        }
        if i == 0 {
            spans[1].0 = spans[0].0;
            spans.remove(0);
        } else {
            spans[i - 1].1 = spans[i].1;
            spans.remove(i);
        }
    }
}

/// Splits `span` at its slowest interior sample until every part fits the maximum.
fn split_long(span: (usize, usize), speed: &[f64], out: &mut Vec<(usize, usize)>) {
    let (a, b) = span;
    if b - a <= MAX_SAMPLES {
        out.push(span);
        return;
    }
    // The cut keeps both halves at least the minimum long.
    let cut = (a + MIN_SAMPLES..b - MIN_SAMPLES)
        .min_by(|&x, &y| speed[x].total_cmp(&speed[y]))
        .unwrap_or((a + b) / 2);
    split_long((a, cut), speed, out);
    split_long((cut, b), speed, out);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Nods of `period_s` with a still gap between them.
    fn nods(n: usize, period_s: f32) -> Vec<Angles> {
        (0..n)
            .map(|i| {
                let t = i as f32 / 100.0;
                let phase = (t / period_s).fract();
                let p = if phase < 0.6 {
                    6.0 * (std::f32::consts::PI * phase / 0.6).sin()
                } else {
                    0.0
                };
                [p, 0.0, 0.0]
            })
            .collect()
    }

    #[test]
    fn units_fall_between_the_still_moments_and_fit_the_bounds() {
        // Ten nods of 0.6 s, each followed by 0.4 s of stillness: a unit per nod and one per
        // still gap.
        let x = nods(1000, 1.0);
        let units = segment(&x, &[true; 1000]);
        assert!((17..=21).contains(&units.len()), "{units:?}");
        for k in 1..9 {
            let (start, end) = (k * 100, k * 100 + 60);
            assert!(
                units
                    .iter()
                    .any(|u| u.start <= start + 8 && u.end + 8 >= end),
                "nod {k} is one unit: {units:?}"
            );
        }
        for u in &units {
            assert!(u.duration_s() >= MIN_UNIT_S - 0.04 && u.duration_s() <= MAX_UNIT_S + 0.04);
        }
        assert!(units.windows(2).all(|w| w[0].end <= w[1].start));
    }

    #[test]
    fn a_still_head_is_cut_into_pieces_no_longer_than_the_maximum() {
        let units = segment(&[[0.0; 3]; 1000], &[true; 1000]);
        assert!(!units.is_empty());
        assert!(units.iter().all(|u| u.duration_s() <= MAX_UNIT_S + 0.04));
        let covered: usize = units.iter().map(|u| u.end - u.start).sum();
        assert!(covered >= 980, "{covered}");
    }

    #[test]
    fn lost_tracking_is_in_no_unit() {
        let x = nods(1000, 1.0);
        let mut valid = vec![true; 1000];
        valid[400..600].iter_mut().for_each(|v| *v = false);
        let units = segment(&x, &valid);
        assert!(
            units.iter().all(|u| u.end <= 404 || u.start >= 596),
            "{units:?}"
        );
        assert!(segment(&x, &[false; 1000]).is_empty());
        assert!(segment(&[], &[]).is_empty());
    }
}
