//! Tetrahedra over the solid's particles (the solid's structure, paper
//! §2.2; docs/design.md §1.2), built by `Setup::sample` (handed to
//! [`crate::Simulation::set_tets`]) and, for freezing, by `Solid::attach`: [`lattice_tetrahedra`] for particles on
//! the lattice, [`delaunay_tetrahedra`] for any other point set.
//!
//! Every lattice cube whose eight corners are all particles of the same
//! solid is split into the six tetrahedra of the Kuhn (Freudenthal)
//! triangulation: each follows one monotone path from one corner of the
//! cube to the opposite one through the three axes in one of the 3! orders.
//! The diagonal a cube is split along is mirrored on every axis where the
//! cube's lattice coordinate is odd: the same split in every cube would
//! give every particle's neighbourhood a preferred (1,1,1) direction, and a
//! cube of ice dropped flat then tipped and slid sideways. Mirroring keeps
//! the faces matching (two cubes that share a face mirror it alike), so
//! neighbouring cubes share faces exactly, no tetrahedron is degenerate
//! (each has volume d³/6) and the construction is O(particles). Vertices
//! are given positively oriented.

use glam::Vec3;
use std::collections::HashMap;

/// A tetrahedron: four particle indices, positively oriented.
pub type Tet = [u32; 4];

/// Tets made after the lattice (point clouds, freezing) join particles at
/// most this many spacings apart (lattice neighbours are 1, √2 and √3
/// apart).
pub const CONNECTION: f32 = 1.8;
/// Their quality floor, [`quality`] (the lattice's tets have 0.27).
pub const QUALITY: f32 = 0.1;

/// Quality `6√2 V / e_max³` of the tet `q` (1 for a regular tet, 0 flat,
/// negative when inverted).
pub fn quality(q: [glam::DVec3; 4]) -> f64 {
    let mut e2: f64 = 0.0;
    for a in 0..4 {
        for b in a + 1..4 {
            e2 = e2.max((q[a] - q[b]).length_squared());
        }
    }
    let vol = orient(q[0], q[1], q[2], q[3]) / 6.0;
    6.0 * 2f64.sqrt() * vol / e2.powf(1.5)
}

/// The six tetrahedra of the cubes whose corners are all in `points`, where
/// `points[i]` is the integer lattice coordinate of particle `i`. Cubes are
/// visited in lattice order, so the result is deterministic.
pub fn lattice_tetrahedra(points: &[[i64; 3]]) -> Vec<Tet> {
    let index: HashMap<[i64; 3], u32> = points
        .iter()
        .enumerate()
        .map(|(i, &p)| (p, i as u32))
        .collect();
    let mut origins: Vec<[i64; 3]> = points.to_vec();
    origins.sort_by_key(|p| (p[2], p[1], p[0]));
    let corner =
        |o: [i64; 3], d: [i64; 3]| index.get(&[o[0] + d[0], o[1] + d[1], o[2] + d[2]]).copied();
    let mut tets = Vec::new();
    for o in origins {
        let mut c = [0u32; 8];
        let mut full = true;
        for (k, slot) in c.iter_mut().enumerate() {
            match corner(
                o,
                [(k & 1) as i64, ((k >> 1) & 1) as i64, ((k >> 2) & 1) as i64],
            ) {
                Some(i) => *slot = i,
                None => {
                    full = false;
                    break;
                }
            }
        }
        if !full {
            continue;
        }
        // Corner bits to flip: the axes on which this cube is mirrored.
        let mirror = (0..3).fold(0usize, |m, a| m | ((o[a].rem_euclid(2) as usize) << a));
        let flipped = mirror.count_ones() % 2 == 1;
        // Paths through the axes in every order; a corner's bit k is axis k.
        for (a, b, even) in [
            (0, 1, true),
            (1, 2, true),
            (2, 0, true),
            (1, 0, false),
            (2, 1, false),
            (0, 2, false),
        ] {
            let third = 3 - a - b;
            let v1 = 1 << a;
            let v2 = v1 | (1 << b);
            debug_assert_eq!(v2 | (1 << third), 7);
            let t = [c[mirror], c[v1 ^ mirror], c[v2 ^ mirror], c[7 ^ mirror]];
            // Even permutations of the axes give positive orientation, an
            // odd number of mirrored axes reverses it.
            tets.push(if even != flipped {
                t
            } else {
                [t[0], t[2], t[1], t[3]]
            });
        }
    }
    tets
}

