//! The tapped pitch readout: the pitch read from the voice around each frame (files only).
//!
//! The readout maps one frame's features to the head. For pitch that is too little: people
//! nod on the stressed word and just before it, so the nod at time t is told by the voice of
//! the next half second as much as by the voice up to t. Measured under leave-one-speaker-out
//! (the former `tap_search`, since removed), a pitch readout over the features at several frame offsets (a
//! linear filter over the feature sequence, taps after 0 looking ahead) follows a new voice's
//! pitch better than the frame's readout played ahead ([`super::advance`]) does; yaw and roll
//! are left to the frame's readout (their lookahead did not transfer between speakers).
//!
//! It is fitted as the frame's readout is ([`super::ridge`]): clip-balanced ridge regression on
//! the pitch divided by each clip's deviation, one readout per blend block, each scaled to unit
//! deviation, blended, and scaled so the pitch moves as much as the median clip's. Its inputs
//! are the model's z-normalised features; its output replaces the network's pitch before the
//! neck. A file's audio is all there before the head moves, so the lookahead costs a file no
//! delay; live audio refuses a model that has one ([`crate::live::check_model`]).

use super::fitted::{Normalisation, TrainError};
use super::ridge::Block;
use crate::corpus::{Angles, Clip};
use crate::features::FEATURE_DIM;
use nalgebra::{DMatrix, DVector};

/// The taps of `nod eval`'s `linear-taps` rows and the bundled file model, frames of 10 ms:
/// chosen by the former `tap_search`, since removed, on half of the corpus's speakers (README "The tapped pitch
/// readout").
pub const DEFAULT_FRAMES: [i32; 5] = [-25, 0, 25, 50, 75];
/// The pitch advance that goes with [`DEFAULT_FRAMES`] (after the neck), milliseconds: chosen
/// with them.
pub const DEFAULT_ADVANCE_MS: u32 = 150;
/// Most taps a model may have.
pub const MAX_TAPS: usize = 16;
/// Farthest a tap may reach, frames either way (2 s).
pub const MAX_OFFSET_FRAMES: i32 = 200;
/// Largest magnitude of a tap weight, degrees per deviation of a feature.
pub const MAX_WEIGHT: f32 = 1e6;
/// Smallest per-clip pitch deviation the fit divides by, degrees (as the frame's readout).
const MIN_CLIP_STD_DEG: f64 = 0.05;

/// A pitch readout over feature taps, stored in the model file.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PitchTaps {
    /// The taps' offsets from the frame predicted, frames, ascending (positive: ahead).
    pub frames: Vec<i32>,
    /// Degrees per z-normalised feature, tap by tap (tap k's 42 weights at k·42), then the
    /// bias.
    pub weights: Vec<f32>,
}

impl PitchTaps {
    /// Why the readout cannot be used, if it cannot.
    pub fn check(&self) -> Result<(), String> {
        check_frames(&self.frames)?;
        let want = self.frames.len() * FEATURE_DIM + 1;
        if self.weights.len() != want {
            return Err(format!(
                "pitch_taps.weights has {} values; {} taps need {want}",
                self.weights.len(),
                self.frames.len()
            ));
        }
        if let Some((i, w)) = (self.weights.iter().enumerate())
            .find(|(_, w)| !(-MAX_WEIGHT..=MAX_WEIGHT).contains(*w))
        {
            return Err(format!(
                "pitch_taps.weights[{i}] = {w} is outside ±{MAX_WEIGHT}"
            ));
        }
        Ok(())
    }

    /// Frames of the future it reads (0 if no tap is ahead).
    pub fn lookahead_frames(&self) -> u32 {
        self.frames.last().map_or(0, |&f| f.max(0) as u32)
    }

