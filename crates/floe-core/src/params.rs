//! Resolved simulation parameters: what the engine needs, with units.
//!
//! Every default is defined here once: [`Params::default`] for the
//! simulation, [`Material::water`] and [`Material::wax`] for the built-in
//! materials. The scene layer (crate `floe`, its `scene` module) fills a scene
//! file's missing keys from them. The engine checks the values itself
//! (`Setup::check`, `Controls::check`: the rules of `refusal.rs`), and the
//! scene layer places its refusals at the file's keys.

use crate::enthalpy::ThermalMaterial;
use glam::Vec3;

/// A material's properties used by the liquid solver.
#[derive(Clone, Debug, PartialEq)]
pub struct FluidMaterial {
    /// Rest density (kg/m³), the same for both phases.
    pub density: f32,
    /// Dynamic viscosity (Pa·s).
    pub viscosity: f32,
    /// Surface tension σ of the liquid against air (N/m); 0 for none
    /// (`sph::surface_tension`).
    pub surface_tension: f32,
}

/// A material's thermal properties used by the heat stage.
#[derive(Clone, Debug, PartialEq)]
pub struct HeatMaterial {
    /// Specific heats, melting range, latent heat.
    pub state: ThermalMaterial,
    /// Thermal conductivity of the solid (W/(m·K)).
    pub conductivity_solid: f64,
    /// Thermal conductivity of the liquid (W/(m·K)).
    pub conductivity_liquid: f64,
}

/// How a solid particle's blend weight β follows its thermal state
/// (scene files: `"binary"`, `"continuous"`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum PhaseBlend {
    /// β = 0 while solid, 1 once liquid (water and ice).
    Binary,
    /// β rises from 0 at the solidus to 1 at the liquidus with the latent
    /// fraction (wax, lava: a viscoelastic middle).
    Continuous,
}

/// Which particles seed shape-matching clusters (scene files:
/// `"particle"`, `"tet"`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum ClusterKind {
    /// One cluster per solid particle (the paper's choice).
    Particle,
    /// One cluster per tetrahedron: more clusters, slightly stiffer, slower.
    Tet,
}

/// A material's properties used by the solid (shape matching, contact).
#[derive(Clone, Debug, PartialEq)]
pub struct SolidMaterial {
    /// Shape-matching stiffness α ∈ (0, 1]: the fraction of the gap to the
    /// goal closed per `Params::solid_substep` (the shape-matching stage, `shape_matching`).
    pub stiffness: f32,
    /// Cluster growth: layers of neighbour tets, min and max particles.
    pub clusters: crate::clusters::ClusterLimits,
    /// Where clusters are seeded: one per particle or one per tet.
    pub cluster_kind: ClusterKind,
    /// How a solid particle's β (its share of SPH motion) is set.
    pub blend: PhaseBlend,
    /// Rate (1/s) at which velocities relax towards each cluster's rigid
    /// motion: damps vibration, conserves linear and angular momentum.
    pub damping: f32,
    /// Coulomb friction coefficient of solid particles against walls,
    /// obstacles and other solid pieces.
    pub friction: f32,
    /// Blend β ∈ [0, 1] of the goals between the rotation (0) and the
    /// volume-preserving linear fit of the cluster (1) [MHTG05 §4.3]: softer,
    /// shearable solids. Linear goals do not conserve angular momentum.
    pub linear: f32,
    /// Plasticity [MHTG05 §4.4]: once a cluster's elastic strain
    /// `‖Rᵀ A − I‖` exceeds `plastic_yield`, its rest shape creeps towards
    /// the deformed one at `plastic_creep` (1/s), up to `plastic_max`
    /// strain. `plastic_creep = 0`: elastic.
    pub plastic_yield: f32,
    /// Creep rate (1/s) of the rest shape past `plastic_yield`.
    pub plastic_creep: f32,
    /// Largest plastic strain a rest shape takes on.
    pub plastic_max: f32,
    /// Rigid: each piece of the solid moves as one rigid body (the best
    /// rigid fit of the whole piece, `shape_matching`) instead of
    /// by its clusters; stiffness, damping and the deformation options do
    /// not apply. Melting and freezing change its pieces as they do any
    /// solid's.
    pub rigid: bool,
}

impl SolidMaterial {
    /// True when the goals need the cluster's linear fit.
    pub fn deforms(&self) -> bool {
        self.linear > 0.0 || self.plastic_creep > 0.0
    }
}

/// A material: what the liquid solver, the heat stage and the solid use of it.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// What the liquid solver uses: rest density, viscosity, surface tension.
    pub fluid: FluidMaterial,
    /// What the heat stage uses: conductivities, heat capacities, latent heat.
    pub heat: HeatMaterial,
    /// What the solid uses: stiffness, clusters, friction, plasticity.
    pub solid: SolidMaterial,
}

/// The names of the built-in materials ([`Material::preset`]).
pub const PRESETS: [&str; 2] = ["water", "wax"];

