//! Stage 2, `density.rs`: `ρ_i = Σ_j m_j W_ij + ρ₀ Σ_b V_b W_ib`.

use super::{lattice, params, particles, water, Bed, R};
use crate::params::Material;
use crate::particles::Phase;
use glam::Vec3;

/// An isolated particle sees itself only: `ρ = m W(0)`, and the pair
/// cache has nothing for it (no neighbour, no boundary, no gradient sum).
#[test]
fn an_isolated_particle_has_its_own_share_only() {
    let params = params();
    let bed = Bed::free(params.clone(), water(&params, &[Vec3::splat(0.5)]));
    let m = bed.p.mass[0];
    assert_eq!(bed.p.density[0], m * bed.kernel.w_zero());
    assert!((bed.ws.ratio[0] - bed.p.density[0] / 1000.0).abs() <= 1e-7);
    // W(0) = 8/(π h³): the particle's mass spread over the support.
    let h = 4.0 * R;
    let w0 = 8.0 / (std::f32::consts::PI * h * h * h);
    assert!((bed.kernel.w_zero() - w0).abs() <= 1e-6 * w0);
    assert_eq!(bed.ws.cache.boundary_weight[0], 0.0);
    assert_eq!(bed.ws.cache.boundary_grad_sum[0], Vec3::ZERO);
    assert_eq!(bed.ws.cache.neighbour_count[0], 0);
}

/// Brute force: the density of every particle, summed over every particle
/// and boundary particle of the bed (no neighbour lists).
fn brute_density(bed: &Bed) -> Vec<f32> {
    let p = &bed.p;
    let k = &bed.kernel;
    (0..p.len())
        .map(|i| {
            let rho0 = bed.params.materials[p.material[i] as usize].fluid.density;
            let liquid: f64 = (0..p.len())
                .map(|j| p.mass[j] as f64 * k.w((p.x[i] - p.x[j]).length()) as f64)
                .sum();
            let wall: f64 = (0..bed.boundary.x.len())
                .map(|b| {
                    let r = (p.x[i] - bed.boundary.pressure_x[b]).length();
                    bed.boundary.volume[b] as f64 * k.w(r) as f64
                })
                .sum();
            (liquid + rho0 as f64 * wall) as f32
        })
        .collect()
}

/// In the middle of a lattice of spacing 2r with masses `ρ₀ (2r)³`, the
/// density is ρ₀ up to the cubic spline's lattice error: at `h = 2d`,
/// `d³ Σ_j W(x_j)` over the lattice is 1 − 2.75·10⁻⁵ (summed in f64 by
/// hand), so the tolerance is 1·10⁻⁴ (that, and f32 round-off). Every
/// density, interior or not, is the brute-force sum over all particles.
#[test]
fn the_middle_of_a_lattice_is_at_rest_density() {
    let params = params();
    let d = params.spacing();
    let x = lattice([7, 7, 7], d, Vec3::splat(0.4));
    let bed = Bed::free(params, water(&super::params(), &x));
    let middle = 3 + 7 * (3 + 7 * 3);
    assert_eq!(bed.p.x[middle], Vec3::splat(0.4 + 3.0 * d));
    let ratio = bed.ws.ratio[middle];
    assert!((ratio - 1.0).abs() < 1e-4, "ρ/ρ₀ = {ratio}");
    assert!(ratio < 1.0, "the lattice sum is just below 1: {ratio}");
    // The 26 lattice neighbours closer than h = 2d (not those at 2d).
    assert_eq!(bed.ws.cache.neighbour_count[middle], 26);
    for (i, b) in brute_density(&bed).iter().enumerate() {
        let got = bed.p.density[i];
        assert!((got - b).abs() <= 1e-5 * b, "particle {i}: {got} vs {b}");
    }
    // A corner particle: its own share d³ W(0) = 1/π and about an eighth
    // of the rest (0.61 measured).
    let corner = bed.ws.ratio[0];
    assert!(
        corner > 1.0 / std::f32::consts::PI && corner < 0.65,
        "corner ρ/ρ₀ = {corner}"
    );
}

/// Translating every particle changes no density (beyond round-off).
#[test]
fn density_is_invariant_under_translation() {
    let params = params();
    let d = params.spacing();
    // An irregular cloud: a lattice with a deterministic jitter.
    let mut x = lattice([6, 5, 4], d, Vec3::new(0.3, 0.3, 0.3));
    for (k, p) in x.iter_mut().enumerate() {
        let t = k as f32;
        *p += Vec3::new((t * 1.7).sin(), (t * 2.3).cos(), (t * 0.7).sin()) * (0.3 * d);
    }
    let a = Bed::free(params.clone(), water(&params, &x));
    let shift = Vec3::new(0.123, -0.071, 0.219);
    let moved: Vec<Vec3> = x.iter().map(|p| *p + shift).collect();
    let b = Bed::free(params.clone(), water(&params, &moved));
    for i in 0..x.len() {
        let (ra, rb) = (a.p.density[i], b.p.density[i]);
        assert!((ra - rb).abs() <= 2e-5 * ra, "particle {i}: {ra} vs {rb}");
    }
}