/// Tetrahedra over an arbitrary point set (particles off the lattice:
/// frozen liquid, imported point clouds): the Delaunay tetrahedralisation
/// by Bowyer–Watson insertion, with the tets that have an edge longer than
/// `connection` (m) or a quality below `quality` dropped.
///
/// Quality is `6√2 V / e_max³`, 1 for a regular tet, 0 for a flat one; the
/// lattice's Kuhn tets have 0.27. Points on an exact lattice are
/// co-spherical by the thousand, which makes Delaunay ambiguous and emits
/// flat tets; every point is therefore moved by a fixed pseudo-random
/// offset of 10⁻⁴ of the connection length before insertion (the tets
/// refer to the points unmoved), and the quality floor removes slivers.
/// Each point is located by a walk from the last new tet; its cavity grows
/// through face neighbours with the in-sphere determinant taken relative to
/// the point, so it stays connected. (A first version that scanned all
/// tets and tested circumcentres and radii broke down on a 12³ lattice:
/// near-flat tets gave inconsistent answers and the mesh blew up.)
/// Measured: 2,197 lattice points in 49 ms, 8,000 in 265 ms.
pub fn delaunay_tetrahedra(points: &[Vec3], connection: f32, quality: f32) -> Vec<Tet> {
    use glam::DVec3;
    let n = points.len();
    if n < 4 {
        return Vec::new();
    }
    let jitter = 1e-4 * connection as f64;
    let mut seed = 0x9E37_79B9_u32;
    let mut rand = move || {
        seed ^= seed << 13;
        seed ^= seed >> 17;
        seed ^= seed << 5;
        seed as f64 / u32::MAX as f64 - 0.5
    };
    let mut p: Vec<DVec3> = points
        .iter()
        .map(|q| q.as_dvec3() + DVec3::new(rand(), rand(), rand()) * jitter)
        .collect();
    // A super-tetrahedron well around everything.
    let (lo, hi) = p
        .iter()
        .fold((p[0], p[0]), |(a, b), q| (a.min(*q), b.max(*q)));
    let c = (lo + hi) * 0.5;
    let size = (hi - lo).max_element().max(1e-9) * 10.0;
    p.push(c + DVec3::new(-size, -size, -size));
    p.push(c + DVec3::new(size * 3.0, -size, -size));
    p.push(c + DVec3::new(-size, size * 3.0, -size));
    p.push(c + DVec3::new(-size, -size, size * 3.0));
    let mut mesh = Mesh3 {
        p,
        tets: vec![[n as u32, n as u32 + 1, n as u32 + 2, n as u32 + 3]],
        next: vec![[NONE; 4]],
        alive: vec![true],
        free: Vec::new(),
    };
    let mut last = 0u32;
    for i in 0..n as u32 {
        last = mesh.insert(i, last);
    }
    let s = n as u32;
    let max_edge2 = (connection as f64).powi(2);
    let mut out: Vec<Tet> = (0..mesh.tets.len())
        .filter(|&k| mesh.alive[k])
        .map(|k| mesh.tets[k])
        .filter(|t| t.iter().all(|&v| v < s))
        .filter(|t| {
            let q = t.map(|v| points[v as usize].as_dvec3());
            let mut e2: f64 = 0.0;
            for a in 0..4 {
                for b in a + 1..4 {
                    e2 = e2.max((q[a] - q[b]).length_squared());
                }
            }
            e2 <= max_edge2 && self::quality(q) >= quality as f64
        })
        .collect();
    out.sort_unstable();
    out
}

const NONE: u32 = u32::MAX;

