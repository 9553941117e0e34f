//! Mutation fuzzing of every input reader, on stable Rust, for a bounded time.
//!
//! One test per target: scene TOML, Gmsh 2.2 and 4.1, Triangle `.node/.ele/.poly`, ESRI
//! ASCII grid, GeoTIFF raster, outline (GeoJSON, WKT, CSV), hydrograph CSV, particle CSV
//! and the kernel's scene image. Each starts
//! from the seed files in `fuzz/corpus/<target>/` and runs cases until its time is up:
//! a case is a seed with one to four structure-aware mutations (byte flips, a token
//! replaced by a huge, negative, NaN, empty or long value, truncation, duplicated,
//! deleted, swapped or spliced lines, inserted bytes; for the image, header counts and
//! stored floats overwritten, then usually the checksum fixed so that parsing goes on
//! past it).
//!
//! A case passes when the reader returns, without a panic, either a value or an error
//! that names a file of the case and whose message is at most [`MAX_MESSAGE_CHARS`]
//! long. A case that runs longer than [`STALL_SECS`] stops the test binary with its
//! number.
//!
//! Environment (see `docs/fuzzing.md`):
//! - `DEBRISFLOW_FUZZ_SECS`: seconds per target (default 3);
//! - `DEBRISFLOW_FUZZ_SEED`: the run's seed (default fixed, so a run is reproducible up
//!   to the number of cases that fit in its time);
//! - `DEBRISFLOW_FUZZ_CASE`: run only this case number (to reproduce a finding).
//!
//! Every case is generated from (seed, target, case number) alone. A failing case is
//! written to `<target tmp>/fuzz-findings/` and reported with the command that replays
//! it; each target prints its number of cases and executions per second.

use debrisflow::error::InputError;
use debrisflow::export;
use debrisflow::geotiff::{parse_geotiff, to_geotiff, Crs};
use debrisflow::inputs::{parse_hydrograph, parse_particles};
use debrisflow::mesh_io::outline::parse_outline;
use debrisflow::mesh_io::{gmsh, triangle};
use debrisflow::scene::{Precision, Scene};
use debrisflow::topo::{parse_asc, AscGrid};
use debrisflow_kernel::image::{self, Image};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Seconds per target when `DEBRISFLOW_FUZZ_SECS` is not set.
const DEFAULT_SECS: f64 = 3.0;

/// Seed when `DEBRISFLOW_FUZZ_SEED` is not set.
const DEFAULT_SEED: u64 = 0x5eed_0fde_b215;

/// Largest mutated input, bytes: large enough for every seed grown by duplicated lines,
/// small enough that a case runs in milliseconds.
const MAX_CASE_BYTES: usize = 64 << 10;

/// Longest error message accepted, characters (tokens are quoted up to 40 characters;
/// a scene error may add its key and a TOML excerpt).
const MAX_MESSAGE_CHARS: usize = 600;

/// A case running longer than this is a hang, s.
const STALL_SECS: u64 = 60;

/// Values a token is replaced with: integer limits, counts that no file can hold,
/// non-finite and extreme floats, signs, empty and malformed tokens.
const INTERESTING: &[&str] = &[
    "0",
    "-0",
    "1",
    "-1",
    "2",
    "255",
    "65536",
    "2147483647",
    "2147483648",
    "4294967295",
    "4294967296",
    "9007199254740993",
    "9223372036854775807",
    "-9223372036854775808",
    "18446744073709551615",
    "18446744073709551616",
    "2305843009213693952",
    "1000000000000",
    "1e12",
    "1e308",
    "-1e308",
    "1e-308",
    "5e-324",
    "1.7976931348623157e308",
    "3.5e38",
    "-3.5e38",
    "NaN",
    "nan",
    "inf",
    "-inf",
    "0.5",
    "-0.5",
    "1e-9",
    "",
    "x",
    "\"\"",
    "\"wall\"",
    "$EndNodes",
    "$Nodes",
    "$EndElements",
    "true",
    "[]",
    "{}",
    "#",
    ",",
];

/// Values written over a stored float of the image.
const INTERESTING_F64: &[f64] = &[
    0.0,
    -0.0,
    -1.0,
    1.0,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::MAX,
    f64::MIN_POSITIVE,
    1e-300,
    1e300,
    4.0e38,
];

/// Values written over a stored count of the image.
const INTERESTING_U32: &[u32] = &[0, 1, 2, 3, 8, 255, 65535, 1 << 24, 1 << 31, u32::MAX];

