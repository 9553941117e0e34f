//! The paper's cases (issue #6), kind **validation / regression**: short versions of
//! Experiment 1, Experiment 2 and the synthetic Caraballeda fan, each checked bit for bit
//! against golden files (`debrisflow check`, like `regression.rs`), plus cheap physical
//! assertions on the same short runs. The full runs are documented commands in
//! `docs/validation.md`, not tests.
//!
//! | test | scene | criterion |
//! |---|---|---|
//! | `case_goldens_match_bit_exactly` | `exp1_short`, `exp2_short`, `caraballeda_short` | every golden CSV cell equal bit for bit |
//! | `exp1_short_physics` | `exp1_short` (1.5 s) | volume error < 1e-12; max speed non-increasing from 0.4 s on (after the dam-break surge); front advances monotonically and stays on the channel |
//! | `exp2_short_physics` | `exp2_short` (0.5 s) | all 14 spheres present and moved downstream, none exited (free-slip walls: no wall-sphere lag is asserted) |
//! | `caraballeda_short_physics` | `caraballeda_short` (4 min, 2 × 20 boulders, the second batch drawn onto the first) | volume error < 1e-9 of the volume; mud has entered through the apex; no boulder thrown (none exited, all slower than 1 m/s), all inside the fan and 1-6 m |
//! | `validation_report` (ignored) | the full runs under `$DF_CASES` | prints the figures of `docs/validation.md` and writes its pictures |

use debrisflow::cases::{self, Nodes, Table};
use debrisflow::scene::Scene;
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

