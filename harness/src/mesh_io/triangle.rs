//! Triangle (J. R. Shewchuk) `.node` / `.ele` / `.poly` reader and writer.
//!
//! - `.node`: `count 2 n_attributes n_markers`, then `id x y [attributes] [marker]`. The
//!   first attribute, when present, is taken as the bed elevation z (m); otherwise z = 0.
//! - `.ele`: `count nodes_per_triangle(3 or 6) n_attributes`, then `id a b c …`; only the
//!   three corners are used.
//! - `.poly` (optional): its segments `id a b [marker]` with a non-zero marker become
//!   tagged boundary edges. A `.poly` whose vertex count is 0 uses the `.node` vertices;
//!   one that lists vertices must list the same number as the `.node`.
//! - Without a `.poly`, a boundary edge whose two nodes carry the same non-zero marker
//!   gets that marker as its tag; at a corner between two markers the larger marker wins
//!   (give a `.poly` to control corners).
//!
//! Numbering may start at 0 or 1 (the first record decides, as in Triangle). `#` starts
//! a comment. Every count is checked before it is looped over or allocated for: at most
//! [`MAX_MESH_RECORDS`], and no more records than the rest of the file can hold.

use super::{field, float_field, HostMesh, Lines, MeshSource, MAX_MESH_RECORDS};
use crate::error::Result;
use crate::input_file::{read_bounded, try_push, try_reserve, MAX_INPUT_BYTES};
use std::fmt::Write as _;
use std::path::Path;

/// Reads a Triangle mesh from its `.node`, `.ele` and optional `.poly` files.
pub fn read_triangle(node: &Path, ele: &Path, poly: Option<&Path>) -> Result<HostMesh> {
    let nt = read_bounded(node, MAX_INPUT_BYTES)?;
    let et = read_bounded(ele, MAX_INPUT_BYTES)?;
    let pt = match poly {
        Some(p) => Some((p, read_bounded(p, MAX_INPUT_BYTES)?)),
        None => None,
    };
    parse_triangle(
        (node, &nt),
        (ele, &et),
        pt.as_ref().map(|(p, t)| (*p, t.as_str())),
    )
}

/// The vertex list of a `.node` (or `.poly`) file.
struct Vertices {
    /// Number of the first vertex (0 or 1).
    base: i64,
    /// Boundary marker of each vertex, when the file has them.
    markers: Option<Vec<u32>>,
    /// Line of each vertex.
    lines: Vec<usize>,
}

/// Parses the texts of `.node`, `.ele` and optional `.poly` files (each with its path,
/// which names it in errors).
pub fn parse_triangle(
    node: (&Path, &str),
    ele: (&Path, &str),
    poly: Option<(&Path, &str)>,
) -> Result<HostMesh> {
    let mut mesh = HostMesh::default();
    let mut lines = Lines::new(node.0, node.1, Some('#'));
    let vertices = read_vertices(&mut lines, &mut mesh, true)?;
    if !lines.at_end() {
        let l = lines.next("")?.0;
        return Err(lines.err(
            l,
            format!("more vertex records than the count {}", mesh.x.len()),
        ));
    }
    let tri_lines = read_triangles(ele, &mut mesh, vertices.base)?;
    let mut edge_lines = Vec::new();
    match poly {
        Some(p) => edge_lines = read_segments(p, &mut mesh, vertices.base)?,
        None => {
            if let Some(mk) = &vertices.markers {
                mesh.boundary = marker_tags(&mesh, mk);
            }
        }
    }
    mesh.validate_from(&MeshSource {
        node_file: node.0,
        node_lines: &vertices.lines,
        tri_file: ele.0,
        tri_lines: &tri_lines,
        edge_file: poly.map_or(ele.0, |p| p.0),
        edge_lines: &edge_lines,
    })?;
    Ok(mesh)
}

