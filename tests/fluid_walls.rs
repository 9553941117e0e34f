//! Fluid verification, kind **walls**: the wall shear stress of a
//! `BoundaryKind::Wall { friction }` acts per second, not per step or per stage.
//!
//! The scene: a straight channel 120 m × 1 m on a 1 % slope (Manning n = 0.03,
//! H = 0.1 m), closed at both ends, starting at the uniform-flow speed of the bed law.
//! The middle cross-section (x = 60 m) is out of reach of both ends' waves until
//! t ≈ 35 s, so it behaves like an infinite channel; it relaxes to the steady
//! cross-channel profile within ~10 s and is measured at t = 30 s.
//!
//! | test | norm | threshold |
//! |---|---|---|
//! | `wall_friction_independent_of_courant` | max over the section's nodes of |u(Cr) − u(0.25)| / u_centre(0.25), Cr = 0.5, 1 | 1e-3 |
//! | `wall_friction_independent_of_courant` | wall-row speed / centre speed (the wall acts) | < 0.97 |
//! | `wall_friction_independent_of_courant_graph_form` | the same with `MomentumForm::ConservativeGraph`, Cr = 0.5, 1, low-order and flux-corrected (three stages) | 1e-3 |
//! | `free_slip_keeps_uniform_flow` | max over the section of |u − V_law| / V_law | 1e-6 |
//! | `no_slip_stops_wall_rows` | max |u| of the section's wall nodes | 0 exactly |

// Tests index node arrays of the mesh and the fluid by the same node number.
#![allow(clippy::needless_range_loop)]

use debrisflow_kernel::fluid::{BoundaryKind, FluidParams, FluidScheme, Forcing, MomentumForm};
use debrisflow_kernel::rheology::Rheology;
use debrisflow_suite::grid::{rect, Diagonal};
use debrisflow_suite::run::{run_to, with_fluid};

const LENGTH_M: f64 = 120.0;
const WIDTH_M: f64 = 1.0;
const NX: usize = 480;
const NY: usize = 4;
const SLOPE: f64 = 0.01;
const DEPTH_M: f64 = 0.1;
const MANNING_N: f64 = 0.03;
const END_S: f64 = 30.0;

/// The streamwise velocity, m/s, of the nodes of the middle cross-section (x = 60 m), from
/// the wall at y = 0 to the wall at y = 1 m, at t = `END_S` with side walls of friction
/// `cw` and Courant number `courant`, with the default momentum form.
fn section(cw: f64, courant: f64) -> Vec<f64> {
    section_with(cw, courant, FluidParams::<f64>::default().momentum)
}

/// [`section`] with the momentum form `momentum`.
fn section_with(cw: f64, courant: f64, momentum: MomentumForm) -> Vec<f64> {
    section_numerics(cw, courant, momentum, false)
}

/// [`section_with`], with the flux-corrected scheme, three stages and e = 0.4 where `fct3`,
/// else the default scheme.
fn section_numerics(cw: f64, courant: f64, momentum: MomentumForm, fct3: bool) -> Vec<f64> {
    // Tags: ends (x = 0, x = L) 0, side walls (y = 0, y = W) 1.
    let g = rect(
        [0.0, LENGTH_M, 0.0, WIDTH_M],
        NX,
        NY,
        Diagonal::Alternating,
        [0, 0, 1, 1],
    );
    let zb: Vec<f64> = (0..g.nodes())
        .map(|i| SLOPE * (LENGTH_M - g.x[i]))
        .collect();
    let rheo = Rheology::manning(1000.0, MANNING_N);
    let v_law = rheo.uniform_speed(DEPTH_M, SLOPE);
    let mut params = FluidParams::<f64> {
        h_min: 1e-4,
        courant,
        momentum,
        rheology: Some(rheo),
        ..FluidParams::default()
    };
    if fct3 {
        params.scheme = FluidScheme::Fct;
        params.stages = 3;
        params.lumping = 0.4;
    }
    params.boundary[0] = BoundaryKind::Wall { friction: 0.0 };
    params.boundary[1] = BoundaryKind::Wall { friction: cw };
    with_fluid(&g, &zb, params, |fl| {
        let (h, qx, _) = fl.state_mut();
        for i in 0..h.len() {
            h[i] = DEPTH_M;
            qx[i] = DEPTH_M * v_law;
        }
        run_to(fl, 0.0, END_S, &Forcing::default(), |_, _| {}).expect("run");
        (0..=NY).map(|j| fl.velocity(g.id(NX / 2, j)).0).collect()
    })
}

