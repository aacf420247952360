//! Rigid pieces in stage 6: a rigid material's piece moves as one rigid
//! body; after each contact pass it answers the contacts as one
//! ([`rigid_contacts`]), and its particles are put on its motion
//! ([`project_rigid`]). DECISIONS.md, "Rigid ice".

use super::Scratch;
use crate::params::Params;
use crate::particles::Particles;
use crate::rotation::{extract_rotation_f64, MAX_ROTATION_ITERATIONS};
use crate::solid::Solid;
use glam::{DMat3, DVec3, Vec3};

/// A piece whose inertia's determinant is at most this (kg³·m⁶: a
/// single particle, or none of its members counted) does not turn.
const NO_INERTIA: f64 = 1e-30;

/// The share of its trace added to the inertia of the particles a
/// contact pass touched, so that a point or a line of contacts turns a
/// piece about no axis it cannot tell.
const CONTACT_REGULARISATION: f64 = 1e-6;

/// The rigid members of a piece at positions `x` and velocities `v`: their
/// centre of mass, rest centre (of the reference positions) and mean
/// velocity, and whether one is pinned.
pub(super) struct Piece {
    c: DVec3,
    c0: DVec3,
    vc: DVec3,
    held: bool,
}

impl Piece {
    /// `None` for a piece without rigid members.
    pub(super) fn of<'a>(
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
pub(super) struct RigidMotion {
    c: DVec3,
    c0: DVec3,
    r: DMat3,
    vc: DVec3,
    omega: DVec3,
}

impl RigidMotion {
    /// Put the particles `members` (with their reference positions) on
    /// the motion: `x = c + R (x⁰ − c⁰)`, `v = v_c + ω × (x − c)`.
    pub(super) fn place<'a>(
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
pub(super) fn point_inertia(d: DVec3, m: f64) -> DMat3 {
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
pub(super) fn rigid_contacts(p: &Particles, solid: &Solid, params: &Params, s: &mut Scratch) {
    if !params.has_rigid() {
        return;
    }
    let touched = |s: &Scratch, j: usize| s.x[j] != s.before_x[j] || s.v[j] != s.before_v[j];
    let rigid = |j: usize| params.materials[p.material[j] as usize].solid.rigid;
    for f in 0..solid.frame_members.len() {
        let members = &solid.frame_members[f];
        let reference = solid.reference();
        let member = |j: &&u32| rigid(**j as usize) && !solid.owners(**j as usize).is_empty();
        // The piece's particles the contacts moved.
        let contacted = || {
            let s: &Scratch = s;
            members
                .iter()
                .filter(member)
                .map(|&j| j as usize)
                .filter(move |&j| touched(s, j))
        };
        let touching = contacted().count();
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
        if inertia.determinant().abs() <= NO_INERTIA {
            continue;
        }
        let omega = inertia.inverse() * spin;
        // The rigid motions that best fit the changes the contacts asked of
        // the particles they touched (mass-weighted, about their centre).
        let (mut mc, mut xc, mut mean_dv, mut mean_dx) =
            (0.0, DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
        for j in contacted() {
            let m = p.mass[j] as f64;
            mc += m;
            xc += s.before_x[j].as_dvec3() * m;
            mean_dv += (s.v[j] - s.before_v[j]).as_dvec3() * m;
            mean_dx += (s.x[j] - s.before_x[j]).as_dvec3() * m;
        }
        let (xc, mean_dv, mean_dx) = (xc / mc, mean_dv / mc, mean_dx / mc);
        let (mut ic, mut turn_v) = (DMat3::ZERO, DVec3::ZERO);
        for j in contacted() {
            let m = p.mass[j] as f64;
            let d = s.before_x[j].as_dvec3() - xc;
            ic += point_inertia(d, m);
            turn_v += d.cross((s.v[j] - s.before_v[j]).as_dvec3() - mean_dv) * m;
        }
        // A point or a line of contacts turns the piece about no axis it
        // cannot tell: regularised by a share of the trace.
        let trace = ic.x_axis.x + ic.y_axis.y + ic.z_axis.z;
        let ic_inv =
            (ic + DMat3::IDENTITY * (CONTACT_REGULARISATION * trace + NO_INERTIA)).inverse();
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
pub(super) fn project_rigid(p: &Particles, solid: &mut Solid, params: &Params, s: &mut Scratch) {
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
        let omega = if inertia.determinant().abs() > NO_INERTIA {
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
