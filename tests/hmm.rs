//! The HMM and MLPG code against independent references (`tests/fixtures/hmm`, made by
//! `make_hmm_fixture.py` beside it): hmmlearn 0.3.3 for the forward algorithm, Viterbi and one
//! Baum-Welch iteration, a dense numpy solve for MLPG.

mod support;

use nod::hmm::mlpg::{FrameGaussian, generate};
use nod::hmm::{Ending, Hmm};
use serde_json::Value;

fn fixture() -> Value {
    support::fixture_json("tests/fixtures/hmm/hmm_cases.json")
}

fn vec2(v: &Value) -> Vec<Vec<f64>> {
    v.as_array()
        .expect("rows")
        .iter()
        .map(support::numbers)
        .collect()
}

fn model(v: &Value) -> Hmm {
    let start = support::numbers(&v["start"]);
    Hmm {
        exit: vec![0.0; start.len()],
        start,
        trans: vec2(&v["trans"]),
        means: vec2(&v["means"]),
        vars: vec2(&v["vars"]),
    }
}

fn close(a: &[Vec<f64>], b: &[Vec<f64>], tol: f64, what: &str) {
    for (x, y) in a.iter().zip(b) {
        for (p, q) in x.iter().zip(y) {
            assert!(
                (p - q).abs() <= tol * q.abs().max(1.0),
                "{what}: {p} vs {q}"
            );
        }
    }
}

#[test]
fn forward_viterbi_and_baum_welch_match_hmmlearn() {
    let v = fixture();
    let m = model(&v["model"]);
    let seqs: Vec<Vec<Vec<f64>>> = v["sequences"]
        .as_array()
        .expect("seqs")
        .iter()
        .map(vec2)
        .collect();
    let total: f64 = seqs
        .iter()
        .map(|s| m.log_likelihood(s, &[], Ending::Free))
        .sum();
    let want = v["log_likelihood"].as_f64().expect("ll");
    assert!(
        (total - want).abs() < 1e-8 * want.abs(),
        "{total} vs {want}"
    );
    for (s, r) in seqs.iter().zip(v["viterbi"].as_array().expect("viterbi")) {
        let (path, lp) = m.viterbi(s, &[], Ending::Free).expect("path");
        let want: Vec<usize> = r["path"]
            .as_array()
            .expect("path")
            .iter()
            .map(|x| x.as_u64().expect("state") as usize)
            .collect();
        assert_eq!(path, want);
        let wl = r["log_prob"].as_f64().expect("lp");
        assert!((lp - wl).abs() < 1e-8 * wl.abs(), "{lp} vs {wl}");
    }
    let mut fitted = m.clone();
    let mut stats = m.empty_stats();
    for s in &seqs {
        assert!(m.accumulate(s, Ending::Free, &mut stats));
    }
    assert!((stats.log_likelihood - want).abs() < 1e-8 * want.abs());
    fitted.update(&stats, &[], true);
    let after = &v["after_one_iteration"];
    close(
        &[fitted.start.clone()],
        &[support::numbers(&after["start"])],
        1e-8,
        "start",
    );
    close(&fitted.trans, &vec2(&after["trans"]), 1e-8, "trans");
    close(&fitted.means, &vec2(&after["means"]), 1e-8, "means");
    close(&fitted.vars, &vec2(&after["vars"]), 1e-7, "vars");
}

#[test]
fn mlpg_matches_a_dense_solve() {
    let v = fixture();
    let (mean, var) = (vec2(&v["mlpg"]["mean"]), vec2(&v["mlpg"]["var"]));
    let frames: Vec<FrameGaussian> = mean
        .iter()
        .zip(&var)
        .map(|(m, s)| FrameGaussian {
            mean: [m[0], m[1], m[2]],
            var: [s[0], s[1], s[2]],
        })
        .collect();
    let c = generate(&frames).expect("solve");
    let want = support::numbers(&v["mlpg"]["c"]);
    assert_eq!(c.len(), want.len());
    for (a, b) in c.iter().zip(&want) {
        assert!((a - b).abs() < 1e-9 * b.abs().max(1.0), "{a} vs {b}");
    }
}
