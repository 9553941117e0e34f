//! Fluid verification, kind **behaviour** (rheology): Bingham arrest and yield, steady
//! uniform flow against the friction laws' own solution.
//!
//! | test | norm | threshold |
//! |---|---|---|
//! | `arrested_profile_stays_still` | max |u|, max |H − H0| over 2 s | exactly 0 (yield margin 5 %) |
//! | `thicker_profile_moves` | max |u| | > 1e-3 m/s |
//! | `slump_arrests_on_flat_bed` | L1 of H vs √(2k(x_f − x)); max |u| at the end | ≤ 0.7 % (nx=100), ≤ 0.4 % (nx=200); ≤ 1e-3 m/s |
//! | `layer_below_yield_depth_never_moves` | max |u|, max |ΔH|, 1000 steps | exactly 0 |
//! | `layer_above_yield_depth_moves` | max |u| | > 1e-3 m/s |
//! | `voellmy_layer_below_coulomb_slope_never_moves` | max |u|, max |ΔH|, 1000 steps (μ_C = 0.06 > S); max |u| with μ_C = 0.04 | exactly 0; > 1e-3 m/s |
//! | `steady_uniform_flow_matches_law` | |V − uniform_speed| / uniform_speed | ≤ 1e-6 |

// Tests index node arrays of the mesh and the fluid by the same node number.
#![allow(clippy::needless_range_loop)]

use debrisflow_kernel::fluid::{FluidParams, Forcing};
use debrisflow_kernel::rheology::Rheology;
use debrisflow_suite::exact::bingham_flat;
use debrisflow_suite::grid::{rect, Diagonal};
use debrisflow_suite::run::{rel_l1, run_to, with_fluid};

const G: f64 = 9.81;
const RHO: f64 = 1410.0;
/// k = τy/(ρg) of the slump, m.
const K: f64 = 0.005;
/// Kinematic viscosity of the slump, m²/s.
const NU: f64 = 0.01;
/// Run-out of the lock 0.1 m × 0.2 m: x_f = (3 H L / (2 √(2k)))^{2/3}.
fn xf() -> f64 {
    (3.0 * 0.1 * 0.2 / (2.0 * (2.0 * K).sqrt())).powf(2.0 / 3.0)
}

fn slump_params(yield_factor: f64) -> FluidParams<f64> {
    FluidParams {
        h_min: 1e-4,
        rheology: Some(Rheology::bingham(
            RHO,
            NU * RHO,
            yield_factor * K * RHO * G,
            0.0,
        )),
        ..FluidParams::default()
    }
}

/// Runs the flat-bed strip from `h(x)` for `t_end` s; returns (max |u| seen, max |ΔH|, fluid L1 vs √ profile, final max |u|).
fn flat_run(
    nx: usize,
    yield_factor: f64,
    h: impl Fn(f64) -> f64,
    t_end: f64,
) -> (f64, f64, f64, f64) {
    let g = rect(
        [0.0, 0.6, 0.0, 0.6 * 4.0 / nx as f64],
        nx,
        4,
        Diagonal::Alternating,
        [0; 4],
    );
    let zb = vec![0.0; g.nodes()];
    with_fluid(&g, &zb, slump_params(yield_factor), |fl| {
        let (hh, _, _) = fl.state_mut();
        for i in 0..hh.len() {
            hh[i] = h(g.x[i]);
        }
        let h0 = fl.depth().to_vec();
        let mut umax: f64 = 0.0;
        let mut ulast = 0.0;
        run_to(fl, 0.0, t_end, &Forcing::default(), |_, l| {
            umax = umax.max(l.max_speed_ms);
            ulast = l.max_speed_ms;
        })
        .unwrap();
        let dh = h0
            .iter()
            .zip(fl.depth())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let l1 = rel_l1(fl, |x, _| bingham_flat(x, xf(), K));
        if std::env::var("DBG").is_ok() {
            let mut xw: f64 = 0.0;
            for i in 0..g.nodes() {
                if fl.depth()[i] > 1e-3 {
                    xw = xw.max(g.x[i]);
                }
            }
            println!(
                "  H(0) {:.4} (exact {:.4}), 1 mm contour {xw:.4} (exact {:.4})",
                fl.depth()[g.id(0, 2)],
                bingham_flat(0.0, xf(), K),
                xf() - 1e-6 / (2.0 * K)
            );
            for j in 0..=4 {
                print!(" {:.5}", fl.depth()[g.id(nx / 2, j)]);
            }
            println!();
        }
        (umax, dh, l1, ulast)
    })
}

