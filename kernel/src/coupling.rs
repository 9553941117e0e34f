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
/// whose members are visited in turn every sub-step. A walk goes to the slot named by its
/// start element and reach (a particle's radius), so that the members of a cluster larger
/// than the slots do not evict each other in turn.
const WALKS: usize = 6;

/// Largest answer a kept walk holds, elements.
const WALK_IDS: usize = 12;

/// The answer of one walk ([`MeshTerrain::walk`]), and where it stays the answer.
///
/// The walk from element `s` answers the set `T`: `s` and the elements connected to it by
/// edges through elements that pass the test (the point lies in
/// the element's bounding box grown by the reach). Each test compares the point with four
/// bounds ([`MeshTerrain::bounds`]), so its outcome is unchanged over a box of points:
/// `pass` is where every element of `T` but `s` still passes, `fail` where every
/// neighbour that the walk rejected still fails (for each, the bound it failed by the
/// widest margin). A later query from `s` with the same reach, at a point in `pass` and
/// `fail`, would walk exactly `T` again: it cannot leave `T` (every neighbour of `T`
/// outside it fails), and every element of `T`, connected to `s` within `T`, passes. The
/// answer is `T`, bit for bit, from a dozen comparisons instead of a walk.
#[derive(Copy, Clone)]
struct Walk<R> {
    /// The start element `s` and the reach, m.
    from: u32,
    reach: R,
    /// `[x_lo, x_hi, y_lo, y_hi]`, m: inclusive for `pass`, exclusive for `fail`.
    pass: [R; 4],
    fail: [R; 4],
    /// `T`, sorted; `len = 0` for an empty slot.
    ids: [u32; WALK_IDS],
    len: u8,
    /// The last walk from `from` with `reach` did not fit: the next one walks into the
    /// full buffer at once.
    wide: bool,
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
            fail: unbounded(),
            ids: [0; WALK_IDS],
            len: 0,
            wide: false,
        }
    }

    /// Whether this walk answers the query exactly (see [`Walk`]).
    #[inline]
    fn answers(&self, elem: u32, x: R, y: R, reach: R) -> bool {
        let f = &self.fail;
        self.len > 0
            && elem == self.from
            && reach == self.reach
            && in_closed(&self.pass, x, y)
            && x > f[0]
            && x < f[1]
            && y > f[2]
            && y < f[3]
    }

    /// The slot of a walk from `elem` with `reach`.
    fn slot(elem: u32, reach: R) -> usize {
        let h = (elem as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ reach.canonical_bits();
        let h = h ^ (h >> 29) ^ (h >> 47);
        (h % WALKS as u64) as usize
    }
}

/// The kept walks, and the last query with the slot that answered it (an equal query has
/// the same answer: no test is needed).
struct Walks<R> {
    slot: [Walk<R>; WALKS],
    last: Option<(NearQuery<R>, usize)>,
}

/// A near-element query: start element, point (m) and reach (m).
type NearQuery<R> = (u32, R, R, R);

/// Where a walk into a buffer smaller than [`MAX_NEAR_ELEMENTS`] was cut: expanding
/// element `out[at]`, at its local edge `edge`, whose neighbour `pending` passed but did
/// not fit.
#[derive(Copy, Clone)]
struct Cut {
    at: usize,
    edge: usize,
    pending: u32,
}

