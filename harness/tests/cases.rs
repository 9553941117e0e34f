//! The paper's cases, kind **validation / regression**: short versions of Experiment 1,
//! Experiment 2 and the synthetic Caraballeda fan, each checked bit for bit against golden
//! files (`debrisflow check`, like `regression.rs`), plus cheap physical assertions on the
//! same short runs. The full runs are documented commands in `docs/validation.md`, not
//! tests; `debrisflow report DIR` prints their figures.
//!
//! | test | scene | criterion |
//! |---|---|---|
//! | `case_goldens_match_bit_exactly` | `exp1_short`, `exp2_short`, `caraballeda_short` | every golden CSV cell equal bit for bit |
//! | `exp1_short_physics` | `exp1_short` (1.5 s) | volume error < 1e-12; max speed non-increasing from 0.4 s on (after the dam-break surge); front advances monotonically and stays on the channel |
//! | `exp2_short_physics` | `exp2_short` (0.5 s) | all 14 spheres present and moved downstream, none exited (free-slip walls: no wall-sphere lag is asserted) |
//! | `caraballeda_short_physics` | `caraballeda_short` (4 min, 2 × 20 boulders, the second batch drawn onto the first) | volume balance (V − V_in + V_out)/V_in < 1e-9 (`summary.csv`); the mud in the domain equals ∫Q dt of the scene's hydrograph over the run (exact for its piecewise-linear Q, nothing left through the shoreline) to 1e-9; no boulder thrown (none exited, all slower than 1 m/s), all inside the fan and 1-6 m |
//! | `report_reads_a_run` | `exp1_short` to 0.5 s, stored as the run `exp1_bingham_h03` | `debrisflow report` exits 0, prints that run's figures and "missing" for the others, writes its pictures; on an empty directory it exits 2 |

use debrisflow::cases::{self, Nodes, Table};
use debrisflow::scene::{BoundaryCondition, Scene};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_debrisflow"))
}

fn scene(s: &str) -> PathBuf {
    root().join(format!("fixtures/cases/{s}.toml"))
}

const SHORT: [&str; 3] = ["exp1_short", "exp2_short", "caraballeda_short"];

