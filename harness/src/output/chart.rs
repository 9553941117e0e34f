//! Charts: time series and scatter plots as one or more panels, each with its own title,
//! labelled axes (linear or log10) and light grid, and one legend for the figure in a
//! band below the panels, so a legend never covers a curve.
//!
//! [`draw_figure`] lays the panels out on a grid ([`grid_for`]) with fixed pixel sizes
//! and returns where each panel and the legend went ([`Placed`]), which tests read.

use super::picture::{draw_err, nice_step, sub_area, Picture, Rgb, FONT, PALETTE};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// How a series is drawn.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Mark {
    /// A line through the points (non-finite points break it).
    Line,
    /// A line 1 px wide.
    ThinLine,
    /// A filled circle at each point.
    Circle,
    /// A triangle at each point.
    Triangle,
    /// A cross at each point.
    Cross,
}

/// One series of a panel.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend label (series with the same label, colour and mark share one entry).
    pub label: String,
    /// Points (x, y) in data units.
    pub points: Vec<(f64, f64)>,
    /// Colour.
    pub colour: Rgb,
    /// Mark.
    pub mark: Mark,
}

impl Series {
    /// A line in the `k`-th palette colour.
    pub fn line(label: &str, points: Vec<(f64, f64)>, k: usize) -> Self {
        Series {
            label: label.into(),
            points,
            colour: PALETTE[k % PALETTE.len()],
            mark: Mark::Line,
        }
    }
}

/// One panel: a title, axes and series.
#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    /// Title above the panel.
    pub title: String,
    /// x-axis label with units.
    pub x_label: String,
    /// y-axis label with units.
    pub y_label: String,
    /// Logarithmic x axis (points with x ≤ 0 are left out).
    pub log_x: bool,
    /// Logarithmic y axis (points with y ≤ 0 are left out).
    pub log_y: bool,
    /// The series.
    pub series: Vec<Series>,
}

/// A figure: a title and panels of one size.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// Title at the top (empty: none).
    pub title: String,
    /// The panels, laid out row by row.
    pub panels: Vec<Panel>,
    /// Size of one panel, px.
    pub panel_px: (usize, usize),
}

/// Where something was drawn, px from the top-left.
#[derive(Clone, Debug, PartialEq)]
pub struct Placed {
    /// What it is (a panel's title, or `legend`).
    pub name: String,
    /// Left column.
    pub left: usize,
    /// Top row.
    pub top: usize,
    /// Width.
    pub width: usize,
    /// Height.
    pub height: usize,
}

impl Placed {
    /// Whether two rectangles share a pixel.
    pub fn overlaps(&self, o: &Placed) -> bool {
        self.left < o.left + o.width
            && o.left < self.left + self.width
            && self.top < o.top + o.height
            && o.top < self.top + self.height
    }
}

/// A drawn figure with its layout.
#[derive(Clone, Debug)]
pub struct FigurePicture {
    /// The picture.
    pub picture: Picture,
    /// Each panel, in the figure's order.
    pub panels: Vec<Placed>,
    /// The legend band (zero height when no series has a label).
    pub legend: Placed,
}

/// Columns and rows of the grid for `n` panels: at most three columns, as few rows as
/// that allows.
pub fn grid_for(n: usize) -> (usize, usize) {
    let cols = n.clamp(1, 3);
    (cols, n.div_ceil(cols).max(1))
}

const TITLE_PX: usize = 34;
const LEGEND_ROW_PX: usize = 22;

/// One legend entry: label, colour, mark.
type Entry = (String, Rgb, Mark);

fn legend_entries(fig: &Figure) -> Vec<Entry> {
    let mut out: Vec<Entry> = Vec::new();
    for s in fig.panels.iter().flat_map(|p| p.series.iter()) {
        let e = (s.label.clone(), s.colour, s.mark);
        if !s.label.is_empty() && !out.contains(&e) {
            out.push(e);
        }
    }
    out
}

/// Width of a legend entry, px (an estimate of DejaVu Sans at 13 px: 7.5 px a character).
fn entry_px(e: &Entry) -> usize {
    44 + (7.5 * e.0.chars().count() as f64).ceil() as usize
}

