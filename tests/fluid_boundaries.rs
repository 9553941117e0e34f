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
//! | subcritical (`rating_outflow_bump_converges`) | 4.42 | discharge | rating curve (weir law, not containing 2 m) |
//! | transcritical, jump (same test) | 0.18 | discharge | rating curve (weir law, not containing 0.33 m) |
//!
//! on a strip one cell wide (free-slip walls at the sides, alternating diagonals), from
//! still water at the downstream level (0.5 m in the transcritical case), frictionless
//! (`rheology: None`), e = 0.8, Cr = 1, conservative momentum with Lapidus c = 0.5
//! (without it the frictionless steady state keeps a node-to-node mode of q_x in the
//! supercritical reach: L1(q) 0.26 at every mesh), run to a steady state at 200 s (past the t ≈ 154 s at which the critical-velocity
//! inflow crashed in the jump case at 400 cells; at 100 s the subcritical case still
//! carries a transient of L1(H) ≈ 4e-4). Exact solution: `debrisflow_suite::bump` (Bernoulli + mass,
//! Rankine–Hugoniot for the jump, at x = 11.666 m).
//!
//! Norms: relative L1 of the depth Σ M_L |H − H_ex| / Σ M_L H_ex and of the unit
//! discharge Σ M_L |q_x − q| / (q Σ M_L); the steady residual is
//! Σ M_L |H(T) − H(T − 1 s)| / (Σ M_L H · 1 s). Thresholds per test: the observed order
//! e(n)/e(4n) ≤ 0.5 at the least, and the absolute L1 at the finest mesh.
//!
//! `bump_benchmarks` runs 50/100/200 cells (CI); `bump_benchmarks_400` (ignored, run with
//! `--ignored`) runs 100/200/400 with thresholds of their own.

// Tests index node arrays of the mesh and the fluid by the same node number.
#![allow(clippy::needless_range_loop)]

use debrisflow_kernel::fluid::{
    BoundaryKind, FluidParams, FluidScheme, Forcing, MomentumForm, RatingCurve,
};
use debrisflow_suite::bump::{bump_bed, BumpCase};
use debrisflow_suite::grid::{rect, Diagonal};
use debrisflow_suite::run::{orders, rel_l1, run_to, with_fluid};

const G: f64 = 9.81;

/// Lapidus coefficient of the runs (see the module doc).
const LAPIDUS: f64 = 0.5;
/// Courant number of the runs.
const COURANT: f64 = 1.0;

/// What one steady bump run measured.
#[derive(Copy, Clone, Debug)]
struct BumpErrors {
    /// Relative L1 of H.
    h: f64,
    /// Relative L1 of q_x.
    q: f64,
    /// Steady residual, 1/s (see the module doc).
    residual: f64,
}

/// The end time of a case's run, s.
fn t_end(_case: BumpCase) -> f64 {
    200.0
}

/// The numerics of the runs: the low-order scheme's (see the module doc).
fn low_order() -> FluidParams<f64> {
    FluidParams {
        courant: COURANT,
        lapidus: LAPIDUS,
        ..FluidParams::default()
    }
}

/// The flux-corrected scheme at three stages, Cr 1, e = 0.4, with the graph momentum
/// form, whose viscosity on the velocity at bores stands in for Lapidus (0 here).
fn fct_graph() -> FluidParams<f64> {
    FluidParams {
        scheme: FluidScheme::Fct,
        stages: 3,
        courant: 1.0,
        lumping: 0.4,
        momentum: MomentumForm::ConservativeGraph,
        ..FluidParams::default()
    }
}

/// One steady bump run at `nx` cells with the numerics (scheme, stages, Courant number,
/// lumping, Lapidus, momentum form) of `numerics`.
fn bump_run_with(case: BumpCase, nx: usize, numerics: FluidParams<f64>) -> BumpErrors {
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
        rheology: None,
        ..numerics
    };
    params.boundary[0] = BoundaryKind::Wall { friction: 0.0 };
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
    let level = case.h_out().unwrap_or(0.5);
    let t_end = t_end(case);
    with_fluid(&g, &zb, params, |fl| {
        let (h, _, _) = fl.state_mut();
        for i in 0..h.len() {
            h[i] = (level - zb[i]).max(0.0);
        }
        run_to(fl, 0.0, t_end - 1.0, &f, |_, _| {}).expect("run");
        let before = fl.depth().to_vec();
        run_to(fl, t_end - 1.0, t_end, &f, |_, _| {}).expect("run");
        let ml = fl.mesh().lumped_area();
        let (mut dh, mut vol, mut dq, mut area) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..ml.len() {
            dh += ml[i] * (fl.depth()[i] - before[i]).abs();
            vol += ml[i] * fl.depth()[i];
            dq += ml[i] * (fl.qx()[i] - q).abs();
            area += ml[i];
        }
        BumpErrors {
            h: rel_l1(fl, |x, _| case.depth(x, G)),
            q: dq / (q * area),
            residual: dh / vol,
        }
    })
}

