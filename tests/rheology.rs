//! Rheology: the paper's Table 1, friction slopes against hand-computed values, and the
//! implicit friction update at the extremes and over seeded random inputs.
//!
//! Evidence kinds: reference values (Table 1, hand computations done independently of the
//! kernel with the formulas of paper eqs 5-11 and docs/numerics.md §0), behaviour (the update
//! never reverses or accelerates the flow, stops it exactly under the yield stress), and
//! exactness (the update reproduces the friction law in a steady state).

use debrisflow_kernel::real::{Fast32, Real};
use debrisflow_kernel::rheology::{ConcentrationLaw, Rheology, RheologyKind};

/// Relative difference.
fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

/// Rounds to `n` significant digits.
fn sig(x: f64, n: i32) -> f64 {
    let e = libm::floor(libm::log10(x.abs())) as i32;
    let p = libm::pow(10.0, (n - 1 - e) as f64);
    libm::round(x * p) / p
}

/// Paper Table 1: μ and τy from Cv by eqs 7-8 with the paper's kaolinite coefficients,
/// to 3 significant digits (the table prints 3-4).
#[test]
fn table_1_reproduced() {
    let law = ConcentrationLaw::PAPER_KAOLINITE;
    let rows = [(0.235, 0.0362, 25.34), (0.265, 0.0608, 84.64)];
    for (cv, mu, tau) in rows {
        let m: f64 = law.viscosity(cv);
        let t: f64 = law.yield_stress(cv);
        assert_eq!(sig(m, 3), sig(mu, 3), "mu at Cv = {cv}: {m}");
        assert_eq!(sig(t, 3), sig(tau, 3), "tau_y at Cv = {cv}: {t}");
        // The f32 backend agrees to the same digits.
        let m32: f32 = law.viscosity(cv as f32);
        assert_eq!(sig(m32 as f64, 3), sig(mu, 3));
    }
}

/// Friction slopes for stated inputs against values computed by hand (Python, the
/// formulas of the module table), relative error ≤ 1e-12 in f64.
#[test]
fn friction_slopes_hand_computed() {
    let cases: [(Rheology<f64>, f64, f64, f64); 4] = [
        // Manning n = 0.03, H = 0.5 m, V = 2 m/s: n²V²/H^{4/3}.
        (
            Rheology::manning(1000.0, 0.03),
            0.5,
            2.0,
            0.009071431559243085,
        ),
        // Newtonian ρ = 1000, μ = 0.5 Pa·s, n = 0.02, H = 0.2, V = 1.5.
        (
            Rheology::newtonian(1000.0, 0.5, 0.02),
            0.2,
            1.5,
            0.013428836714173576,
        ),
        // Bingham, Exp 1 mud (ρ 1410, μ 0.0362, τy 25.34), n = 0.02, H = 0.05, V = 0.5.
        (
            Rheology::bingham(1410.0, 0.0362, 25.34, 0.02),
            0.05,
            0.5,
            0.043638506938859956,
        ),
        // Cross, same mud, μ0 = 1000 μ, K_B = μ0/τy: γ̇ = 30 1/s, μ_eff = 0.86078 Pa·s.
        (
            Rheology::cross(1410.0, 0.0362, 25.34, 0.02),
            0.05,
            0.5,
            0.04276727663938214,
        ),
    ];
    for (r, h, v, expected) in cases {
        let s = r.friction_slope(h, v);
        assert!(
            rel(s, expected) <= 1e-12,
            "{}: {s} vs {expected}",
            r.kind.name()
        );
    }
    let c = Rheology::<f64>::cross(1410.0, 0.0362, 25.34, 0.0);
    assert!(rel(c.cross_viscosity(30.0), 0.8607817589576547) <= 1e-12);
}

