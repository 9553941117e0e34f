//! The sub-cycled DEM step (docs/numerics.md §5): body forces (eqs 13-15), contacts (eqs 16-21),
//! semi-implicit Euler with trapezoidal drag, location, and the drag-impulse accumulation.

use super::forces::{self, norm, NormalModel};
use super::geometry;
use super::multirate::{self, NONE};
use super::{add3, set3, v3};
use super::{
    Contact, DemParams, DemStepReport, Derived, FlowField, Locate, PairSearch, ParticleView,
    Stiffness, Store, Terrain, KIND_BED, KIND_PARTICLE, KIND_STRUCTURE, KIND_WALL, STATE_DEPOSITED,
    STATE_EXITED, STATE_MOVING, STATE_RESTING,
};
use crate::error::{Error, Result};
use crate::real::Real;
use nalgebra::Vector3;

/// Rest flag: the particle touched something in the last contact evaluation.
pub(super) const FLAG_TOUCHED: u32 = 1;
/// Rest flag: the particle is a candidate to be put to rest at the end of this step.
pub(super) const FLAG_CAND: u32 = 2;
/// Rest flag: the particle was wet in the last body-force evaluation.
const FLAG_WET: u32 = 4;
/// Rest flag: an awake particle overlaps this resting one.
pub(super) const FLAG_WAKE: u32 = 8;
/// Rest flag: a calm (or resting) particle that the fluid does not leave held on its own,
/// so that it rests only as part of a contact group held as a whole ([`group_held`]).
const FLAG_GROUP: u32 = 16;

/// A calm particle may vibrate up to this many times `rest_speed` (a deposit's undamped
/// tangential springs ring at a few cm/s) as long as its net displacement over the calm
/// window stays below `rest_speed × rest_time`.
const VIBRATION: f64 = 10.0;

/// Sub-steps between the rest decisions inside a fluid step (also taken at its end).
const REST_CHECK: u32 = 64;

/// Whether particle `i` is awake: in the domain and not resting.
#[inline]
pub(super) fn awake(state: u32) -> bool {
    state != STATE_EXITED && state != STATE_RESTING
}

/// `t_c / steps_per_contact` for the lightest pair.
pub(super) fn contact_dt<R: Real, const C: usize>(
    params: &DemParams<R>,
    derived: &Derived<R>,
    s: &Store<'_, R, C>,
) -> Option<R> {
    let mut m_min = R::MAX;
    let mut any = false;
    for i in 0..s.len {
        if s.state[i] != STATE_EXITED {
            any = true;
            m_min = m_min.min(s.mass[i]);
        }
    }
    if !any {
        return None;
    }
    let t_c = match params.stiffness {
        Stiffness::Constant { k_n } => {
            forces::contact_duration(k_n, m_min * R::from_f64(0.5), derived.ln_e)
        }
        Stiffness::ContactDuration { t_c } => t_c,
    };
    Some(params.substep_fraction() * t_c)
}

/// One contact found for particle `i` in a sub-step.
#[derive(Copy, Clone, Debug)]
pub(super) struct Cand<R: Real> {
    pub(super) key: u64,
    /// Unit normal pointing towards particle `i`.
    pub(super) normal: Vector3<R>,
    /// Overlap δ, m (negative: a gap).
    pub(super) overlap: R,
    /// The other particle, for a particle–particle contact.
    pub(super) other: Option<usize>,
    /// Whether the normal is that of a plane (a bed face or a wall), not the direction
    /// to an edge, a vertex or another particle.
    pub(super) flat: bool,
}

/// A bed hit with its triangle, kept until shadowed features are removed.
type BedCands<R, const C: usize> = heapless::Vec<(geometry::BedHit<R>, [[R; 3]; 3]), C>;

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
    let mut rep = begin_step(s, t, dt_fluid)?;
    let n = s.len;
    let Some(dt_c) = contact_dt(params, derived, s) else {
        rep.dt_min = R::ZERO;
        return Ok(rep);
    };
    let rest_on = params.rest_speed > R::ZERO;
    if rest_on || s.wake_pending {
        rep.woken += wake_by_flow(params, s, flow, rest_on, dt_fluid);
    }
    // Nothing awake: no sub-step (the O(N) checks above are the whole cost).
    let any_awake = (0..n).any(|i| awake(s.state[i]));
    let mut remaining = if any_awake { dt_fluid } else { R::ZERO };
    let mut elapsed = R::ZERO;
    while remaining > R::ZERO {
        if rep.substeps >= params.max_substeps {
            return Err(Error::Unstable {
                what: "DEM sub-steps exceed max_substeps",
                index: 0,
                t: (t + elapsed).to_f64(),
            });
        }
        // 0. Neighbour search (positions as at the sub-step's start) and wake-up of the
        // resting particles an awake one overlaps.
        search.build(&ParticleView {
            position: &s.pos[..3 * n],
            radius: &s.radius[..n],
            active: &s.state[..n],
            len: n,
        })?;
        if rest_on {
            s.wake_keeps = if dt_fluid > R::ZERO {
                elapsed / dt_fluid
            } else {
                R::ONE
            };
            rep.woken += wake_by_contact(s, search);
        }
        // 1. Body forces (eqs 13-15) and the drag relaxation limit.
        let tau = body_forces(params, s, flow);
        let mut dt_lim = dt_c;
        if let Some(tau) = tau {
            dt_lim = dt_lim.min(params.substep_fraction() * tau);
        }
        let q = (remaining / dt_lim).to_f64();
        let mut nsteps = if q < 4.0e9 { q as u64 } else { 4_000_000_000 };
        if (nsteps as f64) < q {
            nsteps += 1;
        }
        let dt = if nsteps <= 1 {
            remaining
        } else {
            remaining / R::from_f64(nsteps as f64)
        };
        // 2. Contacts (eqs 16-21).
        let (ncontacts, ovl) =
            contact_forces(params, derived, s, terrain, search, (t + elapsed, dt))?;
        rep.contacts = rep.contacts.max(ncontacts);
        rep.max_overlap_ratio = rep.max_overlap_ratio.max(ovl);
        // 3. Integration and location.
        elapsed += dt;
        rep.exited += integrate(s, terrain, dt, t + elapsed)?;
        remaining = if nsteps <= 1 { R::ZERO } else { remaining - dt };
        rep.substeps += 1;
        rep.particle_steps += (0..n).filter(|&i| awake(s.state[i])).count() as u32;
        // Rest decisions every `REST_CHECK` sub-steps too, so that a long fluid step
        // (a dry start) is not stepped in full once everything has settled; with nothing
        // left awake the rest of the fluid step is skipped (nothing would change).
        if rest_on
            && calm_update(params, s, dt)
            && rep.substeps % REST_CHECK == 0
            && remaining > R::ZERO
        {
            put_to_rest(params, s, flow);
            if !(0..n).any(|i| awake(s.state[i])) {
                remaining = R::ZERO;
            }
        }
        rep.dt_min = rep.dt_min.min(dt);
        rep.dt_max = rep.dt_max.max(dt);
    }
    if rep.substeps == 0 {
        rep.dt_min = R::ZERO;
    }
    if rest_on {
        put_to_rest(params, s, flow);
    }
    rep.resting = label_deposits(params, s);
    Ok(rep)
}