/// Runs `case` at `cells` and checks: residual ≤ `max_residual`, e(n)/e(4n) ≤ 0.5 for H
/// and q between the coarsest and the finest mesh, and the finest L1 of H and q below
/// `limits`.
fn check(case: BumpCase, cells: [usize; 3], max_residual: f64, limits: [f64; 2]) {
    check_with(case, cells, max_residual, limits, low_order());
}

/// [`check`] with the numerics of `numerics`.
fn check_with(
    case: BumpCase,
    cells: [usize; 3],
    max_residual: f64,
    limits: [f64; 2],
    numerics: FluidParams<f64>,
) {
    let runs: Vec<BumpErrors> = cells
        .iter()
        .map(|&nx| bump_run_with(case, nx, numerics))
        .collect();
    for (nx, e) in cells.iter().zip(&runs) {
        println!(
            "{case:?} nx {nx}: L1(H) {:.3e} L1(q) {:.3e} residual {:.2e} 1/s",
            e.h, e.q, e.residual
        );
    }
    let eh: Vec<f64> = runs.iter().map(|e| e.h).collect();
    let eq: Vec<f64> = runs.iter().map(|e| e.q).collect();
    println!("{case:?} orders H {:?} q {:?}", orders(&eh), orders(&eq));
    for (nx, e) in cells.iter().zip(&runs) {
        assert!(
            e.residual <= max_residual,
            "{case:?} nx {nx}: not steady, residual {:e}",
            e.residual
        );
    }
    assert!(
        eh[2] <= 0.5 * eh[0],
        "{case:?}: L1(H) {eh:?} below first order"
    );
    assert!(
        eq[2] <= 0.5 * eq[0],
        "{case:?}: L1(q) {eq:?} below first order"
    );
    assert!(
        eh[2] <= limits[0],
        "{case:?}: L1(H) {} > {}",
        eh[2],
        limits[0]
    );
    assert!(
        eq[2] <= limits[1],
        "{case:?}: L1(q) {} > {}",
        eq[2],
        limits[1]
    );
}

/// The exact jump position of the helper is the benchmark's, x = 11.666 m (Delestre et al.
/// 2013 give 11.665 m), to 1e-3 m.
#[test]
fn bump_exact_jump_position() {
    let x = BumpCase::Jump.jump_x(G).unwrap_or(0.0);
    println!("jump at x = {x:.5} m");
    assert!((x - 11.6656).abs() < 1e-3, "jump at {x}");
}

/// CI resolutions 50/100/200 (thresholds: the constants below).
#[test]
fn bump_benchmarks() {
    check(BumpCase::Subcritical, [50, 100, 200], RES_CI, SUB_CI);
    check(BumpCase::Transcritical, [50, 100, 200], RES_CI, TRANS_CI);
    check(BumpCase::Jump, [50, 100, 200], RES_CI, JUMP_CI);
}

/// The three benchmarks with the flux-corrected scheme of [`fct_graph`] (three stages,
/// Cr 1, e = 0.4, graph momentum form, no Lapidus) at 50/100/200 cells, against the same
/// thresholds as the low-order scheme. Measured L1(H), L1(q) at 200 cells: 4.05e-5,
/// 1.21e-4 subcritical (order of both 2.2); 5.96e-4, 3.63e-3 transcritical; 2.16e-3,
/// 6.15e-3 jump. With Lapidus c = 0.5 on top, as the low-order runs have it, the
/// subcritical L1(q) is 1.87e-4, above its threshold.
#[test]
fn bump_benchmarks_fct_graph() {
    for (case, limits) in [
        (BumpCase::Subcritical, SUB_CI),
        (BumpCase::Transcritical, TRANS_CI),
        (BumpCase::Jump, JUMP_CI),
    ] {
        check_with(case, [50, 100, 200], RES_CI, limits, fct_graph());
    }
}

