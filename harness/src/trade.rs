//! `debrisflow trade [--quick] [--out DIR]`: the accuracy–cost trade study (issue 7).
//!
//! Sweeps (not the full Cartesian product, see `docs/trade.md`):
//! - **precision × mesh** (f64, f32, fast32 × three or more resolutions) on every case;
//! - **Courant number** (0.3 up to and past the stability limit; past it the kernel refuses
//!   the parameters, the point is listed as failed with that message), f64, one mesh;
//! - **lumping e** (0.8, 0.9, 1.0), f64, one mesh;
//! - **DEM sub-step factor** (Δt_DEM = factor × t_c) on the DEM cases and Exp 2.
//!
//! Cases and norms:
//! - `ritter`, `stoker`, `thacker`: relative L1 of the depth against the exact solution,
//!   Σ M_L |H − H_ex| / Σ M_L H_ex (the fluid tests' norm);
//! - `bingham`: the same norm against the arrested deposit √(2k(x_f − x)) after 8 s;
//! - `dem-impact`: two spheres head-on (Chung & Ooi test 1, linear spring, e = 0.5):
//!   |e_measured/e − 1| (normal rebound ratio);
//! - `dem-incline`: a sphere sliding on a triangulated 38.7° incline: |a/a_exact − 1|;
//! - `exp2`: the paper's Experiment 2 (`fixtures/io/exp2.toml`), shortened, against an f64
//!   fine-mesh reference run: relative L1 of the depth sampled at the reference nodes
//!   (`error`), the front position (largest x with H > 1 mm) error in m, and the mean
//!   particle-centre distance in m.
//!
//! Cost: wall time of the time loop (mesh and buffers excluded for the small cases; the
//! whole `run::run` for Exp 2), steps (fluid steps, or DEM sub-steps for the DEM cases),
//! and, in the full study where `valgrind` is installed, the callgrind instruction count
//! of a few points (the process runs itself with `DEBRISFLOW_TRADE_POINT=<index>`).
//!
//! The exact solutions, meshes and DEM terrains are the test suite's own
//! (`tests/support/{exact,grid,dem_scenes}.rs`, included by path, not moved).

// Node arrays of the mesh and the fluid are indexed by the same node number.
#![allow(clippy::needless_range_loop)]

#[allow(dead_code)]
#[path = "../../tests/support/dem_scenes.rs"]
mod dem_scenes;
#[allow(dead_code)]
#[path = "../../tests/support/exact.rs"]
mod exact;
#[allow(dead_code)]
#[path = "../../tests/support/grid.rs"]
mod grid;

use crate::output::csvfmt::{Cell, CsvTable};
use crate::output::png::{line_plot, Series};
use crate::run::{self, RunOptions};
use crate::scene::{Precision, Scene};
use debrisflow_kernel::dem::{Dem, DemLayout, DemParams, NewParticle, Stiffness};
use debrisflow_kernel::fluid::{Fluid, FluidParams, Forcing};
use debrisflow_kernel::mesh::Mesh;
use debrisflow_kernel::real::Fast32;
use debrisflow_kernel::rheology::Rheology;
use debrisflow_kernel::Real;
use dem_scenes::{DemBuffers, FlatPlane, InclinedPlane, UniformFlow};
use grid::{rect, Diagonal, Grid};
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

const G: f64 = 9.81;

/// One point of the study.
#[derive(Clone, Debug)]
pub struct Point {
    /// Case name (`ritter`, `stoker`, `thacker`, `bingham`, `dem-impact`, `dem-incline`,
    /// `exp2`).
    pub case: &'static str,
    /// Which sweep it belongs to (`precision-mesh`, `courant`, `lumping`, `substep`).
    pub sweep: &'static str,
    /// Scalar backend.
    pub precision: Precision,
    /// Resolution label (`nx=200`, `N=50`, `h=0.02`) and its number (cells along x, or
    /// 1/h for Exp 2).
    pub mesh: String,
    /// Resolution as a number (larger = finer).
    pub resolution: f64,
    /// Courant number.
    pub courant: f64,
    /// Lumping e.
    pub lumping: f64,
    /// DEM sub-step factor Δt/t_c (NaN where there are no particles).
    pub substep: f64,
    /// The norm of `error`.
    pub norm: &'static str,
    /// Error in that norm (NaN when the run failed).
    pub error: f64,
    /// Exp 2 only: front-position error, m.
    pub front_err_m: f64,
    /// Exp 2 only: mean particle-centre distance to the reference, m.
    pub particle_err_m: f64,
    /// `ok`, or the error that stopped the run.
    pub status: String,
    /// Wall time, s.
    pub wall_s: f64,
    /// Fluid steps (DEM sub-steps for the DEM cases).
    pub steps: u64,
    /// Callgrind instruction count, when measured.
    pub instructions: Option<u64>,
    /// On the Pareto front of its case (error against wall time).
    pub pareto: bool,
}

impl Point {
    /// Whether the run completed.
    pub fn ok(&self) -> bool {
        self.status.starts_with("ok") && self.error.is_finite()
    }
}

/// Outcome of one run of a small case.
struct Outcome {
    error: f64,
    steps: u64,
    wall_s: f64,
    status: String,
}

impl Outcome {
    fn failed(msg: String, steps: u64, wall_s: f64) -> Self {
        Outcome {
            error: f64::NAN,
            steps,
            wall_s,
            status: msg,
        }
    }
}

macro_rules! by_prec {
    ($p:expr, $f:ident ( $($a:expr),* )) => {
        match $p {
            Precision::F64 => $f::<f64>($($a),*),
            Precision::F32 => $f::<f32>($($a),*),
            Precision::Fast32 => $f::<Fast32>($($a),*),
        }
    };
}

// ---------------------------------------------------------------- fluid cases

