//! The streaming API: any chunking gives exactly the batch frames, each released after the
//! documented lookahead, in bounded memory.

use nod::audio::SpeechFile;
use nod::features::{FeatureConfig, FeatureError, FeatureStream, Frame, ParallelStream, extract};
mod support;
use proptest::prelude::*;
use std::sync::OnceLock;
use support::sample_wav;

fn speech() -> &'static [f32] {
    static AUDIO: OnceLock<Vec<f32>> = OnceLock::new();
    AUDIO.get_or_init(|| SpeechFile::read_all(&sample_wav()).expect("sample"))
}

fn batch() -> &'static [Frame] {
    static FRAMES: OnceLock<Vec<Frame>> = OnceLock::new();
    FRAMES.get_or_init(|| extract(speech(), &FeatureConfig::default()).expect("batch"))
}

/// Calls `push` with `audio` cut in chunks cycling through `sizes`, and the samples pushed so
/// far after each.
fn in_chunks(audio: &[f32], sizes: &[usize], mut push: impl FnMut(&[f32], u64)) {
    let mut at = 0usize;
    for &n in sizes.iter().cycle() {
        if at >= audio.len() {
            break;
        }
        let end = (at + n).min(audio.len());
        push(&audio[at..end], end as u64);
        at = end;
    }
}

/// Streams `audio` in chunks cycling through `sizes`, recording when each frame came out.
fn streamed(audio: &[f32], sizes: &[usize], cfg: &FeatureConfig) -> (Vec<Frame>, Vec<u64>) {
    let mut s = FeatureStream::new(cfg).expect("stream");
    let (mut frames, mut released_at) = (Vec::new(), Vec::new());
    in_chunks(audio, sizes, |chunk, at| {
        s.push(chunk).expect("push");
        while let Some(f) = s.pop() {
            frames.push(f);
            released_at.push(at);
        }
    });
    s.finish();
    while let Some(f) = s.pop() {
        frames.push(f);
        released_at.push(u64::MAX);
    }
    (frames, released_at)
}

/// `audio` through the two-thread stream in chunks cycling through `sizes`.
fn parallel(audio: &[f32], sizes: &[usize], cfg: &FeatureConfig) -> Vec<Frame> {
    let mut s = ParallelStream::new(cfg).expect("stream");
    let mut frames = Vec::new();
    in_chunks(audio, sizes, |chunk, _| {
        s.push(chunk).expect("push");
        frames.extend(std::iter::from_fn(|| s.pop()));
    });
    s.finish().expect("finish");
    frames.extend(std::iter::from_fn(|| s.pop()));
    frames
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn the_two_thread_stream_gives_the_one_thread_frames(
        sizes in prop::collection::vec(1usize..5000, 1..8),
        front_end in 0usize..4,
    ) {
        let cfg = [
            FeatureConfig::default(),
            FeatureConfig::prosody(),
            FeatureConfig::prosody_live(),
            FeatureConfig::blend(),
        ][front_end]
            .clone();
        let (serial, _) = streamed(speech(), &[speech().len()], &cfg);
        prop_assert!(serial.len() > 100);
        prop_assert_eq!(parallel(speech(), &sizes, &cfg), serial);
    }

    #[test]
    fn any_chunking_of_real_speech_gives_the_batch_frames(
        sizes in prop::collection::vec(1usize..3000, 1..8)
    ) {
        let (frames, _) = streamed(speech(), &sizes, &FeatureConfig::default());
        prop_assert_eq!(frames.len(), batch().len());
        for (a, b) in frames.iter().zip(batch()) {
            prop_assert_eq!(a, b);
        }
    }

    #[test]
    fn any_chunking_of_any_signal_gives_the_batch_frames(
        seed in any::<u32>(),
        len in 0usize..6000,
        sizes in prop::collection::vec(1usize..700, 1..6)
    ) {
        // Noise bursts, tones and silence: exercises voicing changes, edges and short inputs.
        let mut state = seed;
        let audio: Vec<f32> = (0..len).map(|i| {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            let noise = (state >> 8) as f32 / (1u32 << 24) as f32 - 0.5;
            match (i / 800) % 3 {
                0 => 0.3 * (i as f32 * 0.09).sin() + 0.01 * noise,
                1 => 0.5 * noise,
                _ => 0.0,
            }
        }).collect();
        let cfg = FeatureConfig::default();
        let whole = extract(&audio, &cfg).expect("batch");
        let (frames, _) = streamed(&audio, &sizes, &cfg);
        prop_assert_eq!(frames, whole);
    }
}

