//! Stage 7, `integrate.rs`: symplectic Euler, the β blend of SPH and shape
//! matching (paper eqs. (2)(3)), the container guard.

use super::{params, water, Bed, R};
use crate::integrate::advance_positions;
use crate::sph::forces;
use glam::Vec3;

/// A free particle under gravity, one whole step (stage 5's forces, then
/// stage 7): symplectic (semi-implicit) Euler, `v₁ = v₀ + g Δt` then
/// `x₁ = x₀ + Δt v₁`, so it moves by `v₀ Δt + g Δt²` (not the exact
/// `½ g Δt²`).
#[test]
fn a_free_particle_moves_by_symplectic_euler() {
    let mut params = params();
    params.gravity = Vec3::new(0.0, -9.81, 0.0);
    let x0 = Vec3::new(0.5, 0.6, 0.5);
    let v0 = Vec3::new(0.3, 0.2, -0.1);
    let mut p = water(&params, &[x0]);
    p.v[0] = v0;
    let mut bed = Bed::free(params.clone(), p);
    let dt = 4e-3;
    {
        let kernel = bed.kernel;
        let (mut view, pairs, _, s) = bed.sph();
        forces::apply(&mut view, &params, &kernel, pairs, s, dt);
    }
    let g = params.gravity;
    assert!(
        (bed.p.v[0] - (v0 + g * dt)).length() < 1e-6,
        "{}",
        bed.p.v[0]
    );
    let clamped = advance_positions(&mut bed.p.x, &mut bed.p.v, &bed.p.beta, &params, None, dt);
    assert_eq!(clamped, 0);
    let want = x0 + v0 * dt + g * (dt * dt);
    assert!(
        (bed.p.x[0] - want).length() < 1e-6,
        "{} vs {want}",
        bed.p.x[0]
    );
    let exact = x0 + v0 * dt + g * (0.5 * dt * dt);
    assert!(
        (bed.p.x[0] - exact).length() > 1e-5,
        "not the exact parabola"
    );
}

/// `v = β v_SPH + (1 − β) v_SM`, `x = β (x + Δt v_SPH) + (1 − β) x_SM`:
/// β = 1 (liquid) moves by SPH alone, β = 0 (ice) by shape matching
/// alone, and in between linearly.
#[test]
fn beta_blends_sph_and_shape_matching_linearly() {
    let params = params();
    let dt = 2e-3;
    let x = Vec3::new(0.5, 0.5, 0.5);
    let v_sph = Vec3::new(1.0, -2.0, 0.5);
    let (x_sm, v_sm) = (Vec3::new(0.51, 0.49, 0.5), Vec3::new(-0.5, 0.0, 1.0));
    for beta in [0.0f32, 0.25, 0.5, 1.0] {
        let (mut xs, mut vs) = ([x], [v_sph]);
        let clamped = advance_positions(
            &mut xs,
            &mut vs,
            &[beta],
            &params,
            Some((&[x_sm], &[v_sm])),
            dt,
        );
        assert_eq!(clamped, 0);
        let want_x = (x + v_sph * dt) * beta + x_sm * (1.0 - beta);
        let want_v = v_sph * beta + v_sm * (1.0 - beta);
        assert!((xs[0] - want_x).length() < 1e-6, "β = {beta}: {}", xs[0]);
        assert!((vs[0] - want_v).length() < 1e-6, "β = {beta}: {}", vs[0]);
        if beta == 1.0 {
            assert_eq!((xs[0], vs[0]), (x + v_sph * dt, v_sph));
        }
        if beta == 0.0 {
            assert_eq!((xs[0], vs[0]), (x_sm, v_sm));
        }
    }
}

/// A particle that would cross the container's wall layer (the box
/// `[min − r, max + r]`) is put on it, its outward velocity removed and
/// the rest kept, and counted; one inside is not.
#[test]
fn the_guard_stops_a_particle_at_the_wall_layer() {
    let params = params();
    let dt = 1e-2;
    let mut x = [Vec3::new(0.005, 0.5, 0.995), Vec3::new(0.5, 0.5, 0.5)];
    let mut v = [Vec3::new(-2.0, 0.3, 2.0), Vec3::new(-2.0, 0.3, 2.0)];
    let clamped = advance_positions(&mut x, &mut v, &[1.0, 1.0], &params, None, dt);
    assert_eq!(clamped, 1);
    assert_eq!(x[0], Vec3::new(-R, 0.5 + 0.3 * dt, 1.0 + R));
    assert_eq!(v[0], Vec3::new(0.0, 0.3, 0.0));
    assert_eq!(x[1], Vec3::new(0.5, 0.5, 0.5) + v[1] * dt);
    assert_eq!(v[1], Vec3::new(-2.0, 0.3, 2.0));
}
