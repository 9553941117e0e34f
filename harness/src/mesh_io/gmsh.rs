//! Gmsh `.msh` ASCII reader (formats 2.2 and 4.1) and writers.
//!
//! What is read: nodes (x, y, z; z is taken as the bed elevation, m), 3-node triangles
//! (element type 2) as the mesh, 2-node lines (type 1) that carry a physical tag as
//! tagged boundary edges, and `$PhysicalNames` of dimension 1 as the tag names. Points
//! (type 15) are ignored; any other element type is an error. Lines with no physical tag
//! are ignored. In 4.1 a curve with several physical tags gives its edges the first.
//! Nodes that no triangle uses (geometry points) are dropped; the rest keep the order of
//! their Gmsh tags. Unknown sections (`$Comments`, `$NodeData`, …) are skipped.

use super::{field, float_field, HostMesh, Lines};
use crate::error::{read_text, InputError, Result};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// What the two format versions have in common once parsed.
#[derive(Default)]
struct Raw {
    nodes: BTreeMap<u64, (f64, f64, f64, usize)>,
    triangles: Vec<([u64; 3], usize)>,
    lines: Vec<([u64; 2], u32, usize)>,
    names: BTreeMap<u32, String>,
}

/// Reads a Gmsh ASCII mesh, version 2.2 or 4.1.
pub fn read_msh(path: &Path) -> Result<HostMesh> {
    let text = read_text(path)?;
    parse_msh(path, &text)
}

/// Parses the text of a Gmsh ASCII mesh; `path` names it in errors.
pub fn parse_msh(path: &Path, text: &str) -> Result<HostMesh> {
    let mut lines = Lines::new(path, text, None);
    let mut raw = Raw::default();
    let mut version: Option<u32> = None;
    let mut seen_nodes = false;
    let mut seen_elements = false;
    let mut entities: BTreeMap<(u32, i64), Vec<i64>> = BTreeMap::new();
    while !lines.at_end() {
        let (ln, head) = lines.next("a section header")?;
        if !head.starts_with('$') {
            return Err(lines.err(
                ln,
                format!("expected a section header like `$Nodes`, found `{head}`"),
            ));
        }
        let name = &head[1..];
        match name {
            "MeshFormat" => {
                let (l2, t) = lines.tokens("the format line `4.1 0 8`")?;
                let v: f64 = field(&lines, l2, &t, 0, "a format version")?;
                let ftype: u32 = field(&lines, l2, &t, 1, "a file type (0 = ASCII)")?;
                if ftype != 0 {
                    return Err(
                        lines.err(l2, "binary .msh is not supported: save the mesh as ASCII")
                    );
                }
                version = Some(if (v - 2.2).abs() < 1e-9 {
                    2
                } else if (v - 4.1).abs() < 1e-9 {
                    4
                } else {
                    return Err(lines.err(
                        l2,
                        format!("unsupported .msh version {v}: expected 2.2 or 4.1"),
                    ));
                });
                end(&mut lines, name)?;
            }
            "PhysicalNames" => {
                let (l2, t) = lines.tokens("the number of physical names")?;
                let n: usize = field(&lines, l2, &t, 0, "the number of physical names")?;
                for _ in 0..n {
                    let (l3, rec) = lines.next("a physical name `dim tag \"name\"`")?;
                    if rec.starts_with('$') {
                        return Err(lines.err(
                            l3,
                            format!("expected {n} physical names, the section ends early"),
                        ));
                    }
                    let t: Vec<&str> = rec.splitn(3, char::is_whitespace).collect();
                    let dim: u32 = field(&lines, l3, &t, 0, "a dimension")?;
                    let tag: u32 = field(&lines, l3, &t, 1, "a physical tag")?;
                    let nm = t.get(2).map(|s| s.trim().trim_matches('"')).unwrap_or("");
                    if nm.is_empty() {
                        return Err(lines.err(l3, "expected a quoted physical name"));
                    }
                    if dim == 1 {
                        raw.names.insert(tag, nm.to_string());
                    }
                }
                end(&mut lines, name)?;
            }
            "Entities" => {
                entities = read_entities(&mut lines)?;
                end(&mut lines, name)?;
            }
            "Nodes" => {
                match version {
                    Some(2) => read_nodes_22(&mut lines, &mut raw)?,
                    Some(_) => read_nodes_41(&mut lines, &mut raw)?,
                    None => return Err(lines.err(ln, "`$Nodes` before `$MeshFormat`")),
                }
                end(&mut lines, name)?;
                seen_nodes = true;
            }
            "Elements" => {
                match version {
                    Some(2) => read_elements_22(&mut lines, &mut raw)?,
                    Some(_) => read_elements_41(&mut lines, &mut raw, &entities)?,
                    None => return Err(lines.err(ln, "`$Elements` before `$MeshFormat`")),
                }
                end(&mut lines, name)?;
                seen_elements = true;
            }
            _ if name.starts_with("End") => {
                return Err(lines.err(ln, format!("unexpected `{head}`")));
            }
            _ => {
                // Unknown section: skip to its end marker.
                let want = format!("$End{name}");
                loop {
                    let (_, l) = lines.next(&format!("`{want}`"))?;
                    if l == want {
                        break;
                    }
                }
            }
        }
    }
    if version.is_none() {
        return Err(InputError::file(
            path,
            "not a Gmsh mesh: no `$MeshFormat` section",
        ));
    }
    if !seen_nodes || !seen_elements {
        return Err(InputError::file(
            path,
            "expected `$Nodes` and `$Elements` sections",
        ));
    }
    assemble(path, raw)
}

