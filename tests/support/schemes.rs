//! Runs shared by the tests that compare a high-order scheme with the low-order one
//! (`tests/fluid_high_order.rs`, `tests/fluid_fct.rs`, `tests/fluid_fct_momentum.rs`): the
//! Ritter dam break, the smooth wave and the Stoker bore on the same strips, with the
//! scheme as a parameter, and the two exactness checks every scheme must pass with its
//! own numerics: the lake at rest with an emerged island and the arrested Bingham deposit.

// Node arrays of the mesh and the fluid are indexed by the same node number.
#![allow(clippy::needless_range_loop)]

use crate::exact::{bingham_flat, ritter, stoker, stoker_states, StokerSystem};
use crate::grid::{rect, strip, Diagonal};
use crate::run::{rel_l1, run_to, with_fluid};
use debrisflow_kernel::fluid::{FluidParams, FluidScheme, Forcing, MomentumForm};
use debrisflow_kernel::rheology::Rheology;
use debrisflow_kernel::Real;

const G: f64 = 9.81;

/// One Ritter run's results.
#[derive(Debug, Clone, Copy)]
pub struct RitterRun {
    /// Relative L1 of the depth over all nodes.
    pub l1: f64,
    /// Relative L1 over the smooth part of the rarefaction.
    pub l1_smooth: f64,
    /// Relative volume change.
    pub mass: f64,
    /// Smallest depth seen at the end of any step, m.
    pub min_depth: f64,
}

/// Ritter dry-bed dam break on a strip [0, 1] × [0, 4/nx] (4 cells across), h_l = 1 m,
/// x0 = 0.5, t = 0.05 s, h_min = 1e-3, in precision `R`. The smooth part is the
/// rarefaction from 10 % of its length past its head (x0 − c0 t) to 20 % short of the
/// front (x0 + 2 c0 t).
pub fn ritter_run<R: Real>(
    nx: usize,
    scheme: FluidScheme,
    form: MomentumForm,
    cr: f64,
) -> RitterRun {
    let params = FluidParams::<R> {
        h_min: R::from_f64(1e-3),
        momentum: form,
        scheme,
        courant: R::from_f64(cr),
        ..FluidParams::default()
    };
    ritter_run_with(nx, params)
}

/// [`ritter_run`] with the fluid parameters `params` (h_min 1e-3 m expected).
pub fn ritter_run_with<R: Real>(nx: usize, params: FluidParams<R>) -> RitterRun {
    let g = strip(nx);
    let zb = vec![0.0; g.nodes()];
    with_fluid(&g, &zb, params, |fl| {
        let (h, _, _) = fl.state_mut();
        for i in 0..h.len() {
            // The nodes on the dam line at the mean depth: the lumped volume is exact.
            let x = g.x[i];
            let d = if (x - 0.5).abs() < 1e-9 {
                0.5
            } else if x < 0.5 {
                1.0
            } else {
                0.0
            };
            h[i] = R::from_f64(d);
        }
        let v0 = fl.volume();
        let mut min_depth = f64::MAX;
        let (t, _) = run_to(fl, 0.0, 0.05, &Forcing::default(), |_, l| {
            min_depth = min_depth.min(l.min_depth_m);
        })
        .unwrap();
        let c0 = G.sqrt();
        let (head, front) = (0.5 - c0 * t, 0.5 + 2.0 * c0 * t);
        let (lo, hi) = (head + 0.1 * (front - head), front - 0.2 * (front - head));
        let m = fl.mesh();
        let (ml, h) = (m.lumped_area(), fl.depth());
        let (mut num, mut den, mut num_s, mut den_s) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..h.len() {
            let x = g.x[i];
            let he = ritter(x, t, 1.0, 0.5, G).0;
            let w = ml[i].to_f64();
            let e = w * (h[i].to_f64() - he).abs();
            num += e;
            den += w * he;
            if x >= lo && x <= hi {
                num_s += e;
                den_s += w * he;
            }
        }
        RitterRun {
            l1: num / den,
            l1_smooth: num_s / den_s,
            mass: (fl.volume() - v0) / v0,
            min_depth,
        }
    })
}

