//! The network end to end: corpus loading and its errors, `nod train` / `predict` / `eval`
//! through the real binary, model files and their errors, CCA against numpy and scikit-learn.

mod support;
use nod::corpus::{self, LoadOptions};
use nod::eval::cca::first_canonical_correlation;
use std::path::Path;
use support::corpus::synthetic_corpus;
use support::{nod, parse_csv, root, run_err, run_ok, s, sample_wav};

#[test]
fn cca_matches_numpy_and_scikit_learn() {
    let v = support::fixture_json("tests/fixtures/cca/cca_cases.json");
    let rows = support::rows3;
    let cases = v["cases"].as_array().expect("cases");
    assert_eq!(cases.len(), 5);
    for c in cases {
        let ours = first_canonical_correlation(&rows(&c["a"]), &rows(&c["b"])).expect("defined");
        for reference in ["numpy", "sklearn"] {
            let r = c[reference].as_f64().expect("value");
            assert!((ours - r).abs() < 1e-6, "{reference}: {r} vs ours {ours}");
        }
    }
}

#[test]
fn corpus_loads_onto_the_frame_grid_with_means_removed() {
    let dir = tempfile::tempdir().expect("tmp");
    synthetic_corpus(dir.path(), true);
    let c = corpus::load(dir.path(), &LoadOptions::default()).expect("corpus");
    assert!(c.has_manifest);
    assert_eq!(
        c.clips.iter().map(|c| c.name.as_str()).collect::<Vec<_>>(),
        ["plain", "quiet", "reversed"]
    );
    let clip = &c.clips[0];
    assert_eq!(clip.len(), 398);
    // Row 50 is invalid: frames between rows 49 and 51 are masked.
    let masked: Vec<usize> = (0..clip.len()).filter(|&i| !clip.valid[i]).collect();
    assert!(!masked.is_empty());
    for &i in &masked {
        let t = nod::features::frame_time_s(i as u64);
        assert!(t > 1.96 && t < 2.04, "frame {i} at {t} s is masked");
    }
    let mean_yaw: f32 = clip
        .angles
        .iter()
        .zip(&clip.valid)
        .filter(|(_, v)| **v)
        .map(|(a, _)| a[1])
        .sum::<f32>()
        / clip.valid.iter().filter(|v| **v).count() as f32;
    assert!(mean_yaw.abs() < 1e-4, "{mean_yaw}");
    let mut keep = LoadOptions::default();
    keep.remove_mean = false;
    let kept = corpus::load(dir.path(), &keep).expect("corpus");
    assert_eq!(kept.clips[0].removed_mean, [0.0; 3]);
    assert!((kept.clips[0].angles[100][1] - (1.0125f32 * 1.3).sin()).abs() < 0.02);
}

