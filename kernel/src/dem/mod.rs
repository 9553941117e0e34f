//! The solid phase: spherical boulders tracked in 3D by the discrete element method.
//!
//! ## Equations (paper eqs 12-21, no rotation)
//! Newton's law for particle `i` of mass `m_i` (eq 12):
//! `m_i dv/dt = F_E + Σ F_N + Σ F_T`, with the external force `F_E = F_B + F_FD` (eq 13):
//! - `F_B`, the buoyant weight (eq 14), `(ρ V_sub − m) g` along −z, with the submerged
//!   volume `V_sub` of a sphere cut by the free surface (a spherical cap; plain weight
//!   where the particle is out of the fluid) — [`forces::submerged_cap`];
//! - `F_FD = ½ A_w C_d ρ |u − v| (u − v)` (eq 15), with the depth-averaged fluid velocity
//!   `u = (ū, v̄, 0)` at the particle and the wetted frontal area `A_w` (`πR²` when
//!   submerged); `C_d` from [`DragLaw`] (docs/numerics.md §6);
//! - the normal contact force `F_N = K_N δ + C_N δ̇` (eqs 16, 18, 19) with `C_N` from a
//!   coefficient of restitution (docs/numerics.md §5);
//! - the tangential force `F_T = −K_T ξ` (eqs 17, 20), `ξ` the tangential displacement
//!   accumulated since first contact and projected on the contact plane, capped by
//!   **`μ_f F_NC = μ_f K_N δ`, the elastic normal part, as in eq 21** (LIGGGHTS caps with
//!   the total normal force instead; with the elastic cap the tangential impulse of a
//!   sliding impact is exactly `μ_f (1 + e) m* v_n`, docs/numerics.md §5). No tangential
//!   damping by default (`F_TD = 0`, as in the paper); [`DemParams::ct_ratio`] adds a
//!   dashpot `F_TD = −C_T v_t` inside the cap, which a deposit needs to come fully to rest.
//!
//! Contacts are particle–particle, particle–bed (the terrain's triangles near the
//! particle, one-sided, with shared edges and vertices counted once: [`geometry`]) and
//! particle–wall (vertical planes through wall edges, [`Terrain::for_each_wall`]).
//!
//! ## Time integration (docs/numerics.md §5)
//! Two schemes, chosen by [`DemParams::stepping`]. The default, [`Stepping::Multirate`]
//! ([`multirate`], docs/numerics.md §5.5): exact exponential drag, particles touching
//! nothing or resting and sliding on the bed and walls (solved implicitly) take the fluid
//! step, contact clusters and impacts sub-step at their own contact duration. The uniform
//! scheme ([`Stepping::Uniform`]), described next, is kept bit for bit:
//! semi-implicit (symplectic) Euler, `v ← v + Δt F/m`, `x ← x + Δt v`, with the drag
//! linearised about the current relative velocity and taken at the mean of the old and
//! new velocities (trapezoidal, A-stable): `F_FD = D (u − (vⁿ + vⁿ⁺¹)/2)`,
//! `D = ½ A_w C_d ρ |uⁿ − vⁿ|`. The DEM sub-cycles inside each fluid step with the flow
//! held fixed: the sub-step is `min(t_c, τ_d) / n`, with `n` sub-steps per contact
//! duration ([`DemParams::steps_per_contact`]), `t_c` the contact duration of the
//! lightest pair (docs/numerics.md §5) and `τ_d = m/(dF/d|w|)` the shortest drag
//! relaxation time; the sub-steps partition the fluid step exactly.
//!
//! ## Coupling output (eq 4, docs/numerics.md §7)
//! Over each [`Dem::advance`] the kernel accumulates, per particle, the drag impulse
//! `J = Σ F_FD Δt` (N·s, 3D) it actually applied, with the element and position the
//! particle had at the start of the fluid step ([`Dem::drag_impulse`]). The fluid must
//! lose exactly `−J` (distributed to the element's nodes by its shape functions at that
//! position). A depth-averaged fluid has no vertical momentum: the coupling returns the
//! horizontal components, and the bed carries the vertical one ([`crate::coupling`]).
//!
//! ## Resting particles (sleeping)
//! A deposit is not stepped like a moving particle ("dry elements and absent physics cost
//! nothing"). With [`DemParams::rest_speed`] `v_r > 0`:
//! - **calm**: after each sub-step a particle is calm when it touched the bed, a wall or
//!   another particle, `|v| < 10 v_r`
//!   (a deposit's undamped tangential springs ring at a few cm/s), and it has moved less
//!   than `v_r × rest_time` since its calm window began (net drift below `v_r` on
//!   average); its calm time grows by the sub-step, and any other sub-step restarts the
//!   window;
//! - **rest**: at the end of a fluid step (and every 64 sub-steps within it, the rest
//!   of the step being skipped once nothing is awake), a particle calm for
//!   [`DemParams::rest_time`]
//!   is put to rest if it is dry, or the fluid at it is slower than `v_r`, or the fluid
//!   force at zero velocity leaves it held by bed friction with a margin of 2
//!   (`|F_xy| ≤ ½ μ_bed W_b`, on the bed) — on its own, or as a member of its contact
//!   group of calm and resting particles held as a whole (`|Σ F_xy| ≤ ½ μ Σ W_b`: the
//!   contact forces inside cancel, the friction under the group holds it) — and provided
//!   each of its particle partners in contact is resting or put to rest with it (a group
//!   decision, iterated to a fixed point). It keeps its position
//!   and contact histories (overlaps and tangential springs frozen), its velocity is set
//!   to 0, and the fluid force at zero velocity `F_ref = F_B e_z + D(|u|) u` is recorded;
//! - **skipped**: a resting particle takes no part in body forces, contact forces or
//!   integration; in moving fluid its drag at zero velocity acts on the fluid over each
//!   fluid step (impulse `D(|u|) u Δt`, eq 4), the bed taking the reaction through the
//!   frozen contacts. It stays in the neighbour
//!   search as an obstacle; the Verlet-list validity check skips it (it does not move);
//! - **wake**: (a) at the start of every fluid step, when `|F − F_ref| >
//!   `[`DemParams::rest_force_ratio`]` m g`, or the fluid at it is faster than `v_r` and
//!   no longer holds it as above (on its own, or as its resting contact group); (b) at
//!   the start of
//!   every sub-step, when an awake particle overlaps it; (c) by
//!   [`Dem::set_velocity`]. A woken particle wakes the resting particles in contact with
//!   it, transitively (its support may go; they may be supported by it);
//! - when no particle is awake, [`Dem::advance`] takes no sub-step: its cost is the O(N)
//!   wake checks.
//!
//! Energy: putting to rest removes the kinetic energy `½ m v² < ½ m (10 v_r)²` and nothing
//! else (positions, overlaps and springs are kept); waking starts from `v = 0` with the
//! same positions and springs, so neither can create energy (`tests/dem_rest.rs`).
//! Invariant: no awake particle overlaps a resting one during force evaluation, so every
//! contact force acts between two integrated particles (or a particle and the terrain).
//!
//! ## Storage
//! Everything lives in three caller buffers sized by [`DemLayout`]: scalars `R`, `u32`
//! words, and one fixed-capacity contact-history list per particle ([`ContactList`]).
//! A pair's history is kept by its lower-index particle; bed and wall histories by the
//! particle. [`DemLayout::bytes_per_particle`] gives the bytes of state per particle.
//!
//! ## What the host implements
//! - [`Terrain`] for the mesh: `locate` (walk from the hint), the bed triangles near a
//!   point (the element and its edge neighbours, or more when the particle is larger than
//!   the elements; shared nodes with bit-identical coordinates), and the wall-tagged
//!   boundary edges near a point, oriented with the domain on their left.
//! - [`FlowField`] for the frozen fluid state of the current step: `H`, `η`, `ū`, `v̄`
//!   interpolated at the particle in its element.
//! - Per fluid step: call [`Dem::advance`]; then, for every particle, read
//!   [`Dem::drag_impulse`] `(J, element, position)` and remove `J` (N·s) from that
//!   element's fluid momentum (e.g. `−N_i(position) J` to node `i`); one-way coupling
//!   simply skips this.
//!
//! ## Failure
//! Every error names what and which particle. After an error from [`Dem::advance`] the
//! step is incomplete (some sub-steps applied, the accumulators partial): stop the run.

