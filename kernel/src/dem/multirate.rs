//! Multirate stepping of the solid phase ([`super::Stepping::Multirate`], docs/numerics.md
//! §5.5): each particle costs what its own physics requires.
//!
//! ## Exact drag
//! Over a step `Δt` with the body force `F` (buoyant weight, contacts), the drag
//! coefficient `D` (eq 15 linearised about the relative velocity at the step's start) and
//! the fluid velocity `u` held fixed, `m dv/dt = F + D (u − v)` is integrated exactly:
//!
//! ```text
//! v¹ = v⁰ + (F + D (u − v⁰)) Δt φ(a) / m,   φ(a) = (1 − e^(−a))/a,   a = D Δt / m,
//! x¹ = x⁰ + Δt v¹,
//! ```
//!
//! so a particle in a uniform flow reaches its drag (terminal) velocity whatever the
//! step, and the drag relaxation time no longer limits the step. The drag impulse handed
//! to the fluid (eq 4) is the one applied, `J = m (v¹ − v⁰) − F Δt`, so fluid plus
//! particles exchange momentum exactly to round-off.
//!
//! ## Who sub-steps
//! At the start of each fluid step (positions and velocities as they are then):
//! - two particles are **near** when their gap is below
//!   `m_ij = 0.02 (r_i + r_j) + 2 |v_i − v_j| Δt_f + g Δt_f²` (capped at the largest
//!   radius); the connected components of the near graph are the **clusters**, each named
//!   by its lowest particle index (union by the lower root, so the partition and the
//!   names do not depend on the order the pairs are found in);
//! - a particle has an **impact** when a bed or wall feature within its own margin
//!   `m_i = 0.04 r_i + 2 |v_i| Δt_f + g Δt_f²` is approached faster than
//!   [`super::DemParams::impact_speed`] (or, overlapping, left faster than it);
//! - a resting particle near an awake one is woken first (with its resting partners).
//!
//! The fluid step is first split into equal **macro steps**, as many as keep
//! `4 v_max Δt + g Δt²` within half the largest radius (so the cap on the margins does not
//! bite); the classification below and the stepping are repeated for each, the flow held.
//!
//! Clusters with an impact — a member's against the bed or a wall, or a near pair
//! approaching faster than [`super::DemParams::impact_speed`] (or overlapped with that
//! much energy, [`pair_impact`]) — are **sub-stepped** over the macro step at their
//! own contact duration, `t_c / n` (the lightest pair of the cluster, with the stiffness
//! floor below), with the resolved spring-dashpot of eqs 16-21 for every contact. Other
//! clusters of two or more are **enduring**: they take the steps of a free particle, all
//! their contacts solved implicitly ([`super::deposit`]). Any
//! other particle is **free**: it takes the fluid step, split only so that it travels at
//! most half its radius per step (`|v|` or `√(g r)`, whichever is larger), and its bed
//! and wall contacts are **enduring**, solved implicitly over the step ([`enduring`]).
//!
//! Order: roots (clusters and free particles) in increasing index; within a cluster,
//! each sub-step evaluates body forces, then contacts, then integrates, particles in
//! index order. Clusters do not touch one another nor the free particles during the step
//! (a pair ignored because it joined within the step is a cluster at the next), so the
//! result is the same bits whatever the order of the roots and however memory holds them.
//!
//! ## Stiffness floor
//! With a contact-duration stiffness ([`super::Stiffness::ContactDuration`]) a pair's
//! spring is that of the heavier particle against its equal,
//! `K_N = ½ max(m_i, m_j) (π² + ln²e)/t_c²`, and the dashpot keeps the restitution for
//! the actual reduced mass, `C_N = 2|ln e| √(m* K_N) / √(π² + ln²e)`. Equal particles
//! are unchanged; a large boulder resting on a small one overlaps as little as on its
//! equal (instead of `m_large/m_small` times more). Likewise a bed or wall contact of a
//! cluster member has at least the spring of its heaviest near partner against the bed
//! (`K_N = m_load (π² + ln²e)/t_c²`, `m_load` the heaviest of the member and the
//! particles near it at the start of the macro step), since that one may rest on it.
//! The floored contacts are shorter, and the cluster sub-step follows the shortest
//! present, `t_c √(min_i m_i/m_load,i)`: a light member far from the cluster's heaviest
//! one does not take its spring, nor set the cluster's step.
//!
//! ## Enduring contacts
//! A free particle's bed and wall contacts (gathered with the sphere grown by its margin,
//! so a gap that closes during the step counts) are an implicit spring-dashpot: with
//! `v¹ = v_free + B Σ F_c` (`B = Δt φ(a)/m`, `v_free` the velocity without contacts), each
//! contact's normal force is `F_n = max(0, K_N δ¹ − C_N v_n¹)`, `δ¹ = δ⁰ − Δt v_n¹`, and
//! its tangential force the backward-Euler spring `−K_T (ξ⁰ + Δt v_t¹) − C_T v_t¹` capped
//! by `μ K_N δ¹` (Coulomb on the elastic part, as eq 21), solved by a fixed number of
//! projected Gauss–Seidel sweeps over the contacts in their gathering order. Its cost does
//! not depend on the stiffness: a resting particle settles to `δ = m g / K_N` and sticks
//! below the friction limit, a sliding one slides at the Coulomb limit.

use super::deposit;
use super::forces::{self, NormalModel};
use super::step::{self, awake, Cand, FLAG_TOUCHED, FLAG_WAKE};
use super::{add3, set3, v3};
use super::{
    Contact, DemParams, DemStepReport, Derived, FlowField, Locate, PairSearch, ParticleView,
    Stiffness, Store, Terrain, KIND_BED, KIND_STRUCTURE, STATE_EXITED, STATE_RESTING,
};
use crate::error::{Error, Result};
use crate::real::Real;
use nalgebra::Vector3;

