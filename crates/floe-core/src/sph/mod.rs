//! Stage 5 of the step (docs/design.md §2): the liquid's SPH velocity update.
//!
//! [`stage`] is the stage: after its set-up ([`Work::prepare`]: which
//! particles are moving boundary samples) it runs [`advance`], then the
//! liquid's forces on the bodies and on the solid.
//! [`advance`] runs the chosen pressure solver and the non-pressure forces
//! ([`forces`]) in the order that solver needs, and leaves `v_SPH` in the
//! particles' velocities. Positions are integrated afterwards by
//! [`crate::integrate`]. Both solvers share the data of [`Pairs`].

pub mod dfsph;
pub mod forces;
pub mod pieces;
pub mod surface_tension;
pub mod wcsph;

use crate::boundary::Boundary;
use crate::density::PairCache;
use crate::kernel::CubicSpline;
use crate::neighbors::{NeighborLists, Neighbours};
use crate::params::{Coupling, Params, PressureSolver};
use crate::particles::{Particles, Phase};
use crate::solid::Solid;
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
    /// Per particle: liquid that surface tension pulls (in the liquid
    /// phase, and not a moving boundary sample).
    pub liquid: Vec<bool>,
    pub surface: surface_tension::Surface,
    /// The density solve's target `ρ/ρ₀` with the surface fill.
    pub filled: Vec<f32>,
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

/// Stage 5's own memory, reused across steps.
#[derive(Clone, Debug, Default)]
pub struct Work {
    /// Per particle: a moving boundary sample of the pressure solve
    /// ([`Pairs::rigid`]).
    pub rigid: Vec<bool>,
    /// Coupled mode: the solid's free pieces of this step.
    pub pieces: pieces::Pieces,
    /// The solvers' scratch.
    pub solver: Scratch,
    /// Coupled mode: the liquid's force per unit mass on each solid
    /// particle, which stage 6 takes.
    pub liquid_force: Vec<Vec3>,
}

impl Work {
    /// Stage 5's set-up: mark the moving boundary samples, the solid
    /// particles of β = 0 (when there is a solid) and the pinned ones (also
    /// liquid held while other liquid settles, `Simulation::settle`). True
    /// when any particle is left for the stage to move: with none (a scene
    /// of solid only) the stage moves nothing and is skipped.
    pub fn prepare(&mut self, p: &Particles, has_solid: bool) -> bool {
        self.rigid.clear();
        if has_solid {
            self.rigid
                .extend((0..p.len()).map(|i| p.pinned[i] || p.beta[i] == 0.0));
        } else {
            self.rigid.extend_from_slice(&p.pinned);
        }
        let liquid = &mut self.solver.liquid;
        liquid.clear();
        liquid.extend((0..p.len()).map(|i| !self.rigid[i] && p.phase[i] == Phase::Liquid));
        self.rigid.iter().any(|&r| !r)
    }
}

/// What stage 5 reads besides the particles.
#[derive(Clone, Copy)]
pub struct Around<'a> {
    pub params: &'a Params,
    pub kernel: &'a CubicSpline,
    pub boundary: &'a Boundary,
    pub lists: Neighbours<'a>,
    /// Stage 2's pair cache, with its gradients.
    pub cache: &'a PairCache,
    /// `ρ/ρ₀` of every particle.
    pub ratio: &'a [f32],
    pub solid: &'a Solid,
}

/// What stage 5 did: the solver's report, and whether it left the
/// liquid's force on the solid in [`Work::liquid_force`] for stage 6.
pub struct Outcome {
    pub solver: SolverReport,
    pub liquid_force: bool,
}

