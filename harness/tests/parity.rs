//! Digest parity of the kernel's image runner with the harness, on the host and on an
//! emulated Cortex-M4F.

use debrisflow::export;
use debrisflow::run::{self, RunOptions};
use debrisflow::scene::{Precision, Scene};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Digest of `debrisflow run` on the scene (its own time loop, not the image's).
fn harness_digest(scene: &Scene, p: Precision, tag: &str) -> (u64, usize) {
    let out = std::env::temp_dir().join(format!(
        "debrisflow-parity-{}-{}-{tag}",
        std::process::id(),
        p.name()
    ));
    let opt = RunOptions {
        out: out.clone(),
        precision: Some(p),
        until: None,
        quiet: true,
    };
    let s = run::run(scene, &opt, &AtomicBool::new(false)).expect("harness run");
    let _ = std::fs::remove_dir_all(&out);
    (s.digest, s.steps)
}

#[test]
fn image_runner_matches_the_harness_on_the_host() {
    for f in [
        "fixtures/regression/particles_dry.toml",
        "fixtures/regression/exp2_short.toml",
    ] {
        let scene = Scene::load(&root().join(f)).unwrap();
        for p in [Precision::F64, Precision::F32] {
            let img = export::image_bytes(&scene, p).unwrap();
            let r = export::run_image_any(&img).unwrap();
            let (d, steps) = harness_digest(&scene, p, &scene.name);
            assert_eq!((r.digest, r.steps as usize), (d, steps), "{f} {}", p.name());
        }
    }
}
