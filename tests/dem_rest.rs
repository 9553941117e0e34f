//! Resting (sleeping) particles (`DemParams::rest_speed`, kernel `dem` module doc,
//! "Resting particles"). Kind of evidence: **behaviour** (a deposit goes to rest and then
//! costs no sub-step and changes no bit; an impact and a starting flow wake it), **accuracy
//! against the same run with resting disabled** (rebound velocity, drag-driven motion),
//! **energy** (no sleep or wake transition adds energy) and **regression** (bit
//! reproducibility; the cell grid and the all-pairs oracle agree with resting on).
//!
//! Marbles R = 12.5 mm, ρ_p = 2500 kg/m³, K_N = 1e5 N/m, e = 0.3, μ_f = 0.5, dry unless
//! said otherwise. Rest defaults: 0.01 m/s for 0.5 s, wake on a 2 % change of the fluid
//! force.

use debrisflow_kernel::dem::{Dem, DemLayout, DemParams, NewParticle, Stiffness};
use debrisflow_suite::dem_scenes::{
    hash01, still_sphere, AllPairs, BoxTerrain, DemBuffers, FlatPlane, UniformFlow,
};

const R: f64 = 0.0125;
const D: f64 = 2.0 * R;
const K_N: f64 = 1e5;
const RHO_P: f64 = 2500.0;
const G: f64 = 9.81;

fn params(ct_ratio: f64) -> DemParams<f64> {
    let mut p = DemParams::new(Stiffness::Constant { k_n: K_N }, 0.3);
    p.ct_ratio = ct_ratio;
    p
}

fn ball(x: f64, y: f64, z: f64, v: [f64; 3]) -> NewParticle<f64> {
    NewParticle {
        position: [x, y, z],
        velocity: v,
        radius: R,
        density: RHO_P,
        element_hint: 0,
    }
}

/// A 5 × 5 × 4 pile (100 marbles) dropped into a 6 d box, as in `dem_pile.rs`.
const NP: usize = 100;
const LB: f64 = 6.0 * D;
fn fill(dem: &mut Dem<'_, f64, 16>, bx: &BoxTerrain<f64>) {
    for k in 0..NP {
        let (ix, iy, iz) = (k % 5, (k / 5) % 5, k / 25);
        let jx = (hash01(3 * k as u64) - 0.5) * 0.02 * D;
        let jy = (hash01(3 * k as u64 + 1) - 0.5) * 0.02 * D;
        let shift = if iz % 2 == 1 { 0.52 * D } else { 0.0 };
        let x = R + 0.03 * D + shift + ix as f64 * 1.04 * D + jx;
        let y = R + 0.03 * D + shift + iy as f64 * 1.04 * D + jy;
        let z = R + 0.1 * D + iz as f64 * 1.1 * D;
        dem.insert(bx, ball(x, y, z, [0.0; 3])).unwrap();
    }
}

/// Mechanical energy of a dry scene in the box (or on the plane z = 0 inside it):
/// kinetic + gravitational `m g z` + the elastic energy of the normal springs
/// (`½ K_N δ²`, bed, walls and pairs, from positions) and of the tangential
/// springs (`½ K_T |ξ|²`, from the contact histories), J.
fn energy(dem: &Dem<'_, f64, 16>) -> f64 {
    let n = dem.len();
    let kt = dem.params().kt_ratio * K_N;
    let mut e = dem.kinetic_energy();
    let p: Vec<[f64; 3]> = (0..n).map(|i| dem.position(i).unwrap()).collect();
    for i in 0..n {
        let m = dem.mass(i).unwrap();
        e += m * G * p[i][2];
        for d in [
            R - p[i][2],
            R - p[i][0],
            R - p[i][1],
            p[i][0] + R - LB,
            p[i][1] + R - LB,
        ] {
            if d > 0.0 {
                e += 0.5 * K_N * d * d;
            }
        }
        for j in i + 1..n {
            let d2: f64 = (0..3).map(|k| (p[i][k] - p[j][k]).powi(2)).sum();
            if d2 < D * D {
                let d = D - d2.sqrt();
                e += 0.5 * K_N * d * d;
            }
        }
        for c in dem.contacts(i).unwrap() {
            let xi = c.displacement();
            e += 0.5 * kt * (xi[0] * xi[0] + xi[1] * xi[1] + xi[2] * xi[2]);
        }
    }
    e
}