/// The finer resolutions 100/200/400 (about a minute in the test profile), with the
/// low-order numerics and with those of [`fct_graph`].
#[test]
#[ignore]
fn bump_benchmarks_400() {
    check(BumpCase::Subcritical, [100, 200, 400], RES_400, SUB_400);
    check(BumpCase::Transcritical, [100, 200, 400], RES_400, TRANS_400);
    check(BumpCase::Jump, [100, 200, 400], RES_400, JUMP_400);
    for (case, limits) in [
        (BumpCase::Subcritical, SUB_400),
        (BumpCase::Transcritical, TRANS_400),
        (BumpCase::Jump, JUMP_400),
    ] {
        check_with(case, [100, 200, 400], RES_400, limits, fct_graph());
    }
}

// Thresholds: the measured values ×1.3, rounded up, when they were set; measured again
// at 200 s in the test profile with the current scheme (the limiter scaling an open
// boundary's momentum once), all below them. CI, L1(H), L1(q) at 200 cells: 7.06e-5,
// 1.27e-4 subcritical; 3.76e-3, 1.71e-3 transcritical; 3.80e-3, 9.71e-3 jump; largest
// residual 6.8e-4 1/s (jump, 50 cells). 400 cells: 3.15e-5, 5.36e-5 / 1.74e-3, 9.55e-4 /
// 1.78e-3, 5.12e-3; largest residual 1.6e-4 1/s (transcritical, 100 cells).
/// Largest steady residual at 50/100/200 cells, 1/s.
const RES_CI: f64 = 1e-3;
/// Subcritical L1 of H and q at 200 cells.
const SUB_CI: [f64; 2] = [9.2e-5, 1.7e-4];
/// Transcritical L1 of H and q at 200 cells.
const TRANS_CI: [f64; 2] = [5.3e-3, 5.9e-3];
/// Jump L1 of H and q at 200 cells.
const JUMP_CI: [f64; 2] = [5.0e-3, 1.3e-2];
/// Largest steady residual at 100/200/400 cells, 1/s.
const RES_400: f64 = 2.5e-4;
/// Subcritical L1 of H and q at 400 cells.
const SUB_400: [f64; 2] = [4.1e-5, 7.0e-5];
/// Transcritical L1 of H and q at 400 cells.
const TRANS_400: [f64; 2] = [2.5e-3, 3.6e-3];
/// Jump L1 of H and q at 400 cells.
const JUMP_400: [f64; 2] = [2.4e-3, 6.7e-3];

/// A stage of 0.1 m over a dry flat strip (20 cells, 4 m): the first step is CFL-sized
/// (the stage's entry speed bounds it), the run of 2 s does not fail, the volume balance
/// V(t) − Σ in + Σ out holds to 1e-12 of the volume entered at every step, and water
/// has entered and moved off the boundary.
#[test]
fn stage_fills_a_dry_strip() {
    let g = rect(
        [0.0, 4.0, 0.0, 0.2],
        20,
        1,
        Diagonal::Alternating,
        [1, 2, 0, 0],
    );
    let zb = vec![0.0; g.nodes()];
    let mut params = FluidParams::<f64> {
        gravity: G,
        h_min: 1e-4,
        rheology: None,
        ..FluidParams::default()
    };
    params.boundary[1] = BoundaryKind::Stage;
    params.boundary[2] = BoundaryKind::OutflowCritical;
    let mut f = Forcing::default();
    f.stage_m[1] = 0.1;
    with_fluid(&g, &zb, params, |fl| {
        let (mut vin, mut vout, mut worst, mut first) = (0.0, 0.0, 0.0f64, None);
        run_to(fl, 0.0, 2.0, &f, |fl, l| {
            first.get_or_insert(l.dt_s);
            vin += l.volume_in_m3.iter().sum::<f64>();
            vout += l.volume_out_m3.iter().sum::<f64>();
            worst = worst.max((fl.volume() - vin + vout).abs());
        })
        .expect("run");
        let wet = fl.depth().iter().filter(|&&h| h > 1e-3).count();
        println!("stage into dry: first dt {first:?} s, in {vin:.4e} m3, imbalance {worst:.2e}, {wet} wet nodes");
        assert!(first.unwrap_or(1.0) < 0.1, "first step {first:?}");
        assert!(worst <= 1e-12 * vin, "imbalance {worst:e}");
        assert!(vin > 0.0 && wet > 4, "in {vin}, {wet} wet nodes");
    });
}

