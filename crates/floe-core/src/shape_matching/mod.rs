//! Stage 6 of the step (docs/design.md §2): shape matching (Müller et al. 2005
//! [MHTG05]; paper §2.3) gives every solid particle `v_SM` and `x_SM`.
//!
//! Per cluster (in parallel): the weighted centre `c`, the moment matrix
//! `A = Σ w_j (x_j − c)(x⁰_j − c⁰)ᵀ` and its rotational part `R`, found
//! from the cluster's last rotation by [MBCM16]'s iteration with a Newton
//! step near the answer ([`crate::rotation`]: always a proper rotation,
//! also for an inverted cluster). The goals are
//! `g_j = R (x⁰_j − c⁰) + c`. `R` comes from `A` itself, not from
//! `A A_qq⁻¹`: only then is `Σ w (x − c) × (g − x) = 0`, i.e. matching does
//! not spin the cluster.
//!
//! Per particle (in parallel, a fixed-order gather): the goal `g` and the
//! cluster's rigid velocity `u = v_c + ω_c × (x − c)` averaged over the
//! clusters it belongs to, then
//!
//! `v ← v + α_s (g − x)/δ + δ a + k_d (u − v)`,  `x ← x + δ v`,
//!
//! the paper's update (docs/design.md §1.3) with a damping term. With member
//! weights `w = m/n` ([`crate::solid`]) both averaged corrections change
//! neither linear nor angular momentum (a test), and since `x` moves by the
//! new velocity, `Σ m x × v` is kept exactly by the step.
//!
//! **Stiffness independent of the time step.** Applied once per step of
//! length `Δt`, a fixed α makes a beam sag by `∝ Δt² g / α`: the same ice
//! would soften whenever the CFL step grows. Here `α` is the stiffness per
//! reference sub-step `τ` (`Params::solid_substep`): a step is split into
//! `k = ⌈Δt/τ⌉` sub-steps of `δ = Δt/k ≤ τ`, each with
//! `α_s = α (δ/τ)²`. The static gap per cluster is then `τ² g / α` and the
//! spring rate `√α / τ`, whatever `Δt` (the cantilever test runs two time
//! steps). `k_d = 1 − e^{−ζ δ}` turns the material's damping rate `ζ` (1/s)
//! into the same damping per second at any `δ`.
//!
//! `a` is gravity, plus in coupled mode the liquid's force (its pressure,
//! and the reaction of XSPH's pull: [`crate::sph::solid_forces`]) taken by each cluster as a rigid body
//! (force and torque over its weights and inertia) and averaged like the
//! goals: the force the liquid puts on a few surface particles (large where
//! water is squeezed under a sinking cube) moves whole clusters instead of
//! flinging those particles out, and momentum is still exchanged exactly.
//! Pinned particles stay put. The stage resolves the solid's contacts
//! ([`crate::contact`], stage 7's solve) after every sub-step ([`substep`]), so a resting
//! solid has a static equilibrium.
//!
//! Options per material: linear goals (`(β A' + (1 − β) R)`, [MHTG05 §4.3])
//! and plasticity (a per-cluster plastic shape `S_p`, [MHTG05 §4.4]); see
//! `deformed_goal`. A rigid material skips its clusters: each piece moves
//! as one rigid body ([`project_rigid`], [`rigid_contacts`]; DECISIONS.md,
//! "Rigid ice").
//!
//! # Rooms
//! This file holds the stage, its scratch, its sub-steps and the
//! deformable sub-step; `fit` the cluster pass (the sums, the fit, the
//! deformed goal); `rigid` the rigid pieces.
//!
//! Layout, three passes per sub-step, each in parallel and in a fixed order:
//! every particle of the solid writes its terms of the cluster sums
//! ([`Moments`], 28 f64); every cluster adds its members' terms, fits its
//! rotation and writes its [`Fit`] (19 f64); every particle adds the fits
//! of its clusters and evaluates them once at its own position. Neither sum
//! reads a member's offset: the clusters' overlap (each particle is in ~60
//! at depth 2) costs one add of a few cache lines per membership. Before,
//! each cluster took a dozen products of every member's offsets and wrote
//! each member's gap and rigid velocity to member-aligned arrays for the
//! particle pass: 0.6× the speed on a resting 10k cube. (glam's SIMD
//! `Vec3A`/`Mat3A` in that older cluster pass made the step slower, 45 →
//! 60 ms: the conversions cost more than the lanes saved.)
//!
//! Reads: positions and start velocities ([`begin`]); of the particles,
//! masses, materials, pins and (a pinned rigid piece) positions; the
//! solid. Writes: the stage's `x_SM`, `v_SM` ([`Scratch`]), the solid's
//! warm-start rotations and plastic states.

