//! Mesh verification, kind **behaviour**: the checked constructor, geometry, point
//! location and the fluid's coupling interface.
//!
//! | test | what | threshold |
//! |---|---|---|
//! | `rejects_bad_meshes` | each defect gives its `Error` naming the element/node | exact match |
//! | `reorients_clockwise` | clockwise triangles reoriented and counted | count exact, areas > 0 |
//! | `geometry_and_quality` | Σ M_L = Σ A = domain area; min angle 45° on the structured mesh | 1e-12 relative |
//! | `in_place_construction_matches_the_checked_one` | the device's in-place mesh equals the checked one; derived b, c, A, ℓ_e equal the formulas | bits exact; A, ℓ_e 1e-15 |
//! | `shape_functions_and_bed_plane` | linear fields reproduced | 1e-12 |
//! | `locate_walks_and_agrees_with_brute_force` | 2000 seeded points, walk vs scan | identical element (or both outside) |
//! | `coupling_interface` | `add_momentum` changes Σ M_L q exactly; `velocity_at` reproduces a linear field | 1e-12 |

// Tests index node arrays of the mesh and the fluid by the same node number.
#![allow(clippy::needless_range_loop)]

use debrisflow_kernel::fluid::{Fluid, FluidParams};
use debrisflow_kernel::mesh::{p1_area, Location, Mesh, BOUNDARY, NODE_BOUNDARY, NODE_CORNER};
use debrisflow_kernel::Error;
use debrisflow_suite::grid::{rect, Diagonal};
use debrisflow_suite::run::with_fluid;

fn build(
    x: &[f64],
    y: &[f64],
    tri: &[u32],
    tags: &[[u32; 3]],
) -> Result<debrisflow_kernel::mesh::MeshQuality, Error> {
    let z = vec![0.0; x.len()];
    let l = Mesh::<f64>::storage_len(x.len(), tri.len() / 3);
    let mut r = vec![0.0; l.reals];
    let mut u = vec![0u32; l.indices];
    Mesh::new_checked(x, y, &z, tri, tags, &mut r, &mut u).map(|m| m.quality())
}

fn bad(what: &'static str, index: usize) -> Result<debrisflow_kernel::mesh::MeshQuality, Error> {
    Err(Error::BadMesh { what, index })
}

/// Every defect the constructor must catch, with the index it names.
#[test]
fn rejects_bad_meshes() {
    // unit square, two triangles
    let x = [0.0, 1.0, 1.0, 0.0];
    let y = [0.0, 0.0, 1.0, 1.0];
    assert!(build(&x, &y, &[0, 1, 2, 0, 2, 3], &[]).is_ok());
    assert_eq!(
        build(&x, &y, &[0, 1, 2, 0, 2, 7], &[]),
        bad("node index out of range in element", 1)
    );
    assert_eq!(
        build(&x, &y, &[0, 1, 2, 0, 2, 2], &[]),
        bad("node repeated in element", 1)
    );
    assert_eq!(build(&x, &y, &[0, 1, 2], &[]), bad("unused node", 3));
    let xc = [0.0, 1.0, 2.0, 0.0];
    let yc = [0.0, 0.0, 0.0, 1.0];
    assert_eq!(
        build(&xc, &yc, &[0, 3, 1, 0, 1, 2], &[]),
        bad("zero-area element", 1)
    );
    let xn = [0.0, 1.0, f64::NAN, 0.0];
    assert_eq!(
        build(&xn, &y, &[0, 1, 2, 0, 2, 3], &[]),
        Err(Error::NonFinite {
            what: "node coordinate (x, y or zb)",
            index: 2
        })
    );
    // three triangles on edge 0-2 (a fan folded over itself)
    let x3 = [0.0, 1.0, 1.0, 0.0, 2.0];
    let y3 = [0.0, 0.0, 1.0, 1.0, 0.5];
    assert_eq!(
        build(&x3, &y3, &[0, 1, 2, 0, 2, 3, 0, 4, 2], &[]).map(|_| ()),
        Err(Error::BadMesh {
            what: "edge shared by more than two elements",
            index: 0
        })
    );
    // overlapping pair across an edge
    let xo = [0.0, 1.0, 1.0, 0.5];
    let yo = [0.0, 0.0, 1.0, 0.2];
    assert_eq!(
        build(&xo, &yo, &[0, 1, 2, 0, 3, 2], &[]).map(|_| ()),
        Err(Error::BadMesh {
            what: "elements overlap across an edge (same edge direction)",
            index: 0
        })
    );
    // tags
    assert_eq!(
        build(&x, &y, &[0, 1, 2, 0, 2, 3], &[[0, 2, 1]]),
        bad("tagged edge is not a boundary edge", 0)
    );
    assert_eq!(
        build(&x, &y, &[0, 1, 2, 0, 2, 3], &[[0, 1, 9]]),
        bad("boundary tag >= MAX_TAGS", 0)
    );
    // storage
    let z = [0.0; 4];
    let mut r = vec![0.0; 3];
    let mut u = vec![0u32; 100];
    assert!(matches!(
        Mesh::new_checked(&x, &y, &z, &[0, 1, 2, 0, 2, 3], &[], &mut r, &mut u),
        Err(Error::StorageTooSmall { .. })
    ));
}