fn with_fluid<R: Real, T>(
    grid: &Grid,
    zb: &[f64],
    params: FluidParams<R>,
    f: impl FnOnce(&mut Fluid<'_, R>) -> T,
) -> Result<T, String> {
    let (x, y) = grid.coords::<R>();
    let z: Vec<R> = zb.iter().map(|&v| R::from_f64(v)).collect();
    let ml = Mesh::<R>::storage_len(grid.nodes(), grid.elems());
    let mut mr = vec![R::ZERO; ml.reals];
    let mut mu = vec![0u32; ml.indices];
    let mesh = Mesh::new_checked(&x, &y, &z, &grid.tri, &grid.tags, &mut mr, &mut mu)
        .map_err(|e| e.to_string())?;
    let fl = Fluid::<R>::storage_len(grid.nodes(), grid.elems());
    let mut fr = vec![R::ZERO; fl.reals];
    let mut fu = vec![0u32; fl.indices];
    let mut fluid = Fluid::new(&mesh, params, &mut fr, &mut fu).map_err(|e| e.to_string())?;
    Ok(f(&mut fluid))
}

/// Adaptive steps from `t` to `t_end`; (t reached, steps) or the kernel's error. A depth
/// that is negative or non-finite after a step is reported as a failure too.
fn run_to<R: Real>(fl: &mut Fluid<'_, R>, mut t: f64, t_end: f64) -> Result<(f64, u64), String> {
    let forcing = Forcing::<R>::default();
    let tol = (64.0 * R::EPSILON.to_f64()).max(1e-12) * t_end.abs().max(1.0);
    let mut n = 0u64;
    while t < t_end - tol {
        let l = fl
            .advance(R::from_f64(t), R::from_f64(t_end), &forcing)
            .map_err(|e| e.to_string())?;
        t += l.dt_s;
        n += 1;
        if !(l.min_depth_m >= 0.0) || !l.volume_m3.is_finite() {
            return Err(format!(
                "bad state after step {n} (min depth {})",
                l.min_depth_m
            ));
        }
        if n > 5_000_000 {
            return Err("more than 5e6 steps".into());
        }
    }
    Ok((t, n))
}

fn rel_l1<R: Real>(fl: &Fluid<'_, R>, exact: impl Fn(f64, f64) -> f64) -> f64 {
    let m = fl.mesh();
    let (x, y, ml, h) = (m.x(), m.y(), m.lumped_area(), fl.depth());
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..h.len() {
        let he = exact(x[i].to_f64(), y[i].to_f64());
        num += ml[i].to_f64() * (h[i].to_f64() - he).abs();
        den += ml[i].to_f64() * he;
    }
    num / den
}

fn params<R: Real>(h_min: f64, cr: f64, e: f64) -> FluidParams<R> {
    FluidParams {
        h_min: R::from_f64(h_min),
        courant: R::from_f64(cr),
        lumping: R::from_f64(e),
        ..FluidParams::default()
    }
}

/// Drives a fluid case: initial state, run to `t_end`, error from the final state.
fn fluid_case<R: Real>(
    g: &Grid,
    zb: &[f64],
    p: FluidParams<R>,
    init: impl Fn(usize) -> (f64, f64, f64),
    t_end: f64,
    err: impl Fn(&Fluid<'_, R>, f64) -> f64,
) -> Outcome {
    let r = with_fluid(g, zb, p, |fl| {
        let (h, qx, qy) = fl.state_mut();
        for i in 0..h.len() {
            let (a, b, c) = init(i);
            h[i] = R::from_f64(a);
            qx[i] = R::from_f64(b);
            qy[i] = R::from_f64(c);
        }
        let w = Instant::now();
        let r = run_to(fl, 0.0, t_end);
        let wall = w.elapsed().as_secs_f64();
        match r {
            Ok((t, n)) => Outcome {
                error: err(fl, t),
                steps: n,
                wall_s: wall,
                status: "ok".into(),
            },
            Err(m) => Outcome::failed(m, 0, wall),
        }
    });
    r.unwrap_or_else(|m| Outcome::failed(m, 0, 0.0))
}

fn strip(nx: usize, lx: f64, diag: Diagonal) -> Grid {
    rect([0.0, lx, 0.0, lx * 4.0 / nx as f64], nx, 4, diag, [0; 4])
}

fn ritter<R: Real>(nx: usize, cr: f64, e: f64) -> Outcome {
    let g = strip(nx, 1.0, Diagonal::Slash);
    let zb = vec![0.0; g.nodes()];
    let xs = g.x.clone();
    fluid_case::<R>(
        &g,
        &zb,
        params(1e-3, cr, e),
        |i| (if xs[i] <= 0.5 { 1.0 } else { 0.0 }, 0.0, 0.0),
        0.05,
        |fl, t| rel_l1(fl, |x, _| exact::ritter(x, t, 1.0, 0.5, G).0),
    )
}

fn stoker<R: Real>(nx: usize, cr: f64, e: f64) -> Outcome {
    let g = strip(nx, 1.0, Diagonal::Slash);
    let zb = vec![0.0; g.nodes()];
    let xs = g.x.clone();
    fluid_case::<R>(
        &g,
        &zb,
        params(1e-3, cr, e),
        |i| (if xs[i] <= 0.5 { 1.0 } else { 0.1 }, 0.0, 0.0),
        0.1,
        |fl, t| {
            rel_l1(fl, |x, _| {
                exact::stoker(x, t, 1.0, 0.1, 0.5, G, exact::StokerSystem::ShallowWater).0
            })
        },
    )
}

fn thacker<R: Real>(n: usize, cr: f64, e: f64) -> Outcome {
    let (a, h0, sigma) = (1.0, 0.1, 0.5);
    let period = 2.0 * PI / exact::thacker_omega(a, h0, G);
    let g = rect([-2.0, 2.0, -2.0, 2.0], n, n, Diagonal::Slash, [0; 4]);
    let zb: Vec<f64> = (0..g.nodes())
        .map(|i| exact::thacker_bed(g.x[i], g.y[i], a, h0))
        .collect();
    let (xs, ys) = (g.x.clone(), g.y.clone());
    fluid_case::<R>(
        &g,
        &zb,
        params(1e-4, cr, e),
        |i| {
            let (h, u, v) = exact::thacker(xs[i], ys[i], 0.0, a, h0, sigma, G);
            (h, h * u, h * v)
        },
        period,
        |fl, t| rel_l1(fl, |x, y| exact::thacker(x, y, t, a, h0, sigma, G).0),
    )
}

/// The 1D prototype's slump: a 0.1 m × 0.2 m lock of Bingham mud (k = τy/(ρg) = 5 mm)
/// against the left wall of a flat strip, 8 s, against √(2k(x_f − x)).
fn bingham<R: Real>(nx: usize, cr: f64, e: f64) -> Outcome {
    let (rho, k, nu) = (1410.0, 0.005, 0.01);
    let xf = (3.0 * 0.1 * 0.2 / (2.0 * (2.0 * k).sqrt())).powf(2.0 / 3.0);
    let g = strip(nx, 0.6, Diagonal::Alternating);
    let zb = vec![0.0; g.nodes()];
    let mut p = params::<R>(1e-4, cr, e);
    p.rheology = Some(Rheology::bingham(
        R::from_f64(rho),
        R::from_f64(nu * rho),
        R::from_f64(k * rho * G),
        R::ZERO,
    ));
    let xs = g.x.clone();
    fluid_case::<R>(
        &g,
        &zb,
        p,
        |i| (if xs[i] <= 0.2 { 0.1 } else { 0.0 }, 0.0, 0.0),
        8.0,
        |fl, _| rel_l1(fl, |x, _| exact::bingham_flat(x, xf, k)),
    )
}

// ---------------------------------------------------------------- DEM cases

/// Chung & Ooi test 1 (glass, R = 10 mm, ±10 m/s) with the linear spring of the same
/// maximum overlap, K_N = 3.12e7 N/m, e = 0.5, no gravity.
fn dem_impact<R: Real>(factor: f64) -> Outcome {
    let (r, rho, v, e, k) = (0.01, 2800.0, 10.0, 0.5, 3.12e7);
    let m = rho * 4.0 / 3.0 * PI * r * r * r;
    let m_star = m / 2.0;
    let ln_e: f64 = f64::ln(e);
    let zeta = -ln_e / (PI * PI + ln_e * ln_e).sqrt();
    let tc = PI / ((k / m_star).sqrt() * (1.0 - zeta * zeta).sqrt());
    let f = R::from_f64;
    let mut p = DemParams::new(Stiffness::Constant { k_n: f(k) }, f(e));
    p.gravity = R::ZERO;
    p.steps_per_contact = f(1.0 / factor);
    let mut buf = DemBuffers::<R, 16>::new(DemLayout::new(2, 64));
    let mut dem: Dem<'_, R, 16> = match buf.dem(p) {
        Ok(d) => d,
        Err(e) => return Outcome::failed(e.to_string(), 0, 0.0),
    };
    let plane = FlatPlane::<R>::new(-100.0, 1e3);
    let dry = UniformFlow::<R>::dry();
    let gap0 = 0.2 * v * tc;
    for (x, vx) in [(-(r + gap0 / 2.0), v), (r + gap0 / 2.0, -v)] {
        if let Err(e) = dem.insert(
            &plane,
            NewParticle {
                position: [f(x), R::ZERO, R::ZERO],
                velocity: [f(vx), R::ZERO, R::ZERO],
                radius: f(r),
                density: f(rho),
                element_hint: 0,
            },
        ) {
            return Outcome::failed(e.to_string(), 0, 0.0);
        }
    }
    // One host step of 3 t_c holds the whole contact (it starts after 0.1 t_c), so the
    // sub-step is the factor's own.
    let w = Instant::now();
    let sub = match dem.advance(&plane, &dry, R::ZERO, f(3.0 * tc)) {
        Ok(rep) => rep.substeps as u64,
        Err(e) => return Outcome::failed(e.to_string(), 0, w.elapsed().as_secs_f64()),
    };
    let wall = w.elapsed().as_secs_f64();
    let vrel = dem.velocity(1).unwrap_or([R::ZERO; 3])[0].to_f64()
        - dem.velocity(0).unwrap_or([R::ZERO; 3])[0].to_f64();
    let ratio = vrel / (2.0 * v);
    Outcome {
        error: (ratio / e - 1.0).abs(),
        steps: sub,
        wall_s: wall,
        status: "ok".into(),
    }
}

/// A marble (R = 12.5 mm, K_N = 1e6 N/m, μ = 0.4) sliding down tan θ = 2μ on
/// 2 × 20 × 20 triangles; mean acceleration over t = 0.2 … 0.9 s against g(sin θ − μ cos θ).
fn dem_incline<R: Real>(factor: f64) -> Outcome {
    let (r, rho, k, mu) = (0.0125, 2500.0, 1e6, 0.4);
    let theta = (2.0f64 * mu).atan();
    let a_exact = G * (theta.sin() - mu * theta.cos());
    let f = R::from_f64;
    let mut p = DemParams::new(Stiffness::Constant { k_n: f(k) }, f(0.5));
    p.mu_bed = f(mu);
    p.steps_per_contact = f(1.0 / factor);
    let mut buf = DemBuffers::<R, 16>::new(DemLayout::new(1, 16));
    let mut dem: Dem<'_, R, 16> = match buf.dem(p) {
        Ok(d) => d,
        Err(e) => return Outcome::failed(e.to_string(), 0, 0.0),
    };
    let plane = InclinedPlane::<R>::new(theta, 1.0, 20);
    let dry = UniformFlow::<R>::dry();
    let m = rho * 4.0 / 3.0 * PI * r * r * r;
    let delta = m * G * theta.cos() / k;
    let n = [theta.sin(), 0.0, theta.cos()];
    let s = [theta.cos(), 0.0, -theta.sin()];
    let x0 = -0.9;
    let base = [x0, 0.03, -x0 * theta.tan()];
    let p0 = [0, 1, 2].map(|i| base[i] + n[i] * (r - delta));
    if let Err(e) = dem.insert(
        &plane,
        NewParticle {
            position: p0.map(f),
            velocity: [R::ZERO; 3],
            radius: f(r),
            density: f(rho),
            element_hint: 0,
        },
    ) {
        return Outcome::failed(e.to_string(), 0, 0.0);
    }
    let dt = 0.01;
    let (mut t, mut sub) = (0.0, 0u64);
    let (mut v02, mut v09) = (f64::NAN, f64::NAN);
    let w = Instant::now();
    for step in 1..=90 {
        match dem.advance(&plane, &dry, f(t), f(dt)) {
            Ok(rep) => sub += rep.substeps as u64,
            Err(e) => return Outcome::failed(e.to_string(), sub, w.elapsed().as_secs_f64()),
        }
        t += dt;
        let v = dem.velocity(0).unwrap_or([R::ZERO; 3]);
        let vs: f64 = (0..3).map(|i| v[i].to_f64() * s[i]).sum();
        if step == 20 {
            v02 = vs;
        }
        if step == 90 {
            v09 = vs;
        }
    }
    let a = (v09 - v02) / 0.7;
    Outcome {
        error: (a / a_exact - 1.0).abs(),
        steps: sub,
        wall_s: w.elapsed().as_secs_f64(),
        status: "ok".into(),
    }
}

