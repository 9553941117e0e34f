//! Post-processing of the paper's cases: front positions, spreading diagrams, particle
//! statistics and the pictures of `docs/validation.md`, all computed from the CSV files a
//! run writes (`nodes.csv`, `max.csv`, `ledger.csv`, `particles.csv`), so that any run
//! directory can be measured after the fact.
//!
//! Definitions used throughout:
//! - **front** at time t: the largest x of a node whose arrival time (`max.csv`, first
//!   time its depth exceeded the scene's `output.arrival_depth`) is ≤ t. This is the
//!   extent reached by t, the quantity a spreading diagram plots (monotone in t).
//! - **final front**: the largest x of a node with depth > a threshold in `nodes.csv`.
//! - **front width** (sharpness): final front at 1 mm minus final front at a depth
//!   `h_sharp`; the thin film ahead of the body is what the paper calls the spurious low
//!   front. Smaller is sharper.

use crate::mesh_io::HostMesh;
use crate::output::{chart, map};
use crate::scene::Scene;
use std::path::Path;

/// A CSV file read as text cells with its header.
#[derive(Clone, Debug)]
pub struct Table {
    /// Column names.
    pub header: Vec<String>,
    /// Rows of cells.
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// Reads a CSV file written by the harness ([`crate::golden::read_csv`]).
    pub fn read(path: &Path) -> Result<Table, String> {
        let (header, rows) = crate::golden::read_csv(path).map_err(|e| e.to_string())?;
        Ok(Table {
            header,
            rows: rows.into_iter().map(|(_, r)| r).collect(),
        })
    }

    /// Index of column `name`.
    pub fn index(&self, name: &str) -> Result<usize, String> {
        self.header
            .iter()
            .position(|c| c == name)
            .ok_or_else(|| format!("no column `{name}`"))
    }

    /// Column `name` as numbers (NaN where a cell does not parse).
    pub fn col(&self, name: &str) -> Result<Vec<f64>, String> {
        let i = self.index(name)?;
        Ok(self
            .rows
            .iter()
            .map(|r| r.get(i).and_then(|c| c.parse().ok()).unwrap_or(f64::NAN))
            .collect())
    }

    /// Column `name` as text.
    pub fn text(&self, name: &str) -> Result<Vec<String>, String> {
        let i = self.index(name)?;
        Ok(self
            .rows
            .iter()
            .map(|r| r.get(i).cloned().unwrap_or_default())
            .collect())
    }
}

/// The nodal state of a run directory's `nodes.csv`.
#[derive(Clone, Debug)]
pub struct Nodes {
    /// x, m.
    pub x: Vec<f64>,
    /// y, m.
    pub y: Vec<f64>,
    /// Depth, m.
    pub h: Vec<f64>,
    /// Speed, m/s.
    pub speed: Vec<f64>,
}

impl Nodes {
    /// Reads `dir/nodes.csv`.
    pub fn read(dir: &Path) -> Result<Nodes, String> {
        let t = Table::read(&dir.join("nodes.csv"))?;
        let (u, v) = (t.col("u")?, t.col("v")?);
        Ok(Nodes {
            x: t.col("x")?,
            y: t.col("y")?,
            h: t.col("h")?,
            speed: u.iter().zip(&v).map(|(a, b)| a.hypot(*b)).collect(),
        })
    }

    /// Largest x of a node deeper than `thr` (NaN if none).
    pub fn front(&self, thr: f64) -> f64 {
        self.x
            .iter()
            .zip(&self.h)
            .filter(|(_, &h)| h > thr)
            .map(|(&x, _)| x)
            .fold(f64::NAN, f64::max)
    }
}

