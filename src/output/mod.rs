//! Writers for a run's output folder: ParaView series, CSV time series, PNG pictures and
//! JSON summaries.
//!
//! Nothing here knows the solver's types. The solver converts its state into a
//! [`ParticleFrame`] (always `f64`, always three components per vector) at output time,
//! which keeps this module free of the `T`/`D` generics and lets the same writers serve
//! 2-D and 3-D runs in either precision. Output happens every few hundred steps, so the
//! copy costs nothing next to the step itself.
//!
//! Every error carries the path of the file involved, so a message such as "cannot
//! write out/frames/frame_00012.vtu: No space left on device" tells the user what to fix.

#[cfg(feature = "png")]
pub mod chart;
mod csv;
mod folder;
#[cfg(feature = "png")]
mod picture;
#[cfg(feature = "vtk")]
mod vtk;

use std::io::Write;
use std::path::{Path, PathBuf};

pub use self::csv::CsvSeries;

/// The run's summary in its output folder.
pub const SUMMARY_NAME: &str = "summary.json";
/// The time series in a run's output folder.
pub const TIMESERIES_NAME: &str = "timeseries.csv";
/// The ParaView collection of a run's frames in its output folder.
pub const PVD_NAME: &str = "particles.pvd";
pub use self::folder::{FolderError, RunFolder, LOCK_NAME, MANIFEST_NAME};
#[cfg(feature = "png")]
pub use self::picture::{render_panels, render_particles, Overlay, Panel, PictureStyle};
#[cfg(feature = "vtk")]
pub use self::vtk::VtkSeries;

/// One output frame, in f64, independent of the solver's precision and dimension.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ParticleFrame {
    /// Simulated time of the frame \[s\].
    pub time: f64,
    /// Spatial dimension of the run, 2 or 3; in 2-D the z components are 0.
    pub dimension: usize,
    /// Particle positions \[m\].
    pub positions: Vec<[f64; 3]>,
    /// Particle velocities \[m/s\], one per position.
    pub velocities: Vec<[f64; 3]>,
    /// Named per-particle scalar fields (e.g. "density", "pressure", "h", "kind", "id"),
    /// each of len positions.len().
    pub scalars: Vec<(String, Vec<f64>)>,
}

/// Point-data names the VTK writer produces itself, so a scalar may not take them.
pub const RESERVED_FIELD_NAMES: [&str; 2] = ["velocity", "speed"];

impl ParticleFrame {
    /// Number of particles in the frame.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether the frame holds no particles.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// The scalar field called `name`, if the frame has one.
    pub fn scalar(&self, name: &str) -> Option<&[f64]> {
        self.scalars
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, values)| values.as_slice())
    }

    /// Speed |v| of each particle \[m/s\].
    pub fn speeds(&self) -> Vec<f64> {
        self.velocities.iter().map(|v| norm(*v)).collect()
    }

    /// Checks that the frame is self-consistent: dimension 2 or 3, one velocity and one
    /// value of every scalar per particle, and scalar names that are unique and not
    /// [`RESERVED_FIELD_NAMES`].
    ///
    /// # Errors
    /// The first [`FrameDefect`] found.
    pub fn check(&self) -> std::result::Result<(), FrameDefect> {
        if !(self.dimension == 2 || self.dimension == 3) {
            return Err(FrameDefect::Dimension(self.dimension));
        }
        let n = self.len();
        if self.velocities.len() != n {
            return Err(FrameDefect::VelocityCount {
                positions: n,
                velocities: self.velocities.len(),
            });
        }
        for (i, (name, values)) in self.scalars.iter().enumerate() {
            if values.len() != n {
                return Err(FrameDefect::ScalarLength {
                    name: name.clone(),
                    expected: n,
                    got: values.len(),
                });
            }
            if RESERVED_FIELD_NAMES.contains(&name.as_str()) {
                return Err(FrameDefect::ReservedName(name.clone()));
            }
            if self.scalars[..i].iter().any(|(earlier, _)| earlier == name) {
                return Err(FrameDefect::DuplicateName(name.clone()));
            }
        }
        Ok(())
    }
}

pub(crate) fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// What is wrong with a [`ParticleFrame`] (or with data handed in beside it).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrameDefect {
    /// The dimension is neither 2 nor 3.
    #[error("dimension is {0}, expected 2 or 3")]
    Dimension(usize),
    /// Positions and velocities differ in length.
    #[error("{positions} positions but {velocities} velocities")]
    VelocityCount {
        /// Number of positions.
        positions: usize,
        /// Number of velocities.
        velocities: usize,
    },
    /// A scalar field has the wrong length.
    #[error("scalar field \"{name}\" has {got} values for {expected} particles")]
    ScalarLength {
        /// Field name.
        name: String,
        /// Number of particles.
        expected: usize,
        /// Number of values in the field.
        got: usize,
    },
    /// A scalar field uses a name the writer produces itself.
    #[error("scalar field name \"{0}\" is reserved (the writer derives it from the velocities)")]
    ReservedName(String),
    /// Two scalar fields share a name.
    #[error("scalar field \"{0}\" appears twice")]
    DuplicateName(String),
    /// The boundary mask for a picture has the wrong length.
    #[error("boundary mask has {got} entries for {expected} particles")]
    MaskLength {
        /// Number of particles.
        expected: usize,
        /// Number of mask entries.
        got: usize,
    },
}

