//! `debrisflow`: the command-line harness.
//!
//! Exit codes: 0 success, 1 golden mismatch, 2 bad input or kernel error, 130 stopped by
//! SIGINT, 143 stopped by SIGTERM.
//!
//! # Signals
//! `run`, `check`, `bless` and `export` share one policy ([`Interrupt`]): SIGINT and
//! SIGTERM set a flag that the time loop checks before each step and the output writing
//! before each file; the command then writes what is consistent (a run: its outputs so
//! far, marked `INCOMPLETE`; `bless`: no golden file; `export`: no image), removes its
//! temporary files and exits 130 or 143. `info` and `trade` keep the default action (the
//! signal ends them at once). Text for stdout goes through [`say`]: a reader that went
//! away (`| head -1`) is not an error of the command.

use clap::{Parser, Subcommand};
use debrisflow::golden::{self, Tolerance};
use debrisflow::run::{self, RunOptions};
use debrisflow::scene::{Precision, Scene};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

/// The default scene: the paper's Experiment 2 (mud and 14 marbles down the 9.54° flume
/// onto the fan), embedded so that `cargo run --release` needs nothing else.
const DEFAULT_SCENE: &str = include_str!("../../fixtures/io/exp2.toml");

#[derive(Parser)]
#[command(
    name = "debrisflow",
    version,
    about = "Stony debris flows: non-Newtonian mud over terrain carrying DEM boulders",
    long_about = "Stony debris flows: non-Newtonian mud over terrain carrying DEM boulders.\n\
                  With no command, runs the default scene (the paper's Experiment 2)."
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene (the embedded Experiment 2 when SCENE is omitted).
    Run {
        /// Scene file (TOML, see docs/scenes.md).
        scene: Option<PathBuf>,
        /// Output directory (default: out/<scene name>; a name that is not a plain file
        /// name is refused).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Scalar backend, overriding the scene's.
        #[arg(long, value_parser = parse_precision)]
        precision: Option<Precision>,
        /// End time in s (finite, > 0), overriding the scene's.
        #[arg(long, allow_negative_numbers = true)]
        until: Option<f64>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Take a checkpoint (DIR/checkpoint.dfc, replaced atomically) whenever simulated
        /// time passes a multiple of T s (finite, > 0), and when a signal stops the run.
        #[arg(long, value_name = "T", allow_negative_numbers = true)]
        checkpoint_every: Option<f64>,
        /// Continue the run whose output directory is DIR from its last checkpoint
        /// (the same SCENE; precision and end time default to the checkpoint's).
        #[arg(long, value_name = "DIR", conflicts_with = "out")]
        resume: Option<PathBuf>,
    },
    /// Run a scene and compare its CSV outputs with golden files (exit 1 on mismatch).
    Check {
        /// Scene file.
        scene: PathBuf,
        /// Directory of golden CSV files.
        #[arg(long)]
        golden: PathBuf,
        /// Relative tolerance, finite and >= 0 (default: bit-exact).
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        rtol: f64,
        /// Absolute tolerance, finite and >= 0 (default: bit-exact).
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        atol: f64,
        /// Scalar backend, overriding the scene's.
        #[arg(long, value_parser = parse_precision)]
        precision: Option<Precision>,
    },
    /// Run a scene and write its CSV outputs as the golden files.
    Bless {
        /// Scene file.
        scene: PathBuf,
        /// Directory to write the golden CSV files into.
        #[arg(long)]
        golden: PathBuf,
        /// Scalar backend, overriding the scene's.
        #[arg(long, value_parser = parse_precision)]
        precision: Option<Precision>,
    },
    /// Write a scene as a binary kernel image (for the firmware), with its footprint.
    Export {
        /// Scene file.
        scene: PathBuf,
        /// Image file to write.
        #[arg(long)]
        out: PathBuf,
        /// Precision of the image (default f32).
        #[arg(long, value_parser = parse_precision)]
        precision: Option<Precision>,
    },
    /// Kernel version and backends; with SCENE, its physics, sizes and state bytes.
    Info {
        /// Scene file.
        scene: Option<PathBuf>,
    },
    /// The figures and pictures of docs/validation.md from the full runs of the cases.
    Report {
        /// Directory of the runs, one per scene, each named by its scene file's stem.
        dir: PathBuf,
        /// Directory of the scene files.
        #[arg(long, default_value = "fixtures/cases")]
        scenes: PathBuf,
    },
    /// Depth at a run's probes against measured gauge series: RMS, arrival and peak errors.
    Gauges {
        /// Run directory (its probes.csv).
        run_dir: PathBuf,
        /// Measured series: a time column and one depth column per gauge, m.
        #[arg(long)]
        measured: PathBuf,
        /// Gauge list `NAME x y`; NAME is the measured column and the probe.
        #[arg(long)]
        gauges: PathBuf,
        /// Depth change that counts as arrival, m.
        #[arg(long, default_value_t = debrisflow::gauges::DEFAULT_ARRIVAL_RISE_M)]
        arrival_rise: f64,
        /// Also write a PNG chart of model and measured depth, one panel per gauge.
        #[arg(long, value_name = "PNG")]
        plot: Option<PathBuf>,
    },
    /// Mesh a polygon outline over a terrain raster into a Gmsh 4.1 file (docs/terrain.md).
    Mesh(MeshArgs),
    /// Write the bed of a scene's mesh as a raster (GeoTIFF, or ESRI ASCII for `.asc`).
    Bed {
        /// Scene file.
        scene: PathBuf,
        /// Raster file to write: `.asc` is ESRI ASCII, anything else GeoTIFF.
        #[arg(long)]
        out: PathBuf,
        /// Cell size, m (default: the scene's `[output] raster_cell`).
        #[arg(long)]
        cell: Option<f64>,
    },
    /// Run an ensemble of a scene with uncertain inputs and write its probability maps
    /// (see docs/ensembles.md). Running it again resumes it.
    Ensemble {
        /// Ensemble file (TOML).
        spec: PathBuf,
        /// Output directory (default: out/<ensemble name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads (default: the machine's cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Hand the members out to the ranks of the MPI job this process belongs to
        /// (under `mpirun`; needs a build with the `mpi` feature).
        #[arg(long)]
        mpi: bool,
    },
    /// Accuracy-cost trade study: CSV, PNG and trade.md (see docs/trade.md).
    Trade {
        /// The small variant that runs in the test suite.
        #[arg(long)]
        quick: bool,
        /// Output directory (default: out/trade or out/trade-quick).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Only draw trade.png from this existing trade.csv (into --out, default the
        /// CSV's directory); runs nothing.
        #[arg(long, value_name = "CSV")]
        replot: Option<PathBuf>,
    },
}

