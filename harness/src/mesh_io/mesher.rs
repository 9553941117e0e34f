//! `debrisflow mesh`: a quality triangle mesh of an [`Outline`] over a terrain raster.
//!
//! The outline's rings (outer boundaries and holes) and its breaklines are split into
//! segments no longer than the target size there and become constraint edges of a
//! constrained Delaunay triangulation (`spade`). Delaunay refinement (Ruppert/Chew, in
//! `spade`) then inserts points until no triangle has an angle below
//! [`MesherParams::min_angle_deg`] (at most 30°) and none is larger than the area of an
//! equilateral triangle of the largest target size; while some triangle inside the
//! domain is larger than the area of an equilateral triangle of the *local* target size
//! [`SizeField::at`], its centroid is inserted and the refinement runs again.
//!
//! Inside and outside are decided by a flood fill from the outside that flips at every
//! ring edge (and not at breakline edges), so holes are left out. Each boundary edge takes
//! the tag of the outline segment it lies on; tags are numbered 1, 2, … in the order of
//! their first segment. Node z is the raster bilinear at the node (see [`AscGrid::sample`]).

use super::outline::Outline;
use super::HostMesh;
use crate::topo::AscGrid;
use spade::handles::{FixedFaceHandle, InnerTag};
use spade::{
    AngleLimit, ConstrainedDelaunayTriangulation, Point2, RefinementParameters, Triangulation,
};
use std::collections::BTreeMap;

type Cdt = ConstrainedDelaunayTriangulation<Point2<f64>>;

/// Largest number of nodes a mesh may get.
pub const MAX_MESH_NODES: usize = 5_000_000;

/// Rounds of centroid insertion and refinement at most.
const MAX_ROUNDS: usize = 60;

/// Where the mesh should be finer.
#[derive(Clone, Debug)]
pub struct SizeField {
    /// Largest edge length, m.
    pub max_size: f64,
    /// Smallest edge length the slope and curvature rules may ask for, m.
    pub min_size: f64,
    /// Edge length at each point, m (outside it or on NODATA: `max_size`).
    pub size_raster: Option<AscGrid>,
    /// Where the terrain is steeper than this slope (m/m), the size shrinks in
    /// proportion: `size × slope_ref / |∇z|`.
    pub slope_ref: Option<f64>,
    /// Where |∇²z| exceeds this curvature (1/m), the size shrinks in proportion:
    /// `size × curvature_ref / |∇²z|`.
    pub curvature_ref: Option<f64>,
}

impl SizeField {
    /// A constant target size, m.
    pub fn constant(size: f64) -> Self {
        SizeField {
            max_size: size,
            min_size: size,
            size_raster: None,
            slope_ref: None,
            curvature_ref: None,
        }
    }

    /// Target edge length at (x, y) over `terrain`, m.
    pub fn at(&self, terrain: &AscGrid, x: f64, y: f64) -> f64 {
        let mut h = self.max_size;
        if let Some(r) = &self.size_raster {
            if let Ok(s) = r.sample(x, y) {
                if s > 0.0 {
                    h = h.min(s);
                }
            }
        }
        if self.slope_ref.is_some() || self.curvature_ref.is_some() {
            let d = terrain.cellsize;
            let z = |px: f64, py: f64| terrain.sample(px, py).ok();
            if let (Some(c), Some(e), Some(w), Some(n), Some(s)) =
                (z(x, y), z(x + d, y), z(x - d, y), z(x, y + d), z(x, y - d))
            {
                let g = libm::hypot((e - w) / (2.0 * d), (n - s) / (2.0 * d));
                if let Some(sr) = self.slope_ref {
                    if g > sr {
                        h *= sr / g;
                    }
                }
                let lap = ((e + w + n + s) - 4.0 * c) / (d * d);
                if let Some(cr) = self.curvature_ref {
                    if lap.abs() > cr {
                        h *= cr / lap.abs();
                    }
                }
                h = h.max(self.min_size);
            }
        }
        h
    }
}

/// Parameters of [`mesh_outline`].
#[derive(Clone, Debug)]
pub struct MesherParams {
    /// Target size.
    pub size: SizeField,
    /// Smallest angle asked of the refinement, degrees (at most 30).
    pub min_angle_deg: f64,
}

