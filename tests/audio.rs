//! Audio through the real cpal → ALSA code path, without a sound card: each test writes an
//! ALSA configuration and runs the real `nod` binary with `ALSA_CONFIG_PATH` pointing at it
//! (a child process, so the setting never leaks into other tests).

mod support;

use std::path::Path;
use std::process::{Command, Output};

/// These tests run one at a time: the paced one measures timing, and the others (an unpaced
/// device floods samples as fast as the CPU allows) would disturb it on a 2-core machine.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Runs `nod ARGS` with only the ALSA configuration `conf`.
fn nod_with_alsa(conf: &Path, dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nod"))
        .current_dir(dir)
        .env("ALSA_CONFIG_PATH", conf)
        .args(args)
        .output()
        .expect("nod runs")
}

/// An ALSA configuration whose default playback device records into a WAV file what it passes
/// on to JACK (paced: a sink that takes sound as fast as it comes, such as ALSA's null device,
/// spins its callback thread and, beside a busy computer, writes hundreds of megabytes while
/// nod runs). JACK's ports take floats, so the file holds 32-bit floats, which ALSA's file
/// plugin labels as 32-bit integers ([`played_samples`] reads them as what they are).
fn playback_into(wav: &Path) -> String {
    format!(
        r#"pcm.!default {{
    type plug
    slave.pcm "tofile"
    hint {{ show on description "nod test: playback into a WAV file" }}
}}
pcm.tofile {{
    type file
    slave.pcm "jackout"
    file "{}"
    format "wav"
}}
pcm.jackout {{
    type jack
    playback_ports {{
        0 system:playback_1
    }}
}}
"#,
        wav.display()
    )
}

/// The samples of what [`playback_into`] recorded, as 16-bit integers (exact: each float was
/// an integer sample over 32768).
fn played_samples(wav: &Path) -> Vec<i16> {
    let bytes = std::fs::read(wav).expect("played WAV");
    let data = bytes
        .windows(4)
        .position(|w| w == b"data")
        .expect("a data chunk")
        + 8;
    bytes[data..]
        .chunks_exact(4)
        .map(|b| (f32::from_le_bytes([b[0], b[1], b[2], b[3]]) * 32768.0).round() as i16)
        .collect()
}

#[test]
fn speak_plays_the_speech_bit_exactly_while_the_head_moves() {
    let _one = serial();
    // At the clip's rate: nothing resampled on the way to the file.
    let jack = Jack::start_at("exact", "16000");
    let dir = tempfile::tempdir().expect("tempdir");
    let wav = dir.path().join("played.wav");
    let conf = dir.path().join("asound.conf");
    std::fs::write(&conf, playback_into(&wav)).expect("conf");
    let out = Command::new(env!("CARGO_BIN_EXE_nod"))
        .current_dir(dir.path())
        .env("ALSA_CONFIG_PATH", &conf)
        .env("JACK_DEFAULT_SERVER", &jack.name)
        .args(["speak", "--telemetry", "t.csv"])
        .output()
        .expect("nod runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("playing") && err.contains("Default Audio Device"),
        "{err}"
    );
    let played = played_samples(&wav);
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
    assert!(dir.path().join("t.csv").exists());
}

/// Set in the child [`an_underrun_met_while_writing_loses_no_sound`] runs itself as, with the
/// ALSA configuration it is to play through (the variable is read before cpal opens ALSA, and
/// only a child process can be given it).
const UNDERRUN_CHILD: &str = "NOD_TEST_UNDERRUN_CHILD";

/// Callbacks the child plays, and the ones that stall past the device's buffer.
const UNDERRUN_CALLBACKS: u32 = 100;
const UNDERRUN_STALLS: [u32; 2] = [20, 60];