mod deposit;
pub mod forces;
pub mod geometry;
pub mod grid;
pub mod multirate;
mod step;
pub mod structures;

pub use forces::DragLaw;
pub use grid::{CellGrid, GridKind, NeighbourList, PairSearch, ParticleView, SparseGrid};

use crate::error::{Error, Result};
use crate::real::Real;
use crate::storage::Carve;
use forces::{pi, sphere_volume};
use nalgebra::Vector3;
use step::{contact_dt, step};

/// Default capacity of each particle's contact list.
pub const DEFAULT_CONTACTS: usize = 16;

/// Result of walking the mesh to a point.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Locate {
    /// The point lies in this element.
    Inside(u32),
    /// The point has left the domain; `last` is the last element crossed.
    Outside {
        /// Last element inside the domain.
        last: u32,
    },
}

/// The terrain seen by particles: a triangulated bed and vertical walls.
///
/// [`crate::coupling::MeshTerrain`] implements it for the fluid's mesh; tests use planes
/// and boxes. All coordinates are in m, z up.
pub trait Terrain<R: Real> {
    /// The element containing `(x, y)`, walking from `hint` (the particle's last element);
    /// `Outside { last }` when the point has left the domain. O(1) for a slow particle.
    fn locate(&self, x: R, y: R, hint: u32) -> Locate;
    /// Calls `f(id, [v0, v1, v2])` for every bed triangle that a sphere of radius `reach`
    /// centred above `(x, y)` (in element `elem`) may touch — at least the element itself
    /// and its edge neighbours, more when `reach` exceeds the element size. Vertices are
    /// 3D `[x, y, z]`; triangles sharing a mesh node must give it bit-identical coordinates
    /// (so shared edges are recognised). The order must be fixed (e.g. by element id).
    fn for_each_bed_triangle<F: FnMut(u32, [[R; 3]; 3])>(
        &self,
        elem: u32,
        x: R,
        y: R,
        reach: R,
        f: F,
    );
    /// Calls `f(id, a, b)` for every wall segment within `reach` of `(x, y)`: a vertical,
    /// infinite plane through the 2D points `a → b`, the domain lying on its left (a
    /// counter-clockwise boundary). Fixed order.
    fn for_each_wall<F: FnMut(u32, [R; 2], [R; 2])>(&self, elem: u32, x: R, y: R, reach: R, f: F);
    /// Calls `f(face, normal, overlap)` for every structure face the sphere at `x` of
    /// radius `r` touches ([`structures::Structures::for_each_contact`]); none by default.
    /// [`structures::StructureTerrain`] adds structures to any terrain.
    fn for_each_structure_contact<F: FnMut(u32, Vector3<R>, R)>(
        &self,
        _x: &Vector3<R>,
        _r: R,
        _f: F,
    ) {
    }
    /// Books one sub-step's contact force on a structure face
    /// ([`structures::Structures::book`]); nothing by default.
    #[allow(clippy::too_many_arguments)]
    fn book_structure_contact(
        &self,
        _particle: usize,
        _face: u32,
        _t_dt: (R, R),
        _force: &Vector3<R>,
        _normal: &Vector3<R>,
        _x_r: (&Vector3<R>, R),
        _v_m: (&Vector3<R>, R),
    ) {
    }
    /// Ends the structure impacts of `particle` on the faces it no longer touches
    /// ([`structures::Structures::close_ended`]); nothing by default.
    fn close_structure_contacts<F: Fn(u32) -> bool>(&self, _particle: usize, _touching: F) {}
}

/// The fluid at a point, as the particles see it.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct FlowSample<R> {
    /// Depth H, m.
    pub depth: R,
    /// Free-surface elevation η, m.
    pub eta: R,
    /// Depth-averaged velocity ū, m/s.
    pub u: R,
    /// Depth-averaged velocity v̄, m/s.
    pub v: R,
}

/// The fluid seen by particles, frozen during the DEM sub-steps of one fluid step.
pub trait FlowField<R: Real> {
    /// Depth, surface elevation and depth-averaged velocity at `(x, y)` in element `elem`
    /// (for the FE mesh: the linear interpolant `Σ N_i(x, y) U_i`, docs/numerics.md §7).
    fn sample(&self, elem: u32, x: R, y: R) -> FlowSample<R>;
}

/// How the normal stiffness is set (docs/numerics.md §5; §0 for the magnitudes).
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Stiffness<R> {
    /// The same `K_N` (N/m) for every contact; `C_N` follows from `e` and the contact's
    /// reduced mass.
    Constant {
        /// `K_N`, N/m.
        k_n: R,
    },
    /// Mass-scaled stiffness giving every contact the duration `t_c` (s):
    /// `K_N = m* (π² + ln²e)/t_c²`, `C_N = −2 m* ln e / t_c`.
    ContactDuration {
        /// `t_c`, s.
        t_c: R,
    },
}

