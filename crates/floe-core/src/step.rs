//! One time step, every stage a call, in the order of docs/design.md §2.

use crate::boundary::Boundary;
use crate::density::PairCache;
use crate::heat::{self, HeatKernel, HeatReport, HeatScratch};
use crate::kernel::CubicSpline;
use crate::neighbors::{self, Grid, NeighborLists, Neighbours};
use crate::params::{Coupling, Params};
use crate::particles::{Particles, PermuteScratch};
use crate::solid::Solid;
use crate::sph::{self, Pairs, SolverReport};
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
    pub sph: sph::Scratch,
    /// Scratch of the heat stage.
    pub heat: HeatScratch,
    /// Per particle: a moving boundary sample of the pressure solve.
    pub rigid: Vec<bool>,
    /// Velocities at the start of the step (shape matching starts there).
    pub v_start: Vec<Vec3>,
    /// Coupled mode: the liquid's force per unit mass on each solid particle.
    pub liquid_force: Vec<Vec3>,
    /// Shape matching's result, `x_SM` and `v_SM`.
    pub shape_matching: shape_matching::Scratch,
    pub contact: contact::Scratch,
    /// Coupled mode: the solid's free pieces of this step.
    pub pieces: sph::pieces::Pieces,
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
            sph: sph::Scratch::default(),
            heat: HeatScratch::default(),
            rigid: Vec::new(),
            v_start: Vec::new(),
            liquid_force: Vec::new(),
            shape_matching: Default::default(),
            contact: Default::default(),
            pieces: Default::default(),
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

impl StepReport {
    fn without_stage(self) -> Self {
        Self {
            non_finite_stage: None,
            ..self
        }
    }
}

