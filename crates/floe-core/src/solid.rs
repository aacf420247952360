//! The solid's structure (paper §2.2, §2.3; DESIGN.md §1.2): tetrahedra over
//! the solid particles, the particle → tet incidence, and the shape-matching
//! clusters grown through them, with each cluster's rest shape.
//!
//! Everything here refers to particles by their current slot and is remapped
//! when the particles are reordered ([`Solid::remap`]). Rest shapes come from
//! the particles' reference positions (`Particles::reference`), never from
//! their current positions, so rebuilding clusters never bakes a deformation
//! in (DESIGN.md §1.3).
//!
//! Each member `j` of a cluster carries the weight `w_j = m_j / n_j`, `n_j`
//! the number of clusters it belongs to; the rest centre `c⁰ = Σ w x⁰ / Σ w`
//! uses the same weights. With these, averaging each particle's goal over
//! its clusters changes neither linear nor angular momentum
//! ([`crate::shape_matching`]).

use crate::clusters::{self, Clusters, Seed};
use crate::params::{ClusterKind, SolidMaterial};
use crate::particles::{permute_into, Particles};
use crate::tetra::{group_by_key, Incidence, Tet};
use glam::{DQuat, Mat3, Vec3};

/// Tets, clusters and rest shapes of every solid in the scene.
#[derive(Clone, Debug, Default)]
pub struct Solid {
    /// Tetrahedra, four particle slots each, positively oriented.
    pub tets: Vec<Tet>,
    /// The tets around each particle.
    pub incidence: Incidence,
    /// Cluster members (particle slots).
    pub clusters: Clusters,
    /// Per member: rest offset `x⁰_j − c⁰` (m) in its cluster.
    pub rest_offset: Vec<Vec3>,
    /// Per member: weight `m_j / n_j` (kg).
    pub weight: Vec<f32>,
    /// Per member: its cluster.
    pub member_cluster: Vec<u32>,
    /// Per cluster: `Σ w` (kg).
    pub total_weight: Vec<f32>,
    /// Per cluster: the rotation of the last shape match (warm start).
    pub rotation: Vec<DQuat>,
    /// Per cluster: its material (that of its first member).
    pub cluster_material: Vec<u16>,
    /// Per cluster: `A_qq⁻¹ = (Σ w d⁰ d⁰ᵀ)⁻¹` (identity when singular),
    /// for linear goals and plasticity.
    pub rest_moment_inv: Vec<Mat3>,
    /// Per cluster: plastic deformation of the rest shape (identity: none).
    pub plastic: Vec<Mat3>,
    /// Per particle: its outward direction in the rest shape (unit, the
    /// mean of its offsets from the centres of its clusters; zero inside a
    /// solid), and one of its clusters: rotated by that cluster's rotation
    /// it is the surface normal the contact stage uses.
    pub outward: Vec<Vec3>,
    pub outward_cluster: Vec<u32>,
    /// Per particle, compressed rows of the member entries that are it:
    /// `owner_entries[owner_offsets[i]..owner_offsets[i + 1]]`.
    pub owner_offsets: Vec<u32>,
    pub owner_entries: Vec<u32>,
    scratch: Vec<u32>,
    scratch_u32: Vec<u32>,
    scratch_vec3: Vec<Vec3>,
}

impl Solid {
    /// The solid of `tets` over `p`, with clusters grown by each material's
    /// rules (`solids` indexed by material).
    pub fn new(p: &Particles, tets: Vec<Tet>, solids: &[SolidMaterial]) -> Self {
        let mut s = Self {
            incidence: Incidence::new(p.len(), &tets),
            tets,
            ..Default::default()
        };
        s.rebuild_clusters(p, solids);
        s
    }

    /// True when there is no tet.
    pub fn is_empty(&self) -> bool {
        self.tets.is_empty()
    }

    /// Grow every cluster again from the tets and the reference positions.
    pub fn rebuild_clusters(&mut self, p: &Particles, solids: &[SolidMaterial]) {
        let material = |i: u32| &solids[p.material[i as usize] as usize];
        let mut seeds = Vec::new();
        for i in 0..p.len() as u32 {
            let m = material(i);
            if m.cluster_kind == ClusterKind::Particle && !self.incidence.of(i as usize).is_empty()
            {
                seeds.push((Seed::Particle(i), m.clusters));
            }
        }
        for (t, tet) in self.tets.iter().enumerate() {
            let m = material(tet[0]);
            if m.cluster_kind == ClusterKind::Tet {
                seeds.push((Seed::Tet(t as u32), m.clusters));
            }
        }
        self.clusters = clusters::grow(&self.tets, &self.incidence, &p.reference, &p.id, &seeds);
        self.rebuild_rest_shapes(p);
    }

