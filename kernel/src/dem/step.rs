//! The sub-cycled DEM step (methods §5): body forces (eqs 13-15), contacts (eqs 16-21),
//! semi-implicit Euler with trapezoidal drag, location, and the drag-impulse accumulation.

use super::forces::{self, norm, NormalModel};
use super::geometry;
use super::{add3, set3, v3};
use super::{
    Contact, DemParams, DemStepReport, Derived, FlowField, Locate, PairSearch, ParticleView,
    Stiffness, Store, Terrain, KIND_BED, KIND_PARTICLE, KIND_WALL, STATE_DEPOSITED, STATE_EXITED,
    STATE_MOVING,
};
use crate::error::{Error, Result};
use crate::real::Real;
use nalgebra::Vector3;

/// `factor × t_c` for the lightest pair.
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
    Some(params.substep_factor * t_c)
}

/// One contact found for particle `i` in a sub-step.
#[derive(Copy, Clone, Debug)]
struct Cand<R: Real> {
    key: u64,
    /// Unit normal pointing towards particle `i`.
    normal: Vector3<R>,
    overlap: R,
    /// The other particle, for a particle–particle contact.
    other: Option<usize>,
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
    dt_fluid: R,
    t: R,
    search: &mut S,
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
    for i in 0..n {
        for k in 0..3 {
            s.jdrag[3 * i + k] = R::ZERO;
            s.dpos[3 * i + k] = s.pos[3 * i + k];
        }
        s.delem[i] = s.elem[i];
    }
    let mut rep = DemStepReport {
        substeps: 0,
        dt_min: R::MAX,
        dt_max: R::ZERO,
        exited: 0,
        contacts: 0,
        max_overlap_ratio: R::ZERO,
    };
    let Some(dt_c) = contact_dt(params, derived, s) else {
        rep.dt_min = R::ZERO;
        return Ok(rep);
    };
    let mut remaining = dt_fluid;
    let mut elapsed = R::ZERO;
    while remaining > R::ZERO {
        if rep.substeps >= params.max_substeps {
            return Err(Error::Unstable {
                what: "DEM sub-steps exceed max_substeps",
                index: 0,
                t: (t + elapsed).to_f64(),
            });
        }
        // 1. Body forces (eqs 13-15) and the drag relaxation limit.
        let tau = body_forces(params, s, flow);
        let mut dt_lim = dt_c;
        if let Some(tau) = tau {
            dt_lim = dt_lim.min(params.substep_factor * tau);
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
        search.build(&ParticleView {
            position: &s.pos[..3 * n],
            radius: &s.radius[..n],
            active: &s.state[..n],
            len: n,
        })?;
        let (ncontacts, ovl) = contact_forces(params, derived, s, terrain, search, dt)?;
        rep.contacts = rep.contacts.max(ncontacts);
        rep.max_overlap_ratio = rep.max_overlap_ratio.max(ovl);
        // 3. Integration and location.
        elapsed += dt;
        rep.exited += integrate(s, terrain, dt, t + elapsed)?;
        remaining = if nsteps <= 1 { R::ZERO } else { remaining - dt };
        rep.substeps += 1;
        rep.dt_min = rep.dt_min.min(dt);
        rep.dt_max = rep.dt_max.max(dt);
    }
    if rep.substeps == 0 {
        rep.dt_min = R::ZERO;
    }
    // Deposited: slow and touching the bed.
    for i in 0..n {
        if s.state[i] == STATE_EXITED {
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
    Ok(rep)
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
        s.force[3 * i] = R::ZERO;
        s.force[3 * i + 1] = R::ZERO;
        s.force[3 * i + 2] = R::ZERO;
        s.dcoef[i] = R::ZERO;
        if s.state[i] == STATE_EXITED {
            continue;
        }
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
                let tau = m / dc.slope;
                tau_min = Some(match tau_min {
                    Some(t0) => t0.min(tau),
                    None => tau,
                });
            }
        }
    }
    tau_min
}

