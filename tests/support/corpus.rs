//! A small corpus made from the bundled speech, for tests that need clips with head motion.

use nod::audio::SpeechFile;
use nod::features::{FeatureConfig, extract};
use std::path::Path;

/// A corpus of three clips made from the bundled speech (plain, quieter, reversed), whose
/// "head" nods with the speech energy, so there is something to learn.
pub fn synthetic_corpus(dir: &Path, manifest: bool) {
    let audio = SpeechFile::read_all(&super::sample_wav()).expect("sample");
    let variants: [(&str, Vec<f32>); 3] = [
        ("plain", audio.clone()),
        ("quiet", audio.iter().map(|s| s * 0.3).collect()),
        ("reversed", audio.iter().rev().copied().collect()),
    ];
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: 16_000,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    for (name, samples) in &variants {
        let pcm: Vec<i16> = samples.iter().map(|s| (s * 32767.0) as i16).collect();
        super::write_wav(&dir.join(format!("{name}.wav")), spec, &pcm);
        let frames = extract(samples, &FeatureConfig::default()).expect("features");
        let mut csv = String::from("frame,time_s,pitch_deg,yaw_deg,roll_deg,valid\n");
        for k in 0..100 {
            let t = f64::from(k) / 25.0;
            let f = frames
                .iter()
                .min_by(|a, b| (a.time_s() - t).abs().total_cmp(&(b.time_s() - t).abs()))
                .expect("frame");
            let pitch = 0.6 * (f.log_energy - 15.0);
            csv += &format!(
                "{k},{t:.3},{pitch:.3},{:.3},{:.3},{}\n",
                (t * 1.3).sin(),
                0.5 * (t * 2.0).cos(),
                u8::from(k != 50)
            );
        }
        std::fs::write(dir.join(format!("{name}.csv")), csv).expect("csv");
    }
    if manifest {
        std::fs::write(
            dir.join("MANIFEST.tsv"),
            "clip\tspeaker\tsplit\nplain\ta\ttrain\nquiet\ta\ttrain\nreversed\ta\ttest\n",
        )
        .expect("manifest");
    }
}
