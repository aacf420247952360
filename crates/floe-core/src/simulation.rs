//! [`Simulation`]: the engine's entry point. It owns the state, runs steps
//! and frames, and measures what the outputs report.

use crate::boundary::Boundary;
use crate::controls::Controls;
use crate::heat::HeatKernel;
use crate::kernel::CubicSpline;
use crate::params::Params;
use crate::particles::{Particles, Phase};
use crate::reduce;
use crate::refusal::SetupError;
use crate::solid::Solid;
use crate::step::{self, StepReport, Workspace};
use crate::tetra::Tet;
use crate::timestep::{self, Limit};
use glam::Vec3;
use std::borrow::Cow;

/// A running simulation: particles, static boundaries, parameters, scratch.
/// Made by [`crate::Setup::build`]; its state is read through its methods
/// ([`Simulation::particles`] and the rest) and changed only by stepping,
/// [`Simulation::set_controls`] and [`Simulation::restore`], so that the
/// particles, the solid and the solver's scratch always agree.
pub struct Simulation {
    pub(crate) particles: Particles,
    /// Tets and clusters of the solid particles (empty without a solid).
    pub(crate) solid: Solid,
    pub(crate) boundary: Boundary,
    /// `index_by_id[id]` is the index of the particle with that id.
    index_by_id: Vec<u32>,
    /// Measure the stages' wall times ([`Simulation::set_timing`]).
    timed: bool,
    /// Densities for the positions `advance` leaves
    /// ([`Simulation::set_refresh_density`]).
    refresh: bool,
    /// Fixed at construction but for the controls ([`Simulation::params`],
    /// [`Simulation::set_controls`]).
    pub(crate) params: Params,
    kernel: CubicSpline,
    /// The conduction kernel.
    heat_kernel: HeatKernel,
    ws: Workspace,
    /// Force (N) of the liquid on each boundary body in the last step.
    body_force: Vec<Vec3>,
    /// Thermal-only mode: `ws` holds the neighbour lists and densities of
    /// the positions, which do not change.
    lists_current: bool,
    time: f64,
    steps: u64,
    /// Impulse (N·s) of the liquid on each body over the last `advance`.
    impulse: Vec<Vec3>,
    advanced: f64,
    /// Heat gained from the air since the start (J).
    air_energy_j: f64,
    /// Heat gained from held-temperature walls and obstacles since the start (J).
    wall_energy_j: f64,
    /// The particles before the step in progress, to take it again.
    snapshot: Particles,
    /// The solid before the step in progress changed it (when its stage 4
    /// did: `StepReport::solid_saved`), to take it again.
    solid_snapshot: Solid,
    /// Length and start-of-step density error of the last accepted step.
    last_step: Option<(f32, f32)>,
}

/// Damping rate (1/s) of [`Simulation::settle`]: slow enough that the
/// upper layers of a column can rearrange (at 36/s they still crept after
/// 10 s), fast enough to take the energy out within seconds. Measured
/// after a settle: a 20-layer column then moved at 0.1–0.2 mm/s for 6 s
/// (8 s of settling; 5 s: up to 1.9 mm/s); a 40-layer one at 0.0–0.1 mm/s
/// (15 s; 8 s left it to rearrange further, 3.8 mm/s within 1 s). Rate
/// 0.5/s left 0.8 mm/s, 2/s 0.1–0.7 mm/s, both after 8 s at 40 layers.
/// Moving the particles off the lattice by 5% of a spacing first, so as to
/// break its symmetry, made it worse: liquid along the walls then slid
/// down in rolls at up to 8 cm/s in one of five random draws.
pub const SETTLE_DAMPING: f32 = 1.0;

/// Why a run cannot go on: what [`Simulation::advance`] returns instead of a
/// frame when the scene cannot be run stably. Its message names what to
/// change.
#[derive(Clone, Debug, PartialEq)]
pub struct Unstable {
    /// Simulated time (s) the simulation stopped at. For a time step or a
    /// density solve the state is that of this time, consistent, never
    /// half-stepped; non-finite values are found after the step that made
    /// them, whose start the state is back at (DFSPH; WCSPH keeps no copy of
    /// the step's start, so its state is the non-finite one).
    pub time: f64,
    /// What went wrong.
    pub reason: UnstableReason,
}

/// The reasons of [`Unstable`].
#[derive(Clone, Debug, PartialEq)]
pub enum UnstableReason {
    /// The time-step bound fell below `dt_min`.
    TimeStep {
        /// The bound (s).
        needed: f32,
        /// `Params::dt_min` (s).
        dt_min: f32,
        /// What set the bound.
        limit: Limit,
    },
    /// The density solve did not reach its tolerance even with steps
    /// shortened to `dt_min`.
    DensitySolve {
        /// Iterations of the last attempt.
        iterations: u32,
        /// Its mean density error at the end (fraction).
        error: f32,
        /// The tolerance it was to reach (fraction).
        tolerance: f32,
    },
    /// Positions, velocities or enthalpies stopped being finite numbers;
    /// `stage` is the stage of the step that first made one, when it could
    /// be found (DFSPH keeps the step's start to take it again).
    NonFinite {
        /// The stage, when it could be found.
        stage: Option<step::Stage>,
    },
    /// The container guard stopped more than [`ESCAPING`] of the particles
    /// in one step: the flow outruns its time step, and would leave the
    /// container but for the guard.
    Escaping {
        /// Particles stopped in that step.
        clamped: u32,
        /// Particles of the simulation.
        particles: usize,
    },
}

/// The share of the particles the container guard may stop in one step
/// before the run is stopped as unstable (at least [`ESCAPING_MIN`]). A
/// healthy run stops none (the validation tests require it); a splash at a
/// coarse resolution may stop a few.
pub const ESCAPING: f64 = 0.01;
/// The fewest particles stopped in one step that count as escaping.
pub const ESCAPING_MIN: u32 = 8;

