//! Shape-matching clusters grown through neighbouring tetrahedra (paper
//! §2.2; docs/design.md §1.2), built by [`crate::solid`].
//!
//! The cluster of particle `i` starts with the particles of the tets that
//! contain `i`; layer `k` adds the particles of every tet that shares a
//! particle with the tets taken so far (the 1-ring) and was not taken yet.
//! Growth goes `depth` layers deep, further while the cluster has fewer than
//! `min` particles and the solid has more to give, and stops at `max`
//! particles: when a layer would overshoot, its particles are taken nearest
//! first in the rest shape, whole shells of equally distant particles at a
//! time (a symmetric solid keeps symmetric clusters; ties by stable id only
//! if a cluster would otherwise have under 4 particles), so the result is
//! deterministic. A per-tet cluster ([`Seed::Tet`]) starts from the tet's
//! four particles and grows the same way. Because growth follows tets, not a radius, two solids that
//! are not connected never share a cluster.

use crate::rows::Rows;
use crate::tetra::Tet;
use glam::Vec3;

/// Growth limits of the clusters of one material.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ClusterLimits {
    /// Layers of neighbour tets, ≥ 1.
    pub depth: u32,
    /// Fewest particles per cluster: a cluster grows more layers until
    /// it has them (or its piece has no more).
    pub min: u32,
    /// Most particles per cluster: the last layer is cut, nearest first.
    pub max: u32,
}

/// Clusters in compressed rows: the members of cluster `c` are
/// `members[offsets[c]..offsets[c + 1]]`, its centre particle first.
#[cfg(test)]
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Clusters {
    pub offsets: Vec<u32>,
    pub members: Vec<u32>,
}

#[cfg(test)]
impl Clusters {
    /// The members of cluster `c`.
    pub fn of(&self, c: usize) -> &[u32] {
        &self.members[self.offsets[c] as usize..self.offsets[c + 1] as usize]
    }

    /// Number of clusters.
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }
}

/// Where a cluster starts growing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Seed {
    /// The cluster of a particle: it and the tets that contain it.
    Particle(u32),
    /// The cluster of a tet: its four particles.
    Tet(u32),
}

#[cfg(test)]
/// One cluster per particle that belongs to a tet, grown over `tets`;
/// `rest` are rest positions and `id` stable ids (for ties).
pub fn per_particle(
    tets: &[Tet],
    incidence: &Rows,
    rest: &[Vec3],
    id: &[u32],
    limits: ClusterLimits,
) -> Clusters {
    let seeds: Vec<(Seed, ClusterLimits)> = (0..rest.len())
        .filter(|&i| !incidence.of(i).is_empty())
        .map(|i| (Seed::Particle(i as u32), limits))
        .collect();
    grow(tets, incidence, rest, id, &seeds)
}

/// One cluster per seed, in the seeds' order, each grown with its limits.
#[cfg(test)]
pub fn grow(
    tets: &[Tet],
    incidence: &Rows,
    rest: &[Vec3],
    id: &[u32],
    seeds: &[(Seed, ClusterLimits)],
) -> Clusters {
    let mut out = Clusters {
        offsets: Vec::with_capacity(seeds.len() + 1),
        members: Vec::new(),
    };
    out.offsets.push(0);
    let mut grower = Grower::default();
    for &(seed, limits) in seeds {
        grower.grow(seed, limits, tets, incidence, rest, id, &mut out.members);
        out.offsets.push(out.members.len() as u32);
    }
    out
}

/// Grows one cluster at a time, reusing its memory: generation stamps
/// instead of sets cleared for every cluster, so that growing a cluster
/// costs what it visits, not the size of the solid.
#[derive(Clone, Debug, Default)]
pub struct Grower {
    tet_seen: Vec<u32>,
    particle_seen: Vec<u32>,
    /// Particles whose tets were scanned for the next layer.
    particle_scanned: Vec<u32>,
    stamp: u32,
    frontier: Vec<u32>,
    next: Vec<u32>,
    layer: Vec<u32>,
    /// The layer with its sort keys (distance² from the centre, id).
    keyed: Vec<(u64, u32)>,
    /// Elements read or written so far (tet corners visited, incidence
    /// entries scanned, members written): the work count the locality
    /// test compares.
    pub work: u64,
}

impl Grower {
    /// A fresh stamp, the stamp arrays covering `tets` tets and `particles`
    /// particles.
    fn next_stamp(&mut self, tets: usize, particles: usize) -> u32 {
        if self.stamp == u32::MAX {
            self.tet_seen.fill(u32::MAX);
            self.particle_seen.fill(u32::MAX);
            self.particle_scanned.fill(u32::MAX);
            self.stamp = 0;
        }
        if self.tet_seen.len() < tets {
            self.tet_seen.resize(tets, u32::MAX);
        }
        if self.particle_seen.len() < particles {
            self.particle_seen.resize(particles, u32::MAX);
            self.particle_scanned.resize(particles, u32::MAX);
        }
        let s = self.stamp;
        self.stamp += 1;
        s
    }

