//! `[materials.NAME]`: the material section of a scene file, its presets
//! (the core's [`Material::preset`]), the merge of a table over its preset,
//! and the scene's rules for a material.

use super::errors::Key;
use super::{SceneError, Source};
use floe_core::Material;
use floe_core::{ClusterKind, PhaseBlend};
use serde::{Deserialize, Serialize};

/// One key of a material table: its name, unit and meaning (what
/// docs/scenes.md shows), and the fields of the core's [`Material`] it sets,
/// named as [`floe_core::SetupError::field`] names them.
#[derive(Clone, Copy, Debug)]
pub struct MaterialKey {
    /// The key in the scene file.
    pub name: &'static str,
    /// Its unit ("" for a choice, a flag or a pure number).
    pub unit: &'static str,
    /// What it means, as docs/scenes.md says it.
    pub doc: &'static str,
    /// The engine's fields it sets.
    pub fields: &'static [&'static str],
}

impl MaterialKey {
    /// The key's comment in the reference: its unit, then its meaning.
    pub fn comment(&self) -> String {
        match (self.unit, self.doc) {
            (u, "") => u.to_string(),
            ("", d) => d.to_string(),
            (u, d) => format!("{u}, {d}"),
        }
    }
}

/// The table of material keys: each row is one key, with its type, the
/// core's field it reads and sets — `(path)`, or `{ get, set, fields }`
/// for a key that is not one field — its unit and its meaning. The
/// section's struct, [`MATERIAL_KEYS`], the presets' keys
/// ([`MaterialSection::of`]), the core material of a section, the merge
/// over a preset and the missing keys are all made from it.
macro_rules! material_keys {
    ($( $key:ident: $ty:ty = $at:tt, $unit:literal, $doc:literal; )*) => {
        /// `[materials.NAME]`: every key optional on top of a preset
        /// ([`MATERIAL_KEYS`] gives each key's unit and meaning).
        #[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
        #[serde(deny_unknown_fields)]
        pub struct MaterialSection {
            /// The preset the other keys override; defaults to the table's name.
            #[serde(skip_serializing_if = "Option::is_none")]
            pub preset: Option<String>,
            $(
                #[doc = concat!("`", stringify!($key), "`: ", $unit, "; ", $doc)]
                #[serde(skip_serializing_if = "Option::is_none")]
                pub $key: Option<$ty>,
            )*
        }

        /// Every key of a material table, in the order a resolved
        /// `scene.toml` writes them.
        pub const MATERIAL_KEYS: &[MaterialKey] = &[$(MaterialKey {
            name: stringify!($key),
            unit: $unit,
            doc: $doc,
            fields: key_fields!($at),
        }),*];

        impl MaterialSection {
            /// The keys of a core material, every one set (of
            /// `melting_point` and `solidus`/`liquidus`, the one that
            /// applies).
            pub fn of(m: &Material) -> Self {
                Self {
                    preset: None,
                    $($key: key_get!($at, m),)*
                }
            }

            /// The core material of a resolved section (every key set;
            /// see [`validate_material`]).
            pub(super) fn material(&self) -> Material {
                // Every field is set below; the base only gives the shape.
                let mut m = Material::water();
                $(if let Some(v) = self.$key {
                    key_set!($at, m, v);
                })*
                m
            }

            /// `self` with every unset key taken from `base`.
            pub(super) fn over(self, base: Self) -> Self {
                Self {
                    preset: None,
                    $($key: self.$key.or(base.$key),)*
                }
            }

            /// Each key, and whether it is given.
            fn given(&self) -> Vec<(&'static str, bool)> {
                vec![$((stringify!($key), self.$key.is_some())),*]
            }
        }
    };
}

/// The engine fields of a row of [`material_keys`].
macro_rules! key_fields {
    (($first:ident $(. $rest:ident)*)) => {
        &[concat!(stringify!($first) $(, ".", stringify!($rest))*)]
    };
    ({ get: $g:expr, set: $s:expr, fields: $f:expr $(,)? }) => {
        $f
    };
}

/// A row's value in a core material, as the key's `Option`.
macro_rules! key_get {
    (($($p:ident).+), $m:ident) => {
        Some($m.$($p).+)
    };
    ({ get: $g:expr, set: $s:expr, fields: $f:expr $(,)? }, $m:ident) => {
        ($g)($m)
    };
}

/// Set a row's value `v` in a core material.
macro_rules! key_set {
    (($($p:ident).+), $m:ident, $v:ident) => {
        $m.$($p).+ = $v
    };
    ({ get: $g:expr, set: $s:expr, fields: $f:expr $(,)? }, $m:ident, $v:ident) => {
        ($s)(&mut $m, $v)
    };
}