/// Start of a DEM step over a fluid step `dt_fluid` (s) from time `t` (s), shared by both
/// steppings: checks both, resets the coupling accumulators (drag impulse, start
/// positions and elements) and returns an empty report.
pub(super) fn begin_step<R: Real, const C: usize>(
    s: &mut Store<'_, R, C>,
    t: R,
    dt_fluid: R,
) -> Result<DemStepReport<R>> {
    if !(dt_fluid.is_finite() && dt_fluid >= R::ZERO) {
        return Err(Error::BadParameter {
            what: "dt_fluid",
            expected: "finite, >= 0 s",
        });
    }
    if !t.is_finite() {
        return Err(Error::BadParameter {
            what: "t",
            expected: "finite s",
        });
    }
    let n = s.len;
    // Start of the fluid step: reset the coupling accumulators.
    s.wake_keeps = R::ZERO;
    for i in 0..n {
        for k in 0..3 {
            s.jdrag[3 * i + k] = R::ZERO;
            s.dpos[3 * i + k] = s.pos[3 * i + k];
        }
        s.delem[i] = s.elem[i];
    }
    Ok(DemStepReport {
        substeps: 0,
        dt_min: R::MAX,
        dt_max: R::ZERO,
        exited: 0,
        contacts: 0,
        max_overlap_ratio: R::ZERO,
        resting: 0,
        woken: 0,
        particle_steps: 0,
        clusters: 0,
        clustered: 0,
        impacts: 0,
        ..DemStepReport::default()
    })
}

/// End of a fluid step: an awake particle is deposited when slow and touching the bed
/// (resting particles stay resting). Returns the number at rest.
pub(super) fn label_deposits<R: Real, const C: usize>(
    params: &DemParams<R>,
    s: &mut Store<'_, R, C>,
) -> u32 {
    let mut resting = 0;
    for i in 0..s.len {
        if !awake(s.state[i]) {
            resting += (s.state[i] == STATE_RESTING) as u32;
            continue;
        }
        let v = v3(s.vel, i);
        let on_bed = s.contacts[i].iter().any(|c| c.key >> 32 == KIND_BED);
        let slow = v.dot(&v) < params.deposit_speed * params.deposit_speed;
        s.state[i] = if on_bed && slow {
            STATE_DEPOSITED
        } else {
            STATE_MOVING
        };
    }
    resting
}

/// Gravity, buoyancy and the drag coefficient of every particle; returns the shortest
/// drag relaxation time `m/(dF/d|w|)` (s), if any particle is wet.
fn body_forces<R: Real, const C: usize, F: FlowField<R>>(
    params: &DemParams<R>,
    s: &mut Store<'_, R, C>,
    flow: &F,
) -> Option<R> {
    let mut tau_min: Option<R> = None;
    for i in 0..s.len {
        if let Some(tau) = body_force(params, s, flow, i) {
            tau_min = Some(match tau_min {
                Some(t0) => t0.min(tau),
                None => tau,
            });
        }
    }
    tau_min
}

/// Gravity and buoyancy (eq 14) into the force of particle `i`, its drag coefficient
/// (eq 15 as `F = D (u − v)`) and the fluid velocity at it; returns its drag relaxation
/// time `m/(dF/d|w|)` (s), if wet. A particle that is not awake gets zero force and drag.
pub(super) fn body_force<R: Real, const C: usize, F: FlowField<R>>(
    params: &DemParams<R>,
    s: &mut Store<'_, R, C>,
    flow: &F,
    i: usize,
) -> Option<R> {
    s.force[3 * i] = R::ZERO;
    s.force[3 * i + 1] = R::ZERO;
    s.force[3 * i + 2] = R::ZERO;
    s.dcoef[i] = R::ZERO;
    if !awake(s.state[i]) {
        return None;
    }
    {
        let x = v3(s.pos, i);
        let r = s.radius[i];
        let m = s.mass[i];
        let fs = flow.sample(s.elem[i], x.x, x.y);
        let wet = fs.depth > params.dry_depth && fs.depth.is_finite() && fs.eta.is_finite();
        let (vol, area) = if wet {
            forces::submerged_cap(r, x.z, fs.eta)
        } else {
            (R::ZERO, R::ZERO)
        };
        if wet {
            s.rest[i] |= FLAG_WET;
        } else {
            s.rest[i] &= !FLAG_WET;
        }
        // Eq 14 (plain weight when dry).
        s.force[3 * i + 2] = forces::buoyant_weight(m, params.fluid_density, vol, params.gravity);
        s.uflow[3 * i] = fs.u;
        s.uflow[3 * i + 1] = fs.v;
        s.uflow[3 * i + 2] = R::ZERO;
        if area > R::ZERO {
            // Eq 15 as F = D (u − v).
            let u = Vector3::new(fs.u, fs.v, R::ZERO);
            let w = u - v3(s.vel, i);
            let wn = norm(&w);
            let dc = forces::drag_coefficient(&params.drag, area, r + r, params.fluid_density, wn);
            s.dcoef[i] = dc.d;
            if dc.slope > R::ZERO {
                return Some(m / dc.slope);
            }
        }
    }
    None
}

