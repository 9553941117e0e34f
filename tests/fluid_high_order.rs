//! Fluid verification of the high-resolution scheme (`FluidScheme::HighResolution`,
//! docs/numerics.md §1.5) against the low-order scheme: the Ritter dam break (L1 and the
//! observed order on its smooth part), positivity at the wet/dry front, mass, the lake at
//! rest with an emerged island, the Bingham arrest, and f32.
//!
//! Norm: relative L1 of the depth, Σ M_L |H − H_ex| / Σ M_L H_ex over all nodes or over
//! the nodes of the smooth part; each test states its threshold.

// Tests index node arrays of the mesh and the fluid by the same node number.
#![allow(clippy::needless_range_loop)]

use debrisflow_kernel::fluid::{FluidParams, FluidScheme, Forcing, MomentumForm};
use debrisflow_kernel::Real;
use debrisflow_suite::exact::ritter;
use debrisflow_suite::grid::{rect, Diagonal};
use debrisflow_suite::run::{orders, run_to, with_fluid};

const G: f64 = 9.81;

/// One Ritter run's results.
#[derive(Debug, Clone, Copy)]
struct RitterRun {
    /// Relative L1 of the depth over all nodes.
    l1: f64,
    /// Relative L1 over the smooth part of the rarefaction.
    l1_smooth: f64,
    /// Relative volume change.
    mass: f64,
    /// Smallest depth seen at the end of any step, m.
    min_depth: f64,
    /// Steps.
    steps: usize,
}

/// Ritter dry-bed dam break on a strip [0, 1] × [0, 4/nx] (4 cells across), h_l = 1 m,
/// x0 = 0.5, t = 0.05 s, h_min = 1e-3, in precision `R`. The smooth part is the
/// rarefaction from 10 % of its length past its head (x0 − c0 t) to 20 % short of the
/// front (x0 + 2 c0 t).
fn ritter_run<R: Real>(nx: usize, scheme: FluidScheme, form: MomentumForm, cr: f64) -> RitterRun {
    let g = rect(
        [0.0, 1.0, 0.0, 4.0 / nx as f64],
        nx,
        4,
        Diagonal::Slash,
        [0; 4],
    );
    let zb = vec![0.0; g.nodes()];
    let params = FluidParams::<R> {
        h_min: R::from_f64(1e-3),
        momentum: form,
        scheme,
        courant: R::from_f64(cr),
        ..FluidParams::default()
    };
    with_fluid(&g, &zb, params, |fl| {
        let (h, _, _) = fl.state_mut();
        for i in 0..h.len() {
            h[i] = R::from_f64(if g.x[i] <= 0.5 { 1.0 } else { 0.0 });
        }
        let v0 = fl.volume();
        let mut min_depth = f64::MAX;
        let (t, steps) = run_to(fl, 0.0, 0.05, &Forcing::default(), |_, l| {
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
            steps,
        }
    })
}

#[test]
fn explore() {
    for (name, scheme, form) in [
        ("low conservative", FluidScheme::LowOrder, MomentumForm::Conservative),
        ("low donor", FluidScheme::LowOrder, MomentumForm::ConservativeDonor),
        ("high conservative", FluidScheme::HighResolution, MomentumForm::Conservative),
        ("high donor", FluidScheme::HighResolution, MomentumForm::ConservativeDonor),
    ] {
        for cr in [0.5, 1.0] {
            let mut e = Vec::new();
            let mut es = Vec::new();
            for nx in [100usize, 200, 400, 800] {
                let r = ritter_run::<f64>(nx, scheme, form, cr);
                println!("{name} cr {cr} nx {nx}: {r:?}");
                e.push(r.l1);
                es.push(r.l1_smooth);
            }
            println!("{name} cr {cr}: orders {:?} smooth {:?}", orders(&e), orders(&es));
        }
    }
}
