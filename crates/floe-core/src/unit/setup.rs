//! `setup/`: `Setup::check`'s refusals name the part and field; a valid
//! setup builds what it says and steps.

use crate::params::{PressureSolver, WcsphParams};
use crate::*;

/// A 5³ block of water in mid-air (radius 2 cm, the block 0.2 m wide at
/// 0.4–0.6 m, its bottom layer half a metre up), a 2³ block of ice on the floor
/// and one obstacle box.
fn scene() -> Setup {
    let box_of = |min: [f32; 3], max: [f32; 3]| Shape::Box {
        min: min.into(),
        max: max.into(),
    };
    Setup {
        params: Params {
            particle_radius: 0.02,
            body_temperature: vec![None; 7],
            ..Params::default()
        },
        liquids: vec![LiquidBlock {
            material: 0,
            shape: box_of([0.4, 0.48, 0.4], [0.6, 0.68, 0.6]),
            temperature: 20.0,
            velocity: Vec3::ZERO,
            settle: 0.0,
        }],
        solids: vec![SolidBlock {
            material: 0,
            shape: box_of([0.0, 0.0, 0.0], [0.08, 0.08, 0.08]),
            temperature: -5.0,
            velocity: Vec3::ZERO,
            angular_velocity: Vec3::ZERO,
            pinned: false,
            pinned_region: None,
        }],
        obstacles: vec![(Vec3::new(0.8, 0.0, 0.8), Vec3::new(0.9, 0.1, 0.9))],
    }
}

/// DFSPH at the default settings with a density tolerance of `tolerance`.
fn dfsph(tolerance: f32) -> PressureSolver {
    PressureSolver::Dfsph(DfsphParams {
        density_tolerance: tolerance,
        ..DfsphParams::default()
    })
}

