//! floe-core: the simulation engine of floe. It does no I/O.
//!
//! Units are SI: m, s, kg, Pa, and °C for temperatures.
//!
//! # The API
//! - **Build.** A [`Setup`]: [`Params`] (every default in
//!   `Params::default`, the material presets [`Material::water`] and
//!   [`Material::wax`]), [`LiquidBlock`]s and [`SolidBlock`]s of a
//!   [`Shape`], obstacle boxes. [`Setup::estimate`] says how big it
//!   would be, [`Setup::build`] samples it and makes the [`Simulation`];
//!   a setup it refuses gets a [`SetupError`] naming the [`Part`].
//! - **Step.** [`Simulation::advance`] runs a frame (s) in sub-steps and
//!   returns a [`FrameReport`], or [`Unstable`] saying what to change;
//!   [`Simulation::settle`] lets liquid come to rest before the first.
//! - **Read.** [`Simulation::particles`]: the [`Particles`]' arrays
//!   (position, velocity, temperature, [`Phase`], β, …) by index, with a
//!   stable `id` and [`Simulation::index_of`]; [`Simulation::measure`]
//!   ([`Measures`]), [`Simulation::solid_stats`] ([`SolidStats`]),
//!   [`Simulation::piece_labels`], [`Simulation::body_forces`] per
//!   [`Simulation::bodies`], the energy ledgers,
//!   [`Simulation::last_phase_changes`].
//! - **Control.** [`Controls`], what may change while it runs:
//!   [`Simulation::controls`], [`Simulation::set_controls`]
//!   (refused with a [`SetupError`] naming the part and field).
//! - **Save and restore.** [`Simulation::state`] lends a [`State`] that
//!   serde saves in any format; [`Simulation::restore`] takes one back
//!   ([`RestoreError`]) and the run goes on bit for bit.
//! - **Stage times.** [`FrameReport::times`]: [`StageTimes`], one per
//!   [`Stage`].
//!
//! # Features
//! All three are on by default; switched off, the frames are the same bit
//! for bit (a test runs both builds):
//! - `rayon` — the stages run on rayon's thread pool; without it, in
//!   order on the calling thread.
//! - `serde` — [`State`], [`Params`] and [`Controls`] derive serde's
//!   traits (checkpoints).
//! - `timing` — [`Simulation::set_timing`] can measure the stages' wall
//!   time (`std::time`; wasm32 has no clock).
//!
//! With `default-features = false` glam is the only dependency and the
//! engine calls no `std::time`, `std::thread` or `std::fs`. Beyond the
//! features, [`Simulation::set_refresh_density`] drops the density pass
//! that ends each `advance`, for a program that reads only positions.
//!
//! # One step
//! One step calls one stage per module, in the order of
//! `docs/design.md` §2 of the repository (the modules are private; the
//! repository's ARCHITECTURE.md maps them):
//!
//! 1. `neighbors` — uniform grid, CSR neighbour lists, Morton reordering
//! 2. `density` — SPH density with Akinci boundary particles (`boundary`)
//! 3. `heat` — conduction, air, held-temperature walls; the thermal state (`enthalpy`)
//! 4. `topology` — the solid's structure (`solid`: `tetra`, `clusters`) and β
//! 5. `sph` — non-pressure forces and the pressure solve (DFSPH or WCSPH)
//! 6. `shape_matching` — the solid's motion, `x_SM`, `v_SM`
//! 7. `integrate` — the blend of both motions and the container guard;
//!    `contact` — the solid against floor, walls, obstacles and other pieces
//!
//! References are cited by key (`[BK17]`, `[AIAT12]`, …); the full list is in
//! `docs/papers.md` of the repository.
//!
//! A cube of water falling beside a cube of ice, built without any scene file:
//! ```
//! use floe_core::*;
//!
//! let box_of = |min: [f32; 3], max: [f32; 3]| Shape::Box { min: min.into(), max: max.into() };
//! let setup = Setup {
//!     params: Params {
//!         particle_radius: 0.02, // m
//!         container_max: Vec3::new(0.4, 0.6, 0.4),
//!         ..Params::default() // water, 20 °C air, DFSPH, a closed box from the origin
//!     },
//!     liquids: vec![LiquidBlock {
//!         material: 0, // Params::materials[0]
//!         shape: box_of([0.2, 0.32, 0.12], [0.36, 0.48, 0.28]),
//!         temperature: 20.0,
//!         velocity: Vec3::ZERO,
//!         settle: 0.0,
//!     }],
//!     solids: vec![SolidBlock {
//!         material: 0,
//!         shape: box_of([0.0, 0.0, 0.0], [0.16, 0.16, 0.16]),
//!         temperature: -10.0,
//!         velocity: Vec3::ZERO,
//!         angular_velocity: Vec3::ZERO,
//!         pinned: false,
//!         pinned_region: None,
//!     }],
//!     obstacles: vec![],
//! };
//! let mut sim = setup.build(None).unwrap();
//! assert_eq!(sim.particles().len(), 2 * 4 * 4 * 4);
//! assert!(sim.solid_stats().tets > 0);
//! sim.advance(0.1).unwrap();
//! let p = sim.particles();
//! let falling = (0..p.len()).filter(|&i| p.phase[i] == Phase::Liquid);
//! assert!(falling.clone().all(|i| p.v[i].y < 0.0));
//! ```

#![warn(missing_docs)]

