//! The typed setup of a simulation — parameters, blocks of particles,
//! obstacles — and the one place blocks become particles and tetrahedra.
//!
//! A [`Setup`] is what a scene file describes once validated (the `floe`
//! crate's `scene` module makes one; an embedding program may write one
//! directly). [`Setup::build`] samples every block on the global lattice
//! ([`crate::sampling`]): solids first, each joined by its own tets
//! (lattice tets, or Delaunay tets of a point cloud), then liquids fill
//! around them; particles inside an obstacle are dropped. It samples the
//! container's and obstacles' boundary particles, checks the controls
//! ([`crate::controls`]) and lets the liquid blocks that ask for it settle.
//! Its errors name the block they are about ([`Part`]).

pub(crate) mod check;

pub use check::{MAX_CLUSTER, MAX_ITERATIONS, MAX_SETTLE};

use crate::boundary::{BodyKind, Boundary, ContainerShape};
use crate::kernel::CubicSpline;
use crate::params::Params;
use crate::particles::{Particles, Phase};
use crate::sampling::{Lattice, Shape};
use crate::simulation::Simulation;
use crate::tetra;
use glam::Vec3;
use std::collections::HashMap;

/// A block of solid particles, joined by its own tetrahedra.
#[derive(Clone, Debug)]
pub struct SolidBlock {
    /// Index into `Params::materials`.
    pub material: u16,
    /// Where its particles are (on the global lattice).
    pub shape: Shape,
    /// °C.
    pub temperature: f64,
    /// m/s.
    pub velocity: Vec3,
    /// rad/s, about the block's centre of mass.
    pub angular_velocity: Vec3,
    /// The whole block is held in place.
    pub pinned: bool,
    /// The block's particles inside this box `(min, max)` are held in place.
    pub pinned_region: Option<(Vec3, Vec3)>,
}

/// A block of liquid particles.
#[derive(Clone, Debug)]
pub struct LiquidBlock {
    /// Index into `Params::materials`.
    pub material: u16,
    /// Where its particles are (on the global lattice, around the solids).
    pub shape: Shape,
    /// °C.
    pub temperature: f64,
    /// m/s.
    pub velocity: Vec3,
    /// s: how long the block comes to rest before the run
    /// ([`Simulation::settle`]); 0 = it starts on the lattice.
    pub settle: f64,
}

/// Everything a simulation is built from.
#[derive(Clone, Debug, Default)]
pub struct Setup {
    /// Every parameter, materials included.
    pub params: Params,
    /// Static boxes `(min, max)` the liquid flows around, in the order of
    /// `Params::body_temperature`'s entries after the six container faces.
    pub obstacles: Vec<(Vec3, Vec3)>,
    /// The solid blocks, sampled first.
    pub solids: Vec<SolidBlock>,
    /// The liquid blocks, filling the lattice around the solids.
    pub liquids: Vec<LiquidBlock>,
}

/// What a [`SetupError`] is about.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum Part {
    /// `Setup::params`, but for its materials.
    Params,
    /// `Setup::params.materials[k]`.
    Material(usize),
    /// `Setup::obstacles[k]`.
    Obstacle(usize),
    /// `Setup::solids[k]`.
    Solid(usize),
    /// `Setup::liquids[k]`.
    Liquid(usize),
    /// A pinned region of `Setup::solids[k]`.
    PinnedRegion(usize),
    /// A boundary body's held temperature (`Params::body_temperature`).
    Body(BodyKind),
    /// The settling of the liquid blocks.
    Settle,
}

/// Why a setup cannot be built: the part it is about and what is wrong.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub struct SetupError {
    /// The part of the setup it is about.
    pub part: Part,
    /// The field of that part, named as in the engine's types
    /// (`"particle_radius"`, `"solver.density_tolerance"`,
    /// `"fluid.density"`, `"temperature"`, `"shape"`), when the error is
    /// about one.
    pub field: Option<&'static str>,
    /// What is wrong with it.
    pub reason: String,
}