/// Legend rows: entries flowed left to right within `width` px.
fn legend_rows(entries: &[Entry], width: usize) -> Vec<Vec<&Entry>> {
    let mut rows: Vec<Vec<&Entry>> = Vec::new();
    let mut used = width;
    for e in entries {
        let w = entry_px(e);
        if used + w > width && !rows.last().is_some_and(|r| r.is_empty()) {
            rows.push(Vec::new());
            used = 16;
        }
        if let Some(r) = rows.last_mut() {
            r.push(e);
        }
        used += w;
    }
    rows
}

/// The figure: title, panels on the [`grid_for`] grid, the legend band below.
pub fn draw_figure(fig: &Figure) -> Result<FigurePicture, String> {
    let (cols, rows) = grid_for(fig.panels.len());
    let (pw, ph) = (fig.panel_px.0.max(200), fig.panel_px.1.max(150));
    let top = if fig.title.is_empty() { 6 } else { TITLE_PX };
    let width = cols * pw;
    let entries = legend_entries(fig);
    let lrows = legend_rows(&entries, width);
    let legend_h = if lrows.is_empty() {
        0
    } else {
        lrows.len() * LEGEND_ROW_PX + 12
    };
    let height = top + rows * ph + legend_h;
    let panels: Vec<Placed> = fig
        .panels
        .iter()
        .enumerate()
        .map(|(k, p)| Placed {
            name: p.title.clone(),
            left: (k % cols) * pw,
            top: top + (k / cols) * ph,
            width: pw,
            height: ph,
        })
        .collect();
    let legend = Placed {
        name: "legend".into(),
        left: 0,
        top: top + rows * ph,
        width,
        height: legend_h,
    };
    let mut pic = Picture::new(width, height);
    pic.draw(|root| {
        root.fill(&WHITE).map_err(draw_err)?;
        if !fig.title.is_empty() {
            let st =
                TextStyle::from((FONT, 18).into_font()).pos(Pos::new(HPos::Center, VPos::Center));
            root.draw_text(&fig.title, &st, ((width / 2) as i32, (TITLE_PX / 2) as i32))
                .map_err(draw_err)?;
        }
        for (p, at) in fig.panels.iter().zip(&panels) {
            let area = sub_area(root, at.left, at.top, at.width, at.height);
            draw_panel(&area, p)?;
        }
        for (r, row) in lrows.iter().enumerate() {
            let y = (legend.top + 6 + r * LEGEND_ROW_PX + LEGEND_ROW_PX / 2) as i32;
            let mut x = 16i32;
            for e in row {
                mark_sample(root, e, x, y)?;
                let st =
                    TextStyle::from((FONT, 13).into_font()).pos(Pos::new(HPos::Left, VPos::Center));
                root.draw_text(&e.0, &st, (x + 34, y)).map_err(draw_err)?;
                x += entry_px(e) as i32;
            }
        }
        Ok(())
    })?;
    Ok(FigurePicture {
        picture: pic,
        panels,
        legend,
    })
}

/// A single-panel line chart.
pub fn line_chart(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: Vec<Series>,
    panel_px: (usize, usize),
) -> Result<Picture, String> {
    let fig = Figure {
        title: String::new(),
        panels: vec![Panel {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            log_x: false,
            log_y: false,
            series,
        }],
        panel_px,
    };
    Ok(draw_figure(&fig)?.picture)
}

fn colour(c: Rgb) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

/// The legend's sample of a mark, 28 px wide, centred on row `y`.
fn mark_sample<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    e: &Entry,
    x: i32,
    y: i32,
) -> Result<(), String> {
    let c = colour(e.1);
    match e.2 {
        Mark::Line | Mark::ThinLine => {
            let w = if e.2 == Mark::Line { 2 } else { 1 };
            root.draw(&PathElement::new(
                vec![(x, y), (x + 28, y)],
                c.stroke_width(w),
            ))
            .map_err(draw_err)?;
        }
        m => draw_mark(root, m, (x + 14, y), c)?,
    }
    Ok(())
}

fn draw_mark<DB: DrawingBackend, C: plotters::coord::CoordTranslate>(
    area: &DrawingArea<DB, C>,
    m: Mark,
    at: C::From,
    c: RGBColor,
) -> Result<(), String>
where
    C::From: Clone,
{
    match m {
        Mark::Circle => area.draw(&Circle::new(at, 4, c.filled())),
        Mark::Triangle => area.draw(&TriangleMarker::new(at, 6, c.filled())),
        Mark::Cross => area.draw(&Cross::new(at, 4, c.stroke_width(2))),
        Mark::Line | Mark::ThinLine => Ok(()),
    }
    .map_err(draw_err)
}

