//! `nod study serve STUDY/ [--port P] [--address A]`: serves the raters' page and videos (never
//! the key) and saves each rater's answers, checked against the key, as
//! STUDY/answers/rater-N.json.

use anyhow::{Context, Result};
use nod::study::answers::Answers;
use nod::study::{Key, StudyError};
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use tiny_http::{Header, Method, Request, Response, Server};

/// The largest answers file taken.
const MAX_BODY: u64 = 1 << 20;

/// Arguments of `nod study serve`.
#[derive(clap::Args)]
pub struct Args {
    /// The study folder (`nod study make`'s output).
    study: PathBuf,
    /// Port (0: any free one; the URL printed says which).
    #[arg(long, default_value_t = 8000)]
    port: u16,
    /// Address to listen on (127.0.0.1: this machine only; 0.0.0.0 lets colleagues on the
    /// same network open the page).
    #[arg(long, default_value = "127.0.0.1")]
    address: std::net::IpAddr,
}

/// Runs the command (until interrupted).
pub fn run(args: &Args) -> Result<()> {
    let key = Key::load(&args.study)?;
    let page = std::fs::read(args.study.join("index.html"))
        .with_context(|| format!("{}: not a study folder", args.study.display()))?;
    let server = Server::http((args.address, args.port))
        .map_err(|e| anyhow::anyhow!("listening on {}:{}: {e}", args.address, args.port))?;
    let port = server.server_addr().to_ip().map_or(args.port, |a| a.port());
    println!(
        "nod study: serving {} at http://{}:{port}/ (answers go to {}); Ctrl-C stops",
        key.study,
        args.address,
        args.study.join("answers").display()
    );
    for request in server.incoming_requests() {
        let outcome = answer(request, &args.study, &key, &page);
        if let Err(e) = outcome {
            eprintln!("nod study: {e}");
        }
    }
    Ok(())
}

fn header(name: &str, value: &str) -> Header {
    Header::from_bytes(name.as_bytes(), value.as_bytes()).expect("a valid header")
}

fn text(status: u16, body: &str) -> Response<std::io::Cursor<Vec<u8>>> {
    Response::from_string(body)
        .with_status_code(status)
        .with_header(header("Content-Type", "text/plain; charset=utf-8"))
}

/// One request: the page, a video, or a rater's answers.
fn answer(mut request: Request, dir: &Path, key: &Key, page: &[u8]) -> std::io::Result<()> {
    let url = request.url().split('?').next().unwrap_or("").to_string();
    match (request.method(), url.as_str()) {
        (Method::Get, "/" | "/index.html") => request.respond(
            Response::from_data(page.to_vec())
                .with_header(header("Content-Type", "text/html; charset=utf-8")),
        ),
        (Method::Get, v) if v.starts_with("/videos/") => {
            let code = v["/videos/".len()..].strip_suffix(".mp4").unwrap_or("");
            // Only a study video: no path into the rest of the folder (the key).
            if key.video(code).is_none() {
                return request.respond(text(404, "no such video"));
            }
            video(request, &dir.join("videos").join(format!("{code}.mp4")))
        }
        (Method::Post, "/answers") => {
            let mut body = String::new();
            let read = request.as_reader().take(MAX_BODY).read_to_string(&mut body);
            let reply = match read {
                Err(e) => text(400, &format!("unreadable answers: {e}")),
                Ok(_) => match save(dir, key, &body) {
                    Ok(path) => {
                        eprintln!("nod study: saved {}", path.display());
                        text(200, "saved")
                    }
                    Err((status, e)) => {
                        eprintln!("nod study: refused answers: {e}");
                        text(status, &e)
                    }
                },
            };
            request.respond(reply)
        }
        _ => request.respond(text(404, "not found")),
    }
}

/// Checks `body` against the key and writes it as the rater's file (never over another).
fn save(dir: &Path, key: &Key, body: &str) -> Result<PathBuf, (u16, String)> {
    let a = Answers::parse(body, key, Path::new("the answers sent")).map_err(|e| match e {
        StudyError::Answers { detail, .. } => (400, detail),
        e => (400, e.to_string()),
    })?;
    let path = dir.join("answers").join(format!("rater-{}.json", a.rater));
    if path.exists() {
        return Err((
            409,
            format!(
                "rater {}'s answers are already saved ({})",
                a.rater,
                path.display()
            ),
        ));
    }
    nod::files::AtomicFile::write_whole(&path, body.as_bytes())
        .map_err(|e| (500, e.to_string()))?;
    Ok(path)
}

/// A video, whole or the byte range asked for (browsers seek with ranges).
fn video(request: Request, path: &Path) -> std::io::Result<()> {
    let mut file = match std::fs::File::open(path) {
        Ok(f) => f,
        Err(_) => return request.respond(text(404, "video missing from the study folder")),
    };
    let len = file.metadata()?.len();
    let range = request
        .headers()
        .iter()
        .find(|h| h.field.equiv("Range"))
        .and_then(|h| parse_range(h.value.as_str(), len));
    let mp4 = header("Content-Type", "video/mp4");
    let ranges = header("Accept-Ranges", "bytes");
    match range {
        Some((start, end)) => {
            file.seek(SeekFrom::Start(start))?;
            let n = end - start + 1;
            let response = Response::new(
                206.into(),
                vec![
                    mp4,
                    ranges,
                    header("Content-Range", &format!("bytes {start}-{end}/{len}")),
                ],
                file.take(n),
                Some(n as usize),
                None,
            );
            request.respond(response)
        }
        None => request.respond(
            Response::from_file(file)
                .with_header(mp4)
                .with_header(ranges),
        ),
    }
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
