//! Bed topography: nodal z from the mesh, a plane, a piecewise slope along x, or an ESRI
//! ASCII grid (`.asc`) interpolated bilinearly onto the nodes.
//!
//! Elevations are metres. Slopes are given as the fall of the bed per metre of x
//! (`tan θ`, positive when the bed goes down as x grows), so a flume at θ is
//! `PiecewiseX { x: [0, Lc, Lc+Lp], fall: [tan θ, 0], z_end: 0 }`.

use crate::error::{InputError, InputLocation, Result};
use crate::input_file::{quote, read_bounded, try_reserve, MAX_INPUT_BYTES};
use crate::mesh_io::HostMesh;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Where the bed elevation of the nodes comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum Topography {
    /// Keep the z the mesh carries (Gmsh node z, Triangle first attribute, generator).
    Nodal,
    /// `z = z0 + dzdx · x + dzdy · y`, m.
    Plane {
        /// Elevation at the origin, m.
        z0: f64,
        /// Gradient along x (negative when the bed falls downstream), m/m.
        dzdx: f64,
        /// Gradient along y, m/m.
        dzdy: f64,
    },
    /// A bed that falls along x with a slope per interval, constant across y.
    PiecewiseX {
        /// Breakpoints, m, strictly increasing, at least two.
        x: Vec<f64>,
        /// Fall per metre (`tan θ`) on each interval, one fewer than `x`; the first and
        /// last extend beyond the ends.
        fall: Vec<f64>,
        /// Elevation at the last breakpoint, m.
        z_end: f64,
    },
    /// An ESRI ASCII grid, bilinear between cell centres.
    Grid(AscGrid),
}

impl Topography {
    /// Checks the parameters; `file` and `key` name the scene entry in errors.
    pub fn validate(&self, file: &Path, key: &str) -> Result<()> {
        match self {
            Topography::Nodal | Topography::Grid(_) => Ok(()),
            Topography::Plane { z0, dzdx, dzdy } => {
                if [z0, dzdx, dzdy].iter().all(|v| v.is_finite()) {
                    Ok(())
                } else {
                    Err(InputError::key(file, key, "z0, dzdx, dzdy must be finite"))
                }
            }
            Topography::PiecewiseX { x, fall, z_end } => {
                if x.len() < 2 || fall.len() + 1 != x.len() {
                    return Err(InputError::key(
                        file,
                        key,
                        format!(
                            "expected at least 2 breakpoints `x` and one `fall` per interval, found {} breakpoints and {} falls",
                            x.len(),
                            fall.len()
                        ),
                    ));
                }
                if !x
                    .iter()
                    .chain(fall.iter())
                    .chain([z_end])
                    .all(|v| v.is_finite())
                {
                    return Err(InputError::key(
                        file,
                        key,
                        "breakpoints, falls and z_end must be finite",
                    ));
                }
                if x.windows(2).any(|w| w[1] <= w[0]) {
                    return Err(InputError::key(
                        file,
                        key,
                        "breakpoints `x` must be strictly increasing",
                    ));
                }
                Ok(())
            }
        }
    }

    /// Bed elevation at (x, y) for the analytic kinds, m (`None` for `Nodal`/`Grid`).
    pub fn analytic(&self, px: f64, py: f64) -> Option<f64> {
        match self {
            Topography::Plane { z0, dzdx, dzdy } => Some(z0 + dzdx * px + dzdy * py),
            Topography::PiecewiseX { x, fall, z_end } => {
                // Integrate the fall backwards from the last breakpoint.
                let n = x.len() - 1;
                let mut z = *z_end;
                let mut k = n;
                if px >= x[n] {
                    return Some(z - fall[n - 1] * (px - x[n]));
                }
                while k > 0 && px < x[k - 1] {
                    z += fall[k - 1] * (x[k] - x[k - 1]);
                    k -= 1;
                }
                if k == 0 {
                    Some(z + fall[0] * (x[0] - px))
                } else {
                    Some(z + fall[k - 1] * (x[k] - px))
                }
            }
            _ => None,
        }
    }

