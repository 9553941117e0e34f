//! Fluid verification, kind **analytical**: dam breaks and Thacker's planar oscillation
//! against exact solutions, on ≥ 3 resolutions with the observed order.
//!
//! Norm everywhere: relative L1 of the depth, Σ M_L |H − H_ex| / Σ M_L H_ex. Thresholds
//! are the errors that independent 2D (triangles) and 1D implementations of the same
//! scheme measured, summarised in docs/numerics.md (match or beat, see each test);
//! settings: the low-order scheme at four stages, e = 0.8, Cr = 0.5, conservative
//! momentum ([`low_order`], the scheme those implementations have), unless a test says
//! otherwise, whatever the kernel's defaults.

// Tests index node arrays of the mesh and the fluid by the same node number.
#![allow(clippy::needless_range_loop)]

use debrisflow_kernel::fluid::{FluidParams, FluidScheme, Forcing, MomentumForm};
use debrisflow_suite::exact::{
    ritter, stoker, stoker_states, thacker, thacker_bed, thacker_omega, StokerSystem,
};
use debrisflow_suite::grid::{rect, strip, Diagonal};
use debrisflow_suite::run::{orders, rel_l1, run_to, with_fluid};

const G: f64 = 9.81;

/// The numerics the thresholds of this file were measured with: low order, four stages,
/// Cr 0.5, e = 0.8.
fn low_order() -> FluidParams<f64> {
    FluidParams {
        scheme: FluidScheme::LowOrder,
        stages: 4,
        courant: 0.5,
        lumping: 0.8,
        ..FluidParams::default()
    }
}

/// Ritter dry-bed dam break on a strip [0, 1] × [0, 4/nx] (4 cells across), h_l = 1 m,
/// x0 = 0.5, t = 0.05 s, h_min = 1e-3, momentum form `form`: (L1, error of the 1 cm front
/// m, relative volume change, steps).
fn ritter_run(nx: usize, form: MomentumForm) -> (f64, f64, f64, usize) {
    let g = strip(nx);
    let zb = vec![0.0; g.nodes()];
    let params = FluidParams::<f64> {
        h_min: 1e-3,
        momentum: form,
        ..low_order()
    };
    with_fluid(&g, &zb, params, |fl| {
        let (h, _, _) = fl.state_mut();
        for i in 0..h.len() {
            h[i] = if g.x[i] <= 0.5 { 1.0 } else { 0.0 };
        }
        let v0 = fl.volume();
        let (t, steps) = run_to(fl, 0.0, 0.05, &Forcing::default(), |_, _| {}).unwrap();
        let l1 = rel_l1(fl, |x, _| ritter(x, t, 1.0, 0.5, G).0);
        let mut xf: f64 = 0.0;
        for i in 0..g.nodes() {
            if fl.depth()[i] > 0.01 {
                xf = xf.max(g.x[i]);
            }
        }
        let xf_ex = 0.5 + (2.0 * G.sqrt() - 3.0 * (G * 0.01).sqrt()) * t;
        (l1, xf - xf_ex, (fl.volume() - v0) / v0, steps)
    })
}

/// Ritter dry-bed dam break ([`ritter_run`], conservative form): L1 at nx = 100/200/400
/// must match or beat the independent 2D implementation (1.50e-2 / 7.83e-3 / 4.31e-3,
/// ×1.01 for its 3-digit rounding) and the order must be > 0.8; volume exact to 1e-12.
#[test]
fn ritter_dry_dam_break() {
    // The reference values have 3 digits: ×1.01 covers their rounding.
    let limits = [1.50e-2 * 1.01, 7.83e-3 * 1.01, 4.31e-3 * 1.01];
    let mut errs = Vec::new();
    for (k, nx) in [100usize, 200, 400].into_iter().enumerate() {
        let (l1, front, mass, steps) = ritter_run(nx, MomentumForm::Conservative);
        println!("ritter nx={nx}: steps {steps}, L1 {l1:.4e} (limit {:.3e}), 1 cm front error {front:+.4} m, mass {mass:+.1e}", limits[k]);
        assert!(
            l1 <= limits[k],
            "Ritter nx={nx}: L1 {l1:e} > {:e}",
            limits[k]
        );
        assert!(mass.abs() <= 1e-12);
        errs.push(l1);
    }
    let o = orders(&errs);
    println!("ritter orders {o:?}");
    assert!(o.iter().all(|&v| v > 0.8), "orders {o:?}");
}

