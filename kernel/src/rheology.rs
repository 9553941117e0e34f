//! Rheology of the mud: friction slopes and the implicit friction update.
//!
//! # Equations
//! The depth-averaged momentum equations (paper eqs 2-3) lose momentum to the bed through
//! the friction slope `S_f`. In conservative form, with `q = H V` the unit discharge,
//!
//! ```text
//! ∂q/∂t + … = −g H S_f(H, V) · V/|V|
//! ```
//!
//! The paper writes its slopes per component (eqs 5-6, 9-10), which makes the yield term
//! act on each axis with no sign; like docs/numerics.md §0 we apply every law along the
//! velocity direction with the speed `|V|` (isotropic, frame independent):
//!
//! | kind | `S_f(H, V)` | source |
//! |---|---|---|
//! | [`RheologyKind::Manning`] | `n² V² / H^{4/3}` (n = 0: frictionless) | Manning |
//! | [`RheologyKind::Chezy`] | `V² / (C² H) + n² V² / H^{4/3}` | Chézy |
//! | [`RheologyKind::Newtonian`] | `3 μ V / (ρ g H²) + n² V² / H^{4/3}` | laminar sheet + Manning |
//! | [`RheologyKind::Bingham`] | `τy / (ρ g H) + 3 μ V / (ρ g H²) + n² V² / H^{4/3}` | paper eq 5-6 (O'Brien & Julien 1985) |
//! | [`RheologyKind::Cross`] | `μ_eff(γ̇) γ̇ / (ρ g H) + n² V² / H^{4/3}`, `γ̇ = 3V/H` | paper eqs 9-11 |
//! | [`RheologyKind::BinghamSheet`] | `τ_b(H, V) / (ρ g H) + n² V² / H^{4/3}`, `2τ_b³ − (3τy + 6μV/H) τ_b² + τy³ = 0` | exact uniform laminar Bingham sheet (Buckingham-Reiner; docs/numerics.md §3.1) |
//! | [`RheologyKind::Voellmy`] | `μ_C + V² / (ξ H)` | Voellmy: Coulomb μ plus turbulent ξ (the RAMMS parameters; docs/numerics.md §4.5) |
//! | [`RheologyKind::HerschelBulkley`] | `τ_b(H, V) / (ρ g H) + n² V² / H^{4/3}`, `V = H δ^{1+1/n} (δ/(1/n+2) + τy/(1/n+1)) / (K^{1/n} τ_b²)`, `δ = τ_b − τy` | exact uniform Herschel–Bulkley sheet (τy, K, n; docs/numerics.md §4.5) |
//!
//! The paper's eq 5 is exact only at rest and without yield: for a flowing sheet the
//! exact bed stress tends to `1.5 τy + 3μV/H`, so eq 5 under-resists by up to `τy/2`
//! (docs/numerics.md §3.1). [`RheologyKind::BinghamSheet`] uses the exact stress, whose root
//! `τ_b ≥ τy` gives the speed in closed form, `V = τ_b H (1 − ξ)² (2 + ξ) / (6μ)` with
//! `ξ = τy/τ_b`; it stops the flow exactly like eq 5 (`τ_b = τy` at rest).
//! [`RheologyKind::HerschelBulkley`] generalises it to the shear-thinning or -thickening
//! sheet `τ = τy + K γ̇ⁿ` (n = 1, K = μ is the Bingham sheet) by the same route: the speed
//! is explicit in the excess bed stress `δ`, which is found by a bracketed Newton
//! iteration.
//!
//! The Voellmy law's Coulomb part `μ_C ρ g H` is a yield stress proportional to the depth:
//! the friction update treats it exactly like τy (an impulse `Δt μ_C g H` per unit
//! density that can cancel the momentum but never reverse it), and [`Rheology::has_yield`]
//! reports it, so the solver's arrest of fully resting elements applies to it as to a
//! Bingham deposit. The shallow-water equations of the kernel are the small-slope form
//! (hydrostatic pressure ρ g H, bed source g H ∇z_b), so the Coulomb normal stress is
//! ρ g H, i.e. `cos θ = 1` within that approximation (docs/numerics.md §4.5).
//!
//! with the Cross viscosity (paper eq 11, 11b)
//! `μ_eff = (μ0 + μ∞ K_B γ̇) / (1 + K_B γ̇)`, `K_B = μ0/τy`, `μ∞ = μ`, `μ0 = 1000 μ`.
//!
//! Properties follow from the volume concentration by O'Brien & Julien (1988) (paper eqs
//! 7-8): `μ = α1 exp(β1 Cv)`, `τy = α2 exp(β2 Cv)`; the paper prints "β2 = 17.3" for what
//! is β1 (docs/numerics.md §0). [`ConcentrationLaw::PAPER_KAOLINITE`] reproduces the
//! paper's Table 1.
//!
//! # The friction update
//! Friction is integrated implicitly (docs/numerics.md §4.3): given the momentum `q*`
//! after the explicit part of a stage of length `Δt`, the new momentum keeps the direction
//! of `q*` and its magnitude `s` solves
//!
//! ```text
//! s + Δt · D(s) = |q*| − Δt τy/ρ,     D(s) = τ_visc(s/H)/ρ + g n² s² / H^{7/3}
//! ```
//!
//! with `s = 0` when the right side is not positive. `D` is zero at rest and increasing,
//! so the root is unique and lies in `[0, |q*|]`: friction can stop a flow (the yield
//! stress arrests it exactly) but can never reverse it or speed it up, whatever `H`, `Δt`
//! or the parameters. For Manning, Newtonian and Bingham `D` is a quadratic and the root
//! is closed form; for Cross it is found by a safeguarded Newton iteration with a fixed
//! iteration cap (deterministic). In a steady state the update reproduces the friction law
//! exactly, so uniform flow on a slope runs at the law's own speed
//! ([`Rheology::uniform_speed`]).

