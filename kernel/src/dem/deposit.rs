//! Enduring particle–particle contacts: a contact cluster without an impact (a deposit,
//! a group of boulders rolling or sliding together) stepped with its contacts solved
//! implicitly (docs/numerics.md §5.5), so that its cost does not depend on the stiffness.
//!
//! A cluster of the multirate stepping ([`super::multirate`]) whose members have no
//! impact on the bed or a wall and no pair meeting faster than
//! [`super::DemParams::impact_speed`] takes the steps of a free particle (each member
//! travels at most half its radius per step, `|v|` or `√(g r)`, whichever is larger), not
//! the cluster's contact duration. In each step all its contacts — bed, walls and the
//! pairs of members `j > i`, gathered with the sphere grown by the step's margin so that a
//! gap that closes within the step counts — are one implicit spring-dashpot system:
//! with `v_i¹ = v_i,free + B_i Σ F_c` (`B_i = Δt φ(a_i)/m_i` of the exact drag), each
//! contact's normal force is `F_n = max(0, K_N δ¹ − C_N v_n¹)`, `δ¹ = δ⁰ − Δt v_n¹` with
//! `v_n` the normal relative velocity, and its tangential force the backward-Euler spring
//! `−K_T (ξ⁰ + Δt v_t¹) − C_T v_t¹` capped by `μ K_N max(δ¹, 0)`.
//!
//! The solve. A loaded contact that sticks obeys the linear law
//! `D_a F_a + v_a(F) = E_a`, with `D_a = (1/k_t) I + (1/k_n − 1/k_t) n nᵀ`,
//! `k_n = K_N Δt + C_N`, `k_t = K_T Δt + C_T`, `E_a = (K_N δ⁰/k_n) n − (K_T/k_t) ξ⁰` and
//! `v_a` the pair's relative velocity at the step's end; a sliding one the normal row of
//! it. The particles do not rotate and their mobility `B_i` is a scalar, so contact `b`
//! changes `v_a` by `c_ab F_b`, `c_ab` the signed sum of the mobilities the two contacts
//! share ([`coupling`]): the matrix `D + c ⊗ I` is symmetric positive definite. The
//! blocks follow the contact graph: each contact belongs to its lighter body (its
//! particle for a bed or wall contact), so a body's contacts with the bed and with
//! heavier neighbours are solved together; the bodies are taken lightest first (mass,
//! then index) and packed whole into blocks of at most [`ROWS`] rows (three world axes
//! per sticking contact, the normal per sliding one; a body with more is split). Each
//! pass solves every block directly with the other contacts held (dense Cholesky of a
//! packed triangle on the stack; a contact whose normal force comes out negative is
//! released), then takes one projected Gauss–Seidel sweep over all the contacts in the
//! same order (each solved exactly with the others held, Moreau–Jean): the sweep
//! activates a closing gap, releases a contact pulled apart and caps the friction
//! (marking the contact sliding for the next pass). Within a block the solution does
//! not depend on the mass ratios (a 6 m boulder on a 1 m one converges in the first
//! pass, where Gauss–Seidel alone contracts the error by only `m_L/(m_L + m_s)` =
//! 216/217 per sweep); between blocks the coupling left goes through the heavier body
//! of each contact, whose mobility is the smaller, so the block Gauss–Seidel does not
//! slow down as the mass ratios grow. A solve takes at most [`PASSES`] passes, one of
//! a mixed cluster (masses differing by more than [`MIXED`]) needing more than one
//! block at most [`PASSES_BLOCKS`]; such a solve that has not settled then is kept when
//! its last pass moved no contact's end-of-step position by more than [`DRIFT`] of the
//! smaller diameter in contact (`Δt (B_i + B_j) |ΔF|`: a force change `ΔF` changes the
//! relative velocity at the step's end by `(B_i + B_j) ΔF` at most), and resolved by
//! sub-steps instead otherwise (counted as an overflow). The block Gauss–Seidel
//! converges geometrically, so its last change bounds what is left to a factor
//! `ρ/(1 − ρ)` (2.3 at the 0.7 per pass of a wedged light boulder): a solve stopped there
//! is within a few 10⁻⁴ of a diameter of the settled one, far below the static overlaps
//! (4 × 10⁻³ of the smaller diameter for a pair), while the resolved sub-steps it replaces
//! cost hundreds of sub-steps per fluid step. Bodies of equal mass keep
//! the link order: members in index order, each member's bed and wall contacts in
//! gathering order, then its pairs by increasing `j`. Each contact starts from its
//! elastic force at the step's start (`K_N δ⁰`, `−K_T ξ⁰` capped). The
//! force a pair contact adds to `i` it takes from `j`, so the cluster's momentum
//! changes only by the external forces. Springs are those of the resolved path (the
//! stiffness floor of [`super::multirate`]), and the contact histories are kept in the
//! same lists, so a cluster passes between the two treatments without losing its
//! springs.
//!
//! The contacts of one step are held in a fixed buffer of [`LINKS`] entries and a block
//! in one of [`ROWS`] rows (no allocation); a cluster with more contacts (or a mixed
//! multi-block solve that did not settle) is sub-stepped with the resolved
//! spring-dashpot for the rest of the macro step instead, counted as an overflow.