/// Errors from the output writers; every variant names the file involved and the cause.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// Creating, writing or renaming a file or folder failed.
    #[error("cannot write {}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The operating system's reason.
        source: std::io::Error,
    },
    /// vtkio could not convert or write a `.vtu` file.
    #[cfg(feature = "vtk")]
    #[error("cannot write VTK file {}: {source}", path.display())]
    Vtk {
        /// The `.vtu` file.
        path: PathBuf,
        /// vtkio's reason.
        source: vtkio::Error,
    },
    /// serde could not serialise the value.
    #[error("cannot write JSON file {}: {source}", path.display())]
    Json {
        /// The JSON file.
        path: PathBuf,
        /// serde_json's reason.
        source: serde_json::Error,
    },
    /// plotters could not draw or save the picture.
    #[error("cannot render picture {}: {message}", path.display())]
    Plot {
        /// The PNG file.
        path: PathBuf,
        /// plotters' reason (its error type is generic over the backend, so it is kept as text).
        message: String,
    },
    /// The frame handed to a writer is inconsistent.
    #[error("invalid frame for {}: {defect}", path.display())]
    InvalidFrame {
        /// The file that was to be written.
        path: PathBuf,
        /// What is wrong.
        defect: FrameDefect,
    },
    /// A [`PictureStyle`] cannot be drawn.
    #[error("invalid picture style for {}: {reason}", path.display())]
    InvalidStyle {
        /// The PNG file.
        path: PathBuf,
        /// What is wrong.
        reason: StyleDefect,
    },
    /// A CSV series was created without columns.
    #[error("CSV file {} needs at least one column", path.display())]
    NoColumns {
        /// The CSV file.
        path: PathBuf,
    },
    /// A CSV row has a different number of values than the header has columns.
    #[error("CSV file {} has {expected} columns but the row has {got} values", path.display())]
    ColumnCount {
        /// The CSV file.
        path: PathBuf,
        /// Number of columns in the header.
        expected: usize,
        /// Number of values in the row.
        got: usize,
    },
}

/// What is wrong with a [`PictureStyle`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StyleDefect {
    /// The image is too narrow to hold axes, plot and colour bar.
    #[error("width {got} px is below the minimum of {min} px")]
    TooNarrow {
        /// Requested width.
        got: u32,
        /// Smallest width that leaves room for the plot.
        min: u32,
    },
    /// A range of the bounds is empty, reversed or not finite.
    #[error("{axis} range [{lo}, {hi}] must be finite with lo < hi")]
    BadBounds {
        /// "x" or "y".
        axis: &'static str,
        /// Lower end.
        lo: f64,
        /// Upper end.
        hi: f64,
    },
    /// The aspect ratio of the bounds would make the image taller than the limit.
    #[error("bounds need an image {height} px tall, above the limit of {max} px")]
    TooTall {
        /// Height the aspect ratio asks for.
        height: u64,
        /// Largest height allowed.
        max: u32,
    },
    /// `max_speed` is zero, negative or not finite.
    #[error("max_speed {0} must be finite and positive")]
    BadMaxSpeed(f64),
    /// A grid of panels with no panels or no columns.
    #[error("a grid of panels needs at least one panel and one column")]
    NoPanels,
}

/// Result type of the output writers.
pub type Result<T> = std::result::Result<T, OutputError>;

pub(crate) fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
    move |source| OutputError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Writes `bytes` to `path` through a temporary file beside it and a rename, so that
/// `path` is either its old content or all of the new, never a truncated file (a full
/// disk, a killed run). An error names `path`.
///
/// # Errors
/// [`OutputError::Io`] naming `path`.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = temp_beside(path);
    let written = std::fs::File::create(&tmp)
        .and_then(|mut f| f.write_all(bytes).and_then(|()| f.sync_data()))
        .and_then(|()| std::fs::rename(&tmp, path));
    written.map_err(|source| {
        let _ = std::fs::remove_file(&tmp);
        OutputError::Io {
            path: path.to_path_buf(),
            source,
        }
    })
}

/// `dir/.name.part` for `dir/name`: where [`write_atomically`] writes first.
pub(crate) fn temp_beside(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map_or_else(Default::default, |n| n.to_string_lossy());
    path.with_file_name(format!(".{name}.part"))
}

