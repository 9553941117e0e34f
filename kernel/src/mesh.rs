//! Unstructured triangle meshes: checked construction, precomputed P1 geometry, topology
//! and point location.
//!
//! # Geometry (docs/numerics.md §1.1)
//! For a triangle with counter-clockwise nodes 0, 1, 2 at (x_i, y_i):
//!
//! ```text
//! b = (y1 − y2, y2 − y0, y0 − y1),   c = (x2 − x1, x0 − x2, x1 − x0),   2A = Σ b_i x_i … (det)
//! ∂N_i/∂x = b_i / 2A,   ∂N_i/∂y = c_i / 2A,   M_L,ii = Σ_e A_e / 3
//! ```
//!
//! and the element length used by the time-step restriction (docs/numerics.md §1.4, 2D
//! CFL)
//! `ℓ_e = 2A / (longest edge)`, the smallest height of the triangle.
//!
//! # Topology
//! - node → element adjacency in compressed-row form, elements of a node in increasing
//!   index order (deterministic), built in scratch storage to find the neighbours and
//!   the tagged edges, and not kept;
//! - element neighbours across its three edges; local edge `k` joins local nodes `k` and
//!   `(k+1) % 3` and is opposite local node `(k+2) % 3`. A boundary edge stores
//!   [`BOUNDARY`]` | tag` instead of a neighbour index;
//! - boundary tags: every boundary edge has tag 0 unless the caller tags it; tags are
//!   below [`MAX_TAGS`] and the fluid maps each tag to a boundary condition;
//! - boundary-node corner flags: where the node's boundary edges turn by more than
//!   [`CORNER_ANGLE_DEG`] from the length-weighted mean of their outward normals
//!   (docs/numerics.md §2; the normals are construction scratch, the fluid keeps its own
//!   per boundary kind).
//!
//! # Validation ([`Mesh::new_checked`])
//! Rejected with [`Error::BadMesh`](crate::Error::BadMesh) (or
//! [`Error::NonFinite`](crate::Error::NonFinite)) naming the offending node
//! or element: wrong array lengths, non-finite coordinates, node indices out of range,
//! a node repeated in a triangle, zero (or round-off) area, unused nodes, an edge shared
//! by more than two triangles, two triangles overlapping across an edge, a tagged edge
//! that is not a boundary edge or a tag ≥ [`MAX_TAGS`]. **Clockwise triangles are
//! reoriented** (two nodes swapped in the mesh's connectivity) and
//! counted in [`MeshQuality::reoriented`]. After construction every index stored in the
//! mesh is proven in range, so the solver's loops cannot go out of bounds. The validation
//! and construction phases, in the order they run, are in `mesh/build.rs`.
//!
//! # Storage
//! The mesh borrows the caller's node coordinates and carves everything else from two
//! caller buffers, sized exactly by [`Mesh::storage_len`]: per element three
//! node indices and three neighbours; per node M_L and the flags; and the construction's
//! scratch. [`Mesh::new_in_place`] keeps less: it takes the caller's connectivity array
//! as its own, and borrows the scratch (node → element lists, boundary normals) only
//! while it builds. The P1 coefficients, the area and ℓ_e are derived when used
//! ([`p1_coefficients`], [`p1_area`], [`p1_element_length`]), not stored.

// `!(a > b)` is deliberate throughout: a NaN must fail every admission test.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Structure-of-arrays loops index several arrays by the same node or element number.
#![allow(clippy::needless_range_loop)]

mod build;

use crate::error::{Error, Result};
use crate::real::Real;
use crate::storage::Carve;

