//! CSV files with a fixed header (trajectories, head tracks, telemetry), read with the `csv`
//! crate: the header checked, blank lines skipped, each row handed over with its line number.
//!
//! The `csv` crate (1.4.0) skips blank lines itself but then misnumbers the rows after them
//! (BurntSushi/rust-csv#208, open): the first row after a blank line gets the blank's line
//! number, and the error is carried on. So blank lines are dropped before the parser sees
//! them, by [`Lines`], which keeps the map back to the file's own line numbers.

use std::cell::RefCell;
use std::io::{BufRead, BufReader, Read};
use std::rc::Rc;

/// Where blank lines were dropped: (first line the parser numbers after the drop, how many
/// file lines it is behind from there on).
type Jumps = Rc<RefCell<Vec<(u64, u64)>>>;

/// A reader that passes the lines of `inner` that are not blank (CRLF made LF), recording
/// how the parser's line numbers map to the file's.
struct Lines<R> {
    inner: R,
    line: Vec<u8>,
    at: usize,
    file_lines: u64,
    passed_lines: u64,
    jumps: Jumps,
}

impl<R: BufRead> Read for Lines<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        while self.at == self.line.len() {
            self.line.clear();
            self.at = 0;
            if self.inner.read_until(b'\n', &mut self.line)? == 0 {
                return Ok(0);
            }
            self.file_lines += 1;
            if self.line.iter().all(u8::is_ascii_whitespace) {
                self.line.clear();
                continue;
            }
            if self.line.ends_with(b"\r\n") {
                self.line.truncate(self.line.len() - 2);
                self.line.push(b'\n');
            }
            self.passed_lines += 1;
            let behind = self.file_lines - self.passed_lines;
            let mut jumps = self.jumps.borrow_mut();
            if jumps.last().map_or(0, |j| j.1) != behind {
                jumps.push((self.passed_lines, behind));
            }
        }
        let n = buf.len().min(self.line.len() - self.at);
        buf[..n].copy_from_slice(&self.line[self.at..self.at + n]);
        self.at += n;
        Ok(n)
    }
}

/// The file's line number for the parser's `line`.
fn file_line(jumps: &Jumps, line: u64) -> u64 {
    let jumps = jumps.borrow();
    let i = jumps.partition_point(|j| j.0 <= line);
    line + i.checked_sub(1).map_or(0, |i| jumps[i].1)
}

/// Why a CSV file was refused (the caller adds the file's name).
#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    /// Reading failed.
    #[error("{0}")]
    Io(std::io::Error),
    /// The first line is not the expected header.
    #[error("header is {found:?}, expected {expected}")]
    Header {
        /// What the first line holds.
        found: String,
        /// The header wanted.
        expected: String,
    },
    /// A row is malformed or its values are not acceptable.
    #[error("line {line}: {detail}")]
    Row {
        /// 1-based line number.
        line: u64,
        /// What is wrong.
        detail: String,
    },
    /// No data rows.
    #[error("no rows")]
    Empty,
}

