//! `nod tune`'s page as an attacker meets it, against the simulated head: requests without
//! the token, with a foreign `Host` (DNS rebinding) or from another origin are refused and
//! leave the head where it was; another local user cannot learn the token; and a page that
//! floods the head's queue and then goes (closed or reset) leaves the head at neutral within
//! the ease time.

#[path = "support/browser.rs"]
mod browser;
mod support;
#[path = "support/ws.rs"]
mod ws;

use nod::robot::DEFAULT_TOML;
use serde_json::Value;
use std::process::Command;
use std::time::{Duration, Instant};
use ws::{End, Ws};

/// A `nod tune --sim` on a port of its own, with the default robot.
struct Tune {
    served: browser::Served,
    port: u16,
    token: String,
    _dir: tempfile::TempDir,
}

impl Tune {
    fn start(extra: &[&str]) -> Self {
        let dir = tempfile::tempdir().expect("tempdir");
        let toml = dir.path().join("robot.toml");
        std::fs::write(&toml, DEFAULT_TOML).expect("robot.toml");
        let mut args = vec!["tune", "--sim", "--robot", support::s(&toml), "--port", "0"];
        args.extend(extra);
        let served = browser::serve(&args);
        let rest = served.url.strip_prefix("http://127.0.0.1:").expect("url");
        let (port, query) = rest.split_once("/?token=").expect("a token in the URL");
        Self {
            port: port.parse().expect("port"),
            token: query.to_string(),
            served,
            _dir: dir,
        }
    }

    fn host(&self) -> String {
        format!("127.0.0.1:{}", self.port)
    }

    fn origin(&self) -> String {
        format!("http://{}", self.host())
    }

    /// The page's WebSocket as the page opens it.
    fn page(&self) -> Result<Ws, String> {
        let path = format!("/ws?token={}", self.token);
        ws::connect(self.port, &path, &self.host(), Some(&self.origin()))
    }