/// Normal stiffness and damping of a contact with reduced mass `m_star`.
#[inline]
pub(super) fn normal_model<R: Real>(
    params: &DemParams<R>,
    derived: &Derived<R>,
    m_star: R,
) -> NormalModel<R> {
    match params.stiffness {
        Stiffness::Constant { k_n } => NormalModel {
            k_n,
            c_n: derived.c_factor * (m_star * k_n).sqrt(),
        },
        Stiffness::ContactDuration { t_c } => NormalModel {
            k_n: m_star * derived.pi2_ln2 / (t_c * t_c),
            c_n: -R::from_f64(2.0) * m_star * derived.ln_e / t_c,
        },
    }
}

/// Contact forces of every particle, in index order; contacts of `i` are bed, walls, then
/// particles `j > i` sorted by `j` ([`find_contacts`]). Each contact keeps its history
/// ([`match_history`]) and adds its force ([`contact_force`], eqs 16-21) to `i` and, for a
/// pair, the opposite force to `j`. Returns the number of contacts and the largest
/// overlap over the smaller diameter.
fn contact_forces<R: Real, const C: usize, T: Terrain<R>, S: PairSearch<R>>(
    params: &DemParams<R>,
    derived: &Derived<R>,
    s: &mut Store<'_, R, C>,
    terrain: &T,
    search: &S,
    (t, dt): (R, R),
) -> Result<(u32, R)> {
    let mut count: u32 = 0;
    let mut max_ovl = R::ZERO;
    for i in 0..s.len {
        if !awake(s.state[i]) {
            continue;
        }
        let mut cands: heapless::Vec<Cand<R>, C> = heapless::Vec::new();
        find_contacts(s, terrain, search, i, |_| true, &mut cands)?;
        if cands.is_empty() && s.contacts[i].is_empty() {
            continue;
        }
        let mut hist: heapless::Vec<Contact<R>, C> = heapless::Vec::new();
        match_history(&s.contacts[i], &cands, &mut hist);
        for (h, c) in hist.iter_mut().zip(cands.iter()) {
            let partner = contact_partner(params, s, i, c);
            let f = contact_force(params, derived, c, &partner, &mut h.xi, dt);
            add3(s.force, i, &f);
            if c.key >> 32 == KIND_STRUCTURE {
                book_structure(terrain, s, i, c, &f, (t, dt));
            }
            if let Some(j) = c.other {
                add3(s.force, j, &(-f));
                s.rest[j] |= FLAG_TOUCHED;
            }
            max_ovl = max_ovl.max(c.overlap / partner.d_min);
        }
        count += cands.len() as u32;
        if !cands.is_empty() {
            s.rest[i] |= FLAG_TOUCHED;
        }
        terrain.close_structure_contacts(i, |face| {
            let key = (KIND_STRUCTURE << 32) | face as u64;
            cands.iter().any(|c| c.key == key)
        });
        // Copy only the live entries (assigning the whole list would copy its capacity).
        let list = &mut s.contacts[i];
        list.clear();
        // Same capacity: cannot fail.
        let _ = list.extend_from_slice(&hist);
    }
    Ok((count, max_ovl))
}

/// Books the force `f` of structure contact `c` on particle `i` over `[t, t + dt]`.
pub(super) fn book_structure<R: Real, const C: usize, T: Terrain<R>>(
    terrain: &T,
    s: &Store<'_, R, C>,
    i: usize,
    c: &Cand<R>,
    f: &Vector3<R>,
    t_dt: (R, R),
) {
    let face = (c.key & 0xffff_ffff) as u32;
    let (x, v) = (v3(s.pos, i), v3(s.vel, i));
    let xr = (&x, s.radius[i]);
    terrain.book_structure_contact(i, face, t_dt, f, &c.normal, xr, (&v, s.mass[i]));
}

/// The contacts of awake particle `i` into `cands` (empty on entry): the bed triangles it
/// touches that no other touched triangle shadows, the walls, then the awake particles
/// `j > i` it overlaps, sorted by `j`. Errors: [`Error::TooManyContacts`] if they do not
/// fit the capacity `C`.
pub(super) fn find_contacts<R: Real, const C: usize, T: Terrain<R>, S: PairSearch<R>>(
    s: &Store<'_, R, C>,
    terrain: &T,
    search: &S,
    i: usize,
    admit: impl Fn(usize) -> bool,
    cands: &mut heapless::Vec<Cand<R>, C>,
) -> Result<()> {
    let x = v3(s.pos, i);
    let r = s.radius[i];
    let mut full = false;
    let bed_full = fixed_contacts(terrain, s.elem[i], &x, r, R::ZERO, cands);
    let mut push = |c: Cand<R>| {
        if cands.push(c).is_err() {
            full = true;
        }
    };
    // Particles j > i, in index order. A resting `j` cannot overlap: `wake_by_contact`
    // woke it.
    search.candidates(i, |j| {
        if j >= s.len || j <= i || !awake(s.state[j]) || !admit(j) {
            return;
        }
        if let Some(c) = pair_contact(&x, r, v3(s.pos, j), s.radius[j], j) {
            push(c);
        }
    });
    if full || bed_full {
        return Err(Error::TooManyContacts {
            particle: i,
            capacity: C,
        });
    }
    let first_pair = cands
        .iter()
        .position(|c| c.other.is_some())
        .unwrap_or(cands.len());
    sort_by_key_from(cands, first_pair);
    Ok(())
}

