//! Surface tension: the continuum surface force (CSF) of Brackbill, Kothe
//! & Zemach 1992 [BKZ92] on the liquid's free surface, in the physical
//! coefficient σ (N/m, the material key `surface_tension`). The paper has
//! no surface tension; DECISIONS.md, "Surface tension", gives the
//! candidates measured and why this one.
//!
//! [BKZ92] eq. (27) puts the pressure jump of Young–Laplace, `σ κ`, into a
//! force per unit volume `f = σ κ ∇c` spread over the interface, with `c`
//! the colour (1 in the liquid, 0 in the air) and `κ` the curvature. Here:
//!
//! * `∇c_i = Σ_j V_j ∇W_ij` over every particle neighbour (liquid and ice
//!   count as "not air"), plus the walls' share ([`WallColour`]), so that
//!   there is no surface, and no force, where liquid meets ice or a wall.
//!   It points into the liquid.
//! * The surface particles are those with `|∇c_i| d >` [`SURFACE_GRADIENT`].
//!   Their normal `n_i` is the unit vector of `Σ_j W_ij ∇c_j` (one
//!   smoothing of the colour gradient).
//! * Their curvature is the surface divergence of the normal,
//!   `κ_i = −2 Σ_j w_j (n_j − n_i)·∇W_ij / Σ_j w_j t_ij·∇W_ij` over the
//!   surface neighbours `j` (weights `w_j = |∇c_j|`), with `t_ij` the part
//!   of `x_j − x_i` in `i`'s tangent plane. For a normal that varies
//!   linearly along the surface the ratio is half the trace of its
//!   gradient whatever the neighbours' spacing (the 2 is the surface's
//!   dimension), so a sphere reads `2/R`; the three-dimensional form of
//!   Adami et al. 2010 read 1.5× that, with three times the spread. It is
//!   averaged once over the surface neighbours (weights `W_ij |∇c_j|`)
//!   and held within ±[`MAX_CURVATURE`]`/d`.
//! * That is the curvature of the layer of particle centres. The liquid's
//!   surface lies half a spacing beyond it, so the force takes
//!   `κ/(1 + κ d/4)`, the curvature of the sphere through the surface.
//! * The force is `a_i = 2 σ κ_i |∇c_i| n_i / ρ₀`. The sum of `|∇c|` across
//!   the surface's particles sees half of the colour's jump (the particles
//!   sit on the liquid side), hence the 2: the pressure inside a drop at
//!   rest is `2σ/R`.
//! * Its net over each connected piece of liquid is taken out, spread by
//!   mass: over a closed surface it is zero, and the discrete sum's
//!   remainder made a 10³ cube drift at 3 cm/s.
//!
//! Two more pieces make the force read Young–Laplace and hold a drop:
//!
//! * The *surface fill* ([`fill`]). A surface particle has only part of a
//!   support, so it is under-dense (0.85 ρ₀ on a lattice's face) and the
//!   density solve, which only resists compression, does not hold it: the
//!   pull packs the surface layer into the one below. The density solve
//!   therefore counts a surface particle's missing support: it holds
//!   `ρ/ρ₀ + F (|∇c| d − g₀)₊ ≤ 1` ([`FILL_SLOPE`], [`FILL_START`]), which
//!   a lattice's face meets exactly.
//! * The *capillary damping*: the particle-scale capillary waves, of
//!   angular frequency `ω_d = √(σ/(ρ d³))` (275 rad/s for water at
//!   d = 1 mm), are not resolved, and at XSPH's default (about 20/s) they
//!   threw particles out of a drop started from the lattice. Near the
//!   surface XSPH gets an extra coefficient of [`CAPILLARY_DAMPING`]` · ω_d Δt`
//!   (at most 1/2, over [`DAMPING_DEPTH`] layers), on the relative velocity
//!   along the particle's normal only: the surface's waves are damped,
//!   its stretching along itself (a dam break's front) is not.
//!
//! Reads: positions, densities, the liquid flags. Writes: velocities
//! (`v += Δt a`), the surface's scratch (colour gradients, damping weights).

use super::{Pairs, View};
use crate::kernel::CubicSpline;
use crate::par::*;
use crate::params::Params;
use glam::Vec3;
use std::f32::consts::PI;

/// A particle whose colour gradient `|∇c| d` is above this is at the
/// surface (a lattice's face reads 0.51, a full support below 10⁻⁶).
pub const SURFACE_GRADIENT: f32 = 0.1;

/// Largest curvature the force takes, times the spacing: the surface of
/// a sphere of one spacing's radius reads 2. Curvature finer than the
/// particles is not resolved.
pub const MAX_CURVATURE: f32 = 2.0;