/// Mark: the particle has an impact at the start of the fluid step.
pub(super) const MARK_IMPACT: u32 = 1;
/// Mark (on a root): the cluster is sub-stepped.
pub(super) const MARK_SUB: u32 = 2;
/// Mark: the particle meets another in an impact at the start of the macro step.
pub(super) const MARK_PAIR_IMPACT: u32 = 4;
/// Mark (on a root): some member has an impact; the cluster is resolved by sub-steps
/// (else its contacts are enduring, [`super::deposit`]).
pub(super) const MARK_RESOLVE: u32 = 8;
/// End of a cluster's member list.
pub(super) const NONE: u32 = u32::MAX;
/// Near-contact margin over the sum of the radii (the part that does not move).
const NEAR_FRACTION: f64 = 0.02;
/// A free particle travels at most this fraction of its radius per step.
pub(super) const TRAVEL_FRACTION: f64 = 0.5;
/// Projected Gauss–Seidel sweeps over a free particle's enduring contacts.
const SWEEPS: usize = 8;

/// `φ(a) = (1 − e^(−a))/a` for `a ≥ 0` (1 at 0): below 0.1, where the difference would
/// lose up to a tenth of the digits, its Taylor series `Σ (−a)^k/(k + 1)!` to `a⁹`
/// (truncation below 3e-18 relative).
pub fn exp_factor<R: Real>(a: R) -> R {
    let c = R::from_f64;
    if a < c(0.1) {
        // Horner from the a⁹ term: 1/(k + 1)! for k = 9 down to 1.
        let mut p = c(1.0 / 3_628_800.0);
        for inv in [
            1.0 / 362_880.0,
            1.0 / 40_320.0,
            1.0 / 5_040.0,
            1.0 / 720.0,
            1.0 / 120.0,
            1.0 / 24.0,
            1.0 / 6.0,
            0.5,
        ] {
            p = c(inv) - a * p;
        }
        R::ONE - a * p
    } else {
        (R::ONE - (-a).exp()) / a
    }
}

#[allow(clippy::too_many_arguments)]
pub(super) fn step<R: Real, const C: usize, T: Terrain<R>, F: FlowField<R>, S: PairSearch<R>>(
    params: &DemParams<R>,
    derived: &Derived<R>,
    s: &mut Store<'_, R, C>,
    terrain: &T,
    flow: &F,
    t: R,
    dt_fluid: R,
    search: &mut S,
) -> Result<DemStepReport<R>> {
    let mut rep = step::begin_step(s, t, dt_fluid)?;
    let n = s.len;
    if !(0..n).any(|i| s.state[i] != STATE_EXITED) {
        rep.dt_min = R::ZERO;
        return Ok(rep);
    }
    let rest_on = params.rest_speed > R::ZERO;
    if rest_on || s.wake_pending {
        rep.woken += step::wake_by_flow(params, s, flow, rest_on, dt_fluid);
    }
    // Macro steps short enough that every pair that may meet within one is near at its
    // start: the near margin (≈ 4 v_max Δt) stays within half the largest radius.
    let n_macro = if dt_fluid > R::ZERO {
        macro_steps(params, s, dt_fluid)
    } else {
        0
    };
    let dt_m = dt_fluid / R::from_f64(n_macro.max(1) as f64);
    for k in 0..n_macro {
        if !(0..n).any(|i| awake(s.state[i])) {
            break;
        }
        let t = t + R::from_f64(k as f64) * dt_m;
        let dt_fluid = dt_m;
        let reach = near_reach(params, s, dt_fluid);
        search.build_within(
            &ParticleView {
                position: &s.pos[..3 * n],
                radius: &s.radius[..n],
                active: &s.state[..n],
                len: n,
            },
            reach,
        )?;
        if rest_on {
            s.wake_keeps = R::from_f64(k as f64) / R::from_f64(n_macro as f64);
            rep.woken += wake_near(s, search, dt_fluid, reach);
        }
        form_clusters(params, derived, s, terrain, search, dt_fluid, reach)?;
        for i in 0..n {
            if !awake(s.state[i]) || s.group[i] != i as u32 {
                continue;
            }
            let mut resolve_from = None;
            if s.mark[i] & MARK_SUB != 0 && s.mark[i] & MARK_RESOLVE == 0 {
                rep.enduring_clusters += 1;
                let mut k = i as u32;
                while k != NONE {
                    rep.enduring_clustered += 1;
                    k = s.next[k as usize];
                }
                resolve_from = deposit::step_cluster(
                    params,
                    derived,
                    s,
                    terrain,
                    flow,
                    search,
                    (i, reach),
                    t,
                    dt_fluid,
                    &mut rep,
                )?;
                if resolve_from.is_some() {
                    rep.enduring_overflows += 1;
                }
            } else if s.mark[i] & MARK_SUB != 0 {
                resolve_from = Some((t, dt_fluid));
            }
            if let Some((t_r, left)) = resolve_from {
                rep.clusters += 1;
                let mut k = i as u32;
                while k != NONE {
                    rep.clustered += 1;
                    rep.impacts += (s.mark[k as usize] & MARK_IMPACT != 0) as u32;
                    k = s.next[k as usize];
                }
                step_cluster(
                    params, derived, s, terrain, flow, search, i, t_r, left, &mut rep,
                )?;
            } else if s.mark[i] & MARK_SUB == 0 {
                step_free(params, derived, s, terrain, flow, i, t, dt_fluid, &mut rep)?;
            }
        }
    }
    if rep.substeps == 0 {
        rep.dt_min = R::ZERO;
    }
    if rest_on {
        step::put_to_rest(params, s, flow);
    }
    rep.resting = step::label_deposits(params, s);
    Ok(rep)
}

