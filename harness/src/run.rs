//! `debrisflow run`: builds the kernel's state from a resolved [`Scene`], drives the time
//! loop, and writes every output.
//!
//! The time loop is the kernel's own, [`drive::run`] (the one scene images run through,
//! on the host and on a device); this module builds its state, feeds it the scene's
//! boundary forcing and particles, and watches it ([`drive::Observer`]) to time its
//! phases, track maxima, show progress and write the outputs.
//!
//! Storage is sized from the scene: the kernel's mesh, fluid and (only when the scene has
//! particles) DEM buffers are allocated once, with exactly the lengths the kernel's
//! `storage_len`/[`drive::dem_layout`] functions give, before the time loop; nothing is
//! allocated per step except the host-side output rows at output times.

use crate::error::InputError;
use crate::mesh_io::HostMesh;
use crate::output::csvfmt::{Cell, CsvTable};
use crate::output::tables::{self, MaxTracker, ProbeRecorder};
use crate::output::{asc, png, vtk, OutputDir};
use crate::scene::{self, BoundaryCondition, Precision, Scene};
use debrisflow_kernel as k;
use debrisflow_kernel::coupling::CouplingMode;
use debrisflow_kernel::dem::{
    ContactList, Dem, DemLayout, DemParams, DemStepReport, DragLaw, NewParticle, ParticleState,
    Stiffness, DEFAULT_CONTACTS,
};
use debrisflow_kernel::drive::{
    self, DriveError, Observer, Outcome, Progress, Release, ReleaseCursor, Schedule,
};
use debrisflow_kernel::fluid::{BoundaryKind, Fluid, FluidParams, Forcing};
use debrisflow_kernel::mesh::{Mesh, MAX_TAGS};
use debrisflow_kernel::real::Fast32;
use debrisflow_kernel::rheology::Rheology;
use debrisflow_kernel::sim::Coupled;
use debrisflow_kernel::Real;
use std::collections::BTreeMap;
use std::fmt;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Options of a run.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Output directory.
    pub out: PathBuf,
    /// Precision override (the scene's otherwise).
    pub precision: Option<Precision>,
    /// End-time override, s.
    pub until: Option<f64>,
    /// No progress bar.
    pub quiet: bool,
}

/// Why a run failed.
#[derive(Debug)]
pub enum RunError {
    /// Bad input (scene, mesh, CSV…).
    Input(InputError),
    /// The kernel refused the scene or became unstable.
    Kernel {
        /// The kernel's error.
        error: k::Error,
        /// Simulated time, s.
        t: f64,
        /// What the harness was doing.
        during: &'static str,
    },
}

impl fmt::Display for RunError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RunError::Input(e) => write!(f, "{e}"),
            RunError::Kernel { error, t, during } => {
                write!(f, "kernel error while {during} at t = {t} s: {error}")
            }
        }
    }
}

impl From<InputError> for RunError {
    fn from(e: InputError) -> Self {
        RunError::Input(e)
    }
}

impl From<DriveError<RunError>> for RunError {
    fn from(e: DriveError<RunError>) -> Self {
        match e {
            DriveError::Kernel { error, t, phase } => RunError::Kernel {
                error,
                t,
                during: phase.doing(),
            },
            DriveError::Observer(e) => e,
        }
    }
}

fn kerr(during: &'static str, t: f64) -> impl Fn(k::Error) -> RunError {
    move |error| RunError::Kernel { error, t, during }
}

/// What a run produced.
#[derive(Clone, Debug)]
pub struct RunSummary {
    /// Output directory.
    pub out: PathBuf,
    /// Fluid steps.
    pub steps: usize,
    /// Simulated time reached, s.
    pub t: f64,
    /// Wall time, s.
    pub wall_s: f64,
    /// Final-state digest (FNV-1a over the canonical bits of H, qx, qy and the particles).
    pub digest: u64,
    /// Whether the run reached its end time and wrote every output, its directory marked
    /// `COMPLETE` (false after a signal: the directory is marked `INCOMPLETE`).
    pub complete: bool,
    /// Wall time split: fluid, DEM (sub-steps, including sampling the flow at each
    /// particle), output, coupling (drag reaction onto the fluid, eq 4), s.
    pub split_s: [f64; 4],
}

/// Mapping from scene boundary tags to the kernel's tag slots (0 = untagged wall).
pub struct TagMap {
    /// Kernel slot of each scene tag.
    pub slot: BTreeMap<u32, u32>,
}

impl TagMap {
    /// Assigns slots 1.. to the scene's tags in increasing order.
    pub fn new(scene: &Scene) -> Result<TagMap, InputError> {
        let mut slot = BTreeMap::new();
        let mut tags: Vec<u32> = scene.mesh.boundary.iter().map(|b| b.2).collect();
        tags.extend(scene.boundaries.iter().map(|b| b.tag));
        tags.sort_unstable();
        tags.dedup();
        for t in tags {
            let s = slot.len() as u32 + 1;
            if s as usize >= MAX_TAGS {
                return Err(InputError::key(
                    &scene.file,
                    "boundary",
                    format!(
                        "the mesh has more than {} distinct boundary tags",
                        MAX_TAGS - 1
                    ),
                ));
            }
            slot.insert(t, s);
        }
        Ok(TagMap { slot })
    }
}