use super::forces::{self, NormalModel};
use super::multirate::{self, NONE};
use super::step::{self, awake, Cand, FLAG_TOUCHED};
use super::{add3, v3};
use super::{
    Contact, DemParams, DemStepReport, Derived, FlowField, PairSearch, Store, Terrain, KIND_BED,
    KIND_PARTICLE, KIND_STRUCTURE,
};
use crate::error::{Error, Result};
use crate::real::Real;
use nalgebra::Vector3;

/// Capacity of the contact buffer of one implicit cluster step.
pub const LINKS: usize = 64;
/// Rows of one direct block of the contact solve: three per sticking contact, one per
/// sliding one (16 sticking contacts).
pub const ROWS: usize = 48;
/// Entries of a block's packed lower triangle.
const PACKED: usize = ROWS * (ROWS + 1) / 2;
/// Passes of the contact solve per step: a direct solve of the blocks, then one projected
/// Gauss–Seidel sweep.
pub const PASSES: usize = 6;
/// Passes of the contact solve per step of a mixed cluster (masses differing by more
/// than [`MIXED`]) whose loaded contacts need more than one direct block: the blocks
/// then converge by block Gauss–Seidel, at a rate that does not depend on the mass ratios
/// (module doc) but on the geometry (a light boulder wedged between two heavy ones:
/// about 0.7 per pass). Such a solve that has not settled is resolved instead.
pub const PASSES_BLOCKS: usize = 24;
/// Mass ratio `m_max/m_min` above which a cluster is mixed ([`PASSES_BLOCKS`]); a
/// cluster of closer masses takes at most [`PASSES`] passes whatever its blocks.
pub const MIXED: f64 = 8.0;
/// Relative force change (of the largest contact force) below which a pass ends the
/// solve.
pub const SETTLED: f64 = 1e-6;
/// A mixed multi-block solve that has not settled within [`PASSES_BLOCKS`] passes is
/// kept when its last pass moved no contact by more than this fraction of the smaller
/// diameter in contact: `Δt (B_i + B_j) |ΔF|` over the step, the position change that
/// pass made at the step's end (module doc).
pub const DRIFT: f64 = 1e-4;

/// One enduring contact of the cluster step.
#[derive(Copy, Clone)]
struct Link<R: Real> {
    key: u64,
    i: u32,
    /// The partner particle, or [`NONE`] for the bed or a wall.
    j: u32,
    normal: Vector3<R>,
    overlap: R,
    model: NormalModel<R>,
    mu: R,
    /// `B_i` and `B_j` (0 against the bed or a wall), s/kg.
    bi: R,
    bj: R,
    /// `B_i + B_j`, s/kg.
    w: R,
    /// The smaller diameter in contact, m.
    d_min: R,
    /// ξ at the step's start, on the contact plane, m.
    xi0: Vector3<R>,
    force: Vector3<R>,
    f_n: R,
    slip: bool,
}

/// `B_i = Δt φ(D_i Δt/m_i)/m_i` of particle `i` over `dt` (s): its velocity change per
/// unit force over the step with the exact drag.
#[inline]
fn mobility<R: Real, const C: usize>(s: &Store<'_, R, C>, i: usize, dt: R) -> R {
    let m = s.mass[i];
    dt * multirate::exp_factor(s.dcoef[i] * dt / m) / m
}

