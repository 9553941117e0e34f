//! Exact solutions of the shallow-water and Bingham test problems (docs/numerics.md
//! §3.3, §3.5): the references of the verification tests in `tests/` and of the
//! accuracy–cost study (`debrisflow trade`). Plain f64, independent of the kernel.

/// Ritter dry-bed dam break: depth and velocity at x, t for a reservoir of depth `hl`
/// left of `x0`.
pub fn ritter(x: f64, t: f64, hl: f64, x0: f64, g: f64) -> (f64, f64) {
    let c0 = (g * hl).sqrt();
    let xi = (x - x0) / t.max(1e-300);
    if xi <= -c0 {
        (hl, 0.0)
    } else if xi >= 2.0 * c0 {
        (0.0, 0.0)
    } else {
        ((2.0 * c0 - xi).powi(2) / (9.0 * g), 2.0 / 3.0 * (c0 + xi))
    }
}

fn bisect(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let mut fa = f(a);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        let fm = f(m);
        if fa * fm <= 0.0 {
            b = m;
        } else {
            a = m;
            fa = fm;
        }
        if b - a < 1e-15 {
            break;
        }
    }
    0.5 * (a + b)
}

/// Which system's weak solution a Stoker reference solves.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum StokerSystem {
    /// Shallow water, (h, hu) conservative (the physical solution).
    ShallowWater,
    /// (h, u) conservative: what the paper's velocity form converges to.
    VelocityForm,
}

/// Middle state `(h_m, u_m, shock speed, c_m)` of the wet-bed dam break.
pub fn stoker_states(hl: f64, hr: f64, g: f64, sys: StokerSystem) -> (f64, f64, f64, f64) {
    let cl = (g * hl).sqrt();
    let cr = (g * hr).sqrt();
    match sys {
        StokerSystem::ShallowWater => {
            let f = |cm: f64| {
                -8.0 * cr * cr * cm * cm * (cl - cm).powi(2)
                    + (cm * cm - cr * cr).powi(2) * (cm * cm + cr * cr)
            };
            let cm = bisect(f, cr * (1.0 + 1e-12), cl * (1.0 - 1e-12));
            let hm = cm * cm / g;
            let um = 2.0 * (cl - cm);
            let s = 2.0 * cm * cm * (cl - cm) / (cm * cm - cr * cr);
            (hm, um, s, cm)
        }
        StokerSystem::VelocityForm => {
            let f =
                |hm: f64| 2.0 * (cl - (g * hm).sqrt()) - (hm - hr) * (2.0 * g / (hm + hr)).sqrt();
            let hm = bisect(f, hr * (1.0 + 1e-12), hl * (1.0 - 1e-12));
            let cm = (g * hm).sqrt();
            let um = 2.0 * (cl - cm);
            let s = hm * um / (hm - hr);
            (hm, um, s, cm)
        }
    }
}

/// Stoker wet-bed dam break depth and velocity.
pub fn stoker(x: f64, t: f64, hl: f64, hr: f64, x0: f64, g: f64, sys: StokerSystem) -> (f64, f64) {
    let (hm, um, s, cm) = stoker_states(hl, hr, g, sys);
    let cl = (g * hl).sqrt();
    let (xa, xb, xc) = (x0 - cl * t, x0 + (2.0 * cl - 3.0 * cm) * t, x0 + s * t);
    if x <= xa {
        (hl, 0.0)
    } else if x <= xb {
        let xi = (x - x0) / t;
        ((2.0 * cl - xi).powi(2) / (9.0 * g), 2.0 / 3.0 * (cl + xi))
    } else if x <= xc {
        (hm, um)
    } else {
        (hr, 0.0)
    }
}

/// Thacker's planar oscillation in a paraboloid (docs/numerics.md §3.5): bed `B(x, y)` and the
/// exact `(h, u, v)`; `omega` from [`thacker_omega`].
pub fn thacker_bed(x: f64, y: f64, a: f64, h0: f64) -> f64 {
    h0 * ((x * x + y * y) / (a * a) - 1.0)
}

/// Angular frequency ω = √(2 g h0)/a of the planar Thacker solution.
pub fn thacker_omega(a: f64, h0: f64, g: f64) -> f64 {
    (2.0 * g * h0).sqrt() / a
}

/// Exact Thacker planar depth and velocity.
pub fn thacker(x: f64, y: f64, t: f64, a: f64, h0: f64, sigma: f64, g: f64) -> (f64, f64, f64) {
    let om = thacker_omega(a, h0, g);
    let b = thacker_bed(x, y, a, h0);
    let h = ((sigma * h0 / (a * a))
        * (2.0 * x * (om * t).cos() + 2.0 * y * (om * t).sin() - sigma)
        - b)
        .max(0.0);
    if h > 0.0 {
        (h, -sigma * om * (om * t).sin(), sigma * om * (om * t).cos())
    } else {
        (0.0, 0.0, 0.0)
    }
}

