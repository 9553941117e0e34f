//! Output writers: VTK, ESRI ASCII rasterisation, completion marker (the pictures are
//! tested in `pictures.rs`).

use debrisflow::mesh_io::generate::{self, FlumeParams, SideTags, StripParams};
use debrisflow::output::vtk::{
    fluid_vtu, particles_vtu, ParticleSnapshot, ParticleStateLabel, PvdSeries,
};
use debrisflow::output::{asc, is_complete, OutputDir};
use debrisflow::topo::parse_asc;
use std::path::PathBuf;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("debrisflow-out-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn between<'a>(s: &'a str, name: &str) -> Vec<&'a str> {
    let start = s.find(&format!("Name=\"{name}\"")).unwrap();
    let body = &s[start..];
    let open = body.find('>').unwrap() + 1;
    let close = body.find("</DataArray>").unwrap();
    body[open..close].split_whitespace().collect()
}

#[test]
fn vtu_and_pvd() {
    let m = generate::strip(&StripParams {
        x0: 0.0,
        y0: 0.0,
        lx: 2.0,
        ly: 1.0,
        nx: 2,
        ny: 1,
        tags: SideTags::default(),
    })
    .unwrap();
    let n = m.node_count();
    let h: Vec<f64> = (0..n).map(|i| 0.1 * i as f64).collect();
    let z = vec![0.0; n];
    let s = fluid_vtu(&m, &h, &z, &z);
    assert!(s.contains("NumberOfPoints=\"6\" NumberOfCells=\"4\""));
    assert_eq!(between(&s, "h").len(), n);
    assert_eq!(between(&s, "eta")[5], "0.5");
    assert_eq!(between(&s, "Points").len(), 3 * n);
    assert_eq!(between(&s, "connectivity").len(), 12);
    assert_eq!(between(&s, "types"), ["5"; 4]);
    let p = particles_vtu(&[ParticleSnapshot {
        id: 7,
        pos: [1.0, 0.5, 0.1],
        vel: [0.0; 3],
        d: 0.025,
        state: ParticleStateLabel::Deposited,
    }]);
    assert_eq!(between(&p, "state"), ["1.0"]);
    assert_eq!(between(&p, "types"), ["1"]);
    let mut pvd = PvdSeries::new();
    pvd.push(0.0, 0, "fluid_0000.vtu");
    pvd.push(0.0, 1, "particles_0000.vtu");
    pvd.push(0.1, 0, "fluid_0001.vtu");
    let x = pvd.to_xml();
    assert_eq!(x.matches("<DataSet").count(), 3);
    assert!(x.contains("timestep=\"0.1\" group=\"\" part=\"0\" file=\"fluid_0001.vtu\""));
}

