//! Fluid verification of the high-resolution scheme (`FluidScheme::HighResolution`,
//! docs/numerics.md §1.10) against the low-order scheme: the Ritter dam break (L1 and the
//! observed order on its smooth part), positivity at the wet/dry front, mass, the lake at
//! rest with an emerged island, the Bingham arrest, and f32.
//!
//! | test | norm | threshold |
//! |---|---|---|
//! | `smooth_wave_second_order` | mean \|H − H_ref\| along the strip, t = 0.08 s, nx = 100/200/400 against nx = 1600 | order ≥ 1.8; high-resolution ≤ 0.35 × low-order at nx = 400 |
//! | `ritter_high_resolution` | relative L1 of H (all nodes; smooth part), nx = 100/200/400; volume; min H | L1 ≤ 0.85 × low-order at nx = 400, order ≥ 0.9 (all), ≥ 0.85 (smooth part); 1e-12; H ≥ 0 |
//! | `stoker_high_resolution` | relative L1 of H; plateau; overshoot behind the bore / jump, nx = 200/400 | ≤ 1.06 × low-order; 1 %; ≤ 0.6 |
//! | `lake_at_rest_island_high_resolution` | max \|u\|, max \|η − η0\| (wet), max H (dry), 300 steps | 1e-12 each |
//! | `arrested_profile_high_resolution` | max \|u\|, max \|ΔH\| over 2 s | exactly 0 |
//! | `ritter_f32_high_resolution` | finite; relative volume change; L1 against f64 | ≤ 2e-6; within 5 % |
//!
//! Relative L1: Σ M_L |H − H_ex| / Σ M_L H_ex.

// Tests index node arrays of the mesh and the fluid by the same node number.
#![allow(clippy::needless_range_loop)]

use debrisflow_kernel::fluid::{FluidParams, FluidScheme, MomentumForm};
use debrisflow_suite::exact::{stoker_states, StokerSystem};
use debrisflow_suite::run::orders;
use debrisflow_suite::schemes::{
    arrested_profile, hump_error, hump_run, lake_at_rest_island, ritter_f32_as_f64, ritter_run,
    stoker_run, Stepping,
};

const G: f64 = 9.81;

/// A smooth wave, no front, no shock: the high-resolution scheme converges at second
/// order (measured 2.02 and 2.03; threshold 1.8) where the low-order scheme's lumping
/// diffusion holds it near 1.3, and at nx = 400 its error is at most 0.35 × the
/// low-order one (measured 2.87e-5 against 1.32e-4: 0.22).
#[test]
fn smooth_wave_second_order() {
    let fine = hump_run(
        1600,
        FluidScheme::HighResolution,
        MomentumForm::Conservative,
        0.5,
    );
    let mut e = Vec::new();
    for nx in [100usize, 200, 400] {
        let err = hump_error(nx, FluidScheme::HighResolution, &fine);
        println!("smooth wave, high resolution, nx = {nx}: error {err:.3e}");
        e.push(err);
    }
    let low = hump_error(400, FluidScheme::LowOrder, &fine);
    let o = orders(&e);
    println!("orders {o:?}; low order at nx = 400: {low:.3e}");
    assert!(o.iter().all(|&v| v >= 1.8), "orders {o:?}");
    assert!(e[2] <= 0.35 * low, "high {:e} against low {low:e}", e[2]);
}

