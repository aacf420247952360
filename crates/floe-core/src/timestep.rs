//! The time step: CFL condition on the speed a step will reach, solver,
//! viscosity and capillary limits, heat limits, and bounds.
//!
//! The CFL condition asks that no particle moves more than `cfl · d` (`d` the
//! particle spacing) in one step. It is applied to the speed at the *end* of
//! the step under gravity, `v_max + g Δt` (as SPlisHSPlasH does with the
//! non-pressure accelerations): `Δt (v_max + g Δt) ≤ cfl · d`, whose root is
//!
//! `Δt_cfl = 2 cfl d / (v_max + √(v_max² + 4 g cfl d))`.
//!
//! So a liquid at rest gets `√(cfl d / g)`, not `dt_max` at any spacing,
//! and gravity alone may move a particle by at most [`GRAVITY_REACH`] of a
//! spacing in one step: `Δt ≤ √(0.01 d / g)` (5 ms down to a 2.5 cm
//! spacing, 1.2 ms at 1.4 mm). What the pressure will do is bounded through
//! the density solve's convergence: the frame loop shortens the next step
//! when the last one left more than twice the compression the solve stops
//! at, and takes a step again, shorter, when its solve does not converge
//! ([`crate::Simulation::advance`]). A dam break at 0.71 mm radius used to
//! take 2.7 ms steps in which the front moved half a spacing, until the
//! density solve lost hold and the run exploded (t ≈ 19 ms); it now runs
//! through and follows the experiment. The largest acceleration of the last
//! step (pressure included) in the CFL bound instead of gravity did not
//! keep particles from being thrown out there and cost 15% more steps on
//! the default scene.
//!
//! Then `Δt = min(Δt_cfl, √(0.01 d/g), cfl · d / (c + v_max) [WCSPH], 0.1 d²/ν_max,
//! C √(ρ d³/(4π σ)) [capillary],
//! 0.1 ρ c d²/(s k) [conduction], air, dt_max)`. The frame loop
//! ([`crate::Simulation::advance`]) splits each frame into equal sub-steps
//! no longer than this, so frames land on exact times, and stops with
//! [`crate::Unstable`] when the bound falls below `dt_min`.

use crate::heat::HeatKernel;
use crate::params::{Params, PressureSolver};

/// How far (in spacings) gravity alone may move a particle in one step:
/// `g Δt² ≤ GRAVITY_REACH · d`. The density solve predicts the compression
/// a step makes linearly in Δt; where liquid lands on the floor that
/// compression grows as `g Δt²/d`. At 0.71 mm radius 2.7 ms steps (0.05 d)
/// at the start of a dam break threw particles out along the floor at
/// 1.9 m/s, whose front then ran 45–55% ahead of the experiment; with
/// 0.01 d (1.2 ms there) the front matches it within 3.9%, and steps at
/// centimetre spacings are not touched (4.5 ms at 1 cm radius).
pub const GRAVITY_REACH: f32 = 0.01;

/// `C` of the capillary bound ([`capillary_dt`]): the fraction of the
/// particle-scale capillary wave's time a step may take. Water at
/// r = 0.5 mm gets 0.51 ms, at which drops of R = 5 to 20 spacings read
/// Young–Laplace within 10% (DECISIONS.md, "Surface tension"); at the
/// dam break's spacings (r ≥ 1.25 mm) gravity's bound is the shorter.
pub const CAPILLARY_STEP: f32 = 0.5;
use crate::particles::Particles;
use crate::reduce;

/// Which bound set the time step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Limit {
    /// `dt_max` of the scene.
    Max,
    /// The CFL condition on the speed at the end of the step.
    Cfl,
    /// Gravity's displacement per step, `g Δt² ≤ 0.01 d`.
    Gravity,
    /// WCSPH's speed of sound.
    SoundSpeed,
    /// The viscous diffusion limit `0.1 d²/ν`.
    Viscosity,
    /// The capillary wave's limit `C √(ρ̄ d³/(2π σ))`.
    Capillary,
    /// Explicit heat conduction or air exchange.
    Heat,
}

