//! A listening test end to end in a real browser: `nod study make` renders a small study
//! (2 clips × 3 methods) with the simulated head, `nod study serve` serves it, headless
//! Chromium (Debian's, through chromedriver and WebDriver) plays every video and clicks the
//! ratings of two raters — the first's answers collected by the server, the second's also
//! saved by download, and failing an attention check — and `nod study score` gives back what
//! was clicked.

#[path = "support/browser.rs"]
mod browser;
mod support;

use fantoccini::{Client, Locator};
use nod::study::{KEY_PATH, Key, Kind};
use serde_json::{Value, json};
use std::os::unix::fs::PermissionsExt;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// What a rater clicks: ratings by method (the test knows the key; the page does not).
fn ratings(rater: usize, kind: Kind, clip: usize, method: usize) -> (u8, u8) {
    let natural = [[5u8, 4, 2], [4, 4, 1]][rater - 1][method];
    let natural = natural - u8::from(clip == 1 && natural > 1);
    match (rater, kind) {
        (_, Kind::OffSync) => (3, 1),
        // Rater 2 rates the repeated video far from its first showing: dropped.
        (2, Kind::Repeat) => (if natural > 3 { 1 } else { 5 }, 3),
        _ => (natural, [5, 3, 2][method]),
    }
}

async fn rate_all(
    c: &Client,
    url: &str,
    key: &Key,
    rater: usize,
) -> Vec<(usize, usize, Kind, u8, u8)> {
    let token = &key.tokens[rater - 1];
    c.goto(&format!("{url}?rater={rater}&token={token}"))
        .await
        .expect("page");
    browser::click(c, "start").await;
    let mut clicked = Vec::new();
    for (i, code) in key.playlists[rater - 1].iter().enumerate() {
        // The page shows this video (by its code only) and lets it be rated once it has
        // played to its end.
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            let state = c
                .execute(
                    "const v = document.getElementById('clip');
                     return [v.dataset.code, !document.querySelector('input[name=natural]').disabled,
                             v.error ? v.error.code : 0, document.getElementById('progress').textContent];",
                    vec![],
                )
                .await
                .expect("state");
            assert_eq!(state[2], json!(0), "video {code} cannot be played: {state}");
            if state[0] == json!(code) && state[1] == json!(true) {
                break;
            }
            assert!(
                Instant::now() < deadline,
                "video {i} ({code}) never ended: {state}"
            );
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        let v = key.video(code).expect("video");
        let (natural, sync) = ratings(rater, v.kind, v.clip, v.method);
        for (scale, value) in [("natural", natural), ("sync", sync)] {
            let radio = format!("input[name={scale}][value='{value}']");
            c.find(Locator::Css(&radio))
                .await
                .expect("radio")
                .click()
                .await
                .expect("rate");
        }
        if rater == 1 && i == 1 {
            let shot = c.screenshot().await.expect("screenshot");
            std::fs::write(browser::artefacts().join("study-rating.png"), shot).expect("png");
        }
        browser::click(c, "next").await;
        clicked.push((v.clip, v.method, v.kind, natural, sync));
    }
    clicked
}

