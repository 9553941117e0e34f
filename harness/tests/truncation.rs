//! Every prefix of every fixture parses to a value or an error, never a panic; and the
//! errors of a truncated file name that file.

use debrisflow::mesh_io::{gmsh, triangle};
use debrisflow::scene::Scene;
use debrisflow::topo::parse_asc;
use std::path::Path;

fn fixture(name: &str) -> String {
    std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../fixtures/io")
            .join(name),
    )
    .unwrap()
}

/// Cut points: every byte for short texts, every line end otherwise.
fn cuts(text: &str) -> Vec<usize> {
    if text.len() < 4000 {
        (0..text.len())
            .filter(|&i| text.is_char_boundary(i))
            .collect()
    } else {
        text.match_indices('\n').map(|(i, _)| i).collect()
    }
}

#[test]
fn truncated_meshes_and_rasters() {
    for name in ["square41.msh", "strip.msh"] {
        let t = fixture(name);
        for c in cuts(&t) {
            if let Err(e) = gmsh::parse_msh(Path::new(name), &t[..c]) {
                assert!(e.to_string().starts_with(name), "{e}");
            }
        }
    }
    let m = gmsh::parse_msh(Path::new("strip.msh"), &fixture("strip.msh")).unwrap();
    let (node, ele, poly) = triangle::write_triangle(&m);
    for c in cuts(&node) {
        let _ = triangle::parse_triangle(
            (Path::new("a.node"), &node[..c]),
            (Path::new("a.ele"), &ele),
            Some((Path::new("a.poly"), &poly)),
        );
    }
    for c in cuts(&ele) {
        let _ = triangle::parse_triangle(
            (Path::new("a.node"), &node),
            (Path::new("a.ele"), &ele[..c]),
            Some((Path::new("a.poly"), &poly)),
        );
    }
    for c in cuts(&poly) {
        let _ = triangle::parse_triangle(
            (Path::new("a.node"), &node),
            (Path::new("a.ele"), &ele),
            Some((Path::new("a.poly"), &poly[..c])),
        );
    }
    let a = fixture("tiny.asc");
    for c in cuts(&a) {
        let _ = parse_asc(Path::new("tiny.asc"), &a[..c]);
    }
}

#[test]
fn truncated_scenes() {
    for name in ["exp2.toml", "strip_file.toml"] {
        let t = fixture(name);
        let p = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../fixtures/io")
            .join(name);
        for (i, _) in t.match_indices('\n') {
            if let Err(e) = Scene::from_toml(&p, &t[..i]) {
                assert!(
                    e.to_string().contains(name) || e.to_string().contains(".msh"),
                    "{e}"
                );
            }
        }
    }
}
