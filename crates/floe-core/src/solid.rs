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

use crate::clusters::{Grower, Seed};
use crate::neighbors::NeighborLists;
use crate::params::{ClusterKind, Material, Params};
use crate::particles::{permute_into, Particles, Phase};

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
use crate::rows::Rows;
use crate::tetra::{self, Tet, CONNECTION, QUALITY};
use glam::{DQuat, DVec3, Mat3, Vec3};

/// No cluster / no slot.
const NONE: u32 = u32::MAX;
/// Particles a frame's pose is fitted over, around the point of a join.
const POSE_PARTICLES: usize = 32;
/// Entries per particle reserved while a solid is built (`Solid::new`).
const RESERVED_CLUSTER_SIZE: u32 = 128;
/// The corners of a dissolved tet's slot.
const DEAD: Tet = [u32::MAX; 4];

/// A particle that froze inside a tet splits it into the tets that join
/// it to the faces; those that would hold less than this share of the
/// tet's volume are left out (`Solid::enclosing_split`).
const SPLIT_SHARE: f64 = 0.1;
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

/// The searches of [`Solid::split_off`].
#[derive(Clone, Debug, Default)]
struct SplitScratch {
    /// Per particle: the search that reached it ([`NONE`]: none).
    region: Vec<u32>,
    parent: Vec<u32>,
    visited: Vec<Vec<u32>>,
    stack: Vec<Vec<u32>>,
    closed: Vec<u32>,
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

/// True when `x` is strictly inside the tet `r` (either orientation).
fn inside(r: &[glam::DVec3; 4], x: glam::DVec3) -> bool {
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
fn overlaps(a: &[glam::DVec3; 4], b: &[glam::DVec3; 4]) -> bool {
    let centroid = |q: &[glam::DVec3; 4]| (q[0] + q[1] + q[2] + q[3]) * 0.25;
    inside(b, centroid(a))
        || inside(a, centroid(b))
        || a.iter().any(|&x| inside(b, x))
        || b.iter().any(|&x| inside(a, x))
}

/// Of the particles `candidates` (not empty), the one nearest to particle
/// `i` (the lowest index among equals).
fn nearest_to(p: &Input, i: usize, candidates: impl Iterator<Item = u32>) -> u32 {
    candidates
        .min_by(|&a, &b| {
            let (da, db) = (
                (p.x[a as usize] - p.x[i]).length_squared(),
                (p.x[b as usize] - p.x[i]).length_squared(),
            );
            da.total_cmp(&db).then(a.cmp(&b))
        })
        .expect("a candidate")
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
        // The lattice spacing (or a cloud's): the shortest edge of the first tet.
        s.spacing = s.tets.first().map_or(1.0, |t| {
            let q = t.map(|v| p.x[v as usize]);
            let mut e = f32::INFINITY;
            for a in 0..4 {
                for b in a + 1..4 {
                    e = e.min((q[a] - q[b]).length());
                }
            }
            e
        });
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
        s.reserve_entries(room);
        for i in 0..n as u32 {
            if s.seeds_at_particle(p, solids, i) {
                s.add_cluster(p, solids, Seed::Particle(i));
            }
        }
        for t in 0..s.tets.len() as u32 {
            if s.seeds_at_tet(p, solids, t) {
                s.add_cluster(p, solids, Seed::Tet(t));
            }
        }
        s.shrink_entries();
        s.refill_owners(n);
        // Free lists never need to grow while the solid changes.
        s.free_tets.reserve(s.tets.len());
        s.free_clusters.reserve(s.seed.len());
        for c in 0..s.seed.len() {
            s.rest_shape(p, c);
        }
        for i in 0..n {
            s.update_outward(i);
        }
        // One frame per connected piece: the blocks' references are their
        // sampled positions, each block in its own frame.
        s.frame = vec![NONE; n];
        s.frame_slot = vec![NONE; n];
        let mut parent = Vec::new();
        s.union(n, |_| true, &mut parent);
        let mut frame_of_root = vec![NONE; n];
        for i in 0..n {
            if s.incidence.of(i).is_empty() {
                continue;
            }
            let r = root(&mut parent, i as u32) as usize;
            if frame_of_root[r] == NONE {
                frame_of_root[r] = s.new_frame();
            }
            s.join_frame(i as u32, frame_of_root[r]);
        }
        s
    }

    /// Room for `more` member entries in every per-entry buffer, where the
    /// system grants the address space (where it does not, they grow).
    fn reserve_entries(&mut self, more: usize) {
        let _ = self.members.try_reserve(more);
        let _ = self.build_scanned.try_reserve(more);
    }

    /// Give back the per-entry buffers' room beyond a fifth of what they
    /// hold (clusters that outgrow their range move to the end).
    fn shrink_entries(&mut self) {
        let keep = self.members.len() + self.members.len() / 5;
        self.members.shrink_to(keep);
    }

    /// A new, empty frame.
    fn new_frame(&mut self) -> u32 {
        match self.free_frames.pop() {
            Some(f) => {
                self.frame_rotation[f as usize] = DQuat::IDENTITY;
                f
            }
            None => {
                self.frame_members.push(Vec::new());
                self.frame_rotation.push(DQuat::IDENTITY);
                (self.frame_members.len() - 1) as u32
            }
        }
    }

    /// Put particle `i` (in no frame) into frame `f`.
    fn join_frame(&mut self, i: u32, f: u32) {
        let list = &mut self.frame_members[f as usize];
        self.frame[i as usize] = f;
        self.frame_slot[i as usize] = list.len() as u32;
        list.push(i);
    }

    /// Take particle `i` out of its frame (freeing the frame when empty).
    fn leave_frame(&mut self, i: u32) {
        let f = self.frame[i as usize];
        if f == NONE {
            return;
        }
        let k = self.frame_slot[i as usize] as usize;
        let list = &mut self.frame_members[f as usize];
        list.swap_remove(k);
        if let Some(&moved) = list.get(k) {
            self.frame_slot[moved as usize] = k as u32;
        }
        if list.is_empty() {
            self.free_frames.push(f);
        }
        self.frame[i as usize] = NONE;
        self.frame_slot[i as usize] = NONE;
    }

    /// Re-express every particle of frame `from` in frame `to`, which the
    /// tet just made between `a` (of `to`) and `b` (of `from`) joins it to:
    /// through the current pose of `b`'s cluster to the world and back
    /// through that of `a`'s, so neither piece moves. Clusters holding one
    /// of them get their rest shape again (listed in `reframed`) and their
    /// warm-start rotation turned to match. Costs the size of `from`: the
    /// caller merges the smaller frame into the larger.
    fn merge_frames(
        &mut self,
        p: &Input,
        to: u32,
        from: u32,
        a: u32,
        b: u32,
        reframed: &mut Vec<u32>,
    ) {
        let (ca, cb) = (self.pose(p, a), self.pose(p, b));
        let (Some((c_to, c0_to, r_to)), Some((c_from, c0_from, r_from))) = (ca, cb) else {
            return;
        };
        // x⁰_to = c⁰_to + R_toᵀ (c_from + R_from (x⁰ − c⁰_from) − c_to)
        let turn = r_to.transpose() * r_from;
        let list = std::mem::take(&mut self.frame_members[from as usize]);
        for &j in &list {
            let x0 = self.reference[j as usize].as_dvec3();
            let world = c_from + r_from * (x0 - c0_from);
            self.reference[j as usize] = (c0_to + r_to.transpose() * (world - c_to)).as_vec3();
            reframed.extend(self.owners.of(j as usize).iter().map(|&o| o & SLOT));
        }
        dedup(reframed);
        // The rest offsets of a cluster wholly in `from` turn by `turn`:
        // its rotation (rest → current) turns back by as much.
        let back = glam::DQuat::from_mat3(&turn.transpose());
        for &c in reframed.iter() {
            let all_from = self
                .members_of(c as usize)
                .iter()
                .all(|&j| self.frame[j as usize] == from);
            if all_from {
                self.rotation[c as usize] = (self.rotation[c as usize] * back).normalize();
            }
        }
        for &j in &list {
            self.frame[j as usize] = NONE;
            self.join_frame(j, to);
        }
        let mut list = list;
        list.clear();
        self.frame_members[from as usize] = list;
        self.free_frames.push(from);
    }

    /// The current and rest centres and the rotation (rest → current) of
    /// the particles of `j`'s frame around `j`: up to [`POSE_PARTICLES`]
    /// of them, gathered through tets from `j` (so it works for particles
    /// joined moments ago, whose clusters are not grown yet). None when
    /// fewer than four are found.
    fn pose(&self, p: &Input, j: u32) -> Option<(glam::DVec3, glam::DVec3, glam::DMat3)> {
        let f = self.frame[j as usize];
        // On the stack: a freeze allocates nothing.
        let mut buf = [0u32; POSE_PARTICLES];
        buf[0] = j;
        let (mut len, mut k) = (1, 0);
        while k < len && len < POSE_PARTICLES {
            let v = buf[k] as usize;
            k += 1;
            for &t in self.incidence.of(v) {
                for u in self.tets[t as usize] {
                    if len < POSE_PARTICLES
                        && self.frame[u as usize] == f
                        && !buf[..len].contains(&u)
                    {
                        buf[len] = u;
                        len += 1;
                    }
                }
            }
        }
        let near = &buf[..len];
        if near.len() < 4 {
            return None;
        }
        let n = near.len() as f64;
        let cx = near
            .iter()
            .map(|&m| p.x[m as usize].as_dvec3())
            .sum::<glam::DVec3>()
            / n;
        let c0 = near
            .iter()
            .map(|&m| self.reference[m as usize].as_dvec3())
            .sum::<glam::DVec3>()
            / n;
        let mut a = Mat3::ZERO;
        for &m in near {
            let x = (p.x[m as usize].as_dvec3() - cx).as_vec3();
            let d = (self.reference[m as usize].as_dvec3() - c0).as_vec3();
            a += Mat3::from_cols(x * d.x, x * d.y, x * d.z);
        }
        let own = self.particle_cluster[j as usize];
        let mut q = if own != NONE {
            self.rotation[own as usize]
        } else {
            DQuat::IDENTITY
        };
        crate::shape_matching::extract_rotation(&a, &mut q, 50);
        Some((cx, c0, glam::DMat3::from_quat(q)))
    }

    /// True when particle `i` grows a cluster of its own: its material
    /// clusters per particle and it is in a tet.
    fn seeds_at_particle(&self, p: &Input, solids: &[Material], i: u32) -> bool {
        solids[p.material[i as usize] as usize].solid.cluster_kind == ClusterKind::Particle
            && !self.incidence.of(i as usize).is_empty()
    }

    /// True when tet `t` is live and grows a cluster of its own.
    fn seeds_at_tet(&self, p: &Input, solids: &[Material], t: u32) -> bool {
        let tet = self.tets[t as usize];
        tet != DEAD
            && solids[p.material[tet[0] as usize] as usize]
                .solid
                .cluster_kind
                == ClusterKind::Tet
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

    /// The member entries of cluster slot `c`.
    fn entries(&self, c: usize) -> std::ops::Range<usize> {
        let s = self.start[c] as usize;
        s..s + self.len[c] as usize
    }

    /// Grow the cluster of `seed` into a free slot and enter its members
    /// (rest shape not yet computed).
    fn add_cluster(&mut self, p: &Input, solids: &[Material], seed: Seed) {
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
    fn refill_owners(&mut self, particles: usize) {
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
    fn grow_cluster(&mut self, p: &Input, solids: &[Material], c: usize) {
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
    fn detach(&mut self, gone: &[u32], sc: &mut Scratch) {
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
    fn note_members(&mut self, c: usize, seen: &mut Vec<u32>, count0: &mut [u32]) {
        for e in self.entries(c) {
            let j = self.members[e] as usize;
            if count0[j] == NONE {
                count0[j] = self.owners.of(j).len() as u32 - 1;
                seen.push(j as u32);
            }
        }
    }

    /// Free cluster slot `c` (its members detached already).
    fn free_cluster(&mut self, c: usize) {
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
    fn rest_shape(&mut self, p: &Input, c: usize) {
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
    fn update_outward(&mut self, i: usize) {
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
    fn split_off(&mut self, sources: &[u32], sp: &mut SplitScratch) -> u32 {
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

    /// Rebuild the clusters around a change of the tets: `sc.touched` holds
    /// the corners of every tet added or dissolved, `sc.kill` the clusters
    /// whose seed tet dissolved, `sc.seeds` the seeds of new clusters.
    fn rebuild_around(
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

    /// Add the positively oriented tet `t` in a free slot; notes its corners
    /// in `touched`.
    /// Take tet `t` out of the solid: its corners are touched and a
    /// cluster seeded at it goes with it. The slot is not freed (the
    /// caller frees it, after any tets that replace it took theirs).
    fn dissolve_tet(&mut self, t: u32, sc: &mut Scratch) {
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

    /// The tet near particle `i` (among those of its solid neighbours)
    /// that holds `i`'s position strictly inside, with the tets it splits
    /// into at `i` (corner k replaced by `i`, which keeps the orientation)
    /// that hold at least [`SPLIT_SHARE`] of its volume: all four, unless
    /// `i` is near a face or an edge; the slivers are left out, as a void.
    /// (A split tet's share is the barycentric coordinate of `i`, and its
    /// quality at least that share times the holder's.)
    fn enclosing_split(
        &self,
        p: &Input,
        i: u32,
        near: impl Fn(u32) -> bool,
        neighbours: &NeighborLists,
        split: &mut Vec<Tet>,
    ) -> Option<u32> {
        let xi = p.x[i as usize].as_dvec3();
        let corners = |t: &Tet| t.map(|v| p.x[v as usize].as_dvec3());
        let t = neighbours
            .of(i as usize)
            .iter()
            .filter(|&&j| near(j))
            .flat_map(|&j| self.incidence.of(j as usize).iter().copied())
            .find(|&t| inside(&corners(&self.tets[t as usize]), xi))?;
        let tet = self.tets[t as usize];
        let xs = corners(&tet);
        split.clear();
        split.extend((0..4).map(|k| {
            let mut u = tet;
            u[k] = i;
            u
        }));
        let whole = tetra::orient(xs[0], xs[1], xs[2], xs[3]);
        split.retain(|u| {
            let q = corners(u);
            tetra::orient(q[0], q[1], q[2], q[3]) >= SPLIT_SHARE * whole
        });
        (!split.is_empty()).then_some(t)
    }

    fn add_tet(&mut self, t: Tet, touched: &mut Vec<u32>) -> u32 {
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

    /// True when no tet but `t` has the face `f`: the face is on the
    /// solid's surface.
    fn on_surface(&self, f: [u32; 3], t: u32) -> bool {
        !self.incidence.of(f[0] as usize).iter().any(|&u| {
            u != t && {
                let q = self.tets[u as usize];
                q.contains(&f[1]) && q.contains(&f[2])
            }
        })
    }

    /// Join the solid particles in `joining` (in no tet; frozen this step,
    /// or left without tets) to the solid, one after the other in the
    /// given order (docs/design.md §1.5). A particle near solid particles of any
    /// material (in tets, at most [`CONNECTION`] spacings away, among its
    /// `neighbours`) gets a tet on each surface face of theirs that it sees
    /// from outside, best quality first, each above [`QUALITY`] and not
    /// overlapping those taken before. Its reference position is its
    /// current one in the rest frame of its nearest partner's piece,
    /// `c⁰ + Rᵀ(x − c)` ([`Solid::pose`]), so that the grown solid's rest shape is its current
    /// shape. With no solid near but at least three other such particles
    /// near, they form a new solid together (Delaunay tets; reference =
    /// current positions). Then the clusters around the new tets are
    /// rebuilt as for a melt. References are taken at the positions
    /// clamped into [`Params::solid_region`] (where the contacts hold solid
    /// particles), so that a particle that froze closer to a wall than the
    /// contacts allow does not shove its rigid piece when they push it out.
    pub fn attach(
        &mut self,
        p: Input,
        params: &Params,
        joining: &[u32],
        neighbours: &NeighborLists,
    ) -> Change {
        let (solids, spacing) = (&params.materials[..], params.spacing());
        let (lo, hi) = params.solid_region();
        let allowed = |x: Vec3| x.clamp(lo, hi);
        let p = &p;
        let mut change = Change::default();
        if joining.is_empty() {
            return change;
        }
        self.cover(p.len());
        if self.spacing == 0.0 || self.tets.is_empty() {
            self.spacing = spacing;
        }
        let mut sc = std::mem::take(&mut self.scratch);
        sc.touched.clear();
        sc.kill.clear();
        sc.seeds.clear();
        sc.reframed.clear();
        self.grower.work = 0;
        let reach = CONNECTION * spacing;
        for &i in joining {
            let iu = i as usize;
            if !self.incidence.of(iu).is_empty() || p.phase[iu] != Phase::Solid {
                continue;
            }
            let xi = p.x[iu].as_dvec3();
            let mat = p.material[iu];
            let near = |j: u32| {
                let j = j as usize;
                p.phase[j] == Phase::Solid && (p.x[j] - p.x[iu]).length() <= reach
            };
            // A particle inside a tet of the solid (liquid that moved in
            // where a tet spans a gap, as a softening solid lets it) can
            // take no tet on a face: it splits the tet that holds it.
            if let Some(t) = self.enclosing_split(p, i, near, neighbours, &mut sc.taken) {
                let nearest = nearest_to(p, iu, self.tets[t as usize].into_iter());
                self.dissolve_tet(t, &mut sc);
                change.tets_dissolved += 1;
                self.reference[iu] = self.rest_position(p, nearest, allowed(p.x[iu]));
                self.leave_frame(i);
                let f = self.frame[nearest as usize];
                self.join_frame(i, f);
                for k in 0..sc.taken.len() {
                    let slot = self.add_tet(sc.taken[k], &mut sc.touched);
                    change.tets_added += 1;
                    if solids[mat as usize].solid.cluster_kind == ClusterKind::Tet {
                        sc.seeds.push(Seed::Tet(slot));
                    }
                }
                if solids[mat as usize].solid.cluster_kind == ClusterKind::Particle {
                    sc.seeds.push(Seed::Particle(i));
                }
                self.free_tets.push(t);
                continue;
            }
            // Surface faces of the nearby solid, seen from outside.
            sc.faces.clear();
            let mut solid_near = false;
            for &j in neighbours.of(iu) {
                if !near(j) || self.incidence.of(j as usize).is_empty() {
                    continue;
                }
                solid_near = true;
                for &t in self.incidence.of(j as usize) {
                    let tet = self.tets[t as usize];
                    for k in 0..4 {
                        if tet[k] == j {
                            continue;
                        }
                        // The face opposite corner k, ordered so that
                        // orient(face, corner k) > 0.
                        let f = match k {
                            0 => [tet[1], tet[3], tet[2]],
                            1 => [tet[0], tet[2], tet[3]],
                            2 => [tet[0], tet[3], tet[1]],
                            _ => [tet[0], tet[1], tet[2]],
                        };
                        let mut key = f;
                        key.sort_unstable();
                        if sc.faces.iter().any(|(k2, _, _)| *k2 == key) {
                            continue;
                        }
                        if !self.on_surface(f, t) {
                            continue;
                        }
                        let q = [f[0], f[2], f[1], i].map(|v| p.x[v as usize].as_dvec3());
                        let within = q[..3].iter().all(|c| (*c - xi).length() <= reach as f64);
                        let quality = tetra::quality(q);
                        if within && quality >= QUALITY as f64 {
                            sc.faces.push((key, [f[0], f[2], f[1], i], quality));
                        }
                    }
                }
            }
            sc.faces
                .sort_by(|a, b| b.2.total_cmp(&a.2).then(a.0.cmp(&b.0)));
            sc.taken.clear();
            for k in 0..sc.faces.len() {
                let t = sc.faces[k].1;
                let q = t.map(|v| p.x[v as usize].as_dvec3());
                let clear = sc.taken.iter().all(|u| {
                    let r = u.map(|v| p.x[v as usize].as_dvec3());
                    !overlaps(&q, &r)
                }) && self.clear_of_solid(p, &q, &t);
                if clear {
                    sc.taken.push(t);
                }
            }
            if !sc.taken.is_empty() {
                // The reference in the rest frame of the nearest partner's
                // cluster.
                let nearest =
                    nearest_to(p, iu, sc.taken.iter().flat_map(|t| t[..3].iter().copied()));
                let rest = self.rest_position(p, nearest, allowed(p.x[iu]));
                self.reference[iu] = rest;
                self.leave_frame(i);
                let f = self.frame[nearest as usize];
                self.join_frame(i, f);
                // A tet that bridges to another piece joins their frames,
                // the smaller re-expressed in the larger.
                for k in 0..sc.taken.len() {
                    for v in sc.taken[k] {
                        let (fi, fv) = (self.frame[iu], self.frame[v as usize]);
                        if fv == fi || fv == NONE {
                            continue;
                        }
                        let (ni, nv) = (
                            self.frame_members[fi as usize].len(),
                            self.frame_members[fv as usize].len(),
                        );
                        if nv >= ni {
                            self.merge_frames(p, fv, fi, v, nearest, &mut sc.reframed);
                        } else {
                            self.merge_frames(p, fi, fv, nearest, v, &mut sc.reframed);
                        }
                    }
                }
                for k in 0..sc.taken.len() {
                    let t = sc.taken[k];
                    let slot = self.add_tet(t, &mut sc.touched);
                    change.tets_added += 1;
                    if solids[mat as usize].solid.cluster_kind == ClusterKind::Tet {
                        sc.seeds.push(Seed::Tet(slot));
                    }
                }
                if solids[mat as usize].solid.cluster_kind == ClusterKind::Particle {
                    sc.seeds.push(Seed::Particle(i));
                }
            } else if !solid_near {
                // A new solid of the tetless solid particles around.
                sc.group.clear();
                sc.group.push(i);
                sc.group.extend(
                    neighbours
                        .of(iu)
                        .iter()
                        .copied()
                        .filter(|&j| near(j) && self.incidence.of(j as usize).is_empty()),
                );
                if sc.group.len() < 4 {
                    continue;
                }
                dedup(&mut sc.group);
                let points: Vec<Vec3> = sc.group.iter().map(|&j| p.x[j as usize]).collect();
                let tets = tetra::delaunay_tetrahedra(&points, reach, QUALITY);
                for t in tets {
                    let t = t.map(|k| sc.group[k as usize]);
                    let slot = self.add_tet(t, &mut sc.touched);
                    change.tets_added += 1;
                    if solids[mat as usize].solid.cluster_kind == ClusterKind::Tet {
                        sc.seeds.push(Seed::Tet(slot));
                    }
                }
                let f = self.new_frame();
                for k in 0..sc.group.len() {
                    let j = sc.group[k];
                    if !self.incidence.of(j as usize).is_empty() {
                        self.reference[j as usize] = allowed(p.x[j as usize]);
                        self.leave_frame(j);
                        self.join_frame(j, f);
                        if solids[mat as usize].solid.cluster_kind == ClusterKind::Particle {
                            sc.seeds.push(Seed::Particle(j));
                        }
                    }
                }
            }
        }
        if !sc.touched.is_empty() {
            self.rebuild_around(p, solids, &mut sc, &mut change);
        }
        change.work = self.grower.work;
        self.scratch = sc;
        change
    }

    /// Where the current position `x` lies in the rest frame of particle
    /// `j`'s piece, from its pose around `j`: `c⁰ + Rᵀ(x − c)`
    /// ([`Solid::pose`]).
    fn rest_position(&self, p: &Input, j: u32, x: Vec3) -> Vec3 {
        match self.pose(p, j) {
            Some((c, c0, r)) => (c0 + r.transpose() * (x.as_dvec3() - c)).as_vec3(),
            None => x,
        }
    }

    /// True when the centroid of the new tet `q` (corners `t`) is inside no
    /// tet around its first three corners.
    fn clear_of_solid(&self, p: &Input, q: &[glam::DVec3; 4], t: &Tet) -> bool {
        let centre = (q[0] + q[1] + q[2] + q[3]) * 0.25;
        t[..3].iter().all(|&v| {
            self.incidence.of(v as usize).iter().all(|&u| {
                let r = self.tets[u as usize].map(|w| p.x[w as usize].as_dvec3());
                !inside(&r, centre)
            })
        })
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

    /// Move the clusters' entries down over the room left between them, in
    /// the order they lie in (each moves down or stays), so that the entry
    /// buffers hold nothing else.
    fn pack_members(&mut self) {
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
    use crate::enthalpy::ThermalMaterial;
    use crate::particles::Phase;
    use crate::tetra::{lattice_tetrahedra, tests::block};

    pub(crate) fn ice() -> ThermalMaterial {
        Material::water().heat.state
    }

    /// Solid particles at the lattice points `points` (spacing 1 m).
    fn particles(points: &[[i64; 3]]) -> Particles {
        let mut p = Particles::default();
        for q in points {
            let x = Vec3::new(q[0] as f32, q[1] as f32, q[2] as f32);
            p.push(x, Vec3::ZERO, 1.0, 1.0, 0, &ice(), -5.0, Phase::Solid);
        }
        p
    }

    /// Parameters for the lattices of `particles`: spacing 1 m, the
    /// contacts' region holding the whole lattice.
    fn lattice_params(solids: &[Material]) -> Params {
        Params {
            particle_radius: 0.5,
            container_min: Vec3::splat(-100.0),
            container_max: Vec3::splat(100.0),
            materials: solids.to_vec(),
            ..Params::default()
        }
    }

    /// Neighbour lists of `p` within 2 m, for a lattice inside `[-3, 10]³`.
    fn lists_of(p: &Particles) -> crate::neighbors::NeighborLists {
        let mut grid = crate::neighbors::Grid::new(Vec3::splat(-3.0), Vec3::splat(10.0), 2.0);
        grid.rebuild(&p.x);
        let mut lists = crate::neighbors::NeighborLists::default();
        lists.build(&p.x, &grid, 2.0, true);
        lists
    }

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

    /// Everything a cluster is, by seed (a tet seed named by its sorted
    /// corners' ids), for comparing two solids over the same particles.
    /// Seed key, members, their cluster counts and the rest centre (bits)
    /// of one cluster.
    type Bits = (Vec<u32>, Vec<u32>, Vec<usize>, [u32; 3]);

    fn by_seed(s: &Solid, p: &Particles) -> Vec<Bits> {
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

    /// A solid particle that lies inside a tet (liquid that moved into the
    /// space a tet spans, then froze) takes no tet on a surface face: it
    /// splits the tet that holds it. At the tet's centroid into four,
    /// volume kept; near an edge, the slivers are left out.
    #[test]
    fn a_particle_frozen_inside_a_tet_splits_it() {
        let volume = |p: &Particles, s: &Solid| -> f64 {
            s.tets()
                .map(|t| {
                    let q = t.map(|v| p.x[v as usize].as_dvec3());
                    tetra::orient(q[0], q[1], q[2], q[3]).abs() / 6.0
                })
                .sum()
        };
        // Where in the first tet: its centroid, or near the middle of an
        // edge (a point that mixes in 5% of the centroid).
        for (near_edge, tets) in [(false, 4), (true, 2)] {
            let pts = block(3, 3, 3, [0, 0, 0]);
            let mut p = particles(&pts);
            let solids = [Material::water()];
            let params = lattice_params(&solids);
            let mut solid = Solid::new((&p).into(), lattice_tetrahedra(&pts), &solids);
            let before = volume(&p, &solid);
            let holder = *solid.tets().next().unwrap();
            let q = holder.map(|v| p.x[v as usize]);
            let centroid = (q[0] + q[1] + q[2] + q[3]) * 0.25;
            let x = if near_edge {
                (q[0] + q[1]) * 0.5 * 0.95 + centroid * 0.05
            } else {
                centroid
            };
            p.push(x, Vec3::ZERO, 1.0, 1.0, 0, &ice(), -5.0, Phase::Solid);
            let i = p.len() - 1;
            let change = solid.attach((&p).into(), &params, &[i as u32], &lists_of(&p));
            assert_eq!(change.tets_dissolved, 1);
            assert_eq!(solid.tets_of(i).len(), tets, "near an edge: {near_edge}");
            assert!(!solid.tets().any(|t| *t == holder), "the holder is gone");
            // Near the edge, the two slivers (1.25% of the holder each) go.
            let q = q.map(|x| x.as_dvec3());
            let lost =
                if near_edge { 0.025 } else { 0.0 } * tetra::orient(q[0], q[1], q[2], q[3]) / 6.0;
            let after = volume(&p, &solid);
            assert!(
                (after - (before - lost)).abs() < 1e-5 * before,
                "{after} against {before} − {lost}"
            );
            // The clusters are those a rebuild from scratch makes.
            let fresh = Solid::new((&p).into(), solid.tets().copied().collect(), &solids);
            assert_eq!(by_seed(&solid, &p), by_seed(&fresh, &p));
            assert_eq!(solid.frame[i], solid.frame[0]);
        }
    }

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