/// The end-of-step velocity of particle `i` with its current force (body and contacts).
#[inline]
fn velocity<R: Real, const C: usize>(s: &Store<'_, R, C>, i: usize, b: R) -> Vector3<R> {
    let v0 = v3(s.vel, i);
    v0 + (v3(s.force, i) + (v3(s.uflow, i) - v0) * s.dcoef[i]) * b
}

/// Steps the impact-free cluster rooted at `root` over `dt_fluid` (s) from `t` (s) with
/// its contacts solved implicitly (module doc). Returns the time (s) from which the rest
/// of the step, and its length (s), must be resolved when the contacts did not fit
/// [`LINKS`], else `None`.
#[allow(clippy::too_many_arguments)]
pub(super) fn step_cluster<
    R: Real,
    const C: usize,
    T: Terrain<R>,
    F: FlowField<R>,
    S: PairSearch<R>,
>(
    params: &DemParams<R>,
    derived: &Derived<R>,
    s: &mut Store<'_, R, C>,
    terrain: &T,
    flow: &F,
    search: &mut S,
    (root, reach): (usize, R),
    t: R,
    dt_fluid: R,
    rep: &mut DemStepReport<R>,
) -> Result<Option<(R, R)>> {
    let (mut m_max, mut m_min, mut nsteps) = (R::ZERO, R::MAX, 1u64);
    let mut i = root as u32;
    while i != NONE {
        let p = i as usize;
        m_max = m_max.max(s.mass[p]);
        m_min = m_min.min(s.mass[p]);
        let r = s.radius[p];
        let speed = forces::norm(&v3(s.vel, p)).max((params.gravity * r).sqrt());
        let lim = R::from_f64(multirate::TRAVEL_FRACTION) * r / speed;
        nsteps = nsteps.max(multirate::steps_of(dt_fluid, lim));
        i = s.next[p];
    }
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
        multirate::refresh_search(s, search, g, reach)?;
        let mut i = g;
        while i != NONE {
            step::body_force(params, s, flow, i as usize);
            i = s.next[i as usize];
        }
        let t_k = t + R::from_f64(k as f64) * dt;
        let mut links: heapless::Vec<Link<R>, LINKS> = heapless::Vec::new();
        if !gather(params, derived, s, terrain, search, g, dt, &mut links)?
            || !solve(
                params,
                s,
                &mut links,
                dt,
                m_max > R::from_f64(MIXED) * m_min,
            )
        {
            return Ok(Some((t_k, dt * R::from_f64((nsteps - k) as f64))));
        }
        most = most.max(links.len() as u32);
        keep(params, s, terrain, g, &links, (t_k, dt), rep);
        let t_end = t + R::from_f64((k + 1) as f64) * dt;
        let (mut i, mut live) = (g, 0u32);
        while i != NONE {
            let p = i as usize;
            i = s.next[p];
            if !awake(s.state[p]) {
                continue;
            }
            live += 1;
            if multirate::integrate(s, terrain, p, dt, t_end)? {
                rep.exited += 1;
                continue;
            }
            if params.rest_speed > R::ZERO {
                step::calm_one(params, s, p, dt);
            }
        }
        multirate::note_step(rep, dt, k + 1, live);
        if live == 0 {
            break;
        }
    }
    rep.contacts += most;
    Ok(None)
}

