//! Fluid verification, kind **behaviour** (precision backends): the solver in `f32` and
//! `Fast32`.
//!
//! | test | norm | threshold |
//! |---|---|---|
//! | `ritter_f32_finite_and_mass` | finiteness; |V − V0|/V0; L1 vs the f64 run's L1 | all finite; ≤ 2e-6; within 5 % |
//! | `ritter_fast32_finite_and_mass` | same, `Fast32` | all finite; ≤ 2e-6; within 5 % |

use debrisflow_kernel::fluid::{FluidParams, Forcing};
use debrisflow_kernel::real::Fast32;
use debrisflow_kernel::Real;
use debrisflow_suite::exact::ritter;
use debrisflow_suite::grid::strip;
use debrisflow_suite::run::{rel_l1, run_to, with_fluid};

fn ritter_in<R: Real>() -> (bool, f64, f64) {
    let nx = 100;
    let g = strip(nx);
    let zb = vec![0.0; g.nodes()];
    let params = FluidParams::<R> {
        h_min: R::from_f64(1e-3),
        ..FluidParams::default()
    };
    with_fluid(&g, &zb, params, |fl| {
        let (h, _, _) = fl.state_mut();
        for (i, v) in h.iter_mut().enumerate() {
            *v = R::from_f64(if g.x[i] <= 0.5 { 1.0 } else { 0.0 });
        }
        let v0 = fl.volume();
        let (t, _) = run_to(fl, 0.0, 0.05, &Forcing::default(), |_, _| {}).unwrap();
        let finite = fl
            .depth()
            .iter()
            .chain(fl.qx())
            .chain(fl.qy())
            .all(|v| v.is_finite());
        let l1 = rel_l1(fl, |x, _| ritter(x, t, 1.0, 0.5, 9.81).0);
        (finite, (fl.volume() - v0) / v0, l1)
    })
}

/// Ritter (nx = 100) in `f32`: finite, volume to f32 round-off (≤ 2e-6 relative after 80
/// steps, ε = 1.2e-7), and the same accuracy as `f64` (L1 within 5 %).
#[test]
fn ritter_f32_finite_and_mass() {
    let (_, _, l1_64) = ritter_in::<f64>();
    let (finite, mass, l1) = ritter_in::<f32>();
    println!("ritter f32: finite {finite}, mass {mass:+.2e}, L1 {l1:.4e} (f64 {l1_64:.4e})");
    assert!(finite);
    assert!(mass.abs() <= 2e-6);
    assert!((l1 - l1_64).abs() <= 0.05 * l1_64);
}

/// The same in `Fast32` (micromath transcendentals).
#[test]
fn ritter_fast32_finite_and_mass() {
    let (_, _, l1_64) = ritter_in::<f64>();
    let (finite, mass, l1) = ritter_in::<Fast32>();
    println!("ritter fast32: finite {finite}, mass {mass:+.2e}, L1 {l1:.4e} (f64 {l1_64:.4e})");
    assert!(finite);
    assert!(mass.abs() <= 2e-6);
    assert!((l1 - l1_64).abs() <= 0.05 * l1_64);
}
