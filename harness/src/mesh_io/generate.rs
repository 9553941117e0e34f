//! Mesh generators: a rectangular strip, the paper's flume with its fan platform, and a
//! synthetic field-scale fan standing in for Caraballeda.
//!
//! All three are structured: a tensor grid of x and y lines (each interval between
//! breakpoints cut into equal cells no longer than the target size), cells outside the
//! domain dropped, each kept cell split into two triangles with diagonals alternating in
//! a checkerboard. The minimum angle is `atan(min(dx, dy)/max(dx, dy))`, 45° for square
//! cells; [`HostMesh::quality`] reports it. Nodes are numbered row by row (y, then x).

use super::HostMesh;
use std::collections::BTreeMap;
use std::path::Path;

/// Boundary tag of a generated mesh: number and name.
fn tag_table(names: &[&str]) -> (BTreeMap<String, u32>, BTreeMap<u32, String>) {
    let mut by_name = BTreeMap::new();
    let mut by_num = BTreeMap::new();
    for n in names {
        if !by_name.contains_key(*n) {
            let t = by_name.len() as u32 + 1;
            by_name.insert(n.to_string(), t);
            by_num.insert(t, n.to_string());
        }
    }
    (by_name, by_num)
}

/// Grid lines through every breakpoint, each interval cut into `ceil(len/h)` equal cells.
fn grid_lines(breaks: &[f64], h: f64) -> Vec<f64> {
    let mut v = vec![breaks[0]];
    for w in breaks.windows(2) {
        let len = w[1] - w[0];
        // 1e-9 keeps an interval that is an exact multiple of h from gaining a cell.
        let n = ((len / h) - 1e-9).ceil().max(1.0) as usize;
        for k in 1..=n {
            v.push(if k == n {
                w[1]
            } else {
                w[0] + len * k as f64 / n as f64
            });
        }
    }
    v
}

/// Builds a structured mesh on grid lines `xs` × `ys`, keeping the cells whose centre
/// satisfies `keep`, with bed `z(x, y)` and each boundary edge tagged by `tag(xm, ym)`
/// at its midpoint (0 = untagged).
fn structured(
    xs: &[f64],
    ys: &[f64],
    keep: impl Fn(f64, f64) -> bool,
    z: impl Fn(f64, f64) -> f64,
    tag: impl Fn(f64, f64) -> u32,
) -> HostMesh {
    let (nx, ny) = (xs.len() - 1, ys.len() - 1);
    let kept = |i: usize, j: usize| keep(0.5 * (xs[i] + xs[i + 1]), 0.5 * (ys[j] + ys[j + 1]));
    let mut id = vec![u32::MAX; (nx + 1) * (ny + 1)];
    let mut mesh = HostMesh::default();
    for j in 0..=ny {
        for i in 0..=nx {
            let used = (j > 0 && i > 0 && kept(i - 1, j - 1))
                || (j > 0 && i < nx && kept(i, j - 1))
                || (j < ny && i > 0 && kept(i - 1, j))
                || (j < ny && i < nx && kept(i, j));
            if used {
                id[j * (nx + 1) + i] = mesh.x.len() as u32;
                mesh.x.push(xs[i]);
                mesh.y.push(ys[j]);
                mesh.z.push(z(xs[i], ys[j]));
            }
        }
    }
    for j in 0..ny {
        for i in 0..nx {
            if !kept(i, j) {
                continue;
            }
            let n00 = id[j * (nx + 1) + i];
            let n10 = id[j * (nx + 1) + i + 1];
            let n01 = id[(j + 1) * (nx + 1) + i];
            let n11 = id[(j + 1) * (nx + 1) + i + 1];
            if (i + j) % 2 == 0 {
                mesh.triangles.push([n00, n10, n11]);
                mesh.triangles.push([n00, n11, n01]);
            } else {
                mesh.triangles.push([n00, n10, n01]);
                mesh.triangles.push([n10, n11, n01]);
            }
        }
    }
    for (a, b) in mesh.boundary_edges() {
        let xm = 0.5 * (mesh.x[a as usize] + mesh.x[b as usize]);
        let ym = 0.5 * (mesh.y[a as usize] + mesh.y[b as usize]);
        let t = tag(xm, ym);
        if t > 0 {
            mesh.boundary.push((a, b, t));
        }
    }
    mesh
}

