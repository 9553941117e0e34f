//! VTK XML files for ParaView: the fluid on the mesh as an unstructured grid (`.vtu`),
//! the particles as a point set (`.vtu` of vertex cells), and a `.pvd` series that lists
//! the snapshots with their times.
//!
//! Fluid points are placed at the bed (x, y, z); point data `h` (depth, m), `u`, `v`
//! (velocity, m/s), `z` (bed, m) and `eta` (free surface z + h, m), so ParaView's
//! "Warp By Scalar" on `eta` shows the surface. Particles carry `id`, `diameter` (m),
//! `velocity` (3-vector, m/s) and `state` (0 moving, 1 deposited, 2 exited). ASCII
//! format, floats in shortest round-trip form.

use super::csvfmt::fmt_f64;
use crate::error::Result;
use crate::mesh_io::HostMesh;
use std::fmt::Write as _;
use std::path::Path;

/// What a particle is doing, as written: `state` of `particles.csv` and the code of the
/// VTK files (the kernel's `ParticleState` carries the exit data besides).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum ParticleStateLabel {
    /// In motion.
    Moving,
    /// Come to rest.
    Deposited,
    /// Left the domain.
    Exited,
}

impl ParticleStateLabel {
    /// Name as written in `particles.csv`.
    pub fn name(self) -> &'static str {
        match self {
            ParticleStateLabel::Moving => "moving",
            ParticleStateLabel::Deposited => "deposited",
            ParticleStateLabel::Exited => "exited",
        }
    }

    /// Integer code as written in VTK files.
    pub fn code(self) -> i32 {
        match self {
            ParticleStateLabel::Moving => 0,
            ParticleStateLabel::Deposited => 1,
            ParticleStateLabel::Exited => 2,
        }
    }
}

/// One particle at one time.
#[derive(Clone, Debug, PartialEq)]
pub struct ParticleSnapshot {
    /// Identifier.
    pub id: u64,
    /// Position, m.
    pub pos: [f64; 3],
    /// Velocity, m/s.
    pub vel: [f64; 3],
    /// Diameter, m.
    pub d: f64,
    /// State.
    pub state: ParticleStateLabel,
}

fn data_array(s: &mut String, name: &str, comps: usize, vals: impl Iterator<Item = f64>) {
    let _ = writeln!(
        s,
        "        <DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"{comps}\" format=\"ascii\">"
    );
    s.push_str("          ");
    for (k, v) in vals.enumerate() {
        if k > 0 {
            s.push(if k % 12 == 0 { '\n' } else { ' ' });
        }
        s.push_str(&fmt_f64(v));
    }
    s.push_str("\n        </DataArray>\n");
}

/// The fluid snapshot as `.vtu` text. `h`, `u`, `v` are nodal (one value per node).
pub fn fluid_vtu(mesh: &HostMesh, h: &[f64], u: &[f64], v: &[f64]) -> String {
    let n = mesh.node_count();
    let nt = mesh.triangles.len();
    let mut s = String::new();
    s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <UnstructuredGrid>\n");
    let _ = writeln!(
        s,
        "    <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{nt}\">"
    );
    s.push_str("      <PointData Scalars=\"h\">\n");
    data_array(&mut s, "h", 1, h.iter().copied());
    data_array(&mut s, "u", 1, u.iter().copied());
    data_array(&mut s, "v", 1, v.iter().copied());
    data_array(&mut s, "z", 1, mesh.z.iter().copied());
    data_array(&mut s, "eta", 1, (0..n).map(|i| mesh.z[i] + h[i]));
    s.push_str("      </PointData>\n      <Points>\n");
    data_array(
        &mut s,
        "Points",
        3,
        (0..n).flat_map(|i| [mesh.x[i], mesh.y[i], mesh.z[i]]),
    );
    s.push_str("      </Points>\n      <Cells>\n        <DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n");
    for t in &mesh.triangles {
        let _ = writeln!(s, "          {} {} {}", t[0], t[1], t[2]);
    }
    s.push_str("        </DataArray>\n        <DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n          ");
    for k in 0..nt {
        let _ = write!(s, "{}{}", if k > 0 { " " } else { "" }, 3 * (k + 1));
    }
    s.push_str("\n        </DataArray>\n        <DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n          ");
    for k in 0..nt {
        s.push_str(if k > 0 { " 5" } else { "5" });
    }
    s.push_str(
        "\n        </DataArray>\n      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n",
    );
    s
}