material_keys! {
    density: f32 = (fluid.density), "kg/m³", "both phases (ice's 9% expansion is ignored)";
    specific_heat_solid: f64 = (heat.state.specific_heat_solid), "J/(kg·K)", "";
    specific_heat_liquid: f64 = (heat.state.specific_heat_liquid), "J/(kg·K)", "";
    conductivity_solid: f64 = (heat.conductivity_solid), "W/(m·K)", "";
    conductivity_liquid: f64 = (heat.conductivity_liquid), "W/(m·K)", "";
    melting_point: f64 = {
        get: |m: &Material| {
            let t = &m.heat.state;
            (t.solidus == t.liquidus).then_some(t.solidus)
        },
        set: |m: &mut Material, t| {
            m.heat.state.solidus = t;
            m.heat.state.liquidus = t;
        },
        fields: &["heat.state.solidus", "heat.state.liquidus"],
    }, "°C", "or solidus and liquidus for a range";
    solidus: f64 = {
        get: |m: &Material| {
            let t = &m.heat.state;
            (t.solidus != t.liquidus).then_some(t.solidus)
        },
        set: |m: &mut Material, t| m.heat.state.solidus = t,
        fields: &["heat.state.solidus"],
    }, "°C", "where a melting range starts (wax: 48)";
    liquidus: f64 = {
        get: |m: &Material| {
            let t = &m.heat.state;
            (t.solidus != t.liquidus).then_some(t.liquidus)
        },
        set: |m: &mut Material, t| m.heat.state.liquidus = t,
        fields: &["heat.state.liquidus"],
    }, "°C", "where it ends (wax: 62)";
    latent_heat: f64 = (heat.state.latent_heat), "J/kg", "";
    viscosity: f32 = (fluid.viscosity), "Pa·s", "dynamic, of the liquid";
    surface_tension: f32 = (fluid.surface_tension), "N/m", "σ of the liquid against air; 0 (the default for now) is none; water's is 0.0756 at 0 °C, molten wax's about 0.027";
    phase_blend: PhaseBlend = (solid.blend), "", "\"binary\" or \"continuous\": β follows the latent fraction; a liquid then freezes as it enters the range";
    stiffness: f32 = (solid.stiffness), "", "shape matching α, (0, 1]: gap closed per solid_substep";
    cluster_depth: u32 = (solid.clusters.depth), "", "n: layers of neighbour tetrahedra, 1–16; larger is stiffer";
    cluster_min: u32 = (solid.clusters.min), "", "particles per cluster (grow deeper until reached)";
    cluster_max: u32 = (solid.clusters.max), "", "particles per cluster (stop here), ≤ 4096";
    clusters: ClusterKind = (solid.cluster_kind), "", "\"particle\": one cluster per particle (the paper's choice), or \"tet\": one per tetrahedron";
    damping: f32 = (solid.damping), "1/s", "velocities relax towards each cluster's rigid motion (keeps momentum)";
    friction: f32 = (solid.friction), "", "Coulomb coefficient of the solid on walls, obstacles and other pieces";
    linear_deformation: f32 = (solid.linear), "", "[0, 1]: goals blend the rotation (0) with the volume-preserving linear fit (1): softer, shearable";
    plastic_yield: f32 = (solid.plastic_yield), "", "plasticity: elastic strain at which a cluster's rest shape starts to creep";
    plastic_creep: f32 = (solid.plastic_creep), "1/s", "0 = elastic (the wax preset: 0.5 from a 5% yield)";
    plastic_max: f32 = (solid.plastic_max), "", "largest plastic strain";
    rigid: bool = (solid.rigid), "", "true: each piece moves as one rigid body (ice that does not bend); stiffness, damping and the deformation keys then do not apply";
}

impl MaterialSection {
    /// A built-in material ([`Material::preset`]), every key set.
    pub fn preset(name: &str) -> Option<Self> {
        Material::preset(name).map(|m| Self::of(&m))
    }

    /// What a material of its own (no preset) may leave out: the options,
    /// off.
    pub(super) fn own_defaults() -> Self {
        Self {
            rigid: Some(false),
            surface_tension: Some(0.0),
            ..Self::default()
        }
    }

    /// The keys a material without a preset must give (all but
    /// [`Self::own_defaults`]; a melting point, or a solidus and a
    /// liquidus, for the phase change).
    pub(super) fn missing_keys(&self) -> Vec<&'static str> {
        let own = Self::own_defaults();
        let melting = ["melting_point", "solidus", "liquidus"];
        let melts =
            self.melting_point.is_some() || (self.solidus.is_some() && self.liquidus.is_some());
        let mut missing: Vec<_> = (self.given().into_iter())
            .zip(own.given())
            .filter(|&((key, given), (_, optional))| !given && !optional && !melting.contains(&key))
            .map(|((key, _), _)| key)
            .collect();
        if !melts {
            missing.push("melting_point (or solidus and liquidus)");
        }
        missing
    }

    /// The scene key of the engine's material field `field` (`"fluid.density"`
    /// is `density`), given that this section is the file's table: of
    /// `melting_point` and `solidus`/`liquidus`, the one it gives.
    pub(super) fn key_of(&self, field: &str) -> Option<&'static str> {
        let given: Vec<_> = self.given();
        let within =
            |f: &str| f == field || f.strip_prefix(field).is_some_and(|r| r.starts_with('.'));
        let sets = |k: &&MaterialKey| k.fields.iter().any(|f| within(f));
        let mut keys = MATERIAL_KEYS.iter().filter(|k| sets(k));
        let first = keys.clone().next()?.name;
        Some(
            keys.find(|k| given.contains(&(k.name, true)))
                .map_or(first, |k| k.name),
        )
    }
}

