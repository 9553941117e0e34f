//! Maps in map coordinates: one field (nodal on the mesh, or a raster) in a colour scale
//! over hillshaded terrain with contours, a colour bar with the field's units, axes in
//! metres, a scale bar, and structures (walls, buildings) and boulders on top.
//!
//! [`draw_map`] is the one function that draws every map the harness writes (depth,
//! speed, hazard rasters, the bed). A nodal field is interpolated linearly inside each
//! triangle at every pixel centre (the same interpolation as the ASCII grids), a raster
//! bilinearly between cell centres; the terrain's shade is computed at the nodes (or
//! cells) from the area-weighted slope and interpolated the same way, so neither shows
//! the mesh or the cells as blocks.
//!
//! # Layout
//! All sizes are fixed pixel counts ([`Layout`]), so [`MapPicture::frame`] tells exactly
//! which pixel shows which map point ([`Frame::to_pixel`]) and [`MapPicture::bar`] where
//! the colour bar is: tests read the picture back through them.

use super::picture::{
    draw_err, fmt_tick, nice_step, sub_area, ColourScale, Picture, Rgb, BLACK, FONT, WHITE,
};
use crate::mesh_io::HostMesh;
use crate::topo::AscGrid;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// A field to draw: values at the mesh nodes, or a raster.
#[derive(Copy, Clone, Debug)]
pub enum MapField<'a> {
    /// One value per node of `mesh`, linear inside each triangle; NaN = no value.
    Nodal {
        /// The mesh.
        mesh: &'a HostMesh,
        /// The nodal values.
        values: &'a [f64],
    },
    /// A raster; its NODATA cells and non-finite values have no value.
    Raster(&'a AscGrid),
}

impl MapField<'_> {
    /// Bounding box `(xmin, ymin, xmax, ymax)`, m.
    pub fn bbox(&self) -> (f64, f64, f64, f64) {
        match self {
            MapField::Nodal { mesh, .. } => mesh.bbox(),
            MapField::Raster(g) => {
                let h = 0.5 * g.cellsize;
                (
                    g.x_center - h,
                    g.y_center - h,
                    g.x_center + g.cellsize * (g.ncols as f64 - 1.0) + h,
                    g.y_center + g.cellsize * (g.nrows as f64 - 1.0) + h,
                )
            }
        }
    }
}

/// A polyline drawn on top of the map (a wall, a building outline, a barrier).
#[derive(Clone, Debug, PartialEq)]
pub struct MapLine {
    /// Vertices, m; a closed outline repeats its first vertex at the end.
    pub points: Vec<(f64, f64)>,
    /// Colour.
    pub colour: Rgb,
    /// Width, px.
    pub width_px: u32,
}

/// A boulder drawn as a disc at its true size (at least [`MIN_BOULDER_RADIUS_PX`]).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Boulder {
    /// Centre x, m.
    pub x: f64,
    /// Centre y, m.
    pub y: f64,
    /// Diameter, m.
    pub d: f64,
}

/// Smallest radius a boulder is drawn with, px.
pub const MIN_BOULDER_RADIUS_PX: f64 = 2.5;

/// What to draw: the field and its scale, and the layers under and over it.
#[derive(Clone, Debug)]
pub struct Map<'a> {
    /// The field.
    pub field: MapField<'a>,
    /// Its colour scale.
    pub scale: ColourScale,
    /// The quantity, as the colour bar names it (`maximum depth`).
    pub quantity: String,
    /// Its units (`m`, `m/s`, `kPa`, `s`).
    pub units: String,
    /// Title above the map.
    pub title: String,
    /// Bed elevation (m) to hillshade under the field; `None`: a plain grey bed.
    pub terrain: Option<MapField<'a>>,
    /// Contour interval of the terrain, m: `None` picks about a dozen contours over its
    /// range, `Some(0.0)` draws none.
    pub contour_m: Option<f64>,
    /// Boulders on top.
    pub boulders: Vec<Boulder>,
    /// Walls and structures on top.
    pub lines: Vec<MapLine>,
    /// Draw the field only where this field exceeds this value (the speed where the
    /// depth passed a threshold); `None`: wherever the scale gives it a colour.
    pub only_where: Option<(MapField<'a>, f64)>,
    /// Longest side of the map area, px.
    pub size_px: usize,
    /// Area to show `(xmin, ymin, xmax, ymax)`, m; `None`: the field's box plus a margin.
    pub extent: Option<(f64, f64, f64, f64)>,
}