/// A dry pile (with a tangential dashpot C_T = C_N, and without, as in the paper) settles
/// and goes to rest; while every particle rests an `advance` takes **no sub-step** and
/// leaves the digest bit-identical. Norms: all 100 at rest within 3 s; digest unchanged
/// over 100 further fluid steps; 0 sub-steps each.
#[test]
fn pile_goes_to_rest_and_stays_bit_identical() {
    for ct in [1.0, 0.0] {
        let bx = BoxTerrain::<f64>::new(LB, LB);
        let dry = UniformFlow::dry();
        let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(NP, 8 * NP));
        let mut dem = buf.dem(params(ct)).unwrap();
        fill(&mut dem, &bx);
        let dt = 0.01;
        let mut t = 0.0;
        let mut all_at = None;
        let mut substeps = 0u64;
        for k in 0..300 {
            let rep = dem.advance(&bx, &dry, t, dt).unwrap();
            substeps += rep.substeps as u64;
            t += dt;
            if rep.resting as usize == NP {
                all_at = Some(k);
                break;
            }
        }
        let at = all_at.unwrap_or_else(|| {
            panic!(
                "C_T/C_N = {ct}: only {} of {NP} at rest after {t:.2} s (KE {:.3e} J)",
                dem.resting_count(),
                dem.kinetic_energy()
            )
        });
        let d0 = dem.digest();
        let e0 = energy(&dem);
        for _ in 0..100 {
            let rep = dem.advance(&bx, &dry, t, dt).unwrap();
            t += dt;
            assert_eq!(rep.substeps, 0);
            assert_eq!(rep.resting as usize, NP);
        }
        assert_eq!(dem.digest(), d0);
        assert_eq!(dem.kinetic_energy(), 0.0);
        println!(
            "pile C_T/C_N = {ct}: all {NP} at rest after {:.2} s ({substeps} sub-steps); then 100 fluid steps with 0 sub-steps, digest unchanged; E = {e0:.6e} J",
            (at + 1) as f64 * dt
        );
    }
}

/// One marble at rest on a flat bed; run `f(resting?)` scenarios with and without resting.
fn resting_target(rest: bool) -> (DemBuffers<f64, 16>, DemParams<f64>) {
    let mut p = params(1.0);
    if !rest {
        p.rest_speed = 0.0;
    }
    (DemBuffers::<f64, 16>::new(DemLayout::new(2, 32)), p)
}

/// A marble resting on the bed is hit from above by a second one falling at 1 m/s: the
/// impact wakes it, and the impactor's rebound velocity matches the run with resting
/// disabled (where the target, settled for the same time, is awake). Norm: rebound
/// vertical velocity within 1e-3 m/s (0.1 % of the impact speed) and the target's
/// position within 1 µm, 0.1 s after the impact.
#[test]
fn impact_wakes_resting_particle_like_without_resting() {
    let plane = FlatPlane::new(0.0, 10.0);
    let dry = UniformFlow::dry();
    let mut out = Vec::new();
    for rest in [true, false] {
        let (mut buf, p) = resting_target(rest);
        let mut dem = buf.dem(p).unwrap();
        dem.insert(&plane, ball(0.0, 0.0, R * 1.01, [0.0; 3]))
            .unwrap();
        let dt = 0.01;
        let mut t = 0.0;
        for _ in 0..100 {
            dem.advance(&plane, &dry, t, dt).unwrap();
            t += dt;
        }
        assert_eq!(dem.is_resting(0).unwrap(), rest, "target at rest: {rest}");
        // The impactor just above the target, falling at 1 m/s.
        let z0 = dem.position(0).unwrap()[2];
        dem.insert(&plane, ball(0.0, 0.0, z0 + D + 0.002, [0.0, 0.0, -1.0]))
            .unwrap();
        let mut woken = 0;
        let mut vz_max: f64 = -1.0;
        for _ in 0..10 {
            let rep = dem.advance(&plane, &dry, t, dt).unwrap();
            woken += rep.woken;
            t += dt;
            vz_max = vz_max.max(dem.velocity(1).unwrap()[2]);
        }
        if rest {
            assert!(woken >= 1, "the impact did not wake the target");
        }
        out.push((vz_max, dem.position(0).unwrap(), dem.position(1).unwrap()));
    }
    let (a, b) = (out[0], out[1]);
    let dz0 = (a.1[2] - b.1[2]).abs();
    println!(
        "impact: rebound vz {:.6} m/s (resting) vs {:.6} m/s (no resting), diff {:.2e}; target z diff {dz0:.2e} m",
        a.0,
        b.0,
        (a.0 - b.0).abs()
    );
    assert!(a.0 > 0.05, "no rebound: {}", a.0);
    assert!((a.0 - b.0).abs() < 1e-3);
    assert!(dz0 < 1e-6);
}