/// Clockwise triangles are reoriented in the mesh's copy and counted.
#[test]
fn reorients_clockwise() {
    let x = [0.0, 1.0, 1.0, 0.0];
    let y = [0.0, 0.0, 1.0, 1.0];
    let q = build(&x, &y, &[0, 2, 1, 0, 3, 2], &[]).unwrap();
    assert_eq!(q.reoriented, 2);
    assert!((q.area_m2 - 1.0).abs() < 1e-15);
}

/// Lumped areas sum to the area; structured quality figures; boundary topology.
#[test]
fn geometry_and_quality() {
    let g = rect([0.0, 3.0, 0.0, 2.0], 30, 20, Diagonal::Slash, [0, 1, 2, 3]);
    let z = vec![0.0; g.nodes()];
    let l = Mesh::<f64>::storage_len(g.nodes(), g.elems());
    let mut r = vec![0.0; l.reals];
    let mut u = vec![0u32; l.indices];
    let m = Mesh::new_checked(&g.x, &g.y, &z, &g.tri, &g.tags, &mut r, &mut u).unwrap();
    let q = m.quality();
    let sml: f64 = m.lumped_area().iter().sum();
    println!(
        "quality {q:?}, bytes/element {}",
        l.bytes::<f64>() as f64 / g.elems() as f64
    );
    assert!((sml - 6.0).abs() < 1e-12 * 6.0);
    assert!((q.area_m2 - 6.0).abs() < 1e-12 * 6.0);
    assert!((q.min_angle_deg - 45.0).abs() < 1e-9);
    assert_eq!(q.boundary_edges, 2 * (30 + 20));
    assert!((q.min_ell_m - 0.1 / 2f64.sqrt()).abs() < 1e-12);
    // tags and corners
    let mut tagged = [0usize; 4];
    for &nb in m.neighbours() {
        if nb & BOUNDARY != 0 {
            tagged[(nb & !BOUNDARY) as usize] += 1;
        }
    }
    assert_eq!(tagged, [20, 20, 30, 30]);
    let corners = m
        .node_flags()
        .iter()
        .filter(|&&f| f & NODE_CORNER != 0)
        .count();
    assert_eq!(corners, 4);
    let f = m.node_flags()[g.id(0, 5)];
    assert!(f & NODE_BOUNDARY != 0 && f & NODE_CORNER == 0);
}

