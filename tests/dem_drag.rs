//! Drag and buoyancy (paper eqs 14-15, docs/numerics.md §6). Kind of evidence: **analytical**
//! (terminal velocities from the force balance, exponential and hyperbolic relaxation)
//! and **conservation** (the drag impulse handed to the coupling is exactly the one
//! applied).

use debrisflow_kernel::dem::{
    Dem, DemLayout, DemParams, DragLaw, NewParticle, Stepping, Stiffness,
};
use debrisflow_suite::dem_scenes::{still_sphere, DemBuffers, FlatPlane, UniformFlow};
use std::f64::consts::PI;

const R: f64 = 0.005;
const RHO_P: f64 = 2500.0;
const RHO: f64 = 1000.0;
const G: f64 = 9.81;

fn params(drag: DragLaw<f64>, gravity: f64) -> DemParams<f64> {
    let mut p = DemParams::new(Stiffness::ContactDuration { t_c: 1e-3 }, 0.5);
    p.drag = drag;
    p.gravity = gravity;
    p.fluid_density = RHO;
    p
}

fn mass() -> f64 {
    RHO_P * 4.0 / 3.0 * PI * R.powi(3)
}

/// One particle at mid-depth of a 1000 m deep fluid moving at `(u, 0)`, run for `t_end`
/// with fluid steps `dt`; returns the samples `(t, v)`.
fn run(p: DemParams<f64>, u: f64, v0: [f64; 3], dt: f64, t_end: f64) -> Vec<(f64, [f64; 3])> {
    let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(1, 16));
    let mut dem: Dem<'_, f64, 16> = buf.dem(p).unwrap();
    let plane = FlatPlane::new(0.0, 1e4);
    let flow = UniformFlow::new(1000.0, 1000.0, u, 0.0);
    dem.insert(
        &plane,
        NewParticle {
            position: [0.0, 0.0, 500.0],
            velocity: v0,
            radius: R,
            density: RHO_P,
            element_hint: 0,
        },
    )
    .unwrap();
    let mut out = vec![(0.0, v0)];
    let mut t = 0.0;
    let n = (t_end / dt).round() as usize;
    for _ in 0..n {
        dem.advance(&plane, &flow, t, dt).unwrap();
        t += dt;
        out.push((t, dem.velocity(0).unwrap()));
    }
    out
}

