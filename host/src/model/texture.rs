//! The pause texture: what the head does while the voice rests.
//!
//! Real heads keep moving when their speaker pauses (in the corpus, their angular speed in
//! non-speech frames is 0.88 of their speed while talking, mean over clips), but a readout of
//! the voice has little to follow once it is quiet, so the neck's goal stands nearly still
//! there. The texture is slow random motion faded in as speech activity falls: per axis, white
//! noise through a critically damped second-order low-pass at [`TextureConfig::hz`], scaled to
//! [`TextureConfig::deg`] standard deviation, weighed by `(1 − s₈₀) · s₁₀₀₀` (speech activity
//! averaged over 80 ms and 1 s): it fills the gaps of talk and dies out over a long silence,
//! where the head comes to rest. It is a motion texture, not a readout: it follows nothing in
//! the voice, which is why it only fills the pauses.
//!
//! Its amplitude is learned when the model is trained ([`fit`]): the one at which the model's
//! stillness ratio on its training clips equals the real motion's there. The noise has a fixed
//! seed, so the same audio gives the same motion in files, live and tests.

use super::Model;
use super::neck::{
    DT_S, NeckConfig, TEXTURE_GATE_FEATURE, TEXTURE_TALK_FEATURE, critically_damped_step,
};
use crate::corpus::{Angles, Clip};
use crate::eval::metrics::{speech_frames, std_dev, stillness_ratio};
use crate::features::FEATURE_DIM;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

/// The noise's seed: one fixed texture, so a clip's motion is reproducible.
const SEED: u64 = 0x6e6f_642d_7465_7874;
/// Lowest and highest corner frequency a model file may ask for, Hz.
pub const HZ_RANGE: std::ops::RangeInclusive<f32> = 0.05..=5.0;
/// Largest standard deviation a model file may ask for, degrees.
pub const MAX_DEG: f32 = 30.0;
/// The corner frequency `nod eval`'s `linear-texture` row uses, Hz, chosen by
/// the former `texture_search`, since removed (README "The pause texture").
pub const DEFAULT_HZ: f32 = 1.0;
/// The stillness [`fit`] aims the bundled models' textures at, as a share of the training
/// heads' stillness ratio: on a new voice the fitted texture overshoots the real stillness
/// (1.0 gave 0.98 against the real 0.95 on the tuning half of the former `tap_search`, since removed), and
/// every degree of motion that follows nothing dilutes what follows the voice; 0.8 is the
/// weakest share tried whose tuning-half stillness is within 25 % of the real (README "The
/// pause texture").
pub const DEFAULT_OF_REAL: f64 = 0.8;
/// The axis [`fit`] leaves still: the pitch is the readout's best-following axis (its nods), and
/// random pitch in the gaps of talk cost it correlation with the real pitch on the tuning half
/// of the former `beat_search`, since removed (README "The pause texture"); turns and tilts carry the texture.
const PITCH: usize = 0;
/// Largest amplitude [`fit`] tries, in units of the training motion's standard deviation.
pub const MAX_SHARE: f32 = 2.0;

/// The texture's settings, stored in the model file's neck.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TextureConfig {
    /// Corner frequency of the low-pass, Hz.
    pub hz: f32,
    /// Standard deviation per axis (pitch, yaw, roll), degrees.
    pub deg: [f32; 3],
    /// Share of the texture kept while talking, 0..=1: 0 fills the pauses only (files made
    /// before the share existed, whose checksums therefore still hold), 1 moves the head by it
    /// throughout talk as well ([`TextureConfig::weight`]).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub talk: f32,
}

fn is_zero(v: &f32) -> bool {
    *v == 0.0
}

impl TextureConfig {
    /// Why the settings cannot be used, if they cannot.
    pub fn check(&self) -> Result<(), String> {
        if !HZ_RANGE.contains(&self.hz) {
            return Err(format!(
                "neck.texture.hz = {} is outside {}..={} Hz",
                self.hz,
                HZ_RANGE.start(),
                HZ_RANGE.end()
            ));
        }
        if let Some(d) = self.deg.iter().find(|d| !(0.0..=MAX_DEG).contains(*d)) {
            return Err(format!(
                "neck.texture.deg has {d}, outside 0..={MAX_DEG} degrees"
            ));
        }
        if !(0.0..=1.0).contains(&self.talk) {
            return Err(format!(
                "neck.texture.talk = {} is outside 0..=1",
                self.talk
            ));
        }
        Ok(())
    }