impl std::fmt::Display for Part {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Part::Params => f.write_str("the parameters"),
            Part::Material(k) => write!(f, "material {k}"),
            Part::Obstacle(k) => write!(f, "obstacle {}", k + 1),
            Part::Solid(k) => write!(f, "solid block {}", k + 1),
            Part::Liquid(k) => write!(f, "liquid block {}", k + 1),
            Part::PinnedRegion(k) => write!(f, "the pinned region of solid block {}", k + 1),
            Part::Body(BodyKind::Floor) => f.write_str("the container's floor"),
            Part::Body(BodyKind::Wall(side)) => write!(f, "the container's {side:?} face"),
            Part::Body(BodyKind::Obstacle(k)) => write!(f, "obstacle {}", k + 1),
            Part::Settle => f.write_str("the settling liquid"),
        }
    }
}

impl std::fmt::Display for SetupError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.field {
            Some(field) => write!(f, "{}, {field}: {}", self.part, self.reason),
            None => write!(f, "{}: {}", self.part, self.reason),
        }
    }
}

impl std::error::Error for SetupError {}

/// Estimated size of a setup before anything is allocated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// Particles (an upper bound).
    pub particles: u64,
    /// Boundary particles of the container and obstacles (an upper bound).
    pub boundary: u64,
    /// Bytes of the whole simulation: particles with their neighbour lists
    /// and solver scratch, the solid's tets and clusters, boundary, grid.
    pub bytes: u64,
}

/// Bytes per liquid particle, all arrays and neighbour lists included
/// (about 30 liquid neighbours at 16 bytes a pair, plus the particle's own
/// arrays and solver scratch), rounded up.
const BYTES_PER_PARTICLE: u64 = 1200;

impl Setup {
    /// The global particle lattice of the container.
    pub(crate) fn lattice(&self) -> Lattice {
        let p = &self.params;
        Lattice::new(p.container_min, p.container_max, p.particle_radius)
    }

    /// The longest `settle` of the liquid blocks (s).
    pub fn settle_time(&self) -> f64 {
        self.liquids.iter().map(|b| b.settle).fold(0.0, f64::max)
    }

    /// How large the simulation would be, without sampling anything.
    pub fn estimate(&self) -> Estimate {
        let lattice = self.lattice();
        let spacing = self.params.spacing();
        let mut particles: u64 = 0;
        let mut solid_bytes: u64 = 0;
        for b in &self.liquids {
            particles = particles.saturating_add(b.shape.count_bound(&lattice));
        }
        for b in &self.solids {
            let bound = b.shape.count_bound(&lattice);
            let Some(m) = self.params.materials.get(b.material as usize) else {
                continue;
            };
            let m = &m.solid;
            // Clusters per particle (one per tet is about six) of up to
            // `max` members at 40 bytes each, and 200 bytes of tets.
            let per_particle = match m.cluster_kind {
                crate::ClusterKind::Tet => 6,
                crate::ClusterKind::Particle => 1,
            };
            let cluster = per_particle * m.clusters.max as u64 * 40;
            solid_bytes = solid_bytes.saturating_add(bound.saturating_mul(200 + cluster));
            particles = particles.saturating_add(bound);
        }
        let surface = |lo: Vec3, hi: Vec3| {
            let n = ((hi - lo) / spacing).ceil() + Vec3::ONE;
            (2.0 * (n.x * n.y + n.y * n.z + n.x * n.z)) as u64
        };
        // The container's faces are planes that run one particle radius
        // and one kernel support past its edges (`Boundary::sample`).
        let reach = Vec3::splat(0.5 * spacing + self.params.support());
        let (cmin, cmax) = (self.params.container_min, self.params.container_max);
        let boundary = self
            .obstacles
            .iter()
            .fold(surface(cmin - reach, cmax + reach), |t, &(lo, hi)| {
                t.saturating_add(surface(lo, hi))
            });
        let cells = crate::neighbors::Grid::cell_count(cmin, cmax, self.params.support());
        let bytes = particles
            .saturating_mul(BYTES_PER_PARTICLE)
            .saturating_add(solid_bytes)
            .saturating_add(boundary.saturating_mul(120))
            .saturating_add(cells.saturating_mul(8));
        Estimate {
            particles,
            boundary,
            bytes,
        }
    }

