//! Hazard quantities beside the maxima of [`super::tables::MaxTracker`]: the flow's impact
//! pressures, depth × speed and the duration of inundation per node, and each boulder's
//! largest speed and kinetic energy.
//!
//! | file | columns |
//! |---|---|
//! | `hazard.csv` | `id,x,y,max_dynamic_pressure_pa,max_hydrostatic_pressure_pa,max_depth_speed_m2s,duration_s` |
//! | `boulders.csv` | `id,diameter_m,mass_kg,max_speed_ms,max_kinetic_energy_j,time_of_max_kinetic_energy_s` |
//!
//! The two pressures are stated separately, never summed: the dynamic pressure `ρ |u|²`
//! (Pa) of the flow's momentum flux on a surface facing it, counted where the depth
//! exceeds the speed threshold of `max_speed` (so its maximum is `ρ max_speed²`), and
//! the hydrostatic pressure `½ ρ g h` (Pa), the mean pressure on a wall wetted over the
//! depth h (the pressure at the bed is ρ g h; the force per metre of wall is
//! `½ ρ g h²`). `max_depth_speed` is the largest `h |u|` (m²/s) of a single step
//! (not the product of the two maxima). `duration` sums the steps whose end state is
//! deeper than the duration depth (s). Each is the extreme over every fluid step.

use super::csvfmt::{Cell, CsvTable};
use crate::mesh_io::HostMesh;

/// Running per-node hazard quantities (see the module doc).
#[derive(Clone, Debug, PartialEq)]
pub struct HazardTracker {
    /// Largest dynamic pressure ρ|u|², Pa.
    pub dynamic_pressure: Vec<f64>,
    /// Largest hydrostatic pressure ½ρgh, Pa.
    pub hydrostatic_pressure: Vec<f64>,
    /// Largest h|u|, m²/s.
    pub depth_speed: Vec<f64>,
    /// Time spent deeper than `duration_depth`, s.
    pub duration: Vec<f64>,
    /// Mixture density ρ, kg/m³.
    pub density: f64,
    /// Gravity g, m/s².
    pub gravity: f64,
    /// Depth above which speeds count (that of `max_speed`), m.
    pub speed_depth: f64,
    /// Depth above which time counts towards `duration`, m.
    pub duration_depth: f64,
    last_t: f64,
}

impl HazardTracker {
    /// A tracker for `n` nodes of a fluid of density `density` (kg/m³) under `gravity`
    /// (m/s²), starting at time `t0` (s).
    pub fn new(
        n: usize,
        (density, gravity): (f64, f64),
        speed_depth: f64,
        duration_depth: f64,
        t0: f64,
    ) -> Self {
        HazardTracker {
            dynamic_pressure: vec![0.0; n],
            hydrostatic_pressure: vec![0.0; n],
            depth_speed: vec![0.0; n],
            duration: vec![0.0; n],
            density,
            gravity,
            speed_depth,
            duration_depth,
            last_t: t0,
        }
    }

    /// Folds in the state at the end of a step ending at time `t` (s).
    pub fn update(&mut self, t: f64, h: &[f64], u: &[f64], v: &[f64]) {
        let dt = self.start_step(t);
        for i in 0..self.duration.len() {
            self.update_node(i, dt, h[i], u[i], v[i]);
        }
    }

    /// Starts folding in a step ending at time `t` (s): returns its length, s, for
    /// [`HazardTracker::update_node`] of every node.
    pub fn start_step(&mut self, t: f64) -> f64 {
        let dt = t - self.last_t;
        self.last_t = t;
        dt
    }

    /// Folds in node `i` at depth `h` (m) and velocity (`u`, `v`) (m/s) after a step of
    /// `dt` (s).
    #[inline]
    pub fn update_node(&mut self, i: usize, dt: f64, h: f64, u: f64, v: f64) {
        let half_rho_g = 0.5 * self.density * self.gravity;
        let p = half_rho_g * h;
        if p > self.hydrostatic_pressure[i] {
            self.hydrostatic_pressure[i] = p;
        }
        if h > self.speed_depth {
            let s = (u * u + v * v).sqrt();
            let pd = self.density * (s * s);
            if pd > self.dynamic_pressure[i] {
                self.dynamic_pressure[i] = pd;
            }
            let hs = h * s;
            if hs > self.depth_speed[i] {
                self.depth_speed[i] = hs;
            }
        }
        if h > self.duration_depth {
            self.duration[i] += dt;
        }
    }

    /// `hazard.csv`.
    pub fn table(&self, mesh: &HostMesh) -> CsvTable {
        let mut t = CsvTable::new(&[
            "id",
            "x",
            "y",
            "max_dynamic_pressure_pa",
            "max_hydrostatic_pressure_pa",
            "max_depth_speed_m2s",
            "duration_s",
        ]);
        for i in 0..self.duration.len() {
            t.push(vec![
                Cell::Int(i as i64),
                mesh.x[i].into(),
                mesh.y[i].into(),
                self.dynamic_pressure[i].into(),
                self.hydrostatic_pressure[i].into(),
                self.depth_speed[i].into(),
                self.duration[i].into(),
            ]);
        }
        t
    }

