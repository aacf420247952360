//! The solid's clusters (paper §2.2; docs/design.md §1.2): cluster slots
//! (a free list keeps a cluster's number, warm-start rotation and plastic
//! state while others come and go), their member entries in one buffer,
//! the owner rows (the clusters of each particle), each cluster's rest
//! shape from the reference positions with the weights `m_j / n_j`, and
//! each particle's outward direction. [`Solid::rebuild_around`] rebuilds
//! just the clusters a change of the tets reaches, for melting and
//! freezing alike. How one cluster grows through the tets is
//! [`crate::clusters`].

use super::{dedup, first_time, Change, Input, Scratch, Solid, DEAD, NONE, SCANNED, SLOT};
use crate::clusters::Seed;
use crate::params::{ClusterKind, Material};
use glam::{DQuat, DVec3, Mat3, Vec3};

/// Entries per particle reserved while a solid is built (`Solid::new`).
pub(super) const RESERVED_CLUSTER_SIZE: u32 = 128;

impl Solid {
    /// Grow the clusters of a solid being built, every particle seed then
    /// every tet seed, and fill the owner rows (rest shapes not yet
    /// computed).
    pub(super) fn grow_every_cluster(&mut self, p: &Input, solids: &[Material]) {
        let n = p.len();
        // The entries grow cluster by cluster; doubling buffers would hold
        // up to twice what they fill at the peak of the build (a 97k cube:
        // 360 MB resident after the build). Room for every particle's
        // cluster at the largest size is reserved instead: address space
        // that is never written takes no memory. (Capped, for scenes with
        // huge `cluster_max`; past it the buffers grow as before.)
        let largest = solids
            .iter()
            .map(|m| m.solid.clusters.max)
            .max()
            .unwrap_or(0);
        let room = n.saturating_mul(largest.min(RESERVED_CLUSTER_SIZE) as usize);
        self.reserve_entries(room);
        for i in 0..n as u32 {
            if self.seeds_at_particle(p, solids, i) {
                self.add_cluster(p, solids, Seed::Particle(i));
            }
        }
        for t in 0..self.tets.len() as u32 {
            if self.seeds_at_tet(p, solids, t) {
                self.add_cluster(p, solids, Seed::Tet(t));
            }
        }
        self.shrink_entries();
        self.refill_owners(n);
    }

    /// The rest shape of every cluster and the outward direction of every
    /// particle, once the clusters are grown.
    pub(super) fn shape_every_cluster(&mut self, p: &Input) {
        for c in 0..self.seed.len() {
            self.rest_shape(p, c);
        }
        for i in 0..p.len() {
            self.update_outward(i);
        }
    }

    /// Room for `more` member entries in every per-entry buffer, where the
    /// system grants the address space (where it does not, they grow).
    pub(super) fn reserve_entries(&mut self, more: usize) {
        let _ = self.members.try_reserve(more);
        let _ = self.build_scanned.try_reserve(more);
    }

    /// Give back the per-entry buffers' room beyond a fifth of what they
    /// hold (clusters that outgrow their range move to the end).
    pub(super) fn shrink_entries(&mut self) {
        let keep = self.members.len() + self.members.len() / 5;
        self.members.shrink_to(keep);
    }

    /// The member entries of cluster slot `c`.
    pub(super) fn entries(&self, c: usize) -> std::ops::Range<usize> {
        let s = self.start[c] as usize;
        s..s + self.len[c] as usize
    }

    /// True when particle `i` grows a cluster of its own: its material
    /// clusters per particle and it is in a tet.
    pub(super) fn seeds_at_particle(&self, p: &Input, solids: &[Material], i: u32) -> bool {
        solids[p.material[i as usize] as usize].solid.cluster_kind == ClusterKind::Particle
            && !self.incidence.of(i as usize).is_empty()
    }

    /// True when tet `t` is live and grows a cluster of its own.
    pub(super) fn seeds_at_tet(&self, p: &Input, solids: &[Material], t: u32) -> bool {
        let tet = self.tets[t as usize];
        tet != DEAD
            && solids[p.material[tet[0] as usize] as usize]
                .solid
                .cluster_kind
                == ClusterKind::Tet
    }

