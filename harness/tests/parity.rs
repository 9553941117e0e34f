//! Digest parity of the kernel's image runner with the harness, on the host and on an
//! emulated Cortex-M4F.

#[path = "support/provision.rs"]
mod provision;

use debrisflow::export;
use debrisflow::run::{self, RunOptions};
use debrisflow::scene::{Precision, Scene};
use debrisflow_kernel::fluid::{FluidScheme, MomentumForm};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Digest of `debrisflow run` on the scene (its own time loop, not the image's).
fn harness_digest(scene: &Scene, p: Precision, tag: &str) -> (u64, usize) {
    let out = std::env::temp_dir().join(format!(
        "debrisflow-parity-{}-{}-{tag}",
        std::process::id(),
        p.name()
    ));
    let opt = RunOptions {
        out: out.clone(),
        precision: Some(p),
        until: None,
        quiet: true,
    };
    let s = run::run(scene, &opt, &AtomicBool::new(false)).expect("harness run");
    let _ = std::fs::remove_dir_all(&out);
    (s.digest, s.steps)
}

#[test]
fn image_runner_matches_the_harness_on_the_host() {
    for f in [
        "fixtures/regression/particles_dry.toml",
        "fixtures/regression/exp2_short.toml",
    ] {
        let scene = Scene::load(&root().join(f)).unwrap();
        for p in [Precision::F64, Precision::F32] {
            let img = export::image_bytes(&scene, p).unwrap();
            let r = export::run_image_any(&img).unwrap();
            let (d, steps) = harness_digest(&scene, p, &scene.name);
            assert_eq!((r.digest, r.steps as usize), (d, steps), "{f} {}", p.name());
        }
    }
}

fn fixture(name: &str) -> Scene {
    Scene::load(&root().join("fixtures/embedded").join(name)).unwrap()
}

/// Re-seals a modified payload: header payload length and checksum.
fn reseal(img: &mut [u8]) {
    use debrisflow_kernel::image::HEADER_LEN;
    let len = (img.len() - HEADER_LEN) as u32;
    img[56..60].copy_from_slice(&len.to_le_bytes());
    let sum = debrisflow_kernel::image::checksum(img);
    img[60..68].copy_from_slice(&sum.to_le_bytes());
}

#[test]
fn the_coupled_fixture_runs_identically_through_the_image() {
    let scene = fixture("coupled.toml");
    for p in [Precision::F64, Precision::F32] {
        let img = export::image_bytes(&scene, p).unwrap();
        let r = export::run_image_any(&img).unwrap();
        let (d, steps) = harness_digest(&scene, p, "coupled");
        assert_eq!((r.digest, r.steps as usize), (d, steps), "{}", p.name());
        assert_eq!(r.particles, 6);
    }
}

/// The coupled fixture with the flux-corrected scheme at three stages, Cr 1.1, e = 0.4
/// and `momentum` with the momentum correction `fct_momentum` / `synchronized`.
fn fct_scene(momentum: MomentumForm, fct_momentum: bool, synchronized: bool) -> Scene {
    let mut s = fixture("coupled.toml");
    s.fluid.scheme = FluidScheme::Fct;
    s.fluid.stages = 3;
    s.fluid.courant = 1.1;
    s.fluid.lumping = 0.4;
    s.fluid.momentum = momentum;
    s.fluid.fct_momentum = fct_momentum;
    s.fluid.fct_momentum_synchronized = synchronized;
    s
}

/// Norm: exact (digest and step count). The fluid numerics the image header carries —
/// the scheme, the stage count, the momentum form and the flux-corrected scheme's
/// momentum corrections, which also size the fluid's storage — run through the image as
/// through the harness, in f64 and f32, and each of them changes the run (so the image
/// does not silently fall back to the default numerics).
#[test]
fn every_fluid_numerics_runs_identically_through_the_image() {
    let mut high_resolution = fixture("coupled.toml");
    high_resolution.fluid.scheme = FluidScheme::HighResolution;
    let mut three_stages = fixture("coupled.toml");
    three_stages.fluid.stages = 3;
    let variants = [
        ("high-resolution", high_resolution),
        ("three stages", three_stages),
        ("fct", fct_scene(MomentumForm::Conservative, false, false)),
        (
            "fct momentum",
            fct_scene(MomentumForm::Conservative, true, false),
        ),
        (
            "fct synchronized",
            fct_scene(MomentumForm::Conservative, false, true),
        ),
        (
            "fct donor momentum",
            fct_scene(MomentumForm::ConservativeDonor, true, false),
        ),
        (
            "fct graph",
            fct_scene(MomentumForm::ConservativeGraph, false, false),
        ),
    ];
    for p in [Precision::F64, Precision::F32] {
        let (default, _) = harness_digest(&fixture("coupled.toml"), p, "numerics-default");
        let mut seen = vec![default];
        for (name, scene) in &variants {
            let img = export::image_bytes(scene, p).unwrap_or_else(|e| panic!("{name}: {e}"));
            let r = export::run_image_any(&img).unwrap_or_else(|e| panic!("{name}: {e}"));
            let tag = format!("numerics-{}", name.replace(' ', "-"));
            let (d, steps) = harness_digest(scene, p, &tag);
            assert_eq!(
                (r.digest, r.steps as usize),
                (d, steps),
                "{name} {}",
                p.name()
            );
            assert!(
                !seen.contains(&d),
                "{name} {}: the same run as another",
                p.name()
            );
            seen.push(d);
        }
    }
}

/// A release carried by the flow (`with_flow`, image release mode 1) runs the same
/// through the image as through the harness, and it does change the run (the two timed
/// boulders land in moving mud, so their start velocity is not zero).
#[test]
fn releases_with_the_flow_run_identically_through_the_image() {
    let at_rest = fixture("coupled.toml");
    let mut scene = fixture("coupled.toml");
    let mut n = 0;
    for p in scene.particles.iter_mut().filter(|p| p.time > 0.0) {
        p.with_flow = true;
        n += 1;
    }
    assert_eq!(n, 2);
    for p in [Precision::F64, Precision::F32] {
        let img = export::image_bytes(&scene, p).unwrap();
        let r = export::run_image_any(&img).unwrap();
        let (d, steps) = harness_digest(&scene, p, "with_flow");
        assert_eq!((r.digest, r.steps as usize), (d, steps), "{}", p.name());
        let (d0, _) = harness_digest(&at_rest, p, "at_rest");
        assert_ne!(d, d0, "{}: with_flow changed nothing", p.name());
    }
}

/// Flipped, truncated or resealed-but-wrong images are errors, never panics.
#[test]
fn corrupt_images_are_errors_not_panics() {
    use debrisflow_kernel::image::{Image, HEADER_LEN};
    let scene = fixture("coupled.toml");
    let good = export::image_bytes(&scene, Precision::F32).unwrap();
    assert!(Image::parse(&good).is_ok());
    // Truncation at every length: a header/payload length mismatch…
    for n in 0..good.len() {
        assert!(Image::parse(&good[..n]).is_err(), "truncated to {n}");
    }
    // …and, resealed so the checksum and length agree, a section that runs short.
    for n in (HEADER_LEN..good.len()).step_by(7) {
        let mut t = good[..n].to_vec();
        reseal(&mut t);
        assert!(Image::parse(&t).is_err(), "resealed truncation to {n}");
    }
    // A flipped byte anywhere fails the checksum (or the header checks).
    for i in 0..good.len() {
        let mut b = good.clone();
        b[i] ^= 0x5a;
        assert!(Image::parse(&b).is_err(), "flip at {i}");
    }
    // Resealed flips reach the content checks; whatever parses must run without
    // panicking (an Ok run is fine: some bytes are legitimately free, e.g. a depth).
    // Runs use the short dry-particle scene (4 steps) to keep this quick.
    let dry = Scene::load(&root().join("fixtures/regression/particles_dry.toml")).unwrap();
    let good = export::image_bytes(&dry, Precision::F32).unwrap();
    let mut ran = 0;
    for i in (HEADER_LEN..good.len()).step_by(29) {
        for mask in [0x80u8, 0x7f, 0x01] {
            let mut b = good.clone();
            b[i] ^= mask;
            reseal(&mut b);
            let out = std::panic::catch_unwind(|| match Image::parse(&b) {
                Ok(_) => Some(export::run_image_any(&b).is_ok()),
                Err(_) => None,
            });
            match out {
                Ok(Some(_)) => ran += 1,
                Ok(None) => {}
                Err(_) => panic!("panic on resealed flip {mask:#x} at {i}"),
            }
        }
    }
    assert!(ran > 0);
    // Header fields, resealed: bad magic, version, precision, flags, numerics word
    // (scheme code 3, unused bits), counts, times.
    for (at, v) in [
        (0usize, b'X'),
        (8, 99),
        (12, 3),
        (13, 0x80),
        (14, 0x03),
        (15, 0xfc),
        (16, 0xff),
        (20, 0x01),
        (24, 0x00),
        (31, 0x40),
        (47, 0xff),
        (55, 0x80),
    ] {
        let mut b = good.clone();
        b[at] = v;
        reseal(&mut b);
        assert!(Image::parse(&b).is_err(), "header byte {at} = {v}");
    }
}

/// Builds the firmware for `image` and runs it under qemu; returns its output.
fn run_on_cortex_m4(image: &Path) -> String {
    use std::process::{Command, Stdio};
    use std::time::{Duration, Instant};
    let fw = root().join("kernel/firmware");
    let target_dir = root().join("target/firmware");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let st = Command::new(cargo)
        .current_dir(&fw)
        .args(["build", "--release", "--quiet"])
        .env("DEBRISFLOW_IMAGE", image)
        .env("CARGO_TARGET_DIR", &target_dir)
        .env_remove("RUSTFLAGS")
        .env_remove("CARGO_ENCODED_RUSTFLAGS")
        .env_remove("CARGO_BUILD_TARGET")
        .status()
        .expect("running cargo for the firmware");
    assert!(
        st.success(),
        "building the firmware failed (is the thumbv7em-none-eabihf target installed? \
         `rustup target add thumbv7em-none-eabihf`)"
    );
    let elf = target_dir.join("thumbv7em-none-eabihf/release/debrisflow-firmware");
    let mut child = Command::new("qemu-system-arm")
        .args([
            "-machine",
            "mps2-an386",
            "-cpu",
            "cortex-m4",
            "-nographic",
            "-monitor",
            "none",
            "-serial",
            "none",
            "-icount",
            "shift=0",
            "-semihosting-config",
            "enable=on,target=native",
            "-kernel",
        ])
        .arg(&elf)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starting qemu-system-arm");
    let t0 = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if t0.elapsed() > Duration::from_secs(900) {
            let _ = child.kill();
            panic!("qemu-system-arm ran for more than 900 s");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let out = child.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "firmware failed ({}):\n{text}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    text
}

fn field<'a>(text: &'a str, key: &str) -> &'a str {
    let mut it = text.split_whitespace();
    while let Some(w) = it.next() {
        if w == key {
            return it.next().unwrap();
        }
    }
    panic!("no `{key}` in the firmware's output:\n{text}")
}