/// The flags of `debrisflow mesh` (docs/scenes.md).
#[derive(clap::Args)]
struct MeshArgs {
    /// Outline: GeoJSON (Polygon/MultiPolygon, LineString breaklines), WKT or CSV ring.
    outline: PathBuf,
    /// Terrain raster (GeoTIFF or ESRI ASCII); node z is bilinear from it.
    #[arg(long)]
    terrain: PathBuf,
    /// Gmsh 4.1 file to write.
    #[arg(long)]
    out: PathBuf,
    /// Largest edge length, m.
    #[arg(long)]
    size: f64,
    /// Raster of the target edge length, m (finer where it is below --size).
    #[arg(long)]
    size_raster: Option<PathBuf>,
    /// Smallest edge length the slope and curvature rules ask for, m (default size/8).
    #[arg(long)]
    min_size: Option<f64>,
    /// Finer where the terrain is steeper than this, degrees: size × tan(DEG)/|grad z|.
    #[arg(long)]
    refine_slope_deg: Option<f64>,
    /// Finer where |laplacian z| exceeds this, 1/m: size × K/|laplacian z|.
    #[arg(long)]
    refine_curvature: Option<f64>,
    /// Tag of an outer-ring segment, `K=NAME` (segment K runs from vertex K to K+1); repeatable.
    #[arg(long = "tag")]
    tags: Vec<String>,
    /// Tag of segments the outline leaves unnamed.
    #[arg(long, default_value = "wall")]
    default_tag: String,
    /// Smallest angle asked of the refinement, degrees (at most 30).
    #[arg(long, default_value_t = 30.0)]
    min_angle: f64,
}

fn parse_precision(s: &str) -> Result<Precision, String> {
    Precision::parse(s).ok_or_else(|| format!("`{s}`: expected f64, f32 or fast32"))
}

/// The CSV outputs that golden files cover. `timing.txt`, pictures and VTK files are
/// not compared; in `summary.csv` the wall-time column is skipped.
pub const GOLDEN_FILES: [&str; 6] = [
    "summary.csv",
    "ledger.csv",
    "nodes.csv",
    "particles.csv",
    "probes.csv",
    "max.csv",
];

