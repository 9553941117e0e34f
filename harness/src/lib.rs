//! Library side of the `debrisflow` harness, so integration tests can drive it.
//!
//! # Host I/O (no solver needed)
//! - [`scene`]: TOML scenes, in two parts: the schema (the serde types of the file, one
//!   struct per kind where a table's keys depend on a kind) and the resolution.
//!   [`scene::Scene::load`] reads, validates and resolves a scene into plain f64 host
//!   data: mesh with the bed applied, the fluid ([`scene::FluidSpec`], with a kernel
//!   [`Rheology<f64>`](debrisflow_kernel::rheology::Rheology)), nodal initial state,
//!   boundary conditions with their hydrographs, particles (timed sources expanded),
//!   the DEM ([`scene::DemSpec`]), probes, run and output settings.
//!   [`scene::Scene::default_scene`] is the embedded Experiment 2;
//!   [`scene::Scene::sizes`] gives what storage to allocate; [`scene::Scene::describe`]
//!   the text for `info`.
//! - [`mesh_io`]: [`mesh_io::HostMesh`], the readers ([`mesh_io::read_mesh`]: Gmsh 2.2/4.1,
//!   Triangle) and writers, the generators ([`mesh_io::generate`]: strip, flume with the
//!   release level, synthetic Caraballeda fan), quality and point location.
//! - [`topo`]: nodal z, plane, piecewise slope along x, ESRI ASCII grids.
//! - [`inputs`]: hydrograph and particle CSV readers.
//! - [`output`]: round-trip CSV ([`output::csvfmt`]), the standard tables and per-node
//!   maxima ([`output::tables`]), VTK ([`output::vtk`]), hazard grids ([`output::asc`]),
//!   PNG maps and charts ([`output::map`], [`output::chart`]), and [`output::OutputDir`] with its `COMPLETE` marker.
//! - [`golden`]: bit-exact or tolerant CSV comparison, and `bless`.
//! - [`error`]: [`error::InputError`], the one error of all of the above: file, line or
//!   key, and what was expected.
//! - [`input_file`]: bounded reads of input files (regular files only, size limits),
//!   fallible allocation, and short quotes of bad tokens in errors.
//!
//! # Running and measuring
//! - [`run`]: `debrisflow run`, a scene through the kernel into an output directory.
//! - [`cases`]: measurements on a run directory (fronts, spreading, particle statistics).
//! - [`report`]: `debrisflow report DIR`, the figures of `docs/validation.md` from the
//!   full runs.
//! - [`trade`]: `debrisflow trade`, the accuracy–cost study, with the exact solutions of
//!   [`exact`] as references.
//!
//! Host geometry uses `libm` for its transcendentals (tan, cos, sin, acos), so generated
//! meshes and derived inputs have the same bits on every platform.

// `!(x > 0.0)` is how the readers reject NaN together with out-of-range values; the
// negated comparison is intentional.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

/// `println!` that never panics: a line to standard output, where a closed pipe
/// (`debrisflow report DIR | head -1`) or a full disk is not an error worth a panic.
#[macro_export]
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout().lock(), $($arg)*);
    }};
}

pub mod cases;
pub mod error;
pub mod exact;
pub mod export;
pub mod gauges;
pub mod golden;
pub mod info;
pub mod input_file;
pub mod inputs;
pub mod mesh_io;
pub mod output;
pub mod report;
pub mod run;
pub mod scene;
pub mod topo;
pub mod trade;
