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
//!
//! An f32 image holds only values an f32 can: a value that is finite in f64 but beyond
//! the f32 range (|v| > 3.4028235e38), which a device would turn into an infinity, makes
//! the export fail with the value and what it is ([`image_bytes`]). The image file is
//! written through a temporary file and a rename ([`crate::output::Staged`]), so a failed
//! or interrupted export leaves an earlier image whole.

use crate::error::InputError;
use crate::run::{dem_params, fluid_params, TagMap};
use crate::scene::{BoundaryCondition, Precision, Scene};
use debrisflow_kernel as k;
use debrisflow_kernel::coupling::CouplingMode;
use debrisflow_kernel::dem::Stepping;
use debrisflow_kernel::dem::{ContactList, DEFAULT_CONTACTS};
use debrisflow_kernel::image::{self, code, forcing_kind, section, Image, RunResult};
use debrisflow_kernel::Real;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

/// Little-endian byte sink for an image of precision `pb` (4 or 8 bytes a state real),
/// which notes the first value that the image's precision cannot hold.
struct W {
    bytes: Vec<u8>,
    pb: u8,
    /// What the first value beyond the f32 range is, and the value.
    overflow: Option<(String, f64)>,
}

impl W {
    fn new(pb: u8) -> Self {
        W {
            bytes: Vec::new(),
            pb,
            overflow: None,
        }
    }
    fn u8(&mut self, v: u8) {
        self.bytes.push(v);
    }
    fn u16(&mut self, v: u16) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    /// A value the kernel reads as f64 (times, the header's schedule).
    fn f64(&mut self, v: f64) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    /// A parameter written as its f64 and converted with `R::from_f64` on reading.
    fn param(&mut self, v: f64, what: impl FnOnce() -> String) {
        self.check(v, what);
        self.f64(v);
    }
    /// A state real in the export precision.
    fn real(&mut self, v: f64, what: impl FnOnce() -> String) {
        self.check(v, what);
        if self.pb == 4 {
            self.bytes.extend_from_slice(&(v as f32).to_le_bytes());
        } else {
            self.f64(v);
        }
    }
    /// Notes `v` when an f32 image would turn it into an infinity.
    fn check(&mut self, v: f64, what: impl FnOnce() -> String) {
        if self.pb == 4 && self.overflow.is_none() && v.is_finite() && (v as f32).is_infinite() {
            self.overflow = Some((what(), v));
        }
    }
}

fn section(out: &mut W, id: u32, body: W) {
    out.u32(id);
    out.u32(body.bytes.len() as u32);
    out.bytes.extend_from_slice(&body.bytes);
    if out.overflow.is_none() {
        out.overflow = body.overflow;
    }
}