    /// Replaces the pitch of `out` (one angle triple per frame of `features`) with the
    /// readout's, reading `features` normalised by `norm`; taps past either end read the end
    /// frame.
    pub fn apply(&self, norm: &Normalisation, features: &[[f32; FEATURE_DIM]], out: &mut [Angles]) {
        let z = normalised(norm, features);
        let (bias, w) = self
            .weights
            .split_last()
            .map_or((0.0, &[][..]), |(b, w)| (*b, w));
        for (t, o) in out.iter_mut().enumerate().take(z.len()) {
            let mut pitch = f64::from(bias);
            for (k, &offset) in self.frames.iter().enumerate() {
                let f = &z[tapped(t, offset, z.len())];
                let wk = &w[k * FEATURE_DIM..(k + 1) * FEATURE_DIM];
                pitch += f
                    .iter()
                    .zip(wk)
                    .map(|(x, w)| x * f64::from(*w))
                    .sum::<f64>();
            }
            o[0] = pitch as f32;
        }
    }
}

/// Why `frames` cannot be a readout's taps, if they cannot: 1..=[`MAX_TAPS`] offsets,
/// ascending, each within ±[`MAX_OFFSET_FRAMES`].
pub fn check_frames(frames: &[i32]) -> Result<(), String> {
    if frames.is_empty() || frames.len() > MAX_TAPS {
        return Err(format!(
            "{} taps: a pitch readout has 1 to {MAX_TAPS}",
            frames.len()
        ));
    }
    if let Some(f) = (frames.iter()).find(|f| f.unsigned_abs() > MAX_OFFSET_FRAMES.unsigned_abs()) {
        return Err(format!(
            "a tap at {f} frames is beyond ±{MAX_OFFSET_FRAMES}"
        ));
    }
    if frames.windows(2).any(|w| w[0] >= w[1]) {
        return Err(format!("taps {frames:?} are not strictly ascending"));
    }
    Ok(())
}

/// The frame tap `offset` reads for frame `t` of `n`, held at the ends.
fn tapped(t: usize, offset: i32, n: usize) -> usize {
    (t as i64 + i64::from(offset)).clamp(0, n as i64 - 1) as usize
}

fn normalised(norm: &Normalisation, features: &[[f32; FEATURE_DIM]]) -> Vec<[f64; FEATURE_DIM]> {
    features
        .iter()
        .map(|f| {
            std::array::from_fn(|j| {
                (f64::from(f[j]) - f64::from(norm.input_mean[j])) / f64::from(norm.input_std[j])
            })
        })
        .collect()
}

/// A clip's share of the fit: Gram matrix and cross products with the scaled pitch of its
/// design rows (the taps' features and a 1), each averaged over its valid frames; and its
/// pitch deviation, degrees.
struct ClipSums {
    gram: DMatrix<f64>,
    cross: DVector<f64>,
    std_deg: f64,
}

fn clip_sums(clip: &Clip, frames: &[i32], norm: &Normalisation) -> Option<ClipSums> {
    let z = normalised(norm, &clip.features);
    let valid: Vec<usize> = (0..z.len().min(clip.angles.len()))
        .filter(|&t| clip.valid.get(t) == Some(&true))
        .collect();
    if valid.len() < 2 {
        return None;
    }
    let n = valid.len() as f64;
    let pitch: Vec<f64> = valid
        .iter()
        .map(|&t| f64::from(clip.angles[t][0]))
        .collect();
    let m = pitch.iter().sum::<f64>() / n;
    let std_deg = (pitch.iter().map(|p| (p - m).powi(2)).sum::<f64>() / n)
        .sqrt()
        .max(MIN_CLIP_STD_DEG);
    let d = frames.len() * FEATURE_DIM + 1;
    let x = DMatrix::from_fn(valid.len(), d, |i, j| {
        if j + 1 == d {
            1.0
        } else {
            z[tapped(valid[i], frames[j / FEATURE_DIM], z.len())][j % FEATURE_DIM]
        }
    });
    let y = DVector::from_iterator(valid.len(), pitch.iter().map(|p| p / std_deg));
    Some(ClipSums {
        gram: x.tr_mul(&x) / n,
        cross: x.tr_mul(&y) / n,
        std_deg,
    })
}

