//! The flux-corrected transport scheme ([`FluidScheme::Fct`](super::FluidScheme)): the
//! low-order scheme of each stage is the bound-preserving predictor, and the difference
//! between the consistent-mass Galerkin stage and it is added back edge by edge through a
//! Zalesak limiter with local bounds (docs/numerics.md §1.11; Boris & Book 1973, Zalesak
//! 1979 J. Comput. Phys. 31, Löhner, Morgan, Peraire & Vahdati 1987 Int. J. Numer. Meth.
//! Fluids 7, Kuzmin 2009 J. Comput. Phys. 228).
//!
//! # Antidiffusive fluxes
//! Stage k of the low-order scheme is `M_L U^L = M̃ Uⁿ − α_k Δt R(U^(k−1))` with
//! `M̃ − M_L = (1−e)(M_C − M_L)` acting on ηⁿ (the lumping transfers). The consistent-mass
//! Galerkin stage it approximates is `M_C U^(k) = M_C Uⁿ − α_k Δt R(U^(k−1))`. With the
//! element mass entries `m_ij = A/12` (i ≠ j) and ΔU^(k) = U^(k) − Uⁿ taken from the
//! low-order predictor of the same stage, `Δη_i = (M_L,i)^{-1} Σ (limited low-order gains of i)`
//! (the linearised FCT of Kuzmin 2009: the time derivative from the low-order solution),
//! the two differ, per element and pair (i, j), by the volume
//!
//! ```text
//! f_ij = T^lump_ij + m_ij (Δη_i − Δη_j)      into i from j, f_ji = −f_ij        (1)
//! ```
//!
//! where `T^lump_ij` is the low-order lumping transfer from i to j, `(1−e) m_ij (ηⁿ_i − ηⁿ_j)`
//! as the low-order scheme built it (blocked out of dry nodes, swept-limited in the donor
//! form). Both terms are differences of η, so f vanishes identically for a lake at rest
//! (η constant on the wet nodes, every lumping transfer blocked at a dry node, Δη = 0),
//! whatever the islands.
//!
//! # Limiter (Zalesak 1979)
//! Local bounds per node from the start of the step, over the node and its neighbours j
//! (with the stage predictor η^L in the bounds too, the excursions of the four stages
//! compounded: docs/numerics.md §1.11):
//!
//! ```text
//! η^max_i = max_j ηⁿ_j,   η^min_i = max(min_j ηⁿ_j, z_b,i)                             (2)
//! Q^±_i = M_L,i (η^max/min_i − η^L_i),   P^±_i = Σ_e,j max/min(f_ij, 0)                (3)
//! R^±_i = min(1, Q^±_i / P^±_i)  (1 where P^±_i = 0)                                    (4)
//! α_ij = min(R^+_i, R^−_j) if f_ij > 0, min(R^−_i, R^+_j) otherwise                     (5)
//! ```
//!
//! and i gains `α_ij f_ij`, j loses it. Then `η_i = η^L_i + Σ α_ij f_ij / M_L,i` lies in
//! [η^min_i, η^max_i] where η^L_i does (and is never pushed further out where it does
//! not): a discrete maximum principle for η relative to the local bounds; and
//! the lower bound z_b,i in (2) keeps H ≥ 0 where the bed rises above the neighbours' η.
//! Mass is exact: each corrected volume leaves one node and enters the other.
//!
//! The lower bound z_b,i enters (3) as the low-order volume itself,
//! `Q^−_i = max(M_L,i (min_j ηⁿ_j − η^L_i), −M_L,i H^L_i)`: written as
//! `M_L,i (z_b,i − η^L_i)` it is a difference of two nearly equal numbers on a thin film
//! (z_b ~ 0.1 m, H ~ 1e-6 m), whose round-off let the limited outflow exceed the volume
//! and the clip of H at 0 create volume (2.6e-12 of a 1e-6 m film in 100 steps).
//!
//! # Wetting
//! Only the low-order stage wets a node: an antidiffusive flux that adds volume to node i
//! is scaled by a weight of the node's low-order depth H^L_i = Hⁿ_i + Δη_i before the
//! limiter, 0 where the low-order stage leaves the node dry and 1 from the thin depth
//! `THIN_FACTOR · h_min` on (below which (8) does not trust a velocity either),
//!
//! ```text
//! f_ij ← w_i f_ij  where f_ij > 0,   w_i = clamp((H^L_i − h_min) / (THIN_FACTOR h_min − h_min), 0, 1)   (9)
//! ```
//!
//! Without it, a film stranded on a dry slope is not drained. The Galerkin transfers of
//! an isolated wet node cancel, because ∫∇N_i = 0 over its support. So the lumping
//! transfer is what moves the film downhill, and (1) takes that transfer back, while
//! gravity keeps accelerating the film's momentum. On Thacker's planar oscillation (N = 50,
//! three stages, Cr 1, e = 0.4) such films reached 8 m/s against the exact 0.7 m/s, the
//! step fell to a third and the L1 after one period was 0.156 (graph form) and 0.207
//! (central form). With (9) they are 2.0e-2 and 2.4e-2, against 0.11 for the low-order
//! scheme. The weight is continuous in H^L: a switch at a threshold turned round-off
//! into different active sets under renumbering (docs/numerics.md §1.11, "Wetting").
//!
//! # What is switched off
//! - elements whose three nodes the yield stress arrested (no antidiffusion across an
//!   arrested element: the exact Bingham arrest of the low-order scheme is kept);
//! - nodes with a boundary exchange (inflow, outflow, stage, critical and rated outflow):
//!   R^± = 0 there, so their volume is the low-order one and the outflow limiter of the
//!   stage still bounds what leaves.
//!
//! # Momentum
//! The corrected volume is a transfer like the others and carries momentum by the form's
//! [`MomentumTransfer::carried`] rule in the central form (the mean stage velocity of
//! the pair), which takes back exactly the momentum the lumping transfer diffused. In the
//! donor form it carries the low-order stage velocity of its donor,
//!
//! ```text
//! u^L_d = q^L_d / H^L_d  (desingularised),   H^L = Hⁿ + Δη,  q^L = qⁿ + (momentum gains)/M_L   (8)
//! ```
//!
//! where the donor d (the node the corrected volume leaves) is deeper than
//! `THIN_FACTOR · h_min` in the low-order stage, else the donor's uⁿ. A donor then keeps
//! its low-order velocity exactly whatever volume leaves it, and a receiver's velocity is
//! a convex combination of its own and its (not thin) donors' low-order velocities: the
//! correction adds no velocity extremum. With the donor's uⁿ instead (the donor form's rule for
//! its own transfers), a node the correction nearly emptied kept the momentum of the
//! low-order stage on a small depth: 160 m/s behind a receding 30 m/s layer at 4 cm
//! depth. (In the central form the same rule raised the dam-break L1 by 20 %, on the
//! smooth part of the fan by 25 %, 81,920 triangles, so the central form keeps its own.)