impl std::fmt::Display for Unstable {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        let t = self.time;
        match &self.reason {
            UnstableReason::TimeStep { needed, dt_min, limit } => {
                let what = match limit {
                    Limit::Cfl | Limit::Gravity => "the flow is too fast for the particle spacing: lower gravity or the initial velocities, or raise particle_radius",
                    Limit::SoundSpeed => "WCSPH's speed of sound is too high: lower speed_of_sound or use solver = \"dfsph\"",
                    Limit::Viscosity => "the viscosity is too high for the particle spacing: lower the materials' viscosity or raise particle_radius",
                    Limit::Capillary => "the surface tension is too high for the particle spacing: lower the materials' surface_tension or raise particle_radius",
                    Limit::Heat => "heat conduction is too fast for the particle spacing: lower [thermal] time_scale or the conductivities",
                    Limit::Max => "dt_max is below dt_min",
                };
                write!(f, "the simulation cannot go on at t = {t:.4} s: it needs time steps of {needed:.2e} s, below dt_min = {dt_min:.1e} s; {what} (or lower dt_min)")
            }
            UnstableReason::DensitySolve { iterations, error, tolerance } => write!(
                f,
                "the simulation cannot go on at t = {t:.4} s: the density solve stopped at {error:.2e} mean compression after {iterations} iterations (tolerance {tolerance:.1e}) even at dt_min; raise max_iterations or density_tolerance, or lower the speeds in the scene"
            ),
            UnstableReason::NonFinite { stage: Some(stage) } => {
                let (name, fix) = stage.describe();
                write!(
                    f,
                    "the simulation became unstable at t = {t:.4} s: the {name} stage made positions, velocities or temperatures non-finite; {fix}"
                )
            }
            UnstableReason::Escaping { clamped, particles } => write!(
                f,
                "the simulation became unstable at t = {t:.4} s: {clamped} of {particles} particles would have left the container in one step (the guard stopped them); lower cfl or dt_max, raise speed_of_sound with WCSPH, or raise particle_radius"
            ),
            UnstableReason::NonFinite { stage: None } => write!(
                f,
                "the simulation became unstable at t = {t:.4} s (non-finite positions, velocities or temperatures): lower cfl or dt_max, or raise particle_radius"
            ),
        }
    }
}

impl std::error::Error for Unstable {}

/// What one call of [`Simulation::advance`] did.
#[derive(Clone, Copy, Debug, Default)]
pub struct FrameReport {
    /// Steps taken (those taken again shorter counted once).
    pub steps: u32,
    /// Summed over the steps; divide by `steps` for means.
    pub pressure_iterations: u64,
    /// Iterations of the divergence solve, summed over the steps.
    pub divergence_iterations: u64,
    /// Particles the container guard stopped, summed over the steps (0
    /// in a healthy run).
    pub clamped: u64,
    /// Solid particle contacts resolved, summed over the steps.
    pub contacts: u64,
    /// Liquid particles held on a face by the walls' contacts (drops and
    /// films under rest density), summed over the steps.
    pub films: u64,
    /// Wall time of each stage (s), summed over every step taken, those
    /// taken again shorter included.
    pub times: step::StageTimes,
    /// Particles that melted.
    pub melted: u64,
    /// Particles that froze.
    pub frozen: u64,
    /// Shortest step taken (s; 0 when none was).
    pub min_dt: f32,
    /// Longest step taken (s).
    pub max_dt: f32,
    /// Steps rejected because their density solve did not converge, and
    /// taken again shorter.
    pub retried: u64,
}

/// The solid's structure: `tets`, `clusters`, `mean_cluster_size` and
/// `solid_pieces` (connected components) of the stats.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SolidStats {
    /// Tetrahedra.
    pub tets: usize,
    /// Shape-matching clusters.
    pub clusters: usize,
    /// Mean particles per cluster.
    pub mean_cluster_size: f64,
    /// Connected pieces of the solid.
    pub pieces: usize,
}

/// Measurements of the current state, for stats and tests.
#[derive(Clone, Copy, Debug, Default)]
pub struct Measures {
    /// Particles in all.
    pub particles: usize,
    /// Liquid particles.
    pub liquid: usize,
    /// Solid particles.
    pub solid: usize,
    /// m/s.
    pub max_speed: f32,
    /// J, `Σ ½ m v²`.
    pub kinetic_energy: f64,
    /// Mean over liquid particles of the compression `max(ρ/ρ₀ − 1, 0)`.
    pub mean_density_error: f64,
    /// Largest compression of a liquid particle.
    pub max_density_error: f32,
    /// J, `Σ m h` with `h` measured from the solid at absolute zero.
    pub total_energy_j: f64,
    /// °C, mean over particles.
    pub mean_temperature: f64,
}

/// The part of a simulation that changes as it runs, for a checkpoint:
/// particles, the solid's whole dynamic structure, the controls in effect,
/// the clock and the energy ledgers. What the scene fixes (the rest of the
/// parameters, boundary, kernel) is not in it: a resumed run builds those
/// from its scene again. [`Simulation::state`] lends the big parts for
/// writing; what a checkpoint reads back owns them.
/// Opaque: saved with serde (any format) and handed back to
/// [`Simulation::restore`].
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct State<'a> {
    particles: Cow<'a, Particles>,
    solid: Cow<'a, Solid>,
    controls: Controls,
    time: f64,
    steps: u64,
    air_energy_j: f64,
    wall_energy_j: f64,
    last_step: Option<(f32, f32)>,
}

