//! From a terrain raster and an outline to a mesh and hazard GeoTIFFs: the mesher
//! (area, angles, tags, read-back and a short run) and GeoTIFF (round trip, hostile
//! files, compressed files, and GDAL's `gdalinfo`, installed when missing).

use debrisflow::geotiff::{parse_geotiff, to_geotiff, Crs};
use debrisflow::mesh_io::mesher::{mesh_outline, MesherParams, SizeField};
use debrisflow::mesh_io::outline::{parse_outline, Outline};
use debrisflow::mesh_io::{gmsh, HostMesh};
use debrisflow::topo::{parse_asc, AscGrid};
use std::path::{Path, PathBuf};

#[allow(dead_code)]
#[path = "support/provision.rs"]
mod provision;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("debrisflow-terrain-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("temp dir");
    d.join(name)
}

/// A 60 × 50 raster of 2 m cells from (−10, −10): a plane falling along x with a bump.
fn raster() -> AscGrid {
    let mut g = AscGrid::new(-10.0, -10.0, 2.0, 60, 50);
    for j in 0..g.nrows {
        for i in 0..g.ncols {
            let (x, y) = g.center(i, j);
            g.set(
                i,
                j,
                5.0 - 0.05 * x
                    + 2.0 * libm::exp(-((x - 50.0).powi(2) + (y - 40.0).powi(2)) / 200.0),
            );
        }
    }
    g
}

/// A 100 m × 80 m rectangle with inflow on the west, outflow on the east, walls north and
/// south, and a 20 m × 10 m building.
const OUTLINE_CSV: &str = "x,y,tag\n0,0,wall\n100,0,outflow\n100,80,wall\n0,80,inflow\nhole\n30,30\n50,30\n50,40\n30,40\n";

fn outline() -> Outline {
    parse_outline(Path::new("o.csv"), OUTLINE_CSV, "wall").expect("outline")
}

fn mesh(size: SizeField) -> HostMesh {
    let p = MesherParams {
        size,
        min_angle_deg: 30.0,
    };
    mesh_outline(&outline(), &raster(), &p).expect("mesh").0
}

/// Norm: |mesh area − (8000 − 200) m²| / 7800 m² ≤ 1e-9; min interior angle ≥ 25°;
/// every node's z equals the raster's bilinear value at it (bitwise).
#[test]
fn polygon_with_hole_area_angle_and_z() {
    let o = outline();
    assert_eq!(o.area(), 7800.0);
    let g = raster();
    for size in [
        SizeField::constant(5.0),
        SizeField {
            slope_ref: Some(0.06),
            curvature_ref: Some(0.002),
            min_size: 1.0,
            ..SizeField::constant(8.0)
        },
    ] {
        let m = mesh(size);
        let q = m.quality();
        let rel = (q.area - 7800.0).abs() / 7800.0;
        println!(
            "{} nodes, {} triangles, min angle {:.3} deg, area rel. error {rel:.2e}",
            m.node_count(),
            m.triangles.len(),
            q.min_angle_deg
        );
        assert!(rel <= 1e-9, "area {} vs 7800 (rel {rel:e})", q.area);
        assert!(q.min_angle_deg >= 25.0, "min angle {}", q.min_angle_deg);
        assert!(q.max_edge <= 8.0 * 1.5, "max edge {}", q.max_edge);
        for i in 0..m.node_count() {
            assert_eq!(
                m.z[i].to_bits(),
                g.sample(m.x[i], m.y[i]).unwrap().to_bits()
            );
        }
        // No node inside the building.
        assert!((0..m.node_count())
            .all(|i| !(m.x[i] > 30.0 && m.x[i] < 50.0 && m.y[i] > 30.0 && m.y[i] < 40.0)));
    }
}

/// Finer where steeper: with a slope rule the mean edge is smaller than without.
#[test]
fn slope_rule_refines() {
    let plain = mesh(SizeField::constant(8.0)).quality().mean_edge;
    let fine = mesh(SizeField {
        slope_ref: Some(0.03),
        min_size: 1.0,
        ..SizeField::constant(8.0)
    })
    .quality()
    .mean_edge;
    assert!(fine < 0.8 * plain, "mean edge {fine} vs {plain}");
}