/// A marble settled in still water (1 m deep) goes to rest; the flow then starts at
/// 1 m/s: the marble wakes in the first fluid step and is dragged downstream like the one
/// that never slept. Norm: woken in the first step; x displacement after 1 s within 1 %
/// of the no-resting run's (and > 1 cm).
#[test]
fn starting_flow_wakes_and_drags() {
    let plane = FlatPlane::new(0.0, 10.0);
    let still = UniformFlow::new(1.0, 1.0, 0.0, 0.0);
    let flow = UniformFlow::new(1.0, 1.0, 1.0, 0.0);
    let mut dx = Vec::new();
    for rest in [true, false] {
        let (mut buf, p) = resting_target(rest);
        let mut dem = buf.dem(p).unwrap();
        dem.insert(&plane, ball(0.0, 0.0, R * 1.01, [0.0; 3]))
            .unwrap();
        let dt = 0.01;
        let mut t = 0.0;
        for _ in 0..100 {
            dem.advance(&plane, &still, t, dt).unwrap();
            t += dt;
        }
        assert_eq!(dem.is_resting(0).unwrap(), rest);
        let x0 = dem.position(0).unwrap()[0];
        let rep = dem.advance(&plane, &flow, t, dt).unwrap();
        t += dt;
        if rest {
            assert_eq!(rep.woken, 1);
            assert!(rep.substeps > 0);
        }
        for _ in 1..100 {
            dem.advance(&plane, &flow, t, dt).unwrap();
            t += dt;
        }
        assert!(!dem.is_resting(0).unwrap());
        dx.push(dem.position(0).unwrap()[0] - x0);
    }
    println!(
        "flow start: dx = {:.6} m (resting) vs {:.6} m (no resting), rel diff {:.2e}",
        dx[0],
        dx[1],
        (dx[0] - dx[1]).abs() / dx[1]
    );
    assert!(dx[1] > 0.01);
    assert!((dx[0] - dx[1]).abs() < 0.01 * dx[1]);
}

