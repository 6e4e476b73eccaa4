//! Head-motion classes: `nod labels` on a corpus, and k-means against scikit-learn
//! (`tests/fixtures/labels`, made by `make_kmeans_fixture.py` beside it).

mod support;

use nod::labels::kmeans::lloyd;
use support::corpus::synthetic_corpus;
use support::{fixture_json, nod, rows3, s};

#[test]
fn kmeans_matches_scikit_learn_from_the_same_start() {
    let v = fixture_json("tests/fixtures/labels/kmeans_cases.json");
    let rows = rows3;
    let (centers, labels) = lloyd(&rows(&v["points"]), &rows(&v["init"]));
    let want: Vec<usize> = v["labels"]
        .as_array()
        .expect("labels")
        .iter()
        .map(|l| l.as_u64().expect("label") as usize)
        .collect();
    assert_eq!(labels, want);
    for (ours, theirs) in centers.iter().zip(rows(&v["centers"])) {
        for k in 0..3 {
            assert!((ours[k] - theirs[k]).abs() < 1e-9, "{ours:?} vs {theirs:?}");
        }
    }
}

#[test]
fn nod_labels_writes_units_a_histogram_and_plots() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    synthetic_corpus(d, true);
    for (scheme, classes) in [
        ("hand4", &["V", "∞", "/", "P"][..]),
        ("hand6", &["ZZ", "UZ", "ZU", "DZ", "UU", "PA"][..]),
        (
            "kmeans8",
            &["k1", "k2", "k3", "k4", "k5", "k6", "k7", "k8"][..],
        ),
    ] {
        let csv = d.join(format!("{scheme}.csv"));
        let plots = d.join(format!("plots-{scheme}"));
        let out = nod(&[
            "labels",
            "--corpus",
            s(d),
            "--scheme",
            scheme,
            "-o",
            s(&csv),
            "--plot",
            s(&plots),
        ]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{scheme}: {stderr}");
        assert!(
            stderr.contains("class   units  share   seconds"),
            "{stderr}"
        );
        let text = std::fs::read_to_string(&csv).expect("units");
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("clip,start_s,end_s,class"));
        let mut last: Option<(String, f64)> = None;
        let mut n = 0;
        for line in lines {
            let f: Vec<&str> = line.split(',').collect();
            assert_eq!(f.len(), 4, "{line}");
            let (start, end): (f64, f64) =
                (f[1].parse().expect("start"), f[2].parse().expect("end"));
            assert!(end > start && start >= 0.0 && end <= 4.1, "{line}");
            assert!(classes.contains(&f[3]), "{scheme}: class {}", f[3]);
            if let Some((clip, prev_end)) = &last
                && clip == f[0]
            {
                assert!(start >= prev_end - 1e-9, "units overlap: {line}");
            }
            last = Some((f[0].to_string(), end));
            n += 1;
        }
        assert!(n >= 3, "{scheme}: {n} units");
        for clip in ["plain", "quiet", "reversed"] {
            assert!(
                plots.join(format!("{clip}.png")).exists(),
                "{scheme} {clip}.png"
            );
        }
    }
    // Without -o the units go to standard output.
    let out = nod(&["labels", "--corpus", s(d), "--scheme", "hand6"]);
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("clip,start_s,end_s,class\n"));
}

#[test]
fn a_corpus_that_cannot_be_labelled_gets_a_clear_error() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    synthetic_corpus(d, false);
    // Every head still and at the same pose: too few poses for eight clusters.
    for clip in ["plain", "quiet", "reversed"] {
        let mut csv = String::from("frame,time_s,pitch_deg,yaw_deg,roll_deg,valid\n");
        for k in 0..100 {
            csv += &format!("{k},{:.3},1.0,2.0,3.0,1\n", f64::from(k) / 25.0);
        }
        std::fs::write(d.join(format!("{clip}.csv")), csv).expect("csv");
    }
    let out = nod(&["labels", "--corpus", s(d), "--scheme", "kmeans8"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("k-means of 8 classes needs 8 distinct head poses; the corpus has 1"),
        "{err}"
    );
    let out = nod(&["labels", "--corpus", s(d), "--scheme", "hand9"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("invalid value 'hand9'"));
}