/// True when every position, velocity and enthalpy is a finite number.
pub fn all_finite(p: &Particles) -> bool {
    use rayon::prelude::*;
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

/// The stages' wall clock, or `None` when the step is not timed: then it
/// makes no `std::time` call (which some targets, wasm32, do not have).
struct Clock(Option<std::time::Instant>);

impl Clock {
    fn start(timed: bool) -> Self {
        Self(timed.then(std::time::Instant::now))
    }

    /// Seconds since the last lap (0 untimed), starting the next.
    fn lap(&mut self) -> f64 {
        let Some(clock) = &mut self.0 else {
            return 0.0;
        };
        let now = std::time::Instant::now();
        let t = (now - *clock).as_secs_f64();
        *clock = now;
        t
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

/// Contact passes per shape-matching sub-step when a material is rigid,
/// each answered by the rigid pieces (`shape_matching::rigid_contacts`):
/// contacts between pieces are resolved half each, so a stack needs a few.
/// Three 8³ cubes stacked on the floor, 10 s: with 4 passes their centres
/// stay within 0.46 mm and their fastest particle is at 3.8 cm/s (a
/// contact's residue of each sub-step), with 8 passes 0.22 mm and 1.5 cm/s
/// at 1.6 times the cost (a single cube dropped flat rests with any).
const RIGID_CONTACT_PASSES: u32 = 4;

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

/// One time step of length `dt` (s). ARCHITECTURE.md, "The step". Writes
/// the particles, the solid, and the force (N) of the liquid on each
/// boundary body into `body_force`; `ws` is scratch. With a `backup`,
/// stage 4 copies the solid into it before changing it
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
        heat_kernel,
    } = fixed;
    let Mode {
        find_neighbours,
        checked,
        timed,
    } = mode;
    let failed = |stage: Stage| StepReport {
        non_finite: true,
        non_finite_stage: Some(stage),
        ..Default::default()
    };
    macro_rules! check {
        ($stage:expr, $ok:expr) => {
            if checked && !$ok {
                return failed($stage);
            }
        };
    }
    if checked && !all_finite(p) {
        // Non-finite before the step: no stage made it.
        return StepReport {
            non_finite: true,
            ..failed(Stage::Density)
        }
        .without_stage();
    }
    let mut times = StageTimes::default();
    let mut clock = Clock::start(timed);
    // 1. Neighbour search, and 2. density, boundary contributions included.
    if find_neighbours {
        find_neighbors(p, boundary, kernel, ws);
        times.neighbours = clock.lap();
        compute_density(p, params, boundary, kernel, ws);
        times.density = clock.lap();
    }
    check!(Stage::Density, p.density.iter().all(|d| d.is_finite()));
    // 3. Heat: conduction, air, thermal state, phase changes.
    let around = heat::Surroundings {
        boundary,
        lists: Neighbours {
            fluid: &ws.fluid,
            boundary: &ws.near_boundary,
        },
        neighbour_count: &ws.cache.neighbour_count,
    };
    let heat = heat::conduct(
        heat::View::of(p),
        params,
        heat_kernel,
        around,
        find_neighbours,
        dt,
        &mut ws.heat,
    );
    times.heat = clock.lap();
    check!(Stage::Heat, all_finite(p));
    // 4. Topology: melted particles leave the solid, frozen ones join it,
    // each particle gets its blend weight β.
    topology::relax_held_compression(&mut p.held_compression, dt);
    let mut view = topology::View::of(p);
    let (topology_change, solid_saved) = topology::apply_events(
        &mut view,
        params,
        solid,
        &ws.heat.events,
        &ws.fluid,
        &ws.ratio,
        &mut ws.melted,
        backup,
    );
    topology::update_blend(&mut view, params, solid, &ws.ratio);
    times.topology = clock.lap();
    check!(
        Stage::Topology,
        solid.reference().iter().all(|x| x.is_finite())
    );
    let has_solid = !solid.is_empty();
    if !params.motion {
        return StepReport {
            heat,
            topology: topology_change,
            solid_saved,
            times,
            ..Default::default()
        };
    }
    // 5. SPH: non-pressure forces and the pressure solve give v_SPH; β = 0
    // solid particles and pinned particles (also liquid held while other
    // liquid settles, `Simulation::settle`) are moving boundary samples in it.
    ws.rigid.clear();
    if has_solid {
        ws.v_start.clone_from(&p.v);
        ws.rigid
            .extend((0..p.len()).map(|i| p.pinned[i] || p.beta[i] == 0.0));
    } else {
        ws.rigid.extend_from_slice(&p.pinned);
    }
    let coupled = has_solid && params.coupling == Coupling::Coupled;
    // With every particle a moving boundary sample (a scene of solid only)
    // the stage moves nothing and is skipped, and stage 2 leaves out the
    // pair gradients only it reads; a particle that melted in this step
    // needs them now.
    let sph_moves = ws.rigid.iter().any(|&r| !r);
    if sph_moves && !ws.cache.has_gradients(&ws.fluid) {
        compute_density(p, params, boundary, kernel, ws);
    }
    let mut view = sph::View::of(p);
    if coupled && sph_moves {
        ws.pieces.build(&view, params, solid, &ws.rigid);
    }
    let pairs = Pairs {
        fluid: &ws.fluid,
        fluid_grad: &ws.cache.fluid_grad,
        boundary: &ws.near_boundary,
        boundary_grad: &ws.cache.boundary_grad,
        boundary_grad_sum: &ws.cache.boundary_grad_sum,
        boundary_weight: &ws.cache.boundary_weight,
        boundary_volume: &boundary.volume,
        boundary_body: &boundary.body,
        rigid: &ws.rigid,
        pieces: (coupled && !ws.pieces.is_empty()).then_some(&ws.pieces),
    };
    let solver = if sph_moves {
        sph::advance(&mut view, params, kernel, pairs, &ws.ratio, &mut ws.sph, dt)
    } else {
        sph::SolverReport {
            converged: true,
            ..Default::default()
        }
    };
    check!(Stage::Sph, view.v.iter().all(|v| v.is_finite()));
    times.sph = clock.lap();
    if !solver.converged {
        return StepReport {
            solver,
            heat,
            topology: topology_change,
            solid_saved,
            times,
            rejected: true,
            ..Default::default()
        };
    }
    if sph_moves {
        sph::boundary_forces(&view, params, pairs, body_force);
    } else {
        body_force.fill(Vec3::ZERO);
    }
    times.sph += clock.lap();
    // 6. Shape matching from the same start state gives v_SM and x_SM; in
    // coupled mode under the liquid's pressure force as well.
    let sm = &mut ws.shape_matching;
    if has_solid {
        // Without liquid (stage 5 skipped) there is no force from it: the
        // sub-steps run as in blend mode, which is the same then.
        let liquid = if coupled && sph_moves {
            sph::solid_forces(
                &view,
                params,
                pairs,
                &ws.sph.xsph_reaction,
                &mut ws.liquid_force,
            );
            Some(&ws.liquid_force[..])
        } else {
            None
        };
        // In sub-steps of at most `solid_substep`, each followed by the
        // solid's contacts, so that a resting solid has a static equilibrium.
        let sub = shape_matching::SubSteps::of(params, dt);
        // Rigid pieces answer each contact pass as rigid bodies.
        let rigid = params.has_rigid();
        let passes = if rigid { RIGID_CONTACT_PASSES } else { 1 };
        shape_matching::begin(&p.x, &ws.v_start, solid, liquid.is_some(), sm);
        for _ in 0..sub.count {
            shape_matching::substep(p, solid, params, liquid, sub, sm);
            for _ in 0..passes {
                if rigid {
                    sm.before_contacts();
                }
                let around = contact::Around {
                    boundary,
                    solid,
                    neighbours: &ws.fluid,
                };
                contact::resolve(
                    contact::Input::of(p),
                    params,
                    around,
                    &mut sm.x,
                    &mut sm.v,
                    &mut ws.contact,
                );
                if rigid {
                    shape_matching::rigid_contacts(p, solid, params, sm);
                }
            }
        }
        times.shape_matching = clock.lap();
        check!(
            Stage::ShapeMatching,
            sm.x.iter().chain(&sm.v).all(|x| x.is_finite())
        );
    }
    // 7. Blend the two motions and integrate, guard the container; then the
    // solid's contacts.
    let clamped = integrate::advance_positions(
        &mut p.x,
        &mut p.v,
        &p.beta,
        params,
        has_solid.then_some((&sm.x[..], &sm.v[..])),
        dt,
    );
    check!(Stage::Integrate, all_finite(p));
    let contacts = if has_solid {
        let (input, x, v) = contact::Input::split(p);
        let around = contact::Around {
            boundary,
            solid,
            neighbours: &ws.fluid,
        };
        contact::resolve(input, params, around, x, v, &mut ws.contact)
    } else {
        0
    };
    times.integrate = clock.lap();
    check!(Stage::Contacts, all_finite(p));
    StepReport {
        solver,
        heat,
        clamped,
        contacts,
        times,
        topology: topology_change,
        solid_saved,
        rejected: false,
        non_finite: false,
        non_finite_stage: None,
    }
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
