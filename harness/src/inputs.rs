//! CSV inputs: inflow hydrographs and particle lists.
//!
//! Both are comma-separated with a header row; `#` starts a comment line; cells are
//! trimmed. Every value must be finite; errors name the file and line.
//!
//! - Hydrograph ([`HydrographTable`]): columns `t,Q` or `t,Q,Cv` (case-insensitive) — time s (strictly
//!   increasing), discharge m³/s (≥ 0), volume concentration (fraction in [0, 1)).
//! - Particles: columns `x,y,d` required, `z,density,vx,vy,vz,id` optional, any order —
//!   position m, diameter m (> 0), density kg/m³ (> 0), velocity m/s. An `id` column
//!   must hold distinct integers in `0..=`[`MAX_PARTICLE_ID`].
//!
//! Files are read whole through [`read_bounded_bytes`] (regular files of at most
//! [`MAX_INPUT_BYTES`]); rows are stored with fallible allocation.

use crate::error::{InputError, InputLocation, Result};
use crate::input_file::{quote, read_bounded_bytes, try_push, MAX_INPUT_BYTES};
use std::path::Path;

/// Largest particle id a file may give, 2^53 − 1: every id is exact as a double (in any
/// CSV or JSON reader of the outputs), and the ids a scene numbers after the largest
/// one cannot overflow.
pub const MAX_PARTICLE_ID: u64 = (1 << 53) - 1;

/// An inflow hydrograph, linear between samples and constant beyond the ends.
#[derive(Clone, Debug, PartialEq)]
pub struct HydrographTable {
    /// Times, s.
    pub t: Vec<f64>,
    /// Discharge, m³/s.
    pub q: Vec<f64>,
    /// Volume concentration per sample (fraction), if the file has a `Cv` column.
    pub cv: Option<Vec<f64>>,
}

/// Column `v` against the times `t` at time `at`, s, by the kernel's hydrograph rule
/// ([`debrisflow_kernel::fluid::interpolate`], the one the scene images use). A column
/// without samples (never read from a file: [`read_hydrograph`] wants one row) gives 0.
fn interp(t: &[f64], v: &[f64], at: f64) -> f64 {
    let sample = |k: usize| {
        t.get(k).zip(v.get(k)).map(|(&tk, &vk)| (tk, vk)).ok_or(
            debrisflow_kernel::Error::BadParameter {
                what: "hydrograph",
                expected: "as many values as times",
            },
        )
    };
    debrisflow_kernel::fluid::interpolate(t.len(), sample, at).unwrap_or(0.0)
}

impl HydrographTable {
    /// Discharge at time `at`, m³/s.
    pub fn discharge(&self, at: f64) -> f64 {
        interp(&self.t, &self.q, at)
    }

    /// Concentration at time `at` (fraction), if given.
    pub fn concentration(&self, at: f64) -> Option<f64> {
        self.cv.as_ref().map(|c| interp(&self.t, c, at))
    }

    /// Total volume over the samples (trapezoid rule), m³.
    pub fn volume(&self) -> f64 {
        self.t
            .windows(2)
            .zip(self.q.windows(2))
            .map(|(t, q)| 0.5 * (q[0] + q[1]) * (t[1] - t[0]))
            .sum()
    }

    /// Sediment volume ∫ Q·Cv dt (trapezoid on the product), m³; 0 without `Cv`.
    pub fn sediment_volume(&self) -> f64 {
        let Some(cv) = &self.cv else { return 0.0 };
        (1..self.t.len())
            .map(|k| {
                0.5 * (self.q[k - 1] * cv[k - 1] + self.q[k] * cv[k]) * (self.t[k] - self.t[k - 1])
            })
            .sum()
    }

    /// The same hydrograph with every discharge multiplied by `factor`.
    pub fn scaled(&self, factor: f64) -> HydrographTable {
        HydrographTable {
            t: self.t.clone(),
            q: self.q.iter().map(|q| q * factor).collect(),
            cv: self.cv.clone(),
        }
    }
}

