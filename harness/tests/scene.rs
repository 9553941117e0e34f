//! Scene files: the fixtures load and resolve; malformed scenes give errors naming the
//! file, the key and what was expected (and, for tables read by kind, the kind); every
//! example of `docs/scenes.md` is part of a scene that loads.

use debrisflow::error::InputLocation;
use debrisflow::scene::{BoundaryCondition, MeshSource, Precision, Scene};
use debrisflow_kernel::dem::Stiffness;
use debrisflow_kernel::rheology::RheologyKind;
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../fixtures/io")
        .join(name)
}

fn exp2_text() -> String {
    std::fs::read_to_string(fixture("exp2.toml")).unwrap()
}

#[test]
fn exp2_resolves() {
    let s = Scene::load(&fixture("exp2.toml")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.name, "exp2");
    assert!(matches!(s.mesh_source, MeshSource::Flume(_)));
    let r = &s.fluid.rheology;
    assert_eq!(r.kind, RheologyKind::Bingham);
    // Paper Table 1: mu(0.235) = 0.0362 Pa s, tau_y = 25.34 Pa.
    assert!((r.viscosity - 0.0362).abs() < 5e-5, "{}", r.viscosity);
    assert!((r.yield_stress - 25.34).abs() < 5e-3, "{}", r.yield_stress);
    let rel = s.initial.release.unwrap();
    assert!((rel.volume - 6.4e-3).abs() < 1e-15);
    assert!(s.initial.mean_depth > 0.0);
    assert!((s.fluid.h_min - 1e-3 * s.initial.mean_depth).abs() < 1e-18);
    // The nodal (lumped) volume differs from the exact wedge by the half cell past the gate.
    assert!(
        (s.initial.volume / 6.4e-3 - 1.0).abs() < 0.1,
        "{}",
        s.initial.volume
    );
    assert_eq!(s.particles.len(), 14);
    assert!(s
        .particles
        .iter()
        .all(|p| p.density == 2500.0 && p.d == 0.025));
    assert_eq!(s.sizes().particle_capacity, 14);
    assert!(matches!(s.dem.as_ref().unwrap().stiffness, Stiffness::Constant { k_n } if k_n == 1e6));
    assert_eq!(s.probes.len(), 2);
    assert_eq!(s.boundaries.len(), 2);
    assert!(
        matches!(s.boundaries[0].condition, BoundaryCondition::Wall { friction } if friction == 0.0)
    );
    assert_eq!(s.run.precision, Precision::F64);
}

#[test]
fn caraballeda_resolves_with_relative_hydrograph() {
    let s = Scene::load(&fixture("caraballeda.toml")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.mesh.triangles.len(), 22_400);
    assert_eq!(s.particles.len(), 1600);
    assert_eq!(s.initial_particles().count(), 50);
    assert!(s
        .particles
        .windows(2)
        .all(|w| w[0].time <= w[1].time && w[0].id < w[1].id));
    assert!(s.particles.iter().all(|p| (1.0..=6.0).contains(&p.d)));
    assert!(s
        .particles
        .iter()
        .all(|p| p.x >= 0.0 && p.x <= 60.0 && p.y.abs() <= 24.0));
    let inflow = s
        .boundaries
        .iter()
        .find(|b| b.name.as_deref() == Some("inflow"))
        .unwrap();
    assert!(
        matches!(&inflow.condition, BoundaryCondition::Inflow { hydrograph, .. } if hydrograph.t.len() == 4)
    );
    assert_eq!(s.sizes().particle_capacity, 1600);
    // Deterministic: same bits twice.
    let t = Scene::load(&fixture("caraballeda.toml")).unwrap();
    assert_eq!(s.particles, t.particles);
}

