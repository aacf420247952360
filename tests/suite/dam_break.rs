//! Dam break against the experiment of Martin & Moyce (1952), "An
//! experimental study of the collapse of liquid columns on a rigid
//! horizontal plane", Phil. Trans. R. Soc. A 244, 312–324, Table 2: the
//! column of height 2a on a base a (n² = 2, a = 2.25 in). Dimensionless
//! surge front Z = z/a, measured from the column's back wall (Z = 1 at the
//! start), against T = n t √(g/a) = t √(2g/a).
//!
//! Walls are free-slip (the default). The experiment's gate took time to
//! lift, so its front starts late: ours leads it by a constant time, the
//! same at every resolution and column size, and the shape of Z(T) matches
//! once that offset is taken out. Fitted on the runs below (least squares
//! of the largest deviation): ΔT = 0.28 at 10 and at 20 particles per
//! column width, for a = 0.1 m and a = 0.05 m alike (0.33 at 40 per width,
//! a = 0.057 m, in `floe bench`'s range); the test takes ΔT = 0.3.
//!
//! Resolution: 10 and 20 particles across the column, 4 deep in a
//! quasi-2D tank (800 and 3,200 particles), 0.5–3 s each to T = 3.3; and
//! the experiment's own column at 40 across (12,800 particles, ~12 s).

use super::{simulation, with_threads};

/// Martin & Moyce 1952, Table 2 (n² = 2): (T, Z).
const MARTIN_MOYCE_N2_2: [(f64, f64); 15] = [
    (0.41, 1.11),
    (0.84, 1.22),
    (1.19, 1.44),
    (1.43, 1.67),
    (1.63, 1.89),
    (1.83, 2.11),
    (1.98, 2.33),
    (2.20, 2.56),
    (2.32, 2.78),
    (2.51, 3.00),
    (2.65, 3.22),
    (2.83, 3.44),
    (2.98, 3.67),
    (3.11, 3.89),
    (3.33, 4.11),
];

/// The time (in units of T) by which the released column leads the
/// experiment, whose gate took time to lift.
const GATE_OFFSET: f64 = 0.3;

fn scene(a: f64, r: f64) -> String {
    floe::bench::martin_moyce_scene(a, r)
}

/// Run the collapse of a column of base `a` (m) at particle radius `r` (m)
/// to T = 3.35; returns the front (T, Z) every ΔT = 0.05.
fn surge_front(a: f64, r: f64) -> Vec<(f64, f64)> {
    let g = 9.81;
    let t_scale = (2.0 * g / a).sqrt(); // T = t √(2g/a)
    with_threads(2, || {
        let mut sim = simulation(&scene(a, r));
        let n0 = sim.particles().len();
        let mut front = Vec::new();
        let dt_sample = 0.05 / t_scale;
        let (xmax, ymax, zmax) = (6.0 * a as f32, 2.5 * a as f32, 8.0 * r as f32);
        let r32 = r as f32;
        while sim.time() * t_scale < 3.35 {
            let report = sim.advance(dt_sample).unwrap();
            let p = &sim.particles();
            assert_eq!(p.len(), n0, "the particle count changed");
            assert_eq!(
                report.clamped, 0,
                "the container guard had to stop a particle"
            );
            assert!(
                p.x.iter().all(|x| x.x >= -r32
                    && x.x <= xmax + r32
                    && x.y >= -r32
                    && x.y <= ymax + r32
                    && x.z >= -r32
                    && x.z <= zmax + r32),
                "a particle left the container"
            );
            // The leading edge on the floor: the farthest particle of the two
            // lowest layers, plus its radius (the surface lies r beyond centres).
            let z =
                p.x.iter()
                    .filter(|x| x.y < 4.0 * r32)
                    .map(|x| x.x)
                    .fold(0.0f32, f32::max) as f64
                    + r;
            front.push((sim.time() * t_scale, z / a));
        }
        front
    })
}

/// Largest relative deviation from the experiment over T ∈ [1, 3.3] once the
/// gate's offset is taken out, and a line per point for the record.
fn compare(front: &[(f64, f64)]) -> (f64, String) {
    let at = |t: f64| {
        let k = front
            .iter()
            .position(|&(tt, _)| tt >= t)
            .expect("run long enough");
        let (t0, z0) = if k > 0 { front[k - 1] } else { (0.0, 1.0) };
        let (t1, z1) = front[k];
        z0 + (z1 - z0) * (t - t0) / (t1 - t0).max(1e-12)
    };
    let mut report = String::new();
    let mut worst: f64 = 0.0;
    for &(t, z) in MARTIN_MOYCE_N2_2
        .iter()
        .filter(|(t, _)| (1.0..=3.33).contains(t))
    {
        let sim_z = at(t - GATE_OFFSET);
        let rel = (sim_z - z) / z;
        worst = worst.max(rel.abs());
        report.push_str(&format!(
            "T {t:.2}: experiment {z:.2}, floe at T − ΔT {sim_z:.2} ({:+.1}%)\n",
            rel * 100.0
        ));
    }
    (worst, report)
}

#[test]
fn surge_front_follows_martin_and_moyce_at_two_resolutions_and_two_sizes() {
    // (column base a in m, particle radius in m): 20 and 10 particles per
    // column width, at two column sizes.
    for (a, r) in [(0.1, 0.0025), (0.1, 0.005), (0.05, 0.00125), (0.05, 0.0025)] {
        check_front(a, r);
    }
}

/// The experiment's own column (a = 2.25 in) at particle radius 0.71 mm, 40
/// particles per width (12,800 particles): where 2.7 ms steps once blew the
/// run up at t ≈ 19 ms, and, with the step bounded by the speed alone,
/// threw particles out ahead of the front (45–55% ahead). Measured: within
/// 3.9% (4.1% with the walls' layer at one spacing). About 12 s on 2 threads.
#[test]
fn the_experiments_column_at_forty_particles_per_width_follows_it_too() {
    check_front(0.057, 0.00071);
}

/// The front of the column of base `a` at radius `r` within 5% of the
/// experiment over T ∈ [1, 3.3], after the gate offset.
fn check_front(a: f64, r: f64) {
    let (worst, report) = compare(&surge_front(a, r));
    let per_width = a / (2.0 * r);
    eprintln!(
        "a = {a} m, {per_width:.0} particles per width: worst {:+.1}%\n{report}",
        worst * 100.0
    );
    assert!(
        worst <= 0.05,
        "a = {a} m at r = {r} m: surge front off by {:.1}% (> 5%) after the gate offset ΔT = {GATE_OFFSET}:\n{report}",
        worst * 100.0
    );
}
