//! `nod tune` in a real browser against the simulated head: headless Chromium (Debian's,
//! through chromedriver) opens the page, moves a slider and sees the simulated joint follow,
//! changes a limit and sees the shaped curve change, is refused an invalid value, saves a
//! valid robot.toml with its comments kept, plays the clip, writes the settings into the
//! servos, and leaves — and the head eases to neutral. A screenshot is kept in
//! target/test-artefacts/tune.png.

#[path = "support/browser.rs"]
mod browser;
mod support;
#[path = "support/ws.rs"]
mod ws;

use fantoccini::{Client, Locator};
use nod::robot::{DEFAULT_TOML, Robot};
use serde_json::Value;
use std::time::{Duration, Instant};
use ws::Ws;

const SECONDS: Duration = Duration::from_secs(15);

async fn js(c: &Client, script: &str) -> Value {
    c.execute(script, vec![]).await.expect(script)
}

/// Sets an input's value and fires the event the page listens to.
async fn set_input(c: &Client, id: &str, value: f64, event: &str) {
    js(
        c,
        &format!(
            "const e = document.getElementById('{id}'); e.value = {value}; \
             e.dispatchEvent(new Event('{event}')); return e.value;"
        ),
    )
    .await;
}

/// The present angle of joint `k` the page shows, once it has stayed within `tol` of `want`
/// for half a second (the simulated servo overshoots, as a real one does).
async fn present_near(c: &Client, k: usize, want: f64, tol: f64, what: &str) -> f64 {
    let script = format!("return window.nod.state && window.nod.state.present_deg[{k}];");
    let near = |v: &Value| v.as_f64().is_some_and(|x| (x - want).abs() <= tol);
    let deadline = Instant::now() + SECONDS;
    loop {
        browser::wait_for(c, &script, SECONDS, what, near).await;
        tokio::time::sleep(Duration::from_millis(500)).await;
        let v = js(c, &script).await;
        if near(&v) {
            return v.as_f64().expect("angle");
        }
        assert!(Instant::now() < deadline, "{what}: not settled, at {v}");
    }
}

