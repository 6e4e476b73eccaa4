//! Issue 7's `listen` goals (`cargo bench -p nod --bench listen`): per-hop processing ≤ 100 µs,
//! and the latency from a microphone sample to its goal on the wire ≤ 60 ms in total.
//!
//! Per hop: the live pipeline (ring → features → network → causal smoothing) fed 60 s of the
//! bundled speech through the same ring a microphone fills, one 10 ms hop per call, as the
//! control loop calls it; peer in the same run: the streaming features alone.
//! Latency: the stages' delays, each computed or measured here: the features' release delay
//! (window + lookahead, exact), the output smoothing's group delay, the loop tick, and this
//! run's per-hop processing; shaping and bus are quoted from their own benchmarks.

use nod::audio::capture::from_reader;
use nod::bus::control::Targets;
use nod::features::FeatureStream;
use nod::live::{LiveTargets, smoothing_frames};
use nod::model::Model;
use std::path::Path;
use std::time::Instant;

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[(((v.len() - 1) as f64) * p / 100.0).round() as usize]
}

fn main() {
    let wav = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/speech/arctic_a0007.wav");
    let one: Vec<i16> = hound::WavReader::open(&wav)
        .expect("sample")
        .samples::<i16>()
        .map(|s| s.expect("sample"))
        .collect();
    let speech: Vec<i16> = one.iter().copied().cycle().take(60 * 16_000).collect();
    let bytes: Vec<u8> = speech.iter().flat_map(|s| s.to_le_bytes()).collect();
    let model = Model::from_json(
        include_str!("../../assets/model/nod-live.json"),
        Path::new("bundled"),
    )
    .expect("model");

    let source = from_reader(std::io::Cursor::new(bytes), 16_000);
    // Let the reader thread fill the ring first: the pipeline, not the pipe, is measured.
    std::thread::sleep(std::time::Duration::from_millis(300));
    let predictor = nod::model::Predictor::Network(model.clone());
    let mut live = LiveTargets::new(source, &predictor, true).expect("pipeline");
    let mut hops = Vec::with_capacity(6000);
    for k in 1..=6000 {
        let t = k as f64 * 0.01;
        let start = Instant::now();
        std::hint::black_box(live.at(t));
        hops.push(start.elapsed().as_secs_f64() * 1e6);
    }
    let mut stream = FeatureStream::new(&model.features).expect("features");
    let samples: Vec<f32> = speech.iter().map(|&s| f32::from(s) / 32768.0).collect();
    let mut peer = Vec::with_capacity(6000);
    for hop in samples.chunks(160) {
        let start = Instant::now();
        stream.push(hop).expect("push");
        while std::hint::black_box(stream.pop()).is_some() {}
        peer.push(start.elapsed().as_secs_f64() * 1e6);
    }
    println!(
        "listen/per_hop_pipeline: {} hops, median {:.2} µs, p99 {:.2} µs, max {:.2} µs; {} frames",
        hops.len(),
        percentile(&mut hops, 50.0),
        percentile(&mut hops, 99.0),
        percentile(&mut hops, 100.0),
        live.stats.frames
    );
    println!(
        "listen/peer_features_only: {} hops, median {:.2} µs, p99 {:.2} µs",
        peer.len(),
        percentile(&mut peer, 50.0),
        percentile(&mut peer, 99.0)
    );
    // Frame k's window centre is at sample 160k + 200; it is released once this many samples
    // have arrived.
    let k = 1000u64;
    let release_ms = (stream.release_after_samples(k) as f64 - (160 * k + 200) as f64) / 16.0;
    let smoothing_ms = (smoothing_frames(&predictor) as f64 - 1.0) / 2.0 * 10.0;
    let tick_ms = 5.0; // a 100 Hz loop takes a released frame 5 ms later on average
    let hop_ms = percentile(&mut hops, 50.0) / 1000.0;
    // Shaping delay on these very targets, with the default robot.toml (cross-correlation).
    let preds = &live.stats.predictions;
    let traj = nod::motion::Trajectory {
        time_s: preds
            .iter()
            .map(|(k, _)| nod::features::frame_time_s(*k))
            .collect(),
        angles: preds.iter().map(|(_, a)| *a).collect(),
        speech: vec![true; preds.len()],
    };
    let robot = nod::robot::Robot::load(None).expect("robot");
    let shaped = nod::motion::shape(&traj, &robot.shaper, robot.shaper.neutral.map(|d| d.0));
    let shaping: Vec<f64> = nod::motion::report(&traj, &shaped)
        .iter()
        .map(|r| r.delay_ms.unwrap_or(f64::NAN))
        .collect();
    println!(
        "listen/latency_budget: features release {release_ms:.1} ms after the frame centre ({} frames of lookahead) + output smoothing {smoothing_ms:.1} ms + loop tick {tick_ms:.1} ms (mean) + processing {hop_ms:.3} ms = {:.1} ms before shaping and bus; shaping delay on these targets pitch {:.1} / yaw {:.1} / roll {:.1} ms",
        stream.lookahead_frames(),
        release_ms + smoothing_ms + tick_ms + hop_ms,
        shaping[0],
        shaping[1],
        shaping[2]
    );
}