#[test]
fn asc_rasterises_linear_fields_exactly_and_nodata_outside() {
    let m = generate::flume(&FlumeParams {
        h: 0.05,
        ..Default::default()
    })
    .unwrap();
    let f: Vec<f64> = (0..m.node_count())
        .map(|i| 2.0 * m.x[i] - 3.0 * m.y[i] + 1.0)
        .collect();
    let g = asc::rasterise(&m, &f, 0.05);
    let mut inside = 0;
    for j in 0..g.nrows {
        for i in 0..g.ncols {
            let (x, y) = g.center(i, j);
            let v = g.at(i, j);
            let in_mesh = (x < 1.9 && y.abs() < 0.095) || (x > 1.9 && y.abs() < 0.475);
            if in_mesh {
                assert!(
                    (v - (2.0 * x - 3.0 * y + 1.0)).abs() < 1e-12,
                    "({x}, {y}): {v}"
                );
                inside += 1;
            } else if (x - 1.9).abs() > 0.03 && (y.abs() - 0.095).abs() > 0.03 {
                assert_eq!(v, g.nodata, "({x}, {y})");
            }
        }
    }
    assert!(inside > 300);
    // NaN nodal values (never reached) give NODATA; the file reads back bit for bit.
    let mut f2 = f.clone();
    f2[0] = f64::NAN;
    let g2 = asc::rasterise(&m, &f2, 0.05);
    assert!(
        g2.data.iter().filter(|v| **v == g2.nodata).count()
            > g.data.iter().filter(|v| **v == g.nodata).count()
    );
    let p = tmp("max_depth.asc");
    asc::write_asc(&p, &g).unwrap();
    let back = parse_asc(&p, &std::fs::read_to_string(&p).unwrap()).unwrap();
    assert_eq!(
        back.data.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        g.data.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
}

#[test]
fn output_dir_is_complete_only_after_finish() {
    let d = tmp("run1");
    let o = OutputDir::create(&d).unwrap();
    o.write("summary.csv", b"a\n1\n").unwrap();
    assert!(!is_complete(&d));
    assert!(!d.join(".summary.csv.partial").exists());
    o.finish("scene exp2\n").unwrap();
    assert!(is_complete(&d));
    // Re-opening for a new run removes the marker at once.
    let o = OutputDir::create(&d).unwrap();
    assert!(!is_complete(&d));
    drop(o);
    assert!(!is_complete(&d));
    // A stale INCOMPLETE marker of an interrupted run goes too.
    std::fs::write(d.join("INCOMPLETE"), "interrupted\n").unwrap();
    let o = OutputDir::create(&d).unwrap();
    assert!(!d.join("INCOMPLETE").exists());
    o.finish("scene exp2\n").unwrap();
    assert!(is_complete(&d) && !d.join("INCOMPLETE").exists());
}

#[test]
fn tables_and_maxima() {
    use debrisflow::output::tables::{front_position, nodes_table, particles_table, MaxTracker};
    let m = generate::strip(&StripParams {
        x0: 0.0,
        y0: 0.0,
        lx: 2.0,
        ly: 1.0,
        nx: 2,
        ny: 1,
        tags: SideTags::default(),
    })
    .unwrap();
    let n = m.node_count();
    // Arrival at 1 cm, speeds counted from 8 cm: node 1 (5 cm) arrives but has no speed.
    let mut mx = MaxTracker::new(n, 0.01, 0.08);
    let h0: Vec<f64> = (0..n)
        .map(|i| if m.x[i] == 0.0 { 0.1 } else { 0.0 })
        .collect();
    let h1: Vec<f64> = (0..n)
        .map(|i| if m.x[i] <= 1.0 { 0.05 } else { 0.0 })
        .collect();
    let u = vec![3.0; n];
    let v = vec![4.0; n];
    mx.update(0.0, &h0, &u, &v);
    mx.update(0.5, &h1, &u, &v);
    let t = mx.table(&m).to_csv();
    let lines: Vec<&str> = t.lines().collect();
    assert_eq!(lines[0], "id,x,y,max_depth,max_speed,arrival_time");
    assert_eq!(lines[1], "0,0.0,0.0,0.1,5.0,0.0");
    assert_eq!(lines[2], "1,1.0,0.0,0.05,0.0,0.5");
    assert_eq!(lines[3], "2,2.0,0.0,0.0,0.0,NaN");
    assert_eq!(front_position(&m, &h1, 0.01), Some(1.0));
    assert_eq!(front_position(&m, &vec![0.0; n], 0.01), None);
    assert!(nodes_table(&m, &h1, &u, &v)
        .to_csv()
        .starts_with("id,x,y,z,h,u,v\n0,0.0,0.0,0.0,0.05,3.0,4.0\n"));
    let p = particles_table(&[ParticleSnapshot {
        id: 3,
        pos: [1.0, 0.5, 0.0],
        vel: [0.0; 3],
        d: 0.025,
        state: ParticleStateLabel::Exited,
    }]);
    assert_eq!(
        p.to_csv(),
        "id,x,y,z,vx,vy,vz,diameter,state\n3,1.0,0.5,0.0,0.0,0.0,0.0,0.025,exited\n"
    );
}

#[test]
fn hazard_grids_from_the_tracker() {
    use debrisflow::output::tables::MaxTracker;
    let m = generate::flume(&FlumeParams {
        h: 0.05,
        ..Default::default()
    })
    .unwrap();
    let n = m.node_count();
    let mut t = MaxTracker::new(n, 1e-3, 1e-3);
    let h: Vec<f64> = (0..n)
        .map(|i| if m.x[i] < 0.5 { 0.1 } else { 0.0 })
        .collect();
    t.update(0.0, &h, &vec![1.0; n], &vec![0.0; n]);
    let g = t.grids(&m, 0.05);
    assert_eq!(
        g.iter().map(|x| x.0).collect::<Vec<_>>(),
        ["max_depth", "max_speed", "arrival_time"]
    );
    let arr = &g[2].1;
    let (i, j) = (2, arr.nrows / 2);
    assert_eq!(arr.at(i, j), 0.0);
    assert_eq!(arr.at(arr.ncols - 1, j), arr.nodata);
}
