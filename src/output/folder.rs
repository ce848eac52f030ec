//! The output folder of one run: a lock while the run writes into it, and a manifest
//! of the files it wrote, so that a later run neither mixes its files with these nor
//! removes anything else.
//!
//! - `.sphlab.lock` holds the process id of the run writing into the folder. A second
//!   run into the same folder is refused at once; a lock whose process no longer runs
//!   (a run that was killed) is taken over.
//! - `manifest.txt` lists, one per line relative to the folder, the files the run
//!   wrote: the fixed ones (summary, time series, `.pvd`) from the start, every frame,
//!   picture and profile once the run ends (completed, diverged or interrupted).
//! - A folder that holds an earlier run's output (a manifest, or without one a
//!   `summary.json`, `timeseries.csv` or `particles.pvd`) is refused unless the run is
//!   forced; forcing removes exactly the files the earlier manifest lists (and the
//!   sub-folders that this leaves empty), nothing a user put there.

use std::fs::OpenOptions;
use std::io::Write as _;
use std::path::{Component, Path, PathBuf};

use super::{io_error, OutputError};

/// The lock file's name.
pub const LOCK_NAME: &str = ".sphlab.lock";
/// The manifest's name.
pub const MANIFEST_NAME: &str = "manifest.txt";
/// Files whose presence marks a folder as holding a run's output, manifest or not.
const RUN_MARKERS: [&str; 3] = [super::SUMMARY_NAME, super::TIMESERIES_NAME, super::PVD_NAME];

/// Why a run may not write into a folder.
#[derive(Debug, thiserror::Error)]
pub enum FolderError {
    /// Another run is writing into it.
    #[error(
        "output folder `{}` is in use by another sphlab run (process {pid}); wait for it \
         or choose another --out (if no such run is going on, delete `{}`)",
        dir.display(), dir.join(LOCK_NAME).display()
    )]
    Locked {
        /// The folder.
        dir: PathBuf,
        /// The process that holds the lock.
        pid: String,
    },
    /// It holds an earlier run's output.
    #[error(
        "output folder `{}` holds the output of an earlier run ({found}); pass --force \
         to replace it (removes only the files its {MANIFEST_NAME} lists), or choose \
         another --out",
        dir.display()
    )]
    Occupied {
        /// The folder.
        dir: PathBuf,
        /// What was found, e.g. "`summary.json`".
        found: String,
    },
    /// It holds an earlier run's output without a manifest, so forcing cannot tell
    /// its files from the user's.
    #[error(
        "output folder `{}` holds `{found}` but no {MANIFEST_NAME}, so --force cannot \
         tell that run's files from others; remove them yourself or choose another --out",
        dir.display()
    )]
    NoManifest {
        /// The folder.
        dir: PathBuf,
        /// The marker file found.
        found: String,
    },
    /// Something that is not a file stands where the run writes one.
    #[error(
        "`{}` is a folder (or not a file), where sphlab writes a file; move it away or \
         choose another --out",
        path.display()
    )]
    NotAFile {
        /// The path.
        path: PathBuf,
    },
    /// A run is to be resumed in a folder that holds no run's manifest.
    #[error(
        "`{}` has no {MANIFEST_NAME}, so it is not the output folder of an sphlab run \
         that can be resumed",
        dir.display()
    )]
    NotARun {
        /// The folder.
        dir: PathBuf,
    },
    /// The folder cannot be made, locked or cleaned.
    #[error(transparent)]
    Io(#[from] OutputError),
}

/// A run's hold on its output folder: the lock (released on drop) and the
/// manifest.
#[derive(Debug)]
pub struct RunFolder {
    dir: PathBuf,
    files: Vec<String>,
    fixed: Vec<String>,
}

impl RunFolder {
    /// Creates `dir` if missing, locks it and checks that it holds no earlier run's
    /// output; with `force`, removes the files an earlier run's manifest lists.
    /// `fixed` are the files this run writes whatever happens (relative to `dir`);
    /// the manifest lists them from the start.
    ///
    /// # Errors
    /// [`FolderError`]: locked by a running process, occupied (without `force`), an
    /// earlier run without a manifest, or an I/O error naming the path.
    pub fn open(dir: &Path, force: bool, fixed: &[&str]) -> Result<Self, FolderError> {
        std::fs::create_dir_all(dir).map_err(io_error(dir))?;
        lock(dir)?;
        let fixed: Vec<String> = fixed.iter().map(|f| (*f).to_owned()).collect();
        let folder = Self {
            dir: dir.to_owned(),
            files: Vec::new(),
            fixed: fixed.clone(),
        };
        // From here on, dropping `folder` releases the lock.
        folder.clear_earlier(force)?;
        for f in &fixed {
            let path = dir.join(f);
            if path.exists() && !path.is_file() {
                return Err(FolderError::NotAFile { path });
            }
        }
        let mut folder = folder;
        folder.files = fixed;
        folder.write_manifest()?;
        Ok(folder)
    }