    /// Grow the cluster of `seed` into a free slot and enter its members
    /// (rest shape not yet computed).
    pub(super) fn add_cluster(&mut self, p: &Input, solids: &[Material], seed: Seed) {
        let c = match self.free_clusters.pop() {
            Some(c) => c,
            None => {
                self.seed.push(None);
                self.start.push(self.members.len() as u32);
                self.len.push(0);
                self.cap.push(0);
                self.rotation.push(DQuat::IDENTITY);
                self.cluster_material.push(0);
                self.rest_moment_inv.push(Mat3::IDENTITY);
                self.plastic.push(Mat3::IDENTITY);
                self.rest_centre.push(Vec3::ZERO);
                (self.seed.len() - 1) as u32
            }
        };
        let ci = c as usize;
        self.seed[ci] = Some(seed);
        self.rotation[ci] = DQuat::IDENTITY;
        self.plastic[ci] = Mat3::IDENTITY;
        match seed {
            Seed::Particle(i) => self.particle_cluster[i as usize] = c,
            Seed::Tet(t) => self.tet_cluster[t as usize] = c,
        }
        self.live_clusters += 1;
        self.grow_cluster(p, solids, ci);
    }

    /// The owner rows from the member entries and the flags kept while the
    /// solid was built, packed (each row in increasing cluster order); the
    /// flags are dropped.
    pub(super) fn refill_owners(&mut self, particles: usize) {
        let (members, start, len) = (&self.members, &self.start, &self.len);
        let scanned = &self.build_scanned;
        let pairs = (0..start.len()).flat_map(move |c| {
            let s = start[c] as usize;
            (s..s + len[c] as usize).map(move |e| {
                let flag = if scanned[e] { SCANNED } else { 0 };
                (members[e], c as u32 | flag)
            })
        });
        self.owners.refill(particles, pairs);
        self.build_scanned = Vec::new();
    }

    /// Grow cluster slot `c` from its seed into its entries (the old members
    /// must have left the owner rows) and enter the new members there.
    pub(super) fn grow_cluster(&mut self, p: &Input, solids: &[Material], c: usize) {
        let seed = self.seed[c].expect("a live cluster");
        let first = match seed {
            Seed::Particle(i) => i,
            Seed::Tet(t) => self.tets[t as usize][0],
        };
        let limits = solids[p.material[first as usize] as usize].solid.clusters;
        let mut grown = std::mem::take(&mut self.grown);
        grown.clear();
        self.grower.grow(
            seed,
            limits,
            &self.tets,
            &self.incidence,
            &self.reference,
            p.id,
            &mut grown,
        );
        let len = grown.len();
        self.live_members = self.live_members + len - self.len[c] as usize;
        if len > self.cap[c] as usize {
            // Move to the end of the entries with the room it needs.
            let at = self.members.len();
            let end = at + len;
            self.members.resize(end, 0);
            if self.owners.is_empty() {
                self.build_scanned.resize(end, false);
            }
            self.start[c] = at as u32;
            self.cap[c] = len as u32;
        }
        self.len[c] = len as u32;
        self.grower.work += 3 * len as u64;
        let s = self.start[c] as usize;
        let centre = self.rest_centre[c].as_dvec3();
        for (k, &j) in grown.iter().enumerate() {
            self.members[s + k] = j;
            // The stored centre; its rest shape adds the change.
            self.centre_sum[j as usize] += centre;
            let scanned = self.grower.scanned(j);
            // While the solid is built, the rows are filled at the end.
            if self.owners.is_empty() {
                self.build_scanned[s + k] = scanned;
            } else {
                let flag = if scanned { SCANNED } else { 0 };
                self.owners.push(j as usize, c as u32 | flag);
            }
        }
        self.cluster_material[c] = p.material[grown[0] as usize];
        self.grown = grown;
    }

    /// Take the clusters `gone` out of their members' owner rows, noting
    /// each member not seen yet in `sc.changed` with its cluster count
    /// before (`sc.count0`). Each member's row is filtered once, however
    /// many of its clusters go.
    pub(super) fn detach(&mut self, gone: &[u32], sc: &mut Scratch) {
        let g = sc.next_generation(self.seed.len(), self.owners.len());
        for &c in gone {
            sc.cluster_mark[c as usize] = g;
        }
        for &c in gone {
            let centre = self.rest_centre[c as usize].as_dvec3();
            let r = self.entries(c as usize);
            self.grower.work += r.len() as u64;
            for e in r {
                let j = self.members[e] as usize;
                self.centre_sum[j] -= centre;
                if !first_time(&mut sc.particle_mark, g, j as u32) {
                    continue;
                }
                self.grower.work += 1 + self.owners.of(j).len() as u64;
                if sc.count0[j] == NONE {
                    sc.count0[j] = self.owners.of(j).len() as u32;
                    sc.changed.push(j as u32);
                }
                let marks = &sc.cluster_mark;
                self.owners.retain(j, |o| marks[(o & SLOT) as usize] != g);
            }
        }
    }