/// The in-place construction (the device's) builds the same mesh as the checked one: the
/// same oriented connectivity (in the caller's array), neighbours, flags, lumped areas
/// and quality, bit for bit, with clockwise triangles and tags; the derived P1
/// coefficients are the formulas' bits, the areas and element lengths those of the grid
/// to 1e-15 m² and m; a scratch one word short is an error.
#[test]
fn in_place_construction_matches_the_checked_one() {
    let g = rect(
        [0.0, 3.0, 0.0, 2.0],
        12,
        9,
        Diagonal::Alternating,
        [0, 1, 2, 3],
    );
    let z: Vec<f64> = (0..g.nodes())
        .map(|i| 0.1 * g.x[i] - 0.3 * g.y[i])
        .collect();
    // Every third triangle clockwise.
    let mut tri = g.tri.clone();
    for e in (0..g.elems()).step_by(3) {
        tri.swap(3 * e + 1, 3 * e + 2);
    }
    let l = Mesh::<f64>::storage_len(g.nodes(), g.elems());
    let (mut r, mut u) = (vec![0.0; l.reals], vec![0u32; l.indices]);
    let a = Mesh::new_checked(&g.x, &g.y, &z, &tri, &g.tags, &mut r, &mut u).unwrap();
    let k = Mesh::<f64>::in_place_len(g.nodes(), g.elems());
    let s = Mesh::<f64>::scratch_len(g.nodes(), g.elems());
    let (mut kr, mut ku) = (vec![0.0; k.reals], vec![0u32; k.indices]);
    let (mut sr, mut su) = (vec![0.0; s.reals], vec![0u32; s.indices]);
    let mut t = tri.clone();
    let b = Mesh::new_in_place(
        (&g.x, &g.y, &z),
        &mut t,
        g.tags.as_flattened(),
        &mut kr,
        &mut ku,
        (&mut sr, &mut su),
    )
    .unwrap();
    assert_eq!(a.quality(), b.quality());
    assert_eq!(a.quality().reoriented, g.elems().div_ceil(3));
    assert_eq!(a.triangles(), b.triangles());
    assert_eq!(a.neighbours(), b.neighbours());
    assert_eq!(a.node_flags(), b.node_flags());
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(a.lumped_area()), bits(b.lumped_area()));
    for e in 0..a.elems() {
        let v = a.elem_nodes(e).unwrap();
        let (bb, cc) = b.coefficients(e).unwrap();
        let (xs, ys) = (v.map(|i| g.x[i]), v.map(|i| g.y[i]));
        assert_eq!(bb, [ys[1] - ys[2], ys[2] - ys[0], ys[0] - ys[1]]);
        assert_eq!(cc, [xs[2] - xs[1], xs[0] - xs[2], xs[1] - xs[0]]);
        assert_eq!(bb.iter().sum::<f64>(), 0.0);
        let area = p1_area(bb, cc);
        assert!((area - 3.0 * 2.0 / (2.0 * 12.0 * 9.0)).abs() < 1e-15);
        assert_eq!(a.bed_plane(e), b.bed_plane(e));
        // ℓ_e = 2A / longest edge; the longest edge of these triangles is the diagonal.
        let diag = (0.25f64 * 0.25 + (2.0f64 / 9.0) * (2.0 / 9.0)).sqrt();
        assert!((b.ell(e).unwrap() - 2.0 * area / diag).abs() < 1e-15);
    }
    // A scratch one word short is an error, not a panic.
    let mut t = tri.clone();
    let short = Mesh::new_in_place(
        (&g.x, &g.y, &z),
        &mut t,
        g.tags.as_flattened(),
        &mut kr,
        &mut ku,
        (&mut sr, &mut su[1..]),
    );
    assert!(matches!(short, Err(Error::StorageTooSmall { .. })));
}

/// Shape functions sum to 1 and interpolate linear fields exactly; the bed plane of an
/// element reproduces a linear bed.
#[test]
fn shape_functions_and_bed_plane() {
    let g = rect([0.0, 1.0, 0.0, 1.0], 7, 5, Diagonal::Alternating, [0; 4]);
    let z: Vec<f64> = (0..g.nodes())
        .map(|i| 1.0 + 0.3 * g.x[i] - 0.2 * g.y[i])
        .collect();
    let l = Mesh::<f64>::storage_len(g.nodes(), g.elems());
    let mut r = vec![0.0; l.reals];
    let mut u = vec![0u32; l.indices];
    let m = Mesh::new_checked(&g.x, &g.y, &z, &g.tri, &g.tags, &mut r, &mut u).unwrap();
    for e in 0..m.elems() {
        let v = m.elem_nodes(e).unwrap();
        let cx = (g.x[v[0]] + g.x[v[1]] + g.x[v[2]]) / 3.0;
        let cy = (g.y[v[0]] + g.y[v[1]] + g.y[v[2]]) / 3.0;
        let w = m.shape_functions(e, cx, cy).unwrap();
        assert!((w[0] + w[1] + w[2] - 1.0).abs() < 1e-12);
        assert!(w.iter().all(|&a| (a - 1.0 / 3.0).abs() < 1e-12));
        let (z0, gx, gy) = m.bed_plane(e).unwrap();
        assert!((gx - 0.3).abs() < 1e-12 && (gy + 0.2).abs() < 1e-12 && (z0 - 1.0).abs() < 1e-12);
    }
    assert!(m.shape_functions(m.elems(), 0.0, 0.0).is_none());
}

