//! Fluid verification, kind **friction laws**: each law holds its own exact normal
//! (uniform-flow) depth on a sloping channel.
//!
//! The scene: a straight channel 120 m × 1 m on the slope S, free-slip walls all round,
//! starting at the law's normal depth h_n for the unit discharge q, computed here in closed
//! form (or by bisection for eq 5), independently of the kernel. The middle cross-section
//! (x = 60 m) is measured at t = 20 s, before the waves from the closed ends reach it.
//! The implicit friction update reproduces each law exactly in a steady state, so the
//! normal depth is held to round-off (measured: ≤ 3e-15).
//!
//! | test | law, exact depth | norm | threshold |
//! |---|---|---|---|
//! | `normal_depths` | Manning, h = (n q/√S)^(3/5) | max over the section of |h − h_n|/h_n and |q − q|/q | 1e-12 |
//! | `normal_depths` | Chézy, h = (q²/(C² S))^(1/3) | same | 1e-12 |
//! | `normal_depths` | Newtonian laminar, h = (3μq/(ρgS))^(1/3) | same | 1e-12 |
//! | `normal_depths` | Bingham eq 5, τy + 3μq/h² = ρghS | same | 1e-12 |
//!
//! The frictionless fluid (`Rheology::manning(ρ, 0)`, scene `rheology = "none"`) is the
//! fluid of the Ritter dam break in `tests/fluid_analytical.rs`; its factor is exactly 1
//! (checked in `frictionless_factor_is_one`).

// Tests index node arrays of the mesh and the fluid by the same node number.
#![allow(clippy::needless_range_loop)]

use debrisflow_kernel::fluid::{BoundaryKind, FluidParams, Forcing};
use debrisflow_kernel::rheology::Rheology;
use debrisflow_suite::grid::{rect, Diagonal};
use debrisflow_suite::run::{run_to, with_fluid};

const LENGTH_M: f64 = 120.0;
const NX: usize = 240;
const NY: usize = 2;
const G: f64 = 9.81;

/// The worst relative error in depth and in discharge over the middle section after 20 s
/// of the channel of slope `slope` started at depth `h_n` and discharge `q`, m²/s.
fn hold(rheo: Rheology<f64>, slope: f64, h_n: f64, q: f64) -> (f64, f64) {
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
            h[i] = h_n;
            qx[i] = q;
        }
        run_to(fl, 0.0, 20.0, &Forcing::default(), |_, _| {}).expect("run");
        let (mut eh, mut eq) = (0.0f64, 0.0f64);
        for j in 0..=NY {
            let k = g.id(NX / 2, j);
            eh = eh.max((fl.depth()[k] - h_n).abs() / h_n);
            eq = eq.max((fl.qx()[k] - q).abs() / q);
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