    /// After cluster slot `c` was grown, note its members not seen yet with
    /// their cluster count before (this cluster added one entry each).
    pub(super) fn note_members(&mut self, c: usize, seen: &mut Vec<u32>, count0: &mut [u32]) {
        for e in self.entries(c) {
            let j = self.members[e] as usize;
            if count0[j] == NONE {
                count0[j] = self.owners.of(j).len() as u32 - 1;
                seen.push(j as u32);
            }
        }
    }

    /// Free cluster slot `c` (its members detached already).
    pub(super) fn free_cluster(&mut self, c: usize) {
        match self.seed[c].take() {
            Some(Seed::Particle(i)) => self.particle_cluster[i as usize] = NONE,
            Some(Seed::Tet(t)) => self.tet_cluster[t as usize] = NONE,
            None => return,
        }
        self.live_members -= self.len[c] as usize;
        self.len[c] = 0;
        self.live_clusters -= 1;
        self.free_clusters.push(c as u32);
    }

    /// The rest centre and `A_qq⁻¹` of cluster slot `c`, from the reference
    /// positions and each member's weight `m_j / n_j` (its current cluster
    /// count).
    pub(super) fn rest_shape(&mut self, p: &Input, c: usize) {
        let r = self.entries(c);
        if r.is_empty() {
            return;
        }
        self.grower.work += 3 * r.len() as u64;
        let weight = |j: usize| p.mass[j] / self.owners.of(j).len() as f32;
        // The rest centre relative to the first member keeps f32 sums small.
        let origin = self.reference[self.members[r.start] as usize];
        let (mut sw, mut sx) = (0.0f32, Vec3::ZERO);
        for &j in &self.members[r.clone()] {
            let w = weight(j as usize);
            sw += w;
            sx += (self.reference[j as usize] - origin) * w;
        }
        let centre = sx / sw;
        let mut aqq = Mat3::ZERO;
        for &j in &self.members[r] {
            let d = self.reference[j as usize] - origin - centre;
            let wd = d * weight(j as usize);
            aqq += Mat3::from_cols(wd * d.x, wd * d.y, wd * d.z);
        }
        let (old, new) = (self.rest_centre[c], origin + centre);
        self.rest_centre[c] = new;
        let change = new.as_dvec3() - old.as_dvec3();
        for &j in &self.members[self.entries(c)] {
            self.centre_sum[j as usize] += change;
        }
        let scale = aqq
            .to_cols_array()
            .iter()
            .map(|v| v.abs())
            .fold(0.0, f32::max);
        self.rest_moment_inv[c] = if aqq.determinant().abs() > 1e-12 * scale.powi(3) {
            aqq.inverse()
        } else {
            Mat3::IDENTITY
        };
    }

    /// Particle `i`'s outward direction from its clusters' rest centres.
    pub(super) fn update_outward(&mut self, i: usize) {
        let owners = self.owners.of(i);
        self.grower.work += 3;
        self.outward[i] = Vec3::ZERO;
        self.outward_cluster[i] = NONE;
        if owners.is_empty() {
            self.centre_sum[i] = DVec3::ZERO;
            return;
        }
        // The mean offset from the centres of the clusters it is in:
        // about zero inside a solid, outward at its surface.
        let mean = self.reference[i] - (self.centre_sum[i] / owners.len() as f64).as_vec3();
        if mean.length() > 0.25 * self.spacing {
            self.outward[i] = mean.normalize();
        }
        // Its own cluster when it has one, else the lowest slot (the choice
        // must not depend on the order of the owner row).
        let own = self.particle_cluster[i];
        self.outward_cluster[i] = if own != NONE {
            own
        } else {
            owners.iter().map(|&o| o & SLOT).min().unwrap_or(NONE)
        };
    }