use crate::error::{Error, Result};
use crate::real::Real;

/// Standard gravity, m/s².
pub const GRAVITY: f64 = 9.81;

/// O'Brien & Julien (1988) property laws, paper eqs 7-8 (SI units).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ConcentrationLaw {
    /// α1, Pa·s.
    pub alpha1: f64,
    /// β1, dimensionless.
    pub beta1: f64,
    /// α2, Pa.
    pub alpha2: f64,
    /// β2, dimensionless.
    pub beta2: f64,
}

impl ConcentrationLaw {
    /// The kaolinite-water coefficients of the paper's flume experiments:
    /// α1 = 0.621e-3 Pa·s, β1 = 17.3, α2 = 0.002 Pa, β2 = 40.2.
    pub const PAPER_KAOLINITE: ConcentrationLaw = ConcentrationLaw {
        alpha1: 0.621e-3,
        beta1: 17.3,
        alpha2: 0.002,
        beta2: 40.2,
    };

    /// Dynamic viscosity μ(Cv) = α1 exp(β1 Cv), Pa·s (paper eq 7). `cv` is a fraction.
    pub fn viscosity<R: Real>(&self, cv: R) -> R {
        R::from_f64(self.alpha1) * (R::from_f64(self.beta1) * cv).exp()
    }

    /// Yield stress τy(Cv) = α2 exp(β2 Cv), Pa (paper eq 8). `cv` is a fraction.
    pub fn yield_stress<R: Real>(&self, cv: R) -> R {
        R::from_f64(self.alpha2) * (R::from_f64(self.beta2) * cv).exp()
    }
}

/// Which friction law the fluid obeys.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum RheologyKind {
    /// Turbulent Manning friction only (clear water); frictionless with n = 0.
    Manning,
    /// Turbulent Chézy friction `S_f = V²/(C² H)` (clear water), plus Manning.
    Chezy,
    /// Laminar Newtonian sheet plus Manning.
    Newtonian,
    /// Bingham plastic plus Manning (paper eqs 5-6).
    Bingham,
    /// Cross-regularised Bingham plus Manning (paper eqs 9-11).
    Cross,
    /// Bingham plastic with the exact bed stress of a uniform laminar sheet (the
    /// Buckingham-Reiner cubic, docs/numerics.md §3.1) instead of eq 5's approximation,
    /// plus Manning.
    BinghamSheet,
    /// Voellmy: Coulomb friction μ_C plus the turbulent term `V²/(ξ H)` (RAMMS μ, ξ).
    Voellmy,
    /// Herschel–Bulkley `τ = τy + K γ̇ⁿ` with the exact bed stress of a uniform sheet,
    /// plus Manning.
    HerschelBulkley,
}

impl RheologyKind {
    /// Lower-case name as used in scene files.
    pub fn name(self) -> &'static str {
        match self {
            RheologyKind::Manning => "manning",
            RheologyKind::Chezy => "chezy",
            RheologyKind::Newtonian => "newtonian",
            RheologyKind::Bingham => "bingham",
            RheologyKind::Cross => "cross",
            RheologyKind::BinghamSheet => "bingham-sheet",
            RheologyKind::Voellmy => "voellmy",
            RheologyKind::HerschelBulkley => "herschel-bulkley",
        }
    }
}

/// Parameters of a friction law, all SI.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Rheology<R> {
    /// The law.
    pub kind: RheologyKind,
    /// Mixture density ρ, kg/m³.
    pub density: R,
    /// Dynamic viscosity μ (Bingham plastic viscosity, Cross μ∞), Pa·s.
    pub viscosity: R,
    /// Yield stress τy, Pa (Bingham; Cross uses it only through `K_B`).
    pub yield_stress: R,
    /// Manning roughness n, s/m^{1/3}; 0 disables the turbulent term.
    pub manning_n: R,
    /// Chézy coefficient C, m^{1/2}/s, of [`RheologyKind::Chezy`] (0 for every other law).
    pub chezy_c: R,
    /// Cross zero-shear viscosity μ0, Pa·s (default 1000 μ, paper eq 11b).
    pub cross_mu0: R,
    /// Cross infinite-shear viscosity μ∞, Pa·s (default μ).
    pub cross_mu_inf: R,
    /// Cross time constant K_B, s (default μ0/τy).
    pub cross_kb: R,
    /// Gravity g, m/s².
    pub gravity: R,
    /// Width B, m, of a narrow channel whose two side walls resist the flow
    /// (docs/numerics.md §2.7); 0 = no side walls. Newtonian, Bingham and Bingham-sheet
    /// laws only.
    pub side_wall_width: R,
    /// Coulomb friction coefficient μ_C of [`RheologyKind::Voellmy`] (RAMMS μ),
    /// dimensionless (0 for every other law).
    pub coulomb_mu: R,
    /// Turbulent friction coefficient ξ of [`RheologyKind::Voellmy`] (RAMMS ξ), m/s²
    /// (0 for every other law).
    pub voellmy_xi: R,
    /// Consistency K of [`RheologyKind::HerschelBulkley`], Pa·sⁿ (0 for every other law).
    pub hb_consistency: R,
    /// Flow index n of [`RheologyKind::HerschelBulkley`], dimensionless (0 for every other
    /// law).
    pub hb_exponent: R,
}

/// Largest number of Newton iterations of the Cross friction update. The iteration is
/// bracketed, so this bounds the cost, not the correctness; 60 halvings reach f64
/// resolution from any bracket.
const CROSS_MAX_ITER: usize = 60;

