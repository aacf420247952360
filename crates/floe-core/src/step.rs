//! One time step, every stage a call, in the order of docs/design.md §2.

use crate::boundary::Boundary;
use crate::density::PairCache;
use crate::heat::{self, HeatKernel, HeatReport, HeatScratch};
use crate::kernel::CubicSpline;
use crate::neighbors::{self, Grid, NeighborLists, Neighbours};
use crate::params::Params;
use crate::particles::{Particles, PermuteScratch};
use crate::solid::Solid;
use crate::sph::{self, SolverReport};
use crate::{contact, density, integrate, shape_matching, topology};
use glam::Vec3;

/// Scratch memory of the step: everything that is recomputed each step
/// (in thermal-only mode the lists, densities and heat volumes of the
/// fixed positions are kept; `Simulation` says whether they are current).
/// Sized on the first step, then reused (no allocation in a warm step).
#[derive(Clone, Debug)]
pub struct Workspace {
    pub grid: Grid,
    pub fluid: NeighborLists,
    pub cache: PairCache,
    pub near_boundary: NeighborLists,
    /// `ρ/ρ₀` of every particle.
    pub ratio: Vec<f32>,
    /// Stage 5's memory.
    pub sph: sph::Work,
    /// Scratch of the heat stage.
    pub heat: HeatScratch,
    /// Velocities at the start of the step (shape matching starts there).
    pub v_start: Vec<Vec3>,
    /// Shape matching's result, `x_SM` and `v_SM`.
    pub shape_matching: shape_matching::Scratch,
    pub contact: contact::Scratch,
    /// Stage 4's list of particles (melted, then joining).
    pub melted: Vec<u32>,
    morton_keys: Vec<(u64, u32)>,
    order: Vec<u32>,
    permute: PermuteScratch,
}

impl Workspace {
    /// A workspace for a scene whose neighbour grid spans `[min, max]`.
    pub fn new(grid_min: Vec3, grid_max: Vec3, support: f32) -> Self {
        Self {
            grid: Grid::new(grid_min, grid_max, support),
            fluid: NeighborLists::default(),
            cache: PairCache::default(),
            near_boundary: NeighborLists::default(),
            ratio: Vec::new(),
            sph: sph::Work::default(),
            heat: HeatScratch::default(),
            v_start: Vec::new(),
            shape_matching: Default::default(),
            contact: Default::default(),
            melted: Vec::new(),
            morton_keys: Vec::new(),
            order: Vec::new(),
            permute: PermuteScratch::default(),
        }
    }
}

/// The stages of a step (docs/design.md §2), to say which one went wrong.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// 1–2: neighbours and densities.
    Density,
    /// 3: conduction, air, phase changes.
    Heat,
    /// 4: melting and freezing change the solid.
    Topology,
    /// 5: SPH forces and the pressure solve.
    Sph,
    /// 6: shape matching with its sub-steps' contacts.
    ShapeMatching,
    /// 7: blending, integration and the container guard.
    Integrate,
    /// 7: the solid's contacts.
    Contacts,
}

impl Stage {
    /// The stage's name and what to try when it makes values non-finite.
    pub fn describe(self) -> (&'static str, &'static str) {
        match self {
            Stage::Density => (
                "density",
                "raise particle_radius or lower the initial velocities",
            ),
            Stage::Heat => (
                "heat",
                "lower [thermal] time_scale, the conductivities or the air's heat_transfer",
            ),
            Stage::Topology => (
                "melting and freezing",
                "report it: the solid's update should never do this",
            ),
            Stage::Sph => (
                "SPH pressure",
                "lower cfl or dt_max, or raise max_iterations",
            ),
            Stage::ShapeMatching => (
                "shape matching",
                "lower the materials' stiffness, damping or friction, or solid_substep",
            ),
            Stage::Integrate => ("integration", "lower cfl or dt_max"),
            Stage::Contacts => ("solid contact", "lower the materials' friction, or cfl"),
        }
    }
}

/// True when every position, velocity and enthalpy is a finite number.
pub fn all_finite(p: &Particles) -> bool {
    use crate::par::*;
    (0..p.len())
        .into_par_iter()
        .with_min_len(1024)
        .all(|i| p.x[i].is_finite() && p.v[i].is_finite() && p.enthalpy[i].is_finite())
}

/// Wall time (s) of each stage of a step, or summed over steps.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageTimes {
    /// 1: the grid and the neighbour lists.
    pub neighbours: f64,
    /// 2: densities and the pair cache.
    pub density: f64,
    /// 3: conduction, air, phase changes.
    pub heat: f64,
    /// 4: melting and freezing change the solid; β.
    pub topology: f64,
    /// 5: SPH forces and the pressure solve.
    pub sph: f64,
    /// 6: shape matching with its sub-steps' contacts.
    pub shape_matching: f64,
    /// 7: blend, integration, container guard, the solid's contacts.
    pub integrate: f64,
}