/// A value for an axis label: plain decimals from 0.001 to 99999, else `1e-4` style.
pub fn fmt_value(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        let s = format!("{v:.0e}");
        return s;
    }
    let dec = (2.0 - libm::log10(a).floor()).clamp(0.0, 5.0) as usize;
    let s = format!("{v:.dec$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    };
    if s == "-0" {
        "0".into()
    } else {
        s
    }
}

/// The label of an axis key point `v`: the value, or on a log axis 10^v where that is
/// 1, 2 or 5 times a power of ten (other key points stay unlabelled).
fn axis_label(v: f64, log: bool) -> String {
    if !log {
        return fmt_value(v);
    }
    let frac = v - v.floor();
    let round = [0.0, libm::log10(2.0), libm::log10(5.0), 1.0]
        .iter()
        .any(|m| (frac - m).abs() < 1e-6);
    if round {
        fmt_value(libm::pow(10.0, v))
    } else {
        String::new()
    }
}

/// The data range of an axis (in log10 where `log`), widened to a non-zero span.
fn range(vals: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (lo, hi) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span <= 1e-12 * hi.abs().max(1.0) {
        let d = if log { 0.5 } else { 0.5 * hi.abs().max(1e-3) };
        return (lo - d, hi + d);
    }
    let pad = if log {
        0.08 * span.max(0.5)
    } else {
        0.04 * span
    };
    (lo - pad, hi + pad)
}

/// One panel in `area`: log axes are drawn as linear axes in log10 of the data, labelled
/// with the values themselves.
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    p: &Panel,
) -> Result<(), String> {
    let tx = |v: f64| if p.log_x { libm::log10(v) } else { v };
    let ty = |v: f64| if p.log_y { libm::log10(v) } else { v };
    let keep = |&(x, y): &(f64, f64)| {
        x.is_finite() && y.is_finite() && (!p.log_x || x > 0.0) && (!p.log_y || y > 0.0)
    };
    let pts = || {
        p.series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|q| keep(q))
    };
    let (x0, x1) = range(pts().map(|q| tx(q.0)), p.log_x);
    let (y0, y1) = range(pts().map(|q| ty(q.1)), p.log_y);
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, (FONT, 15))
        .margin(10)
        .margin_right(18)
        .x_label_area_size(42)
        .y_label_area_size(66)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(draw_err)?;
    let labels = |log: bool, a: f64, b: f64| {
        if log {
            ((b - a).ceil() as usize + 1).clamp(2, 8)
        } else {
            ((b - a) / nice_step(b - a, 5)) as usize + 1
        }
    };
    let fx = |v: &f64| axis_label(*v, p.log_x);
    let fy = |v: &f64| axis_label(*v, p.log_y);
    chart
        .configure_mesh()
        .light_line_style(RGBColor(240, 240, 240))
        .bold_line_style(RGBColor(215, 215, 215))
        .x_labels(labels(p.log_x, x0, x1))
        .y_labels(labels(p.log_y, y0, y1))
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .label_style((FONT, 12))
        .axis_desc_style((FONT, 13))
        .x_desc(&p.x_label)
        .y_desc(&p.y_label)
        .draw()
        .map_err(draw_err)?;
    for s in &p.series {
        let c = colour(s.colour);
        match s.mark {
            Mark::Line | Mark::ThinLine => {
                let w = if s.mark == Mark::Line { 2 } else { 1 };
                // A non-finite (or, on a log axis, non-positive) point ends a piece.
                let mut piece: Vec<(f64, f64)> = Vec::new();
                for q in s
                    .points
                    .iter()
                    .chain(std::iter::once(&(f64::NAN, f64::NAN)))
                {
                    if keep(q) {
                        piece.push((tx(q.0), ty(q.1)));
                    } else if !piece.is_empty() {
                        chart
                            .draw_series(LineSeries::new(
                                std::mem::take(&mut piece),
                                c.stroke_width(w),
                            ))
                            .map_err(draw_err)?;
                    }
                }
            }
            m => {
                for q in s.points.iter().filter(|q| keep(q)) {
                    draw_mark(chart.plotting_area(), m, (tx(q.0), ty(q.1)), c)?;
                }
            }
        }
    }
    Ok(())
}
