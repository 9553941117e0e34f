//! Mesh readers (round trip and malformed files) and generators.

use debrisflow::error::InputLocation;
use debrisflow::mesh_io::generate::{
    self, FanParams, FlumeParams, PlatformEdges, SideTags, StripParams,
};
use debrisflow::mesh_io::{gmsh, read_mesh, triangle, HostMesh};
use std::path::Path;

fn small() -> HostMesh {
    let mut m = generate::strip(&StripParams {
        x0: 0.0,
        y0: -1.0,
        lx: 3.0,
        ly: 2.0,
        nx: 3,
        ny: 2,
        tags: SideTags {
            left: "inflow".into(),
            right: "outflow".into(),
            bottom: "wall".into(),
            top: "wall".into(),
        },
    })
    .expect("strip");
    for i in 0..m.x.len() {
        m.z[i] = 0.1 * m.x[i] + 1.0 / 3.0;
    }
    m
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("debrisflow-mesh-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("temp dir");
    d.join(name)
}

#[test]
fn strip_tags_and_counts() {
    let m = small();
    assert_eq!(m.x.len(), 12);
    assert_eq!(m.triangles.len(), 12);
    let names: Vec<&str> = m.tag_names.values().map(|s| s.as_str()).collect();
    assert_eq!(names, ["inflow", "outflow", "wall"]);
    let counts = m.tag_counts();
    assert_eq!(counts[&m.tag_by_name("inflow").unwrap()], 2);
    assert_eq!(counts[&m.tag_by_name("outflow").unwrap()], 2);
    assert_eq!(counts[&m.tag_by_name("wall").unwrap()], 6);
    let q = m.quality();
    assert!((q.min_angle_deg - 45.0).abs() < 1e-9);
    assert!((q.area - 6.0).abs() < 1e-12);
}

#[test]
fn gmsh_22_and_41_round_trip() {
    let m = small();
    for (name, text) in [
        ("a22.msh", gmsh::write_msh22(&m)),
        ("a41.msh", gmsh::write_msh41(&m)),
    ] {
        let p = tmp(name);
        std::fs::write(&p, text).unwrap();
        let r = read_mesh(&p).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(r.x, m.x, "{name}");
        assert_eq!(r.y, m.y);
        assert_eq!(
            r.z.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            m.z.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
        assert_eq!(r.triangles, m.triangles);
        let mut a = r.boundary.clone();
        let mut b = m.boundary.clone();
        a.sort();
        b.sort();
        assert_eq!(a, b);
        assert_eq!(r.tag_names, m.tag_names);
    }
}

#[test]
fn triangle_round_trip_with_poly_and_markers() {
    let m = small();
    let (node, ele, poly) = triangle::write_triangle(&m);
    let p = tmp("t.node");
    std::fs::write(&p, &node).unwrap();
    std::fs::write(p.with_extension("ele"), &ele).unwrap();
    std::fs::write(p.with_extension("poly"), &poly).unwrap();
    let r = read_mesh(&p).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(r.x, m.x);
    assert_eq!(r.triangles, m.triangles);
    let mut a = r.boundary.clone();
    let mut b = m.boundary.clone();
    a.sort();
    b.sort();
    assert_eq!(a, b);
    // Node markers instead of a .poly: tags from the markers of both end nodes.
    let node_m = "4 2 0 1\n0 0 0 5\n1 1 0 5\n2 1 1 7\n3 0 1 7\n";
    let ele_m = "2 3 0\n0 0 1 2\n1 0 2 3\n";
    let r = triangle::parse_triangle(
        (Path::new("m.node"), node_m),
        (Path::new("m.ele"), ele_m),
        None,
    )
    .unwrap();
    let mut tags: Vec<_> = r.boundary.iter().map(|e| e.2).collect();
    tags.sort();
    assert_eq!(tags, [5, 7, 7, 7]);
}

fn gmsh_err(text: &str) -> debrisflow::error::InputError {
    gmsh::parse_msh(Path::new("bad.msh"), text).expect_err("should fail")
}

const GOOD22: &str = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$PhysicalNames\n1\n1 3 \"wall\"\n$EndPhysicalNames\n$Nodes\n3\n1 0 0 0\n2 1 0 0\n3 0 1 0\n$EndNodes\n$Elements\n2\n1 1 2 3 1 1 2\n2 2 2 1 1 1 2 3\n$EndElements\n";

#[test]
fn gmsh_errors_name_file_and_line() {
    assert!(gmsh::parse_msh(Path::new("ok.msh"), GOOD22).is_ok());
    let cases: Vec<(String, usize, &str)> = vec![
        (
            GOOD22.replace("2\n1 1 2 3 1 1 2\n", "3\n1 1 2 3 1 1 2\n"),
            18,
            "ends early",
        ),
        (GOOD22.replace("2 1 0 0\n", "2 NaN 0 0\n"), 11, "finite"),
        (
            GOOD22.replace("2 2 2 1 1 1 2 3", "2 2 2 1 1 1 2 9"),
            0,
            "node 9",
        ),
        (
            GOOD22.replace("2 2 2 1 1 1 2 3", "2 3 2 1 1 1 2 3 4"),
            17,
            "unsupported element type 3",
        ),
        (GOOD22.replace("3\n1 0 0 0", "4\n1 0 0 0"), 0, "ends early"),
        (GOOD22.replace("2.2 0 8", "2.2 1 8"), 2, "binary"),
        (GOOD22.replace("2.2 0 8", "3.0 0 8"), 2, "version"),
        (GOOD22[..GOOD22.len() - 40].to_string(), 16, "fields"),
        (
            GOOD22.replace("1 1 2 3 1 1 2", "1 1 2 3 1 1 9"),
            16,
            "no triangle uses",
        ),
    ];
    for (text, line, needle) in cases {
        let e = gmsh_err(&text);
        let s = e.to_string();
        assert!(s.starts_with("bad.msh"), "{s}");
        assert!(s.contains(needle), "expected `{needle}` in: {s}");
        if line > 0 {
            assert_eq!(e.location, InputLocation::Line(line), "{s}");
        }
    }
}

#[test]
fn triangle_errors() {
    let node = "3 2 0 0\n1 0 0\n2 1 0\n3 0 1\n";
    let ele = "1 3 0\n1 1 2 3\n";
    let ok = triangle::parse_triangle((Path::new("a.node"), node), (Path::new("a.ele"), ele), None);
    assert!(ok.is_ok());
    let bad = [
        (
            "4 2 0 0\n1 0 0\n2 1 0\n3 0 1\n",
            ele,
            "a.node",
            "ends early",
        ),
        ("3 2 0 0\n1 0 0\n2 1 0\n3 0 inf\n", ele, "a.node", "finite"),
        (
            "3 2 0 0\n1 0 0\n3 1 0\n4 0 1\n",
            ele,
            "a.node",
            "expected vertex number 2",
        ),
        (node, "1 3 0\n1 1 2 4\n", "a.ele", "out of range"),
        (node, "1 4 0\n1 1 2 3 4\n", "a.ele", "3 or 6"),
        (node, "2 3 0\n1 1 2 3\n", "a.ele", "ends early"),
        (
            node,
            "1 3 0\n1 1 2 3\n2 1 2 3\n",
            "a.ele",
            "more triangle records",
        ),
    ];
    for (n, e, file, needle) in bad {
        let err = triangle::parse_triangle((Path::new("a.node"), n), (Path::new("a.ele"), e), None)
            .expect_err(needle)
            .to_string();
        assert!(err.starts_with(file) && err.contains(needle), "{err}");
    }
    let poly_bad = "0 2 0 0\n1 1\n1 1 7 1\n0\n";
    let err = triangle::parse_triangle(
        (Path::new("a.node"), node),
        (Path::new("a.ele"), ele),
        Some((Path::new("a.poly"), poly_bad)),
    )
    .expect_err("bad vertex")
    .to_string();
    assert!(
        err.starts_with("a.poly:3:") && err.contains("out of range"),
        "{err}"
    );
}

#[test]
fn flume_geometry_and_release() {
    for (h, min_cells) in [(0.03, 1_000), (0.01, 15_000)] {
        let p = FlumeParams {
            h,
            slope_deg: 9.54,
            ..Default::default()
        };
        let m = generate::flume(&p).unwrap();
        let q = m.quality();
        assert!(q.min_angle_deg >= 30.0, "min angle {}", q.min_angle_deg);
        assert!(q.max_edge <= h * 2f64.sqrt() + 1e-12);
        assert!(m.triangles.len() > min_cells, "{}", m.triangles.len());
        let area = 1.9 * 0.19 + 0.75 * 0.95;
        assert!((q.area - area).abs() < 1e-9, "area {}", q.area);
        let wall = m.tag_by_name("wall").unwrap();
        let out = m.tag_by_name("outflow").unwrap();
        let len = |tag: u32| -> f64 {
            m.boundary
                .iter()
                .filter(|e| e.2 == tag)
                .map(|e| {
                    (m.x[e.0 as usize] - m.x[e.1 as usize])
                        .hypot(m.y[e.0 as usize] - m.y[e.1 as usize])
                })
                .sum()
        };
        assert!((len(wall) - (2.0 * 1.9 + 0.19)).abs() < 1e-9);
        assert!((len(out) - (0.95 - 0.19 + 2.0 * 0.75 + 0.95)).abs() < 1e-9);
        // Back wall is the highest point, platform flat.
        let zmax = m.z.iter().cloned().fold(0.0, f64::max);
        assert!((zmax - 1.9 * 9.54f64.to_radians().tan()).abs() < 1e-12);
    }
    let p = FlumeParams {
        slope_deg: 4.0,
        platform_edges: PlatformEdges::Wall,
        ..Default::default()
    };
    let m = generate::flume(&p).unwrap();
    assert_eq!(m.tag_names.len(), 1);
    // Release: exact wedge volume at the stage found, both regimes.
    for litres in [0.5, 6.3, 6.4, 11.1] {
        let r = p.release_level(litres).unwrap();
        assert!(
            (r.volume - litres * 1e-3).abs() < 1e-15,
            "{litres}: {}",
            r.volume
        );
    }
    // 6.3 L on 4°: the surface covers the whole reservoir; check against the closed form.
    let r = p.release_level(6.3).unwrap();
    let t = 4f64.to_radians().tan();
    let mean_bed = (1.9 - 0.2) * t;
    assert!((r.stage - (mean_bed + 6.3e-3 / (0.19 * 0.4))).abs() < 1e-12);
    // A small volume makes a wedge: V = W (g - x*) d / 2 with d = (g - x*) tan.
    let r = p.release_level(0.5).unwrap();
    assert_eq!(r.depth_at_back, 0.0);
    let wet = r.depth_at_gate / t;
    assert!((0.5 * 0.19 * wet * r.depth_at_gate - 0.5e-3).abs() < 1e-15);
    assert!(generate::flume(&FlumeParams {
        h: 0.2,
        ..Default::default()
    })
    .is_err());
    assert!(p.release_level(-1.0).is_err());
}

#[test]
fn caraballeda_synthetic_fan() {
    let p = FanParams::default();
    let m = generate::caraballeda_fan(&p).unwrap();
    assert_eq!(m.triangles.len(), 22_400);
    let q = m.quality();
    assert!((q.min_angle_deg - 45.0).abs() < 1e-9);
    assert!((q.mean_edge - 12.0 * (2.0 + 2f64.sqrt()) / 3.0).abs() < 1e-6);
    for t in ["inflow", "shoreline", "wall"] {
        assert!(m.tag_by_name(t).is_some(), "{t}");
    }
    // Central slope 4° along the axis away from the channel; shoreline at z = 0.
    let s = 4f64.to_radians().tan();
    assert!((p.fan_surface(600.0, 0.0) - s * 600.0).abs() < 1e-9);
    assert!(m.z.iter().all(|&z| z >= 0.0));
    // The channel is steeper than the fan: its centre line falls at the channel slope.
    let a = p.channel_angle_deg.to_radians();
    let zc = |s: f64| p.bed(s * a.cos(), s * a.sin());
    let slope = (zc(20.0) - zc(200.0)) / 180.0;
    assert!(
        (slope - 5.75f64.to_radians().tan()).abs() < 1e-9,
        "{}",
        slope.atan().to_degrees()
    );
    assert!(p.steep_reach_end() > 200.0, "{}", p.steep_reach_end());
}

#[test]
fn gmsh_41_hand_written() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/io/square41.msh");
    let m = read_mesh(&p).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(m.x, [0.0, 1.0, 1.0, 0.0]);
    assert_eq!(m.z, [0.5, 0.25, 0.25, 0.5]);
    assert_eq!(m.triangles, [[0, 1, 2], [0, 2, 3]]);
    assert_eq!(m.boundary, [(3, 0, 5)]);
    assert_eq!(m.tag_by_name("inflow"), Some(5));
    assert_eq!(m.tag_names.len(), 1);
    let text = std::fs::read_to_string(&p).unwrap();
    let bad = [
        (
            text.replace("1 1 1 1\n1 40 10", "1 7 1 1\n1 40 10"),
            "curve 7",
        ),
        (text.replace("3 4 1 4", "3 5 1 4"), "header says 5 elements"),
        (
            text.replace("2 5 10 99", "2 6 10 99"),
            "header says 6 nodes",
        ),
        (
            text.replace("3 10 20 30", "3 10 20 30 40"),
            "expected 4 fields",
        ),
        (text.replace("3 10 20 30", "3 10 20 20"), "repeated node"),
        (text.replace("1 1 0.25\n", "1 1\n"), "x y z"),
    ];
    for (t, needle) in bad {
        let e = gmsh::parse_msh(Path::new("h.msh"), &t)
            .expect_err(needle)
            .to_string();
        assert!(
            e.starts_with("h.msh") && e.contains(needle),
            "expected `{needle}` in {e}"
        );
    }
}

#[test]
fn element_errors_point_at_their_line() {
    let e = gmsh::parse_msh(
        Path::new("g.msh"),
        &GOOD22.replace("2 2 2 1 1 1 2 3", "2 2 2 1 1 1 2 2"),
    )
    .unwrap_err();
    assert_eq!(e.location, InputLocation::Line(17), "{e}");
    let node = "4 2 0 0\n1 0 0\n2 1 0\n3 0 1\n4 2 0\n";
    let ele = "2 3 0\n1 1 2 3\n2 1 2 4\n";
    let e = triangle::parse_triangle((Path::new("a.node"), node), (Path::new("a.ele"), ele), None)
        .unwrap_err();
    assert_eq!(e.location, InputLocation::Line(3), "{e}");
    assert!(
        e.to_string().starts_with("a.ele:3: triangle 1: degenerate"),
        "{e}"
    );
    let node = "4 2 0 0\n1 0 0\n2 1 0\n3 0 1\n4 1 1\n";
    let ele = "2 3 0\n1 1 2 3\n2 2 4 3\n";
    let poly = "0 2 0 0\n1 1\n1 2 3 4\n0\n";
    let e = triangle::parse_triangle(
        (Path::new("a.node"), node),
        (Path::new("a.ele"), ele),
        Some((Path::new("a.poly"), poly)),
    )
    .unwrap_err();
    assert!(
        e.to_string()
            .starts_with("a.poly:3: segment 2-3 is not an edge on the mesh boundary"),
        "{e}"
    );
}

/// A Gmsh 2.2 text of `nodes` (ids from 1, node `i` on line `5 + i`) and triangles
/// `tris` (1-based node ids).
fn msh22(nodes: &[(f64, f64)], tris: &[[usize; 3]]) -> String {
    let mut s = format!(
        "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n{}\n",
        nodes.len()
    );
    for (i, (x, y)) in nodes.iter().enumerate() {
        s.push_str(&format!("{} {x:?} {y:?} 0\n", i + 1));
    }
    s.push_str(&format!("$EndNodes\n$Elements\n{}\n", tris.len()));
    for (k, t) in tris.iter().enumerate() {
        s.push_str(&format!("{} 2 0 {} {} {}\n", k + 1, t[0], t[1], t[2]));
    }
    s.push_str("$EndElements\n");
    s
}

/// Line of triangle `k` (from 0) in [`msh22`] text with `n` nodes.
fn tri_line(n: usize, k: usize) -> usize {
    9 + n + k
}

/// Nodes and triangles of a structured `nx × ny` grid of unit squares (two triangles
/// each), 1-based ids.
fn grid(nx: usize, ny: usize, x0: f64, y0: f64, h: f64) -> (Vec<(f64, f64)>, Vec<[usize; 3]>) {
    let mut nodes = Vec::new();
    for j in 0..=ny {
        for i in 0..=nx {
            nodes.push((x0 + h * i as f64, y0 + h * j as f64));
        }
    }
    let id = |i: usize, j: usize| j * (nx + 1) + i + 1;
    let mut tris = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            tris.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            tris.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    (nodes, tris)
}

fn manifold_err(nodes: &[(f64, f64)], tris: &[[usize; 3]]) -> String {
    let e = gmsh::parse_msh(Path::new("nm.msh"), &msh22(nodes, tris))
        .expect_err("a non-manifold mesh must be rejected");
    let s = e.to_string();
    assert!(s.starts_with("nm.msh:"), "{s}");
    s
}

#[test]
fn non_manifold_edges_are_rejected() {
    let (nodes, tris) = grid(1, 1, 0.0, 0.0, 1.0);
    assert!(gmsh::parse_msh(Path::new("ok.msh"), &msh22(&nodes, &tris)).is_ok());
    // A fin: a third triangle on the diagonal 1-4.
    let mut fin_nodes = nodes.clone();
    fin_nodes.push((0.8, 0.3));
    let mut fin = tris.clone();
    fin.push([1, 4, 5]);
    let s = manifold_err(&fin_nodes, &fin);
    assert!(
        s.contains(&format!(":{}:", tri_line(5, 2))) && s.contains("shared by 3 triangles"),
        "{s}"
    );
    // Two stacked copies of a mesh on the same nodes.
    let (nodes, tris) = grid(3, 2, 0.0, 0.0, 1.0);
    let stacked: Vec<_> = tris.iter().chain(tris.iter()).copied().collect();
    let s = manifold_err(&nodes, &stacked);
    assert!(s.contains("shared by") || s.contains("overlap"), "{s}");
    // One triangle listed twice, the second clockwise: the two lie on the same side of
    // every edge.
    let tri = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)];
    let s = manifold_err(&tri, &[[1, 2, 3], [1, 3, 2]]);
    assert!(
        s.contains("overlap") && s.contains(&format!(":{}:", tri_line(3, 1))),
        "{s}"
    );
    // A fold: two triangles on the same side of their shared edge 1-2.
    let fold = [(0.0, 0.0), (1.0, 0.0), (0.5, 1.0), (0.7, 0.5)];
    let s = manifold_err(&fold, &[[1, 2, 3], [1, 2, 4]]);
    assert!(s.contains("overlap"), "{s}");
}

