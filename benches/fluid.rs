//! Fluid step throughput: one full four-stage step on ~20k and ~80k triangle meshes,
//! fully wet and half dry, in f64 and f32. Criterion reports elements/s, i.e.
//! element-updates per second (elements × steps / s; every element counted, skipped dry
//! ones included). Target: ≥ 5 M element-updates/s in f64.
//!
//! Scenes (unit square, walls, structured alternating-diagonal mesh, N × N cells, 2N²
//! triangles): *wet* — 0.5 m of water with a 5 cm Gaussian hump; *half dry* — a dam
//! break, 0.5 m on x < 0.5 and a dry bed beyond. The state is restored every 64 steps
//! outside the timed region so the scene stays what its name says.
//!
//! Clock: set `FLUID_BENCH_CLOCK=cpu` to time with the benchmarking thread's CPU time
//! (`/proc/thread-self/schedstat`, Linux) instead of wall time, so that other processes
//! on a loaded machine do not inflate the figures; the default is wall time.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use debrisflow_kernel::fluid::{Fluid, FluidParams, Forcing};
use debrisflow_kernel::Real;
use debrisflow_suite::grid::{rect, Diagonal};
use debrisflow_suite::run::with_fluid;
use std::time::{Duration, Instant};

const RESET_EVERY: u64 = 64;

/// CPU time of this thread, if the platform exposes it.
fn thread_cpu() -> Option<Duration> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: u64 = s.split_whitespace().next()?.parse().ok()?;
    Some(Duration::from_nanos(ns))
}

/// A timestamp on the chosen clock.
fn now(cpu: bool) -> Duration {
    static START: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
    if cpu {
        if let Some(d) = thread_cpu() {
            return d;
        }
    }
    START.get_or_init(Instant::now).elapsed()
}

fn init<R: Real>(fl: &mut Fluid<'_, R>, x: &[f64], y: &[f64], half_dry: bool) {
    let (h, qx, qy) = fl.state_mut();
    for i in 0..h.len() {
        let v = if half_dry {
            if x[i] < 0.5 {
                0.5
            } else {
                0.0
            }
        } else {
            0.5 + 0.05 * (-((x[i] - 0.5).powi(2) + (y[i] - 0.5).powi(2)) / 0.01).exp()
        };
        h[i] = R::from_f64(v);
        qx[i] = R::ZERO;
        qy[i] = R::ZERO;
    }
}

fn bench_case<R: Real>(c: &mut Criterion, n: usize, half_dry: bool) {
    let g = rect([0.0, 1.0, 0.0, 1.0], n, n, Diagonal::Alternating, [0; 4]);
    let zb = vec![0.0; g.nodes()];
    let ne = g.elems();
    let name = format!("{}/{}", R::NAME, if half_dry { "half_dry" } else { "wet" });
    let mut group = c.benchmark_group("fluid_step");
    group.throughput(Throughput::Elements(ne as u64));
    group.sample_size(20);
    group.measurement_time(Duration::from_secs(3));
    let cpu = std::env::var("FLUID_BENCH_CLOCK")
        .map(|v| v == "cpu")
        .unwrap_or(false);
    with_fluid(&g, &zb, FluidParams::<R>::default(), |fl| {
        init(fl, &g.x, &g.y, half_dry);
        let dt = fl.stable_dt();
        let f = Forcing::default();
        group.bench_function(BenchmarkId::new(name, ne), |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for k in 0..iters {
                    if k % RESET_EVERY == 0 {
                        init(fl, &g.x, &g.y, half_dry);
                    }
                    let t0 = now(cpu);
                    let l = fl.step(R::ZERO, dt, &f).expect("step");
                    total += now(cpu) - t0;
                    std::hint::black_box(l);
                }
                total
            })
        });
        println!(
            "{} N={n}: {ne} elements, active in last step {}",
            R::NAME,
            fl.active_elements()
        );
    });
    group.finish();
}

fn fluid(c: &mut Criterion) {
    for n in [100usize, 200] {
        for half_dry in [false, true] {
            bench_case::<f64>(c, n, half_dry);
            bench_case::<f32>(c, n, half_dry);
        }
    }
}

criterion_group!(benches, fluid);
criterion_main!(benches);
