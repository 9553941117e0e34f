//! Stability at the extremes. Kind of evidence: **behaviour** at the edges of the
//! admissible inputs. One test per row of the table in `docs/stability.md`; every test
//! asserts finite values, non-negative depths, conserved volume (closed domains: the change of
//! Σ M_L H over the initial volume; open ones: the ledger balance) and a stated physical
//! outcome. Measured values are printed and collected in `docs/stability.md`.

// Node arrays of the mesh and the fluid are indexed by the same node number.
#![allow(clippy::needless_range_loop)]
// `!(x >= 0.0)` is the NaN-safe guard: true for NaN, `x < 0.0` is not.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use debrisflow_kernel::coupling::{CouplingMode, MeshTerrain};
use debrisflow_kernel::dem::{DemLayout, DemParams, DragLaw, NewParticle, Stiffness};
use debrisflow_kernel::fluid::{
    BoundaryKind, Fluid, FluidParams, FluidScheme, Forcing, Hydrograph, Ledger, MomentumForm,
};
use debrisflow_kernel::mesh::Mesh;
use debrisflow_kernel::rheology::Rheology;
use debrisflow_kernel::sim::Coupled;
use debrisflow_kernel::{Error, Real};
use debrisflow_suite::dem_scenes::{hash01, still_sphere, DemBuffers, FlatPlane, UniformFlow};
use debrisflow_suite::grid::{rect, Diagonal, Grid};
use debrisflow_suite::run::with_fluid;
use std::f64::consts::PI;

const G: f64 = 9.81;

/// The low-order numerics of the rows measured before the flux-corrected scheme existed:
/// four stages, Cr 0.5, e = 0.8.
fn low_order<R: Real>() -> FluidParams<R> {
    FluidParams {
        scheme: FluidScheme::LowOrder,
        stages: 4,
        courant: R::from_f64(0.5),
        lumping: R::from_f64(0.8),
        ..FluidParams::default()
    }
}

/// The flux-corrected setting measured cheapest at equal error on the dam break
/// (docs/performance.md): three stages, Cr 1.0, e = 0.4.
fn fct_three_stages<R: Real>() -> FluidParams<R> {
    FluidParams {
        scheme: FluidScheme::Fct,
        stages: 3,
        courant: R::from_f64(1.0),
        lumping: R::from_f64(0.4),
        ..FluidParams::default()
    }
}

/// Checks of every step: finite state, H ≥ 0.
fn check<R: Real>(fl: &Fluid<'_, R>, what: &str) {
    fl.check_state()
        .unwrap_or_else(|e| panic!("{what}: state check failed: {e}"));
    for (i, &h) in fl.depth().iter().enumerate() {
        assert!(
            h.is_finite() && h >= R::ZERO,
            "{what}: H[{i}] = {}",
            h.to_f64()
        );
    }
    for (&a, &b) in fl.qx().iter().zip(fl.qy()) {
        assert!(
            a.is_finite() && b.is_finite(),
            "{what}: non-finite discharge"
        );
    }
}

/// Energy per density Σ M_L (½ H |u|² + ½ g (η² − z_b²)), m⁵/s², in f64.
fn energy<R: Real>(fl: &Fluid<'_, R>) -> f64 {
    let m = fl.mesh();
    let (ml, zb, h) = (m.lumped_area(), m.zb(), fl.depth());
    let mut e = 0.0;
    for i in 0..h.len() {
        let (u, v) = fl.velocity(i);
        let (hh, z) = (h[i].to_f64(), zb[i].to_f64());
        let (u, v) = (u.to_f64(), v.to_f64());
        e += ml[i].to_f64() * (0.5 * hh * (u * u + v * v) + 0.5 * G * ((z + hh).powi(2) - z * z));
    }
    e
}

/// Steps to `t_end` with constant forcing, checking the state after every step; returns
/// (steps, max speed seen).
fn drive<R: Real>(fl: &mut Fluid<'_, R>, t_end: f64, what: &str) -> (usize, f64) {
    let f = Forcing::<R>::default();
    let (mut t, mut n, mut umax) = (0.0f64, 0usize, 0.0f64);
    let tol = (64.0 * R::EPSILON.to_f64()).max(1e-12) * t_end.max(1.0);
    while t < t_end - tol {
        let l = fl
            .advance(R::from_f64(t), R::from_f64(t_end), &f)
            .unwrap_or_else(|e| panic!("{what}: step {n}: {e}"));
        t += l.dt_s;
        n += 1;
        umax = umax.max(l.max_speed_ms);
        check(fl, what);
    }
    (n, umax)
}

/// Largest nodal speed over nodes deeper than `h`, m/s.
fn speed_above<R: Real>(fl: &Fluid<'_, R>, h: f64) -> f64 {
    (0..fl.depth().len())
        .filter(|&i| fl.depth()[i].to_f64() > h)
        .map(|i| {
            let (u, v) = fl.velocity(i);
            u.to_f64().hypot(v.to_f64())
        })
        .fold(0.0, f64::max)
}

/// Like [`drive`] from `t0` s, also tracking the largest speed over nodes deeper than `h`.
fn drive_wet<R: Real>(
    fl: &mut Fluid<'_, R>,
    t0: f64,
    t_end: f64,
    h: f64,
    what: &str,
) -> (usize, f64, f64) {
    let f = Forcing::<R>::default();
    let (mut t, mut n, mut umax, mut uwet) = (t0, 0usize, 0.0f64, 0.0f64);
    while t < t_end - 1e-9 {
        let l = fl
            .advance(R::from_f64(t), R::from_f64(t_end), &f)
            .unwrap_or_else(|e| panic!("{what}: step {n}: {e}"));
        t += l.dt_s;
        n += 1;
        umax = umax.max(l.max_speed_ms);
        uwet = uwet.max(speed_above(fl, h));
        check(fl, what);
    }
    (n, umax, uwet)
}

fn centroid_x<R: Real>(fl: &Fluid<'_, R>) -> f64 {
    let m = fl.mesh();
    let (ml, x, h) = (m.lumped_area(), m.x(), fl.depth());
    let (mut a, mut b) = (0.0, 0.0);
    for i in 0..h.len() {
        a += ml[i].to_f64() * h[i].to_f64() * x[i].to_f64();
        b += ml[i].to_f64() * h[i].to_f64();
    }
    a / b
}

// ------------------------------------------------------------------ thin films

/// A film of `film` m on the upper half of a dry 10 % slope (2 m × 0.2 m, walls), run 5 s.
/// Returns (relative volume change, max speed, centroid shift downhill m, steps).
fn thin_film<R: Real>(film: f64, h_min: f64) -> (f64, f64, f64, usize) {
    thin_film_with::<R>(film, h_min, MomentumForm::Conservative, low_order())
}

/// [`thin_film`] with the momentum form `momentum` and the numerics of `base`.
fn thin_film_with<R: Real>(
    film: f64,
    h_min: f64,
    momentum: MomentumForm,
    base: FluidParams<R>,
) -> (f64, f64, f64, usize) {
    let g = rect([0.0, 2.0, 0.0, 0.2], 40, 4, Diagonal::Alternating, [0; 4]);
    let zb: Vec<f64> = (0..g.nodes()).map(|i| 0.1 * (2.0 - g.x[i])).collect();
    let p = FluidParams::<R> {
        h_min: R::from_f64(h_min),
        rheology: Some(Rheology::manning(R::from_f64(1000.0), R::from_f64(0.03))),
        dt_max: R::from_f64(0.05),
        momentum,
        ..base
    };
    with_fluid(&g, &zb, p, |fl| {
        let (h, _, _) = fl.state_mut();
        for i in 0..h.len() {
            h[i] = R::from_f64(if g.x[i] <= 1.0 { film } else { 0.0 });
        }
        let v0 = fl.volume();
        let c0 = centroid_x(fl);
        let (n, umax) = drive(fl, 5.0, "thin film");
        ((fl.volume() - v0) / v0, umax, centroid_x(fl) - c0, n)
    })
}