#[test]
fn a_broken_corpus_names_the_clip_and_the_problem() {
    /// (what, how to damage the corpus, what the error must say)
    type Case<'a> = (&'a str, &'a dyn Fn(&Path), &'a str);
    let cases: [Case; 5] = [
        (
            "missing csv",
            &|d| std::fs::remove_file(d.join("quiet.csv")).expect("rm"),
            "clip quiet: ",
        ),
        (
            "wrong columns",
            &|d| std::fs::write(d.join("quiet.csv"), "frame,time,pitch\n0,0,1\n").expect("w"),
            "header is",
        ),
        (
            "nan",
            &|d| {
                // Replace the first data row's pitch with NaN.
                let t = std::fs::read_to_string(d.join("quiet.csv")).expect("r");
                let mut lines: Vec<String> = t.lines().map(str::to_string).collect();
                lines[1] = "0,0.000,NaN,0.0,0.0,1".to_string();
                let out = lines.join("\n") + "\n";
                std::fs::write(d.join("quiet.csv"), out).expect("w")
            },
            "line 2: pitch_deg is NaN",
        ),
        (
            "too short",
            &|d| {
                let t = std::fs::read_to_string(d.join("quiet.csv")).expect("r");
                let short: String = t.lines().take(80).map(|l| format!("{l}\n")).collect();
                std::fs::write(d.join("quiet.csv"), short).expect("w")
            },
            "the audio lasts 4.00 s but the head track 3.16 s",
        ),
        (
            "bad split",
            &|d| {
                std::fs::write(
                    d.join("MANIFEST.tsv"),
                    "clip\tsplit\nplain\ttrain\nquiet\tmaybe\nreversed\ttest\n",
                )
                .expect("w")
            },
            "split \"maybe\"",
        ),
    ];
    for (what, damage, needle) in cases {
        let dir = tempfile::tempdir().expect("tmp");
        synthetic_corpus(dir.path(), true);
        damage(dir.path());
        let err = corpus::load(dir.path(), &LoadOptions::default())
            .expect_err(what)
            .to_string();
        assert!(err.contains(needle), "{what}: {err}");
        if what != "bad split" {
            assert!(err.contains("clip quiet"), "{what} names the clip: {err}");
        }
        let stderr = run_err(&[
            "train",
            "--corpus",
            s(dir.path()),
            "-o",
            s(&dir.path().join("m.json")),
            "--epochs",
            "5",
        ]);
        assert!(stderr.contains(needle), "CLI {what}: {stderr}");
        assert!(!dir.path().join("m.json").exists());
    }
}