/// SplitMix64: small, fast and good enough to choose mutations.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (`n > 0`).
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }

    fn chance(&mut self, one_in: usize) -> bool {
        self.below(one_in) == 0
    }
}

/// FNV-1a of a name, to give each target its own stream of cases.
fn name_hash(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

fn env_f64(name: &str, default: f64) -> f64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn env_u64(name: &str) -> Option<u64> {
    std::env::var(name).ok().and_then(|v| {
        let v = v.trim();
        match v.strip_prefix("0x") {
            Some(h) => u64::from_str_radix(h, 16).ok(),
            None => v.parse().ok(),
        }
    })
}

fn corpus_dir(target: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../fuzz/corpus")
        .join(target)
}

/// The seed files of a target with one of `exts`, sorted by name.
fn seeds(target: &str, exts: &[&str]) -> Vec<(PathBuf, Vec<u8>)> {
    let dir = corpus_dir(target);
    let mut v: Vec<(PathBuf, Vec<u8>)> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| exts.contains(&e))
        })
        .map(|p| {
            let b = std::fs::read(&p).expect("seed");
            (p, b)
        })
        .collect();
    v.sort();
    assert!(!v.is_empty(), "no seeds in {}", dir.display());
    v
}

/// Byte ranges of the tokens of a text: runs of bytes that are not whitespace, comma,
/// quote, bracket, brace or `=`.
fn tokens(b: &[u8]) -> Vec<(usize, usize)> {
    let sep = |c: u8| c.is_ascii_whitespace() || b",\"[]{}=".contains(&c);
    let mut out = Vec::new();
    let mut start = None;
    for (i, &c) in b.iter().enumerate() {
        match (start, sep(c)) {
            (None, false) => start = Some(i),
            (Some(s), true) => {
                out.push((s, i));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push((s, b.len()));
    }
    out
}

/// Byte ranges of the lines of a text, each with its newline.
fn line_spans(b: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut s = 0;
    for (i, &c) in b.iter().enumerate() {
        if c == b'\n' {
            out.push((s, i + 1));
            s = i + 1;
        }
    }
    if s < b.len() {
        out.push((s, b.len()));
    }
    out
}

/// One structure-aware mutation of a text input; `other` is another seed to splice from.
fn mutate_text(rng: &mut Rng, b: &mut Vec<u8>, other: &[u8]) {
    match rng.below(10) {
        0 if !b.is_empty() => {
            let i = rng.below(b.len());
            b[i] ^= 1 << rng.below(8);
        }
        1 if !b.is_empty() => {
            let i = rng.below(b.len());
            b[i] = b"0123456789-+.eE$ \n\t,\"#x\0\xff"[rng.below(25)];
        }
        2..=4 => {
            let t = tokens(b);
            if t.is_empty() {
                return;
            }
            let (s, e) = t[rng.below(t.len())];
            let with: Vec<u8> = if rng.chance(16) {
                vec![b'9'; 1000 + rng.below(3000)]
            } else {
                INTERESTING[rng.below(INTERESTING.len())]
                    .as_bytes()
                    .to_vec()
            };
            b.splice(s..e, with);
        }
        5 => {
            let n = rng.below(b.len() + 1);
            b.truncate(n);
        }
        6 => {
            let l = line_spans(b);
            if l.is_empty() {
                return;
            }
            let (s, e) = l[rng.below(l.len())];
            let line = b[s..e].to_vec();
            let at = l[rng.below(l.len())].0;
            for _ in 0..1 + rng.below(3) {
                b.splice(at..at, line.iter().copied());
            }
        }
        7 => {
            let l = line_spans(b);
            if l.len() < 2 {
                return;
            }
            let (s, e) = l[rng.below(l.len())];
            if rng.chance(2) {
                b.drain(s..e);
            } else {
                let (s2, e2) = l[rng.below(l.len())];
                if s2 >= e {
                    let second = b[s2..e2].to_vec();
                    let first = b[s..e].to_vec();
                    b.splice(s2..e2, first);
                    b.splice(s..e, second);
                }
            }
        }
        8 => {
            let l = line_spans(other);
            if l.is_empty() {
                return;
            }
            let (s, e) = l[rng.below(l.len())];
            let at = line_spans(b)
                .get(rng.below(b.len().max(1)))
                .map_or(0, |x| x.0);
            b.splice(at..at, other[s..e].iter().copied());
        }
        _ => {
            let at = rng.below(b.len() + 1);
            let n = 1 + rng.below(8);
            let bytes: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
            b.splice(at..at, bytes);
        }
    }
}

/// A text case: seed `k` with one to four mutations.
fn text_case(rng: &mut Rng, seeds: &[(PathBuf, Vec<u8>)]) -> (usize, Vec<u8>) {
    let k = rng.below(seeds.len());
    let mut b = seeds[k].1.clone();
    let other = &seeds[rng.below(seeds.len())].1;
    for _ in 0..1 + rng.below(4) {
        mutate_text(rng, &mut b, other);
    }
    b.truncate(MAX_CASE_BYTES);
    (k, b)
}

/// What a case found: a panic or a bad error.
type Finding = String;

/// Checks that `e` names one of `files` and is short.
fn check_error(e: &InputError, files: &[&Path]) -> Result<(), Finding> {
    check_file(e, files)?;
    let msg = e.to_string();
    if msg.chars().count() > MAX_MESSAGE_CHARS {
        return Err(format!(
            "message of {} characters: {}",
            msg.chars().count(),
            cut(&msg)
        ));
    }
    Ok(())
}

/// Checks that `e` names one of `files`.
fn check_file(e: &InputError, files: &[&Path]) -> Result<(), Finding> {
    if files.iter().any(|f| e.file == *f) {
        return Ok(());
    }
    Err(format!(
        "error names {} instead of one of {files:?}: {}",
        e.file.display(),
        cut(&e.to_string())
    ))
}

fn cut(s: &str) -> String {
    s.chars().take(300).collect()
}

/// Where a case of `target` is saved for replay.
fn finding_file(target: &str, seed: u64, i: u64) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fuzz-findings");
    let _ = std::fs::create_dir_all(&dir);
    dir.join(format!("{target}-{seed:x}-{i}"))
}

/// Runs cases of `target` until its time is up (or only the one case asked for): `gen`
/// builds case number `i` from its own generator, `bytes` gives what to save of it, and
/// `check` runs the reader on it (true when the reader accepted the input).
fn drive<C>(
    target: &str,
    mut gen: impl FnMut(&mut Rng) -> C,
    bytes: impl Fn(&C) -> Vec<u8>,
    mut check: impl FnMut(&C) -> Result<bool, Finding>,
) {
    let secs = env_f64("DEBRISFLOW_FUZZ_SECS", DEFAULT_SECS);
    let seed = env_u64("DEBRISFLOW_FUZZ_SEED").unwrap_or(DEFAULT_SEED);
    let only = env_u64("DEBRISFLOW_FUZZ_CASE");
    let name = target.to_string();
    let replay = move |i: u64| {
        format!("DEBRISFLOW_FUZZ_SEED={seed:#x} DEBRISFLOW_FUZZ_CASE={i} cargo test -p debrisflow --test fuzz {name}")
    };
    // The case running, its start (ms since t0) and its bytes, for the watchdog.
    let running = Arc::new(Mutex::new((0u64, 0u64, Vec::new())));
    let done = Arc::new(AtomicBool::new(false));
    let t0 = Instant::now();
    {
        let (running, done) = (running.clone(), done.clone());
        let (target, replay) = (target.to_string(), replay.clone());
        std::thread::spawn(move || {
            while !done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(500));
                let r = running.lock().unwrap_or_else(|e| e.into_inner());
                let since = t0.elapsed().as_millis() as u64 - r.1;
                if since > STALL_SECS * 1000 && !done.load(Ordering::Relaxed) {
                    let file = finding_file(&target, seed, r.0);
                    let _ = std::fs::write(&file, &r.2);
                    eprintln!(
                        "fuzz {target}: case {} has run for more than {STALL_SECS} s\n  input saved to {}\n  replay: {}",
                        r.0,
                        file.display(),
                        replay(r.0)
                    );
                    std::process::exit(101);
                }
            }
        });
    }
    let deadline = Duration::from_secs_f64(secs.max(0.0));
    let mut i = only.unwrap_or(0);
    let (mut runs, mut accepted) = (0u64, 0u64);
    loop {
        let mut rng = Rng(seed ^ name_hash(target) ^ i.wrapping_mul(0xd134_2543_de82_ef95));
        let case = gen(&mut rng);
        *running.lock().unwrap_or_else(|e| e.into_inner()) =
            (i, t0.elapsed().as_millis() as u64, bytes(&case));
        let outcome = catch_unwind(AssertUnwindSafe(|| check(&case))).unwrap_or_else(|p| {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            Err(format!("panic: {msg}"))
        });
        runs += 1;
        accepted += u64::from(outcome == Ok(true));
        if let Err(finding) = outcome {
            done.store(true, Ordering::Relaxed);
            let file = finding_file(target, seed, i);
            let _ = std::fs::write(&file, bytes(&case));
            panic!(
                "fuzz {target}: case {i}: {finding}\n  input saved to {}\n  replay: {}",
                file.display(),
                replay(i)
            );
        }
        if only.is_some() || t0.elapsed() >= deadline {
            break;
        }
        i += 1;
    }
    done.store(true, Ordering::Relaxed);
    let s = t0.elapsed().as_secs_f64();
    println!(
        "fuzz {target}: {runs} cases in {s:.1} s ({:.0}/s, {:.1} % accepted), seed {seed:#x}, no finding",
        runs as f64 / s.max(1e-9),
        100.0 * accepted as f64 / runs.max(1) as f64
    );
}

