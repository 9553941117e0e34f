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