#[test]
fn strip_from_file_with_piecewise_bed() {
    let s = Scene::load(&fixture("strip_file.toml")).unwrap_or_else(|e| panic!("{e}"));
    let t = 10f64.to_radians().tan();
    for i in 0..s.mesh.x.len() {
        let want = if s.mesh.x[i] < 1.0 {
            (1.0 - s.mesh.x[i]) * t
        } else {
            0.0
        };
        assert!((s.mesh.z[i] - want).abs() < 1e-15);
        let h = s.initial.h[i];
        if s.mesh.x[i] <= 1.0 {
            assert!((h - (0.5 - s.mesh.z[i]).max(0.0)).abs() < 1e-15);
        } else {
            assert_eq!(h, 0.0);
        }
    }
    assert!(matches!(s.boundaries[0].condition, BoundaryCondition::Stage(z) if z == 0.0));
    assert_eq!(s.sizes().particle_capacity, 0);
    assert!(s.dem.is_none());
}

fn err_of(text: &str) -> debrisflow::error::InputError {
    Scene::from_toml(&fixture("bad.toml"), text).expect_err("should fail")
}

fn key_err(text: &str, key: &str, needle: &str) {
    let e = err_of(text);
    let s = e.to_string();
    assert_eq!(e.key_name(), Some(key), "{s}");
    assert!(
        s.contains("bad.toml") && s.contains(needle),
        "expected `{needle}` in {s}"
    );
}