/// Row "thin films 1e-6 m and 1e-9 m over a dry sloping bed, f64 and f32". Each film is
/// run with the default h_min = 1e-3 m (the film is far below it) and with h_min = film/10.
/// Criteria: finite, H ≥ 0 every step; volume change ≤ 1e-12 (f64) / 1e-6 (f32)
/// relative; the film never moves uphill (centroid shift ≥ −1e-9 m) and no speed exceeds
/// the free-fall bound √(2 g Δz) = 1.98 m/s over the 0.2 m drop. Low-order numerics
/// (four stages, Cr 0.5, e = 0.8); the flux-corrected setting is
/// [`thin_films_on_dry_slope_fct`].
#[test]
fn thin_films_on_dry_slope() {
    let vmax = (2.0 * G * 0.2f64).sqrt();
    for film in [1e-6, 1e-9] {
        for h_min in [1e-3, film / 10.0] {
            let r64 = thin_film::<f64>(film, h_min);
            let r32 = thin_film::<f32>(film, h_min);
            for (name, (dv, umax, dx, n), tol) in [("f64", r64, 1e-12), ("f32", r32, 1e-6)] {
                println!(
                    "film {film:e} m, h_min {h_min:e}, {name}: {n} steps, dV/V {dv:+.2e}, max|u| {umax:.3e} m/s, centroid {dx:+.3e} m"
                );
                assert!(dv.abs() <= tol, "volume {dv:e}");
                assert!(umax <= vmax, "speed {umax}");
                assert!(dx >= -1e-9, "moved uphill {dx}");
            }
        }
    }
}

/// The thin-film row with `MomentumForm::ConservativeDonor`, whose lumping transfer is
/// limited to what a wave of the element's speed sweeps out of the donor in Δt: the
/// same criteria, and the film's centroid travels no farther than the characteristic
/// speed allows, (max |u| + √(g film)) × 5 s.
#[test]
fn thin_films_on_dry_slope_donor() {
    let vmax = (2.0 * G * 0.2f64).sqrt();
    for film in [1e-6, 1e-9] {
        let h_min = film / 10.0;
        let r64 = thin_film_with::<f64>(film, h_min, MomentumForm::ConservativeDonor, low_order());
        let r32 = thin_film_with::<f32>(film, h_min, MomentumForm::ConservativeDonor, low_order());
        for (name, (dv, umax, dx, n), tol) in [("f64", r64, 1e-12), ("f32", r32, 1e-6)] {
            let travel = (umax + (G * film).sqrt()) * 5.0;
            println!(
                "donor: film {film:e} m, h_min {h_min:e}, {name}: {n} steps, dV/V {dv:+.2e}, max|u| {umax:.3e} m/s, centroid {dx:+.3e} m (allowed {travel:.3e})"
            );
            assert!(dv.abs() <= tol, "volume {dv:e}");
            assert!(umax <= vmax, "speed {umax}");
            assert!(dx >= -1e-9, "moved uphill {dx}");
            assert!(dx <= travel, "film travelled {dx} m > {travel} m");
        }
    }
}

/// The thin-film rows with the flux-corrected scheme at three stages, Cr 1.0, e = 0.4,
/// both q forms, films of 1e-6 m and 1e-9 m with h_min = film / 10: the same criteria
/// and thresholds (volume ≤ 1e-12 relative in f64, 1e-6 in f32; no uphill motion;
/// speed ≤ 1.98 m/s). Seen failing (f64 volume +2.6e-12 central, +2.1e-12 donor; +1.7e-9
/// and +3.5e-9 on the 1e-9 m film) while the limiter's lower bound z_b was taken as a
/// difference of η, z_b − (z_b + H^L), instead of the low-order volume M_L H^L itself.
#[test]
fn thin_films_on_dry_slope_fct() {
    let vmax = (2.0 * G * 0.2f64).sqrt();
    for momentum in [MomentumForm::Conservative, MomentumForm::ConservativeDonor] {
        for film in [1e-6, 1e-9] {
            let h_min = film / 10.0;
            let r64 = thin_film_with::<f64>(film, h_min, momentum, fct_three_stages());
            let r32 = thin_film_with::<f32>(film, h_min, momentum, fct_three_stages());
            for (name, (dv, umax, dx, n), tol) in [("f64", r64, 1e-12), ("f32", r32, 1e-6)] {
                println!(
                    "fct three stages, {momentum:?}: film {film:e} m, h_min {h_min:e}, {name}: {n} steps, dV/V {dv:+.2e}, max|u| {umax:.3e} m/s, centroid {dx:+.3e} m"
                );
                assert!(dv.abs() <= tol, "volume {dv:e}");
                assert!(umax <= vmax, "speed {umax}");
                assert!(dx >= -1e-9, "moved uphill {dx}");
            }
        }
    }
}

// ------------------------------------------------------------------ yield stress

/// Row "yield stress from 0 to 1e5 Pa: a layer below its critical thickness never
/// moves". A uniform layer at 0.9 × the yield depth τy/(ρ g S) on a 5 % slope in a
/// closed 2 m × 1 m box (ρ = 1410, μ = 0.0362 Pa s), 300 steps: max |u| = 0 and H
/// unchanged, exactly, for τy = 1 … 1e5 Pa (yield depths 1.4 mm … 145 m). τy = 0 has no
/// critical thickness: a 1 cm layer of the same fluid moves (max |u| > 1e-3 m/s).
#[test]
fn yield_stress_range() {
    let s = 0.05;
    let run = |tau: f64, h_layer: f64, steps: usize| {
        let g = rect([0.0, 2.0, 0.0, 1.0], 20, 10, Diagonal::Alternating, [0; 4]);
        let zb: Vec<f64> = (0..g.nodes()).map(|i| s * (2.0 - g.x[i])).collect();
        let p = FluidParams::<f64> {
            h_min: 1e-4 * h_layer,
            rheology: Some(Rheology::bingham(1410.0, 0.0362, tau, 0.0)),
            ..FluidParams::default()
        };
        with_fluid(&g, &zb, p, |fl| {
            fl.state_mut().0.fill(h_layer);
            let v0 = fl.volume();
            let f = Forcing::default();
            let (mut t, mut umax) = (0.0, 0.0f64);
            for _ in 0..steps {
                let dt = fl.stable_dt();
                let l = fl.step(t, dt, &f).unwrap();
                t += l.dt_s;
                umax = umax.max(l.max_speed_ms);
                check(fl, "yield");
            }
            let dh = fl
                .depth()
                .iter()
                .map(|&v| (v - h_layer).abs())
                .fold(0.0, f64::max);
            (umax, dh, (fl.volume() - v0) / v0)
        })
    };
    let (umax, _, dv) = run(0.0, 0.01, 300);
    println!("tau 0: 1 cm layer max|u| {umax:.3e} m/s, dV/V {dv:+.1e}");
    assert!(umax > 1e-3);
    assert!(dv.abs() <= 1e-12);
    for tau in [1.0, 10.0, 100.0, 1e3, 1e4, 1e5] {
        let hy = Rheology::bingham(1410.0, 0.0362, tau, 0.0).yield_depth(s);
        let (umax, dh, dv) = run(tau, 0.9 * hy, 300);
        println!("tau {tau:e} Pa: yield depth {hy:.4e} m, layer 0.9 h_y: max|u| {umax:e}, max|dH| {dh:e}, dV/V {dv:+.1e}");
        assert_eq!(umax, 0.0, "tau {tau}");
        assert_eq!(dh, 0.0, "tau {tau}");
        assert!(dv.abs() <= 1e-12);
    }
}

// ------------------------------------------------------------------ steep beds

/// Row "bed slopes up to 45°, and a vertical step in the bed": see [`slopes`].
#[test]
fn steep_slopes_and_bed_step() {
    slopes(false, MomentumForm::Conservative);
}

/// The speed criterion of the steep-slope row, which the kernel fails (measured, over
/// nodes with H > 1 cm: 9.3 / 18 / 27 m/s at 10° / 30° / 45° against the bounds
/// 5.3 / 9.9 / 12.8 m/s), see `docs/stability.md`.
#[test]
#[ignore = "known failure of the default (central) momentum advection: speeds above the characteristic bound on steep frictionless slopes; the donor-cell form passes (steep_slopes_speed_bound_donor), docs/stability.md finding 1"]
fn steep_slopes_speed_bound() {
    slopes(true, MomentumForm::Conservative);
}

/// The steep-slope row with `MomentumForm::ConservativeDonor`, all criteria including
/// the speed bound over nodes with H > 1 cm.
#[test]
fn steep_slopes_speed_bound_donor() {
    slopes(true, MomentumForm::ConservativeDonor);
}

