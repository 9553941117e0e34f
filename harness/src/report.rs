//! `debrisflow report DIR`: the figures of `docs/validation.md` from the full runs of the
//! paper's cases, and its pictures.
//!
//! Each run must be in `DIR/<scene file stem>/` (the commands are in
//! `docs/validation.md`); the scenes themselves (for their meshes and release points)
//! are read from `fixtures/cases/` or `--scenes`. The report prints one block per run it
//! finds and "missing" for the others, and writes its PNGs into `DIR/img/`. Only the CSV
//! (and, for the field case, VTK) files a run writes are read, through [`crate::cases`].
//! It fails (exit 2) when DIR holds none of the runs, or a run's files cannot be read.

use crate::cases::{self, Nodes, Table};
use crate::mesh_io::HostMesh;
use crate::output::map;
use crate::output::picture::{ColourScale, Ramp};
use crate::scene::Scene;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

type Res<T> = Result<T, String>;

/// Where the report reads and writes.
struct Dirs {
    /// The full runs, one directory per scene.
    runs: PathBuf,
    /// The scene files.
    scenes: PathBuf,
    /// The pictures written.
    img: PathBuf,
}

impl Dirs {
    fn run(&self, s: &str) -> PathBuf {
        self.runs.join(s)
    }
    /// Whether the run `s` is there (it has a final `nodes.csv`).
    fn have(&self, s: &str) -> bool {
        self.run(s).join("nodes.csv").is_file()
    }
    fn scene(&self, s: &str) -> Res<Scene> {
        Scene::load(&self.scenes.join(format!("{s}.toml"))).map_err(|e| e.to_string())
    }
    fn img(&self, name: &str) -> PathBuf {
        self.img.join(name)
    }
}

/// `summary.csv`'s relative volume error of a run directory.
fn volume_error(dir: &Path) -> Res<f64> {
    Table::read(&dir.join("summary.csv"))?
        .col("volume_error_rel")?
        .first()
        .copied()
        .ok_or_else(|| format!("{}: empty summary", dir.display()))
}

/// Output times 0, 0.1, … up to `end` s.
fn times(end: f64) -> Vec<f64> {
    (0..=(end * 10.0).round() as usize)
        .map(|k| 0.1 * k as f64)
        .collect()
}

