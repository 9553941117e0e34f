//! Fluid verification, kind **behaviour** (rheology): Bingham arrest and yield, steady
//! uniform flow against the friction laws' own solution.
//!
//! | test | norm | threshold |
//! |---|---|---|
//! | `arrested_profile_stays_still` | max |u|, max |H − H0| over 1000 steps | exactly 0 (no yield margin) |
//! | `thicker_profile_moves` | max |u| (profile × 1.02) | > 1e-3 m/s |
//! | `static_heap_on_unstructured_mesh_holds` | max |u|, max |ΔH|, 1000 steps (k_h = 0.95 k) | exactly 0 |
//! | `steeper_heap_moves` | max |u| (k_h = 1.05 k) | > 1e-3 m/s |
//! | `oblique_heap_on_unstructured_mesh_holds` | max |u|, max |ΔH|, 1000 steps (k_h = k, no margin) | exactly 0 |
//! | `thicker_oblique_heap_moves` | max |u| (heap × 1.02) | > 1e-3 m/s |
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

/// Runs the flat-bed strip (nx × 4 cells, alternating diagonals, walls) from `h(x)` with
/// the solver's yield stress `yield_factor` × k ρ g for `steps` steps of the stable Δt;
/// returns (max |u| seen, max |ΔH| at the end).
fn flat_steps(nx: usize, yield_factor: f64, h: impl Fn(f64) -> f64, steps: usize) -> (f64, f64) {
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
        steps_still(fl, steps)
    })
}

/// `steps` steps of the stable Δt from rest; (max |u| seen, max |ΔH| at the end).
fn steps_still(fl: &mut debrisflow_kernel::fluid::Fluid<'_, f64>, steps: usize) -> (f64, f64) {
    let h0 = fl.depth().to_vec();
    let f = Forcing::default();
    let mut umax: f64 = 0.0;
    let mut t = 0.0;
    for _ in 0..steps {
        let dt = fl.stable_dt();
        let l = fl.step(t, dt, &f).unwrap();
        t += l.dt_s;
        umax = umax.max(l.max_speed_ms);
    }
    let dh = h0
        .iter()
        .zip(fl.depth())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    (umax, dh)
}

/// The exact arrested deposit h = √(2k(x_f − x)) sampled at the nodes, with the solver's
/// yield stress equal to the profile's (no margin), stays exactly still for 1000 steps
/// (u ≡ 0, H unchanged bit for bit), nx = 100 and 200.
#[test]
fn arrested_profile_stays_still() {
    for nx in [100, 200] {
        let (umax, dh) = flat_steps(nx, 1.0, |x| bingham_flat(x, xf(), K), 1000);
        println!("arrested profile nx={nx}: max|u| {umax:.3e}, max|dH| {dh:.3e}");
        assert_eq!(umax, 0.0);
        assert_eq!(dh, 0.0);
    }
}

/// The same profile 2 % thicker (H ∂H/∂x 4 % above the yield stress) flows: max |u| over
/// 200 steps > 1e-3 m/s, nx = 100 and 200.
#[test]
fn thicker_profile_moves() {
    for nx in [100, 200] {
        let (umax, dh) = flat_steps(nx, 1.0, |x| 1.02 * bingham_flat(x, xf(), K), 200);
        println!("thicker profile nx={nx}: max|u| {umax:.3e}, max|dH| {dh:.3e}");
        assert!(umax > 1e-3, "max|u| {umax}");
    }
}

