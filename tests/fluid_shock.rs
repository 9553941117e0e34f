//! Fluid verification of the two momentum forms that weight a velocity diffusion by the
//! bore sensor θ_e (`fluid/bore_sensor.rs`, docs/numerics.md §1.6), against the central
//! form they extend: the lumping's diffusion per step (`MomentumForm::ConservativeShock`)
//! and the graph viscosity per second (`MomentumForm::ConservativeGraph`). Every test
//! but the sensor's runs both.
//!
//! | test | norm | threshold |
//! |---|---|---|
//! | `bore_sensor_smooth_and_bore` | max θ_e near and away from the Stoker bore (nx = 400, t = 0.1 s); max θ_e on the smooth wave (nx = 100/200/400, t = 0.08 s) | ≥ 0.99 within 3 cells of the bore, ≤ 1e-12 beyond 10 cells ahead, ≤ 0.05 beyond 20 cells behind; smooth wave ≤ 1e-2 and falling ≥ 3× per halving of h |
//! | `smooth_wave_shock_form` | mean \|H − H_ref\| along the strip, t = 0.08 s, nx = 100/200/400 against fct nx = 1600 | fct, four and three stages: order ≥ 1.8, ≤ 1.01 × (graph form 1.02 ×) the central form; low order ≤ 1.01 × (1.02 ×) the central form at nx = 400 |
//! | `stoker_shock_form` | relative L1 of H, Stoker h_r/h_l = 0.1, nx = 200/400/800; plateau; volume | L1 ≤ measured × 1.05 and ≤ 0.95 × central, order > 0.75; plateau within 1 % of 0.3962 m; 1e-12 |
//! | `stoker_shock_form`, graph form | the same; overshoot behind the bore / jump | as above with its own measured L1; ≤ 0.15 |
//! | `ritter_shock_form` | relative L1 of H, Ritter, nx = 200/400; volume; min H | ≤ 1.01 × central; 1e-12; H ≥ 0 |
//! | `max_wave_speed_bounds_the_exact_riemann_solution` | the graph form's wave speed (`max_wave_speed`) against the exact Riemann solution: 3,000 random pairs, named rarefaction, dry-middle, shock and dry-bed pairs | ≥ exact × (1 − 1e-12) everywhere; ≤ 1.01 × exact with a shock (≤ 1.001 on the named pairs); exact to 1e-12 (relative) without; dry bed exact, and the near-dry limit within 1e-5 m/s |
//! | `graph_form_lake_at_rest_and_arrest` | lake at rest with an island, 300 steps; arrested Bingham deposit, 2 s; low order and fct three stages Cr 1 | \|u\|, \|η − η0\|, dry H ≤ 1e-12; max \|u\|, max \|ΔH\| exactly 0 |
//! | `stoker_shock_form_fct_bounds` | min and max H over all nodes and steps, fct three stages Cr 1, e = 0.4, nx = 200/400 | within [h_r, h_l] to 1e-12 / 1e-10 m; plateau within 1 % |
//!
//! Relative L1: Σ M_L |H − H_ex| / Σ M_L H_ex.
//!
//! Seen failing with the code broken: with the sensor's square dropped (θ_e = min(1,
//! r_e/κ), O(h) on smooth flow) the sensor test fails (8e-9 ahead of the bore, 0.125
//! behind it) and so does the smooth wave (1.033 × the central form's error at
//! nx = 100); with κ = 1 (θ_e = 0.18 at the bore) the sensor test and the Stoker bound
//! against the central form fail (0.994 × central at nx = 200).

// Tests index node arrays of the mesh and the fluid by the same node number.
#![allow(clippy::needless_range_loop)]

use debrisflow_kernel::fluid::{
    element_bore_sensor, max_wave_speed, Fluid, FluidParams, FluidScheme, Forcing, MomentumForm,
};
use debrisflow_kernel::mesh::p1_coefficients;
use debrisflow_suite::exact::{stoker_states, StokerSystem};
use debrisflow_suite::grid::strip;
use debrisflow_suite::run::{orders, run_to, with_fluid};
use debrisflow_suite::schemes::{
    arrested_profile, hump_run, hump_run_with, lake_at_rest_island_with, line_error,
    ritter_run_with, stoker_run_with, Stepping,
};

