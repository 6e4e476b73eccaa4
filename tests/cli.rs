//! `nod features` end to end: the real binary on real speech, in every WAV layout it accepts.

mod support;
use nod::audio::SpeechFile;
use nod::features::{FeatureConfig, extract, feature_names};
use support::{nod, parse_csv, sample_i16, sample_wav, write_wav};

fn spec(rate: u32, channels: u16, bits: u16, float: bool) -> hound::WavSpec {
    hound::WavSpec {
        channels,
        sample_rate: rate,
        bits_per_sample: bits,
        sample_format: if float {
            hound::SampleFormat::Float
        } else {
            hound::SampleFormat::Int
        },
    }
}

fn features_of(path: &std::path::Path, raw: bool) -> (Vec<String>, Vec<Vec<f64>>) {
    let p = path.to_str().expect("utf-8 path");
    let args: Vec<&str> = if raw {
        vec!["features", "--raw", p]
    } else {
        vec!["features", p]
    };
    let out = nod(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    parse_csv(&String::from_utf8(out.stdout).expect("utf-8"))
}

#[test]
fn writes_the_42_features_with_a_header_exactly_as_the_library() {
    let dir = tempfile::tempdir().expect("tmp");
    let out_path = dir.path().join("f.csv");
    let wav = sample_wav();
    let out = nod(&[
        "features",
        wav.to_str().expect("path"),
        "-o",
        out_path.to_str().expect("path"),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (header, rows) = parse_csv(&std::fs::read_to_string(&out_path).expect("written"));
    let mut expected = vec!["time_s".to_string()];
    expected.extend(feature_names());
    assert_eq!(header, expected);
    assert_eq!(header[14], "log_f0");
    assert_eq!(header[15], "d_c1");
    assert_eq!(header[42], "dd_log_f0");
    let lib = extract(
        &SpeechFile::read_all(&wav).expect("read"),
        &FeatureConfig::default(),
    )
    .expect("extract");
    assert_eq!(rows.len(), lib.len());
    for (row, f) in rows.iter().zip(&lib) {
        assert!((row[0] - f.time_s()).abs() < 1e-4);
        for (v, l) in row[1..].iter().zip(&f.features) {
            // Shortest round-trip formatting: the CSV holds the exact f32.
            assert_eq!(*v as f32, *l);
        }
    }
    // Nothing but the output file is left in the directory.
    assert_eq!(std::fs::read_dir(dir.path()).expect("dir").count(), 1);
}

#[test]
fn raw_mode_writes_mfcc_energy_f0_and_voicing() {
    let (header, rows) = features_of(&sample_wav(), true);
    let mut expected = vec!["time_s".to_string()];
    expected.extend((1..=12).map(|i| format!("c{i}")));
    expected.extend(["log_energy", "f0_hz", "voiced"].map(String::from));
    assert_eq!(header, expected);
    assert_eq!(rows.len(), 398);
    let voiced = rows.iter().filter(|r| r[15] == 1.0).count();
    assert!(voiced > 150 && voiced < 300, "{voiced}");
    for r in &rows {
        assert!(r[15] == 0.0 || r[15] == 1.0);
        assert_eq!(r[14] == 0.0, r[15] == 0.0, "f0 is 0 exactly where unvoiced");
        assert!(r[14] == 0.0 || (60.0..=500.0).contains(&r[14]));
    }
}

#[test]
fn every_lossless_layout_of_the_same_audio_gives_identical_features() {
    let dir = tempfile::tempdir().expect("tmp");
    let s16 = sample_i16();
    let reference = features_of(&sample_wav(), false);
    let path = |name: &str| dir.path().join(name);
    write_wav(
        &path("i24.wav"),
        spec(16_000, 1, 24, false),
        &s16.iter().map(|&s| i32::from(s) << 8).collect::<Vec<_>>(),
    );
    write_wav(
        &path("i32.wav"),
        spec(16_000, 1, 32, false),
        &s16.iter().map(|&s| i32::from(s) << 16).collect::<Vec<_>>(),
    );
    write_wav(
        &path("f32.wav"),
        spec(16_000, 1, 32, true),
        &s16.iter()
            .map(|&s| f32::from(s) / 32768.0)
            .collect::<Vec<_>>(),
    );
    write_wav(
        &path("stereo.wav"),
        spec(16_000, 2, 16, false),
        &s16.iter().flat_map(|&s| [s, s]).collect::<Vec<_>>(),
    );
    write_wav(
        &path("six.wav"),
        spec(16_000, 6, 16, false),
        &s16.iter().flat_map(|&s| [s; 6]).collect::<Vec<_>>(),
    );
    for name in ["i24.wav", "i32.wav", "f32.wav", "stereo.wav", "six.wav"] {
        assert_eq!(features_of(&path(name), false), reference, "{name}");
    }
}

/// Pearson correlation.
fn corr(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
    cov / (va * vb).sqrt()
}

#[test]
fn other_rates_and_8_bit_are_resampled_to_the_same_features() {
    let dir = tempfile::tempdir().expect("tmp");
    let (_, reference) = features_of(&sample_wav(), true);
    // Not lossless, so compare closely rather than exactly: a 48 kHz version (linear
    // interpolation ×3, which dulls the top octave) and an 8-bit version (~48 dB SNR).
    let s16 = sample_i16();
    let up48: Vec<i16> = s16
        .windows(2)
        .flat_map(|w| {
            let (a, b) = (f64::from(w[0]), f64::from(w[1]));
            [0.0, 1.0 / 3.0, 2.0 / 3.0].map(|t| (a + (b - a) * t).round() as i16)
        })
        .collect();
    write_wav(
        &dir.path().join("48k.wav"),
        spec(48_000, 1, 16, false),
        &up48,
    );
    let eight: Vec<i8> = s16.iter().map(|&s| (s >> 8) as i8).collect();
    write_wav(
        &dir.path().join("u8.wav"),
        spec(16_000, 1, 8, false),
        &eight,
    );
    for name in ["48k.wav", "u8.wav"] {
        let (_, rows) = features_of(&dir.path().join(name), true);
        assert!(
            rows.len().abs_diff(reference.len()) <= 1,
            "{name}: {} frames",
            rows.len()
        );
        let n = rows.len().min(reference.len());
        // Frames within 30 dB of the loudest: below that, 8-bit quantisation noise dominates.
        let loudest = reference.iter().map(|x| x[13]).fold(f64::MIN, f64::max);
        let loud: Vec<usize> = (0..n)
            .filter(|&i| reference[i][13] > loudest - 7.0)
            .collect();
        let column = |r: &[Vec<f64>], c: usize| loud.iter().map(|&i| r[i][c]).collect::<Vec<_>>();
        let (e, c1) = (
            corr(&column(&rows, 13), &column(&reference, 13)),
            corr(&column(&rows, 1), &column(&reference, 1)),
        );
        eprintln!(
            "{name}: {} loud frames, energy r = {e:.4}, c1 r = {c1:.4}",
            loud.len()
        );
        assert!(loud.len() > 200 && e > 0.99 && c1 > 0.95, "{name}");
        let both: Vec<(f64, f64)> = rows[..n]
            .iter()
            .zip(&reference[..n])
            .filter(|(a, b)| a[15] == 1.0 && b[15] == 1.0)
            .map(|(a, b)| (a[14], b[14]))
            .collect();
        let close = both
            .iter()
            .filter(|(a, b)| (a - b).abs() < 0.05 * b)
            .count();
        assert!(
            both.len() > 150 && close as f64 > 0.95 * both.len() as f64,
            "{name}: F0 {close}/{}",
            both.len()
        );
    }
}

/// Reads a `.npy` of float64 (frames × columns) as nod writes it.
fn read_npy(path: &std::path::Path) -> ndarray::Array2<f64> {
    ndarray_npy::read_npy(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn numpy_outputs_hold_the_same_numbers_as_the_csv_under_the_same_names() {
    let dir = tempfile::tempdir().expect("tmp");
    let wav = sample_wav();
    let w = wav.to_str().expect("path");
    let (header, rows) = features_of(&wav, false);
    let npy = dir.path().join("f.npy");
    let npz = dir.path().join("f.npz");
    for out in [&npy, &npz] {
        let r = nod(&["features", w, "-o", out.to_str().expect("path")]);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    }
    let table = read_npy(&npy);
    assert_eq!(table.dim(), (rows.len(), header.len()));
    for (row, got) in rows.iter().zip(table.rows()) {
        assert!((row[0] - got[0]).abs() < 1e-4, "time");
        // Every feature the exact f32 the CSV spells.
        for (v, g) in row[1..].iter().zip(got.iter().skip(1)) {
            assert_eq!(*v as f32, *g as f32);
            assert_eq!(f64::from(*g as f32), *g, "stored as that f32's value");
        }
    }
    let mut z = ndarray_npy::NpzReader::new(std::fs::File::open(&npz).expect("npz")).expect("zip");
    let mut names = z.names().expect("names");
    names.sort();
    let mut want = header.clone();
    want.sort();
    assert_eq!(names, want);
    let c1: ndarray::Array1<f64> = z.by_name("c1").expect("c1");
    assert_eq!(c1, table.column(1));

    // Predictions: the CSV's 4 decimals of the same values.
    let traj = dir.path().join("t.npy");
    let r = nod(&["predict", w, "-o", traj.to_str().expect("path")]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let csv = nod(&["predict", w]);
    let (h, csv_rows) = parse_csv(&String::from_utf8(csv.stdout).expect("utf-8"));
    assert_eq!(h, ["time_s", "pitch_deg", "yaw_deg", "roll_deg"]);
    let t = read_npy(&traj);
    assert_eq!(t.nrows(), csv_rows.len());
    for (row, got) in csv_rows.iter().zip(t.rows()) {
        for (v, g) in row.iter().zip(got.iter()) {
            assert!((v - g).abs() <= 0.5e-4 + 1e-9, "{v} vs {g}");
        }
    }
    // A folder that does not exist: refused before any work, nothing written.
    let bad = dir.path().join("no/such/f.npy");
    let r = nod(&["features", w, "-o", bad.to_str().expect("path")]);
    assert!(!r.status.success());
    assert!(String::from_utf8_lossy(&r.stderr).contains("no/such"));
}
