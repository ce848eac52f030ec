//! CSV time series (energies, probes, forces) that survive a crash row by row.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use super::{io_error, OutputError, Result};

/// CSV time series with a header row; flushes after each row so a crashed run keeps its rows.
///
/// Numbers are written with Rust's shortest round-trip formatting, so reading the file
/// back gives the exact `f64`s: plain decimals for magnitudes in [1e-4, 1e15), scientific
/// notation (`1.5e-7`) otherwise, `NaN`, `inf` and `-inf` for non-finite values.
#[derive(Debug)]
pub struct CsvSeries {
    path: PathBuf,
    out: BufWriter<File>,
    columns: usize,
    rows: usize,
    bytes: u64,
}

impl CsvSeries {
    /// Creates (or truncates) `path` and writes the header row.
    ///
    /// Column names containing a comma, quote or line break are quoted as RFC 4180 says.
    ///
    /// # Errors
    /// [`OutputError::NoColumns`] if `columns` is empty, [`OutputError::Io`] if the file
    /// cannot be created or written.
    pub fn create(path: &Path, columns: &[&str]) -> Result<Self> {
        if columns.is_empty() {
            return Err(OutputError::NoColumns {
                path: path.to_path_buf(),
            });
        }
        let file = File::create(path).map_err(io_error(path))?;
        let mut series = Self {
            path: path.to_path_buf(),
            out: BufWriter::new(file),
            columns: columns.len(),
            rows: 0,
            bytes: 0,
        };
        let header: Vec<String> = columns.iter().map(|c| quote(c)).collect();
        series.write_line(&header.join(","))?;
        Ok(series)
    }

    /// Carries on the series in `path` that had `bytes` written (header included,
    /// as [`CsvSeries::bytes_written`] said) with `columns`: what was written after
    /// that is cut off, and rows are appended from there.
    ///
    /// # Errors
    /// [`OutputError::Io`] if the file cannot be opened, is shorter than `bytes`, or
    /// its header is not `columns`; [`OutputError::NoColumns`] if `columns` is empty.
    pub fn resume(path: &Path, columns: &[&str], bytes: u64) -> Result<Self> {
        use std::io::{Read, Seek, SeekFrom};
        if columns.is_empty() {
            return Err(OutputError::NoColumns {
                path: path.to_path_buf(),
            });
        }
        let fail = |why: String| OutputError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::other(why),
        };
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
            .map_err(io_error(path))?;
        let len = file.metadata().map_err(io_error(path))?.len();
        if len < bytes {
            return Err(fail(format!(
                "holds {len} bytes, fewer than the {bytes} written by the checkpoint's time"
            )));
        }
        let header: Vec<String> = columns.iter().map(|c| quote(c)).collect();
        let header = format!("{}\n", header.join(","));
        let mut first = vec![0; header.len().min(bytes as usize)];
        file.read_exact(&mut first).map_err(io_error(path))?;
        if first != header.as_bytes() {
            return Err(fail("its header is not that of this series".to_owned()));
        }
        file.set_len(bytes).map_err(io_error(path))?;
        file.seek(SeekFrom::End(0)).map_err(io_error(path))?;
        Ok(Self {
            path: path.to_path_buf(),
            out: BufWriter::new(file),
            columns: columns.len(),
            rows: 0,
            bytes,
        })
    }

    /// Bytes written to the file, header included (from its start, for a resumed
    /// series).
    pub fn bytes_written(&self) -> u64 {
        self.bytes
    }

    /// Appends one row and flushes it to the operating system.
    ///
    /// # Errors
    /// [`OutputError::ColumnCount`] if `values` does not have one value per column
    /// (nothing is written then), [`OutputError::Io`] if writing fails.
    pub fn row(&mut self, values: &[f64]) -> Result<()> {
        if values.len() != self.columns {
            return Err(OutputError::ColumnCount {
                path: self.path.clone(),
                expected: self.columns,
                got: values.len(),
            });
        }
        let line: Vec<String> = values.iter().map(|v| format_number(*v)).collect();
        self.write_line(&line.join(","))?;
        self.rows += 1;
        Ok(())
    }

    /// Number of data rows written (the header not counted).
    pub fn rows_written(&self) -> usize {
        self.rows
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn write_line(&mut self, line: &str) -> Result<()> {
        let path = &self.path;
        self.out
            .write_all(line.as_bytes())
            .and_then(|()| self.out.write_all(b"\n"))
            .and_then(|()| self.out.flush())
            .map_err(io_error(path))?;
        self.bytes += line.len() as u64 + 1;
        Ok(())
    }
}

fn quote(name: &str) -> String {
    if name.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", name.replace('"', "\"\""))
    } else {
        name.to_string()
    }
}

/// Shortest text that parses back to `v`, in the notation a reader expects for its size.
fn format_number(v: f64) -> String {
    let magnitude = v.abs();
    if v == 0.0 || !v.is_finite() || (1e-4..1e15).contains(&magnitude) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{temp_dir, unwritable_path};
    use super::*;

    #[test]
    fn header_and_rows_round_trip() {
        let dir = temp_dir("csv");
        let path = dir.join("energy.csv");
        let mut csv = CsvSeries::create(&path, &["time", "kinetic", "odd,name"]).unwrap();
        let rows = [
            [0.0, 1.0 / 3.0, -2.5e-12],
            [0.1, 12345.678, 1e300],
            [f64::NAN, f64::INFINITY, 6.02214076e23],
        ];
        for row in &rows {
            csv.row(row).unwrap();
        }
        assert_eq!(csv.rows_written(), 3);

        // Read while `csv` is still open: the rows must already be on disk.
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("time,kinetic,\"odd,name\""));
        for row in &rows {
            let parsed: Vec<f64> = lines
                .next()
                .unwrap()
                .split(',')
                .map(|s| s.parse().unwrap())
                .collect();
            for (a, b) in parsed.iter().zip(row) {
                assert!(a == b || (a.is_nan() && b.is_nan()), "{a} != {b}");
            }
        }
        assert_eq!(lines.next(), None);
    }

    #[test]
    fn wrong_row_length_is_an_error() {
        let dir = temp_dir("csv-len");
        let path = dir.join("probe.csv");
        let mut csv = CsvSeries::create(&path, &["time", "p"]).unwrap();
        let err = csv.row(&[1.0, 2.0, 3.0]).unwrap_err();
        assert!(
            matches!(
                err,
                OutputError::ColumnCount {
                    expected: 2,
                    got: 3,
                    ..
                }
            ),
            "{err}"
        );
        assert!(err.to_string().contains("probe.csv"));
        assert_eq!(csv.rows_written(), 0);
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "time,p\n");
    }

    #[test]
    fn no_columns_is_an_error() {
        let dir = temp_dir("csv-empty");
        let err = CsvSeries::create(&dir.join("x.csv"), &[]).unwrap_err();
        assert!(matches!(err, OutputError::NoColumns { .. }));
    }

    #[test]
    fn unwritable_path_is_named() {
        let dir = temp_dir("csv-unwritable");
        let path = unwritable_path(&dir, "energy.csv");
        let err = CsvSeries::create(&path, &["t"]).unwrap_err();
        assert!(matches!(err, OutputError::Io { .. }));
        assert!(
            err.to_string().contains(&path.display().to_string()),
            "{err}"
        );
    }
}
