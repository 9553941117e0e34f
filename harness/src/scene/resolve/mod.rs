//! Resolution of a scene's schema ([`SceneKeys`]) into a [`Scene`]: values checked
//! against their ranges, defaults filled in, referenced files read, the mesh built and
//! the topography applied, the initial state and the particles expanded. Every error is
//! an [`InputError`] at the key it is about.
//!
//! The order is fixed: mesh, topography, initial state, fluid (its dry threshold can be
//! relative to the initial depth), boundaries, particles, DEM, probes, run, output.

mod boundary;
mod fluid;
mod initial;
mod mesh;
mod particles;
mod structures;

pub use initial::point_in_polygon;

use super::schema::{OutputKeys, ProbeKeys, RunKeys, SceneKeys};
use super::{FluidSpec, InitialState, OutputSpec, Probe, RunSpec, Scene};
use crate::error::{InputError, Result};
use crate::mesh_io::{HostMesh, Located, PointLocator};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The scene file being resolved: names it in errors and anchors relative paths.
struct Ctx<'a> {
    file: &'a Path,
    dir: PathBuf,
}

impl Ctx<'_> {
    fn err(&self, key: &str, msg: impl Into<String>) -> InputError {
        InputError::key(self.file, key, msg)
    }

    fn path(&self, p: &str) -> PathBuf {
        let p = Path::new(p);
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.dir.join(p)
        }
    }

    /// A finite value in `[lo, hi]` (bounds inclusive unless the flags say otherwise).
    // Eight plain arguments read better at the many call sites than a bounds struct.
    #[allow(clippy::too_many_arguments)]
    fn range(
        &self,
        key: &str,
        v: f64,
        lo: f64,
        hi: f64,
        lo_open: bool,
        hi_open: bool,
        unit: &str,
    ) -> Result<f64> {
        let ok = v.is_finite()
            && if lo_open { v > lo } else { v >= lo }
            && if hi_open { v < hi } else { v <= hi };
        if ok {
            Ok(v)
        } else {
            let l = if lo_open { "(" } else { "[" };
            let h = if hi_open { ")" } else { "]" };
            let hs = if hi.is_infinite() {
                "inf".to_string()
            } else {
                hi.to_string()
            };
            Err(self.err(
                key,
                format!("expected a value in {l}{lo}, {hs}{h} {unit}, found {v}"),
            ))
        }
    }

    fn positive(&self, key: &str, v: f64, unit: &str) -> Result<f64> {
        self.range(key, v, 0.0, f64::INFINITY, true, true, unit)
    }
}

/// The scene of `path` from its schema.
pub fn resolve(path: &Path, raw: SceneKeys) -> Result<Scene> {
    let cx = Ctx {
        file: path,
        dir: path.parent().map(Path::to_path_buf).unwrap_or_default(),
    };
    let (mesh_source, mut mesh) = mesh::resolve_mesh(&cx, &raw.mesh)?;
    mesh::resolve_topography(&cx, raw.topography.as_ref(), &mesh_source, &mut mesh)?;
    let numbering = mesh::resolve_numbering(&raw.mesh, &mesh_source, &mesh);
    // The point locator, built only for a scene that places points (particles, probes).
    let locator =
        (raw.particles.is_some() || !raw.probe.is_empty()).then(|| PointLocator::new(&mesh));

    let initial = initial::resolve_initial(&cx, raw.initial.as_ref(), &mesh_source, &mesh)?;
    let fluid = fluid::resolve_fluid(&cx, &raw.fluid, &initial)?;
    let boundaries = boundary::resolve_boundaries(&cx, &raw.boundary, &mesh, fluid.wall_friction)?;
    let particles = match &locator {
        Some(loc) => particles::resolve_particles(&cx, raw.particles.as_ref(), loc)?,
        None => Vec::new(),
    };
    let dem = match (&raw.dem, particles.is_empty()) {
        (Some(d), false) => Some(particles::resolve_dem(&cx, d)?),
        (None, false) => {
            return Err(cx.err("dem", "the scene has particles: a [dem] table is required"))
        }
        (Some(_), true) => {
            return Err(cx.err(
                "dem",
                "the scene has no particles: remove [dem] or add [particles]",
            ))
        }
        (None, true) => None,
    };
    let probes = match &locator {
        Some(loc) => resolve_probes(&cx, &raw.probe, loc)?,
        None => Vec::new(),
    };
    let run = resolve_run(&cx, &raw.run)?;
    let output = resolve_output(&cx, raw.output.as_ref(), &mesh, &fluid, &initial)?;
    let structures = structures::resolve_structures(&cx, &raw.structures, &mesh, &boundaries)?;
    let name = raw.name.clone().unwrap_or_else(|| {
        path.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    });
    Ok(Scene {
        file: path.to_path_buf(),
        name,
        description: raw.description.clone().unwrap_or_default(),
        mesh_source,
        mesh,
        numbering,
        fluid,
        initial,
        boundaries,
        particles,
        dem,
        probes,
        run,
        output,
        structures,
    })
}

