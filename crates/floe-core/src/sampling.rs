//! Filling shapes with particles on one global lattice.
//!
//! Every block is sampled on the same simple cubic lattice of spacing `d = 2r`
//! whose origin is the container's `min + r`, so blocks that touch fit
//! together without gaps or overlaps and a block resting on the floor sits
//! exactly one spacing above the floor's boundary layer (see [`crate::boundary`]).
//! A lattice point belongs to a box when the particle's cube of side `d`
//! around it lies inside the box, and to a sphere when it lies inside the sphere.

use glam::Vec3;

/// The global particle lattice.
#[derive(Clone, Copy, Debug)]
pub struct Lattice {
    pub origin: Vec3,
    pub spacing: f32,
    /// Points stay inside `[origin, max]`.
    pub max: Vec3,
}

/// Relative slack when deciding whether a lattice point is inside a shape.
const SLACK: f32 = 1.0e-4;

impl Lattice {
    /// The lattice for a container `[min, max]` and particle radius `r`.
    pub fn new(container_min: Vec3, container_max: Vec3, r: f32) -> Self {
        Self {
            origin: container_min + Vec3::splat(r),
            spacing: 2.0 * r,
            max: container_max - Vec3::splat(r),
        }
    }

    /// Index ranges (inclusive) of the lattice points inside `[lo, hi]`
    /// (point positions, not cubes); empty ranges have `start > end`.
    fn range(&self, lo: Vec3, hi: Vec3) -> [(i64, i64); 3] {
        let lo = lo.max(self.origin);
        let hi = hi.min(self.max);
        let mut r = [(0, -1); 3];
        for a in 0..3 {
            let s = ((lo[a] - self.origin[a]) as f64 / self.spacing as f64 - SLACK as f64).ceil()
                as i64;
            let e = ((hi[a] - self.origin[a]) as f64 / self.spacing as f64 + SLACK as f64).floor()
                as i64;
            r[a] = (s.max(0), e);
        }
        r
    }

    fn point(&self, i: i64, j: i64, k: i64) -> Vec3 {
        self.origin + Vec3::new(i as f32, j as f32, k as f32) * self.spacing
    }

    /// Number of particles a box block `[min, max]` gets, without sampling it.
    pub fn box_count(&self, min: Vec3, max: Vec3) -> u64 {
        let r = 0.5 * self.spacing;
        self.range(min + Vec3::splat(r), max - Vec3::splat(r))
            .iter()
            .map(|&(s, e)| (e - s + 1).max(0) as u64)
            .product()
    }

    /// Upper bound of the particles a sphere gets (its bounding box's count).
    pub fn sphere_count_bound(&self, center: Vec3, radius: f32) -> u64 {
        self.range(center - Vec3::splat(radius), center + Vec3::splat(radius))
            .iter()
            .map(|&(s, e)| (e - s + 1).max(0) as u64)
            .product()
    }

    /// The lattice points of a box block `[min, max]`, in lattice order.
    pub fn box_points(&self, min: Vec3, max: Vec3, mut f: impl FnMut(Vec3)) {
        let r = 0.5 * self.spacing;
        let [(i0, i1), (j0, j1), (k0, k1)] = self.range(min + Vec3::splat(r), max - Vec3::splat(r));
        for k in k0..=k1 {
            for j in j0..=j1 {
                for i in i0..=i1 {
                    f(self.point(i, j, k));
                }
            }
        }
    }

    /// The lattice points inside a sphere, in lattice order.
    pub fn sphere_points(&self, center: Vec3, radius: f32, mut f: impl FnMut(Vec3)) {
        let [(i0, i1), (j0, j1), (k0, k1)] =
            self.range(center - Vec3::splat(radius), center + Vec3::splat(radius));
        let limit = radius * (1.0 + SLACK);
        for k in k0..=k1 {
            for j in j0..=j1 {
                for i in i0..=i1 {
                    let p = self.point(i, j, k);
                    if (p - center).length() <= limit {
                        f(p);
                    }
                }
            }
        }
    }

    /// The lattice points in the box `[lo, hi]` for which `inside` holds, in
    /// lattice order (cylinders, meshes: any shape with a membership test).
    pub fn points_where(
        &self,
        lo: Vec3,
        hi: Vec3,
        inside: impl Fn(Vec3) -> bool,
        mut f: impl FnMut(Vec3),
    ) {
        let [(i0, i1), (j0, j1), (k0, k1)] = self.range(lo, hi);
        for k in k0..=k1 {
            for j in j0..=j1 {
                for i in i0..=i1 {
                    let p = self.point(i, j, k);
                    if inside(p) {
                        f(p);
                    }
                }
            }
        }
    }

    /// Upper bound of the particles a shape inside `[lo, hi]` gets.
    pub fn count_bound(&self, lo: Vec3, hi: Vec3) -> u64 {
        self.range(lo, hi)
            .iter()
            .map(|&(s, e)| (e - s + 1).max(0) as u64)
            .product()
    }

    /// Integer lattice coordinates of a lattice point (for de-duplication).
    pub fn key(&self, p: Vec3) -> [i64; 3] {
        let q = (p - self.origin) / self.spacing;
        [q.x.round() as i64, q.y.round() as i64, q.z.round() as i64]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_box_gets_its_volume_over_spacing_cubed() {
        let l = Lattice::new(Vec3::ZERO, Vec3::ONE, 0.025);
        let mut n = 0;
        l.box_points(Vec3::ZERO, Vec3::new(0.5, 0.25, 1.0), |_| n += 1);
        assert_eq!(n, 10 * 5 * 20);
        assert_eq!(l.box_count(Vec3::ZERO, Vec3::new(0.5, 0.25, 1.0)), 1000);
        // Clipped by the container.
        assert_eq!(
            l.box_count(Vec3::splat(-1.0), Vec3::splat(2.0)),
            20 * 20 * 20
        );
        // Thinner than one spacing: nothing.
        assert_eq!(l.box_count(Vec3::ZERO, Vec3::new(0.04, 1.0, 1.0)), 0);
    }

    #[test]
    fn a_sphere_gets_about_its_volume_over_spacing_cubed() {
        let l = Lattice::new(Vec3::splat(-1.0), Vec3::splat(1.0), 0.01);
        let mut n = 0;
        l.sphere_points(Vec3::ZERO, 0.3, |_| n += 1);
        let expected = 4.0 / 3.0 * std::f64::consts::PI * 0.3f64.powi(3) / 0.02f64.powi(3);
        assert!(
            (n as f64 / expected - 1.0).abs() < 0.02,
            "{n} vs {expected}"
        );
        assert!(l.sphere_count_bound(Vec3::ZERO, 0.3) >= n);
    }
}