/// A smooth wave on a strip [0, 1] × [0, 4/nx]: η = 1 + 0.1 exp(−((x − 0.5)/0.08)²) at
/// rest, t = 0.08 s; the depth along the strip's y = 0 line (nx + 1 values).
pub fn hump_run(nx: usize, scheme: FluidScheme, form: MomentumForm, cr: f64) -> Vec<f64> {
    let params = FluidParams::<f64> {
        h_min: 1e-3,
        momentum: form,
        scheme,
        courant: cr,
        ..FluidParams::default()
    };
    hump_run_with(nx, params)
}

/// [`hump_run`] with the fluid parameters `params`.
pub fn hump_run_with(nx: usize, params: FluidParams<f64>) -> Vec<f64> {
    let g = strip(nx);
    let zb = vec![0.0; g.nodes()];
    with_fluid(&g, &zb, params, |fl| {
        let (h, _, _) = fl.state_mut();
        for i in 0..h.len() {
            let s = (g.x[i] - 0.5) / 0.08;
            h[i] = 1.0 + 0.1 * (-s * s).exp();
        }
        run_to(fl, 0.0, 0.08, &Forcing::default(), |_, _| {}).unwrap();
        let mut line = vec![0.0; nx + 1];
        for i in 0..g.nodes() {
            if g.y[i] == 0.0 {
                line[(g.x[i] * nx as f64).round() as usize] = fl.depth()[i];
            }
        }
        line
    })
}

/// Mean |H − H_ref| along the strip's y = 0 line of [`hump_run`] at `nx` against the
/// nested nodes of `fine` (nx = 1600).
pub fn hump_error(nx: usize, scheme: FluidScheme, fine: &[f64]) -> f64 {
    let l = hump_run(nx, scheme, MomentumForm::Conservative, 0.5);
    line_error(&l, fine)
}

/// Mean |H − H_ref| of a [`hump_run`] line against the nested nodes of `fine` (nx = 1600).
pub fn line_error(l: &[f64], fine: &[f64]) -> f64 {
    let nx = l.len() - 1;
    let k = 1600 / nx;
    (0..=nx).map(|i| (l[i] - fine[i * k]).abs()).sum::<f64>() / nx as f64
}

/// Bed of the lake-at-rest tests: a submerged bump and an emerged island on the unit
/// square, m.
pub fn lake_bed(x: f64, y: f64) -> f64 {
    0.3 * (-((x - 0.3).powi(2) + (y - 0.3).powi(2)) / 0.01).exp()
        + 0.8 * (-((x - 0.65).powi(2) + (y - 0.6).powi(2)) / 0.02).exp()
}

/// Stoker wet-bed dam break (h_r/h_l = 0.1, t = 0.1 s) on the Ritter strip, conservative
/// momentum, scheme `scheme`: (L1, plateau depth m, overshoot behind the shock as a
/// fraction of the jump).
pub fn stoker_run(nx: usize, scheme: FluidScheme) -> (f64, f64, f64) {
    let params = FluidParams::<f64> {
        h_min: 1e-3,
        scheme,
        ..FluidParams::default()
    };
    stoker_run_with(nx, params)
}

/// [`stoker_run`] with the fluid parameters `params`.
pub fn stoker_run_with(nx: usize, params: FluidParams<f64>) -> (f64, f64, f64) {
    let g = strip(nx);
    let zb = vec![0.0; g.nodes()];
    with_fluid(&g, &zb, params, |fl| {
        let (h, _, _) = fl.state_mut();
        for i in 0..h.len() {
            h[i] = if g.x[i] <= 0.5 { 1.0 } else { 0.1 };
        }
        let (t, _) = run_to(fl, 0.0, 0.1, &Forcing::default(), |_, _| {}).unwrap();
        let sys = StokerSystem::ShallowWater;
        let l1 = rel_l1(fl, |x, _| stoker(x, t, 1.0, 0.1, 0.5, G, sys).0);
        let (_, _, s, cm) = stoker_states(1.0, 0.1, G, sys);
        let (xb, xc) = (0.5 + (2.0 * G.sqrt() - 3.0 * cm) * t, 0.5 + s * t);
        let mut v: Vec<f64> = (0..g.nodes())
            .filter(|&i| g.x[i] > xb + 0.3 * (xc - xb) && g.x[i] < xb + 0.7 * (xc - xb))
            .map(|i| fl.depth()[i])
            .collect();
        v.sort_by(|a, b| a.total_cmp(b));
        let plateau = v[v.len() / 2];
        let hmax = (0..g.nodes())
            .filter(|&i| g.x[i] > xb + 0.3 * (xc - xb))
            .map(|i| fl.depth()[i])
            .fold(0.0, f64::max);
        (l1, plateau, (hmax - plateau) / (plateau - 0.1))
    })
}