/// A 0.2 m × 0.5 m block of
/// water (frictionless, walls all round) released at the top of a 4 m × 0.2 m incline of
/// 10°, 30° and 45°, 1.5 s; and a 0.2 m pool upstream of a 0.5 m bed step that drops
/// over one cell (Δz/Δx = 20, 87°), 2 s. Criteria: finite, H ≥ 0 each step, volume
/// change ≤ 1e-12; the water's centroid moves downhill (≥ 0.5 m on the inclines, past
/// the step for the step); energy at the end ≤ energy at the start. `strict`: the
/// speed over nodes with H > 1 cm stays below the frictionless characteristic bound
/// 2√(g h0 cos θ) + g sin θ t (Riemann invariant u + 2c gains g sin θ per second).
fn slopes(strict: bool, momentum: MomentumForm) {
    for deg in [10.0f64, 30.0, 45.0] {
        let tan = deg.to_radians().tan();
        let g = rect([0.0, 4.0, 0.0, 0.2], 80, 4, Diagonal::Alternating, [0; 4]);
        let zb: Vec<f64> = (0..g.nodes()).map(|i| tan * (4.0 - g.x[i])).collect();
        let p = FluidParams::<f64> {
            h_min: 1e-4,
            momentum,
            ..FluidParams::default()
        };
        with_fluid(&g, &zb, p, |fl| {
            let (h, _, _) = fl.state_mut();
            for i in 0..h.len() {
                h[i] = if g.x[i] <= 0.5 { 0.2 } else { 0.0 };
            }
            let (v0, c0, e0) = (fl.volume(), centroid_x(fl), energy(fl));
            let (n, umax, uwet) = drive_wet(fl, 0.0, 1.5, 1e-2, "slope");
            let (dv, dx, e1) = ((fl.volume() - v0) / v0, centroid_x(fl) - c0, energy(fl));
            println!("slope {deg} deg: {n} steps, max|u| {umax:.2} m/s, over H > 1 cm {uwet:.2} m/s (free fall {:.2}), dV/V {dv:+.1e}, centroid +{dx:.3} m, E1/E0 {:.4}", (2.0 * G * 4.0 * tan).sqrt(), e1 / e0);
            assert!(dv.abs() <= 1e-12);
            assert!(dx >= 0.5);
            assert!(e1 <= e0);
            let c = deg.to_radians();
            let bound = 2.0 * (G * 0.2 * c.cos()).sqrt() + G * c.sin() * 1.5;
            println!("  speed over H > 1 cm {uwet:.2} m/s, characteristic bound {bound:.2} m/s");
            if strict {
                assert!(uwet <= bound, "{deg} deg: {uwet} > {bound}");
            }
        });
    }
    let g = rect([0.0, 2.0, 0.0, 0.2], 40, 4, Diagonal::Alternating, [0; 4]);
    // Nodes at x ≤ 1.0 are 0.5 m high, from the next column on 0: a cliff one cell wide.
    let zb: Vec<f64> = (0..g.nodes())
        .map(|i| if g.x[i] <= 1.0 + 1e-12 { 0.5 } else { 0.0 })
        .collect();
    let p = FluidParams::<f64> {
        h_min: 1e-4,
        momentum,
        ..FluidParams::default()
    };
    with_fluid(&g, &zb, p, |fl| {
        let (h, _, _) = fl.state_mut();
        for i in 0..h.len() {
            h[i] = if g.x[i] <= 0.8 { 0.2 } else { 0.0 };
        }
        let (v0, e0) = (fl.volume(), energy(fl));
        let (n, umax) = drive(fl, 2.0, "step");
        let m = fl.mesh();
        let below: f64 = (0..g.nodes())
            .filter(|&i| g.x[i] > 1.05)
            .map(|i| m.lumped_area()[i] * fl.depth()[i])
            .sum();
        let dv = (fl.volume() - v0) / v0;
        println!("bed step 0.5 m over one cell: {n} steps, max|u| {umax:.2} m/s, dV/V {dv:+.1e}, volume below the step {:.1} %, E1/E0 {:.4}", 100.0 * below / v0, energy(fl) / e0);
        assert!(dv.abs() <= 1e-12);
        assert!(below > 0.3 * v0, "only {below} m3 went over the step");
        assert!(energy(fl) <= e0);
    });
}

// ------------------------------------------------------------------ Manning, speed

/// Row "Manning n up to 0.3". A 0.1 m × 1 m block released on a 10 % slope (6 m ×
/// 0.2 m, walls), n = 0.01, 0.05, 0.1, 0.3, 3 s. Criteria: finite, H ≥ 0, volume ≤ 1e-12;
/// the largest speed stays below the frictionless characteristic bound
/// 2√(g h0) + g sin θ t = 4.9 m/s and falls strictly as n grows. The front of the body
/// (largest x with H > 5 mm, 5 % of the block's depth) at 1 s, before any n has reached
/// the end of the slope, lies behind the frictionless dry-bed front
/// x0 + 2√(g h0 cos θ) t + ½ g sin θ t² = 3.46 m and strictly behind that of the smaller
/// n. (The 1 mm film is no front here: in the default form it runs ahead by lumping, one
/// cell per step, and is at the end of the slope after 1 s at n = 0.01 — finding 3 of
/// `docs/stability.md`. The uniform speed h^{2/3} S^{1/2}/n at h = 0.1 m is printed: it
/// is not a bound, the release adds the surface slope of the collapsing block.)
#[test]
fn manning_up_to_0_3() {
    manning_slopes(low_order());
}

/// The Manning row with the flux-corrected scheme at three stages, Cr 1.0, e = 0.4 and
/// the central momentum form: the same criteria and thresholds. Fails the
/// characteristic bound (n 0.01: max |u| 5.06 m/s against 4.91 m/s): the corrected
/// volumes carry the central stage velocity, which bounds no velocity
/// (docs/numerics.md §1.11); [`manning_up_to_0_3_fct_donor`] passes. A Zalesak bound of
/// the corrected velocities by the neighbours' low-order stage velocities passes it
/// (4.54 m/s) but raises the dam-break L1 by 68 % (docs/numerics.md §1.11), so it is not built in.
#[test]
#[ignore = "known failure of the flux-corrected scheme with the central momentum form: 5.06 m/s above the characteristic bound 4.91 m/s at n 0.01; the donor form passes (manning_up_to_0_3_fct_donor), docs/numerics.md §1.11"]
fn manning_up_to_0_3_fct() {
    manning_slopes(fct_three_stages());
}

/// The Manning row with the flux-corrected scheme at three stages, Cr 1.0, e = 0.4 and
/// the donor momentum form, whose corrected volumes carry the donor's low-order stage
/// velocity: the same criteria and thresholds.
#[test]
fn manning_up_to_0_3_fct_donor() {
    manning_slopes(FluidParams {
        momentum: MomentumForm::ConservativeDonor,
        ..fct_three_stages()
    });
}

/// The Manning row of [`manning_up_to_0_3`] with the numerics of `base`.
fn manning_slopes(base: FluidParams<f64>) {
    let s = 0.1;
    let (sin, cos) = (s / (1.0 + s * s).sqrt(), 1.0 / (1.0 + s * s).sqrt());
    let front_bound = 1.0 + 2.0 * (G * 0.1 * cos).sqrt() + 0.5 * G * sin;
    let (mut prev, mut prev_u) = (f64::INFINITY, f64::INFINITY);
    for n_man in [0.01, 0.05, 0.1, 0.3] {
        let g = rect([0.0, 6.0, 0.0, 0.2], 120, 4, Diagonal::Alternating, [0; 4]);
        let zb: Vec<f64> = (0..g.nodes()).map(|i| s * (6.0 - g.x[i])).collect();
        let rh = Rheology::manning(1000.0, n_man);
        let vt = rh.uniform_speed(0.1, s);
        let p = FluidParams::<f64> {
            h_min: 1e-4,
            rheology: Some(rh),
            ..base
        };
        with_fluid(&g, &zb, p, |fl| {
            let (h, _, _) = fl.state_mut();
            for i in 0..h.len() {
                h[i] = if g.x[i] <= 1.0 { 0.1 } else { 0.0 };
            }
            let v0 = fl.volume();
            let (n1, umax1, uwet1) = drive_wet(fl, 0.0, 1.0, 1e-2, "manning");
            let front = (0..g.nodes())
                .filter(|&i| fl.depth()[i] > 5e-3)
                .map(|i| g.x[i])
                .fold(0.0, f64::max);
            let (n2, umax2, uwet2) = drive_wet(fl, 1.0, 3.0, 1e-2, "manning");
            let (n, umax, uwet) = (n1 + n2, umax1.max(umax2), uwet1.max(uwet2));
            let dv = (fl.volume() - v0) / v0;
            println!("manning n {n_man}: {n} steps, max|u| {umax:.3} m/s, over H > 1 cm {uwet:.3} (uniform speed at 0.1 m {vt:.3}), front at 1 s {front:.2} m (frictionless bound {front_bound:.2} m), dV/V {dv:+.1e}");
            assert!(dv.abs() <= 1e-12);
            assert!(front <= front_bound, "n {n_man}: front {front} m");
            assert!(
                front < prev,
                "n {n_man}: front {front} m not behind {prev} m"
            );
            prev = front;
            // Characteristic bound of the frictionless incline: u ≤ 2 c0 + g sin θ t.
            let sw = 2.0 * (G * 0.1f64).sqrt() + G * sin * 3.0;
            assert!(umax <= sw, "n {n_man}: {umax} > {sw}");
            assert!(umax < prev_u, "n {n_man}: not slower than the smaller n");
            prev_u = umax;
        });
    }
}

