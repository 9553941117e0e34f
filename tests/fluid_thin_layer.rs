//! Fluid verification, kind **analytical** and **measured limitation**: a dam break into a
//! thin layer (depth ratio 1/20, the 0.40 m reservoir and 0.02 m tail water of the
//! Soares-Frazão & Zech building case, docs/validation.md), in 1D against Stoker's
//! solution, and the same dam break in a channel with a dry side slope.
//!
//! Norm: relative L1 of the depth, Σ M_L |H − H_ex| / Σ M_L H_ex; bore position: the
//! largest x where H exceeds the mean of the plateau and the tail-water depth; settings
//! e = 0.8, Cr = 0.5, h_min = 1e-4 m (those of the building case), low order at four stages
//! ([`low_order`]) unless a test says otherwise, whatever the kernel's defaults.

// Tests index node arrays of the mesh and the fluid by the same node number.
#![allow(clippy::needless_range_loop)]

use debrisflow_kernel::fluid::{FluidParams, FluidScheme, Forcing, MomentumForm};
use debrisflow_suite::exact::{stoker, stoker_states, StokerSystem};
use debrisflow_suite::grid::{rect, Diagonal};
use debrisflow_suite::run::{orders, rel_l1, run_to, with_fluid};

const G: f64 = 9.81;
/// Reservoir and tail-water depths, m; dam at x = 10 m on [0, 20] m; end time, s.
const HL: f64 = 0.4;
const HR: f64 = 0.02;
const X0: f64 = 10.0;
const T_END: f64 = 2.0;

/// The numerics the thresholds of this file were measured with: low order, four stages,
/// Cr 0.5, e = 0.8, whatever the kernel's defaults.
fn low_order() -> FluidParams<f64> {
    FluidParams {
        scheme: FluidScheme::LowOrder,
        stages: 4,
        courant: 0.5,
        lumping: 0.8,
        ..FluidParams::default()
    }
}

/// Stoker run on the strip [0, 20] × [0, 0.4] m, `nx` × 4 cells, with the numerics of
/// `base` and the momentum form `form`: (L1, bore position error m, position error of
/// the 1 cm rise m, steps).
fn stoker_thin(nx: usize, form: MomentumForm, base: FluidParams<f64>) -> (f64, f64, f64, usize) {
    let g = rect([0.0, 20.0, 0.0, 0.4], nx, 4, Diagonal::Slash, [0; 4]);
    let zb = vec![0.0; g.nodes()];
    let params = FluidParams::<f64> {
        h_min: 1e-4,
        momentum: form,
        ..base
    };
    let (hm, _, s, _) = stoker_states(HL, HR, G, StokerSystem::ShallowWater);
    with_fluid(&g, &zb, params, |fl| {
        let (h, _, _) = fl.state_mut();
        for i in 0..h.len() {
            h[i] = if g.x[i] <= X0 { HL } else { HR };
        }
        let (t, steps) = run_to(fl, 0.0, T_END, &Forcing::default(), |_, _| {}).unwrap();
        let l1 = rel_l1(fl, |x, _| {
            stoker(x, t, HL, HR, X0, G, StokerSystem::ShallowWater).0
        });
        let (mut xs, mut x1): (f64, f64) = (0.0, 0.0);
        for i in 0..g.nodes() {
            let h = fl.depth()[i];
            if h > 0.5 * (hm + HR) {
                xs = xs.max(g.x[i]);
            }
            if h > HR + 0.01 {
                x1 = x1.max(g.x[i]);
            }
        }
        let xe = X0 + s * t;
        (l1, xs - xe, x1 - xe, steps)
    })
}

