//! The host mesh: nodes, 3-node triangles and tagged boundary edges, with its readers
//! ([`gmsh`], [`triangle`]), generators ([`generate`]), the mesher of outlines over
//! terrain rasters ([`mesher`], outlines in [`outline`]) and the order the kernel
//! stores meshes in ([`renumber`]).
//!
//! Coordinates are metres in a horizontal plane (x, y) with the bed elevation z (m).
//! Triangles are stored counter-clockwise (readers reorient clockwise ones). A boundary
//! edge `(a, b, tag)` is an edge of exactly one triangle; boundary edges that carry no
//! tag are left to the solver's default (a wall).

pub mod generate;
pub mod gmsh;
pub mod mesher;
pub mod outline;
pub mod renumber;
pub mod triangle;
pub mod validity;

pub use validity::MeshSource;

use crate::error::{InputError, Result};
use crate::input_file::quote;
use std::collections::BTreeMap;
use std::path::Path;

/// A triangular mesh on the host, in f64 and SI units.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct HostMesh {
    /// Node x coordinates, m.
    pub x: Vec<f64>,
    /// Node y coordinates, m.
    pub y: Vec<f64>,
    /// Node bed elevations z, m.
    pub z: Vec<f64>,
    /// Triangles as node indices, counter-clockwise.
    pub triangles: Vec<[u32; 3]>,
    /// Tagged boundary edges `(node a, node b, tag)`.
    pub boundary: Vec<(u32, u32, u32)>,
    /// Names of the tags (Gmsh physical names, generator names, scene-given names).
    pub tag_names: BTreeMap<u32, String>,
}

/// Geometric quality of a [`HostMesh`] (the kernel's `MeshQuality` is what its `Mesh`
/// measures when it is built).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct HostMeshQuality {
    /// Smallest interior angle of any triangle, degrees.
    pub min_angle_deg: f64,
    /// Largest interior angle of any triangle, degrees.
    pub max_angle_deg: f64,
    /// Shortest edge, m.
    pub min_edge: f64,
    /// Longest edge, m.
    pub max_edge: f64,
    /// Mean edge length, m (each triangle's three edges counted once per triangle).
    pub mean_edge: f64,
    /// Total plan area, m².
    pub area: f64,
}

/// A point found in a mesh: the triangle that holds it and its barycentric weights.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Located {
    /// Triangle index.
    pub triangle: u32,
    /// Barycentric weights of the triangle's three nodes (sum 1).
    pub weights: [f64; 3],
}

/// Relative tolerance of point location, as a fraction of the barycentric weight: a point
/// that far outside a triangle (about 1e-9 of its size) still counts as inside, so nodes
/// on an edge of the mesh are found.
const LOCATE_TOL: f64 = 1e-9;

impl HostMesh {
    /// Number of nodes.
    pub fn node_count(&self) -> usize {
        self.x.len()
    }

    /// Signed area of triangle `t`, m² (positive when counter-clockwise).
    pub fn signed_area(&self, t: usize) -> f64 {
        let [a, b, c] = self.triangles[t].map(|i| i as usize);
        0.5 * ((self.x[b] - self.x[a]) * (self.y[c] - self.y[a])
            - (self.x[c] - self.x[a]) * (self.y[b] - self.y[a]))
    }

    /// The tag with this physical name, if any.
    pub fn tag_by_name(&self, name: &str) -> Option<u32> {
        self.tag_names
            .iter()
            .find(|(_, n)| n.as_str() == name)
            .map(|(t, _)| *t)
    }

    /// The tags used by boundary edges, with their edge counts, in tag order.
    pub fn tag_counts(&self) -> BTreeMap<u32, usize> {
        let mut m = BTreeMap::new();
        for &(_, _, t) in &self.boundary {
            *m.entry(t).or_insert(0) += 1;
        }
        m
    }

    /// Every boundary edge (edge of exactly one triangle), oriented as in its triangle
    /// (counter-clockwise, so the domain is on the left), sorted by node pair.
    pub fn boundary_edges(&self) -> Vec<(u32, u32)> {
        validity::boundary_of(self)
            .into_iter()
            .map(|(a, b, _)| (a, b))
            .collect()
    }

