//! Stage 4, `topology.rs`: β, the melt events, the compression held.

use super::{ice_blocks, params, solid_of, Bed};
use crate::enthalpy::PhaseChange;
use crate::params::Material;
use crate::particles::Phase;
use crate::solid::Solid;
use crate::topology::{self, relax_held_compression, MELT_RELAXATION};
use glam::Vec3;

/// The held compression fades as `c e^{−Δt/τ}`, τ = [`MELT_RELAXATION`];
/// under 10⁻⁶ it is let go; zero stays zero; and ten steps of Δt fade it
/// as one of 10 Δt (an exponential, not a per-step rule).
#[test]
fn held_compression_fades_exponentially() {
    let dt = 0.01f32;
    let mut c = vec![0.1f32, 0.0, 5e-7, 0.02];
    relax_held_compression(&mut c, dt);
    let fade = (-(dt as f64) / MELT_RELAXATION).exp() as f32;
    assert_eq!(c, vec![0.1 * fade, 0.0, 0.0, 0.02 * fade]);
    let mut many = vec![0.2f32];
    for _ in 0..10 {
        relax_held_compression(&mut many, dt);
    }
    let mut once = vec![0.2f32];
    relax_held_compression(&mut once, 10.0 * dt);
    // 10 Δt = τ: down to 1/e.
    let want = 0.2 * (-1.0f64).exp() as f32;
    assert!((many[0] - once[0]).abs() <= 1e-5 * once[0]);
    assert!(
        (once[0] - want).abs() <= 1e-5 * want,
        "{} vs {want}",
        once[0]
    );
}

/// A bed of two 2³ blocks, ice (material 0) and wax (material 1, its
/// particles at latent fraction 0.3), a liquid particle and a lone solid
/// particle in no tet; its solid.
fn mixed() -> (Bed, Solid) {
    let mut params = params();
    params.materials.push(Material::wax());
    let (mut p, tets) = ice_blocks(
        &params,
        &[
            ([2, 2, 2], Vec3::splat(0.3)),
            ([2, 2, 2], Vec3::splat(0.6)),
            ([1, 1, 1], Vec3::splat(0.8)),
            ([1, 1, 1], Vec3::splat(0.1)),
        ],
    );
    assert_eq!(p.len(), 18);
    for i in 8..16 {
        p.material[i] = 1;
        p.latent_fraction[i] = 0.3;
    }
    p.phase[16] = Phase::Liquid;
    let bed = Bed::free(params, p);
    let solid = solid_of(&bed, tets);
    (bed, solid)
}

/// β: 1 for liquid and for a solid particle in no cluster (it moves as
/// liquid), 0 for ice (a binary material) and for a pinned particle, the
/// latent fraction for wax (continuous), whose compression at the start
/// of the step is then held.
#[test]
fn beta_follows_the_phase_and_the_material() {
    let (mut bed, solid) = mixed();
    bed.p.pinned[1] = true;
    let mut ratio = vec![1.0f32; bed.p.len()];
    ratio[9] = 1.02;
    ratio[2] = 1.05;
    let mut view = topology::View::of(&mut bed.p);
    topology::update_blend(&mut view, &bed.params, &solid, &ratio);
    let p = &bed.p;
    assert!(solid.owners(16).is_empty() && solid.owners(17).is_empty());
    assert_eq!(p.beta[16], 1.0, "liquid");
    assert_eq!(p.beta[17], 1.0, "solid in no cluster");
    assert_eq!(p.beta[0], 0.0, "ice");
    assert_eq!(p.beta[1], 0.0, "pinned");
    for i in 8..16 {
        assert_eq!(p.beta[i], 0.3, "wax at latent fraction 0.3");
    }
    // Only a particle in its range (0 < β < 1) holds its compression.
    assert!((p.held_compression[9] - 0.02).abs() < 1e-6);
    assert_eq!(p.held_compression[8], 0.0);
    assert_eq!(p.held_compression[2], 0.0, "ice holds none");
    // A liquid particle of the continuous material: β = 1 still.
    bed.p.material[16] = 1;
    bed.p.latent_fraction[16] = 0.5;
    let mut view = topology::View::of(&mut bed.p);
    topology::update_blend(&mut view, &bed.params, &solid, &ratio);
    assert_eq!(bed.p.beta[16], 1.0);
}