fn end(lines: &mut Lines<'_>, name: &str) -> Result<()> {
    let want = format!("$End{name}");
    let (ln, l) = lines.next(&format!("`{want}`"))?;
    if l == want {
        Ok(())
    } else {
        Err(lines.err(
            ln,
            format!("expected `{want}` (is a count wrong?), found `{l}`"),
        ))
    }
}

fn check_not_header(lines: &Lines<'_>, ln: usize, toks: &[&str], what: &str) -> Result<()> {
    match toks.first() {
        Some(t) if t.starts_with('$') => Err(lines.err(
            ln,
            format!("section ends early: expected {what} (the count in the section header is larger than the records)"),
        )),
        _ => Ok(()),
    }
}

fn read_nodes_22(lines: &mut Lines<'_>, raw: &mut Raw) -> Result<()> {
    let (l, t) = lines.tokens("the number of nodes")?;
    let n: usize = field(lines, l, &t, 0, "the number of nodes")?;
    for _ in 0..n {
        let (l, t) = lines.tokens("a node `id x y z`")?;
        check_not_header(lines, l, &t, "a node `id x y z`")?;
        if t.len() != 4 {
            return Err(lines.err(
                l,
                format!(
                    "expected a node `id x y z` (4 fields), found {} fields",
                    t.len()
                ),
            ));
        }
        let id: u64 = field(lines, l, &t, 0, "a node id")?;
        let x = float_field(lines, l, &t, 1, "x coordinate")?;
        let y = float_field(lines, l, &t, 2, "y coordinate")?;
        let z = float_field(lines, l, &t, 3, "z coordinate")?;
        if raw.nodes.insert(id, (x, y, z, l)).is_some() {
            return Err(lines.err(l, format!("node id {id} defined twice")));
        }
    }
    Ok(())
}

