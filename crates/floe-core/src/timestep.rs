//! The time step: CFL condition on the speed a step will reach, solver and
//! viscosity limits, heat limits, and bounds.
//!
//! The CFL condition asks that no particle moves more than `cfl · d` (`d` the
//! particle spacing) in one step. It is applied to the speed at the *end* of
//! the step, `v_max + a Δt`, with `a` the larger of gravity and the largest
//! acceleration of a liquid particle in the last step (pressure included):
//! `Δt (v_max + a Δt) ≤ cfl · d`, whose root is
//!
//! `Δt_cfl = 2 cfl d / (v_max + √(v_max² + 4 a cfl d))`.
//!
//! Bounded by the speed at the start of the step alone, water at rest got
//! `dt_max` at any spacing, and a dam break at 0.71 mm radius took 2.7 ms
//! steps in which the front moved half a spacing, until the density solve
//! lost hold and the run exploded (t ≈ 15 ms). With `a Δt` in the bound a
//! liquid at rest gets `√(cfl d / g)` (below 5 ms from a 0.6 mm spacing down).
//!
//! Then `Δt = min(Δt_cfl, cfl · d / (c + v_max) [WCSPH], 0.1 d²/ν_max,
//! 0.1 ρ c d²/(s k) [conduction], air, dt_max)`. The frame loop
//! ([`crate::Simulation::advance`]) splits each frame into equal sub-steps
//! no longer than this, so frames land on exact times, and stops with
//! [`crate::Unstable`] when the bound falls below `dt_min`.

use crate::params::{Params, PressureSolver};
use crate::particles::Particles;
use crate::reduce;

/// Which bound set the time step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Limit {
    /// `dt_max` of the scene.
    Max,
    /// The CFL condition on the speed at the end of the step.
    Cfl,
    /// WCSPH's speed of sound.
    SoundSpeed,
    /// The viscous diffusion limit `0.1 d²/ν`.
    Viscosity,
    /// Explicit heat conduction or air exchange.
    Heat,
}

/// The largest stable time step (s) for the current velocities, and the
/// bound that set it. `accel` is the largest liquid acceleration (m/s²) of
/// the last step (0 before the first). Not clamped to `dt_min`: the caller
/// decides what a step below it means.
pub fn stable_dt(
    p: &Particles,
    params: &Params,
    heat: &crate::heat::HeatKernel,
    accel: f32,
) -> (f32, Limit) {
    let d = params.spacing();
    let v_max = reduce::max(p.len(), |i| p.v[i].length());
    let mut dt = params.dt_max;
    let mut limit = Limit::Max;
    let mut bound = |value: f32, why: Limit| {
        if value < dt {
            dt = value;
            limit = why;
        }
    };
    // Thermal-only scenes (`motion = false`) have only the heat bounds.
    if params.motion {
        let a = params.gravity.length().max(accel);
        let reach = params.cfl * d;
        let disc = v_max * v_max + 4.0 * a * reach;
        if v_max > 0.0 || a > 0.0 {
            bound(2.0 * reach / (v_max + disc.sqrt()), Limit::Cfl);
        }
        if let PressureSolver::Wcsph(w) = &params.solver {
            bound(
                params.cfl * d / (w.speed_of_sound + v_max),
                Limit::SoundSpeed,
            );
        }
        let nu_max = params
            .materials
            .iter()
            .map(|m| m.viscosity / m.density)
            .fold(0.0, f32::max);
        if nu_max > 0.0 {
            bound(0.1 * d * d / nu_max, Limit::Viscosity);
        }
    }
    bound(crate::heat::stable_dt(params, heat) as f32, Limit::Heat);
    (dt, limit)
}