    /// Checks the mesh (see [`validity`]): its records (finite coordinates, at least one
    /// triangle, valid and distinct indices, no zero-area triangle, every node used,
    /// every tagged boundary edge an edge of exactly one triangle) and that it is one
    /// sheet (no duplicate nodes, no edge of three triangles, no overlap). Reorients
    /// clockwise triangles. `file` names the source in errors.
    pub fn validate(&mut self, file: &Path) -> Result<()> {
        validity::validate(self, &MeshSource::file(file))
    }

    /// [`Self::validate`] for a mesh read from a file: `tri_lines[t]` and
    /// `edge_lines[k]` are the lines of triangle `t` and boundary edge `k` (empty slices
    /// when unknown), so that errors point at the line.
    pub fn validate_at(
        &mut self,
        file: &Path,
        tri_lines: &[usize],
        edge_lines: &[usize],
    ) -> Result<()> {
        let src = MeshSource {
            tri_lines,
            edge_lines,
            ..MeshSource::file(file)
        };
        validity::validate(self, &src)
    }

    /// [`Self::validate`] with the file and line of every record.
    pub fn validate_from(&mut self, src: &MeshSource<'_>) -> Result<()> {
        validity::validate(self, src)
    }

    fn edge_len(&self, a: u32, b: u32) -> f64 {
        let (a, b) = (a as usize, b as usize);
        let (dx, dy) = (self.x[b] - self.x[a], self.y[b] - self.y[a]);
        (dx * dx + dy * dy).sqrt()
    }

    /// Angles (degrees), edge lengths (m) and area (m²) of the mesh.
    pub fn quality(&self) -> HostMeshQuality {
        let mut q = HostMeshQuality {
            min_angle_deg: 180.0,
            max_angle_deg: 0.0,
            min_edge: f64::INFINITY,
            max_edge: 0.0,
            mean_edge: 0.0,
            area: 0.0,
        };
        let mut sum = 0.0;
        for (t, tri) in self.triangles.iter().enumerate() {
            let l = [
                self.edge_len(tri[1], tri[2]),
                self.edge_len(tri[2], tri[0]),
                self.edge_len(tri[0], tri[1]),
            ];
            for k in 0..3 {
                let (a, b, c) = (l[k], l[(k + 1) % 3], l[(k + 2) % 3]);
                // Law of cosines for the angle opposite edge a.
                let cos = ((b * b + c * c - a * a) / (2.0 * b * c)).clamp(-1.0, 1.0);
                let ang = libm::acos(cos).to_degrees();
                q.min_angle_deg = q.min_angle_deg.min(ang);
                q.max_angle_deg = q.max_angle_deg.max(ang);
                q.min_edge = q.min_edge.min(a);
                q.max_edge = q.max_edge.max(a);
                sum += a;
            }
            q.area += self.signed_area(t).abs();
        }
        q.mean_edge = sum / (3 * self.triangles.len()).max(1) as f64;
        q
    }

    /// Barycentric weights of `(px, py)` in triangle `t`.
    pub fn barycentric(&self, t: usize, px: f64, py: f64) -> [f64; 3] {
        let [a, b, c] = self.triangles[t].map(|i| i as usize);
        let area2 = 2.0 * self.signed_area(t);
        let w0 =
            ((self.x[b] - px) * (self.y[c] - py) - (self.x[c] - px) * (self.y[b] - py)) / area2;
        let w1 =
            ((self.x[c] - px) * (self.y[a] - py) - (self.x[a] - px) * (self.y[c] - py)) / area2;
        [w0, w1, 1.0 - w0 - w1]
    }

    /// Finds the first triangle (in index order) holding `(px, py)`, by a linear scan.
    /// Use [`PointLocator`] for many points.
    pub fn locate(&self, px: f64, py: f64) -> Option<Located> {
        (0..self.triangles.len()).find_map(|t| {
            let w = self.barycentric(t, px, py);
            w.iter().all(|&wi| wi >= -LOCATE_TOL).then_some(Located {
                triangle: t as u32,
                weights: w,
            })
        })
    }

