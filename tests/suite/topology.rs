//! Melting and freezing change the solid (issue 9): the paper's experiment
//! 1, an ice cube melting in warm air (`scenes/melting_cube.toml`, run as
//! shipped), and water freezing onto a spinning cold cube.

use super::{max_speed, momenta, simulation, with_threads};
use floe::scene::{self, Source};
use floe_core::bench::extract_rotation;
use floe_core::Phase;
use floe_core::{Simulation, Vec3};
use glam::{DQuat, Mat3};

/// A scene of `scenes/`, built as `floe run` builds it.
fn shipped(name: &str) -> Simulation {
    let path = format!("{}/scenes/{name}", env!("CARGO_MANIFEST_DIR"));
    let src = Source {
        file: path.clone(),
        text: std::fs::read_to_string(&path).expect("scene file"),
    };
    let resolved = src.resolve(16 << 30).unwrap_or_else(|e| panic!("{e}"));
    scene::build(&resolved, &src).unwrap_or_else(|e| panic!("{e}"))
}

/// The best rigid fit of the reference positions of particles `set` to
/// their current ones: current centre, rest centre, rotation.
fn fit(sim: &Simulation, set: &[usize]) -> (Vec3, Vec3, DQuat) {
    let p = &sim.particles();
    let reference = floe_core::bench::solid(sim).reference();
    let n = set.len() as f32;
    let c = set.iter().map(|&i| p.x[i]).sum::<Vec3>() / n;
    let c0 = set.iter().map(|&i| reference[i]).sum::<Vec3>() / n;
    let mut a = Mat3::ZERO;
    for &i in set {
        let (x, d) = (p.x[i] - c, reference[i] - c0);
        a += Mat3::from_cols(x * d.x, x * d.y, x * d.z);
    }
    let mut q = DQuat::IDENTITY;
    extract_rotation(&a, &mut q, 50);
    (c, c0, q)
}

/// The rms distance (m) of the solid particles that are still in a tet
/// from the best rigid fit of their reference positions.
fn rigid_fit(sim: &Simulation) -> f64 {
    let p = &sim.particles();
    let solid: Vec<usize> = (0..p.len())
        .filter(|&i| {
            p.phase[i] == Phase::Solid && !floe_core::bench::solid(sim).tets_of(i).is_empty()
        })
        .collect();
    let (c, c0, q) = fit(sim, &solid);
    let r = glam::DMat3::from_quat(q).as_mat3();
    let sum: f64 = solid
        .iter()
        .map(|&i| {
            (c + r * (floe_core::bench::solid(sim).reference()[i] - c0) - p.x[i]).length_squared()
                as f64
        })
        .sum();
    (sum / solid.len() as f64).sqrt()
}

/// A 24 × 4 × 4 ice bar in zero gravity whose layers within `half_width`
/// (m) of its middle melt (heat put into them directly: the heat stage
/// flips them, the topology stage cuts the bar), after 0.05 s: the
/// simulation and where each particle (by id) was sampled along the bar.
fn bar_cut_in_two(half_width: f32) -> (Simulation, Vec<f32>) {
    let mut sim = simulation(
        r#"
[simulation]
particle_radius = 0.005
gravity = [0.0, 0.0, 0.0]
[air]
heat_transfer = 0.0
[container]
min = [0.0, 0.0, 0.0]
max = [0.5, 0.3, 0.3]
[[solid]]
material = "water"
box = { min = [0.13, 0.13, 0.13], max = [0.37, 0.17, 0.17] }
temperature = -5.0
"#,
    );
    let n = sim.particles().len();
    let melted = sim.params().materials[0].heat.state.band_end() + 1000.0;
    let mut x0 = vec![0.0f32; n];
    for i in 0..n {
        let x = sim.particles().x[i].x;
        x0[sim.particles().id[i] as usize] = x;
        if (x - 0.25).abs() < half_width {
            floe_core::bench::particles_mut(&mut sim).enthalpy[i] = melted;
        }
    }
    sim.advance(0.05).unwrap();
    assert_eq!(sim.solid_stats().pieces, 2, "the bar was not cut in two");
    (sim, x0)
}

