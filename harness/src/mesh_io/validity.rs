//! What makes a [`HostMesh`] valid, checked once after reading or generating it.
//!
//! Record checks: equal node array lengths, finite coordinates, at least one triangle,
//! node indices in range and distinct within a triangle, no zero-area triangle
//! (clockwise ones are reoriented), every node used, every tagged boundary edge an edge
//! of exactly one triangle.
//!
//! Sheet checks (the mesh covers each point of the plane at most once):
//! - no two nodes at the same (x, y): duplicate nodes stack copies or cut slits;
//! - no edge shared by more than two triangles, and the two triangles of an interior
//!   edge on opposite sides of it;
//! - the corner angles around an interior node sum to 360° and around a boundary node
//!   to at most 360° (a fan that winds twice around its node is rejected);
//! - no two boundary edges cross;
//! - no part of the mesh (triangles connected through nodes) lies inside another.
//!
//! Together these reject every overlap: the first three make the mesh a sheet around
//! each node and edge, and two sheets that overlap either cross at their boundaries or
//! one holds the other. Each check sorts or buckets, O(n log n) for a mesh of n
//! triangles (the last two bucket boundary edges or triangles on a grid, and compare
//! only those that share a cell).
//!
//! Errors name the source file and the line of the node or triangle at fault when the
//! reader gave them ([`MeshSource`]), else the record's index.

use super::{HostMesh, PointLocator};
use crate::error::{InputError, Result};
use crate::input_file::try_reserve;
use std::path::Path;

/// Tolerance on the sum of corner angles around a node, rad: far above round-off
/// (1e-13 for a thousand corners), far below the 2π of a second turn.
const ANGLE_SUM_TOL: f64 = 1e-6;

/// Barycentric margin for "strictly inside" in the containment check, as a fraction of
/// the weight: a point on a triangle's edge (two parts touching) is not inside.
const INSIDE_TOL: f64 = 1e-9;

/// Where the records of a mesh come from, so that errors point at a file and line.
/// Empty line slices mean "unknown": errors then name the record's index.
#[derive(Clone, Copy, Debug)]
pub struct MeshSource<'a> {
    /// The file of the nodes.
    pub node_file: &'a Path,
    /// The line of each node.
    pub node_lines: &'a [usize],
    /// The file of the triangles.
    pub tri_file: &'a Path,
    /// The line of each triangle.
    pub tri_lines: &'a [usize],
    /// The file of the tagged boundary edges.
    pub edge_file: &'a Path,
    /// The line of each tagged boundary edge.
    pub edge_lines: &'a [usize],
}

impl<'a> MeshSource<'a> {
    /// Every record in `file`, lines unknown.
    pub fn file(file: &'a Path) -> Self {
        MeshSource {
            node_file: file,
            node_lines: &[],
            tri_file: file,
            tri_lines: &[],
            edge_file: file,
            edge_lines: &[],
        }
    }

    fn at(file: &Path, lines: &[usize], k: usize, item: String, msg: String) -> InputError {
        match lines.get(k) {
            Some(&l) => InputError::line(file, l, format!("{item}: {msg}")),
            None => InputError::item(file, item, msg),
        }
    }

    fn node(&self, i: usize, msg: String) -> InputError {
        Self::at(self.node_file, self.node_lines, i, format!("node {i}"), msg)
    }

    fn tri(&self, t: usize, msg: String) -> InputError {
        Self::at(
            self.tri_file,
            self.tri_lines,
            t,
            format!("triangle {t}"),
            msg,
        )
    }

    fn edge(&self, k: usize, tag: u32, msg: String) -> InputError {
        let item = format!("boundary edge {k} (tag {tag})");
        Self::at(self.edge_file, self.edge_lines, k, item, msg)
    }
}

/// One side of an edge: the edge's nodes as the triangle runs them, and the triangle.
#[derive(Clone, Copy)]
struct HalfEdge {
    lo: u32,
    hi: u32,
    /// True when the triangle runs the edge from `lo` to `hi`.
    forward: bool,
    tri: u32,
}

/// Checks `mesh` (see the module doc) and reorients its clockwise triangles.
pub fn validate(mesh: &mut HostMesh, src: &MeshSource<'_>) -> Result<()> {
    check_records(mesh, src)?;
    check_duplicate_nodes(mesh, src)?;
    let boundary = check_edges(mesh, src)?;
    check_tagged_edges(mesh, src, &boundary)?;
    check_angle_sums(mesh, src, &boundary)?;
    check_boundary_crossings(mesh, src, &boundary)?;
    check_parts(mesh, src)
}