#[test]
fn train_predict_and_eval_end_to_end() {
    let dir = tempfile::tempdir().expect("tmp");
    synthetic_corpus(dir.path(), true);
    let d = dir.path();
    let (m1, m2) = (d.join("m1.json"), d.join("m2.json"));
    for m in [&m1, &m2] {
        run_ok(&[
            "train",
            "--corpus",
            s(d),
            "-o",
            s(m),
            "--epochs",
            "60",
            "--seed",
            "9",
            "--paper",
        ]);
    }
    // Deterministic: the same seed gives the same weights (the files differ only in the command).
    let read = |p: &Path| -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(p).expect("model")).expect("json")
    };
    let model = read(&m1);
    assert!(
        model["weights"] == read(&m2)["weights"],
        "same seed, different weights"
    );
    assert_eq!(model["format"], "nod-model");
    assert_eq!(model["architecture"]["hidden"], 80);
    assert_eq!(
        model["training"]["fit_clips"],
        serde_json::json!(["plain", "quiet"])
    );
    assert_eq!(model["training"]["epochs_run"], 60);
    assert!(
        model["training"]["command"]
            .as_str()
            .expect("command")
            .contains("--seed 9")
    );

    let (header, rows) = parse_csv(&run_ok(&[
        "predict",
        s(&d.join("plain.wav")),
        "--model",
        s(&m1),
    ]));
    assert_eq!(header, ["time_s", "pitch_deg", "yaw_deg", "roll_deg"]);
    assert_eq!(rows.len(), 398);
    assert!(rows.iter().flatten().all(|v| v.is_finite()));
    // Fitted on this clip: the predicted pitch follows the energy-driven nods.
    let truth = corpus::load(d, &LoadOptions::default()).expect("corpus");
    let t: Vec<f64> = truth.clips[0]
        .angles
        .iter()
        .map(|a| f64::from(a[0]))
        .collect();
    let p: Vec<f64> = rows.iter().map(|r| r[1]).collect();
    let (mt, mp) = (t.iter().sum::<f64>() / 398.0, p.iter().sum::<f64>() / 398.0);
    let r = t
        .iter()
        .zip(&p)
        .map(|(a, b)| (a - mt) * (b - mp))
        .sum::<f64>()
        / (t.iter().map(|a| (a - mt).powi(2)).sum::<f64>()
            * p.iter().map(|b| (b - mp).powi(2)).sum::<f64>())
        .sqrt();
    assert!(r > 0.8, "pitch r on a training clip: {r}");

    let json_path = d.join("eval.json");
    let table = run_ok(&[
        "eval",
        "--corpus",
        s(d),
        "--train",
        "--epochs",
        "40",
        "--json",
        s(&json_path),
        "--plot",
        s(&d.join("plots")),
    ]);
    assert!(table.contains("manifest split"));
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&json_path).expect("json")).expect("parse");
    assert_eq!(v["clips"], 1);
    let names: Vec<&str> = v["methods"]
        .as_array()
        .expect("methods")
        .iter()
        .map(|m| m["name"].as_str().expect("name"))
        .collect();
    for want in [
        "bp",
        "bp-smooth",
        "bp-paper",
        "linear",
        "random",
        "still",
        "wobbler",
        "hmm-hand4",
        "hmm-hand4-true",
        "hmm-hand6",
        "hmm-hand6-true",
        "hmm-kmeans8",
        "hmm-kmeans8-true",
    ] {
        assert!(names.contains(&want), "{names:?}");
    }
    // The paper's HMM systems report their class recognition beside the table.
    for scheme in ["hand4", "hand6", "kmeans8"] {
        let rec = &v["recognition"][scheme];
        assert!(
            rec["units"].as_u64().is_some_and(|n| n > 0),
            "{scheme}: {rec}"
        );
        assert!(
            rec["unit_rate"]
                .as_f64()
                .is_some_and(|r| (0.0..=1.0).contains(&r)),
            "{scheme}: {rec}"
        );
    }
    assert!(
        table.contains("HMM class recognition on the test clips"),
        "{table}"
    );
    for m in v["methods"].as_array().expect("methods") {
        for key in [
            "mse",
            "rmse_deg",
            "cca",
            "cca_control",
            "sync_gain",
            "sync_gain_se",
            "beat_consistency",
            "beat_gain",
            "hellinger_speed",
            "hellinger_accel",
            "jerk_deg_s3",
            "frechet",
            "diversity_deg",
            "r_pitch",
            "r_yaw",
            "r_roll",
            "stillness_ratio",
            "onset_alignment",
        ] {
            assert!(m.get(key).is_some(), "{} lacks {key}", m["name"]);
        }
    }
    // The held-out clip's pitch follows its energy: a working pipeline (features in time with
    // the audio, the axes in order, a model that learnt) predicts it on a clip it never saw,
    // far better than every baseline; the scorer rates the recorded motion perfectly.
    let method = |name: &str| -> &serde_json::Value {
        v["methods"]
            .as_array()
            .expect("methods")
            .iter()
            .find(|m| m["name"] == name)
            .unwrap_or_else(|| panic!("{name}"))
    };
    let r_pitch = |name: &str| method(name)["r_pitch"].as_f64();
    let bp = r_pitch("bp").expect("bp r_pitch");
    assert!(bp > 0.8, "bp pitch r on the held-out clip: {bp}");
    for baseline in [
        "random",
        "random-smooth-0.2s",
        "random-smooth-1s",
        "wobbler",
    ] {
        let b = r_pitch(baseline).expect("baseline r_pitch");
        assert!(bp > b + 0.3, "bp {bp} vs {baseline} {b}");
    }
    assert_eq!(r_pitch("still"), None, "a still head has no correlation");
    assert_eq!(r_pitch("real"), Some(1.0));
    let amp = method("bp")["amplitude_ratio"].as_f64().expect("amplitude");
    assert!(
        (0.5..2.0).contains(&amp),
        "bp moves about as much as the truth: {amp}"
    );
    for chart in ["reversed", "table", "gains", "distribution"] {
        assert!(d.join(format!("plots/{chart}.png")).exists(), "{chart}.png");
    }

    let folds = run_ok(&["eval", "--corpus", s(d), "--folds", "3", "--epochs", "20"]);
    assert!(folds.contains("leave-one-clip-out (3 folds)"), "{folds}");
}