impl<R: Real> Rheology<R> {
    fn base(kind: RheologyKind, density: R, viscosity: R, yield_stress: R, manning_n: R) -> Self {
        let mu0 = viscosity * R::from_f64(1000.0);
        let kb = if yield_stress > R::ZERO {
            mu0 / yield_stress
        } else {
            R::ZERO
        };
        Rheology {
            kind,
            density,
            viscosity,
            yield_stress,
            manning_n,
            chezy_c: R::ZERO,
            cross_mu0: mu0,
            cross_mu_inf: viscosity,
            cross_kb: kb,
            gravity: R::from_f64(GRAVITY),
            side_wall_width: R::ZERO,
            coulomb_mu: R::ZERO,
            voellmy_xi: R::ZERO,
            hb_consistency: R::ZERO,
            hb_exponent: R::ZERO,
        }
    }

    /// Voellmy friction of Coulomb coefficient `coulomb_mu` (dimensionless) and turbulent
    /// coefficient `xi`, m/s²: bed stress `μ_C ρ g H + ρ g V²/ξ`.
    pub fn voellmy(density: R, coulomb_mu: R, xi: R) -> Self {
        let mut r = Self::base(RheologyKind::Voellmy, density, R::ZERO, R::ZERO, R::ZERO);
        r.coulomb_mu = coulomb_mu;
        r.voellmy_xi = xi;
        r
    }

    /// Herschel–Bulkley `τ = τy + K γ̇ⁿ` (yield stress τy, Pa; consistency K, Pa·sⁿ; flow
    /// index n) with the exact sheet bed stress, plus Manning.
    pub fn herschel_bulkley(density: R, yield_stress: R, k: R, n: R, manning_n: R) -> Self {
        let mut r = Self::base(
            RheologyKind::HerschelBulkley,
            density,
            R::ZERO,
            yield_stress,
            manning_n,
        );
        r.hb_consistency = k;
        r.hb_exponent = n;
        r
    }

    /// Manning friction only; `density` only scales reported stresses.
    pub fn manning(density: R, manning_n: R) -> Self {
        Self::base(RheologyKind::Manning, density, R::ZERO, R::ZERO, manning_n)
    }

    /// Chézy friction of coefficient `chezy_c`, m^{1/2}/s; `density` only scales reported
    /// stresses.
    pub fn chezy(density: R, chezy_c: R) -> Self {
        let mut r = Self::base(RheologyKind::Chezy, density, R::ZERO, R::ZERO, R::ZERO);
        r.chezy_c = chezy_c;
        r
    }

    /// Laminar Newtonian plus Manning.
    pub fn newtonian(density: R, viscosity: R, manning_n: R) -> Self {
        Self::base(
            RheologyKind::Newtonian,
            density,
            viscosity,
            R::ZERO,
            manning_n,
        )
    }

    /// Bingham plastic plus Manning (paper eqs 5-6).
    pub fn bingham(density: R, viscosity: R, yield_stress: R, manning_n: R) -> Self {
        Self::base(
            RheologyKind::Bingham,
            density,
            viscosity,
            yield_stress,
            manning_n,
        )
    }

    /// Bingham with the exact laminar-sheet bed stress (docs/numerics.md §3.1) plus Manning.
    pub fn bingham_sheet(density: R, viscosity: R, yield_stress: R, manning_n: R) -> Self {
        Self::base(
            RheologyKind::BinghamSheet,
            density,
            viscosity,
            yield_stress,
            manning_n,
        )
    }

    /// Cross plus Manning (paper eqs 9-11) with the paper's defaults μ0 = 1000 μ,
    /// μ∞ = μ, K_B = μ0/τy; override the public fields to change them.
    pub fn cross(density: R, viscosity: R, yield_stress: R, manning_n: R) -> Self {
        Self::base(
            RheologyKind::Cross,
            density,
            viscosity,
            yield_stress,
            manning_n,
        )
    }

    /// Checks that every parameter is finite and in range for the chosen law.
    pub fn validate(&self) -> Result<()> {
        let fields = [
            (self.density, "density"),
            (self.viscosity, "viscosity"),
            (self.yield_stress, "yield_stress"),
            (self.manning_n, "manning_n"),
            (self.chezy_c, "chezy_c"),
            (self.cross_mu0, "cross_mu0"),
            (self.cross_mu_inf, "cross_mu_inf"),
            (self.cross_kb, "cross_kb"),
            (self.gravity, "gravity"),
            (self.side_wall_width, "side_wall_width"),
            (self.coulomb_mu, "coulomb_mu"),
            (self.voellmy_xi, "voellmy_xi"),
            (self.hb_consistency, "hb_consistency"),
            (self.hb_exponent, "hb_exponent"),
        ];
        for (i, (v, name)) in fields.iter().enumerate() {
            if !v.is_finite() {
                return Err(Error::NonFinite {
                    what: name,
                    index: i,
                });
            }
            if *v < R::ZERO {
                return Err(Error::BadParameter {
                    what: name,
                    expected: "a value >= 0",
                });
            }
        }
        if !(self.density > R::ZERO) {
            return Err(Error::BadParameter {
                what: "density",
                expected: "a value > 0 kg/m^3",
            });
        }
        if !(self.gravity > R::ZERO) {
            return Err(Error::BadParameter {
                what: "gravity",
                expected: "a value > 0 m/s^2",
            });
        }
        if self.kind == RheologyKind::BinghamSheet && !(self.viscosity > R::ZERO) {
            return Err(Error::BadParameter {
                what: "viscosity",
                expected: "a value > 0 Pa s (the bingham-sheet law needs a plastic viscosity)",
            });
        }
        if (self.kind == RheologyKind::Chezy) != (self.chezy_c > R::ZERO) {
            return Err(Error::BadParameter {
                what: "chezy_c",
                expected: "a value > 0 m^0.5/s for the chezy law, 0 for every other law",
            });
        }
        if self.side_wall_width > R::ZERO
            && !matches!(
                self.kind,
                RheologyKind::Newtonian | RheologyKind::Bingham | RheologyKind::BinghamSheet
            )
        {
            return Err(Error::BadParameter {
                what: "side_wall_width",
                expected: "side walls only with the newtonian, bingham or bingham-sheet law",
            });
        }
        if (self.kind == RheologyKind::Voellmy) != (self.voellmy_xi > R::ZERO) {
            return Err(Error::BadParameter {
                what: "voellmy_xi",
                expected: "a value > 0 m/s^2 for the voellmy law, 0 for every other law",
            });
        }
        if self.kind != RheologyKind::Voellmy && self.coulomb_mu > R::ZERO {
            return Err(Error::BadParameter {
                what: "coulomb_mu",
                expected: "0 except for the voellmy law",
            });
        }
        if self.kind == RheologyKind::HerschelBulkley
            && !(self.hb_consistency > R::ZERO && self.hb_exponent > R::ZERO)
        {
            return Err(Error::BadParameter {
                what: "hb_consistency",
                expected: "K > 0 Pa s^n and n > 0 for the herschel-bulkley law",
            });
        }
        if self.kind == RheologyKind::Cross && !(self.cross_mu0 > R::ZERO) {
            return Err(Error::BadParameter {
                what: "cross_mu0",
                expected: "a value > 0 Pa s (cross rheology needs a viscosity)",
            });
        }
        Ok(())
    }

