//! Golden-file comparison of CSV outputs.
//!
//! Two CSV files match when their headers are equal, they have the same number of rows,
//! and every cell matches: cells that both parse as f64 are compared by their bits
//! (exact mode, the default) or within `|a − b| ≤ atol + rtol · max(|a|, |b|)`; other
//! cells must be equal text. NaN matches NaN. A mismatch names the file, the row
//! (1-based data row, and its line), the column, both values and their difference.

use crate::error::{InputError, Result};
use crate::inputs::csv_err;
use std::fmt;
use std::path::{Path, PathBuf};

/// How close two numbers must be.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct Tolerance {
    /// Relative tolerance (0 with `atol` 0: bit-exact).
    pub rtol: f64,
    /// Absolute tolerance, in the column's unit.
    pub atol: f64,
}

impl Tolerance {
    /// Bit-exact comparison.
    pub const EXACT: Tolerance = Tolerance {
        rtol: 0.0,
        atol: 0.0,
    };

    /// Whether this is the bit-exact mode.
    pub fn is_exact(&self) -> bool {
        self.rtol == 0.0 && self.atol == 0.0
    }

    /// Whether `a` and `b` match.
    pub fn matches(&self, a: f64, b: f64) -> bool {
        if a.is_nan() || b.is_nan() {
            return a.is_nan() && b.is_nan();
        }
        if self.is_exact() {
            return a.to_bits() == b.to_bits();
        }
        if a == b {
            return true; // also equal infinities
        }
        (a - b).abs() <= self.atol + self.rtol * a.abs().max(b.abs())
    }
}

/// One difference between a golden CSV and a produced one.
#[derive(Clone, Debug, PartialEq)]
pub struct Mismatch {
    /// The file it is reported against: the produced file ([`compare_csv`]) or the
    /// golden one ([`compare_with_golden`]).
    pub file: PathBuf,
    /// 1-based data row (`None` for a whole-file difference).
    pub row: Option<usize>,
    /// Line of the row in `file`.
    pub line: Option<usize>,
    /// Column name.
    pub column: Option<String>,
    /// The golden value (or what was expected).
    pub expected: String,
    /// The produced value.
    pub actual: String,
    /// `actual − expected` when both are numbers.
    pub diff: Option<f64>,
}

impl fmt::Display for Mismatch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(l) = self.line {
            write!(f, ":{l}")?;
        }
        if let Some(r) = self.row {
            write!(f, ": row {r}")?;
        }
        if let Some(c) = &self.column {
            write!(f, ", column `{c}`")?;
        }
        write!(f, ": expected {}, found {}", self.expected, self.actual)?;
        if let Some(d) = self.diff {
            write!(f, " (difference {d:e})")?;
        }
        Ok(())
    }
}

/// A header and rows tagged with their line numbers.
pub type CsvRows = (Vec<String>, Vec<(usize, Vec<String>)>);

/// Reads a CSV file the harness wrote: the header and every row as text cells with its
/// line number (rows may differ in width). The one reader of output CSV files: golden
/// comparison, [`crate::cases::Table`] and the studies built on it use it.
pub fn read_csv(path: &Path) -> Result<CsvRows> {
    let mut rd = csv::ReaderBuilder::new()
        .flexible(true)
        .from_path(path)
        .map_err(|e| csv_err(path, &e))?;
    let head = rd
        .headers()
        .map_err(|e| csv_err(path, &e))?
        .iter()
        .map(String::from)
        .collect();
    let mut rows = Vec::new();
    for r in rd.records() {
        let r = r.map_err(|e| csv_err(path, &e))?;
        let line = r.position().map_or(0, |p| p.line() as usize);
        rows.push((line, r.iter().map(String::from).collect()));
    }
    Ok((head, rows))
}

/// Which file a mismatch names.
#[derive(Copy, Clone, PartialEq)]
enum ReportAgainst {
    Actual,
    Golden,
}

/// Compares `actual` against `golden`; returns at most `limit` mismatches (all if 0),
/// each naming the produced file and its line.
pub fn compare_csv(
    golden: &Path,
    actual: &Path,
    tol: Tolerance,
    limit: usize,
) -> Result<Vec<Mismatch>> {
    compare(golden, actual, tol, limit, ReportAgainst::Actual)
}

/// As [`compare_csv`], each mismatch naming the golden file and its line: for `check`,
/// whose produced files are in a temporary directory that is gone when the report is
/// read.
pub fn compare_with_golden(
    golden: &Path,
    actual: &Path,
    tol: Tolerance,
    limit: usize,
) -> Result<Vec<Mismatch>> {
    compare(golden, actual, tol, limit, ReportAgainst::Golden)
}