#[test]
fn the_melting_cube_melts_from_its_top_edges_and_keeps_its_shape() {
    with_threads(2, || {
        let mut sim = shipped("melting_cube.toml");
        let n = sim.particles().len();
        assert_eq!(n, 13 * 13 * 13);
        let d = 2.0 * sim.params().particle_radius;
        // Lattice coordinates 0..=12 of every particle, by id.
        let p = &sim.particles();
        let lo = p.x.iter().fold(Vec3::splat(f32::MAX), |a, &x| a.min(x));
        let mut cell = vec![[0i32; 3]; n];
        for i in 0..n {
            let c = ((p.x[i] - lo) / d).round();
            cell[p.id[i] as usize] = [c.x as i32, c.y as i32, c.z as i32];
        }
        let top = |c: &[i32; 3]| c[1] == 12;
        let rim = |v: i32| v == 0 || v == 12;
        let mut melted_at = vec![f64::INFINITY; n];
        let frame = 1.0 / 30.0;
        let (mut t, mut before, mut during) = (0.0, 0.0f64, 0.0f64);
        while t < 10.0 {
            sim.advance(frame).unwrap();
            t += frame;
            let p = &sim.particles();
            for i in 0..n {
                let id = p.id[i] as usize;
                if p.phase[i] == Phase::Liquid && melted_at[id].is_infinite() {
                    melted_at[id] = t;
                }
            }
            for (seed, members) in floe_core::bench::solid(&sim).clusters() {
                assert!(
                    members.iter().all(|&j| p.phase[j as usize] == Phase::Solid),
                    "t = {t:.2} s: the cluster of {seed:?} holds a liquid particle"
                );
            }
            // The cube's own elastic sag under gravity (soft ice: issue 11)
            // is there before anything melts; melting must not add to it.
            let rms = rigid_fit(&sim);
            if melted_at.iter().all(|m| m.is_infinite()) {
                before = rms;
            } else {
                during = during.max(rms);
            }
            if (0..n)
                .filter(|&k| top(&cell[k]))
                .all(|k| melted_at[k].is_finite())
            {
                break;
            }
        }
        let mean = |pick: &dyn Fn(&[i32; 3]) -> bool| {
            let v: Vec<f64> = (0..n)
                .filter(|&k| pick(&cell[k]))
                .map(|k| melted_at[k])
                .collect();
            v.iter().sum::<f64>() / v.len() as f64
        };
        let corners = mean(&|c| top(c) && rim(c[0]) && rim(c[2]));
        let edges = mean(&|c| top(c) && (rim(c[0]) != rim(c[2])));
        let centres = mean(&|c| top(c) && (4..=8).contains(&c[0]) && (4..=8).contains(&c[2]));
        let core = (0..n)
            .filter(|&k| cell[k].iter().all(|&v| (3..=9).contains(&v)))
            .filter(|&k| melted_at[k].is_finite())
            .count();
        eprintln!(
            "top layer melted by {t:.2} s: corners {corners:.2} s, edges {edges:.2} s, face centres {centres:.2} s; core melted {core}; off the rigid fit (rms) {:.4} d before the first melt, up to {:.4} d after",
            before / d as f64,
            during / d as f64
        );
        assert!(t < 10.0, "the top layer had not melted after 10 s");
        assert!(corners < edges && edges < centres, "melting order: corners {corners:.2} s, edges {edges:.2} s, face centres {centres:.2} s");
        assert_eq!(core, 0, "the core melted before the top face");
        assert!(
            during <= before + 0.01 * d as f64,
            "melting deformed the rest of the cube: {:.4} d (rms) off its rigid fit, {:.4} d before",
            during / d as f64,
            before / d as f64
        );
    })
}