    /// Locks `dir` for a run resumed in it: the folder holds the run's manifest,
    /// whose files stay listed; `fixed` are added to them.
    ///
    /// # Errors
    /// [`FolderError`]: locked by a running process, no manifest, or an I/O error
    /// naming the path.
    pub fn reopen(dir: &Path, fixed: &[&str]) -> Result<Self, FolderError> {
        let manifest = dir.join(MANIFEST_NAME);
        if !manifest.is_file() {
            return Err(FolderError::NotARun {
                dir: dir.to_owned(),
            });
        }
        lock(dir)?;
        let mut folder = Self {
            dir: dir.to_owned(),
            files: Vec::new(),
            fixed: fixed.iter().map(|f| (*f).to_owned()).collect(),
        };
        folder.files = listed(&manifest)?;
        for f in fixed {
            if !folder.files.iter().any(|g| g == f) {
                folder.files.push((*f).to_owned());
            }
        }
        folder.write_manifest()?;
        Ok(folder)
    }

    /// `path` (inside the folder, or relative to it) as the manifest writes it.
    pub fn relative(&self, path: &Path) -> String {
        let relative = path.strip_prefix(&self.dir).unwrap_or(path);
        relative.to_string_lossy().replace('\\', "/")
    }

    /// Removes the files the manifest lists other than the fixed ones and `kept`
    /// (relative to the folder), and lists only those: for a resumed run, what the
    /// stopped run wrote after its checkpoint.
    ///
    /// # Errors
    /// [`OutputError::Io`] naming a file that cannot be removed, or the manifest.
    pub fn keep_only(&mut self, kept: &[String]) -> Result<(), OutputError> {
        let keep = |f: &String| self.fixed.contains(f) || kept.contains(f);
        for f in self.files.iter().filter(|f| !keep(f)) {
            let path = self.dir.join(f);
            match std::fs::remove_file(&path) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(io_error(&path)(e)),
            }
        }
        let files = std::mem::take(&mut self.files);
        self.files = files.into_iter().filter(|f| keep(f)).collect();
        self.write_manifest()
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Adds files the run wrote (paths inside the folder, absolute or relative to it)
    /// and rewrites the manifest.
    ///
    /// # Errors
    /// [`OutputError::Io`] naming the manifest.
    pub fn record<P: AsRef<Path>>(
        &mut self,
        files: impl IntoIterator<Item = P>,
    ) -> Result<(), OutputError> {
        for file in files {
            let name = self.relative(file.as_ref());
            if !self.files.contains(&name) {
                self.files.push(name);
            }
        }
        self.write_manifest()
    }

    fn write_manifest(&self) -> Result<(), OutputError> {
        let mut text = format!(
            "# The files an sphlab run wrote into this folder, relative to it; \
             `--force` removes exactly these.\n{MANIFEST_NAME}\n"
        );
        for f in &self.files {
            text.push_str(f);
            text.push('\n');
        }
        super::write_atomically(&self.dir.join(MANIFEST_NAME), text.as_bytes())
    }

    /// Refuses or (forced) removes an earlier run's output.
    fn clear_earlier(&self, force: bool) -> Result<(), FolderError> {
        let manifest = self.dir.join(MANIFEST_NAME);
        let marker = RUN_MARKERS.iter().find(|m| self.dir.join(m).is_file());
        if !manifest.exists() {
            return match marker {
                None => Ok(()),
                Some(m) if force => Err(FolderError::NoManifest {
                    dir: self.dir.clone(),
                    found: (*m).to_owned(),
                }),
                Some(m) => Err(FolderError::Occupied {
                    dir: self.dir.clone(),
                    found: format!("`{m}`"),
                }),
            };
        }
        if !force {
            return Err(FolderError::Occupied {
                dir: self.dir.clone(),
                found: format!("its `{MANIFEST_NAME}`"),
            });
        }
        let mut folders = Vec::new();
        for line in listed(&manifest)? {
            let relative = Path::new(&line);
            let path = self.dir.join(relative);
            match std::fs::remove_file(&path) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(io_error(&path)(e).into()),
            }
            let mut parent = relative.parent();
            while let Some(p) = parent.filter(|p| !p.as_os_str().is_empty()) {
                folders.push(self.dir.join(p));
                parent = p.parent();
            }
        }
        // Deepest first; a folder that still holds something (the user's) stays.
        folders.sort_by_key(|f| std::cmp::Reverse(f.components().count()));
        folders.dedup();
        for f in folders {
            let _ = std::fs::remove_dir(f);
        }
        Ok(())
    }
}

/// The files a manifest lists: only plain paths inside the folder (a manifest
/// cannot name anything outside it), the manifest itself left out.
fn listed(manifest: &Path) -> Result<Vec<String>, OutputError> {
    let text = std::fs::read_to_string(manifest).map_err(io_error(manifest))?;
    Ok(text
        .lines()
        .filter(|l| !l.is_empty() && !l.starts_with('#') && *l != MANIFEST_NAME)
        .filter(|l| {
            Path::new(l)
                .components()
                .all(|c| matches!(c, Component::Normal(_)))
        })
        .map(str::to_owned)
        .collect())
}