/// How [`Dem::advance`] steps the particles over one fluid step (docs/numerics.md §5).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Stepping {
    /// One global sub-step for every awake particle, `min(t_c, τ_drag)/n`, trapezoidal
    /// drag, every contact a resolved spring-dashpot (the scheme of the paper).
    Uniform,
    /// Multirate ([`multirate`]): exact (exponential) drag; a particle with no partner
    /// within its near-contact margin takes the fluid step (split only by its own
    /// travel), its enduring bed and wall contacts solved implicitly; contact clusters
    /// and impacts sub-step at their own contact duration with the spring-dashpot.
    Multirate,
}

/// Parameters of the solid phase.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct DemParams<R> {
    /// Gravity magnitude g, m/s², acting along −z.
    pub gravity: R,
    /// Fluid density ρ, kg/m³.
    pub fluid_density: R,
    /// Depth (m) at or below which the fluid is absent for the particles (no buoyancy,
    /// no drag): the fluid solver's dry threshold.
    pub dry_depth: R,
    /// Drag law of eq 15.
    pub drag: DragLaw<R>,
    /// Normal stiffness.
    pub stiffness: Stiffness<R>,
    /// Coefficient of restitution e, in (0, 1].
    pub restitution: R,
    /// `K_T / K_N` (dimensionless, > 0).
    pub kt_ratio: R,
    /// `C_T / C_N` (dimensionless, ≥ 0): an optional tangential dashpot. The paper has
    /// none (`F_TD = 0`, ratio 0, the default); without it a sticking contact's tangential
    /// spring oscillates undamped, so a deposit never comes fully to rest.
    pub ct_ratio: R,
    /// Friction coefficient μ_f between particles.
    pub mu_particle: R,
    /// Friction coefficient μ_f between a particle and the bed.
    pub mu_bed: R,
    /// Friction coefficient μ_f between a particle and a wall.
    pub mu_wall: R,
    /// DEM sub-steps per contact duration `n` (≥ 2): `Δt = min(t_c, τ_drag) / n`, the
    /// fraction `1/n` taken as `R::ONE / n` ([`DemParams::substep_fraction`]). Stable
    /// down to ~3.3; the rebound error is first order (worst at low e: e = 0.2 comes out
    /// 1.7 % low at 20 and 0.15 % at 1000), so pick ≥ 500 where restitution matters to
    /// 0.5 %.
    pub steps_per_contact: R,
    /// Largest number of sub-steps one [`Dem::advance`] may take before it fails.
    pub max_substeps: u32,
    /// How the particles are stepped inside a fluid step ([`Stepping`]).
    pub stepping: Stepping,
    /// Normal speed (m/s, ≥ 0) above which a particle approaching (or rebounding from)
    /// the bed or a wall is an impact, resolved by sub-steps with the spring-dashpot of
    /// eqs 16-21; below it the contact is enduring and solved implicitly over the step
    /// ([`Stepping::Multirate`] only), and a rebound slower than it is not resolved.
    /// Likewise two particles meeting faster than it along their line of centres are an
    /// impact; a cluster without one is stepped with its contacts enduring
    /// (`dem::deposit`). Default 0.01 m/s: a rebound at that speed rises 5 µm.
    pub impact_speed: R,
    /// Stiffness floor of [`Stiffness::ContactDuration`] pairs ([`Stepping::Multirate`]
    /// only; default on): the spring of the heavier particle against its equal, so a
    /// large boulder does not sink into a small one ([`multirate`]).
    pub stiffness_floor: bool,
    /// Speed (m/s) below which a particle touching the bed is labelled deposited.
    pub deposit_speed: R,
    /// Verlet skin of the neighbour list over the largest radius (≥ 0): pairs closer than
    /// `r_i + r_j + skin` are listed and the list is kept until a particle has moved
    /// `skin/2`. 0 rebuilds the cell grid every sub-step. Results do not depend on it.
    pub skin_ratio: R,
    /// Rest (sleep) speed, m/s (≥ 0; **0 disables resting**). A particle that drifts less
    /// than this on average (net displacement below `rest_speed × rest_time`, speed below
    /// `10 × rest_speed`), in contact with something, for [`DemParams::rest_time`], in
    /// fluid slower than this (or dry) or held on the bed by friction with a margin of 2
    /// against the fluid force, together with all its particle partners, is put to rest:
    /// frozen, skipped in integration and force evaluation (see "Resting particles" in the
    /// module doc). Default 0.01 m/s (0.6 % of `√(g R)` for a 0.25 m boulder, 0.2 % for a
    /// 3 m one; a sleeping particle loses at most `½ m (10 v)²` = 5·10⁻³ J/kg).
    pub rest_speed: R,
    /// Time (s, > 0) a particle must satisfy the rest criterion without interruption
    /// before it may be put to rest. Default 0.5 s: a particle creeping from rest with an
    /// acceleration below `2 rest_speed / rest_time` = 0.04 m/s² (0.4 % g) can be frozen.
    pub rest_time: R,
    /// Wake threshold on the fluid force (dimensionless, > 0): a resting particle wakes
    /// when its buoyant weight plus drag at zero velocity changes by more than this times
    /// its weight `m g` from the value it had when put to rest. Default 0.02.
    pub rest_force_ratio: R,
}

impl<R: Real> DemParams<R> {
    /// Parameters with the given stiffness and restitution, and defaults elsewhere:
    /// g = 9.81 m/s², water (1000 kg/m³, dry below 1 mm), `C_d = 0.44`, `K_T/K_N = 2/7`,
    /// no tangential dashpot, μ_f = 0.5 everywhere, 20 sub-steps per contact (t_c/20), at most
    /// 10⁶ sub-steps,
    /// deposited below 1 mm/s, neighbour skin 0.2 R_max, resting below 0.01 m/s for
    /// 0.5 s, woken by a fluid-force change of 2 % of the weight.
    pub fn new(stiffness: Stiffness<R>, restitution: R) -> Self {
        let f = R::from_f64;
        DemParams {
            gravity: f(crate::rheology::GRAVITY),
            fluid_density: f(1000.0),
            dry_depth: f(1e-3),
            drag: DragLaw::Constant { cd: f(0.44) },
            stiffness,
            restitution,
            kt_ratio: f(2.0 / 7.0),
            ct_ratio: R::ZERO,
            mu_particle: f(0.5),
            mu_bed: f(0.5),
            mu_wall: f(0.5),
            steps_per_contact: f(20.0),
            max_substeps: 1_000_000,
            stepping: Stepping::Multirate,
            impact_speed: f(0.01),
            stiffness_floor: true,
            deposit_speed: f(1e-3),
            skin_ratio: f(0.2),
            rest_speed: f(0.01),
            rest_time: f(0.5),
            rest_force_ratio: f(0.02),
        }
    }

