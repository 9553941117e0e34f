//! CSV writing whose floats parse back to the same bits.
//!
//! Floats are written with Rust's shortest round-trip representation (`{:?}`, the same
//! digits ryu gives; an exponent for very large or small magnitudes), so
//! `s.parse::<f64>()` returns the identical value. `-0.0` is written as `0.0` (the
//! determinism contract canonicalises it). f32 values are formatted as f32, so they
//! take no more digits than they hold. NaN is `NaN`, infinities `inf`/`-inf`.

use crate::error::{InputError, Result};
use std::path::Path;

/// Shortest round-trip text of an f64, with `-0.0` canonicalised to `0.0`.
pub fn fmt_f64(v: f64) -> String {
    let v = if v == 0.0 { 0.0 } else { v };
    format!("{v:?}")
}

/// Shortest round-trip text of an f32 (parses back to the same f32 bits).
pub fn fmt_f32(v: f32) -> String {
    let v = if v == 0.0 { 0.0 } else { v };
    format!("{v:?}")
}

/// One CSV cell.
#[derive(Clone, Debug, PartialEq)]
pub enum Cell {
    /// A double.
    F64(f64),
    /// A single (formatted as f32).
    F32(f32),
    /// A signed integer.
    Int(i64),
    /// Text (quoted when it holds a comma, quote or newline).
    Text(String),
}

impl Cell {
    /// Appends the cell's text ([`fmt_f64`], [`fmt_f32`]) to `out`.
    fn render_into(&self, out: &mut String) {
        use std::fmt::Write;
        // Writing to a String cannot fail.
        let _ = match self {
            Cell::F64(v) => write!(out, "{:?}", if *v == 0.0 { 0.0 } else { *v }),
            Cell::F32(v) => write!(out, "{:?}", if *v == 0.0 { 0.0 } else { *v }),
            Cell::Int(v) => write!(out, "{v}"),
            Cell::Text(s) => {
                out.push_str(s);
                Ok(())
            }
        };
    }
}

impl From<f64> for Cell {
    fn from(v: f64) -> Self {
        Cell::F64(v)
    }
}
impl From<f32> for Cell {
    fn from(v: f32) -> Self {
        Cell::F32(v)
    }
}
impl From<i64> for Cell {
    fn from(v: i64) -> Self {
        Cell::Int(v)
    }
}
impl From<usize> for Cell {
    fn from(v: usize) -> Self {
        Cell::Int(v as i64)
    }
}
impl From<&str> for Cell {
    fn from(v: &str) -> Self {
        Cell::Text(v.to_string())
    }
}
impl From<String> for Cell {
    fn from(v: String) -> Self {
        Cell::Text(v)
    }
}

/// A CSV table built in memory: a header and rows of the same width.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CsvTable {
    /// Column names.
    pub header: Vec<String>,
    /// Rows, each as wide as the header.
    pub rows: Vec<Vec<Cell>>,
}

impl CsvTable {
    /// An empty table with these columns.
    pub fn new(header: &[&str]) -> Self {
        CsvTable {
            header: header.iter().map(|s| s.to_string()).collect(),
            rows: Vec::new(),
        }
    }

    /// Appends a row. Panics in debug builds if its width differs from the header (a
    /// programming error, not an input error).
    pub fn push(&mut self, row: Vec<Cell>) {
        debug_assert_eq!(row.len(), self.header.len(), "CSV row width");
        self.rows.push(row);
    }

    /// The CSV text (`\n` line ends).
    pub fn to_csv(&self) -> String {
        let mut w = csv::WriterBuilder::new()
            .terminator(csv::Terminator::Any(b'\n'))
            .from_writer(Vec::new());
        // Writing to a Vec cannot fail.
        let _ = w.write_record(&self.header);
        // One cell buffer for the whole table.
        let mut cell = String::new();
        for r in &self.rows {
            for c in r {
                cell.clear();
                c.render_into(&mut cell);
                let _ = w.write_field(cell.as_bytes());
            }
            let _ = w.write_record(None::<&[u8]>);
        }
        let bytes = w.into_inner().unwrap_or_default();
        String::from_utf8(bytes).unwrap_or_default()
    }

    /// Writes the table to `path` atomically (see [`super::write_atomic`]).
    pub fn write(&self, path: &Path) -> Result<()> {
        super::write_atomic(path, self.to_csv().as_bytes())
    }
}

/// Error helper for writers.
pub(crate) fn write_err(path: &Path, e: &std::io::Error) -> InputError {
    InputError::file(path, format!("cannot write: {e}"))
}