impl StageTimes {
    /// Add `other`'s times to these.
    pub fn add(&mut self, other: &Self) {
        self.neighbours += other.neighbours;
        self.density += other.density;
        self.heat += other.heat;
        self.topology += other.topology;
        self.sph += other.sph;
        self.shape_matching += other.shape_matching;
        self.integrate += other.integrate;
    }
}

#[cfg(feature = "timing")]
use crate::clock::Clock;

/// Without the `timing` feature there is no clock: every lap is 0.
#[cfg(not(feature = "timing"))]
struct Clock;

#[cfg(not(feature = "timing"))]
impl Clock {
    fn start(_timed: bool) -> Self {
        Self
    }

    fn lap(&mut self) -> f64 {
        0.0
    }
}

/// What one step did.
#[derive(Clone, Copy, Debug, Default)]
pub struct StepReport {
    /// What the pressure solve did.
    pub solver: SolverReport,
    /// Phase changes of the heat stage.
    pub heat: HeatReport,
    /// Particles the container guard stopped (0 in a healthy run).
    pub clamped: u32,
    /// Solid particles the contact stage moved.
    pub contacts: u32,
    /// Liquid particles under rest density the walls' contacts stopped
    /// ([`contact::resolve_liquid`]): drops and films lying on a face.
    pub films: u32,
    /// Wall time of each stage (s).
    pub times: StageTimes,
    /// What stage 4 changed in the solid (read by tests).
    #[cfg_attr(not(test), allow(dead_code))]
    pub topology: crate::solid::Change,
    /// Stage 4 copied the solid into the backup it was given before it
    /// changed it ([`step`]'s `backup`).
    pub solid_saved: bool,
    /// True when the step stopped after stage 5 because the density solve
    /// ran out of iterations above twice its tolerance and the starting
    /// compression
    /// ([`SolverReport::converged`]): the state is half-stepped and must be
    /// restored ([`crate::Simulation::step`] does, and the frame loop takes
    /// the step again, shorter).
    pub rejected: bool,
    /// The step left a position, velocity or enthalpy non-finite.
    pub non_finite: bool,
    /// Then, when it could be found (the step taken again from its start,
    /// checking after every stage): the stage that first made one.
    pub non_finite_stage: Option<Stage>,
}

/// What a step reads and never changes: the boundary, the parameters and
/// the kernels.
#[derive(Clone, Copy)]
pub struct Fixed<'a> {
    pub boundary: &'a Boundary,
    pub params: &'a Params,
    pub kernel: &'a CubicSpline,
    pub heat_kernel: &'a HeatKernel,
}

/// How a step runs.
#[derive(Clone, Copy, Debug)]
pub struct Mode {
    /// Run stages 1–2 (false only in thermal-only mode once the workspace
    /// holds the lists and densities of the positions, which never change).
    pub find_neighbours: bool,
    /// Check every stage's results for non-finite values and stop at the
    /// first stage that made one (`StepReport::non_finite_stage`): a
    /// diagnosis, not the normal path.
    pub checked: bool,
    /// Measure each stage's wall time (`StepReport::times`); all zero
    /// otherwise.
    pub timed: bool,
}

