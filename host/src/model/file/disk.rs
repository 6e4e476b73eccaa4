//! The model file on disk: its JSON form, writing it, and reading it back with every field
//! checked (shapes, finiteness, ranges, with checked arithmetic) before a model is used.

use super::{
    FORMAT, MAX_HIDDEN_UNITS, MAX_OUTPUT_DEG, MAX_PARAMETER, MIN_INPUT_STD, Model, Provenance,
    VERSION,
};
use crate::features::{FEATURE_DIM, FeatureConfig};
use crate::model::accent::AccentConfig;
use crate::model::advance;
use crate::model::envelope::{
    ModelError, parse_envelope, read_text, verify_checksum, with_checksum,
};
use crate::model::mlp::{Mlp, Shape};
use crate::model::neck::NeckConfig;
use crate::model::taps::PitchTaps;
use crate::model::train::Normalisation;
use std::path::Path;

/// The hidden layer's activation as the file names it: none for a linear readout.
fn hidden_activation(hidden: usize) -> &'static str {
    if hidden == 0 { "none" } else { "tanh" }
}

#[derive(serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Architecture {
    inputs: usize,
    hidden: usize,
    outputs: usize,
    hidden_activation: String,
    output_activation: String,
}

#[derive(serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct FileV2 {
    format: String,
    version: u32,
    features: FeatureConfig,
    normalisation: Normalisation,
    architecture: Architecture,
    weights: Vec<f32>,
    /// Read and checked on the raw JSON before this struct exists; written by `with_checksum`.
    #[serde(default, skip_serializing, rename = "checksum_crc64")]
    _checksum_crc64: String,
    training: Provenance,
    evaluation: Option<serde_json::Value>,
    /// Absent in files without a neck (the paper's network), so their checksums still hold.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    neck: Option<NeckConfig>,
    /// Absent when 0 (files from before it, the paper's network), so their checksums still hold.
    #[serde(default, skip_serializing_if = "is_zero")]
    pitch_advance_ms: u32,
    /// Absent in files without one, so their checksums still hold.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pitch_taps: Option<PitchTaps>,
    /// Absent in files without accents, so their checksums still hold.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    accent: Option<AccentConfig>,
}

fn is_zero(ms: &u32) -> bool {
    *ms == 0
}

/// The first of `values` outside `range` (or not finite), with its index.
fn first_outside(values: &[f32], range: std::ops::RangeInclusive<f32>) -> Option<(usize, f32)> {
    values
        .iter()
        .copied()
        .enumerate()
        .find(|(_, v)| !range.contains(v))
}

