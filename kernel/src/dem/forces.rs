//! Pointwise force kernels of the solid phase: one function per force of paper eq 12.
//!
//! - buoyant weight, eq 14, with the submerged volume of a sphere cut by the free surface
//!   (a spherical cap: docs/numerics.md §7);
//! - fluid drag, eq 15, `F_FD = ½ A_w C_d ρ |u − v| (u − v)`, with the wetted frontal area
//!   `A_w` (πR² when submerged) and `C_d` a constant, Schiller–Naumann, or
//!   Schiller–Naumann fed with the Bingham-corrected Reynolds number (docs/numerics.md §6);
//! - the linear spring-dashpot normal force, eqs 16, 18, 19, with the damping chosen from a
//!   coefficient of restitution (docs/numerics.md §5.1), and its contact duration;
//! - the tangential spring with a Coulomb cap, eqs 17, 20, 21 (docs/numerics.md §5.3,
//!   Cundall–Strack).
//!
//! Each function is free of loops over particles, so it can be checked alone against
//! reference values. Units are SI throughout.

use crate::real::Real;
use nalgebra::Vector3;

/// π as a scalar of type `R`.
#[inline]
pub fn pi<R: Real>() -> R {
    R::from_f64(core::f64::consts::PI)
}

/// Euclidean norm `√(a·a)` through [`Real::sqrt`] (never an inherent float method).
#[inline]
pub fn norm<R: Real>(a: &Vector3<R>) -> R {
    a.dot(a).sqrt()
}

/// Volume of a sphere, m³: `4/3 π R³`.
#[inline]
pub fn sphere_volume<R: Real>(radius: R) -> R {
    R::from_f64(4.0 / 3.0) * pi::<R>() * radius * radius * radius
}

/// Volume (m³) and wetted frontal area (m²) of the part of a sphere of radius `radius`
/// (centre height `z`) that lies below the free surface `eta`, all in m.
///
/// The submerged part is a spherical cap of height `h = clamp(η − (z − R), 0, 2R)`:
/// `V = π h² (3R − h)/3`. Its frontal area is the circular segment of the sphere's
/// great circle below the surface, at `s = h − R` above the centre:
/// `A = R² (π/2 + asin(s/R)) + s √(R² − s²)` (docs/numerics.md §7). A fully submerged
/// sphere gets exactly `4/3 πR³` and `πR²`; one above the surface gets zeros.
pub fn submerged_cap<R: Real>(radius: R, z: R, eta: R) -> (R, R) {
    let two_r = radius + radius;
    let h = eta - (z - radius);
    if h >= two_r {
        return (sphere_volume(radius), pi::<R>() * radius * radius);
    }
    if h <= R::ZERO {
        return (R::ZERO, R::ZERO);
    }
    let three = R::from_f64(3.0);
    let vol = pi::<R>() * h * h * (three * radius - h) / three;
    let s = h - radius;
    let c = (radius * radius - s * s).max(R::ZERO).sqrt();
    // asin(s/R) = atan2(s, √(R² − s²)), well defined on the whole range |s| ≤ R.
    let half_pi = R::from_f64(core::f64::consts::FRAC_PI_2);
    let area = radius * radius * (half_pi + s.atan2(c)) + s * c;
    (vol, area.max(R::ZERO))
}

/// Buoyant weight, paper eq 14 with a partially submerged sphere: the vertical force (N,
/// positive up) `F_B,z = (ρ V_sub − m) g`, where `m` is the particle mass (kg), `ρ` the
/// fluid density (kg/m³), `V_sub` the submerged volume (m³) and `g` (m/s²) the gravity
/// magnitude. With `V_sub = 4/3πR³` this is eq 14; with `V_sub = 0` it is plain weight.
#[inline]
pub fn buoyant_weight<R: Real>(mass: R, fluid_density: R, submerged_volume: R, gravity: R) -> R {
    (fluid_density * submerged_volume - mass) * gravity
}

