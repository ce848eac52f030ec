//! ParaView time series: one `.vtu` per frame plus a `.pvd` collection.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use vtkio::model::{
    Attribute, Attributes, ByteOrder, CellType, Cells, DataSet, UnstructuredGridPiece, Version,
    VertexNumbers, Vtk,
};

use super::{io_error, norm, OutputError, ParticleFrame, Result, PVD_NAME};

/// Sub-folder of the series folder that holds the `.vtu` files.
const FRAMES_DIR: &str = "frames";

/// ParaView time series: writes DIR/frames/frame_00000.vtu, frame_00001.vtu, ... (VTK XML
/// UnstructuredGrid, one VTK_VERTEX cell per particle, point data: "velocity" (3 comps),
/// "speed", and every scalar) and rewrites DIR/particles.pvd (a Collection with one
/// DataSet per frame, timestep=time, file relative path) after every frame, so the series
/// opens in ParaView even if the run stops early.
///
/// Coordinates and fields are stored as `Float64`, base64-encoded (vtkio's binary XML
/// form). `f32` would halve the files, but it cannot hold particle ids above 2^24 exactly
/// and would blur the round-off-level differences that conservation checks read back.
#[derive(Debug)]
pub struct VtkSeries {
    dir: PathBuf,
    /// (time, path relative to `dir`) of every frame written so far.
    entries: Vec<(f64, String)>,
}

impl VtkSeries {
    /// Creates `dir` and `dir/frames` (if missing) for a new series. Frames already there
    /// from an earlier run are overwritten as the new series reaches their numbers.
    ///
    /// # Errors
    /// [`OutputError::Io`] if a folder cannot be created.
    pub fn create(dir: &Path) -> Result<Self> {
        let frames = dir.join(FRAMES_DIR);
        std::fs::create_dir_all(&frames).map_err(io_error(&frames))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            entries: Vec::new(),
        })
    }

    /// Writes the next frame and rewrites the `.pvd`; returns the path of the `.vtu`.
    ///
    /// # Errors
    /// [`OutputError::InvalidFrame`] if the frame fails [`ParticleFrame::check`] (nothing
    /// is written then), [`OutputError::Vtk`] if vtkio cannot write the `.vtu`, and
    /// [`OutputError::Io`] if the `.pvd` cannot be written.
    pub fn write(&mut self, frame: &ParticleFrame) -> Result<PathBuf> {
        let relative = format!("{FRAMES_DIR}/frame_{:05}.vtu", self.entries.len());
        let path = self.dir.join(&relative);
        frame.check().map_err(|defect| OutputError::InvalidFrame {
            path: path.clone(),
            defect,
        })?;
        let vtk = frame_to_vtk(frame);
        // Written beside under a `.vtu` name (vtkio picks the format by extension),
        // then renamed: a full disk or a killed run leaves no truncated frame.
        let part = self
            .dir
            .join(format!("{FRAMES_DIR}/.part_{:05}.vtu", self.entries.len()));
        vtk.export(&part)
            .and_then(|()| std::fs::rename(&part, &path).map_err(Into::into))
            .map_err(|source| {
                let _ = std::fs::remove_file(&part);
                OutputError::Vtk {
                    path: path.clone(),
                    source,
                }
            })?;
        self.entries.push((frame.time, relative));
        self.write_pvd()?;
        Ok(path)
    }

    /// (time, path relative to the series folder) of every frame written so far.
    pub fn entries(&self) -> &[(f64, String)] {
        &self.entries
    }

    /// Carries on a series that had written `entries`: rewrites the `.pvd` for them
    /// and removes the frames numbered after them (written by a run that went on
    /// past its checkpoint), so that the next frame is numbered `entries.len()`.
    ///
    /// # Errors
    /// [`OutputError::Io`] if the `.pvd` cannot be written or a later frame removed.
    pub fn resume(&mut self, entries: Vec<(f64, String)>) -> Result<()> {
        self.entries = entries;
        let frames = self.dir.join(FRAMES_DIR);
        let listing = std::fs::read_dir(&frames).map_err(io_error(&frames))?;
        for entry in listing.flatten() {
            let name = entry.file_name();
            let number = name
                .to_str()
                .and_then(|n| n.strip_prefix("frame_"))
                .and_then(|n| n.strip_suffix(".vtu"))
                .and_then(|n| n.parse::<usize>().ok());
            if number.is_some_and(|k| k >= self.entries.len()) {
                let path = entry.path();
                std::fs::remove_file(&path).map_err(io_error(&path))?;
            }
        }
        self.write_pvd()
    }

    /// Number of frames written so far.
    pub fn frames_written(&self) -> usize {
        self.entries.len()
    }

    /// The frames written so far, relative to the series folder.
    pub fn frame_files(&self) -> impl Iterator<Item = &str> {
        self.entries.iter().map(|(_, f)| f.as_str())
    }

    /// Path of the `.pvd` collection file.
    pub fn pvd_path(&self) -> PathBuf {
        self.dir.join(PVD_NAME)
    }

    fn write_pvd(&self) -> Result<()> {
        let mut xml = String::from(
            "<?xml version=\"1.0\"?>\n\
             <VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n\
             \x20 <Collection>\n",
        );
        for (time, file) in &self.entries {
            // `{}` of f64 is the shortest text that parses back to the same value.
            // Writing into a String cannot fail, hence the discarded Result.
            let _ = writeln!(
                xml,
                "    <DataSet timestep=\"{time}\" group=\"\" part=\"0\" file=\"{file}\"/>"
            );
        }
        xml.push_str("  </Collection>\n</VTKFile>\n");

        // A run killed mid-write still leaves the previous, complete collection.
        super::write_atomically(&self.pvd_path(), xml.as_bytes())
    }
}

