//! Scene files (TOML): the file's own shape, its validation, and the
//! resolved scene the engine is built from.
//!
//! [`SceneFile`] mirrors the file key for key (`deny_unknown_fields`
//! everywhere, so a misspelt key is an error that lists the valid ones;
//! choices are enums, so a wrong one is an error that lists the right ones,
//! with its line and column). [`resolve`] validates it in one pass into a
//! [`Scene`]: the file with every default filled in — it serialises back
//! to a complete `scene.toml` that parses to the same scene — and the
//! engine's typed [`Setup`], meshes read, blocks placed. Every default comes
//! from the core ([`Params::default`], the material presets
//! [`Material::preset`]) except the file's own (frame_rate, frames,
//! threads, max_steps_per_frame, the output format, a solid block's
//! temperature, WCSPH's speed of sound). [`build`]
//! hands the setup to the core, which samples the blocks and builds the
//! [`floe_core::Simulation`]. The reference of every key, with units, is in
//! docs/scenes.md ("Scene files").

use crate::mesh::{self, Mesh};
use floe_core::ClusterLimits;
use floe_core::{
    ClusterKind, Coupling, DfsphParams, FluidMaterial, HeatMaterial, LiquidBlock as LiquidSpec,
    Material, Params, Part, PhaseBlend, PressureSolver, Setup, Shape, Simulation,
    SolidBlock as SolidSpec, SolidMaterial, ThermalMaterial, Vec3, WcsphParams, PRESETS,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

/// Longest a liquid block may settle before the run (s).
pub const MAX_SETTLE: f64 = 60.0;

/// The embedded default scene (`floe` with no scene file).
pub const DEFAULT_SCENE: &str = include_str!("../scenes/melting_cube.toml");

/// A scene file as written (after [`resolve`]: with every default filled in).
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    #[serde(default)]
    pub simulation: SimulationSection,
    #[serde(default)]
    pub thermal: ThermalSection,
    pub container: ContainerSection,
    #[serde(default)]
    pub air: AirSection,
    #[serde(default)]
    pub materials: BTreeMap<String, MaterialSection>,
    #[serde(default)]
    pub liquid: Vec<LiquidBlock>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub solid: Vec<SolidBlock>,
    #[serde(default)]
    pub obstacle: Vec<Obstacle>,
    #[serde(default)]
    pub output: OutputSection,
    /// `[render]`: the camera of `floe render`.
    #[serde(default)]
    pub render: crate::render::RenderSettings,
}

/// `[simulation]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulationSection {
    /// m; spacing is twice this, kernel support four times.
    pub particle_radius: f32,
    /// Written frames per simulated second.
    pub frame_rate: f64,
    /// Frames after the initial one.
    pub frames: u32,
    /// m/s².
    pub gravity: [f32; 3],
    pub solver: Solver,
    /// false: thermal-only, particles stay where they are.
    pub motion: bool,
    /// DFSPH: mean density error to stop at (fraction).
    pub density_tolerance: f32,
    /// DFSPH: mean divergence error (per step, fraction) to stop at.
    pub divergence_tolerance: f32,
    pub min_iterations: u32,
    pub max_iterations: u32,
    /// WCSPH: m/s; default 10 √(2 |g| H), H the container height.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub speed_of_sound: Option<f32>,
    /// Δt ≤ cfl · spacing / max speed.
    pub cfl: f32,
    /// s.
    pub dt_min: f32,
    /// s.
    pub dt_max: f32,
    /// Worker threads; 0 = one per core.
    pub threads: usize,
    /// Reorder particles along a Morton curve every this many steps (0 = never).
    pub reorder_interval: u32,
    /// XSPH velocity smoothing ε (dimensionless, 0 = off).
    pub xsph: f32,
    /// Wall friction rate (1/s, 0 = free-slip walls).
    pub wall_friction: f32,
    /// Refuse a scene whose heat conduction alone would need more time
    /// steps than this per frame.
    pub max_steps_per_frame: u32,
    /// "blend" (paper eqs. (2)(3): the solid pushes the liquid) or
    /// "coupled" (the liquid pushes the solid too).
    pub coupling: Coupling,
    /// s: shape matching's reference sub-step; stiffness is per sub-step.
    pub solid_substep: f32,
}

/// `solver`: the pressure solver.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Solver {
    /// Divergence-free SPH (the default).
    Dfsph,
    /// Weakly compressible SPH.
    Wcsph,
}

impl Default for SimulationSection {
    /// The core's defaults ([`Params::default`]), and the run's own.
    fn default() -> Self {
        let p = Params::default();
        let d = DfsphParams::default();
        Self {
            particle_radius: p.particle_radius,
            frame_rate: 30.0,
            frames: 150,
            gravity: p.gravity.into(),
            solver: Solver::Dfsph,
            motion: p.motion,
            density_tolerance: d.density_tolerance,
            divergence_tolerance: d.divergence_tolerance,
            min_iterations: d.min_iterations,
            max_iterations: d.max_iterations,
            speed_of_sound: None,
            cfl: p.cfl,
            dt_min: p.dt_min,
            dt_max: p.dt_max,
            threads: 0,
            reorder_interval: p.reorder_interval,
            xsph: p.xsph,
            wall_friction: p.wall_friction,
            max_steps_per_frame: 10_000,
            coupling: p.coupling,
            solid_substep: p.solid_substep,
        }
    }
}

/// `[thermal]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ThermalSection {
    /// > 1 speeds up every heat exchange by this factor.
    pub time_scale: f64,
}

impl Default for ThermalSection {
    fn default() -> Self {
        Self {
            time_scale: Params::default().thermal_time_scale,
        }
    }
}

/// `[container]`.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ContainerSection {
    /// m: the region the liquid may occupy.
    pub min: [f32; 3],
    pub max: [f32; 3],
    /// true: no lid.
    #[serde(default)]
    pub open_top: bool,
    /// °C: the floor held at this temperature (a hot plate); absent: insulated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub floor_temperature: Option<f64>,
    /// °C: the side walls and lid held at this temperature; absent: insulated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub walls_temperature: Option<f64>,
    /// °C: one face held at a temperature, overriding `walls_temperature`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x_min_temperature: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x_max_temperature: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub z_min_temperature: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub z_max_temperature: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lid_temperature: Option<f64>,
}

impl ContainerSection {
    /// The temperature each container face is held at, in the order of
    /// `floe_core::CONTAINER_BODIES`.
    pub fn face_temperatures(&self) -> [Option<f64>; 6] {
        let w = self.walls_temperature;
        [
            self.x_min_temperature.or(w),
            self.x_max_temperature.or(w),
            self.floor_temperature,
            self.lid_temperature.or(w),
            self.z_min_temperature.or(w),
            self.z_max_temperature.or(w),
        ]
    }
}

/// `[air]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct AirSection {
    /// °C.
    pub temperature: f64,
    /// W/(m²·K).
    pub heat_transfer: f64,
}

impl Default for AirSection {
    fn default() -> Self {
        let p = Params::default();
        Self {
            temperature: p.air_temperature,
            heat_transfer: p.air_heat_transfer,
        }
    }
}

