//! The linear readout's training: ridge regression in closed form, balanced over clips.
//!
//! Every clip weighs the same (a 3 s sentence as much as an 80 s speech) and its head angles are
//! divided by the clip's own standard deviation per axis, so the fit learns how motion follows
//! the voice, not which speaker moves most: the evaluation averages over clips the same way.
//! The weights minimise Σᵢ wᵢ ‖W xᵢ + b − yᵢ‖² + λ ‖W‖² (inputs z-normalised, `b` not
//! penalised, Σ wᵢ = 1). The outputs are then scaled so that, on the training frames, each
//! axis moves as much as the median clip does: a regression towards the mean is timid by
//! construction, and a robot head that barely moves reads as dead. This trades MSE (which
//! rewards timidity) for liveliness; correlations and CCA do not change.

use super::fitted::{Normalisation, TrainError, Trained};
use super::mlp::{Mlp, Shape};
use crate::corpus::Clip;
use crate::features::FEATURE_DIM;
use nalgebra::DMatrix;

/// Smallest per-clip standard deviation an axis is divided by, degrees (a still axis is not
/// blown up into noise).
const MIN_CLIP_STD_DEG: f64 = 0.05;

/// One readout of a blend: fitted on `columns` only, with penalty `lambda`, and weighing
/// `weight` in the sum.
#[derive(Debug, Clone, PartialEq)]
pub struct Block {
    /// The features it reads.
    pub columns: std::ops::Range<usize>,
    /// Its ridge penalty.
    pub lambda: f64,
    /// Its share of the blended output.
    pub weight: f64,
}

/// Fits the readout on the valid frames of `clips` with penalty `lambda`.
pub fn fit(clips: &[&Clip], lambda: f64) -> Result<Trained, TrainError> {
    let all = Block {
        columns: 0..FEATURE_DIM,
        lambda,
        weight: 1.0,
    };
    fit_blocks(clips, &[all])
}

