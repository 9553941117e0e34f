//! The run to completion: the one time loop of `debrisflow run`, of
//! [`image::run`](crate::image::run) and so of the firmware.
//!
//! [`run`] owns simulated time and everything that decides where the steps fall:
//! - **time** is accumulated in `f64`, `t ← t + Δt`, from the fluid's step length;
//! - the **output schedule**: the run steps towards the next output time (every
//!   [`Schedule::output_interval`], accumulated in `f64`) or the end time, whichever
//!   comes first, and reports an output at `t = 0` and whenever `t` reaches an output
//!   time or the end ([`output_due`]);
//! - the **snap rule** ([`snap`]): a step that ends within the tolerance
//!   [`Schedule::tolerance`] (1e-9 of the end time, at least of 1 s) of its target, or
//!   on the same number as the target in the working precision, ends exactly on it;
//! - **releases**: after each step (and at `t = 0`), every particle of the
//!   [`ReleaseCursor`] whose release time has come is placed clear of the others
//!   ([`release::place_clear`]), started with the flow when asked
//!   ([`release::with_flow`]) and inserted, in the cursor's order;
//! - **forcing** comes from the caller's [`ForcingSource`] (the harness's scene
//!   boundaries, an image's forcing entries), whose hydrographs go through
//!   [`crate::fluid::interpolate`];
//! - the **final-state digest** ([`state_digest`]).
//!
//! One step is: the fluid step ([`Fluid::advance`](crate::fluid::Fluid::advance)), the
//! DEM sub-steps in the new flow ([`Coupled::advance_dem`]), the drag reaction
//! ([`Coupled::apply_reaction`]), then the clock, the releases and the outputs. The caller
//! watches through an [`Observer`], told of each phase (the harness times them, draws its
//! progress bar, updates its maxima and writes its output records there) and asked
//! before each step whether to stop.
//!
//! The DEM layout of a run, [`dem_layout`], is a `const fn` used by the harness's buffers
//! and by [`image::storage`](crate::image::storage), so a device sizes its statics at
//! compile time with the harness's own numbers.

use crate::coupling::MeshTerrain;
use crate::dem::{DemLayout, DemStepReport, NewParticle, DEFAULT_CONTACTS};
use crate::digest::Digest;
use crate::error::{Error, Result};
use crate::fluid::{ForcingSource, Ledger};
use crate::real::Real;
use crate::release::{self, Placement};
use crate::sim::Coupled;

/// The DEM layout of a run with room for `capacity` particles: a neighbour grid of
/// `max(4 capacity, 64)` cell entries.
pub const fn dem_layout(capacity: usize) -> DemLayout {
    let cells = if 4 * capacity > 64 { 4 * capacity } else { 64 };
    DemLayout::new(capacity, cells)
}

/// When a run ends and when it reports.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Schedule {
    /// End time, s.
    pub end_time: f64,
    /// Output interval, s (the steps land on every output time, so the time steps
    /// depend on it).
    pub output_interval: f64,
}

impl Schedule {
    /// The tolerance on simulated time, s: `1e-9 · max(end time, 1 s)`.
    pub fn tolerance(&self) -> f64 {
        1e-9 * self.end_time.max(1.0)
    }
}

/// The snap rule: the time `t` (s) reached by a step aimed at `target` (s) becomes
/// `target` when it is within `tol` of it, or when the two are the same number in the
/// working precision `R` (in f32 the accumulated `t` can stop a few ulps short of an
/// output time, and the next step, from `t` to `t` in `R`, would be refused).
pub fn snap<R: Real>(t: f64, target: f64, tol: f64) -> f64 {
    if (t - target).abs() <= tol || R::from_f64(t) == R::from_f64(target) {
        target
    } else {
        t
    }
}

/// Whether time `t` (s) is an output time: the next output time `next_out` or the end
/// `t_end` reached within `tol`.
pub fn output_due(t: f64, next_out: f64, t_end: f64, tol: f64) -> bool {
    t >= next_out - tol || t >= t_end - tol
}

/// One particle for [`run`] to release.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Release<R> {
    /// The particle as drawn (before [`release::place_clear`]).
    pub particle: NewParticle<R>,
    /// Start with the local depth-averaged flow velocity ([`release::with_flow`]) instead
    /// of the drawn velocity.
    pub with_flow: bool,
    /// The caller's identifier, handed back in [`Observer::released`].
    pub id: u64,
}

