//! Outlines of a domain to mesh: polygons with holes, a boundary tag per segment, and
//! breaklines, read from GeoJSON, WKT or a CSV ring.
//!
//! # Formats
//! - **GeoJSON** (a file starting with `{`): a `FeatureCollection`, a `Feature` or a bare
//!   geometry. `Polygon` and `MultiPolygon` geometries are the domain; `LineString` and
//!   `MultiLineString` geometries are breaklines. A polygon feature's `properties` may
//!   give `segment_tags`, a list of names, one per segment of its outer ring (segment
//!   *k* runs from vertex *k* to vertex *k + 1*), or `tag`, one name for every segment;
//!   `hole_tag` names the segments of its holes. Missing names are the default tag.
//! - **WKT** (a file starting with `POLYGON` or `MULTIPOLYGON`, any case): rings in
//!   parentheses, `x y` pairs separated by commas.
//! - **CSV**: one vertex per line, `x,y` or `x,y,tag` (the tag of the segment from this
//!   vertex to the next); a first line `x,y[,tag]` is a header; `#` starts a comment; a
//!   line `hole` starts a new ring, a hole of the polygon.
//!
//! A ring that repeats its first vertex at the end (as GeoJSON and WKT do) is closed by
//! that vertex, not given a zero-length segment. Coordinates are metres in the CRS of
//! the terrain raster. Rings need at least 3 distinct vertices; consecutive duplicate
//! vertices are dropped (with the tag of the first).

use crate::error::{InputError, Result};
use crate::input_file::{quote, read_bounded, MAX_INPUT_BYTES};
use serde_json::Value;
use std::path::Path;

/// Most vertices of an outline (all rings and breaklines).
pub const MAX_OUTLINE_VERTICES: usize = 1_000_000;

/// A closed ring of an outline.
#[derive(Clone, Debug, PartialEq)]
pub struct Ring {
    /// Vertices (x, y), m, not repeating the first.
    pub points: Vec<[f64; 2]>,
    /// Tag name of segment k (vertex k to vertex k + 1, the last one back to vertex 0).
    pub tags: Vec<String>,
    /// Whether the ring is a hole (a building) of the polygon before it.
    pub hole: bool,
}

/// A domain: outer rings and holes, and breaklines (open polylines forced as edges).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Outline {
    /// Outer rings, each followed by its holes.
    pub rings: Vec<Ring>,
    /// Breaklines, each at least two vertices.
    pub breaklines: Vec<Vec<[f64; 2]>>,
}

impl Outline {
    /// Plan area of the domain (outer rings less their holes), m².
    pub fn area(&self) -> f64 {
        self.rings
            .iter()
            .map(|r| {
                let a = ring_area(&r.points).abs();
                if r.hole {
                    -a
                } else {
                    a
                }
            })
            .sum()
    }

    /// Every ring segment as (start, end, tag name).
    pub fn segments(&self) -> impl Iterator<Item = ([f64; 2], [f64; 2], &str)> {
        self.rings.iter().flat_map(|r| {
            let n = r.points.len();
            (0..n).map(move |k| (r.points[k], r.points[(k + 1) % n], r.tags[k].as_str()))
        })
    }

    /// Overrides the tags of the first outer ring's segments: `(segment index, name)`.
    pub fn set_segment_tags(
        &mut self,
        tags: &[(usize, String)],
    ) -> std::result::Result<(), String> {
        let Some(r) = self.rings.first_mut() else {
            return Err("the outline has no ring".into());
        };
        for (k, name) in tags {
            let n = r.tags.len();
            let slot = r
                .tags
                .get_mut(*k)
                .ok_or_else(|| format!("segment {k} does not exist (the outer ring has {n})"))?;
            *slot = name.clone();
        }
        Ok(())
    }
}

/// Signed area of a ring (shoelace), m² (positive counter-clockwise).
pub fn ring_area(p: &[[f64; 2]]) -> f64 {
    let n = p.len();
    let mut a = 0.0;
    for k in 0..n {
        let (u, v) = (p[k], p[(k + 1) % n]);
        a += u[0] * v[1] - v[0] * u[1];
    }
    0.5 * a
}

/// Reads an outline; `default_tag` names segments that the file leaves unnamed.
pub fn read_outline(path: &Path, default_tag: &str) -> Result<Outline> {
    parse_outline(path, &read_bounded(path, MAX_INPUT_BYTES)?, default_tag)
}