// Structure-of-arrays loops index several arrays by the same node or element number.
#![allow(clippy::needless_range_loop)]

use super::boundary::{exchanges_open_state, kind, ROLE_INFLOW, ROLE_OUTFLOW};
use super::fct_momentum_synchronized::Synchronized;
use super::momentum::MomentumTransfer;
use super::{desing, Fluid, MomentumForm, THIN_FACTOR};
use crate::real::Real;

/// What the momentum of a corrected volume is built from, (8): the low-order stage's
/// depth H^L = Hⁿ + Δη and velocity (u^L, v^L) per node, the thin depth, and the stage
/// and start velocities of the form's own rule.
#[derive(Copy, Clone)]
pub(super) struct Carrier<'s, R> {
    pub h0: &'s [R],
    pub deta: &'s [R],
    pub low: (&'s [R], &'s [R]),
    pub thin: R,
    pub donor_form: bool,
    pub u: (&'s [R], &'s [R]),
    pub un: (&'s [R], &'s [R]),
}

/// The momentum a corrected volume `tp` from `ni` to `nj` (< 0: from `nj` to `ni`)
/// carries, (8): in the donor form `tp` times the low-order stage velocity of its donor
/// where the donor is deeper than the thin depth in the low-order stage, else the
/// form's rule ([`MomentumTransfer::carried`]); `None` in the velocity form.
#[inline(always)]
pub(super) fn corrected_momentum<M: MomentumTransfer, R: Real>(
    tp: R,
    ni: usize,
    nj: usize,
    c: &Carrier<'_, R>,
) -> Option<(R, R)> {
    if M::VELOCITY {
        return None;
    }
    let d = if tp > R::ZERO { ni } else { nj };
    if c.donor_form && c.h0[d] + c.deta[d] > c.thin {
        Some((tp * c.low.0[d], tp * c.low.1[d]))
    } else {
        M::carried(tp, ni, nj, c.u, c.un)
    }
}

