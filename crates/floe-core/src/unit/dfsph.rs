//! Stage 5, `sph/dfsph.rs`: the divergence and density solves of DFSPH
//! [BK17], on free blocks of liquid (no boundary, no gravity).

use super::{density_rate, lattice, momentum, momentum_scale, params, water, Bed};
use crate::params::{DfsphParams, PressureSolver};
use crate::sph::dfsph;
use glam::Vec3;

/// DFSPH settings with room to converge: the tolerances of the defaults.
fn solver() -> DfsphParams {
    DfsphParams {
        max_iterations: 1000,
        ..DfsphParams::default()
    }
}

/// An `n³` lattice block of water centred at 0.5, each particle at
/// spacing `scale · d` and with velocity `v(x − centre)`.
fn block(n: i32, scale: f32, v: impl Fn(Vec3) -> Vec3) -> Bed {
    let mut params = params();
    params.solver = PressureSolver::Dfsph(solver());
    let d = params.spacing() * scale;
    let half = 0.5 * (n - 1) as f32 * d;
    let x = lattice([n; 3], d, Vec3::splat(0.5 - half));
    let mut p = water(&params, &x);
    for (vi, xi) in p.v.iter_mut().zip(&x) {
        *vi = v(*xi - Vec3::splat(0.5));
    }
    Bed::free(params, p)
}

/// The mean over all particles of `max(e_i, 0)`, `e_i` the divergence
/// error `Dρ̂/Dt · Δt` of the particles with 20 neighbours or more (the
/// others, at the free surface, sit the solve out): the divergence
/// solve's stopping measure, recomputed from the velocities.
fn divergence_error(bed: &mut Bed, dt: f32) -> f32 {
    let (view, pairs, _, _) = bed.sph();
    let n = view.len();
    let sum: f64 = (0..n)
        .filter(|&i| pairs.fluid.range(i).len() + pairs.boundary.range(i).len() >= 20)
        .map(|i| (density_rate(view.v, &pairs, i) * dt).max(0.0) as f64)
        .sum();
    (sum / n as f64) as f32
}

/// The mean over all particles of `max(ρ̂_i + Δt Dρ̂_i/Dt − 1, 0)`: the
/// density solve's predicted compression, recomputed from the velocities.
fn predicted_compression(bed: &mut Bed, dt: f32) -> f32 {
    let (view, pairs, ratio, _) = bed.sph();
    let n = view.len();
    let sum: f64 = (0..n)
        .map(|i| (ratio[i] + dt * density_rate(view.v, &pairs, i) - 1.0).max(0.0) as f64)
        .sum();
    (sum / n as f64) as f32
}

/// A block compressing towards its centre (`v = −k x`) has a density rate
/// of 3k inside; the divergence solve takes its positive part below the
/// tolerance, without changing the total momentum (a free block: the
/// pairs' pressure forces cancel), and pushes outwards.
#[test]
fn the_divergence_solve_stops_a_compressing_block() {
    let dt = 2e-3;
    let mut bed = block(8, 1.0, |x| -2.0 * x);
    let d = solver();
    let before = divergence_error(&mut bed, dt);
    // Dρ̂/Dt = −∇·v = 6 /s inside: 0.012 per step; over all particles,
    // the surface ones not counted, 0.0075: 7.5 times the tolerance.
    assert!(before > 5.0 * d.divergence_tolerance, "{before}");
    let v0 = bed.p.v.clone();
    let (mut view, pairs, ratio, s) = bed.sph();
    dfsph::compute_factors(&view, pairs, &mut s.factor);
    let iterations = dfsph::correct_divergence(&mut view, &d, pairs, ratio, s, dt);
    assert!(
        iterations > 0 && iterations < d.max_iterations,
        "{iterations}"
    );
    let after = divergence_error(&mut bed, dt);
    assert!(after <= d.divergence_tolerance, "{before} → {after}");
    // Pressure only pushes: κ ≥ 0 everywhere, and the block slows down.
    assert!(bed.p.kappa_divergence.iter().all(|&k| k >= 0.0));
    let speed = |v: &[Vec3]| v.iter().map(|v| v.length()).sum::<f32>();
    assert!(speed(&bed.p.v) < speed(&v0));
    let (p0, p1) = (momentum(&bed.p.mass, &v0), momentum(&bed.p.mass, &bed.p.v));
    let dv: Vec<Vec3> = bed.p.v.iter().zip(&v0).map(|(a, b)| *a - *b).collect();
    let scale = momentum_scale(&bed.p.mass, &dv);
    assert!(scale > 0.0);
    for a in 0..3 {
        assert!(
            (p1[a] - p0[a]).abs() <= 1e-5 * scale,
            "axis {a}: {p0:?} → {p1:?}"
        );
    }
}

