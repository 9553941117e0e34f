//! Hostile inputs to every reader: counts that no file could hold, integer fields at the
//! edge of their type, devices and pipes, files over the size limit, megabyte tokens.
//! Each must give one error naming its file, promptly, without a panic, and without an
//! allocation larger than the file's size justifies.
//!
//! The allocation bound is measured by a counting global allocator (this test binary
//! only): the largest single request while a reader runs must stay below
//! `max(1 MiB, 16 × input bytes)`. Tests in this binary hold [`serial`] so that one
//! test's allocations are not counted against another.

use debrisflow::error::{InputError, InputLocation};
use debrisflow::input_file::MAX_INPUT_BYTES;
use debrisflow::inputs::{read_hydrograph, read_particles};
use debrisflow::mesh_io::{gmsh, read_mesh, triangle};
use debrisflow::topo::{parse_asc, read_asc};
use std::alloc::{GlobalAlloc, Layout, System};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, MutexGuard};
use std::time::Duration;

/// The system allocator, recording the largest single request since the last reset.
struct Counting;

static LARGEST: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every call is forwarded unchanged to the system allocator; the only addition
// is an atomic maximum of the requested size.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LARGEST.fetch_max(new_size, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// Largest message accepted from a reader, characters: a quoted token is cut at 40.
const MAX_MESSAGE_CHARS: usize = 300;

/// Wall-clock bound on one hostile read, s; a correct reader refuses in microseconds.
const PROMPT_SECS: u64 = 20;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("debrisflow-limits-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("temp dir");
    d.join(name)
}

/// Runs `f` with the allocation counter reset; fails if it panics, if the largest single
/// allocation exceeds the bound for `input_len` bytes of input, or if it succeeds.
fn hostile<T: std::fmt::Debug>(
    input_len: usize,
    f: impl FnOnce() -> Result<T, InputError>,
) -> InputError {
    let bound = (16 * input_len).max(1 << 20);
    LARGEST.store(0, Ordering::Relaxed);
    let r = f();
    let largest = LARGEST.load(Ordering::Relaxed);
    assert!(
        largest <= bound,
        "largest allocation {largest} bytes > bound {bound} for {input_len} bytes of input"
    );
    let e = r.expect_err("hostile input must be an error");
    let msg = e.to_string();
    assert!(
        msg.chars().count() <= MAX_MESSAGE_CHARS,
        "message of {} chars: {}…",
        msg.chars().count(),
        msg.chars().take(200).collect::<String>()
    );
    e
}

/// Runs `f` on another thread and fails if it has not returned within [`PROMPT_SECS`].
fn promptly<T: Send + 'static>(what: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(Duration::from_secs(PROMPT_SECS))
        .unwrap_or_else(|_| panic!("{what}: no answer within {PROMPT_SECS} s"))
}

fn parse_msh(text: &str) -> InputError {
    let e = hostile(text.len(), || gmsh::parse_msh(Path::new("h.msh"), text));
    assert!(e.to_string().starts_with("h.msh:"), "{e}");
    e
}

fn parse_tri(node: &str, ele: &str, poly: Option<&str>) -> InputError {
    let len = node.len() + ele.len() + poly.map_or(0, str::len);
    hostile(len, || {
        triangle::parse_triangle(
            (Path::new("h.node"), node),
            (Path::new("h.ele"), ele),
            poly.map(|p| (Path::new("h.poly"), p)),
        )
    })
}

const NODE: &str = "3 2 0 0\n1 0 0\n2 1 0\n3 0 1\n";

/// 2^61: `Vec::with_capacity` of 8-byte items overflows the address space.
const HUGE: &str = "2305843009213693952";
/// 10^12: 8 TB of 8-byte items, an allocation the system refuses.
const TERA: &str = "1000000000000";

fn gmsh41_nodes(count: &str) -> String {
    format!(
        "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n1 {count} 1 3\n2 1 0 {count}\n1\n2\n3\n0 0 0\n1 0 0\n0 1 0\n$EndNodes\n"
    )
}

#[test]
fn gmsh_node_count_beyond_the_file_is_an_error() {
    let _s = serial();
    for count in [HUGE, TERA, "18446744073709551615"] {
        let e = parse_msh(&gmsh41_nodes(count));
        assert_eq!(e.location, InputLocation::Line(5), "{e}");
    }
    let e = parse_msh(&format!(
        "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n{TERA}\n1 0 0 0\n$EndNodes\n"
    ));
    assert_eq!(e.location, InputLocation::Line(5), "{e}");
}

