//! Bad input through the real binary: a clear error naming the problem (exit status 1, never a
//! panic's 101), no output file left behind — or correct output where the input is valid but odd.

mod support;
use std::path::Path;
use std::process::Output;
use support::{nod, parse_csv, wav_bytes, write_wav};

fn run_to_file(input: &Path, dir: &Path) -> (Output, bool) {
    let out_path = dir.join("out.csv");
    let out = nod(&[
        "features",
        input.to_str().expect("path"),
        "-o",
        out_path.to_str().expect("path"),
    ]);
    (out, out_path.exists())
}

fn assert_clear_error(input: &Path, dir: &Path, needle: &str) {
    let (out, written) = run_to_file(input, dir);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains(needle), "expected {needle:?} in: {stderr}");
    assert!(
        stderr.contains(input.file_name().and_then(|n| n.to_str()).expect("name")),
        "names the file: {stderr}"
    );
    assert!(!written, "no output file after an error");
    let leftovers: Vec<_> = std::fs::read_dir(dir)
        .expect("dir")
        .map(|e| e.expect("entry").file_name())
        .collect();
    assert!(
        leftovers
            .iter()
            .all(|n| n.to_string_lossy().ends_with(".wav")),
        "left behind: {leftovers:?}"
    );
}

fn pcm16(samples: &[i16]) -> Vec<u8> {
    samples.iter().flat_map(|s| s.to_le_bytes()).collect()
}

#[test]
fn missing_empty_and_non_wav_files() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    assert_clear_error(&d.join("absent.wav"), d, "No such file");
    std::fs::write(d.join("empty.wav"), b"").expect("write");
    assert_clear_error(&d.join("empty.wav"), d, "the file is empty");
    std::fs::write(
        d.join("text.wav"),
        b"this is not audio, just some words in a file\n",
    )
    .expect("write");
    assert_clear_error(&d.join("text.wav"), d, "not a valid WAV file");
    std::fs::write(
        d.join("header.wav"),
        &wav_bytes(1, 1, 16_000, 16, 0, &[])[..20],
    )
    .expect("write");
    assert_clear_error(&d.join("header.wav"), d, "not a valid WAV file");
}

#[test]
fn truncated_and_zero_channel_headers() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let data = pcm16(&vec![1000i16; 16_000]);
    // Declares 16000 frames, holds 6000.
    std::fs::write(
        d.join("truncated.wav"),
        wav_bytes(1, 1, 16_000, 16, 32_000, &data[..12_000]),
    )
    .expect("write");
    assert_clear_error(
        &d.join("truncated.wav"),
        d,
        "truncated: the header declares 16000 frames but the data ends after 6000",
    );
    std::fs::write(
        d.join("nochan.wav"),
        wav_bytes(1, 0, 16_000, 16, 32_000, &data),
    )
    .expect("write");
    assert_clear_error(&d.join("nochan.wav"), d, "zero channels");
    std::fs::write(d.join("norate.wav"), wav_bytes(1, 1, 0, 16, 32_000, &data)).expect("write");
    assert_clear_error(&d.join("norate.wav"), d, "sample rate of 0 Hz");
    std::fs::write(
        d.join("f64.wav"),
        wav_bytes(3, 1, 16_000, 64, 64_000, &[0u8; 64_000]),
    )
    .expect("write");
    assert_clear_error(&d.join("f64.wav"), d, "unsupported sample format");
}

#[test]
fn nan_and_infinity_in_a_float_wav_are_named() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let spec = hound::WavSpec {
        channels: 2,
        sample_rate: 16_000,
        bits_per_sample: 32,
        sample_format: hound::SampleFormat::Float,
    };
    for (name, bad) in [("nan.wav", f32::NAN), ("inf.wav", f32::INFINITY)] {
        // Well past the first output chunk: the error must still leave no file.
        let mut samples = vec![0.1f32; 2 * 40_000];
        samples[2 * 30_000 + 1] = bad;
        write_wav(&d.join(name), spec, &samples);
        let value = if bad.is_nan() { "NaN" } else { "inf" };
        assert_clear_error(
            &d.join(name),
            d,
            &format!("frame 30000, channel 1 holds {value}, not a finite sample"),
        );
    }
}

