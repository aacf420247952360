//! Tetrahedra over particles that lie on the simulation lattice (the solid's
//! structure, paper §2.2; DESIGN.md §1.2). Groundwork for the solid: not yet
//! used by the step.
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

use std::collections::HashMap;

/// A tetrahedron: four particle indices, positively oriented.
pub type Tet = [u32; 4];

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

/// Compressed rows of the tetrahedra around each particle:
/// `tets[offsets[i]..offsets[i + 1]]` are the tets that contain particle `i`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Incidence {
    pub offsets: Vec<u32>,
    pub tets: Vec<u32>,
}

impl Incidence {
    /// The incidence of `tets` over `particles` particles.
    pub fn new(particles: usize, tets: &[Tet]) -> Self {
        let mut offsets = vec![0u32; particles + 1];
        for t in tets {
            for &v in t {
                offsets[v as usize + 1] += 1;
            }
        }
        for i in 0..particles {
            offsets[i + 1] += offsets[i];
        }
        let mut cursor = offsets.clone();
        let mut out = vec![0u32; offsets[particles] as usize];
        for (k, t) in tets.iter().enumerate() {
            for &v in t {
                out[cursor[v as usize] as usize] = k as u32;
                cursor[v as usize] += 1;
            }
        }
        Self { offsets, tets: out }
    }

    /// The tets that contain particle `i`, in increasing order.
    pub fn of(&self, i: usize) -> &[u32] {
        &self.tets[self.offsets[i] as usize..self.offsets[i + 1] as usize]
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
        let inc = Incidence::new(p.len(), &tets);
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
}
