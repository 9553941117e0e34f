//! The step's phases, in the order [`Fluid::step_inner`] runs them (the scheme is in the
//! [module doc](super)):
//!
//! 1. start of step ([`Fluid::mark_active`], [`Fluid::start_velocities`]): Uⁿ, the
//!    desingularised uⁿ, the activity, the dry-front velocity and the walls on uⁿ;
//!    the nodes the yield stress holds at rest ([`Fluid::hold_arrested`], `arrest.rs`);
//! 2. lumping ([`Fluid::lumping_transfers`], in `transfers.rs`);
//! 3. four stages α_k = [`ALPHAS`] (or the last three, [`FluidParams::stages`]): the element pass and the scatter (`transfers.rs`)
//!    around the limiter ([`Fluid::limit_outflow`]), then the node pass
//!    ([`Fluid::node_pass`]: depth, momentum, boundaries, friction, velocity, caps) and the
//!    dry-front velocity ([`Fluid::front_velocity`], [`dry_velocity`]);
//! 4. end of step ([`Fluid::end_of_step`]): q = H u and the ledger.
//!
//! Every phase is `#[inline]`: together they are one loop nest, monomorphised for the
//! momentum form `M` ([`MomentumTransfer`]).

// `!(a > b)` is deliberate throughout: a NaN must fail every admission test.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Structure-of-arrays loops index several arrays by the same node or element number.
#![allow(clippy::needless_range_loop)]

use super::arrest::{held, HELD};
use super::boundary::{
    exchanges_open_state, kind, tag, ROLE_INFLOW, ROLE_OUTFLOW, ROLE_STAGE, ROLE_WALL,
};
use super::momentum::{MomentumTransfer, NodeLaw};
use super::{desing, Fluid, FluidScheme, Forcing, Ledger, ALPHAS, THIN_FACTOR};
use crate::error::{Error, Result};
use crate::real::Real;

/// Bits of a node's activity mark that make its elements active: forced by an inflow or a
/// stage (1), touched by water (2).
const ACTIVE_BITS: u32 = 1 | 2;

/// Bit of a node's activity mark: the node takes a front velocity (dry, H ≤ h_min, or a
/// stage node), set wherever its depth is set in the step, read by [`dry_velocity`].
const RECEIVES: u32 = 16;