/// Ritter with the dam-line nodes at the mean depth (conservative momentum, Cr = 0.5):
/// the high-resolution scheme at nx = 400 is at most 0.85 × the low-order L1 (measured
/// 2.94e-3 against 3.62e-3: 0.81), converges at order ≥ 0.9 (0.96, 1.01; the low-order
/// scheme 0.80, 0.86), and ≥ 0.85 on the smooth part of the rarefaction (1.16, 0.97: the fan
/// issues from the dam's discontinuity, whose O(h) smearing in the first steps shifts
/// it, so no scheme gets much above first order there); volume exact to 1e-12 and
/// H ≥ 0 at every step.
#[test]
fn ritter_high_resolution() {
    let (mut e, mut es) = (Vec::new(), Vec::new());
    let mut last = None;
    for nx in [100usize, 200, 400] {
        let r = ritter_run::<f64>(
            nx,
            FluidScheme::HighResolution,
            MomentumForm::Conservative,
            0.5,
        );
        println!("ritter high resolution nx = {nx}: {r:?}");
        assert!(r.mass.abs() <= 1e-12, "volume change {:e}", r.mass);
        assert!(r.min_depth >= 0.0, "min depth {:e}", r.min_depth);
        e.push(r.l1);
        es.push(r.l1_smooth);
        last = Some(r);
    }
    let low = ritter_run::<f64>(400, FluidScheme::LowOrder, MomentumForm::Conservative, 0.5);
    let (o, os) = (orders(&e), orders(&es));
    println!("orders {o:?}, smooth part {os:?}; low order nx = 400: {low:?}");
    let high = last.map_or(f64::MAX, |r| r.l1);
    assert!(
        high <= 0.85 * low.l1,
        "L1 {high:e} against low order {:e}",
        low.l1
    );
    assert!(o.iter().all(|&v| v >= 0.9), "orders {o:?}");
    assert!(os.iter().all(|&v| v >= 0.85), "smooth-part orders {os:?}");
}

/// Lake at rest over a submerged bump and an emerged island, high-resolution scheme
/// (h_min 1 mm), both q forms: 300 steps, |u| ≤ 1e-12 m/s, |η − η0| ≤ 1e-12 m at wet
/// nodes, dry nodes stay dry (≤ 1e-12 m).
#[test]
fn lake_at_rest_island_high_resolution() {
    let base = FluidParams::<f64> {
        h_min: 1e-3,
        scheme: FluidScheme::HighResolution,
        ..FluidParams::default()
    };
    lake_at_rest_island(base, Stepping::StableDt, "high resolution");
}

/// The arrested Bingham deposit h = √(2k(x_f − x)) (k = 5 mm, x_f = 0.448 m, yield 5 %
/// above the profile's as in `tests/fluid_bingham.rs`) stays exactly still for 2 s with
/// the high-resolution scheme: u ≡ 0 and H unchanged, nx = 100.
#[test]
fn arrested_profile_high_resolution() {
    let base = FluidParams::<f64> {
        scheme: FluidScheme::HighResolution,
        ..FluidParams::default()
    };
    arrested_profile(base, "high resolution");
}

/// Ritter (nx = 100) in f32 with the high-resolution scheme: finite, H ≥ 0, volume to f32
/// round-off (≤ 2e-6 relative) and the f64 accuracy (L1 within 5 %).
#[test]
fn ritter_f32_high_resolution() {
    ritter_f32_as_f64(FluidScheme::HighResolution, "high resolution");
}

/// Stoker: at the bore the indicator keeps the low-order diffusion. At nx = 200 / 400
/// the high-resolution L1 is at most 1.06 × the low-order one (measured 1.148e-2 against
/// 1.102e-2, 5.76e-3 against 5.74e-3; at nx = 800 2.84e-3 against 3.04e-3), the plateau
/// within 1 % of 0.3962, and the overshoot behind the bore at most 0.6 of the jump
/// (0.557, 0.561; low order 0.585, 0.556; at nx = 800 0.66 against 0.49).
#[test]
fn stoker_high_resolution() {
    let (hm, _, _, _) = stoker_states(1.0, 0.1, G, StokerSystem::ShallowWater);
    for nx in [200usize, 400] {
        let lo = stoker_run(nx, FluidScheme::LowOrder);
        let hi = stoker_run(nx, FluidScheme::HighResolution);
        println!("stoker nx = {nx}: low {lo:?}, high {hi:?}, exact plateau {hm:.4}");
        assert!(
            hi.0 <= 1.06 * lo.0,
            "L1 {:e} against low order {:e}",
            hi.0,
            lo.0
        );
        assert!((hi.1 - hm).abs() <= 0.01 * hm, "plateau {}", hi.1);
        assert!(hi.2 <= 0.6, "overshoot {}", hi.2);
    }
}