fn read_nodes_41(lines: &mut Lines<'_>, raw: &mut Raw) -> Result<()> {
    let (l, t) = lines.tokens("`numEntityBlocks numNodes minNodeTag maxNodeTag`")?;
    let blocks: usize = field(lines, l, &t, 0, "the number of entity blocks")?;
    let total: usize = field(lines, l, &t, 1, "the number of nodes")?;
    let mut count = 0usize;
    for _ in 0..blocks {
        let (l, t) = lines.tokens("a node block header `dim tag parametric count`")?;
        check_not_header(lines, l, &t, "a node block header")?;
        let parametric: u32 = field(lines, l, &t, 2, "the parametric flag (0 or 1)")?;
        let n: usize = field(lines, l, &t, 3, "the number of nodes in the block")?;
        if t.len() != 4 {
            return Err(lines.err(l, "expected a node block header `dim tag parametric count`"));
        }
        let mut ids = Vec::with_capacity(n);
        for _ in 0..n {
            let (l, t) = lines.tokens("a node tag")?;
            check_not_header(lines, l, &t, "a node tag")?;
            if t.len() != 1 {
                return Err(lines.err(
                    l,
                    format!("expected one node tag, found {} fields", t.len()),
                ));
            }
            ids.push(field::<u64>(lines, l, &t, 0, "a node tag")?);
        }
        // Parametric nodes carry u (v) after x y z; only x y z are read.
        let _ = parametric;
        let want = 3;
        for id in ids {
            let (l, t) = lines.tokens("node coordinates `x y z`")?;
            check_not_header(lines, l, &t, "node coordinates `x y z`")?;
            if t.len() < want {
                return Err(lines.err(
                    l,
                    format!(
                        "expected node coordinates `x y z`, found {} fields",
                        t.len()
                    ),
                ));
            }
            let x = float_field(lines, l, &t, 0, "x coordinate")?;
            let y = float_field(lines, l, &t, 1, "y coordinate")?;
            let z = float_field(lines, l, &t, 2, "z coordinate")?;
            if raw.nodes.insert(id, (x, y, z, l)).is_some() {
                return Err(lines.err(l, format!("node tag {id} defined twice")));
            }
            count += 1;
        }
    }
    if count != total {
        return Err(lines.err(
            l,
            format!("header says {total} nodes, the blocks hold {count}"),
        ));
    }
    Ok(())
}

/// Nodes of the element types this reader knows; `None` for unsupported ones.
fn element_nodes(ty: u32) -> Option<usize> {
    match ty {
        1 => Some(2),
        2 => Some(3),
        15 => Some(1),
        _ => None,
    }
}

fn unsupported(lines: &Lines<'_>, l: usize, ty: u32) -> InputError {
    lines.err(
        l,
        format!("unsupported element type {ty}: expected 2-node lines (1), 3-node triangles (2) or points (15)"),
    )
}

fn read_elements_22(lines: &mut Lines<'_>, raw: &mut Raw) -> Result<()> {
    let (l, t) = lines.tokens("the number of elements")?;
    let n: usize = field(lines, l, &t, 0, "the number of elements")?;
    for _ in 0..n {
        let (l, t) = lines.tokens("an element `id type ntags tags… nodes…`")?;
        check_not_header(lines, l, &t, "an element")?;
        let ty: u32 = field(lines, l, &t, 1, "an element type")?;
        let ntags: usize = field(lines, l, &t, 2, "the number of tags")?;
        let nn = element_nodes(ty).ok_or_else(|| unsupported(lines, l, ty))?;
        if t.len() != 3 + ntags + nn {
            return Err(lines.err(
                l,
                format!(
                    "expected {} fields for an element of type {ty} with {ntags} tags, found {}",
                    3 + ntags + nn,
                    t.len()
                ),
            ));
        }
        let phys: u32 = if ntags > 0 {
            field(lines, l, &t, 3, "a physical tag")?
        } else {
            0
        };
        let mut nodes = [0u64; 3];
        for (k, v) in nodes.iter_mut().enumerate().take(nn) {
            *v = field(lines, l, &t, 3 + ntags + k, "a node id")?;
        }
        match ty {
            1 if phys > 0 => raw.lines.push(([nodes[0], nodes[1]], phys, l)),
            2 => raw.triangles.push((nodes, l)),
            _ => {}
        }
    }
    Ok(())
}

fn read_entities(lines: &mut Lines<'_>) -> Result<BTreeMap<(u32, i64), Vec<i64>>> {
    let (l, t) = lines.tokens("`numPoints numCurves numSurfaces numVolumes`")?;
    let mut map = BTreeMap::new();
    let mut counts = [0usize; 4];
    for (d, c) in counts.iter_mut().enumerate() {
        *c = field(lines, l, &t, d, "an entity count")?;
    }
    for (dim, &n) in counts.iter().enumerate() {
        for _ in 0..n {
            let (l, t) = lines.tokens("an entity record")?;
            check_not_header(lines, l, &t, "an entity record")?;
            let tag: i64 = field(lines, l, &t, 0, "an entity tag")?;
            let k = if dim == 0 { 4 } else { 7 };
            let np: usize = field(lines, l, &t, k, "the number of physical tags")?;
            let mut phys = Vec::with_capacity(np);
            for j in 0..np {
                phys.push(field::<i64>(lines, l, &t, k + 1 + j, "a physical tag")?);
            }
            map.insert((dim as u32, tag), phys);
        }
    }
    Ok(map)
}