impl Model {
    /// Writes the model atomically (a temporary file renamed into place).
    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        let io = |error| ModelError::Io {
            path: path.to_path_buf(),
            error,
        };
        let weights: Vec<f32> = self.net.params().iter().map(|&v| v as f32).collect();
        let shape = self.net.shape();
        let file = FileV2 {
            format: FORMAT.to_string(),
            version: VERSION,
            features: self.features.clone(),
            normalisation: self.normalisation.clone(),
            architecture: Architecture {
                inputs: shape.inputs,
                hidden: shape.hidden,
                outputs: shape.outputs,
                hidden_activation: hidden_activation(shape.hidden).into(),
                output_activation: "linear".into(),
            },
            weights,
            _checksum_crc64: String::new(),
            training: self.training.clone(),
            evaluation: self.evaluation.clone(),
            neck: self.neck,
            pitch_advance_ms: self.pitch_advance_ms,
            pitch_taps: self.pitch_taps.clone(),
            accent: self.accent,
        };
        let text = with_checksum(&file).map_err(|e| io(std::io::Error::other(e)))?;
        crate::files::AtomicFile::write_whole(path, text.as_bytes()).map_err(|e| io(e.error))?;
        Ok(())
    }

    /// Reads and checks a model file.
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        Self::from_json(&read_text(path)?, path)
    }

    /// Parses and checks model JSON (`path` only names it in errors).
    pub fn from_json(text: &str, path: &Path) -> Result<Self, ModelError> {
        let owned = || path.to_path_buf();
        let value = parse_envelope(text, path, FORMAT, VERSION)?;
        let checksum = verify_checksum(&value, path);
        let file: FileV2 = serde_json::from_value(value).map_err(|e| ModelError::Parse {
            path: owned(),
            detail: e.to_string(),
        })?;
        checksum?;
        let invalid = |detail: String| ModelError::Invalid {
            path: owned(),
            detail,
        };
        let a = &file.architecture;
        if a.inputs != FEATURE_DIM || a.outputs != 3 || a.hidden > MAX_HIDDEN_UNITS {
            return Err(invalid(format!(
                "architecture {}-{}-{} is not 42-H-3 with H ≤ {MAX_HIDDEN_UNITS}",
                a.inputs, a.hidden, a.outputs
            )));
        }
        if a.hidden_activation != hidden_activation(a.hidden) || a.output_activation != "linear" {
            return Err(invalid(format!(
                "activations {}/{} are not {}/linear",
                a.hidden_activation,
                a.output_activation,
                hidden_activation(a.hidden)
            )));
        }
        let shape = Shape {
            inputs: a.inputs,
            hidden: a.hidden,
            outputs: a.outputs,
        };
        let params = shape
            .checked_params()
            .ok_or_else(|| invalid(format!("a 42-{}-3 network is too large", a.hidden)))?;
        if file.weights.len() != params {
            return Err(invalid(format!(
                "{} weights, a 42-{}-3 network has {params}",
                file.weights.len(),
                a.hidden,
            )));
        }
        if let Some((i, w)) = first_outside(&file.weights, -MAX_PARAMETER..=MAX_PARAMETER) {
            return Err(invalid(format!(
                "weight {i} is {w}, outside ±{MAX_PARAMETER}"
            )));
        }
        let n = &file.normalisation;
        let sizes = [
            ("input_mean", n.input_mean.len(), FEATURE_DIM),
            ("input_std", n.input_std.len(), FEATURE_DIM),
            ("output_mean", n.output_mean.len(), 3),
            ("output_std", n.output_std.len(), 3),
        ];
        if let Some((name, len, want)) = sizes.iter().find(|(_, len, want)| len != want) {
            return Err(invalid(format!(
                "normalisation.{name} has {len} values, not {want}"
            )));
        }
        let ranges = [
            ("input_mean", &n.input_mean, -MAX_PARAMETER..=MAX_PARAMETER),
            ("input_std", &n.input_std, MIN_INPUT_STD..=MAX_PARAMETER),
            (
                "output_mean",
                &n.output_mean,
                -MAX_OUTPUT_DEG..=MAX_OUTPUT_DEG,
            ),
            (
                "output_std",
                &n.output_std,
                f32::MIN_POSITIVE..=MAX_OUTPUT_DEG,
            ),
        ];
        for (name, values, range) in ranges {
            if let Some((i, v)) = first_outside(values, range.clone()) {
                return Err(invalid(format!(
                    "normalisation.{name}[{i}] = {v} is outside {}..={}",
                    range.start(),
                    range.end()
                )));
            }
        }
        file.features
            .validate()
            .map_err(|e| invalid(format!("feature configuration: {e}")))?;
        let params: Vec<f64> = file.weights.iter().map(|&w| f64::from(w)).collect();
        let net = Mlp::from_params(shape, &params)
            .ok_or_else(|| invalid("weights do not fit the shape".into()))?;
        if let Some(neck) = &file.neck {
            neck.check().map_err(invalid)?;
            if !file.features.front_end.has_bank() {
                return Err(invalid(
                    "a neck needs the prosody or blend front end (its speech activity drives \
                     the gate)"
                        .into(),
                ));
            }
        }
        advance::check(file.pitch_advance_ms)
            .map_err(|e| invalid(format!("pitch_advance_ms: {e}")))?;
        if let Some(t) = &file.pitch_taps {
            t.check().map_err(|e| invalid(format!("pitch_taps: {e}")))?;
        }
        if let Some(a) = &file.accent {
            (a.check_on(file.features.front_end)).map_err(|e| invalid(format!("accent: {e}")))?;
        }
        Ok(Self {
            features: file.features,
            normalisation: file.normalisation,
            net,
            training: file.training,
            evaluation: file.evaluation,
            neck: file.neck,
            pitch_advance_ms: file.pitch_advance_ms,
            pitch_taps: file.pitch_taps,
            accent: file.accent,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Bundled;
    use crate::model::envelope::{CHECKSUM_KEY, content_checksum};
    use crate::model::texture::TextureConfig;

    fn bundled() -> serde_json::Value {
        serde_json::from_str(include_str!("../../../../assets/model/nod-paper.json")).expect("json")
    }

    /// `v` edited by `f`, its checksum made to match, so the field checks behind it are reached.
    fn signed(f: impl Fn(&mut serde_json::Value)) -> String {
        let mut v = bundled();
        f(&mut v);
        let sum = content_checksum(&v);
        v[CHECKSUM_KEY] = sum.into();
        v.to_string()
    }

    fn refused(text: &str) -> String {
        Model::from_json(text, Path::new("m.json"))
            .expect_err("refused")
            .to_string()
    }

    #[test]
    fn the_checksum_covers_values_not_formatting() {
        let v = bundled();
        let compact = v.to_string();
        let m = Model::from_json(&compact, Path::new("m.json")).expect("compact text loads");
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("again.json");
        m.save(&path).expect("save");
        let again = Model::load(&path).expect("a saved model loads");
        assert_eq!(again.net, m.net);
        assert_eq!(again.normalisation, m.normalisation);
        let mut edited = v.clone();
        edited["training"]["command"] = "nod train --something-else".into();
        assert!(refused(&edited.to_string()).contains("does not match its checksum"));
    }

    #[test]
    fn tiny_weights_keep_their_checksum_through_save_and_load() {
        // A ridge readout gives a feature that never varies subnormal weights. serde_json
        // without `float_roundtrip` parses such numbers to a neighbouring f64, so the loaded
        // content printed differently from what was summed, and a fresh model was refused as
        // "damaged or edited".
        let mut m = Model::from_json(&bundled().to_string(), Path::new("p.json")).expect("loads");
        let mut params = m.net.params();
        for (i, w) in params.iter_mut().take(64).enumerate() {
            *w = f64::from(-2.047_353e-39_f32 * (1.0 + i as f32 / 7.0));
        }
        m.net = Mlp::from_params(m.net.shape(), &params).expect("shape");
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("tiny.json");
        m.save(&path).expect("save");
        let again = Model::load(&path).expect("its own checksum holds");
        assert_eq!(again.net, m.net);
    }

    #[test]
    fn every_field_is_range_checked_even_when_the_checksum_matches() {
        type Edit = Box<dyn Fn(&mut serde_json::Value)>;
        let cases: [(&str, Edit); 8] = [
            (
                "normalisation.output_std[0] = 1000000000000000000000000000000 is outside",
                Box::new(|m| m["normalisation"]["output_std"][0] = 1e30.into()),
            ),
            (
                "normalisation.output_mean[2] = 1000 is outside -180..=180",
                Box::new(|m| m["normalisation"]["output_mean"][2] = 1000.0.into()),
            ),
            (
                "normalisation.input_std[3] = 0 is outside 0.000001..=1000000",
                Box::new(|m| m["normalisation"]["input_std"][3] = 0.0.into()),
            ),
            (
                "normalisation.input_mean has 41 values, not 42",
                Box::new(|m| {
                    m["normalisation"]["input_mean"]
                        .as_array_mut()
                        .expect("array")
                        .pop();
                }),
            ),
            (
                "architecture 42-4611686018427387904-3 is not 42-H-3 with H ≤ 4096",
                Box::new(|m| m["architecture"]["hidden"] = (1u64 << 62).into()),
            ),
            (
                "architecture 42-18446744073709551615-3",
                Box::new(|m| m["architecture"]["hidden"] = u64::MAX.into()),
            ),
            (
                "weight 5 is 10000000, outside ±1000000",
                Box::new(|m| m["weights"][5] = 1e7.into()),
            ),
            (
                "weight 0 is inf",
                Box::new(|m| m["weights"][0] = 1e39.into()),
            ),
        ];
        for (needle, edit) in cases {
            let e = refused(&signed(edit));
            assert!(e.contains(needle), "{needle}: {e}");
        }
    }

    #[test]
    fn a_neck_is_kept_checked_and_only_on_a_front_end_with_the_bank() {
        let default: serde_json::Value =
            serde_json::from_str(include_str!("../../../../assets/model/nod-default.json"))
                .expect("json");
        let m = Model::from_json(&default.to_string(), Path::new("d.json")).expect("loads");
        // The bundled models, as `nod eval --nested` chose them (README "Chosen without
        // peeking"): the default neck with a 1 Hz texture kept in talk and none of the readout
        // on the turns (files: the pitch played 150 ms ahead, a still texture pitch) or half of
        // it (live: no advance, the texture on every axis); neither has taps or accents.
        for (bundled, advance_ms, turns, pitch_texture) in [
            (&m, 150, 0.0, false),
            (&Bundled::Live.model().expect("live"), 0, 0.5, true),
        ] {
            let neck = bundled.neck.expect("a neck");
            let texture = neck.texture.expect("a texture");
            assert_eq!(
                (neck.natural_hz, neck.pause_gain, texture.hz, texture.talk),
                (
                    NeckConfig::DEFAULT.natural_hz,
                    NeckConfig::DEFAULT.pause_gain,
                    1.0,
                    1.0
                )
            );
            assert_eq!(neck.readout, Some([1.0, turns, turns]));
            assert_eq!(bundled.pitch_advance_ms, advance_ms);
            assert!(bundled.pitch_taps.is_none() && bundled.accent.is_none());
            assert_eq!(texture.deg[0] > 0.0, pitch_texture, "{texture:?}");
            assert!(texture.deg[1] > 0.0 && texture.deg[2] > 0.0, "{texture:?}");
        }
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("again.json");
        m.save(&path).expect("save");
        assert_eq!(Model::load(&path).expect("loads").neck, m.neck);
        // The neck changes the motion, so the checksum covers it.
        let mut edited = default.clone();
        edited["neck"]["pause_gain"] = 1.0.into();
        assert!(refused(&edited.to_string()).contains("does not match its checksum"));
        let resigned = |mut v: serde_json::Value| {
            let sum = content_checksum(&v);
            v[CHECKSUM_KEY] = sum.into();
            v.to_string()
        };
        let mut wild = default.clone();
        wild["neck"]["natural_hz"] = 500.0.into();
        assert!(refused(&resigned(wild)).contains("neck.natural_hz = 500 is outside 0.1..=10 Hz"));
        // A pause texture is kept and checked too; files without one (from before it) load.
        let texture = TextureConfig {
            hz: 1.0,
            deg: [2.0, 1.5, 1.0],
            talk: 0.0,
        };
        let textured = m.clone().with_texture(Some(texture));
        textured.save(&path).expect("save");
        assert_eq!(Model::load(&path).expect("loads").neck, textured.neck);
        let on_disk: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).expect("read")).expect("json");
        let mut wild = on_disk.clone();
        wild["neck"]["texture"]["hz"] = 50.0.into();
        assert!(refused(&resigned(wild)).contains("neck.texture.hz = 50 is outside 0.05..=5 Hz"));
        let mut wild = on_disk.clone();
        wild["neck"]["texture"]["deg"][1] = (-1.0).into();
        assert!(refused(&resigned(wild)).contains("neck.texture.deg has -1, outside 0..=30"));
        let mut edited = on_disk;
        edited["neck"]["texture"]["deg"][0] = 3.0.into();
        assert!(refused(&edited.to_string()).contains("does not match its checksum"));
        let paper_with_neck = signed(|v| {
            v["neck"] = serde_json::json!({"natural_hz": 3.0, "pause_gain": 0.2});
        });
        assert!(refused(&paper_with_neck).contains("a neck needs the prosody or blend front end"));
        // And a model on the paper's features is never given one.
        let paper = Model::from_json(&bundled().to_string(), Path::new("p.json")).expect("loads");
        assert_eq!(paper.neck, None);
        assert_eq!(paper.with_neck(Some(NeckConfig::DEFAULT)).neck, None);
    }

    #[test]
    fn a_pitch_advance_is_kept_checked_and_covered_by_the_checksum() {
        let m = Model::from_json(&bundled().to_string(), Path::new("p.json")).expect("loads");
        assert_eq!(m.pitch_advance_ms, 0);
        assert!(m.clone().with_pitch_advance(1005).is_err());
        let ahead = m
            .clone()
            .with_pitch_advance(200)
            .expect("a whole 20 frames");
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("ahead.json");
        ahead.save(&path).expect("save");
        assert_eq!(Model::load(&path).expect("loads").pitch_advance_ms, 200);
        let on_disk: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).expect("read")).expect("json");
        assert_eq!(on_disk["pitch_advance_ms"], 200);
        let mut edited = on_disk.clone();
        edited["pitch_advance_ms"] = 300.into();
        assert!(refused(&edited.to_string()).contains("does not match its checksum"));
        let mut wild = on_disk;
        wild["pitch_advance_ms"] = 405.into();
        let sum = content_checksum(&wild);
        wild[CHECKSUM_KEY] = sum.into();
        assert!(
            refused(&wild.to_string())
                .contains("pitch_advance_ms: 405 ms is not a whole number of 10 ms frames")
        );
        // Frame t's pitch is the unadvanced model's at t + 20; yaw and roll are its own.
        let features: Vec<[f32; FEATURE_DIM]> = (0..120)
            .map(|t| std::array::from_fn(|c| ((t * 7 + c * 3) % 11) as f32))
            .collect();
        let (plain, moved) = (
            m.predict_smoothed(&features),
            ahead.predict_smoothed(&features),
        );
        for t in 0..features.len() {
            assert_eq!(moved[t][0], plain[(t + 20).min(119)][0], "frame {t}");
            assert_eq!(moved[t][1..], plain[t][1..], "frame {t}");
        }
    }

    #[test]
    fn checked_parameter_counts_never_overflow() {
        let huge = Shape {
            inputs: 42,
            hidden: usize::MAX / 8,
            outputs: 3,
        };
        assert_eq!(huge.checked_params(), None);
        let paper = Shape {
            inputs: 42,
            hidden: 80,
            outputs: 3,
        };
        assert_eq!(paper.checked_params(), Some(paper.params()));
    }
}
