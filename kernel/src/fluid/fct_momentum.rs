//! The momentum correction of the flux-corrected scheme
//! ([`FluidParams::fct_momentum`](super::FluidParams)): after the volumes of a stage are
//! corrected (`fct.rs`), the consistent-mass difference of q is added back edge by edge
//! through a limiter that keeps each component of the nodal velocity u = q/H within the
//! local bounds of uⁿ (docs/numerics.md §1.11; Kuzmin, Löhner & Turek 2012,
//! "Flux-Corrected Transport", ch. 6 on systems: limiting of the derived quantities;
//! Guermond, Nazarov, Popov & Tomas 2018 SIAM J. Sci. Comput. 40(5): bounds on the
//! specific quantities, the velocity, given the limited mass).
//!
//! # Antidiffusive momentum flux
//! The low-order stage is `M_L q^L = M_L qⁿ − α_k Δt R_q + (momentum of the lumping
//! transfers)`, the consistent-mass stage `M_C q = M_C qⁿ − α_k Δt R_q`. Their difference
//! per element and pair (i, j), into i from j, is the momentum of the lumping transfer plus
//! `m_ij (Δq_i − Δq_j)`. The volume correction (1) of `fct.rs` already moves, at its
//! limited ratio α_ij, the lumping transfer and `m_ij (ΔH_i − ΔH_j)` with the momentum
//! the form carries on a transfer (central stage velocity ū_ij, or the donor's uⁿ).
//! What is left of the consistent-mass stage is
//!
//! ```text
//! g_ij = m_ij (Δq_i − Δq_j) − C(m_ij (ΔH_i − ΔH_j))      into i from j, g_ji = −g_ij   (6)
//! ```
//!
//! with `C(V)` the momentum the form carries on a volume V into i, and ΔH, Δq both
//! the stage's increments after the volume correction (`Δ = gain / M_L,i`): the two terms
//! of (6) come from one state, so g vanishes wherever q = ū H moves as a whole (and
//! identically for a lake at rest: Δq = ΔH = 0).
//!
//! # The donor form's advection
//! In the donor form ([`MomentumForm::ConservativeDonor`](super::MomentumForm)) the
//! low-order transfers carry the source's uⁿ and the corrected volumes the source's
//! low-order stage velocity u^L (`fct.rs` (8)): first-order upwinding of q ⊗ u, the
//! form's bound on the velocity. The high-order stage carries every transfer at the
//! central face velocity ū_ij = (u_i + u_j)/2 of the stage, so the correction adds, per
//! pair, the difference
//!
//! ```text
//! a_ij = T_ij (ū_ij − uⁿ_d) + V_ij (ū_ij − u^L_d)      from i to j, a_ji = −a_ij     (12)
//! ```
//!
//! with T_ij the limited low-order transfer and V_ij the corrected volume of the stage
//! from i to j, and d the source of each: g_ij of (6) becomes g_ij − (1 − θ_e) a_ij, with
//! θ_e ∈ [0, 1] the bore sensor of the element (`bore_sensor.rs`, from uⁿ and Hⁿ: 1 where
//! the velocity jumps by a few per cent of the wave speed across the element, O(h²) on
//! smooth flow). Being limited by (7), the central advection comes back where it keeps
//! each velocity within the bounds of uⁿ around it, and the donor's upwinding stays where
//! it would not (fronts, receding films, the shoreline). At a bore it stays whatever the
//! bounds: the velocity bounds do not bound the energy, and the central advection of a
//! bore, within them, grew the energy of a fast layer reflected from a wall by 2.5e-4 of
//! its total in one step (docs/numerics.md §1.11). The other forms carry ū already: a = 0.
//!
//! # Limiter
//! With `H̃_i = Hⁿ_i + ΔH_i` (the corrected depth) and `q̃_i = qⁿ_i + Δq_i` per component,
//! the bounds of the velocity, over the node and its neighbours,
//!
//! ```text
//! u^max_i = max_j uⁿ_j,  u^min_i = min_j uⁿ_j                                        (7)
//! Q^±_i = M_L,i (u^max/min_i H̃_i − q̃_i)  (clamped to ≥ 0 / ≤ 0),  P^±_i = Σ max/min(g_ij, 0)
//! ```
//!
//! and the ratios and pair factors of (4), (5) per component. Then
//! `q_i = q̃_i + Σ β_ij g_ij / M_L,i` satisfies `u^min_i H̃_i ≤ q_i ≤ u^max_i H̃_i` where q̃_i
//! does, and is never pushed further out where it does not: a discrete maximum principle
//! for the velocity of the corrected depth, before the boundary exchanges and friction of
//! the node pass.
//!
//! # What is switched off
//! As for the volume: elements whose three nodes the yield stress arrested, and nodes with
//! a boundary exchange. Also thin nodes (Hⁿ or H̃ ≤ `THIN_FACTOR · h_min`), where a velocity
//! bound on a vanishing depth means nothing, and the velocity form (its transfers carry no
//! momentum; its advanced variable is u).

