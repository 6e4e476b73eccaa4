//! Files written whole or not at all: a temporary file beside the target, renamed into place
//! only once everything was written, with the permissions an ordinary file gets under the
//! user's umask (tempfile's own default, 0600, would hide a model or a CSV from the group).

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// What could not be written, naming the file.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {error}")]
pub struct WriteError {
    /// The file (or, for a failure to create the temporary file, its folder).
    pub path: PathBuf,
    /// OS error.
    pub error: std::io::Error,
}

/// A file being written atomically. Dropped without [`AtomicFile::commit`], it leaves nothing.
pub struct AtomicFile {
    writer: BufWriter<tempfile::NamedTempFile>,
    target: PathBuf,
}

impl AtomicFile {
    /// Starts writing `path` (a temporary file in the same folder until committed).
    pub fn create(path: &Path) -> Result<Self, WriteError> {
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        let mut builder = tempfile::Builder::new();
        builder.prefix(".nod-");
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            builder.permissions(std::fs::Permissions::from_mode(0o666));
        }
        let tmp = builder.tempfile_in(dir).map_err(|error| WriteError {
            path: dir.to_path_buf(),
            error,
        })?;
        Ok(Self {
            writer: BufWriter::with_capacity(1 << 16, tmp),
            target: path.to_path_buf(),
        })
    }

    /// Where the file goes.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Flushes and moves the file into place.
    pub fn commit(self) -> Result<(), WriteError> {
        let target = self.target;
        let tmp = self.writer.into_inner().map_err(|e| WriteError {
            path: target.clone(),
            error: e.into_error(),
        })?;
        tmp.persist(&target).map_err(|e| WriteError {
            path: target.clone(),
            error: e.error,
        })?;
        Ok(())
    }

    /// Writes `bytes` to `path` atomically in one call.
    pub fn write_whole(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
        let mut f = Self::create(path)?;
        f.write_all(bytes).map_err(|error| WriteError {
            path: path.to_path_buf(),
            error,
        })?;
        f.commit()
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.writer.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.writer.flush()
    }
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    #[test]
    fn a_committed_file_has_ordinary_permissions_and_a_dropped_one_leaves_nothing() {
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("out.csv");
        AtomicFile::write_whole(&path, b"a,b\n").expect("write");
        assert_eq!(std::fs::read(&path).expect("read"), b"a,b\n");
        // The process umask is unknown here, so compare with a file created the plain way.
        let plain = dir.path().join("plain");
        std::fs::write(&plain, b"").expect("plain");
        let mode = |p: &Path| std::fs::metadata(p).expect("meta").permissions().mode() & 0o777;
        assert_eq!(mode(&path), mode(&plain));
        let mut f = AtomicFile::create(&dir.path().join("never.csv")).expect("create");
        f.write_all(b"half").expect("write");
        drop(f);
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .expect("dir")
            .map(|e| e.expect("entry").file_name())
            .collect();
        assert_eq!(names.len(), 2, "{names:?}");
    }
}