    /// Sets the nodes' z. Fails (naming the raster) if a node falls outside the grid or
    /// on NODATA.
    pub fn apply(&self, mesh: &mut HostMesh) -> Result<()> {
        match self {
            Topography::Nodal => Ok(()),
            Topography::Grid(g) => {
                for i in 0..mesh.x.len() {
                    mesh.z[i] = g.sample(mesh.x[i], mesh.y[i]).map_err(|m| {
                        InputError::item(
                            &g.file,
                            format!("mesh node {i} at ({:?}, {:?})", mesh.x[i], mesh.y[i]),
                            m,
                        )
                    })?;
                }
                Ok(())
            }
            _ => {
                for i in 0..mesh.x.len() {
                    mesh.z[i] = self.analytic(mesh.x[i], mesh.y[i]).unwrap_or(0.0);
                }
                Ok(())
            }
        }
    }
}

/// An ESRI ASCII raster. Values are stored north row first, as in the file.
#[derive(Clone, Debug, PartialEq)]
pub struct AscGrid {
    /// The file it came from (for errors); empty for a grid built in memory.
    pub file: PathBuf,
    /// Columns.
    pub ncols: usize,
    /// Rows.
    pub nrows: usize,
    /// x of the centre of the lower-left cell, m.
    pub x_center: f64,
    /// y of the centre of the lower-left cell, m.
    pub y_center: f64,
    /// Cell size, m.
    pub cellsize: f64,
    /// NODATA value.
    pub nodata: f64,
    /// `nrows × ncols` values, north row first.
    pub data: Vec<f64>,
}

/// NODATA value written when a grid has none of its own.
pub const DEFAULT_NODATA: f64 = -9999.0;

/// A point may lie this fraction of a cell beyond the outer edge of the grid and still
/// be sampled (clamped), so nodes on the edge of a mesh cut to the raster's extent pass.
const EDGE_SLACK: f64 = 1e-6;

impl AscGrid {
    /// A grid of `nodata` with the lower-left *corner* at (x0, y0).
    pub fn new(x0: f64, y0: f64, cellsize: f64, ncols: usize, nrows: usize) -> Self {
        AscGrid {
            file: PathBuf::new(),
            ncols,
            nrows,
            x_center: x0 + 0.5 * cellsize,
            y_center: y0 + 0.5 * cellsize,
            cellsize,
            nodata: DEFAULT_NODATA,
            data: vec![DEFAULT_NODATA; ncols * nrows],
        }
    }

    /// Value at column `i` (from the west) and row `j` counted from the south.
    pub fn at(&self, i: usize, j: usize) -> f64 {
        self.data[(self.nrows - 1 - j) * self.ncols + i]
    }

    /// Sets the value at column `i`, row `j` from the south.
    pub fn set(&mut self, i: usize, j: usize, v: f64) {
        let k = (self.nrows - 1 - j) * self.ncols + i;
        self.data[k] = v;
    }

    /// Centre of cell (i, j from the south), m.
    pub fn center(&self, i: usize, j: usize) -> (f64, f64) {
        (
            self.x_center + self.cellsize * i as f64,
            self.y_center + self.cellsize * j as f64,
        )
    }

    /// Bilinear interpolation between cell centres at (x, y), m. Points in the half cell
    /// between the outer centres and the grid's edge take the edge value (clamped).
    /// Errors: outside the grid, or a NODATA value with non-zero weight.
    pub fn sample(&self, x: f64, y: f64) -> std::result::Result<f64, String> {
        let fx = (x - self.x_center) / self.cellsize;
        let fy = (y - self.y_center) / self.cellsize;
        let lim = |f: f64, n: usize| f >= -0.5 - EDGE_SLACK && f <= n as f64 - 0.5 + EDGE_SLACK;
        if !(lim(fx, self.ncols) && lim(fy, self.nrows)) {
            return Err(format!(
                "outside the raster (x {:?} .. {:?}, y {:?} .. {:?})",
                self.x_center - 0.5 * self.cellsize,
                self.x_center + (self.ncols as f64 - 0.5) * self.cellsize,
                self.y_center - 0.5 * self.cellsize,
                self.y_center + (self.nrows as f64 - 0.5) * self.cellsize
            ));
        }
        let axis = |f: f64, n: usize| -> (usize, f64) {
            let f = f.clamp(0.0, (n - 1) as f64);
            let i0 = (f.floor() as usize).min(n.saturating_sub(2));
            (i0, f - i0 as f64)
        };
        let (i0, tx) = axis(fx, self.ncols);
        let (j0, ty) = axis(fy, self.nrows);
        let mut acc = 0.0;
        for (di, wx) in [(0, 1.0 - tx), (1, tx)] {
            for (dj, wy) in [(0, 1.0 - ty), (1, ty)] {
                let w = wx * wy;
                if w == 0.0 {
                    continue;
                }
                let (i, j) = (i0 + di, j0 + dj);
                let v = self.at(i, j);
                if v == self.nodata || !v.is_finite() {
                    return Err(format!(
                        "NODATA in raster cell (column {}, row {} from the north)",
                        i + 1,
                        self.nrows - j
                    ));
                }
                acc += w * v;
            }
        }
        Ok(acc)
    }