use crate::boundary::Boundary;
use crate::contact;
use crate::neighbors::NeighborLists;
use crate::par::*;
use crate::params::Params;
use crate::particles::Particles;
use crate::solid::{Solid, SLOT};
use glam::Vec3;

mod fit;
mod rigid;

use fit::{match_clusters, Fit, LiquidMoments, Moments};
use rigid::{project_rigid, rigid_contacts};

/// The stage's result and scratch.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    /// `x_SM` (m), valid for particles in a cluster.
    pub x: Vec<Vec3>,
    /// `v_SM` (m/s), the same.
    pub v: Vec<Vec3>,
    /// Per particle of a cluster: its terms of the cluster sums
    /// ([`Moments`]); in coupled mode also those of the liquid's force.
    moments: Vec<Moments>,
    liquid_moments: Vec<LiquidMoments>,
    /// Per cluster slot, from the last match: its fit ([`Fit`]), and in
    /// coupled mode its rigid response to the liquid's force.
    fit: Vec<Fit>,
    liquid_fit: Vec<LiquidMoments>,
    /// `x_SM`, `v_SM` before the contact pass that [`rigid_contacts`]
    /// answers.
    before_x: Vec<Vec3>,
    before_v: Vec<Vec3>,
}

impl Scratch {
    /// Keep `x_SM`, `v_SM` as they are before a contact pass, for
    /// [`rigid_contacts`].
    pub fn before_contacts(&mut self) {
        self.before_x.clone_from(&self.x);
        self.before_v.clone_from(&self.v);
    }
}

/// How a step of length `dt` is split: `count` sub-steps of `delta` (s),
/// each with the stiffness scaled by `scale = (δ/τ)²`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SubSteps {
    pub count: u32,
    pub delta: f32,
    scale: f32,
}

impl SubSteps {
    /// The sub-steps of a step of `dt` (s): `⌈Δt/τ⌉` of equal length.
    pub fn of(params: &Params, dt: f32) -> Self {
        let tau = params.solid_substep;
        let k = (dt / tau).ceil().max(1.0);
        let delta = dt / k;
        Self {
            count: k as u32,
            delta,
            scale: (delta / tau).powi(2),
        }
    }
}

/// Contact passes per shape-matching sub-step when a material is rigid,
/// each answered by the rigid pieces ([`rigid_contacts`]): contacts
/// between pieces are resolved half each, so a stack needs a few. Three
/// 8³ cubes stacked on the floor, 10 s: with 4 passes their centres stay
/// within 0.46 mm and their fastest particle is at 3.8 cm/s (a contact's
/// residue of each sub-step), with 8 passes 0.22 mm and 1.5 cm/s at 1.6
/// times the cost (a single cube dropped flat rests with any).
const RIGID_CONTACT_PASSES: u32 = 4;

/// Stage 6 of a step of `dt` (s): from the step's start positions (the
/// particles') and velocities, shape matching in sub-steps of at most
/// `solid_substep`, each followed by the solid's contacts ([`contact`]),
/// so that a resting solid has a static equilibrium; rigid pieces answer
/// each contact pass as rigid bodies. Leaves `x_SM` and `v_SM` in `s`.
pub fn stage(
    p: &Particles,
    solid: &mut Solid,
    params: &Params,
    start: Start,
    dt: f32,
    s: &mut Scratch,
    contacts: &mut contact::Scratch,
) {
    let sub = SubSteps::of(params, dt);
    let rigid = params.has_rigid();
    let passes = if rigid { RIGID_CONTACT_PASSES } else { 1 };
    begin(&p.x, start.v0, solid, start.liquid.is_some(), s);
    for _ in 0..sub.count {
        substep(p, solid, params, start.liquid, sub, s);
        for _ in 0..passes {
            if rigid {
                s.before_contacts();
            }
            let around = contact::Around {
                boundary: start.boundary,
                solid,
                neighbours: start.neighbours,
            };
            let input = contact::Input::of(p);
            contact::resolve(input, params, around, &mut s.x, &mut s.v, contacts);
            if rigid {
                rigid_contacts(p, solid, params, s);
            }
        }
    }
}

/// What stage 6 reads besides the particles, the solid and the
/// parameters.
#[derive(Clone, Copy)]
pub struct Start<'a> {
    /// The step's start velocities (stage 5 changed the particles').
    pub v0: &'a [Vec3],
    /// Coupled mode: the liquid's force per unit mass on each particle
    /// (stage 5's).
    pub liquid: Option<&'a [Vec3]>,
    /// What the contacts after each sub-step push against.
    pub boundary: &'a Boundary,
    pub neighbours: &'a NeighborLists,
}

