//! Scene images: a compact, versioned, little-endian binary form of everything the kernel
//! needs for a run, and [`run`], which runs one to completion over caller-provided
//! buffers. The host harness writes images (`debrisflow export`); a device embeds one
//! (`include_bytes!`) and calls the same [`run`] as the host, so the two give the same
//! digest by construction (the [determinism contract](crate)): both are the kernel's one
//! time loop, [`drive::run`].
//!
//! ## Layout (version 6: the header's numerics word, [`Numerics`], holds the fluid's
//! scheme, stage count, momentum form and momentum correction, which size its storage,
//! and the fluid section no longer holds the momentum form; version 4 stored the DEM
//! sub-step as sub-steps per contact duration, [`DemParams::steps_per_contact`], where
//! version 3 stored its inverse; version 3 added the release mode of each particle record
//! to version 2, which added the DEM resting criterion)
//! A fixed [`HEADER_LEN`]-byte header, then the payload, a sequence of sections
//! `(id: u32, len: u32, bytes)` in the order mesh, fluid, forcing, initial state and (only
//! when the header says so) DEM. All integers are little-endian `u32` unless noted,
//! all scalars little-endian IEEE 754.
//!
//! | header field | type |
//! | --- | --- |
//! | magic [`MAGIC`] | 8 bytes |
//! | version [`VERSION`] | u32 |
//! | precision: bytes per *state* real (4 = f32, 8 = f64) | u8 |
//! | flags: bit 0 DEM present, bit 1 two-way coupling | u8 |
//! | fluid numerics word ([`Numerics::word`]) | u16 |
//! | nodes, triangles, boundary edges, particles, forcing entries, hydrograph points | 6 × u32 |
//! | end time, output interval, s | 2 × f64 |
//! | payload length, bytes | u32 |
//! | FNV-1a of the header's first 60 bytes, then the payload | u64 |
//!
//! The per-node arrays (x, y, z_b, H, qx, qy) are stored in the precision the image was
//! exported for: they are exactly the values the harness converts with `R::from_f64`, so
//! storing them rounded loses nothing for that precision. Every parameter, time,
//! hydrograph point and particle is stored as f64, because the harness computes with
//! them in f64 before converting (forcing is interpolated in f64 at the time the fluid
//! step asks for, its midpoint, exactly as the harness does).
//!
//! A particle record is: release time, x, y, z, vx, vy, vz, radius, density, release
//! mode (f64: [`RELEASE_AS_GIVEN`] or, since version 3, [`RELEASE_WITH_FLOW`]), start
//! element (u32). The enum codes of the fluid and DEM sections are the named constants
//! of [`code`], whose `*_code` and decoding functions the writer and this reader share.
//!
//! ## Validation
//! [`Image::parse`] checks the magic, version, header and section lengths against the
//! counts, the checksum, that every scalar is finite, every index in range and every
//! enum code known; a corrupt or truncated image is an [`Error::BadImage`] (or the
//! kernel's own parameter/mesh error when it builds the state), never a panic.

use crate::coupling::CouplingMode;
use crate::dem::{
    ContactList, Dem, DemParams, DragLaw, NewParticle, Stepping, Stiffness, DEFAULT_CONTACTS,
};
use crate::digest::Digest;
use crate::drive::{self, DriveError, Release, ReleaseCursor, Schedule};
use crate::error::{Error, Result};
use crate::fluid::{self, Fluid, FluidParams, FluidScheme, Forcing, MomentumForm};
use crate::mesh::{Mesh, StorageLen, MAX_TAGS};
use crate::real::Real;
use crate::rheology::Rheology;
use crate::sim::Coupled;
use crate::storage::Carve;

/// The first 8 bytes of every image.
pub const MAGIC: [u8; 8] = *b"DFLWIMG\0";
/// The format version this kernel reads and the harness writes.
pub const VERSION: u32 = 6;
/// Bytes of the fixed header.
pub const HEADER_LEN: usize = 8 + 4 + 4 + 6 * 4 + 2 * 8 + 4 + 8;

/// Section ids, in payload order.
pub mod section {
    /// Node coordinates, bed, triangles, tagged boundary edges.
    pub const MESH: u32 = 1;
    /// Fluid parameters, rheology, boundary kind per tag.
    pub const FLUID: u32 = 2;
    /// Forcing entries (inflow hydrographs, stages).
    pub const FORCING: u32 = 3;
    /// Initial H, qx, qy.
    pub const INITIAL: u32 = 4;
    /// DEM parameters and the particle list.
    pub const DEM: u32 = 5;
}

/// Header flag: the image has a DEM section.
pub const FLAG_DEM: u8 = 1;
/// Header flag: two-way coupling.
pub const FLAG_TWO_WAY: u8 = 2;
/// Header flag: the particles take the uniform sub-step ([`Stepping::Uniform`]); without
/// it they take the default multirate stepping.
pub const FLAG_UNIFORM_DEM: u8 = 4;

/// Bytes of the fluid section (fixed).
pub const FLUID_LEN: usize = 7 * 8 + 1 + 1 + 10 * 8 + MAX_TAGS * (1 + 8);
/// Bytes of one forcing entry without its points.
pub const FORCING_ENTRY_LEN: usize = 4 + 8 + 4;
/// Bytes of one hydrograph point (t, Q, Cv).
pub const POINT_LEN: usize = 3 * 8;
/// Bytes of the DEM parameter block.
pub const DEM_PARAMS_LEN: usize = 3 * 8 + 1 + 2 * 8 + 1 + 8 + 8 * 8 + 4 + 8 + 3 * 8 + 4;
/// Release mode of a particle record: start with the stored velocity.
pub const RELEASE_AS_GIVEN: f64 = 0.0;
/// Release mode of a particle record: start with the flow ([`crate::release::with_flow`]).
pub const RELEASE_WITH_FLOW: f64 = 1.0;

/// Bytes of one particle record.
pub const PARTICLE_LEN: usize = 10 * 8 + 4;

/// Forcing entry kinds.
pub mod forcing_kind {
    /// An inflow hydrograph (points give t, Q, Cv).
    pub const INFLOW: u8 = 1;
    /// A constant stage (the entry's value, no points).
    pub const STAGE: u8 = 2;
}

/// The release mode of a particle record ([`RELEASE_WITH_FLOW`] or [`RELEASE_AS_GIVEN`]).
pub fn release_mode(with_flow: bool) -> f64 {
    if with_flow {
        RELEASE_WITH_FLOW
    } else {
        RELEASE_AS_GIVEN
    }
}

/// Whether release mode `mode` starts the particle with the flow; `None` if unknown.
pub fn release_with_flow(mode: f64) -> Option<bool> {
    if mode == RELEASE_AS_GIVEN {
        Some(false)
    } else if mode == RELEASE_WITH_FLOW {
        Some(true)
    } else {
        None
    }
}

/// The enum codes of the fluid and DEM sections (one `u8` each), with the encoding
/// (`*_code`) and decoding functions that the writer (`debrisflow export`) and this
/// reader share. Values carried by a variant travel beside its code (a wall's friction, a
/// drag law's viscosity and yield stress, the stiffness).
pub mod code {
    use crate::dem::{DragLaw, Stiffness};
    use crate::fluid::{BoundaryKind, FluidScheme, MomentumForm};
    use crate::real::Real;
    use crate::rheology::RheologyKind;