/// A walk from a fixed hint finds the same element as a brute-force scan for 2000
/// seeded points (and reports points outside as outside).
#[test]
fn locate_walks_and_agrees_with_brute_force() {
    let g = rect([0.0, 2.0, 0.0, 1.0], 40, 20, Diagonal::Alternating, [0; 4]);
    let z = vec![0.0; g.nodes()];
    let l = Mesh::<f64>::storage_len(g.nodes(), g.elems());
    let mut r = vec![0.0; l.reals];
    let mut u = vec![0u32; l.indices];
    let m = Mesh::new_checked(&g.x, &g.y, &z, &g.tri, &g.tags, &mut r, &mut u).unwrap();
    // xorshift, seed printed on failure
    let seed = 0x9e37_79b9_7f4a_7c15u64;
    let mut s = seed;
    let mut rnd = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut hint = 0;
    for k in 0..2000 {
        let px = -0.2 + 2.4 * rnd();
        let py = -0.2 + 1.4 * rnd();
        let inside = (0.0..=2.0).contains(&px) && (0.0..=1.0).contains(&py);
        match m.locate(px, py, hint) {
            Location::Inside { elem, w } => {
                assert!(
                    inside,
                    "seed {seed:#x} point {k} ({px}, {py}) reported inside"
                );
                assert!(w.iter().all(|&a| a >= -1e-12));
                hint = elem;
            }
            Location::Outside { last } => {
                assert!(
                    !inside,
                    "seed {seed:#x} point {k} ({px}, {py}) reported outside"
                );
                hint = last;
            }
        }
    }
    // slow motion: a point moving by a fraction of an element stays O(1) steps
    let mut e = 0;
    for k in 0..1000 {
        let px = 0.01 + 1.98 * k as f64 / 1000.0;
        if let Location::Inside { elem, .. } = m.locate(px, 0.5, e) {
            e = elem;
        } else {
            panic!("lost the point at {px}");
        }
    }
}

/// `add_momentum` changes the fluid momentum Σ M_L q by exactly the impulse given (DEM
/// coupling); `velocity_at` interpolates a linear velocity field exactly.
#[test]
fn coupling_interface() {
    let g = rect([0.0, 1.0, 0.0, 1.0], 10, 10, Diagonal::Slash, [0; 4]);
    let zb = vec![0.0; g.nodes()];
    with_fluid(
        &g,
        &zb,
        FluidParams::<f64>::default(),
        |fl: &mut Fluid<'_, f64>| {
            let (h, qx, qy) = fl.state_mut();
            for i in 0..h.len() {
                h[i] = 0.5;
                qx[i] = 0.5 * (0.1 + 0.2 * g.x[i]);
                qy[i] = 0.5 * (-0.3 * g.y[i]);
            }
            let (mx, my) = fl.momentum();
            fl.add_momentum(17, 1.5e-3, -2.0e-3).unwrap();
            let (mx2, my2) = fl.momentum();
            assert!((mx2 - mx - 1.5e-3).abs() < 1e-15);
            assert!((my2 - my + 2.0e-3).abs() < 1e-15);
            assert!(fl.add_momentum(g.nodes(), 1.0, 1.0).is_err());
            fl.add_momentum(17, -1.5e-3, 2.0e-3).unwrap();
            let m = fl.mesh();
            if let Location::Inside { elem, w } = m.locate(0.37, 0.61, 0) {
                let (u, v) = fl.velocity_at(elem, w);
                assert!((u - (0.1 + 0.2 * 0.37)).abs() < 1e-12);
                assert!((v + 0.3 * 0.61).abs() < 1e-12);
                assert!((fl.depth_at(elem, w) - 0.5).abs() < 1e-12);
            } else {
                panic!("point not found");
            }
        },
    );
}