#[test]
fn case_goldens_match_bit_exactly() {
    for s in SHORT {
        let golden = root().join(format!("fixtures/cases/golden/{s}"));
        let out = bin()
            .arg("check")
            .arg(scene(s))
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

/// Runs a short scene into a fresh temporary directory.
fn run(s: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("df-cases-{s}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let st = bin()
        .arg("run")
        .arg(scene(s))
        .arg("--out")
        .arg(&dir)
        .arg("--quiet")
        .status()
        .unwrap();
    assert!(st.success(), "{s} failed");
    assert!(dir.join("COMPLETE").is_file());
    dir
}

fn volume_error(dir: &Path) -> f64 {
    Table::read(&dir.join("summary.csv"))
        .unwrap()
        .col("volume_error_rel")
        .unwrap()[0]
}

#[test]
fn exp1_short_physics() {
    let dir = run("exp1_short");
    assert!(volume_error(&dir).abs() < 1e-12, "{}", volume_error(&dir));
    let speed = cases::max_speed(&dir).unwrap();
    let after: Vec<f64> = speed
        .iter()
        .filter(|(t, _)| *t >= 0.4 - 1e-9)
        .map(|p| p.1)
        .collect();
    assert!(after.len() >= 10, "{speed:?}");
    for w in after.windows(2) {
        assert!(w[1] <= w[0], "max speed grew after the surge: {speed:?}");
    }
    assert!(
        after[after.len() - 1] < 0.8 * after[0],
        "max speed barely decays: {speed:?}"
    );
    let times: Vec<f64> = (0..=15).map(|k| 0.1 * k as f64).collect();
    let front = cases::spreading(&dir, &times).unwrap();
    // At t = 0 no arrival is recorded yet (the first arrival time is that of the first
    // step), so the diagram starts at the first output.
    let front = &front[1..];
    for w in front.windows(2) {
        assert!(w[1].1 >= w[0].1, "{front:?}");
    }
    // After 1.5 s the front is past the gate and still on the 1.9 m channel.
    let last = front.last().unwrap().1;
    assert!(last > 0.8 && last < 1.9, "front at 1.5 s: {last} m");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn exp2_short_physics() {
    let dir = run("exp2_short");
    let p = cases::particles(&dir).unwrap();
    assert_eq!(p.len(), 14);
    // Rows start at x = 0.3475 (ids 0-6) and 0.3725 (ids 7-13); y = -0.08 ... 0.08.
    for q in &p {
        let x0 = if q.id < 7 { 0.3475 } else { 0.3725 };
        assert!(q.x > x0 + 0.05, "sphere {} has not moved: {q:?}", q.id);
        assert!(q.state != "exited", "{q:?}");
    }
    // The scene's walls are free-slip: the depth-averaged flow has no profile across the
    // channel that would make the wall spheres lag the central ones (that lag came from a
    // per-stage slip factor whose effect depended on the time step; a frictional wall is
    // now `wall_friction`, which these scenes do not state).
    let _ = std::fs::remove_dir_all(&dir);
}

/// ∫Q dt over [0, `t_end`] s of the piecewise-linear hydrograph of the scene's inflow
/// boundary, m³: the trapezoid rule between the samples and the ends, exact for it.
fn inflow_volume(scene: &Scene, t_end: f64) -> f64 {
    let hg = scene
        .boundaries
        .iter()
        .find_map(|b| match &b.condition {
            BoundaryCondition::Inflow { hydrograph, .. } => Some(hydrograph),
            _ => None,
        })
        .expect("an inflow boundary");
    let mut t: Vec<f64> = vec![0.0, t_end];
    t.extend(hg.t.iter().copied().filter(|&x| x > 0.0 && x < t_end));
    t.sort_by(f64::total_cmp);
    t.windows(2)
        .map(|w| 0.5 * (hg.discharge(w[0]) + hg.discharge(w[1])) * (w[1] - w[0]))
        .sum()
}

#[test]
fn caraballeda_short_physics() {
    let dir = run("caraballeda_short");
    let ledger = Table::read(&dir.join("ledger.csv")).unwrap();
    let vol = ledger.col("volume_m3").unwrap();
    assert_eq!(vol[0], 0.0);
    // The scene starts dry: `summary.csv` gives (V − V_in + V_out) / V_in.
    let balance = volume_error(&dir);
    let t_end = ledger.col("t_s").unwrap().last().copied().unwrap();
    let sc = Scene::load(&scene("caraballeda_short")).unwrap();
    let expected = inflow_volume(&sc, t_end);
    let v_end = *vol.last().unwrap();
    println!(
        "caraballeda_short: V = {v_end} m3 at {t_end} s, integral of Q {expected} m3 (rel {:+.2e}), balance {balance:+.2e}",
        v_end / expected - 1.0
    );
    assert!(balance.abs() < 1e-9, "volume balance {balance:e}");
    // Measured 3e-16: the kernel takes Q at each step's midpoint, exact for a linear Q.
    assert!(
        (v_end / expected - 1.0).abs() < 1e-9,
        "volume {v_end} m3, hydrograph delivered {expected} m3"
    );
    assert!(*vol.last().unwrap() > 0.0, "no mud entered: {vol:?}");
    let nodes = Nodes::read(&dir).unwrap();
    assert!(nodes.front(0.01) > 0.0);
    let p = cases::particles(&dir).unwrap();
    assert_eq!(p.len(), 40);
    // The second batch is placed clear of the first: nothing is thrown, all stay, none
    // faster than 1 m/s.
    let v = Table::read(&dir.join("particles.csv")).unwrap();
    let (vx, vy, vz) = (
        v.col("vx").unwrap(),
        v.col("vy").unwrap(),
        v.col("vz").unwrap(),
    );
    for i in 0..vx.len() {
        let s = (vx[i] * vx[i] + vy[i] * vy[i] + vz[i] * vz[i]).sqrt();
        assert!(s < 1.0, "boulder {i} at {s} m/s");
    }
    for q in &p {
        assert!(q.state != "exited", "{q:?}");
        assert!(q.x >= 0.0 && q.x <= 1200.0 && q.y.abs() <= 672.0, "{q:?}");
        assert!(q.d >= 1.0 && q.d <= 6.0, "{q:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `debrisflow report`: a 0.5 s Experiment 1 run stored under the name of the full run
/// `exp1_bingham_h03` (the same scene and mesh) is found and measured, the other runs are
/// reported missing, and its pictures are written; a directory with none of the runs is
/// an error (exit 2).
#[test]
fn report_reads_a_run() {
    let base = std::env::temp_dir().join(format!("df-report-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let empty = base.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let report = |dir: &Path| {
        bin()
            .arg("report")
            .arg(dir)
            .arg("--scenes")
            .arg(root().join("fixtures/cases"))
            .output()
            .unwrap()
    };
    let out = report(&empty);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let runs = base.join("runs");
    let st = bin()
        .arg("run")
        .arg(scene("exp1_short"))
        .args(["--until", "0.5", "--quiet", "--out"])
        .arg(runs.join("exp1_bingham_h03"))
        .status()
        .unwrap();
    assert!(st.success());
    let out = report(&runs);
    let text = String::from_utf8_lossy(&out.stdout);
    println!("{text}");
    assert_eq!(
        out.status.code(),
        Some(0),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("exp1_bingham_h03: stop"), "{text}");
    assert!(text.contains("exp1_cross_h03: missing"), "{text}");
    assert!(text.contains("caraballeda-synthetic: missing"), "{text}");
    for png in [
        "exp1_spreading.png",
        "exp1_bingham_h03_final.png",
        "fan_bed.png",
    ] {
        assert!(runs.join("img").join(png).is_file(), "{png} not written");
    }
    let _ = std::fs::remove_dir_all(&base);
}
