//! Stage 2 of the step (docs/design.md §2): SPH density, with boundary contributions.
//!
//! `ρ_i = Σ_j m_j W_ij + ρ₀ Σ_b V_b W_ib` over liquid neighbours `j` (the
//! particle itself included) and boundary particles `b` with their volume
//! `V_b` ([AIAT12] eq. (6)).
//!
//! Positions do not change until the end of the step, so the stage also
//! evaluates, once, everything the solver's passes need from the kernel
//! ([`PairCache`]): the scaled gradient `V_j ∇W_ij` of every liquid pair, and
//! per particle the boundary sums `Σ_b V_b ∇W_ib` and `Σ_b V_b W_ib` (the
//! boundary is static, so inside the solver it enters only through them),
//! and the neighbour count the heat stage's exposed-area estimate uses.
//!
//! Reads ([`View`]): positions, masses, materials, neighbour lists,
//! boundary. Writes: densities, the density ratios `ρ_i/ρ₀`, the pair cache.

use crate::boundary::Boundary;
use crate::kernel::CubicSpline;
use crate::neighbors::{NeighborLists, Neighbours};
use crate::par::*;
use crate::params::Material;
use crate::particles::Particles;
use glam::Vec3;

/// Kernel values of one step, reused by every pass of the solvers.
#[derive(Clone, Debug, Default)]
pub struct PairCache {
    /// `V_j ∇W_ij`, `V_j = m_j/ρ₀_i`, parallel to the liquid neighbour list (1/m).
    pub fluid_grad: Vec<Vec3>,
    /// `∇W_ib`, parallel to the boundary neighbour list (1/m⁴).
    pub boundary_grad: Vec<Vec3>,
    /// `Σ_b V_b ∇W_ib` per particle (1/m).
    pub boundary_grad_sum: Vec<Vec3>,
    /// `Σ_b V_b W_ib` per particle: the boundary's share of `ρ_i/ρ₀`.
    pub boundary_weight: Vec<f32>,
    /// Neighbours (liquid, solid and boundary) closer than
    /// [`EXPOSURE_RADIUS`] × h, for the exposed-area estimate of the heat
    /// stage. Slightly inside the support so that lattice points at exactly
    /// `h` are never counted by round-off.
    pub neighbour_count: Vec<u32>,
}

impl PairCache {
    /// True when the liquid pairs' gradients of `fluid` are in the cache.
    pub fn has_gradients(&self, fluid: &NeighborLists) -> bool {
        self.fluid_grad.len() == fluid.pairs()
    }
}

/// The radius, as a fraction of the support, within which neighbours count
/// for the exposed-area estimate.
pub const EXPOSURE_RADIUS: f32 = 0.999;

/// What the stage reads of the particles, and the field it writes.
pub struct View<'a> {
    pub x: &'a [Vec3],
    pub mass: &'a [f32],
    pub material: &'a [u16],
    pub density: &'a mut [f32],
}

impl<'a> View<'a> {
    /// The stage's view of `p`.
    pub fn of(p: &'a mut Particles) -> Self {
        Self {
            x: &p.x,
            mass: &p.mass,
            material: &p.material,
            density: &mut p.density,
        }
    }
}

/// Compute densities (kg/m³) into `p.density`, ratios `ρ/ρ₀` into `ratio`,
/// and the pair cache, its liquid pairs' gradients only when `gradients`
/// (else they are dropped).
#[allow(clippy::too_many_arguments)]
pub fn compute(
    p: View,
    materials: &[Material],
    boundary: &Boundary,
    kernel: &CubicSpline,
    lists: Neighbours,
    ratio: &mut Vec<f32>,
    cache: &mut PairCache,
    gradients: bool,
) {
    let Neighbours {
        fluid,
        boundary: near_boundary,
    } = lists;
    let n = p.x.len();
    ratio.resize(n, 0.0);
    if gradients {
        cache.fluid_grad.resize(fluid.pairs(), Vec3::ZERO);
    } else {
        cache.fluid_grad = Vec::new();
    }
    cache
        .boundary_grad
        .resize(near_boundary.pairs(), Vec3::ZERO);
    cache.boundary_grad_sum.resize(n, Vec3::ZERO);
    cache.boundary_weight.resize(n, 0.0);
    cache.neighbour_count.resize(n, 0);
    let near = EXPOSURE_RADIUS * kernel.support();
    let View {
        x,
        mass,
        material,
        density,
    } = p;
    density
        .par_iter_mut()
        .zip(ratio.par_iter_mut())
        .zip(
            cache
                .boundary_grad_sum
                .par_iter_mut()
                .zip(cache.boundary_weight.par_iter_mut()),
        )
        .zip(cache.neighbour_count.par_iter_mut())
        .zip(
            fluid
                .par_rows_mut(&mut cache.fluid_grad)
                .zip(near_boundary.par_rows_mut(&mut cache.boundary_grad)),
        )
        .enumerate()
        .with_min_len(128)
        .for_each(
            |(i, ((((rho, ratio), (bgrad_sum, bweight)), count), (grads, bgrads)))| {
                let mut close = 0;
                let xi = x[i];
                let rho0 = materials[material[i] as usize].fluid.density;
                let inv_rho0 = 1.0 / rho0;
                let mut sum = mass[i] * kernel.w_zero();
                if gradients {
                    for (g, &j) in grads.iter_mut().zip(fluid.of(i)) {
                        let d = xi - x[j as usize];
                        let len = d.length();
                        let m = mass[j as usize];
                        sum += m * kernel.w(len);
                        close += (len < near) as u32;
                        *g = kernel.grad(d, len) * (m * inv_rho0);
                    }
                } else {
                    for &j in fluid.of(i) {
                        let len = (xi - x[j as usize]).length();
                        sum += mass[j as usize] * kernel.w(len);
                        close += (len < near) as u32;
                    }
                }
                let (mut wsum, mut gsum) = (0.0, Vec3::ZERO);
                for (g, &b) in bgrads.iter_mut().zip(near_boundary.of(i)) {
                    let b = b as usize;
                    close += ((xi - boundary.x[b]).length() < near) as u32;
                    let d = xi - boundary.pressure_x[b];
                    let len = d.length();
                    *g = kernel.grad(d, len);
                    wsum += boundary.volume[b] * kernel.w(len);
                    gsum += *g * boundary.volume[b];
                }
                *count = close;
                *bgrad_sum = gsum;
                *bweight = wsum;
                *rho = sum + rho0 * wsum;
                *ratio = *rho * inv_rho0;
            },
        );
}
