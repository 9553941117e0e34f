//! Raster, hydrograph and particle readers; CSV float round trip; golden comparison.

use debrisflow::error::InputLocation;
use debrisflow::golden::{self, Tolerance};
use debrisflow::inputs::{read_hydrograph, read_particles};
use debrisflow::mesh_io::generate::{self, SideTags, StripParams};
use debrisflow::output::csvfmt::{fmt_f32, fmt_f64, Cell, CsvTable};
use debrisflow::topo::{parse_asc, read_asc, Topography};
use std::path::{Path, PathBuf};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/io")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("debrisflow-io-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

#[test]
fn asc_corner_and_center_bilinear() {
    let g = read_asc(&fixtures().join("tiny.asc")).unwrap();
    // Centres at x = 0.5, 1.5, 2.5 and y = 0.5 (south row 0 1 2), 1.5 (north row 10 11 12).
    assert_eq!(g.sample(0.5, 0.5).unwrap(), 0.0);
    assert_eq!(g.sample(2.5, 1.5).unwrap(), 12.0);
    assert_eq!(g.sample(1.0, 1.0).unwrap(), 5.5);
    // Edge half-cells clamp to the edge value; beyond is an error.
    assert_eq!(g.sample(0.0, 0.0).unwrap(), 0.0);
    assert!(g.sample(3.01, 1.0).unwrap_err().contains("outside"));
    let c = parse_asc(
        Path::new("c.asc"),
        "NCOLS 3\nNROWS 2\nXLLCENTER 0.5\nYLLCENTER 0.5\nCELLSIZE 1\n10 11 12\n0 1 2\n",
    )
    .unwrap();
    assert_eq!(c.x_center, g.x_center);
    assert_eq!(c.data, g.data);
    // Write and read back, bit for bit.
    let back = parse_asc(Path::new("w.asc"), &g.to_asc()).unwrap();
    assert_eq!(back.data, g.data);
    assert_eq!(back.x_center, g.x_center);
}

#[test]
fn asc_errors_and_nodata() {
    let bad = [
        (
            "ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3\n4 5\n",
            7,
            "truncated",
        ),
        (
            "ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3\n4 5 6 7\n",
            7,
            "more values",
        ),
        (
            "ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 NaN\n4 5 6\n",
            6,
            "finite",
        ),
        (
            "ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\n1 2 3\n4 5 6\n",
            4,
            "cellsize",
        ),
        ("ncols 3\nnrows x\n", 2, "positive integer"),
        ("ncols 3\nfoo 2\n", 2, "unknown header key"),
    ];
    for (text, line, needle) in bad {
        let e = parse_asc(Path::new("bad.asc"), text).expect_err(needle);
        assert_eq!(e.location, InputLocation::Line(line), "{e}");
        assert!(
            e.to_string().starts_with("bad.asc:") && e.to_string().contains(needle),
            "{e}"
        );
    }
    let g = parse_asc(
        Path::new("nd.asc"),
        "ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\nnodata_value -1\n-1 1\n1 1\n",
    )
    .unwrap();
    assert!(g.sample(0.5, 1.5).unwrap_err().contains("NODATA"));
    assert_eq!(g.sample(1.5, 0.5).unwrap(), 1.0);
    // Applying to a mesh that reaches the NODATA cell names the raster and the node.
    let mut m = generate::strip(&StripParams {
        x0: 0.0,
        y0: 0.0,
        lx: 2.0,
        ly: 2.0,
        nx: 2,
        ny: 2,
        tags: SideTags::default(),
    })
    .unwrap();
    let e = Topography::Grid(g).apply(&mut m).unwrap_err().to_string();
    assert!(
        e.starts_with("nd.asc: mesh node") && e.contains("NODATA"),
        "{e}"
    );
}

#[test]
fn analytic_topographies() {
    let t = 9.54f64.to_radians().tan();
    let p = Topography::PiecewiseX {
        x: vec![0.0, 1.9, 2.65],
        fall: vec![t, 0.0],
        z_end: 0.0,
    };
    p.validate(Path::new("s.toml"), "topography").unwrap();
    assert!((p.analytic(0.0, 0.0).unwrap() - 1.9 * t).abs() < 1e-15);
    assert!((p.analytic(1.0, 5.0).unwrap() - 0.9 * t).abs() < 1e-15);
    assert_eq!(p.analytic(2.0, 0.0).unwrap(), 0.0);
    assert_eq!(p.analytic(3.0, 0.0).unwrap(), 0.0);
    assert!((p.analytic(-1.0, 0.0).unwrap() - 2.9 * t).abs() < 1e-15);
    let q = Topography::Plane {
        z0: 1.0,
        dzdx: -0.5,
        dzdy: 0.25,
    };
    assert_eq!(q.analytic(2.0, 4.0).unwrap(), 1.0);
    let bad = Topography::PiecewiseX {
        x: vec![0.0, 0.0],
        fall: vec![0.1],
        z_end: 0.0,
    };
    let e = bad
        .validate(Path::new("s.toml"), "topography")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("s.toml: key `topography`") && e.contains("increasing"),
        "{e}"
    );
}