/// Kernel fluid parameters in precision `R` from the scene.
pub fn fluid_params<R: Real>(scene: &Scene, tags: &TagMap) -> FluidParams<R> {
    let f = R::from_f64;
    let fp = &scene.fluid;
    let r = &fp.rheology;
    let rheology = Rheology::<R> {
        kind: r.kind,
        density: f(r.density),
        viscosity: f(r.viscosity),
        yield_stress: f(r.yield_stress),
        manning_n: f(r.manning_n),
        cross_mu0: f(r.cross_mu0),
        cross_mu_inf: f(r.cross_mu_inf),
        cross_kb: f(r.cross_kb),
        gravity: f(r.gravity),
        side_wall_width: f(r.side_wall_width),
        chezy_c: f(r.chezy_c),
    };
    let wall = BoundaryKind::Wall {
        friction: f(fp.wall_friction),
    };
    let mut boundary = [wall; MAX_TAGS];
    for b in &scene.boundaries {
        let Some(&s) = tags.slot.get(&b.tag) else {
            continue;
        };
        boundary[s as usize] = match &b.condition {
            BoundaryCondition::Wall { friction } => BoundaryKind::Wall {
                friction: f(*friction),
            },
            BoundaryCondition::Inflow {
                supercritical_depth,
                ..
            } => BoundaryKind::Inflow {
                supercritical_depth_m: f(supercritical_depth.unwrap_or(0.0)),
            },
            BoundaryCondition::Outflow { critical: true } => BoundaryKind::OutflowCritical,
            BoundaryCondition::Outflow { critical: false } => BoundaryKind::Outflow,
            BoundaryCondition::Stage(_) => BoundaryKind::Stage,
        };
    }
    FluidParams {
        gravity: f(r.gravity),
        lumping: f(fp.lumping),
        courant: f(fp.courant),
        h_min: f(fp.h_min),
        lapidus: f(fp.lapidus),
        momentum: fp.momentum,
        rheology: Some(rheology),
        boundary,
        ..FluidParams::default()
    }
}

/// The time-varying boundary data at time `t`.
fn forcing<R: Real>(scene: &Scene, tags: &TagMap, t: f64) -> Forcing<R> {
    let mut fo = Forcing::<R>::default();
    for b in &scene.boundaries {
        let Some(&s) = tags.slot.get(&b.tag) else {
            continue;
        };
        let s = s as usize;
        match &b.condition {
            BoundaryCondition::Inflow { hydrograph, cv, .. } => {
                fo.discharge_m3s[s] = R::from_f64(hydrograph.discharge(t));
                let c = hydrograph.concentration(t).or(*cv).unwrap_or(0.0);
                fo.cv[s] = R::from_f64(c);
            }
            BoundaryCondition::Stage(eta) => fo.stage_m[s] = R::from_f64(*eta),
            _ => {}
        }
    }
    fo
}

/// Kernel DEM parameters from the scene.
pub fn dem_params<R: Real>(scene: &Scene, d: &scene::DemSpec) -> DemParams<R> {
    let f = R::from_f64;
    let r = &scene.fluid.rheology;
    let stiffness = match d.stiffness {
        Stiffness::Constant { k_n } => Stiffness::Constant { k_n: f(k_n) },
        Stiffness::ContactDuration { t_c } => Stiffness::ContactDuration { t_c: f(t_c) },
    };
    let mut p = DemParams::new(stiffness, f(d.restitution));
    p.gravity = f(r.gravity);
    p.fluid_density = f(r.density);
    p.dry_depth = f(scene.fluid.h_min);
    p.drag = match d.drag {
        scene::DragSpec::AnsleySmith => DragLaw::Bingham {
            viscosity: f(r.viscosity.max(1e-6)),
            yield_stress: f(r.yield_stress),
        },
        scene::DragSpec::SchillerNaumann => DragLaw::SchillerNaumann {
            viscosity: f(r.viscosity.max(1e-6)),
        },
        scene::DragSpec::None => DragLaw::Constant { cd: R::ZERO },
    };
    p.mu_particle = f(d.friction);
    p.mu_bed = f(d.wall_friction);
    p.mu_wall = f(d.wall_friction);
    // DEM sub-steps per contact duration, in the scene as in the kernel.
    p.steps_per_contact = f(d.steps_per_contact);
    p.rest_speed = f(d.rest_speed);
    p.stepping = d.stepping;
    p
}

/// Bytes of kernel state a scene needs in precision `R`: (mesh, fluid, dem).
pub fn state_bytes<R: Real>(scene: &Scene) -> (usize, usize, usize) {
    let sz = scene.sizes();
    let m = Mesh::<R>::storage_len(sz.nodes, sz.triangles).bytes::<R>();
    let fl = Fluid::<R>::storage_len(sz.nodes, sz.triangles).bytes::<R>();
    let dem = if sz.particle_capacity > 0 {
        drive::dem_layout(sz.particle_capacity).bytes::<R, DEFAULT_CONTACTS>()
    } else {
        0
    };
    (m, fl, dem)
}