/// Spreading diagram from `dir/max.csv` and `dir/nodes.csv`: (t, front) at `times`.
pub fn spreading(dir: &Path, times: &[f64]) -> Result<Vec<(f64, f64)>, String> {
    let nodes = Nodes::read(dir)?;
    let arrival = Table::read(&dir.join("max.csv"))?.col("arrival_time")?;
    Ok(times
        .iter()
        .map(|&t| {
            let f = nodes
                .x
                .iter()
                .zip(&arrival)
                .filter(|(_, &a)| a.is_finite() && a <= t + 1e-9)
                .map(|(&x, _)| x)
                .fold(f64::NAN, f64::max);
            (t, f)
        })
        .collect())
}

/// `(t, max_speed)` rows of `dir/ledger.csv`.
pub fn max_speed(dir: &Path) -> Result<Vec<(f64, f64)>, String> {
    let t = Table::read(&dir.join("ledger.csv"))?;
    Ok(t.col("t_s")?
        .into_iter()
        .zip(t.col("max_speed_ms")?)
        .collect())
}

/// First output time after which the ledger's maximum speed stays below `eps` (m/s).
pub fn stop_time(speed: &[(f64, f64)], eps: f64) -> Option<f64> {
    let last_fast = speed.iter().rposition(|&(_, s)| s >= eps)?;
    speed.get(last_fast + 1).map(|&(t, _)| t)
}

/// A particle row of `particles.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct Particle {
    /// Id.
    pub id: i64,
    /// Position, m.
    pub x: f64,
    /// Position, m.
    pub y: f64,
    /// Centre elevation, m.
    pub z: f64,
    /// Diameter, m.
    pub d: f64,
    /// `moving`, `deposited` or `exited`.
    pub state: String,
}

/// Reads `dir/particles.csv`.
pub fn particles(dir: &Path) -> Result<Vec<Particle>, String> {
    let t = Table::read(&dir.join("particles.csv"))?;
    let z = t.col("z")?;
    let (id, x, y, d, s) = (
        t.col("id")?,
        t.col("x")?,
        t.col("y")?,
        t.col("diameter")?,
        t.text("state")?,
    );
    Ok((0..id.len())
        .map(|i| Particle {
            id: id[i] as i64,
            x: x[i],
            y: y[i],
            z: z[i],
            d: d[i],
            state: s[i].clone(),
        })
        .collect())
}

/// Largest overlap between two particles not exited, over the smaller diameter (0 if none
/// touch).
pub fn max_overlap(p: &[Particle]) -> f64 {
    let mut ovl: f64 = 0.0;
    for i in 0..p.len() {
        for j in i + 1..p.len() {
            let (a, b) = (&p[i], &p[j]);
            if a.state == "exited" || b.state == "exited" {
                continue;
            }
            let gap = ((a.x - b.x).powi(2) + (a.y - b.y).powi(2) + (a.z - b.z).powi(2)).sqrt();
            let o = 0.5 * (a.d + b.d) - gap;
            if o > 0.0 {
                ovl = ovl.max(o / a.d.min(b.d));
            }
        }
    }
    ovl
}

/// Ranks (1-based, ties averaged).
fn ranks(v: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut r = vec![0.0; v.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
            j += 1;
        }
        let avg = 0.5 * ((i + 1) as f64 + (j + 1) as f64);
        for &k in &idx[i..=j] {
            r[k] = avg;
        }
        i = j + 1;
    }
    r
}

/// Spearman's rank correlation of `a` and `b` (Pearson on the ranks).
pub fn spearman(a: &[f64], b: &[f64]) -> f64 {
    let (ra, rb) = (ranks(a), ranks(b));
    let n = ra.len() as f64;
    let (ma, mb) = (ra.iter().sum::<f64>() / n, rb.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in ra.iter().zip(&rb) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    sab / (saa * sbb).sqrt()
}

/// The values of the ASCII `DataArray` called `name` in a `.vtu` file this harness wrote
/// (`output::vtk`), e.g. the nodal depth `h` of a fluid snapshot.
pub fn vtu_array(path: &Path, name: &str) -> Result<Vec<f64>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let tag = format!("Name=\"{name}\"");
    let start = text
        .find(&tag)
        .ok_or_else(|| format!("{}: no DataArray {name}", path.display()))?;
    let body = &text[start..];
    let open = body.find('>').ok_or("malformed DataArray")? + 1;
    let close = body.find("</DataArray>").ok_or("malformed DataArray")?;
    body[open..close]
        .split_whitespace()
        .map(|v| {
            v.parse::<f64>()
                .map_err(|e| format!("{}: {name}: {v}: {e}", path.display()))
        })
        .collect()
}

