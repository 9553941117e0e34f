//! Unstructured triangle meshes: checked construction, precomputed P1 geometry, topology
//! and point location.
//!
//! # Geometry (methods §1.1)
//! For a triangle with counter-clockwise nodes 0, 1, 2 at (x_i, y_i):
//!
//! ```text
//! b = (y1 − y2, y2 − y0, y0 − y1),   c = (x2 − x1, x0 − x2, x1 − x0),   2A = Σ b_i x_i … (det)
//! ∂N_i/∂x = b_i / 2A,   ∂N_i/∂y = c_i / 2A,   M_L,ii = Σ_e A_e / 3
//! ```
//!
//! and the element length used by the time-step restriction (methods §1.4, 2D CFL)
//! `ℓ_e = 2A / (longest edge)`, the smallest height of the triangle.
//!
//! # Topology
//! - node → element adjacency in compressed-row form, elements of a node in increasing
//!   index order (deterministic);
//! - element neighbours across its three edges; local edge `k` joins local nodes `k` and
//!   `(k+1) % 3` and is opposite local node `(k+2) % 3`. A boundary edge stores
//!   [`BOUNDARY`]` | tag` instead of a neighbour index;
//! - boundary tags: every boundary edge has tag 0 unless the caller tags it; tags are
//!   below [`MAX_TAGS`] and the fluid maps each tag to a boundary condition;
//! - boundary-node normals: the length-weighted mean of the outward normals of the node's
//!   boundary edges (methods §2), with a corner flag where the edges turn by more than
//!   [`CORNER_ANGLE_DEG`].
//!
//! # Validation ([`Mesh::new_checked`])
//! Rejected with [`Error::BadMesh`] (or [`Error::NonFinite`]) naming the offending node
//! or element: wrong array lengths, non-finite coordinates, node indices out of range,
//! a node repeated in a triangle, zero (or round-off) area, unused nodes, an edge shared
//! by more than two triangles, two triangles overlapping across an edge, a tagged edge
//! that is not a boundary edge or a tag ≥ [`MAX_TAGS`]. **Clockwise triangles are
//! reoriented** (two nodes swapped in the mesh's own copy of the connectivity) and
//! counted in [`MeshQuality::reoriented`]. After construction every index stored in the
//! mesh is proven in range, so the solver's loops cannot go out of bounds.
//!
//! # Storage
//! The mesh borrows the caller's node coordinates and carves everything else from two
//! caller buffers, sized exactly by [`Mesh::storage_len`].

// `!(a > b)` is deliberate throughout: a NaN must fail every admission test.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Structure-of-arrays loops index several arrays by the same node or element number.
#![allow(clippy::needless_range_loop)]

use crate::error::{Error, Result};
use crate::real::Real;
use crate::storage::{Carve, Tally};

/// Number of boundary tags (tag values `0 .. MAX_TAGS`).
pub const MAX_TAGS: usize = 8;
/// Flag bit marking a boundary edge in [`Mesh::neighbour`]; the low bits hold the tag.
pub const BOUNDARY: u32 = 1 << 31;
/// A boundary node whose adjacent boundary edges' normals differ from the node normal by
/// more than this angle, degrees, is a corner (walls then set V = 0 there, methods §2).
pub const CORNER_ANGLE_DEG: f64 = 30.0;
/// Node flag: the node lies on the boundary.
pub const NODE_BOUNDARY: u32 = 1;
/// Node flag: the node is a boundary corner (see [`CORNER_ANGLE_DEG`]).
pub const NODE_CORNER: u32 = 2;

/// Relative area below which a triangle counts as degenerate: `|2A| ≤ ZERO_AREA_REL ·
/// (longest edge)²`. Round-off in `2A` is a few ε of that scale; 1e-10 leaves a wide margin
/// while accepting any triangle a mesh generator would produce on purpose.
const ZERO_AREA_REL: f64 = 1e-10;

/// Buffer lengths a structure needs: `reals` elements of `R`, `indices` of `u32`.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct StorageLen {
    /// Elements of the real buffer.
    pub reals: usize,
    /// Elements of the `u32` buffer.
    pub indices: usize,
}

impl StorageLen {
    /// Bytes for scalar type `R`.
    pub fn bytes<R: Real>(&self) -> usize {
        self.reals * R::BYTES + self.indices * 4
    }
}

