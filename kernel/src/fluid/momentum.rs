//! The rules in which the three momentum forms of [`MomentumForm`](super::MomentumForm)
//! differ, behind one interface, [`MomentumTransfer`], with one zero-sized implementor per
//! form. The step is monomorphised over the implementor, so its loops carry no branch on
//! the form.
//!
//! | rule | [`Conservative`] | [`ConservativeDonor`] | [`Velocity`] (paper eqs 2-3) |
//! |---|---|---|---|
//! | advanced variable | q = Hu | q = Hu | u |
//! | momentum on a limited transfer T_ij | T_ij (u_i + u_j)/2 of the stage | T_ij uⁿ of its source | none |
//! | element source | g (A/12)(H_i + ΣH) ∇η* | same | g (A/3) ∇η* + Galerkin group advection |
//! | lumping | η only | η, each transfer ≤ the wave sweep | η and uⁿ |
//! | boundary momentum | outflow and inflow carry it | same | inflow node set to the inflow velocity |
//! | velocity after friction | desingularised q/H, thin-node cap | same | u itself |
//!
//! [`ConservativeCompression`] is [`Conservative`] plus the lumping's diffusion on uⁿ in
//! the elements where ∇·uⁿ < 0 ([`compression_diffusion`]); [`ConservativeShock`] weights
//! that diffusion by the bore sensor of `bore_sensor.rs`, 1 at a bore and O(h²) on
//! smooth flow. Both act per step. [`ConservativeGraph`] exchanges the same pair
//! momentum with the first-order graph viscosity of the pair instead, per second
//! ([`graph_viscosity`]), weighted by the bore sensor.

// `!(a > b)` is deliberate throughout: a NaN must fail every admission test.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::bore_sensor::bore_sensor;
use super::desing_factor;
use super::riemann_wave_speed::max_wave_speed_c;
use super::transfers::StageElement;
use crate::real::Real;
use crate::rheology::Rheology;

/// The node-local constants of the velocity update of a stage.
#[derive(Copy, Clone)]
pub(super) struct NodeLaw<'r, R> {
    /// Bed friction law; `None` = frictionless.
    pub friction: Option<&'r Rheology<R>>,
    /// Dry threshold h_min, m.
    pub h_min: R,
    /// Thin-node depth `THIN_FACTOR · h_min`, m.
    pub thin: R,
}

/// One momentum form's rules (see the module doc's table). The provided methods are the
/// q = Hu forms' rules; the velocity form overrides them.
pub(super) trait MomentumTransfer {
    /// The advanced variable is u (the paper's form), not q = Hu: the mass transfers and
    /// the boundary exchanges carry no momentum, uⁿ is lumped like η, and an inflow node
    /// takes the inflow velocity.
    const VELOCITY: bool;
    /// Each lumping transfer is limited to the wave sweep ([`sweep`], [`sweep_limited`]);
    /// the start of the step then computes the nodes' wave speeds.
    const SWEEP: bool;
    /// The lumping's diffusion also acts on uⁿ, with the weight min(Hⁿ_i, Hⁿ_j), in the
    /// elements where ∇·uⁿ < 0 ([`compression_diffusion`]).
    const COMPRESSION: bool = false;

    /// The coefficients, m², of the diffusion on uⁿ of element `el` in a stage of length
    /// `adt`, s, per local pair (p, p+1) in the order of the element pass, from the
    /// start-of-step depth `h0`, m, and velocity `u0`, m/s, with gravity `g`, m/s², and
    /// `one_e` = 1 − e (read only where [`MomentumTransfer::COMPRESSION`]; the pair
    /// exchange is [`compression_diffusion`]). Here the lumping's, per step:
    /// `(1−e)(A/12)` where ∇·uⁿ < 0, else 0.
    #[inline]
    fn diffusion_coefficients<R: Real>(
        el: &StageElement<R>,
        _h0: &[R],
        u0: (&[R], &[R]),
        (_g, one_e, _adt): (R, R, R),
    ) -> [R; 3] {
        let twelfth = R::ONE / R::from_f64(12.0);
        let w = if compressive(el, u0.0, u0.1) {
            R::ONE
        } else {
            R::ZERO
        };
        [one_e * el.area * twelfth * w; 3]
    }

