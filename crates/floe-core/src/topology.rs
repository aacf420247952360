//! Stage 4 of the step (docs/design.md §2): the solid's topology follows the
//! heat stage's phase changes, and each particle gets its blend weight β
//! (paper §2.5, §2.6).
//!
//! **Melting.** A solid particle that melts (for a material with a range,
//! wax, only once it passes the liquidus) leaves the solid: the tets that
//! contain it dissolve and only the clusters that used them are rebuilt
//! ([`Solid::remove`]); no pass over the whole solid. Melting releases a
//! pin. A neighbour left with no tet has nothing to match its shape to and
//! moves as liquid does until it melts too.
//!
//! **Freezing.** A solid particle in no tet (frozen this step, or left
//! without tets by a melt) is joined to the solid near it by new tets on
//! the surface faces it sees ([`Solid::attach`]), its reference position
//! taken in the rest frame of its nearest partner's piece, so the grown
//! solid's rest shape is its current shape; with no solid near but three
//! or more such particles, they form a new solid. Otherwise it moves with
//! the liquid and is offered again next step. A liquid of a continuous
//! material freezes as it enters its range (`enthalpy`), so wax stiffens
//! across its range as it softened.
//!
//! A step the frame loop may take again shorter (its density solve may
//! fail) gives this stage a `backup`: the solid is copied into it before
//! the stage first changes it, and a rejected step copies it back
//! (`Simulation::step`), so the solid after the shorter step is the one
//! a run that took it directly has. The copy costs one pass over the
//! solid's arrays, in steps where the stage has something to do (a melt,
//! or a solid particle without tets to join).
//!
//! **β** follows the phase and the material's [`PhaseBlend`]: 1 for liquid,
//! 0 for a solid particle of a binary material (ice), the latent fraction
//! for a solid particle of a continuous one (wax between solidus and
//! liquidus). A solid particle in no cluster moves with SPH (β = 1).
//! Pinned particles have β = 0.
//!
//! **Compression held.** The density solve leaves alone the compression a
//! particle in its range (0 < β < 1) has at the start of the step, and only
//! keeps it from growing (`Particles::held_compression`): a soft solid
//! under its own weight is compressed by a few per cent in its SPH density,
//! and a particle that both the solve and shape matching move would be
//! pushed out by one and pulled back by the other every step. Measured on
//! a 10³ wax block on a 90 °C plate: without the allowance its bottom layer
//! (β ≈ 0.05–0.08), pressed between the plate and the block, kept the
//! density solve from converging, each retried step was shorter and asked
//! for a faster push (5 m/s at Δt = 20 µs), and the block blew up within
//! 0.3 s; with only the share `1 − β` held it ran, its softened bottom at
//! up to 1.2–1.7 m/s; holding all of it, 0.2–0.8 m/s. A particle that
//! passes the liquidus and leaves the solid keeps its compression as a
//! melted particle does, fading over [`MELT_RELAXATION`].
//!
//! Reads ([`View`]): the heat stage's events, the step's neighbour lists,
//! positions, masses, ids, materials, phases, latent fractions, pins,
//! density ratios, the solid. Writes: the solid, pinned, β, the
//! compression held.

use crate::enthalpy::PhaseChange;
use crate::neighbors::NeighborLists;
use crate::par::*;
use crate::params::{Params, PhaseBlend};
use crate::particles::{Particles, Phase};
use crate::solid::{self, Change, Solid};

/// Time scale (s) over which a particle that melted while compressed (soft
/// ice under load is, by up to 20%) is brought to rest density. Released at
/// once, the density solve would push it out within one step: at 0.5 ms
/// steps the meltwater under an ice bar left at 8–14 m/s.
pub const MELT_RELAXATION: f64 = 0.1;

/// Fade the compression each particle is allowed (a melted one's, and a
/// softening one's from the step before) over a step of `dt` (s).
pub fn relax_held_compression(held_compression: &mut [f32], dt: f32) {
    let fade = (-(dt as f64) / MELT_RELAXATION).exp() as f32;
    held_compression.par_iter_mut().for_each(|c| {
        if *c > 0.0 {
            *c *= fade;
            if *c < 1e-6 {
                *c = 0.0;
            }
        }
    });
}