#[test]
fn fuzz_scene() {
    let seeds = seeds("scene", &["toml"]);
    for (p, b) in &seeds {
        let text = String::from_utf8_lossy(b);
        Scene::from_toml(p, &text).unwrap_or_else(|e| panic!("seed {}: {e}", p.display()));
    }
    let dir = corpus_dir("scene");
    drive(
        "scene",
        |rng| text_case(rng, &seeds),
        |(_, b)| b.clone(),
        |(k, b)| {
            let path = &seeds[*k].0;
            let text = String::from_utf8_lossy(b);
            match Scene::from_toml(path, &text) {
                Ok(_) => Ok(true),
                Err(e) => {
                    // A scene names the files it reads; an error may be about any of them.
                    let read = e.file.starts_with(&dir)
                        || e.file
                            .file_name()
                            .is_some_and(|n| text.contains(n.to_string_lossy().as_ref()));
                    let file = if read {
                        e.file.as_path()
                    } else {
                        path.as_path()
                    };
                    check_error(&e, &[file]).map(|()| false)
                }
            }
        },
    );
}

#[test]
fn fuzz_gmsh() {
    let seeds = seeds("gmsh", &["msh"]);
    for (p, b) in &seeds {
        gmsh::parse_msh(p, &String::from_utf8_lossy(b)).unwrap_or_else(|e| panic!("seed: {e}"));
    }
    let file = Path::new("case.msh");
    drive(
        "gmsh",
        |rng| text_case(rng, &seeds).1,
        |b| b.clone(),
        |b| match gmsh::parse_msh(file, &String::from_utf8_lossy(b)) {
            Ok(_) => Ok(true),
            Err(e) => check_error(&e, &[file]).map(|()| false),
        },
    );
}

