//! What a file model reads ahead of the voice, through the real binary: the pitch advance, the
//! tapped pitch readout and the accents shape the motion `nod train` writes as asked, bad
//! settings are refused with nothing written, and live audio refuses every such model.

mod support;
use std::path::Path;
use support::corpus::synthetic_corpus;
use support::{nod, parse_csv, root, run_err, run_ok, s, sample_wav};

/// `nod train --linear --features blend` on the corpus in `d` into `out`, with `extra`.
fn train(d: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "train",
        "--corpus",
        s(d),
        "-o",
        s(out),
        "--linear",
        "--features",
        "blend",
    ];
    args.extend_from_slice(extra);
    nod(&args)
}

/// `extra` refused with `why`, and no model written.
fn refused(d: &Path, extra: &[&str], why: &str) {
    let out = train(d, &d.join("bad.json"), extra);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains(why), "{err}");
    assert!(!d.join("bad.json").exists(), "nothing written");
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(p).expect("model")).expect("json")
}

/// The model's prediction for the bundled sample, rows of (time, pitch, yaw, roll).
fn predict(m: &Path) -> Vec<Vec<f64>> {
    parse_csv(&run_ok(&["predict", s(&sample_wav()), "--model", s(m)])).1
}

/// Live audio has no future: `models` are refused with the reason before the head moves.
fn refused_live(d: &Path, models: &[&Path]) {
    let pcm = d.join("silence.raw");
    std::fs::write(&pcm, vec![0u8; 32_000]).expect("pcm");
    for model in models {
        let err = run_err(&["listen", "--input", s(&pcm), "--sim", "--model", s(model)]);
        assert!(err.contains("ms ahead of the voice"), "{err}");
        assert!(
            !err.contains("nod listen:"),
            "refused before starting: {err}"
        );
    }
}
#[test]
fn pitch_taps_and_advance_shape_the_pitch_in_files_and_are_refused_live() {
    let dir = tempfile::tempdir().expect("tmp");
    synthetic_corpus(dir.path(), true);
    let d = dir.path();
    let (plain, ahead) = (d.join("plain.json"), d.join("ahead.json"));
    assert!(train(d, &plain, &[]).status.success());
    assert!(
        train(d, &ahead, &["--pitch-advance-ms", "300"])
            .status
            .success()
    );
    assert_eq!(json(&ahead)["pitch_advance_ms"], 300);
    assert!(
        json(&plain)["pitch_advance_ms"].is_null(),
        "no advance, no field"
    );
    // Same readout, so frame t's pitch is the plain model's at t + 30 frames (the last frame
    // held); yaw and roll are the plain model's.
    let (p, a) = (predict(&plain), predict(&ahead));
    assert_eq!(p.len(), a.len());
    let last = p.len() - 1;
    for t in 0..p.len() {
        assert_eq!(a[t][1], p[(t + 30).min(last)][1], "pitch, frame {t}");
        assert_eq!(a[t][2..], p[t][2..], "yaw and roll, frame {t}");
    }
    for (ms, why) in [
        ("1500", "--pitch-advance-ms: 1500 ms is more than 1000 ms"),
        (
            "405",
            "--pitch-advance-ms: 405 ms is not a whole number of 10 ms frames",
        ),
    ] {
        refused(d, &["--pitch-advance-ms", ms], why);
    }
    // Taps: the pitch is the tapped readout's, yaw and roll stay the frame readout's.
    let tapped = d.join("tapped.json");
    assert!(
        train(d, &tapped, &["--pitch-taps=-10,0,20"])
            .status
            .success()
    );
    let v = json(&tapped);
    assert_eq!(v["pitch_taps"]["frames"], serde_json::json!([-10, 0, 20]));
    assert_eq!(
        v["pitch_taps"]["weights"].as_array().map(Vec::len),
        Some(3 * 42 + 1)
    );
    let t = predict(&tapped);
    assert!(
        t.iter().zip(&p).all(|(t, p)| t[2..] == p[2..]),
        "yaw and roll"
    );
    assert!(t.iter().zip(&p).any(|(t, p)| t[1] != p[1]), "its own pitch");
    for (taps, why) in [
        (
            "--pitch-taps=20,0",
            "--pitch-taps: taps [20, 0] are not strictly ascending",
        ),
        (
            "--pitch-taps=0,500",
            "--pitch-taps: a tap at 500 frames is beyond ±200",
        ),
    ] {
        refused(d, &[taps], why);
    }
    refused(
        d,
        &["--method", "hmm-hand4", "--pitch-advance-ms", "300"],
        "--pitch-advance-ms only apply to the network",
    );
    // The bundled file model plays its pitch ahead.
    let bundled = root().join("assets/model/nod-default.json");
    refused_live(d, &[&ahead, &tapped, &bundled]);
}