const G: f64 = 9.81;

/// The bore sensor θ_e of every element of `fl` from its current depth and velocity,
/// with the element's centroid x, m.
fn sensor_field(fl: &Fluid<'_, f64>) -> Vec<(f64, f64)> {
    let mesh = fl.mesh();
    let (tri, x, y) = (mesh.triangles(), mesh.x(), mesh.y());
    (0..mesh.elems())
        .map(|e| {
            let n = [
                tri[3 * e] as usize,
                tri[3 * e + 1] as usize,
                tri[3 * e + 2] as usize,
            ];
            let bc = p1_coefficients(n, x, y);
            let h = [fl.depth()[n[0]], fl.depth()[n[1]], fl.depth()[n[2]]];
            let uv: Vec<(f64, f64)> = n.iter().map(|&i| fl.velocity(i)).collect();
            let u = [uv[0].0, uv[1].0, uv[2].0];
            let v = [uv[0].1, uv[1].1, uv[2].1];
            let xc = (x[n[0]] + x[n[1]] + x[n[2]]) / 3.0;
            (xc, element_bore_sensor(bc, h, (u, v), G))
        })
        .collect()
}

fn shock_params(scheme: FluidScheme) -> FluidParams<f64> {
    form_params(scheme, MomentumForm::ConservativeShock)
}

fn form_params(scheme: FluidScheme, momentum: MomentumForm) -> FluidParams<f64> {
    FluidParams {
        h_min: 1e-3,
        scheme,
        momentum,
        ..FluidParams::default()
    }
}

/// The two forms that weight a velocity diffusion by the bore sensor: per step
/// (`ConservativeShock`) and per second (`ConservativeGraph`).
const SENSOR_FORMS: [MomentumForm; 2] = [
    MomentumForm::ConservativeShock,
    MomentumForm::ConservativeGraph,
];

/// The sensor is ~1 at a bore and ~0 on smooth flow: on Stoker (nx = 400, t = 0.1 s,
/// the shock form) its largest value within 3 cells of the exact bore position is ≥ 0.99
/// (measured 1), more than 10 cells ahead (still water) ≤ 1e-12, and more than 20 cells behind
/// the bore ≤ 0.05 (measured 0.031, at the kink where the rarefaction meets the plateau;
/// between 3 and 20 cells behind, the oscillations that trail the bore take up to 0.75,
/// and damp them); on the smooth wave (t = 0.08 s, nx = 100/200/400) its largest value is
/// ≤ 1e-2 and falls by ≥ 3× per halving of h (measured 7.8e-3 / 2.1e-3 / 5.4e-4: θ = O(h²)
/// where the flow is smooth).
#[test]
fn bore_sensor_smooth_and_bore() {
    let nx = 400;
    let g = strip(nx);
    let zb = vec![0.0; g.nodes()];
    let (_, _, s, _) = stoker_states(1.0, 0.1, G, StokerSystem::ShallowWater);
    let (near, ahead, behind) = with_fluid(&g, &zb, shock_params(FluidScheme::LowOrder), |fl| {
        let (h, _, _) = fl.state_mut();
        for i in 0..h.len() {
            h[i] = if g.x[i] <= 0.5 { 1.0 } else { 0.1 };
        }
        let (t, _) = run_to(fl, 0.0, 0.1, &Forcing::default(), |_, _| {}).unwrap();
        let xs = 0.5 + s * t;
        let dx = 1.0 / nx as f64;
        let (mut near, mut ahead, mut behind) = (0.0f64, 0.0f64, 0.0f64);
        for (xc, th) in sensor_field(fl) {
            if (xc - xs).abs() <= 3.0 * dx {
                near = near.max(th);
            } else if xc > xs + 10.0 * dx {
                ahead = ahead.max(th);
            } else if xc < xs - 20.0 * dx {
                behind = behind.max(th);
            }
        }
        (near, ahead, behind)
    });
    println!("stoker nx = {nx}: max θ within 3 cells of the bore {near:.4}, more than 10 cells ahead {ahead:.3e}, more than 20 cells behind {behind:.3e}");
    assert!(near >= 0.99, "θ at the bore {near}");
    assert!(ahead <= 1e-12, "θ ahead of the bore {ahead}");
    assert!(behind <= 0.05, "θ behind the bore {behind}");
    let mut smooth = Vec::new();
    for nx in [100usize, 200, 400] {
        let g = strip(nx);
        let zb = vec![0.0; g.nodes()];
        let m = with_fluid(&g, &zb, shock_params(FluidScheme::Fct), |fl| {
            let (h, _, _) = fl.state_mut();
            for i in 0..h.len() {
                let s = (g.x[i] - 0.5) / 0.08;
                h[i] = 1.0 + 0.1 * (-s * s).exp();
            }
            run_to(fl, 0.0, 0.08, &Forcing::default(), |_, _| {}).unwrap();
            sensor_field(fl)
                .into_iter()
                .map(|p| p.1)
                .fold(0.0, f64::max)
        });
        println!("smooth wave nx = {nx}: max θ {m:.3e}");
        smooth.push(m);
    }
    assert!(smooth[0] <= 1e-2, "θ on the smooth wave {smooth:?}");
    assert!(
        smooth[1] * 3.0 <= smooth[0] && smooth[2] * 3.0 <= smooth[1],
        "θ on the smooth wave {smooth:?}"
    );
}

