//! Boulder impacts on structures, kind **conservation**: the impulse a structure's impact
//! log reports is the momentum the boulder lost to it.
//!
//! A boulder (r = 0.25 m, 2600 kg/m³) flies in a dry domain with gravity, far above the
//! bed, and hits a structure: thrown sideways into a vertical face (with a tangential
//! velocity, so the Coulomb-capped tangential spring acts), or dropped onto the top edge
//! of a barrier. Its only other force is its weight, so the structure's impulse must be
//! `J = m (v_end − v_start) + m g T e_z` over the run of length T.
//!
//! | test | norm | threshold |
//! |---|---|---|
//! | `thrown_and_dropped_impulse_is_momentum_change` | \|J_log − J\| / \|J\| per case | 1e-9 (measured ≤ 1e-13) |
//! | same | one impact per case, logged after it ends; normal force peak > 0; rebound away from the face | exact |
//! | `corner_of_a_building_is_one_contact` | a boulder thrown at a footprint corner: impacts logged | exactly 1 |

use debrisflow_kernel::dem::structures::{Face, Impact, StructureTerrain, Structures};
use debrisflow_kernel::dem::{DemLayout, DemParams, NewParticle, Stiffness};
use debrisflow_suite::dem_scenes::{DemBuffers, FlatPlane, UniformFlow};
use std::f64::consts::PI;

const R: f64 = 0.25;
const RHO: f64 = 2600.0;
const G: f64 = 9.81;

/// Runs a boulder from `x0` at `v0` among `faces` for `t_end` s (fluid steps of 1 ms);
/// returns the impacts, the end velocity and the mass.
fn fly(
    faces: &[Face<f64>],
    x0: [f64; 3],
    v0: [f64; 3],
    t_end: f64,
) -> (Vec<Impact<f64>>, [f64; 3], f64) {
    let mut params = DemParams::new(Stiffness::Constant { k_n: 1e7 }, 0.5);
    params.gravity = G;
    params.mu_wall = 0.4;
    let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(1, 64));
    let mut dem = buf.dem(params).unwrap();
    let plane = FlatPlane::<f64>::new(0.0, 100.0);
    let (mut open, mut done) = ([Impact::default(); 4], [Impact::default(); 8]);
    let st = Structures::new(faces, &mut open, &mut done).unwrap();
    let terrain = StructureTerrain {
        terrain: &plane,
        structures: &st,
    };
    dem.insert(
        &terrain,
        NewParticle {
            position: x0,
            velocity: v0,
            radius: R,
            density: RHO,
            element_hint: 0,
        },
    )
    .unwrap();
    let dry = UniformFlow::dry();
    let dt = 1e-3;
    let n = (t_end / dt).round() as usize;
    for k in 0..n {
        dem.advance(&terrain, &dry, k as f64 * dt, dt).unwrap();
    }
    let mut out = Vec::new();
    st.drain(|i| out.push(*i));
    assert_eq!(st.lost(), 0);
    let mut open_n = 0;
    st.for_each_open(|_| open_n += 1);
    assert_eq!(open_n, 0, "impact still in progress at the end");
    let v = dem.velocity(0).unwrap();
    let m = dem.mass(0).unwrap();
    (out, [v[0], v[1], v[2]], m)
}

/// |J_log − m Δv − m g T e_z| / |J_log|.
fn impulse_error(imp: &Impact<f64>, m: f64, v0: [f64; 3], v1: [f64; 3], t: f64) -> f64 {
    let expect = [
        m * (v1[0] - v0[0]),
        m * (v1[1] - v0[1]),
        m * (v1[2] - v0[2]) + m * G * t,
    ];
    let j = imp.impulse;
    let d = ((j[0] - expect[0]).powi(2) + (j[1] - expect[1]).powi(2) + (j[2] - expect[2]).powi(2))
        .sqrt();
    d / (j[0] * j[0] + j[1] * j[1] + j[2] * j[2]).sqrt()
}

#[test]
fn thrown_and_dropped_impulse_is_momentum_change() {
    let wall = Face {
        structure: 0,
        a: [2.0, -5.0],
        b: [2.0, 5.0],
        z_bottom: 0.0,
        z_top: 30.0,
    };
    let barrier = Face {
        structure: 1,
        a: [-5.0, 0.0],
        b: [5.0, 0.0],
        z_bottom: 0.0,
        z_top: 1.0,
    };
    let m_exact = RHO * 4.0 / 3.0 * PI * R * R * R;
    // Thrown at 5 m/s into the wall with 1 m/s along it; dropped from 0.5 m above the
    // barrier's top edge.
    let cases = [
        ("thrown", wall, [1.0, 0.0, 20.0], [5.0, 1.0, 0.0], 0.5),
        ("dropped", barrier, [0.3, 0.0, 1.75], [0.0, 0.0, 0.0], 0.5),
    ];
    for (name, face, x0, v0, t) in cases {
        let (imps, v1, m) = fly(&[face], x0, v0, t);
        assert!((m - m_exact).abs() <= 1e-12 * m_exact);
        assert_eq!(imps.len(), 1, "{name}: {imps:?}");
        let imp = &imps[0];
        let err = impulse_error(imp, m, v0, v1, t);
        println!(
            "{name}: J = {:?} N s, peak F_n = {:.1} N, E_k = {:.2} J, E_n = {:.2} J, {:.4}-{:.4} s: rel err {err:.2e}",
            imp.impulse, imp.peak_normal_force, imp.kinetic_energy, imp.normal_energy, imp.t_start, imp.t_end
        );
        assert!(err <= 1e-9, "{name}: {err:e}");
        assert!(imp.peak_normal_force > 0.0 && imp.kinetic_energy >= imp.normal_energy);
        match name {
            "thrown" => assert!(v1[0] < 0.0 && imp.impulse[0] < 0.0),
            _ => assert!(imp.impulse[2] > 0.0),
        }
    }
}

#[test]
fn corner_of_a_building_is_one_contact() {
    // A 2 m square footprint with its corner at (2, 2), hit diagonally on the corner.
    let c = [[2.0, 2.0], [4.0, 2.0], [4.0, 4.0], [2.0, 4.0]];
    let faces: Vec<Face<f64>> = (0..4)
        .map(|k| Face {
            structure: 7,
            a: c[k],
            b: c[(k + 1) % 4],
            z_bottom: 0.0,
            z_top: 30.0,
        })
        .collect();
    let (imps, v1, m) = fly(&faces, [1.0, 1.0, 20.0], [4.0, 4.0, 0.0], 0.5);
    assert_eq!(imps.len(), 1, "{imps:?}");
    assert_eq!(imps[0].structure, 7);
    let err = impulse_error(&imps[0], m, [4.0, 4.0, 0.0], v1, 0.5);
    assert!(err <= 1e-9, "{err:e}");
}