/// The image of `scene` for `precision` (fast32 images are f32 images). An f32 image of a
/// scene with a value beyond the f32 range is an input error naming the value.
pub fn image_bytes(scene: &Scene, precision: Precision) -> Result<Vec<u8>, InputError> {
    let pb: u8 = match precision {
        Precision::F64 => 8,
        Precision::F32 | Precision::Fast32 => 4,
    };
    if let Some(b) = scene
        .boundaries
        .iter()
        .find(|b| matches!(b.condition, BoundaryCondition::OutflowRating(_)))
    {
        return Err(InputError::file(
            &scene.file,
            format!(
                "boundary tag {} is a rating-curve outflow, which a scene image (format \
                 version {}) cannot hold; run the scene with `debrisflow run`",
                b.tag,
                image::VERSION
            ),
        ));
    }
    let tags = TagMap::new(scene)?;
    let fp = fluid_params::<f64>(scene, &tags);
    let Some(numerics) = image::Numerics::of(&fp).word() else {
        return Err(InputError::key(
            &scene.file,
            "fluid.stages",
            "a scene image holds at most 7 stages per step",
        ));
    };
    let kind = scene.fluid.rheology.kind;
    if code::rheology_code(kind).is_none() {
        return Err(InputError::key(
            &scene.file,
            "fluid.rheology",
            format!(
                "rheology = \"{}\" cannot be exported yet: the device image's fluid section \
                 does not carry its parameters; run the scene with `debrisflow run`",
                kind.name()
            ),
        ));
    }
    if !scene.structures.is_empty() {
        return Err(InputError::key(
            &scene.file,
            "structures",
            "a scene with [[structures]] cannot be exported yet: the device image does not \
             carry structures; run the scene with `debrisflow run`",
        ));
    }
    let sz = scene.sizes();
    let dem = scene.dem.as_ref().filter(|_| sz.particle_capacity > 0);
    let forcing = forcing_section(scene, &tags, pb);
    let mut payload = W::new(pb);
    section(&mut payload, section::MESH, mesh_section(scene, &tags, pb));
    section(&mut payload, section::FLUID, fluid_section(&fp, pb));
    section(&mut payload, section::FORCING, forcing.bytes);
    section(&mut payload, section::INITIAL, initial_section(scene, pb));
    if let Some(d) = dem {
        section(&mut payload, section::DEM, dem_section(scene, d, pb)?);
    }
    if let Some((what, v)) = payload.overflow {
        return Err(InputError::file(
            &scene.file,
            format!(
                "{what} = {v:?} is beyond the range of an f32 image (largest finite f32 {:e}); \
                 export this scene with --precision f64",
                f32::MAX
            ),
        ));
    }
    let mut out = W::new(pb);
    out.bytes = Vec::with_capacity(image::HEADER_LEN + payload.bytes.len());
    out.bytes.extend_from_slice(&image::MAGIC);
    out.u32(image::VERSION);
    out.u8(pb);
    let mut flags = 0u8;
    if dem.is_some() {
        flags |= image::FLAG_DEM;
    }
    if dem.is_none_or(|d| d.coupling != CouplingMode::OneWay) {
        flags |= image::FLAG_TWO_WAY;
    }
    if dem.is_some_and(|d| d.stepping == Stepping::Uniform) {
        flags |= image::FLAG_UNIFORM_DEM;
    }
    out.u8(flags);
    out.u16(numerics);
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
    out.u32(payload.bytes.len() as u32);
    out.bytes.extend_from_slice(&[0; 8]);
    debug_assert_eq!(out.bytes.len(), image::HEADER_LEN);
    out.bytes.extend_from_slice(&payload.bytes);
    let sum = image::checksum(&out.bytes);
    out.bytes[image::HEADER_LEN - 8..image::HEADER_LEN].copy_from_slice(&sum.to_le_bytes());
    Ok(out.bytes)
}