// ---------------------------------------------------------------- Experiment 2

/// Exp 2 with flume cell size `h` (m), resolved from `fixtures/io/exp2.toml` (embedded).
fn exp2_scene(h: f64, end: f64) -> Result<Scene, String> {
    let text = crate::scene::DEFAULT_SCENE_TOML;
    if !text.contains("\nh = 0.03\n") {
        return Err("exp2.toml no longer has `h = 0.03` under [mesh.flume]".into());
    }
    let text = text.replace("\nh = 0.03\n", &format!("\nh = {h}\n"));
    let mut sc =
        Scene::from_toml(Path::new("<embedded>/exp2.toml"), &text).map_err(|e| e.to_string())?;
    sc.run.end_time = end;
    sc.run.output_interval = end;
    sc.output.vtk = false;
    sc.output.png = false;
    sc.output.asc = false;
    Ok(sc)
}

/// Final state of an Exp 2 run.
#[derive(Clone, Debug)]
struct Exp2State {
    x: Vec<f64>,
    y: Vec<f64>,
    h: Vec<f64>,
    particles: Vec<[f64; 3]>,
    steps: u64,
    wall_s: f64,
    split: [f64; 4],
    retries: u32,
}

fn read_csv(path: &Path) -> Result<Vec<Vec<String>>, String> {
    let s = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(s.lines()
        .skip(1)
        .map(|l| l.split(',').map(|c| c.to_string()).collect())
        .collect())
}

