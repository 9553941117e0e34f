//! Structures that boulders hit: walls, buildings and barriers as vertical plates.
//!
//! A structure is a set of [`Face`]s, each a vertical rectangle over the 2D segment
//! `a → b` from `z_bottom` to `z_top` (a polyline wall is its segments, a building the
//! edges of its footprint). A sphere of radius r at x touches a face when the nearest
//! point p of the rectangle is closer than r; the contact normal is `(x − p)/|x − p|`
//! (from the face towards the sphere, on either side and over the top edge), the overlap
//! `r − |x − p|`. The contact law is the DEM's own spring-dashpot with the Coulomb-capped
//! tangential spring (paper eqs 16-21), with the structure as an immovable partner, like
//! the bed and the walls of the domain. Two faces of one structure whose nearest points
//! coincide (a sphere at a corner of a footprint) give one contact, not two.
//!
//! The faces are searched in full for every awake particle (O(faces) per particle and
//! sub-step): meant for tens of faces, not for a city.
//!
//! ## Impacts
//! Each contact of a particle with a face is an impact from the sub-step it starts to the
//! sub-step it ends. [`Structures`] logs, allocation-free in caller buffers:
//! its start and end time, the contact point at first touch, the peak normal force, the
//! impulse `J = Σ F Δt` (N·s, normal and tangential force of every sub-step in contact, as
//! the DEM integrated it, so `J` is the particle's momentum change from the structure),
//! and the kinetic energy ½ m |v|² and its normal part ½ m v_n² at first touch (J).
//! Finished impacts wait in the completed buffer until [`Structures::drain`]; one that
//! finds it full is counted in [`Structures::lost`], never silently dropped.

use super::{Locate, Terrain};
use crate::error::{Error, Result};
use crate::real::Real;
use core::cell::RefCell;
use nalgebra::Vector3;

/// One vertical face of a structure, m.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Face<R> {
    /// The structure it belongs to.
    pub structure: u32,
    /// Start of the footprint segment, (x, y).
    pub a: [R; 2],
    /// End of the footprint segment, (x, y).
    pub b: [R; 2],
    /// Elevation of the face's foot.
    pub z_bottom: R,
    /// Elevation of its top edge.
    pub z_top: R,
}

/// One boulder impact on a structure (see the module doc). SI units.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct Impact<R> {
    /// The structure hit.
    pub structure: u32,
    /// Its face.
    pub face: u32,
    /// The particle (kernel index).
    pub particle: u32,
    /// Start of the first sub-step in contact, s.
    pub t_start: R,
    /// End of the last sub-step in contact, s.
    pub t_end: R,
    /// Contact point at first touch, m.
    pub point: [R; 3],
    /// Largest normal force, N.
    pub peak_normal_force: R,
    /// Impulse of the structure on the particle, N·s.
    pub impulse: [R; 3],
    /// ½ m |v|² at first touch, J.
    pub kinetic_energy: R,
    /// ½ m v_n² at first touch (the approach speed along the normal), J.
    pub normal_energy: R,
}

struct Log<'b, R> {
    open: &'b mut [Impact<R>],
    n_open: usize,
    done: &'b mut [Impact<R>],
    n_done: usize,
    lost: u64,
}

/// The structures of a run and their impact log (see the module doc).
pub struct Structures<'b, R> {
    faces: &'b [Face<R>],
    log: RefCell<Log<'b, R>>,
}

/// Most faces of one structure a particle can touch at once (contacts beyond it are
/// checked against the first ones only for corners).
const MAX_TOUCHED: usize = 8;

impl<'b, R: Real> Structures<'b, R> {
    /// The structures of `faces`, with room for `open.len()` impacts in progress at once
    /// and `done.len()` finished impacts between two drains.
    pub fn new(
        faces: &'b [Face<R>],
        open: &'b mut [Impact<R>],
        done: &'b mut [Impact<R>],
    ) -> Result<Self> {
        for (i, f) in faces.iter().enumerate() {
            let v = [f.a[0], f.a[1], f.b[0], f.b[1], f.z_bottom, f.z_top];
            if v.iter().any(|x| !x.is_finite()) {
                return Err(Error::NonFinite {
                    what: "structure face",
                    index: i,
                });
            }
            if !(f.z_top > f.z_bottom) || (f.a[0] == f.b[0] && f.a[1] == f.b[1]) {
                return Err(Error::BadParameter {
                    what: "structure face",
                    expected: "a segment of two distinct points and z_top > z_bottom",
                });
            }
        }
        Ok(Structures {
            faces,
            log: RefCell::new(Log {
                open,
                n_open: 0,
                done,
                n_done: 0,
                lost: 0,
            }),
        })
    }

    /// The faces.
    pub fn faces(&self) -> &[Face<R>] {
        self.faces
    }

