//! Node and element renumbering (`[mesh] renumber`, `mesh_io::renumber`).
//!
//! | test | what it checks (norm, threshold) |
//! |---|---|
//! | `every_numbering_is_a_permutation` | RCM and Hilbert give every node and element of a shuffled mesh exactly one kernel index, and the kernel mesh maps back to the original triangles, node for node (exact) |
//! | `rcm_narrows_the_bandwidth_of_a_shuffled_mesh` | bandwidth (largest node-index difference in a triangle) after RCM ≤ before, on a shuffled mesh, and at most 3× the structured mesh's (exact integers) |
//! | `numbering_is_deterministic` | two numberings of the same mesh are equal (exact) |
//! | `outputs_are_in_the_file_numbering` | a run of a shuffled Gmsh mesh with `renumber = "rcm"`, `"hilbert"` and of the committed `strip_file.toml` writes `nodes.csv`, `probes.csv`, `max.csv`, `ledger.csv`, `particles.csv` that match the `renumber = "none"` run value by value within 1e-8 relative + 1e-9 absolute (only the summation order changes, by a few 1e-15 per sum; the DEM's discrete choices — sub-step counts, clusters, impacts — and the wet/dry tests grow that to at most 1.2e-10 relative in the flow, and the particle overlap ratio, a difference of nearly equal lengths, to 1.8e-10 absolute), and the node and coordinate columns exactly |
//! | `flux_corrected_outputs_are_in_the_file_numbering` | the same for the shuffled mesh with `scheme = "fct"`, three stages, Cr 1, e = 0.4, `momentum = "conservative-graph"` (same tolerances; the active-element count of the ledger exactly) |
//! | `renumbered_runs_repeat_bit_for_bit` | two runs of the same renumbered scene write byte-identical `nodes.csv` and the same digest |
//! | `images_carry_the_kernel_numbering` | the scene image of a renumbered scene runs to the harness's digest and step count (exact) |

use debrisflow::export;
use debrisflow::golden::{compare_csv, Tolerance};
use debrisflow::mesh_io::generate::{self, SideTags, StripParams};
use debrisflow::mesh_io::gmsh::write_msh41;
use debrisflow::mesh_io::renumber::{bandwidth, Numbering, Renumbering};
use debrisflow::mesh_io::HostMesh;
use debrisflow::run::{self, RunOptions};
use debrisflow::scene::{Precision, Scene};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir()
        .join(format!("debrisflow-renumber-{}", std::process::id()))
        .join(name);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A 4 m × 1 m strip of `nx × ny` cells, tags left/right/bottom/top.
fn strip(nx: usize, ny: usize) -> HostMesh {
    generate::strip(&StripParams {
        x0: 0.0,
        y0: 0.0,
        lx: 4.0,
        ly: 1.0,
        nx,
        ny,
        tags: SideTags::default(),
    })
    .unwrap()
}

/// A seeded permutation of `0..n` (a 64-bit LCG driving Fisher–Yates).
fn permutation(n: usize, seed: u64) -> Vec<u32> {
    let mut p: Vec<u32> = (0..n as u32).collect();
    let mut s = seed;
    for i in (1..n).rev() {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let j = ((s >> 33) % (i as u64 + 1)) as usize;
        p.swap(i, j);
    }
    p
}

/// `m` with its nodes and triangles in a seeded random order.
fn shuffled(m: &HostMesh, seed: u64) -> HostMesh {
    let order = permutation(m.node_count(), seed);
    let mut new = vec![0u32; order.len()];
    for (k, &i) in order.iter().enumerate() {
        new[i as usize] = k as u32;
    }
    let tri_order = permutation(m.triangles.len(), seed ^ 0x9e37);
    let pick = |a: &[f64]| order.iter().map(|&i| a[i as usize]).collect();
    HostMesh {
        x: pick(&m.x),
        y: pick(&m.y),
        z: pick(&m.z),
        triangles: tri_order
            .iter()
            .map(|&e| m.triangles[e as usize].map(|i| new[i as usize]))
            .collect(),
        boundary: m
            .boundary
            .iter()
            .map(|&(a, b, t)| (new[a as usize], new[b as usize], t))
            .collect(),
        tag_names: m.tag_names.clone(),
    }
}

