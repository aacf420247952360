//! The time step, `timestep.rs` (its heat bound `heat_dt` too): each
//! bound holds, and the one reported is the one that binds.

use super::{params, water};
use crate::heat::HeatKernel;
use crate::params::{Params, PressureSolver, WcsphParams};
use crate::timestep::{rest_dt, stable_dt, Limit, GRAVITY_REACH};
use glam::Vec3;

fn kernel(params: &Params) -> HeatKernel {
    HeatKernel::new(params.support(), params.spacing())
}

/// `stable_dt` for particles whose fastest moves at `speed` (m/s).
fn dt_at(params: &Params, speed: f32) -> (f32, Limit) {
    let mut p = water(params, &[Vec3::splat(0.5), Vec3::splat(0.6)]);
    p.v[1] = Vec3::new(0.6, 0.0, -0.8) * speed;
    p.v[0] = p.v[1] * 0.5;
    stable_dt(&p, params, &kernel(params))
}

/// At every speed the step keeps the CFL condition on the speed reached
/// under gravity, `Δt (v_max + g Δt) ≤ cfl · d`, gravity's reach
/// `g Δt² ≤ 0.01 d` and `Δt ≤ dt_max`; where the CFL bound is reported it
/// binds (equality), and fast enough it is reported.
#[test]
fn the_step_keeps_the_cfl_condition_and_dt_max() {
    let mut params = params();
    params.gravity = Vec3::new(0.0, -9.81, 0.0);
    let (d, g) = (params.spacing(), 9.81f32);
    let reach = params.cfl * d;
    let mut seen = Vec::new();
    for speed in [0.0f32, 0.1, 0.5, 1.0, 3.0, 10.0, 100.0] {
        let (dt, limit) = dt_at(&params, speed);
        assert!(dt > 0.0);
        assert!(dt <= params.dt_max);
        assert!(
            dt * (speed + g * dt) <= reach * (1.0 + 1e-5),
            "{speed} m/s: {dt}"
        );
        assert!(g * dt * dt <= GRAVITY_REACH * d * (1.0 + 1e-5));
        if limit == Limit::Cfl {
            let moved = dt * (speed + g * dt);
            assert!((moved - reach).abs() <= 1e-5 * reach, "{moved} vs {reach}");
        }
        seen.push(limit);
    }
    assert_eq!(seen[0], Limit::Gravity, "at rest gravity's reach binds");
    assert_eq!(*seen.last().unwrap(), Limit::Cfl);
    // Without gravity and at rest only dt_max (and heat) remain.
    params.gravity = Vec3::ZERO;
    assert_eq!(dt_at(&params, 0.0), (params.dt_max, Limit::Max));
    // At 100 m/s the step is about cfl·d/v.
    let (dt, _) = dt_at(&params, 100.0);
    assert!((dt - reach / 100.0).abs() <= 1e-5 * dt);
}

/// WCSPH adds `Δt ≤ cfl d/(c + v_max)`; a viscous material adds
/// `Δt ≤ 0.1 d²/ν`.
#[test]
fn sound_and_viscosity_bound_the_step() {
    let mut params = params();
    params.solver = PressureSolver::Wcsph(WcsphParams {
        speed_of_sound: 50.0,
    });
    let d = params.spacing();
    let (dt, limit) = dt_at(&params, 2.0);
    assert_eq!(limit, Limit::SoundSpeed);
    let want = params.cfl * d / (50.0 + 2.0);
    assert!((dt - want).abs() <= 1e-6 * want);
    let mut params = super::params();
    params.materials[0].fluid.viscosity = 1000.0; // honey ×100: ν = 1 m²/s
    let (dt, limit) = dt_at(&params, 0.0);
    assert_eq!(limit, Limit::Viscosity);
    assert!((dt - 0.1 * d * d).abs() <= 1e-6 * dt);
}

/// The heat bound is below the explicit stability limit of conduction.
/// Explicit Euler on `dT/dt = −A T` is stable for `Δt λ ≤ 2` over the
/// eigenvalues λ of `A`, and keeps every mode's sign for `Δt λ ≤ 1`. On
/// the particle lattice the fastest mode of the normalised SPH Laplacian
/// is the checkerboard `(−1)^(i+j+k)`, of rate
/// `λ = α Σ_j V_j (1 − (−1)^(i+j+k)) ∇²W(r_j)` for diffusivity α; and no
/// eigenvalue exceeds twice the largest off-diagonal row sum
/// (Gershgorin), `S = α Σ_j V_j ∇²W(r_j)` inside the lattice: 3.4 α/d² as
/// `heat.rs` says, measured here, and at most 4.6 α/d² at the surfaces
/// of lattice blocks (its measurement): the step must be stable even
/// there. And the air bound `Δt ≤ m c/(2 s h A)` holds for a lone
/// particle's area. Checked for water, wax and a conductor 100 times
/// faster with the time scale at 50.
#[test]
fn the_heat_step_is_below_the_explicit_stability_limit() {
    for (material, scale, k_mult) in [(0, 1.0, 1.0), (1, 1.0, 1.0), (0, 50.0, 100.0)] {
        let mut params = params();
        params.materials.push(crate::params::Material::wax());
        params.thermal_time_scale = scale;
        let m = &mut params.materials[material];
        m.heat.conductivity_solid *= k_mult;
        m.heat.conductivity_liquid *= k_mult;
        let params = Params {
            materials: vec![params.materials[material].clone()],
            ..params
        };
        let hk = kernel(&params);
        let dt = crate::timestep::heat_dt(&params, &hk);
        let m = &params.materials[0];
        let d = params.spacing() as f64;
        let (rho, c) = (
            m.fluid.density as f64,
            m.heat
                .state
                .specific_heat_solid
                .min(m.heat.state.specific_heat_liquid),
        );
        let k = m.heat.conductivity_solid.max(m.heat.conductivity_liquid);
        let alpha = scale * k / (rho * c);
        let (mut lambda, mut off) = (0.0, 0.0);
        for i in -2i32..=2 {
            for j in -2i32..=2 {
                for l in -2i32..=2 {
                    let r = d * ((i * i + j * j + l * l) as f64).sqrt();
                    if r == 0.0 {
                        continue;
                    }
                    let sign = if (i + j + l) % 2 == 0 { 1.0 } else { -1.0 };
                    let a = d * d * d * hk.laplacian(r as f32);
                    lambda += (1.0 - sign) * a;
                    off += a;
                }
            }
        }
        let (lambda, off) = (alpha * lambda, alpha * off);
        assert!(lambda > 0.0 && lambda <= 2.0 * off);
        let inside = off * d * d / alpha;
        assert!((inside - 3.4).abs() < 0.05, "row sum {inside} α/d²");
        let surface = 2.0 * off * 4.6 / inside;
        assert!(
            dt * surface <= 2.0,
            "material {material}: Δt 2S = {}",
            dt * surface
        );
        assert!(
            dt * lambda <= 1.0,
            "material {material}: Δt λ = {}",
            dt * lambda
        );
        let mass = rho * d * d * d;
        let air = mass * c / (2.0 * scale * params.air_heat_transfer * hk.exposed_area(0));
        assert!(dt <= air * (1.0 + 1e-12), "{dt} above the air's {air}");
        // The step's own bound is this one when heat binds.
        let (step, limit) = rest_dt(&params, &hk);
        assert!(step as f64 <= dt * (1.0 + 1e-6));
        if (step as f64) < params.dt_max as f64 && limit == Limit::Heat {
            assert!((step as f64 - dt).abs() <= 1e-6 * dt);
        }
    }
}
