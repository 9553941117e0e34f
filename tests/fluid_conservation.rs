//! Fluid verification, kind **conservation**: well-balancing, mass and volume balance.
//!
//! | test | norm | threshold |
//! |---|---|---|
//! | `lake_at_rest_bumps_and_island` | max |u| over nodes; max |η − η0| over wet nodes; max |ΔH| over dry nodes, 1000 steps | 1e-12 m/s, 1e-12 m, 1e-12 m |
//! | `closed_basin_sloshing` | |V(t) − V(0)|/V(0) and min H every step | 1e-12, H ≥ 0 |
//! | `open_boundaries_balance` | |V(t) − V(0) − Σin + Σout| / V(0) every step | 1e-12 |

// Tests index node arrays of the mesh and the fluid by the same node number.
#![allow(clippy::needless_range_loop)]

use debrisflow_kernel::fluid::{BoundaryKind, FluidParams, Forcing};
use debrisflow_suite::grid::{rect, Diagonal};
use debrisflow_suite::run::{run_to, with_fluid};

fn lake_bed(x: f64, y: f64) -> f64 {
    0.3 * (-((x - 0.3).powi(2) + (y - 0.3).powi(2)) / 0.01).exp()
        + 0.8 * (-((x - 0.65).powi(2) + (y - 0.6).powi(2)) / 0.02).exp()
}

/// Lake at rest over a submerged bump and an emerged island (docs/numerics.md §2):
/// 1000 steps, |u| ≤ 1e-12 m/s, η − η0 ≤ 1e-12 m at wet nodes, dry nodes stay dry.
#[test]
fn lake_at_rest_bumps_and_island() {
    for diag in [Diagonal::Slash, Diagonal::Alternating] {
        let g = rect([0.0, 1.0, 0.0, 1.0], 50, 50, diag, [0; 4]);
        let zb: Vec<f64> = (0..g.nodes()).map(|i| lake_bed(g.x[i], g.y[i])).collect();
        let eta0 = 0.5;
        let params = FluidParams::<f64> {
            h_min: 1e-3,
            ..FluidParams::default()
        };
        with_fluid(&g, &zb, params, |fl| {
            let (h, _, _) = fl.state_mut();
            for i in 0..h.len() {
                h[i] = (eta0 - zb[i]).max(0.0);
            }
            let h0: Vec<f64> = fl.depth().to_vec();
            let dry = h0.iter().filter(|&&v| v <= 0.0).count();
            assert!(dry > 50, "island must emerge ({dry} dry nodes)");
            let f = Forcing::default();
            let mut t = 0.0;
            let mut umax: f64 = 0.0;
            for _ in 0..1000 {
                let dt = fl.stable_dt();
                let l = fl.step(t, dt, &f).unwrap();
                t += l.dt_s;
                umax = umax.max(l.max_speed_ms);
            }
            let mut deta: f64 = 0.0;
            let mut ddry: f64 = 0.0;
            for i in 0..h0.len() {
                let hn = fl.depth()[i];
                if h0[i] > 0.0 {
                    deta = deta.max((zb[i] + hn - eta0).abs());
                } else {
                    ddry = ddry.max(hn.abs());
                }
            }
            println!("lake {diag:?}: dry nodes {dry}, t = {t:.3} s, max|u| = {umax:.3e}, max|deta| = {deta:.3e}, max dry H = {ddry:.3e}");
            assert!(umax <= 1e-12, "max |u| = {umax:e}");
            assert!(deta <= 1e-12, "max |eta - eta0| = {deta:e}");
            assert!(ddry <= 1e-12, "dry node depth = {ddry:e}");
        });
    }
}

/// Closed basin, sloshing over a sloping bed that dries and wets: volume conserved to
/// 1e-12 relative and H ≥ 0 at every step (continuity as limited transfers).
#[test]
fn closed_basin_sloshing() {
    let g = rect([0.0, 2.0, 0.0, 1.0], 60, 30, Diagonal::Alternating, [0; 4]);
    let zb: Vec<f64> = (0..g.nodes())
        .map(|i| 0.2 * g.x[i] + 0.05 * (6.0 * g.y[i]).sin())
        .collect();
    let params = FluidParams::<f64> {
        h_min: 1e-4,
        ..FluidParams::default()
    };
    with_fluid(&g, &zb, params, |fl| {
        let (h, _, _) = fl.state_mut();
        for i in 0..h.len() {
            // tilted initial surface: water piled on the left, beach on the right
            let eta = 0.25 - 0.1 * g.x[i];
            h[i] = (eta - zb[i]).max(0.0);
        }
        let v0 = fl.volume();
        let mut worst: f64 = 0.0;
        let mut hmin = f64::MAX;
        let (_, n) = run_to(fl, 0.0, 3.0, &Forcing::default(), |_, l| {
            worst = worst.max((l.volume_m3 - v0).abs() / v0);
            hmin = hmin.min(l.min_depth_m);
        })
        .unwrap();
        println!("sloshing: {n} steps, max rel volume error {worst:.3e}, min H {hmin:.3e}");
        assert!(worst <= 1e-12, "volume error {worst:e}");
        assert!(hmin >= 0.0);
    });
}