#[test]
fn silence_clipping_and_tiny_files_give_correct_output() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: 16_000,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let rows = |name: &str| {
        let (out, written) = run_to_file(&d.join(name), d);
        assert!(
            out.status.success() && written,
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let text = std::fs::read_to_string(d.join("out.csv")).expect("csv");
        parse_csv(&text).1
    };
    write_wav(&d.join("silence.wav"), spec, &vec![0i16; 32_000]);
    let silent = rows("silence.wav");
    assert_eq!(silent.len(), 198);
    assert!(silent.iter().flatten().all(|v| v.is_finite()));
    // Digital silence: floored energy, constant features, zero deltas, F0 at its default.
    assert!(
        silent
            .iter()
            .all(|r| r[13] == 0.0 && r[27] == 0.0 && r[42] == 0.0)
    );
    assert!(silent.iter().all(|r| (r[14] - 120f64.ln()).abs() < 1e-6));

    // A hard-clipped 150 Hz tone at full scale: finite, voiced at 150 Hz.
    let clipped: Vec<i16> = (0..32_000)
        .map(|i| {
            let v = 3.0 * (2.0 * std::f64::consts::PI * 150.0 * f64::from(i) / 16_000.0).sin();
            (v.clamp(-1.0, 1.0) * 32767.0) as i16
        })
        .collect();
    write_wav(&d.join("clipped.wav"), spec, &clipped);
    let r = rows("clipped.wav");
    assert!(r.iter().flatten().all(|v| v.is_finite()));
    let out = nod(&[
        "features",
        "--raw",
        d.join("clipped.wav").to_str().expect("path"),
    ]);
    let (_, raw) = parse_csv(&String::from_utf8(out.stdout).expect("utf-8"));
    let mid = &raw[20..170];
    assert!(
        mid.iter()
            .all(|f| f[15] == 1.0 && (f[14] - 150.0).abs() < 1.5),
        "F0 of the clipped tone"
    );

    // Shorter than one window: a header and no frames.
    write_wav(&d.join("tiny.wav"), spec, &[5i16; 300]);
    assert!(rows("tiny.wav").is_empty());
}

/// VmHWM (peak resident memory) of a running process, kB.
fn peak_rss_kb(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

#[test]
fn a_three_hour_file_streams_in_bounded_memory() {
    use std::io::{BufRead, BufReader};
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("three_hours.wav");
    // 8 kHz, 8-bit: 86 MB on disk; exercises resampling too. A syllable-like tone burst every
    // second, silence between.
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: 8_000,
        bits_per_sample: 8,
        sample_format: hound::SampleFormat::Int,
    };
    let seconds = 3 * 3600;
    let mut w = hound::WavWriter::create(&path, spec).expect("create");
    for i in 0..seconds * 8_000u32 {
        let t = f64::from(i % 8_000) / 8_000.0;
        let v = if t < 0.3 {
            60.0 * (2.0 * std::f64::consts::PI * 140.0 * t).sin()
        } else {
            0.0
        };
        w.write_sample(v as i8).expect("write");
    }
    w.finalize().expect("finalize");

    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_nod"))
        .args(["features", "--raw", path.to_str().expect("path")])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    let pid = child.id();
    let stdout = child.stdout.take().expect("stdout");
    let (mut lines, mut peak_kb) = (0u64, 0u64);
    for line in BufReader::new(stdout).lines() {
        line.expect("line");
        lines += 1;
        if lines % 50_000 == 0
            && let Some(kb) = peak_rss_kb(pid)
        {
            peak_kb = peak_kb.max(kb);
        }
    }
    let status = child.wait().expect("wait");
    assert!(status.success());
    let frames = (u64::from(seconds) * 16_000 - 400) / 160 + 1;
    assert_eq!(lines, frames + 1, "header + every frame");
    eprintln!("peak RSS {peak_kb} kB over {frames} frames");
    assert!(peak_kb > 0 && peak_kb < 64 * 1024, "peak RSS {peak_kb} kB");
}