/// Fits one readout per block, each on its own columns and scaled as [`fit`] scales its
/// output, and blends them into a single linear readout, scaled again the same way (the sum of
/// partly independent readouts moves less than each). On a small corpus two readouts of
/// different views of the voice, averaged, follow a new speaker better than one fitted on both
/// views at once, which fits the training speakers' coincidences in both (README "The default
/// model").
pub fn fit_blocks(clips: &[&Clip], blocks: &[Block]) -> Result<Trained, TrainError> {
    for b in blocks {
        if !(b.lambda.is_finite() && b.lambda >= 0.0) {
            return Err(TrainError::Setting {
                key: "ridge_lambda",
                value: b.lambda,
                allowed: "a finite value ≥ 0",
            });
        }
        if !(b.weight.is_finite() && b.weight > 0.0)
            || b.columns.is_empty()
            || b.columns.end > FEATURE_DIM
        {
            return Err(TrainError::Setting {
                key: "blend block",
                value: b.weight,
                allowed: "a weight > 0 over a non-empty range of the 42 features",
            });
        }
    }
    let used: Vec<&Clip> = clips
        .iter()
        .copied()
        .filter(|c| c.valid_frames().nth(1).is_some())
        .collect();
    if used.is_empty() {
        return Err(TrainError::NoFrames);
    }
    // Inputs: z-normalised with all valid frames (as the network's).
    let frames = || used.iter().flat_map(|c| c.valid_frames());
    let count = frames().count() as f64;
    let mut mean = [0.0f64; FEATURE_DIM];
    for (f, _) in frames() {
        for (m, v) in mean.iter_mut().zip(f) {
            *m += f64::from(*v) / count;
        }
    }
    let mut std = [0.0f64; FEATURE_DIM];
    for (f, _) in frames() {
        for ((s, v), m) in std.iter_mut().zip(f).zip(&mean) {
            *s += (f64::from(*v) - m).powi(2) / count;
        }
    }
    let std = std.map(|v| v.sqrt().max(1e-6));
    // Per clip: its weight per frame and its angles' deviations.
    let mut rows: Vec<Row> = Vec::with_capacity(count as usize);
    let mut clip_std: Vec<[f64; 3]> = Vec::with_capacity(used.len());
    for c in &used {
        let valid: Vec<&[f32; 3]> = c.valid_frames().map(|(_, a)| a).collect();
        let n = valid.len() as f64;
        let s: [f64; 3] = std::array::from_fn(|k| {
            let m = valid.iter().map(|a| f64::from(a[k])).sum::<f64>() / n;
            let v = valid
                .iter()
                .map(|a| (f64::from(a[k]) - m).powi(2))
                .sum::<f64>()
                / n;
            v.sqrt().max(MIN_CLIP_STD_DEG)
        });
        clip_std.push(s);
        let w = 1.0 / (n * used.len() as f64);
        for (f, a) in c.valid_frames() {
            let x = std::array::from_fn(|j| (f64::from(f[j]) - mean[j]) / std[j]);
            rows.push((x, std::array::from_fn(|k| f64::from(a[k]) / s[k]), w));
        }
    }
    let (mut w, mut b): Weights = ([[0.0; FEATURE_DIM]; 3], [0.0; 3]);
    for block in blocks {
        let (bw, bb) = solve(&rows, &block.columns, block.lambda).ok_or(TrainError::NoFrames)?;
        // Its weights outside its columns are 0: its output is the same on every row.
        let s = fitted_std(&rows, &(bw, bb));
        for k in 0..3 {
            for j in 0..FEATURE_DIM {
                w[k][j] += block.weight * bw[k][j] / s[k];
            }
            b[k] += block.weight * bb[k] / s[k];
        }
    }
    // Scale each axis so its fitted output has the median clip's deviation.
    let fitted_std = fitted_std(&rows, &(w, b));
    let median_std: [f64; 3] = std::array::from_fn(|k| {
        let mut s: Vec<f64> = clip_std.iter().map(|c| c[k]).collect();
        s.sort_by(f64::total_cmp);
        s[s.len() / 2]
    });
    let mut params = Vec::with_capacity(3 * FEATURE_DIM + 3);
    for k in 0..3 {
        params.extend(w[k].iter().map(|v| v / fitted_std[k]));
    }
    params.extend((0..3).map(|k| b[k] / fitted_std[k]));
    let shape = Shape {
        inputs: FEATURE_DIM,
        hidden: 0,
        outputs: 3,
    };
    let net = Mlp::from_params(shape, &params).ok_or(TrainError::NoFrames)?;
    let to_f32 = |a: &[f64]| a.iter().map(|&v| v as f32).collect::<Vec<f32>>();
    Ok(Trained {
        net,
        normalisation: Normalisation {
            input_mean: to_f32(&mean),
            input_std: to_f32(&std),
            output_mean: vec![0.0; 3],
            output_std: to_f32(&median_std),
        },
        epochs_run: 1,
        best_epoch: 1,
        fit_clips: used.iter().map(|c| c.name.clone()).collect(),
        validation_clips: vec![],
    })
}

type Weights = ([[f64; FEATURE_DIM]; 3], [f64; 3]);
/// A training frame: z-normalised features, scaled angles, weight.
type Row = ([f64; FEATURE_DIM], [f64; 3], f64);

/// Per axis, the weighted standard deviation of the readout's output over `rows`.
fn fitted_std(rows: &[Row], (w, b): &Weights) -> [f64; 3] {
    std::array::from_fn(|k| {
        let out =
            |x: &[f64; FEATURE_DIM]| b[k] + (0..FEATURE_DIM).map(|j| w[k][j] * x[j]).sum::<f64>();
        let m: f64 = rows.iter().map(|(x, _, wi)| wi * out(x)).sum();
        let v: f64 = rows
            .iter()
            .map(|(x, _, wi)| wi * (out(x) - m).powi(2))
            .sum();
        v.sqrt().max(1e-9)
    })
}

