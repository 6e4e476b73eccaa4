//! Numeric tables out of `nod features`, `predict` and `limits`: CSV (standard output or a
//! file), or, by the file's extension, NumPy's `.npy` (one float64 array, frames × columns in
//! the CSV header's order) or `.npz` (one float64 array per column, named as in the header).
//! Written atomically like every output ([`super::output`]). CSV floats are formatted with
//! `ryu` (the shortest text that reads back as the same value), the slow part of CSV before.

use super::output::Output;
use anyhow::{Context, Result};
use nod::files::AtomicFile;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The columns of a trajectory: time and the three angles.
pub const ANGLE_COLUMNS: [&str; 4] = ["time_s", "pitch_deg", "yaw_deg", "roll_deg"];

/// How a table is written.
enum Sink {
    Csv(Output),
    /// Rows kept for a NumPy file, row-major.
    Numpy {
        path: PathBuf,
        npz: bool,
        values: Vec<f64>,
    },
}

/// A table being written, one row at a time.
pub struct Table {
    names: Vec<String>,
    sink: Sink,
    float: ryu::Buffer,
    line: Vec<u8>,
}

/// A cell of a row.
#[derive(Debug, Clone, Copy)]
pub enum Cell {
    /// A time in seconds, printed in CSV with 4 decimals (the frames are 10 ms apart).
    Time(f64),
    /// A value printed as the shortest text that reads back as the same `f32`.
    F32(f32),
    /// A value printed with 4 decimals in CSV (angles in degrees).
    Fixed4(f32),
    /// A whole number.
    Int(i64),
}

impl Cell {
    fn value(self) -> f64 {
        match self {
            Cell::Time(v) => v,
            Cell::F32(v) | Cell::Fixed4(v) => f64::from(v),
            Cell::Int(v) => v as f64,
        }
    }
}

fn extension(path: Option<&Path>) -> Option<String> {
    path?
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
}

impl Table {
    /// A table with columns `names` into `path` (CSV on standard output for `None` or `-`).
    pub fn create(path: Option<&Path>, names: Vec<String>) -> Result<Self> {
        let sink = match (extension(path).as_deref(), path) {
            (Some(ext @ ("npy" | "npz")), Some(p)) => {
                // Refused now, not after the work: the file must be writable.
                AtomicFile::create(p)?;
                Sink::Numpy {
                    path: p.to_path_buf(),
                    npz: ext == "npz",
                    values: Vec::new(),
                }
            }
            _ => {
                let mut out = Output::create(path)?;
                writeln!(out.writer(), "{}", names.join(","))?;
                Sink::Csv(out)
            }
        };
        Ok(Self {
            names,
            sink,
            float: ryu::Buffer::new(),
            line: Vec::with_capacity(1024),
        })
    }

    /// Appends a row (one cell per column).
    pub fn row(&mut self, cells: &[Cell]) -> Result<()> {
        debug_assert_eq!(cells.len(), self.names.len());
        match &mut self.sink {
            Sink::Numpy { values, .. } => values.extend(cells.iter().map(|c| c.value())),
            Sink::Csv(out) => {
                self.line.clear();
                for (i, c) in cells.iter().enumerate() {
                    if i > 0 {
                        self.line.push(b',');
                    }
                    match *c {
                        Cell::Time(v) => write!(self.line, "{v:.4}")?,
                        Cell::Fixed4(v) => write!(self.line, "{v:.4}")?,
                        Cell::Int(v) => write!(self.line, "{v}")?,
                        Cell::F32(v) if v.is_finite() => {
                            self.line
                                .extend_from_slice(self.float.format_finite(v).as_bytes());
                        }
                        Cell::F32(v) => write!(self.line, "{v}")?,
                    }
                }
                self.line.push(b'\n');
                out.writer().write_all(&self.line)?;
            }
        }
        Ok(())
    }

    /// Finishes the file (or prints the held CSV).
    pub fn commit(self) -> Result<()> {
        match self.sink {
            Sink::Csv(out) => out.commit(),
            Sink::Numpy { path, npz, values } => {
                let cols = self.names.len();
                let rows = values.len() / cols.max(1);
                let table = ndarray::Array2::from_shape_vec((rows, cols), values)
                    .context("a table of whole rows")?;
                let mut bytes = std::io::Cursor::new(Vec::new());
                if npz {
                    let mut z = ndarray_npy::NpzWriter::new(&mut bytes);
                    for (k, name) in self.names.iter().enumerate() {
                        z.add_array(name.as_str(), &table.column(k))
                            .with_context(|| format!("writing {}", path.display()))?;
                    }
                    z.finish()
                        .with_context(|| format!("writing {}", path.display()))?;
                } else {
                    ndarray_npy::WriteNpyExt::write_npy(&table, &mut bytes)
                        .with_context(|| format!("writing {}", path.display()))?;
                }
                AtomicFile::write_whole(&path, bytes.get_ref())?;
                Ok(())
            }
        }
    }
}