fn positive(v: f64, what: &str) -> Result<(), String> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(format!("{what} must be a finite value > 0, found {v}"))
    }
}

/// Names of the four sides of a [`strip`]; equal names share a tag.
#[derive(Clone, Debug, PartialEq)]
pub struct SideTags {
    /// Side x = x0.
    pub left: String,
    /// Side x = x0 + lx.
    pub right: String,
    /// Side y = y0.
    pub bottom: String,
    /// Side y = y0 + ly.
    pub top: String,
}

impl Default for SideTags {
    fn default() -> Self {
        SideTags {
            left: "left".into(),
            right: "right".into(),
            bottom: "bottom".into(),
            top: "top".into(),
        }
    }
}

/// A rectangle `[x0, x0+lx] × [y0, y0+ly]` (m) of `nx × ny` cells.
#[derive(Clone, Debug, PartialEq)]
pub struct StripParams {
    /// Lower-left corner x, m.
    pub x0: f64,
    /// Lower-left corner y, m.
    pub y0: f64,
    /// Length along x, m.
    pub lx: f64,
    /// Width along y, m.
    pub ly: f64,
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
    /// Tag names of the sides (numbered 1, 2, … in the order left, right, bottom, top).
    pub tags: SideTags,
}

/// Generates a rectangular strip, flat (z = 0; apply a topography afterwards). The four
/// corners belong to the left and right sides' edges only through their edges.
pub fn strip(p: &StripParams) -> Result<HostMesh, String> {
    positive(p.lx, "lx")?;
    positive(p.ly, "ly")?;
    if !(p.x0.is_finite() && p.y0.is_finite()) {
        return Err("x0 and y0 must be finite".into());
    }
    if p.nx == 0 || p.ny == 0 || p.nx.saturating_mul(p.ny) > 50_000_000 {
        return Err(format!(
            "nx and ny must be >= 1 with nx*ny <= 5e7, found {} x {}",
            p.nx, p.ny
        ));
    }
    let xs: Vec<f64> = (0..=p.nx)
        .map(|i| p.x0 + p.lx * i as f64 / p.nx as f64)
        .collect();
    let ys: Vec<f64> = (0..=p.ny)
        .map(|j| p.y0 + p.ly * j as f64 / p.ny as f64)
        .collect();
    let t = &p.tags;
    let (by_name, by_num) = tag_table(&[&t.left, &t.right, &t.bottom, &t.top]);
    let (x1, y1) = (p.x0 + p.lx, p.y0 + p.ly);
    let eps = 1e-9 * p.lx.max(p.ly);
    let mut mesh = structured(
        &xs,
        &ys,
        |_, _| true,
        |_, _| 0.0,
        |x, y| {
            let name = if (x - p.x0).abs() < eps {
                &t.left
            } else if (x - x1).abs() < eps {
                &t.right
            } else if (y - p.y0).abs() < eps {
                &t.bottom
            } else if (y - y1).abs() < eps {
                &t.top
            } else {
                return 0;
            };
            by_name[name]
        },
    );
    mesh.tag_names = by_num;
    mesh.validate(Path::new("<strip generator>"))
        .map_err(|e| e.message)?;
    Ok(mesh)
}

/// What the outer edges of the flume's platform are.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum PlatformEdges {
    /// Free outflow (the mud falls off the table): tag `outflow`.
    Open,
    /// Walls: tag `wall`.
    Wall,
}

/// The paper's flume with its fan platform ("Laboratory experiments"). Lengths in m.
///
/// Plan coordinates: x runs downstream from the back wall (x = 0), y across with the
/// flume axis at y = 0. The channel `0 ≤ x ≤ Lc`, `|y| ≤ W/2` slopes down at θ towards
/// the platform `Lc ≤ x ≤ Lc + Lp`, `|y| ≤ Wp/2`, which is horizontal at z = 0; so the
/// bed is `z = (Lc − x) tan θ` on the channel. Grid lines pass through the gate
/// (x = reservoir length), the channel end and the channel walls.
#[derive(Clone, Debug, PartialEq)]
pub struct FlumeParams {
    /// Channel slope θ, degrees (paper: 4°, 9.54°, 10.7°).
    pub slope_deg: f64,
    /// Target element size (cell side), m (paper: 0.03 and 0.01).
    pub h: f64,
    /// Channel length Lc, m (1.9).
    pub channel_length: f64,
    /// Channel width W, m (0.19).
    pub channel_width: f64,
    /// Reservoir length behind the gate, m (0.40).
    pub reservoir_length: f64,
    /// Platform length Lp, m (0.75).
    pub platform_length: f64,
    /// Platform width Wp, m (0.95).
    pub platform_width: f64,
    /// Platform outer edges: open (free outflow) or walls.
    pub platform_edges: PlatformEdges,
    /// When true, the channel and reservoir lengths are measured along the sloping bed
    /// and projected to plan (× cos θ); when false (default) they are plan lengths.
    pub lengths_along_bed: bool,
}

