//! Stage 6 of the step (docs/design.md §2): shape matching (Müller et al. 2005
//! [MHTG05]; paper §2.3) gives every solid particle `v_SM` and `x_SM`.
//!
//! Per cluster (in parallel): the weighted centre `c`, the moment matrix
//! `A = Σ w_j (x_j − c)(x⁰_j − c⁰)ᵀ` and its rotational part `R`, found with
//! the robust iteration of Müller, Bender, Chentanez & Macklin 2016
//! [MBCM16]: from the cluster's last rotation (a warm start), rotate `R`
//! about `ω = Σ_k r_k × a_k / (|Σ_k r_k · a_k| + ε)` (columns `r_k` of `R`,
//! `a_k` of `A`) by `|ω|` until it stops turning; near the answer by
//! Newton's step instead, which converges in one or two iterations where
//! that one needs a dozen ([`newton_turn`]). The result is always a
//! proper rotation, also for an inverted cluster (`det A < 0`), where a polar
//! decomposition would return a reflection. The goals are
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
//! Pinned particles stay put. The step resolves the solid's contacts
//! ([`crate::contact`]) after every sub-step ([`substep`]), so a resting
//! solid has a static equilibrium.
//!
//! Options per material: linear goals (`(β A' + (1 − β) R)`, [MHTG05 §4.3])
//! and plasticity (a per-cluster plastic shape `S_p`, [MHTG05 §4.4]); see
//! `deformed_goal`. A rigid material skips its clusters: each piece moves
//! as one rigid body ([`project_rigid`], [`rigid_contacts`]; DECISIONS.md,
//! "Rigid ice").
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
use glam::{DMat3, DQuat, DVec3, Mat3, Vec3};

/// The rotation iteration stops once it turns by less than this (rad):
/// a thousand times below what f32 positions resolve. (At 10⁻¹² a resting
/// cube's clusters, whose A jitters at f32 round-off, iterated a dozen times
/// per match: a quarter of the stage's time.)
const CONVERGED: f64 = 1.0e-9;

/// Rotation iterations per match at most (warm-started, 1–3 are typical).
const MAX_ROTATION_ITERATIONS: u32 = 20;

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

/// The rigid members of a piece at positions `x` and velocities `v`: their
/// centre of mass, rest centre (of the reference positions) and mean
/// velocity, and whether one is pinned.
struct Piece {
    c: DVec3,
    c0: DVec3,
    vc: DVec3,
    held: bool,
}

impl Piece {
    /// `None` for a piece without rigid members.
    fn of<'a>(
        p: &Particles,
        members: impl Iterator<Item = &'a u32>,
        x: &[Vec3],
        v: &[Vec3],
        reference: &[Vec3],
    ) -> Option<Self> {
        let (mut mass, mut cx, mut c0, mut mv, mut held) =
            (0.0f64, DVec3::ZERO, DVec3::ZERO, DVec3::ZERO, false);
        for &j in members {
            let j = j as usize;
            let m = p.mass[j] as f64;
            mass += m;
            cx += x[j].as_dvec3() * m;
            c0 += reference[j].as_dvec3() * m;
            mv += v[j].as_dvec3() * m;
            held |= p.pinned[j];
        }
        (mass > 0.0).then(|| Self {
            c: cx / mass,
            c0: c0 / mass,
            vc: mv / mass,
            held,
        })
    }
}

/// A piece's rigid motion: centre `c` and rest centre `c0`, rotation `r`
/// from the rest frame, velocity `vc` of the centre, angular velocity
/// `omega`.
struct RigidMotion {
    c: DVec3,
    c0: DVec3,
    r: DMat3,
    vc: DVec3,
    omega: DVec3,
}

impl RigidMotion {
    /// Put the particles `members` (with their reference positions) on
    /// the motion: `x = c + R (x⁰ − c⁰)`, `v = v_c + ω × (x − c)`.
    fn place<'a>(
        &self,
        members: impl Iterator<Item = &'a u32>,
        reference: &[Vec3],
        s: &mut Scratch,
    ) {
        for &j in members {
            let j = j as usize;
            let d = self.r * (reference[j].as_dvec3() - self.c0);
            s.x[j] = (self.c + d).as_vec3();
            s.v[j] = (self.vc + self.omega.cross(d)).as_vec3();
        }
    }
}

/// The inertia tensor `m (|d|² I − d dᵀ)` of a point mass `m` at `d`.
fn point_inertia(d: DVec3, m: f64) -> DMat3 {
    (DMat3::IDENTITY * d.length_squared() - DMat3::from_cols(d * d.x, d * d.y, d * d.z)) * m
}