fn num(s: &str) -> f64 {
    s.trim().parse().unwrap_or(f64::NAN)
}

/// Runs Exp 2. Work-around for a harness bug (`run.rs`: its end-of-run tolerance
/// `1e-9 t_end` is below f32 resolution, so an f32 run whose accumulated time lands
/// within an f32 ulp of the end asks the kernel for a step with `t_end == t` and fails
/// with "expected t_end > t"): on that error the run is repeated with the end time
/// moved by 1e-6 relative (at most 3 times); `retries` counts them.
fn exp2_run(sc: &Scene, prec: Precision, dir: &Path) -> Result<Exp2State, String> {
    let mut last = String::new();
    for k in 0..4 {
        let mut sc = sc.clone();
        sc.run.end_time *= 1.0 + 1e-6 * k as f64;
        sc.run.output_interval = sc.run.end_time;
        let opt = RunOptions {
            out: dir.to_path_buf(),
            precision: Some(prec),
            until: None,
            quiet: true,
        };
        match run::run(&sc, &opt, &AtomicBool::new(false)) {
            Ok(s) => return exp2_read(dir, s, k),
            Err(e) => {
                last = e.to_string();
                if !last.contains("t_end > t") {
                    break;
                }
            }
        }
    }
    let _ = std::fs::remove_dir_all(dir);
    Err(last)
}

fn exp2_read(dir: &Path, s: run::RunSummary, retries: u32) -> Result<Exp2State, String> {
    let nodes = read_csv(&dir.join("nodes.csv"))?;
    let parts = read_csv(&dir.join("particles.csv"))?;
    let _ = std::fs::remove_dir_all(dir);
    Ok(Exp2State {
        x: nodes.iter().map(|r| num(&r[1])).collect(),
        y: nodes.iter().map(|r| num(&r[2])).collect(),
        h: nodes.iter().map(|r| num(&r[4])).collect(),
        particles: parts
            .iter()
            .map(|r| [num(&r[1]), num(&r[2]), num(&r[3])])
            .collect(),
        steps: s.steps as u64,
        wall_s: s.wall_s,
        split: s.split_s,
        retries,
    })
}

/// Point location in a triangle mesh through a uniform bucket grid.
struct Locator<'a> {
    x: &'a [f64],
    y: &'a [f64],
    tri: &'a [[u32; 3]],
    x0: f64,
    y0: f64,
    cell: f64,
    nx: usize,
    ny: usize,
    buckets: Vec<Vec<u32>>,
}

impl<'a> Locator<'a> {
    fn new(x: &'a [f64], y: &'a [f64], tri: &'a [[u32; 3]]) -> Self {
        let fold = |v: &[f64], f: fn(f64, f64) -> f64, i: f64| v.iter().copied().fold(i, f);
        let (x0, x1) = (
            fold(x, f64::min, f64::INFINITY),
            fold(x, f64::max, -f64::INFINITY),
        );
        let (y0, y1) = (
            fold(y, f64::min, f64::INFINITY),
            fold(y, f64::max, -f64::INFINITY),
        );
        let cell = ((x1 - x0) * (y1 - y0) / tri.len().max(1) as f64).sqrt() * 2.0;
        let nx = ((x1 - x0) / cell).ceil() as usize + 1;
        let ny = ((y1 - y0) / cell).ceil() as usize + 1;
        let mut buckets = vec![Vec::new(); nx * ny];
        for (t, n) in tri.iter().enumerate() {
            let xs = n.map(|k| x[k as usize]);
            let ys = n.map(|k| y[k as usize]);
            let i0 = ((xs.iter().copied().fold(f64::INFINITY, f64::min) - x0) / cell) as usize;
            let i1 = ((xs.iter().copied().fold(-f64::INFINITY, f64::max) - x0) / cell) as usize;
            let j0 = ((ys.iter().copied().fold(f64::INFINITY, f64::min) - y0) / cell) as usize;
            let j1 = ((ys.iter().copied().fold(-f64::INFINITY, f64::max) - y0) / cell) as usize;
            for i in i0..=i1.min(nx - 1) {
                for j in j0..=j1.min(ny - 1) {
                    buckets[i * ny + j].push(t as u32);
                }
            }
        }
        Locator {
            x,
            y,
            tri,
            x0,
            y0,
            cell,
            nx,
            ny,
            buckets,
        }
    }

    /// Linear interpolation of `field` at (px, py); None outside the mesh.
    fn interpolate(&self, field: &[f64], px: f64, py: f64) -> Option<f64> {
        let i = ((px - self.x0) / self.cell).floor();
        let j = ((py - self.y0) / self.cell).floor();
        if i < 0.0 || j < 0.0 || i as usize >= self.nx || j as usize >= self.ny {
            return None;
        }
        for &t in &self.buckets[i as usize * self.ny + j as usize] {
            let [a, b, c] = self.tri[t as usize].map(|k| k as usize);
            let (xa, ya, xb, yb, xc, yc) = (
                self.x[a], self.y[a], self.x[b], self.y[b], self.x[c], self.y[c],
            );
            let det = (yb - yc) * (xa - xc) + (xc - xb) * (ya - yc);
            let wa = ((yb - yc) * (px - xc) + (xc - xb) * (py - yc)) / det;
            let wb = ((yc - ya) * (px - xc) + (xa - xc) * (py - yc)) / det;
            let wc = 1.0 - wa - wb;
            let tol = -1e-9;
            if wa >= tol && wb >= tol && wc >= tol {
                return Some(wa * field[a] + wb * field[b] + wc * field[c]);
            }
        }
        None
    }
}

fn front_x(s: &Exp2State) -> f64 {
    (0..s.h.len())
        .filter(|&i| s.h[i] > 1e-3)
        .map(|i| s.x[i])
        .fold(f64::NEG_INFINITY, f64::max)
}

/// (depth L1 at the reference nodes, front error m, mean particle distance m).
fn exp2_errors(
    run: &Exp2State,
    sc: &Scene,
    reference: &Exp2State,
    ref_areas: &[f64],
) -> (f64, f64, f64) {
    let loc = Locator::new(&sc.mesh.x, &sc.mesh.y, &sc.mesh.triangles);
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..reference.h.len() {
        let hr = reference.h[i];
        let hc = loc
            .interpolate(&run.h, reference.x[i], reference.y[i])
            .unwrap_or(0.0);
        num += ref_areas[i] * (hc - hr).abs();
        den += ref_areas[i] * hr;
    }
    let front = (front_x(run) - front_x(reference)).abs();
    let np = run.particles.len().min(reference.particles.len()).max(1);
    let pd: f64 = run
        .particles
        .iter()
        .zip(&reference.particles)
        .map(|(a, b)| {
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        })
        .sum::<f64>()
        / np as f64;
    (num / den, front, pd)
}

