//! Initial state from data: `[initial.grid]` (ESRI ASCII grids, bilinear) and
//! `initial.nodes_csv` (a nodal CSV).
//!
//! | test | norm | threshold |
//! |---|---|---|
//! | `linear_stage_grid_exact_at_nodes` | max over nodes of |h − (η(x, y) − z)| and |u − u(x, y)| for linear η, u on a grid | 1e-12 |
//! | `nodal_csv_by_index_and_position` | the listed nodes' h, η − z, u, v | exact (== the file's numbers) |
//! | `initial_data_errors` | the error names the key or line | message contains the reason |

use debrisflow::scene::Scene;
use std::path::PathBuf;

/// A fresh directory for one test's files.
fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("debrisflow-init-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const STRIP: &str = "[mesh.strip]\nlx = 2.0\nly = 1.0\nnx = 4\nny = 2\n[fluid]\nrheology = \"none\"\ndensity = 1000.0\nh_min = 1e-4\n[run]\nend_time = 1.0\noutput_interval = 0.1\n";

/// An ESRI grid of `f` at the centres of 0.3 m cells from (−0.2, −0.2), covering
/// [0, 2] × [0, 1] with no node on a cell centre (every node is interpolated).
fn asc(f: impl Fn(f64, f64) -> f64) -> String {
    let (nc, nr, c) = (8, 5, 0.3);
    let mut s = format!("ncols {nc}\nnrows {nr}\nxllcorner -0.2\nyllcorner -0.2\ncellsize {c}\nNODATA_value -9999\n");
    for r in 0..nr {
        let y = -0.05 + (nr - 1 - r) as f64 * c;
        let row: Vec<String> = (0..nc)
            .map(|i| format!("{:?}", f(-0.05 + i as f64 * c, y)))
            .collect();
        s += &row.join(" ");
        s += "\n";
    }
    s
}

fn load(d: &std::path::Path, extra: &str) -> debrisflow::error::Result<Scene> {
    let path = d.join("scene.toml");
    let text = format!("{STRIP}{extra}");
    std::fs::write(&path, &text).unwrap();
    Scene::from_toml(&path, &text)
}

#[test]
fn linear_stage_grid_exact_at_nodes() {
    let d = dir("grid");
    let eta = |x: f64, y: f64| 0.5 + 0.1 * x + 0.05 * y;
    let u = |x: f64, y: f64| 0.2 - 0.03 * x + 0.07 * y;
    std::fs::write(d.join("eta.asc"), asc(eta)).unwrap();
    std::fs::write(d.join("u.asc"), asc(u)).unwrap();
    let s = load(&d, "[initial.grid]\nstage = \"eta.asc\"\nu = \"u.asc\"\n").unwrap();
    let m = &s.mesh;
    let (mut eh, mut eu) = (0.0f64, 0.0f64);
    for i in 0..m.x.len() {
        let h = (eta(m.x[i], m.y[i]) - m.z[i]).max(0.0);
        eh = eh.max((s.initial.h[i] - h).abs());
        eu = eu.max((s.initial.u[i] - u(m.x[i], m.y[i])).abs());
        assert_eq!(s.initial.v[i], 0.0);
    }
    println!(
        "max |dh| {eh:.3e} m, max |du| {eu:.3e} m/s over {} nodes",
        m.x.len()
    );
    assert!(eh <= 1e-12 && eu <= 1e-12, "h {eh:e}, u {eu:e}");
    assert!(s.initial.h.iter().all(|&h| h > 0.0));
}

#[test]
fn nodal_csv_by_index_and_position() {
    let d = dir("csv");
    std::fs::write(
        d.join("a.csv"),
        "node,h,u,v\n0,0.25,0.5,-0.125\n7,0.0625,0,0\n",
    )
    .unwrap();
    std::fs::write(d.join("b.csv"), "x,y,eta\n1.0,0.5,0.75\n").unwrap();
    let s = load(&d, "[initial]\nnodes_csv = \"a.csv\"\n").unwrap();
    assert_eq!(
        (s.initial.h[0], s.initial.u[0], s.initial.v[0]),
        (0.25, 0.5, -0.125)
    );
    assert_eq!(s.initial.h[7], 0.0625);
    let listed = [0usize, 7];
    for i in 0..s.initial.h.len() {
        if !listed.contains(&i) {
            assert_eq!(s.initial.h[i], 0.0, "node {i} is not in the file");
        }
    }
    let s = load(&d, "[initial]\nnodes_csv = \"b.csv\"\n").unwrap();
    let m = &s.mesh;
    let k = (0..m.x.len())
        .find(|&k| m.x[k] == 1.0 && m.y[k] == 0.5)
        .unwrap();
    assert_eq!(s.initial.h[k], (0.75f64 - m.z[k]).max(0.0));
    assert!(s.initial.h[k] > 0.0);
}

#[test]
fn initial_data_errors() {
    let d = dir("errors");
    std::fs::write(d.join("c.csv"), "node,h,eta\n0,0.1,0.2\n").unwrap();
    let e = load(&d, "[initial]\nnodes_csv = \"c.csv\"\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("exactly one of `h` and `eta`"), "{e}");
    std::fs::write(d.join("d.csv"), "node,h\n99,0.1\n").unwrap();
    let e = load(&d, "[initial]\nnodes_csv = \"d.csv\"\n")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("node 99 is not on the mesh") && e.contains("d.csv:2"),
        "{e}"
    );
    std::fs::write(
        d.join("small.asc"),
        "ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 0.25\n1 1\n1 1\n",
    )
    .unwrap();
    let e = load(&d, "[initial.grid]\ndepth = \"small.asc\"\n")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("initial.grid.depth") && e.contains("outside the raster"),
        "{e}"
    );
    let e = load(&d, "[initial.grid]\nu = \"small.asc\"\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("exactly one of `depth` and `stage`"), "{e}");
}