/// A 1 m deep layer moving at 30 m/s (Froude 9.6) in a closed frictionless 20 m × 1 m
/// box slams into the end wall, 1 s. Criteria: finite, H ≥ 0, volume ≤ 1e-12; energy
/// has dropped at the end (the bore dissipates); `strict`: energy never grows by more
/// than 1e-9 E0 from one step to the next and no speed exceeds 30 m/s × 1.05.
fn fast_layer(strict: bool, momentum: MomentumForm) {
    fast_layer_with(strict, momentum, low_order());
}

/// [`fast_layer`] with the numerics of `base`.
fn fast_layer_with(strict: bool, momentum: MomentumForm, base: FluidParams<f64>) {
    let g = rect([0.0, 20.0, 0.0, 1.0], 80, 4, Diagonal::Alternating, [0; 4]);
    let zb = vec![0.0; g.nodes()];
    let p = FluidParams::<f64> { momentum, ..base };
    with_fluid(&g, &zb, p, |fl| {
        let (h, qx, _) = fl.state_mut();
        for i in 0..h.len() {
            h[i] = 1.0;
            // Wall nodes at x = 20 and x = 0 hold no normal velocity.
            qx[i] = if g.x[i] > 0.0 && g.x[i] < 20.0 {
                30.0
            } else {
                0.0
            };
        }
        let (v0, e0) = (fl.volume(), energy(fl));
        let f = Forcing::default();
        let (mut t, mut n, mut umax, mut e_prev, mut worst) = (0.0, 0, 0.0f64, e0, 0.0f64);
        let mut uwet = 0.0f64;
        while t < 1.0 - 1e-12 {
            let l = fl.advance(t, 1.0, &f).unwrap();
            t += l.dt_s;
            n += 1;
            check(fl, "30 m/s");
            umax = umax.max(l.max_speed_ms);
            uwet = uwet.max(speed_above(fl, 0.1));
            let e = energy(fl);
            worst = worst.max((e - e_prev) / e0);
            e_prev = e;
        }
        let dv = (fl.volume() - v0) / v0;
        println!("30 m/s, {:?} {} stages: {n} steps, max|u| {umax:.2} m/s, over H > 0.1 m {uwet:.2} m/s, dV/V {dv:+.1e}, E1/E0 {:.4}, worst step energy growth {worst:+.2e}", p.scheme, p.stages, e_prev / e0);
        assert!(dv.abs() <= 1e-12);
        assert!(e_prev < e0);
        if strict {
            assert!(umax <= 31.5, "max speed {umax} m/s");
            assert!(worst <= 1e-9, "energy grew by {worst:e} E0 in one step");
        }
    });
}

/// Row "speeds up to 30 m/s" (see [`speeds_up_to_30_m_s`]): finite, H ≥ 0, volume, and
/// the energy has dropped at the end.
#[test]
fn speeds_up_to_30_m_s() {
    fast_layer(false, MomentumForm::Conservative);
}

/// The speed and per-step energy criteria of the 30 m/s row, which the kernel fails
/// (measured: 487 m/s at a thin node, 150 m/s where H > 0.1 m, one step with energy
/// growth 3.7e-6 E0), see `docs/stability.md`.
#[test]
#[ignore = "known failure of the default (central) momentum advection: spurious speeds behind a receding 30 m/s flow; the donor-cell form passes (speeds_up_to_30_m_s_speed_bound_donor), docs/stability.md finding 1"]
fn speeds_up_to_30_m_s_speed_bound() {
    fast_layer(true, MomentumForm::Conservative);
}

/// The 30 m/s row with `MomentumForm::ConservativeDonor`: max |u| ≤ 31.5 m/s and no step
/// grows the energy by more than 1e-9 E0. Low-order numerics (four stages, Cr 0.5,
/// e = 0.8).
#[test]
fn speeds_up_to_30_m_s_speed_bound_donor() {
    fast_layer(true, MomentumForm::ConservativeDonor);
}

/// The donor 30 m/s row with the flux-corrected scheme at three stages, Cr 1.0, e = 0.4:
/// the same thresholds, max |u| ≤ 31.5 m/s and no step growing the energy by more than
/// 1e-9 E0. Seen failing before the corrected volumes of
/// the donor form carried the donor's low-order stage velocity (`fluid/fct.rs` (8)):
/// 160 m/s at a node of 4 cm depth in the receding tail, one step growing the energy by
/// 4.3e-3 E0.
#[test]
fn speeds_up_to_30_m_s_speed_bound_donor_fct() {
    fast_layer_with(true, MomentumForm::ConservativeDonor, fct_three_stages());
}

// ------------------------------------------------------------------ Courant

/// Row "Courant number at and past the limit: the solver reduces the step or stops with
/// a clear error, never NaN". A radial dam break (R0 = 0.3 m, 1 m over a dry bed, e = 0.8,
/// [−1, 1]², 50 × 50 cells, walls), to 0.3 s, at Cr = 1, 2, 2.5, 2.85 (the limit,
/// `COURANT_MAX`), 3, 5, 10, 50. Criteria: above the limit the parameters are refused,
/// `FluidParams::validate` and `Fluid::new` both return `BadParameter` naming `courant`
/// and the limit. At or below it, every step either returns a finite, non-negative
/// state, or the run stops with `Error::Unstable` and the state rolled back to the last
/// good one (finite, H ≥ 0, volume to 1e-12); and a run that goes on keeps max H < 1.5
/// (a 1 m column spreading radially never gets deeper) — no finite nonsense. The steps `advance` halved
/// (end-of-step Courant number above the limit) are counted and printed.
#[test]
fn courant_at_and_past_the_limit() {
    use debrisflow_kernel::fluid::COURANT_MAX;
    let g = rect([-1.0, 1.0, -1.0, 1.0], 50, 50, Diagonal::Slash, [0; 4]);
    let zb = vec![0.0; g.nodes()];
    for cr in [1.0, 2.0, 2.5, 2.85, 3.0, 5.0, 10.0, 50.0] {
        // Four stages, low order (three stages have their own limit, 1.73:
        // `three_stages_at_their_limit`).
        let p = FluidParams::<f64> {
            courant: cr,
            ..low_order()
        };
        if cr > COURANT_MAX {
            let e = p.validate().expect_err("past the limit");
            let msg = e.to_string();
            println!("Cr {cr}: refused: {msg}");
            assert!(
                matches!(
                    e,
                    Error::BadParameter {
                        what: "courant",
                        ..
                    }
                ),
                "Cr {cr}: {e}"
            );
            assert!(msg.contains("2.85"), "the message names the limit: {msg}");
            let (x, y) = g.coords::<f64>();
            let ml = Mesh::<f64>::storage_len(g.nodes(), g.elems());
            let mut mr = vec![0.0; ml.reals];
            let mut mu = vec![0u32; ml.indices];
            let mesh = Mesh::new_checked(&x, &y, &zb, &g.tri, &g.tags, &mut mr, &mut mu).unwrap();
            let fl = Fluid::<f64>::storage_len(g.nodes(), g.elems());
            let mut fr = vec![0.0; fl.reals];
            let mut fu = vec![0u32; fl.indices];
            assert_eq!(
                Fluid::new(&mesh, p, &mut fr, &mut fu).err(),
                Some(e),
                "Fluid::new must refuse Cr {cr}"
            );
            continue;
        }
        with_fluid(&g, &zb, p, |fl| {
            let (h, _, _) = fl.state_mut();
            for i in 0..h.len() {
                h[i] = if g.x[i].hypot(g.y[i]) <= 0.3 {
                    1.0
                } else {
                    0.0
                };
            }
            let v0 = fl.volume();
            let f = Forcing::default();
            let (mut t, mut n, mut halved) = (0.0, 0, 0);
            let mut outcome = String::from("completed");
            let mut hmax: f64 = 0.0;
            let mut stopped = false;
            while t < 0.3 - 1e-12 {
                match fl.advance(t, 0.3, &f) {
                    Ok(l) => {
                        t += l.dt_s;
                        n += 1;
                        halved += l.halvings;
                    }
                    Err(e) => {
                        assert!(
                            matches!(e, Error::Unstable { .. } | Error::NonFinite { .. }),
                            "Cr {cr}: unexpected error {e}"
                        );
                        outcome = format!("stopped at t = {t:.4} s: {e}");
                        check(fl, "rolled back");
                        stopped = true;
                        break;
                    }
                }
                check(fl, "courant");
                hmax = hmax.max(fl.depth().iter().copied().fold(0.0, f64::max));
            }
            let dv = (fl.volume() - v0) / v0;
            println!(
                "Cr {cr}: {n} steps ({halved} halved), max H {hmax:.3}, dV/V {dv:+.1e}: {outcome}"
            );
            assert!(dv.abs() <= 1e-12);
            assert!(stopped || hmax < 1.5, "Cr {cr}: max H {hmax}");
        });
    }
}

