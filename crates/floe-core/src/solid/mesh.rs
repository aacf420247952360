//! The solid's tets (docs/design.md §1.2): tet slots (a free list keeps
//! every live tet's number while others come and go), the particle → tet
//! incidence, the geometry tests freezing needs, and the connected pieces
//! of the solid (union–find over the tets).

use super::{Input, Scratch, Solid, NONE};
use crate::tetra::{self, Tet};

/// The corners of a dissolved tet's slot.
pub(super) const DEAD: Tet = [u32::MAX; 4];

/// True when `x` is strictly inside the tet `r` (either orientation).
pub(super) fn inside(r: &[glam::DVec3; 4], x: glam::DVec3) -> bool {
    let o = tetra::orient(r[0], r[1], r[2], r[3]);
    let s = [
        tetra::orient(x, r[1], r[2], r[3]),
        tetra::orient(r[0], x, r[2], r[3]),
        tetra::orient(r[0], r[1], x, r[3]),
        tetra::orient(r[0], r[1], r[2], x),
    ];
    let eps = 1e-9 * o.abs();
    s.iter().all(|&v| v * o.signum() > eps)
}

/// True when two tets that share a corner overlap: a corner or the
/// centroid of one strictly inside the other.
pub(super) fn overlaps(a: &[glam::DVec3; 4], b: &[glam::DVec3; 4]) -> bool {
    let centroid = |q: &[glam::DVec3; 4]| (q[0] + q[1] + q[2] + q[3]) * 0.25;
    inside(b, centroid(a))
        || inside(a, centroid(b))
        || a.iter().any(|&x| inside(b, x))
        || b.iter().any(|&x| inside(a, x))
}

impl Solid {
    /// The lattice spacing (or a cloud's): the shortest edge of the first
    /// tet (m), 1 without tets.
    pub(super) fn first_edge(&self, p: &Input) -> f32 {
        self.tets.first().map_or(1.0, |t| {
            let q = t.map(|v| p.x[v as usize]);
            let mut e = f32::INFINITY;
            for a in 0..4 {
                for b in a + 1..4 {
                    e = e.min((q[a] - q[b]).length());
                }
            }
            e
        })
    }

    pub(super) fn add_tet(&mut self, t: Tet, touched: &mut Vec<u32>) -> u32 {
        let slot = match self.free_tets.pop() {
            Some(k) => {
                self.tets[k as usize] = t;
                k
            }
            None => {
                self.tets.push(t);
                self.tet_cluster.push(NONE);
                (self.tets.len() - 1) as u32
            }
        };
        for &v in &t {
            self.incidence.push(v as usize, slot);
            touched.push(v);
        }
        self.live_tets += 1;
        slot
    }

    /// Add the positively oriented tet `t` in a free slot; notes its corners
    /// in `touched`.
    /// Take tet `t` out of the solid: its corners are touched and a
    /// cluster seeded at it goes with it. The slot is not freed (the
    /// caller frees it, after any tets that replace it took theirs).
    pub(super) fn dissolve_tet(&mut self, t: u32, sc: &mut Scratch) {
        let tet = std::mem::replace(&mut self.tets[t as usize], DEAD);
        for &v in &tet {
            self.grower.work += 1 + self.incidence.of(v as usize).len() as u64;
            self.incidence.remove(v as usize, t);
            sc.touched.push(v);
        }
        let c = self.tet_cluster[t as usize];
        if c != NONE {
            sc.kill.push(c);
        }
        self.live_tets -= 1;
    }

    /// True when no tet but `t` has the face `f`: the face is on the
    /// solid's surface.
    pub(super) fn on_surface(&self, f: [u32; 3], t: u32) -> bool {
        !self.incidence.of(f[0] as usize).iter().any(|&u| {
            u != t && {
                let q = self.tets[u as usize];
                q.contains(&f[1]) && q.contains(&f[2])
            }
        })
    }

    /// Union–find over the tets whose four corners pass `keep`: each
    /// particle's parent link into `parent` (follow with [`root`] to its
    /// piece's root).
    pub(crate) fn union(
        &self,
        particles: usize,
        keep: impl Fn(usize) -> bool,
        parent: &mut Vec<u32>,
    ) {
        parent.clear();
        parent.extend(0..particles as u32);
        for t in self.tets().filter(|t| t.iter().all(|&v| keep(v as usize))) {
            let a = root(parent, t[0]);
            for &v in &t[1..] {
                let b = root(parent, v);
                if a != b {
                    parent[b as usize] = a;
                }
            }
        }
    }

    /// Connected pieces of the solid (particles joined through tets), by
    /// union–find. For the stats only: the simulation never needs them.
    pub fn pieces(&self, particles: usize) -> usize {
        let mut parent = Vec::new();
        self.union(particles, |_| true, &mut parent);
        (0..particles)
            .filter(|&i| !self.tets_of(i).is_empty() && root(&mut parent, i as u32) == i as u32)
            .count()
    }
}

/// The root of `i` in a union–find `parent` array, halving paths on the way.
pub(crate) fn root(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let up = parent[parent[i as usize] as usize];
        parent[i as usize] = up;
        i = up;
    }
    i
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Material;
    use crate::solid::tests::particles;
    use crate::tetra::{lattice_tetrahedra, tests::block};

    #[test]
    fn pieces_counts_unconnected_blocks() {
        let a = block(3, 3, 3, [0, 0, 0]);
        let b = block(3, 3, 3, [3, 0, 0]);
        let split = a.len() as u32;
        let mut tets = lattice_tetrahedra(&a);
        tets.extend(lattice_tetrahedra(&b).iter().map(|t| t.map(|v| v + split)));
        let all: Vec<[i64; 3]> = a.iter().chain(&b).copied().collect();
        let p = particles(&all);
        let solid = Solid::new((&p).into(), tets, &[Material::water()]);
        assert_eq!(solid.pieces(p.len()), 2);
        assert!(!solid.share_tet(split as usize - 1, split));
    }
}