#[test]
fn water_freezes_onto_a_spinning_cold_cube_in_its_rest_frame() {
    // An 8³ ice cube at −40 °C with a layer of 0.1 °C water two particles
    // thick on its top, spinning together at 2 rad/s about the vertical in
    // zero gravity, in −40 °C air. By the time the water has frozen the
    // cube has turned by about a radian, so a frozen particle whose
    // reference were its current position (not in the cube's rest frame)
    // would pull the grown solid out of shape as it spins on.
    let text = r#"
[simulation]
particle_radius = 0.005
gravity = [0.0, 0.0, 0.0]
[thermal]
time_scale = 2000.0
[air]
temperature = -40.0
heat_transfer = 100.0
[container]
min = [0.0, 0.0, 0.0]
max = [0.4, 0.4, 0.4]
[[solid]]
material = "water"
box = { min = [0.16, 0.16, 0.16], max = [0.24, 0.24, 0.24] }
temperature = -40.0
[[liquid]]
box = { min = [0.16, 0.24, 0.16], max = [0.24, 0.26, 0.24] }
temperature = 0.1
"#;
    with_threads(2, || {
        let mut sim = simulation(text);
        let n = sim.particles().len();
        let cube = (0..n)
            .filter(|&i| sim.particles().phase[i] == Phase::Solid)
            .count();
        assert_eq!((n, cube), (640, 512));
        let w = Vec3::new(0.0, 2.0, 0.0);
        let centre = Vec3::splat(0.2);
        for i in 0..n {
            let x = sim.particles().x[i];
            floe_core::bench::particles_mut(&mut sim).v[i] = w.cross(x - centre);
        }
        let frame = 1.0 / 30.0;
        let mut t = 0.0;
        while sim.particles().phase.contains(&Phase::Liquid) && t < 3.0 {
            sim.advance(frame).unwrap();
            t += frame;
        }
        let p = &sim.particles();
        let frozen = (0..n).filter(|&i| p.phase[i] == Phase::Solid).count() - cube;
        let in_tets = (0..n)
            .filter(|&i| {
                p.phase[i] == Phase::Solid && !floe_core::bench::solid(&sim).tets_of(i).is_empty()
            })
            .count();
        let stats = sim.solid_stats();
        let turned = 2.0 * t;
        // Spin on for a second.
        let before = rigid_fit(&sim);
        for _ in 0..30 {
            sim.advance(frame).unwrap();
        }
        let after = rigid_fit(&sim);
        // Frozen particles that are not in a tet flew off before they froze:
        // none is within the connection length of the solid.
        let p = &sim.particles();
        let reach = floe_core::bench::CONNECTION * 0.01;
        let loose_near = (0..n)
            .filter(|&i| {
                p.phase[i] == Phase::Solid && floe_core::bench::solid(&sim).tets_of(i).is_empty()
            })
            .filter(|&i| {
                (0..n).any(|j| {
                    !floe_core::bench::solid(&sim).tets_of(j).is_empty()
                        && (p.x[j] - p.x[i]).length() <= reach
                })
            })
            .count();
        let size = 0.08f64;
        eprintln!(
            "{frozen} of 128 froze by {t:.2} s (turned {turned:.2} rad), {} of them in tets, {} piece(s); off the rigid fit (rms) {:.4} of the size, {:.4} a second later",
            in_tets - cube,
            stats.pieces,
            before / size,
            after / size
        );
        assert!(frozen >= 100, "only {frozen} of 128 water particles froze");
        assert!(
            in_tets - cube >= 100,
            "only {} frozen particles joined the cube",
            in_tets - cube
        );
        assert_eq!(
            loose_near, 0,
            "a frozen particle next to the solid is in no tet"
        );
        assert_eq!(
            stats.pieces, 1,
            "the frozen water is not joined to the cube"
        );
        assert!(turned > 0.5, "the cube turned only {turned:.2} rad");
        assert!(
            after <= 0.05 * size,
            "the grown solid is {:.3} of its size off its rigid fit",
            after / size
        );
    })
}