/// No sleep or wake transition adds energy. A dry pile (C_T = C_N) is run to rest in
/// steps of 2 ms, recording the mechanical energy E (kinetic + gravity + elastic) after
/// each step; the same run without resting gives the largest rise of E over a step from
/// the time integration alone, ε. Then every particle is woken (`set_velocity` to 0) and
/// the pile is run for 0.2 s more. Norms: over every step where particles were put to
/// rest, E rises by at most ε; waking changes E by exactly 0; after waking E never
/// exceeds its value at the wake by more than ε.
#[test]
fn energy_never_increases_across_sleep_and_wake() {
    let bx = BoxTerrain::<f64>::new(LB, LB);
    let dry = UniformFlow::dry();
    let dt = 0.002;
    let steps = 1000;
    let run = |rest: bool, buf: &mut DemBuffers<f64, 16>| -> (Vec<f64>, Vec<u32>) {
        let mut p = params(1.0);
        if !rest {
            p.rest_speed = 0.0;
        }
        let mut dem = buf.dem(p).unwrap();
        fill(&mut dem, &bx);
        let mut t = 0.0;
        let mut e = vec![energy(&dem)];
        let mut resting = vec![0];
        for _ in 0..steps {
            let rep = dem.advance(&bx, &dry, t, dt).unwrap();
            t += dt;
            e.push(energy(&dem));
            resting.push(rep.resting);
        }
        (e, resting)
    };
    let mut b0 = DemBuffers::<f64, 16>::new(DemLayout::new(NP, 8 * NP));
    let (e_ref, _) = run(false, &mut b0);
    // Skip the free fall (the first contacts' discrete energy error is not the question).
    let settle = 250;
    let eps = e_ref[settle..]
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(0.0, f64::max);
    let mut b1 = DemBuffers::<f64, 16>::new(DemLayout::new(NP, 8 * NP));
    let (e, resting) = run(true, &mut b1);
    let mut transitions = 0;
    let mut worst: f64 = f64::NEG_INFINITY;
    for k in 1..e.len() {
        if resting[k] != resting[k - 1] {
            transitions += 1;
            worst = worst.max(e[k] - e[k - 1]);
        }
    }
    assert!(transitions > 0);
    assert!(
        worst <= eps.max(0.0),
        "energy rose by {worst:.3e} J over a sleep step (integration alone: {eps:.3e} J)"
    );
    // Wake everything from rest and watch E.
    let mut dem = {
        let mut p = params(1.0);
        p.rest_speed = 0.01;
        let mut d = b1.dem(p).unwrap();
        fill(&mut d, &bx);
        let mut t = 0.0;
        for _ in 0..steps {
            d.advance(&bx, &dry, t, dt).unwrap();
            t += dt;
        }
        d
    };
    let n_rest = dem.resting_count();
    let e_sleep = energy(&dem);
    for i in 0..NP {
        dem.set_velocity(i, [0.0; 3]).unwrap();
    }
    let e_wake = energy(&dem);
    assert_eq!(e_wake, e_sleep);
    let mut t = steps as f64 * dt;
    let mut rise: f64 = f64::NEG_INFINITY;
    for _ in 0..100 {
        dem.advance(&bx, &dry, t, dt).unwrap();
        t += dt;
        rise = rise.max(energy(&dem) - e_wake);
    }
    println!(
        "after wake: KE {:.3e} J, E - E_wake = {:.3e} J, resting {}",
        dem.kinetic_energy(),
        energy(&dem) - e_wake,
        dem.resting_count()
    );
    println!(
        "energy: {transitions} steps with sleep transitions, largest rise over them {worst:.3e} J; integration alone up to {eps:.3e} J per step; {n_rest} woken at E = {e_wake:.6e} J, largest rise after {rise:.3e} J"
    );
    assert!(n_rest > 0);
    assert!(rise <= eps.max(0.0), "rise after wake {rise:.3e} J");
}

/// Resting on: the run is bit-reproducible, and the Verlet list, the cell grid rebuilt
/// every sub-step and the all-pairs oracle give identical digests and reports through
/// sleeping and an impact that wakes part of the pile. Norm: digest equality.
#[test]
fn determinism_and_oracle_with_resting() {
    let bx = BoxTerrain::<f64>::new(LB, LB);
    let dry = UniformFlow::dry();
    let mut bufs: Vec<DemBuffers<f64, 16>> = (0..4)
        .map(|_| DemBuffers::new(DemLayout::new(NP + 1, 8 * NP)))
        .collect();
    let mut it = bufs.iter_mut();
    let mut p0 = params(1.0);
    p0.skin_ratio = 0.0;
    let mut dems = [
        it.next().unwrap().dem(params(1.0)).unwrap(),
        it.next().unwrap().dem(params(1.0)).unwrap(),
        it.next().unwrap().dem(p0).unwrap(),
        it.next().unwrap().dem(params(1.0)).unwrap(),
    ];
    for d in dems.iter_mut() {
        fill(d, &bx);
    }
    let mut pairs = AllPairs::default();
    let dt = 0.01;
    let mut t = 0.0;
    let mut max_rest = 0;
    let mut woken = 0;
    for k in 0..250 {
        if k == 200 {
            // A marble dropped onto the pile at 0.5 m/s.
            for d in dems.iter_mut() {
                d.insert(&bx, ball(LB / 2.0, LB / 2.0, 6.0 * D, [0.0, 0.0, -0.5]))
                    .unwrap();
            }
        }
        let mut reps = Vec::new();
        for (a, d) in dems.iter_mut().enumerate() {
            reps.push(if a == 3 {
                d.advance_with(&bx, &dry, t, dt, &mut pairs).unwrap()
            } else {
                d.advance(&bx, &dry, t, dt).unwrap()
            });
        }
        t += dt;
        for a in 1..4 {
            assert_eq!(reps[a], reps[0], "report {a} at t = {t}");
            assert_eq!(dems[a].digest(), dems[0].digest(), "digest {a} at t = {t}");
        }
        max_rest = max_rest.max(reps[0].resting);
        if k >= 200 {
            woken += reps[0].woken;
        }
    }
    println!("determinism: identical digests; up to {max_rest} at rest, {woken} woken by the drop");
    assert!(max_rest as usize > NP / 2);
    assert!(woken > 0);
}