#[test]
fn frames_are_released_exactly_after_the_documented_lookahead() {
    let cfg = FeatureConfig::default();
    let s = FeatureStream::new(&cfg).expect("stream");
    // One sample at a time: each frame must appear at exactly its release point.
    let (frames, released_at) = streamed(speech(), &[1], &cfg);
    let n = speech().len() as u64;
    for (f, &at) in frames.iter().zip(&released_at) {
        let due = s.release_after_samples(f.index);
        if due <= n {
            assert_eq!(at, due, "frame {}", f.index);
        } else {
            assert_eq!(
                at,
                u64::MAX,
                "frame {} needs the end of the stream",
                f.index
            );
        }
    }
    // The documented figure: 19 frames of context plus the pitch window's reach.
    assert_eq!(s.lookahead_frames(), 19);
    let latency_ms = (s.release_after_samples(0) as f64 / 16.0) - 12.5;
    assert!((latency_ms - 216.9).abs() < 0.1, "{latency_ms}");
}

#[test]
fn frame_count_follows_the_htk_convention() {
    let cfg = FeatureConfig::default();
    for n in [0usize, 1, 399, 400, 401, 559, 560, 4000] {
        let frames = extract(&vec![0.1; n], &cfg).expect("extract");
        let expected = if n < 400 { 0 } else { (n - 400) / 160 + 1 };
        assert_eq!(frames.len(), expected, "{n} samples");
        assert!(frames.iter().enumerate().all(|(i, f)| f.index == i as u64));
    }
}

#[test]
fn memory_stays_bounded_on_a_long_stream() {
    let mut s = FeatureStream::new(&FeatureConfig::default()).expect("stream");
    let audio = speech();
    let mut most = 0;
    for _ in 0..50 {
        for chunk in audio.chunks(4096) {
            s.push(chunk).expect("push");
            while s.pop().is_some() {}
            most = most.max(s.buffered_samples());
        }
    }
    // 200 s of audio; the buffers never hold more than a few compaction periods.
    assert!(most < 40_000, "{most}");
}

/// The prosody front ends stream like the paper's: any chunking gives the batch frames, each
/// frame is released exactly when documented, and the file preset's features are the bank's
/// output 9 frames later.
#[test]
fn the_prosody_front_ends_stream_exactly_and_look_ahead_as_documented() {
    for cfg in [
        FeatureConfig::prosody(),
        FeatureConfig::prosody_live(),
        FeatureConfig::blend(),
        FeatureConfig::blend_live(),
    ] {
        let whole = extract(speech(), &cfg).expect("batch");
        assert_eq!(whole.len(), batch().len());
        for sizes in [&[1usize][..], &[7, 160, 999], &[4096]] {
            let (frames, released_at) = streamed(speech(), sizes, &cfg);
            assert_eq!(frames, whole, "chunks {sizes:?}");
            if sizes == [1] {
                let s = FeatureStream::new(&cfg).expect("stream");
                let n = speech().len() as u64;
                for (f, &at) in frames.iter().zip(&released_at) {
                    let due = s.release_after_samples(f.index);
                    assert_eq!(
                        at,
                        if due <= n { due } else { u64::MAX },
                        "frame {}",
                        f.index
                    );
                }
            }
        }
    }
    let live = FeatureStream::new(&FeatureConfig::prosody_live()).expect("stream");
    assert_eq!(live.lookahead_frames(), 0);
    let release_ms = (live.release_after_samples(1000) as f64 - (160.0 * 1000.0 + 200.0)) / 16.0;
    assert!((release_ms - 21.9).abs() < 0.1, "{release_ms}");
    assert_eq!(
        FeatureStream::new(&FeatureConfig::prosody())
            .expect("stream")
            .lookahead_frames(),
        10
    );

    let ahead = extract(speech(), &FeatureConfig::prosody()).expect("batch");
    let mut now = FeatureConfig::prosody();
    now.prosody_lookahead_frames = 0;
    let now = extract(speech(), &now).expect("batch");
    for k in 0..ahead.len() {
        let later = &now[(k + 9).min(now.len() - 1)];
        assert_eq!(ahead[k].features, later.features, "frame {k}");
        assert_eq!(
            (ahead[k].index, ahead[k].log_energy),
            (now[k].index, now[k].log_energy)
        );
    }
}

/// Live audio runs the same model stage as a file: the bundled live model's output, neck
/// included, frame for frame as `nod predict` computes it.
#[test]
fn live_output_follows_the_file_pipeline_through_the_neck() {
    use nod::audio::capture::from_reader;
    use nod::live::LiveTargets;
    use nod::model::Model;
    let model = Model::from_json(
        include_str!("../assets/model/nod-live.json"),
        std::path::Path::new("bundled"),
    )
    .expect("model");
    assert!(model.neck.is_some(), "the live model has a neck");
    follows_the_file(&model, |source, predictor| {
        LiveTargets::new(source, predictor, true).expect("pipeline")
    });
    // With its pitch 150 ms ahead: live audio refuses it, a stream held back takes it and plays
    // what the file would, the last 15 frames holding the last pitch.
    let ahead = model.with_pitch_advance(150).expect("advance");
    let predictor = nod::model::Predictor::Network(ahead.clone());
    let source = from_reader(std::io::Cursor::new(Vec::new()), 16_000);
    let refused = LiveTargets::new(source, &predictor, true)
        .err()
        .map(|e| e.to_string());
    assert!(
        refused
            .as_deref()
            .is_some_and(|e| e.contains("plays its pitch 150 ms ahead")),
        "{refused:?}"
    );
    follows_the_file(&ahead, |source, predictor| {
        let mut live = LiveTargets::held(source, predictor, true).expect("held");
        assert_eq!(live.lag_frames(), 15);
        live.read_ahead(0.25);
        live
    });
}

