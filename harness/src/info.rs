//! `debrisflow info`: what the kernel was built with.

use debrisflow_kernel as k;
use std::fmt::Write;

/// Kernel version, enabled features and the scalar backends with their sizes.
pub fn kernel_info() -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "debrisflow {} (kernel {})",
        env!("CARGO_PKG_VERSION"),
        k::VERSION
    );
    let _ = writeln!(s, "features: fast-math={}", k::FAST_MATH);
    let _ = writeln!(
        s,
        "scalar backends: f64 (libm), f32 (libm), fast32 (micromath)"
    );
    let _ = writeln!(
        s,
        "kernel state bytes per node / per element (mesh + fluid), per particle (DEM):"
    );
    let _ = writeln!(s, "  f64    {}", per_item::<f64>());
    let _ = writeln!(s, "  f32    {}", per_item::<f32>());
    let _ = writeln!(s, "  fast32 {}", per_item::<k::real::Fast32>());
    s
}

/// Bytes of state per node, per element and per particle in precision `R` (the storage
/// functions are affine in the counts, so differences give the per-item cost).
fn per_item<R: k::Real>() -> String {
    use k::dem::{DemLayout, DEFAULT_CONTACTS};
    use k::fluid::Fluid;
    use k::mesh::Mesh;
    let total = |n: usize, e: usize| {
        Mesh::<R>::storage_len(n, e).bytes::<R>() + Fluid::<R>::storage_len(n, e).bytes::<R>()
    };
    let base = total(0, 0);
    let node = total(1, 0) - base;
    let elem = total(0, 1) - base;
    let particle = DemLayout::new(1, 0).bytes::<R, DEFAULT_CONTACTS>()
        - DemLayout::new(0, 0).bytes::<R, DEFAULT_CONTACTS>();
    format!(
        "{node} B/node, {elem} B/element, {particle} B/particle (contact list of {DEFAULT_CONTACTS})"
    )
}

/// Active physics, sizes and the exact bytes of kernel state `scene` needs per precision.
pub fn scene_info(scene: &crate::scene::Scene) -> String {
    use crate::run::state_bytes;
    use debrisflow_kernel::real::Fast32;
    let mut s = String::new();
    let sz = scene.sizes();
    let r = &scene.fluid.rheology;
    let _ = writeln!(s, "scene {}: {}", scene.name, scene.description);
    let _ = writeln!(
        s,
        "physics: fluid {} (rho {} kg/m3, mu {} Pa s, tau_y {} Pa, n {}), momentum {:?}, lumping e = {}, Courant {}, h_min {} m",
        r.kind.name(),
        r.density,
        r.viscosity,
        r.yield_stress,
        r.manning_n,
        scene.fluid.momentum,
        scene.fluid.lumping,
        scene.fluid.courant,
        scene.fluid.h_min
    );
    match &scene.dem {
        Some(d) if sz.particle_capacity > 0 => {
            let _ = writeln!(
                s,
                "particles: {} (capacity), stiffness {:?}, restitution {}, drag {:?}, coupling {:?}",
                sz.particle_capacity, d.stiffness, d.restitution, d.drag, d.coupling
            );
        }
        _ => {
            let _ = writeln!(
                s,
                "particles: none (fluid-only path: no DEM storage, no DEM work)"
            );
        }
    }
    let q = scene.mesh.quality();
    let _ = writeln!(
        s,
        "sizes: {} nodes, {} triangles, {} boundary edges, {} probes; min angle {:.1} deg, shortest edge {:.4} m",
        sz.nodes, sz.triangles, sz.boundary_edges, sz.probes, q.min_angle_deg, q.min_edge
    );
    let _ = writeln!(s, "kernel state bytes (mesh + fluid + particles = total):");
    for (name, (m, f, d)) in [
        ("f64", state_bytes::<f64>(scene)),
        ("f32", state_bytes::<f32>(scene)),
        ("fast32", state_bytes::<Fast32>(scene)),
    ] {
        let _ = writeln!(s, "  {name:<6} {m} + {f} + {d} = {}", m + f + d);
    }
    s
}
