//! `[[structures]]`: walls, buildings and barriers. Each becomes vertical faces for the
//! boulders (kernel `dem::structures`) and, unless `acts_on_fluid = false`, the mesh
//! boundary edges along it on which the fluid's force is booked.

use super::Ctx;
use crate::error::Result;
use crate::mesh_io::HostMesh;
use crate::scene::schema::{StructureKeys, StructureKind};
use crate::scene::{Boundary, BoundaryCondition, FluidEdge, StructureFace, StructureSpec};
use std::collections::BTreeMap;

/// Relative tolerance of "on the segment" and of the covered length.
const ON_TOL: f64 = 1e-9;

/// The structures of the scene.
pub(super) fn resolve_structures(
    cx: &Ctx<'_>,
    keys: &[StructureKeys],
    mesh: &HostMesh,
    boundaries: &[Boundary],
) -> Result<Vec<StructureSpec>> {
    if keys.is_empty() {
        return Ok(Vec::new());
    }
    let edges = boundary_edges(mesh);
    let mut out: Vec<StructureSpec> = Vec::new();
    for (k, s) in keys.iter().enumerate() {
        let key = format!("structures[{k}]");
        if out.iter().any(|o| o.name == s.name) || s.name.is_empty() {
            return Err(cx.err(&format!("{key}.name"), "names must be unique and not empty"));
        }
        let height = cx.positive(&format!("{key}.height_m"), s.height_m, "m")?;
        let closed = s.kind == StructureKind::Building;
        let need = if closed { 3 } else { 2 };
        if s.points.len() < need || s.points.iter().flatten().any(|v| !v.is_finite()) {
            return Err(cx.err(
                &format!("{key}.points"),
                format!(
                    "a {} needs at least {need} finite [x, y] points",
                    s.kind.name()
                ),
            ));
        }
        let n = s.points.len();
        let segs: Vec<([f64; 2], [f64; 2])> = (0..if closed { n } else { n - 1 })
            .map(|i| (s.points[i], s.points[(i + 1) % n]))
            .collect();
        let mut faces = Vec::new();
        let mut fluid = Vec::new();
        for (j, &(a, b)) in segs.iter().enumerate() {
            if a == b {
                return Err(cx.err(
                    &format!("{key}.points"),
                    format!("segment {j} has zero length"),
                ));
            }
            let on = on_segment(mesh, &edges, a, b);
            let z = |p: [f64; 2]| {
                mesh.locate(p[0], p[1])
                    .map(|l| mesh.interpolate(&l, &mesh.z))
            };
            let (za, zb) = match (z(a), z(b)) {
                (Some(za), Some(zb)) => (za, zb),
                // A footprint on a hole's rim: the bed of its nearest mesh nodes.
                _ => (nearest_z(mesh, a), nearest_z(mesh, b)),
            };
            faces.push(StructureFace {
                a,
                b,
                z_bottom: za.min(zb),
                z_top: za.max(zb) + height,
            });
            if !s.acts_on_fluid.unwrap_or(true) {
                continue;
            }
            let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
            let covered: f64 = on.iter().map(|e| e.length).sum();
            if (covered - len).abs() > ON_TOL * len.max(1.0) {
                return Err(cx.err(
                    &format!("{key}.points"),
                    format!(
                        "segment {j} from ({}, {}) to ({}, {}) is not on the mesh boundary \
                         ({covered:.6} of its {len:.6} m are): a structure acts on the fluid \
                         as a wall only along a mesh hole or the domain's edge. Mesh it as a \
                         hole, or give `acts_on_fluid = false` for boulders only",
                        a[0], a[1], b[0], b[1]
                    ),
                ));
            }
            for e in on {
                if let Some(tag) = e.tag {
                    let cond = boundaries.iter().find(|bd| bd.tag == tag);
                    if cond
                        .is_some_and(|bd| !matches!(bd.condition, BoundaryCondition::Wall { .. }))
                    {
                        return Err(cx.err(
                            &format!("{key}.points"),
                            format!("segment {j} lies on boundary tag {tag}, which is not a wall"),
                        ));
                    }
                }
                fluid.push(e);
            }
        }
        out.push(StructureSpec {
            name: s.name.clone(),
            kind: s.kind.name().to_string(),
            height_m: height,
            faces,
            fluid_edges: fluid,
        });
    }
    Ok(out)
}

/// Bed elevation of the mesh node nearest to `p`, m.
fn nearest_z(mesh: &HostMesh, p: [f64; 2]) -> f64 {
    let mut best = (f64::INFINITY, 0.0);
    for i in 0..mesh.x.len() {
        let d = (mesh.x[i] - p[0]).powi(2) + (mesh.y[i] - p[1]).powi(2);
        if d < best.0 {
            best = (d, mesh.z[i]);
        }
    }
    best.1
}

/// Every boundary edge of the mesh (an edge of exactly one triangle), with the third
/// node of its triangle and its tag if it has one.
fn boundary_edges(mesh: &HostMesh) -> Vec<(u32, u32, u32, Option<u32>)> {
    let mut count: BTreeMap<(u32, u32), (u32, u32, u32, usize)> = BTreeMap::new();
    for t in &mesh.triangles {
        for p in 0..3 {
            let (a, b, c) = (t[p], t[(p + 1) % 3], t[(p + 2) % 3]);
            let e = count.entry((a.min(b), a.max(b))).or_insert((a, b, c, 0));
            e.3 += 1;
        }
    }
    let tags: BTreeMap<(u32, u32), u32> = mesh
        .boundary
        .iter()
        .map(|&(a, b, t)| ((a.min(b), a.max(b)), t))
        .collect();
    count
        .into_iter()
        .filter(|(_, v)| v.3 == 1)
        .map(|(k, (a, b, c, _))| (a, b, c, tags.get(&k).copied()))
        .collect()
}

/// The boundary edges lying on the segment a → b, each with its length and the unit
/// normal pointing from the fluid into the structure (away from its triangle's third
/// node).
fn on_segment(
    mesh: &HostMesh,
    edges: &[(u32, u32, u32, Option<u32>)],
    a: [f64; 2],
    b: [f64; 2],
) -> Vec<FluidEdge> {
    let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
    let len2 = ex * ex + ey * ey;
    let tol = ON_TOL * len2.sqrt().max(1.0);
    let on = |i: u32| {
        let (px, py) = (mesh.x[i as usize] - a[0], mesh.y[i as usize] - a[1]);
        let s = (px * ex + py * ey) / len2;
        let dist = (px * ey - py * ex).abs() / len2.sqrt();
        dist <= tol && (-ON_TOL..=1.0 + ON_TOL).contains(&s)
    };
    let mut out = Vec::new();
    for &(p, q, c, tag) in edges {
        if !(on(p) && on(q)) {
            continue;
        }
        let (pi, qi, ci) = (p as usize, q as usize, c as usize);
        let (dx, dy) = (mesh.x[qi] - mesh.x[pi], mesh.y[qi] - mesh.y[pi]);
        let length = (dx * dx + dy * dy).sqrt();
        let mut normal = [dy / length, -dx / length];
        let (mx, my) = (
            0.5 * (mesh.x[pi] + mesh.x[qi]),
            0.5 * (mesh.y[pi] + mesh.y[qi]),
        );
        if (mesh.x[ci] - mx) * normal[0] + (mesh.y[ci] - my) * normal[1] > 0.0 {
            normal = [-normal[0], -normal[1]];
        }
        out.push(FluidEdge {
            a: p,
            b: q,
            length,
            normal,
            tag,
        });
    }
    out
}
