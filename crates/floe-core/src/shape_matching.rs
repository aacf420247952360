//! Stage 6 of the step (DESIGN.md §2): shape matching (Müller et al. 2005
//! [MHTG05]; paper §2.3) gives every solid particle `v_SM` and `x_SM`.
//!
//! Per cluster (in parallel): the weighted centre `c`, the moment matrix
//! `A = Σ w_j (x_j − c)(x⁰_j − c⁰)ᵀ` and its rotational part `R`, found with
//! the robust iteration of Müller, Bender, Chentanez & Macklin 2016
//! [MBCM16]: from the cluster's last rotation (a warm start), rotate `R`
//! about `ω = Σ_k r_k × a_k / (|Σ_k r_k · a_k| + ε)` (columns `r_k` of `R`,
//! `a_k` of `A`) by `|ω|` until it stops turning. The result is always a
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
//! the paper's update (DESIGN.md §1.3) with a damping term. With member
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
//! Layout: the cluster pass writes each member's gap and rigid velocity into
//! member-aligned arrays; the particle pass sums its own entries (24 bytes
//! each) in a fixed order. Cluster sums are taken relative to the cluster's
//! first member. (glam's SIMD `Vec3A`/`Mat3A` in the cluster pass made the
//! 10k ice-cube step slower here, 45 → 60 ms: the conversions cost more
//! than the lanes save.)
//!
//! Reads: positions and start velocities ([`begin`]); of the particles,
//! masses, materials, pins and (a pinned rigid piece) positions; the
//! solid. Writes: the stage's `x_SM`, `v_SM` ([`Scratch`]), the solid's
//! warm-start rotations and plastic states.

use crate::neighbors::SharedSlice;
use crate::params::Params;
use crate::particles::Particles;
use crate::solid::Solid;
use glam::{DMat3, DQuat, DVec3, Mat3, Vec3};
use rayon::prelude::*;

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
    /// Per cluster member, from the last match: the gap `g − x` (m), the
    /// cluster's rigid velocity there (m/s) and, in coupled mode, its rigid
    /// response to the liquid's force (m/s²). Member-aligned, so the
    /// per-particle gather reads 24–36 bytes per cluster it belongs to.
    gap: Vec<Vec3>,
    rigid: Vec<Vec3>,
    push: Vec<Vec3>,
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

