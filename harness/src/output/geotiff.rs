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