// ------------------------------------------------------------------ DEM

/// Row "contact stiffness up to 1e10 N/m with the DEM step chosen automatically". A
/// marble (R = 12.5 mm, 2500 kg/m³, e = 0.5) dropped from 5 cm onto a flat bed, host
/// step 1 ms, K_N = 1e6, 1e8, 1e10 N/m, 0.4 s; the kernel picks Δt = 0.05 t_c. Criteria:
/// finite; it never rises above its release height; it comes to rest on the bed with
/// the static overlap m g / K_N within 1 % (1e6) or within 1e-9 m (stiffer: round-off of
/// z); sub-steps per host step = ⌈1 ms / (0.05 t_c)⌉.
#[test]
fn contact_stiffness_up_to_1e10() {
    let (r, rho) = (0.0125, 2500.0);
    let m = rho * 4.0 / 3.0 * PI * r * r * r;
    for k in [1e6, 1e8, 1e10] {
        let mut p = DemParams::new(Stiffness::Constant { k_n: k }, 0.5);
        p.ct_ratio = 1.0;
        let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(1, 16));
        let mut dem = buf.dem(p).unwrap();
        let plane = FlatPlane::new(0.0, 1.0);
        let dry = UniformFlow::dry();
        let z0 = r + 0.05;
        dem.insert(&plane, still_sphere([0.0, 0.0, z0], r, rho))
            .unwrap();
        let (mut t, mut zmax_after, mut sub, mut bounced) = (0.0, 0.0f64, 0u64, false);
        for _ in 0..400 {
            let rep = dem.advance(&plane, &dry, t, 1e-3).unwrap();
            sub = sub.max(rep.substeps as u64);
            t += 1e-3;
            let z = dem.position(0).unwrap()[2];
            assert!(z.is_finite());
            if z < r {
                bounced = true;
            }
            if bounced {
                zmax_after = zmax_after.max(z);
            }
        }
        let z = dem.position(0).unwrap()[2];
        let v = dem.velocity(0).unwrap();
        let ovl = r - z;
        let stat = m * G / k;
        println!("K_N {k:e}: {sub} sub-steps per ms (t_c {:.2e} s), highest after first contact {:.4} m (release {z0:.4}), overlap/static {:.4}, |v| {:.1e}", PI / (2.0 * k / m).sqrt(), zmax_after, ovl / stat, v[2].abs());
        assert!(zmax_after <= z0);
        if k <= 1e6 {
            assert!((ovl / stat - 1.0).abs() < 0.01, "overlap {ovl}");
        } else {
            assert!((ovl - stat).abs() < 1e-9, "overlap {ovl} vs {stat}");
        }
    }
}

/// A closed sloping box with the kernel's mesh terrain and a fluid; particles inserted
/// by `insert`; returns what `f` computes after `steps` host steps.
#[allow(clippy::too_many_arguments)]
fn coupled_box<T>(
    g: &Grid,
    zb: &[f64],
    params: FluidParams<f64>,
    h0: impl Fn(usize) -> f64,
    capacity: usize,
    dem_params: DemParams<f64>,
    particles: &[NewParticle<f64>],
    t_end: f64,
    host_dt: Option<f64>,
    f: impl FnOnce(&Coupled<'_, f64, 32>, f64, f64, usize) -> T,
) -> T {
    let (x, y) = g.coords::<f64>();
    let ml = Mesh::<f64>::storage_len(g.nodes(), g.elems());
    let mut mr = vec![0.0; ml.reals];
    let mut mu = vec![0u32; ml.indices];
    let mesh = Mesh::new_checked(&x, &y, zb, &g.tri, &g.tags, &mut mr, &mut mu).unwrap();
    let fl = Fluid::<f64>::storage_len(g.nodes(), g.elems());
    let mut fr = vec![0.0; fl.reals];
    let mut fu = vec![0u32; fl.indices];
    let mut fluid = Fluid::new(&mesh, params, &mut fr, &mut fu).unwrap();
    for i in 0..g.nodes() {
        fluid.state_mut().0[i] = h0(i);
    }
    let mut buf = DemBuffers::<f64, 32>::new(DemLayout::new(capacity, 8 * capacity));
    let mut dem = buf.dem(dem_params).unwrap();
    {
        let terrain = MeshTerrain::new(&mesh, &params.boundary);
        for (k, p) in particles.iter().enumerate() {
            let mut p = *p;
            p.element_hint = match mesh.locate(p.position[0], p.position[1], 0) {
                debrisflow_kernel::mesh::Location::Inside { elem, .. } => elem as u32,
                _ => panic!("particle {k} outside"),
            };
            dem.insert(&terrain, p).unwrap();
        }
    }
    let mut sim: Coupled<'_, f64, 32> = Coupled {
        fluid,
        dem: Some(dem),
        mode: CouplingMode::TwoWay,
        structures: None,
    };
    let v0 = sim.fluid.volume();
    let fo = Forcing::default();
    let (mut t, mut n) = (0.0, 0);
    while t < t_end - 1e-12 {
        let target = host_dt.map(|d| (t + d).min(t_end)).unwrap_or(t_end);
        let rep = sim.advance(t, target, &fo).unwrap();
        t += rep.ledger.dt_s;
        n += 1;
        check(&sim.fluid, "coupled");
        let d = sim.dem.as_ref().unwrap();
        for i in 0..d.len() {
            assert!(d.position(i).unwrap().iter().all(|v| v.is_finite()));
            assert!(d.velocity(i).unwrap().iter().all(|v| v.is_finite()));
        }
    }
    let dv = (sim.fluid.volume() - v0) / v0.max(1e-300);
    f(&sim, dv, t, n)
}

fn marble(x: f64, y: f64, z: f64, r: f64) -> NewParticle<f64> {
    still_sphere([x, y, z], r, 2500.0)
}

fn mud_dem() -> DemParams<f64> {
    let mut p = DemParams::new(Stiffness::Constant { k_n: 1e6 }, 0.5);
    p.fluid_density = 1410.0;
    p.drag = DragLaw::Bingham {
        viscosity: 0.0362,
        yield_stress: 25.34,
    };
    p.mu_bed = 0.4;
    p.mu_wall = 0.4;
    p.mu_particle = 0.4;
    p.ct_ratio = 1.0;
    p
}

