//! What may change while a simulation runs: the air, the temperatures the
//! boundary's bodies are held at (or none: insulated), gravity, the thermal
//! time scale, and each material's stiffness, damping and friction. The
//! rest of [`Params`] (radius, materials' thermal and fluid properties,
//! solver, container, time-step bounds) is fixed when the simulation is
//! built: the particles, the boundary and the solid were made for it.
//!
//! [`Simulation::set_controls`] takes a whole [`Controls`] at any step,
//! after [`Controls::check`]: the engine's rules for these values, and
//! that the step stays possible (gravity, or heat exchange sped up by the
//! time scale, must not pin the time step below `dt_min`). A refused
//! change leaves the simulation as it was and names the part and field of
//! [`Params`] it is about, as a [`SetupError`]: the rules of these values
//! are those of [`crate::Setup::check`], written once.
//!
//! [`Simulation::set_controls`]: crate::Simulation::set_controls

use crate::boundary::BodyKind;
use crate::heat::HeatKernel;
use crate::params::Params;
use crate::refusal::{check_controlled, Part, SetupError};
use crate::timestep::{self, Limit};
use glam::Vec3;

/// The parameters that may change during a run.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Controls {
    /// Air temperature (°C).
    pub air_temperature: f64,
    /// Heat-transfer coefficient to the air (W/(m²·K)).
    pub air_heat_transfer: f64,
    /// Per boundary body (as [`crate::Simulation::bodies`]): the temperature (°C) it
    /// is held at, or `None` for insulated.
    pub body_temperature: Vec<Option<f64>>,
    /// m/s².
    pub gravity: Vec3,
    /// Speed-up of every heat exchange (1 = physical time).
    pub thermal_time_scale: f64,
    /// Per material (as `Params::materials`).
    pub materials: Vec<MaterialControls>,
}

/// A material's solid parameters that may change during a run.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct MaterialControls {
    /// Shape-matching stiffness α ∈ (0, 1].
    pub stiffness: f32,
    /// Damping rate (1/s), ≥ 0.
    pub damping: f32,
    /// Coulomb friction coefficient, ≥ 0.
    pub friction: f32,
}

impl Controls {
    /// The controls in effect in `params`.
    pub fn of(params: &Params) -> Self {
        Self {
            air_temperature: params.air_temperature,
            air_heat_transfer: params.air_heat_transfer,
            body_temperature: params.body_temperature.clone(),
            gravity: params.gravity,
            thermal_time_scale: params.thermal_time_scale,
            materials: params
                .materials
                .iter()
                .map(|m| &m.solid)
                .map(|m| MaterialControls {
                    stiffness: m.stiffness,
                    damping: m.damping,
                    friction: m.friction,
                })
                .collect(),
        }
    }

    /// Put these controls into `params`.
    pub fn apply_to(&self, params: &mut Params) {
        params.air_temperature = self.air_temperature;
        params.air_heat_transfer = self.air_heat_transfer;
        params.body_temperature.clone_from(&self.body_temperature);
        params.gravity = self.gravity;
        params.thermal_time_scale = self.thermal_time_scale;
        for (m, c) in params.materials.iter_mut().zip(&self.materials) {
            let m = &mut m.solid;
            m.stiffness = c.stiffness;
            m.damping = c.damping;
            m.friction = c.friction;
        }
    }

    /// Whether these controls may run with the fixed part of `params`
    /// (whose own controls are ignored), the boundary's `bodies` and the
    /// conduction kernel `heat`: one entry per body and per material, the
    /// rules of these values (the same as [`crate::Setup::check`]'s), and
    /// a step at rest no shorter than `dt_min`. The error names the part
    /// and field of `params` the control sets (`air_temperature`,
    /// `solid.stiffness` of a material, `temperature` of a body).
    pub fn check(
        &self,
        params: &Params,
        bodies: &[BodyKind],
        heat: &HeatKernel,
    ) -> Result<(), SetupError> {
        let refuse = |part, field, reason| {
            Err(SetupError {
                part,
                field: Some(field),
                reason,
            })
        };
        if self.body_temperature.len() != bodies.len() {
            return refuse(
                Part::Params,
                "body_temperature",
                format!(
                    "needs one entry per boundary body: {} given for {}",
                    self.body_temperature.len(),
                    bodies.len()
                ),
            );
        }
        if self.materials.len() != params.materials.len() {
            return refuse(
                Part::Params,
                "materials",
                format!(
                    "needs one entry of controls per material: {} given for {}",
                    self.materials.len(),
                    params.materials.len()
                ),
            );
        }
        let mut trial = params.clone();
        self.apply_to(&mut trial);
        check_controlled(&trial, bodies)?;
        // The step at rest under these controls.
        let (dt, limit) = timestep::rest_dt(&trial, heat);
        if dt >= trial.dt_min {
            return Ok(());
        }
        // The most viscous material.
        let viscous = (trial.materials.iter().enumerate())
            .max_by(|a, b| {
                let (a, b) = (&a.1.fluid, &b.1.fluid);
                (a.viscosity / a.density).total_cmp(&(b.viscosity / b.density))
            })
            .map_or(0, |m| m.0);
        let (part, field, what) = match limit {
            Limit::Heat => (
                Part::Params,
                "thermal_time_scale",
                "heat exchange sped up this much (conduction, or the air's heat_transfer)",
            ),
            Limit::Cfl | Limit::Gravity => (Part::Params, "gravity", "gravity this strong"),
            Limit::Viscosity => (
                Part::Material(viscous),
                "fluid.viscosity",
                "a viscosity this high",
            ),
            Limit::Capillary => (
                Part::Material(most_tense(&trial)),
                "fluid.surface_tension",
                "a surface tension this high",
            ),
            _ => (Part::Params, "dt_min", "the scene"),
        };
        refuse(
            part,
            field,
            format!(
                "{what} needs time steps of {dt:.3e} s, below dt_min = {:.1e} s: lower it, or lower dt_min",
                trial.dt_min
            ),
        )
    }
}

/// The material whose capillary bound is the shortest (largest `σ/ρ`).
fn most_tense(params: &Params) -> usize {
    (params.materials.iter().enumerate())
        .max_by(|a, b| {
            let (a, b) = (&a.1.fluid, &b.1.fluid);
            (a.surface_tension / a.density).total_cmp(&(b.surface_tension / b.density))
        })
        .map_or(0, |m| m.0)
}