/// What [`mesh_outline`] made, besides the mesh.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshStats {
    /// Rounds of centroid insertion run.
    pub rounds: usize,
    /// Whether every triangle met its local size target.
    pub sizes_met: bool,
}

/// Area of an equilateral triangle of edge `h`, m².
fn area_of(h: f64) -> f64 {
    0.25 * libm::sqrt(3.0) * h * h
}

/// Meshes `outline` over `terrain` (node z bilinear from it). Errors: crossing outline
/// segments or breaklines, points the triangulation refuses, a node off the raster or on
/// NODATA, more than [`MAX_MESH_NODES`] nodes.
pub fn mesh_outline(
    outline: &Outline,
    terrain: &AscGrid,
    p: &MesherParams,
) -> Result<(HostMesh, MeshStats), String> {
    let size = |x: f64, y: f64| p.size.at(terrain, x, y);
    let mut cdt = Cdt::new();
    let mut ring_segments: Vec<([f64; 2], [f64; 2], u32)> = Vec::new();
    let mut tag_names: BTreeMap<u32, String> = BTreeMap::new();
    let tag_of = |name: &str, names: &mut BTreeMap<u32, String>| -> u32 {
        if let Some((t, _)) = names.iter().find(|(_, n)| n.as_str() == name) {
            return *t;
        }
        let t = names.len() as u32 + 1;
        names.insert(t, name.to_string());
        t
    };
    for (a, b, name) in outline.segments() {
        let t = tag_of(name, &mut tag_names);
        ring_segments.push((a, b, t));
    }
    for r in &outline.rings {
        let closed: Vec<[f64; 2]> = r.points.iter().chain(r.points.first()).copied().collect();
        constrain_polyline(&mut cdt, &closed, &size)?;
    }
    let mut break_segments: Vec<([f64; 2], [f64; 2])> = Vec::new();
    for b in &outline.breaklines {
        constrain_polyline(&mut cdt, b, &size)?;
        break_segments.extend(b.windows(2).map(|w| (w[0], w[1])));
    }
    let exclude = outline.breaklines.is_empty();
    let max_area = area_of(p.size.max_size);
    let angle = AngleLimit::from_deg(p.min_angle_deg.min(30.0));
    let budget = |cdt: &Cdt| MAX_MESH_NODES.saturating_sub(cdt.num_vertices());
    let params = |cdt: &Cdt, area: Option<f64>| {
        let mut q = RefinementParameters::<f64>::new()
            .with_angle_limit(angle)
            .exclude_outer_faces(exclude)
            .with_max_additional_vertices(budget(cdt));
        if let Some(a) = area {
            q = q.with_max_allowed_area(a);
        }
        q
    };
    let too_many =
        || format!("the mesh would need more than {MAX_MESH_NODES} nodes: use a larger size");
    if !cdt.refine(params(&cdt, Some(max_area))).refinement_complete {
        return Err(too_many());
    }
    let mut rounds = 0;
    let mut sizes_met = false;
    while rounds < MAX_ROUNDS {
        let inside = classify(&cdt, &break_segments);
        let mut add = Vec::new();
        for f in cdt.inner_faces() {
            if !inside[f.fix().index()] {
                continue;
            }
            let c = f.center();
            if f.area() > area_of(size(c.x, c.y)) {
                add.push(c);
            }
        }
        if add.is_empty() {
            sizes_met = true;
            break;
        }
        if add.len() > budget(&cdt) {
            return Err(too_many());
        }
        for c in add {
            cdt.insert(c)
                .map_err(|e| format!("cannot insert a point: {e:?}"))?;
        }
        if !cdt.refine(params(&cdt, None)).refinement_complete {
            return Err(too_many());
        }
        rounds += 1;
    }
    let inside = classify(&cdt, &break_segments);
    let mesh = to_host(&cdt, &inside, &ring_segments, tag_names, terrain)?;
    Ok((mesh, MeshStats { rounds, sizes_met }))
}