/// Fits a pitch readout over the taps `frames` on the valid frames of `clips`, one ridge
/// readout per block of `blocks` (their columns taken at every tap), on features normalised by
/// `norm` (the frame readout's own).
pub fn fit(
    clips: &[&Clip],
    frames: &[i32],
    norm: &Normalisation,
    blocks: &[Block],
) -> Result<PitchTaps, TrainError> {
    check_frames(frames).map_err(|_| TrainError::Setting {
        key: "pitch taps",
        value: frames.len() as f64,
        allowed: "1 to 16 ascending offsets within ±200 frames",
    })?;
    let sums: Vec<ClipSums> = clips
        .iter()
        .filter_map(|c| clip_sums(c, frames, norm))
        .collect();
    if sums.is_empty() {
        return Err(TrainError::NoFrames);
    }
    let d = frames.len() * FEATURE_DIM + 1;
    // Every clip weighs the same.
    let c = sums.len() as f64;
    let gram = sums
        .iter()
        .fold(DMatrix::zeros(d, d), |g, s| g + &s.gram / c);
    let cross = sums.iter().fold(DVector::zeros(d), |x, s| x + &s.cross / c);
    let output_std = |w: &DVector<f64>| {
        // The design's last column is the constant 1, so its row of the Gram holds the means.
        let mean: f64 = (0..d).map(|j| gram[(d - 1, j)] * w[j]).sum();
        (w.dot(&(&gram * w)) - mean * mean).max(1e-12).sqrt()
    };
    let mut blended = DVector::zeros(d);
    for block in blocks {
        let cols: Vec<usize> = (0..frames.len())
            .flat_map(|k| block.columns.clone().map(move |j| k * FEATURE_DIM + j))
            .chain([d - 1])
            .collect();
        let bias = cols.len() - 1;
        let a = DMatrix::from_fn(cols.len(), cols.len(), |i, j| {
            gram[(cols[i], cols[j])]
                + if i == j && i != bias {
                    block.lambda
                } else {
                    0.0
                }
        });
        let b = DVector::from_fn(cols.len(), |i, _| cross[cols[i]]);
        let solved = a.cholesky().ok_or(TrainError::NoFrames)?.solve(&b);
        let mut w = DVector::zeros(d);
        for (i, &j) in cols.iter().enumerate() {
            w[j] = solved[i];
        }
        blended += &w * (block.weight / output_std(&w));
    }
    let mut stds: Vec<f64> = sums.iter().map(|s| s.std_deg).collect();
    stds.sort_by(f64::total_cmp);
    let scale = stds[stds.len() / 2] / output_std(&blended);
    let taps = PitchTaps {
        frames: frames.to_vec(),
        weights: blended.iter().map(|w| (w * scale) as f32).collect(),
    };
    taps.check().map_err(|_| TrainError::Diverged {
        epoch: 1,
        loss: f64::NAN,
    })?;
    Ok(taps)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_chacha::ChaCha8Rng;
    use rand_chacha::rand_core::{Rng, SeedableRng};

    fn unit() -> Normalisation {
        Normalisation {
            input_mean: vec![0.0; FEATURE_DIM],
            input_std: vec![1.0; FEATURE_DIM],
            output_mean: vec![0.0; 3],
            output_std: vec![1.0; 3],
        }
    }

    /// Smooth random features; the head's pitch is `gain` × feature 5 twenty frames ahead.
    fn clip(seed: u64, gain: f32) -> Clip {
        let n = 2000;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut state = [0.0f32; FEATURE_DIM];
        let features: Vec<[f32; FEATURE_DIM]> = (0..n)
            .map(|_| {
                for s in &mut state {
                    let noise = (rng.next_u32() >> 8) as f32 / (1u32 << 23) as f32 - 1.0;
                    *s = 0.9 * *s + noise;
                }
                state
            })
            .collect();
        let angles = (0..n)
            .map(|t| [gain * features[(t + 20).min(n - 1)][5], 0.0, 0.0])
            .collect();
        Clip::synthetic(&format!("c{seed}"), features, angles)
    }

    fn one_block(lambda: f64) -> Vec<Block> {
        vec![Block {
            columns: 0..FEATURE_DIM,
            lambda,
            weight: 1.0,
        }]
    }

    #[test]
    fn a_tap_ahead_reads_the_future_frame_and_the_ends_hold() {
        let mut weights = vec![0.0; 2 * FEATURE_DIM + 1];
        weights[FEATURE_DIM + 3] = 2.0; // tap 1 (+2 frames), feature 3
        weights[2 * FEATURE_DIM] = 0.5; // bias
        let taps = PitchTaps {
            frames: vec![-1, 2],
            weights,
        };
        taps.check().expect("valid");
        assert_eq!(taps.lookahead_frames(), 2);
        let features: Vec<[f32; FEATURE_DIM]> = (0..6)
            .map(|t| std::array::from_fn(|j| if j == 3 { t as f32 } else { 9.0 }))
            .collect();
        let mut out = vec![[7.0, 8.0, 9.0]; 6];
        taps.apply(&unit(), &features, &mut out);
        for (t, o) in out.iter().enumerate() {
            assert_eq!(o[0], 0.5 + 2.0 * (t + 2).min(5) as f32, "frame {t}");
            assert_eq!(o[1..], [8.0, 9.0], "yaw and roll untouched");
        }
    }

    #[test]
    fn the_fit_finds_the_future_that_tells_the_pitch() {
        let clips = [clip(1, 2.0), clip(2, 3.0), clip(3, 1.0)];
        let refs: Vec<&Clip> = clips.iter().collect();
        let taps = fit(&refs, &[0, 20], &unit(), &one_block(1e-3)).expect("fit");
        let w = |tap: usize, j: usize| taps.weights[tap * FEATURE_DIM + j];
        // The weight sits on feature 5 at the tap 20 frames ahead, nowhere else to speak of.
        let biggest = (0..2 * FEATURE_DIM)
            .map(|i| (i, taps.weights[i].abs()))
            .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        assert_eq!(biggest.0, FEATURE_DIM + 5, "{:?}", &taps.weights);
        assert!(
            w(0, 5).abs() < 0.05 * w(1, 5).abs(),
            "{} vs {}",
            w(0, 5),
            w(1, 5)
        );
        // Scaled to the median clip's deviation: the prediction moves as clip 1 (gain 2) does.
        let test = clip(4, 2.0);
        let mut out = vec![[0.0; 3]; test.features.len()];
        taps.apply(&unit(), &test.features, &mut out);
        let (p, y): (Vec<f64>, Vec<f64>) = out[..1900]
            .iter()
            .zip(&test.angles)
            .map(|(o, a)| (f64::from(o[0]), f64::from(a[0])))
            .unzip();
        let sd = |x: &[f64]| {
            let m = x.iter().sum::<f64>() / x.len() as f64;
            (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len() as f64).sqrt()
        };
        assert!(
            (sd(&p) / sd(&y) - 1.0).abs() < 0.05,
            "{} vs {}",
            sd(&p),
            sd(&y)
        );
        // A readout of the frame alone cannot see it coming.
        let now = fit(&refs, &[0], &unit(), &one_block(1e-3)).expect("fit");
        assert!(now.weights[5].abs() < w(1, 5).abs());
    }

    #[test]
    fn bad_taps_and_weights_are_refused() {
        for (frames, why) in [
            (vec![], "0 taps"),
            (vec![0; 17], "17 taps"),
            (vec![0, 201], "beyond ±200"),
            (vec![10, 0], "not strictly ascending"),
            (vec![0, 0], "not strictly ascending"),
        ] {
            let e = check_frames(&frames).expect_err("refused");
            assert!(e.contains(why), "{frames:?}: {e}");
        }
        let mut taps = PitchTaps {
            frames: vec![0],
            weights: vec![0.0; FEATURE_DIM],
        };
        assert!(taps.check().expect_err("short").contains("1 taps need 43"));
        taps.weights.push(f32::NAN);
        assert!(
            taps.check()
                .expect_err("nan")
                .contains("pitch_taps.weights[42] = NaN")
        );
        let refs: Vec<&Clip> = vec![];
        assert!(matches!(
            fit(&refs, &[0], &unit(), &one_block(1.0)),
            Err(TrainError::NoFrames)
        ));
    }
}
