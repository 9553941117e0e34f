//! Scene files (TOML): the schema, its validation, and the resolution of a scene into
//! plain host data ([`Scene`]): the mesh with its topography, the physical and numerical
//! parameters in f64 (SI), the nodal initial state, the boundary conditions with their
//! hydrographs, the particles (explicit and from timed sources, expanded
//! deterministically), DEM parameters, probes and run settings.
//!
//! Every key is documented in `docs/scenes.md`. Unknown keys, missing required keys,
//! values out of range and inconsistent settings give an [`InputError`] naming the file,
//! the key (or line) and what was expected. Paths are relative to the scene file.

use crate::error::{read_text, InputError, InputLocation, Result};
use crate::inputs::{read_hydrograph, read_particles, HydrographTable};
use crate::mesh_io::generate::{
    self, FanParams, FlumeParams, PlatformEdges, ReleaseLevel, SideTags, StripParams,
};
use crate::mesh_io::{read_mesh, HostMesh, Located, PointLocator};
use crate::topo::{read_asc, Topography};
use debrisflow_kernel::rheology::{ConcentrationLaw, Rheology, RheologyKind, GRAVITY};
use serde::Deserialize;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

// ---------------------------------------------------------------------------------------
// Raw schema (what serde reads). Every table denies unknown keys.
// ---------------------------------------------------------------------------------------

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScene {
    name: Option<String>,
    description: Option<String>,
    mesh: RawMesh,
    topography: Option<RawTopo>,
    fluid: RawFluid,
    initial: Option<RawInitial>,
    #[serde(default)]
    boundary: Vec<RawBoundary>,
    particles: Option<RawParticles>,
    dem: Option<RawDem>,
    #[serde(default)]
    probe: Vec<RawProbe>,
    run: RawRun,
    output: Option<RawOutput>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMesh {
    file: Option<String>,
    strip: Option<RawStrip>,
    flume: Option<RawFlume>,
    caraballeda: Option<RawFan>,
    tag_names: Option<BTreeMap<String, u32>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStrip {
    #[serde(default)]
    x0: f64,
    #[serde(default)]
    y0: f64,
    lx: f64,
    ly: f64,
    nx: usize,
    ny: usize,
    left: Option<String>,
    right: Option<String>,
    bottom: Option<String>,
    top: Option<String>,
}

#[derive(Deserialize, Clone, Copy, PartialEq, Eq, Debug)]
#[serde(rename_all = "lowercase")]
enum EdgesName {
    Open,
    Wall,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFlume {
    slope_deg: f64,
    h: f64,
    channel_length: Option<f64>,
    channel_width: Option<f64>,
    reservoir_length: Option<f64>,
    platform_length: Option<f64>,
    platform_width: Option<f64>,
    platform_edges: Option<EdgesName>,
    lengths_along_bed: Option<bool>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFan {
    h: Option<f64>,
    length: Option<f64>,
    width: Option<f64>,
    central_slope_deg: Option<f64>,
    channel_slope_deg: Option<f64>,
    channel_angle_deg: Option<f64>,
    channel_width: Option<f64>,
    apex_depth: Option<f64>,
    channel_depth: Option<f64>,
    taper_length: Option<f64>,
    bank_slope: Option<f64>,
    inflow_width: Option<f64>,
    rim_height: Option<f64>,
    rim_width: Option<f64>,
}

#[derive(Deserialize, Clone, Copy, PartialEq, Eq, Debug)]
#[serde(rename_all = "lowercase")]
enum TopoKind {
    Mesh,
    Plane,
    Piecewise,
    Asc,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTopo {
    kind: TopoKind,
    z0: Option<f64>,
    dzdx: Option<f64>,
    dzdy: Option<f64>,
    x: Option<Vec<f64>>,
    fall: Option<Vec<f64>>,
    slope_deg: Option<Vec<f64>>,
    z_end: Option<f64>,
    file: Option<String>,
}

#[derive(Deserialize, Clone, Copy, PartialEq, Eq, Debug)]
#[serde(rename_all = "lowercase")]
enum RheologyName {
    Manning,
    Newtonian,
    Bingham,
    Cross,
    #[serde(rename = "bingham-sheet")]
    BinghamSheet,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFluid {
    rheology: RheologyName,
    density: f64,
    viscosity: Option<f64>,
    yield_stress: Option<f64>,
    cv: Option<f64>,
    alpha1: Option<f64>,
    beta1: Option<f64>,
    alpha2: Option<f64>,
    beta2: Option<f64>,
    manning_n: Option<f64>,
    cross_mu0: Option<f64>,
    cross_mu_inf: Option<f64>,
    cross_kb: Option<f64>,
    gravity: Option<f64>,
    h_min: Option<f64>,
    h_min_relative: Option<f64>,
    wall_slip: Option<f64>,
    lumping: Option<f64>,
    lapidus: Option<f64>,
    courant: Option<f64>,
    momentum: Option<MomentumForm>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawInitial {
    #[serde(default)]
    region: Vec<RawRegion>,
    release: Option<RawRelease>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRegion {
    polygon: Vec<[f64; 2]>,
    depth: Option<f64>,
    stage: Option<f64>,
    velocity: Option<[f64; 2]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRelease {
    volume_litres: f64,
    fit: Option<ReleaseFit>,
}

/// Which volume the flume release level is fitted to.
#[derive(Deserialize, Clone, Copy, PartialEq, Eq, Debug, Default)]
#[serde(rename_all = "lowercase")]
pub enum ReleaseFit {
    /// The exact volume of the water body behind the gate on the sloping bed (default).
    #[default]
    Wedge,
    /// The volume of the nodal depths with lumped weights (what the solver's mass
    /// counts): the linear elements past the gate are included, so the run starts with
    /// exactly the requested volume.
    Nodal,
}

#[derive(Deserialize, Clone, Copy, PartialEq, Eq, Debug)]
#[serde(rename_all = "lowercase")]
enum BoundaryName {
    Wall,
    Inflow,
    Outflow,
    Stage,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBoundary {
    /// A tag name (string) or number (integer); checked in [`resolve_boundaries`].
    tag: toml::Value,
    kind: BoundaryName,
    hydrograph: Option<String>,
    q_scale: Option<f64>,
    sediment_volume: Option<f64>,
    cv: Option<f64>,
    stage: Option<f64>,
    slip: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawParticles {
    density: Option<f64>,
    file: Option<String>,
    #[serde(default)]
    list: Vec<RawParticle>,
    #[serde(default)]
    source: Vec<RawSource>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawParticle {
    x: f64,
    y: f64,
    z: Option<f64>,
    d: f64,
    density: Option<f64>,
    velocity: Option<[f64; 3]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSource {
    start: Option<f64>,
    interval: f64,
    batches: usize,
    count: usize,
    diameter: [f64; 2],
    density: Option<f64>,
    polygon: Vec<[f64; 2]>,
    seed: u64,
    with_flow: Option<bool>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDem {
    stiffness: Option<f64>,
    contact_duration: Option<f64>,
    restitution: f64,
    friction: f64,
    wall_friction: Option<f64>,
    drag: Option<DragLaw>,
    substep_factor: Option<f64>,
    coupling: Option<Coupling>,
    rest_speed: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawProbe {
    name: String,
    x: f64,
    y: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRun {
    end_time: f64,
    output_interval: f64,
    precision: Option<Precision>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOutput {
    vtk: Option<bool>,
    png: Option<bool>,
    asc: Option<bool>,
    raster_cell: Option<f64>,
    arrival_depth: Option<f64>,
    speed_depth: Option<f64>,
}

// ---------------------------------------------------------------------------------------
// Resolved scene.
// ---------------------------------------------------------------------------------------

/// Form of the momentum equations.
#[derive(Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum MomentumForm {
    /// Carry q = H u (methods: well balanced, correct shocks). Default.
    #[default]
    Conservative,
    /// The paper's velocity form (eqs 2-3).
    Velocity,
    /// q = H u with donor-cell momentum transfers (robust for fast, steep and receding
    /// fronts, more diffusive; `docs/stability.md`).
    #[serde(rename = "conservative-donor")]
    ConservativeDonor,
}

/// Scalar backend of the run.
#[derive(Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// IEEE double with libm.
    #[default]
    F64,
    /// IEEE single with libm.
    F32,
    /// Single with micromath approximations.
    Fast32,
}

impl Precision {
    /// Name as in scene files and `--precision`.
    pub fn name(self) -> &'static str {
        match self {
            Precision::F64 => "f64",
            Precision::F32 => "f32",
            Precision::Fast32 => "fast32",
        }
    }

    /// Parses `f64|f32|fast32`.
    pub fn parse(s: &str) -> Option<Precision> {
        match s {
            "f64" => Some(Precision::F64),
            "f32" => Some(Precision::F32),
            "fast32" => Some(Precision::Fast32),
            _ => None,
        }
    }
}

/// Particle drag law.
#[derive(Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum DragLaw {
    /// Schiller–Naumann with the Ansley–Smith Bingham Reynolds number (methods §6). Default.
    #[default]
    AnsleySmith,
    /// Schiller–Naumann with the Newtonian Reynolds number.
    SchillerNaumann,
    /// No drag.
    None,
}

/// Fluid–particle coupling.
#[derive(Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Coupling {
    /// Particles feel the fluid and the fluid feels the particles (paper eq 4). Default.
    #[default]
    TwoWay,
    /// Particles feel the fluid only.
    OneWay,
}

/// Where the mesh came from.
#[derive(Clone, Debug, PartialEq)]
pub enum MeshSource {
    /// Read from a file (absolute or relative to the working directory).
    File(PathBuf),
    /// [`generate::strip`].
    Strip(StripParams),
    /// [`generate::flume`].
    Flume(FlumeParams),
    /// [`generate::caraballeda_fan`].
    Caraballeda(FanParams),
}

/// Fluid parameters, SI.
#[derive(Clone, Debug, PartialEq)]
pub struct FluidParams {
    /// The friction law with its parameters (ρ kg/m³, μ Pa·s, τy Pa, n s/m^{1/3}).
    pub rheology: Rheology<f64>,
    /// Volume concentration the properties were derived from, if any (fraction).
    pub cv: Option<f64>,
    /// Minimum depth separating wet from dry, m (resolved from `h_min_relative`).
    pub h_min: f64,
    /// Wall slip fraction (1 = free slip, 0 = no slip; paper 0.9).
    pub wall_slip: f64,
    /// Selective lumping parameter e (1 = consistent mass).
    pub lumping: f64,
    /// Lapidus viscosity coefficient c (0 = off).
    pub lapidus: f64,
    /// Courant number of the fluid time step.
    pub courant: f64,
    /// Momentum form.
    pub momentum: MomentumForm,
}

/// Nodal initial state.
#[derive(Clone, Debug, PartialEq)]
pub struct InitialState {
    /// Depth per node, m.
    pub h: Vec<f64>,
    /// Velocity x per node, m/s.
    pub u: Vec<f64>,
    /// Velocity y per node, m/s.
    pub v: Vec<f64>,
    /// Mean depth over wet nodes (h > 0), m; 0 when dry.
    pub mean_depth: f64,
    /// Volume of the nodal depths with lumped (area/3) weights, m³.
    pub volume: f64,
    /// The flume release, if the scene asked for one (its `volume` is the exact volume
    /// behind the gate at that stage, whichever fit was asked for).
    pub release: Option<ReleaseLevel>,
}

/// What a boundary tag does.
#[derive(Clone, Debug, PartialEq)]
pub enum BoundaryCondition {
    /// A wall with this slip fraction (the fluid's `wall_slip` unless overridden).
    Wall {
        /// Slip fraction in [0, 1].
        slip: f64,
    },
    /// Inflow with a hydrograph (Q already multiplied by `q_scale`, or scaled so that
    /// the delivered sediment volume is `sediment_volume`).
    Inflow {
        /// The hydrograph, m³/s against s.
        hydrograph: HydrographTable,
        /// Constant concentration when the hydrograph has no `Cv` column (fraction).
        cv: Option<f64>,
    },
    /// Free outflow.
    Outflow,
    /// Imposed free-surface elevation, m.
    Stage(f64),
}

/// One boundary entry.
#[derive(Clone, Debug, PartialEq)]
pub struct Boundary {
    /// The mesh tag.
    pub tag: u32,
    /// Its name, if the mesh names it.
    pub name: Option<String>,
    /// The condition.
    pub condition: BoundaryCondition,
}

/// A particle to create.
#[derive(Clone, Debug, PartialEq)]
pub struct ParticleInit {
    /// Identifier (unique).
    pub id: u64,
    /// Release time, s (0 for the initial particles).
    pub time: f64,
    /// Position x, m.
    pub x: f64,
    /// Position y, m.
    pub y: f64,
    /// Position z, m (`None`: the solver places it on the bed).
    pub z: Option<f64>,
    /// Diameter, m.
    pub d: f64,
    /// Density, kg/m³.
    pub density: f64,
    /// Velocity, m/s.
    pub v: [f64; 3],
    /// Released with the local depth-averaged fluid velocity instead of `v`
    /// (`with_flow = true` in a `[[particles.source]]`; see `release::with_flow`).
    pub with_flow: bool,
}

/// How the contact stiffness is set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Stiffness {
    /// A constant normal stiffness K_N, N/m.
    Constant(f64),
    /// A contact duration t_c, s: K_N = m*(π² + ln²e)/t_c² per contact (methods §5).
    ContactDuration(f64),
}

/// DEM parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct DemParams {
    /// Contact stiffness.
    pub stiffness: Stiffness,
    /// Coefficient of restitution e in (0, 1].
    pub restitution: f64,
    /// Particle–particle friction coefficient μ_f.
    pub friction: f64,
    /// Particle–wall and particle–bed friction coefficient.
    pub wall_friction: f64,
    /// Drag law.
    pub drag: DragLaw,
    /// DEM steps per contact duration (Δt_DEM = t_c / factor).
    pub substep_factor: f64,
    /// Coupling.
    pub coupling: Coupling,
    /// Rest (sleep) speed, m/s: a boulder drifting less than this on average, in contact,
    /// in fluid slower than this (or dry), for 0.5 s is frozen until woken (kernel
    /// `DemParams::rest_speed`); 0 disables resting. Default 0.01.
    pub rest_speed: f64,
}

/// A named probe point.
#[derive(Clone, Debug, PartialEq)]
pub struct Probe {
    /// Name (unique).
    pub name: String,
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// The triangle holding it and its weights.
    pub at: Located,
}

/// Run settings.
#[derive(Clone, Debug, PartialEq)]
pub struct RunParams {
    /// End time, s.
    pub end_time: f64,
    /// Output interval, s.
    pub output_interval: f64,
    /// Scalar backend.
    pub precision: Precision,
}

/// Output settings.
#[derive(Clone, Debug, PartialEq)]
pub struct OutputParams {
    /// Write VTK snapshots and the `.pvd` series.
    pub vtk: bool,
    /// Write PNG pictures.
    pub png: bool,
    /// Write ESRI ASCII hazard grids.
    pub asc: bool,
    /// Cell size of the hazard grids and pictures, m.
    pub raster_cell: f64,
    /// Depth above which a node counts as reached (arrival time, front), m.
    pub arrival_depth: f64,
    /// Depth above which a node's speed counts towards its maximum speed, m. Thin
    /// fronts carry the least accurate velocities of a depth-averaged model (|q|/H with
    /// H → 0), so a hazard map of speeds uses a larger threshold than arrival.
    pub speed_depth: f64,
}

/// Sizes that the kernel's storage is allocated from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SceneSizes {
    /// Nodes.
    pub nodes: usize,
    /// Triangles.
    pub triangles: usize,
    /// Tagged boundary edges.
    pub boundary_edges: usize,
    /// Particles ever alive (initial plus every timed release); 0 means the fluid-only path.
    pub particle_capacity: usize,
    /// Probes.
    pub probes: usize,
}

/// A resolved scene: everything the run needs, in plain f64 host data.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// The scene file.
    pub file: PathBuf,
    /// Name (the file stem if not given).
    pub name: String,
    /// Free text.
    pub description: String,
    /// Where the mesh came from.
    pub mesh_source: MeshSource,
    /// The mesh with the topography applied and the tag names.
    pub mesh: HostMesh,
    /// Fluid.
    pub fluid: FluidParams,
    /// Initial state.
    pub initial: InitialState,
    /// Boundary conditions, in tag order; tags not listed are walls.
    pub boundaries: Vec<Boundary>,
    /// Particles, initial ones first then timed releases in time order.
    pub particles: Vec<ParticleInit>,
    /// DEM parameters (present exactly when there are particles).
    pub dem: Option<DemParams>,
    /// Probes.
    pub probes: Vec<Probe>,
    /// Run settings.
    pub run: RunParams,
    /// Output settings.
    pub output: OutputParams,
}

/// The embedded default scene: the paper's Experiment 2 (`fixtures/io/exp2.toml`),
/// which references no other file.
pub const DEFAULT_SCENE_TOML: &str = include_str!("../../fixtures/io/exp2.toml");

/// Name that the embedded default scene carries in error messages.
pub const DEFAULT_SCENE_NAME: &str = "<embedded exp2.toml>";

impl Scene {
    /// Resolves the embedded default scene ([`DEFAULT_SCENE_TOML`]).
    pub fn default_scene() -> Result<Scene> {
        Scene::from_toml(Path::new(DEFAULT_SCENE_NAME), DEFAULT_SCENE_TOML)
    }

    /// Reads and resolves a scene file.
    pub fn load(path: &Path) -> Result<Scene> {
        let text = read_text(path)?;
        Scene::from_toml(path, &text)
    }

    /// Resolves a scene from its text; `path` names it in errors and anchors relative
    /// paths.
    pub fn from_toml(path: &Path, text: &str) -> Result<Scene> {
        let raw: RawScene = toml::from_str(text).map_err(|e| toml_error(path, text, &e))?;
        resolve(path, raw).map_err(|e| with_key_line(path, text, e))
    }

    /// Sizes for storage.
    pub fn sizes(&self) -> SceneSizes {
        SceneSizes {
            nodes: self.mesh.node_count(),
            triangles: self.mesh.triangles.len(),
            boundary_edges: self.mesh.boundary.len(),
            particle_capacity: self.particles.len(),
            probes: self.probes.len(),
        }
    }

    /// A human-readable account of the scene: mesh, quality, physics, sizes (for
    /// `debrisflow info SCENE`). Storage bytes per precision are the kernel's to add.
    pub fn describe(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let q = self.mesh.quality();
        let sz = self.sizes();
        let _ = writeln!(s, "scene: {} ({})", self.name, self.file.display());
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
        for (tag, n) in self.mesh.tag_counts() {
            let name = self.mesh.tag_names.get(&tag).map_or("", |s| s.as_str());
            let bc = self.boundaries.iter().find(|b| b.tag == tag).map_or(
                "wall (default)".to_string(),
                |b| match &b.condition {
                    BoundaryCondition::Wall { slip } => format!("wall, slip {slip}"),
                    BoundaryCondition::Inflow { hydrograph, .. } => {
                        format!(
                            "inflow, {:.6e} m^3 over {} samples",
                            hydrograph.volume(),
                            hydrograph.t.len()
                        )
                    }
                    BoundaryCondition::Outflow => "free outflow".into(),
                    BoundaryCondition::Stage(z) => format!("stage {z} m"),
                },
            );
            let _ = writeln!(s, "  tag {tag} {name}: {n} edges, {bc}");
        }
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
        let f = &self.fluid;
        let _ = writeln!(
            s,
            "  h_min {:.6e} m, wall slip {}, lumping e {}, Lapidus c {}, Courant {}, momentum {:?}",
            f.h_min, f.wall_slip, f.lumping, f.lapidus, f.courant, f.momentum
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
        match &self.dem {
            None => {
                let _ = writeln!(s, "particles: none (fluid-only path, no particle storage)");
            }
            Some(d) => {
                let _ = writeln!(
                    s,
                    "particles: capacity {} ({} at t = 0); DEM {:?}, e {}, friction {}, drag {:?}, coupling {:?}",
                    sz.particle_capacity,
                    self.initial_particles().count(),
                    d.stiffness,
                    d.restitution,
                    d.friction,
                    d.drag,
                    d.coupling
                );
            }
        }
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

    /// The particles present at t = 0.
    pub fn initial_particles(&self) -> impl Iterator<Item = &ParticleInit> {
        self.particles.iter().filter(|p| p.time == 0.0)
    }
}

/// Adds the line of the key to a key error about this scene file.
fn with_key_line(path: &Path, text: &str, mut e: InputError) -> InputError {
    if e.file != path {
        return e;
    }
    if let InputLocation::Key(k) = &e.location {
        if let Some(line) = key_line(text, k) {
            e.location = InputLocation::KeyLine(k.clone(), line);
        }
    }
    e
}

/// The 1-based line of a dotted key like `boundary[1].tag` in a TOML text, or of the
/// deepest enclosing table or array entry present when the key itself is absent.
pub fn key_line(text: &str, key: &str) -> Option<usize> {
    use toml::de::{DeTable, DeValue};
    let doc = DeTable::parse(text).ok()?;
    let mut table: &DeTable<'_> = doc.get_ref();
    let mut span: Option<std::ops::Range<usize>> = None;
    for seg in key.split('.') {
        let (name, idx) = match seg.find('[') {
            Some(b) => (
                &seg[..b],
                seg[b + 1..].trim_end_matches(']').parse::<usize>().ok(),
            ),
            None => (seg, None),
        };
        let Some((k, v)) = table.get_key_value(name) else {
            break;
        };
        span = Some(k.span());
        let mut v = v;
        if let Some(i) = idx {
            match v.get_ref() {
                DeValue::Array(a) if i < a.len() => {
                    v = &a[i];
                    span = Some(v.span());
                }
                _ => break,
            }
        }
        match v.get_ref() {
            DeValue::Table(t) => table = t,
            _ => break,
        }
    }
    let start = span?.start.min(text.len());
    Some(text[..start].matches('\n').count() + 1)
}

fn toml_error(path: &Path, text: &str, e: &toml::de::Error) -> InputError {
    let location = match e.span() {
        Some(span) => {
            let upto = &text[..span.start.min(text.len())];
            let line = upto.matches('\n').count() + 1;
            let col = upto.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
            InputLocation::LineCol(line, col)
        }
        None => InputLocation::File,
    };
    InputError {
        file: path.to_path_buf(),
        location,
        message: e.message().trim().to_string(),
    }
}

// ---------------------------------------------------------------------------------------
// Resolution.
// ---------------------------------------------------------------------------------------

struct Ctx<'a> {
    file: &'a Path,
    dir: PathBuf,
}

impl Ctx<'_> {
    fn err(&self, key: &str, msg: impl Into<String>) -> InputError {
        InputError::key(self.file, key, msg)
    }

    fn path(&self, p: &str) -> PathBuf {
        let p = Path::new(p);
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.dir.join(p)
        }
    }

    /// A finite value in `[lo, hi]` (bounds inclusive unless the flags say otherwise).
    // Eight plain arguments read better at the many call sites than a bounds struct.
    #[allow(clippy::too_many_arguments)]
    fn range(
        &self,
        key: &str,
        v: f64,
        lo: f64,
        hi: f64,
        lo_open: bool,
        hi_open: bool,
        unit: &str,
    ) -> Result<f64> {
        let ok = v.is_finite()
            && if lo_open { v > lo } else { v >= lo }
            && if hi_open { v < hi } else { v <= hi };
        if ok {
            Ok(v)
        } else {
            let l = if lo_open { "(" } else { "[" };
            let h = if hi_open { ")" } else { "]" };
            let hs = if hi.is_infinite() {
                "inf".to_string()
            } else {
                hi.to_string()
            };
            Err(self.err(
                key,
                format!("expected a value in {l}{lo}, {hs}{h} {unit}, found {v}"),
            ))
        }
    }

    fn positive(&self, key: &str, v: f64, unit: &str) -> Result<f64> {
        self.range(key, v, 0.0, f64::INFINITY, true, true, unit)
    }

    fn unused(&self, key: &str, present: bool, why: &str) -> Result<()> {
        if present {
            Err(self.err(key, format!("not used {why}; remove it")))
        } else {
            Ok(())
        }
    }
}

fn resolve(path: &Path, raw: RawScene) -> Result<Scene> {
    let cx = Ctx {
        file: path,
        dir: path.parent().map(Path::to_path_buf).unwrap_or_default(),
    };
    let (mesh_source, mut mesh) = resolve_mesh(&cx, &raw.mesh)?;
    resolve_topography(&cx, raw.topography.as_ref(), &mesh_source, &mut mesh)?;
    let locator = PointLocator::new(&mesh);

    let initial = resolve_initial(&cx, raw.initial.as_ref(), &mesh_source, &mesh)?;
    let fluid = resolve_fluid(&cx, &raw.fluid, &initial)?;
    let boundaries = resolve_boundaries(&cx, &raw.boundary, &mesh, fluid.wall_slip)?;
    let particles = resolve_particles(&cx, raw.particles.as_ref(), &locator)?;
    let dem = match (&raw.dem, particles.is_empty()) {
        (Some(d), false) => Some(resolve_dem(&cx, d)?),
        (None, false) => {
            return Err(cx.err("dem", "the scene has particles: a [dem] table is required"))
        }
        (Some(_), true) => {
            return Err(cx.err(
                "dem",
                "the scene has no particles: remove [dem] or add [particles]",
            ))
        }
        (None, true) => None,
    };
    let mut probes = Vec::new();
    let mut names = BTreeSet::new();
    for (k, p) in raw.probe.iter().enumerate() {
        let key = format!("probe[{k}]");
        if p.name.is_empty() || !names.insert(p.name.clone()) {
            return Err(cx.err(
                &format!("{key}.name"),
                format!("expected a unique non-empty name, found `{}`", p.name),
            ));
        }
        let at = locate(&cx, &locator, &key, p.x, p.y)?;
        probes.push(Probe {
            name: p.name.clone(),
            x: p.x,
            y: p.y,
            at,
        });
    }
    let run = RawRunResolved::resolve(&cx, &raw.run)?;
    let q = mesh.quality();
    let o = raw.output.as_ref();
    let arrival_depth = match o.and_then(|o| o.arrival_depth) {
        Some(c) => cx.positive("output.arrival_depth", c, "m")?,
        None => fluid.h_min.max(1e-3 * initial.mean_depth),
    };
    let output = OutputParams {
        vtk: o.and_then(|o| o.vtk).unwrap_or(true),
        png: o.and_then(|o| o.png).unwrap_or(true),
        asc: o.and_then(|o| o.asc).unwrap_or(true),
        raster_cell: {
            let c = match o.and_then(|o| o.raster_cell) {
                Some(c) => cx.positive("output.raster_cell", c, "m")?,
                None => 0.5 * q.mean_edge,
            };
            let (x0, y0, x1, y1) = mesh.bbox();
            let cells = ((x1 - x0) / c + 1.0) * ((y1 - y0) / c + 1.0);
            if cells > 5e7 {
                return Err(cx.err(
                    "output.raster_cell",
                    format!(
                        "{c} m gives about {cells:.3e} raster cells (limit 5e7): use a larger cell"
                    ),
                ));
            }
            c
        },
        arrival_depth,
        speed_depth: match o.and_then(|o| o.speed_depth) {
            Some(c) => cx.positive("output.speed_depth", c, "m")?,
            None => 10.0 * arrival_depth,
        },
    };
    let name = raw.name.clone().unwrap_or_else(|| {
        path.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    });
    Ok(Scene {
        file: path.to_path_buf(),
        name,
        description: raw.description.clone().unwrap_or_default(),
        mesh_source,
        mesh,
        fluid,
        initial,
        boundaries,
        particles,
        dem,
        probes,
        run,
        output,
    })
}

struct RawRunResolved;

impl RawRunResolved {
    fn resolve(cx: &Ctx<'_>, r: &RawRun) -> Result<RunParams> {
        let end_time = cx.positive("run.end_time", r.end_time, "s")?;
        let output_interval = cx.range(
            "run.output_interval",
            r.output_interval,
            0.0,
            end_time,
            true,
            false,
            "s (at most end_time)",
        )?;
        if end_time / output_interval > 1e6 {
            return Err(cx.err(
                "run.output_interval",
                "more than 1e6 output times: increase output_interval",
            ));
        }
        Ok(RunParams {
            end_time,
            output_interval,
            precision: r.precision.unwrap_or_default(),
        })
    }
}

fn locate(cx: &Ctx<'_>, loc: &PointLocator<'_>, key: &str, x: f64, y: f64) -> Result<Located> {
    if !(x.is_finite() && y.is_finite()) {
        return Err(cx.err(key, "expected finite coordinates"));
    }
    loc.locate(x, y)
        .ok_or_else(|| cx.err(key, format!("point ({x}, {y}) is outside the mesh")))
}

fn resolve_mesh(cx: &Ctx<'_>, m: &RawMesh) -> Result<(MeshSource, HostMesh)> {
    let given = [
        m.file.is_some(),
        m.strip.is_some(),
        m.flume.is_some(),
        m.caraballeda.is_some(),
    ];
    if given.iter().filter(|g| **g).count() != 1 {
        return Err(cx.err(
            "mesh",
            "expected exactly one of `file`, [mesh.strip], [mesh.flume], [mesh.caraballeda]",
        ));
    }
    let gen_err = |key: &str, e: String| cx.err(key, e);
    let (src, mut mesh) = if let Some(f) = &m.file {
        let p = cx.path(f);
        let mesh = read_mesh(&p)?;
        (MeshSource::File(p), mesh)
    } else if let Some(s) = &m.strip {
        let d = SideTags::default();
        let p = StripParams {
            x0: s.x0,
            y0: s.y0,
            lx: s.lx,
            ly: s.ly,
            nx: s.nx,
            ny: s.ny,
            tags: SideTags {
                left: s.left.clone().unwrap_or(d.left),
                right: s.right.clone().unwrap_or(d.right),
                bottom: s.bottom.clone().unwrap_or(d.bottom),
                top: s.top.clone().unwrap_or(d.top),
            },
        };
        let mesh = generate::strip(&p).map_err(|e| gen_err("mesh.strip", e))?;
        (MeshSource::Strip(p), mesh)
    } else if let Some(f) = &m.flume {
        let d = FlumeParams::default();
        let p = FlumeParams {
            slope_deg: f.slope_deg,
            h: f.h,
            channel_length: f.channel_length.unwrap_or(d.channel_length),
            channel_width: f.channel_width.unwrap_or(d.channel_width),
            reservoir_length: f.reservoir_length.unwrap_or(d.reservoir_length),
            platform_length: f.platform_length.unwrap_or(d.platform_length),
            platform_width: f.platform_width.unwrap_or(d.platform_width),
            platform_edges: match f.platform_edges {
                Some(EdgesName::Wall) => PlatformEdges::Wall,
                _ => PlatformEdges::Open,
            },
            lengths_along_bed: f.lengths_along_bed.unwrap_or(false),
        };
        let mesh = generate::flume(&p).map_err(|e| gen_err("mesh.flume", e))?;
        (MeshSource::Flume(p), mesh)
    } else if let Some(f) = &m.caraballeda {
        let d = FanParams::default();
        let p = FanParams {
            length: f.length.unwrap_or(d.length),
            width: f.width.unwrap_or(d.width),
            h: f.h.unwrap_or(d.h),
            central_slope_deg: f.central_slope_deg.unwrap_or(d.central_slope_deg),
            channel_slope_deg: f.channel_slope_deg.unwrap_or(d.channel_slope_deg),
            channel_angle_deg: f.channel_angle_deg.unwrap_or(d.channel_angle_deg),
            channel_width: f.channel_width.unwrap_or(d.channel_width),
            apex_depth: f.apex_depth.unwrap_or(d.apex_depth),
            channel_depth: f.channel_depth.unwrap_or(d.channel_depth),
            taper_length: f.taper_length.unwrap_or(d.taper_length),
            bank_slope: f.bank_slope.unwrap_or(d.bank_slope),
            inflow_width: f.inflow_width.unwrap_or(d.inflow_width),
            rim_height: f.rim_height.unwrap_or(d.rim_height),
            rim_width: f.rim_width.unwrap_or(d.rim_width),
        };
        let mesh = generate::caraballeda_fan(&p).map_err(|e| gen_err("mesh.caraballeda", e))?;
        (MeshSource::Caraballeda(p), mesh)
    } else {
        return Err(cx.err("mesh", "no mesh given"));
    };
    if let Some(names) = &m.tag_names {
        let used = mesh.tag_counts();
        for (name, tag) in names {
            if !used.contains_key(tag) {
                return Err(cx.err(
                    &format!("mesh.tag_names.{name}"),
                    format!(
                        "tag {tag} is not on any boundary edge of the mesh (tags used: {:?})",
                        used.keys().collect::<Vec<_>>()
                    ),
                ));
            }
            if let Some(old) = mesh.tag_names.get(tag) {
                if old != name {
                    return Err(cx.err(
                        &format!("mesh.tag_names.{name}"),
                        format!("tag {tag} is already named `{old}` by the mesh"),
                    ));
                }
            }
        }
        mesh.name_tags(names);
    }
    Ok((src, mesh))
}

fn resolve_topography(
    cx: &Ctx<'_>,
    t: Option<&RawTopo>,
    src: &MeshSource,
    mesh: &mut HostMesh,
) -> Result<()> {
    let Some(t) = t else { return Ok(()) };
    let k = "topography";
    let not = |name: &str, present: bool, kind: &str| {
        cx.unused(
            &format!("topography.{name}"),
            present,
            &format!("by kind = \"{kind}\""),
        )
    };
    let topo = match t.kind {
        TopoKind::Mesh => {
            for (n, p) in [
                ("z0", t.z0.is_some()),
                ("dzdx", t.dzdx.is_some()),
                ("dzdy", t.dzdy.is_some()),
                ("x", t.x.is_some()),
                ("fall", t.fall.is_some()),
                ("slope_deg", t.slope_deg.is_some()),
                ("z_end", t.z_end.is_some()),
                ("file", t.file.is_some()),
            ] {
                not(n, p, "mesh")?;
            }
            Topography::Nodal
        }
        TopoKind::Plane => {
            for (n, p) in [
                ("x", t.x.is_some()),
                ("fall", t.fall.is_some()),
                ("slope_deg", t.slope_deg.is_some()),
                ("z_end", t.z_end.is_some()),
                ("file", t.file.is_some()),
            ] {
                not(n, p, "plane")?;
            }
            Topography::Plane {
                z0: t.z0.unwrap_or(0.0),
                dzdx: t.dzdx.unwrap_or(0.0),
                dzdy: t.dzdy.unwrap_or(0.0),
            }
        }
        TopoKind::Piecewise => {
            for (n, p) in [
                ("z0", t.z0.is_some()),
                ("dzdx", t.dzdx.is_some()),
                ("dzdy", t.dzdy.is_some()),
                ("file", t.file.is_some()),
            ] {
                not(n, p, "piecewise")?;
            }
            let x = t.x.clone().ok_or_else(|| {
                cx.err(
                    "topography.x",
                    "kind = \"piecewise\" needs the breakpoints `x` (m)",
                )
            })?;
            let fall = match (&t.fall, &t.slope_deg) {
                (Some(f), None) => f.clone(),
                (None, Some(a)) => a.iter().map(|d| libm::tan(d.to_radians())).collect(),
                _ => return Err(cx.err(
                    "topography.fall",
                    "give exactly one of `fall` (m/m) or `slope_deg` (degrees), one per interval",
                )),
            };
            Topography::PiecewiseX {
                x,
                fall,
                z_end: t.z_end.unwrap_or(0.0),
            }
        }
        TopoKind::Asc => {
            for (n, p) in [
                ("z0", t.z0.is_some()),
                ("dzdx", t.dzdx.is_some()),
                ("dzdy", t.dzdy.is_some()),
                ("x", t.x.is_some()),
                ("fall", t.fall.is_some()),
                ("slope_deg", t.slope_deg.is_some()),
                ("z_end", t.z_end.is_some()),
            ] {
                not(n, p, "asc")?;
            }
            let f = t.file.as_ref().ok_or_else(|| {
                cx.err("topography.file", "kind = \"asc\" needs the raster `file`")
            })?;
            Topography::Grid(read_asc(&cx.path(f))?)
        }
    };
    if !matches!(topo, Topography::Nodal)
        && matches!(src, MeshSource::Flume(_) | MeshSource::Caraballeda(_))
    {
        return Err(cx.err(k, "the flume and caraballeda generators set their own bed: use kind = \"mesh\" or omit [topography]"));
    }
    topo.validate(cx.file, k)?;
    topo.apply(mesh)
}

/// Whether (px, py) is inside the polygon or on its boundary (within `tol`, m).
pub fn point_in_polygon(poly: &[[f64; 2]], px: f64, py: f64, tol: f64) -> bool {
    let n = poly.len();
    let mut inside = false;
    for i in 0..n {
        let [x1, y1] = poly[i];
        let [x2, y2] = poly[(i + 1) % n];
        // On the edge?
        let (dx, dy) = (x2 - x1, y2 - y1);
        let len2 = dx * dx + dy * dy;
        let t = if len2 > 0.0 {
            (((px - x1) * dx + (py - y1) * dy) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (cx, cy) = (x1 + t * dx, y1 + t * dy);
        if ((px - cx) * (px - cx) + (py - cy) * (py - cy)).sqrt() <= tol {
            return true;
        }
        if (y1 > py) != (y2 > py) && px < x1 + (py - y1) * dx / dy {
            inside = !inside;
        }
    }
    inside
}

fn check_polygon(cx: &Ctx<'_>, key: &str, poly: &[[f64; 2]]) -> Result<f64> {
    if poly.len() < 3 {
        return Err(cx.err(
            key,
            format!(
                "expected a polygon of at least 3 [x, y] points, found {}",
                poly.len()
            ),
        ));
    }
    if !poly.iter().flatten().all(|v| v.is_finite()) {
        return Err(cx.err(key, "polygon coordinates must be finite"));
    }
    let area: f64 = (0..poly.len())
        .map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
            0.5 * (a[0] * b[1] - b[0] * a[1])
        })
        .sum();
    if area == 0.0 {
        return Err(cx.err(key, "polygon has zero area"));
    }
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in poly {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    // On-boundary tolerance: 1e-9 of the polygon's size.
    Ok(1e-9 * (hi[0] - lo[0]).max(hi[1] - lo[1]))
}

fn resolve_initial(
    cx: &Ctx<'_>,
    init: Option<&RawInitial>,
    src: &MeshSource,
    mesh: &HostMesh,
) -> Result<InitialState> {
    let n = mesh.node_count();
    let mut st = InitialState {
        h: vec![0.0; n],
        u: vec![0.0; n],
        v: vec![0.0; n],
        mean_depth: 0.0,
        volume: 0.0,
        release: None,
    };
    if let Some(init) = init {
        for (k, r) in init.region.iter().enumerate() {
            let key = format!("initial.region[{k}]");
            let tol = check_polygon(cx, &format!("{key}.polygon"), &r.polygon)?;
            let vel = r.velocity.unwrap_or([0.0, 0.0]);
            if !vel.iter().all(|v| v.is_finite()) {
                return Err(cx.err(&format!("{key}.velocity"), "expected finite [u, v] in m/s"));
            }
            let fill: Box<dyn Fn(usize) -> f64> =
                match (r.depth, r.stage) {
                    (Some(d), None) => {
                        let d = cx.range(
                            &format!("{key}.depth"),
                            d,
                            0.0,
                            f64::INFINITY,
                            false,
                            true,
                            "m",
                        )?;
                        Box::new(move |_| d)
                    }
                    (None, Some(s)) => {
                        if !s.is_finite() {
                            return Err(
                                cx.err(&format!("{key}.stage"), "expected a finite elevation in m")
                            );
                        }
                        Box::new(move |i| (s - mesh.z[i]).max(0.0))
                    }
                    _ => return Err(cx.err(
                        &key,
                        "give exactly one of `depth` (m) or `stage` (free-surface elevation, m)",
                    )),
                };
            let mut hit = 0;
            for i in 0..n {
                if point_in_polygon(&r.polygon, mesh.x[i], mesh.y[i], tol) {
                    st.h[i] = fill(i);
                    st.u[i] = vel[0];
                    st.v[i] = vel[1];
                    hit += 1;
                }
            }
            if hit == 0 {
                return Err(cx.err(&format!("{key}.polygon"), "holds no mesh node"));
            }
        }
        if let Some(rel) = &init.release {
            let MeshSource::Flume(fp) = src else {
                return Err(cx.err("initial.release", "a release by volume needs the flume generator ([mesh.flume]); use [[initial.region]] otherwise"));
            };
            let mut level = fp
                .release_level(rel.volume_litres)
                .map_err(|e| cx.err("initial.release.volume_litres", e))?;
            let poly = fp.reservoir_polygon();
            let tol = 1e-9 * fp.channel_length;
            let inside: Vec<usize> = (0..n)
                .filter(|&i| point_in_polygon(&poly, mesh.x[i], mesh.y[i], tol))
                .collect();
            if rel.fit == Some(ReleaseFit::Nodal) {
                level = fit_nodal(fp, mesh, &inside, rel.volume_litres * 1e-3, level.stage);
            }
            for &i in &inside {
                st.h[i] = (level.stage - mesh.z[i]).max(0.0);
                st.u[i] = 0.0;
                st.v[i] = 0.0;
            }
            st.release = Some(level);
        }
    }
    let wet: Vec<f64> = st.h.iter().copied().filter(|h| *h > 0.0).collect();
    st.mean_depth = if wet.is_empty() {
        0.0
    } else {
        wet.iter().sum::<f64>() / wet.len() as f64
    };
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let a = mesh.signed_area(t).abs() / 3.0;
        st.volume += tri.iter().map(|&i| a * st.h[i as usize]).sum::<f64>();
    }
    Ok(st)
}

/// The stage at which the lumped nodal volume of the reservoir nodes equals `target`
/// (m³), by bisection (the volume is monotone in the stage).
fn fit_nodal(
    fp: &FlumeParams,
    mesh: &HostMesh,
    inside: &[usize],
    target: f64,
    guess: f64,
) -> ReleaseLevel {
    // Lumped weight of each node: a third of the areas of its triangles.
    let mut w = vec![0.0; mesh.node_count()];
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let a = mesh.signed_area(t).abs() / 3.0;
        for &i in tri {
            w[i as usize] += a;
        }
    }
    let vol = |stage: f64| -> f64 {
        inside
            .iter()
            .map(|&i| w[i] * (stage - mesh.z[i]).max(0.0))
            .sum()
    };
    let zmin = inside
        .iter()
        .map(|&i| mesh.z[i])
        .fold(f64::INFINITY, f64::min);
    let area: f64 = inside.iter().map(|&i| w[i]).sum();
    let (mut lo, mut hi) = (zmin, guess.max(zmin) + target / area.max(f64::MIN_POSITIVE));
    // At most 200 halvings: any f64 bracket collapses to adjacent floats before that.
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if vol(mid) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    ReleaseLevel {
        stage: hi,
        depth_at_gate: hi - fp.bed(fp.gate_x()),
        depth_at_back: (hi - fp.bed(0.0)).max(0.0),
        volume: fp.volume_below(hi),
    }
}

fn resolve_fluid(cx: &Ctx<'_>, f: &RawFluid, init: &InitialState) -> Result<FluidParams> {
    let density = cx.range("fluid.density", f.density, 0.0, 1e5, true, true, "kg/m^3")?;
    let manning_n = cx.range(
        "fluid.manning_n",
        f.manning_n.unwrap_or(0.0),
        0.0,
        1.0,
        false,
        true,
        "s/m^(1/3)",
    )?;
    let gravity = cx.range(
        "fluid.gravity",
        f.gravity.unwrap_or(GRAVITY),
        0.0,
        100.0,
        true,
        true,
        "m/s^2",
    )?;
    let law_given =
        f.alpha1.is_some() || f.beta1.is_some() || f.alpha2.is_some() || f.beta2.is_some();
    let kind = match f.rheology {
        RheologyName::Manning => RheologyKind::Manning,
        RheologyName::Newtonian => RheologyKind::Newtonian,
        RheologyName::Bingham => RheologyKind::Bingham,
        RheologyName::Cross => RheologyKind::Cross,
        RheologyName::BinghamSheet => RheologyKind::BinghamSheet,
    };
    let why = format!("by rheology = \"{}\"", kind.name());
    if kind == RheologyKind::Manning {
        cx.unused("fluid.viscosity", f.viscosity.is_some(), &why)?;
        cx.unused("fluid.yield_stress", f.yield_stress.is_some(), &why)?;
        cx.unused("fluid.cv", f.cv.is_some(), &why)?;
        if !(manning_n > 0.0) {
            return Err(cx.err(
                "fluid.manning_n",
                "rheology = \"manning\" needs manning_n > 0",
            ));
        }
    }
    if kind != RheologyKind::Cross {
        cx.unused("fluid.cross_mu0", f.cross_mu0.is_some(), &why)?;
        cx.unused("fluid.cross_mu_inf", f.cross_mu_inf.is_some(), &why)?;
        cx.unused("fluid.cross_kb", f.cross_kb.is_some(), &why)?;
    }
    if kind == RheologyKind::Newtonian {
        cx.unused("fluid.yield_stress", f.yield_stress.is_some(), &why)?;
    }
    if f.cv.is_none() && law_given {
        return Err(cx.err(
            "fluid.alpha1",
            "alpha1/beta1/alpha2/beta2 are used only with `cv`",
        ));
    }
    let (viscosity, yield_stress) = match f.cv {
        Some(cv) if kind != RheologyKind::Manning => {
            let cv = cx.range("fluid.cv", cv, 0.0, 1.0, true, true, "(volume fraction)")?;
            if f.viscosity.is_some() {
                return Err(cx.err("fluid.viscosity", "give either `cv` (properties from the concentration law) or `viscosity`, not both"));
            }
            if f.yield_stress.is_some() {
                return Err(cx.err(
                    "fluid.yield_stress",
                    "give either `cv` or `yield_stress`, not both",
                ));
            }
            let d = ConcentrationLaw::PAPER_KAOLINITE;
            let law = ConcentrationLaw {
                alpha1: cx.positive("fluid.alpha1", f.alpha1.unwrap_or(d.alpha1), "Pa s")?,
                beta1: cx.range(
                    "fluid.beta1",
                    f.beta1.unwrap_or(d.beta1),
                    -1e3,
                    1e3,
                    false,
                    false,
                    "",
                )?,
                alpha2: cx.positive("fluid.alpha2", f.alpha2.unwrap_or(d.alpha2), "Pa")?,
                beta2: cx.range(
                    "fluid.beta2",
                    f.beta2.unwrap_or(d.beta2),
                    -1e3,
                    1e3,
                    false,
                    false,
                    "",
                )?,
            };
            let mu: f64 = law.viscosity(cv);
            let ty: f64 = if kind == RheologyKind::Newtonian {
                0.0
            } else {
                law.yield_stress(cv)
            };
            (mu, ty)
        }
        _ => {
            let mu = match (kind, f.viscosity) {
                (RheologyKind::Manning, _) => 0.0,
                (_, Some(m)) => {
                    cx.range("fluid.viscosity", m, 0.0, f64::INFINITY, true, true, "Pa s")?
                }
                (_, None) => {
                    return Err(cx.err(
                        "fluid.viscosity",
                        format!(
                            "rheology = \"{}\" needs `viscosity` (Pa s) or `cv`",
                            kind.name()
                        ),
                    ))
                }
            };
            let ty = match (kind, f.yield_stress) {
                (
                    RheologyKind::Bingham | RheologyKind::Cross | RheologyKind::BinghamSheet,
                    Some(t),
                ) => cx.range(
                    "fluid.yield_stress",
                    t,
                    0.0,
                    f64::INFINITY,
                    false,
                    true,
                    "Pa",
                )?,
                (
                    RheologyKind::Bingham | RheologyKind::Cross | RheologyKind::BinghamSheet,
                    None,
                ) => {
                    return Err(cx.err(
                        "fluid.yield_stress",
                        format!(
                            "rheology = \"{}\" needs `yield_stress` (Pa) or `cv`",
                            kind.name()
                        ),
                    ))
                }
                _ => 0.0,
            };
            (mu, ty)
        }
    };
    let mut rheology = match kind {
        RheologyKind::Manning => Rheology::manning(density, manning_n),
        RheologyKind::Newtonian => Rheology::newtonian(density, viscosity, manning_n),
        RheologyKind::Bingham => Rheology::bingham(density, viscosity, yield_stress, manning_n),
        RheologyKind::Cross => Rheology::cross(density, viscosity, yield_stress, manning_n),
        RheologyKind::BinghamSheet => {
            if !(viscosity > 0.0) {
                return Err(cx.err(
                    "fluid.viscosity",
                    "rheology = \"bingham-sheet\" needs a viscosity > 0 Pa s",
                ));
            }
            Rheology::bingham_sheet(density, viscosity, yield_stress, manning_n)
        }
    };
    rheology.gravity = gravity;
    if let Some(v) = f.cross_mu0 {
        rheology.cross_mu0 = cx.positive("fluid.cross_mu0", v, "Pa s")?;
        if f.cross_kb.is_none() && yield_stress > 0.0 {
            rheology.cross_kb = rheology.cross_mu0 / yield_stress;
        }
    }
    if let Some(v) = f.cross_mu_inf {
        rheology.cross_mu_inf = cx.range(
            "fluid.cross_mu_inf",
            v,
            0.0,
            f64::INFINITY,
            false,
            true,
            "Pa s",
        )?;
    }
    if let Some(v) = f.cross_kb {
        rheology.cross_kb = cx.range("fluid.cross_kb", v, 0.0, f64::INFINITY, false, true, "s")?;
    }
    if kind == RheologyKind::Cross && !(rheology.cross_kb > 0.0) {
        return Err(cx.err(
            "fluid.cross_kb",
            "cross needs K_B > 0: give yield_stress > 0 or cross_kb",
        ));
    }
    rheology
        .validate()
        .map_err(|e| cx.err("fluid", format!("{e}")))?;
    let h_min = match (f.h_min, f.h_min_relative) {
        (Some(h), None) => cx.positive("fluid.h_min", h, "m")?,
        (None, Some(r)) => {
            let r = cx.range("fluid.h_min_relative", r, 0.0, 1.0, true, true, "(fraction of the mean initial depth)")?;
            if !(init.mean_depth > 0.0) {
                return Err(cx.err("fluid.h_min_relative", "the scene starts dry, so there is no mean initial depth: give `h_min` in m"));
            }
            r * init.mean_depth
        }
        _ => return Err(cx.err("fluid.h_min", "give exactly one of `h_min` (m) or `h_min_relative` (fraction of the mean initial depth)")),
    };
    Ok(FluidParams {
        rheology,
        cv: f.cv,
        h_min,
        wall_slip: cx.range(
            "fluid.wall_slip",
            f.wall_slip.unwrap_or(0.9),
            0.0,
            1.0,
            false,
            false,
            "(fraction)",
        )?,
        lumping: cx.range(
            "fluid.lumping",
            f.lumping.unwrap_or(0.8),
            0.0,
            1.0,
            true,
            false,
            "",
        )?,
        lapidus: cx.range(
            "fluid.lapidus",
            f.lapidus.unwrap_or(0.0),
            0.0,
            100.0,
            false,
            false,
            "",
        )?,
        courant: cx.range(
            "fluid.courant",
            f.courant.unwrap_or(0.5),
            0.0,
            debrisflow_kernel::fluid::COURANT_MAX,
            true,
            false,
            "(linear stability limit 2.85)",
        )?,
        momentum: f.momentum.unwrap_or_default(),
    })
}

fn resolve_boundaries(
    cx: &Ctx<'_>,
    bs: &[RawBoundary],
    mesh: &HostMesh,
    wall_slip: f64,
) -> Result<Vec<Boundary>> {
    let used = mesh.tag_counts();
    let mut out: BTreeMap<u32, Boundary> = BTreeMap::new();
    for (k, b) in bs.iter().enumerate() {
        let key = format!("boundary[{k}]");
        let tag = match &b.tag {
            toml::Value::Integer(t) if (0..=u32::MAX as i64).contains(t) => *t as u32,
            toml::Value::String(n) => mesh.tag_by_name(n).ok_or_else(|| {
                cx.err(
                    &format!("{key}.tag"),
                    format!(
                        "the mesh has no tag named `{n}` (names: {:?})",
                        mesh.tag_names.values().collect::<Vec<_>>()
                    ),
                )
            })?,
            other => {
                return Err(cx.err(
                    &format!("{key}.tag"),
                    format!(
                        "expected a tag name (string) or number (integer >= 0), found `{other}`"
                    ),
                ))
            }
        };
        if !used.contains_key(&tag) {
            return Err(cx.err(
                &format!("{key}.tag"),
                format!(
                    "tag {tag} is on no boundary edge of the mesh (tags used: {:?})",
                    used.keys().collect::<Vec<_>>()
                ),
            ));
        }
        let why = format!("by kind = \"{:?}\"", b.kind).to_lowercase();
        let kk = |s: &str| format!("{key}.{s}");
        let condition = match b.kind {
            BoundaryName::Wall => {
                cx.unused(&kk("hydrograph"), b.hydrograph.is_some(), &why)?;
                cx.unused(&kk("q_scale"), b.q_scale.is_some(), &why)?;
                cx.unused(&kk("sediment_volume"), b.sediment_volume.is_some(), &why)?;
                cx.unused(&kk("cv"), b.cv.is_some(), &why)?;
                cx.unused(&kk("stage"), b.stage.is_some(), &why)?;
                BoundaryCondition::Wall {
                    slip: match b.slip {
                        Some(s) => {
                            cx.range(&kk("slip"), s, 0.0, 1.0, false, false, "(fraction)")?
                        }
                        None => wall_slip,
                    },
                }
            }
            BoundaryName::Inflow => {
                cx.unused(&kk("stage"), b.stage.is_some(), &why)?;
                cx.unused(&kk("slip"), b.slip.is_some(), &why)?;
                let f = b.hydrograph.as_ref().ok_or_else(|| {
                    cx.err(
                        &kk("hydrograph"),
                        "an inflow needs a hydrograph CSV (`t,Q[,Cv]`)",
                    )
                })?;
                let h = read_hydrograph(&cx.path(f))?;
                let cv = match b.cv {
                    Some(c) => {
                        if h.cv.is_some() {
                            return Err(cx.err(&kk("cv"), "the hydrograph has a Cv column already"));
                        }
                        Some(cx.range(&kk("cv"), c, 0.0, 1.0, false, true, "(volume fraction)")?)
                    }
                    None => None,
                };
                let scale = cx.range(
                    &kk("q_scale"),
                    b.q_scale.unwrap_or(1.0),
                    0.0,
                    f64::INFINITY,
                    true,
                    true,
                    "",
                )?;
                let scale = match b.sediment_volume {
                    Some(target) => {
                        if b.q_scale.is_some() {
                            return Err(cx.err(
                                &kk("sediment_volume"),
                                "give either `q_scale` or `sediment_volume`, not both",
                            ));
                        }
                        let target = cx.positive(&kk("sediment_volume"), target, "m^3")?;
                        let base = match (&h.cv, cv) {
                            (Some(_), _) => h.sediment_volume(),
                            (None, Some(c)) => c * h.volume(),
                            (None, None) => 0.0,
                        };
                        if !(base > 0.0) {
                            return Err(cx.err(
                                &kk("sediment_volume"),
                                "needs a hydrograph that delivers sediment (a Cv column or `cv` > 0, and Q > 0)",
                            ));
                        }
                        target / base
                    }
                    None => scale,
                };
                BoundaryCondition::Inflow {
                    hydrograph: h.scaled(scale),
                    cv,
                }
            }
            BoundaryName::Outflow => {
                for (n, p) in [
                    ("hydrograph", b.hydrograph.is_some()),
                    ("q_scale", b.q_scale.is_some()),
                    ("sediment_volume", b.sediment_volume.is_some()),
                    ("cv", b.cv.is_some()),
                    ("stage", b.stage.is_some()),
                    ("slip", b.slip.is_some()),
                ] {
                    cx.unused(&kk(n), p, &why)?;
                }
                BoundaryCondition::Outflow
            }
            BoundaryName::Stage => {
                for (n, p) in [
                    ("hydrograph", b.hydrograph.is_some()),
                    ("q_scale", b.q_scale.is_some()),
                    ("sediment_volume", b.sediment_volume.is_some()),
                    ("cv", b.cv.is_some()),
                    ("slip", b.slip.is_some()),
                ] {
                    cx.unused(&kk(n), p, &why)?;
                }
                let s = b.stage.ok_or_else(|| {
                    cx.err(
                        &kk("stage"),
                        "a stage boundary needs `stage` (free-surface elevation, m)",
                    )
                })?;
                if !s.is_finite() {
                    return Err(cx.err(&kk("stage"), "expected a finite elevation in m"));
                }
                BoundaryCondition::Stage(s)
            }
        };
        if out.contains_key(&tag) {
            return Err(cx.err(
                &format!("{key}.tag"),
                format!("tag {tag} already has a boundary condition"),
            ));
        }
        out.insert(
            tag,
            Boundary {
                tag,
                name: mesh.tag_names.get(&tag).cloned(),
                condition,
            },
        );
    }
    Ok(out.into_values().collect())
}

/// SplitMix64: a small, fixed, platform-independent generator for the particle sources.
struct SplitMix(u64);

impl SplitMix {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1) with 53 random bits.
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// Most rejection-sampling draws per particle before a source is declared unusable.
const MAX_DRAWS: usize = 100_000;

fn resolve_particles(
    cx: &Ctx<'_>,
    p: Option<&RawParticles>,
    loc: &PointLocator<'_>,
) -> Result<Vec<ParticleInit>> {
    let Some(p) = p else { return Ok(Vec::new()) };
    let default_density = match p.density {
        Some(d) => Some(cx.range("particles.density", d, 0.0, 1e5, true, true, "kg/m^3")?),
        None => None,
    };
    let dens = |key: &str, d: Option<f64>| -> Result<f64> {
        match d.or(default_density) {
            Some(d) => cx.range(key, d, 0.0, 1e5, true, true, "kg/m^3"),
            None => Err(cx.err(
                key,
                "no density: give it here or as particles.density (kg/m^3)",
            )),
        }
    };
    let mut out = Vec::new();
    let mut ids = BTreeSet::new();
    if let Some(f) = &p.file {
        let path = cx.path(f);
        for r in read_particles(&path)? {
            let key = format!("particles.file (particle id {})", r.id);
            if loc.locate(r.x, r.y).is_none() {
                return Err(InputError::item(
                    &path,
                    format!("particle id {}", r.id),
                    format!("position ({}, {}) is outside the mesh", r.x, r.y),
                ));
            }
            let density = dens(&key, r.density)?;
            ids.insert(r.id);
            out.push(ParticleInit {
                id: r.id,
                time: 0.0,
                x: r.x,
                y: r.y,
                z: r.z,
                d: r.d,
                density,
                v: r.v,
                with_flow: false,
            });
        }
    }
    let mut next_id = ids.iter().next_back().map_or(0, |m| m + 1);
    for (k, r) in p.list.iter().enumerate() {
        let key = format!("particles.list[{k}]");
        locate(cx, loc, &key, r.x, r.y)?;
        let d = cx.positive(&format!("{key}.d"), r.d, "m")?;
        let v = r.velocity.unwrap_or([0.0; 3]);
        if !v.iter().chain(r.z.iter()).all(|x| x.is_finite()) {
            return Err(cx.err(&key, "z and velocity must be finite"));
        }
        out.push(ParticleInit {
            id: next_id,
            time: 0.0,
            x: r.x,
            y: r.y,
            z: r.z,
            d,
            density: dens(&format!("{key}.density"), r.density)?,
            v,
            with_flow: false,
        });
        next_id += 1;
    }
    let mut timed = Vec::new();
    for (k, s) in p.source.iter().enumerate() {
        let key = format!("particles.source[{k}]");
        let tol = check_polygon(cx, &format!("{key}.polygon"), &s.polygon)?;
        let start = cx.range(
            &format!("{key}.start"),
            s.start.unwrap_or(0.0),
            0.0,
            f64::INFINITY,
            false,
            true,
            "s",
        )?;
        let interval = cx.positive(&format!("{key}.interval"), s.interval, "s")?;
        if s.batches == 0 || s.count == 0 || s.batches.saturating_mul(s.count) > 10_000_000 {
            return Err(cx.err(
                &format!("{key}.count"),
                "expected batches >= 1 and count >= 1 with at most 1e7 particles",
            ));
        }
        let [d0, d1] = s.diameter;
        let d0 = cx.positive(&format!("{key}.diameter"), d0, "m")?;
        let d1 = cx.range(
            &format!("{key}.diameter"),
            d1,
            d0,
            f64::INFINITY,
            false,
            true,
            "m (max >= min)",
        )?;
        let density = dens(&format!("{key}.density"), s.density)?;
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for q in &s.polygon {
            for c in 0..2 {
                lo[c] = lo[c].min(q[c]);
                hi[c] = hi[c].max(q[c]);
            }
        }
        let mut rng = SplitMix(s.seed);
        for b in 0..s.batches {
            let time = start + interval * b as f64;
            for _ in 0..s.count {
                let mut found = None;
                for _ in 0..MAX_DRAWS {
                    let x = lo[0] + (hi[0] - lo[0]) * rng.unit();
                    let y = lo[1] + (hi[1] - lo[1]) * rng.unit();
                    if point_in_polygon(&s.polygon, x, y, tol) && loc.locate(x, y).is_some() {
                        found = Some((x, y));
                        break;
                    }
                }
                let (x, y) = found.ok_or_else(|| {
                    cx.err(
                        &format!("{key}.polygon"),
                        "found no point inside both the polygon and the mesh",
                    )
                })?;
                let d = d0 + (d1 - d0) * rng.unit();
                timed.push(ParticleInit {
                    id: 0,
                    time,
                    x,
                    y,
                    z: None,
                    d,
                    density,
                    v: [0.0; 3],
                    with_flow: s.with_flow.unwrap_or(false),
                });
            }
        }
    }
    // Timed releases in time order (stable: sources in file order within a time).
    timed.sort_by(|a, b| a.time.total_cmp(&b.time));
    for mut t in timed {
        t.id = next_id;
        next_id += 1;
        out.push(t);
    }
    Ok(out)
}

fn resolve_dem(cx: &Ctx<'_>, d: &RawDem) -> Result<DemParams> {
    let stiffness = match (d.stiffness, d.contact_duration) {
        (Some(k), None) => Stiffness::Constant(cx.positive("dem.stiffness", k, "N/m")?),
        (None, Some(t)) => {
            Stiffness::ContactDuration(cx.positive("dem.contact_duration", t, "s")?)
        }
        _ => {
            return Err(cx.err(
                "dem.stiffness",
                "give exactly one of `stiffness` (N/m) or `contact_duration` (s)",
            ))
        }
    };
    Ok(DemParams {
        stiffness,
        restitution: cx.range("dem.restitution", d.restitution, 0.0, 1.0, true, false, "")?,
        friction: cx.range("dem.friction", d.friction, 0.0, 10.0, false, false, "")?,
        wall_friction: cx.range(
            "dem.wall_friction",
            d.wall_friction.unwrap_or(d.friction),
            0.0,
            10.0,
            false,
            false,
            "",
        )?,
        drag: d.drag.unwrap_or_default(),
        substep_factor: cx.range(
            "dem.substep_factor",
            d.substep_factor.unwrap_or(20.0),
            1.0,
            1e4,
            false,
            false,
            "(DEM steps per contact duration)",
        )?,
        coupling: d.coupling.unwrap_or_default(),
        rest_speed: cx.range(
            "dem.rest_speed",
            d.rest_speed.unwrap_or(0.01),
            0.0,
            10.0,
            false,
            false,
            "m/s (0 disables resting)",
        )?,
    })
}
