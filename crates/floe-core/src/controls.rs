//! What may change while a simulation runs: the air, the temperatures the
//! boundary's bodies are held at (or none: insulated), gravity, the thermal
//! time scale, and each material's stiffness, damping and friction. The
//! rest of [`Params`] (radius, materials' thermal and fluid properties,
//! solver, container, time-step bounds) is fixed when the simulation is
//! built: the particles, the boundary and the solid were made for it.
//!
//! [`Simulation::set_controls`] takes a whole [`Controls`] at any step,
//! after [`Controls::check`]: the scene file's rules for these keys, and
//! that the step stays possible (gravity, or heat exchange sped up by the
//! time scale, must not pin the time step below `dt_min`). A refused
//! change leaves the simulation as it was and names the key.
//!
//! [`Simulation::set_controls`]: crate::Simulation::set_controls

use crate::boundary::{BodyKind, Side};
use crate::enthalpy::ABSOLUTE_ZERO;
use crate::heat::HeatKernel;
use crate::params::Params;
use crate::timestep::{self, Limit};
use glam::Vec3;
use std::fmt;

/// The parameters that may change during a run.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Controls {
    /// Air temperature (°C).
    pub air_temperature: f64,
    /// Heat-transfer coefficient to the air (W/(m²·K)).
    pub air_heat_transfer: f64,
    /// Per boundary body (as `Boundary::bodies`): the temperature (°C) it
    /// is held at, or `None` for insulated.
    pub body_temperature: Vec<Option<f64>>,
    /// m/s².
    pub gravity: Vec3,
    /// Speed-up of every heat exchange (1 = physical time).
    pub thermal_time_scale: f64,
    /// Per material (as `Params::solids`).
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

/// A control refused: which one (`key`, named as in a scene file: `air.temperature`,
/// `materials[1].stiffness`, `obstacle[2].temperature`) and why.
#[derive(Clone, Debug, PartialEq)]
pub struct ControlError {
    /// The control, named as in a scene file.
    pub key: String,
    /// Why it was refused.
    pub reason: String,
}

impl fmt::Display for ControlError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.key, self.reason)
    }
}

impl std::error::Error for ControlError {}

/// The key of body `kind`'s held temperature.
fn body_key(kind: BodyKind) -> String {
    let face = |side: Side| match side {
        Side::XMin => "x_min",
        Side::XMax => "x_max",
        Side::Lid => "lid",
        Side::ZMin => "z_min",
        Side::ZMax => "z_max",
    };
    match kind {
        BodyKind::Floor => "container.floor_temperature".into(),
        BodyKind::Wall(side) => format!("container.{}_temperature", face(side)),
        BodyKind::Obstacle(k) => format!("obstacle[{}].temperature", k + 1),
    }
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
    /// conduction kernel `heat`.
    pub fn check(
        &self,
        params: &Params,
        bodies: &[BodyKind],
        heat: &HeatKernel,
    ) -> Result<(), ControlError> {
        let refuse = |key: &str, reason: String| {
            Err(ControlError {
                key: key.into(),
                reason,
            })
        };
        let temperature = |key: &str, t: f64| {
            if t.is_finite() && t > ABSOLUTE_ZERO {
                Ok(())
            } else if t.is_nan() {
                refuse(key, "a temperature must be a number (°C), got NaN".into())
            } else {
                refuse(
                    key,
                    format!("{t} °C is not a temperature: it must be finite and above absolute zero (−273.15 °C)"),
                )
            }
        };
        temperature("air.temperature", self.air_temperature)?;
        if !(self.air_heat_transfer >= 0.0 && self.air_heat_transfer.is_finite()) {
            return refuse(
                "air.heat_transfer",
                format!(
                    "heat_transfer is in W/(m²·K), zero or positive, got {}",
                    self.air_heat_transfer
                ),
            );
        }
        if self.body_temperature.len() != bodies.len() {
            return refuse(
                "body_temperature",
                format!(
                    "one entry per boundary body: {} given for {}",
                    self.body_temperature.len(),
                    bodies.len()
                ),
            );
        }
        for (t, &kind) in self.body_temperature.iter().zip(bodies) {
            if let Some(t) = *t {
                temperature(&body_key(kind), t)?;
            }
        }
        if !self.gravity.is_finite() {
            return refuse(
                "simulation.gravity",
                "gravity must be three finite numbers in m/s²".into(),
            );
        }
        if !(self.thermal_time_scale > 0.0 && self.thermal_time_scale.is_finite()) {
            return refuse(
                "thermal.time_scale",
                format!(
                    "time_scale must be positive (1 = real time), got {}",
                    self.thermal_time_scale
                ),
            );
        }
        if self.materials.len() != params.materials.len() {
            return refuse(
                "materials",
                format!(
                    "one entry per material: {} given for {}",
                    self.materials.len(),
                    params.materials.len()
                ),
            );
        }
        for (k, m) in self.materials.iter().enumerate() {
            let key = |f: &str| format!("materials[{k}].{f}");
            if !(m.stiffness > 0.0 && m.stiffness <= 1.0) {
                return refuse(
                    &key("stiffness"),
                    format!(
                        "stiffness is the gap closed per sub-step, in (0, 1], got {}",
                        m.stiffness
                    ),
                );
            }
            if !(m.damping >= 0.0 && m.damping.is_finite()) {
                return refuse(
                    &key("damping"),
                    format!(
                        "damping is a rate in 1/s, zero or positive, got {}",
                        m.damping
                    ),
                );
            }
            if !(m.friction >= 0.0 && m.friction.is_finite()) {
                return refuse(
                    &key("friction"),
                    format!(
                        "friction is a Coulomb coefficient, zero or positive, got {}",
                        m.friction
                    ),
                );
            }
        }
        // The step at rest under these controls.
        let mut trial = params.clone();
        self.apply_to(&mut trial);
        let (dt, limit) = timestep::rest_dt(&trial, heat);
        if dt < trial.dt_min {
            let (key, what) = match limit {
                Limit::Heat => (
                    "thermal.time_scale",
                    "heat exchange sped up this much (conduction, or the air's heat_transfer)",
                ),
                Limit::Cfl | Limit::Gravity => ("simulation.gravity", "gravity this strong"),
                Limit::Viscosity => ("viscosity", "a viscosity this high"),
                _ => ("simulation.dt_min", "the scene"),
            };
            // The most viscous material, by its key.
            let viscous = trial
                .materials
                .iter()
                .enumerate()
                .max_by(|a, b| {
                    let (a, b) = (&a.1.fluid, &b.1.fluid);
                    (a.viscosity / a.density).total_cmp(&(b.viscosity / b.density))
                })
                .map_or(0, |m| m.0);
            let key = if key == "viscosity" {
                format!("materials[{viscous}].viscosity")
            } else {
                key.to_string()
            };
            return refuse(
                &key,
                format!(
                    "{what} needs time steps of {dt:.3e} s, below dt_min = {:.1e} s: lower it, or lower dt_min",
                    trial.dt_min
                ),
            );
        }
        Ok(())
    }
}
