//! The neck: how a model's frame-wise output becomes motion a head could make.
//!
//! A readout of the voice is right on average and wrong in detail: it wiggles at the syllable
//! rate, and it keeps moving through pauses because the voice's summaries change there too.
//! Heads do neither: a neck is a mass on a spring and damper (Sakai et al. 2017 drive an
//! android's neck with exactly this), and people hold still when they stop talking. So the
//! model's output goes through two causal stages, per axis, at 100 Hz:
//!
//! 1. **speech gate**: the deviation from the model's rest pose (its output mean) is scaled by
//!    `pause_gain + (1 − pause_gain) · s`, where `s` is the prosody bank's 200 ms average of
//!    speech activity (feature [`GATE_FEATURE`]): full motion while talking, `pause_gain` of it
//!    in pauses, with the bank's own 200 ms ease in between;
//! 2. **pause texture** (if the model has one, [`super::texture`]): slow random motion added
//!    to the goal in proportion to `(1 − s₈₀) · s₁₀₀₀`, the speech activity averaged over 80 ms
//!    ([`TEXTURE_GATE_FEATURE`]) and over 1 s ([`TEXTURE_TALK_FEATURE`]): the head keeps moving
//!    in the gaps of talk as real heads do, and comes to rest in a long silence;
//! 3. **spring-damper**: a critically damped second-order low-pass with natural frequency
//!    `natural_hz` (semi-implicit Euler at 100 Hz, exact enough below 5 Hz): it passes nods
//!    and turns, removes the jitter, and never overshoots a step.
//!
//! Settings and what they were chosen on: README "The default model".

use super::texture::{Texture, TextureConfig};
use crate::corpus::Angles;
use crate::features::FEATURE_DIM;
use crate::features::prosody::{BLEND_STATICS, N_SIGNALS, TIME_CONSTANTS_FRAMES};

/// Feature index of the prosody bank's speech activity averaged over 20 frames (200 ms), on
/// both front ends that hold the bank (the blend keeps the bank's features past its statics in
/// place).
pub const GATE_FEATURE: usize = 3 * N_SIGNALS + 2;
const _: () = assert!(
    TIME_CONSTANTS_FRAMES[3] == 20.0 && GATE_FEATURE < FEATURE_DIM && GATE_FEATURE >= BLEND_STATICS
);

/// Feature index of the prosody bank's speech activity averaged over 8 frames (80 ms): the
/// texture's fade, quicker than the gate's so that it fills pauses and stays out of speech.
pub const TEXTURE_GATE_FEATURE: usize = 2 * N_SIGNALS + 2;
/// Feature index of the speech activity averaged over 100 frames (1 s): the texture lives in
/// the gaps of talk and dies out over a long silence, where a head comes to rest.
pub const TEXTURE_TALK_FEATURE: usize = 5 * N_SIGNALS + 2;
const _: () = assert!(
    TIME_CONSTANTS_FRAMES[2] == 8.0
        && TIME_CONSTANTS_FRAMES[5] == 100.0
        && TEXTURE_GATE_FEATURE >= BLEND_STATICS
        && TEXTURE_TALK_FEATURE < FEATURE_DIM
);

/// Seconds per frame.
pub(super) const DT_S: f32 = 0.01;

/// One 100 Hz step of a critically damped second-order low-pass of angular frequency `w`
/// (rad/s) towards `goal`, semi-implicit Euler: the neck's spring-damper, and the pause
/// texture's noise filter.
pub(super) fn critically_damped_step(position: &mut f32, velocity: &mut f32, goal: f32, w: f32) {
    let accel = w * w * (goal - *position) - 2.0 * w * *velocity;
    *velocity += accel * DT_S;
    *position += *velocity * DT_S;
}

/// Lowest and highest natural frequency a model file may ask for, Hz (below 0.1 Hz the head
/// would never arrive; above 10 Hz the Euler step is no longer a filter at 100 Hz).
pub const NATURAL_HZ_RANGE: std::ops::RangeInclusive<f32> = 0.1..=10.0;

