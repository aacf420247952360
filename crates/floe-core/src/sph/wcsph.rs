//! Weakly compressible SPH, Becker & Teschner 2007 [BT07]: the simple reference.
//!
//! Pressure from the Tait equation `p_i = B ((ρ_i/ρ₀)^7 − 1)`, `B = ρ₀ c²/7`
//! ([BT07] eq. (6)), clamped at zero (no tensile pressure); the symmetric
//! pressure acceleration `−Σ_j m_j (p_i/ρ_i² + p_j/ρ_j²) ∇W_ij` and, against
//! boundary particles, `−ρ₀ Σ_b V_b (p_i/ρ_i²) ∇W_ib` (Akinci et al. 2012
//! eq. (10)) with the container's layer at `boundary::WALL_OFFSET`
//! ([`BOUNDARY_MIRROR`]). With the layer at one spacing this term had to
//! count the pressure twice: once, a 19k-particle dam break pushed tens of
//! thousands of particles through the walls; with the layer farther out,
//! once keeps them in (none clamped to 1 s, measured). Integration is
//! symplectic Euler; the time step is bounded by the speed of sound (see
//! [`crate::timestep`]).
//!
//! Reads: densities, masses, pair gradients. Writes: pressure, velocities.

use super::View;
use super::{rest_density, Pairs};
use crate::par::*;
use crate::params::{Params, WcsphParams};
use glam::Vec3;

/// How many times the boundary term counts `i`'s pressure: once, as in
/// [AIAT12] and the DFSPH solver. (Twice, its own and a mirrored one, held
/// the first layer at its lattice distance when the container's layer sat
/// at one spacing; with the layer at `boundary::WALL_OFFSET` once does, and
/// twice holds it 1.2–1.3 d away.)
pub const BOUNDARY_MIRROR: f32 = 1.0;

/// Tait pressures, then `v += Δt a_pressure`. `accel` is scratch.
pub fn apply_pressure(
    p: &mut View,
    params: &Params,
    w: &WcsphParams,
    pairs: Pairs,
    ratio: &[f32],
    accel: &mut Vec<Vec3>,
    dt: f32,
) {
    let c2 = w.speed_of_sound * w.speed_of_sound;
    {
        let View {
            pressure,
            material,
            held_compression,
            ..
        } = &mut *p;
        pressure.par_iter_mut().enumerate().for_each(|(i, pi)| {
            let rho0 = params.materials[material[i] as usize].fluid.density;
            let ratio = ratio[i] / (1.0 + held_compression[i]);
            *pi = (rho0 * c2 / 7.0 * (ratio.powi(7) - 1.0)).max(0.0);
        });
    }
    accel.resize(p.len(), Vec3::ZERO);
    {
        let pr = &*p;
        accel
            .par_iter_mut()
            .enumerate()
            .with_min_len(256)
            .for_each(|(i, a)| {
                if pairs.rigid[i] {
                    *a = Vec3::ZERO;
                    return;
                }
                let pi = pr.pressure[i] / (pr.density[i] * pr.density[i]);
                let rho0 = rest_density(pr, params, i);
                // gw = (m_j/ρ₀_i) ∇W_ij; the boundary sum already holds V_b.
                let mut sum = pairs.boundary_grad_sum[i] * (BOUNDARY_MIRROR * rho0 * pi);
                let r = pairs.fluid.range(i);
                for (gw, &j) in pairs.fluid_grad[r.clone()].iter().zip(pairs.fluid.of(i)) {
                    let j = j as usize;
                    // A rigid sample mirrors i's pressure, as the boundary does.
                    let pj = if pairs.rigid[j] {
                        pi
                    } else {
                        pr.pressure[j] / (pr.density[j] * pr.density[j])
                    };
                    sum += *gw * (rho0 * (pi + pj));
                }
                *a = -sum;
            });
    }
    p.v.par_iter_mut()
        .zip(accel.par_iter())
        .for_each(|(v, a)| *v += *a * dt);
}