// Structure-of-arrays loops index several arrays by the same node or element number.
#![allow(clippy::needless_range_loop)]
// `!(a > b)` is deliberate: a NaN must fail every admission test.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::boundary::{exchanges_open_state, kind, ROLE_INFLOW, ROLE_OUTFLOW};
use super::fct::{corrected_momentum, Carrier};
use super::momentum::MomentumTransfer;
use super::{Fluid, THIN_FACTOR};
use crate::real::Real;

/// The momentum flux (6), into local node `i` from `j` of an element of mass entry
/// `mij`, per component.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn pair_flux<M: MomentumTransfer, R: Real>(
    mij: R,
    (ni, nj): (usize, usize),
    dh: [R; 2],
    dqx: [R; 2],
    dqy: [R; 2],
    carrier: &Carrier<'_, R>,
) -> (R, R) {
    let vol = mij * (dh[0] - dh[1]);
    // A volume `vol` into i is the transfer −vol from i to j.
    let (cx, cy) = corrected_momentum::<M, R>(-vol, ni, nj, carrier).unwrap_or((R::ZERO, R::ZERO));
    (mij * (dqx[0] - dqx[1]) + cx, mij * (dqy[0] - dqy[1]) + cy)
}

impl<R: Real> Fluid<'_, R> {
    /// Momentum correction of a stage (module doc), after the volume correction: the
    /// fluxes (6), their limiting by (7) and (4)-(5) per component, added to `dqx`, `dqy`.
    /// Over the first `na` active elements; uses the bound and sum arrays of the FCT as scratch.
    #[inline]
    pub(super) fn momentum_antidiffusion<M: MomentumTransfer>(&mut self, na: usize) {
        if M::VELOCITY {
            return;
        }
        self.momentum_sums::<M>(na);
        self.momentum_ratios::<M>();
        self.momentum_apply::<M>(na);
    }

    /// The advective difference (12) of pair `p` of element `e`, into its first node from
    /// its second, per component, as `weigh_advective` left it: zero except in
    /// the donor form.
    #[inline(always)]
    fn advective_flux(&self, e: usize, p: usize) -> (R, R) {
        if self.fct_adv.is_empty() {
            return (R::ZERO, R::ZERO);
        }
        (
            -self.fct_adv[6 * e + 2 * p],
            -self.fct_adv[6 * e + 2 * p + 1],
        )
    }

    /// Weighs the advective differences (12) of element `e` (nodes `v`, P1 coefficients
    /// `(b, c)`) in place by `1 − θ_e`, θ_e the bore sensor of uⁿ, Hⁿ (`bore_sensor.rs`),
    /// so that a bore keeps the donor's upwinding; once per stage, before both passes
    /// read them. Nothing outside the donor form.
    #[inline(always)]
    fn weigh_advective(&mut self, e: usize, v: [usize; 3], (b, c): ([R; 3], [R; 3])) {
        if self.fct_adv.is_empty() {
            return;
        }
        let (h0, u0, w0) = (&*self.h0, &*self.ux0, &*self.uy0);
        let keep = R::ONE
            - super::bore_sensor::element_bore_sensor(
                (b, c),
                [h0[v[0]], h0[v[1]], h0[v[2]]],
                (
                    [u0[v[0]], u0[v[1]], u0[v[2]]],
                    [w0[v[0]], w0[v[1]], w0[v[2]]],
                ),
                self.p.gravity,
            );
        for a in &mut self.fct_adv[6 * e..6 * e + 6] {
            *a = keep * *a;
        }
    }

    /// The elements that take part: not all three nodes arrested by the yield stress.
    #[inline(always)]
    fn momentum_element<M: MomentumTransfer>(&self, e: usize) -> Option<[usize; 3]> {
        let tri = self.mesh.triangles();
        let v = [
            tri[3 * e] as usize,
            tri[3 * e + 1] as usize,
            tri[3 * e + 2] as usize,
        ];
        let (h0, ux0, uy0) = (&*self.h0, &*self.ux0, &*self.uy0);
        if self.has_yield && (0..3).all(|j| M::at_rest(h0[v[j]], ux0[v[j]], uy0[v[j]])) {
            None
        } else {
            Some(v)
        }
    }

    /// Bounds (7) of uⁿ (`fct_umax` … `fct_vmin`) and the sums P^± of the fluxes (6) per
    /// component (`fct_max`, `fct_min` for x; `fct_pp`, `fct_pm` for y).
    #[inline]
    fn momentum_sums<M: MomentumTransfer>(&mut self, na: usize) {
        let nn = self.mesh.nodes();
        for i in 0..nn {
            self.fct_umax[i] = self.ux0[i];
            self.fct_umin[i] = self.ux0[i];
            self.fct_vmax[i] = self.uy0[i];
            self.fct_vmin[i] = self.uy0[i];
            self.fct_max[i] = R::ZERO;
            self.fct_min[i] = R::ZERO;
            self.fct_pp[i] = R::ZERO;
            self.fct_pm[i] = R::ZERO;
        }
        let (x, y, ml) = (self.mesh.x(), self.mesh.y(), self.mesh.lumped_area());
        let twelfth = R::ONE / R::from_f64(12.0);
        for ai in 0..na {
            let e = self.active[ai] as usize;
            let Some(v) = self.momentum_element::<M>(e) else {
                continue;
            };
            let (ux0, uy0) = (&*self.ux0, &*self.uy0);
            let umx = ux0[v[0]].max(ux0[v[1]]).max(ux0[v[2]]);
            let umn = ux0[v[0]].min(ux0[v[1]]).min(ux0[v[2]]);
            let vmx = uy0[v[0]].max(uy0[v[1]]).max(uy0[v[2]]);
            let vmn = uy0[v[0]].min(uy0[v[1]]).min(uy0[v[2]]);
            let (b, c) = crate::mesh::p1_coefficients(v, x, y);
            let mij = crate::mesh::p1_area(b, c) * twelfth;
            self.weigh_advective(e, v, (b, c));
            for p in 0..3 {
                let (ni, nj) = (v[p], v[(p + 1) % 3]);
                self.fct_umax[ni] = self.fct_umax[ni].max(umx);
                self.fct_umin[ni] = self.fct_umin[ni].min(umn);
                self.fct_vmax[ni] = self.fct_vmax[ni].max(vmx);
                self.fct_vmin[ni] = self.fct_vmin[ni].min(vmn);
                let (gx, gy) = pair_flux::<M, R>(
                    mij,
                    (ni, nj),
                    [self.dm[ni] / ml[ni], self.dm[nj] / ml[nj]],
                    [self.dqx[ni] / ml[ni], self.dqx[nj] / ml[nj]],
                    [self.dqy[ni] / ml[ni], self.dqy[nj] / ml[nj]],
                    &self.carrier(),
                );
                let (ax, ay) = self.advective_flux(e, p);
                let (gx, gy) = (gx + ax, gy + ay);
                sum_pair(gx, ni, nj, &mut *self.fct_max, &mut *self.fct_min);
                sum_pair(gy, ni, nj, &mut *self.fct_pp, &mut *self.fct_pm);
            }
        }
    }

    /// The ratios (4) per component from the bounds (7), in place of the sums; 0 at
    /// boundary-exchange and thin nodes. The bound arrays are zeroed for the corrections.
    #[inline]
    fn momentum_ratios<M: MomentumTransfer>(&mut self) {
        let ml = self.mesh.lumped_area();
        let thin = R::from_f64(THIN_FACTOR) * self.p.h_min;
        for i in 0..self.mesh.nodes() {
            let code = kind(self.bnd.role[i]);
            let hn = self.h0[i] + self.dm[i] / ml[i];
            let off = code == ROLE_OUTFLOW
                || code == ROLE_INFLOW
                || exchanges_open_state(code)
                || !(self.h0[i] > thin)
                || !(hn > thin);
            // One component: the ratios of q = Hu from its start value, its gain `dq`, its
            // velocity bounds `(hi, lo)` and its sums of positive and negative fluxes.
            let component = |u0: R, dq: R, (hi, lo): (R, R), (pp, pm): (R, R)| {
                if off {
                    return (R::ZERO, R::ZERO);
                }
                let q = M::start_value(self.h0[i], u0) + dq / ml[i];
                ratios(ml[i] * (hi * hn - q), ml[i] * (lo * hn - q), pp, pm)
            };
            let (rxp, rxm) = component(
                self.ux0[i],
                self.dqx[i],
                (self.fct_umax[i], self.fct_umin[i]),
                (self.fct_max[i], self.fct_min[i]),
            );
            let (ryp, rym) = component(
                self.uy0[i],
                self.dqy[i],
                (self.fct_vmax[i], self.fct_vmin[i]),
                (self.fct_pp[i], self.fct_pm[i]),
            );
            self.fct_max[i] = rxp;
            self.fct_min[i] = rxm;
            self.fct_pp[i] = ryp;
            self.fct_pm[i] = rym;
            self.fct_umax[i] = R::ZERO;
            self.fct_umin[i] = R::ZERO;
        }
    }

    /// The limited fluxes (6), per component, summed into `fct_umax` (x) and `fct_umin`
    /// (y), then added to the stage's momentum gains.
    #[inline]
    fn momentum_apply<M: MomentumTransfer>(&mut self, na: usize) {
        let (x, y, ml) = (self.mesh.x(), self.mesh.y(), self.mesh.lumped_area());
        let twelfth = R::ONE / R::from_f64(12.0);
        for ai in 0..na {
            let e = self.active[ai] as usize;
            let Some(v) = self.momentum_element::<M>(e) else {
                continue;
            };
            let (b, c) = crate::mesh::p1_coefficients(v, x, y);
            let mij = crate::mesh::p1_area(b, c) * twelfth;
            for p in 0..3 {
                let (ni, nj) = (v[p], v[(p + 1) % 3]);
                let (gx, gy) = pair_flux::<M, R>(
                    mij,
                    (ni, nj),
                    [self.dm[ni] / ml[ni], self.dm[nj] / ml[nj]],
                    [self.dqx[ni] / ml[ni], self.dqx[nj] / ml[nj]],
                    [self.dqy[ni] / ml[ni], self.dqy[nj] / ml[nj]],
                    &self.carrier(),
                );
                let (ax, ay) = self.advective_flux(e, p);
                let (gx, gy) = (gx + ax, gy + ay);
                let ax = pair_factor(gx, (ni, nj), &*self.fct_max, &*self.fct_min);
                let ay = pair_factor(gy, (ni, nj), &*self.fct_pp, &*self.fct_pm);
                let (cx, cy) = (ax * gx, ay * gy);
                self.fct_umax[ni] += cx;
                self.fct_umax[nj] -= cx;
                self.fct_umin[ni] += cy;
                self.fct_umin[nj] -= cy;
            }
        }
        for i in 0..self.mesh.nodes() {
            self.dqx[i] += self.fct_umax[i];
            self.dqy[i] += self.fct_umin[i];
        }
    }
}