/// Quality figures of a mesh, for the solver log (2D prototype finding 6: the global time
/// step and the lumping diffusion are set by the worst element).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct MeshQuality {
    /// Smallest interior angle, degrees.
    pub min_angle_deg: f64,
    /// Shortest edge, m.
    pub min_edge_m: f64,
    /// Longest edge, m.
    pub max_edge_m: f64,
    /// Smallest element length ℓ_e = 2A/longest edge, m.
    pub min_ell_m: f64,
    /// Total area, m².
    pub area_m2: f64,
    /// Number of boundary edges.
    pub boundary_edges: usize,
    /// Number of triangles given clockwise and reoriented.
    pub reoriented: usize,
}

/// Where a point is, from [`Mesh::locate`].
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Location<R> {
    /// Inside (or on the edge of) element `elem`, with barycentric weights `w` (the P1
    /// shape functions at the point, summing to 1).
    Inside {
        /// Element index.
        elem: usize,
        /// Shape-function values N_0, N_1, N_2.
        w: [R; 3],
    },
    /// The walk left the mesh through a boundary edge of element `last`.
    Outside {
        /// Last element visited.
        last: usize,
    },
}

/// A validated triangle mesh with precomputed geometry (see the module doc).
#[derive(Debug)]
pub struct Mesh<'a, R> {
    x: &'a [R],
    y: &'a [R],
    zb: &'a [R],
    tri: &'a [u32],
    area: &'a [R],
    b: &'a [R],
    c: &'a [R],
    ell: &'a [R],
    ml: &'a [R],
    bnx: &'a [R],
    bny: &'a [R],
    csr_off: &'a [u32],
    csr_elem: &'a [u32],
    neigh: &'a [u32],
    node_flags: &'a [u32],
    quality: MeshQuality,
}

impl<'a, R: Real> Mesh<'a, R> {
    /// Buffer lengths for a mesh of `nodes` nodes and `elems` triangles.
    ///
    /// Reals: per element A, three b, three c and ℓ (8); per node M_L and the boundary
    /// normal (3).
    /// Indices: per element the connectivity and the neighbours (6) plus the node→element
    /// list (3); per node the CSR offsets and flags (2), plus one offset.
    pub fn storage_len(nodes: usize, elems: usize) -> StorageLen {
        let mut r = Tally::default();
        r.add(8 * elems).add(3 * nodes);
        let mut u = Tally::default();
        u.add(9 * elems).add(2 * nodes + 1);
        StorageLen {
            reals: r.count,
            indices: u.count,
        }
    }