#[test]
fn the_bar_cut_by_heat_falls_apart_in_two_pieces_that_share_no_cluster() {
    // scenes/bar_cut_by_heat.toml as shipped: a 24 × 4 × 4 ice bar across a
    // blade held at 90 °C.
    with_threads(2, || {
        let mut sim = shipped("bar_cut_by_heat.toml");
        let n = sim.particles().len();
        assert_eq!(n, 384);
        let frame = 1.0 / 30.0;
        let mut t = 0.0;
        let mut cut_at = None;
        let mut fastest = 0.0f32;
        while t < 4.0 {
            sim.advance(frame).unwrap();
            t += frame;
            fastest = fastest.max(sim.measure().max_speed);
            if cut_at.is_none() && sim.solid_stats().pieces >= 2 {
                cut_at = Some(t);
            }
            if cut_at.is_some_and(|c| t > c + 1.0) {
                break;
            }
        }
        let cut_at = cut_at.expect("the bar was not cut in 4 s");
        let mut piece = Vec::new();
        floe_core::bench::solid(&sim).piece_labels(n, &mut piece);
        let mut sizes = std::collections::BTreeMap::new();
        for &l in piece.iter().filter(|&&l| l >= 0) {
            *sizes.entry(l).or_insert(0usize) += 1;
        }
        let mut big: Vec<usize> = sizes.values().copied().filter(|&s| s >= n / 10).collect();
        big.sort();
        let melted = sim
            .particles()
            .phase
            .iter()
            .filter(|&&ph| ph == Phase::Liquid)
            .count();
        eprintln!("cut at {cut_at:.2} s; pieces {sizes:?}; {melted} of {n} melted; fastest particle {fastest:.2} m/s");
        // Meltwater is not shot out: a particle that melts compressed
        // (the bar's soft ice under its own weight on the blade) is brought
        // to rest density gently. Released at once it left at 18 m/s;
        // the halves' splash on the floor reaches ~3 m/s (free fall from
        // the bar's height: 1.7 m/s).
        assert!(fastest < 6.0, "a particle reached {fastest:.2} m/s");
        assert_eq!(big.len(), 2, "pieces of at least 10% of the bar: {sizes:?}");
        for (seed, members) in floe_core::bench::solid(&sim).clusters() {
            let first = piece[members[0] as usize];
            assert!(
                members.iter().all(|&j| piece[j as usize] == first),
                "the cluster of {seed:?} spans two pieces"
            );
        }
        assert_eq!(
            sim.solid_stats().pieces,
            sizes.len(),
            "pieces and frames disagree"
        );
    })
}

#[test]
fn pieces_a_melt_cut_apart_move_independently() {
    // A 24 × 4 × 4 ice bar in zero gravity whose middle five layers melt
    // (heat put into them directly; the heat stage flips them and the
    // topology stage cuts the bar): two halves more than two supports
    // apart. Kicking the left half outward must leave the right half where
    // it is in a run without the kick (its centre of mass within 1% of a
    // spacing): the halves share no cluster and no tet.
    let run = |kick: bool| {
        with_threads(2, || {
            let (mut sim, x0) = bar_cut_in_two(0.025);
            let n = sim.particles().len();
            if kick {
                for i in 0..n {
                    let id = sim.particles().id[i] as usize;
                    if x0[id] < 0.2 && sim.particles().phase[i] == Phase::Solid {
                        floe_core::bench::particles_mut(&mut sim).v[i].x -= 0.1;
                    }
                }
            }
            sim.advance(0.5).unwrap();
            // Centre of mass of the right half (by where it was sampled).
            let p = &sim.particles();
            let right: Vec<usize> = (0..n)
                .filter(|&i| x0[p.id[i] as usize] > 0.3 && p.phase[i] == Phase::Solid)
                .collect();
            let left: Vec<usize> = (0..n)
                .filter(|&i| x0[p.id[i] as usize] < 0.2 && p.phase[i] == Phase::Solid)
                .collect();
            let mean = |s: &[usize]| s.iter().map(|&i| p.x[i]).sum::<Vec3>() / s.len() as f32;
            (mean(&right), mean(&left))
        })
    };
    let (still, left_still) = run(false);
    let (kicked, left_kicked) = run(true);
    let d = 0.01f32;
    eprintln!(
        "right half moved {:.2e} m by the kick to the left half (which moved {:.3} m)",
        (kicked - still).length(),
        (left_kicked - left_still).length()
    );
    assert!(
        (left_kicked - left_still).x < -0.03,
        "the kick did not move the left half"
    );
    assert!(
        (kicked - still).length() <= 0.01 * d,
        "the right half moved {} m",
        (kicked - still).length()
    );
}

