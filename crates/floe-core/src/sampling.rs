//! Filling shapes with particles on one global lattice.
//!
//! Every block is sampled on the same simple cubic lattice of spacing `d = 2r`
//! whose origin is the container's `min + r`, so blocks that touch fit
//! together without gaps or overlaps and a block resting on the floor sits
//! exactly one spacing above the floor's boundary layer (see [`crate::boundary`]).
//! A lattice point belongs to a box when the particle's cube of side `d`
//! around it lies inside the box, and to a sphere when it lies inside the sphere.
//!
//! [`Shape`] is every shape a block may take; a closed [`TriMesh`] is
//! filled with the lattice points inside it: a point is inside when a ray
//! from it along +x crosses the surface an odd number of times. The rays of
//! one lattice row share their crossings, so a mesh of `T` triangles costs
//! `O(T)` plus the points. Rays run a small fraction of a spacing off the
//! lattice rows so that they do not graze the edges and vertices of meshes
//! built on the same grid.

use glam::Vec3;
use std::collections::HashMap;

/// A triangle mesh (read from OBJ or PLY by the `floe` crate).
#[derive(Clone, Debug, Default)]
pub struct TriMesh {
    /// Vertex positions (m).
    pub vertices: Vec<Vec3>,
    /// Vertex indices, three per triangle.
    pub triangles: Vec<[u32; 3]>,
}

/// The shape of a block of particles (m).
#[derive(Clone, Debug)]
pub enum Shape {
    /// The lattice points whose cube of side `d` lies inside the box.
    Box {
        /// The lower corner.
        min: Vec3,
        /// The upper corner.
        max: Vec3,
    },
    /// The lattice points inside the sphere.
    Sphere {
        /// The centre.
        center: Vec3,
        /// The radius.
        radius: f32,
    },
    /// Along the (unit) axis like a box, across it like a sphere.
    Cylinder {
        /// The centre of its axis.
        center: Vec3,
        /// The radius.
        radius: f32,
        /// The length along the axis.
        height: f32,
        /// The axis direction (unit).
        axis: Vec3,
    },
    /// The lattice points inside a closed mesh.
    Mesh(TriMesh),
    /// One particle per point (a point cloud as dense as the lattice).
    Points(Vec<Vec3>),
}

impl Shape {
    /// Bounding box.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        match self {
            Shape::Box { min, max } => (*min, *max),
            Shape::Sphere { center, radius } => (
                *center - Vec3::splat(*radius),
                *center + Vec3::splat(*radius),
            ),
            Shape::Cylinder {
                center,
                radius,
                height,
                axis,
            } => {
                // Each axis extends by the half height along it and the radius across.
                let across = (Vec3::ONE - *axis * *axis).max(Vec3::ZERO).powf(0.5);
                let ext = (*axis * (0.5 * height)).abs() + across * *radius;
                (*center - ext, *center + ext)
            }
            Shape::Mesh(m) => m.bounds(),
            // The points are the particle centres; a hair of margin keeps a
            // flat cloud's box from being empty.
            Shape::Points(p) => {
                let (lo, hi) = bounds(p);
                (lo - Vec3::splat(1e-6), hi + Vec3::splat(1e-6))
            }
        }
    }

    /// Upper bound of the particles the shape gets, without sampling it.
    pub fn count_bound(&self, lattice: &Lattice) -> u64 {
        match self {
            Shape::Box { min, max } => lattice.box_count(*min, *max),
            Shape::Points(p) => p.len() as u64,
            _ => {
                let (lo, hi) = self.bounds();
                lattice.count_bound(lo, hi)
            }
        }
    }

    /// The shape's particles: its lattice points in lattice order, or a
    /// point cloud's points.
    pub fn sample(&self, lattice: &Lattice) -> Vec<Vec3> {
        let mut out = Vec::new();
        match self {
            Shape::Box { min, max } => lattice.box_points(*min, *max, |p| out.push(p)),
            Shape::Sphere { center, radius } => {
                lattice.sphere_points(*center, *radius, |p| out.push(p))
            }
            Shape::Cylinder {
                center,
                radius,
                height,
                axis,
            } => {
                let (lo, hi) = self.bounds();
                let slack = 1.0e-4 * lattice.spacing;
                let inside = |p: Vec3| {
                    let along = (p - *center).dot(*axis);
                    let across = (p - *center - *axis * along).length();
                    // The particle's cell inside the caps, its centre inside
                    // the round side: a cylinder gets as many layers as a
                    // box spanning the same caps.
                    along.abs() <= 0.5 * height - 0.5 * lattice.spacing + slack
                        && across <= radius + slack
                };
                lattice.points_where(lo, hi, inside, |p| out.push(p));
            }
            Shape::Mesh(m) => out = m.lattice_points(lattice),
            Shape::Points(p) => out.clone_from(p),
        }
        out
    }
}

fn bounds(points: &[Vec3]) -> (Vec3, Vec3) {
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    for v in points {
        lo = lo.min(*v);
        hi = hi.max(*v);
    }
    (lo, hi)
}