    /// Member weights, rest offsets and owner rows from the clusters.
    fn rebuild_rest_shapes(&mut self, p: &Particles) {
        let c = &self.clusters;
        let mut count = vec![0u32; p.len()];
        for &j in &c.members {
            count[j as usize] += 1;
        }
        self.weight = c
            .members
            .iter()
            .map(|&j| p.mass[j as usize] / count[j as usize] as f32)
            .collect();
        self.rest_offset = vec![Vec3::ZERO; c.members.len()];
        self.member_cluster = vec![0; c.members.len()];
        self.total_weight = vec![0.0; c.len()];
        self.rotation = vec![DQuat::IDENTITY; c.len()];
        self.plastic = vec![Mat3::IDENTITY; c.len()];
        self.rest_moment_inv = vec![Mat3::IDENTITY; c.len()];
        self.cluster_material = (0..c.len())
            .map(|k| p.material[c.members[c.offsets[k] as usize] as usize])
            .collect();
        for k in 0..c.len() {
            let r = c.offsets[k] as usize..c.offsets[k + 1] as usize;
            // The rest centre relative to the first member keeps f32 sums small.
            let origin = p.reference[c.members[r.start] as usize];
            let (mut sw, mut sx) = (0.0f32, Vec3::ZERO);
            for e in r.clone() {
                sw += self.weight[e];
                sx += (p.reference[c.members[e] as usize] - origin) * self.weight[e];
            }
            let centre = sx / sw;
            let mut aqq = Mat3::ZERO;
            for e in r {
                let d = p.reference[c.members[e] as usize] - origin - centre;
                self.rest_offset[e] = d;
                self.member_cluster[e] = k as u32;
                let wd = d * self.weight[e];
                aqq += Mat3::from_cols(wd * d.x, wd * d.y, wd * d.z);
            }
            if aqq.determinant().abs()
                > 1e-12
                    * aqq
                        .to_cols_array()
                        .iter()
                        .map(|v| v.abs())
                        .fold(0.0, f32::max)
                        .powi(3)
            {
                self.rest_moment_inv[k] = aqq.inverse();
            }
            self.total_weight[k] = sw;
        }
        self.rebuild_owners(p.len());
        // The lattice spacing (or a cloud's): the shortest edge of the first tet.
        let spacing = self.tets.first().map_or(1.0, |t| {
            let q = t.map(|v| p.reference[v as usize]);
            let mut e = f32::INFINITY;
            for a in 0..4 {
                for b in a + 1..4 {
                    e = e.min((q[a] - q[b]).length());
                }
            }
            e
        });
        self.outward = vec![Vec3::ZERO; p.len()];
        self.outward_cluster = vec![0; p.len()];
        for i in 0..p.len() {
            let owners = self.owners(i);
            let Some(&first) = owners.first() else {
                continue;
            };
            // The mean offset from the centres of the clusters it is in:
            // about zero inside a solid, outward at its surface.
            let mean = owners
                .iter()
                .map(|&e| self.rest_offset[e as usize])
                .sum::<Vec3>()
                / owners.len() as f32;
            if mean.length() > 0.25 * spacing {
                self.outward[i] = mean.normalize();
            }
            self.outward_cluster[i] = self.member_cluster[first as usize];
        }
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

    fn rebuild_owners(&mut self, particles: usize) {
        let pairs = self
            .clusters
            .members
            .iter()
            .enumerate()
            .map(|(e, &j)| (j, e as u32));
        group_by_key(
            particles,
            pairs,
            &mut self.owner_offsets,
            &mut self.owner_entries,
            &mut self.scratch,
        );
    }

    /// The member entries that are particle `i` (empty when it is in no cluster).
    pub fn owners(&self, i: usize) -> &[u32] {
        if self.owner_offsets.is_empty() {
            return &[];
        }
        &self.owner_entries[self.owner_offsets[i] as usize..self.owner_offsets[i + 1] as usize]
    }

    /// True when particles `i` and `j` are corners of one tet.
    pub fn share_tet(&self, i: usize, j: u32) -> bool {
        self.incidence
            .of(i)
            .iter()
            .any(|&t| self.tets[t as usize].contains(&j))
    }

    /// After the particles were permuted (slot `k` now holds the particle
    /// that was in slot `order[k]`), point every reference to its new slot.
    pub fn remap(&mut self, order: &[u32]) {
        if self.is_empty() {
            return;
        }
        // Every buffer is reused: a reorder allocates nothing once warm.
        let mut new_slot = std::mem::take(&mut self.scratch);
        new_slot.clear();
        new_slot.resize(order.len(), 0);
        for (k, &old) in order.iter().enumerate() {
            new_slot[old as usize] = k as u32;
        }
        for t in &mut self.tets {
            *t = t.map(|v| new_slot[v as usize]);
        }
        for j in &mut self.clusters.members {
            *j = new_slot[*j as usize];
        }
        self.scratch = new_slot;
        self.incidence
            .rebuild(order.len(), &self.tets, &mut self.scratch);
        self.rebuild_owners(order.len());
        permute_into(&mut self.outward, order, &mut self.scratch_vec3);
        permute_into(&mut self.outward_cluster, order, &mut self.scratch_u32);
    }

    /// Mean particles per cluster (0 without clusters).
    pub fn mean_cluster_size(&self) -> f64 {
        if self.clusters.is_empty() {
            0.0
        } else {
            self.clusters.members.len() as f64 / self.clusters.len() as f64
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
        for t in self
            .tets
            .iter()
            .filter(|t| t.iter().all(|&v| keep(v as usize)))
        {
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
            .filter(|&i| {
                !self.incidence.of(i).is_empty() && root(&mut parent, i as u32) == i as u32
            })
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
        ThermalMaterial {
            specific_heat_solid: 2100.0,
            specific_heat_liquid: 4186.0,
            solidus: 0.0,
            liquidus: 0.0,
            latent_heat: 334_000.0,
        }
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

    #[test]
    fn member_weights_centre_every_rest_shape_and_remap_keeps_it() {
        let pts = block(4, 3, 3, [0, 0, 0]);
        let mut p = particles(&pts);
        let solid = Solid::new(&p, lattice_tetrahedra(&pts), &[SolidMaterial::default()]);
        assert_eq!(solid.clusters.len(), pts.len());
        for k in 0..solid.clusters.len() {
            let r = solid.clusters.offsets[k] as usize..solid.clusters.offsets[k + 1] as usize;
            let s: Vec3 = r
                .clone()
                .map(|e| solid.rest_offset[e] * solid.weight[e])
                .sum();
            assert!(s.length() < 1e-5, "cluster {k}: Σ w d⁰ = {s}");
        }
        // Weights of each particle sum to its mass over its clusters.
        for i in 0..p.len() {
            let w: f32 = solid
                .owners(i)
                .iter()
                .map(|&e| solid.weight[e as usize])
                .sum();
            assert!((w - p.mass[i]).abs() < 1e-5);
        }
        // Reverse the particle order: the same tets and clusters by id.
        let by_id = |s: &Solid, p: &Particles| {
            let mut t: Vec<[u32; 4]> = s.tets.iter().map(|t| t.map(|v| p.id[v as usize])).collect();
            t.sort();
            t
        };
        let before = by_id(&solid, &p);
        let order: Vec<u32> = (0..p.len() as u32).rev().collect();
        let mut moved = solid.clone();
        p.permute(&order, &mut Default::default());
        moved.remap(&order);
        assert_eq!(by_id(&moved, &p), before);
        for e in 0..moved.clusters.members.len() {
            let j = moved.clusters.members[e] as usize;
            assert!(moved.owners(j).contains(&(e as u32)));
        }
        assert_eq!(moved.pieces(p.len()), 1);
    }

    #[test]
    fn surface_normals_point_out_of_the_faces_and_vanish_inside() {
        let pts = block(7, 7, 7, [0, 0, 0]);
        let p = particles(&pts);
        let solid = Solid::new(&p, lattice_tetrahedra(&pts), &[SolidMaterial::default()]);
        let at = |q: [i64; 3]| pts.iter().position(|&r| r == q).unwrap();
        let top = solid.surface_normal(at([3, 6, 3]));
        assert!(top.dot(Vec3::Y) > 0.99, "top face normal {top}");
        let side = solid.surface_normal(at([0, 3, 3]));
        assert!(side.dot(-Vec3::X) > 0.99, "side face normal {side}");
        assert_eq!(solid.surface_normal(at([3, 3, 3])), Vec3::ZERO);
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
        let solid = Solid::new(&p, tets, &[SolidMaterial::default()]);
        assert_eq!(solid.pieces(p.len()), 2);
        assert!(!solid.share_tet(split as usize - 1, split));
    }
}
