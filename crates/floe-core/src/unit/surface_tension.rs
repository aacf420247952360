//! Stage 5's surface tension, `sph/surface_tension.rs`: the walls' share
//! of the colour gradient, and the net force taken out of each piece of
//! liquid.

use super::{lattice, params, water, Bed, R};
use crate::sph::surface_tension::{self, WallColour, SURFACE_GRADIENT};
use glam::Vec3;

/// A liquid block on the floor, against two walls: the floor-touching
/// particles under its middle have a full support (liquid and wall), so
/// the colour gradient with the walls' half-space share must read them
/// as inside. The walls' samples alone leave them a third of a face's
/// gradient, and the surface fill would hold them as surface.
#[test]
fn liquid_on_the_floor_is_not_surface() {
    let params = params();
    let d = params.spacing();
    let x = lattice([8, 8, 8], d, Vec3::splat(R));
    let mut bed = Bed::boxed(params.clone(), water(&params, &x), &[]);
    let walls = WallColour::new(&bed.kernel);
    let (_, pairs, _, _) = bed.sph();
    let mut checked = 0;
    for (i, xi) in x.iter().enumerate() {
        let k = (*xi - Vec3::splat(R)) / d;
        let middle = (3.0..=4.0).contains(&k.x) && (3.0..=4.0).contains(&k.z);
        if k.y > 0.5 || !middle {
            continue;
        }
        let r = pairs.fluid.range(i);
        let raw = pairs.fluid_grad[r]
            .iter()
            .fold(pairs.boundary_grad_sum[i], |a, b| a + *b);
        let fixed = walls.gradient(pairs, i);
        assert!(
            raw.length() * d > 0.2,
            "the walls' samples alone: |∇c| d = {}",
            raw.length() * d
        );
        assert!(
            fixed.length() * d < SURFACE_GRADIENT,
            "a floor particle under the block reads |∇c| d = {}",
            fixed.length() * d
        );
        checked += 1;
    }
    assert_eq!(checked, 4);
}

/// Two drops apart in free space, lattice blocks shaken off the lattice
/// (a symmetric block's net force is zero anyway): the surface force
/// pulls each particle, but neither drop as a whole moves.
#[test]
fn each_piece_of_liquid_keeps_its_momentum() {
    let mut params = params();
    params.materials[0].fluid.surface_tension = 0.0756;
    let d = params.spacing();
    let mut x = lattice([5, 5, 5], d, Vec3::splat(0.3));
    let far = lattice([4, 6, 3], d, Vec3::splat(0.6));
    let split = x.len();
    x.extend(far);
    // A fixed shake of up to a tenth of a spacing, different per particle.
    for (i, x) in x.iter_mut().enumerate() {
        let h = |k: u32| {
            ((i as u32)
                .wrapping_mul(2_654_435_761)
                .wrapping_add(k * 40_503)
                % 1000) as f32
                / 1000.0
                - 0.5
        };
        *x += Vec3::new(h(1), h(2), h(3)) * (0.2 * d);
    }
    let mut bed = Bed::free(params.clone(), water(&params, &x));
    let kernel = bed.kernel;
    let dt = 1e-3;
    let (mut view, pairs, _, s) = bed.sph();
    s.liquid = vec![true; x.len()];
    surface_tension::apply(
        &mut view,
        &params,
        &kernel,
        pairs,
        &s.liquid.clone(),
        &mut s.surface,
        dt,
    );
    let (v, m) = (&*view.v, view.mass);
    for part in [0..split, split..x.len()] {
        let net = part.clone().fold(Vec3::ZERO, |a, i| a + v[i] * m[i]);
        let scale: f32 = part.clone().map(|i| v[i].length() * m[i]).sum();
        assert!(scale > 0.0, "no surface force");
        assert!(
            net.length() < 1e-5 * scale,
            "a drop's net {net} against {scale}"
        );
    }
}
