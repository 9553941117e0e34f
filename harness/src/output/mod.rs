//! Outputs: CSV ([`csvfmt`]; the standard tables and per-node maxima in [`tables`]),
//! VTK for ParaView ([`vtk`]), ESRI ASCII hazard grids ([`asc`]), PNG pictures
//! ([`png`]), and the completion protocol of an output directory.
//!
//! # Completion
//! A run writes into its directory through [`OutputDir`]: opening it removes any
//! `COMPLETE` marker left by an earlier run, every file is written to a temporary name
//! and renamed into place ([`write_atomic`]), and [`OutputDir::finish`] writes the
//! `COMPLETE` marker last. A directory without `COMPLETE` ([`is_complete`]) is from an
//! interrupted or failed run, whatever files it holds.

pub mod asc;
pub mod csvfmt;
pub mod png;
pub mod tables;
pub mod vtk;

use crate::error::{InputError, Result};
use std::path::{Path, PathBuf};

/// Marker of a run that stopped early (Ctrl-C), with where it stopped.
pub const INCOMPLETE: &str = "INCOMPLETE";

/// Name of the marker file of a finished output directory.
pub const COMPLETE: &str = "COMPLETE";

/// Writes `bytes` to `path` through a temporary file in the same directory and a
/// rename, so a reader never sees a half-written file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .ok_or_else(|| InputError::file(path, "not a file path"))?;
    let tmp = path.with_file_name(format!(".{name}.partial"));
    std::fs::write(&tmp, bytes).map_err(|e| csvfmt::write_err(&tmp, &e))?;
    std::fs::rename(&tmp, path).map_err(|e| csvfmt::write_err(path, &e))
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
        std::fs::create_dir_all(dir).map_err(|e| csvfmt::write_err(dir, &e))?;
        // Both markers of an earlier run in the same directory go first: a stale
        // `INCOMPLETE` next to this run's `COMPLETE` would contradict it.
        for name in [COMPLETE, INCOMPLETE] {
            let marker = dir.join(name);
            if marker.exists() {
                std::fs::remove_file(&marker).map_err(|e| csvfmt::write_err(&marker, &e))?;
            }
        }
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
