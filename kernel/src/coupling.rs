//! Two-way coupling of the fluid and the boulders (paper eq 4, docs/numerics.md §7), and
//! the coupled step.
//!
//! # What the particles see
//! [`MeshTerrain`] presents the finite-element mesh to the DEM as its bed (the planar
//! triangles of the elements around a particle) and its walls (vertical planes through
//! the boundary edges whose tag is a wall); [`FluidFlow`] presents the fluid state at the
//! start of a step as the linear interpolant `Σ N_i(x, y) U_i` of depth, surface and
//! velocity (docs/numerics.md §7).
//!
//! # What the fluid gets back (eq 4)
//! The paper adds `F_D = Σ_p F_FD,p / ΔV` to the momentum equations of the cell that holds
//! the particles. Integrated over a fluid step this is an impulse: the DEM accumulates for
//! each particle the drag impulse `J_p = Σ F_FD Δt_sub` (N·s) it actually applied over its
//! sub-steps, with the element and position the particle had at the step's start, and
//! [`apply_drag_reaction`] takes exactly `−J_p` from the fluid, distributed to the
//! element's three nodes by the shape functions at that position:
//!
//! ```text
//! Δ(M_L,i q_i) = −N_i(x_p) J_p,h / ρ          (i = the nodes of the particle's element)
//! ```
//!
//! Fluid momentum is `ρ Σ_i M_L,i q_i` and `Σ_i N_i = 1`, so the horizontal momentum of
//! fluid plus particles changes only by the external forces (gravity, bed, walls): the
//! exchange itself conserves it to round-off (`tests/coupling.rs`). The vertical drag
//! component has no counterpart in a depth-averaged fluid; it is carried by the bed
//! (hydrostatic pressure), as in the paper's model.

use core::cell::RefCell;

use crate::dem::{Dem, FlowField, FlowSample, Locate, Terrain};
use crate::error::Result;
use crate::fluid::{BoundaryKind, Fluid};
use crate::mesh::{Location, Mesh, BOUNDARY, MAX_TAGS};
use crate::real::Real;

/// Largest number of elements gathered around a particle for bed and wall contacts.
/// Enough for a sphere whose radius is up to about four element sizes; beyond that the
/// outer elements are not searched (the sphere rests on the nearer ones first).
pub const MAX_NEAR_ELEMENTS: usize = 96;

/// Whether the reaction of the drag goes back into the fluid.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum CouplingMode {
    /// Particles feel the fluid and the fluid feels the particles (paper eq 4).
    TwoWay,
    /// Particles feel the fluid; the fluid ignores them.
    OneWay,
}

/// Elements gathered around a particle, in increasing index order.
type Near = heapless::Vec<u32, MAX_NEAR_ELEMENTS>;

/// Walks kept by [`MeshTerrain`] for reuse: one per particle of a small contact cluster,
/// whose members are visited in turn every sub-step.
const WALKS: usize = 8;

/// Largest answer a kept walk holds, elements.
const WALK_IDS: usize = 24;

/// The answer of one walk of [`MeshTerrain::near`], and where it stays the answer.
///
/// The walk from element `s` answers the set `T`: `s` and the elements connected to it by
/// edges through elements that pass the test (the point lies in
/// the element's bounding box grown by the reach). Each test compares the point with four
/// bounds ([`MeshTerrain::bounds`]), so its outcome is unchanged over a box of points:
/// `pass` is where every element of `T` but `s` still passes, `start` where `s` passes,
/// `fail` where every neighbour that the walk rejected still fails (for each, the bound
/// it failed by the widest margin). A later query with the same reach from an element
/// of `T`, at a point in `pass` and `fail` (and in `start` unless it starts from `s`),
/// would walk exactly `T` again: it cannot leave `T` (every neighbour of `T` outside it
/// fails), and every element of `T`, connected, passes. The answer is `T`, bit for bit,
/// from a dozen comparisons instead of a walk.
#[derive(Copy, Clone)]
struct Walk<R> {
    /// The start element `s` and the reach, m.
    from: u32,
    reach: R,
    /// `[x_lo, x_hi, y_lo, y_hi]`, m: inclusive for `pass` and `start`, exclusive for
    /// `fail`.
    pass: [R; 4],
    start: [R; 4],
    fail: [R; 4],
    /// `T`, sorted; `len = 0` for an empty slot.
    ids: [u32; WALK_IDS],
    len: u8,
}

/// No bound: the widest box.
fn unbounded<R: Real>() -> [R; 4] {
    [-R::MAX, R::MAX, -R::MAX, R::MAX]
}