/// How [`lake_at_rest_island`] takes its 300 steps.
#[derive(Clone, Copy)]
pub enum Stepping {
    /// `step` at `stable_dt`.
    StableDt,
    /// `advance` towards a target a second away (one step each, its Courant check).
    Advance,
}

/// The lake at rest over the bump and the emerged island (η0 = 0.5 m, 30 × 30 cells) with
/// `base` and each q form: after 300 steps |u| ≤ 1e-12 m/s, |η − η0| ≤ 1e-12 m at the wet
/// nodes and H ≤ 1e-12 m at the dry ones.
pub fn lake_at_rest_island(base: FluidParams<f64>, stepping: Stepping, label: &str) {
    let forms = [MomentumForm::Conservative, MomentumForm::ConservativeDonor];
    lake_at_rest_island_with(base, stepping, label, &forms);
}

/// [`lake_at_rest_island`] with the momentum forms `forms`.
pub fn lake_at_rest_island_with(
    base: FluidParams<f64>,
    stepping: Stepping,
    label: &str,
    forms: &[MomentumForm],
) {
    for &form in forms {
        let g = rect([0.0, 1.0, 0.0, 1.0], 30, 30, Diagonal::Slash, [0; 4]);
        let zb: Vec<f64> = (0..g.nodes()).map(|i| lake_bed(g.x[i], g.y[i])).collect();
        let eta0 = 0.5;
        let params = FluidParams {
            momentum: form,
            ..base
        };
        with_fluid(&g, &zb, params, |fl| {
            let (h, _, _) = fl.state_mut();
            for i in 0..h.len() {
                h[i] = (eta0 - zb[i]).max(0.0);
            }
            let h0: Vec<f64> = fl.depth().to_vec();
            let dry = h0.iter().filter(|&&v| v <= 0.0).count();
            assert!(dry > 20, "island must emerge ({dry} dry nodes)");
            let f = Forcing::default();
            let (mut t, mut umax) = (0.0, 0.0f64);
            for _ in 0..300 {
                let l = match stepping {
                    Stepping::StableDt => {
                        let dt = fl.stable_dt();
                        fl.step(t, dt, &f).unwrap()
                    }
                    Stepping::Advance => fl.advance(t, t + 1.0, &f).unwrap(),
                };
                t += l.dt_s;
                umax = umax.max(l.max_speed_ms);
            }
            let (mut deta, mut ddry) = (0.0f64, 0.0f64);
            for i in 0..h0.len() {
                let hn = fl.depth()[i];
                if h0[i] > 0.0 {
                    deta = deta.max((zb[i] + hn - eta0).abs());
                } else {
                    ddry = ddry.max(hn.abs());
                }
            }
            println!("lake {label} {form:?}: dry nodes {dry}, max|u| {umax:.3e}, max|deta| {deta:.3e}, max dry H {ddry:.3e}");
            assert!(umax <= 1e-12, "max |u| = {umax:e}");
            assert!(deta <= 1e-12, "max |eta - eta0| = {deta:e}");
            assert!(ddry <= 1e-12, "dry node depth = {ddry:e}");
        });
    }
}

/// The arrested Bingham deposit (nx = 100, h_min 0.1 mm) run for 2 s with `base`'s
/// numerics: max |u| and max |ΔH| exactly 0.
pub fn arrested_profile(base: FluidParams<f64>, label: &str) {
    let (rho, k, nu, nx) = (1410.0, 0.005, 0.01, 100usize);
    let xf = (3.0 * 0.1 * 0.2 / (2.0 * (2.0f64 * k).sqrt())).powf(2.0 / 3.0);
    let g = rect(
        [0.0, 0.6, 0.0, 0.6 * 4.0 / nx as f64],
        nx,
        4,
        Diagonal::Alternating,
        [0; 4],
    );
    let zb = vec![0.0; g.nodes()];
    let params = FluidParams {
        h_min: 1e-4,
        rheology: Some(Rheology::bingham(rho, nu * rho, 1.05 * k * rho * G, 0.0)),
        ..base
    };
    with_fluid(&g, &zb, params, |fl| {
        let (hh, _, _) = fl.state_mut();
        for i in 0..hh.len() {
            hh[i] = bingham_flat(g.x[i], xf, k);
        }
        let h0 = fl.depth().to_vec();
        let mut umax = 0.0f64;
        run_to(fl, 0.0, 2.0, &Forcing::default(), |_, l| {
            umax = umax.max(l.max_speed_ms);
        })
        .unwrap();
        let dh = h0
            .iter()
            .zip(fl.depth())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        println!("arrested profile, {label}: max|u| {umax:.3e}, max|dH| {dh:.3e}");
        assert_eq!(umax, 0.0);
        assert_eq!(dh, 0.0);
    });
}