    /// Bounding box `(xmin, ymin, xmax, ymax)`, m.
    pub fn bbox(&self) -> (f64, f64, f64, f64) {
        let mut b = (
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        );
        for i in 0..self.x.len() {
            b.0 = b.0.min(self.x[i]);
            b.1 = b.1.min(self.y[i]);
            b.2 = b.2.max(self.x[i]);
            b.3 = b.3.max(self.y[i]);
        }
        b
    }

    /// Renumbers the tags so that every name given in `names` maps to its number, for
    /// meshes (Triangle) that carry numbers only. Names already present are kept.
    pub fn name_tags(&mut self, names: &BTreeMap<String, u32>) {
        for (name, &tag) in names {
            self.tag_names.insert(tag, name.clone());
        }
    }

    /// Interpolates a nodal field at a located point.
    pub fn interpolate(&self, loc: &Located, field: &[f64]) -> f64 {
        let tri = self.triangles[loc.triangle as usize];
        (0..3)
            .map(|k| loc.weights[k] * field[tri[k] as usize])
            .sum()
    }
}

/// Uniform-bucket point location over a mesh, deterministic (first triangle in index
/// order wins when a point lies on a shared edge).
pub struct PointLocator<'a> {
    mesh: &'a HostMesh,
    x0: f64,
    y0: f64,
    cell: f64,
    nx: usize,
    ny: usize,
    buckets: Vec<Vec<u32>>,
}

impl<'a> PointLocator<'a> {
    /// Builds the buckets (about one triangle per bucket).
    pub fn new(mesh: &'a HostMesh) -> Self {
        let (x0, y0, x1, y1) = mesh.bbox();
        let nt = mesh.triangles.len().max(1) as f64;
        let area = ((x1 - x0) * (y1 - y0)).max(f64::MIN_POSITIVE);
        let mut cell = (area / nt).sqrt();
        if !(cell > 0.0) || !cell.is_finite() {
            cell = 1.0;
        }
        let nx = (((x1 - x0) / cell).ceil() as usize).clamp(1, 4096);
        let ny = (((y1 - y0) / cell).ceil() as usize).clamp(1, 4096);
        let cell = ((x1 - x0) / nx as f64)
            .max((y1 - y0) / ny as f64)
            .max(1e-300);
        let mut buckets = vec![Vec::new(); nx * ny];
        for (t, tri) in mesh.triangles.iter().enumerate() {
            let xs = tri.map(|i| mesh.x[i as usize]);
            let ys = tri.map(|i| mesh.y[i as usize]);
            let (bx0, bx1) = (xs[0].min(xs[1]).min(xs[2]), xs[0].max(xs[1]).max(xs[2]));
            let (by0, by1) = (ys[0].min(ys[1]).min(ys[2]), ys[0].max(ys[1]).max(ys[2]));
            let i0 = Self::clampi((bx0 - x0) / cell, nx);
            let i1 = Self::clampi((bx1 - x0) / cell, nx);
            let j0 = Self::clampi((by0 - y0) / cell, ny);
            let j1 = Self::clampi((by1 - y0) / cell, ny);
            for j in j0..=j1 {
                for i in i0..=i1 {
                    buckets[j * nx + i].push(t as u32);
                }
            }
        }
        PointLocator {
            mesh,
            x0,
            y0,
            cell,
            nx,
            ny,
            buckets,
        }
    }

    fn clampi(v: f64, n: usize) -> usize {
        if v.is_finite() && v > 0.0 {
            (v as usize).min(n - 1)
        } else {
            0
        }
    }

    /// The triangles whose bounding box may hold `(px, py)`, in index order.
    fn candidates(&self, px: f64, py: f64) -> &[u32] {
        let (x0, y0) = (self.x0, self.y0);
        let x1 = x0 + self.cell * self.nx as f64;
        let y1 = y0 + self.cell * self.ny as f64;
        let slack = self.cell * 1e-9;
        if !(px >= x0 - slack && px <= x1 + slack && py >= y0 - slack && py <= y1 + slack) {
            return &[];
        }
        let i = Self::clampi((px - self.x0) / self.cell, self.nx);
        let j = Self::clampi((py - self.y0) / self.cell, self.ny);
        &self.buckets[j * self.nx + i]
    }