/// The contacts of the cluster rooted at `g` over a step `dt` (s) into `links`, with
/// their histories; `false` when they do not fit.
#[allow(clippy::too_many_arguments)]
fn gather<R: Real, const C: usize, T: Terrain<R>, S: PairSearch<R>>(
    params: &DemParams<R>,
    derived: &Derived<R>,
    s: &Store<'_, R, C>,
    terrain: &T,
    search: &S,
    g: u32,
    dt: R,
    links: &mut heapless::Vec<Link<R>, LINKS>,
) -> Result<bool> {
    let mut i = g;
    while i != NONE {
        let p = i as usize;
        i = s.next[p];
        if !awake(s.state[p]) {
            continue;
        }
        let x = v3(s.pos, p);
        let v = v3(s.vel, p);
        let r = s.radius[p];
        let mut cands: heapless::Vec<Cand<R>, C> = heapless::Vec::new();
        let margin = multirate::own_margin(params, r, &v, dt).min(r);
        if step::fixed_contacts(terrain, s.elem[p], &x, r, margin, &mut cands) {
            return Err(Error::TooManyContacts {
                particle: p,
                capacity: C,
            });
        }
        // Gaps count towards planes only (as for a free particle).
        cands.retain(|c| c.overlap > R::ZERO || c.flat);
        let first_pair = cands.len();
        let mut full = false;
        let gp = s.group[p];
        search.candidates(p, |j| {
            if j >= s.len || j <= p || !awake(s.state[j]) || s.group[j] != gp {
                return;
            }
            let (xj, rj, vj) = (v3(s.pos, j), s.radius[j], v3(s.vel, j));
            let m = multirate::pair_margin(params, r, rj, &v, &vj, dt, r.max(rj));
            let d = x - xj;
            let dist = forces::norm(&d);
            if dist >= r + rj + m {
                return;
            }
            let normal = if dist > R::ZERO {
                d / dist
            } else {
                Vector3::new(R::ZERO, R::ZERO, R::ONE)
            };
            let c = Cand {
                key: (KIND_PARTICLE << 32) | j as u64,
                normal,
                overlap: r + rj - dist,
                other: Some(j),
                flat: false,
            };
            if cands.push(c).is_err() {
                full = true;
            }
        });
        if full {
            return Err(Error::TooManyContacts {
                particle: p,
                capacity: C,
            });
        }
        // Pairs by increasing j, whatever order the search reports them in.
        for a in first_pair + 1..cands.len() {
            let mut b = a;
            while b > first_pair && cands[b - 1].key > cands[b].key {
                cands.swap(b - 1, b);
                b -= 1;
            }
        }
        let mut hist: heapless::Vec<Contact<R>, C> = heapless::Vec::new();
        step::match_history(&s.contacts[p], &cands, &mut hist);
        let bi = mobility(s, p, dt);
        for (c, h) in cands.iter().zip(hist.iter()) {
            let n = c.normal;
            let xi = Vector3::new(h.xi[0], h.xi[1], h.xi[2]);
            let (j, model, mu, bj, d_min) = match c.other {
                Some(j) => (
                    j as u32,
                    multirate::pair_model(params, derived, s.mass[p], s.mass[j]),
                    params.mu_particle,
                    mobility(s, j, dt),
                    R::from_f64(2.0) * r.min(s.radius[j]),
                ),
                None => (
                    NONE,
                    multirate::fixed_model(params, derived, s.mass[p], multirate::load_mass(s, p)),
                    if c.key >> 32 == KIND_BED {
                        params.mu_bed
                    } else {
                        params.mu_wall
                    },
                    R::ZERO,
                    r + r,
                ),
            };
            // Warm start: the elastic force of the step's start (the solution of a
            // deposit at rest), so a resting stack starts converged whatever its mass
            // ratios (which slow Gauss–Seidel).
            let (f_n0, force0) = if c.overlap > R::ZERO {
                let f_n0 = model.k_n * c.overlap;
                let mut f_t0 = (xi - n * xi.dot(&n)) * (-params.kt_ratio * model.k_n);
                let cap = mu * f_n0;
                let mag2 = f_t0.dot(&f_t0);
                if mag2 > cap * cap {
                    f_t0 *= cap / mag2.sqrt();
                }
                (f_n0, n * f_n0 + f_t0)
            } else {
                (R::ZERO, Vector3::zeros())
            };
            let link = Link {
                key: c.key,
                i: p as u32,
                j,
                normal: n,
                overlap: c.overlap,
                model,
                mu,
                bi,
                bj,
                w: bi + bj,
                d_min,
                xi0: xi - n * xi.dot(&n),
                force: force0,
                f_n: f_n0,
                slip: false,
            };
            if links.push(link).is_err() {
                return Ok(false);
            }
        }
    }
    Ok(true)
}

/// The relative velocity of a link's particle to its partner at the end of the step with
/// the current forces, m/s.
#[inline]
fn relative<R: Real, const C: usize>(s: &Store<'_, R, C>, l: &Link<R>) -> Vector3<R> {
    let vi = velocity(s, l.i as usize, l.bi);
    if l.j == NONE {
        vi
    } else {
        vi - velocity(s, l.j as usize, l.bj)
    }
}