/// Whether `(x, y)` lies in the closed box `b`.
#[inline]
fn in_closed<R: Real>(b: &[R; 4], x: R, y: R) -> bool {
    x >= b[0] && x <= b[1] && y >= b[2] && y <= b[3]
}

impl<R: Real> Walk<R> {
    fn empty() -> Self {
        Walk {
            from: 0,
            reach: R::ZERO,
            pass: unbounded(),
            start: unbounded(),
            fail: unbounded(),
            ids: [0; WALK_IDS],
            len: 0,
        }
    }

    /// Whether this walk answers the query exactly (see [`Walk`]).
    #[inline]
    fn answers(&self, elem: u32, x: R, y: R, reach: R) -> bool {
        let f = &self.fail;
        self.len > 0
            && reach == self.reach
            && in_closed(&self.pass, x, y)
            && x > f[0]
            && x < f[1]
            && y > f[2]
            && y < f[3]
            && (elem == self.from || in_closed(&self.start, x, y))
            && self.ids[..self.len as usize].contains(&elem)
    }
}

/// The kept walks, the slot the next one replaces, and the last query with the slot
/// that answered it (an equal query has the same answer: no test is needed).
struct Walks<R> {
    slot: [Walk<R>; WALKS],
    next: usize,
    last: Option<(NearQuery<R>, usize)>,
}

/// A query of [`MeshTerrain::near`]: start element, point (m) and reach (m).
type NearQuery<R> = (u32, R, R, R);

/// The mesh as terrain for the particles.
pub struct MeshTerrain<'m, 'a, R> {
    mesh: &'m Mesh<'a, R>,
    /// Bit `t` set when boundary tag `t` is a wall.
    wall_tags: u32,
    /// The last walks of [`MeshTerrain::near`], reused when they still answer a query
    /// exactly ([`Walk`]): a particle's bed and wall contacts are gathered one after the
    /// other over the same elements, and again at every sub-step of its cluster, moving
    /// little; the walk is the larger part of their cost.
    walks: RefCell<Walks<R>>,
}

impl<'m, 'a, R: Real> MeshTerrain<'m, 'a, R> {
    /// The terrain of `mesh`, with walls on the tags that `boundary` marks as walls.
    pub fn new(mesh: &'m Mesh<'a, R>, boundary: &[BoundaryKind<R>; MAX_TAGS]) -> Self {
        let mut wall_tags = 0u32;
        for (t, b) in boundary.iter().enumerate() {
            if matches!(b, BoundaryKind::Wall { .. }) {
                wall_tags |= 1 << t;
            }
        }
        MeshTerrain {
            mesh,
            wall_tags,
            walks: RefCell::new(Walks {
                slot: [Walk::empty(); WALKS],
                next: 0,
                last: None,
            }),
        }
    }

    /// `f` of [`MeshTerrain::near`]`(elem, x, y, reach)`, from a kept walk that still
    /// answers it exactly ([`Walk`]), else from a fresh walk (kept when it fits a slot).
    /// The answer is borrowed in place; a query from inside `f` (the walks then busy)
    /// walks afresh.
    fn with_near<T>(&self, elem: u32, x: R, y: R, reach: R, f: impl FnOnce(&[u32]) -> T) -> T {
        let Ok(mut walks) = self.walks.try_borrow_mut() else {
            let mut near = Near::new();
            self.near(elem, x, y, reach, &mut near);
            return f(&near);
        };
        let query = (elem, x, y, reach);
        let k = match walks.last {
            Some((q, k)) if q == query => Some(k),
            _ => walks.slot.iter().position(|w| w.answers(elem, x, y, reach)),
        };
        let k = match k {
            Some(k) => k,
            None => {
                let mut near = Near::new();
                let fail = self.near(elem, x, y, reach, &mut near);
                let kept = match fail {
                    Some(fail) if near.len() <= WALK_IDS && near.len() < MAX_NEAR_ELEMENTS => {
                        self.keep(&mut walks, &near, fail, query)
                    }
                    _ => None,
                };
                let Some(k) = kept else {
                    walks.last = None;
                    drop(walks);
                    return f(&near);
                };
                k
            }
        };
        walks.last = Some((query, k));
        let w = &walks.slot[k];
        f(&w.ids[..w.len as usize])
    }