    /// The triangle holding `(px, py)` and its weights, or `None` outside the mesh.
    pub fn locate(&self, px: f64, py: f64) -> Option<Located> {
        self.candidates(px, py).iter().find_map(|&t| {
            let w = self.mesh.barycentric(t as usize, px, py);
            w.iter().all(|&wi| wi >= -LOCATE_TOL).then_some(Located {
                triangle: t,
                weights: w,
            })
        })
    }
}

/// Largest node or triangle count of a mesh: the kernel indexes them with 31 bits.
pub const MAX_MESH_RECORDS: usize = (1 << 31) - 1;

/// Fields a line keeps in place; a line with more spills them all to the heap.
const INLINE_TOKENS: usize = 12;

/// The whitespace-separated fields of one line, as a slice (`Deref`): the first
/// [`INLINE_TOKENS`] in place, so that a record line (a node, an element) costs no
/// allocation.
pub(crate) struct Tokens<'a> {
    inline: [&'a str; INLINE_TOKENS],
    len: usize,
    /// All the fields, where the line has more than [`INLINE_TOKENS`].
    spill: Vec<&'a str>,
}

impl<'a> Tokens<'a> {
    /// The fields of `line` as `str::split_whitespace` splits it; a line of ASCII text
    /// without a vertical tab (the one ASCII character that is Unicode white space but
    /// not ASCII white space) is split bytewise, the same fields.
    fn split(line: &'a str) -> Self {
        if line.bytes().all(|b| b.is_ascii() && b != 0x0B) {
            Self::collect(line.split_ascii_whitespace())
        } else {
            Self::collect(line.split_whitespace())
        }
    }

    fn collect(fields: impl Iterator<Item = &'a str>) -> Self {
        let mut t = Tokens {
            inline: [""; INLINE_TOKENS],
            len: 0,
            spill: Vec::new(),
        };
        for tok in fields {
            if t.len < INLINE_TOKENS {
                t.inline[t.len] = tok;
            } else {
                if t.spill.is_empty() {
                    t.spill.extend_from_slice(&t.inline);
                }
                t.spill.push(tok);
            }
            t.len += 1;
        }
        t
    }
}

impl<'a> std::ops::Deref for Tokens<'a> {
    type Target = [&'a str];
    fn deref(&self) -> &[&'a str] {
        if self.len > INLINE_TOKENS {
            &self.spill
        } else {
            &self.inline[..self.len]
        }
    }
}

/// A cursor over the lines of a text file that keeps line numbers for errors and skips
/// blank lines (and, when `comment` is set, everything after that character). It reads
/// the text lazily, so it allocates nothing however many lines the file has.
pub(crate) struct Lines<'a> {
    file: &'a Path,
    text: &'a str,
    rest: std::iter::Enumerate<std::str::Lines<'a>>,
    comment: Option<char>,
    /// The next non-blank line, read ahead.
    ahead: Option<(usize, &'a str)>,
    /// The line number of the last line returned (0 before the first).
    last: usize,
}

impl<'a> Lines<'a> {
    pub(crate) fn new(file: &'a Path, text: &'a str, comment: Option<char>) -> Self {
        let mut lines = Lines {
            file,
            text,
            rest: text.lines().enumerate(),
            comment,
            ahead: None,
            last: 0,
        };
        lines.ahead = lines.read_ahead();
        lines
    }

    fn read_ahead(&mut self) -> Option<(usize, &'a str)> {
        for (i, l) in self.rest.by_ref() {
            let l = match self.comment {
                Some(c) => l.split(c).next().unwrap_or(""),
                None => l,
            };
            let l = l.trim();
            if !l.is_empty() {
                return Some((i + 1, l));
            }
        }
        None
    }

    /// Line number of the last line returned (or of the first line, before any).
    pub(crate) fn last_line(&self) -> usize {
        if self.last == 0 {
            self.ahead.map_or(1, |l| l.0)
        } else {
            self.last
        }
    }