/// Stage 5 of a step of `dt` (s), after [`Work::prepare`] said it moves a
/// particle: the non-pressure forces and the pressure solve leave `v_SPH`
/// in the particles' velocities; then, unless the density solve failed
/// ([`SolverReport::converged`]), the liquid's force (N) on each boundary
/// body goes into `body_force` and, in coupled mode, its force on the
/// solid into [`Work::liquid_force`].
pub fn stage(
    p: &mut Particles,
    around: Around,
    w: &mut Work,
    body_force: &mut [Vec3],
    dt: f32,
) -> Outcome {
    let Around {
        params,
        kernel,
        boundary,
        lists,
        cache,
        ratio,
        solid,
    } = around;
    let coupled = !solid.is_empty() && params.coupling == Coupling::Coupled;
    let mut view = View::of(p);
    if coupled {
        w.pieces.build(&view, params, solid, &w.rigid);
    }
    let pairs = Pairs {
        fluid: lists.fluid,
        fluid_grad: &cache.fluid_grad,
        boundary: lists.boundary,
        boundary_grad: &cache.boundary_grad,
        boundary_grad_sum: &cache.boundary_grad_sum,
        boundary_weight: &cache.boundary_weight,
        boundary_volume: &boundary.volume,
        boundary_body: &boundary.body,
        rigid: &w.rigid,
        pieces: (coupled && !w.pieces.is_empty()).then_some(&w.pieces),
    };
    let solver = advance(&mut view, params, kernel, pairs, ratio, &mut w.solver, dt);
    if !solver.converged {
        return Outcome {
            solver,
            liquid_force: false,
        };
    }
    boundary_forces(&view, params, pairs, body_force);
    if coupled {
        let xsph = &w.solver.xsph_reaction;
        solid_forces(&view, params, pairs, xsph, &mut w.liquid_force);
    }
    Outcome {
        solver,
        liquid_force: coupled,
    }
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
            let filled = filled_ratio(params, pairs, s, ratio);
            let target = filled.as_deref().unwrap_or(ratio);
            let (pressure_iterations, err) =
                dfsph::correct_density(p, params, d, pairs, target, s, dt);
            s.filled = filled.unwrap_or_default();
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
            let filled = filled_ratio(params, pairs, s, ratio);
            let target = filled.as_deref().unwrap_or(ratio);
            wcsph::apply_pressure(p, params, w, pairs, target, &mut s.accel, dt);
            s.filled = filled.unwrap_or_default();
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

/// `ρ/ρ₀` as the pressure solve is to hold it with the surface fill of
/// [`surface_tension::fill`], when a liquid has a surface tension (in
/// `s.filled`'s buffer, to be handed back); `None` for `ratio` itself.
fn filled_ratio(params: &Params, pairs: Pairs, s: &mut Scratch, ratio: &[f32]) -> Option<Vec<f32>> {
    surface_tension::active(params).then(|| {
        let mut out = std::mem::take(&mut s.filled);
        surface_tension::fill(params, pairs, &s.liquid, &s.surface, ratio, &mut out);
        out
    })
}

/// Rest density of particle `i`'s material.
#[inline]
pub(crate) fn rest_density(p: &View, params: &Params, i: usize) -> f32 {
    params.materials[p.material[i] as usize].fluid.density
}

/// The liquid's pressure force per unit mass (m/s²) on every moving
/// boundary sample (`Pairs::rigid`, not pinned) in this step: the reaction
/// of the boundary term in each liquid neighbour's pressure acceleration,
/// `a_j = −Σ_i (k_i + k_j) (ρ₀_j/ρ₀_i) V_i ∇W_ji` with `k_i` as in
/// [`boundary_forces`] (so the momentum the liquid loses to a solid is what
/// the solid gains). Gathered per solid particle over its own neighbour
/// row, so it is deterministic. Zero for every other particle. Plus the
/// reaction of XSPH's pull (`xsph`, from [`forces::apply`]).
pub fn solid_forces(p: &View, params: &Params, pairs: Pairs, xsph: &[Vec3], out: &mut Vec<Vec3>) {
    use crate::par::*;
    out.resize(p.len(), Vec3::ZERO);
    // WCSPH mirrors i's pressure onto a rigid sample: no stiffness of its
    // own.
    let wcsph = matches!(params.solver, PressureSolver::Wcsph(_));
    let own = |i: usize| {
        if wcsph && pairs.rigid[i] {
            0.0
        } else {
            stiffness(p, params, i)
        }
    };
    out.par_iter_mut().enumerate().for_each(|(j, a)| {
        *a = Vec3::ZERO;
        if !pairs.rigid[j] || p.pinned[j] {
            return;
        }
        *a = liquid_push(&pairs, j, own, |i| rest_density(p, params, i)) + xsph[j];
    });
}

/// `a_j = −Σ_i (k_i + k_j) (ρ₀_j/ρ₀_i) V_i ∇W_ji` over the liquid
/// neighbours `i` of moving boundary sample `j`: the reaction of their
/// pressure accelerations' terms of `j`, with stiffness `k` (`k_j`: what a
/// particle that froze keeps of its liquid stiffness while it fades,
/// `dfsph::FROZEN_FADE`; `rest` gives rest densities).
#[inline]
pub(crate) fn liquid_push(
    pairs: &Pairs,
    j: usize,
    k: impl Fn(usize) -> f32,
    rest: impl Fn(usize) -> f32,
) -> Vec3 {
    let (rho_j, k_j) = (rest(j), k(j));
    let r = pairs.fluid.range(j);
    let mut a = Vec3::ZERO;
    for (g, &i) in pairs.fluid_grad[r.clone()].iter().zip(pairs.fluid.of(j)) {
        let i = i as usize;
        if !pairs.rigid[i] {
            a -= *g * ((k(i) + k_j) * rho_j / rest(i));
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
