//! Contact geometry: sphere against a bed triangle and against a vertical wall.
//!
//! The bed is one-sided (its up side, `n_z > 0`); a wall is a vertical, infinite plane
//! through a boundary edge, one-sided towards the domain (the left of the edge walked from
//! its first to its second endpoint, i.e. a counter-clockwise boundary).

use crate::real::Real;
use nalgebra::Vector3;

/// Which feature of a triangle holds the closest point.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Feature {
    /// The interior of the face.
    Face,
    /// Edge `k` (0: v0-v1, 1: v1-v2, 2: v2-v0).
    Edge(u8),
    /// Vertex `k`.
    Vertex(u8),
}

/// Closest point of triangle `(a, b, c)` to `p`, with the feature that holds it (Ericson,
/// *Real-Time Collision Detection*, §5.1.5, Voronoi regions). Degenerate triangles do not
/// divide by zero: a zero denominator falls back to the nearer endpoint.
pub fn closest_point_on_triangle<R: Real>(
    p: &Vector3<R>,
    a: &Vector3<R>,
    b: &Vector3<R>,
    c: &Vector3<R>,
) -> (Vector3<R>, Feature) {
    let z = R::ZERO;
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(&ap);
    let d2 = ac.dot(&ap);
    if d1 <= z && d2 <= z {
        return (*a, Feature::Vertex(0));
    }
    let bp = p - b;
    let d3 = ab.dot(&bp);
    let d4 = ac.dot(&bp);
    if d3 >= z && d4 <= d3 {
        return (*b, Feature::Vertex(1));
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= z && d1 >= z && d3 <= z {
        let den = d1 - d3;
        let v = if den > z { d1 / den } else { z };
        return (a + ab * v, Feature::Edge(0));
    }
    let cp = p - c;
    let d5 = ab.dot(&cp);
    let d6 = ac.dot(&cp);
    if d6 >= z && d5 <= d6 {
        return (*c, Feature::Vertex(2));
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= z && d2 >= z && d6 <= z {
        let den = d2 - d6;
        let w = if den > z { d2 / den } else { z };
        return (a + ac * w, Feature::Edge(2));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= z && (d4 - d3) >= z && (d5 - d6) >= z {
        let den = (d4 - d3) + (d5 - d6);
        let w = if den > z { (d4 - d3) / den } else { z };
        return (b + (c - b) * w, Feature::Edge(1));
    }
    let den = va + vb + vc;
    if den <= z {
        return (*a, Feature::Vertex(0));
    }
    let v = vb / den;
    let w = vc / den;
    (a + ab * v + ac * w, Feature::Face)
}

/// A sphere–bed-triangle contact candidate.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct BedHit<R: Real> {
    /// Triangle id given by the terrain.
    pub id: u32,
    /// Unit normal from the bed to the sphere centre.
    pub normal: Vector3<R>,
    /// Overlap δ, m (positive in contact).
    pub overlap: R,
    /// Distance from the centre to the closest point, m (used to rank shadowed features).
    pub dist: R,
    /// Feature holding the closest point (its endpoints: [`feature_ends`]).
    pub feature: Feature,
    /// Whether the normal is the triangle's own (a face, or an edge or vertex right
    /// below the centre: within 0.1° of it), so a gap to it closes along the plane's
    /// normal.
    pub flat: bool,
}

/// Contact of a sphere (centre `p`, radius `r`, m) with bed triangle `tri`, if any.
///
/// Face contacts use the signed distance to the triangle's plane along its upward normal,
/// so a centre that has sunk below the plane (but by less than `r`) is still pushed up.
/// Edge and vertex contacts use the direction from the closest point and count only from
/// the upper side.
pub fn bed_contact<R: Real>(id: u32, p: &Vector3<R>, r: R, tri: &[[R; 3]; 3]) -> Option<BedHit<R>> {
    // Bounding-box rejection (no arithmetic beyond comparisons): most triangles a mesh
    // reports near a particle are out of reach.
    // z first: over a bed, the vertical test rejects the particles that are up in the flow.
    for (k, pk) in [(2, p.z), (0, p.x), (1, p.y)] {
        let lo = tri[0][k].min(tri[1][k]).min(tri[2][k]);
        let hi = tri[0][k].max(tri[1][k]).max(tri[2][k]);
        if pk + r < lo || pk - r > hi {
            return None;
        }
    }
    let v = |k: usize| Vector3::new(tri[k][0], tri[k][1], tri[k][2]);
    let (a, b, c) = (v(0), v(1), v(2));
    let mut nt = (b - a).cross(&(c - a));
    if nt.z < R::ZERO {
        nt = -nt;
    }
    // Cheap rejection before any square root: a centre at least `r` above the plane (or
    // `r` below it) cannot touch the triangle.
    let s_un = (p - a).dot(&nt);
    let l2 = nt.dot(&nt);
    if l2 <= R::ZERO || s_un * s_un >= r * r * l2 {
        return None;
    }
    let len = l2.sqrt();
    nt /= len;
    let (q, feature) = closest_point_on_triangle(p, &a, &b, &c);
    match feature {
        Feature::Face => {
            let s = (p - a).dot(&nt);
            if s >= r || s <= -r {
                return None;
            }
            Some(BedHit {
                id,
                normal: nt,
                overlap: r - s,
                dist: s.abs(),
                feature,
                flat: true,
            })
        }
        Feature::Edge(_) | Feature::Vertex(_) => {
            let d = p - q;
            if d.dot(&nt) <= R::ZERO {
                return None;
            }
            let dist2 = d.dot(&d);
            if dist2 >= r * r {
                return None;
            }
            let dist = dist2.sqrt();
            let along = d.dot(&nt);
            let flat = along * along >= R::from_f64(1.0 - 3e-6) * dist2;
            Some(BedHit {
                id,
                normal: d / dist,
                overlap: r - dist,
                dist,
                feature,
                flat,
            })
        }
    }
}

/// The endpoints of an edge or vertex `feature` of triangle `tri` (for a vertex both are
/// the vertex); `None` for the face.
pub fn feature_ends<R: Real>(feature: Feature, tri: &[[R; 3]; 3]) -> Option<[[R; 3]; 2]> {
    match feature {
        Feature::Face => None,
        Feature::Edge(k) => Some([tri[k as usize % 3], tri[(k as usize + 1) % 3]]),
        Feature::Vertex(k) => Some([tri[k as usize % 3], tri[k as usize % 3]]),
    }
}

/// Whether triangle `tri` contains vertex `x` (bit-for-bit equal coordinates: shared mesh
/// nodes give identical coordinates, so no tolerance is needed).
fn has_vertex<R: Real>(tri: &[[R; 3]; 3], x: &[R; 3]) -> bool {
    tri.iter()
        .any(|v| v[0] == x[0] && v[1] == x[1] && v[2] == x[2])
}

/// Whether the edge or vertex contact `hit` with triangle `tri` is shadowed by triangle
/// `other` (id `other_id`, contact distance `other_dist`): `other` contains the feature,
/// and its own closest point is nearer (ties broken by the lower id). A sphere above a
/// shared edge or vertex of a triangulated bed then feels one contact, not one per
/// triangle, while a sphere in a concave valley keeps one face contact per side.
pub fn is_shadowed<R: Real>(
    hit: &BedHit<R>,
    tri: &[[R; 3]; 3],
    other_id: u32,
    other_dist: R,
    other: &[[R; 3]; 3],
) -> bool {
    if other_id == hit.id {
        return false;
    }
    let Some(ends) = feature_ends(hit.feature, tri) else {
        return false;
    };
    let closer = other_dist < hit.dist || (other_dist == hit.dist && other_id < hit.id);
    closer && has_vertex(other, &ends[0]) && has_vertex(other, &ends[1])
}

/// Contact of a sphere (centre `p`, radius `r`, m) with the vertical wall through the 2D
/// segment `a → b` (m), whose inward side is on the left. Returns `(normal, overlap)` with
/// the unit normal pointing into the domain, if the centre projects onto the segment and
/// lies within `r` of the wall plane (in front of it, or behind it by less than `r`).
/// Wall ends (convex corners) are not contacts of their own.
pub fn wall_contact<R: Real>(
    p: &Vector3<R>,
    r: R,
    a: [R; 2],
    b: [R; 2],
) -> Option<(Vector3<R>, R)> {
    let ex = b[0] - a[0];
    let ey = b[1] - a[1];
    let l2 = ex * ex + ey * ey;
    if l2 <= R::ZERO {
        return None;
    }
    let px = p.x - a[0];
    let py = p.y - a[1];
    let t = px * ex + py * ey;
    if t < R::ZERO || t > l2 {
        return None;
    }
    // Signed distance times the length, compared before any square root.
    let s_un = ey * px - ex * py;
    let s_un = -s_un;
    if s_un * s_un >= r * r * l2 {
        return None;
    }
    let l = l2.sqrt();
    let nx = -ey / l;
    let ny = ex / l;
    let s = px * nx + py * ny;
    if s >= r || s <= -r {
        return None;
    }
    Some((Vector3::new(nx, ny, R::ZERO), r - s))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangle_regions() {
        let a = Vector3::new(0.0f64, 0.0, 0.0);
        let b = Vector3::new(1.0, 0.0, 0.0);
        let c = Vector3::new(0.0, 1.0, 0.0);
        let (q, f) = closest_point_on_triangle(&Vector3::new(0.2, 0.2, 1.0), &a, &b, &c);
        assert_eq!(f, Feature::Face);
        assert!((q - Vector3::new(0.2, 0.2, 0.0)).norm_squared() < 1e-30);
        let (_, f) = closest_point_on_triangle(&Vector3::new(-1.0, -1.0, 1.0), &a, &b, &c);
        assert_eq!(f, Feature::Vertex(0));
        let (q, f) = closest_point_on_triangle(&Vector3::new(0.5, -1.0, 0.0), &a, &b, &c);
        assert_eq!(f, Feature::Edge(0));
        assert_eq!(q, Vector3::new(0.5, 0.0, 0.0));
        let (_, f) = closest_point_on_triangle(&Vector3::new(1.0, 1.0, 0.0), &a, &b, &c);
        assert_eq!(f, Feature::Edge(1));
    }

    #[test]
    fn wall_side() {
        let p = Vector3::new(0.5f64, 0.1, 3.0);
        let (n, d) = wall_contact(&p, 0.2, [0.0, 0.0], [1.0, 0.0]).unwrap();
        assert_eq!(n, Vector3::new(0.0, 1.0, 0.0));
        assert!((d - 0.1).abs() < 1e-15);
        assert!(wall_contact(&p, 0.05, [0.0, 0.0], [1.0, 0.0]).is_none());
    }
}