    /// [`FluidScheme::LowOrder`].
    pub const SCHEME_LOW_ORDER: u8 = 0;
    /// [`FluidScheme::HighResolution`].
    pub const SCHEME_HIGH_RESOLUTION: u8 = 1;
    /// [`FluidScheme::Fct`].
    pub const SCHEME_FCT: u8 = 2;

    /// The code of a fluid scheme.
    pub const fn scheme_code(s: FluidScheme) -> u8 {
        match s {
            FluidScheme::LowOrder => SCHEME_LOW_ORDER,
            FluidScheme::HighResolution => SCHEME_HIGH_RESOLUTION,
            FluidScheme::Fct => SCHEME_FCT,
        }
    }

    /// The fluid scheme of a code.
    pub const fn fluid_scheme(c: u8) -> Option<FluidScheme> {
        Some(match c {
            SCHEME_LOW_ORDER => FluidScheme::LowOrder,
            SCHEME_HIGH_RESOLUTION => FluidScheme::HighResolution,
            SCHEME_FCT => FluidScheme::Fct,
            _ => return None,
        })
    }

    /// [`MomentumForm::Conservative`].
    pub const MOMENTUM_CONSERVATIVE: u8 = 0;
    /// [`MomentumForm::Velocity`].
    pub const MOMENTUM_VELOCITY: u8 = 1;
    /// [`MomentumForm::ConservativeDonor`].
    pub const MOMENTUM_CONSERVATIVE_DONOR: u8 = 2;
    /// [`MomentumForm::ConservativeCompression`].
    pub const MOMENTUM_CONSERVATIVE_COMPRESSION: u8 = 3;
    /// [`MomentumForm::ConservativeShock`].
    pub const MOMENTUM_CONSERVATIVE_SHOCK: u8 = 4;
    /// [`MomentumForm::ConservativeGraph`].
    pub const MOMENTUM_CONSERVATIVE_GRAPH: u8 = 5;

    /// [`RheologyKind::Manning`].
    pub const RHEOLOGY_MANNING: u8 = 0;
    /// [`RheologyKind::Newtonian`].
    pub const RHEOLOGY_NEWTONIAN: u8 = 1;
    /// [`RheologyKind::Bingham`].
    pub const RHEOLOGY_BINGHAM: u8 = 2;
    /// [`RheologyKind::Cross`].
    pub const RHEOLOGY_CROSS: u8 = 3;
    /// [`RheologyKind::BinghamSheet`].
    pub const RHEOLOGY_BINGHAM_SHEET: u8 = 4;
    /// [`RheologyKind::Chezy`].
    pub const RHEOLOGY_CHEZY: u8 = 5;

    /// [`BoundaryKind::Wall`] with a finite friction coefficient (value: C_w).
    pub const BOUNDARY_WALL: u8 = 0;
    /// [`BoundaryKind::Wall`] with C_w = +∞, no slip (value 0: an image holds only
    /// finite scalars).
    pub const BOUNDARY_WALL_NO_SLIP: u8 = 10;
    /// [`BoundaryKind::Inflow`] (value: the supercritical inflow depth, 0 = critical).
    pub const BOUNDARY_INFLOW: u8 = 1;
    /// [`BoundaryKind::Outflow`].
    pub const BOUNDARY_OUTFLOW: u8 = 2;
    /// [`BoundaryKind::Stage`].
    pub const BOUNDARY_STAGE: u8 = 3;
    /// [`BoundaryKind::OutflowCritical`].
    pub const BOUNDARY_OUTFLOW_CRITICAL: u8 = 4;

    /// [`DragLaw::Constant`] (values: C_d, 0).
    pub const DRAG_CONSTANT: u8 = 0;
    /// [`DragLaw::Stokes`] (values: viscosity, 0).
    pub const DRAG_STOKES: u8 = 1;
    /// [`DragLaw::SchillerNaumann`] (values: viscosity, 0).
    pub const DRAG_SCHILLER_NAUMANN: u8 = 2;
    /// [`DragLaw::Bingham`] (values: viscosity, yield stress).
    pub const DRAG_BINGHAM: u8 = 3;

    /// [`Stiffness::Constant`] (value: K_N).
    pub const STIFFNESS_CONSTANT: u8 = 0;
    /// [`Stiffness::ContactDuration`] (value: t_c).
    pub const STIFFNESS_CONTACT_DURATION: u8 = 1;

    /// The code of a momentum form.
    pub const fn momentum_code(m: MomentumForm) -> u8 {
        match m {
            MomentumForm::Conservative => MOMENTUM_CONSERVATIVE,
            MomentumForm::Velocity => MOMENTUM_VELOCITY,
            MomentumForm::ConservativeDonor => MOMENTUM_CONSERVATIVE_DONOR,
            MomentumForm::ConservativeCompression => MOMENTUM_CONSERVATIVE_COMPRESSION,
            MomentumForm::ConservativeShock => MOMENTUM_CONSERVATIVE_SHOCK,
            MomentumForm::ConservativeGraph => MOMENTUM_CONSERVATIVE_GRAPH,
        }
    }

    /// The momentum form of a code.
    pub const fn momentum_form(c: u8) -> Option<MomentumForm> {
        Some(match c {
            MOMENTUM_CONSERVATIVE => MomentumForm::Conservative,
            MOMENTUM_VELOCITY => MomentumForm::Velocity,
            MOMENTUM_CONSERVATIVE_DONOR => MomentumForm::ConservativeDonor,
            MOMENTUM_CONSERVATIVE_COMPRESSION => MomentumForm::ConservativeCompression,
            MOMENTUM_CONSERVATIVE_SHOCK => MomentumForm::ConservativeShock,
            MOMENTUM_CONSERVATIVE_GRAPH => MomentumForm::ConservativeGraph,
            _ => return None,
        })
    }

    /// The code of a rheology; `None` for the laws whose parameters the image's fixed
    /// fluid section does not carry ([`RheologyKind::Voellmy`],
    /// [`RheologyKind::HerschelBulkley`]).
    pub fn rheology_code(k: RheologyKind) -> Option<u8> {
        Some(match k {
            RheologyKind::Manning => RHEOLOGY_MANNING,
            RheologyKind::Newtonian => RHEOLOGY_NEWTONIAN,
            RheologyKind::Bingham => RHEOLOGY_BINGHAM,
            RheologyKind::Cross => RHEOLOGY_CROSS,
            RheologyKind::BinghamSheet => RHEOLOGY_BINGHAM_SHEET,
            RheologyKind::Chezy => RHEOLOGY_CHEZY,
            RheologyKind::Voellmy | RheologyKind::HerschelBulkley => return None,
        })
    }

    /// The rheology of a code.
    pub fn rheology_kind(c: u8) -> Option<RheologyKind> {
        Some(match c {
            RHEOLOGY_MANNING => RheologyKind::Manning,
            RHEOLOGY_NEWTONIAN => RheologyKind::Newtonian,
            RHEOLOGY_BINGHAM => RheologyKind::Bingham,
            RHEOLOGY_CROSS => RheologyKind::Cross,
            RHEOLOGY_BINGHAM_SHEET => RheologyKind::BinghamSheet,
            RHEOLOGY_CHEZY => RheologyKind::Chezy,
            _ => return None,
        })
    }

