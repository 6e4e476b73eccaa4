//! `nod speak -` / `--input PATH`: speech as a stream. Here, the streams refused before the head
//! moves (no sound device is needed to see that: each is refused before one is opened). The
//! stream played on a paced sound device, in sync, with stalls and a stream that turns bad
//! mid-speech: `tests/audio.rs`.

mod support;

use std::io::Write;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// `nod speak ARGS` on the simulated head with `input` on its standard input; what it said, and
/// whether it succeeded.
fn speak_stdin(args: &[&str], input: &[u8]) -> (bool, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_nod"))
        .args(["speak", "--sim"])
        .args(args)
        .env("ALSA_CONFIG_PATH", "/nonexistent")
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("nod runs");
    let mut stdin = child.stdin.take().expect("stdin");
    // nod may refuse before reading it all: a broken pipe is then expected.
    let _ = stdin.write_all(input);
    drop(stdin);
    let out = child.wait_with_output().expect("nod ends");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A WAV stream's header as a TTS writes it to a pipe (sizes unknown), 16-bit mono.
fn wav_stream_header(rate: u32) -> Vec<u8> {
    let mut h = b"RIFF\xff\xff\xff\xffWAVEfmt ".to_vec();
    h.extend(16u32.to_le_bytes());
    h.extend(1u16.to_le_bytes());
    h.extend(1u16.to_le_bytes());
    h.extend(rate.to_le_bytes());
    h.extend((rate * 2).to_le_bytes());
    h.extend(2u16.to_le_bytes());
    h.extend(16u16.to_le_bytes());
    h.extend(b"data\xff\xff\xff\xff");
    h
}

/// Refused with `want` in the message, and the head never moved (no run summary).
fn assert_refused(ok: bool, said: &str, want: &str) {
    assert!(!ok, "{said}");
    assert!(said.contains(want), "wanted {want:?}:\n{said}");
    assert!(!said.contains("setpoints"), "the head moved:\n{said}");
}

#[test]
fn a_stream_that_is_not_speech_is_refused_before_the_head_moves() {
    let (ok, said) = speak_stdin(&["-"], b"hello, this is text, not sound\n");
    assert_refused(ok, &said, "not a WAV stream");
    assert_refused(ok, &said, "--format s16le");
    let header = wav_stream_header(22_050);
    let (ok, said) = speak_stdin(&["-"], &header[..30]);
    assert_refused(ok, &said, "ended inside its WAV header (after 30 bytes)");
    let mut float64 = header.clone();
    float64[20] = 3; // IEEE float …
    float64[34] = 64; // … of 64 bits
    let (ok, said) = speak_stdin(&["-"], &float64);
    assert_refused(ok, &said, "64-bit floats");
    let (ok, said) = speak_stdin(&["-"], &wav_stream_header(4_000));
    assert_refused(ok, &said, "4000 Hz");
}

#[test]
fn flags_that_do_not_fit_the_speech_are_refused_not_ignored() {
    let raw = [0u8; 3200];
    for (args, want) in [
        (
            &["-", "--format", "s16le"][..],
            "raw PCM needs its rate: add --rate",
        ),
        (&["-", "--rate", "16000"], "--rate is for raw PCM"),
        (
            &["-", "--lookahead-ms", "9999"],
            "--lookahead-ms: the lookahead must be 0..=5000 ms",
        ),
        (&["-", "--wait-s", "0"], "--wait-s must be"),
        (&["-", "--no-audio"], "--no-audio does not go with a stream"),
        (&["-", "--lockstep"], "--lockstep does not go with a stream"),
        (
            &["-", "--render", "x.mp4"],
            "--render does not go with a stream",
        ),
        (&["--lookahead-ms", "100"], "--lookahead-ms is for a stream"),
        (&["--format", "s16le"], "--format is for a stream"),
    ] {
        let (ok, said) = speak_stdin(args, &raw);
        assert_refused(ok, &said, want);
    }
    // A model that places beats on accents it finds ahead cannot follow a stream it has not
    // heard yet; one that plays its pitch ahead (the bundled file model) can, held back that
    // much, and a shorter hold is refused.
    let dir = tempfile::tempdir().expect("tmp");
    let accented = dir.path().join("accented.json");
    let live = nod::model::Model::from_json(
        include_str!("../assets/model/nod-live.json"),
        std::path::Path::new("live"),
    )
    .expect("the live model");
    (live.with_accent(Some(nod::model::accent::AccentConfig::DEFAULT)))
        .expect("accents")
        .save(&accented)
        .expect("saved");
    let (ok, said) = speak_stdin(&["-", "--model", support::s(&accented)], &raw);
    assert_refused(ok, &said, "for files only");
    let file_model = support::root().join("assets/model/nod-default.json");
    let model = support::s(&file_model);
    let (ok, said) = speak_stdin(&["-", "--model", model, "--lookahead-ms", "100"], &raw);
    assert_refused(ok, &said, "ms of the voice ahead of each frame");
}

#[test]
fn a_stream_that_sends_nothing_is_given_up_on_after_the_wait() {
    // The writer keeps the pipe open and says nothing, as a hung TTS would.
    let mut child = Command::new(env!("CARGO_BIN_EXE_nod"))
        .args(["speak", "--sim", "-", "--wait-s", "0.5"])
        .env("ALSA_CONFIG_PATH", "/nonexistent")
        .stdin(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("nod runs");
    let started = Instant::now();
    let stdin = child.stdin.take();
    let out = child.wait_with_output().expect("nod ends");
    drop(stdin);
    let said = String::from_utf8_lossy(&out.stderr);
    assert_refused(out.status.success(), &said, "no speech arrived in 0.5 s");
    assert!(
        said.contains("waiting for speech on standard input"),
        "{said}"
    );
    assert!(
        started.elapsed() < Duration::from_secs(30),
        "it waited for ever"
    );
}

#[test]
fn a_control_that_is_not_a_named_pipe_is_refused() {
    let file = tempfile::NamedTempFile::new().expect("file");
    let path = file.path().to_str().expect("path");
    let (ok, said) = speak_stdin(&["-", "--control", path], b"");
    assert_refused(ok, &said, "not a named pipe (make one with `mkfifo");
    let (ok, said) = speak_stdin(&["-", "--control", "/nonexistent/ctl"], b"");
    assert_refused(ok, &said, "--control /nonexistent/ctl");
}

#[test]
fn a_named_pipe_that_nobody_opens_is_given_up_on_too() {
    let dir = tempfile::tempdir().expect("tempdir");
    let fifo = dir.path().join("tts.fifo");
    let made = Command::new("mkfifo").arg(&fifo).status().expect("mkfifo");
    assert!(made.success());
    let out = Command::new(env!("CARGO_BIN_EXE_nod"))
        .args(["speak", "--sim", "--wait-s", "0.5", "--input"])
        .arg(&fifo)
        .env("ALSA_CONFIG_PATH", "/nonexistent")
        .output()
        .expect("nod runs");
    let said = String::from_utf8_lossy(&out.stderr);
    assert_refused(out.status.success(), &said, "no speech arrived in 0.5 s");
    assert!(said.contains(&fifo.display().to_string()), "{said}");
}