/// `[materials.NAME]`: every key optional on top of a preset.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MaterialSection {
    /// The preset the other keys override; defaults to the table's name.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub preset: Option<String>,
    pub density: Option<f32>,
    pub specific_heat_solid: Option<f64>,
    pub specific_heat_liquid: Option<f64>,
    pub conductivity_solid: Option<f64>,
    pub conductivity_liquid: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub melting_point: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub solidus: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub liquidus: Option<f64>,
    pub latent_heat: Option<f64>,
    pub viscosity: Option<f32>,
    /// "binary" (water) or "continuous" (wax).
    pub phase_blend: Option<PhaseBlend>,
    pub stiffness: Option<f32>,
    pub cluster_depth: Option<u32>,
    pub cluster_min: Option<u32>,
    pub cluster_max: Option<u32>,
    /// "particle" (one cluster per particle) or "tet" (one per tetrahedron).
    pub clusters: Option<ClusterKind>,
    /// 1/s: relaxation towards each cluster's rigid motion.
    pub damping: Option<f32>,
    /// Coulomb friction coefficient of the solid on walls and other pieces.
    pub friction: Option<f32>,
    /// 0 = rigid goals … 1 = volume-preserving linear goals.
    pub linear_deformation: Option<f32>,
    /// Plasticity: elastic strain at which the rest shape starts to creep.
    pub plastic_yield: Option<f32>,
    /// Plasticity: creep rate (1/s); 0 = elastic.
    pub plastic_creep: Option<f32>,
    /// Plasticity: largest plastic strain.
    pub plastic_max: Option<f32>,
    /// Each piece moves as one rigid body (stiffness, damping and the
    /// deformation keys do not apply).
    pub rigid: Option<bool>,
}

impl MaterialSection {
    /// A built-in material ([`Material::preset`]), every key set.
    pub fn preset(name: &str) -> Option<Self> {
        Material::preset(name).map(|m| Self::of(&m))
    }

    /// The keys of a core material, every one set.
    pub fn of(m: &Material) -> Self {
        let (f, h, s) = (&m.fluid, &m.heat, &m.solid);
        let t = &h.state;
        let (melting_point, solidus, liquidus) = if t.solidus == t.liquidus {
            (Some(t.solidus), None, None)
        } else {
            (None, Some(t.solidus), Some(t.liquidus))
        };
        Self {
            preset: None,
            density: Some(f.density),
            specific_heat_solid: Some(t.specific_heat_solid),
            specific_heat_liquid: Some(t.specific_heat_liquid),
            conductivity_solid: Some(h.conductivity_solid),
            conductivity_liquid: Some(h.conductivity_liquid),
            melting_point,
            solidus,
            liquidus,
            latent_heat: Some(t.latent_heat),
            viscosity: Some(f.viscosity),
            phase_blend: Some(s.blend),
            stiffness: Some(s.stiffness),
            cluster_depth: Some(s.clusters.depth),
            cluster_min: Some(s.clusters.min),
            cluster_max: Some(s.clusters.max),
            clusters: Some(s.cluster_kind),
            damping: Some(s.damping),
            friction: Some(s.friction),
            linear_deformation: Some(s.linear),
            plastic_yield: Some(s.plastic_yield),
            plastic_creep: Some(s.plastic_creep),
            plastic_max: Some(s.plastic_max),
            rigid: Some(s.rigid),
        }
    }

    /// The core material of a resolved section (every key set; see
    /// [`validate_material`]).
    fn material(&self) -> Material {
        let set = "a resolved material has every key";
        let (solidus, liquidus) = match self.melting_point {
            Some(t) => (t, t),
            None => (self.solidus.expect(set), self.liquidus.expect(set)),
        };
        Material {
            fluid: FluidMaterial {
                density: self.density.expect(set),
                viscosity: self.viscosity.expect(set),
            },
            heat: HeatMaterial {
                state: ThermalMaterial {
                    specific_heat_solid: self.specific_heat_solid.expect(set),
                    specific_heat_liquid: self.specific_heat_liquid.expect(set),
                    solidus,
                    liquidus,
                    latent_heat: self.latent_heat.expect(set),
                },
                conductivity_solid: self.conductivity_solid.expect(set),
                conductivity_liquid: self.conductivity_liquid.expect(set),
            },
            solid: SolidMaterial {
                stiffness: self.stiffness.expect(set),
                clusters: ClusterLimits {
                    depth: self.cluster_depth.expect(set),
                    min: self.cluster_min.expect(set),
                    max: self.cluster_max.expect(set),
                },
                cluster_kind: self.clusters.expect(set),
                blend: self.phase_blend.expect(set),
                damping: self.damping.expect(set),
                friction: self.friction.expect(set),
                linear: self.linear_deformation.expect(set),
                plastic_yield: self.plastic_yield.expect(set),
                plastic_creep: self.plastic_creep.expect(set),
                plastic_max: self.plastic_max.expect(set),
                rigid: self.rigid.expect(set),
            },
        }
    }

    /// The keys a material without a preset must give (a melting point,
    /// or a solidus and a liquidus, for the phase change).
    fn missing_keys(&self) -> Vec<&'static str> {
        let mut missing = Vec::new();
        let given = [
            ("density", self.density.is_some()),
            ("specific_heat_solid", self.specific_heat_solid.is_some()),
            ("specific_heat_liquid", self.specific_heat_liquid.is_some()),
            ("conductivity_solid", self.conductivity_solid.is_some()),
            ("conductivity_liquid", self.conductivity_liquid.is_some()),
            ("latent_heat", self.latent_heat.is_some()),
            ("viscosity", self.viscosity.is_some()),
            ("phase_blend", self.phase_blend.is_some()),
            ("stiffness", self.stiffness.is_some()),
            ("cluster_depth", self.cluster_depth.is_some()),
            ("cluster_min", self.cluster_min.is_some()),
            ("cluster_max", self.cluster_max.is_some()),
            ("clusters", self.clusters.is_some()),
            ("damping", self.damping.is_some()),
            ("friction", self.friction.is_some()),
            ("linear_deformation", self.linear_deformation.is_some()),
            ("plastic_yield", self.plastic_yield.is_some()),
            ("plastic_creep", self.plastic_creep.is_some()),
            ("plastic_max", self.plastic_max.is_some()),
            (
                "melting_point (or solidus and liquidus)",
                self.melting_point.is_some() || (self.solidus.is_some() && self.liquidus.is_some()),
            ),
        ];
        for (key, ok) in given {
            if !ok {
                missing.push(key);
            }
        }
        missing
    }

    /// `self` with every unset key taken from `base`.
    fn over(self, base: Self) -> Self {
        macro_rules! pick {
            ($($f:ident),*) => { Self { preset: None, $($f: self.$f.or(base.$f)),* } };
        }
        pick!(
            density,
            specific_heat_solid,
            specific_heat_liquid,
            conductivity_solid,
            conductivity_liquid,
            melting_point,
            solidus,
            liquidus,
            latent_heat,
            viscosity,
            phase_blend,
            stiffness,
            cluster_depth,
            cluster_min,
            cluster_max,
            clusters,
            damping,
            friction,
            linear_deformation,
            plastic_yield,
            plastic_creep,
            plastic_max,
            rigid
        )
    }
}

/// A box `{ min, max }` (m).
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BoxShape {
    pub min: [f32; 3],
    pub max: [f32; 3],
}

/// A sphere `{ center, radius }` (m).
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SphereShape {
    pub center: [f32; 3],
    pub radius: f32,
}