/// Inserts the polyline `pts` as constraint edges, each segment split into pieces no
/// longer than the smallest target size sampled along it.
fn constrain_polyline(
    cdt: &mut Cdt,
    pts: &[[f64; 2]],
    size: &dyn Fn(f64, f64) -> f64,
) -> Result<(), String> {
    let insert = |cdt: &mut Cdt, q: [f64; 2]| {
        cdt.insert(Point2::new(q[0], q[1])).map_err(|e| {
            format!(
                "the triangulation refuses point ({:?}, {:?}): {e:?}",
                q[0], q[1]
            )
        })
    };
    let Some(&first) = pts.first() else {
        return Ok(());
    };
    let mut prev = insert(cdt, first)?;
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = libm::hypot(b[0] - a[0], b[1] - a[1]);
        let probes = 16;
        let h = (0..=probes)
            .map(|k| {
                let s = k as f64 / probes as f64;
                size(a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1]))
            })
            .fold(f64::INFINITY, f64::min);
        let n = ((len / h).ceil() as usize).clamp(1, MAX_MESH_NODES);
        for k in 1..=n {
            let q = if k == n {
                b
            } else {
                let s = k as f64 / n as f64;
                [a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])]
            };
            let v = insert(cdt, q)?;
            if v != prev {
                if !cdt.can_add_constraint(prev, v) {
                    return Err(format!(
                        "the segment from ({:?}, {:?}) to ({:?}, {:?}) crosses another ring or breakline",
                        a[0], a[1], b[0], b[1]
                    ));
                }
                cdt.add_constraint(prev, v);
            }
            prev = v;
        }
    }
    Ok(())
}

/// Distance from `p` to the segment a–b, m.
fn seg_dist(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    libm::hypot(p[0] - (a[0] + t * dx), p[1] - (a[1] + t * dy))
}

/// Whether the edge with midpoint `m` and length `len` lies on one of `segs`.
fn on_any(m: [f64; 2], len: f64, segs: &[([f64; 2], [f64; 2])]) -> bool {
    segs.iter().any(|(a, b)| seg_dist(m, *a, *b) <= 1e-9 * len)
}

/// Inside flags per inner face (by face index): a flood fill from the outer face that
/// flips at constraint edges that are not on a breakline.
fn classify(cdt: &Cdt, breaks: &[([f64; 2], [f64; 2])]) -> Vec<bool> {
    let n = cdt.num_all_faces();
    let mut state: Vec<Option<bool>> = vec![None; n];
    let flips =
        |e: &spade::handles::DirectedEdgeHandle<'_, Point2<f64>, (), spade::CdtEdge<()>, ()>| {
            if !e.is_constraint_edge() {
                return false;
            }
            if breaks.is_empty() {
                return true;
            }
            let [a, b] = e.positions();
            let m = [0.5 * (a.x + b.x), 0.5 * (a.y + b.y)];
            !on_any(m, libm::hypot(b.x - a.x, b.y - a.y), breaks)
        };
    let mut stack: Vec<(FixedFaceHandle<InnerTag>, bool)> = Vec::new();
    for e in cdt.convex_hull() {
        // `convex_hull` edges have the outer face on their left; the inner face is across.
        if let Some(f) = e.rev().face().as_inner() {
            stack.push((f.fix(), flips(&e.rev())));
        }
    }
    while let Some((f, s)) = stack.pop() {
        let slot = &mut state[f.index()];
        if slot.is_some() {
            continue;
        }
        *slot = Some(s);
        for e in cdt.face(f).adjacent_edges() {
            if let Some(g) = e.rev().face().as_inner() {
                if state[g.fix().index()].is_none() {
                    stack.push((g.fix(), s ^ flips(&e)));
                }
            }
        }
    }
    state.into_iter().map(|s| s.unwrap_or(false)).collect()
}