/// cpal's ALSA backend dropped the period it was writing when the device underran then (a late
/// callback; JACK catching up in bursts beside a busy computer): the listener lost 16 ms of
/// speech. nod's patched cpal writes it after the gap (vendor/cpal/NOD-PATCH.md). A counting
/// ramp is played through ALSA's file plugin in front of JACK, two callbacks sleeping 60 ms
/// (past the 32 ms the device holds): every value must be recorded once, in order.
#[test]
fn an_underrun_met_while_writing_loses_no_sound() {
    if std::env::var_os(UNDERRUN_CHILD).is_some() {
        play_a_ramp_with_stalls();
        return;
    }
    let _one = serial();
    let jack = Jack::start_at("underrun", "16000");
    let dir = tempfile::tempdir().expect("tempdir");
    let wav = dir.path().join("played.wav");
    let conf = dir.path().join("asound.conf");
    std::fs::write(&conf, playback_into(&wav)).expect("conf");
    let out = Command::new(std::env::current_exe().expect("this test's executable"))
        .args([
            "an_underrun_met_while_writing_loses_no_sound",
            "--exact",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(UNDERRUN_CHILD, "1")
        .env("ALSA_CONFIG_PATH", &conf)
        .env("JACK_DEFAULT_SERVER", &jack.name)
        .output()
        .expect("the child runs");
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{said}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The test harness prints its own words on the same line.
    let underruns: u32 = said
        .split("underruns ")
        .nth(1)
        .and_then(|n| n.split_whitespace().next()?.parse().ok())
        .unwrap_or_else(|| panic!("the child says how many underruns it met: {said}"));
    // Without them the test would prove nothing.
    assert!(
        underruns >= 2,
        "each stall underran the device: {underruns}"
    );
    let played: Vec<i16> = played_samples(&wav)
        .into_iter()
        .filter(|s| *s != 0)
        .collect();
    let period = 256;
    assert!(
        played.len() >= (UNDERRUN_CALLBACKS as usize - 2) * period,
        "{} frames recorded",
        played.len()
    );
    for (i, w) in played.windows(2).enumerate() {
        assert_eq!(
            w[1],
            ramp(w[0]),
            "frame {i}: {} follows {} (a period lost or doubled at an underrun)",
            w[1],
            w[0]
        );
    }
    assert_eq!(played[0], 1, "the ramp from its start");
}

/// The ramp's value after `v`: 1, 2, … 30000, 1, … (never 0, which is silence).
fn ramp(v: i16) -> i16 {
    v % 30_000 + 1
}

/// The child of [`an_underrun_met_while_writing_loses_no_sound`]: the ramp through cpal on the
/// default device, 256-frame periods at 16 kHz (JACK's, so nothing is resampled).
fn play_a_ramp_with_stalls() {
    use cpal::traits::{DeviceTrait, HostTrait, StreamTrait};
    use std::sync::atomic::{AtomicU32, Ordering};
    use std::sync::{Arc, mpsc};
    let dev = cpal::default_host()
        .default_output_device()
        .expect("the default device");
    let range = dev
        .supported_output_configs()
        .expect("its configurations")
        .find(|r| {
            r.sample_format() == cpal::SampleFormat::F32
                && r.min_sample_rate() <= 16_000
                && 16_000 <= r.max_sample_rate()
        })
        .expect("f32 at 16 kHz");
    let mut config = range.with_sample_rate(16_000).config();
    config.channels = 1;
    config.buffer_size = cpal::BufferSize::Fixed(256);
    let underruns = Arc::new(AtomicU32::new(0));
    let counted = Arc::clone(&underruns);
    let (done, finished) = mpsc::channel();
    let (mut value, mut calls) = (0i16, 0u32);
    let stream = dev
        .build_output_stream::<f32, _, _>(
            config,
            move |out: &mut [f32], _| {
                calls += 1;
                if calls > UNDERRUN_CALLBACKS {
                    out.fill(0.0);
                    let _ = done.send(());
                    return;
                }
                for v in out.iter_mut() {
                    value = ramp(value);
                    *v = f32::from(value) / 32768.0;
                }
                if UNDERRUN_STALLS.contains(&calls) {
                    std::thread::sleep(std::time::Duration::from_millis(60));
                }
            },
            move |e| {
                if matches!(e.kind(), cpal::ErrorKind::Xrun) {
                    counted.fetch_add(1, Ordering::Relaxed);
                }
            },
            None,
        )
        .expect("the stream");
    stream.play().expect("it plays");
    finished
        .recv_timeout(std::time::Duration::from_secs(30))
        .expect("the callbacks came");
    drop(stream);
    println!("underruns {}", underruns.load(Ordering::Relaxed));
}

#[test]
fn no_audio_device_is_a_clear_error_and_no_audio_runs_silently() {
    let _one = serial();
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
    let _one = serial();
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

/// The bundled sample as raw s16le mono 16 kHz, followed by `pad` seconds of silence.
fn sample_raw(pad_s: f64) -> Vec<u8> {
    let mut s = support::sample_i16();
    s.extend(std::iter::repeat_n(0i16, (pad_s * 16_000.0) as usize));
    s.iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn read_targets(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .expect("targets")
        .lines()
        .map(str::to_string)
        .collect()
}

/// A microphone that is a file (cpal → ALSA `type file` with `infile`), and the same samples
/// on standard input: the live pipeline predicts the same targets, frame for frame.
#[test]
fn listen_from_a_captured_file_and_from_stdin_agree_frame_for_frame() {
    let _one = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let raw = dir.path().join("speech.raw");
    std::fs::write(&raw, sample_raw(2.0)).expect("raw");
    let conf = dir.path().join("asound.conf");
    std::fs::write(
        &conf,
        format!(
            r#"pcm.!default {{
    type file
    slave.pcm "discard"
    file "/dev/null"
    infile "{}"
    format "raw"
    hint {{ show on description "nod test: capture from a file" }}
}}
pcm.discard {{
    type null
}}
"#,
            raw.display()
        ),
    )
    .expect("conf");
    let out = nod_with_alsa(
        &conf,
        dir.path(),
        &[
            "listen",
            "--sim",
            "--duration",
            "1.5",
            "--targets-out",
            "mic.csv",
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("the microphone → the simulated head"), "{err}");
    assert!(
        err.contains("(0 frames of feature lookahead)"),
        "the live model (prosody bank, no lookahead): {err}"
    );

    let mut child = Command::new(env!("CARGO_BIN_EXE_nod"))
        .current_dir(dir.path())
        .args(["listen", "--stdin", "--sim", "--targets-out", "stdin.csv"])
        .stdin(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("nod listen starts");
    let bytes = sample_raw(0.0);
    {
        use std::io::Write;
        let mut stdin = child.stdin.take().expect("stdin");
        stdin.write_all(&bytes).expect("pipe");
    }
    let done = child.wait_with_output().expect("exits");
    let err = String::from_utf8_lossy(&done.stderr);
    assert!(done.status.success(), "{err}");
    assert!(err.contains("398 frames, 0 samples dropped"), "{err}");

    let mic = read_targets(&dir.path().join("mic.csv"));
    let piped = read_targets(&dir.path().join("stdin.csv"));
    assert_eq!(mic[0], "frame,pitch_deg,yaw_deg,roll_deg");
    // The speech's frames (the captured stream goes on into its silence padding).
    let n = 380;
    assert!(
        mic.len() > n && piped.len() > n,
        "{} / {}",
        mic.len(),
        piped.len()
    );
    assert_eq!(
        mic[..n],
        piped[..n],
        "bit-exact capture gives identical predictions"
    );
    let moved = piped[1..]
        .iter()
        .map(|l| {
            l.split(',')
                .nth(2)
                .and_then(|v| v.parse::<f64>().ok())
                .expect("yaw")
        })
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(
        moved > 1.0,
        "the speech moves the head: peak |yaw| target {moved}°"
    );
}

#[test]
fn listen_without_a_microphone_is_a_clear_error() {
    let _one = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let conf = dir.path().join("asound.conf");
    std::fs::write(&conf, "# nothing\n").expect("conf");
    let out = nod_with_alsa(&conf, dir.path(), &["listen", "--sim", "--duration", "1"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--stdin"), "{err}");
}

/// A JACK server on its dummy backend (real-time pacing without a sound card), stopped when
/// dropped. Each test gets its own server name.
struct Jack {
    child: std::process::Child,
    name: String,
}

impl Jack {
    fn start(tag: &str) -> Jack {
        Self::start_at(tag, "48000")
    }

    /// A server at `rate` Hz.
    fn start_at(tag: &str, rate: &str) -> Jack {
        let name = format!("nod-{tag}-{}", std::process::id());
        let child = Command::new("jackd")
            .env("JACK_NO_AUDIO_RESERVATION", "1")
            .args([
                "-n",
                &name,
                "--no-realtime",
                "-d",
                "dummy",
                "-r",
                rate,
                "-p",
                "256",
            ])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .expect("jackd (scripts/setup installs jackd2)");
        // Ready when jack_wait (from jackd2) can reach it: a fixed sleep races a busy machine.
        let ready = Command::new("jack_wait")
            .args(["-s", &name, "-w", "-t", "20"])
            .output()
            .expect("jack_wait (scripts/setup installs jackd2)");
        assert!(
            String::from_utf8_lossy(&ready.stdout).contains("available"),
            "JACK server {name} did not come up: {}",
            String::from_utf8_lossy(&ready.stdout)
        );
        Jack { child, name }
    }
}

impl Drop for Jack {
    fn drop(&mut self) {
        // SIGTERM lets jackd remove its sockets from /dev/shm.
        let _ = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status();
        let _ = self.child.wait();
    }
}

const JACK_CONF: &str = r#"pcm.!default {
    type plug
    slave.pcm "jackout"
    hint { show on description "nod test: JACK dummy backend (paced)" }
}
pcm.jackout {
    type jack
    playback_ports {
        0 system:playback_1
        1 system:playback_2
    }
}
"#;

/// `nod speak`'s goal-arrival − audio-heard offsets (ms) from its sync log, sorted.
fn sync_log_ms(log: &Path) -> Vec<f64> {
    let mut v: Vec<f64> = std::fs::read_to_string(log)
        .expect("sync log")
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .nth(1)
                .and_then(|x| x.parse().ok())
                .expect("offset")
        })
        .collect();
    v.sort_by(f64::total_cmp);
    v
}

/// Median of `nod speak`'s goal-arrival − audio-heard offsets (ms) with this lead, and what
/// it printed.
fn paced_offset_ms(jack: &Jack, dir: &Path, lead_ms: &str) -> (f64, String) {
    let conf = dir.join("jack.conf");
    std::fs::write(&conf, JACK_CONF).expect("conf");
    let log = dir.join(format!("sync{lead_ms}.csv"));
    let out = Command::new(env!("CARGO_BIN_EXE_nod"))
        .current_dir(dir)
        .env("ALSA_CONFIG_PATH", &conf)
        .env("JACK_DEFAULT_SERVER", &jack.name)
        .args(["speak", "--lead-ms", lead_ms, "--sync-log"])
        .arg(&log)
        .output()
        .expect("nod runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let v = sync_log_ms(&log);
    // Of ~390: a stall on a busy machine leaves out up to a device buffer (34) of them.
    assert!(v.len() > 200, "{} setpoints logged", v.len());
    (v[v.len() / 2], err.into_owned())
}

/// Played through a paced device, the goals reach the simulated servos when the matching
/// audio is heard — and exactly `--lead-ms` earlier when asked to lead.
#[test]
fn on_a_paced_device_goals_reach_the_servos_with_the_sound_and_lead_by_the_lead() {
    let _one = serial();
    let jack = Jack::start("sync");
    let dir = tempfile::tempdir().expect("tempdir");
    let (with, said) = paced_offset_ms(&jack, dir.path(), "0");
    // Within the issue's goal (|mean| ≤ 10 ms); runs here land within 3 ms. An underrun on a
    // busy machine delays the rest of the sound (CI once measured −201.8 ms against the stamp
    // taken after it): each goal is measured against when its own stretch was heard.
    assert!(
        with.abs() < 10.0,
        "goal arrival − audio heard, lead 0: {with} ms\n{said}"
    );
    let (ahead, said) = paced_offset_ms(&jack, dir.path(), "100");
    assert!(
        (ahead + 100.0).abs() < 10.0,
        "lead 100 ms: {ahead} ms\n{said}"
    );
}

/// Sync measured from outside nod (scripts/bench_speak_sync, one run per mode): a JACK client
/// records what the paced device played with JACK's frame times, `nod sim --goal-log` stamps the
/// goal packets, both on CLOCK_MONOTONIC; nod's own timestamps play no part. With
/// `--output-latency-ms` set to the latency JACK reports for its device, the goals reach the
/// servos with the sound; the naive wall-clock schedule is measured in the same run.
#[test]
fn measured_from_outside_the_goals_reach_the_servos_with_the_sound_that_was_played() {
    let _one = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let summary = dir.path().join("sync.json");
    let out = Command::new(support::root().join("scripts/bench_speak_sync"))
        .arg("1")
        .env("NOD", env!("CARGO_BIN_EXE_nod"))
        .env(
            "MODES",
            "playback playback-uncorrected wall playback-freeze wall-freeze stream stream-stall \
             stream-stop",
        )
        .env("SUMMARY", &summary)
        .output()
        .expect("scripts/bench_speak_sync runs");
    let said = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "{said}");
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&summary).expect("summary")).expect("json");
    let figure = |mode: &str, key: &str| {
        v[mode][key]
            .as_f64()
            .unwrap_or_else(|| panic!("{mode} {key}: {said}"))
    };
    for mode in [
        "playback",
        "playback-uncorrected",
        "wall",
        "playback-freeze",
        "wall-freeze",
        "stream",
        "stream-stall",
    ] {
        // The run's goals were identified by their content (the reference run's motion).
        assert!(
            figure(mode, "content_residual_ticks") < 1.0,
            "{mode}: {said}"
        );
        // The figures rest on most of the speech: the setpoints whose moment of the file was
        // found in the recording, of those loud enough to be found.
        assert!(
            figure(mode, "setpoints") >= 0.5 * figure(mode, "setpoints_possible"),
            "{mode}: {said}"
        );
    }
    // The goal: |mean| ≤ 10 ms, p95 ≤ 20 ms.
    assert!(figure("playback", "mean_ms").abs() <= 10.0, "{said}");
    assert!(figure("playback", "abs_p95_ms") <= 20.0, "{said}");
    // Without the device's own latency the sound is heard that much later than nod thinks:
    // the measurement sees it (JACK's 512 frames = 10.7 ms). The two figures come from two
    // runs, each with its own few milliseconds of scheduling noise on a loaded machine (a CI
    // run on this machine at half its usual speed measured 6.6 ms): half to one and a half
    // times the latency.
    let latency_ms = 512.0 / 48.0;
    let missed = figure("playback", "mean_ms") - figure("playback-uncorrected", "mean_ms");
    assert!(
        (0.5 * latency_ms..1.5 * latency_ms).contains(&missed),
        "{missed} ms: {said}"
    );
    // The sound server frozen for 300 ms mid-sentence: the head waits for the sound (its
    // queued stretch included), while the naive schedule runs on ~300 ms ahead of it.
    assert!(figure("playback-freeze", "abs_p95_ms") <= 20.0, "{said}");
    assert!(figure("wall-freeze", "median_ms") < -200.0, "{said}");
    // A stream, as a TTS writes it to a pipe: in sync by the same goal, and every stretch of
    // the speech heard once: none skipped, as much loud sound as the file has (the pauses add
    // only silence; the stream runs measured 0.983 to 1.042 of the file's, the windows falling
    // differently on the sound; 0.2 s of speech played twice would add about 8 %).
    for mode in ["stream", "stream-stall"] {
        assert!(figure(mode, "mean_ms").abs() <= 10.0, "{mode}: {said}");
        assert!(figure(mode, "abs_p95_ms") <= 20.0, "{mode}: {said}");
        assert_eq!(figure(mode, "skips"), 0.0, "{mode}: {said}");
        for key in ["loud_ratio_min", "loud_ratio_max"] {
            let r = figure(mode, key);
            assert!((0.97..=1.06).contains(&r), "{mode} {key} {r}: {said}");
        }
    }
    // The first word is heard the hold after it came, plus at most what is between: the
    // feeder's 20 ms chunk, nod's hold of one 16 ms callback and the device's queue of two,
    // and JACK's 10.7 ms (80 ms in all; measured quiet: 42–44 ms without a hold, 220–222 ms
    // with 200 ms).
    for (mode, hold_ms) in [("stream", 0.0), ("stream-stall", 200.0)] {
        let first = figure(mode, "first_sound_ms_max");
        assert!(
            first - hold_ms <= 80.0,
            "{mode}: first sound {first} ms: {said}"
        );
    }
    // Barge-in: `stop` on the control pipe ends the sound within what is queued after it: the
    // watch's 2 ms, the callback being played (16 ms) and the device's two, JACK's 10.7 ms and
    // a pitch period of measuring (70 ms; measured 40–54 ms quiet and 58–63 ms beside
    // `stress-ng --cpu 4`, against the goal of 50), and the head eases to neutral.
    let end = figure("stream-stop", "sound_end_ms_max");
    assert!(
        end <= 70.0,
        "the sound went on {end} ms after `stop`: {said}"
    );
    let stop_said = v["stream-stop"]["said"].as_str().unwrap_or_default();
    assert!(stop_said.contains("(interrupted)"), "{stop_said}");
    // The stall made the sound wait (and the head with it), and nod said so.
    let stall_said = v["stream-stall"]["said"].as_str().unwrap_or_default();
    assert!(stall_said.contains("the speech paused"), "{stall_said}");
}

/// The sound device freezes for 300 ms mid-sentence (jackd stopped with SIGSTOP, as a stalled
/// sound server would): the head waits for the sound, holding its goals and keeping the servos'
/// watchdog fed, and moves with it again when it resumes.
#[test]
fn when_the_sound_freezes_the_head_waits_for_it() {
    use std::io::BufRead;
    let _one = serial();
    let jack = Jack::start("freeze");
    let dir = tempfile::tempdir().expect("tempdir");
    let conf = dir.path().join("jack.conf");
    std::fs::write(&conf, JACK_CONF).expect("conf");
    let log = dir.path().join("sync.csv");
    let mut child = Command::new(env!("CARGO_BIN_EXE_nod"))
        .current_dir(dir.path())
        .env("ALSA_CONFIG_PATH", &conf)
        .env("JACK_DEFAULT_SERVER", &jack.name)
        .args(["speak", "--lead-ms", "0", "--sync-log"])
        .arg(&log)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("nod runs");
    let mut lines = std::io::BufReader::new(child.stderr.take().expect("stderr")).lines();
    let mut said = String::new();
    for line in lines.by_ref() {
        let line = line.expect("stderr");
        said.push_str(&line);
        said.push('\n');
        if line.contains("playing") {
            break;
        }
    }
    // Mid-sentence (the clip is 4 s long), then 300 ms of nothing from the sound device.
    std::thread::sleep(std::time::Duration::from_millis(1200));
    let pid = jack.child.id().to_string();
    let signal = |s: &str| Command::new("kill").args([s, &pid]).status().expect("kill");
    let stopped = std::time::Instant::now();
    signal("-STOP");
    std::thread::sleep(std::time::Duration::from_millis(300));
    signal("-CONT");
    // What the freeze really was: on a loaded machine the `kill`s themselves take a while.
    let frozen_ms = stopped.elapsed().as_secs_f64() * 1e3;
    for line in lines {
        said.push_str(&line.expect("stderr"));
        said.push('\n');
    }
    assert!(child.wait().expect("nod ends").success(), "{said}");
    assert!(said.contains("audio clock jumped"), "{said}");
    let held: u64 = said
        .split("held the goals for ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no hold reported:\n{said}"));
    // The head waited: at least half the freeze (the stall is seen within ~100 ms of the last
    // callback). No upper bound here: on a loaded machine jackd (not real-time) resumes late and
    // the sound stands still for longer than the signals' 300 ms (beside `stress-ng --cpu 4`:
    // 60 to 79 periods held for a 307 ms freeze, with goals 0.05 ms from the sound), so how long
    // the head may hold is what the sound did, which the sync measure below checks: holding on
    // after the sound resumed would make the goals late.
    assert!(
        held >= 15,
        "froze {frozen_ms:.0} ms, held {held} periods\n{said}"
    );
    // Still in sync, by the issue's measures, over every setpoint whose sound's time is known.
    let v = sync_log_ms(&log);
    assert!(v.len() > 250, "{} setpoints measured\n{said}", v.len());
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let mut abs: Vec<f64> = v.iter().map(|x| x.abs()).collect();
    abs.sort_by(f64::total_cmp);
    let p95 = abs[abs.len() * 95 / 100];
    assert!(
        mean.abs() <= 10.0 && p95 <= 20.0,
        "mean {mean} ms, p95 {p95} ms\n{said}"
    );
}

