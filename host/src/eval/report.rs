//! The evaluation table: printed for people, JSON for scripts.

use super::metrics::{SCORE_NAMES, Scores};
use super::{MethodResult, Report};
use serde_json::{Value, json};

fn num(v: Option<f64>) -> Value {
    v.filter(|x| x.is_finite())
        .map_or(Value::Null, |x| json!((x * 1e4).round() / 1e4))
}

fn scores_json(s: &Scores, se: Option<&Scores>) -> serde_json::Map<String, Value> {
    let mut m = serde_json::Map::new();
    for (name, v) in SCORE_NAMES.iter().zip(s.values()) {
        m.insert((*name).into(), num(v));
    }
    if let Some(se) = se {
        for (name, v) in SCORE_NAMES.iter().zip(se.values()) {
            m.insert(format!("{name}_se"), num(v));
        }
    }
    m
}

/// `{"protocol", "clips", "methods": [{"name", "mse", "mse_se", …, "frechet",
/// "diversity_deg", "per_clip": [...]}, …], "best": {measure: method},
/// "recognition": {scheme: {"units", "unit_rate", "frame_rate"}}}`.
pub fn to_json(r: &Report) -> Value {
    let methods: Vec<Value> = r
        .methods
        .iter()
        .map(|m| {
            let mut o = serde_json::Map::new();
            o.insert("name".into(), json!(m.name));
            o.extend(scores_json(&m.mean, Some(&m.se)));
            o.insert("frechet".into(), num(m.frechet));
            o.insert("diversity_deg".into(), num(m.diversity_deg));
            o.insert("two_sample_auc".into(), num(m.two_sample_auc));
            let per_clip: Vec<Value> = m
                .clips
                .iter()
                .map(|(clip, s)| {
                    let mut c = serde_json::Map::new();
                    c.insert("clip".into(), json!(clip));
                    c.extend(scores_json(s, None));
                    Value::Object(c)
                })
                .collect();
            o.insert("per_clip".into(), Value::Array(per_clip));
            Value::Object(o)
        })
        .collect();
    let best: serde_json::Map<String, Value> = best_per_measure(r)
        .into_iter()
        .map(|(measure, method)| (measure.to_string(), json!(method)))
        .collect();
    let recognition: serde_json::Map<String, Value> = r
        .recognition
        .iter()
        .map(|(scheme, rec)| {
            (
                scheme.name().to_string(),
                json!({
                    "units": rec.units,
                    "unit_rate": num(rec.unit_rate()),
                    "frame_rate": num(rec.frame_rate()),
                }),
            )
        })
        .collect();
    json!({
        "protocol": r.protocol,
        "clips": r.clips,
        "methods": methods,
        "best": best,
        "recognition": recognition,
    })
}

/// How a measure ranks methods.
enum Better {
    Higher,
    Lower,
    /// Closest to the real motion's value (on a log scale: ratios).
    LikeReal,
}

/// The measures a method is ranked on, each the way it is won.
const MEASURES: [(&str, Better); 16] = [
    ("mse", Better::Lower),
    ("cca", Better::Higher),
    ("sync_gain", Better::Higher),
    ("r_pitch", Better::Higher),
    // A head that stops on every stressed syllable is metronomic: a person's beat gain is the
    // goal, not the most.
    ("beat_gain", Better::LikeReal),
    ("onset_alignment", Better::Higher),
    ("amplitude_ratio", Better::LikeReal),
    ("velocity_ratio", Better::LikeReal),
    ("stillness_ratio", Better::LikeReal),
    ("jerk_deg_s3", Better::LikeReal),
    ("hellinger_speed", Better::Lower),
    ("hellinger_accel", Better::Lower),
    ("frechet", Better::Lower),
    ("axis_coupling", Better::LikeReal),
    ("axis_corr_error", Better::Lower),
    // 0.5 is motion a classifier cannot tell from the real (below it is no better: folded).
    ("two_sample_auc", Better::Lower),
];

fn value(m: &MethodResult, measure: &str) -> Option<f64> {
    match measure {
        "frechet" => m.frechet,
        "two_sample_auc" => m.two_sample_auc.map(|a| 0.5 + (a - 0.5).abs()),
        _ => m.mean.get(measure),
    }
    .filter(|v| v.is_finite())
}

/// For each measure, the method that does best on it, among those that see only the audio:
/// not the real motion, nor the HMM rows given the true classes (`-true`, an upper bound).
pub fn best_per_measure(r: &Report) -> Vec<(&'static str, String)> {
    let real = r.methods.iter().find(|m| m.name == "real");
    MEASURES
        .iter()
        .filter_map(|(measure, better)| {
            let real_value = real.and_then(|m| value(m, measure));
            let cost = |m: &MethodResult| -> Option<f64> {
                let v = value(m, measure)?;
                Some(match better {
                    Better::Higher => -v,
                    Better::Lower => v,
                    Better::LikeReal => (v.max(1e-9) / real_value?.max(1e-9)).ln().abs(),
                })
            };
            r.methods
                .iter()
                .filter(|m| m.name != "real" && !m.name.ends_with("-true"))
                .filter_map(|m| Some((cost(m)?, m)))
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .map(|(_, m)| (*measure, m.name.clone()))
        })
        .collect()
}

