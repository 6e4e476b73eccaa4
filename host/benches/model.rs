//! Network inference speed: batch prediction (frames/s) and one frame at a time (the streaming
//! path), with the bundled 42-80-3 model.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nod::features::FEATURE_DIM;
use nod::model::Model;
use std::hint::black_box;
use std::path::Path;

fn bench(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/model/nod-paper.json");
    let model = Model::load(&path).expect("bundled model");
    let frames: Vec<[f32; FEATURE_DIM]> = (0..100_000)
        .map(|i| std::array::from_fn(|k| ((i * 7 + k * 13) as f32 * 0.01).sin() * 3.0))
        .collect();
    let mut g = c.benchmark_group("model");
    g.sample_size(20);
    g.throughput(Throughput::Elements(frames.len() as u64));
    g.bench_function("predict_batch_100k_frames", |b| {
        b.iter(|| black_box(model.predict(black_box(&frames))))
    });
    let (mut hidden, mut out) = (vec![0.0f32; model.net.shape().hidden], [0.0f32; 3]);
    g.throughput(Throughput::Elements(1));
    g.bench_function("forward_one_frame", |b| {
        b.iter(|| {
            model
                .net
                .forward_one(black_box(&frames[17]), &mut hidden, &mut out);
            black_box(out)
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