    /// How much of the texture a frame gets: `s₁₀₀₀ · (1 − (1 − talk) · s₈₀)`, the speech
    /// activity averaged over 1 s and 80 ms. With `talk` 0 it lives in the gaps of talk; with
    /// `talk` 1 throughout talk; either way it dies out over a long silence.
    pub fn weight(&self, features: &[f32; FEATURE_DIM]) -> f32 {
        let recent = features[TEXTURE_GATE_FEATURE].clamp(0.0, 1.0);
        let talk = features[TEXTURE_TALK_FEATURE].clamp(0.0, 1.0);
        talk * (1.0 - (1.0 - self.talk) * recent)
    }
}

/// The texture's state: one frame at a time, no allocation.
#[derive(Debug, Clone)]
pub struct Texture {
    config: TextureConfig,
    /// The low-pass's angular frequency, rad/s.
    w: f32,
    rng: ChaCha8Rng,
    position: [f32; 3],
    velocity: [f32; 3],
    /// Makes the low-pass's output unit variance: for H(s) = ω²/(s + ω)² driven by white noise
    /// of variance 1 per step, the output variance is ω·dt/4.
    unit: f32,
}

impl Texture {
    /// The texture from its first frame (at rest: it grows in over about 1/hz seconds).
    pub fn new(config: TextureConfig) -> Self {
        let w = std::f32::consts::TAU * config.hz;
        Self {
            config,
            w,
            rng: ChaCha8Rng::seed_from_u64(SEED),
            position: [0.0; 3],
            velocity: [0.0; 3],
            unit: (4.0 / (w * DT_S)).sqrt(),
        }
    }

    /// The share of [`Texture::step`]'s offset a frame with `features` gets
    /// ([`TextureConfig::weight`]).
    pub fn weight(&self, features: &[f32; FEATURE_DIM]) -> f32 {
        self.config.weight(features)
    }

    /// The next frame's offset, degrees.
    pub fn step(&mut self) -> Angles {
        for k in 0..3 {
            // Uniform noise of unit variance; the low-pass makes it Gaussian enough.
            let u = (self.rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32;
            let noise = (u - 0.5) * 12f32.sqrt();
            critically_damped_step(&mut self.position[k], &mut self.velocity[k], noise, self.w);
        }
        std::array::from_fn(|k| self.position[k] * self.unit * self.config.deg[k])
    }
}

/// A texture [`fit`] to training clips, and how far it got.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fitted {
    /// The texture.
    pub texture: TextureConfig,
    /// The model's mean stillness ratio on the clips with it.
    pub ratio: f64,
    /// The real motion's there.
    pub real_ratio: f64,
}

