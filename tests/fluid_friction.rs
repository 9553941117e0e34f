//! Fluid verification, kind **friction laws**: each law holds its own exact normal
//! (uniform-flow) depth on a sloping channel.
//!
//! The scene: a straight channel 120 m × 1 m on the slope S, free-slip walls all round,
//! starting at the law's normal depth h_n for the unit discharge q, computed here in closed
//! form (or by bisection for eq 5), independently of the kernel. The middle cross-section
//! (x = 60 m) is measured at t = 20 s, before the waves from the closed ends reach it.
//! The implicit friction update reproduces each law exactly in a steady state, so the
//! normal depth is held to round-off (measured: ≤ 3e-14).
//!
//! | test | law, exact depth | norm | threshold |
//! |---|---|---|---|
//! | `normal_depths` | Manning, h = (n q/√S)^(3/5) | max over the section of |h − h_n|/h_n and |q − q|/q | 1e-12 |
//! | `normal_depths` | Chézy, h = (q²/(C² S))^(1/3) | same | 1e-12 |
//! | `normal_depths` | Newtonian laminar, h = (3μq/(ρgS))^(1/3) | same | 1e-12 |
//! | `normal_depths` | Bingham eq 5, τy + 3μq/h² = ρghS | same | 1e-12 |
//! | `normal_depths` | Voellmy, h = (q²/(ξ(S − μ_C)))^(1/3) | same | 1e-12 |
//! | `normal_depths` | Herschel–Bulkley sheet (n = 0.4 and 1.6), `hb_depth` | same | 1e-12 |
//! | `voellmy_converges_from_rest` | Voellmy from rest at depth h: q → h √(ξ h (S − μ_C)) | |q − q_n|/q_n at t = 18 s | 1e-6 |
//!
//! The Herschel–Bulkley normal depth is the root in h of the exact sheet discharge
//! `q(h) = h² δ^{1/n+1} (δ/(1/n+2) + τy/(1/n+1)) / (K^{1/n} τ_b²)`, `τ_b = ρghS`,
//! `δ = τ_b − τy` (docs/numerics.md §4.5), found by bisection here, independently of the
//! kernel's iteration in the stress.
//!
//! The frictionless fluid (`Rheology::manning(ρ, 0)`, scene `rheology = "none"`) is the
//! fluid of the Ritter dam break in `tests/fluid_analytical.rs`; its factor is exactly 1
//! (checked in `frictionless_factor_is_one`).
//!
//! | test | reference | norm | threshold |
//! |---|---|---|---|
//! | `dressler_dam_break` | Dressler's (1952) first-order Chézy dam break (`exact::dressler`), behind its tip | relative L1 of H on [x₀ − c₀t, x_T], nx = 200 … 1600 | decreasing; e(1600) ≤ e(200)/4, ≤ 7.4e-3 and ≤ a third of the L1 against Ritter |

// Tests index node arrays of the mesh and the fluid by the same node number.
#![allow(clippy::needless_range_loop)]

use debrisflow_kernel::fluid::{BoundaryKind, FluidParams, Forcing};
use debrisflow_kernel::rheology::Rheology;
use debrisflow_suite::exact::{dressler, dressler_tip, ritter};
use debrisflow_suite::grid::{rect, Diagonal};
use debrisflow_suite::run::{orders, run_to, with_fluid};

const LENGTH_M: f64 = 120.0;
const NX: usize = 240;
const NY: usize = 2;
const G: f64 = 9.81;

/// The worst relative error in depth and in discharge over the middle section after 20 s
/// of the channel of slope `slope` started at depth `h_n` and discharge `q`, m²/s.
fn hold(rheo: Rheology<f64>, slope: f64, h_n: f64, q: f64) -> (f64, f64) {
    hold_until(rheo, slope, h_n, q, q, 20.0)
}

/// The worst relative error in depth (against `h0`) and in discharge (against `q_n`)
/// over the middle section at `t_end` of the channel of slope `slope` started at depth
/// `h0` and discharge `q0`.
fn hold_until(
    rheo: Rheology<f64>,
    slope: f64,
    h0: f64,
    q0: f64,
    q_n: f64,
    t_end: f64,
) -> (f64, f64) {
    let g = rect(
        [0.0, LENGTH_M, 0.0, 1.0],
        NX,
        NY,
        Diagonal::Alternating,
        [0; 4],
    );
    let zb: Vec<f64> = (0..g.nodes())
        .map(|i| slope * (LENGTH_M - g.x[i]))
        .collect();
    let mut params = FluidParams::<f64> {
        h_min: 1e-5,
        rheology: Some(rheo),
        ..FluidParams::default()
    };
    params.boundary[0] = BoundaryKind::Wall { friction: 0.0 };
    with_fluid(&g, &zb, params, |fl| {
        let (h, qx, _) = fl.state_mut();
        for i in 0..h.len() {
            h[i] = h0;
            qx[i] = q0;
        }
        run_to(fl, 0.0, t_end, &Forcing::default(), |_, _| {}).expect("run");
        let (mut eh, mut eq) = (0.0f64, 0.0f64);
        for j in 0..=NY {
            let k = g.id(NX / 2, j);
            eh = eh.max((fl.depth()[k] - h0).abs() / h0);
            eq = eq.max((fl.qx()[k] - q_n).abs() / q_n);
        }
        (eh, eq)
    })
}