impl Drop for RunFolder {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(self.dir.join(LOCK_NAME));
    }
}

/// Takes the folder's lock, or says who holds it.
fn lock(dir: &Path) -> Result<(), FolderError> {
    let path = dir.join(LOCK_NAME);
    for _ in 0..2 {
        match OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(mut file) => {
                writeln!(file, "{}", std::process::id()).map_err(io_error(&path))?;
                return Ok(());
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                let pid = std::fs::read_to_string(&path).unwrap_or_default();
                let pid = pid.trim().to_owned();
                if is_running(&pid) {
                    return Err(FolderError::Locked {
                        dir: dir.to_owned(),
                        pid,
                    });
                }
                // A killed run's lock: take it over.
                std::fs::remove_file(&path).map_err(io_error(&path))?;
            }
            Err(e) => return Err(io_error(&path)(e).into()),
        }
    }
    Err(FolderError::Locked {
        dir: dir.to_owned(),
        pid: "unknown".into(),
    })
}

/// Whether the process `pid` (as the lock file holds it) still runs. Where the
/// system has no `/proc` it cannot be told, and a lock counts as held.
fn is_running(pid: &str) -> bool {
    let Ok(pid) = pid.parse::<u32>() else {
        // Not written by sphlab (or cut short): do not guess.
        return !Path::new("/proc").exists();
    };
    if pid == std::process::id() {
        return true;
    }
    !Path::new("/proc").exists() || Path::new("/proc").join(pid.to_string()).exists()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::test_support::temp_dir;

    #[test]
    fn a_second_run_is_refused_while_the_first_holds_the_lock() {
        let dir = temp_dir("folder_lock");
        let first = RunFolder::open(&dir, false, &["summary.json"]).unwrap();
        let second = RunFolder::open(&dir, true, &["summary.json"]);
        assert!(
            matches!(second, Err(FolderError::Locked { .. })),
            "{second:?}"
        );
        drop(first);
        assert!(!dir.join(LOCK_NAME).exists());
    }

    #[test]
    fn a_dead_process_lock_is_taken_over() {
        let dir = temp_dir("folder_stale");
        // Process ids are below 2^22 on Linux.
        std::fs::write(dir.join(LOCK_NAME), "4294967295\n").unwrap();
        if Path::new("/proc").exists() {
            RunFolder::open(&dir, false, &[]).unwrap();
        }
    }

    #[test]
    fn force_removes_exactly_the_listed_files() {
        let dir = temp_dir("folder_force");
        {
            let mut run = RunFolder::open(&dir, false, &["summary.json"]).unwrap();
            std::fs::create_dir_all(dir.join("frames")).unwrap();
            for f in [
                "summary.json",
                "frames/frame_00000.vtu",
                "frames/frame_00001.vtu",
            ] {
                std::fs::write(dir.join(f), "x").unwrap();
            }
            run.record([
                dir.join("frames/frame_00000.vtu"),
                dir.join("frames/frame_00001.vtu"),
            ])
            .unwrap();
        }
        std::fs::write(dir.join("notes.txt"), "mine").unwrap();
        std::fs::write(dir.join("frames/mine.vtu"), "mine").unwrap();
        let refused = RunFolder::open(&dir, false, &[]);
        assert!(
            matches!(refused, Err(FolderError::Occupied { .. })),
            "{refused:?}"
        );
        let run = RunFolder::open(&dir, true, &[]).unwrap();
        drop(run);
        assert!(!dir.join("summary.json").exists());
        assert!(!dir.join("frames/frame_00001.vtu").exists());
        assert!(dir.join("notes.txt").exists() && dir.join("frames/mine.vtu").exists());
    }

    #[test]
    fn a_folder_where_a_file_goes_is_found_before_the_run() {
        let dir = temp_dir("folder_notafile");
        std::fs::create_dir_all(dir.join("summary.json")).unwrap();
        let opened = RunFolder::open(&dir, false, &["summary.json"]);
        assert!(
            matches!(opened, Err(FolderError::NotAFile { .. })),
            "{opened:?}"
        );
    }

    #[test]
    fn output_without_a_manifest_is_never_removed() {
        let dir = temp_dir("folder_nomanifest");
        std::fs::write(dir.join("timeseries.csv"), "t\n").unwrap();
        let plain = RunFolder::open(&dir, false, &[]);
        assert!(
            matches!(plain, Err(FolderError::Occupied { .. })),
            "{plain:?}"
        );
        let forced = RunFolder::open(&dir, true, &[]);
        assert!(
            matches!(forced, Err(FolderError::NoManifest { .. })),
            "{forced:?}"
        );
        assert!(dir.join("timeseries.csv").exists());
        assert!(!dir.join(LOCK_NAME).exists());
    }
}
