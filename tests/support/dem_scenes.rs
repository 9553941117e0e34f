//! Analytic terrains, flows and buffers for the DEM tests and benchmarks.
//!
//! These implement the kernel's [`Terrain`] and [`FlowField`] traits for simple
//! geometries: an unbounded-looking flat plane, an inclined plane, and a box with a flat bed
//! and four walls; a still or uniform flow.

use debrisflow_kernel::dem::{
    ContactList, Dem, DemLayout, DemParams, FlowField, FlowSample, Locate, NewParticle, PairSearch,
    ParticleView, Terrain,
};
use debrisflow_kernel::{Real, Result};

/// Two triangles covering `[-half, half]²` of the plane `z = z0 + slope_x · x`.
fn square<R: Real>(half: f64, z0: f64, slope_x: f64) -> [[[R; 3]; 3]; 2] {
    let p = |x: f64, y: f64| {
        [
            R::from_f64(x),
            R::from_f64(y),
            R::from_f64(z0 + slope_x * x),
        ]
    };
    let (a, b, c, d) = (
        p(-half, -half),
        p(half, -half),
        p(half, half),
        p(-half, half),
    );
    [[a, b, c], [a, c, d]]
}

/// A flat bed `z = z0` over `[-half, half]²` (two triangles), no walls; outside the square
/// a particle has exited.
pub struct FlatPlane<R> {
    /// Half width, m.
    pub half: f64,
    tris: [[[R; 3]; 3]; 2],
}

impl<R: Real> FlatPlane<R> {
    /// A plane at height `z0` (m) of half width `half` (m).
    pub fn new(z0: f64, half: f64) -> Self {
        FlatPlane {
            half,
            tris: square(half, z0, 0.0),
        }
    }
}

impl<R: Real> Terrain<R> for FlatPlane<R> {
    fn locate(&self, x: R, y: R, hint: u32) -> Locate {
        let h = self.half;
        if x.to_f64().abs() <= h && y.to_f64().abs() <= h {
            Locate::Inside(0)
        } else {
            Locate::Outside { last: hint }
        }
    }
    fn for_each_bed_triangle<F: FnMut(u32, [[R; 3]; 3])>(
        &self,
        _: u32,
        _: R,
        _: R,
        _: R,
        mut f: F,
    ) {
        f(0, self.tris[0]);
        f(1, self.tris[1]);
    }
    fn for_each_wall<F: FnMut(u32, [R; 2], [R; 2])>(&self, _: u32, _: R, _: R, _: R, _: F) {}
}

/// The plane `z = −x tan θ` (downhill towards +x) over `[-half, half]²`, as a fan of
/// `2 n²` triangles (so a sliding sphere crosses triangle edges), no walls.
pub struct InclinedPlane<R> {
    half: f64,
    n: usize,
    slope: f64,
    _r: core::marker::PhantomData<R>,
}

impl<R: Real> InclinedPlane<R> {
    /// Inclination `theta` (rad), half width `half` (m), `n × n` squares.
    pub fn new(theta: f64, half: f64, n: usize) -> Self {
        InclinedPlane {
            half,
            n,
            slope: -theta.tan(),
            _r: core::marker::PhantomData,
        }
    }
    fn tri(&self, id: u32) -> [[R; 3]; 3] {
        let sq = id as usize / 2;
        let (ix, iy) = (sq % self.n, sq / self.n);
        // Vertices from node indices, so that shared nodes are bit-identical.
        let w = 2.0 * self.half / self.n as f64;
        let p = |i: usize, j: usize| {
            let (x, y) = (-self.half + i as f64 * w, -self.half + j as f64 * w);
            [R::from_f64(x), R::from_f64(y), R::from_f64(self.slope * x)]
        };
        let (a, b, c, d) = (p(ix, iy), p(ix + 1, iy), p(ix + 1, iy + 1), p(ix, iy + 1));
        if id & 1 == 0 {
            [a, b, c]
        } else {
            [a, c, d]
        }
    }
}

impl<R: Real> Terrain<R> for InclinedPlane<R> {
    fn locate(&self, x: R, y: R, hint: u32) -> Locate {
        let (x, y) = (x.to_f64(), y.to_f64());
        if x.abs() > self.half || y.abs() > self.half {
            return Locate::Outside { last: hint };
        }
        let w = 2.0 * self.half / self.n as f64;
        let ix = (((x + self.half) / w) as usize).min(self.n - 1);
        let iy = (((y + self.half) / w) as usize).min(self.n - 1);
        Locate::Inside((iy * self.n + ix) as u32)
    }
    fn for_each_bed_triangle<F: FnMut(u32, [[R; 3]; 3])>(
        &self,
        sq: u32,
        _: R,
        _: R,
        _: R,
        mut f: F,
    ) {
        // The square's two triangles and those of its 8 neighbours.
        let n = self.n as i64;
        let (ix, iy) = (sq as i64 % n, sq as i64 / n);
        for jy in (iy - 1).max(0)..=(iy + 1).min(n - 1) {
            for jx in (ix - 1).max(0)..=(ix + 1).min(n - 1) {
                let s = (jy * n + jx) as u32;
                f(2 * s, self.tri(2 * s));
                f(2 * s + 1, self.tri(2 * s + 1));
            }
        }
    }
    fn for_each_wall<F: FnMut(u32, [R; 2], [R; 2])>(&self, _: u32, _: R, _: R, _: R, _: F) {}
}