#[test]
fn duplicate_nodes_are_rejected() {
    // Two stacked copies of a mesh, each on its own nodes.
    let (nodes, tris) = grid(3, 2, 0.0, 0.0, 1.0);
    let n = nodes.len();
    let all: Vec<_> = nodes.iter().chain(nodes.iter()).copied().collect();
    let second: Vec<_> = tris.iter().map(|t| t.map(|i| i + n)).collect();
    let both: Vec<_> = tris.iter().chain(second.iter()).copied().collect();
    let s = manifold_err(&all, &both);
    assert!(s.contains("same coordinates") && s.contains(":18:"), "{s}");
    // A slit: the bottom middle node of a 2 × 2 grid duplicated for the right-hand cell,
    // which cuts the mesh from the bottom edge to the centre.
    let (mut nodes, mut tris) = grid(2, 2, 0.0, 0.0, 1.0);
    nodes.push(nodes[1]);
    let twin = nodes.len();
    for t in tris.iter_mut().skip(2).take(2) {
        for v in t.iter_mut() {
            if *v == 2 {
                *v = twin;
            }
        }
    }
    let s = manifold_err(&nodes, &tris);
    assert!(s.contains("same coordinates"), "{s}");
}

#[test]
fn overlapping_pieces_are_rejected() {
    // Two squares on their own nodes, overlapping by a quarter.
    let (a_nodes, a_tris) = grid(1, 1, 0.0, 0.0, 1.0);
    let (b_nodes, b_tris) = grid(1, 1, 0.5, 0.5, 1.0);
    let n = a_nodes.len();
    let nodes: Vec<_> = a_nodes.iter().chain(b_nodes.iter()).copied().collect();
    let tris: Vec<_> = a_tris
        .iter()
        .copied()
        .chain(b_tris.iter().map(|t| t.map(|i| i + n)))
        .collect();
    let s = manifold_err(&nodes, &tris);
    assert!(s.contains("overlap"), "{s}");
    // A small square wholly inside a large one.
    let (b_nodes, b_tris) = grid(1, 1, 0.4, 0.2, 0.1);
    let nodes: Vec<_> = a_nodes.iter().chain(b_nodes.iter()).copied().collect();
    let tris: Vec<_> = a_tris
        .iter()
        .copied()
        .chain(b_tris.iter().map(|t| t.map(|i| i + n)))
        .collect();
    let s = manifold_err(&nodes, &tris);
    assert!(s.contains("overlap"), "{s}");
    // A fan that winds twice around its centre (spokes shared correctly, no edge
    // repeated): the ring nodes alternate between radius 1 and 1.5 on the two turns.
    let k = 6;
    let mut nodes = vec![(0.0, 0.0)];
    for i in 0..2 * k {
        let a = std::f64::consts::TAU * i as f64 / k as f64;
        let r = if i < k { 1.0 } else { 1.5 };
        nodes.push((r * a.cos(), r * a.sin()));
    }
    let tris: Vec<_> = (0..2 * k)
        .map(|i| [1, 2 + i, 2 + (i + 1) % (2 * k)])
        .collect();
    let s = manifold_err(&nodes, &tris);
    assert!(s.contains("overlap"), "{s}");
}