/// A Triangle case: `.node`, `.ele` and `.poly` texts, and whether the `.poly` is read.
type TriangleCase = ([Vec<u8>; 3], bool);

#[test]
fn fuzz_triangle() {
    let node_seeds = seeds("triangle", &["node"]);
    let ele_seeds = seeds("triangle", &["ele"]);
    let poly_seeds = seeds("triangle", &["poly"]);
    let files = [
        Path::new("case.node"),
        Path::new("case.ele"),
        Path::new("case.poly"),
    ];
    for (p, b) in &node_seeds {
        let text = |v: &[(PathBuf, Vec<u8>)]| {
            v.iter()
                .find(|(q, _)| q.file_stem() == p.file_stem())
                .map(|(_, b)| String::from_utf8_lossy(b).into_owned())
        };
        let (ele, poly) = (text(&ele_seeds).expect(".ele"), text(&poly_seeds));
        let node = String::from_utf8_lossy(b);
        triangle::parse_triangle(
            (files[0], &node),
            (files[1], &ele),
            poly.as_deref().map(|t| (files[2], t)),
        )
        .unwrap_or_else(|e| panic!("seed {}: {e}", p.display()));
    }
    let gen = |rng: &mut Rng| -> TriangleCase {
        // A mesh of the corpus (files of one stem), one of its files mutated.
        let k = rng.below(node_seeds.len());
        let stem = node_seeds[k].0.file_stem();
        let find = |v: &[(PathBuf, Vec<u8>)]| {
            v.iter()
                .find(|(p, _)| p.file_stem() == stem)
                .map_or(Vec::new(), |(_, b)| b.clone())
        };
        let mut texts = [node_seeds[k].1.clone(), find(&ele_seeds), find(&poly_seeds)];
        let with_poly = !texts[2].is_empty() && !rng.chance(3);
        let which = rng.below(if with_poly { 3 } else { 2 });
        texts[which] = text_case(rng, &[(PathBuf::new(), texts[which].clone())]).1;
        (texts, with_poly)
    };
    drive(
        "triangle",
        gen,
        |(t, _)| t.join(&b"\n=====\n"[..]),
        |(t, with_poly)| {
            let s: Vec<String> = t
                .iter()
                .map(|f| String::from_utf8_lossy(f).into_owned())
                .collect();
            let poly = with_poly.then_some((files[2], s[2].as_str()));
            match triangle::parse_triangle((files[0], &s[0]), (files[1], &s[1]), poly) {
                Ok(_) => Ok(true),
                Err(e) => check_error(&e, &files).map(|()| false),
            }
        },
    );
}

