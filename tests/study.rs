//! The listening-test kit without a browser: its statistics against SciPy and NumPy
//! (tests/fixtures/study/make_stats_fixture.py), answers that must be refused, scoring what
//! was rated, and `nod study make`'s refusals.

mod support;

use nod::study::answers::{Answers, check};
use nod::study::score::score;
use nod::study::stats::{bootstrap_ci, holm, mean, wilcoxon};
use nod::study::{KEY_FORMAT, KEY_PATH, Key, Kind, design};
use serde_json::Value;
use std::path::Path;
use support::{nod, root};

fn fixture() -> Value {
    let text = std::fs::read_to_string(root().join("tests/fixtures/study/stats_cases.json"))
        .expect("fixture");
    serde_json::from_str(&text).expect("json")
}

#[test]
fn wilcoxon_matches_scipy_on_tied_ratings() {
    for case in fixture()["wilcoxon"].as_array().expect("cases") {
        let w = wilcoxon(&support::numbers(&case["x"]), &support::numbers(&case["y"]));
        let (stat, p) = (case["statistic"].as_f64(), case["p"].as_f64());
        assert!(
            (w.statistic - stat.expect("statistic")).abs() < 1e-9,
            "{w:?} {case}"
        );
        assert!((w.p - p.expect("p")).abs() < 1e-9, "{w:?} {case}");
    }
}

#[test]
fn holm_matches_the_reference() {
    for case in fixture()["holm"].as_array().expect("cases") {
        let got = holm(&support::numbers(&case["p"]));
        for (g, w) in got.iter().zip(support::numbers(&case["adjusted"])) {
            assert!((g - w).abs() < 1e-12, "{got:?} {case}");
        }
    }
}

#[test]
fn the_bootstrap_interval_matches_numpys_within_resampling_noise() {
    for case in fixture()["bootstrap"].as_array().expect("cases") {
        let cells: Vec<Vec<Option<f64>>> = (case["cells"].as_array().expect("rows").iter())
            .map(|r| {
                r.as_array()
                    .expect("row")
                    .iter()
                    .map(Value::as_f64)
                    .collect()
            })
            .collect();
        let m = mean(&cells).expect("mean");
        assert!((m - case["mean"].as_f64().expect("mean")).abs() < 1e-12);
        let (lo, hi) = bootstrap_ci(&cells, 0.95, 10_000, 3).expect("interval");
        // 10 000 resamples against 200 000: the percentiles agree to a few hundredths.
        for (got, want) in [(lo, &case["lo"]), (hi, &case["hi"])] {
            let want = want.as_f64().expect("bound");
            assert!((got - want).abs() < 0.04, "{got} vs {want}: {case}");
        }
        assert!(lo < m && m < hi);
    }
}

/// A study's key without its videos (scoring needs only the key).
fn key_in(dir: &Path, study: &str) -> Key {
    let methods: Vec<String> = ["real", "default", "wobbler"].map(String::from).to_vec();
    let (videos, playlists) = design(2, &methods, 3, 11).expect("design");
    let key = Key {
        format: KEY_FORMAT.into(),
        study: study.into(),
        seed: 11,
        clips: vec!["a".into(), "b".into(), "practice".into()],
        methods,
        seconds: 2.0,
        robot: None,
        videos,
        playlists,
        tokens: Vec::new(),
    };
    std::fs::create_dir_all(dir.join("private")).expect("dir");
    std::fs::create_dir_all(dir.join("answers")).expect("dir");
    std::fs::write(
        dir.join(KEY_PATH),
        serde_json::to_string(&key).expect("key"),
    )
    .expect("write");
    key
}

/// An attentive rater: real 5, default 4, wobbler 2 (one less on clip 1); the motion played
/// backwards rated 1 for sync.
fn attentive(kind: Kind, clip: usize, method: usize) -> (u8, u8) {
    let natural = [5u8, 4, 2][method] - clip as u8;
    match kind {
        Kind::OffSync => (3, 1),
        _ => (natural, [5, 3, 2][method]),
    }
}