#[test]
fn schema_errors_name_the_key() {
    let base = exp2_text();
    // Unknown key of a plain table: serde names it, with line and column.
    let e = err_of(&base.replace("output_interval = 0.1", "output_interval = 0.1\nend = 1.0"));
    let s = e.to_string();
    assert!(
        matches!(e.location, InputLocation::LineCol(64, 1)) && s.contains("unknown field `end`"),
        "{s}"
    );
    // Unknown key of a table read by kind: the key, its line, the kind and the keys.
    let e = err_of(&base.replace("wall_slip = 1.0", "wall_slip = 1.0\nwal_slip = 0.9"));
    let s = e.to_string();
    assert!(
        e.location == InputLocation::KeyLine("fluid.wal_slip".into(), 16)
            && s.contains("unknown field `wal_slip` for rheology = \"bingham\"")
            && s.contains("`wall_slip`"),
        "{s}"
    );
    // Missing required key.
    let s = err_of(&base.replace("density = 1410.0\n", "")).to_string();
    assert!(s.contains("missing field `density`"), "{s}");
    // Wrong type.
    let s = err_of(&base.replace("end_time = 3.0", "end_time = \"3 s\"")).to_string();
    assert!(
        s.contains("bad.toml:62:") && s.contains("expected f64"),
        "{s}"
    );
    // Unknown enum value.
    let s = err_of(&base.replace("rheology = \"bingham\"", "rheology = \"herschel\"")).to_string();
    assert!(s.contains("herschel") && s.contains("bingham"), "{s}");
    // Ranges.
    key_err(
        &base.replace("wall_slip = 1.0", "wall_slip = 1.5"),
        "fluid.wall_slip",
        "1 (free slip) or 0 (no slip)",
    );
    // The old partial slip fraction is refused with the physical key to use instead.
    key_err(
        &base.replace("wall_slip = 1.0", "wall_slip = 0.9"),
        "fluid.wall_slip",
        "`wall_friction` = C_w",
    );
    key_err(
        &base.replace("wall_slip = 1.0", "wall_friction = -0.1"),
        "fluid.wall_friction",
        "[0, inf)",
    );
    key_err(
        &base.replace("wall_slip = 1.0", "wall_slip = 1.0\nwall_friction = 0.01"),
        "fluid.wall_friction",
        "at most one",
    );
    key_err(
        &base.replace("courant = 0.5", "courant = 0.0"),
        "fluid.courant",
        "(0, 2.85]",
    );
    key_err(
        &base.replace("courant = 0.5", "courant = 0.5\nstages = 2"),
        "fluid.stages",
        "[3, 4]",
    );
    key_err(
        &base.replace("courant = 0.5", "courant = 2.0\nstages = 3"),
        "fluid.courant",
        "(0, 1.73]",
    );
    key_err(
        &base.replace("courant = 0.5", "courant = 0.5\nfct_momentum = true"),
        "fluid.fct_momentum",
        "scheme = \"fct\"",
    );
    key_err(
        &base.replace("cv = 0.235", "cv = 1.2"),
        "fluid.cv",
        "(0, 1)",
    );
    key_err(
        &base.replace("output_interval = 0.1", "output_interval = 10.0"),
        "run.output_interval",
        "at most end_time",
    );
    key_err(
        &base.replace("volume_litres = 6.4", "volume_litres = -1"),
        "initial.release.volume_litres",
        "> 0",
    );
    // Inconsistent settings.
    key_err(
        &base.replace("cv = 0.235", "cv = 0.235\nviscosity = 0.03"),
        "fluid.viscosity",
        "not both",
    );
    key_err(
        &base.replace(
            "h_min_relative = 0.001",
            "h_min_relative = 0.001\nh_min = 0.001",
        ),
        "fluid.h_min",
        "exactly one",
    );
    key_err(
        &base.replace("tag = \"outflow\"", "tag = \"inflow\""),
        "boundary[1].tag",
        "no tag named `inflow`",
    );
    key_err(
        &base.replace("tag = \"outflow\"", "tag = 7"),
        "boundary[1].tag",
        "tag 7",
    );
    key_err(
        &base.replace("kind = \"outflow\"", "kind = \"inflow\""),
        "boundary[1].hydrograph",
        "needs a hydrograph",
    );
    key_err(
        &base.replace("kind = \"outflow\"", "kind = \"outflow\"\nstage = 1.0"),
        "boundary[1].stage",
        "unknown field `stage` for kind = \"outflow\", expected one of `kind`, `tag`, `subcritical`, `rating`",
    );
    key_err(
        &base.replace("tag = \"outflow\"", "tag = \"wall\""),
        "boundary[1].tag",
        "already has",
    );
    key_err(
        &base.replace("x = 2.2", "x = 5.0"),
        "probe[1]",
        "outside the mesh",
    );
    key_err(
        &base.replace(
            "[dem]\nstiffness = 1.0e6",
            "[dem]\nstiffness = 1.0e6\ncontact_duration = 0.01",
        ),
        "dem.stiffness",
        "exactly one",
    );
    key_err(
        &base.replace(
            "{ x = 0.3475, y = -0.0800, d = 0.025 }",
            "{ x = 0.3475, y = -0.5, d = 0.025 }",
        ),
        "particles.list[0]",
        "outside the mesh",
    );
    let no_dem = base.split("[dem]").next().unwrap().to_string()
        + "[run]\nend_time = 1.0\noutput_interval = 0.1\n";
    key_err(&no_dem, "dem", "[dem] table is required");
    key_err(
        &base.replace("rheology = \"bingham\"", "rheology = \"manning\""),
        "fluid.cv",
        "unknown field `cv` for rheology = \"manning\"",
    );
    key_err(
        &base.replace(
            "[mesh.flume]",
            "[topography]\nkind = \"plane\"\ndzdx = 0.1\n\n[mesh.flume]",
        ),
        "topography",
        "set their own bed",
    );
    // A missing referenced file names that file.
    let s = Scene::from_toml(
        &fixture("bad.toml"),
        &std::fs::read_to_string(fixture("caraballeda.toml"))
            .unwrap()
            .replace("hydrograph.csv", "nope.csv"),
    )
    .unwrap_err()
    .to_string();
    assert!(s.contains("nope.csv"), "{s}");
}

#[test]
fn strip_and_release_requirements() {
    let text = "[mesh.strip]\nlx = 2.0\nly = 1.0\nnx = 4\nny = 2\n[fluid]\nrheology = \"newtonian\"\ndensity = 1000.0\nviscosity = 0.001\nh_min = 1e-4\n[initial.release]\nvolume_litres = 1.0\n[run]\nend_time = 1.0\noutput_interval = 0.1\n";
    key_err(text, "initial.release", "flume generator");
    let text = text
        .replace("[initial.release]\nvolume_litres = 1.0\n", "")
        .replace("h_min = 1e-4", "h_min_relative = 0.01");
    key_err(&text, "fluid.h_min_relative", "starts dry");
    let text = text.replace("h_min_relative = 0.01", "h_min = 1e-4")
        + "[[boundary]]\ntag = \"left\"\nkind = \"wall\"\nslip = 0.0\n";
    let s = Scene::from_toml(Path::new("ok.toml"), &text).unwrap();
    assert!(
        matches!(s.boundaries[0].condition, BoundaryCondition::Wall { friction } if friction == f64::INFINITY)
    );
    assert_eq!(s.name, "ok");
}