impl<'a> Map<'a> {
    /// A map of `field` with no terrain, boulders or lines, 720 px on its longest side.
    pub fn new(field: MapField<'a>, scale: ColourScale, quantity: &str, units: &str) -> Self {
        Map {
            field,
            scale,
            quantity: quantity.into(),
            units: units.into(),
            title: String::new(),
            terrain: None,
            contour_m: None,
            boulders: Vec::new(),
            lines: Vec::new(),
            only_where: None,
            size_px: 720,
            extent: None,
        }
    }
}

/// Which pixels show which part of the map.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Frame {
    /// West edge, m.
    pub x0: f64,
    /// South edge, m.
    pub y0: f64,
    /// East edge, m.
    pub x1: f64,
    /// North edge, m.
    pub y1: f64,
    /// Left pixel column of the map area.
    pub left: usize,
    /// Top pixel row of the map area.
    pub top: usize,
    /// Width of the map area, px.
    pub width: usize,
    /// Height of the map area, px.
    pub height: usize,
}

impl Frame {
    /// Pixels per metre (the same along both axes).
    pub fn px_per_m(&self) -> f64 {
        self.width as f64 / (self.x1 - self.x0)
    }

    /// The picture position (px, continuous, from the top-left) of map point (x, y).
    pub fn to_pixel(&self, x: f64, y: f64) -> (f64, f64) {
        (
            self.left as f64 + (x - self.x0) / (self.x1 - self.x0) * self.width as f64,
            self.top as f64 + (self.y1 - y) / (self.y1 - self.y0) * self.height as f64,
        )
    }

    /// The map point at the centre of pixel (i, j) of the map area.
    pub fn centre_of(&self, i: usize, j: usize) -> (f64, f64) {
        (
            self.x0 + (i as f64 + 0.5) / self.width as f64 * (self.x1 - self.x0),
            self.y1 - (j as f64 + 0.5) / self.height as f64 * (self.y1 - self.y0),
        )
    }
}

/// Where the colour bar is and what it spans: row `top` shows `hi`, row
/// `top + height - 1` shows `lo`.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Bar {
    /// Left pixel column.
    pub left: usize,
    /// Top pixel row.
    pub top: usize,
    /// Width, px.
    pub width: usize,
    /// Height, px.
    pub height: usize,
    /// Value at the bottom.
    pub lo: f64,
    /// Value at the top.
    pub hi: f64,
}

/// A drawn map with its layout.
#[derive(Clone, Debug)]
pub struct MapPicture {
    /// The picture.
    pub picture: Picture,
    /// The map area.
    pub frame: Frame,
    /// The colour bar.
    pub bar: Bar,
}

/// Fixed pixel sizes of a map picture.
pub struct Layout;

impl Layout {
    /// Title band above the map, px.
    pub const TOP: usize = 36;
    /// Band left of the map for the y axis, px.
    pub const LEFT: usize = 70;
    /// Band below the map for the x axis, px.
    pub const BOTTOM: usize = 46;
    /// Gap between the map and the colour bar, px.
    pub const GAP: usize = 18;
    /// Colour bar width, px.
    pub const BAR: usize = 18;
    /// Band right of the bar for its ticks and label, px.
    pub const BAR_LABELS: usize = 92;
    /// Smallest side of the map area, px.
    pub const MIN_SIDE: usize = 180;
}

