//! Where a command's text output goes: a file written atomically ([`nod::files::AtomicFile`]),
//! or standard output. A failure never leaves a half-written file, and on standard output a
//! failure within the first [`STDOUT_HOLD_BYTES`] leaves nothing printed (a header alone is
//! not output); past that, output streams and the error says the run failed.

use anyhow::{Context, Result};
use nod::files::AtomicFile;
use std::io::Write;
use std::path::Path;

/// Standard output held back until the command succeeds, up to this size (then streamed, so
/// memory stays bounded for any input length).
pub const STDOUT_HOLD_BYTES: usize = 8 << 20;

/// A CSV (or any text) destination.
pub enum Output {
    /// A file written atomically.
    File(AtomicFile),
    /// Standard output, held in a buffer until commit or until it grows past the hold size.
    Stdout(Held),
}

/// Standard output held back: dropped without commit, the held part is never printed.
pub struct Held {
    buf: Vec<u8>,
}

impl Write for Held {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.buf.extend_from_slice(b);
        if self.buf.len() >= STDOUT_HOLD_BYTES {
            std::io::stdout().lock().write_all(&self.buf)?;
            self.buf.clear();
        }
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Output {
    /// Opens `path` (or stdout for `None` or `-`).
    pub fn create(path: Option<&Path>) -> Result<Self> {
        match path {
            Some(p) if p.as_os_str() != "-" => Ok(Self::File(AtomicFile::create(p)?)),
            _ => Ok(Self::Stdout(Held { buf: Vec::new() })),
        }
    }

    /// The writer to use.
    pub fn writer(&mut self) -> &mut dyn Write {
        match self {
            Self::File(f) => f,
            Self::Stdout(w) => w,
        }
    }

    /// Finishes: the file moved into place, or the held output printed.
    pub fn commit(self) -> Result<()> {
        match self {
            Self::File(f) => Ok(f.commit()?),
            Self::Stdout(h) => {
                let mut out = std::io::stdout().lock();
                out.write_all(&h.buf)
                    .and_then(|()| out.flush())
                    .context("writing to standard output")
            }
        }
    }
}