/// Normal stiffness and damping of a contact with reduced mass `m_star`.
#[inline]
fn normal_model<R: Real>(params: &DemParams<R>, derived: &Derived<R>, m_star: R) -> NormalModel<R> {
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
/// particles `j > i` sorted by `j`. Returns the number of contacts and the largest
/// overlap over the smaller diameter.
fn contact_forces<R: Real, const C: usize, T: Terrain<R>, S: PairSearch<R>>(
    params: &DemParams<R>,
    derived: &Derived<R>,
    s: &mut Store<'_, R, C>,
    terrain: &T,
    search: &S,
    dt: R,
) -> Result<(u32, R)> {
    let n = s.len;
    let mut count: u32 = 0;
    let mut max_ovl = R::ZERO;
    for i in 0..n {
        if s.state[i] == STATE_EXITED {
            continue;
        }
        let xi_pos = v3(s.pos, i);
        let ri = s.radius[i];
        let mut cands: heapless::Vec<Cand<R>, C> = heapless::Vec::new();
        let mut full = false;
        // Bed triangles.
        let mut bed: BedCands<R, C> = heapless::Vec::new();
        terrain.for_each_bed_triangle(s.elem[i], xi_pos.x, xi_pos.y, ri, |id, tri| {
            if let Some(hit) = geometry::bed_contact(id, &xi_pos, ri, &tri) {
                if bed.push((hit, tri)).is_err() {
                    full = true;
                }
            }
        });
        for (a, (hit, _)) in bed.iter().enumerate() {
            let shadowed = bed
                .iter()
                .enumerate()
                .any(|(b, (o, tri))| a != b && geometry::is_shadowed(hit, o.id, o.dist, tri));
            if shadowed {
                continue;
            }
            let c = Cand {
                key: (KIND_BED << 32) | hit.id as u64,
                normal: hit.normal,
                overlap: hit.overlap,
                other: None,
            };
            if cands.push(c).is_err() {
                full = true;
            }
        }
        // Walls.
        terrain.for_each_wall(s.elem[i], xi_pos.x, xi_pos.y, ri, |id, a, b| {
            if let Some((normal, overlap)) = geometry::wall_contact(&xi_pos, ri, a, b) {
                let c = Cand {
                    key: (KIND_WALL << 32) | id as u64,
                    normal,
                    overlap,
                    other: None,
                };
                if cands.push(c).is_err() {
                    full = true;
                }
            }
        });
        // Particles j > i, in index order.
        let first_pair = cands.len();
        {
            let pos = &*s.pos;
            let radius = &*s.radius;
            let state = &*s.state;
            search.candidates(i, |j| {
                if j >= n || j <= i || state[j] == STATE_EXITED {
                    return;
                }
                let d = xi_pos - v3(pos, j);
                let rs = ri + radius[j];
                let d2 = d.dot(&d);
                if d2 >= rs * rs {
                    return;
                }
                let dist = d2.sqrt();
                let normal = if dist > R::ZERO {
                    d / dist
                } else {
                    Vector3::new(R::ZERO, R::ZERO, R::ONE)
                };
                let c = Cand {
                    key: (KIND_PARTICLE << 32) | j as u64,
                    normal,
                    overlap: rs - dist,
                    other: Some(j),
                };
                if cands.push(c).is_err() {
                    full = true;
                }
            });
        }
        if full {
            return Err(Error::TooManyContacts {
                particle: i,
                capacity: C,
            });
        }
        // Insertion sort of the pair contacts by partner index.
        for a in first_pair + 1..cands.len() {
            let mut b = a;
            while b > first_pair && cands[b - 1].key > cands[b].key {
                cands.swap(b - 1, b);
                b -= 1;
            }
        }
        if cands.is_empty() && s.contacts[i].is_empty() {
            continue;
        }
        // History: match by key, let a new bed contact inherit an ended bed contact's ξ
        // (a particle sliding across a triangle edge keeps its spring), else start at 0.
        let old = &s.contacts[i];
        let mut used = [false; C];
        let mut hist: heapless::Vec<Contact<R>, C> = heapless::Vec::new();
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
        // Forces.
        let vi = v3(s.vel, i);
        let mi = s.mass[i];
        for (h, c) in hist.iter_mut().zip(cands.iter()) {
            let (v_rel, m_star, mu, dmin) = match c.other {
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
            let model = normal_model(params, derived, m_star);
            // Overlap rate for the dashpot, limited to `δ/Δt`: a contact that began during
            // the last sub-step (or ends during this one) was active for only part of it,
            // and a full-step dashpot impulse there is an erratic error in e (e = 0.2 at
            // Δt = t_c/20: 3.6 % without the limit, 1.7 % with it; tests/dem_impact.rs).
            let lim = c.overlap / dt;
            let rate = (-v_rel.dot(&c.normal)).clamp_to(-lim, lim);
            let (f_nc, f_n) = forces::normal_force(&model, c.overlap, rate);
            let mut xi = Vector3::new(h.xi[0], h.xi[1], h.xi[2]);
            let f_t = forces::tangential_force(
                &mut xi,
                &v_rel,
                &c.normal,
                dt,
                params.kt_ratio * model.k_n,
                params.ct_ratio * model.c_n,
                mu * f_nc,
            );
            h.xi = [xi.x, xi.y, xi.z];
            let f = c.normal * f_n + f_t;
            add3(s.force, i, &f);
            if let Some(j) = c.other {
                add3(s.force, j, &(-f));
            }
            max_ovl = max_ovl.max(c.overlap / dmin);
        }
        count += cands.len() as u32;
        // Copy only the live entries (assigning the whole list would copy its capacity).
        let list = &mut s.contacts[i];
        list.clear();
        // Same capacity: cannot fail.
        let _ = list.extend_from_slice(&hist);
    }
    Ok((count, max_ovl))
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
        if s.state[i] == STATE_EXITED {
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