/// A rating curve of the weir law q = C h^{3/2} through a benchmark's downstream state
/// (h_out, q): C = q / h_out^{3/2}, tabulated at `depths` (which do not include h_out),
/// linear between them.
fn weir_points(q: f64, h_out: f64, depths: &[f64]) -> Vec<[f64; 2]> {
    let c = q / (h_out * h_out.sqrt());
    depths.iter().map(|&h| [h, c * h * h.sqrt()]).collect()
}

/// The depth at which the piecewise-linear rating curve `pts` lets out q m²/s, m: the
/// root of q_r(h) = q (bisection on the curve as the kernel interpolates it).
fn rating_depth_of(pts: &[[f64; 2]], q: f64) -> f64 {
    let qr = |h: f64| {
        let k = pts.iter().position(|p| p[0] > h).unwrap_or(pts.len() - 1);
        let (a, b) = (pts[k - 1], pts[k]);
        a[1] + (h - a[0]) / (b[0] - a[0]) * (b[1] - a[1])
    };
    let top = pts[pts.len() - 1][0];
    debrisflow_suite::bump::bisect(|h| qr(h) - q, 1e-6, top)
}

/// What one rating-curve bump run measured: relative L1 of H and q_x, the outflow
/// column's worst |H − h_d| / h_d, and the ledger balance |V(T) − V(0) − Σ in + Σ out| /
/// Σ in.
struct RatingErrors {
    h: f64,
    q: f64,
    outflow: f64,
    balance: f64,
}

/// Steady flow of unit discharge `q` over the bump at `nx` cells, from still water at
/// `level`, with the discharge inflow and the rating-curve outflow `pts`, run 200 s;
/// errors against `exact(x)`, the outflow depth against `hd`.
fn rating_run(
    q: f64,
    pts: &[[f64; 2]],
    level: f64,
    nx: usize,
    hd: f64,
    exact: &dyn Fn(f64) -> f64,
) -> RatingErrors {
    let curve = RatingCurve::new(pts).expect("rating curve");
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
        courant: COURANT,
        lapidus: LAPIDUS,
        rheology: None,
        ..FluidParams::default()
    };
    params.boundary[1] = BoundaryKind::Inflow {
        supercritical_depth_m: 0.0,
    };
    params.boundary[2] = BoundaryKind::OutflowRating { curve };
    let mut f = Forcing::default();
    f.discharge_m3s[1] = q * dy;
    with_fluid(&g, &zb, params, |fl| {
        let (h, _, _) = fl.state_mut();
        for i in 0..h.len() {
            h[i] = (level - zb[i]).max(0.0);
        }
        let v0 = fl.volume();
        let (mut vin, mut vout) = (0.0, 0.0);
        run_to(fl, 0.0, 200.0, &f, |_, l| {
            vin += l.volume_in_m3.iter().sum::<f64>();
            vout += l.volume_out_m3.iter().sum::<f64>();
        })
        .expect("run");
        let ml = fl.mesh().lumped_area();
        let (mut dq, mut area) = (0.0, 0.0);
        let mut outflow: f64 = 0.0;
        for i in 0..ml.len() {
            dq += ml[i] * (fl.qx()[i] - q).abs();
            area += ml[i];
            if g.x[i] == 25.0 {
                outflow = outflow.max((fl.depth()[i] - hd).abs() / hd);
            }
        }
        RatingErrors {
            h: rel_l1(fl, |x, _| exact(x)),
            q: dq / (q * area),
            outflow,
            balance: (fl.volume() - v0 - vin + vout).abs() / vin,
        }
    })
}

/// Runs a rating-curve case at 50 / 100 / 200 cells and checks: balance ≤ 1e-12 at every
/// mesh, e(50)/e(200) ≤ 0.5 for H and q, and at 200 cells L1(H) ≤ `max_h` and the
/// outflow depth within `max_out`.
fn rating_check(
    name: &str,
    q: f64,
    pts: &[[f64; 2]],
    level: f64,
    hd: f64,
    exact: &dyn Fn(f64) -> f64,
    (max_h, max_out): (f64, f64),
) {
    let runs: Vec<RatingErrors> = [50, 100, 200]
        .iter()
        .map(|&nx| rating_run(q, pts, level, nx, hd, exact))
        .collect();
    for (nx, e) in [50, 100, 200].iter().zip(&runs) {
        println!(
            "rating {name} nx {nx}: L1(H) {:.3e} L1(q) {:.3e} outflow depth error {:.2e}, balance {:.1e}",
            e.h, e.q, e.outflow, e.balance
        );
        assert!(
            e.balance <= 1e-12,
            "{name} nx {nx}: ledger balance {:e}",
            e.balance
        );
    }
    let eh: Vec<f64> = runs.iter().map(|e| e.h).collect();
    let eq: Vec<f64> = runs.iter().map(|e| e.q).collect();
    println!(
        "rating {name} orders H {:?} q {:?}",
        orders(&eh),
        orders(&eq)
    );
    assert!(
        eh[2] <= 0.5 * eh[0],
        "{name}: L1(H) {eh:?} below first order"
    );
    assert!(
        eq[2] <= 0.5 * eq[0],
        "{name}: L1(q) {eq:?} below first order"
    );
    assert!(eh[2] <= max_h, "{name}: L1(H) {eh:?}");
    assert!(
        runs[2].outflow <= max_out,
        "{name}: outflow depth error {:e}",
        runs[2].outflow
    );
}

