//! Library side of the `debrisflow` harness, so integration tests can drive it.
//!
//! Host I/O: [`scene`] (TOML scenes), [`mesh_io`] (mesh type, readers, generators),
//! [`topo`] (bed elevation), [`inputs`] (hydrograph and particle CSV), [`output`] (CSV,
//! VTK, ESRI ASCII, PNG, completion marker) and [`golden`] (CSV comparison).

pub mod error;
pub mod info;
pub mod mesh_io;