    /// Nearest point of face `f` to `x`: the footprint parameter and the height clamped
    /// to the rectangle (exactly a vertex's coordinates at its ends).
    fn nearest(f: &Face<R>, x: &Vector3<R>) -> Vector3<R> {
        let (ex, ey) = (f.b[0] - f.a[0], f.b[1] - f.a[1]);
        let s = ((x.x - f.a[0]) * ex + (x.y - f.a[1]) * ey) / (ex * ex + ey * ey);
        let (px, py) = if !(s > R::ZERO) {
            (f.a[0], f.a[1])
        } else if !(s < R::ONE) {
            (f.b[0], f.b[1])
        } else {
            (f.a[0] + s * ex, f.a[1] + s * ey)
        };
        let pz = x.z.clamp_to(f.z_bottom, f.z_top);
        Vector3::new(px, py, pz)
    }

    /// Calls `f(face, normal, overlap)` for every face that the sphere at `x` of radius `r`
    /// touches, in face order; the normal points towards the sphere. A sphere whose centre
    /// lies on a face is pushed to the face's left (the side with the footprint turning
    /// counter-clockwise).
    pub fn for_each_contact<F: FnMut(u32, Vector3<R>, R)>(&self, x: &Vector3<R>, r: R, mut f: F) {
        let mut touched: heapless::Vec<(u32, Vector3<R>), MAX_TOUCHED> = heapless::Vec::new();
        for (id, face) in self.faces.iter().enumerate() {
            let p = Self::nearest(face, x);
            let d = x - p;
            let d2 = d.dot(&d);
            if !(d2 < r * r) {
                continue;
            }
            if touched.iter().any(|(s, q)| *s == face.structure && *q == p) {
                continue;
            }
            let _ = touched.push((face.structure, p));
            let dist = d2.sqrt();
            let normal = if dist > R::ZERO {
                d / dist
            } else {
                let (ex, ey) = (face.b[0] - face.a[0], face.b[1] - face.a[1]);
                let l = (ex * ex + ey * ey).sqrt();
                Vector3::new(-ey / l, ex / l, R::ZERO)
            };
            f(id as u32, normal, r - dist);
        }
    }

    /// Books the contact force `force` (N, on the particle) of particle `particle` on face
    /// `face` over the sub-step `[t, t + dt]`, with the contact `normal` (towards the
    /// particle) and, for a new impact, the particle's centre `x`, radius `r`, velocity
    /// `v` and mass `m`. An impact that finds the open buffer full goes to
    /// [`Structures::lost`].
    #[allow(clippy::too_many_arguments)]
    pub fn book(
        &self,
        particle: usize,
        face: u32,
        (t, dt): (R, R),
        force: &Vector3<R>,
        normal: &Vector3<R>,
        (x, r): (&Vector3<R>, R),
        (v, m): (&Vector3<R>, R),
    ) {
        let Ok(mut log) = self.log.try_borrow_mut() else {
            return;
        };
        let log = &mut *log;
        let p = particle as u32;
        let k = match log.open[..log.n_open]
            .iter()
            .position(|o| o.particle == p && o.face == face)
        {
            Some(k) => k,
            None => {
                let Some(slot) = log.open.get_mut(log.n_open) else {
                    log.lost += 1;
                    return;
                };
                let half = R::from_f64(0.5);
                let vn = v.dot(normal);
                let c = x - normal * r;
                *slot = Impact {
                    structure: self.faces.get(face as usize).map_or(0, |f| f.structure),
                    face,
                    particle: p,
                    t_start: t,
                    t_end: t,
                    point: [c.x, c.y, c.z],
                    peak_normal_force: R::ZERO,
                    impulse: [R::ZERO; 3],
                    kinetic_energy: half * m * v.dot(v),
                    normal_energy: half * m * (vn * vn),
                };
                log.n_open += 1;
                log.n_open - 1
            }
        };
        let o = &mut log.open[k];
        o.t_end = t + dt;
        o.peak_normal_force = o.peak_normal_force.max(force.dot(normal));
        o.impulse[0] += force.x * dt;
        o.impulse[1] += force.y * dt;
        o.impulse[2] += force.z * dt;
    }

    /// Ends the open impacts of `particle` on every face for which `touching(face)` is
    /// false (moved to the completed buffer, or counted lost when it is full).
    pub fn close_ended<F: Fn(u32) -> bool>(&self, particle: usize, touching: F) {
        let Ok(mut log) = self.log.try_borrow_mut() else {
            return;
        };
        let log = &mut *log;
        let p = particle as u32;
        let mut k = 0;
        while k < log.n_open {
            let o = log.open[k];
            if o.particle == p && !touching(o.face) {
                match log.done.get_mut(log.n_done) {
                    Some(slot) => {
                        *slot = o;
                        log.n_done += 1;
                    }
                    None => log.lost += 1,
                }
                // Keep the open list in start order (deterministic output).
                log.open.copy_within(k + 1..log.n_open, k);
                log.n_open -= 1;
            } else {
                k += 1;
            }
        }
    }

    /// Whether `particle` has an impact in progress.
    pub fn in_contact(&self, particle: usize) -> bool {
        self.log.try_borrow().is_ok_and(|l| {
            l.open[..l.n_open]
                .iter()
                .any(|o| o.particle == particle as u32)
        })
    }