/// Row "particles larger than the flow depth". A 5 cm layer of the paper's mud released
/// on a 10 % slope (3 m × 0.5 m, walls) runs into three 0.2 m boulders (4× the depth)
/// resting on the bed, two-way coupling, 1.5 s. Criteria: finite fluid and particles,
/// H ≥ 0, volume ≤ 1e-12; the boulders stay on the bed (centre at most 2 % of R below
/// R above the bed and never more than R above it: no launch) and inside the box.
#[test]
fn particles_larger_than_the_flow_depth() {
    let s = 0.1;
    let g = rect([0.0, 3.0, 0.0, 0.5], 60, 10, Diagonal::Alternating, [0; 4]);
    let zb: Vec<f64> = (0..g.nodes()).map(|i| s * (3.0 - g.x[i])).collect();
    let p = FluidParams::<f64> {
        h_min: 1e-4,
        rheology: Some(Rheology::bingham(1410.0, 0.0362, 25.34, 0.0)),
        ..FluidParams::default()
    };
    let r = 0.1;
    let bed = |x: f64| s * (3.0 - x);
    let c = (1.0 + s * s).sqrt();
    let parts: Vec<_> = [0.1, 0.25, 0.4]
        .iter()
        .map(|&y| marble(1.5, y, bed(1.5) + r * c, r))
        .collect();
    let xs = g.x.clone();
    coupled_box(
        &g,
        &zb,
        p,
        |i| if xs[i] <= 1.0 { 0.05 } else { 0.0 },
        3,
        mud_dem(),
        &parts,
        1.5,
        None,
        |sim, dv, _, n| {
            let d = sim.dem.as_ref().unwrap();
            for i in 0..3 {
                let q = d.position(i).unwrap();
                let gap = (q[2] - bed(q[0])) / c - r;
                println!(
                    "boulder {i}: at x {:.3} m, gap to bed {gap:+.2e} m, {:?}",
                    q[0],
                    d.state(i).unwrap()
                );
                assert!(gap >= -0.02 * r && gap <= r, "gap {gap}");
                assert!(q[0] > 0.0 && q[0] < 3.0 && q[1] > 0.0 && q[1] < 0.5);
            }
            println!(
                "large boulders: {n} steps, dV/V {dv:+.1e}, max H {:.3}",
                sim.fluid.depth().iter().copied().fold(0.0, f64::max)
            );
            assert!(dv.abs() <= 1e-12);
        },
    );
}

/// Row "particles in mesh corners and on the shoreline". A still lake on a bed rising
/// 1:2 from the middle of a 1 m × 1 m box (shoreline at x = 0.7 m); one marble in the
/// wet corner (0, 0) touching both walls, one in the dry corner (1, 1),
/// one exactly on the shoreline, one half out of the water. 1 s, two-way. Criteria:
/// finite, H ≥ 0, volume ≤ 1e-12; every marble ends inside the box, in contact with the
/// walls at most 1 % of R deep, on or above the bed (1 % of R); the dry-corner marble
/// slides down into the lake (tan θ = 0.5 > μ = 0.4), and the lake's only motion is the
/// one it stirs (max |u| ≤ 0.5 m/s).
#[test]
fn particles_in_corners_and_on_the_shoreline() {
    let g = rect([0.0, 1.0, 0.0, 1.0], 20, 20, Diagonal::Alternating, [0; 4]);
    let bed = |x: f64| (0.5 * (x - 0.5)).max(0.0);
    let zb: Vec<f64> = (0..g.nodes()).map(|i| bed(g.x[i])).collect();
    let eta = 0.1;
    let p = FluidParams::<f64> {
        h_min: 1e-4,
        rheology: Some(Rheology::bingham(1410.0, 0.0362, 25.34, 0.0)),
        ..FluidParams::default()
    };
    let r = 0.0125;
    let c = (1.0f64 + 0.25).sqrt();
    let parts = [
        marble(r, r, r, r),
        marble(1.0 - r, 1.0 - r, bed(1.0 - r) + r * c, r),
        marble(0.7, 0.5, bed(0.7) + r * c, r),
        marble(0.68, 0.3, bed(0.68) + r * c, r),
    ];
    let zz = zb.clone();
    coupled_box(
        &g,
        &zb,
        p,
        |i| (eta - zz[i]).max(0.0),
        4,
        mud_dem(),
        &parts,
        1.0,
        Some(0.01),
        |sim, dv, _, n| {
            let d = sim.dem.as_ref().unwrap();
            for i in 0..4 {
                let q = d.position(i).unwrap();
                let wall = [q[0], q[1], 1.0 - q[0], 1.0 - q[1]]
                    .iter()
                    .fold(f64::INFINITY, |a, &b| a.min(b));
                let gap = (q[2] - bed(q[0])) - r;
                println!("marble {i}: ({:.4}, {:.4}, {:.4}), wall distance/R {:.3}, bed gap {gap:+.2e} m, {:?}", q[0], q[1], q[2], wall / r, d.state(i).unwrap());
                assert!(wall >= 0.99 * r, "marble {i} in a wall: {wall}");
                assert!(gap >= -0.01 * r);
            }
            let umax = (0..sim.fluid.depth().len())
                .map(|i| {
                    let (u, v) = sim.fluid.velocity(i);
                    u.hypot(v)
                })
                .fold(0.0, f64::max);
            println!("corners/shoreline: {n} steps, dV/V {dv:+.1e}, lake max|u| {umax:.2e} m/s");
            assert!(dv.abs() <= 1e-12);
            assert!(
                d.position(1).unwrap()[0] < 1.0 - 2.0 * r,
                "dry-corner marble did not slide"
            );
            assert!(umax <= 0.5);
        },
    );
}

/// Row "1,000 particles dropped into one element". 1,000 spheres of R = 4 mm in a
/// 10 × 10 × 10 lattice (spacing 2.2 R, lowest layer 1 mm above the bed, jittered by up
/// to ±0.05 R in x and y) above one 0.1 m cell of a dry 0.4 m × 0.4 m box (4 × 4 cells),
/// K_N = 1e4 N/m, e = 0.5, μ = 0.5, 0.6 s in 10 ms host steps. The contact model has no
/// rotation, so a sphere resting on another cannot slide off while the line of centres
/// is tilted by less than atan μ = 26.6°; the jitter tilts it by at most 4.1°: each
/// column of the lattice falls onto itself and stands. Criteria: finite; every particle
/// inside the box and none sunk into the bed by more than 20 % of R; no centre moves
/// more than 0.05 R sideways; every column's top centre lies within 0.005 R of the
/// height of its ten spheres stacked with their initial horizontal offsets d_k and the
/// static overlaps of the linear spring, r − 10 w + Σ_k √((2r − (10 − k) w)² − d_k²)
/// with w = m g/K_N (the k-th contact from the top carries k weights); and the pile comes
/// to rest: kinetic energy at the end < 1 % of the potential energy released.
#[test]
fn thousand_particles_into_one_element() {
    let g = rect([0.0, 0.4, 0.0, 0.4], 4, 4, Diagonal::Alternating, [0; 4]);
    let zb = vec![0.0; g.nodes()];
    let p = FluidParams::<f64>::default();
    let r = 0.004;
    let mut dp = DemParams::new(Stiffness::Constant { k_n: 1e4 }, 0.5);
    dp.ct_ratio = 1.0;
    let mut parts = Vec::new();
    for k in 0..1000usize {
        let (i, j, l) = (k % 10, (k / 10) % 10, k / 100);
        let jit = |s: u64| (hash01(k as u64 * 3 + s) - 0.5) * 0.1 * r;
        parts.push(marble(
            0.1 + 0.005 + r + 2.2 * r * i as f64 + jit(0),
            0.1 + 0.005 + r + 2.2 * r * j as f64 + jit(1),
            r + 0.001 + 2.2 * r * l as f64,
            r,
        ));
    }
    let m = 2500.0 * 4.0 / 3.0 * PI * r * r * r;
    let w = m * G / 1e4;
    let pe0: f64 = parts.iter().map(|q| m * G * (q.position[2] - r)).sum();
    // Height of the top centre of column c (particles c, c + 100, …, c + 900) stacked.
    let stacked = |c: usize| {
        let mut z = r - 10.0 * w;
        for l in 1..10 {
            let (a, b) = (
                parts[c + 100 * (l - 1)].position,
                parts[c + 100 * l].position,
            );
            let d = (a[0] - b[0]).hypot(a[1] - b[1]);
            z += ((2.0 * r - (10 - l) as f64 * w).powi(2) - d * d).sqrt();
        }
        z
    };
    let t0 = std::time::Instant::now();
    coupled_box(
        &g,
        &zb,
        p,
        |_| 0.0,
        1000,
        dp,
        &parts,
        0.6,
        Some(0.01),
        |sim, _, _, _| {
            let d = sim.dem.as_ref().unwrap();
            let (mut zmin, mut pe, mut side) = (f64::INFINITY, 0.0, 0.0f64);
            for i in 0..d.len() {
                let q = d.position(i).unwrap();
                assert!(
                    q[0] > 0.0 && q[0] < 0.4 && q[1] > 0.0 && q[1] < 0.4,
                    "particle {i} left"
                );
                zmin = zmin.min(q[2]);
                pe += m * G * (q[2] - r);
                let q0 = parts[i].position;
                side = side.max((q[0] - q0[0]).hypot(q[1] - q0[1]));
            }
            let top = (0..100)
                .map(|c| (d.position(c + 900).unwrap()[2] - stacked(c)).abs())
                .fold(0.0, f64::max);
            let ke = d.kinetic_energy();
            println!("1000 particles: {:.1} s wall, lowest centre {:.2} R, largest sideways move {:.4} R, column tops within {:.2e} R of the stacked height, PE released {:.3e} J, KE at end {ke:.2e} J ({:.2} %)", t0.elapsed().as_secs_f64(), zmin / r, side / r, top / r, pe0 - pe, 100.0 * ke / (pe0 - pe));
            assert!(zmin >= 0.8 * r);
            assert!(side <= 0.05 * r, "a sphere moved {side} m sideways");
            assert!(
                top <= 0.005 * r,
                "a column top is {top} m off its stacked height"
            );
            assert!(ke < 0.01 * (pe0 - pe));
        },
    );
}