/// Entry point: the report of the runs in `runs`, with the scenes of `scenes`.
pub fn main(runs: &Path, scenes: &Path) -> ExitCode {
    match report(runs, scenes) {
        Ok(0) => {
            eprintln!(
                "error: {} holds none of the runs of docs/validation.md",
                runs.display()
            );
            ExitCode::from(2)
        }
        Ok(n) => {
            crate::outln!(
                "report: {n} runs; pictures in {}",
                runs.join("img").display()
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

/// Prints the report and writes its pictures; the number of runs found.
pub fn report(runs: &Path, scenes: &Path) -> Res<usize> {
    if !runs.is_dir() {
        return Err(format!("{}: not a directory", runs.display()));
    }
    let d = Dirs {
        runs: runs.to_path_buf(),
        scenes: scenes.to_path_buf(),
        img: runs.join("img"),
    };
    std::fs::create_dir_all(&d.img).map_err(|e| format!("{}: {e}", d.img.display()))?;
    let mut found = exp1(&d)?;
    found += particle_runs(&d)?;
    exp3_spreading(&d)?;
    found += field(&d)?;
    Ok(found)
}

// ---------------------------------------------------------------- Experiment 1

/// Experiment 1: stop times, speeds, fronts, spreading diagrams, final depth maps.
fn exp1(d: &Dirs) -> Res<usize> {
    let mut spread = Vec::new();
    let mut speeds = Vec::new();
    for s in [
        "exp1_bingham_h03",
        "exp1_cross_h03",
        "exp1_bingham_h01",
        "exp1_cross_h01",
    ] {
        if !d.have(s) {
            crate::outln!("{s}: missing");
            continue;
        }
        let dir = d.run(s);
        let sp = cases::max_speed(&dir)?;
        crate::outln!("{s}: {}", exp1_line(&dir, &sp)?);
        spread.push((s.to_string(), cases::spreading(&dir, &times(6.0))?));
        speeds.push((s.to_string(), sp));
    }
    let found = spread.len();
    if found > 0 {
        cases::plot(
            "Experiment 1: front position",
            spread,
            "t (s)",
            "front x (m)",
            &d.img("exp1_spreading.png"),
        )?;
        cases::plot(
            "Experiment 1: largest speed in the domain",
            speeds,
            "t (s)",
            "max speed (m/s)",
            &d.img("exp1_max_speed.png"),
        )?;
    }
    for s in ["exp1_bingham_h03", "exp1_bingham_h01"] {
        if d.have(s) {
            cases::depth_picture(
                &d.scene(s)?,
                &d.run(s),
                &format!("{s} final depth"),
                Some(0.03),
                700,
                &d.img(&format!("{s}_final.png")),
            )?;
        }
    }
    Ok(found)
}

/// The figures of one Experiment 1 run, given its `(t, max speed)` rows.
fn exp1_line(dir: &Path, sp: &[(f64, f64)]) -> Res<String> {
    let n = Nodes::read(dir)?;
    let stop = cases::stop_time(sp, 1e-3);
    let speed_at = |t: f64| {
        sp.iter()
            .find(|p| (p.0 - t).abs() < 1e-6)
            .map_or(f64::NAN, |p| p.1)
    };
    let (f1, f5) = (n.front(1e-3), n.front(5e-3));
    let on_ch: Vec<f64> = (0..n.x.len())
        .filter(|&i| n.x[i] > 0.9 && n.x[i] < 1.7 && n.h[i] > 1e-4)
        .map(|i| n.h[i])
        .collect();
    let hmean = on_ch.iter().sum::<f64>() / on_ch.len().max(1) as f64;
    Ok(format!(
        "stop (max speed < 1 mm/s) at {stop:?} s; max speed at 1/2/3/4/6 s = {:.4} {:.4} {:.4} {:.4} {:.4} m/s; final front (h > 1 mm) {f1:.3} m, (h > 5 mm) {f5:.3} m, width {:.3} m; mean depth on 0.9-1.7 m {hmean:.4} m; volume error {:.2e}",
        speed_at(1.0),
        speed_at(2.0),
        speed_at(3.0),
        speed_at(4.0),
        speed_at(6.0),
        f1 - f5,
        volume_error(dir)?
    ))
}

// ---------------------------------------------------------------- Experiments 2 and 3

/// Experiments 2 and 3: sphere positions, the fan, the centre and wall rows, pictures.
fn particle_runs(d: &Dirs) -> Res<usize> {
    let mut found = 0;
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
        if !d.have(s) {
            crate::outln!("{s}: missing");
            continue;
        }
        found += 1;
        let dir = d.run(s);
        crate::outln!("{s}: {}", spheres_line(&dir)?);
        // `exp2_bingham_h03_t0.5` is a shortened run of the scene `exp2_bingham_h03`.
        let scene = s.split("_t").next().unwrap_or(s);
        cases::depth_picture(
            &d.scene(scene)?,
            &dir,
            &format!("{s} depth and spheres"),
            Some(0.05),
            700,
            &d.img(&format!("{s}.png")),
        )?;
    }
    Ok(found)
}

/// The figures of one run with the 14 spheres of Experiments 2 and 3.
fn spheres_line(dir: &Path) -> Res<String> {
    let p = cases::particles(dir)?;
    let n = Nodes::read(dir)?;
    let mut rows = String::new();
    for q in &p {
        let st = q.state.chars().next().unwrap_or('?');
        rows += &format!(" {}:({:.3},{:.3},{st})", q.id, q.x, q.y);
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
    Ok(format!(
        "front (h > 1 mm) {:.3} m; {on_fan}/14 spheres on the fan, max |y| there {ymax:.3} m; centre spheres mean x {:.3} m, wall spheres mean x {:.3} m; volume error {:.2e}\n   positions (id:(x,y,state)):{rows}",
        n.front(1e-3),
        avg(&centre),
        avg(&walls),
        volume_error(dir)?
    ))
}

/// Experiment 3: fronts at 0.5 … 5 s, stop times and the spreading diagram.
fn exp3_spreading(d: &Dirs) -> Res<()> {
    let mut spread = Vec::new();
    for s in [
        "exp3_bingham_h03",
        "exp3_cross_h03",
        "exp3_bingham_h01",
        "exp3_cross_h01",
    ] {
        if !d.have(s) {
            continue;
        }
        let sp = cases::spreading(&d.run(s), &times(5.0))?;
        let speed = cases::max_speed(&d.run(s))?;
        let at = |k: usize| {
            sp.get(k)
                .map_or(f64::NAN, |p| (p.1 * 1000.0).round() / 1000.0)
        };
        crate::outln!(
            "{s}: front at 0.5/1/2/3/5 s = {:?}; stop {:?} s; max speed at end {:.4} m/s",
            [5usize, 10, 20, 30, 50].map(at),
            cases::stop_time(&speed, 1e-3),
            speed.last().map_or(f64::NAN, |p| p.1)
        );
        spread.push((s.to_string(), sp));
    }
    if !spread.is_empty() {
        cases::plot(
            "Experiment 3: front position",
            spread,
            "t (s)",
            "front x (m)",
            &d.img("exp3_spreading.png"),
        )?;
    }
    Ok(())
}

// ---------------------------------------------------------------- the field case

/// The field case: boulders (the full scene, however far it got) and the mud alone, and
/// the picture of the fan's bed.
fn field(d: &Dirs) -> Res<usize> {
    let scene = d.scene("caraballeda")?;
    let mut found = 0;
    for (s, file) in [
        ("caraballeda-synthetic", "caraballeda"),
        ("caraballeda_soft", "caraballeda_soft"),
        ("caraballeda_stiff", "caraballeda_stiff"),
        ("caraballeda_fluid_2.2h", "caraballeda_fluid"),
    ] {
        if !d.have(s) {
            crate::outln!("{s}: missing");
            continue;
        }
        found += 1;
        let release: BTreeMap<i64, (f64, f64)> = d
            .scene(file)?
            .particles
            .iter()
            .map(|q| (q.id as i64, (q.x, q.y)))
            .collect();
        field_run(s, &d.run(s), &scene, release, &d.img(&format!("{s}.png")))?;
    }
    let z = &scene.mesh.z;
    let mut m = map::Map::new(
        map::MapField::Nodal {
            mesh: &scene.mesh,
            values: z,
        },
        ColourScale::spanning(
            Ramp::Terrain,
            z.iter().copied().fold(f64::INFINITY, f64::min),
            z,
            None,
        ),
        "bed elevation",
        "m",
    );
    m.title = "Synthetic fan: bed elevation".into();
    m.terrain = m.field.into();
    m.lines = map::wall_lines(&scene.mesh, &scene.boundaries);
    m.size_px = 560;
    map::draw_map(&m)?
        .picture
        .write(&d.img("fan_bed.png"))
        .map_err(|e| e.to_string())?;
    Ok(found)
}

/// One field run: cost, flooded areas and speeds at the end and at 2.2 h, the boulders
/// (travel from where each was `release`d), and the depth picture `png_path`.
fn field_run(
    s: &str,
    dir: &Path,
    scene: &Scene,
    release: BTreeMap<i64, (f64, f64)>,
    png_path: &Path,
) -> Res<()> {
    let mesh = &scene.mesh;
    let t = Table::read(&dir.join("summary.csv"))?.col("t_s")?[0];
    let n = match Nodes::read(dir) {
        Ok(n) => n,
        Err(e) => {
            crate::outln!("{s}: skipped, outputs of an older format ({e})");
            return Ok(());
        }
    };
    crate::outln!("{s}: {}", field_cost(dir, t)?);
    field_flow(dir, mesh, &n)?;
    let p = cases::particles(dir).unwrap_or_default();
    if !p.is_empty() {
        let release = placed_release(dir, release);
        field_boulders(dir, &p, &release)?;
    }
    cases::depth_picture(
        scene,
        dir,
        &format!("{s}: depth at t = {:.2} h", t / 3600.0),
        Some(8.0),
        560,
        png_path,
    )
}

/// Simulated time `t` s reached, completeness, wall time and its split, steps.
fn field_cost(dir: &Path, t: f64) -> Res<String> {
    let sum = Table::read(&dir.join("summary.csv"))?;
    let timing = Table::read(&dir.join("timing.txt"))?;
    let steps = sum.col("steps")?[0];
    let wall = timing.col("wall_time_s")?[0];
    let dem = timing.col("particles_s")?[0];
    let fl = timing.col("fluid_s")?[0];
    Ok(format!(
        "reached t = {t} s ({:.2} h) complete={} in {wall:.0} s wall (fluid {fl:.0} s, particles {dem:.0} s), {steps} fluid steps, simulated/wall = {:.2}; volume error {:.2e}",
        t / 3600.0,
        dir.join("COMPLETE").is_file(),
        t / wall,
        volume_error(dir)?
    ))
}

/// Flooded areas and speeds at the end, at 2.2 h (the hydrograph's peak, from the VTK
/// snapshot when the run wrote one every 6 min: snapshot k is at k × 360 s), and the
/// largest speeds over the run.
fn field_flow(dir: &Path, mesh: &HostMesh, n: &Nodes) -> Res<()> {
    let wet: Vec<f64> = (0..n.h.len())
        .filter(|&i| n.h[i] > 0.1)
        .map(|i| n.speed[i])
        .collect();
    for thr in [0.1, 0.5] {
        crate::outln!(
            "   flooded area (all 3 nodes of a triangle h > {thr} m) {:.3} km2",
            cases::flooded_area(mesh, &n.h, thr) * 1e-6
        );
    }
    crate::outln!(
        "   speed over nodes with h > 0.1 m: median {:.2}, 90 % {:.2}, max {:.2} m/s ({} nodes); max depth {:.2} m; front x (h > 0.1 m) {:.0} m",
        cases::quantile(&wet, 0.5),
        cases::quantile(&wet, 0.9),
        cases::quantile(&wet, 1.0),
        wet.len(),
        n.h.iter().cloned().fold(0.0, f64::max),
        n.front(0.1)
    );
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
        crate::outln!(
            "   at 2.2 h (fluid_00022.vtu): flooded area {:.3} km2 (h > 0.1 m), {:.3} km2 (h > 0.5 m); speed over h > 0.1 m: median {:.2}, 90 % {:.2}, max {:.2} m/s; max depth {:.2} m",
            cases::flooded_area(mesh, &h, 0.1) * 1e-6,
            cases::flooded_area(mesh, &h, 0.5) * 1e-6,
            cases::quantile(&sp, 0.5),
            cases::quantile(&sp, 0.9),
            cases::quantile(&sp, 1.0),
            h.iter().cloned().fold(0.0, f64::max)
        );
    }
    let vmax: Vec<f64> = Table::read(&dir.join("max.csv"))?
        .col("max_speed")?
        .into_iter()
        .filter(|v| *v > 0.0)
        .collect();
    crate::outln!(
        "   largest speed over the run at nodes reached: median {:.2}, 90 % {:.2}, max {:.2} m/s",
        cases::quantile(&vmax, 0.5),
        cases::quantile(&vmax, 0.9),
        cases::quantile(&vmax, 1.0)
    );
    Ok(())
}

/// Where each boulder really started: the first particle snapshot that holds it (after
/// the clear placement, which may move a release by up to 12 radii from the drawn spot);
/// the drawn spot `drawn` when no snapshots were written.
fn placed_release(dir: &Path, drawn: BTreeMap<i64, (f64, f64)>) -> BTreeMap<i64, (f64, f64)> {
    let mut release = drawn;
    let mut seen = BTreeSet::new();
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
    release
}

/// Travel of each boulder from its release point (exited ones: 1e9 m, farthest).
fn travel(p: &[cases::Particle], release: &BTreeMap<i64, (f64, f64)>) -> Vec<f64> {
    p.iter()
        .map(|q| {
            let (x0, y0) = release.get(&q.id).copied().unwrap_or((f64::NAN, f64::NAN));
            if q.state == "exited" {
                1e9
            } else {
                (q.x - x0).hypot(q.y - y0)
            }
        })
        .collect()
}

/// The boulders of a field run: rank correlations of size and travel, the shoreline,
/// and the travel per size class.
fn field_boulders(
    dir: &Path,
    p: &[cases::Particle],
    release: &BTreeMap<i64, (f64, f64)>,
) -> Res<()> {
    let d: Vec<f64> = p.iter().map(|q| q.d).collect();
    let dist = travel(p, release);
    let kept: Vec<usize> = (0..p.len()).filter(|&i| p[i].state != "exited").collect();
    let t = Table::read(&dir.join("particles.csv"))?;
    let (a, b, c) = (t.col("vx")?, t.col("vy")?, t.col("vz")?);
    let speeds_max = (0..a.len())
        .map(|i| (a[i] * a[i] + b[i] * b[i] + c[i] * c[i]).sqrt())
        .fold(0.0, f64::max);
    crate::outln!(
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
    let count = |state: &str| p.iter().filter(|q| q.state == state).count();
    crate::outln!(
        "   boulders: {} released, {} moving, {} deposited, {} exited; Spearman(diameter, travel from release, exited = farthest) = {:.3}; at the shoreline (x > 1150 m or exited): {} boulders, largest {big_shore:.2} m; median travel {:.0} m; largest overlap at the end {:.4} of the smaller diameter",
        p.len(),
        count("moving"),
        count("deposited"),
        count("exited"),
        cases::spearman(&d, &dist),
        shore.len(),
        cases::quantile(&dist, 0.5),
        cases::max_overlap(p)
    );
    // Distance along the flow from the apex (0, 0) of where each boulder ended (exited
    // ones farthest): independent of where in the source box it started.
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
    crate::outln!(
        "   Spearman(diameter, final distance from the apex, exited = farthest) = {:.3}; boulders > 5 m at the shoreline or beyond: {big_out}",
        cases::spearman(&d, &apex)
    );
    size_classes(p, &dist);
    Ok(())
}

/// Travel per 1 m size class.
fn size_classes(p: &[cases::Particle], dist: &[f64]) {
    for (lo, hi) in [(1.0, 2.0), (2.0, 3.0), (3.0, 4.0), (4.0, 5.0), (5.0, 6.01)] {
        let v: Vec<f64> = p
            .iter()
            .zip(dist)
            .filter(|(q, _)| q.d >= lo && q.d < hi)
            .map(|(_, &r)| r)
            .collect();
        let inside: Vec<f64> = v.iter().copied().filter(|&r| r < 1e9).collect();
        crate::outln!(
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