#[test]
fn halves_turned_apart_and_frozen_together_keep_their_poses() {
    // A bar in zero gravity melted through its middle, its right half then
    // turned by 20° about the bar's axis, and the water between them frozen:
    // the frozen bridge joins two pieces whose rest frames differ by 20°.
    // With the smaller piece re-expressed in the larger one's frame neither
    // half turns back; over the next second each turns less than 0.5°
    // against the same run without the freeze.
    let run = |freeze: bool| {
        with_threads(2, || {
            // The middle three layers melt.
            let (mut sim, x0) = bar_cut_in_two(0.015);
            let n = sim.particles().len();
            let frozen = sim.params().materials[0].heat.state.band_start() - 1000.0;
            // Turn the right half by 20° about the bar's axis (x), at rest.
            let turn = glam::Quat::from_rotation_x(20f32.to_radians());
            let axis = Vec3::new(0.0, 0.15, 0.15);
            for i in 0..n {
                floe_core::bench::particles_mut(&mut sim).v[i] = Vec3::ZERO;
                if x0[sim.particles().id[i] as usize] > 0.26
                    && sim.particles().phase[i] == Phase::Solid
                {
                    let x = sim.particles().x[i];
                    floe_core::bench::particles_mut(&mut sim).x[i] = axis + turn * (x - axis);
                }
            }
            if freeze {
                for i in 0..n {
                    if sim.particles().phase[i] == Phase::Liquid {
                        floe_core::bench::particles_mut(&mut sim).enthalpy[i] = frozen;
                    }
                }
            }
            sim.advance(0.1).unwrap();
            // By id: the steps reorder the particles' slots.
            let half = |right: bool| -> Vec<u32> {
                (0..n)
                    .filter(|&i| {
                        let x = x0[sim.particles().id[i] as usize];
                        (if right { x > 0.29 } else { x < 0.21 })
                            && !floe_core::bench::solid(&sim).tets_of(i).is_empty()
                    })
                    .map(|i| sim.particles().id[i])
                    .collect()
            };
            let slots = |sim: &Simulation, ids: &[u32]| -> Vec<usize> {
                (0..sim.particles().len())
                    .filter(|&i| ids.contains(&sim.particles().id[i]))
                    .collect()
            };
            let (l, r) = (half(false), half(true));
            let turn =
                |sim: &Simulation| (fit(sim, &slots(sim, &l)).2, fit(sim, &slots(sim, &r)).2);
            let before = turn(&sim);
            let pieces = sim.solid_stats().pieces;
            sim.advance(1.0).unwrap();
            let after = turn(&sim);
            let angle = |a: DQuat, b: DQuat| (a.inverse() * b).to_axis_angle().1.to_degrees();
            (pieces, angle(before.0, after.0), angle(before.1, after.1))
        })
    };
    let (pieces_apart, left_apart, right_apart) = run(false);
    let (pieces_joined, left_joined, right_joined) = run(true);
    eprintln!(
        "apart: {pieces_apart} pieces, halves turned {left_apart:.3}° / {right_apart:.3}°; frozen together: {pieces_joined} piece(s), {left_joined:.3}° / {right_joined:.3}°"
    );
    assert_eq!(pieces_apart, 2);
    assert_eq!(
        pieces_joined, 1,
        "the frozen bridge did not join the halves"
    );
    assert!(
        (left_joined - left_apart).abs() < 0.5,
        "the left half turned {left_joined:.2}°"
    );
    assert!(
        (right_joined - right_apart).abs() < 0.5,
        "the right half turned {right_joined:.2}°"
    );
}

/// A wax block on a 90 °C plate softens from below: its bottom passes
/// into its range (0 < β < 1) and stays in its tets, pressed between the
/// plate and the block above. The density solve must leave the compression
/// such a particle's solid part holds alone: when it pushed it out, the
/// solve could not converge, each retried step asked for a faster push,
/// and the block blew up within 0.3 s (4,000 m/s). Both pressure solvers:
/// WCSPH, a stiff spring rather than a constraint, runs it with or without
/// the compression held (fastest 0.11 m/s either way; DFSPH 0.12).
#[test]
fn wax_on_a_hot_plate_softens_from_below_without_blowing_up() {
    for solver in ["dfsph", "wcsph"] {
        wax_on_a_hot_plate(solver);
    }
}