    pub(crate) fn at_end(&self) -> bool {
        self.ahead.is_none()
    }

    /// The next non-blank line, or an error "truncated: expected WHAT".
    pub(crate) fn next(&mut self, what: &str) -> Result<(usize, &'a str)> {
        match self.ahead {
            Some(l) => {
                self.last = l.0;
                self.ahead = self.read_ahead();
                Ok(l)
            }
            None => Err(InputError::line(
                self.file,
                self.last.max(1),
                format!("file ends early: expected {what}"),
            )),
        }
    }

    /// The next line split into whitespace tokens.
    pub(crate) fn tokens(&mut self, what: &str) -> Result<(usize, Tokens<'a>)> {
        let (n, l) = self.next(what)?;
        Ok((n, Tokens::split(l)))
    }

    pub(crate) fn err(&self, line: usize, msg: impl Into<String>) -> InputError {
        InputError::line(self.file, line, msg)
    }

    /// The file being read.
    pub(crate) fn file(&self) -> &'a Path {
        self.file
    }

    /// Bytes of the text from the next unread line on.
    fn remaining_bytes(&self) -> usize {
        match self.ahead {
            Some((_, l)) => self.text.len() - (l.as_ptr() as usize - self.text.as_ptr() as usize),
            None => 0,
        }
    }

    /// Checks a record count read at `line` before anything is looped or allocated for
    /// it: at most `limit`, and no more than the rest of the file can hold (a record is
    /// at least one character and a newline). Returns how many records to reserve room
    /// for: `count`, but no more than fit in the rest of the file at `tokens`
    /// one-character fields and a separator each, so that a wrong count reserves
    /// nothing large and is reported where the records run out.
    pub(crate) fn check_count(
        &self,
        line: usize,
        count: usize,
        tokens: usize,
        limit: usize,
        what: &str,
    ) -> Result<usize> {
        if count > limit {
            return Err(self.err(
                line,
                format!("{count} {what} is more than the limit of {limit}"),
            ));
        }
        let bytes = self.remaining_bytes() + 1;
        let room = bytes / 2;
        if count > room {
            return Err(self.err(
                line,
                format!("the count says {count} {what}, but the rest of the file can hold at most {room} records (is the count wrong or the file truncated?)"),
            ));
        }
        Ok(count.min(bytes / tokens.max(1).saturating_mul(2)))
    }
}

/// Parses token `k` of a record as `T`, naming the field in the error.
pub(crate) fn field<T: std::str::FromStr>(
    lines: &Lines<'_>,
    line: usize,
    toks: &[&str],
    k: usize,
    what: &str,
) -> Result<T> {
    let tok = toks.get(k).ok_or_else(|| {
        lines.err(
            line,
            format!(
                "expected {what} in field {} but the line has {} fields",
                k + 1,
                toks.len()
            ),
        )
    })?;
    tok.parse::<T>()
        .map_err(|_| lines.err(line, format!("expected {what}, found `{}`", quote(tok))))
}

/// Parses a finite float field.
pub(crate) fn float_field(
    lines: &Lines<'_>,
    line: usize,
    toks: &[&str],
    k: usize,
    what: &str,
) -> Result<f64> {
    let v: f64 = field(lines, line, toks, k, what)?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(lines.err(
            line,
            format!("expected a finite {what}, found `{}`", quote(toks[k])),
        ))
    }
}

/// Reads a mesh file by its extension: `.msh` (Gmsh 2.2 or 4.1 ASCII) or `.node`
/// (Triangle; reads the `.ele` beside it and the `.poly` if present).
pub fn read_mesh(path: &Path) -> Result<HostMesh> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("msh") => gmsh::read_msh(path),
        Some("node") | Some("ele") | Some("poly") => {
            let node = path.with_extension("node");
            let ele = path.with_extension("ele");
            let poly = path.with_extension("poly");
            triangle::read_triangle(&node, &ele, poly.exists().then_some(poly.as_path()))
        }
        _ => Err(InputError::file(
            path,
            "unknown mesh format: expected a `.msh` (Gmsh) or `.node` (Triangle) file",
        )),
    }
}
