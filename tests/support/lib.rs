//! Shared helpers for the cross-crate verification tests in `tests/`.
