//! Stage 5, `sph/wcsph.rs`: Tait pressure and the symmetric pressure
//! force of WCSPH [BT07].

use super::{lattice, momentum, momentum_scale, params, water, Bed};
use crate::params::{PressureSolver, WcsphParams};
use crate::sph::wcsph;
use glam::Vec3;

const SOUND: f32 = 20.0;

/// An `n³` lattice block centred at 0.5 at `scale` times the spacing,
/// solved by WCSPH at the speed of sound [`SOUND`].
fn block(n: i32, scale: f32) -> Bed {
    let mut params = params();
    params.solver = PressureSolver::Wcsph(WcsphParams {
        speed_of_sound: SOUND,
    });
    let d = params.spacing() * scale;
    let half = 0.5 * (n - 1) as f32 * d;
    let x = lattice([n; 3], d, Vec3::splat(0.5 - half));
    let p = water(&params, &x);
    Bed::free(params, p)
}

/// One pressure update of `dt` on the bed.
fn push(bed: &mut Bed, dt: f32) {
    let params = bed.params.clone();
    let PressureSolver::Wcsph(w) = &params.solver else {
        unreachable!()
    };
    let (mut view, pairs, ratio, s) = bed.sph();
    wcsph::apply_pressure(&mut view, &params, w, pairs, ratio, &mut s.accel, dt);
}

/// The pressure is the Tait equation `B((ρ/ρ₀)⁷ − 1)`, `B = ρ₀c²/7`, for a
/// compressed particle and zero (not negative) for an expanded one;
/// at the lattice's rest density nothing moves.
#[test]
fn pressure_follows_the_equation_of_state() {
    let mut bed = block(6, 0.98);
    push(&mut bed, 1e-3);
    let b = 1000.0 * SOUND * SOUND / 7.0;
    let (mut compressed, mut expanded) = (0, 0);
    for i in 0..bed.p.len() {
        let r = bed.ws.ratio[i];
        let want = (b * (r.powi(7) - 1.0)).max(0.0);
        let got = bed.p.pressure[i];
        assert!(
            (got - want).abs() <= 1e-4 * want.max(1.0),
            "ρ̂ = {r}: p = {got}, Tait {want}"
        );
        if r > 1.0 {
            compressed += 1;
            assert!(got > 0.0);
        } else {
            expanded += 1;
            assert_eq!(got, 0.0);
        }
    }
    assert!(compressed > 0 && expanded > 0, "{compressed} / {expanded}");
    // On the lattice every ratio is at or below one: no pressure, no push.
    let mut rest = block(6, 1.0);
    push(&mut rest, 1e-3);
    assert!(rest.p.pressure.iter().all(|&p| p == 0.0));
    assert!(rest.p.v.iter().all(|v| *v == Vec3::ZERO));
}

/// The pressure forces are pairwise antisymmetric: a free compressed block
/// gains no momentum (Σ m v stays zero to round-off) while each particle
/// gains speed, outwards.
#[test]
fn pressure_forces_conserve_momentum() {
    let mut bed = block(7, 0.97);
    push(&mut bed, 1e-3);
    let total = momentum(&bed.p.mass, &bed.p.v);
    let scale = momentum_scale(&bed.p.mass, &bed.p.v);
    assert!(scale > 0.0);
    for (a, t) in total.iter().enumerate() {
        assert!(
            t.abs() <= 1e-5 * scale,
            "axis {a}: Σ m v = {total:?} of {scale}"
        );
    }
    // Each particle's acceleration is Δv/Δt; outward on the block's faces.
    let centre = Vec3::splat(0.5);
    let corner = 0;
    assert!(bed.p.v[corner].dot(bed.p.x[corner] - centre) > 0.0);
}

/// For two particles alone the force is along the line between them and
/// of equal size on both, with the acceleration the formula gives:
/// `a_i = −m (p_i/ρ_i² + p_j/ρ_j²) ∇W_ij` (self term zero).
#[test]
fn a_pair_pushes_apart_along_its_line_by_the_formula() {
    let mut params = params();
    params.solver = PressureSolver::Wcsph(WcsphParams {
        speed_of_sound: SOUND,
    });
    let d = params.spacing();
    let off = Vec3::new(0.3, 0.2, -0.1).normalize() * (0.4 * d);
    let x = [Vec3::splat(0.5), Vec3::splat(0.5) + off];
    let p = water(&params, &x);
    let mut bed = Bed::free(params, p);
    // Alone they are far below rest density: give each a compression.
    for i in 0..2 {
        bed.ws.ratio[i] = 1.02;
        bed.p.density[i] = 1020.0;
    }
    let dt = 1e-4;
    push(&mut bed, dt);
    let m = bed.p.mass[0];
    let pr = bed.p.pressure[0] / (1020.0 * 1020.0);
    let a0 = -bed.kernel.grad(-off, off.length()) * (m * 2.0 * pr);
    let got = bed.p.v[0] / dt;
    assert!((got - a0).length() <= 1e-4 * a0.length(), "{got} vs {a0}");
    assert!((bed.p.v[0] + bed.p.v[1]).length() <= 1e-6 * bed.p.v[0].length());
    assert!(bed.p.v[1].dot(off) > 0.0, "particle 1 pushed away from 0");
}