/// The price of the donor-cell momentum form on the dam break (the "+57 %" of README.md
/// and docs/stability.md): at nx = 200 its Ritter L1 over the conservative form's lies in
/// [1.52, 1.62] (measured 1.572: 1.231e-2 against 7.831e-3); volume exact to 1e-12.
#[test]
fn ritter_donor_form_costs_57_percent() {
    let (l1_c, _, _, _) = ritter_run(200, MomentumForm::Conservative);
    let (l1_d, front, mass, steps) = ritter_run(200, MomentumForm::ConservativeDonor);
    let r = l1_d / l1_c;
    println!("ritter nx=200: donor L1 {l1_d:.4e} ({steps} steps, 1 cm front error {front:+.4} m), conservative {l1_c:.4e}, ratio {r:.4}");
    assert!(mass.abs() <= 1e-12);
    assert!((1.52..=1.62).contains(&r), "donor / conservative L1 = {r}");
}

fn stoker_run(nx: usize, form: MomentumForm) -> (f64, f64, f64) {
    let (l1, l1v, plateau, _) = stoker_run_with(nx, form, 0.8, 0.0);
    (l1, l1v, plateau)
}

/// Stoker strip run: (L1 vs SWE, L1 vs the (h,u) system, plateau median, overshoot behind
/// the shock as a fraction of the jump).
fn stoker_run_with(nx: usize, form: MomentumForm, e: f64, lapidus: f64) -> (f64, f64, f64, f64) {
    let g = strip(nx);
    let zb = vec![0.0; g.nodes()];
    let params = FluidParams::<f64> {
        h_min: 1e-3,
        momentum: form,
        lumping: e,
        lapidus,
        ..low_order()
    };
    with_fluid(&g, &zb, params, |fl| {
        let (h, _, _) = fl.state_mut();
        for i in 0..h.len() {
            h[i] = if g.x[i] <= 0.5 { 1.0 } else { 0.1 };
        }
        let (t, _) = run_to(fl, 0.0, 0.1, &Forcing::default(), |_, _| {}).unwrap();
        let l1 = rel_l1(fl, |x, _| {
            stoker(x, t, 1.0, 0.1, 0.5, G, StokerSystem::ShallowWater).0
        });
        let l1v = rel_l1(fl, |x, _| {
            stoker(x, t, 1.0, 0.1, 0.5, G, StokerSystem::VelocityForm).0
        });
        // plateau: median depth over the middle 40 % of the exact plateau
        let (_, _, s, cm) = stoker_states(1.0, 0.1, G, StokerSystem::ShallowWater);
        let xb = 0.5 + (2.0 * G.sqrt() - 3.0 * cm) * t;
        let xc = 0.5 + s * t;
        let mut v: Vec<f64> = (0..g.nodes())
            .filter(|&i| g.x[i] > xb + 0.3 * (xc - xb) && g.x[i] < xb + 0.7 * (xc - xb))
            .map(|i| fl.depth()[i])
            .collect();
        v.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let plateau = v[v.len() / 2];
        let hmax = (0..g.nodes())
            .filter(|&i| g.x[i] > xb + 0.3 * (xc - xb))
            .map(|i| fl.depth()[i])
            .fold(0.0, f64::max);
        (l1, l1v, plateau, (hmax - plateau) / (plateau - 0.1))
    })
}

