//! The solid's structure (paper §2.2, §2.3; docs/design.md §1.2): tetrahedra over
//! the solid particles, the particle → tet incidence, and the shape-matching
//! clusters grown through them, with each cluster's rest shape.
//!
//! Everything here refers to particles by their current slot and is remapped
//! when the particles are reordered ([`Solid::remap`]). Rest shapes come from
//! the particles' reference positions ([`Solid::reference`], the solid's
//! own), never from their current positions, so rebuilding clusters never
//! bakes a deformation in (docs/design.md §1.3).
//!
//! Each member `j` of a cluster carries the weight `w_j = m_j / n_j`, `n_j`
//! the number of clusters it belongs to; the rest centre `c⁰ = Σ w x⁰ / Σ w`
//! uses the same weights. With these, averaging each particle's goal over
//! its clusters changes neither linear nor angular momentum
//! ([`crate::shape_matching`]).
//!
//! The structure changes locally (docs/design.md §1.5): [`Solid::remove`] takes
//! melted particles out (their tets dissolve, the clusters that used them
//! are grown again, a piece cut off gets a rest frame of its own), and
//! [`Solid::attach`] joins loose solid particles by new tets (their
//! references taken in the rest frame of the piece they join, two pieces
//! a bridge joins put in one frame). Neither costs more than the
//! neighbourhood of the change; DECISIONS.md, "The solid changes
//! locally" and "Rest frames".
//!
//! # Rooms
//! This file holds the [`Solid`] struct with the invariants of its fields,
//! its construction, its queries and [`Solid::remap`]; the rest is one idea
//! per file, each an `impl Solid` over the same fields:
//! - `mesh` — tet slots and the particle → tet incidence, connectivity;
//! - `clusters` — cluster slots, member entries, owner rows, rest shapes,
//!   and the rebuild of the clusters around a change of the tets (how one
//!   cluster grows is [`crate::clusters`]; the rows are [`crate::rows`]);
//! - `frames` — rest frames: which piece a particle's reference is in, and
//!   the pose of a piece around a particle;
//! - `melt` — [`Solid::remove`] and the split of a piece a melt cut off;
//! - `freeze` — [`Solid::attach`], in phases.
//!
//! # Invariants
//! - A live tet's four corners are particles of the solid, positively
//!   oriented; a free tet slot holds `DEAD` and is on the free list.
//! - Particle `i`'s incidence row lists exactly the live tets with `i` as a
//!   corner; its owner row lists exactly the clusters it is a member of
//!   (each once, flagged [`SCANNED`] when that cluster's growth read `i`'s
//!   tets).
//! - Every cluster's members, weights and rest shape are those a solid
//!   built from scratch from the same tets has (a test checks it after
//!   random melts and freezes).
//! - Every particle in a tet is in exactly one rest frame, and the frames
//!   are the connected pieces of the solid.

mod clusters;
mod frames;
mod freeze;
mod melt;
mod mesh;

pub(crate) use mesh::root;

use crate::clusters::{Grower, Seed};
use crate::params::Material;
use crate::particles::{permute_into, Particles, Phase};
use crate::rows::Rows;
use crate::tetra::Tet;
use glam::{DQuat, DVec3, Mat3, Vec3};
use melt::SplitScratch;
use mesh::DEAD;

/// What the solid reads of the particles: positions, masses, materials,
/// phases and ids. (It writes none of their fields: the reference
/// positions it builds rest shapes from are its own.)
#[derive(Clone, Copy, Debug)]
pub struct Input<'a> {
    pub x: &'a [Vec3],
    pub mass: &'a [f32],
    pub material: &'a [u16],
    pub phase: &'a [Phase],
    pub id: &'a [u32],
}

impl Input<'_> {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }
}

impl<'a> From<&'a Particles> for Input<'a> {
    fn from(p: &'a Particles) -> Self {
        Self {
            x: &p.x,
            mass: &p.mass,
            material: &p.material,
            phase: &p.phase,
            id: &p.id,
        }
    }
}