/// `(b − a) · ((c − a) × (d − a))`: six times the signed volume.
pub fn orient(a: glam::DVec3, b: glam::DVec3, c: glam::DVec3, d: glam::DVec3) -> f64 {
    (b - a).dot((c - a).cross(d - a))
}

/// Positive when `e` is inside the circumsphere of the positively oriented
/// tet `abcd`: the classic 4 × 4 in-sphere determinant, on coordinates
/// relative to `e` (far more robust than a centre and a radius for the
/// near-flat tets of a jittered lattice).
fn in_sphere(
    a: glam::DVec3,
    b: glam::DVec3,
    c: glam::DVec3,
    d: glam::DVec3,
    e: glam::DVec3,
) -> f64 {
    let (a, b, c, d) = (a - e, b - e, c - e, d - e);
    let det3 = |u: glam::DVec3, v: glam::DVec3, w: glam::DVec3| u.dot(v.cross(w));
    let det = -a.length_squared() * det3(b, c, d) + b.length_squared() * det3(a, c, d)
        - c.length_squared() * det3(a, b, d)
        + d.length_squared() * det3(a, b, c);
    -det
}

/// The tetrahedral mesh of Bowyer–Watson insertion: tets with the neighbour
/// across each face (`next[t][k]` is opposite vertex `k`).
struct Mesh3 {
    p: Vec<glam::DVec3>,
    tets: Vec<Tet>,
    next: Vec<[u32; 4]>,
    alive: Vec<bool>,
    free: Vec<u32>,
}

impl Mesh3 {
    fn point(&self, t: u32, k: usize) -> glam::DVec3 {
        self.p[self.tets[t as usize][k] as usize]
    }

    /// The face of `t` opposite its vertex `k`, ordered so that the
    /// opposite vertex sees it positively (the new tet on it is positive).
    fn face(&self, t: u32, k: usize) -> [u32; 3] {
        const FACES: [[usize; 3]; 4] = [[1, 3, 2], [0, 2, 3], [0, 3, 1], [0, 1, 2]];
        FACES[k].map(|j| self.tets[t as usize][j])
    }

