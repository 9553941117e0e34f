//! The fluid phase: depth-averaged flow of the mud on P1 triangles (paper eqs 1-3, 5-11),
//! in the conservative form recommended by the prototypes (methods "Read first/second").
//!
//! # Equations
//! Nodal depth H, m, and unit discharge q = (Hu, Hv), m²/s, over the bed z_b; η = z_b + H:
//!
//! ```text
//! ∂H/∂t + ∇·q = 0                                               (paper eq 1)
//! ∂q/∂t + ∇·(q ⊗ u) + g H ∇η = −g H S_f(H, |u|) u/|u| − F_D/ρ    (eqs 2-3 in q = Hu form)
//! ```
//!
//! with S_f from [`Rheology`] (eqs 5-11) and the velocity desingularised as
//! `u = 2 H q / (H² + max(H, h_min)²)` (exact q/H for H ≥ h_min). The paper's own velocity
//! form (`∂u/∂t + u·∇u + g∇η = …`) is kept as [`MomentumForm::Velocity`]: it is documented
//! (1D prototype, methods "Read first" 1) to converge to the wrong weak solution at shocks
//! (Stoker plateau 0.447 instead of 0.396); `stoker_velocity_form_wrong_plateau` in
//! `tests/fluid_analytical.rs` pins that.
//!
//! # Discretisation (methods §1.2-1.3, 2D prototype "Recommendations")
//! Four restarted stages α_k = 1/4, 1/3, 1/2, 1:
//! `M_L U^(k) = M̃ Uⁿ − α_k Δt R(U^(k−1))`, `M̃ = e M_L + (1−e) M_C`.
//! - **Continuity as transfers.** Per element and pair (i, j) ∈ {(0,1), (1,2), (2,0)}:
//!   `G_i = A q̄·∇N_i`, transfer rate `F_ij = (G_j − G_i)/3` from i to j (the median-dual
//!   flux), plus the lumping transfer `(1−e)(A/12)(ηⁿ_i − ηⁿ_j)` (blocked out of dry nodes,
//!   off in elements whose three nodes are arrested by a yield stress). Each node's total
//!   outflow per stage (including free outflow through the boundary) is capped at its
//!   available volume `M_L,i Hⁿ_i`. Mass is exact to round-off and H ≥ 0.
//! - **Momentum** rides on the same limited transfers with the central face velocity
//!   `(u_i + u_j)/2` ([`MomentumForm::ConservativeDonor`]: the source's uⁿ, and each
//!   lumping transfer at most `(A/6) Hⁿ_donor min(1, Δt s_e/ℓ_e)`); gravity is Galerkin weighted, `g (A/12)(H_i + ΣH) ∇η*`, with
//!   `η*_dry = min(η_dry, mean wet η)` in partly dry elements.
//! - **Friction** per node and stage through [`Rheology::friction_factor`] with the stage
//!   length `α_k Δt` (implicit: stops a flow, never reverses it).
//! - **Thin and dry nodes.** Where H < 10 h_min, |u| ≤ the largest |uⁿ| of the node and its
//!   neighbours; a dry node (H ≤ h_min) takes Σq/ΣH of its wet neighbours (counted once per
//!   shared element), or 0.
//! - **Optional Lapidus viscosity** `ν_e = c · 2A · ‖∇u‖_F` as edge conductances
//!   `ν_e (−b_i b_j − c_i c_j)/(4A)` on η* (mass) and on u weighted by min(H_i, H_j)
//!   (momentum); off where the element's min H < 10 h_min.
//! - **Time step** `Δt = Cr · min_e ℓ_e / max_i∈e(|u_i| + √(g H_i))` ([`Fluid::stable_dt`]),
//!   Cr ≤ [`COURANT_MAX`]; [`Fluid::advance`] also bounds it by the inflow's critical
//!   speed and halves a step whose end-of-step Courant number exceeds the limit.
//!
//! # Boundaries (by tag, [`BoundaryKind`])
//! - `Wall { slip }`: normal velocity 0, tangential × `slip` (paper's 90 % slip is 0.9);
//!   corners V = 0 (methods §2).
//! - `Inflow`: discharge Q(t) (m³/s, from [`Forcing`], e.g. a [`Hydrograph`]) spread over
//!   the tag's nodes by boundary length; it enters with the critical velocity
//!   `(g Q/L)^{1/3}` along the inward normal. Its concentration Cv is carried into the
//!   ledger (sediment volume in).
//! - `Outflow`: free outflow, flux `(L/2) max(q·n, 0)` per node, taking its momentum.
//! - `Stage`: prescribed water level η(t), m: H = max(η − z_b, 0) at the tag's nodes; the
//!   volume this adds or removes is booked to the tag. The velocity there is taken from
//!   the wet interior neighbours (Σq/ΣH, zero gradient), like a dry front node.
//!
//! # Activity
//! A node is *touched* if it lies in an element with Hⁿ > 0 at some node (or receives
//! inflow or a stage). Elements with no touched node are skipped: they exchange exactly
//! nothing in the step (every transfer there has a source with zero available volume, and
//! every depth stays 0), so skipping them changes no bit of the result.
//!
//! # Known limitations (measured, see `tests/fluid_*.rs`)
//! - On meshes whose wall rows are not mirror-symmetric (every cell cut by the same '/'
//!   diagonal), `(M_C − M_L)η` of a *linear* η does not vanish at wall nodes
//!   (`2Δη·A/12` per node), so the lumping drives a spurious cross-channel exchange in
//!   sloping channel flow: steady uniform flow ran 0.3 % below the friction law's speed on
//!   such a mesh, exact (1e-14) with alternating diagonals.
//! - The √ arrested Bingham deposit needs a ~5 % yield margin to stay exactly still on
//!   the 2D strip (the discrete balance is worst at the two nodes behind the front), not
//!   the 2 % the 1D prototype reported.
//! - The global time step is set by the worst element; the lumping diffusion scales with
//!   1/Δt (2D prototype finding 6). No local time stepping.
//! - Free outflow uses the lumped boundary flux (L/2) q_i·n (first order); the inflow
//!   enters at the critical velocity; a stage node takes its velocity from the interior.
//!
//! # Coupling
//! Fluid momentum is `ρ Σ_i M_L,i q_i`. [`Fluid::add_momentum`] adds `Δ(M_L q)` to a node
//! (m⁴/s; an impulse J in N·s is `J/ρ`), so the DEM can take drag exactly out of the fluid.
//! [`Fluid::velocity_at`] interpolates nodal velocities with the shape functions (methods
//! §7).

// `!(a > b)` is deliberate throughout: a NaN must fail every admission test.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Structure-of-arrays loops index several arrays by the same node or element number.
#![allow(clippy::needless_range_loop)]

use crate::error::{Error, Result};
use crate::mesh::{Mesh, StorageLen, BOUNDARY, MAX_TAGS};
use crate::real::Real;
use crate::rheology::Rheology;
use crate::storage::{Carve, Tally};

/// Stage coefficients of the four-step scheme (methods §1.3).
pub const ALPHAS: [f64; 4] = [0.25, 1.0 / 3.0, 0.5, 1.0];
/// Thin-node factor: the velocity cap acts where H < `THIN_FACTOR · h_min` (prototypes).
pub const THIN_FACTOR: f64 = 10.0;
/// Largest admissible Courant number Cr = (|u| + √(gH)) Δt / ℓ_e, ℓ_e = 2A / longest
/// edge: the linear stability limit of the four-stage scheme as the 2D prototype measured
/// it (stable to 2.85, unstable at 3.0, e = 0.8 and 0.9; its finding 7 and test 6), the
/// 1D von Neumann value at e = 0.9 (methods §1.4; 2.83 = 2√2 at e = 1, 2.90 at e = 0.5).
/// [`FluidParams::validate`] refuses a larger `courant`; [`Fluid::advance`] halves a step
/// whose Courant number measured on the end-of-step state exceeds it. (With e = 1,
/// Cr ∈ (2.83, 2.85] is within 0.7 % past that e's linear limit.)
pub const COURANT_MAX: f64 = 2.85;
/// Halvings of the step [`Fluid::advance`] tries before it reports [`Error::Unstable`].
pub const MAX_STEP_HALVINGS: usize = 4;