fn resolve_probes(
    cx: &Ctx<'_>,
    ps: &[ProbeKeys],
    locator: &PointLocator<'_>,
) -> Result<Vec<Probe>> {
    let mut probes = Vec::new();
    let mut names = BTreeSet::new();
    for (k, p) in ps.iter().enumerate() {
        let key = format!("probe[{k}]");
        if p.name.is_empty() || !names.insert(p.name.clone()) {
            return Err(cx.err(
                &format!("{key}.name"),
                format!("expected a unique non-empty name, found `{}`", p.name),
            ));
        }
        let at = locate(cx, locator, &key, p.x, p.y)?;
        probes.push(Probe {
            name: p.name.clone(),
            x: p.x,
            y: p.y,
            at,
        });
    }
    Ok(probes)
}

fn resolve_run(cx: &Ctx<'_>, r: &RunKeys) -> Result<RunSpec> {
    let end_time = cx.positive("run.end_time", r.end_time, "s")?;
    let output_interval = cx.range(
        "run.output_interval",
        r.output_interval,
        0.0,
        end_time,
        true,
        false,
        "s (at most end_time)",
    )?;
    if end_time / output_interval > 1e6 {
        return Err(cx.err(
            "run.output_interval",
            "more than 1e6 output times: increase output_interval",
        ));
    }
    Ok(RunSpec {
        end_time,
        output_interval,
        precision: r.precision.unwrap_or_default(),
    })
}

/// Most raster cells a hazard grid may have.
const MAX_RASTER_CELLS: f64 = 5e7;

fn resolve_output(
    cx: &Ctx<'_>,
    o: Option<&OutputKeys>,
    mesh: &HostMesh,
    fluid: &FluidSpec,
    initial: &InitialState,
) -> Result<OutputSpec> {
    let q = mesh.quality();
    let arrival_depth = match o.and_then(|o| o.arrival_depth) {
        Some(c) => cx.positive("output.arrival_depth", c, "m")?,
        None => fluid.h_min.max(1e-3 * initial.mean_depth),
    };
    let raster_cell = match o.and_then(|o| o.raster_cell) {
        Some(c) => cx.positive("output.raster_cell", c, "m")?,
        None => 0.5 * q.mean_edge,
    };
    let (x0, y0, x1, y1) = mesh.bbox();
    let cells = ((x1 - x0) / raster_cell + 1.0) * ((y1 - y0) / raster_cell + 1.0);
    if cells > MAX_RASTER_CELLS {
        return Err(cx.err(
            "output.raster_cell",
            format!(
                "{raster_cell} m gives about {cells:.3e} raster cells (limit {MAX_RASTER_CELLS:e}): use a larger cell"
            ),
        ));
    }
    Ok(OutputSpec {
        vtk: o.and_then(|o| o.vtk).unwrap_or(true),
        png: o.and_then(|o| o.png).unwrap_or(true),
        asc: o.and_then(|o| o.asc).unwrap_or(true),
        raster_cell,
        epsg: match o.and_then(|o| o.epsg) {
            Some(0) => {
                return Err(cx.err(
                    "output.epsg",
                    "expected the EPSG code of a projected CRS in metres (1 ..= 32766)",
                ))
            }
            Some(c) if c >= 32767 => {
                return Err(cx.err(
                    "output.epsg",
                    "expected the EPSG code of a projected CRS in metres (1 ..= 32766)",
                ))
            }
            e => e,
        },
        arrival_depth,
        speed_depth: match o.and_then(|o| o.speed_depth) {
            Some(c) => cx.positive("output.speed_depth", c, "m")?,
            None => 10.0 * arrival_depth,
        },
        duration_depth: match o.and_then(|o| o.duration_depth) {
            Some(c) => cx.positive("output.duration_depth", c, "m")?,
            None => arrival_depth,
        },
    })
}

/// The triangle holding the point (x, y) of entry `key`, or an error naming it.
fn locate(cx: &Ctx<'_>, loc: &PointLocator<'_>, key: &str, x: f64, y: f64) -> Result<Located> {
    if !(x.is_finite() && y.is_finite()) {
        return Err(cx.err(key, "expected finite coordinates"));
    }
    loc.locate(x, y)
        .ok_or_else(|| cx.err(key, format!("point ({x}, {y}) is outside the mesh")))
}