    /// The sub-step as a fraction of the contact duration (and of the drag relaxation
    /// time): `1 / steps_per_contact`.
    pub fn substep_fraction(&self) -> R {
        R::ONE / self.steps_per_contact
    }

    /// Checks every parameter's range.
    pub fn validate(&self) -> Result<()> {
        let bad = |what, expected| Err(Error::BadParameter { what, expected });
        let fin = |x: R| x.is_finite();
        if !fin(self.gravity) || self.gravity < R::ZERO {
            return bad("gravity", "finite, >= 0 m/s^2");
        }
        if !fin(self.fluid_density) || self.fluid_density < R::ZERO {
            return bad("fluid_density", "finite, >= 0 kg/m^3");
        }
        if !fin(self.dry_depth) || self.dry_depth < R::ZERO {
            return bad("dry_depth", "finite, >= 0 m");
        }
        match self.drag {
            DragLaw::Constant { cd } if !(fin(cd) && cd >= R::ZERO) => {
                return bad("drag cd", "finite, >= 0")
            }
            DragLaw::Stokes { viscosity } | DragLaw::SchillerNaumann { viscosity }
                if !(fin(viscosity) && viscosity > R::ZERO) =>
            {
                return bad("drag viscosity", "finite, > 0 Pa s")
            }
            DragLaw::Bingham {
                viscosity,
                yield_stress,
            } if !(fin(viscosity)
                && viscosity > R::ZERO
                && fin(yield_stress)
                && yield_stress >= R::ZERO) =>
            {
                return bad("drag Bingham", "viscosity > 0 Pa s, yield stress >= 0 Pa")
            }
            _ => {}
        }
        match self.stiffness {
            Stiffness::Constant { k_n } if !(fin(k_n) && k_n > R::ZERO) => {
                return bad("k_n", "finite, > 0 N/m")
            }
            Stiffness::ContactDuration { t_c } if !(fin(t_c) && t_c > R::ZERO) => {
                return bad("t_c", "finite, > 0 s")
            }
            _ => {}
        }
        if !(fin(self.restitution) && self.restitution > R::ZERO && self.restitution <= R::ONE) {
            return bad("restitution", "in (0, 1]");
        }
        if !(fin(self.kt_ratio) && self.kt_ratio > R::ZERO) {
            return bad("kt_ratio", "finite, > 0");
        }
        if !(fin(self.ct_ratio) && self.ct_ratio >= R::ZERO) {
            return bad("ct_ratio", "finite, >= 0");
        }
        for (mu, what) in [
            (self.mu_particle, "mu_particle"),
            (self.mu_bed, "mu_bed"),
            (self.mu_wall, "mu_wall"),
        ] {
            if !(fin(mu) && mu >= R::ZERO) {
                return bad(what, "finite, >= 0");
            }
        }
        if !(fin(self.steps_per_contact) && self.steps_per_contact >= R::from_f64(2.0)) {
            return bad("steps_per_contact", "finite, >= 2");
        }
        if self.max_substeps == 0 {
            return bad("max_substeps", ">= 1");
        }
        if !(fin(self.impact_speed) && self.impact_speed >= R::ZERO) {
            return bad("impact_speed", "finite, >= 0 m/s");
        }
        if !(fin(self.deposit_speed) && self.deposit_speed >= R::ZERO) {
            return bad("deposit_speed", "finite, >= 0 m/s");
        }
        if !(fin(self.skin_ratio) && self.skin_ratio >= R::ZERO) {
            return bad("skin_ratio", "finite, >= 0");
        }
        if !(fin(self.rest_speed) && self.rest_speed >= R::ZERO) {
            return bad("rest_speed", "finite, >= 0 m/s (0 disables resting)");
        }
        if !(fin(self.rest_time) && self.rest_time > R::ZERO) {
            return bad("rest_time", "finite, > 0 s");
        }
        if !(fin(self.rest_force_ratio) && self.rest_force_ratio > R::ZERO) {
            return bad("rest_force_ratio", "finite, > 0");
        }
        Ok(())
    }
}

/// A particle to insert.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct NewParticle<R> {
    /// Centre, m.
    pub position: [R; 3],
    /// Velocity, m/s.
    pub velocity: [R; 3],
    /// Radius, m (> 0).
    pub radius: R,
    /// Density ρ_p, kg/m³ (> 0); the mass is `ρ_p 4/3 π R³`.
    pub density: R,
    /// Element to start the locator's walk from.
    pub element_hint: u32,
}

/// Where a particle is in its life.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum ParticleState<R> {
    /// Moving with the flow or under gravity.
    Moving,
    /// Touching the bed and slower than [`DemParams::deposit_speed`] at the end of the
    /// last fluid step (still simulated: it can be entrained again), or at rest
    /// ([`Dem::is_resting`]: frozen until woken, possibly on other resting particles).
    Deposited,
    /// Left the mesh; no longer simulated.
    Exited {
        /// Time of exit, s.
        t: R,
        /// Position where it was found outside, m.
        position: [R; 3],
        /// Last element it was in.
        last_element: u32,
    },
}

pub(crate) const STATE_MOVING: u32 = 0;
pub(crate) const STATE_DEPOSITED: u32 = 1;
pub(crate) const STATE_EXITED: u32 = 2;
/// At rest (sleeping): frozen, an obstacle for the others, reported as deposited.
pub(crate) const STATE_RESTING: u32 = 3;

/// Kinds of contact partner, in the top bits of a [`Contact`] key.
const KIND_PARTICLE: u64 = 0;
const KIND_BED: u64 = 1;
const KIND_WALL: u64 = 2;
const KIND_STRUCTURE: u64 = 3;

/// One entry of a particle's contact history.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct Contact<R> {
    key: u64,
    xi: [R; 3],
}