/// One time step of length `dt` (s): the seven stages of docs/design.md
/// §2, one call each. Writes the particles, the solid, and the force (N)
/// of the liquid on each boundary body into `body_force`; `ws` is scratch.
/// With a `backup`, stage 4 copies the solid into it before changing it
/// (`StepReport::solid_saved`), so that the step can be undone.
#[allow(clippy::too_many_arguments)]
pub fn step(
    p: &mut Particles,
    solid: &mut Solid,
    fixed: Fixed,
    ws: &mut Workspace,
    body_force: &mut [Vec3],
    dt: f32,
    mode: Mode,
    backup: Option<&mut Solid>,
) -> StepReport {
    let Fixed {
        boundary,
        params,
        kernel,
        ..
    } = fixed;
    if mode.checked && !all_finite(p) {
        // Non-finite before the step: no stage made it.
        return StepReport {
            non_finite: true,
            ..Default::default()
        };
    }
    let mut r = StepReport::default();
    let mut watch = Watch {
        checked: mode.checked,
        clock: Clock::start(mode.timed),
    };
    let stages = || -> Result<(), Stage> {
        // 1. Neighbour search, and 2. density, boundary contributions included.
        if mode.find_neighbours {
            find_neighbors(p, boundary, kernel, ws);
            r.times.neighbours = watch.lap();
            compute_density(p, params, boundary, kernel, ws);
            r.times.density = watch.lap();
        }
        watch.check(Stage::Density, || p.density.iter().all(|d| d.is_finite()))?;
        // 3. Heat: conduction, air, thermal state, phase changes.
        r.heat = conduct_heat(p, fixed, ws, mode.find_neighbours, dt);
        r.times.heat = watch.lap();
        watch.check(Stage::Heat, || all_finite(p))?;
        // 4. Topology: melted particles leave the solid, frozen ones join
        // it, each particle gets its blend weight β.
        (r.topology, r.solid_saved) = change_solid(p, params, solid, ws, dt, backup);
        r.times.topology = watch.lap();
        watch.check(Stage::Topology, || {
            solid.reference().iter().all(|x| x.is_finite())
        })?;
        if !params.motion {
            return Ok(());
        }
        // 5. SPH: non-pressure forces and the pressure solve give v_SPH.
        let has_solid = !solid.is_empty();
        if has_solid {
            ws.v_start.clone_from(&p.v); // where stage 6 starts
        }
        let liquid_force = liquid_motion(p, solid, fixed, ws, body_force, dt, &mut r.solver);
        r.times.sph = watch.lap();
        watch.check(Stage::Sph, || p.v.iter().all(|v| v.is_finite()))?;
        if !r.solver.converged {
            r.rejected = true;
            return Ok(());
        }
        // 6. Shape matching from the same start state gives v_SM and x_SM;
        // in coupled mode under the liquid's pressure force as well.
        if has_solid {
            match_shapes(p, solid, fixed, ws, liquid_force, dt);
            r.times.shape_matching = watch.lap();
            let sm = &ws.shape_matching;
            watch.check(Stage::ShapeMatching, || {
                sm.x.iter().chain(&sm.v).all(|x| x.is_finite())
            })?;
        }
        // 7. Blend the two motions and integrate, guard the container; then
        // the solid's contacts.
        let sm = &ws.shape_matching;
        let solid_motion = has_solid.then_some((&sm.x[..], &sm.v[..]));
        r.clamped =
            integrate::advance_positions(&mut p.x, &mut p.v, &p.beta, params, solid_motion, dt);
        watch.check(Stage::Integrate, || all_finite(p))?;
        if has_solid {
            r.contacts = solid_contacts(p, solid, fixed, ws);
        }
        let (input, x, v) = contact::Input::split(p);
        let around = contact::Around {
            boundary: fixed.boundary,
            solid,
            neighbours: &ws.fluid,
        };
        r.films = contact::resolve_liquid(input, &ws.ratio, params, around, x, v);
        r.times.integrate = watch.lap();
        watch.check(Stage::Contacts, || all_finite(p))
    };
    match stages() {
        Ok(()) => r,
        Err(stage) => StepReport {
            non_finite: true,
            non_finite_stage: Some(stage),
            ..Default::default()
        },
    }
}

/// The step's diagnosis and clock: in a checked step ([`Mode::checked`])
/// a stage whose results are not finite stops it.
struct Watch {
    checked: bool,
    clock: Clock,
}

impl Watch {
    /// Seconds since the last lap (0 when the step is not timed).
    fn lap(&mut self) -> f64 {
        self.clock.lap()
    }

    /// `Err(stage)` when the step is checked and `finite` says no.
    fn check(&self, stage: Stage, finite: impl FnOnce() -> bool) -> Result<(), Stage> {
        if self.checked && !finite() {
            Err(stage)
        } else {
            Ok(())
        }
    }
}

/// Stage 3 over the lists of stage 1 (`lists_new`: they changed since the
/// last step).
fn conduct_heat(
    p: &mut Particles,
    fixed: Fixed,
    ws: &mut Workspace,
    lists_new: bool,
    dt: f32,
) -> HeatReport {
    let around = heat::Surroundings {
        boundary: fixed.boundary,
        lists: Neighbours {
            fluid: &ws.fluid,
            boundary: &ws.near_boundary,
        },
        neighbour_count: &ws.cache.neighbour_count,
    };
    let view = heat::View::of(p);
    heat::conduct(
        view,
        fixed.params,
        fixed.heat_kernel,
        around,
        lists_new,
        dt,
        &mut ws.heat,
    )
}

/// Stage 4: the heat stage's phase changes applied to the solid, then β.
fn change_solid(
    p: &mut Particles,
    params: &Params,
    solid: &mut Solid,
    ws: &mut Workspace,
    dt: f32,
    backup: Option<&mut Solid>,
) -> (crate::solid::Change, bool) {
    topology::relax_held_compression(&mut p.held_compression, dt);
    let mut view = topology::View::of(p);
    let events = &ws.heat.events;
    let changed = topology::apply_events(
        &mut view,
        params,
        solid,
        events,
        &ws.fluid,
        &ws.ratio,
        &mut ws.melted,
        backup,
    );
    topology::update_blend(&mut view, params, solid, &ws.ratio);
    changed
}

