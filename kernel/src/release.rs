//! Clear placement of released particles.
//!
//! A sphere released into the store where another one already is starts with an overlap
//! δ, and the linear normal spring (paper eq 17) returns the stored energy ½ K_N δ² as
//! kinetic energy within one contact duration: with the stiffness of a field run, two
//! boulders released half into each other leave at tens to hundreds of m/s. A release
//! spot in a timed source is drawn independently of what is already there (boulders of
//! the previous batch may still sit on it), so the spot must be checked at insertion
//! time, against the particles present then. [`place_clear`] does this the same way for
//! the host harness and for [`image::run`](crate::image::run), so both give the same bits.
//!
//! Rule, in this order (all in the working precision, fixed order, no randomness):
//! 1. the drawn spot is kept if the sphere there is clear of every particle still in
//!    the domain by a gap of 1 % of its radius ([`CLEARANCE`]); a clear spot is returned
//!    unchanged, bit for bit;
//! 2. otherwise the spot moves along a square spiral around the drawn one, ring after
//!    ring with a step of one radius, up to [`RINGS`] rings (a search radius of
//!    `RINGS · R`); each candidate must lie inside the mesh, clear the walls and the
//!    particles, and keeps the drawn spot's height above the bed measured along the bed
//!    normal (so a sphere released resting on the bed rests on the bed at its new spot);
//! 3. if no candidate is clear, the sphere is raised at its drawn spot until it clears
//!    every particle below it, and falls onto them (energy m g Δz, not a spring's).
//!
//! A release may also be *carried by the flow* ([`with_flow`]): a boulder that reaches a
//! fan apex arrives with the flow that brought it, not at rest in it. It then starts with
//! the depth-averaged fluid velocity at its (placed) centre, turned tangent to the bed,
//! and zero velocity where the bed is dry. Both paths call it after [`place_clear`].

use crate::dem::{Dem, Locate, NewParticle, ParticleState, Terrain};
use crate::fluid::Fluid;
use crate::mesh::Location;
use crate::real::Real;

/// Rings of the square spiral searched around an occupied spot.
pub const RINGS: i32 = 12;

/// Gap left between a placed sphere and its neighbours, as a fraction of its radius.
pub const CLEARANCE: f64 = 0.01;

/// Where [`place_clear`] put a particle.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Placement {
    /// The drawn spot was clear and is kept unchanged.
    AsDrawn,
    /// Moved sideways to the first clear spot of this ring of the spiral (1 ..= RINGS).
    Moved {
        /// Ring of the spiral (the offset is at most `ring` radii in x and in y).
        ring: u32,
    },
    /// No clear spot within the spiral: raised above the particles at the drawn spot.
    Raised,
}

/// The particle `p` moved, if need be, to a spot clear of the particles already in
/// `dem` and of the walls (see the module docs for the rule), and how it was placed.
pub fn place_clear<R: Real, T: Terrain<R>, const C: usize>(
    dem: &Dem<'_, R, C>,
    terrain: &T,
    p: NewParticle<R>,
) -> (NewParticle<R>, Placement) {
    let r = p.radius;
    let gap = r * R::from_f64(CLEARANCE);
    if !(r > R::ZERO) || !p.position.iter().all(|x| x.is_finite()) {
        // Invalid data: leave it to `Dem::insert`, which refuses it with a clear error.
        return (p, Placement::AsDrawn);
    }
    if clear_of_particles(dem, p.position, r, gap) {
        return (p, Placement::AsDrawn);
    }
    let [x0, y0, z0] = p.position;
    // Height of the drawn centre above the bed, along the bed normal.
    let normal_height = match terrain.locate(x0, y0, p.element_hint) {
        Locate::Inside(e) => bed_plane(terrain, e, x0, y0).map(|(zb, nz)| (z0 - zb) * nz),
        Locate::Outside { .. } => None,
    };
    if let Some(dist) = normal_height {
        for ring in 1..=RINGS {
            let mut found = None;
            for_each_on_ring(ring, |i, j| {
                if found.is_some() {
                    return;
                }
                let x = x0 + r * R::from_f64(f64::from(i));
                let y = y0 + r * R::from_f64(f64::from(j));
                let Locate::Inside(e) = terrain.locate(x, y, p.element_hint) else {
                    return;
                };
                let Some((zb, nz)) = bed_plane(terrain, e, x, y) else {
                    return;
                };
                let c = [x, y, zb + dist / nz];
                if clear_of_walls(terrain, e, x, y, r + gap) && clear_of_particles(dem, c, r, gap) {
                    found = Some((c, e));
                }
            });
            if let Some((c, e)) = found {
                let moved = NewParticle {
                    position: c,
                    element_hint: e,
                    ..p
                };
                return (moved, Placement::Moved { ring: ring as u32 });
            }
        }
    }
    // Raise: each pass lifts the sphere onto the highest particle it overlaps; a pass
    // without overlap ends it. Every pass clears at least that particle for good, so
    // `len` passes always suffice.
    let mut c = p.position;
    for _ in 0..=dem.len() {
        let mut lift = c[2];
        for_each_alive(dem, |q, rq| {
            let (dx, dy) = (c[0] - q[0], c[1] - q[1]);
            let reach = r + rq + gap;
            let dxy2 = dx * dx + dy * dy;
            let dz = c[2] - q[2];
            if dxy2 + dz * dz < reach * reach {
                let top = q[2] + (reach * reach - dxy2).max(R::ZERO).sqrt();
                lift = lift.max(top);
            }
        });
        if !(lift > c[2]) {
            break;
        }
        c[2] = lift;
    }
    (NewParticle { position: c, ..p }, Placement::Raised)
}