#[test]
fn the_bundled_model_predicts_with_no_flags() {
    let (header, rows) = parse_csv(&run_ok(&["predict", s(&sample_wav())]));
    assert_eq!(header.len(), 4);
    assert_eq!(rows.len(), 398);
    assert!(rows.iter().flatten().all(|v| v.is_finite()));
    // The head moves, and more while the sentence is spoken (1.0–3.0 s) than in the pauses
    // before and after it (a prediction out of time with the audio, or constant, fails).
    let speed = |from: usize, to: usize| -> f64 {
        (from..to)
            .map(|i| {
                (1..4)
                    .map(|k| (rows[i + 1][k] - rows[i][k]).abs())
                    .sum::<f64>()
            })
            .sum::<f64>()
            / (to - from) as f64
    };
    let (start, talk, end) = (speed(0, 30), speed(100, 300), speed(360, 397));
    assert!(
        talk > 1.8 * start.max(end),
        "speed per frame: pauses {start:.3}/{end:.3}°, speech {talk:.3}°"
    );
}

#[test]
fn damaged_model_files_are_refused_clearly() {
    let dir = tempfile::tempdir().expect("tmp");
    let good =
        std::fs::read_to_string(root().join("assets/model/nod-paper.json")).expect("bundled model");
    let v: serde_json::Value = serde_json::from_str(&good).expect("json");
    let edit = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut m = v.clone();
        f(&mut m);
        serde_json::to_string(&m).expect("json")
    };
    let cases = [
        (
            "truncated",
            good[..good.len() / 2].to_string(),
            "not a readable model file",
        ),
        ("empty", String::new(), "not a readable model file"),
        (
            "other version",
            edit(&|m| m["version"] = 1.into()),
            "is not nod-model version 2",
        ),
        (
            "other format",
            edit(&|m| m["format"] = "onnx".into()),
            "format onnx version 2 is not nod-model",
        ),
        (
            "nan weight",
            good.replacen("\"weights\": [\n    ", "\"weights\": [\n    NaN, ", 1),
            "not a readable model file",
        ),
        (
            "edited weight",
            edit(&|m| m["weights"][7] = 0.5.into()),
            "does not match its checksum",
        ),
        // Anything outside the weights is covered by the checksum too.
        (
            "edited output scale",
            edit(&|m| m["normalisation"]["output_std"][0] = 1e30.into()),
            "does not match its checksum",
        ),
        (
            "edited input scale",
            edit(&|m| m["normalisation"]["input_std"][3] = 2.0.into()),
            "does not match its checksum",
        ),
        (
            "edited front end",
            edit(&|m| m["features"]["front_end"] = "prosody".into()),
            "does not match its checksum",
        ),
        (
            "edited provenance",
            edit(&|m| m["training"]["seed"] = 12345.into()),
            "does not match its checksum",
        ),
        (
            "overflowing hidden layer",
            edit(&|m| m["architecture"]["hidden"] = (1u64 << 62).into()),
            "does not match its checksum",
        ),
        (
            "wrong size",
            edit(&|m| {
                m["weights"].as_array_mut().expect("weights").pop();
            }),
            "does not match its checksum",
        ),
        (
            "hidden layer claimed by a linear readout",
            {
                let linear = std::fs::read_to_string(root().join("assets/model/nod-default.json"))
                    .expect("bundled default model");
                let mut m: serde_json::Value = serde_json::from_str(&linear).expect("json");
                m["architecture"]["hidden_activation"] = "tanh".into();
                serde_json::to_string(&m).expect("json")
            },
            "does not match its checksum",
        ),
    ];
    for (what, text, needle) in cases {
        let path = dir.path().join(format!("{}.json", what.replace(' ', "_")));
        std::fs::write(&path, text).expect("write");
        let stderr = run_err(&["predict", s(&sample_wav()), "--model", s(&path)]);
        assert!(stderr.contains(needle), "{what}: {stderr}");
    }
}

