//! Helpers shared by nod's integration tests.
#![allow(dead_code)]

pub mod corpus;
pub mod head;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
}

/// The bundled real-speech sample.
pub fn sample_wav() -> PathBuf {
    root().join("assets/speech/arctic_a0007.wav")
}

/// Runs the real `nod` binary.
pub fn nod(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nod"))
        .args(args)
        .output()
        .expect("nod runs")
}

/// Whether the tests run as root (`id -u` is 0): what another user may do is tried then.
pub fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
}

/// A path as the `&str` an argument list takes.
pub fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// Runs `nod` with `args`, which must succeed; its standard output.
pub fn run_ok(args: &[&str]) -> String {
    let out = nod(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8")
}

/// Runs `nod` with `args`, which must fail cleanly (exit code 1); its standard error.
pub fn run_err(args: &[&str]) -> String {
    let out = nod(args);
    assert_eq!(
        out.status.code(),
        Some(1),
        "{args:?} should fail cleanly: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A WAV file's bytes with a hand-written header, so that tests can declare anything
/// (zero channels, more data than present, …). `format` 1 = PCM, 3 = IEEE float.
pub fn wav_bytes(
    format: u16,
    channels: u16,
    rate: u32,
    bits: u16,
    declared_data: u32,
    data: &[u8],
) -> Vec<u8> {
    let block = u32::from(channels) * u32::from(bits / 8);
    let mut b = Vec::with_capacity(44 + data.len());
    b.extend_from_slice(b"RIFF");
    b.extend_from_slice(&(36 + declared_data).to_le_bytes());
    b.extend_from_slice(b"WAVEfmt ");
    b.extend_from_slice(&16u32.to_le_bytes());
    b.extend_from_slice(&format.to_le_bytes());
    b.extend_from_slice(&channels.to_le_bytes());
    b.extend_from_slice(&rate.to_le_bytes());
    b.extend_from_slice(&(rate * block).to_le_bytes());
    b.extend_from_slice(&(block as u16).to_le_bytes());
    b.extend_from_slice(&bits.to_le_bytes());
    b.extend_from_slice(b"data");
    b.extend_from_slice(&declared_data.to_le_bytes());
    b.extend_from_slice(data);
    b
}

/// The bundled sample's 16-bit samples.
pub fn sample_i16() -> Vec<i16> {
    hound::WavReader::open(sample_wav())
        .expect("sample")
        .samples::<i16>()
        .map(|s| s.expect("sample"))
        .collect()
}

/// Writes a WAV with hound.
pub fn write_wav<S: hound::Sample + Copy>(path: &Path, spec: hound::WavSpec, samples: &[S]) {
    let mut w = hound::WavWriter::create(path, spec).expect("create");
    for &s in samples {
        w.write_sample(s).expect("write");
    }
    w.finalize().expect("finalize");
}

/// Parses a CSV written by `nod` into its header and numeric rows; an empty field (the
/// simulator's telemetry before a goal is commanded) is NaN.
pub fn parse_csv(text: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap_or_default()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|v| match v {
                    "" => f64::NAN,
                    v => v.parse::<f64>().expect("number"),
                })
                .collect()
        })
        .collect();
    (header, rows)
}

/// A JSON array of numbers.
pub fn numbers(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

/// A committed JSON fixture, by its path from the workspace root.
pub fn fixture_json(path: &str) -> serde_json::Value {
    let text = std::fs::read_to_string(root().join(path)).expect("fixture");
    serde_json::from_str(&text).expect("fixture json")
}

/// A JSON array of 3-number rows.
pub fn rows3(x: &serde_json::Value) -> Vec<[f64; 3]> {
    x.as_array()
        .expect("rows")
        .iter()
        .map(|r| std::array::from_fn(|k| r[k].as_f64().expect("number")))
        .collect()
}

/// What a rater following `rate(kind, clip, method)` answers, as the page saves it.
pub fn study_answers(
    key: &nod::study::Key,
    rater: usize,
    rate: impl Fn(nod::study::Kind, usize, usize) -> (u8, u8),
) -> nod::study::answers::Answers {
    use nod::study::answers::{Answer, Answers, FORMAT, check};
    let answers: Vec<Answer> = key.playlists[rater - 1]
        .iter()
        .map(|code| {
            let v = key.video(code).expect("video");
            let (natural, sync) = rate(v.kind, v.clip, v.method);
            Answer {
                code: code.clone(),
                natural,
                sync,
            }
        })
        .collect();
    Answers {
        format: FORMAT.into(),
        study: key.study.clone(),
        rater,
        check: check(&key.study, rater, &answers),
        answers,
    }
}
