//! `debrisflow ensemble SPEC`: many members of one scene with uncertain inputs, and the
//! probability maps of their hazard fields (see `docs/ensembles.md`).
//!
//! - [`spec`]: the ensemble file, the sampling of the inputs and the members' scenes;
//! - [`sample`]: the seeded generator, Latin hypercube and inverse distributions;
//! - `mpi_ranks` (feature `mpi`): the members across the ranks of an MPI job;
//! - this module: running the members (over a thread pool, handed out one at a time in
//!   member order to whichever worker is free), and the aggregation.
//!
//! # Members
//! Member `k` runs into `OUT/members/KKKK/` through [`crate::run::run_checkpointed`],
//! like `debrisflow run`. A member directory marked `COMPLETE` is kept as it is when the
//! ensemble runs again; one holding a checkpoint resumes from it; any other starts
//! afresh. A member that fails (an input error of its scene, a kernel error) is recorded
//! with its error in `members.csv` and left out of the aggregates; the others go on.
//!
//! # Aggregation
//! Once every member has ended, the aggregates are computed from the members' own
//! `max.csv` and `summary.csv` (so a member finished in an earlier session counts the
//! same), in member order, over the members that completed: per node, the fraction of
//! them with max depth > d, max speed > v and arrival time < t, and the percentiles of
//! the max depth (linear between order statistics), each written as an ESRI ASCII grid
//! and a GeoTIFF of the same cells (in the base scene's `[output] epsg`). The result does
//! not depend on the number of threads or processes: each member's run is deterministic
//! and the reduction order is fixed.

#[cfg(feature = "mpi")]
mod mpi_ranks;
pub mod sample;
pub mod spec;

use crate::error::{InputError, Result};
use crate::output::asc;
use crate::output::csvfmt::{Cell, CsvTable};
use crate::output::map::{self, Map, MapField};
use crate::output::picture::{ColourScale, Ramp};
use crate::run::{Checkpointing, RunOptions};
use spec::Spec;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Duration;

/// How a member ended.
#[derive(Clone, Debug, PartialEq)]
pub enum MemberStatus {
    /// Completed (now or in an earlier session).
    Done,
    /// Failed, with its error.
    Failed(String),
    /// Stopped by a signal (its checkpoint, if any, kept).
    Interrupted,
}

/// One member's row of `members.csv`, and what the aggregation reads of it.
#[derive(Clone, Debug)]
pub struct Member {
    /// Index.
    pub index: usize,
    /// Its inputs, in the spec's order.
    pub values: Vec<f64>,
    /// How it ended.
    pub status: MemberStatus,
    /// Final-state digest (hex), empty unless done.
    pub digest: String,
    /// Relative volume error.
    pub volume_error: f64,
    /// Run-out: the largest x with a max depth above the scene's arrival depth, m.
    pub runout_m: f64,
    /// Wall time of the member, s (over all its sessions).
    pub wall_s: f64,
}

/// The directory of member `k`.
pub fn member_dir(out: &Path, k: usize) -> PathBuf {
    out.join("members").join(format!("{k:04}"))
}

/// Runs one member (or keeps it, when complete already).
fn run_member(spec: &Spec, out: &Path, k: usize, values: &[f64], stop: &AtomicBool) -> Member {
    let dir = member_dir(out, k);
    let mut m = Member {
        index: k,
        values: values.to_vec(),
        status: MemberStatus::Done,
        digest: String::new(),
        volume_error: f64::NAN,
        runout_m: f64::NAN,
        wall_s: f64::NAN,
    };
    if !crate::output::is_complete(&dir) {
        let scene = match spec.member_scene(values) {
            Ok(s) => s,
            Err(e) => {
                m.status = MemberStatus::Failed(e.to_string());
                return m;
            }
        };
        let opt = RunOptions {
            out: dir.clone(),
            precision: spec.precision,
            until: spec.until,
            quiet: true,
        };
        let ck = Checkpointing {
            every: spec.checkpoint_every,
            resume: crate::checkpoint::path_in(&dir).is_file(),
        };
        match crate::run::run_checkpointed(&scene, &opt, &ck, stop) {
            Ok(s) if s.complete => {}
            Ok(_) => {
                m.status = MemberStatus::Interrupted;
                return m;
            }
            Err(e) => {
                m.status = MemberStatus::Failed(e.to_string());
                return m;
            }
        }
    }
    if let Err(e) = read_summary(&dir, &mut m) {
        m.status = MemberStatus::Failed(e.to_string());
    }
    m
}

