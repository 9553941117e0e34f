//! The signal policy of every command, and what a closed stdout does, kind **behaviour**.
//!
//! SIGINT and SIGTERM stop a command at its next safe point: a run writes what is
//! consistent, marks its directory `INCOMPLETE` and exits 130 (SIGINT) or 143 (SIGTERM);
//! `bless` writes no golden file; `check` compares nothing. A closed stdout never panics.
//!
//! | test | what | criterion |
//! |---|---|---|
//! | `run_stops_on_sigint_and_sigterm` | a long run, signalled after it started | exit 130 / 143, `INCOMPLETE` and `summary.csv` present, `COMPLETE` absent |
//! | `bless_under_sigint_leaves_goldens_untouched` | `bless` of a long scene over a golden set | exit 130, every golden file byte-identical, no file added, no temp dir left |
//! | `check_under_a_signal_exits_130_or_143` | `check` of a long scene | exit 130 / 143 (not 1), no temp dir left |
//! | `huge_particle_draws_in_bounded_time` | one d = 1000 m particle in `depth.png` | the run ends with exit 0 within 120 s |
//! | `closed_stdout_is_not_a_panic` | `info`, `run`, `check`, `export` with stdout's reader gone | exit 0, no panic message on stderr |
//!
//! Every signalled child is waited for at most 120 s and then killed (a hang fails).

use std::os::fd::{FromRawFd, OwnedFd};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_debrisflow"))
}

/// Longest wait for a child to start its work or to end, s.
const PATIENCE_S: u64 = 120;