fn frame_to_vtk(frame: &ParticleFrame) -> Vtk {
    let n = frame.len();
    let points: Vec<f64> = frame.positions.iter().flatten().copied().collect();
    let velocity: Vec<f64> = frame.velocities.iter().flatten().copied().collect();
    let speed: Vec<f64> = frame.velocities.iter().map(|v| norm(*v)).collect();

    let mut point_data = Vec::with_capacity(2 + frame.scalars.len());
    point_data.push(Attribute::vectors("velocity").with_data(velocity));
    point_data.push(Attribute::scalars("speed", 1).with_data(speed));
    for (name, values) in &frame.scalars {
        point_data.push(Attribute::scalars(name.as_str(), 1).with_data(values.clone()));
    }

    // One VTK_VERTEX per particle: without cells ParaView shows nothing in "Surface" mode
    // and most filters ignore the points.
    let cells = Cells {
        cell_verts: VertexNumbers::XML {
            connectivity: (0..n as u64).collect(),
            offsets: (1..=n as u64).collect(),
        },
        types: vec![CellType::Vertex; n],
    };

    Vtk {
        version: Version::new_xml(1, 0),
        title: String::new(),
        byte_order: ByteOrder::LittleEndian,
        file_path: None,
        data: DataSet::inline(UnstructuredGridPiece {
            points: points.into(),
            cells,
            data: Attributes {
                point: point_data,
                cell: Vec::new(),
            },
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{lattice, temp_dir, unwritable_path};
    use super::*;
    use vtkio::model::Piece;

    fn read_piece(path: &Path) -> UnstructuredGridPiece {
        let vtk = Vtk::import(path).unwrap();
        let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
            panic!("expected an UnstructuredGrid in {}", path.display());
        };
        assert_eq!(pieces.len(), 1);
        let Piece::Inline(piece) = pieces.into_iter().next().unwrap() else {
            panic!("expected an inline piece");
        };
        *piece
    }

    fn point_field(piece: &UnstructuredGridPiece, name: &str) -> Vec<f64> {
        piece
            .data
            .point
            .iter()
            .find_map(|a| match a {
                Attribute::DataArray(array) if array.name == name => {
                    Some(array.data.cast_into::<f64>().unwrap())
                }
                _ => None,
            })
            .unwrap_or_else(|| panic!("no point field {name}"))
    }

    #[test]
    fn vtu_reads_back_with_points_and_fields() {
        let dir = temp_dir("vtu");
        let mut series = VtkSeries::create(&dir).unwrap();
        let frame = lattice(4, 3, 0.1);
        let path = series.write(&frame).unwrap();
        assert_eq!(path, dir.join("frames/frame_00000.vtu"));

        let piece = read_piece(&path);
        assert_eq!(piece.num_points(), 12);
        assert_eq!(piece.cells.types.len(), 12);
        assert!(piece.cells.types.iter().all(|t| *t == CellType::Vertex));

        let points = piece.points.cast_into::<f64>().unwrap();
        assert_eq!(points[3 * 5..3 * 5 + 3], frame.positions[5]);

        let density = point_field(&piece, "density");
        assert_eq!(density, frame.scalar("density").unwrap());
        let velocity = point_field(&piece, "velocity");
        assert_eq!(velocity[3 * 7..3 * 7 + 3], frame.velocities[7]);
        let speed = point_field(&piece, "speed");
        assert_eq!(speed[7], norm(frame.velocities[7]));
    }

    #[test]
    fn pvd_lists_every_frame_in_order() {
        let dir = temp_dir("pvd");
        let mut series = VtkSeries::create(&dir).unwrap();
        let mut frame = lattice(2, 2, 0.1);
        for k in 0..3 {
            frame.time = 0.02 * k as f64;
            series.write(&frame).unwrap();
        }
        assert_eq!(series.frames_written(), 3);
        let pvd = std::fs::read_to_string(dir.join("particles.pvd")).unwrap();
        assert!(pvd.contains("type=\"Collection\""));
        assert!(
            pvd.contains("timestep=\"0\" group=\"\" part=\"0\" file=\"frames/frame_00000.vtu\"")
        );
        assert!(
            pvd.contains("timestep=\"0.02\" group=\"\" part=\"0\" file=\"frames/frame_00001.vtu\"")
        );
        assert!(
            pvd.contains("timestep=\"0.04\" group=\"\" part=\"0\" file=\"frames/frame_00002.vtu\"")
        );
        assert_eq!(pvd.matches("<DataSet").count(), 3);
        assert!(!dir.join(".particles.pvd.part").exists());
        for k in 0..3 {
            assert!(dir.join(format!("frames/frame_{k:05}.vtu")).is_file());
        }
    }

    #[test]
    fn invalid_frame_is_an_error_and_writes_nothing() {
        let dir = temp_dir("vtu-invalid");
        let mut series = VtkSeries::create(&dir).unwrap();
        let mut frame = lattice(2, 2, 0.1);
        frame.scalars[0].1.pop();
        let err = series.write(&frame).unwrap_err();
        assert!(matches!(err, OutputError::InvalidFrame { .. }), "{err}");
        assert!(err.to_string().contains("frame_00000.vtu"), "{err}");
        assert_eq!(series.frames_written(), 0);
        assert!(!dir.join("particles.pvd").exists());
    }

    #[test]
    fn unwritable_folder_names_the_path() {
        let dir = temp_dir("vtu-unwritable");
        let target = unwritable_path(&dir, "series");
        let err = VtkSeries::create(&target).unwrap_err();
        assert!(matches!(err, OutputError::Io { .. }));
        assert!(
            err.to_string().contains(&target.display().to_string()),
            "{err}"
        );
    }
}