impl<R: Copy> Contact<R> {
    /// Whom the contact is with: `(kind, id)`, kind 0 = particle, 1 = bed triangle,
    /// 2 = wall edge.
    pub fn partner(&self) -> (u32, u32) {
        ((self.key >> 32) as u32, self.key as u32)
    }
    /// Accumulated tangential displacement ξ, m.
    pub fn displacement(&self) -> [R; 3] {
        self.xi
    }
}

/// The contact history of one particle: contacts with the bed, walls and particles of a
/// higher index. Capacity `C`; more simultaneous contacts is an error.
pub type ContactList<R, const C: usize> = heapless::Vec<Contact<R>, C>;

/// Scalars per particle: position 3, velocity 3, force 3, fluid velocity 3, drag
/// coefficient 1, radius 1, mass 1, density 1, drag impulse 3, drag position 3, exit
/// time 1, neighbour-list reference position 3, calm time 1, fluid force at rest 3.
pub const REALS_PER_PARTICLE: usize = 30;
/// Default neighbour-list slots per particle (partners of higher index within reach).
pub const DEFAULT_NEIGHBOURS: usize = 32;
/// `u32` words per particle outside the grid: state, element, drag element, rest flags,
/// and the multirate cluster root, link, tail and mark.
pub const WORDS_PER_PARTICLE: usize = 8;

/// Buffer sizes for a particle capacity and a grid cell capacity.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct DemLayout {
    /// Maximum number of particles.
    pub capacity: usize,
    /// Maximum number of cells of the dense grid, the default (it coarsens to fit; 2–8 ×
    /// `capacity` is ample for a compact pile). The sparse grid
    /// ([`DemLayout::sparse_grid`]) sizes itself from `capacity` and ignores this.
    pub cell_capacity: usize,
    /// Neighbour-list slots per particle ([`DEFAULT_NEIGHBOURS`]).
    pub neighbours: usize,
    /// The cell grid of the neighbour search ([`GridKind::Dense`] of `cell_capacity`
    /// cells by default).
    pub grid: GridKind,
}

impl DemLayout {
    /// A layout with [`DEFAULT_NEIGHBOURS`] neighbour slots per particle on the dense
    /// grid of `cell_capacity` cells.
    pub const fn new(capacity: usize, cell_capacity: usize) -> Self {
        DemLayout {
            capacity,
            cell_capacity,
            neighbours: DEFAULT_NEIGHBOURS,
            grid: GridKind::Dense {
                cells: cell_capacity,
            },
        }
    }
    /// The same layout on the sparse grid, whose storage (8 words per particle) and cost
    /// do not depend on the particles' extent (docs/numerics.md §5.6).
    pub const fn sparse_grid(self) -> Self {
        DemLayout {
            grid: GridKind::Sparse,
            ..self
        }
    }
    /// The same layout with `k` neighbour slots per particle.
    pub const fn with_neighbours(self, k: usize) -> Self {
        DemLayout {
            neighbours: k,
            ..self
        }
    }
    /// Length of the `R` buffer.
    pub const fn reals(&self) -> usize {
        REALS_PER_PARTICLE * self.capacity
    }
    /// Length of the `u32` buffer.
    pub const fn words(&self) -> usize {
        WORDS_PER_PARTICLE * self.capacity
            + self.grid.words(self.capacity)
            + self.capacity * (self.neighbours + 1)
    }
    /// Length of the contact-list buffer.
    pub const fn contact_lists(&self) -> usize {
        self.capacity
    }
    /// Total bytes of the three buffers for scalar `R` and contact capacity `C`.
    pub const fn bytes<R: Real, const C: usize>(&self) -> usize {
        self.reals() * core::mem::size_of::<R>()
            + self.words() * 4
            + self.contact_lists() * core::mem::size_of::<ContactList<R, C>>()
    }
    /// Bytes of state per particle: everything, the sparse grid included, except the
    /// dense grid's per-cell words (and the sparse grid's 4 fixed words).
    pub const fn bytes_per_particle<R: Real, const C: usize>(&self) -> usize {
        let grid = match self.grid {
            GridKind::Sparse => SparseGrid::<f64>::words(1) - SparseGrid::<f64>::words(0),
            GridKind::Dense { .. } => CellGrid::<f64>::words(1, 0) - CellGrid::<f64>::words(0, 0),
        };
        REALS_PER_PARTICLE * core::mem::size_of::<R>()
            + (WORDS_PER_PARTICLE + grid + self.neighbours + 1) * 4
            + core::mem::size_of::<ContactList<R, C>>()
    }
}

/// What one [`Dem::advance`] did.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct DemStepReport<R> {
    /// Sub-steps taken.
    pub substeps: u32,
    /// Smallest sub-step, s.
    pub dt_min: R,
    /// Largest sub-step, s.
    pub dt_max: R,
    /// Particles that left the mesh during this step.
    pub exited: u32,
    /// Largest number of simultaneous contacts in a sub-step.
    pub contacts: u32,
    /// Largest overlap over the step as a fraction of the smaller diameter in contact.
    pub max_overlap_ratio: R,
    /// Particles at rest at the end of the step.
    pub resting: u32,
    /// Wake-ups during the step (a particle woken twice counts twice).
    pub woken: u32,
    /// Steps taken by the particles, summed over the particles (a uniform sub-step counts
    /// once per awake particle).
    pub particle_steps: u32,
    /// Multirate: contact clusters (and impacts) sub-stepped during the step.
    pub clusters: u32,
    /// Multirate: particles in those clusters.
    pub clustered: u32,
    /// Multirate: particles with an impact on the bed or a wall at the step's start.
    pub impacts: u32,
    /// Multirate: clusters without an impact stepped with their contacts enduring
    /// (solved implicitly) during the step.
    pub enduring_clusters: u32,
    /// Multirate: particles in those clusters.
    pub enduring_clustered: u32,
    /// Multirate: enduring clusters whose contacts overflowed the implicit solver's
    /// buffer (or, masses differing by more than `dem::deposit::MIXED`, needed more than
    /// one direct block and did not settle within `dem::deposit::PASSES_BLOCKS` passes),
    /// resolved by sub-steps for the rest of their
    /// macro step instead.
    pub enduring_overflows: u32,
}

/// Constants derived once from [`DemParams`].
#[derive(Copy, Clone, Debug)]
struct Derived<R> {
    ln_e: R,
    /// `2|ln e| / √(π² + ln²e)`: `C_N = this × √(m* K_N)`.
    c_factor: R,
    /// `(π² + ln²e)` for the contact-duration stiffness.
    pi2_ln2: R,
}