fn lumped_areas(sc: &Scene) -> Vec<f64> {
    let m = &sc.mesh;
    let mut a = vec![0.0; m.x.len()];
    for t in &m.triangles {
        let [p, q, r] = t.map(|k| k as usize);
        let ar = 0.5
            * ((m.x[q] - m.x[p]) * (m.y[r] - m.y[p]) - (m.x[r] - m.x[p]) * (m.y[q] - m.y[p])).abs();
        for k in [p, q, r] {
            a[k] += ar / 3.0;
        }
    }
    a
}

// ---------------------------------------------------------------- the study

/// Settings of the study.
#[derive(Clone, Debug)]
pub struct Plan {
    /// Quick variant (test suite).
    pub quick: bool,
    /// Scratch directory for the Exp 2 runs.
    pub scratch: PathBuf,
}

/// What the study measured, plus the Exp 2 time splits.
#[derive(Clone, Debug)]
pub struct Study {
    /// Every point.
    pub points: Vec<Point>,
    /// Exp 2 reference run: (cell size m, steps, wall s, [fluid, particles, output] s).
    pub exp2_reference: RefRun,
}

#[derive(Clone, Copy)]
enum Case {
    Fluid(&'static str, fn(Precision, usize, f64, f64) -> Outcome),
    Dem(&'static str, fn(Precision, f64) -> Outcome),
}

fn ritter_p(p: Precision, n: usize, cr: f64, e: f64) -> Outcome {
    by_prec!(p, ritter(n, cr, e))
}
fn stoker_p(p: Precision, n: usize, cr: f64, e: f64) -> Outcome {
    by_prec!(p, stoker(n, cr, e))
}
fn thacker_p(p: Precision, n: usize, cr: f64, e: f64) -> Outcome {
    by_prec!(p, thacker(n, cr, e))
}
fn bingham_p(p: Precision, n: usize, cr: f64, e: f64) -> Outcome {
    by_prec!(p, bingham(n, cr, e))
}
fn impact_p(p: Precision, f: f64) -> Outcome {
    by_prec!(p, dem_impact(f))
}
fn incline_p(p: Precision, f: f64) -> Outcome {
    by_prec!(p, dem_incline(f))
}

const PRECISIONS: [Precision; 3] = [Precision::F64, Precision::F32, Precision::Fast32];

/// One small-case job of the plan (everything except Exp 2).
#[derive(Clone, Copy)]
struct Job {
    case: Case,
    sweep: &'static str,
    precision: Precision,
    n: usize,
    courant: f64,
    lumping: f64,
    substep: f64,
}

fn jobs(quick: bool) -> Vec<Job> {
    let mut v = Vec::new();
    let fluid: [(Case, [usize; 3], usize); 4] = if quick {
        [
            (Case::Fluid("ritter", ritter_p), [50, 100, 200], 100),
            (Case::Fluid("stoker", stoker_p), [50, 100, 200], 100),
            (Case::Fluid("thacker", thacker_p), [16, 24, 32], 24),
            (Case::Fluid("bingham", bingham_p), [16, 32, 64], 32),
        ]
    } else {
        [
            (Case::Fluid("ritter", ritter_p), [100, 200, 400], 200),
            (Case::Fluid("stoker", stoker_p), [200, 400, 800], 400),
            (Case::Fluid("thacker", thacker_p), [25, 50, 100], 50),
            (Case::Fluid("bingham", bingham_p), [50, 100, 200], 100),
        ]
    };
    let courants: &[f64] = if quick {
        // 2.85 is the kernel's limit (`COURANT_MAX`); 3.0 is refused by the kernel's
        // parameter check and is kept to show that in the table.
        &[0.3, 0.5, 1.0, 1.5, 2.85, 3.0]
    } else {
        &[
            0.3, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5, 2.85, 3.0, 4.0, 6.0, 10.0,
        ]
    };
    for (case, levels, base) in fluid {
        for p in PRECISIONS {
            for n in levels {
                v.push(Job {
                    case,
                    sweep: "precision-mesh",
                    precision: p,
                    n,
                    courant: 0.5,
                    lumping: 0.8,
                    substep: f64::NAN,
                });
            }
        }
        if let Case::Fluid("bingham", _) = case {
            if quick {
                continue;
            }
        }
        for &cr in courants {
            v.push(Job {
                case,
                sweep: "courant",
                precision: Precision::F64,
                n: base,
                courant: cr,
                lumping: 0.8,
                substep: f64::NAN,
            });
        }
        for e in [0.8, 0.9, 1.0] {
            v.push(Job {
                case,
                sweep: "lumping",
                precision: Precision::F64,
                n: base,
                courant: 0.5,
                lumping: e,
                substep: f64::NAN,
            });
        }
    }
    let factors: &[f64] = if quick {
        &[0.05, 0.2]
    } else {
        &[0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5]
    };
    for case in [
        Case::Dem("dem-impact", impact_p),
        Case::Dem("dem-incline", incline_p),
    ] {
        for p in PRECISIONS {
            for &f in factors {
                v.push(Job {
                    case,
                    sweep: "substep",
                    precision: p,
                    n: 0,
                    courant: f64::NAN,
                    lumping: f64::NAN,
                    substep: f,
                });
            }
        }
    }
    v
}

fn run_job(j: &Job) -> Point {
    let (name, out, mesh, res) = match j.case {
        Case::Fluid(name, f) => {
            let lbl = if name == "thacker" { "N" } else { "nx" };
            (
                name,
                f(j.precision, j.n, j.courant, j.lumping),
                format!("{lbl}={}", j.n),
                j.n as f64,
            )
        }
        Case::Dem(name, f) => (name, f(j.precision, j.substep), "-".to_string(), f64::NAN),
    };
    let norm = match name {
        "dem-impact" => "|e'/e-1|",
        "dem-incline" => "|a/a_exact-1|",
        "bingham" => "rel L1 of H vs sqrt deposit",
        _ => "rel L1 of H vs exact",
    };
    Point {
        case: name,
        sweep: j.sweep,
        precision: j.precision,
        mesh,
        resolution: res,
        courant: j.courant,
        lumping: j.lumping,
        substep: j.substep,
        norm,
        error: out.error,
        front_err_m: f64::NAN,
        particle_err_m: f64::NAN,
        status: out.status,
        wall_s: out.wall_s,
        steps: out.steps,
        instructions: None,
        pareto: false,
    }
}

/// Exp 2 settings of the plan: (levels h m, reference h, end time s).
fn exp2_plan(quick: bool) -> (Vec<f64>, f64, f64) {
    if quick {
        (vec![0.04, 0.03], 0.02, 0.3)
    } else {
        (vec![0.03, 0.02, 0.015, 0.01], 0.0075, 0.5)
    }
}

/// The Exp 2 reference run: (cell size m, steps, wall s, [fluid, particles, output] s).
pub type RefRun = (f64, u64, f64, [f64; 4]);

fn exp2_points(plan: &Plan, log: &mut dyn FnMut(&Point)) -> Result<(Vec<Point>, RefRun), String> {
    let (levels, h_ref, end) = exp2_plan(plan.quick);
    let ref_sc = exp2_scene(h_ref, end)?;
    let reference = exp2_run(&ref_sc, Precision::F64, &plan.scratch.join("exp2-ref"))?;
    let areas = lumped_areas(&ref_sc);
    let mut pts = Vec::new();
    let mut k = 0;
    let mut one = |sc: &Scene, prec: Precision, sweep: &'static str, h: f64| -> Point {
        k += 1;
        let dir = plan.scratch.join(format!("exp2-{k}"));
        let d = sc
            .dem
            .as_ref()
            .map(|d| 1.0 / d.steps_per_contact)
            .unwrap_or(f64::NAN);
        let mut p = Point {
            case: "exp2",
            sweep,
            precision: prec,
            mesh: format!("h={h}"),
            resolution: 1.0 / h,
            courant: sc.fluid.courant,
            lumping: sc.fluid.lumping,
            substep: d,
            norm: "rel L1 of H vs f64 fine run",
            error: f64::NAN,
            front_err_m: f64::NAN,
            particle_err_m: f64::NAN,
            status: "ok".into(),
            wall_s: 0.0,
            steps: 0,
            instructions: None,
            pareto: false,
        };
        match exp2_run(sc, prec, &dir) {
            Ok(s) => {
                let (e, fr, pd) = exp2_errors(&s, sc, &reference, &areas);
                p.error = e;
                p.front_err_m = fr;
                p.particle_err_m = pd;
                p.wall_s = s.wall_s;
                p.steps = s.steps;
                if s.retries > 0 {
                    p.status = format!(
                        "ok (end time moved by {}e-6, run.rs f32 end-time bug)",
                        s.retries
                    );
                }
            }
            Err(m) => p.status = m,
        }
        p
    };
    for &h in &levels {
        let sc = exp2_scene(h, end)?;
        for prec in PRECISIONS {
            let p = one(&sc, prec, "precision-mesh", h);
            log(&p);
            pts.push(p);
        }
    }
    let hb = if plan.quick { 0.03 } else { 0.02 };
    let base = exp2_scene(hb, end)?;
    let crs: &[f64] = if plan.quick {
        &[0.3, 1.0]
    } else {
        &[0.3, 0.75, 1.0, 1.5, 2.0]
    };
    for &cr in crs {
        let mut sc = base.clone();
        sc.fluid.courant = cr;
        let p = one(&sc, Precision::F64, "courant", hb);
        log(&p);
        pts.push(p);
    }
    for e in [0.9, 1.0] {
        let mut sc = base.clone();
        sc.fluid.lumping = e;
        let p = one(&sc, Precision::F64, "lumping", hb);
        log(&p);
        pts.push(p);
    }
    let steps_per_tc: &[f64] = if plan.quick {
        &[5.0]
    } else {
        &[3.0, 5.0, 10.0, 50.0, 100.0]
    };
    for &s in steps_per_tc {
        let mut sc = base.clone();
        if let Some(d) = sc.dem.as_mut() {
            d.steps_per_contact = s;
        }
        let p = one(&sc, Precision::F64, "substep", hb);
        log(&p);
        pts.push(p);
    }
    // Combinations of the cheap settings found above (not a sweep: candidates for the
    // recommendations).
    let combos: &[(Precision, f64, f64, f64)] = if plan.quick {
        &[(Precision::F32, 0.03, 0.5, 5.0)]
    } else {
        &[
            (Precision::F32, 0.01, 0.5, 5.0),
            (Precision::F32, 0.015, 0.5, 5.0),
            (Precision::F32, 0.02, 0.5, 5.0),
            (Precision::F32, 0.03, 0.5, 3.0),
            (Precision::F32, 0.03, 1.0, 3.0),
            (Precision::Fast32, 0.03, 1.0, 3.0),
        ]
    };
    for &(prec, h, cr, spt) in combos {
        let mut sc = exp2_scene(h, end)?;
        sc.fluid.courant = cr;
        if let Some(d) = sc.dem.as_mut() {
            d.steps_per_contact = spt;
        }
        let p = one(&sc, prec, "combination", h);
        log(&p);
        pts.push(p);
    }
    Ok((
        pts,
        (h_ref, reference.steps, reference.wall_s, reference.split),
    ))
}

/// Marks each case's Pareto front: the completed points that no other point of the case
/// beats in both wall time and error.
pub fn mark_pareto(points: &mut [Point]) {
    let cases: Vec<&'static str> = {
        let mut c: Vec<_> = points.iter().map(|p| p.case).collect();
        c.dedup();
        c
    };
    for case in cases {
        let mut idx: Vec<usize> = (0..points.len())
            .filter(|&i| points[i].case == case && points[i].ok())
            .collect();
        idx.sort_by(|&a, &b| {
            points[a]
                .wall_s
                .total_cmp(&points[b].wall_s)
                .then(points[a].error.total_cmp(&points[b].error))
        });
        let mut best = f64::INFINITY;
        for i in idx {
            if points[i].error < best {
                best = points[i].error;
                points[i].pareto = true;
            }
        }
    }
}

