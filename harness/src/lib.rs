//! Library side of the `debrisflow` harness, so integration tests can drive it.

pub mod info;