    /// Rebuild the clusters around a change of the tets: `sc.touched` holds
    /// the corners of every tet added or dissolved, `sc.kill` the clusters
    /// whose seed tet dissolved, `sc.seeds` the seeds of new clusters.
    pub(super) fn rebuild_around(
        &mut self,
        p: &Input,
        solids: &[Material],
        sc: &mut Scratch,
        change: &mut Change,
    ) {
        dedup(&mut sc.touched);
        sc.regrow.clear();
        for &v in &sc.touched {
            self.grower.work += 1 + self.owners.of(v as usize).len() as u64;
            let c = self.particle_cluster[v as usize];
            if c != NONE && self.incidence.of(v as usize).is_empty() {
                sc.kill.push(c);
            }
            // Only the clusters that read this corner's tets; the others
            // only reached it (the last layer) and grow as they did.
            for &o in self.owners.of(v as usize) {
                if o & SCANNED != 0 {
                    sc.regrow.push(o & SLOT);
                }
            }
        }
        dedup(&mut sc.kill);
        dedup(&mut sc.regrow);
        sc.regrow.retain(|c| sc.kill.binary_search(c).is_err());
        // Every member the change reaches, with its cluster count before
        // (`count0`), so that only those whose count changed reweigh others.
        let n = self.incidence.len();
        if sc.count0.len() < n {
            sc.count0.resize(n, NONE);
        }
        sc.changed.clear();
        let mut gone = std::mem::take(&mut sc.gone);
        gone.clear();
        gone.extend_from_slice(&sc.kill);
        gone.extend_from_slice(&sc.regrow);
        self.detach(&gone, sc);
        sc.gone = gone;
        for &c in &sc.kill {
            self.free_cluster(c as usize);
        }
        for &c in &sc.regrow {
            self.grow_cluster(p, solids, c as usize);
            self.note_members(c as usize, &mut sc.changed, &mut sc.count0);
        }
        for k in 0..sc.seeds.len() {
            let seed = sc.seeds[k];
            self.add_cluster(p, solids, seed);
            let c = match seed {
                Seed::Particle(i) => self.particle_cluster[i as usize],
                Seed::Tet(t) => self.tet_cluster[t as usize],
            };
            sc.regrow.push(c);
            self.note_members(c as usize, &mut sc.changed, &mut sc.count0);
        }
        // (Each particle is listed once in `changed`; the order of the
        // lists below does not matter: each cluster's rest shape and each
        // particle's outward direction is computed on its own.)
        let (owners, count0) = (&self.owners, &mut sc.count0);
        sc.changed.retain(|&j| {
            let before = std::mem::replace(&mut count0[j as usize], NONE);
            owners.of(j as usize).len() as u32 != before
        });
        // Weights m/n_j changed for every cluster holding a member whose
        // count changed: a second ring around the event.
        let g = sc.next_generation(self.seed.len(), n);
        sc.reweigh.clear();
        for &c in sc.regrow.iter().chain(&sc.reframed) {
            if first_time(&mut sc.cluster_mark, g, c) {
                sc.reweigh.push(c);
            }
        }
        sc.reframed.clear();
        for &j in &sc.changed {
            self.grower.work += 1 + self.owners.of(j as usize).len() as u64;
            for &o in self.owners.of(j as usize) {
                let c = o & SLOT;
                if first_time(&mut sc.cluster_mark, g, c) {
                    sc.reweigh.push(c);
                }
            }
        }
        for &c in &sc.reweigh {
            self.rest_shape(p, c as usize);
        }
        // Outward directions follow the offsets of every member of those,
        // and of the particles whose count changed (to none, too).
        for &j in &sc.changed {
            sc.particle_mark[j as usize] = g;
        }
        for &c in &sc.reweigh {
            for &j in self.members_of(c as usize) {
                if first_time(&mut sc.particle_mark, g, j) {
                    sc.changed.push(j);
                }
            }
        }
        for &j in &sc.changed {
            self.update_outward(j as usize);
        }
        change.clusters_removed += sc.kill.len() as u32;
        change.clusters_regrown += (sc.regrow.len() - sc.seeds.len()) as u32;
        change.clusters_added += sc.seeds.len() as u32;
        change.clusters_reweighed += sc.reweigh.len() as u32;
        sc.seeds.clear();
    }

