//! Writing study reports: `NAME.json` and `NAME.md` in an output folder.

use serde::Serialize;
use std::path::{Path, PathBuf};

/// Why a report could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A file could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The report could not be serialised.
    #[error("cannot serialise the report for {path}: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: serde_json::Error,
    },
}

/// Writes `dir/name.json` (the report) and `dir/name.md` (the given Markdown).
///
/// # Errors
/// [`ReportError`] naming the file that could not be written.
pub fn write_report<R: Serialize>(
    dir: &Path,
    name: &str,
    report: &R,
    markdown: &str,
) -> Result<(PathBuf, PathBuf), ReportError> {
    std::fs::create_dir_all(dir).map_err(|source| ReportError::Io {
        path: dir.to_owned(),
        source,
    })?;
    let json = dir.join(format!("{name}.json"));
    let text = serde_json::to_string_pretty(report).map_err(|source| ReportError::Json {
        path: json.clone(),
        source,
    })?;
    std::fs::write(&json, text + "\n").map_err(|source| ReportError::Io {
        path: json.clone(),
        source,
    })?;
    let md = dir.join(format!("{name}.md"));
    std::fs::write(&md, markdown).map_err(|source| ReportError::Io {
        path: md.clone(),
        source,
    })?;
    Ok((json, md))
}