#[test]
fn release_fit_nodal_gives_the_exact_nodal_volume() {
    let text = exp2_text().replace(
        "volume_litres = 6.4",
        "volume_litres = 6.4\nfit = \"nodal\"",
    );
    let s = Scene::from_toml(&fixture("exp2.toml"), &text).unwrap();
    assert!(
        (s.initial.volume - 6.4e-3).abs() < 1e-14,
        "{}",
        s.initial.volume
    );
    let w = Scene::load(&fixture("exp2.toml")).unwrap();
    assert!(w.initial.volume > 6.4e-3);
    assert!(s.initial.release.unwrap().stage < w.initial.release.unwrap().stage);
}

#[test]
fn docs_example_loads() {
    let doc =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/scenes.md"))
            .unwrap();
    let start = doc.find("## A complete example").unwrap();
    let body = &doc[start..];
    let a = body.find("```toml\n").unwrap() + 8;
    let b = body[a..].find("```").unwrap() + a;
    let s = Scene::from_toml(Path::new("docs/scenes.md"), &body[a..b])
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.particles.len(), 2);
}

#[test]
fn embedded_default_scene() {
    let s = Scene::default_scene().unwrap();
    assert_eq!(s.name, "exp2");
    assert_eq!(s.particles.len(), 14);
}

#[test]
fn probe_recorder_interpolates() {
    use debrisflow::output::tables::ProbeRecorder;
    let s = Scene::default_scene().unwrap();
    let n = s.mesh.node_count();
    let lin: Vec<f64> = (0..n).map(|i| 2.0 * s.mesh.x[i] + s.mesh.y[i]).collect();
    let mut r = ProbeRecorder::new(&s.probes);
    r.record(0.5, &s.mesh, &s.probes, &lin, &vec![1.0; n], &vec![0.0; n]);
    let csv = r.table().to_csv();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("t,gate_h,gate_u,gate_v,fan_h,fan_u,fan_v")
    );
    let vals: Vec<f64> = lines
        .next()
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    assert!(
        (vals[1] - 0.9).abs() < 1e-12
            && (vals[2] - 1.0).abs() < 1e-12
            && (vals[4] - 4.4).abs() < 1e-12,
        "{vals:?}"
    );
}

#[test]
fn asc_topography_and_tag_types() {
    let text = "[mesh.strip]\nlx = 3.0\nly = 2.0\nnx = 3\nny = 2\n[topography]\nkind = \"asc\"\nfile = \"tiny.asc\"\n[fluid]\nrheology = \"manning\"\ndensity = 1000.0\nmanning_n = 0.03\nh_min = 1e-4\n[run]\nend_time = 1.0\noutput_interval = 1.0\n";
    let s = Scene::from_toml(&fixture("asc_scene.toml"), text).unwrap_or_else(|e| panic!("{e}"));
    // Corner (0, 0) clamps to the south-west centre (value 0); (3, 2) to the north-east (12).
    assert_eq!(s.mesh.z[0], 0.0);
    assert_eq!(*s.mesh.z.last().unwrap(), 12.0);
    assert_eq!(s.mesh.z[4], 5.0); // node (0, 1): clamped to x = 0.5, halfway between rows
    assert_eq!(s.mesh.z[5], 5.5); // node (1, 1): between the four centres around it
    let bad = text.to_string() + "[[boundary]]\ntag = 2.5\nkind = \"wall\"\n";
    key_err(&bad, "boundary[0].tag", "tag name (string) or number");
    let bad = text.replace("tiny.asc", "missing.asc");
    let e = Scene::from_toml(&fixture("asc_scene.toml"), &bad)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("missing.asc") && e.contains("cannot read"),
        "{e}"
    );
    let bad = text.replace(
        "[topography]\nkind = \"asc\"\nfile = \"tiny.asc\"\n",
        "[topography]\nkind = \"asc\"\nfile = \"tiny.asc\"\nz0 = 1.0\n",
    );
    key_err(
        &bad,
        "topography.z0",
        "unknown field `z0` for kind = \"asc\", expected one of `kind`, `file`",
    );
    let bad = text.replace("lx = 3.0", "lx = 4.0");
    let e = Scene::from_toml(&fixture("asc_scene.toml"), &bad)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("tiny.asc: mesh node") && e.contains("outside the raster"),
        "{e}"
    );
}