/// Runs `scene` and writes its outputs into `opt.out`.
///
/// `stop` is the interrupt flag (set by a signal handler): the time loop checks it before
/// each step and the output writing before each file. A run stopped in its time loop
/// still writes the outputs of the time it reached (the flag is cleared once the loop has
/// obeyed it, so that a further signal stops that writing too); either way its directory
/// is marked `INCOMPLETE` and [`RunSummary::complete`] is false.
pub fn run(scene: &Scene, opt: &RunOptions, stop: &AtomicBool) -> Result<RunSummary, RunError> {
    match opt.precision.unwrap_or(scene.run.precision) {
        Precision::F64 => run_in::<f64>(scene, opt, stop),
        Precision::F32 => run_in::<f32>(scene, opt, stop),
        Precision::Fast32 => run_in::<Fast32>(scene, opt, stop),
    }
}

/// Host-side copies of the nodal state (reused every step: no allocation in the loop).
struct HostState {
    h: Vec<f64>,
    u: Vec<f64>,
    v: Vec<f64>,
}

impl HostState {
    fn new(n: usize) -> Self {
        HostState {
            h: vec![0.0; n],
            u: vec![0.0; n],
            v: vec![0.0; n],
        }
    }
    /// Copies the fluid's depth and velocities (widened to f64, exactly).
    fn load<R: Real>(&mut self, fl: &Fluid<'_, R>) {
        for i in 0..self.h.len() {
            self.h[i] = fl.depth()[i].to_f64();
            let (a, b) = fl.velocity(i);
            self.u[i] = a.to_f64();
            self.v[i] = b.to_f64();
        }
    }
}

/// Host-side rows collected during the run.
struct Records {
    ledger: CsvTable,
    probes: ProbeRecorder,
    maxima: MaxTracker,
    front: Vec<(f64, f64)>,
    pvd: vtk::PvdSeries,
    snapshot: usize,
    /// Largest particle overlap over the output interval, fraction of the smaller diameter.
    max_overlap: f64,
}

impl Records {
    fn new(scene: &Scene) -> Self {
        Records {
            ledger: CsvTable::new(&[
                "t_s",
                "dt_s",
                "steps",
                "wet_elements",
                "active_elements",
                "volume_m3",
                "volume_in_m3",
                "volume_out_m3",
                "max_speed_ms",
                "min_depth_m",
                "particles",
                "resting_particles",
                "max_overlap_ratio",
            ]),
            probes: ProbeRecorder::new(&scene.probes),
            maxima: MaxTracker::new(
                scene.sizes().nodes,
                scene.output.arrival_depth,
                scene.output.speed_depth,
            ),
            front: Vec::new(),
            pvd: vtk::PvdSeries::new(),
            snapshot: 0,
            max_overlap: 0.0,
        }
    }
}

fn run_in<R: Real>(
    scene: &Scene,
    opt: &RunOptions,
    stop: &AtomicBool,
) -> Result<RunSummary, RunError> {
    let wall0 = Instant::now();
    let out = OutputDir::create(&opt.out)?;
    let tags = TagMap::new(scene)?;
    let sizes = scene.sizes();
    let mut mb = MeshBuffers::<R>::new(scene, &tags);
    let mesh = mb.mesh().map_err(|e| mesh_error(scene, e))?;
    if !opt.quiet {
        log_mesh(&mesh, &sizes);
    }
    let fl = Fluid::<R>::storage_len(sizes.nodes, sizes.triangles);
    let (mut fr, mut fu) = (vec![R::ZERO; fl.reals], vec![0u32; fl.indices]);
    let fluid = initial_fluid(
        scene,
        &mesh,
        fluid_params::<R>(scene, &tags),
        &mut fr,
        &mut fu,
    )?;
    let mut db = DemBuffers::<R>::new(sizes.particle_capacity);
    let dem = db.dem(scene)?;
    let mode = scene
        .dem
        .as_ref()
        .map_or(CouplingMode::TwoWay, |d| d.coupling);
    let mut sim: Coupled<'_, R> = Coupled { fluid, dem, mode };
    let mut releases = SceneReleases::<R>::new(scene, sim.dem.is_some())?;
    let t_end = opt.until.unwrap_or(scene.run.end_time);
    let schedule = Schedule {
        end_time: t_end,
        output_interval: scene.run.output_interval,
    };
    // The kernel picks the step and evaluates the boundary data where it needs them
    // (start, end and midpoint of the step, `Fluid::advance`).
    let fo = |tt: R| -> k::Result<Forcing<R>> { Ok(forcing::<R>(scene, &tags, tt.to_f64())) };
    let mut watch = Watch::new(scene, opt, stop, out, t_end, wall0);
    let v0 = sim.fluid.volume();
    let end = drive::run(&mut sim, schedule, &fo, &mut releases, &mut watch)?;
    if !end.complete {
        // The signal that stopped the time loop has been obeyed.
        stop.store(false, Ordering::SeqCst);
    }
    watch.progress.done();
    if !opt.quiet && watch.placed[1] + watch.placed[2] > 0 {
        eprintln!(
            "particles: {} released, {} moved sideways off an occupied spot, {} raised above a full one",
            watch.placed.iter().sum::<usize>(),
            watch.placed[1],
            watch.placed[2]
        );
    }
    finish(scene, &sim, &end, watch, v0)
}