/// The inside faces as a [`HostMesh`], with boundary tags and z from `terrain`.
fn to_host(
    cdt: &Cdt,
    inside: &[bool],
    ring_segments: &[([f64; 2], [f64; 2], u32)],
    tag_names: BTreeMap<u32, String>,
    terrain: &AscGrid,
) -> Result<HostMesh, String> {
    let mut id: Vec<Option<u32>> = vec![None; cdt.num_vertices()];
    let mut m = HostMesh::default();
    for f in cdt.inner_faces() {
        if !inside[f.fix().index()] {
            continue;
        }
        let mut tri = [0u32; 3];
        for (k, v) in f.vertices().iter().enumerate() {
            let slot = &mut id[v.fix().index()];
            tri[k] = match slot {
                Some(i) => *i,
                None => {
                    let i = m.x.len() as u32;
                    let p = v.position();
                    let z = terrain
                        .sample(p.x, p.y)
                        .map_err(|e| format!("mesh node at ({:?}, {:?}): {e}", p.x, p.y))?;
                    m.x.push(p.x);
                    m.y.push(p.y);
                    m.z.push(z);
                    *slot = Some(i);
                    i
                }
            };
        }
        m.triangles.push(tri);
        for e in f.adjacent_edges() {
            if e.rev()
                .face()
                .as_inner()
                .is_some_and(|g| inside[g.fix().index()])
            {
                continue;
            }
            let [a, b] = e.positions();
            let mid = [0.5 * (a.x + b.x), 0.5 * (a.y + b.y)];
            let tag = ring_segments
                .iter()
                .map(|(s0, s1, t)| (seg_dist(mid, *s0, *s1), *t))
                .fold(
                    (f64::INFINITY, 0),
                    |acc, c| if c.0 < acc.0 { c } else { acc },
                )
                .1;
            let ia = id[e.from().fix().index()];
            let ib = id[e.to().fix().index()];
            if let (Some(ia), Some(ib)) = (ia, ib) {
                m.boundary.push((ia, ib, tag));
            }
        }
    }
    m.tag_names = tag_names;
    Ok(m)
}

/// The options of `debrisflow mesh`.
#[derive(Clone, Debug)]
pub struct MeshCommand {
    /// Outline file (GeoJSON, WKT or CSV).
    pub outline: std::path::PathBuf,
    /// Terrain raster (GeoTIFF or ESRI ASCII).
    pub terrain: std::path::PathBuf,
    /// Gmsh 4.1 file to write.
    pub out: std::path::PathBuf,
    /// Target size.
    pub size: SizeField,
    /// Size raster file, if any.
    pub size_raster: Option<std::path::PathBuf>,
    /// `(segment, name)` tags of the outer ring's segments.
    pub tags: Vec<(usize, String)>,
    /// Name of segments left untagged.
    pub default_tag: String,
    /// Angle asked of the refinement, degrees.
    pub min_angle_deg: f64,
}

/// Runs `debrisflow mesh`: reads, meshes, writes, and returns the report line.
pub fn run_mesh_command(c: &MeshCommand) -> crate::error::Result<String> {
    use crate::error::InputError;
    let t0 = std::time::Instant::now();
    let mut outline = super::outline::read_outline(&c.outline, &c.default_tag)?;
    outline
        .set_segment_tags(&c.tags)
        .map_err(|m| InputError::file(&c.outline, format!("--tag: {m}")))?;
    let terrain = crate::topo::read_raster(&c.terrain)?;
    let mut size = c.size.clone();
    if let Some(p) = &c.size_raster {
        size.size_raster = Some(crate::topo::read_raster(p)?);
    }
    let params = MesherParams {
        size,
        min_angle_deg: c.min_angle_deg,
    };
    let (mesh, stats) =
        mesh_outline(&outline, &terrain, &params).map_err(|m| InputError::file(&c.outline, m))?;
    let q = mesh.quality();
    let text = super::gmsh::write_msh41(&mesh);
    crate::output::write_atomic(&c.out, text.as_bytes())?;
    let tags: Vec<String> = mesh
        .tag_counts()
        .iter()
        .map(|(t, n)| {
            let name = mesh.tag_names.get(t).map_or("?", String::as_str);
            format!("{name} ({t}): {n} edges")
        })
        .collect();
    let area = outline.area();
    Ok(format!(
        "{}: {} nodes, {} triangles, min angle {:.2} deg, max angle {:.2} deg, edges {:.3} .. {:.3} m (mean {:.3} m), area {:.6e} m2 (outline {:.6e} m2, rel. diff {:.1e}), {} refinement rounds{}, {:.2} s\nboundary tags: {}\n",
        c.out.display(),
        mesh.node_count(),
        mesh.triangles.len(),
        q.min_angle_deg,
        q.max_angle_deg,
        q.min_edge,
        q.max_edge,
        q.mean_edge,
        q.area,
        area,
        (q.area - area).abs() / area,
        stats.rounds,
        if stats.sizes_met { "" } else { " (size targets not all met)" },
        t0.elapsed().as_secs_f64(),
        tags.join(", ")
    ))
}