/// Stage 5 ([`sph::stage`]) when it moves a particle; true when it left
/// the liquid's force on the solid for stage 6. Without a particle to
/// move the liquid pushes on nothing.
fn liquid_motion(
    p: &mut Particles,
    solid: &Solid,
    fixed: Fixed,
    ws: &mut Workspace,
    body_force: &mut [Vec3],
    dt: f32,
    report: &mut SolverReport,
) -> bool {
    let Fixed {
        boundary,
        params,
        kernel,
        ..
    } = fixed;
    if !ws.sph.prepare(p, !solid.is_empty()) {
        body_force.fill(Vec3::ZERO);
        *report = SolverReport {
            converged: true,
            ..Default::default()
        };
        return false;
    }
    // Stage 2 leaves out the pair gradients only this stage reads when no
    // particle was to move; a particle that melted in this step needs them.
    if !ws.cache.has_gradients(&ws.fluid) {
        compute_density(p, params, boundary, kernel, ws);
    }
    let around = sph::Around {
        params,
        kernel,
        boundary,
        lists: Neighbours {
            fluid: &ws.fluid,
            boundary: &ws.near_boundary,
        },
        cache: &ws.cache,
        ratio: &ws.ratio,
        solid,
    };
    let outcome = sph::stage(p, around, &mut ws.sph, body_force, dt);
    *report = outcome.solver;
    outcome.liquid_force
}

/// Stage 6 ([`shape_matching::stage`]) of a step with a solid: from the
/// step's start velocities (kept before stage 5), in coupled mode under
/// the liquid's force, it leaves `x_SM` and `v_SM` in the workspace.
fn match_shapes(
    p: &Particles,
    solid: &mut Solid,
    fixed: Fixed,
    ws: &mut Workspace,
    liquid_force: bool,
    dt: f32,
) {
    let start = shape_matching::Start {
        v0: &ws.v_start,
        liquid: liquid_force.then_some(&ws.sph.liquid_force[..]),
        boundary: fixed.boundary,
        neighbours: &ws.fluid,
    };
    let (sm, contacts) = (&mut ws.shape_matching, &mut ws.contact);
    shape_matching::stage(p, solid, fixed.params, start, dt, sm, contacts);
}

/// The solid's contacts after stage 7 ([`contact::resolve`]): the number
/// of particles they moved.
fn solid_contacts(p: &mut Particles, solid: &Solid, fixed: Fixed, ws: &mut Workspace) -> u32 {
    let (input, x, v) = contact::Input::split(p);
    let around = contact::Around {
        boundary: fixed.boundary,
        solid,
        neighbours: &ws.fluid,
    };
    contact::resolve(input, fixed.params, around, x, v, &mut ws.contact)
}

/// Reorder the particles along the Morton curve for cache locality, and
/// remap the solid to the new slots. Not a stage of the physics: the frame
/// loop calls it every `reorder_interval` steps, between steps.
pub fn reorder(p: &mut Particles, solid: &mut Solid, ws: &mut Workspace) {
    neighbors::morton_order(&p.x, &ws.grid, &mut ws.morton_keys, &mut ws.order);
    p.permute(&ws.order, &mut ws.permute);
    solid.remap(&ws.order);
}

/// Stage 2 over the lists of stage 1: densities, their ratios to rest and
/// the pair cache every solver pass reuses. The cache's gradients only
/// when stage 5 will move a particle (a liquid one, not held): in a scene
/// of solid only they would be most of its memory (a 97k ice cube: 650
/// bytes per particle).
pub fn compute_density(
    p: &mut Particles,
    params: &Params,
    boundary: &Boundary,
    kernel: &CubicSpline,
    ws: &mut Workspace,
) {
    let gradients = params.motion && (0..p.len()).any(|i| !p.pinned[i] && p.beta[i] != 0.0);
    density::compute(
        density::View::of(p),
        &params.materials,
        boundary,
        kernel,
        Neighbours {
            fluid: &ws.fluid,
            boundary: &ws.near_boundary,
        },
        &mut ws.ratio,
        &mut ws.cache,
        gradients,
    );
}

/// Stage 1: rebuild the grid and both neighbour lists.
pub fn find_neighbors(
    p: &Particles,
    boundary: &Boundary,
    kernel: &CubicSpline,
    ws: &mut Workspace,
) {
    let h = kernel.support();
    ws.grid.rebuild(&p.x);
    ws.fluid.build(&p.x, &ws.grid, h, true);
    ws.near_boundary.build(&p.x, &boundary.grid, h, false);
}