/// Why [`Simulation::restore`] refused a state: it was saved from another
/// scene (or a changed one).
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum RestoreError {
    /// It holds `saved` particles where this simulation has `expected`.
    Particles {
        /// Particles in the state.
        saved: usize,
        /// Particles of this simulation.
        expected: usize,
    },
    /// A particle of material `material` where this simulation has
    /// `materials`.
    Material {
        /// The material index found.
        material: u16,
        /// Materials of this simulation.
        materials: usize,
    },
    /// Its particles' ids are not `0..n`, each once.
    Ids,
    /// Its solid refers to particles it does not have.
    Solid,
    /// Its controls do not fit this simulation.
    Controls(SetupError),
}

impl std::fmt::Display for RestoreError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Particles { saved, expected } => write!(
                f,
                "it holds {saved} particles where the scene makes {expected}"
            ),
            Self::Material {
                material,
                materials,
            } => write!(
                f,
                "a particle of material {material} where the scene has {materials}"
            ),
            Self::Ids => f.write_str("its particle ids are not 0..n, each once"),
            Self::Solid => f.write_str("its solid does not fit its particles"),
            Self::Controls(e) => write!(f, "its controls do not fit the scene: {e}"),
        }
    }
}

impl std::error::Error for RestoreError {}

impl Simulation {
    /// The parameters: fixed at construction, but for what the controls
    /// change ([`Simulation::set_controls`]).
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The parameters, writable without the controls' checks: for tests
    /// that need a parameter the checks refuse (a NaN behind their back).
    /// Changing a fixed one (the radius, the solver) leaves the kernels,
    /// grid and solid built for the old one.
    #[cfg_attr(not(feature = "bench"), allow(dead_code))]
    pub(crate) fn params_unchecked(&mut self) -> &mut Params {
        &mut self.params
    }

    /// The controls in effect ([`Controls`]).
    pub fn controls(&self) -> Controls {
        Controls::of(&self.params)
    }

    /// Change what may change during a run, from the next step on; refused
    /// (and nothing changed) when [`Controls::check`] refuses it.
    pub fn set_controls(&mut self, controls: Controls) -> Result<(), SetupError> {
        controls.check(&self.params, &self.boundary.bodies, &self.heat_kernel)?;
        controls.apply_to(&mut self.params);
        Ok(())
    }

