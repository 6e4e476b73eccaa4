//! Nested selection: the model's recipe chosen on the training sources alone.
//!
//! A setting chosen on the folds it is then reported on fits those folds, not voices from
//! elsewhere (issue 30: settings chosen on half of the corpus's speakers did not carry to
//! speakers of other recordings). So `nod eval --nested` chooses, for each outer fold, one
//! [`Recipe`] out of [`grid`] on *inner* folds made of the outer fold's training clips only —
//! leave-one-source-out among the training sources, or `--inner-folds K` groups of them — and
//! scores the chosen recipe, rebuilt on all of the fold's training clips, on its held-out clips:
//! the `nested` row. The same choice on the clips the bundled models train on is the recipe to
//! ship ([`choose`] on them; `nod eval --nested` prints it as `nod train` flags).
//!
//! The choice minimises [`loss`], the mean miss of the motion against the real motion on the
//! inner held-out clips: each term is 0 for the real motion itself, so the recipe closest to a
//! person's head wins, not the one most extreme on one measure.

use super::metrics::{Reference, Scores, average, score};
use super::{EvalConfig, EvalError, Folds, two_sample};
use crate::corpus::{Angles, Clip};
use crate::model::train::{Mode, ridge_blocks, train};
use crate::model::{Model, accent, taps, texture};

/// What the selection chooses among: how a fold's linear readout becomes motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Recipe {
    /// The pitch played this far ahead, ms ([`crate::model::advance`]).
    pub pitch_advance_ms: u32,
    /// Share of the readout's motion kept on yaw and roll (pitch keeps all of it).
    pub turn_readout: f32,
    /// The motion texture.
    pub texture: Texture,
    /// The bundled file model's pitch taps (with a 150 ms advance) and accents.
    pub taps_accents: bool,
}

/// The texture a recipe adds ([`crate::model::texture`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Texture {
    /// None.
    None,
    /// In the gaps of talk, on yaw and roll, fitted to the training heads' stillness.
    Pauses,
    /// Throughout talk, on yaw and roll, fitted to the training heads' amplitude per axis.
    TurnsThroughout,
    /// Throughout talk on every axis, fitted the same way.
    AllThroughout,
}

/// The recipes the selection chooses among: pitch advance 0, 150 or 500 ms (the last two for
/// files only) × yaw/roll readout share 1, ½ or 0 × the four textures (less readout on the
/// turns without texture there in talk only makes the head stiffer: no texture at ½, none or
/// the pause texture at 0, are left out), and for files the bundled file model's recipe (taps,
/// advance, pause texture, accents). `for_files`: the front end reads ahead, so the recipe may
/// too; live audio gets no advance, taps or accents.
pub fn grid(for_files: bool) -> Vec<Recipe> {
    let mut g = Vec::new();
    let advances: &[u32] = if for_files { &[0, 150, 500] } else { &[0] };
    for &pitch_advance_ms in advances {
        for turn_readout in [1.0, 0.5, 0.0] {
            for texture in [
                Texture::None,
                Texture::Pauses,
                Texture::TurnsThroughout,
                Texture::AllThroughout,
            ] {
                // Less of the readout on the turns needs texture there while talking, or the
                // head only gets stiffer.
                let stiffer = matches!(texture, Texture::None | Texture::Pauses);
                if turn_readout < 1.0
                    && (stiffer && (turn_readout == 0.0 || texture == Texture::None))
                {
                    continue;
                }
                g.push(Recipe {
                    pitch_advance_ms,
                    turn_readout,
                    texture,
                    taps_accents: false,
                });
            }
        }
    }
    if for_files {
        g.push(Recipe {
            pitch_advance_ms: taps::DEFAULT_ADVANCE_MS,
            turn_readout: 1.0,
            texture: Texture::Pauses,
            taps_accents: true,
        });
    }
    g
}