/// Runs the study (no output files). `log` sees each point as it completes.
pub fn run_study(plan: &Plan, log: &mut dyn FnMut(&Point)) -> Result<Study, String> {
    let mut points = Vec::new();
    for j in jobs(plan.quick) {
        let p = run_job(&j);
        log(&p);
        points.push(p);
    }
    let (e2, reference) = exp2_points(plan, log)?;
    points.extend(e2);
    mark_pareto(&mut points);
    Ok(Study {
        points,
        exp2_reference: reference,
    })
}

fn fmt_g(v: f64) -> String {
    if v.is_nan() {
        "-".into()
    } else {
        format!("{v:.3e}")
    }
}

/// The CSV of the study.
pub fn table(points: &[Point]) -> CsvTable {
    let mut t = CsvTable::new(&[
        "case",
        "sweep",
        "precision",
        "mesh",
        "courant",
        "lumping",
        "substep_factor",
        "norm",
        "error",
        "front_err_m",
        "particle_err_m",
        "wall_s",
        "steps",
        "instructions",
        "pareto",
        "status",
    ]);
    for p in points {
        t.push(vec![
            Cell::from(p.case),
            Cell::from(p.sweep),
            Cell::from(p.precision.name()),
            Cell::from(p.mesh.as_str()),
            Cell::from(p.courant),
            Cell::from(p.lumping),
            Cell::from(p.substep),
            Cell::from(p.norm),
            Cell::from(p.error),
            Cell::from(p.front_err_m),
            Cell::from(p.particle_err_m),
            Cell::from(p.wall_s),
            Cell::from(p.steps as usize),
            Cell::from(p.instructions.map(|v| v.to_string()).unwrap_or_default()),
            Cell::from(if p.pareto { "true" } else { "false" }),
            Cell::from(p.status.as_str()),
        ]);
    }
    t
}

