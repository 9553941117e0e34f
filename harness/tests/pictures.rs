//! Maps and charts read back pixel by pixel through the layout they report.
//!
//! | test | checks | norm, threshold |
//! |---|---|---|
//! | `map_puts_the_field_colour_at_its_map_point` | a nodal field linear in x (exact under linear interpolation) shows the scale's colour at chosen map points; dry bed and outside the mesh show no field colour | RGB, exact |
//! | `raster_map_matches_cell_values` | a raster's cell centres show their cells' colours | RGB, exact |
//! | `colour_bar_spans_the_stated_range` | the bar's top row is the colour of `hi`, its bottom row that of `lo`, its middle that of the mid value | RGB, exact |
//! | `boulders_at_true_size_and_walls_on_top` | a 0.2 m boulder covers its true radius in pixels; a wall line is black | px, ±1.5 px |
//! | `pictures_are_deterministic` | the same map and chart twice give the same PNG bytes; the PNG decodes to the picture's size | bytes, exact |
//! | `figure_panels_and_legend_do_not_overlap` | a five-panel figure has five disjoint panels on a 3 × 2 grid and its legend band below them | px rectangles, disjoint |

use debrisflow::mesh_io::generate::{self, SideTags, StripParams};
use debrisflow::mesh_io::HostMesh;
use debrisflow::output::chart::{draw_figure, grid_for, line_chart, Figure, Panel, Series};
use debrisflow::output::map::{draw_map, Boulder, Map, MapField, MapLine};
use debrisflow::output::picture::{ColourScale, Ramp, BLACK};
use debrisflow::topo::AscGrid;

fn strip() -> HostMesh {
    generate::strip(&StripParams {
        x0: 10.0,
        y0: -2.0,
        lx: 40.0,
        ly: 10.0,
        nx: 16,
        ny: 4,
        tags: SideTags::default(),
    })
    .unwrap()
}

fn scale() -> ColourScale {
    ColourScale {
        ramp: Ramp::Viridis,
        lo: 0.0,
        hi: 4.0,
        clear_at_or_below: Some(0.5),
    }
}

/// Pixel (column, row) of the map area that holds map point (x, y).
fn pixel_at(f: &debrisflow::output::map::Frame, x: f64, y: f64) -> (usize, usize) {
    let (px, py) = f.to_pixel(x, y);
    (px.floor() as usize, py.floor() as usize)
}

#[test]
fn map_puts_the_field_colour_at_its_map_point() {
    let m = strip();
    // v = (x - 10) / 10: 0 at the west end, 4 at the east end; linear, so exact.
    let v: Vec<f64> = m.x.iter().map(|x| (x - 10.0) / 10.0).collect();
    let map = Map::new(
        MapField::Nodal {
            mesh: &m,
            values: &v,
        },
        scale(),
        "depth",
        "m",
    );
    let out = draw_map(&map).unwrap();
    let f = out.frame;
    for (x, y) in [(16.3, 0.0), (25.0, 4.1), (31.7, -1.2), (47.9, 7.5)] {
        let (i, j) = pixel_at(&f, x, y);
        let (cx, _) = f.centre_of(i - f.left, j - f.top);
        let want = scale().colour((cx - 10.0) / 10.0).unwrap();
        assert_eq!(out.picture.get(i, j), Some(want), "at ({x}, {y}) m");
    }
    // Dry (v ≤ 0.5 m west of x = 15 m): the bed, no field colour; outside: white.
    let (i, j) = pixel_at(&f, 11.0, 3.0);
    let dry = out.picture.get(i, j).unwrap();
    assert!(
        (0..=255).all(|t| Some(dry) != scale().colour(t as f64 / 64.0)),
        "{dry:?}"
    );
    let (i, j) = pixel_at(&f, 30.0, 8.5);
    assert_eq!(out.picture.get(i, j), Some([255, 255, 255]));
}

#[test]
fn raster_map_matches_cell_values() {
    let mut g = AscGrid::new(100.0, 200.0, 5.0, 8, 4);
    for j in 0..4 {
        for i in 0..8 {
            g.set(i, j, (i + 2 * j) as f64 * 0.25);
        }
    }
    g.set(3, 2, g.nodata);
    let sc = ColourScale {
        ramp: Ramp::Inferno,
        lo: 0.0,
        hi: 3.5,
        clear_at_or_below: None,
    };
    let out = draw_map(&Map::new(
        MapField::Raster(&g),
        sc.clone(),
        "pressure",
        "kPa",
    ))
    .unwrap();
    for (i, j) in [(0, 0), (5, 1), (7, 3), (1, 2)] {
        let (x, y) = g.center(i, j);
        let (pi, pj) = pixel_at(&out.frame, x, y);
        // The cell centre is within half a pixel of the pixel centre: compare with the
        // bilinear value there, which is the cell's value to within the local slope.
        let (cx, cy) = out.frame.centre_of(pi - out.frame.left, pj - out.frame.top);
        let want = g.sample(cx, cy).unwrap();
        assert_eq!(out.picture.get(pi, pj), sc.colour(want), "cell ({i}, {j})");
    }
    // A NODATA cell draws no field colour at its centre.
    let (x, y) = g.center(3, 2);
    let (pi, pj) = pixel_at(&out.frame, x, y);
    let c = out.picture.get(pi, pj).unwrap();
    assert!(
        (0..=350).all(|t| Some(c) != sc.colour(t as f64 / 100.0)),
        "{c:?}"
    );
}