/// Light from the north-west, 45° above the horizon (unit vector towards the light).
const LIGHT: [f64; 3] = [-0.5, 0.5, std::f64::consts::FRAC_1_SQRT_2];

/// Shade of a flat bed (the light's vertical component).
const FLAT_SHADE: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// Background outside the domain.
const OUTSIDE: Rgb = [255, 255, 255];

/// The bed where no terrain is given.
const PLAIN_BED: Rgb = [228, 226, 220];

/// The map picture.
pub fn draw_map(map: &Map<'_>) -> Result<MapPicture, String> {
    let frame = frame_for(map);
    let bar = Bar {
        left: frame.left + frame.width + Layout::GAP,
        top: frame.top,
        width: Layout::BAR,
        height: frame.height,
        lo: map.scale.lo,
        hi: map.scale.hi,
    };
    let width = bar.left + bar.width + Layout::BAR_LABELS;
    let height = frame.top + frame.height + Layout::BOTTOM;
    let mut pic = Picture::new(width, height);
    pic.draw(|root| axes(root, map, &frame, &bar))?;
    paint_field(&mut pic, map, &frame);
    paint_bar(&mut pic, &map.scale, &bar);
    for b in &map.boulders {
        let (cx, cy) = frame.to_pixel(b.x, b.y);
        let r = (0.5 * b.d * frame.px_per_m()).max(MIN_BOULDER_RADIUS_PX);
        let clip = (frame.left, frame.top, frame.width, frame.height);
        pic.disc(cx, cy, r, [250, 250, 250], BLACK, 1.2, clip);
    }
    pic.draw(|root| overlays(root, map, &frame, &bar))?;
    Ok(MapPicture {
        picture: pic,
        frame,
        bar,
    })
}

/// The map area: the extent (padded field box by default) scaled so its longest side is
/// `size_px`, widened to [`Layout::MIN_SIDE`] along a short side without distortion.
fn frame_for(map: &Map<'_>) -> Frame {
    let (mut x0, mut y0, mut x1, mut y1) = map.extent.unwrap_or_else(|| {
        let (a, b, c, d) = map.field.bbox();
        let pad = 0.02 * (c - a).max(d - b);
        (a - pad, b - pad, c + pad, d + pad)
    });
    if !(x1 - x0 > 0.0) || !(x1 - x0).is_finite() {
        (x0, x1) = (x0.min(0.0), x0.min(0.0) + 1.0);
    }
    if !(y1 - y0 > 0.0) || !(y1 - y0).is_finite() {
        (y0, y1) = (y0.min(0.0), y0.min(0.0) + 1.0);
    }
    let size = map.size_px.max(Layout::MIN_SIDE) as f64;
    let ppm = size / (x1 - x0).max(y1 - y0);
    let mut w = ((x1 - x0) * ppm).round().max(1.0) as usize;
    let mut h = ((y1 - y0) * ppm).round().max(1.0) as usize;
    // A short side widens the shown extent, so a metre is as long across as along.
    if w < Layout::MIN_SIDE {
        let grow = (Layout::MIN_SIDE as f64 / ppm - (x1 - x0)) / 2.0;
        (x0, x1, w) = (x0 - grow, x1 + grow, Layout::MIN_SIDE);
    }
    if h < Layout::MIN_SIDE {
        let grow = (Layout::MIN_SIDE as f64 / ppm - (y1 - y0)) / 2.0;
        (y0, y1, h) = (y0 - grow, y1 + grow, Layout::MIN_SIDE);
    }
    // The rounded pixel counts set the metres shown, so both axes keep one scale.
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let (hw, hh) = (0.5 * w as f64 / ppm, 0.5 * h as f64 / ppm);
    Frame {
        x0: cx - hw,
        y0: cy - hh,
        x1: cx + hw,
        y1: cy + hh,
        left: Layout::LEFT,
        top: Layout::TOP,
        width: w,
        height: h,
    }
}