/// The mesh index of vertex number `raw` of a file numbered from `base`, if in range.
fn vertex_index(raw: i64, base: i64, n: usize) -> Option<u32> {
    raw.checked_sub(base)
        .filter(|&i| i >= 0 && (i as u64) < n as u64)
        .map(|i| i as u32)
}

/// Reads the `.ele` triangles into `mesh`; returns the line of each.
fn read_triangles(ele: (&Path, &str), mesh: &mut HostMesh, base: i64) -> Result<Vec<usize>> {
    let n = mesh.x.len();
    let mut el = Lines::new(ele.0, ele.1, Some('#'));
    let (l, t) = el.tokens("the header `count nodes_per_triangle n_attributes`")?;
    let count: usize = field(&el, l, &t, 0, "the number of triangles")?;
    let npt: usize = field(&el, l, &t, 1, "the nodes per triangle (3 or 6)")?;
    let nattr: usize = if t.len() > 2 {
        field(&el, l, &t, 2, "the number of attributes")?
    } else {
        0
    };
    if npt != 3 && npt != 6 {
        return Err(el.err(
            l,
            format!("expected 3 or 6 nodes per triangle, found {npt}"),
        ));
    }
    let want = nattr.saturating_add(1 + npt);
    let room = el.check_count(l, count, want, MAX_MESH_RECORDS, "triangles")?;
    try_reserve(&mut mesh.triangles, room, ele.0)?;
    let mut tri_lines = Vec::new();
    try_reserve(&mut tri_lines, room, ele.0)?;
    let mut ebase = None;
    for k in 0..count {
        let (l, t) = el.tokens(&format!("triangle {} of {count}", k + 1))?;
        if t.len() != want {
            return Err(el.err(
                l,
                format!(
                    "expected {want} fields (id, {npt} nodes, {nattr} attributes), found {}",
                    t.len()
                ),
            ));
        }
        let id: i64 = field(&el, l, &t, 0, "a triangle number")?;
        let b = *ebase.get_or_insert(id);
        if b.checked_add(k as i64) != Some(id) {
            return Err(el.err(
                l,
                format!(
                    "expected triangle number {}, found {id}",
                    b as i128 + k as i128
                ),
            ));
        }
        let mut tri = [0u32; 3];
        for (j, v) in tri.iter_mut().enumerate() {
            let raw: i64 = field(&el, l, &t, 1 + j, "a node number")?;
            *v = vertex_index(raw, base, n).ok_or_else(|| {
                el.err(
                    l,
                    format!(
                        "node number {raw} out of range {base}..{}",
                        base + n as i64 - 1
                    ),
                )
            })?;
        }
        try_push(&mut mesh.triangles, tri, ele.0)?;
        try_push(&mut tri_lines, l, ele.0)?;
    }
    if !el.at_end() {
        let l = el.next("")?.0;
        return Err(el.err(l, format!("more triangle records than the count {count}")));
    }
    Ok(tri_lines)
}

