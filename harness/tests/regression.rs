//! Golden-file regression and determinism of whole runs, kind **regression**.
//!
//! | test | what | criterion |
//! |---|---|---|
//! | `goldens_match_bit_exactly` | fluid-only, particles-only and coupled short scenes | every golden CSV cell equal bit for bit (`debrisflow check`, exit 0) |
//! | `same_scene_twice_same_bytes` | the coupled scene run twice | identical bytes of every golden CSV except the wall-time column |
//! | `fluid_only_scene_has_no_particle_storage` | `debrisflow info` | 0 bytes of DEM state, fluid-only path named |
//! | `sparse_neighbour_grid_gives_the_golden_bits` | the coupled and particles-only scenes with `neighbour_grid = "sparse"` | every golden CSV cell of the dense grid's goldens equal bit for bit |
//! | `bad_scene_exits_2_without_complete_marker` | a scene with an unknown key, and a kernel error | exit 2, one message naming the file and key, no `COMPLETE` |
//!
//! The goldens were blessed by a release-profile build; this suite runs the test profile,
//! and `.ci/run` checks one scene again with the unoptimised dev profile, so the digest is
//! shown to be the same across build profiles.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_debrisflow"))
}

const SCENES: [&str; 3] = ["dam_break_fluid", "particles_dry", "exp2_short"];

#[test]
fn goldens_match_bit_exactly() {
    for s in SCENES {
        let scene = root().join(format!("fixtures/regression/{s}.toml"));
        let golden = root().join(format!("fixtures/regression/golden/{s}"));
        let out = bin()
            .arg("check")
            .arg(&scene)
            .arg("--golden")
            .arg(&golden)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{s}: golden mismatch\n{text}\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(text.contains("bit-exact"), "{text}");
    }
}