/// `[[liquid]]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LiquidBlock {
    #[serde(default = "default_material")]
    pub material: String,
    #[serde(rename = "box", skip_serializing_if = "Option::is_none")]
    pub box_: Option<BoxShape>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sphere: Option<SphereShape>,
    /// °C.
    #[serde(default = "default_temperature")]
    pub temperature: f64,
    /// m/s.
    #[serde(default)]
    pub velocity: [f32; 3],
    /// s: let the block come to rest before the run starts
    /// (`floe_core::Simulation::settle`); 0 = start on the lattice. Blocks
    /// that settle do so together, for the longest `settle` of any block.
    #[serde(default)]
    pub settle: f64,
}

/// A cylinder `{ center, radius, height, axis }` (m); `axis` defaults to +y.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CylinderShape {
    pub center: [f32; 3],
    pub radius: f32,
    pub height: f32,
    #[serde(default = "default_axis")]
    pub axis: [f32; 3],
}

fn default_axis() -> [f32; 3] {
    [0.0, 1.0, 0.0]
}

/// A closed triangle mesh file `{ file, scale, offset }`: vertices are
/// scaled, then offset (m). A relative path is relative to the scene file.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MeshShape {
    pub file: String,
    #[serde(default = "default_scale")]
    pub scale: f32,
    #[serde(default)]
    pub offset: [f32; 3],
}

fn default_scale() -> f32 {
    1.0
}

/// `[[solid]]`: a block of solid particles joined by its own tetrahedra.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SolidBlock {
    #[serde(default = "default_material")]
    pub material: String,
    #[serde(rename = "box", skip_serializing_if = "Option::is_none")]
    pub box_: Option<BoxShape>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sphere: Option<SphereShape>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cylinder: Option<CylinderShape>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mesh: Option<MeshShape>,
    /// A point cloud (the vertices of an OBJ or PLY file, scaled then
    /// offset): one particle per point, joined by Delaunay tetrahedra.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub points: Option<MeshShape>,
    /// °C; default 10 °C below the material's solidus.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub temperature: Option<f64>,
    /// m/s.
    #[serde(default)]
    pub velocity: [f32; 3],
    /// rad/s, about the block's centre of mass.
    #[serde(default)]
    pub angular_velocity: [f32; 3],
    /// The whole block is held in place.
    #[serde(default)]
    pub pinned: bool,
    /// The block's particles inside this box are held in place.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pinned_region: Option<BoxShape>,
}

impl SolidBlock {
    /// The shapes given, by key.
    fn shapes(&self) -> Vec<&'static str> {
        let mut v = Vec::new();
        if self.box_.is_some() {
            v.push("box");
        }
        if self.sphere.is_some() {
            v.push("sphere");
        }
        if self.cylinder.is_some() {
            v.push("cylinder");
        }
        if self.mesh.is_some() {
            v.push("mesh");
        }
        if self.points.is_some() {
            v.push("points");
        }
        v
    }
}

fn default_material() -> String {
    "water".into()
}

fn default_temperature() -> f64 {
    20.0
}

/// `[[obstacle]]`: a static box the liquid flows around.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    #[serde(rename = "box")]
    pub box_: BoxShape,
    /// °C when held at a temperature; absent: insulated.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub temperature: Option<f64>,
}

/// `[output]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSection {
    /// Frame formats: "vtu" and/or "ply".
    pub format: Vec<Format>,
    /// `[output.surface]`: surface meshes of the liquid and the solid.
    pub surface: crate::surface::SurfaceSettings,
}

/// A frame format of `[output] format`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Format {
    /// VTK unstructured grid (ParaView), with a `frames.pvd` series.
    Vtu,
    /// Binary PLY point clouds (Blender, Houdini).
    Ply,
}

impl std::str::FromStr for Format {
    type Err = String;

    /// `"vtu"` or `"ply"`; the text itself when it is neither.
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "vtu" => Ok(Format::Vtu),
            "ply" => Ok(Format::Ply),
            _ => Err(s.to_string()),
        }
    }
}

impl Default for OutputSection {
    fn default() -> Self {
        Self {
            format: vec![Format::Vtu],
            surface: Default::default(),
        }
    }
}

/// A validated scene: the file with every default filled in, and the
/// engine's setup it describes.
#[derive(Clone, Debug)]
pub struct Scene {
    pub file: SceneFile,
    pub setup: Setup,
}

/// A scene error: what is wrong, where (file, line, column when known), and the fix.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneError {
    pub file: String,
    pub line: Option<usize>,
    pub column: Option<usize>,
    pub message: String,
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.line, self.column) {
            (Some(l), Some(c)) => write!(f, "{}:{}:{}: {}", self.file, l, c, self.message),
            (Some(l), None) => write!(f, "{}:{}: {}", self.file, l, self.message),
            _ => write!(f, "{}: {}", self.file, self.message),
        }
    }
}

impl std::error::Error for SceneError {}

/// Parse scene text; `file` names it in errors.
pub fn parse(text: &str, file: &str) -> Result<SceneFile, SceneError> {
    toml::from_str::<SceneFile>(text).map_err(|e| {
        let (line, column) = match e.span() {
            Some(span) => {
                let (l, c) = line_col(text, span.start);
                (Some(l), Some(c))
            }
            None => (None, None),
        };
        let message = e.message().trim().to_string();
        let hint = if message.contains("unknown field") {
            " (fix the key's spelling; docs/scenes.md lists every key)"
        } else if message.contains("missing field") {
            " (add the key; docs/scenes.md lists every key)"
        } else {
            ""
        };
        let snippet = line
            .and_then(|l| text.lines().nth(l - 1))
            .map(|s| format!("\n    | {s}"))
            .unwrap_or_default();
        SceneError {
            file: file.to_string(),
            line,
            column,
            message: format!("{message}{hint}{snippet}"),
        }
    })
}

/// Where a scene came from: its name for errors and its text for line numbers.
#[derive(Clone, Debug)]
pub struct Source {
    pub file: String,
    pub text: String,
}

impl Source {
    /// The embedded default scene.
    pub fn default_scene() -> Self {
        Self {
            file: "<default scene>".into(),
            text: DEFAULT_SCENE.into(),
        }
    }

    /// Read a scene file.
    pub fn read(path: &Path) -> Result<Self, SceneError> {
        let file = path.display().to_string();
        match std::fs::read_to_string(path) {
            Ok(text) => Ok(Self { file, text }),
            Err(e) => Err(SceneError {
                file,
                line: None,
                column: None,
                message: format!("cannot read the scene file: {e} (check the path)"),
            }),
        }
    }

    /// Parse, fill defaults and validate: the scene ready to [`build`].
    /// `available_memory` (bytes) bounds the particle count.
    pub fn resolve(&self, available_memory: u64) -> Result<Scene, SceneError> {
        let scene = parse(&self.text, &self.file)?;
        resolve(scene, self, available_memory)
    }

    fn error(&self, at: &[Key], message: impl Into<String>) -> SceneError {
        let (line, column) = match locate(&self.text, at) {
            Some((l, c)) => (Some(l), Some(c)),
            None => (None, None),
        };
        SceneError {
            file: self.file.clone(),
            line,
            column,
            message: message.into(),
        }
    }
}

