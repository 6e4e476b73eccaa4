//! Trajectory-HMM model files end to end: `nod train --method hmm-…` on a small corpus, then
//! `nod predict`, `nod speak` and `nod listen` with the file, and the refusals.

mod support;

use nod::audio::SpeechFile;
use nod::features::extract;
use nod::hmm::file::HmmModel;
use support::corpus::synthetic_corpus;
use support::{nod, parse_csv, s, sample_i16, sample_wav};

fn ok(args: &[&str]) -> String {
    let out = nod(args);
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "nod {args:?}: {err}");
    err
}

fn refused(args: &[&str]) -> String {
    let out = nod(args);
    assert!(!out.status.success(), "nod {args:?} should fail");
    String::from_utf8_lossy(&out.stderr).to_string()
}

#[test]
fn an_hmm_model_is_trained_and_drives_predict_speak_and_listen() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    synthetic_corpus(d, false);
    let model = d.join("hmm.json");
    let err = ok(&[
        "train",
        "--corpus",
        s(d),
        "--method",
        "hmm-kmeans8",
        "--all-clips",
        "-o",
        s(&model),
    ]);
    assert!(err.contains("trained hmm-kmeans8 on 3 clips"), "{err}");
    let file: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&model).expect("model")).expect("json");
    assert_eq!(file["format"], "nod-hmm");
    assert_eq!(file["labels"]["scheme"], "kmeans8");
    assert_eq!(
        file["labels"]["centroids_deg"].as_array().map(Vec::len),
        Some(8)
    );
    assert_eq!(file["states"], 7);
    let ll = file["training"]["embedded_log_likelihood"]
        .as_array()
        .expect("passes");
    assert_eq!(ll.len(), 3);
    let loaded = HmmModel::load(&model).expect("loads");

    // predict: the library's prediction on the same features, as CSV.
    let csv = d.join("p.csv");
    ok(&[
        "predict",
        s(&sample_wav()),
        "--model",
        s(&model),
        "-o",
        s(&csv),
    ]);
    let (header, rows) = parse_csv(&std::fs::read_to_string(&csv).expect("csv"));
    assert_eq!(header, ["time_s", "pitch_deg", "yaw_deg", "roll_deg"]);
    let audio = SpeechFile::read_all(&sample_wav()).expect("speech");
    let frames = extract(&audio, &loaded.features).expect("features");
    let want = loaded.predict(&frames.iter().map(|f| f.features).collect::<Vec<_>>());
    assert_eq!(rows.len(), want.len());
    for (r, w) in rows.iter().zip(&want) {
        for k in 0..3 {
            assert!((r[k + 1] - f64::from(w[k])).abs() < 1e-4, "{r:?} vs {w:?}");
        }
    }
    let spread = |k: usize| {
        let v: Vec<f64> = rows.iter().map(|r| r[k + 1]).collect();
        v.iter().copied().fold(f64::MIN, f64::max) - v.iter().copied().fold(f64::MAX, f64::min)
    };
    assert!((0..3).any(|k| spread(k) > 0.1), "the HMM's head moves");

    // speak: the simulated head follows the file.
    let telemetry = d.join("t.csv");
    let err = ok(&[
        "speak",
        s(&sample_wav()),
        "--model",
        s(&model),
        "--sim",
        "--lockstep",
        "--telemetry",
        s(&telemetry),
    ]);
    assert!(err.contains("simulated head"), "{err}");
    assert!(telemetry.exists());

    // listen: every frame is decided, the last ones when the input ends.
    let raw: Vec<u8> = sample_i16().iter().flat_map(|v| v.to_le_bytes()).collect();
    let pcm = d.join("speech.raw");
    std::fs::write(&pcm, raw).expect("raw");
    let targets = d.join("targets.csv");
    let listen = ["listen", "--input", s(&pcm), "--sim"];
    let with_model = ["--model", s(&model)];
    let err = ok(&[&listen[..], &with_model, &["--targets-out", s(&targets)]].concat());
    assert!(
        err.contains("then 50 frames of trajectory-HMM decoder lag"),
        "{err}"
    );
    let (_, live) = parse_csv(&std::fs::read_to_string(&targets).expect("targets"));
    assert_eq!(live.len(), frames.len(), "every frame decided once");
    assert!(live.iter().enumerate().all(|(i, r)| r[0] == i as f64));
    // Fixed-lag decisions follow the whole-utterance ones: the live motion stays near the file's.
    let worst = (live.iter().zip(&rows))
        .flat_map(|(l, r)| (1..4).map(move |k| (l[k] - r[k]).abs()))
        .fold(0.0, f64::max);
    let range = (0..3).map(spread).fold(0.0, f64::max);
    assert!(worst <= range, "live {worst} vs a range of {range}");
    // A shorter lag, as asked; a network has none to set.
    let err = ok(&[&listen[..], &with_model, &["--hmm-lag", "10"]].concat());
    assert!(
        err.contains("then 10 frames of trajectory-HMM decoder lag"),
        "{err}"
    );
    let err = refused(&[&listen[..], &["--hmm-lag", "10"]].concat());
    assert!(err.contains("--hmm-lag: the model is a network"), "{err}");
    let err = refused(&[&listen[..], &with_model, &["--hmm-lag", "501"]].concat());
    assert!(err.contains("--hmm-lag must be 0..=500 frames"), "{err}");

    // The library's live pipeline: each decided frame goes out with its own speech flag, not
    // the flag of the frame 50 frames newer; the speech has a second of silence either side,
    // so the flag changes.
    let silence = vec![0i16; 16_000];
    let padded: Vec<i16> = [&silence[..], &sample_i16(), &silence[..]].concat();
    let samples: Vec<f32> = padded.iter().map(|&v| f32::from(v) / 32768.0).collect();
    let padded_frames = extract(&samples, &loaded.features).expect("features");
    let mut gate = nod::features::prosody::SpeechGate::default();
    let want: Vec<bool> = (padded_frames.iter())
        .map(|f| gate.push(f.log_energy).0)
        .collect();
    let predictor = nod::model::Predictor::Hmm(loaded.clone());
    let bytes: Vec<u8> = padded.iter().flat_map(|v| v.to_le_bytes()).collect();
    let source = nod::audio::capture::from_reader(std::io::Cursor::new(bytes), 16_000);
    let mut live_targets = nod::live::LiveTargets::new(source, &predictor, true).expect("pipeline");
    let mut t = 0.0;
    while (live_targets.stats.predictions.len() < want.len()) && t < 20.0 {
        nod::bus::control::Targets::at(&mut live_targets, t);
        t += 0.01;
        std::thread::sleep(std::time::Duration::from_micros(50));
    }
    assert_eq!(
        live_targets.stats.speech, want,
        "each frame's own speech flag"
    );
    assert!(
        want.iter().any(|&s| s) && want.iter().any(|&s| !s),
        "speech and pauses"
    );

    // What an HMM file cannot do is refused, not ignored.
    let err = refused(&[
        "predict",
        s(&sample_wav()),
        "--model",
        s(&model),
        "--unsmoothed",
    ]);
    assert!(err.contains("no output smoothing to leave out"), "{err}");
    let err = refused(&["eval", "--corpus", s(d), "--model", s(&model)]);
    assert!(err.contains("--model takes a network"), "{err}");
}

#[test]
fn hmm_training_refuses_network_options_and_other_features() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    synthetic_corpus(d, false);
    let out = d.join("x.json");
    for (extra, want) in [
        (&["--linear"][..], "--linear only apply to the network"),
        (
            &["--hidden", "20"][..],
            "--hidden only apply to the network",
        ),
        (
            &["--features", "prosody"][..],
            "the HMMs' audio streams are the paper's",
        ),
    ] {
        let mut args = vec![
            "train",
            "--corpus",
            s(d),
            "--method",
            "hmm-hand4",
            "-o",
            s(&out),
        ];
        args.extend_from_slice(extra);
        let err = refused(&args);
        assert!(err.contains(want), "{extra:?}: {err}");
    }
    assert!(!out.exists(), "nothing written");
}
