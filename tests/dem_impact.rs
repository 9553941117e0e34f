//! DEM contact verification, kind of evidence: **analytical** (closed forms of the linear
//! spring-dashpot, docs/numerics.md §5), after Chung & Ooi (2011) tests 1-4 adapted to a linear
//! spring (no rotation).
//!
//! `K_N` is mapped from the Hertz parameters of each test as LIGGGHTS `hooke` does,
//! `K_N = 16/15 √R* E* (15 m* V²/(16 √R* E*))^{1/5}` (docs/numerics.md §5), so the maximum overlap
//! equals Hertz's; the pass criteria are the linear model's own closed forms.

use debrisflow_kernel::dem::{DemLayout, DemParams, NewParticle, Stepping, Stiffness};
use debrisflow_suite::dem_scenes::{BoxTerrain, DemBuffers, FlatPlane, UniformFlow};
use std::f64::consts::PI;

/// DEM sub-steps per contact duration in these tests: Δt = t_c/1000 of the lightest pair.
/// The rebound error of the explicit dashpot is first order in Δt; worst over these tests
/// (e = 0.2), measured: 20 steps → 1.7 %, 100 → 1.7 %, 500 → 0.28 %, 1000 → 0.15 %
/// (durations 0.6 %, 0.5 %, 0.1 %, 0.05 %). The 0.5 % criterion at low e therefore needs
/// about t_c/500.
const STEPS_PER_CONTACT: f64 = 1000.0;
/// Fluid steps (sampling interval of the gap) per expected contact duration.
const SAMPLES_PER_TC: f64 = 100.0;

struct Material {
    e_young: f64,
    nu: f64,
    rho: f64,
}

fn hertz_kn(r_star: f64, e_star: f64, m_star: f64, v: f64) -> f64 {
    16.0 / 15.0
        * r_star.sqrt()
        * e_star
        * (15.0 * m_star * v * v / (16.0 * r_star.sqrt() * e_star)).powf(0.2)
}

fn expected_tc(k: f64, m_star: f64, e: f64) -> f64 {
    let ln_e = e.ln();
    let zeta = -ln_e / (PI * PI + ln_e * ln_e).sqrt();
    PI / ((k / m_star).sqrt() * (1.0 - zeta * zeta).sqrt())
}

/// Result of one impact: normal rebound ratio −v_n'/v_n, contact duration (s),
/// tangential velocity after (m/s), largest overlap (m, sampled once per fluid step).
struct Impact {
    ratio: f64,
    duration: f64,
    vt_after: f64,
    max_overlap: f64,
}

/// Two equal spheres approaching head-on along x at ±v (no gravity, no fluid).
fn two_spheres(mat: &Material, r: f64, v: f64, e: f64) -> (Impact, f64) {
    let m = mat.rho * 4.0 / 3.0 * PI * r.powi(3);
    let m_star = m / 2.0;
    let e_star = mat.e_young / (2.0 * (1.0 - mat.nu * mat.nu));
    let k = hertz_kn(r / 2.0, e_star, m_star, 2.0 * v);
    let tc = expected_tc(k, m_star, e);
    let mut params = DemParams::new(Stiffness::Constant { k_n: k }, e);
    params.gravity = 0.0;
    params.steps_per_contact = STEPS_PER_CONTACT;
    let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(2, 64));
    let mut dem = buf.dem(params).unwrap();
    let plane = FlatPlane::new(-100.0, 1e3);
    let dry = UniformFlow::dry();
    let gap0 = 0.2 * v * tc;
    for (x, vx) in [(-(r + gap0 / 2.0), v), (r + gap0 / 2.0, -v)] {
        dem.insert(
            &plane,
            NewParticle {
                position: [x, 0.0, 0.0],
                velocity: [vx, 0.0, 0.0],
                radius: r,
                density: mat.rho,
                element_hint: 0,
            },
        )
        .unwrap();
    }
    let gap = |d: &debrisflow_kernel::dem::Dem<'_, f64, 16>| {
        d.position(1).unwrap()[0] - d.position(0).unwrap()[0] - 2.0 * r
    };
    let imp = run(
        &mut dem,
        &plane,
        &dry,
        tc,
        gap,
        |d| d.velocity(1).unwrap()[0] - d.velocity(0).unwrap()[0],
        |_| 0.0,
        2.0 * v,
    );
    (imp, tc)
}

