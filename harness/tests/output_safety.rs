//! Where and how the commands write, and which options they refuse, kind **behaviour**.
//!
//! | test | what | criterion |
//! |---|---|---|
//! | `planted_partial_symlinks_are_not_followed` | `.NAME.partial` symlinks to a victim file planted in the output directory | the victim's bytes unchanged, the run complete |
//! | `export_replaces_a_symlink_instead_of_writing_through_it` | `export --out` naming a symlink to a victim | the victim's bytes unchanged, the image written |
//! | `scene_name_that_is_not_a_file_name_is_refused` | `name` = `../x`, an absolute path, `a/b`, `..`, `.hidden`, without `--out` | exit 2 naming the key `name`; nothing written anywhere |
//! | `stale_markers_go_before_any_input_error` | an old `COMPLETE` and `INCOMPLETE`, then a bad scene, a missing scene or a bad `--until` | exit 2, both markers gone |
//! | `bad_numeric_options_exit_2` | `--until nan\|inf\|-1\|0`, `--rtol nan\|-1\|inf`, `--atol nan\|-1` | exit 2 with a message naming the option, no output directory |
//! | `f32_overflow_export_is_refused` | a bed at 1e39 m (finite in f64, beyond f32) | exit 2 naming the value, no image written |
//! | `check_names_the_golden_file_and_cleans_up` | a golden set with one changed cell, and one with a missing file | exit 1 with the golden path / exit 2; TMPDIR empty after both |

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_debrisflow"))
}

fn fixture(rel: &str) -> PathBuf {
    root().join("fixtures").join(rel)
}

fn dam_break() -> PathBuf {
    fixture("regression/dam_break_fluid.toml")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn is_empty_dir(d: &Path) -> bool {
    std::fs::read_dir(d).unwrap().next().is_none()
}

#[test]
fn planted_partial_symlinks_are_not_followed() {
    let tmp = tempfile::tempdir().unwrap();
    let victim = tmp.path().join("victim.txt");
    std::fs::write(&victim, "precious\n").unwrap();
    let out = tmp.path().join("out");
    std::fs::create_dir(&out).unwrap();
    for name in [
        "summary.csv",
        "ledger.csv",
        "nodes.csv",
        "particles.csv",
        "probes.csv",
        "max.csv",
        "series.pvd",
        "timing.txt",
        "COMPLETE",
    ] {
        std::os::unix::fs::symlink(&victim, out.join(format!(".{name}.partial"))).unwrap();
    }
    let o = bin()
        .args(["run", "--quiet", "--out"])
        .arg(&out)
        .arg(dam_break())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious\n");
    assert!(out.join("COMPLETE").is_file());
}

#[test]
fn export_replaces_a_symlink_instead_of_writing_through_it() {
    let tmp = tempfile::tempdir().unwrap();
    let victim = tmp.path().join("victim.txt");
    std::fs::write(&victim, "precious\n").unwrap();
    let link = tmp.path().join("scene.img");
    std::os::unix::fs::symlink(&victim, &link).unwrap();
    let o = bin()
        .arg("export")
        .arg(dam_break())
        .arg("--out")
        .arg(&link)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(std::fs::read(&victim).unwrap(), b"precious\n");
    let meta = std::fs::symlink_metadata(&link).unwrap();
    assert!(meta.is_file() && meta.len() > 64, "{meta:?}");
    // Only the image and the victim: no temporary file left next to them.
    assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 2);
}

#[test]
fn scene_name_that_is_not_a_file_name_is_refused() {
    let base = std::fs::read_to_string(dam_break()).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let abs = tmp.path().join("abs");
    for name in [
        "../x".to_string(),
        abs.display().to_string(),
        "a/b".into(),
        "..".into(),
        ".hidden".into(),
        "a\\\\b".into(),
    ] {
        let work = tmp.path().join("work");
        std::fs::create_dir_all(&work).unwrap();
        let scene = work.join("s.toml");
        let text = base.replace("name = \"dam_break_fluid\"", &format!("name = \"{name}\""));
        assert!(text.contains(&format!("name = \"{name}\"")));
        std::fs::write(&scene, text).unwrap();
        let o = bin()
            .args(["run", "--quiet", "s.toml"])
            .current_dir(&work)
            .output()
            .unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "name {name}: {err}");
        assert!(err.contains("`name`"), "name {name}: {err}");
        // Nothing written: the work directory holds only the scene, its parent only it.
        assert_eq!(std::fs::read_dir(&work).unwrap().count(), 1, "name {name}");
        assert_eq!(
            std::fs::read_dir(tmp.path()).unwrap().count(),
            1,
            "name {name}"
        );
        std::fs::remove_dir_all(&work).unwrap();
    }
}

