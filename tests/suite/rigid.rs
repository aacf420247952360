//! Rigid ice (`rigid = true`): each piece of the solid moves as one rigid
//! body. The tests of issue 11's item 4: a clamped beam that does not sag,
//! a cube that keeps its shape when it lands, a stack that stays put; the
//! momenta a rigid piece keeps, and melting that still changes it locally.

use super::{by_id, max_speed, momenta, positions, rigid_fit_error, simulation, with_threads};
use floe_core::{Phase, Simulation, Vec3};

const RIGID: &str = "[materials.water]\nrigid = true\n";

/// A 40 × 4 × 4-particle beam at radius 0.01 m, 4 of its 40 slices pinned,
/// gravity ramped in over 2 s: it sags by less than 1% of its length over
/// the next second, its tip slower than 1 mm/s from 0.5 s after the ramp.
/// (The default, elastic ice of the same beam is printed beside it.)
#[test]
fn a_clamped_rigid_ice_beam_does_not_sag() {
    let beam = |material: &str| {
        format!(
            r#"
[simulation]
particle_radius = 0.01
gravity = [0.0, 0.0, 0.0]
{material}
[container]
min = [0.0, 0.0, 0.0]
max = [0.9, 0.6, 0.2]
[[solid]]
box = {{ min = [0.0, 0.4, 0.06], max = [0.8, 0.48, 0.14] }}
pinned_region = {{ min = [0.0, 0.3, 0.0], max = [0.08, 0.5, 0.2] }}
"#
        )
    };
    let run = |material: &str| {
        with_threads(2, || {
            let mut sim = simulation(&beam(material));
            let p = &sim.particles();
            assert_eq!(p.len(), 40 * 4 * 4);
            assert_eq!(p.pinned.iter().filter(|&&b| b).count(), 4 * 16);
            let tip_x = p.x.iter().map(|x| x.x).fold(0.0, f32::max);
            let tip: Vec<u32> = {
                let mut t: Vec<u32> = (0..p.len())
                    .filter(|&i| p.x[i].x > tip_x - 1e-4)
                    .map(|i| p.id[i])
                    .collect();
                t.sort_unstable();
                t
            };
            let height = |sim: &Simulation| {
                let x = positions(sim, &tip);
                x.iter().map(|x| x.y).sum::<f32>() / x.len() as f32
            };
            let start = height(&sim);
            for k in 1..=40 {
                let mut c = sim.controls();
                c.gravity = Vec3::new(0.0, -9.81 * k as f32 / 40.0, 0.0);
                sim.set_controls(c).unwrap();
                sim.advance(2.0 / 40.0).unwrap();
            }
            let (mut sag, mut tip_speed) = (0.0f32, 0.0f32);
            for frame in 0..30 {
                sim.advance(1.0 / 30.0).unwrap();
                sag = sag.max(start - height(&sim));
                if frame >= 15 {
                    let p = &sim.particles();
                    for i in 0..p.len() {
                        if tip.binary_search(&p.id[i]).is_ok() {
                            tip_speed = tip_speed.max(p.v[i].length());
                        }
                    }
                }
            }
            (sag, tip_speed)
        })
    };
    let (sag, tip_speed) = run(RIGID);
    let (elastic, _) = run("");
    let length = 0.8;
    println!(
        "rigid: sag {:.4}% of its length, tip at {:.2e} m/s; elastic: sag {:.1}%",
        100.0 * sag / length,
        tip_speed,
        100.0 * elastic / length
    );
    assert!(sag < 0.01 * length, "sagged {sag} m");
    assert!(tip_speed < 1e-3, "tip at {tip_speed} m/s");
    assert!(elastic > 10.0 * sag.max(1e-4), "the elastic beam sags more");
}

/// A rigid 0.2 m cube dropped 0.2 m onto the floor keeps its shape within
/// 1% of its edge, lands flat and comes to rest.
#[test]
fn a_rigid_ice_cube_dropped_on_the_floor_keeps_its_shape() {
    let text = format!(
        r#"
[simulation]
particle_radius = 0.01
{RIGID}
[container]
min = [0.0, 0.0, 0.0]
max = [0.4, 0.6, 0.4]
[[solid]]
box = {{ min = [0.1, 0.2, 0.1], max = [0.3, 0.4, 0.3] }}
"#
    );
    with_threads(2, || {
        let mut sim = simulation(&text);
        let x0 = by_id(&sim);
        let mut worst = 0.0f32;
        for _ in 0..60 {
            sim.advance(1.0 / 30.0).unwrap();
            worst = worst.max(rigid_fit_error(&x0, &by_id(&sim)));
        }
        let edge = 0.2;
        let x = by_id(&sim);
        let low = x.iter().map(|p| p.y).fold(f32::INFINITY, f32::min);
        let speed = sim.measure().max_speed;
        println!(
            "worst shape error {:.3}% of the edge, lowest particle at {low} m, {speed} m/s",
            100.0 * worst / edge
        );
        assert!(worst < 0.01 * edge, "shape error {worst} m");
        assert!((low - 0.01).abs() < 1e-3, "lowest particle at {low} m");
        assert!(speed < 0.01, "still moving at {speed} m/s");
    });
}