    /// After [`Grower::grow`]: whether the growth read particle `v`'s tets
    /// (the seed particle, and every member of a layer before the last).
    /// Only a change to a tet of such a member can change the cluster: the
    /// growth never looked at the others.
    #[inline]
    pub fn scanned(&self, v: u32) -> bool {
        self.particle_scanned
            .get(v as usize)
            .is_some_and(|&s| s == self.stamp.wrapping_sub(1))
    }

    /// Append the members of the cluster of `seed` to `out` (its centre
    /// particle first for a particle seed). `tets` may hold dead slots that
    /// `incidence` does not list.
    #[allow(clippy::too_many_arguments)]
    pub fn grow(
        &mut self,
        seed: Seed,
        limits: ClusterLimits,
        tets: &[Tet],
        incidence: &Rows,
        rest: &[Vec3],
        id: &[u32],
        out: &mut Vec<u32>,
    ) {
        let stamp = self.next_stamp(tets.len(), rest.len());
        let Self {
            tet_seen,
            particle_seen,
            particle_scanned,
            frontier,
            next,
            layer,
            keyed,
            work,
            ..
        } = self;
        let start = out.len();
        frontier.clear();
        // The point members are sorted around: the seed particle, or the
        // seed tet's centroid.
        let centre = match seed {
            Seed::Particle(i) => {
                out.push(i);
                particle_seen[i as usize] = stamp;
                // Its tets are the first layer's: scanned.
                particle_scanned[i as usize] = stamp;
                frontier.extend_from_slice(incidence.of(i as usize));
                rest[i as usize]
            }
            Seed::Tet(t) => {
                frontier.push(t);
                tets[t as usize]
                    .iter()
                    .map(|&v| rest[v as usize])
                    .sum::<Vec3>()
                    * 0.25
            }
        };
        for &t in frontier.iter() {
            tet_seen[t as usize] = stamp;
        }
        let mut depth = 0;
        loop {
            // The particles this layer's tets bring, nearest first.
            layer.clear();
            *work += 4 * frontier.len() as u64;
            for &t in frontier.iter() {
                for &v in &tets[t as usize] {
                    if particle_seen[v as usize] != stamp {
                        particle_seen[v as usize] = stamp;
                        layer.push(v);
                    }
                }
            }
            // By distance, then id, in one integer key (the bits of a
            // non-negative f32 order as it does); ids are unique, so the
            // order is that of a stable sort.
            keyed.clear();
            keyed.extend(layer.iter().map(|&v| {
                let d = (rest[v as usize] - centre).length_squared();
                (
                    (u64::from(d.to_bits()) << 32) | u64::from(id[v as usize]),
                    v,
                )
            }));
            keyed.sort_unstable_by_key(|k| k.0);
            layer.clear();
            layer.extend(keyed.iter().map(|k| k.1));
            let room = (limits.max as usize).saturating_sub(out.len() - start);
            let full = layer.len() >= room;
            let take = take_of_layer(keyed, room, out.len() - start);
            out.extend(layer.iter().take(take));
            *work += layer.len() as u64;
            let size = out.len() - start;
            if full || (depth >= limits.depth && size >= limits.min as usize) {
                break;
            }
            // The next layer: tets sharing a particle with this one's, not
            // taken yet (each particle's tets scanned once).
            next.clear();
            for &t in frontier.iter() {
                for &v in &tets[t as usize] {
                    if particle_scanned[v as usize] == stamp {
                        continue;
                    }
                    particle_scanned[v as usize] = stamp;
                    *work += incidence.of(v as usize).len() as u64;
                    for &u in incidence.of(v as usize) {
                        if tet_seen[u as usize] != stamp {
                            tet_seen[u as usize] = stamp;
                            next.push(u);
                        }
                    }
                }
            }
            if next.is_empty() {
                break; // the whole connected solid is in the cluster
            }
            std::mem::swap(frontier, next);
            depth += 1;
        }
    }
}