/// The smooth wave: the shock form keeps the central form's error, so the flux-corrected
/// scheme keeps its second order (threshold 1.8, four stages at Cr 0.5 and three stages
/// at Cr 0.5, e = 0.8), within 1.01 × the central form's error at every nx, and the
/// low-order scheme within 1.01 × at nx = 400; the graph form within 1.02 × (measured
/// 1.015 / 1.009 / 1.005 at nx = 100/200/400, orders 2.00 / 1.92).
#[test]
fn smooth_wave_shock_form() {
    let fine = hump_run(1600, FluidScheme::Fct, MomentumForm::Conservative, 0.5);
    for form in SENSOR_FORMS {
        smooth_wave_form(form, &fine);
    }
}

/// [`smooth_wave_shock_form`] for the momentum form `form` against the reference `fine`.
fn smooth_wave_form(form: MomentumForm, fine: &[f64]) {
    // The largest error against the central form's at nx = 100/200/400 (the graph form
    // measured 1.015 / 1.009 / 1.005, falling as its O(h³) viscosity against the O(h²)
    // error).
    let ratio = if form == MomentumForm::ConservativeGraph {
        1.02
    } else {
        1.01
    };
    let four = form_params(FluidScheme::Fct, form);
    let three = FluidParams { stages: 3, ..four };
    for (name, p) in [("four stages", four), ("three stages", three)] {
        let mut e = Vec::new();
        for nx in [100usize, 200, 400] {
            let err = line_error(&hump_run_with(nx, p), fine);
            let central = line_error(
                &hump_run_with(
                    nx,
                    FluidParams {
                        momentum: MomentumForm::Conservative,
                        ..p
                    },
                ),
                fine,
            );
            println!(
                "smooth wave, {form:?}, fct {name}, nx = {nx}: {err:.4e}, central {central:.4e}"
            );
            assert!(
                err <= ratio * central,
                "{name} nx = {nx}: {err:e} against {central:e}"
            );
            e.push(err);
        }
        let o = orders(&e);
        println!("{form:?}, {name}: orders {o:?}");
        assert!(o.iter().all(|&v| v >= 1.8), "{name}: orders {o:?}");
    }
    let low = line_error(
        &hump_run_with(400, form_params(FluidScheme::LowOrder, form)),
        fine,
    );
    let low_c = line_error(
        &hump_run(400, FluidScheme::LowOrder, MomentumForm::Conservative, 0.5),
        fine,
    );
    println!("smooth wave, {form:?}, low order, nx = 400: {low:.4e}, central {low_c:.4e}");
    assert!(low <= ratio * low_c, "low order {low:e} against {low_c:e}");
}