/// Steady flow over the bump with the characteristic discharge inflow and a rating-curve
/// outflow instead of the benchmark's given downstream depth: the weir law
/// q = C h^{3/2} through the benchmark's downstream state, tabulated at depths that do not
/// include it (linear between them). The exact solution is the benchmark's with the
/// downstream depth h_d at which the table lets q out — mass and Bernoulli, and for the
/// jump Rankine–Hugoniot with h_d — never imposed by the run.
///
/// | case | q, m²/s | table depths, m | h_d, m | start |
/// |---|---|---|---|---|
/// | subcritical | 4.42 | 0, 0.5, 1, 1.5, 1.8, 2.3, 3, 4 | 1.9926 | still water at 2 m |
/// | jump | 0.18 | 0, 0.1, 0.2, 0.3, 0.36, 0.5, 0.8, 1.2 | 0.3293 (jump at 11.671 m) | still water at 0.5 m |
///
/// Norms: relative L1 of H and q_x as in `bump_benchmarks`; the outflow's depth
/// |H − h_d| / h_d at the last node column; the ledger's balance
/// |V(T) − V(0) − Σ in + Σ out| / Σ in. Thresholds: balance ≤ 1e-12, L1
/// e(50)/e(200) ≤ 0.5 for H and q, and at 200 cells (measured ×1.3 or more) L1(H) ≤
/// 9.5e-5 and outflow depth within 1e-5 (subcritical), L1(H) ≤ 4.8e-3 and within 1e-4
/// (jump). Measured at 50 / 100 / 200 cells: subcritical L1(H) 5.14e-4 / 1.80e-4 /
/// 7.26e-5 (orders 1.51, 1.31), L1(q) 1.04e-3 / 3.36e-4 / 1.31e-4, outflow depth error
/// 9.4e-6 / 4.3e-6 / 1.8e-6, balance ≤ 2.3e-13; jump L1(H) 2.02e-2 / 7.76e-3 / 3.69e-3
/// (orders 1.38, 1.07), L1(q) 3.46e-2 / 1.58e-2 / 9.95e-3, outflow depth error 4.2e-4 /
/// 1.5e-4 / 5.7e-5, balance ≤ 5.5e-15.
#[test]
fn rating_outflow_bump_converges() {
    let q = BumpCase::Subcritical.q();
    let pts = weir_points(q, 2.0, &[0.0, 0.5, 1.0, 1.5, 1.8, 2.3, 3.0, 4.0]);
    let hd = rating_depth_of(&pts, q);
    let e = debrisflow_suite::bump::energy(hd, q, G);
    let exact = move |x: f64| debrisflow_suite::bump::depth_at_energy(e - bump_bed(x), q, G, true);
    println!("rating, subcritical: downstream depth {hd:.5} m for q = {q}");
    rating_check("subcritical", q, &pts, 2.0, hd, &exact, (9.5e-5, 1e-5));

    let q = BumpCase::Jump.q();
    let pts = weir_points(q, 0.33, &[0.0, 0.1, 0.2, 0.3, 0.36, 0.5, 0.8, 1.2]);
    let hd = rating_depth_of(&pts, q);
    let exact = move |x: f64| debrisflow_suite::bump::transcritical_depth(x, q, Some(hd), G);
    println!(
        "rating, jump: downstream depth {hd:.5} m for q = {q}, jump at {:.4} m",
        debrisflow_suite::bump::jump_position(q, hd, G)
    );
    rating_check("jump", q, &pts, 0.5, hd, &exact, (4.8e-3, 1e-4));
}