/// Number of boundary tags (tag values `0 .. MAX_TAGS`).
pub const MAX_TAGS: usize = 8;
/// Flag bit marking a boundary edge in [`Mesh::neighbour`]; the low bits hold the tag.
pub const BOUNDARY: u32 = 1 << 31;
/// A boundary node whose adjacent boundary edges' normals differ from the node normal by
/// more than this angle, degrees, is a corner (walls then set V = 0 there,
/// docs/numerics.md §2).
pub const CORNER_ANGLE_DEG: f64 = 30.0;
/// Node flag: the node lies on the boundary.
pub const NODE_BOUNDARY: u32 = 1;
/// Node flag: the node is a boundary corner (see [`CORNER_ANGLE_DEG`]).
pub const NODE_CORNER: u32 = 2;

/// Relative area below which a triangle counts as degenerate: `|2A| ≤ ZERO_AREA_REL ·
/// (longest edge)²`. Round-off in `2A` is a few ε of that scale; 1e-10 leaves a wide margin
/// while accepting any triangle a mesh generator would produce on purpose.
const ZERO_AREA_REL: f64 = 1e-10;

/// P1 coefficients `(b, c)` of the counter-clockwise triangle with nodes `v`, m (the
/// formulas of the module doc, `b = (y1 − y2, y2 − y0, y0 − y1)`,
/// `c = (x2 − x1, x0 − x2, x1 − x0)`): the one place they are computed, by the mesh's
/// construction and by every element loop, so that the values are the same bits
/// everywhere. Each is one rounded subtraction of node coordinates, cheaper to derive
/// than to store on a device (six reals per element).
#[inline(always)]
pub fn p1_coefficients<R: Real>(v: [usize; 3], x: &[R], y: &[R]) -> ([R; 3], [R; 3]) {
    let xs = [x[v[0]], x[v[1]], x[v[2]]];
    let ys = [y[v[0]], y[v[1]], y[v[2]]];
    (
        [ys[1] - ys[2], ys[2] - ys[0], ys[0] - ys[1]],
        [xs[2] - xs[1], xs[0] - xs[2], xs[1] - xs[0]],
    )
}

/// Twice the area of the triangle with P1 coefficients `b`, `c` ([`p1_coefficients`]),
/// `2A = c_2 b_1 − c_1 b_2`, m² (positive for a counter-clockwise triangle).
#[inline(always)]
pub fn p1_twice_area<R: Real>(b: [R; 3], c: [R; 3]) -> R {
    c[2] * b[1] - c[1] * b[2]
}

/// The area A = ½ [`p1_twice_area`] of the triangle with P1 coefficients `b`, `c`, m²:
/// derived, like them, where it is used, the same bits as the construction checks.
#[inline(always)]
pub fn p1_area<R: Real>(b: [R; 3], c: [R; 3]) -> R {
    R::from_f64(0.5) * p1_twice_area(b, c)
}

/// The edge lengths of the triangle with nodes `v`, m, edge `k` from local node `k` to
/// `k + 1` (in `R`).
#[inline]
pub fn p1_edge_lengths<R: Real>(v: [usize; 3], x: &[R], y: &[R]) -> [R; 3] {
    let xs = [x[v[0]], x[v[1]], x[v[2]]];
    let ys = [y[v[0]], y[v[1]], y[v[2]]];
    let mut l = [R::ZERO; 3];
    for k in 0..3 {
        let j = (k + 1) % 3;
        l[k] = ((xs[j] - xs[k]).sq() + (ys[j] - ys[k]).sq()).sqrt();
    }
    l
}

/// The element length `ℓ_e = 2A / (longest edge)` of the counter-clockwise triangle with
/// nodes `v`, m (docs/numerics.md §1.4): derived where used, the same bits as the
/// construction's quality figures.
///
/// One square root, of the largest squared edge length: a correctly rounded square root
/// is monotone, so `√(max l_k²)` is bit for bit `max √(l_k²)`, the longest of
/// [`p1_edge_lengths`] (ties round to the same value), at a third of the roots.
#[inline]
pub fn p1_element_length<R: Real>(v: [usize; 3], x: &[R], y: &[R]) -> R {
    let (b, c) = p1_coefficients(v, x, y);
    let xs = [x[v[0]], x[v[1]], x[v[2]]];
    let ys = [y[v[0]], y[v[1]], y[v[2]]];
    let mut l2 = R::ZERO;
    for k in 0..3 {
        let j = (k + 1) % 3;
        l2 = l2.max((xs[j] - xs[k]).sq() + (ys[j] - ys[k]).sq());
    }
    p1_twice_area(b, c) / l2.sqrt()
}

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

