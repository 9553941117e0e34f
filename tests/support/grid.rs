//! Structured triangle meshes of a rectangle `[x0, x1] × [y0, y1]` with `nx × ny` cells.

/// Diagonal pattern of the cells.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Diagonal {
    /// Every cell cut by the same '/' diagonal, lower left to upper right.
    Slash,
    /// Alternating diagonals.
    Alternating,
}

/// A generated mesh: node coordinates, connectivity and boundary tags.
#[derive(Clone, Debug)]
pub struct Grid {
    /// Node x, m.
    pub x: Vec<f64>,
    /// Node y, m.
    pub y: Vec<f64>,
    /// Three node indices per triangle (counter-clockwise).
    pub tri: Vec<u32>,
    /// `[a, b, tag]` for every boundary edge.
    pub tags: Vec<[u32; 3]>,
    /// Cells in x and y.
    pub nx: usize,
    /// Cells in y.
    pub ny: usize,
}

impl Grid {
    /// Node index of grid point (i, j).
    pub fn id(&self, i: usize, j: usize) -> usize {
        i * (self.ny + 1) + j
    }
    /// Number of nodes.
    pub fn nodes(&self) -> usize {
        self.x.len()
    }
    /// Number of triangles.
    pub fn elems(&self) -> usize {
        self.tri.len() / 3
    }
    /// Coordinates converted to another precision.
    pub fn coords<R: debrisflow_kernel::Real>(&self) -> (Vec<R>, Vec<R>) {
        (
            self.x.iter().map(|&v| R::from_f64(v)).collect(),
            self.y.iter().map(|&v| R::from_f64(v)).collect(),
        )
    }
}

/// The 1D strip of the Ritter and Stoker tests: [0, 1] × [0, 4/nx] m, nx × 4 cells, `/`
/// diagonals, every side tag 0 (walls).
pub fn strip(nx: usize) -> Grid {
    rect(
        [0.0, 1.0, 0.0, 4.0 / nx as f64],
        nx,
        4,
        Diagonal::Slash,
        [0; 4],
    )
}

/// Rectangle mesh of `[x0, x1, y0, y1]`; boundary tags `[left (x = x0), right (x = x1), bottom (y = y0), top
/// (y = y1)]`.
pub fn rect(
    [x0, x1, y0, y1]: [f64; 4],
    nx: usize,
    ny: usize,
    diag: Diagonal,
    side_tags: [u32; 4],
) -> Grid {
    let mut x = Vec::with_capacity((nx + 1) * (ny + 1));
    let mut y = Vec::with_capacity((nx + 1) * (ny + 1));
    for i in 0..=nx {
        for j in 0..=ny {
            x.push(x0 + (x1 - x0) * i as f64 / nx as f64);
            y.push(y0 + (y1 - y0) * j as f64 / ny as f64);
        }
    }
    let id = |i: usize, j: usize| (i * (ny + 1) + j) as u32;
    let mut tri = Vec::with_capacity(6 * nx * ny);
    for i in 0..nx {
        for j in 0..ny {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            let slash = match diag {
                Diagonal::Slash => true,
                Diagonal::Alternating => (i + j) % 2 == 0,
            };
            if slash {
                tri.extend_from_slice(&[a, b, c, a, c, d]);
            } else {
                tri.extend_from_slice(&[a, b, d, b, c, d]);
            }
        }
    }
    let mut tags = Vec::new();
    for j in 0..ny {
        tags.push([id(0, j), id(0, j + 1), side_tags[0]]);
        tags.push([id(nx, j), id(nx, j + 1), side_tags[1]]);
    }
    for i in 0..nx {
        tags.push([id(i, 0), id(i + 1, 0), side_tags[2]]);
        tags.push([id(i, ny), id(i + 1, ny), side_tags[3]]);
    }
    Grid {
        x,
        y,
        tri,
        tags,
        nx,
        ny,
    }
}