/// A melted particle leaves the solid: its tets dissolve (and only
/// those), it is in no cluster, its pin is released, its compression is
/// held, and β makes it liquid. With a backup the solid as it was is
/// saved first.
#[test]
fn a_melted_particle_leaves_the_solid() {
    let params = params();
    let (p, tets) = ice_blocks(&params, &[([3, 3, 3], Vec3::splat(0.4))]);
    let mut bed = Bed::free(params, p);
    let mut solid = solid_of(&bed, tets.clone());
    let corner = 0;
    let had = tets.iter().filter(|t| t.contains(&(corner as u32))).count();
    assert_eq!(solid.tets_of(corner).len(), had);
    assert!(had > 0 && solid.clusters().any(|(_, m)| m.contains(&(corner as u32))));
    let (tets_before, clusters_before) = (solid.tet_count(), solid.cluster_count());
    // The heat stage flipped its phase and reported the melt.
    bed.p.phase[corner] = Phase::Liquid;
    bed.p.latent_fraction[corner] = 1.0;
    bed.p.pinned[corner] = true;
    let mut ratio = bed.ws.ratio.clone();
    ratio[corner] = 1.05;
    let events = [(corner as u32, PhaseChange::Melt)];
    let mut backup = Solid::default();
    let mut list = Vec::new();
    let mut view = topology::View::of(&mut bed.p);
    let (change, saved) = topology::apply_events(
        &mut view,
        &bed.params,
        &mut solid,
        &events,
        &bed.ws.fluid,
        &ratio,
        &mut list,
        Some(&mut backup),
    );
    topology::update_blend(&mut view, &bed.params, &solid, &ratio);
    assert!(saved);
    assert_eq!(backup.tet_count(), tets_before);
    assert_eq!(backup.cluster_count(), clusters_before);
    assert_eq!(change.tets_dissolved as usize, had);
    assert_eq!(change.tets_added, 0);
    assert_eq!(solid.tet_count(), tets_before - had);
    assert!(solid.tets_of(corner).is_empty());
    assert!(solid.owners(corner).is_empty());
    assert!(solid.clusters().all(|(_, m)| !m.contains(&(corner as u32))));
    assert!(solid.tets().all(|t| !t.contains(&(corner as u32))));
    let p = &bed.p;
    assert!(!p.pinned[corner]);
    assert!((p.held_compression[corner] - 0.05).abs() < 1e-6);
    assert_eq!(p.beta[corner], 1.0);
    // The rest is still ice, in tets and clusters.
    for i in 1..p.len() {
        assert!(!solid.tets_of(i).is_empty(), "particle {i}");
        assert_eq!(p.beta[i], 0.0, "particle {i}");
    }
}

/// With no event and every solid particle in a tet, the stage changes
/// nothing and saves nothing.
#[test]
fn no_event_no_change() {
    let params = params();
    let (p, tets) = ice_blocks(&params, &[([3, 3, 3], Vec3::splat(0.4))]);
    let mut bed = Bed::free(params, p);
    let mut solid = solid_of(&bed, tets);
    let before = solid.tet_count();
    let mut backup = Solid::default();
    let ratio = bed.ws.ratio.clone();
    let mut view = topology::View::of(&mut bed.p);
    let (change, saved) = topology::apply_events(
        &mut view,
        &bed.params,
        &mut solid,
        &[],
        &bed.ws.fluid,
        &ratio,
        &mut Vec::new(),
        Some(&mut backup),
    );
    assert!(!saved);
    assert_eq!(change, crate::solid::Change::default());
    assert_eq!(solid.tet_count(), before);
}
