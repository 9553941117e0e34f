//! Clear placement of released particles (`kernel/src/release.rs`). Kind of evidence:
//! **behaviour** against the rule of that module and **conservation** (a placed particle
//! starts with no spring energy, so nothing is thrown).
//!
//! | test | scene | criterion |
//! |---|---|---|
//! | `clear_spot_is_kept_bit_for_bit` | one sphere on an empty bed, then one next to it | both `AsDrawn`, positions identical to the drawn ones |
//! | `drawn_onto_each_other_start_clear` | 40 spheres R = 0.5 m all drawn on one spot of a 20 m box | no two closer than R_i + R_j + 1 % R; all rest on the bed (z = R exactly); after 1 s dry with K_N = 1e8 N/m the largest speed is < 1e-6 m/s; the same release without placement throws spheres at > 1 m/s |
//! | `with_flow_takes_the_fluid_velocity_along_the_bed` | a 10 m × 10 m plane z = −0.1 x + 0.05 y, H = 1 m for x ≤ 5 m and dry beyond, q = H (1 + 0.1 x, 0.5 − 0.02 y) | wet release: (vx, vy) equal the linear field at the centre to 1e-12 m/s (P1 interpolation is exact for it) and v · n = 0 to 1e-12 m/s; dry release: v = 0 exactly; position, radius, density unchanged bit for bit |
//! | `no_room_raises_and_falls` | a 1.04 m box holding one R = 0.5 m sphere, a second drawn onto it | `Raised`, resting on top of the first (gap 1 % R); during the fall the kinetic energy never exceeds the potential energy released m g Δz (+1e-9 relative) |

use debrisflow_kernel::dem::{DemLayout, DemParams, NewParticle, Stiffness};
use debrisflow_kernel::fluid::FluidParams;
use debrisflow_kernel::release::{place_clear, with_flow, Placement, CLEARANCE};
use debrisflow_kernel::Real;
use debrisflow_suite::dem_scenes::{still_sphere, BoxTerrain, DemBuffers, UniformFlow};
use debrisflow_suite::grid::{rect, Diagonal};
use debrisflow_suite::run::with_fluid;

const G: f64 = 9.81;

fn params() -> DemParams<f64> {
    let mut p = DemParams::new(Stiffness::Constant { k_n: 1e8 }, 0.3);
    p.mu_particle = 0.5;
    p.mu_bed = 0.5;
    p.mu_wall = 0.5;
    p
}

fn sphere(x: f64, y: f64, r: f64) -> NewParticle<f64> {
    still_sphere([x, y, r], r, 2600.0)
}

fn max_speed(dem: &debrisflow_kernel::dem::Dem<'_, f64, 16>) -> f64 {
    (0..dem.len())
        .map(|i| {
            let v = dem.velocity(i).unwrap();
            (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
        })
        .fold(0.0, f64::max)
}

#[test]
fn clear_spot_is_kept_bit_for_bit() {
    let bx = BoxTerrain::<f64>::new(20.0, 20.0);
    let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(4, 32));
    let mut dem = buf.dem(params()).unwrap();
    for p in [sphere(10.0, 10.0, 0.5), sphere(11.1, 10.0, 0.5)] {
        let (q, how) = place_clear(&dem, &bx, p);
        assert_eq!(how, Placement::AsDrawn);
        assert_eq!(q, p);
        dem.insert(&bx, q).unwrap();
    }
}

/// Places and inserts `n` spheres of radius `r`, all drawn at the centre of the box,
/// with or without the clear placement; returns the placements.
fn drop_on_one_spot(
    dem: &mut debrisflow_kernel::dem::Dem<'_, f64, 16>,
    bx: &BoxTerrain<f64>,
    n: usize,
    r: f64,
    clear: bool,
) -> Vec<Placement> {
    let mut out = Vec::new();
    for k in 0..n {
        // Radii 0.5 ... 0.69 m: a spread of sizes, as from a source.
        let p = sphere(10.0, 10.0, r * (1.0 + 0.01 * k as f64 % 0.4));
        let (q, how) = if clear {
            place_clear(dem, bx, p)
        } else {
            (p, Placement::AsDrawn)
        };
        dem.insert(bx, q).unwrap();
        out.push(how);
    }
    out
}

#[test]
fn drawn_onto_each_other_start_clear() {
    let bx = BoxTerrain::<f64>::new(20.0, 20.0);
    let dry = UniformFlow::dry();
    let n = 40;
    let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(n, 16 * n));
    let mut dem = buf.dem(params()).unwrap();
    let how = drop_on_one_spot(&mut dem, &bx, n, 0.5, true);
    assert_eq!(how[0], Placement::AsDrawn);
    let moved = how
        .iter()
        .filter(|h| matches!(h, Placement::Moved { .. }))
        .count();
    println!("{n} drawn on one spot: {moved} moved sideways, rings {how:?}");
    assert_eq!(moved, n - 1);
    for i in 0..n {
        let (p, r) = (dem.position(i).unwrap(), dem.radius(i).unwrap());
        assert_eq!(p[2], r, "sphere {i} not resting on the bed");
        for j in 0..i {
            let (q, s) = (dem.position(j).unwrap(), dem.radius(j).unwrap());
            let d = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
            assert!(
                d >= r + s + CLEARANCE * r.min(s) * 0.999,
                "{i} and {j}: {d} < {}",
                r + s
            );
        }
    }
    let mut t = 0.0;
    for _ in 0..100 {
        dem.advance(&bx, &dry, t, 0.01).unwrap();
        t += 0.01;
    }
    let v = max_speed(&dem);
    println!("after 1 s: max speed {v:.3e} m/s");
    assert!(v < 1e-6, "max speed {v} m/s");

    // The same release without the placement: overlapped springs throw spheres.
    let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(n, 16 * n));
    let mut raw = buf.dem(params()).unwrap();
    drop_on_one_spot(&mut raw, &bx, 3, 0.5, false);
    let mut vmax: f64 = 0.0;
    let mut t = 0.0;
    for _ in 0..10 {
        let _ = raw.advance(&bx, &dry, t, 0.01);
        t += 0.01;
        vmax = vmax.max(max_speed(&raw));
    }
    println!("without placement, 3 spheres on one spot: max speed {vmax:.1} m/s");
    assert!(vmax > 1.0);
}