/// A rectangular cross mesh of `[x0, x1, y0, y1]`: `nx × ny` rectangles, each cut by its
/// diagonals into four triangles around a centre node (4·nx·ny triangles), numbered as
/// ANUGA's `rectangular_cross` numbers them: the corner nodes first (node `i·(ny+1) + j`
/// at grid point (i, j), so [`Grid::id`] holds for them), then the centre nodes in
/// rectangle order (i, then j), and per rectangle its left, bottom, right and top
/// triangles. Boundary tags `[left, right, bottom, top]` as in [`rect`].
pub fn cross([x0, x1, y0, y1]: [f64; 4], nx: usize, ny: usize, side_tags: [u32; 4]) -> Grid {
    let mut g = rect([x0, x1, y0, y1], nx, ny, Diagonal::Slash, side_tags);
    g.tri.clear();
    let id = |i: usize, j: usize| (i * (ny + 1) + j) as u32;
    for i in 0..nx {
        for j in 0..ny {
            let (v1, v2, v3, v4) = (id(i, j + 1), id(i, j), id(i + 1, j + 1), id(i + 1, j));
            let xc =
                0.25 * (g.x[v1 as usize] + g.x[v2 as usize] + g.x[v3 as usize] + g.x[v4 as usize]);
            let yc =
                0.25 * (g.y[v1 as usize] + g.y[v2 as usize] + g.y[v3 as usize] + g.y[v4 as usize]);
            let v5 = g.x.len() as u32;
            g.x.push(xc);
            g.y.push(yc);
            g.tri
                .extend_from_slice(&[v2, v5, v1, v4, v5, v2, v3, v5, v4, v1, v5, v3]);
        }
    }
    g
}

/// A seeded permutation of `0..n` (a 64-bit linear congruential generator driving
/// Fisher–Yates).
pub fn permutation(n: usize, seed: u64) -> Vec<u32> {
    let mut p: Vec<u32> = (0..n as u32).collect();
    let mut s = seed;
    for i in (1..n).rev() {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let j = ((s >> 33) % (i as u64 + 1)) as usize;
        p.swap(i, j);
    }
    p
}

/// `g` with its nodes and triangles in a seeded random order (the same triangles and
/// boundary edges; [`Grid::id`] no longer holds).
pub fn shuffled(g: &Grid, seed: u64) -> Grid {
    let order = permutation(g.nodes(), seed);
    let mut new = vec![0u32; order.len()];
    for (k, &i) in order.iter().enumerate() {
        new[i as usize] = k as u32;
    }
    let mut tri = Vec::with_capacity(g.tri.len());
    for e in permutation(g.elems(), seed ^ 0x9e37_79b9) {
        let e = e as usize;
        tri.extend(g.tri[3 * e..3 * e + 3].iter().map(|&v| new[v as usize]));
    }
    Grid {
        x: order.iter().map(|&i| g.x[i as usize]).collect(),
        y: order.iter().map(|&i| g.y[i as usize]).collect(),
        tri,
        tags: g
            .tags
            .iter()
            .map(|&[a, b, t]| [new[a as usize], new[b as usize], t])
            .collect(),
        nx: g.nx,
        ny: g.ny,
    }
}

/// `g` in the order the harness gives the kernel a mesh read from a file
/// (`debrisflow::mesh_io::renumber`, the scene key `[mesh] renumber`).
pub fn renumbered(g: &Grid, how: debrisflow::mesh_io::renumber::Renumbering) -> Grid {
    use debrisflow::mesh_io::renumber::Numbering;
    use debrisflow::mesh_io::HostMesh;
    let host = HostMesh {
        x: g.x.clone(),
        y: g.y.clone(),
        z: vec![0.0; g.nodes()],
        triangles: g.tri.chunks(3).map(|t| [t[0], t[1], t[2]]).collect(),
        boundary: g.tags.iter().map(|&[a, b, t]| (a, b, t)).collect(),
        tag_names: Default::default(),
    };
    let k = Numbering::of(&host, how).kernel_mesh(&host);
    Grid {
        x: k.x,
        y: k.y,
        tri: k.triangles.into_iter().flatten().collect(),
        tags: k.boundary.into_iter().map(|(a, b, t)| [a, b, t]).collect(),
        nx: g.nx,
        ny: g.ny,
    }
}