/// Stoker wet-bed dam break (h_r/h_l = 0.1, t = 0.1 s), low-order scheme: the shock
/// form's L1 within 1.05 × its measured value (9.764e-3 / 5.181e-3 / 2.803e-3) and
/// ≤ 0.95 × the central form's (measured 0.89 / 0.90 / 0.92 of 1.102e-2 / 5.735e-3 /
/// 3.041e-3) at nx = 200/400/800, order > 0.75 (measured 0.91, 0.89), plateau within 1 %
/// of 0.3962 m. The overshoot behind the bore falls from 0.59 / 0.56 / 0.49 of the jump
/// to 0.44 / 0.42 / 0.36. The graph form: L1 within 1.05 × 9.294e-3 / 4.981e-3 /
/// 2.792e-3 (0.84 / 0.87 / 0.92 of the central form's), the same bounds, and the
/// overshoot ≤ 0.15 of the jump (measured 0.084 / 0.092 / 0.100).
#[test]
fn stoker_shock_form() {
    let (hm, _, _, _) = stoker_states(1.0, 0.1, G, StokerSystem::ShallowWater);
    for (form, measured) in [
        (
            MomentumForm::ConservativeShock,
            [9.764e-3, 5.181e-3, 2.803e-3],
        ),
        (MomentumForm::ConservativeGraph, STOKER_GRAPH),
    ] {
        let mut e = Vec::new();
        for (k, nx) in [200usize, 400, 800].into_iter().enumerate() {
            let p = form_params(FluidScheme::LowOrder, form);
            let (l1, plateau, over) = stoker_run_with(nx, p);
            let (l1_c, _, over_c) = stoker_run_with(
                nx,
                FluidParams {
                    momentum: MomentumForm::Conservative,
                    ..p
                },
            );
            println!("stoker {form:?} nx = {nx}: L1 {l1:.4e} plateau {plateau:.4} overshoot {over:.3}; central L1 {l1_c:.4e} overshoot {over_c:.3}");
            assert!(l1 <= 1.05 * measured[k], "nx = {nx}: L1 {l1:e}");
            assert!(l1 <= 0.95 * l1_c, "nx = {nx}: L1 {l1:e} against {l1_c:e}");
            assert!((plateau - hm).abs() <= 0.01 * hm, "plateau {plateau}");
            if form == MomentumForm::ConservativeGraph {
                assert!(over <= 0.15, "nx = {nx}: overshoot {over}");
            }
            e.push(l1);
        }
        let o = orders(&e);
        println!("{form:?}: orders {o:?}");
        assert!(o.iter().all(|&v| v > 0.75), "orders {o:?}");
    }
}

/// The graph form's measured Stoker L1 at nx = 200/400/800.
const STOKER_GRAPH: [f64; 3] = [9.294e-3, 4.981e-3, 2.792e-3];

/// Ritter dry-bed dam break (nx = 200/400, Cr 0.5): a rarefaction and a dry-bed front,
/// where the sensor is almost nowhere on: L1 ≤ 1.01 × the central form's, volume exact
/// to 1e-12, H ≥ 0.
#[test]
fn ritter_shock_form() {
    for (form, nx) in SENSOR_FORMS
        .into_iter()
        .flat_map(|f| [(f, 200usize), (f, 400)])
    {
        let p = form_params(FluidScheme::LowOrder, form);
        let r = ritter_run_with::<f64>(nx, p);
        let c = ritter_run_with::<f64>(
            nx,
            FluidParams {
                momentum: MomentumForm::Conservative,
                ..p
            },
        );
        println!(
            "ritter {form:?} nx = {nx}: {:.4e}, central {:.4e}",
            r.l1, c.l1
        );
        assert!(r.mass.abs() <= 1e-12, "volume change {:e}", r.mass);
        assert!(r.min_depth >= 0.0, "min depth {:e}", r.min_depth);
        assert!(
            r.l1 <= 1.01 * c.l1,
            "nx = {nx}: {:e} against {:e}",
            r.l1,
            c.l1
        );
    }
}