/// The antidiffusive flux `f` (1) into a node of low-order depth `hl_i`, m, from one of
/// `hl_j`, scaled by the wetting weight (9) of the node it would add volume to: 0 up to
/// `h_min`, 1 from `thin` (`THIN_FACTOR · h_min`) on, linear between.
#[inline(always)]
fn wetting_weighted<R: Real>(f: R, hl_i: R, hl_j: R, h_min: R, thin: R) -> R {
    let receiver = if f > R::ZERO { hl_i } else { hl_j };
    if receiver >= thin {
        f
    } else if receiver > h_min {
        f * ((receiver - h_min) / (thin - h_min))
    } else {
        R::ZERO
    }
}

/// The pair factor α_ij (5) of the antidiffusive flux `f` into `ni` from `nj`, from the
/// ratios R^+ (`rp`) and R^− (`rm`) of (4).
#[inline(always)]
pub(super) fn volume_pair_factor<R: Real>(f: R, ni: usize, nj: usize, rp: &[R], rm: &[R]) -> R {
    if f > R::ZERO {
        rp[ni].min(rm[nj])
    } else {
        rm[ni].min(rp[nj])
    }
}

/// Whether a node of role `role` exchanges volume through the boundary (no antidiffusion).
#[inline]
fn boundary_exchange(role: u32) -> bool {
    let code = kind(role);
    code == ROLE_OUTFLOW || code == ROLE_INFLOW || exchanges_open_state(code)
}