#[tokio::test(flavor = "current_thread")]
async fn raters_click_in_chromium_and_the_scores_are_what_they_clicked() {
    let dir = tempfile::tempdir().expect("tempdir");
    let corpus = dir.path().join("corpus");
    std::fs::create_dir_all(&corpus).expect("dir");
    support::corpus::synthetic_corpus(&corpus, true);
    let study = dir.path().join("study");
    // Made under the most open umask: the key must still be private.
    let made = umask_000_nod(&[
        "study",
        "make",
        "--corpus",
        corpus.to_str().expect("p"),
        "--methods",
        "real,default,wobbler",
        "--clips",
        "2",
        "--seconds",
        "2",
        "--raters",
        "3",
        "--fast",
        "--size",
        "160x120",
        "-o",
        study.to_str().expect("p"),
    ]);
    assert!(
        made.status.success(),
        "{}",
        String::from_utf8_lossy(&made.stderr)
    );
    let key = Key::load(&study).expect("key");
    assert_eq!(key.videos.len(), 1 + 6 + 2);
    let mode = |p: &Path| std::fs::metadata(p).expect("meta").permissions().mode() & 0o777;
    assert_eq!(mode(&study.join("private")), 0o700);
    assert_eq!(mode(&study.join(KEY_PATH)), 0o600);
    assert_eq!(key.tokens.len(), 3);
    // The practice video is a clip of its own, rated nowhere: no rater sees a rated video in
    // their practice.
    let practice = key
        .videos
        .iter()
        .find(|v| v.kind == Kind::Practice)
        .expect("practice");
    assert!(!key.rated_clips().contains(&practice.clip));
    assert_eq!(key.rated_clips(), vec![0, 1]);
    let bytes = |code: &str| {
        std::fs::read(study.join("videos").join(format!("{code}.mp4"))).expect("video")
    };
    for v in key.videos.iter().filter(|v| v.kind != Kind::Practice) {
        assert_ne!(
            bytes(&practice.code),
            bytes(&v.code),
            "practice = {}",
            v.code
        );
    }
    for v in &key.videos {
        let mp4 = study.join("videos").join(format!("{}.mp4", v.code));
        assert!(
            std::fs::metadata(&mp4).expect("video").len() > 1000,
            "{mp4:?}"
        );
    }
    let page = std::fs::read_to_string(study.join("index.html")).expect("page");
    assert!(
        !page.contains("wobbler") && !page.contains("reversed"),
        "the page names no method or clip"
    );

    let serve = browser::serve(&["study", "serve", study.to_str().expect("p"), "--port", "0"]);
    let url = serve.url.clone();
    // The key is not served; the videos are, with byte ranges.
    let get = |path: &str, range: Option<&str>| {
        let mut cmd = Command::new("curl");
        cmd.args(["-s", "-o", "/dev/null", "-w", "%{http_code}"]);
        if let Some(r) = range {
            cmd.args(["-r", r]);
        }
        let out = cmd.arg(format!("{url}{path}")).output().expect("curl");
        String::from_utf8_lossy(&out.stdout).to_string()
    };
    assert_eq!(get(KEY_PATH, None), "404");
    assert_eq!(get("videos/../private/key.json", None), "404");
    let first = &key.playlists[0][1];
    assert_eq!(get(&format!("videos/{first}.mp4"), Some("0-99")), "206");

    let (_driver, c) = browser::chromium(dir.path(), (1000, 1100)).await;
    let downloads = dir.path().join("downloads");

    let mut clicks = Vec::new();
    for rater in 1..=2 {
        clicks.push(rate_all(&c, &url, &key, rater).await);
        browser::wait_text(&c, "status", "Saved.").await;
    }
    // Rater 2 also saves the file (as a rater of a study sent by mail would).
    let save = c.find(Locator::Id("download")).await.expect("download");
    save.click().await.expect("save");
    browser::wait_text(&c, "status", "Saved as").await;
    let shot = c.screenshot().await.expect("screenshot");
    std::fs::write(browser::artefacts().join("study-done.png"), shot).expect("png");
    c.close().await.expect("close");

    // Rater 2's file, downloaded by the browser.
    let deadline = Instant::now() + Duration::from_secs(20);
    let downloaded = loop {
        let found = std::fs::read_dir(&downloads)
            .expect("downloads")
            .filter_map(|e| e.ok().map(|e| e.path()))
            .find(|p| p.extension().is_some_and(|x| x == "json"));
        if let Some(p) = found {
            break p;
        }
        assert!(Instant::now() < deadline, "no download in {downloads:?}");
        std::thread::sleep(Duration::from_millis(100));
    };
    let collected = |r: usize| study.join("answers").join(format!("rater-{r}.json"));
    // Both raters' answers reached the server; rater 2's download holds the same.
    let parsed = |p: &Path| -> Value {
        serde_json::from_slice(&std::fs::read(p).expect("answers")).expect("json")
    };
    assert!(collected(1).exists());
    assert_eq!(parsed(&downloaded), parsed(&collected(2)));
    let scores = dir.path().join("scores.json");
    let out = support::nod(&[
        "study",
        "score",
        study.to_str().expect("p"),
        collected(1).to_str().expect("p"),
        downloaded.to_str().expect("p"),
        "--json",
        scores.to_str().expect("p"),
    ]);
    let said = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "{said}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(said.contains("rater 2 dropped"), "{said}");
    let v: Value = serde_json::from_slice(&std::fs::read(&scores).expect("scores")).expect("json");
    assert_eq!(v["raters"], json!([1]), "{said}");
    // Per method, the mean of what rater 1 clicked for the rated videos.
    for (m, name) in key.methods.iter().enumerate() {
        let rated: Vec<(f64, f64)> = (clicks[0].iter())
            .filter(|x| x.1 == m && x.2 == Kind::Rated)
            .map(|x| (f64::from(x.3), f64::from(x.4)))
            .collect();
        assert_eq!(rated.len(), 2, "2 clips");
        let natural = rated.iter().map(|r| r.0).sum::<f64>() / 2.0;
        let sync = rated.iter().map(|r| r.1).sum::<f64>() / 2.0;
        let got = &v["methods"][m];
        assert_eq!(got["method"], json!(name));
        assert!(
            (got["mos"][0].as_f64().expect("mos") - natural).abs() < 1e-12,
            "{said}"
        );
        assert!(
            (got["mos"][1].as_f64().expect("mos") - sync).abs() < 1e-12,
            "{said}"
        );
    }
    // A second copy of rater 1's answers is refused by the server.
    let json = "Content-Type: application/json";
    let token = |r: usize| format!("X-Nod-Token: {}", key.tokens[r - 1]);
    let body = std::fs::read(collected(1)).expect("answers");
    let reply = post(&url, &body, &[json, &token(1)]);
    assert!(
        reply.ends_with("409") && reply.contains("already saved"),
        "{reply}"
    );

    // Rater 3 has not answered: anyone else filing answers as rater 3 is refused, whatever
    // they know of the page (its check value is computed from what index.html publishes).
    let forged =
        serde_json::to_vec(&support::study_answers(&key, 3, |_, _, _| (3, 3))).expect("json");
    let origin = "Origin: http://evil.example";
    for (headers, status, why) in [
        (
            vec![json],
            "403",
            "rater 3's answers come only with rater 3's token",
        ),
        (vec![json, &token(1)], "403", "only with rater 3's token"),
        (
            vec![json, "X-Nod-Token: 00112233445566778899aabbccddeeff"],
            "403",
            "token",
        ),
        // A cross-site form or fetch without a preflight: text/plain, from another origin.
        (vec!["Content-Type: text/plain", origin], "403", "Origin"),
        (vec!["Content-Type: text/plain"], "415", "application/json"),
        (
            vec![json, &token(3), origin],
            "403",
            "Origin \"http://evil.example\"",
        ),
        (
            vec![json, &token(3), "Host: evil.example"],
            "403",
            "is not this server",
        ),
    ] {
        let reply = post(&url, &forged, &headers);
        assert!(
            reply.ends_with(status) && reply.contains(why),
            "{headers:?}: {reply}"
        );
    }
    assert!(!collected(3).exists());
    // With rater 3's own token (a script, which sends no Origin) they are taken.
    let reply = post(&url, &forged, &[json, &token(3)]);
    assert!(reply.ends_with("200"), "{reply}");
    assert!(collected(3).exists());

    // Three stalled clients hold connections (headers never finished, an upload that sends one
    // byte of 100 000, a video never read): the page still answers at once.
    let port: u16 = url
        .trim_start_matches("http://127.0.0.1:")
        .trim_end_matches('/')
        .parse()
        .expect("port");
    let big = &key.playlists[0][2];
    // A video larger than the sockets' buffers, so that its sender really waits.
    std::fs::write(
        study.join("videos").join(format!("{big}.mp4")),
        vec![7u8; 32 << 20],
    )
    .expect("big");
    let stalled: Vec<std::net::TcpStream> = [
        "GET / HTTP/1.1\r\nHost: 127.0.0.1".to_string(),
        format!("POST /answers HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n{json}\r\nContent-Length: 100000\r\n\r\n{{"),
        format!("GET /videos/{big}.mp4 HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n"),
    ]
    .iter()
    .map(|r| {
        use std::io::Write;
        let mut s = std::net::TcpStream::connect(("127.0.0.1", port)).expect("connect");
        s.write_all(r.as_bytes()).expect("send");
        s
    })
    .collect();
    std::thread::sleep(Duration::from_millis(300));
    let start = Instant::now();
    assert_eq!(get("", None), "200");
    let took = start.elapsed();
    assert!(
        took < Duration::from_secs(1),
        "GET / took {took:?} beside 3 stalled clients"
    );
    drop(stalled);

    // Only regular files inside the study's videos/ are served: a link to the key is not.
    let link = study.join("videos").join(format!("{big}.mp4"));
    std::fs::remove_file(&link).expect("rm");
    std::os::unix::fs::symlink(study.join(KEY_PATH), &link).expect("symlink");
    assert_eq!(get(&format!("videos/{big}.mp4"), None), "404");
    let videos = study.join("videos");
    std::fs::rename(&videos, study.join("elsewhere")).expect("mv");
    std::os::unix::fs::symlink(study.join("elsewhere"), &videos).expect("symlink");
    assert_eq!(get(&format!("videos/{first}.mp4"), None), "404");
}

/// `nod ARGS` under umask 000.
fn umask_000_nod(args: &[&str]) -> std::process::Output {
    Command::new("sh")
        .arg("-c")
        .arg("umask 000 && exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_nod"))
        .args(args)
        .output()
        .expect("nod")
}

/// `curl -X POST` of `body` to `{url}answers` with `headers`: the reply and its status.
fn post(url: &str, body: &[u8], headers: &[&str]) -> String {
    let mut cmd = Command::new("curl");
    cmd.args([
        "-s",
        "-w",
        " %{http_code}",
        "-X",
        "POST",
        "--data-binary",
        "@-",
    ]);
    for h in headers {
        cmd.args(["-H", h]);
    }
    let out = cmd
        .arg(format!("{url}answers"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .and_then(|mut child| {
            use std::io::Write;
            child.stdin.take().expect("stdin").write_all(body)?;
            child.wait_with_output()
        })
        .expect("curl");
    String::from_utf8_lossy(&out.stdout).into_owned()
}
