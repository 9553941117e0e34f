//! Fluid verification, kind **analytical**: the choice of the minimum depth h_min.
//!
//! The paper used h_min = 0.01 × the mean initial depth; an independent 1D implementation
//! of the scheme found that convergence stalls there and that 1e-3 … 1e-4 converge. Measured here on the Ritter dry
//! dam break (h_l = 1 m, strip of 200 × 4 cells, t = 0.05 s), norm: relative L1 of H
//! (lumped weights) against the exact solution; also the mass error.
//!
//! | h_min / h_l | criterion |
//! |---|---|
//! | 1e-2 (paper) | worse than 1e-3 by ≥ 10 % |
//! | 1e-3 | reference |
//! | 1e-4 | within 10 % of 1e-3 (no loss from a smaller threshold) |
//! | all | mass error ≤ 1e-12 |

// Tests index node arrays of the mesh and the fluid by the same node number.
#![allow(clippy::needless_range_loop)]

use debrisflow_kernel::fluid::{FluidParams, Forcing};
use debrisflow_suite::exact::ritter;
use debrisflow_suite::grid::strip;
use debrisflow_suite::run::{rel_l1, run_to, with_fluid};

const G: f64 = 9.81;

fn ritter_l1(h_min: f64) -> (f64, f64) {
    let nx = 200;
    let g = strip(nx);
    let zb = vec![0.0; g.nodes()];
    let params = FluidParams::<f64> {
        h_min,
        ..FluidParams::default()
    };
    with_fluid(&g, &zb, params, |fl| {
        let (h, _, _) = fl.state_mut();
        for i in 0..h.len() {
            h[i] = if g.x[i] <= 0.5 { 1.0 } else { 0.0 };
        }
        let v0 = fl.volume();
        let (t, _) = run_to(fl, 0.0, 0.05, &Forcing::default(), |_, _| {}).unwrap();
        let l1 = rel_l1(fl, |x, _| ritter(x, t, 1.0, 0.5, G).0);
        (l1, (fl.volume() - v0) / v0)
    })
}

#[test]
fn minimum_depth_choice_on_ritter() {
    let (paper, m2) = ritter_l1(1e-2);
    let (mid, m3) = ritter_l1(1e-3);
    let (small, m4) = ritter_l1(1e-4);
    println!("Ritter nx=200 L1: h_min 1e-2 {paper:.4e}, 1e-3 {mid:.4e}, 1e-4 {small:.4e}");
    for m in [m2, m3, m4] {
        assert!(m.abs() <= 1e-12, "mass {m:e}");
    }
    assert!(
        paper >= 1.1 * mid,
        "the paper's 1e-2 should be worse: {paper:e} vs {mid:e}"
    );
    assert!(
        small <= 1.1 * mid,
        "1e-4 should be as good as 1e-3: {small:e} vs {mid:e}"
    );
}
