//! ESRI ASCII hazard grids: nodal fields (maximum depth, maximum speed, arrival time)
//! rasterised on a regular grid by barycentric (linear) interpolation inside the mesh
//! triangles, NODATA outside the mesh or where a contributing nodal value is not finite
//! (pass NaN for "never reached").

use crate::error::Result;
use crate::mesh_io::HostMesh;
use crate::topo::AscGrid;
use std::path::Path;

/// Barycentric tolerance of rasterisation (fraction of the weight), so cell centres on a
/// shared edge are found.
const TOL: f64 = 1e-9;

/// For each cell (north row first) the triangle holding its centre and the weights.
pub type CellMap = Vec<Option<(u32, [f64; 3])>>;

/// The grid covering the mesh's bounding box with cells of `cell` m (lower-left corner
/// at the box's minimum), with no values yet.
pub fn grid_for(mesh: &HostMesh, cell: f64) -> AscGrid {
    let (x0, y0, x1, y1) = mesh.bbox();
    let nc = (((x1 - x0) / cell).ceil() as usize).max(1);
    let nr = (((y1 - y0) / cell).ceil() as usize).max(1);
    AscGrid::new(x0, y0, cell, nc, nr)
}

/// Locates every cell centre of `grid` in the mesh (first triangle in index order wins).
pub fn cell_map(mesh: &HostMesh, grid: &AscGrid) -> CellMap {
    let mut map: CellMap = vec![None; grid.ncols * grid.nrows];
    let cs = grid.cellsize;
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let xs = tri.map(|i| mesh.x[i as usize]);
        let ys = tri.map(|i| mesh.y[i as usize]);
        let (bx0, bx1) = (xs[0].min(xs[1]).min(xs[2]), xs[0].max(xs[1]).max(xs[2]));
        let (by0, by1) = (ys[0].min(ys[1]).min(ys[2]), ys[0].max(ys[1]).max(ys[2]));
        // First and last cell whose centre can lie in the triangle's box.
        let lo = |v: f64, c0: f64, n: usize| (((v - c0) / cs).floor().max(0.0) as usize).min(n - 1);
        let i0 = lo(bx0, grid.x_center, grid.ncols);
        let j0 = lo(by0, grid.y_center, grid.nrows);
        let i1 = (((bx1 - grid.x_center) / cs).ceil().max(0.0) as usize).min(grid.ncols - 1);
        let j1 = (((by1 - grid.y_center) / cs).ceil().max(0.0) as usize).min(grid.nrows - 1);
        for j in j0..=j1 {
            for i in i0..=i1 {
                let k = (grid.nrows - 1 - j) * grid.ncols + i;
                if map[k].is_some() {
                    continue;
                }
                let (px, py) = grid.center(i, j);
                let w = mesh.barycentric(t, px, py);
                if w.iter().all(|&wi| wi >= -TOL) {
                    map[k] = Some((t as u32, w));
                }
            }
        }
    }
    map
}

/// Rasterises a nodal field with a precomputed cell map (see [`cell_map`]).
pub fn rasterise_with(
    mesh: &HostMesh,
    template: &AscGrid,
    map: &CellMap,
    field: &[f64],
) -> AscGrid {
    let mut g = template.clone();
    for (k, m) in map.iter().enumerate() {
        g.data[k] = match m {
            Some((t, w)) => {
                let tri = mesh.triangles[*t as usize];
                let vals = tri.map(|i| field[i as usize]);
                if vals.iter().all(|v| v.is_finite()) {
                    w[0] * vals[0] + w[1] * vals[1] + w[2] * vals[2]
                } else {
                    g.nodata
                }
            }
            None => g.nodata,
        };
    }
    g
}

/// Rasterises one nodal field on cells of `cell` m over the mesh's bounding box.
pub fn rasterise(mesh: &HostMesh, field: &[f64], cell: f64) -> AscGrid {
    let g = grid_for(mesh, cell);
    let map = cell_map(mesh, &g);
    rasterise_with(mesh, &g, &map, field)
}

/// Writes a grid atomically.
pub fn write_asc(path: &Path, grid: &AscGrid) -> Result<()> {
    super::write_atomic(path, grid.to_asc().as_bytes())
}