impl Recipe {
    /// How far ahead of a frame the recipe reads the voice beyond its features' lookahead, ms:
    /// the advance, and for the former file recipe its taps' reach (played ahead by the
    /// advance) or its accents', whichever is further.
    pub fn read_ahead_ms(&self) -> u32 {
        let beyond = if self.taps_accents {
            let taps_ms = taps::DEFAULT_FRAMES
                .iter()
                .max()
                .map_or(0, |f| (*f).max(0) as u32)
                * 10;
            taps_ms.max(accent::lookahead_ms(&accent::AccentConfig::DEFAULT))
        } else {
            0
        };
        self.pitch_advance_ms + beyond
    }

    /// A short name for tables.
    pub fn name(&self) -> String {
        if self.taps_accents {
            return "taps+accents".into();
        }
        let texture = match self.texture {
            Texture::None => "none",
            Texture::Pauses => "pauses",
            Texture::TurnsThroughout => "turns",
            Texture::AllThroughout => "all",
        };
        format!(
            "advance {} ms, turns' readout {}, texture {texture}",
            self.pitch_advance_ms, self.turn_readout
        )
    }

    /// The `nod train` flags that build it (after `--linear --features …`).
    pub fn train_flags(&self) -> String {
        let mut f = Vec::new();
        if self.taps_accents {
            let frames: Vec<String> = taps::DEFAULT_FRAMES.iter().map(i32::to_string).collect();
            f.push(format!("--pitch-taps={}", frames.join(",")));
        }
        if self.pitch_advance_ms > 0 {
            f.push(format!("--pitch-advance-ms {}", self.pitch_advance_ms));
        }
        if self.turn_readout < 1.0 {
            f.push(format!("--turn-readout {}", self.turn_readout));
        }
        match self.texture {
            Texture::None => {}
            Texture::Pauses => f.push(format!("--texture-hz {}", texture::DEFAULT_HZ)),
            Texture::TurnsThroughout | Texture::AllThroughout => f.push(format!(
                "--texture-hz {} --texture-talk 1{}",
                texture::DEFAULT_HZ,
                if self.texture == Texture::AllThroughout {
                    " --texture-pitch"
                } else {
                    ""
                }
            )),
        }
        if self.taps_accents {
            f.push("--accents".into());
        }
        f.join(" ")
    }

    /// The recipe on `linear` (a fold's readout with the default neck), fitted on `clips`.
    pub fn build(
        &self,
        linear: &Model,
        clips: &[&Clip],
        cfg: &EvalConfig,
        fold: usize,
    ) -> Result<Model, EvalError> {
        let checked = |m: Result<Model, String>| m.map_err(EvalError::Protocol);
        let mut neck = cfg.neck;
        if self.turn_readout < 1.0 {
            neck.readout = Some([1.0, self.turn_readout, self.turn_readout]);
        }
        let mut m = checked(
            linear
                .clone()
                .with_neck(Some(neck))
                .with_pitch_advance(self.pitch_advance_ms),
        )?;
        if self.taps_accents {
            let blocks = ridge_blocks(cfg.features.front_end, cfg.training.ridge_lambda);
            let t = taps::fit(clips, &taps::DEFAULT_FRAMES, &m.normalisation, &blocks)
                .map_err(|error| EvalError::Train { fold, error })?;
            m = checked(m.with_pitch_taps(Some(t)))?;
        }
        let hz = texture::DEFAULT_HZ;
        let fitted = match self.texture {
            Texture::None => None,
            Texture::Pauses => texture::fit(&m, clips, hz, cfg.texture_of_real).map(|f| f.texture),
            Texture::TurnsThroughout => {
                texture::fit_amplitude(&m, clips, hz, 1.0, [false, true, true])
            }
            Texture::AllThroughout => texture::fit_amplitude(&m, clips, hz, 1.0, [true; 3]),
        };
        m = m.with_texture(fitted);
        if self.taps_accents {
            m = checked(m.with_accent(Some(accent::AccentConfig::DEFAULT)))?;
        }
        Ok(m)
    }
}

/// A beat-gain difference that counts as a whole miss in [`loss`]: the accents' overshoot on the
/// hidden speakers of issue 30 was 0.16 over the real motion's 0.035.
pub const BEAT_SCALE: f64 = 0.05;

