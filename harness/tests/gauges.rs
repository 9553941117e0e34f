//! Gauge errors against measured series (`debrisflow gauges`), kind **unit** on synthetic
//! series whose errors are known in closed form, and **validation smoke** on the
//! Soares-Frazão isolated-building scene.
//!
//! | test | criterion |
//! |---|---|
//! | `rms_of_known_errors` | RMS of a constant offset (model sampled 5 times coarser, interpolated) = the offset, and of an alternating ±a error = a, and of a ramp error c·t = c·dt·sqrt(N(2N+1)/6) over t_j = j·dt, j = 0..N; all within 1e-12 relative |
//! | `arrival_of_ramps` | rising, falling and never-arriving series: crossing times exact to 1e-12 s |
//! | `peak_of_a_bump` | the apex of a sampled bump (t, h) exactly; a tie goes to the earlier sample |
//! | `interpolation_and_window` | `Series::at` exact on a linear segment, `None` outside the span and next to a gap; the common window is the overlap |
//! | `readers_and_report` | the measured file's format (two header lines, tabs, gaps), the gauge list and probes.csv read back; the report's figures equal the synthetic ones within 1e-12; a gauge missing from a file is an error naming the file and the gauge |
//! | `cli_prints_table_and_fails_on_bad_input` | exit 0 with the markdown table and the mean RMS; exit 2 on a missing column |
//! | `soares_frazao_coarse_against_measured` | the scene's probes are the data's gauges moved by (7.55, 1.80) m (1e-9 m); on the 0.4 m mesh for 4 s every gauge arrives within 1 s of the measured time and the mean RMS is below 4 cm. Needs the data directory `shared/data/soares_frazao_isolated_building` (see `data_candidates`): skipped locally without it, a failure when CI=true |

use debrisflow::gauges::{
    arrival_time, common_window, compare, mean_rms, peak, read_gauges, read_measured, read_probes,
    report, rms_error, Gauge, Series,
};
use debrisflow::scene::Scene;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_debrisflow"))
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs().max(1e-300)
}

/// Samples `f` at t = j·dt, j = 0..=n.
fn sample(dt: f64, n: usize, f: impl Fn(f64) -> f64) -> Series {
    let t: Vec<f64> = (0..=n).map(|j| j as f64 * dt).collect();
    let h = t.iter().map(|&t| f(t)).collect();
    Series::new(t, h)
}

/// A triangle wave of period 2 s between 0.02 and 0.07 m, kinks at whole seconds.
fn wave(t: f64) -> f64 {
    let p = t - 2.0 * (t / 2.0).floor();
    0.02 + 0.05 * if p <= 1.0 { p } else { 2.0 - p }
}

#[test]
fn rms_of_known_errors() {
    let measured = sample(0.01, 1000, wave);
    // The model every 0.05 s: its kinks fall on samples, so interpolation is exact.
    let model = sample(0.05, 200, |t| wave(t) + 0.013);
    let w = common_window(&model, &measured).unwrap();
    let (rms, n) = rms_error(&model, &measured, w).unwrap();
    assert_eq!(n, 1001);
    assert!(close(rms, 0.013, 1e-12), "offset: rms {rms}");

    let alt = Series::new(
        measured.t.clone(),
        measured
            .h
            .iter()
            .enumerate()
            .map(|(j, h)| h + if j % 2 == 0 { 0.004 } else { -0.004 })
            .collect(),
    );
    let (rms, _) = rms_error(&alt, &measured, w).unwrap();
    assert!(close(rms, 0.004, 1e-12), "alternating: rms {rms}");

    let (c, dt, nn) = (0.003, 0.01, 1000usize);
    let ramp = sample(dt, nn, |t| wave(t) + c * t);
    let (rms, _) = rms_error(&ramp, &measured, w).unwrap();
    let nf = nn as f64;
    let exact = c * dt * (nf * (2.0 * nf + 1.0) / 6.0).sqrt();
    assert!(close(rms, exact, 1e-12), "ramp: rms {rms}, exact {exact}");
}

