//! `debrisflow`: the command-line harness.
//!
//! Exit codes: 0 success, 1 golden mismatch, 2 bad input or kernel error, 130 interrupted.

use clap::{Parser, Subcommand};
use debrisflow::golden::{self, Tolerance};
use debrisflow::run::{self, RunOptions};
use debrisflow::scene::{Precision, Scene};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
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
        /// Output directory (default: out/<scene name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Scalar backend, overriding the scene's.
        #[arg(long, value_parser = parse_precision)]
        precision: Option<Precision>,
        /// End time in s, overriding the scene's.
        #[arg(long)]
        until: Option<f64>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Run a scene and compare its CSV outputs with golden files (exit 1 on mismatch).
    Check {
        /// Scene file.
        scene: PathBuf,
        /// Directory of golden CSV files.
        #[arg(long)]
        golden: PathBuf,
        /// Relative tolerance (default: bit-exact).
        #[arg(long, default_value_t = 0.0)]
        rtol: f64,
        /// Absolute tolerance (default: bit-exact).
        #[arg(long, default_value_t = 0.0)]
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
    },
    /// Accuracy-cost trade study: CSV, PNG and trade.md (see docs/trade.md).
    Trade {
        /// The small variant that runs in the test suite.
        #[arg(long)]
        quick: bool,
        /// Output directory (default: out/trade or out/trade-quick).
        #[arg(long)]
        out: Option<PathBuf>,
    },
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

fn load(scene: Option<&Path>) -> Result<Scene, ExitCode> {
    let r = match scene {
        Some(p) => Scene::load(p),
        None => Scene::from_toml(Path::new("<embedded>/exp2.toml"), DEFAULT_SCENE),
    };
    r.map_err(|e| {
        eprintln!("error: {e}");
        ExitCode::from(2)
    })
}

fn interrupt_flag() -> Arc<AtomicBool> {
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    // Without a handler (e.g. installed twice) Ctrl-C simply kills the run.
    let _ = ctrlc::set_handler(move || s.store(true, Ordering::Relaxed));
    stop
}

fn run_scene(scene: &Scene, opt: &RunOptions) -> Result<run::RunSummary, ExitCode> {
    let stop = interrupt_flag();
    match run::run(scene, opt, &stop) {
        Ok(s) => Ok(s),
        Err(e) => {
            eprintln!("error: {e}");
            eprintln!("(outputs in {} are incomplete)", opt.out.display());
            Err(ExitCode::from(2))
        }
    }
}

fn cmd_run(
    scene: Option<PathBuf>,
    out: Option<PathBuf>,
    precision: Option<Precision>,
    until: Option<f64>,
    quiet: bool,
) -> ExitCode {
    let sc = match load(scene.as_deref()) {
        Ok(s) => s,
        Err(c) => return c,
    };
    if scene.is_none() {
        eprintln!("running the default scene: {}", sc.description);
    }
    let opt = RunOptions {
        out: out.unwrap_or_else(|| run::default_out(&sc)),
        precision,
        until,
        quiet,
    };
    match run_scene(&sc, &opt) {
        Ok(s) => {
            println!(
                "{}: {} steps to t = {} s in {:.2} s wall (fluid {:.2} s, particles {:.2} s = DEM {:.2} s + coupling {:.2} s, output {:.2} s); digest {:016x}",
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
            );
            if s.complete {
                println!("results in {}", s.out.display());
                ExitCode::SUCCESS
            } else {
                println!(
                    "interrupted: partial results in {} (marked INCOMPLETE)",
                    s.out.display()
                );
                ExitCode::from(130)
            }
        }
        Err(c) => c,
    }
}