    /// The code and value (a finite wall friction, the supercritical inflow depth, or 0) of a
    /// boundary kind; `None` for a kind an image cannot hold (a rating-curve outflow: the
    /// fluid section has one scalar per tag).
    pub fn boundary_code<R: Real>(b: BoundaryKind<R>) -> Option<(u8, R)> {
        Some(match b {
            BoundaryKind::Wall { friction } if !friction.is_finite() => {
                (BOUNDARY_WALL_NO_SLIP, R::ZERO)
            }
            BoundaryKind::Wall { friction } => (BOUNDARY_WALL, friction),
            BoundaryKind::Inflow {
                supercritical_depth_m,
            } => (BOUNDARY_INFLOW, supercritical_depth_m),
            BoundaryKind::Outflow => (BOUNDARY_OUTFLOW, R::ZERO),
            BoundaryKind::OutflowCritical => (BOUNDARY_OUTFLOW_CRITICAL, R::ZERO),
            BoundaryKind::Stage => (BOUNDARY_STAGE, R::ZERO),
            BoundaryKind::OutflowRating { .. } => return None,
        })
    }

    /// The boundary kind of a code and its value.
    pub fn boundary_kind<R: Real>(c: u8, value: R) -> Option<BoundaryKind<R>> {
        Some(match c {
            BOUNDARY_WALL => BoundaryKind::Wall { friction: value },
            BOUNDARY_WALL_NO_SLIP => BoundaryKind::Wall {
                friction: R::from_f64(f64::INFINITY),
            },
            BOUNDARY_INFLOW => BoundaryKind::Inflow {
                supercritical_depth_m: value,
            },
            BOUNDARY_OUTFLOW => BoundaryKind::Outflow,
            BOUNDARY_OUTFLOW_CRITICAL => BoundaryKind::OutflowCritical,
            BOUNDARY_STAGE => BoundaryKind::Stage,
            _ => return None,
        })
    }

    /// The code and two values of a drag law.
    pub fn drag_code<R: Real>(d: DragLaw<R>) -> (u8, R, R) {
        match d {
            DragLaw::Constant { cd } => (DRAG_CONSTANT, cd, R::ZERO),
            DragLaw::Stokes { viscosity } => (DRAG_STOKES, viscosity, R::ZERO),
            DragLaw::SchillerNaumann { viscosity } => (DRAG_SCHILLER_NAUMANN, viscosity, R::ZERO),
            DragLaw::Bingham {
                viscosity,
                yield_stress,
            } => (DRAG_BINGHAM, viscosity, yield_stress),
        }
    }

    /// The drag law of a code and its two values.
    pub fn drag_law<R: Real>(c: u8, d0: R, d1: R) -> Option<DragLaw<R>> {
        Some(match c {
            DRAG_CONSTANT => DragLaw::Constant { cd: d0 },
            DRAG_STOKES => DragLaw::Stokes { viscosity: d0 },
            DRAG_SCHILLER_NAUMANN => DragLaw::SchillerNaumann { viscosity: d0 },
            DRAG_BINGHAM => DragLaw::Bingham {
                viscosity: d0,
                yield_stress: d1,
            },
            _ => return None,
        })
    }

    /// The code and value of a stiffness.
    pub fn stiffness_code<R: Real>(s: Stiffness<R>) -> (u8, R) {
        match s {
            Stiffness::Constant { k_n } => (STIFFNESS_CONSTANT, k_n),
            Stiffness::ContactDuration { t_c } => (STIFFNESS_CONTACT_DURATION, t_c),
        }
    }

    /// The stiffness of a code and its value.
    pub fn stiffness<R: Real>(c: u8, s0: R) -> Option<Stiffness<R>> {
        Some(match c {
            STIFFNESS_CONSTANT => Stiffness::Constant { k_n: s0 },
            STIFFNESS_CONTACT_DURATION => Stiffness::ContactDuration { t_c: s0 },
            _ => return None,
        })
    }
}

/// The fluid numerics of an image, in the header's numerics word: the choices that size
/// the fluid's storage (the scheme, its momentum correction, the donor form's advective
/// differences) and the rest of how the fluid is stepped, so that a device sizes its
/// statics from the header alone ([`storage`]) and runs what the host runs.
///
/// | bits | field |
/// | --- | --- |
/// | 0-1 | scheme ([`code::scheme_code`]) |
/// | 2-4 | stages per step |
/// | 5 | [`FluidParams::fct_momentum`] |
/// | 6 | [`FluidParams::fct_momentum_synchronized`] |
/// | 7-9 | momentum form ([`code::momentum_code`]) |
/// | 10-15 | 0 |
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Numerics {
    /// The spatial scheme.
    pub scheme: FluidScheme,
    /// Stages per time step.
    pub stages: usize,
    /// The momentum form.
    pub momentum: MomentumForm,
    /// [`FluidParams::fct_momentum`].
    pub fct_momentum: bool,
    /// [`FluidParams::fct_momentum_synchronized`].
    pub fct_momentum_synchronized: bool,
}

impl Numerics {
    /// The kernel's default numerics ([`FluidParams::default`]).
    pub const DEFAULT: Numerics = Numerics {
        scheme: FluidScheme::LowOrder,
        stages: fluid::ALPHAS.len(),
        momentum: MomentumForm::Conservative,
        fct_momentum: false,
        fct_momentum_synchronized: false,
    };

    /// The numerics of `p`.
    pub fn of<R: Real>(p: &FluidParams<R>) -> Numerics {
        Numerics {
            scheme: p.scheme,
            stages: p.stages,
            momentum: p.momentum,
            fct_momentum: p.fct_momentum,
            fct_momentum_synchronized: p.fct_momentum_synchronized,
        }
    }

    /// The header word; `None` when a field does not fit it (more than 7 stages).
    pub const fn word(&self) -> Option<u16> {
        if self.stages > 7 {
            return None;
        }
        Some(
            code::scheme_code(self.scheme) as u16
                | (self.stages as u16) << 2
                | (self.fct_momentum as u16) << 5
                | (self.fct_momentum_synchronized as u16) << 6
                | (code::momentum_code(self.momentum) as u16) << 7,
        )
    }

    /// The numerics of a header word; `None` for an unknown code or a set unused bit.
    /// (The stage count is checked with the other parameters, by
    /// [`FluidParams::validate`].)
    pub const fn from_word(w: u16) -> Option<Numerics> {
        if w >> 10 != 0 {
            return None;
        }
        let Some(scheme) = code::fluid_scheme((w & 3) as u8) else {
            return None;
        };
        let Some(momentum) = code::momentum_form(((w >> 7) & 7) as u8) else {
            return None;
        };
        Some(Numerics {
            scheme,
            stages: ((w >> 2) & 7) as usize,
            momentum,
            fct_momentum: w & (1 << 5) != 0,
            fct_momentum_synchronized: w & (1 << 6) != 0,
        })
    }

    /// Storage of the fluid with these numerics on `nodes` nodes and `elems` elements.
    pub const fn fluid_storage(&self, nodes: usize, elems: usize) -> StorageLen {
        Fluid::<'static, f32>::storage_len_for(
            nodes,
            elems,
            self.scheme,
            self.fct_momentum || self.fct_momentum_synchronized,
            matches!(self.momentum, MomentumForm::ConservativeDonor),
        )
    }
}