    /// Validates and builds a mesh (see the module doc for what is rejected).
    ///
    /// - `x`, `y`: node coordinates, m; `zb`: bed elevation, m (all of length `nodes`);
    /// - `tri`: three node indices per triangle, any orientation;
    /// - `tags`: `[a, b, tag]` triples tagging the boundary edge between nodes `a` and `b`
    ///   (untagged boundary edges get tag 0);
    /// - `reals`, `indices`: storage, at least [`Mesh::storage_len`] long.
    pub fn new_checked(
        x: &'a [R],
        y: &'a [R],
        zb: &'a [R],
        tri: &[u32],
        tags: &[[u32; 3]],
        reals: &'a mut [R],
        indices: &'a mut [u32],
    ) -> Result<Self> {
        let nn = x.len();
        if y.len() != nn || zb.len() != nn {
            return Err(Error::BadMesh {
                what: "x, y and zb must have the same length",
                index: nn,
            });
        }
        #[allow(clippy::manual_is_multiple_of)] // MSRV 1.80
        let bad_len = tri.len() % 3 != 0;
        if nn < 3 || tri.len() < 3 || bad_len {
            return Err(Error::BadMesh {
                what: "need at least 3 nodes and a multiple of 3 triangle indices",
                index: tri.len(),
            });
        }
        let ne = tri.len() / 3;
        if ne >= BOUNDARY as usize || nn >= u32::MAX as usize {
            return Err(Error::BadMesh {
                what: "too many elements or nodes for 31-bit indices",
                index: ne,
            });
        }
        for i in 0..nn {
            if !x[i].is_finite() || !y[i].is_finite() || !zb[i].is_finite() {
                return Err(Error::NonFinite {
                    what: "node coordinate (x, y or zb)",
                    index: i,
                });
            }
        }
        let mut cr = Carve::new(reals);
        let mut cu = Carve::new(indices);
        let t = cu.take(3 * ne, "mesh connectivity")?;
        let neigh = cu.take(3 * ne, "mesh neighbours")?;
        let csr_elem = cu.take(3 * ne, "mesh node-element list")?;
        let csr_off = cu.take(nn + 1, "mesh node-element offsets")?;
        let node_flags = cu.take(nn, "mesh node flags")?;
        let area = cr.take(ne, "mesh areas")?;
        let bb = cr.take(3 * ne, "mesh b coefficients")?;
        let cc = cr.take(3 * ne, "mesh c coefficients")?;
        let ell = cr.take(ne, "mesh element lengths")?;
        let ml = cr.take(nn, "mesh lumped areas")?;
        let bnx = cr.take(nn, "mesh boundary normals x")?;
        let bny = cr.take(nn, "mesh boundary normals y")?;

        // Connectivity: range, repeats, orientation, area.
        let mut reoriented = 0usize;
        let mut min_angle = 180.0f64;
        let mut min_edge = f64::MAX;
        let mut max_edge = 0.0f64;
        let mut min_ell = f64::MAX;
        let mut total_area = 0.0f64;
        for e in 0..ne {
            let mut v = [tri[3 * e], tri[3 * e + 1], tri[3 * e + 2]];
            if v.iter().any(|&i| i as usize >= nn) {
                return Err(Error::BadMesh {
                    what: "node index out of range in element",
                    index: e,
                });
            }
            if v[0] == v[1] || v[1] == v[2] || v[0] == v[2] {
                return Err(Error::BadMesh {
                    what: "node repeated in element",
                    index: e,
                });
            }
            let p = |i: u32| (x[i as usize].to_f64(), y[i as usize].to_f64());
            let (x0, y0) = p(v[0]);
            let (x1, y1) = p(v[1]);
            let (x2, y2) = p(v[2]);
            let det = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0);
            let l2 = [
                (x1 - x0) * (x1 - x0) + (y1 - y0) * (y1 - y0),
                (x2 - x1) * (x2 - x1) + (y2 - y1) * (y2 - y1),
                (x0 - x2) * (x0 - x2) + (y0 - y2) * (y0 - y2),
            ];
            let lmax2 = l2[0].max(l2[1]).max(l2[2]);
            if !(libm::fabs(det) > ZERO_AREA_REL * lmax2) {
                return Err(Error::BadMesh {
                    what: "zero-area element",
                    index: e,
                });
            }
            if det < 0.0 {
                v.swap(1, 2);
                reoriented += 1;
            }
            t[3 * e] = v[0];
            t[3 * e + 1] = v[1];
            t[3 * e + 2] = v[2];
            // Geometry in R from the (possibly swapped) nodes.
            let xs = [x[v[0] as usize], x[v[1] as usize], x[v[2] as usize]];
            let ys = [y[v[0] as usize], y[v[1] as usize], y[v[2] as usize]];
            let b = [ys[1] - ys[2], ys[2] - ys[0], ys[0] - ys[1]];
            let c = [xs[2] - xs[1], xs[0] - xs[2], xs[1] - xs[0]];
            let two_a = c[2] * b[1] - c[1] * b[2];
            let half = R::from_f64(0.5);
            let a = half * two_a;
            if !(a > R::ZERO) {
                return Err(Error::BadMesh {
                    what: "zero-area element (in the chosen precision)",
                    index: e,
                });
            }
            area[e] = a;
            for k in 0..3 {
                bb[3 * e + k] = b[k];
                cc[3 * e + k] = c[k];
            }
            // Edge lengths in R, ℓ_e = 2A / longest edge.
            let mut lmax = R::ZERO;
            for k in 0..3 {
                let j = (k + 1) % 3;
                let l = ((xs[j] - xs[k]).sq() + (ys[j] - ys[k]).sq()).sqrt();
                lmax = lmax.max(l);
                let lf = l.to_f64();
                min_edge = min_edge.min(lf);
                max_edge = max_edge.max(lf);
            }
            ell[e] = two_a / lmax;
            min_ell = min_ell.min(ell[e].to_f64());
            total_area += a.to_f64();
            // Angles from the f64 lengths (law of cosines).
            let l = [libm::sqrt(l2[0]), libm::sqrt(l2[1]), libm::sqrt(l2[2])];
            for k in 0..3 {
                // angle at node k between edges to k+1 and k+2: opposite edge is (k+1,k+2)
                let opp = l[(k + 1) % 3];
                let s1 = l[k];
                let s2 = l[(k + 2) % 3];
                let cosv = ((s1 * s1 + s2 * s2 - opp * opp) / (2.0 * s1 * s2)).clamp(-1.0, 1.0);
                let ang = libm::acos(cosv).to_degrees();
                min_angle = min_angle.min(ang);
            }
        }

