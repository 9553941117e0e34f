//! An upper bound of the maximum wave speed of the one-dimensional shallow-water Riemann
//! problem, as the graph viscosity of [`MomentumForm::ConservativeGraph`](super::MomentumForm)
//! uses it per pair of nodes (Guermond & Popov, J. Comput. Phys. 321, 2016, for the Euler
//! equations; the shallow-water form in Azerad, Guermond & Popov, SIAM J. Numer. Anal.
//! 55(6), 2017). Derivation and its proof of the bound: docs/numerics.md §1.6.
//!
//! # The Riemann problem
//! Left state (h_L, u_L), right state (h_R, u_R) (depth, m; velocity along the direction
//! of the problem, m/s), c_Z = √(g h_Z). The middle depth h* is the root of
//!
//! ```text
//! φ(h) = f(h, h_L) + f(h, h_R) + u_R − u_L,
//! f(h, h_Z) = 2(√(gh) − c_Z)                      h ≤ h_Z  (rarefaction)
//!           = (h − h_Z) √(g (h + h_Z) / (2 h h_Z))  h > h_Z  (shock)
//! ```
//!
//! and every wave speed lies in [λ₁, λ₂], the speeds of the outer edges of the two waves:
//!
//! ```text
//! λ₁(h*) = u_L − c_L √((1 + (h* − h_L)₊ / h_L)(1 + (h* − h_L)₊ / (2 h_L))),
//! λ₂(h*) = u_R + c_R √((1 + (h* − h_R)₊ / h_R)(1 + (h* − h_R)₊ / (2 h_R))),
//! λ_max  = max((λ₁)₋, (λ₂)₊)     ((z)₋ = max(−z, 0), (z)₊ = max(z, 0)).
//! ```
//!
//! # The two-rarefaction bound
//! The shock branch of f lies above the rarefaction branch continued past h_Z, so φ ≥ φ_RR
//! (φ with both branches taken as rarefactions) and, both increasing, h* ≤ h_RR, the root
//! of φ_RR:
//!
//! ```text
//! √(g h_RR) = ((c_L + c_R)/2 − (u_R − u_L)/4)₊ .
//! ```
//!
//! λ₁ decreases and λ₂ increases with h*, so λ_max(h_RR) ≥ λ_max(h*): an upper bound,
//! exact when both waves are rarefactions (h_RR ≤ min(h_L, h_R), then h_RR = h*) and when
//! the flow separates into a dry middle (h_RR = h* = 0).
//!
//! # Tightened where a shock forms
//! Where h_RR > min(h_L, h_R), h_RR can be far above h* (a strong bore into a thin layer:
//! λ_max(h_RR) up to 9 × the true speed). φ is concave (both branches are, and they join
//! with equal slope), so the Newton step from h_RR lands at a ≤ h* and the chord of φ
//! from a to h_RR crosses zero at r ≥ h*: λ_max(r), within 1 % of the true speed, is used
//! where φ(r) ≥ 0 confirms it in the arithmetic, λ_max(h_RR) elsewhere.
//!
//! # Dry states
//! A dry side (h = 0) carries no velocity: the solution is one rarefaction from the wet
//! side onto the dry bed, its front moving at u − 2c away from the water and its head at
//! u + c into it. With h_L = 0 the speeds are [u_R − 2c_R, u_R + c_R], with h_R = 0 they
//! are [u_L − c_L, u_L + 2c_L]: exact, whatever velocity the dry node holds.

use crate::real::Real;

/// The upper bound λ_max(h_RR) (module doc), m/s, of the maximum wave speed of the
/// shallow-water Riemann problem with left state depth `h_l`, m, and velocity `u_l`, m/s,
/// and right state `h_r`, `u_r`, under gravity `g`, m/s². Velocities are the components
/// along the direction from the left to the right state. Negative depths count as dry;
/// 0 when both sides are dry.
#[inline]
pub fn max_wave_speed<R: Real>(g: R, (h_l, u_l): (R, R), (h_r, u_r): (R, R)) -> R {
    let h_l = h_l.max(R::ZERO);
    let h_r = h_r.max(R::ZERO);
    let left = (h_l, u_l, (g * h_l).sqrt());
    let right = (h_r, u_r, (g * h_r).sqrt());
    max_wave_speed_c(g, left, right)
}