    /// Move the clusters' entries down over the room left between them, in
    /// the order they lie in (each moves down or stays), so that the entry
    /// buffers hold nothing else.
    pub(super) fn pack_members(&mut self) {
        let mut by_start = std::mem::take(&mut self.scratch.kill);
        by_start.clear();
        by_start.extend((0..self.seed.len() as u32).filter(|&c| self.len[c as usize] > 0));
        by_start.sort_unstable_by_key(|&c| self.start[c as usize]);
        let mut at = 0usize;
        for &c in &by_start {
            let c = c as usize;
            let r = self.entries(c);
            self.members.copy_within(r.clone(), at);
            self.start[c] = at as u32;
            self.cap[c] = self.len[c];
            at += r.len();
        }
        // Free slots keep no room.
        for c in 0..self.seed.len() {
            if self.len[c] == 0 {
                self.start[c] = at as u32;
                self.cap[c] = 0;
            }
        }
        self.members.truncate(at);
        self.scratch.kill = by_start;
    }

    /// Mean particles per cluster (0 without clusters).
    pub fn mean_cluster_size(&self) -> f64 {
        if self.live_clusters == 0 {
            0.0
        } else {
            self.live_members as f64 / self.live_clusters as f64
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::Particles;
    use crate::solid::tests::particles;
    use crate::tetra::{lattice_tetrahedra, tests::block};

    #[test]
    fn member_weights_centre_every_rest_shape_and_remap_keeps_it() {
        let pts = block(4, 3, 3, [0, 0, 0]);
        let mut p = particles(&pts);
        let solid = Solid::new((&p).into(), lattice_tetrahedra(&pts), &[Material::water()]);
        assert_eq!(solid.cluster_count(), pts.len());
        // Each particle's owner row names the clusters it is a member of.
        let rows_match = |s: &Solid| {
            (0..s.seed.len()).all(|c| {
                s.members_of(c).iter().all(|&j| {
                    s.owners(j as usize)
                        .iter()
                        .filter(|&&o| o & SLOT == c as u32)
                        .count()
                        == 1
                })
            }) && (0..s.owners.len()).all(|i| {
                s.owners(i)
                    .iter()
                    .all(|&o| s.members_of((o & SLOT) as usize).contains(&(i as u32)))
            })
        };
        assert!(rows_match(&solid));
        // With the weights m/n, every rest offset x⁰ − c⁰ sums to zero.
        for k in 0..solid.seed.len() {
            let s: Vec3 = solid
                .members_of(k)
                .iter()
                .map(|&j| {
                    let j = j as usize;
                    let w = p.mass[j] / solid.owners(j).len() as f32;
                    (solid.reference[j] - solid.rest_centre[k]) * w
                })
                .sum();
            assert!(s.length() < 1e-5, "cluster {k}: Σ w d⁰ = {s}");
        }
        // Reverse the particle order: the same tets and clusters by id.
        let by_id = |s: &Solid, p: &Particles| {
            let mut t: Vec<[u32; 4]> = s.tets().map(|t| t.map(|v| p.id[v as usize])).collect();
            t.sort();
            t
        };
        let before = by_id(&solid, &p);
        let order: Vec<u32> = (0..p.len() as u32).rev().collect();
        let mut moved = solid.clone();
        p.permute(&order, &mut Default::default());
        moved.remap(&order);
        assert_eq!(by_id(&moved, &p), before);
        assert!(rows_match(&moved));
        assert_eq!(moved.pieces(p.len()), 1);
    }

    #[test]
    fn surface_normals_point_out_of_the_faces_and_vanish_inside() {
        let pts = block(7, 7, 7, [0, 0, 0]);
        let p = particles(&pts);
        let solid = Solid::new((&p).into(), lattice_tetrahedra(&pts), &[Material::water()]);
        let at = |q: [i64; 3]| pts.iter().position(|&r| r == q).unwrap();
        let top = solid.surface_normal(at([3, 6, 3]));
        assert!(top.dot(Vec3::Y) > 0.99, "top face normal {top}");
        let side = solid.surface_normal(at([0, 3, 3]));
        assert!(side.dot(-Vec3::X) > 0.99, "side face normal {side}");
        assert_eq!(solid.surface_normal(at([3, 3, 3])), Vec3::ZERO);
    }
}
