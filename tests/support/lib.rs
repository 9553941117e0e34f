//! Shared helpers for the cross-crate verification tests in `tests/`.

pub mod dem_scenes;