/// The largest difference between the sections `s` and `reference`, in units of the
/// reference's centre speed.
fn max_rel_diff(s: &[f64], reference: &[f64]) -> f64 {
    let centre = reference[NY / 2];
    s.iter()
        .zip(reference)
        .map(|(a, b)| (a - b).abs() / centre)
        .fold(0.0f64, f64::max)
}

/// The wall stress is integrated implicitly with the bed friction in one solve per stage,
/// so the steady section does not depend on the step: the profiles at Courant 0.5 and 1
/// match the one at 0.25 to 1e-3 of the centre speed, while the wall rows run measurably
/// slower than the centre (< 0.97 of it).
#[test]
fn wall_friction_independent_of_courant() {
    let cw = 0.01;
    let reference = section(cw, 0.25);
    let centre = reference[NY / 2];
    println!("Cr 0.25: {reference:?}");
    let ratio = reference[0] / centre;
    assert!(
        ratio < 0.97,
        "the wall does not act: u_wall/u_centre = {ratio}"
    );
    for courant in [0.5, 1.0] {
        let s = section(cw, courant);
        let worst = max_rel_diff(&s, &reference);
        println!("Cr {courant}: {s:?}, max rel diff {worst:.3e}");
        assert!(worst <= 1e-3, "Cr {courant}: max |du|/u_centre = {worst:e}");
    }
}

/// The bore dissipation of the graph momentum form acts per second too: its steady
/// sections at Courant 0.5 and 1 match the one at 0.25 to 1e-3 of the centre speed, with
/// the low-order scheme (measured 3.8e-7 / 9.4e-7) and with the flux-corrected one, three
/// stages, e = 0.4 (measured 2.7e-7 / 8.3e-7). (The per-step form of the same sensor,
/// `MomentumForm::ConservativeShock`, differs by 6.3e-3 at Courant 0.5; with the bound
/// that keeps the exchange monotone on the unweighted coefficient, the graph form
/// differed by 3.1e-3 at Courant 1.)
#[test]
fn wall_friction_independent_of_courant_graph_form() {
    let graph = MomentumForm::ConservativeGraph;
    for fct3 in [false, true] {
        let reference = section_numerics(0.01, 0.25, graph, fct3);
        println!("graph form, fct3 {fct3}, Cr 0.25: {reference:?}");
        for courant in [0.5, 1.0] {
            let s = section_numerics(0.01, courant, graph, fct3);
            let worst = max_rel_diff(&s, &reference);
            println!("graph form, fct3 {fct3}, Cr {courant}: {s:?}, max rel diff {worst:.3e}");
            assert!(
                worst <= 1e-3,
                "graph form, fct3 {fct3}, Cr {courant}: max |du|/u_centre = {worst:e}"
            );
        }
    }
}

/// C_w = 0 is free slip: the uniform flow keeps the bed law's speed on every row.
#[test]
fn free_slip_keeps_uniform_flow() {
    let v_law = Rheology::manning(1000.0, MANNING_N).uniform_speed(DEPTH_M, SLOPE);
    let s = section(0.0, 0.5);
    let worst = s
        .iter()
        .map(|u| (u - v_law).abs() / v_law)
        .fold(0.0f64, f64::max);
    println!("free slip: {s:?}, V_law {v_law}, max rel diff {worst:.3e}");
    assert!(worst <= 1e-6, "max |u - V_law|/V_law = {worst:e}");
}

/// C_w = +∞ is no slip: the wall nodes do not move.
#[test]
fn no_slip_stops_wall_rows() {
    let s = section(f64::INFINITY, 0.5);
    println!("no slip: {s:?}");
    assert_eq!(s[0], 0.0);
    assert_eq!(s[NY], 0.0);
    assert!(s[NY / 2] > 0.1, "the centre must flow: {}", s[NY / 2]);
}