/// Digest, volume error and wall time from a member's `summary.csv`.
fn read_summary(dir: &Path, m: &mut Member) -> Result<()> {
    let p = dir.join("summary.csv");
    let t = read_csv(&p)?;
    let col = |name: &str| -> Result<String> {
        let i = t.0.iter().position(|h| h == name);
        i.and_then(|i| t.1.first().and_then(|r| r.get(i)).cloned())
            .ok_or_else(|| InputError::file(&p, format!("no `{name}`")))
    };
    m.digest = col("digest")?;
    m.volume_error = col("volume_error_rel")?.parse().unwrap_or(f64::NAN);
    m.wall_s = col("wall_time_s")?.parse().unwrap_or(f64::NAN);
    Ok(())
}

/// A CSV file as (header, rows).
fn read_csv(p: &Path) -> Result<(Vec<String>, Vec<Vec<String>>)> {
    let text = crate::input_file::read_bounded(p, crate::input_file::MAX_INPUT_BYTES)?;
    let mut r = csv::ReaderBuilder::new().from_reader(text.as_bytes());
    let header = r
        .headers()
        .map_err(|e| InputError::file(p, e.to_string()))?
        .iter()
        .map(str::to_string)
        .collect();
    let mut rows = Vec::new();
    for rec in r.records() {
        let rec = rec.map_err(|e| InputError::file(p, e.to_string()))?;
        rows.push(rec.iter().map(str::to_string).collect());
    }
    Ok((header, rows))
}

/// A member's per-node maxima from its `max.csv`: max depth, max speed, arrival time.
fn read_maxima(dir: &Path, nodes: usize) -> Result<[Vec<f64>; 3]> {
    let p = dir.join("max.csv");
    let (h, rows) = read_csv(&p)?;
    if rows.len() != nodes {
        return Err(InputError::file(
            &p,
            format!("{} nodes, the base scene has {nodes}", rows.len()),
        ));
    }
    let mut out = [vec![0.0; nodes], vec![0.0; nodes], vec![0.0; nodes]];
    for (k, name) in ["max_depth", "max_speed", "arrival_time"]
        .iter()
        .enumerate()
    {
        let c = h
            .iter()
            .position(|x| x == name)
            .ok_or_else(|| InputError::file(&p, format!("no `{name}` column")))?;
        for (i, r) in rows.iter().enumerate() {
            out[k][i] = r
                .get(c)
                .and_then(|s| s.parse().ok())
                .ok_or_else(|| InputError::line(&p, i + 2, format!("bad `{name}`")))?;
        }
    }
    Ok(out)
}

/// Where the ensemble's members run: threads of this process, or the ranks of an MPI job.
pub trait Executor {
    /// Runs `f(k)` for every member index `k < n`, handing indices out one at a time to
    /// whichever worker is free, and returns the results in member order (on the process
    /// that aggregates; `None` on the others).
    fn run_all(
        &self,
        n: usize,
        f: &(dyn Fn(usize) -> Member + Sync),
    ) -> Result<Option<Vec<Member>>>;
}

/// A pool of `threads` threads ([`rayon`]), sharing one counter of the next member.
pub struct Threads(pub usize);