/// Number of macro steps of a fluid step `dt` (s): `⌈(4 v_max Δt + g Δt²)/(½ r_max)⌉`, at
/// least 1, at most `max_substeps`; 1 with fewer than two particles in the domain.
fn macro_steps<R: Real, const C: usize>(params: &DemParams<R>, s: &Store<'_, R, C>, dt: R) -> u64 {
    let (mut vmax, mut rmax, mut present) = (R::ZERO, R::ZERO, 0usize);
    for i in 0..s.len {
        present += (s.state[i] != STATE_EXITED) as usize;
        if awake(s.state[i]) {
            rmax = rmax.max(s.radius[i]);
            vmax = vmax.max(forces::norm(&v3(s.vel, i)));
        }
    }
    // A lone particle has no pair to meet.
    if rmax <= R::ZERO || present < 2 {
        return 1;
    }
    let f = R::from_f64;
    let need = f(4.0) * vmax * dt + params.gravity * dt * dt;
    steps_of(need, f(0.5) * rmax).min(params.max_substeps as u64)
}

/// The largest near-contact margin of the step, m: `0.1 r_max + 4 v_max Δt + g Δt²`,
/// capped at `r_max`.
fn near_reach<R: Real, const C: usize>(params: &DemParams<R>, s: &Store<'_, R, C>, dt: R) -> R {
    let (mut vmax, mut rmax) = (R::ZERO, R::ZERO);
    for i in 0..s.len {
        if s.state[i] == STATE_EXITED {
            continue;
        }
        rmax = rmax.max(s.radius[i]);
        if awake(s.state[i]) {
            vmax = vmax.max(forces::norm(&v3(s.vel, i)));
        }
    }
    let f = R::from_f64;
    (f(2.0 * NEAR_FRACTION) * rmax + f(4.0) * vmax * dt + params.gravity * dt * dt).min(rmax)
}

/// The near-contact margin of particles `i` and `j` (velocities `vi`, `vj`), m.
#[inline]
pub(super) fn pair_margin<R: Real>(
    params: &DemParams<R>,
    ri: R,
    rj: R,
    vi: &Vector3<R>,
    vj: &Vector3<R>,
    dt: R,
    reach: R,
) -> R {
    let f = R::from_f64;
    (f(NEAR_FRACTION) * (ri + rj)
        + f(2.0) * forces::norm(&(vi - vj)) * dt
        + params.gravity * dt * dt)
        .min(reach)
}

/// Whether particles `i` and `j` (positions `xi`, `xj`) are closer than `margin` (m).
#[inline]
fn within<R: Real>(xi: &Vector3<R>, ri: R, xj: &Vector3<R>, rj: R, margin: R) -> bool {
    let d = xi - xj;
    let lim = ri + rj + margin;
    d.dot(&d) < lim * lim
}

/// Wakes every resting particle near an awake one (then their resting partners), so
/// that no awake particle meets a resting one during the step. Returns the number woken.
fn wake_near<R: Real, const C: usize, S: PairSearch<R>>(
    s: &mut Store<'_, R, C>,
    search: &S,
    dt: R,
    reach: R,
) -> u32 {
    let n = s.len;
    if !(0..n).any(|i| s.state[i] == STATE_RESTING) {
        return 0;
    }
    let mut hits = 0u32;
    for i in 0..n {
        let st = s.state[i];
        if st == STATE_EXITED {
            continue;
        }
        let i_rest = st == STATE_RESTING;
        let xi = v3(s.pos, i);
        let vi = v3(s.vel, i);
        let ri = s.radius[i];
        let (pos, vel, radius, state, flags) =
            (&*s.pos, &*s.vel, &*s.radius, &*s.state, &mut *s.rest);
        search.candidates(i, |j| {
            if j >= n || j <= i || state[j] == STATE_EXITED {
                return;
            }
            if (state[j] == STATE_RESTING) == i_rest {
                return;
            }
            // Only what the awake one can travel towards it: a settled neighbour
            // within the static margin stays asleep.
            let m = (R::from_f64(2.0) * forces::norm(&(vi - v3(vel, j))) * dt).min(reach);
            if within(&xi, ri, &v3(pos, j), radius[j], m) {
                let k = if i_rest { i } else { j };
                if flags[k] & FLAG_WAKE == 0 {
                    flags[k] |= FLAG_WAKE;
                    hits += 1;
                }
            }
        });
    }
    if hits == 0 {
        return 0;
    }
    for i in 0..n {
        if s.state[i] == STATE_RESTING && s.rest[i] & FLAG_WAKE != 0 {
            step::wake(s, i);
        }
    }
    hits + step::propagate_wake(s)
}

/// The root (lowest index) of `i`'s cluster, halving the path on the way.
#[inline]
pub(super) fn find(group: &mut [u32], i: usize) -> usize {
    let mut x = i;
    while group[x] as usize != x {
        let up = group[x] as usize;
        group[x] = group[up];
        x = up;
    }
    x
}

/// Joins the clusters of `a` and `b` under the lower root.
#[inline]
pub(super) fn union(group: &mut [u32], a: usize, b: usize) {
    let (ra, rb) = (find(group, a), find(group, b));
    if ra < rb {
        group[rb] = ra as u32;
    } else if rb < ra {
        group[ra] = rb as u32;
    }
}