/// Yield stress of the solver over the profile's k ρ g in the arrest tests. An
/// independent 1D implementation held the profile with 2 %; on the 2D strip (alternating diagonals) 1.02 creeps
/// at 4.4e-5 m/s (nx = 100) because the discrete balance of the √ profile is worst at the
/// two nodes behind the front (up to ~6-20 % in 1D, depending on where the front falls
/// between nodes); 1.05 holds exactly at nx = 100 and 200.
const YIELD_MARGIN: f64 = 1.05;

/// The exact arrested deposit h = √(2k(x_f − x)) with the solver's yield stress 5 % above
/// the profile's ([`YIELD_MARGIN`]) stays exactly still for 2 s (u ≡ 0, H unchanged),
/// nx = 100 and 200.
#[test]
fn arrested_profile_stays_still() {
    for nx in [100, 200] {
        let (umax, dh, _, _) = flat_run(nx, YIELD_MARGIN, |x| bingham_flat(x, xf(), K), 2.0);
        println!("arrested profile nx={nx}: max|u| {umax:.3e}, max|dH| {dh:.3e}");
        assert_eq!(umax, 0.0);
        assert_eq!(dh, 0.0);
    }
}

/// The same profile 5 % thicker (H ∂H/∂x 10 % above the balance, 5 % above the solver's
/// yield with its margin) moves.
#[test]
fn thicker_profile_moves() {
    let (umax, dh, _, _) = flat_run(100, YIELD_MARGIN, |x| 1.05 * bingham_flat(x, xf(), K), 0.5);
    println!("thicker profile: max|u| {umax:.3e}, max|dH| {dh:.3e}");
    assert!(umax > 1e-3, "max|u| {umax}");
}

/// Dam-break slump of a 0.1 m × 0.2 m lock against the left wall arrests close to the
/// exact deposit √(2k(x_f − x)), x_f = 0.448 m (independent 1D implementation: 0.50 % / 0.27 % at
/// N = 100 / 200 after 8 s; measured here 0.60 % / 0.35 %, thresholds 0.7 % / 0.4 %); residual max |u| ≤ 1e-3 m/s.
#[test]
fn slump_arrests_on_flat_bed() {
    for (nx, lim) in [(100, 0.007), (200, 0.004)] {
        let (_, _, l1, ulast) = flat_run(nx, 1.0, |x| if x <= 0.2 { 0.1 } else { 0.0 }, 8.0);
        println!(
            "slump nx={nx}: L1 vs sqrt profile {:.3} %, final max|u| {ulast:.2e}",
            100.0 * l1
        );
        assert!(l1 <= lim, "L1 {l1}");
        assert!(ulast <= 1e-3, "final max|u| {ulast}");
    }
}

fn slope_run(h_layer: f64, steps: usize) -> (f64, f64) {
    slope_run_with(Rheology::bingham(RHO, 0.0362, 25.34, 0.0), h_layer, steps)
}

/// The uniform layer of depth `h_layer` on the 5 % slope in a closed box under `rheo`,
/// `steps` steps: the largest speed seen and the largest depth change.
fn slope_run_with(rheo: Rheology<f64>, h_layer: f64, steps: usize) -> (f64, f64) {
    let s = 0.05;
    let g = rect([0.0, 2.0, 0.0, 1.0], 40, 20, Diagonal::Alternating, [0; 4]);
    let zb: Vec<f64> = (0..g.nodes()).map(|i| s * (2.0 - g.x[i])).collect();
    let params = FluidParams {
        h_min: 1e-4,
        rheology: Some(rheo),
        ..FluidParams::default()
    };
    with_fluid(&g, &zb, params, |fl| {
        let (hh, _, _) = fl.state_mut();
        for v in hh.iter_mut() {
            *v = h_layer;
        }
        let f = Forcing::default();
        let mut umax: f64 = 0.0;
        let mut t = 0.0;
        for _ in 0..steps {
            let dt = fl.stable_dt();
            let l = fl.step(t, dt, &f).unwrap();
            t += l.dt_s;
            umax = umax.max(l.max_speed_ms);
        }
        let dh = fl
            .depth()
            .iter()
            .map(|&v| (v - h_layer).abs())
            .fold(0.0, f64::max);
        (umax, dh)
    })
}

