//! Library side of the `debrisflow` harness, so integration tests can drive it.
//!
//! # Host I/O (no solver needed)
//! - [`scene`]: TOML scenes. [`scene::Scene::load`] reads, validates and resolves a scene
//!   into plain f64 host data: mesh with the bed applied, fluid parameters (a kernel
//!   [`Rheology<f64>`](debrisflow_kernel::rheology::Rheology)), nodal initial state,
//!   boundary conditions with their hydrographs, particles (timed sources expanded),
//!   DEM parameters, probes, run and output settings. [`scene::Scene::default_scene`] is
//!   the embedded Experiment 2; [`scene::Scene::sizes`] gives what storage to allocate;
//!   [`scene::Scene::describe`] the text for `info`.
//! - [`mesh_io`]: [`mesh_io::HostMesh`], the readers ([`mesh_io::read_mesh`]: Gmsh 2.2/4.1,
//!   Triangle) and writers, the generators ([`mesh_io::generate`]: strip, flume with the
//!   release level, synthetic Caraballeda fan), quality and point location.
//! - [`topo`]: nodal z, plane, piecewise slope along x, ESRI ASCII grids.
//! - [`inputs`]: hydrograph and particle CSV readers.
//! - [`output`]: round-trip CSV ([`output::csvfmt`]), the standard tables and per-node
//!   maxima ([`output::tables`]), VTK ([`output::vtk`]), hazard grids ([`output::asc`]),
//!   PNG ([`output::png`]), and [`output::OutputDir`] with its `COMPLETE` marker.
//! - [`golden`]: bit-exact or tolerant CSV comparison, and `bless`.
//! - [`error`]: [`error::InputError`], the one error of all of the above: file, line or
//!   key, and what was expected.
//!
//! Host geometry uses `libm` for its transcendentals (tan, cos, sin, acos), so generated
//! meshes and derived inputs have the same bits on every platform.

// `!(x > 0.0)` is how the readers reject NaN together with out-of-range values; the
// negated comparison is intentional.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod cases;
pub mod error;
pub mod export;
pub mod gauges;
pub mod golden;
pub mod info;
pub mod inputs;
pub mod mesh_io;
pub mod output;
pub mod run;
pub mod scene;
pub mod topo;
pub mod trade;