fn wax_on_a_hot_plate(solver: &str) {
    let mut sim = simulation(&format!(
        r#"
[simulation]
particle_radius = 0.005
solver = "{solver}"
[thermal]
time_scale = 2000.0
[air]
temperature = 20.0
heat_transfer = 10.0
[container]
min = [0.0, 0.0, 0.0]
max = [0.2, 0.2, 0.2]
floor_temperature = 90.0
[[solid]]
material = "wax"
box = {{ min = [0.05, 0.0, 0.05], max = [0.15, 0.1, 0.15] }}
temperature = 40.0
"#
    ));
    let mut fastest = 0.0f32;
    for frame in 0..45 {
        sim.advance(1.0 / 30.0)
            .unwrap_or_else(|e| panic!("frame {frame}: {e}"));
        fastest = fastest.max(max_speed(&sim));
    }
    let p = &sim.particles();
    let softening: Vec<usize> = (0..p.len())
        .filter(|&i| p.beta[i] > 0.0 && p.beta[i] < 1.0)
        .collect();
    let mean_height =
        softening.iter().map(|&i| p.x[i].y).sum::<f32>() / softening.len().max(1) as f32;
    println!(
        "{solver}: {} of {} in their range at a mean height of {mean_height:.4} m, fastest {fastest:.3} m/s",
        softening.len(),
        p.len()
    );
    assert!(softening.len() >= 100, "the bottom layer softens");
    assert!(mean_height < 0.03, "it softens from the plate up");
    assert!(
        softening
            .iter()
            .all(|&i| !floe_core::bench::solid(&sim).tets_of(i).is_empty()),
        "wax in its range keeps its tets"
    );
    assert!(
        fastest < 0.5,
        "a block softening in place, not flying apart"
    );
}

/// An 8³ ice cube spinning at 2 rad/s in zero gravity melts in 80 °C air
/// for 0.67 s, then the air turns to −80 °C and the meltwater on it
/// freezes back onto it: through every melt and freeze, the particles,
/// their mass, linear and angular momentum and the energy ledger hold.
/// Linear momentum is off by 0.07% of the cube's at its half width (a
/// cold cube spinning without events drifts by 0.02% in 1.5 s). With XSPH
/// off the events alone are measured (0.012% of the angular momentum); at
/// the defaults XSPH's pull of the meltwater has its reaction on the ice
/// (without it 2.1% was lost in 1 s of melting), and what is left is XSPH
/// damping the turning water by itself (0.44%).
#[test]
fn a_spinning_cube_keeps_its_momentum_through_melting_and_freezing() {
    for xsph in ["", "xsph = 0.0"] {
        let mut sim = simulation(&format!(
            r#"
[simulation]
particle_radius = 0.005
gravity = [0.0, 0.0, 0.0]
{xsph}
[thermal]
time_scale = 2000.0
[air]
temperature = 80.0
heat_transfer = 25.0
[container]
min = [0.0, 0.0, 0.0]
max = [0.4, 0.4, 0.4]
[[solid]]
material = "water"
box = {{ min = [0.16, 0.16, 0.16], max = [0.24, 0.24, 0.24] }}
temperature = -0.5
angular_velocity = [0.0, 2.0, 0.0]
"#
        ));
        let (p0, l0, m0) = momenta(&sim);
        let (n0, e0) = (sim.particles().len(), sim.measure().total_energy_j);
        let (mut melted, mut frozen) = (0, 0);
        for frame in 0..45 {
            if frame == 20 {
                let mut c = sim.controls();
                c.air_temperature = -80.0;
                sim.set_controls(c).unwrap();
            }
            let r = sim.advance(1.0 / 30.0).unwrap();
            melted += r.melted;
            frozen += r.frozen;
        }
        let (p1, l1, m1) = momenta(&sim);
        let rim = l0.length() / (m0 * 0.04); // momentum at the cube's half width
        let (dp, dl) = (
            (p1 - p0).length() / (m0 * rim),
            (l1 - l0).length() / l0.length(),
        );
        let ledger = (sim.measure().total_energy_j - e0 - sim.air_energy_j()).abs() / e0;
        println!(
            "{}: {melted} melted, {frozen} frozen, {} pieces; momentum off by {:.4}% (linear), {:.4}% (angular); ledger {ledger:.1e}",
            if xsph.is_empty() { "defaults" } else { "XSPH off" },
            floe_core::bench::solid(&sim).pieces(sim.particles().len()),
            dp * 100.0,
            dl * 100.0
        );
        assert!(melted >= 50 && frozen >= 50, "melt and freeze events");
        assert_eq!(sim.particles().len(), n0);
        assert!((m1 - m0).abs() <= 1e-12 * m0);
        assert!(ledger < 1e-9, "energy ledger off by {ledger:e}");
        assert!(dp < 0.01 && dl < 0.01, "momentum off: {dp:e}, {dl:e}");
        if !xsph.is_empty() {
            assert!(dl < 5e-4, "the events alone change L by {dl:e}");
        }
    }
}