/// A long fluid step (a dry start) is not stepped in full once everything rests: one
/// `advance` of 5 s for a marble dropped from 2 mm. Norms: at rest at the end; fewer
/// than a fifth of the sub-steps of the run without resting; resting position within
/// 1 µm of that run's.
#[test]
fn long_fluid_step_stops_when_all_rest() {
    let plane = FlatPlane::new(0.0, 10.0);
    let dry = UniformFlow::dry();
    let mut out = Vec::new();
    for rest in [true, false] {
        let (mut buf, p) = resting_target(rest);
        let mut dem = buf.dem(p).unwrap();
        dem.insert(&plane, ball(0.0, 0.0, R + 0.002, [0.0; 3]))
            .unwrap();
        let rep = dem.advance(&plane, &dry, 0.0, 5.0).unwrap();
        assert_eq!(rep.resting, rest as u32);
        out.push((rep.substeps, dem.position(0).unwrap()));
    }
    let dz = (out[0].1[2] - out[1].1[2]).abs();
    println!(
        "long step: {} sub-steps (resting) vs {} (no resting); z diff {dz:.2e} m",
        out[0].0, out[1].0
    );
    assert!(out[0].0 * 5 < out[1].0);
    assert!(dz < 1e-6);
}

/// A boulder (R = 0.5 m, 2600 kg/m³) on a flat bed under 2 m of water flowing at
/// 0.2 m/s: the drag at rest, ½ ρ C_d π R² u² = 6.9 N, is far inside the friction limit
/// ½ μ_bed W_b = 2.1 kN, so the boulder goes to rest while the water moves, and its drag
/// still reaches the fluid. Then the flow jumps to 10 m/s (drag 8.6 kN > μ W_b = 4.1 kN):
/// it wakes and slides. Norms: resting after 2 s; while resting, its drag impulse over a
/// 10 ms step equals the closed form × 10 ms to 1e-12 relative, in x only; woken in the
/// first fast step, moved > 1 cm downstream within 1 s.
#[test]
fn held_in_moving_fluid_rests_and_drags_the_fluid() {
    let plane = FlatPlane::new(0.0, 50.0);
    let slow = UniformFlow::new(2.0, 2.0, 0.2, 0.0);
    let fast = UniformFlow::new(2.0, 2.0, 10.0, 0.0);
    let mut p = DemParams::new(Stiffness::Constant { k_n: 1e8 }, 0.3);
    p.ct_ratio = 1.0;
    let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(1, 16));
    let mut dem = buf.dem(p).unwrap();
    let r = 0.5;
    dem.insert(&plane, still_sphere([0.0, 0.0, r], r, 2600.0))
        .unwrap();
    let dt = 0.01;
    let mut t = 0.0;
    for _ in 0..200 {
        dem.advance(&plane, &slow, t, dt).unwrap();
        t += dt;
    }
    assert!(dem.is_resting(0).unwrap(), "not resting in slow flow");
    let rep = dem.advance(&plane, &slow, t, dt).unwrap();
    t += dt;
    assert_eq!(rep.substeps, 0);
    let (j, _, _) = dem.drag_impulse(0).unwrap();
    let f = 0.5 * 1000.0 * 0.44 * std::f64::consts::PI * r * r * 0.2 * 0.2;
    println!(
        "resting in 0.2 m/s: drag impulse {:.6e} N s, closed form {:.6e}",
        j[0],
        f * dt
    );
    assert!((j[0] - f * dt).abs() <= 1e-12 * f * dt, "{j:?}");
    assert_eq!((j[1], j[2]), (0.0, 0.0));
    let x0 = dem.position(0).unwrap()[0];
    let rep = dem.advance(&plane, &fast, t, dt).unwrap();
    t += dt;
    assert_eq!(rep.woken, 1);
    for _ in 1..100 {
        dem.advance(&plane, &fast, t, dt).unwrap();
        t += dt;
    }
    let dx = dem.position(0).unwrap()[0] - x0;
    println!("10 m/s: woken, slid {dx:.3} m in 1 s");
    assert!(dx > 0.01);
}