/// The particles as a `.vtu` point set (one vertex cell per particle).
pub fn particles_vtu(ps: &[ParticleSnapshot]) -> String {
    let n = ps.len();
    let mut s = String::new();
    s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <UnstructuredGrid>\n");
    let _ = writeln!(
        s,
        "    <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">"
    );
    s.push_str("      <PointData Scalars=\"diameter\" Vectors=\"velocity\">\n");
    data_array(&mut s, "id", 1, ps.iter().map(|p| p.id as f64));
    data_array(&mut s, "diameter", 1, ps.iter().map(|p| p.d));
    data_array(&mut s, "velocity", 3, ps.iter().flat_map(|p| p.vel));
    data_array(&mut s, "state", 1, ps.iter().map(|p| p.state.code() as f64));
    s.push_str("      </PointData>\n      <Points>\n");
    data_array(&mut s, "Points", 3, ps.iter().flat_map(|p| p.pos));
    s.push_str("      </Points>\n      <Cells>\n        <DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n          ");
    for k in 0..n {
        let _ = write!(s, "{}{k}", if k > 0 { " " } else { "" });
    }
    s.push_str("\n        </DataArray>\n        <DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n          ");
    for k in 0..n {
        let _ = write!(s, "{}{}", if k > 0 { " " } else { "" }, k + 1);
    }
    s.push_str("\n        </DataArray>\n        <DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n          ");
    for k in 0..n {
        s.push_str(if k > 0 { " 1" } else { "1" });
    }
    s.push_str(
        "\n        </DataArray>\n      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n",
    );
    s
}

/// A `.pvd` collection: snapshot files with their times. Part 0 is the fluid, part 1
/// the particles.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PvdSeries {
    entries: Vec<(f64, u32, String)>,
}

impl PvdSeries {
    /// An empty series.
    pub fn new() -> Self {
        Self::default()
    }

    /// The files so far: (time, s; part; path relative to the `.pvd`).
    pub fn entries(&self) -> &[(f64, u32, String)] {
        &self.entries
    }

    /// The files so far, to restore them from a checkpoint.
    pub fn entries_mut(&mut self) -> &mut Vec<(f64, u32, String)> {
        &mut self.entries
    }

    /// Adds a file (path relative to the `.pvd`) at time `t` (s) as part `part`.
    pub fn push(&mut self, t: f64, part: u32, file: &str) {
        self.entries.push((t, part, file.to_string()));
    }

    /// The `.pvd` text.
    pub fn to_xml(&self) -> String {
        let mut s = String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n");
        for (t, part, f) in &self.entries {
            let _ = writeln!(
                s,
                "    <DataSet timestep=\"{}\" group=\"\" part=\"{part}\" file=\"{}\"/>",
                fmt_f64(*t),
                xml_escape(f)
            );
        }
        s.push_str("  </Collection>\n</VTKFile>\n");
        s
    }

    /// Writes the series atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        super::write_atomic(path, self.to_xml().as_bytes())
    }
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('"', "&quot;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// Writes a fluid snapshot atomically.
pub fn write_fluid_vtu(
    path: &Path,
    mesh: &HostMesh,
    h: &[f64],
    u: &[f64],
    v: &[f64],
) -> Result<()> {
    super::write_atomic(path, fluid_vtu(mesh, h, u, v).as_bytes())
}

/// Writes a particle snapshot atomically.
pub fn write_particles_vtu(path: &Path, ps: &[ParticleSnapshot]) -> Result<()> {
    super::write_atomic(path, particles_vtu(ps).as_bytes())
}