/// Each tag lands on its segments: inflow edges on x = 0, outflow on x = 100, walls on
/// y = 0, y = 80 or the building; every segment's length is covered exactly (1e-9 m).
#[test]
fn boundary_tags_on_their_segments() {
    let m = mesh(SizeField::constant(5.0));
    let mut len: std::collections::BTreeMap<String, f64> = Default::default();
    for &(a, b, t) in &m.boundary {
        let name = m.tag_names[&t].clone();
        let (xa, ya, xb, yb) = (
            m.x[a as usize],
            m.y[a as usize],
            m.x[b as usize],
            m.y[b as usize],
        );
        let on = |f: &dyn Fn(f64, f64) -> bool| f(xa, ya) && f(xb, yb);
        let ok = match name.as_str() {
            "inflow" => on(&|x, _| x == 0.0),
            "outflow" => on(&|x, _| x == 100.0),
            "wall" => {
                on(&|_, y| y == 0.0 || y == 80.0)
                    || on(&|x, y| (30.0..=50.0).contains(&x) && (30.0..=40.0).contains(&y))
            }
            _ => false,
        };
        assert!(ok, "{name} edge ({xa}, {ya}) – ({xb}, {yb})");
        *len.entry(name).or_default() += libm::hypot(xb - xa, yb - ya);
    }
    assert!((len["inflow"] - 80.0).abs() < 1e-9, "{len:?}");
    assert!((len["outflow"] - 80.0).abs() < 1e-9, "{len:?}");
    assert!((len["wall"] - 260.0).abs() < 1e-9, "{len:?}");
}

/// GeoJSON with per-segment tags, a hole tag and a breakline: the breakline's segment
/// is made of mesh edges (its interior vertices are nodes) and is no boundary.
#[test]
fn geojson_tags_and_breakline() {
    let text = r#"{"type": "FeatureCollection", "features": [
      {"type": "Feature", "properties": {"segment_tags": ["wall", "outflow", "wall", "inflow"], "hole_tag": "building"},
       "geometry": {"type": "Polygon", "coordinates": [[[0,0],[100,0],[100,80],[0,80],[0,0]],
                                                      [[30,30],[30,40],[50,40],[50,30],[30,30]]]}},
      {"type": "Feature", "properties": {}, "geometry": {"type": "LineString", "coordinates": [[10,60],[90,60]]}}
    ]}"#;
    let o = parse_outline(Path::new("o.geojson"), text, "wall").expect("geojson");
    assert_eq!(o.breaklines.len(), 1);
    let p = MesherParams {
        size: SizeField::constant(6.0),
        min_angle_deg: 30.0,
    };
    let (m, _) = mesh_outline(&o, &raster(), &p).expect("mesh");
    let q = m.quality();
    assert!((q.area - 7800.0).abs() / 7800.0 <= 1e-9, "area {}", q.area);
    assert!(q.min_angle_deg >= 25.0, "{}", q.min_angle_deg);
    let names: Vec<&str> = m.tag_names.values().map(String::as_str).collect();
    assert_eq!(names, ["wall", "outflow", "inflow", "building"]);
    // The breakline is covered by triangle edges: the edges on y = 60 between x = 10
    // and 90 add up to 80 m.
    let mut on_line = 0.0;
    let mut seen = std::collections::BTreeSet::new();
    for t in &m.triangles {
        for k in 0..3 {
            let (a, b) = (t[k] as usize, t[(k + 1) % 3] as usize);
            let within = |i: usize| m.y[i] == 60.0 && (10.0..=90.0).contains(&m.x[i]);
            if within(a) && within(b) && seen.insert((a.min(b), a.max(b))) {
                on_line += (m.x[b] - m.x[a]).abs();
            }
        }
    }
    assert!(
        (on_line - 80.0).abs() < 1e-9,
        "breakline covered by {on_line} m of edges"
    );
    assert!(m
        .boundary
        .iter()
        .all(|&(a, b, _)| !(m.y[a as usize] == 60.0 && m.y[b as usize] == 60.0)));
}

