//! The picture every map and chart is drawn into: an 8-bit RGB buffer that `plotters`
//! draws on (its bitmap backend) and that the map code also writes pixels into directly,
//! encoded as PNG with the `png` crate. Text uses DejaVu Sans, embedded in the binary
//! from the `dejavu` crate and rasterised by `ab_glyph`, so no system font is needed.
//! The same inputs give the same bytes.
//!
//! Colour ramps for fields ([`Ramp`], [`ColourScale`]) live here too, so that a map and
//! its colour bar agree by construction.

use crate::error::{InputError, Result};
use plotters::backend::BitMapBackend;
use plotters::coord::Shift;
use plotters::drawing::{DrawingArea, IntoDrawingArea};
use std::path::Path;

/// An RGB colour.
pub type Rgb = [u8; 3];

/// White.
pub const WHITE: Rgb = [255, 255, 255];
/// Black.
pub const BLACK: Rgb = [0, 0, 0];

/// Line and marker colours used in turn by the charts (colour-blind-safe, Okabe–Ito).
pub const PALETTE: [Rgb; 7] = [
    [0, 114, 178],
    [213, 94, 0],
    [0, 158, 115],
    [204, 121, 167],
    [86, 180, 233],
    [230, 159, 0],
    [0, 0, 0],
];

/// The font family every text of a picture uses.
pub const FONT: &str = "sans-serif";

/// Registers the embedded font with `plotters` (once per process).
pub fn ensure_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        use plotters::style::FontStyle;
        // The bytes are a valid TrueType font shipped by the `dejavu` crate; a failure
        // would leave the pictures without text, never stop a run.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold());
    });
}

/// An RGB picture.
#[derive(Clone, Debug, PartialEq)]
pub struct Picture {
    /// Width, px.
    pub width: usize,
    /// Height, px.
    pub height: usize,
    /// Pixels, row by row from the top, three bytes (R, G, B) each.
    pub rgb: Vec<u8>,
}

/// A `plotters` drawing error as text.
pub fn draw_err<E: std::fmt::Debug>(e: E) -> String {
    format!("cannot draw the picture: {e:?}")
}

impl Picture {
    /// A white picture.
    pub fn new(width: usize, height: usize) -> Self {
        Picture {
            width,
            height,
            rgb: vec![255; width * height * 3],
        }
    }

    /// Draws on the picture with `plotters` (pixel coordinates from the top-left).
    pub fn draw<T>(
        &mut self,
        f: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> std::result::Result<T, String>,
    ) -> std::result::Result<T, String> {
        ensure_font();
        let size = (self.width as u32, self.height as u32);
        let root = BitMapBackend::with_buffer(&mut self.rgb, size).into_drawing_area();
        let out = f(&root)?;
        root.present().map_err(draw_err)?;
        Ok(out)
    }

