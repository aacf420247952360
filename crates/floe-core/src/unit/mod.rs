//! Unit tests of the step's stages, one file per stage (issue 24 §3).
//!
//! Each test checks a property that fails when its stage is wrong: an
//! analytic answer, a conservation law or a limit. The stages are called
//! directly on small hand-made particle sets ([`Bed`]), not through a whole
//! scene; `setup.rs` and `controls.rs` test the public API.

mod contact;
mod controls;
mod density;
mod dfsph;
mod integrate;
mod setup;
mod surface_tension;
mod timestep;
mod topology;
mod wcsph;

use crate::boundary::{Boundary, ContainerShape};
use crate::kernel::CubicSpline;
use crate::params::{Material, Params};
use crate::particles::{Particles, Phase};
use crate::sph::{self, Pairs};
use crate::step::{self, Workspace};
use glam::Vec3;

/// Particle radius of the test beds (m): spacing 2 cm, support 4 cm.
pub(crate) const R: f32 = 0.01;

/// Parameters of the test beds: the defaults at radius [`R`], in a metre
/// cube from the origin, without gravity unless a test sets it.
pub(crate) fn params() -> Params {
    Params {
        particle_radius: R,
        gravity: Vec3::ZERO,
        ..Params::default()
    }
}

/// The points of an `n[0] × n[1] × n[2]` cubic lattice of spacing `d`
/// from `origin`, x fastest.
pub(crate) fn lattice(n: [i32; 3], d: f32, origin: Vec3) -> Vec<Vec3> {
    let mut out = Vec::new();
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                out.push(origin + Vec3::new(i as f32, j as f32, k as f32) * d);
            }
        }
    }
    out
}

/// Particles of material `material` of `params` at `x`, of the lattice's
/// mass `ρ₀ d³`, at rest, in `phase` at `temperature` (°C).
pub(crate) fn particles(
    params: &Params,
    x: &[Vec3],
    material: u16,
    phase: Phase,
    temperature: f64,
) -> Particles {
    let m: &Material = &params.materials[material as usize];
    let rho0 = m.fluid.density;
    let mass = rho0 * params.spacing().powi(3);
    let mut p = Particles::default();
    for &x in x {
        p.push(
            x,
            Vec3::ZERO,
            mass,
            rho0,
            material,
            &m.heat.state,
            temperature,
            phase,
        );
    }
    p
}

/// Liquid water particles at `x` (20 °C, at rest).
pub(crate) fn water(params: &Params, x: &[Vec3]) -> Particles {
    particles(params, x, 0, Phase::Liquid, 20.0)
}

/// A test bed: particles, the boundary (the container's, or none), the
/// kernel and the step's workspace, to call stages on.
pub(crate) struct Bed {
    pub params: Params,
    pub p: Particles,
    pub boundary: Boundary,
    pub kernel: CubicSpline,
    pub ws: Workspace,
}

/// How far the neighbour grid reaches past the container (m).
const MARGIN: f32 = 0.5;

impl Bed {
    /// Particles in free space: no boundary particle anywhere.
    pub(crate) fn free(params: Params, p: Particles) -> Self {
        let kernel = CubicSpline::new(params.support());
        let (lo, hi) = Self::grid_bounds(&params);
        let boundary = Boundary::empty(lo, hi, kernel.support());
        Self::with(params, p, boundary, kernel)
    }

    /// Particles in the container of `params`, sampled as `Setup::build`
    /// samples it (with the obstacle boxes `obstacles`).
    pub(crate) fn boxed(params: Params, p: Particles, obstacles: &[(Vec3, Vec3)]) -> Self {
        let kernel = CubicSpline::new(params.support());
        let (lo, hi) = Self::grid_bounds(&params);
        let shape = ContainerShape {
            min: params.container_min,
            max: params.container_max,
            closed_top: params.container_lid,
        };
        let boundary = Boundary::sample(&shape, obstacles, params.spacing(), &kernel, lo, hi);
        Self::with(params, p, boundary, kernel)
    }

    fn grid_bounds(params: &Params) -> (Vec3, Vec3) {
        (
            params.container_min - Vec3::splat(MARGIN),
            params.container_max + Vec3::splat(MARGIN),
        )
    }

