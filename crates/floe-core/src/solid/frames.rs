//! Rest frames (docs/design.md §1.3; DECISIONS.md, "Rest frames"): each
//! connected piece of the solid keeps its particles' reference positions in
//! a frame of its own. A piece a melt cuts off gets a new frame
//! (`melt`); a tet that bridges two pieces merges their frames, the
//! smaller re-expressed in the larger through the current pose of each
//! (`freeze`).

use super::mesh::root;
use super::{dedup, Input, Solid, NONE, SLOT};
use glam::{DQuat, Mat3, Vec3};

/// Particles a frame's pose is fitted over, around the point of a join.
pub(super) const POSE_PARTICLES: usize = 32;

impl Solid {
    /// One frame per connected piece of a solid being built: the blocks'
    /// references are their sampled positions, each block in its own
    /// frame.
    pub(super) fn frame_every_piece(&mut self, n: usize) {
        self.frame = vec![NONE; n];
        self.frame_slot = vec![NONE; n];
        let mut parent = Vec::new();
        self.union(n, |_| true, &mut parent);
        let mut frame_of_root = vec![NONE; n];
        for i in 0..n {
            if self.incidence.of(i).is_empty() {
                continue;
            }
            let r = root(&mut parent, i as u32) as usize;
            if frame_of_root[r] == NONE {
                frame_of_root[r] = self.new_frame();
            }
            self.join_frame(i as u32, frame_of_root[r]);
        }
    }

    /// A new, empty frame.
    pub(super) fn new_frame(&mut self) -> u32 {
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
    pub(super) fn join_frame(&mut self, i: u32, f: u32) {
        let list = &mut self.frame_members[f as usize];
        self.frame[i as usize] = f;
        self.frame_slot[i as usize] = list.len() as u32;
        list.push(i);
    }

    /// Take particle `i` out of its frame (freeing the frame when empty).
    pub(super) fn leave_frame(&mut self, i: u32) {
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
    pub(super) fn merge_frames(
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
    pub(super) fn pose(
        &self,
        p: &Input,
        j: u32,
    ) -> Option<(glam::DVec3, glam::DVec3, glam::DMat3)> {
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
        crate::rotation::extract_rotation(&a, &mut q, 50);
        Some((cx, c0, glam::DMat3::from_quat(q)))
    }

    /// Where the current position `x` lies in the rest frame of particle
    /// `j`'s piece, from its pose around `j`: `c⁰ + Rᵀ(x − c)`
    /// ([`Solid::pose`]).
    pub(super) fn rest_position(&self, p: &Input, j: u32, x: Vec3) -> Vec3 {
        match self.pose(p, j) {
            Some((c, c0, r)) => (c0 + r.transpose() * (x.as_dvec3() - c)).as_vec3(),
            None => x,
        }
    }
}
