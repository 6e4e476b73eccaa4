//! Audio through the real cpal → ALSA code path, without a sound card: each test writes an
//! ALSA configuration and runs the real `nod` binary with `ALSA_CONFIG_PATH` pointing at it
//! (a child process, so the setting never leaks into other tests).

mod support;

use std::path::Path;
use std::process::{Command, Output};

/// Runs `nod ARGS` with only the ALSA configuration `conf`.
fn nod_with_alsa(conf: &Path, dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nod"))
        .current_dir(dir)
        .env("ALSA_CONFIG_PATH", conf)
        .args(args)
        .output()
        .expect("nod runs")
}

/// An ALSA configuration whose default playback device writes a WAV file (unpaced).
fn playback_into(wav: &Path) -> String {
    format!(
        r#"pcm.!default {{
    type plug
    slave.pcm "tofile"
    hint {{ show on description "nod test: playback into a WAV file" }}
}}
pcm.tofile {{
    type file
    slave.pcm "discard"
    file "{}"
    format "wav"
}}
pcm.discard {{
    type null
}}
"#,
        wav.display()
    )
}

#[test]
fn speak_plays_the_speech_bit_exactly_while_the_head_moves() {
    let dir = tempfile::tempdir().expect("tempdir");
    let wav = dir.path().join("played.wav");
    let conf = dir.path().join("asound.conf");
    std::fs::write(&conf, playback_into(&wav)).expect("conf");
    let out = nod_with_alsa(&conf, dir.path(), &["speak", "--telemetry", "t.csv"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("playing") && err.contains("Default Audio Device"),
        "{err}"
    );
    let played: Vec<i16> = hound::WavReader::open(&wav)
        .expect("played WAV")
        .samples::<i16>()
        .map(|s| s.expect("sample"))
        .collect();
    let original = support::sample_i16();
    assert!(
        played.len() >= original.len(),
        "{} < {}",
        played.len(),
        original.len()
    );
    assert!(
        played[..original.len()] == original[..],
        "bit-exact playback"
    );
    assert!(
        played[original.len()..].iter().all(|s| *s == 0),
        "silence after the speech"
    );
    // This device is not paced (it takes samples as fast as they come), so the head's clock
    // ran fast too: the telemetry exists, its timing means nothing here.
    assert!(dir.path().join("t.csv").exists());
}

#[test]
fn no_audio_device_is_a_clear_error_and_no_audio_runs_silently() {
    let dir = tempfile::tempdir().expect("tempdir");
    let conf = dir.path().join("asound.conf");
    // A configuration with no PCM devices at all: like a machine without a sound card.
    std::fs::write(&conf, "# nothing\n").expect("conf");
    let out = nod_with_alsa(&conf, dir.path(), &["speak", "--sim"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--no-audio"), "{err}");
    let out = nod_with_alsa(&conf, dir.path(), &["speak", "--sim", "--no-audio"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn an_unknown_audio_device_names_the_ones_there_are() {
    let dir = tempfile::tempdir().expect("tempdir");
    let wav = dir.path().join("played.wav");
    let conf = dir.path().join("asound.conf");
    std::fs::write(&conf, playback_into(&wav)).expect("conf");
    let out = nod_with_alsa(
        &conf,
        dir.path(),
        &["speak", "--audio-device", "speakers-7"],
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no audio output device named `speakers-7`"),
        "{err}"
    );
}