#[test]
fn arrival_of_ramps() {
    let w = (0.0, 10.0);
    // Dry (reads 0) until 1.234 s, then rising at 1 m/s: 1 cm at 1.244 s.
    let measured = sample(0.01, 1000, |t| (t - 1.234).max(0.0));
    let a = arrival_time(&measured, w, 0.01).unwrap();
    assert!((a - 1.244).abs() < 1e-12, "measured arrival {a}");
    // A 2 cm layer rising at 0.5 m/s from 1.5 s, sampled every 0.05 s: 3 cm at 1.52 s.
    let model = sample(0.05, 200, |t| 0.02 + 0.5 * (t - 1.5).max(0.0));
    let b = arrival_time(&model, w, 0.01).unwrap();
    assert!((b - 1.52).abs() < 1e-12, "model arrival {b}");
    // A reservoir gauge falling at 0.2 m/s from 0.8 s: 1 cm lower at 0.85 s.
    let falling = sample(0.01, 1000, |t| 0.4 - 0.2 * (t - 0.8).max(0.0));
    let c = arrival_time(&falling, w, 0.01).unwrap();
    assert!((c - 0.85).abs() < 1e-12, "falling arrival {c}");
    // A rise of 9 mm never counts as a 1 cm arrival; a window that starts after a rise
    // has ended sees none either.
    assert_eq!(
        arrival_time(&sample(0.01, 100, |t| 0.009 * t.min(1.0)), w, 0.01),
        None
    );
    let step = sample(0.01, 1000, |t| (t - 1.234).clamp(0.0, 0.5));
    assert_eq!(arrival_time(&step, (5.0, 10.0), 0.01), None);
    let g = Gauge {
        name: "G".into(),
        x: 0.0,
        y: 0.0,
    };
    let e = compare(&g, &model, &measured, 0.01);
    assert!((e.arrival_error().unwrap() - (1.52 - 1.244)).abs() < 1e-12);
}

#[test]
fn peak_of_a_bump() {
    let bump = sample(0.01, 500, |t| 0.123 - 0.04 * (t - 2.5).abs());
    let (t, h) = peak(&bump, (0.0, 5.0)).unwrap();
    assert!(
        (t - 2.5).abs() < 1e-12 && (h - 0.123).abs() < 1e-15,
        "peak ({t}, {h})"
    );
    let flat = Series::new(vec![0.0, 1.0, 2.0], vec![0.1, 0.3, 0.3]);
    assert_eq!(peak(&flat, (0.0, 2.0)), Some((1.0, 0.3)));
    assert_eq!(peak(&flat, (3.0, 4.0)), None);
}

#[test]
fn interpolation_and_window() {
    let s = Series::new(vec![0.0, 1.0, 2.0, 3.0], vec![0.0, 0.5, f64::NAN, 0.1]);
    assert_eq!(s.at(0.0), Some(0.0));
    assert!((s.at(0.25).unwrap() - 0.125).abs() < 1e-15);
    assert_eq!(s.at(1.0), Some(0.5));
    assert_eq!(s.at(1.5), None, "next to a gap");
    assert_eq!(s.at(-0.1), None);
    assert_eq!(s.at(3.1), None);
    let other = Series::new(vec![0.5, 4.0], vec![0.0, 0.0]);
    assert_eq!(common_window(&s, &other), Some((0.5, 3.0)));
    let apart = Series::new(vec![5.0, 6.0], vec![0.0, 0.0]);
    assert_eq!(common_window(&s, &apart), None);
}

/// Writes the synthetic case of `readers_and_report` into `dir`: measured G1 (wave) and
/// G2 (a step), their positions, and a run directory whose probes are off by known errors.
fn synthetic_case(dir: &Path) -> (PathBuf, PathBuf, PathBuf) {
    std::fs::create_dir_all(dir.join("run")).unwrap();
    let mut m = String::from("\tG1\tG2\nt (s)\th (m)\th (m)\n");
    for j in 0..=300 {
        let t = j as f64 * 0.01;
        let g2 = if j == 7 {
            String::new()
        } else {
            format!("{}", if t >= 1.0 { 0.1 } else { 0.0 })
        };
        m.push_str(&format!("{t}\t{}\t{g2}\n", wave(t)));
    }
    let measured = dir.join("measured.txt");
    std::fs::write(&measured, m).unwrap();
    let gauges = dir.join("gauges.txt");
    std::fs::write(
        &gauges,
        "Gauge   x(m)    y(m)\nG1  2.65    1.15\nG2  2.65    -0.60\n",
    )
    .unwrap();
    let mut p = String::from("t,G2_h,G2_u,G2_v,G1_h,G1_u,G1_v\n");
    for j in 0..=60 {
        let t = j as f64 * 0.05;
        let g2 = if t >= 1.0 { 0.1 } else { 0.0 };
        p.push_str(&format!("{t},{g2},0.0,0.0,{},0.0,0.0\n", wave(t) + 0.01));
    }
    std::fs::write(dir.join("run/probes.csv"), p).unwrap();
    (dir.join("run"), measured, gauges)
}