/// The header of an image.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Header {
    /// Format version.
    pub version: u32,
    /// Bytes per state real: 4 (exported for f32) or 8 (f64).
    pub precision: u8,
    /// [`FLAG_DEM`], [`FLAG_TWO_WAY`], [`FLAG_UNIFORM_DEM`].
    pub flags: u8,
    /// The fluid numerics (the header's numerics word).
    pub numerics: Numerics,
    /// Mesh nodes.
    pub nodes: usize,
    /// Triangles.
    pub triangles: usize,
    /// Tagged boundary edges.
    pub edges: usize,
    /// Particles (initial and timed releases).
    pub particles: usize,
    /// Forcing entries.
    pub forcings: usize,
    /// Hydrograph points over all entries.
    pub points: usize,
    /// End time, s.
    pub end_time: f64,
    /// Output interval, s (the harness steps to each output time; the time steps depend
    /// on it, so the image keeps it).
    pub output_interval: f64,
    /// Payload bytes.
    pub payload_len: usize,
    /// FNV-1a of the header up to the checksum, then the payload ([`checksum`]).
    pub checksum: u64,
}

/// Buffer lengths [`run`] needs for an image.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct RunStorage {
    /// Elements of the `R` buffer.
    pub reals: usize,
    /// Elements of the `u32` buffer.
    pub words: usize,
    /// Contact lists.
    pub contact_lists: usize,
}

impl RunStorage {
    /// Bytes for scalar `R` and contact capacity `C`.
    pub const fn bytes<R: Real, const C: usize>(&self) -> usize {
        self.reals * core::mem::size_of::<R>()
            + self.words * 4
            + self.contact_lists * core::mem::size_of::<ContactList<R, C>>()
    }
}

const fn max(a: usize, b: usize) -> usize {
    if a > b {
        a
    } else {
        b
    }
}

/// Buffer lengths for a run over a mesh of `nodes`/`triangles` with `edges` tagged
/// boundary edges and `particles` particles (0: fluid only), with the fluid numerics
/// `numerics`. A `const fn`, so a device can size its statics at compile time.
///
/// The mesh is built in place ([`Mesh::new_in_place`]): the staged node arrays and
/// triangles become its own, and what it needs only while it is built — the tagged
/// edges, the node → element lists and the boundary normals ([`Mesh::scratch_len`]) —
/// lies in the storage that later holds the fluid and the particles, so each buffer is
/// the larger of the two, not their sum.
pub const fn storage(
    nodes: usize,
    triangles: usize,
    edges: usize,
    particles: usize,
    numerics: Numerics,
) -> RunStorage {
    // The lengths do not depend on the scalar type; f32 only names one.
    let mesh = Mesh::<'static, f32>::in_place_len(nodes, triangles);
    let scratch = Mesh::<'static, f32>::scratch_len(nodes, triangles);
    let fluid = numerics.fluid_storage(nodes, triangles);
    let (dr, dw, dc) = if particles > 0 {
        let l = drive::dem_layout(particles);
        (l.reals(), l.words(), l.contact_lists())
    } else {
        (0, 0, 0)
    };
    RunStorage {
        reals: 3 * nodes + mesh.reals + max(scratch.reals, fluid.reals + dr),
        words: 3 * triangles + mesh.indices + max(scratch.indices + 3 * edges, fluid.indices + dw),
        contact_lists: dc,
    }
}

impl Header {
    /// Reads and checks the header of `img`: magic, version, lengths, checksum.
    pub fn read(img: &[u8]) -> Result<Header> {
        let mut r = Reader::new(img, 0);
        if img.len() < HEADER_LEN {
            return bad("image shorter than its header", img.len());
        }
        if r.bytes(8)? != MAGIC {
            return bad("bad magic (not a debrisflow scene image)", 0);
        }
        let version = r.u32()?;
        if version != VERSION {
            return bad("unsupported image version", 8);
        }
        let precision = r.u8()?;
        if precision != 4 && precision != 8 {
            return bad("precision must be 4 (f32) or 8 (f64) bytes", 12);
        }
        let flags = r.u8()?;
        if flags & !(FLAG_DEM | FLAG_TWO_WAY | FLAG_UNIFORM_DEM) != 0 {
            return bad("unknown header flags", 13);
        }
        let Some(numerics) = Numerics::from_word(r.u16()?) else {
            return bad("unknown fluid numerics word", 14);
        };
        let nodes = r.count()?;
        let triangles = r.count()?;
        let edges = r.count()?;
        let particles = r.count()?;
        let forcings = r.count()?;
        let points = r.count()?;
        let end_time = r.f64()?;
        let output_interval = r.f64()?;
        if !(end_time >= 0.0) || !end_time.is_finite() {
            return bad("end time must be finite and >= 0", r.pos - 16);
        }
        if !(output_interval > 0.0) || !output_interval.is_finite() {
            return bad("output interval must be finite and > 0", r.pos - 8);
        }
        if (flags & FLAG_DEM != 0) != (particles > 0) {
            return bad("DEM flag disagrees with the particle count", 13);
        }
        let payload_len = r.count()?;
        // Every counted item takes at least 12 payload bytes, so bounding the counts by
        // the payload keeps every length computed from them far from overflow, even
        // with a 32-bit usize.
        for (k, n) in [nodes, triangles, edges, particles, forcings, points]
            .into_iter()
            .enumerate()
        {
            if n > payload_len / 12 {
                return bad("count larger than the payload can hold", 16 + 4 * k);
            }
        }
        let checksum = r.u64()?;
        if img.len() - HEADER_LEN != payload_len {
            return bad(
                "payload length differs from the header's (truncated or padded)",
                img.len(),
            );
        }
        let got = self::checksum(img);
        if got != checksum {
            return bad("checksum mismatch", HEADER_LEN);
        }
        Ok(Header {
            version,
            precision,
            flags,
            numerics,
            nodes,
            triangles,
            edges,
            particles,
            forcings,
            points,
            end_time,
            output_interval,
            payload_len,
            checksum,
        })
    }

    /// Buffer lengths [`run`] needs for this image.
    pub fn storage(&self) -> RunStorage {
        storage(
            self.nodes,
            self.triangles,
            self.edges,
            self.particles,
            self.numerics,
        )
    }

    /// Whether the image has particles.
    pub fn has_dem(&self) -> bool {
        self.flags & FLAG_DEM != 0
    }

    /// Coupling mode.
    pub fn coupling(&self) -> CouplingMode {
        if self.flags & FLAG_TWO_WAY != 0 {
            CouplingMode::TwoWay
        } else {
            CouplingMode::OneWay
        }
    }
}

/// The checksum of an image: FNV-1a over every byte except the checksum field itself
/// (the header's first `HEADER_LEN - 8` bytes, then the payload). `img` must be at least
/// [`HEADER_LEN`] long.
pub fn checksum(img: &[u8]) -> u64 {
    let n = HEADER_LEN.min(img.len());
    Digest::new()
        .bytes(&img[..n.saturating_sub(8)])
        .bytes(&img[n..])
        .value()
}

fn bad<T>(what: &'static str, offset: usize) -> Result<T> {
    Err(Error::BadImage { what, offset })
}

