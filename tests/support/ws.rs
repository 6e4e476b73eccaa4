//! A WebSocket client for the local pages' security tests, written out so that a test can send
//! what a browser would not (any `Host`, any `Origin` or none), flood without waiting for the
//! replies, and end a connection with a close frame or a TCP reset. Its reader thread answers
//! pings (as a page does) and keeps every text message.
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// An open WebSocket.
pub struct Ws {
    writer: Arc<Mutex<TcpStream>>,
    texts: Arc<Mutex<Vec<String>>>,
    closed: Arc<AtomicBool>,
}

/// How a connection ends.
#[derive(Debug, Clone, Copy)]
pub enum End {
    /// A close frame, then the socket closed.
    Close,
    /// A TCP reset: no close frame, nothing sent after (SO_LINGER 0).
    Abort,
}

/// Opens `ws://127.0.0.1:PORT{path}` sending `host` and, if given, `origin`. A refusal is
/// `Err` with the status line and the body.
pub fn connect(port: u16, path: &str, host: &str, origin: Option<&str>) -> Result<Ws, String> {
    connect_with(port, path, host, origin, true)
}

/// The same, answering the server's pings or not (a connection lost without a word).
pub fn connect_with(
    port: u16,
    path: &str,
    host: &str,
    origin: Option<&str>,
    answer_pings: bool,
) -> Result<Ws, String> {
    let mut stream = TcpStream::connect(("127.0.0.1", port)).map_err(|e| e.to_string())?;
    stream
        .set_read_timeout(Some(Duration::from_secs(10)))
        .map_err(|e| e.to_string())?;
    let origin = origin.map_or(String::new(), |o| format!("Origin: {o}\r\n"));
    write!(
        stream,
        "GET {path} HTTP/1.1\r\nHost: {host}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
         Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n{origin}\r\n"
    )
    .map_err(|e| e.to_string())?;
    let mut reader = BufReader::new(stream.try_clone().map_err(|e| e.to_string())?);
    let mut status = String::new();
    reader.read_line(&mut status).map_err(|e| e.to_string())?;
    let mut length = 0usize;
    loop {
        let mut line = String::new();
        reader.read_line(&mut line).map_err(|e| e.to_string())?;
        if let Some(v) = line.to_ascii_lowercase().strip_prefix("content-length:") {
            length = v.trim().parse().unwrap_or(0);
        }
        if line == "\r\n" || line.is_empty() {
            break;
        }
    }
    if !status.contains(" 101 ") {
        let mut body = vec![0; length];
        let _ = reader.read_exact(&mut body);
        return Err(format!(
            "{} {}",
            status.trim(),
            String::from_utf8_lossy(&body)
        ));
    }
    stream.set_read_timeout(None).map_err(|e| e.to_string())?;
    let writer = Arc::new(Mutex::new(stream));
    let texts = Arc::new(Mutex::new(Vec::new()));
    let closed = Arc::new(AtomicBool::new(false));
    {
        let (writer, texts, closed) =
            (Arc::clone(&writer), Arc::clone(&texts), Arc::clone(&closed));
        std::thread::spawn(move || {
            let pongs = answer_pings.then_some(&*writer);
            read_frames(reader, pongs, &texts);
            closed.store(true, Ordering::SeqCst);
        });
    }
    Ok(Ws {
        writer,
        texts,
        closed,
    })
}

fn read_frames(
    mut r: BufReader<TcpStream>,
    pongs: Option<&Mutex<TcpStream>>,
    texts: &Mutex<Vec<String>>,
) {
    loop {
        let mut head = [0u8; 2];
        if r.read_exact(&mut head).is_err() {
            return;
        }
        let mut len = u64::from(head[1] & 0x7f);
        if len == 126 {
            let mut b = [0u8; 2];
            if r.read_exact(&mut b).is_err() {
                return;
            }
            len = u64::from(u16::from_be_bytes(b));
        } else if len == 127 {
            let mut b = [0u8; 8];
            if r.read_exact(&mut b).is_err() {
                return;
            }
            len = u64::from_be_bytes(b);
        }
        let mut payload = vec![0u8; len as usize];
        if r.read_exact(&mut payload).is_err() {
            return;
        }
        match head[0] & 0x0f {
            1 => texts
                .lock()
                .expect("texts")
                .push(String::from_utf8_lossy(&payload).into_owned()),
            8 => return,
            9 => {
                if let Some(w) = pongs {
                    let _ = w.lock().expect("writer").write_all(&frame(0xA, &payload));
                }
            }
            _ => {}
        }
    }
}

/// A masked client frame.
fn frame(opcode: u8, payload: &[u8]) -> Vec<u8> {
    let mask = [0x37u8, 0xfa, 0x21, 0x3d];
    let mut f = vec![0x80 | opcode];
    match payload.len() {
        n if n < 126 => f.push(0x80 | n as u8),
        n if n < 65536 => {
            f.push(0x80 | 126);
            f.extend((n as u16).to_be_bytes());
        }
        n => {
            f.push(0x80 | 127);
            f.extend((n as u64).to_be_bytes());
        }
    }
    f.extend(mask);
    f.extend(payload.iter().enumerate().map(|(i, b)| b ^ mask[i % 4]));
    f
}

impl Ws {
    /// Sends a text message; false once the connection is gone.
    pub fn send(&self, text: &str) -> bool {
        self.writer
            .lock()
            .expect("writer")
            .write_all(&frame(1, text.as_bytes()))
            .is_ok()
    }

    /// The text messages received so far.
    pub fn received(&self) -> Vec<String> {
        self.texts.lock().expect("texts").clone()
    }

    /// Whether the server has closed the connection.
    pub fn closed(&self) -> bool {
        self.closed.load(Ordering::SeqCst)
    }

    /// Ends the connection.
    pub fn end(self, how: End) {
        let w = self.writer.lock().expect("writer");
        match how {
            End::Close => {
                let _ = (&*w).write_all(&frame(8, &1000u16.to_be_bytes()));
                let _ = w.shutdown(std::net::Shutdown::Both);
            }
            End::Abort => {
                let _ = socket2::SockRef::from(&*w).set_linger(Some(Duration::ZERO));
                let _ = w.shutdown(std::net::Shutdown::Read);
            }
        }
    }
}