/// Three rigid 8³ cubes stacked on the floor: each centre stays within
/// 1 mm of where it settled for 10 s (measured: 0.46 mm).
#[test]
fn three_stacked_rigid_ice_cubes_stay_put() {
    let text = format!(
        r#"
[simulation]
particle_radius = 0.01
{RIGID}
[container]
min = [0.0, 0.0, 0.0]
max = [0.4, 0.6, 0.4]
[[solid]]
box = {{ min = [0.12, 0.0, 0.12], max = [0.28, 0.16, 0.28] }}
[[solid]]
box = {{ min = [0.12, 0.16, 0.12], max = [0.28, 0.32, 0.28] }}
[[solid]]
box = {{ min = [0.12, 0.32, 0.12], max = [0.28, 0.48, 0.28] }}
"#
    );
    with_threads(2, || {
        let mut sim = simulation(&text);
        assert_eq!(sim.particles().len(), 3 * 512);
        assert_eq!(sim.solid_stats().pieces, 3);
        // Ids are by block: 0..512, 512..1024, 1024..1536.
        let blocks: Vec<Vec<u32>> = (0..3).map(|b| (b * 512..(b + 1) * 512).collect()).collect();
        let centres = |sim: &Simulation| -> Vec<Vec3> {
            blocks
                .iter()
                .map(|ids| positions(sim, ids).iter().sum::<Vec3>() / 512.0)
                .collect()
        };
        sim.advance(0.5).unwrap();
        let settled = centres(&sim);
        let mut drift = 0.0f32;
        for _ in 0..20 {
            sim.advance(0.5).unwrap();
            for (c, c0) in centres(&sim).iter().zip(&settled) {
                drift = drift.max((*c - *c0).length());
            }
        }
        println!("largest drift of a centre over 10 s: {:.3} mm", drift * 1e3);
        assert!(drift < 1e-3, "a cube moved {drift} m");
        assert_eq!(sim.solid_stats().pieces, 3);
    });
}

/// A rigid cube spinning in zero gravity keeps its linear and angular
/// momentum and its shape.
#[test]
fn a_spinning_rigid_cube_keeps_its_momenta_and_shape() {
    let text = format!(
        r#"
[simulation]
particle_radius = 0.01
gravity = [0.0, 0.0, 0.0]
{RIGID}
[container]
min = [0.0, 0.0, 0.0]
max = [0.6, 0.6, 0.6]
[[solid]]
box = {{ min = [0.2, 0.2, 0.2], max = [0.4, 0.4, 0.4] }}
angular_velocity = [2.0, 3.0, 1.0]
"#
    );
    with_threads(2, || {
        let mut sim = simulation(&text);
        let x0 = by_id(&sim);
        let (p0, l0, _) = momenta(&sim);
        sim.advance(2.0).unwrap();
        let (p1, l1, _) = momenta(&sim);
        let lost = (l1 - l0).length() / l0.length();
        println!("angular momentum off by {:.4}%", 100.0 * lost);
        assert!(lost < 1e-3, "L {l0} → {l1}");
        assert!((p1 - p0).length() < 1e-6, "P {p0} → {p1}");
        let err = rigid_fit_error(&x0, &by_id(&sim));
        assert!(err < 1e-4, "shape error {err} m");
    });
}

