//! "Model only what a scene requires": the fluid step costs the same
//! whether it is called bare or through the coupled driver without particles.
//!
//! Three ways to take the same step on the same wet scene (unit square, walls, 100 × 100
//! cells = 20,000 triangles, 0.5 m of water with a 5 cm Gaussian hump, f64, Cr 0.5,
//! e 0.8):
//! - `fluid_advance`: `Fluid::advance` alone — the build-without-DEM baseline (the kernel
//!   has no DEM branch inside the fluid loops, so this *is* the fluid-only code path);
//! - `coupled_dem_none`: `Coupled { dem: None }.advance` — a fluid-only scene;
//! - `coupled_dem_empty`: `Coupled { dem: Some(store with 0 particles) }.advance` — a
//!   scene with a DEM section whose particles have not been released yet.
//!
//! The state is restored every 64 steps outside the timed region. Criterion reports
//! elements/s (element-updates per second). Set `MODEL_COST_CLOCK=cpu` to time with the
//! thread's CPU time (`/proc/thread-self/schedstat`) on a loaded machine.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use debrisflow_kernel::dem::{DemLayout, DemParams, Stiffness};
use debrisflow_kernel::fluid::{Fluid, FluidParams, Forcing};
use debrisflow_kernel::mesh::Mesh;
use debrisflow_kernel::sim::Coupled;
use debrisflow_suite::dem_scenes::DemBuffers;
use debrisflow_suite::grid::{rect, Diagonal};
use std::time::{Duration, Instant};

const N: usize = 100;
const RESET_EVERY: u64 = 64;

fn thread_cpu() -> Option<Duration> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: u64 = s.split_whitespace().next()?.parse().ok()?;
    Some(Duration::from_nanos(ns))
}

fn now(cpu: bool) -> Duration {
    static START: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
    if cpu {
        if let Some(d) = thread_cpu() {
            return d;
        }
    }
    START.get_or_init(Instant::now).elapsed()
}

fn hump(x: &[f64], y: &[f64]) -> Vec<f64> {
    (0..x.len())
        .map(|i| 0.5 + 0.05 * (-((x[i] - 0.5).powi(2) + (y[i] - 0.5).powi(2)) / 0.01).exp())
        .collect()
}

fn reset(fl: &mut Fluid<'_, f64>, h0: &[f64]) {
    let (h, qx, qy) = fl.state_mut();
    h.copy_from_slice(h0);
    qx.fill(0.0);
    qy.fill(0.0);
}

/// Times `iters` steps of `step`, resetting the state every [`RESET_EVERY`] steps
/// outside the timed region.
fn timed(iters: u64, cpu: bool, mut step: impl FnMut(f64), mut reset: impl FnMut()) -> Duration {
    let mut total = Duration::ZERO;
    let mut done = 0;
    while done < iters {
        reset();
        let k = RESET_EVERY.min(iters - done);
        let t0 = now(cpu);
        let mut t = 0.0;
        for _ in 0..k {
            step(t);
            t += 1e-3;
        }
        total += now(cpu) - t0;
        done += k;
    }
    total
}

fn model_cost(c: &mut Criterion) {
    let cpu = std::env::var("MODEL_COST_CLOCK").as_deref() == Ok("cpu");
    let g = rect([0.0, 1.0, 0.0, 1.0], N, N, Diagonal::Alternating, [0; 4]);
    let (x, y) = g.coords::<f64>();
    let z = vec![0.0; g.nodes()];
    let h0 = hump(&g.x, &g.y);
    let ml = Mesh::<f64>::storage_len(g.nodes(), g.elems());
    let mut mr = vec![0.0; ml.reals];
    let mut mu = vec![0u32; ml.indices];
    let mesh = Mesh::new_checked(&x, &y, &z, &g.tri, &g.tags, &mut mr, &mut mu).unwrap();
    let fl = Fluid::<f64>::storage_len(g.nodes(), g.elems());
    let f = Forcing::<f64>::default();
    // The same step every time: the target time is far, the stable step decides.
    let t_end = 1e3;

    let mut group = c.benchmark_group("model_cost");
    group.throughput(Throughput::Elements(g.elems() as u64));
    group.sample_size(20);

    {
        let (mut fr, mut fu) = (vec![0.0; fl.reals], vec![0u32; fl.indices]);
        let mut fluid = Fluid::new(&mesh, FluidParams::default(), &mut fr, &mut fu).unwrap();
        group.bench_function("fluid_advance", |b| {
            b.iter_custom(|iters| {
                let fl = std::cell::RefCell::new(&mut fluid);
                timed(
                    iters,
                    cpu,
                    |t| {
                        fl.borrow_mut().advance(t, t_end, &f).unwrap();
                    },
                    || reset(&mut fl.borrow_mut(), &h0),
                )
            })
        });
    }
    {
        let (mut fr, mut fu) = (vec![0.0; fl.reals], vec![0u32; fl.indices]);
        let fluid = Fluid::new(&mesh, FluidParams::default(), &mut fr, &mut fu).unwrap();
        let mut sim: Coupled<'_, f64> = Coupled::fluid_only(fluid);
        group.bench_function("coupled_dem_none", |b| {
            b.iter_custom(|iters| {
                let s = std::cell::RefCell::new(&mut sim);
                timed(
                    iters,
                    cpu,
                    |t| {
                        s.borrow_mut().advance(t, t_end, &f).unwrap();
                    },
                    || reset(&mut s.borrow_mut().fluid, &h0),
                )
            })
        });
    }
    {
        let (mut fr, mut fu) = (vec![0.0; fl.reals], vec![0u32; fl.indices]);
        let fluid = Fluid::new(&mesh, FluidParams::default(), &mut fr, &mut fu).unwrap();
        let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(64, 256));
        let dem = buf
            .dem(DemParams::new(Stiffness::Constant { k_n: 1e6 }, 0.5))
            .unwrap();
        let mut sim: Coupled<'_, f64> = Coupled::fluid_only(fluid);
        sim.dem = Some(dem);
        group.bench_function("coupled_dem_empty", |b| {
            b.iter_custom(|iters| {
                let s = std::cell::RefCell::new(&mut sim);
                timed(
                    iters,
                    cpu,
                    |t| {
                        s.borrow_mut().advance(t, t_end, &f).unwrap();
                    },
                    || reset(&mut s.borrow_mut().fluid, &h0),
                )
            })
        });
    }
    group.finish();
}

criterion_group!(benches, model_cost);
criterion_main!(benches);