/// Title, axes in metres and the colour bar's ticks and label.
fn axes<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    map: &Map<'_>,
    frame: &Frame,
    bar: &Bar,
) -> Result<(), String> {
    root.fill(&WHITE_C).map_err(draw_err)?;
    let title = TextStyle::from((FONT, 17).into_font()).pos(Pos::new(HPos::Left, VPos::Center));
    root.draw_text(
        &map.title,
        &title,
        (frame.left as i32, (Layout::TOP / 2) as i32),
    )
    .map_err(draw_err)?;
    // The y-axis title is drawn at the left edge of its band: a margin keeps it whole.
    let margin = 12;
    let area = sub_area(
        root,
        margin,
        frame.top,
        frame.left + frame.width - margin,
        frame.height + Layout::BOTTOM,
    );
    let mut chart = ChartBuilder::on(&area)
        .y_label_area_size((Layout::LEFT - margin) as u32)
        .x_label_area_size(Layout::BOTTOM as u32)
        .build_cartesian_2d(frame.x0..frame.x1, frame.y0..frame.y1)
        .map_err(draw_err)?;
    let xs = nice_step(frame.x1 - frame.x0, 6);
    let ys = nice_step(frame.y1 - frame.y0, 6);
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(((frame.x1 - frame.x0) / xs) as usize + 2)
        .y_labels(((frame.y1 - frame.y0) / ys) as usize + 2)
        .x_label_formatter(&|v| fmt_tick(*v, xs))
        .y_label_formatter(&|v| fmt_tick(*v, ys))
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 14))
        .x_desc("x (m)")
        .y_desc("y (m)")
        .draw()
        .map_err(draw_err)?;
    // The colour bar's ticks, on its right: a 5 px mark and the value.
    let bs = nice_step(bar.hi - bar.lo, 5);
    let first = (bar.lo / bs).ceil() as i64;
    let last = (bar.hi / bs + 1e-9).floor() as i64;
    let tick = TextStyle::from((FONT, 13).into_font()).pos(Pos::new(HPos::Left, VPos::Center));
    for k in first..=last.min(first + 50) {
        let v = k as f64 * bs;
        let t = (v - bar.lo) / (bar.hi - bar.lo);
        let y = (bar.top as f64 + (1.0 - t) * (bar.height - 1) as f64).round() as i32;
        let x = (bar.left + bar.width) as i32;
        root.draw(&PathElement::new(vec![(x, y), (x + 5, y)], BLACK_C))
            .map_err(draw_err)?;
        root.draw_text(&fmt_tick(v, bs), &tick, (x + 9, y))
            .map_err(draw_err)?;
    }
    let label = format!("{} ({})", map.quantity, map.units);
    let style = TextStyle::from((FONT, 14).into_font())
        .transform(FontTransform::Rotate270)
        .pos(Pos::new(HPos::Center, VPos::Center));
    let lx = (bar.left + bar.width + Layout::BAR_LABELS - 14) as i32;
    root.draw_text(&label, &style, (lx, (bar.top + bar.height / 2) as i32))
        .map_err(draw_err)?;
    Ok(())
}

const WHITE_C: RGBColor = RGBColor(WHITE[0], WHITE[1], WHITE[2]);

fn rgb(c: Rgb) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