/// `model` on the bundled speech through the live pipeline `start` makes, against
/// `nod predict`'s output, frame for frame.
fn follows_the_file<'m>(
    model: &nod::model::Model,
    start: impl for<'a> Fn(
        nod::audio::capture::Source,
        &'a nod::model::Predictor,
    ) -> nod::live::LiveTargets<'a>,
) {
    use nod::audio::capture::from_reader;
    use nod::bus::control::Targets;
    let pcm: Vec<i16> = hound::WavReader::open(sample_wav())
        .expect("wav")
        .samples::<i16>()
        .map(|s| s.expect("sample"))
        .collect();
    let audio: Vec<f32> = pcm.iter().map(|&s| f32::from(s) / 32768.0).collect();
    let frames = extract(&audio, &model.features).expect("batch");
    let features: Vec<_> = frames.iter().map(|f| f.features).collect();
    let want = model.predict_smoothed(&features);
    let raw = model.predict(&features);
    let bytes: Vec<u8> = pcm.iter().flat_map(|s| s.to_le_bytes()).collect();
    let source = from_reader(std::io::Cursor::new(bytes), 16_000);
    let predictor = nod::model::Predictor::Network(model.clone());
    let mut live = start(source, &predictor);
    let end = audio.len() as f64 / 16_000.0 + 1.0;
    let mut t = 0.0;
    while t < end && live.stats.predictions.len() < want.len() {
        live.at(t);
        t += 0.01;
        std::thread::sleep(std::time::Duration::from_micros(50));
    }
    let got = &live.stats.predictions;
    assert_eq!(got.len(), want.len(), "every frame predicted");
    let mut neck_moved = 0.0f32;
    for (index, angles) in got {
        let i = *index as usize;
        for k in 0..3 {
            assert!((angles[k] - want[i][k]).abs() < 1e-3, "frame {i} axis {k}");
            neck_moved = neck_moved.max((want[i][k] - raw[i][k]).abs());
        }
    }
    assert!(
        neck_moved > 0.1,
        "the neck changes the output ({neck_moved}°)"
    );
}

#[test]
fn the_two_thread_stream_refuses_bad_samples_and_late_pushes() {
    let mut s = ParallelStream::new(&FeatureConfig::default()).expect("stream");
    s.push(&[0.1; 1000]).expect("push");
    let mut bad = vec![0.0; 50];
    bad[7] = f32::NAN;
    match s.push(&bad) {
        Err(FeatureError::NonFinite { index: 1007, value }) => assert!(value.is_nan()),
        other => panic!("expected NonFinite at 1007, got {other:?}"),
    }
    // The refused chunk left nothing behind: the stream goes on as if it had not come.
    s.push(&[0.1; 1000]).expect("push after a refused chunk");
    s.finish().expect("finish");
    let frames: Vec<Frame> = std::iter::from_fn(|| s.pop()).collect();
    assert_eq!(
        frames,
        extract(&[0.1; 2000], &FeatureConfig::default()).expect("batch")
    );
    assert_eq!(s.push(&[0.0; 10]), Err(FeatureError::AfterFinish));
}

/// The blend front end is the bank's features with the frame's own unsmoothed statics in front:
/// the bank's part equals the prosody front end's, the statics the paper's low-latency ones.
#[test]
fn the_blend_is_the_banks_slow_features_behind_the_frames_statics() {
    use nod::features::prosody::BLEND_STATICS;
    let blend = extract(speech(), &FeatureConfig::blend()).expect("blend");
    let bank = extract(speech(), &FeatureConfig::prosody()).expect("prosody");
    let paper = extract(speech(), &FeatureConfig::low_latency()).expect("paper");
    assert_eq!(blend.len(), bank.len());
    for ((b, p), s) in blend.iter().zip(&bank).zip(&paper) {
        assert_eq!(b.features[BLEND_STATICS..], p.features[BLEND_STATICS..]);
        assert_eq!(b.features[..BLEND_STATICS], s.features[..BLEND_STATICS]);
        assert_eq!((b.f0_hz, b.mfcc), (p.f0_hz, p.mfcc));
    }
    assert_eq!(
        FeatureConfig::blend().lookahead_frames(),
        FeatureConfig::prosody().lookahead_frames()
    );
}