/// Writes `value` as pretty JSON to `path`, replacing the file if it exists (atomically,
/// see [`write_atomically`]).
///
/// # Errors
/// [`OutputError::Io`] if the file cannot be created or written, [`OutputError::Json`]
/// if `value` cannot be serialised (e.g. a map with non-string keys).
pub fn write_json<S: serde::Serialize>(path: &Path, value: &S) -> Result<()> {
    let mut text = serde_json::to_vec_pretty(value).map_err(|source| OutputError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    text.push(b'\n');
    write_atomically(path, &text)
}

#[cfg(test)]
pub(crate) mod test_support {
    use super::ParticleFrame;
    use std::path::{Path, PathBuf};
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// A fresh, empty folder under the system temp dir, unique per process and call, so
    /// tests running in parallel never share files; removed again when dropped.
    pub struct TempDir(PathBuf);

    impl std::ops::Deref for TempDir {
        type Target = Path;
        fn deref(&self) -> &Path {
            &self.0
        }
    }

    impl Drop for TempDir {
        fn drop(&mut self) {
            // Best effort: a leftover folder in the temp dir is harmless.
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    pub fn temp_dir(name: &str) -> TempDir {
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!(
            "sphlab-output-{}-{}-{}",
            name,
            std::process::id(),
            n
        ));
        // A leftover from an earlier run with the same pid is possible; start clean.
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("temp dir must be writable for tests");
        TempDir(dir)
    }

    /// A path whose parent is a regular file, so creating it fails on every platform,
    /// even when the tests run as root.
    pub fn unwritable_path(dir: &Path, file: &str) -> PathBuf {
        let blocker = dir.join("not-a-folder");
        std::fs::write(&blocker, b"x").expect("temp dir must be writable for tests");
        blocker.join(file)
    }

    /// An `nx` × `ny` lattice of spacing `dx` starting at the origin, in a swirl-like
    /// velocity field, with "density" and "id" scalars.
    pub fn lattice(nx: usize, ny: usize, dx: f64) -> ParticleFrame {
        let mut frame = ParticleFrame {
            time: 0.125,
            dimension: 2,
            ..ParticleFrame::default()
        };
        let (cx, cy) = (0.5 * nx as f64 * dx, 0.5 * ny as f64 * dx);
        let mut density = Vec::new();
        let mut id = Vec::new();
        for j in 0..ny {
            for i in 0..nx {
                let x = (i as f64 + 0.5) * dx;
                let y = (j as f64 + 0.5) * dx;
                frame.positions.push([x, y, 0.0]);
                frame.velocities.push([-(y - cy), x - cx, 0.0]);
                density.push(1000.0 + y);
                id.push((j * nx + i) as f64);
            }
        }
        frame.scalars.push(("density".into(), density));
        frame.scalars.push(("id".into(), id));
        frame
    }
}

#[cfg(test)]
mod tests {
    use super::test_support::{lattice, temp_dir, unwritable_path};
    use super::*;

    #[test]
    fn check_reports_each_defect() {
        let good = lattice(3, 2, 0.1);
        assert_eq!(good.check(), Ok(()));

        let mut bad = good.clone();
        bad.dimension = 4;
        assert_eq!(bad.check(), Err(FrameDefect::Dimension(4)));

        let mut bad = good.clone();
        bad.velocities.pop();
        assert!(matches!(
            bad.check(),
            Err(FrameDefect::VelocityCount { .. })
        ));

        let mut bad = good.clone();
        bad.scalars[0].1.pop();
        assert!(matches!(bad.check(), Err(FrameDefect::ScalarLength { .. })));

        let mut bad = good.clone();
        bad.scalars.push(("speed".into(), vec![0.0; 6]));
        assert_eq!(bad.check(), Err(FrameDefect::ReservedName("speed".into())));

        let mut bad = good;
        bad.scalars.push(("density".into(), vec![0.0; 6]));
        assert_eq!(
            bad.check(),
            Err(FrameDefect::DuplicateName("density".into()))
        );
    }

    #[test]
    fn json_is_pretty_and_round_trips() {
        let dir = temp_dir("json");
        let path = dir.join("summary.json");
        let value = serde_json::json!({ "steps": 120, "dt": 1.5e-5, "case": "dam break" });
        write_json(&path, &value).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(
            text.contains("\n  \""),
            "expected indented output, got {text}"
        );
        let back: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(back, value);
    }

    #[test]
    fn json_error_names_the_path() {
        let dir = temp_dir("json-err");
        let path = unwritable_path(&dir, "summary.json");
        let err = write_json(&path, &1).unwrap_err();
        assert!(matches!(err, OutputError::Io { .. }));
        assert!(err.to_string().contains(&path.display().to_string()));
    }
}