/// One step of a key path: a table, an element of an array of tables, a key.
#[derive(Clone, Copy, Debug)]
pub enum Key<'a> {
    Table(&'a str),
    Element(&'a str, usize),
    Field(&'a str),
}

/// Best-effort line and column of a key path in scene text: finds the
/// table header (the `k`-th `[[name]]` for an element), then the key's line
/// inside it; falls back to the header.
fn locate(text: &str, at: &[Key]) -> Option<(usize, usize)> {
    let mut header: Option<String> = None;
    let mut nth = 0;
    let mut field = None;
    for k in at {
        match *k {
            Key::Table(t) => {
                header = Some(match header {
                    Some(h) => format!("{h}.{t}"),
                    None => t.to_string(),
                })
            }
            Key::Element(t, i) => {
                header = Some(t.to_string());
                nth = i;
            }
            Key::Field(f) => field = Some(f),
        }
    }
    let mut found_header = None;
    let mut seen = 0;
    let lines: Vec<&str> = text.lines().collect();
    let mut in_table = header.is_none();
    for (n, line) in lines.iter().enumerate() {
        let t = line.trim();
        if t.starts_with('[') {
            let name = t
                .trim_start_matches('[')
                .split(']')
                .next()
                .unwrap_or("")
                .trim();
            in_table = false;
            if Some(name) == header.as_deref() {
                if seen == nth {
                    found_header = Some(n);
                    in_table = true;
                }
                seen += 1;
            }
            continue;
        }
        if in_table {
            if let Some(f) = field {
                let key = t.split(['=', '.']).next().unwrap_or("").trim();
                if key == f {
                    let col = line.find(f).unwrap_or(0) + 1;
                    return Some((n + 1, col));
                }
            }
        }
    }
    found_header.map(|n| (n + 1, 1))
}

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before
        .rfind('\n')
        .map(|n| before.len() - n)
        .unwrap_or(before.len() + 1);
    (line, col)
}

/// Fill defaults and validate. Every error names the key and the fix.
pub fn resolve(
    mut scene: SceneFile,
    src: &Source,
    available_memory: u64,
) -> Result<Scene, SceneError> {
    use Key::{Element, Field, Table};
    let sim = Table("simulation");
    let s = &mut scene.simulation;
    let positive = |v: f64| v.is_finite() && v > 0.0;
    if !positive(s.particle_radius as f64) {
        return Err(src.error(
            &[sim, Field("particle_radius")],
            format!(
                "particle_radius must be a positive length in m, got {}",
                s.particle_radius
            ),
        ));
    }
    if !positive(s.frame_rate) {
        return Err(src.error(
            &[sim, Field("frame_rate")],
            format!(
                "frame_rate must be positive (frames per simulated second), got {}",
                s.frame_rate
            ),
        ));
    }
    if s.gravity.iter().any(|g| !g.is_finite()) {
        return Err(src.error(
            &[sim, Field("gravity")],
            "gravity must be three finite numbers in m/s²",
        ));
    }
    for (key, v) in [
        ("density_tolerance", s.density_tolerance),
        ("divergence_tolerance", s.divergence_tolerance),
    ] {
        if !(v > 0.0 && v < 1.0) {
            return Err(src.error(
                &[sim, Field(key)],
                format!("{key} is a fraction in (0, 1) (0.0005 = 0.05%), got {v}"),
            ));
        }
    }
    if s.max_iterations == 0 || s.min_iterations > s.max_iterations {
        return Err(src.error(
            &[sim, Field("max_iterations")],
            format!(
                "need 1 ≤ max_iterations and min_iterations ≤ max_iterations, got min {} max {}",
                s.min_iterations, s.max_iterations
            ),
        ));
    }
    if !(s.cfl > 0.0 && s.cfl <= 1.0) {
        return Err(src.error(
            &[sim, Field("cfl")],
            format!("cfl must be in (0, 1], got {} (0.4 is the default)", s.cfl),
        ));
    }
    if !(s.dt_min > 0.0 && s.dt_min <= s.dt_max && s.dt_max.is_finite()) {
        return Err(src.error(
            &[sim, Field("dt_max")],
            format!(
                "need 0 < dt_min ≤ dt_max (s), got dt_min {} dt_max {}",
                s.dt_min, s.dt_max
            ),
        ));
    }
    if !(s.xsph >= 0.0 && s.xsph <= 0.5) {
        return Err(src.error(
            &[sim, Field("xsph")],
            format!(
                "xsph is a smoothing factor in [0, 0.5] (0.02 is the default), got {}",
                s.xsph
            ),
        ));
    }
    if !(s.wall_friction >= 0.0 && s.wall_friction.is_finite()) {
        return Err(src.error(
            &[sim, Field("wall_friction")],
            format!(
                "wall_friction is a rate in 1/s, zero or positive, got {}",
                s.wall_friction
            ),
        ));
    }
    if s.threads > 4096 {
        return Err(src.error(
            &[sim, Field("threads")],
            format!(
                "threads = {} is more than any machine has; use 0 for one per core",
                s.threads
            ),
        ));
    }
    let r = s.particle_radius;
    let spacing = 2.0 * r;

    if !positive(scene.thermal.time_scale) {
        return Err(src.error(
            &[Table("thermal"), Field("time_scale")],
            format!(
                "time_scale must be positive (1 = real time), got {}",
                scene.thermal.time_scale
            ),
        ));
    }
    if scene.air.temperature < ABSOLUTE_ZERO || !scene.air.temperature.is_finite() {
        return Err(src.error(
            &[Table("air"), Field("temperature")],
            not_a_temperature("air temperature", scene.air.temperature),
        ));
    }
    if !(scene.air.heat_transfer >= 0.0 && scene.air.heat_transfer.is_finite()) {
        return Err(src.error(
            &[Table("air"), Field("heat_transfer")],
            format!(
                "heat_transfer is in W/(m²·K) and cannot be negative, got {}",
                scene.air.heat_transfer
            ),
        ));
    }

    let c = &scene.container;
    let (cmin, cmax) = (Vec3::from(c.min), Vec3::from(c.max));
    if !(cmin.cmplt(cmax).all()) || !cmin.is_finite() || !cmax.is_finite() {
        return Err(src.error(
            &[Table("container"), Field("max")],
            format!(
                "the container needs min < max on every axis, got min {:?} max {:?}",
                c.min, c.max
            ),
        ));
    }
    let faces = [
        ("floor_temperature", c.floor_temperature),
        ("walls_temperature", c.walls_temperature),
        ("x_min_temperature", c.x_min_temperature),
        ("x_max_temperature", c.x_max_temperature),
        ("z_min_temperature", c.z_min_temperature),
        ("z_max_temperature", c.z_max_temperature),
        ("lid_temperature", c.lid_temperature),
    ];
    for (key, t) in faces {
        if let Some(t) = t {
            if t < ABSOLUTE_ZERO || !t.is_finite() {
                return Err(src.error(&[Table("container"), Field(key)], not_a_temperature(key, t)));
            }
        }
    }
    if (cmax - cmin).min_element() < 2.0 * spacing {
        return Err(src.error(&[Table("container"), Field("max")], format!("the container is thinner than two particle spacings ({spacing} m): enlarge it or decrease particle_radius")));
    }
    if s.speed_of_sound.is_none() && s.solver == Solver::Wcsph {
        let g = Vec3::from(s.gravity).length();
        s.speed_of_sound = Some((10.0 * (2.0 * g * (cmax.y - cmin.y)).sqrt()).max(1.0));
    }
    if let Some(c) = s.speed_of_sound {
        if !positive(c as f64) {
            return Err(src.error(
                &[sim, Field("speed_of_sound")],
                format!("speed_of_sound must be positive (m/s), got {c}"),
            ));
        }
    }

    // Materials: the tables given, over their presets, plus presets used by name.
    let mut materials = BTreeMap::new();
    for (name, m) in std::mem::take(&mut scene.materials) {
        let at = [Table("materials"), Table(&name)];
        let preset_name = m.preset.clone().unwrap_or_else(|| name.clone());
        let base = match MaterialSection::preset(&preset_name) {
            Some(base) => base,
            // A material of its own: every key given, no preset needed.
            None if m.preset.is_none() => {
                let missing = m.missing_keys();
                if !missing.is_empty() {
                    return Err(src.error(&at, format!("material \"{name}\" is not a preset, so it needs every key; missing: {}. Give them, or add preset = \"water\" or \"wax\" to its table (known presets: {})", missing.join(", "), PRESETS.join(", "))));
                }
                // Options a material of its own may leave out: off.
                MaterialSection {
                    rigid: Some(false),
                    ..Default::default()
                }
            }
            None => {
                return Err(src.error(
                    &[Table("materials"), Table(&name), Field("preset")],
                    format!(
                        "unknown preset \"{preset_name}\" (known presets: {})",
                        PRESETS.join(", ")
                    ),
                ));
            }
        };
        let mut base = base;
        if m.melting_point.is_some() {
            base.solidus = None;
            base.liquidus = None;
        }
        if m.solidus.is_some() || m.liquidus.is_some() {
            base.melting_point = None;
        }
        let preset = m.preset.clone();
        let mut full = m.over(base);
        full.preset = preset;
        validate_material(&full, src, &name)?;
        materials.insert(name, full);
    }
    let used = scene
        .liquid
        .iter()
        .enumerate()
        .map(|(k, b)| ("liquid", k, &b.material))
        .chain(
            scene
                .solid
                .iter()
                .enumerate()
                .map(|(k, b)| ("solid", k, &b.material)),
        );
    for (table, k, name) in used {
        if !materials.contains_key(name) {
            match MaterialSection::preset(name) {
                Some(p) => {
                    materials.insert(name.clone(), p);
                }
                None => {
                    let mut known: Vec<String> = materials.keys().cloned().collect();
                    known.extend(PRESETS.iter().map(|s| s.to_string()));
                    known.sort();
                    known.dedup();
                    return Err(src.error(&[Element(table, k), Field("material")], format!("unknown material \"{name}\": known materials are {} (define others under [materials.NAME])", known.join(", "))));
                }
            }
        }
    }
    scene.materials = materials;

    if scene.liquid.is_empty() && scene.solid.is_empty() {
        return Err(src.error(&[], "the scene has no [[liquid]] or [[solid]] block: add one, e.g. [[liquid]] with box = { min = [..], max = [..] }"));
    }
    let substep = scene.simulation.solid_substep;
    if !(substep > 0.0 && substep <= 0.1) {
        return Err(src.error(
            &[sim, Field("solid_substep")],
            format!("solid_substep is a time in (0, 0.1] s (0.002 is the default), got {substep}"),
        ));
    }

    let eps = 1.0e-5 * (cmax - cmin).max_element();
    let mut liquids = Vec::with_capacity(scene.liquid.len());
    for (k, b) in scene.liquid.iter().enumerate() {
        let at = |f| [Element("liquid", k), Field(f)];
        if b.temperature < ABSOLUTE_ZERO || !b.temperature.is_finite() {
            return Err(src.error(
                &at("temperature"),
                not_a_temperature("temperature", b.temperature),
            ));
        }
        if b.velocity.iter().any(|v| !v.is_finite()) {
            return Err(src.error(
                &at("velocity"),
                "velocity must be three finite numbers in m/s",
            ));
        }
        if let Some(m) = too_fast(Vec3::from(b.velocity).length() as f64, &scene.simulation) {
            return Err(src.error(&at("velocity"), m));
        }
        if !(b.settle >= 0.0 && b.settle <= MAX_SETTLE) {
            return Err(src.error(
                &at("settle"),
                format!("settle is how long (s) the block comes to rest before the run, from 0 to {MAX_SETTLE}; got {}", b.settle),
            ));
        }
        // Nothing but the container holds a settling block in place.
        let fills = b.box_.is_some_and(|bx| {
            [0, 2]
                .iter()
                .all(|&a| bx.min[a] <= c.min[a] + eps && bx.max[a] >= c.max[a] - eps)
        });
        if b.settle > 0.0 && !fills {
            return Err(src.error(
                &at("settle"),
                "only a box block that fills the container in x and z can settle (nothing else holds it while it comes to rest): remove settle or widen the box to the container",
            ));
        }
        let shape = match (&b.box_, &b.sphere) {
            (Some(bx), None) => {
                let (lo, hi) = (Vec3::from(bx.min), Vec3::from(bx.max));
                if !lo.cmplt(hi).all() {
                    return Err(src.error(&at("box"), format!("the box needs min < max on every axis, got min {:?} max {:?}", bx.min, bx.max)));
                }
                Shape::Box { min: lo, max: hi }
            }
            (None, Some(sp)) => {
                if sp.radius.is_nan() || sp.radius <= 0.0 {
                    return Err(src.error(&at("sphere"), format!("the sphere's radius must be positive (m), got {}", sp.radius)));
                }
                Shape::Sphere { center: Vec3::from(sp.center), radius: sp.radius }
            }
            (Some(_), Some(_)) => return Err(src.error(&at("sphere"), "a block has either box = {..} or sphere = {..}, not both")),
            (None, None) => return Err(src.error(&[Element("liquid", k)], "the block needs a shape: box = { min = [..], max = [..] } or sphere = { center = [..], radius = .. }")),
        };
        let (lo, hi) = shape.bounds();
        if lo.cmplt(cmin - Vec3::splat(eps)).any() || hi.cmpgt(cmax + Vec3::splat(eps)).any() {
            let key = if b.box_.is_some() { "box" } else { "sphere" };
            return Err(src.error(&at(key), format!("the block ({lo}..{hi}) extends outside the container {:?}..{:?}: move or shrink it, or enlarge [container]", c.min, c.max)));
        }
        liquids.push(shape);
    }
    let mut solids = Vec::with_capacity(scene.solid.len());
    for k in 0..scene.solid.len() {
        let solidus = {
            let m = &scene.materials[&scene.solid[k].material];
            m.melting_point.or(m.solidus).unwrap_or(0.0)
        };
        let b = &mut scene.solid[k];
        let at = |f| [Element("solid", k), Field(f)];
        let t = *b.temperature.get_or_insert(solidus - 10.0);
        if t < ABSOLUTE_ZERO || !t.is_finite() {
            return Err(src.error(&at("temperature"), not_a_temperature("temperature", t)));
        }
        if t > solidus {
            return Err(src.error(&at("temperature"), format!("a solid block starts at or below its material's melting point ({solidus} °C), got {t} °C: lower the temperature, or make it a [[liquid]] block")));
        }
        if b.velocity
            .iter()
            .chain(&b.angular_velocity)
            .any(|v| !v.is_finite())
        {
            return Err(src.error(
                &at("velocity"),
                "velocity (m/s) and angular_velocity (rad/s) must be three finite numbers each",
            ));
        }
        // The fastest point of a turning block is at most the container's
        // diagonal from its centre.
        let reach = (Vec3::from(scene.container.max) - Vec3::from(scene.container.min)).length();
        let speed =
            Vec3::from(b.velocity).length() + Vec3::from(b.angular_velocity).length() * reach;
        if let Some(m) = too_fast(speed as f64, &scene.simulation) {
            return Err(src.error(&at("velocity"), m));
        }
        if let Some(p) = &b.pinned_region {
            if !Vec3::from(p.min).cmplt(Vec3::from(p.max)).all() {
                return Err(src.error(
                    &at("pinned_region"),
                    format!(
                        "the pinned region needs min < max on every axis, got min {:?} max {:?}",
                        p.min, p.max
                    ),
                ));
            }
        }
        let shapes = b.shapes();
        if shapes.len() != 1 {
            let message = if shapes.is_empty() {
                "the block needs a shape: box = { min, max }, sphere = { center, radius }, cylinder = { center, radius, height, axis } or mesh = { file }".to_string()
            } else {
                format!(
                    "a block has one shape, this one has {}: keep one",
                    shapes.join(" and ")
                )
            };
            return Err(src.error(&[Element("solid", k)], message));
        }
        let shape = solid_shape(b, src).map_err(|m| src.error(&at(shapes[0]), m))?;
        let (lo, hi) = shape.bounds();
        if !lo.cmplt(hi).all() {
            return Err(src.error(
                &at(shapes[0]),
                "the shape is empty: give it a positive size on every axis",
            ));
        }
        if lo.cmplt(cmin - Vec3::splat(eps)).any() || hi.cmpgt(cmax + Vec3::splat(eps)).any() {
            return Err(src.error(&at(shapes[0]), format!("the block ({lo}..{hi}) extends outside the container {:?}..{:?}: move or shrink it, or enlarge [container]", c.min, c.max)));
        }
        solids.push(shape);
    }
    for (k, o) in scene.obstacle.iter().enumerate() {
        let (lo, hi) = (Vec3::from(o.box_.min), Vec3::from(o.box_.max));
        if !lo.cmplt(hi).all() {
            return Err(src.error(
                &[Element("obstacle", k), Field("box")],
                format!(
                    "the box needs min < max on every axis, got min {:?} max {:?}",
                    o.box_.min, o.box_.max
                ),
            ));
        }
        let (cmin, cmax) = (
            Vec3::from(scene.container.min),
            Vec3::from(scene.container.max),
        );
        if !(lo.cmplt(cmax).all() && hi.cmpgt(cmin).all()) {
            return Err(src.error(
                &[Element("obstacle", k), Field("box")],
                format!(
                    "the obstacle lies outside the container (min {:?}, max {:?}): move it inside, where the liquid can meet it",
                    scene.container.min, scene.container.max
                ),
            ));
        }
        if let Some(t) = o.temperature {
            if t < ABSOLUTE_ZERO || !t.is_finite() {
                return Err(src.error(
                    &[Element("obstacle", k), Field("temperature")],
                    not_a_temperature("temperature", t),
                ));
            }
        }
    }
    if scene.output.format.is_empty() {
        return Err(src.error(
            &[Table("output"), Field("format")],
            "format is empty: list at least one of \"vtu\", \"ply\"",
        ));
    }

    if let Some((key, message)) = scene.render.problem() {
        return Err(src.error(&[Table("render"), Field(key)], format!("{key} {message}")));
    }
    if let Some((key, message)) = scene.output.surface.problem() {
        return Err(src.error(
            &[Table("output"), Table("surface"), Field(key)],
            format!("{key} {message}"),
        ));
    }

    let setup = setup(&scene, liquids, solids);

    // Explicit conduction bounds the time step: refuse scenes it would stall.
    let heat_dt = setup.params.heat_dt();
    let frame = 1.0 / scene.simulation.frame_rate;
    let per_frame = (frame / heat_dt).ceil();
    if heat_dt < scene.simulation.dt_min as f64
        || per_frame > scene.simulation.max_steps_per_frame as f64
    {
        // Blame the time scale only if real time would do; otherwise the
        // material that bounds the step (a tiny density or heat capacity,
        // a huge conductivity).
        let at_real_time = floe_core::Params {
            thermal_time_scale: 1.0,
            ..setup.params.clone()
        };
        let at_real_time = at_real_time.heat_dt();
        let stalls = |dt: f64| {
            dt < scene.simulation.dt_min as f64
                || (frame / dt).ceil() > scene.simulation.max_steps_per_frame as f64
        };
        if stalls(at_real_time) {
            let bound = |m: &Material| {
                floe_core::Params {
                    materials: vec![m.clone()],
                    ..setup.params.clone()
                }
                .heat_dt()
            };
            let worst = (setup.params.materials.iter().enumerate())
                .min_by(|a, b| bound(a.1).total_cmp(&bound(b.1)))
                .map_or(0, |(k, _)| k);
            let name = scene
                .materials
                .keys()
                .nth(worst)
                .cloned()
                .unwrap_or_default();
            return Err(src.error(&[Table("materials"), Table(&name)], format!(
                "material \"{name}\" needs heat time steps of at most {at_real_time:.3e} s even in real time ({} per frame; the cap is max_steps_per_frame = {}, the floor dt_min = {} s): its density, specific heats or conductivities are far from any real material's; check their units (kg/m³, J/(kg·K), W/(m·K))",
                (frame / at_real_time).ceil(),
                scene.simulation.max_steps_per_frame, scene.simulation.dt_min
            )));
        }
        return Err(src.error(&[Table("thermal"), Field("time_scale")], format!(
            "heat conduction at particle_radius = {r} m needs time steps of at most {heat_dt:.3e} s ({per_frame} per frame; the cap is max_steps_per_frame = {}, the floor dt_min = {} s): lower [thermal] time_scale or the conductivities, increase particle_radius, or raise [simulation] max_steps_per_frame",
            scene.simulation.max_steps_per_frame, scene.simulation.dt_min
        )));
    }

    // Memory, before anything is allocated.
    let size = setup.estimate();
    if size.particles > u32::MAX as u64 / 2 || size.bytes > available_memory {
        let gib = |b: u64| b as f64 / (1u64 << 30) as f64;
        return Err(src.error(&[sim, Field("particle_radius")], format!(
            "this scene needs about {} particles and {} boundary particles (about {:.1} GiB), more than the {:.1} GiB available: increase particle_radius (doubling it needs 8× fewer particles) or shrink the liquid blocks",
            size.particles, size.boundary, gib(size.bytes), gib(available_memory)
        )));
    }
    Ok(Scene { file: scene, setup })
}

/// Deepest cluster search a material may ask for.
pub const MAX_CLUSTER_DEPTH: u32 = 16;
/// Largest cluster a material may ask for.
pub const MAX_CLUSTER_SIZE: u32 = 4096;

/// The file a mesh key names, relative to the scene file's folder.
fn mesh_path(src: &Source, file: &str) -> PathBuf {
    let p = Path::new(file);
    if p.is_absolute() {
        return p.to_path_buf();
    }
    match Path::new(&src.file).parent() {
        Some(dir) if !src.file.starts_with('<') => dir.join(p),
        _ => p.to_path_buf(),
    }
}

/// The files a scene reads: its own file and the meshes and point clouds
/// of its blocks (an output folder never writes over them).
pub fn input_files(file: &SceneFile, src: &Source) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = file
        .solid
        .iter()
        .flat_map(|b| [&b.mesh, &b.points])
        .flatten()
        .map(|m| mesh_path(src, &m.file))
        .collect();
    if !src.file.starts_with('<') {
        v.push(PathBuf::from(&src.file));
    }
    v
}