/// Which momentum equation is solved.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum MomentumForm {
    /// q = Hu, advected on the limited mass transfers (default; converges to the shallow
    /// water weak solution).
    Conservative,
    /// The paper's velocity form (eqs 2-3) with Galerkin group advection and lumping of u.
    /// Known to get shocks wrong (Stoker plateau 0.447 instead of 0.396).
    Velocity,
    /// q = Hu like [`MomentumForm::Conservative`], but each limited transfer carries the
    /// start-of-step velocity uⁿ of its source node (donor cell) instead of the central
    /// (u_i + u_j)/2 of the stage. A node's new velocity from advection is then a convex
    /// combination of uⁿ of itself and its sources: no advective speed above the largest
    /// |uⁿ| around, and advection never adds kinetic energy (Jensen). It removes the
    /// spurious speeds of fast, steep and receding fronts (finding 1 of
    /// `docs/stability.md`) at the price of first-order upwind diffusion: Ritter L1
    /// +57 % at nx = 200. This form also limits each lumping transfer to what a wave of
    /// the element's speed sweeps out of the donor in Δt, so thin films move per second,
    /// not per step (finding 3 there).
    ConservativeDonor,
}

/// Boundary condition of one tag.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum BoundaryKind<R> {
    /// Wall: normal velocity 0, tangential velocity × `slip` ∈ [0, 1].
    Wall {
        /// Slip factor (1 = free slip, 0 = no slip).
        slip: R,
    },
    /// Inflow of the discharge in [`Forcing::discharge_m3s`].
    Inflow,
    /// Free outflow.
    Outflow,
    /// Prescribed water level [`Forcing::stage_m`].
    Stage,
}

const ROLE_NONE: u32 = 0;
const ROLE_WALL: u32 = 1;
const ROLE_OUTFLOW: u32 = 2;
const ROLE_INFLOW: u32 = 3;
const ROLE_STAGE: u32 = 4;
const ROLE_CORNER: u32 = 1 << 16;

impl<R> BoundaryKind<R> {
    fn code(&self) -> u32 {
        match self {
            BoundaryKind::Wall { .. } => ROLE_WALL,
            BoundaryKind::Outflow => ROLE_OUTFLOW,
            BoundaryKind::Inflow => ROLE_INFLOW,
            BoundaryKind::Stage => ROLE_STAGE,
        }
    }
}

/// Solver parameters, SI units.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct FluidParams<R> {
    /// Gravity g, m/s².
    pub gravity: R,
    /// Selective-lumping weight e ∈ [0.5, 1] (methods §1.2; 0.8 recommended).
    pub lumping: R,
    /// Courant number Cr, 0 < Cr ≤ [`COURANT_MAX`] (0.5 recommended, 2D prototype
    /// finding 7; nonlinear dry-bed runs of the prototype failed from 1.25).
    pub courant: R,
    /// Dry threshold h_min, m (1e-3 … 1e-4 of the typical depth, 1D prototype 5).
    pub h_min: R,
    /// Lapidus coefficient c (0 = off).
    pub lapidus: R,
    /// Momentum equation.
    pub momentum: MomentumForm,
    /// Bed friction law; `None` = frictionless.
    pub rheology: Option<Rheology<R>>,
    /// Boundary condition of each tag.
    pub boundary: [BoundaryKind<R>; MAX_TAGS],
    /// A step shorter than this, s, is a collapse ([`Error::Unstable`]).
    pub dt_min: R,
    /// Largest step, s (also the step of a fully dry domain).
    pub dt_max: R,
}

impl<R: Real> Default for FluidParams<R> {
    fn default() -> Self {
        FluidParams {
            gravity: R::from_f64(crate::rheology::GRAVITY),
            lumping: R::from_f64(0.8),
            courant: R::from_f64(0.5),
            h_min: R::from_f64(1e-3),
            lapidus: R::ZERO,
            momentum: MomentumForm::Conservative,
            rheology: None,
            boundary: [BoundaryKind::Wall { slip: R::ONE }; MAX_TAGS],
            dt_min: R::from_f64(1e-9),
            dt_max: R::from_f64(1e3),
        }
    }
}

impl<R: Real> FluidParams<R> {
    /// Checks ranges and finiteness.
    pub fn validate(&self) -> Result<()> {
        let chk = |v: R, what: &'static str, expected: &'static str, ok: bool| {
            if !v.is_finite() {
                Err(Error::NonFinite { what, index: 0 })
            } else if !ok {
                Err(Error::BadParameter { what, expected })
            } else {
                Ok(())
            }
        };
        chk(self.gravity, "gravity", "> 0 m/s^2", self.gravity > R::ZERO)?;
        chk(
            self.lumping,
            "lumping",
            "e in [0, 1]",
            self.lumping >= R::ZERO && self.lumping <= R::ONE,
        )?;
        chk(
            self.courant,
            "courant",
            "0 < Cr <= 2.85 (COURANT_MAX, the linear stability limit of the four-stage scheme)",
            self.courant > R::ZERO && self.courant <= R::from_f64(COURANT_MAX),
        )?;
        chk(self.h_min, "h_min", "> 0 m", self.h_min > R::ZERO)?;
        chk(self.lapidus, "lapidus", ">= 0", self.lapidus >= R::ZERO)?;
        chk(self.dt_min, "dt_min", "> 0 s", self.dt_min > R::ZERO)?;
        chk(
            self.dt_max,
            "dt_max",
            ">= dt_min",
            self.dt_max >= self.dt_min,
        )?;
        for b in self.boundary.iter() {
            if let BoundaryKind::Wall { slip } = *b {
                chk(
                    slip,
                    "wall slip",
                    "in [0, 1]",
                    slip >= R::ZERO && slip <= R::ONE,
                )?;
            }
        }
        if let Some(r) = &self.rheology {
            r.validate()?;
        }
        Ok(())
    }
}

/// Time-varying boundary inputs for one step, per tag (the kernel never reads a clock).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Forcing<R> {
    /// Inflow discharge Q, m³/s (tags of kind `Inflow`; must be ≥ 0).
    pub discharge_m3s: [R; MAX_TAGS],
    /// Volume concentration Cv of the inflow, fraction (booked in the ledger).
    pub cv: [R; MAX_TAGS],
    /// Prescribed water level, m (tags of kind `Stage`).
    pub stage_m: [R; MAX_TAGS],
}

impl<R: Real> Default for Forcing<R> {
    fn default() -> Self {
        Forcing {
            discharge_m3s: [R::ZERO; MAX_TAGS],
            cv: [R::ZERO; MAX_TAGS],
            stage_m: [R::ZERO; MAX_TAGS],
        }
    }
}

/// Boundary inputs as a function of time, s, for [`Fluid::advance`], which reads them at
/// the start, end and midpoint of a candidate step (it chooses the step, so the caller
/// cannot know when to evaluate a hydrograph). A plain [`Forcing`] is constant in time; a
/// closure `Fn(t) -> Result<Forcing>` is a time-varying source.
pub trait ForcingSource<R> {
    /// The boundary inputs at time `t`, s.
    fn forcing_at(&self, t: R) -> Result<Forcing<R>>;
}

impl<R: Real> ForcingSource<R> for Forcing<R> {
    fn forcing_at(&self, _t: R) -> Result<Forcing<R>> {
        Ok(*self)
    }
}

impl<R: Real, F: Fn(R) -> Result<Forcing<R>>> ForcingSource<R> for F {
    fn forcing_at(&self, t: R) -> Result<Forcing<R>> {
        self(t)
    }
}

/// A hydrograph: borrowed `(t s, Q m³/s, Cv)` points, linearly interpolated, held
/// constant outside its time range.
#[derive(Copy, Clone, Debug)]
pub struct Hydrograph<'a, R> {
    points: &'a [[R; 3]],
}

impl<'a, R: Real> Hydrograph<'a, R> {
    /// Validates: at least one point, finite, strictly increasing times, Q ≥ 0,
    /// 0 ≤ Cv < 1.
    pub fn new(points: &'a [[R; 3]]) -> Result<Self> {
        if points.is_empty() {
            return Err(Error::BadParameter {
                what: "hydrograph",
                expected: "at least one (t, Q, Cv) point",
            });
        }
        for (i, p) in points.iter().enumerate() {
            if !(p[0].is_finite() && p[1].is_finite() && p[2].is_finite()) {
                return Err(Error::NonFinite {
                    what: "hydrograph point",
                    index: i,
                });
            }
            if p[1] < R::ZERO || p[2] < R::ZERO || !(p[2] < R::ONE) {
                return Err(Error::BadParameter {
                    what: "hydrograph point",
                    expected: "Q >= 0 and 0 <= Cv < 1",
                });
            }
            if i > 0 && !(p[0] > points[i - 1][0]) {
                return Err(Error::BadParameter {
                    what: "hydrograph times",
                    expected: "strictly increasing",
                });
            }
        }
        Ok(Hydrograph { points })
    }

