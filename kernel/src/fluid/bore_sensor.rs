//! The bore sensor of the shock and graph momentum forms
//! ([`MomentumForm::ConservativeShock`](super::MomentumForm),
//! [`MomentumForm::ConservativeGraph`](super::MomentumForm)): a per-element weight
//! θ_e ∈ [0, 1] of their diffusion on the velocity (the lumping's per step, the graph
//! viscosity per second), ~1 where a bore compresses the flow within a few elements and
//! O(h²) where the flow compresses smoothly.
//!
//! # Indicator
//! With the start-of-step velocity uⁿ linear on the element, `D = 2A ∇·uⁿ = Σ_k b_k u_k +
//! c_k v_k` (m²/s), the longest edge `L = max_k √(b_k² + c_k²)` (m; the edge opposite node
//! k has length √(b_k² + c_k²)) and the element's largest wave-speed scale
//! `s² = max_k (|u_k|² + g Hⁿ_k)` (m²/s²), the compression across the element relative to
//! the wave speed is
//!
//! ```text
//! r_e = max(0, −D) / (L s) = max(0, −ℓ_e ∇·uⁿ) / s,     ℓ_e = 2A / L,
//! θ_e = min(1, (r_e / κ)²),                               κ = BORE_COMPRESSION
//! ```
//!
//! r_e is the velocity jump across the element in units of the wave speed. A bore smeared
//! over a few elements carries a velocity jump of the order of the wave speed (Stoker
//! h_r/h_l = 0.1: Δu = 2.5 m/s against s ≈ 3 m/s; measured r_e up to 0.3 behind it), so
//! it is at full strength for r_e ≥ κ. Where the velocity is smooth, r_e = ℓ_e |∇·u| / s
//! = O(h) and θ_e = O(h²): the added viscosity, O(h) in
//! [`MomentumForm::ConservativeCompression`](super::MomentumForm), becomes O(h³), below
//! the scheme's own truncation error.
//!
//! θ_e is continuous in uⁿ and Hⁿ (the ramp starts from 0 with zero slope at ∇·u = 0, so
//! a round-off change of the sign of ∇·u changes θ_e by round-off squared); it is 0 for
//! uⁿ = 0 (a lake at rest stays exact) and needs no neighbour data, so it is computed in
//! the element pass from the element's own nodes, without storage.

use super::transfers::StageElement;
use crate::real::Real;

/// κ: the compression r_e = max(0, −ℓ_e ∇·uⁿ)/s at and above which the bore sensor is 1.
pub const BORE_COMPRESSION: f64 = 0.05;

/// The bore sensor θ_e (module doc) of element `el` from the start-of-step depth `h0`, m,
/// and velocity `(u0, v0)`, m/s, with gravity `g`, m/s².
#[inline]
pub(super) fn bore_sensor<R: Real>(
    el: &StageElement<R>,
    h0: &[R],
    (u0, v0): (&[R], &[R]),
    g: R,
) -> R {
    let n = el.nodes;
    element_bore_sensor(
        (el.b, el.c),
        [h0[n[0]], h0[n[1]], h0[n[2]]],
        (
            [u0[n[0]], u0[n[1]], u0[n[2]]],
            [v0[n[0]], v0[n[1]], v0[n[2]]],
        ),
        g,
    )
}

/// The bore sensor θ_e ∈ [0, 1] (module doc) of an element of P1 coefficients `(b, c)`,
/// m, with nodal depths `h`, m, and velocities `(u, v)`, m/s, under gravity `g`, m/s².
/// 0 where the velocity does not converge (∇·u ≥ 0) or is not a number.
#[inline]
pub fn element_bore_sensor<R: Real>(
    (b, c): ([R; 3], [R; 3]),
    h: [R; 3],
    (u, v): ([R; 3], [R; 3]),
    g: R,
) -> R {
    let d = b[0] * u[0] + b[1] * u[1] + b[2] * u[2] + c[0] * v[0] + c[1] * v[1] + c[2] * v[2];
    if !(d < R::ZERO) {
        return R::ZERO;
    }
    let mut l2 = R::ZERO;
    let mut s2 = R::ZERO;
    for k in 0..3 {
        l2 = l2.max(b[k] * b[k] + c[k] * c[k]);
        s2 = s2.max(u[k] * u[k] + v[k] * v[k] + g * h[k].max(R::ZERO));
    }
    let kappa = R::from_f64(BORE_COMPRESSION);
    // (r/κ)² = D² / (κ² L² s²), without square roots.
    let den = kappa * kappa * l2 * s2;
    let num = d * d;
    if num >= den {
        R::ONE
    } else {
        num / den
    }
}