#[test]
fn huge_float_samples_and_rates_outside_the_range_are_refused() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let spec = |rate| hound::WavSpec {
        channels: 1,
        sample_rate: rate,
        bits_per_sample: 32,
        sample_format: hound::SampleFormat::Float,
    };
    // Finite but absurd: before, 1e38 gave log_energy = inf and NaN predictions with exit 0.
    let mut samples = vec![0.1f32; 16_000];
    samples[5_000] = 1e38;
    write_wav(&d.join("huge.wav"), spec(16_000), &samples);
    assert_clear_error(
        &d.join("huge.wav"),
        d,
        "frame 5000, channel 0 holds 100000000000000000000000000000000000000, not a finite sample within ±1000",
    );
    // Past full scale but plausible (an unnormalised mix) is read, and gives finite features.
    let loud: Vec<f32> = (0..16_000).map(|i| 3.0 * (i as f32 * 0.05).sin()).collect();
    write_wav(&d.join("loud.wav"), spec(16_000), &loud);
    let (out, written) = run_to_file(&d.join("loud.wav"), d);
    assert!(
        out.status.success() && written,
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (_, rows) = parse_csv(&std::fs::read_to_string(d.join("out.csv")).expect("csv"));
    assert!(rows.iter().flatten().all(|v| v.is_finite()));
    std::fs::remove_file(d.join("out.csv")).expect("rm");
    for rate in [1, 7, 7_999, 384_001] {
        let name = format!("rate{rate}.wav");
        std::fs::write(d.join(&name), wav_bytes(1, 1, rate, 16, 4, &[0, 0, 0, 0])).expect("write");
        assert_clear_error(
            &d.join(&name),
            d,
            &format!("the sample rate is {rate} Hz; nod reads 8000..=384000 Hz"),
        );
    }
}

#[test]
fn a_failing_run_prints_nothing_on_standard_output() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let mut samples = vec![0.1f32; 40_000];
    samples[30_000] = f32::NAN;
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: 16_000,
        bits_per_sample: 32,
        sample_format: hound::SampleFormat::Float,
    };
    write_wav(&d.join("nan.wav"), spec, &samples);
    let out = nod(&["features", d.join("nan.wav").to_str().expect("path")]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        out.stdout.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
}

/// Runs nod in an empty folder (no robot.toml), expecting exit status 1; returns stderr.
fn fails_in_empty_dir(args: &[&str]) -> String {
    let dir = tempfile::tempdir().expect("tmp");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_nod"))
        .args(args)
        .current_dir(dir.path())
        .output()
        .expect("nod runs");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_ne!(
        out.status.code(),
        Some(0),
        "{args:?} must not succeed: {err}"
    );
    assert_ne!(out.status.code(), Some(101), "{args:?} panicked: {err}");
    err
}

#[test]
fn a_given_port_or_robot_file_is_honoured_or_refused_never_replaced() {
    // Before: with no robot.toml these scanned and moved the simulated head, exit 0.
    for cmd in [
        vec!["scan", "--port", "/dev/ttyNONEXIST"],
        vec!["jog", "pitch", "--to", "5", "--port", "/dev/ttyNONEXIST"],
        vec!["config", "apply", "--port", "/dev/ttyNONEXIST"],
        vec!["speak", "--no-audio", "--port", "/dev/ttyNONEXIST"],
    ] {
        let err = fails_in_empty_dir(&cmd);
        assert!(
            err.contains("/dev/ttyNONEXIST: cannot open the serial port"),
            "{cmd:?}: {err}"
        );
    }
    for cmd in [
        vec!["config", "check", "--robot", "typo.toml"],
        vec!["speak", "--no-audio", "--robot", "typo.toml"],
        vec!["scan", "--robot", "typo.toml"],
        vec!["limits", "x.csv", "--robot", "typo.toml"],
        #[cfg(feature = "sim")]
        vec!["sim", "--robot", "typo.toml"],
    ] {
        let err = fails_in_empty_dir(&cmd);
        assert!(err.contains("typo.toml: No such file"), "{cmd:?}: {err}");
    }
    let err = fails_in_empty_dir(&["scan", "--sim", "--port", "/dev/ttyUSB0"]);
    assert!(err.contains("cannot be used with"), "{err}");
}