    /// Whether a node is arrested by the yield stress at the start of the step, from Hⁿ
    /// and uⁿ: qⁿ = 0 (q forms) or uⁿ = 0 (velocity form).
    #[inline]
    fn at_rest<R: Real>(h: R, u: R, v: R) -> bool {
        q_at_rest(h, u, v)
    }

    /// The momentum source of element `el` in a stage of length `adt`, s, per local node
    /// (gravity, and advection in the velocity form), to subtract from the node's
    /// accumulator.
    #[inline]
    fn element_source<R: Real>(el: &StageElement<R>, g: R, adt: R) -> [[R; 2]; 3] {
        gravity_q(el, g, adt)
    }

    /// Weight of the Lapidus velocity flux between local nodes of depths `h_i`, `h_j`.
    #[inline]
    fn lapidus_weight<R: Real>(h_i: R, h_j: R) -> R {
        h_i.min(h_j)
    }

    /// Momentum carried by the limited transfer `tp`, m³ (from node `ni` to `nj` when
    /// positive), with the stage velocity `(u, v)` and the start-of-step `(un, vn)`;
    /// `None` where the transfers carry no momentum. Provided: central, `T_ij (u_i +
    /// u_j)/2` of the stage.
    #[inline]
    fn carried<R: Real>(
        tp: R,
        ni: usize,
        nj: usize,
        u: (&[R], &[R]),
        _un: (&[R], &[R]),
    ) -> Option<(R, R)> {
        let half = R::from_f64(0.5);
        Some((
            tp * half * (u.0[ni] + u.0[nj]),
            tp * half * (u.1[ni] + u.1[nj]),
        ))
    }

    /// The start-of-step value of the advanced variable from Hⁿ and a component of uⁿ.
    #[inline]
    fn start_value<R: Real>(h0: R, u0: R) -> R {
        h0 * u0
    }

    /// The new nodal velocity, m/s, from the predicted variable `(sx, sy)` at the new
    /// depth `hn`, m, after the implicit bed and wall friction of a stage of length
    /// `adt`, s, of the predicted `s = (sx, sy)` (through [`friction`]; `wall` is the node's wall sink coefficient, 1/m),
    /// with the thin-node speed cap `cap`, m/s.
    #[inline]
    fn velocity<R: Real>(
        law: &NodeLaw<'_, R>,
        hn: R,
        s: (R, R),
        adt: R,
        wall: R,
        cap: R,
    ) -> (R, R) {
        q_velocity(law, hn, s, adt, wall, cap)
    }
}

/// q = Hu on the limited mass transfers with the central face velocity (the default).
pub(super) struct Conservative;

/// q = Hu, each transfer carrying its source's uⁿ (donor cell), lumping transfers limited
/// to the wave sweep.
pub(super) struct ConservativeDonor;

/// The paper's velocity form (eqs 2-3).
pub(super) struct Velocity;

/// q = Hu with the central face velocity, and the lumping's diffusion on uⁿ in
/// compressive elements.
pub(super) struct ConservativeCompression;

/// q = Hu with the central face velocity, and the lumping's diffusion on uⁿ weighted by
/// the bore sensor θ_e (`bore_sensor.rs`).
pub(super) struct ConservativeShock;

/// q = Hu with the central face velocity, and a graph viscosity on uⁿ at bores: the
/// first-order viscosity of the pair, per second, weighted by the bore sensor θ_e
/// ([`graph_viscosity`]).
pub(super) struct ConservativeGraph;

/// The momentum diffusion of a compressive element (∇·uⁿ < 0) with lumping coefficient
/// `d = (1−e)(A/12)`, m², between its local nodes `i`, `j` of start-of-step depths
/// `h0_i`, `h0_j`, m, and velocities `u0_i`, `u0_j`, m/s: `d min(Hⁿ_i, Hⁿ_j)(uⁿ_i −
/// uⁿ_j)`, m⁴/s per component, from i to j. The lumping `(M̃ − M_L) q` of q = Hu splits
/// into `ū (H_i − H_j)`, which the central face velocity carries on the lumping transfer
/// of η, and `H̄ (u_i − u_j)`, the part this adds (with min H for H̄, so a thin node
/// receives at most its own depth times the velocity difference).
#[inline]
pub(super) fn compression_diffusion<R: Real>(
    d: R,
    (h0_i, h0_j): (R, R),
    (u0_i, u0_j): ((R, R), (R, R)),
) -> (R, R) {
    let w = d * h0_i.min(h0_j);
    (w * (u0_i.0 - u0_j.0), w * (u0_i.1 - u0_j.1))
}