/// The file of a `mesh` or `points` key (`key` names it in errors), read
/// and placed: scaled, then offset. A mesh must be closed; a point cloud
/// needs no faces.
fn load_placed(m: &MeshShape, src: &Source, key: &str) -> Result<Mesh, String> {
    if !(m.scale > 0.0 && m.scale.is_finite()) || m.offset.iter().any(|v| !v.is_finite()) {
        return Err(format!(
            "{key} scale must be positive and offset finite, got scale {} offset {:?}",
            m.scale, m.offset
        ));
    }
    let path = mesh_path(src, &m.file);
    let hint = |e: String| {
        format!("{e} (check {key}.file; a relative path is relative to the scene file)")
    };
    let mut mesh = if key == "mesh" {
        let mesh = mesh::load(&path).map_err(hint)?;
        let open = mesh.open_edges();
        if open > 0 {
            return Err(format!("{}: the mesh is not closed ({open} edges do not belong to exactly two faces): a solid needs a watertight surface; close its holes in a mesh editor", path.display()));
        }
        mesh
    } else {
        mesh::read(&path).map_err(hint)?
    };
    mesh.transform(m.scale, Vec3::from(m.offset));
    Ok(mesh)
}

/// The shape of a solid block (which has exactly one), its file read.
fn solid_shape(b: &SolidBlock, src: &Source) -> Result<Shape, String> {
    if let Some(bx) = &b.box_ {
        return Ok(Shape::Box {
            min: Vec3::from(bx.min),
            max: Vec3::from(bx.max),
        });
    }
    if let Some(sp) = &b.sphere {
        if sp.radius.is_nan() || sp.radius <= 0.0 {
            return Err(format!(
                "the sphere's radius must be positive (m), got {}",
                sp.radius
            ));
        }
        return Ok(Shape::Sphere {
            center: Vec3::from(sp.center),
            radius: sp.radius,
        });
    }
    if let Some(cy) = &b.cylinder {
        let axis = Vec3::from(cy.axis);
        if !(cy.radius > 0.0 && cy.height > 0.0 && axis.length() > 0.0 && axis.is_finite()) {
            return Err(format!("the cylinder needs a positive radius and height (m) and a non-zero axis, got radius {} height {} axis {:?}", cy.radius, cy.height, cy.axis));
        }
        return Ok(Shape::Cylinder {
            center: Vec3::from(cy.center),
            radius: cy.radius,
            height: cy.height,
            axis: axis.normalize(),
        });
    }
    if let Some(m) = &b.mesh {
        return Ok(Shape::Mesh(load_placed(m, src, "mesh")?));
    }
    if let Some(m) = &b.points {
        return Ok(Shape::Points(load_placed(m, src, "points")?.vertices));
    }
    Err("no shape".into())
}