/// [`max_wave_speed`] from the left and right `(h, u, c)`, with h ≥ 0, m, the velocity
/// along the direction of the problem, m/s, and c = √(g h), m/s, given.
#[inline]
pub(super) fn max_wave_speed_c<R: Real>(
    g: R,
    (h_l, u_l, c_l): (R, R, R),
    (h_r, u_r, c_r): (R, R, R),
) -> R {
    let two = R::from_f64(2.0);
    if !(h_l > R::ZERO) {
        if !(h_r > R::ZERO) {
            return R::ZERO;
        }
        return (two * c_r - u_r).max(u_r + c_r).max(R::ZERO);
    }
    if !(h_r > R::ZERO) {
        return (c_l - u_l).max(u_l + two * c_l).max(R::ZERO);
    }
    let half = R::from_f64(0.5);
    let quarter = R::from_f64(0.25);
    let s = (half * (c_l + c_r) - quarter * (u_r - u_l)).max(R::ZERO);
    let h_rr = s * s / g;
    let left = (h_l, c_l);
    let right = (h_r, c_r);
    let h_star = if h_rr > h_l.min(h_r) {
        middle_depth_bound(g, h_rr, left, right, u_r - u_l)
    } else {
        h_rr
    };
    let lambda_1 = u_l - outer_factor(g, h_star, h_l, c_l);
    let lambda_2 = u_r + outer_factor(g, h_star, h_r, c_r);
    (-lambda_1).max(lambda_2).max(R::ZERO)
}

/// The tightened upper bound of h* (module doc) from the two-rarefaction bound `h_rr` >
/// min(h_L, h_R), m, the sides `(h, c)` and `du` = u_R − u_L, m/s: φ is concave and
/// increasing, so the Newton step from h_RR lands at or below h*, and the chord of φ
/// from there to h_RR crosses zero at or above h*; that crossing r, where φ(r) ≥ 0 as
/// computed, else h_RR.
#[inline]
fn middle_depth_bound<R: Real>(g: R, h_rr: R, left: (R, R), right: (R, R), du: R) -> R {
    let phi = |h: R| wave_curve(g, h, left) + wave_curve(g, h, right) + du;
    let phi_b = phi(h_rr);
    let slope = wave_curve_slope(g, h_rr, left) + wave_curve_slope(g, h_rr, right);
    let a = (h_rr - phi_b / slope).max(R::ZERO);
    let phi_a = phi(a);
    let rise = phi_b - phi_a;
    if !(rise > R::ZERO) || !(phi_b > R::ZERO) {
        return h_rr;
    }
    let r = (h_rr - phi_b * (h_rr - a) / rise).max(a);
    // The crossing is accepted only as far as the arithmetic confirms it, φ(r) ≥ 0: where
    // h* is below the rounding of h_RR (a side of 1e-12 of the other's depth in f32) the
    // Newton step and the chord lose it, and h_RR stays.
    if r <= h_rr && phi(r) >= R::ZERO {
        r
    } else {
        h_rr
    }
}

/// f(h, h_Z) of the module doc, m/s, at depth `h` ≥ 0, m, for the side `(h_Z, c_Z)`:
/// the velocity change across the wave from that side to the middle depth h.
#[inline]
fn wave_curve<R: Real>(g: R, h: R, (hz, cz): (R, R)) -> R {
    if h > hz {
        let half = R::from_f64(0.5);
        (h - hz) * (half * g * (h + hz) / (h * hz)).sqrt()
    } else {
        R::from_f64(2.0) * ((g * h).sqrt() - cz)
    }
}

/// ∂f/∂h of [`wave_curve`], 1/s·m/m, at depth `h` > 0, m: √(g/h) on the rarefaction
/// branch, `√g (2h² + h h_Z + h_Z²) / (2 √(2 h_Z) h^{3/2} √(h + h_Z))` on the shock
/// branch (equal at h = h_Z).
#[inline]
fn wave_curve_slope<R: Real>(g: R, h: R, (hz, _cz): (R, R)) -> R {
    if h > hz {
        let two = R::from_f64(2.0);
        let num = g.sqrt() * (two * h * h + h * hz + hz * hz);
        num / (two * (two * hz).sqrt() * h * (h * (h + hz)).sqrt())
    } else {
        (g / h).sqrt()
    }
}

/// The speed of the outer edge of the wave between the middle depth `h_star` and a side
/// of depth `h` > 0 and celerity `c`, relative to that side's velocity, m/s: c for a
/// rarefaction (h* ≤ h), the shock's `√(g h* (h* + h) / (2h))` otherwise.
#[inline]
fn outer_factor<R: Real>(g: R, h_star: R, h: R, c: R) -> R {
    if h_star > h {
        let half = R::from_f64(0.5);
        (half * g * h_star * (h_star + h) / h).sqrt()
    } else {
        c
    }
}