#[test]
fn node_errors_name_the_node_file() {
    let node = "4 2 0 0\n1 0 0\n2 1 0\n3 0 1\n4 5 5\n";
    let e = triangle::parse_triangle(
        (Path::new("u.node"), node),
        (Path::new("u.ele"), "1 3 0\n1 1 2 3\n"),
        None,
    )
    .expect_err("unused node");
    let s = e.to_string();
    assert!(s.starts_with("u.node:5:") && s.contains("not used"), "{s}");
}

#[test]
fn fan_winding_twice_round_its_node_is_rejected() {
    // Eight triangles round node 1 at the origin, two turns: the first turn on a ring
    // of radius 1, the second further out, the two joined where the second turn's last
    // boundary edge ends on the first turn's last one (at (1, 0)), so that no two
    // boundary edges cross and only the angle sum at the centre (720°) shows the
    // overlap.
    let nodes = [
        (0.0, 0.0),
        (1.0, 0.0),
        (0.0, 1.0),
        (-1.0, 0.0),
        (0.0, -1.0),
        (2.0, 1.0),
        (0.0, 2.0),
        (-2.0, 0.0),
        (0.0, -2.0),
    ];
    let tris: Vec<_> = (0..8).map(|i| [1, 2 + i, 2 + (i + 1) % 8]).collect();
    let s = manifold_err(&nodes, &tris);
    assert!(
        s.contains(":6:") && s.contains("overlap") && s.contains("720"),
        "{s}"
    );
}