/// All the laws with the given mud parameters: the five viscous and turbulent ones,
/// Voellmy (Coulomb μ_C = n, ξ = 200 m/s²) and Herschel–Bulkley (τy, K = μ) shear-thinning
/// (flow index 0.4) and shear-thickening (1.6).
fn all_laws<R: Real>(rho: f64, mu: f64, tau: f64, n: f64) -> [Rheology<R>; 8] {
    let (rho, mu, tau, n) = (
        R::from_f64(rho),
        R::from_f64(mu),
        R::from_f64(tau),
        R::from_f64(n),
    );
    [
        Rheology::manning(rho, n),
        Rheology::newtonian(rho, mu, n),
        Rheology::bingham(rho, mu, tau, n),
        Rheology::cross(rho, mu, tau, n),
        Rheology::bingham_sheet(rho, mu, tau, n),
        Rheology::voellmy(rho, n, R::from_f64(200.0)),
        Rheology::herschel_bulkley(rho, tau, mu, R::from_f64(0.4), n),
        Rheology::herschel_bulkley(rho, tau, mu, R::from_f64(1.6), n),
    ]
}

/// The impulse per unit density, m²/s, that the law's yield stress removes in `dt` at
/// depth `h`: Δt τy/ρ, or Δt μ_C g H for Voellmy's Coulomb part; 0 without yield.
fn yield_impulse(r: &Rheology<f64>, h: f64, dt: f64) -> f64 {
    if !r.has_yield() {
        0.0
    } else if r.kind == RheologyKind::Voellmy {
        dt * r.coulomb_mu * r.gravity * h
    } else {
        dt * r.yield_stress / r.density
    }
}

/// The invariants of the update: finite, in [0, 1] (never reverses, never accelerates).
fn assert_factor_ok<R: Real>(r: &Rheology<R>, h: f64, s: f64, dt: f64) -> f64 {
    let f = r.friction_factor(R::from_f64(h), R::from_f64(s), R::from_f64(dt));
    let f64v = f.to_f64();
    assert!(
        f.is_finite() && (0.0..=1.0).contains(&f64v),
        "{} {}: factor {f64v} at h={h:e} s={s:e} dt={dt:e}",
        R::NAME,
        r.kind.name()
    );
    f64v
}

fn extremes<R: Real>() {
    let depths = [1e-12, 1e-9, 1e-6, 1e-3, 0.1, 10.0, 1e3];
    let speeds = [1e-15, 1e-9, 1e-3, 1.0, 30.0];
    let dts = [1e-9, 1e-3, 1.0, 1e3];
    let muds = [
        (1410.0, 0.0362, 25.34, 0.02),
        (1531.0, 0.11, 1e6, 0.5), // τy = 1e6 Pa, n = 0.5
        (1000.0, 1e-3, 0.0, 0.0), // water, no roughness
        (2000.0, 10.0, 1e5, 0.3),
    ];
    for (rho, mu, tau, n) in muds {
        for r in all_laws::<R>(rho, mu, tau, n) {
            r.validate().unwrap();
            for &h in &depths {
                for &v in &speeds {
                    for &dt in &dts {
                        assert_factor_ok(&r, h, v * h, dt);
                    }
                }
                // Cross at vanishing shear rate: μ_eff → μ0, finite.
                if r.kind == RheologyKind::Cross {
                    let mu_eff = r.cross_viscosity(R::from_f64(1e-30)).to_f64();
                    assert!(mu_eff.is_finite() && rel(mu_eff, 1000.0 * mu) < 1e-5);
                }
            }
        }
    }
}

/// At the extremes (H = 1e-12 m, |u| = 1e-15 m/s, Cross shear rate → 0, τy = 1e6 Pa,
/// n = 0.5, Δt = 1e3 s and combinations) the update is finite and in [0, 1] in every
/// backend: it never reverses the velocity and never increases |u|.
#[test]
fn update_at_the_extremes() {
    extremes::<f64>();
    extremes::<f32>();
    extremes::<Fast32>();
}

/// Seeded generator (SplitMix64), so failures reproduce; the seed is printed.
struct SplitMix(u64);
impl SplitMix {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Log-uniform in [lo, hi].
    fn log_uniform(&mut self, lo: f64, hi: f64) -> f64 {
        libm::exp(libm::log(lo) + (libm::log(hi) - libm::log(lo)) * self.next())
    }
}