/// Loads `scene` and runs it quietly into a temporary directory (for check and bless).
fn run_to_temp(scene: &Path, precision: Option<Precision>) -> Result<(Scene, PathBuf), ExitCode> {
    let sc = load(Some(scene))?;
    let out = std::env::temp_dir().join(format!("debrisflow-{}-{}", sc.name, std::process::id()));
    let opt = RunOptions {
        out: out.clone(),
        precision,
        until: None,
        quiet: true,
    };
    run_scene(&sc, &opt)?;
    Ok((sc, out))
}

fn cmd_check(
    scene: PathBuf,
    golden_dir: PathBuf,
    tol: Tolerance,
    precision: Option<Precision>,
) -> ExitCode {
    let (sc, out) = match run_to_temp(&scene, precision) {
        Ok(r) => r,
        Err(c) => return c,
    };
    let mut mismatches = Vec::new();
    for name in GOLDEN_FILES {
        let g = golden_dir.join(name);
        if !g.is_file() {
            eprintln!(
                "error: golden file {} is missing (run `debrisflow bless`)",
                g.display()
            );
            return ExitCode::from(2);
        }
        match golden::compare_csv(&g, &out.join(name), tol, 20) {
            Ok(m) => mismatches.extend(
                m.into_iter()
                    .filter(|m| m.column.as_deref() != Some("wall_time_s")),
            ),
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::from(2);
            }
        }
    }
    let _ = std::fs::remove_dir_all(&out);
    if mismatches.is_empty() {
        println!(
            "{}: all {} golden files match ({})",
            sc.name,
            GOLDEN_FILES.len(),
            if tol.is_exact() {
                "bit-exact"
            } else {
                "within tolerance"
            }
        );
        ExitCode::SUCCESS
    } else {
        for m in &mismatches {
            println!("{m}");
        }
        println!("{}: {} mismatches", sc.name, mismatches.len());
        ExitCode::from(1)
    }
}

fn cmd_bless(scene: PathBuf, golden_dir: PathBuf, precision: Option<Precision>) -> ExitCode {
    let (sc, out) = match run_to_temp(&scene, precision) {
        Ok(r) => r,
        Err(c) => return c,
    };
    if let Err(e) = std::fs::create_dir_all(&golden_dir) {
        eprintln!("error: {}: {e}", golden_dir.display());
        return ExitCode::from(2);
    }
    for name in GOLDEN_FILES {
        if let Err(e) = std::fs::copy(out.join(name), golden_dir.join(name)) {
            eprintln!("error: writing {}: {e}", golden_dir.join(name).display());
            return ExitCode::from(2);
        }
    }
    let _ = std::fs::remove_dir_all(&out);
    println!(
        "{}: wrote {} golden files to {}",
        sc.name,
        GOLDEN_FILES.len(),
        golden_dir.display()
    );
    ExitCode::SUCCESS
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        None => cmd_run(None, None, None, None, false),
        Some(Command::Run {
            scene,
            out,
            precision,
            until,
            quiet,
        }) => cmd_run(scene, out, precision, until, quiet),
        Some(Command::Check {
            scene,
            golden,
            rtol,
            atol,
            precision,
        }) => cmd_check(scene, golden, Tolerance { rtol, atol }, precision),
        Some(Command::Bless {
            scene,
            golden,
            precision,
        }) => cmd_bless(scene, golden, precision),
        Some(Command::Export {
            scene,
            out,
            precision,
        }) => debrisflow::export::cli(&scene, &out, precision),
        Some(Command::Trade { quick, out }) => debrisflow::trade::main(quick, out),
        Some(Command::Gauges {
            run_dir,
            measured,
            gauges,
            arrival_rise,
        }) => debrisflow::gauges::cli(&run_dir, &measured, &gauges, arrival_rise),
        Some(Command::Info { scene }) => {
            print!("{}", debrisflow::info::kernel_info());
            if let Some(p) = scene {
                let sc = match load(Some(&p)) {
                    Ok(s) => s,
                    Err(c) => return c,
                };
                print!("{}", debrisflow::info::scene_info(&sc));
            }
            ExitCode::SUCCESS
        }
    }
}