/// Plan area (m²) of the triangles whose three nodes are deeper than `thr`.
pub fn flooded_area(mesh: &HostMesh, h: &[f64], thr: f64) -> f64 {
    mesh.triangles
        .iter()
        .filter(|t| t.iter().all(|&i| h[i as usize] > thr))
        .map(|t| {
            let [a, b, c] = t.map(|i| i as usize);
            0.5 * ((mesh.x[b] - mesh.x[a]) * (mesh.y[c] - mesh.y[a])
                - (mesh.x[c] - mesh.x[a]) * (mesh.y[b] - mesh.y[a]))
                .abs()
        })
        .sum()
}

/// The `q`-quantile (0..1) of `v` (nearest rank; NaN for an empty slice).
pub fn quantile(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[((q * (s.len() - 1) as f64).round() as usize).min(s.len() - 1)]
}

/// Writes the depth map of a run directory's final state (with its boulders, exited
/// ones left out) over the scene's hillshaded bed to `png_path`; the colour scale tops
/// at `max_depth` m (`None`: the largest depth).
pub fn depth_picture(
    scene: &Scene,
    dir: &Path,
    title: &str,
    max_depth: Option<f64>,
    size_px: usize,
    png_path: &Path,
) -> Result<(), String> {
    let nodes = Nodes::read(dir)?;
    if nodes.h.len() != scene.mesh.x.len() {
        return Err(format!(
            "{}: {} nodes, the scene's mesh has {}",
            dir.display(),
            nodes.h.len(),
            scene.mesh.x.len()
        ));
    }
    let boulders: Vec<map::Boulder> = particles(dir)
        .unwrap_or_default()
        .iter()
        .filter(|p| p.state != "exited")
        .map(|p| map::Boulder {
            x: p.x,
            y: p.y,
            d: p.d,
        })
        .collect();
    let dry = 1e-3 * max_depth.unwrap_or(1.0).min(1.0);
    let mut m = map::depth_map(
        &scene.mesh,
        &scene.boundaries,
        &nodes.h,
        dry,
        max_depth,
        boulders,
    );
    m.title = title.into();
    m.size_px = size_px;
    map::draw_map(&m)?
        .picture
        .write(png_path)
        .map_err(|e| e.to_string())
}

/// Writes a line chart of labelled series to `png_path`.
pub fn plot(
    title: &str,
    series: Vec<(String, Vec<(f64, f64)>)>,
    x_label: &str,
    y_label: &str,
    png_path: &Path,
) -> Result<(), String> {
    let s: Vec<chart::Series> = series
        .into_iter()
        .enumerate()
        .map(|(k, (label, points))| chart::Series::line(&label, points, k))
        .collect();
    chart::line_chart(title, x_label, y_label, s, (720, 420))?
        .write(png_path)
        .map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spearman_of_monotone_and_reversed() {
        let a = [1.0, 2.0, 3.0, 4.0];
        assert!((spearman(&a, &[10.0, 20.0, 30.0, 40.0]) - 1.0).abs() < 1e-12);
        assert!((spearman(&a, &[4.0, 3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
        assert_eq!(ranks(&[5.0, 1.0, 5.0]), vec![2.5, 1.0, 2.5]);
    }

    #[test]
    fn stop_time_is_after_the_last_fast_row() {
        let s = [(0.0, 1.0), (1.0, 0.5), (2.0, 0.0), (3.0, 0.0)];
        assert_eq!(stop_time(&s, 1e-3), Some(2.0));
        assert_eq!(stop_time(&[(0.0, 1.0)], 1e-3), None);
    }
}
