//! Why the engine refuses what it is given: [`SetupError`], naming the
//! [`Part`] and its field, and the small rules every check shares (a
//! temperature, a positive number). Both [`crate::Setup::check`] and
//! [`crate::Controls::check`] refuse with it; the rules of the values a
//! run may change are written once here ([`check_controlled`]).

use crate::boundary::{BodyKind, Side};
use crate::enthalpy::ABSOLUTE_ZERO;
use crate::params::Params;
use glam::Vec3;

/// What a [`SetupError`] is about.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum Part {
    /// `Setup::params` (or a running simulation's), but for its materials.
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
            Part::Body(BodyKind::Wall(side)) => {
                let face = match side {
                    Side::XMin => "x_min",
                    Side::XMax => "x_max",
                    Side::Lid => "top (lid)",
                    Side::ZMin => "z_min",
                    Side::ZMax => "z_max",
                };
                write!(f, "the container's {face} face")
            }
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

pub(crate) type Checked = Result<(), SetupError>;

pub(crate) fn refuse(part: Part, field: &'static str, reason: String) -> Checked {
    Err(SetupError {
        part,
        field: Some(field),
        reason,
    })
}

pub(crate) fn positive(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

pub(crate) fn non_negative(v: f64) -> bool {
    v.is_finite() && v >= 0.0
}

pub(crate) fn temperature(part: Part, field: &'static str, t: f64) -> Checked {
    if t.is_finite() && t > ABSOLUTE_ZERO {
        Ok(())
    } else {
        refuse(part, field, not_a_temperature(t))
    }
}

/// Why `t` is not a temperature.
fn not_a_temperature(t: f64) -> String {
    if t.is_nan() {
        "a temperature must be a number (°C), got NaN".into()
    } else {
        format!(
            "{t} °C is not a temperature: it must be finite and above absolute zero (−273.15 °C)"
        )
    }
}

pub(crate) fn finite(v: Vec3) -> bool {
    v.is_finite()
}

/// The rules of the values a run may change ([`crate::Controls`]): the
/// air, the bodies' held temperatures, gravity, the thermal time scale and
/// each material's stiffness, damping and friction, with `bodies` the
/// boundary's bodies in the order of `Params::body_temperature`.
/// [`crate::Setup::check`] and [`crate::Controls::check`] both keep them
/// by calling this.
pub(crate) fn check_controlled(p: &Params, bodies: &[BodyKind]) -> Checked {
    let param = |field, reason| refuse(Part::Params, field, reason);
    temperature(Part::Params, "air_temperature", p.air_temperature)?;
    if !non_negative(p.air_heat_transfer) {
        return param(
            "air_heat_transfer",
            format!(
                "is in W/(m²·K), zero or positive, got {}",
                p.air_heat_transfer
            ),
        );
    }
    for (t, &body) in p.body_temperature.iter().zip(bodies) {
        if let Some(t) = *t {
            temperature(Part::Body(body), "temperature", t)?;
        }
    }
    if !finite(p.gravity) {
        return param("gravity", "must be three finite numbers in m/s²".into());
    }
    if !positive(p.thermal_time_scale) {
        return param(
            "thermal_time_scale",
            format!(
                "must be positive (1 = real time), got {}",
                p.thermal_time_scale
            ),
        );
    }
    for (k, m) in p.materials.iter().enumerate() {
        let sm = &m.solid;
        if !(sm.stiffness > 0.0 && sm.stiffness <= 1.0) {
            return refuse(
                Part::Material(k),
                "solid.stiffness",
                format!(
                    "is the gap closed per sub-step, a fraction in (0, 1], got {}",
                    sm.stiffness
                ),
            );
        }
        for (field, v, what) in [
            ("solid.damping", sm.damping, "a rate in 1/s"),
            ("solid.friction", sm.friction, "a Coulomb coefficient"),
        ] {
            if !non_negative(v as f64) {
                return refuse(
                    Part::Material(k),
                    field,
                    format!("is {what}, zero or positive, got {v}"),
                );
            }
        }
    }
    Ok(())
}