/// `nod speak -` on the simulated head with the paced JACK device, fed by `feed` (a shell
/// pipeline writing the stream to standard output); what it said, whether it succeeded, and
/// its telemetry's rows.
fn speak_stream(tag: &str, feed: &str, args: &[&str]) -> (bool, String, Vec<Vec<f64>>) {
    let jack = Jack::start(tag);
    let dir = tempfile::tempdir().expect("tempdir");
    let conf = dir.path().join("jack.conf");
    std::fs::write(&conf, JACK_CONF).expect("conf");
    let nod = env!("CARGO_BIN_EXE_nod");
    let out = Command::new("bash")
        .current_dir(dir.path())
        .env("ALSA_CONFIG_PATH", &conf)
        .env("JACK_DEFAULT_SERVER", &jack.name)
        .arg("-c")
        .arg(format!(
            "set -o pipefail; {feed} | '{nod}' speak - --telemetry t.csv {}",
            args.join(" ")
        ))
        .output()
        .expect("bash runs");
    let said = String::from_utf8_lossy(&out.stderr).into_owned();
    let rows = std::fs::read_to_string(dir.path().join("t.csv"))
        .map(|csv| support::parse_csv(&csv).1)
        .unwrap_or_default();
    (out.status.success(), said, rows)
}

/// A real text-to-speech engine's stream (espeak-ng writes a WAV header whose sizes are
/// placeholders to a pipe): played as it arrives, the head moving with it in sync, by nod's
/// own measure over the simulated servos' goal arrivals (`tests/audio.rs`'s outside measure
/// covers streams too), and back at neutral at the end.
#[test]
fn a_tts_stream_is_spoken_as_it_arrives_with_the_head_in_sync() {
    let _one = serial();
    let (ok, said, rows) = speak_stream(
        "tts",
        "espeak-ng --stdout 'The head moves with the voice, nodding on the stressed words, and is still in the pauses.'",
        &["--lead-ms", "0", "--sync-log", "sync.csv"],
    );
    assert!(ok, "{said}");
    assert!(
        said.contains("waiting for speech on standard input"),
        "{said}"
    );
    assert!(
        said.contains("ready: the stream (22050 Hz, 1 channel)"),
        "{said}"
    );
    let sync = said
        .lines()
        .find(|l| l.contains("goal arrival − audio heard"))
        .unwrap_or_else(|| panic!("no sync figures:\n{said}"));
    let figure = |key: &str| -> f64 {
        sync.split(key)
            .nth(1)
            .and_then(|r| r.split_whitespace().next())
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("{key} in {sync}"))
    };
    let setpoints = figure("over ");
    assert!(setpoints > 300.0, "{sync}");
    assert!(figure("mean ").abs() <= 10.0, "{sync}");
    assert!(figure("p95 ") <= 20.0, "{sync}");
    let moved = rows.iter().map(|r| r[1].abs()).fold(0.0f64, f64::max);
    assert!(
        moved > 0.5,
        "the head nodded with the voice: peak pitch {moved}°"
    );
    let last = rows.last().expect("telemetry");
    assert!(
        last[1..4].iter().all(|a| a.abs() < 0.1),
        "ends at neutral: {last:?}"
    );
}