/// Stoker with the flux-corrected scheme, three stages, Cr 1, e = 0.4, shock form: no new
/// extremum of H over every node and step (min H ≥ h_r − 1e-12 m, max H ≤ h_l + 1e-10 m)
/// and the plateau within 1 % of 0.3962 m, nx = 200/400.
#[test]
fn stoker_shock_form_fct_bounds() {
    let (hm, _, _, _) = stoker_states(1.0, 0.1, G, StokerSystem::ShallowWater);
    for (form, nx) in SENSOR_FORMS
        .into_iter()
        .flat_map(|f| [(f, 200usize), (f, 400)])
    {
        let p = FluidParams {
            stages: 3,
            courant: 1.0,
            lumping: 0.4,
            ..form_params(FluidScheme::Fct, form)
        };
        let g = strip(nx);
        let zb = vec![0.0; g.nodes()];
        let (lo, hi) = with_fluid(&g, &zb, p, |fl| {
            let (h, _, _) = fl.state_mut();
            for i in 0..h.len() {
                h[i] = if g.x[i] <= 0.5 { 1.0 } else { 0.1 };
            }
            let (mut lo, mut hi) = (f64::MAX, 0.0f64);
            run_to(fl, 0.0, 0.1, &Forcing::default(), |fl, _| {
                for &v in fl.depth() {
                    lo = lo.min(v);
                    hi = hi.max(v);
                }
            })
            .unwrap();
            (lo, hi)
        });
        let (l1, plateau, over) = stoker_run_with(nx, p);
        println!("stoker fct three stages {form:?} nx = {nx}: min H {lo:.15}, max H {hi:.15}, L1 {l1:.4e}, plateau {plateau:.4}, overshoot {over:.3}");
        assert!(lo >= 0.1 - 1e-12, "min H {lo}");
        assert!(hi <= 1.0 + 1e-10, "max H {hi}");
        assert!((plateau - hm).abs() <= 0.01 * hm, "plateau {plateau}");
    }
}

/// The exact maximum wave speed of the shallow-water Riemann problem with wet left and
/// right states `(h, u)`, m and m/s, with the middle depth h* by bisection of
/// φ(h) = f(h, h_L) + f(h, h_R) + u_R − u_L to the last bit (a dry middle when φ(0) ≥ 0),
/// and the middle depth.
fn exact_max_wave_speed((h_l, u_l): (f64, f64), (h_r, u_r): (f64, f64)) -> (f64, f64) {
    let f = |h: f64, hz: f64| {
        if h <= hz {
            2.0 * ((G * h).sqrt() - (G * hz).sqrt())
        } else {
            (h - hz) * (0.5 * G * (h + hz) / (h * hz)).sqrt()
        }
    };
    let phi = |h: f64| f(h, h_l) + f(h, h_r) + u_r - u_l;
    let h_star = if phi(0.0) >= 0.0 {
        0.0
    } else {
        let (mut lo, mut hi) = (0.0, h_l.max(h_r));
        while phi(hi) < 0.0 {
            hi *= 2.0;
        }
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if phi(mid) < 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    };
    // Outer edge of the wave against side (h, c): a rarefaction's head or the shock.
    let edge = |h: f64| {
        if h_star > h {
            (0.5 * G * h_star * (h_star + h) / h).sqrt()
        } else {
            (G * h).sqrt()
        }
    };
    let l1 = u_l - edge(h_l);
    let l2 = u_r + edge(h_r);
    ((-l1).max(l2).max(0.0), h_star)
}

