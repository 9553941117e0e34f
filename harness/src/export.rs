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
use debrisflow_kernel::dem::{ContactList, DragLaw, Stiffness, DEFAULT_CONTACTS};
use debrisflow_kernel::fluid::{BoundaryKind, MomentumForm};
use debrisflow_kernel::image::{self, forcing_kind, section, Image, RunResult};
use debrisflow_kernel::rheology::RheologyKind;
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
    let hm = &scene.mesh;
    let sz = scene.sizes();
    let has_dem = scene.dem.is_some() && sz.particle_capacity > 0;
    let np = if has_dem { sz.particle_capacity } else { 0 };

    // Mesh.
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

    // Fluid parameters, exactly as `run` builds them (in f64).
    let fp = fluid_params::<f64>(scene, &tags);
    let mut f = W(Vec::new());
    for v in [
        fp.gravity, fp.lumping, fp.courant, fp.h_min, fp.lapidus, fp.dt_min, fp.dt_max,
    ] {
        f.f64(v);
    }
    f.u8(match fp.momentum {
        MomentumForm::Conservative => 0,
        MomentumForm::Velocity => 1,
        MomentumForm::ConservativeDonor => 2,
    });
    match fp.rheology {
        Some(r) => {
            f.u8(1);
            f.u8(match r.kind {
                RheologyKind::Manning => 0,
                RheologyKind::Newtonian => 1,
                RheologyKind::Bingham => 2,
                RheologyKind::Cross => 3,
                RheologyKind::BinghamSheet => 4,
            });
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
        let (kind, slip) = match b {
            BoundaryKind::Wall { slip } => (0, slip),
            BoundaryKind::Inflow => (1, 0.0),
            BoundaryKind::Outflow => (2, 0.0),
            BoundaryKind::Stage => (3, 0.0),
        };
        f.u8(kind);
        f.f64(slip);
    }

    // Forcing: the scene's inflows and stages in scene order (later ones win, as in `run`).
    let mut fo = W(Vec::new());
    let (mut nforce, mut npoints) = (0usize, 0usize);
    for b in &scene.boundaries {
        let Some(&s) = tags.slot.get(&b.tag) else {
            continue;
        };
        match &b.condition {
            BoundaryCondition::Inflow { hydrograph, cv } => {
                let h = hydrograph;
                fo.u8(s as u8);
                fo.u8(forcing_kind::INFLOW);
                fo.u16(0);
                fo.f64(0.0);
                fo.u32(h.t.len() as u32);
                // Without a Cv column, the constant (or 0) in every row: interpolating a
                // constant column gives that constant exactly, as `run`'s fallback does.
                let c0 = cv.unwrap_or(0.0);
                for i in 0..h.t.len() {
                    fo.f64(h.t[i]);
                    fo.f64(h.q[i]);
                    fo.f64(h.cv.as_ref().map_or(c0, |c| c[i]));
                }
                nforce += 1;
                npoints += h.t.len();
            }
            BoundaryCondition::Stage(eta) => {
                fo.u8(s as u8);
                fo.u8(forcing_kind::STAGE);
                fo.u16(0);
                fo.f64(*eta);
                fo.u32(0);
                nforce += 1;
            }
            _ => {}
        }
    }

    // Initial state: q = H u computed in f64, then rounded, as `run` does.
    let mut ini = W(Vec::new());
    let st = &scene.initial;
    for i in 0..sz.nodes {
        ini.real(st.h[i], pb);
    }
    for i in 0..sz.nodes {
        ini.real(st.h[i] * st.u[i], pb);
    }
    for i in 0..sz.nodes {
        ini.real(st.h[i] * st.v[i], pb);
    }

    // DEM parameters and the particles, resolved as `run` inserts them.
    let mut d = W(Vec::new());
    let mut two_way = true;
    if let (true, Some(sd)) = (has_dem, scene.dem.as_ref()) {
        two_way = sd.coupling != CouplingMode::OneWay;
        let p = dem_params::<f64>(scene, sd);
        d.f64(p.gravity);
        d.f64(p.fluid_density);
        d.f64(p.dry_depth);
        let (dk, d0, d1) = match p.drag {
            DragLaw::Constant { cd } => (0, cd, 0.0),
            DragLaw::Stokes { viscosity } => (1, viscosity, 0.0),
            DragLaw::SchillerNaumann { viscosity } => (2, viscosity, 0.0),
            DragLaw::Bingham {
                viscosity,
                yield_stress,
            } => (3, viscosity, yield_stress),
        };
        d.u8(dk);
        d.f64(d0);
        d.f64(d1);
        let (sk, s0) = match p.stiffness {
            Stiffness::Constant { k_n } => (0, k_n),
            Stiffness::ContactDuration { t_c } => (1, t_c),
        };
        d.u8(sk);
        d.f64(s0);
        for v in [
            p.restitution,
            p.kt_ratio,
            p.ct_ratio,
            p.mu_particle,
            p.mu_bed,
            p.mu_wall,
            p.substep_factor,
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
                if p.with_flow {
                    image::RELEASE_WITH_FLOW
                } else {
                    image::RELEASE_AS_GIVEN
                },
            ] {
                d.f64(v);
            }
            d.u32(loc.triangle);
        }
    }

    let mut payload = W(Vec::new());
    section(&mut payload, section::MESH, m);
    section(&mut payload, section::FLUID, f);
    section(&mut payload, section::FORCING, fo);
    section(&mut payload, section::INITIAL, ini);
    if has_dem {
        section(&mut payload, section::DEM, d);
    }
    let mut out = W(Vec::with_capacity(image::HEADER_LEN + payload.0.len()));
    out.0.extend_from_slice(&image::MAGIC);
    out.u32(image::VERSION);
    out.u8(pb);
    let mut flags = 0u8;
    if has_dem {
        flags |= image::FLAG_DEM;
    }
    if two_way {
        flags |= image::FLAG_TWO_WAY;
    }
    out.u8(flags);
    out.u16(0);
    for n in [
        sz.nodes,
        sz.triangles,
        sz.boundary_edges,
        np,
        nforce,
        npoints,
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
pub const MEASURED_STACK: [(u8, usize); 2] = [(4, 6116), (8, 10272)];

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