#[test]
fn scores_are_what_was_rated_and_inattentive_raters_are_dropped() {
    let dir = tempfile::tempdir().expect("tempdir");
    let key = key_in(dir.path(), "s1");
    let good = support::study_answers(&key, 1, attentive);
    // Rater 2 rates the repeated video 3 points apart from its first showing.
    let careless = support::study_answers(&key, 2, |kind, clip, method| match kind {
        Kind::Repeat => (
            if attentive(kind, clip, method).0 > 3 {
                1
            } else {
                5
            },
            3,
        ),
        _ => attentive(kind, clip, method),
    });
    // Rater 3 does not hear the motion played backwards as out of sync.
    let deaf = support::study_answers(&key, 3, |kind, clip, method| match kind {
        Kind::OffSync => (3, 5),
        _ => attentive(kind, clip, method),
    });
    let s = score(&key, &[good, careless, deaf], 1).expect("scores");
    assert_eq!(s.raters, vec![1]);
    assert_eq!(
        s.dropped.iter().map(|d| d.rater).collect::<Vec<_>>(),
        vec![2, 3]
    );
    assert!(
        s.dropped[0].reason.contains("same video"),
        "{:?}",
        s.dropped
    );
    assert!(s.dropped[1].reason.contains("backwards"), "{:?}", s.dropped);
    // real: 5 and 4 → 4.5; default: 4, 3 → 3.5; wobbler: 2, 1 → 1.5. Sync 5, 3, 2.
    let mos: Vec<[f64; 2]> = s.methods.iter().map(|m| m.mos).collect();
    assert_eq!(mos, vec![[4.5, 5.0], [3.5, 3.0], [1.5, 2.0]]);
    for m in &s.methods {
        assert_eq!(m.ratings, 2);
        assert!(m.ci[0].0 <= m.mos[0] && m.mos[0] <= m.ci[0].1, "{m:?}");
    }
    // Three pairs per scale, Holm never below the raw p.
    assert_eq!(s.pairs.len(), 6);
    assert!(s.pairs.iter().all(|p| p.p_holm >= p.p && p.n == 2));
}

#[test]
fn answers_from_another_study_edited_or_incomplete_are_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let key = key_in(dir.path(), "s1");
    let path = Path::new("a.json");
    let ok = support::study_answers(&key, 1, attentive);
    let text = serde_json::to_string(&ok).expect("json");
    assert!(Answers::parse(&text, &key, path).is_ok());

    let other_key = Key {
        study: "s2".into(),
        ..key.clone()
    };
    let err = Answers::parse(&text, &other_key, path).expect_err("other study");
    assert!(
        err.to_string()
            .contains("answers to study s1, not to this one (s2)"),
        "{err}"
    );

    let mut edited = ok.clone();
    edited.answers[3].natural = if edited.answers[3].natural == 5 { 1 } else { 5 };
    let err = Answers::parse(&serde_json::to_string(&edited).expect("json"), &key, path)
        .expect_err("edited");
    assert!(
        err.to_string().contains("edited after the page saved it"),
        "{err}"
    );

    let mut short = ok.clone();
    short.answers.pop();
    short.check = check(&short.study, 1, &short.answers);
    let err = Answers::parse(&serde_json::to_string(&short).expect("json"), &key, path)
        .expect_err("incomplete");
    assert!(err.to_string().contains("not rater 1's playlist"), "{err}");

    let mut wrong_rater = ok.clone();
    wrong_rater.rater = 9;
    wrong_rater.check = check(&wrong_rater.study, 9, &wrong_rater.answers);
    let err = Answers::parse(
        &serde_json::to_string(&wrong_rater).expect("json"),
        &key,
        path,
    )
    .expect_err("rater");
    assert!(
        err.to_string()
            .contains("rater 9 is not one of the study's 1..=3"),
        "{err}"
    );

    let mut out_of_scale = ok;
    out_of_scale.answers[1].sync = 7;
    out_of_scale.check = check(&out_of_scale.study, 1, &out_of_scale.answers);
    let err = Answers::parse(
        &serde_json::to_string(&out_of_scale).expect("json"),
        &key,
        path,
    )
    .expect_err("scale");
    assert!(err.to_string().contains("the scales are 1–5"), "{err}");
    assert!(Answers::parse("{}", &key, path).is_err());
}