impl Material {
    /// Water and ice: melts at 0 °C, a stiff elastic solid.
    pub fn water() -> Self {
        Self {
            fluid: FluidMaterial {
                density: 1000.0,
                viscosity: 0.001,
                // Off until the surface model holds with ice (issue 26);
                // water's σ against air is 0.0756 N/m at 0 °C.
                surface_tension: 0.0,
            },
            heat: HeatMaterial {
                state: ThermalMaterial {
                    specific_heat_solid: 2100.0,
                    specific_heat_liquid: 4186.0,
                    solidus: 0.0,
                    liquidus: 0.0,
                    latent_heat: 334_000.0,
                },
                conductivity_solid: 2.2,
                conductivity_liquid: 0.6,
            },
            solid: SolidMaterial {
                stiffness: 1.0,
                clusters: crate::clusters::ClusterLimits {
                    depth: 2,
                    min: 8,
                    max: 64,
                },
                cluster_kind: ClusterKind::Particle,
                blend: PhaseBlend::Binary,
                damping: 400.0,
                friction: 0.5,
                linear: 0.0,
                plastic_yield: 0.0,
                plastic_creep: 0.0,
                plastic_max: 0.5,
                rigid: false,
            },
        }
    }

    /// A paraffin-like wax: softens between 48 and 62 °C, and keeps a dent
    /// (it creeps once strained by 5%).
    pub fn wax() -> Self {
        let water = Self::water();
        Self {
            fluid: FluidMaterial {
                density: 900.0,
                viscosity: 0.005,
                // Off as water's is; molten paraffin's σ is about
                // 0.027 N/m (n-alkanes of 20–24 carbons near their melting
                // points: Jasper 1972, J. Phys. Chem. Ref. Data 1, 841).
                surface_tension: 0.0,
            },
            heat: HeatMaterial {
                state: ThermalMaterial {
                    specific_heat_solid: 2100.0,
                    specific_heat_liquid: 2900.0,
                    solidus: 48.0,
                    liquidus: 62.0,
                    latent_heat: 200_000.0,
                },
                conductivity_solid: 0.24,
                conductivity_liquid: 0.18,
            },
            solid: SolidMaterial {
                stiffness: 0.6,
                blend: PhaseBlend::Continuous,
                plastic_yield: 0.05,
                plastic_creep: 0.5,
                ..water.solid
            },
        }
    }

    /// A built-in material by name (one of [`PRESETS`]).
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "water" => Some(Self::water()),
            "wax" => Some(Self::wax()),
            _ => None,
        }
    }
}

/// How the solid's motion and the liquid's are combined (paper §2.6;
/// scene files: `"blend"`, `"coupled"`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum Coupling {
    /// Eqs. (2)(3): SPH and shape matching from the same start state, blended
    /// per particle by β. The solid pushes the liquid; the liquid does not
    /// push the solid.
    Blend,
    /// The liquid pushes the solid too: the solid is a moving boundary in
    /// the pressure solve, as in blend mode, and its particles take the
    /// reaction of the liquid's pressure on them into shape matching
    /// (two-way coupling in the manner of Akinci et al. 2012). The paper's
    /// literal coupled mode (solid particles solved as liquid, shape
    /// matching from that result) blew up when an ice cube fell into water.
    Coupled,
}

/// The pressure solver, chosen by name in the scene.
#[derive(Clone, Debug, PartialEq)]
pub enum PressureSolver {
    /// Divergence-free SPH, Bender & Koschier 2015/2017 `[BK17]`.
    Dfsph(DfsphParams),
    /// Weakly compressible SPH with the Tait equation `[BT07]`: the simple reference.
    Wcsph(WcsphParams),
}

impl PressureSolver {
    /// The mean compression the density solve stops at (DFSPH), if any.
    pub fn density_tolerance(&self) -> Option<f32> {
        match self {
            PressureSolver::Dfsph(d) => Some(d.density_tolerance),
            PressureSolver::Wcsph(_) => None,
        }
    }

    /// The name used in scene files.
    pub fn name(&self) -> &'static str {
        match self {
            PressureSolver::Dfsph(_) => "dfsph",
            PressureSolver::Wcsph(_) => "wcsph",
        }
    }
}

/// DFSPH tolerances and iteration bounds.
#[derive(Clone, Debug, PartialEq)]
pub struct DfsphParams {
    /// Mean density error the density solve stops at (fraction; 0.0005 = 0.05%).
    pub density_tolerance: f32,
    /// Mean divergence error (density change per step, fraction) the
    /// divergence solve stops at.
    pub divergence_tolerance: f32,
    /// Fewest iterations of each solve.
    pub min_iterations: u32,
    /// Most iterations of each solve; a density solve that stops here
    /// above twice its tolerance is taken again with a shorter step.
    pub max_iterations: u32,
}