    /// The four hazard grids on cells of `cell` m, the same cells as
    /// [`super::tables::MaxTracker::grids`].
    pub fn grids(&self, mesh: &HostMesh, cell: f64) -> [(&'static str, crate::topo::AscGrid); 4] {
        let g = super::asc::grid_for(mesh, cell);
        let map = super::asc::cell_map(mesh, &g);
        let r = |a: &[f64]| super::asc::rasterise_with(mesh, &g, &map, a);
        [
            ("max_dynamic_pressure", r(&self.dynamic_pressure)),
            ("max_hydrostatic_pressure", r(&self.hydrostatic_pressure)),
            ("max_depth_speed", r(&self.depth_speed)),
            ("duration", r(&self.duration)),
        ]
    }
}

/// One boulder's extremes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoulderExtremes {
    /// Scene id.
    pub id: u64,
    /// Diameter, m.
    pub diameter: f64,
    /// Mass, kg.
    pub mass: f64,
    /// Largest speed |v|, m/s.
    pub max_speed: f64,
    /// Largest kinetic energy ½ m |v|², J.
    pub max_kinetic_energy: f64,
    /// When the kinetic energy was largest, s (NaN: never moved).
    pub time_of_max_kinetic_energy: f64,
}

/// Running per-boulder extremes, indexed like the kernel's particle store.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BoulderTracker {
    /// Per particle slot.
    pub boulders: Vec<BoulderExtremes>,
}

impl BoulderTracker {
    /// Folds in particle slot `i` (scene id `id`, diameter m, mass kg) moving at `vel`
    /// (m/s) at time `t` (s).
    pub fn update(&mut self, i: usize, id: u64, diameter: f64, mass: f64, vel: [f64; 3], t: f64) {
        while self.boulders.len() <= i {
            self.boulders.push(BoulderExtremes {
                id,
                diameter,
                mass,
                max_speed: 0.0,
                max_kinetic_energy: 0.0,
                time_of_max_kinetic_energy: f64::NAN,
            });
        }
        let b = &mut self.boulders[i];
        let s2 = vel[0] * vel[0] + vel[1] * vel[1] + vel[2] * vel[2];
        let s = s2.sqrt();
        if s > b.max_speed {
            b.max_speed = s;
        }
        let ke = 0.5 * mass * s2;
        if ke > b.max_kinetic_energy {
            b.max_kinetic_energy = ke;
            b.time_of_max_kinetic_energy = t;
        }
    }

    /// `boulders.csv`.
    pub fn table(&self) -> CsvTable {
        let mut t = CsvTable::new(&[
            "id",
            "diameter_m",
            "mass_kg",
            "max_speed_ms",
            "max_kinetic_energy_j",
            "time_of_max_kinetic_energy_s",
        ]);
        for b in &self.boulders {
            t.push(vec![
                Cell::Int(b.id as i64),
                b.diameter.into(),
                b.mass.into(),
                b.max_speed.into(),
                b.max_kinetic_energy.into(),
                b.time_of_max_kinetic_energy.into(),
            ]);
        }
        t
    }
}

impl HazardTracker {
    /// The running fields and the time of the last step folded in, in a checkpoint (the
    /// parameters are rebuilt from the scene).
    pub fn save(&self, w: &mut crate::checkpoint::Writer) {
        w.f64s(&self.dynamic_pressure);
        w.f64s(&self.hydrostatic_pressure);
        w.f64s(&self.depth_speed);
        w.f64s(&self.duration);
        w.f64(self.last_t);
    }

    /// Reads back what [`HazardTracker::save`] wrote.
    pub fn restore(
        &mut self,
        r: &mut crate::checkpoint::Reader<'_>,
    ) -> Result<(), crate::error::InputError> {
        let n = self.duration.len();
        self.dynamic_pressure = r.f64s("largest dynamic pressures", n)?;
        self.hydrostatic_pressure = r.f64s("largest hydrostatic pressures", n)?;
        self.depth_speed = r.f64s("largest depth-speed products", n)?;
        self.duration = r.f64s("durations over depth", n)?;
        self.last_t = r.f64("hazard time")?;
        Ok(())
    }
}

impl BoulderTracker {
    /// Every boulder's extremes, in a checkpoint.
    pub fn save(&self, w: &mut crate::checkpoint::Writer) {
        w.u64(self.boulders.len() as u64);
        for b in &self.boulders {
            w.u64(b.id);
            for v in [
                b.diameter,
                b.mass,
                b.max_speed,
                b.max_kinetic_energy,
                b.time_of_max_kinetic_energy,
            ] {
                w.f64(v);
            }
        }
    }

    /// Reads back what [`BoulderTracker::save`] wrote, for at most `max` particle slots.
    pub fn restore(
        &mut self,
        r: &mut crate::checkpoint::Reader<'_>,
        max: usize,
    ) -> Result<(), crate::error::InputError> {
        let n = r.count("boulder extremes", 6 * 8, max)?;
        self.boulders = (0..n)
            .map(|_| {
                Ok(BoulderExtremes {
                    id: r.u64("boulder id")?,
                    diameter: r.f64("boulder diameter")?,
                    mass: r.f64("boulder mass")?,
                    max_speed: r.f64("boulder largest speed")?,
                    max_kinetic_energy: r.f64("boulder largest kinetic energy")?,
                    time_of_max_kinetic_energy: r.f64("boulder time of largest energy")?,
                })
            })
            .collect::<Result<_, crate::error::InputError>>()?;
        Ok(())
    }
}
