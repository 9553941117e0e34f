//! PNG pictures drawn by a small built-in rasteriser: the depth map with particles and
//! a line plot (e.g. front position against time) with ticks and labels in a 3×5 bitmap
//! font. Encoded with the `png` crate, 8-bit RGB. Deterministic: the same inputs give
//! the same bytes.

use crate::error::{InputError, Result};
use crate::mesh_io::HostMesh;
use std::path::Path;

/// An RGB colour.
pub type Rgb = [u8; 3];

/// White.
pub const WHITE: Rgb = [255, 255, 255];
/// Black.
pub const BLACK: Rgb = [0, 0, 0];
/// Light grey for dry bed.
pub const DRY: Rgb = [222, 214, 200];

/// Line colours used in turn by [`line_plot`].
pub const PALETTE: [Rgb; 6] = [
    [31, 119, 180],
    [214, 39, 40],
    [44, 160, 44],
    [255, 127, 14],
    [148, 103, 189],
    [23, 190, 207],
];

/// An RGB picture.
#[derive(Clone, Debug, PartialEq)]
pub struct Canvas {
    /// Width, px.
    pub width: usize,
    /// Height, px.
    pub height: usize,
    /// Pixels, row by row from the top.
    pub pixels: Vec<Rgb>,
}

/// 3×5 glyphs, rows from the top, `#` = ink. Lower-case letters draw as capitals.
const GLYPHS: &[(char, [&str; 5])] = &[
    ('0', ["###", "#.#", "#.#", "#.#", "###"]),
    ('1', [".#.", "##.", ".#.", ".#.", "###"]),
    ('2', ["###", "..#", "###", "#..", "###"]),
    ('3', ["###", "..#", "###", "..#", "###"]),
    ('4', ["#.#", "#.#", "###", "..#", "..#"]),
    ('5', ["###", "#..", "###", "..#", "###"]),
    ('6', ["###", "#..", "###", "#.#", "###"]),
    ('7', ["###", "..#", "..#", "..#", "..#"]),
    ('8', ["###", "#.#", "###", "#.#", "###"]),
    ('9', ["###", "#.#", "###", "..#", "###"]),
    ('.', ["...", "...", "...", "...", ".#."]),
    (',', ["...", "...", "...", ".#.", "#.."]),
    ('-', ["...", "...", "###", "...", "..."]),
    ('+', ["...", ".#.", "###", ".#.", "..."]),
    ('=', ["...", "###", "...", "###", "..."]),
    ('_', ["...", "...", "...", "...", "###"]),
    ('(', [".#.", "#..", "#..", "#..", ".#."]),
    (')', [".#.", "..#", "..#", "..#", ".#."]),
    ('/', ["..#", "..#", ".#.", "#..", "#.."]),
    (':', ["...", ".#.", "...", ".#.", "..."]),
    ('%', ["#.#", "..#", ".#.", "#..", "#.#"]),
    ('A', [".#.", "#.#", "###", "#.#", "#.#"]),
    ('B', ["##.", "#.#", "##.", "#.#", "##."]),
    ('C', [".##", "#..", "#..", "#..", ".##"]),
    ('D', ["##.", "#.#", "#.#", "#.#", "##."]),
    ('E', ["###", "#..", "##.", "#..", "###"]),
    ('F', ["###", "#..", "##.", "#..", "#.."]),
    ('G', [".##", "#..", "#.#", "#.#", ".##"]),
    ('H', ["#.#", "#.#", "###", "#.#", "#.#"]),
    ('I', ["###", ".#.", ".#.", ".#.", "###"]),
    ('J', ["..#", "..#", "..#", "#.#", ".#."]),
    ('K', ["#.#", "#.#", "##.", "#.#", "#.#"]),
    ('L', ["#..", "#..", "#..", "#..", "###"]),
    ('M', ["#.#", "###", "###", "#.#", "#.#"]),
    ('N', ["##.", "#.#", "#.#", "#.#", "#.#"]),
    ('O', [".#.", "#.#", "#.#", "#.#", ".#."]),
    ('P', ["##.", "#.#", "##.", "#..", "#.."]),
    ('Q', [".#.", "#.#", "#.#", "##.", ".##"]),
    ('R', ["##.", "#.#", "##.", "#.#", "#.#"]),
    ('S', [".##", "#..", ".#.", "..#", "##."]),
    ('T', ["###", ".#.", ".#.", ".#.", ".#."]),
    ('U', ["#.#", "#.#", "#.#", "#.#", "###"]),
    ('V', ["#.#", "#.#", "#.#", "#.#", ".#."]),
    ('W', ["#.#", "#.#", "###", "###", "#.#"]),
    ('X', ["#.#", "#.#", ".#.", "#.#", "#.#"]),
    ('Y', ["#.#", "#.#", ".#.", ".#.", ".#."]),
    ('Z', ["###", "..#", ".#.", "#..", "###"]),
];

