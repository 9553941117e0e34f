//! `debrisflow check` on a tampered golden, kind **regression** (of the command itself).
//!
//! | test | what | criterion |
//! |---|---|---|
//! | `tampered_golden_exits_1_naming_the_cell` | a copy of `dam_break_fluid`'s goldens with one depth changed | exit 1; the report names `nodes.csv`, the line, the data row, the column `h`, the golden and the produced value, and counts 1 mismatch |
//! | `tolerance_covers_the_tampered_cell` | the same copy, `--atol` larger than the change | exit 0, "within tolerance" |

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The depth written into the tampered cell, m (the scene's depths are 0 or 0.1 m there).
const TAMPERED: &str = "0.125";
/// Data row (1-based) of `nodes.csv` that is tampered with.
const ROW: usize = 3;

/// Copies the goldens of `dam_break_fluid` into a fresh directory and replaces the depth
/// `h` of data row [`ROW`] of `nodes.csv` by [`TAMPERED`]; the directory and the value
/// that was there.
fn tampered_copy(tag: &str) -> (PathBuf, String) {
    let src = root().join("fixtures/regression/golden/dam_break_fluid");
    let dir = std::env::temp_dir().join(format!("df-tampered-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for e in std::fs::read_dir(&src).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, dir.join(p.file_name().unwrap())).unwrap();
    }
    let path = dir.join("nodes.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let col = lines[0].split(',').position(|c| c == "h").unwrap();
    let mut cells: Vec<String> = lines[ROW].split(',').map(String::from).collect();
    let original = std::mem::replace(&mut cells[col], TAMPERED.to_string());
    assert_ne!(original, TAMPERED);
    lines[ROW] = cells.join(",");
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    (dir, original)
}

fn check(golden: &Path, extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_debrisflow"))
        .arg("check")
        .arg(root().join("fixtures/regression/dam_break_fluid.toml"))
        .arg("--golden")
        .arg(golden)
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn tampered_golden_exits_1_naming_the_cell() {
    let (dir, original) = tampered_copy("exact");
    let out = check(&dir, &[]);
    let text = String::from_utf8_lossy(&out.stdout);
    println!("{text}");
    assert_eq!(out.status.code(), Some(1), "{text}");
    // Data row 3 is line 4 of the file (after the header).
    let line = text
        .lines()
        .find(|l| l.contains("nodes.csv"))
        .unwrap_or_else(|| panic!("no line names nodes.csv:\n{text}"));
    for want in [
        format!("nodes.csv:{}:", ROW + 1),
        format!("row {ROW},"),
        "column `h`".to_string(),
        format!("expected {TAMPERED}, found {original}"),
    ] {
        assert!(line.contains(&want), "`{want}` missing from: {line}");
    }
    assert!(text.contains("1 mismatches"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn tolerance_covers_the_tampered_cell() {
    let (dir, _) = tampered_copy("atol");
    let out = check(&dir, &["--atol", "0.5"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{text}");
    assert!(text.contains("within tolerance"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}