/// Parses an outline by its first characters (see the module doc).
pub fn parse_outline(path: &Path, text: &str, default_tag: &str) -> Result<Outline> {
    let head = text.trim_start();
    let upper: String = head
        .chars()
        .take(12)
        .collect::<String>()
        .to_ascii_uppercase();
    let o = if head.starts_with('{') {
        parse_geojson(path, text, default_tag)?
    } else if upper.starts_with("POLYGON") || upper.starts_with("MULTIPOLYGON") {
        parse_wkt(path, head, default_tag)?
    } else {
        parse_csv(path, text, default_tag)?
    };
    check(path, &o)?;
    Ok(o)
}

fn check(path: &Path, o: &Outline) -> Result<()> {
    if o.rings.iter().all(|r| r.hole) {
        return Err(InputError::file(path, "the outline has no polygon"));
    }
    let n: usize = o.rings.iter().map(|r| r.points.len()).sum::<usize>()
        + o.breaklines.iter().map(Vec::len).sum::<usize>();
    if n > MAX_OUTLINE_VERTICES {
        return Err(InputError::file(
            path,
            format!("{n} vertices is more than the limit of {MAX_OUTLINE_VERTICES}"),
        ));
    }
    for (k, r) in o.rings.iter().enumerate() {
        if r.points.len() < 3 || ring_area(&r.points) == 0.0 {
            return Err(InputError::file(
                path,
                format!("ring {k} has fewer than 3 distinct vertices or no area"),
            ));
        }
    }
    for (k, b) in o.breaklines.iter().enumerate() {
        if b.len() < 2 {
            return Err(InputError::file(
                path,
                format!("breakline {k} has fewer than 2 distinct vertices"),
            ));
        }
    }
    Ok(())
}

/// A ring from its vertices and per-vertex tags; drops the closing repeat and
/// consecutive duplicates.
fn ring(mut pts: Vec<[f64; 2]>, mut tags: Vec<String>, hole: bool) -> Ring {
    if pts.len() > 1 && pts.first() == pts.last() {
        pts.pop();
        tags.truncate(pts.len());
    }
    let mut p = Vec::with_capacity(pts.len());
    let mut t: Vec<String> = Vec::with_capacity(pts.len());
    for (q, tag) in pts.into_iter().zip(tags) {
        if p.last() == Some(&q) {
            continue;
        }
        p.push(q);
        t.push(tag);
    }
    while p.len() > 1 && p.first() == p.last() {
        p.pop();
        t.pop();
    }
    Ring {
        points: p,
        tags: t,
        hole,
    }
}

fn polyline(pts: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    let mut p: Vec<[f64; 2]> = Vec::with_capacity(pts.len());
    for q in pts {
        if p.last() != Some(&q) {
            p.push(q);
        }
    }
    p
}

fn finite(path: &Path, x: f64, y: f64, at: &str) -> Result<[f64; 2]> {
    if x.is_finite() && y.is_finite() {
        Ok([x, y])
    } else {
        Err(InputError::file(
            path,
            format!("{at}: coordinates must be finite"),
        ))
    }
}

// ------------------------------------------------------------------------------ GeoJSON

fn parse_geojson(path: &Path, text: &str, default_tag: &str) -> Result<Outline> {
    let v: Value = serde_json::from_str(text)
        .map_err(|e| InputError::line(path, e.line().max(1), format!("not valid JSON: {e}")))?;
    let mut o = Outline::default();
    let empty = Value::Null;
    match v.get("type").and_then(Value::as_str) {
        Some("FeatureCollection") => {
            let fs = v.get("features").and_then(Value::as_array).ok_or_else(|| {
                InputError::file(path, "a FeatureCollection needs a `features` array")
            })?;
            for (k, f) in fs.iter().enumerate() {
                let props = f.get("properties").unwrap_or(&empty);
                let g = f.get("geometry").unwrap_or(&empty);
                geometry(path, &format!("feature {k}"), g, props, default_tag, &mut o)?;
            }
        }
        Some("Feature") => {
            let props = v.get("properties").unwrap_or(&empty);
            let g = v.get("geometry").unwrap_or(&empty);
            geometry(path, "the feature", g, props, default_tag, &mut o)?;
        }
        _ => geometry(path, "the geometry", &v, &empty, default_tag, &mut o)?,
    }
    Ok(o)
}