/// The Gmsh 4.1 file reads back through the scene's reader as the same mesh, and a
/// scene on it with a GeoTIFF terrain runs; its hazard grids come as .asc and .tif with
/// the same values and georeferencing (bitwise).
#[test]
fn mesh_file_reads_back_and_runs() {
    let m = mesh(SizeField::constant(6.0));
    let msh = tmp("domain.msh");
    std::fs::write(&msh, gmsh::write_msh41(&m)).unwrap();
    let back = gmsh::read_msh(&msh).expect("read back");
    assert_eq!(back.x, m.x);
    assert_eq!(back.y, m.y);
    assert_eq!(back.z, m.z);
    assert_eq!(back.triangles, m.triangles);
    assert_eq!(back.tag_names, m.tag_names);
    let mut be = back.boundary.clone();
    let mut me = m.boundary.clone();
    be.sort_unstable();
    me.sort_unstable();
    assert_eq!(be, me);

    let dem = tmp("dem.tif");
    std::fs::write(&dem, to_geotiff(&raster(), Crs::default()).unwrap()).unwrap();
    let scene = tmp("scene.toml");
    std::fs::write(
        &scene,
        r#"name = "terrain_test"
[mesh]
file = "domain.msh"
[topography]
kind = "geotiff"
file = "dem.tif"
[fluid]
rheology = "manning"
density = 1000.0
manning_n = 0.03
h_min = 1e-4
[[initial.region]]
polygon = [[0.0, 0.0], [20.0, 0.0], [20.0, 80.0], [0.0, 80.0]]
depth = 1.0
[[boundary]]
tag = "outflow"
kind = "outflow"
[run]
end_time = 2.0
output_interval = 1.0
[output]
vtk = false
png = false
raster_cell = 2.0
epsg = 32619
"#,
    )
    .unwrap();
    let sc = debrisflow::scene::Scene::load(&scene).expect("scene");
    assert_eq!(
        sc.mesh.z, m.z,
        "the scene's GeoTIFF terrain gives the mesh's z"
    );
    let out = tmp("run");
    let opt = debrisflow::run::RunOptions {
        out: out.clone(),
        precision: None,
        until: None,
        quiet: true,
    };
    let stop = std::sync::atomic::AtomicBool::new(false);
    let s = debrisflow::run::run(&sc, &opt, &stop).expect("run");
    assert!(s.complete && s.steps > 0);
    for stem in ["max_depth", "max_speed", "arrival_time"] {
        let a = parse_asc(
            Path::new("a"),
            &std::fs::read_to_string(out.join(format!("{stem}.asc"))).unwrap(),
        )
        .unwrap();
        let (t, crs) = parse_geotiff(
            Path::new("t"),
            &std::fs::read(out.join(format!("{stem}.tif"))).unwrap(),
        )
        .unwrap();
        assert_eq!(crs.epsg, Some(32619));
        assert_same_grid(&a, &t);
    }
}

fn assert_same_grid(a: &AscGrid, b: &AscGrid) {
    assert_eq!((a.ncols, a.nrows), (b.ncols, b.nrows));
    assert_eq!(a.cellsize.to_bits(), b.cellsize.to_bits());
    assert_eq!(a.nodata.to_bits(), b.nodata.to_bits());
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.data), bits(&b.data));
    // The ESRI corner and the GeoTIFF's, each as its reader computes it.
    assert_eq!(
        (a.x_center - 0.5 * a.cellsize).to_bits(),
        (b.x_center - 0.5 * b.cellsize).to_bits()
    );
}

/// A grid with awkward georeferencing (UTM-size coordinates, a 0.3 m cell) and values
/// (NODATA, subnormals, −0.0) round-trips through GeoTIFF bit for bit: every field.
#[test]
fn geotiff_round_trip_bit_for_bit() {
    let mut g = AscGrid::new(500_000.123_456_789, 1_170_000.987_654_321, 0.3, 7, 5);
    g.nodata = -3.5e38;
    for (k, v) in g.data.iter_mut().enumerate() {
        *v = match k % 5 {
            0 => -3.5e38,
            1 => f64::MIN_POSITIVE / 3.0,
            2 => -0.0,
            _ => (k as f64).sqrt() * 1e3 + 1.0 / 3.0,
        };
    }
    let bytes = to_geotiff(&g, Crs { epsg: Some(32619) }).unwrap();
    let (back, crs) = parse_geotiff(Path::new("r.tif"), &bytes).unwrap();
    assert_eq!(crs.epsg, Some(32619));
    assert_eq!((back.ncols, back.nrows), (g.ncols, g.nrows));
    for (a, b) in [
        (back.x_center, g.x_center),
        (back.y_center, g.y_center),
        (back.cellsize, g.cellsize),
        (back.nodata, g.nodata),
    ] {
        assert_eq!(a.to_bits(), b.to_bits(), "{a} vs {b}");
    }
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&back.data), bits(&g.data));
    // Written again: the same bytes.
    assert_eq!(to_geotiff(&back, crs).unwrap(), bytes);
}

