//! Time series read from CSV files (measurements, `probes.csv`) and what the
//! studies that compare them take from them: peaks and values between samples.

use std::path::{Path, PathBuf};

/// `(time, value)` samples.
pub type Points = Vec<(f64, f64)>;

/// A file that could not be read, or is malformed, or a plot that could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {why}")]
pub struct FileError {
    /// The file.
    pub path: PathBuf,
    /// What is wrong.
    pub why: String,
}

/// Reads a CSV of numbers with one header line.
pub fn read_csv(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>), FileError> {
    let bad = |why: String| FileError {
        path: path.to_owned(),
        why,
    };
    let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
    let mut lines = text.lines();
    let header = lines
        .next()
        .ok_or_else(|| bad("empty file".into()))?
        .split(',')
        .map(|s| s.trim().to_owned())
        .collect::<Vec<_>>();
    let mut rows = Vec::new();
    for (n, line) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let row: Result<Vec<f64>, _> = line.split(',').map(|v| v.trim().parse::<f64>()).collect();
        rows.push(row.map_err(|e| bad(format!("line {}: {e}", n + 2)))?);
    }
    Ok((header, rows))
}

/// The largest value of `(T, value)` points with T ≤ `end`, and its T.
pub fn peak(points: &[(f64, f64)], end: f64) -> (f64, f64) {
    points
        .iter()
        .filter(|p| p.0 <= end)
        .fold(
            (f64::MIN, 0.0),
            |best, &(t, v)| if v > best.0 { (v, t) } else { best },
        )
}

/// `series` at time `t` by linear interpolation (held at its ends).
pub fn at(series: &[(f64, f64)], t: f64) -> f64 {
    match series.iter().position(|p| p.0 >= t) {
        None => series.last().map_or(f64::NAN, |p| p.1),
        Some(0) => series[0].1,
        Some(k) => {
            let (a, b) = (series[k - 1], series[k]);
            a.1 + (b.1 - a.1) * (t - a.0) / (b.0 - a.0)
        }
    }
}

/// Column `name` of a CSV read by [`read_csv`] from `path`, against its first column.
///
/// # Errors
/// [`FileError`] naming `path` when there is no such column.
pub fn column(
    path: &Path,
    header: &[String],
    rows: &[Vec<f64>],
    name: &str,
) -> Result<Vec<(f64, f64)>, FileError> {
    let k = header
        .iter()
        .position(|h| h == name)
        .ok_or_else(|| FileError {
            path: path.to_owned(),
            why: format!("no column {name} (has {})", header.join(", ")),
        })?;
    Ok(rows.iter().map(|r| (r[0], r[k])).collect())
}