#[test]
fn nod_study_score_prints_the_table_and_refuses_what_it_cannot_use() {
    let dir = tempfile::tempdir().expect("tempdir");
    let study = dir.path().join("study");
    let key = key_in(&study, "s1");
    let file = |name: &str, a: &Answers| {
        let p = dir.path().join(name);
        std::fs::write(&p, serde_json::to_string(a).expect("json")).expect("write");
        p
    };
    let one = file("one.json", &support::study_answers(&key, 1, attentive));
    let s = study.to_str().expect("utf-8");
    let json = dir.path().join("scores.json");
    let plot = dir.path().join("scores.png");
    let out = nod(&[
        "study",
        "score",
        s,
        one.to_str().expect("utf-8"),
        "--json",
        json.to_str().expect("utf-8"),
        "--plot",
        plot.to_str().expect("utf-8"),
    ]);
    let said = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "{said}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(said.contains("1 raters scored"), "{said}");
    assert!(said.contains("real") && said.contains("4.50"), "{said}");
    let v: Value = serde_json::from_slice(&std::fs::read(&json).expect("json")).expect("json");
    assert_eq!(v["methods"][2]["mos"][0].as_f64(), Some(1.5));
    assert!(std::fs::metadata(&plot).expect("plot").len() > 1000);

    // The same rater twice; no answers at all; a file that is not answers.
    let twice = nod(&[
        "study",
        "score",
        s,
        one.to_str().expect("p"),
        one.to_str().expect("p"),
    ]);
    assert!(!twice.status.success());
    assert!(String::from_utf8_lossy(&twice.stderr).contains("two answer files of rater 1"));
    let none = nod(&["study", "score", s]);
    assert!(!none.status.success());
    assert!(String::from_utf8_lossy(&none.stderr).contains("no answers"));
    let junk = dir.path().join("junk.json");
    std::fs::write(&junk, "[1, 2]").expect("write");
    let bad = nod(&["study", "score", s, junk.to_str().expect("p")]);
    let err = String::from_utf8_lossy(&bad.stderr).to_string();
    assert!(
        !bad.status.success() && err.contains("not a nod study answers file"),
        "{err}"
    );
    let nokey = nod(&["study", "score", dir.path().to_str().expect("p")]);
    assert!(String::from_utf8_lossy(&nokey.stderr).contains("private/key.json"));
}

#[test]
fn nod_study_make_refuses_unknown_methods_missing_clips_and_an_existing_folder() {
    let dir = tempfile::tempdir().expect("tempdir");
    let corpus = dir.path().join("corpus");
    std::fs::create_dir_all(&corpus).expect("dir");
    support::corpus::synthetic_corpus(&corpus, true);
    let c = corpus.to_str().expect("utf-8");
    let out = dir.path().join("study");
    let o = out.to_str().expect("utf-8");
    let run = |extra: &[&str]| {
        let mut args = vec!["study", "make", "--corpus", c, "-o", o];
        args.extend_from_slice(extra);
        let r = nod(&args);
        assert!(!r.status.success());
        String::from_utf8_lossy(&r.stderr).to_string()
    };
    let e = run(&["--methods", "real,nope"]);
    assert!(e.contains("unknown method `nope`"), "{e}");
    let e = run(&["--methods", "real,real"]);
    assert!(e.contains("named twice"), "{e}");
    let e = run(&["--methods", "real", "--clips", "3", "--seconds", "2"]);
    assert!(
        e.contains("3 of its 3 clips last at least 2 s, --clips 3 and the practice video need 4"),
        "{e}"
    );
    let e = run(&["--methods", "hmm-hand4", "--clips", "2", "--seconds", "2"]);
    assert!(e.contains("none are left"), "{e}");
    // A clip whose head motion is missing.
    std::fs::remove_file(corpus.join("quiet.csv")).expect("remove");
    let e = run(&["--methods", "real"]);
    assert!(e.contains("clip quiet") && e.contains("is missing"), "{e}");
    assert!(!out.exists(), "nothing left behind");
    std::fs::create_dir_all(&out).expect("dir");
    let e = run(&["--methods", "real"]);
    assert!(e.contains("exists"), "{e}");
}
