//! Coupled mode: the solid's rigid answer inside the pressure solves.
//!
//! In coupled mode the liquid pushes the solid, but the pressure solves
//! treat solid particles as moving boundary samples whose velocities they
//! do not change. Solved that way, the liquid's push comes from a pressure
//! that assumed the solid would not move, and a solid about as dense as the
//! liquid answers it with a lag that feeds on itself (the added-mass
//! problem of a partitioned coupling): an ice cube resting in still water
//! bobbed at 2–3 cm/s. Here every connected piece of the solid (particles
//! joined through tets, none pinned) answers each stiffness increment of a
//! solve as a rigid body would, `Δv = Δt F/M`, `Δω = Δt I⁻¹ τ`, with `F` and
//! `τ` the reaction of the liquid's pressure on the piece's particles
//! (`super::liquid_push`, per increment), so that the solve sees the solid
//! give way. Shape matching afterwards moves the solid under the final
//! pressure as before; these velocities are only the solve's prediction.
//! A piece gives only the share of that answer that keeps the Jacobi
//! iteration contracting ([`Pieces::limit`]): all of it under a floating
//! cube, a fraction on a film of water against the floor.
//!
//! Reads: positions, masses, materials, the solid's tets, the pair rows.
//! Writes: the velocities of the pieces' particles.

use super::Pairs;
use super::View;
use crate::par::*;
use crate::params::Params;
use crate::solid::{root, Solid};
use glam::{Mat3, Vec3};

/// Marks a particle that belongs to no piece.
const NONE: u32 = u32::MAX;

/// The solid's free pieces of one step.
#[derive(Clone, Debug, Default)]
pub struct Pieces {
    /// Per particle: its piece, or `NONE`.
    piece: Vec<u32>,
    /// The pieces' particles, piece by piece (`start` indexes it).
    members: Vec<u32>,
    start: Vec<u32>,
    mass: Vec<f32>,
    centre: Vec<Vec3>,
    inverse_inertia: Vec<Mat3>,
    /// Per particle: rest density of its material (kg/m³).
    rest: Vec<f32>,
    /// Scratch of `build`.
    parent: Vec<u32>,
    id: Vec<u32>,
    held: Vec<bool>,
    fill: Vec<u32>,
}

impl Pieces {
    /// Find the pieces among the moving boundary samples `rigid` that are
    /// joined through `solid`'s tets; a piece with a pinned particle is
    /// held and left out.
    pub fn build(&mut self, p: &View, params: &Params, solid: &Solid, rigid: &[bool]) {
        let n = p.len();
        solid.union(n, |i| rigid[i], &mut self.parent);
        // Number the pieces in the order of their first particle (the same
        // for any thread count); a pinned particle holds its piece.
        self.id.clear();
        self.id.resize(n, NONE);
        self.held.clear();
        self.piece.clear();
        self.piece.resize(n, NONE);
        let mut count = 0u32;
        for (i, _) in rigid.iter().enumerate().filter(|&(_, &r)| r) {
            if solid.owners(i).is_empty() {
                continue;
            }
            let r = root(&mut self.parent, i as u32) as usize;
            if self.id[r] == NONE {
                self.id[r] = count;
                self.held.push(false);
                count += 1;
            }
            self.piece[i] = self.id[r];
            self.held[self.id[r] as usize] |= p.pinned[i];
        }
        for q in self.piece.iter_mut() {
            if *q != NONE && self.held[*q as usize] {
                *q = NONE;
            }
        }
        // Members piece by piece, in index order within each.
        let pieces = count as usize;
        self.start.clear();
        self.start.resize(pieces + 1, 0);
        for &q in &self.piece {
            if q != NONE {
                self.start[q as usize + 1] += 1;
            }
        }
        for k in 0..pieces {
            self.start[k + 1] += self.start[k];
        }
        self.fill.clone_from(&self.start);
        let fill = &mut self.fill;
        self.members.clear();
        self.members.resize(self.start[pieces] as usize, 0);
        for (i, &q) in self.piece.iter().enumerate() {
            if q != NONE {
                self.members[fill[q as usize] as usize] = i as u32;
                fill[q as usize] += 1;
            }
        }
        self.mass.clear();
        self.centre.clear();
        self.inverse_inertia.clear();
        for k in 0..pieces {
            let list = &self.members[self.start[k] as usize..self.start[k + 1] as usize];
            let mass: f32 = list.iter().map(|&i| p.mass[i as usize]).sum();
            let centre = list
                .iter()
                .map(|&i| p.x[i as usize] * p.mass[i as usize])
                .sum::<Vec3>()
                / mass.max(f32::MIN_POSITIVE);
            let mut inertia = Mat3::ZERO;
            for &i in list {
                let r = p.x[i as usize] - centre;
                let m = p.mass[i as usize];
                inertia += (Mat3::IDENTITY * r.length_squared()
                    - Mat3::from_cols(r * r.x, r * r.y, r * r.z))
                    * m;
            }
            // A piece too small or too thin to turn (a single particle, a
            // row) does not: its inertia is not inverted.
            let scale = (inertia.x_axis.x + inertia.y_axis.y + inertia.z_axis.z) / 3.0;
            let inverse = if list.len() >= 4 && inertia.determinant() > 1e-6 * scale.powi(3) {
                inertia.inverse()
            } else {
                Mat3::ZERO
            };
            self.mass.push(mass);
            self.centre.push(centre);
            self.inverse_inertia.push(inverse);
        }
        self.rest.clear();
        self.rest.extend(
            p.material
                .iter()
                .map(|&m| params.materials[m as usize].fluid.density),
        );
    }

