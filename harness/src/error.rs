//! The one error type of every host reader and writer: which file, where in it, and what
//! was expected.
//!
//! A malformed scene, mesh, raster or CSV gives one [`InputError`]; its `Display` reads
//! `FILE:LINE: message` or `FILE: key `K`: message`, so a user can go straight to the
//! fault. Readers never panic on bad input.

use crate::input_file::{cut_message, quote, quote_path, quote_tokens};
use std::fmt;
use std::path::{Path, PathBuf};

/// Where in a file an error is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum InputLocation {
    /// The file as a whole (missing, unreadable, empty).
    File,
    /// A 1-based line number.
    Line(usize),
    /// A 1-based line and column.
    LineCol(usize, usize),
    /// A dotted key of a scene file, e.g. `fluid.viscosity`.
    Key(String),
    /// A dotted key and the 1-based line where it (or its nearest enclosing table) is.
    KeyLine(String, usize),
    /// A record (node, element, row) that has no line of its own, e.g. "node 12".
    Item(String),
}

/// A bad input file: names the file, the line or key, and what was expected.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct InputError {
    /// The file at fault.
    pub file: PathBuf,
    /// Where in it.
    pub location: InputLocation,
    /// What was wrong and what was expected.
    pub message: String,
}

impl InputError {
    /// An error about a whole file.
    pub fn file(file: &Path, message: impl Into<String>) -> Self {
        InputError {
            file: file.to_path_buf(),
            location: InputLocation::File,
            message: message.into(),
        }
    }

    /// An error at a 1-based line.
    pub fn line(file: &Path, line: usize, message: impl Into<String>) -> Self {
        InputError {
            file: file.to_path_buf(),
            location: InputLocation::Line(line),
            message: message.into(),
        }
    }

    /// An error about a key of a scene file.
    pub fn key(file: &Path, key: impl Into<String>, message: impl Into<String>) -> Self {
        InputError {
            file: file.to_path_buf(),
            location: InputLocation::Key(key.into()),
            message: message.into(),
        }
    }

    /// An error about one record (node, element, point) of a file.
    pub fn item(file: &Path, item: impl Into<String>, message: impl Into<String>) -> Self {
        InputError {
            file: file.to_path_buf(),
            location: InputLocation::Item(item.into()),
            message: message.into(),
        }
    }

    /// An I/O failure on `file`.
    pub fn io(file: &Path, err: &std::io::Error) -> Self {
        InputError::file(file, format!("cannot read or write: {err}"))
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let file = quote_path(&self.file);
        // Tokens a message quotes from the file are cut to a readable length.
        let msg = cut_message(&quote_tokens(&self.message));
        match &self.location {
            InputLocation::File => write!(f, "{file}: {msg}"),
            InputLocation::Line(l) => write!(f, "{file}:{l}: {msg}"),
            InputLocation::LineCol(l, c) => write!(f, "{file}:{l}:{c}: {msg}"),
            InputLocation::Key(k) => write!(f, "{file}: key `{}`: {msg}", quote(k)),
            InputLocation::KeyLine(k, l) => write!(f, "{file}:{l}: key `{}`: {msg}", quote(k)),
            InputLocation::Item(i) => write!(f, "{file}: {i}: {msg}"),
        }
    }
}

impl std::error::Error for InputError {}

impl InputError {
    /// The dotted key, if the error is about one.
    pub fn key_name(&self) -> Option<&str> {
        match &self.location {
            InputLocation::Key(k) | InputLocation::KeyLine(k, _) => Some(k),
            _ => None,
        }
    }
}

/// Result of every host reader.
pub type Result<T> = std::result::Result<T, InputError>;

/// Reads a whole text file, mapping I/O failures to an [`InputError`]: a regular file of
/// at most [`crate::input_file::MAX_INPUT_BYTES`] (see [`crate::input_file::read_bounded`]).
pub fn read_text(path: &Path) -> Result<String> {
    crate::input_file::read_bounded(path, crate::input_file::MAX_INPUT_BYTES)
}