/// The particles of a run in release order (the scene's list on the host, an image's
/// records on a device). [`run`] decides when each is due: once its release time is at
/// or before the simulated time.
pub trait ReleaseCursor<R> {
    /// The next particle and its release time, s, without moving past it; `None` when
    /// all are released.
    fn peek(&mut self) -> Result<Option<(f64, Release<R>)>>;
    /// Moves past the particle [`ReleaseCursor::peek`] returned.
    fn advance(&mut self);
}

/// A run without particles.
#[derive(Copy, Clone, Debug, Default)]
pub struct NoReleases;

impl<R> ReleaseCursor<R> for NoReleases {
    fn peek(&mut self) -> Result<Option<(f64, Release<R>)>> {
        Ok(None)
    }
    fn advance(&mut self) {}
}

/// Where a run is, as reported to the [`Observer`].
#[derive(Copy, Clone, Debug)]
pub struct Progress<'a> {
    /// Simulated time, s (after the snap).
    pub t: f64,
    /// Steps taken.
    pub steps: u64,
    /// The last step's ledger (all zero before the first step).
    pub ledger: &'a Ledger,
}

/// What the caller sees of a run. Every method has a default that does nothing, so an
/// observer implements only what it uses. Methods without a result cannot fail; the two
/// with one can stop the run with the caller's error ([`DriveError::Observer`]).
pub trait Observer<R: Real, const C: usize = DEFAULT_CONTACTS> {
    /// The caller's error (e.g. writing an output file).
    type Error;
    /// Called before each step, just before the fluid step starts: `true` ends the run
    /// there, incomplete ([`Outcome::complete`] false).
    fn stop_requested(&mut self, _t: f64) -> bool {
        false
    }
    /// The fluid step is done.
    fn fluid_done(&mut self, _ledger: &Ledger) {}
    /// The DEM sub-steps are done (`None` without particles in the domain).
    fn dem_done(&mut self, _report: Option<&DemStepReport<R>>) {}
    /// The drag reaction is done (called every step, also when there was none).
    fn reaction_done(&mut self) {}
    /// Particle `id` was inserted, placed as `how`.
    fn released(&mut self, _id: u64, _how: Placement) {}
    /// `now` is an output time (also at `t = 0`, before the first step).
    fn output(
        &mut self,
        _now: &Progress<'_>,
        _sim: &Coupled<'_, R, C>,
    ) -> core::result::Result<(), Self::Error> {
        Ok(())
    }
    /// The step is over: clock advanced, releases inserted, output reported if due.
    fn step_done(
        &mut self,
        _now: &Progress<'_>,
        _sim: &Coupled<'_, R, C>,
    ) -> core::result::Result<(), Self::Error> {
        Ok(())
    }
}

/// An observer that only calls `f(steps, t)` after every step (a device reads a clock
/// there).
pub struct EachStep<F>(pub F);

impl<R: Real, const C: usize, F: FnMut(u64, f64)> Observer<R, C> for EachStep<F> {
    type Error = core::convert::Infallible;
    fn step_done(
        &mut self,
        now: &Progress<'_>,
        _sim: &Coupled<'_, R, C>,
    ) -> core::result::Result<(), Self::Error> {
        (self.0)(now.steps, now.t);
        Ok(())
    }
}

/// What the kernel was doing when it failed.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Phase {
    /// The fluid step.
    Fluid,
    /// The DEM sub-steps.
    Dem,
    /// The drag reaction onto the fluid.
    Reaction,
    /// Reading or inserting a released particle.
    Release,
}

impl Phase {
    /// The phase as a gerund phrase, for messages ("kernel error while …").
    pub const fn doing(self) -> &'static str {
        match self {
            Phase::Fluid => "stepping the fluid",
            Phase::Dem => "stepping the particles",
            Phase::Reaction => "returning the drag to the fluid",
            Phase::Release => "inserting a particle",
        }
    }
}

/// Why [`run`] stopped early.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum DriveError<E> {
    /// The kernel refused a step or a particle.
    Kernel {
        /// The kernel's error.
        error: Error,
        /// Simulated time, s: the start of the failed step, or the time of the release.
        t: f64,
        /// What it was doing.
        phase: Phase,
    },
    /// The observer failed.
    Observer(E),
}