    /// `(Q, Cv)` at time `t`, s.
    pub fn at(&self, t: R) -> (R, R) {
        let p = self.points;
        let first = p[0];
        if !(t > first[0]) {
            return (first[1], first[2]);
        }
        for w in p.windows(2) {
            let (a, b) = (w[0], w[1]);
            if t <= b[0] {
                let s = (t - a[0]) / (b[0] - a[0]);
                return (a[1] + s * (b[1] - a[1]), a[2] + s * (b[2] - a[2]));
            }
        }
        let last = p[p.len() - 1];
        (last[1], last[2])
    }
}

/// What one step did, for the caller's log and balance checks.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct Ledger {
    /// Time at the end of the step, s.
    pub t_s: f64,
    /// Step length, s.
    pub dt_s: f64,
    /// Elements with at least one node wetter than h_min at the start of the step.
    pub wet_elements: usize,
    /// Elements computed (the rest were skipped as dry).
    pub active_elements: usize,
    /// Volume in the domain Σ M_L H at the end of the step, m³.
    pub volume_m3: f64,
    /// Volume entered during the step, per tag, m³.
    pub volume_in_m3: [f64; MAX_TAGS],
    /// Volume left during the step, per tag, m³.
    pub volume_out_m3: [f64; MAX_TAGS],
    /// Sediment volume entered (Q·Cv·Δt), per tag, m³.
    pub sediment_in_m3: [f64; MAX_TAGS],
    /// Largest nodal speed |u| at the end of the step, m/s.
    pub max_speed_ms: f64,
    /// Smallest nodal depth at the end of the step, m.
    pub min_depth_m: f64,
    /// Node-stages whose outflow was limited by the available volume.
    pub limited_node_stages: usize,
    /// Times [`Fluid::advance`] halved the step because the Courant number measured on
    /// the end-of-step state exceeded [`COURANT_MAX`].
    pub halvings: usize,
}

/// The fluid state and its solver (see the module doc).
#[derive(Debug)]
pub struct Fluid<'a, R: Real> {
    mesh: &'a Mesh<'a, R>,
    p: FluidParams<R>,
    rheo: Rheology<R>,
    has_rheo: bool,
    has_yield: bool,
    h: &'a mut [R],
    qx: &'a mut [R],
    qy: &'a mut [R],
    h0: &'a mut [R],
    qx0: &'a mut [R],
    qy0: &'a mut [R],
    ux: &'a mut [R],
    uy: &'a mut [R],
    cap: &'a mut [R],
    pout: &'a mut [R],
    dm: &'a mut [R],
    dqx: &'a mut [R],
    dqy: &'a mut [R],
    bhalf: &'a mut [R],
    bnx: &'a mut [R],
    bny: &'a mut [R],
    tr: &'a mut [R],
    lump: &'a mut [R],
    role: &'a mut [u32],
    mark: &'a mut [u32],
    active: &'a mut [u32],
    inflow_len: [R; MAX_TAGS],
    /// Smallest ℓ_e of the elements with a node on each inflow tag, m.
    inflow_ell: [R; MAX_TAGS],
    /// `min(dt_max, min_e Cr ℓ_e / s_e)` of the current state, when known (set at the end
    /// of an accepted [`Fluid::advance`], cleared by every other change of the state).
    next_dt: Option<R>,
    n_active: usize,
}

/// Number of real arrays per node in the fluid storage.
const NODE_REALS: usize = 16;
/// Reals per element: the three pair transfers of a stage and the three lumping
/// transfers of the step.
const ELEM_REALS: usize = 6;

/// The factor `2H / (H² + max(H, h_min)²)` of [`desing`].
#[inline]
fn desing_factor<R: Real>(h: R, hmin: R) -> R {
    let hs = h.max(hmin);
    R::from_f64(2.0) * h / (h * h + hs * hs)
}

/// Desingularised velocity u = 2 H q / (H² + max(H, h_min)²) (2D prototype): q/H for
/// H ≥ h_min (to round-off), → 0 as H → 0.
#[inline]
fn desing<R: Real>(q: R, h: R, hmin: R) -> R {
    desing_factor(h, hmin) * q
}

impl<'a, R: Real> Fluid<'a, R> {
    /// Storage for a fluid on a mesh of `nodes` nodes and `elems` elements: 16 reals and 2
    /// indices per node, 6 reals and 1 index per element.
    pub fn storage_len(nodes: usize, elems: usize) -> StorageLen {
        let mut r = Tally::default();
        r.add(NODE_REALS * nodes).add(ELEM_REALS * elems);
        let mut u = Tally::default();
        u.add(2 * nodes).add(elems);
        StorageLen {
            reals: r.count,
            indices: u.count,
        }
    }

    /// A fluid at rest and dry on `mesh`, with storage carved from `reals` and `indices`.
    pub fn new(
        mesh: &'a Mesh<'a, R>,
        params: FluidParams<R>,
        reals: &'a mut [R],
        indices: &'a mut [u32],
    ) -> Result<Self> {
        params.validate()?;
        let nn = mesh.nodes();
        let ne = mesh.elems();
        let mut cr = Carve::new(reals);
        let mut cu = Carve::new(indices);
        let mut take = |what| cr.take(nn, what);
        let h = take("fluid H")?;
        let qx = take("fluid qx")?;
        let qy = take("fluid qy")?;
        let h0 = take("fluid H^n")?;
        let qx0 = take("fluid qx^n")?;
        let qy0 = take("fluid qy^n")?;
        let ux = take("fluid u")?;
        let uy = take("fluid v")?;
        let cap = take("fluid thin cap")?;
        let pout = take("fluid outflow sums")?;
        let dm = take("fluid mass change")?;
        let dqx = take("fluid momentum change x")?;
        let dqy = take("fluid momentum change y")?;
        let bhalf = take("fluid boundary half lengths")?;
        let bnx = take("fluid boundary normal x")?;
        let bny = take("fluid boundary normal y")?;
        let tr = cr.take(3 * ne, "fluid transfers")?;
        let lump = cr.take(3 * ne, "fluid lumping transfers")?;
        let role = cu.take(nn, "fluid node roles")?;
        let mark = cu.take(nn, "fluid node marks")?;
        let active = cu.take(ne, "fluid active elements")?;
        for s in [
            &mut *h,
            &mut *qx,
            &mut *qy,
            &mut *h0,
            &mut *qx0,
            &mut *qy0,
            &mut *ux,
            &mut *uy,
            &mut *cap,
            &mut *pout,
            &mut *dm,
            &mut *dqx,
            &mut *dqy,
            &mut *bhalf,
            &mut *bnx,
            &mut *bny,
        ] {
            s.fill(R::ZERO);
        }
        tr.fill(R::ZERO);
        lump.fill(R::ZERO);
        role.fill(ROLE_NONE);
        mark.fill(0);
        active.fill(0);

        // Node roles: the highest-priority boundary kind among the node's boundary edges
        // (stage > inflow > outflow > wall), with the tag of the first such edge.
        let tri = mesh.triangles();
        let neigh = mesh.neighbours();
        let (x, y) = (mesh.x(), mesh.y());
        for e in 0..ne {
            for k in 0..3 {
                let nb = neigh[3 * e + k];
                if nb & BOUNDARY == 0 {
                    continue;
                }
                let tag = (nb & !BOUNDARY) as usize;
                let code = params.boundary[tag % MAX_TAGS].code();
                for &v in &[tri[3 * e + k], tri[3 * e + (k + 1) % 3]] {
                    let v = v as usize;
                    if code > (role[v] >> 8) & 0xff {
                        role[v] = (code << 8) | tag as u32;
                    }
                }
            }
        }
        // Half lengths and normals over the edges of the node's own kind.
        for e in 0..ne {
            for k in 0..3 {
                let nb = neigh[3 * e + k];
                if nb & BOUNDARY == 0 {
                    continue;
                }
                let tag = (nb & !BOUNDARY) as usize;
                let code = params.boundary[tag % MAX_TAGS].code();
                let a = tri[3 * e + k] as usize;
                let b = tri[3 * e + (k + 1) % 3] as usize;
                let nx = y[b] - y[a];
                let ny = x[a] - x[b];
                let l = (nx.sq() + ny.sq()).sqrt();
                for &v in &[a, b] {
                    if (role[v] >> 8) & 0xff == code {
                        bhalf[v] += R::from_f64(0.5) * l;
                        bnx[v] += nx;
                        bny[v] += ny;
                    }
                }
            }
        }
        for i in 0..nn {
            let n2 = bnx[i].sq() + bny[i].sq();
            let mut l = n2.sqrt();
            if l > R::ZERO {
                // One Newton step: unit length to round-off even with an approximate sqrt.
                l = R::from_f64(0.5) * (l + n2 / l);
                bnx[i] /= l;
                bny[i] /= l;
            }
        }
        // Corners: a wall node whose wall edges turn by more than CORNER_ANGLE_DEG from its
        // mean wall normal gets V = 0 (methods §2).
        let cos_corner = R::from_f64(libm::cos(crate::mesh::CORNER_ANGLE_DEG.to_radians()));
        for e in 0..ne {
            for k in 0..3 {
                let nb = neigh[3 * e + k];
                if nb & BOUNDARY == 0 {
                    continue;
                }
                let tag = (nb & !BOUNDARY) as usize;
                let code = params.boundary[tag % MAX_TAGS].code();
                if code != ROLE_WALL {
                    continue;
                }
                let a = tri[3 * e + k] as usize;
                let b = tri[3 * e + (k + 1) % 3] as usize;
                let nx = y[b] - y[a];
                let ny = x[a] - x[b];
                let l = (nx.sq() + ny.sq()).sqrt();
                for &v in &[a, b] {
                    if (role[v] >> 8) & 0xff == ROLE_WALL
                        && (nx * bnx[v] + ny * bny[v]) / l < cos_corner
                    {
                        role[v] |= ROLE_CORNER;
                    }
                }
            }
        }
        let mut inflow_len = [R::ZERO; MAX_TAGS];
        for i in 0..nn {
            if (role[i] >> 8) & 0xff == ROLE_INFLOW {
                inflow_len[(role[i] & 0xff) as usize % MAX_TAGS] += bhalf[i];
            }
        }
        let mut inflow_ell = [R::ZERO; MAX_TAGS];
        let ell = mesh.ell();
        for e in 0..ne {
            for k in 0..3 {
                let r = role[tri[3 * e + k] as usize];
                if (r >> 8) & 0xff == ROLE_INFLOW {
                    let tag = (r & 0xff) as usize % MAX_TAGS;
                    if inflow_ell[tag] == R::ZERO || ell[e] < inflow_ell[tag] {
                        inflow_ell[tag] = ell[e];
                    }
                }
            }
        }
        let rheo = params
            .rheology
            .unwrap_or_else(|| Rheology::manning(R::from_f64(1000.0), R::ZERO));
        let has_rheo = params.rheology.is_some();
        let has_yield = has_rheo && rheo.has_yield();
        Ok(Fluid {
            mesh,
            p: params,
            rheo,
            has_rheo,
            has_yield,
            h,
            qx,
            qy,
            h0,
            qx0,
            qy0,
            ux,
            uy,
            cap,
            pout,
            dm,
            dqx,
            dqy,
            bhalf,
            bnx,
            bny,
            tr,
            lump,
            role,
            mark,
            active,
            inflow_len,
            inflow_ell,
            next_dt: None,
            n_active: 0,
        })
    }