/// The surface fill's slope `F`: a lattice's face (`ρ/ρ₀` = 0.8503,
/// `|∇c| d` = 0.51) sits exactly at the density solve's limit.
pub const FILL_SLOPE: f32 = 0.416;

/// The surface fill's start `g₀` in `|∇c| d`: below it a particle is
/// taken as inside. Without it the interior's noise in `∇c` expanded a
/// drop.
pub const FILL_START: f32 = 0.15;

/// The capillary damping's rate in units of `ω_d` (the particle-scale
/// capillary wave's angular frequency); each pair's coefficient is held
/// at 1/2. DECISIONS.md, "Surface tension", gives what it was set by.
pub const CAPILLARY_DAMPING: f32 = 4.0;

/// How deep the capillary damping reaches: a particle's weight is
/// `DAMPING_DEPTH |∇c| d / 0.51` (0.51 a lattice face's `|∇c| d`), at
/// most 1, so the two layers under a face are damped too.
pub const DAMPING_DEPTH: f32 = 3.0;

/// `|∇c| d` of a lattice's face: the capillary damping's weight is
/// `|∇c| d / FACE_GRADIENT`, at most 1.
const FACE_GRADIENT: f32 = 0.51;

/// The stage's scratch of the surface.
#[derive(Clone, Debug, Default)]
pub struct Surface {
    /// `∇c` per particle (1/m); zero off the liquid.
    pub grad: Vec<Vec3>,
    /// Unit normal into the liquid; zero off the surface.
    pub normal: Vec<Vec3>,
    /// Curvature before and after its averaging (1/m).
    raw: Vec<f32>,
    curvature: Vec<f32>,
    /// Acceleration of this step (m/s²).
    accel: Vec<Vec3>,
    /// Per particle: XSPH's extra coefficient at the surface; empty when
    /// no liquid has a surface tension.
    pub damping: Vec<f32>,
    /// Connected pieces of liquid.
    pieces: Pieces,
    walls: Option<WallColour>,
}

/// True when any material has a surface tension.
pub fn active(params: &Params) -> bool {
    params
        .materials
        .iter()
        .any(|m| m.fluid.surface_tension > 0.0)
}