/// The order of the solve: the links grouped by their owner, the lighter of the two
/// bodies a link joins (its particle for a bed or wall contact; the lower index of two
/// equal masses), the owners by increasing mass, then index, each owner's links in link
/// order. Entries `(link, owner)`. Masses and indices only: the order does not depend on
/// how the cluster lies in memory.
fn order<R: Real, const C: usize>(
    s: &Store<'_, R, C>,
    links: &[Link<R>],
) -> heapless::Vec<(u8, u32), LINKS> {
    let owner = |l: &Link<R>| {
        if l.j != NONE && s.mass[l.j as usize] < s.mass[l.i as usize] {
            l.j
        } else {
            l.i
        }
    };
    let before = |a: (u8, u32), b: (u8, u32)| {
        let (ma, mb) = (s.mass[a.1 as usize], s.mass[b.1 as usize]);
        ma < mb || (ma == mb && (a.1, a.0) < (b.1, b.0))
    };
    let mut out: heapless::Vec<(u8, u32), LINKS> = heapless::Vec::new();
    for (k, l) in links.iter().enumerate() {
        // At most LINKS links: cannot fail.
        let _ = out.push((k as u8, owner(l)));
        let mut b = out.len() - 1;
        while b > 0 && before(out[b], out[b - 1]) {
            out.swap(b - 1, b);
            b -= 1;
        }
    }
    out
}

/// Solves the links (module doc): the forces into `s.force`. At most [`PASSES`] passes,
/// each a direct solve of the loaded contacts in blocks of whole owners (the solve's
/// [`order`]) of at most [`ROWS`] rows ([`direct`]) followed by one projected
/// Gauss–Seidel sweep in the same order ([`sweep`]), which activates closing gaps,
/// releases contacts pulled apart and caps the friction; the passes stop once a pass
/// changed no contact force by more than [`SETTLED`] times the largest. `false` when the
/// cluster is `mixed`, its loaded contacts took more than one block in the last pass,
/// [`PASSES_BLOCKS`] passes did not settle and the last one moved some contact by more
/// than [`DRIFT`] of its smaller diameter: the step is then to be resolved.
fn solve<R: Real, const C: usize>(
    params: &DemParams<R>,
    s: &mut Store<'_, R, C>,
    links: &mut [Link<R>],
    dt: R,
    mixed: bool,
) -> bool {
    for l in links.iter() {
        add3(s.force, l.i as usize, &l.force);
        if l.j != NONE {
            add3(s.force, l.j as usize, &(-l.force));
        }
    }
    let order = order(s, links);
    let largest = |links: &[Link<R>]| {
        links
            .iter()
            .fold(R::ZERO, |a, l| a.max(forces::norm(&l.force)))
    };
    let mut tol = R::from_f64(SETTLED) * largest(links);
    let (mut blocks, mut pass, mut passes) = (0, 0, PASSES);
    let mut drift = R::ZERO;
    while pass < passes {
        pass += 1;
        let mut start = 0;
        let mut change = (R::ZERO, R::ZERO);
        blocks = 0;
        while start < order.len() {
            let (next, rows) = direct(params, s, links, &order, (start, tol), dt, &mut change);
            blocks += (rows > 0) as u32;
            start = next;
        }
        if blocks > 1 && mixed {
            passes = PASSES_BLOCKS;
        }
        sweep(params, s, links, &order, dt, &mut change);
        drift = change.1;
        tol = R::from_f64(SETTLED) * largest(links);
        if change.0 <= tol {
            return true;
        }
    }
    blocks <= 1 || !mixed || drift <= R::from_f64(DRIFT)
}

/// Notes a link's force change `df` (N) of a pass in `change`: the largest change, N,
/// and the largest position change it makes at the step's end, `Δt w |ΔF|`, over the
/// smaller diameter in contact.
#[inline]
fn note_change<R: Real>(change: &mut (R, R), l: &Link<R>, df: &Vector3<R>, dt: R) {
    let d = forces::norm(df);
    change.0 = change.0.max(d);
    change.1 = change.1.max(dt * l.w * d / l.d_min);
}