    /// Keeps the walk `near` of `query` (its `fail` box from [`MeshTerrain::near`]) in the
    /// next slot; returns the slot.
    fn keep(
        &self,
        walks: &mut Walks<R>,
        near: &Near,
        fail: [R; 4],
        (elem, x, y, reach): NearQuery<R>,
    ) -> Option<usize> {
        let mut pass: [R; 4] = unbounded();
        let mut start: [R; 4] = unbounded();
        for &e in near.iter() {
            let b = self.bounds(e as usize, reach);
            let into = if e == elem { &mut start } else { &mut pass };
            *into = [into[0].max(b[0]), into[1].min(b[1]), into[2].max(b[2]), into[3].min(b[3])];
        }
        // The elements of the answer passed (but the start): the box holds the point.
        if !in_closed(&pass, x, y) {
            return None;
        }
        let k = walks.next;
        let w = &mut walks.slot[k];
        w.from = elem;
        w.reach = reach;
        w.pass = pass;
        w.start = start;
        w.fail = fail;
        w.ids[..near.len()].copy_from_slice(near);
        w.len = near.len() as u8;
        walks.next = (k + 1) % WALKS;
        Some(k)
    }

    /// Elements whose bounding box, grown by `reach`, contains `(x, y)`, into `out`: a walk
    /// over edge neighbours from `elem`, in increasing index order. Returns the box where
    /// every neighbour the walk rejected still fails ([`Walk`]); `None` if some rejection
    /// holds on no bound (a NaN point).
    fn near(&self, elem: u32, x: R, y: R, reach: R, out: &mut Near) -> Option<[R; 4]> {
        out.clear();
        let ne = self.mesh.elems();
        if (elem as usize) >= ne {
            return None;
        }
        let _ = out.push(elem);
        let neigh = self.mesh.neighbours();
        let mut fail = Some(unbounded());
        let mut head = 0;
        while head < out.len() {
            let e = out[head] as usize;
            head += 1;
            for k in 0..3 {
                let Some(&n) = neigh.get(3 * e + k) else {
                    continue;
                };
                if n & BOUNDARY != 0 || (n as usize) >= ne {
                    continue;
                }
                if out.contains(&n) {
                    continue;
                }
                let b = self.bounds(n as usize, reach);
                if !in_closed(&b, x, y) {
                    fail = fail.and_then(|f| narrow_to_failure(f, &b, x, y));
                    continue;
                }
                if out.push(n).is_err() {
                    break;
                }
            }
        }
        out.sort_unstable();
        fail
    }

    /// The bounds of element `e`'s test: its bounding box grown by `reach`, `[x_lo, x_hi,
    /// y_lo, y_hi]`, m. `(x, y)` passes when it lies in the closed box.
    #[inline]
    fn bounds(&self, e: usize, reach: R) -> [R; 4] {
        let tri = self.mesh.triangles();
        let (mx, my) = (self.mesh.x(), self.mesh.y());
        let mut lo = (R::MAX, R::MAX);
        let mut hi = (-R::MAX, -R::MAX);
        for k in 0..3 {
            let n = tri[3 * e + k] as usize;
            lo = (lo.0.min(mx[n]), lo.1.min(my[n]));
            hi = (hi.0.max(mx[n]), hi.1.max(my[n]));
        }
        [lo.0 - reach, hi.0 + reach, lo.1 - reach, hi.1 + reach]
    }

    fn vertex(&self, n: usize) -> [R; 3] {
        [self.mesh.x()[n], self.mesh.y()[n], self.mesh.zb()[n]]
    }
}

impl<R: Real> Terrain<R> for MeshTerrain<'_, '_, R> {
    fn locate(&self, x: R, y: R, hint: u32) -> Locate {
        match self.mesh.locate(x, y, hint as usize) {
            Location::Inside { elem, .. } => Locate::Inside(elem as u32),
            Location::Outside { last } => Locate::Outside { last: last as u32 },
        }
    }

    fn for_each_bed_triangle<F: FnMut(u32, [[R; 3]; 3])>(
        &self,
        elem: u32,
        x: R,
        y: R,
        reach: R,
        mut f: F,
    ) {
        let tri = self.mesh.triangles();
        self.with_near(elem, x, y, reach, |near| {
            for &e in near {
                let e = e as usize;
                f(
                    e as u32,
                    [
                        self.vertex(tri[3 * e] as usize),
                        self.vertex(tri[3 * e + 1] as usize),
                        self.vertex(tri[3 * e + 2] as usize),
                    ],
                );
            }
        })
    }