/// Quality figures of a mesh, for the solver log: the global time step and the lumping
/// diffusion are set by the worst element (an 8° minimum angle took 5× the steps and
/// tripled the Thacker error of a regular mesh).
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
    ml: &'a [R],
    neigh: &'a [u32],
    node_flags: &'a [u32],
    quality: MeshQuality,
}

impl<'a, R: Real> Mesh<'a, R> {
    /// Buffer lengths for [`Mesh::new_checked`] on a mesh of `nodes` nodes and `elems`
    /// triangles: what the mesh keeps ([`Mesh::in_place_len`]), its connectivity (3
    /// indices per element) and the construction's scratch ([`Mesh::scratch_len`]).
    pub const fn storage_len(nodes: usize, elems: usize) -> StorageLen {
        let kept = Self::in_place_len(nodes, elems);
        let scratch = Self::scratch_len(nodes, elems);
        StorageLen {
            reals: kept.reals + scratch.reals,
            indices: 3 * elems + kept.indices + scratch.indices,
        }
    }

    /// Buffer lengths [`Mesh::new_in_place`] keeps for a mesh of `nodes` nodes and `elems`
    /// triangles (its connectivity is the caller's array).
    ///
    /// Reals: per node M_L (1). The P1 coefficients b, c, the area and ℓ_e are not
    /// stored: [`p1_coefficients`], [`p1_area`] and [`p1_element_length`] derive them from
    /// the node coordinates, bit for bit the values the construction checks. Indices: per
    /// element the neighbours (3), per node the flags (1).
    pub const fn in_place_len(nodes: usize, elems: usize) -> StorageLen {
        StorageLen {
            reals: nodes,
            indices: 3 * elems + nodes,
        }
    }

