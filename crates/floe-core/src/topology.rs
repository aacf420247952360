//! Stage 4 of the step (DESIGN.md §2): the solid's topology and each
//! particle's blend weight β (paper §2.5, §2.6).
//!
//! β follows the phase and the material's [`PhaseBlend`]: 1 for liquid,
//! 0 for a solid particle of a binary material (ice), the latent fraction
//! for a solid particle of a continuous one (wax between solidus and
//! liquidus). A solid particle that belongs to no tet has nothing to match
//! its shape to: it moves on its own, with SPH (β = 1). Pinned particles
//! have β = 0.
//!
//! Melting and freezing do not change the tets yet: the heat stage's events
//! are applied to the phase only (local tet and cluster updates are the
//! next step of the solid).
//!
//! Reads: phase, latent fraction, pinned, the solid's incidence. Writes: β.

use crate::params::{Params, PhaseBlend};
use crate::particles::{Particles, Phase};
use crate::solid::Solid;
use rayon::prelude::*;

/// Set every particle's β from its state.
pub fn update_blend(p: &mut Particles, params: &Params, solid: &Solid) {
    let Particles {
        beta,
        phase,
        latent_fraction,
        pinned,
        material,
        ..
    } = p;
    beta.par_iter_mut().enumerate().for_each(|(i, b)| {
        *b = if pinned[i] {
            0.0
        } else if phase[i] == Phase::Liquid || solid.owners(i).is_empty() {
            1.0
        } else {
            match params.solids[material[i] as usize].blend {
                PhaseBlend::Binary => 0.0,
                PhaseBlend::Continuous => latent_fraction[i].clamp(0.0, 1.0) as f32,
            }
        };
    });
}