/// Drives an impact to separation; `gap` and `vn` (relative normal velocity, positive
/// separating) are read from the store after each fluid step.
#[allow(clippy::too_many_arguments)]
fn run<T: debrisflow_kernel::dem::Terrain<f64>>(
    dem: &mut debrisflow_kernel::dem::Dem<'_, f64, 16>,
    terrain: &T,
    flow: &UniformFlow<f64>,
    tc: f64,
    gap: impl Fn(&debrisflow_kernel::dem::Dem<'_, f64, 16>) -> f64,
    vn: impl Fn(&debrisflow_kernel::dem::Dem<'_, f64, 16>) -> f64,
    vt: impl Fn(&debrisflow_kernel::dem::Dem<'_, f64, 16>) -> f64,
    vn0: f64,
) -> Impact {
    let dt = tc / SAMPLES_PER_TC;
    let mut t = 0.0;
    let mut g_prev = gap(dem);
    let mut t_in = None;
    let mut t_out = None;
    let mut max_overlap = 0.0f64;
    let mut resolved = false;
    for _ in 0..(10.0 * SAMPLES_PER_TC) as usize {
        let rep = dem.advance(terrain, flow, t, dt).unwrap();
        resolved |= rep.clusters > 0 || dem.params().stepping == Stepping::Uniform;
        t += dt;
        let g = gap(dem);
        max_overlap = max_overlap.max(-g);
        if g_prev > 0.0 && g <= 0.0 && t_in.is_none() {
            t_in = Some(t - dt + dt * g_prev / (g_prev - g));
        }
        if g_prev <= 0.0 && g > 0.0 && t_in.is_some() {
            t_out = Some(t - dt + dt * (-g_prev) / (g - g_prev));
            break;
        }
        g_prev = g;
    }
    let duration = t_out.expect("contact ended") - t_in.expect("contact began");
    // The impact went through the resolved spring-dashpot (eqs 16-21) sub-steps.
    assert!(resolved, "impact not sub-stepped");
    Impact {
        ratio: vn(dem) / vn0,
        duration,
        vt_after: vt(dem),
        max_overlap,
    }
}

/// A sphere moving at `vn` towards the wall x = 0 of a box, with tangential velocity `vt`
/// along y; no gravity, no fluid, sphere far above the bed.
fn sphere_wall(
    mat: &Material,
    r: f64,
    vn: f64,
    vt: f64,
    e: f64,
    mu: f64,
    kt_ratio: Option<f64>,
) -> (Impact, f64) {
    let m = mat.rho * 4.0 / 3.0 * PI * r.powi(3);
    let e_star = mat.e_young / (1.0 - mat.nu * mat.nu);
    let k = hertz_kn(r, e_star, m, (vn * vn + vt * vt).sqrt());
    let tc = expected_tc(k, m, e);
    let mut params = DemParams::new(Stiffness::Constant { k_n: k }, e);
    params.gravity = 0.0;
    params.steps_per_contact = STEPS_PER_CONTACT;
    params.mu_wall = mu;
    if let Some(kt) = kt_ratio {
        params.kt_ratio = kt;
    }
    let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(1, 64));
    let mut dem = buf.dem(params).unwrap();
    let side = 1000.0 * r;
    let bx = BoxTerrain::new(side, side);
    let dry = UniformFlow::dry();
    let gap0 = 0.2 * vn * tc;
    dem.insert(
        &bx,
        NewParticle {
            position: [r + gap0, side / 2.0, 100.0 * r],
            velocity: [-vn, vt, 0.0],
            radius: r,
            density: mat.rho,
            element_hint: 0,
        },
    )
    .unwrap();
    let imp = run(
        &mut dem,
        &bx,
        &dry,
        tc,
        |d| d.position(0).unwrap()[0] - r,
        |d| d.velocity(0).unwrap()[0],
        |d| d.velocity(0).unwrap()[1],
        vn,
    );
    (imp, tc)
}

const GLASS: Material = Material {
    e_young: 48e9,
    nu: 0.20,
    rho: 2800.0,
};
const LIMESTONE: Material = Material {
    e_young: 20e9,
    nu: 0.25,
    rho: 2500.0,
};
const AL_ALLOY: Material = Material {
    e_young: 70e9,
    nu: 0.30,
    rho: 2699.0,
};
const MG_ALLOY: Material = Material {
    e_young: 40e9,
    nu: 0.35,
    rho: 1800.0,
};
const AL2O3: Material = Material {
    e_young: 380e9,
    nu: 0.23,
    rho: 4000.0,
};
const CAST_IRON: Material = Material {
    e_young: 100e9,
    nu: 0.25,
    rho: 7000.0,
};

/// Restitutions swept.
const E_SWEEP: [f64; 9] = [0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0];
/// Rebound-ratio tolerance (relative): Chung & Ooi's 0.5 %.
const TOL_E: f64 = 5e-3;
/// Contact-duration tolerance (relative): 1 %.
const TOL_TC: f64 = 1e-2;
/// Largest admitted rebound ratio above 1 for e = 1 (4.0e-9 measured at Δt = t_c/500: the
/// discrete entry and exit of the contact, not a drift; it scales with Δt²).
const E1_GAIN: f64 = 1e-8;

fn check(label: &str, e: f64, imp: &Impact, tc: f64) {
    let err_e = (imp.ratio / e - 1.0).abs();
    let err_t = (imp.duration / tc - 1.0).abs();
    println!(
        "{label:>22} e={e:.1}: rebound {:.6} (err {:.2e}), t_c {:.4e} s vs {:.4e} (err {:.2e})",
        imp.ratio, err_e, imp.duration, tc, err_t
    );
    assert!(
        err_e < TOL_E,
        "{label} e={e}: rebound ratio {} vs {e}",
        imp.ratio
    );
    assert!(
        err_t < TOL_TC,
        "{label} e={e}: duration {} vs {tc}",
        imp.duration
    );
    if e == 1.0 {
        // e = 1 gains no energy beyond the integrator's O((ω Δt)²) residual.
        assert!(
            imp.ratio <= 1.0 + E1_GAIN,
            "{label}: e = 1 gained energy, ratio {}",
            imp.ratio
        );
    }
}

/// Chung & Ooi test 1 (two spheres, R = 10 mm, ±10 m/s; glass and limestone), every e of
/// the sweep. Norms: |v_n'/v_n / e − 1| < 0.5 %, |t_c/t_c,exact − 1| < 1 %, and for e = 1
/// `v_n'/v_n ≤ 1 + 1e-8` (no energy gain beyond the integrator residual).
#[test]
fn test1_two_spheres() {
    for (name, mat) in [("T1 glass", &GLASS), ("T1 limestone", &LIMESTONE)] {
        for e in E_SWEEP {
            let (imp, tc) = two_spheres(mat, 0.01, 10.0, e);
            check(name, e, &imp, tc);
        }
    }
}

/// Chung & Ooi test 2 (sphere against a rigid wall, R = 0.1 m, 0.2 m/s; Al and Mg alloys),
/// every e of the sweep. Same norms as test 1.
#[test]
fn test2_sphere_wall() {
    for (name, mat) in [("T2 Al alloy", &AL_ALLOY), ("T2 Mg alloy", &MG_ALLOY)] {
        for e in E_SWEEP {
            let (imp, tc) = sphere_wall(mat, 0.1, 0.2, 0.0, e, 0.0, None);
            check(name, e, &imp, tc);
        }
    }
}

/// Chung & Ooi test 3 (restitution sweep 0.2-1.0, sphere on a wall, R = 2.5 mm, 3.9 m/s;
/// Al₂O₃ and cast iron). Pass criterion of the test: −v_n'/v_n = e within 0.5 %; the
/// duration within 1 %.
#[test]
fn test3_restitution_sweep() {
    for (name, mat) in [("T3 Al2O3", &AL2O3), ("T3 cast iron", &CAST_IRON)] {
        for e in E_SWEEP {
            let (imp, tc) = sphere_wall(mat, 0.0025, 3.9, 0.0, e, 0.0, None);
            check(name, e, &imp, tc);
        }
    }
}

/// The Hertz mapping of test 1 (glass, R = 10 mm, ±10 m/s, e = 1) through the kernel:
/// the two spheres' largest overlap equals Hertz's δ_max = (15 m* v²/(16 E* √R*))^{2/5}
/// and the contact lasts π δ_max / v, 1.07 times Hertz's 2.94 δ_max / v (Johnson 1985,
/// §11.4), which for these spheres are the docs/numerics.md §5 figures K_N = 3.12e7 N/m
/// and t_c = 40.4 µs. Norm: relative, 1 % (the overlap is sampled 100 times per contact,
/// which reads its peak low by at most 5e-4; the figures are given to three digits).
#[test]
fn test1_glass_hertz_overlap_and_duration() {
    let (r, v): (f64, f64) = (0.01, 10.0);
    let m = GLASS.rho * 4.0 / 3.0 * PI * r.powi(3);
    let (r_star, m_star) = (r / 2.0, m / 2.0);
    let e_star = GLASS.e_young / (2.0 * (1.0 - GLASS.nu * GLASS.nu));
    let vrel = 2.0 * v;
    let delta = (15.0 * m_star * vrel * vrel / (16.0 * e_star * r_star.sqrt())).powf(0.4);
    let t_hertz = 2.94 * delta / vrel;
    let (imp, _) = two_spheres(&GLASS, r, v, 1.0);
    let k = hertz_kn(r_star, e_star, m_star, vrel);
    println!(
        "T1 glass: K_N = {k:.4e} N/m; overlap {:.5e} m (Hertz {delta:.5e}), contact {:.4e} s (pi/2.94 x Hertz {:.4e}, Hertz {t_hertz:.4e})",
        imp.max_overlap,
        imp.duration,
        PI / 2.94 * t_hertz
    );
    let rel = |a: f64, b: f64| (a / b - 1.0).abs();
    assert!(
        rel(imp.max_overlap, delta) < 1e-2,
        "overlap {}",
        imp.max_overlap
    );
    assert!(
        rel(imp.duration, PI / 2.94 * t_hertz) < 1e-2,
        "duration {}",
        imp.duration
    );
    assert!(rel(k, 3.12e7) < 1e-2, "K_N {k}");
    assert!(rel(t_hertz, 40.4e-6) < 1e-2, "Hertz t_c {t_hertz}");
}

/// Chung & Ooi test 4 without rotation: oblique impact of an Al₂O₃ sphere (R = 2.5 mm,
/// |v| = 3.9 m/s, μ = 0.092, e = 0.98) on a wall, against the closed forms of the linear
/// model with `K_T = K_N (1 − ζ²)` (tangential and damped normal frequencies equal):
/// - **sticking** for `v_t/v_n ≤ μ e`: the tangential spring never slips and returns its
///   energy, `v_t' = −v_t`;
/// - **sliding** for `v_t/v_n ≥ μ (2 + e)/(1 − ζ²)`: the spring stays at the Coulomb cap
///   `μ K_N δ` for the whole contact, `v_t' = v_t − μ (1 + e) v_n` (the rigid-body
///   result; the rigid threshold μ(1+e) of docs/numerics.md §5 lies inside the mixed band between).
///
/// Norm: `|v_t' − v_t',exact| / |v_t| < 0.5 %`, and the normal rebound within 0.5 %.
#[test]
fn test4_oblique_impact() {
    let (mu, e, v): (f64, f64, f64) = (0.092, 0.98, 3.9);
    let ln_e: f64 = e.ln();
    let zeta2 = ln_e * ln_e / (PI * PI + ln_e * ln_e);
    let stick_max = mu * e;
    let slide_min = mu * (2.0 + e) / (1.0 - zeta2);
    println!("stick for tan a <= {stick_max:.4} ({:.2} deg), slide for tan a >= {slide_min:.4} ({:.2} deg)",
        stick_max.atan().to_degrees(), slide_min.atan().to_degrees());
    for deg in [
        1.0f64, 2.0, 3.0, 4.0, 5.0, 16.0, 20.0, 30.0, 45.0, 60.0, 80.0,
    ] {
        let a = deg.to_radians();
        let (vn, vt) = (v * a.cos(), v * a.sin());
        let (imp, _) = sphere_wall(&AL2O3, 0.0025, vn, vt, e, mu, Some(1.0 - zeta2));
        let ratio_t = vt / vn;
        let exact = if ratio_t <= stick_max {
            -vt
        } else {
            assert!(ratio_t >= slide_min, "angle {deg} is in the mixed band");
            vt - mu * (1.0 + e) * vn
        };
        let err = (imp.vt_after - exact).abs() / vt;
        println!(
            "T4 {deg:>4} deg: v_t' = {:+.6} m/s, closed form {:+.6} (err {:.2e}), v_n'/v_n = {:.5}",
            imp.vt_after, exact, err, imp.ratio
        );
        assert!(
            err < 5e-3,
            "angle {deg}: v_t' = {} vs {exact}",
            imp.vt_after
        );
        assert!((imp.ratio / e - 1.0).abs() < 5e-3);
    }
}

/// Mass-scaled stiffness (`Stiffness::ContactDuration`, the field-case option): spheres of
/// very different masses (R = 0.5 m and 3 m boulders of 2600 kg/m³, head-on at 5 m/s
/// each) all rebound with e; without the stiffness floor they last the requested
/// t_c = 2 ms, with it (`K_N = ½ m_max (π² + ln²e)/t_c²`) `t_c √(2 m*/m_max)` (equal
/// spheres: t_c). Norms: rebound within 0.5 %, duration within 1 %.
#[test]
fn contact_duration_stiffness() {
    let tc = 2e-3;
    for (floor, e) in [(false, 0.3), (false, 0.8), (true, 0.3), (true, 0.8)] {
        for (r1, r2) in [(0.5, 0.5), (0.5, 3.0), (3.0, 3.0)] {
            let (m1, m2): (f64, f64) = (r1 * r1 * r1, r2 * r2 * r2);
            let m_star = m1 * m2 / (m1 + m2);
            let te = if floor {
                tc * (2.0 * m_star / m1.max(m2)).sqrt()
            } else {
                tc
            };
            let mut params = DemParams::new(Stiffness::ContactDuration { t_c: tc }, e);
            params.stiffness_floor = floor;
            params.gravity = 0.0;
            params.steps_per_contact = STEPS_PER_CONTACT;
            let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(2, 64));
            let mut dem = buf.dem(params).unwrap();
            let plane = FlatPlane::new(-100.0, 1e3);
            let dry = UniformFlow::dry();
            let v = 5.0;
            let gap0 = 0.2 * v * tc;
            for (x, vx, r) in [(-(r1 + gap0 / 2.0), v, r1), (r2 + gap0 / 2.0, -v, r2)] {
                dem.insert(
                    &plane,
                    NewParticle {
                        position: [x, 0.0, 0.0],
                        velocity: [vx, 0.0, 0.0],
                        radius: r,
                        density: 2600.0,
                        element_hint: 0,
                    },
                )
                .unwrap();
            }
            let imp = run(
                &mut dem,
                &plane,
                &dry,
                te,
                |d| d.position(1).unwrap()[0] - d.position(0).unwrap()[0] - r1 - r2,
                |d| d.velocity(1).unwrap()[0] - d.velocity(0).unwrap()[0],
                |_| 0.0,
                2.0 * v,
            );
            check(&format!("t_c mode R {r1}/{r2}, floor {floor}"), e, &imp, te);
        }
    }
}

/// The stiffness floor: a 6 m boulder resting on a 1 m one resting on the bed (2600
/// kg/m³, dry, the field case's t_c = 0.05 s, e = 0.3, 10 steps per contact), dropped
/// into contact at rest, 4 s. With the floor (default) the pair's spring is that of two
/// 6 m boulders, so the largest overlap is at most twice (the load suddenly applied)
/// the static overlap of equal boulders, `2 g t_c²/(π² + ln²e)`, over the 1 m diameter
/// (0.43 %); without it the pair's spring follows the 1 m boulder's mass and the
/// overlap exceeds 10 % of its diameter. Norm: largest `overlap / d_min` reported.
#[test]
fn stiffness_floor_holds_a_large_boulder_on_a_small_one() {
    let tc = 0.05;
    let e: f64 = 0.3;
    let ln_e = e.ln();
    let d_eq = 2.0 * 9.81 * tc * tc / (PI * PI + ln_e * ln_e);
    let mut worst = [0.0f64; 2];
    for (k, floor) in [true, false].into_iter().enumerate() {
        let mut params = DemParams::new(Stiffness::ContactDuration { t_c: tc }, e);
        params.steps_per_contact = 10.0;
        params.stiffness_floor = floor;
        params.rest_speed = 0.0;
        let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(2, 64));
        let mut dem = buf.dem(params).unwrap();
        let plane = FlatPlane::new(0.0, 1e3);
        let dry = UniformFlow::dry();
        for (z, r) in [(0.5, 0.5), (1.0 + 3.0, 3.0)] {
            dem.insert(
                &plane,
                NewParticle {
                    position: [0.0, 0.0, z],
                    velocity: [0.0; 3],
                    radius: r,
                    density: 2600.0,
                    element_hint: 0,
                },
            )
            .unwrap();
        }
        let mut t = 0.0;
        for _ in 0..80 {
            let rep = dem.advance(&plane, &dry, t, 0.05).unwrap();
            t += 0.05;
            worst[k] = worst[k].max(rep.max_overlap_ratio);
        }
    }
    println!(
        "6 m on 1 m: largest overlap / d_min {:.3} % with the floor (limit {:.3} %), {:.2} % without",
        100.0 * worst[0],
        200.0 * d_eq,
        100.0 * worst[1]
    );
    assert!(worst[0] <= 2.0 * d_eq, "floor: {}", worst[0]);
    assert!(worst[1] > 0.1, "no floor: {}", worst[1]);
}