#[test]
fn fuzz_asc() {
    let seeds = seeds("asc", &["asc"]);
    let file = Path::new("case.asc");
    for (p, b) in &seeds {
        parse_asc(p, &String::from_utf8_lossy(b)).unwrap_or_else(|e| panic!("seed: {e}"));
    }
    drive(
        "asc",
        |rng| text_case(rng, &seeds).1,
        |b| b.clone(),
        |b| match parse_asc(file, &String::from_utf8_lossy(b)) {
            Ok(_) => Ok(true),
            Err(e) => check_error(&e, &[file]).map(|()| false),
        },
    );
}

#[test]
fn fuzz_outline() {
    let seeds = seeds("outline", &["geojson", "csv", "wkt"]);
    for (p, b) in &seeds {
        parse_outline(p, &String::from_utf8_lossy(b), "wall")
            .unwrap_or_else(|e| panic!("seed: {e}"));
    }
    let file = Path::new("case.outline");
    drive(
        "outline",
        |rng| text_case(rng, &seeds).1,
        |b| b.clone(),
        |b| match parse_outline(file, &String::from_utf8_lossy(b), "wall") {
            Ok(_) => Ok(true),
            Err(e) => check_error(&e, &[file]).map(|()| false),
        },
    );
}

/// The GeoTIFF seeds, written by the harness's own writer: a 7 × 5 grid with no-data
/// cells, and a 1 × 1 one in a declared CRS.
fn geotiff_seeds() -> Vec<(PathBuf, Vec<u8>)> {
    let mut g = AscGrid::new(500_000.5, 1_170_000.25, 2.5, 7, 5);
    for (k, v) in g.data.iter_mut().enumerate() {
        *v = if k % 6 == 0 { g.nodata } else { k as f64 * 0.5 };
    }
    let mut one = AscGrid::new(0.0, 0.0, 1.0, 1, 1);
    one.data[0] = 3.0;
    vec![
        (
            PathBuf::from("grid.tif"),
            to_geotiff(&g, Crs::default()).expect("seed"),
        ),
        (
            PathBuf::from("one.tif"),
            to_geotiff(&one, Crs { epsg: Some(32619) }).expect("seed"),
        ),
    ]
}

/// A TIFF mutation: a field of an entry of the first IFD (type, count, or value/offset)
/// overwritten with an extreme value, else one of the image mutations.
fn mutate_tiff(rng: &mut Rng, b: &mut Vec<u8>) {
    let ifd = b
        .get(4..8)
        .map_or(0, |s| u32::from_le_bytes([s[0], s[1], s[2], s[3]]) as usize);
    let n = b
        .get(ifd..ifd + 2)
        .map_or(0, |s| u16::from_le_bytes([s[0], s[1]]) as usize);
    if n > 0 && rng.chance(2) {
        let e = ifd + 2 + 12 * rng.below(n);
        if e + 12 <= b.len() {
            match rng.below(3) {
                0 => {
                    let t = rng.below(20) as u16;
                    b[e + 2..e + 4].copy_from_slice(&t.to_le_bytes());
                }
                k => {
                    let at = e + 4 * k;
                    let v = INTERESTING_U32[rng.below(INTERESTING_U32.len())];
                    b[at..at + 4].copy_from_slice(&v.to_le_bytes());
                }
            }
            return;
        }
    }
    mutate_image(rng, b);
}