/// A uniform Bingham layer (τy = 25.34 Pa, ρ = 1410) on a 5 % slope in a closed box, 10 %
/// thinner than the yield depth τy/(ρgS) = 3.66 cm, never moves in 1000 steps.
#[test]
fn layer_below_yield_depth_never_moves() {
    let h0 = Rheology::bingham(RHO, 0.0362, 25.34, 0.0).yield_depth(0.05);
    let (umax, dh) = slope_run(0.9 * h0, 1000);
    println!("layer 0.9 h0 (h0 = {h0:.4} m): max|u| {umax:.3e}, max|dH| {dh:.3e}");
    assert_eq!(umax, 0.0);
    assert_eq!(dh, 0.0);
}

/// The same layer 10 % thicker than the yield depth moves.
#[test]
fn layer_above_yield_depth_moves() {
    let h0 = Rheology::bingham(RHO, 0.0362, 25.34, 0.0).yield_depth(0.05);
    let (umax, _) = slope_run(1.1 * h0, 200);
    println!("layer 1.1 h0: max|u| {umax:.3e}");
    assert!(umax > 1e-3);
}

/// Voellmy's Coulomb part arrests like a yield stress (docs/numerics.md §4.5): a 5 cm
/// layer on the 5 % slope with μ_C = 0.06 never moves in 1000 steps (max|u| = 0 and
/// max|ΔH| = 0 exactly), with μ_C = 0.04 it moves.
#[test]
fn voellmy_layer_below_coulomb_slope_never_moves() {
    let (umax, dh) = slope_run_with(Rheology::voellmy(RHO, 0.06, 400.0), 0.05, 1000);
    println!("voellmy mu 0.06 on S 0.05: max|u| {umax:.3e}, max|dH| {dh:.3e}");
    assert_eq!(umax, 0.0);
    assert_eq!(dh, 0.0);
    let (umax, _) = slope_run_with(Rheology::voellmy(RHO, 0.04, 400.0), 0.05, 200);
    println!("voellmy mu 0.04 on S 0.05: max|u| {umax:.3e}");
    assert!(umax > 1e-3);
}

/// Steady uniform flow in a 240 m × 2 m channel on slope S (walls, free slip), started
/// at half the law's speed: after 40 s the mid-channel speed equals
/// `Rheology::uniform_speed(H, S)` to 1e-6 relative (end effects, travelling at
/// ≤ |V| + √(gH) ≈ 2 m/s, have not reached x = 120 m).
#[test]
fn steady_uniform_flow_matches_law() {
    let cases = [
        ("manning", Rheology::manning(1000.0, 0.05), 0.1, 0.05),
        ("bingham", Rheology::bingham(RHO, 5.0, 20.0, 0.0), 0.1, 0.05),
        (
            "bingham+manning",
            Rheology::bingham(RHO, 2.0, 10.0, 0.02),
            0.1,
            0.05,
        ),
        ("cross", Rheology::cross(RHO, 5.0, 20.0, 0.0), 0.1, 0.05),
        (
            "bingham-sheet",
            Rheology::bingham_sheet(RHO, 5.0, 20.0, 0.0),
            0.1,
            0.05,
        ),
    ];
    for (name, rh, h, s) in cases {
        let vu = rh.uniform_speed(h, s);
        let g = rect(
            [0.0, 240.0, 0.0, 2.0],
            240,
            2,
            Diagonal::Alternating,
            [0; 4],
        );
        let zb: Vec<f64> = (0..g.nodes()).map(|i| s * (240.0 - g.x[i])).collect();
        let params = FluidParams {
            h_min: 1e-4,
            rheology: Some(rh),
            ..FluidParams::default()
        };
        let (v, hm) = with_fluid(&g, &zb, params, |fl| {
            let (hh, qx, _) = fl.state_mut();
            for i in 0..hh.len() {
                hh[i] = h;
                qx[i] = 0.5 * h * vu;
            }
            let i = g.id(120, 1);
            let mut n = 0;
            run_to(fl, 0.0, 40.0, &Forcing::default(), |f, l| {
                n += 1;
                if std::env::var("DBG").is_ok() && n % 20 == 0 {
                    println!(
                        "  t {:.2} V {:.9} H {:.9}",
                        l.t_s,
                        f.velocity(i).0,
                        f.depth()[i]
                    );
                }
            })
            .unwrap();
            (fl.velocity(i).0, fl.depth()[i])
        });
        let rel = (v - vu).abs() / vu;
        println!("uniform {name}: V = {v:.9} m/s, law {vu:.9} m/s, rel {rel:.2e}, H {hm:.9}");
        assert!(rel <= 1e-6, "{name}: rel {rel:e}");
    }
}