    /// The file text (`xllcorner`/`yllcorner` form, shortest round-trip floats).
    pub fn to_asc(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "ncols {}", self.ncols);
        let _ = writeln!(s, "nrows {}", self.nrows);
        let _ = writeln!(s, "xllcorner {:?}", self.x_center - 0.5 * self.cellsize);
        let _ = writeln!(s, "yllcorner {:?}", self.y_center - 0.5 * self.cellsize);
        let _ = writeln!(s, "cellsize {:?}", self.cellsize);
        let _ = writeln!(s, "NODATA_value {:?}", self.nodata);
        for r in 0..self.nrows {
            let row = &self.data[r * self.ncols..(r + 1) * self.ncols];
            let line: Vec<String> = row
                .iter()
                .map(|v| crate::output::csvfmt::fmt_f64(*v))
                .collect();
            s.push_str(&line.join(" "));
            s.push('\n');
        }
        s
    }
}

/// Most cells of an ESRI grid read (10^8, 800 MB of values).
pub const MAX_GRID_CELLS: usize = 100_000_000;

/// Reads a raster, GeoTIFF (by its first bytes) or ESRI ASCII grid.
pub fn read_raster(path: &Path) -> Result<AscGrid> {
    let bytes = crate::input_file::read_bounded_bytes(path, MAX_INPUT_BYTES)?;
    if crate::geotiff::is_tiff(&bytes) {
        return crate::geotiff::parse_geotiff(path, &bytes).map(|(g, _)| g);
    }
    let text = String::from_utf8(bytes).map_err(|_| {
        InputError::file(
            path,
            "neither a GeoTIFF nor an ESRI ASCII grid (not UTF-8 text)",
        )
    })?;
    parse_asc(path, &text)
}

/// Reads an ESRI ASCII grid.
pub fn read_asc(path: &Path) -> Result<AscGrid> {
    parse_asc(path, &read_bounded(path, MAX_INPUT_BYTES)?)
}

/// A finite header value.
fn header_number(path: &Path, line: usize, what: &str, raw: &str) -> Result<f64> {
    raw.parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| {
            InputError::line(
                path,
                line,
                format!(
                    "expected a finite number for {what}, found `{}`",
                    quote(raw)
                ),
            )
        })
}

/// A positive integer header value.
fn header_count(path: &Path, line: usize, what: &str, raw: &str) -> Result<usize> {
    raw.parse::<usize>().ok().filter(|&v| v > 0).ok_or_else(|| {
        InputError::line(
            path,
            line,
            format!(
                "expected a positive integer for {what}, found `{}`",
                quote(raw)
            ),
        )
    })
}