/// The mesh as terrain for the particles.
pub struct MeshTerrain<'m, 'a, R> {
    mesh: &'m Mesh<'a, R>,
    /// Bit `t` set when boundary tag `t` is a wall.
    wall_tags: u32,
    /// The last walks ([`MeshTerrain::walk`]), reused when they still answer a query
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
                last: None,
            }),
        }
    }

    /// `f` of the elements whose bounding box, grown by `reach`, contains `(x, y)`, walked
    /// over edge neighbours from `elem` ([`MeshTerrain::walk`]), in increasing index
    /// order: from a kept walk that still answers it exactly ([`Walk`]), else from a fresh walk (kept when it fits a slot).
    /// The answer is borrowed in place; a query from inside `f` (the walks then busy)
    /// walks afresh.
    fn with_near<T>(&self, elem: u32, x: R, y: R, reach: R, f: impl FnOnce(&[u32]) -> T) -> T {
        let Ok(mut walks) = self.walks.try_borrow_mut() else {
            return self.wide_near(elem, x, y, reach, None, f);
        };
        let query = (elem, x, y, reach);
        let k = Walk::slot(elem, reach);
        let hit = match walks.last {
            Some((q, _)) if q == query => true,
            _ => walks.slot[k].answers(elem, x, y, reach),
        };
        if !hit {
            let w = &mut walks.slot[k];
            // The last walk from here did not fit a slot: the full buffer at once.
            if w.wide && w.from == elem && w.reach == reach || (elem as usize) >= self.mesh.elems()
            {
                walks.last = None;
                drop(walks);
                return self.wide_near(elem, x, y, reach, None, f);
            }
            let mut near = heapless::Vec::<u32, WALK_IDS>::new();
            let _ = near.push(elem);
            let mut boxes = (unbounded(), Some(unbounded()));
            if let Some(cut) =
                self.walk::<WALK_IDS, true>(x, y, reach, &mut near, (0, 0), &mut boxes)
            {
                // The slot's buffer is full: the walk goes on in the full one.
                *w = Walk {
                    from: elem,
                    reach,
                    wide: true,
                    ..Walk::empty()
                };
                walks.last = None;
                drop(walks);
                return self.wide_near(elem, x, y, reach, Some((&near, cut)), f);
            }
            near.sort_unstable();
            let (pass, fail) = boxes;
            // The elements of the answer passed (but the start): `pass` holds the point.
            match fail {
                Some(fail) if in_closed(&pass, x, y) => {
                    *w = Walk {
                        from: elem,
                        reach,
                        pass,
                        fail,
                        ids: [0; WALK_IDS],
                        len: near.len() as u8,
                        wide: false,
                    };
                    w.ids[..near.len()].copy_from_slice(&near);
                }
                _ => {
                    walks.last = None;
                    drop(walks);
                    return f(&near);
                }
            }
        }
        walks.last = Some((query, k));
        let w = &walks.slot[k];
        f(&w.ids[..w.len as usize])
    }

    /// `f` of that answer walked into a buffer of [`MAX_NEAR_ELEMENTS`], kept nowhere:
    /// from the start, or on from where a walk into a smaller buffer was cut (its
    /// elements so far and the cut). Its own frame: the buffer is on the stack only for
    /// the walks that need it.
    #[inline(never)]
    fn wide_near<T>(
        &self,
        elem: u32,
        x: R,
        y: R,
        reach: R,
        from: Option<(&[u32], Cut)>,
        f: impl FnOnce(&[u32]) -> T,
    ) -> T {
        let mut near = Near::new();
        let mut none = (unbounded(), None);
        match from {
            None => {
                if (elem as usize) < self.mesh.elems() {
                    let _ = near.push(elem);
                    self.walk::<MAX_NEAR_ELEMENTS, false>(
                        x,
                        y,
                        reach,
                        &mut near,
                        (0, 0),
                        &mut none,
                    );
                }
            }
            Some((part, cut)) => {
                // Both fit: `part` is shorter than the full buffer.
                let _ = near.extend_from_slice(part);
                let _ = near.push(cut.pending);
                let at = (cut.at, cut.edge + 1);
                self.walk::<MAX_NEAR_ELEMENTS, false>(x, y, reach, &mut near, at, &mut none);
            }
        }
        near.sort_unstable();
        f(&near)
    }

    /// The walk over edge neighbours, breadth first, from element
    /// `out[at.0]`'s local edge `at.1` on (`out` holds the start element and what the walk
    /// found so far, in the order found). An element joins `out` when `(x, y)` passes its
    /// test ([`MeshTerrain::bounds`]). With `TRACK`, `boxes` narrows to where every element
    /// that joined still passes and where every rejected neighbour still fails ([`Walk`];
    /// `None` if some rejection holds on no bound, a NaN point). A buffer of
    /// [`MAX_NEAR_ELEMENTS`] that fills stops the answer there; a smaller one returns
    /// where it was cut, to go on in a larger one.
    fn walk<const N: usize, const TRACK: bool>(
        &self,
        x: R,
        y: R,
        reach: R,
        out: &mut heapless::Vec<u32, N>,
        (mut at, mut edge): (usize, usize),
        boxes: &mut ([R; 4], Option<[R; 4]>),
    ) -> Option<Cut> {
        let ne = self.mesh.elems();
        let neigh = self.mesh.neighbours();
        while at < out.len() {
            let e = out[at] as usize;
            for k in edge..3 {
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
                    if TRACK {
                        boxes.1 = boxes.1.and_then(|f| narrow_to_failure(f, &b, x, y));
                    }
                    continue;
                }
                if TRACK {
                    let p = &mut boxes.0;
                    *p = [
                        p[0].max(b[0]),
                        p[1].min(b[1]),
                        p[2].max(b[2]),
                        p[3].min(b[3]),
                    ];
                }
                if out.push(n).is_err() {
                    if N < MAX_NEAR_ELEMENTS {
                        return Some(Cut {
                            at,
                            edge: k,
                            pending: n,
                        });
                    }
                    break;
                }
            }
            at += 1;
            edge = 0;
        }
        None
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
    fail[k] = if k % 2 == 1 {
        fail[k].min(v)
    } else {
        fail[k].max(v)
    };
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