#[test]
fn readers_and_report() {
    let dir = std::env::temp_dir().join(format!("df-gauges-{}", std::process::id()));
    let (run, measured, gauges) = synthetic_case(&dir);
    let m = read_measured(&measured).unwrap();
    assert_eq!(
        m.iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>(),
        ["G1", "G2"]
    );
    assert_eq!(m[0].1.t.len(), 301);
    assert!(m[1].1.h[7].is_nan(), "an empty cell is a gap");
    let g = read_gauges(&gauges).unwrap();
    assert_eq!(g[1].name, "G2");
    assert_eq!((g[1].x, g[1].y), (2.65, -0.60));
    let p = read_probes(&run.join("probes.csv")).unwrap();
    assert_eq!(
        p.iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>(),
        ["G2", "G1"]
    );

    let rows = report(&run, &measured, &gauges, 0.01).unwrap();
    let (rms1, n1) = rows[0].rms.unwrap();
    assert!(
        close(rms1, 0.01, 1e-12) && n1 == 301,
        "G1 rms {rms1} over {n1}"
    );
    // G2: the same step, measured every 0.01 s (one gap, skipped) and modelled every
    // 0.05 s; they differ only at 0.96-0.99 s, where the model ramps up between its
    // samples at 0.95 s and 1.0 s: errors 0.02, 0.04, 0.06 and 0.08 m.
    let (rms2, n2) = rows[1].rms.unwrap();
    assert_eq!(n2, 300);
    let e2 = [0.02, 0.04, 0.06, 0.08]
        .iter()
        .map(|e: &f64| e * e)
        .sum::<f64>();
    assert!(close(rms2, (e2 / 300.0).sqrt(), 1e-12), "G2 rms {rms2}");
    assert!(close(mean_rms(&rows).unwrap(), 0.5 * (rms1 + rms2), 1e-15));
    assert!(close(rows[0].peak_error().unwrap(), 0.01, 1e-12));
    assert!(close(rows[1].arrival_measured.unwrap(), 0.991, 1e-12));

    std::fs::write(&gauges, "G1 0 0\nG3 1 1\n").unwrap();
    let e = report(&run, &measured, &gauges, 0.01)
        .unwrap_err()
        .to_string();
    assert!(e.contains("probes.csv") && e.contains("G3"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn cli_prints_table_and_fails_on_bad_input() {
    let dir = std::env::temp_dir().join(format!("df-gauges-cli-{}", std::process::id()));
    let (run, measured, gauges) = synthetic_case(&dir);
    let out = bin()
        .arg("gauges")
        .arg(&run)
        .arg("--measured")
        .arg(&measured)
        .arg("--gauges")
        .arg(&gauges)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("| G1 | 2.65 | 1.15 | 1.00 |"), "{text}");
    assert!(text.contains("mean RMS over 2 gauges"), "{text}");
    // With --plot: a chart with one panel per gauge.
    let png = dir.join("gauges.png");
    let out = bin()
        .arg("gauges")
        .arg(&run)
        .arg("--measured")
        .arg(&measured)
        .arg("--gauges")
        .arg(&gauges)
        .arg("--plot")
        .arg(&png)
        .output()
        .unwrap();
    assert!(out.status.success() && png.is_file());
    let pairs = debrisflow::gauges::paired_series(&run, &measured, &gauges).unwrap();
    let fig = debrisflow::output::chart::draw_figure(&debrisflow::gauges::figure(&pairs)).unwrap();
    assert_eq!(
        fig.panels
            .iter()
            .map(|p| p.name.as_str())
            .collect::<Vec<_>>(),
        ["G1 at (2.65, 1.15) m", "G2 at (2.65, -0.6) m"]
    );
    assert_eq!(std::fs::read(&png).unwrap(), fig.picture.encode().unwrap());
    std::fs::write(&gauges, "G9 0 0\n").unwrap();
    let out = bin()
        .arg("gauges")
        .arg(&run)
        .arg("--measured")
        .arg(&measured)
        .arg("--gauges")
        .arg(&gauges)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("G9"));
    let _ = std::fs::remove_dir_all(&dir);
}

const DATA: &str = "data/soares_frazao_isolated_building";

/// Where the measured data may be: `$DEBRISFLOW_SHARED/…` when set, else the `shared/`
/// beside the repository (as in CI), else `/work/shared/…` (the shared directory of a
/// work tree checked out under `/work/<dir>/<repo>`).
fn data_candidates() -> Vec<PathBuf> {
    match std::env::var_os("DEBRISFLOW_SHARED") {
        Some(d) => vec![PathBuf::from(d).join(DATA)],
        None => vec![
            root().join("../shared").join(DATA),
            Path::new("/work/shared").join(DATA),
        ],
    }
}

fn data_dir() -> Option<PathBuf> {
    data_candidates()
        .into_iter()
        .find(|d| d.join("building_gauges_h.txt").is_file())
}

#[test]
fn soares_frazao_coarse_against_measured() {
    let Some(data) = data_dir() else {
        let ci = std::env::var("CI").is_ok_and(|v| v == "true");
        assert!(
            !ci,
            "CI: the measured data must be at one of {:?}",
            data_candidates()
        );
        eprintln!("skipped: no measured data at {:?}", data_candidates());
        return;
    };
    let cases = root().join("fixtures/cases");
    let text = std::fs::read_to_string(cases.join("soares_frazao.toml")).unwrap();
    assert!(text.contains("\"soares_frazao/mesh_0.1.msh\""));
    let coarse = text.replace(
        "\"soares_frazao/mesh_0.1.msh\"",
        "\"soares_frazao/mesh_0.4.msh\"",
    );
    // The probes are the data's gauges moved from the authors' frame to the model's.
    let scene = Scene::from_toml(&cases.join("soares_frazao.toml"), &coarse).unwrap();
    let gauges = read_gauges(&data.join("gauges_positions.txt")).unwrap();
    assert_eq!(scene.probes.len(), gauges.len());
    for (p, g) in scene.probes.iter().zip(&gauges) {
        assert_eq!(p.name, g.name);
        assert!(
            (p.x - (g.x + 7.55)).abs() < 1e-9 && (p.y - (g.y + 1.80)).abs() < 1e-9,
            "probe {} at ({}, {}), gauge at ({}, {})",
            p.name,
            p.x,
            p.y,
            g.x,
            g.y
        );
    }
    let dir = std::env::temp_dir().join(format!("df-sf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scene_file = dir.join("soares_frazao_coarse.toml");
    let mesh = cases.join("soares_frazao/mesh_0.4.msh");
    std::fs::write(
        &scene_file,
        coarse.replace(
            "\"soares_frazao/mesh_0.4.msh\"",
            &format!("{:?}", mesh.to_string_lossy()),
        ),
    )
    .unwrap();
    let out = bin()
        .arg("run")
        .arg(&scene_file)
        .arg("--out")
        .arg(dir.join("run"))
        .args(["--until", "4", "--quiet"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows = report(
        &dir.join("run"),
        &data.join("building_gauges_h.txt"),
        &data.join("gauges_positions.txt"),
        0.01,
    )
    .unwrap();
    for r in &rows {
        let e = r.arrival_error();
        assert!(
            e.is_some_and(|e| e.abs() < 1.0),
            "{}: arrival error {e:?} s (measured {:?}, model {:?})",
            r.gauge.name,
            r.arrival_measured,
            r.arrival_model
        );
    }
    let mean = mean_rms(&rows).unwrap();
    assert!(mean < 0.04, "mean RMS {mean} m over 0-4 s");
    let _ = std::fs::remove_dir_all(&dir);
}