/// A bounds-checked little-endian cursor.
#[derive(Clone)]
struct Reader<'a> {
    b: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn new(b: &'a [u8], pos: usize) -> Self {
        Reader { b, pos }
    }
    fn bytes(&mut self, n: usize) -> Result<&'a [u8]> {
        let end = match self.pos.checked_add(n) {
            Some(e) if e <= self.b.len() => e,
            _ => return bad("truncated", self.pos),
        };
        let s = &self.b[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    fn arr<const N: usize>(&mut self) -> Result<[u8; N]> {
        let s = self.bytes(N)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        Ok(a)
    }
    fn u8(&mut self) -> Result<u8> {
        Ok(self.arr::<1>()?[0])
    }
    fn u16(&mut self) -> Result<u16> {
        Ok(u16::from_le_bytes(self.arr()?))
    }
    fn u32(&mut self) -> Result<u32> {
        Ok(u32::from_le_bytes(self.arr()?))
    }
    fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(self.arr()?))
    }
    /// A count, bounded so that products with small record sizes cannot overflow.
    fn count(&mut self) -> Result<usize> {
        let at = self.pos;
        let v = self.u32()?;
        if v > (1 << 28) {
            return bad("count too large", at);
        }
        Ok(v as usize)
    }
    /// An f64 that must be finite.
    fn f64(&mut self) -> Result<f64> {
        let at = self.pos;
        let v = f64::from_bits(self.u64()?);
        if !v.is_finite() {
            return bad("non-finite value", at);
        }
        Ok(v)
    }
    /// A state real of `width` bytes, as f64 (finite).
    fn real(&mut self, width: u8) -> Result<f64> {
        if width == 8 {
            return self.f64();
        }
        let at = self.pos;
        let v = f32::from_bits(self.u32()?);
        if !v.is_finite() {
            return bad("non-finite value", at);
        }
        Ok(v as f64)
    }
    /// Opens section `id` of `len` bytes; returns a reader over it and skips it here.
    fn section(&mut self, id: u32, len: usize) -> Result<Reader<'a>> {
        let at = self.pos;
        if self.u32()? != id {
            return bad("unexpected section id", at);
        }
        let got = self.u32()? as usize;
        if got != len {
            return bad("section length disagrees with the header counts", at + 4);
        }
        let start = self.pos;
        let body = self.bytes(len)?;
        let _ = body;
        Ok(Reader {
            b: &self.b[..start + len],
            pos: start,
        })
    }
}

/// Byte offsets of a validated image's sections.
#[derive(Copy, Clone, Debug)]
pub struct Image<'a> {
    bytes: &'a [u8],
    /// The header.
    pub header: Header,
    mesh: usize,
    fluid: usize,
    forcing: usize,
    initial: usize,
    dem: usize,
}

/// Expected section lengths from the header.
fn lengths(h: &Header) -> [usize; 5] {
    let w = h.precision as usize;
    [
        3 * h.nodes * w + 3 * h.triangles * 4 + 3 * h.edges * 4,
        FLUID_LEN,
        h.forcings * FORCING_ENTRY_LEN + h.points * POINT_LEN,
        3 * h.nodes * w,
        if h.has_dem() {
            DEM_PARAMS_LEN + h.particles * PARTICLE_LEN
        } else {
            0
        },
    ]
}

impl<'a> Image<'a> {
    /// Reads the header and validates every section (see the module doc).
    pub fn parse(bytes: &'a [u8]) -> Result<Image<'a>> {
        let header = Header::read(bytes)?;
        let len = lengths(&header);
        let mut r = Reader::new(bytes, HEADER_LEN);
        let mut starts = [0usize; 5];
        let ids = [
            section::MESH,
            section::FLUID,
            section::FORCING,
            section::INITIAL,
            section::DEM,
        ];
        for k in 0..5 {
            if k == 4 && !header.has_dem() {
                continue;
            }
            starts[k] = r.pos + 8;
            r.section(ids[k], len[k])?;
        }
        if r.pos != bytes.len() {
            return bad("trailing bytes after the last section", r.pos);
        }
        let img = Image {
            bytes,
            header,
            mesh: starts[0],
            fluid: starts[1],
            forcing: starts[2],
            initial: starts[3],
            dem: starts[4],
        };
        img.validate()?;
        Ok(img)
    }

    fn at(&self, pos: usize) -> Reader<'a> {
        Reader::new(self.bytes, pos)
    }

    /// Values and indices of every section, without building anything.
    fn validate(&self) -> Result<()> {
        let h = &self.header;
        let w = h.precision;
        let mut r = self.at(self.mesh);
        for _ in 0..3 * h.nodes {
            r.real(w)?;
        }
        for _ in 0..3 * h.triangles {
            let at = r.pos;
            if r.u32()? as usize >= h.nodes {
                return bad("triangle node index out of range", at);
            }
        }
        for _ in 0..h.edges {
            for k in 0..3 {
                let at = r.pos;
                let v = r.u32()? as usize;
                let lim = if k < 2 { h.nodes } else { MAX_TAGS };
                if v >= lim {
                    return bad("boundary edge node or tag out of range", at);
                }
            }
        }
        self.fluid_params::<f64>()?;
        let mut r = self.at(self.forcing);
        let mut points = 0usize;
        for _ in 0..h.forcings {
            let (slot, kind, _value, n) = forcing_entry(&mut r)?;
            let _ = (slot, kind);
            points += n;
            if points > h.points {
                return bad("more hydrograph points than the header says", r.pos);
            }
            let mut prev = f64::NEG_INFINITY;
            for _ in 0..n {
                let at = r.pos;
                let (t, q, cv) = (r.f64()?, r.f64()?, r.f64()?);
                if !(t > prev) || q < 0.0 || !(0.0..1.0).contains(&cv) {
                    return bad(
                        "hydrograph point: times increasing, Q >= 0, 0 <= Cv < 1",
                        at,
                    );
                }
                prev = t;
            }
        }
        if points != h.points {
            return bad("fewer hydrograph points than the header says", r.pos);
        }
        let mut r = self.at(self.initial);
        for _ in 0..3 * h.nodes {
            r.real(w)?;
        }
        if h.has_dem() {
            self.dem_params::<f64>()?;
            let mut r = self.at(self.dem + DEM_PARAMS_LEN);
            for _ in 0..h.particles {
                let at = r.pos;
                let p = particle::<f64>(&mut r)?;
                if p.2.is_none() {
                    return bad("unknown particle release mode", at + 9 * 8);
                }
                if p.1.element_hint as usize >= h.triangles {
                    return bad("particle element hint out of range", at);
                }
            }
        }
        Ok(())
    }