    /// Calls `f` for every finished impact in the order they ended, then empties the
    /// completed buffer.
    pub fn drain<F: FnMut(&Impact<R>)>(&self, mut f: F) {
        let Ok(mut log) = self.log.try_borrow_mut() else {
            return;
        };
        for o in &log.done[..log.n_done] {
            f(o);
        }
        log.n_done = 0;
    }

    /// The impacts in progress, in the order they started.
    pub fn for_each_open<F: FnMut(&Impact<R>)>(&self, mut f: F) {
        if let Ok(log) = self.log.try_borrow() {
            for o in &log.open[..log.n_open] {
                f(o);
            }
        }
    }

    /// Impacts that found a buffer full.
    pub fn lost(&self) -> u64 {
        self.log.try_borrow().map_or(0, |l| l.lost)
    }
}

/// The impact log between steps: the impacts in progress (in start order), the finished
/// ones not yet drained, and the count of lost ones. The faces are rebuilt from the scene.
/// The log sits behind a shared reference during a run (the coupled state holds
/// `&Structures`), so the snapshot is of `&Structures` and reaches the log through its cell.
impl<R: Real> crate::snapshot::Snapshot for &Structures<'_, R> {
    fn snapshot<A: crate::snapshot::StateAccess>(&mut self, a: &mut A) -> Result<()> {
        let Ok(mut log) = self.log.try_borrow_mut() else {
            return Err(a.refuse("impact log (in use)"));
        };
        let log = &mut *log;
        let faces = self.faces.len() as u32;
        let structures = self
            .faces
            .iter()
            .map(|f| f.structure + 1)
            .max()
            .unwrap_or(0);
        a.count("open impact count", &mut log.n_open, log.open.len())?;
        for o in log.open[..log.n_open].iter_mut() {
            impact_state(a, o, structures, faces)?;
        }
        a.count("finished impact count", &mut log.n_done, log.done.len())?;
        for o in log.done[..log.n_done].iter_mut() {
            impact_state(a, o, structures, faces)?;
        }
        a.u64("lost impacts", &mut log.lost)
    }
}

/// One logged impact: its structure, face and particle indices, then its reals.
fn impact_state<R: Real, A: crate::snapshot::StateAccess>(
    a: &mut A,
    o: &mut Impact<R>,
    structures: u32,
    faces: u32,
) -> Result<()> {
    a.words(
        "impact structure",
        core::slice::from_mut(&mut o.structure),
        structures,
    )?;
    a.words("impact face", core::slice::from_mut(&mut o.face), faces)?;
    // A particle index is only compared with others, never used to index (any value is safe).
    a.raw_words("impact particle", core::slice::from_mut(&mut o.particle))?;
    a.real("impact start time", &mut o.t_start)?;
    a.real("impact end time", &mut o.t_end)?;
    a.reals("impact point", &mut o.point)?;
    a.real("impact peak normal force", &mut o.peak_normal_force)?;
    a.reals("impact impulse", &mut o.impulse)?;
    a.real("impact kinetic energy", &mut o.kinetic_energy)?;
    a.real("impact normal energy", &mut o.normal_energy)
}

/// A terrain with structures: the bed and walls of `terrain`, and the faces of
/// `structures` as contact surfaces whose impacts are logged.
pub struct StructureTerrain<'t, 's, 'b, T, R> {
    /// The bed and the domain's walls.
    pub terrain: &'t T,
    /// The structures.
    pub structures: &'s Structures<'b, R>,
}

impl<R: Real, T: Terrain<R>> Terrain<R> for StructureTerrain<'_, '_, '_, T, R> {
    fn locate(&self, x: R, y: R, hint: u32) -> Locate {
        self.terrain.locate(x, y, hint)
    }
    fn for_each_bed_triangle<F: FnMut(u32, [[R; 3]; 3])>(
        &self,
        elem: u32,
        x: R,
        y: R,
        reach: R,
        f: F,
    ) {
        self.terrain.for_each_bed_triangle(elem, x, y, reach, f)
    }
    fn for_each_wall<F: FnMut(u32, [R; 2], [R; 2])>(&self, elem: u32, x: R, y: R, reach: R, f: F) {
        self.terrain.for_each_wall(elem, x, y, reach, f)
    }
    fn for_each_structure_contact<F: FnMut(u32, Vector3<R>, R)>(&self, x: &Vector3<R>, r: R, f: F) {
        self.structures.for_each_contact(x, r, f)
    }
    fn book_structure_contact(
        &self,
        particle: usize,
        face: u32,
        t_dt: (R, R),
        force: &Vector3<R>,
        normal: &Vector3<R>,
        x_r: (&Vector3<R>, R),
        v_m: (&Vector3<R>, R),
    ) {
        self.structures
            .book(particle, face, t_dt, force, normal, x_r, v_m)
    }
    fn close_structure_contacts<F: Fn(u32) -> bool>(&self, particle: usize, touching: F) {
        self.structures.close_ended(particle, touching)
    }
}