fn read_elements_41(
    lines: &mut Lines<'_>,
    raw: &mut Raw,
    entities: &BTreeMap<(u32, i64), Vec<i64>>,
) -> Result<()> {
    let (l0, t) = lines.tokens("`numEntityBlocks numElements minTag maxTag`")?;
    let blocks: usize = field(lines, l0, &t, 0, "the number of entity blocks")?;
    let total: usize = field(lines, l0, &t, 1, "the number of elements")?;
    let mut count = 0usize;
    for _ in 0..blocks {
        let (l, t) = lines.tokens("an element block header `dim tag type count`")?;
        check_not_header(lines, l, &t, "an element block header")?;
        if t.len() != 4 {
            return Err(lines.err(l, "expected an element block header `dim tag type count`"));
        }
        let dim: u32 = field(lines, l, &t, 0, "an entity dimension")?;
        let etag: i64 = field(lines, l, &t, 1, "an entity tag")?;
        let ty: u32 = field(lines, l, &t, 2, "an element type")?;
        let n: usize = field(lines, l, &t, 3, "the number of elements in the block")?;
        let nn = element_nodes(ty).ok_or_else(|| unsupported(lines, l, ty))?;
        let phys = if ty == 1 {
            match entities.get(&(dim, etag)) {
                Some(p) => p.first().copied().unwrap_or(0),
                None if entities.is_empty() => 0,
                None => {
                    return Err(lines.err(
                        l,
                        format!("element block on curve {etag}, which `$Entities` does not define"),
                    ))
                }
            }
        } else {
            0
        };
        if phys < 0 || phys > u32::MAX as i64 {
            return Err(lines.err(
                l,
                format!("physical tag {phys} of curve {etag} is out of range"),
            ));
        }
        for _ in 0..n {
            let (l, t) = lines.tokens("an element `id nodes…`")?;
            check_not_header(lines, l, &t, "an element")?;
            if t.len() != 1 + nn {
                return Err(lines.err(
                    l,
                    format!(
                        "expected {} fields for an element of type {ty}, found {}",
                        1 + nn,
                        t.len()
                    ),
                ));
            }
            let mut nodes = [0u64; 3];
            for (k, v) in nodes.iter_mut().enumerate().take(nn) {
                *v = field(lines, l, &t, 1 + k, "a node tag")?;
            }
            match ty {
                1 if phys > 0 => raw.lines.push(([nodes[0], nodes[1]], phys as u32, l)),
                2 => raw.triangles.push((nodes, l)),
                _ => {}
            }
            count += 1;
        }
    }
    if count != total {
        return Err(lines.err(
            l0,
            format!("header says {total} elements, the blocks hold {count}"),
        ));
    }
    Ok(())
}

/// Compacts the nodes to those used by triangles and builds the [`HostMesh`].
fn assemble(path: &Path, raw: Raw) -> Result<HostMesh> {
    if raw.triangles.is_empty() {
        return Err(InputError::file(
            path,
            "no 3-node triangles (element type 2) in `$Elements`",
        ));
    }
    let mut index: BTreeMap<u64, u32> = BTreeMap::new();
    for (tri, l) in &raw.triangles {
        for id in tri {
            if !raw.nodes.contains_key(id) {
                return Err(InputError::line(
                    path,
                    *l,
                    format!("triangle uses node {id}, which `$Nodes` does not define"),
                ));
            }
            index.insert(*id, 0);
        }
    }
    let mut mesh = HostMesh::default();
    for (k, (id, slot)) in index.iter_mut().enumerate() {
        *slot = k as u32;
        let (x, y, z, _) = raw.nodes[id];
        mesh.x.push(x);
        mesh.y.push(y);
        mesh.z.push(z);
    }
    for (tri, _) in &raw.triangles {
        mesh.triangles.push(tri.map(|id| index[&id]));
    }
    for (nodes, tag, l) in &raw.lines {
        let a = index.get(&nodes[0]);
        let b = index.get(&nodes[1]);
        match (a, b) {
            (Some(&a), Some(&b)) => mesh.boundary.push((a, b, *tag)),
            _ => {
                return Err(InputError::line(
                    path,
                    *l,
                    format!(
                        "boundary line ({}, {}) uses a node that no triangle uses",
                        nodes[0], nodes[1]
                    ),
                ))
            }
        }
    }
    mesh.tag_names = raw.names;
    let tri_lines: Vec<usize> = raw.triangles.iter().map(|t| t.1).collect();
    let edge_lines: Vec<usize> = raw.lines.iter().map(|e| e.2).collect();
    mesh.validate_at(path, &tri_lines, &edge_lines)?;
    Ok(mesh)
}