#[test]
fn gmsh_element_and_entity_counts_beyond_the_file_are_errors() {
    let _s = serial();
    let head = "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n";
    // An entity with 2^61 physical tags.
    let e = parse_msh(&format!(
        "{head}$Entities\n0 1 0 0\n1 0 0 0 1 1 0 {HUGE} 5\n$EndEntities\n"
    ));
    assert_eq!(e.location, InputLocation::Line(6), "{e}");
    // An element block of 10^12 triangles.
    let e = parse_msh(&format!(
        "{head}$Nodes\n1 3 1 3\n2 1 0 3\n1\n2\n3\n0 0 0\n1 0 0\n0 1 0\n$EndNodes\n$Elements\n1 {TERA} 1 {TERA}\n2 1 2 {TERA}\n1 1 2 3\n$EndElements\n"
    ));
    assert!(matches!(e.location, InputLocation::Line(15 | 16)), "{e}");
    // A 2.2 element whose tag count overflows the field arithmetic.
    let e = parse_msh(
        "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n3\n1 0 0 0\n2 1 0 0\n3 0 1 0\n$EndNodes\n$Elements\n1\n1 2 18446744073709551615 1 2 3\n$EndElements\n",
    );
    assert_eq!(e.location, InputLocation::Line(12), "{e}");
}

#[test]
fn triangle_counts_and_numbers_at_the_edge_of_their_type_are_errors() {
    let _s = serial();
    let ele = "1 3 0\n1 1 2 3\n";
    let cases: Vec<(String, String, &str)> = vec![
        (NODE.into(), format!("{HUGE} 3 0\n1 1 2 3\n"), "h.ele:1:"),
        (NODE.into(), format!("{TERA} 3 0\n1 1 2 3\n"), "h.ele:1:"),
        (format!("{TERA} 2 0 0\n1 0 0\n"), ele.into(), "h.node:1:"),
        (
            NODE.into(),
            "1 3 18446744073709551615\n1 1 2 3\n".into(),
            "h.ele:",
        ),
        (
            "3 2 18446744073709551615 0\n1 0 0\n".into(),
            ele.into(),
            "h.node:",
        ),
        (
            NODE.into(),
            "2 3 0\n9223372036854775807 1 2 3\n1 1 2 3\n".into(),
            "h.ele:3:",
        ),
        (
            NODE.into(),
            "1 3 0\n1 -9223372036854775808 2 3\n".into(),
            "h.ele:2:",
        ),
    ];
    for (node, ele, prefix) in &cases {
        let e = parse_tri(node, ele, None);
        assert!(e.to_string().starts_with(prefix), "{e}");
    }
    for poly in [
        format!("0 2 0 0\n{TERA} 1\n1 1 2 1\n"),
        "0 2 0 0\n1 1\n1 -9223372036854775808 2 1\n".into(),
    ] {
        let e = parse_tri(NODE, ele, Some(&poly));
        assert!(e.to_string().starts_with("h.poly:"), "{e}");
    }
}

#[test]
fn esri_header_beyond_the_file_reserves_nothing() {
    let _s = serial();
    let text = "ncols 25000\nnrows 20000\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3\n";
    let e = hostile(text.len(), || parse_asc(Path::new("h.asc"), text));
    assert!(e.to_string().starts_with("h.asc:"), "{e}");
}

/// A GeoTIFF whose header claims 10^4 × 10^4 pixels in one strip (ImageWidth,
/// ImageLength and RowsPerStrip patched in a 4 × 4 file) is refused from its size, with
/// no allocation near the 800 MB it claims.
#[test]
fn geotiff_header_beyond_the_file_reserves_nothing() {
    let _s = serial();
    let g = debrisflow::topo::AscGrid::new(0.0, 0.0, 1.0, 4, 4);
    let mut b = debrisflow::geotiff::to_geotiff(&g, Default::default()).expect("tiff");
    let ifd = u32::from_le_bytes(b[4..8].try_into().unwrap()) as usize;
    let n = u16::from_le_bytes(b[ifd..ifd + 2].try_into().unwrap()) as usize;
    for k in 0..n {
        let e = ifd + 2 + 12 * k;
        let tag = u16::from_le_bytes(b[e..e + 2].try_into().unwrap());
        // ImageWidth, ImageLength and RowsPerStrip: one strip of the claimed size.
        if tag == 256 || tag == 257 || tag == 278 {
            b[e + 2..e + 4].copy_from_slice(&4u16.to_le_bytes());
            b[e + 8..e + 12].copy_from_slice(&10_000u32.to_le_bytes());
        }
    }
    let e = hostile(b.len(), || {
        debrisflow::geotiff::parse_geotiff(Path::new("h.tif"), &b)
    });
    assert!(e.to_string().starts_with("h.tif:"), "{e}");
    assert!(e.to_string().contains("can hold"), "{e}");
}