/// Exit code of a golden mismatch.
const EXIT_MISMATCH: u8 = 1;
/// Exit code of bad input or a kernel error.
const EXIT_INPUT: u8 = 2;

/// Writes `text` to stdout. A failed write (a reader that went away, `| head -1`) is
/// ignored: what the command wrote to its files and its exit code stand.
fn say(text: std::fmt::Arguments<'_>) {
    let mut out = std::io::stdout().lock();
    let _ = out.write_fmt(text).and_then(|()| out.flush());
}

/// Writes one error line to stderr (a failure to do so is ignored) and gives exit 2.
fn fail(text: std::fmt::Arguments<'_>) -> ExitCode {
    let _ = writeln!(std::io::stderr(), "error: {text}");
    ExitCode::from(EXIT_INPUT)
}

/// The shared signal policy (see the crate doc): SIGINT and SIGTERM each record their
/// exit code, 130 or 143, and set the stop flag.
struct Interrupt {
    stop: Arc<AtomicBool>,
    code: Arc<AtomicUsize>,
}

impl Interrupt {
    /// Installs the handlers. Without them (registration failed) a signal ends the
    /// process at once.
    fn install() -> Interrupt {
        let it = Interrupt {
            stop: Arc::new(AtomicBool::new(false)),
            code: Arc::new(AtomicUsize::new(0)),
        };
        use signal_hook::consts::{SIGINT, SIGTERM};
        for (sig, code) in [(SIGINT, 130), (SIGTERM, 143)] {
            // The code first, then the flag: whoever sees the flag finds its code.
            let r = signal_hook::flag::register_usize(sig, it.code.clone(), code)
                .and_then(|_| signal_hook::flag::register(sig, it.stop.clone()));
            if let Err(e) = r {
                let _ = writeln!(
                    std::io::stderr(),
                    "warning: no handler for signal {sig}: {e}"
                );
            }
        }
        it
    }

    /// Whether a signal arrived (and was not yet obeyed by a time loop).
    fn requested(&self) -> bool {
        self.stop.load(Ordering::SeqCst)
    }

    /// The exit code of the signal that arrived last: 143 for SIGTERM, else 130.
    fn exit(&self) -> ExitCode {
        ExitCode::from(if self.code.load(Ordering::SeqCst) == 143 {
            143
        } else {
            130
        })
    }
}

/// `v` if it is finite and at least `min` (strictly above it when `strict`), else an
/// exit-2 message naming `option`.
fn check_number(option: &str, v: f64, min: f64, strict: bool) -> Result<f64, ExitCode> {
    let ok = v.is_finite() && if strict { v > min } else { v >= min };
    if ok {
        Ok(v)
    } else {
        let want = if strict { ">" } else { ">=" };
        Err(fail(format_args!(
            "{option}: expected a finite number {want} {min}, found {v}"
        )))
    }
}

fn load(scene: Option<&Path>) -> Result<Scene, ExitCode> {
    let r = match scene {
        Some(p) => Scene::load(p),
        None => Scene::from_toml(Path::new("<embedded>/exp2.toml"), DEFAULT_SCENE),
    };
    r.map_err(|e| fail(format_args!("{e}")))
}

/// Runs `scene` into `opt.out` under the signal policy; a failure is exit 2 (and, when
/// `kept`, a note that the directory's outputs are incomplete).
fn run_scene(
    scene: &Scene,
    opt: &RunOptions,
    ck: &run::Checkpointing,
    it: &Interrupt,
    kept: bool,
) -> Result<run::RunSummary, ExitCode> {
    run::run_checkpointed(scene, opt, ck, &it.stop).map_err(|e| {
        let code = fail(format_args!("{e}"));
        if kept {
            let _ = writeln!(
                std::io::stderr(),
                "(outputs in {} are incomplete)",
                opt.out.display()
            );
        }
        code
    })
}

/// The options of `run` beyond those of a plain run.
#[derive(Default)]
struct RunExtras {
    checkpoint_every: Option<f64>,
    resume: Option<PathBuf>,
}

