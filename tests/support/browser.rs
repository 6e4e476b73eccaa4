//! A real browser for the page tests: Debian's headless Chromium through chromedriver
//! (WebDriver over plain HTTP on loopback), and the `nod` server a page talks to. Every
//! process leads a process group of its own and is killed with it when the test ends, however
//! it ends (chromedriver's Chromium goes with it).
#![allow(dead_code)]

use fantoccini::{Client, ClientBuilder, Locator};
use serde_json::{Value, json};
use std::io::{BufRead, Read};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A child process killed, with its process group, when dropped.
pub struct Reaped(pub Child);

impl Drop for Reaped {
    fn drop(&mut self) {
        let group = format!("-{}", self.0.id());
        let _ = Command::new("kill").args(["-KILL", "--", &group]).status();
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Where the tests keep their screenshots (target/test-artefacts/).
pub fn artefacts() -> PathBuf {
    let dir = crate::support::root().join("target/test-artefacts");
    std::fs::create_dir_all(&dir).expect("dir");
    dir
}

/// A port nothing listens on.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// A `nod` serving a page.
pub struct Served {
    /// The process (killed when dropped).
    pub process: Reaped,
    /// The page's URL.
    pub url: String,
    /// What it printed after the URL, on standard output and error, as it comes.
    pub output: Arc<Mutex<String>>,
}

impl Served {
    /// What it printed so far.
    pub fn said(&self) -> String {
        self.output.lock().expect("output").clone()
    }
}

/// `nod ARGS…` serving a page: its URL is the first `http://` word of its first line on
/// standard output. The rest of its output is read as it comes (a full pipe would block it).
pub fn serve(args: &[&str]) -> Served {
    let mut child = Command::new(env!("CARGO_BIN_EXE_nod"))
        .args(args)
        .process_group(0)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("nod");
    let mut stdout = std::io::BufReader::new(child.stdout.take().expect("stdout"));
    let mut line = String::new();
    stdout.read_line(&mut line).expect("url");
    let output = Arc::new(Mutex::new(String::new()));
    let stderr = child.stderr.take().expect("stderr");
    for stream in [Box::new(stdout) as Box<dyn Read + Send>, Box::new(stderr)] {
        let output = Arc::clone(&output);
        std::thread::spawn(move || {
            for l in std::io::BufReader::new(stream)
                .lines()
                .map_while(Result::ok)
            {
                let mut o = output.lock().expect("output");
                o.push_str(&l);
                o.push('\n');
            }
        });
    }
    let process = Reaped(child);
    let url = line
        .split_whitespace()
        .find(|w| w.starts_with("http://"))
        .unwrap_or_else(|| panic!("no URL in `{line}`"))
        .to_string();
    Served {
        process,
        url,
        output,
    }
}

/// Headless Chromium driven through chromedriver, its profile and downloads under `dir`.
pub async fn chromium(dir: &Path, window: (u32, u32)) -> (Reaped, Client) {
    chromium_with(dir, window, &[]).await
}

/// The same, with more command-line switches (`--host-resolver-rules=…`).
pub async fn chromium_with(dir: &Path, window: (u32, u32), extra: &[&str]) -> (Reaped, Client) {
    let port = free_port();
    let driver = Command::new("chromedriver")
        .arg(format!("--port={port}"))
        .process_group(0)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("chromedriver (scripts/setup installs chromium-driver)");
    let driver = Reaped(driver);
    let downloads = dir.join("downloads");
    std::fs::create_dir_all(&downloads).expect("dir");
    let profile = dir.join("profile");
    let caps = json!({
        "goog:chromeOptions": {
            "binary": "/usr/bin/chromium",
            "args": ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic",
                     "--no-first-run", "--disable-background-networking",
                     "--disable-component-update", "--disable-sync", "--mute-audio",
                     "--autoplay-policy=no-user-gesture-required",
                     format!("--window-size={},{}", window.0, window.1),
                     format!("--user-data-dir={}", profile.display())],
            "prefs": {"download.default_directory": downloads.display().to_string(),
                      "download.prompt_for_download": false}
        }
    });
    let mut caps = caps;
    if let Some(args) = caps["goog:chromeOptions"]["args"].as_array_mut() {
        args.extend(extra.iter().map(|a| json!(a)));
    }
    let Value::Object(caps) = caps else {
        unreachable!()
    };
    let webdriver = format!("http://127.0.0.1:{port}");
    let deadline = Instant::now() + Duration::from_secs(20);
    let client = loop {
        let http = hyper_util::client::legacy::connect::HttpConnector::new();
        match ClientBuilder::new(http)
            .capabilities(caps.clone())
            .connect(&webdriver)
            .await
        {
            Ok(c) => break c,
            Err(e) if Instant::now() < deadline => {
                let _ = e;
                tokio::time::sleep(Duration::from_millis(200)).await;
            }
            Err(e) => panic!("no WebDriver session: {e}"),
        }
    };
    (driver, client)
}

/// Clicks element `id`.
pub async fn click(c: &Client, id: &str) {
    c.find(Locator::Id(id))
        .await
        .expect(id)
        .click()
        .await
        .expect("click");
}

/// Waits (up to 20 s) until element `id`'s text contains `want`; returns the text.
pub async fn wait_text(c: &Client, id: &str, want: &str) -> String {
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let t = c
            .find(Locator::Id(id))
            .await
            .expect(id)
            .text()
            .await
            .expect("text");
        if t.contains(want) {
            return t;
        }
        assert!(Instant::now() < deadline, "#{id} says `{t}`, not `{want}`");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// Runs `script` in the page until `done` holds for what it returns (up to `within`);
/// returns that value.
pub async fn wait_for(
    c: &Client,
    script: &str,
    within: Duration,
    what: &str,
    done: impl Fn(&Value) -> bool,
) -> Value {
    let deadline = Instant::now() + within;
    loop {
        let v = c.execute(script, vec![]).await.expect("script");
        if done(&v) {
            return v;
        }
        assert!(Instant::now() < deadline, "{what}: the page says {v}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}
