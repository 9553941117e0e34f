//! Library side of the `debrisflow` harness, so integration tests can drive it.
//!
//! Host I/O: [`scene`] (TOML scenes), [`mesh_io`] (mesh type, readers, generators),
//! [`topo`] (bed elevation), [`inputs`] (hydrograph and particle CSV), [`output`] (CSV,
//! VTK, ESRI ASCII, PNG, completion marker) and [`golden`] (CSV comparison).

// `!(x > 0.0)` is how the readers reject NaN together with out-of-range values; the
// negated comparison is intentional.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod error;
pub mod golden;
pub mod info;
pub mod inputs;
pub mod mesh_io;
pub mod output;
pub mod run;
pub mod scene;
pub mod topo;