/// The drag law: how `C_d` of eq 15 is obtained (docs/numerics.md §6).
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum DragLaw<R> {
    /// A constant drag coefficient (dimensionless), as in the paper.
    Constant {
        /// `C_d`.
        cd: R,
    },
    /// Stokes' law, `C_d = 24/Re` (linear drag `3πμ d w`): the low-Re limit of
    /// Schiller–Naumann, with an exact exponential relaxation (used by the tests).
    Stokes {
        /// Dynamic viscosity μ, Pa·s.
        viscosity: R,
    },
    /// Schiller–Naumann: `C_d = 24/Re (1 + 0.15 Re^0.687)` for `Re ≤ 1000`, `0.44` above,
    /// `Re = ρ |u − v| d / μ`.
    SchillerNaumann {
        /// Dynamic viscosity μ, Pa·s.
        viscosity: R,
    },
    /// Schiller–Naumann with the Bingham-corrected Reynolds number of Ansley & Smith
    /// (1967), `Re* = ρ w d / [μ (1 + 7π/24 Bi)]`, `Bi = τ_y d/(μ w)` (docs/numerics.md §6).
    Bingham {
        /// Plastic (Bingham) viscosity μ, Pa·s.
        viscosity: R,
        /// Yield stress τ_y, Pa.
        yield_stress: R,
    },
}

/// The Reynolds number above which Schiller–Naumann's `C_d` is held at 0.44.
const SN_RE_CAP: f64 = 1000.0;
/// Schiller–Naumann's high-Re drag coefficient.
const SN_CD_CAP: f64 = 0.44;

/// The drag of eq 15 as a linear law `F = D (u − v)` about the current relative velocity.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct DragCoefficient<R> {
    /// `D = ½ A_w C_d ρ |w|`, kg/s: the force per unit relative velocity, so that
    /// `F_FD = D w` exactly reproduces eq 15 at the relative velocity `w`.
    pub d: R,
    /// `dF/d|w|` of the rate-dependent (viscous and inertial) part, kg/s: sets the drag
    /// relaxation time `m / (dF/d|w|)` that limits the DEM sub-step (docs/numerics.md
    /// §5.2). The yield part of the Bingham law (constant magnitude) is left out of it.
    pub slope: R,
}

/// Drag coefficient of eq 15 at relative speed `w = |u − v|` (m/s), for a sphere of
/// diameter `diameter` (m) with wetted frontal area `area` (m²) in fluid of density
/// `rho` (kg/m³). Returns [`DragCoefficient`]; `F_FD = d · (u − v)`.
///
/// Written without `1/Re` so that it is finite at `w = 0`: `½ A C_d ρ w` with
/// `C_d = 24/Re (…)` is `12 A μ_eff/d (…)`.
pub fn drag_coefficient<R: Real>(
    law: &DragLaw<R>,
    area: R,
    diameter: R,
    rho: R,
    w: R,
) -> DragCoefficient<R> {
    let half = R::from_f64(0.5);
    let twelve = R::from_f64(12.0);
    match *law {
        DragLaw::Constant { cd } => DragCoefficient {
            d: half * area * cd * rho * w,
            slope: area * cd * rho * w,
        },
        DragLaw::Stokes { viscosity } => {
            let d = twelve * area * viscosity / diameter;
            DragCoefficient { d, slope: d }
        }
        DragLaw::SchillerNaumann { viscosity } => {
            schiller_naumann(area, diameter, rho, w, viscosity, R::ZERO)
        }
        DragLaw::Bingham {
            viscosity,
            yield_stress,
        } => schiller_naumann(area, diameter, rho, w, viscosity, yield_stress),
    }
}