/// Walls and structures, the frames of the map and the bar, the scale bar and the
/// contour note.
fn overlays<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    map: &Map<'_>,
    frame: &Frame,
    bar: &Bar,
) -> Result<(), String> {
    let clip = sub_area(root, frame.left, frame.top, frame.width, frame.height);
    for line in &map.lines {
        let pts: Vec<(i32, i32)> = line
            .points
            .iter()
            .map(|&(x, y)| {
                let (px, py) = frame.to_pixel(x, y);
                (
                    (px - frame.left as f64).round() as i32,
                    (py - frame.top as f64).round() as i32,
                )
            })
            .collect();
        let style = rgb(line.colour).stroke_width(line.width_px);
        clip.draw(&PathElement::new(pts, style)).map_err(draw_err)?;
    }
    let edge = BLACK_C.stroke_width(1);
    for (l, t, w, h) in [
        (frame.left, frame.top, frame.width, frame.height),
        (bar.left, bar.top, bar.width, bar.height),
    ] {
        let (l, t) = (l as i32 - 1, t as i32 - 1);
        root.draw(&Rectangle::new(
            [(l, t), (l + w as i32 + 1, t + h as i32 + 1)],
            edge,
        ))
        .map_err(draw_err)?;
    }
    scale_bar(root, frame)?;
    if let Some(dz) = contour_interval(map) {
        let note = format!("contours every {} m", fmt_tick(dz, dz));
        let style =
            TextStyle::from((FONT, 12).into_font()).pos(Pos::new(HPos::Right, VPos::Center));
        let x = (bar.left + bar.width + Layout::BAR_LABELS - 4) as i32;
        let y = (frame.top + frame.height + Layout::BOTTOM / 2 + 6) as i32;
        root.draw_text(&note, &style, (x, y)).map_err(draw_err)?;
    }
    Ok(())
}

const BLACK_C: RGBColor = RGBColor(0, 0, 0);

/// A scale bar in the map's lower-left corner: about a fifth of the width, a round
/// length, two black and white halves on a white box, its length above.
fn scale_bar<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    frame: &Frame,
) -> Result<(), String> {
    let len_m = nice_step(0.2 * (frame.x1 - frame.x0), 1);
    let len_px = (len_m * frame.px_per_m()).round() as i32;
    let (x, y) = (
        frame.left as i32 + 12,
        (frame.top + frame.height) as i32 - 12,
    );
    let text = if len_m >= 1000.0 {
        format!("{} km", fmt_tick(len_m / 1000.0, len_m / 1000.0))
    } else {
        format!("{} m", fmt_tick(len_m, len_m))
    };
    let boxed = [(x - 6, y - 28), (x + len_px.max(40) + 6, y + 6)];
    root.draw(&Rectangle::new(boxed, WHITE_C.mix(0.85).filled()))
        .map_err(draw_err)?;
    let half = len_px / 2;
    root.draw(&Rectangle::new(
        [(x, y - 6), (x + half, y)],
        BLACK_C.filled(),
    ))
    .map_err(draw_err)?;
    root.draw(&Rectangle::new([(x, y - 6), (x + len_px, y)], BLACK_C))
        .map_err(draw_err)?;
    let style = TextStyle::from((FONT, 12).into_font()).pos(Pos::new(HPos::Left, VPos::Bottom));
    root.draw_text(&text, &style, (x, y - 9))
        .map_err(draw_err)?;
    Ok(())
}

/// The contour interval drawn, m (`None`: no contours).
fn contour_interval(map: &Map<'_>) -> Option<f64> {
    let terrain = map.terrain?;
    match map.contour_m {
        Some(dz) if dz > 0.0 && dz.is_finite() => Some(dz),
        Some(_) => None,
        None => {
            let vals: &[f64] = match terrain {
                MapField::Nodal { values, .. } => values,
                MapField::Raster(g) => &g.data,
            };
            let nodata = match terrain {
                MapField::Raster(g) => g.nodata,
                MapField::Nodal { .. } => f64::NAN,
            };
            let (lo, hi) = vals
                .iter()
                .filter(|v| v.is_finite() && **v != nodata)
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                    (a.min(v), b.max(v))
                });
            let span = hi - lo;
            (span > 1e-9 * hi.abs().max(1.0) && span.is_finite()).then(|| nice_step(span, 12))
        }
    }
}