/// Settling speed from `(ρ_p − ρ) V g = ½ π R² C_d(w) ρ w²` by bisection.
fn terminal(cd: impl Fn(f64) -> f64) -> f64 {
    let w_force = (RHO_P - RHO) * 4.0 / 3.0 * PI * R.powi(3) * G;
    let (mut lo, mut hi) = (1e-9, 100.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if 0.5 * PI * R * R * cd(mid) * RHO * mid * mid > w_force {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Terminal settling velocity in still water for a constant C_d = 0.44, Schiller–Naumann
/// (μ = 0.02 Pa·s, Re ≈ 260) and Bingham-corrected Schiller–Naumann (μ = 0.05 Pa·s, τ_y = 1 Pa;
/// Y = τ_y/(g d Δρ) = 0.007, below the static yield criterion). Norm: `|v_z/v_t + 1|`
/// after 3 s of settling, below 0.5 %.
#[test]
fn terminal_settling_velocity() {
    let sn = |mu: f64, tau_y: f64| {
        move |w: f64| {
            let d = 2.0 * R;
            let re = RHO * w * d / (mu + 7.0 * PI / 24.0 * tau_y * d / w);
            if re > 1000.0 {
                0.44
            } else {
                24.0 / re * (1.0 + 0.15 * re.powf(0.687))
            }
        }
    };
    let cases: [(&str, DragLaw<f64>, f64); 3] = [
        (
            "constant Cd",
            DragLaw::Constant { cd: 0.44 },
            terminal(|_| 0.44),
        ),
        (
            "Schiller-Naumann",
            DragLaw::SchillerNaumann { viscosity: 0.02 },
            terminal(sn(0.02, 0.0)),
        ),
        (
            "Bingham SN",
            DragLaw::Bingham {
                viscosity: 0.05,
                yield_stress: 1.0,
            },
            terminal(sn(0.05, 1.0)),
        ),
    ];
    for (name, law, vt) in cases {
        let out = run(params(law, G), 0.0, [0.0; 3], 0.01, 3.0);
        let vz = out.last().unwrap().1[2];
        let err = (vz / vt + 1.0).abs();
        println!("{name}: v_z = {vz:.6} m/s, terminal {vt:.6} (err {err:.2e})");
        assert!(err < 5e-3, "{name}: {vz} vs {vt}");
    }
}

/// Relaxation to a uniform flow u = 1 m/s from rest, no gravity. Stokes drag
/// (μ = 1 Pa·s): `w(t) = w₀ exp(−t/τ)`, `τ = m/(3πμd)`; constant C_d = 0.44:
/// `w(t) = w₀/(1 + t/T)`, `T = 2m/(ρ π R² C_d w₀)`. Norms: the time constant from
/// `ln(w/w₀)` at t = τ, 2τ, 3τ within 0.5 % of τ; for C_d the largest deviation
/// `|w/w₀ − 1/(1 + t/T)|` over t ≤ 5T below 0.5 %. Default sub-step factor (0.05).
#[test]
fn relaxation_to_uniform_flow() {
    let mu = 1.0;
    let tau = mass() / (3.0 * PI * mu * 2.0 * R);
    let dt = tau / 10.0;
    let out = run(
        params(DragLaw::Stokes { viscosity: mu }, 0.0),
        1.0,
        [0.0; 3],
        dt,
        3.0 * tau,
    );
    for k in 1..=3 {
        let (t, v) = out[10 * k];
        let w = 1.0 - v[0];
        let tau_fit = -t / w.ln();
        println!("Stokes: t = {k} tau, tau_fit/tau = {:.6}", tau_fit / tau);
        assert!((tau_fit / tau - 1.0).abs() < 5e-3);
    }
    let cd = 0.44;
    let tt = 2.0 * mass() / (RHO * PI * R * R * cd * 1.0);
    let out = run(
        params(DragLaw::Constant { cd }, 0.0),
        1.0,
        [0.0; 3],
        tt / 20.0,
        5.0 * tt,
    );
    let worst = out
        .iter()
        .map(|(t, v)| ((1.0 - v[0]) - 1.0 / (1.0 + t / tt)).abs())
        .fold(0.0, f64::max);
    println!("constant Cd: T = {tt:.4e} s, max |w/w0 - 1/(1+t/T)| = {worst:.2e}");
    assert!(worst < 5e-3);
}

/// The drag impulse reported for the coupling is the one applied: over each fluid step,
/// `m Δv = J + F_B Δt` (F_B: the constant buoyant weight of a submerged particle) for
/// three particles in a uniform flow, with the start-of-step element and position.
/// Norm: `|m Δv − F_B Δt − J| / |m Δv|` per component below 1e-12 (f64 round-off of
/// ~10³ sub-steps); a particle above the surface reports J = 0 exactly. Both schemes: the
/// uniform one sub-steps (more than one sub-step per fluid step), the multirate one takes
/// the exponential step.
#[test]
fn drag_impulse_is_exact() {
    for stepping in [Stepping::Uniform, Stepping::Multirate] {
        drag_impulse_is_exact_in(stepping);
    }
}

fn drag_impulse_is_exact_in(stepping: Stepping) {
    let mut p = params(DragLaw::SchillerNaumann { viscosity: 1e-3 }, G);
    p.stepping = stepping;
    let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(4, 64));
    let mut dem: Dem<'_, f64, 16> = buf.dem(p).unwrap();
    let plane = FlatPlane::new(0.0, 1e4);
    let flow = UniformFlow::new(10.0, 10.0, 0.7, -0.3);
    let starts = [
        ([0.0, 0.0, 5.0], [0.0, 0.0, 0.0]),
        ([1.0, 0.0, 5.0], [2.0, 1.0, 0.5]),
        ([2.0, 0.0, 8.0], [-1.0, 0.3, -0.2]),
        ([3.0, 0.0, 50.0], [0.1, 0.0, 0.0]),
    ];
    for (x, v) in starts {
        dem.insert(
            &plane,
            NewParticle {
                position: x,
                velocity: v,
                radius: R,
                density: RHO_P,
                element_hint: 0,
            },
        )
        .unwrap();
    }
    let m = mass();
    let fb = (RHO * 4.0 / 3.0 * PI * R.powi(3) - m) * G;
    let dt = 0.01;
    let mut t = 0.0;
    let mut worst: f64 = 0.0;
    for _ in 0..20 {
        let v0: Vec<[f64; 3]> = (0..4).map(|i| dem.velocity(i).unwrap()).collect();
        let x0: Vec<[f64; 3]> = (0..4).map(|i| dem.position(i).unwrap()).collect();
        let rep = dem.advance(&plane, &flow, t, dt).unwrap();
        t += dt;
        for i in 0..3 {
            let (j, e, pos) = dem.drag_impulse(i).unwrap();
            assert_eq!(e, 0);
            assert_eq!(pos, x0[i]);
            let v1 = dem.velocity(i).unwrap();
            for k in 0..3 {
                let mdv = m * (v1[k] - v0[i][k]);
                let body = if k == 2 { fb * dt } else { 0.0 };
                let err = (mdv - body - j[k]).abs() / mdv.abs().max(1e-300);
                worst = worst.max(err);
            }
        }
        let (j3, _, _) = dem.drag_impulse(3).unwrap();
        assert_eq!(j3, [0.0; 3]);
        assert!(rep.substeps > 1 || stepping == Stepping::Multirate);
    }
    println!("drag impulse ({stepping:?}): worst relative mismatch {worst:.2e}");
    assert!(worst < 1e-12);
}

/// An isolated particle in a uniform flow, neutrally buoyant (no net body force), Stokes
/// drag (linear, `τ = m/(3πμd)`), released at rest: with the multirate stepping it takes
/// one step per fluid step and its velocity equals the exact `u (1 − e^(−t/τ))` at every
/// fluid step, for steps of 0.1 τ, τ and 10 τ. Norm: `|v − v_exact| / u` per component
/// (y and z exactly 0) below 1e-12, and one particle step per fluid step.
#[test]
fn isolated_particle_reaches_the_exact_drag_velocity_in_one_step() {
    let mu = 1.0;
    let u = 1.5;
    for ratio in [0.1, 1.0, 10.0] {
        let mut p = params(DragLaw::Stokes { viscosity: mu }, G);
        p.stepping = Stepping::Multirate;
        let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(1, 16));
        let mut dem: Dem<'_, f64, 16> = buf.dem(p).unwrap();
        let plane = FlatPlane::new(0.0, 1e4);
        let flow = UniformFlow::new(1000.0, 1000.0, u, 0.0);
        let pos = [0.0, 0.0, 500.0];
        dem.insert(&plane, still_sphere(pos, R, RHO)).unwrap();
        let m = dem.mass(0).unwrap();
        let tau = m / (3.0 * PI * mu * 2.0 * R);
        let dt = ratio * tau;
        let (mut t, mut worst) = (0.0, 0.0f64);
        for _ in 0..30 {
            let rep = dem.advance(&plane, &flow, t, dt).unwrap();
            t += dt;
            assert_eq!(rep.particle_steps, 1, "one step per fluid step");
            let v = dem.velocity(0).unwrap();
            let exact = u * -(-t / tau).exp_m1();
            worst = worst.max((v[0] - exact).abs() / u);
            assert_eq!([v[1], v[2]], [0.0, 0.0]);
        }
        println!("dt = {ratio} tau: worst |v - v_exact| / u = {worst:.2e}");
        assert!(worst < 1e-12, "dt = {ratio} tau: {worst:e}");
    }
}

/// The field case's boulder mobility: in the 2.2 h channel flow of the synthetic fan
/// without boulders (`caraballeda_fluid.toml`: H ≈ 1.7 m, U ≈ 6.5 m/s, docs/validation.md)
/// a boulder at rest on a flat bed slides exactly when the drag at zero particle velocity
/// (eq 15, Ansley-Smith, wetted segment) exceeds μ_f times its buoyant weight (eq 14,
/// submerged cap). The threshold diameter d* comes from that balance by bisection on the
/// kernel's own force functions; the DEM must then move a boulder of 0.9 d* by more than
/// 1 m in 5 s and hold one of 1.1 d* to within 1 cm.
#[test]
fn field_flow_moves_boulders_below_the_friction_threshold_only() {
    use debrisflow_kernel::dem::forces::{drag_coefficient, submerged_cap};
    let (h, u, rho, rho_p, mu_f) = (1.7, 6.5, 1531.0, 2600.0, 0.5);
    let law = DragLaw::Bingham {
        viscosity: 0.11,
        yield_stress: 105.0,
    };
    // Drag minus Coulomb limit at rest, N (positive: the flow wins).
    let excess = |d: f64| {
        let r = 0.5 * d;
        let (v_sub, area) = submerged_cap(r, r, h);
        let drag = drag_coefficient(&law, area, d, rho, u).d * u;
        let w_b = (rho_p * 4.0 / 3.0 * PI * r.powi(3) - rho * v_sub) * G;
        drag - mu_f * w_b
    };
    let (mut lo, mut hi) = (0.2, 6.0);
    assert!(excess(lo) > 0.0 && excess(hi) < 0.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if excess(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let d_star = 0.5 * (lo + hi);
    println!("field flow H = {h} m, U = {u} m/s: boulders below d* = {d_star:.3} m move");
    for (f, moves) in [(0.9, true), (1.1, false)] {
        let r = 0.5 * f * d_star;
        let mut p = DemParams::new(Stiffness::ContactDuration { t_c: 0.05 }, 0.3);
        p.drag = law;
        p.fluid_density = rho;
        p.mu_bed = mu_f;
        p.mu_particle = mu_f;
        p.mu_wall = mu_f;
        let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(1, 16));
        let mut dem: Dem<'_, f64, 16> = buf.dem(p).unwrap();
        let plane = FlatPlane::new(0.0, 1e4);
        let flow = UniformFlow::new(h, h, u, 0.0);
        let start = [0.0, 0.0, r];
        dem.insert(&plane, still_sphere(start, r, rho_p)).unwrap();
        let mut t = 0.0;
        for _ in 0..100 {
            dem.advance(&plane, &flow, t, 0.05).unwrap();
            t += 0.05;
        }
        let x = dem.position(0).unwrap();
        let moved = (x[0] - start[0]).hypot(x[1] - start[1]);
        if moves {
            assert!(moved > 1.0, "d = {:.3} m moved only {moved} m", 2.0 * r);
        } else {
            assert!(moved < 0.01, "d = {:.3} m moved {moved} m", 2.0 * r);
        }
    }
}