impl<R: Real> Fluid<'_, R> {
    /// The step body, monomorphised for the momentum form `M` so the hot loops carry no
    /// form branches.
    #[inline]
    pub(super) fn step_inner<M: MomentumTransfer>(
        &mut self,
        t: R,
        dt: R,
        forcing: &Forcing<R>,
    ) -> Result<Ledger> {
        let mut ledger = Ledger {
            dt_s: dt.to_f64(),
            t_s: (t + dt).to_f64(),
            ..Ledger::default()
        };
        let (n_recv0, na) = self.mark_active(forcing, &mut ledger);
        self.start_velocities(n_recv0, na);
        self.hold_arrested::<M>(na);
        if self.p.scheme == FluidScheme::HighResolution {
            self.smoothness(na);
        }
        self.lumping_transfers::<M>(dt, na);
        // The last `stages` coefficients (validated: 3 or 4).
        let alphas = &ALPHAS[ALPHAS.len() - self.p.stages.clamp(3, ALPHAS.len())..];
        for (k, &alpha) in alphas.iter().enumerate() {
            let last = k == alphas.len() - 1;
            let adt = R::from_f64(alpha) * dt;
            self.element_pass::<M>(adt, na);
            self.limit_outflow(adt, forcing, last, &mut ledger);
            self.scatter::<M>(na);
            if self.p.scheme == FluidScheme::Fct {
                self.antidiffusion::<M>(na, k == 0);
            }
            let n_recv = self.node_pass::<M>(t, adt, last, forcing, &mut ledger)?;
            self.front_velocity(n_recv, na);
        }
        self.end_of_step(&mut ledger);
        self.n_active = na;
        Ok(ledger)
    }

    /// Start of step, first part: Hⁿ, the desingularised uⁿ, and the activity (see the
    /// module doc): marks the touched nodes, lists the active elements, counts the wet
    /// ones in `ledger`. Returns the number of nodes that take a front velocity (dry or
    /// stage) and the number of active elements.
    #[inline]
    fn mark_active(&mut self, forcing: &Forcing<R>, ledger: &mut Ledger) -> (usize, usize) {
        let mesh = self.mesh;
        let (tri, zb) = (mesh.triangles(), mesh.zb());
        let hmin = self.p.h_min;
        let role = self.bnd.role;
        let (h, qx, qy) = (&*self.h, &*self.qx, &*self.qy);
        let (h0, ux, uy) = (&mut *self.h0, &mut *self.ux, &mut *self.uy);
        let (mark, active) = (&mut *self.mark, &mut *self.active);
        let mut n_recv0 = 0usize;
        for i in 0..mesh.nodes() {
            let h = h[i];
            h0[i] = h;
            let receives = !(h > hmin) || kind(role[i]) == ROLE_STAGE;
            if receives {
                n_recv0 += 1;
            }
            ux[i] = desing(qx[i], h, hmin);
            uy[i] = desing(qy[i], h, hmin);
            mark[i] = if receives { RECEIVES } else { 0 };
            let code = kind(role[i]);
            let t = tag(role[i]);
            if (code == ROLE_INFLOW && forcing.discharge_m3s[t] > R::ZERO)
                || (code == ROLE_STAGE && forcing.stage_m[t] > zb[i])
            {
                mark[i] |= 1;
            }
        }
        // Water touches a node deeper than the scheme's round-off floor: 0 where a dry node
        // stays exactly 0 until water reaches it; h_min ε with flux correction, whose
        // corrections into a node ahead of a front cancel to a round-off that depends on
        // the summation order (depths of 1e-26 m and below, decaying node by node), so
        // that such a node neither activates its elements nor makes the active set
        // depend on the mesh numbering.
        let floor = if self.p.scheme == FluidScheme::Fct {
            hmin * R::EPSILON
        } else {
            R::ZERO
        };
        let ne = mesh.elems();
        for e in 0..ne {
            let (a, b, c) = (
                tri[3 * e] as usize,
                tri[3 * e + 1] as usize,
                tri[3 * e + 2] as usize,
            );
            if h0[a] > floor || h0[b] > floor || h0[c] > floor {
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
            if mark[tri[3 * e] as usize] & ACTIVE_BITS != 0
                || mark[tri[3 * e + 1] as usize] & ACTIVE_BITS != 0
                || mark[tri[3 * e + 2] as usize] & ACTIVE_BITS != 0
            {
                active[na] = e as u32;
                na += 1;
            }
        }
        ledger.active_elements = na;
        (n_recv0, na)
    }

    /// Start of step, second part: clears the accumulators, gives the `n_recv0` dry and
    /// stage nodes their front velocity, applies the walls to uⁿ and keeps uⁿ (every form
    /// keeps uⁿ; the q forms' qⁿ is Hⁿ uⁿ).
    #[inline]
    fn start_velocities(&mut self, n_recv0: usize, na: usize) {
        let nn = self.mesh.nodes();
        let bnd = self.bnd;
        for i in 0..nn {
            self.pout[i] = R::ZERO;
            self.dm[i] = R::ZERO;
            self.dqx[i] = R::ZERO;
            self.dqy[i] = R::ZERO;
        }
        if n_recv0 > 0 {
            dry_velocity(
                self.mesh.triangles(),
                &self.active[..na],
                self.mark,
                self.h,
                (&mut *self.ux, &mut *self.uy),
                (&mut *self.dm, &mut *self.dqx, &mut *self.dqy),
                self.p.h_min,
            );
        }
        let (ux, uy, ux0, uy0, cap) = (
            &mut *self.ux,
            &mut *self.uy,
            &mut *self.ux0,
            &mut *self.uy0,
            &mut *self.cap,
        );
        for i in 0..nn {
            let role = bnd.role[i];
            if kind(role) == ROLE_WALL {
                let (u, v) = bnd.wall(i, role, ux[i], uy[i]);
                ux[i] = u;
                uy[i] = v;
            }
            ux0[i] = ux[i];
            uy0[i] = uy[i];
            cap[i] = R::ZERO;
        }
    }

    /// Limiter of a stage of length `adt`, s: adds each node's outflow through the boundary
    /// (free, or what the stage or critical-outflow state lets out) to its outflow
    /// sum P_i and replaces the sum by the ratio `r_i = min(1, M_L,i Hⁿ_i / P_i)` in
    /// `pout`; counts the limited nodes of the `last` stage in `ledger`.
    #[inline]
    fn limit_outflow(&mut self, adt: R, forcing: &Forcing<R>, last: bool, ledger: &mut Ledger) {
        let ml = self.mesh.lumped_area();
        let zb = self.mesh.zb();
        let bnd = self.bnd;
        let kinds = &self.p.boundary;
        let g = self.p.gravity;
        let (h, h0, ux, uy) = (&*self.h, &*self.h0, &*self.ux, &*self.uy);
        let pout = &mut *self.pout;
        for i in 0..self.mesh.nodes() {
            let role = bnd.role[i];
            let code = kind(role);
            let out = if exchanges_open_state(code) {
                match bnd.open_state(i, role, (forcing, kinds), g, zb[i], h[i], ux[i], uy[i]) {
                    Some(b) => bnd.open_volume(i, &b, adt).max(R::ZERO),
                    None => R::ZERO,
                }
            } else {
                bnd.outflow(i, role, h[i], ux[i], uy[i], adt)
            };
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
    }

    /// Node pass of a stage of length `adt`, s, from time `t`, s: new depth from the
    /// scattered volume and the boundary exchanges (outflow, inflow, stage; booked in
    /// `ledger` in the `last` stage), the momentum predictor, walls, friction and the new
    /// velocity by the form's rule. Returns the number of nodes that take a front velocity.
    ///
    /// Errors: [`Error::Unstable`] if the new state of a node is not finite.
    #[inline]
    fn node_pass<M: MomentumTransfer>(
        &mut self,
        t: R,
        adt: R,
        last: bool,
        forcing: &Forcing<R>,
        ledger: &mut Ledger,
    ) -> Result<usize> {
        let mesh = self.mesh;
        let (ml, zb) = (mesh.lumped_area(), mesh.zb());
        let bnd = self.bnd;
        let open = (forcing, &self.p.boundary);
        let g = self.p.gravity;
        let hmin = self.p.h_min;
        let law = NodeLaw {
            friction: if self.has_rheo {
                Some(&self.rheo)
            } else {
                None
            },
            h_min: hmin,
            thin: R::from_f64(THIN_FACTOR) * hmin,
        };
        let (h0, ux0, uy0, cap) = (&*self.h0, &*self.ux0, &*self.uy0, &*self.cap);
        let mark = &mut *self.mark;
        // Between the start and the end of the step, `qx` holds the yield resistance of
        // the nodes marked HELD (`arrest.rs`).
        let qx_resist = &*self.qx;
        let (h, ux, uy) = (&mut *self.h, &mut *self.ux, &mut *self.uy);
        let (pout, dm, dqx, dqy) = (
            &mut *self.pout,
            &mut *self.dm,
            &mut *self.dqx,
            &mut *self.dqy,
        );
        let mut n_recv = 0usize;
        for i in 0..mesh.nodes() {
            let role = bnd.role[i];
            let code = kind(role);
            let t_i = tag(role);
            let m = ml[i];
            let inv_m = R::ONE / m;
            let mut gain = dm[i];
            let mut inflow_velocity = None;
            let mut mgx = dqx[i];
            let mut mgy = dqy[i];
            dm[i] = R::ZERO;
            dqx[i] = R::ZERO;
            dqy[i] = R::ZERO;
            if code == ROLE_OUTFLOW {
                let out = bnd.outflow(i, role, h[i], ux[i], uy[i], adt) * pout[i];
                gain -= out;
                if !M::VELOCITY {
                    mgx -= out * ux[i];
                    mgy -= out * uy[i];
                }
                if last {
                    ledger.volume_out_m3[t_i] += out.to_f64();
                }
            } else if code == ROLE_INFLOW {
                if let Some(amount) = bnd.inflow_volume(i, t_i, forcing, adt) {
                    gain += amount;
                    if let Some(b) = bnd.open_state(i, role, open, g, zb[i], h[i], ux[i], uy[i]) {
                        if !M::VELOCITY {
                            let (mx, my) = bnd.open_momentum(i, &b, -amount, g, h[i], adt);
                            mgx -= mx;
                            mgy -= my;
                        }
                        inflow_velocity = Some((b.u, b.v));
                    }
                    if last {
                        ledger.volume_in_m3[t_i] += amount.to_f64();
                        ledger.sediment_in_m3[t_i] += (amount * forcing.cv[t_i]).to_f64();
                    }
                }
            } else if exchanges_open_state(code) {
                if let Some(b) = bnd.open_state(i, role, open, g, zb[i], h[i], ux[i], uy[i]) {
                    let out = bnd.open_volume(i, &b, adt);
                    // Only what leaves is limited (the ratio of the limiter, in `pout`);
                    // its momentum and pressure with it.
                    let r = if out > R::ZERO { pout[i] } else { R::ONE };
                    if !M::VELOCITY {
                        let (mx, my) = bnd.open_momentum(i, &b, out, g, h[i], adt);
                        mgx -= r * mx;
                        mgy -= r * my;
                    }
                    let out = r * out;
                    gain -= out;
                    if last {
                        if out > R::ZERO {
                            ledger.volume_out_m3[t_i] += out.to_f64();
                        } else {
                            ledger.volume_in_m3[t_i] -= out.to_f64();
                        }
                    }
                }
            }
            let hn = (h0[i] + gain * inv_m).max(R::ZERO);
            // Momentum (or velocity) predictor.
            let q0x = M::start_value(h0[i], ux0[i]);
            let q0y = M::start_value(h0[i], uy0[i]);
            let (mut sx, mut sy) = (q0x + mgx * inv_m, q0y + mgy * inv_m);
            if !(hn.is_finite() && sx.is_finite() && sy.is_finite()) {
                return Err(Error::Unstable {
                    what: "non-finite fluid state",
                    index: i,
                    t: t.to_f64(),
                });
            }
            if code == ROLE_WALL {
                (sx, sy) = bnd.wall(i, role, sx, sy);
            } else if M::VELOCITY {
                if let Some((u, v)) = inflow_velocity {
                    sx = u;
                    sy = v;
                }
            }
            let wall = if code == ROLE_WALL {
                bnd.wall_drag(i, role, m, hn)
            } else {
                R::ZERO
            };
            let (u, v) = if mark[i] & HELD != 0 && held(sx, sy, adt, qx_resist[i]) {
                (R::ZERO, R::ZERO)
            } else {
                M::velocity(&law, hn, (sx, sy), adt, wall, cap[i])
            };
            h[i] = hn;
            let receives = !(hn > hmin) || code == ROLE_STAGE;
            if receives {
                n_recv += 1;
            }
            mark[i] = (mark[i] & !RECEIVES) | if receives { RECEIVES } else { 0 };
            ux[i] = u;
            uy[i] = v;
            pout[i] = R::ZERO;
        }
        Ok(n_recv)
    }

    /// End of a stage: the `n_recv` dry and stage nodes take their front velocity, then
    /// the walls apply to the dry wall nodes (the accumulators are zero again after it).
    #[inline]
    fn front_velocity(&mut self, n_recv: usize, na: usize) {
        let bnd = self.bnd;
        let hmin = self.p.h_min;
        if n_recv > 0 {
            dry_velocity(
                self.mesh.triangles(),
                &self.active[..na],
                self.mark,
                self.h,
                (&mut *self.ux, &mut *self.uy),
                (&mut *self.dm, &mut *self.dqx, &mut *self.dqy),
                hmin,
            );
        }
        let (h, ux, uy) = (&*self.h, &mut *self.ux, &mut *self.uy);
        for i in 0..h.len() {
            let role = bnd.role[i];
            if !(h[i] > hmin) && kind(role) == ROLE_WALL {
                let (u, v) = bnd.wall(i, role, ux[i], uy[i]);
                ux[i] = u;
                uy[i] = v;
            }
        }
    }

    /// End of step: q = H u, and the volume, largest speed and smallest depth in `ledger`.
    #[inline]
    fn end_of_step(&mut self, ledger: &mut Ledger) {
        let ml = self.mesh.lumped_area();
        let (h, ux, uy) = (&*self.h, &*self.ux, &*self.uy);
        let (qx, qy) = (&mut *self.qx, &mut *self.qy);
        let mut vol = 0.0f64;
        let mut vmax = 0.0f64;
        let mut hmin_seen = f64::MAX;
        for i in 0..h.len() {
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
        ledger.volume_m3 = vol;
        ledger.max_speed_ms = vmax;
        ledger.min_depth_m = hmin_seen;
    }
}

/// Front velocity: dry nodes (H ≤ h_min) and stage nodes take Σ H_j u_j / Σ H_j over the
/// wet, non-stage nodes of their active elements (each neighbour counted once per shared
/// element), or 0 if dry and without wet neighbours: a front node never has its velocity
/// zeroed while a wet neighbour moves (zeroing it runs a dry-bed front at 40 % of the
/// Ritter speed). The dry and stage nodes are those whose `mark` has [`RECEIVES`]. Uses
/// `dm`, `dqx`, `dqy` as scratch: zero on entry, zero on exit.
#[inline]
fn dry_velocity<R: Real>(
    tri: &[u32],
    active: &[u32],
    mark: &[u32],
    h: &[R],
    (ux, uy): (&mut [R], &mut [R]),
    (dm, dqx, dqy): (&mut [R], &mut [R], &mut [R]),
    hmin: R,
) {
    let recv = |i: usize| mark[i] & RECEIVES != 0;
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