/// Values of a field at the centres of the map area's pixels, row by row from the top;
/// `None` outside the field (outside the mesh or the raster).
fn sample(field: &MapField<'_>, frame: &Frame) -> Vec<Option<f64>> {
    let mut out = vec![None; frame.width * frame.height];
    match field {
        MapField::Nodal { mesh, values } => {
            for (t, tri) in mesh.triangles.iter().enumerate() {
                let p = tri.map(|i| {
                    let (px, py) = frame.to_pixel(mesh.x[i as usize], mesh.y[i as usize]);
                    (px - frame.left as f64, py - frame.top as f64)
                });
                let lo = |v: f64| v.floor().max(0.0) as usize;
                let i0 = lo(p[0].0.min(p[1].0).min(p[2].0));
                let j0 = lo(p[0].1.min(p[1].1).min(p[2].1));
                let i1 = (p[0].0.max(p[1].0).max(p[2].0).ceil().max(0.0) as usize).min(frame.width);
                let j1 =
                    (p[0].1.max(p[1].1).max(p[2].1).ceil().max(0.0) as usize).min(frame.height);
                for j in j0..j1 {
                    for i in i0..i1 {
                        let k = j * frame.width + i;
                        if out[k].is_some() {
                            continue;
                        }
                        let (x, y) = frame.centre_of(i, j);
                        let w = mesh.barycentric(t, x, y);
                        if w.iter().all(|&v| v >= -1e-9) {
                            let v: f64 = (0..3).map(|n| w[n] * values[tri[n] as usize]).sum();
                            out[k] = Some(v);
                        }
                    }
                }
            }
        }
        MapField::Raster(g) => {
            for j in 0..frame.height {
                for i in 0..frame.width {
                    let (x, y) = frame.centre_of(i, j);
                    out[j * frame.width + i] = raster_at(g, x, y);
                }
            }
        }
    }
    out
}

/// A raster's value at (x, y): bilinear between the four nearest cell centres where all
/// four hold values, else the value of the cell holding the point (NaN for NODATA);
/// `None` outside the raster.
fn raster_at(g: &AscGrid, x: f64, y: f64) -> Option<f64> {
    let fx = (x - g.x_center) / g.cellsize;
    let fy = (y - g.y_center) / g.cellsize;
    if !(fx >= -0.5 && fx < g.ncols as f64 - 0.5 && fy >= -0.5 && fy < g.nrows as f64 - 0.5) {
        return None;
    }
    match g.sample(x, y) {
        Ok(v) => Some(v),
        Err(_) => {
            let i = (fx.round().max(0.0) as usize).min(g.ncols - 1);
            let j = (fy.round().max(0.0) as usize).min(g.nrows - 1);
            let v = g.at(i, j);
            Some(if v == g.nodata { f64::NAN } else { v })
        }
    }
}

/// Shade of a bed with slope (gx, gy) = ∇z under [`LIGHT`]: cos of the angle between the
/// surface normal and the light, 0 in its own shadow.
fn shade(gx: f64, gy: f64) -> f64 {
    let n = libm::sqrt(gx * gx + gy * gy + 1.0);
    ((-gx * LIGHT[0] - gy * LIGHT[1] + LIGHT[2]) / n).max(0.0)
}