#[test]
fn leave_one_speaker_out_holds_out_every_clip_of_the_speaker() {
    let one = tempfile::tempdir().expect("tmp");
    synthetic_corpus(one.path(), true); // all three clips are speaker `a`
    let err = run_err(&["eval", "--corpus", s(one.path()), "--by-speaker"]);
    assert!(err.contains("at least 2 speakers"), "{err}");

    let each = tempfile::tempdir().expect("tmp");
    synthetic_corpus(each.path(), false); // no manifest: each clip is its own speaker
    let json = each.path().join("table.json");
    let table = run_ok(&[
        "eval",
        "--corpus",
        s(each.path()),
        "--by-speaker",
        "--epochs",
        "5",
        "--features",
        "prosody",
        "--json",
        s(&json),
    ]);
    assert!(table.contains("leave-one-speaker-out (3 folds)"), "{table}");
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&json).expect("json")).expect("parse");
    assert_eq!(v["clips"], 3);
    let method = |name: &str| -> serde_json::Value {
        let methods = v["methods"].as_array().expect("methods");
        let found = methods.iter().find(|m| m["name"] == name);
        found
            .unwrap_or_else(|| panic!("{name} is evaluated"))
            .clone()
    };
    let linear = method("linear");
    assert!(linear["r_pitch"].as_f64().is_some(), "{linear}");
    // The readout and neck, with a pause texture, with the pitch advance, with the tapped
    // pitch readout, that with the texture, and that with accents (the bundled file model's
    // recipe).
    for name in [
        "linear-neck",
        "linear-texture",
        "linear-advance",
        "linear-taps",
        "linear-taps-texture",
        "linear-accent",
    ] {
        let m = method(name);
        assert!(m["sync_gain_se"].as_f64().is_some(), "{m}");
    }
}

/// `--by-source` holds out one MANIFEST.tsv `group` per fold, and a corpus without that column
/// is refused with the reason (not evaluated by speaker instead).
#[test]
fn leave_one_source_out_needs_the_group_column_and_folds_by_it() {
    let dir = tempfile::tempdir().expect("tmp");
    synthetic_corpus(dir.path(), true); // a manifest without `group`
    let err = run_err(&["eval", "--corpus", s(dir.path()), "--by-source"]);
    assert!(err.contains("needs a `group` column"), "{err}");
    // The three clips' sources (plain and quiet train, reversed test).
    let sources = |[a, b, c]: [&str; 3]| {
        let rows = format!(
            "clip\tspeaker\tsplit\tgroup\nplain\ta\ttrain\t{a}\nquiet\tb\ttrain\t{b}\n\
             reversed\tc\ttest\t{c}\n"
        );
        std::fs::write(dir.path().join("MANIFEST.tsv"), rows).expect("manifest");
    };
    sources(["one", "one", "two"]);
    let table = run_ok(&[
        "eval",
        "--corpus",
        s(dir.path()),
        "--by-source",
        "--epochs",
        "5",
    ]);
    assert!(table.contains("leave-one-source-out (2 folds)"), "{table}");
    // Nested selection chooses on the training sources alone: with one training source per
    // fold there is nothing to choose on, and it says so rather than choosing on the test.
    let nested = |extra: &[&str]| {
        let mut a = vec![
            "eval",
            "--corpus",
            s(dir.path()),
            "--by-source",
            "--epochs",
            "2",
        ];
        a.extend_from_slice(extra);
        a.iter().map(|x| x.to_string()).collect::<Vec<_>>()
    };
    let call = |v: Vec<String>, ok: bool| {
        let args: Vec<&str> = v.iter().map(String::as_str).collect();
        if ok { run_ok(&args) } else { run_err(&args) }
    };
    let err = call(nested(&["--nested"]), false);
    assert!(
        err.contains("--nested chooses how a linear readout"),
        "{err}"
    );
    let err = call(nested(&["--nested", "--features", "prosody"]), false);
    assert!(err.contains("at least 2 sources"), "{err}");
    let args = [
        "--nested",
        "--features",
        "prosody",
        "--max-lookahead-ms",
        "50",
    ];
    let err = call(nested(&args), false);
    assert!(err.contains("the features alone read"), "{err}");
    sources(["one", "three", "two"]);
    let table = call(nested(&["--nested", "--features", "prosody"]), true);
    assert!(table.contains("leave-one-source-out (3 folds)"), "{table}");
    let row = table
        .lines()
        .find(|l| l.starts_with("nested "))
        .unwrap_or_default();
    assert!(row.split_whitespace().count() > 5, "a nested row: {table}");
    let chosen = table
        .split("the recipe each fold chose")
        .nth(1)
        .unwrap_or_default();
    assert_eq!(chosen.matches("(held out: ").count(), 3, "{table}");
    for clip in ["plain", "quiet", "reversed"] {
        assert!(chosen.contains(&format!("(held out: {clip})")), "{table}");
    }
    assert!(table.contains("← chosen"), "{table}");
    let ship = table
        .lines()
        .find(|l| l.starts_with("ship: nod train --corpus "));
    assert!(
        ship.is_some_and(|l| l.contains("--features prosody --linear")),
        "{table}"
    );
}