/// Water sliding over a block of ice at rest, in zero gravity: XSPH pulls
/// the water towards the ice's velocity, and the ice takes the reaction,
/// so the two together keep their momentum: off by 0.05% after 0.3 s, in
/// which the water lost 1.7% of its own (without the reaction the ice
/// gained none, and the total was off by those 1.7%).
#[test]
fn water_sliding_over_ice_hands_its_momentum_to_the_ice() {
    let mut sim = simulation(
        r#"
[simulation]
particle_radius = 0.005
gravity = [0.0, 0.0, 0.0]
[air]
heat_transfer = 0.0
[container]
min = [0.0, 0.0, 0.0]
max = [0.4, 0.3, 0.3]
[[solid]]
material = "water"
box = { min = [0.1, 0.1, 0.1], max = [0.2, 0.16, 0.2] }
temperature = -5.0
[[liquid]]
box = { min = [0.1, 0.16, 0.1], max = [0.2, 0.2, 0.2] }
temperature = 5.0
velocity = [0.5, 0.0, 0.0]
"#,
    );
    let (p0, _, _) = momenta(&sim);
    let water = |sim: &Simulation| {
        let p = &sim.particles();
        (0..p.len())
            .filter(|&i| p.phase[i] == Phase::Liquid)
            .map(|i| p.v[i].x as f64 * p.mass[i] as f64)
            .sum::<f64>()
    };
    for _ in 0..9 {
        sim.advance(1.0 / 30.0).unwrap();
    }
    let (p1, _, _) = momenta(&sim);
    let off = (p1 - p0).length() / p0.length();
    let kept = water(&sim) / p0.x;
    println!(
        "the water kept {:.1}% of its momentum, the total is off by {:.3}%",
        kept * 100.0,
        off * 100.0
    );
    assert!(kept < 0.99, "the ice drags the water");
    assert!(off < 0.005, "momentum off by {off:e}");
}

/// Water under an obstacle held at −40 °C, in zero gravity, freezes into a
/// plate of ice against it; when gravity is switched on the ice falls
/// away freely: it rests on a cold wall or obstacle, it does not stick
/// (the README says so).
#[test]
fn ice_frozen_against_a_cold_obstacle_does_not_stick_to_it() {
    let mut sim = simulation(
        r#"
[simulation]
particle_radius = 0.005
gravity = [0.0, 0.0, 0.0]
[thermal]
time_scale = 2000.0
[air]
heat_transfer = 0.0
[container]
min = [0.0, 0.0, 0.0]
max = [0.3, 0.3, 0.3]
[[obstacle]]
box = { min = [0.1, 0.2, 0.1], max = [0.2, 0.25, 0.2] }
temperature = -40.0
[[liquid]]
box = { min = [0.1, 0.17, 0.1], max = [0.2, 0.2, 0.2] }
temperature = 0.5
"#,
    );
    sim.advance(2.0).unwrap();
    let p = &sim.particles();
    // By id: the steps reorder the particles' slots.
    let ice: std::collections::HashSet<u32> = (0..p.len())
        .filter(|&i| {
            p.phase[i] == Phase::Solid && !floe_core::bench::solid(&sim).tets_of(i).is_empty()
        })
        .map(|i| p.id[i])
        .collect();
    let height = |sim: &Simulation| {
        let p = &sim.particles();
        (0..p.len())
            .filter(|&i| ice.contains(&p.id[i]))
            .map(|i| p.x[i].y as f64)
            .sum::<f64>()
            / ice.len() as f64
    };
    let before = height(&sim);
    let top = (0..p.len())
        .filter(|&i| ice.contains(&p.id[i]))
        .map(|i| p.x[i].y)
        .fold(0.0f32, f32::max);
    assert!(
        top > 0.2 - 0.015,
        "the ice formed against the obstacle (top at {top} m)"
    );
    let mut c = sim.controls();
    c.gravity = Vec3::new(0.0, -9.81, 0.0);
    sim.set_controls(c).unwrap();
    let t = 0.15;
    sim.advance(t).unwrap();
    let fell = before - height(&sim);
    let free = 0.5 * 9.81 * t * t;
    println!(
        "{} of {} particles froze against the obstacle; they fell {fell:.4} m in {t} s (free fall {free:.4} m)",
        ice.len(),
        sim.particles().len()
    );
    assert!(ice.len() * 2 >= sim.particles().len(), "the water froze");
    assert!(fell > 0.9 * free, "the ice stuck to the obstacle");
}