    /// The fluid parameters in precision `R` (each field converted from its f64).
    pub fn fluid_params<R: Real>(&self) -> Result<FluidParams<R>> {
        let mut r = self.at(self.fluid);
        let f = R::from_f64;
        // Filled in place, field by field: the parameters hold a rating curve per tag, and
        // a struct-update copy of them would sit on a device's stack several times over.
        let mut p = FluidParams::<R>::default();
        for v in [
            &mut p.gravity,
            &mut p.lumping,
            &mut p.courant,
            &mut p.h_min,
            &mut p.lapidus,
            &mut p.dt_min,
            &mut p.dt_max,
        ] {
            *v = f(r.f64()?);
        }
        let n = self.header.numerics;
        p.scheme = n.scheme;
        p.stages = n.stages;
        p.momentum = n.momentum;
        p.fct_momentum = n.fct_momentum;
        p.fct_momentum_synchronized = n.fct_momentum_synchronized;
        let at = r.pos;
        let has_rheo = r.u8()?;
        let at_kind = r.pos;
        let kind = r.u8()?;
        let mut v = [0.0f64; 10];
        for x in v.iter_mut() {
            *x = r.f64()?;
        }
        p.rheology = match has_rheo {
            0 => None,
            1 => Some(Rheology {
                kind: match code::rheology_kind(kind) {
                    Some(k) => k,
                    None => return bad("unknown rheology", at_kind),
                },
                density: f(v[0]),
                viscosity: f(v[1]),
                yield_stress: f(v[2]),
                manning_n: f(v[3]),
                cross_mu0: f(v[4]),
                cross_mu_inf: f(v[5]),
                cross_kb: f(v[6]),
                gravity: f(v[7]),
                side_wall_width: f(v[8]),
                chezy_c: f(v[9]),
                coulomb_mu: R::ZERO,
                voellmy_xi: R::ZERO,
                hb_consistency: R::ZERO,
                hb_exponent: R::ZERO,
            }),
            _ => return bad("rheology flag must be 0 or 1", at),
        };
        for b in p.boundary.iter_mut() {
            let at = r.pos;
            let kind = r.u8()?;
            let slip = r.f64()?;
            *b = match code::boundary_kind(kind, f(slip)) {
                Some(b) => b,
                None => return bad("unknown boundary kind", at),
            };
        }
        p.validate()?;
        Ok(p)
    }

    /// The DEM parameters in precision `R` (the image must have particles).
    pub fn dem_params<R: Real>(&self) -> Result<DemParams<R>> {
        if !self.header.has_dem() {
            return bad("image has no DEM section", self.dem);
        }
        let mut r = self.at(self.dem);
        let f = R::from_f64;
        let gravity = f(r.f64()?);
        let fluid_density = f(r.f64()?);
        let dry_depth = f(r.f64()?);
        let at = r.pos;
        let dk = r.u8()?;
        let (d0, d1) = (r.f64()?, r.f64()?);
        let drag: DragLaw<R> = match code::drag_law(dk, f(d0), f(d1)) {
            Some(d) => d,
            None => return bad("unknown drag law", at),
        };
        let at = r.pos;
        let sk = r.u8()?;
        let s0 = r.f64()?;
        let stiffness: Stiffness<R> = match code::stiffness(sk, f(s0)) {
            Some(s) => s,
            None => return bad("unknown stiffness kind", at),
        };
        let mut p = DemParams::new(stiffness, f(r.f64()?));
        p.gravity = gravity;
        p.fluid_density = fluid_density;
        p.dry_depth = dry_depth;
        p.drag = drag;
        p.kt_ratio = f(r.f64()?);
        p.ct_ratio = f(r.f64()?);
        p.mu_particle = f(r.f64()?);
        p.mu_bed = f(r.f64()?);
        p.mu_wall = f(r.f64()?);
        p.steps_per_contact = f(r.f64()?);
        p.deposit_speed = f(r.f64()?);
        p.max_substeps = r.u32()?;
        p.skin_ratio = f(r.f64()?);
        p.rest_speed = f(r.f64()?);
        p.rest_time = f(r.f64()?);
        p.rest_force_ratio = f(r.f64()?);
        if self.header.flags & FLAG_UNIFORM_DEM != 0 {
            p.stepping = Stepping::Uniform;
        }
        let at = r.pos;
        if r.u32()? != 0 {
            return bad("reserved DEM word must be 0", at);
        }
        p.validate()?;
        Ok(p)
    }

    /// The image's bytes.
    pub fn bytes(&self) -> &'a [u8] {
        self.bytes
    }
}

/// `(slot, kind, value, points)` of the forcing entry at `r`.
fn forcing_entry(r: &mut Reader<'_>) -> Result<(usize, u8, f64, usize)> {
    let at = r.pos;
    let slot = r.u8()? as usize;
    let kind = r.u8()?;
    let _ = r.u16()?;
    if slot == 0 || slot >= MAX_TAGS {
        return bad("forcing tag slot out of range", at);
    }
    if kind != forcing_kind::INFLOW && kind != forcing_kind::STAGE {
        return bad("unknown forcing kind", at + 1);
    }
    let value = r.f64()?;
    let n = r.count()?;
    if kind == forcing_kind::INFLOW && n == 0 {
        return bad("an inflow needs at least one hydrograph point", at);
    }
    if kind == forcing_kind::STAGE && n != 0 {
        return bad("a stage has no hydrograph points", at);
    }
    Ok((slot, kind, value, n))
}

/// `(release time, particle, with the flow?)` of the record at `r`; the last is `None`
/// for an unknown release mode.
fn particle<R: Real>(r: &mut Reader<'_>) -> Result<(f64, NewParticle<R>, Option<bool>)> {
    let f = R::from_f64;
    let time = r.f64()?;
    let position = [f(r.f64()?), f(r.f64()?), f(r.f64()?)];
    let velocity = [f(r.f64()?), f(r.f64()?), f(r.f64()?)];
    let radius = f(r.f64()?);
    let density = f(r.f64()?);
    let with_flow = release_with_flow(r.f64()?);
    let element_hint = r.u32()?;
    Ok((
        time,
        NewParticle {
            position,
            velocity,
            radius,
            density,
            element_hint,
        },
        with_flow,
    ))
}

/// Column `col` (1: Q, 2: Cv) of the `n` hydrograph points at `r`, interpolated at time
/// `at` (s) in f64 by the kernel's one hydrograph rule, [`fluid::interpolate`].
fn interp(r: &Reader<'_>, n: usize, col: usize, at: f64) -> Result<f64> {
    let get = |k: usize, c: usize| -> Result<f64> {
        let mut q = Reader::new(r.b, r.pos + k * POINT_LEN + c * 8);
        q.f64()
    };
    fluid::interpolate(n, |k| Ok((get(k, 0)?, get(k, col)?)), at)
}

impl Image<'_> {
    /// The boundary forcing at time `t`, s (as the harness computes it: in f64, then
    /// converted to `R`; later entries for the same tag override earlier ones).
    pub fn forcing<R: Real>(&self, t: f64) -> Result<Forcing<R>> {
        let mut fo = Forcing::<R>::default();
        let mut r = self.at(self.forcing);
        for _ in 0..self.header.forcings {
            let (s, kind, value, n) = forcing_entry(&mut r)?;
            if kind == forcing_kind::INFLOW {
                fo.discharge_m3s[s] = R::from_f64(interp(&r, n, 1, t)?);
                fo.cv[s] = R::from_f64(interp(&r, n, 2, t)?);
            } else {
                fo.stage_m[s] = R::from_f64(value);
            }
            r.bytes(n * POINT_LEN)?;
        }
        Ok(fo)
    }
}

/// What [`run`] produced.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct RunResult {
    /// FNV-1a over the canonical bits of H, qx, qy, then the particles' digest: the
    /// harness's final-state digest ([`drive::state_digest`]).
    pub digest: u64,
    /// Fluid steps.
    pub steps: u64,
    /// Simulated time reached, s.
    pub t: f64,
    /// Final fluid volume Σ M_L H, m³.
    pub volume: f64,
    /// Particles inserted.
    pub particles: usize,
}