/// A lattice resting on the floor (its first layer one radius above the
/// container's floor, as `Setup` samples it) is at rest density in that
/// first layer too: the floor's boundary particles stand in for the
/// missing layers ([AIAT12] eq. (6), calibrated in `boundary.rs`; its own
/// test allows 2·10⁻³). The boundary's share is what the
/// liquid lacks, and the pair cache's `Σ_b V_b W_ib` is that share.
#[test]
fn a_particle_on_a_flat_floor_is_near_rest_density() {
    let params = params();
    let d = params.spacing();
    // 9 × 5 × 9 particles from the floor, on the lattice `Setup` samples
    // (from r, spacing d), around x = z = 0.49.
    let origin = Vec3::new(R + 20.0 * d, R, R + 20.0 * d);
    let x = lattice([9, 5, 9], d, origin);
    let bed = Bed::boxed(params.clone(), water(&params, &x), &[]);
    // The bottom layer's middle particle, and the same one in free space.
    let i = 4 + 9 * 4 * 5;
    assert!((bed.p.x[i] - Vec3::new(0.49, R, 0.49)).length() < 1e-6);
    let ratio = bed.ws.ratio[i];
    // Measured 0.99997: the floor's volumes are scaled to the lattice's
    // own sum, so it is as close to one as the middle of a lattice.
    assert!((ratio - 1.0).abs() < 1e-4, "ρ/ρ₀ on the floor = {ratio}");
    let free = Bed::free(params.clone(), water(&params, &x));
    let alone = free.ws.ratio[i];
    // The half lattice alone: 0.85 (the particle's own share is 1/π).
    assert!(alone < 0.9, "without the floor: {alone}");
    let share = bed.ws.cache.boundary_weight[i];
    assert!(
        (alone + share - ratio).abs() < 1e-5,
        "{alone} + {share} vs {ratio}"
    );
    // The floor pushes up: Σ_b V_b ∇W_ib points from i to the floor, down.
    let g = bed.ws.cache.boundary_grad_sum[i];
    assert!(g.y < 0.0 && g.x.abs() < 1e-3 * g.y.abs(), "{g}");
    for (k, b) in brute_density(&bed).iter().enumerate() {
        let got = bed.p.density[k];
        assert!((got - b).abs() <= 1e-5 * b, "particle {k}: {got} vs {b}");
    }
}

/// The ratio is to each particle's own material: a wax lattice (900 kg/m³)
/// beside a water one has ratio ≈ 1 inside, density ≈ 900.
#[test]
fn the_ratio_is_to_each_particles_own_rest_density() {
    let mut params = params();
    params.materials.push(Material::wax());
    let d = params.spacing();
    let x = lattice([5, 5, 5], d, Vec3::splat(0.3));
    let bed = Bed::free(
        params.clone(),
        particles(&params, &x, 1, Phase::Liquid, 80.0),
    );
    let middle = 2 + 5 * (2 + 5 * 2);
    assert!((bed.ws.ratio[middle] - 1.0).abs() < 1e-4);
    assert!((bed.p.density[middle] - 900.0).abs() < 0.1);
    for i in 0..x.len() {
        assert!((bed.ws.ratio[i] * 900.0 - bed.p.density[i]).abs() < 1e-3);
    }
}

/// The cached pair gradients are `(m_j/ρ₀_i) ∇W_ij`, antisymmetric
/// between the two rows of a pair, and sum to zero around an interior
/// lattice particle.
#[test]
fn the_pair_cache_holds_scaled_antisymmetric_gradients() {
    let params = params();
    let d = params.spacing();
    let x = lattice([5, 5, 5], d, Vec3::splat(0.3));
    let bed = Bed::free(params.clone(), water(&params, &x));
    let (lists, grads) = (&bed.ws.fluid, &bed.ws.cache.fluid_grad);
    let v = bed.p.mass[0] / 1000.0;
    let middle = 2 + 5 * (2 + 5 * 2);
    let (mut sum, mut size) = (Vec3::ZERO, 0.0);
    for i in 0..x.len() {
        for (g, &j) in grads[lists.range(i)].iter().zip(lists.of(i)) {
            let off = x[i] - x[j as usize];
            let want = bed.kernel.grad(off, off.length()) * v;
            assert!((*g - want).length() <= 1e-6 * want.length().max(1e-3));
            // The same pair seen from j.
            let back = lists.of(j as usize).iter().position(|&k| k as usize == i);
            let back = grads[lists.range(j as usize)][back.unwrap()];
            assert!((*g + back).length() <= 1e-6 * g.length().max(1e-3));
            if i == middle {
                sum += *g;
                size += g.length();
            }
        }
    }
    // Zero to f32 round-off of the 26 terms.
    assert!(sum.length() < 1e-5 * size, "Σ V_j ∇W_ij = {sum} of {size}");
}
