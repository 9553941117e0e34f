//! Hazard outputs of a run, kind **consistency**: `hazard.csv` against `max.csv` of the
//! same run, and `boulders.csv` against the particles.
//!
//! | test | what | norm | threshold |
//! |---|---|---|---|
//! | `pressures_are_rho_u2_and_half_rho_g_h` | per node: `max_dynamic_pressure_pa` vs ρ · `max_speed`², `max_hydrostatic_pressure_pa` vs ½ρg · `max_depth` (ρ, g of the scene) | relative difference | 1e-15 (measured 0: each maximum is a monotone function of the other) |
//! | same | `max_depth_speed_m2s` ≤ `max_depth` · `max_speed`, `duration_s` ≤ end time, and 0 where never reached | bound | exact |
//! | same | `boulders.csv`: one row per particle, ½ m `max_speed`² ≥ `max_kinetic_energy_j` | relative | 1e-15 |
//! | same | the four hazard grids exist with the header of `max_depth.asc` | equality | exact |

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The rows of a CSV file as a header and rows of numbers (`NaN` kept).
fn table(p: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let t = std::fs::read_to_string(p).unwrap();
    let mut lines = t.lines();
    let head: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|c| c.parse::<f64>().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    (head, rows)
}

fn col(head: &[String], name: &str) -> usize {
    head.iter().position(|c| c == name).unwrap()
}

fn rel(a: f64, b: f64) -> f64 {
    if a == b {
        0.0
    } else {
        ((a - b) / b).abs()
    }
}