/// The contacts of a sphere (centre `x`, radius `r`, m, in element `elem`) with the fixed
/// surfaces, appended to `cands`: the bed triangles it touches that no other touched
/// triangle shadows, then the walls. This is the one place where fixed-surface contacts
/// are gathered: a new kind of fixed surface is one more source here. With `margin > 0`
/// (m) the sphere is grown by it, and each candidate's overlap is the true one (negative:
/// a gap below `margin`). Returns whether some contact did not fit.
pub(super) fn fixed_contacts<R: Real, const C: usize, T: Terrain<R>>(
    terrain: &T,
    elem: u32,
    x: &Vector3<R>,
    r: R,
    margin: R,
    cands: &mut heapless::Vec<Cand<R>, C>,
) -> bool {
    let mut bed_full = false;
    let reach = if margin > R::ZERO { r + margin } else { r };
    // Bed triangles.
    let mut bed: BedCands<R, C> = heapless::Vec::new();
    terrain.for_each_bed_triangle(elem, x.x, x.y, reach, |id, tri| {
        if let Some(hit) = geometry::bed_contact(id, x, reach, &tri) {
            if bed.push((hit, tri)).is_err() {
                bed_full = true;
            }
        }
    });
    let mut full = bed_full;
    let mut push = |mut c: Cand<R>| {
        if margin > R::ZERO {
            c.overlap -= margin;
        }
        if cands.push(c).is_err() {
            full = true;
        }
    };
    for (a, (hit, own)) in bed.iter().enumerate() {
        let shadowed = bed
            .iter()
            .enumerate()
            .any(|(b, (o, tri))| a != b && geometry::is_shadowed(hit, own, o.id, o.dist, tri));
        if !shadowed {
            push(Cand {
                key: (KIND_BED << 32) | hit.id as u64,
                normal: hit.normal,
                overlap: hit.overlap,
                other: None,
                flat: hit.flat,
            });
        }
    }
    // Walls.
    terrain.for_each_wall(elem, x.x, x.y, reach, |id, a, b| {
        if let Some((normal, overlap)) = geometry::wall_contact(x, reach, a, b) {
            push(Cand {
                key: (KIND_WALL << 32) | id as u64,
                normal,
                overlap,
                other: None,
                flat: true,
            });
        }
    });
    // Structures (vertical faces, `structures`).
    terrain.for_each_structure_contact(x, reach, |id, normal, overlap| {
        push(Cand {
            key: (KIND_STRUCTURE << 32) | id as u64,
            normal,
            overlap,
            other: None,
            flat: true,
        });
    });
    full
}

/// The contact of a sphere at `xi` of radius `ri` with particle `j` at `xj` of radius
/// `rj`, if they overlap: normal from `j` to the sphere (+z when the centres coincide),
/// overlap `ri + rj − |xi − xj|`, m.
#[inline]
fn pair_contact<R: Real>(
    xi: &Vector3<R>,
    ri: R,
    xj: Vector3<R>,
    rj: R,
    j: usize,
) -> Option<Cand<R>> {
    let d = xi - xj;
    let rs = ri + rj;
    let d2 = d.dot(&d);
    if d2 >= rs * rs {
        return None;
    }
    let dist = d2.sqrt();
    let normal = if dist > R::ZERO {
        d / dist
    } else {
        Vector3::new(R::ZERO, R::ZERO, R::ONE)
    };
    Some(Cand {
        key: (KIND_PARTICLE << 32) | j as u64,
        normal,
        overlap: rs - dist,
        other: Some(j),
        flat: false,
    })
}

/// Insertion sort of `cands[first..]` by key (stable; the entries before `first` stay).
fn sort_by_key_from<R: Real, const C: usize>(cands: &mut heapless::Vec<Cand<R>, C>, first: usize) {
    for a in first + 1..cands.len() {
        let mut b = a;
        while b > first && cands[b - 1].key > cands[b].key {
            cands.swap(b - 1, b);
            b -= 1;
        }
    }
}

/// The history of this sub-step's contacts `cands` from last sub-step's list `old`, into
/// `hist` (empty on entry), one entry per candidate: the spring ξ of the old contact with
/// the same key; else, for a new bed contact, the ξ of an ended bed contact (a particle
/// sliding across a triangle edge keeps its spring); else 0.
pub(super) fn match_history<R: Real, const C: usize>(
    old: &[Contact<R>],
    cands: &[Cand<R>],
    hist: &mut heapless::Vec<Contact<R>, C>,
) {
    let mut used = [false; C];
    for c in cands.iter() {
        let mut xi = [R::ZERO; 3];
        if let Some(k) = old.iter().position(|o| o.key == c.key) {
            used[k] = true;
            xi = old[k].xi;
        }
        // Capacity equals `cands`' capacity: this push cannot fail.
        let _ = hist.push(Contact { key: c.key, xi });
    }
    for (h, c) in hist.iter_mut().zip(cands.iter()) {
        if c.key >> 32 != KIND_BED || old.iter().any(|o| o.key == c.key) {
            continue;
        }
        if let Some(k) = (0..old.len()).find(|&k| !used[k] && old[k].key >> 32 == KIND_BED) {
            used[k] = true;
            h.xi = old[k].xi;
        }
    }
}

/// What particle `i` meets in contact `c`.
pub(super) struct Partner<R: Real> {
    /// Velocity of `i` relative to the partner, m/s.
    pub(super) v_rel: Vector3<R>,
    /// Reduced mass m* = m_i m_j/(m_i + m_j), or m_i against the bed or a wall, kg.
    pub(super) m_star: R,
    /// Friction coefficient μ of the pair.
    pub(super) mu: R,
    /// The smaller diameter of the two, m (the overlap's scale).
    pub(super) d_min: R,
}

