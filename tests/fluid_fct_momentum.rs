//! Fluid verification of the flux-corrected scheme's momentum correction
//! (`FluidParams::fct_momentum`, `kernel/src/fluid/fct_momentum.rs`, docs/numerics.md
//! §1.11) at the three-stage setting (Cr 1.0, e = 0.4) against the same setting without
//! it.
//!
//! | test | norm | threshold (measured) |
//! |---|---|---|
//! | `smooth_wave_fct_momentum` | mean \|H − H_ref\| along the strip, t = 0.08 s, nx = 100/200/400 against nx = 1600 (with the correction) | Cr 0.5, e 0.8: order ≥ 1.5 (1.82 / 1.58), each error ≤ 0.65 × without (0.44 / 0.49 / 0.60); Cr 1, e 0.4: each ≤ 0.95 × without |
//! | `ritter_from_fan_fct_momentum` | relative L1 of H over the smooth part, Ritter started from its exact state at t = 0.025 s, to 0.05 s, nx = 100/200/400 | order ≥ 1.2 (1.57 / 1.24); ≤ 0.85 × without at nx = 100, 200 (0.72 / 0.81), ≤ without at 400 |
//! | `ritter_fct_momentum` | relative L1 of H, all nodes and smooth part, from the dam, nx = 400; volume; min H | L1 ≤ 0.96 × without (0.943), smooth ≤ 0.93 × (0.909); 1e-12; H ≥ 0 |
//! | `stoker_bounds_fct_momentum` | min and max H, min and max u (nodes deeper than 1 cm) over all nodes and steps, h_r/h_l = 0.1, nx = 200/400 | H within [h_r, h_l] to 1e-4 m (−5.1e-5, +7.3e-5); u ≥ −5e-4 m/s (−2.2e-4); max u ≤ without (3.61 against 3.79 m/s); plateau within 1 % |
//! | `lake_at_rest_island_fct_momentum` | max \|u\|, max \|η − η0\| (wet), max H (dry), 300 steps, both q forms | 1e-12 each |
//! | `arrested_profile_fct_momentum` | max \|u\|, max \|ΔH\| over 2 s | exactly 0 |
//! | `ritter_fct_donor_momentum` | as `ritter_fct_momentum`, donor form, nx = 100/200/400 | each L1 ≤ 1.02 × measured (1.274e-2 / 6.100e-3 / 3.091e-3); ≤ 0.75 × without at 400 (0.56); 1e-12; H ≥ 0 |
//! | `stoker_bounds_fct_donor_momentum` | as `stoker_bounds_fct_momentum`, donor form | H within [h_r, h_l] to 1e-4 m; u ≥ −5e-4 m/s; max u ≤ 1.25 u_m (1.20) and below the central form's (1.55 u_m); plateau within 1 % |
//! | `arrested_profile_fct_donor_momentum` | max \|u\|, max \|ΔH\| over 2 s, donor form | exactly 0 |
//!
//! Relative L1: Σ M_L |H − H_ex| / Σ M_L H_ex.
//!
//! From the dam, the fan's error is the imprint of the discontinuity it issues from (every
//! characteristic of a centred fan leaves the dam at t = 0), and the correction changes
//! it little; from the exact state at t = 0.025 s the L1 is 10-20 × smaller and the
//! correction's gain shows. The H bounds are not kept to round-off as without the
//! correction: the three-stage low-order predictor of a stage, run from the corrected
//! momentum of the stage before, leaves them by up to 7.3e-5 m, and the limiter only keeps
//! the corrections from pushing further out.

// Tests index node arrays of the mesh and the fluid by the same node number.
#![allow(clippy::needless_range_loop)]

use debrisflow_kernel::fluid::{FluidParams, FluidScheme, MomentumForm};
use debrisflow_suite::exact::{stoker_states, StokerSystem};
use debrisflow_suite::run::orders;
use debrisflow_suite::schemes::{
    arrested_profile, hump_run_with, lake_at_rest_island, line_error, ritter_from, ritter_run_with,
    stoker_extremes, stoker_run_with, Stepping,
};

const G: f64 = 9.81;

/// The three-stage flux-corrected setting (Cr 1.0, e = 0.4), with or without the
/// momentum correction.
fn three_stages(momentum: bool) -> FluidParams<f64> {
    FluidParams {
        h_min: 1e-3,
        scheme: FluidScheme::Fct,
        stages: 3,
        courant: 1.0,
        lumping: 0.4,
        fct_momentum: momentum,
        ..FluidParams::default()
    }
}

