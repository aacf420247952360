//! Stage 7 of the step (docs/design.md §2), second half, and after every
//! shape-matching sub-step of stage 6: contacts of the solid; then, once
//! per step, those of drops and films of liquid with the container and
//! the obstacles ([`resolve_liquid`]).
//!
//! Shape matching alone does not see the ground: without this stage ice
//! would fall through the floor in blend mode. Every solid particle (β < 1,
//! not pinned) is kept
//! - inside the container, at least one radius `r` from each face (where a
//!   resting liquid particle's centre sits),
//! - outside every obstacle box grown by `r`, pushed out across the nearest
//!   face,
//! - at least one spacing `d` from every solid particle it shares no tet
//!   with: another piece, or a part of its own solid it is not joined to.
//!   Particles of one piece are held at their distance by shape matching;
//!   a touching but separate piece is a contact. The push is along the
//!   difference of their surface normals ([`Solid::surface_normal`]) when
//!   it is clear and within 60° of the line between the two particles (on
//!   faces and along their edges), along that line otherwise: along the
//!   line everywhere a block on a block is a stack of spheres, and the
//!   upper one slid into the hollows of the lower one's top layer.
//!
//! Each contact moves the particle onto the allowed side, removes the
//! approaching normal velocity (inelastic) and takes off tangential
//! velocity up to `μ` times the normal change (Coulomb friction, `μ` of the
//! material). Pairs are resolved symmetrically, half each (all at once, from
//! the positions before the stage: a Jacobi pass), so solid–solid contacts
//! conserve momentum and the result does not depend on the order.
//!
//! Reads ([`Input`], [`Around`]): β, pinned, materials, the solid's tets
//! and surface normals, the neighbour lists of the step, the boundary;
//! for the liquid, the step's density ratios. Writes: the positions and
//! velocities it is given (the particles' own, or shape matching's
//! sub-step state) of solid particles, and the liquid's own.

use crate::boundary::Boundary;
use crate::neighbors::NeighborLists;
use crate::par::*;
use crate::params::Params;
use crate::particles::Particles;
use crate::solid::Solid;
use glam::Vec3;

/// Scratch of the stage.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    dx: Vec<Vec3>,
    dv: Vec<Vec3>,
}

/// What the stage reads of the particles.
#[derive(Clone, Copy)]
pub struct Input<'a> {
    pub beta: &'a [f32],
    pub pinned: &'a [bool],
    pub material: &'a [u16],
}

impl<'a> Input<'a> {
    /// The stage's view of `p`.
    pub fn of(p: &'a Particles) -> Self {
        Self {
            beta: &p.beta,
            pinned: &p.pinned,
            material: &p.material,
        }
    }

    /// The stage's view of `p`, and its positions and velocities to write.
    pub fn split(p: &'a mut Particles) -> (Self, &'a mut [Vec3], &'a mut [Vec3]) {
        let input = Self {
            beta: &p.beta,
            pinned: &p.pinned,
            material: &p.material,
        };
        (input, &mut p.x, &mut p.v)
    }
}

/// What the solid particles meet: the boundary, the other pieces of the
/// solid, and the step's neighbour lists to find them by.
#[derive(Clone, Copy)]
pub struct Around<'a> {
    pub boundary: &'a Boundary,
    pub solid: &'a Solid,
    pub neighbours: &'a NeighborLists,
}

/// True for particles the stage moves.
#[inline]
fn is_solid(p: &Input, i: usize) -> bool {
    p.beta[i] < 1.0 && !p.pinned[i]
}

/// Resolve the contacts of every solid particle at positions `x` and
/// velocities `v` (the particles' own, or shape matching's sub-step
/// state); returns how many touched something.
pub fn resolve(
    p: Input,
    params: &Params,
    around: Around,
    x: &mut [Vec3],
    v: &mut [Vec3],
    s: &mut Scratch,
) -> u32 {
    let Around {
        boundary,
        solid,
        neighbours,
    } = around;
    if solid.is_empty() {
        return 0;
    }
    between_pieces(&p, params, solid, neighbours, (&*x, &*v), s);
    let walls = Walls {
        region: params.solid_region(),
        obstacles: &boundary.obstacles,
        radius: params.particle_radius,
    };
    x.par_iter_mut()
        .zip(v.par_iter_mut())
        .enumerate()
        .with_min_len(256)
        .map(|(i, (x, v))| {
            if !is_solid(&p, i) {
                return 0;
            }
            let mu = params.materials[p.material[i] as usize].solid.friction;
            let pushed = s.dx[i] != Vec3::ZERO;
            *x += s.dx[i];
            *v += s.dv[i];
            let touched = walls.resolve(x, v, mu);
            (pushed || touched) as u32
        })
        .sum()
}