/// Ritter (nx = 100) in f32 with `scheme`: finite, H ≥ 0, volume to f32 round-off
/// (≤ 2e-6 relative) and the f64 accuracy (L1 within 5 %).
pub fn ritter_f32_as_f64(scheme: FluidScheme, label: &str) {
    let r32 = ritter_run::<f32>(100, scheme, MomentumForm::Conservative, 0.5);
    let r64 = ritter_run::<f64>(100, scheme, MomentumForm::Conservative, 0.5);
    println!("ritter {label} f32 {r32:?}, f64 {r64:?}");
    assert!(r32.l1.is_finite() && r32.min_depth >= 0.0);
    assert!(r32.mass.abs() <= 2e-6, "volume change {:e}", r32.mass);
    assert!(
        (r32.l1 / r64.l1 - 1.0).abs() <= 0.05,
        "f32 {:e}, f64 {:e}",
        r32.l1,
        r64.l1
    );
}

/// Stoker (h_r/h_l = 0.1) on the Ritter strip to 0.1 s with `params`: (min H, max H,
/// min u, max u) over every node (u over the nodes deeper than 1 cm) and step.
pub fn stoker_extremes(nx: usize, params: FluidParams<f64>) -> (f64, f64, f64, f64) {
    let g = strip(nx);
    let zb = vec![0.0; g.nodes()];
    with_fluid(&g, &zb, params, |fl| {
        let (h, _, _) = fl.state_mut();
        for i in 0..h.len() {
            h[i] = if g.x[i] <= 0.5 { 1.0 } else { 0.1 };
        }
        let (mut lo, mut hi, mut ulo, mut uhi) = (f64::MAX, 0.0f64, f64::MAX, f64::MIN);
        run_to(fl, 0.0, 0.1, &Forcing::default(), |fl, _| {
            for (i, &v) in fl.depth().iter().enumerate() {
                lo = lo.min(v);
                hi = hi.max(v);
                if v > 1e-2 {
                    let u = fl.qx()[i] / v;
                    ulo = ulo.min(u);
                    uhi = uhi.max(u);
                }
            }
        })
        .unwrap();
        (lo, hi, ulo, uhi)
    })
}

/// Ritter on the strip started from the exact solution at `t0` (no discontinuity but the
/// dry front, and the kink at the head) to t = 0.05 s: (L1, L1 smooth part).
pub fn ritter_from(nx: usize, t0: f64, params: FluidParams<f64>) -> (f64, f64) {
    let g = strip(nx);
    let zb = vec![0.0; g.nodes()];
    with_fluid(&g, &zb, params, |fl| {
        let (h, qx, _) = fl.state_mut();
        for i in 0..h.len() {
            let (he, ue) = ritter(g.x[i], t0, 1.0, 0.5, G);
            h[i] = he;
            qx[i] = he * ue;
        }
        let (t, _) = run_to(fl, t0, 0.05, &Forcing::default(), |_, _| {}).unwrap();
        let c0 = G.sqrt();
        let (head, front) = (0.5 - c0 * t, 0.5 + 2.0 * c0 * t);
        let (lo, hi) = (head + 0.1 * (front - head), front - 0.2 * (front - head));
        let ml = fl.mesh().lumped_area().to_vec();
        let (mut num, mut den, mut num_s, mut den_s) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..g.nodes() {
            let he = ritter(g.x[i], t, 1.0, 0.5, G).0;
            let e = ml[i] * (fl.depth()[i] - he).abs();
            num += e;
            den += ml[i] * he;
            if g.x[i] >= lo && g.x[i] <= hi {
                num_s += e;
                den_s += ml[i] * he;
            }
        }
        (num / den, num_s / den_s)
    })
}
