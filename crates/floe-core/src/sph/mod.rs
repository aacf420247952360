//! Stage 5 of the step (docs/design.md §2): the liquid's SPH velocity update.
//!
//! [`advance`] runs the chosen pressure solver and the non-pressure forces
//! ([`forces`]) in the order that solver needs, and leaves `v_SPH` in the
//! particles' velocities. Positions are integrated afterwards by
//! [`crate::integrate`]. Both solvers share the data of [`Pairs`].

pub mod dfsph;
pub mod forces;
pub mod pieces;
pub mod wcsph;

use crate::kernel::CubicSpline;
use crate::neighbors::NeighborLists;
use crate::params::{Params, PressureSolver};
use crate::particles::Particles;
use glam::Vec3;

/// What the stage reads of the particles, and the fields it writes:
/// velocities, pressures and the DFSPH warm starts.
pub struct View<'a> {
    pub x: &'a [Vec3],
    pub mass: &'a [f32],
    pub material: &'a [u16],
    pub density: &'a [f32],
    pub held_compression: &'a [f32],
    pub pinned: &'a [bool],
    pub v: &'a mut [Vec3],
    pub pressure: &'a mut [f32],
    pub kappa_density: &'a mut [f32],
    pub kappa_divergence: &'a mut [f32],
}

impl<'a> View<'a> {
    /// The stage's view of `p`.
    pub fn of(p: &'a mut Particles) -> Self {
        Self {
            x: &p.x,
            mass: &p.mass,
            material: &p.material,
            density: &p.density,
            held_compression: &p.held_compression,
            pinned: &p.pinned,
            v: &mut p.v,
            pressure: &mut p.pressure,
            kappa_density: &mut p.kappa_density,
            kappa_divergence: &mut p.kappa_divergence,
        }
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }
}

/// The neighbour data of one step, with the kernel values of
/// [`crate::density::PairCache`].
#[derive(Clone, Copy)]
pub struct Pairs<'a> {
    pub fluid: &'a NeighborLists,
    /// `V_j ∇W_ij` parallel to `fluid.index`.
    pub fluid_grad: &'a [Vec3],
    pub boundary: &'a NeighborLists,
    /// `∇W_ib` parallel to `boundary.index`.
    pub boundary_grad: &'a [Vec3],
    /// `Σ_b V_b ∇W_ib` per particle.
    pub boundary_grad_sum: &'a [Vec3],
    /// `Σ_b V_b W_ib` per particle.
    pub boundary_weight: &'a [f32],
    /// Volume of each boundary particle (m³).
    pub boundary_volume: &'a [f32],
    /// Body of each boundary particle.
    pub boundary_body: &'a [u16],
    /// Per particle: true when the solver treats it as a moving boundary
    /// sample (a β = 0 solid particle, in either mode, or a pinned one): it
    /// counts in its neighbours' density and pushes them with their own
    /// pressure mirrored, as a boundary particle does, but its velocity is
    /// left as it is (docs/design.md §1.6; DECISIONS.md, "Solid and liquid").
    pub rigid: &'a [bool],
    /// Coupled mode: the solid's free pieces, which answer the DFSPH
    /// solves' pressure as rigid bodies ([`pieces`]); `None` otherwise.
    pub pieces: Option<&'a pieces::Pieces>,
}

/// Per-particle scratch of the solvers, reused across steps.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    pub factor: Vec<f32>,
    pub adv: Vec<f32>,
    pub kappa_step: Vec<f32>,
    pub accel: Vec<Vec3>,
    pub partials: Vec<f64>,
    /// The liquid's force on each particle of the solid's pieces.
    pub piece_force: Vec<Vec3>,
    /// Per piece: the share of its rigid answer the solves apply
    /// ([`pieces::Pieces::limit`]); scratch of that.
    pub piece_share: Vec<f32>,
    pub piece_seen: Vec<u32>,
    /// XSPH's force per unit mass on each solid particle (coupled mode).
    pub xsph_reaction: Vec<Vec3>,
}

/// What the pressure solver did in one step.
#[derive(Clone, Copy, Debug, Default)]
pub struct SolverReport {
    /// Iterations of the density (pressure) solve.
    pub pressure_iterations: u32,
    /// Iterations of the divergence solve (DFSPH only).
    pub divergence_iterations: u32,
    /// Mean predicted compression left after the solve (fraction).
    pub predicted_density_error: f32,
    /// Mean compression `max(ρ/ρ₀ − 1, 0)` at the start of the step over the
    /// particles the solve moves: what the last step's density solve really
    /// left (it predicts its own error linearly in Δt). NaN when a density
    /// is not finite. DFSPH only (0 for WCSPH).
    pub start_density_error: f32,
    /// False when the density solve stopped at its iteration limit above
    /// twice its tolerance and above the compression the step started
    /// with: the step is not to be accepted (the frame loop takes
    /// it again, shorter).
    pub converged: bool,
}