/// Builds the clusters of the step: the near graph's components (roots in `group`,
/// members linked in index order from the root through `next`), the impacts, and which
/// roots are sub-stepped (`MARK_SUB`).
fn form_clusters<R: Real, const C: usize, T: Terrain<R>, S: PairSearch<R>>(
    params: &DemParams<R>,
    derived: &Derived<R>,
    s: &mut Store<'_, R, C>,
    terrain: &T,
    search: &S,
    dt: R,
    reach: R,
) -> Result<()> {
    let n = s.len;
    for i in 0..n {
        s.group[i] = i as u32;
        s.next[i] = NONE;
        s.tail[i] = i as u32;
        s.mark[i] = 0;
    }
    for i in 0..n {
        if !awake(s.state[i]) {
            continue;
        }
        if has_impact(params, derived, s, terrain, i, dt, reach)? {
            s.mark[i] |= MARK_IMPACT;
        }
        let xi = v3(s.pos, i);
        let vi = v3(s.vel, i);
        let ri = s.radius[i];
        let (pos, vel, radius, mass, state, group, mark) = (
            &*s.pos,
            &*s.vel,
            &*s.radius,
            &*s.mass,
            &*s.state,
            &mut *s.group,
            &mut *s.mark,
        );
        search.candidates(i, |j| {
            if j >= n || j <= i || !awake(state[j]) {
                return;
            }
            let (xj, vj) = (v3(pos, j), v3(vel, j));
            let m = pair_margin(params, ri, radius[j], &vi, &vj, dt, reach);
            if within(&xi, ri, &xj, radius[j], m) {
                union(group, i, j);
                let masses = (mass[i], mass[j]);
                if pair_impact(
                    params,
                    derived,
                    (&xi, ri, &vi),
                    (&xj, radius[j], &vj),
                    masses,
                ) {
                    mark[i] |= MARK_PAIR_IMPACT;
                    mark[j] |= MARK_PAIR_IMPACT;
                }
            }
        });
    }
    for i in 0..n {
        if !awake(s.state[i]) {
            continue;
        }
        let r = find(s.group, i);
        s.group[i] = r as u32;
        if r != i {
            s.mark[r] |= MARK_SUB;
            let last = s.tail[r] as usize;
            s.next[last] = i as u32;
            s.tail[r] = i as u32;
        }
        if s.mark[i] & MARK_IMPACT != 0 {
            s.mark[r] |= MARK_SUB;
        }
        if s.mark[i] & (MARK_IMPACT | MARK_PAIR_IMPACT) != 0 {
            s.mark[r] |= MARK_RESOLVE;
        }
    }
    heaviest_partners(params, s, search, dt, reach);
    Ok(())
}

/// The heaviest near partner of every particle of a cluster (itself when none is
/// heavier; compared by mass only, so the choice does not depend on the order the pairs
/// are found in), in `s.tail` once the member lists are built: the mass that may rest on
/// it, whose spring its bed and wall contacts take ([`fixed_model`], [`load_mass`]).
fn heaviest_partners<R: Real, const C: usize, S: PairSearch<R>>(
    params: &DemParams<R>,
    s: &mut Store<'_, R, C>,
    search: &S,
    dt: R,
    reach: R,
) {
    let n = s.len;
    for i in 0..n {
        s.tail[i] = i as u32;
    }
    for i in 0..n {
        if !awake(s.state[i]) || s.mark[s.group[i] as usize] & MARK_SUB == 0 {
            continue;
        }
        let xi = v3(s.pos, i);
        let vi = v3(s.vel, i);
        let ri = s.radius[i];
        let gi = s.group[i];
        let (pos, vel, radius, mass, state, group, heavy) = (
            &*s.pos,
            &*s.vel,
            &*s.radius,
            &*s.mass,
            &*s.state,
            &*s.group,
            &mut *s.tail,
        );
        search.candidates(i, |j| {
            if j >= n || j <= i || !awake(state[j]) || group[j] != gi {
                return;
            }
            let (xj, vj) = (v3(pos, j), v3(vel, j));
            let m = pair_margin(params, ri, radius[j], &vi, &vj, dt, reach);
            if within(&xi, ri, &xj, radius[j], m) {
                if mass[j] > mass[heavy[i] as usize] {
                    heavy[i] = j as u32;
                }
                if mass[i] > mass[heavy[j] as usize] {
                    heavy[j] = i as u32;
                }
            }
        });
    }
}

/// The heaviest mass (kg) near clustered particle `i` at the start of the macro step,
/// its own included ([`heaviest_partners`]).
#[inline]
pub(super) fn load_mass<R: Real, const C: usize>(s: &Store<'_, R, C>, i: usize) -> R {
    s.mass[s.tail[i] as usize]
}

/// Whether two near particles (centre, radius, velocity; masses in kg) meet as an
/// impact: approaching faster than `impact_speed` along the line of centres, or
/// overlapped with a normal speed and an overlap beyond twice the static one of the
/// heavier resting on the pair's spring (`2 m_max g / K_N`) that together hold the energy
/// of a normal speed above `impact_speed` (as [`has_impact`] against the bed).
fn pair_impact<R: Real>(
    params: &DemParams<R>,
    derived: &Derived<R>,
    (xi, ri, vi): (&Vector3<R>, R, &Vector3<R>),
    (xj, rj, vj): (&Vector3<R>, R, &Vector3<R>),
    (mi, mj): (R, R),
) -> bool {
    let d = xi - xj;
    let dist = forces::norm(&d);
    if dist <= R::ZERO {
        return true;
    }
    let n = d / dist;
    let vn = n.dot(&(vi - vj));
    let lim = params.impact_speed;
    let overlap = ri + rj - dist;
    if overlap > R::ZERO {
        let k_n = pair_model(params, derived, mi, mj).k_n;
        let m_star = mi * mj / (mi + mj);
        let ovl_static = R::from_f64(2.0) * mi.max(mj) * params.gravity / k_n;
        let ex = (overlap - ovl_static).max(R::ZERO);
        vn * vn + k_n / m_star * ex * ex > lim * lim
    } else {
        -vn > lim
    }
}