fn f(v: Option<f64>) -> String {
    v.map_or("—".to_string(), |x| format!("{x:.3}"))
}

fn with_se(v: Option<f64>, se: Option<f64>) -> String {
    match (v, se) {
        (Some(v), Some(se)) => format!("{v:.3}±{se:.3}"),
        (v, _) => f(v),
    }
}

/// The table as aligned text: how each method follows the speech, how it moves, and which
/// method wins each measure.
pub fn to_table(r: &Report) -> String {
    let mut out = format!(
        "protocol: {}, {} test clips; means over clips (± standard error)\n\n",
        r.protocol, r.clips
    );
    out += "paired with the recorded motion: the paper's measures and the speech-locked gains\n";
    out += &format!(
        "{:<22} {:>7} {:>7} {:>7} {:>8} {:>13} {:>7} {:>7} {:>7} {:>13} {:>7}\n",
        "method",
        "MSE",
        "RMSE°",
        "CCA",
        "control",
        "sync gain",
        "r_pitch",
        "r_yaw",
        "r_roll",
        "beat gain",
        "onset"
    );
    for m in &r.methods {
        let (s, e) = (&m.mean, &m.se);
        out += &format!(
            "{:<22} {:>7} {:>7} {:>7} {:>8} {:>13} {:>7} {:>7} {:>7} {:>13} {:>7}\n",
            m.name,
            f(s.mse),
            f(s.rmse_deg),
            f(s.cca),
            f(s.cca_control),
            with_se(s.sync_gain, e.sync_gain),
            f(s.r[0]),
            f(s.r[1]),
            f(s.r[2]),
            with_se(s.beat_gain, e.beat_gain),
            f(s.onset_alignment),
        );
    }
    out += "\nhow it moves, against the real motion's distribution\n";
    out += &format!(
        "{:<22} {:>7} {:>7} {:>7} {:>7} {:>8} {:>8} {:>8} {:>9} {:>9} {:>8} {:>8} {:>7}\n",
        "method",
        "amp",
        "vel",
        "°/s",
        "still",
        "H_speed",
        "H_accel",
        "Fréchet",
        "jerk°/s³",
        "diversity",
        "coupling",
        "axis err",
        "AUC"
    );
    for m in &r.methods {
        let s = &m.mean;
        out += &format!(
            "{:<22} {:>7} {:>7} {:>7} {:>7} {:>8} {:>8} {:>8} {:>9} {:>9} {:>8} {:>8} {:>7}\n",
            m.name,
            f(s.amplitude_ratio),
            f(s.velocity_ratio),
            f(s.speed_deg_s),
            f(s.stillness_ratio),
            f(s.hellinger_speed),
            f(s.hellinger_accel),
            f(m.frechet),
            s.jerk_deg_s3.map_or("—".into(), |v| format!("{v:.0}")),
            f(m.diversity_deg),
            f(s.axis_coupling),
            f(s.axis_corr_error),
            f(m.two_sample_auc),
        );
    }
    let best = best_per_measure(r);
    out += "\nbest (amp, vel, still, jerk, beat gain, coupling: closest to the real motion's)\n";
    for (measure, method) in &best {
        out += &format!("  {measure:<16} {method}\n");
    }
    let mut wins: Vec<(String, usize)> = vec![];
    for (_, method) in &best {
        match wins.iter_mut().find(|(m, _)| m == method) {
            Some((_, n)) => *n += 1,
            None => wins.push((method.clone(), 1)),
        }
    }
    wins.sort_by_key(|w| std::cmp::Reverse(w.1));
    let list: Vec<String> = wins.iter().map(|(m, n)| format!("{m} {n}")).collect();
    out += &format!("wins of {}: {}\n", best.len(), list.join(", "));
    if !r.recognition.is_empty() {
        out += "\nHMM class recognition on the test clips (units / frames; the paper's units)\n";
        for (scheme, rec) in &r.recognition {
            let paper = super::hmm_rows::PAPER_RATES
                .iter()
                .find(|(s, _)| s == scheme)
                .map_or(String::new(), |(_, p)| format!("{:.1} %", 100.0 * p));
            let pct = |v: Option<f64>| v.map_or("—".into(), |x| format!("{:.1} %", 100.0 * x));
            out += &format!(
                "  {:<8} {} / {} of {} units; paper {paper}\n",
                scheme.name(),
                pct(rec.unit_rate()),
                pct(rec.frame_rate()),
                rec.units
            );
        }
    }
    out
}