/// Reads the segments of a `.poly` into `mesh.boundary` (those with a non-zero marker);
/// returns the line of each boundary edge kept.
fn read_segments(poly: (&Path, &str), mesh: &mut HostMesh, base: i64) -> Result<Vec<usize>> {
    let n = mesh.x.len();
    let outer: Vec<(u32, u32)> = {
        let mut e: Vec<(u32, u32)> = mesh
            .boundary_edges()
            .into_iter()
            .map(|(a, b)| (a.min(b), a.max(b)))
            .collect();
        e.sort_unstable();
        e
    };
    let mut pl = Lines::new(poly.0, poly.1, Some('#'));
    let mut pm = HostMesh::default();
    let l0 = pl.last_line();
    let pv = read_vertices(&mut pl, &mut pm, false)?;
    let pbase = if pm.x.is_empty() { base } else { pv.base };
    if !pm.x.is_empty() && pm.x.len() != n {
        return Err(pl.err(
            l0,
            format!(
                "the .poly lists {} vertices but the .node has {n}; use 0 to refer to the .node",
                pm.x.len()
            ),
        ));
    }
    let (l, t) = pl.tokens("the segment header `count n_markers`")?;
    let ns: usize = field(&pl, l, &t, 0, "the number of segments")?;
    let nm: usize = if t.len() > 1 {
        field(&pl, l, &t, 1, "the number of markers (0 or 1)")?
    } else {
        0
    };
    let want = nm.saturating_add(3);
    pl.check_count(l, ns, want, MAX_MESH_RECORDS, "segments")?;
    let mut edge_lines = Vec::new();
    for k in 0..ns {
        let (l, t) = pl.tokens(&format!("segment {} of {ns}", k + 1))?;
        if t.len() != want {
            return Err(pl.err(
                l,
                format!(
                    "expected {want} fields (id, a, b{}), found {}",
                    if nm > 0 { ", marker" } else { "" },
                    t.len()
                ),
            ));
        }
        let mut ab = [0u32; 2];
        for (j, v) in ab.iter_mut().enumerate() {
            let raw: i64 = field(&pl, l, &t, 1 + j, "a vertex number")?;
            *v = vertex_index(raw, pbase, n).ok_or_else(|| {
                pl.err(
                    l,
                    format!(
                        "vertex number {raw} out of range {pbase}..{}",
                        pbase + n as i64 - 1
                    ),
                )
            })?;
        }
        let marker: i64 = if nm > 0 {
            field(&pl, l, &t, 3, "a boundary marker")?
        } else {
            0
        };
        let Ok(marker) = u32::try_from(marker) else {
            return Err(pl.err(
                l,
                format!("boundary marker {marker} must be a non-negative integer"),
            ));
        };
        if marker > 0 {
            let key = (ab[0].min(ab[1]), ab[0].max(ab[1]));
            if outer.binary_search(&key).is_err() {
                return Err(pl.err(
                    l,
                    format!(
                        "segment {}-{} is not an edge on the mesh boundary",
                        ab[0] as i64 + pbase,
                        ab[1] as i64 + pbase
                    ),
                ));
            }
            mesh.boundary.push((ab[0], ab[1], marker));
            edge_lines.push(l);
        }
    }
    // Holes and regional attributes follow; they do not concern the mesh read here.
    Ok(edge_lines)
}

/// Tags from vertex markers: a boundary edge whose two nodes carry the same non-zero
/// marker gets it; at a corner between two markers, the larger.
fn marker_tags(mesh: &HostMesh, mk: &[u32]) -> Vec<(u32, u32, u32)> {
    let mut edges = Vec::new();
    for (a, b) in mesh.boundary_edges() {
        let (ma, mb) = (mk[a as usize], mk[b as usize]);
        let tag = if ma == mb {
            ma
        } else if ma > 0 && mb > 0 {
            ma.max(mb)
        } else {
            0
        };
        if tag > 0 {
            edges.push((a, b, tag));
        }
    }
    edges
}