/// The `[materials.water]` lines of the scene reference (docs/scenes.md):
/// every key with the water preset's value and its comment; a key water
/// leaves out (a melting range) commented out, with the wax preset's value.
pub fn material_reference() -> String {
    let value = |name: &str| {
        let table = toml::Table::try_from(MaterialSection::preset(name)?).ok()?;
        Some(table)
    };
    let (water, wax) = (
        value("water").unwrap_or_default(),
        value("wax").unwrap_or_default(),
    );
    // An f32 as it was written (0.001, not 0.0010000000474974513).
    let shown = |v: &toml::Value| match v.as_float() {
        Some(f) if f as f32 as f64 == f => {
            let s = (f as f32).to_string();
            if s.contains(['.', 'e', 'n']) {
                s
            } else {
                s + ".0"
            }
        }
        _ => v.to_string(),
    };
    let mut out = String::new();
    for key in MATERIAL_KEYS {
        let line = match (water.get(key.name), wax.get(key.name)) {
            (Some(v), _) => format!("{} = {}", key.name, shown(v)),
            (None, Some(v)) => format!("# {} = {}", key.name, shown(v)),
            (None, None) => format!("# {} = ..", key.name),
        };
        out += &format!("{line:<31} # {}\n", key.comment());
    }
    out
}

/// Deepest cluster search a material may ask for.
pub const MAX_CLUSTER_DEPTH: u32 = 16;
/// Largest cluster a material may ask for.
pub const MAX_CLUSTER_SIZE: u32 = 4096;
/// The scene's own rules for a material whose keys are all filled in
/// (the engine checks the values, [`floe_core::Setup::check`]): its
/// melting given one way, and the limits the scene file sets beyond the
/// engine's — a latent heat (a material that melts takes some), clusters
/// no deeper than [`MAX_CLUSTER_DEPTH`] and no larger than
/// [`MAX_CLUSTER_SIZE`].
pub(super) fn validate_material(
    m: &MaterialSection,
    src: &Source,
    name: &str,
) -> Result<(), SceneError> {
    use Key::{Field, Table};
    let at = |f| [Table("materials"), Table(name), Field(f)];
    match (m.melting_point, m.solidus, m.liquidus) {
        (Some(_), None, None) | (None, Some(_), Some(_)) => {}
        _ => {
            return Err(src.error(
                &at("melting_point"),
                format!(
                "material \"{name}\" needs either melting_point or both solidus and liquidus (°C)"
            ),
            ))
        }
    }
    let latent_heat = m.latent_heat.unwrap_or(f64::NAN);
    if !(latent_heat > 0.0 && latent_heat.is_finite()) {
        return Err(src.error(
            &at("latent_heat"),
            format!("latent_heat of material \"{name}\" must be positive, got {latent_heat}"),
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

#[cfg(test)]
mod tests {
    use super::{MaterialSection, MATERIAL_KEYS};
    use floe_core::Material;

    /// A preset's keys give back the preset.
    #[test]
    fn a_preset_round_trips_through_its_keys() {
        for m in [Material::water(), Material::wax()] {
            assert_eq!(MaterialSection::of(&m).material(), m);
        }
    }

    /// Every field of the core's material is set by a key of the table:
    /// a field added to `Material` without a key fails here (the section's
    /// material starts from water's, which would leak into it).
    #[test]
    fn every_field_of_the_core_material_has_a_key() {
        let shown = format!("{:#?}", Material::water());
        let mut path: Vec<(usize, String)> = Vec::new();
        let mut leaves = Vec::new();
        for line in shown.lines() {
            let depth = line.len() - line.trim_start().len();
            let Some((name, rest)) = line.trim().split_once(": ") else {
                continue;
            };
            path.retain(|(d, _)| *d < depth);
            let full: Vec<&str> = (path.iter().map(|(_, n)| n.as_str()))
                .chain([name])
                .collect();
            if rest.ends_with('{') {
                path.push((depth, name.to_string()));
            } else {
                leaves.push(full.join("."));
            }
        }
        assert!(leaves.len() > 15, "{leaves:?}");
        for leaf in leaves {
            assert!(
                MATERIAL_KEYS
                    .iter()
                    .any(|k| k.fields.contains(&leaf.as_str())),
                "no key of the material table sets {leaf}"
            );
        }
    }
}