        // Node → element adjacency (CSR), elements in increasing order.
        for o in csr_off.iter_mut() {
            *o = 0;
        }
        for &v in t.iter() {
            csr_off[v as usize + 1] += 1;
        }
        for i in 0..nn {
            if csr_off[i + 1] == 0 {
                return Err(Error::BadMesh {
                    what: "unused node",
                    index: i,
                });
            }
            csr_off[i + 1] += csr_off[i];
        }
        // Fill using node_flags as a running cursor, then reset it.
        for (i, f) in node_flags.iter_mut().enumerate() {
            *f = csr_off[i];
        }
        for e in 0..ne {
            for k in 0..3 {
                let v = t[3 * e + k] as usize;
                let pos = node_flags[v] as usize;
                csr_elem[pos] = e as u32;
                node_flags[v] += 1;
            }
        }
        for f in node_flags.iter_mut() {
            *f = 0;
        }

        // Neighbours across edges.
        let mut nboundary = 0usize;
        for e in 0..ne {
            for k in 0..3 {
                let a = t[3 * e + k];
                let b = t[3 * e + (k + 1) % 3];
                let lo = csr_off[a as usize] as usize;
                let hi = csr_off[a as usize + 1] as usize;
                let mut found = BOUNDARY;
                let mut count = 0;
                let mut same_dir = false;
                for &f in &csr_elem[lo..hi] {
                    let f = f as usize;
                    if f == e {
                        continue;
                    }
                    let fv = [t[3 * f], t[3 * f + 1], t[3 * f + 2]];
                    if let Some(ka) = fv.iter().position(|&w| w == a) {
                        if fv.contains(&b) {
                            count += 1;
                            found = f as u32;
                            // In a consistently oriented mesh the twin runs b → a.
                            if fv[(ka + 1) % 3] == b {
                                same_dir = true;
                            }
                        }
                    }
                }
                if count > 1 {
                    return Err(Error::BadMesh {
                        what: "edge shared by more than two elements",
                        index: e,
                    });
                }
                if same_dir {
                    return Err(Error::BadMesh {
                        what: "elements overlap across an edge (same edge direction)",
                        index: e,
                    });
                }
                if found == BOUNDARY {
                    nboundary += 1;
                    node_flags[a as usize] |= NODE_BOUNDARY;
                    node_flags[b as usize] |= NODE_BOUNDARY;
                }
                neigh[3 * e + k] = found;
            }
        }

        // Tags.
        for (n, tg) in tags.iter().enumerate() {
            let [a, b, tag] = *tg;
            if tag as usize >= MAX_TAGS {
                return Err(Error::BadMesh {
                    what: "boundary tag >= MAX_TAGS",
                    index: n,
                });
            }
            if a as usize >= nn || b as usize >= nn {
                return Err(Error::BadMesh {
                    what: "tagged edge node out of range",
                    index: n,
                });
            }
            let lo = csr_off[a as usize] as usize;
            let hi = csr_off[a as usize + 1] as usize;
            let mut ok = false;
            for &f in &csr_elem[lo..hi] {
                let f = f as usize;
                for k in 0..3 {
                    let p = t[3 * f + k];
                    let q = t[3 * f + (k + 1) % 3];
                    if neigh[3 * f + k] & BOUNDARY != 0
                        && ((p == a && q == b) || (p == b && q == a))
                    {
                        neigh[3 * f + k] = BOUNDARY | tag;
                        ok = true;
                    }
                }
            }
            if !ok {
                return Err(Error::BadMesh {
                    what: "tagged edge is not a boundary edge",
                    index: n,
                });
            }
        }