    /// The mesh.
    pub fn mesh(&self) -> &Mesh<'a, R> {
        self.mesh
    }
    /// The parameters.
    pub fn params(&self) -> &FluidParams<R> {
        &self.p
    }
    /// Nodal depth H, m.
    pub fn depth(&self) -> &[R] {
        self.h
    }
    /// Nodal unit discharge q_x = Hu, m²/s.
    pub fn qx(&self) -> &[R] {
        self.qx
    }
    /// Nodal unit discharge q_y = Hv, m²/s.
    pub fn qy(&self) -> &[R] {
        self.qy
    }
    /// Mutable state `(H, q_x, q_y)` for initial conditions (H ≥ 0 is the caller's duty;
    /// [`Fluid::check_state`] verifies it).
    pub fn state_mut(&mut self) -> (&mut [R], &mut [R], &mut [R]) {
        self.next_dt = None;
        (&mut *self.h, &mut *self.qx, &mut *self.qy)
    }
    /// Verifies that the state is finite and H ≥ 0.
    pub fn check_state(&self) -> Result<()> {
        for i in 0..self.h.len() {
            if !(self.h[i].is_finite() && self.qx[i].is_finite() && self.qy[i].is_finite()) {
                return Err(Error::NonFinite {
                    what: "fluid state",
                    index: i,
                });
            }
            if self.h[i] < R::ZERO {
                return Err(Error::BadParameter {
                    what: "fluid depth",
                    expected: "H >= 0 at every node",
                });
            }
        }
        Ok(())
    }

    /// Nodal velocity (u, v), m/s, desingularised (see the module doc); (0, 0) out of range.
    #[inline]
    pub fn velocity(&self, i: usize) -> (R, R) {
        match (self.h.get(i), self.qx.get(i), self.qy.get(i)) {
            (Some(&h), Some(&qx), Some(&qy)) => {
                (desing(qx, h, self.p.h_min), desing(qy, h, self.p.h_min))
            }
            _ => (R::ZERO, R::ZERO),
        }
    }

    /// Velocity at a point of element `elem` with shape-function weights `w` (from
    /// [`Mesh::locate`]): Σ N_i u_i, m/s (methods §7).
    pub fn velocity_at(&self, elem: usize, w: [R; 3]) -> (R, R) {
        let Some(v) = self.mesh.elem_nodes(elem) else {
            return (R::ZERO, R::ZERO);
        };
        let mut u = R::ZERO;
        let mut vv = R::ZERO;
        for k in 0..3 {
            let (a, b) = self.velocity(v[k]);
            u += w[k] * a;
            vv += w[k] * b;
        }
        (u, vv)
    }

    /// Depth at a point of element `elem` with weights `w`, m.
    pub fn depth_at(&self, elem: usize, w: [R; 3]) -> R {
        let Some(v) = self.mesh.elem_nodes(elem) else {
            return R::ZERO;
        };
        w[0] * self.h[v[0]] + w[1] * self.h[v[1]] + w[2] * self.h[v[2]]
    }

    /// Adds momentum `(Δ(M_L q_x), Δ(M_L q_y))`, m⁴/s, to node `i` (an impulse J, N·s, on
    /// the fluid is `J/ρ`). Exactly conserving: [`Fluid::momentum`] changes by the amount.
    pub fn add_momentum(&mut self, i: usize, dmx: R, dmy: R) -> Result<()> {
        if !(dmx.is_finite() && dmy.is_finite()) {
            return Err(Error::NonFinite {
                what: "momentum impulse",
                index: i,
            });
        }
        self.next_dt = None;
        let ml = self.mesh.lumped_area();
        match (ml.get(i), self.qx.get_mut(i)) {
            (Some(&m), Some(q)) => *q += dmx / m,
            _ => {
                return Err(Error::BadParameter {
                    what: "node index",
                    expected: "< number of nodes",
                })
            }
        }
        if let (Some(&m), Some(q)) = (ml.get(i), self.qy.get_mut(i)) {
            *q += dmy / m;
        }
        Ok(())
    }

    /// Volume Σ M_L H, m³ (accumulated in f64).
    pub fn volume(&self) -> f64 {
        let ml = self.mesh.lumped_area();
        let mut v = 0.0;
        for i in 0..self.h.len() {
            v += ml[i].to_f64() * self.h[i].to_f64();
        }
        v
    }

    /// Momentum per density Σ M_L q, m⁴/s (f64).
    pub fn momentum(&self) -> (f64, f64) {
        let ml = self.mesh.lumped_area();
        let (mut a, mut b) = (0.0, 0.0);
        for i in 0..self.h.len() {
            a += ml[i].to_f64() * self.qx[i].to_f64();
            b += ml[i].to_f64() * self.qy[i].to_f64();
        }
        (a, b)
    }

    /// Number of elements computed in the last step.
    pub fn active_elements(&self) -> usize {
        self.n_active
    }

    /// The stable step `Cr · min_e ℓ_e / max_i∈e(|u_i| + √(g H_i))`, s, capped at
    /// `dt_max` (which is also the answer for a dry domain). Methods §1.4 (CFL for 2D).
    pub fn stable_dt(&mut self) -> R {
        match self.next_dt {
            Some(d) => d,
            None => self.courant_dt().0,
        }
    }

    /// `(min(dt_max, min_e Cr ℓ_e / s_e), e)` with s_e = max over the element's nodes of
    /// |u| + √(gH), and e the element that sets it (0 if none does).
    fn courant_dt(&mut self) -> (R, usize) {
        let g = self.p.gravity;
        let hmin = self.p.h_min;
        let nn = self.h.len();
        for i in 0..nn {
            let h = self.h[i].max(R::ZERO);
            let u = desing(self.qx[i], h, hmin);
            let v = desing(self.qy[i], h, hmin);
            self.pout[i] = (u * u + v * v).sqrt() + (g * h).sqrt();
        }
        let tri = self.mesh.triangles();
        let ell = self.mesh.ell();
        let mut dt = self.p.dt_max;
        let mut worst = 0usize;
        for e in 0..ell.len() {
            let s = self.pout[tri[3 * e] as usize]
                .max(self.pout[tri[3 * e + 1] as usize])
                .max(self.pout[tri[3 * e + 2] as usize]);
            if s > R::ZERO {
                let d = self.p.courant * ell[e] / s;
                if d < dt {
                    dt = d;
                    worst = e;
                }
            }
        }
        self.pout.fill(R::ZERO);
        (dt, worst)
    }

    /// The step the inflows of `f` allow: `Cr ℓ_in / (2 (g Q/L)^{1/3})` per inflow tag,
    /// where `(g Q/L)^{1/3}` is both the critical velocity the inflow enters with and the
    /// wave speed √(g h_c) at its critical depth h_c = ((Q/L)²/g)^{1/3}, and ℓ_in the
    /// smallest ℓ_e of the elements on the tag. `dt_max` without inflow.
    fn inflow_dt(&self, f: &Forcing<R>) -> R {
        let mut dt = self.p.dt_max;
        for tag in 0..MAX_TAGS {
            let len = self.inflow_len[tag];
            let q = f.discharge_m3s[tag];
            if len > R::ZERO && q > R::ZERO && q.is_finite() {
                let s = R::from_f64(2.0) * (self.p.gravity * q / len).cbrt();
                let d = self.p.courant * self.inflow_ell[tag] / s;
                if d < dt {
                    dt = d;
                }
            }
        }
        dt
    }

    /// One step from time `t`, s, towards `t_end`, with the boundary inputs `forcing`
    /// (a [`Forcing`], constant, or any [`ForcingSource`]). Returns the ledger.
    ///
    /// The step is `min(stable_dt, t_end − t)`, further limited so that the inflow's
    /// characteristic speed (see `inflow_dt`) at the start and at the end of the step
    /// satisfies the CFL condition: a dry domain with a hydrograph rising from zero takes
    /// a CFL-sized first step, not `dt_max`. The forcing of the step is evaluated at its
    /// midpoint (exact inflow volume for a hydrograph linear over the step).
    ///
    /// Admissibility: after the step the Courant number is measured again on the new state,
    /// `Δt · max_e s_e / ℓ_e`; if it exceeds [`COURANT_MAX`] the step is rolled back and
    /// retried with Δt/2, up to [`MAX_STEP_HALVINGS`] times ([`Ledger::halvings`]).
    ///
    /// Errors ([`Error::Unstable`], state rolled back): the stable step collapsed below
    /// `dt_min`, or the step is still inadmissible after the halvings (index = the
    /// element with the largest end-of-step Courant number). A final sliver `t_end − t`
    /// shorter than `dt_min` is stepped as it is.
    pub fn advance<F: ForcingSource<R> + ?Sized>(
        &mut self,
        t: R,
        t_end: R,
        forcing: &F,
    ) -> Result<Ledger> {
        let rem = t_end - t;
        if !(rem > R::ZERO) {
            return Err(Error::BadParameter {
                what: "t_end",
                expected: "t_end > t",
            });
        }
        let stable = self.stable_dt();
        if !(stable >= self.p.dt_min) {
            return Err(Error::Unstable {
                what: "stable time step collapsed below dt_min",
                index: 0,
                t: t.to_f64(),
            });
        }
        let mut dt = stable.min(rem);
        dt = dt.min(self.inflow_dt(&forcing.forcing_at(t)?));
        // Q(t + Δt) of a rising hydrograph: one reduction gives Δt' with s(Q(t+Δt')) ≤
        // s(Q(t+Δt)), so Δt' is admissible; the loop re-checks a few times.
        for _ in 0..MAX_STEP_HALVINGS {
            let d = self.inflow_dt(&forcing.forcing_at(t + dt)?);
            if !(d < dt) {
                break;
            }
            dt = d;
        }
        let half = R::from_f64(0.5);
        let mut halvings = 0usize;
        loop {
            let fm = forcing.forcing_at(t + half * dt)?;
            let mut ledger = self.step_with(t, dt, &fm, false)?;
            let (d_end, worst) = self.courant_dt();
            if dt * self.p.courant <= R::from_f64(COURANT_MAX) * d_end {
                self.next_dt = Some(d_end);
                ledger.halvings = halvings;
                return Ok(ledger);
            }
            self.roll_back();
            if halvings >= MAX_STEP_HALVINGS || !(half * dt >= self.p.dt_min) {
                return Err(Error::Unstable {
                    what: "Courant number of the end-of-step state above COURANT_MAX after halving the step",
                    index: worst,
                    t: t.to_f64(),
                });
            }
            dt = half * dt;
            halvings += 1;
        }
    }

    fn roll_back(&mut self) {
        for i in 0..self.h.len() {
            self.h[i] = self.h0[i];
            // Both forms keep uⁿ in qx0/qy0; qⁿ = Hⁿ uⁿ.
            self.qx[i] = self.h0[i] * self.qx0[i];
            self.qy[i] = self.h0[i] * self.qy0[i];
        }
    }

    /// Wall projection of a vector at a wall node: normal part 0, tangential × slip;
    /// corners 0 (methods §2).
    #[inline]
    fn wall(role: u32, nx: R, ny: R, slip: R, vx: R, vy: R) -> (R, R) {
        if role & ROLE_CORNER != 0 {
            return (R::ZERO, R::ZERO);
        }
        // Divide by |n|² so that an approximate square root in the normal's normalisation
        // (Fast32) cannot make the projection amplify the velocity.
        let n2 = nx * nx + ny * ny;
        if !(n2 > R::ZERO) {
            return (vx, vy);
        }
        let vt = (-vx * ny + vy * nx) / n2;
        (-slip * vt * ny, slip * vt * nx)
    }

    /// Advances the state by `dt`, s, from time `t`, s, with the boundary inputs `forcing`.
    ///
    /// Errors: [`Error::BadParameter`] for a non-finite or non-positive `dt`, negative
    /// inflow; [`Error::Unstable`] if `dt < dt_min` or the state becomes non-finite. On
    /// error the state is rolled back to the start of the step (in the velocity form,
    /// q is rebuilt as Hⁿ uⁿ).
    pub fn step(&mut self, t: R, dt: R, forcing: &Forcing<R>) -> Result<Ledger> {
        self.step_with(t, dt, forcing, true)
    }

    fn step_with(&mut self, t: R, dt: R, forcing: &Forcing<R>, min_check: bool) -> Result<Ledger> {
        self.next_dt = None;
        if !dt.is_finite() || !t.is_finite() || !(dt > R::ZERO) {
            return Err(Error::NonFinite {
                what: "time or time step",
                index: 0,
            });
        }
        if min_check && !(dt >= self.p.dt_min) {
            return Err(Error::Unstable {
                what: "time step collapsed below dt_min",
                index: 0,
                t: t.to_f64(),
            });
        }
        for tag in 0..MAX_TAGS {
            let q = forcing.discharge_m3s[tag];
            if !(q >= R::ZERO) || !q.is_finite() || !forcing.stage_m[tag].is_finite() {
                return Err(Error::BadParameter {
                    what: "forcing",
                    expected: "finite, inflow discharge >= 0",
                });
            }
        }
        let r = match self.p.momentum {
            MomentumForm::Velocity => self.step_inner::<true, false>(t, dt, forcing),
            MomentumForm::Conservative => self.step_inner::<false, false>(t, dt, forcing),
            MomentumForm::ConservativeDonor => self.step_inner::<false, true>(t, dt, forcing),
        };
        if r.is_err() {
            self.roll_back();
        }
        r
    }

    #[allow(clippy::needless_range_loop)]
    /// The step body, monomorphised for the momentum form (`VEL` = velocity form) so the
    /// hot loops carry no form branches.
    fn step_inner<const VEL: bool, const DONOR: bool>(
        &mut self,
        t: R,
        dt: R,
        forcing: &Forcing<R>,
    ) -> Result<Ledger> {
        let mesh = self.mesh;
        // Distinct fields as distinct slices: the optimiser then knows they do not alias.
        let boundary = self.p.boundary;
        let rheo = self.rheo;
        let has_rheo = self.has_rheo;
        let has_yield = self.has_yield;
        let inflow_len = self.inflow_len;
        let (h, qx, qy, h0, qx0, qy0) = (
            &mut *self.h,
            &mut *self.qx,
            &mut *self.qy,
            &mut *self.h0,
            &mut *self.qx0,
            &mut *self.qy0,
        );
        let (ux, uy, cap, pout, dm, dqx, dqy) = (
            &mut *self.ux,
            &mut *self.uy,
            &mut *self.cap,
            &mut *self.pout,
            &mut *self.dm,
            &mut *self.dqx,
            &mut *self.dqy,
        );
        let (bhalf, bnx, bny, role_a) = (&*self.bhalf, &*self.bnx, &*self.bny, &*self.role);
        let (trs, lump, mark, active_a) = (
            &mut *self.tr,
            &mut *self.lump,
            &mut *self.mark,
            &mut *self.active,
        );
        let slip_of = |role: u32| match boundary[(role & 0xff) as usize % MAX_TAGS] {
            BoundaryKind::Wall { slip } => slip,
            _ => R::ONE,
        };
        let nn = mesh.nodes();
        let tri = mesh.triangles();
        let area = mesh.areas();
        let bc = mesh.b();
        let cc = mesh.c();
        let ml = mesh.lumped_area();
        let zb = mesh.zb();
        let g = self.p.gravity;
        let hmin = self.p.h_min;
        let thin = R::from_f64(THIN_FACTOR) * hmin;
        let velocity_form = VEL;
        let one_e = R::ONE - self.p.lumping;
        // Arrested by the yield stress: qⁿ = 0 (conservative form) or uⁿ = 0 (velocity).
        let at_rest = |h: R, u: R, v: R| {
            if VEL {
                u == R::ZERO && v == R::ZERO
            } else {
                h * u == R::ZERO && h * v == R::ZERO
            }
        };
        let twelfth = R::ONE / R::from_f64(12.0);
        let sixth = R::ONE / R::from_f64(6.0);
        let third = R::ONE / R::from_f64(3.0);
        let half = R::from_f64(0.5);
        let lap_c = self.p.lapidus;
        let mut ledger = Ledger {
            dt_s: dt.to_f64(),
            t_s: (t + dt).to_f64(),
            ..Ledger::default()
        };

        // ---- Start of step: Uⁿ, velocities, activity.
        let mut n_recv0 = 0usize;
        for i in 0..nn {
            let h = h[i];
            h0[i] = h;
            if !(h > hmin) || (role_a[i] >> 8) & 0xff == ROLE_STAGE {
                n_recv0 += 1;
            }
            let u = desing(qx[i], h, hmin);
            let v = desing(qy[i], h, hmin);
            ux[i] = u;
            uy[i] = v;
            mark[i] = 0;
            let code = (role_a[i] >> 8) & 0xff;
            let tag = (role_a[i] & 0xff) as usize % MAX_TAGS;
            if (code == ROLE_INFLOW && forcing.discharge_m3s[tag] > R::ZERO)
                || (code == ROLE_STAGE && forcing.stage_m[tag] > zb[i])
            {
                mark[i] = 1;
            }
        }
        let ne = mesh.elems();
        for e in 0..ne {
            let (a, b, c) = (
                tri[3 * e] as usize,
                tri[3 * e + 1] as usize,
                tri[3 * e + 2] as usize,
            );
            if h0[a] > R::ZERO || h0[b] > R::ZERO || h0[c] > R::ZERO {
                mark[a] |= 2;
                mark[b] |= 2;
                mark[c] |= 2;
            }
            if h0[a] > hmin || h0[b] > hmin || h0[c] > hmin {
                ledger.wet_elements += 1;
            }
        }
        let mut na = 0usize;
        for e in 0..ne {
            if mark[tri[3 * e] as usize] != 0
                || mark[tri[3 * e + 1] as usize] != 0
                || mark[tri[3 * e + 2] as usize] != 0
            {
                active_a[na] = e as u32;
                na += 1;
            }
        }
        let n_active = na;
        ledger.active_elements = na;

        // Dry-front velocity and walls on uⁿ; qⁿ = Hⁿ uⁿ (prototype: the state is (H, u)).
        for i in 0..nn {
            pout[i] = R::ZERO;
            dm[i] = R::ZERO;
            dqx[i] = R::ZERO;
            dqy[i] = R::ZERO;
        }
        if n_recv0 > 0 {
            dry_velocity(tri, &active_a[..na], role_a, h, ux, uy, dm, dqx, dqy, hmin);
        }
        for i in 0..nn {
            let role = role_a[i];
            if (role >> 8) & 0xff == ROLE_WALL {
                let (u, v) = Self::wall(role, bnx[i], bny[i], slip_of(role), ux[i], uy[i]);
                ux[i] = u;
                uy[i] = v;
            }
            // uⁿ (both forms; the conservative form's qⁿ is Hⁿ uⁿ).
            qx0[i] = ux[i];
            qy0[i] = uy[i];
            cap[i] = R::ZERO;
        }
        // Thin-node cap: max |uⁿ| over the node and its neighbours (|uⁿ| once per node,
        // kept in `pout` until the first stage clears it).
        // Donor form: wave speed |uⁿ| + √(g Hⁿ) per node in `dm` (zero again before the
        // stages).
        for i in 0..nn {
            pout[i] = (ux[i].sq() + uy[i].sq()).sqrt();
            if DONOR {
                dm[i] = pout[i] + (g * h0[i].max(R::ZERO)).sqrt();
            }
        }
        let ell = mesh.ell();
        // Lumping transfers (M̃ − M_L) ηⁿ as pair transfers i → j, (1−e)(A/12)(ηⁿ_i − ηⁿ_j):
        // fixed for the step, blocked out of dry nodes, off where all three nodes are
        // arrested by a yield stress (1D prototype, Bingham stopping). In the donor form,
        // also at most what a wave of the element's speed s_e = max(|uⁿ| + √(g Hⁿ)) sweeps
        // out of the donor's share A/3 of the element in Δt, over its two pairs:
        // (A/6) Hⁿ_donor min(1, Δt s_e/ℓ_e) — the lumping then moves volume per unit time,
        // not per step (docs/stability.md finding 3). Same pass: the thin-node cap.
        for ai in 0..na {
            let e = active_a[ai] as usize;
            let v = [
                tri[3 * e] as usize,
                tri[3 * e + 1] as usize,
                tri[3 * e + 2] as usize,
            ];
            let m = pout[v[0]].max(pout[v[1]]).max(pout[v[2]]);
            for &i in &v {
                cap[i] = cap[i].max(m);
            }
            let arrested = has_yield && (0..3).all(|j| at_rest(h0[v[j]], qx0[v[j]], qy0[v[j]]));
            let d = if arrested {
                R::ZERO
            } else {
                one_e * area[e] * twelfth
            };
            let sweep = if DONOR {
                let se = dm[v[0]].max(dm[v[1]]).max(dm[v[2]]);
                area[e] * sixth * (dt * se / ell[e]).min(R::ONE)
            } else {
                R::ZERO
            };
            for p in 0..3 {
                let (ni, nj) = (v[p], v[(p + 1) % 3]);
                let mut tw = d * ((zb[ni] + h0[ni]) - (zb[nj] + h0[nj]));
                if (tw > R::ZERO && !(h0[ni] > hmin)) || (tw < R::ZERO && !(h0[nj] > hmin)) {
                    tw = R::ZERO;
                }
                if DONOR {
                    if tw > R::ZERO {
                        tw = tw.min(sweep * h0[ni]);
                    } else if tw < R::ZERO {
                        tw = tw.max(-(sweep * h0[nj]));
                    }
                }
                lump[3 * e + p] = tw;
            }
        }
        pout.fill(R::ZERO);
        if DONOR {
            dm.fill(R::ZERO);
        }

        // ---- Four stages.
        for (k, &alpha) in ALPHAS.iter().enumerate() {
            let last = k == ALPHAS.len() - 1;
            let adt = R::from_f64(alpha) * dt;
            // Element pass 1: fluxes, gravity, lumping, Lapidus; outflow sums.
            for ai in 0..na {
                let e = active_a[ai] as usize;
                let v = [
                    tri[3 * e] as usize,
                    tri[3 * e + 1] as usize,
                    tri[3 * e + 2] as usize,
                ];
                let a = area[e];
                let b = [bc[3 * e], bc[3 * e + 1], bc[3 * e + 2]];
                let c = [cc[3 * e], cc[3 * e + 1], cc[3 * e + 2]];
                let hh = [h[v[0]], h[v[1]], h[v[2]]];
                let uu = [ux[v[0]], ux[v[1]], ux[v[2]]];
                let vv = [uy[v[0]], uy[v[1]], uy[v[2]]];
                // q̄ = mean nodal q (1/A ∫ q for linear q); G_i = A q̄·∇N_i = (b_i q̄x + c_i q̄y)/2.
                let qbx = (hh[0] * uu[0] + hh[1] * uu[1] + hh[2] * uu[2]) * third;
                let qby = (hh[0] * vv[0] + hh[1] * vv[1] + hh[2] * vv[2]) * third;
                let gg = [
                    half * (b[0] * qbx + c[0] * qby),
                    half * (b[1] * qbx + c[1] * qby),
                    half * (b[2] * qbx + c[2] * qby),
                ];
                // η* in partly dry elements.
                let mut eta = [zb[v[0]] + hh[0], zb[v[1]] + hh[1], zb[v[2]] + hh[2]];
                let wet = [hh[0] > hmin, hh[1] > hmin, hh[2] > hmin];
                let nw = wet.iter().filter(|&&w| w).count();
                if nw > 0 && nw < 3 {
                    let mut s = R::ZERO;
                    for j in 0..3 {
                        if wet[j] {
                            s += eta[j];
                        }
                    }
                    let mean = s / R::from_usize(nw);
                    for j in 0..3 {
                        if !wet[j] {
                            eta[j] = eta[j].min(mean);
                        }
                    }
                }
                let two_a = a + a;
                let inv_2a = R::ONE / two_a;
                let gx = (b[0] * eta[0] + b[1] * eta[1] + b[2] * eta[2]) * inv_2a;
                let gy = (c[0] * eta[0] + c[1] * eta[1] + c[2] * eta[2]) * inv_2a;
                if velocity_form {
                    // g ∫ N_i ∇η = g (A/3) ∇η; advection (1/24) Σ_k (1+δ_ik) a_k (methods §1.1).
                    let dux = b[0] * uu[0] + b[1] * uu[1] + b[2] * uu[2];
                    let duy = c[0] * uu[0] + c[1] * uu[1] + c[2] * uu[2];
                    let dvx = b[0] * vv[0] + b[1] * vv[1] + b[2] * vv[2];
                    let dvy = c[0] * vv[0] + c[1] * vv[1] + c[2] * vv[2];
                    let ax = [
                        uu[0] * dux + vv[0] * duy,
                        uu[1] * dux + vv[1] * duy,
                        uu[2] * dux + vv[2] * duy,
                    ];
                    let ay = [
                        uu[0] * dvx + vv[0] * dvy,
                        uu[1] * dvx + vv[1] * dvy,
                        uu[2] * dvx + vv[2] * dvy,
                    ];
                    let sx = ax[0] + ax[1] + ax[2];
                    let sy = ay[0] + ay[1] + ay[2];
                    let w24 = R::ONE / R::from_f64(24.0);
                    let wg = g * a * third;
                    for j in 0..3 {
                        let rx = (sx + ax[j]) * w24 + wg * gx;
                        let ry = (sy + ay[j]) * w24 + wg * gy;
                        dqx[v[j]] -= adt * rx;
                        dqy[v[j]] -= adt * ry;
                    }
                } else {
                    let hs = hh[0] + hh[1] + hh[2];
                    let w = g * a * twelfth;
                    for j in 0..3 {
                        let f = adt * w * (hh[j] + hs);
                        dqx[v[j]] -= f * gx;
                        dqy[v[j]] -= f * gy;
                    }
                }
                // Lumping coefficient for the velocity form's (M̃ − M_L) uⁿ.
                let d = if velocity_form
                    && !(has_yield && (0..3).all(|j| at_rest(h0[v[j]], qx0[v[j]], qy0[v[j]])))
                {
                    one_e * a * twelfth
                } else {
                    R::ZERO
                };
                // Lapidus conductances.
                let mut nu = R::ZERO;
                if lap_c > R::ZERO && hh[0].min(hh[1]).min(hh[2]) >= thin {
                    let dux = (b[0] * uu[0] + b[1] * uu[1] + b[2] * uu[2]) / two_a;
                    let duy = (c[0] * uu[0] + c[1] * uu[1] + c[2] * uu[2]) / two_a;
                    let dvx = (b[0] * vv[0] + b[1] * vv[1] + b[2] * vv[2]) / two_a;
                    let dvy = (c[0] * vv[0] + c[1] * vv[1] + c[2] * vv[2]) / two_a;
                    nu = lap_c * two_a * (dux * dux + duy * duy + dvx * dvx + dvy * dvy).sqrt();
                }
                let mut tr = [R::ZERO; 3];
                for p in 0..3 {
                    let (i, j) = (p, (p + 1) % 3);
                    let (ni, nj) = (v[i], v[j]);
                    // Median-dual flux i → j, and the lumping transfer (1−e)(A/12)(ηⁿ_i − ηⁿ_j).
                    let mut tp = adt * (gg[j] - gg[i]) * third;
                    tp += lump[3 * e + p];
                    if nu > R::ZERO {
                        let cond = -nu * (b[i] * b[j] + c[i] * c[j]) / (two_a + two_a);
                        tp += adt * cond * (eta[i] - eta[j]);
                        let wgt = if velocity_form {
                            R::ONE
                        } else {
                            hh[i].min(hh[j])
                        };
                        let fx = adt * cond * wgt * (uu[i] - uu[j]);
                        let fy = adt * cond * wgt * (vv[i] - vv[j]);
                        dqx[ni] -= fx;
                        dqx[nj] += fx;
                        dqy[ni] -= fy;
                        dqy[nj] += fy;
                    }
                    if velocity_form {
                        // Lumping of uⁿ: (M̃ − M_L) uⁿ as transfers.
                        let lx = d * (qx0[ni] - qx0[nj]);
                        let ly = d * (qy0[ni] - qy0[nj]);
                        dqx[ni] -= lx;
                        dqx[nj] += lx;
                        dqy[ni] -= ly;
                        dqy[nj] += ly;
                    }
                    if tp > R::ZERO {
                        pout[ni] += tp;
                    } else {
                        pout[nj] -= tp;
                    }
                    tr[p] = tp;
                }
                trs[3 * e] = tr[0];
                trs[3 * e + 1] = tr[1];
                trs[3 * e + 2] = tr[2];
            }
            // Node pass A: boundary outflow, limiter ratio r_i = min(1, M_L Hⁿ / P_i).
            for i in 0..nn {
                let out =
                    outflow_amount(role_a[i], h[i], ux[i], uy[i], bnx[i], bny[i], bhalf[i], adt);
                let p = pout[i] + out;
                let avail = ml[i] * h0[i];
                pout[i] = if p > avail {
                    if last {
                        ledger.limited_node_stages += 1;
                    }
                    if p > R::ZERO {
                        avail / p
                    } else {
                        R::ZERO
                    }
                } else {
                    R::ONE
                };
            }
            // Element pass 2: scale by the source's ratio, scatter mass and momentum.
            for ai in 0..na {
                let e = active_a[ai] as usize;
                let v = [
                    tri[3 * e] as usize,
                    tri[3 * e + 1] as usize,
                    tri[3 * e + 2] as usize,
                ];
                for p in 0..3 {
                    let (ni, nj) = (v[p], v[(p + 1) % 3]);
                    let mut tp = trs[3 * e + p];
                    tp *= if tp > R::ZERO { pout[ni] } else { pout[nj] };
                    dm[ni] -= tp;
                    dm[nj] += tp;
                    if !velocity_form {
                        let (fx, fy) = if DONOR {
                            // Donor cell: the volume carries its source's uⁿ.
                            let d = if tp > R::ZERO { ni } else { nj };
                            (tp * qx0[d], tp * qy0[d])
                        } else {
                            (tp * half * (ux[ni] + ux[nj]), tp * half * (uy[ni] + uy[nj]))
                        };
                        dqx[ni] -= fx;
                        dqx[nj] += fx;
                        dqy[ni] -= fy;
                        dqy[nj] += fy;
                    }
                }
            }
            // Node pass B: new depth and momentum, walls, friction, velocity, caps.
            let mut n_recv = 0usize;
            for i in 0..nn {
                let role = role_a[i];
                let code = (role >> 8) & 0xff;
                let tag = (role & 0xff) as usize % MAX_TAGS;
                let m = ml[i];
                let inv_m = R::ONE / m;
                let mut gain = dm[i];
                let mut mgx = dqx[i];
                let mut mgy = dqy[i];
                dm[i] = R::ZERO;
                dqx[i] = R::ZERO;
                dqy[i] = R::ZERO;
                if code == ROLE_OUTFLOW {
                    let out = outflow_amount(
                        role_a[i], h[i], ux[i], uy[i], bnx[i], bny[i], bhalf[i], adt,
                    ) * pout[i];
                    gain -= out;
                    if !velocity_form {
                        mgx -= out * ux[i];
                        mgy -= out * uy[i];
                    }
                    if last {
                        ledger.volume_out_m3[tag] += out.to_f64();
                    }
                } else if code == ROLE_INFLOW {
                    let len = inflow_len[tag];
                    let qin = forcing.discharge_m3s[tag];
                    if len > R::ZERO && qin > R::ZERO {
                        let amount = adt * qin * bhalf[i] / len;
                        gain += amount;
                        // Critical velocity of the unit discharge Q/L, along −n.
                        let vin = (g * qin / len).cbrt();
                        if !velocity_form {
                            mgx -= amount * vin * bnx[i];
                            mgy -= amount * vin * bny[i];
                        }
                        if last {
                            ledger.volume_in_m3[tag] += amount.to_f64();
                            ledger.sediment_in_m3[tag] += (amount * forcing.cv[tag]).to_f64();
                        }
                    }
                }
                let mut hn = (h0[i] + gain * inv_m).max(R::ZERO);
                if code == ROLE_STAGE {
                    let hs = (forcing.stage_m[tag] - zb[i]).max(R::ZERO);
                    if last {
                        let d = (m * (hs - hn)).to_f64();
                        if d > 0.0 {
                            ledger.volume_in_m3[tag] += d;
                        } else {
                            ledger.volume_out_m3[tag] -= d;
                        }
                    }
                    hn = hs;
                }
                // Momentum (or velocity) predictor.
                let (q0x, q0y) = if velocity_form {
                    (qx0[i], qy0[i])
                } else {
                    (h0[i] * qx0[i], h0[i] * qy0[i])
                };
                let (mut sx, mut sy) = (q0x + mgx * inv_m, q0y + mgy * inv_m);
                if !(hn.is_finite() && sx.is_finite() && sy.is_finite()) {
                    return Err(Error::Unstable {
                        what: "non-finite fluid state",
                        index: i,
                        t: t.to_f64(),
                    });
                }
                if code == ROLE_WALL {
                    let (a, b) = Self::wall(role, bnx[i], bny[i], slip_of(role), sx, sy);
                    sx = a;
                    sy = b;
                } else if code == ROLE_INFLOW && velocity_form {
                    let len = inflow_len[tag];
                    let qin = forcing.discharge_m3s[tag];
                    if len > R::ZERO && qin > R::ZERO {
                        let vin = (g * qin / len).cbrt();
                        sx = -vin * bnx[i];
                        sy = -vin * bny[i];
                    }
                }
                let (mut u, mut v);
                if velocity_form {
                    let f = if has_rheo {
                        let s = hn * (sx * sx + sy * sy).sqrt();
                        rheo.friction_factor(hn, s, adt)
                    } else {
                        R::ONE
                    };
                    u = f * sx;
                    v = f * sy;
                } else {
                    let f = if has_rheo {
                        self.rheo
                            .friction_factor(hn, (sx * sx + sy * sy).sqrt(), adt)
                    } else {
                        R::ONE
                    };
                    let fac = f * desing_factor(hn, hmin);
                    u = fac * sx;
                    v = fac * sy;
                    if hn < thin {
                        let s = (u * u + v * v).sqrt();
                        let c = cap[i];
                        if s > c {
                            let r = if s > R::ZERO { c / s } else { R::ZERO };
                            u *= r;
                            v *= r;
                        }
                    }
                }
                h[i] = hn;
                if !(hn > hmin) || code == ROLE_STAGE {
                    n_recv += 1;
                }
                ux[i] = u;
                uy[i] = v;
                pout[i] = R::ZERO;
            }
            // Dry-front velocity, walls on it, and reset of the accumulators.
            if n_recv > 0 {
                dry_velocity(tri, &active_a[..na], role_a, h, ux, uy, dm, dqx, dqy, hmin);
            }
            for i in 0..nn {
                let role = role_a[i];
                if !(h[i] > hmin) && (role >> 8) & 0xff == ROLE_WALL {
                    let (u, v) = Self::wall(role, bnx[i], bny[i], slip_of(role), ux[i], uy[i]);
                    ux[i] = u;
                    uy[i] = v;
                }
            }
        }

        // ---- End of step: q = H u, ledger.
        let mut vol = 0.0f64;
        let mut vmax = 0.0f64;
        let mut hmin_seen = f64::MAX;
        for i in 0..nn {
            let h = h[i];
            qx[i] = h * ux[i];
            qy[i] = h * uy[i];
            vol += ml[i].to_f64() * h.to_f64();
            let s = (ux[i].sq() + uy[i].sq()).sqrt().to_f64();
            if s > vmax {
                vmax = s;
            }
            if h.to_f64() < hmin_seen {
                hmin_seen = h.to_f64();
            }
        }
        self.n_active = n_active;
        ledger.volume_m3 = vol;
        ledger.max_speed_ms = vmax;
        ledger.min_depth_m = hmin_seen;
        Ok(ledger)
    }
}

