//! [`Simulation`]: the engine's entry point. It owns the state, runs steps
//! and frames, and measures what the outputs report.

use crate::boundary::Boundary;
use crate::kernel::CubicSpline;
use crate::params::Params;
use crate::particles::{Particles, Phase};
use crate::solid::Solid;
use crate::step::{self, StepReport, Workspace};
use crate::tetra::Tet;
use crate::{density, reduce, timestep};
use glam::Vec3;

/// A running simulation: particles, static boundaries, parameters, scratch.
pub struct Simulation {
    pub particles: Particles,
    /// Tets and clusters of the solid particles (empty without a solid).
    pub solid: Solid,
    pub boundary: Boundary,
    pub params: Params,
    kernel: CubicSpline,
    ws: Workspace,
    time: f64,
    steps: u64,
    /// Impulse (N·s) of the liquid on each body over the last `advance`.
    impulse: Vec<Vec3>,
    advanced: f64,
    /// Heat gained from the air since the start (J).
    air_energy_j: f64,
    /// Heat gained from held-temperature walls and obstacles since the start (J).
    wall_energy_j: f64,
}

/// What one call of [`Simulation::advance`] did.
#[derive(Clone, Copy, Debug, Default)]
pub struct FrameReport {
    pub steps: u32,
    /// Summed over the steps; divide by `steps` for means.
    pub pressure_iterations: u64,
    pub divergence_iterations: u64,
    pub clamped: u64,
    /// Solid particle contacts resolved, summed over the steps.
    pub contacts: u64,
    /// Wall time spent in shape matching (s), summed over the steps.
    pub shape_matching_s: f64,
    /// Phase changes (particles that melted / froze).
    pub melted: u64,
    pub frozen: u64,
    pub min_dt: f32,
    pub max_dt: f32,
}

/// The solid's structure: `tets`, `clusters`, `mean_cluster_size` and
/// `solid_pieces` (connected components) of the stats.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SolidStats {
    pub tets: usize,
    pub clusters: usize,
    pub mean_cluster_size: f64,
    pub pieces: usize,
}

/// Measurements of the current state, for stats and tests.
#[derive(Clone, Copy, Debug, Default)]
pub struct Measures {
    pub particles: usize,
    pub liquid: usize,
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

impl Simulation {
    /// Set up a simulation; computes the initial densities.
    pub fn new(
        params: Params,
        particles: Particles,
        boundary: Boundary,
        grid_min: Vec3,
        grid_max: Vec3,
    ) -> Self {
        let kernel = CubicSpline::new(params.support());
        let ws = Workspace::new(
            grid_min,
            grid_max,
            params.support(),
            params.spacing(),
            boundary.bodies.len(),
        );
        let bodies = boundary.bodies.len();
        let mut sim = Self {
            particles,
            solid: Solid::default(),
            boundary,
            params,
            kernel,
            ws,
            time: 0.0,
            steps: 0,
            impulse: vec![Vec3::ZERO; bodies],
            advanced: 0.0,
            air_energy_j: 0.0,
            wall_energy_j: 0.0,
        };
        sim.refresh_density();
        sim
    }

    /// Make the solid of `tets` (four particle indices each, positively
    /// oriented) and grow its clusters by each material's rules. Solid
    /// particles in no tet move on their own.
    pub fn set_tets(&mut self, tets: Vec<Tet>) {
        self.solid = Solid::new(&self.particles, tets, &self.params.solids);
    }

    /// Solid structure counts for the stats.
    pub fn solid_stats(&self) -> SolidStats {
        SolidStats {
            tets: self.solid.tets.len(),
            clusters: self.solid.clusters.len(),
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
    pub fn kernel(&self) -> &CubicSpline {
        &self.kernel
    }

    /// One step of length `dt` (s).
    pub fn step(&mut self, dt: f32) -> StepReport {
        let r = step::step(
            &mut self.particles,
            &mut self.solid,
            &self.boundary,
            &self.params,
            &self.kernel,
            &mut self.ws,
            self.steps,
            dt,
        );
        self.steps += 1;
        self.time += dt as f64;
        self.air_energy_j += r.heat.air_energy_j;
        self.wall_energy_j += r.heat.wall_energy_j;
        r
    }

    /// Advance by `duration` (s) in equal sub-steps no longer than the stable
    /// time step, ending exactly `duration` later; then refresh densities so
    /// that the state is consistent for output.
    pub fn advance(&mut self, duration: f64) -> FrameReport {
        let end = self.time + duration;
        let mut report = FrameReport {
            min_dt: f32::INFINITY,
            ..Default::default()
        };
        self.impulse.fill(Vec3::ZERO);
        self.advanced = duration;
        loop {
            let remaining = end - self.time;
            if remaining <= 1e-12 * end.abs().max(1.0) {
                break;
            }
            let stable =
                timestep::stable_dt(&self.particles, &self.params, &self.ws.heat_kernel) as f64;
            let n = (remaining / stable).ceil().max(1.0);
            let dt = (remaining / n) as f32;
            let r = self.step(dt);
            for (acc, f) in self.impulse.iter_mut().zip(&self.ws.body_force) {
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
            report.shape_matching_s += r.shape_matching_s;
            report.melted += r.heat.melted as u64;
            report.frozen += r.heat.frozen as u64;
            report.min_dt = report.min_dt.min(dt);
            report.max_dt = report.max_dt.max(dt);
        }
        if report.steps == 0 {
            report.min_dt = 0.0;
        }
        self.refresh_density();
        report
    }

    /// Recompute neighbours and densities for the current positions (no
    /// reordering), so `particles.density` matches `particles.x`.
    pub fn refresh_density(&mut self) {
        step::find_neighbors(
            &mut self.particles,
            &mut self.solid,
            &self.boundary,
            &self.kernel,
            &mut self.ws,
            false,
        );
        density::compute(
            &mut self.particles,
            &self.params.materials,
            &self.boundary,
            &self.kernel,
            &self.ws.fluid,
            &self.ws.near_boundary,
            &mut self.ws.ratio,
            &mut self.ws.cache,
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
    pub fn heat_kernel(&self) -> &crate::heat::HeatKernel {
        &self.ws.heat_kernel
    }

    /// Force (N) the liquid exerted on each boundary body in the last step,
    /// indexed like `boundary.bodies`.
    pub fn body_forces(&self) -> &[Vec3] {
        &self.ws.body_force
    }

    /// Mean force (N) of the liquid on each body over the last
    /// [`Simulation::advance`], indexed like `boundary.bodies`.
    pub fn mean_body_forces(&self) -> Vec<Vec3> {
        let t = self.advanced.max(1e-30) as f32;
        self.impulse.iter().map(|i| *i / t).collect()
    }

    /// Counts, speeds, energy and density errors of the current state.
    pub fn measure(&mut self) -> Measures {
        let p = &self.particles;
        let n = p.len();
        let ratio = &self.ws.ratio;
        let partials = &mut self.ws.sph.partials;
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
