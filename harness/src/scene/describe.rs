//! The human-readable account of a resolved scene (for `debrisflow info SCENE`).

use super::{BoundaryCondition, MeshSource, Scene};
use crate::mesh_io::renumber::bandwidth;
use std::fmt::Write as _;

impl Scene {
    /// A human-readable account of the scene: mesh, quality, physics, sizes (for
    /// `debrisflow info SCENE`). Storage bytes per precision are the kernel's to add.
    pub fn describe(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "scene: {} ({})", self.name, self.file.display());
        self.describe_mesh(&mut s);
        self.describe_fluid(&mut s);
        self.describe_particles(&mut s);
        let _ = writeln!(
            s,
            "probes: {}",
            self.probes
                .iter()
                .map(|p| p.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        );
        let _ = writeln!(
            s,
            "run: end {} s, output every {} s, precision {}",
            self.run.end_time,
            self.run.output_interval,
            self.run.precision.name()
        );
        s
    }

    /// The mesh: its source, sizes, quality, and each tag with its condition.
    fn describe_mesh(&self, s: &mut String) {
        let q = self.mesh.quality();
        let sz = self.sizes();
        let src = match &self.mesh_source {
            MeshSource::File(p) => format!("file {}", p.display()),
            MeshSource::Strip(_) => "generator strip".into(),
            MeshSource::Flume(p) => {
                format!("generator flume (slope {} deg, h {} m)", p.slope_deg, p.h)
            }
            MeshSource::Caraballeda(p) => format!("generator caraballeda (synthetic, h {} m)", p.h),
        };
        let _ = writeln!(s, "mesh: {src}");
        let _ = writeln!(
            s,
            "  {} nodes, {} triangles, {} tagged boundary edges, area {:.6e} m^2",
            sz.nodes, sz.triangles, sz.boundary_edges, q.area
        );
        let _ = writeln!(
            s,
            "  angles {:.2}..{:.2} deg, edges {:.4e}..{:.4e} m (mean {:.4e} m)",
            q.min_angle_deg, q.max_angle_deg, q.min_edge, q.max_edge, q.mean_edge
        );
        if !self.numbering.is_identity() {
            let before = bandwidth(&self.mesh);
            let after = bandwidth(&self.numbering.kernel_mesh(&self.mesh));
            let _ = writeln!(
                s,
                "  solver order: renumber = \"{}\", bandwidth {before} -> {after} (outputs keep the source's numbering)",
                self.numbering.method().name()
            );
        }
        for (tag, n) in self.mesh.tag_counts() {
            let name = self.mesh.tag_names.get(&tag).map_or("", |s| s.as_str());
            let bc = self.boundaries.iter().find(|b| b.tag == tag).map_or(
                "wall (default)".to_string(),
                |b| match &b.condition {
                    BoundaryCondition::Wall { friction } => {
                        format!("wall, friction C_w {friction}")
                    }
                    BoundaryCondition::Inflow { hydrograph, .. } => {
                        format!(
                            "inflow, {:.6e} m^3 over {} samples",
                            hydrograph.volume(),
                            hydrograph.t.len()
                        )
                    }
                    BoundaryCondition::Outflow { critical: true } => {
                        "free outflow (critical depth when subcritical)".into()
                    }
                    BoundaryCondition::Outflow { critical: false } => {
                        "free outflow (transmissive)".into()
                    }
                    BoundaryCondition::OutflowRating(p) => {
                        format!(
                            "outflow, rating curve of {} points when subcritical",
                            p.len()
                        )
                    }
                    BoundaryCondition::Stage(z) => format!("stage {z} m"),
                },
            );
            let _ = writeln!(s, "  tag {tag} {name}: {n} edges, {bc}");
        }
    }

    /// The fluid, its numerics and the initial state.
    fn describe_fluid(&self, s: &mut String) {
        let r = &self.fluid.rheology;
        let _ = writeln!(
            s,
            "fluid: {} rho {} kg/m^3, mu {:.6e} Pa s, tau_y {:.6e} Pa, n {}{}",
            r.kind.name(),
            r.density,
            r.viscosity,
            r.yield_stress,
            r.manning_n,
            self.fluid
                .cv
                .map_or(String::new(), |c| format!(" (from Cv = {c})"))
        );
        if r.chezy_c > 0.0 {
            let _ = writeln!(s, "  Chezy C {} m^0.5/s", r.chezy_c);
        }
        if r.side_wall_width > 0.0 {
            let _ = writeln!(
                s,
                "  side walls of a {} m wide channel (docs/numerics.md §2.7)",
                r.side_wall_width
            );
        }
        let f = &self.fluid;
        let _ = writeln!(
            s,
            "  h_min {:.6e} m, wall friction C_w {}, lumping e {}, Lapidus c {}, Courant {}, momentum {:?}",
            f.h_min, f.wall_friction, f.lumping, f.lapidus, f.courant, f.momentum
        );
        let _ = writeln!(
            s,
            "initial: volume {:.6e} m^3 (lumped), mean wet depth {:.6e} m",
            self.initial.volume, self.initial.mean_depth
        );
        if let Some(rel) = &self.initial.release {
            let _ = writeln!(
                s,
                "  release: stage {:.6e} m, depth at gate {:.6e} m, at back wall {:.6e} m, exact volume {:.6e} m^3",
                rel.stage, rel.depth_at_gate, rel.depth_at_back, rel.volume
            );
        }
    }

    /// The particles and the DEM, or the fluid-only path.
    fn describe_particles(&self, s: &mut String) {
        match &self.dem {
            None => {
                let _ = writeln!(s, "particles: none (fluid-only path, no particle storage)");
            }
            Some(d) => {
                let _ = writeln!(
                    s,
                    "particles: capacity {} ({} at t = 0); DEM {:?}, e {}, friction {}, drag {:?}, coupling {:?}",
                    self.sizes().particle_capacity,
                    self.initial_particles().count(),
                    d.stiffness,
                    d.restitution,
                    d.friction,
                    d.drag,
                    d.coupling
                );
            }
        }
    }
}