/// The partner of particle `i` in contact `c`: another particle, the bed or a wall.
#[inline]
pub(super) fn contact_partner<R: Real, const C: usize>(
    params: &DemParams<R>,
    s: &Store<'_, R, C>,
    i: usize,
    c: &Cand<R>,
) -> Partner<R> {
    let vi = v3(s.vel, i);
    let mi = s.mass[i];
    let ri = s.radius[i];
    let (v_rel, m_star, mu, d_min) = match c.other {
        Some(j) => {
            let mj = s.mass[j];
            (
                vi - v3(s.vel, j),
                mi * mj / (mi + mj),
                params.mu_particle,
                (ri.min(s.radius[j])) * R::from_f64(2.0),
            )
        }
        None if c.key >> 32 == KIND_BED => (vi, mi, params.mu_bed, ri + ri),
        None => (vi, mi, params.mu_wall, ri + ri),
    };
    Partner {
        v_rel,
        m_star,
        mu,
        d_min,
    }
}

/// The force of one contact on its particle, N, in a sub-step `dt`, s: the normal
/// spring-dashpot ([`forces::normal_force`]) plus the tangential spring ξ (updated),
/// capped by Coulomb friction on the elastic normal part ([`forces::tangential_force`]).
#[inline]
fn contact_force<R: Real>(
    params: &DemParams<R>,
    derived: &Derived<R>,
    c: &Cand<R>,
    p: &Partner<R>,
    xi: &mut [R; 3],
    dt: R,
) -> Vector3<R> {
    resolved_force(
        params,
        &normal_model(params, derived, p.m_star),
        c,
        p,
        xi,
        dt,
    )
}

/// [`contact_force`] with a given normal spring-dashpot `model`.
#[inline]
pub(super) fn resolved_force<R: Real>(
    params: &DemParams<R>,
    model: &NormalModel<R>,
    c: &Cand<R>,
    p: &Partner<R>,
    xi: &mut [R; 3],
    dt: R,
) -> Vector3<R> {
    // Overlap rate for the dashpot, limited to `δ/Δt`: a contact that began during
    // the last sub-step (or ends during this one) was active for only part of it,
    // and a full-step dashpot impulse there is an erratic error in e (e = 0.2 at
    // Δt = t_c/20: 3.6 % without the limit, 1.7 % with it; tests/dem_impact.rs).
    let lim = c.overlap / dt;
    let rate = (-p.v_rel.dot(&c.normal)).clamp_to(-lim, lim);
    let (f_nc, f_n) = forces::normal_force(model, c.overlap, rate);
    let mut x = Vector3::new(xi[0], xi[1], xi[2]);
    let f_t = forces::tangential_force(
        &mut x,
        &p.v_rel,
        &c.normal,
        dt,
        params.kt_ratio * model.k_n,
        params.ct_ratio * model.c_n,
        p.mu * f_nc,
    );
    *xi = [x.x, x.y, x.z];
    c.normal * f_n + f_t
}

/// Semi-implicit Euler with trapezoidal drag; locates every particle; returns how many
/// exited. `t_end` is the time at the end of this sub-step (s).
fn integrate<R: Real, const C: usize, T: Terrain<R>>(
    s: &mut Store<'_, R, C>,
    terrain: &T,
    dt: R,
    t_end: R,
) -> Result<u32> {
    let half = R::from_f64(0.5);
    let mut exited = 0;
    for i in 0..s.len {
        if !awake(s.state[i]) {
            continue;
        }
        let m = s.mass[i];
        let d = s.dcoef[i];
        let v = v3(s.vel, i);
        let u = v3(s.uflow, i);
        let f = v3(s.force, i);
        // m Δv = Δt (F + D (u − v − Δv/2))  ⇒  Δv = Δt (F + D(u − v)) / (m + D Δt/2).
        let dv = (f + (u - v) * d) * (dt / (m + half * d * dt));
        let v_new = v + dv;
        let drag = (u - (v + dv * half)) * d;
        add3(s.jdrag, i, &(drag * dt));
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
            Locate::Inside(e) => s.elem[i] = e,
            Locate::Outside { last } => {
                s.elem[i] = last;
                s.state[i] = STATE_EXITED;
                s.exit_t[i] = t_end;
                s.contacts[i].clear();
                exited += 1;
            }
        }
    }
    Ok(exited)
}

/// Wakes particle `i` (velocity already 0: it was frozen).
#[inline]
pub(super) fn wake<R: Real, const C: usize>(s: &mut Store<'_, R, C>, i: usize) {
    if s.state[i] == STATE_RESTING {
        // Its drag at rest acted on the fluid only while it rested; from now on the
        // integration accumulates its drag (eq 4).
        for k in 0..3 {
            s.jdrag[3 * i + k] *= s.wake_keeps;
        }
    }
    s.state[i] = STATE_MOVING;
    s.calm_t[i] = R::ZERO;
    s.rest[i] = 0;
}

/// Buoyant weight (eq 14) plus the drag (eq 15) at zero particle velocity, N, on particle
/// `i` in the current flow; with the squared fluid speed (m²/s², 0 when dry).
pub(super) fn fluid_force_at_rest<R: Real, const C: usize, F: FlowField<R>>(
    params: &DemParams<R>,
    s: &Store<'_, R, C>,
    i: usize,
    flow: &F,
) -> (Vector3<R>, R) {
    let x = v3(s.pos, i);
    let r = s.radius[i];
    let m = s.mass[i];
    let fs = flow.sample(s.elem[i], x.x, x.y);
    let wet = fs.depth > params.dry_depth && fs.depth.is_finite() && fs.eta.is_finite();
    let (vol, area) = if wet {
        forces::submerged_cap(r, x.z, fs.eta)
    } else {
        (R::ZERO, R::ZERO)
    };
    let fz = forces::buoyant_weight(m, params.fluid_density, vol, params.gravity);
    let mut f = Vector3::new(R::ZERO, R::ZERO, fz);
    if !wet {
        return (f, R::ZERO);
    }
    let u = Vector3::new(fs.u, fs.v, R::ZERO);
    if area > R::ZERO {
        let dc =
            forces::drag_coefficient(&params.drag, area, r + r, params.fluid_density, norm(&u));
        f += u * dc.d;
    }
    (f, u.dot(&u))
}