/// The smooth wave: with the momentum correction, at Cr 0.5, e = 0.8, order ≥ 1.5 (the
/// velocity bounds clip the wave's smooth velocity extrema: 1.82 then 1.58, where the
/// scheme without it keeps 1.98 / 1.88) and each error at most 0.65 × the error without it; at the recommended
/// Cr 1.0, e = 0.4 each error at most 0.95 × without. The reference is the corrected
/// scheme at nx = 1600, Cr 0.5, e = 0.8.
#[test]
fn smooth_wave_fct_momentum() {
    let half = |m| FluidParams {
        courant: 0.5,
        lumping: 0.8,
        ..three_stages(m)
    };
    let fine = hump_run_with(1600, half(true));
    for (label, p) in [
        ("Cr 0.5 e 0.8", half as fn(bool) -> FluidParams<f64>),
        ("Cr 1 e 0.4", three_stages),
    ] {
        let (mut with, mut without) = (Vec::new(), Vec::new());
        for nx in [100usize, 200, 400] {
            with.push(line_error(&hump_run_with(nx, p(true)), &fine));
            without.push(line_error(&hump_run_with(nx, p(false)), &fine));
        }
        let o = orders(&with);
        println!(
            "smooth wave {label}: with {with:?} (orders {o:?}), without {without:?} (orders {:?})",
            orders(&without)
        );
        let cap = if label.starts_with("Cr 0.5") {
            assert!(o.iter().all(|&v| v >= 1.5), "orders {o:?}");
            0.65
        } else {
            0.95
        };
        for k in 0..3 {
            assert!(
                with[k] <= cap * without[k],
                "{label}: {:e} against {:e}",
                with[k],
                without[k]
            );
        }
    }
}

/// Ritter started from its exact state at t = 0.025 s (the fan already open: no dam
/// discontinuity) to 0.05 s: the smooth part's L1 with the correction converges at order
/// ≥ 1.2 over nx = 100/200/400 and is at most 0.85 × the L1 without it at nx = 100 and
/// 200, and at most the L1 without it at 400.
#[test]
fn ritter_from_fan_fct_momentum() {
    let (mut with, mut without) = (Vec::new(), Vec::new());
    for nx in [100usize, 200, 400] {
        with.push(ritter_from(nx, 0.025, three_stages(true)).1);
        without.push(ritter_from(nx, 0.025, three_stages(false)).1);
    }
    let o = orders(&with);
    println!("ritter from the fan, smooth part: with {with:?} (orders {o:?}), without {without:?} (orders {:?})", orders(&without));
    assert!(o.iter().all(|&v| v >= 1.2), "orders {o:?}");
    assert!(
        with[0] <= 0.85 * without[0] && with[1] <= 0.85 * without[1],
        "{with:?} against {without:?}"
    );
    assert!(with[2] <= without[2], "{with:?} against {without:?}");
}

/// Ritter from the dam, nx = 400: with the correction the L1 is at most 0.96 × and the
/// smooth part's at most 0.93 × the L1 without it (today's best setting); volume to
/// 1e-12 and H ≥ 0 at every step, nx = 100/200/400.
#[test]
fn ritter_fct_momentum() {
    let mut last = None;
    for nx in [100usize, 200, 400] {
        let r = ritter_run_with::<f64>(nx, three_stages(true));
        println!("ritter fct momentum nx = {nx}: {r:?}");
        assert!(r.mass.abs() <= 1e-12, "volume change {:e}", r.mass);
        assert!(r.min_depth >= 0.0, "min depth {:e}", r.min_depth);
        last = Some(r);
    }
    let r = last.unwrap();
    let without = ritter_run_with::<f64>(400, three_stages(false));
    println!("without: {without:?}");
    assert!(
        r.l1 <= 0.96 * without.l1,
        "L1 {:e} against {:e}",
        r.l1,
        without.l1
    );
    assert!(
        r.l1_smooth <= 0.93 * without.l1_smooth,
        "smooth L1 {:e} against {:e}",
        r.l1_smooth,
        without.l1_smooth
    );
}

/// Stoker (h_r/h_l = 0.1), nx = 200/400: H within [h_r, h_l] to 1e-4 m over every node
/// and step, the velocity of the nodes deeper than 1 cm ≥ −5e-4 m/s (the exact one is
/// ≥ 0) and its maximum no larger than without the correction, the plateau within 1 %
/// of 0.3962 m.
#[test]
fn stoker_bounds_fct_momentum() {
    let (hm, _, _, _) = stoker_states(1.0, 0.1, G, StokerSystem::ShallowWater);
    for nx in [200usize, 400] {
        let (lo, hi, ulo, uhi) = stoker_extremes(nx, three_stages(true));
        let (.., uhi0) = stoker_extremes(nx, three_stages(false));
        let r = stoker_run_with(nx, three_stages(true));
        println!("stoker fct momentum nx = {nx}: H in [{lo:.12}, {hi:.12}], u in [{ulo:.3e}, {uhi:.4}] (without: max u {uhi0:.4}); {r:?}");
        assert!(lo >= 0.1 - 1e-4, "min H {lo}");
        assert!(hi <= 1.0 + 1e-4, "max H {hi}");
        assert!(ulo >= -5e-4, "min u {ulo}");
        assert!(uhi <= uhi0, "max u {uhi} against {uhi0}");
        assert!((r.1 - hm).abs() <= 0.01 * hm, "plateau {}", r.1);
    }
}