/// The implicit gains of a link over a step `dt` (s): `k_n Δt + C_N` and
/// `K_T Δt + C_T` (N·s/m), and `K_T` (N/m).
#[inline]
fn gains<R: Real>(params: &DemParams<R>, l: &Link<R>, dt: R) -> (R, R, R) {
    let (k_t, c_t) = (params.kt_ratio * l.model.k_n, params.ct_ratio * l.model.c_n);
    (l.model.k_n * dt + l.model.c_n, k_t * dt + c_t, k_t)
}

/// The velocity change of link `a`'s relative velocity per unit force of link `b`
/// (s/kg): the mobilities of the particles the two links share, signed by the side.
#[inline]
fn coupling<R: Real>(a: &Link<R>, b: &Link<R>) -> R {
    let mut c = R::ZERO;
    if a.i == b.i {
        c += a.bi;
    }
    if a.i == b.j {
        c -= a.bi;
    }
    if a.j != NONE && a.j == b.i {
        c -= a.bj;
    }
    if a.j != NONE && a.j == b.j {
        c += a.bj;
    }
    c
}

/// Row direction `k` of link `l`: a world axis (`k` < 3) of a sticking contact, or its
/// normal (`k` = 3) of a sliding one.
#[inline]
fn axis<R: Real>(l: &Link<R>, k: u8) -> Vector3<R> {
    match k {
        0 => Vector3::new(R::ONE, R::ZERO, R::ZERO),
        1 => Vector3::new(R::ZERO, R::ONE, R::ZERO),
        2 => Vector3::new(R::ZERO, R::ZERO, R::ONE),
        _ => l.normal,
    }
}

/// `D_l u`: the link's compliance `(1/k_t) u + (1/k_n − 1/k_t)(n·u) n` of a sticking
/// contact, `(n·u)/k_n n` of a sliding one (gains of [`gains`]), m/(N·s)·N.
#[inline]
fn compliance<R: Real>(n: &Vector3<R>, kn: R, kt: Option<R>, u: &Vector3<R>) -> Vector3<R> {
    match kt {
        Some(kt) => *u / kt + *n * (n.dot(u) * (R::ONE / kn - R::ONE / kt)),
        None => *n * (n.dot(u) / kn),
    }
}