/// Rigid ice melts as any ice does (the solid's local update): in warm air
/// its particles leave the solid, and what is left is still rigid.
#[test]
fn rigid_ice_melts_and_what_is_left_stays_rigid() {
    let text = format!(
        r#"
[simulation]
particle_radius = 0.01
{RIGID}
[thermal]
time_scale = 3000.0
[air]
temperature = 60.0
[container]
min = [0.0, 0.0, 0.0]
max = [0.3, 0.3, 0.3]
[[solid]]
box = {{ min = [0.07, 0.0, 0.07], max = [0.23, 0.16, 0.23] }}
temperature = -1.0
"#
    );
    with_threads(2, || {
        let mut sim = simulation(&text);
        let mut melted = 0;
        for _ in 0..30 {
            melted += sim.advance(1.0 / 30.0).unwrap().melted;
        }
        let p = &sim.particles();
        let mut solid: Vec<u32> = (0..p.len())
            .filter(|&i| {
                p.phase[i] == Phase::Solid && !floe_core::bench::solid(&sim).tets_of(i).is_empty()
            })
            .map(|i| p.id[i])
            .collect();
        solid.sort_unstable();
        let reference: Vec<Vec3> = {
            let mut r = vec![Vec3::ZERO; solid.len()];
            for i in 0..p.len() {
                if let Ok(k) = solid.binary_search(&p.id[i]) {
                    r[k] = floe_core::bench::solid(&sim).reference()[i];
                }
            }
            r
        };
        let err = rigid_fit_error(&reference, &positions(&sim, &solid));
        println!(
            "{melted} melted, {} left in the solid, shape error {:.3} mm",
            solid.len(),
            err * 1e3
        );
        assert!(melted > 20 && solid.len() > 100, "{melted} melted");
        assert!(err < 0.01 * 0.16, "the rest is no longer rigid: {err} m");
    });
}

/// Water that freezes on a rigid cube joins it and throws nothing: a rigid
/// cube (a preset of water, `rigid = true`) at −100 °C in a 2 cm shell of
/// water at 0.01 °C, the water of another material or of the cube's own.
/// Two faults, each of which threw the water: frozen particles took tets
/// only with their own material, so water of another material formed
/// small pieces pressed to the cube closer than the contact distance,
/// which the contacts pushed off (5.7 m/s within 3 s, four pieces); and a
/// particle that froze closer to a wall than the contacts allow took its
/// reference there, so the contact that pushed it out moved the whole
/// rigid cube (1.6 mm in one step; the water between it and the far wall
/// thrown at 2.7 m/s). Now nothing moves faster than 0.5 m/s and the
/// frozen water is part of the cube's piece.
#[test]
fn water_freezing_on_a_rigid_cube_joins_it_and_throws_nothing() {
    let shell = |material: &str, min: [f64; 3], max: [f64; 3]| {
        format!(
            "[[liquid]]\nmaterial = \"{material}\"\nbox = {{ min = {min:?}, max = {max:?} }}\ntemperature = 0.01\n"
        )
    };
    for water in ["water", "hard"] {
        let text = format!(
            r#"
[simulation]
particle_radius = 0.01
[materials.hard]
preset = "water"
rigid = true
[thermal]
time_scale = 3000.0
[air]
temperature = -30.0
[container]
min = [0.0, 0.0, 0.0]
max = [0.14, 0.3, 0.14]
[[solid]]
material = "hard"
box = {{ min = [0.02, 0.0, 0.02], max = [0.12, 0.1, 0.12] }}
temperature = -100.0
{}{}{}{}"#,
            shell(water, [0.0, 0.0, 0.0], [0.02, 0.1, 0.14]),
            shell(water, [0.12, 0.0, 0.0], [0.14, 0.1, 0.14]),
            shell(water, [0.02, 0.0, 0.0], [0.12, 0.1, 0.02]),
            shell(water, [0.02, 0.0, 0.12], [0.12, 0.1, 0.14]),
        );
        with_threads(2, || {
            let mut sim = simulation(&text);
            let p = &sim.particles();
            let cube: Vec<u32> = (0..p.len())
                .filter(|&i| p.phase[i] == Phase::Solid)
                .map(|i| p.id[i])
                .collect();
            assert_eq!(cube.len(), 125);
            let mut fastest = 0.0f32;
            for _ in 0..90 {
                sim.advance(1.0 / 30.0).unwrap();
                fastest = fastest.max(max_speed(&sim));
            }
            let p = &sim.particles();
            let joined = (0..p.len())
                .filter(|&i| {
                    !cube.contains(&p.id[i]) && !floe_core::bench::solid(&sim).tets_of(i).is_empty()
                })
                .count();
            let pieces = floe_core::bench::solid(&sim).pieces(p.len());
            println!(
                "water of material {water}: {joined} frozen particles in tets, {pieces} pieces, fastest {fastest:.2} m/s"
            );
            assert!(
                joined >= 10,
                "{water}: only {joined} frozen particles joined the cube"
            );
            assert_eq!(
                pieces, 1,
                "{water}: the frozen water is not part of the cube's piece"
            );
            assert!(fastest < 0.5, "{water}: particles thrown at {fastest} m/s");
        });
    }
}
