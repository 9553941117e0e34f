//! Installs the tools outside Cargo that the Cortex-M4F parity test needs, so that
//! `cargo test --workspace` passes on a machine that has only a Rust toolchain:
//!
//! - the `thumbv7em-none-eabihf` standard library, with `rustup target add`;
//! - `qemu-system-arm`, from Debian's packages with `apt-get` (as root, or through
//!   `sudo -n` when not root); apt's output goes to `apt-get.log` in the log directory.
//!
//! - Open MPI for the ensemble's MPI test ([`open_mpi`]): `mpirun` and `mpicc` from the
//!   packages `openmpi-bin` and `libopenmpi-dev`, and `libclang-dev` for the `mpi` crate's
//!   bindings, the same way.
//! - GDAL's command-line tools for the terrain test's GeoTIFF check ([`gdal`]):
//!   `gdalinfo` and `gdallocationinfo` from the package `gdal-bin`, the same way.
//!
//! Each tool is looked for first and installed only when missing, at most once per test
//! binary. When a tool cannot be had the caller fails, with a message naming the command to
//! run by hand: nothing here skips a test.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;

/// Rust target of the Cortex-M4F firmware (`kernel/firmware`).
const FIRMWARE_TARGET: &str = "thumbv7em-none-eabihf";
/// The emulator: both the Debian package and the executable.
const QEMU: &str = "qemu-system-arm";

/// Makes sure the firmware's Rust target and `qemu-system-arm` are installed, installing
/// what is missing; `log_dir` receives apt's output. The first caller provisions, callers
/// on other test threads wait for its result, later callers reuse it. Panics with the
/// command to run by hand when a tool cannot be installed.
pub fn cortex_m4_tools(firmware_dir: &Path, log_dir: &Path) {
    static READY: OnceLock<Result<(), String>> = OnceLock::new();
    let ready = READY.get_or_init(|| {
        rust_target(firmware_dir)?;
        qemu(log_dir)
    });
    if let Err(e) = ready {
        panic!("{e}");
    }
}

/// The first file called `exe` in a directory of `PATH`.
fn find_on_path(exe: &str) -> Option<PathBuf> {
    std::env::var_os("PATH").and_then(|p| {
        std::env::split_paths(&p)
            .map(|d| d.join(exe))
            .find(|f| f.is_file())
    })
}

/// A line on the terminal while the test runs (libtest captures `eprintln!`, not this).
fn say(line: &str) {
    let _ = writeln!(std::io::stderr(), "{line}");
}

/// Whether the toolchain that builds in `dir` has the standard library for `target`.
fn has_rust_target(dir: &Path, target: &str) -> bool {
    let out = Command::new("rustc")
        .current_dir(dir)
        .args(["--print", "sysroot"])
        .output();
    match out {
        Ok(o) if o.status.success() => {
            let sysroot = String::from_utf8_lossy(&o.stdout).trim().to_owned();
            Path::new(&sysroot)
                .join("lib/rustlib")
                .join(target)
                .join("lib")
                .is_dir()
        }
        _ => false,
    }
}

fn rust_target(firmware_dir: &Path) -> Result<(), String> {
    if has_rust_target(firmware_dir, FIRMWARE_TARGET) {
        return Ok(());
    }
    let cmd = format!("rustup target add {FIRMWARE_TARGET}");
    say(&format!(
        "installing the Rust target {FIRMWARE_TARGET}: {cmd}"
    ));
    let st = Command::new("rustup")
        .current_dir(firmware_dir)
        .args(["target", "add", FIRMWARE_TARGET])
        .stdin(Stdio::null())
        .status();
    let why = match st {
        Ok(s) if s.success() => return Ok(()),
        Ok(s) => format!("it exited with {s}"),
        Err(e) => format!("it could not start: {e}"),
    };
    Err(format!(
        "the Rust target {FIRMWARE_TARGET} is not installed and `{cmd}` failed ({why}); \
         run it by hand"
    ))
}

/// How this process can run a command as root: directly, or through `sudo -n`.
fn as_root() -> Option<Vec<&'static str>> {
    let uid = Command::new("id").arg("-u").output();
    if let Ok(o) = uid {
        if o.status.success() && String::from_utf8_lossy(&o.stdout).trim() == "0" {
            return Some(Vec::new());
        }
    }
    let sudo = Command::new("sudo")
        .args(["-n", "true"])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status();
    match sudo {
        Ok(s) if s.success() => Some(vec!["sudo", "-n"]),
        _ => None,
    }
}