/// Adds the flux `g` into `ni` from `nj` to the sums P^+ (`pp`) and P^− (`pm`).
#[inline(always)]
fn sum_pair<R: Real>(g: R, ni: usize, nj: usize, pp: &mut [R], pm: &mut [R]) {
    if g > R::ZERO {
        pp[ni] += g;
        pm[nj] -= g;
    } else {
        pm[ni] += g;
        pp[nj] -= g;
    }
}

/// The ratios R^± (4) from the room `qp` above and `qm` below (clamped to ≥ 0 / ≤ 0) and
/// the sums `pp` ≥ 0, `pm` ≤ 0.
#[inline(always)]
fn ratios<R: Real>(qp: R, qm: R, pp: R, pm: R) -> (R, R) {
    let qp = qp.max(R::ZERO);
    let qm = qm.min(R::ZERO);
    (
        if pp > qp { qp / pp } else { R::ONE },
        if pm < qm { qm / pm } else { R::ONE },
    )
}

/// The pair factor (5) of the flux `g` into `ni` from `nj`.
#[inline(always)]
fn pair_factor<R: Real>(g: R, (ni, nj): (usize, usize), rp: &[R], rm: &[R]) -> R {
    if g > R::ZERO {
        rp[ni].min(rm[nj])
    } else {
        rm[ni].min(rp[nj])
    }
}
