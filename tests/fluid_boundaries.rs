//! Fluid verification, kind **open boundaries**: steady frictionless flow over a bump
//! (Delestre et al. 2013, SWASHES: channel 25 m, z_b = 0.2 − 0.05 (x − 10)² on
//! 8 < x < 12) driven by the characteristic discharge inflow and a physically appropriate
//! outflow, never the exact depth except where the benchmark's downstream condition is a
//! given depth:
//!
//! | case | q, m²/s | inflow | outflow |
//! |---|---|---|---|
//! | subcritical | 4.42 | discharge | stage, h = 2 m (given) |
//! | transcritical, no jump | 1.53 | discharge | critical outflow (transmissive when supercritical) |
//! | transcritical, jump | 0.18 | discharge | stage, h = 0.33 m (given) |
//!
//! on a strip one cell wide (free-slip walls at the sides, alternating diagonals), from
//! still water at the downstream level, run to a steady state (residual
//! max_i |ΔH_i| / Δt over the last second, stated per test). Exact solution:
//! `debrisflow_suite::bump` (Bernoulli + mass, Rankine–Hugoniot for the jump).
//!
//! Norms: relative L1 of the depth Σ M_L |H − H_ex| / Σ M_L H_ex and of the unit
//! discharge Σ M_L |q_x − q| / (q Σ M_L). Thresholds per test (observed order
//! `e(n)/e(4n) ≤ 0.5` at the least, and the absolute L1 at the finest mesh).

// Tests index node arrays of the mesh and the fluid by the same node number.
#![allow(clippy::needless_range_loop)]

use debrisflow_kernel::fluid::{BoundaryKind, FluidParams, Forcing};
use debrisflow_suite::bump::{bump_bed, BumpCase};
use debrisflow_suite::grid::{rect, Diagonal};
use debrisflow_suite::run::{orders, rel_l1, run_to, with_fluid};

const G: f64 = 9.81;

/// One steady bump run at `nx` cells to `t_end`, s: `(L1 of H, L1 of q, residual m/s)`.
fn bump_run(case: BumpCase, nx: usize, t_end: f64) -> (f64, f64, f64) {
    let dy = 25.0 / nx as f64;
    let g = rect(
        [0.0, 25.0, 0.0, dy],
        nx,
        1,
        Diagonal::Alternating,
        [1, 2, 0, 0],
    );
    let zb: Vec<f64> = g.x.iter().map(|&x| bump_bed(x)).collect();
    let mut params = FluidParams::<f64> {
        gravity: G,
        h_min: 1e-4,
        courant: std::env::var("CR")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(1.0),
        lapidus: std::env::var("LAP")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(0.0),
        momentum: if std::env::var("DONOR").is_ok() {
            debrisflow_kernel::fluid::MomentumForm::ConservativeDonor
        } else {
            debrisflow_kernel::fluid::MomentumForm::Conservative
        },
        rheology: None,
        ..FluidParams::default()
    };
    params.boundary[0] = BoundaryKind::Wall { slip: 1.0 };
    params.boundary[1] = BoundaryKind::Inflow {
        supercritical_depth_m: 0.0,
    };
    params.boundary[2] = match case.h_out() {
        Some(_) => BoundaryKind::Stage,
        None => BoundaryKind::OutflowCritical,
    };
    let q = case.q();
    let mut f = Forcing::default();
    f.discharge_m3s[1] = q * dy;
    f.stage_m[2] = case.h_out().unwrap_or(0.0);
    // Still water at the downstream level (the transcritical case: 0.5 m).
    let level = case.h_out().unwrap_or(0.5);
    with_fluid(&g, &zb, params, |fl| {
        let (h, _, _) = fl.state_mut();
        for i in 0..h.len() {
            h[i] = (level - zb[i]).max(0.0);
        }
        run_to(fl, 0.0, t_end - 1.0, &f, |_, _| {}).expect("run");
        let before = fl.depth().to_vec();
        run_to(fl, t_end - 1.0, t_end, &f, |_, _| {}).expect("run");
        let res = fl
            .depth()
            .iter()
            .zip(&before)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        if std::env::var("DUMP").is_ok() {
            let m = fl.mesh();
            for i in (0..m.nodes()).step_by(2) {
                println!(
                    "x {:.3} h {:.5} ex {:.5} q {:.5} qy {:.2e}",
                    m.x()[i],
                    fl.depth()[i],
                    case.depth(m.x()[i], G),
                    fl.qx()[i],
                    fl.qy()[i]
                );
            }
        }
        if std::env::var("DUMP").is_ok() {
            let mut worst = (0, 0.0);
            for i in 0..before.len() {
                let d = (fl.depth()[i] - before[i]).abs();
                if d > worst.1 {
                    worst = (i, d);
                }
            }
            println!("worst residual at x {}", fl.mesh().x()[worst.0]);
        }
        let eh = rel_l1(fl, |x, _| case.depth(x, G));
        let ml = fl.mesh().lumped_area();
        let (mut num, mut den) = (0.0, 0.0);
        for i in 0..ml.len() {
            num += ml[i] * (fl.qx()[i] - q).abs();
            den += ml[i] * q;
        }
        (eh, num / den, res)
    })
}

fn convergence(case: BumpCase, cells: &[usize], t_end: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (mut eh, mut eq, mut res) = (Vec::new(), Vec::new(), Vec::new());
    for &nx in cells {
        let (a, b, r) = bump_run(case, nx, t_end);
        println!("{case:?} nx {nx}: L1(H) {a:.3e} L1(q) {b:.3e} residual {r:.2e} m/s");
        eh.push(a);
        eq.push(b);
        res.push(r);
    }
    println!("{case:?} orders H {:?} q {:?}", orders(&eh), orders(&eq));
    (eh, eq, res)
}

#[test]
fn bump_probe() {
    let t = std::env::var("T")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(100.0);
    let only = std::env::var("CASE").unwrap_or_default();
    let cells: Vec<usize> = std::env::var("NX")
        .ok()
        .map(|s| s.split(',').map(|v| v.parse().unwrap()).collect())
        .unwrap_or(vec![100, 200, 400]);
    for case in [
        BumpCase::Subcritical,
        BumpCase::Transcritical,
        BumpCase::Jump,
    ] {
        if only.is_empty() || format!("{case:?}") == only {
            convergence(case, &cells, t);
        }
    }
    println!("jump at {:?}", BumpCase::Jump.jump_x(G));
}