/// Liquid wax poured on a 10 °C plate stiffens the way it softened: a
/// particle that cools below the liquidus becomes solid and joins tets
/// with β its latent fraction (still moving mostly as the liquid), and
/// once below the solidus it moves as a solid (β = 0). (When a liquid
/// froze only at the solidus, as ice does, this wax moved as a liquid
/// through its whole range and had no tets after 3 s: its bottom layer
/// had set alone, flat, and a flat layer makes no tets.)
#[test]
fn wax_cooling_on_a_cold_plate_stiffens_across_its_range() {
    let mut sim = simulation(
        r#"
[simulation]
particle_radius = 0.005
[thermal]
time_scale = 2000.0
[air]
temperature = 10.0
heat_transfer = 10.0
[container]
min = [0.0, 0.0, 0.0]
max = [0.1, 0.1, 0.1]
floor_temperature = 10.0
[[liquid]]
material = "wax"
box = { min = [0.0, 0.0, 0.0], max = [0.1, 0.03, 0.1] }
temperature = 64.0
"#,
    );
    let n = sim.particles().len();
    let mut in_range_seen = 0;
    let mut fastest = 0.0f32;
    for frame in 0..90 {
        sim.advance(1.0 / 30.0)
            .unwrap_or_else(|e| panic!("frame {frame}: {e}"));
        fastest = fastest.max(max_speed(&sim));
        let p = &sim.particles();
        for i in 0..n {
            if p.phase[i] == Phase::Solid && !floe_core::bench::solid(&sim).tets_of(i).is_empty() {
                let f = p.latent_fraction[i].clamp(0.0, 1.0) as f32;
                assert_eq!(
                    p.beta[i], f,
                    "frame {frame}: β of {i} is not its latent fraction"
                );
                if f > 0.0 && f < 1.0 {
                    in_range_seen += 1;
                }
            }
        }
    }
    let p = &sim.particles();
    let solid = (0..n)
        .filter(|&i| {
            p.phase[i] == Phase::Solid && !floe_core::bench::solid(&sim).tets_of(i).is_empty()
        })
        .count();
    // The layer on the plate has given up all its latent heat.
    let bottom: Vec<usize> = (0..n).filter(|&i| p.x[i].y < 0.01).collect();
    let stiff = bottom.iter().filter(|&&i| p.beta[i] == 0.0).count();
    println!(
        "{solid} of {n} solid in tets after 3 s, {stiff} of the {} on the plate stiff ({in_range_seen} particle-frames in the range), fastest {fastest:.3} m/s, {} tets, {} pieces",
        bottom.len(),
        floe_core::bench::solid(&sim).tet_count(),
        floe_core::bench::solid(&sim).pieces(n)
    );
    assert!(
        in_range_seen > n,
        "the wax passes through its range in tets"
    );
    assert_eq!(solid, n, "all of the wax is in the solid");
    assert!(stiff * 10 >= bottom.len() * 9, "the bottom set: {stiff}");
    assert!(fastest < 0.5);
}