    /// Lengths of the scratch the construction needs and releases: reals, the boundary
    /// normals that find the corners (2 per node); indices, the node → element lists in
    /// compressed-row form (3 per element, one offset per node and one more).
    pub const fn scratch_len(nodes: usize, elems: usize) -> StorageLen {
        StorageLen {
            reals: 2 * nodes,
            indices: 3 * elems + nodes + 1,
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
        let (nn, ne) = build::check_inputs(x, y, zb, tri)?;
        let mut cu = Carve::new(indices);
        let t = cu.take(3 * ne, "mesh connectivity")?;
        t.copy_from_slice(tri);
        let kept = cu.take(Self::in_place_len(nn, ne).indices, "mesh indices")?;
        let scratch = cu.take(Self::scratch_len(nn, ne).indices, "mesh node-element lists")?;
        let mut cr = Carve::new(reals);
        let kept_r = cr.take(Self::in_place_len(nn, ne).reals, "mesh reals")?;
        let scratch_r = cr.take(Self::scratch_len(nn, ne).reals, "mesh boundary normals")?;
        Self::new_in_place(
            (x, y, zb),
            t,
            tags.as_flattened(),
            kept_r,
            kept,
            (scratch_r, scratch),
        )
    }

    /// As [`Mesh::new_checked`], building in place: `(x, y, zb)` are the node arrays,
    /// `tri` becomes the mesh's own connectivity (clockwise triangles reoriented in it),
    /// `tags` holds the `[a, b, tag]` triples flat, `reals` and `indices` are at least
    /// [`Mesh::in_place_len`] long, and `scratch` (reals and indices,
    /// [`Mesh::scratch_len`]) is free again when this returns: a device lends it from
    /// storage that later holds the fluid and the particles.
    pub fn new_in_place(
        (x, y, zb): (&'a [R], &'a [R], &'a [R]),
        tri: &'a mut [u32],
        tags: &[u32],
        reals: &'a mut [R],
        indices: &'a mut [u32],
        (scratch_r, scratch): (&mut [R], &mut [u32]),
    ) -> Result<Self> {
        let (nn, ne) = build::check_inputs(x, y, zb, tri)?;
        #[allow(clippy::manual_is_multiple_of)] // MSRV 1.80
        if tags.len() % 3 != 0 {
            return Err(Error::BadMesh {
                what: "tagged edges must be [a, b, tag] triples",
                index: tags.len(),
            });
        }
        let mut cr = Carve::new(reals);
        let mut cu = Carve::new(indices);
        let neigh = cu.take(3 * ne, "mesh neighbours")?;
        let node_flags = cu.take(nn, "mesh node flags")?;
        let mut cs = Carve::new(scratch);
        let csr_elem = cs.take(3 * ne, "mesh node-element list")?;
        let csr_off = cs.take(nn + 1, "mesh node-element offsets")?;
        let ml = cr.take(nn, "mesh lumped areas")?;
        let mut csr = Carve::new(scratch_r);
        let bnx = csr.take(nn, "mesh boundary normals x")?;
        let bny = csr.take(nn, "mesh boundary normals y")?;

        let stats = build::elements(x, y, &mut *tri)?;
        let t: &'a [u32] = tri;
        build::node_elements(t, csr_off, csr_elem, node_flags)?;
        let boundary_edges = build::neighbours(t, csr_off, csr_elem, neigh, node_flags)?;
        build::apply_tags(tags, t, csr_off, csr_elem, neigh)?;
        build::lumped_areas((x, y), t, ml);
        build::boundary_normals((x, y), t, neigh, bnx, bny);
        build::mark_corners((x, y), t, neigh, (bnx, bny), node_flags);

        let quality = MeshQuality {
            min_angle_deg: stats.min_angle_deg,
            min_edge_m: stats.min_edge_m,
            max_edge_m: stats.max_edge_m,
            min_ell_m: stats.min_ell_m,
            area_m2: stats.area_m2,
            boundary_edges,
            reoriented: stats.reoriented,
        };
        Ok(Mesh {
            x,
            y,
            zb,
            tri: t,
            ml,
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
        self.tri.len() / 3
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
    /// P1 coefficients `(b, c)` of element `e` (proven in range), m: ∂N_i/∂x = b_i / 2A,
    /// ∂N_i/∂y = c_i / 2A ([`p1_coefficients`] of its nodes); `None` if out of range.
    #[inline]
    pub fn coefficients(&self, e: usize) -> Option<([R; 3], [R; 3])> {
        let v = self.elem_nodes(e)?;
        Some(p1_coefficients(v, self.x, self.y))
    }
    /// Element length ℓ_e = 2A / longest edge of element `e` (proven in range), m
    /// ([`p1_element_length`]); `None` if out of range.
    #[inline]
    pub fn ell(&self, e: usize) -> Option<R> {
        let v = self.elem_nodes(e)?;
        Some(p1_element_length(v, self.x, self.y))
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
    /// Node flags ([`NODE_BOUNDARY`], [`NODE_CORNER`]).
    pub fn node_flags(&self) -> &[u32] {
        self.node_flags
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
        let (b, c) = p1_coefficients(v, self.x, self.y);
        let two_a = R::from_f64(2.0) * p1_area(b, c);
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
        let (b, c) = p1_coefficients(v, self.x, self.y);
        let two_a = R::from_f64(2.0) * p1_area(b, c);
        let mut gx = R::ZERO;
        let mut gy = R::ZERO;
        for (k, &n) in v.iter().enumerate() {
            gx += b[k] * self.zb[n];
            gy += c[k] * self.zb[n];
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