#[test]
fn nod_train_gives_a_prosody_model_its_neck_or_refuses_why_not() {
    let dir = tempfile::tempdir().expect("tmp");
    synthetic_corpus(dir.path(), true);
    let d = dir.path();
    let out = d.join("m.json");
    let train = |extra: &[&str]| {
        let mut args = vec!["train", "--corpus", s(d), "-o", s(&out), "--linear"];
        args.extend_from_slice(extra);
        args.iter().map(|a| a.to_string()).collect::<Vec<_>>()
    };
    let neck_of = || -> serde_json::Value {
        let v: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&out).expect("model")).expect("json");
        v["neck"].clone()
    };
    let go = |args: Vec<String>, ok: bool| -> String {
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        if ok { run_ok(&refs) } else { run_err(&refs) }
    };
    go(train(&["--features", "prosody"]), true);
    assert_eq!(neck_of()["natural_hz"], 3.0);
    assert_eq!(neck_of()["pause_gain"], 0.2);
    go(
        train(&["--features", "prosody-live", "--neck-hz", "1.5"]),
        true,
    );
    assert_eq!(neck_of()["natural_hz"], 1.5);
    go(train(&["--features", "prosody", "--no-neck"]), true);
    assert!(neck_of().is_null());
    let err = go(train(&["--features", "prosody", "--neck-hz", "50"]), false);
    assert!(
        err.contains("--neck-hz / --pause-gain: neck.natural_hz = 50 is outside"),
        "{err}"
    );
    let err = go(
        train(&["--features", "prosody", "--texture-hz", "50"]),
        false,
    );
    assert!(
        err.contains("--texture-hz 50: outside 0.05..=5 Hz"),
        "{err}"
    );
    // Whether a texture is needed depends on the clips (texture::fit's unit tests cover both);
    // either way the command says which, and a texture has the frequency asked for.
    let args = train(&["--features", "prosody", "--texture-hz", "1"]);
    let out = nod(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(out.status.success());
    let said = String::from_utf8_lossy(&out.stderr);
    match &neck_of()["texture"] {
        serde_json::Value::Null => assert!(said.contains("no pause texture"), "{said}"),
        t => {
            assert_eq!(t["hz"], 1.0, "{t}");
            assert!(said.contains("pause texture 1 Hz"), "{said}");
        }
    }
    // A texture kept in talk is fitted to the heads' amplitude, the turns' readout shared.
    go(
        train(&[
            "--features",
            "prosody",
            "--texture-hz",
            "0.5",
            "--texture-talk",
            "1",
            "--turn-readout",
            "0.5",
        ]),
        true,
    );
    assert_eq!(neck_of()["readout"], serde_json::json!([1.0, 0.5, 0.5]));
    let t = &neck_of()["texture"];
    if !t.is_null() {
        assert_eq!(
            (t["hz"].as_f64(), t["talk"].as_f64()),
            (Some(0.5), Some(1.0))
        );
        assert_eq!(t["deg"][0], 0.0, "no pitch without --texture-pitch: {t}");
    }
    for (bad, why) in [
        (
            &["--turn-readout", "1.5"][..],
            "--turn-readout 1.5: outside 0..=1",
        ),
        (
            &["--texture-hz", "1", "--texture-talk", "2"][..],
            "--texture-talk 2: outside 0..=1",
        ),
    ] {
        let mut a = vec!["--features", "prosody"];
        a.extend_from_slice(bad);
        let err = go(train(&a), false);
        assert!(err.contains(why), "{bad:?}: {err}");
    }
    let err = go(train(&["--pause-gain", "0.5"]), false);
    assert!(
        err.contains("need --features prosody, prosody-live, blend or blend-live"),
        "{err}"
    );
}

