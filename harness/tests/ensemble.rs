//! `debrisflow ensemble`, kind **behaviour**: the aggregates do not depend on how the
//! members are spread, a failed member is recorded, an interrupted ensemble resumes.
//!
//! | test | what | criterion |
//! |---|---|---|
//! | `threads_give_identical_aggregates` | 6 members of a fluid dam break with uncertain τy and depth, on 1 and 2 threads | every aggregate file (CSV, ASC, TIF, PNG) byte-identical; each `.tif` holds its `.asc`'s values; `members.csv` identical but for wall time |
//! | `failed_member_is_recorded` | one member of 4 with a negative yield stress | it is `failed` with the scene's error, the 3 others `done`, the aggregates over 3 |
//! | `killed_ensemble_resumes` | an ensemble killed (SIGKILL) after its first member completed, run again | aggregates byte-identical to the uninterrupted ensemble's, the first member kept (its files untouched) |
//! | `mpi_ranks_give_identical_aggregates` | the 6 members under `mpirun -np 1` and `-np 2` (Open MPI installed if missing, the binary built with `--features mpi`) | as on threads, and equal to the 1-thread run |

#[allow(dead_code)]
#[path = "support/provision.rs"]
mod provision;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_debrisflow"))
}

/// The fluid-only regression dam break, with `edits` (text replacements), in `dir`.
fn base(dir: &Path, edits: &[(&str, &str)]) -> PathBuf {
    let mut text =
        std::fs::read_to_string(root().join("fixtures/regression/dam_break_fluid.toml")).unwrap();
    for (a, b) in edits {
        assert!(text.contains(a));
        text = text.replace(a, b);
    }
    let p = dir.join("base.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// An ensemble file over `base.toml` in `dir`: `members`, then `inputs` (TOML text).
fn spec(dir: &Path, members: usize, extra: &str, inputs: &str) -> PathBuf {
    let text = format!(
        "name = \"t\"\nbase = \"base.toml\"\nmembers = {members}\n{extra}\n\
         [sampling]\nmethod = \"latin-hypercube\"\nseed = 7\n\n{inputs}\n\
         [aggregate]\ndepth_m = [0.01, 0.05]\nspeed_ms = [0.2]\narrival_s = [0.2]\n\
         percentiles = [10, 50, 90]\nraster_cell = 0.05\n"
    );
    let p = dir.join("ens.toml");
    std::fs::write(&p, text).unwrap();
    p
}

const INPUTS: &str = "[[input]]\nkey = \"fluid.yield_stress\"\ndistribution = \"uniform\"\n\
    min = 10.0\nmax = 40.0\n\n[[input]]\nkey = \"initial.region.0.depth\"\n\
    distribution = \"log-normal\"\nmedian = 0.1\nsigma = 0.2\n";

fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

fn ensemble(spec: &Path, out: &Path, threads: usize) -> Output {
    bin()
        .args([
            "ensemble".as_ref(),
            spec.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ])
        .args(["--threads", &threads.to_string()])
        .output()
        .unwrap()
}

/// The aggregate files of an ensemble directory (everything but `members/`).
fn aggregate_files(d: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n != "members")
        .collect();
    v.sort();
    v
}

/// `members.csv` without its `wall_time_s` column.
fn members_without_wall(d: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(d.join("members.csv")).unwrap();
    let mut r = csv::Reader::from_reader(text.as_bytes());
    let h: Vec<String> = r.headers().unwrap().iter().map(str::to_string).collect();
    let w = h.iter().position(|c| c == "wall_time_s").unwrap();
    let mut rows = vec![h];
    for rec in r.records() {
        rows.push(rec.unwrap().iter().map(str::to_string).collect());
    }
    for row in &mut rows {
        row.remove(w);
    }
    rows
}

/// Norm: byte equality of every aggregate file; `members.csv` (parameters, status,
/// digests, volume errors, run-outs) equal but for wall time.
fn same_aggregates(a: &Path, b: &Path) {
    let names = aggregate_files(a);
    assert_eq!(names, aggregate_files(b));
    assert!(names.iter().any(|n| n == "COMPLETE"), "{names:?}");
    for n in &names {
        if n == "members.csv" {
            assert_eq!(members_without_wall(a), members_without_wall(b));
        } else {
            let (x, y) = (
                std::fs::read(a.join(n)).unwrap(),
                std::fs::read(b.join(n)).unwrap(),
            );
            assert!(
                x == y,
                "{n} differs between {} and {}",
                a.display(),
                b.display()
            );
        }
    }
}

/// Norm: every aggregate `.asc` has a `.tif` beside it with the same shape and cell size,
/// the lower-left cell centre within 1e-9 m, and every value equal (`==`: the ASCII text
/// is the shortest round-trip form, so the values are the same f64s; NODATA on the same
/// cells). Returns how many pairs it compared.
fn tif_equals_asc(d: &Path) -> usize {
    let mut pairs = 0;
    for n in aggregate_files(d) {
        let Some(stem) = n.strip_suffix(".asc") else {
            continue;
        };
        let asc = debrisflow::topo::read_asc(&d.join(&n)).unwrap();
        let tif_path = d.join(format!("{stem}.tif"));
        assert!(tif_path.exists(), "no {stem}.tif beside {n}");
        let tif = debrisflow::geotiff::read_geotiff(&tif_path).unwrap();
        assert_eq!((tif.ncols, tif.nrows), (asc.ncols, asc.nrows), "{stem}");
        assert_eq!(tif.cellsize, asc.cellsize, "{stem}");
        assert!((tif.x_center - asc.x_center).abs() < 1e-9, "{stem}");
        assert!((tif.y_center - asc.y_center).abs() < 1e-9, "{stem}");
        for (k, (a, t)) in asc.data.iter().zip(&tif.data).enumerate() {
            let gap = |v: f64, g: &debrisflow::topo::AscGrid| v == g.nodata;
            assert!(
                a == t || (gap(*a, &asc) && gap(*t, &tif)),
                "{stem} cell {k}: asc {a}, tif {t}"
            );
        }
        pairs += 1;
    }
    pairs
}

#[test]
fn threads_give_identical_aggregates() {
    let dir = tempfile::tempdir().unwrap();
    base(dir.path(), &[]);
    let sp = spec(dir.path(), 6, "", INPUTS);
    let (a, b) = (dir.path().join("t1"), dir.path().join("t2"));
    ok(&ensemble(&sp, &a, 1));
    ok(&ensemble(&sp, &b, 2));
    same_aggregates(&a, &b);
    // 2 depths, 1 speed, 1 arrival time, 3 percentiles.
    assert_eq!(tif_equals_asc(&a), 7);
    let m = members_without_wall(&a);
    assert_eq!(m.len(), 7);
    assert!(m[1..].iter().all(|r| r.contains(&"done".to_string())));
    let digests: std::collections::BTreeSet<_> = m[1..].iter().map(|r| r[4].clone()).collect();
    assert_eq!(digests.len(), 6, "every member its own digest: {m:?}");
}

#[test]
fn failed_member_is_recorded() {
    let dir = tempfile::tempdir().unwrap();
    base(dir.path(), &[]);
    let inputs = "[[input]]\nkey = \"fluid.yield_stress\"\ndistribution = \"list\"\n\
                  values = [10.0, -5.0, 20.0, 30.0]\n";
    let sp = spec(dir.path(), 4, "", inputs);
    let out = dir.path().join("o");
    ok(&ensemble(&sp, &out, 2));
    let m = members_without_wall(&out);
    let status: Vec<&str> = m[1..].iter().map(|r| r[2].as_str()).collect();
    assert_eq!(status, ["done", "failed", "done", "done"]);
    let err = m[2].last().unwrap();
    assert!(err.contains("yield_stress"), "{err}");
    // Three members count: every probability is a multiple of 1/3.
    let agg = std::fs::read_to_string(out.join("aggregate.csv")).unwrap();
    let mut r = csv::Reader::from_reader(agg.as_bytes());
    for rec in r.records() {
        let p: f64 = rec.unwrap()[3].parse().unwrap();
        let k = p * 3.0;
        assert!((k - k.round()).abs() < 1e-12, "{p}");
    }
}

#[test]
fn killed_ensemble_resumes() {
    let dir = tempfile::tempdir().unwrap();
    // Members of a few seconds each, with checkpoints.
    base(
        dir.path(),
        &[
            ("nx = 40", "nx = 120"),
            ("ny = 4", "ny = 12"),
            ("end_time = 0.3", "end_time = 0.6"),
        ],
    );
    let sp = spec(dir.path(), 3, "checkpoint_every = 0.05", INPUTS);
    let (a, b) = (dir.path().join("whole"), dir.path().join("killed"));
    ok(&ensemble(&sp, &a, 1));
    let mut child = bin()
        .args([
            "ensemble".as_ref(),
            sp.as_os_str(),
            "--out".as_ref(),
            b.as_os_str(),
        ])
        .args(["--threads", "1"])
        .spawn()
        .unwrap();
    let first = b.join("members/0000/COMPLETE");
    let second = b.join("members/0001/checkpoint.dfc");
    let t0 = Instant::now();
    while !(first.exists() && second.exists()) {
        assert!(
            child.try_wait().unwrap().is_none(),
            "ended before it was killed"
        );
        assert!(t0.elapsed() < Duration::from_secs(120));
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!b.join("COMPLETE").exists());
    let kept = std::fs::read(b.join("members/0000/max.csv")).unwrap();
    let before = std::fs::metadata(b.join("members/0000/max.csv"))
        .unwrap()
        .modified()
        .unwrap();
    ok(&ensemble(&sp, &b, 1));
    let after = std::fs::metadata(b.join("members/0000/max.csv"))
        .unwrap()
        .modified()
        .unwrap();
    assert_eq!(before, after, "a finished member was run again");
    assert_eq!(kept, std::fs::read(b.join("members/0000/max.csv")).unwrap());
    same_aggregates(&a, &b);
}

/// The `debrisflow` binary with the `mpi` feature: this test's own when the test was
/// built with it (`cargo test --features mpi`), else one built now into `target/mpi`.
fn mpi_binary() -> PathBuf {
    if cfg!(feature = "mpi") {
        return PathBuf::from(env!("CARGO_BIN_EXE_debrisflow"));
    }
    let target = root().join("target/mpi");
    let st = Command::new(env!("CARGO"))
        .current_dir(root())
        .args([
            "build",
            "-p",
            "debrisflow",
            "--features",
            "mpi",
            "--target-dir",
        ])
        .arg(&target)
        .status()
        .unwrap();
    assert!(st.success(), "cargo build --features mpi failed");
    target.join("debug/debrisflow")
}

fn mpirun(exe: &Path, np: usize, spec: &Path, out: &Path) -> Output {
    Command::new("mpirun")
        .args(["--oversubscribe", "-np", &np.to_string()])
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .arg(exe)
        .args([
            "ensemble".as_ref(),
            spec.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ])
        .arg("--mpi")
        .output()
        .unwrap()
}

#[test]
fn mpi_ranks_give_identical_aggregates() {
    provision::open_mpi(&root().join("target/provision"));
    let exe = mpi_binary();
    let dir = tempfile::tempdir().unwrap();
    base(dir.path(), &[]);
    let sp = spec(dir.path(), 6, "", INPUTS);
    let (t, r1, r2) = (
        dir.path().join("t1"),
        dir.path().join("np1"),
        dir.path().join("np2"),
    );
    ok(&ensemble(&sp, &t, 1));
    ok(&mpirun(&exe, 1, &sp, &r1));
    ok(&mpirun(&exe, 2, &sp, &r2));
    same_aggregates(&t, &r1);
    same_aggregates(&t, &r2);
}