fn cmd_run(
    scene: Option<PathBuf>,
    out: Option<PathBuf>,
    precision: Option<Precision>,
    until: Option<f64>,
    quiet: bool,
    extras: RunExtras,
    it: &Interrupt,
) -> ExitCode {
    let ck = run::Checkpointing {
        every: extras.checkpoint_every,
        resume: extras.resume.is_some(),
    };
    let out = out.or(extras.resume);
    if let Some(e) = ck.every {
        if let Err(c) = check_number("--checkpoint-every", e, 0.0, true) {
            return c;
        }
    }
    // The markers of the target directory go before anything can fail; without --out the
    // directory is known once the scene's name is.
    if let Some(dir) = &out {
        if let Err(e) = debrisflow::output::clear_markers(dir) {
            return fail(format_args!("{e}"));
        }
    }
    if let Some(u) = until {
        if let Err(c) = check_number("--until", u, 0.0, true) {
            return c;
        }
    }
    let sc = match load(scene.as_deref()) {
        Ok(s) => s,
        Err(c) => return c,
    };
    if scene.is_none() {
        let _ = writeln!(
            std::io::stderr(),
            "running the default scene: {}",
            sc.description
        );
    }
    let out = match out.map_or_else(|| run::default_out(&sc), Ok) {
        Ok(o) => o,
        Err(e) => return fail(format_args!("{e}")),
    };
    let opt = RunOptions {
        out,
        precision,
        until,
        quiet,
    };
    match run_scene(&sc, &opt, &ck, it, true) {
        Ok(s) => {
            say(format_args!(
                "{}: {} steps to t = {} s in {:.2} s wall (fluid {:.2} s, particles {:.2} s = DEM {:.2} s + coupling {:.2} s, output {:.2} s); digest {:016x}\n",
                sc.name,
                s.steps,
                s.t,
                s.wall_s,
                s.split_s[0],
                s.split_s[1] + s.split_s[3],
                s.split_s[1],
                s.split_s[3],
                s.split_s[2],
                s.digest
            ));
            if s.complete {
                say(format_args!("results in {}\n", s.out.display()));
                ExitCode::SUCCESS
            } else {
                say(format_args!(
                    "interrupted: partial results in {} (marked INCOMPLETE)\n",
                    s.out.display()
                ));
                it.exit()
            }
        }
        Err(c) => c,
    }
}

/// A scene run quietly into a temporary directory (for check and bless), removed when
/// this is dropped, on every exit path.
struct TempRun {
    scene: Scene,
    dir: tempfile::TempDir,
}

/// Loads `scene` and runs it into a new temporary directory (from [`tempfile`]: a random
/// name, created exclusively, in `$TMPDIR`). An incomplete run (a signal) gives the
/// signal's exit code.
fn run_to_temp(
    scene: &Path,
    precision: Option<Precision>,
    it: &Interrupt,
) -> Result<TempRun, ExitCode> {
    let sc = load(Some(scene))?;
    if it.requested() {
        return Err(it.exit());
    }
    let dir = tempfile::Builder::new()
        .prefix("debrisflow-")
        .tempdir()
        .map_err(|e| {
            fail(format_args!(
                "cannot create a temporary directory in {}: {e}",
                std::env::temp_dir().display()
            ))
        })?;
    let opt = RunOptions {
        out: dir.path().to_path_buf(),
        precision,
        until: None,
        quiet: true,
    };
    let s = run_scene(&sc, &opt, &run::Checkpointing::default(), it, false)?;
    if !s.complete {
        return Err(it.exit());
    }
    Ok(TempRun { scene: sc, dir })
}

fn cmd_check(
    scene: PathBuf,
    golden_dir: PathBuf,
    tol: Tolerance,
    precision: Option<Precision>,
    it: &Interrupt,
) -> ExitCode {
    if let Err(c) = check_number("--rtol", tol.rtol, 0.0, false)
        .and_then(|_| check_number("--atol", tol.atol, 0.0, false))
    {
        return c;
    }
    // Every golden file must be there before the run is worth doing.
    for name in GOLDEN_FILES {
        let g = golden_dir.join(name);
        if !g.is_file() {
            return fail(format_args!(
                "golden file {} is missing (run `debrisflow bless`)",
                g.display()
            ));
        }
    }
    let run = match run_to_temp(&scene, precision, it) {
        Ok(r) => r,
        Err(c) => return c,
    };
    let mut mismatches = Vec::new();
    for name in GOLDEN_FILES {
        let g = golden_dir.join(name);
        match golden::compare_with_golden(&g, &run.dir.path().join(name), tol, 20) {
            Ok(m) => mismatches.extend(
                m.into_iter()
                    .filter(|m| m.column.as_deref() != Some("wall_time_s")),
            ),
            Err(e) => return fail(format_args!("{e}")),
        }
    }
    if it.requested() {
        return it.exit();
    }
    let name = &run.scene.name;
    if mismatches.is_empty() {
        say(format_args!(
            "{name}: all {} golden files match ({})\n",
            GOLDEN_FILES.len(),
            if tol.is_exact() {
                "bit-exact"
            } else {
                "within tolerance"
            }
        ));
        ExitCode::SUCCESS
    } else {
        for m in &mismatches {
            say(format_args!("{m}\n"));
        }
        say(format_args!("{name}: {} mismatches\n", mismatches.len()));
        ExitCode::from(EXIT_MISMATCH)
    }
}