/// The mesh's input arrays in the run's precision and its storage, sized by the kernel.
struct MeshBuffers<R> {
    x: Vec<R>,
    y: Vec<R>,
    z: Vec<R>,
    tri: Vec<u32>,
    edge_tags: Vec<[u32; 3]>,
    reals: Vec<R>,
    indices: Vec<u32>,
}

impl<R: Real> MeshBuffers<R> {
    fn new(scene: &Scene, tags: &TagMap) -> Self {
        let hm = &scene.mesh;
        let conv = |a: &[f64]| a.iter().map(|&v| R::from_f64(v)).collect::<Vec<R>>();
        let sz = scene.sizes();
        let ml = Mesh::<R>::storage_len(sz.nodes, sz.triangles);
        MeshBuffers {
            x: conv(&hm.x),
            y: conv(&hm.y),
            z: conv(&hm.z),
            tri: hm.triangles.iter().flatten().copied().collect(),
            edge_tags: hm
                .boundary
                .iter()
                .map(|&(a, b, t)| [a, b, tags.slot.get(&t).copied().unwrap_or(0)])
                .collect(),
            reals: vec![R::ZERO; ml.reals],
            indices: vec![0u32; ml.indices],
        }
    }

    fn mesh(&mut self) -> Result<Mesh<'_, R>, RunError> {
        let MeshBuffers {
            x,
            y,
            z,
            tri,
            edge_tags,
            reals,
            indices,
        } = self;
        Mesh::new_checked(x, y, z, tri, edge_tags, reals, indices)
            .map_err(kerr("building the mesh", 0.0))
    }
}

/// A mesh the kernel refuses (in the run's precision: an element whose area rounds to
/// zero in f32, a tag beyond the kernel's slots) is an input error of the file the mesh
/// came from: the mesh file, or the scene that generated it.
fn mesh_error(scene: &Scene, e: RunError) -> RunError {
    match e {
        RunError::Kernel {
            error: k::Error::BadMesh { what, index },
            ..
        } => {
            let file = match &scene.mesh_source {
                scene::MeshSource::File(p) => p.as_path(),
                _ => scene.file.as_path(),
            };
            RunError::Input(InputError::item(
                file,
                format!("mesh record {index} (0-based)"),
                format!("{what}, in the run's precision"),
            ))
        }
        other => other,
    }
}

/// Bad triangles inflate the lumping diffusion everywhere (it scales with 1/Δt and Δt is
/// set by the worst element): says how good the mesh is.
fn log_mesh<R: Real>(mesh: &Mesh<'_, R>, sizes: &scene::SceneSizes) {
    let q = mesh.quality();
    eprintln!(
        "mesh: {} nodes, {} triangles, min angle {:.1} deg, shortest edge {:.4e} m, min height {:.4e} m{}",
        sizes.nodes,
        sizes.triangles,
        q.min_angle_deg,
        q.min_edge_m,
        q.min_ell_m,
        if q.reoriented > 0 {
            format!(", {} clockwise triangles reoriented", q.reoriented)
        } else {
            String::new()
        }
    );
}

/// The fluid on `mesh` with the scene's initial state (q = H u computed in f64).
fn initial_fluid<'a, R: Real>(
    scene: &Scene,
    mesh: &'a Mesh<'a, R>,
    params: FluidParams<R>,
    reals: &'a mut [R],
    indices: &'a mut [u32],
) -> Result<Fluid<'a, R>, RunError> {
    let mut fluid =
        Fluid::new(mesh, params, reals, indices).map_err(kerr("setting up the fluid", 0.0))?;
    let st = &scene.initial;
    let (h, qx, qy) = fluid.state_mut();
    for i in 0..h.len() {
        h[i] = R::from_f64(st.h[i]);
        qx[i] = R::from_f64(st.h[i] * st.u[i]);
        qy[i] = R::from_f64(st.h[i] * st.v[i]);
    }
    fluid
        .check_state()
        .map_err(kerr("checking the initial state", 0.0))?;
    Ok(fluid)
}

/// The particles' storage: only when the scene has some.
struct DemBuffers<R: Real> {
    /// Particles the scene may hold (0: no particle phase).
    capacity: usize,
    layout: DemLayout,
    reals: Vec<R>,
    words: Vec<u32>,
    contacts: Vec<ContactList<R, DEFAULT_CONTACTS>>,
}

impl<R: Real> DemBuffers<R> {
    fn new(capacity: usize) -> Self {
        let layout = drive::dem_layout(capacity.max(1));
        if capacity == 0 {
            return DemBuffers {
                capacity,
                layout,
                reals: Vec::new(),
                words: Vec::new(),
                contacts: Vec::new(),
            };
        }
        DemBuffers {
            capacity,
            layout,
            reals: vec![R::ZERO; layout.reals()],
            words: vec![0u32; layout.words()],
            contacts: vec![ContactList::new(); layout.contact_lists()],
        }
    }

