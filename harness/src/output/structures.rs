//! What the structures of a scene receive: each boulder impact, and the fluid's force
//! history.
//!
//! | file | columns |
//! |---|---|
//! | `structure_impacts.csv` | `structure,particle,t_start_s,t_end_s,x_m,y_m,z_m,peak_normal_force_n,impulse_x_ns,impulse_y_ns,impulse_z_ns,impulse_ns,kinetic_energy_j,normal_energy_j,ended` |
//! | `structure_forces.csv` | `t_s`, then per structure `NAME_fx_n`, `NAME_fy_n` |
//!
//! An impact's impulse is the structure's impulse on the boulder (its momentum change
//! from the contact, N·s), its energies the boulder's kinetic energy ½m\|v\|² and its
//! normal part ½m v_n² at first touch; `ended` is 0 for an impact still in progress when
//! the run stopped. The fluid force on a structure is the hydrostatic and momentum-flux
//! pressure integrated over the mesh boundary edges along it,
//! `F = Σ_e L_e n_e [½ρg (h_a² + h_a h_b + h_b²)/3 + ρ (h_a u_n,a² + h_b u_n,b²)/2]`
//! (h linear along the edge; n_e from the fluid into the structure), N, horizontal.

use super::csvfmt::{Cell, CsvTable};
use crate::scene::StructureSpec;
use debrisflow_kernel::dem::structures::Impact;

/// One logged impact in f64 with the particle's scene id.
#[derive(Clone, Debug, PartialEq)]
pub struct ImpactRow {
    /// The structure's name.
    pub structure: String,
    /// The particle's scene id.
    pub particle: u64,
    /// The impact.
    pub impact: Impact<f64>,
    /// Whether the contact had ended.
    pub ended: bool,
}

/// `structure_impacts.csv`.
pub fn impacts_table(rows: &[ImpactRow]) -> CsvTable {
    let mut t = CsvTable::new(&[
        "structure",
        "particle",
        "t_start_s",
        "t_end_s",
        "x_m",
        "y_m",
        "z_m",
        "peak_normal_force_n",
        "impulse_x_ns",
        "impulse_y_ns",
        "impulse_z_ns",
        "impulse_ns",
        "kinetic_energy_j",
        "normal_energy_j",
        "ended",
    ]);
    for r in rows {
        let i = &r.impact;
        let j = i.impulse;
        t.push(vec![
            r.structure.as_str().into(),
            Cell::Int(r.particle as i64),
            i.t_start.into(),
            i.t_end.into(),
            i.point[0].into(),
            i.point[1].into(),
            i.point[2].into(),
            i.peak_normal_force.into(),
            j[0].into(),
            j[1].into(),
            j[2].into(),
            (j[0] * j[0] + j[1] * j[1] + j[2] * j[2]).sqrt().into(),
            i.kinetic_energy.into(),
            i.normal_energy.into(),
            Cell::Int(r.ended as i64),
        ]);
    }
    t
}

/// The fluid's horizontal force on structure `s`, N (see the module doc), from nodal
/// depth `h` and velocity `(u, v)`, density `rho` and gravity `g`.
pub fn fluid_force(
    s: &StructureSpec,
    h: &[f64],
    u: &[f64],
    v: &[f64],
    rho: f64,
    g: f64,
) -> [f64; 2] {
    let mut f = [0.0; 2];
    for e in &s.fluid_edges {
        let (a, b) = (e.a as usize, e.b as usize);
        let (ha, hb) = (h[a].max(0.0), h[b].max(0.0));
        let una = u[a] * e.normal[0] + v[a] * e.normal[1];
        let unb = u[b] * e.normal[0] + v[b] * e.normal[1];
        let p = 0.5 * rho * g * (ha * ha + ha * hb + hb * hb) / 3.0
            + rho * 0.5 * (ha * una * una + hb * unb * unb);
        f[0] += e.length * e.normal[0] * p;
        f[1] += e.length * e.normal[1] * p;
    }
    f
}

/// The header of `structure_forces.csv` for these structures.
pub fn forces_table(structures: &[StructureSpec]) -> CsvTable {
    let mut head = vec!["t_s".to_string()];
    for s in structures {
        head.push(format!("{}_fx_n", s.name));
        head.push(format!("{}_fy_n", s.name));
    }
    CsvTable {
        header: head,
        rows: Vec::new(),
    }
}