/// The bore into the thin layer travels at Stoker's speed (2.093 m/s, plateau 0.124 m)
/// with both q forms: at nx = 100 / 200 / 400 (cells of 0.2 / 0.1 / 0.05 m) the bore is
/// within one cell of the exact position after 2 s (measured +0.014 m at every nx with
/// the central form, −0.036 m at nx = 400 with the donor form), so an arrival at a gauge
/// 2-5 m away is late by less than a cell's travel time (≤ 0.1 s at 0.2 m). L1 must match
/// or beat the measured 2.051e-2 / 1.164e-2 / 7.001e-3 (central) and 2.074e-2 /
/// 1.068e-2 / 5.861e-3 (donor), ×1.02, with order > 0.7.
/// Low-order numerics ([`low_order`]).
#[test]
fn stoker_bore_into_thin_layer() {
    stoker_bore_cases(low_order(), "low order");
}

/// The flux-corrected scheme at three stages, Cr 1.0, e = 0.4.
fn fct_three_stages() -> FluidParams<f64> {
    FluidParams {
        scheme: FluidScheme::Fct,
        stages: 3,
        courant: 1.0,
        lumping: 0.4,
        ..low_order()
    }
}

/// The same bore with the flux-corrected scheme at three stages, Cr 1.0, e = 0.4 and the
/// donor momentum form: the same criteria, L1 at most the measured 1.760e-2 / 9.626e-3 /
/// 5.462e-3 × 1.02 (below both low-order forms), order 0.87 / 0.82.
#[test]
fn stoker_bore_into_thin_layer_fct_three_stages_donor() {
    let cases = [(
        MomentumForm::ConservativeDonor,
        [1.760e-2, 9.626e-3, 5.462e-3],
    )];
    stoker_bore_cases_measured(fct_three_stages(), "fct3", &cases);
}

/// The same bore with the flux-corrected scheme at three stages, Cr 1.0, e = 0.4 and the
/// central momentum form, against the low-order thresholds. Fails: L1 2.050e-2 /
/// 1.296e-2 / 6.600e-3, order 0.66 from nx = 100 to 200 and 11 % above the low order at
/// nx = 200: the unlimited central momentum of the corrected volumes overshoots behind
/// the bore (0.75 of the jump at nx = 200 against 0.65 for the low order, the error is
/// in the 1 m around the bore), docs/numerics.md §1.11.
#[test]
#[ignore = "known failure of the flux-corrected scheme with the central momentum form at the bore into the thin layer: L1 1.296e-2 at nx = 200 against the low-order 1.164e-2, order 0.66; the donor form passes (stoker_bore_into_thin_layer_fct_three_stages_donor), docs/numerics.md §1.11"]
fn stoker_bore_into_thin_layer_fct_three_stages() {
    let cases = [(MomentumForm::Conservative, [2.051e-2, 1.164e-2, 7.001e-3])];
    stoker_bore_cases_measured(fct_three_stages(), "fct3", &cases);
}

/// The bore cases of [`stoker_bore_into_thin_layer`] with the numerics of `base`.
fn stoker_bore_cases(base: FluidParams<f64>, what: &str) {
    let cases = [
        (MomentumForm::Conservative, [2.051e-2, 1.164e-2, 7.001e-3]),
        (
            MomentumForm::ConservativeDonor,
            [2.074e-2, 1.068e-2, 5.861e-3],
        ),
    ];
    stoker_bore_cases_measured(base, what, &cases);
}

/// The bore criteria of [`stoker_bore_into_thin_layer`] per momentum form with its
/// measured L1 at nx = 100 / 200 / 400.
fn stoker_bore_cases_measured(
    base: FluidParams<f64>,
    what: &str,
    cases: &[(MomentumForm, [f64; 3])],
) {
    for &(form, measured) in cases {
        let mut errs = Vec::new();
        for (k, nx) in [100usize, 200, 400].into_iter().enumerate() {
            let (l1, bore, rise, steps) = stoker_thin(nx, form, base);
            let dx = 20.0 / nx as f64;
            println!(
                "stoker 0.4/0.02 {what} {form:?} nx={nx}: {steps} steps, L1 {l1:.4e}, bore {bore:+.3} m, 1 cm rise {rise:+.3} m (cell {dx} m)"
            );
            assert!(l1 <= measured[k] * 1.02, "{form:?} nx={nx}: L1 {l1:e}");
            assert!(bore.abs() <= dx, "{form:?} nx={nx}: bore off by {bore} m");
            errs.push(l1);
        }
        let o = orders(&errs);
        assert!(o.iter().all(|&v| v > 0.7), "{form:?}: orders {o:?}");
    }
}

