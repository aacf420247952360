//! Box obstacles are walls too: liquid flows around them, never through,
//! and pushes on them; with `motion = false` nothing moves.
//!
//! Resolution: particle radius 0.01 m, a 0.2 × 0.3 × 0.2 m column (3,000
//! particles) collapsing onto a 0.06 m thick block 0.3 m downstream, for
//! 0.6 s — long enough for the surge to hit the block and climb it.

use super::{simulation, with_threads};
use floe_core::{BodyKind, Vec3};

const SCENE: &str = r#"
[simulation]
particle_radius = 0.01
[container]
min = [0.0, 0.0, 0.0]
max = [0.8, 0.5, 0.2]
[[liquid]]
box = { min = [0.0, 0.0, 0.0], max = [0.2, 0.3, 0.2] }
[[obstacle]]
box = { min = [0.5, 0.0, 0.0], max = [0.56, 0.1, 0.2] }
"#;

#[test]
fn liquid_flows_around_an_obstacle_and_pushes_it() {
    with_threads(2, || {
        let mut sim = simulation(SCENE);
        let r = 0.01;
        let (lo, hi) = (
            Vec3::new(0.5 + r, 0.0, 0.0),
            Vec3::new(0.56 - r, 0.1 - r, 0.2),
        );
        let obstacle = sim
            .bodies()
            .iter()
            .position(|b| *b == BodyKind::Obstacle(0))
            .unwrap();
        let mut push = 0.0f32;
        let mut beyond = false;
        for _ in 0..18 {
            let report = sim.advance(1.0 / 30.0).unwrap();
            assert_eq!(report.clamped, 0);
            for x in &sim.particles().x {
                assert!(
                    !(x.cmpgt(lo).all() && x.cmplt(hi).all()),
                    "a particle is inside the obstacle at {x}"
                );
                beyond |= x.x > 0.56;
            }
            push = push.max(sim.mean_body_forces()[obstacle].x);
        }
        assert!(beyond, "the surge never passed the obstacle");
        // The surge (about 1.5 m/s, 24 kg of water) pushes the block downstream.
        assert!(
            push > 1.0,
            "largest downstream force on the obstacle {push} N"
        );
    });
}

#[test]
fn thermal_only_mode_keeps_particles_in_place() {
    let text = SCENE.replace(
        "particle_radius = 0.01",
        "particle_radius = 0.01\nmotion = false",
    );
    let mut sim = simulation(&text);
    let start = sim.particles().x.clone();
    sim.advance(0.2).unwrap();
    assert_eq!(sim.particles().len(), start.len());
    let mut moved: Vec<(u32, Vec3)> = sim
        .particles()
        .id
        .iter()
        .copied()
        .zip(sim.particles().x.iter().copied())
        .collect();
    moved.sort_by_key(|(id, _)| *id);
    for ((_, x), x0) in moved.iter().zip(&start) {
        assert_eq!(x, x0);
    }
}