#[tokio::test(flavor = "current_thread")]
async fn a_person_tunes_the_simulated_head_in_chromium() {
    let dir = tempfile::tempdir().expect("tempdir");
    let toml = dir.path().join("robot.toml");
    std::fs::write(&toml, DEFAULT_TOML).expect("robot.toml");
    let toml_arg = toml.to_str().expect("path");
    let served = browser::serve(&["tune", "--sim", "--robot", toml_arg, "--port", "0"]);
    assert!(
        served.url.starts_with("http://127.0.0.1:"),
        "{}",
        served.url
    );
    let (_driver, c) = browser::chromium(dir.path(), (1300, 1150)).await;
    c.goto(&served.url).await.expect("page");
    browser::wait_text(&c, "status", "Tuning the simulated head").await;

    // The simulated servos' present angles, and a picture of the head posed at them.
    present_near(&c, 1, 0.0, 0.3, "yaw at neutral").await;
    browser::wait_for(
        &c,
        "return document.getElementById('view').naturalWidth;",
        SECONDS,
        "a picture of the head",
        |v| v.as_u64() == Some(480),
    )
    .await;

    // A slider moves the joint; the slider's range is the commanded range.
    assert_eq!(
        js(&c, "return document.getElementById('jog-yaw').max;").await,
        "60"
    );
    set_input(&c, "jog-yaw", 20.0, "input").await;
    present_near(&c, 1, 20.0, 0.3, "yaw follows the slider").await;
    let shown = js(
        &c,
        "return [document.getElementById('present-yaw').textContent, window.nod.state.present_deg[1]];",
    )
    .await;
    let cell: f64 = shown[0].as_str().expect("text").parse().expect("a number");
    let yaw = shown[1].as_f64().expect("angle");
    assert!(
        (cell - yaw).abs() < 0.006,
        "the page shows {cell}°, the state says {yaw}°"
    );
    // Asked past its limit (bypassing the slider), the joint stops at the limit.
    js(
        &c,
        "window.nod.send({jog: {joint: 'yaw', deg: 500}}); return 0;",
    )
    .await;
    present_near(&c, 1, 60.0, 0.3, "yaw at its limit").await;
    set_input(&c, "jog-yaw", 20.0, "input").await;
    present_near(&c, 1, 20.0, 0.3, "yaw back").await;

    // A tighter pitch limit changes the shaped curve, which stays within it.
    let before = support::numbers(&js(&c, "return window.nod.preview.axes[0].shaped;").await);
    let raw = support::numbers(&js(&c, "return window.nod.preview.axes[0].raw;").await);
    let top = raw.iter().copied().fold(f64::MIN, f64::max);
    assert!(top > 0.6, "the clip's raw pitch peaks at {top}°");
    // Without the deadband: with it, a clip that creeps past a limit leaves the joint up to a
    // deadband short of it (the commanded angle moves only in deadband steps), so whether the
    // report shows time at the limit would depend on how fast this clip's pitch crosses it.
    set_input(&c, "deadband_deg", 0.0, "change").await;
    set_input(&c, "max_deg-pitch", 2.0, "change").await;
    browser::wait_for(
        &c,
        "return window.nod.preview.axes[0].commanded_max_deg;",
        SECONDS,
        "the preview with the new limit",
        |v| v.as_f64() == Some(0.5),
    )
    .await;
    let after = support::numbers(&js(&c, "return window.nod.preview.axes[0].shaped;").await);
    assert_ne!(before, after);
    let peak = after.iter().copied().fold(f64::MIN, f64::max);
    assert!(peak <= 0.5 + 1e-4, "shaped pitch peaks at {peak}°");
    let at_limit = c
        .find(Locator::Id("report-pitch-at_limit"))
        .await
        .expect("cell")
        .text()
        .await
        .expect("text");
    assert_ne!(at_limit, "0.0 %", "the report shows time at the limit");
    set_input(&c, "deadband_deg", 0.088, "change").await;

    // An invalid value is refused with its key and range, and nothing can be saved.
    set_input(&c, "max_deg-pitch", -40.0, "change").await;
    browser::wait_text(
        &c,
        "invalid",
        "joints.pitch.max_deg = -40 is outside the allowed range",
    )
    .await;
    assert_eq!(
        js(&c, "return document.getElementById('save').disabled;").await,
        true
    );
    assert_eq!(std::fs::read_to_string(&toml).expect("toml"), DEFAULT_TOML);
    set_input(&c, "max_deg-pitch", 2.0, "change").await;
    browser::wait_for(
        &c,
        "return document.getElementById('save').disabled;",
        SECONDS,
        "valid again",
        |v| v == false,
    )
    .await;

    // Saved: the new limit, every comment and every other line as it was.
    browser::click(&c, "save").await;
    browser::wait_text(&c, "status", "Saved").await;
    let saved = std::fs::read_to_string(&toml).expect("toml");
    let robot = Robot::load(Some(&toml)).expect("a valid robot.toml");
    assert_eq!(robot.limits[0].1.0, 2.0);
    let changed: Vec<(&str, &str)> = DEFAULT_TOML
        .lines()
        .zip(saved.lines())
        .filter(|(a, b)| a != b)
        .collect();
    assert_eq!(changed, vec![("max_deg = 25.0", "max_deg = 2.0")]);
    assert_eq!(DEFAULT_TOML.lines().count(), saved.lines().count());

    // The clip plays through the head with the edited shaping: the pitch stays within the new
    // limit while the setpoints move.
    browser::click(&c, "play").await;
    browser::wait_for(
        &c,
        "return window.nod.state.playing;",
        SECONDS,
        "playing",
        |v| v == true,
    )
    .await;
    let (mut pitch_max, mut lo, mut hi) = (f64::MIN, [f64::MAX; 3], [f64::MIN; 3]);
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let s = js(&c, "return window.nod.state;").await;
        let present = support::numbers(&s["present_deg"]);
        let setpoint = support::numbers(&s["setpoint_deg"]);
        pitch_max = pitch_max.max(present[0]);
        for k in 0..3 {
            lo[k] = lo[k].min(setpoint[k]);
            hi[k] = hi[k].max(setpoint[k]);
        }
        if s["playing"] == false {
            break;
        }
        assert!(Instant::now() < deadline, "the clip never ended");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    // nod's part: no setpoint past the limit. The head's: the simulated 0.8 kg head overshoots
    // a fast setpoint (measured: 1.05° at this 0.5° limit when the pitch setpoint rose from
    // −0.48° to 0.40° within one 50 ms update of the page's state), so the present angle is
    // bounded by the limit plus that overshoot, not by the limit.
    assert!(hi[0] <= 0.5 + 1e-4, "a pitch setpoint reached {}°", hi[0]);
    assert!(
        pitch_max <= 0.5 + 1.0,
        "present pitch reached {pitch_max}° (setpoints {lo:?}..{hi:?})"
    );
    assert!(
        (0..3).any(|k| hi[k] - lo[k] > 0.3),
        "the setpoints moved: {lo:?}..{hi:?}"
    );

    // Written into the servos: the head now keeps the new limit whatever it is asked.
    browser::click(&c, "apply").await;
    browser::wait_text(&c, "status", "Written into the servos").await;
    assert_eq!(
        js(&c, "return document.getElementById('jog-pitch').max;").await,
        "0.5"
    );
    js(
        &c,
        "window.nod.send({jog: {joint: 'pitch', deg: 10}}); return 0;",
    )
    .await;
    tokio::time::sleep(Duration::from_secs(2)).await;
    let pitch = present_near(&c, 0, 0.5, 0.4, "pitch at its new limit").await;
    assert!(pitch <= 0.5 + 0.3, "{pitch}");
    set_input(&c, "jog-yaw", -30.0, "input").await;
    present_near(&c, 1, -30.0, 0.3, "yaw at -30").await;
    let shot = c.screenshot().await.expect("screenshot");
    std::fs::write(browser::artefacts().join("tune.png"), shot).expect("png");

    // A second page is refused while this one tunes the head.
    js(
        &c,
        "window.nod.second = ''; const w = new WebSocket(`ws://${location.host}/ws${location.search}`); \
         w.onmessage = (e) => { window.nod.second += e.data; }; return 0;",
    )
    .await;
    browser::wait_for(
        &c,
        "return window.nod.second;",
        SECONDS,
        "the second page refused",
        |v| {
            v.as_str()
                .is_some_and(|s| s.contains("another page is tuning this head"))
        },
    )
    .await;

    // The page goes away: the head eases to neutral. Opened again, it shows it there.
    c.goto("about:blank").await.expect("away");
    let deadline = Instant::now() + SECONDS;
    while !served
        .said()
        .contains("the page went away: easing the head to neutral")
    {
        assert!(Instant::now() < deadline, "{}", served.said());
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    tokio::time::sleep(Duration::from_secs(2)).await;
    c.goto(&served.url).await.expect("page");
    browser::wait_text(&c, "status", "Tuning the simulated head").await;
    present_near(&c, 1, 0.0, 0.3, "yaw back at neutral").await;
    c.close().await.expect("close");

    // Ctrl-C: eased to neutral, exit 0.
    let mut served = served;
    let pid = served.process.0.id().to_string();
    let sent = std::process::Command::new("kill")
        .args(["-INT", &pid])
        .status()
        .expect("kill");
    assert!(sent.success());
    let deadline = Instant::now() + SECONDS;
    let status = loop {
        if let Some(s) = served.process.0.try_wait().expect("wait") {
            break s;
        }
        assert!(
            Instant::now() < deadline,
            "nod tune did not stop: {}",
            served.said()
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    };
    assert!(status.success(), "{status}: {}", served.said());
    // Its last words reach this test through a pipe and a thread: a moment later.
    let deadline = Instant::now() + SECONDS;
    while !served.said().contains("Ctrl-C: easing the head to neutral") {
        assert!(Instant::now() < deadline, "{}", served.said());
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// The page's WebSocket, opened as the page opens it (its token, its Origin).
fn page_socket(served: &browser::Served, answer_pings: bool) -> Ws {
    let rest = served.url.trim_start_matches("http://");
    let (host, query) = rest.split_once('/').expect("url");
    let port = host
        .rsplit_once(':')
        .expect("port")
        .1
        .parse()
        .expect("port");
    let path = format!("/ws{}", query.trim_start_matches('/'));
    ws::connect_with(
        port,
        &path,
        host,
        Some(&format!("http://{host}")),
        answer_pings,
    )
    .expect("the page's WebSocket")
}

/// Waits until the page was told present yaw within 0.5° of `want`.
fn yaw_reaches(page: &Ws, want: f64) {
    let deadline = Instant::now() + SECONDS;
    loop {
        let yaw = page.received().iter().rev().find_map(|t| {
            serde_json::from_str::<Value>(t).ok()?["state"]["present_deg"][1].as_f64()
        });
        if yaw.is_some_and(|y| (y - want).abs() < 0.5) {
            return;
        }
        assert!(
            Instant::now() < deadline,
            "yaw never reached {want}°: {yaw:?}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_connection_that_goes_silent_eases_the_head_to_neutral() {
    let dir = tempfile::tempdir().expect("tempdir");
    let toml = dir.path().join("robot.toml");
    std::fs::write(&toml, DEFAULT_TOML).expect("robot.toml");
    let served = browser::serve(&[
        "tune",
        "--sim",
        "--robot",
        toml.to_str().expect("path"),
        "--port",
        "0",
    ]);
    // It answers no ping: a connection lost without a word.
    let page = page_socket(&served, false);
    page.send(r#"{"jog":{"joint":"yaw","deg":15}}"#);
    yaw_reaches(&page, 15.0);
    // Within the silence limit (3 s) the server lets it go.
    let since = Instant::now();
    while !page.closed() {
        assert!(since.elapsed() < SECONDS, "still served: {}", served.said());
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(page.received()[0].contains("\"hello\""));
    // What nod tune says reaches this test through a pipe and a thread: a moment later.
    let deadline = Instant::now() + SECONDS;
    loop {
        let said = served.said();
        if said.contains("the page has been silent")
            && said.contains("the page went away: easing the head to neutral")
        {
            break;
        }
        assert!(Instant::now() < deadline, "{said}");
        std::thread::sleep(Duration::from_millis(100));
    }
    // The next page finds the head back at neutral.
    let next = page_socket(&served, true);
    yaw_reaches(&next, 0.0);
    assert!(next.received()[0].contains("\"hello\""));
}