/// Bingham eq 5 normal depth: the root of ρghS − τy − 3μq/h² (increasing in h) above the
/// yield depth τy/(ρgS), by bisection.
fn bingham_depth(rho: f64, mu: f64, tau: f64, q: f64, slope: f64) -> f64 {
    let f = |h: f64| rho * G * h * slope - tau - 3.0 * mu * q / (h * h);
    let (mut lo, mut hi) = (tau / (rho * G * slope), 10.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Herschel–Bulkley normal depth for the unit discharge `q` on the slope `slope`: the root
/// above the yield depth of the exact sheet discharge (module doc), by bisection.
fn hb_depth(rho: f64, tau_y: f64, k: f64, n: f64, q: f64, slope: f64) -> f64 {
    let m = 1.0 / n;
    let flux = |h: f64| {
        let tb = rho * G * h * slope;
        let d = tb - tau_y;
        h * h * d.powf(m + 1.0) * (d / (m + 2.0) + tau_y / (m + 1.0)) / (k.powf(m) * tb * tb)
    };
    let (mut lo, mut hi) = (tau_y / (rho * G * slope), 10.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if flux(mid) < q {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn normal_depths() {
    let s: f64 = 0.01;
    let (n, c, q): (f64, f64, f64) = (0.03, 30.0, 0.07);
    let cases = [
        (
            "manning",
            Rheology::manning(1000.0, n),
            s,
            (n * q / s.sqrt()).powf(0.6),
            q,
        ),
        (
            "chezy",
            Rheology::chezy(1000.0, c),
            s,
            (q * q / (c * c * s)).cbrt(),
            q,
        ),
        (
            "newtonian",
            Rheology::newtonian(1000.0, 1.0, 0.0),
            s,
            (3.0 * 1.0 * 0.01 / (1000.0 * G * s)).cbrt(),
            0.01,
        ),
        (
            "bingham",
            Rheology::bingham(1400.0, 0.5, 20.0, 0.0),
            0.05,
            bingham_depth(1400.0, 0.5, 20.0, 0.02, 0.05),
            0.02,
        ),
        (
            "voellmy",
            Rheology::voellmy(2000.0, 0.2, 400.0),
            0.22,
            (0.05f64 * 0.05 / (400.0 * (0.22 - 0.2))).cbrt(),
            0.05,
        ),
        (
            "herschel-bulkley n 0.4",
            Rheology::herschel_bulkley(1800.0, 50.0, 20.0, 0.4, 0.0),
            0.1,
            hb_depth(1800.0, 50.0, 20.0, 0.4, 0.05, 0.1),
            0.05,
        ),
        (
            "herschel-bulkley n 1.6",
            Rheology::herschel_bulkley(1800.0, 50.0, 20.0, 1.6, 0.0),
            0.1,
            hb_depth(1800.0, 50.0, 20.0, 1.6, 0.05, 0.1),
            0.05,
        ),
    ];
    for (name, r, slope, h_n, q) in cases {
        let (eh, eq) = hold(r, slope, h_n, q);
        println!("{name}: h_n = {h_n:.6} m, q = {q} m^2/s: max rel err h {eh:.3e}, q {eq:.3e}");
        assert!(eh <= 1e-12 && eq <= 1e-12, "{name}: h {eh:e}, q {eq:e}");
    }
}

/// Manning with n = 0 is frictionless: its implicit factor is exactly 1.
#[test]
fn frictionless_factor_is_one() {
    let r = Rheology::<f64>::manning(1000.0, 0.0);
    for (h, s, dt) in [(1e-4, 1e-3, 1e-3), (0.1, 1.0, 0.1), (10.0, 50.0, 10.0)] {
        assert_eq!(r.friction_factor(h, s, dt), 1.0);
    }
}

/// Chézy coefficient of the Dressler case, m^½/s (Delestre et al. 2013).
const DRESSLER_C: f64 = 40.0;
/// Reservoir depth of the Dressler case, m.
const DRESSLER_HL: f64 = 6.0;
/// Dam position of the Dressler case on its 2000 m channel, m.
const DRESSLER_X0: f64 = 1000.0;

/// Relative L1 of the depth against Dressler's and against Ritter's solution,
/// Σ M_L |H − H_ref| / Σ M_L H_ref over the nodes with x₀ − c₀t ≤ x ≤ x_T (the reach
/// behind the tip where Dressler's expansion holds), of a dam break with Chézy friction
/// on a strip 2000 m × 2000/nx m of `nx` cells, h_l = 6 m behind x₀ = 1000 m, dry ahead,
/// at time `t`, s.
fn dressler_errors(nx: usize, t: f64) -> (f64, f64) {
    let dy = 2000.0 / nx as f64;
    let g = rect([0.0, 2000.0, 0.0, dy], nx, 1, Diagonal::Alternating, [0; 4]);
    let zb = vec![0.0; g.nodes()];
    let params = FluidParams::<f64> {
        gravity: G,
        h_min: 1e-4,
        rheology: Some(Rheology::chezy(1000.0, DRESSLER_C)),
        ..FluidParams::default()
    };
    with_fluid(&g, &zb, params, |fl| {
        let (h, _, _) = fl.state_mut();
        for i in 0..h.len() {
            h[i] = if g.x[i] <= DRESSLER_X0 {
                DRESSLER_HL
            } else {
                0.0
            };
        }
        run_to(fl, 0.0, t, &Forcing::default(), |_, _| {}).expect("run");
        let xa = DRESSLER_X0 - (G * DRESSLER_HL).sqrt() * t;
        let xt = dressler_tip(t, DRESSLER_HL, DRESSLER_X0, G, DRESSLER_C);
        let ml = fl.mesh().lumped_area();
        let (mut ed, mut er, mut den_d, mut den_r) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..ml.len() {
            let x = g.x[i];
            if x < xa || x > xt {
                continue;
            }
            let Some((hd, _)) = dressler(x, t, DRESSLER_HL, DRESSLER_X0, G, DRESSLER_C) else {
                continue;
            };
            let (hr, _) = ritter(x, t, DRESSLER_HL, DRESSLER_X0, G);
            ed += ml[i] * (fl.depth()[i] - hd).abs();
            er += ml[i] * (fl.depth()[i] - hr).abs();
            den_d += ml[i] * hd;
            den_r += ml[i] * hr;
        }
        (ed / den_d, er / den_r)
    })
}

/// Dressler's dam break (h_l = 6 m, C = 40 m^½/s, after 20 s; tip at x_T = 1116 m,
/// Ritter's front at 1307 m): the Chézy run converges towards Dressler's first-order
/// depth behind the tip, and lies far closer to it than to the frictionless Ritter
/// solution. Norm: relative L1 of H on [x₀ − c₀t, x_T] (`dressler_errors`). Measured at
/// nx = 200 / 400 / 800 / 1600: 3.49e-2 / 1.82e-2 / 1.00e-2 / 5.64e-3 against Dressler
/// (orders 0.94, 0.86, 0.83), 5.49e-2 / 3.98e-2 / 3.12e-2 / 2.65e-2 against Ritter; at
/// 3200 cells 3.42e-3 (order 0.72: the expansion is first order in the friction, so the
/// error levels off at its own truncation error, not at zero). Thresholds: the error
/// against Dressler decreasing at every refinement, e(1600) ≤ e(200)/4, e(1600) ≤
/// [`DRESSLER_L1`] (measured ×1.3) and ≤ a third of the error against Ritter.
#[test]
fn dressler_dam_break() {
    let t = 20.0;
    let cells = [200, 400, 800, 1600];
    let runs: Vec<(f64, f64)> = cells.iter().map(|&nx| dressler_errors(nx, t)).collect();
    for (nx, (ed, er)) in cells.iter().zip(&runs) {
        println!("Dressler nx {nx}: L1(H) vs Dressler {ed:.3e}, vs Ritter {er:.3e}");
    }
    let ed: Vec<f64> = runs.iter().map(|r| r.0).collect();
    println!("Dressler orders {:?}", orders(&ed));
    assert!(ed.windows(2).all(|w| w[1] < w[0]), "not converging: {ed:?}");
    assert!(ed[3] <= 0.25 * ed[0], "below the expected rate: {ed:?}");
    assert!(
        ed[3] <= DRESSLER_L1,
        "L1 vs Dressler {} > {DRESSLER_L1}",
        ed[3]
    );
    assert!(
        ed[3] <= runs[3].1 / 3.0,
        "not closer to Dressler than to Ritter: {runs:?}"
    );
}

/// Threshold of `dressler_dam_break` at 1600 cells (measured 5.64e-3, ×1.3).
const DRESSLER_L1: f64 = 7.4e-3;
/// Voellmy flow started from rest at the depth h = 0.05 m on S = 0.25, μ_C = 0.2,
/// ξ = 200 m/s² accelerates to its normal discharge q_n = h √(ξ h (S − μ_C)) = 0.0354 m²/s
/// (u relaxes as tanh(t g (S − μ_C)/u_n), time scale 1.44 s; the end waves, at most
/// u_n + √(gh) = 1.4 m/s, stay 35 m away): at t = 18 s the middle section carries q_n to
/// 1e-6 relative and keeps its depth to 1e-12.
#[test]
fn voellmy_converges_from_rest() {
    let (h, slope, mu, xi) = (0.05f64, 0.25, 0.2, 200.0);
    let q_n = h * (xi * h * (slope - mu)).sqrt();
    let (eh, eq) = hold_until(Rheology::voellmy(2000.0, mu, xi), slope, h, 0.0, q_n, 18.0);
    println!("voellmy from rest: q_n = {q_n} m^2/s: rel err q {eq:.3e}, h {eh:.3e}");
    assert!(eq <= 1e-6 && eh <= 1e-12, "q {eq:e}, h {eh:e}");
}