#[test]
fn flags_that_would_do_nothing_are_refused() {
    for (cmd, needle) in [
        (
            vec!["jog", "pitch", "--to", "NaN"],
            "NaN is not a finite angle",
        ),
        (
            vec!["jog", "pitch", "--step", "inf"],
            "inf is not a finite angle",
        ),
        (
            vec!["speak", "--no-audio", "--lead-ms", "10"],
            "'--no-audio' cannot be used with '--lead-ms <MS>'",
        ),
        (
            vec!["speak", "--no-audio", "--audio-device", "x"],
            "cannot be used with '--audio-device <NAME>'",
        ),
        (
            vec!["speak", "--no-audio", "--output-latency-ms", "10"],
            "cannot be used with '--output-latency-ms <MS>'",
        ),
        (
            vec!["speak", "--output-latency-ms", "2000"],
            "2000 ms is outside 0..=1000",
        ),
        (
            vec!["speak", "--lockstep", "--sync-log", "s.csv"],
            "cannot be used with '--sync-log <CSV>'",
        ),
        (
            vec!["limits", "t.csv", "--model", "m.json"],
            "not used: t.csv is a trajectory, not speech",
        ),
    ] {
        let err = fails_in_empty_dir(&cmd);
        assert!(err.contains(needle), "{cmd:?}: {err}");
    }
}

#[cfg(feature = "sim")]
#[test]
fn lockstep_says_the_sound_is_not_played() {
    let out = nod(&["speak", "--lockstep"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("--lockstep runs faster than real time: the sound is not played"),
        "{err}"
    );
}

#[cfg(feature = "sim")]
#[test]
fn telemetry_far_in_the_future_or_going_back_is_refused_before_rendering() {
    let dir = tempfile::tempdir().expect("tmp");
    let head = "time_s,pitch_goal_deg,yaw_goal_deg,roll_goal_deg,pitch_deg,yaw_deg,roll_deg\n";
    for (body, needle) in [
        (
            "0,0,0,0,0,0,0\n10000000,0,0,0,1,1,1\n",
            "line 3: time 10000000 s is more than 14400 s",
        ),
        (
            "1,0,0,0,0,0,0\n0.5,0,0,0,1,1,1\n",
            "line 3: time 0.5 goes back",
        ),
    ] {
        let t = dir.path().join("t.csv");
        std::fs::write(&t, format!("{head}{body}")).expect("csv");
        let mp4 = dir.path().join("o.mp4");
        let out = nod(&[
            "render",
            t.to_str().expect("p"),
            "-o",
            mp4.to_str().expect("p"),
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{err}");
        assert!(err.contains(needle), "{needle}: {err}");
        assert!(!mp4.exists());
    }
}

#[test]
fn nod_limits_on_short_or_far_reaching_input_reports_or_refuses_without_panicking() {
    let dir = tempfile::tempdir().expect("tmp");
    let head = "time_s,pitch_deg,yaw_deg,roll_deg\n";
    for rows in [1usize, 30, 49] {
        let body: String = (0..rows)
            .map(|i| format!("{},1,2,3\n", i as f64 * 0.01))
            .collect();
        let t = dir.path().join(format!("r{rows}.csv"));
        std::fs::write(&t, format!("{head}{body}")).expect("csv");
        let out = nod(&["limits", t.to_str().expect("p")]);
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{rows} rows: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        // A still input has no delay: "—", not the window's edge (500.0 ms).
        assert_eq!(text.matches('—').count(), 3, "{rows} rows: {text}");
    }
    for wav in [0usize, 1] {
        let w = dir.path().join(format!("w{wav}.wav"));
        std::fs::write(
            &w,
            wav_bytes(1, 1, 16_000, 16, 2 * wav as u32, &vec![0; 2 * wav]),
        )
        .expect("wav");
        let out = nod(&["limits", w.to_str().expect("p")]);
        assert_ne!(
            out.status.code(),
            Some(101),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let t = dir.path().join("far.csv");
    std::fs::write(&t, format!("{head}0,1,2,3\n1e9,1,2,3\n")).expect("csv");
    let out = nod(&["limits", t.to_str().expect("p")]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("line 3: time_s = 1000000000 is outside")
    );
}