    /// Whether the law has a yield stress that can arrest the flow exactly.
    pub fn has_yield(&self) -> bool {
        match self.kind {
            RheologyKind::Bingham | RheologyKind::BinghamSheet | RheologyKind::HerschelBulkley => {
                self.yield_stress > R::ZERO
            }
            RheologyKind::Voellmy => self.coulomb_mu > R::ZERO,
            _ => false,
        }
    }

    /// Speed of a uniform Herschel–Bulkley sheet of depth `h` under the bed stress
    /// `τ = τy + δ`, m/s, and its derivative in δ (docs/numerics.md §4.5):
    /// `V = h (δ/K)^{1/n} δ (δ/(1/n + 2) + τy/(1/n + 1)) / τ²`, `dV/dδ = (h (δ/K)^{1/n} −
    /// 2V)/τ`. Explicit in δ, so slow flows (τ ≈ τy) keep full precision.
    #[inline]
    fn hb_speed(&self, h: R, delta: R) -> (R, R) {
        let tau = self.yield_stress + delta;
        if !(tau > R::ZERO) || !(delta > R::ZERO) {
            return (R::ZERO, R::ZERO);
        }
        let m = R::ONE / self.hb_exponent;
        let p = Self::power(delta / self.hb_consistency, m);
        let bracket = delta / (m + R::from_f64(2.0)) + self.yield_stress / (m + R::ONE);
        let v = h * p * delta * bracket / (tau * tau);
        let dv = (h * p - R::from_f64(2.0) * v) / tau;
        (v, dv)
    }

    /// `x^p` for `x ≥ 0`, saturated to 0 and `R::MAX` where the result leaves
    /// `e^{±80}` (inside the `f32` range, so no backend's power overflows its exponent).
    #[inline]
    fn power(x: R, p: R) -> R {
        if !(x > R::ZERO) {
            return R::ZERO;
        }
        let l = p * x.ln();
        let lim = R::from_f64(80.0);
        if !(l < lim) {
            R::MAX
        } else if !(l > -lim) {
            R::ZERO
        } else {
            x.powf(p)
        }
    }

    /// Exact bed stress of a uniform Herschel–Bulkley sheet of depth `h` moving at
    /// `speed`, Pa: τy plus the root δ of `V(δ) = speed` ([`Self::hb_speed`]), bracketed by
    /// `[0, max(τy, K (4 (1/n + 2) V/h)ⁿ)]` (docs/numerics.md §4.5).
    pub fn hb_stress(&self, h: R, speed: R) -> R {
        let ty = self.yield_stress;
        if !(speed > R::ZERO) || !(h > R::ZERO) {
            return ty;
        }
        let (n, k) = (self.hb_exponent, self.hb_consistency);
        let m = R::ONE / n;
        let two = R::from_f64(2.0);
        let fast = k * Self::power((m + two) * speed / h, n);
        // 4ⁿ, doubled against a crude `powf` (the bound must hold in every backend).
        let hi = (R::from_f64(2.0) * R::from_f64(4.0).powf(n) * fast).max(ty);
        if !(hi > R::ZERO) || !hi.is_finite() {
            return ty;
        }
        // First iterate: the larger of the two limits, fast flow (τy ≪ δ, the power-law
        // sheet) and slow flow (δ ≪ τy, V ≈ H δ^{1/n+1} / ((1/n+1) K^{1/n} τy)); both
        // over-estimate the speed of a given δ, so both are below the root and the larger
        // is within a small factor of it. (Newton from far above the root of a power
        // δ^{1/n+1} gains only a constant factor per step.)
        let slow = if ty > R::ZERO {
            k * Self::power((m + R::ONE) * ty * speed / (h * k), R::ONE / (m + R::ONE))
        } else {
            R::ZERO
        };
        let x0 = fast.max(slow).min(hi);
        ty + Self::bracketed(R::ZERO, hi, x0, |delta| {
            let (v, dv) = self.hb_speed(h, delta);
            (v - speed, dv)
        })
    }

