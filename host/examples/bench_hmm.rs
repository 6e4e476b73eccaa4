//! Speed of the trajectory-HMM systems (issue 15's goals), on the corpus read by path:
//!
//! ```sh
//! cargo run --release --example bench_hmm -- ../shared/corpus [PEER_DIR]
//! ```
//!
//! Times training each scheme on every clip (labelling, per-class Baum-Welch, embedded
//! re-estimation, insertion-penalty tuning; both cores), then recognition (Viterbi over the
//! class loop) and MLPG over every clip, as multiples of real time, medians of 5 runs. With
//! `PEER_DIR`, writes the k-means 8 class loop and the clips' audio observations there for
//! `scripts/bench_hmm_vs_hmmlearn`, which decodes the same data with hmmlearn in the same run.

use nod::corpus::{self, Clip, LoadOptions};
use nod::hmm::corpus::train_scheme;
use nod::hmm::stream::StreamDecoder;
use nod::hmm::system::{self, System};
use nod::labels::Scheme;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn timed<R>(f: impl FnOnce() -> R) -> (R, f64) {
    let t = Instant::now();
    let r = f();
    (r, t.elapsed().as_secs_f64())
}

fn write_peer(dir: &str, sys: &System, obs: &[Vec<Vec<f64>>]) -> std::io::Result<()> {
    let hmm = sys.audio_loop();
    let value = serde_json::json!({
        "start": hmm.start,
        "trans": hmm.trans,
        "means": hmm.means,
        "vars": hmm.vars,
        "clips": obs,
    });
    std::fs::create_dir_all(dir)?;
    std::fs::write(format!("{dir}/kmeans8_loop.json"), value.to_string())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let Some(dir) = args.next() else {
        eprintln!("usage: bench_hmm CORPUS_DIR [PEER_DIR]");
        std::process::exit(2);
    };
    let peer = args.next();
    let corpus = corpus::load(std::path::Path::new(&dir), &LoadOptions::default())?;
    let clips: Vec<&Clip> = corpus.clips.iter().collect();
    let obs: Vec<Vec<Vec<f64>>> = clips.iter().map(|c| system::observations(c)).collect();
    let audio_s: f64 = obs.iter().map(|o| o.len() as f64 / 100.0).sum();
    println!(
        "{} clips, {audio_s:.1} s of speech, {} threads",
        clips.len(),
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );
    let mut total = 0.0;
    let mut systems = Vec::new();
    for scheme in [Scheme::Hand4, Scheme::Hand6, Scheme::Kmeans8] {
        let (trained, s) = timed(|| train_scheme(&clips, &obs, scheme, 1));
        let trained = trained?;
        total += s;
        println!(
            "train {:<8} {s:6.2} s  ({} classes, insertion penalty {})",
            scheme.name(),
            trained.system.classes.len(),
            trained.system.insertion_log
        );
        systems.push((scheme, trained.system));
    }
    println!("train all three: {total:.2} s (goal ≤ 60 s)");
    for (scheme, sys) in &systems {
        let rec: Vec<f64> = (0..5)
            .map(|_| timed(|| obs.iter().map(|o| sys.recognise(o)).collect::<Vec<_>>()).1)
            .collect();
        let paths: Vec<_> = obs.iter().map(|o| sys.recognise(o)).collect();
        let mlpg: Vec<f64> = (0..5)
            .map(|_| timed(|| paths.iter().map(|p| sys.generate(p)).collect::<Vec<_>>()).1)
            .collect();
        let (r, g) = (median(rec), median(mlpg));
        println!(
            "{:<8} recognition {:7.3} s = {:6.0}× real time   MLPG {:7.4} s = {:7.0}× real time",
            scheme.name(),
            r,
            audio_s / r,
            g,
            audio_s / g
        );
    }
    // The live decoder against whole-utterance recognition, per lag (the clips are the
    // training clips: this measures the decoder's approximation, not generalisation).
    for (scheme, sys) in &systems {
        for lag in [10, 25, 50, 100] {
            let (mut agree, mut frames, mut sq, mut secs) = (0usize, 0usize, 0.0f64, 0.0f64);
            for (clip, o) in clips.iter().zip(&obs) {
                let offline_path = sys.recognise(o);
                let offline = sys.generate(&offline_path);
                let mut d = StreamDecoder::new(sys, lag);
                let (mut live, mut classes) = (Vec::new(), Vec::new());
                let t = Instant::now();
                for f in &clip.features {
                    if let Some(a) = d.push(f) {
                        live.push(a);
                        classes.push(d.last_decided().map_or(usize::MAX, |c| c.0));
                    }
                }
                while let Some(a) = d.finish() {
                    live.push(a);
                }
                secs += t.elapsed().as_secs_f64();
                agree += (classes.iter().zip(&offline_path))
                    .filter(|(c, p)| **c == p.0)
                    .count();
                frames += classes.len();
                sq += (live.iter().zip(&offline))
                    .flat_map(|(a, b)| (0..3).map(move |k| f64::from(a[k] - b[k]).powi(2)))
                    .sum::<f64>();
            }
            let n = obs.iter().map(Vec::len).sum::<usize>() as f64;
            println!(
                "{:<8} live lag {lag:3} frames: classes agree on {:5.1} % of decided frames, angle RMS difference {:.3}°, {:.1} µs per frame",
                scheme.name(),
                100.0 * agree as f64 / frames.max(1) as f64,
                (sq / (3.0 * n)).sqrt(),
                secs / n * 1e6
            );
        }
    }
    if let Some(p) = peer {
        let (_, sys) = &systems[2];
        write_peer(&p, sys, &obs)?;
    }
    Ok(())
}
