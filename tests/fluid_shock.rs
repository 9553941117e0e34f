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
    element_bore_sensor, Fluid, FluidParams, FluidScheme, Forcing, MomentumForm,
};
use debrisflow_kernel::mesh::p1_coefficients;
use debrisflow_suite::exact::{stoker_states, StokerSystem};
use debrisflow_suite::grid::{rect, Diagonal};
use debrisflow_suite::run::{orders, run_to, with_fluid};
use debrisflow_suite::schemes::{
    hump_run, hump_run_with, line_error, ritter_run_with, stoker_run_with,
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

fn strip(nx: usize) -> debrisflow_suite::grid::Grid {
    rect(
        [0.0, 1.0, 0.0, 4.0 / nx as f64],
        nx,
        4,
        Diagonal::Slash,
        [0; 4],
    )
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
/// to 0.44 / 0.42 / 0.36. The graph form: L1 within 1.05 × 9.608e-3 / 5.102e-3 /
/// 2.797e-3 (0.87 / 0.89 / 0.92 of the central form's), the same bounds, and the
/// overshoot ≤ 0.15 of the jump (measured 0.085 / 0.081 / 0.072).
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
const STOKER_GRAPH: [f64; 3] = [9.608e-3, 5.102e-3, 2.797e-3];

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
