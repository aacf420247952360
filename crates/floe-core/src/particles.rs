//! Particle storage: one struct of arrays for every simulated particle.
//!
//! Index `i` is a particle's current slot; slots are permuted when the
//! neighbour stage reorders particles along a space-filling curve for cache
//! locality. `id` is the stable identity that survives every reorder: outputs
//! carry it, and anything that must refer to a particle across steps either
//! stores the id, is permuted in [`Particles::permute`], or is remapped
//! right after it by `Solid::remap` (`step::reorder`).

pub use crate::enthalpy::Phase;
use crate::enthalpy::ThermalMaterial;
use glam::Vec3;

/// All simulated (non-boundary) particles.
#[derive(Clone, Debug, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Particles {
    /// Stable particle id, assigned at creation, never reused.
    pub id: Vec<u32>,
    /// Position (m).
    pub x: Vec<Vec3>,
    /// Velocity (m/s).
    pub v: Vec<Vec3>,
    /// Mass (kg): rest density × spacing³.
    pub mass: Vec<f32>,
    /// Index into the scene's material table.
    pub material: Vec<u16>,
    /// Specific enthalpy (J/kg) from the solid at absolute zero: the thermal
    /// state (`enthalpy.rs`); f64 like every thermal quantity.
    pub enthalpy: Vec<f64>,
    /// Temperature (°C), derived from `enthalpy`.
    pub temperature: Vec<f64>,
    /// Latent fraction (0 = no latent heat absorbed or all released, 1 = all
    /// absorbed), derived from `enthalpy`.
    pub latent_fraction: Vec<f64>,
    /// Phase.
    pub phase: Vec<Phase>,
    /// Density (kg/m³) from the last density stage.
    pub density: Vec<f32>,
    /// Pressure (Pa) from the last pressure solve.
    pub pressure: Vec<f32>,
    /// DFSPH: accumulated stiffness of the density solve (m²/s², pressure / ρ),
    /// kept across steps as the warm start.
    pub kappa_density: Vec<f32>,
    /// DFSPH: accumulated stiffness of the divergence solve, the same way.
    pub kappa_divergence: Vec<f32>,
    /// Compression (density ratio − 1) the density solve leaves alone: that
    /// of a particle when it melted, fading over
    /// the topology stage's `MELT_RELAXATION`, and that of a particle in its
    /// melting range (0 < β < 1), which its solid part holds; 0 for everyone
    /// else. Set by the topology stage.
    pub held_compression: Vec<f32>,
    /// Blend weight β ∈ [0, 1] of the final motion (paper eqs. (2)(3)): 1
    /// moves with SPH, 0 with shape matching. Set by the topology stage.
    pub beta: Vec<f32>,
    /// Held in place (a clamped end of a beam): never moves.
    pub pinned: Vec<bool>,
}

impl Particles {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True when there are no particles.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Reserve room for `n` more particles.
    pub fn reserve(&mut self, n: usize) {
        self.id.reserve(n);
        self.x.reserve(n);
        self.v.reserve(n);
        self.mass.reserve(n);
        self.material.reserve(n);
        self.enthalpy.reserve(n);
        self.temperature.reserve(n);
        self.latent_fraction.reserve(n);
        self.phase.reserve(n);
        self.density.reserve(n);
        self.pressure.reserve(n);
        self.kappa_density.reserve(n);
        self.kappa_divergence.reserve(n);
        self.held_compression.reserve(n);
        self.beta.reserve(n);
        self.pinned.reserve(n);
    }

    /// Append one particle at rest density with the thermal state of
    /// `phase` at `temperature` (°C) in `thermal`; its id is its creation index.
    #[allow(clippy::too_many_arguments)]
    pub fn push(
        &mut self,
        x: Vec3,
        v: Vec3,
        mass: f32,
        rest_density: f32,
        material: u16,
        thermal: &ThermalMaterial,
        temperature: f64,
        phase: Phase,
    ) {
        let h = thermal.enthalpy(temperature, phase);
        self.id.push(self.x.len() as u32);
        self.x.push(x);
        self.v.push(v);
        self.mass.push(mass);
        self.material.push(material);
        self.enthalpy.push(h);
        self.temperature.push(thermal.temperature(h));
        self.latent_fraction.push(thermal.latent_fraction(h));
        self.phase.push(phase);
        self.density.push(rest_density);
        self.pressure.push(0.0);
        self.kappa_density.push(0.0);
        self.kappa_divergence.push(0.0);
        self.held_compression.push(0.0);
        self.beta.push(match phase {
            Phase::Liquid => 1.0,
            Phase::Solid => 0.0,
        });
        self.pinned.push(false);
    }