/// The neck's settings, stored in the model file.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NeckConfig {
    /// Natural frequency of the spring-damper, Hz.
    pub natural_hz: f32,
    /// Share of the motion kept in pauses (0 = still, 1 = no gate).
    pub pause_gain: f32,
    /// The motion texture faded in as speech stops; absent in files made before it, whose
    /// checksums therefore still hold.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub texture: Option<TextureConfig>,
    /// Share of the readout's motion kept per axis (pitch, yaw, roll), 0..=2; absent: all of it
    /// (files made before it). The voice leads the nods far better than the turns and tilts,
    /// and one readout driving three joints moves them in lockstep, so the nested selection may
    /// give yaw and roll less of it and more texture (README "Axes like a person's").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub readout: Option<[f32; 3]>,
}

impl NeckConfig {
    /// nod's default neck, chosen with the former `model_search`, since removed, on half
    /// of the corpus's speakers (README "The default model").
    pub const DEFAULT: Self = Self {
        natural_hz: 3.0,
        pause_gain: 0.2,
        texture: None,
        readout: None,
    };

    /// Why the settings cannot be used, if they cannot.
    pub fn check(&self) -> Result<(), String> {
        if !NATURAL_HZ_RANGE.contains(&self.natural_hz) {
            return Err(format!(
                "neck.natural_hz = {} is outside {}..={} Hz",
                self.natural_hz,
                NATURAL_HZ_RANGE.start(),
                NATURAL_HZ_RANGE.end()
            ));
        }
        if !(0.0..=1.0).contains(&self.pause_gain) {
            return Err(format!(
                "neck.pause_gain = {} is outside 0..=1",
                self.pause_gain
            ));
        }
        if let Some(r) = self
            .readout
            .iter()
            .flatten()
            .find(|r| !(0.0..=2.0).contains(*r))
        {
            return Err(format!("neck.readout has {r}, outside 0..=2"));
        }
        self.texture.as_ref().map_or(Ok(()), TextureConfig::check)
    }
}

/// The neck's state: one frame in, one frame out, no allocation.
#[derive(Debug, Clone)]
pub struct Neck {
    config: NeckConfig,
    rest: Angles,
    position: Option<Angles>,
    velocity: Angles,
    /// Boxed: the generator's block buffer would make every neck (and the live engine that
    /// holds one) a few hundred bytes larger; allocated once, when the neck is made.
    texture: Option<Box<Texture>>,
}

impl Neck {
    /// A neck whose rest pose is `rest` (the model's output mean). It starts still at its
    /// first goal: starting at rest would swing it there during the leading silence (a
    /// readout's output in silence is not its mean), which is motion in a pause; getting the
    /// head from where it is to the first goal is the shaper's ease-in's job.
    pub fn new(config: NeckConfig, rest: Angles) -> Self {
        Self {
            config,
            rest,
            position: None,
            velocity: [0.0; 3],
            texture: config.texture.map(|t| Box::new(Texture::new(t))),
        }
    }

    /// The next frame: the model's output for it and the frame's features.
    pub fn step(&mut self, target: Angles, features: &[f32; FEATURE_DIM]) -> Angles {
        let speech = features[GATE_FEATURE].clamp(0.0, 1.0);
        let gain = self.config.pause_gain + (1.0 - self.config.pause_gain) * speech;
        let (texture, weight) =
            (self.texture.as_mut()).map_or(([0.0; 3], 0.0), |t| (t.step(), t.weight(features)));
        let readout = self.config.readout.unwrap_or([1.0; 3]);
        let goal: Angles = std::array::from_fn(|k| {
            self.rest[k] + gain * readout[k] * (target[k] - self.rest[k]) + weight * texture[k]
        });
        let Some(p) = self.position.as_mut() else {
            self.position = Some(goal);
            return goal;
        };
        let w = std::f32::consts::TAU * self.config.natural_hz;
        for k in 0..3 {
            critically_damped_step(&mut p[k], &mut self.velocity[k], goal[k], w);
        }
        *p
    }