/// Stoker wet-bed dam break (h_r/h_l = 0.1, t = 0.1 s) on the Ritter strip, conservative
/// form: L1 at nx = 200/400/800 must beat the independent 1D implementation at the same
/// nodes per metre (e = 0.8: 1.09e-2 / 5.91e-3 / 3.20e-3, ×1.05: it has no 2D strip
/// figure); order > 0.75; plateau within 1 % of 0.3962.
#[test]
fn stoker_wet_dam_break_conservative() {
    let limits = [1.09e-2 * 1.05, 5.91e-3 * 1.05, 3.20e-3 * 1.05];
    let mut errs = Vec::new();
    let (hm, _, _, _) = stoker_states(1.0, 0.1, G, StokerSystem::ShallowWater);
    for (k, nx) in [200usize, 400, 800].into_iter().enumerate() {
        let (l1, _, plateau) = stoker_run(nx, MomentumForm::Conservative);
        println!(
            "stoker cons nx={nx}: L1 {l1:.4e} (limit {:.2e}), plateau {plateau:.4} (exact {hm:.4})",
            limits[k]
        );
        assert!(l1 <= limits[k], "Stoker nx={nx}: L1 {l1:e}");
        assert!((plateau - hm).abs() <= 0.01 * hm);
        errs.push(l1);
    }
    let o = orders(&errs);
    println!("stoker orders {o:?}");
    assert!(o.iter().all(|&v| v > 0.75), "orders {o:?}");
}

/// The paper's velocity form on Stoker converges to the (h, u)-system's weak solution:
/// its plateau is pinned at 0.447 ± 0.005 (exact shallow-water 0.396), nx = 400.
#[test]
fn stoker_velocity_form_wrong_plateau() {
    let (hm_v, _, _, _) = stoker_states(1.0, 0.1, G, StokerSystem::VelocityForm);
    let (l1, l1v, plateau) = stoker_run(400, MomentumForm::Velocity);
    println!("stoker velocity form nx=400: plateau {plateau:.4} ((h,u) system {hm_v:.4}), L1 vs SWE {l1:.3e}, vs (h,u) system {l1v:.3e}");
    assert!((plateau - 0.447).abs() <= 0.005, "plateau {plateau}");
    assert!(
        l1 > 2.0 * l1v,
        "velocity form should be closer to the (h,u) system"
    );
}

/// Thacker's planar oscillation (a = 1, h0 = 0.1, σ = 0.5) on [−2, 2]², h_min = 1e-4,
/// N = 50/100/200 cells per side: L1 after one period must match or beat the independent
/// 2D implementation (0.110 / 0.055 / 0.0274 ×1.02), order > 0.85, volume exact to 1e-12.
#[test]
fn thacker_planar() {
    let limits = [0.110 * 1.02, 0.055 * 1.02, 0.0274 * 1.02];
    let errs = thacker_runs(low_order(), &[50, 100, 200], &limits);
    let o = orders(&errs);
    println!("thacker orders {o:?}");
    assert!(o.iter().all(|&v| v > 0.85), "orders {o:?}");
}

/// The flux-corrected scheme at three stages, Cr 1.0, e = 0.4, with the central
/// momentum form unless `base` says otherwise.
fn fct_three_stages() -> FluidParams<f64> {
    FluidParams {
        scheme: FluidScheme::Fct,
        stages: 3,
        courant: 1.0,
        lumping: 0.4,
        ..low_order()
    }
}

/// Thacker's planar oscillation with the flux-corrected scheme at three stages, Cr 1.0,
/// e = 0.4, central momentum, N = 50 / 100: L1 after one period at most a quarter of the
/// low-order thresholds of [`thacker_planar`] (0.110 / 0.055 × 1.02 / 4; measured
/// 2.360e-2 / 6.771e-3). Without the wetting rule of the correction (`fluid/fct.rs` (9))
/// it failed even the low-order thresholds: 0.207 at N = 50, in 895 steps against 135,
/// films stranded on the dry slope reaching 8 m/s.
#[test]
fn thacker_planar_fct_three_stages() {
    thacker_runs(
        fct_three_stages(),
        &[50, 100],
        &[0.110 * 1.02 / 4.0, 0.055 * 1.02 / 4.0],
    );
}