#[test]
fn every_numbering_is_a_permutation() {
    let m = shuffled(&strip(12, 5), 7);
    for how in [Renumbering::Rcm, Renumbering::Hilbert] {
        let n = Numbering::of(&m, how);
        let mut seen = vec![false; m.node_count()];
        for i in 0..m.node_count() as u32 {
            let k = n.node(i) as usize;
            assert!(!seen[k], "{how:?}: kernel node {k} given twice");
            seen[k] = true;
            assert_eq!(n.original_node(k as u32), i, "{how:?}");
        }
        let mut seen = vec![false; m.triangles.len()];
        for e in 0..m.triangles.len() as u32 {
            let k = n.elem(e) as usize;
            assert!(!seen[k], "{how:?}: kernel element {k} given twice");
            seen[k] = true;
            assert_eq!(n.original_elem(k as u32), e, "{how:?}");
        }
        let km = n.kernel_mesh(&m);
        for (k, t) in km.triangles.iter().enumerate() {
            let back = t.map(|v| n.original_node(v));
            assert_eq!(
                back,
                m.triangles[n.original_elem(k as u32) as usize],
                "{how:?}"
            );
        }
        for (k, &x) in km.x.iter().enumerate() {
            assert_eq!(
                x.to_bits(),
                m.x[n.original_node(k as u32) as usize].to_bits()
            );
        }
        let mut field = vec![0.0; m.node_count()];
        n.to_original(&n.to_kernel(&m.y), &mut field);
        assert_eq!(field, m.y);
    }
}

#[test]
fn rcm_narrows_the_bandwidth_of_a_shuffled_mesh() {
    let structured = strip(40, 10);
    let m = shuffled(&structured, 11);
    let before = bandwidth(&m);
    let after = bandwidth(&Numbering::of(&m, Renumbering::Rcm).kernel_mesh(&m));
    let own = bandwidth(&structured);
    eprintln!("bandwidth: structured {own}, shuffled {before}, after RCM {after}");
    assert!(
        after <= before,
        "RCM widened the bandwidth: {before} -> {after}"
    );
    assert!(
        after <= 3 * own,
        "RCM bandwidth {after} vs structured {own}"
    );
}

#[test]
fn numbering_is_deterministic() {
    let m = shuffled(&strip(20, 6), 3);
    for how in [Renumbering::Rcm, Renumbering::Hilbert] {
        assert_eq!(Numbering::of(&m, how), Numbering::of(&m.clone(), how));
    }
}

/// A dam break on the shuffled strip (Gmsh 4.1 file): an outflow on the right, a probe,
/// two boulders.
fn shuffled_scene(dir: &Path, renumber: &str) -> PathBuf {
    shuffled_scene_with(dir, renumber, "", "")
}

/// [`shuffled_scene`] with the extra `[fluid]` lines `numerics`, written as
/// `shuffled_{renumber}{suffix}.toml`.
fn shuffled_scene_with(dir: &Path, renumber: &str, numerics: &str, suffix: &str) -> PathBuf {
    let msh = dir.join("shuffled.msh");
    if !msh.exists() {
        std::fs::write(&msh, write_msh41(&shuffled(&strip(24, 6), 5))).unwrap();
    }
    let toml = format!(
        "[mesh]\nfile = \"shuffled.msh\"\nrenumber = \"{renumber}\"\n\n\
         [fluid]\nrheology = \"manning\"\ndensity = 1000.0\nmanning_n = 0.02\nh_min = 1e-4\n{numerics}\n\
         [[initial.region]]\npolygon = [[-1.0, -1.0], [1.5, -1.0], [1.5, 2.0], [-1.0, 2.0]]\ndepth = 0.3\n\n\
         [[boundary]]\ntag = \"right\"\nkind = \"outflow\"\n\n\
         [[probe]]\nname = \"p\"\nx = 2.1\ny = 0.45\n\n\
         [particles]\ndensity = 2500.0\nlist = [{{ x = 1.0, y = 0.3, d = 0.05 }}, {{ x = 1.2, y = 0.7, d = 0.05 }}]\n\n\
         [dem]\nstiffness = 1.0e6\nrestitution = 0.5\nfriction = 0.4\n\n\
         [run]\nend_time = 0.6\noutput_interval = 0.2\n\n\
         [output]\npng = false\nasc = false\n"
    );
    let p = dir.join(format!("shuffled_{renumber}{suffix}.toml"));
    std::fs::write(&p, toml).unwrap();
    p
}

fn run_to(scene: &Scene, out: &Path) -> run::RunSummary {
    let opt = RunOptions {
        out: out.to_path_buf(),
        precision: Some(Precision::F64),
        until: None,
        quiet: true,
    };
    run::run(scene, &opt, &AtomicBool::new(false)).unwrap_or_else(|e| panic!("{e}"))
}

