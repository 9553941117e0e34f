//! Node and element renumbering: the order in which the kernel stores a mesh read from a
//! file.
//!
//! The solver's element loops gather the three nodes of each element and scatter back to
//! them, so its speed depends on how close in memory the nodes of consecutive elements
//! are. A mesh generator's numbering can be anything (Gmsh numbers the nodes of curves,
//! surfaces and refinements in turn; a shuffled file is an extreme case): the harness
//! renumbers before the kernel's mesh is built.
//!
//! - [`Renumbering::Rcm`]: reverse Cuthill–McKee on the node graph (two nodes are
//!   neighbours when they share an element). Each connected component starts from a
//!   pseudo-peripheral node (the lowest-degree node of the deepest breadth-first level,
//!   repeated while the depth grows); a breadth-first sweep numbers the unvisited
//!   neighbours of each node by increasing degree, and the whole order is reversed. It
//!   keeps the bandwidth (largest index difference across an element) small.
//! - [`Renumbering::Hilbert`]: nodes sorted along a Hilbert curve through the bounding
//!   box (2¹⁶ cells a side), a space-filling order that keeps nearby nodes near in
//!   memory whatever the mesh's shape.
//! - [`Renumbering::None`]: the file's order.
//!
//! Elements are then sorted by their lowest new node index, then by their other two new
//! node indices in increasing order, then by their original index: every tie is broken by
//! a number, never by hash order, so the result depends on the mesh alone. A triangle
//! keeps its nodes in their original rotation (its orientation is unchanged).
//!
//! The scene keeps the mesh in the file's numbering; only the kernel sees the renumbered
//! copy ([`Numbering::kernel_mesh`]), and the run maps the kernel's nodal state back
//! ([`Numbering::to_original`]) before anything is written, so node CSVs, VTK files,
//! probes, maxima and initial states by node all use the file's numbers.

use super::HostMesh;

/// How the kernel's copy of a mesh is numbered (`[mesh] renumber`).
#[derive(serde::Deserialize, Copy, Clone, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum Renumbering {
    /// Keep the mesh's own numbering.
    None,
    /// Reverse Cuthill–McKee on the node graph (default for meshes read from files).
    #[default]
    Rcm,
    /// Nodes along a Hilbert curve through the bounding box.
    Hilbert,
}

impl Renumbering {
    /// Name as in scene files.
    pub fn name(self) -> &'static str {
        match self {
            Renumbering::None => "none",
            Renumbering::Rcm => "rcm",
            Renumbering::Hilbert => "hilbert",
        }
    }

    /// Parses `none|rcm|hilbert`.
    pub fn parse(s: &str) -> Option<Renumbering> {
        match s {
            "none" => Some(Renumbering::None),
            "rcm" => Some(Renumbering::Rcm),
            "hilbert" => Some(Renumbering::Hilbert),
            _ => None,
        }
    }
}

/// A node and element permutation of a mesh: the identity, or the kernel's index of every
/// original node and element and its inverse.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct Numbering {
    how: Renumbering,
    perm: Option<Permutation>,
}

#[derive(Clone, Debug, PartialEq, Eq)]
struct Permutation {
    /// Kernel index of original node `i`.
    node_new: Vec<u32>,
    /// Original index of kernel node `k`.
    node_old: Vec<u32>,
    /// Kernel index of original element `e`.
    elem_new: Vec<u32>,
    /// Original index of kernel element `k`.
    elem_old: Vec<u32>,
}

impl Numbering {
    /// The identity: the kernel uses the mesh's own numbers.
    pub fn identity() -> Numbering {
        Numbering {
            how: Renumbering::None,
            perm: None,
        }
    }

    /// The numbering `how` gives `mesh` (the identity for [`Renumbering::None`]).
    pub fn of(mesh: &HostMesh, how: Renumbering) -> Numbering {
        let node_old = match how {
            Renumbering::None => return Numbering::identity(),
            Renumbering::Rcm => rcm_order(mesh),
            Renumbering::Hilbert => hilbert_order(mesh),
        };
        Numbering {
            how,
            ..Numbering::from_node_order(mesh, node_old)
        }
    }

    /// The numbering whose kernel node `k` is original node `node_old[k]` (a permutation
    /// of `0..nodes`), its elements sorted as the module doc says.
    pub fn from_node_order(mesh: &HostMesh, node_old: Vec<u32>) -> Numbering {
        let mut node_new = vec![0u32; node_old.len()];
        for (k, &i) in node_old.iter().enumerate() {
            node_new[i as usize] = k as u32;
        }
        let key = |e: usize| {
            let mut v = mesh.triangles[e].map(|i| node_new[i as usize]);
            v.sort_unstable();
            (v, e as u32)
        };
        let mut keyed: Vec<([u32; 3], u32)> = (0..mesh.triangles.len()).map(key).collect();
        keyed.sort_unstable();
        let elem_old: Vec<u32> = keyed.into_iter().map(|(_, e)| e).collect();
        let mut elem_new = vec![0u32; elem_old.len()];
        for (k, &e) in elem_old.iter().enumerate() {
            elem_new[e as usize] = k as u32;
        }
        Numbering {
            how: Renumbering::None,
            perm: Some(Permutation {
                node_new,
                node_old,
                elem_new,
                elem_old,
            }),
        }
    }

