//! Freezing: [`Solid::attach`] joins loose solid particles to the solid
//! by new tets (docs/design.md §1.5), as a sequence of phases per
//! particle, then rebuilds the clusters around the new tets once.

use super::mesh::{inside, overlaps};
use super::{dedup, Change, Input, Scratch, Solid, NONE};
use crate::clusters::Seed;
use crate::neighbors::NeighborLists;
use crate::params::{ClusterKind, Material, Params};
use crate::particles::Phase;
use crate::tetra::{self, Tet, CONNECTION, QUALITY};
use glam::Vec3;

/// A particle that froze inside a tet splits it into the tets that join
/// it to the faces; those that would hold less than this share of the
/// tet's volume are left out (`Solid::enclosing_split`).
const SPLIT_SHARE: f64 = 0.1;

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

/// What every join of one [`Solid::attach`] reads.
struct Joining<'a> {
    p: &'a Input<'a>,
    /// The materials, by index.
    solids: &'a [Material],
    neighbours: &'a NeighborLists,
    /// How far a partner may be (m): [`CONNECTION`] spacings.
    reach: f32,
    /// The corners of [`Params::solid_region`], where references are
    /// taken.
    lo: Vec3,
    hi: Vec3,
}

impl Joining<'_> {
    /// `x` clamped into the solid region.
    fn allowed(&self, x: Vec3) -> Vec3 {
        x.clamp(self.lo, self.hi)
    }

    /// True when `j` is a solid particle within reach of particle `i`.
    fn near(&self, i: usize, j: u32) -> bool {
        let (p, j) = (self.p, j as usize);
        p.phase[j] == Phase::Solid && (p.x[j] - p.x[i]).length() <= self.reach
    }

    /// How the material of particle `i` clusters.
    fn kind(&self, i: usize) -> ClusterKind {
        self.solids[self.p.material[i] as usize].solid.cluster_kind
    }
}

impl Solid {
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
    ///
    /// The phases, per particle ([`Solid::join`]): a particle inside a tet
    /// splits it ([`Solid::split_holder`]); else the surface faces it sees
    /// are listed ([`Solid::surface_faces`]), the best that do not overlap
    /// taken ([`Solid::take_faces`]) and joined ([`Solid::join_by_faces`]);
    /// with no solid near, a new solid is made ([`Solid::new_solid_around`]).
    /// Last, once for all, the clusters around the new tets
    /// ([`Solid::rebuild_around`]).
    pub fn attach(
        &mut self,
        p: Input,
        params: &Params,
        joining: &[u32],
        neighbours: &NeighborLists,
    ) -> Change {
        let mut change = Change::default();
        if joining.is_empty() {
            return change;
        }
        let spacing = params.spacing();
        let (lo, hi) = params.solid_region();
        let cx = Joining {
            p: &p,
            solids: &params.materials,
            neighbours,
            reach: CONNECTION * spacing,
            lo,
            hi,
        };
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
        for &i in joining {
            self.join(&cx, i, &mut sc, &mut change);
        }
        if !sc.touched.is_empty() {
            self.rebuild_around(&p, &params.materials, &mut sc, &mut change);
        }
        change.work = self.grower.work;
        self.scratch = sc;
        change
    }

    /// Join particle `i` (skipped when it is in a tet already or not
    /// solid): by splitting the tet that holds it, else by tets on the
    /// surface faces it sees, else by a new solid with the tetless solid
    /// particles around it (none of these when it finds nothing).
    fn join(&mut self, cx: &Joining, i: u32, sc: &mut Scratch, change: &mut Change) {
        let iu = i as usize;
        if !self.incidence.of(iu).is_empty() || cx.p.phase[iu] != Phase::Solid {
            return;
        }
        // A particle inside a tet of the solid (liquid that moved in
        // where a tet spans a gap, as a softening solid lets it) can
        // take no tet on a face: it splits the tet that holds it.
        let near = |j: u32| cx.near(iu, j);
        if let Some(t) = self.enclosing_split(cx.p, i, near, cx.neighbours, &mut sc.taken) {
            self.split_holder(cx, i, t, sc, change);
            return;
        }
        let solid_near = self.surface_faces(cx, i, &mut sc.faces);
        self.take_faces(cx.p, sc);
        if !sc.taken.is_empty() {
            self.join_by_faces(cx, i, sc, change);
        } else if !solid_near {
            self.new_solid_around(cx, i, sc, change);
        }
    }

    /// Replace the tet `t` that holds particle `i` by the tets of its
    /// split (`sc.taken`); `i` takes its reference in the frame of the
    /// holder's corner nearest to it.
    fn split_holder(
        &mut self,
        cx: &Joining,
        i: u32,
        t: u32,
        sc: &mut Scratch,
        change: &mut Change,
    ) {
        let (p, iu) = (cx.p, i as usize);
        let nearest = nearest_to(p, iu, self.tets[t as usize].into_iter());
        self.dissolve_tet(t, sc);
        change.tets_dissolved += 1;
        self.reference[iu] = self.rest_position(p, nearest, cx.allowed(p.x[iu]));
        self.leave_frame(i);
        let f = self.frame[nearest as usize];
        self.join_frame(i, f);
        self.add_taken(cx, i, sc, change);
        self.free_tets.push(t);
    }