/// How far motion is from the real motion on the same clips, 0 for the real motion: the mean
/// of eight misses — the sync gain's shortfall (`1 − gain / real gain`, 0 at or above the
/// real's), |ln amplitude ratio|, |ln(stillness / real stillness)|, both Hellinger distances,
/// the axis-correlation error, the beat gain's distance from the real's over [`BEAT_SCALE`]
/// (at most 1), and the two-sample AUC's distance above ½, doubled. `pred` and `real` are the
/// means over the clips; a measure either lacks counts as a whole miss.
pub fn loss(pred: &Scores, real: &Scores, auc: Option<f64>) -> f64 {
    let or_miss = |v: Option<f64>| v.filter(|v| v.is_finite()).unwrap_or(1.0);
    let sync = match (pred.sync_gain, real.sync_gain) {
        (Some(p), Some(r)) if r > 0.0 => Some((1.0 - p / r).max(0.0)),
        _ => None,
    };
    let log_ratio = |p: Option<f64>, r: Option<f64>| match (p, r) {
        (Some(p), Some(r)) if p > 0.0 && r > 0.0 => Some((p / r).ln().abs()),
        _ => None,
    };
    let beat = match (pred.beat_gain, real.beat_gain) {
        (Some(p), Some(r)) => Some(((p - r).abs() / BEAT_SCALE).min(1.0)),
        _ => None,
    };
    let terms = [
        sync,
        pred.amplitude_ratio.map(|a| a.ln().abs()),
        log_ratio(pred.stillness_ratio, real.stillness_ratio),
        pred.hellinger_speed,
        pred.hellinger_accel,
        pred.axis_corr_error,
        beat,
        auc.map(|a| 2.0 * (a - 0.5).max(0.0)),
    ];
    terms.iter().map(|t| or_miss(*t)).sum::<f64>() / terms.len() as f64
}

/// A recipe chosen on inner folds, with every candidate's loss there.
#[derive(Debug, Clone)]
pub struct Choice {
    /// The recipe with the lowest loss.
    pub recipe: Recipe,
    /// Every candidate of [`grid`] with its loss, in grid order.
    pub losses: Vec<(Recipe, f64)>,
}

/// The inner folds over `clips`: their sources (MANIFEST.tsv's `group`) in name order dealt
/// round-robin into `k` folds (`k` ≥ the number of sources: leave-one-source-out).
pub fn inner_folds<'c>(clips: &[&'c Clip], k: usize) -> Result<Folds<'c>, EvalError> {
    let mut sources: Vec<&str> = clips.iter().filter_map(|c| c.group.as_deref()).collect();
    sources.sort_unstable();
    sources.dedup();
    if sources.len() < 2 || clips.iter().any(|c| c.group.is_none()) {
        return Err(EvalError::Protocol(
            "--nested: the training clips need at least 2 sources (MANIFEST.tsv `group`) to \
             choose on"
                .into(),
        ));
    }
    let k = k.clamp(2, sources.len());
    let fold_of = |c: &Clip| {
        let g = c.group.as_deref().unwrap_or_default();
        sources.iter().position(|s| *s == g).unwrap_or(0) % k
    };
    Ok((0..k)
        .map(|f| clips.iter().partition(|c| fold_of(c) != f))
        .collect())
}