/// The particle `p` released with the flow: its velocity becomes the depth-averaged
/// fluid velocity at its centre (paper eqs 1-3, interpolated with the P1 shape
/// functions, docs/numerics.md §7), `(u, v, u ∂z_b/∂x + v ∂z_b/∂y)` so that it moves
/// along the bed plane of its element. Where the depth there is at most `h_min` (dry), or the
/// centre is outside the mesh, the velocity is zero. Nothing else changes.
pub fn with_flow<R: Real>(fluid: &Fluid<'_, R>, p: NewParticle<R>) -> NewParticle<R> {
    let mesh = fluid.mesh();
    let [x, y, _] = p.position;
    let still = NewParticle {
        velocity: [R::ZERO; 3],
        ..p
    };
    let Location::Inside { elem, w } = mesh.locate(x, y, p.element_hint as usize) else {
        return still;
    };
    if !(fluid.depth_at(elem, w) > fluid.params().h_min) {
        return still;
    }
    let Some((_, gx, gy)) = mesh.bed_plane(elem) else {
        return still;
    };
    let (u, v) = fluid.velocity_at(elem, w);
    NewParticle {
        velocity: [u, v, u * gx + v * gy],
        ..p
    }
}

/// Calls `f(i, j)` for the `8 · ring` integer offsets with `max(|i|, |j|) = ring`, in a
/// fixed order: the four edge midpoints first (the nearest points of the ring), then
/// outwards along the edges towards the corners.
fn for_each_on_ring<F: FnMut(i32, i32)>(ring: i32, mut f: F) {
    let k = ring;
    f(k, 0);
    f(0, k);
    f(-k, 0);
    f(0, -k);
    for s in 1..=k {
        f(k, s);
        f(-s, k);
        f(-k, -s);
        f(s, -k);
        if s < k {
            f(k, -s);
            f(s, k);
            f(-k, s);
            f(-s, -k);
        }
    }
}

/// Calls `f(centre, radius)` for every particle still in the domain, in index order.
fn for_each_alive<R: Real, const C: usize, F: FnMut([R; 3], R)>(dem: &Dem<'_, R, C>, mut f: F) {
    for i in 0..dem.len() {
        if let (Some(q), Some(rq), Some(s)) = (dem.position(i), dem.radius(i), dem.state(i)) {
            if !matches!(s, ParticleState::Exited { .. }) {
                f(q, rq);
            }
        }
    }
}

/// Whether a sphere of radius `r` at `c` is at least `gap` away from every particle.
fn clear_of_particles<R: Real, const C: usize>(
    dem: &Dem<'_, R, C>,
    c: [R; 3],
    r: R,
    gap: R,
) -> bool {
    let mut clear = true;
    for_each_alive(dem, |q, rq| {
        let d = [c[0] - q[0], c[1] - q[1], c[2] - q[2]];
        let reach = r + rq + gap;
        if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < reach * reach {
            clear = false;
        }
    });
    clear
}

/// Whether the point `(x, y)` is at least `reach` from every wall plane near it.
fn clear_of_walls<R: Real, T: Terrain<R>>(terrain: &T, e: u32, x: R, y: R, reach: R) -> bool {
    let mut clear = true;
    terrain.for_each_wall(e, x, y, reach, |_, a, b| {
        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
        let len = (ex * ex + ey * ey).sqrt();
        if !(len > R::ZERO) {
            return;
        }
        // Signed distance to the wall line, positive on the domain side (its left).
        let d = (ex * (y - a[1]) - ey * (x - a[0])) / len;
        // Only the part of the segment next to the point counts.
        let s = ((x - a[0]) * ex + (y - a[1]) * ey) / (len * len);
        if s >= R::ZERO && s <= R::ONE && d < reach {
            clear = false;
        }
    });
    clear
}

/// Bed elevation at `(x, y)` on element `e` and the vertical component of the bed's unit
/// normal, `(z_b, n_z)` with `n_z = 1/√(1 + |∇z_b|²)`; `None` for a degenerate triangle.
fn bed_plane<R: Real, T: Terrain<R>>(terrain: &T, e: u32, x: R, y: R) -> Option<(R, R)> {
    let mut out = None;
    terrain.for_each_bed_triangle(e, x, y, R::ZERO, |id, v| {
        if id != e || out.is_some() {
            return;
        }
        let (x1, y1, z1) = (v[1][0] - v[0][0], v[1][1] - v[0][1], v[1][2] - v[0][2]);
        let (x2, y2, z2) = (v[2][0] - v[0][0], v[2][1] - v[0][1], v[2][2] - v[0][2]);
        let det = x1 * y2 - x2 * y1;
        if !(det.abs() > R::ZERO) {
            return;
        }
        let gx = (z1 * y2 - z2 * y1) / det;
        let gy = (x1 * z2 - x2 * z1) / det;
        let zb = v[0][2] + gx * (x - v[0][0]) + gy * (y - v[0][1]);
        let nz = R::ONE / (R::ONE + gx * gx + gy * gy).sqrt();
        out = Some((zb, nz));
    });
    out
}

#[cfg(test)]
mod tests {
    use super::for_each_on_ring;

    #[test]
    fn ring_visits_each_offset_once() {
        for k in 1..6 {
            let mut seen = [[0u8; 13]; 13];
            let mut n = 0;
            for_each_on_ring(k, |i, j| {
                assert_eq!(i.abs().max(j.abs()), k);
                seen[(i + 6) as usize][(j + 6) as usize] += 1;
                n += 1;
            });
            assert_eq!(n, 8 * k);
            assert!(seen.iter().flatten().all(|&c| c <= 1));
        }
    }
}
