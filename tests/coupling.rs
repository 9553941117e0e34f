//! Coupling of fluid and particles (paper eq 4), kind **conservation**.
//!
//! | test | norm | threshold |
//! |---|---|---|
//! | `two_way_exchange_conserves_momentum` | per step, |ΔP_total − ΔP_fluid,own| / P_0 (horizontal, both components) over 300 steps | 1e-12 |
//! | `one_way_leaves_the_fluid_alone` | fluid momentum after 100 steps of a lake at rest | exactly 0 |
//! | `kept_walks_answer_as_fresh_walks` | the bed elements and wall edges of 40,000 contact-gathering queries against a fresh walk's | equal lists |
//!
//! The basin is closed (walls), frictionless (no rheology) and horizontal; the particles
//! are neutrally buoyant and submerged, so the only horizontal forces on them are the drag
//! and their mutual contacts. The fluid's own step changes its momentum through the wall
//! and pressure forces (ΔP_fluid,own, measured by stepping the fluid alone first); the
//! coupled exchange must then add exactly nothing to the total.

use debrisflow_kernel::coupling::CouplingMode;
use debrisflow_kernel::dem::{DemParams, DragLaw, NewParticle, Stiffness};
use debrisflow_kernel::fluid::{Fluid, FluidParams, Forcing};
use debrisflow_kernel::mesh::Mesh;
use debrisflow_kernel::sim::Coupled;
use debrisflow_suite::dem_scenes::DemBuffers;
use debrisflow_suite::grid::{rect, Diagonal};

const RHO: f64 = 1000.0;

/// Horizontal momentum of the particles, kg·m/s.
fn particle_momentum(c: &Coupled<'_, f64>) -> (f64, f64) {
    let dem = c.dem.as_ref().unwrap();
    let mut p = (0.0, 0.0);
    for i in 0..dem.len() {
        let v = dem.velocity(i).unwrap();
        let m = dem.mass(i).unwrap();
        p.0 += m * v[0];
        p.1 += m * v[1];
    }
    p
}

fn fluid_momentum(f: &Fluid<'_, f64>) -> (f64, f64) {
    let (a, b) = f.momentum();
    (RHO * a, RHO * b)
}

/// Runs `steps` coupled steps in the basin, calling `check` with
/// (P_before, ΔP_fluid_own, P_after) each step.
fn basin(
    mode: CouplingMode,
    steps: usize,
    mut check: impl FnMut(f64, (f64, f64), (f64, f64), (f64, f64)),
) {
    let g = rect([0.0, 2.0, 0.0, 2.0], 24, 24, Diagonal::Alternating, [0; 4]);
    let (x, y) = g.coords::<f64>();
    let z = vec![0.0; g.nodes()];
    let ml = Mesh::<f64>::storage_len(g.nodes(), g.elems());
    let (mut mr, mut mu) = (vec![0.0; ml.reals], vec![0u32; ml.indices]);
    let mesh = Mesh::new_checked(&x, &y, &z, &g.tri, &g.tags, &mut mr, &mut mu).unwrap();
    let params = FluidParams::<f64> {
        h_min: 1e-4,
        ..FluidParams::default()
    };
    let fl = Fluid::<f64>::storage_len(g.nodes(), g.elems());
    let (mut fr, mut fu) = (vec![0.0; fl.reals], vec![0u32; fl.indices]);
    let mut fluid = Fluid::new(&mesh, params, &mut fr, &mut fu).unwrap();
    fluid.state_mut().0.fill(0.5);

    let mut dp = DemParams::new(Stiffness::Constant { k_n: 1e5 }, 0.8);
    dp.fluid_density = RHO;
    dp.drag = DragLaw::Constant { cd: 0.44 };
    let mut buf = DemBuffers::<f64, 16>::new(debrisflow_kernel::dem::DemLayout::new(16, 256));
    let mut dem = buf.dem(dp).unwrap();
    let terrain = debrisflow_kernel::coupling::MeshTerrain::new(&mesh, &params.boundary);
    // Two rows heading for each other (contacts) and some moving obliquely.
    for k in 0..8 {
        let (px, vx) = if k < 4 { (0.6, 1.0) } else { (1.4, -0.8) };
        let py = 0.55 + 0.3 * (k % 4) as f64;
        dem.insert(
            &terrain,
            NewParticle {
                position: [px, py, 0.25],
                velocity: [vx, 0.3 - 0.1 * k as f64, 0.0],
                radius: 0.05,
                density: RHO,
                element_hint: 0,
            },
        )
        .unwrap();
    }
    let mut c = Coupled {
        fluid,
        dem: Some(dem),
        mode,
        structures: None,
    };
    let p0 = {
        let p = particle_momentum(&c);
        (p.0 * p.0 + p.1 * p.1).sqrt()
    };
    let f = Forcing::default();
    let mut t = 0.0;
    for _ in 0..steps {
        let pf0 = fluid_momentum(&c.fluid);
        let pp0 = particle_momentum(&c);
        let l = c.fluid.advance(t, 1e9, &f).unwrap();
        let pf1 = fluid_momentum(&c.fluid);
        let own = (pf1.0 - pf0.0, pf1.1 - pf0.1);
        c.advance_particles(t, l.dt_s).unwrap();
        t += l.dt_s;
        let pf2 = fluid_momentum(&c.fluid);
        let pp2 = particle_momentum(&c);
        check(
            p0,
            own,
            (pf0.0 + pp0.0, pf0.1 + pp0.1),
            (pf2.0 + pp2.0, pf2.1 + pp2.1),
        );
    }
}