/// No cluster / no slot.
const NONE: u32 = u32::MAX;

/// In an owner row: the flag of a cluster whose growth read the particle's
/// tets; the other bits are the cluster slot ([`SLOT`]).
pub(crate) const SCANNED: u32 = 1 << 31;

/// In an owner row: the bits of the cluster slot.
pub(crate) const SLOT: u32 = !SCANNED;

/// Tets, clusters and rest shapes of every solid in the scene.
///
/// Tets and clusters live in slots that keep their number while others
/// come and go (free lists), so a cluster keeps its warm-start rotation and
/// plastic state while the solid changes around it. Cluster members live in
/// one buffer (the member entries), each cluster a range of it sized to
/// what it holds. Shape matching reads the per-cluster and per-entry
/// arrays directly (`pub(crate)`); everything else goes through methods.
/// Everything but the scratch (growth stamps, event lists) is state: a
/// checkpoint saves it as it is, slots, free lists and frames included.
#[derive(Clone, Debug, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Solid {
    /// Per tet slot: four particle slots, positively oriented ([`DEAD`]
    /// for a free slot).
    pub(crate) tets: Vec<Tet>,
    free_tets: Vec<u32>,
    live_tets: usize,
    /// Per particle: the tet slots that contain it.
    incidence: Rows,
    /// Per cluster slot: where it grew from (None: a free slot).
    seed: Vec<Option<Seed>>,
    /// Per cluster slot: its member entries `start..start + len`, with room
    /// for `cap`.
    pub(crate) start: Vec<u32>,
    pub(crate) len: Vec<u32>,
    cap: Vec<u32>,
    free_clusters: Vec<u32>,
    live_clusters: usize,
    /// The cluster slot of each particle's seed and each tet's ([`NONE`]).
    particle_cluster: Vec<u32>,
    tet_cluster: Vec<u32>,
    /// Per cluster: the rotation of the last shape match (warm start).
    pub(crate) rotation: Vec<DQuat>,
    /// Per cluster: its material (that of its first member).
    pub(crate) cluster_material: Vec<u16>,
    /// Per cluster: `A_qq⁻¹ = (Σ w d⁰ d⁰ᵀ)⁻¹` (identity when singular),
    /// for linear goals and plasticity.
    pub(crate) rest_moment_inv: Vec<Mat3>,
    /// Per cluster: plastic deformation of the rest shape (identity: none).
    pub(crate) plastic: Vec<Mat3>,
    /// Per cluster: its rest centre `c⁰ = Σ w x⁰ / Σ w` (m), from the
    /// reference positions and the weights `m_j / n_j`.
    pub(crate) rest_centre: Vec<Vec3>,
    /// Per member entry: the particle. A member's weight `m_j / n_j` and
    /// rest offset `x⁰_j − c⁰` follow from its particle and cluster, so an
    /// entry is these 4 bytes and its place in the owner rows.
    pub(crate) members: Vec<u32>,
    /// Entries inside clusters' ranges (the rest of `members` is room or
    /// left behind by clusters that moved).
    live_members: usize,
    /// Per particle: the cluster slots it is a member of, each with
    /// [`SCANNED`] set when that cluster's growth read the particle's tets
    /// ([`Grower::scanned`]), so a tet of it that dissolves or appears
    /// changes the cluster (a member of the last layer only was reached).
    owners: Rows,
    /// While the solid is built (the owner rows are filled at the end):
    /// per member entry, its [`SCANNED`] flag. Empty afterwards.
    #[cfg_attr(feature = "serde", serde(skip))]
    build_scanned: Vec<bool>,
    /// Per particle: its outward direction in the rest shape (unit, the
    /// mean of its offsets from the centres of its clusters; zero inside a
    /// solid), and the cluster whose rotation turns it into the current
    /// surface normal the contact stage uses.
    outward: Vec<Vec3>,
    outward_cluster: Vec<u32>,
    /// Per particle: the sum of its clusters' rest centres as they are
    /// stored, kept up to date by differences as clusters change (f64, so
    /// that it does not drift), from which `outward` follows without
    /// reading every cluster of the particle again.
    centre_sum: Vec<DVec3>,
    /// Per particle: its reference position (m), where it sits in the rest
    /// shape of its solid, taken when it joined the solid (meaningless for
    /// a particle outside the solid). Every cluster's rest shape is built
    /// from these, never from current positions (docs/design.md §1.3).
    reference: Vec<Vec3>,
    /// The lattice spacing (or a cloud's): the shortest edge of the first tet.
    spacing: f32,
    /// Rest frames. Each particle of the solid has its reference position
    /// in the frame of the piece it belongs to (`frame`, [`NONE`] outside
    /// the solid); `frame_members` lists each frame's particles and
    /// `frame_slot` a particle's place in that list.
    pub(crate) frame: Vec<u32>,
    frame_slot: Vec<u32>,
    pub(crate) frame_members: Vec<Vec<u32>>,
    free_frames: Vec<u32>,
    /// Per frame: the rotation from its rest frame to the world found by
    /// the last rigid fit of its piece (rigid materials,
    /// [`crate::shape_matching`]), the next fit's warm start.
    pub(crate) frame_rotation: Vec<DQuat>,
    #[cfg_attr(feature = "serde", serde(skip))]
    grower: Grower,
    /// The members of the cluster being grown.
    #[cfg_attr(feature = "serde", serde(skip))]
    grown: Vec<u32>,
    #[cfg_attr(feature = "serde", serde(skip))]
    scratch: Scratch,
}