/// Property test over 20,000 seeded random inputs per backend: the update stays in
/// [0, 1]; in f64 it stops the flow exactly iff |q*| ≤ Δt τy/ρ (Bingham), and otherwise
/// the new magnitude s solves the implicit equation s + Δt D(s) = |q*| − Δt τy/ρ with a
/// relative residual ≤ 1e-9.
#[test]
fn update_properties_random() {
    let seed = 0x5eed_2026_u64;
    println!("seed = {seed:#x}");
    let mut rng = SplitMix(seed);
    for _ in 0..20_000 {
        let rho = 1000.0 + 1000.0 * rng.next();
        let mu = rng.log_uniform(1e-3, 10.0);
        let tau = rng.log_uniform(1e-2, 1e5);
        let n = 0.3 * rng.next();
        let h = rng.log_uniform(1e-12, 100.0);
        let s = h * rng.log_uniform(1e-15, 30.0);
        let dt = rng.log_uniform(1e-6, 1e3);
        for r in all_laws::<f32>(rho, mu, tau, n) {
            assert_factor_ok(&r, h, s, dt);
        }
        for r in all_laws::<Fast32>(rho, mu, tau, n) {
            assert_factor_ok(&r, h, s, dt);
        }
        for r in all_laws::<f64>(rho, mu, tau, n) {
            let f = assert_factor_ok(&r, h, s, dt);
            let yield_impulse = yield_impulse(&r, h, dt);
            if s <= yield_impulse {
                assert_eq!(
                    f,
                    0.0,
                    "{} must stop under the yield impulse",
                    r.kind.name()
                );
                continue;
            }
            // Residual of the implicit equation, where it is numerically meaningful.
            let s_new = f * s;
            let speed = s_new / h;
            if s_new > 1e-250 && speed.is_finite() {
                let sink = r.bed_stress(h, speed) / rho - yield_impulse / dt;
                let lhs = s_new + dt * sink + yield_impulse;
                let res = rel(lhs, s);
                assert!(
                    res <= 1e-9 || !lhs.is_finite(),
                    "{}: residual {res:e} (h={h:e} s={s:e} dt={dt:e})",
                    r.kind.name()
                );
            }
        }
    }
}

/// Steady uniform flow: with q the law's own uniform-flow discharge on slope S, the
/// explicit gravity impulse q* = q + Δt g H S followed by the update returns q, relative
/// error ≤ 1e-9 (f64), for every law and Δt from 1e-4 to 10 s.
#[test]
fn update_is_exact_in_steady_uniform_flow() {
    let slope = 0.05;
    let h = 0.08;
    for r in all_laws::<f64>(1410.0, 0.0362, 25.34, 0.02) {
        let v = r.uniform_speed(h, slope);
        assert!(
            v > 0.0,
            "{}: layer above yield depth must flow",
            r.kind.name()
        );
        // uniform_speed solves S_f(h, v) = S.
        assert!(rel(r.friction_slope(h, v), slope) < 1e-12);
        let q = h * v;
        for dt in [1e-4, 1e-2, 1.0, 10.0] {
            let q_star = q + dt * 9.81 * h * slope;
            let q_new = r.friction_factor(h, q_star, dt) * q_star;
            assert!(
                rel(q_new, q) <= 1e-9,
                "{} dt={dt}: {q_new} vs {q}",
                r.kind.name()
            );
        }
    }
    // Below the yield depth a Bingham layer has no uniform flow at all.
    let b = Rheology::<f64>::bingham(1410.0, 0.0362, 25.34, 0.0);
    let h0 = b.yield_depth(slope);
    assert_eq!(b.uniform_speed(0.99 * h0, slope), 0.0);
    assert!(b.uniform_speed(1.01 * h0, slope) > 0.0);
}