/// The shade of a terrain field, as a field of the same kind: at each node from the
/// area-weighted mean slope of its triangles, at each cell from central differences.
fn shade_of(terrain: &MapField<'_>) -> (Vec<f64>, Option<AscGrid>) {
    match terrain {
        MapField::Nodal { mesh, values } => {
            let n = mesh.x.len();
            let (mut gx, mut gy, mut wsum) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            for tri in &mesh.triangles {
                let [a, b, c] = tri.map(|i| i as usize);
                let area2 = (mesh.x[b] - mesh.x[a]) * (mesh.y[c] - mesh.y[a])
                    - (mesh.x[c] - mesh.x[a]) * (mesh.y[b] - mesh.y[a]);
                if area2 == 0.0 {
                    continue;
                }
                let (dzb, dzc) = (values[b] - values[a], values[c] - values[a]);
                let sx = (dzb * (mesh.y[c] - mesh.y[a]) - dzc * (mesh.y[b] - mesh.y[a])) / area2;
                let sy = (dzc * (mesh.x[b] - mesh.x[a]) - dzb * (mesh.x[c] - mesh.x[a])) / area2;
                let w = 0.5 * area2.abs();
                for v in [a, b, c] {
                    gx[v] += w * sx;
                    gy[v] += w * sy;
                    wsum[v] += w;
                }
            }
            let s = (0..n)
                .map(|v| {
                    if wsum[v] > 0.0 {
                        shade(gx[v] / wsum[v], gy[v] / wsum[v])
                    } else {
                        FLAT_SHADE
                    }
                })
                .collect();
            (s, None)
        }
        MapField::Raster(g) => {
            let mut s = (*g).clone();
            let ok = |v: f64| v != g.nodata && v.is_finite();
            for j in 0..g.nrows {
                for i in 0..g.ncols {
                    let z = g.at(i, j);
                    if !ok(z) {
                        continue;
                    }
                    let d = |a: (usize, usize), b: (usize, usize), n: f64| {
                        let (za, zb) = (g.at(a.0, a.1), g.at(b.0, b.1));
                        if ok(za) && ok(zb) && n > 0.0 {
                            (zb - za) / (n * g.cellsize)
                        } else {
                            0.0
                        }
                    };
                    let (il, ir) = (i.saturating_sub(1), (i + 1).min(g.ncols - 1));
                    let (jl, jr) = (j.saturating_sub(1), (j + 1).min(g.nrows - 1));
                    let gx = d((il, j), (ir, j), (ir - il) as f64);
                    let gy = d((i, jl), (i, jr), (jr - jl) as f64);
                    s.set(i, j, shade(gx, gy));
                }
            }
            (Vec::new(), Some(s))
        }
    }
}

fn scaled(c: Rgb, f: f64) -> Rgb {
    c.map(|v| (v as f64 * f).round().clamp(0.0, 255.0) as u8)
}

/// The map area's pixels: terrain (shade and contours) or the plain bed, the field's
/// colour over it, blank outside.
fn paint_field(pic: &mut Picture, map: &Map<'_>, frame: &Frame) {
    let mut values = sample(&map.field, frame);
    if let Some((mask, above)) = &map.only_where {
        for (v, m) in values.iter_mut().zip(sample(mask, frame)) {
            if !m.is_some_and(|m| m > *above) {
                *v = v.map(|_| f64::NAN);
            }
        }
    }
    let (shade_px, z_px) = match &map.terrain {
        Some(t) => {
            let (nodal, raster) = shade_of(t);
            let sf = match (t, &raster) {
                (MapField::Nodal { mesh, .. }, _) => MapField::Nodal {
                    mesh,
                    values: &nodal,
                },
                (_, Some(g)) => MapField::Raster(g),
                (MapField::Raster(g), None) => MapField::Raster(g),
            };
            (Some(sample(&sf, frame)), Some(sample(t, frame)))
        }
        None => (None, None),
    };
    let dz = contour_interval(map);
    let level = |k: usize| -> Option<f64> {
        let z = z_px.as_ref()?[k]?;
        let dz = dz?;
        z.is_finite().then(|| (z / dz).floor())
    };
    let (w, h) = (frame.width, frame.height);
    for j in 0..h {
        for i in 0..w {
            let k = j * w + i;
            let s = shade_px.as_ref().map(|s| s[k]);
            let inside = match s {
                Some(s) => s.is_some() || values[k].is_some(),
                None => values[k].is_some(),
            };
            if !inside {
                pic.set((frame.left + i) as i64, (frame.top + j) as i64, OUTSIDE);
                continue;
            }
            let s = s.flatten().filter(|v| v.is_finite()).unwrap_or(FLAT_SHADE);
            let contour = level(k).is_some_and(|l| {
                (i + 1 < w && level(k + 1).is_some_and(|m| m != l))
                    || (j + 1 < h && level(k + w).is_some_and(|m| m != l))
            });
            let relief = if shade_px.is_some() {
                0.8 + 0.2 * (s / FLAT_SHADE)
            } else {
                1.0
            };
            let c = match values[k].and_then(|v| map.scale.colour(v)) {
                Some(c) => scaled(c, if contour { 0.86 * relief } else { relief }),
                None if shade_px.is_some() => {
                    let g = (40.0 + 215.0 * s).min(255.0);
                    let base = [g, g * 0.98, g * 0.94].map(|v| v.round() as u8);
                    if contour {
                        scaled(base, 0.7)
                    } else {
                        base
                    }
                }
                None => PLAIN_BED,
            };
            pic.set((frame.left + i) as i64, (frame.top + j) as i64, c);
        }
    }
}