mod boundary;
#[cfg(feature = "timing")]
mod clock;
mod clusters;
mod contact;
mod controls;
mod density;
mod enthalpy;
mod heat;
mod integrate;
mod kernel;
mod neighbors;
mod par;
mod params;
mod particles;
mod reduce;
mod refusal;
mod rotation;
mod rows;
mod sampling;
mod setup;
mod shape_matching;
mod simulation;
mod solid;
mod sph;
mod step;
mod tetra;
mod timestep;
mod topology;
#[cfg(test)]
mod unit;

pub use boundary::{BodyKind, ContainerShape, Side, CONTAINER_BODIES};
pub use clusters::ClusterLimits;
pub use controls::{Controls, MaterialControls};
pub use enthalpy::{PhaseChange, ThermalMaterial};
pub use glam::Vec3;
pub use params::{
    ClusterKind, Coupling, DfsphParams, FluidMaterial, HeatMaterial, Material, Params, PhaseBlend,
    PressureSolver, SolidMaterial, WcsphParams, PRESETS,
};
pub use particles::{Particles, Phase};
pub use sampling::{Shape, TriMesh};
pub use setup::{
    Estimate, LiquidBlock, Part, Setup, SetupError, SolidBlock, MAX_CLUSTER, MAX_ITERATIONS,
    MAX_SETTLE,
};
pub use simulation::{
    FrameReport, Measures, RestoreError, Simulation, SolidStats, State, Unstable, UnstableReason,
    ESCAPING, ESCAPING_MIN,
};
pub use step::{Stage, StageTimes};
pub use timestep::Limit;

/// The engine's internals, for `floe bench` and the tests of the `floe`
/// crate: not API, no stability promised, off by default (the `bench`
/// feature). The one back door.
#[cfg(feature = "bench")]
#[doc(hidden)]
pub mod bench {
    pub use crate::boundary::{Boundary, CONTAINER_BODIES};
    pub use crate::heat::HeatKernel;
    pub use crate::kernel::CubicSpline;
    pub use crate::rotation::extract_rotation;
    pub use crate::sampling::Lattice;
    pub use crate::simulation::SETTLE_DAMPING;
    pub use crate::solid::Solid;
    pub use crate::step::{all_finite, StepReport};
    pub use crate::tetra::{Tet, CONNECTION};
    pub use crate::timestep::{heat_dt as heat_stable_dt, stable_dt};

    use crate::{Params, Particles, Simulation, Vec3};

    /// A simulation of particles and boundary made by hand (no `Setup`).
    pub fn simulation(
        params: Params,
        particles: Particles,
        boundary: Boundary,
        grid_min: Vec3,
        grid_max: Vec3,
    ) -> Simulation {
        Simulation::new(params, particles, boundary, grid_min, grid_max)
    }

    /// The particles, writable (positions, velocities, enthalpies set by a
    /// test). The arrays' lengths must not change.
    pub fn particles_mut(sim: &mut Simulation) -> &mut Particles {
        &mut sim.particles
    }

    /// The solid's structure.
    pub fn solid(sim: &Simulation) -> &Solid {
        &sim.solid
    }

    /// The boundary particles and bodies.
    pub fn boundary(sim: &Simulation) -> &Boundary {
        &sim.boundary
    }

    /// The parameters, writable without the controls' checks (a NaN
    /// behind their back). Changing a fixed one (the radius, the solver)
    /// leaves the kernels, grid and solid built for the old one.
    pub fn params_unchecked(sim: &mut Simulation) -> &mut Params {
        sim.params_unchecked()
    }

    /// The SPH kernel.
    pub fn kernel(sim: &Simulation) -> &CubicSpline {
        sim.kernel()
    }

    /// The heat stage's kernel.
    pub fn heat_kernel(sim: &Simulation) -> &HeatKernel {
        sim.heat_kernel()
    }

    /// One step of `dt` (s), as `Simulation::advance` takes it.
    pub fn step(sim: &mut Simulation, dt: f32) -> StepReport {
        sim.step(dt)
    }

    /// The solid of `tets` over the particles, clusters grown.
    pub fn set_tets(sim: &mut Simulation, tets: Vec<Tet>) {
        sim.set_tets(tets)
    }

    /// Stage 4's β of every particle, for the density ratios `ratio`.
    pub fn update_blend(sim: &mut Simulation, ratio: &[f32]) {
        let mut view = crate::topology::View::of(&mut sim.particles);
        crate::topology::update_blend(&mut view, &sim.params, &sim.solid, ratio);
    }

    /// Neighbours and densities again for the current positions.
    pub fn refresh_density(sim: &mut Simulation) {
        sim.refresh_density()
    }
}

/// Test builds count the bytes each thread allocates, for the tests that
/// a warm step or a solid's local change allocates nothing.
#[cfg(test)]
pub(crate) mod counting_alloc {
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;

    thread_local! {
        static BYTES: Cell<u64> = const { Cell::new(0) };
    }

    fn count(n: usize) {
        let _ = BYTES.try_with(|b| b.set(b.get() + n as u64));
    }

    struct Counting;

    // SAFETY: every call is passed on to the system allocator unchanged.
    unsafe impl GlobalAlloc for Counting {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            count(layout.size());
            unsafe { System.alloc(layout) }
        }
        unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
            count(layout.size());
            unsafe { System.alloc_zeroed(layout) }
        }
        unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
            count(new_size);
            unsafe { System.realloc(ptr, layout, new_size) }
        }
        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            unsafe { System.dealloc(ptr, layout) }
        }
    }

    #[global_allocator]
    static ALLOCATOR: Counting = Counting;

    /// Bytes this thread has allocated so far.
    pub fn bytes() -> u64 {
        BYTES.with(|b| b.get())
    }
}