/// An expanding block (`v = +k x`) has nothing to correct: liquid pulls
/// nothing (κ ≥ 0), so the solve leaves every velocity as it was.
#[test]
fn the_divergence_solve_does_not_pull_an_expanding_block() {
    let dt = 2e-3;
    let mut bed = block(8, 1.0, |x| 2.0 * x);
    let v0 = bed.p.v.clone();
    let d = solver();
    let (mut view, pairs, ratio, s) = bed.sph();
    dfsph::compute_factors(&view, pairs, &mut s.factor);
    dfsph::correct_divergence(&mut view, &d, pairs, ratio, s, dt);
    assert_eq!(bed.p.v, v0);
    assert!(bed.p.kappa_divergence.iter().all(|&k| k == 0.0));
}

/// A block at 97% of the lattice spacing is compressed by about 9%; the
/// density solve leaves a predicted mean compression below its
/// tolerance (recomputed here from the velocities it leaves), reports
/// that error, conserves momentum and reports a non-negative pressure
/// `p = κ ρ₀ ρ̂²`.
#[test]
fn the_density_solve_leaves_the_predicted_error_below_tolerance() {
    let dt = 1e-3;
    let mut bed = block(8, 0.97, |_| Vec3::ZERO);
    let middle = bed.ws.ratio.iter().cloned().fold(0.0, f32::max);
    assert!(middle > 1.08, "compressed to {middle}");
    let d = solver();
    let before = predicted_compression(&mut bed, dt);
    // 0.041: the inside at 9%, the surface not compressed.
    assert!(before > 50.0 * d.density_tolerance, "{before}");
    let params = bed.params.clone();
    let (mut view, pairs, ratio, s) = bed.sph();
    dfsph::compute_factors(&view, pairs, &mut s.factor);
    let (iterations, reported) =
        dfsph::correct_density(&mut view, &params, &d, pairs, ratio, s, dt);
    assert!(iterations < d.max_iterations, "{iterations} iterations");
    let after = predicted_compression(&mut bed, dt);
    assert!(after <= d.density_tolerance, "{before} → {after}");
    assert!(
        (after - reported).abs() <= 1e-6,
        "{after} vs reported {reported}"
    );
    let total = momentum(&bed.p.mass, &bed.p.v);
    let scale = momentum_scale(&bed.p.mass, &bed.p.v);
    assert!(scale > 0.0);
    for (a, t) in total.iter().enumerate() {
        assert!(t.abs() <= 1e-5 * scale, "axis {a}: Σ m v = {total:?}");
    }
    for i in 0..bed.p.len() {
        let (k, r) = (bed.p.kappa_density[i], bed.ws.ratio[i]);
        assert!(k >= 0.0);
        let want = k * 1000.0 * r * r;
        assert!((bed.p.pressure[i] - want).abs() <= 1e-5 * want.max(1.0));
    }
    // The centre is pushed apart: particles move away from it.
    let centre = Vec3::splat(0.5);
    let outward: f32 = (0..bed.p.len())
        .map(|i| bed.p.v[i].dot(bed.p.x[i] - centre))
        .sum();
    assert!(outward > 0.0);
}

/// A block on the lattice at rest is nowhere compressed (the lattice sum
/// is just under one, the surface far under): neither solve pushes, every
/// velocity stays exactly zero, and so does the pressure.
#[test]
fn liquid_at_rest_density_gets_no_pressure() {
    let dt = 2e-3;
    let mut bed = block(8, 1.0, |_| Vec3::ZERO);
    assert!(bed.ws.ratio.iter().all(|&r| r <= 1.0));
    let params = bed.params.clone();
    let d = solver();
    let (mut view, pairs, ratio, s) = bed.sph();
    dfsph::compute_factors(&view, pairs, &mut s.factor);
    dfsph::correct_divergence(&mut view, &d, pairs, ratio, s, dt);
    let (_, err) = dfsph::correct_density(&mut view, &params, &d, pairs, ratio, s, dt);
    assert_eq!(err, 0.0);
    assert!(bed.p.v.iter().all(|v| *v == Vec3::ZERO));
    assert!(bed.p.pressure.iter().all(|&p| p == 0.0));
}