/// Reads a vertex list (`.node`, or the first part of a `.poly`) into `mesh`.
fn read_vertices(lines: &mut Lines<'_>, mesh: &mut HostMesh, required: bool) -> Result<Vertices> {
    let (l, t) = lines.tokens("the header `count 2 n_attributes n_markers`")?;
    let count: usize = field(lines, l, &t, 0, "the number of vertices")?;
    let dim: usize = if t.len() > 1 {
        field(lines, l, &t, 1, "the dimension (2)")?
    } else {
        2
    };
    let nattr: usize = if t.len() > 2 {
        field(lines, l, &t, 2, "the number of attributes")?
    } else {
        0
    };
    let nmark: usize = if t.len() > 3 {
        field(lines, l, &t, 3, "the number of markers (0 or 1)")?
    } else {
        0
    };
    if dim != 2 {
        return Err(lines.err(l, format!("expected dimension 2, found {dim}")));
    }
    if nmark > 1 {
        return Err(lines.err(
            l,
            format!("expected 0 or 1 boundary markers, found {nmark}"),
        ));
    }
    if required && count < 3 {
        return Err(lines.err(l, format!("expected at least 3 vertices, found {count}")));
    }
    let want = nattr.saturating_add(3 + nmark);
    let room = lines.check_count(l, count, want, MAX_MESH_RECORDS, "vertices")?;
    for v in [&mut mesh.x, &mut mesh.y, &mut mesh.z] {
        try_reserve(v, room, lines.file())?;
    }
    let mut out = Vertices {
        base: 0,
        markers: (nmark == 1).then(Vec::new),
        lines: Vec::new(),
    };
    try_reserve(&mut out.lines, room, lines.file())?;
    if let Some(m) = out.markers.as_mut() {
        try_reserve(m, room, lines.file())?;
    }
    for k in 0..count {
        let (l, t) = lines.tokens(&format!("vertex {} of {count}", k + 1))?;
        if t.len() != want {
            return Err(lines.err(l, format!("expected {want} fields (id, x, y, {nattr} attributes, {nmark} markers), found {}", t.len())));
        }
        let id: i64 = field(lines, l, &t, 0, "a vertex number")?;
        if k == 0 {
            if id != 0 && id != 1 {
                return Err(lines.err(l, format!("numbering must start at 0 or 1, found {id}")));
            }
            out.base = id;
        } else if id != out.base + k as i64 {
            return Err(lines.err(
                l,
                format!("expected vertex number {}, found {id}", out.base + k as i64),
            ));
        }
        let file = lines.file();
        try_push(
            &mut mesh.x,
            float_field(lines, l, &t, 1, "x coordinate")?,
            file,
        )?;
        try_push(
            &mut mesh.y,
            float_field(lines, l, &t, 2, "y coordinate")?,
            file,
        )?;
        let z = if nattr > 0 {
            float_field(lines, l, &t, 3, "attribute (bed elevation z)")?
        } else {
            0.0
        };
        try_push(&mut mesh.z, z, file)?;
        if let Some(m) = out.markers.as_mut() {
            let v: i64 = field(lines, l, &t, 3 + nattr, "a boundary marker")?;
            let Ok(v) = u32::try_from(v) else {
                return Err(lines.err(
                    l,
                    format!("boundary marker {v} must be a non-negative integer"),
                ));
            };
            try_push(m, v, lines.file())?;
        }
        try_push(&mut out.lines, l, lines.file())?;
    }
    Ok(out)
}

/// Writes `mesh` as Triangle `(.node, .ele, .poly)` texts, numbering from 1, with z as
/// the one vertex attribute and the boundary tags as segment markers.
pub fn write_triangle(mesh: &HostMesh) -> (String, String, String) {
    let mut node = String::new();
    let _ = writeln!(node, "{} 2 1 0", mesh.x.len());
    for i in 0..mesh.x.len() {
        let _ = writeln!(
            node,
            "{} {:?} {:?} {:?}",
            i + 1,
            mesh.x[i],
            mesh.y[i],
            mesh.z[i]
        );
    }
    let mut ele = String::new();
    let _ = writeln!(ele, "{} 3 0", mesh.triangles.len());
    for (k, t) in mesh.triangles.iter().enumerate() {
        let _ = writeln!(ele, "{} {} {} {}", k + 1, t[0] + 1, t[1] + 1, t[2] + 1);
    }
    let mut poly = String::from("0 2 0 0\n");
    let _ = writeln!(poly, "{} 1", mesh.boundary.len());
    for (k, e) in mesh.boundary.iter().enumerate() {
        let _ = writeln!(poly, "{} {} {} {}", k + 1, e.0 + 1, e.1 + 1, e.2);
    }
    poly.push_str("0\n");
    (node, ele, poly)
}