/// Start shape matching of a step from positions `x` and velocities `v0`
/// (`x_SM`, `v_SM` begin there); `coupled`: the liquid pushes the solid.
pub fn begin(x: &[Vec3], v0: &[Vec3], solid: &Solid, coupled: bool, s: &mut Scratch) {
    s.x.clear();
    s.x.extend_from_slice(x);
    s.v.clear();
    s.v.extend_from_slice(v0);
    let members = solid.members.len();
    s.gap.resize(members, Vec3::ZERO);
    s.rigid.resize(members, Vec3::ZERO);
    s.push.resize(if coupled { members } else { 0 }, Vec3::ZERO);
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
    let out = Matched {
        gap: SharedSlice::new(&mut s.gap),
        rigid: SharedSlice::new(&mut s.rigid),
        push: SharedSlice::new(&mut s.push),
    };
    match_clusters(solid, params, &s.x, &s.v, liquid, delta, out);
    let (gaps, rigids, pushes) = (&s.gap, &s.rigid, &s.push);
    let shared = &*solid;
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
            // The gap g − x to the goal and the rigid velocity u, averaged.
            let (mut gap, mut u, mut push) = (Vec3::ZERO, Vec3::ZERO, Vec3::ZERO);
            for &e in owners {
                gap += gaps[e as usize];
                u += rigids[e as usize];
            }
            if !pushes.is_empty() {
                for &e in owners {
                    push += pushes[e as usize];
                }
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
            let inv = 1.0 / owners.len() as f32;
            let (gap, u, push) = (gap * inv, u * inv, push * inv);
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
pub fn rigid_contacts(p: &Particles, solid: &mut Solid, params: &Params, s: &mut Scratch) {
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

/// Best rigid fit of every cluster to positions `x` and velocities `v`.
/// Where [`match_clusters`] writes, per member (each cluster its own range).
struct Matched {
    gap: SharedSlice<Vec3>,
    rigid: SharedSlice<Vec3>,
    push: SharedSlice<Vec3>,
}

/// With `liquid`, also the cluster's share of the liquid's force: the
/// linear acceleration `Σ w a / Σ w` and angular acceleration `I⁻¹ Σ w r × a`.
/// `delta` is the sub-step (s), for plastic creep.
fn match_clusters(
    solid: &mut Solid,
    params: &Params,
    x: &[Vec3],
    v: &[Vec3],
    liquid: Option<&[Vec3]>,
    delta: f32,
    out: Matched,
) {
    let Solid {
        start,
        len,
        members,
        rest_offset,
        weight,
        total_weight,
        rotation,
        plastic,
        rest_moment_inv,
        cluster_material,
        ..
    } = solid;
    let (start, len, members, rest_offset, weight, total_weight) = (
        &*start,
        &*len,
        &*members,
        &*rest_offset,
        &*weight,
        &*total_weight,
    );
    rotation
        .par_iter_mut()
        .zip(plastic.par_iter_mut())
        .enumerate()
        .with_min_len(64)
        .for_each(|(c, (q, sp))| {
            let r = start[c] as usize..(start[c] + len[c]) as usize;
            if r.is_empty() {
                return; // a free slot
            }
            if params.materials[cluster_material[c] as usize].solid.rigid {
                return; // its piece moves as one (`project_rigid`)
            }
            let members = &members[r.clone()];
            let w = &weight[r.clone()];
            let d0 = &rest_offset[r.clone()];
            // One pass of sums relative to the first member (small numbers,
            // little f32 round-off): A needs no centre (Σ w d⁰ = 0), the
            // second moment and angular momentum move to the centre by the
            // parallel-axis rule.
            let origin = x[members[0] as usize];
            let (mut sx, mut sv) = (Vec3::ZERO, Vec3::ZERO);
            let mut a = Mat3::ZERO;
            let mut second = Mat3::ZERO; // Σ w r rᵀ
            let mut turning = Vec3::ZERO; // Σ w r × v
            let (mut force, mut torque) = (Vec3::ZERO, Vec3::ZERO);
            for ((&j, &wj), d) in members.iter().zip(w).zip(d0) {
                let rel = x[j as usize] - origin;
                let vj = v[j as usize];
                let wr = rel * wj;
                sx += wr;
                sv += vj * wj;
                a += Mat3::from_cols(wr * d.x, wr * d.y, wr * d.z);
                second += Mat3::from_cols(wr * rel.x, wr * rel.y, wr * rel.z);
                turning += wr.cross(vj);
                if let Some(l) = liquid {
                    force += l[j as usize] * wj;
                    torque += wr.cross(l[j as usize]);
                }
            }
            let total = total_weight[c];
            let inv_w = 1.0 / total;
            let (centre, velocity) = (sx * inv_w, sv * inv_w);
            let second = second
                - Mat3::from_cols(
                    centre * (total * centre.x),
                    centre * (total * centre.y),
                    centre * (total * centre.z),
                );
            let momentum = turning - centre.cross(velocity) * total;
            let torque = torque - centre.cross(force);
            let inertia = Mat3::from_diagonal(Vec3::splat(
                second.x_axis.x + second.y_axis.y + second.z_axis.z,
            )) - second;
            let m = &params.materials[cluster_material[c] as usize].solid;
            let deforms = m.deforms();
            // With a plastic rest shape S_p d⁰ the moment matrix is A S_pᵀ.
            let a_plastic = if deforms { a * sp.transpose() } else { a };
            extract_rotation(&a_plastic, q, MAX_ROTATION_ITERATIONS);
            let rot = DMat3::from_quat(*q).as_mat3();
            let goal = if deforms {
                deformed_goal(m, a, rest_moment_inv[c], rot, sp, delta)
            } else {
                rot
            };
            // A cluster on a line has a singular inertia: no spin then.
            let det = inertia.determinant();
            let scale = inertia
                .to_cols_array()
                .iter()
                .map(|e| e.abs())
                .fold(0.0, f32::max);
            let (spin, twist) = if det.abs() > 1e-6 * scale * scale * scale {
                let inv = inertia.inverse();
                (inv * momentum, inv * torque)
            } else {
                (Vec3::ZERO, Vec3::ZERO)
            };
            // Gaps, rigid velocities (and pushes) of the members, in the
            // small coordinates relative to the first member: absolute f32
            // positions round to 3·10⁻⁸ m at 0.3 m, a bias that made a
            // spinning cube drift.
            // SAFETY: cluster c writes only its own member range.
            let gaps = unsafe { out.gap.slice_mut(r.clone()) };
            let rigids = unsafe { out.rigid.slice_mut(r.clone()) };
            let push = force * inv_w;
            for (k, (&j, d)) in members.iter().zip(d0).enumerate() {
                let rel = x[j as usize] - origin - centre;
                gaps[k] = goal * *d - rel;
                rigids[k] = velocity + spin.cross(rel);
            }
            if liquid.is_some() {
                let pushes = unsafe { out.push.slice_mut(r.clone()) };
                for (k, &j) in members.iter().enumerate() {
                    let rel = x[j as usize] - origin - centre;
                    pushes[k] = push + twist.cross(rel);
                }
            }
        });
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
        let den = (r.x_axis.dot(a.x_axis) + r.y_axis.dot(a.y_axis) + r.z_axis.dot(a.z_axis)).abs()
            + 1.0e-9;
        let omega = num / den;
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

/// `Σ m (x − c)(x⁰ − c⁰)ᵀ` for positions `x` around `c` and rest positions
/// `x0` around `c0`, with weights `m`.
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
