//! floe-core: the simulation engine of floe. It does no I/O.
//!
//! Entry point: a [`Setup`] (parameters with their defaults in
//! [`Params::default`], the material presets [`Material::water`] and
//! [`Material::wax`], blocks of particles, obstacles), whose
//! [`Setup::build`] samples the blocks and makes the [`Simulation`].
//! [`Simulation::advance`] runs a frame in sub-steps; one step is
//! [`step::step`], which calls one stage per module in the order of the
//! project's docs/design.md §2:
//!
//! 1. [`neighbors`] — uniform grid, CSR neighbour lists, Morton reordering
//! 2. [`density`] — SPH density with Akinci boundary particles ([`boundary`])
//! 3. [`heat`] — conduction, air, held-temperature walls; the thermal state ([`enthalpy`])
//! 4. [`topology`] — the solid's structure ([`solid`]: [`tetra`], [`clusters`]) and β
//! 5. [`sph`] — non-pressure forces and the pressure solve ([`sph::dfsph`] or [`sph::wcsph`])
//! 6. [`shape_matching`] — the solid's motion, `x_SM`, `v_SM`
//! 7. [`integrate`] — the blend of both motions and the container guard;
//!    [`contact`] — the solid against floor, walls, obstacles and other pieces
//!
//! References are cited by key ([BK17], [AIAT12], …); the full list is in
//! `docs/papers.md` of the repository.
//!
//! Units are SI: m, s, kg, Pa, and °C for temperatures.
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
//! assert_eq!(sim.particles.len(), 2 * 4 * 4 * 4);
//! assert!(sim.solid_stats().tets > 0);
//! sim.advance(0.1).unwrap();
//! let falling = (0..sim.particles.len()).filter(|&i| sim.particles.phase[i] == Phase::Liquid);
//! assert!(falling.clone().all(|i| sim.particles.v[i].y < 0.0));
//! ```

pub mod boundary;
pub mod clusters;
pub mod contact;
pub mod controls;
pub mod density;
pub mod enthalpy;
pub mod heat;
pub mod integrate;
pub mod kernel;
pub mod neighbors;
pub mod params;
pub mod particles;
pub mod reduce;
pub mod rows;
pub mod sampling;
pub mod setup;
pub mod shape_matching;
mod simulation;
pub mod solid;
pub mod sph;
pub mod step;
pub mod tetra;
pub mod timestep;
pub mod topology;

pub use boundary::{BodyKind, Boundary, ContainerShape, Side};
pub use controls::{ControlError, Controls, MaterialControls};
pub use enthalpy::ThermalMaterial;
pub use glam::Vec3;
pub use kernel::CubicSpline;
pub use params::{
    ClusterKind, Coupling, DfsphParams, FluidMaterial, HeatMaterial, Material, Params, PhaseBlend,
    PressureSolver, SolidMaterial, WcsphParams, PRESETS,
};
pub use particles::{Particles, Phase};
pub use sampling::{Shape, TriMesh};
pub use setup::{LiquidBlock, Part, Setup, SetupError, SolidBlock};
pub use simulation::{
    FrameReport, Measures, Simulation, SolidStats, State, Unstable, UnstableReason, ESCAPING,
    ESCAPING_MIN,
};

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