/// Reused lists of one change of the solid.
#[derive(Clone, Debug, Default)]
struct Scratch {
    touched: Vec<u32>,
    kill: Vec<u32>,
    regrow: Vec<u32>,
    changed: Vec<u32>,
    reweigh: Vec<u32>,
    /// The clusters a change takes out of their members' rows.
    gone: Vec<u32>,
    u32s: Vec<u32>,
    vec3s: Vec<Vec3>,
    dvec3s: Vec<DVec3>,
    seeds: Vec<Seed>,
    /// Per particle: its cluster count before the change ([`NONE`]: not
    /// reached).
    count0: Vec<u32>,
    /// Clusters whose members' references moved to another frame.
    reframed: Vec<u32>,
    /// Freezing: candidate tets (face key, tet, quality), those taken, and
    /// a group forming a new solid.
    faces: Vec<([u32; 3], Tet, f64)>,
    taken: Vec<Tet>,
    group: Vec<u32>,
    split: SplitScratch,
    /// Generation stamps: per cluster slot and per particle, the last
    /// generation that listed it (sets without sorting).
    cluster_mark: Vec<u32>,
    particle_mark: Vec<u32>,
    generation: u32,
}

impl Scratch {
    /// A new generation for [`first_time`], the marks covering `clusters`
    /// slots and `particles` particles.
    fn next_generation(&mut self, clusters: usize, particles: usize) -> u32 {
        if self.generation == u32::MAX {
            self.cluster_mark.fill(0);
            self.particle_mark.fill(0);
            self.generation = 0;
        }
        self.generation += 1;
        if self.cluster_mark.len() < clusters {
            self.cluster_mark.resize(clusters, 0);
        }
        if self.particle_mark.len() < particles {
            self.particle_mark.resize(particles, 0);
        }
        self.generation
    }
}

/// True the first time `i` is marked in generation `g`.
#[inline]
fn first_time(marks: &mut [u32], g: u32, i: u32) -> bool {
    let m = &mut marks[i as usize];
    let first = *m != g;
    *m = g;
    first
}