#[test]
fn caraballeda_short_physics() {
    let dir = run("caraballeda_short");
    let ledger = Table::read(&dir.join("ledger.csv")).unwrap();
    let vol = ledger.col("volume_m3").unwrap();
    // The scene starts dry, so `summary.csv` divides the volume error by
    // max(|V0|, f64::MIN_POSITIVE) with V0 = 0: multiply back to get it in m³.
    assert_eq!(vol[0], 0.0);
    let abs_err = volume_error(&dir) * f64::MIN_POSITIVE;
    assert!(
        abs_err.abs() < 1e-9 * vol.last().unwrap(),
        "volume error {abs_err} m3 of {vol:?}"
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

/// Figures and pictures of `docs/validation.md` from the full runs, which must already
/// be in `$DF_CASES/<scene name>/` (see that file for the commands). Writes the PNGs into
/// `$DF_CASES/img/`. Run with
/// `DF_CASES=/tmp/cases cargo test --release -p debrisflow --test cases -- --ignored --nocapture`.
#[test]
#[ignore]
fn validation_report() {
    let Ok(base) = std::env::var("DF_CASES") else {
        eprintln!("set DF_CASES to the directory of the full runs");
        return;
    };
    let base = PathBuf::from(base);
    let img = base.join("img");
    std::fs::create_dir_all(&img).unwrap();
    let have = |s: &str| base.join(s).join("nodes.csv").is_file();
    let times = |end: f64| -> Vec<f64> {
        (0..=(end * 10.0).round() as usize)
            .map(|k| 0.1 * k as f64)
            .collect()
    };

    // Experiment 1.
    let mut spread = Vec::new();
    let mut speeds = Vec::new();
    for s in [
        "exp1_bingham_h03",
        "exp1_cross_h03",
        "exp1_bingham_h01",
        "exp1_cross_h01",
    ] {
        if !have(s) {
            println!("{s}: missing");
            continue;
        }
        let dir = base.join(s);
        let n = Nodes::read(&dir).unwrap();
        let sp = cases::max_speed(&dir).unwrap();
        let stop = cases::stop_time(&sp, 1e-3);
        let speed_at = |t: f64| {
            sp.iter()
                .find(|p| (p.0 - t).abs() < 1e-6)
                .map_or(f64::NAN, |p| p.1)
        };
        let f1 = n.front(1e-3);
        let f5 = n.front(5e-3);
        let on_ch: Vec<f64> = (0..n.x.len())
            .filter(|&i| n.x[i] > 0.9 && n.x[i] < 1.7 && n.h[i] > 1e-4)
            .map(|i| n.h[i])
            .collect();
        let hmean = on_ch.iter().sum::<f64>() / on_ch.len().max(1) as f64;
        println!(
            "{s}: stop (max speed < 1 mm/s) at {stop:?} s; max speed at 1/2/3/4/6 s = {:.4} {:.4} {:.4} {:.4} {:.4} m/s; final front (h > 1 mm) {f1:.3} m, (h > 5 mm) {f5:.3} m, width {:.3} m; mean depth on 0.9-1.7 m {hmean:.4} m; volume error {:.2e}",
            speed_at(1.0),
            speed_at(2.0),
            speed_at(3.0),
            speed_at(4.0),
            speed_at(6.0),
            f1 - f5,
            volume_error(&dir)
        );
        spread.push((s.to_string(), cases::spreading(&dir, &times(6.0)).unwrap()));
        speeds.push((s.to_string(), sp));
    }
    if !spread.is_empty() {
        cases::plot(
            spread,
            "t (s)",
            "front x (m)",
            &img.join("exp1_spreading.png"),
        )
        .unwrap();
        cases::plot(
            speeds,
            "t (s)",
            "max speed (m/s)",
            &img.join("exp1_max_speed.png"),
        )
        .unwrap();
    }
    for s in ["exp1_bingham_h03", "exp1_bingham_h01"] {
        if have(s) {
            let m = Scene::load(&scene(s)).unwrap().mesh;
            cases::depth_picture(
                &m,
                &base.join(s),
                &format!("{s} final depth"),
                Some(0.03),
                700,
                &img.join(format!("{s}_final.png")),
            )
            .unwrap();
        }
    }

    // Experiments 2 and 3: particles.
    for s in [
        "exp2_bingham_h03",
        "exp2_bingham_h03_t0.5",
        "exp2_bingham_h03_t1.6",
        "exp2_bingham_h01",
        "exp3_bingham_h03",
        "exp3_cross_h03",
        "exp3_bingham_h01",
        "exp3_cross_h01",
    ] {
        if !have(s) {
            println!("{s}: missing");
            continue;
        }
        let dir = base.join(s);
        let p = cases::particles(&dir).unwrap();
        let n = Nodes::read(&dir).unwrap();
        let mut rows = String::new();
        for q in &p {
            rows += &format!(" {}:({:.3},{:.3},{})", q.id, q.x, q.y, &q.state[..1]);
        }
        let on_fan = p.iter().filter(|q| q.x > 1.9).count();
        let ymax = p
            .iter()
            .filter(|q| q.x > 1.9)
            .map(|q| q.y.abs())
            .fold(0.0, f64::max);
        let centre: Vec<f64> = p.iter().filter(|q| q.id % 7 == 3).map(|q| q.x).collect();
        let walls: Vec<f64> = p
            .iter()
            .filter(|q| q.id % 7 == 0 || q.id % 7 == 6)
            .map(|q| q.x)
            .collect();
        let avg = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        println!(
            "{s}: front (h > 1 mm) {:.3} m; {on_fan}/14 spheres on the fan, max |y| there {ymax:.3} m; centre spheres mean x {:.3} m, wall spheres mean x {:.3} m; volume error {:.2e}\n   positions (id:(x,y,state)):{rows}",
            n.front(1e-3),
            avg(&centre),
            avg(&walls),
            volume_error(&dir)
        );
        let base_name = s.split("_t").next().unwrap();
        let m = Scene::load(&scene(base_name)).unwrap().mesh;
        cases::depth_picture(
            &m,
            &dir,
            &format!("{s} depth and spheres"),
            Some(0.05),
            700,
            &img.join(format!("{s}.png")),
        )
        .unwrap();
    }
    let mut spread = Vec::new();
    for s in [
        "exp3_bingham_h03",
        "exp3_cross_h03",
        "exp3_bingham_h01",
        "exp3_cross_h01",
    ] {
        if have(s) {
            let sp = cases::spreading(&base.join(s), &times(5.0)).unwrap();
            let sp_speed = cases::max_speed(&base.join(s)).unwrap();
            println!(
                "{s}: front at 0.5/1/2/3/5 s = {:?}; stop {:?} s; max speed at end {:.4} m/s",
                [5usize, 10, 20, 30, 50].map(|k| (sp[k].1 * 1000.0).round() / 1000.0),
                cases::stop_time(&sp_speed, 1e-3),
                sp_speed.last().unwrap().1
            );
            spread.push((s.to_string(), sp));
        }
    }
    if !spread.is_empty() {
        cases::plot(
            spread,
            "t (s)",
            "front x (m)",
            &img.join("exp3_spreading.png"),
        )
        .unwrap();
    }

    // The field case: boulders (the full scene, however far it got) and the mud alone.
    field_report(&base, &img);
}

fn field_report(base: &Path, img: &Path) {
    let mesh = Scene::load(&scene("caraballeda")).unwrap().mesh;
    for (s, file) in [
        ("caraballeda-synthetic", "caraballeda"),
        ("caraballeda_soft", "caraballeda_soft"),
        ("caraballeda_stiff", "caraballeda_stiff"),
        ("caraballeda_fluid_2.2h", "caraballeda_fluid"),
    ] {
        let dir = base.join(s);
        let release: std::collections::BTreeMap<i64, (f64, f64)> = Scene::load(&scene(file))
            .unwrap()
            .particles
            .iter()
            .map(|q| (q.id as i64, (q.x, q.y)))
            .collect();
        if !dir.join("nodes.csv").is_file() {
            println!("{s}: missing");
            continue;
        }
        let sum = Table::read(&dir.join("summary.csv")).unwrap();
        let timing = Table::read(&dir.join("timing.txt")).unwrap();
        let t = sum.col("t_s").unwrap()[0];
        let steps = sum.col("steps").unwrap()[0];
        let wall = timing.col("wall_time_s").unwrap()[0];
        let dem = timing.col("particles_s").unwrap()[0];
        let fl = timing.col("fluid_s").unwrap()[0];
        let n = match Nodes::read(&dir) {
            Ok(n) => n,
            Err(e) => {
                println!("{s}: skipped, outputs of an older format ({e})");
                continue;
            }
        };
        // Where each boulder really started: the first particle snapshot that holds it
        // (after the clear placement, which may move a release by up to 12 radii from
        // the drawn spot); the drawn spot when no snapshots were written.
        let mut release = release;
        let mut seen = std::collections::BTreeSet::new();
        for k in 0.. {
            let snap = dir.join(format!("particles_{k:05}.vtu"));
            if !snap.is_file() {
                break;
            }
            if let (Ok(ids), Ok(pts)) = (
                cases::vtu_array(&snap, "id"),
                cases::vtu_array(&snap, "Points"),
            ) {
                for (j, id) in ids.iter().enumerate() {
                    if seen.insert(*id as i64) {
                        release.insert(*id as i64, (pts[3 * j], pts[3 * j + 1]));
                    }
                }
            }
        }
        let wet: Vec<f64> = (0..n.h.len())
            .filter(|&i| n.h[i] > 0.1)
            .map(|i| n.speed[i])
            .collect();
        println!(
            "{s}: reached t = {t} s ({:.2} h) complete={} in {wall:.0} s wall (fluid {fl:.0} s, particles {dem:.0} s), {steps} fluid steps, simulated/wall = {:.2}; volume error {:.2e}",
            t / 3600.0,
            dir.join("COMPLETE").is_file(),
            t / wall,
            volume_error(&dir)
        );
        for thr in [0.1, 0.5] {
            println!(
                "   flooded area (all 3 nodes of a triangle h > {thr} m) {:.3} km2",
                cases::flooded_area(&mesh, &n.h, thr) * 1e-6
            );
        }
        println!(
            "   speed over nodes with h > 0.1 m: median {:.2}, 90 % {:.2}, max {:.2} m/s ({} nodes); max depth {:.2} m; front x (h > 0.1 m) {:.0} m",
            cases::quantile(&wet, 0.5),
            cases::quantile(&wet, 0.9),
            cases::quantile(&wet, 1.0),
            wet.len(),
            n.h.iter().cloned().fold(0.0, f64::max),
            n.front(0.1)
        );
        // The state at 2.2 h (the hydrograph's peak) from the VTK snapshot, when the run
        // wrote one every 6 min (snapshot k is at k × 360 s).
        let snap = dir.join("fluid_00022.vtu");
        if let (Ok(h), Ok(u), Ok(v)) = (
            cases::vtu_array(&snap, "h"),
            cases::vtu_array(&snap, "u"),
            cases::vtu_array(&snap, "v"),
        ) {
            let sp: Vec<f64> = (0..h.len())
                .filter(|&i| h[i] > 0.1)
                .map(|i| u[i].hypot(v[i]))
                .collect();
            println!(
                "   at 2.2 h (fluid_00022.vtu): flooded area {:.3} km2 (h > 0.1 m), {:.3} km2 (h > 0.5 m); speed over h > 0.1 m: median {:.2}, 90 % {:.2}, max {:.2} m/s; max depth {:.2} m",
                cases::flooded_area(&mesh, &h, 0.1) * 1e-6,
                cases::flooded_area(&mesh, &h, 0.5) * 1e-6,
                cases::quantile(&sp, 0.5),
                cases::quantile(&sp, 0.9),
                cases::quantile(&sp, 1.0),
                h.iter().cloned().fold(0.0, f64::max)
            );
        }
        let maxs = Table::read(&dir.join("max.csv")).unwrap();
        let vmax: Vec<f64> = maxs
            .col("max_speed")
            .unwrap()
            .into_iter()
            .filter(|v| *v > 0.0)
            .collect();
        println!(
            "   largest speed over the run at nodes reached: median {:.2}, 90 % {:.2}, max {:.2} m/s",
            cases::quantile(&vmax, 0.5),
            cases::quantile(&vmax, 0.9),
            cases::quantile(&vmax, 1.0)
        );
        let p = cases::particles(&dir).unwrap_or_default();
        if !p.is_empty() {
            let d: Vec<f64> = p.iter().map(|q| q.d).collect();
            // Travel: from the placed release point; boulders that left the mesh rank
            // farthest.
            let dist: Vec<f64> = p
                .iter()
                .map(|q| {
                    let (x0, y0) = release[&q.id];
                    if q.state == "exited" {
                        1e9
                    } else {
                        (q.x - x0).hypot(q.y - y0)
                    }
                })
                .collect();
            let kept: Vec<usize> = (0..p.len()).filter(|&i| p[i].state != "exited").collect();
            let speeds_max = Table::read(&dir.join("particles.csv"))
                .map(|t| {
                    let (a, b, c) = (
                        t.col("vx").unwrap(),
                        t.col("vy").unwrap(),
                        t.col("vz").unwrap(),
                    );
                    (0..a.len())
                        .map(|i| (a[i] * a[i] + b[i] * b[i] + c[i] * c[i]).sqrt())
                        .fold(0.0, f64::max)
                })
                .unwrap_or(f64::NAN);
            println!(
                "   Spearman(diameter, travel) without the exited ones: {:.3} ({} boulders); largest boulder speed at the end {speeds_max:.2} m/s",
                cases::spearman(
                    &kept.iter().map(|&i| d[i]).collect::<Vec<_>>(),
                    &kept.iter().map(|&i| dist[i]).collect::<Vec<_>>()
                ),
                kept.len()
            );
            let shore: Vec<&cases::Particle> = p
                .iter()
                .filter(|q| q.state == "exited" || q.x > 1150.0)
                .collect();
            let big_shore = shore.iter().map(|q| q.d).fold(0.0, f64::max);
            let moving = p.iter().filter(|q| q.state == "moving").count();
            println!(
                "   boulders: {} released, {moving} moving, {} deposited, {} exited; Spearman(diameter, travel from release, exited = farthest) = {:.3}; at the shoreline (x > 1150 m or exited): {} boulders, largest {big_shore:.2} m; median travel {:.0} m; largest overlap at the end {:.4} of the smaller diameter",
                p.len(),
                p.iter().filter(|q| q.state == "deposited").count(),
                p.iter().filter(|q| q.state == "exited").count(),
                cases::spearman(&d, &dist),
                shore.len(),
                cases::quantile(&dist, 0.5),
                cases::max_overlap(&p)
            );
            // Distance along the flow from the apex (0, 0) of where each boulder ended
            // (exited ones farthest): independent of where in the source box it started.
            let apex: Vec<f64> = p
                .iter()
                .map(|q| {
                    if q.state == "exited" {
                        1e9
                    } else {
                        q.x.hypot(q.y)
                    }
                })
                .collect();
            let big_out = p
                .iter()
                .filter(|q| q.d > 5.0 && (q.state == "exited" || q.x > 1150.0))
                .count();
            println!(
                "   Spearman(diameter, final distance from the apex, exited = farthest) = {:.3}; boulders > 5 m at the shoreline or beyond: {big_out}",
                cases::spearman(&d, &apex)
            );
            for (lo, hi) in [(1.0, 2.0), (2.0, 3.0), (3.0, 4.0), (4.0, 5.0), (5.0, 6.01)] {
                let v: Vec<f64> = p
                    .iter()
                    .zip(&dist)
                    .filter(|(q, _)| q.d >= lo && q.d < hi)
                    .map(|(_, &r)| r)
                    .collect();
                let inside: Vec<f64> = v.iter().copied().filter(|&r| r < 1e9).collect();
                println!(
                    "     d in [{lo}, {hi}) m: {} boulders, median travel {:.1} m, 90 % {:.1} m, largest inside {:.0} m; {} travelled more than 50 m, {} exited",
                    v.len(),
                    cases::quantile(&v, 0.5),
                    cases::quantile(&v, 0.9),
                    cases::quantile(&inside, 1.0),
                    v.iter().filter(|&&r| r > 50.0).count(),
                    v.len() - inside.len()
                );
            }
        }
        cases::depth_picture(
            &mesh,
            &dir,
            &format!("{s} depth at t = {:.2} h", t / 3600.0),
            Some(8.0),
            500,
            &img.join(format!("{s}.png")),
        )
        .unwrap();
    }
    let opt = debrisflow::output::png::DepthMapOptions {
        width: 500,
        dry_depth: -1.0,
        title: "SYNTHETIC FAN BED ELEVATION".into(),
        bar_label: "Z (M)".into(),
        ..Default::default()
    };
    debrisflow::output::png::depth_map(&mesh, &mesh.z, &[], &opt)
        .write(&img.join("fan_bed.png"))
        .unwrap();
}