#[test]
fn describe_mentions_the_physics() {
    let d = Scene::default_scene().unwrap().describe();
    assert!(
        d.contains("bingham") && d.contains("capacity 14") && d.contains("free outflow"),
        "{d}"
    );
    let d = Scene::load(&fixture("strip_file.toml")).unwrap().describe();
    assert!(d.contains("fluid-only path"), "{d}");
    assert!(d.contains("solver order: renumber = \"rcm\""), "{d}");
}

#[test]
fn triangle_mesh_with_scene_tag_names() {
    use debrisflow::mesh_io::{generate, triangle};
    let m = generate::strip(&generate::StripParams {
        x0: 0.0,
        y0: 0.0,
        lx: 2.0,
        ly: 1.0,
        nx: 4,
        ny: 2,
        tags: generate::SideTags::default(),
    })
    .unwrap();
    let (node, ele, poly) = triangle::write_triangle(&m);
    let d = std::env::temp_dir().join(format!("debrisflow-scene-tri-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("m.node"), node).unwrap();
    std::fs::write(d.join("m.ele"), ele).unwrap();
    std::fs::write(d.join("m.poly"), poly).unwrap();
    let text = "[mesh]\nfile = \"m.node\"\n[mesh.tag_names]\ninlet = 1\noutlet = 2\n[fluid]\nrheology = \"manning\"\ndensity = 1000.0\nmanning_n = 0.03\nh_min = 1e-4\n[[boundary]]\ntag = \"outlet\"\nkind = \"outflow\"\n[run]\nend_time = 1.0\noutput_interval = 1.0\n";
    let s = Scene::from_toml(&d.join("s.toml"), text).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.boundaries[0].tag, 2);
    assert_eq!(s.mesh.tag_by_name("inlet"), Some(1));
    let e =
        Scene::from_toml(&d.join("s.toml"), &text.replace("outlet = 2", "outlet = 9")).unwrap_err();
    assert_eq!(e.key_name(), Some("mesh.tag_names.outlet"), "{e}");
    let e = Scene::from_toml(
        &d.join("s.toml"),
        &(text.to_string() + "[output]\nraster_cell = 1e-6\n"),
    )
    .unwrap_err();
    assert_eq!(e.key_name(), Some("output.raster_cell"), "{e}");
}

/// The strip scene that `docs_examples_load` merges each example of `docs/scenes.md`
/// into: flat, wet (so `h_min_relative` has a depth to refer to), clear water.
const DOCS_BASE: &str = "[mesh.strip]\ny0 = -0.5\nlx = 2.0\nly = 1.0\nnx = 8\nny = 4\n\
    [fluid]\nrheology = \"manning\"\ndensity = 1000.0\nmanning_n = 0.03\nh_min = 1e-4\n\
    [[initial.region]]\npolygon = [[-1e4, -1e4], [1e4, -1e4], [1e4, 1e4], [-1e4, 1e4]]\n\
    depth = 0.1\n[run]\nend_time = 1.0\noutput_interval = 0.1\n";

/// Every TOML block of `docs/scenes.md` is part of a scene that loads: its top-level
/// keys replace those of [`DOCS_BASE`], and the result resolves (paths relative to
/// `fixtures/io`).
#[test]
fn docs_examples_load() {
    let doc =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/scenes.md"))
            .unwrap();
    let blocks: Vec<&str> = doc
        .split("```toml\n")
        .skip(1)
        .map(|b| b.split("```").next().unwrap())
        .collect();
    assert!(blocks.len() >= 20, "{} blocks", blocks.len());
    for block in blocks {
        let mut scene: toml::Table = DOCS_BASE.parse().unwrap();
        let part: toml::Table = block
            .parse()
            .unwrap_or_else(|e| panic!("not TOML: {e}\n{block}"));
        scene.extend(part);
        let text = toml::to_string(&scene).unwrap();
        Scene::from_toml(&fixture("docs.toml"), &text)
            .unwrap_or_else(|e| panic!("{e}\nexample:\n{block}"));
    }
}

#[test]
fn steps_per_contact_and_its_former_name() {
    let s = Scene::default_scene().unwrap();
    assert_eq!(s.dem.as_ref().unwrap().steps_per_contact, 20.0);
    let s = Scene::load(&fixture("../cases/caraballeda.toml")).unwrap();
    assert_eq!(s.dem.as_ref().unwrap().steps_per_contact, 10.0);
    let base = exp2_text();
    assert!(base.contains("steps_per_contact = 20"));
    key_err(
        &base.replace("steps_per_contact = 20", "steps_per_contact = 0.5"),
        "dem.steps_per_contact",
        "[1, 10000]",
    );
    key_err(
        &base.replace("steps_per_contact = 20", "substep_factor = 20"),
        "dem.substep_factor",
        "use `steps_per_contact`",
    );
}

#[test]
fn keys_of_a_kind() {
    let base = exp2_text();
    // A wrong type in a table read by kind: the key and its line.
    let e = err_of(&base.replace("wall_slip = 1.0", "wall_slip = \"x\""));
    assert_eq!(
        e.location,
        InputLocation::KeyLine("fluid.wall_slip".into(), 15),
        "{e}"
    );
    assert!(e.to_string().contains("expected f64"), "{e}");
    // The kind itself: a name of the list, and a string.
    key_err(
        &base.replace("kind = \"outflow\"", "kind = \"outlet\""),
        "boundary[1].kind",
        "unknown variant `outlet`, expected one of `wall`, `inflow`, `outflow`, `stage`",
    );
    key_err(
        &base.replace("kind = \"outflow\"", "kind = 3"),
        "boundary[1].kind",
        "expected the name of a kind, found `3`",
    );
    key_err(
        &base.replace("rheology = \"bingham\"\n", ""),
        "fluid.rheology",
        "missing field `rheology`",
    );
    // Each rheology takes its own properties.
    let newtonian = base.replace("rheology = \"bingham\"", "rheology = \"newtonian\"");
    let s = Scene::from_toml(&fixture("bad.toml"), &newtonian).unwrap();
    assert_eq!(s.fluid.rheology.kind, RheologyKind::Newtonian);
    assert_eq!(s.fluid.rheology.yield_stress, 0.0);
    key_err(
        &newtonian.replace("cv = 0.235", "cv = 0.235\nalpha2 = 0.002"),
        "fluid.alpha2",
        "unknown field `alpha2` for rheology = \"newtonian\"",
    );
    key_err(
        &base.replace("cv = 0.235", "viscosity = 0.03"),
        "fluid.yield_stress",
        "needs `yield_stress` (Pa) or `cv`",
    );
    key_err(
        &base.replace("cv = 0.235", "cv = 0.235\ncross_kb = 1.0"),
        "fluid.cross_kb",
        "unknown field `cross_kb` for rheology = \"bingham\"",
    );
    let cross = base.replace("rheology = \"bingham\"", "rheology = \"cross\"");
    let s = Scene::from_toml(
        &fixture("bad.toml"),
        &cross.replace("cv = 0.235", "cv = 0.235\ncross_mu0 = 36.2"),
    )
    .unwrap();
    let r = &s.fluid.rheology;
    assert_eq!(r.cross_mu0, 36.2);
    assert_eq!(r.cross_kb, 36.2 / r.yield_stress);
    // A key of another kind of boundary.
    key_err(
        &base.replace(
            "kind = \"outflow\"",
            "kind = \"wall\"\nhydrograph = \"h.csv\"",
        ),
        "boundary[1].hydrograph",
        "unknown field `hydrograph` for kind = \"wall\", expected one of `kind`, `tag`, `slip`",
    );
}

/// An outflow with `rating` resolves to the rating-curve outflow with its points
/// (`subcritical = "rating"` implied); inconsistent or invalid curves are errors naming
/// `rating`.
#[test]
fn rating_outflow_resolves_and_checks_its_curve() {
    let base = exp2_text();
    let with = |extra: &str| {
        base.replace(
            "kind = \"outflow\"",
            &format!("kind = \"outflow\"\n{extra}"),
        )
    };
    let s = Scene::from_toml(
        &fixture("exp2.toml"),
        &with("rating = [[0.0, 0.0], [0.5, 0.3], [1.0, 1.0]]"),
    )
    .unwrap();
    let b = s
        .boundaries
        .iter()
        .find(|b| matches!(b.condition, BoundaryCondition::OutflowRating(_)))
        .expect("a rating outflow");
    assert_eq!(
        b.condition,
        BoundaryCondition::OutflowRating(vec![[0.0, 0.0], [0.5, 0.3], [1.0, 1.0]])
    );
    key_err(
        &with("subcritical = \"rating\""),
        "boundary[1].rating",
        "needs `rating`",
    );
    key_err(
        &with("subcritical = \"critical\"\nrating = [[0.0, 0.0], [1.0, 1.0]]"),
        "boundary[1].rating",
        "only with",
    );
    key_err(
        &with("rating = [[0.0, 0.0]]"),
        "boundary[1].rating",
        "2 to 16",
    );
    key_err(
        &with("rating = [[0.0, 0.0], [1.0, 1.0], [0.5, 2.0]]"),
        "boundary[1].rating",
        "increase strictly",
    );
    key_err(
        &with("rating = [[0.0, 0.5], [1.0, 0.2]]"),
        "boundary[1].rating",
        "must not decrease",
    );
    key_err(
        &with("rating = [[0.0, -1.0], [1.0, 0.2]]"),
        "boundary[1].rating",
        "discharge >= 0",
    );
    // A scene image holds one scalar per boundary tag: the export refuses the curve
    // rather than write a boundary the image cannot describe.
    let Err(e) = debrisflow::export::image_bytes(&s, Precision::F64) else {
        panic!("export wrote an image of a rating-curve outflow");
    };
    assert!(e.to_string().contains("rating-curve outflow"), "{e}");
}

/// The Voellmy and Herschel–Bulkley keys (RAMMS μ, ξ; τy, K, n) reach the kernel law, and
/// a missing one is an error naming it.
#[test]
fn voellmy_and_herschel_bulkley_keys() {
    let base = exp2_text();
    let cv = "cv = 0.235                # mu = 0.0362 Pa s, tau_y = 25.34 Pa (paper Table 1)\n";
    assert!(base.contains(cv));
    let law = |keys: &str| base.replace("rheology = \"bingham\"", keys).replace(cv, "");
    let v = law("rheology = \"voellmy\"\nmu = 0.2\nxi = 400.0");
    let s = Scene::from_toml(&fixture("v.toml"), &v).unwrap();
    let r = &s.fluid.rheology;
    assert_eq!(r.kind, RheologyKind::Voellmy);
    assert_eq!((r.coulomb_mu, r.voellmy_xi), (0.2, 400.0));
    key_err(
        &law("rheology = \"voellmy\"\nmu = 0.2"),
        "fluid.xi",
        "needs `xi`",
    );
    let hb = law(
        "rheology = \"herschel-bulkley\"\nyield_stress = 50.0\nconsistency_k = 20.0\nflow_index_n = 0.4",
    );
    let s = Scene::from_toml(&fixture("hb.toml"), &hb).unwrap();
    let r = &s.fluid.rheology;
    assert_eq!(r.kind, RheologyKind::HerschelBulkley);
    assert_eq!(
        (r.yield_stress, r.hb_consistency, r.hb_exponent),
        (50.0, 20.0, 0.4)
    );
    key_err(
        &hb.replace("flow_index_n = 0.4", "flow_index_n = 0.0"),
        "fluid.flow_index_n",
        "",
    );
}
