//! `[initial]`: the nodal depth and velocity at t = 0, from polygon regions and the flume
//! release, and the polygons themselves (also used by the particle sources).

use super::Ctx;
use crate::error::Result;
use crate::inputs::{read_initial_nodes, NodeAt};
use crate::mesh_io::generate::{FlumeParams, ReleaseLevel};
use crate::mesh_io::HostMesh;
use crate::scene::schema::{InitialGridKeys, InitialKeys, RegionKeys, ReleaseKeys};
use crate::scene::{InitialState, MeshSource, ReleaseFit};
use crate::topo::read_asc;

/// The initial state: dry and at rest, then the regions in file order, then the release.
pub(super) fn resolve_initial(
    cx: &Ctx<'_>,
    init: Option<&InitialKeys>,
    src: &MeshSource,
    mesh: &HostMesh,
) -> Result<InitialState> {
    let n = mesh.node_count();
    let mut st = InitialState {
        h: vec![0.0; n],
        u: vec![0.0; n],
        v: vec![0.0; n],
        mean_depth: 0.0,
        volume: 0.0,
        release: None,
    };
    if let Some(init) = init {
        if let Some(g) = &init.grid {
            apply_grid(cx, g, mesh, &mut st)?;
        }
        if let Some(f) = &init.nodes_csv {
            apply_nodes_csv(cx, f, mesh, &mut st)?;
        }
        for (k, r) in init.region.iter().enumerate() {
            apply_region(cx, &format!("initial.region[{k}]"), r, mesh, &mut st)?;
        }
        if let Some(rel) = &init.release {
            apply_release(cx, rel, src, mesh, &mut st)?;
        }
    }
    let wet: Vec<f64> = st.h.iter().copied().filter(|h| *h > 0.0).collect();
    st.mean_depth = if wet.is_empty() {
        0.0
    } else {
        wet.iter().sum::<f64>() / wet.len() as f64
    };
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let a = mesh.signed_area(t).abs() / 3.0;
        st.volume += tri.iter().map(|&i| a * st.h[i as usize]).sum::<f64>();
    }
    Ok(st)
}

/// `[initial.grid]`: every node's depth (or stage, depth max(0, η − z)) and velocity from
/// ESRI ASCII grids, interpolated bilinearly between cell centres (the topography's
/// reader and sampler).
fn apply_grid(
    cx: &Ctx<'_>,
    g: &InitialGridKeys,
    mesh: &HostMesh,
    st: &mut InitialState,
) -> Result<()> {
    let (key, file, is_stage) = match (&g.depth, &g.stage) {
        (Some(f), None) => ("initial.grid.depth", f, false),
        (None, Some(f)) => ("initial.grid.stage", f, true),
        _ => {
            return Err(cx.err(
                "initial.grid",
                "give exactly one of `depth` and `stage` (ESRI ASCII grids, m)",
            ))
        }
    };
    let sample = |key: &str, file: &str| -> Result<Vec<f64>> {
        let grid = read_asc(&cx.path(file))?;
        (0..mesh.node_count())
            .map(|i| {
                grid.sample(mesh.x[i], mesh.y[i]).map_err(|m| {
                    cx.err(
                        key,
                        format!("node {i} at ({}, {}): {m}", mesh.x[i], mesh.y[i]),
                    )
                })
            })
            .collect()
    };
    let values = sample(key, file)?;
    for (i, &v) in values.iter().enumerate() {
        st.h[i] = if is_stage {
            (v - mesh.z[i]).max(0.0)
        } else if v >= 0.0 {
            v
        } else {
            return Err(cx.err(key, format!("node {i}: a depth must be >= 0 m, found {v}")));
        };
    }
    if let Some(f) = &g.u {
        st.u = sample("initial.grid.u", f)?;
    }
    if let Some(f) = &g.v {
        st.v = sample("initial.grid.v", f)?;
    }
    Ok(())
}

