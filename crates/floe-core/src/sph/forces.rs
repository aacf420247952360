//! Non-pressure forces of the liquid: gravity, viscosity and surface
//! tension ([`super::surface_tension`]).
//!
//! Viscosity uses the SPH Laplacian of Morris, Fox & Zhu 1997 [MFZ97]
//! (eq. (8) there, in the 3D form of SPlisHSPlasH's "standard" model):
//!
//! `a_i = 2 (d + 2) ν Σ_j (m_j/ρ_j) (v_ij · x_ij) / (|x_ij|² + 0.01 h²) ∇W_ij`
//!
//! with `d = 3`, `ν = μ/ρ₀` the kinematic viscosity of `i`'s material from the
//! dynamic viscosity `μ` (Pa·s) the scene gives. It is the physical viscous
//! term: it conserves linear momentum and vanishes in rigid translation.
//! Walls are free-slip (no viscous boundary term).
//!
//! XSPH (Monaghan 1989 [Mon89]): after the forces, each velocity is pulled
//! towards its neighbours' by `v_i += ε Σ_j (m_j/ρ_j)(v_j − v_i) W_ij`, a
//! momentum-conserving, dissipative smoothing. At a particle spacing of
//! centimetres water's viscosity (10⁻⁶ m²/s) damps nothing, so without it a
//! column released from a lattice sloshes for ever; ε = 0.02 lets it settle
//! within a second and slows a dam-break front by under 2%. The pull of a
//! solid particle (a moving boundary sample) on the liquid has its reaction
//! in coupled mode: `−m_i Δv_i` per pair, handed to shape matching with the
//! pressure force ([`super::solid_forces`]). Without it a spinning ice cube
//! melting in zero gravity lost 2.1% of its angular momentum in 1 s to the
//! meltwater it dragged along; with it 1.35%, which is XSPH damping the
//! turning meltwater by itself: it is not central.
//!
//! Reads: positions, velocities, masses, densities, pair gradients.
//! Writes: velocities (`v += Δt a`, then XSPH).

use super::View;
use super::{rest_density, surface_tension, Pairs, Scratch};
use crate::kernel::CubicSpline;
use crate::par::*;
use crate::params::{Coupling, Params};
use glam::Vec3;

/// `v += Δt (g + a_viscous)` for every particle, then XSPH; `s.accel` is
/// scratch, `s.xsph_reaction` gets XSPH's force per unit mass (m/s²) on
/// each moving boundary sample that is not pinned, in coupled mode (zero
/// otherwise).
pub fn apply(
    p: &mut View,
    params: &Params,
    kernel: &CubicSpline,
    pairs: Pairs,
    s: &mut Scratch,
    dt: f32,
) {
    viscosity_and_gravity(p, params, pairs, &mut s.accel, dt);
    let tension = surface_tension::active(params);
    if tension {
        surface_tension::apply(p, params, kernel, pairs, &s.liquid, &mut s.surface, dt);
    }
    let (accel, reaction) = (&mut s.accel, &mut s.xsph_reaction);
    reaction.clear();
    reaction.resize(p.len(), Vec3::ZERO);
    if params.xsph > 0.0 || tension {
        let react = params.coupling == Coupling::Coupled;
        let reaction = react.then_some((reaction, dt));
        let extra = tension.then_some((&s.surface.damping[..], &s.surface.normal[..]));
        xsph(p, params.xsph, extra, kernel, pairs, accel, reaction);
    }
    if params.wall_friction > 0.0 {
        wall_friction(p, params.wall_friction, pairs, dt);
    }
}

/// Drag towards the (static) walls' velocity, implicit in time:
/// `v_i ← v_i / (1 + Δt k s_i)` with `s_i = Σ_b V_b W_ib`, which is 0 away
/// from walls and about 0.15 for a particle resting on one.
fn wall_friction(p: &mut View, k: f32, pairs: Pairs, dt: f32) {
    p.v.par_iter_mut()
        .zip(pairs.boundary_weight.par_iter())
        .zip(pairs.rigid.par_iter())
        .for_each(|((v, &s), &rigid)| {
            if s > 0.0 && !rigid {
                *v /= 1.0 + dt * k * s;
            }
        });
}