    fn for_each_wall<F: FnMut(u32, [R; 2], [R; 2])>(
        &self,
        elem: u32,
        x: R,
        y: R,
        reach: R,
        mut f: F,
    ) {
        let tri = self.mesh.triangles();
        let neigh = self.mesh.neighbours();
        let (mx, my) = (self.mesh.x(), self.mesh.y());
        self.with_near(elem, x, y, reach, |near| {
            for &e in near {
                let e = e as usize;
                for k in 0..3 {
                    let code = neigh[3 * e + k];
                    if code & BOUNDARY == 0 {
                        continue;
                    }
                    let tag = code & !BOUNDARY;
                    if tag as usize >= MAX_TAGS || self.wall_tags & (1 << tag) == 0 {
                        continue;
                    }
                    // Local edge k joins local nodes k and k+1 of a counter-clockwise
                    // triangle, so the domain lies on its left.
                    let a = tri[3 * e + k] as usize;
                    let b = tri[3 * e + (k + 1) % 3] as usize;
                    f((3 * e + k) as u32, [mx[a], my[a]], [mx[b], my[b]]);
                }
            }
        })
    }
}

/// The open box `fail` narrowed so that the closed box `b`, which `(x, y)` lies outside,
/// stays outside: by the bound that `(x, y)` misses by the widest margin. `None` if it
/// misses none (a NaN coordinate).
fn narrow_to_failure<R: Real>(mut fail: [R; 4], b: &[R; 4], x: R, y: R) -> Option<[R; 4]> {
    // (margin, which bound of `fail`, its new value): x < x_lo keeps x below x_lo, …
    let misses = [
        (x < b[0], b[0] - x, 1, b[0]),
        (x > b[1], x - b[1], 0, b[1]),
        (y < b[2], b[2] - y, 3, b[2]),
        (y > b[3], y - b[3], 2, b[3]),
    ];
    let mut best: Option<(R, usize, R)> = None;
    for (miss, margin, k, v) in misses {
        if miss && best.is_none_or(|(m, _, _)| margin > m) {
            best = Some((margin, k, v));
        }
    }
    let (_, k, v) = best?;
    fail[k] = if k % 2 == 1 { fail[k].min(v) } else { fail[k].max(v) };
    Some(fail)
}

/// The fluid state as the particles see it during one step.
pub struct FluidFlow<'f, 'a, R: Real> {
    fluid: &'f Fluid<'a, R>,
}

impl<'f, 'a, R: Real> FluidFlow<'f, 'a, R> {
    /// A view of `fluid`.
    pub fn new(fluid: &'f Fluid<'a, R>) -> Self {
        FluidFlow { fluid }
    }
}

impl<R: Real> FlowField<R> for FluidFlow<'_, '_, R> {
    fn sample(&self, elem: u32, x: R, y: R) -> FlowSample<R> {
        let mesh = self.fluid.mesh();
        let e = elem as usize;
        let Some(w) = mesh.shape_functions(e, x, y) else {
            return FlowSample::default();
        };
        let depth = self.fluid.depth_at(e, w);
        let tri = mesh.triangles();
        let zb = mesh.zb();
        let mut bed = R::ZERO;
        for k in 0..3 {
            bed += w[k] * zb[tri[3 * e + k] as usize];
        }
        let (u, v) = self.fluid.velocity_at(e, w);
        FlowSample {
            depth,
            eta: bed + depth,
            u,
            v,
        }
    }
}

/// Takes the drag impulses of the last [`Dem::advance`] out of the fluid momentum
/// (paper eq 4 integrated over the step; see the module doc). Particles are visited in
/// index order, each one's three nodes in local order: the result is deterministic.
pub fn apply_drag_reaction<R: Real, const C: usize>(
    dem: &Dem<'_, R, C>,
    fluid: &mut Fluid<'_, R>,
    density: R,
) -> Result<()> {
    for i in 0..dem.len() {
        let Some((j, elem, pos)) = dem.drag_impulse(i) else {
            continue;
        };
        if j[0] == R::ZERO && j[1] == R::ZERO {
            continue;
        }
        let e = elem as usize;
        let (nodes, w) = {
            let mesh = fluid.mesh();
            let Some(w) = mesh.shape_functions(e, pos[0], pos[1]) else {
                continue;
            };
            let tri = mesh.triangles();
            ([tri[3 * e], tri[3 * e + 1], tri[3 * e + 2]], w)
        };
        for k in 0..3 {
            fluid.add_momentum(
                nodes[k] as usize,
                -w[k] * j[0] / density,
                -w[k] * j[1] / density,
            )?;
        }
    }
    Ok(())
}