/// Puts awake particle `i` to rest on its own, as [`put_to_rest`] would, when it has
/// been calm for `rest_time`, the fluid lets it rest, and none of its contacts is with
/// another particle (so no group decision is needed). Returns whether it was.
pub(super) fn rest_alone<R: Real, const C: usize, F: FlowField<R>>(
    params: &DemParams<R>,
    s: &mut Store<'_, R, C>,
    flow: &F,
    i: usize,
) -> bool {
    if !awake(s.state[i]) || s.calm_t[i] < params.rest_time {
        return false;
    }
    if s.contacts[i].iter().any(|c| c.key >> 32 == KIND_PARTICLE) {
        return false;
    }
    let rs2 = params.rest_speed * params.rest_speed;
    let (f, u2) = fluid_force_at_rest(params, s, i, flow);
    if !(u2 < rs2 || held_by_friction(params, s, i, &f)) {
        return false;
    }
    s.rest[i] = 0;
    s.state[i] = STATE_RESTING;
    for k in 0..3 {
        s.vel[3 * i + k] = R::ZERO;
    }
    set3(s.fref, i, &f);
    true
}

/// Safety factor of [`held_by_friction`]: the fluid's horizontal push must stay below
/// this fraction of the bed friction `μ_bed W_b` on level ground.
const HOLD_MARGIN: f64 = 0.5;

/// Whether the fluid force `f` at zero velocity (buoyant weight in z, drag in x-y) leaves
/// particle `i`, in contact with something, safely held by friction: `|f_xy| ≤ ½ μ W_b`,
/// `W_b = −f_z` the buoyant weight, μ the smallest of the bed, particle and wall friction
/// coefficients. The factor ½ covers the bed slope (its down-slope pull is
/// `W_b sin θ`, 0.1 W_b on a 6° fan against `μ_bed W_b` = 0.5 W_b) and the particle
/// contacts: below the Coulomb limit the tangential springs stick, so a held particle
/// does not creep, and it stays held until the force changes (then it is woken).
fn held_by_friction<R: Real, const C: usize>(
    params: &DemParams<R>,
    s: &Store<'_, R, C>,
    i: usize,
    f: &Vector3<R>,
) -> bool {
    // Supported by the bed, a wall or other particles (a resting group decides together,
    // so a particle's supports are held too); the weakest friction coefficient counts.
    let supported = !s.contacts[i].is_empty();
    supported && holds(params, f.x * f.x + f.y * f.y, -f.z)
}

/// The hold inequality of [`held_by_friction`]: a horizontal push `√push2` (N) against
/// the friction of a buoyant weight `wb` (N), `√push2 ≤ ½ μ W_b`, μ the smallest of the
/// bed, particle and wall friction coefficients.
#[inline]
fn holds<R: Real>(params: &DemParams<R>, push2: R, wb: R) -> bool {
    let mu = params.mu_bed.min(params.mu_particle).min(params.mu_wall);
    let cap = R::from_f64(HOLD_MARGIN) * mu * wb;
    wb > R::ZERO && push2 <= cap * cap
}

/// The contact groups of the particles with `s.mark[i] != 0`: the connected components
/// of their particle–particle contacts in the histories (either side's list), each
/// named by its lowest index in `s.group`, its members linked in index order from the
/// root through `s.next` (the multirate stepping's cluster arrays, free between steps).
fn contact_groups<R: Real, const C: usize>(s: &mut Store<'_, R, C>) {
    let n = s.len;
    for i in 0..n {
        s.group[i] = i as u32;
        s.next[i] = NONE;
        s.tail[i] = i as u32;
    }
    for i in 0..n {
        if s.mark[i] == 0 {
            continue;
        }
        for k in 0..s.contacts[i].len() {
            let key = s.contacts[i][k].key;
            let j = (key as u32) as usize;
            if key >> 32 == KIND_PARTICLE && j < n && s.mark[j] != 0 {
                multirate::union(s.group, i, j);
            }
        }
    }
    for i in 0..n {
        if s.mark[i] == 0 {
            continue;
        }
        let r = multirate::find(s.group, i);
        s.group[i] = r as u32;
        if r != i {
            let last = s.tail[r] as usize;
            s.next[last] = i as u32;
            s.tail[r] = i as u32;
        }
    }
}

/// Whether the contact group rooted at `r` ([`contact_groups`]) is held by friction as a
/// whole: its net fluid force at zero velocity, summed over the members, passes
/// [`holds`] against the members' summed buoyant weight, and some member touches
/// something. The contact forces between members cancel in the group's momentum
/// balance, so what holds the group is the friction under it; each member being calm
/// (no relative motion for `rest_time`) shows that the contacts inside hold too.
fn group_held<R: Real, const C: usize, F: FlowField<R>>(
    params: &DemParams<R>,
    s: &Store<'_, R, C>,
    flow: &F,
    r: usize,
) -> bool {
    let (mut fx, mut fy, mut wb) = (R::ZERO, R::ZERO, R::ZERO);
    let mut supported = false;
    let mut i = r as u32;
    while i != NONE {
        let p = i as usize;
        let (f, _) = fluid_force_at_rest(params, s, p, flow);
        fx += f.x;
        fy += f.y;
        wb -= f.z;
        supported |= !s.contacts[p].is_empty();
        i = s.next[p];
    }
    supported && holds(params, fx * fx + fy * fy, wb)
}

/// Whether some member of the group rooted at `r` carries [`FLAG_GROUP`].
fn group_depends<R: Real, const C: usize>(s: &Store<'_, R, C>, r: usize) -> bool {
    let mut i = r as u32;
    while i != NONE {
        if s.rest[i as usize] & FLAG_GROUP != 0 {
            return true;
        }
        i = s.next[i as usize];
    }
    false
}