/// The texture (on yaw and roll) at which `model`'s neck moves in its training clips' pauses,
/// relative to its speech, `of_real` times as much as the real heads do there (mean stillness ratio over
/// `clips`; 1: as much), at most [`MAX_SHARE`] times the training motion's standard deviation;
/// `None` when the model has no neck, or already moves as much without one.
pub fn fit(model: &Model, clips: &[&Clip], hz: f32, of_real: f64) -> Option<Fitted> {
    let neck = model.neck?;
    let speech: Vec<Vec<bool>> = clips.iter().map(|c| speech_frames(&c.log_energy)).collect();
    let real_ratio = mean_ratio(clips.iter().map(|c| c.angles.as_slice()), &speech)?;
    let raw: Vec<Vec<Angles>> = clips.iter().map(|c| model.predict(&c.features)).collect();
    let std = &model.normalisation.output_std;
    let at = |share: f32| -> Option<Fitted> {
        let texture = TextureConfig {
            hz,
            deg: std::array::from_fn(|k| match k {
                PITCH => 0.0,
                _ => (share * std[k]).min(MAX_DEG),
            }),
            talk: 0.0,
        };
        let cfg = NeckConfig {
            texture: (share > 0.0).then_some(texture),
            ..neck
        };
        // The motion as the model will play it, pitch advance included.
        let moved: Vec<Vec<Angles>> = (clips.iter().zip(&raw))
            .map(|(c, r)| model.smooth(r, &c.features, Some(cfg)))
            .collect();
        let ratio = mean_ratio(moved.iter().map(Vec::as_slice), &speech)?;
        Some(Fitted {
            texture,
            ratio,
            real_ratio,
        })
    };
    let aim = real_ratio * of_real;
    if at(0.0).is_none_or(|f| f.ratio >= aim) {
        return None;
    }
    let (mut lo, mut hi) = (0.0f32, MAX_SHARE);
    let most = at(hi)?;
    if most.ratio <= aim {
        return Some(most);
    }
    for _ in 0..20 {
        let mid = 0.5 * (lo + hi);
        if at(mid).is_some_and(|f| f.ratio < aim) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    at(0.5 * (lo + hi))
}

/// A texture at `hz` kept `talk` of itself while talking ([`TextureConfig::talk`]), on the axes
/// `axes` says, each axis's deviation fitted so that `model` moves on its training `clips` as
/// much as the real heads there: the geometric mean over clips of its standard deviation over
/// theirs is 1 (`nod eval`'s amplitude ratio, per axis), with at most [`MAX_SHARE`] times the
/// training motion's deviation. An axis the readout already moves enough gets none; `None` when
/// the model has no neck or no clip has motion to measure.
pub fn fit_amplitude(
    model: &Model,
    clips: &[&Clip],
    hz: f32,
    talk: f32,
    axes: [bool; 3],
) -> Option<TextureConfig> {
    let neck = model.neck?;
    let raw: Vec<Vec<Angles>> = clips.iter().map(|c| model.predict(&c.features)).collect();
    let real: Vec<[f64; 3]> = clips
        .iter()
        .map(|c| axis_std(&c.angles, &c.valid))
        .collect();
    let ratios = |deg: [f32; 3]| -> Option<[f64; 3]> {
        let texture = TextureConfig { hz, deg, talk };
        let cfg = NeckConfig {
            texture: Some(texture),
            ..neck
        };
        let mut logs = [0.0f64; 3];
        let mut n = 0usize;
        for ((c, r), real) in clips.iter().zip(&raw).zip(&real) {
            if real.iter().any(|s| *s <= 1e-6) {
                continue;
            }
            let sd = axis_std(&model.smooth(r, &c.features, Some(cfg)), &c.valid);
            for k in 0..3 {
                logs[k] += (sd[k].max(1e-9) / real[k]).ln();
            }
            n += 1;
        }
        (n > 0).then(|| logs.map(|l| (l / n as f64).exp()))
    };
    let std = &model.normalisation.output_std;
    let most: [f32; 3] = std::array::from_fn(|k| (MAX_SHARE * std[k]).min(MAX_DEG));
    let none = ratios([0.0; 3])?;
    let full = ratios(most)?;
    let (mut lo, mut hi) = ([0.0f32; 3], most);
    for _ in 0..20 {
        let mid: [f32; 3] = std::array::from_fn(|k| 0.5 * (lo[k] + hi[k]));
        let r = ratios(mid)?;
        for k in 0..3 {
            if r[k] < 1.0 {
                lo[k] = mid[k];
            } else {
                hi[k] = mid[k];
            }
        }
    }
    let deg = std::array::from_fn(|k| match () {
        _ if !axes[k] || none[k] >= 1.0 => 0.0,
        _ if full[k] <= 1.0 => most[k],
        _ => 0.5 * (lo[k] + hi[k]),
    });
    Some(TextureConfig { hz, deg, talk })
}

/// Standard deviation per axis over the valid frames, degrees.
fn axis_std(x: &[Angles], valid: &[bool]) -> [f64; 3] {
    std::array::from_fn(|k| {
        let kept: Vec<f64> = (x.iter().zip(valid))
            .filter(|(_, v)| **v)
            .map(|(a, _)| f64::from(a[k]))
            .collect();
        std_dev(&kept)
    })
}

fn mean_ratio<'a>(tracks: impl Iterator<Item = &'a [Angles]>, speech: &[Vec<bool>]) -> Option<f64> {
    let ratios: Vec<f64> = tracks
        .zip(speech)
        .filter_map(|(x, s)| stillness_ratio(x, s))
        .collect();
    (!ratios.is_empty()).then(|| ratios.iter().sum::<f64>() / ratios.len() as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::{FEATURE_DIM, FeatureConfig};
    use crate::model::neck::{GATE_FEATURE, TEXTURE_GATE_FEATURE, TEXTURE_TALK_FEATURE};
    use crate::model::ridge;

    /// 30 s of 2 s talk and 1 s pause; the features noise but for the speech averages, the
    /// head moving by `head(t, talking)`.
    fn clip(seed: u64, head: impl Fn(f32, bool) -> Angles) -> Clip {
        let n = 3000;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let talking = |i: usize| i % 300 < 200;
        let features: Vec<[f32; FEATURE_DIM]> = (0..n)
            .map(|i| {
                let mut f: [f32; FEATURE_DIM] =
                    std::array::from_fn(|_| (rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32);
                let s = f32::from(u8::from(talking(i)));
                (f[GATE_FEATURE], f[TEXTURE_GATE_FEATURE]) = (s, s);
                f[TEXTURE_TALK_FEATURE] = 1.0;
                f
            })
            .collect();
        let angles = (0..n).map(|i| head(i as f32 * DT_S, talking(i))).collect();
        Clip {
            voiced: (0..n).map(talking).collect(),
            log_energy: (0..n)
                .map(|i| if talking(i) { 0.0 } else { -20.0 })
                .collect(),
            ..Clip::synthetic(&format!("c{seed}"), features, angles)
        }
    }

    fn model(clips: &[&Clip]) -> Model {
        let t = ridge::fit(clips, 1.0).expect("fit");
        let cfg = crate::model::train::TrainConfig {
            mode: crate::model::train::Mode::Ridge,
            ..Default::default()
        };
        Model::from_trained(t, &FeatureConfig::prosody(), "toy", "test", cfg)
            .with_neck(Some(NeckConfig::DEFAULT))
    }

    fn ratio(m: &Model, clips: &[&Clip]) -> f64 {
        let speech: Vec<Vec<bool>> = clips.iter().map(|c| speech_frames(&c.log_energy)).collect();
        let moved: Vec<Vec<Angles>> = clips
            .iter()
            .map(|c| m.predict_smoothed(&c.features))
            .collect();
        mean_ratio(moved.iter().map(Vec::as_slice), &speech).expect("ratio")
    }

    #[test]
    fn the_fitted_texture_moves_the_pauses_as_the_real_heads_do() {
        // Heads that sway at 0.7 Hz whether or not their speaker talks.
        let sway = |t: f32, _| -> Angles {
            let a = (std::f32::consts::TAU * 0.7 * t).sin();
            [3.0 * a, 2.0 * a, a]
        };
        let clips = [clip(1, sway), clip(2, sway)];
        let refs: Vec<&Clip> = clips.iter().collect();
        let m = model(&refs);
        let speech: Vec<Vec<bool>> = refs.iter().map(|c| speech_frames(&c.log_energy)).collect();
        let real = mean_ratio(refs.iter().map(|c| c.angles.as_slice()), &speech).expect("real");
        assert!(real > 0.8, "{real}");
        assert!(ratio(&m, &refs) < 0.5 * real, "the gate stills the pauses");
        let f = fit(&m, &refs, 1.0, 1.0).expect("a texture");
        let t = f.texture;
        assert!(
            t.deg[0] == 0.0 && t.deg[1] > t.deg[2] && t.deg[2] > 0.0,
            "yaw and roll as the heads sway, no pitch: {t:?}"
        );
        let textured = m.clone().with_texture(Some(t));
        let got = ratio(&textured, &refs);
        assert!((got - real).abs() < 0.02 * real, "{got} vs {real}");
        assert!(
            (f.ratio - got).abs() < 1e-9 && f.real_ratio == real,
            "{f:?}"
        );
        // Heads that hold still in pauses need none.
        let still = |t: f32, talking: bool| if talking { sway(t, true) } else { [0.0; 3] };
        let clips = [clip(3, still), clip(4, still)];
        let refs: Vec<&Clip> = clips.iter().collect();
        assert_eq!(fit(&model(&refs), &refs, 1.0, 1.0), None);
        // Nor does a model without a neck.
        assert_eq!(fit(&m.with_neck(None), &refs, 1.0, 1.0), None);
    }

    #[test]
    fn the_amplitude_fit_moves_each_chosen_axis_as_much_as_the_real_heads() {
        // Heads that sway at 0.7 Hz on every axis whether or not their speaker talks, which a
        // readout of noise cannot follow.
        let sway = |t: f32, _| -> Angles {
            let a = (std::f32::consts::TAU * 0.7 * t).sin();
            let b = (std::f32::consts::TAU * 0.45 * t).cos();
            [3.0 * a, 2.0 * b, a - b]
        };
        let clips = [clip(5, sway), clip(6, sway)];
        let refs: Vec<&Clip> = clips.iter().collect();
        let m = model(&refs);
        let t = fit_amplitude(&m, &refs, 0.7, 1.0, [false, true, true]).expect("a texture");
        assert_eq!((t.hz, t.talk, t.deg[0]), (0.7, 1.0, 0.0), "{t:?}");
        assert!(t.deg[1] > 0.5 && t.deg[2] > 0.5, "{t:?}");
        let textured = m.clone().with_texture(Some(t));
        let ratio = |m: &Model, k: usize| -> f64 {
            let logs: f64 = (refs.iter())
                .map(|c| {
                    let sd = axis_std(&m.predict_smoothed(&c.features), &c.valid)[k];
                    (sd / axis_std(&c.angles, &c.valid)[k]).ln()
                })
                .sum();
            (logs / refs.len() as f64).exp()
        };
        for k in 1..3 {
            let got = ratio(&textured, k);
            assert!((got - 1.0).abs() < 0.01, "axis {k}: {got}");
            assert!(ratio(&m, k) < 0.8, "axis {k} needed it");
        }
        assert_eq!(ratio(&textured, 0), ratio(&m, 0), "pitch untouched");
        // No neck, no texture.
        assert_eq!(
            fit_amplitude(&m.with_neck(None), &refs, 0.7, 1.0, [true; 3]),
            None
        );
    }

    fn run(config: TextureConfig, n: usize) -> Vec<Angles> {
        let mut t = Texture::new(config);
        (0..n).map(|_| t.step()).collect()
    }

    #[test]
    fn its_deviation_and_spectrum_are_the_ones_asked_for() {
        let deg = [1.0, 2.0, 0.5];
        for hz in [0.25, 0.5, 1.0] {
            let path = run(TextureConfig { hz, deg, talk: 0.0 }, 200_000);
            for k in 0..3 {
                let x: Vec<f64> = path.iter().map(|a| f64::from(a[k])).collect();
                let m = x.iter().sum::<f64>() / x.len() as f64;
                let sd = (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len() as f64).sqrt();
                let want = f64::from(deg[k]);
                assert!((sd - want).abs() < 0.15 * want, "{hz} Hz axis {k}: sd {sd}");
                // A critically damped low-pass: its mean speed over its deviation grows in
                // proportion to the corner frequency.
                let speed = x.windows(2).map(|w| (w[1] - w[0]).abs()).sum::<f64>()
                    / (x.len() - 1) as f64
                    / f64::from(DT_S);
                let per_hz = speed / sd / f64::from(hz);
                assert!((3.0..7.0).contains(&per_hz), "{hz} Hz axis {k}: {per_hz}");
            }
        }
    }

    #[test]
    fn the_same_settings_give_the_same_motion() {
        let c = TextureConfig {
            hz: 0.5,
            deg: [1.0; 3],
            talk: 0.0,
        };
        assert_eq!(run(c, 500), run(c, 500));
    }

    #[test]
    fn settings_outside_their_range_are_refused() {
        let ok = TextureConfig {
            hz: DEFAULT_HZ,
            deg: [1.0; 3],
            talk: 0.0,
        };
        assert!(ok.check().is_ok());
        for bad in [
            TextureConfig { hz: 0.0, ..ok },
            TextureConfig { hz: f32::NAN, ..ok },
            TextureConfig { hz: 9.0, ..ok },
            TextureConfig {
                deg: [1.0, -1.0, 1.0],
                ..ok
            },
            TextureConfig {
                deg: [1.0, f32::INFINITY, 1.0],
                ..ok
            },
            TextureConfig { talk: 1.5, ..ok },
            TextureConfig { talk: -0.1, ..ok },
        ] {
            assert!(bad.check().is_err(), "{bad:?}");
        }
    }
}