/// A pile held as a whole in moving water: a boulder of R = 0.5 m pressed by the flow
/// against one of R = 1.5 m (both 2600 kg/m³, on a flat bed, 4 m of water). Closed forms
/// (fully submerged, C_d = 0.44, μ = 0.5): drag ½ ρ C_d π R² u², buoyant weight
/// W_b = (ρ_p − ρ) (4/3) π R³ g. At 5.2 m/s the small boulder's drag (4.67 kN) is beyond
/// its own friction μ W_b = 4.11 kN (alone it slides away), while the pair's net drag
/// (46.7 kN) is inside half the friction under the pair, ½ μ ΣW_b = 57.5 kN. Norms:
/// - alone, the small boulder slides more than 0.5 m in 3 s and never rests;
/// - against the large one both are resting after 3 s; while resting, each one's drag
///   impulse over a 10 ms step equals its closed form × 10 ms to 1e-12 relative;
/// - at 5.21 m/s (a force change of 18 N, below the wake threshold 2 % m g = 267 N) both
///   stay resting: the small one is still held only by its group;
/// - at 6.0 m/s from the start (net drag 62.2 kN > 57.5 kN: calm, but not held with the
///   margin) neither rests within 3 s.
#[test]
fn pile_held_as_a_group_rests_in_moving_water() {
    let (rs, rl, rho_p, rho, mu) = (0.5, 1.5, 2600.0, 1000.0, 0.5);
    let drag = |r: f64, u: f64| 0.5 * rho * 0.44 * std::f64::consts::PI * r * r * u * u;
    let wb = |r: f64| (rho_p - rho) * 4.0 / 3.0 * std::f64::consts::PI * r * r * r * G;
    let u = 5.2;
    assert!(drag(rs, u) > mu * wb(rs));
    assert!(drag(rs, u) + drag(rl, u) <= 0.5 * mu * (wb(rs) + wb(rl)));
    assert!(drag(rs, 6.0) + drag(rl, 6.0) > 0.5 * mu * (wb(rs) + wb(rl)));
    // Alone: slides.
    let alone = held_pair(u, false, u);
    let dx = alone.x_end + rs + rl - 1e-3;
    println!(
        "alone at {u} m/s: slid {dx:.2} m, resting {:?}",
        alone.rest_end
    );
    assert!(dx > 0.5 && !alone.rest_end[0]);
    // Against the large one: held as a pair, and the drag still reaches the fluid.
    let pair = held_pair(u, true, 5.21);
    println!(
        "pair at {u} m/s: resting {:?}; drag impulses {:.6e}, {:.6e} N s against {:.6e}, {:.6e}; at 5.21 m/s resting {:?}",
        pair.rest_held, pair.jx[0], pair.jx[1], drag(rs, u) * 0.01, drag(rl, u) * 0.01, pair.rest_end
    );
    assert_eq!(pair.rest_held, [true, true]);
    for (k, r) in [rs, rl].into_iter().enumerate() {
        let f = drag(r, u) * 0.01;
        assert!((pair.jx[k] - f).abs() <= 1e-12 * f, "{k}: {:?}", pair.jx);
    }
    assert_eq!(pair.rest_end, [true, true]);
    // Calm but not held with the margin: stays awake.
    let fast = held_pair(6.0, true, 6.0);
    println!("pair at 6.0 m/s: resting {:?}", fast.rest_held);
    assert_eq!(fast.rest_held, [false, false]);
}

/// What [`pile_held_as_a_group_rests_in_moving_water`] observes of a run: 3 s in a flow
/// `u` (m/s), one more 10 ms step, then 1 s at `u_end`.
struct HeldPair {
    rest_held: [bool; 2],
    jx: [f64; 2],
    rest_end: [bool; 2],
    x_end: f64,
}