/// How many particles of a layer, sorted by distance (`keyed`: the
/// distance's bits in the high half of each key), a cluster of `size`
/// members with `room` for more takes: all that fit, but not part of a
/// shell of equally distant particles. Which of them to keep would be an
/// arbitrary (id) choice that makes a symmetric solid respond lopsidedly;
/// so the shells that fit are kept, unless that leaves a cluster too
/// small to match (under 4 particles): then the cut is by id.
fn take_of_layer(keyed: &[(u64, u32)], room: usize, size: usize) -> usize {
    let take = room.min(keyed.len());
    if take == keyed.len() || take == 0 {
        return take;
    }
    let dist = |k: usize| f32::from_bits((keyed[k].0 >> 32) as u32);
    let edge = dist(take);
    let mut shell = take;
    while shell > 0 && (dist(shell - 1) - edge).abs() <= 1e-6 * edge {
        shell -= 1;
    }
    if size + shell >= 4 {
        shell
    } else {
        take
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tetra::lattice_tetrahedra;
    use crate::tetra::tests::block;

    /// A solid made of `tets` over lattice `points`, with ids = indices.
    struct Solid {
        tets: Vec<Tet>,
        inc: Rows,
        rest: Vec<Vec3>,
        id: Vec<u32>,
    }

    impl Solid {
        fn new(points: &[[i64; 3]], tets: Vec<Tet>) -> Self {
            let inc = Rows::incidence(points.len(), &tets);
            let rest = points
                .iter()
                .map(|p| Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32))
                .collect();
            Self {
                tets,
                inc,
                rest,
                id: (0..points.len() as u32).collect(),
            }
        }

        fn lattice(points: &[[i64; 3]]) -> Self {
            Self::new(points, lattice_tetrahedra(points))
        }

        fn grow(&self, depth: u32, min: u32, max: u32) -> Clusters {
            per_particle(
                &self.tets,
                &self.inc,
                &self.rest,
                &self.id,
                ClusterLimits { depth, min, max },
            )
        }
    }

    #[test]
    fn deeper_search_gives_larger_clusters_within_the_limits() {
        let solid = Solid::lattice(&block(8, 8, 8, [0, 0, 0]));
        let mut last = 0.0;
        for depth in 1..=4 {
            let c = solid.grow(depth, 1, 10_000);
            assert_eq!(c.len(), solid.rest.len());
            let mean = c.members.len() as f64 / c.len() as f64;
            assert!(
                mean > last,
                "depth {depth}: mean size {mean} not above {last}"
            );
            last = mean;
        }
        let c = solid.grow(4, 1, 40);
        assert!((0..c.len()).all(|k| c.of(k).len() <= 40));
        let c = solid.grow(1, 60, 100);
        assert!((0..c.len()).all(|k| (60..=100).contains(&c.of(k).len())));
        // Every cluster holds its centre first and each member once.
        for k in 0..c.len() {
            let mut m = c.of(k).to_vec();
            m.sort();
            m.dedup();
            assert_eq!(m.len(), c.of(k).len());
        }
    }

    #[test]
    fn two_solids_that_touch_but_are_not_connected_never_share_a_cluster() {
        // Two blocks side by side, one lattice step apart: as close as two
        // particles of one block, but no tet spans the gap.
        let (a, b) = (block(4, 4, 4, [0, 0, 0]), block(4, 4, 4, [4, 0, 0]));
        let split = a.len() as u32;
        let mut tets = lattice_tetrahedra(&a);
        tets.extend(lattice_tetrahedra(&b).iter().map(|t| t.map(|v| v + split)));
        let all: Vec<[i64; 3]> = a.iter().chain(&b).copied().collect();
        let c = Solid::new(&all, tets).grow(4, 200, 1000);
        for k in 0..c.len() {
            let m = c.of(k);
            let side = m[0] >= split;
            assert!(
                m.iter().all(|&v| (v >= split) == side),
                "cluster {k} spans both solids"
            );
            // min = 200 cannot be met: the cluster stops at the whole solid.
            assert_eq!(m.len(), 64);
        }
    }

    #[test]
    fn a_cut_layer_keeps_the_nearest_particles_deterministically() {
        let solid = Solid::lattice(&block(5, 5, 5, [0, 0, 0]));
        let a = solid.grow(3, 1, 20);
        assert_eq!(a, solid.grow(3, 1, 20));
        // Members are taken layer by layer, each layer nearest first and
        // in whole shells of equal distance: a cluster cut at 20 is a prefix
        // of the uncut one, ending at a shell boundary.
        let whole = solid.grow(3, 1, 10_000);
        for k in 0..a.len() {
            let (cut, full) = (a.of(k), whole.of(k));
            assert!(cut.len() <= 20 && cut.len() >= 4);
            assert_eq!(cut, &full[..cut.len()]);
            if cut.len() < full.len() {
                let d = |v: u32| {
                    (solid.rest[v as usize] - solid.rest[full[0] as usize]).length_squared()
                };
                let (last, next) = (d(cut[cut.len() - 1]), d(full[cut.len()]));
                assert!(last != next || cut.len() == 4, "cluster {k} splits a shell");
            }
        }
        // Within a layer, nearer comes first: the centre (2,2,2)'s first
        // layer starts with its 6 face neighbours at distance 1.
        let centre = (0..a.len()).find(|&k| a.of(k)[0] == 62).unwrap();
        let r = &solid.rest;
        assert!(a.of(centre)[1..7]
            .iter()
            .all(|&v| (r[v as usize] - r[62]).length_squared() == 1.0));
    }
}
