//! A sphere on an inclined, triangulated bed. Kind of evidence: **analytical**
//! (Coulomb friction of a rigid block; the tangential spring of docs/numerics.md §5).
//!
//! The bed is `z = −x tan θ` split into 2 × 20 × 20 triangles of 0.1 m, so a sliding
//! sphere crosses triangle edges and diagonals (shared features counted once, tangential
//! spring carried across). Marble: R = 12.5 mm, ρ_p = 2500 kg/m³, K_N = 1e6 N/m (paper),
//! e = 0.5, K_T = 2/7 K_N, μ_bed = 0.4, dry, g = 9.81 m/s².

use debrisflow_kernel::dem::{Dem, DemLayout, DemParams, Stepping, Stiffness};
use debrisflow_suite::dem_scenes::{still_sphere, DemBuffers, InclinedPlane, UniformFlow};
use std::f64::consts::PI;

const R: f64 = 0.0125;
const RHO: f64 = 2500.0;
const K_N: f64 = 1e6;
const MU: f64 = 0.4;
const G: f64 = 9.81;

/// Both ways of stepping a bed contact: resolved spring-dashpot sub-steps (uniform) and
/// the implicit enduring contact of the multirate stepping, one step per 10 ms fluid step
/// split only by travel (asserted: never sub-stepped as a cluster or an impact).
const SCHEMES: [Stepping; 2] = [Stepping::Uniform, Stepping::Multirate];

/// Places a sphere resting on the plane at `x0` (statically loaded normal overlap) and runs
/// it for `t_end` s with `stepping`; returns (times, distance along the slope, speed along
/// the slope).
fn run(stepping: Stepping, theta: f64, x0: f64, t_end: f64) -> Vec<(f64, f64, f64)> {
    let mut params = DemParams::new(Stiffness::Constant { k_n: K_N }, 0.5);
    params.mu_bed = MU;
    params.stepping = stepping;
    let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(1, 16));
    let mut dem: Dem<'_, f64, 16> = buf.dem(params).unwrap();
    let plane = InclinedPlane::new(theta, 1.0, 20);
    let dry = UniformFlow::dry();
    let m = RHO * 4.0 / 3.0 * PI * R.powi(3);
    let delta = m * G * theta.cos() / K_N;
    let (n, s) = (
        [theta.sin(), 0.0, theta.cos()],
        [theta.cos(), 0.0, -theta.sin()],
    );
    let y0 = 0.03;
    let base = [x0, y0, -x0 * theta.tan()];
    let p = [0, 1, 2].map(|k| base[k] + n[k] * (R - delta));
    dem.insert(&plane, still_sphere(p, R, RHO)).unwrap();
    let dt = 1e-2;
    let mut out = vec![(0.0, 0.0, 0.0)];
    let mut t = 0.0;
    while t < t_end - 1e-12 {
        let rep = dem.advance(&plane, &dry, t, dt).unwrap();
        if stepping == Stepping::Multirate {
            assert_eq!(rep.clusters, 0, "an enduring contact, not sub-stepped");
        }
        t += dt;
        let x = dem.position(0).unwrap();
        let v = dem.velocity(0).unwrap();
        let d: f64 = (0..3).map(|k| (x[k] - p[k]) * s[k]).sum();
        let vs: f64 = (0..3).map(|k| v[k] * s[k]).sum();
        out.push((t, d, vs));
    }
    out
}

/// tan θ = μ/2 < μ_f: the sphere stays put, in both schemes. Norm: over 1 s, the largest displacement
/// along the slope is at most twice the static spring deflection `m g sin θ / K_T` (the
/// suddenly loaded, undamped tangential spring overshoots to twice its static value), with 1 % margin.
#[test]
fn rests_when_tan_theta_below_mu() {
    let theta = (0.5 * MU).atan();
    let m = RHO * 4.0 / 3.0 * PI * R.powi(3);
    let xi_static = m * G * theta.sin() / (2.0 / 7.0 * K_N);
    for stepping in SCHEMES {
        let out = run(stepping, theta, -0.55, 1.0);
        let dmax = out.iter().map(|o| o.1.abs()).fold(0.0, f64::max);
        println!(
            "rest ({stepping:?}): max displacement {dmax:.3e} m, static deflection {xi_static:.3e} m, ratio {:.3}",
            dmax / xi_static
        );
        assert!(dmax <= 2.0 * xi_static * 1.01, "moved {dmax} m");
    }
}

/// tan θ = 2 μ_f: the sphere slides with `a = g (sin θ − μ_f cos θ)`, in both schemes.
/// Norm: the mean
/// acceleration along the slope between t = 0.2 s and 0.9 s (1.3 m of travel over
/// ~13 squares of triangles) within 0.5 % of that value.
#[test]
fn slides_when_tan_theta_above_mu() {
    let theta = (2.0 * MU).atan();
    let a_exact = G * (theta.sin() - MU * theta.cos());
    for stepping in SCHEMES {
        let out = run(stepping, theta, -0.9, 0.9);
        let at = |t: f64| out.iter().find(|o| (o.0 - t).abs() < 1e-9).unwrap();
        let (o1, o2) = (at(0.2), at(0.9));
        let a = (o2.2 - o1.2) / (o2.0 - o1.0);
        println!(
            "slide ({stepping:?}): a = {a:.6} m/s^2, exact {a_exact:.6} (err {:.2e}), travelled {:.3} m",
            (a / a_exact - 1.0).abs(),
            o2.1
        );
        assert!((a / a_exact - 1.0).abs() < 5e-3);
    }
}

/// A sphere resting on a flat triangulated bed over a node shared by six triangles, over
/// a shared edge, and inside a face feels one bed contact, not one per triangle. Norm:
/// after 0.5 s the overlap equals `m g / K_N` within 0.1 % in each position, and the
/// contact history holds exactly one bed entry.
#[test]
fn shared_edges_and_nodes_count_once() {
    let plane = InclinedPlane::new(0.0, 1.0, 20);
    let dry = UniformFlow::dry();
    let m = RHO * 4.0 / 3.0 * PI * R.powi(3);
    let delta = m * G / K_N;
    // A node (0.0, 0.0) shared by six triangles, a point on a square edge, a face point.
    for (x, y) in [(0.0, 0.0), (0.03, 0.0), (0.03, 0.01)] {
        let mut params = DemParams::new(Stiffness::Constant { k_n: K_N }, 0.5);
        params.mu_bed = MU;
        params.ct_ratio = 1.0;
        let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(1, 16));
        let mut dem: Dem<'_, f64, 16> = buf.dem(params).unwrap();
        dem.insert(&plane, still_sphere([x, y, R - 0.5 * delta], R, RHO))
            .unwrap();
        let mut t = 0.0;
        for _ in 0..50 {
            dem.advance(&plane, &dry, t, 0.01).unwrap();
            t += 0.01;
        }
        let ovl = R - dem.position(0).unwrap()[2];
        let beds = dem
            .contacts(0)
            .unwrap()
            .iter()
            .filter(|c| c.partner().0 == 1)
            .count();
        println!(
            "over ({x}, {y}): overlap / (m g / K_N) = {:.6}, bed contacts {beds}",
            ovl / delta
        );
        assert_eq!(beds, 1);
        assert!((ovl / delta - 1.0).abs() < 1e-3);
    }
}
