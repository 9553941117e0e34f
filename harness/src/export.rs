//! `debrisflow export`: writes a resolved [`Scene`] as a kernel scene image
//! ([`debrisflow_kernel::image`]), and runs images on the host through the kernel's own
//! [`image::run`] — the function the firmware calls, so host and device digests agree by
//! construction. Also the Cortex-M footprint estimate of `info --target cortex-m4`.
//!
//! The values written are exactly those `run` hands the kernel: the tag slots of
//! [`TagMap`], [`fluid_params`] and [`dem_params`] (written as their f64 values and
//! converted with `R::from_f64` on reading, as `run` does), the nodal state converted to
//! the export precision, and each particle resolved as `run` inserts it (its element,
//! and its z on the bed when the scene gives none).

use crate::error::InputError;
use crate::run::{dem_params, fluid_params, TagMap};
use crate::scene::{BoundaryCondition, Precision, Scene};
use debrisflow_kernel as k;
use debrisflow_kernel::coupling::CouplingMode;
use debrisflow_kernel::dem::{ContactList, DEFAULT_CONTACTS};
use debrisflow_kernel::image::{self, code, forcing_kind, section, Image, RunResult};
use debrisflow_kernel::Real;
use std::path::Path;

/// Little-endian byte sink.
struct W(Vec<u8>);

impl W {
    fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    fn u16(&mut self, v: u16) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    /// A state real in the export precision (`bytes` = 4 or 8).
    fn real(&mut self, v: f64, bytes: u8) {
        if bytes == 4 {
            self.0.extend_from_slice(&(v as f32).to_le_bytes());
        } else {
            self.f64(v);
        }
    }
}

fn section(out: &mut W, id: u32, body: W) {
    out.u32(id);
    out.u32(body.0.len() as u32);
    out.0.extend_from_slice(&body.0);
}

/// The image of `scene` for `precision` (fast32 images are f32 images).
pub fn image_bytes(scene: &Scene, precision: Precision) -> Result<Vec<u8>, InputError> {
    let pb: u8 = match precision {
        Precision::F64 => 8,
        Precision::F32 | Precision::Fast32 => 4,
    };
    let tags = TagMap::new(scene)?;
    let sz = scene.sizes();
    let dem = scene.dem.as_ref().filter(|_| sz.particle_capacity > 0);
    let forcing = forcing_section(scene, &tags);
    let mut payload = W(Vec::new());
    section(&mut payload, section::MESH, mesh_section(scene, &tags, pb));
    section(&mut payload, section::FLUID, fluid_section(scene, &tags));
    section(&mut payload, section::FORCING, forcing.bytes);
    section(&mut payload, section::INITIAL, initial_section(scene, pb));
    if let Some(d) = dem {
        section(&mut payload, section::DEM, dem_section(scene, d)?);
    }
    let mut out = W(Vec::with_capacity(image::HEADER_LEN + payload.0.len()));
    out.0.extend_from_slice(&image::MAGIC);
    out.u32(image::VERSION);
    out.u8(pb);
    let mut flags = 0u8;
    if dem.is_some() {
        flags |= image::FLAG_DEM;
    }
    if dem.is_none_or(|d| d.coupling != CouplingMode::OneWay) {
        flags |= image::FLAG_TWO_WAY;
    }
    out.u8(flags);
    out.u16(0);
    let np = if dem.is_some() {
        sz.particle_capacity
    } else {
        0
    };
    for n in [
        sz.nodes,
        sz.triangles,
        sz.boundary_edges,
        np,
        forcing.entries,
        forcing.points,
    ] {
        out.u32(n as u32);
    }
    out.f64(scene.run.end_time);
    out.f64(scene.run.output_interval);
    out.u32(payload.0.len() as u32);
    out.0.extend_from_slice(&[0; 8]);
    debug_assert_eq!(out.0.len(), image::HEADER_LEN);
    out.0.extend_from_slice(&payload.0);
    let sum = image::checksum(&out.0);
    out.0[image::HEADER_LEN - 8..image::HEADER_LEN].copy_from_slice(&sum.to_le_bytes());
    Ok(out.0)
}

/// Node coordinates and bed in the export precision, triangles, tagged boundary edges
/// (tag slots of [`TagMap`]).
fn mesh_section(scene: &Scene, tags: &TagMap, pb: u8) -> W {
    let hm = &scene.mesh;
    let mut m = W(Vec::new());
    for a in [&hm.x, &hm.y, &hm.z] {
        for &v in a.iter() {
            m.real(v, pb);
        }
    }
    for t in &hm.triangles {
        for &i in t {
            m.u32(i);
        }
    }
    for &(a, b, t) in &hm.boundary {
        m.u32(a);
        m.u32(b);
        m.u32(tags.slot.get(&t).copied().unwrap_or(0));
    }
    m
}