    /// The pixel at (x, y) (`None` outside).
    pub fn get(&self, x: usize, y: usize) -> Option<Rgb> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let k = 3 * (y * self.width + x);
        Some([self.rgb[k], self.rgb[k + 1], self.rgb[k + 2]])
    }

    /// Sets a pixel (ignored outside the picture).
    pub fn set(&mut self, x: i64, y: i64, c: Rgb) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            let k = 3 * (y as usize * self.width + x as usize);
            self.rgb[k..k + 3].copy_from_slice(&c);
        }
    }

    /// A filled disc of radius `r` px centred at (cx, cy) px, with a `ring` px outline
    /// of colour `edge`, drawn only inside the rectangle `clip` (left, top, width,
    /// height, px). Only the part of its bounding box inside `clip` is visited, so a
    /// disc far larger than the picture costs no more than its pixels.
    #[allow(clippy::too_many_arguments)]
    pub fn disc(
        &mut self,
        cx: f64,
        cy: f64,
        r: f64,
        fill: Rgb,
        edge: Rgb,
        ring: f64,
        clip: (usize, usize, usize, usize),
    ) {
        let (l, t) = (clip.0 as f64, clip.1 as f64);
        let r_ = (l + clip.2 as f64).min(self.width as f64) - 1.0;
        let b_ = (t + clip.3 as f64).min(self.height as f64) - 1.0;
        let (x0, x1) = ((cx - r).floor().max(l), (cx + r).ceil().min(r_));
        let (y0, y1) = ((cy - r).floor().max(t), (cy + r).ceil().min(b_));
        if !(x0 <= x1 && y0 <= y1) {
            return;
        }
        let (r2, ri2) = (r * r, (r - ring).max(0.0) * (r - ring).max(0.0));
        for y in y0 as i64..=y1 as i64 {
            for x in x0 as i64..=x1 as i64 {
                let (dx, dy) = (x as f64 + 0.5 - cx, y as f64 + 0.5 - cy);
                let d2 = dx * dx + dy * dy;
                if d2 <= r2 {
                    self.set(x, y, if d2 <= ri2 { fill } else { edge });
                }
            }
        }
    }

    /// The PNG bytes (8-bit RGB).
    pub fn encode(&self) -> std::result::Result<Vec<u8>, String> {
        let mut out = Vec::new();
        {
            let mut enc = ::png::Encoder::new(&mut out, self.width as u32, self.height as u32);
            enc.set_color(::png::ColorType::Rgb);
            enc.set_depth(::png::BitDepth::Eight);
            enc.set_compression(::png::Compression::High);
            let mut w = enc.write_header().map_err(|e| e.to_string())?;
            w.write_image_data(&self.rgb).map_err(|e| e.to_string())?;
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

/// A colour ramp: `t` in [0, 1] to a colour, linear between stops.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Ramp {
    /// Perceptual blue–green–yellow (viridis stops): depth.
    Viridis,
    /// Perceptual black–red–yellow (inferno stops): speed, pressure, energy.
    Inferno,
    /// Light to dark blue: times (arrival, duration).
    Blues,
    /// Green–brown–white hypsometric tints: bed elevation.
    Terrain,
}

impl Ramp {
    fn stops(self) -> &'static [Rgb] {
        match self {
            Ramp::Viridis => &[
                [68, 1, 84],
                [59, 82, 139],
                [33, 145, 140],
                [94, 201, 98],
                [253, 231, 37],
            ],
            Ramp::Inferno => &[
                [40, 11, 84],
                [120, 28, 109],
                [188, 55, 84],
                [237, 105, 37],
                [251, 180, 26],
                [252, 255, 164],
            ],
            Ramp::Blues => &[
                [222, 235, 247],
                [107, 174, 214],
                [33, 113, 181],
                [8, 48, 107],
            ],
            Ramp::Terrain => &[
                [62, 130, 86],
                [150, 180, 100],
                [210, 190, 130],
                [160, 120, 90],
                [240, 240, 240],
            ],
        }
    }

    /// The colour at `t` (clamped to [0, 1]; non-finite reads as 0).
    pub fn at(self, t: f64) -> Rgb {
        let stops = self.stops();
        let t = if t.is_finite() {
            t.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let f = t * (stops.len() - 1) as f64;
        let k = (f.floor() as usize).min(stops.len() - 2);
        let w = f - k as f64;
        let mix = |a: u8, b: u8| (a as f64 + w * (b as f64 - a as f64)).round() as u8;
        let (a, b) = (stops[k], stops[k + 1]);
        [mix(a[0], b[0]), mix(a[1], b[1]), mix(a[2], b[2])]
    }
}

/// How a field's values become colours: `lo` maps to the ramp's start, `hi` to its end
/// (values beyond clamp), and values at or below `clear_at_or_below` (dry bed, never
/// reached) or not finite are not drawn, so the terrain shows through.
#[derive(Clone, Debug, PartialEq)]
pub struct ColourScale {
    /// The ramp.
    pub ramp: Ramp,
    /// Value at the bottom of the scale, in the field's units.
    pub lo: f64,
    /// Value at the top of the scale, in the field's units.
    pub hi: f64,
    /// Values at or below this are transparent (`None`: every finite value is drawn).
    pub clear_at_or_below: Option<f64>,
}

impl ColourScale {
    /// A scale from `lo` to the largest finite value of `values` (at least `lo` plus a
    /// little, so the scale never has zero span).
    pub fn spanning(ramp: Ramp, lo: f64, values: &[f64], clear_at_or_below: Option<f64>) -> Self {
        let top = values
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .fold(f64::NEG_INFINITY, f64::max);
        let floor = lo + 1e-9 * lo.abs().max(1.0);
        ColourScale {
            ramp,
            lo,
            hi: if top > floor {
                top
            } else {
                floor.max(lo + 1e-3)
            },
            clear_at_or_below,
        }
    }

    /// The colour of value `v`, or `None` where it is not drawn.
    pub fn colour(&self, v: f64) -> Option<Rgb> {
        if !v.is_finite() || self.clear_at_or_below.is_some_and(|c| v <= c) {
            return None;
        }
        Some(self.ramp.at((v - self.lo) / (self.hi - self.lo)))
    }
}

/// A number for a tick label: as few decimals as `step` needs, no `-0`.
pub fn fmt_tick(v: f64, step: f64) -> String {
    let dec = if step > 0.0 && step.is_finite() {
        (-libm::log10(step).floor()).clamp(0.0, 12.0) as usize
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

/// A step of 1, 2 or 5 × 10^k near `span / n`.
pub fn nice_step(span: f64, n: usize) -> f64 {
    let raw = span.abs().max(1e-300) / n.max(1) as f64;
    let mag = libm::pow(10.0, libm::log10(raw).floor());
    [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw * 0.999_999)
        .unwrap_or(10.0 * mag)
}

/// The part of `root` at (left, top) of `width × height` px.
pub fn sub_area<DB: plotters::backend::DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    left: usize,
    top: usize,
    width: usize,
    height: usize,
) -> DrawingArea<DB, Shift> {
    root.clone()
        .shrink((left as i32, top as i32), (width as u32, height as u32))
}
