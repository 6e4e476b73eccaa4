//! A server loop for the local pages that one slow or hostile client cannot stall: each
//! connection is its own task (others are served meanwhile), their number is capped (the next
//! waits for a free slot), headers must arrive within a time limit, and a connection whose
//! reads or writes make no progress for [`Limits::stalled`] is dropped (an upload that sends
//! one byte, a client that never reads a video).

use axum::Router;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::service::TowerToHyperService;
use std::future::Future;
use std::io;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::Semaphore;
use tokio::time::Sleep;

/// What a client may hold.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// Connections served at once.
    pub connections: usize,
    /// Time for a request's headers to arrive.
    pub headers: Duration,
    /// Time a read or a write may wait without progress.
    pub stalled: Duration,
}

/// Serves `router` on `listener` until the future is dropped.
pub async fn serve(listener: TcpListener, router: Router, limits: Limits) {
    let slots = Arc::new(Semaphore::new(limits.connections));
    loop {
        let Ok(slot) = Arc::clone(&slots).acquire_owned().await else {
            return;
        };
        let stream = match listener.accept().await {
            Ok((s, _)) => s,
            // Out of file descriptors and the like: wait, as axum::serve does.
            Err(_) => {
                tokio::time::sleep(Duration::from_millis(50)).await;
                continue;
            }
        };
        let _ = stream.set_nodelay(true);
        let service = TowerToHyperService::new(router.clone());
        tokio::spawn(async move {
            let io = TokioIo::new(Watched::new(stream, limits.stalled));
            let mut http = hyper::server::conn::http1::Builder::new();
            http.timer(TokioTimer::new())
                .header_read_timeout(limits.headers);
            // An error is the client's (it went, or timed out): nothing to report.
            let _ = http.serve_connection(io, service).with_upgrades().await;
            drop(slot);
        });
    }
}

/// A connection whose reads and writes each fail with `TimedOut` once they have waited
/// `stalled` without progress.
struct Watched {
    io: TcpStream,
    stalled: Duration,
    read: Option<Pin<Box<Sleep>>>,
    write: Option<Pin<Box<Sleep>>>,
}

impl Watched {
    fn new(io: TcpStream, stalled: Duration) -> Self {
        Self {
            io,
            stalled,
            read: None,
            write: None,
        }
    }
}

/// Pending: starts (or goes on with) the wait, and fails once it has lasted `limit`.
fn waited<T>(
    timer: &mut Option<Pin<Box<Sleep>>>,
    limit: Duration,
    cx: &mut Context<'_>,
) -> Poll<io::Result<T>> {
    let t = timer.get_or_insert_with(|| Box::pin(tokio::time::sleep(limit)));
    match t.as_mut().poll(cx) {
        Poll::Ready(()) => Poll::Ready(Err(io::Error::new(
            io::ErrorKind::TimedOut,
            format!("no progress for {limit:?}"),
        ))),
        Poll::Pending => Poll::Pending,
    }
}

/// Progress or an error: the next wait starts afresh.
fn progressed<T>(
    timer: &mut Option<Pin<Box<Sleep>>>,
    r: Poll<io::Result<T>>,
    limit: Duration,
    cx: &mut Context<'_>,
) -> Poll<io::Result<T>> {
    match r {
        Poll::Ready(x) => {
            *timer = None;
            Poll::Ready(x)
        }
        Poll::Pending => waited(timer, limit, cx),
    }
}

impl AsyncRead for Watched {
    fn poll_read(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let this = self.get_mut();
        let r = Pin::new(&mut this.io).poll_read(cx, buf);
        progressed(&mut this.read, r, this.stalled, cx)
    }
}

impl AsyncWrite for Watched {
    fn poll_write(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        let this = self.get_mut();
        let r = Pin::new(&mut this.io).poll_write(cx, buf);
        progressed(&mut this.write, r, this.stalled, cx)
    }

    fn poll_write_vectored(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        let this = self.get_mut();
        let r = Pin::new(&mut this.io).poll_write_vectored(cx, bufs);
        progressed(&mut this.write, r, this.stalled, cx)
    }

    fn is_write_vectored(&self) -> bool {
        self.io.is_write_vectored()
    }

    fn poll_flush(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        let this = self.get_mut();
        let r = Pin::new(&mut this.io).poll_flush(cx);
        progressed(&mut this.write, r, this.stalled, cx)
    }

    fn poll_shutdown(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        let this = self.get_mut();
        let r = Pin::new(&mut this.io).poll_shutdown(cx);
        progressed(&mut this.write, r, this.stalled, cx)
    }
}