/// Start of a fluid step: wakes every resting particle whose fluid force moved by more
/// than `rest_force_ratio × m g` since it was put to rest, or whose fluid is faster than
/// `rest_speed` and holds it neither on its own ([`held_by_friction`]) nor as a member of
/// its resting contact group held as a whole ([`group_held`]); then their resting
/// partners. Returns the number woken.
pub(super) fn wake_by_flow<R: Real, const C: usize, F: FlowField<R>>(
    params: &DemParams<R>,
    s: &mut Store<'_, R, C>,
    flow: &F,
    rest_on: bool,
    dt_fluid: R,
) -> u32 {
    let mut woke = 0;
    let mut any = s.wake_pending;
    s.wake_pending = false;
    let rs2 = params.rest_speed * params.rest_speed;
    let ratio = params.rest_force_ratio * params.gravity;
    let mut grouped = false;
    for i in 0..s.len {
        if s.state[i] != STATE_RESTING {
            continue;
        }
        // Resting switched off since: everything wakes.
        let (f, u2) = fluid_force_at_rest(params, s, i, flow);
        let wakes = !rest_on || {
            let df = f - v3(s.fref, i);
            let lim = ratio * s.mass[i];
            // Negated comparisons: a non-finite sample wakes.
            !(df.dot(&df) <= lim * lim)
        };
        if wakes {
            wake(s, i);
            woke += 1;
            any = true;
        } else if u2 < rs2 || held_by_friction(params, s, i, &f) {
            hold_drag(s, i, &f, dt_fluid);
        } else {
            // Its group decides, below.
            s.rest[i] |= FLAG_GROUP;
            grouped = true;
        }
    }
    if grouped {
        for i in 0..s.len {
            s.mark[i] = (s.state[i] == STATE_RESTING) as u32;
        }
        contact_groups(s);
        for r in 0..s.len {
            if s.mark[r] == 0 || s.group[r] != r as u32 || !group_depends(s, r) {
                continue;
            }
            let held = group_held(params, s, flow, r);
            let mut k = r as u32;
            while k != NONE {
                let p = k as usize;
                k = s.next[p];
                if s.rest[p] & FLAG_GROUP == 0 {
                    continue;
                }
                s.rest[p] &= !FLAG_GROUP;
                if held {
                    let (f, _) = fluid_force_at_rest(params, s, p, flow);
                    hold_drag(s, p, &f, dt_fluid);
                } else {
                    wake(s, p);
                    woke += 1;
                    any = true;
                }
            }
        }
    }
    if any {
        woke += propagate_wake(s);
    }
    woke
}

/// A held resting particle `i`'s drag at zero velocity (the horizontal part of its fluid
/// force `f`, N) acting on the fluid over the whole step `dt` (s), as an awake particle's
/// would (eq 4).
#[inline]
fn hold_drag<R: Real, const C: usize>(s: &mut Store<'_, R, C>, i: usize, f: &Vector3<R>, dt: R) {
    s.jdrag[3 * i] = f.x * dt;
    s.jdrag[3 * i + 1] = f.y * dt;
    s.jdrag[3 * i + 2] = R::ZERO;
}

/// Wakes every resting particle in contact (by the histories) with an awake one, to a
/// fixed point: a woken particle may have supported, or been supported by, the others.
pub(super) fn propagate_wake<R: Real, const C: usize>(s: &mut Store<'_, R, C>) -> u32 {
    let mut woke = 0;
    over_contacts_to_fixed_point(s, |s, i, j| {
        let (ri, rj) = (s.state[i] == STATE_RESTING, s.state[j] == STATE_RESTING);
        if ri != rj {
            wake(s, if ri { i } else { j });
            woke += 1;
        }
        ri != rj
    });
    woke
}