/// Deterministic offset in [−1, 1) from a node number (a fixed integer hash).
fn jitter(i: usize, salt: u64) -> f64 {
    let mut z = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ salt;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

/// A statically admissible yield-stress heap on an unstructured mesh: the axisymmetric
/// h = √(2k_h(R − r)), R = 0.3 m, with k_h = `k_factor` k, on a 1 m square of 40 × 40
/// cells whose interior nodes are moved by up to 0.3 of a cell in x and y (irregular
/// triangles of every orientation); (max |u| seen, max |ΔH|) after 1000 steps.
fn heap_run(k_factor: f64) -> (f64, f64) {
    let g = jittered_square();
    let zb = vec![0.0; g.nodes()];
    with_fluid(&g, &zb, slump_params(1.0), |fl| {
        let (hh, _, _) = fl.state_mut();
        for i in 0..hh.len() {
            let r = ((g.x[i] - 0.5).powi(2) + (g.y[i] - 0.5).powi(2)).sqrt();
            hh[i] = bingham_flat(r, 0.3, k_factor * K);
        }
        steps_still(fl, 1000)
    })
}

/// The 1 m square of 40 × 40 cells whose interior nodes are moved by up to 0.3 of a cell
/// in x and y (irregular triangles of every orientation), walls all round.
fn jittered_square() -> debrisflow_suite::grid::Grid {
    let n = 40;
    let mut g = rect([0.0, 1.0, 0.0, 1.0], n, n, Diagonal::Alternating, [0; 4]);
    let dx = 1.0 / n as f64;
    for i in 1..n {
        for j in 1..n {
            let id = g.id(i, j);
            g.x[id] += 0.3 * dx * jitter(id, 1);
            g.y[id] += 0.3 * dx * jitter(id, 2);
        }
    }
    g
}

/// A static yield-stress heap against the walls of the jittered square: the exact static
/// profile h = √(2k_h(s_f − s)) along the direction s = x cos 30° + y sin 30°, front at
/// s_f = 0.8 m (so the heap leans on the walls x = 0 and y = 0 and its front crosses the
/// irregular mesh obliquely), with k_h = `k_factor` k and the solver's yield stress k ρ g;
/// (max |u| seen, max |ΔH|) after `steps` steps. Its H² is linear in x and y, so the P1
/// interpolant of H²/2 is exact on every wet element and each element's driving-to-
/// resistance ratio is the cosine of the angle between ∇(H²/2) and ∇H_h (docs/numerics.md
/// §4.4): the heap is in discrete balance on any mesh.
fn oblique_heap(k_factor: f64, steps: usize) -> (f64, f64) {
    let g = jittered_square();
    let zb = vec![0.0; g.nodes()];
    let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    with_fluid(&g, &zb, slump_params(1.0), |fl| {
        let (hh, _, _) = fl.state_mut();
        for i in 0..hh.len() {
            hh[i] = bingham_flat(c * g.x[i] + s * g.y[i], 0.8, k_factor * K);
        }
        steps_still(fl, steps)
    })
}

/// The oblique static heap on the jittered mesh at exactly the solver's yield stress (no
/// margin) holds to round-off for 1000 steps: max |u| = 0 and max |ΔH| = 0 exactly.
#[test]
fn oblique_heap_on_unstructured_mesh_holds() {
    let (umax, dh) = oblique_heap(1.0, 1000);
    println!("oblique heap, k_h = k: max|u| {umax:.3e}, max|dH| {dh:.3e}");
    assert_eq!(umax, 0.0);
    assert_eq!(dh, 0.0);
}

/// The same heap × 1.02 (H|∇H| 4 % above the yield stress) flows: max |u| over 200 steps
/// > 1e-3 m/s.
#[test]
fn thicker_oblique_heap_moves() {
    let (umax, dh) = oblique_heap(1.0404, 200);
    println!("oblique heap x 1.02: max|u| {umax:.3e}, max|dH| {dh:.3e}");
    assert!(umax > 1e-3, "max|u| {umax}");
}

/// The heap with k_h = 0.95 k (statically admissible: H |∇H| 5 % below the yield
/// stress) holds exactly for 1000 steps: max |u| = 0 and max |ΔH| = 0. The exact
/// axisymmetric profile (k_h = k) is not in discrete balance: its H² is not linear on the
/// elements, so its P1 interpolant is not balanced element by element (measured over
/// 1000 steps: k_h = k moves at up to 1.2e-2 m/s, 0.99 k 1.1e-2 m/s, 0.98 k 2e-5 m/s;
/// 0.95 k and 0.9 k hold exactly).
#[test]
fn static_heap_on_unstructured_mesh_holds() {
    let (umax, dh) = heap_run(0.95);
    println!("static heap: max|u| {umax:.3e}, max|dH| {dh:.3e}");
    assert_eq!(umax, 0.0);
    assert_eq!(dh, 0.0);
}

/// The same heap with k_h = 1.05 k (H |∇H| 5 % above the yield stress) moves: max |u| >
/// 1e-3 m/s.
#[test]
fn steeper_heap_moves() {
    let (umax, dh) = heap_run(1.05);
    println!("steeper heap: max|u| {umax:.3e}, max|dH| {dh:.3e}");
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