/// Parses an ESRI ASCII grid; `path` names it in errors. Header keys are
/// case-insensitive: `ncols`, `nrows`, `xllcorner|xllcenter`, `yllcorner|yllcenter`,
/// `cellsize`, optional `nodata_value` (default −9999). `ncols × nrows` is at most
/// [`MAX_GRID_CELLS`]; storage is reserved for no more values than the data after the
/// header can hold.
pub fn parse_asc(path: &Path, text: &str) -> Result<AscGrid> {
    let err = |l: usize, m: String| InputError {
        file: path.to_path_buf(),
        location: InputLocation::Line(l),
        message: m,
    };
    let mut ncols = None;
    let mut nrows = None;
    let mut xc: Option<(f64, bool)> = None;
    let mut yc: Option<(f64, bool)> = None;
    let mut cell = None;
    let mut nodata = DEFAULT_NODATA;
    let mut lines = text.lines().enumerate().peekable();
    let mut last = 1;
    while let Some(&(i, l)) = lines.peek() {
        let t: Vec<&str> = l.split_whitespace().collect();
        if t.is_empty() {
            lines.next();
            continue;
        }
        let key = quote(t[0]).to_ascii_lowercase();
        if key
            .chars()
            .next()
            .is_some_and(|c| c.is_ascii_digit() || c == '-' || c == '+' || c == '.')
        {
            break;
        }
        lines.next();
        last = i + 1;
        if t.len() != 2 {
            return Err(err(i + 1, format!("expected a header line `{key} VALUE`")));
        }
        let num = |what: &str| header_number(path, i + 1, what, t[1]);
        let int = |what: &str| header_count(path, i + 1, what, t[1]);
        match key.as_str() {
            "ncols" => ncols = Some(int("ncols")?),
            "nrows" => nrows = Some(int("nrows")?),
            "xllcorner" => xc = Some((num("xllcorner")?, false)),
            "xllcenter" => xc = Some((num("xllcenter")?, true)),
            "yllcorner" => yc = Some((num("yllcorner")?, false)),
            "yllcenter" => yc = Some((num("yllcenter")?, true)),
            "cellsize" => {
                let c = num("cellsize")?;
                if c <= 0.0 {
                    return Err(err(i + 1, "cellsize must be > 0".into()));
                }
                cell = Some(c)
            }
            "nodata_value" => nodata = num("nodata_value")?,
            _ => {
                return Err(err(
                    i + 1,
                    format!("unknown header key `{}`: expected ncols, nrows, xllcorner|xllcenter, yllcorner|yllcenter, cellsize, nodata_value", quote(t[0])),
                ))
            }
        }
    }
    let missing = |k: &str| err(last, format!("header lacks `{k}`"));
    let ncols = ncols.ok_or_else(|| missing("ncols"))?;
    let nrows = nrows.ok_or_else(|| missing("nrows"))?;
    let cellsize = cell.ok_or_else(|| missing("cellsize"))?;
    let (x, xcen) = xc.ok_or_else(|| missing("xllcorner or xllcenter"))?;
    let (y, ycen) = yc.ok_or_else(|| missing("yllcorner or yllcenter"))?;
    let want = ncols
        .checked_mul(nrows)
        .filter(|&n| n <= MAX_GRID_CELLS)
        .ok_or_else(|| {
            err(
                last,
                format!("ncols × nrows is more than the limit of {MAX_GRID_CELLS} cells"),
            )
        })?;
    // Room for no more values than the data after the header can hold (a value and a
    // separator are at least 2 bytes), so a header alone reserves nothing large; a
    // short file is then reported where its values end.
    let data_bytes = lines.peek().map_or(0, |(_, l)| {
        text.len() - (l.as_ptr() as usize - text.as_ptr() as usize)
    });
    let mut data = Vec::new();
    try_reserve(&mut data, want.min(data_bytes.div_ceil(2)), path)?;
    for (i, l) in lines {
        last = i + 1;
        for tok in l.split_whitespace() {
            let v: f64 = tok
                .parse()
                .map_err(|_| err(i + 1, format!("expected a number, found `{}`", quote(tok))))?;
            if !v.is_finite() {
                return Err(err(
                    i + 1,
                    format!(
                        "expected a finite value (use NODATA_value for gaps), found `{}`",
                        quote(tok)
                    ),
                ));
            }
            if data.len() == want {
                return Err(err(
                    i + 1,
                    format!("more values than ncols × nrows = {want}"),
                ));
            }
            crate::input_file::try_push(&mut data, v, path)?;
        }
    }
    if data.len() != want {
        return Err(err(
            last,
            format!(
                "expected ncols × nrows = {want} values, found {} (truncated?)",
                data.len()
            ),
        ));
    }
    Ok(AscGrid {
        file: path.to_path_buf(),
        ncols,
        nrows,
        x_center: if xcen { x } else { x + 0.5 * cellsize },
        y_center: if ycen { y } else { y + 0.5 * cellsize },
        cellsize,
        nodata,
        data,
    })
}