/// One direct block from entry `start` of the solve's `order` (docs/numerics.md §5.5):
/// the loaded links (`f_n > 0`) of whole owners from `start` on while they fit [`ROWS`]
/// rows (an owner with more is split where the rows run out), three rows (x, y, z) for
/// each sticking link and its normal for each sliding one; the linear contact law
/// `D_a F_a + v_a(F) = E_a` of those rows, with the other links held, solved by a dense
/// Cholesky factorisation for the force increments; a link whose normal force comes out
/// negative is released (force 0). Returns the first entry not in the block and the
/// block's rows. A block whose matrix is not positive to round-off is left to the
/// sweeps, and so is one already solved: its increments bounded by `tol` (N), the
/// largest gain times the residual's norm.
fn direct<R: Real, const C: usize>(
    params: &DemParams<R>,
    s: &mut Store<'_, R, C>,
    links: &mut [Link<R>],
    order: &[(u8, u32)],
    (start, tol): (usize, R),
    dt: R,
    change: &mut (R, R),
) -> (usize, usize) {
    let mut rows: heapless::Vec<(u16, u8), ROWS> = heapless::Vec::new();
    let need = |l: &Link<R>| {
        if l.f_n <= R::ZERO {
            0
        } else if !l.slip && gains(params, l, dt).1 > R::ZERO {
            3
        } else {
            1
        }
    };
    let mut end = start;
    'owners: while end < order.len() {
        let owner = order[end].1;
        let mut last = end;
        let mut more = 0;
        while last < order.len() && order[last].1 == owner {
            more += need(&links[order[last].0 as usize]);
            last += 1;
        }
        if rows.len() + more > ROWS && !rows.is_empty() {
            break;
        }
        while end < last {
            let la = order[end].0;
            let l = &links[la as usize];
            let kinds: &[u8] = match need(l) {
                0 => &[],
                3 => &[0, 1, 2],
                _ => &[3],
            };
            if rows.len() + kinds.len() > ROWS {
                break 'owners;
            }
            for &k in kinds {
                let _ = rows.push((la as u16, k));
            }
            end += 1;
        }
    }
    if end == start {
        // A single link always fits: unreachable, but never loop.
        return (start + 1, 0);
    }
    let m = rows.len();
    if m == 0 {
        return (end, 0);
    }
    let mut a = [R::ZERO; PACKED];
    let mut x = [R::ZERO; ROWS];
    let (mut res2, mut k_max) = (R::ZERO, R::ZERO);
    for (r, &(la, ka)) in rows.iter().enumerate() {
        let l = &links[la as usize];
        let (kn, kt, k_t) = gains(params, l, dt);
        let kt_opt = (ka < 3).then_some(kt);
        let ua = axis(l, ka);
        // Residual of the contact law with the current forces, and the diagonal.
        let e = l.normal * (l.model.k_n * l.overlap / kn)
            - if ka < 3 {
                l.xi0 * (k_t / kt)
            } else {
                Vector3::zeros()
            };
        let res = e - compliance(&l.normal, kn, kt_opt, &l.force) - relative(s, l);
        x[r] = ua.dot(&res);
        a[r * (r + 1) / 2 + r] =
            l.w * ua.dot(&ua) + ua.dot(&compliance(&l.normal, kn, kt_opt, &ua));
        res2 += x[r] * x[r];
        k_max = k_max.max(if ka < 3 { kn.max(kt) } else { kn });
    }
    // The matrix is at least D (c is positive semi-definite), whose largest inverse
    // eigenvalue is k_max: the increments are at most k_max |residual|.
    if res2 * k_max * k_max <= tol * tol {
        return (end, m);
    }
    for (r, &(la, ka)) in rows.iter().enumerate() {
        let l = &links[la as usize];
        let ua = axis(l, ka);
        for (q, &(lb, kb)) in rows.iter().enumerate().take(r) {
            let other = &links[lb as usize];
            let ub = axis(other, kb);
            let mut v = coupling(l, other) * ua.dot(&ub);
            if la == lb {
                let (kn, kt, _) = gains(params, l, dt);
                v += ua.dot(&compliance(&l.normal, kn, (ka < 3).then_some(kt), &ub));
            }
            a[r * (r + 1) / 2 + q] = v;
        }
    }
    if !cholesky(&mut a, m) {
        return (end, m);
    }
    cholesky_solve(&a, m, &mut x);
    let mut r = 0;
    while r < m {
        let la = rows[r].0 as usize;
        let mut df = Vector3::zeros();
        while r < m && rows[r].0 as usize == la {
            df += axis(&links[la], rows[r].1) * x[r];
            r += 1;
        }
        let l = &mut links[la];
        let mut f = l.force + df;
        if l.normal.dot(&f) <= R::ZERO {
            f = Vector3::zeros();
        }
        let df = f - l.force;
        note_change(change, l, &df, dt);
        add3(s.force, l.i as usize, &df);
        if l.j != NONE {
            add3(s.force, l.j as usize, &(-df));
        }
        l.f_n = l.normal.dot(&f);
        l.force = f;
    }
    (end, m)
}

/// In-place Cholesky factorisation `A = L Lᵀ` of the first `m` rows of the packed lower
/// triangle `a` (row `r`, column `q ≤ r` at `r(r + 1)/2 + q`); `false` at a pivot that is
/// not positive.
fn cholesky<R: Real>(a: &mut [R; PACKED], m: usize) -> bool {
    for r in 0..m {
        let rr = r * (r + 1) / 2;
        for q in 0..=r {
            let qq = q * (q + 1) / 2;
            let mut v = a[rr + q];
            for k in 0..q {
                v -= a[rr + k] * a[qq + k];
            }
            if q == r {
                if v <= R::ZERO {
                    return false;
                }
                a[rr + r] = v.sqrt();
            } else {
                a[rr + q] = v / a[qq + q];
            }
        }
    }
    true
}

/// Solves `L Lᵀ x = b` in place (`x` holds `b`) with the factor of [`cholesky`].
fn cholesky_solve<R: Real>(a: &[R; PACKED], m: usize, x: &mut [R; ROWS]) {
    for r in 0..m {
        let rr = r * (r + 1) / 2;
        let mut v = x[r];
        for k in 0..r {
            v -= a[rr + k] * x[k];
        }
        x[r] = v / a[rr + r];
    }
    for r in (0..m).rev() {
        let mut v = x[r];
        for k in r + 1..m {
            v -= a[k * (k + 1) / 2 + r] * x[k];
        }
        x[r] = v / a[r * (r + 1) / 2 + r];
    }
}

