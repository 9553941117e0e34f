//! `debrisflow info`: what the kernel was built with.

use debrisflow_kernel as k;
use std::fmt::Write;

/// Kernel version, enabled features and the scalar backends with their sizes.
pub fn kernel_info() -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "debrisflow {} (kernel {})",
        env!("CARGO_PKG_VERSION"),
        k::VERSION
    );
    let _ = writeln!(s, "features: fast-math={}", k::FAST_MATH);
    let _ = writeln!(
        s,
        "scalar backends: f64 (libm), f32 (libm), fast32 (micromath)"
    );
    s
}