/// The answer of rigid pieces to a contact pass: the contact stage moved
/// and slowed its particles one by one (from the rigid state kept by
/// [`Scratch::before_contacts`]); each piece then moves as one again, by
/// the rigid motion that best fits the changes the contacts asked of the
/// particles they touched (for velocities and for positions alike). A face
/// resting flat is stopped and lifted in one pass, a twist against
/// friction taken out, and the fit never asks more of a point than the
/// contact did (a mass-splitting answer, with each contact's effective
/// mass, turned the two cubes of a stack ever faster). Positions are
/// answered by translation only: turned by the positional pushes as well,
/// three stacked cubes twisted apart (a centre 68 mm off after 10 s,
/// against 16 mm translating only). Contacts between pieces are answered
/// by both, each for its own share; the step repeats contact and answer a
/// few times (`step.rs`).
pub fn rigid_contacts(p: &Particles, solid: &Solid, params: &Params, s: &mut Scratch) {
    if !params.has_rigid() {
        return;
    }
    let touched = |s: &Scratch, j: usize| s.x[j] != s.before_x[j] || s.v[j] != s.before_v[j];
    let rigid = |j: usize| params.materials[p.material[j] as usize].solid.rigid;
    for f in 0..solid.frame_members.len() {
        let members = &solid.frame_members[f];
        let reference = solid.reference();
        let member = |j: &&u32| rigid(**j as usize) && !solid.owners(**j as usize).is_empty();
        let touching = members
            .iter()
            .filter(member)
            .filter(|j| touched(s, **j as usize))
            .count();
        let Some(Piece { c, c0, vc, held }) = Piece::of(
            p,
            members.iter().filter(member),
            &s.before_x,
            &s.before_v,
            reference,
        ) else {
            continue;
        };
        if held || touching == 0 {
            continue;
        }
        let (mut inertia, mut spin) = (DMat3::ZERO, DVec3::ZERO);
        for &j in members.iter().filter(member) {
            let j = j as usize;
            let m = p.mass[j] as f64;
            let d = s.before_x[j].as_dvec3() - c;
            inertia += point_inertia(d, m);
            spin += d.cross(s.before_v[j].as_dvec3() - vc) * m;
        }
        if inertia.determinant().abs() <= 1e-30 {
            continue;
        }
        let omega = inertia.inverse() * spin;
        // The rigid motions that best fit the changes the contacts asked of
        // the particles they touched (mass-weighted, about their centre).
        let (mut mc, mut xc, mut mean_dv, mut mean_dx) =
            (0.0, DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
        for &j in members
            .iter()
            .filter(member)
            .filter(|j| touched(s, **j as usize))
        {
            let j = j as usize;
            let m = p.mass[j] as f64;
            mc += m;
            xc += s.before_x[j].as_dvec3() * m;
            mean_dv += (s.v[j] - s.before_v[j]).as_dvec3() * m;
            mean_dx += (s.x[j] - s.before_x[j]).as_dvec3() * m;
        }
        let (xc, mean_dv, mean_dx) = (xc / mc, mean_dv / mc, mean_dx / mc);
        let (mut ic, mut turn_v) = (DMat3::ZERO, DVec3::ZERO);
        for &j in members
            .iter()
            .filter(member)
            .filter(|j| touched(s, **j as usize))
        {
            let j = j as usize;
            let m = p.mass[j] as f64;
            let d = s.before_x[j].as_dvec3() - xc;
            ic += point_inertia(d, m);
            turn_v += d.cross((s.v[j] - s.before_v[j]).as_dvec3() - mean_dv) * m;
        }
        // A point or a line of contacts turns the piece about no axis it
        // cannot tell: regularised by a millionth of the trace.
        let trace = ic.x_axis.x + ic.y_axis.y + ic.z_axis.z;
        let ic_inv = (ic + DMat3::IDENTITY * (1e-6 * trace + 1e-30)).inverse();
        let dw = ic_inv * turn_v;
        // The changes at the centre of mass.
        let vc = vc + mean_dv + dw.cross(c - xc);
        let omega = omega + dw;
        let c = c + mean_dx;
        let r = DMat3::from_quat(solid.frame_rotation[f]);
        let motion = RigidMotion {
            c,
            c0,
            r,
            vc,
            omega,
        };
        motion.place(members.iter().filter(member), reference, s);
    }
}

/// Move every piece of a rigid material as one rigid body: the positions
/// `x_SM` of its particles (in clusters) are put on the best rigid fit of
/// the piece's reference positions to them, `x = c + R (x⁰ − c⁰)`, and
/// their velocities on the rigid motion with the piece's linear and
/// angular momentum, `v = v_c + ω × (x − c)`, `ω = I⁻¹ L`: both momenta are
/// kept exactly. A piece with a pinned particle stays where it is. The
/// clusters of a rigid piece take its rotation (the contact stage turns
/// surface normals with it). Sums in f64, in each frame's member order.
pub fn project_rigid(p: &Particles, solid: &mut Solid, params: &Params, s: &mut Scratch) {
    if !params.has_rigid() {
        return;
    }
    let rigid = |j: usize| params.materials[p.material[j] as usize].solid.rigid;
    for f in 0..solid.frame_members.len() {
        let members = &solid.frame_members[f];
        let reference = solid.reference();
        let member = |j: &&u32| rigid(**j as usize) && !solid.owners(**j as usize).is_empty();
        let Some(Piece {
            c, c0, vc, held, ..
        }) = Piece::of(p, members.iter().filter(member), &s.x, &s.v, reference)
        else {
            continue;
        };
        if held {
            for &j in members.iter().filter(member) {
                let j = j as usize;
                s.x[j] = p.x[j];
                s.v[j] = Vec3::ZERO;
            }
            continue;
        }
        let (mut a, mut spin) = (DMat3::ZERO, DVec3::ZERO);
        for &j in members.iter().filter(member) {
            let j = j as usize;
            let m = p.mass[j] as f64;
            let (d, d0) = (s.x[j].as_dvec3() - c, reference[j].as_dvec3() - c0);
            a += DMat3::from_cols(d * (m * d0.x), d * (m * d0.y), d * (m * d0.z));
            spin += d.cross(s.v[j].as_dvec3() - vc) * m;
        }
        let mut q = solid.frame_rotation[f];
        extract_rotation_f64(a, &mut q, MAX_ROTATION_ITERATIONS);
        let r = DMat3::from_quat(q);
        let mut inertia = DMat3::ZERO;
        for &j in members.iter().filter(member) {
            let j = j as usize;
            let d = r * (reference[j].as_dvec3() - c0);
            inertia += point_inertia(d, p.mass[j] as f64);
        }
        let omega = if inertia.determinant().abs() > 1e-30 {
            inertia.inverse() * spin
        } else {
            DVec3::ZERO
        };
        let motion = RigidMotion {
            c,
            c0,
            r,
            vc,
            omega,
        };
        motion.place(members.iter().filter(member), reference, s);
        solid.frame_rotation[f] = q;
    }
    // The clusters of rigid pieces turn with them.
    for c in 0..solid.rotation.len() {
        if solid.len[c] == 0
            || !params.materials[solid.cluster_material[c] as usize]
                .solid
                .rigid
        {
            continue;
        }
        let f = solid.frame[solid.members[solid.start[c] as usize] as usize];
        if let Some(&q) = solid.frame_rotation.get(f as usize) {
            solid.rotation[c] = q;
        }
    }
}

/// `N` running sums in f64, added term by term: a particle's terms of a
/// cluster's sums, and the fits a particle sums over its clusters.
#[derive(Clone, Copy, Debug)]
struct Sums<const N: usize>([f64; N]);

impl<const N: usize> Default for Sums<N> {
    fn default() -> Self {
        Self([0.0; N])
    }
}

impl<const N: usize> Sums<N> {
    #[inline]
    fn add(&mut self, other: &Self) {
        for (a, b) in self.0.iter_mut().zip(&other.0) {
            *a += b;
        }
    }

    fn vec(&self, k: usize) -> DVec3 {
        DVec3::new(self.0[k], self.0[k + 1], self.0[k + 2])
    }
}

/// A particle's terms of the sums over a cluster, in f64: with member
/// weights `w = m/n` that are the same in every cluster of the particle,
/// `Σ w (x − c)(x⁰ − c⁰)ᵀ`, the second moment and the angular momentum of
/// a cluster expand into sums of per-particle terms and the cluster's
/// centres (`c = Σ w x / Σ w`, `c⁰` likewise):
///
/// `A = Σ w x x⁰ᵀ − W c c⁰ᵀ`, `S = Σ w x xᵀ − W c cᵀ`,
/// `L = Σ w x × v − c × Σ w v`.
///
/// A cluster then adds 28 numbers per member where it took a dozen
/// products of each member's offsets. f64, because the expanded sums
/// cancel: a cluster 2 cm across at 0.3 m from the origin loses three
/// digits, and in f32 that bias of A spun a free cube up. The particle's
/// own terms are summed once per sub-step; every cluster it belongs to
/// reads them (the overlap of neighbouring clusters, the paper's open
/// problem, taken as a saving).
///
/// The 28: `w`, `w x`, `w x⁰`, `w v`, `w x x⁰ᵀ` (by columns), `w x xᵀ`
/// (xx, yy, zz, xy, xz, yz), `w x × v`.
type Moments = Sums<28>;

/// A cluster's sums taken about its centres ([`Moments::about_centre`]).
struct Centred {
    /// `W = Σ w`.
    total: f64,
    centre: DVec3,
    rest_centre: DVec3,
    velocity: DVec3,
    /// `A = Σ w (x − c)(x⁰ − c⁰)ᵀ`.
    a: DMat3,
    /// `Σ w (|r|² I − r rᵀ)`, `r = x − c`.
    inertia: DMat3,
    /// `Σ w r × v`.
    momentum: DVec3,
}

impl Moments {
    /// The terms of a particle of weight `w` at `x`, reference `x0`,
    /// velocity `v`.
    fn of(w: f32, x: Vec3, x0: Vec3, v: Vec3) -> Self {
        let (w, x, x0, v) = (w as f64, x.as_dvec3(), x0.as_dvec3(), v.as_dvec3());
        let (wx, wv) = (x * w, v * w);
        let l = wx.cross(v);
        Self([
            w,
            wx.x,
            wx.y,
            wx.z,
            w * x0.x,
            w * x0.y,
            w * x0.z,
            wv.x,
            wv.y,
            wv.z,
            wx.x * x0.x,
            wx.y * x0.x,
            wx.z * x0.x,
            wx.x * x0.y,
            wx.y * x0.y,
            wx.z * x0.y,
            wx.x * x0.z,
            wx.y * x0.z,
            wx.z * x0.z,
            wx.x * x.x,
            wx.y * x.y,
            wx.z * x.z,
            wx.x * x.y,
            wx.x * x.z,
            wx.y * x.z,
            l.x,
            l.y,
            l.z,
        ])
    }

    /// Summed over a cluster's members: its centres, moment matrix,
    /// inertia and angular momentum about its centre.
    fn about_centre(&self) -> Centred {
        let f = &self.0;
        let total = f[0];
        let inv_w = 1.0 / total;
        let (centre, rest_centre, velocity) = (
            self.vec(1) * inv_w,
            self.vec(4) * inv_w,
            self.vec(7) * inv_w,
        );
        let a = DMat3::from_cols(self.vec(10), self.vec(13), self.vec(16))
            - DMat3::from_cols(
                centre * (total * rest_centre.x),
                centre * (total * rest_centre.y),
                centre * (total * rest_centre.z),
            );
        // The second moment about the centre, and the inertia.
        let sc = centre * total;
        let (xx, yy, zz) = (
            f[19] - sc.x * centre.x,
            f[20] - sc.y * centre.y,
            f[21] - sc.z * centre.z,
        );
        let (xy, xz, yz) = (
            f[22] - sc.x * centre.y,
            f[23] - sc.x * centre.z,
            f[24] - sc.y * centre.z,
        );
        let inertia = DMat3::from_cols(
            DVec3::new(yy + zz, -xy, -xz),
            DVec3::new(-xy, xx + zz, -yz),
            DVec3::new(-xz, -yz, xx + yy),
        );
        let momentum = self.vec(25) - centre.cross(self.vec(7));
        Centred {
            total,
            centre,
            rest_centre,
            velocity,
            a,
            inertia,
            momentum,
        }
    }
}

/// A particle's terms of the liquid's force on a cluster, `w a` and
/// `w x × a`; a cluster's rigid response to it, as `(α, a_c − α × c)`
/// for a linear acceleration `a_c` at its centre and angular `α`.
type LiquidMoments = Sums<6>;

impl LiquidMoments {
    fn of(w: f32, x: Vec3, a: Vec3) -> Self {
        let wa = a.as_dvec3() * w as f64;
        let t = x.as_dvec3().cross(wa);
        Self([wa.x, wa.y, wa.z, t.x, t.y, t.z])
    }

    /// Summed over clusters, the summed push at `x`.
    fn at(&self, x: DVec3) -> DVec3 {
        self.vec(3) + self.vec(0).cross(x)
    }
}

/// A cluster's fit, in a form a particle sums over its clusters before it
/// evaluates: the goal map `G`, `b = G c⁰ − c`, the angular velocity `ω`
/// and `k = v_c − ω × c`, so that at a member `x` with reference `x⁰`
/// the gap is `g − x = G x⁰ − b − x` and the rigid velocity `k + ω × x`;
/// and a count, 1 for a matched cluster. The default, all zero, counts and
/// adds nothing: that of a free slot or of a rigid material's cluster
/// (which is not matched), so that a particle of another material that
/// shares one averages over its matched clusters only.
type Fit = Sums<19>;

impl Fit {
    fn new(goal: DMat3, c: DVec3, c0: DVec3, vc: DVec3, spin: DVec3) -> Self {
        let g = goal.to_cols_array();
        let b = goal * c0 - c;
        let k = vc - spin.cross(c);
        let mut f = [0.0; 19];
        f[..9].copy_from_slice(&g);
        f[9..].copy_from_slice(&[b.x, b.y, b.z, spin.x, spin.y, spin.z, k.x, k.y, k.z, 1.0]);
        Self(f)
    }

    /// How many matched clusters the sum holds.
    fn count(&self) -> f64 {
        self.0[18]
    }

    /// Summed over clusters: the summed gap and rigid velocity of a
    /// particle at `x` with reference `x0`.
    fn at(&self, x: DVec3, x0: DVec3) -> (DVec3, DVec3) {
        let f = &self.0;
        let g = DMat3::from_cols_slice(&f[..9]);
        let b = DVec3::new(f[9], f[10], f[11]);
        let spin = DVec3::new(f[12], f[13], f[14]);
        let k = DVec3::new(f[15], f[16], f[17]);
        (g * x0 - b - x * self.count(), k + spin.cross(x))
    }
}

/// Best rigid fit of every cluster to the particles' terms in `s`, into
/// `s.fit`; in coupled mode also the cluster's share of the liquid's
/// force, the linear acceleration `Σ w a / Σ w` and angular acceleration
/// `I⁻¹ Σ w r × a`, into `s.liquid_fit`. `delta` is the sub-step (s), for
/// plastic creep.
fn match_clusters(solid: &mut Solid, params: &Params, s: &mut Scratch, coupled: bool, delta: f32) {
    let Solid {
        start,
        len,
        members,
        rotation,
        plastic,
        rest_moment_inv,
        cluster_material,
        ..
    } = solid;
    let (start, len, members) = (&*start, &*len, &*members);
    let (moments, liquid_moments) = (&s.moments, &s.liquid_moments);
    let one = |c: usize,
               q: &mut DQuat,
               sp: &mut Mat3,
               fit: &mut Fit,
               liquid_fit: Option<&mut LiquidMoments>| {
        let r = start[c] as usize..(start[c] + len[c]) as usize;
        if r.is_empty() {
            return; // a free slot
        }
        let m = &params.materials[cluster_material[c] as usize].solid;
        if m.rigid {
            // Its piece moves as one (`project_rigid`); it counts for
            // no particle's average.
            *fit = Fit::default();
            if let Some(l) = liquid_fit {
                *l = LiquidMoments::default();
            }
            return;
        }
        let members = &members[r];
        let mut sum = Moments::default();
        for &j in members {
            sum.add(&moments[j as usize]);
        }
        let Centred {
            total,
            centre,
            rest_centre,
            velocity,
            a,
            inertia,
            momentum,
        } = sum.about_centre();
        let deforms = m.deforms();
        // With a plastic rest shape S_p d⁰ the moment matrix is A S_pᵀ.
        let a_plastic = if deforms {
            a * sp.transpose().as_dmat3()
        } else {
            a
        };
        extract_rotation_f64(a_plastic, q, MAX_ROTATION_ITERATIONS);
        let rot = DMat3::from_quat(*q);
        let goal = if deforms {
            let g = deformed_goal(m, a.as_mat3(), rest_moment_inv[c], rot.as_mat3(), sp, delta);
            g.as_dmat3()
        } else {
            rot
        };
        // A cluster on a line has a singular inertia: no spin then.
        let scale = inertia
            .to_cols_array()
            .iter()
            .fold(0.0f64, |m, e| m.max(e.abs()));
        let inverse =
            (inertia.determinant().abs() > 1e-6 * scale * scale * scale).then(|| inertia.inverse());
        let spin = inverse.map_or(DVec3::ZERO, |inv| inv * momentum);
        *fit = Fit::new(goal, centre, rest_centre, velocity, spin);
        if let Some(liquid_fit) = liquid_fit {
            let mut l = LiquidMoments::default();
            for &j in members {
                l.add(&liquid_moments[j as usize]);
            }
            let force = l.vec(0);
            let torque = l.vec(3) - centre.cross(force);
            let twist = inverse.map_or(DVec3::ZERO, |inv| inv * torque);
            let linear = force / total - twist.cross(centre);
            *liquid_fit = Sums([twist.x, twist.y, twist.z, linear.x, linear.y, linear.z]);
        }
    };
    let clusters = rotation
        .par_iter_mut()
        .zip(plastic.par_iter_mut())
        .zip(s.fit.par_iter_mut())
        .enumerate()
        .with_min_len(64);
    if coupled {
        clusters
            .zip(s.liquid_fit.par_iter_mut())
            .for_each(|((c, ((q, sp), fit)), l)| one(c, q, sp, fit, Some(l)));
    } else {
        clusters.for_each(|(c, ((q, sp), fit))| one(c, q, sp, fit, None));
    }
}

/// The goal map of a cluster with linear goals and/or plasticity
/// [MHTG05 §4.3–4.4], updating its plastic state `sp`. `a` is the moment
/// matrix against the original rest offsets, `aqq_inv` their `A_qq⁻¹`, `r`
/// the rotation of the plastic shape.
fn deformed_goal(
    m: &crate::params::SolidMaterial,
    a: Mat3,
    aqq_inv: Mat3,
    r: Mat3,
    sp: &mut Mat3,
    delta: f32,
) -> Mat3 {
    // The linear fit against the plastic rest shape: A A_qq⁻¹ S_p⁻¹.
    let fit = a * aqq_inv * sp.inverse();
    let det = fit.determinant();
    let linear = if det > 1e-6 {
        fit * det.powf(-1.0 / 3.0) // volume preserving
    } else {
        r
    };
    if m.plastic_creep > 0.0 {
        let strain = r.transpose() * fit - Mat3::IDENTITY;
        let size = strain
            .to_cols_array()
            .iter()
            .map(|e| e * e)
            .sum::<f32>()
            .sqrt();
        if size > m.plastic_yield {
            let creep = (m.plastic_creep * delta).min(1.0);
            let mut next = (Mat3::IDENTITY + strain * creep) * *sp;
            let off = next - Mat3::IDENTITY;
            let norm = off
                .to_cols_array()
                .iter()
                .map(|e| e * e)
                .sum::<f32>()
                .sqrt();
            if norm > m.plastic_max {
                next = Mat3::IDENTITY + off * (m.plastic_max / norm);
            }
            let d = next.determinant();
            if d > 1e-6 {
                *sp = next * d.powf(-1.0 / 3.0);
            }
        }
    }
    (linear * m.linear + r * (1.0 - m.linear)) * *sp
}

/// Refine the rotation `q` towards the rotational part of `a`, in at most
/// `iterations` steps; returns the steps taken.
///
/// The iteration runs in f64 on `a` scaled to unit size: its fixed point is
/// where the torque `Σ_k r_k × a_k` vanishes, and an f32 iteration stops
/// about 10⁻⁶ rad short of it, always behind a rotating cluster. That lag
/// is a small torque against the spin in every sub-step: a cube spinning
/// for 2 s lost 1.6% of its angular momentum in f32, under 0.1% in f64.
pub fn extract_rotation(a: &Mat3, q: &mut DQuat, iterations: u32) -> u32 {
    extract_rotation_f64(a.as_dmat3(), q, iterations)
}

/// [`extract_rotation`] of an f64 matrix.
fn extract_rotation_f64(mut a: DMat3, q: &mut DQuat, iterations: u32) -> u32 {
    let size = a.to_cols_array().iter().fold(0.0f64, |m, e| m.max(e.abs()));
    if size == 0.0 {
        return 0;
    }
    a *= 1.0 / size;
    for k in 0..iterations {
        let r = DMat3::from_quat(*q);
        let num = r.x_axis.cross(a.x_axis) + r.y_axis.cross(a.y_axis) + r.z_axis.cross(a.z_axis);
        let trace = r.x_axis.dot(a.x_axis) + r.y_axis.dot(a.y_axis) + r.z_axis.dot(a.z_axis);
        let safe = num / (trace.abs() + 1.0e-9);
        // Newton's step where it is safe, and no more than four times the
        // plain one.
        let omega = newton_turn(r, a, num, trace)
            .filter(|w| w.length_squared() < 16.0 * safe.length_squared())
            .unwrap_or(safe);
        let w = omega.length();
        if w < CONVERGED {
            return k;
        }
        // Small turns (all but the first of a cold start): the quaternion
        // (ω/2, 1) normalised is the turn by |ω| to third order.
        let turn = if w < 1.0e-2 {
            DQuat::from_xyzw(0.5 * omega.x, 0.5 * omega.y, 0.5 * omega.z, 1.0)
        } else {
            DQuat::from_axis_angle(omega / w, w)
        };
        *q = (turn * *q).normalize();
    }
    iterations
}

/// The Newton step of the rotation iteration at `r`: the turn `ω` that
/// zeroes the torque `τ = Σ_k r_k × a_k` to first order. Turning `r` by a
/// small `ω` changes the torque by `(R Aᵀ − tr(Rᵀ A) I) ω`, so
/// `ω = (tr(Rᵀ A) I − sym(R Aᵀ))⁻¹ τ`. [MBCM16]'s step divides by the trace
/// alone: near a rotation, where `R Aᵀ ≈ s I`, it turns by two thirds of the
/// way and closes only two thirds of the gap per iteration (11 iterations
/// per match on a resting cube; 2–3 with this step). `None` where the
/// matrix is not positive definite (a cluster far from its warm start, or
/// inverted) or the step is large: [MBCM16]'s step is the safe one there.
fn newton_turn(r: DMat3, a: DMat3, torque: DVec3, trace: f64) -> Option<DVec3> {
    if trace <= 0.0 {
        return None;
    }
    let ra = r * a.transpose();
    let sym = (ra + ra.transpose()) * 0.5;
    let m = DMat3::from_diagonal(DVec3::splat(trace)) - sym;
    // Positive definite: the leading minors are positive.
    let minor2 = m.x_axis.x * m.y_axis.y - m.x_axis.y * m.y_axis.x;
    let det = m.determinant();
    if m.x_axis.x <= 0.0 || minor2 <= 0.0 || det <= 1e-12 * trace * trace * trace {
        return None;
    }
    Some(m.inverse() * torque)
}

/// `Σ m (x − c)(x⁰ − c⁰)ᵀ` for positions `x` around `c` and rest positions
/// `x0` around `c0`, with weights `m`.
#[cfg(test)]
pub fn moment_matrix(x: &[Vec3], x0: &[Vec3], m: &[f32], c: Vec3, c0: Vec3) -> Mat3 {
    let mut a = Mat3::ZERO;
    for ((p, p0), &w) in x.iter().zip(x0).zip(m) {
        let (d, d0) = ((*p - c) * w, *p0 - c0);
        a += Mat3::from_cols(d * d0.x, d * d0.y, d * d0.z);
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    fn close(a: Mat3, b: Mat3, tol: f32) -> bool {
        (a - b).to_cols_array().iter().all(|v| v.abs() <= tol)
    }

    fn cluster() -> Vec<Vec3> {
        vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(1.0, 1.0, 0.3),
            Vec3::new(0.2, 0.7, 1.1),
        ]
    }

    #[test]
    fn a_rotated_and_translated_cluster_gives_back_its_rotation() {
        let rest = cluster();
        let m = vec![1.0; rest.len()];
        for (axis, angle) in [
            (DVec3::Z, 0.3),
            (DVec3::new(1.0, 2.0, -0.5).normalize(), 2.5),
            (DVec3::X, 3.0),
        ] {
            let r0 = DQuat::from_axis_angle(axis, angle);
            let shift = Vec3::new(3.0, -1.0, 0.5);
            let x: Vec<Vec3> = rest.iter().map(|p| r0.as_quat() * *p + shift).collect();
            let c0 = rest.iter().sum::<Vec3>() / rest.len() as f32;
            let c = x.iter().sum::<Vec3>() / x.len() as f32;
            let a = moment_matrix(&x, &rest, &m, c, c0);
            let mut q = DQuat::IDENTITY;
            extract_rotation(&a, &mut q, 100);
            assert!(
                close(
                    DMat3::from_quat(q).as_mat3(),
                    DMat3::from_quat(r0).as_mat3(),
                    1e-5
                ),
                "angle {angle}"
            );
            // Warm-started from the answer, it stays there at once.
            assert_eq!(extract_rotation(&a, &mut q, 100), 0);
        }
    }

    #[test]
    fn a_stretched_cluster_gives_back_the_rotation_not_the_stretch() {
        // The corners of a cube: Σ d⁰d⁰ᵀ ∝ I, so A = R S (Σ d⁰d⁰ᵀ) has R
        // exactly as its rotational part.
        let rest: Vec<Vec3> = (0..8)
            .map(|k| {
                Vec3::new((k & 1) as f32, ((k >> 1) & 1) as f32, ((k >> 2) & 1) as f32)
                    - Vec3::splat(0.5)
            })
            .collect();
        let m = vec![1.0; rest.len()];
        let r0 = DQuat::from_axis_angle(DVec3::new(0.3, -1.0, 0.4).normalize(), 1.2);
        // A symmetric positive-definite stretch, then the rotation.
        let s = Mat3::from_cols(
            Vec3::new(1.5, 0.2, 0.0),
            Vec3::new(0.2, 0.8, 0.1),
            Vec3::new(0.0, 0.1, 1.2),
        );
        let x: Vec<Vec3> = rest.iter().map(|p| r0.as_quat() * (s * *p)).collect();
        let c0 = rest.iter().sum::<Vec3>() / rest.len() as f32;
        let c = x.iter().sum::<Vec3>() / x.len() as f32;
        let a = moment_matrix(&x, &rest, &m, c, c0);
        let mut q = DQuat::IDENTITY;
        extract_rotation(&a, &mut q, 200);
        assert!(close(
            DMat3::from_quat(q).as_mat3(),
            DMat3::from_quat(r0).as_mat3(),
            1e-5
        ));
    }

    /// A cluster 2 cm across, 0.3 m from the origin, moved and turned,
    /// with velocities: positions, references, velocities and weights.
    fn far_cluster() -> (Vec<Vec3>, Vec<Vec3>, Vec<Vec3>, Vec<f32>) {
        let base = Vec3::new(0.31, 0.27, -0.22);
        let turn = DQuat::from_axis_angle(DVec3::new(0.2, 1.0, -0.3).normalize(), 0.4);
        let rest: Vec<Vec3> = cluster().iter().map(|p| base + *p * 0.01).collect();
        let x: Vec<Vec3> = rest
            .iter()
            .enumerate()
            .map(|(k, p)| {
                turn.as_quat() * (*p - base)
                    + base
                    + Vec3::new(0.05, -0.02, 0.01)
                    + Vec3::splat(1e-4 * k as f32)
            })
            .collect();
        let v: Vec<Vec3> = (0..x.len())
            .map(|k| Vec3::new(0.3, -1.0 + 0.1 * k as f32, 0.2 * k as f32))
            .collect();
        let w: Vec<f32> = (0..x.len()).map(|k| 0.5 + 0.1 * k as f32).collect();
        (x, rest, v, w)
    }

    #[test]
    fn cluster_sums_from_per_particle_terms_match_the_direct_sums() {
        // The expanded f64 sums, taken about the centres as the cluster pass
        // takes them, against sums over offsets from the centres: the
        // centres, A, the inertia and the angular momentum.
        let (x, x0, v, w) = far_cluster();
        let mut sum = Moments::default();
        for k in 0..x.len() {
            sum.add(&Moments::of(w[k], x[k], x0[k], v[k]));
        }
        let got = sum.about_centre();
        let total: f64 = w.iter().map(|&w| w as f64).sum();
        let mean = |p: &[Vec3]| {
            p.iter()
                .zip(&w)
                .map(|(p, &w)| p.as_dvec3() * w as f64)
                .sum::<DVec3>()
                / total
        };
        let (c, c0) = (mean(&x), mean(&x0));
        let (mut a, mut inertia, mut l) = (DMat3::ZERO, DMat3::ZERO, DVec3::ZERO);
        for k in 0..x.len() {
            let (d, d0, wk) = (x[k].as_dvec3() - c, x0[k].as_dvec3() - c0, w[k] as f64);
            a += DMat3::from_cols(d * d0.x, d * d0.y, d * d0.z) * wk;
            inertia += point_inertia(d, wk);
            l += d.cross(v[k].as_dvec3()) * wk;
        }
        let largest = |m: DMat3| m.to_cols_array().iter().fold(0.0f64, |x, e| x.max(e.abs()));
        for (name, expanded, direct) in [("A", got.a, a), ("inertia", got.inertia, inertia)] {
            let off = largest(expanded - direct);
            assert!(off < 1e-9 * largest(direct), "{name} off by {off:e}");
        }
        assert!(
            (got.momentum - l).length() < 1e-9 * l.length(),
            "{} against {l}",
            got.momentum
        );
        assert!((got.total - total).abs() < 1e-12 * total);
        assert!((got.centre - c).length() < 1e-15 && (got.rest_centre - c0).length() < 1e-15);
    }

    #[test]
    fn a_fit_gives_each_member_its_gap_and_rigid_velocity_and_the_default_adds_nothing() {
        let goal = DMat3::from_quat(DQuat::from_axis_angle(DVec3::X, 0.3));
        let (c, c0) = (DVec3::new(0.3, 0.2, -0.1), DVec3::new(0.25, 0.21, -0.12));
        let (vc, spin) = (DVec3::new(0.1, -0.5, 0.0), DVec3::new(0.0, 2.0, 1.0));
        let (x, x0) = (DVec3::new(0.31, 0.19, -0.09), DVec3::new(0.26, 0.2, -0.11));
        let mut sum = Fit::new(goal, c, c0, vc, spin);
        // A rigid material's cluster (or a free slot) beside it.
        sum.add(&Fit::default());
        assert_eq!(sum.count(), 1.0);
        let (gap, u) = sum.at(x, x0);
        let want_gap = goal * (x0 - c0) - (x - c);
        let want_u = vc + spin.cross(x - c);
        assert!(
            (gap - want_gap).length() < 1e-15,
            "{gap} against {want_gap}"
        );
        assert!((u - want_u).length() < 1e-15, "{u} against {want_u}");
    }

    #[test]
    fn a_warm_start_near_the_answer_converges_in_a_few_newton_steps() {
        // A cluster turned by 1.2 rad, stretched 10%, warm-started 0.05 rad
        // off: [MBCM16]'s plain step closes about two thirds of the gap per
        // iteration (a dozen to 10⁻⁹ rad); Newton's, a few.
        let rest = cluster();
        let m = vec![1.0; rest.len()];
        let r0 = DQuat::from_axis_angle(DVec3::new(1.0, 2.0, -0.5).normalize(), 1.2);
        let stretch = Mat3::from_diagonal(Vec3::new(1.1, 1.0, 0.95));
        let x: Vec<Vec3> = rest.iter().map(|p| r0.as_quat() * (stretch * *p)).collect();
        let c0 = rest.iter().sum::<Vec3>() / rest.len() as f32;
        let c = x.iter().sum::<Vec3>() / x.len() as f32;
        let a = moment_matrix(&x, &rest, &m, c, c0);
        let mut q = (DQuat::from_axis_angle(DVec3::Z, 0.05) * r0).normalize();
        let steps = extract_rotation(&a, &mut q, 100);
        assert!(steps <= 4, "{steps} iterations");
        let mut again = q;
        assert_eq!(extract_rotation(&a, &mut again, 100), 0, "converged");
    }

    #[test]
    fn an_inverted_cluster_yields_a_proper_rotation() {
        let rest = cluster();
        let m = vec![1.0; rest.len()];
        // Mirror the cluster through a plane: det A < 0.
        let x: Vec<Vec3> = rest.iter().map(|p| Vec3::new(-p.x, p.y, p.z)).collect();
        let c0 = rest.iter().sum::<Vec3>() / rest.len() as f32;
        let c = x.iter().sum::<Vec3>() / x.len() as f32;
        let a = moment_matrix(&x, &rest, &m, c, c0);
        assert!(a.determinant() < 0.0);
        let mut q = DQuat::from_axis_angle(DVec3::Y, 0.1);
        extract_rotation(&a, &mut q, 100);
        let r = DMat3::from_quat(q).as_mat3();
        assert!((r.determinant() - 1.0).abs() < 1e-5);
        assert!(close(r.transpose() * r, Mat3::IDENTITY, 1e-5));
    }
}