/// Start shape matching of a step from positions `x` and velocities `v0`
/// (`x_SM`, `v_SM` begin there), under the liquid's force when `coupled`.
pub fn begin(x: &[Vec3], v0: &[Vec3], solid: &Solid, coupled: bool, s: &mut Scratch) {
    s.x.clear();
    s.x.extend_from_slice(x);
    s.v.clear();
    s.v.extend_from_slice(v0);
    let (n, clusters) = (x.len(), solid.rotation.len());
    s.moments.resize(n, Moments::default());
    s.fit.resize(clusters, Fit::default());
    if coupled {
        s.liquid_moments.resize(n, LiquidMoments::default());
        s.liquid_fit.resize(clusters, LiquidMoments::default());
    } else {
        s.liquid_moments = Vec::new();
        s.liquid_fit = Vec::new();
    }
}

/// One sub-step of shape matching on `x_SM`, `v_SM` in `s`; `liquid` is
/// the acceleration (m/s²) the liquid gives each particle in coupled mode
/// (None in blend mode; [`begin`] sized for it). Reads the pins and
/// materials of `p`.
pub fn substep(
    p: &Particles,
    solid: &mut Solid,
    params: &Params,
    liquid: Option<&[Vec3]>,
    sub: SubSteps,
    s: &mut Scratch,
) {
    if solid.cluster_count() == 0 {
        return;
    }
    let SubSteps { delta, scale, .. } = sub;
    // Each particle's terms of the cluster sums, once per sub-step.
    {
        let (x, v, reference, shared) = (&s.x, &s.v, solid.reference(), &*solid);
        // The weight `m/n` a particle has in every cluster it is in.
        let weight = |i: usize| p.mass[i] / shared.owners(i).len() as f32;
        let in_cluster = |i: usize| !shared.owners(i).is_empty();
        s.moments
            .par_iter_mut()
            .enumerate()
            .with_min_len(512)
            .filter(|(i, _)| in_cluster(*i))
            .for_each(|(i, m)| *m = Moments::of(weight(i), x[i], reference[i], v[i]));
        if let Some(l) = liquid {
            s.liquid_moments
                .par_iter_mut()
                .enumerate()
                .with_min_len(512)
                .filter(|(i, _)| in_cluster(*i))
                .for_each(|(i, m)| *m = LiquidMoments::of(weight(i), x[i], l[i]));
        }
    }
    match_clusters(solid, params, s, liquid.is_some(), delta);
    let (fits, liquid_fits, coupled) = (&s.fit, &s.liquid_fit, liquid.is_some());
    let shared = &*solid;
    let reference = shared.reference();
    s.x.par_iter_mut()
        .zip(s.v.par_iter_mut())
        .enumerate()
        .with_min_len(256)
        .for_each(|(i, (x, v))| {
            let owners = shared.owners(i);
            if owners.is_empty() {
                return;
            }
            if p.pinned[i] {
                *v = Vec3::ZERO;
                return;
            }
            let m = &params.materials[p.material[i] as usize].solid;
            if m.rigid {
                // Free flight under gravity and the liquid's push; the
                // piece's rigid fit follows (`project_rigid`).
                let a = params.gravity + liquid.map_or(Vec3::ZERO, |l| l[i]);
                *v += a * delta;
                *x += *v * delta;
                return;
            }
            // The gaps g − x to the goals, the rigid velocities u and the
            // liquid's rigid push, averaged over the clusters.
            let mut sum = Fit::default();
            for &o in owners {
                sum.add(&fits[(o & SLOT) as usize]);
            }
            let matched = sum.count();
            if matched == 0.0 {
                // Only in clusters of a rigid material: no goal here.
                *v += (params.gravity + liquid.map_or(Vec3::ZERO, |l| l[i])) * delta;
                *x += *v * delta;
                return;
            }
            let (xi, inv) = (x.as_dvec3(), 1.0 / matched);
            let (gap, u) = sum.at(xi, reference[i].as_dvec3());
            let (gap, u) = ((gap * inv).as_vec3(), (u * inv).as_vec3());
            let push = if !coupled {
                Vec3::ZERO
            } else {
                let mut sum = LiquidMoments::default();
                for &o in owners {
                    sum.add(&liquid_fits[(o & SLOT) as usize]);
                }
                (sum.at(xi) * inv).as_vec3()
            };
            let alpha = m.stiffness * scale;
            let damp = 1.0 - (-m.damping * delta).exp();
            let a = params.gravity + push;
            *v += gap * (alpha / delta) + a * delta + (u - *v) * damp;
            *x += *v * delta;
        });
    project_rigid(p, solid, params, s);
}
