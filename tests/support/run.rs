//! Drivers and norms shared by the fluid tests.

// Tests index node arrays of the mesh and the fluid by the same node number.
#![allow(clippy::needless_range_loop)]

use crate::grid::Grid;
use debrisflow_kernel::fluid::{Fluid, FluidParams, Forcing, Ledger};
use debrisflow_kernel::mesh::Mesh;
use debrisflow_kernel::{Real, Result};

/// Builds the mesh (bed `zb` at the nodes) and a fluid with `params` in freshly allocated
/// buffers, and hands the fluid to `f`.
pub fn with_fluid<R: Real, T>(
    grid: &Grid,
    zb: &[f64],
    params: FluidParams<R>,
    f: impl FnOnce(&mut Fluid<'_, R>) -> T,
) -> T {
    let (x, y) = grid.coords::<R>();
    let z: Vec<R> = zb.iter().map(|&v| R::from_f64(v)).collect();
    let ml = Mesh::<R>::storage_len(grid.nodes(), grid.elems());
    let mut mr = vec![R::ZERO; ml.reals];
    let mut mu = vec![0u32; ml.indices];
    let mesh =
        Mesh::new_checked(&x, &y, &z, &grid.tri, &grid.tags, &mut mr, &mut mu).expect("mesh");
    let fl = Fluid::<R>::storage_len(grid.nodes(), grid.elems());
    let mut fr = vec![R::ZERO; fl.reals];
    let mut fu = vec![0u32; fl.indices];
    let mut fluid = Fluid::new(&mesh, params, &mut fr, &mut fu).expect("fluid");
    f(&mut fluid)
}

/// Runs adaptive steps from `t` to `t_end` with constant forcing, calling `each` after
/// every step. Returns (t, steps).
pub fn run_to<R: Real>(
    fluid: &mut Fluid<'_, R>,
    mut t: f64,
    t_end: f64,
    forcing: &Forcing<R>,
    mut each: impl FnMut(&Fluid<'_, R>, &Ledger),
) -> Result<(f64, usize)> {
    let mut n = 0;
    // Stop within a few ulps of the precision in use (the kernel sees times in R).
    let tol = (64.0 * R::EPSILON.to_f64()).max(1e-12) * t_end.abs().max(1.0);
    while t < t_end - tol {
        let l = fluid.advance(R::from_f64(t), R::from_f64(t_end), forcing)?;
        t += l.dt_s;
        n += 1;
        each(fluid, &l);
    }
    Ok((t, n))
}

/// Relative L1 error Σ M_L |H − H_ex| / Σ M_L H_ex, lumped weights M_L.
pub fn rel_l1<R: Real>(fluid: &Fluid<'_, R>, exact: impl Fn(f64, f64) -> f64) -> f64 {
    let m = fluid.mesh();
    let (x, y, ml, h) = (m.x(), m.y(), m.lumped_area(), fluid.depth());
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..h.len() {
        let he = exact(x[i].to_f64(), y[i].to_f64());
        num += ml[i].to_f64() * (h[i].to_f64() - he).abs();
        den += ml[i].to_f64() * he;
    }
    num / den
}

/// Observed orders log2(e_k / e_{k+1}) of a sequence of errors on halved meshes.
pub fn orders(errs: &[f64]) -> Vec<f64> {
    errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect()
}