fn compare(
    golden: &Path,
    actual: &Path,
    tol: Tolerance,
    limit: usize,
    against: ReportAgainst,
) -> Result<Vec<Mismatch>> {
    let (gh, grows) = read_csv(golden)?;
    let (ah, arows) = read_csv(actual)?;
    let file = match against {
        ReportAgainst::Actual => actual,
        ReportAgainst::Golden => golden,
    };
    let whole = |expected: String, actual_s: String| Mismatch {
        file: file.to_path_buf(),
        row: None,
        line: None,
        column: None,
        expected,
        actual: actual_s,
        diff: None,
    };
    if gh != ah {
        return Ok(vec![whole(
            format!("header `{}`", gh.join(",")),
            format!("`{}`", ah.join(",")),
        )]);
    }
    let mut out = Vec::new();
    if grows.len() != arows.len() {
        out.push(whole(
            format!("{} rows", grows.len()),
            format!("{} rows", arows.len()),
        ));
    }
    'rows: for (k, ((gline, g), (aline, a))) in grows.iter().zip(arows.iter()).enumerate() {
        let line = match against {
            ReportAgainst::Actual => *aline,
            ReportAgainst::Golden => *gline,
        };
        let n = g.len().max(a.len());
        for c in 0..n {
            let column = gh.get(c).cloned().unwrap_or_else(|| format!("#{}", c + 1));
            let (gv, av) = (
                g.get(c).map(String::as_str).unwrap_or(""),
                a.get(c).map(String::as_str).unwrap_or(""),
            );
            let (gp, ap) = (gv.parse::<f64>(), av.parse::<f64>());
            let (ok, diff) = match (gp, ap) {
                (Ok(x), Ok(y)) => (tol.matches(x, y), Some(y - x)),
                _ => (gv == av, None),
            };
            if !ok {
                out.push(Mismatch {
                    file: file.to_path_buf(),
                    row: Some(k + 1),
                    line: Some(line),
                    column: Some(column),
                    expected: gv.to_string(),
                    actual: av.to_string(),
                    diff,
                });
                if limit > 0 && out.len() >= limit {
                    break 'rows;
                }
            }
        }
    }
    Ok(out)
}

/// Compares every `*.csv` of `golden_dir` (in name order) with the file of the same name
/// in `actual_dir`; a missing produced file is a mismatch. At most `limit_per_file`
/// mismatches per file (all if 0).
pub fn compare_dirs(
    golden_dir: &Path,
    actual_dir: &Path,
    tol: Tolerance,
    limit_per_file: usize,
) -> Result<Vec<Mismatch>> {
    let rd = std::fs::read_dir(golden_dir).map_err(|e| InputError::io(golden_dir, &e))?;
    let mut names: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "csv"))
        .collect();
    names.sort();
    if names.is_empty() {
        return Err(InputError::file(
            golden_dir,
            "no golden `.csv` files in this directory",
        ));
    }
    let mut out = Vec::new();
    for g in names {
        let Some(name) = g.file_name() else { continue };
        let a = actual_dir.join(name);
        if !a.is_file() {
            out.push(Mismatch {
                file: a,
                row: None,
                line: None,
                column: None,
                expected: "the file".into(),
                actual: "none".into(),
                diff: None,
            });
            continue;
        }
        out.extend(compare_csv(&g, &a, tol, limit_per_file)?);
    }
    Ok(out)
}

/// A new golden set written next to the old one, not yet in place: [`GoldenSet::commit`]
/// renames every file into place; dropping it leaves the golden directory as it was.
#[derive(Debug)]
pub struct GoldenSet {
    files: Vec<crate::output::Staged>,
}

impl GoldenSet {
    /// Writes `names` of `actual_dir` into temporary files of `golden_dir` (creating it),
    /// each forced onto the disk: a full disk fails here, before any golden file changes.
    pub fn stage(actual_dir: &Path, golden_dir: &Path, names: &[&str]) -> Result<GoldenSet> {
        std::fs::create_dir_all(golden_dir).map_err(|e| InputError::io(golden_dir, &e))?;
        let mut files = Vec::with_capacity(names.len());
        for name in names {
            let src = actual_dir.join(name);
            let bytes = std::fs::read(&src).map_err(|e| InputError::io(&src, &e))?;
            let staged = crate::output::Staged::new(&golden_dir.join(name), &bytes)?;
            staged.sync()?;
            files.push(staged);
        }
        Ok(GoldenSet { files })
    }

    /// Renames every staged file into place (renames within a directory, which need no
    /// new space); returns the golden files.
    pub fn commit(self) -> Result<Vec<PathBuf>> {
        self.files
            .into_iter()
            .map(crate::output::Staged::commit)
            .collect()
    }
}

/// Copies every `*.csv` of `actual_dir` into `golden_dir` (creating it): `bless`. The
/// whole set is written before any file is replaced ([`GoldenSet`]).
pub fn bless(actual_dir: &Path, golden_dir: &Path) -> Result<Vec<PathBuf>> {
    let rd = std::fs::read_dir(actual_dir).map_err(|e| InputError::io(actual_dir, &e))?;
    let mut names: Vec<String> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "csv"))
        .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .collect();
    names.sort();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    GoldenSet::stage(actual_dir, golden_dir, &names)?.commit()
}