/// Two-way coupling: each step, the total horizontal momentum changes by exactly the
/// fluid's own change (walls, pressure): |ΔP_total − ΔP_own| / P_0 ≤ 1e-12.
#[test]
fn two_way_exchange_conserves_momentum() {
    let mut worst: f64 = 0.0;
    let mut exchanged: f64 = 0.0;
    basin(CouplingMode::TwoWay, 300, |p0, own, before, after| {
        let ex = (after.0 - before.0 - own.0)
            .abs()
            .max((after.1 - before.1 - own.1).abs());
        worst = worst.max(ex / p0);
        exchanged = exchanged.max(own.0.abs());
    });
    println!("worst momentum defect {worst:.3e} of P0; largest own fluid change {exchanged:.3e}");
    assert!(worst <= 1e-12, "momentum defect {worst:e}");
    // The lake was at rest: it moves only because the particles pushed it.
    assert!(
        exchanged > 0.0,
        "two-way coupling must set the fluid in motion"
    );
}

/// One-way coupling: the particles move through a lake at rest without disturbing it.
#[test]
fn one_way_leaves_the_fluid_alone() {
    basin(CouplingMode::OneWay, 100, |_, own, _, _| {
        assert_eq!(own, (0.0, 0.0));
    });
}

/// The terrain keeps its near-element walks between queries and answers from them while
/// they still hold (`coupling::MeshTerrain`). Six "particles" of radii from 0.05 m (inside
/// an element) to 1.5 m (more elements than a kept walk holds) move in small and large
/// steps over a 10 m × 5 m mesh, visited in turn like the members of a cluster, each query
/// sometimes from the element of the last step; every list of bed elements and wall edges
/// must equal the one a terrain that has kept nothing walks.
#[test]
fn kept_walks_answer_as_fresh_walks() {
    use debrisflow_kernel::coupling::MeshTerrain;
    use debrisflow_kernel::dem::{Locate, Terrain};
    let g = rect([0.0, 10.0, 0.0, 5.0], 40, 20, Diagonal::Alternating, [0; 4]);
    let (x, y) = g.coords::<f64>();
    let z = vec![0.0; g.nodes()];
    let ml = Mesh::<f64>::storage_len(g.nodes(), g.elems());
    let (mut mr, mut mu) = (vec![0.0; ml.reals], vec![0u32; ml.indices]);
    let mesh = Mesh::new_checked(&x, &y, &z, &g.tri, &g.tags, &mut mr, &mut mu).unwrap();
    let boundary = FluidParams::<f64>::default().boundary;
    let kept = MeshTerrain::new(&mesh, &boundary);
    let lists = |t: &MeshTerrain<'_, '_, f64>, e: u32, px: f64, py: f64, r: f64| {
        let (mut bed, mut walls) = (Vec::new(), Vec::new());
        t.for_each_bed_triangle(e, px, py, r, |id, _| bed.push(id));
        t.for_each_wall(e, px, py, r, |id, _, _| walls.push(id));
        (bed, walls)
    };
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let radii = [0.05, 0.12, 0.3, 0.6, 1.0, 1.5];
    let mut at: Vec<(f64, f64, u32)> = (0..radii.len())
        .map(|k| (1.0 + 1.4 * k as f64, 2.5, 0))
        .collect();
    let (mut walls_seen, mut wide_seen) = (0, 0);
    for q in 0..40_000 {
        let k = q % radii.len();
        let (px, py, last) = at[k];
        let step = if q % 97 == 0 { 2.0 } else { 0.02 };
        let nx = (px + step * (next() - 0.5)).clamp(0.01, 9.99);
        let ny = (py + step * (next() - 0.5)).clamp(0.01, 4.99);
        let e = match kept.locate(nx, ny, last) {
            Locate::Inside(e) => e,
            Locate::Outside { last } => last,
        };
        // Now and then the query starts from the element of the last step.
        let from = if q % 5 == 0 { last } else { e };
        let got = lists(&kept, from, nx, ny, radii[k]);
        let want = lists(&MeshTerrain::new(&mesh, &boundary), from, nx, ny, radii[k]);
        assert_eq!(
            got, want,
            "query {q}: from {from} at ({nx}, {ny}), reach {}",
            radii[k]
        );
        walls_seen += !got.1.is_empty() as usize;
        wide_seen += (got.0.len() > 12) as usize;
        at[k] = (nx, ny, e);
    }
    // Both the wall edges and the walks too long to keep were met.
    assert!(
        walls_seen > 100 && wide_seen > 100,
        "{walls_seen} {wide_seen}"
    );
}