impl Default for FlumeParams {
    fn default() -> Self {
        FlumeParams {
            slope_deg: 9.54,
            h: 0.03,
            channel_length: 1.9,
            channel_width: 0.19,
            reservoir_length: 0.40,
            platform_length: 0.75,
            platform_width: 0.95,
            platform_edges: PlatformEdges::Open,
            lengths_along_bed: false,
        }
    }
}

/// The free surface that holds a release volume behind the gate.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ReleaseLevel {
    /// Free-surface elevation η, m.
    pub stage: f64,
    /// Depth at the gate, m.
    pub depth_at_gate: f64,
    /// Depth at the back wall, m (0 when the water does not reach it).
    pub depth_at_back: f64,
    /// Exact volume held at `stage`, m³.
    pub volume: f64,
}

impl FlumeParams {
    /// tan θ.
    pub fn tan_slope(&self) -> f64 {
        libm::tan(self.slope_deg.to_radians())
    }

    fn plan(&self, len: f64) -> f64 {
        if self.lengths_along_bed {
            len * libm::cos(self.slope_deg.to_radians())
        } else {
            len
        }
    }

    /// Plan length of the channel, m.
    pub fn channel_plan_length(&self) -> f64 {
        self.plan(self.channel_length)
    }

    /// Plan x of the gate, m.
    pub fn gate_x(&self) -> f64 {
        self.plan(self.reservoir_length)
    }

    /// Bed elevation at plan point (x, y), m.
    pub fn bed(&self, x: f64) -> f64 {
        let lc = self.channel_plan_length();
        if x < lc {
            (lc - x) * self.tan_slope()
        } else {
            0.0
        }
    }

    /// The reservoir as a polygon (counter-clockwise, m).
    pub fn reservoir_polygon(&self) -> Vec<[f64; 2]> {
        let (g, w) = (self.gate_x(), 0.5 * self.channel_width);
        vec![[0.0, -w], [g, -w], [g, w], [0.0, w]]
    }

    fn check(&self) -> Result<(), String> {
        positive(self.h, "h")?;
        positive(self.channel_length, "channel_length")?;
        positive(self.channel_width, "channel_width")?;
        positive(self.reservoir_length, "reservoir_length")?;
        positive(self.platform_length, "platform_length")?;
        if !(self.slope_deg.is_finite() && (0.0..60.0).contains(&self.slope_deg)) {
            return Err(format!(
                "slope_deg must be in [0, 60) degrees, found {}",
                self.slope_deg
            ));
        }
        if !(self.reservoir_length < self.channel_length) {
            return Err("reservoir_length must be shorter than channel_length".into());
        }
        if !(self.platform_width >= self.channel_width) {
            return Err("platform_width must be at least channel_width".into());
        }
        let cells = ((self.channel_length + self.platform_length) / self.h)
            * (self.platform_width / self.h);
        if cells > 5e7 {
            return Err(format!(
                "h = {} m is too small: about {cells:.3e} cells (limit 5e7)",
                self.h
            ));
        }
        if !(self.h <= 0.5 * self.channel_width) {
            return Err(format!(
                "h = {} m is too coarse: at least two cells must span the channel width {} m",
                self.h, self.channel_width
            ));
        }
        Ok(())
    }

