//! GeoTIFF hazard grids, written next to the ESRI ASCII ones: every raster a run writes
//! goes through [`write_grid`], which writes `STEM.asc` and `STEM.tif` of the same grid.
//! The encoding (64-bit float samples, tie point, GeoKeys, GDAL_NODATA) is that of
//! [`crate::geotiff`].

use crate::error::{InputError, Result};
use crate::geotiff::{to_geotiff, Crs};
use crate::topo::AscGrid;
use std::path::Path;

/// Writes a grid as a GeoTIFF, atomically.
pub fn write_geotiff(path: &Path, grid: &AscGrid, crs: Crs) -> Result<()> {
    let bytes = to_geotiff(grid, crs).map_err(|m| InputError::file(path, m))?;
    super::write_atomic(path, &bytes)
}

/// Writes `STEM.asc` (ESRI ASCII) and `STEM.tif` (GeoTIFF in `crs`) of `grid` into `out`.
pub fn write_grid(out: &super::OutputDir, stem: &str, grid: &AscGrid, crs: Crs) -> Result<()> {
    super::asc::write_asc(&out.file(&format!("{stem}.asc")), grid)?;
    write_geotiff(&out.file(&format!("{stem}.tif")), grid, crs)
}

/// Writes the bed z of `scene`'s mesh, rasterised on cells of `cell` m over the mesh's
/// bounding box (linear inside the triangles, NODATA outside the mesh), to `path`: ESRI
/// ASCII when it ends in `.asc`, else GeoTIFF (in the scene's `[output] epsg`).
/// Limits the grid to [`crate::topo::MAX_GRID_CELLS`] cells.
pub fn write_bed(scene: &crate::scene::Scene, path: &Path, cell: f64) -> Result<AscGrid> {
    let m = &scene.mesh;
    let (x0, y0, x1, y1) = m.bbox();
    let cells = ((x1 - x0) / cell).ceil() * ((y1 - y0) / cell).ceil();
    if !(cells <= crate::topo::MAX_GRID_CELLS as f64) {
        return Err(InputError::file(
            path,
            format!(
                "{cell} m cells give {cells:.3e} cells (limit {}): use a larger cell",
                crate::topo::MAX_GRID_CELLS
            ),
        ));
    }
    let grid = super::asc::rasterise(m, &m.z, cell);
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("asc"))
    {
        super::asc::write_asc(path, &grid)?;
    } else {
        let crs = Crs {
            epsg: scene.output.epsg,
        };
        write_geotiff(path, &grid, crs)?;
    }
    Ok(grid)
}