/// The largest stable time step (s) for the current velocities, and the
/// bound that set it. Not clamped to `dt_min`: the caller decides what a
/// step below it means.
pub fn stable_dt(p: &Particles, params: &Params, heat: &crate::heat::HeatKernel) -> (f32, Limit) {
    let v_max = reduce::max(p.len(), |i| p.v[i].length());
    bounds(v_max, params, heat)
}

/// The time step (s) of particles at rest, and the bound that set it: what
/// `params` allow before anything moves. Below `dt_min` no step is
/// possible.
pub fn rest_dt(params: &Params, heat: &crate::heat::HeatKernel) -> (f32, Limit) {
    bounds(0.0, params, heat)
}

/// [`stable_dt`] at the fastest speed `v_max` (m/s).
fn bounds(v_max: f32, params: &Params, heat: &crate::heat::HeatKernel) -> (f32, Limit) {
    let d = params.spacing();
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
        let a = params.gravity.length();
        let reach = params.cfl * d;
        let disc = v_max * v_max + 4.0 * a * reach;
        if v_max > 0.0 || a > 0.0 {
            bound(2.0 * reach / (v_max + disc.sqrt()), Limit::Cfl);
        }
        if a > 0.0 {
            bound((GRAVITY_REACH * d / a).sqrt(), Limit::Gravity);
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
            .map(|m| m.fluid.viscosity / m.fluid.density)
            .fold(0.0, f32::max);
        if nu_max > 0.0 {
            bound(0.1 * d * d / nu_max, Limit::Viscosity);
        }
        if let Some(dt) = capillary_dt(params) {
            bound(dt, Limit::Capillary);
        }
    }
    bound(heat_dt(params, heat) as f32, Limit::Heat);
    (dt, limit)
}

/// The capillary bound of Brackbill, Kothe & Zemach 1992 (eq. (61)),
/// `Δt ≤ C √(ρ̄ d³/(2π σ))` with `ρ̄ = ρ/2` (the liquid's and the air's
/// mean, the air's taken as none) and `C` = [`CAPILLARY_STEP`], over the
/// materials with a surface tension (s); `None` without one.
pub fn capillary_dt(params: &Params) -> Option<f32> {
    let d = params.spacing();
    params
        .materials
        .iter()
        .filter(|m| m.fluid.surface_tension > 0.0)
        .map(|m| {
            let rho = 0.5 * m.fluid.density;
            CAPILLARY_STEP
                * (rho * d * d * d / (2.0 * std::f32::consts::PI * m.fluid.surface_tension)).sqrt()
        })
        .reduce(f32::min)
}

/// The largest time step explicit conduction and air exchange are stable at (s).
pub fn heat_dt(params: &Params, kernel: &HeatKernel) -> f64 {
    let d = params.spacing() as f64;
    // Air: a particle with no neighbours exchanges over full · area; keep
    // Δt below half its time constant m c / (s h A).
    let area = kernel.exposed_area(0);
    let air = params
        .materials
        .iter()
        .map(|m| (&m.heat, &m.fluid))
        .map(|(m, f)| {
            let c = m
                .state
                .specific_heat_solid
                .min(m.state.specific_heat_liquid);
            let k = params.thermal_time_scale * params.air_heat_transfer * area;
            if k > 0.0 {
                0.5 * f.density as f64 * d * d * d * c / k
            } else {
                f64::INFINITY
            }
        })
        .fold(f64::INFINITY, f64::min);
    air.min(conduction_dt(params))
}

fn conduction_dt(params: &Params) -> f64 {
    let d = params.spacing() as f64;
    params
        .materials
        .iter()
        .map(|m| (&m.heat, &m.fluid))
        .map(|(m, f)| {
            let k = m.conductivity_solid.max(m.conductivity_liquid) * params.thermal_time_scale;
            let c = m
                .state
                .specific_heat_solid
                .min(m.state.specific_heat_liquid);
            if k > 0.0 {
                0.1 * f.density as f64 * c * d * d / k
            } else {
                f64::INFINITY
            }
        })
        .fold(f64::INFINITY, f64::min)
}

impl Params {
    /// The longest time step (s) explicit heat exchange allows at these
    /// parameters (conduction, the air), whatever the particles do.
    pub fn heat_dt(&self) -> f64 {
        heat_dt(self, &HeatKernel::new(self.support(), self.spacing()))
    }
}
