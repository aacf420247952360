//! Issue 26, surface tension at the defaults but σ (water's 0.0756 N/m,
//! given: the preset keeps it off for now), DFSPH: in zero gravity at
//! r = 0.5 mm, a drop's pressure is Young–Laplace's `2σ/R`, and a cube of
//! water pulls into a sphere.

use super::simulation;
use floe_core::{Simulation, Vec3};

/// Particle radius (m).
const RADIUS: f32 = 0.0005;
/// Water's σ at 0 °C (N/m).
const SIGMA: f32 = 0.0756;

/// A zero-gravity scene of water at 20 °C: `block` is a `[[liquid]]`
/// shape, inside a container `half` on each side of the origin.
fn scene(block: &str, half: f32) -> Simulation {
    simulation(&format!(
        "[simulation]\nparticle_radius = {RADIUS:?}\ngravity = [0.0, 0.0, 0.0]\n\
         frame_rate = 100\nframes = 10\n\
         [container]\nmin = [{m:?}, {m:?}, {m:?}]\nmax = [{half:?}, {half:?}, {half:?}]\n\
         [[liquid]]\n{block}\ntemperature = 20.0\n\
         [materials.water]\nsurface_tension = {SIGMA:?}\n",
        m = -half
    ))
}

/// The centre of mass (all particles have one mass).
fn centre(sim: &Simulation) -> Vec3 {
    let x = &sim.particles().x;
    x.iter().fold(Vec3::ZERO, |a, b| a + *b) / x.len() as f32
}

/// The radius of the sphere of the particles' volume (m).
fn equal_volume_radius(sim: &Simulation) -> f32 {
    let d = 2.0 * RADIUS;
    (3.0 * sim.particles().len() as f32 * d * d * d / (4.0 * std::f32::consts::PI)).cbrt()
}

/// Young–Laplace: a sphere of `spacings` spacings cut from the lattice,
/// run 0.5 s; the pressure of the particles within `R/2` of the centre,
/// averaged over every millisecond of 0.2–0.5 s, is `2σ/R` within 10%.
fn young_laplace(spacings: f32) {
    let radius = spacings * 2.0 * RADIUS;
    let mut sim = scene(
        &format!("sphere = {{ center = [0.0, 0.0, 0.0], radius = {radius:?} }}"),
        radius + 24.0 * RADIUS,
    );
    let r_eq = equal_volume_radius(&sim);
    let (mut sum, mut samples) = (0.0f64, 0);
    for ms in 1..=500 {
        sim.advance(0.001).unwrap();
        if ms > 200 {
            let c = centre(&sim);
            let p = sim.particles();
            let inner: Vec<f64> = (0..p.len())
                .filter(|&i| (p.x[i] - c).length() < r_eq / 2.0)
                .map(|i| p.pressure[i] as f64)
                .collect();
            sum += inner.iter().sum::<f64>() / inner.len() as f64;
            samples += 1;
        }
    }
    let pressure = sum / samples as f64;
    let expected = 2.0 * SIGMA as f64 / r_eq as f64;
    println!(
        "R = {spacings} spacings ({} particles): {pressure:.2} Pa against 2σ/R = {expected:.2} Pa ({:.3}×)",
        sim.particles().len(),
        pressure / expected
    );
    assert!(
        (pressure / expected - 1.0).abs() < 0.1,
        "R = {spacings}: the drop's pressure {pressure:.2} Pa is not 2σ/R = {expected:.2} Pa within 10%"
    );
}

#[test]
fn young_laplace_5_spacings() {
    young_laplace(5.0);
}

#[test]
fn young_laplace_10_spacings() {
    young_laplace(10.0);
}

#[test]
fn young_laplace_20_spacings() {
    young_laplace(20.0);
}

/// A 10³ cube of water pulls into a sphere: its radius of gyration
/// (each particle counted with its own `d²/4`), averaged over 0.4–0.6 s,
/// is within 1% of the sphere's of the same volume, and no particle is
/// further from the centre than that sphere's radius and a spacing.
#[test]
fn cube_pulls_into_a_sphere() {
    let d = 2.0 * RADIUS;
    let a = 5.0 * d;
    let mut sim = scene(
        &format!(
            "box = {{ min = [{m:?}, {m:?}, {m:?}], max = [{a:?}, {a:?}, {a:?}] }}",
            m = -a
        ),
        a + 24.0 * RADIUS,
    );
    let n = sim.particles().len();
    assert_eq!(n, 1000);
    let r_eq = equal_volume_radius(&sim);
    let sphere = (0.6f32).sqrt() * r_eq;
    let (mut sum, mut samples, mut farthest) = (0.0f64, 0, 0.0f32);
    for ms in (10..=600).step_by(10) {
        sim.advance(0.01).unwrap();
        let c = centre(&sim);
        let x = &sim.particles().x;
        let far = x.iter().map(|x| (*x - c).length()).fold(0.0, f32::max);
        farthest = farthest.max(if ms >= 300 { far } else { 0.0 });
        if ms >= 400 {
            let rg2 = x.iter().map(|x| (*x - c).length_squared()).sum::<f32>() / n as f32;
            sum += ((rg2 + d * d / 4.0).sqrt() / sphere) as f64;
            samples += 1;
        }
    }
    let rg = sum / samples as f64;
    println!(
        "cube: Rg {rg:.4} of the sphere's, farthest particle {:.3} R from 0.3 s on",
        farthest / r_eq
    );
    assert!(
        (rg - 1.0).abs() < 0.01,
        "the cube's radius of gyration is {rg:.4} of a sphere's"
    );
    assert!(
        farthest < r_eq + d,
        "a particle left the drop: {:.3} R from its centre",
        farthest / r_eq
    );
}