#[test]
fn hydrograph_reader() {
    let h = read_hydrograph(&fixtures().join("hydrograph.csv")).unwrap();
    assert_eq!(h.t.len(), 4);
    assert_eq!(h.discharge(7920.0), 500.0);
    assert_eq!(h.discharge(1800.0), 50.0);
    assert_eq!(h.discharge(1e9), 0.0);
    let v = 0.5 * 100.0 * 3600.0 + 0.5 * 600.0 * 4320.0 + 0.5 * 500.0 * 13680.0;
    assert!((h.volume() - v).abs() < 1e-6);
    assert!((h.sediment_volume() - 0.3 * v).abs() < 1e-6);
    let cases = [
        ("t,Q\n0,1\n0,2\n", 3, "increase"),
        ("t,Q\n0,1\n1,-2\n", 3, ">= 0"),
        ("t,Q\n0,1\n1,NaN\n", 3, "finite"),
        ("t,Q,Cv\n0,1,1.5\n", 2, "[0, 1)"),
        ("t,Q\n0,1\n1\n", 3, "expected 2 fields"),
        ("time,Q\n0,1\n", 1, "header"),
        ("t,Q\n0,abc\n", 2, "expected a number"),
    ];
    for (i, (text, line, needle)) in cases.iter().enumerate() {
        let p = tmp(&format!("h{i}.csv"));
        std::fs::write(&p, text).unwrap();
        let e = read_hydrograph(&p).expect_err(needle);
        assert_eq!(e.location, InputLocation::Line(*line), "{e}");
        assert!(e.to_string().contains(needle), "{e}");
    }
    let e = read_hydrograph(Path::new("/nonexistent/h.csv")).unwrap_err();
    assert!(e.to_string().starts_with("/nonexistent/h.csv"), "{e}");
    let p = tmp("empty.csv");
    std::fs::write(&p, "t,Q\n").unwrap();
    assert!(read_hydrograph(&p)
        .unwrap_err()
        .to_string()
        .contains("no data rows"));
}

#[test]
fn particle_reader() {
    let ps = read_particles(&fixtures().join("particles.csv")).unwrap();
    assert_eq!(ps.len(), 2);
    assert_eq!(ps[1].id, 2);
    assert_eq!(ps[1].d, 0.025);
    assert_eq!(ps[0].density, Some(2500.0));
    assert_eq!(ps[0].z, None);
    let cases = [
        ("x,y\n0,0\n", 1, "missing column `d`"),
        ("x,y,d,colour\n0,0,1,red\n", 1, "unknown column `colour`"),
        ("x,y,d\n0,0,0\n", 2, "diameter > 0"),
        ("x,y,d\n0,inf,1\n", 2, "finite"),
        ("id,x,y,d\n1,0,0,1\n1,1,1,1\n", 3, "appears twice"),
        ("x,y,d,density\n0,0,1,-5\n", 2, "density"),
    ];
    for (i, (text, line, needle)) in cases.iter().enumerate() {
        let p = tmp(&format!("p{i}.csv"));
        std::fs::write(&p, text).unwrap();
        let e = read_particles(&p).expect_err(needle);
        assert_eq!(e.location, InputLocation::Line(*line), "{e}");
        assert!(e.to_string().contains(needle), "{e}");
    }
}

#[test]
fn csv_floats_round_trip_bit_exactly() {
    // A deterministic sweep over bit patterns plus awkward values.
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut vals = vec![
        0.1,
        1.0 / 3.0,
        1e-300,
        5e-324,
        f64::MAX,
        -2.5e17,
        123456789.0,
        f64::MIN_POSITIVE,
    ];
    for _ in 0..2000 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let v = f64::from_bits(x);
        if v.is_finite() {
            vals.push(v);
        }
    }
    for v in vals {
        let s = fmt_f64(v);
        assert_eq!(s.parse::<f64>().unwrap().to_bits(), v.to_bits(), "{s}");
        let f = v as f32;
        if f.is_finite() && f != 0.0 {
            let s = fmt_f32(f);
            assert_eq!(s.parse::<f32>().unwrap().to_bits(), f.to_bits(), "{s}");
        }
    }
    assert_eq!(fmt_f64(-0.0), "0.0");
    assert_eq!(fmt_f32(0.1), "0.1");
    let mut t = CsvTable::new(&["id", "name", "h"]);
    t.push(vec![Cell::Int(1), "a,b".into(), 0.1f64.into()]);
    assert_eq!(t.to_csv(), "id,name,h\n1,\"a,b\",0.1\n");
}