fn geometry(
    path: &Path,
    at: &str,
    g: &Value,
    props: &Value,
    default_tag: &str,
    o: &mut Outline,
) -> Result<()> {
    let err = |m: &str| InputError::file(path, format!("{at}: {m}"));
    let coords = g.get("coordinates");
    match g.get("type").and_then(Value::as_str) {
        Some("Polygon") => {
            let c = coords.ok_or_else(|| err("a Polygon needs `coordinates`"))?;
            polygon(path, at, c, props, default_tag, o)
        }
        Some("MultiPolygon") => {
            let c = coords
                .and_then(Value::as_array)
                .ok_or_else(|| err("a MultiPolygon needs `coordinates`"))?;
            for (k, p) in c.iter().enumerate() {
                polygon(
                    path,
                    &format!("{at}, polygon {k}"),
                    p,
                    props,
                    default_tag,
                    o,
                )?;
            }
            Ok(())
        }
        Some("LineString") => {
            let c = coords.ok_or_else(|| err("a LineString needs `coordinates`"))?;
            o.breaklines.push(polyline(positions(path, at, c)?));
            Ok(())
        }
        Some("MultiLineString") => {
            let c = coords
                .and_then(Value::as_array)
                .ok_or_else(|| err("a MultiLineString needs `coordinates`"))?;
            for l in c {
                o.breaklines.push(polyline(positions(path, at, l)?));
            }
            Ok(())
        }
        Some(t) => Err(err(&format!(
            "geometry type `{}` is not Polygon, MultiPolygon, LineString or MultiLineString",
            quote(t)
        ))),
        None => Err(err("expected a geometry with a `type`")),
    }
}

fn positions(path: &Path, at: &str, c: &Value) -> Result<Vec<[f64; 2]>> {
    let arr = c
        .as_array()
        .ok_or_else(|| InputError::file(path, format!("{at}: expected an array of positions")))?;
    arr.iter()
        .map(|p| {
            let x = p.get(0).and_then(Value::as_f64);
            let y = p.get(1).and_then(Value::as_f64);
            match (x, y) {
                (Some(x), Some(y)) => finite(path, x, y, at),
                _ => Err(InputError::file(
                    path,
                    format!("{at}: expected a position `[x, y]`"),
                )),
            }
        })
        .collect()
}

fn tag_list(path: &Path, at: &str, props: &Value) -> Result<Option<Vec<String>>> {
    match props.get("segment_tags") {
        None | Some(Value::Null) => Ok(None),
        Some(Value::Array(a)) => a
            .iter()
            .map(|t| {
                t.as_str().map(str::to_string).ok_or_else(|| {
                    InputError::file(path, format!("{at}: `segment_tags` must hold strings"))
                })
            })
            .collect::<Result<Vec<_>>>()
            .map(Some),
        Some(_) => Err(InputError::file(
            path,
            format!("{at}: `segment_tags` must be a list of names"),
        )),
    }
}