/// `v_i += ε Σ_j (m_j/ρ_j)(v_j − v_i) W_ij`, from the velocities before
/// it, plus the capillary damping (`extra = (e, n)`, [`surface_tension`]):
/// `Σ_j (e_i + e_j)/2 (m_j/ρ_j) ((v_j − v_i)·n_i) n_i W_ij` over the moving
/// neighbours, the relative velocity along `i`'s normal. With
/// `reaction = (out, Δt)`, each moving boundary sample `j` that is not
/// pinned gets the reaction of its liquid neighbours' pull,
/// `out_j = ε Σ_i (m_i/ρ_j)(v_i − v_j) W_ij / Δt` (gathered over its own
/// row: deterministic).
fn xsph(
    p: &mut View,
    eps: f32,
    extra: Option<(&[f32], &[Vec3])>,
    kernel: &CubicSpline,
    pairs: Pairs,
    delta: &mut Vec<Vec3>,
    reaction: Option<(&mut Vec<Vec3>, f32)>,
) {
    delta.resize(p.len(), Vec3::ZERO);
    {
        let pr = &*p;
        if let Some((out, dt)) = reaction {
            out.par_iter_mut()
                .enumerate()
                .with_min_len(256)
                .for_each(|(j, a)| {
                    if !pairs.rigid[j] || pr.pinned[j] {
                        return;
                    }
                    let (xj, vj) = (pr.x[j], pr.v[j]);
                    let mut sum = Vec3::ZERO;
                    for &i in pairs.fluid.of(j) {
                        let i = i as usize;
                        if !pairs.rigid[i] {
                            let w = kernel.w((xj - pr.x[i]).length());
                            sum += (pr.v[i] - vj) * (pr.mass[i] * w);
                        }
                    }
                    *a = sum * (eps / (pr.density[j] * dt));
                });
        }
        delta
            .par_iter_mut()
            .enumerate()
            .with_min_len(256)
            .for_each(|(i, d)| {
                *d = Vec3::ZERO;
                if pairs.rigid[i] {
                    return;
                }
                let (xi, vi) = (pr.x[i], pr.v[i]);
                let (mut sum, mut normal) = (Vec3::ZERO, 0.0);
                for &j in pairs.fluid.of(i) {
                    let j = j as usize;
                    let w = kernel.w((xi - pr.x[j]).length());
                    let dv = pr.v[j] - vi;
                    sum += dv * (pr.mass[j] / pr.density[j] * w);
                    if let Some((e, n)) = extra {
                        if !pairs.rigid[j] {
                            let e = 0.5 * (e[i] + e[j]);
                            normal += n[i].dot(dv) * (pr.mass[j] / pr.density[j] * w * e);
                        }
                    }
                }
                *d = sum * eps + extra.map_or(Vec3::ZERO, |(_, n)| n[i] * normal);
            });
    }
    p.v.par_iter_mut()
        .zip(delta.par_iter())
        .for_each(|(v, d)| *v += *d);
}

fn viscosity_and_gravity(
    p: &mut View,
    params: &Params,
    pairs: Pairs,
    accel: &mut Vec<Vec3>,
    dt: f32,
) {
    let g = params.gravity;
    let viscous = params.materials.iter().any(|m| m.fluid.viscosity > 0.0);
    if !viscous {
        p.v.par_iter_mut()
            .zip(pairs.rigid.par_iter())
            .for_each(|(v, &rigid)| {
                if !rigid {
                    *v += g * dt
                }
            });
        return;
    }
    let h2 = params.support() * params.support();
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
                let rho0 = rest_density(pr, params, i);
                let nu = params.materials[pr.material[i] as usize].fluid.viscosity / rho0;
                let (xi, vi) = (pr.x[i], pr.v[i]);
                let mut sum = Vec3::ZERO;
                let r = pairs.fluid.range(i);
                for (gw, &j) in pairs.fluid_grad[r.clone()].iter().zip(pairs.fluid.of(i)) {
                    let j = j as usize;
                    let xij = xi - pr.x[j];
                    let vij = vi - pr.v[j];
                    // gw = (m_j/ρ₀_i) ∇W_ij, so m_j/ρ_j ∇W_ij = gw ρ₀_i/ρ_j.
                    sum += *gw
                        * (rho0 / pr.density[j] * vij.dot(xij)
                            / (xij.length_squared() + 0.01 * h2));
                }
                *a = g + sum * (10.0 * nu);
            });
    }
    p.v.par_iter_mut()
        .zip(accel.par_iter())
        .for_each(|(v, a)| *v += *a * dt);
}