#[test]
fn no_room_raises_and_falls() {
    // 1.04 m box: one sphere of radius 0.5 m fills it; the spiral finds no room.
    let bx = BoxTerrain::<f64>::new(1.04, 1.04);
    let dry = UniformFlow::dry();
    let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(2, 32));
    let mut dem = buf.dem(params()).unwrap();
    let r = 0.5;
    dem.insert(&bx, sphere(0.52, 0.52, r)).unwrap();
    let (q, how) = place_clear(&dem, &bx, sphere(0.52, 0.52, r));
    assert_eq!(how, Placement::Raised);
    let expect = r + 2.0 * r + CLEARANCE * r;
    assert!((q.position[2] - expect).abs() <= 1e-12, "{q:?}");
    dem.insert(&bx, q).unwrap();
    let m = dem.mass(1).unwrap();
    let mut t = 0.0;
    let mut worst: f64 = 0.0;
    let z0 = q.position[2];
    for _ in 0..100 {
        dem.advance(&bx, &dry, t, 0.001).unwrap();
        t += 0.001;
        let v = dem.velocity(1).unwrap();
        let ke = 0.5 * m * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
        let drop = z0 - dem.position(1).unwrap()[2];
        let pe = m * G * drop.max(0.0);
        worst = worst.max(ke - pe);
    }
    println!("raised sphere: fell, worst KE - m g dz = {worst:.3e} J");
    assert!(worst <= 1e-9 * m * G * CLEARANCE * r + 1e-9 * m * G * r);
}

#[test]
fn placement_is_the_same_in_f32() {
    // Same rule in f32: the spheres are clear of each other in their own precision.
    let bx = BoxTerrain::<f32>::new(20.0, 20.0);
    let mut buf = DemBuffers::<f32, 16>::new(DemLayout::new(10, 160));
    let mut dem = buf
        .dem(DemParams::new(Stiffness::Constant { k_n: 1e8 }, 0.3))
        .unwrap();
    for _ in 0..10 {
        let p = NewParticle {
            position: [10.0f32, 10.0, 0.5],
            velocity: [0.0; 3],
            radius: 0.5,
            density: 2600.0,
            element_hint: 0,
        };
        let (q, _) = place_clear(&dem, &bx, p);
        dem.insert(&bx, q).unwrap();
    }
    for i in 0..10 {
        for j in 0..i {
            let (p, q) = (dem.position(i).unwrap(), dem.position(j).unwrap());
            let d2: f32 = (0..3).map(|k| (p[k] - q[k]) * (p[k] - q[k])).sum();
            assert!(d2.to_f64().sqrt() >= 1.0, "{i} {j}");
        }
    }
}

#[test]
fn with_flow_takes_the_fluid_velocity_along_the_bed() {
    let grid = rect(
        [0.0, 10.0, 0.0, 10.0],
        10,
        10,
        Diagonal::Alternating,
        [1, 1, 1, 1],
    );
    let (x, y) = grid.coords::<f64>();
    let (gx, gy) = (-0.1, 0.05);
    let zb: Vec<f64> = x
        .iter()
        .zip(&y)
        .map(|(x, y)| 5.0 + gx * x + gy * y)
        .collect();
    let field = |x: f64, y: f64| (1.0 + 0.1 * x, 0.5 - 0.02 * y);
    with_fluid(&grid, &zb, FluidParams::<f64>::default(), |fluid| {
        let (h, qx, qy) = fluid.state_mut();
        for i in 0..h.len() {
            let wet = x[i] <= 5.0;
            let (u, v) = field(x[i], y[i]);
            h[i] = if wet { 1.0 } else { 0.0 };
            qx[i] = h[i] * u;
            qy[i] = h[i] * v;
        }
        let at = |px: f64, py: f64| NewParticle {
            position: [px, py, 5.0 + gx * px + gy * py + 0.6],
            velocity: [7.0, -3.0, 1.0],
            radius: 0.5,
            density: 2600.0,
            element_hint: 0,
        };
        // Wet: the linear field, turned along the bed plane.
        let p = at(2.3, 4.1);
        let q = with_flow(fluid, p);
        let (u, v) = field(2.3, 4.1);
        assert!((q.velocity[0] - u).abs() < 1e-12, "{:?}", q.velocity);
        assert!((q.velocity[1] - v).abs() < 1e-12, "{:?}", q.velocity);
        // Bed normal ∝ (−gx, −gy, 1): the release velocity lies in the bed plane.
        let vn = -gx * q.velocity[0] - gy * q.velocity[1] + q.velocity[2];
        assert!(vn.abs() < 1e-12, "v.n = {vn}");
        assert_eq!(
            (q.position, q.radius, q.density),
            (p.position, p.radius, p.density)
        );
        // Dry: at rest.
        let q = with_flow(fluid, at(8.0, 5.0));
        assert_eq!(q.velocity, [0.0; 3]);
    });
}