fn glyph(c: char) -> Option<&'static [&'static str; 5]> {
    let c = c.to_ascii_uppercase();
    GLYPHS.iter().find(|g| g.0 == c).map(|g| &g.1)
}

impl Canvas {
    /// A canvas filled with `bg`.
    pub fn new(width: usize, height: usize, bg: Rgb) -> Self {
        Canvas {
            width,
            height,
            pixels: vec![bg; width * height],
        }
    }

    /// Sets a pixel (ignored outside the canvas).
    pub fn set(&mut self, x: i64, y: i64, c: Rgb) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            self.pixels[y as usize * self.width + x as usize] = c;
        }
    }

    /// The pixel at (x, y).
    pub fn get(&self, x: usize, y: usize) -> Rgb {
        self.pixels[y * self.width + x]
    }

    /// Fills a rectangle.
    pub fn rect(&mut self, x0: i64, y0: i64, w: i64, h: i64, c: Rgb) {
        for y in y0..y0 + h {
            for x in x0..x0 + w {
                self.set(x, y, c);
            }
        }
    }

    /// A straight line (Bresenham), `thick` px wide.
    pub fn line(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, c: Rgb, thick: i64) {
        let (dx, dy) = ((x1 - x0).abs(), -(y1 - y0).abs());
        let (sx, sy) = (if x0 < x1 { 1 } else { -1 }, if y0 < y1 { 1 } else { -1 });
        let (mut x, mut y, mut err) = (x0, y0, dx + dy);
        let r = thick / 2;
        // The loop ends at (x1, y1); the bound guards against overflowed inputs.
        for _ in 0..=(dx - dy + 1).min(1 << 20) {
            self.rect(x - r, y - r, thick, thick, c);
            if x == x1 && y == y1 {
                break;
            }
            let e2 = 2 * err;
            if e2 >= dy {
                err += dy;
                x += sx;
            }
            if e2 <= dx {
                err += dx;
                y += sy;
            }
        }
    }

    /// A filled disc. Only the part of its bounding box that lies on the canvas is
    /// visited, so a disc far larger than the picture (a boulder wider than the domain)
    /// costs no more than the picture's pixels.
    pub fn disc(&mut self, cx: f64, cy: f64, r: f64, c: Rgb) {
        let r2 = r * r;
        let (w, h) = (self.width as f64, self.height as f64);
        let (x0, x1) = ((cx - r).floor().max(0.0), (cx + r).ceil().min(w - 1.0));
        let (y0, y1) = ((cy - r).floor().max(0.0), (cy + r).ceil().min(h - 1.0));
        if !(x0 <= x1 && y0 <= y1) {
            return;
        }
        for y in y0 as i64..=y1 as i64 {
            for x in x0 as i64..=x1 as i64 {
                let (dx, dy) = (x as f64 + 0.5 - cx, y as f64 + 0.5 - cy);
                if dx * dx + dy * dy <= r2 {
                    self.set(x, y, c);
                }
            }
        }
    }

    /// Text in the 3×5 font at `scale` px per font pixel; (x, y) is the top-left corner.
    /// Characters without a glyph draw as blanks. Returns the width drawn, px.
    pub fn text(&mut self, x: i64, y: i64, s: &str, scale: i64, c: Rgb) -> i64 {
        let mut cx = x;
        for ch in s.chars() {
            if let Some(g) = glyph(ch) {
                for (r, row) in g.iter().enumerate() {
                    for (k, b) in row.bytes().enumerate() {
                        if b == b'#' {
                            self.rect(cx + k as i64 * scale, y + r as i64 * scale, scale, scale, c);
                        }
                    }
                }
            }
            cx += 4 * scale;
        }
        cx - x
    }

    /// The PNG bytes.
    pub fn encode(&self) -> std::result::Result<Vec<u8>, String> {
        let mut out = Vec::new();
        {
            let mut enc = ::png::Encoder::new(&mut out, self.width as u32, self.height as u32);
            enc.set_color(::png::ColorType::Rgb);
            enc.set_depth(::png::BitDepth::Eight);
            let mut w = enc.write_header().map_err(|e| e.to_string())?;
            let flat: Vec<u8> = self.pixels.iter().flatten().copied().collect();
            w.write_image_data(&flat).map_err(|e| e.to_string())?;
            w.finish().map_err(|e| e.to_string())?;
        }
        Ok(out)
    }

    /// Writes the PNG atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        let bytes = self
            .encode()
            .map_err(|e| InputError::file(path, format!("cannot encode PNG: {e}")))?;
        super::write_atomic(path, &bytes)
    }
}