    /// Speed of a uniform laminar Bingham sheet of depth `h` under the bed stress
    /// `τ = τy + δ` (`δ ≥ 0` the excess over the yield stress), m/s:
    /// `V = τ h (1 − ξ)² (2 + ξ) / (6μ)`, `ξ = τy/τ` (docs/numerics.md §3.1), and dV/dδ =
    /// h (1 − ξ³) / (3μ). Written in δ so that slow flows (τ ≈ τy) keep full precision.
    #[inline]
    fn sheet_speed(&self, h: R, delta: R) -> (R, R) {
        let tau = self.yield_stress + delta;
        if !(tau > R::ZERO) {
            return (R::ZERO, h / (R::from_f64(3.0) * self.viscosity));
        }
        let xi = self.yield_stress / tau;
        let one_m = delta / tau;
        let mu = self.viscosity;
        let v = h * delta * one_m * (R::from_f64(2.0) + xi) / (R::from_f64(6.0) * mu);
        let dv = h * one_m * (R::ONE + xi + xi * xi) / (R::from_f64(3.0) * mu);
        (v, dv)
    }

    /// Root on `[lo, hi]` of the increasing `g` (`g(lo) ≤ 0 ≤ g(hi)`), by Newton steps kept
    /// inside a shrinking bracket and bisection when a step leaves it; `g` returns the
    /// value and the derivative. Fixed iteration cap, deterministic.
    fn bracketed<G: Fn(R) -> (R, R)>(mut lo: R, mut hi: R, x0: R, g: G) -> R {
        let half = R::from_f64(0.5);
        let mut x = x0;
        for _ in 0..CROSS_MAX_ITER {
            let (v, d) = g(x);
            if v.is_finite() && v < R::ZERO {
                lo = x;
            } else {
                hi = x;
            }
            let next = x - v / d;
            let next = if next.is_finite() && next > lo && next < hi {
                next
            } else {
                half * (lo + hi)
            };
            if next == x || hi - lo <= R::EPSILON * hi {
                return next;
            }
            x = next;
        }
        x
    }

    /// Exact bed stress of a uniform laminar Bingham sheet of depth `h` moving at
    /// `speed`, Pa: the root `τ_b ≥ τy` of `2τ³ − (3τy + 6μV/H)τ² + τy³ = 0`
    /// (docs/numerics.md §3.1), bracketed by `[τy, 1.5 τy + 3μV/H]`.
    pub fn sheet_stress(&self, h: R, speed: R) -> R {
        let ty = self.yield_stress;
        let visc = R::from_f64(3.0) * self.viscosity * speed / h;
        let hi = R::from_f64(0.5) * ty + visc;
        if !(speed > R::ZERO) || !(hi > R::ZERO) {
            return ty;
        }
        ty + Self::bracketed(R::ZERO, hi, hi, |delta| {
            let (v, dv) = self.sheet_speed(h, delta);
            (v - speed, dv)
        })
    }

    /// Depth-averaged shear rate γ̇ = 3V/H, 1/s (paper eq 9).
    #[inline]
    pub fn shear_rate(h: R, speed: R) -> R {
        R::from_f64(3.0) * speed / h
    }

    /// Cross effective viscosity μ_eff(γ̇), Pa·s (paper eq 11). Finite for every γ̇ ≥ 0,
    /// including γ̇ → 0 (μ0) and γ̇ → ∞ (μ∞).
    #[inline]
    pub fn cross_viscosity(&self, gamma: R) -> R {
        let kg = self.cross_kb * gamma;
        if kg <= R::ONE {
            (self.cross_mu0 + self.cross_mu_inf * kg) / (R::ONE + kg)
        } else {
            // Same expression divided through by K_B γ̇, which stays finite as γ̇ → ∞.
            let r = R::ONE / kg;
            (self.cross_mu0 * r + self.cross_mu_inf) / (r + R::ONE)
        }
    }

    /// Viscous bed shear stress τ_visc(H, V), Pa, excluding yield and Manning parts.
    #[inline]
    fn viscous_stress(&self, h: R, speed: R) -> R {
        match self.kind {
            RheologyKind::Manning | RheologyKind::Chezy => R::ZERO,
            RheologyKind::Newtonian | RheologyKind::Bingham => {
                R::from_f64(3.0) * self.viscosity * speed / h
            }
            RheologyKind::Cross => {
                let gamma = Self::shear_rate(h, speed);
                self.cross_viscosity(gamma) * gamma
            }
            // The part of the exact sheet stress above the yield stress.
            RheologyKind::BinghamSheet => self.sheet_stress(h, speed) - self.yield_stress,
            RheologyKind::HerschelBulkley => self.hb_stress(h, speed) - self.yield_stress,
            // Voellmy's turbulent term is a slope of its own, its Coulomb term a yield.
            RheologyKind::Voellmy => R::ZERO,
        }
    }

    /// `H^{4/3}`, m^{4/3}, as `H · cbrt(H)`.
    #[inline]
    fn h43(h: R) -> R {
        h * h.cbrt()
    }

    /// Friction slope magnitude `S_f(H, V)` along the velocity (see the module table),
    /// dimensionless. `h` > 0 m, `speed` = |V| ≥ 0 m/s. For Bingham at rest it returns the
    /// yield part τy/(ρgH), the largest slope the deposit can hold.
    pub fn friction_slope(&self, h: R, speed: R) -> R {
        let rg = self.density * self.gravity;
        let yield_part = if self.kind == RheologyKind::Voellmy {
            self.coulomb_mu
        } else if self.has_yield() {
            self.yield_stress / (rg * h)
        } else {
            R::ZERO
        };
        let mut turbulent = self.manning_n * self.manning_n * speed * speed / Self::h43(h);
        if self.chezy_c > R::ZERO {
            turbulent += speed * speed / (self.chezy_c * self.chezy_c * h);
        }
        if self.voellmy_xi > R::ZERO {
            turbulent += speed * speed / (self.voellmy_xi * h);
        }
        let slope = yield_part + self.viscous_stress(h, speed) / (rg * h) + turbulent;
        if self.side_wall_width > R::ZERO {
            slope + self.side_wall_stress(h, speed) / (rg * h)
        } else {
            slope
        }
    }

