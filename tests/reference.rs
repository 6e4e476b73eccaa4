//! nod's features against independent references computed on real speech (the bundled CMU
//! ARCTIC utterance): librosa with HTK-matched settings for MFCC, Praat's "To Pitch (ac)" for F0.
//! The fixture and the script that made it are in `tests/fixtures/reference/`.

use nod::audio::SpeechFile;
use nod::features::{FeatureConfig, Frame, extract};
mod support;
use support::{root, sample_wav};

struct Reference {
    time_s: Vec<f64>,
    librosa: Vec<[f64; 12]>,
    htk_weights: Vec<[f64; 12]>,
    log_energy: Vec<f64>,
    praat_f0: Vec<Option<f64>>,
}

fn load_reference() -> Reference {
    let text = std::fs::read_to_string(root().join("tests/fixtures/reference/arctic_a0007.csv"))
        .expect("fixture");
    let mut r = Reference {
        time_s: vec![],
        librosa: vec![],
        htk_weights: vec![],
        log_energy: vec![],
        praat_f0: vec![],
    };
    for line in text.lines().skip(1) {
        let v: Vec<&str> = line.split(',').collect();
        let num = |i: usize| v[i].parse::<f64>().expect("number");
        r.time_s.push(num(0));
        r.librosa.push(std::array::from_fn(|j| num(1 + j)));
        r.htk_weights.push(std::array::from_fn(|j| num(13 + j)));
        r.log_energy.push(num(25));
        r.praat_f0.push((!v[26].is_empty()).then(|| num(26)));
    }
    r
}

fn ours() -> Vec<Frame> {
    let audio = SpeechFile::read_all(&sample_wav()).expect("sample");
    extract(&audio, &FeatureConfig::default()).expect("features")
}

/// Largest error of any frame, per coefficient, as a share of that coefficient's range.
fn worst_relative_error(ours: &[Frame], reference: &[[f64; 12]]) -> f64 {
    (0..12)
        .map(|j| {
            let col = reference.iter().map(|r| r[j]);
            let span = col.clone().fold(f64::MIN, f64::max) - col.fold(f64::MAX, f64::min);
            ours.iter()
                .zip(reference)
                .map(|(o, r)| (f64::from(o.mfcc[j]) - r[j]).abs())
                .fold(0.0, f64::max)
                / span
        })
        .fold(0.0, f64::max)
}

#[test]
fn frames_and_times_match_the_reference_convention() {
    let (o, r) = (ours(), load_reference());
    assert_eq!(o.len(), r.time_s.len());
    for (f, t) in o.iter().zip(&r.time_s) {
        assert!((f.time_s() - t).abs() < 1e-9);
    }
}

#[test]
fn mfcc_agrees_with_librosa_within_one_percent_of_range() {
    let (o, r) = (ours(), load_reference());
    let librosa = worst_relative_error(&o, &r.librosa);
    let htk = worst_relative_error(&o, &r.htk_weights);
    eprintln!(
        "max error, % of range: librosa filterbank {:.4}, HTK filter weights {:.5}",
        100.0 * librosa,
        100.0 * htk
    );
    assert!(librosa < 0.01, "{librosa}");
    // With HTK's filter shape the rest of the pipeline is the same computation: much tighter.
    assert!(htk < 1e-4, "{htk}");
}

#[test]
fn log_energy_matches() {
    let (o, r) = (ours(), load_reference());
    for (f, e) in o.iter().zip(&r.log_energy) {
        assert!(
            (f64::from(f.log_energy) - e).abs() < 1e-3,
            "{} vs {e}",
            f.log_energy
        );
    }
}

#[test]
fn pitch_agrees_with_praat() {
    let (o, r) = (ours(), load_reference());
    let (mut compared, mut agree, mut both, mut gross) = (0, 0, 0, 0);
    for (f, p) in o.iter().zip(&r.praat_f0) {
        let Some(p) = *p else { continue };
        compared += 1;
        let praat_voiced = p > 0.0;
        agree += usize::from(f.voiced == praat_voiced);
        if f.voiced && praat_voiced {
            both += 1;
            gross += usize::from((f64::from(f.f0_hz) - p).abs() > 0.2 * p);
        }
    }
    let voicing = agree as f64 / compared as f64;
    let gpe = gross as f64 / both as f64;
    eprintln!(
        "{compared} frames: voicing agreement {:.1} %, GPE {:.2} % of {both}",
        100.0 * voicing,
        100.0 * gpe
    );
    assert!(compared > 350 && both > 100);
    assert!(voicing >= 0.92, "{voicing}");
    assert!(gpe <= 0.02, "{gpe}");
}

/// The prosody filter bank against an independent numpy implementation of its documentation
/// (`tests/fixtures/prosody/make_prosody_fixture.py`), on a synthetic track with phrases,
/// pauses, unvoiced stretches and a gain step.
#[test]
fn the_prosody_bank_matches_its_numpy_reference() {
    let text = std::fs::read_to_string(root().join("tests/fixtures/prosody/prosody_cases.json"))
        .expect("fixture");
    let v: serde_json::Value = serde_json::from_str(&text).expect("json");
    let list = |k: &str| -> Vec<f64> {
        v[k].as_array()
            .expect(k)
            .iter()
            .map(|x| x.as_f64().expect("number"))
            .collect()
    };
    let (energy, f0) = (list("log_energy"), list("f0_hz"));
    let expected = v["expected"].as_array().expect("expected");
    let mut bank = nod::features::prosody::ProsodyBank::new(120.0);
    for (k, (e, f)) in energy.iter().zip(&f0).enumerate() {
        let decision = (*f > 0.0).then_some(*f as f32);
        let got = bank.push(*e as f32, decision);
        for (j, want) in expected[k].as_array().expect("row").iter().enumerate() {
            let want = want.as_f64().expect("number");
            let err = (f64::from(got[j]) - want).abs() / want.abs().max(1.0);
            assert!(err < 1e-4, "frame {k}, feature {j}: {} vs {want}", got[j]);
        }
    }
    assert_eq!((energy.len(), expected.len()), (400, 400));
}