/// The parameters of the held-pair runs: constant stiffness 1e8 N/m, μ 0.3, a tangential
/// dashpot.
fn held_pair_params() -> DemParams<f64> {
    let mut p = DemParams::new(Stiffness::Constant { k_n: 1e8 }, 0.3);
    p.ct_ratio = 1.0;
    p
}

/// Inserts the 1 m boulder on the bed of `plane`, 1 mm into the 3 m one at the origin,
/// and that one when `pair`.
fn insert_held_pair(dem: &mut Dem<'_, f64, 16>, plane: &FlatPlane<f64>, pair: bool) {
    let (rs, rl, rho_p) = (0.5, 1.5, 2600.0);
    dem.insert(plane, still_sphere([-(rs + rl) + 1e-3, 0.0, rs], rs, rho_p))
        .unwrap();
    if pair {
        dem.insert(plane, still_sphere([0.0, 0.0, rl], rl, rho_p))
            .unwrap();
    }
}

fn held_pair(u: f64, pair: bool, u_end: f64) -> HeldPair {
    let plane = FlatPlane::<f64>::new(0.0, 50.0);
    let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(2, 16));
    let mut dem = buf.dem(held_pair_params()).unwrap();
    insert_held_pair(&mut dem, &plane, pair);
    let n = dem.len();
    let resting = |dem: &Dem<'_, f64, 16>| {
        let mut r = [false; 2];
        for (k, x) in r.iter_mut().enumerate().take(n) {
            *x = dem.is_resting(k).unwrap();
        }
        r
    };
    let (dt, mut t) = (0.01, 0.0);
    let flow = UniformFlow::new(4.0, 4.0, u, 0.0);
    for _ in 0..300 {
        dem.advance(&plane, &flow, t, dt).unwrap();
        t += dt;
    }
    let rest_held = resting(&dem);
    dem.advance(&plane, &flow, t, dt).unwrap();
    t += dt;
    let mut jx = [0.0; 2];
    for (k, j) in jx.iter_mut().enumerate().take(n) {
        *j = dem.drag_impulse(k).unwrap().0[0];
    }
    let flow = UniformFlow::new(4.0, 4.0, u_end, 0.0);
    for _ in 0..100 {
        dem.advance(&plane, &flow, t, dt).unwrap();
        t += dt;
    }
    HeldPair {
        rest_held,
        jx,
        rest_end: resting(&dem),
        x_end: dem.position(0).unwrap()[0],
    }
}

/// A held boulder woken at the start of a fluid step (its resting partner launched by
/// [`Dem::set_velocity`], the wake propagated through their contact) hands the fluid only
/// the drag it was integrated with over the step, not also the drag at rest it was given
/// when found held (eq 4: counted once). The 3 m boulder of
/// [`pile_held_as_a_group_rests_in_moving_water`], pressed at 5.2 m/s and barely moving in
/// its 10 ms step: its drag impulse must be the drag at rest × Δt within 5 % (twice that
/// when counted twice).
#[test]
fn woken_held_boulder_counts_its_drag_once() {
    let (rl, rho, u) = (1.5, 1000.0, 5.2);
    let plane = FlatPlane::<f64>::new(0.0, 50.0);
    let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(2, 16));
    let mut dem = buf.dem(held_pair_params()).unwrap();
    insert_held_pair(&mut dem, &plane, true);
    let (dt, mut t) = (0.01, 0.0);
    let flow = UniformFlow::new(4.0, 4.0, u, 0.0);
    for _ in 0..300 {
        dem.advance(&plane, &flow, t, dt).unwrap();
        t += dt;
    }
    assert!(dem.is_resting(0).unwrap() && dem.is_resting(1).unwrap());
    dem.set_velocity(0, [0.0, 0.0, 0.0]).unwrap();
    dem.advance(&plane, &flow, t, dt).unwrap();
    assert!(!dem.is_resting(1).unwrap(), "the partner's wake reaches it");
    let at_rest = 0.5 * rho * 0.44 * std::f64::consts::PI * rl * rl * u * u * dt;
    let jx = dem.drag_impulse(1).unwrap().0[0];
    println!("woken 3 m boulder: drag impulse {jx:.6e} N s, drag at rest x dt {at_rest:.6e}");
    assert!(
        (jx - at_rest).abs() <= 0.05 * at_rest,
        "{jx:e} against {at_rest:e}"
    );
}