/// `initial.nodes_csv`: the depth (or stage) and velocity of the nodes the CSV lists,
/// by index or by coordinates (matched to 1e-9 m × (1 + |x| + |y|)).
fn apply_nodes_csv(cx: &Ctx<'_>, file: &str, mesh: &HostMesh, st: &mut InitialState) -> Result<()> {
    let path = cx.path(file);
    let n = mesh.node_count();
    for row in read_initial_nodes(&path)? {
        let at_line = |msg: String| crate::error::InputError::line(&path, row.line, msg);
        let i = match row.at {
            NodeAt::Index(i) if i < n => i,
            NodeAt::Index(i) => {
                return Err(at_line(format!("node {i} is not on the mesh ({n} nodes)")))
            }
            NodeAt::Point(x, y) => {
                let tol = 1e-9 * (1.0 + x.abs() + y.abs());
                (0..n)
                    .find(|&k| (mesh.x[k] - x).abs() <= tol && (mesh.y[k] - y).abs() <= tol)
                    .ok_or_else(|| at_line(format!("no mesh node at ({x}, {y})")))?
            }
        };
        st.h[i] = if row.is_stage {
            (row.value - mesh.z[i]).max(0.0)
        } else {
            row.value
        };
        st.u[i] = row.velocity[0];
        st.v[i] = row.velocity[1];
    }
    Ok(())
}

/// How a region sets the depth of its nodes.
enum Fill {
    /// The same depth, m.
    Depth(f64),
    /// A free-surface elevation, m: depth max(0, stage − z).
    Stage(f64),
}

/// `[[initial.region]]` entry `key`: sets h, u, v on every node inside its polygon.
fn apply_region(
    cx: &Ctx<'_>,
    key: &str,
    r: &RegionKeys,
    mesh: &HostMesh,
    st: &mut InitialState,
) -> Result<()> {
    let tol = check_polygon(cx, &format!("{key}.polygon"), &r.polygon)?;
    let vel = r.velocity.unwrap_or([0.0, 0.0]);
    if !vel.iter().all(|v| v.is_finite()) {
        return Err(cx.err(&format!("{key}.velocity"), "expected finite [u, v] in m/s"));
    }
    let fill = match (r.depth, r.stage) {
        (Some(d), None) => Fill::Depth(cx.range(
            &format!("{key}.depth"),
            d,
            0.0,
            f64::INFINITY,
            false,
            true,
            "m",
        )?),
        (None, Some(s)) => {
            if !s.is_finite() {
                return Err(cx.err(&format!("{key}.stage"), "expected a finite elevation in m"));
            }
            Fill::Stage(s)
        }
        _ => {
            return Err(cx.err(
                key,
                "give exactly one of `depth` (m) or `stage` (free-surface elevation, m)",
            ))
        }
    };
    let mut hit = 0;
    for i in 0..mesh.node_count() {
        if point_in_polygon(&r.polygon, mesh.x[i], mesh.y[i], tol) {
            st.h[i] = match fill {
                Fill::Depth(d) => d,
                Fill::Stage(s) => (s - mesh.z[i]).max(0.0),
            };
            st.u[i] = vel[0];
            st.v[i] = vel[1];
            hit += 1;
        }
    }
    if hit == 0 {
        return Err(cx.err(&format!("{key}.polygon"), "holds no mesh node"));
    }
    Ok(())
}

/// `[initial.release]`: fills the flume reservoir to the level that holds the volume.
fn apply_release(
    cx: &Ctx<'_>,
    rel: &ReleaseKeys,
    src: &MeshSource,
    mesh: &HostMesh,
    st: &mut InitialState,
) -> Result<()> {
    let MeshSource::Flume(fp) = src else {
        return Err(cx.err("initial.release", "a release by volume needs the flume generator ([mesh.flume]); use [[initial.region]] otherwise"));
    };
    let mut level = fp
        .release_level(rel.volume_litres)
        .map_err(|e| cx.err("initial.release.volume_litres", e))?;
    let poly = fp.reservoir_polygon();
    let tol = 1e-9 * fp.channel_length;
    let inside: Vec<usize> = (0..mesh.node_count())
        .filter(|&i| point_in_polygon(&poly, mesh.x[i], mesh.y[i], tol))
        .collect();
    if rel.fit == Some(ReleaseFit::Nodal) {
        level = fit_nodal(fp, mesh, &inside, rel.volume_litres * 1e-3, level.stage);
    }
    for &i in &inside {
        st.h[i] = (level.stage - mesh.z[i]).max(0.0);
        st.u[i] = 0.0;
        st.v[i] = 0.0;
    }
    st.release = Some(level);
    Ok(())
}