/// What one change of the solid touched, for the stats and the tests.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Change {
    pub tets_dissolved: u32,
    pub tets_added: u32,
    pub clusters_removed: u32,
    pub clusters_added: u32,
    pub clusters_regrown: u32,
    /// Clusters whose weights and rest shape were recomputed (the regrown
    /// ones and those sharing a member whose cluster count changed).
    pub clusters_reweighed: u32,
    /// Pieces a melt cut off the solid they were part of.
    pub pieces_split: u32,
    /// Elements of the solid's arrays read or written (tet corners and
    /// incidence entries visited, member entries and owner rows read or
    /// written, particles the split search visited): what the cost of the
    /// change is made of, counted. For `attach`, the rebuild around the new
    /// tets only, not the search for faces.
    pub work: u64,
}

impl Change {
    /// Add `other`'s counts to these.
    pub fn absorb(&mut self, other: Change) {
        self.tets_dissolved += other.tets_dissolved;
        self.tets_added += other.tets_added;
        self.clusters_removed += other.clusters_removed;
        self.clusters_added += other.clusters_added;
        self.clusters_regrown += other.clusters_regrown;
        self.clusters_reweighed += other.clusters_reweighed;
        self.pieces_split += other.pieces_split;
        self.work += other.work;
    }
}

/// Sort and remove repeats.
fn dedup(v: &mut Vec<u32>) {
    v.sort_unstable();
    v.dedup();
}

impl Solid {
    /// The solid of `tets` over `p`, with clusters grown by each material's
    /// rules (`solids` indexed by material).
    pub fn new(p: Input, tets: Vec<Tet>, solids: &[Material]) -> Self {
        let p = &p;
        let n = p.len();
        let mut s = Self {
            reference: p.x.to_vec(),
            incidence: Rows::incidence(n, &tets),
            live_tets: tets.len(),
            tet_cluster: vec![NONE; tets.len()],
            tets,
            particle_cluster: vec![NONE; n],
            outward: vec![Vec3::ZERO; n],
            outward_cluster: vec![NONE; n],
            centre_sum: vec![DVec3::ZERO; n],
            ..Default::default()
        };
        s.spacing = s.first_edge(p);
        s.grow_every_cluster(p, solids);
        // Free lists never need to grow while the solid changes.
        s.free_tets.reserve(s.tets.len());
        s.free_clusters.reserve(s.seed.len());
        s.shape_every_cluster(p);
        s.frame_every_piece(n);
        s
    }

    /// True when this solid can belong to `n` particles: its per-particle
    /// rows cover them (or it was never made) and every tet corner and
    /// cluster member is one of them. A check of a solid read back from a
    /// checkpoint, O(size).
    pub fn fits(&self, n: usize) -> bool {
        let rows = self.incidence.len();
        let per_particle = [
            self.owners.len(),
            self.particle_cluster.len(),
            self.outward.len(),
            self.outward_cluster.len(),
            self.centre_sum.len(),
            self.frame.len(),
            self.frame_slot.len(),
        ];
        let slots = self.seed.len();
        let per_cluster = [
            self.start.len(),
            self.len.len(),
            self.cap.len(),
            self.rotation.len(),
            self.cluster_material.len(),
            self.rest_moment_inv.len(),
            self.plastic.len(),
            self.rest_centre.len(),
        ];
        let entries = self.members.len();
        (rows == 0 || rows == n)
            && per_particle.iter().all(|&l| l == rows)
            && per_cluster.iter().all(|&l| l == slots)
            && (0..self.owners.len()).all(|i| {
                self.owners
                    .of(i)
                    .iter()
                    .all(|&o| ((o & SLOT) as usize) < slots)
            })
            && self.tet_cluster.len() == self.tets.len()
            && self
                .tets
                .iter()
                .all(|t| *t == DEAD || t.iter().all(|&v| (v as usize) < rows))
            && (0..slots).all(|c| {
                self.len[c] <= self.cap[c]
                    && self.start[c] as u64 + self.cap[c] as u64 <= entries as u64
            })
            && self.members.iter().all(|&j| (j as usize) < rows.max(1))
    }