#[test]
fn devices_and_pipes_are_refused_promptly() {
    let _s = serial();
    let zero = Path::new("/dev/zero");
    let fifo = tmp("pipe.csv");
    let _ = std::fs::remove_file(&fifo);
    let made = std::process::Command::new("mkfifo").arg(&fifo).status();
    assert!(made.is_ok_and(|s| s.success()), "mkfifo failed");
    let mut links = Vec::new();
    for name in ["zero.msh", "zero.node", "pipe.msh"] {
        let l = tmp(name);
        let _ = std::fs::remove_file(&l);
        let target = if name.starts_with("pipe") {
            &fifo
        } else {
            zero
        };
        std::os::unix::fs::symlink(target, &l).expect("symlink");
        links.push(l);
    }
    let mut errors: Vec<(PathBuf, Result<(), InputError>)> = Vec::new();
    for p in [zero.to_path_buf(), fifo.clone()] {
        let q = p.clone();
        errors.push((p.clone(), promptly("asc", move || read_asc(&q).map(|_| ()))));
        let q = p.clone();
        errors.push((
            p.clone(),
            promptly("geotiff", move || {
                debrisflow::geotiff::read_geotiff(&q).map(|_| ())
            }),
        ));
        let q = p.clone();
        errors.push((
            p.clone(),
            promptly("outline", move || {
                debrisflow::mesh_io::outline::read_outline(&q, "wall").map(|_| ())
            }),
        ));
        let q = p.clone();
        errors.push((
            p.clone(),
            promptly("hydrograph", move || read_hydrograph(&q).map(|_| ())),
        ));
        let q = p.clone();
        errors.push((
            p.clone(),
            promptly("particles", move || read_particles(&q).map(|_| ())),
        ));
        let q = p.clone();
        errors.push((
            p.clone(),
            promptly("scene", move || {
                debrisflow::scene::Scene::load(&q).map(|_| ())
            }),
        ));
    }
    for l in &links {
        let q = l.clone();
        errors.push((
            l.clone(),
            promptly("mesh", move || read_mesh(&q).map(|_| ())),
        ));
    }
    for (file, r) in errors {
        let e = r.expect_err("a device or pipe must be refused");
        assert_eq!(e.file, file, "{e}");
        assert!(e.to_string().contains("not a regular file"), "{e}");
    }
}

#[test]
fn files_over_the_size_limit_are_refused_from_their_size() {
    let _s = serial();
    let big = tmp("big.msh");
    let f = std::fs::File::create(&big).expect("create");
    // Sparse: no disk is used.
    f.set_len(MAX_INPUT_BYTES + 1).expect("set_len");
    drop(f);
    let q = big.clone();
    let e = promptly("big mesh", move || hostile(0, || read_mesh(&q)).to_string());
    assert!(e.contains("big.msh") && e.contains("limit"), "{e}");
    let _ = std::fs::remove_file(&big);
}

#[test]
fn long_tokens_are_cut_in_messages() {
    let _s = serial();
    let tok = "x".repeat(1 << 20);
    let msh = format!("$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n{tok} 3 1 3\n");
    let e = parse_msh(&msh);
    assert!(e.to_string().contains("xxxx…"), "{e}");
    let e = parse_tri(&format!("{tok} 2 0 0\n"), "1 3 0\n1 1 2 3\n", None);
    assert!(e.to_string().starts_with("h.node:1:"), "{e}");
    let asc = format!("ncols {tok}\nnrows 1\n");
    let e = hostile(asc.len(), || parse_asc(Path::new("h.asc"), &asc));
    assert!(e.to_string().starts_with("h.asc:1:"), "{e}");
    let p = tmp("long.csv");
    std::fs::write(&p, format!("t,Q\n0,{tok}\n")).expect("write");
    let e = hostile(tok.len(), || read_hydrograph(&p));
    assert_eq!(e.location, InputLocation::Line(2), "{e}");
    std::fs::write(&p, format!("x,y,d\n0,0,{tok}\n")).expect("write");
    let e = hostile(tok.len(), || read_particles(&p));
    assert_eq!(e.location, InputLocation::Line(2), "{e}");
}

#[test]
fn errors_quote_a_token_not_a_line() {
    let _s = serial();
    let secret = "secret-second-token";
    let e = parse_msh(&format!("root:x:0:0:root:/root:/bin/bash {secret}\n"));
    assert!(!e.to_string().contains(secret), "{e}");
    let p = tmp("header.csv");
    std::fs::write(&p, format!("user,{secret}\nalice,bob\n")).expect("write");
    for e in [
        read_hydrograph(&p).expect_err("bad header"),
        read_particles(&p).expect_err("bad header"),
    ] {
        assert!(!e.to_string().contains(secret), "{e}");
        assert_eq!(e.location, InputLocation::Line(1), "{e}");
    }
}