/// Fluid parameters, exactly as `run` builds them (in f64).
fn fluid_section(scene: &Scene, tags: &TagMap) -> W {
    let fp = fluid_params::<f64>(scene, tags);
    let mut f = W(Vec::new());
    for v in [
        fp.gravity, fp.lumping, fp.courant, fp.h_min, fp.lapidus, fp.dt_min, fp.dt_max,
    ] {
        f.f64(v);
    }
    f.u8(code::momentum_code(fp.momentum));
    match fp.rheology {
        Some(r) => {
            f.u8(1);
            f.u8(code::rheology_code(r.kind));
            for v in [
                r.density,
                r.viscosity,
                r.yield_stress,
                r.manning_n,
                r.cross_mu0,
                r.cross_mu_inf,
                r.cross_kb,
                r.gravity,
            ] {
                f.f64(v);
            }
        }
        None => {
            f.u8(0);
            f.u8(0);
            for _ in 0..8 {
                f.f64(0.0);
            }
        }
    }
    for b in fp.boundary {
        let (kind, slip) = code::boundary_code(b);
        f.u8(kind);
        f.f64(slip);
    }
    f
}

/// The forcing section and its counts for the header.
struct ForcingSection {
    bytes: W,
    entries: usize,
    points: usize,
}

/// The scene's inflows and stages in scene order (later ones win, as in `run`).
fn forcing_section(scene: &Scene, tags: &TagMap) -> ForcingSection {
    let mut fo = ForcingSection {
        bytes: W(Vec::new()),
        entries: 0,
        points: 0,
    };
    for b in &scene.boundaries {
        let Some(&s) = tags.slot.get(&b.tag) else {
            continue;
        };
        let w = &mut fo.bytes;
        match &b.condition {
            BoundaryCondition::Inflow {
                hydrograph: h, cv, ..
            } => {
                w.u8(s as u8);
                w.u8(forcing_kind::INFLOW);
                w.u16(0);
                w.f64(0.0);
                w.u32(h.t.len() as u32);
                // Without a Cv column, the constant (or 0) in every row: interpolating a
                // constant column gives that constant exactly, as `run`'s fallback does.
                let c0 = cv.unwrap_or(0.0);
                for i in 0..h.t.len() {
                    w.f64(h.t[i]);
                    w.f64(h.q[i]);
                    w.f64(h.cv.as_ref().map_or(c0, |c| c[i]));
                }
                fo.entries += 1;
                fo.points += h.t.len();
            }
            BoundaryCondition::Stage(eta) => {
                w.u8(s as u8);
                w.u8(forcing_kind::STAGE);
                w.u16(0);
                w.f64(*eta);
                w.u32(0);
                fo.entries += 1;
            }
            _ => {}
        }
    }
    fo
}

/// Initial state: q = H u computed in f64, then rounded, as `run` does.
fn initial_section(scene: &Scene, pb: u8) -> W {
    let mut ini = W(Vec::new());
    let st = &scene.initial;
    let n = scene.sizes().nodes;
    for i in 0..n {
        ini.real(st.h[i], pb);
    }
    for i in 0..n {
        ini.real(st.h[i] * st.u[i], pb);
    }
    for i in 0..n {
        ini.real(st.h[i] * st.v[i], pb);
    }
    ini
}

/// DEM parameters, exactly as `run` builds them (in f64), and the particles, resolved as
/// `run` inserts them.
fn dem_section(scene: &Scene, sd: &crate::scene::DemSpec) -> Result<W, InputError> {
    let mut d = W(Vec::new());
    let p = dem_params::<f64>(scene, sd);
    d.f64(p.gravity);
    d.f64(p.fluid_density);
    d.f64(p.dry_depth);
    let (dk, d0, d1) = code::drag_code(p.drag);
    d.u8(dk);
    d.f64(d0);
    d.f64(d1);
    let (sk, s0) = code::stiffness_code(p.stiffness);
    d.u8(sk);
    d.f64(s0);
    for v in [
        p.restitution,
        p.kt_ratio,
        p.ct_ratio,
        p.mu_particle,
        p.mu_bed,
        p.mu_wall,
        p.steps_per_contact,
        p.deposit_speed,
    ] {
        d.f64(v);
    }
    d.u32(p.max_substeps);
    d.f64(p.skin_ratio);
    // Version 2: the resting criterion.
    d.f64(p.rest_speed);
    d.f64(p.rest_time);
    d.f64(p.rest_force_ratio);
    d.u32(0);
    for p in &scene.particles {
        let (loc, z) = crate::run::release_spot(scene, p)?;
        let r = 0.5 * p.d;
        for v in [
            p.time,
            p.x,
            p.y,
            z,
            p.v[0],
            p.v[1],
            p.v[2],
            r,
            p.density,
            image::release_mode(p.with_flow),
        ] {
            d.f64(v);
        }
        d.u32(loc.triangle);
    }
    Ok(d)
}