    /// A page that has been greeted (retrying while the last one is still being let go).
    fn greeted_page(&self) -> Ws {
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            let ws = self.page().expect("the page's WebSocket");
            let greeted = Instant::now() + Duration::from_secs(5);
            while Instant::now() < greeted {
                let got = ws.received();
                if got.iter().any(|t| t.contains("\"hello\"")) {
                    return ws;
                }
                if got.iter().any(|t| t.contains("another page")) {
                    break;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            assert!(Instant::now() < deadline, "no page greeted");
            ws.end(End::Close);
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// HTTP status of `GET path` with `host`.
    fn get(&self, path: &str, host: &str) -> String {
        let out = Command::new("curl")
            .args(["-s", "-o", "/dev/null", "-w", "%{http_code}", "-H"])
            .arg(format!("Host: {host}"))
            .arg(format!("http://127.0.0.1:{}{path}", self.port))
            .output()
            .expect("curl");
        String::from_utf8_lossy(&out.stdout).into_owned()
    }
}

/// The latest present angles a page was told.
fn present(ws: &Ws) -> Option<[f64; 3]> {
    ws.received().iter().rev().find_map(|t| {
        let v: Value = serde_json::from_str(t).ok()?;
        let p = v["state"]["present_deg"].as_array()?;
        Some([p[0].as_f64()?, p[1].as_f64()?, p[2].as_f64()?])
    })
}

/// Waits until `ws` reports the head within `tol` of `want` on every joint; how long it took.
fn settles(ws: &Ws, want: [f64; 3], tol: f64, within: Duration, what: &str) -> Duration {
    let start = Instant::now();
    loop {
        if let Some(p) = present(ws)
            && p.iter().zip(want).all(|(a, b)| (a - b).abs() <= tol)
        {
            return start.elapsed();
        }
        assert!(
            start.elapsed() < within,
            "{what}: the head is at {:?} after {within:?}",
            present(ws)
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

const NEUTRAL: [f64; 3] = [0.0; 3];
/// The simulated servo's settling (it overshoots a little, as a real one does).
const AT: f64 = 0.5;
/// The default robot.toml's motion.ease_s.
const EASE: Duration = Duration::from_millis(1500);

#[test]
fn requests_without_the_token_by_a_foreign_host_or_origin_are_refused_and_move_nothing() {
    let tune = Tune::start(&[]);
    let (t, host) = (tune.token.clone(), tune.host());
    assert_eq!(t.len(), 32, "128 random bits as hex");
    // The page and its sound: only with the token, only by this server's address.
    assert_eq!(tune.get(&format!("/?token={t}"), &host), "200");
    assert_eq!(tune.get(&format!("/clip.wav?token={t}"), &host), "200");
    assert_eq!(
        tune.get(&format!("/?token={t}"), &format!("localhost:{}", tune.port)),
        "200"
    );
    for path in [
        "/",
        "/clip.wav",
        "/?token=",
        "/?token=00112233445566778899aabbccddeeff",
    ] {
        assert_eq!(tune.get(path, &host), "403", "{path}");
    }
    let rebound = format!("evil.example:{}", tune.port);
    assert_eq!(tune.get(&format!("/?token={t}"), &rebound), "403");

    let watch = tune.greeted_page();
    settles(
        &watch,
        NEUTRAL,
        AT,
        Duration::from_secs(10),
        "at neutral first",
    );
    // Every refused WebSocket also tries to move the head, were it let in.
    let jog = r#"{"jog":{"joint":"yaw","deg":45}}"#;
    let path = format!("/ws?token={t}");
    let refusals = [
        (
            path.clone(),
            host.clone(),
            Some("http://evil.example".to_string()),
            "Origin",
        ),
        (path.clone(), host.clone(), None, "no Origin header"),
        (
            path.clone(),
            rebound.clone(),
            Some(format!("http://{rebound}")),
            "is not this server",
        ),
        (
            "/ws".into(),
            host.clone(),
            Some(tune.origin()),
            "no valid token",
        ),
        (
            "/ws?token=0".into(),
            host.clone(),
            Some(tune.origin()),
            "no valid token",
        ),
    ];
    for (path, host, origin, why) in &refusals {
        match ws::connect(tune.port, path, host, origin.as_deref()) {
            Ok(ws) => {
                ws.send(jog);
                panic!("{path} Host {host} Origin {origin:?} was let in");
            }
            Err(e) => assert!(e.contains("403") && e.contains(why), "{why}: {e}"),
        }
    }
    std::thread::sleep(Duration::from_millis(500));
    let p = present(&watch).expect("state");
    assert!(p[1].abs() <= AT, "yaw moved to {}", p[1]);
    let said = tune.served.said();
    assert!(
        said.contains("refused a WebSocket: Origin \"http://evil.example\""),
        "{said}"
    );
    assert!(
        !said.contains("a page connected\nnod tune: a page connected"),
        "{said}"
    );
    watch.end(End::Close);

    // Another local user: the token is not on the command line or in the environment they can
    // read, and without it they are refused.
    let pid = tune.served.process.0.id();
    let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).expect("cmdline");
    assert!(!String::from_utf8_lossy(&cmdline).contains(&t));
    if support::is_root() {
        let out = Command::new("runuser")
            .args([
                "-u",
                "nobody",
                "--",
                "curl",
                "-s",
                "-o",
                "/dev/null",
                "-w",
                "%{http_code}",
            ])
            .arg(format!("http://{host}/"))
            .output()
            .expect("runuser");
        assert_eq!(String::from_utf8_lossy(&out.stdout), "403");
        let environ = Command::new("runuser")
            .args(["-u", "nobody", "--", "cat"])
            .arg(format!("/proc/{pid}/environ"))
            .output()
            .expect("runuser");
        assert!(
            !environ.status.success(),
            "another user reads nod's environment"
        );
    } else {
        eprintln!("skipped: another local user's client needs root (runuser -u nobody)");
    }
}

/// Serves `html` to every request on `127.0.0.2` (another origin, as `evil.test`), until the
/// test ends.
fn evil_site(html: String) -> u16 {
    use std::io::{Read, Write};
    let listener = std::net::TcpListener::bind("127.0.0.2:0").expect("127.0.0.2");
    let port = listener.local_addr().expect("addr").port();
    std::thread::spawn(move || {
        for mut c in listener.incoming().map_while(Result::ok) {
            let mut buf = [0u8; 4096];
            let _ = c.read(&mut buf);
            let _ = write!(
                c,
                "HTTP/1.1 200 OK\r\nContent-Type: text/html\r\nContent-Length: {}\r\n\
                 Connection: close\r\n\r\n{html}",
                html.len()
            );
        }
    });
    port
}

#[tokio::test(flavor = "current_thread")]
async fn a_page_of_another_origin_in_chromium_cannot_move_the_head() {
    let tune = Tune::start(&[]);
    // The worst case: the attacker's page even knows the token; the Origin check alone holds.
    let html = format!(
        r#"<!doctype html><script>
window.result = "pending";
const ws = new WebSocket("ws://127.0.0.1:{port}/ws?token={token}");
ws.onopen = () => {{ window.result = "open"; ws.send(JSON.stringify({{jog: {{joint: "pitch", deg: -33}}}})); }};
ws.onerror = () => {{ window.result = "refused"; }};
</script>"#,
        port = tune.port,
        token = tune.token
    );
    let evil = evil_site(html);
    let dir = tempfile::tempdir().expect("tempdir");
    let (_driver, c) = browser::chromium_with(
        dir.path(),
        (800, 600),
        &["--host-resolver-rules=MAP evil.test 127.0.0.2"],
    )
    .await;
    c.goto(&format!("http://evil.test:{evil}/"))
        .await
        .expect("the other site");
    let got = browser::wait_for(
        &c,
        "return window.result;",
        Duration::from_secs(15),
        "the other origin's WebSocket",
        |v| v.as_str() != Some("pending"),
    )
    .await;
    assert_eq!(got, "refused");
    let said = tune.served.said();
    assert!(
        said.contains(&format!(
            "refused a WebSocket: Origin \"http://evil.test:{evil}\""
        )),
        "{said}"
    );
    assert!(!said.contains("a page connected"), "{said}");
    // No page holds the head, and it is where it started.
    let watch = tune.greeted_page();
    settles(&watch, NEUTRAL, AT, Duration::from_secs(10), "at neutral");
    watch.end(End::Close);
    c.close().await.expect("close");
}

#[test]
fn the_page_cannot_widen_a_limit_past_the_hard_range() {
    let tune = Tune::start(&[]);
    let page = tune.greeted_page();
    let hello: Value = page
        .received()
        .iter()
        .find_map(|t| {
            serde_json::from_str::<Value>(t)
                .ok()
                .filter(|v| v.get("hello").is_some())
        })
        .expect("hello");
    // The page shows the hard range, read-only.
    assert_eq!(hello["hello"]["limits"]["yaw"]["hard_max_deg"], 100.0);
    // What the issue's attacker typed: every joint to ±179°, no margin, the fastest speeds.
    let mut t = hello["hello"]["tunables"].clone();
    for k in 0..3 {
        t["joints"][k]["min_deg"] = (-179.0).into();
        t["joints"][k]["max_deg"] = 179.0.into();
        t["joints"][k]["load_margin_deg"] = 0.0.into();
    }
    page.send(&serde_json::json!({ "edit": t }).to_string());
    page.send(r#""save""#);
    page.send(r#""apply""#);
    let start = Instant::now();
    let replies = loop {
        let r: Vec<String> = page
            .received()
            .into_iter()
            .filter(|t| !t.contains("\"state\""))
            .collect();
        if r.len() >= 4 {
            break r;
        }
        assert!(start.elapsed() < Duration::from_secs(20), "{r:?}");
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(
        replies[1].contains("invalid")
            && replies[1]
                .contains("joints.pitch.min_deg = -179 is outside the joint's hard range -45..=45"),
        "{}",
        replies[1]
    );
    assert!(replies[2].contains("not saved"), "{}", replies[2]);
    assert!(replies[3].contains("not applied"), "{}", replies[3]);
    let toml = tune._dir.path().join("robot.toml");
    let saved = std::fs::read_to_string(&toml).expect("robot.toml");
    assert_eq!(saved, DEFAULT_TOML, "robot.toml unchanged");
    // A valid edit is saved, and robot.toml keeps the mode its owner gave it.
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&toml, std::fs::Permissions::from_mode(0o600)).expect("chmod");
    let mut ok = hello["hello"]["tunables"].clone();
    ok["joints"][1]["max_deg"] = 50.0.into();
    page.send(&serde_json::json!({ "edit": ok }).to_string());
    page.send(r#""save""#);
    let start = Instant::now();
    while !page.received().iter().any(|t| t.contains("\"saved\"")) {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "{:?}",
            page.received()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let text = std::fs::read_to_string(&toml).expect("robot.toml");
    assert!(
        text.contains("max_deg = 50.0") || text.contains("max_deg = 50\n"),
        "{text}"
    );
    let mode = std::fs::metadata(&toml).expect("meta").permissions().mode() & 0o777;
    assert_eq!(mode, 0o600);
    page.end(End::Close);
}

#[test]
fn a_script_without_origin_is_let_in_only_when_allowed() {
    let tune = Tune::start(&["--allow-no-origin"]);
    let path = format!("/ws?token={}", tune.token);
    let ws = ws::connect(tune.port, &path, &tune.host(), None).expect("let in");
    ws.send(r#"{"jog":{"joint":"yaw","deg":10}}"#);
    settles(
        &ws,
        [0.0, 10.0, 0.0],
        AT,
        Duration::from_secs(10),
        "yaw follows the script",
    );
    // Still not from another origin, nor without the token.
    assert!(ws::connect(tune.port, &path, &tune.host(), Some("http://evil.example")).is_err());
    assert!(ws::connect(tune.port, "/ws", &tune.host(), None).is_err());
    ws.end(End::Close);
}

#[test]
fn a_flood_then_a_dropped_page_always_ends_at_neutral_within_the_ease_time() {
    let tune = Tune::start(&[]);
    let mut busy = 0;
    let mut slowest = Duration::ZERO;
    for how in [End::Close, End::Abort] {
        for run in 0..10 {
            let page = tune.greeted_page();
            page.send(r#"{"jog":{"joint":"yaw","deg":-80}}"#);
            page.send(r#"{"jog":{"joint":"pitch","deg":70}}"#);
            // Away from neutral (towards the limits: -60°, 23.5°) before the flood.
            let start = Instant::now();
            while present(&page).is_none_or(|p| p[1] > -30.0) {
                assert!(
                    start.elapsed() < Duration::from_secs(10),
                    "yaw did not move"
                );
                std::thread::sleep(Duration::from_millis(10));
            }
            for k in 0..20_000 {
                let deg = if k % 2 == 0 { -80 } else { 70 };
                let joint = ["yaw", "pitch"][k % 2];
                if !page.send(&format!(r#"{{"jog":{{"joint":"{joint}","deg":{deg}}}}}"#)) {
                    break;
                }
            }
            busy += page
                .received()
                .iter()
                .filter(|t| t.contains("busy:"))
                .count();
            page.end(how);
            let gone = Instant::now();
            let watch = tune.greeted_page();
            let within = EASE + Duration::from_millis(500);
            settles(
                &watch,
                NEUTRAL,
                AT,
                within.saturating_sub(gone.elapsed()),
                &format!("{how:?} run {run}"),
            );
            slowest = slowest.max(gone.elapsed());
            watch.end(End::Close);
        }
    }
    eprintln!("the slowest return to neutral: {slowest:?}; {busy} busy refusals");
    assert!(
        busy > 0,
        "the floods never filled the queue: the test did not test it"
    );
    let said = tune.served.said();
    assert!(!said.contains("not taking requests"), "{said}");
}