fn polygon(
    path: &Path,
    at: &str,
    c: &Value,
    props: &Value,
    default_tag: &str,
    o: &mut Outline,
) -> Result<()> {
    let rings = c
        .as_array()
        .filter(|r| !r.is_empty())
        .ok_or_else(|| InputError::file(path, format!("{at}: expected a list of rings")))?;
    let name = |key: &str| props.get(key).and_then(Value::as_str).map(str::to_string);
    let all = name("tag").unwrap_or_else(|| default_tag.to_string());
    let hole_tag = name("hole_tag").unwrap_or_else(|| default_tag.to_string());
    let seg = tag_list(path, at, props)?;
    for (k, r) in rings.iter().enumerate() {
        let pts = positions(path, &format!("{at}, ring {k}"), r)?;
        let n = pts.len();
        let tags: Vec<String> = if k > 0 {
            vec![hole_tag.clone(); n]
        } else if let Some(s) = &seg {
            let closed = n > 1 && pts.first() == pts.last();
            let want = if closed { n - 1 } else { n };
            if s.len() != want {
                return Err(InputError::file(
                    path,
                    format!(
                        "{at}: `segment_tags` has {} names for {want} segments of the outer ring",
                        s.len()
                    ),
                ));
            }
            let mut t = s.clone();
            t.resize(n, all.clone());
            t
        } else {
            vec![all.clone(); n]
        };
        o.rings.push(ring(pts, tags, k > 0));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------- WKT

fn parse_wkt(path: &Path, text: &str, default_tag: &str) -> Result<Outline> {
    let err = |m: String| InputError::file(path, format!("WKT: {m}"));
    let multi = text.to_ascii_uppercase().starts_with("MULTIPOLYGON");
    let body = &text[text.find('(').ok_or_else(|| err("expected `(`".into()))?..];
    // Nesting: polygon rings sit at depth 2 (POLYGON) or 3 (MULTIPOLYGON).
    let ring_depth = if multi { 3 } else { 2 };
    let mut o = Outline::default();
    let mut depth = 0usize;
    let mut current = String::new();
    let mut ring_in_polygon = 0usize;
    for ch in body.chars() {
        match ch {
            '(' => {
                depth += 1;
                if depth == ring_depth - 1 {
                    ring_in_polygon = 0;
                }
                if depth > ring_depth {
                    return Err(err("too many nested parentheses".into()));
                }
            }
            ')' => {
                if depth == ring_depth {
                    let mut pts = Vec::new();
                    for pair in current.split(',') {
                        let t: Vec<&str> = pair.split_whitespace().collect();
                        if t.len() < 2 {
                            return Err(err(format!(
                                "expected `x y`, found `{}`",
                                quote(pair.trim())
                            )));
                        }
                        let num = |s: &str| {
                            s.parse::<f64>().map_err(|_| {
                                err(format!("expected a number, found `{}`", quote(s)))
                            })
                        };
                        pts.push(finite(path, num(t[0])?, num(t[1])?, "WKT")?);
                    }
                    let n = pts.len();
                    o.rings.push(ring(
                        pts,
                        vec![default_tag.to_string(); n],
                        ring_in_polygon > 0,
                    ));
                    ring_in_polygon += 1;
                    current.clear();
                }
                depth = depth
                    .checked_sub(1)
                    .ok_or_else(|| err("unbalanced `)`".into()))?;
            }
            _ if depth == ring_depth => current.push(ch),
            _ if depth == 0 || ch.is_whitespace() || ch == ',' => {}
            _ => return Err(err(format!("unexpected `{ch}`"))),
        }
    }
    if depth != 0 {
        return Err(err("unbalanced `(` (truncated?)".into()));
    }
    Ok(o)
}

// ---------------------------------------------------------------------------------- CSV

fn parse_csv(path: &Path, text: &str, default_tag: &str) -> Result<Outline> {
    let mut o = Outline::default();
    let mut pts = Vec::new();
    let mut tags = Vec::new();
    let mut hole = false;
    for (i, raw) in text.lines().enumerate() {
        let l = raw.split('#').next().unwrap_or("").trim();
        if l.is_empty() {
            continue;
        }
        if l.eq_ignore_ascii_case("hole") {
            if !pts.is_empty() {
                o.rings.push(ring(
                    std::mem::take(&mut pts),
                    std::mem::take(&mut tags),
                    hole,
                ));
            }
            hole = true;
            continue;
        }
        let f: Vec<&str> = l.split(',').map(str::trim).collect();
        if i == 0 && f[0].eq_ignore_ascii_case("x") {
            continue;
        }
        if f.len() < 2 || f.len() > 3 {
            return Err(InputError::line(
                path,
                i + 1,
                format!("expected `x,y` or `x,y,tag`, found `{}`", quote(l)),
            ));
        }
        let num = |s: &str| {
            s.parse::<f64>().map_err(|_| {
                InputError::line(
                    path,
                    i + 1,
                    format!("expected a number, found `{}`", quote(s)),
                )
            })
        };
        let (x, y) = (num(f[0])?, num(f[1])?);
        if !(x.is_finite() && y.is_finite()) {
            return Err(InputError::line(path, i + 1, "coordinates must be finite"));
        }
        pts.push([x, y]);
        tags.push(
            f.get(2)
                .filter(|t| !t.is_empty())
                .map_or(default_tag, |t| t)
                .to_string(),
        );
    }
    if !pts.is_empty() {
        o.rings.push(ring(pts, tags, hole));
    }
    if o.rings.is_empty() {
        return Err(InputError::file(
            path,
            "no vertices (expected lines `x,y[,tag]`)",
        ));
    }
    Ok(o)
}
