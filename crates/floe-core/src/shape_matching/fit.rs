//! The cluster pass of stage 6: each solid particle's terms of its
//! clusters' sums ([`Moments`], in coupled mode [`LiquidMoments`]),
//! each cluster's fit ([`Fit`]: centre, rotation, rigid velocity) and
//! the goal of a deformable material (`deformed_goal`: linear goals and
//! plasticity, [MHTG05 §4.3–4.4]).

use super::Scratch;
use crate::par::*;
use crate::params::Params;
use crate::rotation::{extract_rotation_f64, MAX_ROTATION_ITERATIONS};
use crate::solid::Solid;
use glam::{DMat3, DQuat, DVec3, Mat3, Vec3};

/// A cluster's inertia is singular (its members on a line: it gets no
/// spin) when its determinant is below this fraction of its largest
/// entry cubed.
const SINGULAR: f64 = 1e-6;

/// A linear fit or a plastic shape whose determinant is below this (a
/// cluster squeezed flat, or inverted) is not used: the rotation alone,
/// or the last plastic shape, stands instead.
const FLAT: f32 = 1e-6;

/// `N` running sums in f64, added term by term: a particle's terms of a
/// cluster's sums, and the fits a particle sums over its clusters.
#[derive(Clone, Copy, Debug)]
pub(super) struct Sums<const N: usize>([f64; N]);

impl<const N: usize> Default for Sums<N> {
    fn default() -> Self {
        Self([0.0; N])
    }
}

impl<const N: usize> Sums<N> {
    #[inline]
    pub(super) fn add(&mut self, other: &Self) {
        for (a, b) in self.0.iter_mut().zip(&other.0) {
            *a += b;
        }
    }

    pub(super) fn vec(&self, k: usize) -> DVec3 {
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
pub(super) type Moments = Sums<28>;

/// A cluster's sums taken about its centres ([`Moments::about_centre`]).
pub(super) struct Centred {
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
    pub(super) fn of(w: f32, x: Vec3, x0: Vec3, v: Vec3) -> Self {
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
    pub(super) fn about_centre(&self) -> Centred {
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
pub(super) type LiquidMoments = Sums<6>;

impl LiquidMoments {
    pub(super) fn of(w: f32, x: Vec3, a: Vec3) -> Self {
        let wa = a.as_dvec3() * w as f64;
        let t = x.as_dvec3().cross(wa);
        Self([wa.x, wa.y, wa.z, t.x, t.y, t.z])
    }

    /// Summed over clusters, the summed push at `x`.
    pub(super) fn at(&self, x: DVec3) -> DVec3 {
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
pub(super) type Fit = Sums<19>;

impl Fit {
    pub(super) fn new(goal: DMat3, c: DVec3, c0: DVec3, vc: DVec3, spin: DVec3) -> Self {
        let g = goal.to_cols_array();
        let b = goal * c0 - c;
        let k = vc - spin.cross(c);
        let mut f = [0.0; 19];
        f[..9].copy_from_slice(&g);
        f[9..].copy_from_slice(&[b.x, b.y, b.z, spin.x, spin.y, spin.z, k.x, k.y, k.z, 1.0]);
        Self(f)
    }

    /// How many matched clusters the sum holds.
    pub(super) fn count(&self) -> f64 {
        self.0[18]
    }

    /// Summed over clusters: the summed gap and rigid velocity of a
    /// particle at `x` with reference `x0`.
    pub(super) fn at(&self, x: DVec3, x0: DVec3) -> (DVec3, DVec3) {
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
pub(super) fn match_clusters(
    solid: &mut Solid,
    params: &Params,
    s: &mut Scratch,
    coupled: bool,
    delta: f32,
) {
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
        let inverse = (inertia.determinant().abs() > SINGULAR * scale * scale * scale)
            .then(|| inertia.inverse());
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
pub(super) fn deformed_goal(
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
    let linear = if det > FLAT {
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
            if d > FLAT {
                *sp = next * d.powf(-1.0 / 3.0);
            }
        }
    }
    (linear * m.linear + r * (1.0 - m.linear)) * *sp
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::tests::cluster;
    use crate::shape_matching::rigid::point_inertia;
    use glam::DVec3;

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
}