/// Width of `s` in the font at `scale`, px.
pub fn text_width(s: &str, scale: i64) -> i64 {
    4 * scale * s.chars().count() as i64 - scale
}

/// A perceptual blue–green–yellow scale (viridis stops), `t` in [0, 1].
pub fn colour_scale(t: f64) -> Rgb {
    const STOPS: [Rgb; 5] = [
        [68, 1, 84],
        [59, 82, 139],
        [33, 145, 140],
        [94, 201, 98],
        [253, 231, 37],
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let f = t * (STOPS.len() - 1) as f64;
    let k = (f.floor() as usize).min(STOPS.len() - 2);
    let w = f - k as f64;
    let mix = |a: u8, b: u8| (a as f64 + w * (b as f64 - a as f64)).round() as u8;
    let (a, b) = (STOPS[k], STOPS[k + 1]);
    [mix(a[0], b[0]), mix(a[1], b[1]), mix(a[2], b[2])]
}

/// A particle dot of the depth map: position (m) and diameter (m).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Dot {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// Diameter, m (drawn to scale, at least 3 px across).
    pub d: f64,
}

/// Options of [`depth_map`].
#[derive(Clone, Debug, PartialEq)]
pub struct DepthMapOptions {
    /// Width of the map area, px (the height follows the mesh's aspect ratio).
    pub width: usize,
    /// Depth at or below which a node is drawn as dry bed, m.
    pub dry_depth: f64,
    /// Top of the colour scale, m (`None`: the largest depth).
    pub max_depth: Option<f64>,
    /// Title drawn above the map.
    pub title: String,
    /// Label under the colour bar.
    pub bar_label: String,
}

impl Default for DepthMapOptions {
    fn default() -> Self {
        DepthMapOptions {
            width: 800,
            dry_depth: 1e-4,
            max_depth: None,
            title: String::new(),
            bar_label: "H (M)".into(),
        }
    }
}

fn fmt_tick(v: f64, step: f64) -> String {
    let dec = if step > 0.0 && step.is_finite() {
        (-libm::log10(step).floor()).max(0.0) as usize
    } else {
        0
    };
    let s = format!("{v:.dec$}");
    if s.starts_with('-') && s.trim_start_matches(['-', '0', '.']).is_empty() {
        s[1..].to_string()
    } else {
        s
    }
}