// ------------------------------------------------------------------ long runs

/// Row "a 10⁶-step run of a closed basin: energy never grows, volume drift ≤ 1e-12
/// relative in f64". A 1 m × 1 m box of 3 × 3 cells (18 elements), water at rest at
/// 0.1 m with a 1 cm tilt of the surface (sloshing), Manning n = 0.02, 10⁶ steps.
/// Criteria: finite, H ≥ 0 every step; Σ M_L H within 1e-12 of the start; energy never
/// larger than at the previous step by more than 1e-14 of E0 (round-off), and
/// decreasing overall.
#[test]
fn million_steps_closed_basin() {
    closed_basin(low_order());
}

/// The closed-basin row with the flux-corrected scheme at three stages, Cr 1.0, e = 0.4:
/// fails the per-step energy criterion (measured: +2.05e-6 E0 at step 24 of the
/// sloshing, 33 steps above 1e-14 E0 in the first 2e5; the four-stage scheme at Cr 0.5,
/// e = 0.8 grows it by up to 2.5e-5 E0). The Zalesak limiter bounds η and u, not the
/// energy: the limited antidiffusion steepens η within its bounds, docs/numerics.md §1.11.
#[test]
#[ignore = "known failure of the flux-corrected scheme: the limited antidiffusion is not energy stable (a step grows the energy by up to 2.05e-6 E0 while the basin sloshes); the low-order scheme passes (million_steps_closed_basin), docs/numerics.md §1.11"]
fn million_steps_closed_basin_fct() {
    closed_basin(fct_three_stages());
}

/// The closed basin of [`million_steps_closed_basin`] with the numerics of `base`.
fn closed_basin(base: FluidParams<f64>) {
    let g = rect([0.0, 1.0, 0.0, 1.0], 3, 3, Diagonal::Alternating, [0; 4]);
    let zb = vec![0.0; g.nodes()];
    let p = FluidParams::<f64> {
        rheology: Some(Rheology::manning(1000.0, 0.02)),
        ..base
    };
    with_fluid(&g, &zb, p, |fl| {
        let (h, _, _) = fl.state_mut();
        for i in 0..h.len() {
            h[i] = 0.1 + 0.01 * (g.x[i] - 0.5);
        }
        let (v0, e0) = (fl.volume(), energy(fl));
        let f = Forcing::default();
        let (mut t, mut e_prev, mut worst, mut dvmax) = (0.0, e0, f64::NEG_INFINITY, 0.0f64);
        for n in 0..1_000_000 {
            let dt = fl.stable_dt();
            let l = fl.step(t, dt, &f).unwrap();
            t += l.dt_s;
            if !(l.min_depth_m >= 0.0) || !l.volume_m3.is_finite() {
                panic!("step {n}: bad state");
            }
            let e = energy(fl);
            assert!(e.is_finite());
            worst = worst.max((e - e_prev) / e0);
            e_prev = e;
            dvmax = dvmax.max(((l.volume_m3 - v0) / v0).abs());
        }
        check(fl, "basin");
        println!("closed basin: 10^6 steps to t = {t:.1} s, max |dV/V| {dvmax:.2e}, E_end/E0 - 1 {:+.3e}, worst step energy change {worst:+.2e} E0", e_prev / e0 - 1.0);
        assert!(dvmax <= 1e-12);
        assert!(worst <= 1e-14, "energy grew by {worst:e} E0 in one step");
        assert!(e_prev < e0);
    });
}

/// Row "dry start with a hydrograph that rises from zero". A dry 10 % slope (4 m ×
/// 0.4 m, inflow on the left edge, free outflow on the right, walls on the sides, mud of
/// τy = 5 Pa, μ = 0.0362 Pa s), Q(t) rising linearly from 0 at t = 0 to 2 L/s at 1 s, then
/// constant, 3 s, default `dt_max` (1e3 s). The hydrograph is handed to `Fluid::advance`
/// as a `ForcingSource`: the kernel limits the step by the inflow's characteristic speed
/// at the start and end of the step (a dry domain takes a CFL-sized first step, not
/// dt_max) and evaluates Q at the step's midpoint. Criteria: finite, H ≥ 0; the first
/// step is shorter than 0.1 s; the ledger balance V − V_in + V_out = 0 to 1e-12 of V_in;
/// V_in within 1 % of ∫Q dt = 5 L; the front (largest x with H > 1 mm) advances
/// monotonically, and at 3 s it lies where the kinematic wave of eq 5 puts it: a
/// front into a dry bed moves at the mean speed V_n of the uniform flow behind it, here
/// that of the inflow's discharge per width q = 5e-3 m²/s, q = (ρ g S H³ − τy H²)/(3μ)
/// (V_n = 0.57 m/s at H_n = 8.7 mm); started between t = 0 (full Q at once) and 1 s
/// (the end of the ramp), it is between 2 V_n and 3 V_n from the inlet at 3 s.
#[test]
fn dry_start_rising_hydrograph() {
    let g = rect(
        [0.0, 4.0, 0.0, 0.4],
        80,
        8,
        Diagonal::Alternating,
        [1, 2, 0, 0],
    );
    let zb: Vec<f64> = (0..g.nodes()).map(|i| 0.1 * (4.0 - g.x[i])).collect();
    let mut p = FluidParams::<f64> {
        h_min: 1e-5,
        rheology: Some(Rheology::bingham(1410.0, 0.0362, 5.0, 0.0)),
        ..FluidParams::default()
    };
    p.boundary[1] = BoundaryKind::Inflow {
        supercritical_depth_m: 0.0,
    };
    p.boundary[2] = BoundaryKind::Outflow;
    // Uniform flow of eq 5 carrying q = Q/W: H_n by bisection, V_n = q / H_n.
    let (rho, mu, tau, slope, q) = (1410.0, 0.0362, 5.0, 0.1, 0.002 / 0.4);
    let q_of = |h: f64| (rho * G * slope * h.powi(3) - tau * h * h) / (3.0 * mu);
    let (mut a, mut b) = (tau / (rho * G * slope), 1.0);
    for _ in 0..200 {
        let c = 0.5 * (a + b);
        if q_of(c) < q {
            a = c;
        } else {
            b = c;
        }
    }
    let hn = 0.5 * (a + b);
    let vn = q / hn;
    let pts = [[0.0, 0.0, 0.0], [1.0, 0.002, 0.0], [10.0, 0.002, 0.0]];
    let hg = Hydrograph::new(&pts).unwrap();
    with_fluid(&g, &zb, p, |fl| {
        let (mut t, mut vin, mut vout, mut front, mut n) = (0.0, 0.0, 0.0, 0.0f64, 0);
        let mut last = Ledger::default();
        let source = |tt: f64| -> debrisflow_kernel::Result<Forcing<f64>> {
            let mut fo = Forcing::default();
            fo.discharge_m3s[1] = hg.at(tt).0;
            Ok(fo)
        };
        let mut first_dt = f64::NAN;
        while t < 3.0 - 1e-12 {
            let l = fl.advance(t, 3.0, &source).unwrap();
            if n == 0 {
                first_dt = l.dt_s;
            }
            t += l.dt_s;
            n += 1;
            vin += l.volume_in_m3.iter().sum::<f64>();
            vout += l.volume_out_m3.iter().sum::<f64>();
            check(fl, "hydrograph");
            let fr = (0..g.nodes())
                .filter(|&i| fl.depth()[i] > 1e-3)
                .map(|i| g.x[i])
                .fold(0.0, f64::max);
            assert!(fr >= front, "front receded {front} -> {fr}");
            front = fr;
            last = l;
        }
        let bal = (fl.volume() - vin + vout) / vin;
        let exact = 0.5 * 0.002 + 2.0 * 0.002;
        println!("hydrograph: {n} steps, first dt {first_dt:.3e} s, V_in {vin:.5e} m3 (exact {exact:.5e}, rel {:+.1e}), V_out {vout:.3e}, balance {bal:+.1e}, front {front:.2} m, last dt {:.1e} s", vin / exact - 1.0, last.dt_s);
        assert!(first_dt < 0.1, "first step {first_dt} s");
        assert!(bal.abs() <= 1e-12);
        assert!((vin / exact - 1.0).abs() <= 0.01);
        let (lo, hi) = (2.0 * vn, 3.0 * vn);
        println!("front at 3 s {front:.2} m, kinematic estimate {lo:.2}-{hi:.2} m (V_n {vn:.3} m/s at H_n {hn:.4} m)");
        assert!(front >= lo && front <= hi, "front {front} m");
    });
}