/// How a run ended, or where a stopped run stands: everything the time loop carries
/// from one step to the next ([`resume`] continues from it).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Outcome {
    /// Steps taken.
    pub steps: u64,
    /// Simulated time reached, s.
    pub t: f64,
    /// Whether the run reached its end time (false when the observer stopped it).
    pub complete: bool,
    /// Particles inserted.
    pub released: usize,
    /// The next output time, s (accumulated `Δt_out + Δt_out + …`).
    pub next_output: f64,
}

/// The clock of a run, in a snapshot: time, steps, releases and the next output time.
impl crate::snapshot::Snapshot for Outcome {
    fn snapshot<A: crate::snapshot::StateAccess>(&mut self, a: &mut A) -> Result<()> {
        a.u64("steps", &mut self.steps)?;
        a.f64("simulated time", &mut self.t)?;
        a.flag("run complete", &mut self.complete)?;
        let mut n = self.released as u64;
        a.u64("particles released", &mut n)?;
        self.released = usize::try_from(n).map_err(|_| a.refuse("particles released"))?;
        a.f64("next output time", &mut self.next_output)?;
        if a.restoring() && !(self.t.is_finite() && self.next_output.is_finite()) {
            return Err(a.refuse("simulated time (finite)"));
        }
        Ok(())
    }
}

fn kernel<E>(phase: Phase, t: f64) -> impl Fn(Error) -> DriveError<E> {
    move |error| DriveError::Kernel { error, t, phase }
}

/// Runs `sim` from `t = 0` to `schedule.end_time` (see the module doc), with boundary
/// inputs from `forcing` and particles from `releases`, reporting to `observer`:
/// [`start`], then [`resume`].
pub fn run<R, const C: usize, F, P, O>(
    sim: &mut Coupled<'_, R, C>,
    schedule: Schedule,
    forcing: &F,
    releases: &mut P,
    observer: &mut O,
) -> core::result::Result<Outcome, DriveError<O::Error>>
where
    R: Real,
    F: ForcingSource<R> + ?Sized,
    P: ReleaseCursor<R>,
    O: Observer<R, C>,
{
    let at = start(sim, schedule, releases, observer)?;
    resume(sim, schedule, at, forcing, releases, observer)
}

/// The start of a run at `t = 0`: the particles due then, and the first output. Returns
/// the clock for [`resume`] (incomplete, no step taken).
pub fn start<R, const C: usize, P, O>(
    sim: &mut Coupled<'_, R, C>,
    schedule: Schedule,
    releases: &mut P,
    observer: &mut O,
) -> core::result::Result<Outcome, DriveError<O::Error>>
where
    R: Real,
    P: ReleaseCursor<R>,
    O: Observer<R, C>,
{
    let mut run = Outcome {
        steps: 0,
        t: 0.0,
        complete: false,
        released: 0,
        next_output: schedule.output_interval,
    };
    run.released += release_due(sim, releases, observer, run.t)?;
    let none = Ledger::default();
    let start = Progress {
        t: run.t,
        steps: 0,
        ledger: &none,
    };
    observer.output(&start, sim).map_err(DriveError::Observer)?;
    Ok(run)
}

/// Steps `sim` from where `at` stands (after [`start`], or a run the observer stopped,
/// possibly restored from a snapshot) to `schedule.end_time`, or until the observer stops
/// it again. A run stopped and resumed, any number of times, takes the same steps to the
/// same bits as one left alone: the returned clock is all the loop carries.
pub fn resume<R, const C: usize, F, P, O>(
    sim: &mut Coupled<'_, R, C>,
    schedule: Schedule,
    at: Outcome,
    forcing: &F,
    releases: &mut P,
    observer: &mut O,
) -> core::result::Result<Outcome, DriveError<O::Error>>
where
    R: Real,
    F: ForcingSource<R> + ?Sized,
    P: ReleaseCursor<R>,
    O: Observer<R, C>,
{
    let (t_end, dt_out) = (schedule.end_time, schedule.output_interval);
    let tol = schedule.tolerance();
    let mut run = Outcome {
        complete: true,
        ..at
    };
    while run.t < t_end - tol {
        if observer.stop_requested(run.t) {
            run.complete = false;
            break;
        }
        let target = run.next_output.min(t_end);
        let ledger = step(sim, run.t, target, forcing, observer)?;
        run.t = snap::<R>(run.t + ledger.dt_s, target, tol);
        run.steps += 1;
        run.released += release_due(sim, releases, observer, run.t)?;
        let now = Progress {
            t: run.t,
            steps: run.steps,
            ledger: &ledger,
        };
        if output_due(run.t, run.next_output, t_end, tol) {
            observer.output(&now, sim).map_err(DriveError::Observer)?;
            run.next_output += dt_out;
        }
        observer
            .step_done(&now, sim)
            .map_err(DriveError::Observer)?;
    }
    Ok(run)
}