/// Whether awake particle `i` has an impact: a bed or wall feature within its margin
/// approached faster than `impact_speed`, or overlapped with a normal speed and an
/// overlap beyond twice the static one under its weight (`2 m g / K_N`) that together
/// hold the energy of a normal speed above `impact_speed`,
/// `v_n² + (K_N/m)(δ − 2 m g/K_N)² > v_i²` (a contact in mid-impact, whose normal speed
/// passes through 0, stays an impact).
fn has_impact<R: Real, const C: usize, T: Terrain<R>>(
    params: &DemParams<R>,
    derived: &Derived<R>,
    s: &Store<'_, R, C>,
    terrain: &T,
    i: usize,
    dt: R,
    reach: R,
) -> Result<bool> {
    let x = v3(s.pos, i);
    let v = v3(s.vel, i);
    let r = s.radius[i];
    let margin = own_margin(params, r, &v, dt).min(reach.max(r)).min(r);
    let mut cands: heapless::Vec<Cand<R>, C> = heapless::Vec::new();
    if step::fixed_contacts(terrain, s.elem[i], &x, r, margin, &mut cands) {
        return Err(Error::TooManyContacts {
            particle: i,
            capacity: C,
        });
    }
    let vi = params.impact_speed;
    let m = s.mass[i];
    let k_n = step::normal_model(params, derived, m).k_n;
    let ovl_static = R::from_f64(2.0) * m * params.gravity / k_n;
    let f = R::from_f64;
    let reach_static = f(2.0 * NEAR_FRACTION) * r + params.gravity * dt * dt;
    // A gap to an edge or a vertex is not approached along the direction to it (a
    // sphere rolling on a plane passes the edges of the neighbouring triangles): only
    // gaps to planes count, and an edge that is hit is an overlap at the next step.
    Ok(cands.iter().any(|c| {
        let vn = c.normal.dot(&v);
        if c.overlap > R::ZERO {
            let ex = (c.overlap - ovl_static).max(R::ZERO);
            vn * vn + k_n / m * ex * ex > vi * vi
        } else {
            // A plane approached fast enough to be reached within the step.
            c.flat && -vn > vi && -c.overlap < f(2.0) * -vn * dt + reach_static
        }
    }))
}

/// Whether a bed or wall feature lies within the margin of particle `i` over `dt` (s).
fn near_fixed<R: Real, const C: usize, T: Terrain<R>>(
    params: &DemParams<R>,
    s: &Store<'_, R, C>,
    terrain: &T,
    i: usize,
    dt: R,
) -> Result<bool> {
    let x = v3(s.pos, i);
    let r = s.radius[i];
    let margin = own_margin(params, r, &v3(s.vel, i), dt).min(r);
    let mut cands: heapless::Vec<Cand<R>, C> = heapless::Vec::new();
    if step::fixed_contacts(terrain, s.elem[i], &x, r, margin, &mut cands) {
        return Err(Error::TooManyContacts {
            particle: i,
            capacity: C,
        });
    }
    Ok(!cands.is_empty())
}

/// A particle's margin against the fixed surfaces over a step `dt`, m:
/// `0.1 r + 2 |v| Δt + g Δt²`.
#[inline]
pub(super) fn own_margin<R: Real>(params: &DemParams<R>, r: R, v: &Vector3<R>, dt: R) -> R {
    let f = R::from_f64;
    f(2.0 * NEAR_FRACTION) * r + f(2.0) * forces::norm(v) * dt + params.gravity * dt * dt
}

/// Number of equal steps of at most `dt_max` (s) that make up `dt` (s), ≥ 1.
pub(super) fn steps_of<R: Real>(dt: R, dt_max: R) -> u64 {
    let q = (dt / dt_max).to_f64();
    let mut k = if q < 4.0e9 { q as u64 } else { 4_000_000_000 };
    if (k as f64) < q {
        k += 1;
    }
    k.max(1)
}

/// Advances awake particle `i` by `dt` (s) with its force `s.force` (N, body and
/// contacts) and the exact drag of the step; accumulates the drag impulse and locates
/// it. Returns whether it left the mesh. `t_end` is the time at the end of the step, s.
pub(super) fn integrate<R: Real, const C: usize, T: Terrain<R>>(
    s: &mut Store<'_, R, C>,
    terrain: &T,
    i: usize,
    dt: R,
    t_end: R,
) -> Result<bool> {
    let m = s.mass[i];
    let d = s.dcoef[i];
    let v = v3(s.vel, i);
    let u = v3(s.uflow, i);
    let f = v3(s.force, i);
    let b = dt * exp_factor(d * dt / m) / m;
    let dv = (f + (u - v) * d) * b;
    let v_new = v + dv;
    // The drag impulse applied: the momentum change less the other forces' impulse
    // (exactly 0 without drag).
    if d != R::ZERO {
        add3(s.jdrag, i, &(dv * m - f * dt));
    }
    let x_new = v3(s.pos, i) + v_new * dt;
    if !(x_new.x.is_finite()
        && x_new.y.is_finite()
        && x_new.z.is_finite()
        && v_new.x.is_finite()
        && v_new.y.is_finite()
        && v_new.z.is_finite())
    {
        return Err(Error::Unstable {
            what: "particle position or velocity",
            index: i,
            t: t_end.to_f64(),
        });
    }
    set3(s.vel, i, &v_new);
    set3(s.pos, i, &x_new);
    match terrain.locate(x_new.x, x_new.y, s.elem[i]) {
        Locate::Inside(e) => {
            s.elem[i] = e;
            Ok(false)
        }
        Locate::Outside { last } => {
            s.elem[i] = last;
            s.state[i] = STATE_EXITED;
            s.exit_t[i] = t_end;
            s.contacts[i].clear();
            Ok(true)
        }
    }
}

/// Records one step `dt` in the report.
#[inline]
pub(super) fn note_step<R: Real>(rep: &mut DemStepReport<R>, dt: R, steps: u64, particles: u32) {
    rep.dt_min = rep.dt_min.min(dt);
    rep.dt_max = rep.dt_max.max(dt);
    rep.substeps = rep.substeps.max(steps.min(u32::MAX as u64) as u32);
    rep.particle_steps = rep.particle_steps.saturating_add(particles);
}