/// The DFSPH factor of an interior lattice particle is
/// `1/(|Σ_j V_j ∇W_ij|² + Σ_j |V_j ∇W_ij|²)` ([BK17] eq. (8)), where the
/// first sum vanishes by symmetry: `1/Σ_j |V_j ∇W_ij|²`, computed here
/// from the kernel directly.
#[test]
fn the_factor_of_an_interior_particle_is_that_of_the_lattice() {
    let mut bed = block(7, 1.0, |_| Vec3::ZERO);
    let d = bed.params.spacing();
    let v = bed.p.mass[0] / 1000.0;
    let mut s2 = 0.0f64;
    for i in -2i32..=2 {
        for j in -2i32..=2 {
            for k in -2i32..=2 {
                let x = Vec3::new(i as f32, j as f32, k as f32) * d;
                s2 += (bed.kernel.grad(x, x.length()) * v).length_squared() as f64;
            }
        }
    }
    let middle = 3 + 7 * (3 + 7 * 3);
    let (view, pairs, _, s) = bed.sph();
    dfsph::compute_factors(&view, pairs, &mut s.factor);
    let want = (1.0 / s2) as f32;
    let got = s.factor[middle];
    assert!(
        (got - want).abs() <= 1e-4 * want,
        "α = {got}, lattice {want}"
    );
}

/// A slab of water moving into the floor at 0.5 m/s: the divergence
/// solve, through the boundary terms, stops its bottom layer's approach
/// (the error below tolerance), and the push it gets is the floor's
/// reaction: the slab's momentum change is `−Δt` times the force
/// `sph::boundary_forces` reports on the floor (Newton's third law), and
/// no other body gets any.
#[test]
fn the_floor_stops_liquid_moving_into_it_with_an_equal_reaction() {
    let dt = 2e-3;
    let mut params = params();
    params.solver = PressureSolver::Dfsph(solver());
    let d = params.spacing();
    let origin = Vec3::new(super::R + 20.0 * d, super::R, super::R + 20.0 * d);
    let x = lattice([6, 4, 6], d, origin);
    let mut p = water(&params, &x);
    p.v.fill(Vec3::new(0.0, -0.5, 0.0));
    let mut bed = super::Bed::boxed(params.clone(), p, &[]);
    let d = solver();
    let before = divergence_error(&mut bed, dt);
    assert!(before > 5.0 * d.divergence_tolerance, "{before}");
    let v0 = bed.p.v.clone();
    let (mut view, pairs, ratio, s) = bed.sph();
    dfsph::compute_factors(&view, pairs, &mut s.factor);
    dfsph::correct_divergence(&mut view, &d, pairs, ratio, s, dt);
    let mut force = vec![Vec3::ZERO; 6];
    crate::sph::boundary_forces(&view, &params, pairs, &mut force);
    let after = divergence_error(&mut bed, dt);
    assert!(after <= d.divergence_tolerance, "{before} → {after}");
    let (p0, p1) = (momentum(&bed.p.mass, &v0), momentum(&bed.p.mass, &bed.p.v));
    let gained = Vec3::new(
        (p1[0] - p0[0]) as f32,
        (p1[1] - p0[1]) as f32,
        (p1[2] - p0[2]) as f32,
    );
    assert!(gained.y > 0.0, "pushed up: {gained}");
    let floor = crate::boundary::CONTAINER_BODIES
        .iter()
        .position(|b| *b == crate::boundary::BodyKind::Floor)
        .unwrap();
    let reaction = -force[floor] * dt;
    assert!(
        (gained - reaction).length() <= 1e-3 * gained.length(),
        "{gained} vs {reaction}"
    );
    for (k, f) in force.iter().enumerate() {
        if k != floor {
            assert_eq!(*f, Vec3::ZERO, "body {k}");
        }
    }
}

/// The same slab at rest on the floor is at (just under) rest density
/// everywhere, the floor's layer included: no pressure, nothing moves.
#[test]
fn liquid_at_rest_on_the_floor_gets_no_pressure() {
    let dt = 2e-3;
    let mut params = params();
    params.solver = PressureSolver::Dfsph(solver());
    let d = params.spacing();
    let origin = Vec3::new(super::R + 20.0 * d, super::R, super::R + 20.0 * d);
    let x = lattice([6, 4, 6], d, origin);
    let p = water(&params, &x);
    let mut bed = super::Bed::boxed(params.clone(), p, &[]);
    assert!(bed.ws.ratio.iter().all(|&r| r <= 1.0));
    let d = solver();
    let (mut view, pairs, ratio, s) = bed.sph();
    dfsph::compute_factors(&view, pairs, &mut s.factor);
    dfsph::correct_divergence(&mut view, &d, pairs, ratio, s, dt);
    dfsph::correct_density(&mut view, &params, &d, pairs, ratio, s, dt);
    assert!(bed.p.v.iter().all(|v| *v == Vec3::ZERO));
    assert!(bed.p.pressure.iter().all(|&p| p == 0.0));
}