/// The exact laminar-sheet Bingham stress (`bingham-sheet`, docs/numerics.md §3.1). Norms: the
/// Buckingham-Reiner cubic 2τ³ − (3τy + 6μV/H)τ² + τy³ has a relative residual ≤ 1e-12
/// (of its largest term) over a sweep of speeds 1e-12…30 m/s and depths 1 mm…10 m;
/// τ_b → τy at rest and τ_b/(1.5 τy + 3μV/H) → 1 in fast flow (≤ 1e-3 at Bi = τy H/(μV)
/// = 1e-3); the law's uniform speed on a slope reproduces the exact sheet flux
/// q = (K′/6)(h − h0)²(2h + h0), K′ = ρgS/μ, h0 = τy/(ρgS), to 1e-12 relative; and the
/// paper's eq 5 gives a faster uniform flow (it under-resists).
#[test]
fn bingham_sheet_is_the_exact_sheet_law() {
    let (rho, mu, ty) = (1410.0, 0.0362, 25.34);
    let r = Rheology::<f64>::bingham_sheet(rho, mu, ty, 0.0);
    let mut worst: f64 = 0.0;
    for &h in &[1e-3, 1e-2, 0.1, 1.0, 10.0] {
        for k in 0..=26 {
            let v = 1e-12 * 10f64.powf(k as f64 * 0.5);
            let v = v.min(30.0);
            let t = r.sheet_stress(h, v);
            let a = 3.0 * ty + 6.0 * mu * v / h;
            let res = (2.0 * t * t * t - a * t * t + ty * ty * ty).abs() / (a * t * t);
            worst = worst.max(res);
            assert!(t >= ty, "h {h} v {v}: {t} < τy");
        }
    }
    println!("bingham-sheet: worst cubic residual {worst:.2e}");
    assert!(worst <= 1e-12);
    assert_eq!(r.sheet_stress(0.05, 0.0), ty);
    let (h, v) = (0.01, 1e3 * ty * 0.01 / mu);
    let fast = r.sheet_stress(h, v) / (1.5 * ty + 3.0 * mu * v / h);
    assert!((fast - 1.0).abs() <= 1e-3, "{fast}");
    let paper = Rheology::<f64>::bingham(rho, mu, ty, 0.0);
    for (h, slope) in [(0.05, 0.07), (0.1, 0.05), (0.5, 0.02)] {
        let h0 = ty / (rho * 9.81 * slope);
        let kp = rho * 9.81 * slope / mu;
        let q = kp / 6.0 * (h - h0) * (h - h0) * (2.0 * h + h0);
        let qn = h * r.uniform_speed(h, slope);
        println!(
            "sheet h {h} S {slope}: exact q {q:.6e}, law {qn:.6e}, eq 5 {:.6e}",
            h * paper.uniform_speed(h, slope)
        );
        assert!(rel(qn, q) <= 1e-12, "{qn} vs {q}");
        assert!(paper.uniform_speed(h, slope) * h > q);
    }
}

/// Side walls of a narrow channel (docs/numerics.md §2.7): the bed-stress increment
/// 2H(τy + 6μV/B)/B. Norms: a Newtonian sheet's uniform speed equals the closed form
/// V = ρgS / (μ (3/H² + 12/B²)) to 1e-12 relative; a Bingham layer stops below the
/// wall-raised yield depth τy/(ρgS − 2τy/B) (0.99× stops, 1.01× flows); and the implicit
/// update is exact in the steady uniform flow with side walls (≤ 1e-9, Δt 1e-4…10 s).
#[test]
fn side_walls_uniform_flow() {
    let (rho, mu, tau, b, slope) = (1410.0, 0.0362, 25.34, 0.19, 0.0699);
    let mut n = Rheology::<f64>::newtonian(rho, mu, 0.0);
    n.side_wall_width = b;
    let h = 0.025;
    let exact = rho * 9.81 * slope / (mu * (3.0 / (h * h) + 12.0 / (b * b)));
    let v = n.uniform_speed(h, slope);
    assert!(rel(v, exact) < 1e-12, "{v} vs {exact}");
    let mut bi = Rheology::<f64>::bingham(rho, mu, tau, 0.0);
    bi.side_wall_width = b;
    let rg = rho * 9.81;
    let h_stop = tau / (rg * slope - 2.0 * tau / b);
    println!(
        "Bingham yield depth with side walls {h_stop} m, without {} m",
        tau / (rg * slope)
    );
    assert_eq!(bi.uniform_speed(0.99 * h_stop, slope), 0.0);
    assert!(bi.uniform_speed(1.01 * h_stop, slope) > 0.0);
    let mut sheet = Rheology::<f64>::bingham_sheet(rho, mu, tau, 0.0);
    sheet.side_wall_width = b;
    assert_eq!(sheet.uniform_speed(0.99 * h_stop, slope), 0.0);
    for r in [n, bi, sheet] {
        let h = 0.05;
        let q = h * r.uniform_speed(h, slope);
        assert!(q > 0.0);
        for dt in [1e-4, 1e-2, 1.0, 10.0] {
            let q_star = q + dt * 9.81 * h * slope;
            let q_new = r.friction_factor(h, q_star, dt) * q_star;
            assert!(
                rel(q_new, q) <= 1e-9,
                "{} dt={dt}: {q_new} vs {q}",
                r.kind.name()
            );
        }
    }
}

