//! Files written whole or not at all: a temporary file beside the target, renamed into place
//! only once everything was written, with the permissions an ordinary file gets under the
//! user's umask (tempfile's own default, 0600, would hide a model or a CSV from the group) —
//! or, replacing a file, that file's own (a robot.toml made 0600 stays 0600).
//!
//! A target that exists and is not a regular file (`/dev/null`, a FIFO, a terminal) is written
//! to directly: renaming a file over it would replace the device node itself (as root, `-o
//! /dev/null` once turned /dev/null into an ordinary file). A symbolic link is followed, so the
//! file it points to is replaced, not the link.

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
    writer: Sink,
    target: PathBuf,
}

/// Where the bytes go until the commit.
enum Sink {
    /// A temporary file beside the target, renamed over it on commit.
    Temporary(BufWriter<tempfile::NamedTempFile>),
    /// The target itself: a device, FIFO or other special file.
    Direct(BufWriter<std::fs::File>),
}

impl AtomicFile {
    /// Starts writing `path` (a temporary file in the same folder until committed).
    pub fn create(path: &Path) -> Result<Self, WriteError> {
        let failed = |error| WriteError {
            path: path.to_path_buf(),
            error,
        };
        let resolved;
        let path = match std::fs::symlink_metadata(path) {
            Ok(m) if m.file_type().is_symlink() => {
                resolved = std::fs::canonicalize(path).map_err(failed)?;
                resolved.as_path()
            }
            _ => path,
        };
        if let Ok(m) = std::fs::metadata(path)
            && !m.is_file()
            && !m.is_dir()
        {
            let file = std::fs::OpenOptions::new()
                .write(true)
                .open(path)
                .map_err(failed)?;
            return Ok(Self {
                writer: Sink::Direct(BufWriter::new(file)),
                target: path.to_path_buf(),
            });
        }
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
        if let Ok(m) = std::fs::metadata(path)
            && m.is_file()
        {
            tmp.as_file()
                .set_permissions(m.permissions())
                .map_err(failed)?;
        }
        Ok(Self {
            writer: Sink::Temporary(BufWriter::with_capacity(1 << 16, tmp)),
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
        let failed = |error| WriteError {
            path: target.clone(),
            error,
        };
        match self.writer {
            Sink::Direct(mut w) => w.flush().map_err(failed),
            Sink::Temporary(w) => {
                let tmp = w.into_inner().map_err(|e| failed(e.into_error()))?;
                tmp.persist(&target).map_err(|e| failed(e.error))?;
                Ok(())
            }
        }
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
        match &mut self.writer {
            Sink::Temporary(w) => w.write(buf),
            Sink::Direct(w) => w.write(buf),
        }
    }
    fn flush(&mut self) -> std::io::Result<()> {
        match &mut self.writer {
            Sink::Temporary(w) => w.flush(),
            Sink::Direct(w) => w.flush(),
        }
    }
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;
    use std::os::unix::fs::{FileTypeExt, PermissionsExt};

    #[test]
    fn a_special_file_is_written_to_not_replaced() {
        let dir = tempfile::tempdir().expect("tmp");
        let fifo = dir.path().join("pipe");
        let made = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .expect("mkfifo");
        assert!(made.success());
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || std::fs::read(&fifo).expect("read the fifo"))
        };
        AtomicFile::write_whole(&fifo, b"through the pipe").expect("write");
        // Checked before joining: had the FIFO been replaced, the reader would wait forever.
        let kind = std::fs::symlink_metadata(&fifo)
            .expect("still there")
            .file_type();
        assert!(
            kind.is_fifo(),
            "the FIFO is still a FIFO (a device like /dev/null likewise)"
        );
        assert_eq!(reader.join().expect("reader"), b"through the pipe");
    }

    #[test]
    fn a_symbolic_link_keeps_pointing_at_the_new_file() {
        let dir = tempfile::tempdir().expect("tmp");
        let real = dir.path().join("real.csv");
        let link = dir.path().join("link.csv");
        std::fs::write(&real, "old").expect("write");
        std::os::unix::fs::symlink(&real, &link).expect("symlink");
        AtomicFile::write_whole(&link, b"new").expect("write");
        assert!(
            std::fs::symlink_metadata(&link)
                .expect("link")
                .file_type()
                .is_symlink()
        );
        assert_eq!(std::fs::read_to_string(&real).expect("real"), "new");
    }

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

    #[test]
    fn a_replaced_file_keeps_its_mode() {
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("robot.toml");
        for mode in [0o600, 0o640, 0o444] {
            std::fs::write(&path, "old").expect("write");
            std::fs::set_permissions(&path, std::fs::Permissions::from_mode(mode)).expect("chmod");
            AtomicFile::write_whole(&path, b"new").expect("replace");
            let now = std::fs::metadata(&path).expect("meta").permissions().mode() & 0o777;
            assert_eq!(now, mode, "{mode:o}");
            assert_eq!(std::fs::read_to_string(&path).expect("read"), "new");
            std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).expect("chmod");
        }
    }
}