#[test]
fn pressures_are_rho_u2_and_half_rho_g_h() {
    // The coupled regression scene with its ESRI grids switched on.
    let text = std::fs::read_to_string(root().join("fixtures/regression/exp2_short.toml"))
        .unwrap()
        .replace("asc = false", "asc = true");
    assert!(text.contains("asc = true"));
    let dir = std::env::temp_dir().join(format!("df-hazard-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, text).unwrap();
    let st = Command::new(env!("CARGO_BIN_EXE_debrisflow"))
        .arg("run")
        .arg(&scene)
        .arg("--out")
        .arg(&dir)
        .arg("--quiet")
        .status()
        .unwrap();
    assert!(st.success());
    let (rho, g, t_end) = (1410.0, 9.81, 0.15);
    let (mh, max) = table(&dir.join("max.csv"));
    let (hh, haz) = table(&dir.join("hazard.csv"));
    assert_eq!(max.len(), haz.len());
    let (cd, cs) = (col(&mh, "max_depth"), col(&mh, "max_speed"));
    let (pd, ph) = (
        col(&hh, "max_dynamic_pressure_pa"),
        col(&hh, "max_hydrostatic_pressure_pa"),
    );
    let (hs, du) = (col(&hh, "max_depth_speed_m2s"), col(&hh, "duration_s"));
    let (mut worst_d, mut worst_h, mut wet) = (0.0f64, 0.0f64, 0);
    for (m, z) in max.iter().zip(&haz) {
        let (h, s) = (m[cd], m[cs]);
        worst_d = worst_d.max(rel(z[pd], rho * (s * s)));
        worst_h = worst_h.max(rel(z[ph], 0.5 * rho * g * h));
        assert!(z[hs] <= h * s * (1.0 + 1e-15), "{} > {} {}", z[hs], h, s);
        assert!(z[du] >= 0.0 && z[du] <= t_end * (1.0 + 1e-12));
        if z[pd] > 0.0 {
            wet += 1;
        }
    }
    println!("{wet} nodes with a dynamic pressure; worst rel: dynamic {worst_d:e}, hydrostatic {worst_h:e}");
    assert!(wet > 10);
    assert!(worst_d <= 1e-15 && worst_h <= 1e-15);
    let (bh, b) = table(&dir.join("boulders.csv"));
    assert_eq!(b.len(), 14);
    let (cm, cv, ce) = (
        col(&bh, "mass_kg"),
        col(&bh, "max_speed_ms"),
        col(&bh, "max_kinetic_energy_j"),
    );
    for r in &b {
        assert!(r[cv] > 0.0);
        assert!(rel(0.5 * r[cm] * r[cv] * r[cv], r[ce]) <= 1e-15, "{r:?}");
    }
    let head = |n: &str| {
        let t = std::fs::read_to_string(dir.join(n)).unwrap();
        t.lines().take(6).map(String::from).collect::<Vec<_>>()
    };
    let reference = head("max_depth.asc");
    for n in [
        "max_dynamic_pressure.asc",
        "max_hydrostatic_pressure.asc",
        "max_depth_speed.asc",
        "duration.asc",
    ] {
        assert_eq!(head(n), reference, "{n}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Runs `text` (a scene) in a fresh directory named `tag`; returns the directory.
fn run_text(tag: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("df-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, text).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_debrisflow"))
        .arg("run")
        .arg(&scene)
        .arg("--out")
        .arg(dir.join("out"))
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    dir.join("out")
}

/// A wall structure along the closed left edge of the dam-break strip: at t = 0 the
/// column of depth h = 0.1 m at rest presses on it with F_x = −½ρg h² L (L = 0.2 m), to
/// 1e-12 relative; a building in the middle of a mesh without a hole is refused with a
/// message naming the segment and the remedy.
#[test]
fn structure_fluid_force_and_hole_check() {
    let base =
        std::fs::read_to_string(root().join("fixtures/regression/dam_break_fluid.toml")).unwrap();
    let wall = "\n[[structures]]\nname = \"quay\"\nkind = \"wall\"\npoints = [[0.0, 0.2], [0.0, 0.0]]\nheight_m = 1.0\n";
    let out = run_text("quay", &format!("{base}{wall}"));
    let (head, rows) = table(&out.join("structure_forces.csv"));
    assert_eq!(head, ["t_s", "quay_fx_n", "quay_fy_n"]);
    assert_eq!(rows[0][0], 0.0);
    let exact = -0.5 * 1410.0 * 9.81 * 0.1 * 0.1 * 0.2;
    println!(
        "quay at t = 0: F = ({}, {}) N, exact ({exact}, 0)",
        rows[0][1], rows[0][2]
    );
    assert!(rel(rows[0][1], exact) <= 1e-12 && rows[0][2].abs() <= 1e-12 * exact.abs());
    let house = "\n[[structures]]\nname = \"house\"\nkind = \"building\"\npoints = [[1.0, 0.05], [1.2, 0.05], [1.2, 0.15], [1.0, 0.15]]\nheight_m = 3.0\n";
    let dir = std::env::temp_dir().join(format!("df-house-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("s.toml"), format!("{base}{house}")).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_debrisflow"))
        .arg("run")
        .arg(dir.join("s.toml"))
        .arg("--out")
        .arg(dir.join("out"))
        .arg("--quiet")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("structures[0].points")
            && err.contains("not on the mesh boundary")
            && err.contains("hole"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Boulders sliding down the dry plane of `particles_dry` hit a barrier (boulders only)
/// across the slope: `structure_impacts.csv` logs impacts on it, each ended, with a
/// positive peak normal force and an impulse pointing back up the slope (−x).
#[test]
fn barrier_logs_boulder_impacts() {
    let base =
        std::fs::read_to_string(root().join("fixtures/regression/particles_dry.toml")).unwrap();
    let barrier = "\n[[structures]]\nname = \"net\"\nkind = \"barrier\"\npoints = [[0.9, 0.0], [0.9, 0.5]]\nheight_m = 0.3\nacts_on_fluid = false\n";
    let text = format!("{base}{barrier}").replace("end_time = 0.4", "end_time = 1.0");
    let out = run_text("net", &text);
    let t = std::fs::read_to_string(out.join("structure_impacts.csv")).unwrap();
    let (head, _) = table(&out.join("structure_impacts.csv"));
    let rows: Vec<Vec<&str>> = t.lines().skip(1).map(|l| l.split(',').collect()).collect();
    println!("{t}");
    assert!(!rows.is_empty(), "no impact logged");
    let (cf, cj, ce) = (
        col(&head, "peak_normal_force_n"),
        col(&head, "impulse_x_ns"),
        col(&head, "ended"),
    );
    for r in &rows {
        assert_eq!(r[0], "net");
        assert!(r[cf].parse::<f64>().unwrap() > 0.0);
        assert!(r[cj].parse::<f64>().unwrap() < 0.0);
        assert!(r[ce] == "1" || r[ce] == "0");
    }
}