/// What the stage reads of the particles (what the solid reads, and the
/// latent fractions), and the fields it writes.
pub struct View<'a> {
    /// What the solid reads of the particles.
    pub solid: solid::Input<'a>,
    /// Latent fractions (0 solid, 1 liquid), for β.
    pub latent_fraction: &'a [f64],
    /// Held particles.
    pub pinned: &'a mut [bool],
    /// The compression a held particle's density solve keeps.
    pub held_compression: &'a mut [f32],
    /// Each particle's share of SPH motion.
    pub beta: &'a mut [f32],
}

impl<'a> View<'a> {
    /// The stage's view of `p`.
    pub fn of(p: &'a mut Particles) -> Self {
        Self {
            solid: solid::Input {
                x: &p.x,
                mass: &p.mass,
                material: &p.material,
                phase: &p.phase,
                id: &p.id,
            },
            latent_fraction: &p.latent_fraction,
            pinned: &mut p.pinned,
            held_compression: &mut p.held_compression,
            beta: &mut p.beta,
        }
    }
}

/// Apply the melt events of `events` (particle, change) to the solid and
/// release the melted particles' pins (a melted particle's compression,
/// from `ratio`, fades over [`MELT_RELAXATION`]), then join every solid particle in
/// no tet (frozen this step, or left without tets) to the solid where it
/// can be; `neighbours` are this step's neighbour lists, `list` scratch.
/// With a `backup`, the solid is copied into it before it is first
/// changed; the second value says whether it was.
#[allow(clippy::too_many_arguments)]
pub fn apply_events(
    p: &mut View,
    params: &Params,
    solid: &mut Solid,
    events: &[(u32, PhaseChange)],
    neighbours: &NeighborLists,
    ratio: &[f32],
    list: &mut Vec<u32>,
    mut backup: Option<&mut Solid>,
) -> (Change, bool) {
    let mut saved = false;
    let mut save = |solid: &Solid| {
        if let Some(b) = backup.as_deref_mut().filter(|_| !saved) {
            b.copy_from(solid);
            saved = true;
        }
    };
    list.clear();
    list.extend(
        events
            .iter()
            .filter(|e| e.1 == PhaseChange::Melt)
            .map(|e| e.0),
    );
    for &i in list.iter() {
        p.pinned[i as usize] = false;
        p.held_compression[i as usize] = (ratio[i as usize] - 1.0).max(0.0);
    }
    if !list.is_empty() {
        save(solid);
    }
    let mut change = solid.remove(p.solid, &params.materials, list);
    list.clear();
    let phase = p.solid.phase;
    list.extend(
        (0..phase.len() as u32)
            .filter(|&i| phase[i as usize] == Phase::Solid && solid.tets_of(i as usize).is_empty()),
    );
    if !list.is_empty() {
        save(solid);
    }
    let joined = solid.attach(p.solid, params, list, neighbours);
    change.absorb(joined);
    (change, saved)
}

/// Set every particle's β from its state, and let the density solve leave
/// alone the compression (`ratio`, ρ/ρ₀) of each particle in its melting
/// range (0 < β < 1): its solid part holds its shape, and a solve that
/// pushed it out would fight shape matching every step.
pub fn update_blend(p: &mut View, params: &Params, solid: &Solid, ratio: &[f32]) {
    let View {
        solid: solid::Input {
            phase, material, ..
        },
        beta,
        latent_fraction,
        pinned,
        held_compression,
    } = p;
    let pinned = &**pinned;
    beta.par_iter_mut()
        .zip(held_compression.par_iter_mut())
        .enumerate()
        .for_each(|(i, (b, allowed))| {
            *b = if pinned[i] {
                0.0
            } else if phase[i] == Phase::Liquid || solid.owners(i).is_empty() {
                1.0
            } else {
                match params.materials[material[i] as usize].solid.blend {
                    PhaseBlend::Binary => 0.0,
                    PhaseBlend::Continuous => latent_fraction[i].clamp(0.0, 1.0) as f32,
                }
            };
            if *b > 0.0 && *b < 1.0 {
                let held = (ratio[i] - 1.0).max(0.0);
                *allowed = allowed.max(held);
            }
        });
}