    /// The (empty) solid phase of `scene`, `None` without particles.
    fn dem(&mut self, scene: &Scene) -> Result<Option<Dem<'_, R, DEFAULT_CONTACTS>>, RunError> {
        let (Some(d), true) = (&scene.dem, self.capacity > 0) else {
            return Ok(None);
        };
        let p = dem_params::<R>(scene, d);
        Dem::new(
            p,
            self.layout,
            &mut self.reals,
            &mut self.words,
            &mut self.contacts,
        )
        .map(Some)
        .map_err(kerr("setting up the particles", 0.0))
    }
}

/// The scene's particles in release order, each resolved ([`release_spot`]) before the
/// run, as the kernel's [`ReleaseCursor`].
struct SceneReleases<R> {
    particles: Vec<(f64, Release<R>)>,
    next: usize,
}

impl<R: Real> SceneReleases<R> {
    /// Resolves every particle of `scene` (none when the run has no particle phase).
    fn new(scene: &Scene, with_dem: bool) -> Result<Self, InputError> {
        let f = R::from_f64;
        let mut particles = Vec::new();
        for p in scene.particles.iter().filter(|_| with_dem) {
            let (loc, z) = release_spot(scene, p)?;
            let particle = NewParticle {
                position: [f(p.x), f(p.y), f(z)],
                velocity: [f(p.v[0]), f(p.v[1]), f(p.v[2])],
                radius: f(0.5 * p.d),
                density: f(p.density),
                element_hint: loc.triangle,
            };
            let r = Release {
                particle,
                with_flow: p.with_flow,
                id: p.id,
            };
            particles.push((p.time, r));
        }
        Ok(SceneReleases { particles, next: 0 })
    }
}

impl<R: Real> ReleaseCursor<R> for SceneReleases<R> {
    fn peek(&mut self) -> k::Result<Option<(f64, Release<R>)>> {
        Ok(self.particles.get(self.next).copied())
    }
    fn advance(&mut self) {
        self.next += 1;
    }
}

/// The harness's view of a run ([`drive::Observer`]): the timing split, the records at
/// output times, the maxima after every step, the progress bar, the interrupt flag and
/// the ids and placements of the released particles.
struct Watch<'s> {
    scene: &'s Scene,
    out: OutputDir,
    stop: &'s AtomicBool,
    host: HostState,
    rec: Records,
    progress: ProgressBar,
    wall0: Instant,
    /// Start of the current phase.
    clock: Instant,
    /// Fluid, DEM, output, coupling wall time, s.
    split: [f64; 4],
    vin: f64,
    vout: f64,
    /// Scene id of each inserted particle, in insertion order.
    ids: Vec<u64>,
    /// Releases kept as drawn, moved sideways, raised.
    placed: [usize; 3],
    /// DEM work: particle steps, the largest sub-step count of one fluid step, and the
    /// sub-stepped clusters, summed over the run.
    dem_work: [u64; 5],
}

impl<'s> Watch<'s> {
    fn new(
        scene: &'s Scene,
        opt: &RunOptions,
        stop: &'s AtomicBool,
        out: OutputDir,
        t_end: f64,
        wall0: Instant,
    ) -> Self {
        Watch {
            scene,
            out,
            stop,
            host: HostState::new(scene.sizes().nodes),
            rec: Records::new(scene),
            progress: ProgressBar::new(opt.quiet, t_end),
            wall0,
            clock: Instant::now(),
            split: [0.0; 4],
            vin: 0.0,
            vout: 0.0,
            ids: Vec::with_capacity(scene.particles.len()),
            placed: [0; 3],
            dem_work: [0; 5],
        }
    }

    /// Seconds since the phase clock was last read; restarts it.
    fn lap(&mut self) -> f64 {
        let now = Instant::now();
        let s = (now - self.clock).as_secs_f64();
        self.clock = now;
        s
    }
}

impl<R: Real> Observer<R> for Watch<'_> {
    type Error = RunError;

    fn stop_requested(&mut self, _t: f64) -> bool {
        self.clock = Instant::now();
        self.stop.load(Ordering::SeqCst)
    }

    fn fluid_done(&mut self, ledger: &k::fluid::Ledger) {
        self.split[0] += self.lap();
        self.vin += ledger.volume_in_m3.iter().sum::<f64>();
        self.vout += ledger.volume_out_m3.iter().sum::<f64>();
    }

    fn dem_done(&mut self, report: Option<&DemStepReport<R>>) {
        self.split[1] += self.lap();
        if let Some(r) = report {
            self.rec.max_overlap = self.rec.max_overlap.max(r.max_overlap_ratio.to_f64());
            self.dem_work[0] += r.particle_steps as u64;
            self.dem_work[1] = self.dem_work[1].max(r.substeps as u64);
            self.dem_work[2] += r.clusters as u64;
            self.dem_work[3] += r.clustered as u64;
            self.dem_work[4] += r.impacts as u64;
        }
    }

    fn reaction_done(&mut self) {
        self.split[3] += self.lap();
    }

    fn released(&mut self, id: u64, how: k::release::Placement) {
        self.ids.push(id);
        self.placed[match how {
            k::release::Placement::AsDrawn => 0,
            k::release::Placement::Moved { .. } => 1,
            k::release::Placement::Raised => 2,
        }] += 1;
    }

    fn output(&mut self, now: &Progress<'_>, sim: &Coupled<'_, R>) -> Result<(), RunError> {
        let tw = Instant::now();
        record(self, sim, now)?;
        self.split[2] += tw.elapsed().as_secs_f64();
        Ok(())
    }

    fn step_done(&mut self, now: &Progress<'_>, sim: &Coupled<'_, R>) -> Result<(), RunError> {
        self.host.load(&sim.fluid);
        let h = &self.host;
        self.rec.maxima.update(now.t, &h.h, &h.u, &h.v);
        self.progress
            .show(now.t, self.wall0.elapsed().as_secs_f64());
        Ok(())
    }
}