/// Makes sure `mpirun`, `mpicc` and libclang are installed (see the module doc),
/// installing what is missing; panics with the command to run by hand otherwise.
#[allow(dead_code)]
pub fn open_mpi(log_dir: &Path) {
    static READY: OnceLock<Result<(), String>> = OnceLock::new();
    let ready = READY.get_or_init(|| {
        let clang = Path::new("/usr/lib").read_dir().is_ok_and(|d| {
            d.flatten().any(|e| {
                let n = e.file_name();
                let n = n.to_string_lossy();
                n.starts_with("llvm-") && e.path().join("lib/libclang.so").exists()
            })
        });
        if find_on_path("mpirun").is_some() && find_on_path("mpicc").is_some() && clang {
            return Ok(());
        }
        apt_install(
            "mpirun",
            &["openmpi-bin", "libopenmpi-dev", "libclang-dev"],
            log_dir,
        )
    });
    if let Err(e) = ready {
        panic!("{e}");
    }
}

/// Makes sure `gdalinfo` and `gdallocationinfo` are installed (see the module doc),
/// installing `gdal-bin` when missing; panics with the command to run by hand otherwise.
#[allow(dead_code)]
pub fn gdal(log_dir: &Path) {
    static READY: OnceLock<Result<(), String>> = OnceLock::new();
    let ready = READY.get_or_init(|| {
        if find_on_path("gdalinfo").is_some() && find_on_path("gdallocationinfo").is_some() {
            return Ok(());
        }
        apt_install("gdalinfo", &["gdal-bin"], log_dir)
    });
    if let Err(e) = ready {
        panic!("{e}");
    }
}

fn qemu(log_dir: &Path) -> Result<(), String> {
    if find_on_path(QEMU).is_some() {
        return Ok(());
    }
    apt_install(QEMU, &[QEMU], log_dir)
}

/// Installs Debian `packages` with apt-get (as root or through `sudo -n`), then checks
/// that `exe` is on `PATH`.
fn apt_install(exe: &str, packages: &[&str], log_dir: &Path) -> Result<(), String> {
    let list = packages.join(" ");
    let by_hand = format!("apt-get update && apt-get install -y {list}");
    if find_on_path("apt-get").is_none() {
        return Err(format!(
            "{exe} is not installed and this system has no apt-get: install the \
             {list} packages with its package manager"
        ));
    }
    let Some(root) = as_root() else {
        return Err(format!(
            "{exe} is not installed; installing it needs root, and this process is not \
             root and cannot use `sudo -n`: run `sudo sh -c '{by_hand}'`"
        ));
    };
    std::fs::create_dir_all(log_dir).map_err(|e| format!("{}: {e}", log_dir.display()))?;
    let log_dir = log_dir
        .canonicalize()
        .unwrap_or_else(|_| log_dir.to_owned());
    let log_path = log_dir.join("apt-get.log");
    say(&format!(
        "installing {list} with apt-get{} (output in {})",
        if root.is_empty() {
            ""
        } else {
            " through sudo -n"
        },
        log_path.display()
    ));
    // Waits for a dpkg lock held by another apt instead of failing at once.
    let lock_wait = "DPkg::Lock::Timeout=600";
    for args in [
        vec!["-o", lock_wait, "update"],
        [
            vec!["-o", lock_wait, "install", "-y", "--no-install-recommends"],
            packages.to_vec(),
        ]
        .concat(),
    ] {
        let log = File::options()
            .create(true)
            .append(true)
            .open(&log_path)
            .map_err(|e| format!("{}: {e}", log_path.display()))?;
        let err_log = log
            .try_clone()
            .map_err(|e| format!("{}: {e}", log_path.display()))?;
        let mut line: Vec<&str> = root.clone();
        line.extend(["env", "DEBIAN_FRONTEND=noninteractive", "apt-get"]);
        line.extend(args.iter().copied());
        let shown = line.join(" ");
        let st = Command::new(line[0])
            .args(&line[1..])
            .stdin(Stdio::null())
            .stdout(log)
            .stderr(err_log)
            .status();
        let why = match st {
            Ok(s) if s.success() => continue,
            Ok(s) => format!("exited with {s}"),
            Err(e) => format!("could not start: {e}"),
        };
        return Err(format!(
            "{exe} is not installed and `{shown}` {why} (its output is in {}); \
             install it by hand, as root: {by_hand}",
            log_path.display()
        ));
    }
    if find_on_path(exe).is_none() {
        return Err(format!(
            "apt-get installed {list} but {exe} is not on PATH (see {})",
            log_path.display()
        ));
    }
    Ok(())
}