/// A change that breaks a rule, and the part and field it breaks.
type Case = (fn(&mut Setup), Part, &'static str);

/// Every kind of bad value (zero, negative, NaN, infinite, out of range,
/// inconsistent) is refused with the part and the field it is in, by
/// `check` and the same by `build`.
#[test]
fn bad_values_are_refused_with_their_part_and_field() {
    let p = Part::Params;
    let m = Part::Material(0);
    let cases: Vec<Case> = vec![
        (
            |s| s.params.particle_radius = 0.0,
            p.clone(),
            "particle_radius",
        ),
        (
            |s| s.params.particle_radius = -0.01,
            p.clone(),
            "particle_radius",
        ),
        (
            |s| s.params.particle_radius = f32::NAN,
            p.clone(),
            "particle_radius",
        ),
        (
            |s| s.params.particle_radius = f32::INFINITY,
            p.clone(),
            "particle_radius",
        ),
        (|s| s.params.gravity.x = f32::NAN, p.clone(), "gravity"),
        (
            |s| s.params.solver = dfsph(0.0),
            p.clone(),
            "solver.density_tolerance",
        ),
        (
            |s| s.params.solver = dfsph(f32::NAN),
            p.clone(),
            "solver.density_tolerance",
        ),
        (
            |s| {
                if let PressureSolver::Dfsph(d) = &mut s.params.solver {
                    d.max_iterations = 0;
                }
            },
            p.clone(),
            "solver.max_iterations",
        ),
        (
            |s| {
                s.params.solver = PressureSolver::Wcsph(WcsphParams {
                    speed_of_sound: 0.0,
                })
            },
            p.clone(),
            "solver.speed_of_sound",
        ),
        (|s| s.params.materials.clear(), p.clone(), "materials"),
        (|s| s.params.dt_max = f32::INFINITY, p.clone(), "dt_max"),
        (|s| s.params.dt_min = -1.0, p.clone(), "dt_max"),
        (
            |s| s.params.thermal_time_scale = 0.0,
            p.clone(),
            "thermal_time_scale",
        ),
        (
            |s| {
                s.params.body_temperature.pop();
            },
            p.clone(),
            "body_temperature",
        ),
        (|s| s.params.cfl = 0.0, p.clone(), "cfl"),
        (|s| s.params.cfl = 1.5, p.clone(), "cfl"),
        (|s| s.params.xsph = -0.1, p.clone(), "xsph"),
        (
            |s| s.params.wall_friction = f32::NAN,
            p.clone(),
            "wall_friction",
        ),
        (
            |s| s.params.container_max.y = -1.0,
            p.clone(),
            "container_max",
        ),
        (
            |s| s.params.container_max = Vec3::splat(0.07),
            p.clone(),
            "container_max",
        ),
        (
            |s| s.params.materials[0].fluid.density = -1000.0,
            m.clone(),
            "fluid.density",
        ),
        (
            |s| s.params.materials[0].fluid.density = 0.0,
            m.clone(),
            "fluid.density",
        ),
        (
            |s| s.params.materials[0].fluid.viscosity = -1.0,
            m.clone(),
            "fluid.viscosity",
        ),
        (
            |s| s.params.materials[0].heat.state.specific_heat_solid = 0.0,
            m.clone(),
            "heat.state.specific_heat_solid",
        ),
        (
            |s| s.params.materials[0].heat.state.solidus = 10.0,
            m.clone(),
            "heat.state.liquidus",
        ),
        (
            |s| s.params.materials[0].heat.state.latent_heat = f64::NAN,
            m.clone(),
            "heat.state.latent_heat",
        ),
        (
            |s| s.params.materials[0].heat.conductivity_liquid = -0.6,
            m.clone(),
            "heat.conductivity_liquid",
        ),
        (
            |s| s.params.materials[0].solid.stiffness = 0.0,
            m.clone(),
            "solid.stiffness",
        ),
        (
            |s| s.params.materials[0].solid.clusters.min = 0,
            m.clone(),
            "solid.clusters",
        ),
        (
            |s| s.params.materials[0].solid.friction = -0.5,
            m.clone(),
            "solid.friction",
        ),
        (
            |s| s.params.materials[0].solid.linear = 2.0,
            m.clone(),
            "solid.linear",
        ),
        (|s| s.liquids[0].material = 3, Part::Liquid(0), "material"),
        (
            |s| {
                s.liquids[0].shape = Shape::Box {
                    min: Vec3::splat(0.5),
                    max: Vec3::splat(0.4),
                }
            },
            Part::Liquid(0),
            "shape",
        ),
        (
            |s| {
                s.liquids[0].shape = Shape::Box {
                    min: Vec3::splat(0.5),
                    max: Vec3::splat(1.5),
                }
            },
            Part::Liquid(0),
            "shape",
        ),
        (
            |s| s.liquids[0].temperature = f64::NAN,
            Part::Liquid(0),
            "temperature",
        ),
        (
            |s| s.liquids[0].velocity.z = f32::INFINITY,
            Part::Liquid(0),
            "velocity",
        ),
        (|s| s.liquids[0].settle = -1.0, Part::Liquid(0), "settle"),
        (
            |s| s.solids[0].temperature = 5.0,
            Part::Solid(0),
            "temperature",
        ),
        (
            |s| s.solids[0].angular_velocity.x = f32::NAN,
            Part::Solid(0),
            "angular_velocity",
        ),
        (
            |s| {
                s.solids[0].shape = Shape::Sphere {
                    center: Vec3::splat(0.2),
                    radius: 0.0,
                }
            },
            Part::Solid(0),
            "shape",
        ),
        (
            |s| s.solids[0].pinned_region = Some((Vec3::ONE, Vec3::ZERO)),
            Part::PinnedRegion(0),
            "pinned_region",
        ),
        (|s| s.obstacles[0].1.x = 0.7, Part::Obstacle(0), "box"),
    ];
    assert_eq!(scene().check(), Ok(()));
    for (k, (break_it, part, field)) in cases.into_iter().enumerate() {
        let mut setup = scene();
        break_it(&mut setup);
        let e = setup
            .check()
            .expect_err(&format!("case {k} ({field}) accepted"));
        assert_eq!((&e.part, e.field), (&part, Some(field)), "case {k}: {e}");
        assert!(!e.reason.is_empty());
        assert_eq!(setup.build(None).err(), Some(e), "case {k}");
    }
}

/// `Setup::estimate` bounds the boundary particles from above, as its
/// doc says ("an upper bound"), although `Boundary::sample` runs each
/// container face one particle radius and one kernel support past the
/// box's edges (at radius 2 cm in a metre cube with one small obstacle,
/// 5792 are sampled; the estimate once counted the faces over the box
/// alone and said 4152).
#[test]
fn the_estimate_bounds_the_boundary() {
    let setup = scene();
    let estimate = setup.estimate();
    let sim = setup.build(None).unwrap();
    assert!(
        estimate.boundary >= sim.boundary_particles() as u64,
        "estimated {}, sampled {}",
        estimate.boundary,
        sim.boundary_particles()
    );
}

/// The valid scene builds the particles its blocks ask for (5³ of water,
/// 2³ of ice in 6 tets; no more than `estimate` said), each of mass
/// ρ₀ d³; the falling water, a block
/// on the lattice where nothing compresses, then moves as one body in
/// free fall: every particle at `v = g t` (all of them the same), the
/// block's total momentum `M g t`, its drop `½ g t²` and the
/// symplectic Euler's `½ g t Δt` exactly, and it stays a lattice.
#[test]
fn a_valid_setup_builds_and_steps() {
    let setup = scene();
    let estimate = setup.estimate();
    let mut sim = setup.build(None).unwrap();
    assert!(estimate.particles >= sim.particles().len() as u64);
    let p = sim.particles();
    let liquid: Vec<usize> = (0..p.len())
        .filter(|&i| p.phase[i] == Phase::Liquid)
        .collect();
    assert_eq!(liquid.len(), 125);
    assert_eq!(p.len() - liquid.len(), 8);
    assert_eq!(sim.solid_stats().tets, 6);
    let d = setup.params.spacing();
    for i in 0..p.len() {
        assert!((p.mass[i] - 1000.0 * d * d * d).abs() <= 1e-6 * p.mass[i]);
    }
    let id_of: Vec<u32> = liquid.iter().map(|&i| p.id[i]).collect();
    let start: Vec<Vec3> = liquid.iter().map(|&i| p.x[i]).collect();
    let t = 0.1f32;
    let report = sim.advance(t as f64).unwrap();
    assert_eq!(report.clamped, 0);
    assert!(report.steps >= 20, "{} steps", report.steps);
    let p = sim.particles();
    let g = setup.params.gravity;
    // The frame in equal sub-steps of Δt: the drop is g Δt² Σ_k k over
    // them, ½ g t² + ½ g t Δt (0.05139 m in 21 steps).
    assert!(report.max_dt - report.min_dt <= 1e-6 * report.max_dt);
    let step = t / report.steps as f32;
    assert!((report.max_dt - step).abs() <= 1e-6 * step);
    let drop = start[0].y - p.x[sim.index_of(id_of[0]).unwrap()].y;
    let want = 0.5 * 9.81 * t * (t + step);
    assert!((drop - want).abs() < 1e-5, "dropped {drop}, want {want}");
    let mut momentum = Vec3::ZERO;
    for (k, &id) in id_of.iter().enumerate() {
        let i = sim.index_of(id).unwrap();
        assert!((p.v[i] - g * t).length() <= 1e-4 * 9.81 * t, "{}", p.v[i]);
        let moved = p.x[i] - start[k];
        assert!(
            (moved - Vec3::new(0.0, -drop, 0.0)).length() < 1e-5,
            "{moved}"
        );
        momentum += p.v[i] * p.mass[i];
    }
    let mass: f32 = liquid.iter().map(|&i| p.mass[i]).sum();
    assert!((momentum - g * (mass * t)).length() <= 1e-4 * mass * 9.81 * t);
    // The ice on the floor stays there, at rest (2 µm/s measured).
    for i in 0..p.len() {
        if p.phase[i] == Phase::Solid {
            assert!(
                p.v[i].length() < 1e-4 && p.x[i].y > 0.0,
                "{} {}",
                p.x[i],
                p.v[i]
            );
        }
    }
}