/// The depth map: nodal depth `h` (m) linearly interpolated in each triangle, dry bed
/// grey, outside the mesh white, particles as black dots, a colour bar with its range.
/// Any nodal field ≥ 0 can be drawn the same way (set `bar_label`), e.g. the bed z.
pub fn depth_map(mesh: &HostMesh, h: &[f64], dots: &[Dot], opt: &DepthMapOptions) -> Canvas {
    let (x0, y0, x1, y1) = mesh.bbox();
    let w = opt.width.max(50);
    let (wx, wy) = ((x1 - x0).max(1e-300), (y1 - y0).max(1e-300));
    let scale = w as f64 / wx; // px per m
    let mh = ((wy * scale).round() as usize).max(1);
    let (pad, bar) = (24usize, 90usize);
    let top = if opt.title.is_empty() { pad } else { pad + 16 };
    let mut c = Canvas::new(w + 2 * pad + bar, mh + top + pad, WHITE);
    let hmax = opt
        .max_depth
        .unwrap_or_else(|| {
            h.iter()
                .copied()
                .filter(|v| v.is_finite())
                .fold(0.0, f64::max)
        })
        .max(opt.dry_depth * 2.0);
    // Rasterise: pixel centres tested against each triangle's box.
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let xs = tri.map(|i| (mesh.x[i as usize] - x0) * scale);
        let ys = tri.map(|i| (y1 - mesh.y[i as usize]) * scale);
        let px0 = xs[0].min(xs[1]).min(xs[2]).floor().max(0.0) as usize;
        let px1 = (xs[0].max(xs[1]).max(xs[2]).ceil() as usize).min(w - 1);
        let py0 = ys[0].min(ys[1]).min(ys[2]).floor().max(0.0) as usize;
        let py1 = (ys[0].max(ys[1]).max(ys[2]).ceil() as usize).min(mh - 1);
        for py in py0..=py1 {
            for px in px0..=px1 {
                let (mx, my) = (
                    x0 + (px as f64 + 0.5) / scale,
                    y1 - (py as f64 + 0.5) / scale,
                );
                let wts = mesh.barycentric(t, mx, my);
                if wts.iter().all(|&v| v >= -1e-9) {
                    let d: f64 = (0..3).map(|k| wts[k] * h[tri[k] as usize]).sum();
                    let col = if d > opt.dry_depth {
                        colour_scale(d / hmax)
                    } else {
                        DRY
                    };
                    c.set((pad + px) as i64, (top + py) as i64, col);
                }
            }
        }
    }
    for dot in dots {
        let (px, py) = (
            (dot.x - x0) * scale + pad as f64,
            (y1 - dot.y) * scale + top as f64,
        );
        c.disc(px, py, (0.5 * dot.d * scale).max(1.5), BLACK);
    }
    // Frame, colour bar and labels.
    let (fx, fy) = (pad as i64 - 1, top as i64 - 1);
    for (a, b, cc, d) in [
        (fx, fy, fx + w as i64 + 1, fy),
        (
            fx,
            fy + mh as i64 + 1,
            fx + w as i64 + 1,
            fy + mh as i64 + 1,
        ),
        (fx, fy, fx, fy + mh as i64 + 1),
        (fx + w as i64 + 1, fy, fx + w as i64 + 1, fy + mh as i64 + 1),
    ] {
        c.line(a, b, cc, d, BLACK, 1);
    }
    let bx = (w + pad + 16) as i64;
    let bh = mh.clamp(40, 400) as i64;
    for k in 0..bh {
        let col = colour_scale(1.0 - k as f64 / (bh - 1).max(1) as f64);
        c.rect(bx, top as i64 + k, 14, 1, col);
    }
    let step = hmax / 4.0;
    c.text(bx + 18, top as i64, &fmt_tick(hmax, step / 10.0), 2, BLACK);
    c.text(bx + 18, top as i64 + bh - 10, &fmt_tick(0.0, 1.0), 2, BLACK);
    c.text(bx, top as i64 + bh + 6, &opt.bar_label, 2, BLACK);
    if !opt.title.is_empty() {
        c.text(pad as i64, 6, &opt.title, 2, BLACK);
    }
    c
}

/// One line of a [`line_plot`].
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Points (x, y) in data units; non-finite points break the line.
    pub points: Vec<(f64, f64)>,
}