/// The wave speed of the graph viscosity (`max_wave_speed`, docs/numerics.md §1.6)
/// against the exact shallow-water Riemann solution: an upper bound on every state of a
/// sweep (3,000 pairs of depths 1e-3–2 m and velocities ±5 m/s), ≥ the exact speed × (1 −
/// 1e-12); exact to 1e-12 (relative) where both waves are rarefactions and where the
/// middle runs dry; where a shock forms at most 1.01 × the exact speed over the sweep
/// (measured 1.0070; the two-rarefaction h* alone: 8.96) and 1.001 × on the named
/// colliding-stream, bore and Stoker pairs (measured ≤ 1.00001; with h_RR alone 1.10 /
/// 1.09 / 1.07). Dry side (h = 0): the dry-bed rarefaction's
/// speeds [u − 2c, u + c] exactly, whatever velocity the dry node holds, and the limit of
/// the exact solution of a 1e-12 m left state on the right state's Riemann invariant
/// (to 1e-5 m/s); a bore into a still layer of 1e-4 to 1e-60 m, where the Newton step
/// and the chord lose h* to rounding (f32 from 1e-12 m), above the exact speed in f64
/// and f32; a side of 1e-300 m (f64) or 1e-38 m (f32) at least the dry-bed speed.
#[test]
fn max_wave_speed_bounds_the_exact_riemann_solution() {
    // Rarefaction–rarefaction: diverging flow.
    for (l, r) in [((1.0, -0.5), (0.5, 1.5)), ((0.2, 0.0), (0.2, 1.0))] {
        let (ex, hs) = exact_max_wave_speed(l, r);
        let est = max_wave_speed(G, l, r);
        println!("rarefactions {l:?} {r:?}: h* {hs:.5}, exact {ex:.12}, bound {est:.12}");
        assert!(hs < l.0.min(r.0), "not two rarefactions: h* {hs}");
        assert!((est - ex).abs() <= 1e-12 * ex, "{est} against {ex}");
    }
    // Dry middle: the flow separates.
    let (l, r) = ((0.1, -3.0), (0.1, 3.0));
    let (ex, hs) = exact_max_wave_speed(l, r);
    let est = max_wave_speed(G, l, r);
    println!("dry middle: h* {hs}, exact {ex:.12}, bound {est:.12}");
    assert!(
        hs == 0.0 && (est - ex).abs() <= 1e-12 * ex,
        "{est} against {ex}"
    );
    // Shock–shock (colliding streams) and Stoker (rarefaction–shock).
    for (l, r, tol) in [
        ((0.3, 2.0), (0.3, -2.0), 1.001),
        ((0.5, 1.0), (0.1, -0.5), 1.001),
        ((1.0, 0.0), (0.1, 0.0), 1.001),
    ] {
        let (ex, hs) = exact_max_wave_speed(l, r);
        let est = max_wave_speed(G, l, r);
        println!(
            "shock {l:?} {r:?}: h* {hs:.5}, exact {ex:.6}, bound {est:.6}, ratio {:.4}",
            est / ex
        );
        assert!(
            est >= ex * (1.0 - 1e-12) && est <= tol * ex,
            "{est} against {ex}"
        );
    }
    // The sweep (a fixed linear congruential sequence).
    let mut state: u64 = 0x2545_f491_4f6c_dd1d;
    let mut next = || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut worst_shock, mut worst_rare) = (1.0f64, 0.0f64);
    for _ in 0..3000 {
        let l = (1e-3 + 2.0 * next(), 10.0 * next() - 5.0);
        let r = (1e-3 + 2.0 * next(), 10.0 * next() - 5.0);
        let (ex, hs) = exact_max_wave_speed(l, r);
        let est = max_wave_speed(G, l, r);
        assert!(est >= ex * (1.0 - 1e-12), "{l:?} {r:?}: {est} below {ex}");
        if hs > l.0.min(r.0) {
            worst_shock = worst_shock.max(est / ex);
        } else {
            worst_rare = worst_rare.max((est - ex).abs() / ex);
        }
    }
    println!("sweep: max bound/exact with a shock {worst_shock:.4}, max relative error without {worst_rare:.2e}");
    assert!(worst_shock <= 1.01, "bound/exact {worst_shock}");
    assert!(worst_rare <= 1e-12, "relative error {worst_rare:e}");
    // Dry side: the dry-bed rarefaction, whatever the dry node's velocity.
    for (h, u) in [(0.4, 0.0), (0.4, 3.0), (0.4, -3.0)] {
        let c = (G * h).sqrt();
        let dry_left = (2.0 * c - u).max(u + c).max(0.0);
        let dry_right = (c - u).max(u + 2.0 * c).max(0.0);
        for u_dry in [0.0, 7.0, -7.0] {
            assert_eq!(max_wave_speed(G, (0.0, u_dry), (h, u)), dry_left);
            assert_eq!(max_wave_speed(G, (h, u), (0.0, u_dry)), dry_right);
        }
        let eps = 1e-12;
        let (ex, _) = exact_max_wave_speed((eps, u - 2.0 * c + 2.0 * (G * eps).sqrt()), (h, u));
        println!("dry left of ({h}, {u}): {dry_left:.9}, exact limit {ex:.9}");
        assert!((ex - dry_left).abs() <= 1e-5, "{dry_left} against {ex}");
    }
    assert_eq!(max_wave_speed(G, (0.0, 1.0), (0.0, -1.0)), 0.0);
    // A side of a few ulps of depth, where φ overflows: still at least the dry-bed speed
    // (the true one grows without bound as that depth goes to zero), in f64 and f32.
    // A 1 m column at rest against a still layer of 1e-4 to 1e-60 m: the bore into the
    // layer, whose speed tends to the dry front's 2c as the layer vanishes; the bound in
    // f64 and f32 (to f32 rounding, 1e-5).
    for e in [
        1e-4, 1e-6, 1e-8, 1e-10, 1e-12, 1e-14, 1e-16, 1e-20, 1e-30, 1e-60,
    ] {
        let (ex, _) = exact_max_wave_speed((e, 0.0), (1.0, 0.0));
        let est = max_wave_speed(G, (e, 0.0), (1.0, 0.0));
        let est32 = max_wave_speed(G as f32, (e as f32, 0.0), (1.0, 0.0));
        println!(
            "bore into a {e:e} m layer: exact {ex:.6}, bound {est:.6e} (f64), {est32:.6e} (f32)"
        );
        assert!(est >= ex * (1.0 - 1e-12), "{e:e} m: {est} below {ex}");
        assert!(
            f64::from(est32) >= ex * (1.0 - 1e-5),
            "{e:e} m: {est32} below {ex}"
        );
    }
    let tiny64 = max_wave_speed(G, (1e-300, 0.0), (1.0, 0.0));
    let tiny32 = max_wave_speed(G as f32, (1e-38f32, 0.0), (1.0, 0.0));
    println!("near-dry left side: {tiny64:e} (f64), {tiny32:e} (f32)");
    assert!(tiny64 >= 2.0 * G.sqrt() && tiny32 >= 2.0 * (G as f32).sqrt());
}

/// The graph form keeps the lake at rest with an emerged island (η0 = 0.5 m over the bump,
/// 30 × 30 cells, 300 steps: |u| ≤ 1e-12 m/s, |η − η0| ≤ 1e-12 m wet, H ≤ 1e-12 m dry) and
/// the arrested Bingham deposit (max |u| and max |ΔH| exactly 0 over 2 s), with the
/// low-order scheme and the corrected one (three stages, Cr 1, e = 0.4).
#[test]
fn graph_form_lake_at_rest_and_arrest() {
    let low = form_params(FluidScheme::LowOrder, MomentumForm::ConservativeGraph);
    let fct3 = FluidParams {
        stages: 3,
        courant: 1.0,
        lumping: 0.4,
        ..form_params(FluidScheme::Fct, MomentumForm::ConservativeGraph)
    };
    for (label, p) in [("low order", low), ("fct three stages", fct3)] {
        let forms = [MomentumForm::ConservativeGraph];
        lake_at_rest_island_with(
            p,
            Stepping::StableDt,
            &format!("graph form, {label}"),
            &forms,
        );
        arrested_profile(p, &format!("graph form, {label}"));
    }
}
