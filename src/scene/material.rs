//! `[materials.NAME]`: the material section of a scene file, its presets
//! (the core's [`Material::preset`]), the merge of a table over its preset,
//! and the scene's rules for a material.

use super::errors::{not_a_temperature, Key};
use super::{SceneError, Source};
use floe_core::{ClusterKind, PhaseBlend};
use floe_core::{
    ClusterLimits, FluidMaterial, HeatMaterial, Material, SolidMaterial, ThermalMaterial,
};
use serde::{Deserialize, Serialize};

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
    pub(super) fn material(&self) -> Material {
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
    pub(super) fn missing_keys(&self) -> Vec<&'static str> {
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
    pub(super) fn over(self, base: Self) -> Self {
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

/// Deepest cluster search a material may ask for.
pub const MAX_CLUSTER_DEPTH: u32 = 16;
/// Largest cluster a material may ask for.
pub const MAX_CLUSTER_SIZE: u32 = 4096;
/// Absolute zero in °C.
pub const ABSOLUTE_ZERO: f64 = -273.15;

pub(super) fn validate_material(
    m: &MaterialSection,
    src: &Source,
    name: &str,
) -> Result<(), SceneError> {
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