/// Largest speed, m/s, over the nodes of the side slope that are wet (H > h_min) at
/// t = 0.5, 1, 1.5, 2 s, in the dam break above on a 20 m × 1.36 m channel, 200 × 8
/// cells, whose bed rises 0.155 m over the 0.34 m next to the wall y = 0 (the building
/// case's cross section): the slope is dry above the tail water and wetted by the bore.
fn side_slope_speed(form: MomentumForm) -> f64 {
    let g = rect([0.0, 20.0, 0.0, 1.36], 200, 8, Diagonal::Slash, [0; 4]);
    let zb: Vec<f64> = (0..g.nodes())
        .map(|i| {
            if g.y[i] < 0.34 {
                0.155 * (1.0 - g.y[i] / 0.34)
            } else {
                0.0
            }
        })
        .collect();
    let params = FluidParams::<f64> {
        h_min: 1e-4,
        momentum: form,
        ..low_order()
    };
    with_fluid(&g, &zb, params, |fl| {
        let (h, _, _) = fl.state_mut();
        for i in 0..h.len() {
            let stage = if g.x[i] <= X0 { HL } else { HR };
            h[i] = (stage - zb[i]).max(0.0);
        }
        let (mut t, mut vmax) = (0.0, 0.0f64);
        for k in 1..=4 {
            (t, _) = run_to(fl, t, 0.5 * k as f64, &Forcing::default(), |_, _| {}).unwrap();
            for i in 0..g.nodes() {
                if g.y[i] < 0.3 && fl.depth()[i] > 1e-4 {
                    let (u, v) = fl.velocity(i);
                    vmax = vmax.max((u * u + v * v).sqrt());
                }
            }
        }
        vmax
    })
}

/// Known limitation of the central face velocity (docs/validation.md, the building case):
/// on the dry side slope the thin films run at 6-9 m/s (measured 9.29 m/s), 3.5-5 times
/// the largest speed of the exact 1D flow (u_m = 2(√(g h_l) − √(g h_m)) = 1.756 m/s, which
/// bounds the speed of the flow behind the bore), while the donor form keeps them within
/// 1.15 u_m (measured 1.97 m/s). The test pins both: central > 3 u_m, donor < 1.15 u_m.
#[test]
fn side_slope_thin_films_central_against_donor() {
    let (hm, _, _, _) = stoker_states(HL, HR, G, StokerSystem::ShallowWater);
    let um = 2.0 * ((G * HL).sqrt() - (G * hm).sqrt());
    let vc = side_slope_speed(MomentumForm::Conservative);
    let vd = side_slope_speed(MomentumForm::ConservativeDonor);
    println!("side slope: largest speed central {vc:.3} m/s, donor {vd:.3} m/s, u_m {um:.3} m/s");
    assert!(vc > 3.0 * um, "central {vc} m/s");
    assert!(vd < 1.15 * um, "donor {vd} m/s");
}

/// The same bore in the donor form with the momentum correction (the central advection
/// added back through the velocity limiter away from bores, `fluid/fct_momentum.rs` (12)):
/// L1 within 2 % of the measured 1.483e-2 / 7.679e-3 / 3.843e-3 (the donor form without the correction
/// 1.760e-2 / 9.626e-3 / 5.462e-3, the low order 1.164e-2 at nx = 200), the bore within
/// one cell, order > 0.7.
#[test]
fn stoker_bore_into_thin_layer_fct_three_stages_donor_momentum() {
    let cases = [(
        MomentumForm::ConservativeDonor,
        [1.4831e-2, 7.6785e-3, 3.8434e-3],
    )];
    let base = FluidParams {
        fct_momentum: true,
        ..fct_three_stages()
    };
    stoker_bore_cases_measured(base, "fct3 momentum", &cases);
}