/// Keep every liquid particle (β = 1, not pinned) at positions `x` and
/// velocities `v` that is more than 1% under rest density ([`FILM_RATIO`],
/// from the step's densities `ratio`) where a resting particle lies: its
/// centre at least `r` from the container's faces and the obstacles, as
/// the solid's are ([`Walls`]). Returns how many it moved.
///
/// The pressure solves keep liquid off a wall only while it is
/// compressed: the wall's boundary particles add to its density as if a
/// full lattice stood behind them, and a particle with few liquid
/// neighbours (alone, or in a film one or two particles thick) is under
/// rest density, so nothing pushes it, until it has sunk into the wall far
/// enough for the wall's share to make up its missing neighbours. Alone on
/// the floor it sank to 0.28 r above the face (0.72 r into it). The
/// contact stops it where its sphere touches the face: its velocity into
/// the face is removed and along it the particle slips freely, as the
/// walls' pressure lets liquid slip. Liquid within 1% of rest density is
/// left to the pressure, which holds it at `r` within the solve's
/// tolerance: stopping it there too (the bottom of a column sits a few
/// parts in 10⁵ under rest density) took 6% of a column's weight off the
/// floor's pressure. Two more places are left to the pressure, as before
/// (DECISIONS.md, "Drops and films lie on the walls"): liquid with a solid
/// particle among its neighbours `around.neighbours` (held at `r` it has
/// no room under ice that its own contact holds at `r`: squeezed, it was
/// thrown at 13 m/s), and a particle past two faces at once (in an edge or
/// a corner, where particles stopped on one point could not be parted).
pub fn resolve_liquid(
    p: Input,
    ratio: &[f32],
    params: &Params,
    around: Around,
    x: &mut [Vec3],
    v: &mut [Vec3],
) -> u32 {
    let walls = Walls {
        region: params.solid_region(),
        obstacles: &around.boundary.obstacles,
        radius: params.particle_radius,
    };
    let has_solid = !around.solid.is_empty();
    let near_solid = |i: usize| {
        has_solid
            && around
                .neighbours
                .of(i)
                .iter()
                .any(|&j| p.beta[j as usize] < 1.0)
    };
    x.par_iter_mut()
        .zip(v.par_iter_mut())
        .enumerate()
        .with_min_len(256)
        .map(|(i, (x, v))| {
            let film = p.beta[i] >= 1.0 && !p.pinned[i] && ratio[i] < FILM_RATIO;
            let held = film && !near_solid(i) && walls.crossed(*x) == 1;
            (held && walls.resolve(x, v, 0.0)) as u32
        })
        .sum()
}

/// The density ratio `ρ/ρ₀` below which [`resolve_liquid`] holds a liquid
/// particle: 1% under rest density, outside the range within which either
/// solver keeps compressed liquid (DFSPH's tolerance is 0.05%; WCSPH's
/// speed of sound is set for 1%).
pub const FILM_RATIO: f32 = 0.99;

/// Each solid particle's push `s.dx` and velocity change `s.dv` from the
/// particles of other pieces (or parts of its piece it shares no tet with)
/// closer than a spacing, at positions and velocities `xv`.
fn between_pieces(
    p: &Input,
    params: &Params,
    solid: &Solid,
    neighbours: &NeighborLists,
    xv: (&[Vec3], &[Vec3]),
    s: &mut Scratch,
) {
    let (px, pv) = xv;
    let n = px.len();
    s.dx.resize(n, Vec3::ZERO);
    s.dv.resize(n, Vec3::ZERO);
    let d = params.spacing();
    let d2 = d * d;
    s.dx.par_iter_mut()
        .zip(s.dv.par_iter_mut())
        .enumerate()
        .with_min_len(256)
        .for_each(|(i, (dx, dv))| {
            *dx = Vec3::ZERO;
            *dv = Vec3::ZERO;
            if !is_solid(p, i) || solid.owners(i).is_empty() {
                return;
            }
            let (xi, vi) = (px[i], pv[i]);
            for &j in neighbours.of(i) {
                let ju = j as usize;
                if p.beta[ju] >= 1.0 || solid.owners(ju).is_empty() {
                    continue;
                }
                let xij = xi - px[ju];
                let l2 = xij.length_squared();
                if l2 >= d2 || l2 < COINCIDENT || solid.share_tet(i, j) {
                    continue;
                }
                let l = l2.sqrt();
                let normal = contact_normal(solid, i, ju, xij, l);
                // A pinned partner does not move: this side takes it all.
                let share = if p.pinned[ju] { 1.0 } else { 0.5 };
                *dx += normal * ((d - l) * share);
                let vij = vi - pv[ju];
                let approach = vij.dot(normal);
                if approach < 0.0 {
                    // Stop the approach; friction on the relative
                    // tangential velocity, both halves alike.
                    let mu = params.materials[p.material[i] as usize].solid.friction;
                    let vt = vij - normal * approach;
                    let speed = vt.length();
                    let slow = if speed > 0.0 {
                        (mu * -approach / speed).min(1.0)
                    } else {
                        0.0
                    };
                    *dv -= (normal * approach + vt * slow) * share;
                }
            }
        });
}