/// Error against cost, log-log, every point as a cross, each case's Pareto front a line.
pub fn plot(points: &[Point]) -> crate::output::png::Canvas {
    let mut series = Vec::new();
    let mut cases: Vec<&'static str> = points.iter().map(|p| p.case).collect();
    cases.dedup();
    let xy = |p: &Point| (p.wall_s.max(1e-6).log10(), p.error.max(1e-12).log10());
    let mut front = Vec::new();
    for case in &cases {
        let mut pts = Vec::new();
        let d = 0.03;
        for p in points.iter().filter(|p| p.case == *case && p.ok()) {
            let (x, y) = xy(p);
            pts.extend([
                (x - d, y),
                (x + d, y),
                (f64::NAN, f64::NAN),
                (x, y - d),
                (x, y + d),
                (f64::NAN, f64::NAN),
            ]);
        }
        series.push(Series {
            label: case.to_string(),
            points: pts,
        });
        let mut f: Vec<(f64, f64)> = points
            .iter()
            .filter(|p| p.case == *case && p.pareto)
            .map(xy)
            .collect();
        f.sort_by(|a, b| a.0.total_cmp(&b.0));
        front.extend(f);
        front.push((f64::NAN, f64::NAN));
    }
    series.push(Series {
        label: "pareto fronts".into(),
        points: front,
    });
    line_plot(&series, "log10 wall time (s)", "log10 error", 1000, 700)
}

/// Recommended settings: (use, point, why).
pub fn recommend(points: &[Point]) -> Vec<(&'static str, Point, String)> {
    let mut out = Vec::new();
    let e2: Vec<&Point> = points
        .iter()
        .filter(|p| p.case == "exp2" && p.ok())
        .collect();
    // Bit-exact validation: f64, the finest Exp 2 level at the default settings.
    if let Some(p) = e2
        .iter()
        .filter(|p| p.precision == Precision::F64 && p.sweep == "precision-mesh")
        .max_by(|a, b| a.resolution.total_cmp(&b.resolution))
    {
        out.push((
            "bit-exact validation",
            (*p).clone(),
            "f64 (the determinism contract is per scalar type; f64 keeps round-off far below the discretisation error), finest mesh, Cr 0.5, e 0.8, default DEM sub-step".to_string(),
        ));
    }
    // Hazard map: cheapest point with depth error ≤ 6 % and front error ≤ 1.5 cm.
    let hazard = e2
        .iter()
        .filter(|p| p.error <= 0.06 && p.front_err_m <= 0.015)
        .min_by(|a, b| a.wall_s.total_cmp(&b.wall_s));
    let least = || e2.iter().min_by(|a, b| a.error.total_cmp(&b.error));
    if let Some(p) = hazard {
        out.push((
            "hazard map",
            (*p).clone(),
            "cheapest Exp 2 point with depth L1 <= 6 % and front error <= 1.5 cm against the fine f64 run".to_string(),
        ));
    } else if let Some(p) = least() {
        out.push((
            "hazard map",
            (*p).clone(),
            "no point met depth L1 <= 6 % and front <= 1.5 cm: the most accurate one".to_string(),
        ));
    }
    let warn = e2
        .iter()
        .filter(|p| p.error <= 0.10)
        .min_by(|a, b| a.wall_s.total_cmp(&b.wall_s));
    if let Some(p) = warn {
        out.push((
            "early-warning forecast",
            (*p).clone(),
            "cheapest Exp 2 point with depth L1 <= 10 % of the fine f64 run".to_string(),
        ));
    } else if let Some(p) = least() {
        out.push((
            "early-warning forecast",
            (*p).clone(),
            "no point met depth L1 <= 10 %: the most accurate one".to_string(),
        ));
    }
    out
}

/// Markdown report of the study (written as `trade.md` next to the CSV).
pub fn report(study: &Study, quick: bool) -> String {
    let pts = &study.points;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Trade study ({})\n",
        if quick { "quick" } else { "full" }
    );
    let _ = writeln!(
        s,
        "Generated by `debrisflow trade{}`.\n",
        if quick { " --quick" } else { "" }
    );
    let _ = writeln!(s, "## Recommended settings\n");
    let _ = writeln!(s, "| use | precision | mesh | Cr | e | DEM Δt/t_c | depth L1 | front err m | particle err m | wall s | steps | why |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (u, p, why) in recommend(pts) {
        let _ = writeln!(
            s,
            "| {u} | {} | {} | {} | {} | {} | {} | {} | {} | {:.3} | {} | {why} |",
            p.precision.name(),
            p.mesh,
            p.courant,
            p.lumping,
            fmt_g(p.substep),
            fmt_g(p.error),
            fmt_g(p.front_err_m),
            fmt_g(p.particle_err_m),
            p.wall_s,
            p.steps
        );
    }
    let (h, st, w, sp) = study.exp2_reference;
    let _ = writeln!(
        s,
        "\nExp 2 reference: f64, h = {h} m, {st} steps, {w:.2} s wall (fluid {:.2} s, DEM {:.2} s, coupling {:.2} s, output {:.2} s).\n",
        sp[0], sp[1], sp[3], sp[2]
    );
    let _ = writeln!(s, "## All points\n");
    let _ = writeln!(s, "| case | sweep | precision | mesh | Cr | e | DEM Δt/t_c | error | front m | particles m | wall s | steps | Ir | pareto | status |");
    let _ = writeln!(
        s,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for p in pts {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.4} | {} | {} | {} | {} |",
            p.case,
            p.sweep,
            p.precision.name(),
            p.mesh,
            fmt_g(p.courant),
            fmt_g(p.lumping),
            fmt_g(p.substep),
            fmt_g(p.error),
            fmt_g(p.front_err_m),
            fmt_g(p.particle_err_m),
            p.wall_s,
            p.steps,
            p.instructions
                .map(|v| format!("{v:.3e}", v = v as f64))
                .unwrap_or_else(|| "-".into()),
            if p.pareto { "yes" } else { "" },
            if p.status.len() > 60 {
                &p.status[..60]
            } else {
                &p.status
            },
        );
    }
    s
}

