//! Stage 7 of the step (docs/design.md §2), first half: the final motion and the
//! container guard. The solid's contacts follow in [`crate::contact`].
//!
//! Liquid particles move by `x += Δt v_SPH` (symplectic Euler: the
//! velocities are already the end-of-step ones). With a solid, each
//! particle blends the two results from the same start state by its weight
//! β (paper eqs. (2)(3)): `v = β v_SPH + (1 − β) v_SM`,
//! `x = β (x + Δt v_SPH) + (1 − β) x_SM`, in both coupling modes.
//!
//! The guard is a safety net, not the boundary model: boundary particles keep
//! the liquid in. A particle whose centre would pass the container's wall
//! layer (the box `[min − r, max + r]` through the boundary particles'
//! centres) is put back on it with its outward velocity removed, and counted;
//! a count above zero means the time step or resolution is too coarse for the
//! flow, and it is reported in the stats (`clamped`).
//!
//! Reads: velocities, β, the shape-matching result. Writes: positions and
//! velocities.

use crate::par::*;
use crate::params::Params;
use glam::Vec3;

/// Move every particle (positions `x`, velocities `v`, blend weights
/// `beta`) to the end of the step; `sm` is `(x_SM, v_SM)` when there is a
/// solid. Returns how many particles the guard had to stop.
pub fn advance_positions(
    x: &mut [Vec3],
    v: &mut [Vec3],
    beta: &[f32],
    params: &Params,
    sm: Option<(&[Vec3], &[Vec3])>,
    dt: f32,
) -> u32 {
    let r = params.particle_radius;
    let lo = params.container_min - Vec3::splat(r);
    let hi = params.container_max + Vec3::splat(r);
    x.par_iter_mut()
        .zip(v.par_iter_mut())
        .enumerate()
        .map(|(i, (x, v))| {
            let mut next = *x + *v * dt;
            if let Some((xs, vs)) = sm {
                let b = beta[i];
                if b < 1.0 {
                    next = next * b + xs[i] * (1.0 - b);
                    *v = *v * b + vs[i] * (1.0 - b);
                }
            }
            let mut hit = false;
            for a in 0..3 {
                if next[a] < lo[a] {
                    next[a] = lo[a];
                    v[a] = v[a].max(0.0);
                    hit = true;
                } else if next[a] > hi[a] {
                    next[a] = hi[a];
                    v[a] = v[a].min(0.0);
                    hit = true;
                }
            }
            *x = next;
            hit as u32
        })
        .sum()
}