/// Open boundaries: inflow hydrograph on the left, free outflow on the right, a stage on
/// part of the top; the volume balance V(t) − V(0) = Σ in − Σ out holds to 1e-12 of V(0)
/// at every step, and the inflow booked equals Σ Q(t_n) Δt_n to 1e-12.
#[test]
fn open_boundaries_balance() {
    use debrisflow_kernel::fluid::Hydrograph;
    let g = rect([0.0, 4.0, 0.0, 1.0], 80, 20, Diagonal::Slash, [1, 2, 0, 3]);
    let zb: Vec<f64> = (0..g.nodes()).map(|i| 0.02 * (4.0 - g.x[i])).collect();
    let mut params = FluidParams::<f64> {
        h_min: 1e-4,
        rheology: Some(debrisflow_kernel::rheology::Rheology::manning(1000.0, 0.02)),
        ..FluidParams::default()
    };
    params.boundary[0] = BoundaryKind::Wall { friction: 0.01 };
    params.boundary[1] = BoundaryKind::Inflow {
        supercritical_depth_m: 0.0,
    };
    params.boundary[2] = BoundaryKind::Outflow;
    params.boundary[3] = BoundaryKind::Stage;
    let pts = [[0.0, 0.0, 0.1], [1.0, 0.05, 0.2], [3.0, 0.02, 0.3]];
    let hyd = Hydrograph::new(&pts).unwrap();
    with_fluid(&g, &zb, params, |fl| {
        let (h, _, _) = fl.state_mut();
        for i in 0..h.len() {
            h[i] = 0.02 * (1.0 - g.x[i] / 4.0).max(0.0);
        }
        let v0 = fl.volume();
        let (mut vin, mut vout) = (0.0, 0.0);
        let mut worst: f64 = 0.0;
        let mut t: f64 = 0.0;
        let mut sed = 0.0;
        let (mut vin_tag, mut q_dt) = (0.0, 0.0);
        while t < 4.0 - 1e-9 {
            let (q, cv) = hyd.at(t);
            let mut f = Forcing::default();
            f.discharge_m3s[1] = q;
            f.cv[1] = cv;
            f.stage_m[3] = 0.03 + 0.01 * (2.0 * t).sin();
            let l = match fl.advance(t, 4.0, &f) {
                Ok(l) => l,
                Err(e) => {
                    let mut best = (0, 0.0);
                    for i in 0..g.nodes() {
                        let (u, v) = fl.velocity(i);
                        let s = (u * u + v * v).sqrt();
                        if s > best.1 {
                            best = (i, s);
                        }
                    }
                    let i = best.0;
                    panic!(
                        "{e:?}: node {i} at ({}, {}) speed {} H {}",
                        g.x[i],
                        g.y[i],
                        best.1,
                        fl.depth()[i]
                    );
                }
            };
            if std::env::var("DBG").is_ok() {
                println!(
                    "t {:.4} dt {:.3e} vmax {:.3e} hmin {:.2e} act {}",
                    l.t_s, l.dt_s, l.max_speed_ms, l.min_depth_m, l.active_elements
                );
            }
            t += l.dt_s;
            vin += l.volume_in_m3.iter().sum::<f64>();
            vin_tag += l.volume_in_m3[1];
            q_dt += q * l.dt_s;
            vout += l.volume_out_m3.iter().sum::<f64>();
            sed += l.sediment_in_m3[1];
            worst = worst.max((l.volume_m3 - v0 - vin + vout).abs() / v0);
        }
        println!("open: V0 {v0:.4e} in {vin:.4e} out {vout:.4e} sediment in {sed:.3e} max imbalance {worst:.3e}");
        println!("inflow tag: booked {vin_tag:.6e} m3, sum Q dt {q_dt:.6e} m3");
        assert!(vin > 0.0 && vout > 0.0);
        assert!(
            (vin_tag - q_dt).abs() <= 1e-12 * q_dt,
            "inflow booked {vin_tag} vs {q_dt}"
        );
        assert!(worst <= 1e-12, "imbalance {worst:e}");
    });
}