    /// The particles of every block, their tets, and per particle whether
    /// it settles.
    #[allow(clippy::type_complexity)]
    fn sample(&self) -> Result<(Particles, Vec<[u32; 4]>, Vec<bool>), SetupError> {
        let params = &self.params;
        let r = params.particle_radius;
        let lattice = self.lattice();
        let inside_obstacle = |p: Vec3| {
            let g = Vec3::splat(0.99 * r);
            self.obstacles
                .iter()
                .any(|&(lo, hi)| p.cmpgt(lo - g).all() && p.cmplt(hi + g).all())
        };
        let refuse = |part, reason: String| {
            Err(SetupError {
                part,
                field: None,
                reason,
            })
        };
        let nothing = format!(
            "the block gets no particles at particle_radius = {r} m (spacing {} m): make it at least one spacing wide on every axis or decrease particle_radius, and keep it out of obstacles and other blocks",
            params.spacing()
        );
        let mut particles = Particles::default();
        let mut taken: HashMap<[i64; 3], usize> = HashMap::new();
        let mut tets = Vec::new();
        for (k, b) in self.solids.iter().enumerate() {
            let material = &params.materials[b.material as usize];
            let rho0 = material.fluid.density;
            let mass = rho0 * params.spacing().powi(3);
            let points = b.shape.sample(&lattice);
            if let Shape::Points(cloud) = &b.shape {
                check_cloud(cloud, params.spacing()).map_err(|reason| SetupError {
                    part: Part::Solid(k),
                    field: Some("shape"),
                    reason,
                })?;
            }
            let mut keys = Vec::with_capacity(points.len());
            let mut kept = Vec::with_capacity(points.len());
            for p in points {
                if inside_obstacle(p) {
                    continue;
                }
                let key = lattice.key(p);
                // (Points of one cloud may share a nearest lattice point.)
                if let Some(&other) = taken.get(&key).filter(|&&other| other != k) {
                    return refuse(Part::Solid(k), format!("the block overlaps solid block {} (both claim the particle at {p}): move one of them; blocks may touch but not overlap", other + 1));
                }
                taken.insert(key, k);
                keys.push(key);
                kept.push(p);
            }
            if kept.is_empty() {
                return refuse(Part::Solid(k), nothing);
            }
            if let Some((lo, hi)) = b.pinned_region {
                if !kept.iter().any(|x| x.cmpge(lo).all() && x.cmple(hi).all()) {
                    return refuse(
                        Part::PinnedRegion(k),
                        "the pinned region holds none of the block's particles: move it over the part to hold".into(),
                    );
                }
            }
            let centre = kept.iter().sum::<Vec3>() / kept.len() as f32;
            let first = particles.len() as u32;
            for p in kept {
                let v = b.velocity + b.angular_velocity.cross(p - centre);
                particles.push(
                    p,
                    v,
                    mass,
                    rho0,
                    b.material,
                    &material.heat.state,
                    b.temperature,
                    Phase::Solid,
                );
                let held = b.pinned
                    || b.pinned_region
                        .is_some_and(|(lo, hi)| p.cmpge(lo).all() && p.cmple(hi).all());
                *particles.pinned.last_mut().unwrap() = held;
            }
            let block_tets = if matches!(b.shape, Shape::Points(_)) {
                tetra::delaunay_tetrahedra(
                    &particles.x[first as usize..],
                    tetra::CONNECTION * params.spacing(),
                    tetra::QUALITY,
                )
            } else {
                tetra::lattice_tetrahedra(&keys)
            };
            tets.extend(block_tets.into_iter().map(|t| t.map(|v| v + first)));
        }
        let mut settles = vec![false; particles.len()];
        for (k, b) in self.liquids.iter().enumerate() {
            let material = &params.materials[b.material as usize];
            let rho0 = material.fluid.density;
            let mass = rho0 * params.spacing().powi(3);
            let before = particles.len();
            for p in b.shape.sample(&lattice) {
                let key = lattice.key(p);
                if !inside_obstacle(p) && !taken.contains_key(&key) {
                    taken.insert(key, usize::MAX);
                    particles.push(
                        p,
                        b.velocity,
                        mass,
                        rho0,
                        b.material,
                        &material.heat.state,
                        b.temperature,
                        Phase::Liquid,
                    );
                }
            }
            if particles.len() == before {
                return refuse(Part::Liquid(k), nothing);
            }
            settles.resize(particles.len(), b.settle > 0.0);
        }
        Ok((particles, tets, settles))
    }

