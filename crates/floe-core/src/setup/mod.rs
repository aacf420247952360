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

mod check;

pub use crate::refusal::{Part, SetupError};

pub use check::{MAX_CLUSTER, MAX_ITERATIONS, MAX_SETTLE};

use crate::boundary::{Boundary, ContainerShape};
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
    /// ([`Simulation::settle`]); 0 = it starts on the lattice. A block
    /// that settles must have no free side: beside each of its particles
    /// (sideways and below) a wall, an obstacle, a solid or another block.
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

/// Bytes per member of a cluster (index, weight, rest offset, owner
/// entry), rounded up.
const BYTES_PER_MEMBER: u64 = 40;

/// Bytes of tets per solid particle (about six tets of four corners, with
/// their incidence rows and rest data), rounded up.
const BYTES_OF_TETS: u64 = 200;

/// Bytes per boundary particle (positions, volumes, body, lists).
const BYTES_PER_BOUNDARY: u64 = 120;

/// Bytes per cell of the neighbour grid (its offsets).
const BYTES_PER_CELL: u64 = 8;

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
            // `max` members each, and the particle's tets.
            let per_particle = match m.cluster_kind {
                crate::ClusterKind::Tet => 6,
                crate::ClusterKind::Particle => 1,
            };
            let cluster = per_particle * m.clusters.max as u64 * BYTES_PER_MEMBER;
            solid_bytes = solid_bytes.saturating_add(bound.saturating_mul(BYTES_OF_TETS + cluster));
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
            .saturating_add(boundary.saturating_mul(BYTES_PER_BOUNDARY))
            .saturating_add(cells.saturating_mul(BYTES_PER_CELL));
        Estimate {
            particles,
            boundary,
            bytes,
        }
    }

    /// The particles of every block, their tets, and per particle whether
    /// it settles: the solid blocks first, in order, then the liquid
    /// blocks, each on the lattice points no earlier block took.
    #[allow(clippy::type_complexity)]
    fn sample(&self) -> Result<(Particles, Vec<[u32; 4]>, Vec<bool>), SetupError> {
        let mut s = Sampling {
            setup: self,
            lattice: self.lattice(),
            particles: Particles::default(),
            taken: HashMap::new(),
            tets: Vec::new(),
        };
        for k in 0..self.solids.len() {
            s.solid(k)?;
        }
        let mut settles = vec![false; s.particles.len()];
        let mut blocks = Vec::with_capacity(self.liquids.len());
        for k in 0..self.liquids.len() {
            let first = s.particles.len();
            s.liquid(k)?;
            settles.resize(s.particles.len(), self.liquids[k].settle > 0.0);
            blocks.push(first..s.particles.len());
        }
        for (k, range) in blocks.into_iter().enumerate() {
            if self.liquids[k].settle > 0.0 {
                s.held_in(k, range)?;
            }
        }
        Ok((s.particles, s.tets, settles))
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

/// The sampling of a setup's blocks ([`Setup::sample`]): the particles so
/// far, and which block took each lattice point (`usize::MAX`: a liquid).
struct Sampling<'a> {
    setup: &'a Setup,
    lattice: Lattice,
    particles: Particles,
    taken: HashMap<[i64; 3], usize>,
    tets: Vec<[u32; 4]>,
}