    /// The method that made this numbering ([`Renumbering::None`] for the identity and a
    /// caller's [`Numbering::from_node_order`]).
    pub fn method(&self) -> Renumbering {
        self.how
    }

    /// Whether the kernel uses the mesh's own numbers.
    pub fn is_identity(&self) -> bool {
        self.perm.is_none()
    }

    /// Kernel index of original node `i`.
    pub fn node(&self, i: u32) -> u32 {
        self.perm.as_ref().map_or(i, |p| p.node_new[i as usize])
    }

    /// Kernel index of original element `e`.
    pub fn elem(&self, e: u32) -> u32 {
        self.perm.as_ref().map_or(e, |p| p.elem_new[e as usize])
    }

    /// Original index of kernel node `k`.
    pub fn original_node(&self, k: u32) -> u32 {
        self.perm.as_ref().map_or(k, |p| p.node_old[k as usize])
    }

    /// Original index of kernel element `k`.
    pub fn original_elem(&self, k: u32) -> u32 {
        self.perm.as_ref().map_or(k, |p| p.elem_old[k as usize])
    }

    /// A nodal field in the file's numbering, reordered for the kernel.
    pub fn to_kernel<T: Copy>(&self, original: &[T]) -> Vec<T> {
        match &self.perm {
            None => original.to_vec(),
            Some(p) => p.node_old.iter().map(|&i| original[i as usize]).collect(),
        }
    }

    /// Writes the kernel's nodal field `kernel` into `original` in the file's numbering.
    pub fn to_original<T: Copy>(&self, kernel: &[T], original: &mut [T]) {
        match &self.perm {
            None => original.copy_from_slice(kernel),
            Some(p) => {
                for (k, &i) in p.node_old.iter().enumerate() {
                    original[i as usize] = kernel[k];
                }
            }
        }
    }

    /// The kernel's copy of `mesh`: nodes and triangles in kernel order, each triangle's
    /// nodes in their original rotation, boundary edges in their original order with
    /// their nodes renumbered, tag names unchanged.
    pub fn kernel_mesh(&self, mesh: &HostMesh) -> HostMesh {
        let Some(p) = &self.perm else {
            return mesh.clone();
        };
        let node = |i: u32| p.node_new[i as usize];
        HostMesh {
            x: self.to_kernel(&mesh.x),
            y: self.to_kernel(&mesh.y),
            z: self.to_kernel(&mesh.z),
            triangles: p
                .elem_old
                .iter()
                .map(|&e| mesh.triangles[e as usize].map(node))
                .collect(),
            boundary: mesh
                .boundary
                .iter()
                .map(|&(a, b, t)| (node(a), node(b), t))
                .collect(),
            tag_names: mesh.tag_names.clone(),
        }
    }
}

/// Bandwidth of a mesh's numbering: the largest difference between two node indices of
/// one triangle.
pub fn bandwidth(mesh: &HostMesh) -> u32 {
    mesh.triangles
        .iter()
        .map(|t| t.iter().max().unwrap_or(&0) - t.iter().min().unwrap_or(&0))
        .max()
        .unwrap_or(0)
}

/// Node neighbours in compressed-row form, each list sorted and without repeats.
struct NodeGraph {
    off: Vec<usize>,
    adj: Vec<u32>,
}

impl NodeGraph {
    fn new(mesh: &HostMesh) -> NodeGraph {
        let n = mesh.node_count();
        let mut off = vec![0usize; n + 1];
        for t in &mesh.triangles {
            for &v in t {
                off[v as usize + 1] += 2;
            }
        }
        for i in 0..n {
            off[i + 1] += off[i];
        }
        let mut fill = off.clone();
        let mut adj = vec![0u32; off[n]];
        for t in &mesh.triangles {
            for k in 0..3 {
                let v = t[k] as usize;
                adj[fill[v]] = t[(k + 1) % 3];
                adj[fill[v] + 1] = t[(k + 2) % 3];
                fill[v] += 2;
            }
        }
        // Sort and deduplicate each list in place, compacting the array.
        let mut out = 0usize;
        let mut start = 0usize;
        for i in 0..n {
            let end = off[i + 1];
            let list = &mut adj[start..end];
            list.sort_unstable();
            let mut last = None;
            let base = out;
            for k in start..end {
                let v = adj[k];
                if last != Some(v) {
                    adj[out] = v;
                    out += 1;
                    last = Some(v);
                }
            }
            off[i] = base;
            start = end;
        }
        off[n] = out;
        adj.truncate(out);
        NodeGraph { off, adj }
    }