#[test]
fn accents_give_stressed_syllables_a_beat_in_files_and_are_refused_live() {
    let dir = tempfile::tempdir().expect("tmp");
    synthetic_corpus(dir.path(), true);
    let d = dir.path();
    let (plain, accented) = (d.join("plain.json"), d.join("accented.json"));
    assert!(train(d, &plain, &[]).status.success());
    assert!(train(d, &accented, &["--accents"]).status.success());
    assert_eq!(
        json(&accented)["accent"],
        serde_json::json!({"threshold": 0.3, "hold_ms": 160, "nod_deg": 2.0, "delay_ms": 80})
    );
    assert!(json(&plain)["accent"].is_null(), "no accents, no field");
    // The motion changes only around beats, each at most ±160 ms, and at each beat the head
    // is on the plain model's course (yaw, roll) with the 2° nod on its pitch.
    let (p, a) = (predict(&plain), predict(&accented));
    assert_eq!(p.len(), a.len());
    let differs: Vec<bool> = p.iter().zip(&a).map(|(p, a)| p != a).collect();
    let mut runs: Vec<(usize, usize)> = Vec::new();
    for (t, &x) in differs.iter().enumerate() {
        match runs.last_mut() {
            Some(run) if x && run.1 == t => run.1 = t + 1,
            _ if x => runs.push((t, t + 1)),
            _ => {}
        }
    }
    assert!(!runs.is_empty(), "the sample has accents");
    for &(start, end) in &runs {
        assert!(end - start <= 33, "a beat's hold spans {start}..{end}");
        let nodded = (start..end).any(|t| {
            (a[t][1] - p[t][1] - 2.0).abs() < 0.01
                && (a[t][2] - p[t][2]).abs() < 0.01
                && (a[t][3] - p[t][3]).abs() < 0.01
        });
        assert!(
            nodded,
            "the beat in {start}..{end} nods 2° on the plain course"
        );
    }
    let flat = d.join("flat.json");
    assert!(
        train(d, &flat, &["--accents", "--accent-nod-deg", "0"])
            .status
            .success()
    );
    assert_eq!(json(&flat)["accent"]["nod_deg"], 0.0);
    refused(
        d,
        &["--accents", "--accent-nod-deg", "12"],
        "--accent-nod-deg: accent nod 12° is outside ±10°",
    );
    refused(
        d,
        &["--method", "hmm-hand4", "--accents"],
        "--accents only apply to the network",
    );
    let bad = d.join("bad.json");
    let paper = nod(&[
        "train",
        "--corpus",
        s(d),
        "-o",
        s(&bad),
        "--linear",
        "--features",
        "standard",
        "--accents",
    ]);
    let err = String::from_utf8_lossy(&paper.stderr);
    assert_eq!(paper.status.code(), Some(1), "{err}");
    assert!(err.contains("--accents: the paper's features"), "{err}");
    assert!(!bad.exists(), "nothing written");
    refused_live(d, &[&accented]);
}