/// The stage at which the lumped nodal volume of the reservoir nodes equals `target`
/// (m³), by bisection (the volume is monotone in the stage).
fn fit_nodal(
    fp: &FlumeParams,
    mesh: &HostMesh,
    inside: &[usize],
    target: f64,
    guess: f64,
) -> ReleaseLevel {
    // Lumped weight of each node: a third of the areas of its triangles.
    let mut w = vec![0.0; mesh.node_count()];
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let a = mesh.signed_area(t).abs() / 3.0;
        for &i in tri {
            w[i as usize] += a;
        }
    }
    let vol = |stage: f64| -> f64 {
        inside
            .iter()
            .map(|&i| w[i] * (stage - mesh.z[i]).max(0.0))
            .sum()
    };
    let zmin = inside
        .iter()
        .map(|&i| mesh.z[i])
        .fold(f64::INFINITY, f64::min);
    let area: f64 = inside.iter().map(|&i| w[i]).sum();
    let (mut lo, mut hi) = (zmin, guess.max(zmin) + target / area.max(f64::MIN_POSITIVE));
    // At most 200 halvings: any f64 bracket collapses to adjacent floats before that.
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if vol(mid) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    ReleaseLevel {
        stage: hi,
        depth_at_gate: hi - fp.bed(fp.gate_x()),
        depth_at_back: (hi - fp.bed(0.0)).max(0.0),
        volume: fp.volume_below(hi),
    }
}

/// Whether (px, py) is inside the polygon or on its boundary (within `tol`, m).
pub fn point_in_polygon(poly: &[[f64; 2]], px: f64, py: f64, tol: f64) -> bool {
    let n = poly.len();
    let mut inside = false;
    for i in 0..n {
        let [x1, y1] = poly[i];
        let [x2, y2] = poly[(i + 1) % n];
        // On the edge?
        let (dx, dy) = (x2 - x1, y2 - y1);
        let len2 = dx * dx + dy * dy;
        let t = if len2 > 0.0 {
            (((px - x1) * dx + (py - y1) * dy) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (cx, cy) = (x1 + t * dx, y1 + t * dy);
        if ((px - cx) * (px - cx) + (py - cy) * (py - cy)).sqrt() <= tol {
            return true;
        }
        if (y1 > py) != (y2 > py) && px < x1 + (py - y1) * dx / dy {
            inside = !inside;
        }
    }
    inside
}

/// Checks the polygon of entry `key` (≥ 3 finite points, non-zero area) and returns
/// its on-boundary tolerance, m.
pub(super) fn check_polygon(cx: &Ctx<'_>, key: &str, poly: &[[f64; 2]]) -> Result<f64> {
    if poly.len() < 3 {
        return Err(cx.err(
            key,
            format!(
                "expected a polygon of at least 3 [x, y] points, found {}",
                poly.len()
            ),
        ));
    }
    if !poly.iter().flatten().all(|v| v.is_finite()) {
        return Err(cx.err(key, "polygon coordinates must be finite"));
    }
    let area: f64 = (0..poly.len())
        .map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
            0.5 * (a[0] * b[1] - b[0] * a[1])
        })
        .sum();
    if area == 0.0 {
        return Err(cx.err(key, "polygon has zero area"));
    }
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in poly {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    // On-boundary tolerance: 1e-9 of the polygon's size.
    Ok(1e-9 * (hi[0] - lo[0]).max(hi[1] - lo[1]))
}