    /// Build the simulation, settling the liquid blocks that ask for it
    /// with `progress` told the settled time (s), or not settling at all
    /// for `None` (to check a setup without running it).
    pub fn build(&self, settle: Option<&mut dyn FnMut(f64)>) -> Result<Simulation, SetupError> {
        self.check()?;
        let (particles, tets, settles) = self.sample()?;
        let params = self.params.clone();
        let (cmin, cmax) = (params.container_min, params.container_max);
        let kernel = CubicSpline::new(params.support());
        let margin = Vec3::splat(2.0 * params.support());
        let shape = ContainerShape {
            min: cmin,
            max: cmax,
            closed_top: params.container_lid,
        };
        let boundary = Boundary::sample(
            &shape,
            &self.obstacles,
            params.spacing(),
            &kernel,
            cmin - margin,
            cmax + margin,
        );
        let mut sim = Simulation::new(params, particles, boundary, cmin - margin, cmax + margin);
        // The rules for what may change while running: the step at the
        // setup's own controls must be possible too.
        sim.set_controls(sim.controls())?;
        sim.set_tets(tets);
        let duration = self.settle_time();
        if let Some(progress) = settle.filter(|_| duration > 0.0) {
            sim.settle(duration, &settles, progress)
                .map_err(|e| SetupError {
                    part: Part::Settle,
                    field: None,
                    reason: format!("the liquid could not settle: {e}"),
                })?;
        }
        Ok(sim)
    }
}

/// Refuse a point cloud that is not as dense as the lattice: each point is
/// a particle of mass ρ d³.
fn check_cloud(points: &[Vec3], spacing: f32) -> Result<(), String> {
    if points.len() < 4 {
        return Err(format!(
            "the point cloud has {} points: a solid needs at least 4",
            points.len()
        ));
    }
    let near = median_nearest(points, spacing);
    if !(0.7 * spacing..=1.4 * spacing).contains(&near) {
        return Err(format!("the points are {near:.4} m apart (median nearest neighbour), but particles are {spacing} m apart: set particle_radius = {:.4} or scale the cloud by {:.3}", 0.5 * near, spacing / near));
    }
    Ok(())
}

/// The median nearest-neighbour distance of a point cloud (m), by a grid.
fn median_nearest(points: &[Vec3], spacing: f32) -> f32 {
    use crate::neighbors::{Grid, NeighborLists};
    let (mut lo, mut hi) = (points[0], points[0]);
    for p in points {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let h = 4.0 * spacing;
    let mut grid = Grid::new(lo - Vec3::splat(h), hi + Vec3::splat(h), h);
    grid.rebuild(points);
    let mut lists = NeighborLists::default();
    lists.build(points, &grid, h, true);
    let mut nearest: Vec<f32> = (0..points.len())
        .map(|i| {
            lists
                .of(i)
                .iter()
                .map(|&j| (points[i] - points[j as usize]).length())
                .fold(f32::INFINITY, f32::min)
        })
        .collect();
    nearest.sort_by(f32::total_cmp);
    nearest[nearest.len() / 2]
}
