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
//! a comment.

use super::{field, float_field, HostMesh, Lines};
use crate::error::{read_text, Result};
use std::fmt::Write as _;
use std::path::Path;

/// Reads a Triangle mesh from its `.node`, `.ele` and optional `.poly` files.
pub fn read_triangle(node: &Path, ele: &Path, poly: Option<&Path>) -> Result<HostMesh> {
    let nt = read_text(node)?;
    let et = read_text(ele)?;
    let pt = match poly {
        Some(p) => Some((p, read_text(p)?)),
        None => None,
    };
    parse_triangle(
        (node, &nt),
        (ele, &et),
        pt.as_ref().map(|(p, t)| (*p, t.as_str())),
    )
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
    let (base, markers) = read_vertices(&mut lines, &mut mesh, true)?;
    if !lines.at_end() {
        let l = lines.next("")?.0;
        return Err(lines.err(
            l,
            format!("more vertex records than the count {}", mesh.x.len()),
        ));
    }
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
    let mut ebase = None;
    let mut tri_lines = Vec::with_capacity(count);
    for k in 0..count {
        let (l, t) = el.tokens(&format!("triangle {} of {count}", k + 1))?;
        if t.len() != 1 + npt + nattr {
            return Err(el.err(
                l,
                format!(
                    "expected {} fields (id, {npt} nodes, {nattr} attributes), found {}",
                    1 + npt + nattr,
                    t.len()
                ),
            ));
        }
        let id: i64 = field(&el, l, &t, 0, "a triangle number")?;
        let b = *ebase.get_or_insert(id);
        if id != b + k as i64 {
            return Err(el.err(
                l,
                format!("expected triangle number {}, found {id}", b + k as i64),
            ));
        }
        let mut tri = [0u32; 3];
        for (j, v) in tri.iter_mut().enumerate() {
            let raw: i64 = field(&el, l, &t, 1 + j, "a node number")?;
            let i = raw - base;
            if i < 0 || i as usize >= n {
                return Err(el.err(
                    l,
                    format!(
                        "node number {raw} out of range {base}..{}",
                        base + n as i64 - 1
                    ),
                ));
            }
            *v = i as u32;
        }
        mesh.triangles.push(tri);
        tri_lines.push(l);
    }
    if !el.at_end() {
        let l = el.next("")?.0;
        return Err(el.err(l, format!("more triangle records than the count {count}")));
    }

    let outer: std::collections::BTreeSet<(u32, u32)> = mesh
        .boundary_edges()
        .into_iter()
        .map(|(a, b)| (a.min(b), a.max(b)))
        .collect();
    match poly {
        Some((pp, ptext)) => {
            let mut pl = Lines::new(pp, ptext, Some('#'));
            let mut pm = HostMesh::default();
            let (l0, _) = (pl.last_line(), ());
            let (pbase, _) = read_vertices(&mut pl, &mut pm, false)?;
            let pbase = if pm.x.is_empty() { base } else { pbase };
            if !pm.x.is_empty() && pm.x.len() != n {
                return Err(pl.err(l0, format!("the .poly lists {} vertices but the .node has {n}; use 0 to refer to the .node", pm.x.len())));
            }
            let (l, t) = pl.tokens("the segment header `count n_markers`")?;
            let ns: usize = field(&pl, l, &t, 0, "the number of segments")?;
            let nm: usize = if t.len() > 1 {
                field(&pl, l, &t, 1, "the number of markers (0 or 1)")?
            } else {
                0
            };
            for k in 0..ns {
                let (l, t) = pl.tokens(&format!("segment {} of {ns}", k + 1))?;
                if t.len() != 3 + nm {
                    return Err(pl.err(
                        l,
                        format!(
                            "expected {} fields (id, a, b{}), found {}",
                            3 + nm,
                            if nm > 0 { ", marker" } else { "" },
                            t.len()
                        ),
                    ));
                }
                let mut ab = [0u32; 2];
                for (j, v) in ab.iter_mut().enumerate() {
                    let raw: i64 = field(&pl, l, &t, 1 + j, "a vertex number")?;
                    let i = raw - pbase;
                    if i < 0 || i as usize >= n {
                        return Err(pl.err(
                            l,
                            format!(
                                "vertex number {raw} out of range {pbase}..{}",
                                pbase + n as i64 - 1
                            ),
                        ));
                    }
                    *v = i as u32;
                }
                let marker: i64 = if nm > 0 {
                    field(&pl, l, &t, 3, "a boundary marker")?
                } else {
                    0
                };
                if marker < 0 || marker > u32::MAX as i64 {
                    return Err(pl.err(
                        l,
                        format!("boundary marker {marker} must be a non-negative integer"),
                    ));
                }
                if marker > 0 {
                    let key = (ab[0].min(ab[1]), ab[0].max(ab[1]));
                    if !outer.contains(&key) {
                        return Err(pl.err(
                            l,
                            format!(
                                "segment {}-{} is not an edge on the mesh boundary",
                                ab[0] as i64 + pbase,
                                ab[1] as i64 + pbase
                            ),
                        ));
                    }
                    mesh.boundary.push((ab[0], ab[1], marker as u32));
                }
            }
            // Holes and regional attributes follow; they do not concern the mesh read here.
        }
        None => {
            if let Some(mk) = markers {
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
                mesh.boundary = edges;
            }
        }
    }
    mesh.validate_at(ele.0, &tri_lines, &[])?;
    Ok(mesh)
}

/// Reads a vertex list (`.node`, or the first part of a `.poly`). Returns the numbering
/// base and the markers (when the file has them).
fn read_vertices(
    lines: &mut Lines<'_>,
    mesh: &mut HostMesh,
    required: bool,
) -> Result<(i64, Option<Vec<u32>>)> {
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
    let mut base = 0i64;
    let mut markers = (nmark == 1).then(Vec::new);
    for k in 0..count {
        let (l, t) = lines.tokens(&format!("vertex {} of {count}", k + 1))?;
        let want = 3 + nattr + nmark;
        if t.len() != want {
            return Err(lines.err(l, format!("expected {want} fields (id, x, y, {nattr} attributes, {nmark} markers), found {}", t.len())));
        }
        let id: i64 = field(lines, l, &t, 0, "a vertex number")?;
        if k == 0 {
            if id != 0 && id != 1 {
                return Err(lines.err(l, format!("numbering must start at 0 or 1, found {id}")));
            }
            base = id;
        } else if id != base + k as i64 {
            return Err(lines.err(
                l,
                format!("expected vertex number {}, found {id}", base + k as i64),
            ));
        }
        mesh.x.push(float_field(lines, l, &t, 1, "x coordinate")?);
        mesh.y.push(float_field(lines, l, &t, 2, "y coordinate")?);
        mesh.z.push(if nattr > 0 {
            float_field(lines, l, &t, 3, "attribute (bed elevation z)")?
        } else {
            0.0
        });
        if let Some(m) = markers.as_mut() {
            let v: i64 = field(lines, l, &t, 3 + nattr, "a boundary marker")?;
            if v < 0 || v > u32::MAX as i64 {
                return Err(lines.err(
                    l,
                    format!("boundary marker {v} must be a non-negative integer"),
                ));
            }
            m.push(v as u32);
        }
    }
    Ok((base, markers))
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