/// Absolute zero in °C.
pub const ABSOLUTE_ZERO: f64 = -273.15;

fn validate_material(m: &MaterialSection, src: &Source, name: &str) -> Result<(), SceneError> {
    use Key::{Field, Table};
    let at = |f| [Table("materials"), Table(name), Field(f)];
    let checks: [(&str, Option<f64>, bool); 7] = [
        ("density", m.density.map(f64::from), true),
        ("specific_heat_solid", m.specific_heat_solid, true),
        ("specific_heat_liquid", m.specific_heat_liquid, true),
        ("conductivity_solid", m.conductivity_solid, false),
        ("conductivity_liquid", m.conductivity_liquid, false),
        ("latent_heat", m.latent_heat, true),
        ("viscosity", m.viscosity.map(f64::from), false),
    ];
    for (key, v, strict) in checks {
        let v = v.unwrap_or(f64::NAN);
        if !v.is_finite() || v < 0.0 || (strict && v == 0.0) {
            let what = if strict {
                "positive"
            } else {
                "zero or positive"
            };
            return Err(src.error(
                &at(key),
                format!("{key} of material \"{name}\" must be {what}, got {v}"),
            ));
        }
    }
    for (key, v) in [
        ("melting_point", m.melting_point),
        ("solidus", m.solidus),
        ("liquidus", m.liquidus),
    ] {
        if let Some(t) = v {
            if t < ABSOLUTE_ZERO || !t.is_finite() {
                return Err(src.error(&at(key), not_a_temperature(key, t)));
            }
        }
    }
    match (m.melting_point, m.solidus, m.liquidus) {
        (Some(_), None, None) => {}
        (None, Some(a), Some(b)) if a < b => {}
        (None, Some(_), Some(_)) => {
            return Err(src.error(&at("liquidus"), "need solidus < liquidus"))
        }
        _ => {
            return Err(src.error(
                &at("melting_point"),
                format!(
                "material \"{name}\" needs either melting_point or both solidus and liquidus (°C)"
            ),
            ))
        }
    }
    let linear = m.linear_deformation.unwrap_or(f32::NAN);
    if !(0.0..=1.0).contains(&linear) {
        return Err(src.error(
            &at("linear_deformation"),
            format!("linear_deformation is in [0, 1] (0: rigid goals, 1: linear), got {linear}"),
        ));
    }
    let plastic_max = m.plastic_max.unwrap_or(f32::NAN);
    if !(plastic_max > 0.0 && plastic_max.is_finite()) {
        return Err(src.error(
            &at("plastic_max"),
            format!("plastic_max is a strain, positive (0.5 is the default), got {plastic_max}"),
        ));
    }
    for (key, v) in [
        ("damping", m.damping),
        ("friction", m.friction),
        ("plastic_yield", m.plastic_yield),
        ("plastic_creep", m.plastic_creep),
    ] {
        let v = v.unwrap_or(f32::NAN);
        if !(v >= 0.0 && v.is_finite()) {
            return Err(src.error(
                &at(key),
                format!("{key} of material \"{name}\" must be zero or positive, got {v}"),
            ));
        }
    }
    let stiffness = m.stiffness.unwrap_or(f32::NAN);
    if !(stiffness > 0.0 && stiffness <= 1.0) {
        return Err(src.error(
            &at("stiffness"),
            format!("stiffness is in (0, 1], got {stiffness}"),
        ));
    }
    let (depth, lo, hi) = (
        m.cluster_depth.unwrap_or(0),
        m.cluster_min.unwrap_or(0),
        m.cluster_max.unwrap_or(0),
    );
    if depth == 0 || depth > MAX_CLUSTER_DEPTH {
        return Err(src.error(
            &at("cluster_depth"),
            format!("cluster_depth (n, layers of neighbour tetrahedra) is 1 to {MAX_CLUSTER_DEPTH}, got {depth}"),
        ));
    }
    if lo == 0 || lo > hi {
        return Err(src.error(
            &at("cluster_min"),
            format!("need 1 ≤ cluster_min ≤ cluster_max, got {lo} and {hi}"),
        ));
    }
    if hi > MAX_CLUSTER_SIZE {
        return Err(src.error(
            &at("cluster_max"),
            format!("cluster_max is at most {MAX_CLUSTER_SIZE} particles (shape matching costs grow with it), got {hi}"),
        ));
    }
    Ok(())
}

