//! Gmsh `.msh` ASCII reader (formats 2.2 and 4.1) and writers.
//!
//! What is read: nodes (x, y, z; z is taken as the bed elevation, m), 3-node triangles
//! (element type 2) as the mesh, 2-node lines (type 1) that carry a physical tag as
//! tagged boundary edges, and `$PhysicalNames` of dimension 1 as the tag names. Points
//! (type 15) are ignored; any other element type is an error. Lines with no physical tag
//! are ignored. In 4.1 a curve with several physical tags gives its edges the first.
//! Nodes that no triangle uses (geometry points) are dropped; the rest keep the order of
//! their Gmsh tags. Unknown sections (`$Comments`, `$NodeData`, …) are skipped.
//!
//! Every count in the file is checked before it is looped over or allocated for: at
//! most [`MAX_MESH_RECORDS`], and no more records than the rest of the file can hold.

use super::{field, float_field, HostMesh, Lines, MeshSource, MAX_MESH_RECORDS};
use crate::error::{InputError, Result};
use crate::input_file::{quote, read_bounded, try_push, try_reserve, MAX_INPUT_BYTES};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// A node as read: Gmsh tag, x, y, z (m) and its line.
#[derive(Clone, Copy)]
struct RawNode {
    id: u64,
    x: f64,
    y: f64,
    z: f64,
    line: usize,
}

/// What the two format versions have in common once parsed.
#[derive(Default)]
struct Raw {
    /// Sorted by tag once a `$Nodes` section is read.
    nodes: Vec<RawNode>,
    triangles: Vec<([u64; 3], usize)>,
    lines: Vec<([u64; 2], u32, usize)>,
    names: BTreeMap<u32, String>,
}