    /// Exact water volume (m³) behind the gate for a horizontal free surface at `stage`
    /// (m): the integral over `0 ≤ x ≤ gate` of `W · max(0, stage − z_b(x))`, with the
    /// linear bed a wedge when the surface meets the bed.
    pub fn volume_below(&self, stage: f64) -> f64 {
        let (g, w, s) = (self.gate_x(), self.channel_width, self.tan_slope());
        let z_back = self.bed(0.0);
        let z_gate = self.bed(g);
        if stage <= z_gate {
            0.0
        } else if stage >= z_back {
            w * g * (stage - 0.5 * (z_back + z_gate))
        } else {
            // The surface meets the bed at x* = (z_back − stage)/tan θ.
            let wet = g - (z_back - stage) / s;
            0.5 * w * wet * (stage - z_gate)
        }
    }

    /// The horizontal free surface behind the gate that holds `litres` of mud, by
    /// bisection on the exact volume [`Self::volume_below`] (monotone in the stage).
    pub fn release_level(&self, litres: f64) -> Result<ReleaseLevel, String> {
        self.check()?;
        positive(litres, "volume_litres")?;
        let v = litres * 1e-3;
        let z_gate = self.bed(self.gate_x());
        let z_back = self.bed(0.0);
        let mut lo = z_gate;
        let mut hi = z_back + v / (self.channel_width * self.gate_x());
        // 200 halvings take any bracket in f64 to adjacent floats; stop when it collapses.
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if self.volume_below(mid) < v {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let stage = hi;
        Ok(ReleaseLevel {
            stage,
            depth_at_gate: stage - z_gate,
            depth_at_back: (stage - z_back).max(0.0),
            volume: self.volume_below(stage),
        })
    }
}

/// Generates the flume with its platform. Tags: `wall` (channel side walls, back wall,
/// and the platform's outer edges when they are walls) and `outflow` (the platform's
/// outer edges when open). The bed z is set (see [`FlumeParams`]).
pub fn flume(p: &FlumeParams) -> Result<HostMesh, String> {
    p.check()?;
    let lc = p.channel_plan_length();
    let g = p.gate_x();
    let lp = p.platform_length;
    let (w, wp) = (0.5 * p.channel_width, 0.5 * p.platform_width);
    let xs = grid_lines(&[0.0, g, lc, lc + lp], p.h);
    let ybreaks: Vec<f64> = if wp > w {
        vec![-wp, -w, w, wp]
    } else {
        vec![-w, w]
    };
    let ys = grid_lines(&ybreaks, p.h);
    let names: &[&str] = match p.platform_edges {
        PlatformEdges::Open => &["wall", "outflow"],
        PlatformEdges::Wall => &["wall"],
    };
    let (by_name, by_num) = tag_table(names);
    let platform_tag = match p.platform_edges {
        PlatformEdges::Open => by_name["outflow"],
        PlatformEdges::Wall => by_name["wall"],
    };
    let wall = by_name["wall"];
    let mut mesh = structured(
        &xs,
        &ys,
        |x, y| (x < lc && y.abs() < w) || (x > lc && y.abs() < wp),
        |x, _| p.bed(x),
        |x, _| if x < lc { wall } else { platform_tag },
    );
    mesh.tag_names = by_num;
    mesh.validate(Path::new("<flume generator>"))
        .map_err(|e| e.message)?;
    Ok(mesh)
}

/// A synthetic alluvial fan of the size and character of the Caraballeda fan (the
/// paper's field case), **not** its real topography. Lengths m, angles degrees.
///
/// Plan: x runs from the apex (x = 0, y = 0, on the upstream edge) to a straight
/// shoreline at x = L; the domain is the rectangle `[0, L] × [−W/2, W/2]`.
/// - Fan surface: `z_f = S (L − x)(1 − (r − x)/L)`, `r = √(x² + y²)`, `S = tan(central)`.
///   Along the axis it is a plane of slope S (4°); off the axis it falls away like a cone
///   from the apex (convex cross-section), and it is exactly 0 on the whole shoreline.
/// - Channel: a straight trench from the apex at `channel_angle` from the axis towards
///   +y, bed width `channel_width`, banks of slope `bank_slope` (rise/run); its bed starts
///   `apex_depth` below the fan at the apex and descends at `channel_slope` (5.5–6°),
///   so it deepens until it is `channel_depth` below the fan, then it fills linearly over
///   `taper_length` and opens onto the fan.
/// - Tags: `inflow` (upstream edge, |y| ≤ inflow_width/2), `shoreline` (x = L, open),
///   `wall` (the rest: the hillsides).
#[derive(Clone, Debug, PartialEq)]
pub struct FanParams {
    /// Apex-to-shoreline length L, m.
    pub length: f64,
    /// Width W, m.
    pub width: f64,
    /// Element size (cell side), m.
    pub h: f64,
    /// Central fan slope, degrees.
    pub central_slope_deg: f64,
    /// Channel bed slope, degrees.
    pub channel_slope_deg: f64,
    /// Channel direction from the fan axis towards +y, degrees.
    pub channel_angle_deg: f64,
    /// Channel bed width, m.
    pub channel_width: f64,
    /// Channel depth below the fan at the apex, m.
    pub apex_depth: f64,
    /// Largest channel depth below the fan, m.
    pub channel_depth: f64,
    /// Length over which the channel fills back to the fan surface, m.
    pub taper_length: f64,
    /// Channel bank slope, rise/run.
    pub bank_slope: f64,
    /// Width of the inflow boundary at the apex, m.
    pub inflow_width: f64,
    /// Height of the rim along the upstream edge, m (0: no rim). The cone falls
    /// sideways from the apex along the upstream edge at the full central slope, where a
    /// real fan is closed by hillsides; the rim stands in for them.
    pub rim_height: f64,
    /// Width of the rim, m: it falls to 0 at `x = rim_width` and rises from 0 over
    /// `rim_width` away from the inflow and the channel.
    pub rim_width: f64,
}

impl Default for FanParams {
    fn default() -> Self {
        // 100 × 112 cells of 12 m: 22,400 triangles over 1.61 km².
        FanParams {
            length: 1200.0,
            width: 1344.0,
            h: 12.0,
            central_slope_deg: 4.0,
            channel_slope_deg: 5.75,
            channel_angle_deg: 20.0,
            channel_width: 48.0,
            apex_depth: 3.0,
            channel_depth: 10.0,
            taper_length: 300.0,
            bank_slope: 0.3,
            inflow_width: 48.0,
            rim_height: 0.0,
            rim_width: 120.0,
        }
    }
}

impl FanParams {
    /// The fan surface without the channel, m.
    pub fn fan_surface(&self, x: f64, y: f64) -> f64 {
        let l = self.length;
        let s = libm::tan(self.central_slope_deg.to_radians());
        let r = (x * x + y * y).sqrt();
        s * (l - x) * (1.0 - (r - x) / l)
    }