/// Schiller–Naumann with an optional Bingham correction (`yield_stress = 0`: plain).
fn schiller_naumann<R: Real>(
    area: R,
    diameter: R,
    rho: R,
    w: R,
    viscosity: R,
    yield_stress: R,
) -> DragCoefficient<R> {
    let half = R::from_f64(0.5);
    let twelve = R::from_f64(12.0);
    // μ_eff w = μ w + (7π/24) τ_y d: the Ansley-Smith effective viscosity times w.
    let k_bi = R::from_f64(7.0 * core::f64::consts::PI / 24.0);
    let mu_w = viscosity * w + k_bi * yield_stress * diameter;
    // Re* = ρ w d / μ_eff = ρ w² d / (μ_eff w).
    let re = if mu_w > R::ZERO {
        rho * w * w * diameter / mu_w
    } else {
        R::ZERO
    };
    if re > R::from_f64(SN_RE_CAP) {
        let cd = R::from_f64(SN_CD_CAP);
        return DragCoefficient {
            d: half * area * cd * rho * w,
            slope: area * cd * rho * w,
        };
    }
    let c015 = R::from_f64(0.15);
    let p = R::from_f64(0.687);
    // Re^0.687 as exp(0.687 ln Re): libm's correctly rounded `pow` costs ~270
    // instructions, `exp` + `ln` ~100, for a difference of a few ulp.
    let corr = if re > R::ZERO {
        (p * re.ln()).exp()
    } else {
        R::ZERO
    };
    // F = 12 A (μ_eff w)/d (1 + 0.15 Re^0.687); D = F / w.
    let visc = twelve * area * viscosity / diameter;
    let yield_force = twelve * area * k_bi * yield_stress;
    let d = if w > R::ZERO {
        (visc + yield_force / w) * (R::ONE + c015 * corr)
    } else {
        visc
    };
    // dF/dw of the viscous part: 12Aμ/d (1 + 0.15·1.687 Re^0.687) (Re ∝ w for μ-only).
    let slope = visc * (R::ONE + c015 * R::from_f64(1.687) * corr);
    DragCoefficient { d, slope }
}

/// The normal spring-dashpot of one contact (eqs 16, 18, 19).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct NormalModel<R> {
    /// Normal stiffness `K_N`, N/m.
    pub k_n: R,
    /// Normal damping `C_N`, N·s/m.
    pub c_n: R,
}

/// `C_N` for a given `K_N` (N/m), reduced mass `m*` (kg) and `ln e` (docs/numerics.md
/// §5.1, LIGGGHTS `normal_model_hooke`): `C_N = 2|ln e| √(m* K_N) / √(π² + ln²e)`.
#[inline]
pub fn damping_from_restitution<R: Real>(k_n: R, m_star: R, ln_e: R) -> R {
    let two = R::from_f64(2.0);
    two * ln_e.abs() * (m_star * k_n).sqrt() / (pi::<R>() * pi::<R>() + ln_e * ln_e).sqrt()
}

/// `K_N` and `C_N` giving a contact of duration `t_c` (s) and restitution `e` for reduced
/// mass `m*` (kg) (docs/numerics.md §5.1): `K_N = m* (π² + ln²e)/t_c²`,
/// `C_N = −2 m* ln e / t_c`.
#[inline]
pub fn model_from_duration<R: Real>(t_c: R, m_star: R, ln_e: R) -> NormalModel<R> {
    let two = R::from_f64(2.0);
    NormalModel {
        k_n: m_star * (pi::<R>() * pi::<R>() + ln_e * ln_e) / (t_c * t_c),
        c_n: -two * m_star * ln_e / t_c,
    }
}

/// Contact duration `t_c = π / (ω_n √(1 − ζ²))` (s) of a linear spring-dashpot with
/// stiffness `k_n` (N/m), reduced mass `m_star` (kg) and `ln e` (docs/numerics.md §5.1),
/// where `ω_n = √(K_N/m*)` and `ζ = −ln e/√(π² + ln²e)`.
#[inline]
pub fn contact_duration<R: Real>(k_n: R, m_star: R, ln_e: R) -> R {
    let pi2 = pi::<R>() * pi::<R>();
    let zeta2 = ln_e * ln_e / (pi2 + ln_e * ln_e);
    let omega = (k_n / m_star).sqrt();
    pi::<R>() / (omega * (R::ONE - zeta2).sqrt())
}