/// One particle read from a CSV list.
#[derive(Clone, Debug, PartialEq)]
pub struct ParticleRecord {
    /// Identifier (the row index from 0 when the file has no `id` column).
    pub id: u64,
    /// Position x, m.
    pub x: f64,
    /// Position y, m.
    pub y: f64,
    /// Position z, m (`None`: resting on the bed or the fluid, as the solver decides).
    pub z: Option<f64>,
    /// Diameter, m.
    pub d: f64,
    /// Density, kg/m³ (`None`: the scene's default).
    pub density: Option<f64>,
    /// Initial velocity, m/s.
    pub v: [f64; 3],
}

fn reader(bytes: &[u8]) -> csv::Reader<&[u8]> {
    csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .flexible(false)
        .from_reader(bytes)
}

/// Maps a csv crate error to an [`InputError`] with the line when known.
pub(crate) fn csv_err(path: &Path, e: &csv::Error) -> InputError {
    let location = match e.position() {
        Some(p) => InputLocation::Line(p.line() as usize),
        None => InputLocation::File,
    };
    let message = match e.kind() {
        csv::ErrorKind::UnequalLengths {
            expected_len, len, ..
        } => {
            format!("expected {expected_len} fields like the header, found {len}")
        }
        csv::ErrorKind::Io(io) => format!("cannot read: {io}"),
        csv::ErrorKind::Utf8 { .. } => "not valid UTF-8".to_string(),
        _ => e.to_string(),
    };
    InputError {
        file: path.to_path_buf(),
        location,
        message,
    }
}

fn cell(path: &Path, line: usize, col: &str, raw: &str) -> Result<f64> {
    let v: f64 = raw.parse().map_err(|_| {
        InputError::line(
            path,
            line,
            format!("column `{col}`: expected a number, found `{}`", quote(raw)),
        )
    })?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(InputError::line(
            path,
            line,
            format!(
                "column `{col}`: expected a finite number, found `{}`",
                quote(raw)
            ),
        ))
    }
}

/// Reads a hydrograph CSV (`t,Q[,Cv]`).
pub fn read_hydrograph(path: &Path) -> Result<HydrographTable> {
    parse_hydrograph(path, &read_bounded_bytes(path, MAX_INPUT_BYTES)?)
}

/// Parses the bytes of a hydrograph CSV; `path` names it in errors.
pub fn parse_hydrograph(path: &Path, bytes: &[u8]) -> Result<HydrographTable> {
    let mut rd = reader(bytes);
    let head: Vec<String> = rd
        .headers()
        .map_err(|e| csv_err(path, &e))?
        .iter()
        .map(|h| h.to_ascii_lowercase())
        .collect();
    let with_cv = match head
        .iter()
        .map(|s| s.as_str())
        .collect::<Vec<_>>()
        .as_slice()
    {
        ["t", "q"] => false,
        ["t", "q", "cv"] => true,
        _ => {
            let odd = head
                .iter()
                .zip(["t", "q", "cv"])
                .position(|(h, w)| h != w)
                .map_or(String::new(), |k| {
                    format!(", column {} is `{}`", k + 1, quote(&head[k]))
                });
            return Err(InputError::line(
                path,
                1,
                format!(
                    "expected the header `t,Q` or `t,Q,Cv` (s, m^3/s, fraction), found {} columns{odd}",
                    head.len()
                ),
            ));
        }
    };
    let mut h = HydrographTable {
        t: Vec::new(),
        q: Vec::new(),
        cv: with_cv.then(Vec::new),
    };
    for rec in rd.records() {
        let rec = rec.map_err(|e| csv_err(path, &e))?;
        let line = rec.position().map_or(0, |p| p.line() as usize);
        let t = cell(path, line, "t", &rec[0])?;
        let q = cell(path, line, "Q", &rec[1])?;
        if let Some(&prev) = h.t.last() {
            if t <= prev {
                return Err(InputError::line(
                    path,
                    line,
                    format!("column `t`: times must increase strictly, {t:?} follows {prev:?}"),
                ));
            }
        }
        if q < 0.0 {
            return Err(InputError::line(
                path,
                line,
                format!("column `Q`: expected a discharge >= 0 m^3/s, found {q:?}"),
            ));
        }
        if let Some(c) = h.cv.as_mut() {
            let cv = cell(path, line, "Cv", &rec[2])?;
            if !(0.0..1.0).contains(&cv) {
                return Err(InputError::line(
                    path,
                    line,
                    format!("column `Cv`: expected a volume fraction in [0, 1), found {cv:?}"),
                ));
            }
            try_push(c, cv, path)?;
        }
        try_push(&mut h.t, t, path)?;
        try_push(&mut h.q, q, path)?;
    }
    if h.t.is_empty() {
        return Err(InputError::file(
            path,
            "no data rows: expected at least one `t,Q` row",
        ));
    }
    Ok(h)
}