    /// The neck over a whole prediction.
    pub fn apply(
        config: NeckConfig,
        rest: Angles,
        targets: &[Angles],
        features: &[[f32; FEATURE_DIM]],
    ) -> Vec<Angles> {
        let mut neck = Self::new(config, rest);
        targets
            .iter()
            .zip(features)
            .map(|(t, f)| neck.step(*t, f))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn speaking(on: bool) -> [f32; FEATURE_DIM] {
        let mut f = [0.0; FEATURE_DIM];
        f[GATE_FEATURE] = if on { 1.0 } else { 0.0 };
        f[TEXTURE_GATE_FEATURE] = f[GATE_FEATURE];
        // Talk within the last second: pauses are gaps in talk, where the texture lives.
        f[TEXTURE_TALK_FEATURE] = 1.0;
        f
    }

    #[test]
    fn the_texture_moves_the_head_in_pauses_only() {
        let texture = TextureConfig {
            hz: 0.5,
            deg: [2.0, 1.0, 0.5],
            talk: 0.0,
        };
        let with = NeckConfig {
            texture: Some(texture),
            ..NeckConfig::DEFAULT
        };
        let run = |cfg: NeckConfig, on: bool| -> Vec<Angles> {
            let mut neck = Neck::new(cfg, [1.0, 2.0, 3.0]);
            (0..60_000)
                .map(|_| neck.step([4.0, 5.0, 6.0], &speaking(on)))
                .collect()
        };
        // While talking the texture is faded out entirely: the same motion as without it.
        assert_eq!(run(with, true), run(NeckConfig::DEFAULT, true));
        // In a pause the head wanders around the gate's pose by about the texture's deviation
        // (the 3 Hz neck passes a 0.5 Hz texture nearly whole).
        let quiet = run(with, false);
        let still = run(NeckConfig::DEFAULT, false)[59_999];
        for k in 0..3 {
            let x: Vec<f64> = quiet.iter().map(|a| f64::from(a[k])).collect();
            let m = x.iter().sum::<f64>() / x.len() as f64;
            let sd = (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len() as f64).sqrt();
            let want = f64::from(texture.deg[k]);
            assert!((sd - want).abs() < 0.2 * want, "axis {k}: sd {sd}");
            assert!(
                (m - f64::from(still[k])).abs() < 0.3 * want,
                "axis {k}: mean {m}"
            );
        }
        // After a second and more of silence the texture has died out with the talk.
        let mut silence = speaking(false);
        silence[TEXTURE_TALK_FEATURE] = 0.0;
        let mut neck = Neck::new(with, [1.0, 2.0, 3.0]);
        let path: Vec<Angles> = (0..1000)
            .map(|_| neck.step([4.0, 5.0, 6.0], &silence))
            .collect();
        assert!(
            path.windows(2).all(|w| w[0] == w[1]),
            "still in a long silence"
        );
    }

    /// Standard deviation of each axis of `x`.
    fn axis_sd(x: &[Angles]) -> [f64; 3] {
        std::array::from_fn(|k| {
            let n = x.len() as f64;
            let m = x.iter().map(|a| f64::from(a[k])).sum::<f64>() / n;
            (x.iter().map(|a| (f64::from(a[k]) - m).powi(2)).sum::<f64>() / n).sqrt()
        })
    }

    #[test]
    fn a_texture_kept_in_talk_moves_the_head_while_talking_too() {
        let texture = TextureConfig {
            hz: 0.5,
            deg: [2.0, 1.0, 0.5],
            talk: 1.0,
        };
        let with = NeckConfig {
            texture: Some(texture),
            ..NeckConfig::DEFAULT
        };
        let mut neck = Neck::new(with, [0.0; 3]);
        let talking: Vec<Angles> = (0..60_000)
            .map(|_| neck.step([0.0; 3], &speaking(true)))
            .collect();
        let sd = axis_sd(&talking);
        for (k, (got, want)) in sd.iter().zip(texture.deg).enumerate() {
            let want = f64::from(want);
            assert!((got - want).abs() < 0.2 * want, "axis {k}: sd {got}");
        }
        // Half of it kept: half the deviation while talking, all of it in a pause.
        let half = NeckConfig {
            texture: Some(TextureConfig {
                talk: 0.5,
                ..texture
            }),
            ..NeckConfig::DEFAULT
        };
        let mut neck = Neck::new(half, [0.0; 3]);
        let talking: Vec<Angles> = (0..60_000)
            .map(|_| neck.step([0.0; 3], &speaking(true)))
            .collect();
        let got = axis_sd(&talking);
        for k in 0..3 {
            assert!(
                (got[k] / sd[k] - 0.5).abs() < 0.02,
                "axis {k}: {}",
                got[k] / sd[k]
            );
        }
    }

    #[test]
    fn the_readout_share_scales_each_axis_motion_about_the_rest_pose() {
        let shared = NeckConfig {
            readout: Some([1.0, 0.5, 0.0]),
            ..NeckConfig::DEFAULT
        };
        let rest = [1.0, 2.0, 3.0];
        let mut neck = Neck::new(shared, rest);
        let mut last = [0.0; 3];
        for _ in 0..500 {
            last = neck.step([5.0, 6.0, 7.0], &speaking(true));
        }
        let want = [5.0, 4.0, 3.0];
        for k in 0..3 {
            assert!((last[k] - want[k]).abs() < 1e-3, "axis {k}: {last:?}");
        }
    }

    #[test]
    fn a_step_is_followed_without_overshoot_and_settles() {
        let cfg = NeckConfig {
            natural_hz: 1.5,
            ..NeckConfig::DEFAULT
        };
        let mut neck = Neck::new(cfg, [0.0; 3]);
        neck.step([0.0; 3], &speaking(true));
        let path: Vec<f32> = (0..300)
            .map(|_| neck.step([10.0, 0.0, 0.0], &speaking(true))[0])
            .collect();
        assert!(path.windows(2).all(|w| w[1] >= w[0] - 1e-4), "monotonic");
        assert!(path.iter().all(|&p| p <= 10.0 + 1e-3), "no overshoot");
        assert!(path[299] > 9.9, "settles: {}", path[299]);
        // The 10-90 % rise of a critically damped 1.5 Hz neck takes about 0.36 s.
        let rise = path.iter().position(|&p| p > 9.0).expect("rises")
            - path.iter().position(|&p| p > 1.0).expect("starts");
        assert!((25..50).contains(&rise), "{rise} frames");
    }

    #[test]
    fn it_starts_still_at_its_first_goal() {
        let mut neck = Neck::new(NeckConfig::DEFAULT, [1.0, 2.0, 3.0]);
        let first = neck.step([20.0, -20.0, 10.0], &speaking(true));
        assert_eq!(first, [20.0, -20.0, 10.0]);
        assert_eq!(neck.step([20.0, -20.0, 10.0], &speaking(true)), first);
    }

    #[test]
    fn pauses_keep_only_the_pause_gain_of_the_motion() {
        let cfg = NeckConfig {
            natural_hz: 5.0,
            ..NeckConfig::DEFAULT
        };
        let rest = [1.0, 2.0, 3.0];
        let target = [11.0, 2.0, -7.0];
        let settle = |on: bool| {
            let mut neck = Neck::new(cfg, rest);
            (0..400).map(|_| neck.step(target, &speaking(on))).last()
        };
        let quiet = settle(false).expect("frames");
        let talk = settle(true).expect("frames");
        assert!(
            (quiet[0] - 3.0).abs() < 1e-2 && (quiet[2] - 1.0).abs() < 1e-2,
            "{quiet:?}"
        );
        assert!(
            (talk[0] - 11.0).abs() < 1e-2 && (talk[2] + 7.0).abs() < 1e-2,
            "{talk:?}"
        );
    }

    #[test]
    fn settings_outside_their_range_are_refused() {
        assert!(NeckConfig::DEFAULT.check().is_ok());
        for (natural_hz, pause_gain) in [
            (0.0, 0.2),
            (f32::NAN, 0.2),
            (50.0, 0.2),
            (1.0, -0.1),
            (1.0, 1.5),
        ] {
            let c = NeckConfig {
                natural_hz,
                pause_gain,
                texture: None,
                readout: None,
            };
            assert!(c.check().is_err(), "{c:?}");
        }
        for readout in [[1.0, -0.1, 1.0], [1.0, 1.0, 2.5], [f32::NAN, 1.0, 1.0]] {
            let c = NeckConfig {
                readout: Some(readout),
                ..NeckConfig::DEFAULT
            };
            assert!(c.check().is_err(), "{c:?}");
        }
    }
}