    /// How much of its rigid answer each piece may give in the Jacobi
    /// solves, from the DFSPH factors `factor` of this step.
    ///
    /// Each liquid neighbour `i` of a piece raises its stiffness to close
    /// its own error as if the piece stood still, and the piece answers
    /// the sum of them all. In a solve's error, that answer is the operator
    /// `ω Σ_i m_i α_i (c_i c_iᵀ / M + (r_i × c_i)(r_i × c_i)ᵀ I⁻¹)` with
    /// `c_i = Σ_{j ∈ piece} V_j ∇W_ij` (how `i`'s error follows the piece's
    /// velocity), `r_i` its offset from the piece's centre, `M`, `I` the
    /// piece's mass and inertia. Its largest eigenvalue is at most its
    /// trace `λ`. Under a floating cube `λ` is well below 1; under a piece
    /// resting on a thin film of water on the floor each film particle's
    /// `α_i` is large (walls on both sides) and `λ` reached hundreds: the
    /// Jacobi iteration then grew its error 400-fold every two iterations
    /// until the velocities overflowed. A piece gives `min(1, 1/λ)` of its
    /// answer (as if heavier within the solve; shape matching moves it with
    /// its true mass afterwards), which keeps the iteration contracting.
    /// Writes one share per piece into `share`; `seen` is scratch.
    pub fn limit(
        &self,
        p: &View,
        pairs: &Pairs,
        factor: &[f32],
        relaxation: f32,
        share: &mut Vec<f32>,
        seen: &mut Vec<u32>,
    ) {
        seen.clear();
        seen.resize(p.len(), NONE);
        share.clear();
        for k in 0..self.mass.len() {
            let (mass, centre, inv_inertia) =
                (self.mass[k], self.centre[k], self.inverse_inertia[k]);
            let mut gain = 0.0f64;
            for &j in &self.members[self.start[k] as usize..self.start[k + 1] as usize] {
                for &i in pairs.fluid.of(j as usize) {
                    let i = i as usize;
                    if pairs.rigid[i] || seen[i] == k as u32 {
                        continue;
                    }
                    seen[i] = k as u32;
                    let r = pairs.fluid.range(i);
                    let mut c = Vec3::ZERO;
                    for (g, &j) in pairs.fluid_grad[r.clone()].iter().zip(pairs.fluid.of(i)) {
                        if self.piece[j as usize] == k as u32 {
                            c += *g;
                        }
                    }
                    let turn = (p.x[i] - centre).cross(c);
                    let response = c.length_squared() / mass + turn.dot(inv_inertia * turn);
                    gain += (p.mass[i] * factor[i] * response) as f64;
                }
            }
            let gain = relaxation as f64 * gain;
            share.push(if gain > 1.0 { (1.0 / gain) as f32 } else { 1.0 });
        }
    }

    /// True when there is no free piece.
    pub fn is_empty(&self) -> bool {
        self.mass.is_empty()
    }

    /// Add `Δt g` to the pieces' particles, as shape matching will.
    pub fn fall(&self, p: &mut View, g: Vec3, dt: f32) {
        for &i in &self.members {
            p.v[i as usize] += g * dt;
        }
    }

    /// The pieces' rigid answer to the liquid's stiffness increment
    /// `kappa` over a step `dt`, each its `share` ([`Pieces::limit`]),
    /// added to their particles' velocities. `force` is scratch.
    pub fn respond(
        &self,
        p: &mut View,
        pairs: &Pairs,
        kappa: &[f32],
        dt: f32,
        share: &[f32],
        force: &mut Vec<Vec3>,
    ) {
        // The liquid's force on each member (in parallel), summed per piece
        // in member order (deterministic).
        self.members
            .par_iter()
            .map(|&j| {
                let j = j as usize;
                super::liquid_push(pairs, j, |i| kappa[i], |i| self.rest[i]) * p.mass[j]
            })
            .collect_into_vec(force);
        for k in 0..self.mass.len() {
            let range = self.start[k] as usize..self.start[k + 1] as usize;
            let (mut total, mut torque) = (Vec3::ZERO, Vec3::ZERO);
            for (&j, f) in self.members[range.clone()]
                .iter()
                .zip(&force[range.clone()])
            {
                total += *f;
                torque += (p.x[j as usize] - self.centre[k]).cross(*f);
            }
            let share = share[k];
            let dv = total * (share * dt / self.mass[k]);
            let dw = self.inverse_inertia[k] * torque * (share * dt);
            for &j in &self.members[range] {
                let j = j as usize;
                p.v[j] += dv + dw.cross(p.x[j] - self.centre[k]);
            }
        }
    }
}