/// Reads a particle CSV (see the module doc for the columns).
pub fn read_particles(path: &Path) -> Result<Vec<ParticleRecord>> {
    parse_particles(path, &read_bounded_bytes(path, MAX_INPUT_BYTES)?)
}

/// Parses the bytes of a particle CSV; `path` names it in errors.
pub fn parse_particles(path: &Path, bytes: &[u8]) -> Result<Vec<ParticleRecord>> {
    const KNOWN: [&str; 9] = ["id", "x", "y", "z", "d", "density", "vx", "vy", "vz"];
    let mut rd = reader(bytes);
    let head: Vec<String> = rd
        .headers()
        .map_err(|e| csv_err(path, &e))?
        .iter()
        .map(|h| h.to_ascii_lowercase())
        .collect();
    let mut col = [None; 9];
    for (i, h) in head.iter().enumerate() {
        let k = KNOWN.iter().position(|k| k == h).ok_or_else(|| {
            InputError::line(path, 1, format!("unknown column `{}`: expected x, y, d and optionally z, density, vx, vy, vz, id", quote(h)))
        })?;
        if col[k].is_some() {
            return Err(InputError::line(
                path,
                1,
                format!("column `{}` appears twice", quote(h)),
            ));
        }
        col[k] = Some(i);
    }
    for req in [1, 2, 4] {
        if col[req].is_none() {
            return Err(InputError::line(
                path,
                1,
                format!("missing column `{}` (required: x, y, d)", KNOWN[req]),
            ));
        }
    }
    let mut out: Vec<ParticleRecord> = Vec::new();
    let mut ids: Vec<(u64, usize)> = Vec::new();
    for (row, rec) in rd.records().enumerate() {
        let rec = rec.map_err(|e| csv_err(path, &e))?;
        let line = rec.position().map_or(0, |p| p.line() as usize);
        let get = |k: usize| -> Result<Option<f64>> {
            match col[k] {
                Some(i) => cell(path, line, KNOWN[k], &rec[i]).map(Some),
                None => Ok(None),
            }
        };
        let id = match col[0] {
            Some(i) => particle_id(path, line, &rec[i])?,
            None => row as u64,
        };
        try_push(&mut ids, (id, line), path)?;
        let d = get(4)?.unwrap_or(0.0);
        if d <= 0.0 {
            return Err(InputError::line(
                path,
                line,
                format!("column `d`: expected a diameter > 0 m, found {d:?}"),
            ));
        }
        let density = get(5)?;
        if let Some(r) = density {
            if r <= 0.0 {
                return Err(InputError::line(
                    path,
                    line,
                    format!("column `density`: expected > 0 kg/m^3, found {r:?}"),
                ));
            }
        }
        let rec = ParticleRecord {
            id,
            x: get(1)?.unwrap_or(0.0),
            y: get(2)?.unwrap_or(0.0),
            z: get(3)?,
            d,
            density,
            v: [
                get(6)?.unwrap_or(0.0),
                get(7)?.unwrap_or(0.0),
                get(8)?.unwrap_or(0.0),
            ],
        };
        try_push(&mut out, rec, path)?;
    }
    check_distinct(path, ids)?;
    Ok(out)
}

/// An `id` cell: an integer in `0..=MAX_PARTICLE_ID`.
fn particle_id(path: &Path, line: usize, raw: &str) -> Result<u64> {
    let id = raw.parse::<u64>().map_err(|_| {
        InputError::line(
            path,
            line,
            format!(
                "column `id`: expected a non-negative integer, found `{}`",
                quote(raw)
            ),
        )
    })?;
    if id > MAX_PARTICLE_ID {
        return Err(InputError::line(
            path,
            line,
            format!("column `id`: {id} is more than the largest id {MAX_PARTICLE_ID} (2^53 - 1)"),
        ));
    }
    Ok(id)
}