/// A stream that turns bad mid-speech (a float sample that is not a sound): the sound stops,
/// the head eases to neutral, and nod says why and fails.
#[test]
fn a_stream_that_turns_bad_mid_speech_stops_at_neutral_with_the_reason() {
    let _one = serial();
    let feed = r#"python3 -c '
import math, struct, sys
o = sys.stdout.buffer
o.write(b"RIFF\xff\xff\xff\xffWAVEfmt " + struct.pack("<IHHIIHH", 16, 3, 1, 16000, 64000, 4, 32) + b"data\xff\xff\xff\xff")
o.write(b"".join(struct.pack("<f", 0.3 * math.sin(i * 0.05) * (1 + math.sin(i / 800))) for i in range(24000)))
o.write(struct.pack("<f", float("nan")) * 100)
o.flush()
'"#;
    let (ok, said, rows) = speak_stream("bad", feed, &[]);
    assert!(!ok, "{said}");
    assert!(said.contains("holds NaN"), "{said}");
    assert!(said.contains("eased to neutral"), "{said}");
    assert!(
        said.contains("simulated head:"),
        "the run's summary:\n{said}"
    );
    let last = rows.last().expect("telemetry");
    assert!(
        last[1..4].iter().all(|a| a.abs() < 0.1),
        "ends at neutral: {last:?}"
    );
}