/// Lets the end-of-run outputs be written one by one while no signal asks to stop, and
/// remembers whether it skipped any.
struct OutputGate<'a> {
    stop: &'a AtomicBool,
    skipped: bool,
}

impl<'a> OutputGate<'a> {
    fn new(stop: &'a AtomicBool) -> Self {
        OutputGate {
            stop,
            skipped: false,
        }
    }

    /// Whether the next output may be written (false once a stop is requested).
    fn pass(&mut self) -> bool {
        if self.stop.load(Ordering::SeqCst) {
            self.skipped = true;
        }
        !self.skipped
    }
}

/// After the time loop: the digest, `summary.csv` (always, first), every table and
/// picture and timing.txt (each unless a signal arrived since, [`OutputGate`]), and the
/// completion marker: `COMPLETE` for a run that reached its end and wrote everything,
/// `INCOMPLETE` otherwise.
fn finish<R: Real>(
    scene: &Scene,
    sim: &Coupled<'_, R>,
    end: &Outcome,
    mut w: Watch<'_>,
    v0: f64,
) -> Result<RunSummary, RunError> {
    let tw = Instant::now();
    let (t, steps) = (end.t, end.steps as usize);
    let digest = drive::state_digest(sim);
    let vol = sim.fluid.volume();
    // Relative to the largest volume the domain held or received, so that a dry start
    // (V0 = 0) still gives a meaningful ratio.
    let vol_err = (vol - v0 - w.vin + w.vout) / v0.abs().max(w.vin).max(f64::MIN_POSITIVE);
    let wall_s = w.wall0.elapsed().as_secs_f64();
    let mut summary = CsvTable::new(&[
        "scene",
        "precision",
        "steps",
        "t_s",
        "wall_time_s",
        "volume_m3",
        "volume_error_rel",
        "digest",
        "complete",
    ]);
    summary.push(vec![
        Cell::from(scene.name.as_str()),
        Cell::from(R::NAME),
        Cell::from(steps),
        Cell::from(t),
        Cell::from(wall_s),
        Cell::from(vol),
        Cell::from(vol_err),
        Cell::from(format!("{digest:016x}")),
        Cell::from(if end.complete { "true" } else { "false" }),
    ]);
    summary.write(&w.out.file("summary.csv"))?;
    let mut gate = OutputGate::new(w.stop);
    write_tables(scene, sim, &mut w, &mut gate)?;
    let split = &mut w.split;
    let timing = format!(
        "wall_time_s,fluid_s,particles_s,output_s,steps,simulated_s,dem_s,coupling_s,particle_steps,max_substeps,clusters,clustered,impacts\n{wall_s},{},{},{},{steps},{t},{},{},{},{},{},{},{}\n",
        split[0],
        split[1] + split[3],
        split[2],
        split[1],
        split[3],
        w.dem_work[0],
        w.dem_work[1],
        w.dem_work[2],
        w.dem_work[3],
        w.dem_work[4]
    );
    if gate.pass() {
        w.out.write("timing.txt", timing.as_bytes())?;
    }
    split[2] += tw.elapsed().as_secs_f64();
    let complete = end.complete && gate.pass();
    let dir = if complete {
        w.out
            .finish(&format!("{} {} {digest:016x}\n", scene.name, R::NAME))?
    } else {
        let p = w.out.path().to_path_buf();
        let mut note = if end.complete {
            format!("interrupted after the run reached its end, t = {t} s\n")
        } else {
            format!("interrupted at t = {t} s of {} s\n", w.progress.t_end)
        };
        if gate.skipped {
            note.push_str(
                "interrupted while writing the outputs: some files are missing, or left from an earlier run\n",
            );
        }
        crate::output::write_atomic(&p.join(crate::output::INCOMPLETE), note.as_bytes())?;
        p
    };
    Ok(RunSummary {
        out: dir,
        steps,
        t,
        wall_s,
        digest,
        complete,
        split_s: w.split,
    })
}