/// A free particle over the fluid step: steps of at most half its radius of travel, each
/// with its enduring bed and wall contacts solved implicitly ([`enduring`]).
#[allow(clippy::too_many_arguments)]
fn step_free<R: Real, const C: usize, T: Terrain<R>, F: FlowField<R>>(
    params: &DemParams<R>,
    derived: &Derived<R>,
    s: &mut Store<'_, R, C>,
    terrain: &T,
    flow: &F,
    i: usize,
    t: R,
    dt_fluid: R,
    rep: &mut DemStepReport<R>,
) -> Result<()> {
    let r = s.radius[i];
    let speed = forces::norm(&v3(s.vel, i)).max((params.gravity * r).sqrt());
    // In free flight (no fixed surface within the margin of the whole step) one exact
    // step; near the bed or a wall, steps of at most half a radius of travel.
    let nsteps = if speed > R::ZERO && near_fixed(params, s, terrain, i, dt_fluid)? {
        steps_of(dt_fluid, R::from_f64(TRAVEL_FRACTION) * r / speed)
    } else {
        1
    };
    if nsteps > params.max_substeps as u64 {
        return Err(Error::Unstable {
            what: "DEM sub-steps exceed max_substeps",
            index: i,
            t: t.to_f64(),
        });
    }
    let dt = dt_fluid / R::from_f64(nsteps as f64);
    let mut most = 0;
    for k in 0..nsteps {
        step::body_force(params, s, flow, i);
        let t_k = t + R::from_f64(k as f64) * dt;
        let (count, touched, ovl) = enduring(params, derived, s, terrain, i, (t_k, dt))?;
        most = most.max(count);
        rep.max_overlap_ratio = rep.max_overlap_ratio.max(ovl);
        if touched {
            s.rest[i] |= FLAG_TOUCHED;
        }
        let t_end = t + R::from_f64((k + 1) as f64) * dt;
        let exited = integrate(s, terrain, i, dt, t_end)?;
        note_step(rep, dt, k + 1, 1);
        if exited {
            rep.exited += 1;
            break;
        }
        // Calm long enough: at rest now, the rest of the step skipped.
        if params.rest_speed > R::ZERO
            && step::calm_one(params, s, i, dt)
            && step::rest_alone(params, s, flow, i)
        {
            break;
        }
    }
    rep.contacts += most;
    Ok(())
}

/// One enduring contact of a free particle during its implicit solve.
#[derive(Copy, Clone)]
struct Enduring<R: Real> {
    key: u64,
    normal: Vector3<R>,
    overlap: R,
    model: NormalModel<R>,
    k_t: R,
    c_t: R,
    mu: R,
    /// ξ at the step's start, on the contact plane, m.
    xi0: Vector3<R>,
    /// The force of the current iterate, N.
    force: Vector3<R>,
    f_n: R,
    slip: bool,
}

/// The enduring bed and wall contacts of free particle `i` over a step `dt` (s), solved
/// implicitly (module doc): adds their force to `s.force[i]` and keeps the histories of
/// the contacts that carry load. Returns (contacts found, whether some carries load).
fn enduring<R: Real, const C: usize, T: Terrain<R>>(
    params: &DemParams<R>,
    derived: &Derived<R>,
    s: &mut Store<'_, R, C>,
    terrain: &T,
    i: usize,
    (t, dt): (R, R),
) -> Result<(u32, bool, R)> {
    let x = v3(s.pos, i);
    let v0 = v3(s.vel, i);
    let r = s.radius[i];
    let m = s.mass[i];
    let margin = own_margin(params, r, &v0, dt).min(r);
    let mut cands: heapless::Vec<Cand<R>, C> = heapless::Vec::new();
    if step::fixed_contacts(terrain, s.elem[i], &x, r, margin, &mut cands) {
        return Err(Error::TooManyContacts {
            particle: i,
            capacity: C,
        });
    }
    // Gaps count towards planes only (see `has_impact`).
    cands.retain(|c| c.overlap > R::ZERO || c.flat);
    if cands.is_empty() {
        s.contacts[i].clear();
        terrain.close_structure_contacts(i, |_| false);
        return Ok((0, false, R::ZERO));
    }
    let mut hist: heapless::Vec<Contact<R>, C> = heapless::Vec::new();
    step::match_history(&s.contacts[i], &cands, &mut hist);
    let model = step::normal_model(params, derived, m);
    let mut list: heapless::Vec<Enduring<R>, C> = heapless::Vec::new();
    for (c, h) in cands.iter().zip(hist.iter()) {
        let n = c.normal;
        let xi = Vector3::new(h.xi[0], h.xi[1], h.xi[2]);
        let mu = if c.key >> 32 == KIND_BED {
            params.mu_bed
        } else {
            params.mu_wall
        };
        // Same capacity as `cands`: cannot fail.
        let _ = list.push(Enduring {
            key: c.key,
            normal: n,
            overlap: c.overlap,
            model,
            k_t: params.kt_ratio * model.k_n,
            c_t: params.ct_ratio * model.c_n,
            mu,
            xi0: xi - n * xi.dot(&n),
            force: Vector3::zeros(),
            f_n: R::ZERO,
            slip: false,
        });
    }
    // The velocity without contacts, and its sensitivity to a contact force.
    let d = s.dcoef[i];
    let b = dt * exp_factor(d * dt / m) / m;
    let fb = v3(s.force, i);
    let mut v = v0 + (fb + (v3(s.uflow, i) - v0) * d) * b;
    for _ in 0..SWEEPS {
        for e in list.iter_mut() {
            let v_o = v - e.force * b;
            let n = e.normal;
            let vn = n.dot(&v_o);
            let kn = e.model.k_n * dt + e.model.c_n;
            let f_n = ((e.model.k_n * e.overlap - kn * vn) / (R::ONE + kn * b)).max(R::ZERO);
            let delta1 = e.overlap - dt * (vn + b * f_n);
            let f_nc = e.model.k_n * delta1.max(R::ZERO);
            let vt = v_o - n * vn;
            let kt = e.k_t * dt + e.c_t;
            let mut f_t = (e.xi0 * (-e.k_t) - vt * kt) / (R::ONE + kt * b);
            let cap = e.mu * f_nc;
            let mag2 = f_t.dot(&f_t);
            e.slip = mag2 > cap * cap;
            if e.slip {
                f_t *= cap / mag2.sqrt();
            }
            e.f_n = f_n;
            e.force = n * f_n + f_t;
            v = v_o + e.force * b;
        }
    }
    // Structures log what they carry, as in the resolved path.
    for e in list.iter() {
        if e.key >> 32 == KIND_STRUCTURE && e.f_n > R::ZERO {
            let c = Cand {
                key: e.key,
                normal: e.normal,
                overlap: e.overlap,
                other: None,
                flat: true,
            };
            step::book_structure(terrain, s, i, &c, &e.force, (t, dt));
        }
    }
    terrain.close_structure_contacts(i, |face| {
        let key = (KIND_STRUCTURE << 32) | face as u64;
        list.iter().any(|e| e.key == key && e.f_n > R::ZERO)
    });
    let count = list.len() as u32;
    let list_i = &mut s.contacts[i];
    list_i.clear();
    let mut touched = false;
    let mut ovl = R::ZERO;
    let mut total = Vector3::zeros();
    for e in list.iter() {
        total += e.force;
        if e.f_n <= R::ZERO {
            continue;
        }
        touched = true;
        ovl = ovl.max((e.overlap - dt * e.normal.dot(&v)) / (r + r));
        let n = e.normal;
        let vt = v - n * n.dot(&v);
        let f_t = e.force - n * e.f_n;
        let xi = if e.slip {
            (f_t + vt * e.c_t) * (-R::ONE / e.k_t)
        } else {
            e.xi0 + vt * dt
        };
        // Same capacity: cannot fail.
        let _ = list_i.push(Contact {
            key: e.key,
            xi: [xi.x, xi.y, xi.z],
        });
    }
    add3(s.force, i, &total);
    Ok((count, touched, ovl))
}