fn cmd_bless(
    scene: PathBuf,
    golden_dir: PathBuf,
    precision: Option<Precision>,
    it: &Interrupt,
) -> ExitCode {
    let run = match run_to_temp(&scene, precision, it) {
        Ok(r) => r,
        Err(c) => return c,
    };
    // The whole set is written next to the old one before any file of it is replaced.
    let set = match golden::GoldenSet::stage(run.dir.path(), &golden_dir, &GOLDEN_FILES) {
        Ok(s) => s,
        Err(e) => return fail(format_args!("{e}")),
    };
    if it.requested() {
        return it.exit();
    }
    if let Err(e) = set.commit() {
        return fail(format_args!("{e}"));
    }
    say(format_args!(
        "{}: wrote {} golden files to {}\n",
        run.scene.name,
        GOLDEN_FILES.len(),
        golden_dir.display()
    ));
    ExitCode::SUCCESS
}

fn cmd_export(
    scene: PathBuf,
    out: PathBuf,
    precision: Option<Precision>,
    it: &Interrupt,
) -> ExitCode {
    let sc = match load(Some(&scene)) {
        Ok(s) => s,
        Err(c) => return c,
    };
    if it.requested() {
        return it.exit();
    }
    let p = precision.unwrap_or(Precision::F32);
    match debrisflow::export::cmd_export(&sc, &out, p, &it.stop) {
        Ok(Some(report)) => {
            say(format_args!("{report}"));
            ExitCode::SUCCESS
        }
        Ok(None) => it.exit(),
        Err(e) => fail(format_args!("{e}")),
    }
}

/// `debrisflow mesh`: checks the flags, meshes, prints the report.
fn cmd_mesh(a: MeshArgs) -> ExitCode {
    let MeshArgs {
        outline,
        terrain,
        out,
        size,
        size_raster,
        min_size,
        refine_slope_deg,
        refine_curvature,
        tags,
        default_tag,
        min_angle,
    } = a;
    let size = match check_number("--size", size, 0.0, true) {
        Ok(s) => s,
        Err(c) => return c,
    };
    let min_size = match check_number("--min-size", min_size.unwrap_or(size / 8.0), 0.0, true) {
        Ok(s) => s.min(size),
        Err(c) => return c,
    };
    if let Err(c) = check_number("--min-angle", min_angle, 0.0, false) {
        return c;
    }
    let mut parsed = Vec::new();
    for t in &tags {
        match t
            .split_once('=')
            .and_then(|(k, n)| Some((k.trim().parse::<usize>().ok()?, n.trim())))
        {
            Some((k, n)) if !n.is_empty() => parsed.push((k, n.to_string())),
            _ => {
                return fail(format_args!(
                    "--tag `{t}`: expected K=NAME (segment number = tag name)"
                ))
            }
        }
    }
    let slope_ref = match refine_slope_deg {
        Some(d) if d.is_finite() && d > 0.0 && d < 90.0 => Some(libm::tan(d.to_radians())),
        Some(d) => {
            return fail(format_args!(
                "--refine-slope-deg: expected 0 < DEG < 90, found {d}"
            ))
        }
        None => None,
    };
    if let Some(k) = refine_curvature {
        if let Err(c) = check_number("--refine-curvature", k, 0.0, true) {
            return c;
        }
    }
    let cmd = debrisflow::mesh_io::mesher::MeshCommand {
        outline,
        terrain,
        out,
        size: debrisflow::mesh_io::mesher::SizeField {
            max_size: size,
            min_size,
            size_raster: None,
            slope_ref,
            curvature_ref: refine_curvature,
        },
        size_raster,
        tags: parsed,
        default_tag,
        min_angle_deg: min_angle.min(30.0),
    };
    match debrisflow::mesh_io::mesher::run_mesh_command(&cmd) {
        Ok(report) => {
            say(format_args!("{report}"));
            ExitCode::SUCCESS
        }
        Err(e) => fail(format_args!("{e}")),
    }
}