    /// The linear sink of the side walls' viscous stress, `12μ/(ρB²)`, 1/s (the stress
    /// 12μs/B² per ρ for the unit discharge s; docs/numerics.md §2.7); 0 without them.
    #[inline]
    fn side_wall_linear(&self) -> R {
        let b = self.side_wall_width;
        if b > R::ZERO {
            R::from_f64(12.0) * self.viscosity / (self.density * b * b)
        } else {
            R::ZERO
        }
    }

    /// The bed-stress increment of the two side walls of a channel of width B,
    /// `2H τ_wall / B` with `τ_wall = τy + 6μV/B`, Pa (docs/numerics.md §2.7); 0 without
    /// side walls.
    pub fn side_wall_stress(&self, h: R, speed: R) -> R {
        let b = self.side_wall_width;
        if !(b > R::ZERO) {
            return R::ZERO;
        }
        let ty = if self.has_yield() {
            self.yield_stress
        } else {
            R::ZERO
        };
        let tau_wall = ty + R::from_f64(6.0) * self.viscosity * speed / b;
        R::from_f64(2.0) * h * tau_wall / b
    }

    /// Bed shear stress τ_b = ρ g H S_f, Pa.
    pub fn bed_stress(&self, h: R, speed: R) -> R {
        self.density * self.gravity * h * self.friction_slope(h, speed)
    }

    /// Momentum sink `D(s)` of the module doc for the unit discharge `s = |q|`, m²/s².
    #[inline]
    fn sink(&self, h: R, s: R, c2: R) -> R {
        self.viscous_stress(h, s / h) / self.density + c2 * s * s
    }

    /// The implicit friction update: returns `f ∈ [0, 1]` such that the new momentum is
    /// `f · q*` (see the module doc). `h` is the depth, m; `s_star = |q*|`, m²/s; `dt` the
    /// stage length, s. The same factor applies to the velocity in the paper's velocity
    /// form. Never NaN: a dry node (`h ≤ 0`) or a non-finite input returns 0 (arrest),
    /// `dt ≤ 0` or `s_star = 0` returns 1.
    pub fn friction_factor(&self, h: R, s_star: R, dt: R) -> R {
        self.friction_factor_with(h, s_star, dt, R::ZERO)
    }

    /// The yield stress resisting a flow of depth `h`, m, Pa: τy, plus the side walls'
    /// yield stress over the wetted height, 2Hτy/B, where a side-wall width B is set
    /// (docs/numerics.md §2.7).
    #[inline]
    pub fn resisting_yield_stress(&self, h: R) -> R {
        let b = self.side_wall_width;
        if b > R::ZERO {
            self.yield_stress + R::from_f64(2.0) * h * self.yield_stress / b
        } else {
            self.yield_stress
        }
    }

    /// [`Rheology::friction_factor`] with a further quadratic sink `c_extra s²`,
    /// `c_extra` ≥ 0 in 1/m (a wall's stress, docs/numerics.md §2.6), solved in the same
    /// implicit update as the bed's so that the steady state balances both sinks exactly,
    /// whatever Δt.
    pub fn friction_factor_with(&self, h: R, s_star: R, dt: R, c_extra: R) -> R {
        if !(s_star > R::ZERO) || !(dt > R::ZERO) {
            return R::ONE;
        }
        if !(h > R::ZERO) || !h.is_finite() || !s_star.is_finite() || !dt.is_finite() {
            return R::ZERO;
        }
        // Yield stress: the impulse Δt τy/ρ can cancel the momentum but not reverse it.
        let r = if self.kind == RheologyKind::Voellmy {
            // The Coulomb stress μ_C ρ g H acts as a yield stress of this depth.
            s_star - dt * (self.coulomb_mu * self.gravity * h)
        } else if self.has_yield() {
            s_star - dt * self.resisting_yield_stress(h) / self.density
        } else {
            s_star
        };
        if !(r > R::ZERO) {
            return R::ZERO;
        }
        let mut c2 = if self.manning_n > R::ZERO {
            self.gravity * self.manning_n * self.manning_n / (h * Self::h43(h))
        } else {
            R::ZERO
        };
        if self.chezy_c > R::ZERO {
            // g H S_f = g s² / (C² H²) for the unit discharge s.
            c2 += self.gravity / (self.chezy_c * self.chezy_c * h * h);
        }
        if self.voellmy_xi > R::ZERO {
            // g H S_f = g s² / (ξ H²) for the unit discharge s.
            c2 += self.gravity / (self.voellmy_xi * h * h);
        }
        if c_extra > R::ZERO {
            c2 += c_extra;
        }
        let s = if !(c2 > R::ZERO) && self.frictionless() && (R::from_f64(2.0) * r).is_finite() {
            // No sink at all: the root below is 2r/2 = r exactly, without its square root.
            r
        } else {
            self.sink_root(h, r, dt, c2)
        };
        let f = s / s_star;
        if f.is_finite() {
            f.clamp_to(R::ZERO, R::ONE)
        } else {
            R::ZERO
        }
    }

    /// Whether the law has no sink of its own: Manning or Chézy with neither coefficient,
    /// no side walls (`rheology = "none"` in a scene).
    #[inline]
    fn frictionless(&self) -> bool {
        matches!(self.kind, RheologyKind::Manning | RheologyKind::Chezy)
            && !(self.manning_n > R::ZERO)
            && !(self.chezy_c > R::ZERO)
            && !(self.voellmy_xi > R::ZERO)
            && !(self.side_wall_width > R::ZERO)
    }