/// The fluid-only regression scene with its end time raised to `end_time_s`: a run that
/// lasts minutes at `1e4` s.
fn long_scene(dir: &Path, end_time_s: f64) -> PathBuf {
    let text =
        std::fs::read_to_string(root().join("fixtures/regression/dam_break_fluid.toml")).unwrap();
    let text = text
        .replace("name = \"dam_break_fluid\"", "name = \"long_dam_break\"")
        .replace("end_time = 0.3", &format!("end_time = {end_time_s:?}"));
    assert!(text.contains(&format!("end_time = {end_time_s:?}")));
    let p = dir.join("long.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// Waits until `ready()` holds (the child has started its work), then 300 ms more.
fn wait_until(child: &mut Child, mut ready: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !ready() {
        if let Ok(Some(st)) = child.try_wait() {
            panic!("the child ended before it started its work: {st}");
        }
        if t0.elapsed() > Duration::from_secs(PATIENCE_S) {
            let _ = child.kill();
            panic!("the child did not start its work within {PATIENCE_S} s");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(300));
}

fn signal(child: &Child, sig: i32) {
    let pid = i32::try_from(child.id()).unwrap();
    // SAFETY: kill(2) on the pid of a child this test spawned and has not reaped.
    let r = unsafe { libc::kill(pid, sig) };
    assert_eq!(r, 0, "kill({pid}, {sig})");
}

/// The child's exit code, waiting at most [`PATIENCE_S`] (a hang is killed and fails).
fn exit_code(child: &mut Child) -> Option<i32> {
    let t0 = Instant::now();
    loop {
        if let Some(st) = child.try_wait().unwrap() {
            return st.code();
        }
        if t0.elapsed() > Duration::from_secs(PATIENCE_S) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("the child did not end within {PATIENCE_S} s");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn is_empty_dir(d: &Path) -> bool {
    std::fs::read_dir(d).unwrap().next().is_none()
}

#[test]
fn run_stops_on_sigint_and_sigterm() {
    for (sig, code) in [(libc::SIGINT, 130), (libc::SIGTERM, 143)] {
        let tmp = tempfile::tempdir().unwrap();
        let scene = long_scene(tmp.path(), 1e4);
        let out = tmp.path().join("out");
        let mut child = bin()
            .args(["run", "--quiet", "--out"])
            .arg(&out)
            .arg(&scene)
            .stdout(Stdio::null())
            .spawn()
            .unwrap();
        wait_until(&mut child, || out.is_dir());
        signal(&child, sig);
        assert_eq!(exit_code(&mut child), Some(code), "signal {sig}");
        assert!(out.join("INCOMPLETE").is_file(), "signal {sig}");
        assert!(!out.join("COMPLETE").exists(), "signal {sig}");
        let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
        assert!(summary.trim_end().ends_with("false"), "{summary}");
    }
}

/// Six golden CSV files of a real run, copied into `dir`; returns their bytes by name.
fn golden_copy(dir: &Path) -> Vec<(String, Vec<u8>)> {
    std::fs::create_dir_all(dir).unwrap();
    let src = root().join("fixtures/regression/golden/dam_break_fluid");
    let mut files = Vec::new();
    for e in std::fs::read_dir(src).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        let bytes = std::fs::read(&p).unwrap();
        std::fs::write(dir.join(&name), &bytes).unwrap();
        files.push((name, bytes));
    }
    files.sort();
    files
}

fn dir_listing(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let p = e.unwrap().path();
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

/// `check` or `bless` of the long scene, with a private TMPDIR, signalled once its temp
/// run directory exists; returns the exit code and the TMPDIR.
fn signalled_golden_command(
    cmd: &str,
    sig: i32,
    tmp: &Path,
    golden: &Path,
) -> (Option<i32>, PathBuf) {
    let scene = long_scene(tmp, 1e4);
    let tmpdir = tmp.join("tmpdir");
    std::fs::create_dir_all(&tmpdir).unwrap();
    let mut child = bin()
        .arg(cmd)
        .arg(&scene)
        .arg("--golden")
        .arg(golden)
        .env("TMPDIR", &tmpdir)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    wait_until(&mut child, || !is_empty_dir(&tmpdir));
    signal(&child, sig);
    (exit_code(&mut child), tmpdir)
}

#[test]
fn bless_under_sigint_leaves_goldens_untouched() {
    let tmp = tempfile::tempdir().unwrap();
    let golden = tmp.path().join("golden");
    let before = golden_copy(&golden);
    let (code, tmpdir) = signalled_golden_command("bless", libc::SIGINT, tmp.path(), &golden);
    assert_eq!(code, Some(130));
    assert_eq!(dir_listing(&golden), before, "golden files changed");
    assert!(is_empty_dir(&tmpdir), "temp run directory left behind");
}

#[test]
fn check_under_a_signal_exits_130_or_143() {
    for (sig, code) in [(libc::SIGINT, 130), (libc::SIGTERM, 143)] {
        let tmp = tempfile::tempdir().unwrap();
        let golden = tmp.path().join("golden");
        golden_copy(&golden);
        let (got, tmpdir) = signalled_golden_command("check", sig, tmp.path(), &golden);
        assert_eq!(got, Some(code), "signal {sig}");
        assert!(is_empty_dir(&tmpdir), "temp run directory left behind");
    }
}

/// A particle a thousand times wider than the strip: drawing it must cost no more than
/// the canvas (on a 2 m strip at 400 px/m its disc is 400,000 px across).
#[test]
fn huge_particle_draws_in_bounded_time() {
    let tmp = tempfile::tempdir().unwrap();
    let text =
        std::fs::read_to_string(root().join("fixtures/regression/particles_dry.toml")).unwrap();
    let mut text = text
        .replace(
            "{ x = 0.50, y = 0.25, d = 0.12, velocity = [0.5, 0.2, 0.0] },",
            "{ x = 1.00, y = 0.25, d = 1000.0, z = 700.0 },",
        )
        .replace("end_time = 0.4", "end_time = 0.002")
        .replace("output_interval = 0.1", "output_interval = 0.001")
        .replace("png = false", "png = true");
    for keep in [
        "0.20, y = 0.25",
        "0.35, y = 0.20",
        "0.35, y = 0.31",
        "0.70, y = 0.10",
    ] {
        let line = text.lines().find(|l| l.contains(keep)).unwrap().to_string();
        text = text.replace(&format!("{line}\n"), "");
    }
    assert!(
        text.contains("d = 1000.0") && text.contains("png = true"),
        "{text}"
    );
    let scene = tmp.path().join("huge.toml");
    std::fs::write(&scene, text).unwrap();
    let out = tmp.path().join("out");
    let mut child = bin()
        .args(["run", "--quiet", "--out"])
        .arg(&out)
        .arg(&scene)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    assert_eq!(exit_code(&mut child), Some(0));
    assert!(out.join("depth.png").is_file());
    assert!(out.join("COMPLETE").is_file());
}

/// The write end of a pipe whose read end is already closed: every write gets EPIPE.
fn broken_pipe() -> Stdio {
    let mut fds = [0i32; 2];
    // SAFETY: pipe(2) fills two new descriptors that only this function owns.
    assert_eq!(unsafe { libc::pipe(fds.as_mut_ptr()) }, 0);
    // SAFETY: both descriptors were just created and are owned once each.
    let (read, write) = unsafe { (OwnedFd::from_raw_fd(fds[0]), OwnedFd::from_raw_fd(fds[1])) };
    drop(read);
    Stdio::from(write)
}

#[test]
fn closed_stdout_is_not_a_panic() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = root().join("fixtures/regression/dam_break_fluid.toml");
    let golden = root().join("fixtures/regression/golden/dam_break_fluid");
    let out = tmp.path().join("out");
    let img = tmp.path().join("scene.img");
    let cases: [(&str, Vec<&std::ffi::OsStr>); 4] = [
        ("info", vec![scene.as_os_str()]),
        (
            "run",
            vec![
                scene.as_os_str(),
                "--quiet".as_ref(),
                "--out".as_ref(),
                out.as_os_str(),
            ],
        ),
        (
            "check",
            vec![scene.as_os_str(), "--golden".as_ref(), golden.as_os_str()],
        ),
        (
            "export",
            vec![scene.as_os_str(), "--out".as_ref(), img.as_os_str()],
        ),
    ];
    for (cmd, args) in cases {
        let r = bin()
            .arg(cmd)
            .args(args)
            .stdout(broken_pipe())
            .stderr(Stdio::piped())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(!err.contains("panicked"), "{cmd}: {err}");
        assert_eq!(r.status.code(), Some(0), "{cmd}: {err}");
    }
    assert!(out.join("COMPLETE").is_file());
    assert!(img.is_file());
}