/// The recipe of [`grid`] with the lowest [`loss`] on inner folds over `clips`
/// ([`inner_folds`] with `k`): each inner fold's readout trained on its own training clips
/// (`cfg.training`, ridge), every recipe built on it and scored on the fold's held-out clips,
/// the scores pooled over all of them. `fold` names the outer fold in errors.
pub fn choose(
    clips: &[&Clip],
    cfg: &EvalConfig,
    k: usize,
    fold: usize,
) -> Result<Choice, EvalError> {
    let features_ms = cfg.features.lookahead_frames() as u32 * 10;
    let grid: Vec<Recipe> = (grid(cfg.features.prosody_lookahead_frames > 0).into_iter())
        .filter(|r| (cfg.max_lookahead_ms).is_none_or(|l| features_ms + r.read_ahead_ms() <= l))
        .collect();
    if grid.is_empty() {
        return Err(EvalError::Protocol(format!(
            "--max-lookahead-ms: the features alone read {features_ms} ms ahead; no recipe fits"
        )));
    }
    let folds = inner_folds(clips, k)?;
    let mut scores: Vec<Vec<Scores>> = vec![vec![]; grid.len()];
    let mut windows: Vec<Vec<two_sample::ClipWindows>> = vec![vec![]; grid.len()];
    let mut real = Vec::new();
    for (inner_train, inner_test) in &folds {
        let linear = readout(inner_train, cfg, fold)?;
        let std = super::fold_stats(inner_train).std;
        let models: Vec<Model> = (grid.iter())
            .map(|r| r.build(&linear, inner_train, cfg, fold))
            .collect::<Result<_, _>>()?;
        for clip in inner_test {
            let reference = Reference::new(
                &clip.angles,
                &clip.valid,
                &clip.log_energy,
                &clip.audio,
                std,
            );
            let seed = cfg.seed ^ super::hash(&clip.name);
            real.push(score(&clip.angles, &reference, seed));
            let real_windows = two_sample::windows(&clip.angles, &clip.valid);
            for (i, m) in models.iter().enumerate() {
                let pred: Vec<Angles> = m.predict_smoothed(&clip.features);
                scores[i].push(score(&pred, &reference, seed));
                windows[i].push((
                    real_windows.clone(),
                    two_sample::windows(&pred, &clip.valid),
                ));
            }
        }
    }
    let real = average(&real);
    // The two-sample tests dominate; they are independent, so they share the cores.
    let threads = std::thread::available_parallelism().map_or(1, usize::from);
    let per = grid.len().div_ceil(threads);
    let losses: Vec<(Recipe, f64)> = std::thread::scope(|s| {
        let handles: Vec<_> = (grid
            .chunks(per)
            .zip(scores.chunks(per))
            .zip(windows.chunks(per)))
        .map(|((g, sc), w)| {
            s.spawn(move || {
                (g.iter().zip(sc).zip(w))
                    .map(|((r, s), w)| {
                        (*r, loss(&average(s), &real, two_sample::test(w, cfg.seed)))
                    })
                    .collect::<Vec<_>>()
            })
        })
        .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_default())
            .collect()
    });
    if losses.len() != grid.len() {
        return Err(EvalError::Protocol(
            "--nested: a candidate's scoring failed".into(),
        ));
    }
    let recipe = (losses.iter())
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(r, _)| *r)
        .ok_or_else(|| EvalError::Protocol("--nested: no recipe to choose from".into()))?;
    Ok(Choice { recipe, losses })
}