/// Normal force magnitude of one contact, eqs 16, 18, 19: returns `(F_NC, F_N)` in N, the
/// elastic part `K_N δ` and the total `K_N δ + C_N δ̇`, for overlap `δ` (m) and overlap
/// rate `δ̇` (m/s, positive while approaching). The total is not clipped at zero, so a
/// slightly attractive force at the end of a damped contact is kept: that is what makes
/// the rebound ratio equal `e` exactly (docs/numerics.md §5.1; LIGGGHTS' `limitForce`
/// would raise it).
#[inline]
pub fn normal_force<R: Real>(model: &NormalModel<R>, overlap: R, overlap_rate: R) -> (R, R) {
    let f_nc = model.k_n * overlap;
    (f_nc, f_nc + model.c_n * overlap_rate)
}

/// Tangential force of one contact, eqs 17, 20, 21 (docs/numerics.md §5.3,
/// Cundall–Strack), updating the accumulated tangential displacement `xi` (m) in place.
///
/// `v_rel` is the relative velocity of the particle with respect to the other body (m/s),
/// `n` the unit contact normal, `dt` the sub-step (s), `k_t` the tangential stiffness
/// (N/m), `c_t` an optional tangential dashpot (N·s/m; the paper has none, `F_TD = 0`),
/// `cap` the Coulomb limit `μ_f F_NC` (N). Steps: `ξ += v_t dt` with
/// `v_t = v_rel − (v_rel·n) n`; `ξ −= (ξ·n) n`; `F_T = −K_T ξ − C_T v_t`; if
/// `|F_T| > cap`, `F_T ← cap F_T/|F_T|` and `ξ ← −(F_T + C_T v_t)/K_T`. Returns `F_T` (N)
/// on the particle.
#[inline]
pub fn tangential_force<R: Real>(
    xi: &mut Vector3<R>,
    v_rel: &Vector3<R>,
    n: &Vector3<R>,
    dt: R,
    k_t: R,
    c_t: R,
    cap: R,
) -> Vector3<R> {
    let v_t = v_rel - n * v_rel.dot(n);
    *xi += v_t * dt;
    *xi -= n * xi.dot(n);
    let mut f_t = *xi * (-k_t) - v_t * c_t;
    let mag2 = f_t.dot(&f_t);
    let cap = cap.max(R::ZERO);
    if mag2 > cap * cap {
        let mag = mag2.sqrt();
        f_t *= cap / mag;
        *xi = (f_t + v_t * c_t) * (-R::ONE / k_t);
    }
    f_t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cap_limits() {
        let r = 0.5f64;
        let (v, a) = submerged_cap(r, 0.0, 10.0);
        assert_eq!(v, sphere_volume(r));
        assert_eq!(a, core::f64::consts::PI * 0.25);
        assert_eq!(submerged_cap(r, 0.0, -1.0), (0.0, 0.0));
        // Half submerged: half volume, half area.
        let (v, a) = submerged_cap(r, 0.0, 0.0);
        assert!((v - 0.5 * sphere_volume(r)).abs() < 1e-15);
        assert!((a - 0.5 * core::f64::consts::PI * 0.25).abs() < 1e-15);
    }

    #[test]
    fn restitution_round_trip() {
        let e = 0.5f64;
        let ln_e = Real::ln(e);
        let m = model_from_duration(1e-3, 2.0, ln_e);
        let c = damping_from_restitution(m.k_n, 2.0, ln_e);
        assert!((c - m.c_n).abs() < 1e-9 * c);
        assert!((contact_duration(m.k_n, 2.0, ln_e) - 1e-3).abs() < 1e-15);
    }
}
