//! Checkpoint/restart of `debrisflow run`, kind **behaviour**.
//!
//! | test | what | criterion |
//! |---|---|---|
//! | `killed_fluid_run_resumes_bit_for_bit` | a fluid-only run killed with SIGKILL after its first checkpoint, then `--resume` | every output file byte-identical to the uninterrupted run's (`timing.txt` and the wall-time column of `summary.csv` excepted), same digest, checkpoint removed |
//! | `killed_coupled_run_resumes_bit_for_bit` | the same with 5 spheres in bed contact in a mud dam break, two-way coupled | the same |
//! | `killed_structure_run_resumes_bit_for_bit` | the coupled run with a barrier the spheres hit before the checkpoint | the same (`structure_impacts.csv`, `structure_forces.csv` included), with impacts logged |
//! | `checkpointing_changes_nothing` | a run taking checkpoints, left alone | outputs as above identical to a run without |
//! | `bad_checkpoints_are_refused` | a checkpoint flipped, truncated, of another version, forged with a NaN depth and a valid checksum, resumed with another scene or precision | exit 2, one error line naming `checkpoint.dfc` and the reason |

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_debrisflow"))
}

/// Longest wait for a child, s.
const PATIENCE_S: u64 = 120;

/// `fixtures/regression/NAME.toml` with text replacements, written into `dir`.
fn scene(dir: &Path, name: &str, edits: &[(&str, &str)]) -> PathBuf {
    let mut text =
        std::fs::read_to_string(root().join(format!("fixtures/regression/{name}.toml"))).unwrap();
    for (from, to) in edits {
        assert!(text.contains(from), "{name}.toml has no `{from}`");
        text = text.replace(from, to);
    }
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

/// A fluid-only dam break fine and long enough to be killed mid-way (a few seconds).
fn fluid_scene(dir: &Path) -> PathBuf {
    scene(
        dir,
        "dam_break_fluid",
        &[
            ("nx = 40", "nx = 120"),
            ("ny = 4", "ny = 12"),
            ("end_time = 0.3", "end_time = 0.6"),
        ],
    )
}

/// Five spheres on the 17° plane of `particles_dry`, in a 5 cm mud dam break, two-way
/// coupled, to 1 s: every sphere keeps a bed contact (with its tangential spring)
/// throughout, so a checkpoint holds contact histories.
fn coupled_scene(dir: &Path) -> PathBuf {
    let mud = "[[initial.region]]\npolygon = [[0.0, 0.0], [0.6, 0.0], [0.6, 0.5], [0.0, 0.5]]\ndepth = 0.05\n\n[particles]";
    scene(
        dir,
        "particles_dry",
        &[("[particles]", mud), ("end_time = 0.4", "end_time = 1.0")],
    )
}

fn run(args: &[&std::ffi::OsStr]) -> Output {
    bin().args(args).output().unwrap()
}

fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// The uninterrupted run of `scene` into `out`.
fn reference(scene: &Path, out: &Path) {
    ok(&run(&[
        "run".as_ref(),
        scene.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
        "--quiet".as_ref(),
    ]));
}

/// Starts `scene` with checkpoints every `every` s, kills it (SIGKILL) as soon as a
/// checkpoint exists, and checks that it had not finished.
fn run_and_kill(scene: &Path, out: &Path, every: &str) {
    let mut child = bin()
        .args([
            "run".as_ref(),
            scene.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ])
        .args(["--quiet", "--checkpoint-every", every])
        .spawn()
        .unwrap();
    let ck = out.join("checkpoint.dfc");
    let t0 = Instant::now();
    while !ck.exists() {
        if let Ok(Some(st)) = child.try_wait() {
            panic!("the run ended ({st}) before it took a checkpoint");
        }
        assert!(
            t0.elapsed() < Duration::from_secs(PATIENCE_S),
            "no checkpoint"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    let st = child.wait().unwrap();
    assert!(!st.success(), "the run finished before it was killed");
    assert!(!out.join("COMPLETE").exists(), "killed after it completed");
}

fn resume(scene: &Path, out: &Path) -> Output {
    run(&[
        "run".as_ref(),
        scene.as_os_str(),
        "--resume".as_ref(),
        out.as_os_str(),
        "--quiet".as_ref(),
    ])
}

/// Norm: byte equality. Every file of `a` is in `b` with the same bytes, and no other
/// file is, except `timing.txt` (wall times) and the wall-time column of `summary.csv`.
fn same_outputs(a: &Path, b: &Path) {
    let names = |d: &Path| {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    assert_eq!(names(a), names(b));
    for n in names(a) {
        let (x, y) = (
            std::fs::read(a.join(&n)).unwrap(),
            std::fs::read(b.join(&n)).unwrap(),
        );
        match n.as_str() {
            "timing.txt" => {}
            "summary.csv" => assert_eq!(without_wall(&x), without_wall(&y), "{n}"),
            _ => assert!(
                x == y,
                "{n} differs between {} and {}",
                a.display(),
                b.display()
            ),
        }
    }
}

/// `summary.csv` without its `wall_time_s` column.
fn without_wall(csv: &[u8]) -> Vec<Vec<String>> {
    let text = String::from_utf8(csv.to_vec()).unwrap();
    let rows: Vec<Vec<String>> = text
        .lines()
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    let col = rows[0].iter().position(|c| c == "wall_time_s").unwrap();
    rows.into_iter()
        .map(|mut r| {
            r.remove(col);
            r
        })
        .collect()
}

fn killed_run_resumes(scene: &Path, dir: &Path, every: &str) {
    let (a, b) = (dir.join("ref"), dir.join("killed"));
    reference(scene, &a);
    run_and_kill(scene, &b, every);
    let o = resume(scene, &b);
    ok(&o);
    assert!(!b.join("checkpoint.dfc").exists(), "checkpoint left behind");
    same_outputs(&a, &b);
}

#[test]
fn killed_fluid_run_resumes_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    killed_run_resumes(&fluid_scene(dir.path()), dir.path(), "0.05");
}

#[test]
fn killed_coupled_run_resumes_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    killed_run_resumes(&coupled_scene(dir.path()), dir.path(), "0.1");
}

/// The coupled scene with a barrier across the plane: the spheres hit it from t = 0.10 s
/// on, and at every multiple of 0.2 s one of them is pressing on it, so a checkpoint taken
/// every 0.2 s holds an impact in progress, finished ones and `structure_forces.csv` rows.
fn structure_scene(dir: &Path) -> PathBuf {
    let p = coupled_scene(dir);
    let barrier = "\n[[structures]]\nname = \"net\"\nkind = \"barrier\"\npoints = [[0.735, 0.0], [0.735, 0.5]]\nheight_m = 0.3\nacts_on_fluid = false\n";
    let mut text = std::fs::read_to_string(&p).unwrap();
    text.push_str(barrier);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn killed_structure_run_resumes_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let sc = structure_scene(dir.path());
    killed_run_resumes(&sc, dir.path(), "0.2");
    let impacts = std::fs::read_to_string(dir.path().join("ref/structure_impacts.csv")).unwrap();
    assert!(impacts.lines().count() > 2, "too few impacts:\n{impacts}");
}

#[test]
fn checkpointing_changes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let sc = scene(dir.path(), "exp2_short", &[]);
    let (a, b) = (dir.path().join("plain"), dir.path().join("ck"));
    reference(&sc, &a);
    ok(&run(&[
        "run".as_ref(),
        sc.as_os_str(),
        "--out".as_ref(),
        b.as_os_str(),
        "--quiet".as_ref(),
        "--checkpoint-every".as_ref(),
        "0.01".as_ref(),
    ]));
    same_outputs(&a, &b);
}

/// Resuming `out` (holding `bytes` as its checkpoint) fails with exit 2 and one error
/// line naming the checkpoint and holding `why`.
fn refused(scene: &Path, out: &Path, bytes: &[u8], why: &str, extra: &[&str]) {
    let ck = out.join("checkpoint.dfc");
    std::fs::write(&ck, bytes).unwrap();
    let o = bin()
        .args([
            "run".as_ref(),
            scene.as_os_str(),
            "--resume".as_ref(),
            out.as_os_str(),
        ])
        .args(["--quiet"])
        .args(extra)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{why}: {err}");
    let first = err.lines().next().unwrap_or("");
    assert!(
        first.starts_with("error: ") && first.contains("checkpoint.dfc") && first.contains(why),
        "expected `{why}` naming the file, got: {err}"
    );
    assert!(!out.join("COMPLETE").exists());
}

/// Recomputes the trailing CRC-32 of a checkpoint.
fn reseal(b: &mut [u8]) {
    let n = b.len() - 4;
    let crc = crc32(&b[..n]);
    b[n..].copy_from_slice(&crc.to_le_bytes());
}

/// CRC-32 (IEEE, reflected, polynomial 0xEDB88320), bit by bit.
fn crc32(b: &[u8]) -> u32 {
    let mut c = !0u32;
    for &x in b {
        c ^= u32::from(x);
        for _ in 0..8 {
            c = if c & 1 != 0 {
                (c >> 1) ^ 0xEDB8_8320
            } else {
                c >> 1
            };
        }
    }
    !c
}

#[test]
fn bad_checkpoints_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let sc = fluid_scene(dir.path());
    let out = dir.path().join("killed");
    run_and_kill(&sc, &out, "0.05");
    let good = std::fs::read(out.join("checkpoint.dfc")).unwrap();
    // The framing: header 48 bytes, kernel-state length 8, then the fluid's H.
    assert_eq!(&good[..8], b"DFCKPT\r\n");
    assert_eq!(
        crc32(&good[..good.len() - 4]).to_le_bytes(),
        good[good.len() - 4..]
    );
    let mut flipped = good.clone();
    let mid = flipped.len() / 2;
    flipped[mid] ^= 0x10;
    refused(&sc, &out, &flipped, "checksum mismatch", &[]);
    refused(&sc, &out, &good[..good.len() - 100], "truncated", &[]);
    refused(&sc, &out, &good[..20], "truncated", &[]);
    refused(
        &sc,
        &out,
        b"not a checkpoint at all, but long enough to hold a header....",
        "wrong magic",
        &[],
    );
    let mut v2 = good.clone();
    v2[8] = 255;
    reseal(&mut v2);
    refused(&sc, &out, &v2, "format version 255", &[]);
    let mut nan = good.clone();
    nan[56..64].copy_from_slice(&f64::NAN.to_bits().to_le_bytes());
    reseal(&mut nan);
    refused(&sc, &out, &nan, "corrupt checkpoint", &[]);
    let other = scene(
        dir.path(),
        "dam_break_fluid",
        &[
            ("nx = 40", "nx = 120"),
            ("ny = 4", "ny = 12"),
            ("end_time = 0.3", "end_time = 0.6"),
            ("yield_stress = 25.34", "yield_stress = 25.35"),
        ],
    );
    refused(&other, &out, &good, "another scene", &[]);
    let sc = fluid_scene(dir.path());
    refused(
        &sc,
        &out,
        &good,
        "precision f64, not f32",
        &["--precision", "f32"],
    );
    // The intact checkpoint still resumes.
    std::fs::write(out.join("checkpoint.dfc"), &good).unwrap();
    ok(&resume(&sc, &out));
}
