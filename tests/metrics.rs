//! nod's motion metrics against other libraries' outputs (`tests/fixtures/motion`, made by
//! `make_motion_fixture.py` beside it): librosa's onset detector, numpy/scipy kinematics,
//! histograms, Hellinger distance, motion beats (scipy's `argrelextrema`) and the Fréchet
//! distance (`scipy.linalg.sqrtm`); and every per-clip score of `nod eval` against
//! `tests/fixtures/metrics` (`make_score_fixture.py`: numpy, scipy, scikit-learn).

mod support;

use nod::audio::SpeechFile;
use nod::corpus::Angles;
use nod::eval::frechet::{DIM, frechet_distance};
use nod::eval::kinematics::{hellinger_speed_accel, kinematics, mean, motion_beats_s};
use nod::eval::metrics::{
    BEAT_SIGMA_S, Reference, beat_consistency, onset_alignment, score, speech_frames,
};
use nod::eval::onsets::{onset_frames, onset_strength};
use serde_json::Value;
use support::root;

fn fixture() -> Value {
    support::fixture_json("tests/fixtures/motion/motion_cases.json")
}

fn angles(v: &Value) -> Vec<Angles> {
    v.as_array()
        .expect("rows")
        .iter()
        .map(|r| std::array::from_fn(|k| r[k].as_f64().expect("number") as f32))
        .collect()
}

/// `ours` within `tol` (relative, absolute below 1) of the fixture's `want`.
fn assert_close(ours: f64, want: &Value, tol: f64, case: usize, key: &str) {
    let want = want.as_f64().expect(key);
    assert!(
        (ours - want).abs() <= tol * want.abs().max(1.0),
        "case {case} {key}: {ours} vs {want}"
    );
}

#[test]
fn onsets_match_librosa() {
    let v = fixture();
    let audio = SpeechFile::read_all(&root().join("assets/speech/arctic_a0007.wav")).expect("wav");
    let env = onset_strength(&audio);
    let want = support::numbers(&v["onsets"]["envelope"]);
    assert_eq!(env.len(), want.len());
    let worst = env
        .iter()
        .zip(&want)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f64, f64::max);
    // librosa works in float32: its envelope carries ~1e-4 dB of rounding.
    assert!(worst < 1e-3, "onset strength differs by {worst}");
    let frames: Vec<usize> = v["onsets"]["frames"]
        .as_array()
        .expect("frames")
        .iter()
        .map(|f| f.as_u64().expect("frame") as usize)
        .collect();
    assert!(frames.len() > 10, "a sentence has many onsets");
    assert_eq!(onset_frames(&audio), frames);
}

#[test]
fn kinematics_hellinger_and_beats_match_numpy_and_scipy() {
    let v = fixture();
    for (i, case) in v["motion"].as_array().expect("cases").iter().enumerate() {
        let (a, b) = (angles(&case["a"]), angles(&case["b"]));
        let valid = vec![true; a.len()];
        let (ka, kb) = (kinematics(&a, &valid), kinematics(&b, &valid));
        let (hs, ha) = hellinger_speed_accel(&ka, &kb);
        let close = |ours: f64, key: &str, tol: f64| assert_close(ours, &case[key], tol, i, key);
        close(hs.expect("speed"), "hellinger_speed", 1e-9);
        close(ha.expect("accel"), "hellinger_accel", 1e-9);
        close(mean(&ka.jerk).expect("jerk"), "mean_jerk_a", 1e-5);
        let beats = motion_beats_s(&a, &valid);
        let want = support::numbers(&case["beats_a"]);
        assert_eq!(beats.len(), want.len(), "case {i} beats");
        assert!(beats.iter().zip(&want).all(|(x, y)| (x - y).abs() < 1e-9));
        let onsets = support::numbers(&case["onsets_s"]);
        close(
            beat_consistency(&onsets, &beats, BEAT_SIGMA_S).expect("score"),
            "beat_consistency",
            1e-9,
        );
    }
}

#[test]
fn frechet_distance_matches_scipy() {
    let v = fixture();
    let rows = |x: &Value| -> Vec<[f64; DIM]> {
        x.as_array()
            .expect("rows")
            .iter()
            .map(|r| std::array::from_fn(|d| r[d].as_f64().expect("number")))
            .collect()
    };
    let f = &v["frechet"];
    let ours = frechet_distance(&rows(&f["a"]), &rows(&f["b"])).expect("distance");
    let want = f["distance"].as_f64().expect("distance");
    assert!((ours - want).abs() < 1e-6 * want, "{ours} vs {want}");
}