/// One coupled step from `t` towards `target`, s: fluid, DEM, drag reaction, each
/// reported to the observer. Returns the fluid's ledger.
fn step<R, const C: usize, F, O>(
    sim: &mut Coupled<'_, R, C>,
    t: f64,
    target: f64,
    forcing: &F,
    observer: &mut O,
) -> core::result::Result<Ledger, DriveError<O::Error>>
where
    R: Real,
    F: ForcingSource<R> + ?Sized,
    O: Observer<R, C>,
{
    let ledger = sim
        .fluid
        .advance(R::from_f64(t), R::from_f64(target), forcing)
        .map_err(kernel(Phase::Fluid, t))?;
    observer.fluid_done(&ledger);
    let moved = sim
        .advance_dem(R::from_f64(t), R::from_f64(ledger.dt_s))
        .map_err(kernel(Phase::Dem, t))?;
    observer.dem_done(moved.as_ref());
    if moved.is_some() {
        sim.apply_reaction().map_err(kernel(Phase::Reaction, t))?;
    }
    observer.reaction_done();
    Ok(ledger)
}

/// Inserts every particle of `releases` due at `t`, s; returns how many. Nothing happens
/// without a DEM (a fluid-only run never reads its cursor).
fn release_due<R, const C: usize, P, O>(
    sim: &mut Coupled<'_, R, C>,
    releases: &mut P,
    observer: &mut O,
    t: f64,
) -> core::result::Result<usize, DriveError<O::Error>>
where
    R: Real,
    P: ReleaseCursor<R>,
    O: Observer<R, C>,
{
    let Some(dem) = sim.dem.as_mut() else {
        return Ok(0);
    };
    let terrain = MeshTerrain::new(sim.fluid.mesh(), &sim.fluid.params().boundary);
    let mut n = 0;
    while let Some((time, r)) = releases.peek().map_err(kernel(Phase::Release, t))? {
        if !(time <= t) {
            break;
        }
        releases.advance();
        let (p, how) = release::place_clear(dem, &terrain, r.particle);
        let p = if r.with_flow {
            release::with_flow(&sim.fluid, p)
        } else {
            p
        };
        dem.insert(&terrain, p).map_err(kernel(Phase::Release, t))?;
        observer.released(r.id, how);
        n += 1;
    }
    Ok(n)
}

