//! The coupled step: fluid, then boulders in the new flow, then the drag reaction.
//!
//! One call of [`Coupled::advance`] is one fluid step (paper: "forces on each particle are
//! evaluated at each time step"):
//! 1. the fluid takes a step of `Δt = min(stable Δt, t_end − t)` (if it fails, its state
//!    is rolled back and nothing else has moved);
//! 2. the DEM sub-cycles over the same `Δt` in the new flow, held fixed
//!    (docs/numerics.md §5.2);
//! 3. with [`CouplingMode::TwoWay`], the drag impulses are taken out of the fluid momentum
//!    (paper eq 4, [`coupling::apply_drag_reaction`]).
//!
//! A scene without particles has `dem: None` and pays nothing for the solid phase: no
//! storage, no neighbour search, no sampling, not even a branch inside the fluid loops.

use crate::coupling::{self, CouplingMode, FluidFlow, MeshTerrain};
use crate::dem::structures::{StructureTerrain, Structures};
use crate::dem::{Dem, DemStepReport, DEFAULT_CONTACTS};
use crate::error::Result;
use crate::fluid::{Fluid, ForcingSource, Ledger};
use crate::real::Real;

/// What one coupled step did.
#[derive(Copy, Clone, Debug)]
pub struct StepReport<R> {
    /// The fluid's ledger (time, Δt, volumes, …).
    pub ledger: Ledger,
    /// The DEM's report, when there are particles.
    pub dem: Option<DemStepReport<R>>,
}

/// A fluid, optionally carrying particles.
pub struct Coupled<'a, R: Real, const C: usize = DEFAULT_CONTACTS> {
    /// The fluid phase.
    pub fluid: Fluid<'a, R>,
    /// The solid phase, absent in a fluid-only scene.
    pub dem: Option<Dem<'a, R, C>>,
    /// Whether the fluid feels the drag reaction.
    pub mode: CouplingMode,
    /// Structures the boulders hit (`dem::structures`), logging their impacts.
    pub structures: Option<&'a Structures<'a, R>>,
}

impl<'a, R: Real, const C: usize> Coupled<'a, R, C> {
    /// A fluid-only simulation.
    pub fn fluid_only(fluid: Fluid<'a, R>) -> Self {
        Coupled {
            fluid,
            dem: None,
            mode: CouplingMode::OneWay,
            structures: None,
        }
    }

    /// One coupled step from `t` towards `t_end`, s (see the module doc).
    pub fn advance<F: ForcingSource<R> + ?Sized>(
        &mut self,
        t: R,
        t_end: R,
        forcing: &F,
    ) -> Result<StepReport<R>> {
        let ledger = self.fluid.advance(t, t_end, forcing)?;
        let dt = R::from_f64(ledger.dt_s);
        let dem = self.advance_particles(t, dt)?;
        Ok(StepReport { ledger, dem })
    }

    /// Steps 2-3 of the module doc on their own: [`Coupled::advance_dem`] then
    /// [`Coupled::apply_reaction`].
    pub fn advance_particles(&mut self, t: R, dt: R) -> Result<Option<DemStepReport<R>>> {
        let report = self.advance_dem(t, dt)?;
        if report.is_some() {
            self.apply_reaction()?;
        }
        Ok(report)
    }

    /// Step 2 alone: the DEM sub-steps over `[t, t + dt]` in the new flow (the flow is
    /// sampled at each particle in every sub-step). `None` without particles.
    pub fn advance_dem(&mut self, t: R, dt: R) -> Result<Option<DemStepReport<R>>> {
        let Some(dem) = self.dem.as_mut() else {
            return Ok(None);
        };
        if dem.is_empty() {
            return Ok(None);
        }
        let terrain = MeshTerrain::new(self.fluid.mesh(), &self.fluid.params().boundary);
        let flow = FluidFlow::new(&self.fluid);
        match self.structures {
            Some(structures) => {
                let with = StructureTerrain {
                    terrain: &terrain,
                    structures,
                };
                dem.advance(&with, &flow, t, dt).map(Some)
            }
            None => dem.advance(&terrain, &flow, t, dt).map(Some),
        }
    }

    /// Step 3 alone: the drag impulses of the last [`Coupled::advance_dem`] returned to
    /// the fluid (paper eq 4), in two-way coupling; nothing otherwise. Call it once after
    /// each `advance_dem` (the harness does, and times the two separately).
    pub fn apply_reaction(&mut self) -> Result<()> {
        let Some(dem) = self.dem.as_mut() else {
            return Ok(());
        };
        if self.mode == CouplingMode::TwoWay && !dem.is_empty() {
            let rho = dem.params().fluid_density;
            coupling::apply_drag_reaction(dem, &mut self.fluid, rho)?;
        }
        Ok(())
    }
}

/// The coupled state: the fluid's, then whether there is a solid phase (it must match the
/// scene's) and its state, then whether there are structures and their impact log. The
/// coupling mode is a parameter, rebuilt from the scene.
impl<R: Real, const C: usize> crate::snapshot::Snapshot for Coupled<'_, R, C> {
    fn snapshot<A: crate::snapshot::StateAccess>(&mut self, a: &mut A) -> Result<()> {
        use crate::snapshot::Snapshot;
        Snapshot::snapshot(&mut self.fluid, a)?;
        let has = self.dem.is_some();
        let mut flag = has;
        a.flag("solid phase present", &mut flag)?;
        if flag != has {
            return Err(a.refuse("solid phase present (another scene)"));
        }
        if let Some(dem) = self.dem.as_mut() {
            Snapshot::snapshot(dem, a)?;
            if a.restoring() {
                dem.check_elements(self.fluid.mesh().elems())?;
            }
        }
        let has = self.structures.is_some();
        let mut flag = has;
        a.flag("structures present", &mut flag)?;
        if flag != has {
            return Err(a.refuse("structures present (another scene)"));
        }
        if let Some(mut st) = self.structures {
            Snapshot::snapshot(&mut st, a)?;
        }
        Ok(())
    }
}