/// The same digest on an emulated Cortex-M4F (f32 in hardware, f64 in software) as on the
/// host, for f32 and f64, with the default numerics and with the flux-corrected scheme
/// in the donor form with its momentum correction (the numerics with the most storage).
/// Installs the thumbv7em target and qemu-system-arm when they are missing
/// (`support/provision.rs`); fails, never skips, when they cannot be installed.
#[test]
fn cortex_m4_digest_matches_the_host() {
    provision::cortex_m4_tools(
        &root().join("kernel/firmware"),
        &root().join("target/provision"),
    );
    let dir = root().join("target/firmware-images");
    std::fs::create_dir_all(&dir).unwrap();
    let scenes = [
        ("coupled", fixture("coupled.toml")),
        (
            "coupled-fct-donor-momentum",
            fct_scene(MomentumForm::ConservativeDonor, true, false),
        ),
    ];
    for ((name, scene), p) in scenes
        .iter()
        .flat_map(|s| [(s, Precision::F32), (s, Precision::F64)])
    {
        let img = export::image_bytes(scene, p).unwrap();
        let path = dir.join(format!("{name}-{}.img", p.name()));
        std::fs::write(&path, &img).unwrap();
        let host = export::run_image_any(&img).unwrap();
        let (harness, _) = harness_digest(scene, p, &format!("m4-{name}"));
        assert_eq!(host.digest, harness);
        let out = run_on_cortex_m4(&path);
        eprintln!(
            "--- {name} {} on Cortex-M4F (qemu mps2-an386):\n{out}",
            p.name()
        );
        assert_eq!(field(&out, "precision"), p.name());
        assert_eq!(
            field(&out, "digest"),
            format!("{:016x}", host.digest),
            "{}",
            p.name()
        );
        assert_eq!(field(&out, "steps"), host.steps.to_string());
        assert_eq!(
            field(&out, "volume_bits"),
            format!("{:016x}", host.volume.to_bits())
        );
    }
}