/// Velocity update of one SPH step of length `dt` (s). `ratio` holds `ρ/ρ₀`.
pub fn advance(
    p: &mut View,
    params: &Params,
    kernel: &CubicSpline,
    pairs: Pairs,
    ratio: &[f32],
    s: &mut Scratch,
    dt: f32,
) -> SolverReport {
    match &params.solver {
        PressureSolver::Dfsph(d) => {
            // [BK17] Algorithm 2: divergence first (on the velocities the last
            // step produced), then non-pressure forces, then density.
            dfsph::compute_factors(p, pairs, &mut s.factor);
            if let Some(pieces) = pairs.pieces {
                pieces.limit(
                    p,
                    &pairs,
                    &s.factor,
                    dfsph::RELAXATION,
                    &mut s.piece_share,
                    &mut s.piece_seen,
                );
            }
            let divergence_iterations = dfsph::correct_divergence(p, d, pairs, ratio, s, dt);
            forces::apply(p, params, kernel, pairs, s, dt);
            if let Some(pieces) = pairs.pieces {
                // The solid falls in this step as well (shape matching
                // will add the same): the density solve must see it.
                pieces.fall(p, params.gravity, dt);
            }
            let start_density_error = dfsph::mean_compression(p, pairs, ratio, &mut s.partials);
            let (pressure_iterations, err) =
                dfsph::correct_density(p, params, d, pairs, ratio, s, dt);
            SolverReport {
                pressure_iterations,
                divergence_iterations,
                predicted_density_error: err,
                start_density_error,
                // A solve that ran out of iterations a little above its
                // tolerance is slow, not failing (Jacobi moves information
                // one layer per iteration: a deep column at rest can need
                // more than `max_iterations`); twice the tolerance is not
                // taken, unless the state had that much compression before
                // the step: a shorter step cannot take that away, and the
                // next steps' solves will.
                converged: err <= 2.0 * d.density_tolerance || err <= start_density_error,
            }
        }
        PressureSolver::Wcsph(w) => {
            forces::apply(p, params, kernel, pairs, s, dt);
            wcsph::apply_pressure(p, params, w, pairs, ratio, &mut s.accel, dt);
            SolverReport {
                pressure_iterations: 1,
                divergence_iterations: 0,
                predicted_density_error: 0.0,
                start_density_error: 0.0,
                converged: true,
            }
        }
    }
}

/// Rest density of particle `i`'s material.
#[inline]
pub(crate) fn rest_density(p: &View, params: &Params, i: usize) -> f32 {
    params.materials[p.material[i] as usize].fluid.density
}

/// The liquid's pressure force per unit mass (m/s²) on every moving
/// boundary sample (`Pairs::rigid`, not pinned) in this step: the reaction
/// of the boundary term in each liquid neighbour's pressure acceleration,
/// `a_j = −Σ_i k_i (ρ₀_j/ρ₀_i) V_i ∇W_ji` with `k_i` as in
/// [`boundary_forces`] (so the momentum the liquid loses to a solid is what
/// the solid gains). Gathered per solid particle over its own neighbour
/// row, so it is deterministic. Zero for every other particle. Plus the
/// reaction of XSPH's pull (`xsph`, from [`forces::apply`]).
pub fn solid_forces(p: &View, params: &Params, pairs: Pairs, xsph: &[Vec3], out: &mut Vec<Vec3>) {
    use rayon::prelude::*;
    out.resize(p.len(), Vec3::ZERO);
    out.par_iter_mut().enumerate().for_each(|(j, a)| {
        *a = Vec3::ZERO;
        if !pairs.rigid[j] || p.pinned[j] {
            return;
        }
        *a = liquid_push(
            &pairs,
            j,
            |i| stiffness(p, params, i),
            |i| rest_density(p, params, i),
        ) + xsph[j];
    });
}

/// `a_j = −Σ_i k_i (ρ₀_j/ρ₀_i) V_i ∇W_ji` over the liquid neighbours `i` of
/// moving boundary sample `j`: the reaction of the boundary term of their
/// pressure accelerations with stiffness `k` (`rest` gives rest densities).
#[inline]
pub(crate) fn liquid_push(
    pairs: &Pairs,
    j: usize,
    k: impl Fn(usize) -> f32,
    rest: impl Fn(usize) -> f32,
) -> Vec3 {
    let rho_j = rest(j);
    let r = pairs.fluid.range(j);
    let mut a = Vec3::ZERO;
    for (g, &i) in pairs.fluid_grad[r.clone()].iter().zip(pairs.fluid.of(j)) {
        let i = i as usize;
        if !pairs.rigid[i] {
            a -= *g * (k(i) * rho_j / rest(i));
        }
    }
    a
}

/// `k_i` of particle `i`: the factor of its pressure acceleration's
/// boundary term (`a_i = −k_i Σ_b V_b ∇W_ib`).
#[inline]
fn stiffness(p: &View, params: &Params, i: usize) -> f32 {
    match params.solver {
        PressureSolver::Dfsph(_) => p.kappa_density[i] + p.kappa_divergence[i],
        PressureSolver::Wcsph(_) => {
            wcsph::BOUNDARY_MIRROR * rest_density(p, params, i) * p.pressure[i]
                / (p.density[i] * p.density[i])
        }
    }
}

/// Force (N) the liquid exerted on each boundary body in the last step,
/// added into `out` (indexed by body): the reaction `m_i k_i V_b ∇W_ib` of
/// the boundary term of each solver's pressure acceleration, with the
/// stiffness `k_i` = `κ_i` summed over both DFSPH solves, or
/// `BOUNDARY_MIRROR ρ₀ p_i/ρ_i²` for WCSPH.
pub fn boundary_forces(p: &View, params: &Params, pairs: Pairs, out: &mut [Vec3]) {
    out.fill(Vec3::ZERO);
    for i in 0..p.len() {
        let k = stiffness(p, params, i);
        if k == 0.0 {
            continue;
        }
        let r = pairs.boundary.range(i);
        for (g, &b) in pairs.boundary_grad[r.clone()]
            .iter()
            .zip(pairs.boundary.of(i))
        {
            let b = b as usize;
            out[pairs.boundary_body[b] as usize] += *g * (p.mass[i] * k * pairs.boundary_volume[b]);
        }
    }
}