/// The neighbour search only proposes candidate pairs; the kernel tests and orders them
/// itself, so the hashed grid must reproduce the dense grid's goldens exactly.
#[test]
fn sparse_neighbour_grid_gives_the_golden_bits() {
    let dir = std::env::temp_dir().join(format!("debrisflow-sparse-grid-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for s in ["particles_dry", "exp2_short"] {
        let text =
            std::fs::read_to_string(root().join(format!("fixtures/regression/{s}.toml"))).unwrap();
        assert!(text.contains("\n[dem]\n"), "{s}: no [dem] table");
        let scene = dir.join(format!("{s}.toml"));
        std::fs::write(
            &scene,
            text.replace("\n[dem]\n", "\n[dem]\nneighbour_grid = \"sparse\"\n"),
        )
        .unwrap();
        let out = bin()
            .arg("check")
            .arg(&scene)
            .arg("--golden")
            .arg(root().join(format!("fixtures/regression/golden/{s}")))
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{s} on the sparse grid: golden mismatch\n{text}\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(text.contains("bit-exact"), "{text}");
        // The key takes effect: the hashed grid's storage (8 words per particle and 4) is
        // not the dense grid's (4 cells per particle), so the DEM state differs in size.
        let info = |p: &Path| {
            let o = bin().arg("info").arg(p).output().unwrap();
            assert!(o.status.success());
            String::from_utf8_lossy(&o.stdout).into_owned()
        };
        let dense = info(&root().join(format!("fixtures/regression/{s}.toml")));
        let sparse = info(&scene);
        assert_ne!(
            dense, sparse,
            "{s}: neighbour_grid = \"sparse\" changed nothing"
        );
    }
}

fn run_to(scene: &Path, dir: &Path) {
    let st = bin()
        .arg("run")
        .arg(scene)
        .arg("--out")
        .arg(dir)
        .arg("--quiet")
        .status()
        .unwrap();
    assert!(st.success());
    assert!(dir.join("COMPLETE").is_file());
}

#[test]
fn same_scene_twice_same_bytes() {
    let scene = root().join("fixtures/regression/exp2_short.toml");
    let base = std::env::temp_dir().join(format!("df-twice-{}", std::process::id()));
    let (a, b) = (base.join("a"), base.join("b"));
    run_to(&scene, &a);
    run_to(&scene, &b);
    for f in [
        "ledger.csv",
        "nodes.csv",
        "particles.csv",
        "probes.csv",
        "max.csv",
    ] {
        let x = std::fs::read(a.join(f)).unwrap();
        let y = std::fs::read(b.join(f)).unwrap();
        assert!(x == y, "{f} differs between two runs");
    }
    // summary.csv: identical but for the wall time.
    let strip = |p: &Path| -> Vec<String> {
        let t = std::fs::read_to_string(p).unwrap();
        let rows: Vec<Vec<String>> = t
            .lines()
            .map(|l| l.split(',').map(String::from).collect())
            .collect();
        let col = rows[0].iter().position(|c| c == "wall_time_s").unwrap();
        rows.into_iter()
            .map(|mut r| {
                r.remove(col);
                r.join(",")
            })
            .collect()
    };
    assert_eq!(strip(&a.join("summary.csv")), strip(&b.join("summary.csv")));
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn fluid_only_scene_has_no_particle_storage() {
    let scene = root().join("fixtures/regression/dam_break_fluid.toml");
    let out = bin().arg("info").arg(&scene).output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("fluid-only path"), "{text}");
    for line in text
        .lines()
        .filter(|l| l.trim_start().starts_with("f64 ") && l.contains(" = "))
    {
        // "f64 <mesh> + <fluid> + <dem> = <total>": the DEM share is zero.
        let parts: Vec<&str> = line.split_whitespace().collect();
        assert_eq!(parts[5], "0", "{line}");
    }
    let coupled = root().join("fixtures/regression/exp2_short.toml");
    let text = String::from_utf8_lossy(&bin().arg("info").arg(&coupled).output().unwrap().stdout)
        .to_string();
    assert!(text.contains("particles: 14"), "{text}");
}

#[test]
fn bad_scene_exits_2_without_complete_marker() {
    let dir = std::env::temp_dir().join(format!("df-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good =
        std::fs::read_to_string(root().join("fixtures/regression/dam_break_fluid.toml")).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, good.replace("[run]", "[run]\nspeed_of_light = 3e8")).unwrap();
    let out = bin()
        .arg("run")
        .arg(&bad)
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml") && err.contains("speed_of_light"),
        "{err}"
    );
    assert!(!dir.join("out").join("COMPLETE").exists());
    // A failure found during the run (a particle released outside the mesh) surfaces
    // the same way, after the output directory exists: exit 2, no COMPLETE marker.
    let dry =
        std::fs::read_to_string(root().join("fixtures/regression/particles_dry.toml")).unwrap();
    let off = dir.join("off.toml");
    std::fs::write(
        &off,
        dry.replace("{ x = 0.70, y = 0.10", "{ x = 7.0, y = 0.10"),
    )
    .unwrap();
    let out = bin()
        .arg("run")
        .arg(&off)
        .arg("--out")
        .arg(dir.join("off"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("outside the mesh"), "{err}");
    assert!(!dir.join("off").join("COMPLETE").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Ctrl-C (SIGINT) stops a run cleanly: exit 130, the outputs so far written, the
/// directory marked `INCOMPLETE` and never `COMPLETE`, `summary.csv` saying so. The
/// signal goes as soon as the run has created its output directory (its handlers are
/// installed before), not after a fixed delay that a fast machine can outrun: the
/// default scene's 30 s took 1.5 s in a debug build.
#[test]
fn interrupt_writes_partial_outputs_marked_incomplete() {
    let dir = std::env::temp_dir().join(format!("df-int-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut child = bin()
        .args(["run", "--until", "30", "--quiet", "--out"])
        .arg(&dir)
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while !dir.is_dir() {
        assert!(
            t0.elapsed() < std::time::Duration::from_secs(60),
            "the run made no output directory in 60 s"
        );
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before it wrote anything"
        );
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let st = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let code = child.wait().unwrap().code();
    assert_eq!(code, Some(130));
    assert!(dir.join("INCOMPLETE").is_file());
    assert!(!dir.join("COMPLETE").exists());
    let summary = std::fs::read_to_string(dir.join("summary.csv")).unwrap();
    assert!(summary.trim_end().ends_with("false"), "{summary}");
    let _ = std::fs::remove_dir_all(&dir);
}