/// Thacker's planar oscillation with the flux-corrected scheme at three stages, Cr 1.0,
/// e = 0.4 and the donor momentum form (whose corrected volumes carry the donor's
/// low-order stage velocity), N = 50 / 100: L1 after one period at most the measured
/// 2.6046e-2 / 1.1932e-2 × 1.02 (the low-order threshold of [`thacker_planar`] is 0.110 /
/// 0.055), volume exact to 1e-12.
#[test]
fn thacker_planar_fct_three_stages_donor() {
    let fct3_donor = FluidParams {
        momentum: MomentumForm::ConservativeDonor,
        ..fct_three_stages()
    };
    thacker_runs(
        fct3_donor,
        &[50, 100],
        &[2.6046e-2 * 1.02, 1.1932e-2 * 1.02],
    );
}

/// Thacker runs (a = 1, h0 = 0.1, σ = 0.5, [−2, 2]², h_min = 1e-4) with the numerics of
/// `base` at the cells per side `ns`: asserts L1 after one period ≤ `limits` and the
/// volume to 1e-12; returns the L1s.
fn thacker_runs(base: FluidParams<f64>, ns: &[usize], limits: &[f64]) -> Vec<f64> {
    let (a, h0, sigma) = (1.0, 0.1, 0.5);
    let period = 2.0 * std::f64::consts::PI / thacker_omega(a, h0, G);
    let mut errs = Vec::new();
    for (k, &n) in ns.iter().enumerate() {
        let g = rect([-2.0, 2.0, -2.0, 2.0], n, n, Diagonal::Slash, [0; 4]);
        let zb: Vec<f64> = (0..g.nodes())
            .map(|i| thacker_bed(g.x[i], g.y[i], a, h0))
            .collect();
        let params = FluidParams::<f64> {
            h_min: 1e-4,
            ..base
        };
        let (l4, l1, mass, steps) = with_fluid(&g, &zb, params, |fl| {
            let (h, qx, qy) = fl.state_mut();
            for i in 0..h.len() {
                let (hh, u, v) = thacker(g.x[i], g.y[i], 0.0, a, h0, sigma, G);
                h[i] = hh;
                qx[i] = hh * u;
                qy[i] = hh * v;
            }
            let v0 = fl.volume();
            let f = Forcing::default();
            let (t4, s1) = run_to(fl, 0.0, period / 4.0, &f, |_, _| {}).unwrap();
            let l4 = rel_l1(fl, |x, y| thacker(x, y, t4, a, h0, sigma, G).0);
            let (t, s2) = run_to(fl, t4, period, &f, |_, _| {}).unwrap();
            let l1 = rel_l1(fl, |x, y| thacker(x, y, t, a, h0, sigma, G).0);
            (l4, l1, (fl.volume() - v0) / v0, s1 + s2)
        });
        println!("thacker N={n}: steps {steps}, L1(T/4) {l4:.4e}, L1(T) {l1:.4e} (limit {:.3e}), mass {mass:+.1e}", limits[k]);
        assert!(l1 <= limits[k], "Thacker N={n}: L1 {l1:e}");
        assert!(mass.abs() <= 1e-12);
        errs.push(l1);
    }
    errs
}

/// Lapidus viscosity (c = 1, off in thin elements) with e = 0.9 cuts the overshoot behind
/// the Stoker bore compared with e = 0.9 alone, at no loss of L1 against e = 0.8
/// (≤ 1.1 × the e = 0.8 L1), nx = 400 (the independent 1D implementation: overshoot
/// 0.25 → 0.093).
#[test]
fn stoker_lapidus_reduces_overshoot() {
    let (l1_08, _, _, over_08) = stoker_run_with(400, MomentumForm::Conservative, 0.8, 0.0);
    let (l1_09, _, _, over_09) = stoker_run_with(400, MomentumForm::Conservative, 0.9, 0.0);
    let (l1_lap, _, _, over_lap) = stoker_run_with(400, MomentumForm::Conservative, 0.9, 1.0);
    println!("stoker nx=400: e=0.8 L1 {l1_08:.4e} over {over_08:.3}; e=0.9 L1 {l1_09:.4e} over {over_09:.3}; e=0.9+Lapidus(1) L1 {l1_lap:.4e} over {over_lap:.3}");
    assert!(over_lap < over_09, "overshoot {over_lap} vs {over_09}");
    assert!(l1_lap <= 1.1 * l1_08, "L1 {l1_lap} vs {l1_08}");
}