        // Lumped areas and boundary normals.
        let third = R::ONE / R::from_f64(3.0);
        for v in ml.iter_mut() {
            *v = R::ZERO;
        }
        for v in bnx.iter_mut() {
            *v = R::ZERO;
        }
        for v in bny.iter_mut() {
            *v = R::ZERO;
        }
        for e in 0..ne {
            for k in 0..3 {
                ml[t[3 * e + k] as usize] += area[e] * third;
            }
        }
        for e in 0..ne {
            for k in 0..3 {
                if neigh[3 * e + k] & BOUNDARY == 0 {
                    continue;
                }
                let a = t[3 * e + k] as usize;
                let b = t[3 * e + (k + 1) % 3] as usize;
                // Outward normal × length of a counter-clockwise element's edge a → b.
                let nx = y[b] - y[a];
                let ny = x[a] - x[b];
                bnx[a] += nx;
                bny[a] += ny;
                bnx[b] += nx;
                bny[b] += ny;
            }
        }
        for i in 0..nn {
            let l = (bnx[i].sq() + bny[i].sq()).sqrt();
            if l > R::ZERO {
                bnx[i] /= l;
                bny[i] /= l;
            }
        }
        let cos_corner = R::from_f64(libm::cos(CORNER_ANGLE_DEG.to_radians()));
        for e in 0..ne {
            for k in 0..3 {
                if neigh[3 * e + k] & BOUNDARY == 0 {
                    continue;
                }
                let a = t[3 * e + k] as usize;
                let b = t[3 * e + (k + 1) % 3] as usize;
                let nx = y[b] - y[a];
                let ny = x[a] - x[b];
                let l = (nx.sq() + ny.sq()).sqrt();
                for &i in &[a, b] {
                    let d = (nx * bnx[i] + ny * bny[i]) / l;
                    if d < cos_corner {
                        node_flags[i] |= NODE_CORNER;
                    }
                }
            }
        }

