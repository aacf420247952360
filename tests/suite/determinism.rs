//! The same scene gives bit-identical frames for any thread count.
//!
//! A small dam break (particle radius 0.02 m, 2,000 particles), an ice
//! cube dropped into water (1,725 particles) and a cold cube melting on a
//! hot plate under a freezing drop, for 0.5 s each — long enough for
//! several reorders, a wall impact, the cube's splash and phase changes
//! both ways — on local
//! pools of 1 and 2 threads (the global pool can be set only once per
//! process).

use super::{simulation, with_threads};

const SCENE: &str = r#"
[simulation]
particle_radius = 0.02
[container]
min = [0.0, 0.0, 0.0]
max = [1.2, 0.8, 0.4]
[[liquid]]
box = { min = [0.0, 0.0, 0.0], max = [0.4, 0.5, 0.4] }
"#;

/// An ice cube dropped into water that settled first (coupled mode), shape
/// matching, contacts, the liquid's force on the solid and the solid's
/// pieces answering the pressure solve all in play.
const ICE_IN_WATER: &str = r#"
[simulation]
particle_radius = 0.01
[container]
min = [0.0, 0.0, 0.0]
max = [0.3, 0.4, 0.2]
[[liquid]]
box = { min = [0.0, 0.0, 0.0], max = [0.3, 0.1, 0.2] }
settle = 0.2
[[solid]]
box = { min = [0.1, 0.15, 0.06], max = [0.2, 0.25, 0.16] }
angular_velocity = [1.0, 0.0, 2.0]
"#;

/// Melting and freezing at once: a cold cube on a hot plate under a drop
/// of near-freezing water (the topology stage's melts, cuts, freezes and
/// frame merges all in play).
pub(super) const MELT_AND_FREEZE: &str = r#"
[simulation]
particle_radius = 0.01
[thermal]
time_scale = 10000.0
[air]
temperature = -40.0
heat_transfer = 100.0
[container]
min = [0.0, 0.0, 0.0]
max = [0.3, 0.4, 0.3]
floor_temperature = 90.0
[[solid]]
box = { min = [0.1, 0.0, 0.1], max = [0.2, 0.1, 0.2] }
temperature = -40.0
[[liquid]]
sphere = { center = [0.15, 0.14, 0.15], radius = 0.035 }
temperature = 0.5
"#;

fn run(scene: &str, threads: usize) -> (Vec<u8>, Vec<u8>) {
    with_threads(threads, || {
        let mut sim = simulation(scene);
        let (mut melted, mut frozen) = (0, 0);
        for _ in 0..15 {
            let r = sim.advance(1.0 / 30.0).unwrap();
            (melted, frozen) = (melted + r.melted, frozen + r.frozen);
        }
        if scene == MELT_AND_FREEZE {
            assert!(melted > 0 && frozen > 0, "melted {melted}, frozen {frozen}");
        }
        let (mut vtu, mut ply) = (Vec::new(), Vec::new());
        let mut piece = Vec::new();
        sim.piece_labels(&mut piece);
        floe::io::vtu::write_frame_to(&mut vtu, sim.particles(), &piece).unwrap();
        floe::io::ply::write_frame_to(&mut ply, sim.particles(), &piece).unwrap();
        (vtu, ply)
    })
}

#[test]
fn one_and_two_threads_give_identical_frames() {
    for scene in [SCENE, ICE_IN_WATER, MELT_AND_FREEZE] {
        let one = run(scene, 1);
        let two = run(scene, 2);
        assert!(one.0 == two.0, "VTU frames differ between 1 and 2 threads");
        assert!(one.1 == two.1, "PLY frames differ between 1 and 2 threads");
    }
}
