//! Issue 25, part 1: liquid that lies on a surface rests where its sphere
//! touches it, with its centre one radius `r` from the face, in both
//! solvers: a lone particle on the floor, on an obstacle's top and against
//! a wall under sideways gravity, and films one and two particles thick
//! that cover the floor or the wall. Before the walls' contact for liquid
//! under rest density (`floe_core::contact::resolve_liquid`) a lone
//! particle sank to 0.28 r above the floor, and the bottom of a film to
//! 0.28–0.6 r.

use super::{simulation, with_threads};
use floe_core::Simulation;

const R: f64 = 0.01;

/// Where a case's liquid lies, and what it is measured against.
#[derive(Clone, Copy, Debug)]
enum Surface {
    /// The container's floor (the face at y = 0).
    Floor,
    /// The top of an obstacle box 8 cm high.
    Obstacle,
    /// The container's face at x = 0, gravity along −x.
    Wall,
}

/// A scene of liquid on `surface`, `solver` "dfsph" or "wcsph": one
/// particle dropped from 6 cm (`layers` 0), or a film of `layers`
/// particles sampled on a 12 × 12 cm face that it covers.
fn scene(solver: &str, surface: Surface, layers: usize) -> String {
    let d = 2.0 * R;
    let (film, container, obstacle, gravity) = match (surface, layers) {
        (Surface::Floor, 0) => (
            [0.2, 0.06, 0.2],
            [0.22, 0.06 + d, 0.22],
            "",
            [0.0, -9.81, 0.0],
        ),
        (Surface::Floor, k) => ([0.0; 3], [0.12, k as f64 * d, 0.12], "", [0.0, -9.81, 0.0]),
        (Surface::Wall, 0) => (
            [0.06, 0.2, 0.2],
            [0.06 + d, 0.22, 0.22],
            "",
            [-9.81, 0.0, 0.0],
        ),
        (Surface::Wall, k) => ([0.0; 3], [k as f64 * d, 0.12, 0.12], "", [-9.81, 0.0, 0.0]),
        (Surface::Obstacle, _) => (
            [0.2, 0.14, 0.2],
            [0.22, 0.14 + d, 0.22],
            "[[obstacle]]\nbox = { min = [0.1, 0.0, 0.1], max = [0.32, 0.08, 0.32] }\n",
            [0.0, -9.81, 0.0],
        ),
    };
    // A film covers the container's face: the container is its size.
    let size = if layers > 0 {
        match surface {
            Surface::Wall => [0.3, 0.12, 0.12],
            _ => [0.12, 0.3, 0.12],
        }
    } else {
        [0.42, 0.3, 0.42]
    };
    format!(
        r#"
[simulation]
particle_radius = {R}
solver = "{solver}"
gravity = {gravity:?}
[container]
min = [0.0, 0.0, 0.0]
max = {size:?}
{obstacle}
[[liquid]]
box = {{ min = {film:?}, max = {container:?} }}
temperature = 20.0
"#
    )
}

/// Each liquid particle's distance (m) from the face it lies on.
fn heights(sim: &Simulation, surface: Surface) -> Vec<f64> {
    let p = sim.particles();
    p.x.iter()
        .map(|x| match surface {
            // The container's box is the region its liquid fills, its
            // faces the walls' surfaces.
            Surface::Floor => x.y as f64,
            Surface::Wall => x.x as f64,
            Surface::Obstacle => x.y as f64 - 0.08,
        })
        .collect()
}

#[test]
fn drops_and_films_rest_one_radius_from_the_face_they_lie_on() {
    let cases = [
        (Surface::Floor, 0),
        (Surface::Obstacle, 0),
        (Surface::Wall, 0),
        (Surface::Floor, 1),
        (Surface::Floor, 2),
        (Surface::Wall, 1),
        (Surface::Wall, 2),
    ];
    let mut failures = Vec::new();
    for solver in ["dfsph", "wcsph"] {
        for (surface, layers) in cases {
            let mut sim = simulation(&scene(solver, surface, layers));
            assert_eq!(
                sim.particles().len(),
                if layers == 0 { 1 } else { 36 * layers },
                "{solver} {surface:?} {layers}"
            );
            with_threads(2, || sim.advance(2.0)).unwrap();
            let h = heights(&sim, surface);
            let lowest = h.iter().copied().fold(f64::INFINITY, f64::min);
            // The film's bottom layer: the particles within a radius of
            // the lowest one.
            let bottom: Vec<f64> = h.iter().copied().filter(|&y| y < lowest + R).collect();
            let mean = bottom.iter().sum::<f64>() / bottom.len() as f64 / R;
            let m = sim.measure();
            let mass: f64 = sim.particles().mass.iter().map(|&m| m as f64).sum();
            let (fastest, rms) = (m.max_speed, (2.0 * m.kinetic_energy / mass).sqrt());
            eprintln!(
                "{solver} {surface:?} {layers} layers: bottom at {mean:.3} r (lowest {:.3} r), fastest {fastest:.4} m/s, rms {rms:.4} m/s",
                lowest / R
            );
            // Within 10% of one radius, and at rest after 2 s (a WCSPH
            // film two particles thick still rings at 0.9 cm/s rms).
            if (mean - 1.0).abs() > 0.1 || rms > 0.01 {
                failures.push(format!(
                    "{solver} {surface:?} {layers}: {mean:.3} r, rms {rms:.4} m/s"
                ));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "not at rest one radius from the face: {failures:?}"
    );
}