    /// The unit discharge `s`, m²/s, left by the implicit friction update of a node of
    /// depth `h` after the yield impulse, `r` the remaining discharge, with the quadratic
    /// sinks `c2`, 1/m, in a stage `dt`, s.
    fn sink_root(&self, h: R, r: R, dt: R, c2: R) -> R {
        match self.kind {
            RheologyKind::Manning
            | RheologyKind::Chezy
            | RheologyKind::Voellmy
            | RheologyKind::Newtonian
            | RheologyKind::Bingham => {
                let mut c1 = if matches!(
                    self.kind,
                    RheologyKind::Manning | RheologyKind::Chezy | RheologyKind::Voellmy
                ) {
                    R::ZERO
                } else {
                    R::from_f64(3.0) * self.viscosity / (self.density * h * h)
                };
                if self.side_wall_width > R::ZERO {
                    c1 += self.side_wall_linear();
                }
                // s (1 + Δt c1) + Δt c2 s² = r: the positive root in the cancellation-free
                // form 2r / (b + sqrt(b² + 4 a r)). Overflow to ∞ gives s = 0, not NaN.
                let b = R::ONE + dt * c1;
                let a = dt * c2;
                let two = R::from_f64(2.0);
                two * r / (b + (b * b + R::from_f64(4.0) * a * r).sqrt())
            }
            RheologyKind::Cross => self.cross_root(h, r, dt, c2),
            RheologyKind::BinghamSheet => {
                let hi = self.density * r / dt;
                if !hi.is_finite() {
                    return R::ZERO;
                }
                // Start from the explicit speed bound s = r (no friction), i.e. the excess
                // stress that carries it, capped by the bracket.
                let x0 = (self.sheet_stress(h, r / h) - self.yield_stress).min(hi);
                self.excess_root(h, r, dt, (c2, self.side_wall_linear()), (hi, x0), |d| {
                    self.sheet_speed(h, d)
                })
            }
            RheologyKind::HerschelBulkley => {
                let hi = self.density * r / dt;
                if !hi.is_finite() {
                    return R::ZERO;
                }
                let x0 = (self.hb_stress(h, r / h) - self.yield_stress).min(hi);
                self.excess_root(h, r, dt, (c2, R::ZERO), (hi, x0), |d| self.hb_speed(h, d))
            }
        }
    }

    /// Root of `s + Δt D(s) = r` for a sheet law whose speed `V(δ)` (with dV/dδ, from
    /// `speed`) is explicit in the excess bed stress δ = τ − τy (the exact Bingham and
    /// Herschel–Bulkley sheets), solved for δ: `g(δ) = s(δ) + Δt[δ/ρ + c1 s + c2 s(δ)²] − r`
    /// with `s = H V(δ)` increases from `−r` at `δ = 0` and is positive at `δ = hi = ρ r/Δt`;
    /// `x0` is the first iterate, `(c2, c1)` the quadratic and linear extra sinks.
    fn excess_root<S: Fn(R) -> (R, R)>(
        &self,
        h: R,
        r: R,
        dt: R,
        (c2, c1): (R, R),
        (hi, x0): (R, R),
        speed: S,
    ) -> R {
        let rho = self.density;
        let two = R::from_f64(2.0);
        let delta = Self::bracketed(R::ZERO, hi, x0, |delta| {
            let (v, dv) = speed(delta);
            let s = h * v;
            let g = s + dt * (delta / rho + c1 * s + c2 * s * s) - r;
            let dg = h * dv * (R::ONE + dt * c1 + two * dt * c2 * s) + dt / rho;
            (g, dg)
        });
        let (v, _) = speed(delta);
        (h * v).clamp_to(R::ZERO, r)
    }

    /// Root of `s + Δt D(s) = r` on `[0, r]` for the Cross law: Newton steps kept inside
    /// a shrinking bracket, bisection when a step leaves it or is not finite.
    fn cross_root(&self, h: R, r: R, dt: R, c2: R) -> R {
        let mut lo = R::ZERO;
        let mut hi = r;
        // Start from the low-shear (μ0) linear solution, which is the answer for creeping
        // flow and a lower bound otherwise.
        let c1_0 = R::from_f64(3.0) * self.cross_mu0 / (self.density * h * h);
        let mut s = r / (R::ONE + dt * c1_0);
        if !s.is_finite() {
            s = R::ZERO;
        }
        let half = R::from_f64(0.5);
        for _ in 0..CROSS_MAX_ITER {
            let g = s + dt * self.sink(h, s, c2) - r;
            if g.is_finite() && g < R::ZERO {
                lo = s;
            } else {
                hi = s;
            }
            // Derivative of g by a forward difference at the bracket's resolution would
            // not be deterministic across precisions; use the analytic one.
            let gamma = Self::shear_rate(h, s / h);
            let kg = self.cross_kb * gamma;
            let one_kg = R::ONE + kg;
            let dtau_dgamma = (self.cross_mu0 + self.cross_mu_inf * kg * (R::from_f64(2.0) + kg))
                / (one_kg * one_kg);
            let dgamma_ds = R::from_f64(3.0) / (h * h);
            let dg =
                R::ONE + dt * (dtau_dgamma * dgamma_ds / self.density + R::from_f64(2.0) * c2 * s);
            let next = s - g / dg;
            let next = if next.is_finite() && next > lo && next < hi {
                next
            } else {
                half * (lo + hi)
            };
            if next == s || hi - lo <= R::EPSILON * hi {
                return next;
            }
            s = next;
        }
        s
    }

