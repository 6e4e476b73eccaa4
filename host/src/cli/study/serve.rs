//! `nod study serve STUDY/ [--port P] [--address A]`: serves the raters' page and videos (never
//! the key) and saves each rater's answers, checked against the key, as
//! STUDY/answers/rater-N.json.
//!
//! Each rater's link carries their own token (the key's, printed at start): answers are taken
//! as rater N's only with rater N's token, only as JSON, and only from the study's own page
//! (`Origin`), so neither another rater nor another web page can file them. `Host` must name
//! this server by address (no DNS rebinding). Each connection is served on its own with time
//! limits, so a stalled upload or a client that never reads does not delay the others.

use anyhow::{Context, Result};
use axum::Router;
use axum::body::Body;
use axum::extract::{Path as UrlPath, Request, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::middleware::{Next, from_fn_with_state};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use bytes::Bytes;
use nod::study::answers::Answers;
use nod::study::{KEY_PATH, Key, StudyError};
use nod::web::{Guard, Limits, Token};
use std::io::{Read, Seek, SeekFrom, Write};
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

/// The largest answers file taken.
const MAX_BODY: usize = 1 << 20;

/// How long an answers upload may take in all (a page sends a few kB at once).
const BODY_TIME: Duration = Duration::from_secs(20);

/// The most of a video one response carries (a browser asks for the rest by range).
const MAX_CHUNK: u64 = 8 << 20;

/// What clients may hold: a handful of raters' browsers, each with a few connections.
const LIMITS: Limits = Limits {
    connections: 64,
    headers: Duration::from_secs(10),
    stalled: Duration::from_secs(10),
};

/// The header the page sends its rater's token in (a header a cross-site form cannot set).
const TOKEN_HEADER: header::HeaderName = header::HeaderName::from_static("x-nod-token");

/// Arguments of `nod study serve`.
#[derive(clap::Args)]
pub struct Args {
    /// The study folder (`nod study make`'s output).
    study: PathBuf,
    /// Port (0: any free one; the URL printed says which).
    #[arg(long, default_value_t = 8000)]
    port: u16,
    /// Address to listen on (127.0.0.1: this machine only; 0.0.0.0 lets colleagues on the
    /// same network open the page, each with their own link).
    #[arg(long, default_value = "127.0.0.1")]
    address: std::net::IpAddr,
}

struct Study {
    dir: PathBuf,
    key: Key,
    page: Bytes,
    guard: Guard,
    /// Per rater (1-based: index + 1).
    tokens: Vec<Token>,
}

#[derive(Clone)]
struct App(Arc<Study>);

/// Runs the command (until interrupted).
pub fn run(args: &Args) -> Result<()> {
    let key = Key::load(&args.study)?;
    let page = std::fs::read(args.study.join("index.html"))
        .with_context(|| format!("{}: not a study folder", args.study.display()))?;
    let key_path = args.study.join(KEY_PATH);
    if std::fs::metadata(&key_path).is_ok_and(|m| m.permissions().mode() & 0o077 != 0) {
        eprintln!(
            "nod study: warning: {} is readable by other users of this machine (chmod 600 it)",
            key_path.display()
        );
    }
    let tokens: Vec<Token> = if key.tokens.is_empty() {
        eprintln!(
            "nod study: this study was made by an older nod without raters' tokens: these \
             links hold only while this server runs"
        );
        (0..key.playlists.len())
            .map(|_| Token::random())
            .collect::<Result<_, _>>()
            .context("drawing the raters' tokens from the OS")?
    } else {
        // Key::load checked each is a token.
        key.tokens.iter().filter_map(|t| Token::parse(t)).collect()
    };
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the study's server")?;
    let (address, port, dir) = (args.address, args.port, args.study.clone());
    rt.block_on(async move {
        let listener = tokio::net::TcpListener::bind((address, port))
            .await
            .with_context(|| format!("listening on {address}:{port}"))?;
        let guard = Guard::new(listener.local_addr()?, true);
        if let Some(warning) = guard.exposure() {
            eprintln!("nod study: warning: {warning}");
        }
        println!(
            "nod study: serving {} at {} (answers go to {}); Ctrl-C stops. Each rater's link:",
            key.study,
            guard.url("/"),
            dir.join("answers").display()
        );
        for (r, t) in tokens.iter().enumerate() {
            let n = r + 1;
            println!(
                "  rater {n}: {}",
                guard.url(&format!("/?rater={n}&token={}", t.as_str()))
            );
        }
        std::io::stdout().flush()?;
        let app = App(Arc::new(Study {
            dir,
            key,
            page: page.into(),
            guard,
            tokens,
        }));
        let router = Router::new()
            .route("/", get(index))
            .route("/index.html", get(index))
            .route("/videos/{file}", get(video))
            .route("/answers", post(answers))
            .fallback(|| async { text(StatusCode::NOT_FOUND, "not found") })
            .layer(from_fn_with_state(app.clone(), admit))
            .with_state(app);
        nod::web::serve(listener, router, LIMITS).await;
        Ok(())
    })
}

fn text(status: StatusCode, body: &str) -> Response {
    (
        status,
        [(header::CONTENT_TYPE, "text/plain; charset=utf-8")],
        body.to_string(),
    )
        .into_response()
}

/// Every request names this server by address; every response is hardened.
async fn admit(State(app): State<App>, request: Request, next: Next) -> Response {
    let host = request
        .headers()
        .get(header::HOST)
        .and_then(|v| v.to_str().ok());
    if let Err(why) = app.0.guard.check_host(host) {
        eprintln!(
            "nod study: refused {} {}: {why}",
            request.method(),
            request.uri().path()
        );
        return text(StatusCode::FORBIDDEN, &why.to_string());
    }
    let mut response = next.run(request).await;
    nod::web::harden(response.headers_mut());
    response
}

async fn index(State(app): State<App>) -> Response {
    (
        [(header::CONTENT_TYPE, "text/html; charset=utf-8")],
        app.0.page.clone(),
    )
        .into_response()
}

/// A study video, whole or the byte range asked for (browsers seek with ranges).
async fn video(
    State(app): State<App>,
    UrlPath(file): UrlPath<String>,
    headers: HeaderMap,
) -> Response {
    let code = file.strip_suffix(".mp4").unwrap_or("");
    // Only a study video: no path into the rest of the folder (the key).
    if app.0.key.video(code).is_none() {
        return text(StatusCode::NOT_FOUND, "no such video");
    }
    let path = app.0.dir.join("videos").join(format!("{code}.mp4"));
    let range = headers
        .get(header::RANGE)
        .and_then(|v| v.to_str().ok())
        .map(str::to_string);
    let dir = app.0.dir.clone();
    let read = tokio::task::spawn_blocking(move || read_video(&dir, &path, range.as_deref())).await;
    let Ok(Some((bytes, start, len, ranged))) = read else {
        return text(StatusCode::NOT_FOUND, "video missing from the study folder");
    };
    let end = start + bytes.len() as u64;
    let mut response = Response::new(Body::from(bytes));
    let h = response.headers_mut();
    h.insert(
        header::CONTENT_TYPE,
        header::HeaderValue::from_static("video/mp4"),
    );
    h.insert(
        header::ACCEPT_RANGES,
        header::HeaderValue::from_static("bytes"),
    );
    if ranged {
        *response.status_mut() = StatusCode::PARTIAL_CONTENT;
        if let Ok(v) =
            header::HeaderValue::from_str(&format!("bytes {start}-{}/{len}", end.saturating_sub(1)))
        {
            response.headers_mut().insert(header::CONTENT_RANGE, v);
        }
    }
    response
}

/// The bytes of `path` to send, where they start, the file's length and whether a range was
/// asked for; `None` unless it is a regular file in the study's own `videos/` folder (a
/// symbolic link, in the folder or as the folder, is not followed).
fn read_video(dir: &Path, path: &Path, range: Option<&str>) -> Option<(Vec<u8>, u64, u64, bool)> {
    let videos = std::fs::symlink_metadata(dir.join("videos")).ok()?;
    if !videos.is_dir() {
        return None;
    }
    use rustix::fs::{Mode, OFlags};
    let flags = OFlags::RDONLY | OFlags::NOFOLLOW | OFlags::CLOEXEC | OFlags::NONBLOCK;
    let mut file = std::fs::File::from(rustix::fs::open(path, flags, Mode::empty()).ok()?);
    let meta = file.metadata().ok()?;
    if !meta.is_file() {
        return None;
    }
    let len = meta.len();
    let (start, last) = match range {
        Some(r) => parse_range(r, len)?,
        None => (0, len.checked_sub(1)?),
    };
    let n = (last - start + 1).min(MAX_CHUNK);
    file.seek(SeekFrom::Start(start)).ok()?;
    let mut bytes = Vec::with_capacity(n as usize);
    file.take(n).read_to_end(&mut bytes).ok()?;
    Some((bytes, start, len, range.is_some()))
}

/// A rater's answers: JSON from the study's own page (or a script, which sends no Origin),
/// with that rater's token.
async fn answers(State(app): State<App>, headers: HeaderMap, body: Body) -> Response {
    let value = |name| {
        headers
            .get(name)
            .and_then(|v: &header::HeaderValue| v.to_str().ok())
    };
    let host = value(header::HOST).unwrap_or("");
    if let Err(why) = app.0.guard.check_origin(value(header::ORIGIN), host) {
        eprintln!("nod study: refused answers: {why}");
        return text(StatusCode::FORBIDDEN, &why.to_string());
    }
    if !value(header::CONTENT_TYPE).is_some_and(|t| t.starts_with("application/json")) {
        return text(
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            "answers are sent as application/json",
        );
    }
    let body = match tokio::time::timeout(BODY_TIME, axum::body::to_bytes(body, MAX_BODY)).await {
        Ok(Ok(b)) => b,
        Ok(Err(e)) => return text(StatusCode::BAD_REQUEST, &format!("unreadable answers: {e}")),
        Err(_) => {
            return text(
                StatusCode::REQUEST_TIMEOUT,
                "the answers took too long to arrive",
            );
        }
    };
    let Ok(body) = std::str::from_utf8(&body) else {
        return text(StatusCode::BAD_REQUEST, "answers are UTF-8 JSON");
    };
    match save(&app.0, value(TOKEN_HEADER), body) {
        Ok(path) => {
            eprintln!("nod study: saved {}", path.display());
            text(StatusCode::OK, "saved")
        }
        Err((status, e)) => {
            eprintln!("nod study: refused answers: {e}");
            text(status, &e)
        }
    }
}

/// Checks `body` against the key and the rater's `token` and writes it as the rater's file
/// (never over another).
fn save(study: &Study, token: Option<&str>, body: &str) -> Result<PathBuf, (StatusCode, String)> {
    let a =
        Answers::parse(body, &study.key, Path::new("the answers sent")).map_err(|e| match e {
            StudyError::Answers { detail, .. } => (StatusCode::BAD_REQUEST, detail),
            e => (StatusCode::BAD_REQUEST, e.to_string()),
        })?;
    let theirs = a.rater.checked_sub(1).and_then(|r| study.tokens.get(r));
    if !theirs.is_some_and(|t| token.is_some_and(|given| t.matches(given))) {
        return Err((
            StatusCode::FORBIDDEN,
            format!(
                "rater {}'s answers come only with rater {}'s token (the one in their link)",
                a.rater, a.rater
            ),
        ));
    }
    let path = study
        .dir
        .join("answers")
        .join(format!("rater-{}.json", a.rater));
    if path.exists() {
        return Err((
            StatusCode::CONFLICT,
            format!(
                "rater {}'s answers are already saved ({})",
                a.rater,
                path.display()
            ),
        ));
    }
    nod::files::AtomicFile::write_whole(&path, body.as_bytes())
        .map_err(|e| (StatusCode::INTERNAL_SERVER_ERROR, e.to_string()))?;
    Ok(path)
}

/// `bytes=A-B`, `bytes=A-` or `bytes=-N` within a file of `len` bytes.
fn parse_range(value: &str, len: u64) -> Option<(u64, u64)> {
    let (a, b) = value.strip_prefix("bytes=")?.split_once('-')?;
    let last = len.checked_sub(1)?;
    let (start, end) = match (a.trim(), b.trim()) {
        ("", n) => (len.saturating_sub(n.parse().ok()?), last),
        (a, "") => (a.parse().ok()?, last),
        (a, b) => (a.parse().ok()?, b.parse::<u64>().ok()?.min(last)),
    };
    (start <= end).then_some((start, end))
}

#[cfg(test)]
mod tests {
    use super::parse_range;

    #[test]
    fn ranges() {
        assert_eq!(parse_range("bytes=0-", 10), Some((0, 9)));
        assert_eq!(parse_range("bytes=2-4", 10), Some((2, 4)));
        assert_eq!(parse_range("bytes=-3", 10), Some((7, 9)));
        assert_eq!(parse_range("bytes=5-100", 10), Some((5, 9)));
        assert_eq!(parse_range("bytes=9-2", 10), None);
        assert_eq!(parse_range("bytes=0-", 0), None);
    }
}