/// Two particles closer than this squared distance (m²) are taken as one
/// point: no direction between them to push along.
const COINCIDENT: f32 = 1e-12;

/// The direction of the contact between solid particles `i` and `j` at
/// offset `xij` of length `l`.
// The direction: the difference of the two pieces'
// surface normals, n_j − n_i, when it is clear (over
// half a unit) and within 60° of the line between the
// particles; otherwise that line. It stays upright for
// a block resting on another whatever their particles'
// lateral offset, where the line tilts with it: with
// the line, the upper block of a stack slid into the
// hollows of the lower one. Along a face's edge the
// normals are diagonal but their difference is still
// upright: taking the line there too (only normals
// facing within 60° counted) pushed offset edges
// further apart, and three stacked 8³ cubes slid apart
// by 21 mm in 10 s (2.1 mm now; rigid ones 16 and
// 0.46 mm).
#[inline]
fn contact_normal(solid: &Solid, i: usize, j: usize, xij: Vec3, l: f32) -> Vec3 {
    let (ni, nj) = (solid.surface_normal(i), solid.surface_normal(j));
    let n = nj - ni;
    let len = n.length();
    if len > 0.5 && n.dot(xij) > 0.5 * len * l {
        n / len
    } else {
        xij / l
    }
}

/// What holds the solid from outside: the container's faces (the region
/// the solid's particle centres keep to; the lid only when there is one,
/// `hi.y` is infinite without) and the obstacle boxes, grown by the
/// particle radius.
struct Walls<'a> {
    region: (Vec3, Vec3),
    obstacles: &'a [(Vec3, Vec3)],
    radius: f32,
}

impl Walls<'_> {
    /// How many faces `x` is past: of the container (one per axis) and of
    /// the obstacles (one per box it is inside).
    fn crossed(&self, x: Vec3) -> u32 {
        let (lo, hi) = self.region;
        let r = Vec3::splat(self.radius);
        let container = (x.cmplt(lo) | x.cmpgt(hi)).bitmask().count_ones();
        let obstacles = self
            .obstacles
            .iter()
            .filter(|&&(omin, omax)| x.cmpgt(omin - r).all() && x.cmplt(omax + r).all())
            .count() as u32;
        container + obstacles
    }

    /// Put `x` back inside and stop its velocity into what it crossed
    /// (friction `mu`); true when it touched something.
    fn resolve(&self, x: &mut Vec3, v: &mut Vec3, mu: f32) -> bool {
        let (lo, hi) = self.region;
        let mut touched = false;
        for a in 0..3 {
            let mut normal = Vec3::ZERO;
            if x[a] < lo[a] {
                x[a] = lo[a];
                normal[a] = 1.0;
            } else if x[a] > hi[a] {
                x[a] = hi[a];
                normal[a] = -1.0;
            }
            if normal != Vec3::ZERO {
                touched = true;
                stop(v, normal, mu);
            }
        }
        let r = Vec3::splat(self.radius);
        for &(omin, omax) in self.obstacles {
            let (blo, bhi) = (omin - r, omax + r);
            if !(x.cmpgt(blo).all() && x.cmplt(bhi).all()) {
                continue;
            }
            // Out across the face of least penetration.
            let (mut best, mut axis, mut side) = (f32::INFINITY, 0, 1.0);
            for a in 0..3 {
                for (depth, sgn) in [(x[a] - blo[a], -1.0), (bhi[a] - x[a], 1.0)] {
                    if depth < best {
                        (best, axis, side) = (depth, a, sgn);
                    }
                }
            }
            x[axis] = if side > 0.0 { bhi[axis] } else { blo[axis] };
            let mut normal = Vec3::ZERO;
            normal[axis] = side;
            touched = true;
            stop(v, normal, mu);
        }
        touched
    }
}

/// Remove the velocity into a surface of outward `normal`, with friction.
#[inline]
fn stop(v: &mut Vec3, normal: Vec3, mu: f32) {
    let vn = v.dot(normal);
    if vn < 0.0 {
        *v -= normal * vn;
        // Coulomb friction: up to μ times the normal change off the tangential.
        let vt = *v - normal * v.dot(normal);
        let speed = vt.length();
        if speed > 0.0 {
            *v -= vt * ((mu * -vn) / speed).min(1.0);
        }
    }
}