/// A mesh that is sound in f64 but whose triangles have no area in f32 (1 mm cells 1e8 m
/// from the origin, where an f32 step is 8 m) is refused by the kernel when an f32 run
/// builds it: the error is an input error of the mesh file, not a kernel error with no
/// file.
#[test]
fn kernel_mesh_errors_name_the_mesh_file() {
    use debrisflow::run::{run, RunError, RunOptions};
    use debrisflow::scene::{Precision, Scene};
    let dir = std::env::temp_dir().join(format!("debrisflow-f32-mesh-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let msh = dir.join("far.msh");
    let x0 = 1e8;
    std::fs::write(
        &msh,
        format!(
            "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n4\n\
             1 {x0} 0 0\n2 {} 0 0\n3 {} 0.001 0\n4 {x0} 0.001 0\n$EndNodes\n\
             $Elements\n2\n1 2 2 0 1 1 2 3\n2 2 2 0 1 1 3 4\n$EndElements\n",
            x0 + 1e-3,
            x0 + 1e-3
        ),
    )
    .unwrap();
    let toml = "[mesh]\nfile = \"far.msh\"\n\n[topography]\nkind = \"mesh\"\n\n\
                [fluid]\nrheology = \"manning\"\ndensity = 1000.0\nmanning_n = 0.02\nh_min = 1e-4\n\n\
                [run]\nend_time = 0.1\noutput_interval = 0.1\n";
    let scene_path = dir.join("far.toml");
    std::fs::write(&scene_path, toml).unwrap();
    let scene = Scene::load(&scene_path).unwrap_or_else(|e| panic!("{e}"));
    let opt = |p| RunOptions {
        out: dir.join(format!("out-{p:?}")),
        precision: Some(p),
        until: None,
        quiet: true,
    };
    let stop = std::sync::atomic::AtomicBool::new(false);
    run(&scene, &opt(Precision::F64), &stop).unwrap_or_else(|e| panic!("f64: {e}"));
    match run(&scene, &opt(Precision::F32), &stop) {
        Err(RunError::Input(e)) => {
            assert_eq!(e.file, msh, "{e}");
            assert!(e.to_string().contains("mesh record"), "{e}");
        }
        other => panic!("expected an input error naming far.msh, got {other:?}"),
    }
    let _ = std::fs::remove_dir_all(&dir);
}