/// The central form with the lumping's diffusion on u in compressive elements
/// (`MomentumForm::ConservativeCompression`) against the central form alone, nx = 200
/// and 400: on Ritter (a rarefaction and a dry-bed front, almost nowhere compressive) its
/// L1 stays within 1 % of the central form's (measured 7.832e-3 / 4.307e-3 against
/// 7.831e-3 / 4.309e-3), on Stoker (a bore) it is at most 0.95 of it (measured 9.602e-3 /
/// 4.999e-3 against 1.102e-2 / 5.735e-3, 0.87); volume exact to 1e-12 and the Stoker
/// plateau within 1 % of 0.3962 m.
#[test]
fn compression_form_on_ritter_and_stoker() {
    let (hm, _, _, _) = stoker_states(1.0, 0.1, G, StokerSystem::ShallowWater);
    for nx in [200usize, 400] {
        let (r_c, _, _, _) = ritter_run(nx, MomentumForm::Conservative);
        let (r_k, front, mass, _) = ritter_run(nx, MomentumForm::ConservativeCompression);
        let (s_c, _, _) = stoker_run(nx, MomentumForm::Conservative);
        let (s_k, _, plateau) = stoker_run(nx, MomentumForm::ConservativeCompression);
        println!("nx={nx}: Ritter L1 {r_k:.4e} (central {r_c:.4e}, front {front:+.4} m), Stoker L1 {s_k:.4e} (central {s_c:.4e}, plateau {plateau:.4})");
        assert!(mass.abs() <= 1e-12);
        assert!(r_k <= 1.01 * r_c, "Ritter nx={nx}: {r_k} vs {r_c}");
        assert!(s_k <= 0.95 * s_c, "Stoker nx={nx}: {s_k} vs {s_c}");
        assert!((plateau - hm).abs() <= 0.01 * hm);
    }
}

/// Thacker's planar oscillation with the graph momentum form, three stages, Cr 1.0,
/// e = 0.4, N = 50 / 100: L1 after one period at most a quarter of the low-order
/// thresholds of [`thacker_planar`] (0.110 / 0.055 × 1.02 / 4; measured 2.041e-2 /
/// 6.120e-3, order 1.7). Without the wetting rule of the correction (`fluid/fct.rs` (9))
/// it was 0.156 / 0.078.
#[test]
fn thacker_planar_fct_three_stages_graph() {
    let p = FluidParams {
        momentum: MomentumForm::ConservativeGraph,
        ..fct_three_stages()
    };
    thacker_runs(p, &[50, 100], &[0.110 * 1.02 / 4.0, 0.055 * 1.02 / 4.0]);
}

/// Thacker's planar oscillation in the donor form with the momentum correction (which
/// there adds back the central advection away from bores, `fluid/fct_momentum.rs` (12)),
/// three stages, Cr 1.0, e = 0.4, N = 50 / 100: L1 after one period at most the measured
/// 2.4878e-2 / 1.1419e-2 × 1.02 (the donor form without the correction 2.6046e-2 /
/// 1.1932e-2), volume exact to 1e-12.
#[test]
fn thacker_planar_fct_three_stages_donor_momentum() {
    let p = FluidParams {
        momentum: MomentumForm::ConservativeDonor,
        fct_momentum: true,
        ..fct_three_stages()
    };
    thacker_runs(p, &[50, 100], &[2.4878e-2 * 1.02, 1.1419e-2 * 1.02]);
}