    /// The surface faces of the solid near particle `i` that it sees from
    /// outside, with the tet each would make with `i` and its quality,
    /// into `faces` (those within reach and of [`QUALITY`]). True when a
    /// particle of the solid is near at all.
    fn surface_faces(&self, cx: &Joining, i: u32, faces: &mut Vec<([u32; 3], Tet, f64)>) -> bool {
        let (p, iu) = (cx.p, i as usize);
        let xi = p.x[iu].as_dvec3();
        faces.clear();
        let mut solid_near = false;
        for &j in cx.neighbours.of(iu) {
            if !cx.near(iu, j) || self.incidence.of(j as usize).is_empty() {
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
                    if faces.iter().any(|(k2, _, _)| *k2 == key) {
                        continue;
                    }
                    if !self.on_surface(f, t) {
                        continue;
                    }
                    let q = [f[0], f[2], f[1], i].map(|v| p.x[v as usize].as_dvec3());
                    let within = q[..3].iter().all(|c| (*c - xi).length() <= cx.reach as f64);
                    let quality = tetra::quality(q);
                    if within && quality >= QUALITY as f64 {
                        faces.push((key, [f[0], f[2], f[1], i], quality));
                    }
                }
            }
        }
        solid_near
    }

    /// Of the candidate tets `sc.faces`, best quality first, those that
    /// overlap neither one taken before nor the solid, into `sc.taken`.
    fn take_faces(&self, p: &Input, sc: &mut Scratch) {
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
    }

    /// Join particle `i` by the tets `sc.taken` on surface faces: its
    /// reference in the rest frame of its nearest partner, the frames of
    /// the pieces the new tets bridge merged.
    fn join_by_faces(&mut self, cx: &Joining, i: u32, sc: &mut Scratch, change: &mut Change) {
        let (p, iu) = (cx.p, i as usize);
        // The reference in the rest frame of the nearest partner's
        // cluster.
        let nearest = nearest_to(p, iu, sc.taken.iter().flat_map(|t| t[..3].iter().copied()));
        let rest = self.rest_position(p, nearest, cx.allowed(p.x[iu]));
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
        self.add_taken(cx, i, sc, change);
    }

    /// A new solid of particle `i` and the tetless solid particles near
    /// it, when they are at least four: Delaunay tets over their current
    /// positions, which are their references, in a new frame.
    fn new_solid_around(&mut self, cx: &Joining, i: u32, sc: &mut Scratch, change: &mut Change) {
        let (p, iu) = (cx.p, i as usize);
        sc.group.clear();
        sc.group.push(i);
        sc.group.extend(
            cx.neighbours
                .of(iu)
                .iter()
                .copied()
                .filter(|&j| cx.near(iu, j) && self.incidence.of(j as usize).is_empty()),
        );
        if sc.group.len() < 4 {
            return;
        }
        dedup(&mut sc.group);
        let points: Vec<Vec3> = sc.group.iter().map(|&j| p.x[j as usize]).collect();
        let tets = tetra::delaunay_tetrahedra(&points, cx.reach, QUALITY);
        let kind = cx.kind(iu);
        for t in tets {
            let t = t.map(|k| sc.group[k as usize]);
            self.add_joined_tet(t, kind, sc, change);
        }
        let f = self.new_frame();
        for k in 0..sc.group.len() {
            let j = sc.group[k];
            if !self.incidence.of(j as usize).is_empty() {
                self.reference[j as usize] = cx.allowed(p.x[j as usize]);
                self.leave_frame(j);
                self.join_frame(j, f);
                if kind == ClusterKind::Particle {
                    sc.seeds.push(Seed::Particle(j));
                }
            }
        }
    }

    /// Add the tets `sc.taken` that join particle `i`, with the seeds of
    /// the clusters they and `i` grow (by `i`'s material).
    fn add_taken(&mut self, cx: &Joining, i: u32, sc: &mut Scratch, change: &mut Change) {
        let kind = cx.kind(i as usize);
        for k in 0..sc.taken.len() {
            let t = sc.taken[k];
            self.add_joined_tet(t, kind, sc, change);
        }
        if kind == ClusterKind::Particle {
            sc.seeds.push(Seed::Particle(i));
        }
    }

    /// Add the new tet `t`, with the seed of its cluster when the joining
    /// material's clusters are per tet.
    fn add_joined_tet(&mut self, t: Tet, kind: ClusterKind, sc: &mut Scratch, change: &mut Change) {
        let slot = self.add_tet(t, &mut sc.touched);
        change.tets_added += 1;
        if kind == ClusterKind::Tet {
            sc.seeds.push(Seed::Tet(slot));
        }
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::Particles;
    use crate::solid::tests::{by_seed, ice, lattice_params, lists_of, particles};
    use crate::tetra::{lattice_tetrahedra, tests::block};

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
}