/// Runs `img` to its end time over the caller's buffers (lengths at least
/// [`Header::storage`]) through the kernel's time loop, [`drive::run`], the one the
/// harness runs scenes with. `on_step(steps, t)` is called after every step (a device
/// reads a clock there; the host passes `|_, _| {}`).
pub fn run<R: Real>(
    img: &Image<'_>,
    reals: &mut [R],
    words: &mut [u32],
    contacts: &mut [ContactList<R, DEFAULT_CONTACTS>],
    on_step: impl FnMut(u64, f64),
) -> Result<RunResult> {
    let h = img.header;
    if h.precision as usize != R::BYTES {
        return Err(Error::BadParameter {
            what: "scalar type",
            expected: "the precision the image was exported for",
        });
    }
    let (mesh, later_r, later_w) = img.mesh::<R>(reals, words)?;
    let mut sim = img.coupled::<R>(&mesh, later_r, later_w, contacts)?;
    let schedule = Schedule {
        end_time: h.end_time,
        output_interval: h.output_interval,
    };
    let forcing = |tt: R| img.forcing::<R>(tt.to_f64());
    let mut releases = ImageReleases {
        r: img.at(img.dem + DEM_PARAMS_LEN),
        left: h.particles,
        id: 0,
    };
    let mut observer = drive::EachStep(on_step);
    let out = drive::run(&mut sim, schedule, &forcing, &mut releases, &mut observer).map_err(
        |e| match e {
            DriveError::Kernel { error, .. } => error,
            DriveError::Observer(never) => match never {},
        },
    )?;
    Ok(RunResult {
        digest: drive::state_digest(&sim),
        steps: out.steps,
        t: out.t,
        volume: sim.fluid.volume(),
        particles: out.released,
    })
}

impl<'a> Image<'a> {
    /// The mesh, built in place over the front of `reals` and `words` (its node arrays
    /// and triangles first staged there from the mesh section), and the rest of the two
    /// buffers, which lent the construction its scratch (and the tagged edges) and are
    /// free again.
    #[inline(never)]
    #[allow(clippy::type_complexity)]
    fn mesh<'b, R: Real>(
        &self,
        reals: &'b mut [R],
        words: &'b mut [u32],
    ) -> Result<(Mesh<'b, R>, &'b mut [R], &'b mut [u32])> {
        let (nn, ne, w) = (
            self.header.nodes,
            self.header.triangles,
            self.header.precision,
        );
        let (mut cr, mut cw) = (Carve::new(reals), Carve::new(words));
        let x = cr.take(nn, "image x")?;
        let y = cr.take(nn, "image y")?;
        let z = cr.take(nn, "image z_b")?;
        let tri = cw.take(3 * ne, "image triangles")?;
        let kept = Mesh::<R>::in_place_len(nn, ne);
        let mr = cr.take(kept.reals, "mesh reals")?;
        let mu = cw.take(kept.indices, "mesh indices")?;
        let later_r = cr.take(cr.remaining(), "fluid and particle reals")?;
        let later_w = cw.take(cw.remaining(), "fluid and particle indices")?;
        let sl = Mesh::<R>::scratch_len(nn, ne);
        let nt = 3 * self.header.edges;
        let short = |what, needed: usize, got: usize, used: usize| Error::StorageTooSmall {
            what,
            needed: used - got + needed,
            got: used,
        };
        let (wl, rl) = (later_w.len(), later_r.len());
        let Some((scratch_w, tags)) = later_w
            .get_mut(..sl.indices + nt)
            .map(|s| s.split_at_mut(sl.indices))
        else {
            return Err(short(
                "mesh scratch and tagged edges",
                sl.indices + nt,
                wl,
                cw.used(),
            ));
        };
        let Some(scratch_r) = later_r.get_mut(..sl.reals) else {
            return Err(short("mesh boundary normals", sl.reals, rl, cr.used()));
        };
        let mut r = self.at(self.mesh);
        for a in [&mut *x, &mut *y, &mut *z] {
            for v in a.iter_mut() {
                *v = R::from_f64(r.real(w)?);
            }
        }
        for v in tri.iter_mut().chain(tags.iter_mut()) {
            *v = r.u32()?;
        }
        let mesh = Mesh::new_in_place((x, y, z), tri, tags, mr, mu, (scratch_r, scratch_w))?;
        Ok((mesh, later_r, later_w))
    }

    /// The coupled phases on `mesh` in their initial state, over storage carved from
    /// `reals`, `words` and `contacts`. Not inlined, nor are the phases' constructions:
    /// the temporary copies of their parameters then live in frames that are gone before
    /// the time loop starts, not beside it on a device's stack.
    #[inline(never)]
    fn coupled<'m, 'b: 'm, R: Real>(
        &self,
        mesh: &'m Mesh<'m, R>,
        reals: &'b mut [R],
        words: &'b mut [u32],
        contacts: &'b mut [ContactList<R, DEFAULT_CONTACTS>],
    ) -> Result<Coupled<'m, R>> {
        let (mut cr, mut cw) = (Carve::new(reals), Carve::new(words));
        let fluid = self.fluid::<R>(mesh, &mut cr, &mut cw)?;
        let dem = self.dem::<R>(&mut cr, &mut cw, contacts)?;
        Ok(Coupled {
            fluid,
            dem,
            mode: self.header.coupling(),
            structures: None,
        })
    }

    /// The fluid on `mesh` in its initial state, over storage carved from `cr`/`cw`.
    #[inline(never)]
    fn fluid<'m, 'b: 'm, R: Real>(
        &self,
        mesh: &'m Mesh<'m, R>,
        cr: &mut Carve<'b, R>,
        cw: &mut Carve<'b, u32>,
    ) -> Result<Fluid<'m, R>> {
        let fl = self
            .header
            .numerics
            .fluid_storage(self.header.nodes, self.header.triangles);
        let fr = cr.take(fl.reals, "fluid reals")?;
        let fu = cw.take(fl.indices, "fluid indices")?;
        let mut fluid = Fluid::new(mesh, self.fluid_params::<R>()?, fr, fu)?;
        let (hh, qx, qy) = fluid.state_mut();
        let mut r = self.at(self.initial);
        for a in [hh, qx, qy] {
            for v in a.iter_mut() {
                *v = R::from_f64(r.real(self.header.precision)?);
            }
        }
        fluid.check_state()?;
        Ok(fluid)
    }

    /// The (empty) solid phase, over storage carved from `cr`/`cw` and `contacts`;
    /// `None` for a fluid-only image.
    #[inline(never)]
    fn dem<'b, R: Real>(
        &self,
        cr: &mut Carve<'b, R>,
        cw: &mut Carve<'b, u32>,
        contacts: &'b mut [ContactList<R, DEFAULT_CONTACTS>],
    ) -> Result<Option<Dem<'b, R, DEFAULT_CONTACTS>>> {
        if !self.header.has_dem() {
            return Ok(None);
        }
        let layout = drive::dem_layout(self.header.particles);
        let dr = cr.take(layout.reals(), "particle reals")?;
        let dw = cw.take(layout.words(), "particle words")?;
        let nc = layout.contact_lists();
        let got = contacts.len();
        let Some(lists) = contacts.get_mut(..nc) else {
            return Err(Error::StorageTooSmall {
                what: "contact lists",
                needed: nc,
                got,
            });
        };
        Ok(Some(Dem::new(
            self.dem_params::<R>()?,
            layout,
            dr,
            dw,
            lists,
        )?))
    }
}