impl Sampling<'_> {
    /// Whether `p` lies in an obstacle (or within 0.99 r of one).
    fn inside_obstacle(&self, p: Vec3) -> bool {
        let g = Vec3::splat(0.99 * self.setup.params.particle_radius);
        (self.setup.obstacles.iter())
            .any(|&(lo, hi)| p.cmpgt(lo - g).all() && p.cmplt(hi + g).all())
    }

    /// The refusal of block `part`, which got no particles.
    fn nothing(&self, part: Part) -> SetupError {
        let params = &self.setup.params;
        SetupError {
            part,
            field: None,
            reason: format!(
                "the block gets no particles at particle_radius = {} m (spacing {} m): make it at least one spacing wide on every axis or decrease particle_radius, and keep it out of obstacles and other blocks",
                params.particle_radius,
                params.spacing()
            ),
        }
    }

    /// Solid block `k`: its particles (on points no other solid block
    /// takes), their velocities and pins, and its tets.
    fn solid(&mut self, k: usize) -> Result<(), SetupError> {
        let params = &self.setup.params;
        let b = &self.setup.solids[k];
        let refuse = |part, reason: String| {
            Err(SetupError {
                part,
                field: None,
                reason,
            })
        };
        let material = &params.materials[b.material as usize];
        let rho0 = material.fluid.density;
        let mass = rho0 * params.spacing().powi(3);
        let points = b.shape.sample(&self.lattice);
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
            if self.inside_obstacle(p) {
                continue;
            }
            let key = self.lattice.key(p);
            // (Points of one cloud may share a nearest lattice point.)
            if let Some(&other) = self.taken.get(&key).filter(|&&other| other != k) {
                return refuse(Part::Solid(k), format!("the block overlaps solid block {} (both claim the particle at {p}): move one of them; blocks may touch but not overlap", other + 1));
            }
            self.taken.insert(key, k);
            keys.push(key);
            kept.push(p);
        }
        if kept.is_empty() {
            return Err(self.nothing(Part::Solid(k)));
        }
        let in_region = |x: &Vec3| {
            b.pinned_region
                .is_some_and(|(lo, hi)| x.cmpge(lo).all() && x.cmple(hi).all())
        };
        if b.pinned_region.is_some() && !kept.iter().any(in_region) {
            return refuse(
                Part::PinnedRegion(k),
                "the pinned region holds none of the block's particles: move it over the part to hold".into(),
            );
        }
        let centre = kept.iter().sum::<Vec3>() / kept.len() as f32;
        let first = self.particles.len() as u32;
        for p in kept {
            let v = b.velocity + b.angular_velocity.cross(p - centre);
            self.particles.push(
                p,
                v,
                mass,
                rho0,
                b.material,
                &material.heat.state,
                b.temperature,
                Phase::Solid,
            );
            *self.particles.pinned.last_mut().unwrap() = b.pinned || in_region(&p);
        }
        let block_tets = if matches!(b.shape, Shape::Points(_)) {
            tetra::delaunay_tetrahedra(
                &self.particles.x[first as usize..],
                tetra::CONNECTION * params.spacing(),
                tetra::QUALITY,
            )
        } else {
            tetra::lattice_tetrahedra(&keys)
        };
        (self.tets).extend(block_tets.into_iter().map(|t| t.map(|v| v + first)));
        Ok(())
    }

    /// Refuse settling liquid block `k` (its particles `range`) if it
    /// could flow out while it settles: every lattice point beside its
    /// particles (sideways and below) must be past the container's walls,
    /// in an obstacle, or taken by a block. Settling holds the solids and
    /// the liquid that does not settle, so liquid standing around a cube
    /// may settle too; a block with a free side would spread over the
    /// floor before the run starts.
    fn held_in(&self, k: usize, range: std::ops::Range<usize>) -> Result<(), SetupError> {
        const BESIDE: [([i64; 3], &str); 5] = [
            ([-1, 0, 0], "-x"),
            ([1, 0, 0], "+x"),
            ([0, 0, -1], "-z"),
            ([0, 0, 1], "+z"),
            ([0, -1, 0], "lower"),
        ];
        for &x in &self.particles.x[range] {
            let key = self.lattice.key(x);
            for (step, side) in BESIDE {
                let next = [key[0] + step[0], key[1] + step[1], key[2] + step[2]];
                let Some(p) = self.lattice.point_of(next) else {
                    continue;
                };
                if self.taken.contains_key(&next) || self.inside_obstacle(p) {
                    continue;
                }
                return Err(SetupError {
                    part: Part::Liquid(k),
                    field: Some("settle"),
                    reason: format!(
                        "the block would flow out while it settles: nothing holds its particle at {x} on its {side} side: fill that side with liquid, a solid or an obstacle, or remove settle"
                    ),
                });
            }
        }
        Ok(())
    }

    /// Liquid block `k`: its particles on the points no block took.
    fn liquid(&mut self, k: usize) -> Result<(), SetupError> {
        let params = &self.setup.params;
        let b = &self.setup.liquids[k];
        let material = &params.materials[b.material as usize];
        let rho0 = material.fluid.density;
        let mass = rho0 * params.spacing().powi(3);
        let before = self.particles.len();
        for p in b.shape.sample(&self.lattice) {
            let key = self.lattice.key(p);
            if !self.inside_obstacle(p) && !self.taken.contains_key(&key) {
                self.taken.insert(key, usize::MAX);
                self.particles.push(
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
        if self.particles.len() == before {
            return Err(self.nothing(Part::Liquid(k)));
        }
        Ok(())
    }
}