#[test]
fn colour_bar_spans_the_stated_range() {
    let m = strip();
    let v: Vec<f64> = m.x.iter().map(|x| (x - 10.0) / 10.0).collect();
    let sc = scale();
    let out = draw_map(&Map::new(
        MapField::Nodal {
            mesh: &m,
            values: &v,
        },
        sc.clone(),
        "depth",
        "m",
    ))
    .unwrap();
    let b = out.bar;
    assert_eq!((b.lo, b.hi), (sc.lo, sc.hi));
    let col = b.left + b.width / 2;
    assert_eq!(
        out.picture.get(col, b.top),
        Some(sc.ramp.at(1.0)),
        "top = hi"
    );
    assert_eq!(
        out.picture.get(col, b.top + b.height - 1),
        Some(sc.ramp.at(0.0)),
        "bottom = lo"
    );
    // The row whose value is the middle of the range.
    let mid = b.top + (b.height - 1) / 2;
    let t = 1.0 - (mid - b.top) as f64 / (b.height - 1) as f64;
    assert_eq!(out.picture.get(col, mid), Some(sc.ramp.at(t)));
    assert!((t - 0.5).abs() <= 0.5 / (b.height - 1) as f64 + 1e-12);
    // The bar is as tall as the map.
    assert_eq!((b.top, b.height), (out.frame.top, out.frame.height));
}

#[test]
fn boulders_at_true_size_and_walls_on_top() {
    let m = strip();
    let v = vec![2.0; m.x.len()];
    let mut map = Map::new(
        MapField::Nodal {
            mesh: &m,
            values: &v,
        },
        scale(),
        "depth",
        "m",
    );
    map.boulders = vec![Boulder {
        x: 30.0,
        y: 3.0,
        d: 4.0,
    }];
    map.lines = vec![MapLine {
        points: vec![(12.0, 6.5), (48.0, 6.5)],
        colour: BLACK,
        width_px: 3,
    }];
    let out = draw_map(&map).unwrap();
    let f = out.frame;
    let (cx, cy) = f.to_pixel(30.0, 3.0);
    let r = 2.0 * f.px_per_m();
    let fill = out.picture.get(cx as usize, cy as usize).unwrap();
    assert_eq!(fill, [250, 250, 250]);
    let field = scale().colour(2.0).unwrap();
    // Along the row through the centre: boulder pixels within r ± 1.5 px, field beyond.
    for dx in 1..(2.0 * r) as usize {
        let c = out.picture.get(cx as usize + dx, cy as usize).unwrap();
        let d = dx as f64 + 0.5 - (cx - cx.floor());
        if d < r - 1.5 {
            assert_eq!(c, fill, "inside at {dx} px");
        } else if d > r + 1.5 {
            assert_eq!(c, field, "outside at {dx} px");
        }
    }
    let (lx, ly) = f.to_pixel(20.0, 6.5);
    assert_eq!(out.picture.get(lx as usize, ly as usize), Some(BLACK));
}

#[test]
fn pictures_are_deterministic() {
    let m = strip();
    let v: Vec<f64> = m.x.iter().map(|x| (x - 10.0) / 10.0).collect();
    let mut map = Map::new(
        MapField::Nodal {
            mesh: &m,
            values: &v,
        },
        scale(),
        "depth",
        "m",
    );
    let z: Vec<f64> =
        m.x.iter()
            .zip(&m.y)
            .map(|(x, y)| 0.1 * x + 0.3 * y * y)
            .collect();
    map.terrain = Some(MapField::Nodal {
        mesh: &m,
        values: &z,
    });
    map.title = "a map".into();
    let a = draw_map(&map).unwrap().picture;
    let b = draw_map(&map).unwrap().picture;
    assert_eq!(a.encode().unwrap(), b.encode().unwrap());
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("map.png");
    a.write(&p).unwrap();
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&p).unwrap()));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!(
        (info.width as usize, info.height as usize),
        (a.width, a.height)
    );
    assert_eq!(buf, a.rgb);
    let series = || {
        vec![Series::line(
            "front",
            vec![(0.0, 0.4), (1.0, 1.2), (2.0, 1.5)],
            0,
        )]
    };
    let c1 = line_chart("t", "t (s)", "x (m)", series(), (500, 300)).unwrap();
    let c2 = line_chart("t", "t (s)", "x (m)", series(), (500, 300)).unwrap();
    assert_eq!(c1.encode().unwrap(), c2.encode().unwrap());
    // Text and axes are drawn: many dark pixels.
    let dark = c1
        .rgb
        .chunks(3)
        .filter(|p| p.iter().all(|&v| v < 80))
        .count();
    assert!(dark > 300, "{dark} dark pixels");
}

#[test]
fn figure_panels_and_legend_do_not_overlap() {
    assert_eq!(grid_for(1), (1, 1));
    assert_eq!(grid_for(5), (3, 2));
    assert_eq!(grid_for(7), (3, 3));
    let panel = |k: usize| Panel {
        title: format!("case {k}"),
        x_label: "wall time (s)".into(),
        y_label: "error".into(),
        log_x: true,
        log_y: true,
        series: vec![Series::line(
            "f64",
            vec![(0.01, 1.0), (0.1, 0.1 * k as f64 + 0.01), (1.0, 0.001)],
            0,
        )],
    };
    let fig = Figure {
        title: "five".into(),
        panels: (0..5).map(panel).collect(),
        panel_px: (300, 220),
    };
    let out = draw_figure(&fig).unwrap();
    assert_eq!(out.panels.len(), 5);
    for (k, a) in out.panels.iter().enumerate() {
        assert_eq!(a.name, format!("case {k}"));
        assert!(!a.overlaps(&out.legend), "panel {k} and the legend");
        assert!(a.top + a.height <= out.legend.top);
        for b in &out.panels[k + 1..] {
            assert!(!a.overlaps(b), "{} and {}", a.name, b.name);
        }
    }
    assert!(out.legend.height > 0);
    assert_eq!(out.picture.width, 900);
}