/// Instruction counts of a few cheap points under callgrind (full study only).
fn callgrind(points: &mut [Point], quick: bool) {
    let has = std::process::Command::new("valgrind")
        .arg("--version")
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    let Ok(exe) = std::env::current_exe() else {
        return;
    };
    if !has {
        eprintln!("trade: valgrind not found, no instruction counts");
        return;
    }
    let all = jobs(quick);
    // Ritter precision × mesh on the coarsest level and the DEM impact at 0.05.
    let pick: Vec<usize> = (0..all.len())
        .filter(|&i| {
            let j = &all[i];
            match j.case {
                Case::Fluid("ritter", _) => j.sweep == "precision-mesh",
                Case::Dem("dem-impact", _) => (j.substep - 0.05).abs() < 1e-12,
                _ => false,
            }
        })
        .collect();
    for i in pick {
        let out = std::process::Command::new("valgrind")
            .args(["--tool=callgrind", "--callgrind-out-file=/dev/null"])
            .arg(&exe)
            .arg("trade")
            .env("DEBRISFLOW_TRADE_POINT", i.to_string())
            .env("DEBRISFLOW_TRADE_QUICK", if quick { "1" } else { "0" })
            .output();
        let Ok(out) = out else { continue };
        let err = String::from_utf8_lossy(&out.stderr);
        let n = err
            .lines()
            .find_map(|l| l.split("Collected :").nth(1))
            .and_then(|v| v.trim().parse::<u64>().ok());
        if let Some(n) = n {
            points[i].instructions = Some(n);
            eprintln!(
                "trade: callgrind point {i} ({} {} {}): {n} instructions",
                points[i].case,
                points[i].precision.name(),
                points[i].mesh
            );
        }
    }
}

/// Entry point of `debrisflow trade`; returns the process exit code.
pub fn main(quick: bool, out: Option<PathBuf>) -> std::process::ExitCode {
    use std::process::ExitCode;
    // A single point, for callgrind (see `callgrind`).
    if let Ok(i) = std::env::var("DEBRISFLOW_TRADE_POINT") {
        let q = std::env::var("DEBRISFLOW_TRADE_QUICK")
            .map(|v| v == "1")
            .unwrap_or(quick);
        let all = jobs(q);
        return match i.parse::<usize>().ok().and_then(|i| all.get(i).copied()) {
            Some(j) => {
                let p = run_job(&j);
                println!(
                    "{} {} {} error {:e}",
                    p.case,
                    p.precision.name(),
                    p.mesh,
                    p.error
                );
                ExitCode::SUCCESS
            }
            None => ExitCode::from(2),
        };
    }
    let out = out.unwrap_or_else(|| {
        PathBuf::from(if quick {
            "out/trade-quick"
        } else {
            "out/trade"
        })
    });
    if let Err(e) = std::fs::create_dir_all(&out) {
        eprintln!("error: {}: {e}", out.display());
        return ExitCode::from(2);
    }
    let plan = Plan {
        quick,
        scratch: out.join("runs"),
    };
    let w = Instant::now();
    let mut log = |p: &Point| {
        eprintln!(
            "{:>12} {:>14} {:>6} {:>8} Cr {:<4} e {:<3} f {:<6} err {} ({}) {:.3} s {} steps{}",
            p.case,
            p.sweep,
            p.precision.name(),
            p.mesh,
            fmt_g(p.courant),
            fmt_g(p.lumping),
            fmt_g(p.substep),
            fmt_g(p.error),
            p.norm,
            p.wall_s,
            p.steps,
            if p.status == "ok" {
                String::new()
            } else {
                format!(" [{}]", p.status)
            }
        )
    };
    let mut study = match run_study(&plan, &mut log) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let _ = std::fs::remove_dir_all(&plan.scratch);
    if !quick {
        callgrind(&mut study.points, quick);
    }
    let csv = out.join("trade.csv");
    let png = out.join("trade.png");
    let md = out.join("trade.md");
    let r = table(&study.points)
        .write(&csv)
        .map_err(|e| e.to_string())
        .and_then(|_| plot(&study.points).write(&png).map_err(|e| e.to_string()))
        .and_then(|_| {
            crate::output::write_atomic(&md, report(&study, quick).as_bytes())
                .map_err(|e| e.to_string())
        });
    if let Err(e) = r {
        eprintln!("error: {e}");
        return ExitCode::from(2);
    }
    println!(
        "trade: {} points in {:.1} s; wrote {}, {}, {}",
        study.points.len(),
        w.elapsed().as_secs_f64(),
        csv.display(),
        png.display(),
        md.display()
    );
    for (u, p, _) in recommend(&study.points) {
        println!(
            "  {u}: {} {} Cr {} e {} -> depth L1 {}, front {} m, particles {} m, {:.3} s, {} steps",
            p.precision.name(),
            p.mesh,
            p.courant,
            p.lumping,
            fmt_g(p.error),
            fmt_g(p.front_err_m),
            fmt_g(p.particle_err_m),
            p.wall_s,
            p.steps
        );
    }
    ExitCode::SUCCESS
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pareto_marks_non_dominated() {
        let mk = |w: f64, e: f64| Point {
            case: "c",
            sweep: "s",
            precision: Precision::F64,
            mesh: String::new(),
            resolution: 0.0,
            courant: 0.5,
            lumping: 0.8,
            substep: f64::NAN,
            norm: "",
            error: e,
            front_err_m: f64::NAN,
            particle_err_m: f64::NAN,
            status: "ok".into(),
            wall_s: w,
            steps: 0,
            instructions: None,
            pareto: false,
        };
        let mut v = vec![mk(1.0, 0.5), mk(2.0, 0.6), mk(3.0, 0.1), mk(0.5, 0.9)];
        mark_pareto(&mut v);
        let f: Vec<bool> = v.iter().map(|p| p.pareto).collect();
        assert_eq!(f, [true, false, true, true]);
    }

    #[test]
    fn locator_interpolates_linear_field() {
        let g = rect([0.0, 1.0, 0.0, 0.5], 10, 5, Diagonal::Alternating, [0; 4]);
        let tri: Vec<[u32; 3]> = g.tri.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
        let f: Vec<f64> = (0..g.nodes()).map(|i| 2.0 * g.x[i] - g.y[i]).collect();
        let loc = Locator::new(&g.x, &g.y, &tri);
        let v = loc.interpolate(&f, 0.33, 0.21).unwrap();
        assert!((v - (0.66 - 0.21)).abs() < 1e-12);
        assert!(loc.interpolate(&f, 1.5, 0.2).is_none());
    }
}