/// `v_i += Δt a_i` with the surface tension of each liquid particle `i`
/// (`liquid[i]`), and the surface's colour gradients and damping weights
/// for [`fill`] and XSPH.
pub fn apply(
    p: &mut View,
    params: &Params,
    kernel: &CubicSpline,
    pairs: Pairs,
    liquid: &[bool],
    s: &mut Surface,
    dt: f32,
) {
    let n = p.len();
    let d = params.spacing();
    let threshold = SURFACE_GRADIENT / d;
    let material: &[u16] = p.material;
    let sigma = |i: usize| params.materials[material[i] as usize].fluid.surface_tension;
    let liquid = |i: usize| liquid[i] && sigma(i) > 0.0;
    if s.walls.as_ref().map(|w| w.support) != Some(kernel.support()) {
        s.walls = Some(WallColour::new(kernel));
    }
    let walls = s.walls.as_ref().expect("set above");
    s.grad.resize(n, Vec3::ZERO);
    s.grad.par_iter_mut().enumerate().for_each(|(i, g)| {
        *g = if liquid(i) {
            walls.gradient(pairs, i)
        } else {
            Vec3::ZERO
        };
    });
    let grad = &s.grad;
    let surface = |i: usize| liquid(i) && grad[i].length() > threshold;
    let (x, mass): (&[Vec3], &[f32]) = (p.x, p.mass);
    let rho0 = |i: usize| params.materials[material[i] as usize].fluid.density;
    // Normal of every liquid particle near the surface: the colour
    // gradient averaged over the kernel (interior gradients are ~0).
    s.normal.resize(n, Vec3::ZERO);
    s.normal.par_iter_mut().enumerate().for_each(|(i, m)| {
        *m = Vec3::ZERO;
        if !liquid(i) {
            return;
        }
        let mut sum = grad[i] * kernel.w_zero();
        for &j in pairs.fluid.of(i) {
            let j = j as usize;
            if liquid(j) {
                sum += grad[j] * kernel.w((x[i] - x[j]).length());
            }
        }
        if sum.length() * d > 1e-3 {
            *m = sum.normalize();
        }
    });
    let normal = &s.normal;
    // Curvature at the surface particles, over their surface neighbours.
    s.raw.resize(n, 0.0);
    s.raw.par_iter_mut().enumerate().for_each(|(i, k)| {
        *k = 0.0;
        let ni = normal[i];
        if !surface(i) || ni == Vec3::ZERO {
            return;
        }
        let r = pairs.fluid.range(i);
        let (mut num, mut den) = (0.0f32, 0.0f32);
        for (gw, &j) in pairs.fluid_grad[r].iter().zip(pairs.fluid.of(i)) {
            let j = j as usize;
            let nj = normal[j];
            if !surface(j) || nj == Vec3::ZERO {
                continue;
            }
            let o = x[j] - x[i];
            let t = o - ni * o.dot(ni);
            let w = grad[j].length();
            num += w * (nj - ni).dot(*gw);
            den += w * t.dot(*gw);
        }
        if den > 0.0 {
            *k = -2.0 * num / den;
        }
    });
    // Every particle near the surface takes the surface particles'
    // curvature around it, weighted by their colour gradient; then the
    // surface's offset.
    let raw = &s.raw;
    let kmax = MAX_CURVATURE / d;
    s.curvature.resize(n, 0.0);
    s.curvature.par_iter_mut().enumerate().for_each(|(i, k)| {
        *k = 0.0;
        if normal[i] == Vec3::ZERO {
            return;
        }
        let (mut sum, mut wsum) = (0.0f32, 0.0f32);
        if surface(i) {
            let w = kernel.w_zero() * grad[i].length();
            sum += raw[i] * w;
            wsum += w;
        }
        for &j in pairs.fluid.of(i) {
            let j = j as usize;
            if surface(j) {
                let w = kernel.w((x[i] - x[j]).length()) * grad[j].length();
                sum += raw[j] * w;
                wsum += w;
            }
        }
        if wsum > 0.0 {
            let centres = (sum / wsum).clamp(-kmax, kmax);
            *k = centres / (1.0 + centres * d / 4.0).max(0.25);
        }
    });
    let curvature = &s.curvature;
    s.accel.resize(n, Vec3::ZERO);
    s.accel.par_iter_mut().enumerate().for_each(|(i, a)| {
        *a = if normal[i] == Vec3::ZERO {
            Vec3::ZERO
        } else {
            normal[i] * (2.0 * sigma(i) * curvature[i] * grad[i].length() / rho0(i))
        };
    });
    s.pieces.find(n, pairs, &liquid);
    s.pieces.remove_net(&mut s.accel, mass);
    p.v.par_iter_mut()
        .zip(s.accel.par_iter())
        .for_each(|(v, a)| *v += *a * dt);
    // XSPH's extra coefficient: `min(k ω_d Δt, 1/2)` near the surface
    // (`k` = CAPILLARY_DAMPING, `ω_d = √(σ/(ρ d³))`), weighted by `|∇c| d`
    // over DAMPING_DEPTH × a face's, at most 1.
    let grad = &s.grad;
    s.damping.resize(n, 0.0);
    s.damping.par_iter_mut().enumerate().for_each(|(i, e)| {
        *e = 0.0;
        if liquid(i) {
            let omega = (sigma(i) / (rho0(i) * d * d * d)).sqrt();
            let weight = (grad[i].length() * d * DAMPING_DEPTH / FACE_GRADIENT).min(1.0);
            *e = (CAPILLARY_DAMPING * omega * dt).min(0.5) * weight;
        }
    });
}

/// The density solve's target of every particle with the surface fill:
/// `ρ/ρ₀ + F (|∇c| d − g₀)₊` for the liquid [`apply`] found a colour
/// gradient for and that has no solid neighbour (`liquid`: the moving
/// liquid), `ρ/ρ₀` for every other. Beside ice the colour gradient is not
/// a face's (the solid's particles do not sit on the liquid's lattice),
/// and filled there the water around a held cube did not settle.
pub fn fill(
    params: &Params,
    pairs: Pairs,
    liquid: &[bool],
    s: &Surface,
    ratio: &[f32],
    out: &mut Vec<f32>,
) {
    let d = params.spacing();
    out.clear();
    out.extend(ratio.iter().enumerate().map(|(i, &r)| {
        let g = s.grad.get(i).map_or(0.0, |g| g.length() * d);
        if g <= FILL_START || pairs.fluid.of(i).iter().any(|&j| !liquid[j as usize]) {
            return r;
        }
        r + FILL_SLOPE * (g - FILL_START)
    }));
}

