//! Stage 7, `contact.rs`: the solid against the container, obstacles and
//! its other pieces.

use super::{ice_blocks, momentum, momentum_scale, params, solid_of, Bed, R};
use crate::contact::{self, Around, Input};
use crate::solid::Solid;
use glam::Vec3;

/// Resolve the bed's contacts on its own positions and velocities;
/// returns how many particles touched something.
fn resolve(bed: &mut Bed, solid: &Solid) -> u32 {
    let around = Around {
        boundary: &bed.boundary,
        solid,
        neighbours: &bed.ws.fluid,
    };
    let (input, x, v) = Input::split(&mut bed.p);
    contact::resolve(input, &bed.params, around, x, v, &mut bed.ws.contact)
}

/// A 2³ block of ice resting on the floor (its bottom layer one radius up,
/// where the contact stage holds it) and another in mid-air.
fn two_blocks() -> (Bed, Solid) {
    let params = params();
    let d = params.spacing();
    let (p, tets) = ice_blocks(
        &params,
        &[
            ([2, 2, 2], Vec3::new(0.3, R, 0.3)),
            ([2, 2, 2], Vec3::new(0.6, 0.5, 0.6)),
        ],
    );
    assert_eq!(p.x[8], Vec3::new(0.6, 0.5, 0.6));
    let mut bed = Bed::boxed(params, p, &[]);
    let solid = solid_of(&bed, tets);
    assert!(!solid.owners(0).is_empty() && !solid.owners(8).is_empty());
    assert!((bed.p.x[7] - bed.p.x[0]).length() > d);
    bed.refresh();
    (bed, solid)
}

/// A solid particle pushed below the floor is put back on it (one radius
/// up) with no velocity into it, and Coulomb friction takes `μ |v_n|` off
/// its sliding speed; the block in mid-air, and the particles resting on
/// the floor without moving into it, are untouched, bit for bit.
#[test]
fn a_particle_below_the_floor_is_put_back_on_it() {
    let (mut bed, solid) = two_blocks();
    let mu = bed.params.materials[0].solid.friction;
    assert_eq!(mu, 0.5);
    bed.p.x[0].y = R - 0.004;
    bed.p.v[0] = Vec3::new(2.0, -1.0, 0.0);
    for i in 8..16 {
        bed.p.v[i] = Vec3::new(0.1 * i as f32, -0.3, 0.2);
    }
    let (x0, v0) = (bed.p.x.clone(), bed.p.v.clone());
    let touched = resolve(&mut bed, &solid);
    assert_eq!(touched, 1);
    let (x, v) = (bed.p.x[0], bed.p.v[0]);
    assert_eq!(x, Vec3::new(x0[0].x, R, x0[0].z));
    assert_eq!(v.y, 0.0);
    // Slides at 2 − μ·1 = 1.5 m/s.
    assert!((v.x - (2.0 - mu)).abs() < 1e-6, "{v}");
    for i in 1..16 {
        assert_eq!((bed.p.x[i], bed.p.v[i]), (x0[i], v0[i]), "particle {i}");
    }
}

/// A particle leaving the floor, or sliding on it, is not held back.
#[test]
fn a_particle_on_the_floor_moving_up_or_along_is_free() {
    let (mut bed, solid) = two_blocks();
    bed.p.v[0] = Vec3::new(0.0, 0.5, 0.0);
    bed.p.v[1] = Vec3::new(0.7, 0.0, -0.2);
    let v0 = bed.p.v.clone();
    assert_eq!(resolve(&mut bed, &solid), 0);
    assert_eq!(bed.p.v, v0);
}

/// A solid particle inside an obstacle (grown by r) leaves it across the
/// nearest face with no velocity into it.
#[test]
fn a_particle_inside_an_obstacle_leaves_across_the_nearest_face() {
    let params = params();
    let (p, tets) = ice_blocks(&params, &[([2, 2, 2], Vec3::new(0.3, 0.3, 0.3))]);
    let obstacle = (Vec3::new(0.5, 0.0, 0.2), Vec3::new(0.7, 0.2, 0.6));
    let mut bed = Bed::boxed(params, p, &[obstacle]);
    let solid = solid_of(&bed, tets);
    // Just under the obstacle's top face (grown by r: at 0.21), moving down.
    bed.p.x[0] = Vec3::new(0.6, 0.205, 0.4);
    bed.p.v[0] = Vec3::new(0.0, -1.0, 0.0);
    assert_eq!(resolve(&mut bed, &solid), 1);
    assert!((bed.p.x[0] - Vec3::new(0.6, 0.2 + R, 0.4)).length() < 1e-6);
    assert_eq!(bed.p.v[0], Vec3::ZERO);
}

/// Two separate pieces closer than a spacing are pushed apart half each
/// and their approach stopped: momentum is conserved (Σ m v and Σ m Δx
/// unchanged to round-off) and the facing pairs no longer approach.
#[test]
fn two_pieces_in_contact_are_separated_symmetrically() {
    let params = params();
    let d = params.spacing();
    let gap = 0.8 * d;
    let a = Vec3::new(0.4, 0.4, 0.4);
    let b = a + Vec3::new(d + gap, 0.0, 0.0);
    let (mut p, tets) = ice_blocks(&params, &[([2, 2, 2], a), ([2, 2, 2], b)]);
    for i in 0..16 {
        let side = if i < 8 { 1.0 } else { -1.0 };
        p.v[i] = Vec3::new(0.5 * side, 0.3 * side, 0.0);
    }
    let mut bed = Bed::boxed(params, p, &[]);
    let solid = solid_of(&bed, tets);
    let (x0, v0) = (bed.p.x.clone(), bed.p.v.clone());
    let touched = resolve(&mut bed, &solid);
    assert_eq!(touched, 8, "the four facing pairs");
    let mass = bed.p.mass.clone();
    let (p0, p1) = (momentum(&mass, &v0), momentum(&mass, &bed.p.v));
    let scale = momentum_scale(&mass, &v0);
    let dx: Vec<Vec3> = bed.p.x.iter().zip(&x0).map(|(a, b)| *a - *b).collect();
    let shift = momentum(&mass, &dx);
    for a in 0..3 {
        assert!(
            (p1[a] - p0[a]).abs() <= 1e-6 * scale,
            "Σ m v {p0:?} → {p1:?}"
        );
        assert!(shift[a].abs() <= 1e-9, "Σ m Δx = {shift:?}");
    }
    // Facing pairs: particle i of A at x = a.x + d and i + 8 of B.
    for i in (1..8).step_by(2) {
        let j = i + 7;
        assert_eq!(bed.p.x[j].y, bed.p.x[i].y);
        let l = bed.p.x[j].x - bed.p.x[i].x;
        assert!((l - d).abs() < 1e-6, "pushed to a spacing: {l}");
        let approach = bed.p.v[j].x - bed.p.v[i].x;
        assert!(approach >= -1e-6, "still approaching at {approach}");
        // Friction slowed their relative sliding (0.6 m/s) by μ·1 m/s.
        let slide = bed.p.v[i].y - bed.p.v[j].y;
        assert!(slide.abs() < 0.6 - 1e-3, "{slide}");
    }
}