fn check_records(mesh: &mut HostMesh, src: &MeshSource<'_>) -> Result<()> {
    let n = mesh.x.len();
    if mesh.y.len() != n || mesh.z.len() != n {
        return Err(InputError::file(
            src.node_file,
            "node arrays x, y, z have different lengths",
        ));
    }
    // A valid triangle needs three distinct nodes, checked below.
    if mesh.triangles.is_empty() {
        return Err(InputError::file(
            src.tri_file,
            format!(
                "expected a mesh with at least 3 nodes and 1 triangle, found {} nodes and {} triangles",
                n,
                mesh.triangles.len()
            ),
        ));
    }
    for i in 0..n {
        let (x, y, z) = (mesh.x[i], mesh.y[i], mesh.z[i]);
        if !(x.is_finite() && y.is_finite() && z.is_finite()) {
            return Err(src.node(
                i,
                format!("coordinates must be finite, found ({x:?}, {y:?}, {z:?})"),
            ));
        }
    }
    let mut used = vec![false; n];
    for t in 0..mesh.triangles.len() {
        let tri = mesh.triangles[t];
        for &v in &tri {
            if v as usize >= n {
                return Err(src.tri(
                    t,
                    format!("node index {v} out of range (mesh has {n} nodes)"),
                ));
            }
            used[v as usize] = true;
        }
        if tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2] {
            return Err(src.tri(t, format!("repeated node in {tri:?}")));
        }
        let a = mesh.signed_area(t);
        let scale = mesh
            .edge_len(tri[0], tri[1])
            .max(mesh.edge_len(tri[1], tri[2]));
        if !(a.abs() > 1e-12 * scale * scale) {
            return Err(src.tri(t, format!("degenerate (area {a:?} m^2)")));
        }
        if a < 0.0 {
            mesh.triangles[t].swap(1, 2);
        }
    }
    if let Some(i) = used.iter().position(|u| !u) {
        return Err(src.node(i, "not used by any triangle".into()));
    }
    Ok(())
}

fn check_duplicate_nodes(mesh: &HostMesh, src: &MeshSource<'_>) -> Result<()> {
    let n = mesh.x.len();
    let mut order: Vec<u32> = Vec::new();
    try_reserve(&mut order, n, src.node_file)?;
    order.extend(0..n as u32);
    let key = |i: u32| (mesh.x[i as usize], mesh.y[i as usize]);
    order.sort_unstable_by(|&a, &b| {
        let (ka, kb) = (key(a), key(b));
        ka.0.total_cmp(&kb.0)
            .then(ka.1.total_cmp(&kb.1))
            .then(a.cmp(&b))
    });
    // Of all coincident pairs, name the node that comes latest in a run, earliest overall.
    let mut worst: Option<(u32, u32)> = None;
    for w in order.windows(2) {
        let (a, b) = (key(w[0]), key(w[1]));
        if a.0 == b.0 && a.1 == b.1 && worst.is_none_or(|(_, j)| w[1] < j) {
            worst = Some((w[0], w[1]));
        }
    }
    match worst {
        Some((i, j)) => Err(src.node(
            j as usize,
            format!(
                "has the same coordinates ({:?}, {:?}) as node {i}: duplicate nodes stack copies of the mesh or cut a slit in it",
                mesh.x[j as usize], mesh.y[j as usize]
            ),
        )),
        None => Ok(()),
    }
}

/// The edges of every triangle, sorted by node pair then triangle, in `h` (which has
/// room for them).
fn fill_half_edges(mesh: &HostMesh, h: &mut Vec<HalfEdge>) {
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            h.push(HalfEdge {
                lo: a.min(b),
                hi: a.max(b),
                forward: a < b,
                tri: t as u32,
            });
        }
    }
    h.sort_unstable_by_key(|e| (e.lo, e.hi, e.tri));
}

/// [`fill_half_edges`] into a new vector, reserved fallibly.
fn half_edges(mesh: &HostMesh, file: &Path) -> Result<Vec<HalfEdge>> {
    let mut h = Vec::new();
    try_reserve(&mut h, 3 * mesh.triangles.len(), file)?;
    fill_half_edges(mesh, &mut h);
    Ok(h)
}

/// Boundary edges `(a, b, triangle)` of a triangle list, oriented as their triangle
/// runs them, sorted by node pair.
pub(super) fn boundary_of(mesh: &HostMesh) -> Vec<(u32, u32, u32)> {
    let mut h = Vec::with_capacity(3 * mesh.triangles.len());
    fill_half_edges(mesh, &mut h);
    runs(&h)
        .filter(|r| r.len() == 1)
        .map(|r| oriented(&r[0]))
        .collect()
}

fn oriented(e: &HalfEdge) -> (u32, u32, u32) {
    if e.forward {
        (e.lo, e.hi, e.tri)
    } else {
        (e.hi, e.lo, e.tri)
    }
}

fn runs(h: &[HalfEdge]) -> impl Iterator<Item = &[HalfEdge]> {
    h.chunk_by(|a, b| a.lo == b.lo && a.hi == b.hi)
}