/// The final-state digest of a coupled simulation: FNV-1a over the canonical bits of H,
/// qx, qy, then the particles' own digest ([`crate::dem::Dem::digest`]).
pub fn state_digest<R: Real, const C: usize>(sim: &Coupled<'_, R, C>) -> u64 {
    let mut d = Digest::new();
    d.reals(sim.fluid.depth())
        .reals(sim.fluid.qx())
        .reals(sim.fluid.qy());
    if let Some(dem) = sim.dem.as_ref() {
        d.u64(dem.digest());
    }
    d.value()
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::coupling::CouplingMode;
    use crate::dem::{ContactList, Dem, DemParams, Stiffness};
    use crate::fluid::{Fluid, FluidParams, Forcing};
    use crate::mesh::Mesh;
    use std::vec;
    use std::vec::Vec;

    /// A closed 2 m × 0.5 m flat box, 8 × 2 cells, with a 0.1 m column of water over
    /// x < 0.75 m (a dam break).
    struct Box2 {
        x: Vec<f64>,
        y: Vec<f64>,
        z: Vec<f64>,
        tri: Vec<u32>,
    }

    const NX: usize = 8;
    const NY: usize = 2;

    fn box2() -> Box2 {
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for j in 0..=NY {
            for i in 0..=NX {
                x.push(2.0 * i as f64 / NX as f64);
                y.push(0.5 * j as f64 / NY as f64);
            }
        }
        let id = |i: usize, j: usize| (j * (NX + 1) + i) as u32;
        let mut tri = Vec::new();
        for j in 0..NY {
            for i in 0..NX {
                tri.extend([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                tri.extend([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        let z = vec![0.0; x.len()];
        Box2 { x, y, z, tri }
    }

    /// Runs the dam break in precision `R` with two-way coupling and up to 4 particles
    /// from `releases`; returns the outcome (or the error) and the final digest.
    fn dam_break<R: Real, P: ReleaseCursor<R>, O: Observer<R>>(
        schedule: Schedule,
        releases: &mut P,
        observer: &mut O,
    ) -> (core::result::Result<Outcome, DriveError<O::Error>>, u64) {
        coupled_dam_break(CouplingMode::TwoWay, schedule, releases, observer)
    }

    fn coupled_dam_break<R: Real, P: ReleaseCursor<R>, O: Observer<R>>(
        mode: CouplingMode,
        schedule: Schedule,
        releases: &mut P,
        observer: &mut O,
    ) -> (core::result::Result<Outcome, DriveError<O::Error>>, u64) {
        let b = box2();
        let conv = |a: &[f64]| a.iter().map(|&v| R::from_f64(v)).collect::<Vec<R>>();
        let (x, y, z) = (conv(&b.x), conv(&b.y), conv(&b.z));
        let (nn, ne) = (x.len(), b.tri.len() / 3);
        let ml = Mesh::<R>::storage_len(nn, ne);
        let (mut mr, mut mu) = (vec![R::ZERO; ml.reals], vec![0u32; ml.indices]);
        let mesh = Mesh::new_checked(&x, &y, &z, &b.tri, &[], &mut mr, &mut mu).unwrap();
        let fl = Fluid::<R>::storage_len(nn, ne);
        let (mut fr, mut fu) = (vec![R::ZERO; fl.reals], vec![0u32; fl.indices]);
        let mut fluid = Fluid::new(&mesh, FluidParams::default(), &mut fr, &mut fu).unwrap();
        let (h, _, _) = fluid.state_mut();
        for (i, h) in h.iter_mut().enumerate() {
            if b.x[i] < 0.75 {
                *h = R::from_f64(0.1);
            }
        }
        let layout = dem_layout(4);
        let mut dr = vec![R::ZERO; layout.reals()];
        let mut dw = vec![0u32; layout.words()];
        let mut dc = vec![ContactList::<R, DEFAULT_CONTACTS>::new(); layout.contact_lists()];
        let params = DemParams::new(
            Stiffness::ContactDuration {
                t_c: R::from_f64(0.01),
            },
            R::from_f64(0.5),
        );
        let dem = Dem::new(params, layout, &mut dr, &mut dw, &mut dc).unwrap();
        let mut sim: Coupled<'_, R> = Coupled {
            fluid,
            dem: Some(dem),
            mode,
            structures: None,
        };
        let out = run(&mut sim, schedule, &Forcing::default(), releases, observer);
        (out, state_digest(&sim))
    }

    /// Builds the two-way coupled dam break of [`coupled_dam_break`] (no run) and hands it
    /// to `f`.
    fn with_dam_break<T>(f: impl FnOnce(&mut Coupled<'_, f64>) -> T) -> T {
        let b = box2();
        let (nn, ne) = (b.x.len(), b.tri.len() / 3);
        let ml = Mesh::<f64>::storage_len(nn, ne);
        let (mut mr, mut mu) = (vec![0.0; ml.reals], vec![0u32; ml.indices]);
        let mesh = Mesh::new_checked(&b.x, &b.y, &b.z, &b.tri, &[], &mut mr, &mut mu).unwrap();
        let fl = Fluid::<f64>::storage_len(nn, ne);
        let (mut fr, mut fu) = (vec![0.0; fl.reals], vec![0u32; fl.indices]);
        let mut fluid = Fluid::new(&mesh, FluidParams::default(), &mut fr, &mut fu).unwrap();
        let (h, _, _) = fluid.state_mut();
        for (i, h) in h.iter_mut().enumerate() {
            if b.x[i] < 0.75 {
                *h = 0.1;
            }
        }
        let layout = dem_layout(4);
        let mut dr = vec![0.0; layout.reals()];
        let mut dw = vec![0u32; layout.words()];
        let mut dc = vec![ContactList::<f64, DEFAULT_CONTACTS>::new(); layout.contact_lists()];
        let params = DemParams::new(Stiffness::ContactDuration { t_c: 0.01 }, 0.5);
        let dem = Dem::new(params, layout, &mut dr, &mut dw, &mut dc).unwrap();
        let mut sim: Coupled<'_, f64> = Coupled {
            fluid,
            dem: Some(dem),
            mode: CouplingMode::TwoWay,
            structures: None,
        };
        f(&mut sim)
    }

    /// Norm: exact bits. A run stopped after 7 steps, its state saved
    /// ([`crate::snapshot`]) and restored into a freshly built simulation, then resumed,
    /// ends with the digest of the run left alone; the particles were in contact with the
    /// bed when it stopped, so their contact histories went through the snapshot.
    #[test]
    fn a_run_saved_and_restored_mid_way_ends_on_the_same_bits() {
        use crate::snapshot::{Load, Save, Snapshot};
        let times = [0.0, 0.0, 0.05, 0.2];
        let whole = with_dam_break(|sim| {
            let mut rel = Timed::<f64>::new(&times);
            let out = run(
                sim,
                SCHEDULE,
                &Forcing::default(),
                &mut rel,
                &mut Log::default(),
            );
            assert!(out.unwrap().complete);
            state_digest(sim)
        });
        let mut rel = Timed::<f64>::new(&times);
        let mut bytes = Vec::new();
        let at = with_dam_break(|sim| {
            let mut log = Log {
                stop_after: Some(7),
                ..Log::default()
            };
            let at = run(sim, SCHEDULE, &Forcing::default(), &mut rel, &mut log).unwrap();
            assert!(!at.complete && at.steps == 7);
            let dem = sim.dem.as_ref().unwrap();
            let contacts: usize = (0..dem.len()).map(|i| dem.contacts(i).unwrap().len()).sum();
            assert!(contacts > 0, "no contact to carry");
            sim.snapshot(&mut Save::new(|b: &[u8]| bytes.extend_from_slice(b)))
                .unwrap();
            at
        });
        let resumed = with_dam_break(|sim| {
            let mut load = Load::new(&bytes);
            sim.snapshot(&mut load).unwrap();
            load.finish().unwrap();
            let end = resume(
                sim,
                SCHEDULE,
                at,
                &Forcing::default(),
                &mut rel,
                &mut Log::default(),
            );
            assert!(end.unwrap().complete);
            state_digest(sim)
        });
        assert_eq!(whole, resumed);
    }

    /// Records what the driver reports.
    #[derive(Default)]
    struct Log {
        /// Time of every output.
        outputs: Vec<f64>,
        /// Time after every step (index 0: t = 0).
        times: Vec<f64>,
        /// (id, steps taken when it was inserted).
        released: Vec<(u64, usize)>,
        /// Phase letters: Q stop asked, F fluid, D DEM, R reaction, O output, E step done.
        phases: Vec<u8>,
        /// Stop once this many steps are done.
        stop_after: Option<u64>,
        fluid_steps: usize,
    }

    impl<R: Real> Observer<R> for Log {
        type Error = ();
        fn stop_requested(&mut self, _t: f64) -> bool {
            self.phases.push(b'Q');
            self.stop_after
                .is_some_and(|n| self.fluid_steps as u64 >= n)
        }
        fn fluid_done(&mut self, _l: &Ledger) {
            self.fluid_steps += 1;
            self.phases.push(b'F');
        }
        fn dem_done(&mut self, _r: Option<&DemStepReport<R>>) {
            self.phases.push(b'D');
        }
        fn reaction_done(&mut self) {
            self.phases.push(b'R');
        }
        fn released(&mut self, id: u64, _how: Placement) {
            self.released.push((id, self.fluid_steps));
        }
        fn output(
            &mut self,
            now: &Progress<'_>,
            _s: &Coupled<'_, R>,
        ) -> core::result::Result<(), ()> {
            if self.times.is_empty() {
                self.times.push(now.t);
            }
            self.outputs.push(now.t);
            self.phases.push(b'O');
            Ok(())
        }
        fn step_done(
            &mut self,
            now: &Progress<'_>,
            _s: &Coupled<'_, R>,
        ) -> core::result::Result<(), ()> {
            self.times.push(now.t);
            self.phases.push(b'E');
            Ok(())
        }
    }

    /// Particles released at the given times (ids 0, 1, …), on the box's centre line.
    struct Timed<R> {
        at: Vec<(f64, Release<R>)>,
        next: usize,
    }

    impl<R: Real> Timed<R> {
        fn new(times: &[f64]) -> Self {
            let f = R::from_f64;
            let at = times
                .iter()
                .enumerate()
                .map(|(k, &t)| {
                    let particle = NewParticle {
                        position: [f(0.3 + 0.4 * k as f64), f(0.25), f(0.02)],
                        velocity: [R::ZERO; 3],
                        radius: f(0.02),
                        density: f(2500.0),
                        element_hint: 0,
                    };
                    let id = k as u64;
                    let with_flow = false;
                    (
                        t,
                        Release {
                            particle,
                            with_flow,
                            id,
                        },
                    )
                })
                .collect();
            Timed { at, next: 0 }
        }
    }

    impl<R: Real> ReleaseCursor<R> for Timed<R> {
        fn peek(&mut self) -> Result<Option<(f64, Release<R>)>> {
            Ok(self.at.get(self.next).copied())
        }
        fn advance(&mut self) {
            self.next += 1;
        }
    }

    const SCHEDULE: Schedule = Schedule {
        end_time: 0.5,
        output_interval: 0.1,
    };

    /// The output times, accumulated in f64 as the schedule defines them: 0, Δ, Δ+Δ, …
    /// and the end time.
    fn expected_outputs() -> Vec<f64> {
        let mut v = vec![0.0];
        let mut next = SCHEDULE.output_interval;
        while next < SCHEDULE.end_time - SCHEDULE.tolerance() {
            v.push(next);
            next += SCHEDULE.output_interval;
        }
        v.push(SCHEDULE.end_time);
        v
    }

    /// Norm: bit equality. Every output lands exactly on its output time, in f64 and in
    /// f32 (where the accumulated time stops ulps short and only the working-precision
    /// equality of the snap rule catches it), with several steps per interval.
    #[test]
    fn every_output_lands_exactly_on_its_time() {
        fn check<R: Real>() {
            let mut log = Log::default();
            let (out, _) = dam_break::<R, _, _>(SCHEDULE, &mut NoReleases, &mut log);
            let out = out.unwrap();
            let want = expected_outputs();
            assert_eq!(want.len(), 6);
            let bits = |v: &[f64]| v.iter().map(|t| t.to_bits()).collect::<Vec<_>>();
            assert_eq!(
                bits(&log.outputs),
                bits(&want),
                "{} outputs {:?}",
                R::NAME,
                log.outputs
            );
            assert!(out.complete && out.t == SCHEDULE.end_time);
            assert!(out.steps >= 2 * 5, "{} steps", out.steps);
            assert_eq!(out.steps as usize + 1, log.times.len());
        }
        check::<f64>();
        check::<f32>();
    }

    /// Norm: exact. The snap rule on its own: within the tolerance in f64; the same f32
    /// number only in f32.
    #[test]
    fn snap_rule() {
        let target = 0.1 + 0.1 + 0.1;
        let tol = SCHEDULE.tolerance();
        assert_eq!(snap::<f64>(target - 0.5 * tol, target, tol), target);
        // The f32 nearest the target, 1.2e-8 s off it: far outside the tolerance, but the
        // same number in f32.
        let ulps_short = (target as f32) as f64;
        assert!((target - ulps_short).abs() > 10.0 * tol);
        assert_eq!(snap::<f64>(ulps_short, target, tol), ulps_short);
        assert_eq!(snap::<f32>(ulps_short, target, tol), target);
        assert_eq!(snap::<f32>(0.9 * target, target, tol), 0.9 * target);
        assert!(output_due(target - 0.5 * tol, target, 1.0, tol));
        assert!(!output_due(target - 2.0 * tol, target, 1.0, tol));
        assert!(output_due(1.0 - 0.5 * tol, 2.0, 1.0, tol));
    }

    /// Norm: exact. Each particle enters at the end of the first step that reaches its
    /// release time (not one step early, not one late), in the cursor's order; one due at
    /// t = 0 enters before the first step, one due exactly on an output time (0.2 s) at
    /// that output.
    #[test]
    fn releases_enter_in_order_at_their_time() {
        let times = [0.0, 0.2, 0.3];
        let mut log = Log::default();
        let mut rel = Timed::<f64>::new(&times);
        let (out, _) = dam_break::<f64, _, _>(SCHEDULE, &mut rel, &mut log);
        let out = out.unwrap();
        assert_eq!(out.released, 3);
        let ids: Vec<u64> = log.released.iter().map(|r| r.0).collect();
        assert_eq!(ids, [0, 1, 2]);
        for (&(id, k), &tau) in log.released.iter().zip(&times) {
            assert!(
                log.times[k] >= tau,
                "particle {id} at {} before {tau}",
                log.times[k]
            );
            if k > 0 {
                assert!(log.times[k - 1] < tau, "particle {id} a step late");
            }
        }
        assert_eq!(log.released[0].1, 0);
        assert_eq!(log.times[log.released[1].1], 0.2);
    }

    /// Norm: exact. The observer stops the run before the 4th step: 3 steps, incomplete,
    /// the stop asked before each step; the phases come in their documented order.
    #[test]
    fn observer_stops_the_run_and_sees_the_phases_in_order() {
        let mut log = Log {
            stop_after: Some(3),
            ..Log::default()
        };
        let long = Schedule {
            end_time: 2.0,
            output_interval: 10.0,
        };
        let (out, _) = dam_break::<f64, _, _>(long, &mut NoReleases, &mut log);
        let out = out.unwrap();
        assert!(!out.complete);
        assert_eq!(out.steps, 3);
        assert!(out.t < long.end_time);
        assert_eq!(
            core::str::from_utf8(&log.phases).unwrap(),
            "OQFDREQFDREQFDREQ"
        );
    }

    /// A release the DEM refuses (a 5th particle in room for 4) is a kernel error in the
    /// release phase at the time it was due.
    #[test]
    fn a_refused_release_is_a_release_error() {
        let mut rel = Timed::<f64>::new(&[0.0, 0.0, 0.0, 0.0, 0.15]);
        let (out, _) = dam_break::<f64, _, _>(SCHEDULE, &mut rel, &mut Log::default());
        match out {
            Err(DriveError::Kernel { phase, t, error }) => {
                assert_eq!(phase, Phase::Release);
                assert!((0.15..0.2).contains(&t), "t = {t}");
                assert!(matches!(error, Error::CapacityExceeded { .. }), "{error:?}");
            }
            other => panic!("{other:?}"),
        }
    }

    /// Norm: exact. The digest is repeatable and covers the particles: in one-way
    /// coupling a particle leaves the fluid untouched, yet the digest changes with it.
    #[test]
    fn digest_is_repeatable_and_sees_the_particles() {
        let one_way = |rel: &mut Timed<f64>| {
            let mode = CouplingMode::OneWay;
            coupled_dam_break::<f64, _, _>(mode, SCHEDULE, rel, &mut Log::default()).1
        };
        let d1 = one_way(&mut Timed::new(&[]));
        let d2 = one_way(&mut Timed::new(&[]));
        let d3 = one_way(&mut Timed::new(&[0.4]));
        assert_eq!(d1, d2);
        assert_ne!(d1, d3);
    }

    /// Norm: exact. The one hydrograph rule: held at the ends, exact at the samples,
    /// `v0 + w (v1 - v0)` between (the same bits as that formula evaluated by hand),
    /// and no samples is an error.
    #[test]
    fn hydrograph_interpolation() {
        let t = [0.0, 1.0, 2.5, 4.0];
        // 0.1 + (1e-17 - 0.1) is 0, not 1e-17: a sample is read from the segment it
        // starts (weight 0), never as the end of the one before (weight 1).
        let v = [0.1, 1e-17, 0.2, 0.3];
        let at = |x: f64| crate::fluid::interpolate(4, |k| Ok((t[k], v[k])), x).unwrap();
        assert_eq!(at(-1.0), 0.1);
        assert_eq!(at(9.0), 0.3);
        for k in 0..4 {
            assert_eq!(at(t[k]), v[k]);
        }
        for x in [0.3, 1.7, 2.5000001, 3.99] {
            let k = t.iter().position(|&tk| tk > x).unwrap();
            let w = (x - t[k - 1]) / (t[k] - t[k - 1]);
            assert_eq!(
                at(x).to_bits(),
                (v[k - 1] + w * (v[k] - v[k - 1])).to_bits()
            );
        }
        assert!(crate::fluid::interpolate::<f64>(0, |_| Ok((0.0, 0.0)), 1.0).is_err());
    }
}