/// `debrisflow bed`: the bed of a scene's mesh as a raster.
fn cmd_bed(scene: &Path, out: &Path, cell: Option<f64>) -> ExitCode {
    let sc = match load(Some(scene)) {
        Ok(s) => s,
        Err(c) => return c,
    };
    let cell = match cell.map(|c| check_number("--cell", c, 0.0, true)) {
        Some(Ok(c)) => c,
        Some(Err(code)) => return code,
        None => sc.output.raster_cell,
    };
    match debrisflow::output::geotiff::write_bed(&sc, out, cell) {
        Ok(g) => {
            say(format_args!(
                "{}: bed of {} as {} x {} cells of {} m, lower-left corner ({}, {})\n",
                out.display(),
                sc.name,
                g.ncols,
                g.nrows,
                g.cellsize,
                g.x_center - 0.5 * g.cellsize,
                g.y_center - 0.5 * g.cellsize
            ));
            ExitCode::SUCCESS
        }
        Err(e) => fail(format_args!("{e}")),
    }
}

fn cmd_ensemble(
    spec: &Path,
    out: Option<PathBuf>,
    threads: Option<usize>,
    mpi: bool,
    it: &Interrupt,
) -> ExitCode {
    use debrisflow::ensemble;
    let sp = match ensemble::spec::Spec::load(spec) {
        Ok(s) => s,
        Err(e) => return fail(format_args!("{e}")),
    };
    let out = out.unwrap_or_else(|| Path::new("out").join(&sp.name));
    let threads = threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let r = if mpi {
        ensemble::run_mpi(&sp, &out, &it.stop)
    } else {
        ensemble::run(&sp, &out, &ensemble::Threads(threads), &it.stop)
    };
    match r {
        Ok(Some(s)) => {
            say(format_args!(
                "{}: {} members done, {} failed, {} interrupted; {:.1} members/hour\n",
                sp.name, s.counts[0], s.counts[1], s.counts[2], s.members_per_hour
            ));
            match s.aggregate_digest {
                Some(d) => {
                    say(format_args!(
                        "aggregates in {}; digest {d:016x}\n",
                        out.display()
                    ));
                    ExitCode::SUCCESS
                }
                None => {
                    say(format_args!(
                        "interrupted: run the same command again to finish {}\n",
                        out.display()
                    ));
                    it.exit()
                }
            }
        }
        Ok(None) => ExitCode::SUCCESS,
        Err(e) => fail(format_args!("{e}")),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // `info` and `trade` keep the default action of a signal.
    let it = Interrupt::install;
    match cli.command {
        None => cmd_run(None, None, None, None, false, RunExtras::default(), &it()),
        Some(Command::Run {
            scene,
            out,
            precision,
            until,
            quiet,
            checkpoint_every,
            resume,
        }) => {
            let extras = RunExtras {
                checkpoint_every,
                resume,
            };
            cmd_run(scene, out, precision, until, quiet, extras, &it())
        }
        Some(Command::Check {
            scene,
            golden,
            rtol,
            atol,
            precision,
        }) => cmd_check(scene, golden, Tolerance { rtol, atol }, precision, &it()),
        Some(Command::Bless {
            scene,
            golden,
            precision,
        }) => cmd_bless(scene, golden, precision, &it()),
        Some(Command::Export {
            scene,
            out,
            precision,
        }) => cmd_export(scene, out, precision, &it()),
        Some(Command::Report { dir, scenes }) => debrisflow::report::main(&dir, &scenes),
        Some(Command::Mesh(a)) => cmd_mesh(a),
        Some(Command::Bed { scene, out, cell }) => cmd_bed(&scene, &out, cell),
        Some(Command::Trade { quick, out, replot }) => debrisflow::trade::main(quick, out, replot),
        Some(Command::Ensemble {
            spec,
            out,
            threads,
            mpi,
        }) => cmd_ensemble(&spec, out, threads, mpi, &it()),
        Some(Command::Gauges {
            run_dir,
            measured,
            gauges,
            arrival_rise,
            plot,
        }) => debrisflow::gauges::cli(&run_dir, &measured, &gauges, arrival_rise, plot.as_deref()),
        Some(Command::Info { scene }) => {
            say(format_args!("{}", debrisflow::info::kernel_info()));
            if let Some(p) = scene {
                let sc = match load(Some(&p)) {
                    Ok(s) => s,
                    Err(c) => return c,
                };
                say(format_args!("{}", debrisflow::info::scene_info(&sc)));
            }
            ExitCode::SUCCESS
        }
    }
}