#[test]
fn golden_exact_and_tolerant() {
    let g = tmp("g.csv");
    let a = tmp("a.csv");
    std::fs::write(
        &g,
        "id,state,h\n1,moving,0.1\n2,deposited,0.30000000000000004\n",
    )
    .unwrap();
    std::fs::write(&a, "id,state,h\n1,moving,0.1\n2,deposited,0.3\n").unwrap();
    let m = golden::compare_csv(&g, &a, Tolerance::EXACT, 0).unwrap();
    assert_eq!(m.len(), 1);
    let s = m[0].to_string();
    assert!(
        s.contains("a.csv:3: row 2, column `h`: expected 0.30000000000000004, found 0.3"),
        "{s}"
    );
    assert!(s.contains("difference -5.55"), "{s}");
    assert!(golden::compare_csv(
        &g,
        &a,
        Tolerance {
            rtol: 1e-12,
            atol: 0.0
        },
        0
    )
    .unwrap()
    .is_empty());
    // Text cells must match; headers must match; row counts must match.
    std::fs::write(
        &a,
        "id,state,h\n1,exited,0.1\n2,deposited,0.30000000000000004\n",
    )
    .unwrap();
    let m = golden::compare_csv(
        &g,
        &a,
        Tolerance {
            rtol: 1.0,
            atol: 1.0,
        },
        0,
    )
    .unwrap();
    assert_eq!(m[0].column.as_deref(), Some("state"));
    std::fs::write(&a, "id,state,H\n").unwrap();
    assert!(golden::compare_csv(&g, &a, Tolerance::EXACT, 0).unwrap()[0]
        .to_string()
        .contains("header"));
    std::fs::write(&a, "id,state,h\n1,moving,0.1\n").unwrap();
    assert!(golden::compare_csv(&g, &a, Tolerance::EXACT, 0).unwrap()[0]
        .to_string()
        .contains("2 rows"));
    // Directories: bless, compare clean, then a missing file.
    let out = tmp("out");
    let gold = tmp("gold");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("nodes.csv"), "id,h\n0,1.5\n").unwrap();
    golden::bless(&out, &gold).unwrap();
    assert!(golden::compare_dirs(&gold, &out, Tolerance::EXACT, 0)
        .unwrap()
        .is_empty());
    std::fs::remove_file(out.join("nodes.csv")).unwrap();
    let m = golden::compare_dirs(&gold, &out, Tolerance::EXACT, 0).unwrap();
    assert_eq!(m.len(), 1);
    assert!(m[0].to_string().contains("nodes.csv"));
}

#[test]
fn particle_ids_beyond_the_limit_are_rejected() {
    let p = tmp("id_max.csv");
    std::fs::write(&p, "id,x,y,d\n18446744073709551615,0,0,1\n").unwrap();
    let e = read_particles(&p).expect_err("u64::MAX id");
    assert_eq!(e.location, InputLocation::Line(2), "{e}");
    assert!(e.to_string().contains("9007199254740991"), "{e}");
    // The largest id allowed leaves room for the ids the scene numbers after it.
    std::fs::write(&p, "id,x,y,d\n9007199254740991,0,0,1\n").unwrap();
    assert_eq!(read_particles(&p).unwrap()[0].id, 9007199254740991);
}

#[test]
fn scene_with_the_largest_particle_id_does_not_wrap() {
    let dir = tmp("idscene");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(fixtures().join("strip.msh"), dir.join("strip.msh")).unwrap();
    std::fs::write(
        dir.join("p.csv"),
        "id,x,y,d\n18446744073709551615,1,0,0.01\n",
    )
    .unwrap();
    let scene = std::fs::read_to_string(fixtures().join("strip_file.toml")).unwrap()
        + "\n[particles]\ndensity = 2500.0\nfile = \"p.csv\"\nlist = [{ x = 1.5, y = 0.0, d = 0.01 }]\n\n[dem]\nstiffness = 1.0e6\nrestitution = 0.5\nfriction = 0.4\n";
    let sp = dir.join("scene.toml");
    std::fs::write(&sp, scene).unwrap();
    let r = std::panic::catch_unwind(|| debrisflow::scene::Scene::load(&sp));
    let e = r.expect("no panic").expect_err("id beyond the limit");
    assert_eq!(e.file, dir.join("p.csv"), "{e}");
}