#[test]
fn every_clip_score_matches_numpy_scipy_and_sklearn() {
    let v = support::fixture_json("tests/fixtures/metrics/score_cases.json");
    for (i, c) in v["cases"].as_array().expect("cases").iter().enumerate() {
        let (truth, pred) = (angles(&c["truth"]), angles(&c["pred"]));
        let flags = |key: &str| -> Vec<bool> {
            c[key]
                .as_array()
                .expect(key)
                .iter()
                .map(|b| b.as_bool().expect("bool"))
                .collect()
        };
        let valid = flags("valid");
        let log_energy: Vec<f32> = support::numbers(&c["log_energy"])
            .iter()
            .map(|&e| e as f32)
            .collect();
        let speech = speech_frames(&log_energy);
        assert_eq!(speech, flags("speech"), "case {i}: speech frames");
        let std = support::numbers(&c["train_std"]);
        let reference = Reference::from_parts(
            &truth,
            &valid,
            speech.clone(),
            support::numbers(&c["onsets_s"]),
            [std[0] as f32, std[1] as f32, std[2] as f32],
        );
        let s = score(&pred, &reference, 1);
        let close = |ours: Option<f64>, key: &str, tol: f64| {
            let ours = ours.unwrap_or_else(|| panic!("case {i}: no {key}"));
            assert_close(ours, &c[key], tol, i, key);
        };
        close(s.mse, "mse", 1e-6);
        close(s.rmse_deg, "rmse_deg", 1e-6);
        // scikit-learn's CCA iterates to a tolerance; nod solves it in closed form.
        close(s.cca, "cca", 1e-5);
        close(s.cca_control, "cca_control", 1e-5);
        close(s.sync_gain, "sync_gain", 2e-5);
        for k in 0..3 {
            assert_close(s.r[k].expect("r"), &c["r"][k], 1e-6, i, "r");
        }
        close(s.stillness_ratio, "stillness_ratio", 1e-6);
        close(s.amplitude_ratio, "amplitude_ratio", 1e-6);
        close(s.velocity_ratio, "velocity_ratio", 1e-6);
        close(s.speed_deg_s, "speed_deg_s", 1e-6);
        close(s.axis_coupling, "axis_coupling", 1e-6);
        close(s.axis_corr_error, "axis_corr_error", 1e-6);
        close(s.beat_consistency, "beat_consistency", 1e-9);
        close(s.beat_control, "beat_control", 1e-9);
        close(
            nod::eval::mean_abs_difference(&pred, &truth, &valid),
            "diversity_deg",
            1e-6,
        );
        let shifts: Vec<usize> = support::numbers(&c["shifts"])
            .iter()
            .map(|&x| x as usize)
            .collect();
        close(
            onset_alignment(&pred, &speech, &shifts),
            "onset_alignment",
            1e-9,
        );
    }
}

/// The classifier two-sample test against `tests/fixtures/two_sample`
/// (`make_two_sample_fixture.py`): its window statistics against numpy's, its AUC against
/// scikit-learn's `roc_auc_score`, and its cross-validated AUC against scikit-learn's
/// `BaggingClassifier` of decision trees on the same windows, within twice the spread the
/// classifier's own random draws give scikit-learn's (measured there over 20 seeds).
#[test]
fn the_two_sample_test_agrees_with_numpy_and_scikit_learn() {
    use nod::eval::two_sample::{ClipWindows, auc, test, windows};
    let fx = support::fixture_json("tests/fixtures/two_sample/two_sample.json");
    // 25 Hz samples, each held for four 100 Hz frames (as the corpus interpolates them).
    let clips = |kind: &str| -> Vec<Vec<Angles>> {
        fx["clips"][kind]
            .as_array()
            .expect("clips")
            .iter()
            .map(|c| angles(c).iter().flat_map(|a| [*a; 4]).collect())
            .collect()
    };
    let win = |kind: &str| -> Vec<Vec<[f64; nod::eval::two_sample::DIM]>> {
        clips(kind)
            .iter()
            .map(|c| windows(c, &vec![true; c.len()]))
            .collect()
    };
    let real = win("real");
    let expected = fx["real_windows"].as_array().expect("windows");
    assert_eq!(real.len(), expected.len());
    for (ours, theirs) in real.iter().zip(expected) {
        let theirs = theirs.as_array().expect("clip windows");
        assert_eq!(ours.len(), theirs.len());
        for (w, t) in ours.iter().zip(theirs) {
            for (d, (a, b)) in w.iter().zip(t.as_array().expect("window")).enumerate() {
                let b = b.as_f64().expect("number");
                assert!(
                    (a - b).abs() < 1e-6,
                    "statistic {d}: {a} against numpy's {b}"
                );
            }
        }
    }
    let roc = &fx["roc"];
    let scores: Vec<f64> = (roc["scores"].as_array().expect("scores").iter())
        .map(|v| v.as_f64().expect("score"))
        .collect();
    let positive: Vec<bool> = (roc["positive"].as_array().expect("labels").iter())
        .map(|v| v.as_bool().expect("label"))
        .collect();
    let a = auc(&scores, &positive).expect("both kinds");
    assert!((a - roc["auc"].as_f64().expect("auc")).abs() < 1e-12, "{a}");
    let spread = fx["auc_draw_spread"].as_f64().expect("spread");
    for kind in ["lockstep", "quick", "same"] {
        let pairs: Vec<ClipWindows> = real.iter().cloned().zip(win(kind)).collect();
        let ours = test(&pairs, 7).expect("an AUC");
        let theirs = fx["auc"][kind].as_f64().expect("sklearn's");
        assert!(
            (ours - theirs).abs() <= 2.0 * spread,
            "{kind}: AUC {ours:.3} against scikit-learn's {theirs:.3} (its draws move it {spread:.3})"
        );
    }
}