/// What a flat wall adds to a particle's colour gradient, from the walls'
/// share of its density.
///
/// The walls' samples give a particle near a wall the density share of
/// the liquid that would lie beyond it, but not that liquid's gradient: a
/// resting column's wall-touching particles read `|∇c| d` = 0.35 where a
/// filled half-space gives 0, and the surface fill could not let the
/// column start. A half-space beyond a plane at distance `z` has the share
/// `S(z) = ∫_z^h A(s) ds` and the gradient `A(z) = 2π ∫_z^h W(r) r dr`
/// (the divergence theorem: the kernel's integral over the plane). The
/// table inverts `S` and gives `A`, along the walls' summed gradient.
/// With it the column's wall-touching particles read 0.09 (the ones in
/// the top layer are surface).
#[derive(Clone, Debug)]
pub struct WallColour {
    support: f32,
    /// `(S, A)` at `z = k h / N`, `S` falling.
    table: Vec<(f32, f32)>,
}

impl WallColour {
    pub fn new(kernel: &CubicSpline) -> Self {
        const N: usize = 64;
        let h = kernel.support();
        let dz = h / N as f32;
        let plane = |z: f32| -> f32 {
            let m = 64;
            let dr = (h - z) / m as f32;
            (0..m)
                .map(|l| {
                    let r = z + (l as f32 + 0.5) * dr;
                    2.0 * PI * kernel.w(r) * r * dr
                })
                .sum()
        };
        let a: Vec<f32> = (0..=N).map(|k| plane(k as f32 * dz)).collect();
        let mut table = vec![(0.0, 0.0); N + 1];
        let mut share = 0.0;
        for k in (0..=N).rev() {
            if k < N {
                share += 0.5 * (a[k] + a[k + 1]) * dz;
            }
            table[k] = (share, a[k]);
        }
        Self { support: h, table }
    }

    /// The colour gradient of particle `i` (1/m).
    pub fn gradient(&self, pairs: Pairs, i: usize) -> Vec3 {
        let r = pairs.fluid.range(i);
        let near = pairs.fluid_grad[r].iter().fold(Vec3::ZERO, |a, b| a + *b);
        let (share, toward) = (pairs.boundary_weight[i], pairs.boundary_grad_sum[i]);
        if share <= 0.0 || toward == Vec3::ZERO {
            return near + toward;
        }
        near + toward.normalize() * self.half_space(share)
    }

    /// `A` at the distance whose half-space has the share `share`.
    fn half_space(&self, share: f32) -> f32 {
        let t = &self.table;
        if share >= t[0].0 {
            return t[0].1;
        }
        let k = t.partition_point(|e| e.0 >= share) - 1;
        let ((s0, a0), (s1, a1)) = (t[k], t[(k + 1).min(t.len() - 1)]);
        let f = if s0 > s1 {
            (s0 - share) / (s0 - s1)
        } else {
            0.0
        };
        a0 + (a1 - a0) * f
    }
}

/// Connected pieces of liquid (liquid neighbours within the support),
/// found again every step.
#[derive(Clone, Debug, Default)]
struct Pieces {
    /// Union–find parent, then each particle's root.
    root: Vec<u32>,
    /// Per root: summed `m a` and mass.
    sum: Vec<(Vec3, f32)>,
}

impl Pieces {
    fn find(&mut self, n: usize, pairs: Pairs, liquid: &impl Fn(usize) -> bool) {
        self.root.clear();
        self.root.extend(0..n as u32);
        fn top(root: &mut [u32], mut i: u32) -> u32 {
            while root[i as usize] != i {
                let up = root[root[i as usize] as usize];
                root[i as usize] = up;
                i = up;
            }
            i
        }
        for i in 0..n {
            if !liquid(i) {
                continue;
            }
            for &j in pairs.fluid.of(i) {
                if (j as usize) < i && liquid(j as usize) {
                    let (a, b) = (top(&mut self.root, i as u32), top(&mut self.root, j));
                    if a != b {
                        self.root[a.max(b) as usize] = a.min(b);
                    }
                }
            }
        }
        for i in 0..n as u32 {
            let r = top(&mut self.root, i);
            self.root[i as usize] = r;
        }
    }

    /// `a_i −= Σ_piece m a / Σ_piece m` over each piece.
    fn remove_net(&mut self, accel: &mut [Vec3], mass: &[f32]) {
        self.sum.clear();
        self.sum.resize(accel.len(), (Vec3::ZERO, 0.0));
        for (i, a) in accel.iter().enumerate() {
            if *a != Vec3::ZERO {
                let s = &mut self.sum[self.root[i] as usize];
                s.0 += *a * mass[i];
            }
        }
        for (i, &r) in self.root.iter().enumerate() {
            self.sum[r as usize].1 += mass[i];
        }
        for (i, a) in accel.iter_mut().enumerate() {
            let (f, m) = self.sum[self.root[i] as usize];
            if f != Vec3::ZERO {
                *a -= f / m;
            }
        }
    }
}