/// Writes `mesh` as Gmsh ASCII 2.2 (triangles and tagged boundary lines, physical names).
pub fn write_msh22(mesh: &HostMesh) -> String {
    let mut s = String::from("$MeshFormat\n2.2 0 8\n$EndMeshFormat\n");
    write_names(&mut s, mesh);
    let _ = writeln!(s, "$Nodes\n{}", mesh.x.len());
    for i in 0..mesh.x.len() {
        let _ = writeln!(
            s,
            "{} {:?} {:?} {:?}",
            i + 1,
            mesh.x[i],
            mesh.y[i],
            mesh.z[i]
        );
    }
    let _ = writeln!(
        s,
        "$EndNodes\n$Elements\n{}",
        mesh.boundary.len() + mesh.triangles.len()
    );
    let mut id = 1;
    for &(a, b, tag) in &mesh.boundary {
        let _ = writeln!(s, "{id} 1 2 {tag} {tag} {} {}", a + 1, b + 1);
        id += 1;
    }
    for t in &mesh.triangles {
        let _ = writeln!(s, "{id} 2 2 1 1 {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1);
        id += 1;
    }
    s.push_str("$EndElements\n");
    s
}

fn write_names(s: &mut String, mesh: &HostMesh) {
    if !mesh.tag_names.is_empty() {
        let _ = writeln!(s, "$PhysicalNames\n{}", mesh.tag_names.len());
        for (t, n) in &mesh.tag_names {
            let _ = writeln!(s, "1 {t} \"{n}\"");
        }
        s.push_str("$EndPhysicalNames\n");
    }
}

/// Writes `mesh` as Gmsh ASCII 4.1: one surface entity holding every node and triangle,
/// one curve entity per boundary tag (with that physical tag).
pub fn write_msh41(mesh: &HostMesh) -> String {
    let mut s = String::from("$MeshFormat\n4.1 0 8\n$EndMeshFormat\n");
    write_names(&mut s, mesh);
    let tags: Vec<u32> = mesh.tag_counts().keys().copied().collect();
    let (x0, y0, x1, y1) = mesh.bbox();
    let _ = writeln!(s, "$Entities\n0 {} 1 0", tags.len());
    for (k, t) in tags.iter().enumerate() {
        let _ = writeln!(s, "{} {x0:?} {y0:?} 0 {x1:?} {y1:?} 0 1 {t} 0", k + 1);
    }
    let _ = writeln!(s, "1 {x0:?} {y0:?} 0 {x1:?} {y1:?} 0 0 0\n$EndEntities");
    let n = mesh.x.len();
    let _ = writeln!(s, "$Nodes\n1 {n} 1 {n}\n2 1 0 {n}");
    for i in 0..n {
        let _ = writeln!(s, "{}", i + 1);
    }
    for i in 0..n {
        let _ = writeln!(s, "{:?} {:?} {:?}", mesh.x[i], mesh.y[i], mesh.z[i]);
    }
    let ne = mesh.boundary.len() + mesh.triangles.len();
    let _ = writeln!(s, "$EndNodes\n$Elements\n{} {ne} 1 {ne}", tags.len() + 1);
    let mut id = 1;
    for (k, t) in tags.iter().enumerate() {
        let edges: Vec<_> = mesh.boundary.iter().filter(|e| e.2 == *t).collect();
        let _ = writeln!(s, "1 {} 1 {}", k + 1, edges.len());
        for e in edges {
            let _ = writeln!(s, "{id} {} {}", e.0 + 1, e.1 + 1);
            id += 1;
        }
    }
    let _ = writeln!(s, "2 1 2 {}", mesh.triangles.len());
    for t in &mesh.triangles {
        let _ = writeln!(s, "{id} {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1);
        id += 1;
    }
    s.push_str("$EndElements\n");
    s
}