/// The end-of-run tables (ledger, probes, nodes, maxima, particles), the VTK series and
/// the pictures.
fn write_tables<R: Real>(
    scene: &Scene,
    sim: &Coupled<'_, R>,
    w: &mut Watch<'_>,
    gate: &mut OutputGate<'_>,
) -> Result<(), RunError> {
    let (hm, out) = (&scene.mesh, &w.out);
    let rec = &w.rec;
    if gate.pass() {
        rec.ledger.write(&out.file("ledger.csv"))?;
    }
    if gate.pass() {
        rec.probes.table().write(&out.file("probes.csv"))?;
    }
    w.host.load(&sim.fluid);
    let host = &w.host;
    if gate.pass() {
        tables::nodes_table(hm, &host.h, &host.u, &host.v).write(&out.file("nodes.csv"))?;
    }
    if gate.pass() {
        rec.maxima.table(hm).write(&out.file("max.csv"))?;
    }
    if gate.pass() {
        let ps = particle_snapshots(sim, &w.ids);
        tables::particles_table(&ps).write(&out.file("particles.csv"))?;
    }
    if gate.pass() {
        rec.pvd.write(&out.file("series.pvd"))?;
    }
    write_pictures(scene, sim, host, rec, out, gate)
}

/// Where scene particle `p` is drawn: its mesh location and the elevation of its centre
/// (`p.z`, or resting on the bed, [`resting_z`]). Shared by `run` and `export`, so both
/// give the particle the same bits; a particle outside the mesh is an input error.
pub fn release_spot(
    scene: &Scene,
    p: &scene::ParticleInit,
) -> Result<(crate::mesh_io::Located, f64), InputError> {
    let loc = scene.mesh.locate(p.x, p.y).ok_or_else(|| {
        InputError::key(
            &scene.file,
            "particles",
            format!(
                "particle {} at ({}, {}) is outside the mesh",
                p.id, p.x, p.y
            ),
        )
    })?;
    let z =
        p.z.unwrap_or_else(|| resting_z(&scene.mesh, &loc, 0.5 * p.d));
    Ok((loc, z))
}

/// Elevation of the centre of a sphere of radius `r` (m) resting on the bed at `loc`: the
/// centre lies `r` from the bed plane along its normal, i.e. `r·sqrt(1 + |∇z_b|²)` above the
/// bed vertically (no initial overlap to spring out of). Shared by `run` and `export`, so
/// both give the particle the same bits.
pub fn resting_z(mesh: &HostMesh, loc: &crate::mesh_io::Located, r: f64) -> f64 {
    let (gx, gy) = bed_gradient(mesh, loc.triangle as usize);
    mesh.interpolate(loc, &mesh.z) + r * (1.0 + gx * gx + gy * gy).sqrt()
}

/// Gradient of the bed over triangle `t` of the host mesh, (∂z/∂x, ∂z/∂y).
fn bed_gradient(m: &HostMesh, t: usize) -> (f64, f64) {
    let [a, b, c] = m.triangles[t].map(|i| i as usize);
    let (x1, y1, z1) = (m.x[b] - m.x[a], m.y[b] - m.y[a], m.z[b] - m.z[a]);
    let (x2, y2, z2) = (m.x[c] - m.x[a], m.y[c] - m.y[a], m.z[c] - m.z[a]);
    let det = x1 * y2 - x2 * y1;
    if det == 0.0 {
        return (0.0, 0.0);
    }
    ((z1 * y2 - z2 * y1) / det, (x1 * z2 - x2 * z1) / det)
}

/// Writes the output-time rows and the VTK snapshot.
fn record<R: Real>(
    w: &mut Watch<'_>,
    sim: &Coupled<'_, R>,
    now: &Progress<'_>,
) -> Result<(), RunError> {
    let (scene, out, rec, host) = (w.scene, &w.out, &mut w.rec, &mut w.host);
    let (t, steps, l) = (now.t, now.steps as usize, now.ledger);
    let fl = &sim.fluid;
    let np = sim.dem.as_ref().map_or(0, |d| d.len());
    let resting = sim.dem.as_ref().map_or(0, |d| d.resting_count());
    rec.ledger.push(vec![
        t.into(),
        l.dt_s.into(),
        steps.into(),
        l.wet_elements.into(),
        l.active_elements.into(),
        fl.volume().into(),
        l.volume_in_m3.iter().sum::<f64>().into(),
        l.volume_out_m3.iter().sum::<f64>().into(),
        l.max_speed_ms.into(),
        l.min_depth_m.into(),
        np.into(),
        resting.into(),
        rec.max_overlap.into(),
    ]);
    rec.max_overlap = 0.0;
    host.load(fl);
    rec.probes
        .record(t, &scene.mesh, &scene.probes, &host.h, &host.u, &host.v);
    let front = tables::front_position(&scene.mesh, &host.h, scene.output.arrival_depth);
    rec.front.push((t, front.unwrap_or(f64::NAN)));
    if scene.output.vtk {
        let name = format!("fluid_{:05}.vtu", rec.snapshot);
        vtk::write_fluid_vtu(&out.file(&name), &scene.mesh, &host.h, &host.u, &host.v)?;
        rec.pvd.push(t, 0, &name);
        if sim.dem.is_some() {
            let pname = format!("particles_{:05}.vtu", rec.snapshot);
            vtk::write_particles_vtu(&out.file(&pname), &particle_snapshots(sim, &w.ids))?;
            rec.pvd.push(t, 1, &pname);
        }
        rec.snapshot += 1;
    }
    Ok(())
}

