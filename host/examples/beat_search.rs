//! How the bundled file model's accents were chosen (issue 14), re-measurable with one command:
//!
//! ```sh
//! cargo run --release --example beat_search -- ../shared/corpus
//! ```
//!
//! Per leave-one-speaker-out fold, the bundled file recipe without accents (blend, linear
//! readout, neck, tapped and advanced pitch, pause texture: `nod eval`'s `linear-taps-texture`)
//! with accents ([`nod::model::accent`]) of each setting added after it, as `nod train
//! --accents` adds them. The speakers (sorted by name) are split in halves as the other
//! searches do: the even half tunes, the odd half reports. The rule, on the tuning half alone:
//! the highest beat gain among the settings that lower neither the sync gain nor the pitch r.
//! The threshold is fixed at 0.3 ln energy per frame (near the 90th percentile of the rise on
//! speech frames, printed first); 0.2 and 0.45 measured alike in an earlier grid.
//!
//! Last, the pause texture's pitch ([`texture::fit`] moves yaw and roll only): the chosen
//! accents beside the same with the texture's pitch at the share its yaw has.

use nod::corpus::Clip;
use nod::eval::metrics::{Scores, average, score};
use nod::features::FeatureConfig;
use nod::model::accent::{self, AccentConfig};
use nod::model::train::{RIDGE_LAMBDA, ridge_blocks};
use nod::model::{Model, neck, taps, texture};
use search::line;

mod search;

const THRESHOLD: f32 = 0.3;
const HOLDS_MS: [u32; 3] = [120, 160, 200];
const NODS_DEG: [f32; 3] = [0.0, 1.0, 2.0];
const DELAYS_MS: [u32; 3] = [40, 60, 80];

/// The bundled file recipe without accents, fitted on `clips`.
fn unaccented(clips: &[&Clip], features: &FeatureConfig) -> Model {
    let base = search::default_recipe(clips, features);
    let blocks = ridge_blocks(base.features.front_end, RIDGE_LAMBDA);
    let t = taps::fit(clips, &taps::DEFAULT_FRAMES, &base.normalisation, &blocks).expect("fit");
    let m = (base.with_pitch_taps(Some(t)))
        .and_then(|m| m.with_pitch_advance(taps::DEFAULT_ADVANCE_MS))
        .expect("checked taps and advance");
    let fitted = texture::fit(&m, clips, texture::DEFAULT_HZ, texture::DEFAULT_OF_REAL);
    m.with_texture(fitted.map(|f| f.texture))
}

fn main() {
    let features = FeatureConfig::blend();
    let corpus = search::load("beat_search", features.clone());
    let mut rises: Vec<f32> = (corpus.clips.iter())
        .flat_map(|c| c.features.iter())
        .filter(|f| f[neck::GATE_FEATURE] > 0.5)
        .map(|f| f[accent::RISE_FEATURE])
        .collect();
    rises.sort_by(f32::total_cmp);
    let q = |p: f64| rises[((rises.len() - 1) as f64 * p) as usize];
    println!(
        "80 ms energy rise on speech frames, ln energy per frame: median {:.3}, 90th percentile {:.3}",
        q(0.5),
        q(0.9)
    );
    let mut grid = vec![None];
    for &hold_ms in &HOLDS_MS {
        for &nod_deg in &NODS_DEG {
            for &delay_ms in &DELAYS_MS {
                grid.push(Some(AccentConfig {
                    threshold: THRESHOLD,
                    hold_ms,
                    nod_deg,
                    delay_ms,
                }));
            }
        }
    }
    let mut scores: Vec<[Vec<Scores>; 2]> = vec![Default::default(); grid.len()];
    let mut pitched: [Vec<Scores>; 2] = Default::default();
    for (i, who) in search::speakers(&corpus).iter().enumerate() {
        let train_clips: Vec<&Clip> = corpus.clips.iter().filter(|c| c.speaker != *who).collect();
        let fold = unaccented(&train_clips, &features);
        let models: Vec<Model> = (grid.iter())
            .map(|a| fold.clone().with_accent(*a))
            .collect::<Result<_, _>>()
            .expect("checked accents");
        let mut with_pitch = fold
            .with_accent(Some(AccentConfig::DEFAULT))
            .expect("checked");
        if let Some(t) = with_pitch.neck.as_mut().and_then(|n| n.texture.as_mut()) {
            let std = &with_pitch.normalisation.output_std;
            t.deg[0] = t.deg[1] / std[1] * std[0];
        }
        for clip in corpus.clips.iter().filter(|c| c.speaker == *who) {
            let r = search::reference(clip);
            for (s, m) in scores.iter_mut().zip(&models) {
                s[i % 2].push(score(&m.predict_smoothed(&clip.features), &r, 1));
            }
            pitched[i % 2].push(score(&with_pitch.predict_smoothed(&clip.features), &r, 1));
        }
        eprint!(".");
    }
    eprintln!();
    let name = |a: &Option<AccentConfig>| match a {
        None => "no accents".to_string(),
        Some(a) => format!(
            "hold {} ms, nod {}°, +{} ms",
            a.hold_ms, a.nod_deg, a.delay_ms
        ),
    };
    let tuning = |k: usize| average(&scores[k][0]);
    let base = tuning(0);
    let at_least = |a: Option<f64>, b: Option<f64>| a.zip(b).is_some_and(|(a, b)| a >= b);
    let chosen = (1..grid.len())
        .filter(|&k| {
            let m = tuning(k);
            at_least(m.sync_gain, base.sync_gain) && at_least(m.r[0], base.r[0])
        })
        .max_by(|&a, &b| {
            let gain = |k: usize| tuning(k).beat_gain.unwrap_or(f64::MIN);
            gain(a).total_cmp(&gain(b))
        });
    for half in [0, 1] {
        search::half_heading(half);
        for (a, s) in grid.iter().zip(&scores) {
            println!("{}", line(&name(a), &s[half]));
        }
        let default = grid.iter().position(|a| *a == Some(AccentConfig::DEFAULT));
        if let Some(k) = default {
            println!("{}", line("bundled accents", &scores[k][half]));
            println!("{}", line("  texture with pitch", &pitched[half]));
        }
    }
    println!(
        "\nchosen on the tuning half: {}",
        chosen.map_or("none keeps the sync gain and the pitch r".into(), |k| name(
            &grid[k]
        ))
    );
}