impl Executor for Threads {
    fn run_all(
        &self,
        n: usize,
        f: &(dyn Fn(usize) -> Member + Sync),
    ) -> Result<Option<Vec<Member>>> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(self.0.max(1))
            .build()
            .map_err(|e| InputError::file(Path::new("--threads"), e.to_string()))?;
        let next = AtomicUsize::new(0);
        let slots: Vec<Mutex<Option<Member>>> = (0..n).map(|_| Mutex::new(None)).collect();
        pool.scope(|s| {
            for _ in 0..self.0.max(1) {
                s.spawn(|_| loop {
                    let k = next.fetch_add(1, Ordering::SeqCst);
                    if k >= n {
                        break;
                    }
                    let m = f(k);
                    if let Ok(mut slot) = slots[k].lock() {
                        *slot = Some(m);
                    }
                });
            }
        });
        Ok(Some(
            slots
                .into_iter()
                .enumerate()
                .map(|(k, s)| {
                    s.into_inner().ok().flatten().unwrap_or(Member {
                        index: k,
                        values: Vec::new(),
                        status: MemberStatus::Interrupted,
                        digest: String::new(),
                        volume_error: f64::NAN,
                        runout_m: f64::NAN,
                        wall_s: f64::NAN,
                    })
                })
                .collect(),
        ))
    }
}

/// What an ensemble did.
#[derive(Debug)]
pub struct EnsembleSummary {
    /// Members completed, failed, interrupted.
    pub counts: [usize; 3],
    /// Digest of the aggregates (FNV-1a over the bits of every aggregate field), `None`
    /// when interrupted.
    pub aggregate_digest: Option<u64>,
    /// Members run in this session per hour of its wall time (members kept from an
    /// earlier session do not count).
    pub members_per_hour: f64,
}

/// Runs the ensemble `spec` into `out` on `exec`; `stop` is the interrupt flag. Returns
/// `None` on a process that does not aggregate (an MPI worker).
pub fn run(
    spec: &Spec,
    out: &Path,
    exec: &dyn Executor,
    stop: &AtomicBool,
) -> Result<Option<EnsembleSummary>> {
    crate::output::clear_markers(out)?;
    std::fs::create_dir_all(out.join("members")).map_err(|e| InputError::io(out, &e))?;
    let values = spec.sample();
    let t0 = std::time::Instant::now();
    let fresh = (0..spec.members)
        .filter(|&k| !crate::output::is_complete(&member_dir(out, k)))
        .count();
    // Each member watches a flag of its own, set from `stop` by the watcher: a run that
    // obeys a stop clears its flag, which must not hide the signal from the others.
    let flags: Vec<AtomicBool> = (0..spec.members).map(|_| AtomicBool::new(false)).collect();
    let done = AtomicBool::new(false);
    let members = std::thread::scope(|s| {
        s.spawn(|| {
            while !done.load(Ordering::SeqCst) {
                if stop.load(Ordering::SeqCst) {
                    for f in &flags {
                        f.store(true, Ordering::SeqCst);
                    }
                }
                std::thread::sleep(Duration::from_millis(20));
            }
        });
        let f = |k: usize| {
            if stop.load(Ordering::SeqCst) {
                let mut m = run_member_skipped(k, &values[k]);
                m.status = MemberStatus::Interrupted;
                return m;
            }
            run_member(spec, out, k, &values[k], &flags[k])
        };
        let r = exec.run_all(spec.members, &f);
        done.store(true, Ordering::SeqCst);
        r
    })?;
    let Some(mut members) = members else {
        return Ok(None);
    };
    let wall = t0.elapsed().as_secs_f64();
    let mut counts = [0usize; 3];
    for m in &members {
        counts[match m.status {
            MemberStatus::Done => 0,
            MemberStatus::Failed(_) => 1,
            MemberStatus::Interrupted => 2,
        }] += 1;
    }
    let interrupted = counts[2] > 0 || stop.load(Ordering::SeqCst);
    let digest = if interrupted {
        None
    } else {
        Some(aggregate(spec, out, &mut members)?)
    };
    members_table(spec, &members).write(&out.join("members.csv"))?;
    if let Some(d) = digest {
        crate::output::write_atomic(
            &out.join(crate::output::COMPLETE),
            format!("{} {d:016x}\n", spec.name).as_bytes(),
        )?;
    } else {
        crate::output::write_atomic(
            &out.join(crate::output::INCOMPLETE),
            b"interrupted: run the ensemble again to finish it\n",
        )?;
    }
    Ok(Some(EnsembleSummary {
        counts,
        aggregate_digest: digest,
        members_per_hour: fresh as f64 / wall * 3600.0,
    }))
}