/// The engine's setup of a scene whose keys are checked and filled in,
/// with the shapes of its blocks (in the file's order).
fn setup(scene: &SceneFile, liquids: Vec<Shape>, solids: Vec<Shape>) -> Setup {
    let s = &scene.simulation;
    let solver = match s.solver {
        Solver::Wcsph => PressureSolver::Wcsph(WcsphParams {
            speed_of_sound: s.speed_of_sound.expect("filled in for wcsph"),
        }),
        Solver::Dfsph => PressureSolver::Dfsph(DfsphParams {
            density_tolerance: s.density_tolerance,
            divergence_tolerance: s.divergence_tolerance,
            min_iterations: s.min_iterations,
            max_iterations: s.max_iterations,
        }),
    };
    let params = Params {
        particle_radius: s.particle_radius,
        gravity: Vec3::from(s.gravity),
        solver,
        materials: scene
            .materials
            .values()
            .map(MaterialSection::material)
            .collect(),
        coupling: s.coupling,
        solid_substep: s.solid_substep,
        thermal_time_scale: scene.thermal.time_scale,
        air_temperature: scene.air.temperature,
        air_heat_transfer: scene.air.heat_transfer,
        // Bodies in the order `Boundary::sample` makes them: the container's
        // faces, then the obstacles.
        body_temperature: scene
            .container
            .face_temperatures()
            .into_iter()
            .chain(scene.obstacle.iter().map(|o| o.temperature))
            .collect(),
        cfl: s.cfl,
        dt_min: s.dt_min,
        dt_max: s.dt_max,
        reorder_interval: s.reorder_interval,
        container_min: Vec3::from(scene.container.min),
        container_max: Vec3::from(scene.container.max),
        container_lid: !scene.container.open_top,
        motion: s.motion,
        xsph: s.xsph,
        wall_friction: s.wall_friction,
    };
    // Materials are indexed in the (sorted) order of their names.
    let index = |name: &String| {
        scene
            .materials
            .keys()
            .position(|n| n == name)
            .expect("every block's material is resolved") as u16
    };
    Setup {
        params,
        obstacles: scene
            .obstacle
            .iter()
            .map(|o| (Vec3::from(o.box_.min), Vec3::from(o.box_.max)))
            .collect(),
        solids: scene
            .solid
            .iter()
            .zip(solids)
            .map(|(b, shape)| SolidSpec {
                material: index(&b.material),
                shape,
                temperature: b.temperature.expect("filled in"),
                velocity: Vec3::from(b.velocity),
                angular_velocity: Vec3::from(b.angular_velocity),
                pinned: b.pinned,
                pinned_region: b
                    .pinned_region
                    .map(|p| (Vec3::from(p.min), Vec3::from(p.max))),
            })
            .collect(),
        liquids: scene
            .liquid
            .iter()
            .zip(liquids)
            .map(|(b, shape)| LiquidSpec {
                material: index(&b.material),
                shape,
                temperature: b.temperature,
                velocity: Vec3::from(b.velocity),
                settle: b.settle,
            })
            .collect(),
    }
}