/// Calls `row` with each data row of `input` (exactly `header.len()` fields, trimmed) and its
/// line number, after checking the header; a row the callback refuses stops the reading.
pub fn for_each_row(
    input: impl Read,
    header: &[&str],
    mut row: impl FnMut(u64, &csv::StringRecord) -> Result<(), String>,
) -> Result<(), CsvError> {
    let jumps = Jumps::default();
    let lines = Lines {
        inner: BufReader::new(input),
        line: Vec::new(),
        at: 0,
        file_lines: 0,
        passed_lines: 0,
        jumps: Rc::clone(&jumps),
    };
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(lines);
    let mut record = csv::StringRecord::new();
    let mut header_seen = false;
    let mut rows = 0u64;
    loop {
        match reader.read_record(&mut record) {
            Ok(false) => break,
            Ok(true) => {}
            Err(e) => {
                let line = file_line(&jumps, e.position().map_or(0, csv::Position::line));
                return Err(match e.into_kind() {
                    csv::ErrorKind::Io(error) => CsvError::Io(error),
                    csv::ErrorKind::Utf8 { .. } => CsvError::Row {
                        line,
                        detail: "not UTF-8 text".into(),
                    },
                    other => CsvError::Row {
                        line,
                        detail: format!("{other:?}"),
                    },
                });
            }
        }
        let line = file_line(&jumps, record.position().map_or(0, csv::Position::line));
        if !header_seen {
            if record.iter().ne(header.iter().copied()) {
                return Err(CsvError::Header {
                    found: record.iter().collect::<Vec<_>>().join(","),
                    expected: header.join(","),
                });
            }
            header_seen = true;
            continue;
        }
        if record.len() != header.len() {
            return Err(CsvError::Row {
                line,
                detail: format!("{} fields, expected {}", record.len(), header.len()),
            });
        }
        row(line, &record).map_err(|detail| CsvError::Row { line, detail })?;
        rows += 1;
    }
    if !header_seen {
        return Err(CsvError::Header {
            found: String::new(),
            expected: header.join(","),
        });
    }
    if rows == 0 {
        return Err(CsvError::Empty);
    }
    Ok(())
}

/// Field `i` of `record` as a number (`name` names it in the error).
pub fn number(record: &csv::StringRecord, i: usize, name: &str) -> Result<f64, String> {
    let field = record.get(i).unwrap_or("");
    field
        .parse()
        .map_err(|_| format!("{name} = {field:?} is not a number"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Result<Vec<(u64, Vec<String>)>, CsvError> {
        let mut out = Vec::new();
        for_each_row(text.as_bytes(), &["a", "b"], |line, r| {
            out.push((line, r.iter().map(String::from).collect()));
            Ok(())
        })?;
        Ok(out)
    }

    #[test]
    fn rows_come_with_their_file_line_numbers_whatever_blank_lines_come_before() {
        let rows = read("\na,b\n1, 2\n\n3,4\n  \n\n\n5,6\r\n\r\n7,8").expect("rows");
        let lines: Vec<u64> = rows.iter().map(|r| r.0).collect();
        assert_eq!(lines, [3, 5, 9, 11]);
        assert_eq!(rows[0].1, ["1", "2"]);
        assert_eq!(rows[2].1, ["5", "6"], "CRLF");
        let e = read("a,b\n1,2\n\n\n3\n")
            .expect_err("short row")
            .to_string();
        assert!(e.starts_with("line 5: 1 fields"), "{e}");
    }

    /// The dependency bug the [`Lines`] adapter works around; when this fails, csv numbers
    /// rows after blank lines right and the adapter can go.
    #[test]
    fn the_csv_crate_still_misnumbers_rows_after_blank_lines() {
        let mut r = csv::ReaderBuilder::new()
            .has_headers(false)
            .from_reader(&b"a\n1\n\n4\n"[..]);
        let lines: Vec<u64> = r
            .records()
            .map(|rec| rec.expect("record").position().expect("position").line())
            .collect();
        assert_eq!(
            lines,
            [1, 2, 3],
            "rust-csv#208: the row on line 4 is numbered 3"
        );
    }

    #[test]
    fn each_malformed_input_is_named() {
        let cases = [
            ("", "header is \"\", expected a,b"),
            ("x,y\n1,2\n", "header is \"x,y\""),
            ("a,b\n", "no rows"),
            ("a,b\n1,2,3\n", "line 2: 3 fields, expected 2"),
            ("a,b\n1\n", "line 2: 1 fields"),
        ];
        for (text, needle) in cases {
            let e = read(text).expect_err(needle).to_string();
            assert!(e.contains(needle), "{needle}: {e}");
        }
        let e = for_each_row(&b"a,b\n\xff,1\n"[..], &["a", "b"], |_, _| Ok(()));
        assert!(e.expect_err("utf-8").to_string().contains("not UTF-8"));
    }
}