impl Default for DfsphParams {
    fn default() -> Self {
        // The tolerances of SPlisHSPlasH's DFSPH examples.
        Self {
            density_tolerance: 0.0005,
            divergence_tolerance: 0.001,
            min_iterations: 2,
            max_iterations: 100,
        }
    }
}

/// WCSPH stiffness.
#[derive(Clone, Debug, PartialEq)]
pub struct WcsphParams {
    /// Numerical speed of sound (m/s): the Tait stiffness is `ρ₀ c² / 7`.
    /// About ten times the fastest flow speed keeps density errors near 1%.
    pub speed_of_sound: f32,
}

/// Everything the engine needs besides the particles and boundaries.
#[derive(Clone, Debug)]
pub struct Params {
    /// Particle radius (m); spacing is `2 r`, kernel support `4 r`.
    pub particle_radius: f32,
    /// Gravity (m/s²).
    pub gravity: Vec3,
    /// The pressure solver of the liquid, with its settings.
    pub solver: PressureSolver,
    /// Materials, indexed by `Particles::material`.
    pub materials: Vec<Material>,
    /// How the solid and the liquid move together (the paper's two modes).
    pub coupling: Coupling,
    /// Shape-matching reference sub-step (s): the stiffness α is the gap
    /// closed per sub-step of this length whatever the time step, and steps
    /// longer than it are split (`shape_matching`).
    pub solid_substep: f32,
    /// Speed-up of every heat exchange (1 = physical time).
    pub thermal_time_scale: f64,
    /// Air temperature (°C).
    pub air_temperature: f64,
    /// Heat-transfer coefficient to the air (W/(m²·K)).
    pub air_heat_transfer: f64,
    /// Per boundary body (indexed like [`crate::Simulation::bodies`]): the temperature
    /// (°C) it is held at, or `None` for insulated.
    pub body_temperature: Vec<Option<f64>>,
    /// CFL number: `Δt ≤ cfl · spacing / max speed`.
    pub cfl: f32,
    /// Shortest time step (s): a run that needs a shorter one stops.
    pub dt_min: f32,
    /// Longest time step (s).
    pub dt_max: f32,
    /// Reorder particles along the Morton curve every this many steps.
    pub reorder_interval: u32,
    /// Liquid is kept inside `[container_min, container_max]` (m): the
    /// lower corner.
    pub container_min: Vec3,
    /// The container's upper corner (m).
    pub container_max: Vec3,
    /// True when the container has a lid (face at `max.y`).
    pub container_lid: bool,
    /// False: thermal-only mode, particles do not move.
    pub motion: bool,
    /// XSPH velocity smoothing ε (dimensionless, 0 = off): the numerical
    /// dissipation that lets a liquid come to rest at resolutions where
    /// water's physical viscosity is far too small to (see `sph::forces`).
    pub xsph: f32,
    /// Wall friction rate `k` (1/s, 0 = free slip): liquid next to a wall or
    /// obstacle is dragged towards rest at about `0.15 k` per second.
    pub wall_friction: f32,
}

impl Default for Params {
    /// Water in a closed metre cube at 20 °C air, particles of 1 cm, DFSPH
    /// at SPlisHSPlasH's tolerances, the solid coupled both ways: the
    /// defaults of every scene key.
    fn default() -> Self {
        Self {
            particle_radius: 0.01,
            gravity: Vec3::new(0.0, -9.81, 0.0),
            solver: PressureSolver::Dfsph(DfsphParams::default()),
            materials: vec![Material::water()],
            coupling: Coupling::Coupled,
            solid_substep: 0.002,
            thermal_time_scale: 1.0,
            air_temperature: 20.0,
            air_heat_transfer: 25.0,
            body_temperature: vec![None; 6],
            cfl: 0.4,
            dt_min: 1.0e-6,
            dt_max: 0.005,
            reorder_interval: 16,
            container_min: Vec3::ZERO,
            container_max: Vec3::ONE,
            container_lid: true,
            motion: true,
            xsph: 0.02,
            wall_friction: 0.0,
        }
    }
}

impl Params {
    /// Particle spacing (m).
    pub fn spacing(&self) -> f32 {
        2.0 * self.particle_radius
    }

    /// The box a solid particle's centre may occupy (m): the container
    /// shrunk by one radius on each face, open at the top without a lid
    /// (the contact stage holds solid particles in it).
    pub fn solid_region(&self) -> (Vec3, Vec3) {
        let r = Vec3::splat(self.particle_radius);
        let mut hi = self.container_max - r;
        if !self.container_lid {
            hi.y = f32::INFINITY;
        }
        (self.container_min + r, hi)
    }

    /// Kernel support radius (m).
    pub fn support(&self) -> f32 {
        4.0 * self.particle_radius
    }

    /// True when a material is rigid ([`SolidMaterial::rigid`]).
    pub fn has_rigid(&self) -> bool {
        self.materials.iter().any(|m| m.solid.rigid)
    }
}