/// Build the simulation of a resolved scene, letting the blocks that ask
/// for it settle (`floe_core::Setup::build`).
pub fn build(scene: &Scene, src: &Source) -> Result<Simulation, SceneError> {
    build_with(scene, src, Some(&mut |_| {}))
}

/// [`build`], settling with `progress` told the settled time (s), or not
/// settling for `None` (`floe check`, `--resume`, the benches). The core's errors
/// are placed at the key of the block or control they are about.
pub fn build_with(
    scene: &Scene,
    src: &Source,
    settle: Option<&mut dyn FnMut(f64)>,
) -> Result<Simulation, SceneError> {
    // Stage times go into stats.jsonl (`stage_ms`) and `floe bench`.
    let timed = |mut sim: Simulation| {
        sim.set_timing(true);
        sim
    };
    scene.setup.build(settle).map(timed).map_err(|e| {
        let field = e.field.map(scene_key);
        let mut at = match &e.part {
            Part::Params => {
                let table = match e.field {
                    Some("thermal_time_scale") => "thermal",
                    Some("container_max" | "body_temperature") => "container",
                    Some("materials") => "materials",
                    _ => "simulation",
                };
                vec![Key::Table(table)]
            }
            Part::Material(k) => match scene.file.materials.keys().nth(*k) {
                Some(name) => vec![Key::Table("materials"), Key::Table(name)],
                None => vec![Key::Table("materials")],
            },
            Part::Obstacle(k) => vec![Key::Element("obstacle", *k)],
            Part::Solid(k) => vec![Key::Element("solid", *k)],
            Part::PinnedRegion(k) => vec![Key::Element("solid", *k), Key::Field("pinned_region")],
            Part::Liquid(k) => vec![Key::Element("liquid", *k)],
            Part::Control(key) => control_key(&scene.file, key),
            Part::Settle => vec![Key::Table("liquid")],
            _ => Vec::new(),
        };
        at.extend(field.map(Key::Field));
        let message = match field {
            Some(key) if !e.reason.starts_with(key) => format!("{key}: {}", e.reason),
            _ => e.reason,
        };
        src.error(&at, message)
    })
}

/// The scene file's key for a field the engine names (`"solver.density_tolerance"`
/// is `density_tolerance`, `"heat.state.solidus"` is `solidus`,
/// `"thermal_time_scale"` is `time_scale`, a block's `"shape"` its `box`).
fn scene_key(field: &'static str) -> &'static str {
    match field {
        "thermal_time_scale" => "time_scale",
        "container_max" => "max",
        "shape" => "box",
        "solid.clusters" => "cluster_max",
        _ => field.rsplit('.').next().unwrap_or(field),
    }
}

/// The scene key path of a control's key (`air.temperature`,
/// `obstacle[2].temperature`, `materials[0].stiffness`).
fn control_key<'a>(scene: &'a SceneFile, key: &'a str) -> Vec<Key<'a>> {
    let (head, field) = key.split_once('.').unwrap_or((key, ""));
    let indexed = head
        .strip_suffix(']')
        .and_then(|h| h.split_once('['))
        .and_then(|(name, k)| Some((name, k.parse::<usize>().ok()?)));
    let mut at = match indexed {
        Some(("materials", k)) => match scene.materials.keys().nth(k) {
            Some(name) => vec![Key::Table("materials"), Key::Table(name)],
            None => vec![Key::Table("materials")],
        },
        Some((name, k)) => vec![Key::Element(name, k.saturating_sub(1))],
        None => vec![Key::Table(head)],
    };
    if !field.is_empty() {
        at.push(Key::Field(field));
    }
    at
}

/// Why a block starting at `speed` (m/s) cannot run: the first step would
/// have to be shorter than `dt_min` (`Δt ≤ cfl · spacing / speed`).
fn too_fast(speed: f64, s: &SimulationSection) -> Option<String> {
    let limit = s.cfl as f64 * 2.0 * s.particle_radius as f64 / s.dt_min as f64;
    (speed > limit).then(|| {
        format!(
            "a block starting at {speed:.3e} m/s needs time steps below dt_min = {:.1e} s: at this spacing it may start at up to {limit:.3e} m/s (cfl · spacing / dt_min); lower the velocity, or lower dt_min",
            s.dt_min
        )
    })
}

/// Why `t` (°C) given for `what` is not a temperature.
fn not_a_temperature(what: &str, t: f64) -> String {
    if t.is_nan() {
        format!("{what} must be a number in °C, got nan")
    } else if t.is_infinite() {
        format!("{what} must be finite, got {t}")
    } else {
        format!("{what} {t} °C is below absolute zero (−273.15 °C)")
    }
}

/// The resolved scene as TOML (every default filled in).
pub fn to_toml(scene: &SceneFile) -> String {
    toml::to_string_pretty(scene)
        .unwrap_or_else(|e| format!("# could not serialise the resolved scene: {e}\n"))
}

/// A scene's default output folder: `./out/<file stem>`.
pub fn default_out_dir(scene_path: Option<&Path>) -> PathBuf {
    let stem = scene_path
        .and_then(|p| p.file_stem())
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "default".into());
    PathBuf::from("out").join(stem)
}