/// Cycles per instruction assumed for the real-time budget of the device scene: the upper
/// half of the 1.25-1.5 range estimated from the hot loops' instruction mix
/// (`kernel/firmware/README.md`).
const CYCLES_PER_INSTRUCTION: f64 = 1.5;
/// Clock of the Cortex-M4F part the budget is for, Hz.
const CLOCK_HZ: f64 = 168.0e6;
/// RAM of that part, bytes: the kernel's statics plus the stack must fit.
const RAM_BYTES: usize = 256 * 1024;

/// The 2,000-element, 50-boulder f32 device scene on the emulated Cortex-M4F: the same
/// digest as the host, its state plus measured stack within 256 KiB, and at least twice
/// real time at 168 MHz by qemu's instruction count (one SysTick tick = 40 instructions
/// under `-icount shift=0`) at 1.5 cycles per instruction.
#[test]
fn the_device_scene_fits_and_runs_twice_real_time() {
    provision::cortex_m4_tools(
        &root().join("kernel/firmware"),
        &root().join("target/provision"),
    );
    let scene = fixture("m4_2000.toml");
    let dir = root().join("target/firmware-images");
    std::fs::create_dir_all(&dir).unwrap();
    let img = export::image_bytes(&scene, Precision::F32).unwrap();
    let path = dir.join("m4_2000-f32.img");
    std::fs::write(&path, &img).unwrap();
    let host = export::run_image_any(&img).unwrap();
    let out = run_on_cortex_m4(&path);
    eprintln!("--- m4_2000 f32 on Cortex-M4F (qemu mps2-an386):\n{out}");
    assert_eq!(field(&out, "digest"), format!("{:016x}", host.digest));
    let state: usize = field(&out, "state").parse().unwrap();
    let stack: usize = field(&out, "stack_hw").parse().unwrap();
    assert!(
        state + stack <= RAM_BYTES,
        "state {state} B + stack {stack} B > {RAM_BYTES} B"
    );
    let ticks: f64 = field(&out, "run_ticks").parse().unwrap();
    let simulated_s: f64 = field(&out, "t").parse().unwrap();
    let seconds = ticks * 40.0 * CYCLES_PER_INSTRUCTION / CLOCK_HZ;
    let factor = simulated_s / seconds;
    eprintln!("real-time factor {factor:.2} at {CYCLES_PER_INSTRUCTION} cycles per instruction");
    assert!(factor >= 2.0, "real-time factor {factor:.2} < 2 at 168 MHz");
}