/// A box `[0, lx] × [0, ly]` with a flat bed `z = 0` and four vertical walls
/// (counter-clockwise, inward normals), unbounded upwards.
pub struct BoxTerrain<R> {
    lx: f64,
    ly: f64,
    tris: [[[R; 3]; 3]; 2],
}

impl<R: Real> BoxTerrain<R> {
    /// A box of `lx × ly` m.
    pub fn new(lx: f64, ly: f64) -> Self {
        let p = |x: f64, y: f64| [R::from_f64(x), R::from_f64(y), R::ZERO];
        let (a, b, c, d) = (p(0.0, 0.0), p(lx, 0.0), p(lx, ly), p(0.0, ly));
        BoxTerrain {
            lx,
            ly,
            tris: [[a, b, c], [a, c, d]],
        }
    }
}

impl<R: Real> Terrain<R> for BoxTerrain<R> {
    fn locate(&self, x: R, y: R, hint: u32) -> Locate {
        let (x, y) = (x.to_f64(), y.to_f64());
        if (0.0..=self.lx).contains(&x) && (0.0..=self.ly).contains(&y) {
            Locate::Inside(0)
        } else {
            Locate::Outside { last: hint }
        }
    }
    fn for_each_bed_triangle<F: FnMut(u32, [[R; 3]; 3])>(
        &self,
        _: u32,
        _: R,
        _: R,
        _: R,
        mut f: F,
    ) {
        f(0, self.tris[0]);
        f(1, self.tris[1]);
    }
    fn for_each_wall<F: FnMut(u32, [R; 2], [R; 2])>(&self, _: u32, x: R, y: R, reach: R, mut f: F) {
        // Only the walls within reach, as a mesh reports only the wall edges near a point.
        let (lx, ly) = (R::from_f64(self.lx), R::from_f64(self.ly));
        let z = R::ZERO;
        if y - reach <= z {
            f(0, [z, z], [lx, z]);
        }
        if x + reach >= lx {
            f(1, [lx, z], [lx, ly]);
        }
        if y + reach >= ly {
            f(2, [lx, ly], [z, ly]);
        }
        if x - reach <= z {
            f(3, [z, ly], [z, z]);
        }
    }
}

/// A uniform flow: constant depth, surface and velocity (still when `u = v = 0`).
#[derive(Copy, Clone, Debug)]
pub struct UniformFlow<R> {
    /// Depth, surface elevation and velocity everywhere.
    pub sample: FlowSample<R>,
}

impl<R: Real> UniformFlow<R> {
    /// Depth `depth` (m) with surface at `eta` (m), velocity `(u, v)` (m/s).
    pub fn new(depth: f64, eta: f64, u: f64, v: f64) -> Self {
        UniformFlow {
            sample: FlowSample {
                depth: R::from_f64(depth),
                eta: R::from_f64(eta),
                u: R::from_f64(u),
                v: R::from_f64(v),
            },
        }
    }
    /// No fluid at all.
    pub fn dry() -> Self {
        Self::new(0.0, -1e30, 0.0, 0.0)
    }
}

impl<R: Real> FlowField<R> for UniformFlow<R> {
    fn sample(&self, _: u32, _: R, _: R) -> FlowSample<R> {
        self.sample
    }
}

/// Owned buffers for a [`Dem`] store.
pub struct DemBuffers<R, const C: usize> {
    /// The layout they were sized for.
    pub layout: DemLayout,
    reals: Vec<R>,
    words: Vec<u32>,
    contacts: Vec<ContactList<R, C>>,
}

impl<R: Real, const C: usize> DemBuffers<R, C> {
    /// Buffers sized for `layout`.
    pub fn new(layout: DemLayout) -> Self {
        DemBuffers {
            layout,
            reals: vec![R::ZERO; layout.reals()],
            words: vec![0; layout.words()],
            contacts: vec![ContactList::new(); layout.contact_lists()],
        }
    }
    /// A store over these buffers.
    pub fn dem(&mut self, params: DemParams<R>) -> Result<Dem<'_, R, C>> {
        Dem::new(
            params,
            self.layout,
            &mut self.reals,
            &mut self.words,
            &mut self.contacts,
        )
    }
}

/// The all-pairs oracle: every `j > i` is a candidate (O(N²); tests only).
#[derive(Default)]
pub struct AllPairs {
    len: usize,
}

impl<R: Real> PairSearch<R> for AllPairs {
    fn build(&mut self, view: &ParticleView<'_, R>) -> Result<()> {
        self.len = view.len;
        Ok(())
    }
    fn candidates<F: FnMut(usize)>(&self, i: usize, mut f: F) {
        for j in i + 1..self.len {
            f(j);
        }
    }
}

/// A deterministic pseudo-random number in [0, 1) from an integer (SplitMix64).
/// A sphere released at rest at `position` (m) with `radius` (m) and `density` (kg/m³),
/// located from element 0: the particle most DEM tests start from.
pub fn still_sphere(position: [f64; 3], radius: f64, density: f64) -> NewParticle<f64> {
    NewParticle {
        position,
        velocity: [0.0; 3],
        radius,
        density,
        element_hint: 0,
    }
}

pub fn hash01(k: u64) -> f64 {
    let mut z = k.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}