        let quality = MeshQuality {
            min_angle_deg: min_angle,
            min_edge_m: min_edge,
            max_edge_m: max_edge,
            min_ell_m: min_ell,
            area_m2: total_area,
            boundary_edges: nboundary,
            reoriented,
        };
        Ok(Mesh {
            x,
            y,
            zb,
            tri: t,
            area,
            b: bb,
            c: cc,
            ell,
            ml,
            bnx,
            bny,
            csr_off,
            csr_elem,
            neigh,
            node_flags,
            quality,
        })
    }

    /// Number of nodes.
    #[inline]
    pub fn nodes(&self) -> usize {
        self.x.len()
    }
    /// Number of triangles.
    #[inline]
    pub fn elems(&self) -> usize {
        self.area.len()
    }
    /// Quality report.
    pub fn quality(&self) -> MeshQuality {
        self.quality
    }
    /// Node x coordinates, m.
    pub fn x(&self) -> &[R] {
        self.x
    }
    /// Node y coordinates, m.
    pub fn y(&self) -> &[R] {
        self.y
    }
    /// Bed elevation z_b at the nodes, m.
    pub fn zb(&self) -> &[R] {
        self.zb
    }
    /// Connectivity, three counter-clockwise node indices per element.
    pub fn triangles(&self) -> &[u32] {
        self.tri
    }
    /// Element areas A, m².
    pub fn areas(&self) -> &[R] {
        self.area
    }
    /// b coefficients (three per element), m: ∂N_i/∂x = b_i / 2A.
    pub fn b(&self) -> &[R] {
        self.b
    }
    /// c coefficients (three per element), m: ∂N_i/∂y = c_i / 2A.
    pub fn c(&self) -> &[R] {
        self.c
    }
    /// Element lengths ℓ_e = 2A / longest edge, m.
    pub fn ell(&self) -> &[R] {
        self.ell
    }
    /// Lumped (row-sum) areas M_L,i = Σ A/3, m², per node.
    pub fn lumped_area(&self) -> &[R] {
        self.ml
    }
    /// Neighbour across local edge `k` (0..3) of element `e`, or [`BOUNDARY`]` | tag`;
    /// `None` if `e` or `k` is out of range.
    pub fn neighbour(&self, e: usize, k: usize) -> Option<u32> {
        if k < 3 {
            self.neigh.get(3 * e + k).copied()
        } else {
            None
        }
    }
    /// All neighbour entries (three per element).
    pub fn neighbours(&self) -> &[u32] {
        self.neigh
    }
    /// Elements around node `i`, in increasing order (empty if out of range).
    pub fn node_elems(&self, i: usize) -> &[u32] {
        match (self.csr_off.get(i), self.csr_off.get(i + 1)) {
            (Some(&lo), Some(&hi)) => self.csr_elem.get(lo as usize..hi as usize).unwrap_or(&[]),
            _ => &[],
        }
    }
    /// Node flags ([`NODE_BOUNDARY`], [`NODE_CORNER`]).
    pub fn node_flags(&self) -> &[u32] {
        self.node_flags
    }
    /// Outward unit normal of boundary nodes (length-weighted mean of the adjacent
    /// boundary edges' normals, methods §2); (0, 0) at interior nodes.
    pub fn boundary_normal(&self, i: usize) -> (R, R) {
        (
            self.bnx.get(i).copied().unwrap_or(R::ZERO),
            self.bny.get(i).copied().unwrap_or(R::ZERO),
        )
    }
    /// Unit tangent t = (−n_y, n_x) of a boundary node.
    pub fn boundary_tangent(&self, i: usize) -> (R, R) {
        let (nx, ny) = self.boundary_normal(i);
        (-ny, nx)
    }

    /// The three node indices of element `e` (proven in range), or `None`.
    #[inline]
    pub fn elem_nodes(&self, e: usize) -> Option<[usize; 3]> {
        let s = self.tri.get(3 * e..3 * e + 3)?;
        Some([s[0] as usize, s[1] as usize, s[2] as usize])
    }

    /// Shape functions N_0, N_1, N_2 of element `e` at (x, y) (barycentric weights; they
    /// sum to 1 and are all ≥ 0 inside the element). `None` if `e` is out of range.
    pub fn shape_functions(&self, e: usize, px: R, py: R) -> Option<[R; 3]> {
        let v = self.elem_nodes(e)?;
        let two_a = R::from_f64(2.0) * self.area[e];
        let mut w = [R::ZERO; 3];
        for (k, wk) in w.iter_mut().enumerate() {
            let j = v[(k + 1) % 3];
            let l = v[(k + 2) % 3];
            // Signed area of (p, x_j, x_l) over A: N_k.
            *wk =
                ((self.x[j] - px) * (self.y[l] - py) - (self.x[l] - px) * (self.y[j] - py)) / two_a;
        }
        Some(w)
    }

    /// Bed plane of element `e`: `(z0, dz/dx, dz/dy)` with `z(x, y) = z0 + dz/dx·x +
    /// dz/dy·y`, m and dimensionless.
    pub fn bed_plane(&self, e: usize) -> Option<(R, R, R)> {
        let v = self.elem_nodes(e)?;
        let two_a = R::from_f64(2.0) * self.area[e];
        let mut gx = R::ZERO;
        let mut gy = R::ZERO;
        for (k, &n) in v.iter().enumerate() {
            gx += self.b[3 * e + k] * self.zb[n];
            gy += self.c[3 * e + k] * self.zb[n];
        }
        gx /= two_a;
        gy /= two_a;
        let n0 = v[0];
        let z0 = self.zb[n0] - gx * self.x[n0] - gy * self.y[n0];
        Some((z0, gx, gy))
    }

    /// Walks from element `hint` towards the element containing (x, y): O(1) when the point
    /// moved little since the hint. Each step crosses the edge with the most negative
    /// barycentric weight; leaving through a boundary edge gives [`Location::Outside`].
    /// If the walk does not settle within `64 + √ne` steps (possible on very distorted
    /// meshes), every element is tested in index order. An out-of-range hint starts at 0.
    pub fn locate(&self, px: R, py: R, hint: usize) -> Location<R> {
        let ne = self.elems();
        let mut e = if hint < ne { hint } else { 0 };
        // Tolerance on the weights: points on an edge count as inside.
        let tol = -R::EPSILON * R::from_f64(64.0);
        let mut limit = 64usize;
        while limit * limit < ne {
            limit *= 2;
        }
        for _ in 0..limit {
            let Some(w) = self.shape_functions(e, px, py) else {
                return Location::Outside { last: e };
            };
            let mut kmin = 0;
            for k in 1..3 {
                if w[k] < w[kmin] {
                    kmin = k;
                }
            }
            if w[kmin] >= tol {
                return Location::Inside { elem: e, w };
            }
            // Edge opposite local node kmin is local edge (kmin + 1) % 3.
            let nb = self.neigh[3 * e + (kmin + 1) % 3];
            if nb & BOUNDARY != 0 {
                // The point might still be inside through another negative weight's edge
                // (near a convex corner); try the other negative weight once.
                let mut crossed = false;
                for k in 0..3 {
                    if k != kmin && w[k] < tol {
                        let nb2 = self.neigh[3 * e + (k + 1) % 3];
                        if nb2 & BOUNDARY == 0 {
                            e = nb2 as usize;
                            crossed = true;
                            break;
                        }
                    }
                }
                if !crossed {
                    return Location::Outside { last: e };
                }
            } else {
                e = nb as usize;
            }
        }
        for f in 0..ne {
            if let Some(w) = self.shape_functions(f, px, py) {
                if w[0] >= tol && w[1] >= tol && w[2] >= tol {
                    return Location::Inside { elem: f, w };
                }
            }
        }
        Location::Outside { last: e }
    }
}
