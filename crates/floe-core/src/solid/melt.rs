//! Melting (docs/design.md §1.5): [`Solid::remove`] takes melted particles
//! out of the solid, rebuilds the clusters their tets reached, and gives
//! every piece the melt cut off a rest frame of its own (`split_off`, whose
//! search costs the pieces that fell off, never the piece that stays).

use super::{dedup, Change, Input, Solid, NONE};
use crate::params::Material;

/// The searches of [`Solid::split_off`].
#[derive(Clone, Debug, Default)]
pub(super) struct SplitScratch {
    /// Per particle: the search that reached it ([`NONE`]: none).
    region: Vec<u32>,
    parent: Vec<u32>,
    visited: Vec<Vec<u32>>,
    stack: Vec<Vec<u32>>,
    closed: Vec<u32>,
}

impl Solid {
    /// The solid particles in `melted` leave it: every tet that contains one
    /// dissolves, and only the clusters that change are rebuilt (docs/design.md
    /// §1.5): those seeded at a dissolved tet or at a particle left with no
    /// tet are removed; those holding a corner of a dissolved tet are grown
    /// again from their seed (every tet a cluster's growth visits has a
    /// corner among its members, so no other cluster can grow differently);
    /// and the clusters sharing a member whose cluster count changed get
    /// new weights `m/n_j` and rest shapes. Surviving clusters keep their
    /// slot, rotation and plastic state. Several events are applied
    /// together, each cluster rebuilt once, in slot order: the result does
    /// not depend on the order of `melted` nor on the thread count.
    pub fn remove(&mut self, p: Input, solids: &[Material], melted: &[u32]) -> Change {
        let p = &p;
        let mut change = Change::default();
        if melted.is_empty() || self.incidence.is_empty() {
            return change;
        }
        let mut sc = std::mem::take(&mut self.scratch);
        sc.touched.clear();
        sc.kill.clear();
        self.grower.work = 0;
        for &i in melted {
            self.leave_frame(i);
            while let Some(&t) = self.incidence.of(i as usize).last() {
                self.dissolve_tet(t, &mut sc);
                self.free_tets.push(t);
                change.tets_dissolved += 1;
            }
        }
        // The corners left with tets: if they no longer hang together, the
        // pieces that fell off get frames of their own.
        sc.group.clear();
        sc.group.extend(
            sc.touched
                .iter()
                .copied()
                .filter(|&v| !self.incidence.of(v as usize).is_empty()),
        );
        dedup(&mut sc.group);
        self.rebuild_around(p, solids, &mut sc, &mut change);
        // One search per piece (frame) the melts reached.
        let frame = &self.frame;
        sc.group.sort_by_key(|&v| (frame[v as usize], v));
        let mut at = 0;
        while at < sc.group.len() {
            let f = self.frame[sc.group[at] as usize];
            let end = at
                + sc.group[at..]
                    .iter()
                    .take_while(|&&v| self.frame[v as usize] == f)
                    .count();
            change.pieces_split += self.split_off(&sc.group[at..end], &mut sc.split);
            at = end;
        }
        change.work = self.grower.work;
        self.scratch = sc;
        change
    }