/// Weighted ridge normal equations, centred so the intercept is not penalised, on the features
/// in `columns` (the others read as 0, so their weights come out 0).
fn solve(rows: &[Row], columns: &std::ops::Range<usize>, lambda: f64) -> Option<Weights> {
    let total: f64 = rows.iter().map(|r| r.2).sum();
    let at = |x: &[f64; FEATURE_DIM], j: usize| if columns.contains(&j) { x[j] } else { 0.0 };
    let mut xm = [0.0; FEATURE_DIM];
    let mut ym = [0.0; 3];
    for (x, y, w) in rows {
        for (j, m) in xm.iter_mut().enumerate() {
            *m += w * at(x, j) / total;
        }
        for k in 0..3 {
            ym[k] += w * y[k] / total;
        }
    }
    let mut a = DMatrix::<f64>::zeros(FEATURE_DIM, FEATURE_DIM);
    let mut c = DMatrix::<f64>::zeros(FEATURE_DIM, 3);
    for (x, y, w) in rows {
        let xc: [f64; FEATURE_DIM] = std::array::from_fn(|j| at(x, j) - xm[j]);
        for i in 0..FEATURE_DIM {
            let wx = w / total * xc[i];
            for (j, xj) in xc.iter().enumerate() {
                a[(i, j)] += wx * xj;
            }
            for k in 0..3 {
                c[(i, k)] += wx * (y[k] - ym[k]);
            }
        }
    }
    for i in 0..FEATURE_DIM {
        a[(i, i)] += lambda.max(1e-12);
    }
    let sol = a.cholesky()?.solve(&c);
    if sol.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let w: [[f64; FEATURE_DIM]; 3] = std::array::from_fn(|k| std::array::from_fn(|j| sol[(j, k)]));
    let b = std::array::from_fn(|k| ym[k] - (0..FEATURE_DIM).map(|j| w[k][j] * xm[j]).sum::<f64>());
    Some((w, b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::file::Model;
    use crate::model::train::{Mode, TrainConfig};
    use rand_chacha::ChaCha8Rng;
    use rand_chacha::rand_core::{Rng, SeedableRng};

    fn noise(rng: &mut ChaCha8Rng) -> f32 {
        ((rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) as f32
    }

    /// A clip whose angles are `angles(features)`, with random features.
    fn clip(
        name: &str,
        n: usize,
        seed: u64,
        angles: impl Fn(&[f32; FEATURE_DIM]) -> [f32; 3],
    ) -> Clip {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let features: Vec<[f32; FEATURE_DIM]> = (0..n)
            .map(|_| std::array::from_fn(|_| noise(&mut rng)))
            .collect();
        let angles = features.iter().map(&angles).collect();
        Clip::synthetic(name, features, angles)
    }

    fn r(a: &[f32], b: &[f32]) -> f64 {
        let n = a.len() as f64;
        let (ma, mb) = (
            a.iter().map(|&v| f64::from(v)).sum::<f64>() / n,
            b.iter().map(|&v| f64::from(v)).sum::<f64>() / n,
        );
        let (mut ab, mut aa, mut bb) = (0.0, 0.0, 0.0);
        for (x, y) in a.iter().zip(b) {
            let (x, y) = (f64::from(*x) - ma, f64::from(*y) - mb);
            ab += x * y;
            aa += x * x;
            bb += y * y;
        }
        ab / (aa * bb).sqrt()
    }

    #[test]
    fn a_linear_relation_is_recovered_and_scaled_to_the_median_clips_motion() {
        let truth = |f: &[f32; FEATURE_DIM]| [3.0 * f[0] - f[5], 2.0 * f[7], -f[41] + 0.5 * f[1]];
        let clips = [
            clip("a", 800, 1, truth),
            clip("b", 600, 2, truth),
            clip("c", 500, 3, truth),
        ];
        let refs: Vec<&Clip> = clips.iter().collect();
        let t = fit(&refs, 1e-9).expect("fit");
        let model = Model::from_trained(
            t,
            &crate::features::FeatureConfig::default(),
            "toy",
            "test",
            TrainConfig::default(),
        );
        let test = clip("test", 400, 9, truth);
        let pred = model.predict(&test.features);
        for k in 0..3 {
            let p: Vec<f32> = pred.iter().map(|a| a[k]).collect();
            let y: Vec<f32> = test.angles.iter().map(|a| a[k]).collect();
            assert!(r(&p, &y) > 0.999_9, "axis {k}: r {}", r(&p, &y));
            // Same relation in every clip: the median clip's deviation is the truth's.
            let ratio = p.iter().map(|v| v * v).sum::<f32>() / y.iter().map(|v| v * v).sum::<f32>();
            assert!(
                (ratio.sqrt() - 1.0).abs() < 0.05,
                "axis {k}: amplitude ratio {ratio}"
            );
        }
    }

    #[test]
    fn a_blend_weighs_each_blocks_readout_and_reads_nothing_outside_its_blocks() {
        // Pitch follows feature 3 (block A) and feature 30 (block B) equally.
        let truth = |f: &[f32; FEATURE_DIM]| [f[3] + f[30], 0.0, 0.0];
        let clips = [clip("a", 900, 1, truth), clip("b", 700, 2, truth)];
        let refs: Vec<&Clip> = clips.iter().collect();
        let block = |columns, weight| Block {
            columns,
            lambda: 1e-6,
            weight,
        };
        let gains = |blocks: &[Block]| {
            let t = fit_blocks(&refs, blocks).expect("fit");
            // Response to a unit step of one raw feature, other features at their means.
            move |j: usize| {
                let n = &t.normalisation;
                let mut x: [f32; FEATURE_DIM] = std::array::from_fn(|_| 0.0);
                x[j] = 1.0 / n.input_std[j];
                let mut y = [0.0f32; 3];
                t.net.forward_one(&x, &mut [], &mut y);
                let mut zero = [0.0f32; 3];
                t.net.forward_one(&[0.0; FEATURE_DIM], &mut [], &mut zero);
                ((y[0] - zero[0]) * n.output_std[0]) as f64
            }
        };
        let a_only = gains(&[block(0..14, 1.0)]);
        assert!(
            a_only(30).abs() < 1e-9,
            "block A read feature 30: {}",
            a_only(30)
        );
        assert!(a_only(3) > 0.1);
        // 0.3 · A + 0.7 · B: each block alone explains half the motion, so the blend's steps
        // are in the ratio of the weights.
        let blend = gains(&[block(14..42, 0.7), block(0..14, 0.3)]);
        let ratio = blend(3) / blend(30);
        assert!((ratio - 0.3 / 0.7).abs() < 0.02, "step ratio {ratio}");
        assert!(
            blend(10).abs() < 0.02 * blend(30),
            "an unrelated feature: {}",
            blend(10)
        );
        let bad = fit_blocks(&refs, &[block(0..0, 1.0)]).expect_err("an empty block");
        assert!(bad.to_string().contains("blend block"), "{bad}");
    }

    #[test]
    fn a_short_quiet_clip_counts_as_much_as_a_long_lively_one() {
        // The long clip nods 10° per unit of feature 0; the short one 0.5° per unit of feature 1.
        let long = clip("long", 4000, 1, |f| [10.0 * f[0], 0.0, 0.0]);
        let short = clip("short", 200, 2, |f| [0.5 * f[1], 0.0, 0.0]);
        let t = fit(&[&long, &short], 1e-3).expect("fit");
        let gain = |j: usize| {
            let mut x = [0.0f32; FEATURE_DIM];
            let mut y = [0.0f32; 3];
            x[j] = 1.0;
            t.net.forward_one(&x, &mut [], &mut y);
            y[0].abs()
        };
        let (g0, g1) = (gain(0), gain(1));
        // Pooled least squares would all but ignore the short clip (g1/g0 ≈ 0.01); balanced
        // over clips and in each clip's own units, both relations weigh alike.
        assert!(g1 / g0 > 0.7 && g1 / g0 < 1.4, "gains {g0} and {g1}");
    }

    #[test]
    fn a_linear_model_survives_its_file_and_runs_frame_by_frame() {
        let c = clip("a", 300, 4, |f| [f[0], f[1], f[2]]);
        let cfg = TrainConfig {
            mode: Mode::Ridge,
            ..TrainConfig::default()
        };
        let t = crate::model::train::train(&[&c], &cfg, &mut |_| {}).expect("train");
        let model = Model::from_trained(
            t,
            &crate::features::FeatureConfig::prosody(),
            "toy",
            "t",
            cfg,
        );
        let dir = tempfile::tempdir().expect("dir");
        let path = dir.path().join("linear.json");
        model.save(&path).expect("save");
        let loaded = Model::load(&path).expect("load");
        assert_eq!(loaded.hidden_units(), 0);
        assert_eq!(loaded.features, crate::features::FeatureConfig::prosody());
        let batch = loaded.predict(&c.features[..5]);
        for (f, want) in c.features[..5].iter().zip(&batch) {
            let got = loaded.predict_one(f, &mut []);
            for k in 0..3 {
                assert!((got[k] - want[k]).abs() < 1e-4);
            }
        }
        assert!(fit(&[&c], f64::NAN).is_err());
    }
}