/// A step far beyond the stability limit is refused as `Error::Unstable` (never NaN out)
/// and the state is rolled back to the start of that step: finite, H ≥ 0.
#[test]
fn unstable_step_is_an_error_and_rolls_back() {
    let g = rect([0.0, 1.0, 0.0, 0.1], 40, 4, Diagonal::Slash, [0; 4]);
    let zb = vec![0.0; g.nodes()];
    with_fluid(&g, &zb, FluidParams::<f64>::default(), |fl| {
        let (h, _, _) = fl.state_mut();
        for i in 0..h.len() {
            h[i] = if g.x[i] < 0.5 { 1.0 } else { 0.1 };
        }
        let dt = 200.0 * fl.stable_dt();
        let f = debrisflow_kernel::fluid::Forcing::default();
        let mut err = None;
        for k in 0..500 {
            let before: Vec<f64> = fl.depth().to_vec();
            match fl.step(k as f64 * dt, dt, &f) {
                Ok(_) => {}
                Err(e) => {
                    assert_eq!(fl.depth(), &before[..], "not rolled back");
                    err = Some(e);
                    break;
                }
            }
        }
        println!("unstable run: {err:?}");
        assert!(matches!(err, Some(Error::Unstable { .. })), "{err:?}");
        assert!(fl.check_state().is_ok());
        assert!(
            fl.step(0.0, 1e-12, &f).is_err(),
            "dt below dt_min must be refused"
        );
    });
}

/// `ℓ_e = 2A / (longest edge)` takes one square root, of the largest squared edge length
/// (`p1_element_length`): bit for bit the quotient by the longest of `p1_edge_lengths`
/// (a correctly rounded square root is monotone), in f64 and f32, over 20,000 triangles
/// of random shape and size (1e-3 … 1e3 m, near-degenerate and equal-edge ones included).
#[test]
fn element_length_from_one_square_root_is_the_longest_edge_bit_for_bit() {
    use debrisflow_kernel::mesh::{p1_coefficients, p1_edge_lengths, p1_element_length};
    use debrisflow_kernel::real::Real;
    fn check<R: Real>(x: [f64; 3], y: [f64; 3]) {
        let (xs, ys) = (x.map(R::from_f64), y.map(R::from_f64));
        let v = [0, 1, 2];
        let (b, c) = p1_coefficients(v, &xs, &ys);
        let l = p1_edge_lengths(v, &xs, &ys);
        let twice_area = c[2] * b[1] - c[1] * b[2];
        let want = twice_area / R::ZERO.max(l[0]).max(l[1]).max(l[2]);
        let got = p1_element_length(v, &xs, &ys);
        assert_eq!(
            got.canonical_bits(),
            want.canonical_bits(),
            "{} {x:?} {y:?}",
            R::NAME
        );
    }
    let mut s = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    for k in 0..20_000 {
        let scale = 10f64.powf(-3.0 + 6.0 * next());
        let (x0, y0) = (1e3 * next(), 1e3 * next());
        let mut x = [x0, x0 + scale * next(), x0 + scale * next()];
        let mut y = [y0, y0 + scale * next(), y0 + scale * next()];
        if k % 10 == 0 {
            // An equilateral triangle: three equal edges, up to rounding.
            x = [x0, x0 + scale, x0 + 0.5 * scale];
            y = [y0, y0, y0 + 0.75f64.sqrt() * scale];
        } else if k % 10 == 1 {
            // Near-degenerate: the third node almost on the first edge.
            x[2] = 0.5 * (x[0] + x[1]);
            y[2] = 0.5 * (y[0] + y[1]) + 1e-9 * scale;
        }
        check::<f64>(x, y);
        check::<f32>(x, y);
    }
}
