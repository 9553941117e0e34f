//! Outputs: CSV ([`csvfmt`]; the standard tables and per-node maxima in [`tables`], the
//! impact pressures, depth × speed, duration and boulder extremes in [`hazard`], the
//! boulder impacts on structures and the fluid's force on them in [`structures`]), VTK for
//! ParaView ([`vtk`]), ESRI ASCII hazard grids ([`asc`]) and the same grids as GeoTIFF
//! ([`geotiff`]: [`geotiff::write_grid`] writes both), PNG pictures (maps in [`map`],
//! charts in [`chart`], both drawn into a [`picture::Picture`]), and the
//! completion protocol of an output directory.
//!
//! # Completion
//! A run writes into its directory through [`OutputDir`]: opening it removes any
//! `COMPLETE` and `INCOMPLETE` markers left by an earlier run ([`clear_markers`], which a
//! command also calls before it reads its inputs), every file is written to a new
//! temporary file of its own and renamed into place ([`write_atomic`]), and
//! [`OutputDir::finish`] writes the `COMPLETE` marker last. A directory without
//! `COMPLETE` ([`is_complete`]) is from an interrupted or failed run, whatever files it
//! holds.
//!
//! # Where files are written
//! A temporary file is created by [`tempfile`] in the directory of its destination, with
//! a random name and exclusive creation (`O_EXCL`): a file or symlink planted under any
//! name cannot redirect the write. The rename replaces the destination's directory entry,
//! so a symlink at the destination is replaced, never followed. A write that fails (a
//! full disk) removes its temporary file and leaves the destination as it was.

pub mod asc;
pub mod chart;
pub mod csvfmt;
pub mod geotiff;
pub mod hazard;
pub mod map;
pub mod picture;
pub mod structures;
pub mod tables;
pub mod vtk;

use crate::error::{InputError, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Marker of a run that stopped early (a signal), with where it stopped.
pub const INCOMPLETE: &str = "INCOMPLETE";

/// Name of the marker file of a finished output directory.
pub const COMPLETE: &str = "COMPLETE";

/// A file written to its temporary name, not yet renamed into place: [`Staged::commit`]
/// renames it; dropping it removes the temporary file and leaves the destination as it
/// was.
#[derive(Debug)]
pub struct Staged {
    tmp: tempfile::NamedTempFile,
    dest: PathBuf,
}

impl Staged {
    /// Writes `bytes` to a new temporary file next to `path` (see the module doc).
    pub fn new(path: &Path, bytes: &[u8]) -> Result<Staged> {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .ok_or_else(|| InputError::file(path, "not a file path"))?;
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        let prefix = format!(".{name}.");
        let mut b = tempfile::Builder::new();
        b.prefix(&prefix).suffix(".partial");
        // The final file gets the usual permissions (subject to the umask), not the
        // owner-only ones of a temporary file.
        #[cfg(unix)]
        b.permissions(std::os::unix::fs::PermissionsExt::from_mode(0o666));
        let mut tmp = b
            .tempfile_in(dir)
            .map_err(|e| csvfmt::write_err(path, &e))?;
        tmp.write_all(bytes)
            .and_then(|()| tmp.flush())
            .map_err(|e| csvfmt::write_err(path, &e))?;
        Ok(Staged {
            tmp,
            dest: path.to_path_buf(),
        })
    }

    /// Forces the bytes onto the disk, so that a failure to store them (a full disk on a
    /// file system that allocates late) shows here, before the rename.
    pub fn sync(&self) -> Result<()> {
        self.tmp
            .as_file()
            .sync_all()
            .map_err(|e| csvfmt::write_err(&self.dest, &e))
    }

    /// Where the file goes.
    pub fn dest(&self) -> &Path {
        &self.dest
    }

    /// Renames the file into place.
    pub fn commit(self) -> Result<PathBuf> {
        let Staged { tmp, dest } = self;
        tmp.persist(&dest)
            .map_err(|e| csvfmt::write_err(&dest, &e.error))?;
        Ok(dest)
    }
}

/// Writes `bytes` to `path` through a new temporary file in the same directory and a
/// rename ([`Staged`]), so a reader never sees a half-written file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    Staged::new(path, bytes)?.commit().map(|_| ())
}

/// Removes the `COMPLETE` and `INCOMPLETE` markers of `dir`, if any (a missing directory
/// has none). Commands call it before any other work, so that no error of theirs leaves
/// an earlier run's marker next to what they write or fail to write.
pub fn clear_markers(dir: &Path) -> Result<()> {
    for name in [COMPLETE, INCOMPLETE] {
        let marker = dir.join(name);
        match std::fs::remove_file(&marker) {
            Ok(()) => {}
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::NotFound | std::io::ErrorKind::NotADirectory
                ) => {}
            Err(e) => return Err(csvfmt::write_err(&marker, &e)),
        }
    }
    Ok(())
}

/// Whether `dir` holds the `COMPLETE` marker of a finished run.
pub fn is_complete(dir: &Path) -> bool {
    dir.join(COMPLETE).is_file()
}

/// An output directory being written.
#[derive(Debug)]
pub struct OutputDir {
    dir: PathBuf,
}

impl OutputDir {
    /// Creates `dir` (and parents) and removes the stale `COMPLETE` and `INCOMPLETE` markers.
    pub fn create(dir: &Path) -> Result<Self> {
        // Both markers of an earlier run in the same directory go first: a stale
        // `INCOMPLETE` next to this run's `COMPLETE` would contradict it.
        clear_markers(dir)?;
        std::fs::create_dir_all(dir).map_err(|e| csvfmt::write_err(dir, &e))?;
        Ok(OutputDir {
            dir: dir.to_path_buf(),
        })
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// Path of a file in the directory.
    pub fn file(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// Writes a file of the directory atomically.
    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<()> {
        write_atomic(&self.file(name), bytes)
    }

    /// Marks the directory complete; `note` (e.g. the scene and the digest) goes into
    /// the marker. Consumes the handle: nothing may be written after it.
    pub fn finish(self, note: &str) -> Result<PathBuf> {
        write_atomic(&self.dir.join(COMPLETE), note.as_bytes())?;
        Ok(self.dir)
    }
}