/// Arrested Bingham deposit on a horizontal bed, h = √(2k(x_f − x)), k = τy/(ρg)
/// (docs/numerics.md §3.3).
pub fn bingham_flat(x: f64, xf: f64, k: f64) -> f64 {
    (2.0 * k * (xf - x)).max(0.0).sqrt()
}

/// Dressler's (1952) first-order correction of the Ritter dam break for a Chézy bed
/// stress τ_b = ρ g u²/C² (dry bed, reservoir of depth `hl` left of `x0`, Chézy
/// coefficient `chezy_c`, m^½/s), in the form of Delestre et al. (2013, SWASHES §4.1.2):
/// with c₀ = √(g h_l), ξ = (x − x₀)/(c₀ t), s = 2 − ξ and the friction parameter
/// g²/C² (m/s²),
///
/// ```text
/// α₁(ξ) = 6/(5s) − 2/3 + (4√3/135) s^{3/2}
/// α₂(ξ) = 12/s − 8/3 + (8√3/189) s^{3/2} − 108/(7s²)
/// u_co  = (2c₀/3)(1 + ξ) + (g²/C²) α₂ t
/// h_co  = [(c₀/3)(2 − ξ) + (g²/C²) α₁ t]² / g
/// ```
///
/// The expansion holds behind the tip, x ≤ x_T(t), where u_co is largest
/// ([`dressler_tip`]); in the tip the friction dominates and the expansion does not
/// hold. Returns `(h, u)`: (h_l, 0) behind the rarefaction head x₀ − c₀t, the corrected
/// state on [x₀ − c₀t, x_T]; `None` past x_T (no first-order reference there).
pub fn dressler(x: f64, t: f64, hl: f64, x0: f64, g: f64, chezy_c: f64) -> Option<(f64, f64)> {
    let c0 = (g * hl).sqrt();
    if x <= x0 - c0 * t {
        return Some((hl, 0.0));
    }
    if x > dressler_tip(t, hl, x0, g, chezy_c) {
        return None;
    }
    let xi = (x - x0) / (c0 * t);
    let (a1, a2) = dressler_alphas(xi);
    let r = g * g / (chezy_c * chezy_c);
    let u = 2.0 * c0 / 3.0 * (1.0 + xi) + r * a2 * t;
    let c = c0 / 3.0 * (2.0 - xi) + r * a1 * t;
    Some((c * c / g, u))
}

/// Dressler's α₁(ξ), α₂(ξ) (see [`dressler`]).
fn dressler_alphas(xi: f64) -> (f64, f64) {
    let s = 2.0 - xi;
    let s32 = s * s.sqrt();
    let r3 = 3.0f64.sqrt();
    let a1 = 6.0 / (5.0 * s) - 2.0 / 3.0 + 4.0 * r3 / 135.0 * s32;
    let a2 = 12.0 / s - 8.0 / 3.0 + 8.0 * r3 / 189.0 * s32 - 108.0 / (7.0 * s * s);
    (a1, a2)
}

/// The start x_T of Dressler's tip region at time `t`, m: where the corrected velocity
/// u_co of [`dressler`] is largest on ξ ∈ (−1, 2) (dense sampling, then golden-section
/// refinement; u_co → −∞ as ξ → 2).
pub fn dressler_tip(t: f64, hl: f64, x0: f64, g: f64, chezy_c: f64) -> f64 {
    let c0 = (g * hl).sqrt();
    let r = g * g / (chezy_c * chezy_c);
    let u = |xi: f64| 2.0 * c0 / 3.0 * (1.0 + xi) + r * dressler_alphas(xi).1 * t;
    let n = 3000;
    let at = |k: usize| -1.0 + 3.0 * k as f64 / n as f64;
    let best = (1..n)
        .max_by(|&a, &b| u(at(a)).total_cmp(&u(at(b))))
        .unwrap_or(1);
    let (mut a, mut b) = (at(best - 1), at(best + 1).min(2.0 - 1e-12));
    let phi = 0.5 * (5.0f64.sqrt() - 1.0);
    for _ in 0..100 {
        let (c, d) = (b - phi * (b - a), a + phi * (b - a));
        if u(c) > u(d) {
            b = d;
        } else {
            a = c;
        }
    }
    x0 + 0.5 * (a + b) * c0 * t
}