/// Calls `f(s, i, j)` for every particle–particle contact (i, j) in the histories, both
/// present, in index order, and repeats the sweep until a whole sweep returns no `true`.
/// Shared by the wake and rest decisions, so both walk the contacts the same way.
fn over_contacts_to_fixed_point<R: Real, const C: usize, F>(s: &mut Store<'_, R, C>, mut f: F)
where
    F: FnMut(&mut Store<'_, R, C>, usize, usize) -> bool,
{
    let n = s.len;
    loop {
        let mut changed = false;
        for i in 0..n {
            if s.state[i] == STATE_EXITED {
                continue;
            }
            for k in 0..s.contacts[i].len() {
                let key = s.contacts[i][k].key;
                if key >> 32 != KIND_PARTICLE {
                    continue;
                }
                let j = (key as u32) as usize;
                if j >= n || s.state[j] == STATE_EXITED {
                    continue;
                }
                changed |= f(s, i, j);
            }
        }
        if !changed {
            return;
        }
    }
}

/// Start of a sub-step (after the search is built): wakes every resting particle that an
/// awake one overlaps, then their resting partners. A resting particle outside the box of
/// the awake ones (grown by the radii) is not searched. Returns the number woken.
fn wake_by_contact<R: Real, const C: usize, S: PairSearch<R>>(
    s: &mut Store<'_, R, C>,
    search: &S,
) -> u32 {
    let n = s.len;
    let mut lo = [R::MAX; 3];
    let mut hi = [-R::MAX; 3];
    let mut r_aw = R::ZERO;
    let (mut any_awake, mut any_rest) = (false, false);
    for i in 0..n {
        match s.state[i] {
            STATE_EXITED => {}
            STATE_RESTING => any_rest = true,
            _ => {
                any_awake = true;
                r_aw = r_aw.max(s.radius[i]);
                for k in 0..3 {
                    lo[k] = lo[k].min(s.pos[3 * i + k]);
                    hi[k] = hi[k].max(s.pos[3 * i + k]);
                }
            }
        }
    }
    if !(any_awake && any_rest) {
        return 0;
    }
    let mut hits = 0u32;
    for i in 0..n {
        let st = s.state[i];
        if st == STATE_EXITED {
            continue;
        }
        let ri = s.radius[i];
        let i_rest = st == STATE_RESTING;
        if i_rest {
            let g = ri + r_aw;
            let outside = (0..3).any(|k| {
                let x = s.pos[3 * i + k];
                x + g < lo[k] || x - g > hi[k]
            });
            if outside {
                continue;
            }
        }
        let xi = v3(s.pos, i);
        let pos = &*s.pos;
        let radius = &*s.radius;
        let state = &*s.state;
        let rest = &mut *s.rest;
        search.candidates(i, |j| {
            if j >= n || j <= i || state[j] == STATE_EXITED {
                return;
            }
            if (state[j] == STATE_RESTING) == i_rest {
                return;
            }
            let d = xi - v3(pos, j);
            let rs = ri + radius[j];
            if d.dot(&d) < rs * rs {
                let k = if i_rest { i } else { j };
                if rest[k] & FLAG_WAKE == 0 {
                    rest[k] |= FLAG_WAKE;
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
            wake(s, i);
        }
    }
    hits + propagate_wake(s)
}

/// End of a sub-step: the calm time of every awake particle grows by `dt` if it touched
/// something, is dry or in fluid slower than `rest_speed`, is slower than
/// `VIBRATION × rest_speed`, and has moved less than `rest_speed × rest_time` since its
/// calm window began (the window start is kept in `fref` while awake); else the window
/// restarts. Returns whether some particle has been calm for `rest_time`.
fn calm_update<R: Real, const C: usize>(
    params: &DemParams<R>,
    s: &mut Store<'_, R, C>,
    dt: R,
) -> bool {
    let mut ready = false;
    for i in 0..s.len {
        ready |= calm_one(params, s, i, dt);
    }
    ready
}

/// [`calm_update`] for particle `i` alone; returns whether it has been calm for
/// `rest_time`.
pub(super) fn calm_one<R: Real, const C: usize>(
    params: &DemParams<R>,
    s: &mut Store<'_, R, C>,
    i: usize,
    dt: R,
) -> bool {
    let rs2 = params.rest_speed * params.rest_speed;
    let vib = R::from_f64(VIBRATION) * params.rest_speed;
    let reach = params.rest_speed * params.rest_time;
    if !awake(s.state[i]) {
        return false;
    }
    {
        let flags = s.rest[i];
        s.rest[i] = flags & !FLAG_TOUCHED;
        let v = v3(s.vel, i);
        let u = v3(s.uflow, i);
        let x = v3(s.pos, i);
        // In moving mud a particle may be calm too (held on the bed); whether the fluid
        // force leaves it safely inside the friction limit is decided in `put_to_rest`.
        let _ = (u, rs2);
        let calm = flags & FLAG_TOUCHED != 0 && v.dot(&v) < vib * vib;
        if !calm {
            s.calm_t[i] = R::ZERO;
            return false;
        }
        if s.calm_t[i] == R::ZERO {
            set3(s.fref, i, &x);
        }
        let d = x - v3(s.fref, i);
        if d.dot(&d) < reach * reach {
            s.calm_t[i] += dt;
        } else {
            // Drifting: a new window from here.
            set3(s.fref, i, &x);
            s.calm_t[i] = dt;
        }
        s.calm_t[i] >= params.rest_time
    }
}

/// End of a fluid step: puts to rest every particle calm for `rest_time` whose particle
/// partners in contact are all resting or put to rest with it (fixed point), and that the
/// fluid leaves held: on its own ([`held_by_friction`], or slower than `rest_speed`), or
/// as a member of its contact group of resting and candidate particles held as a whole
/// ([`group_held`]): a calm pile in moving mud whose upstream boulders the drag alone
/// would push past their own friction, while the pile as a whole is held by the friction
/// under it.
pub(super) fn put_to_rest<R: Real, const C: usize, F: FlowField<R>>(
    params: &DemParams<R>,
    s: &mut Store<'_, R, C>,
    flow: &F,
) {
    let n = s.len;
    let mut any = false;
    let rs2 = params.rest_speed * params.rest_speed;
    for i in 0..n {
        if awake(s.state[i]) && s.calm_t[i] >= params.rest_time {
            let (f, u2) = fluid_force_at_rest(params, s, i, flow);
            s.rest[i] |= if u2 < rs2 || held_by_friction(params, s, i, &f) {
                FLAG_CAND
            } else {
                FLAG_CAND | FLAG_GROUP
            };
            any = true;
        }
    }
    if !any {
        return;
    }
    let ok =
        |s: &Store<'_, R, C>, i: usize| s.state[i] == STATE_RESTING || s.rest[i] & FLAG_CAND != 0;
    let drop = FLAG_CAND | FLAG_GROUP;
    loop {
        over_contacts_to_fixed_point(s, |s, i, j| {
            let (oi, oj) = (ok(s, i), ok(s, j));
            let mut changed = false;
            if s.rest[i] & FLAG_CAND != 0 && !oj {
                s.rest[i] &= !drop;
                changed = true;
            }
            if s.rest[j] & FLAG_CAND != 0 && !oi {
                s.rest[j] &= !drop;
                changed = true;
            }
            changed
        });
        if !(0..n).any(|i| s.rest[i] & FLAG_GROUP != 0) {
            break;
        }
        for i in 0..n {
            s.mark[i] = ok(s, i) as u32;
        }
        contact_groups(s);
        let mut changed = false;
        for r in 0..n {
            if s.mark[r] == 0 || s.group[r] != r as u32 || !group_depends(s, r) {
                continue;
            }
            if group_held(params, s, flow, r) {
                continue;
            }
            // Not held as a whole: the members that needed the group stay awake (their
            // partners follow in the next fixed point).
            let mut k = r as u32;
            while k != NONE {
                let p = k as usize;
                if s.rest[p] & FLAG_GROUP != 0 {
                    s.rest[p] &= !drop;
                    changed = true;
                }
                k = s.next[p];
            }
        }
        if !changed {
            break;
        }
    }
    for i in 0..n {
        if s.rest[i] & FLAG_CAND == 0 {
            continue;
        }
        s.rest[i] = 0;
        s.state[i] = STATE_RESTING;
        for k in 0..3 {
            s.vel[3 * i + k] = R::ZERO;
        }
        let (f, _) = fluid_force_at_rest(params, s, i, flow);
        set3(s.fref, i, &f);
    }
}