impl TriMesh {
    /// Edges that do not belong to exactly two triangles (0 for a closed
    /// surface).
    pub fn open_edges(&self) -> usize {
        let mut count: HashMap<(u32, u32), u32> = HashMap::new();
        for t in &self.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                *count.entry((a.min(b), a.max(b))).or_default() += 1;
            }
        }
        count.values().filter(|&&c| c != 2).count()
    }

    /// Scale then translate every vertex.
    pub fn transform(&mut self, scale: f32, offset: Vec3) {
        for v in &mut self.vertices {
            *v = *v * scale + offset;
        }
    }

    /// Bounding box.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        bounds(&self.vertices)
    }

    /// The lattice points inside the (closed) mesh, in lattice order.
    pub fn lattice_points(&self, lattice: &Lattice) -> Vec<Vec3> {
        let (lo, hi) = self.bounds();
        let d = lattice.spacing;
        let o = lattice.origin;
        let row = |v: f32, a: usize| ((v - o[a]) / d).floor() as i64;
        // Rows of the lattice only: a mesh reaching far outside the
        // container costs no more than one that fits it.
        let (jn, kn) = (row(lattice.max.y, 1) + 1, row(lattice.max.z, 2) + 1);
        let (j0, j1) = (row(lo.y, 1).max(0), (row(hi.y, 1) + 1).min(jn));
        let (k0, k1) = (row(lo.z, 2).max(0), (row(hi.z, 2) + 1).min(kn));
        if j1 < j0 || k1 < k0 {
            return Vec::new();
        }
        let nk = (k1 - k0 + 1) as usize;
        let mut crossings: Vec<Vec<f32>> = vec![Vec::new(); (j1 - j0 + 1) as usize * nk];
        // Off-lattice ray offsets (fractions of d, irrational-looking on purpose).
        let (ey, ez) = (0.000_137 * d, 0.000_291 * d);
        for t in &self.triangles {
            let [a, b, c] = t.map(|v| self.vertices[v as usize]);
            let tlo = a.min(b).min(c);
            let thi = a.max(b).max(c);
            for j in row(tlo.y, 1).max(j0)..=row(thi.y, 1).min(j1) + 1 {
                for k in row(tlo.z, 2).max(k0)..=row(thi.z, 2).min(k1) + 1 {
                    if j > j1 || k > k1 {
                        continue;
                    }
                    let (y, z) = (o.y + j as f32 * d + ey, o.z + k as f32 * d + ez);
                    if let Some(x) = ray_x(a, b, c, y, z) {
                        crossings[(j - j0) as usize * nk + (k - k0) as usize].push(x);
                    }
                }
            }
        }
        let mut points = Vec::new();
        for k in k0..=k1 {
            for j in j0..=j1 {
                let xs = &mut crossings[(j - j0) as usize * nk + (k - k0) as usize];
                if xs.len() < 2 {
                    continue;
                }
                xs.sort_by(f32::total_cmp);
                for pair in xs.chunks_exact(2) {
                    let i0 = ((pair[0] - o.x) / d).ceil().max(0.0) as i64;
                    let i1 = ((pair[1] - o.x) / d).floor() as i64;
                    for i in i0..=i1 {
                        let p = o + Vec3::new(i as f32, j as f32, k as f32) * d;
                        if p.cmple(lattice.max + Vec3::splat(1e-4 * d)).all() {
                            points.push(p);
                        }
                    }
                }
            }
        }
        points.sort_by_key(|p| {
            let q = lattice.key(*p);
            (q[2], q[1], q[0])
        });
        points
    }
}

/// Where the line `(·, y, z)` along x crosses triangle `abc`, if it does.
fn ray_x(a: Vec3, b: Vec3, c: Vec3, y: f32, z: f32) -> Option<f32> {
    // Barycentric coordinates in the (y, z) projection.
    let det = (b.y - a.y) * (c.z - a.z) - (c.y - a.y) * (b.z - a.z);
    if det.abs() < 1e-20 {
        return None;
    }
    let u = ((y - a.y) * (c.z - a.z) - (c.y - a.y) * (z - a.z)) / det;
    let v = ((b.y - a.y) * (z - a.z) - (y - a.y) * (b.z - a.z)) / det;
    if u < 0.0 || v < 0.0 || u + v > 1.0 {
        return None;
    }
    Some(a.x + u * (b.x - a.x) + v * (c.x - a.x))
}

/// The global particle lattice.
#[derive(Clone, Copy, Debug)]
pub struct Lattice {
    /// The lattice point of index (0, 0, 0) (m).
    pub origin: Vec3,
    /// The distance between neighbouring points, `2 r` (m).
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

    /// The point of lattice index `key`, if it is inside the container
    /// (`None` past its walls).
    pub fn point_of(&self, key: [i64; 3]) -> Option<Vec3> {
        let p = self.point(key[0], key[1], key[2]);
        let slack = SLACK * self.spacing;
        (key.iter().all(|&k| k >= 0) && p.cmple(self.max + Vec3::splat(slack)).all()).then_some(p)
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