/// The normal spring-dashpot of a pair with masses `mi`, `mj` (kg): with a
/// contact-duration stiffness, the stiffness floor of the module doc; else as the
/// uniform scheme.
pub(super) fn pair_model<R: Real>(
    params: &DemParams<R>,
    derived: &Derived<R>,
    mi: R,
    mj: R,
) -> NormalModel<R> {
    let m_star = mi * mj / (mi + mj);
    match params.stiffness {
        Stiffness::ContactDuration { t_c } if params.stiffness_floor => {
            let k_n = R::from_f64(0.5) * mi.max(mj) * derived.pi2_ln2 / (t_c * t_c);
            NormalModel {
                k_n,
                c_n: derived.c_factor * (m_star * k_n).sqrt(),
            }
        }
        _ => step::normal_model(params, derived, m_star),
    }
}

/// The normal spring-dashpot of a bed or wall contact of a particle of mass `mi` (kg)
/// that a particle of mass `m_load` (kg) may rest on (its heaviest near partner,
/// [`load_mass`]): with the stiffness floor, the spring of that heavier one; else as the
/// uniform scheme.
pub(super) fn fixed_model<R: Real>(
    params: &DemParams<R>,
    derived: &Derived<R>,
    mi: R,
    m_load: R,
) -> NormalModel<R> {
    match params.stiffness {
        Stiffness::ContactDuration { t_c } if params.stiffness_floor && m_load > mi => {
            let k_n = m_load * derived.pi2_ln2 / (t_c * t_c);
            NormalModel {
                k_n,
                c_n: derived.c_factor * (mi * k_n).sqrt(),
            }
        }
        _ => step::normal_model(params, derived, mi),
    }
}

/// The sub-step of a cluster with lightest member `m_min` (kg), `count` members and
/// `ratio` the smallest `m_i / m_load,i` of its members (own mass over the heaviest near
/// it, [`load_mass`]), s: `t_c/n` of its shortest contact. With the stiffness floor that
/// is the bed contact of the member with the smallest ratio under its heaviest
/// partner's spring, `t_c √ratio` (a floored pair lasts `t_c √(2 m*/m_max)`, no shorter);
/// a cluster whose light members have no heavy neighbour keeps the steps its contacts
/// need, not those of its lightest and heaviest members wherever they are.
fn cluster_dt<R: Real>(
    params: &DemParams<R>,
    derived: &Derived<R>,
    m_min: R,
    ratio: R,
    count: u32,
) -> R {
    let t_c = match params.stiffness {
        Stiffness::Constant { k_n } => {
            forces::contact_duration(k_n, m_min * R::from_f64(0.5), derived.ln_e)
        }
        Stiffness::ContactDuration { t_c } if count > 1 && params.stiffness_floor => {
            t_c * ratio.sqrt()
        }
        Stiffness::ContactDuration { t_c } => t_c,
    };
    params.substep_fraction() * t_c
}