#[test]
fn a_given_model_on_a_corpus_without_a_manifest_is_scored_on_the_models_statistics() {
    let dir = tempfile::tempdir().expect("tmp");
    synthetic_corpus(dir.path(), false);
    let json = dir.path().join("t.json");
    let model = root().join("assets/model/nod-default.json");
    run_ok(&[
        "eval",
        "--corpus",
        s(dir.path()),
        "--model",
        s(&model),
        "--json",
        s(&json),
    ]);
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&json).expect("json")).expect("parse");
    assert_eq!(v["clips"], 3);
    for m in v["methods"].as_array().expect("methods") {
        // Before: MSE ≈ 1e13 (a zero deviation) and NaN random baselines.
        let mse = m["mse"].as_f64().unwrap_or(f64::NAN);
        assert!(mse.is_finite() && mse < 100.0, "{}: mse {mse}", m["name"]);
        assert!(
            m["cca"].as_f64().is_some_and(f64::is_finite) || m["name"] == "still",
            "{m}"
        );
    }
}

#[test]
fn a_manifest_is_read_strictly() {
    let cases = [
        (
            "clip\tspeaker\tsplit\nplain\ta\ttrain\nquiet\ta\ttrain\nreversed\ta\ttest\nghost\tb\ttest\n",
            "clip ghost is listed but",
        ),
        (
            "clip\tspeaker\tsplit\nplain\ta\ttrain\nplain\ta\ttest\nquiet\ta\ttrain\nreversed\ta\ttest\n",
            "line 3: clip plain is listed twice",
        ),
        (
            "clip\tspeaker\tsplit\nplain\ta\ttrain\nquiet\ta\ttrain\nreversed\ta\ttrain\n",
            "MANIFEST.tsv marks no clip `test`",
        ),
        (
            "clip\tspeaker\tsplit\nplain\ta\ttrain\nquiet\t\ttrain\nreversed\ta\ttest\n",
            "line 3: clip quiet has no speaker",
        ),
        ("clip\tspeaker\n", "needs `clip` and `split` columns"),
    ];
    let dir = tempfile::tempdir().expect("tmp");
    synthetic_corpus(dir.path(), false);
    let model = root().join("assets/model/nod-default.json");
    for (manifest, needle) in cases {
        std::fs::write(dir.path().join("MANIFEST.tsv"), manifest).expect("manifest");
        let err = run_err(&["eval", "--corpus", s(dir.path()), "--model", s(&model)]);
        assert!(err.contains(needle), "{needle}: {err}");
    }
    // A manifest that is there but cannot be read is an error, not the absence of one.
    let m = dir.path().join("MANIFEST.tsv");
    std::fs::remove_file(&m).expect("rm");
    std::fs::create_dir(&m).expect("a folder where the file should be");
    let err = run_err(&["eval", "--corpus", s(dir.path()), "--model", s(&model)]);
    assert!(err.contains("MANIFEST.tsv: cannot be read"), "{err}");
}