/// One projected Gauss–Seidel sweep over the links in the solve's `order` (module doc); notes
/// the changes of the contact forces in `change` ([`note_change`]).
fn sweep<R: Real, const C: usize>(
    params: &DemParams<R>,
    s: &mut Store<'_, R, C>,
    links: &mut [Link<R>],
    order: &[(u8, u32)],
    dt: R,
    change: &mut (R, R),
) {
    for &(k, _) in order {
        let l = &mut links[k as usize];
        let v_o = relative(s, l) - l.force * l.w;
        let n = l.normal;
        let vn = n.dot(&v_o);
        let (kn, kt, k_t) = gains(params, l, dt);
        let f_n = ((l.model.k_n * l.overlap - kn * vn) / (R::ONE + kn * l.w)).max(R::ZERO);
        let delta1 = l.overlap - dt * (vn + l.w * f_n);
        let f_nc = l.model.k_n * delta1.max(R::ZERO);
        let vt = v_o - n * vn;
        let mut f_t = (l.xi0 * (-k_t) - vt * kt) / (R::ONE + kt * l.w);
        let cap = l.mu * f_nc;
        let mag2 = f_t.dot(&f_t);
        l.slip = mag2 > cap * cap;
        if l.slip {
            f_t *= cap / mag2.sqrt();
        }
        let f = n * f_n + f_t;
        let df = f - l.force;
        note_change(change, l, &df, dt);
        add3(s.force, l.i as usize, &df);
        if l.j != NONE {
            add3(s.force, l.j as usize, &(-df));
        }
        l.f_n = f_n;
        l.force = f;
    }
}

/// After the solve: the members' contact histories (the loaded contacts, springs at the
/// step's end), their touched flags, the structures' books and the largest overlap.
fn keep<R: Real, const C: usize, T: Terrain<R>>(
    params: &DemParams<R>,
    s: &mut Store<'_, R, C>,
    terrain: &T,
    g: u32,
    links: &[Link<R>],
    (t, dt): (R, R),
    rep: &mut DemStepReport<R>,
) {
    let mut i = g;
    while i != NONE {
        let p = i as usize;
        i = s.next[p];
        if !awake(s.state[p]) {
            continue;
        }
        s.contacts[p].clear();
    }
    for l in links.iter() {
        let p = l.i as usize;
        if l.key >> 32 == KIND_STRUCTURE && l.f_n > R::ZERO {
            let c = Cand {
                key: l.key,
                normal: l.normal,
                overlap: l.overlap,
                other: None,
                flat: true,
            };
            step::book_structure(terrain, s, p, &c, &l.force, (t, dt));
        }
        if l.f_n <= R::ZERO {
            continue;
        }
        let v = relative(s, l);
        let n = l.normal;
        rep.max_overlap_ratio = rep
            .max_overlap_ratio
            .max((l.overlap - dt * n.dot(&v)) / l.d_min);
        s.rest[p] |= FLAG_TOUCHED;
        if l.j != NONE {
            s.rest[l.j as usize] |= FLAG_TOUCHED;
        }
        let vt = v - n * n.dot(&v);
        let (k_t, c_t) = (params.kt_ratio * l.model.k_n, params.ct_ratio * l.model.c_n);
        let f_t = l.force - n * l.f_n;
        let xi = if l.slip {
            (f_t + vt * c_t) * (-R::ONE / k_t)
        } else {
            l.xi0 + vt * dt
        };
        // At most C links per member were gathered: cannot fail.
        let _ = s.contacts[p].push(Contact {
            key: l.key,
            xi: [xi.x, xi.y, xi.z],
        });
    }
    let mut i = g;
    while i != NONE {
        let p = i as usize;
        i = s.next[p];
        terrain.close_structure_contacts(p, |face| {
            let key = (KIND_STRUCTURE << 32) | face as u64;
            links
                .iter()
                .any(|l| l.i as usize == p && l.key == key && l.f_n > R::ZERO)
        });
    }
}
