//! The standard CSV tables and the per-node maxima, built from plain nodal arrays so
//! that they do not depend on the solver's types.
//!
//! | file | columns |
//! |---|---|
//! | `nodes.csv` | `id,x,y,z,h,u,v` (m, m, m, m, m/s, m/s) |
//! | `particles.csv` | `id,x,y,z,vx,vy,vz,diameter,state` (m, m/s, m, `moving|deposited|exited`) |
//! | `max.csv` | `id,x,y,max_depth,max_speed,arrival_time` (m, m/s, s; `NaN` = never reached) |
//!
//! Speeds are `sqrt(u² + v²)` (correctly rounded on every platform).

use super::csvfmt::{Cell, CsvTable};
use super::vtk::ParticleSnapshot;
use crate::mesh_io::HostMesh;

/// `nodes.csv`: the state at the nodes.
pub fn nodes_table(mesh: &HostMesh, h: &[f64], u: &[f64], v: &[f64]) -> CsvTable {
    let mut t = CsvTable::new(&["id", "x", "y", "z", "h", "u", "v"]);
    for i in 0..mesh.node_count() {
        t.push(vec![
            Cell::Int(i as i64),
            mesh.x[i].into(),
            mesh.y[i].into(),
            mesh.z[i].into(),
            h[i].into(),
            u[i].into(),
            v[i].into(),
        ]);
    }
    t
}

/// `particles.csv`: the particles.
pub fn particles_table(ps: &[ParticleSnapshot]) -> CsvTable {
    let mut t = CsvTable::new(&["id", "x", "y", "z", "vx", "vy", "vz", "diameter", "state"]);
    for p in ps {
        t.push(vec![
            Cell::Int(p.id as i64),
            p.pos[0].into(),
            p.pos[1].into(),
            p.pos[2].into(),
            p.vel[0].into(),
            p.vel[1].into(),
            p.vel[2].into(),
            p.d.into(),
            p.state.name().into(),
        ]);
    }
    t
}

/// Running per-node maxima and arrival times.
#[derive(Clone, Debug, PartialEq)]
pub struct MaxTracker {
    /// Largest depth seen, m.
    pub max_depth: Vec<f64>,
    /// Largest speed seen at a node deeper than the speed threshold, m/s.
    pub max_speed: Vec<f64>,
    /// First time the depth exceeded the threshold, s (NaN: never).
    pub arrival: Vec<f64>,
    /// Arrival threshold, m.
    pub threshold: f64,
    /// Depth above which speeds count, m (at least `threshold`).
    pub speed_threshold: f64,
}

impl MaxTracker {
    /// A tracker for `n` nodes with the arrival depth `threshold` (m); speeds count where
    /// the depth exceeds `speed_threshold` (m; raised to `threshold` if smaller).
    pub fn new(n: usize, threshold: f64, speed_threshold: f64) -> Self {
        MaxTracker {
            max_depth: vec![0.0; n],
            max_speed: vec![0.0; n],
            arrival: vec![f64::NAN; n],
            threshold,
            speed_threshold: speed_threshold.max(threshold),
        }
    }

    /// Folds in the state at time `t` (s). Call it at every step (or every output) in
    /// time order; the arrival time is the first call's time at which h > threshold.
    pub fn update(&mut self, t: f64, h: &[f64], u: &[f64], v: &[f64]) {
        for i in 0..self.max_depth.len() {
            self.update_node(i, t, h[i], u[i], v[i]);
        }
    }

    /// Folds in node `i` at time `t` (s), depth `h` (m) and velocity (`u`, `v`) (m/s).
    #[inline]
    pub fn update_node(&mut self, i: usize, t: f64, h: f64, u: f64, v: f64) {
        if h > self.max_depth[i] {
            self.max_depth[i] = h;
        }
        if h > self.speed_threshold {
            let s = (u * u + v * v).sqrt();
            if s > self.max_speed[i] {
                self.max_speed[i] = s;
            }
        }
        if h > self.threshold && self.arrival[i].is_nan() {
            self.arrival[i] = t;
        }
    }

    /// `max.csv`.
    pub fn table(&self, mesh: &HostMesh) -> CsvTable {
        let mut t = CsvTable::new(&["id", "x", "y", "max_depth", "max_speed", "arrival_time"]);
        for i in 0..self.max_depth.len() {
            t.push(vec![
                Cell::Int(i as i64),
                mesh.x[i].into(),
                mesh.y[i].into(),
                self.max_depth[i].into(),
                self.max_speed[i].into(),
                self.arrival[i].into(),
            ]);
        }
        t
    }
}

/// Front position: the largest x of a node deeper than `threshold` (m), or `None` when
/// every node is drier. For the flume this is the distance from the back wall.
pub fn front_position(mesh: &HostMesh, h: &[f64], threshold: f64) -> Option<f64> {
    (0..mesh.node_count())
        .filter(|&i| h[i] > threshold)
        .map(|i| mesh.x[i])
        .fold(None, |m, x| Some(m.map_or(x, |m: f64| m.max(x))))
}

/// Time series at the probes: `probes.csv` with columns `t` and, per probe in scene
/// order, `NAME_h`, `NAME_u`, `NAME_v` (m, m/s, m/s), linear in the probe's triangle.
#[derive(Clone, Debug, PartialEq)]
pub struct ProbeRecorder {
    table: CsvTable,
}

impl ProbeRecorder {
    /// A recorder for these probes.
    pub fn new(probes: &[crate::scene::Probe]) -> Self {
        let mut header = vec!["t".to_string()];
        for p in probes {
            for f in ["h", "u", "v"] {
                header.push(format!("{}_{f}", p.name));
            }
        }
        ProbeRecorder {
            table: CsvTable {
                header,
                rows: Vec::new(),
            },
        }
    }

    /// Adds the row of time `t` (s).
    pub fn record(
        &mut self,
        t: f64,
        mesh: &HostMesh,
        probes: &[crate::scene::Probe],
        h: &[f64],
        u: &[f64],
        v: &[f64],
    ) {
        let mut row = vec![Cell::F64(t)];
        for p in probes {
            for f in [h, u, v] {
                row.push(Cell::F64(mesh.interpolate(&p.at, f)));
            }
        }
        self.table.push(row);
    }

    /// The table so far.
    pub fn table(&self) -> &CsvTable {
        &self.table
    }

    /// The rows so far, to restore them from a checkpoint.
    pub fn rows_mut(&mut self) -> &mut Vec<Vec<Cell>> {
        &mut self.table.rows
    }
}

impl MaxTracker {
    /// The three hazard grids (`max_depth`, `max_speed`, `arrival_time`) on cells of
    /// `cell` m, sharing one point location; NaN arrival (never reached) is NODATA.
    pub fn grids(&self, mesh: &HostMesh, cell: f64) -> [(&'static str, crate::topo::AscGrid); 3] {
        let g = super::asc::grid_for(mesh, cell);
        let map = super::asc::cell_map(mesh, &g);
        [
            (
                "max_depth",
                super::asc::rasterise_with(mesh, &g, &map, &self.max_depth),
            ),
            (
                "max_speed",
                super::asc::rasterise_with(mesh, &g, &map, &self.max_speed),
            ),
            (
                "arrival_time",
                super::asc::rasterise_with(mesh, &g, &map, &self.arrival),
            ),
        ]
    }
}