    /// The state a checkpoint saves.
    pub fn state(&self) -> State<'_> {
        State {
            particles: Cow::Borrowed(&self.particles),
            solid: Cow::Borrowed(&self.solid),
            controls: self.controls(),
            time: self.time,
            steps: self.steps,
            air_energy_j: self.air_energy_j,
            wall_energy_j: self.wall_energy_j,
            last_step: self.last_step,
        }
    }

    /// Continue from `state`, saved from a simulation of the same scene:
    /// the run goes on exactly as the saved one would have (the next
    /// steps' neighbours and densities are found again from the positions,
    /// which gives the same values). Refused, unchanged, when the state
    /// does not fit this simulation's particles and materials.
    pub fn restore(&mut self, state: State) -> Result<(), RestoreError> {
        let (n, expected) = (state.particles.len(), self.particles.len());
        if n != expected {
            return Err(RestoreError::Particles { saved: n, expected });
        }
        let materials = self.params.materials.len();
        if let Some(&material) = state
            .particles
            .material
            .iter()
            .find(|&&m| m as usize >= materials)
        {
            return Err(RestoreError::Material {
                material,
                materials,
            });
        }
        let mut ids: Vec<bool> = vec![false; n];
        for &id in &state.particles.id {
            match ids.get_mut(id as usize) {
                Some(seen) if !*seen => *seen = true,
                _ => return Err(RestoreError::Ids),
            }
        }
        if !state.solid.fits(n) {
            return Err(RestoreError::Solid);
        }
        state
            .controls
            .check(&self.params, &self.boundary.bodies, &self.heat_kernel)
            .map_err(RestoreError::Controls)?;
        state.controls.apply_to(&mut self.params);
        self.particles = state.particles.into_owned();
        self.solid = state.solid.into_owned();
        self.time = state.time;
        self.steps = state.steps;
        self.air_energy_j = state.air_energy_j;
        self.wall_energy_j = state.wall_energy_j;
        self.last_step = state.last_step;
        self.lists_current = false;
        self.impulse.fill(Vec3::ZERO);
        self.reindex();
        Ok(())
    }

    /// Measure the wall time of each stage of every step, for
    /// [`FrameReport::times`] (off by default: then the step reads no
    /// clock, and the times are zero). Without the `timing` feature there
    /// is no clock and the times stay zero.
    pub fn set_timing(&mut self, on: bool) {
        self.timed = on;
    }

    /// Whether [`Simulation::advance`] ends with a neighbour search and a
    /// density pass for the positions it leaves (on by default), so that
    /// `particles().density` (and pressure's inputs) belong to
    /// `particles().x` when a frame is written. Off, the densities are
    /// those the last step started from, and a program that reads only
    /// positions (a game calling `advance` once per frame) saves that pass,
    /// about a tenth of a step; the motion is the same either way (a
    /// test), since every step computes its own densities first.
    pub fn set_refresh_density(&mut self, on: bool) {
        self.refresh = on;
    }

    /// The particles: positions, velocities, temperatures, phases and the
    /// rest, one array each, by index. Indices change when the particles
    /// are reordered (every `Params::reorder_interval` steps); `id` does
    /// not ([`Simulation::index_of`]).
    pub fn particles(&self) -> &Particles {
        &self.particles
    }

    /// The index of the particle with stable id `id` (ids run from 0 to
    /// the number of particles).
    pub fn index_of(&self, id: u32) -> Option<usize> {
        self.index_by_id.get(id as usize).map(|&i| i as usize)
    }

    /// `index_by_id` again from the particles' ids.
    fn reindex(&mut self) {
        self.index_by_id.clear();
        self.index_by_id.resize(self.particles.len(), 0);
        for (i, &id) in self.particles.id.iter().enumerate() {
            self.index_by_id[id as usize] = i as u32;
        }
    }

    /// Boundary particles of the container and obstacles.
    pub fn boundary_particles(&self) -> usize {
        self.boundary.len()
    }

    /// The boundary bodies (container faces, obstacles), in the order of
    /// [`Simulation::body_forces`] and `Params::body_temperature`.
    pub fn bodies(&self) -> &[crate::BodyKind] {
        &self.boundary.bodies
    }

    /// For each particle (by index), the solid piece it belongs to (a
    /// label shared by the particles of one piece), or −1 for a particle
    /// in no tet. Written into `out`.
    pub fn piece_labels(&self, out: &mut Vec<i32>) {
        self.solid.piece_labels(self.particles.len(), out);
    }

    /// Set up a simulation; computes the initial densities.
    pub(crate) fn new(
        params: Params,
        particles: Particles,
        boundary: Boundary,
        grid_min: Vec3,
        grid_max: Vec3,
    ) -> Self {
        let kernel = CubicSpline::new(params.support());
        let ws = Workspace::new(grid_min, grid_max, params.support());
        let heat_kernel = HeatKernel::new(params.support(), params.spacing());
        let bodies = boundary.bodies.len();
        let mut sim = Self {
            particles,
            index_by_id: Vec::new(),
            timed: false,
            refresh: true,
            solid: Solid::default(),
            boundary,
            params,
            kernel,
            heat_kernel,
            ws,
            lists_current: false,
            body_force: vec![Vec3::ZERO; bodies],
            time: 0.0,
            steps: 0,
            impulse: vec![Vec3::ZERO; bodies],
            advanced: 0.0,
            air_energy_j: 0.0,
            wall_energy_j: 0.0,
            snapshot: Particles::default(),
            solid_snapshot: Solid::default(),
            last_step: None,
        };
        sim.reindex();
        sim.refresh_density();
        sim
    }

    /// Make the solid of `tets` (four particle indices each, positively
    /// oriented) and grow its clusters by each material's rules. Solid
    /// particles in no tet move on their own.
    pub(crate) fn set_tets(&mut self, tets: Vec<Tet>) {
        self.solid = Solid::new((&self.particles).into(), tets, &self.params.materials);
    }

    /// Solid structure counts for the stats.
    pub fn solid_stats(&self) -> SolidStats {
        SolidStats {
            tets: self.solid.tet_count(),
            clusters: self.solid.cluster_count(),
            mean_cluster_size: self.solid.mean_cluster_size(),
            pieces: self.solid.pieces(self.particles.len()),
        }
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The kernel in use.
    #[cfg_attr(not(feature = "bench"), allow(dead_code))]
    pub(crate) fn kernel(&self) -> &CubicSpline {
        &self.kernel
    }

    /// One step of length `dt` (s), every `reorder_interval` steps after
    /// reordering the particles. A step whose density solve runs out of
    /// iterations above twice its tolerance (and above the compression it
    /// started with) is undone: the state (particles and solid, bit for
    /// bit) is as before and the report says `rejected` (the frame loop,
    /// [`Simulation::advance`], then takes it shorter).
    pub(crate) fn step(&mut self, dt: f32) -> StepReport {
        let interval = self.params.reorder_interval as u64;
        if self.params.motion && interval > 0 && self.steps.is_multiple_of(interval) {
            step::reorder(&mut self.particles, &mut self.solid, &mut self.ws);
            self.reindex();
        }
        let params = &self.params;
        // Only a density solve can reject a step; snapshot for it (the
        // solid when stage 4 changes it).
        let can_reject = params.motion && params.solver.density_tolerance().is_some();
        if can_reject {
            self.snapshot.copy_from(&self.particles);
        }
        let mut r = self.step_once(dt, false, can_reject);
        if !r.rejected && !step::all_finite(&self.particles) {
            r.non_finite = true;
            // Find the stage: the step again from its start, checked after
            // every stage; then back to the start, which is finite.
            if can_reject {
                self.undo(r.solid_saved);
                let again = self.step_once(dt, true, true);
                r.non_finite_stage = again.non_finite_stage;
                self.undo(again.solid_saved);
            }
            return r;
        }
        if r.rejected {
            self.undo(r.solid_saved);
            return r;
        }
        self.steps += 1;
        self.time += dt as f64;
        self.air_energy_j += r.heat.air_energy_j;
        self.wall_energy_j += r.heat.wall_energy_j;
        r
    }

    /// Back to the start of the step: the particles from their snapshot,
    /// the solid from its own when the step saved it.
    fn undo(&mut self, solid_saved: bool) {
        self.particles.copy_from(&self.snapshot);
        if solid_saved {
            self.solid.copy_from(&self.solid_snapshot);
        }
    }

    /// [`step::step`] on this simulation's state (keeping the solid's
    /// start for [`Simulation::undo`] when `undoable`).
    fn step_once(&mut self, dt: f32, checked: bool, undoable: bool) -> StepReport {
        // In thermal-only mode nothing moves: the lists and densities the
        // first step found stay valid.
        let mode = step::Mode {
            find_neighbours: self.params.motion || !self.lists_current,
            checked,
            timed: self.timed,
        };
        let fixed = step::Fixed {
            boundary: &self.boundary,
            params: &self.params,
            kernel: &self.kernel,
            heat_kernel: &self.heat_kernel,
        };
        let r = step::step(
            &mut self.particles,
            &mut self.solid,
            fixed,
            &mut self.ws,
            &mut self.body_force,
            dt,
            mode,
            undoable.then_some(&mut self.solid_snapshot),
        );
        self.lists_current = !self.params.motion;
        r
    }

    /// Advance by `duration` (s) in equal sub-steps no longer than the stable
    /// time step (`timestep.rs`), ending exactly `duration` later; then
    /// (unless switched off: [`Simulation::set_refresh_density`]) refresh
    /// densities so that the state is consistent for output. A step
    /// whose density solve does not converge is taken again at half the
    /// length (and the steps after it grow back by half each). Fails
    /// ([`Unstable`]) when the step would have to fall below `dt_min`, the
    /// density solve fails even at `dt_min`, a value is not finite, or the
    /// container guard stops more than [`ESCAPING`] of the particles in one
    /// step.
    pub fn advance(&mut self, duration: f64) -> Result<FrameReport, Unstable> {
        let end = self.time + duration;
        let mut report = FrameReport {
            min_dt: f32::INFINITY,
            ..Default::default()
        };
        self.impulse.fill(Vec3::ZERO);
        self.advanced = duration;
        let dt_min = self.params.dt_min;
        let tolerance = self.params.solver.density_tolerance();
        let mut cap = f64::INFINITY;
        let mut last: Option<(f32, f32)> = self.last_step;
        let result = loop {
            let remaining = end - self.time;
            if remaining <= 1e-12 * end.abs().max(1.0) {
                break Ok(());
            }
            // A remainder shorter than the shortest step is rounding, not
            // time to simulate: a step that short would ask for a stiffness
            // `∝ 1/Δt²` that the next step's warm start carries over.
            if remaining < 0.5 * dt_min as f64 {
                self.time = end;
                break Ok(());
            }
            let (stable, limit) =
                timestep::stable_dt(&self.particles, &self.params, &self.heat_kernel);
            if stable < dt_min && (stable as f64) < remaining {
                break Err(UnstableReason::TimeStep {
                    needed: stable,
                    dt_min,
                    limit,
                });
            }
            // The density solve's own convergence: when the last step left
            // more than twice the compression the solve stops at (its
            // prediction is linear in Δt, the error of that grows as Δt²),
            // shorten the next step to match.
            let mut stable = stable as f64;
            if let (Some(tolerance), Some((dt_last, err))) = (tolerance, last) {
                let allowed = 2.0 * tolerance;
                if err > allowed {
                    let shrink = (allowed / err).sqrt().max(0.25);
                    stable = stable.min((dt_last * shrink).max(dt_min) as f64);
                }
            }
            let n = (remaining / stable.min(cap)).ceil().max(1.0);
            let dt = (remaining / n) as f32;
            let r = self.step(dt);
            report.times.add(&r.times);
            if r.non_finite {
                break Err(UnstableReason::NonFinite {
                    stage: r.non_finite_stage,
                });
            }
            let escaping = ((ESCAPING * self.particles.len() as f64) as u32).max(ESCAPING_MIN);
            if r.clamped > escaping {
                break Err(UnstableReason::Escaping {
                    clamped: r.clamped,
                    particles: self.particles.len(),
                });
            }
            if r.rejected {
                report.retried += 1;
                if dt <= dt_min {
                    break Err(UnstableReason::DensitySolve {
                        iterations: r.solver.pressure_iterations,
                        error: r.solver.predicted_density_error,
                        tolerance: tolerance.unwrap_or(0.0),
                    });
                }
                cap = (0.5 * dt as f64).max(dt_min as f64);
                continue;
            }
            cap *= 1.5;
            last = Some((dt, r.solver.start_density_error));
            for (acc, f) in self.impulse.iter_mut().zip(&self.body_force) {
                *acc += *f * dt;
            }
            if n == 1.0 {
                self.time = end;
            }
            report.steps += 1;
            report.pressure_iterations += r.solver.pressure_iterations as u64;
            report.divergence_iterations += r.solver.divergence_iterations as u64;
            report.clamped += r.clamped as u64;
            report.contacts += r.contacts as u64;
            report.films += r.films as u64;
            report.melted += r.heat.melted as u64;
            report.frozen += r.heat.frozen as u64;
            report.min_dt = report.min_dt.min(dt);
            report.max_dt = report.max_dt.max(dt);
        };
        if report.steps == 0 {
            report.min_dt = 0.0;
        }
        self.last_step = last;
        if self.refresh {
            self.refresh_density();
        }
        // (Every step checked its own values: `Simulation::step`.)
        result.map(|()| report).map_err(|reason| Unstable {
            time: self.time,
            reason,
        })
    }

    /// Let liquid come to rest before the run starts: `duration` seconds
    /// (s) of motion with the velocities damped at `SETTLE_DAMPING` (1/s),
    /// heat and phases held, after which the clock, the step count and the
    /// energy ledgers start again from zero and the velocities are the
    /// initial ones again; positions and the solver's stiffness (the
    /// pressure the liquid settled to) are kept. Particles with
    /// `settles[i]` false (solids, liquid that is not to settle) are held
    /// where they are meanwhile. Nothing holds the settling liquid but the
    /// container and what is held: a block with a free side flows out of
    /// it ([`Setup::build`](crate::Setup::build) refuses a settling block
    /// with a free side).
    ///
    /// Why: a block sampled on the lattice is not at rest under gravity.
    /// Its top layer, which no density constraint holds, slides into the
    /// hollows of the layer below, and the layers under it follow over
    /// seconds; undamped, the energy that frees keeps a resting column
    /// moving at cm/s (DECISIONS.md, "Why a column does not rest").
    /// Call before the first step. `progress` hears the settled time (s)
    /// after every few steps.
    pub fn settle(
        &mut self,
        duration: f64,
        settles: &[bool],
        progress: &mut dyn FnMut(f64),
    ) -> Result<(), Unstable> {
        assert_eq!(
            settles.len(),
            self.particles.len(),
            "one entry per particle"
        );
        assert!(self.steps == 0, "settle before the first step");
        // Nothing moves in thermal-only mode: there is nothing to settle.
        if duration <= 0.0 || !self.params.motion {
            return Ok(());
        }
        let p = &mut self.particles;
        let v0 = std::mem::take(&mut p.v);
        let pinned = p.pinned.clone();
        let heat = (
            p.enthalpy.clone(),
            p.temperature.clone(),
            p.latent_fraction.clone(),
            p.phase.clone(),
        );
        p.v = vec![Vec3::ZERO; v0.len()];
        for (pin, &free) in p.pinned.iter_mut().zip(settles) {
            *pin |= !free;
        }
        // No reordering: `settles` and the saved state stay aligned.
        let interval = std::mem::replace(&mut self.params.reorder_interval, 0);
        // Equal chunks of about four longest steps (a sliver of a chunk at
        // the end would be a step so short that its stiffness, `∝ 1/Δt²`,
        // would blow up the next one).
        let chunks = (duration / (4.0 * self.params.dt_max as f64))
            .ceil()
            .max(1.0);
        let len = duration / chunks;
        let mut result = Ok(());
        for chunk in 0..chunks as u64 {
            if let Err(e) = self.advance(len) {
                result = Err(e);
                break;
            }
            progress((chunk + 1) as f64 * len);
            let p = &mut self.particles;
            p.enthalpy.copy_from_slice(&heat.0);
            p.temperature.copy_from_slice(&heat.1);
            p.latent_fraction.copy_from_slice(&heat.2);
            p.phase.copy_from_slice(&heat.3);
            let damp = (-SETTLE_DAMPING * len as f32).exp();
            for (v, &free) in p.v.iter_mut().zip(settles) {
                *v = if free { *v * damp } else { Vec3::ZERO };
            }
        }
        let p = &mut self.particles;
        p.v = v0;
        p.pinned = pinned;
        self.params.reorder_interval = interval;
        self.time = 0.0;
        self.steps = 0;
        self.impulse.fill(Vec3::ZERO);
        self.air_energy_j = 0.0;
        self.wall_energy_j = 0.0;
        self.last_step = None;
        self.refresh_density();
        result
    }

    /// Recompute neighbours and densities for the current positions (no
    /// reordering), so `particles.density` matches `particles.x`.
    pub(crate) fn refresh_density(&mut self) {
        step::find_neighbors(&self.particles, &self.boundary, &self.kernel, &mut self.ws);
        step::compute_density(
            &mut self.particles,
            &self.params,
            &self.boundary,
            &self.kernel,
            &mut self.ws,
        );
    }

    /// Heat the particles gained from the air since the start (J; negative
    /// when they lost heat): the air's entry in the energy ledger.
    pub fn air_energy_j(&self) -> f64 {
        self.air_energy_j
    }

    /// Heat the particles gained from held-temperature walls and obstacles
    /// since the start (J; negative when they lost heat).
    pub fn wall_energy_j(&self) -> f64 {
        self.wall_energy_j
    }

    /// The phase changes of the last step as (particle index, change), in
    /// index order.
    pub fn last_phase_changes(&self) -> &[(u32, crate::enthalpy::PhaseChange)] {
        &self.ws.heat.events
    }

    /// The kernel of the heat stage (exposed-area calibration included).
    #[cfg_attr(not(feature = "bench"), allow(dead_code))]
    pub(crate) fn heat_kernel(&self) -> &crate::heat::HeatKernel {
        &self.heat_kernel
    }

    /// Force (N) the liquid exerted on each boundary body in the last step,
    /// indexed like [`Simulation::bodies`].
    pub fn body_forces(&self) -> &[Vec3] {
        &self.body_force
    }

    /// Mean force (N) of the liquid on each body over the last
    /// [`Simulation::advance`], indexed like [`Simulation::bodies`].
    pub fn mean_body_forces(&self) -> Vec<Vec3> {
        let t = self.advanced.max(1e-30) as f32;
        self.impulse.iter().map(|i| *i / t).collect()
    }

    /// Counts, speeds, energy and density errors of the current state.
    pub fn measure(&mut self) -> Measures {
        let p = &self.particles;
        let n = p.len();
        let ratio = &self.ws.ratio;
        let partials = &mut self.ws.sph.solver.partials;
        let liquid = p.phase.iter().filter(|&&ph| ph == Phase::Liquid).count();
        let is_liquid = |i: usize| p.phase[i] == Phase::Liquid;
        let compression = |i: usize| {
            if is_liquid(i) {
                (ratio[i] - 1.0).max(0.0)
            } else {
                0.0
            }
        };
        let sum_err = reduce::sum(n, partials, |i| compression(i) as f64);
        let kinetic_energy = reduce::sum(n, partials, |i| {
            0.5 * p.mass[i] as f64 * p.v[i].length_squared() as f64
        });
        let total_energy_j = reduce::sum(n, partials, |i| p.mass[i] as f64 * p.enthalpy[i]);
        let sum_t = reduce::sum(n, partials, |i| p.temperature[i]);
        Measures {
            total_energy_j,
            mean_temperature: if n > 0 { sum_t / n as f64 } else { 0.0 },
            particles: n,
            liquid,
            solid: n - liquid,
            max_speed: reduce::max(n, |i| p.v[i].length()),
            kinetic_energy,
            mean_density_error: if liquid > 0 {
                sum_err / liquid as f64
            } else {
                0.0
            },
            max_density_error: reduce::max(n, compression),
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::boundary::Boundary;
    use crate::kernel::CubicSpline;
    use crate::sampling::Lattice;
    use crate::*;

    /// Timing is off by default (every stage time zero) and changes
    /// nothing but the times.
    #[test]
    fn timing_is_asked_for_and_changes_nothing_else() {
        let mut quiet = water_and_ice(Params::default().coupling, false);
        let mut timed = water_and_ice(Params::default().coupling, false);
        timed.set_timing(true);
        let (a, b) = (quiet.advance(0.02).unwrap(), timed.advance(0.02).unwrap());
        let total = |t: &StageTimes| t.neighbours + t.density + t.heat + t.sph + t.integrate;
        assert_eq!(total(&a.times), 0.0);
        // Without the `timing` feature there is no clock to read.
        assert_eq!(total(&b.times) > 0.0, cfg!(feature = "timing"));
        assert_eq!(quiet.particles().x, timed.particles().x);
        assert_eq!(quiet.particles().v, timed.particles().v);
    }

    /// Without the density pass at the end of `advance` the motion and
    /// heat are the same bit for bit; only the densities lag a step, until
    /// the pass is asked for again.
    #[test]
    fn the_last_density_pass_changes_only_the_densities() {
        let mut with = water_and_ice(Params::default().coupling, false);
        let mut without = water_and_ice(Params::default().coupling, false);
        without.set_refresh_density(false);
        for _ in 0..3 {
            with.advance(0.01).unwrap();
            without.advance(0.01).unwrap();
            let (a, b) = (with.particles(), without.particles());
            assert_eq!(a.x, b.x);
            assert_eq!(a.v, b.v);
            assert_eq!(a.enthalpy, b.enthalpy);
            assert_ne!(
                a.density, b.density,
                "the densities of the start of the last step"
            );
        }
        without.set_refresh_density(true);
        with.advance(0.01).unwrap();
        without.advance(0.01).unwrap();
        assert_eq!(with.particles().density, without.particles().density);
    }

    /// `index_of` inverts `id` after the reorders of a run (a reorder
    /// every 16 steps) and after a restore.
    #[test]
    fn index_of_follows_the_particles_through_reorders_and_restores() {
        let mut sim = water_and_ice(Params::default().coupling, false);
        let state = owned_state(&sim);
        sim.advance(0.1).unwrap();
        assert!(
            sim.steps() > 16,
            "{} steps: no reorder after the first",
            sim.steps()
        );
        let check = |sim: &Simulation| {
            let p = sim.particles();
            for i in 0..p.len() {
                assert_eq!(sim.index_of(p.id[i]), Some(i));
            }
            assert_eq!(sim.index_of(p.len() as u32), None);
        };
        check(&sim);
        let p = sim.particles();
        assert!(
            (0..p.len()).any(|i| p.id[i] as usize != i),
            "never reordered"
        );
        sim.restore(state).unwrap();
        check(&sim);
        assert_eq!(sim.time(), 0.0);
    }

    /// The simulation's state, owned (what a checkpoint reads back).
    fn owned_state(sim: &Simulation) -> State<'static> {
        let s = sim.state();
        State {
            particles: std::borrow::Cow::Owned(s.particles.into_owned()),
            solid: std::borrow::Cow::Owned(s.solid.into_owned()),
            controls: s.controls,
            time: s.time,
            steps: s.steps,
            air_energy_j: s.air_energy_j,
            wall_energy_j: s.wall_energy_j,
            last_step: s.last_step,
        }
    }

    /// A falling block of water beside a block of ice in warm air, on one
    /// worker thread (the allocation count is per thread).
    fn water_and_ice(coupling: crate::params::Coupling, rigid: bool) -> Simulation {
        let mut params = Params {
            thermal_time_scale: 100.0,
            air_temperature: 25.0,
            coupling,
            ..Params::default()
        };
        params.materials[0].solid.rigid = rigid;
        let water = Material::water().heat.state;
        box_of(
            params,
            |lattice, particles, mass| {
                lattice.box_points(Vec3::new(0.24, 0.1, 0.1), Vec3::new(0.4, 0.26, 0.26), |x| {
                    particles.push(x, Vec3::ZERO, mass, 1000.0, 0, &water, 20.0, Phase::Liquid)
                });
            },
            -5.0,
        )
    }

    /// A closed 0.4 m box of particles of radius 0.02 m (`params` with
    /// those set): a 4³ block of ice at `ice` °C in its corner, joined by
    /// lattice tets, then what `more` adds (on the same lattice, each
    /// particle of mass `mass`).
    fn box_of(
        mut params: Params,
        more: impl FnOnce(&Lattice, &mut Particles, f32),
        ice: f64,
    ) -> Simulation {
        let r = 0.02;
        let (min, max) = (Vec3::ZERO, Vec3::splat(0.4));
        params.particle_radius = r;
        params.container_min = min;
        params.container_max = max;
        let water = Material::water().heat.state;
        let lattice = Lattice::new(min, max, r);
        let mut particles = Particles::default();
        let mass = 1000.0 * (2.0 * r).powi(3);
        let mut keys = Vec::new();
        lattice.box_points(Vec3::ZERO, Vec3::splat(0.16), |x| {
            keys.push(
                ((x - Vec3::splat(r)) / (2.0 * r))
                    .round()
                    .as_i64vec3()
                    .to_array(),
            );
            particles.push(x, Vec3::ZERO, mass, 1000.0, 0, &water, ice, Phase::Solid)
        });
        more(&lattice, &mut particles, mass);
        let kernel = CubicSpline::new(params.support());
        let shape = ContainerShape {
            min,
            max,
            closed_top: true,
        };
        let margin = Vec3::splat(2.0 * params.support());
        let boundary = Boundary::sample(
            &shape,
            &[],
            params.spacing(),
            &kernel,
            min - margin,
            max + margin,
        );
        let mut sim = Simulation::new(params, particles, boundary, min - margin, max + margin);
        sim.set_tets(crate::tetra::lattice_tetrahedra(&keys));
        sim
    }

    /// What a step changes of the state, for bit-for-bit comparisons: the
    /// particles, and the solid without the scratch of its changes.
    fn state_of(sim: &Simulation) -> (String, String) {
        let mut solid = crate::solid::Solid::default();
        solid.copy_from(&sim.solid);
        (format!("{:?}", sim.particles), format!("{solid:?}"))
    }

    /// A 4³ block of ice beside water driven into the floor at 2 m/s, one
    /// pressure iteration a step (so that a 5 ms step is rejected); the ice particle of the block's top corner
    /// nearest the water `about_to_melt` (in 80 °C air), or else the
    /// water particle nearest the ice about to freeze (in −40 °C air), a
    /// millijoule from it (any step, 5 ms or 0.5 ms, takes it across).
    fn about_to_change(about_to_melt: bool) -> (Simulation, usize) {
        let mut params = Params {
            thermal_time_scale: 100.0,
            air_temperature: if about_to_melt { 80.0 } else { -40.0 },
            ..Params::default()
        };
        if let crate::params::PressureSolver::Dfsph(d) = &mut params.solver {
            d.min_iterations = 1;
            d.max_iterations = 1;
        }
        let water = Material::water().heat.state;
        let mut sim = box_of(
            params,
            |lattice, particles, mass| {
                let v = Vec3::new(0.0, -2.0, 0.0);
                lattice.box_points(
                    Vec3::new(0.16, 0.0, 0.0),
                    Vec3::new(0.32, 0.16, 0.16),
                    |x| particles.push(x, v, mass, 1000.0, 0, &water, 1.0, Phase::Liquid),
                );
            },
            -1.0,
        );
        let p = &mut sim.particles;
        let ice = p.phase.iter().take_while(|&&ph| ph == Phase::Solid).count();
        let corner = Vec3::splat(0.16);
        let d = |i: usize| (p.x[i] - corner).length_squared();
        let nearest =
            |range: std::ops::Range<usize>| range.min_by(|&a, &b| d(a).total_cmp(&d(b))).unwrap();
        let i = if about_to_melt {
            nearest(0..ice)
        } else {
            nearest(ice..p.len())
        };
        let millijoule = 1e-3 / p.mass[i] as f64;
        p.enthalpy[i] = if about_to_melt {
            water.band_end() - millijoule
        } else {
            water.band_start() + millijoule
        };
        p.temperature[i] = water.temperature(p.enthalpy[i]);
        p.latent_fraction[i] = water.latent_fraction(p.enthalpy[i]);
        (sim, i)
    }

    /// A step rejected right after a particle melted or froze in it leaves
    /// the solid (and every particle) bit for bit as it was, no liquid
    /// particle in a tet or a cluster; the shorter step taken then gives
    /// what a run that took that step directly has.
    #[test]
    fn a_rejected_step_leaves_no_trace_of_its_melting_or_freezing() {
        for about_to_melt in [true, false] {
            let what = if about_to_melt { "melt" } else { "freeze" };
            let (mut retried, i) = about_to_change(about_to_melt);
            let (mut direct, _) = about_to_change(about_to_melt);
            let id = retried.particles.id[i];
            // The reorder of the first step happens before its snapshot:
            // compare from there.
            let r = retried.step(0.005);
            let before = {
                let mut s = about_to_change(about_to_melt).0;
                step::reorder(&mut s.particles, &mut s.solid, &mut s.ws);
                state_of(&s)
            };
            assert!(r.rejected, "{what}: the 5 ms step must be rejected");
            let changed = r.topology;
            assert!(
                changed.tets_added + changed.tets_dissolved > 0 && r.solid_saved,
                "{what}: the rejected attempt changed the solid ({changed:?})"
            );
            let event = retried
                .last_phase_changes()
                .iter()
                .any(|&(j, _)| retried.particles.id[j as usize] == id);
            assert!(
                event,
                "{what}: the particle changed phase in the rejected attempt"
            );
            assert!(
                state_of(&retried) == before,
                "{what}: the rejected step left a trace"
            );
            let p = &retried.particles;
            for j in 0..p.len() {
                if p.phase[j] == Phase::Liquid {
                    assert!(
                        retried.solid.tets_of(j).is_empty() && retried.solid.owners(j).is_empty(),
                        "{what}: liquid particle {} in the solid",
                        p.id[j]
                    );
                }
            }
            // Both then take a shorter step with iterations enough to
            // converge.
            for sim in [&mut retried, &mut direct] {
                if let crate::params::PressureSolver::Dfsph(d) = &mut sim.params_unchecked().solver
                {
                    d.max_iterations = 100;
                }
            }
            let a = retried.step(0.0005);
            let b = direct.step(0.0005);
            assert!(!a.rejected && !b.rejected, "{what}: 0.5 ms steps converge");
            assert_eq!(a.topology, b.topology, "{what}");
            let (pa, sa) = state_of(&retried);
            let (pb, sb) = state_of(&direct);
            assert!(sa == sb, "{what}: the solids differ after the shorter step");
            assert!(
                pa == pb,
                "{what}: the particles differ after the shorter step"
            );
        }
    }

    /// Once its buffers are sized, a step of the whole pipeline (liquid,
    /// heat, a solid with contacts, reordering) allocates nothing, in
    /// either coupling and with rigid ice.
    #[test]
    fn a_warm_step_allocates_nothing() {
        // On one thread, so that every allocation is counted on this one.
        #[cfg(feature = "rayon")]
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        #[cfg(feature = "rayon")]
        let install = |f: &(dyn Fn() + Sync)| pool.install(f);
        #[cfg(not(feature = "rayon"))]
        let install = |f: &(dyn Fn() + Sync)| f();
        use crate::params::Coupling;
        let cases = [
            (Coupling::Coupled, false),
            (Coupling::Blend, false),
            (Coupling::Coupled, true),
        ];
        install(&|| {
            for (coupling, rigid) in cases {
                let start = crate::counting_alloc::bytes();
                let mut sim = water_and_ice(coupling, rigid);
                assert!(!sim.solid.is_empty());
                for _ in 0..40 {
                    sim.step(0.002);
                }
                let before = crate::counting_alloc::bytes();
                assert!(before > start, "the count sees this thread's allocations");
                for _ in 0..24 {
                    sim.step(0.002);
                }
                let bytes = crate::counting_alloc::bytes() - before;
                assert_eq!(
                    bytes, 0,
                    "24 warm {coupling:?} steps (rigid: {rigid}) allocated {bytes} bytes"
                );
            }
        });
    }
}