    /// Make `self` a copy of `other`, reusing `self`'s buffers (no
    /// allocation once warm): the frame loop's snapshot of a step it may
    /// have to take again.
    pub fn copy_from(&mut self, other: &Particles) {
        self.id.clone_from(&other.id);
        self.x.clone_from(&other.x);
        self.v.clone_from(&other.v);
        self.mass.clone_from(&other.mass);
        self.material.clone_from(&other.material);
        self.enthalpy.clone_from(&other.enthalpy);
        self.temperature.clone_from(&other.temperature);
        self.latent_fraction.clone_from(&other.latent_fraction);
        self.phase.clone_from(&other.phase);
        self.density.clone_from(&other.density);
        self.pressure.clone_from(&other.pressure);
        self.kappa_density.clone_from(&other.kappa_density);
        self.kappa_divergence.clone_from(&other.kappa_divergence);
        self.held_compression.clone_from(&other.held_compression);
        self.beta.clone_from(&other.beta);
        self.pinned.clone_from(&other.pinned);
    }

    /// Move particle `order[k]` to slot `k`, for every array. `scratch` is
    /// reused between calls so that a reorder allocates nothing once warm.
    pub fn permute(&mut self, order: &[u32], scratch: &mut PermuteScratch) {
        debug_assert_eq!(order.len(), self.len());
        permute_into(&mut self.id, order, &mut scratch.u32s);
        permute_into(&mut self.x, order, &mut scratch.vec3s);
        permute_into(&mut self.v, order, &mut scratch.vec3s);
        permute_into(&mut self.mass, order, &mut scratch.f32s);
        permute_into(&mut self.material, order, &mut scratch.u16s);
        permute_into(&mut self.enthalpy, order, &mut scratch.f64s);
        permute_into(&mut self.temperature, order, &mut scratch.f64s);
        permute_into(&mut self.latent_fraction, order, &mut scratch.f64s);
        permute_into(&mut self.phase, order, &mut scratch.phases);
        permute_into(&mut self.density, order, &mut scratch.f32s);
        permute_into(&mut self.pressure, order, &mut scratch.f32s);
        permute_into(&mut self.kappa_density, order, &mut scratch.f32s);
        permute_into(&mut self.kappa_divergence, order, &mut scratch.f32s);
        permute_into(&mut self.held_compression, order, &mut scratch.f32s);
        permute_into(&mut self.beta, order, &mut scratch.f32s);
        permute_into(&mut self.pinned, order, &mut scratch.bools);
    }
}

/// Reusable buffers for [`Particles::permute`].
#[derive(Clone, Debug, Default)]
pub struct PermuteScratch {
    u32s: Vec<u32>,
    u16s: Vec<u16>,
    f32s: Vec<f32>,
    f64s: Vec<f64>,
    vec3s: Vec<Vec3>,
    phases: Vec<Phase>,
    bools: Vec<bool>,
}

/// `data[k] ← data[order[k]]`, through `scratch` (no allocation once warm).
pub(crate) fn permute_into<T: Copy>(data: &mut Vec<T>, order: &[u32], scratch: &mut Vec<T>) {
    scratch.clear();
    scratch.extend(order.iter().map(|&i| data[i as usize]));
    std::mem::swap(data, scratch);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn permute_and_copy_keep_every_field_with_its_id() {
        let mut p = Particles::default();
        let water = crate::params::Material::water().heat.state;
        for i in 0..5 {
            let f = i as f32;
            p.push(
                Vec3::splat(f),
                Vec3::new(f, 0.0, 0.0),
                f + 1.0,
                1000.0,
                i as u16,
                &water,
                f as f64 + 1.0,
                Phase::Liquid,
            );
        }
        // A copy into used buffers carries every field (Debug prints them all).
        let mut copy = Particles::default();
        copy.push(
            Vec3::ONE,
            Vec3::ONE,
            9.0,
            1.0,
            7,
            &water,
            50.0,
            Phase::Solid,
        );
        copy.copy_from(&p);
        assert_eq!(format!("{copy:?}"), format!("{p:?}"));
        let mut s = PermuteScratch::default();
        p.permute(&[3, 0, 4, 1, 2], &mut s);
        assert_eq!(p.id, vec![3, 0, 4, 1, 2]);
        for k in 0..5 {
            let f = p.id[k] as f32;
            assert_eq!(p.x[k], Vec3::splat(f));
            assert_eq!(p.v[k].x, f);
            assert_eq!(p.mass[k], f + 1.0);
            assert_eq!(p.material[k] as u32, p.id[k]);
            assert!((p.temperature[k] - (f as f64 + 1.0)).abs() < 1e-9);
            assert_eq!(p.enthalpy[k], water.enthalpy(f as f64 + 1.0, Phase::Liquid));
        }
    }
}