/// Runs an image on the host through [`image::run`], over buffers sized by its header.
pub fn run_image<R: Real>(bytes: &[u8]) -> Result<RunResult, k::Error> {
    let img = Image::parse(bytes)?;
    let s = img.header.storage();
    let mut reals = vec![R::ZERO; s.reals];
    let mut words = vec![0u32; s.words];
    let mut edges = vec![[0u32; 3]; s.edges];
    let mut contacts = vec![ContactList::<R, DEFAULT_CONTACTS>::new(); s.contact_lists];
    image::run::<R>(
        &img,
        &mut reals,
        &mut words,
        &mut edges,
        &mut contacts,
        |_, _| {},
    )
}

/// Runs an image in the precision it was exported for (f32 or f64).
pub fn run_image_any(bytes: &[u8]) -> Result<RunResult, k::Error> {
    match image::Header::read(bytes)?.precision {
        4 => run_image::<f32>(bytes),
        _ => run_image::<f64>(bytes),
    }
}

/// `debrisflow export SCENE --out FILE [--precision P]`: writes the image and prints its
/// size, the RAM a device needs for its state and the host's digest of a run of it.
pub fn cmd_export(scene: &Scene, out: &Path, precision: Precision) -> Result<String, String> {
    let bytes = image_bytes(scene, precision).map_err(|e| e.to_string())?;
    std::fs::write(out, &bytes).map_err(|e| format!("{}: {e}", out.display()))?;
    let h = image::Header::read(&bytes).map_err(|e| e.to_string())?;
    let mut s = format!(
        "wrote {} ({} bytes, {} precision): {} nodes, {} triangles, {} particles\n",
        out.display(),
        bytes.len(),
        if h.precision == 4 { "f32" } else { "f64" },
        h.nodes,
        h.triangles,
        h.particles,
    );
    s.push_str(&footprint(&h));
    Ok(s)
}

/// Stack high-water marks measured by the firmware (painted stack) on the parity scene
/// under qemu mps2-an386, bytes: the kernel's stack use does not grow with the mesh.
pub const MEASURED_STACK: [(u8, usize); 2] = [(4, 6468), (8, 10480)];

/// The Cortex-M4 footprint of an image: static state (the kernel's storage functions),
/// measured stack, flash for the image, and whether it fits a 256 KiB part.
pub fn footprint(h: &image::Header) -> String {
    let state = state_ram(h);
    let stack = MEASURED_STACK
        .iter()
        .find(|s| s.0 == h.precision)
        .map_or(0, |s| s.1);
    let total = state + stack;
    let fits = total <= 256 * 1024;
    format!(
        "cortex-m4 footprint: state {state} B (statics) + stack ~{stack} B (measured) = {total} B \
         RAM ({}); flash: image {} B + firmware code ~150 KiB (f32) or ~180 KiB (f64), measured\n",
        if fits {
            "fits in 256 KiB"
        } else {
            "does NOT fit in 256 KiB"
        },
        image::HEADER_LEN + h.payload_len
    )
}

/// Bytes of kernel state (the static buffers of the firmware) for an image.
pub fn state_ram(h: &image::Header) -> usize {
    let s = h.storage();
    if h.precision == 4 {
        s.bytes::<f32, DEFAULT_CONTACTS>()
    } else {
        s.bytes::<f64, DEFAULT_CONTACTS>()
    }
}

/// Static state bytes for a mesh of `nodes`/`triangles`, `edges` boundary edges and
/// `particles` boulders in precision `R`.
pub fn state_ram_for<R: Real>(
    nodes: usize,
    triangles: usize,
    edges: usize,
    particles: usize,
) -> usize {
    image::storage(nodes, triangles, edges, particles).bytes::<R, DEFAULT_CONTACTS>()
}

/// The `export` subcommand: exit 0 on success, 2 on bad input.
pub fn cli(scene: &Path, out: &Path, precision: Option<Precision>) -> std::process::ExitCode {
    let sc = match Scene::load(scene) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return std::process::ExitCode::from(2);
        }
    };
    match cmd_export(&sc, out, precision.unwrap_or(Precision::F32)) {
        Ok(msg) => {
            print!("{msg}");
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::from(2)
        }
    }
}