/// Voellmy and Herschel–Bulkley against closed forms (docs/numerics.md §4.5). Norms, all
/// relative, f64: Voellmy's slope is μ_C + V²/(ξH) to 1e-15; Herschel–Bulkley with n = 1,
/// K = μ is the exact Bingham sheet (slope and implicit factor to 1e-12 over depths
/// 1 mm…10 m and speeds 1e-9…30 m/s); without yield it is the power-law sheet
/// τ_b = K ((1/n + 2) V/H)ⁿ to 1e-12; with yield its bed stress reproduces the sheet's
/// mean speed V = H δ^{1/n+1} (δ/(1/n+2) + τy/(1/n+1)) / (K^{1/n} τ_b²) to 1e-12, evaluated
/// here from the stress independently of the kernel's iteration.
#[test]
fn voellmy_and_herschel_bulkley_closed_forms() {
    let v = Rheology::<f64>::voellmy(2000.0, 0.2, 500.0);
    assert!(rel(v.friction_slope(0.5, 2.0), 0.2 + 4.0 / 250.0) <= 1e-15);
    assert!(v.has_yield());
    let (rho, mu, ty) = (1410.0, 0.0362, 25.34);
    let sheet = Rheology::<f64>::bingham_sheet(rho, mu, ty, 0.0);
    let hb1 = Rheology::<f64>::herschel_bulkley(rho, ty, mu, 1.0, 0.0);
    let mut worst: f64 = 0.0;
    for &h in &[1e-3, 1e-2, 0.1, 1.0, 10.0] {
        for k in 0..=20 {
            let speed = (1e-9 * 10f64.powf(k as f64 * 0.5)).min(30.0);
            worst = worst.max(rel(
                hb1.friction_slope(h, speed),
                sheet.friction_slope(h, speed),
            ));
            let (a, b) = (
                hb1.friction_factor(h, speed * h, 1e-3),
                sheet.friction_factor(h, speed * h, 1e-3),
            );
            if b > 0.0 {
                worst = worst.max(rel(a, b));
            } else {
                assert_eq!(a, 0.0);
            }
        }
    }
    println!("herschel-bulkley n = 1 vs bingham-sheet: worst {worst:.2e}");
    assert!(worst <= 1e-12);
    for n in [0.3, 0.5, 1.0, 1.6] {
        let m = 1.0 / n;
        let pl = Rheology::<f64>::herschel_bulkley(1800.0, 0.0, 8.0, n, 0.0);
        let hb = Rheology::<f64>::herschel_bulkley(1800.0, 60.0, 8.0, n, 0.0);
        for (h, speed) in [(0.05, 0.01), (0.3, 1.0), (2.0, 8.0)] {
            let tau = pl.bed_stress(h, speed);
            let exact = 8.0 * ((m + 2.0) * speed / h).powf(n);
            assert!(
                rel(tau, exact) <= 1e-12,
                "power law n {n}: {tau} vs {exact}"
            );
            let tb = hb.bed_stress(h, speed);
            let d = tb - 60.0;
            let mean =
                h * d.powf(m + 1.0) * (d / (m + 2.0) + 60.0 / (m + 1.0)) / (8f64.powf(m) * tb * tb);
            assert!(rel(mean, speed) <= 1e-12, "hb n {n}: {mean} vs {speed}");
        }
    }
}