/// A GeoTIFF as GDAL would write a DEM: f32 samples, tie point at the upper-left
/// corner (raster point 0, 0), deflate or LZW, GDAL_NODATA in decimal, a rows-per-strip
/// of 3. Read: corner → centres, the no-data cells equal to the f64 no-data.
#[test]
fn geotiff_compressed_f32_from_corner_tiepoint() {
    use tiff::encoder::{colortype, Compression, DeflateLevel, TiffEncoder};
    use tiff::tags::Tag;
    for c in [
        Compression::Deflate(DeflateLevel::Balanced),
        Compression::Lzw,
    ] {
        let mut buf = std::io::Cursor::new(Vec::new());
        {
            let mut enc = TiffEncoder::new(&mut buf).unwrap().with_compression(c);
            let mut img = enc.new_image::<colortype::Gray32Float>(4, 6).unwrap();
            img.rows_per_strip(3).unwrap();
            let d = img.encoder();
            d.write_tag(Tag::Unknown(33550), &[10.0f64, 10.0, 0.0][..])
                .unwrap();
            d.write_tag(
                Tag::Unknown(33922),
                &[0.0f64, 0.0, 0.0, 1000.0, 2060.0, 0.0][..],
            )
            .unwrap();
            d.write_tag(Tag::Unknown(34735), &[1u16, 1, 0, 1, 1024, 0, 1, 1][..])
                .unwrap();
            d.write_tag(Tag::Unknown(42113), "-3.40282346638529e+38")
                .unwrap();
            let mut data: Vec<f32> = (0..24).map(|k| k as f32 * 0.5).collect();
            data[5] = -f32::MAX;
            img.write_data(&data).unwrap();
        }
        let (g, _) = parse_geotiff(Path::new("c.tif"), buf.get_ref()).expect("compressed");
        assert_eq!((g.ncols, g.nrows), (4, 6));
        assert_eq!((g.x_center, g.y_center, g.cellsize), (1005.0, 2005.0, 10.0));
        assert_eq!(g.data[5], g.nodata);
        assert_eq!(g.data[6], 3.0);
        // Row 0 of the file is the north row: the value at its first cell centre.
        assert_eq!(g.sample(1005.0, 2055.0).unwrap(), 0.0);
    }
}

/// Hostile files give an input error naming the file, never a panic: every truncation
/// of a valid file, a header claiming 2^31 × 2^31 pixels (the strip table then
/// disagrees with it), garbage, missing tags.
#[test]
fn geotiff_hostile_files_are_input_errors() {
    let g = raster();
    let bytes = to_geotiff(&g, Crs::default()).unwrap();
    let p = Path::new("bad.tif");
    let mut cut = 0;
    while cut < bytes.len() {
        let e = parse_geotiff(p, &bytes[..cut]).expect_err("truncated");
        assert!(e.to_string().starts_with("bad.tif"), "{e}");
        cut += 1 + cut / 7;
    }
    // Claimed dimensions: ImageWidth (256) and ImageLength (257) patched to 2^31.
    let mut big = bytes.clone();
    patch_tag(&mut big, 256, 1 << 31);
    patch_tag(&mut big, 257, 1 << 31);
    let e = parse_geotiff(p, &big).expect_err("huge");
    assert!(e.to_string().starts_with("bad.tif"), "{e}");
    let e = parse_geotiff(p, b"II*\0garbage").expect_err("garbage");
    assert!(e.to_string().starts_with("bad.tif"), "{e}");
    let e = parse_geotiff(p, b"not a tiff").expect_err("text");
    assert!(e.to_string().contains("not a TIFF"), "{e}");
    // A plain TIFF without georeferencing.
    let mut buf = std::io::Cursor::new(Vec::new());
    tiff::encoder::TiffEncoder::new(&mut buf)
        .unwrap()
        .write_image::<tiff::encoder::colortype::Gray32Float>(2, 2, &[0.0f32; 4])
        .unwrap();
    let e = parse_geotiff(p, buf.get_ref()).expect_err("no georeferencing");
    assert!(e.to_string().contains("not georeferenced"), "{e}");
}

/// Sets the value of a LONG or SHORT tag of the first IFD of a little-endian TIFF.
fn patch_tag(b: &mut [u8], tag: u16, value: u32) {
    let ifd = u32::from_le_bytes(b[4..8].try_into().unwrap()) as usize;
    let n = u16::from_le_bytes(b[ifd..ifd + 2].try_into().unwrap()) as usize;
    for k in 0..n {
        let e = ifd + 2 + 12 * k;
        if u16::from_le_bytes(b[e..e + 2].try_into().unwrap()) == tag {
            b[e + 2..e + 4].copy_from_slice(&4u16.to_le_bytes());
            b[e + 8..e + 12].copy_from_slice(&value.to_le_bytes());
        }
    }
}