/// The graph viscosity of element `el` in a stage of length `adt`, s, weighted by the
/// bore sensor `theta`: per local pair (i, j) = (p, p+1) the coefficient, m²,
///
/// ```text
/// min(θ_e adt max(λ_ij L_j, λ_ji L_i), A) / 6,   λ_ij = λ_max(n_ij; Hⁿ_i, uⁿ_i·n_ij; Hⁿ_j, uⁿ_j·n_ij),
/// ```
///
/// with L_k = √(b_k² + c_k²) the length of the edge opposite node k and n_ij = (b_j, c_j)/L_j
/// the direction of `∫_e N_i ∇N_j = (b_j, c_j)/6` (from the edge opposite j towards j), so
/// that `adt λ_ij L_j / 6 = adt λ_ij |∫_e N_i ∇N_j|`: the element's share of
/// Guermond–Popov's first-order graph viscosity of the pair, with λ_ij the upper bound of
/// the maximum wave speed of the pair's one-dimensional Riemann problem along n_ij
/// ([`max_wave_speed_c`], docs/numerics.md §1.6). It grows with `adt` and so acts per
/// second; the bound A/6 keeps the exchange of each node with its two partners in the
/// element within the node's share A/3 of its lumped area (monotone). It bounds the
/// weighted coefficient, the one the update uses, so it is reached only where θ_e times
/// the local Courant number `adt λ / ℓ_ij` (ℓ_ij = 2A / L) exceeds 1/2: at a bore
/// (θ_e = 1) above a local Courant number of 1/2, where the sensor is small only above
/// a local Courant number of 1/(2θ_e). (Bounding the unweighted coefficient instead made
/// the viscosity per step wherever the sensor was on at all above a local Courant number
/// of 1/2: the steady section of `tests/fluid_walls.rs` at Courant 1 then differed from
/// the one at 0.25 by 3.1e-3 of the centre speed, 9.4e-7 with this bound.)
#[inline]
pub(super) fn graph_viscosity<R: Real>(
    el: &StageElement<R>,
    h0: &[R],
    (u0, v0): (&[R], &[R]),
    g: R,
    adt: R,
    theta: R,
) -> [R; 3] {
    let n = el.nodes;
    let mut depth = [R::ZERO; 3];
    let mut celerity = [R::ZERO; 3];
    let mut len = [R::ZERO; 3];
    let mut inv_len = [R::ZERO; 3];
    for k in 0..3 {
        depth[k] = h0[n[k]].max(R::ZERO);
        celerity[k] = (g * depth[k]).sqrt();
        len[k] = (el.b[k] * el.b[k] + el.c[k] * el.c[k]).sqrt();
        inv_len[k] = R::ONE / len[k];
    }
    // λ along the direction n_k = (b_k, c_k)/L_k of the Riemann problem from local node
    // `l` (left) to local node `r` (right), times L_k.
    let reach = |l: usize, r: usize, k: usize| {
        let (bk, ck) = (el.b[k], el.c[k]);
        let inv = inv_len[k];
        let un_l = (u0[n[l]] * bk + v0[n[l]] * ck) * inv;
        let un_r = (u0[n[r]] * bk + v0[n[r]] * ck) * inv;
        let left = (depth[l], un_l, celerity[l]);
        let right = (depth[r], un_r, celerity[r]);
        max_wave_speed_c(g, left, right) * len[k]
    };
    let sixth = R::ONE / R::from_f64(6.0);
    let mut d = [R::ZERO; 3];
    for p in 0..3 {
        let q = (p + 1) % 3;
        let sweep = (theta * adt * reach(p, q, q).max(reach(q, p, p))).min(el.area);
        d[p] = sweep * sixth;
    }
    d
}

/// Whether the start-of-step velocity `(u, v)` of element `el` converges: `∇·uⁿ < 0`
/// (the sign of `Σ b_k u_k + c_k v_k = 2A ∇·u`).
#[inline]
pub(super) fn compressive<R: Real>(el: &StageElement<R>, u: &[R], v: &[R]) -> bool {
    let (b, c, n) = (el.b, el.c, el.nodes);
    let div = b[0] * u[n[0]]
        + b[1] * u[n[1]]
        + b[2] * u[n[2]]
        + c[0] * v[n[0]]
        + c[1] * v[n[1]]
        + c[2] * v[n[2]];
    div < R::ZERO
}