/// Node coordinates and bed in the export precision, triangles, tagged boundary edges
/// (tag slots of [`TagMap`]), in the kernel's numbering as `run` hands them over
/// ([`Scene::numbering`]; errors name the mesh's own node numbers).
fn mesh_section(scene: &Scene, tags: &TagMap, pb: u8) -> W {
    let hm = &scene.numbering.kernel_mesh(&scene.mesh);
    let node = |k: usize| scene.numbering.original_node(k as u32);
    let mut m = W::new(pb);
    for (name, a) in [("x", &hm.x), ("y", &hm.y), ("bed z", &hm.z)] {
        for (k, &v) in a.iter().enumerate() {
            m.real(v, || format!("node {}: {name}", node(k)));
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

/// Fluid parameters `fp`, exactly as `run` builds them (in f64).
fn fluid_section(fp: &k::fluid::FluidParams<f64>, pb: u8) -> W {
    let mut f = W::new(pb);
    for (name, v) in [
        ("gravity", fp.gravity),
        ("lumping", fp.lumping),
        ("courant", fp.courant),
        ("h_min", fp.h_min),
        ("lapidus", fp.lapidus),
        ("dt_min", fp.dt_min),
        ("dt_max", fp.dt_max),
    ] {
        f.param(v, || format!("fluid parameter {name}"));
    }
    match fp.rheology {
        Some(r) => {
            f.u8(1);
            // `image_bytes` has refused the laws without a code.
            f.u8(code::rheology_code(r.kind).unwrap_or(u8::MAX));
            for (name, v) in [
                ("density", r.density),
                ("viscosity", r.viscosity),
                ("yield_stress", r.yield_stress),
                ("manning_n", r.manning_n),
                ("cross_mu0", r.cross_mu0),
                ("cross_mu_inf", r.cross_mu_inf),
                ("cross_kb", r.cross_kb),
                ("gravity", r.gravity),
                ("side_wall_width", r.side_wall_width),
                ("chezy_c", r.chezy_c),
            ] {
                f.param(v, || format!("rheology parameter {name}"));
            }
        }
        None => {
            f.u8(0);
            f.u8(0);
            for _ in 0..10 {
                f.f64(0.0);
            }
        }
    }
    for (slot, b) in fp.boundary.into_iter().enumerate() {
        // `image_bytes` refused the kinds an image cannot hold; u8::MAX is no code.
        let (kind, slip) = code::boundary_code(b).unwrap_or((u8::MAX, 0.0));
        f.u8(kind);
        f.param(slip, || format!("wall slip of boundary slot {slot}"));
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
fn forcing_section(scene: &Scene, tags: &TagMap, pb: u8) -> ForcingSection {
    let mut fo = ForcingSection {
        bytes: W::new(pb),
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
                    let at = || format!("inflow of boundary tag {}, point {i}", b.tag);
                    w.f64(h.t[i]);
                    w.param(h.q[i], || format!("{}: discharge", at()));
                    w.param(h.cv.as_ref().map_or(c0, |c| c[i]), || {
                        format!("{}: concentration", at())
                    });
                }
                fo.entries += 1;
                fo.points += h.t.len();
            }
            BoundaryCondition::Stage(eta) => {
                w.u8(s as u8);
                w.u8(forcing_kind::STAGE);
                w.u16(0);
                w.param(*eta, || format!("stage of boundary tag {}", b.tag));
                w.u32(0);
                fo.entries += 1;
            }
            _ => {}
        }
    }
    fo
}

/// Initial state: q = H u computed in f64, then rounded, as `run` does, in the kernel's
/// node order.
fn initial_section(scene: &Scene, pb: u8) -> W {
    let mut ini = W::new(pb);
    let st = &scene.initial;
    let n = scene.sizes().nodes;
    let node = |k: usize| scene.numbering.original_node(k as u32) as usize;
    for i in (0..n).map(node) {
        ini.real(st.h[i], || format!("node {i}: initial depth"));
    }
    for i in (0..n).map(node) {
        ini.real(st.h[i] * st.u[i], || {
            format!("node {i}: initial discharge qx")
        });
    }
    for i in (0..n).map(node) {
        ini.real(st.h[i] * st.v[i], || {
            format!("node {i}: initial discharge qy")
        });
    }
    ini
}

/// DEM parameters, exactly as `run` builds them (in f64), and the particles, resolved as
/// `run` inserts them.
fn dem_section(scene: &Scene, sd: &crate::scene::DemSpec, pb: u8) -> Result<W, InputError> {
    let mut d = W::new(pb);
    let p = dem_params::<f64>(scene, sd);
    let what = |name: &'static str| move || format!("DEM parameter {name}");
    d.param(p.gravity, what("gravity"));
    d.param(p.fluid_density, what("fluid_density"));
    d.param(p.dry_depth, what("dry_depth"));
    let (dk, d0, d1) = code::drag_code(p.drag);
    d.u8(dk);
    d.param(d0, what("drag law's first value"));
    d.param(d1, what("drag law's second value"));
    let (sk, s0) = code::stiffness_code(p.stiffness);
    d.u8(sk);
    d.param(s0, what("stiffness"));
    for (name, v) in [
        ("restitution", p.restitution),
        ("kt_ratio", p.kt_ratio),
        ("ct_ratio", p.ct_ratio),
        ("mu_particle", p.mu_particle),
        ("mu_bed", p.mu_bed),
        ("mu_wall", p.mu_wall),
        ("steps_per_contact", p.steps_per_contact),
        ("deposit_speed", p.deposit_speed),
    ] {
        d.param(v, what(name));
    }
    d.u32(p.max_substeps);
    d.param(p.skin_ratio, what("skin_ratio"));
    // Version 2: the resting criterion.
    d.param(p.rest_speed, what("rest_speed"));
    d.param(p.rest_time, what("rest_time"));
    d.param(p.rest_force_ratio, what("rest_force_ratio"));
    d.u32(0);
    for p in &scene.particles {
        let (loc, z) = crate::run::release_spot(scene, p)?;
        let r = 0.5 * p.d;
        // The release time stays f64 on the device; the rest become reals.
        d.f64(p.time);
        for (name, v) in [
            ("x", p.x),
            ("y", p.y),
            ("z", z),
            ("velocity x", p.v[0]),
            ("velocity y", p.v[1]),
            ("velocity z", p.v[2]),
            ("radius", r),
            ("density", p.density),
        ] {
            d.param(v, || format!("particle {}: {name}", p.id));
        }
        d.f64(image::release_mode(p.with_flow));
        d.u32(scene.numbering.elem(loc.triangle));
    }
    Ok(d)
}

/// Runs an image on the host through [`image::run`], over buffers sized by its header.
pub fn run_image<R: Real>(bytes: &[u8]) -> Result<RunResult, k::Error> {
    let img = Image::parse(bytes)?;
    let s = img.header.storage();
    let mut reals = vec![R::ZERO; s.reals];
    let mut words = vec![0u32; s.words];
    let mut contacts = vec![ContactList::<R, DEFAULT_CONTACTS>::new(); s.contact_lists];
    image::run::<R>(&img, &mut reals, &mut words, &mut contacts, |_, _| {})
}

/// Runs an image in the precision it was exported for (f32 or f64).
pub fn run_image_any(bytes: &[u8]) -> Result<RunResult, k::Error> {
    match image::Header::read(bytes)?.precision {
        4 => run_image::<f32>(bytes),
        _ => run_image::<f64>(bytes),
    }
}

/// `debrisflow export SCENE --out FILE [--precision P]`: writes the image and returns
/// the report (its size, the RAM a device needs for its state); `None` when `stop` was
/// set before the image was renamed into place (nothing written, an earlier file kept).
pub fn cmd_export(
    scene: &Scene,
    out: &Path,
    precision: Precision,
    stop: &AtomicBool,
) -> Result<Option<String>, InputError> {
    let bytes = image_bytes(scene, precision)?;
    let h = image::Header::read(&bytes)
        .map_err(|e| InputError::file(&scene.file, format!("exported image unreadable: {e}")))?;
    let staged = crate::output::Staged::new(out, &bytes)?;
    staged.sync()?;
    if stop.load(Ordering::SeqCst) {
        return Ok(None);
    }
    staged.commit()?;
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
    Ok(Some(s))
}

/// Stack high-water marks measured by the firmware (painted stack) under qemu
/// mps2-an386, bytes, the largest over the scenes of `kernel/firmware/README.md`
/// (f32: `m4_2000.toml`, 18,836 B, whose enduring boulder clusters take the deepest
/// frames, against 14,448 B for `coupled.toml`; f64: `coupled.toml`): the kernel's stack
/// use does not grow with the mesh, but it does with the code paths a scene takes.
pub const MEASURED_STACK: [(u8, usize); 2] = [(4, 18836), (8, 25340)];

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
         RAM ({}); flash: image {} B + firmware code ~240 KiB (f32) or ~300 KiB (f64), measured\n",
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
