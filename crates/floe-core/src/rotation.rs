//! The rotational part of a cluster's moment matrix `A` (shape matching,
//! [`crate::shape_matching`]; also a piece's pose, [`crate::solid`]), by
//! the robust iteration of Müller, Bender, Chentanez & Macklin 2016,
//! [MBCM16]. From a warm start (the cluster's last rotation), turn `R`
//! about `ω = Σ_k r_k × a_k / (|Σ_k r_k · a_k| + ε)` (columns `r_k` of
//! `R`, `a_k` of `A`) by `|ω|` until it stops turning; near the answer by
//! Newton's step instead ([`newton_turn`]), which converges in one or two
//! iterations where that one needs a dozen. The result is always a proper
//! rotation, also for an inverted cluster (`det A < 0`), where a polar
//! decomposition would return a reflection.

use glam::{DMat3, DQuat, DVec3, Mat3};

/// The rotation iteration stops once it turns by less than this (rad):
/// a thousand times below what f32 positions resolve. (At 10⁻¹² a resting
/// cube's clusters, whose A jitters at f32 round-off, iterated a dozen times
/// per match: a quarter of the stage's time.)
const CONVERGED: f64 = 1.0e-9;

/// Rotation iterations per match at most (warm-started, 1–3 are typical).
pub(crate) const MAX_ROTATION_ITERATIONS: u32 = 20;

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
pub(crate) fn extract_rotation_f64(mut a: DMat3, q: &mut DQuat, iterations: u32) -> u32 {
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

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use glam::{DVec3, Vec3};

    /// `Σ m (x − c)(x⁰ − c⁰)ᵀ` for positions `x` around `c` and rest positions
    /// `x0` around `c0`, with weights `m`.
    fn moment_matrix(x: &[Vec3], x0: &[Vec3], m: &[f32], c: Vec3, c0: Vec3) -> Mat3 {
        let mut a = Mat3::ZERO;
        for ((p, p0), &w) in x.iter().zip(x0).zip(m) {
            let (d, d0) = ((*p - c) * w, *p0 - c0);
            a += Mat3::from_cols(d * d0.x, d * d0.y, d * d0.z);
        }
        a
    }

    fn close(a: Mat3, b: Mat3, tol: f32) -> bool {
        (a - b).to_cols_array().iter().all(|v| v.abs() <= tol)
    }

    /// Six points, not on a plane: a small cluster's rest shape.
    pub(crate) fn cluster() -> Vec<Vec3> {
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