fn particle_snapshots<R: Real>(sim: &Coupled<'_, R>, ids: &[u64]) -> Vec<vtk::ParticleSnapshot> {
    let Some(dem) = sim.dem.as_ref() else {
        return Vec::new();
    };
    (0..dem.len())
        .filter_map(|i| {
            let p = dem.position(i)?;
            let v = dem.velocity(i)?;
            let state = match dem.state(i)? {
                ParticleState::Moving => vtk::ParticleStateLabel::Moving,
                ParticleState::Deposited => vtk::ParticleStateLabel::Deposited,
                ParticleState::Exited { .. } => vtk::ParticleStateLabel::Exited,
            };
            Some(vtk::ParticleSnapshot {
                id: ids.get(i).copied().unwrap_or(i as u64),
                pos: [p[0].to_f64(), p[1].to_f64(), p[2].to_f64()],
                vel: [v[0].to_f64(), v[1].to_f64(), v[2].to_f64()],
                d: 2.0 * dem.radius(i)?.to_f64(),
                state,
            })
        })
        .collect()
}

fn write_pictures<R: Real>(
    scene: &Scene,
    sim: &Coupled<'_, R>,
    host: &HostState,
    rec: &Records,
    out: &OutputDir,
    gate: &mut OutputGate<'_>,
) -> Result<(), RunError> {
    let hm = &scene.mesh;
    if scene.output.asc && gate.pass() {
        for (name, grid) in rec.maxima.grids(hm, scene.output.raster_cell) {
            if gate.pass() {
                asc::write_asc(&out.file(&format!("{name}.asc")), &grid)?;
            }
        }
    }
    if scene.output.png && gate.pass() {
        let h = &host.h;
        let dots: Vec<png::Dot> = particle_snapshots(sim, &[])
            .iter()
            .filter(|p| p.state != vtk::ParticleStateLabel::Exited)
            .map(|p| png::Dot {
                x: p.pos[0],
                y: p.pos[1],
                d: p.d,
            })
            .collect();
        png::depth_map(hm, h, &dots, &png::DepthMapOptions::default())
            .write(&out.file("depth.png"))?;
        if !gate.pass() {
            return Ok(());
        }
        let series = [png::Series {
            label: "front (largest x with h > arrival depth)".into(),
            points: rec.front.clone(),
        }];
        png::line_plot(&series, "t (s)", "front x (m)", 800, 500).write(&out.file("front.png"))?;
    }
    Ok(())
}

/// A progress bar on stderr: only on a terminal, only after the first second.
struct ProgressBar {
    on: bool,
    t_end: f64,
    last: std::cell::Cell<f64>,
}

impl ProgressBar {
    fn new(quiet: bool, t_end: f64) -> Self {
        ProgressBar {
            on: !quiet && std::io::stderr().is_terminal(),
            t_end,
            last: std::cell::Cell::new(0.0),
        }
    }
    fn show(&self, t: f64, wall: f64) {
        if !self.on || wall < 1.0 || wall - self.last.get() < 0.2 {
            return;
        }
        self.last.set(wall);
        let frac = (t / self.t_end).clamp(0.0, 1.0);
        let w = 40;
        let fill = (frac * w as f64) as usize;
        let eta = if frac > 0.0 {
            wall * (1.0 - frac) / frac
        } else {
            0.0
        };
        let mut e = std::io::stderr();
        let _ = write!(
            e,
            "\r[{}{}] {:5.1}%  t = {:.3} s  wall {:.1} s  eta {:.0} s ",
            "#".repeat(fill),
            " ".repeat(w - fill),
            100.0 * frac,
            t,
            wall,
            eta
        );
        let _ = e.flush();
    }
    fn done(&self) {
        if self.on && self.last.get() > 0.0 {
            eprintln!();
        }
    }
}

/// Where a scene's results go when no `--out` is given: `out/<name>`.
///
/// The scene's `name` must then be a plain file name, or the scene is refused (an input
/// error on the key `name`; the command exits 2): not empty, `.` or `..`; no `/`, `\`,
/// NUL or other control character; not starting with `.`; at most 255 bytes. So a scene
/// file never chooses a directory outside `out/`, nor a hidden one.
pub fn default_out(scene: &Scene) -> Result<PathBuf, InputError> {
    let n = &scene.name;
    let why = if n.is_empty() {
        Some("is empty")
    } else if n.starts_with('.') {
        Some("starts with `.` (a hidden, current or parent directory)")
    } else if n.contains(['/', '\\']) {
        Some("holds a path separator")
    } else if n.chars().any(char::is_control) {
        Some("holds a control character")
    } else if n.len() > 255 {
        Some("is longer than 255 bytes")
    } else {
        None
    };
    match why {
        None => Ok(Path::new("out").join(n)),
        Some(why) => {
            let shown: String = n.chars().take(64).flat_map(char::escape_default).collect();
            let more = if n.chars().count() > 64 { "…" } else { "" };
            Err(InputError::key(
                &scene.file,
                "name",
                format!(
                    "`{shown}{more}` {why}, so it cannot name the output directory out/<name>: \
                     give --out DIR, or a name that is a plain file name"
                ),
            ))
        }
    }
}
