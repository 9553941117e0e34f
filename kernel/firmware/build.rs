//! Puts memory.x on the linker path, and sizes the firmware's statics from the scene
//! image named by `DEBRISFLOW_IMAGE` (written by `debrisflow export`): the header's
//! counts go into `$OUT_DIR/sizes.rs`, the image into `$OUT_DIR/scene.img`.

use std::env;
use std::fs;
use std::path::PathBuf;

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").unwrap());
    fs::copy("memory.x", out.join("memory.x")).unwrap();
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-env-changed=DEBRISFLOW_IMAGE");
    let path = env::var("DEBRISFLOW_IMAGE")
        .expect("set DEBRISFLOW_IMAGE to a scene image (debrisflow export SCENE --out FILE)");
    println!("cargo:rerun-if-changed={path}");
    let img = fs::read(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    assert!(
        img.len() >= 68 && &img[..8] == b"DFLWIMG\0",
        "{path}: not a debrisflow scene image"
    );
    // Header: magic 8, version 4, precision 1, flags 1, fluid numerics word 2, then the
    // counts.
    // f32 takes its square roots from the FPU (`src/fpu.rs`) unless DEBRISFLOW_LIBM_SQRT
    // is set (then `libm::sqrtf`, the kernel's own: the same bits, for comparison).
    println!("cargo:rerun-if-env-changed=DEBRISFLOW_LIBM_SQRT");
    let libm_sqrt = env::var_os("DEBRISFLOW_LIBM_SQRT").is_some();
    let (real, sqrt) = match img[12] {
        4 if libm_sqrt => ("f32", "libm"),
        4 => ("crate::fpu::Fpu32", "vsqrt"),
        8 => ("f64", "libm"),
        p => panic!("{path}: precision byte {p}"),
    };
    let sizes = format!(
        "/// Scalar type the image was exported for.\npub type R = {real};\n\
         /// Where its square roots come from.\npub const SQRT: &str = \"{sqrt}\";\n\
         /// Header counts.\npub const NODES: usize = {};\npub const TRIANGLES: usize = {};\n\
         pub const EDGES: usize = {};\npub const PARTICLES: usize = {};\n\
         /// The header's fluid numerics word.\npub const NUMERICS: u16 = {};\n",
        u32_at(&img, 16),
        u32_at(&img, 20),
        u32_at(&img, 24),
        u32_at(&img, 28),
        u16::from_le_bytes([img[14], img[15]]),
    );
    fs::write(out.join("sizes.rs"), sizes).unwrap();
    fs::write(out.join("scene.img"), &img).unwrap();
}