    fn neighbours(&self, i: usize) -> &[u32] {
        &self.adj[self.off[i]..self.off[i + 1]]
    }

    fn degree(&self, i: usize) -> usize {
        self.off[i + 1] - self.off[i]
    }

    /// Breadth-first sweep from `root` over nodes not yet `numbered`: the visit order
    /// (the unvisited neighbours of each node by increasing degree, then index), the
    /// number of levels and where the last level starts in the order. `seen` is scratch,
    /// all false on entry and on exit.
    fn sweep(&self, root: usize, numbered: &[bool], seen: &mut [bool]) -> (Vec<u32>, usize, usize) {
        let mut order = vec![root as u32];
        seen[root] = true;
        let (mut level_start, mut level_end, mut levels) = (0usize, 1usize, 1usize);
        let mut head = 0usize;
        let mut next: Vec<u32> = Vec::new();
        while head < order.len() {
            let v = order[head] as usize;
            next.clear();
            next.extend(
                self.neighbours(v)
                    .iter()
                    .copied()
                    .filter(|&w| !seen[w as usize] && !numbered[w as usize]),
            );
            next.sort_unstable_by_key(|&w| (self.degree(w as usize), w));
            for &w in &next {
                seen[w as usize] = true;
            }
            order.extend_from_slice(&next);
            head += 1;
            if head == level_end && order.len() > level_end {
                level_start = level_end;
                level_end = order.len();
                levels += 1;
            }
        }
        for &v in &order {
            seen[v as usize] = false;
        }
        (order, levels, level_start)
    }
}

/// Reverse Cuthill–McKee order of the nodes (see the module doc): `order[k]` is the
/// original node that becomes node `k`.
fn rcm_order(mesh: &HostMesh) -> Vec<u32> {
    let n = mesh.node_count();
    let g = NodeGraph::new(mesh);
    let mut numbered = vec![false; n];
    let mut seen = vec![false; n];
    let mut order: Vec<u32> = Vec::with_capacity(n);
    // Components in order of their lowest-degree node (lowest index among equals).
    let mut by_degree: Vec<u32> = (0..n as u32).collect();
    by_degree.sort_unstable_by_key(|&i| (g.degree(i as usize), i));
    for &start in &by_degree {
        if numbered[start as usize] {
            continue;
        }
        let (mut sweep, mut levels, mut last) = g.sweep(start as usize, &numbered, &mut seen);
        // Pseudo-peripheral root: move to the lowest-degree node of the last level while
        // that deepens the level structure (a few sweeps at most).
        for _ in 0..8 {
            let Some(&cand) = sweep[last..]
                .iter()
                .min_by_key(|&&w| (g.degree(w as usize), w))
            else {
                break;
            };
            let (s2, l2, last2) = g.sweep(cand as usize, &numbered, &mut seen);
            if l2 <= levels {
                break;
            }
            (sweep, levels, last) = (s2, l2, last2);
        }
        for &v in &sweep {
            numbered[v as usize] = true;
        }
        order.extend_from_slice(&sweep);
    }
    order.reverse();
    order
}

/// Index of cell `(x, y)` along the Hilbert curve of a `2^bits × 2^bits` grid
/// (`x, y < 2^bits`).
fn hilbert_index(bits: u32, mut x: u32, mut y: u32) -> u64 {
    let n = 1u32 << bits;
    let mut d = 0u64;
    let mut s = n >> 1;
    while s > 0 {
        let rx = u32::from(x & s > 0);
        let ry = u32::from(y & s > 0);
        d += u64::from(s) * u64::from(s) * u64::from((3 * rx) ^ ry);
        // Turn the quadrant so that the curve inside it runs the standard way.
        if ry == 0 {
            if rx == 1 {
                x = n - 1 - x;
                y = n - 1 - y;
            }
            std::mem::swap(&mut x, &mut y);
        }
        s >>= 1;
    }
    d
}

/// Nodes sorted along a Hilbert curve through the bounding box (ties by index).
fn hilbert_order(mesh: &HostMesh) -> Vec<u32> {
    const BITS: u32 = 16;
    let (x0, y0, x1, y1) = mesh.bbox();
    let span = (x1 - x0).max(y1 - y0).max(f64::MIN_POSITIVE);
    let cells = f64::from(1u32 << BITS);
    let cell = |v: f64, v0: f64| (((v - v0) / span * cells) as u32).min((1 << BITS) - 1);
    let mut keyed: Vec<(u64, u32)> = (0..mesh.node_count())
        .map(|i| {
            let k = hilbert_index(BITS, cell(mesh.x[i], x0), cell(mesh.y[i], y0));
            (k, i as u32)
        })
        .collect();
    keyed.sort_unstable();
    keyed.into_iter().map(|(_, i)| i).collect()
}