/// Runs the ensemble across the ranks of the MPI job (rank 0 hands out members and
/// aggregates); without the `mpi` feature, an error.
pub fn run_mpi(spec: &Spec, out: &Path, stop: &AtomicBool) -> Result<Option<EnsembleSummary>> {
    #[cfg(feature = "mpi")]
    {
        mpi_ranks::run(spec, out, stop)
    }
    #[cfg(not(feature = "mpi"))]
    {
        let _ = (spec, out, stop);
        Err(InputError::file(
            Path::new("--mpi"),
            "this debrisflow was built without MPI (cargo build --features mpi)",
        ))
    }
}

fn run_member_skipped(k: usize, values: &[f64]) -> Member {
    Member {
        index: k,
        values: values.to_vec(),
        status: MemberStatus::Interrupted,
        digest: String::new(),
        volume_error: f64::NAN,
        runout_m: f64::NAN,
        wall_s: f64::NAN,
    }
}

/// `members.csv`: index, inputs, status, digest, volume error, run-out, wall time, error.
fn members_table(spec: &Spec, members: &[Member]) -> CsvTable {
    let mut header = vec!["member".to_string()];
    header.extend(spec.inputs.iter().map(|i| i.key.clone()));
    for h in [
        "status",
        "digest",
        "volume_error_rel",
        "runout_m",
        "wall_time_s",
        "error",
    ] {
        header.push(h.into());
    }
    let mut t = CsvTable {
        header,
        rows: Vec::new(),
    };
    for m in members {
        let mut row = vec![Cell::from(m.index)];
        row.extend(m.values.iter().map(|&v| Cell::F64(v)));
        let (status, err) = match &m.status {
            MemberStatus::Done => ("done", String::new()),
            MemberStatus::Failed(e) => ("failed", e.clone()),
            MemberStatus::Interrupted => ("interrupted", String::new()),
        };
        row.extend([
            Cell::from(status),
            Cell::from(m.digest.as_str()),
            Cell::F64(m.volume_error),
            Cell::F64(m.runout_m),
            Cell::F64(m.wall_s),
            Cell::from(err),
        ]);
        t.push(row);
    }
    t
}

/// A named nodal field of the aggregates.
struct Field {
    name: String,
    title: String,
    values: Vec<f64>,
    /// Top of the picture's colour scale (`None`: the largest value).
    top: Option<f64>,
}