/// Rejects an id given twice, naming the line of its second row (the first such line).
fn check_distinct(path: &Path, mut ids: Vec<(u64, usize)>) -> Result<()> {
    ids.sort_unstable();
    let twice = ids
        .windows(2)
        .filter(|w| w[0].0 == w[1].0)
        .map(|w| w[1])
        .min_by_key(|&(_, line)| line);
    match twice {
        Some((id, line)) => Err(InputError::line(
            path,
            line,
            format!("column `id`: {id} appears twice"),
        )),
        None => Ok(()),
    }
}

/// Where a row of a nodal initial-state CSV applies.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NodeAt {
    /// The node of this index (column `node`).
    Index(usize),
    /// The node at these coordinates, m (columns `x`, `y`).
    Point(f64, f64),
}

/// One row of a nodal initial-state CSV.
#[derive(Clone, Debug, PartialEq)]
pub struct InitialNodeRow {
    /// The node, by index or position.
    pub at: NodeAt,
    /// Depth h (m), or the free-surface elevation η (m) when `is_stage`.
    pub value: f64,
    /// Whether `value` is η (column `eta`) rather than h (column `h`).
    pub is_stage: bool,
    /// Velocity (u, v), m/s (0 where the file has no such column).
    pub velocity: [f64; 2],
    /// The row's line in the file.
    pub line: usize,
}

/// Reads a nodal initial-state CSV: a header naming `node` or `x,y`, exactly one of `h`
/// (depth, m) and `eta` (free-surface elevation, m), and optionally `u`, `v` (m/s), in
/// any order.
pub fn read_initial_nodes(path: &Path) -> Result<Vec<InitialNodeRow>> {
    let bytes = read_bounded_bytes(path, MAX_INPUT_BYTES)?;
    let mut rd = reader(&bytes);
    let head: Vec<String> = rd
        .headers()
        .map_err(|e| csv_err(path, &e))?
        .iter()
        .map(|h| h.to_ascii_lowercase())
        .collect();
    let col = |name: &str| head.iter().position(|h| h == name);
    let bad_head = |why: &str| {
        InputError::line(
            path,
            1,
            format!(
                "{why}: the header names `node` or `x,y`, one of `h` or `eta`, and optionally `u`, `v`; found `{}`",
                head.join(",")
            ),
        )
    };
    for h in &head {
        if !["node", "x", "y", "h", "eta", "u", "v"].contains(&h.as_str()) {
            return Err(bad_head(&format!("unknown column `{h}`")));
        }
    }
    let (node, x, y) = (col("node"), col("x"), col("y"));
    if node.is_some() == (x.is_some() || y.is_some()) || x.is_some() != y.is_some() {
        return Err(bad_head("give either `node` or both `x` and `y`"));
    }
    let (value, is_stage) = match (col("h"), col("eta")) {
        (Some(c), None) => (c, false),
        (None, Some(c)) => (c, true),
        _ => return Err(bad_head("give exactly one of `h` and `eta`")),
    };
    let (cu, cv) = (col("u"), col("v"));
    let mut rows = Vec::new();
    for rec in rd.records() {
        let rec = rec.map_err(|e| csv_err(path, &e))?;
        let line = rec.position().map_or(0, |p| p.line() as usize);
        let at = match (node, x, y) {
            (Some(c), _, _) => {
                let raw = &rec[c];
                NodeAt::Index(raw.parse::<usize>().map_err(|_| {
                    InputError::line(
                        path,
                        line,
                        format!("column `node`: expected a node index >= 0, found `{raw}`"),
                    )
                })?)
            }
            (None, Some(cx), Some(cy)) => NodeAt::Point(
                cell(path, line, "x", &rec[cx])?,
                cell(path, line, "y", &rec[cy])?,
            ),
            _ => return Err(bad_head("give either `node` or both `x` and `y`")),
        };
        let name = if is_stage { "eta" } else { "h" };
        let v = cell(path, line, name, &rec[value])?;
        if !is_stage && v < 0.0 {
            return Err(InputError::line(
                path,
                line,
                format!("column `h`: a depth must be >= 0 m, found {v}"),
            ));
        }
        let vel = |c: Option<usize>, n: &str| c.map_or(Ok(0.0), |c| cell(path, line, n, &rec[c]));
        rows.push(InitialNodeRow {
            at,
            value: v,
            is_stage,
            velocity: [vel(cu, "u")?, vel(cv, "v")?],
            line,
        });
    }
    Ok(rows)
}
