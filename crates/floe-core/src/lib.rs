//! floe-core: the simulation engine of floe. It does no I/O.
//!
//! Entry point: [`Simulation`], built from resolved [`Params`], the
//! [`Particles`] (sampled with [`sampling::Lattice`]) and the static
//! [`Boundary`]. [`Simulation::advance`] runs a frame in sub-steps; one step is
//! [`step::step`], which calls one stage per module in the order of the
//! project's DESIGN.md §2:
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
//! A cube of water falling into a box, built without any scene file:
//! ```
//! use floe_core::{sampling::Lattice, *};
//!
//! let r = 0.02; // particle radius (m)
//! let (min, max) = (Vec3::ZERO, Vec3::new(0.4, 0.6, 0.4));
//! let params = Params {
//!     particle_radius: r,
//!     container_min: min,
//!     container_max: max,
//!     ..Params::default() // water, 20 °C air, DFSPH
//! };
//! let mut particles = Particles::default();
//! let mass = 1000.0 * (2.0 * r).powi(3);
//! Lattice::new(min, max, r).box_points(Vec3::new(0.1, 0.3, 0.1), Vec3::new(0.3, 0.5, 0.3), |x| {
//!     particles.push(x, Vec3::ZERO, mass, 1000.0, 0, &params.materials[0].heat.state, 20.0, Phase::Liquid)
//! });
//! let kernel = CubicSpline::new(params.support());
//! let shape = ContainerShape { min, max, closed_top: true };
//! let margin = Vec3::splat(2.0 * params.support());
//! let boundary = Boundary::sample(&shape, &[], params.spacing(), &kernel, min - margin, max + margin);
//! let mut sim = Simulation::new(params, particles, boundary, min - margin, max + margin);
//! sim.advance(0.1).unwrap();
//! assert_eq!(sim.particles.len(), 4 * 4 * 4);
//! assert!(sim.particles.v.iter().all(|v| v.y < 0.0)); // falling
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