/// A sub-stepped cluster (or impact) rooted at `root` over the fluid step.
#[allow(clippy::too_many_arguments)]
fn step_cluster<R: Real, const C: usize, T: Terrain<R>, F: FlowField<R>, S: PairSearch<R>>(
    params: &DemParams<R>,
    derived: &Derived<R>,
    s: &mut Store<'_, R, C>,
    terrain: &T,
    flow: &F,
    search: &mut S,
    root: usize,
    t: R,
    dt_fluid: R,
    rep: &mut DemStepReport<R>,
) -> Result<()> {
    let (mut m_min, mut ratio, mut count) = (R::MAX, R::ONE, 0u32);
    let mut i = root as u32;
    while i != NONE {
        let m = s.mass[i as usize];
        m_min = m_min.min(m);
        ratio = ratio.min(m / load_mass(s, i as usize));
        count += 1;
        i = s.next[i as usize];
    }
    let nsteps = steps_of(dt_fluid, cluster_dt(params, derived, m_min, ratio, count));
    if nsteps > params.max_substeps as u64 {
        return Err(Error::Unstable {
            what: "DEM sub-steps exceed max_substeps",
            index: root,
            t: t.to_f64(),
        });
    }
    let dt = dt_fluid / R::from_f64(nsteps as f64);
    let g = root as u32;
    let mut most = 0;
    for k in 0..nsteps {
        refresh_search(s, search, g, R::ZERO)?;
        let mut i = g;
        while i != NONE {
            step::body_force(params, s, flow, i as usize);
            i = s.next[i as usize];
        }
        let (mut i, mut count) = (g, 0);
        let t_k = t + R::from_f64(k as f64) * dt;
        while i != NONE {
            count += cluster_contacts(
                params,
                derived,
                s,
                terrain,
                search,
                i as usize,
                (t_k, dt),
                rep,
            )?;
            i = s.next[i as usize];
        }
        most = most.max(count);
        let t_end = t + R::from_f64((k + 1) as f64) * dt;
        let (mut i, mut live) = (g, 0u32);
        while i != NONE {
            let p = i as usize;
            i = s.next[p];
            if !awake(s.state[p]) {
                continue;
            }
            live += 1;
            if integrate(s, terrain, p, dt, t_end)? {
                rep.exited += 1;
                continue;
            }
            if params.rest_speed > R::ZERO {
                step::calm_one(params, s, p, dt);
            }
        }
        note_step(rep, dt, k + 1, live);
        if live == 0 {
            break;
        }
    }
    rep.contacts += most;
    Ok(())
}

/// Rebuilds the pair search (with the near `reach`, m) when it no longer covers some
/// member of the cluster rooted at `g` (a member moved further than the list's skin
/// allows).
pub(super) fn refresh_search<R: Real, const C: usize, S: PairSearch<R>>(
    s: &Store<'_, R, C>,
    search: &mut S,
    g: u32,
    reach: R,
) -> Result<()> {
    let n = s.len;
    let view = ParticleView {
        position: &s.pos[..3 * n],
        radius: &s.radius[..n],
        active: &s.state[..n],
        len: n,
    };
    let mut i = g;
    while i != NONE {
        if awake(s.state[i as usize]) && !search.covers(&view, i as usize) {
            return search.build_within(&view, reach);
        }
        i = s.next[i as usize];
    }
    Ok(())
}

/// The resolved contact forces (eqs 16-21) of cluster member `i` in a sub-step `dt`:
/// bed, walls, and the members `j > i` of its own cluster.
#[allow(clippy::too_many_arguments)]
fn cluster_contacts<R: Real, const C: usize, T: Terrain<R>, S: PairSearch<R>>(
    params: &DemParams<R>,
    derived: &Derived<R>,
    s: &mut Store<'_, R, C>,
    terrain: &T,
    search: &S,
    i: usize,
    (t, dt): (R, R),
    rep: &mut DemStepReport<R>,
) -> Result<u32> {
    if !awake(s.state[i]) {
        return Ok(0);
    }
    let mut cands: heapless::Vec<Cand<R>, C> = heapless::Vec::new();
    {
        let group = &*s.group;
        let gi = group[i];
        step::find_contacts(s, terrain, search, i, |j| group[j] == gi, &mut cands)?;
    }
    if cands.is_empty() && s.contacts[i].is_empty() {
        return Ok(0);
    }
    let mut hist: heapless::Vec<Contact<R>, C> = heapless::Vec::new();
    step::match_history(&s.contacts[i], &cands, &mut hist);
    for (h, c) in hist.iter_mut().zip(cands.iter()) {
        let partner = step::contact_partner(params, s, i, c);
        let model = match c.other {
            Some(j) => pair_model(params, derived, s.mass[i], s.mass[j]),
            None => fixed_model(params, derived, s.mass[i], load_mass(s, i)),
        };
        let f = step::resolved_force(params, &model, c, &partner, &mut h.xi, dt);
        add3(s.force, i, &f);
        if c.key >> 32 == KIND_STRUCTURE {
            step::book_structure(terrain, s, i, c, &f, (t, dt));
        }
        if let Some(j) = c.other {
            add3(s.force, j, &(-f));
            s.rest[j] |= FLAG_TOUCHED;
        }
        rep.max_overlap_ratio = rep.max_overlap_ratio.max(c.overlap / partner.d_min);
    }
    if !cands.is_empty() {
        s.rest[i] |= FLAG_TOUCHED;
    }
    terrain.close_structure_contacts(i, |face| {
        let key = (KIND_STRUCTURE << 32) | face as u64;
        cands.iter().any(|c| c.key == key)
    });
    let list = &mut s.contacts[i];
    list.clear();
    // Same capacity: cannot fail.
    let _ = list.extend_from_slice(&hist);
    Ok(cands.len() as u32)
}

#[cfg(test)]
mod tests {
    use super::exp_factor;

    #[test]
    fn exp_factor_matches_both_branches() {
        for a in [0.0f64, 1e-9, 1e-4, 0.00999, 0.01, 0.5, 3.0, 50.0] {
            let exact = if a == 0.0 { 1.0 } else { -(-a).exp_m1() / a };
            assert!(
                (exp_factor(a) - exact).abs() <= 1e-15 * exact.max(1e-300) * 4.0,
                "{a}"
            );
        }
    }
}