    /// Depth of the channel below the fan on its centre line at distance `s` from the
    /// apex, m (the profile described in [`FanParams`]).
    pub fn channel_incision(&self, s: f64) -> f64 {
        let (ca, sa) = (
            libm::cos(self.channel_angle_deg.to_radians()),
            libm::sin(self.channel_angle_deg.to_radians()),
        );
        let z_apex = self.fan_surface(0.0, 0.0);
        let tc = libm::tan(self.channel_slope_deg.to_radians());
        let free = |s: f64| self.fan_surface(s * ca, s * sa) - (z_apex - self.apex_depth - tc * s);
        // End of the steep reach: where the free incision reaches channel_depth.
        let s_end = self.steep_reach_end();
        if s <= s_end {
            free(s).max(0.0)
        } else {
            let d_end = free(s_end).clamp(0.0, self.channel_depth);
            (d_end * (1.0 - (s - s_end) / self.taper_length)).max(0.0)
        }
    }

    /// Distance from the apex at which the steep reach ends, m.
    pub fn steep_reach_end(&self) -> f64 {
        let (ca, sa) = (
            libm::cos(self.channel_angle_deg.to_radians()),
            libm::sin(self.channel_angle_deg.to_radians()),
        );
        let z_apex = self.fan_surface(0.0, 0.0);
        let tc = libm::tan(self.channel_slope_deg.to_radians());
        let free = |s: f64| self.fan_surface(s * ca, s * sa) - (z_apex - self.apex_depth - tc * s);
        // The ray leaves the domain at s_max; march then bisect for free(s) = depth.
        let s_max = (self.length / ca.max(1e-9)).min(0.5 * self.width / sa.max(1e-9));
        if free(s_max) <= self.channel_depth {
            return s_max;
        }
        let (mut lo, mut hi) = (0.0, s_max);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if free(mid) < self.channel_depth {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    }

    /// Bed elevation at (x, y), m: the fan with the channel cut into it, never below 0,
    /// plus the upstream rim ([`FanParams::rim`]).
    pub fn bed(&self, x: f64, y: f64) -> f64 {
        let zf = self.fan_surface(x, y);
        let a = self.channel_angle_deg.to_radians();
        let (ca, sa) = (libm::cos(a), libm::sin(a));
        let s = x * ca + y * sa;
        let n = -x * sa + y * ca;
        let rim = self.rim(x, y, s, n);
        if s < 0.0 {
            return zf.max(0.0) + rim;
        }
        let d = self.channel_incision(s);
        let centre = self.fan_surface(s * ca, s * sa) - d;
        let trench = centre + self.bank_slope * (n.abs() - 0.5 * self.channel_width).max(0.0);
        zf.min(trench).max(0.0) + rim
    }

    /// Rim along the upstream edge, m: `rim_height (1 − x/w)² · min(1, d/w)` for
    /// `x < w = rim_width`, where `d` is the distance beyond the inflow's half width from
    /// the nearer of the fan axis and the channel's centre line (so neither the inflow
    /// nor the channel is raised). `s`, `n`: coordinates along and across the channel.
    pub fn rim(&self, x: f64, y: f64, s: f64, n: f64) -> f64 {
        let w = self.rim_width;
        if !(self.rim_height > 0.0) || x >= w {
            return 0.0;
        }
        let off = if s >= 0.0 {
            y.abs().min(n.abs())
        } else {
            y.abs()
        };
        let d = (off - 0.5 * self.inflow_width).max(0.0);
        let fall = 1.0 - x / w;
        self.rim_height * fall * fall * (d / w).min(1.0)
    }

    fn check(&self) -> Result<(), String> {
        for (v, n) in [
            (self.length, "length"),
            (self.width, "width"),
            (self.h, "h"),
            (self.central_slope_deg, "central_slope_deg"),
            (self.channel_slope_deg, "channel_slope_deg"),
            (self.channel_width, "channel_width"),
            (self.taper_length, "taper_length"),
            (self.bank_slope, "bank_slope"),
            (self.inflow_width, "inflow_width"),
            (self.rim_width, "rim_width"),
        ] {
            positive(v, n)?;
        }
        if !(self.channel_angle_deg.is_finite() && (0.0..80.0).contains(&self.channel_angle_deg)) {
            return Err("channel_angle_deg must be in [0, 80) degrees".into());
        }
        if !(self.rim_height.is_finite() && self.rim_height >= 0.0) {
            return Err("rim_height must be finite and >= 0 m".into());
        }
        if !(self.apex_depth >= 0.0 && self.channel_depth >= self.apex_depth) {
            return Err("expected 0 <= apex_depth <= channel_depth".into());
        }
        if self.width * 0.5 > self.length {
            return Err("width/2 must not exceed length (the fan surface would fall below 0 at the upstream corners)".into());
        }
        if (self.length / self.h) * (self.width / self.h) > 2.5e7 {
            return Err("h is too small for this fan (more than 5e7 triangles)".into());
        }
        Ok(())
    }
}

/// Generates the synthetic fan (see [`FanParams`]); bed z set, tags `inflow`,
/// `shoreline`, `wall`.
pub fn caraballeda_fan(p: &FanParams) -> Result<HostMesh, String> {
    p.check()?;
    let wi = 0.5 * p.inflow_width;
    let xs = grid_lines(&[0.0, p.length], p.h);
    let ys = grid_lines(&[-0.5 * p.width, 0.5 * p.width], p.h);
    let (by_name, by_num) = tag_table(&["inflow", "shoreline", "wall"]);
    let eps = 1e-9 * p.length;
    let mut mesh = structured(
        &xs,
        &ys,
        |_, _| true,
        |x, y| p.bed(x, y),
        |x, y| {
            if x.abs() < eps && y.abs() <= wi {
                by_name["inflow"]
            } else if (x - p.length).abs() < eps {
                by_name["shoreline"]
            } else {
                by_name["wall"]
            }
        },
    );
    mesh.tag_names = by_num;
    mesh.validate(Path::new("<caraballeda generator>"))
        .map_err(|e| e.message)?;
    Ok(mesh)
}