/// The colour bar's gradient: `hi` at the top row, `lo` at the bottom one.
fn paint_bar(pic: &mut Picture, scale: &ColourScale, bar: &Bar) {
    for r in 0..bar.height {
        let t = 1.0 - r as f64 / (bar.height - 1).max(1) as f64;
        let c = scale.ramp.at(t);
        for i in 0..bar.width {
            pic.set((bar.left + i) as i64, (bar.top + r) as i64, c);
        }
    }
}

/// Wall lines of a mesh: every boundary edge whose tag has no condition other than a
/// wall in `boundaries` (untagged edges and unlisted tags are walls), 2 px black.
pub fn wall_lines(mesh: &HostMesh, boundaries: &[crate::scene::Boundary]) -> Vec<MapLine> {
    use crate::scene::BoundaryCondition;
    let open: std::collections::BTreeSet<u32> = boundaries
        .iter()
        .filter(|b| !matches!(b.condition, BoundaryCondition::Wall { .. }))
        .map(|b| b.tag)
        .collect();
    let tag: std::collections::BTreeMap<(u32, u32), u32> = mesh
        .boundary
        .iter()
        .map(|&(a, b, t)| ((a.min(b), a.max(b)), t))
        .collect();
    mesh.boundary_edges()
        .into_iter()
        .filter(|&(a, b)| {
            tag.get(&(a.min(b), a.max(b)))
                .is_none_or(|t| !open.contains(t))
        })
        .map(|(a, b)| MapLine {
            points: [a, b]
                .map(|i| (mesh.x[i as usize], mesh.y[i as usize]))
                .to_vec(),
            colour: BLACK,
            width_px: 2,
        })
        .collect()
}

/// The depth map of a scene's mesh: nodal depth `h` (m) in viridis from 0 to `top_m`
/// (`None`: the largest depth), clear at or below `dry_m`, over the hillshaded bed, with
/// the walls and the boulders.
pub fn depth_map<'a>(
    scene_mesh: &'a HostMesh,
    boundaries: &[crate::scene::Boundary],
    h: &'a [f64],
    dry_m: f64,
    top_m: Option<f64>,
    boulders: Vec<Boulder>,
) -> Map<'a> {
    let mut scale = ColourScale::spanning(super::picture::Ramp::Viridis, 0.0, h, Some(dry_m));
    if let Some(t) = top_m.filter(|t| *t > 0.0) {
        scale.hi = t;
    }
    let mut m = Map::new(
        MapField::Nodal {
            mesh: scene_mesh,
            values: h,
        },
        scale,
        "depth",
        "m",
    );
    m.terrain = Some(MapField::Nodal {
        mesh: scene_mesh,
        values: &scene_mesh.z,
    });
    m.lines = wall_lines(scene_mesh, boundaries);
    m.boulders = boulders;
    m
}