#[test]
fn fuzz_geotiff() {
    let seeds = geotiff_seeds();
    for (p, b) in &seeds {
        parse_geotiff(p, b).unwrap_or_else(|e| panic!("seed: {e}"));
    }
    let file = Path::new("case.tif");
    drive(
        "geotiff",
        |rng| {
            let mut b = seeds[rng.below(seeds.len())].1.clone();
            for _ in 0..1 + rng.below(3) {
                mutate_tiff(rng, &mut b);
            }
            b
        },
        |b| b.clone(),
        |b| match parse_geotiff(file, b) {
            Ok(_) => Ok(true),
            Err(e) => check_error(&e, &[file]).map(|()| false),
        },
    );
}

/// A CSV target (the reader's parser on the case's bytes).
fn fuzz_csv<T>(target: &str, parse: impl Fn(&Path, &[u8]) -> Result<T, InputError>) {
    let seeds = seeds(target, &["csv"]);
    for (p, b) in &seeds {
        parse(p, b).unwrap_or_else(|e| panic!("seed: {e}"));
    }
    let file = Path::new("case.csv");
    drive(
        target,
        |rng| text_case(rng, &seeds).1,
        |b| b.clone(),
        |b| match parse(file, b) {
            Ok(_) => Ok(true),
            Err(e) => check_error(&e, &[file]).map(|()| false),
        },
    );
}

#[test]
fn fuzz_hydrograph() {
    fuzz_csv("hydrograph", parse_hydrograph);
}

#[test]
fn fuzz_particles() {
    fuzz_csv("particles", parse_particles);
}

/// One mutation of an image: header counts, stored floats, or raw bytes.
fn mutate_image(rng: &mut Rng, b: &mut Vec<u8>) {
    match rng.below(6) {
        0 if b.len() >= 40 => {
            // One of the six header counts (bytes 16..40).
            let at = 16 + 4 * rng.below(6);
            let v = INTERESTING_U32[rng.below(INTERESTING_U32.len())];
            b[at..at + 4].copy_from_slice(&v.to_le_bytes());
        }
        1 | 2 if b.len() >= 8 => {
            // A float somewhere in the image, on an 8-byte boundary of the payload.
            let slots = (b.len() - 8) / 8;
            let at = (8 * rng.below(slots + 1)).min(b.len() - 8);
            let v = INTERESTING_F64[rng.below(INTERESTING_F64.len())];
            b[at..at + 8].copy_from_slice(&v.to_le_bytes());
        }
        3 if !b.is_empty() => {
            let i = rng.below(b.len());
            b[i] ^= 1 << rng.below(8);
        }
        4 => {
            let n = rng.below(b.len() + 1);
            b.truncate(n);
        }
        _ => {
            let at = rng.below(b.len() + 1);
            let n = 1 + rng.below(16);
            let bytes: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
            b.splice(at..at, bytes);
        }
    }
}

/// The image seeds: the scene seeds `strip.toml` (particles) and `file_mesh.toml`
/// exported in f64 and f32 by the harness's own writer, so that they always carry the
/// format version this kernel reads.
fn image_seeds() -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    for name in ["strip.toml", "file_mesh.toml"] {
        let path = corpus_dir("scene").join(name);
        let scene = Scene::load(&path).unwrap_or_else(|e| panic!("seed {name}: {e}"));
        for p in [Precision::F64, Precision::F32] {
            let b = export::image_bytes(&scene, p).unwrap_or_else(|e| panic!("{name}: {e}"));
            out.push((path.with_extension(p.name()), b));
        }
    }
    out
}

#[test]
fn fuzz_image() {
    let seeds = image_seeds();
    for (p, b) in &seeds {
        Image::parse(b).unwrap_or_else(|e| panic!("seed {}: {e:?}", p.display()));
    }
    let gen = |rng: &mut Rng| {
        let mut b = seeds[rng.below(seeds.len())].1.clone();
        for _ in 0..1 + rng.below(3) {
            mutate_image(rng, &mut b);
        }
        // Usually make the checksum right, so that parsing reaches the sections.
        if b.len() >= image::HEADER_LEN && !rng.chance(4) {
            let c = image::checksum(&b);
            b[image::HEADER_LEN - 8..image::HEADER_LEN].copy_from_slice(&c.to_le_bytes());
        }
        b
    };
    drive(
        "image",
        gen,
        |b| b.clone(),
        |b| {
            let Ok(img) = Image::parse(b) else {
                return Ok(false);
            };
            let _ = img.fluid_params::<f64>();
            let _ = img.fluid_params::<f32>();
            if img.header.has_dem() {
                let _ = img.dem_params::<f64>();
            }
            let _ = img.forcing::<f64>(0.0);
            let _ = img.forcing::<f32>(img.header.end_time);
            Ok(true)
        },
    );
}