/// Ticks at 1, 2 or 5 × 10^k covering [lo, hi], about `n` of them.
pub fn nice_ticks(lo: f64, hi: f64, n: usize) -> (Vec<f64>, f64) {
    let span = (hi - lo).abs().max(1e-300);
    let raw = span / n.max(1) as f64;
    let mag = libm::pow(10.0, libm::log10(raw).floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (
        (first..=last).take(100).map(|k| k as f64 * step).collect(),
        step,
    )
}

/// A line plot with axes, ticks, tick labels, axis labels and a legend.
pub fn line_plot(
    series: &[Series],
    x_label: &str,
    y_label: &str,
    width: usize,
    height: usize,
) -> Canvas {
    let (w, h) = (width.max(200), height.max(150));
    let mut c = Canvas::new(w, h, WHITE);
    let pts = || {
        series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|p| p.0.is_finite() && p.1.is_finite())
    };
    let (mut xl, mut xh, mut yl, mut yh) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(x, y) in pts() {
        xl = xl.min(x);
        xh = xh.max(x);
        yl = yl.min(y);
        yh = yh.max(y);
    }
    if !xl.is_finite() {
        (xl, xh, yl, yh) = (0.0, 1.0, 0.0, 1.0);
    }
    if xh <= xl {
        xh = xl + 1.0;
    }
    if yh <= yl {
        yh = yl + 1.0;
    }
    let (xt, xs) = nice_ticks(xl, xh, 6);
    let (yt, ys) = nice_ticks(yl, yh, 5);
    // Extend the ranges to whole ticks.
    let xl = xl.min((xl / xs).floor() * xs);
    let xh = xh.max((xh / xs).ceil() * xs);
    let yl = yl.min((yl / ys).floor() * ys);
    let yh = yh.max((yh / ys).ceil() * ys);
    let (left, right, top, bottom) = (80i64, 20i64, 36i64, 60i64);
    let (pw, ph) = (w as i64 - left - right, h as i64 - top - bottom);
    let tx = |x: f64| left + ((x - xl) / (xh - xl) * pw as f64).round() as i64;
    let ty = |y: f64| top + ph - ((y - yl) / (yh - yl) * ph as f64).round() as i64;
    let grid = [230, 230, 230];
    let mut xt: Vec<f64> = xt.into_iter().chain([xl, xh]).collect();
    xt.sort_by(f64::total_cmp);
    xt.dedup_by(|a, b| (*a - *b).abs() < 1e-9 * xs);
    let mut yt: Vec<f64> = yt.into_iter().chain([yl, yh]).collect();
    yt.sort_by(f64::total_cmp);
    yt.dedup_by(|a, b| (*a - *b).abs() < 1e-9 * ys);
    for &x in &xt {
        c.line(tx(x), top, tx(x), top + ph, grid, 1);
        c.line(tx(x), top + ph, tx(x), top + ph + 5, BLACK, 1);
        let s = fmt_tick(x, xs);
        c.text(tx(x) - text_width(&s, 2) / 2, top + ph + 9, &s, 2, BLACK);
    }
    for &y in &yt {
        c.line(left, ty(y), left + pw, ty(y), grid, 1);
        c.line(left - 5, ty(y), left, ty(y), BLACK, 1);
        let s = fmt_tick(y, ys);
        c.text(left - 9 - text_width(&s, 2), ty(y) - 5, &s, 2, BLACK);
    }
    c.line(left, top + ph, left + pw, top + ph, BLACK, 1);
    c.line(left, top, left, top + ph, BLACK, 1);
    c.text(
        left + pw / 2 - text_width(x_label, 2) / 2,
        h as i64 - 22,
        x_label,
        2,
        BLACK,
    );
    c.text(6, 8, y_label, 2, BLACK);
    for (k, s) in series.iter().enumerate() {
        let col = PALETTE[k % PALETTE.len()];
        let mut prev: Option<(i64, i64)> = None;
        for &(x, y) in &s.points {
            if !(x.is_finite() && y.is_finite()) {
                prev = None;
                continue;
            }
            let p = (tx(x), ty(y));
            if let Some(q) = prev {
                c.line(q.0, q.1, p.0, p.1, col, 2);
            } else {
                c.rect(p.0 - 1, p.1 - 1, 2, 2, col);
            }
            prev = Some(p);
        }
        let ly = top + 8 + 16 * k as i64;
        c.rect(left + pw - 150, ly + 3, 20, 3, col);
        c.text(left + pw - 124, ly, &s.label, 2, BLACK);
    }
    c
}