impl<R: Real> Fluid<'_, R> {
    /// The inputs of [`corrected_momentum`] in the current stage.
    #[inline(always)]
    pub(super) fn carrier(&self) -> Carrier<'_, R> {
        Carrier {
            h0: &*self.h0,
            deta: &*self.fct_deta,
            low: (&*self.fct_ul, &*self.fct_vl),
            thin: R::from_f64(THIN_FACTOR) * self.p.h_min,
            donor_form: self.p.momentum == MomentumForm::ConservativeDonor,
            u: (&*self.ux, &*self.uy),
            un: (&*self.ux0, &*self.uy0),
        }
    }

    /// Flux correction of a stage, between the scatter of the low-order transfers (the
    /// gains in `dm`, `dqx`, `dqy`) and the node pass: builds the antidiffusive fluxes (1)
    /// into `tr` (free after the scatter), limits them by (2)-(5) and adds the limited
    /// volumes and the momentum they carry to the gains. Over the first `na` active
    /// elements. Uses the seven FCT node arrays as scratch.
    ///
    /// The bounds (2) depend on ηⁿ only: they are built in the `first` stage of the step
    /// and kept for the others, unless the momentum correction uses their arrays as
    /// scratch.
    #[inline]
    pub(super) fn antidiffusion<M: MomentumTransfer>(&mut self, na: usize, first: bool) {
        let sync = self.synchronized::<M>();
        self.fct_fluxes::<M>(na, first || self.p.fct_momentum || sync);
        self.fct_ratios();
        if sync {
            self.synchronized_begin::<M>();
            self.fct_apply::<M, true>(na);
            self.synchronized_end::<M>(na);
        } else {
            self.fct_apply::<M, false>(na);
        }
        if self.p.fct_momentum {
            self.momentum_antidiffusion::<M>(na);
        }
    }

    /// Bounds (2) per node from ηⁿ (where `bounds`; else those of an earlier stage are
    /// kept), the low-order rise Δη_i of each node, and the antidiffusive fluxes (1) with
    /// their sums P^± (3).
    #[inline]
    fn fct_fluxes<M: MomentumTransfer>(&mut self, na: usize, bounds: bool) {
        let mesh = self.mesh;
        let (tri, zb, ml) = (mesh.triangles(), mesh.zb(), mesh.lumped_area());
        let has_yield = self.has_yield;
        let (h0, ux0, uy0, dm, lump, active, geom) = (
            &*self.h0,
            &*self.ux0,
            &*self.uy0,
            &*self.dm,
            &*self.lump,
            &*self.active,
            &*self.fct_elem,
        );
        let (emax, emin, pp, pm, deta, trs) = (
            &mut *self.fct_max,
            &mut *self.fct_min,
            &mut *self.fct_pp,
            &mut *self.fct_pm,
            &mut *self.fct_deta,
            &mut *self.tr,
        );
        let (dqx, dqy, hmin) = (&*self.dqx, &*self.dqy, self.p.h_min);
        let thin = R::from_f64(THIN_FACTOR) * hmin;
        // Only the donor form's corrected volumes carry u^L (8).
        let donor = !M::VELOCITY && self.p.momentum == MomentumForm::ConservativeDonor;
        let (ul, vl) = (&mut *self.fct_ul, &mut *self.fct_vl);
        for i in 0..mesh.nodes() {
            if bounds {
                let en = zb[i] + h0[i];
                emax[i] = en;
                emin[i] = en;
            }
            pp[i] = R::ZERO;
            pm[i] = R::ZERO;
            deta[i] = dm[i] / ml[i];
            if donor {
                // (8): the low-order stage velocity, desingularised as the node pass does.
                let hl = h0[i] + deta[i];
                ul[i] = desing(M::start_value(h0[i], ux0[i]) + dqx[i] / ml[i], hl, hmin);
                vl[i] = desing(M::start_value(h0[i], uy0[i]) + dqy[i] / ml[i], hl, hmin);
            }
        }
        for ai in 0..na {
            let e = active[ai] as usize;
            let v = [
                tri[3 * e] as usize,
                tri[3 * e + 1] as usize,
                tri[3 * e + 2] as usize,
            ];
            if has_yield && (0..3).all(|j| M::at_rest(h0[v[j]], ux0[v[j]], uy0[v[j]])) {
                trs[3 * e] = R::ZERO;
                trs[3 * e + 1] = R::ZERO;
                trs[3 * e + 2] = R::ZERO;
                continue;
            }
            let d = [deta[v[0]], deta[v[1]], deta[v[2]]];
            if bounds {
                let en = [
                    zb[v[0]] + h0[v[0]],
                    zb[v[1]] + h0[v[1]],
                    zb[v[2]] + h0[v[2]],
                ];
                let (ehi, elo) = (en[0].max(en[1]).max(en[2]), en[0].min(en[1]).min(en[2]));
                for &n in &v {
                    emax[n] = emax[n].max(ehi);
                    emin[n] = emin[n].min(elo);
                }
            }
            // A/12, kept from the construction.
            let mij = geom[2 * e + 1];
            for p in 0..3 {
                let (i, j) = (p, (p + 1) % 3);
                let (ni, nj) = (v[i], v[j]);
                // (1): into i from j.
                let f = wetting_weighted(
                    lump[3 * e + p] + mij * (d[i] - d[j]),
                    h0[ni] + d[i],
                    h0[nj] + d[j],
                    hmin,
                    thin,
                );
                if f > R::ZERO {
                    pp[ni] += f;
                    pm[nj] -= f;
                } else {
                    pm[ni] += f;
                    pp[nj] -= f;
                }
                trs[3 * e + p] = f;
            }
        }
    }

    /// The nodal ratios (4) from the bounds (2), in place of P^± (`fct_pp` ← R^+,
    /// `fct_pm` ← R^−); 0 at nodes with a boundary exchange.
    #[inline]
    fn fct_ratios(&mut self) {
        let mesh = self.mesh;
        let (zb, ml) = (mesh.zb(), mesh.lumped_area());
        let role = self.bnd.role;
        let (h0, deta, dm) = (&*self.h0, &*self.fct_deta, &*self.dm);
        let (emax, emin, pp, pm) = (
            &*self.fct_max,
            &*self.fct_min,
            &mut *self.fct_pp,
            &mut *self.fct_pm,
        );
        for i in 0..mesh.nodes() {
            if boundary_exchange(role[i]) {
                pp[i] = R::ZERO;
                pm[i] = R::ZERO;
                continue;
            }
            let el = zb[i] + h0[i] + deta[i];
            let qp = (ml[i] * (emax[i] - el)).max(R::ZERO);
            // The lower bound z_b,i of (2) as the low-order volume M_L,i H^L_i itself: as
            // z_b,i − η^L_i it is a difference of two nearly equal numbers on a thin film,
            // whose round-off drove H below 0 (and the clip to 0 made volume).
            let qm = (ml[i] * (emin[i] - el))
                .max(-(ml[i] * h0[i] + dm[i]))
                .min(R::ZERO);
            pp[i] = if pp[i] > qp { qp / pp[i] } else { R::ONE };
            pm[i] = if pm[i] < qm { qm / pm[i] } else { R::ONE };
        }
    }

    /// The limited fluxes (5) added to the stage's gains, with the momentum each carries;
    /// with `SYNC`, also the momentum differences of `fct_momentum_synchronized.rs` at
    /// the same factors.
    #[inline]
    fn fct_apply<M: MomentumTransfer, const SYNC: bool>(&mut self, na: usize) {
        let tri = self.mesh.triangles();
        let (rp, rm, trs, active) = (&*self.fct_pp, &*self.fct_pm, &*self.tr, &*self.active);
        let carrier = Carrier {
            h0: &*self.h0,
            deta: &*self.fct_deta,
            low: (&*self.fct_ul, &*self.fct_vl),
            thin: R::from_f64(THIN_FACTOR) * self.p.h_min,
            donor_form: self.p.momentum == MomentumForm::ConservativeDonor,
            u: (&*self.ux, &*self.uy),
            un: (&*self.ux0, &*self.uy0),
        };
        let (dm, dqx, dqy) = (&mut *self.dm, &mut *self.dqx, &mut *self.dqy);
        let adv = &mut *self.fct_adv;
        let advective = !adv.is_empty();
        let mut sync = Synchronized::new(
            [&mut *self.fct_umax, &mut *self.fct_umin],
            [
                &mut *self.fct_max,
                &mut *self.fct_min,
                &mut *self.fct_vmax,
                &mut *self.fct_vmin,
            ],
            &*self.fct_elem,
        );
        for ai in 0..na {
            let e = active[ai] as usize;
            let v = [
                tri[3 * e] as usize,
                tri[3 * e + 1] as usize,
                tri[3 * e + 2] as usize,
            ];
            if SYNC {
                sync.element::<M>(v, &carrier);
            }
            for p in 0..3 {
                let (ni, nj) = (v[p], v[(p + 1) % 3]);
                let f = trs[3 * e + p];
                let a = volume_pair_factor(f, ni, nj, rp, rm);
                // As a transfer from i to j.
                let tp = -(a * f);
                if tp == R::ZERO {
                    continue;
                }
                dm[ni] -= tp;
                dm[nj] += tp;
                if let Some((fx, fy)) = corrected_momentum::<M, R>(tp, ni, nj, &carrier) {
                    dqx[ni] -= fx;
                    dqx[nj] += fx;
                    dqy[ni] -= fy;
                    dqy[nj] += fy;
                    if advective {
                        // (12) of `fct_momentum.rs`: central minus the donor's u^L (8).
                        let half = R::from_f64(0.5);
                        let (u, w) = carrier.u;
                        adv[6 * e + 2 * p] += tp * half * (u[ni] + u[nj]) - fx;
                        adv[6 * e + 2 * p + 1] += tp * half * (w[ni] + w[nj]) - fy;
                    }
                }
                if SYNC {
                    sync.pair::<M>(a, (e, p), (ni, nj), &carrier);
                }
            }
        }
    }
}