/// The image's particle records, in release order, as a [`ReleaseCursor`].
struct ImageReleases<'a> {
    /// At the next record.
    r: Reader<'a>,
    /// Records not yet released.
    left: usize,
    /// Index of the next record (its id).
    id: u64,
}

impl<R: Real> ReleaseCursor<R> for ImageReleases<'_> {
    fn peek(&mut self) -> Result<Option<(f64, Release<R>)>> {
        if self.left == 0 {
            return Ok(None);
        }
        let (time, particle, with_flow) = particle::<R>(&mut self.r.clone())?;
        let release = Release {
            particle,
            with_flow: with_flow == Some(true),
            id: self.id,
        };
        Ok(Some((time, release)))
    }

    fn advance(&mut self) {
        if self.left > 0 {
            self.r.pos = self.r.pos.saturating_add(PARTICLE_LEN);
            self.left -= 1;
            self.id += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fluid::{BoundaryKind, MomentumForm};
    use crate::rheology::RheologyKind;

    /// Norm: exact. The const sizing equals the kernel's own storage functions plus the
    /// staging arrays, with and without particles: the in-place mesh's kept storage, and
    /// the larger of its construction scratch and the fluid's and particles' indices.
    #[test]
    fn storage_adds_up() {
        let donor_fct = Numerics {
            scheme: FluidScheme::Fct,
            stages: 3,
            momentum: MomentumForm::ConservativeDonor,
            fct_momentum: true,
            fct_momentum_synchronized: false,
        };
        for (nn, ne, nb, np, n) in [
            (0, 0, 0, 0, Numerics::DEFAULT),
            (217, 360, 72, 6, Numerics::DEFAULT),
            (1000, 1900, 98, 0, Numerics::DEFAULT),
            (217, 360, 72, 6, donor_fct),
        ] {
            let s = storage(nn, ne, nb, np, n);
            let m = Mesh::<f32>::in_place_len(nn, ne);
            let sc = Mesh::<f32>::scratch_len(nn, ne);
            let donor = n.momentum == MomentumForm::ConservativeDonor;
            let f = Fluid::<f32>::storage_len_for(nn, ne, n.scheme, n.fct_momentum, donor);
            let l = drive::dem_layout(np);
            let (dr, dw, dc) = if np > 0 {
                (l.reals(), l.words(), l.contact_lists())
            } else {
                (0, 0, 0)
            };
            assert_eq!(s.reals, 3 * nn + m.reals + (f.reals + dr).max(sc.reals));
            let later = (f.indices + dw).max(sc.indices + 3 * nb);
            assert_eq!(s.words, 3 * ne + m.indices + later);
            assert_eq!(s.contact_lists, dc);
        }
    }

    /// Norm: exact. Every numerics word decodes to the numerics it encodes, the default
    /// numerics are the kernel's default parameters', and a word with an unknown scheme
    /// or momentum code or a set unused bit decodes to nothing.
    #[test]
    fn numerics_round_trip() {
        assert_eq!(
            Numerics::of(&FluidParams::<f64>::default()),
            Numerics::DEFAULT
        );
        for scheme in [
            FluidScheme::LowOrder,
            FluidScheme::HighResolution,
            FluidScheme::Fct,
        ] {
            for c in 0..6 {
                for stages in [3, 4] {
                    for (fct_momentum, fct_momentum_synchronized) in
                        [(false, false), (true, false), (false, true)]
                    {
                        let n = Numerics {
                            scheme,
                            stages,
                            momentum: code::momentum_form(c).unwrap(),
                            fct_momentum,
                            fct_momentum_synchronized,
                        };
                        assert_eq!(Numerics::from_word(n.word().unwrap()), Some(n));
                    }
                }
            }
        }
        assert_eq!(
            Numerics {
                stages: 8,
                ..Numerics::DEFAULT
            }
            .word(),
            None
        );
        let w = Numerics::DEFAULT.word().unwrap();
        assert_eq!(Numerics::from_word(w | 3), None, "scheme code 3");
        assert_eq!(Numerics::from_word(w | 6 << 7), None, "momentum code 6");
        assert_eq!(Numerics::from_word(w | 1 << 10), None, "bit 10");
    }

    /// Norm: exact. Every enum code decodes to the variant it encodes, the codes of one
    /// enum are distinct, and an unknown code decodes to nothing.
    #[test]
    fn codes_round_trip() {
        for m in [
            MomentumForm::Conservative,
            MomentumForm::Velocity,
            MomentumForm::ConservativeDonor,
            MomentumForm::ConservativeCompression,
            MomentumForm::ConservativeShock,
            MomentumForm::ConservativeGraph,
        ] {
            assert_eq!(code::momentum_form(code::momentum_code(m)), Some(m));
        }
        let kinds = [
            RheologyKind::Manning,
            RheologyKind::Newtonian,
            RheologyKind::Bingham,
            RheologyKind::Cross,
            RheologyKind::BinghamSheet,
            RheologyKind::Chezy,
        ];
        for k in kinds {
            let c = code::rheology_code(k);
            assert_eq!(c.and_then(code::rheology_kind), Some(k));
        }
        for b in [
            BoundaryKind::Wall { friction: 0.25 },
            BoundaryKind::Wall {
                friction: f64::INFINITY,
            },
            BoundaryKind::Inflow {
                supercritical_depth_m: 0.5,
            },
            BoundaryKind::Outflow,
            BoundaryKind::OutflowCritical,
            BoundaryKind::Stage,
        ] {
            let Some((c, v)) = code::boundary_code(b) else {
                panic!("{b:?} has no image code");
            };
            assert_eq!(code::boundary_kind(c, v), Some(b));
        }
        for d in [
            DragLaw::Constant { cd: 0.44 },
            DragLaw::Stokes { viscosity: 0.1 },
            DragLaw::SchillerNaumann { viscosity: 0.2 },
            DragLaw::Bingham {
                viscosity: 0.3,
                yield_stress: 4.0,
            },
        ] {
            let (c, a, b) = code::drag_code(d);
            assert_eq!(code::drag_law(c, a, b), Some(d));
        }
        for s in [
            Stiffness::Constant { k_n: 1e6 },
            Stiffness::ContactDuration { t_c: 1e-3 },
        ] {
            let (c, v) = code::stiffness_code(s);
            assert_eq!(code::stiffness(c, v), Some(s));
        }
        for w in [false, true] {
            assert_eq!(release_with_flow(release_mode(w)), Some(w));
        }
        let mut seen = [false; 256];
        for k in kinds {
            let c = code::rheology_code(k).map_or(255, usize::from);
            assert!(!seen[c]);
            seen[c] = true;
        }
        assert_eq!(code::momentum_form(6), None);
        assert_eq!(code::rheology_kind(6), None);
        assert_eq!(code::rheology_code(RheologyKind::Voellmy), None);
        assert_eq!(code::rheology_code(RheologyKind::HerschelBulkley), None);
        assert_eq!(code::boundary_kind(5, 0.0), None);
        assert_eq!(code::drag_law(4, 0.0, 0.0), None);
        assert_eq!(code::stiffness(2, 0.0), None);
        assert_eq!(release_with_flow(0.5), None);
    }
}