    /// A tet containing `q`, by a visibility walk from `start` (a scan if
    /// the walk gets lost).
    fn locate(&self, q: glam::DVec3, start: u32) -> u32 {
        let mut t = start;
        'walk: for _ in 0..10_000 {
            for k in 0..4 {
                let f = self.face(t, k);
                let [a, b, c] = f.map(|v| self.p[v as usize]);
                // q on the far side of face k: step across it.
                if orient(a, b, c, q) < 0.0 && self.next[t as usize][k] != NONE {
                    t = self.next[t as usize][k];
                    continue 'walk;
                }
            }
            return t;
        }
        (0..self.tets.len() as u32)
            .find(|&t| {
                self.alive[t as usize]
                    && in_sphere(
                        self.point(t, 0),
                        self.point(t, 1),
                        self.point(t, 2),
                        self.point(t, 3),
                        q,
                    ) > 0.0
            })
            .unwrap_or(start)
    }

    /// Insert point `i`; returns one of the new tets (where the next walk starts).
    fn insert(&mut self, i: u32, hint: u32) -> u32 {
        let q = self.p[i as usize];
        let start = self.locate(q, hint);
        // The cavity: tets around `start` whose circumsphere holds q,
        // grown by neighbours so that it stays connected.
        let mut cavity = vec![start];
        let mut in_cavity = std::collections::HashSet::from([start]);
        let mut boundary: Vec<([u32; 3], u32)> = Vec::new();
        let mut k = 0;
        while k < cavity.len() {
            let t = cavity[k];
            k += 1;
            for f in 0..4 {
                let u = self.next[t as usize][f];
                let inside = u != NONE
                    && (in_cavity.contains(&u)
                        || in_sphere(
                            self.point(u, 0),
                            self.point(u, 1),
                            self.point(u, 2),
                            self.point(u, 3),
                            q,
                        ) > 0.0);
                if inside {
                    if in_cavity.insert(u) {
                        cavity.push(u);
                    }
                } else {
                    boundary.push((self.face(t, f), u));
                }
            }
        }
        // Star the cavity from q: one tet per boundary face.
        let mut edges: HashMap<(u32, u32), (u32, usize)> = HashMap::new();
        let mut first = NONE;
        for &(f, outside) in &boundary {
            let t = [f[0], f[1], f[2], i];
            let slot = match self.free.pop() {
                Some(s) => {
                    self.tets[s as usize] = t;
                    self.next[s as usize] = [NONE; 4];
                    self.alive[s as usize] = true;
                    s
                }
                None => {
                    self.tets.push(t);
                    self.next.push([NONE; 4]);
                    self.alive.push(true);
                    self.tets.len() as u32 - 1
                }
            };
            if first == NONE {
                first = slot;
            }
            // Across the boundary face (opposite q, index 3): the old outside tet.
            self.next[slot as usize][3] = outside;
            if outside != NONE {
                let back = (0..4)
                    .find(|&m| {
                        let mut g = self.face(outside, m);
                        g.sort_unstable();
                        let mut h = f;
                        h.sort_unstable();
                        g == h
                    })
                    .expect("outside tet shares the face");
                self.next[outside as usize][back] = slot;
            }
            // The three faces through q, matched by their edge on f.
            for m in 0..3 {
                let (a, b) = (f[(m + 1) % 3], f[(m + 2) % 3]);
                let key = (a.min(b), a.max(b));
                match edges.remove(&key) {
                    Some((other, om)) => {
                        self.next[slot as usize][m] = other;
                        self.next[other as usize][om] = slot;
                    }
                    None => {
                        edges.insert(key, (slot, m));
                    }
                }
            }
        }
        // Freed only now, so no new tet took a cavity tet's slot above.
        for t in cavity {
            self.alive[t as usize] = false;
            self.free.push(t);
        }
        first
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The lattice points of an `nx × ny × nz` block at `origin`.
    pub(crate) fn block(nx: i64, ny: i64, nz: i64, origin: [i64; 3]) -> Vec<[i64; 3]> {
        let mut v = Vec::new();
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    v.push([origin[0] + i, origin[1] + j, origin[2] + k]);
                }
            }
        }
        v
    }

    fn signed_volume(p: &[[i64; 3]], t: &Tet) -> i64 {
        let q = |k: usize| p[t[k] as usize];
        let e = |k: usize| [q(k)[0] - q(0)[0], q(k)[1] - q(0)[1], q(k)[2] - q(0)[2]];
        let (a, b, c) = (e(1), e(2), e(3));
        a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
            + a[2] * (b[0] * c[1] - b[1] * c[0])
    }

    #[test]
    fn a_block_is_filled_by_six_positive_tets_per_cell() {
        let p = block(4, 3, 5, [0, 0, 0]);
        let tets = lattice_tetrahedra(&p);
        assert_eq!(tets.len(), 6 * 3 * 2 * 4);
        // Each tet has 6 × its volume = 1 cell: positive, non-degenerate;
        // together they fill the block exactly.
        let total: i64 = tets
            .iter()
            .map(|t| signed_volume(&p, t))
            .inspect(|&v| assert_eq!(v, 1))
            .sum();
        assert_eq!(total, 6 * 3 * 2 * 4);
        // Every interior face is shared by exactly two tets, boundary faces by one.
        let mut faces: HashMap<[u32; 3], u32> = HashMap::new();
        for t in &tets {
            for skip in 0..4 {
                let mut f: Vec<u32> = (0..4).filter(|&k| k != skip).map(|k| t[k]).collect();
                f.sort();
                *faces.entry([f[0], f[1], f[2]]).or_default() += 1;
            }
        }
        assert!(faces.values().all(|&c| c == 1 || c == 2));
        let boundary = faces.values().filter(|&&c| c == 1).count();
        // Each boundary square of the block is split into two triangles.
        assert_eq!(boundary, 2 * 2 * (3 * 2 + 3 * 4 + 2 * 4));
    }

    #[test]
    fn separate_blocks_share_no_tet_and_incidence_lists_them() {
        let mut p = block(3, 3, 3, [0, 0, 0]);
        let first = p.len() as u32;
        p.extend(block(2, 2, 2, [5, 0, 0]));
        let tets = lattice_tetrahedra(&p);
        assert_eq!(tets.len(), 6 * 8 + 6);
        for t in &tets {
            let side = t[0] >= first;
            assert!(
                t.iter().all(|&v| (v >= first) == side),
                "a tet spans both blocks"
            );
        }
        let inc = crate::rows::Rows::incidence(p.len(), &tets);
        for (k, t) in tets.iter().enumerate() {
            for &v in t {
                assert!(inc.of(v as usize).contains(&(k as u32)));
            }
        }
        // A corner of a 2×2×2 block is in the tets of its cube that touch it.
        let corner = first as usize;
        assert!(!inc.of(corner).is_empty() && inc.of(corner).len() <= 6);
        // The centre particle of the 3×3×3 block is in all 8 cubes' tets around it.
        let centre = 13;
        assert_eq!(p[centre], [1, 1, 1]);
        assert!(inc.of(centre).len() >= 8);
    }

    fn volume(p: &[Vec3], t: &Tet) -> f32 {
        let q = t.map(|v| p[v as usize]);
        (q[1] - q[0]).dot((q[2] - q[0]).cross(q[3] - q[0])) / 6.0
    }

    #[test]
    fn delaunay_of_random_points_has_empty_circumspheres() {
        let mut seed = 7u32;
        let mut r = || {
            seed = seed.wrapping_mul(1_103_515_245).wrapping_add(12_345);
            (seed >> 8) as f32 / (1u32 << 24) as f32
        };
        let p: Vec<Vec3> = (0..200).map(|_| Vec3::new(r(), r(), r())).collect();
        let tets = delaunay_tetrahedra(&p, 2.0, 0.0);
        assert!(tets.len() > 200);
        for t in &tets {
            assert!(volume(&p, t) > 0.0, "negative or flat tet {t:?}");
            // No point strictly inside the circumsphere (f64 check).
            let q = t.map(|v| p[v as usize].as_dvec3());
            let (b, c, d) = (q[1] - q[0], q[2] - q[0], q[3] - q[0]);
            let o = (c.cross(d) * b.length_squared()
                + d.cross(b) * c.length_squared()
                + b.cross(c) * d.length_squared())
                / (2.0 * b.dot(c.cross(d)));
            let r2 = o.length_squared();
            for x in &p {
                let d2 = (x.as_dvec3() - q[0] - o).length_squared();
                // Points were jittered by 2·10⁻⁴ before insertion.
                assert!(
                    d2 >= r2 * (1.0 - 2e-3),
                    "a point inside the circumsphere of {t:?}"
                );
            }
        }
    }

    #[test]
    fn delaunay_of_a_lattice_fills_it_and_respects_the_connection_length() {
        // A 5³ lattice block and a 3³ one two spacings away.
        let mut p: Vec<Vec3> = block(5, 5, 5, [0, 0, 0])
            .iter()
            .map(|q| Vec3::new(q[0] as f32, q[1] as f32, q[2] as f32))
            .collect();
        let split = p.len() as u32;
        p.extend(
            block(3, 3, 3, [7, 0, 0])
                .iter()
                .map(|q| Vec3::new(q[0] as f32, q[1] as f32, q[2] as f32)),
        );
        let tets = delaunay_tetrahedra(&p, 1.8, 0.1);
        let vol: f32 = tets.iter().map(|t| volume(&p, t)).sum();
        // Both blocks filled (4³ + 2³ unit cells), no tet across the gap.
        assert!((vol - 72.0).abs() < 1e-3, "volume {vol}");
        for t in &tets {
            assert!(volume(&p, t) > 0.0);
            let side = t[0] >= split;
            assert!(
                t.iter().all(|&v| (v >= split) == side),
                "a tet spans the gap"
            );
        }
    }
}