/// Free-outflow volume of a node in a stage of length `adt`: (L/2) max(q·n, 0) adt.
#[inline]
#[allow(clippy::too_many_arguments)]
fn outflow_amount<R: Real>(role: u32, h: R, u: R, v: R, nx: R, ny: R, half_len: R, adt: R) -> R {
    if (role >> 8) & 0xff != ROLE_OUTFLOW {
        return R::ZERO;
    }
    let qn = h * (u * nx + v * ny);
    if qn > R::ZERO {
        adt * half_len * qn
    } else {
        R::ZERO
    }
}

/// Dry nodes (H ≤ h_min) and stage nodes take Σ H_j u_j / Σ H_j over the wet, non-stage
/// nodes of their active elements (each neighbour counted once per shared element), or 0
/// if dry and without wet neighbours (1D prototype 3, methods "Read first" 4). Uses `dm`,
/// `dqx`, `dqy` as scratch: zero on entry, zero on exit.
#[allow(clippy::too_many_arguments)]
fn dry_velocity<R: Real>(
    tri: &[u32],
    active: &[u32],
    role: &[u32],
    h: &[R],
    ux: &mut [R],
    uy: &mut [R],
    dm: &mut [R],
    dqx: &mut [R],
    dqy: &mut [R],
    hmin: R,
) {
    let recv = |i: usize| !(h[i] > hmin) || (role[i] >> 8) & 0xff == ROLE_STAGE;
    let mut any = false;
    for &e in active {
        let e = e as usize;
        let v = [
            tri[3 * e] as usize,
            tri[3 * e + 1] as usize,
            tri[3 * e + 2] as usize,
        ];
        let r = [recv(v[0]), recv(v[1]), recv(v[2])];
        if r[0] == r[1] && r[1] == r[2] {
            any |= r[0];
            continue;
        }
        any = true;
        for i in 0..3 {
            if !r[i] {
                continue;
            }
            for j in 0..3 {
                if !r[j] {
                    let hj = h[v[j]];
                    dm[v[i]] += hj;
                    dqx[v[i]] += hj * ux[v[j]];
                    dqy[v[i]] += hj * uy[v[j]];
                }
            }
        }
    }
    if !any {
        return;
    }
    for i in 0..h.len() {
        if !recv(i) {
            continue;
        }
        if dm[i] > R::ZERO {
            ux[i] = dqx[i] / dm[i];
            uy[i] = dqy[i] / dm[i];
        } else if !(h[i] > hmin) {
            ux[i] = R::ZERO;
            uy[i] = R::ZERO;
        }
        dm[i] = R::ZERO;
        dqx[i] = R::ZERO;
        dqy[i] = R::ZERO;
    }
}