/// Lake at rest over the bump and the emerged island (η0 = 0.5 m, 30 × 30 cells) with
/// the correction, both q forms, 300 steps at the stable step: |u|, |η − η0| (wet) and H
/// (dry) ≤ 1e-12.
#[test]
fn lake_at_rest_island_fct_momentum() {
    lake_at_rest_island(three_stages(true), Stepping::StableDt, "fct momentum");
}

/// The arrested Bingham deposit h = √(2k(x_f − x)) (k = 5 mm, yield 5 % above the
/// profile's, nx = 100, h_min 0.1 mm) with the correction: u ≡ 0 and H unchanged over
/// 2 s, exactly.
#[test]
fn arrested_profile_fct_momentum() {
    arrested_profile(three_stages(true), "fct momentum");
}

// ------------------------------------------------------------------ donor form

/// The three-stage setting in the donor form, with or without the momentum correction,
/// which there also adds back the central advection ((12) of `fct_momentum.rs`).
fn donor(momentum: bool) -> FluidParams<f64> {
    FluidParams {
        momentum: MomentumForm::ConservativeDonor,
        ..three_stages(momentum)
    }
}

/// Ritter from the dam in the donor form, nx = 100/200/400: volume to 1e-12, H ≥ 0 at
/// every step, each L1 at most 1.02 × the measured value, and at nx = 400 at most
/// 0.75 × the L1 without the correction (measured 0.56 ×).
#[test]
fn ritter_fct_donor_momentum() {
    // Measured: 1.274e-2 / 6.100e-3 / 3.091e-3 (without: 5.505e-3 at nx = 400; the
    // central form with the correction 2.261e-3).
    let measured = [1.2744e-2, 6.1005e-3, 3.0908e-3];
    let mut last = None;
    for (k, nx) in [100usize, 200, 400].into_iter().enumerate() {
        let r = ritter_run_with::<f64>(nx, donor(true));
        println!("ritter fct donor momentum nx = {nx}: {r:?}");
        assert!(r.mass.abs() <= 1e-12, "volume change {:e}", r.mass);
        assert!(r.min_depth >= 0.0, "min depth {:e}", r.min_depth);
        assert!(r.l1 <= 1.02 * measured[k], "nx = {nx}: L1 {:e}", r.l1);
        last = Some(r);
    }
    let r = last.unwrap();
    let without = ritter_run_with::<f64>(400, donor(false));
    println!("without: {without:?}");
    assert!(
        r.l1 <= 0.75 * without.l1,
        "L1 {:e} against {:e}",
        r.l1,
        without.l1
    );
}

/// Stoker (h_r/h_l = 0.1) in the donor form with the correction, nx = 200/400: H within
/// [h_r, h_l] to 1e-4 m over every node and step, the velocity of the nodes deeper than
/// 1 cm ≥ −5e-4 m/s and at most 1.25 × the exact plateau velocity u_m (the exact
/// maximum; measured 1.15 × at nx = 200, the donor form without the correction 1.12 ×)
/// and below the central form's with the correction (1.55 ×), the plateau within 1 % of
/// 0.3962 m.
#[test]
fn stoker_bounds_fct_donor_momentum() {
    let (hm, um, _, _) = stoker_states(1.0, 0.1, G, StokerSystem::ShallowWater);
    for nx in [200usize, 400] {
        let (lo, hi, ulo, uhi) = stoker_extremes(nx, donor(true));
        let (.., uhi0) = stoker_extremes(nx, donor(false));
        let (.., uhi_central) = stoker_extremes(nx, three_stages(true));
        let r = stoker_run_with(nx, donor(true));
        println!("stoker fct donor momentum nx = {nx}: H in [{lo:.12}, {hi:.12}], u in [{ulo:.3e}, {uhi:.4}] (without {uhi0:.4}, central form {uhi_central:.4}, u_m {um:.4}); {r:?}");
        assert!(lo >= 0.1 - 1e-4, "min H {lo}");
        assert!(hi <= 1.0 + 1e-4, "max H {hi}");
        assert!(ulo >= -5e-4, "min u {ulo}");
        assert!(uhi <= 1.25 * um, "max u {uhi} against u_m {um}");
        assert!(uhi < uhi_central, "max u {uhi} against {uhi_central}");
        assert!((r.1 - hm).abs() <= 0.01 * hm, "plateau {}", r.1);
    }
}

/// The arrested Bingham deposit of [`arrested_profile_fct_momentum`] in the donor form
/// with the correction: u ≡ 0 and H unchanged over 2 s, exactly.
#[test]
fn arrested_profile_fct_donor_momentum() {
    arrested_profile(donor(true), "fct donor momentum");
}