/// Edge manifoldness and orientation; returns the boundary edges (see [`boundary_of`]).
fn check_edges(mesh: &HostMesh, src: &MeshSource<'_>) -> Result<Vec<(u32, u32, u32)>> {
    let h = half_edges(mesh, src.tri_file)?;
    // Of all faults, the one whose offending triangle comes first in the file.
    let mut worst: Option<(u32, String)> = None;
    let mut boundary = Vec::new();
    for r in runs(&h) {
        let fault = match r.len() {
            1 => {
                boundary.push(oriented(&r[0]));
                None
            }
            2 if r[0].forward == r[1].forward => Some((
                r[1].tri,
                format!(
                    "overlaps triangle {}: both lie on the same side of their shared edge (nodes {}, {})",
                    r[0].tri, r[0].lo, r[0].hi
                ),
            )),
            2 => None,
            k => Some((
                r[2].tri,
                format!(
                    "its edge (nodes {}, {}) is shared by {k} triangles ({}, {}, {}{}): at most two may share an edge",
                    r[0].lo,
                    r[0].hi,
                    r[0].tri,
                    r[1].tri,
                    r[2].tri,
                    if k > 3 { ", …" } else { "" }
                ),
            )),
        };
        if let Some((t, msg)) = fault {
            if worst.as_ref().is_none_or(|w| t < w.0) {
                worst = Some((t, msg));
            }
        }
    }
    match worst {
        Some((t, msg)) => Err(src.tri(t as usize, msg)),
        None => Ok(boundary),
    }
}

fn check_tagged_edges(
    mesh: &HostMesh,
    src: &MeshSource<'_>,
    boundary: &[(u32, u32, u32)],
) -> Result<()> {
    let n = mesh.x.len();
    for (k, &(a, b, tag)) in mesh.boundary.iter().enumerate() {
        if a as usize >= n || b as usize >= n {
            return Err(src.edge(
                k,
                tag,
                format!("node index out of range in ({a}, {b}), mesh has {n} nodes"),
            ));
        }
        let key = (a.min(b), a.max(b));
        let found = boundary
            .binary_search_by_key(&key, |e| (e.0.min(e.1), e.0.max(e.1)))
            .is_ok();
        if !found {
            return Err(src.edge(
                k,
                tag,
                format!("nodes ({a}, {b}) are not an edge on the mesh boundary"),
            ));
        }
    }
    Ok(())
}

/// Corner angle of triangle `tri` at its local node `k`, rad.
fn corner_angle(mesh: &HostMesh, tri: [u32; 3], k: usize) -> f64 {
    let p = |i: u32| (mesh.x[i as usize], mesh.y[i as usize]);
    let (o, a, b) = (p(tri[k]), p(tri[(k + 1) % 3]), p(tri[(k + 2) % 3]));
    let (ux, uy, vx, vy) = (a.0 - o.0, a.1 - o.1, b.0 - o.0, b.1 - o.1);
    libm::atan2((ux * vy - uy * vx).abs(), ux * vx + uy * vy)
}

fn check_angle_sums(
    mesh: &HostMesh,
    src: &MeshSource<'_>,
    boundary: &[(u32, u32, u32)],
) -> Result<()> {
    let n = mesh.x.len();
    let mut sum = vec![0.0f64; n];
    for tri in &mesh.triangles {
        for k in 0..3 {
            sum[tri[k] as usize] += corner_angle(mesh, *tri, k);
        }
    }
    let mut on_boundary = vec![false; n];
    for &(a, b, _) in boundary {
        on_boundary[a as usize] = true;
        on_boundary[b as usize] = true;
    }
    let full = std::f64::consts::TAU;
    for i in 0..n {
        let bad = if on_boundary[i] {
            sum[i] > full + ANGLE_SUM_TOL
        } else {
            (sum[i] - full).abs() > ANGLE_SUM_TOL
        };
        if bad {
            return Err(src.node(
                i,
                format!(
                    "the triangles around it overlap: their corner angles there sum to {:.6} degrees, {} 360",
                    sum[i].to_degrees(),
                    if on_boundary[i] { "more than" } else { "not" }
                ),
            ));
        }
    }
    Ok(())
}

/// Twice the signed area of (a, b, c): positive when c is left of a→b.
fn orient(a: (f64, f64), b: (f64, f64), c: (f64, f64)) -> f64 {
    (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0)
}

/// Most grid cells along the longer side of the mesh in the crossing check.
const CROSSING_GRID_MAX: f64 = 4096.0;