/// The particle store and the DEM stepper, over caller-owned storage.
///
/// `C` is the capacity of each particle's contact list.
pub struct Dem<'a, R: Real, const C: usize = DEFAULT_CONTACTS> {
    params: DemParams<R>,
    derived: Derived<R>,
    store: Store<'a, R, C>,
    grid: NeighbourList<'a, R>,
}

/// The particle arrays (structure of arrays; vector fields interleaved `x, y, z`).
struct Store<'a, R, const C: usize> {
    cap: usize,
    len: usize,
    pos: &'a mut [R],
    vel: &'a mut [R],
    force: &'a mut [R],
    uflow: &'a mut [R],
    dcoef: &'a mut [R],
    radius: &'a mut [R],
    mass: &'a mut [R],
    density: &'a mut [R],
    jdrag: &'a mut [R],
    dpos: &'a mut [R],
    exit_t: &'a mut [R],
    /// Time (s) the rest criterion has held without interruption.
    calm_t: &'a mut [R],
    /// Buoyant weight plus drag at zero velocity (N) when put to rest.
    fref: &'a mut [R],
    state: &'a mut [u32],
    /// Per-sub-step flags of the rest bookkeeping (`step::FLAG_*`).
    rest: &'a mut [u32],
    /// A particle was woken outside [`Dem::advance`]: propagate to its resting partners.
    wake_pending: bool,
    /// The share of a held particle's drag impulse (set for the whole fluid step when it
    /// is found held) that it keeps if it wakes now: the fraction of the fluid step it
    /// has rested through (0 at the step's start, 1 outside [`Dem::advance`]).
    wake_keeps: R,
    elem: &'a mut [u32],
    delem: &'a mut [u32],
    /// Multirate: the lowest particle index of each particle's contact cluster.
    group: &'a mut [u32],
    /// Multirate: the next member of the cluster, in index order (`u32::MAX` ends it).
    next: &'a mut [u32],
    /// Multirate: the last member of the cluster a root heads (while it is built).
    tail: &'a mut [u32],
    /// Multirate: per-particle marks (`multirate::MARK_*`).
    mark: &'a mut [u32],
    contacts: &'a mut [ContactList<R, C>],
}

/// The solid phase's state between steps: every particle array (all `capacity` slots, so
/// that the bits of slots not yet used are restored too), the contact histories and the
/// neighbour list. The parameters and their derived constants are rebuilt at
/// construction. Element indices are checked against the mesh by the caller
/// ([`Dem::check_elements`]), who knows it.
impl<R: Real, const C: usize> crate::snapshot::Snapshot for Dem<'_, R, C> {
    fn snapshot<A: crate::snapshot::StateAccess>(&mut self, a: &mut A) -> Result<()> {
        let s = &mut self.store;
        a.count("particle count", &mut s.len, s.cap)?;
        a.reals("particle positions", s.pos)?;
        a.reals("particle velocities", s.vel)?;
        a.reals("particle forces", s.force)?;
        a.reals("fluid velocity at particles", s.uflow)?;
        a.reals("drag coefficients", s.dcoef)?;
        a.reals("particle radii", s.radius)?;
        a.reals("particle masses", s.mass)?;
        a.reals("particle densities", s.density)?;
        a.reals("drag impulses", s.jdrag)?;
        a.reals("drag positions", s.dpos)?;
        a.reals("exit times", s.exit_t)?;
        a.reals("calm times", s.calm_t)?;
        a.reals("fluid forces at rest", s.fref)?;
        a.words("particle states", s.state, STATE_RESTING + 1)?;
        a.words("rest flags", s.rest, 16)?;
        a.flag("pending wake-up", &mut s.wake_pending)?;
        a.raw_words("particle elements", s.elem)?;
        a.raw_words("drag elements", s.delem)?;
        for list in s.contacts.iter_mut() {
            contact_list_state(a, list)?;
        }
        crate::snapshot::Snapshot::snapshot(&mut self.grid, a)
    }
}

/// One contact history: its length (at most `C`), then each contact's key and ξ.
fn contact_list_state<R: Real, const C: usize, A: crate::snapshot::StateAccess>(
    a: &mut A,
    list: &mut ContactList<R, C>,
) -> Result<()> {
    let mut n = list.len();
    a.count("contact count", &mut n, C)?;
    if a.restoring() {
        list.clear();
        while list.len() < n {
            list.push(Contact::default())
                .map_err(|_| a.refuse("contact count"))?;
        }
    }
    for c in list.iter_mut() {
        a.u64("contact key", &mut c.key)?;
        a.reals("contact displacement", &mut c.xi)?;
    }
    Ok(())
}

impl<R: Real, const C: usize> Dem<'_, R, C> {
    /// Fails unless every particle's element and drag element is below `elems` (a
    /// restored state's indices into the mesh).
    pub fn check_elements(&self, elems: usize) -> Result<()> {
        let s = &self.store;
        let bad = |v: &[u32]| v.iter().any(|&e| e as usize >= elems);
        if bad(s.elem) || bad(s.delem) {
            return Err(Error::BadSnapshot {
                what: "particle elements (outside the mesh)",
                offset: 0,
            });
        }
        Ok(())
    }
}

#[inline]
fn v3<R: Real>(a: &[R], i: usize) -> Vector3<R> {
    Vector3::new(a[3 * i], a[3 * i + 1], a[3 * i + 2])
}

#[inline]
fn set3<R: Real>(a: &mut [R], i: usize, v: &Vector3<R>) {
    a[3 * i] = v.x;
    a[3 * i + 1] = v.y;
    a[3 * i + 2] = v.z;
}

#[inline]
fn add3<R: Real>(a: &mut [R], i: usize, v: &Vector3<R>) {
    a[3 * i] += v.x;
    a[3 * i + 1] += v.y;
    a[3 * i + 2] += v.z;
}

