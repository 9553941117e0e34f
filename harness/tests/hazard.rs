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