/// Reads a Gmsh ASCII mesh, version 2.2 or 4.1.
pub fn read_msh(path: &Path) -> Result<HostMesh> {
    let text = read_bounded(path, MAX_INPUT_BYTES)?;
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
    let mut sections = 0usize;
    while !lines.at_end() {
        let (ln, head) = lines.next("a section header")?;
        if !head.starts_with('$') {
            if sections == 0 {
                return Err(lines.err(ln, "not a Gmsh mesh: expected `$MeshFormat` first"));
            }
            let first = head.split_whitespace().next().unwrap_or("");
            return Err(lines.err(
                ln,
                format!(
                    "expected a section header like `$Nodes`, found `{}`",
                    quote(first)
                ),
            ));
        }
        sections += 1;
        let name = &head[1..];
        match name {
            "MeshFormat" => {
                version = Some(read_format(&mut lines)?);
                end(&mut lines, name)?;
            }
            "PhysicalNames" => {
                read_names(&mut lines, &mut raw)?;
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
                sort_nodes(&lines, &mut raw, version == Some(2))?;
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
                return Err(lines.err(ln, format!("unexpected `{}`", quote(head))));
            }
            _ => {
                // Unknown section: skip to its end marker.
                let want = format!("$End{name}");
                loop {
                    let (_, l) = lines.next(&format!("`{}`", quote(&want)))?;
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

/// The format line: 2 for version 2.2, 4 for 4.1.
fn read_format(lines: &mut Lines<'_>) -> Result<u32> {
    let (l2, t) = lines.tokens("the format line `4.1 0 8`")?;
    let v: f64 = field(lines, l2, &t, 0, "a format version")?;
    let ftype: u32 = field(lines, l2, &t, 1, "a file type (0 = ASCII)")?;
    if ftype != 0 {
        return Err(lines.err(l2, "binary .msh is not supported: save the mesh as ASCII"));
    }
    if (v - 2.2).abs() < 1e-9 {
        Ok(2)
    } else if (v - 4.1).abs() < 1e-9 {
        Ok(4)
    } else {
        Err(lines.err(
            l2,
            format!("unsupported .msh version {v:?}: expected 2.2 or 4.1"),
        ))
    }
}

fn read_names(lines: &mut Lines<'_>, raw: &mut Raw) -> Result<()> {
    let (l2, t) = lines.tokens("the number of physical names")?;
    let n: usize = field(lines, l2, &t, 0, "the number of physical names")?;
    lines.check_count(l2, n, 3, MAX_MESH_RECORDS, "physical names")?;
    for _ in 0..n {
        let (l3, rec) = lines.next("a physical name `dim tag \"name\"`")?;
        if rec.starts_with('$') {
            return Err(lines.err(
                l3,
                format!("expected {n} physical names, the section ends early"),
            ));
        }
        let t: Vec<&str> = rec.splitn(3, char::is_whitespace).collect();
        let dim: u32 = field(lines, l3, &t, 0, "a dimension")?;
        let tag: u32 = field(lines, l3, &t, 1, "a physical tag")?;
        let nm = t.get(2).map(|s| s.trim().trim_matches('"')).unwrap_or("");
        if nm.is_empty() {
            return Err(lines.err(l3, "expected a quoted physical name"));
        }
        if dim == 1 {
            raw.names.insert(tag, nm.to_string());
        }
    }
    Ok(())
}

fn end(lines: &mut Lines<'_>, name: &str) -> Result<()> {
    let want = format!("$End{name}");
    let (ln, l) = lines.next(&format!("`{want}`"))?;
    if l == want {
        Ok(())
    } else {
        Err(lines.err(
            ln,
            format!(
                "expected `{want}` (is a count wrong?), found `{}`",
                quote(l)
            ),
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

/// Sorts the nodes by tag and rejects a tag defined twice, naming the line of its
/// second definition (the first such line in the file).
fn sort_nodes(lines: &Lines<'_>, raw: &mut Raw, v22: bool) -> Result<()> {
    raw.nodes.sort_unstable_by_key(|n| (n.id, n.line));
    let twice = raw
        .nodes
        .windows(2)
        .filter(|w| w[0].id == w[1].id)
        .map(|w| w[1])
        .min_by_key(|n| n.line);
    match twice {
        Some(n) => Err(lines.err(
            n.line,
            format!(
                "node {} {} defined twice",
                if v22 { "id" } else { "tag" },
                n.id
            ),
        )),
        None => Ok(()),
    }
}

fn read_nodes_22(lines: &mut Lines<'_>, raw: &mut Raw) -> Result<()> {
    let (l, t) = lines.tokens("the number of nodes")?;
    let n: usize = field(lines, l, &t, 0, "the number of nodes")?;
    let room = lines.check_count(l, n, 4, MAX_MESH_RECORDS, "nodes")?;
    try_reserve(&mut raw.nodes, room, lines.file())?;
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
        try_push(
            &mut raw.nodes,
            RawNode {
                id,
                x,
                y,
                z,
                line: l,
            },
            lines.file(),
        )?;
    }
    Ok(())
}

fn read_nodes_41(lines: &mut Lines<'_>, raw: &mut Raw) -> Result<()> {
    let (l, t) = lines.tokens("`numEntityBlocks numNodes minNodeTag maxNodeTag`")?;
    let blocks: usize = field(lines, l, &t, 0, "the number of entity blocks")?;
    let total: usize = field(lines, l, &t, 1, "the number of nodes")?;
    let room = lines.check_count(l, total, 4, MAX_MESH_RECORDS, "nodes")?;
    lines.check_count(l, blocks, 4, MAX_MESH_RECORDS, "node blocks")?;
    try_reserve(&mut raw.nodes, room, lines.file())?;
    let mut count = 0usize;
    for _ in 0..blocks {
        let (l, t) = lines.tokens("a node block header `dim tag parametric count`")?;
        check_not_header(lines, l, &t, "a node block header")?;
        // Parametric nodes carry u (v) after x y z; only x y z are read.
        let _parametric: u32 = field(lines, l, &t, 2, "the parametric flag (0 or 1)")?;
        let n: usize = field(lines, l, &t, 3, "the number of nodes in the block")?;
        if t.len() != 4 {
            return Err(lines.err(l, "expected a node block header `dim tag parametric count`"));
        }
        if n > total - count {
            return Err(lines.err(
                l,
                format!("the blocks hold more nodes than the {total} of the section header"),
            ));
        }
        let room = lines.check_count(l, n, 4, MAX_MESH_RECORDS, "nodes in the block")?;
        let mut ids: Vec<(u64, usize)> = Vec::new();
        try_reserve(&mut ids, room, lines.file())?;
        for _ in 0..n {
            let (l, t) = lines.tokens("a node tag")?;
            check_not_header(lines, l, &t, "a node tag")?;
            if t.len() != 1 {
                return Err(lines.err(
                    l,
                    format!("expected one node tag, found {} fields", t.len()),
                ));
            }
            let id = field::<u64>(lines, l, &t, 0, "a node tag")?;
            try_push(&mut ids, (id, l), lines.file())?;
        }
        for (id, _) in ids {
            let (l, t) = lines.tokens("node coordinates `x y z`")?;
            check_not_header(lines, l, &t, "node coordinates `x y z`")?;
            if t.len() < 3 {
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
            try_push(
                &mut raw.nodes,
                RawNode {
                    id,
                    x,
                    y,
                    z,
                    line: l,
                },
                lines.file(),
            )?;
        }
        count += n;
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

/// Keeps an element: a triangle, or a line with a physical tag.
fn keep(
    lines: &Lines<'_>,
    raw: &mut Raw,
    ty: u32,
    nodes: [u64; 3],
    phys: u32,
    l: usize,
) -> Result<()> {
    match ty {
        1 if phys > 0 => try_push(
            &mut raw.lines,
            ([nodes[0], nodes[1]], phys, l),
            lines.file(),
        ),
        2 => try_push(&mut raw.triangles, (nodes, l), lines.file()),
        _ => Ok(()),
    }
}

fn read_elements_22(lines: &mut Lines<'_>, raw: &mut Raw) -> Result<()> {
    let (l, t) = lines.tokens("the number of elements")?;
    let n: usize = field(lines, l, &t, 0, "the number of elements")?;
    lines.check_count(l, n, 4, MAX_MESH_RECORDS, "elements")?;
    for _ in 0..n {
        let (l, t) = lines.tokens("an element `id type ntags tags… nodes…`")?;
        check_not_header(lines, l, &t, "an element")?;
        let ty: u32 = field(lines, l, &t, 1, "an element type")?;
        let ntags: usize = field(lines, l, &t, 2, "the number of tags")?;
        let nn = element_nodes(ty).ok_or_else(|| unsupported(lines, l, ty))?;
        let want = ntags.saturating_add(3 + nn);
        if t.len() != want {
            return Err(lines.err(
                l,
                format!(
                    "expected {want} fields for an element of type {ty} with {ntags} tags, found {}",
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
        keep(lines, raw, ty, nodes, phys, l)?;
    }
    Ok(())
}

/// Fields of an entity record before its number of physical tags: the tag and its
/// bounding point (3) or box (6).
fn entity_head(dim: usize) -> usize {
    if dim == 0 {
        4
    } else {
        7
    }
}

fn read_entities(lines: &mut Lines<'_>) -> Result<BTreeMap<(u32, i64), Vec<i64>>> {
    let (l, t) = lines.tokens("`numPoints numCurves numSurfaces numVolumes`")?;
    let mut map = BTreeMap::new();
    let mut counts = [0usize; 4];
    for (d, c) in counts.iter_mut().enumerate() {
        *c = field(lines, l, &t, d, "an entity count")?;
        lines.check_count(l, *c, 5, MAX_MESH_RECORDS, "entities")?;
    }
    for (dim, &n) in counts.iter().enumerate() {
        for _ in 0..n {
            let (l, t) = lines.tokens("an entity record")?;
            check_not_header(lines, l, &t, "an entity record")?;
            let tag: i64 = field(lines, l, &t, 0, "an entity tag")?;
            let k = entity_head(dim);
            let np: usize = field(lines, l, &t, k, "the number of physical tags")?;
            if np > t.len() - (k + 1) {
                return Err(lines.err(
                    l,
                    format!(
                        "expected {np} physical tags after field {}, the line has {} fields",
                        k + 1,
                        t.len()
                    ),
                ));
            }
            let phys = (0..np)
                .map(|j| field::<i64>(lines, l, &t, k + 1 + j, "a physical tag"))
                .collect::<Result<Vec<i64>>>()?;
            map.insert((dim as u32, tag), phys);
        }
    }
    Ok(map)
}

/// The physical tag of the lines of element block `(dim, etag)` of type `ty`.
fn block_tag(
    lines: &Lines<'_>,
    l: usize,
    entities: &BTreeMap<(u32, i64), Vec<i64>>,
    (dim, etag, ty): (u32, i64, u32),
) -> Result<u32> {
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
    u32::try_from(phys).map_err(|_| {
        lines.err(
            l,
            format!("physical tag {phys} of curve {etag} is out of range"),
        )
    })
}

fn read_elements_41(
    lines: &mut Lines<'_>,
    raw: &mut Raw,
    entities: &BTreeMap<(u32, i64), Vec<i64>>,
) -> Result<()> {
    let (l0, t) = lines.tokens("`numEntityBlocks numElements minTag maxTag`")?;
    let blocks: usize = field(lines, l0, &t, 0, "the number of entity blocks")?;
    let total: usize = field(lines, l0, &t, 1, "the number of elements")?;
    lines.check_count(l0, total, 2, MAX_MESH_RECORDS, "elements")?;
    lines.check_count(l0, blocks, 4, MAX_MESH_RECORDS, "element blocks")?;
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
        if n > total - count {
            return Err(lines.err(
                l,
                format!("the blocks hold more elements than the {total} of the section header"),
            ));
        }
        lines.check_count(l, n, 1 + nn, MAX_MESH_RECORDS, "elements in the block")?;
        let phys = block_tag(lines, l, entities, (dim, etag, ty))?;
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
            keep(lines, raw, ty, nodes, phys, l)?;
        }
        count += n;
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
    let find = |id: u64| raw.nodes.binary_search_by_key(&id, |n| n.id).ok();
    // The mesh index of each read node, u32::MAX while no triangle uses it.
    let mut slot: Vec<u32> = Vec::new();
    try_reserve(&mut slot, raw.nodes.len(), path)?;
    slot.resize(raw.nodes.len(), u32::MAX);
    for (tri, l) in &raw.triangles {
        for &id in tri {
            let k = find(id).ok_or_else(|| {
                InputError::line(
                    path,
                    *l,
                    format!("triangle uses node {id}, which `$Nodes` does not define"),
                )
            })?;
            slot[k] = 0;
        }
    }
    let mut mesh = HostMesh::default();
    let mut node_lines = Vec::new();
    let mut next = 0u32;
    for (k, n) in raw.nodes.iter().enumerate() {
        if slot[k] == u32::MAX {
            continue;
        }
        slot[k] = next;
        next += 1;
        mesh.x.push(n.x);
        mesh.y.push(n.y);
        mesh.z.push(n.z);
        node_lines.push(n.line);
    }
    let index = |id: u64| find(id).map(|k| slot[k]).filter(|&s| s != u32::MAX);
    try_reserve(&mut mesh.triangles, raw.triangles.len(), path)?;
    for (tri, _) in &raw.triangles {
        mesh.triangles
            .push(tri.map(|id| index(id).unwrap_or(u32::MAX)));
    }
    for (nodes, tag, l) in &raw.lines {
        match (index(nodes[0]), index(nodes[1])) {
            (Some(a), Some(b)) => mesh.boundary.push((a, b, *tag)),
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
    mesh.validate_from(&MeshSource {
        node_file: path,
        node_lines: &node_lines,
        tri_file: path,
        tri_lines: &tri_lines,
        edge_file: path,
        edge_lines: &edge_lines,
    })?;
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