impl<'a, R: Real, const C: usize> Dem<'a, R, C> {
    /// A store for `layout.capacity` particles over the three buffers (lengths from
    /// [`DemLayout`]); fails on bad parameters or short buffers.
    pub fn new(
        params: DemParams<R>,
        layout: DemLayout,
        reals: &'a mut [R],
        words: &'a mut [u32],
        contacts: &'a mut [ContactList<R, C>],
    ) -> Result<Self> {
        params.validate()?;
        if C == 0 {
            return Err(Error::BadParameter {
                what: "contact list capacity C",
                expected: ">= 1",
            });
        }
        let n = layout.capacity;
        if n > u32::MAX as usize / 4 {
            return Err(Error::BadParameter {
                what: "particle capacity",
                expected: "< 2^30",
            });
        }
        let mut cr = Carve::new(reals);
        let pos = cr.take(3 * n, "particle positions")?;
        let vel = cr.take(3 * n, "particle velocities")?;
        let force = cr.take(3 * n, "particle forces")?;
        let uflow = cr.take(3 * n, "fluid velocity at particles")?;
        let dcoef = cr.take(n, "drag coefficients")?;
        let radius = cr.take(n, "particle radii")?;
        let mass = cr.take(n, "particle masses")?;
        let density = cr.take(n, "particle densities")?;
        let jdrag = cr.take(3 * n, "drag impulses")?;
        let dpos = cr.take(3 * n, "drag positions")?;
        let exit_t = cr.take(n, "exit times")?;
        let nl_reals = cr.take(3 * n, "neighbour list reference positions")?;
        let calm_t = cr.take(n, "calm times")?;
        let fref = cr.take(3 * n, "fluid forces at rest")?;
        let mut cw = Carve::new(words);
        let state = cw.take(n, "particle states")?;
        let elem = cw.take(n, "particle elements")?;
        let delem = cw.take(n, "drag elements")?;
        let rest = cw.take(n, "rest flags")?;
        let group = cw.take(n, "cluster roots")?;
        let next = cw.take(n, "cluster links")?;
        let tail = cw.take(n, "cluster tails")?;
        let mark = cw.take(n, "cluster marks")?;
        if layout.neighbours == 0 {
            return Err(Error::BadParameter {
                what: "neighbours per particle",
                expected: ">= 1",
            });
        }
        let gw = cw.take(
            layout.grid.words(n) + n * (layout.neighbours + 1),
            "grid and neighbour list",
        )?;
        let grid = NeighbourList::new(
            n,
            layout.grid,
            layout.neighbours,
            params.skin_ratio,
            gw,
            nl_reals,
        )?;
        if contacts.len() < n {
            return Err(Error::StorageTooSmall {
                what: "contact lists",
                needed: n,
                got: contacts.len(),
            });
        }
        let contacts = &mut contacts[..n];
        for c in contacts.iter_mut() {
            c.clear();
        }
        let ln_e = params.restitution.ln();
        let pi2_ln2 = pi::<R>() * pi::<R>() + ln_e * ln_e;
        let derived = Derived {
            ln_e,
            c_factor: R::from_f64(2.0) * ln_e.abs() / pi2_ln2.sqrt(),
            pi2_ln2,
        };
        Ok(Dem {
            params,
            derived,
            store: Store {
                cap: n,
                len: 0,
                pos,
                vel,
                force,
                uflow,
                dcoef,
                radius,
                mass,
                density,
                jdrag,
                dpos,
                exit_t,
                calm_t,
                fref,
                state,
                rest,
                wake_pending: false,
                wake_keeps: R::ONE,
                elem,
                delem,
                group,
                next,
                tail,
                mark,
                contacts,
            },
            grid,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &DemParams<R> {
        &self.params
    }

    /// Number of particles inserted so far (exited ones included).
    pub fn len(&self) -> usize {
        self.store.len
    }

    /// Whether no particle has been inserted.
    pub fn is_empty(&self) -> bool {
        self.store.len == 0
    }

    /// Maximum number of particles.
    pub fn capacity(&self) -> usize {
        self.store.cap
    }

    /// Inserts a particle (possibly mid-run) and returns its index. Fails — and inserts
    /// nothing — when the store is full, the data are not finite or not positive, or the
    /// position is outside the mesh.
    pub fn insert<T: Terrain<R>>(&mut self, terrain: &T, p: NewParticle<R>) -> Result<usize> {
        let s = &mut self.store;
        let i = s.len;
        if i >= s.cap {
            return Err(Error::CapacityExceeded {
                what: "particles",
                capacity: s.cap,
            });
        }
        let bad = |what| Err(Error::BadParticle { what, particle: i });
        if !p.position.iter().all(|x| x.is_finite()) {
            return bad("position not finite");
        }
        if !p.velocity.iter().all(|x| x.is_finite()) {
            return bad("velocity not finite");
        }
        if !(p.radius.is_finite() && p.radius > R::ZERO) {
            return bad("radius not finite and > 0 m");
        }
        if !(p.density.is_finite() && p.density > R::ZERO) {
            return bad("density not finite and > 0 kg/m^3");
        }
        let e = match terrain.locate(p.position[0], p.position[1], p.element_hint) {
            Locate::Inside(e) => e,
            Locate::Outside { .. } => return bad("position outside the mesh"),
        };
        let mass = p.density * sphere_volume(p.radius);
        if !(mass.is_finite() && mass > R::ZERO) {
            return bad("mass not finite and > 0 kg");
        }
        for k in 0..3 {
            s.pos[3 * i + k] = p.position[k];
            s.vel[3 * i + k] = p.velocity[k];
            s.force[3 * i + k] = R::ZERO;
            s.uflow[3 * i + k] = R::ZERO;
            s.jdrag[3 * i + k] = R::ZERO;
            s.dpos[3 * i + k] = p.position[k];
        }
        s.dcoef[i] = R::ZERO;
        s.radius[i] = p.radius;
        s.mass[i] = mass;
        s.density[i] = p.density;
        s.exit_t[i] = R::ZERO;
        s.calm_t[i] = R::ZERO;
        for k in 0..3 {
            s.fref[3 * i + k] = R::ZERO;
        }
        s.rest[i] = 0;
        s.state[i] = STATE_MOVING;
        s.elem[i] = e;
        s.delem[i] = e;
        s.contacts[i].clear();
        s.len = i + 1;
        Ok(i)
    }

    /// Position of particle `i`, m (`None` if `i` is out of range).
    pub fn position(&self, i: usize) -> Option<[R; 3]> {
        (i < self.store.len).then(|| {
            let p = &self.store.pos;
            [p[3 * i], p[3 * i + 1], p[3 * i + 2]]
        })
    }

    /// Velocity of particle `i`, m/s.
    pub fn velocity(&self, i: usize) -> Option<[R; 3]> {
        (i < self.store.len).then(|| {
            let p = &self.store.vel;
            [p[3 * i], p[3 * i + 1], p[3 * i + 2]]
        })
    }

    /// Sets the velocity of particle `i` (m/s), e.g. to launch it.
    pub fn set_velocity(&mut self, i: usize, v: [R; 3]) -> Result<()> {
        if i >= self.store.len {
            return Err(Error::BadParticle {
                what: "index out of range",
                particle: i,
            });
        }
        if !v.iter().all(|x| x.is_finite()) {
            return Err(Error::BadParticle {
                what: "velocity not finite",
                particle: i,
            });
        }
        for (k, x) in v.iter().enumerate() {
            self.store.vel[3 * i + k] = *x;
        }
        // Launched: a resting particle wakes (its resting partners at the next advance).
        self.store.calm_t[i] = R::ZERO;
        if self.store.state[i] == STATE_RESTING {
            self.store.state[i] = STATE_MOVING;
            self.store.wake_pending = true;
        }
        Ok(())
    }

    /// Radius of particle `i`, m.
    pub fn radius(&self, i: usize) -> Option<R> {
        (i < self.store.len).then(|| self.store.radius[i])
    }

    /// Mass of particle `i`, kg.
    pub fn mass(&self, i: usize) -> Option<R> {
        (i < self.store.len).then(|| self.store.mass[i])
    }

    /// Density of particle `i`, kg/m³.
    pub fn density(&self, i: usize) -> Option<R> {
        (i < self.store.len).then(|| self.store.density[i])
    }

    /// Element that holds particle `i` (the last one, if it has exited).
    pub fn element(&self, i: usize) -> Option<u32> {
        (i < self.store.len).then(|| self.store.elem[i])
    }

    /// State of particle `i`.
    pub fn state(&self, i: usize) -> Option<ParticleState<R>> {
        (i < self.store.len).then(|| match self.store.state[i] {
            STATE_MOVING => ParticleState::Moving,
            STATE_DEPOSITED | STATE_RESTING => ParticleState::Deposited,
            _ => {
                let p = &self.store.pos;
                ParticleState::Exited {
                    t: self.store.exit_t[i],
                    position: [p[3 * i], p[3 * i + 1], p[3 * i + 2]],
                    last_element: self.store.elem[i],
                }
            }
        })
    }

    /// Whether particle `i` is at rest (sleeping: frozen and skipped until woken; its
    /// [`Dem::state`] is [`ParticleState::Deposited`]).
    pub fn is_resting(&self, i: usize) -> Option<bool> {
        (i < self.store.len).then(|| self.store.state[i] == STATE_RESTING)
    }

    /// Number of particles at rest.
    pub fn resting_count(&self) -> usize {
        let s = &self.store;
        s.state[..s.len]
            .iter()
            .filter(|&&x| x == STATE_RESTING)
            .count()
    }

    /// Contact history of particle `i` (bed, walls, and particles of higher index).
    pub fn contacts(&self, i: usize) -> Option<&[Contact<R>]> {
        (i < self.store.len).then(|| self.store.contacts[i].as_slice())
    }

    /// The drag impulse of the last [`Dem::advance`] on particle `i`: `(J, element,
    /// position)` with `J = Σ F_FD Δt` (N·s) exactly as applied to the particle over the
    /// fluid step, and the element and position (m) it had at the step's start. The fluid
    /// must receive `−J` (eq 4).
    pub fn drag_impulse(&self, i: usize) -> Option<([R; 3], u32, [R; 3])> {
        (i < self.store.len).then(|| {
            let j = &self.store.jdrag;
            let p = &self.store.dpos;
            (
                [j[3 * i], j[3 * i + 1], j[3 * i + 2]],
                self.store.delem[i],
                [p[3 * i], p[3 * i + 1], p[3 * i + 2]],
            )
        })
    }

    /// Kinetic energy of the particles still in the domain, J.
    pub fn kinetic_energy(&self) -> R {
        let s = &self.store;
        let mut e = R::ZERO;
        for i in 0..s.len {
            if s.state[i] != STATE_EXITED {
                let v = v3(s.vel, i);
                e += R::from_f64(0.5) * s.mass[i] * v.dot(&v);
            }
        }
        e
    }

    /// FNV-1a digest of positions, velocities, states and drag impulses (determinism
    /// checks and golden files).
    pub fn digest(&self) -> u64 {
        let s = &self.store;
        let n = s.len;
        let mut d = crate::digest::Digest::new();
        d.reals(&s.pos[..3 * n])
            .reals(&s.vel[..3 * n])
            .reals(&s.jdrag[..3 * n]);
        for &x in &s.state[..n] {
            d.u64(x as u64);
        }
        d.value()
    }

    /// Advances the particles over one fluid step of `dt_fluid` (s) starting at time `t`
    /// (s), with the flow held fixed, using the built-in cell grid for neighbour search.
    pub fn advance<T: Terrain<R>, F: FlowField<R>>(
        &mut self,
        terrain: &T,
        flow: &F,
        t: R,
        dt_fluid: R,
    ) -> Result<DemStepReport<R>> {
        let stepper = match self.params.stepping {
            Stepping::Uniform => step::<R, C, T, F, NeighbourList<'a, R>>,
            Stepping::Multirate => multirate::step::<R, C, T, F, NeighbourList<'a, R>>,
        };
        let report = stepper(
            &self.params,
            &self.derived,
            &mut self.store,
            terrain,
            flow,
            t,
            dt_fluid,
            &mut self.grid,
        );
        self.store.wake_keeps = R::ONE;
        report
    }

    /// As [`Dem::advance`], with a caller-provided pair search (e.g. a test oracle).
    pub fn advance_with<T: Terrain<R>, F: FlowField<R>, S: PairSearch<R>>(
        &mut self,
        terrain: &T,
        flow: &F,
        t: R,
        dt_fluid: R,
        search: &mut S,
    ) -> Result<DemStepReport<R>> {
        let stepper = match self.params.stepping {
            Stepping::Uniform => step::<R, C, T, F, S>,
            Stepping::Multirate => multirate::step::<R, C, T, F, S>,
        };
        let report = stepper(
            &self.params,
            &self.derived,
            &mut self.store,
            terrain,
            flow,
            t,
            dt_fluid,
            search,
        );
        self.store.wake_keeps = R::ONE;
        report
    }

    /// Number of neighbour-list rebuilds so far (diagnostics).
    pub fn neighbour_rebuilds(&self) -> u64 {
        self.grid.rebuilds()
    }

    /// The sub-step limit from contacts alone, s: `t_c / steps_per_contact` of the lightest pair
    /// (`m* = m_min/2`), or `None` with no particle in the domain.
    pub fn contact_substep(&self) -> Option<R> {
        contact_dt(&self.params, &self.derived, &self.store)
    }
}