    /// The implicit update of a pure quadratic sink: `f ∈ [0, 1]` with `s = f s*` the
    /// root of `s + Δt c s² = s*` (`c` ≥ 0, 1/m), `2 / (1 + √(1 + 4 Δt c s*))`; 1 when
    /// there is nothing to do, 0 for a non-finite product.
    pub fn quadratic_factor(s_star: R, dt: R, c: R) -> R {
        if !(s_star > R::ZERO) || !(dt > R::ZERO) || !(c > R::ZERO) {
            return R::ONE;
        }
        let a = R::from_f64(4.0) * dt * c * s_star;
        let f = R::from_f64(2.0) / (R::ONE + (R::ONE + a).sqrt());
        if f.is_finite() {
            f.clamp_to(R::ZERO, R::ONE)
        } else {
            R::ZERO
        }
    }

    /// Speed V, m/s, of steady uniform flow of depth `h` on a bed of slope `slope`
    /// (`S_f(h, V) = slope`): the law's own solution, which the fluid solver must
    /// reproduce. Zero when the layer is below its yield depth. Computed in `f64`.
    pub fn uniform_speed(&self, h: f64, slope: f64) -> f64 {
        let rg = self.density.to_f64() * self.gravity.to_f64();
        let tau_y = if self.kind == RheologyKind::Voellmy {
            self.coulomb_mu.to_f64() * rg * h
        } else if self.has_yield() {
            self.yield_stress.to_f64()
        } else {
            0.0
        };
        let mut s_rest = tau_y / (rg * h);
        let b = self.side_wall_width.to_f64();
        if b > 0.0 {
            s_rest += 2.0 * tau_y / (rg * b);
        }
        if slope <= s_rest {
            return 0.0;
        }
        // Bisection on the monotone S_f(h, V) − slope; bracket grown from 1 m/s.
        let wide = self.to_f64();
        let f = |v: f64| wide.friction_slope(h, v) - slope;
        let mut lo = 0.0;
        let mut hi = 1.0;
        while f(hi) < 0.0 && hi < 1e6 {
            lo = hi;
            hi *= 2.0;
        }
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if f(mid) < 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
            if hi - lo <= 1e-15 * hi {
                break;
            }
        }
        0.5 * (lo + hi)
    }

    /// The same law in `f64`.
    pub fn to_f64(&self) -> Rheology<f64> {
        Rheology {
            kind: self.kind,
            density: self.density.to_f64(),
            viscosity: self.viscosity.to_f64(),
            yield_stress: self.yield_stress.to_f64(),
            manning_n: self.manning_n.to_f64(),
            chezy_c: self.chezy_c.to_f64(),
            cross_mu0: self.cross_mu0.to_f64(),
            cross_mu_inf: self.cross_mu_inf.to_f64(),
            cross_kb: self.cross_kb.to_f64(),
            gravity: self.gravity.to_f64(),
            side_wall_width: self.side_wall_width.to_f64(),
            coulomb_mu: self.coulomb_mu.to_f64(),
            voellmy_xi: self.voellmy_xi.to_f64(),
            hb_consistency: self.hb_consistency.to_f64(),
            hb_exponent: self.hb_exponent.to_f64(),
        }
    }

    /// Yield depth on a slope, τy/(ρ g S), m: a uniform Bingham layer thinner than this
    /// never moves (docs/numerics.md §3.1). Infinite for a horizontal bed, zero without yield.
    /// A Voellmy layer of any depth moves on a slope steeper than μ_C and none on a gentler
    /// one (0 or infinite).
    pub fn yield_depth(&self, slope: R) -> R {
        if !self.has_yield() {
            return R::ZERO;
        }
        if self.kind == RheologyKind::Voellmy {
            return if slope > self.coulomb_mu {
                R::ZERO
            } else {
                R::MAX
            };
        }
        if !(slope > R::ZERO) {
            return R::MAX;
        }
        self.yield_stress / (self.density * self.gravity * slope)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cross_viscosity_limits() {
        let r = Rheology::<f64>::cross(1410.0, 0.0362, 25.34, 0.0);
        assert_eq!(r.cross_viscosity(0.0), 36.2);
        let big = r.cross_viscosity(1e300);
        assert!((big - 0.0362).abs() < 1e-12);
    }

    #[test]
    fn factor_bounds() {
        let r = Rheology::<f64>::bingham(1410.0, 0.0362, 25.34, 0.02);
        let f = r.friction_factor(0.05, 0.01, 1e-3);
        assert!((0.0..=1.0).contains(&f));
        assert_eq!(r.friction_factor(0.0, 0.01, 1e-3), 0.0);
        assert_eq!(r.friction_factor(0.05, 0.0, 1e-3), 1.0);
    }

    /// Without a sink the factor skips the root, and must give the root's bits: the
    /// general root over depths, discharges and steps from 1e-300 to f64::MAX, and a wall
    /// sink switching the general path back on.
    #[test]
    fn frictionless_factor_is_the_general_root() {
        let r = Rheology::<f64>::manning(1000.0, 0.0);
        assert!(r.frictionless());
        let scales = [1e-300, 1e-12, 1e-3, 0.5, 1.0, 7.3, 1e6, 1e300, f64::MAX];
        for &h in &scales {
            for &s in &scales {
                for &dt in &scales {
                    let fast = r.friction_factor_with(h, s, dt, 0.0);
                    let mut general = r.sink_root(h, s, dt, 0.0) / s;
                    general = if general.is_finite() {
                        general.clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    assert_eq!(
                        fast.to_bits(),
                        general.to_bits(),
                        "h {h:e} s {s:e} dt {dt:e}"
                    );
                }
            }
            assert_eq!(r.friction_factor(h, 0.0, 0.1), 1.0);
            let walled = r.friction_factor_with(h, 1.0, 0.1, 2.0);
            assert!(walled < 1.0, "a wall sink acts: {walled}");
        }
        assert_eq!(r.friction_factor(0.0, 1.0, 0.1), 0.0);
        assert!(!Rheology::<f64>::manning(1000.0, 0.01).frictionless());
    }
}