/// Largest tolerance mismatch between the CSVs of two runs (none expected).
fn assert_same_outputs(a: &Path, b: &Path, what: &str) {
    let tol = Tolerance {
        rtol: 1e-8,
        atol: 1e-9,
    };
    for f in [
        "nodes.csv",
        "probes.csv",
        "max.csv",
        "ledger.csv",
        "particles.csv",
    ] {
        let m = compare_csv(&a.join(f), &b.join(f), tol, 5).unwrap();
        assert!(m.is_empty(), "{what}: {f}: {:?}", m);
        // Node numbers and coordinates are the file's, exactly.
        let m = compare_csv(&a.join(f), &b.join(f), Tolerance::EXACT, 0).unwrap();
        let worst = m.iter().filter_map(|d| d.diff).fold(0.0, f64::max);
        eprintln!(
            "{what}: {f}: {} values differ in their bits, largest difference {worst:e}",
            m.len()
        );
        for d in &m {
            let c = d.column.as_deref().unwrap_or("");
            assert!(
                !matches!(c, "id" | "x" | "y" | "z") || f == "particles.csv",
                "{what}: {f}: {d:?}"
            );
        }
    }
}

/// The same with the flux-corrected scheme (three stages, Cr 1, e = 0.4, the graph
/// momentum form), whose corrections leave round-off depths ahead of a front that depend
/// on the summation order: they must change neither the outputs nor the active set.
#[test]
fn flux_corrected_outputs_are_in_the_file_numbering() {
    let dir = tmp("outputs_fct");
    let numerics = "scheme = \"fct\"\nstages = 3\ncourant = 1.0\nlumping = 0.4\n\
                    momentum = \"conservative-graph\"\n";
    let none = Scene::load(&shuffled_scene_with(&dir, "none", numerics, "_fct")).unwrap();
    run_to(&none, &dir.join("out_none"));
    for how in ["rcm", "hilbert"] {
        let s = Scene::load(&shuffled_scene_with(&dir, how, numerics, "_fct")).unwrap();
        assert!(!s.numbering.is_identity());
        run_to(&s, &dir.join(format!("out_{how}")));
        assert_same_outputs(&dir.join("out_none"), &dir.join(format!("out_{how}")), how);
    }
}

#[test]
fn outputs_are_in_the_file_numbering() {
    let dir = tmp("outputs");
    let none = Scene::load(&shuffled_scene(&dir, "none")).unwrap();
    assert!(none.numbering.is_identity());
    run_to(&none, &dir.join("out_none"));
    for how in ["rcm", "hilbert"] {
        let s = Scene::load(&shuffled_scene(&dir, how)).unwrap();
        assert!(!s.numbering.is_identity());
        run_to(&s, &dir.join(format!("out_{how}")));
        assert_same_outputs(&dir.join("out_none"), &dir.join(format!("out_{how}")), how);
    }
    // The committed Gmsh fixture, whose default is RCM.
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/io/strip_file.toml");
    let text = std::fs::read_to_string(&fixture).unwrap();
    let rcm = Scene::load(&fixture).unwrap();
    assert!(
        !rcm.numbering.is_identity(),
        "files are renumbered by default"
    );
    let plain = text.replace(
        "file = \"strip.msh\"",
        "file = \"strip.msh\"\nrenumber = \"none\"",
    );
    let none = Scene::from_toml(&fixture, &plain).unwrap();
    assert!(none.numbering.is_identity());
    run_to(&rcm, &dir.join("strip_rcm"));
    run_to(&none, &dir.join("strip_none"));
    assert_same_outputs(
        &dir.join("strip_none"),
        &dir.join("strip_rcm"),
        "strip_file",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn renumbered_runs_repeat_bit_for_bit() {
    let dir = tmp("repeat");
    let s = Scene::load(&shuffled_scene(&dir, "rcm")).unwrap();
    let a = run_to(&s, &dir.join("a"));
    let s2 = Scene::load(&shuffled_scene(&dir, "rcm")).unwrap();
    let b = run_to(&s2, &dir.join("b"));
    assert_eq!(a.digest, b.digest);
    let na = std::fs::read(dir.join("a/nodes.csv")).unwrap();
    let nb = std::fs::read(dir.join("b/nodes.csv")).unwrap();
    assert!(na == nb, "nodes.csv differs between two runs");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn images_carry_the_kernel_numbering() {
    let dir = tmp("image");
    let s = Scene::load(&shuffled_scene(&dir, "rcm")).unwrap();
    let h = run_to(&s, &dir.join("out"));
    let img = export::image_bytes(&s, Precision::F64).unwrap();
    let r = export::run_image_any(&img).unwrap();
    assert_eq!((r.digest, r.steps as usize), (h.digest, h.steps));
    let _ = std::fs::remove_dir_all(&dir);
}