/// A linear readout (the default neck) trained on `clips` as `nod train --linear` does.
pub fn readout(clips: &[&Clip], cfg: &EvalConfig, fold: usize) -> Result<Model, EvalError> {
    let mut t = cfg.training;
    t.mode = Mode::Ridge;
    t.front_end = cfg.features.front_end;
    let tr = train(clips, &t, &mut |_| {}).map_err(|error| EvalError::Train { fold, error })?;
    Ok(Model::from_trained(
        tr,
        &cfg.features,
        "",
        "nod eval --nested",
        t,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scores(f: impl Fn(&mut Scores)) -> Scores {
        let mut s = Scores::default();
        f(&mut s);
        s
    }

    fn real() -> Scores {
        scores(|s| {
            s.sync_gain = Some(0.4);
            s.amplitude_ratio = Some(1.0);
            s.stillness_ratio = Some(0.9);
            s.hellinger_speed = Some(0.0);
            s.hellinger_accel = Some(0.0);
            s.axis_corr_error = Some(0.0);
            s.beat_gain = Some(0.02);
        })
    }

    #[test]
    fn the_real_motion_misses_nothing_and_each_miss_counts_an_eighth() {
        let r = real();
        assert_eq!(loss(&r, &r, Some(0.5)), 0.0);
        // Above the real sync gain or under chance AUC is no better than the real.
        let better = scores(|s| {
            *s = r;
            s.sync_gain = Some(0.6);
        });
        assert_eq!(loss(&better, &r, Some(0.3)), 0.0);
        let half_sync = scores(|s| {
            *s = r;
            s.sync_gain = Some(0.2);
        });
        assert!((loss(&half_sync, &r, Some(0.5)) - 0.5 / 8.0).abs() < 1e-12);
        // Twice or half as much motion miss alike.
        let twice = scores(|s| {
            *s = r;
            s.amplitude_ratio = Some(2.0);
        });
        let half = scores(|s| {
            *s = r;
            s.amplitude_ratio = Some(0.5);
        });
        assert!((loss(&twice, &r, Some(0.5)) - loss(&half, &r, Some(0.5))).abs() < 1e-12);
        // A metronome's beats count at most a whole miss; so does a measure that is missing.
        let metronome = scores(|s| {
            *s = r;
            s.beat_gain = Some(0.5);
        });
        assert!((loss(&metronome, &r, Some(0.5)) - 1.0 / 8.0).abs() < 1e-12);
        assert!((loss(&r, &r, None) - 1.0 / 8.0).abs() < 1e-12);
        assert!((loss(&r, &r, Some(1.0)) - 1.0 / 8.0).abs() < 1e-12);
    }

    fn clip(name: &str, group: &str) -> Clip {
        let mut c = Clip::synthetic(name, vec![[0.0; 42]; 4], vec![[0.0; 3]; 4]);
        c.group = Some(group.into());
        c
    }

    #[test]
    fn inner_folds_hold_out_whole_sources_of_the_training_clips() {
        let clips = [
            clip("a0", "a"),
            clip("b0", "b"),
            clip("a1", "a"),
            clip("c0", "c"),
            clip("d0", "d"),
        ];
        let refs: Vec<&Clip> = clips.iter().collect();
        let names = |v: &[&Clip]| {
            v.iter()
                .map(|c| c.name.as_str())
                .collect::<Vec<_>>()
                .join(" ")
        };
        let two: Vec<(String, String)> = (inner_folds(&refs, 2).expect("folds").iter())
            .map(|(tr, te)| (names(tr), names(te)))
            .collect();
        assert_eq!(
            two,
            [
                ("b0 d0".to_string(), "a0 a1 c0".to_string()),
                ("a0 a1 c0".to_string(), "b0 d0".to_string())
            ]
        );
        // More folds than sources: one per source.
        assert_eq!(inner_folds(&refs, 99).expect("folds").len(), 4);
        let one = [clip("a0", "a"), clip("a1", "a")];
        let refs: Vec<&Clip> = one.iter().collect();
        assert!(inner_folds(&refs, 5).is_err_and(|e| e.to_string().contains("2 sources")));
    }

    #[test]
    fn the_grid_holds_the_bundled_recipe_and_no_recipe_twice() {
        let g = grid(true);
        assert_eq!(g.len(), 3 * (4 + 3 + 2) + 1);
        let live = grid(false);
        assert_eq!(live.len(), 4 + 3 + 2);
        assert!(
            live.iter()
                .all(|r| r.pitch_advance_ms == 0 && !r.taps_accents)
        );
        assert!(g.iter().any(|r| r.taps_accents));
        for (i, a) in g.iter().enumerate() {
            assert!(g[i + 1..].iter().all(|b| b != a), "{a:?} twice");
            assert!(
                g[i + 1..].iter().all(|b| b.name() != a.name()),
                "{}",
                a.name()
            );
        }
        let bundled = g.last().expect("one");
        let accents_ms = accent::lookahead_ms(&accent::AccentConfig::DEFAULT);
        assert_eq!(bundled.read_ahead_ms(), 150 + accents_ms.max(750));
        assert!(
            g.iter()
                .any(|r| !r.taps_accents && r.read_ahead_ms() == 500)
        );
        assert!(live.iter().all(|r| r.read_ahead_ms() == 0));
        assert_eq!(
            bundled.train_flags(),
            "--pitch-taps=-25,0,25,50,75 --pitch-advance-ms 150 --texture-hz 1 --accents"
        );
    }
}