impl MomentumTransfer for ConservativeCompression {
    const VELOCITY: bool = false;
    const SWEEP: bool = false;
    const COMPRESSION: bool = true;
}

impl MomentumTransfer for ConservativeShock {
    const VELOCITY: bool = false;
    const SWEEP: bool = false;
    const COMPRESSION: bool = true;

    /// The lumping's, `(1−e)(A/12)` per step, times the bore sensor θ_e.
    #[inline]
    fn diffusion_coefficients<R: Real>(
        el: &StageElement<R>,
        h0: &[R],
        u0: (&[R], &[R]),
        (g, one_e, _adt): (R, R, R),
    ) -> [R; 3] {
        let twelfth = R::ONE / R::from_f64(12.0);
        let w = bore_sensor(el, h0, u0, g);
        [one_e * el.area * twelfth * w; 3]
    }
}

impl MomentumTransfer for ConservativeGraph {
    const VELOCITY: bool = false;
    const SWEEP: bool = false;
    const COMPRESSION: bool = true;

    /// The graph viscosity of the pair times the bore sensor θ_e, per second
    /// ([`graph_viscosity`]).
    #[inline]
    fn diffusion_coefficients<R: Real>(
        el: &StageElement<R>,
        h0: &[R],
        u0: (&[R], &[R]),
        (g, _one_e, adt): (R, R, R),
    ) -> [R; 3] {
        let theta = bore_sensor(el, h0, u0, g);
        if theta > R::ZERO {
            graph_viscosity(el, h0, u0, g, adt, theta)
        } else {
            [R::ZERO; 3]
        }
    }
}

/// Gravity of the q forms, Galerkin weighted: node i of the element receives
/// `g (A/12)(H_i + ΣH) ∇η*` (docs/numerics.md §1.1, consistent mass on H).
#[inline]
fn gravity_q<R: Real>(el: &StageElement<R>, g: R, adt: R) -> [[R; 2]; 3] {
    let hh = el.h;
    let hs = hh[0] + hh[1] + hh[2];
    let twelfth = R::ONE / R::from_f64(12.0);
    let w = g * el.area * twelfth;
    let mut out = [[R::ZERO; 2]; 3];
    for j in 0..3 {
        let f = adt * w * (hh[j] + hs);
        out[j] = [f * el.grad_eta[0], f * el.grad_eta[1]];
    }
    out
}

/// Arrest test of the q forms: qⁿ = Hⁿ uⁿ = 0.
#[inline]
fn q_at_rest<R: Real>(h: R, u: R, v: R) -> bool {
    h * u == R::ZERO && h * v == R::ZERO
}

/// The implicit friction factor of a node of depth `hn`, m, and unit discharge `s`, m²/s,
/// in a stage of length `adt`, s: the bed law and the wall sink `wall`, 1/m, in one solve
/// ([`Rheology::friction_factor_with`], or [`Rheology::quadratic_factor`] without a bed
/// law).
#[inline]
fn friction<R: Real>(law: &NodeLaw<'_, R>, hn: R, s: R, adt: R, wall: R) -> R {
    match law.friction {
        Some(rheo) => rheo.friction_factor_with(hn, s, adt, wall),
        None => Rheology::quadratic_factor(s, adt, wall),
    }
}

/// The velocity of the q forms: `f q`, desingularised by [`desing_factor`], then capped at
/// `cap` where `hn` is below the thin-node depth.
#[inline]
fn q_velocity<R: Real>(
    law: &NodeLaw<'_, R>,
    hn: R,
    (sx, sy): (R, R),
    adt: R,
    wall: R,
    cap: R,
) -> (R, R) {
    let f = friction(law, hn, (sx * sx + sy * sy).sqrt(), adt, wall);
    let fac = f * desing_factor(hn, law.h_min);
    let mut u = fac * sx;
    let mut v = fac * sy;
    if hn < law.thin {
        let s = (u * u + v * v).sqrt();
        if s > cap {
            let r = if s > R::ZERO { cap / s } else { R::ZERO };
            u *= r;
            v *= r;
        }
    }
    (u, v)
}