    fn with(params: Params, p: Particles, boundary: Boundary, kernel: CubicSpline) -> Self {
        let (lo, hi) = Self::grid_bounds(&params);
        let ws = Workspace::new(lo, hi, params.support());
        let mut bed = Self {
            params,
            p,
            boundary,
            kernel,
            ws,
        };
        bed.refresh();
        bed
    }

    /// Stages 1 and 2 for the current positions: neighbour lists,
    /// densities, the pair cache (gradients included); and no particle a
    /// moving boundary sample of the pressure solve.
    pub(crate) fn refresh(&mut self) {
        step::find_neighbors(&self.p, &self.boundary, &self.kernel, &mut self.ws);
        step::compute_density(
            &mut self.p,
            &self.params,
            &self.boundary,
            &self.kernel,
            &mut self.ws,
        );
        self.ws.sph.rigid.clear();
        self.ws.sph.rigid.resize(self.p.len(), false);
    }

    /// What stage 5 is given: the particles' view, the pair data, the
    /// density ratios and the solvers' scratch.
    pub(crate) fn sph(&mut self) -> (sph::View<'_>, Pairs<'_>, &[f32], &mut sph::Scratch) {
        let ws = &mut self.ws;
        let pairs = Pairs {
            fluid: &ws.fluid,
            fluid_grad: &ws.cache.fluid_grad,
            boundary: &ws.near_boundary,
            boundary_grad: &ws.cache.boundary_grad,
            boundary_grad_sum: &ws.cache.boundary_grad_sum,
            boundary_weight: &ws.cache.boundary_weight,
            boundary_volume: &self.boundary.volume,
            boundary_body: &self.boundary.body,
            rigid: &ws.sph.rigid,
            pieces: None,
        };
        (
            sph::View::of(&mut self.p),
            pairs,
            &ws.ratio,
            &mut ws.sph.solver,
        )
    }
}

/// Total momentum `Σ m v` (kg·m/s), in f64.
pub(crate) fn momentum(mass: &[f32], v: &[Vec3]) -> [f64; 3] {
    let mut s = [0.0f64; 3];
    for (m, v) in mass.iter().zip(v) {
        for a in 0..3 {
            s[a] += *m as f64 * v[a] as f64;
        }
    }
    s
}

/// `Σ m |v|` (kg·m/s): the scale momentum's round-off is measured against.
pub(crate) fn momentum_scale(mass: &[f32], v: &[Vec3]) -> f64 {
    mass.iter()
        .zip(v)
        .map(|(m, v)| *m as f64 * v.length() as f64)
        .sum()
}

/// `Dρ̂_i/Dt = Σ_j V_j (v_i − v_j)·∇W_ij + v_i · Σ_b V_b ∇W_ib` (1/s) from
/// the pair cache, written out here once more so that the solvers' own
/// copy is checked against it.
pub(crate) fn density_rate(v: &[Vec3], pairs: &Pairs, i: usize) -> f32 {
    let mut d = v[i].dot(pairs.boundary_grad_sum[i]);
    let r = pairs.fluid.range(i);
    for (g, &j) in pairs.fluid_grad[r].iter().zip(pairs.fluid.of(i)) {
        d += (v[i] - v[j as usize]).dot(*g);
    }
    d
}

/// Ice blocks (−5 °C) of `n` lattice points of spacing `d` from each
/// origin, each joined by its own lattice tets: the particles and the
/// tets, block after block.
pub(crate) fn ice_blocks(
    params: &Params,
    blocks: &[([i32; 3], Vec3)],
) -> (Particles, Vec<crate::tetra::Tet>) {
    let d = params.spacing();
    let mut x = Vec::new();
    let mut tets = Vec::new();
    for &(n, origin) in blocks {
        let first = x.len() as u32;
        let points = lattice(n, d, origin);
        let keys: Vec<[i64; 3]> = points
            .iter()
            .map(|p| ((*p - origin) / d).round().as_i64vec3().to_array())
            .collect();
        let block = crate::tetra::lattice_tetrahedra(&keys);
        tets.extend(block.into_iter().map(|t| t.map(|v| v + first)));
        x.extend(points);
    }
    (particles(params, &x, 0, Phase::Solid, -5.0), tets)
}

/// The solid of `tets` over the bed's particles, clusters grown.
pub(crate) fn solid_of(bed: &Bed, tets: Vec<crate::tetra::Tet>) -> crate::solid::Solid {
    crate::solid::Solid::new((&bed.p).into(), tets, &bed.params.materials)
}