fn check_boundary_crossings(
    mesh: &HostMesh,
    src: &MeshSource<'_>,
    boundary: &[(u32, u32, u32)],
) -> Result<()> {
    if boundary.len() < 4 {
        return Ok(());
    }
    // Bucket the edges on a grid of about the mean edge length (not finer than
    // 1/4096 of the mesh), then test the pairs that share a cell.
    let p = |i: u32| (mesh.x[i as usize], mesh.y[i as usize]);
    let (x0, y0, x1, y1) = mesh.bbox();
    let mean = boundary
        .iter()
        .map(|e| {
            let (a, b) = (p(e.0), p(e.1));
            (b.0 - a.0).hypot(b.1 - a.1)
        })
        .sum::<f64>()
        / boundary.len() as f64;
    let cell = mean.max((x1 - x0).max(y1 - y0) / CROSSING_GRID_MAX);
    let ix = |v: f64, o: f64| ((v - o) / cell) as u64;
    let mut keys: Vec<(u64, u32)> = Vec::new();
    for (k, e) in boundary.iter().enumerate() {
        let (a, b) = (p(e.0), p(e.1));
        let (i0, i1) = (ix(a.0.min(b.0), x0), ix(a.0.max(b.0), x0));
        let (j0, j1) = (ix(a.1.min(b.1), y0), ix(a.1.max(b.1), y0));
        try_reserve(
            &mut keys,
            ((i1 - i0 + 1) * (j1 - j0 + 1)) as usize,
            src.tri_file,
        )?;
        for j in j0..=j1 {
            for i in i0..=i1 {
                keys.push(((j << 32) | i, k as u32));
            }
        }
    }
    keys.sort_unstable();
    // Of all crossings, the one whose later triangle comes first in the file.
    let mut worst: Option<(u32, u32, u32)> = None;
    for run in keys.chunk_by(|a, b| a.0 == b.0) {
        for (m, &(_, ke)) in run.iter().enumerate() {
            for &(_, kf) in &run[m + 1..] {
                let (e, f) = (boundary[ke as usize], boundary[kf as usize]);
                if e.0 == f.0 || e.0 == f.1 || e.1 == f.0 || e.1 == f.1 {
                    continue;
                }
                let (a, b, c, d) = (p(e.0), p(e.1), p(f.0), p(f.1));
                let crosses = orient(a, b, c) * orient(a, b, d) < 0.0
                    && orient(c, d, a) * orient(c, d, b) < 0.0;
                let (late, early) = if e.2 > f.2 { (ke, kf) } else { (kf, ke) };
                let t = boundary[late as usize].2;
                if crosses && worst.is_none_or(|w| t < w.0) {
                    worst = Some((t, late, early));
                }
            }
        }
    }
    match worst {
        Some((t, late, early)) => {
            let (l, e) = (boundary[late as usize], boundary[early as usize]);
            Err(src.tri(
                t as usize,
                format!(
                    "the mesh overlaps itself: its boundary edge (nodes {}, {}) crosses boundary edge (nodes {}, {}) of triangle {}",
                    l.0, l.1, e.0, e.1, e.2
                ),
            ))
        }
        None => Ok(()),
    }
}

/// Union-find root with path halving.
fn root(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        parent[i as usize] = parent[parent[i as usize] as usize];
        i = parent[i as usize];
    }
    i
}

fn check_parts(mesh: &HostMesh, src: &MeshSource<'_>) -> Result<()> {
    let nt = mesh.triangles.len();
    let mut parent: Vec<u32> = (0..nt as u32).collect();
    let mut first = vec![u32::MAX; mesh.x.len()];
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for &v in tri {
            let f = first[v as usize];
            if f == u32::MAX {
                first[v as usize] = t as u32;
            } else {
                let (a, b) = (root(&mut parent, f), root(&mut parent, t as u32));
                parent[a.max(b) as usize] = a.min(b);
            }
        }
    }
    // The lowest triangle of each part represents it (a root is its part's minimum).
    let part: Vec<u32> = (0..nt as u32).map(|t| root(&mut parent, t)).collect();
    let reps: Vec<u32> = (0..nt as u32).filter(|&t| part[t as usize] == t).collect();
    if reps.len() < 2 {
        return Ok(());
    }
    let loc = PointLocator::new(mesh);
    for &r in &reps {
        let tri = mesh.triangles[r as usize];
        let cx = tri.iter().map(|&i| mesh.x[i as usize]).sum::<f64>() / 3.0;
        let cy = tri.iter().map(|&i| mesh.y[i as usize]).sum::<f64>() / 3.0;
        for &t in loc.candidates(cx, cy) {
            if part[t as usize] == r {
                continue;
            }
            let w = mesh.barycentric(t as usize, cx, cy);
            if w.iter().all(|&wi| wi > INSIDE_TOL) {
                return Err(src.tri(
                    r as usize,
                    format!(
                        "the mesh overlaps itself: this triangle's part of the mesh lies inside triangle {t} of another part"
                    ),
                ));
            }
        }
    }
    Ok(())
}