// ------------------------------------------------------------------ three stages

/// Row "three stages per step at and past their limit". Parameters: `stages` 2 and 5
/// are refused (`BadParameter { what: "stages" }`); with three stages Cr 1.74 is refused
/// with a message naming 1.73 (`COURANT_MAX_THREE_STAGES`) and Cr 1.73 is admitted. At
/// the limit, the linear case: a 1 mm Gaussian hump on 1 m of still water, [0, 1]²,
/// 30 × 30 cells, 1000 steps at Cr 1.73, low-order e = 1 (no lumping dissipation: the
/// worst e) and flux-corrected e = 0.4; criteria: finite, volume to 1e-12, every depth
/// within 2e-3 m of rest.
#[test]
fn three_stages_at_their_limit() {
    use debrisflow_kernel::fluid::{FluidScheme, COURANT_MAX_THREE_STAGES};
    for s in [2usize, 5] {
        let p = FluidParams::<f64> {
            stages: s,
            ..FluidParams::default()
        };
        let e = p.validate().expect_err("stage count refused");
        assert!(
            matches!(e, Error::BadParameter { what: "stages", .. }),
            "{e}"
        );
    }
    let past = FluidParams::<f64> {
        stages: 3,
        courant: 1.74,
        ..FluidParams::default()
    };
    let e = past.validate().expect_err("past the three-stage limit");
    println!("three stages, Cr 1.74: refused: {e}");
    assert!(
        matches!(
            e,
            Error::BadParameter {
                what: "courant",
                ..
            }
        ),
        "{e}"
    );
    assert!(
        e.to_string().contains("1.73"),
        "the message names the limit: {e}"
    );
    let g = rect([0.0, 1.0, 0.0, 1.0], 30, 30, Diagonal::Slash, [0; 4]);
    let zb = vec![0.0; g.nodes()];
    for (scheme, lumping) in [(FluidScheme::LowOrder, 1.0), (FluidScheme::Fct, 0.4)] {
        let p = FluidParams::<f64> {
            stages: 3,
            courant: COURANT_MAX_THREE_STAGES,
            scheme,
            lumping,
            ..FluidParams::default()
        };
        p.validate().unwrap();
        with_fluid(&g, &zb, p, |fl| {
            let (h, _, _) = fl.state_mut();
            for i in 0..h.len() {
                let r2 = (g.x[i] - 0.5).powi(2) + (g.y[i] - 0.5).powi(2);
                h[i] = 1.0 + 1e-3 * (-r2 / 0.01).exp();
            }
            let v0 = fl.volume();
            let f = Forcing::default();
            let (mut t, mut dev) = (0.0, 0.0f64);
            for _ in 0..1000 {
                let dt = fl.stable_dt();
                let l = fl.step(t, dt, &f).unwrap();
                t += l.dt_s;
                check(fl, "three stages");
            }
            for &v in fl.depth() {
                dev = dev.max((v - 1.0).abs());
            }
            let dv = (fl.volume() - v0) / v0;
            println!("three stages, Cr 1.73, {scheme:?} e {lumping}: t {t:.3} s, max |H - 1| {dev:.3e}, dV/V {dv:+.1e}");
            assert!(dv.abs() <= 1e-12);
            assert!(dev <= 2e-3, "{scheme:?}: max |H - 1| {dev:e}");
        });
    }
}

// ------------------------------------------------- donor form with the momentum correction

/// The flux-corrected three-stage setting in the donor form with the momentum
/// correction, which there adds back the central advection through the velocity limiter
/// (`fluid/fct_momentum.rs` (12)).
fn fct_three_stages_donor_momentum() -> FluidParams<f64> {
    FluidParams {
        momentum: MomentumForm::ConservativeDonor,
        fct_momentum: true,
        ..fct_three_stages()
    }
}

/// The Manning row with [`fct_three_stages_donor_momentum`]: the same criteria as
/// [`manning_up_to_0_3`] (the central form fails them with the flux-corrected scheme:
/// 5.06 m/s above the characteristic bound 4.91 m/s at n 0.01).
#[test]
fn manning_up_to_0_3_fct_donor_momentum() {
    manning_slopes(fct_three_stages_donor_momentum());
}

/// The closed basin with [`fct_three_stages_donor_momentum`]: 10⁶ steps, volume to
/// round-off and no step growing the energy by more than 1e-14 E0 (measured +5.7e-16 E0;
/// the central form with the flux-corrected scheme grows it by up to 2.05e-6 E0).
#[test]
fn million_steps_closed_basin_fct_donor_momentum() {
    closed_basin(fct_three_stages_donor_momentum());
}

/// The thin films of [`thin_films_on_dry_slope_fct`] with the donor form's momentum
/// correction, f64 and f32: the same volume, speed and downhill criteria.
#[test]
fn thin_films_on_dry_slope_fct_donor_momentum() {
    let vmax = (2.0 * G * 0.2f64).sqrt();
    let donor = MomentumForm::ConservativeDonor;
    for film in [1e-6, 1e-9] {
        let h_min = film / 10.0;
        let r64 = thin_film_with::<f64>(film, h_min, donor, fct_three_stages_donor_momentum());
        let p32 = FluidParams::<f32> {
            fct_momentum: true,
            ..fct_three_stages()
        };
        let r32 = thin_film_with::<f32>(film, h_min, donor, p32);
        for (name, (dv, umax, dx, n), tol) in [("f64", r64, 1e-12), ("f32", r32, 1e-6)] {
            println!(
                "fct donor momentum: film {film:e} m, h_min {h_min:e}, {name}: {n} steps, dV/V {dv:+.2e}, max|u| {umax:.3e} m/s, centroid {dx:+.3e} m"
            );
            assert!(dv.abs() <= tol, "volume {dv:e}");
            assert!(umax <= vmax, "speed {umax}");
            assert!(dx >= -1e-9, "moved uphill {dx}");
        }
    }
}

/// The donor 30 m/s row with [`fct_three_stages_donor_momentum`]: max |u| ≤ 31.5 m/s and
/// no step growing the energy by more than 1e-9 E0 (measured: 30.03 m/s, worst step +0).
/// Seen failing while the correction added the central advection back at bores too: one
/// step grew the energy by 2.5e-4 E0, where the water piled against the far wall runs back
/// into the oncoming 25 m/s film (docs/numerics.md §1.11).
#[test]
fn speeds_up_to_30_m_s_speed_bound_donor_fct_momentum() {
    fast_layer_with(
        true,
        MomentumForm::ConservativeDonor,
        FluidParams {
            fct_momentum: true,
            ..fct_three_stages()
        },
    );
}