/// The aggregates (module doc): `aggregate.csv`, one ESRI grid and one PNG per field.
/// Fills each member's run-out. Returns the aggregate digest.
fn aggregate(spec: &Spec, out: &Path, members: &mut [Member]) -> Result<u64> {
    let scene = &spec.base_scene;
    let mesh = &scene.mesh;
    let n = mesh.node_count();
    let mut maxima = Vec::new();
    for m in members.iter_mut() {
        if m.status != MemberStatus::Done {
            continue;
        }
        match read_maxima(&member_dir(out, m.index), n) {
            Ok(f) => {
                m.runout_m =
                    crate::output::tables::front_position(mesh, &f[0], scene.output.arrival_depth)
                        .unwrap_or(f64::NAN);
                maxima.push(f);
            }
            Err(e) => m.status = MemberStatus::Failed(e.to_string()),
        }
    }
    let ok = maxima.len().max(1) as f64;
    let a = &spec.aggregate;
    let mut fields = Vec::new();
    let frac = |pred: &dyn Fn(&[Vec<f64>; 3], usize) -> bool| -> Vec<f64> {
        (0..n)
            .map(|i| maxima.iter().filter(|f| pred(f, i)).count() as f64 / ok)
            .collect()
    };
    for &d in &a.depth_m {
        fields.push(Field {
            name: format!("p_depth_gt_{d}"),
            title: format!("P(max depth over {d} m)"),
            values: frac(&|f, i| f[0][i] > d),
            top: Some(1.0),
        });
    }
    for &v in &a.speed_ms {
        fields.push(Field {
            name: format!("p_speed_gt_{v}"),
            title: format!("P(max speed over {v} m/s)"),
            values: frac(&|f, i| f[1][i] > v),
            top: Some(1.0),
        });
    }
    for &t in &a.arrival_s {
        fields.push(Field {
            name: format!("p_arrival_lt_{t}"),
            title: format!("P(arrival before {t} s)"),
            values: frac(&|f, i| f[2][i] < t),
            top: Some(1.0),
        });
    }
    for &p in &a.percentiles {
        let values = (0..n)
            .map(|i| {
                let mut v: Vec<f64> = maxima.iter().map(|f| f[0][i]).collect();
                v.sort_by(f64::total_cmp);
                percentile(&v, p)
            })
            .collect();
        fields.push(Field {
            name: format!("depth_p{p}"),
            title: format!("{p} % of the max depth (m)"),
            values,
            top: None,
        });
    }
    let mut table = CsvTable::new(&["id", "x", "y"]);
    table.header.extend(fields.iter().map(|f| f.name.clone()));
    let mut digest = debrisflow_kernel::digest::Digest::new();
    for i in 0..n {
        let mut row = vec![Cell::from(i), Cell::F64(mesh.x[i]), Cell::F64(mesh.y[i])];
        for f in &fields {
            row.push(Cell::F64(f.values[i]));
            digest.u64(f.values[i].to_bits());
        }
        table.push(row);
    }
    table.write(&out.join("aggregate.csv"))?;
    let cell = a.raster_cell.unwrap_or(scene.output.raster_cell);
    let g = asc::grid_for(mesh, cell);
    let map = asc::cell_map(mesh, &g);
    let crs = crate::geotiff::Crs {
        epsg: scene.output.epsg,
    };
    for f in &fields {
        let grid = asc::rasterise_with(mesh, &g, &map, &f.values);
        asc::write_asc(&out.join(format!("{}.asc", f.name)), &grid)?;
        crate::output::geotiff::write_geotiff(&out.join(format!("{}.tif", f.name)), &grid, crs)?;
        if a.png {
            // Probabilities on a fixed 0-1 scale, depths from 0 to the largest value.
            let (scale, quantity, units) = match f.top {
                Some(top) => (
                    ColourScale {
                        ramp: Ramp::Inferno,
                        lo: 0.0,
                        hi: top,
                        clear_at_or_below: Some(0.0),
                    },
                    "probability",
                    "-",
                ),
                None => (
                    ColourScale::spanning(Ramp::Viridis, 0.0, &f.values, Some(0.0)),
                    "depth",
                    "m",
                ),
            };
            let field = MapField::Nodal {
                mesh,
                values: &f.values,
            };
            let mut m = Map::new(field, scale, quantity, units);
            m.title = format!("{}: {}", spec.name, f.title);
            m.terrain = Some(MapField::Nodal {
                mesh,
                values: &mesh.z,
            });
            m.lines = map::wall_lines(mesh, &scene.boundaries);
            let pic = map::draw_map(&m)
                .map_err(|e| InputError::file(&out.join(format!("{}.png", f.name)), e))?;
            pic.picture.write(&out.join(format!("{}.png", f.name)))?;
        }
    }
    Ok(digest.value())
}

/// The `p` % percentile of sorted `v`: linear between the order statistics at rank
/// `(len − 1)·p/100` (NaN for no members).
fn percentile(v: &[f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let h = (v.len() - 1) as f64 * p / 100.0;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(v.len() - 1);
    v[lo] + (h - lo as f64) * (v[hi] - v[lo])
}
