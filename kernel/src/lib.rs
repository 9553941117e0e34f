//! # debrisflow-kernel
//!
//! The numerical kernel of debrisflow: a depth-averaged non-Newtonian mud flowing over
//! terrain (Galerkin finite elements on 3-node triangles, after Martínez, Miralles-Wilhelm
//! & García-Martínez, "Quasi-three dimensional two-phase debris flow model accounting for
//! boulder transport") carrying boulders tracked in 3D by the discrete element method.
//!
//! The crate is `#![no_std]`, uses no `alloc` and no `unsafe`. Every array it works on is
//! borrowed from the caller ([`storage`]); every bounded collection is a `heapless` one
//! with a capacity the caller chooses; every failure on input is an [`Error`] value.
//!
//! ## Determinism contract
//! **The same scene, run with the same scalar type, produces the same bits — in any build
//! profile, on any target.** This holds because
//! - all arithmetic is IEEE 754 in the chosen [`Real`] type; Rust neither contracts
//!   multiply-adds nor reassociates, whatever the optimisation level;
//! - every transcendental is an explicit call into `libm` (or `micromath` for
//!   [`Fast32`](real::Fast32)), never the platform's C library;
//! - every loop and reduction runs in an order fixed by the scene's indices; there are
//!   no threads, no hash maps and no randomness inside the kernel; time and time step are
//!   inputs, the kernel never reads a clock;
//! - `-0.0` is canonicalised to `+0.0` before hashing ([`digest`]).
//!
//! Feature combinations cannot weaken this: the only feature, `fast-math`, *adds* the
//! `Fast32` type and changes nothing about `f64` and `f32`.
//!
//! ## Modules
//! - [`real`]: the scalar trait and its three backends;
//! - [`rheology`]: friction slopes (paper eqs 5-11), properties from concentration (eqs
//!   7-8), and the implicit friction update;
//! - [`dem`]: the solid phase — DEM boulders (paper eqs 12-21), contacts, neighbour
//!   grid, sub-cycled integration and the drag impulses for the coupling (eq 4);
//! - [`storage`], [`digest`], [`error`]: caller-owned memory, state fingerprints, errors;
//! - [`release`]: clear placement of particles released mid-run;
//! - [`sim`]: one coupled step (fluid, particles, drag reaction);
//! - [`drive`]: the run to completion, the one time loop of host and device (simulated
//!   time, output schedule, releases, final-state digest);
//! - [`image`]: binary scene images, run on host and device through [`drive`];
//! - [`snapshot`]: the whole mutable state as bytes, for checkpoint/restart.

#![no_std]
#![forbid(unsafe_code)]
#![deny(missing_docs)]
// `!(x > 0)` is the kernel's NaN-safe guard: it is true for NaN, `x <= 0` is not.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod coupling;
pub mod dem;
pub mod digest;
pub mod drive;
pub mod error;
pub mod fluid;
pub mod image;
pub mod mesh;
pub mod real;
pub mod release;
pub mod rheology;
pub mod sim;
pub mod snapshot;
pub mod storage;

pub use error::{Error, Result};
pub use real::Real;

/// The kernel's version, for logs and `debrisflow info`.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// Whether the `fast-math` backend is compiled in.
pub const FAST_MATH: bool = cfg!(feature = "fast-math");