/// Central transfers (the provided [`MomentumTransfer::carried`]).
impl MomentumTransfer for Conservative {
    const VELOCITY: bool = false;
    const SWEEP: bool = false;
}

/// The wave sweep of a donor-form element of area `area`, m², and length `ell`, m, in a
/// step `dt`, s, at its wave speed `s_e = max(|uⁿ| + √(g Hⁿ))`, m/s: `(A/6) min(1, Δt
/// s_e/ℓ_e)`, m², the donor's share A/3 of the element over its two pairs, scaled by the
/// fraction a wave sweeps in Δt. Times the donor's Hⁿ it bounds a lumping transfer, so
/// thin films move per unit time, not per step (docs/stability.md finding 3).
#[inline]
pub(super) fn sweep<R: Real>(area: R, dt: R, s_e: R, ell: R) -> R {
    let sixth = R::ONE / R::from_f64(6.0);
    area * sixth * (dt * s_e / ell).min(R::ONE)
}

/// A lumping transfer `tw`, m³ (from i to j when positive), limited to `sweep` × the
/// donor's Hⁿ.
#[inline]
pub(super) fn sweep_limited<R: Real>(tw: R, sweep: R, h_i: R, h_j: R) -> R {
    if tw > R::ZERO {
        tw.min(sweep * h_i)
    } else if tw < R::ZERO {
        tw.max(-(sweep * h_j))
    } else {
        tw
    }
}

impl MomentumTransfer for ConservativeDonor {
    const VELOCITY: bool = false;
    const SWEEP: bool = true;

    /// Donor cell: `T_ij uⁿ` of the source node. A node's velocity from advection is then
    /// a convex combination of the uⁿ of itself and its sources.
    #[inline]
    fn carried<R: Real>(
        tp: R,
        ni: usize,
        nj: usize,
        _u: (&[R], &[R]),
        un: (&[R], &[R]),
    ) -> Option<(R, R)> {
        let d = if tp > R::ZERO { ni } else { nj };
        Some((tp * un.0[d], tp * un.1[d]))
    }
}

impl MomentumTransfer for Velocity {
    const VELOCITY: bool = true;
    const SWEEP: bool = false;

    #[inline]
    fn at_rest<R: Real>(_h: R, u: R, v: R) -> bool {
        u == R::ZERO && v == R::ZERO
    }

    /// `g ∫ N_i ∇η* = g (A/3) ∇η*` and the Galerkin group advection with linear u,
    /// `∫ N_i (u·∇)u = (1/24) Σ_k (1 + δ_ik) a_k`, `a_k = u_k Σ_j b_j u_j + v_k Σ_j c_j u_j`
    /// (docs/numerics.md §1.1).
    #[inline]
    fn element_source<R: Real>(el: &StageElement<R>, g: R, adt: R) -> [[R; 2]; 3] {
        let (b, c, uu, vv) = (el.b, el.c, el.u, el.v);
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
        let third = R::ONE / R::from_f64(3.0);
        let wg = g * el.area * third;
        let mut out = [[R::ZERO; 2]; 3];
        for j in 0..3 {
            let rx = (sx + ax[j]) * w24 + wg * el.grad_eta[0];
            let ry = (sy + ay[j]) * w24 + wg * el.grad_eta[1];
            out[j] = [adt * rx, adt * ry];
        }
        out
    }

    #[inline]
    fn lapidus_weight<R: Real>(_h_i: R, _h_j: R) -> R {
        R::ONE
    }

    #[inline]
    fn carried<R: Real>(
        _tp: R,
        _ni: usize,
        _nj: usize,
        _u: (&[R], &[R]),
        _un: (&[R], &[R]),
    ) -> Option<(R, R)> {
        None
    }

    #[inline]
    fn start_value<R: Real>(_h0: R, u0: R) -> R {
        u0
    }

    /// `f u` with the friction factor of the discharge `hn |u|`; no cap.
    #[inline]
    fn velocity<R: Real>(
        law: &NodeLaw<'_, R>,
        hn: R,
        (sx, sy): (R, R),
        adt: R,
        wall: R,
        _cap: R,
    ) -> (R, R) {
        let f = if law.friction.is_some() || wall > R::ZERO {
            friction(law, hn, hn * (sx * sx + sy * sy).sqrt(), adt, wall)
        } else {
            R::ONE
        };
        (f * sx, f * sy)
    }
}