    /// Give every piece that the corners `sources` (particles in tets) no
    /// longer join to the rest a frame of its own (its references stay as
    /// they are; only a later join fits a new relation). A search grows
    /// from every source at once, one particle each in turn, merging where
    /// two meet; a search that runs out before meeting the last one still
    /// growing has found a piece that fell off. So the work is bounded by
    /// the pieces that fell off (times the number of sources), never by
    /// the piece that stays. Returns how many fell off.
    pub(super) fn split_off(&mut self, sources: &[u32], sp: &mut SplitScratch) -> u32 {
        if sources.len() < 2 {
            return 0;
        }
        let n = self.incidence.len();
        if sp.region.len() < n {
            sp.region.resize(n, NONE);
        }
        let k = sources.len();
        sp.parent.clear();
        sp.parent.extend(0..k as u32);
        while sp.visited.len() < k {
            sp.visited.push(Vec::new());
            sp.stack.push(Vec::new());
        }
        // The sources are distinct (sorted, deduplicated).
        for (r, &v) in sources.iter().enumerate() {
            sp.visited[r].clear();
            sp.stack[r].clear();
            sp.region[v as usize] = r as u32;
            sp.visited[r].push(v);
            sp.stack[r].push(v);
        }
        let find = |parent: &mut Vec<u32>, mut r: u32| {
            while parent[r as usize] != r {
                let up = parent[parent[r as usize] as usize];
                parent[r as usize] = up;
                r = up;
            }
            r
        };
        let mut growing = (0..k).filter(|&r| sp.parent[r] == r as u32).count();
        let mut closed = std::mem::take(&mut sp.closed);
        closed.clear();
        'search: while growing > 1 {
            for r in 0..k as u32 {
                if growing <= 1 {
                    break 'search;
                }
                if sp.parent[r as usize] != r || closed.contains(&r) {
                    continue;
                }
                let Some(v) = sp.stack[r as usize].pop() else {
                    // Ran out: a piece of its own.
                    closed.push(r);
                    growing -= 1;
                    continue;
                };
                self.grower.work += 5 * self.incidence.of(v as usize).len() as u64;
                for &t in self.incidence.of(v as usize) {
                    for u in self.tets[t as usize] {
                        let m = sp.region[u as usize];
                        if m == NONE {
                            sp.region[u as usize] = r;
                            sp.visited[r as usize].push(u);
                            sp.stack[r as usize].push(u);
                            continue;
                        }
                        let other = find(&mut sp.parent, m);
                        if other != r {
                            // Two searches met: one piece so far.
                            let (keep, gone) = if sp.visited[r as usize].len()
                                >= sp.visited[other as usize].len()
                            {
                                (r, other)
                            } else {
                                (other, r)
                            };
                            sp.parent[gone as usize] = keep;
                            let mut moved = std::mem::take(&mut sp.visited[gone as usize]);
                            sp.visited[keep as usize].append(&mut moved);
                            sp.visited[gone as usize] = moved;
                            let mut moved = std::mem::take(&mut sp.stack[gone as usize]);
                            sp.stack[keep as usize].append(&mut moved);
                            sp.stack[gone as usize] = moved;
                            growing -= 1;
                            if gone == r {
                                continue 'search;
                            }
                        }
                    }
                }
            }
        }
        for &r in &closed {
            let f = self.new_frame();
            // The piece keeps its references, so its pose is its old frame's.
            let old = self.frame[sp.visited[r as usize][0] as usize];
            if old != NONE {
                self.frame_rotation[f as usize] = self.frame_rotation[old as usize];
            }
            for k2 in 0..sp.visited[r as usize].len() {
                let v = sp.visited[r as usize][k2];
                self.leave_frame(v);
                self.join_frame(v, f);
            }
        }
        // Clear the marks of everything visited.
        for r in 0..k {
            for &v in &sp.visited[r] {
                sp.region[v as usize] = NONE;
            }
        }
        let fell_off = closed.len() as u32;
        sp.closed = closed;
        fell_off
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solid::tests::particles;
    use crate::tetra::{lattice_tetrahedra, tests::block};

    /// The work of one melt event does not grow with the solid: a melt at a
    /// top corner and one at a top face's centre (same lattice parity) cost
    /// the same in a 16³ and a 46³ solid, counted in elements read or
    /// written, and allocate nothing once the solid's buffers are warm.
    #[test]
    fn one_melt_costs_the_same_in_a_small_and_a_large_solid() {
        let material = Material::water();
        let mut cost = Vec::new();
        for n in [16i64, 46] {
            let pts = block(n, n, n, [0, 0, 0]);
            let p = particles(&pts);
            let solids = [material.clone()];
            let mut solid = Solid::new((&p).into(), lattice_tetrahedra(&pts), &solids);
            let at = |q: [i64; 3]| pts.iter().position(|&r| r == q).unwrap() as u32;
            // Warm up on the bottom face, far from the events measured.
            for q in [
                [0, 0, 0],
                [n / 2, 0, n / 2],
                [1, 0, 0],
                [n / 2 + 1, 0, n / 2],
            ] {
                solid.remove((&p).into(), &solids, &[at(q)]);
            }
            let c = if n == 16 { 8 } else { 22 };
            for (what, q) in [("corner", [0, n - 1, 0]), ("face centre", [c, n - 1, c])] {
                let before = crate::counting_alloc::bytes();
                let change = solid.remove((&p).into(), &solids, &[at(q)]);
                let bytes = crate::counting_alloc::bytes() - before;
                eprintln!("{n}³, {what}: {change:?}, {bytes} bytes");
                cost.push((n, what, change.work, bytes));
            }
        }
        for k in 0..2 {
            let (small, large) = (cost[k], cost[k + 2]);
            let ratio = large.2 as f64 / small.2 as f64;
            assert!(
                (ratio - 1.0).abs() <= 0.02,
                "{}: {} elements in 16³, {} in 46³",
                small.1,
                small.2,
                large.2
            );
            assert_eq!((small.3, large.3), (0, 0), "{}: bytes allocated", small.1);
        }
    }
}