    /// True when there is no tet.
    pub fn is_empty(&self) -> bool {
        self.live_tets == 0
    }

    /// Number of tets.
    pub fn tet_count(&self) -> usize {
        self.live_tets
    }

    /// Number of clusters.
    pub fn cluster_count(&self) -> usize {
        self.live_clusters
    }

    /// The live tets.
    pub fn tets(&self) -> impl Iterator<Item = &Tet> + '_ {
        self.tets.iter().filter(|t| **t != DEAD)
    }

    /// The reference positions (m) per particle slot: where each solid
    /// particle sits in the rest shape of its piece.
    pub fn reference(&self) -> &[Vec3] {
        &self.reference
    }

    /// The tet slots that contain particle `i`.
    pub fn tets_of(&self, i: usize) -> &[u32] {
        if i >= self.incidence.len() {
            return &[];
        }
        self.incidence.of(i)
    }

    /// Every cluster, with its seed and its members (particle slots).
    #[cfg_attr(not(feature = "bench"), allow(dead_code))]
    pub fn clusters(&self) -> impl Iterator<Item = (Seed, &[u32])> + '_ {
        (0..self.seed.len()).filter_map(|c| self.seed[c].map(|s| (s, self.members_of(c))))
    }

    /// The members of cluster slot `c`.
    pub(crate) fn members_of(&self, c: usize) -> &[u32] {
        let s = self.start[c] as usize;
        &self.members[s..s + self.len[c] as usize]
    }

    /// Rows and per-particle state for `n` particles (a solid made before
    /// any particle was solid has none).
    fn cover(&mut self, n: usize) {
        self.incidence.grow_to(n);
        self.owners.grow_to(n);
        self.particle_cluster.resize(n, NONE);
        self.outward.resize(n, Vec3::ZERO);
        self.outward_cluster.resize(n, NONE);
        self.centre_sum.resize(n, DVec3::ZERO);
        self.frame.resize(n, NONE);
        self.frame_slot.resize(n, NONE);
        self.reference.resize(n, Vec3::ZERO);
    }

    /// Make this solid equal to `o` in everything that outlives a step
    /// (tets, clusters, rest frames, warm starts; not the scratch of its
    /// changes), reusing this one's memory: a copy of equal size
    /// allocates nothing. A step that may be taken again saves the solid
    /// this way before stage 4 changes it (`Simulation::step`).
    pub fn copy_from(&mut self, o: &Solid) {
        // Every field named in the pattern, so that a new one cannot be
        // forgotten here; each is copied into the memory it has.
        macro_rules! copy {
            ($($field:ident),*) => {
                let Solid { $($field,)* grower: _, grown: _, scratch: _ } = o;
                $(self.$field.clone_from($field);)*
            };
        }
        copy!(
            tets,
            free_tets,
            live_tets,
            incidence,
            seed,
            start,
            len,
            cap,
            free_clusters,
            live_clusters,
            particle_cluster,
            tet_cluster,
            rotation,
            cluster_material,
            rest_moment_inv,
            plastic,
            rest_centre,
            members,
            live_members,
            owners,
            build_scanned,
            outward,
            outward_cluster,
            centre_sum,
            reference,
            spacing,
            frame,
            frame_slot,
            frame_members,
            free_frames,
            frame_rotation
        );
    }

    /// Each particle's piece of the solid (the frame it belongs to) into
    /// `out`, −1 for a particle in no tet. Labels are small integers,
    /// stable while the piece exists (a freed one is reused).
    pub fn piece_labels(&self, particles: usize, out: &mut Vec<i32>) {
        out.clear();
        out.extend((0..particles).map(|i| match self.frame.get(i) {
            Some(&f) if f != NONE && !self.tets_of(i).is_empty() => f as i32,
            _ => -1,
        }));
    }

    /// The current outward surface direction of particle `i` (zero inside).
    pub fn surface_normal(&self, i: usize) -> Vec3 {
        let n = self.outward[i];
        if n == Vec3::ZERO {
            return n;
        }
        let q = self.rotation[self.outward_cluster[i] as usize].as_quat();
        q * n
    }

    /// Particle `i`'s owner row: the cluster slots it is a member of
    /// (`o & SLOT`), flagged [`SCANNED`] (empty when it is in no cluster).
    #[inline]
    pub(crate) fn owners(&self, i: usize) -> &[u32] {
        if i >= self.owners.len() {
            return &[];
        }
        self.owners.of(i)
    }

    /// True when particles `i` and `j` are corners of one tet.
    pub fn share_tet(&self, i: usize, j: u32) -> bool {
        self.tets_of(i)
            .iter()
            .any(|&t| self.tets[t as usize].contains(&j))
    }

    /// After the particles were permuted (slot `k` now holds the particle
    /// that was in slot `order[k]`), point every reference to its new slot.
    /// The rows and the member entries are packed here when they hold much
    /// waste (a reorder costs a pass over everything anyway).
    pub fn remap(&mut self, order: &[u32]) {
        if self.incidence.is_empty() {
            return;
        }
        let mut new_slot = std::mem::take(&mut self.scratch.u32s);
        new_slot.clear();
        new_slot.resize(order.len(), 0);
        for (k, &old) in order.iter().enumerate() {
            new_slot[old as usize] = k as u32;
        }
        for t in &mut self.tets {
            if *t != DEAD {
                *t = t.map(|v| new_slot[v as usize]);
            }
        }
        for j in &mut self.members {
            *j = new_slot[*j as usize];
        }
        for s in self.seed.iter_mut().flatten() {
            if let Seed::Particle(i) = s {
                *i = new_slot[*i as usize];
            }
        }
        for list in &mut self.frame_members {
            for j in list.iter_mut() {
                *j = new_slot[*j as usize];
            }
        }
        let mut scratch = std::mem::take(&mut self.grown);
        permute_into(&mut self.particle_cluster, order, &mut scratch);
        permute_into(&mut self.outward_cluster, order, &mut scratch);
        permute_into(&mut self.frame, order, &mut scratch);
        permute_into(&mut self.frame_slot, order, &mut scratch);
        // The rows hold tet and cluster slots, which stay: only the rows'
        // ranges follow their particles.
        for rows in [&mut self.incidence, &mut self.owners] {
            rows.permute_keys(order, &mut scratch);
            rows.pack_if_wasteful(&mut scratch);
        }
        self.grown = scratch;
        permute_into(&mut self.outward, order, &mut self.scratch.vec3s);
        permute_into(&mut self.reference, order, &mut self.scratch.vec3s);
        permute_into(&mut self.centre_sum, order, &mut self.scratch.dvec3s);
        if self.members.len() > self.live_members {
            self.pack_members();
        }
        self.scratch.u32s = new_slot;
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::enthalpy::ThermalMaterial;
    use crate::params::{ClusterKind, Params};
    use crate::particles::Phase;
    use crate::tetra::{lattice_tetrahedra, tests::block};

    pub(crate) fn ice() -> ThermalMaterial {
        Material::water().heat.state
    }

    /// Solid particles at the lattice points `points` (spacing 1 m).
    pub(super) fn particles(points: &[[i64; 3]]) -> Particles {
        let mut p = Particles::default();
        for q in points {
            let x = Vec3::new(q[0] as f32, q[1] as f32, q[2] as f32);
            p.push(x, Vec3::ZERO, 1.0, 1.0, 0, &ice(), -5.0, Phase::Solid);
        }
        p
    }

    /// Parameters for the lattices of `particles`: spacing 1 m, the
    /// contacts' region holding the whole lattice.
    pub(super) fn lattice_params(solids: &[Material]) -> Params {
        Params {
            particle_radius: 0.5,
            container_min: Vec3::splat(-100.0),
            container_max: Vec3::splat(100.0),
            materials: solids.to_vec(),
            ..Params::default()
        }
    }

    /// Neighbour lists of `p` within 2 m, for a lattice inside `[-3, 10]³`.
    pub(super) fn lists_of(p: &Particles) -> crate::neighbors::NeighborLists {
        let mut grid = crate::neighbors::Grid::new(Vec3::splat(-3.0), Vec3::splat(10.0), 2.0);
        grid.rebuild(&p.x);
        let mut lists = crate::neighbors::NeighborLists::default();
        lists.build(&p.x, &grid, 2.0, true);
        lists
    }

    /// Everything a cluster is, by seed (a tet seed named by its sorted
    /// corners' ids), for comparing two solids over the same particles.
    /// Seed key, members, their cluster counts and the rest centre (bits)
    /// of one cluster.
    pub(super) type Bits = (Vec<u32>, Vec<u32>, Vec<usize>, [u32; 3]);

    pub(super) fn by_seed(s: &Solid, p: &Particles) -> Vec<Bits> {
        let mut v = Vec::new();
        for c in 0..s.seed.len() {
            let Some(seed) = s.seed[c] else { continue };
            let key = match seed {
                Seed::Particle(i) => vec![p.id[i as usize]],
                Seed::Tet(t) => {
                    let mut k = s.tets[t as usize].map(|v| p.id[v as usize]).to_vec();
                    k.sort();
                    k
                }
            };
            let r = s.entries(c);
            let members = s.members[r.clone()]
                .iter()
                .map(|&j| p.id[j as usize])
                .collect();
            let counts = s.members[r]
                .iter()
                .map(|&j| s.owners(j as usize).len())
                .collect();
            let centre = s.rest_centre[c].to_array().map(f32::to_bits);
            v.push((key, members, counts, centre));
        }
        v.sort();
        v
    }

    /// A random sequence of melt and freeze events on a solid, applied
    /// batch by batch, leaves the tets, clusters, weights and rest shapes
    /// that a solid built from scratch from its tets has; no tet or cluster
    /// holds a melted particle; surviving clusters keep their state.
    #[test]
    fn local_melting_and_freezing_equal_a_rebuild_from_scratch() {
        for (kind, depth, min, max) in [
            (ClusterKind::Particle, 1, 1, 64),
            (ClusterKind::Particle, 3, 20, 60),
            (ClusterKind::Tet, 1, 10, 40),
        ] {
            let pts = block(7, 6, 5, [0, 0, 0]);
            let mut p = particles(&pts);
            let mut material = Material::water();
            material.solid.cluster_kind = kind;
            material.solid.clusters = crate::clusters::ClusterLimits { depth, min, max };
            let solids = [material];
            let params = lattice_params(&solids);
            let mut solid = Solid::new((&p).into(), lattice_tetrahedra(&pts), &solids);
            let mut melted = vec![false; p.len()];
            let (mut froze, mut split) = (0, 0);
            let mut state = 12345u64;
            let mut rand = |n: usize| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((state >> 33) as usize) % n
            };
            for batch in 0..25 {
                // Mark every live cluster's plastic state with its seed, to
                // see that survivors keep theirs.
                let mark = |s: &Solid, p: &Particles, c: usize| {
                    let k = match s.seed[c].unwrap() {
                        Seed::Particle(i) => p.id[i as usize] as f64,
                        Seed::Tet(t) => 1000.0 + t as f64,
                    };
                    Mat3::from_diagonal(Vec3::splat(1.0 + 1e-4 * k as f32))
                };
                for c in 0..solid.seed.len() {
                    if solid.seed[c].is_some() {
                        solid.plastic[c] = mark(&solid, &p, c);
                    }
                }
                if batch % 8 == 7 {
                    // A reorder in between: a rotation of the slots.
                    let order: Vec<u32> = (0..p.len() as u32)
                        .map(|k| (k + 17) % p.len() as u32)
                        .collect();
                    p.permute(&order, &mut Default::default());
                    solid.remap(&order);
                    melted = order.iter().map(|&o| melted[o as usize]).collect();
                }
                let mut events: Vec<u32> =
                    (0..1 + batch % 3).map(|_| rand(p.len()) as u32).collect();
                if batch == 12 {
                    // Melt through: the plane x = 3 cuts the block in two.
                    events = (0..p.len() as u32)
                        .filter(|&i| solid.reference()[i as usize].x == 3.0)
                        .collect();
                }
                for &i in &events {
                    melted[i as usize] = true;
                    p.phase[i as usize] = Phase::Liquid;
                }
                split += solid.remove((&p).into(), &solids, &events).pieces_split;
                if batch % 3 == 2 {
                    // Some of the melted freeze again and join.
                    for (gone, phase) in melted.iter_mut().zip(p.phase.iter_mut()) {
                        if *gone && rand(2) == 0 {
                            *gone = false;
                            *phase = Phase::Solid;
                        }
                    }
                    let joining: Vec<u32> = (0..p.len() as u32)
                        .filter(|&i| !melted[i as usize] && solid.tets_of(i as usize).is_empty())
                        .collect();
                    let lists = lists_of(&p);
                    let change = solid.attach((&p).into(), &params, &joining, &lists);
                    froze += change.tets_added;
                }
                for c in 0..solid.seed.len() {
                    if solid.seed[c].is_some() && solid.plastic[c] != Mat3::IDENTITY {
                        assert_eq!(
                            solid.plastic[c],
                            mark(&solid, &p, c),
                            "a cluster changed seed"
                        );
                    }
                }
                // The frames are the connected pieces.
                let mut parent = Vec::new();
                solid.union(p.len(), |_| true, &mut parent);
                let in_tets: Vec<usize> = (0..p.len())
                    .filter(|&i| !solid.tets_of(i).is_empty())
                    .collect();
                let mut frame_of_root = std::collections::HashMap::new();
                let mut root_of_frame = std::collections::HashMap::new();
                for &i in &in_tets {
                    let (r, f) = (root(&mut parent, i as u32), solid.frame[i]);
                    assert_ne!(f, NONE);
                    assert_eq!(
                        *frame_of_root.entry(r).or_insert(f),
                        f,
                        "a piece in two frames"
                    );
                    assert_eq!(
                        *root_of_frame.entry(f).or_insert(r),
                        r,
                        "two pieces in one frame"
                    );
                }
                let live: Vec<Tet> = solid.tets().copied().collect();
                assert!(live.iter().flatten().all(|&v| !melted[v as usize]));
                let fresh = Solid::new((&p).into(), live, &solids);
                assert_eq!(solid.cluster_count(), fresh.cluster_count());
                assert_eq!(
                    by_seed(&solid, &p),
                    by_seed(&fresh, &p),
                    "{kind:?} batch {batch}"
                );
                for (i, &gone) in melted.iter().enumerate() {
                    assert_eq!(solid.owners(i).len(), fresh.owners(i).len());
                    for &o in solid.owners(i) {
                        assert!(solid.members_of((o & SLOT) as usize).contains(&(i as u32)));
                    }
                    assert!(!gone || solid.owners(i).is_empty());
                    let (a, b) = (solid.outward[i], fresh.outward[i]);
                    assert!((a - b).length() < 1e-5, "outward of {i}: {a} against {b}");
                }
            }
            assert!(solid.cluster_count() > 0, "the test melted everything");
            assert!(froze > 20, "{kind:?}: only {froze} tets made by freezing");
            assert!(split > 0, "{kind:?}: no melt cut a piece off");
        }
    }
}