#[test]
fn stale_markers_go_before_any_input_error() {
    let tmp = tempfile::tempdir().unwrap();
    let bad = tmp.path().join("bad.toml");
    let text = std::fs::read_to_string(dam_break()).unwrap();
    std::fs::write(&bad, text.replace("[fluid]", "[fluid]\nviscosityy = 1.0")).unwrap();
    let out = tmp.path().join("out");
    let missing = tmp.path().join("missing.toml");
    let good = dam_break();
    let cases: [Vec<&std::ffi::OsStr>; 3] = [
        vec![bad.as_os_str()],
        vec![missing.as_os_str()],
        vec![good.as_os_str(), "--until".as_ref(), "nan".as_ref()],
    ];
    for args in cases {
        std::fs::create_dir_all(&out).unwrap();
        std::fs::write(out.join("COMPLETE"), "old run\n").unwrap();
        std::fs::write(out.join("INCOMPLETE"), "older run\n").unwrap();
        let o = bin()
            .args(["run", "--quiet", "--out"])
            .arg(&out)
            .args(&args)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(!out.join("COMPLETE").exists(), "{args:?}: stale COMPLETE");
        assert!(
            !out.join("INCOMPLETE").exists(),
            "{args:?}: stale INCOMPLETE"
        );
    }
}

#[test]
fn bad_numeric_options_exit_2() {
    let tmp = tempfile::tempdir().unwrap();
    let golden = fixture("regression/golden/dam_break_fluid");
    for v in ["nan", "inf", "-inf", "-1", "0", "1e400"] {
        let out = tmp.path().join(format!("out-{v}"));
        let o = bin()
            .args(["run", "--quiet", "--out"])
            .arg(&out)
            .arg(dam_break())
            .arg(format!("--until={v}"))
            .output()
            .unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "--until {v}: {err}");
        assert!(err.contains("--until"), "--until {v}: {err}");
        assert!(!out.exists(), "--until {v}: output written");
    }
    for (opt, v) in [
        ("--rtol", "nan"),
        ("--rtol", "-1"),
        ("--rtol", "inf"),
        ("--atol", "nan"),
        ("--atol", "-1e-9"),
    ] {
        let o = bin()
            .arg("check")
            .arg(dam_break())
            .arg("--golden")
            .arg(&golden)
            .arg(format!("{opt}={v}"))
            .output()
            .unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{opt} {v}: {err}");
        assert!(err.contains(opt), "{opt} {v}: {err}");
    }
}

#[test]
fn f32_overflow_export_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(fixture("regression/particles_dry.toml")).unwrap();
    let scene = tmp.path().join("high.toml");
    std::fs::write(&scene, text.replace("z0 = 1.0", "z0 = 1e39")).unwrap();
    let img = tmp.path().join("high.img");
    let o = bin()
        .arg("export")
        .arg(&scene)
        .arg("--out")
        .arg(&img)
        .output()
        .unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("1e39"), "{err}");
    assert!(!img.exists());
    // The same scene fits an f64 image.
    let o = bin()
        .arg("export")
        .arg(&scene)
        .arg("--out")
        .arg(&img)
        .args(["--precision", "f64"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

#[test]
fn check_names_the_golden_file_and_cleans_up() {
    let tmp = tempfile::tempdir().unwrap();
    let tmpdir = tmp.path().join("tmpdir");
    std::fs::create_dir(&tmpdir).unwrap();
    let golden = tmp.path().join("golden");
    std::fs::create_dir(&golden).unwrap();
    let src = fixture("regression/golden/dam_break_fluid");
    for e in std::fs::read_dir(&src).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, golden.join(p.file_name().unwrap())).unwrap();
    }
    // One cell of nodes.csv changed: the x of the first node.
    let nodes = golden.join("nodes.csv");
    let text = std::fs::read_to_string(&nodes).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut cells: Vec<String> = lines[1].split(',').map(String::from).collect();
    cells[1] = "12345.5".into();
    lines[1] = cells.join(",");
    std::fs::write(&nodes, lines.join("\n") + "\n").unwrap();
    let o = bin()
        .arg("check")
        .arg(dam_break())
        .arg("--golden")
        .arg(&golden)
        .env("TMPDIR", &tmpdir)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{text}{}", stderr(&o));
    let line = text
        .lines()
        .find(|l| l.contains("12345.5"))
        .unwrap_or_else(|| panic!("no mismatch line: {text}"));
    assert!(
        line.starts_with(&format!("{}:", nodes.display())),
        "the line does not name the golden file: {line}"
    );
    assert!(is_empty_dir(&tmpdir), "temp run directory left behind");
    // A golden set with a file missing: exit 2, and again nothing left in TMPDIR.
    std::fs::remove_file(golden.join("max.csv")).unwrap();
    let o = bin()
        .arg("check")
        .arg(dam_break())
        .arg("--golden")
        .arg(&golden)
        .env("TMPDIR", &tmpdir)
        .output()
        .unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("max.csv"), "{err}");
    assert!(is_empty_dir(&tmpdir), "temp run directory left behind");
}