/// `gdalinfo` (Debian gdal-bin) reads a written GeoTIFF's size, extent and pixel size,
/// and `gdallocationinfo` a value, exactly. GDAL is installed first when missing
/// (`support/provision.rs`, as the parity test installs qemu).
#[test]
fn gdal_reads_written_geotiff() {
    provision::gdal(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/provision"));
    let mut g = AscGrid::new(500_000.0, 1_170_000.0, 2.5, 8, 4);
    for (k, v) in g.data.iter_mut().enumerate() {
        *v = k as f64 + 0.25;
    }
    g.data[0] = g.nodata;
    let f = tmp("gdal.tif");
    std::fs::write(&f, to_geotiff(&g, Crs { epsg: Some(32619) }).unwrap()).unwrap();
    let out = std::process::Command::new("gdalinfo")
        .arg("-json")
        .arg(&f)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["size"], serde_json::json!([8, 4]));
    assert_eq!(
        j["geoTransform"],
        serde_json::json!([500_000.0, 2.5, 0.0, 1_170_010.0, 0.0, -2.5])
    );
    let corner = &j["cornerCoordinates"];
    assert_eq!(
        corner["lowerLeft"],
        serde_json::json!([500_000.0, 1_170_000.0])
    );
    assert_eq!(
        corner["upperRight"],
        serde_json::json!([500_020.0, 1_170_010.0])
    );
    let band = &j["bands"][0];
    assert_eq!(band["type"], "Float64");
    assert_eq!(band["noDataValue"], serde_json::json!(-9999.0));
    assert!(j["coordinateSystem"]["wkt"]
        .as_str()
        .is_some_and(|w| w.contains("UTM zone 19N")));
    // Pixel (column 3, row 2 from the north) holds 2 × 8 + 3 + 0.25.
    let v = std::process::Command::new("gdallocationinfo")
        .args(["-valonly"])
        .arg(&f)
        .args(["3", "2"])
        .output()
        .unwrap();
    assert_eq!(String::from_utf8_lossy(&v.stdout).trim(), "19.25");
}

/// Scene keys: `kind = "geotiff"` needs `file`, reads only GeoTIFFs (an ESRI grid given
/// to it is an error naming the file), and `[output] epsg` is a projected CRS code.
#[test]
fn scene_keys_of_the_terrain_path() {
    let d = tmp("keys");
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("dem.asc"), raster().to_asc()).unwrap();
    let scene = |topo: &str, output: &str| {
        format!(
            "[mesh.strip]\nx0 = 0.0\ny0 = 0.0\nlx = 10.0\nly = 10.0\nnx = 2\nny = 2\n{topo}\n\
             [fluid]\nrheology = \"manning\"\ndensity = 1000.0\nmanning_n = 0.03\nh_min = 1e-4\n\
             [run]\nend_time = 1.0\noutput_interval = 1.0\n{output}\n"
        )
    };
    let load = |text: String| {
        let p = d.join("s.toml");
        std::fs::write(&p, text).unwrap();
        debrisflow::scene::Scene::load(&p)
    };
    let e = load(scene("[topography]\nkind = \"geotiff\"\n", "")).expect_err("no file");
    assert!(e.to_string().contains("needs the raster `file`"), "{e}");
    let e = load(scene(
        "[topography]\nkind = \"geotiff\"\nfile = \"dem.asc\"\n",
        "",
    ))
    .expect_err("asc as geotiff");
    assert!(
        e.to_string().contains("dem.asc") && e.to_string().contains("not a TIFF"),
        "{e}"
    );
    for bad in ["0", "32767", "40000"] {
        let e = load(scene("", &format!("[output]\nepsg = {bad}\n"))).expect_err("epsg");
        assert!(e.to_string().contains("output.epsg"), "{bad}: {e}");
    }
    let s = load(scene("", "[output]\nepsg = 32619\n")).expect("epsg");
    assert_eq!(s.output.epsg, Some(32619));
}

/// A GeoTIFF written by GDAL (`fixtures/io/tiny.tif`, `gdal_translate -ot Float32` of
/// `tiny.asc`: f32 samples, tie point at the upper-left corner) reads as the same grid as
/// the ESRI file: values, no-data and lower-left corner bit for bit.
#[test]
fn gdal_written_geotiff_equals_its_esri_grid() {
    let io = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/io");
    let a = debrisflow::topo::read_asc(&io.join("tiny.asc")).unwrap();
    let t = debrisflow::geotiff::read_geotiff(&io.join("tiny.tif")).unwrap();
    assert_same_grid(&a, &t);
    assert_eq!(t.y_center.to_bits(), a.y_center.to_bits());
    let r = debrisflow::topo::read_raster(&io.join("tiny.tif")).unwrap();
    assert_eq!(r.data, t.data);
}
