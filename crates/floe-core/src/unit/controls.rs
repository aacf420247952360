//! `controls.rs`: what may change while a simulation runs, and its checks.

use super::params;
use crate::boundary::{BodyKind, CONTAINER_BODIES};
use crate::controls::Controls;
use crate::heat::HeatKernel;
use crate::params::Params;
use crate::{LiquidBlock, Setup, Shape};
use glam::Vec3;

/// The container's six bodies and one obstacle.
fn bodies() -> Vec<BodyKind> {
    let mut b = CONTAINER_BODIES.to_vec();
    b.push(BodyKind::Obstacle(0));
    b
}

/// Test parameters with one entry per body of [`bodies`].
fn with_obstacle() -> Params {
    Params {
        body_temperature: vec![None; 7],
        ..params()
    }
}

fn check(c: &Controls, params: &Params) -> Result<(), String> {
    let heat = HeatKernel::new(params.support(), params.spacing());
    c.check(params, &bodies(), &heat).map_err(|e| {
        assert!(!e.reason.is_empty());
        e.key
    })
}

/// Controls changed, put into parameters and read back, are the same; the
/// parameters they do not cover are untouched; and the defaults pass.
#[test]
fn controls_round_trip_through_the_parameters() {
    let params = with_obstacle();
    let c0 = Controls::of(&params);
    assert_eq!(check(&c0, &params), Ok(()));
    let mut c = c0.clone();
    c.air_temperature = -30.0;
    c.air_heat_transfer = 100.0;
    c.body_temperature[2] = Some(90.0);
    c.body_temperature[6] = Some(-10.0);
    c.gravity = Vec3::new(1.0, -3.0, 0.5);
    c.thermal_time_scale = 20.0;
    c.materials[0].stiffness = 0.25;
    c.materials[0].damping = 3.0;
    c.materials[0].friction = 0.9;
    assert_eq!(check(&c, &params), Ok(()));
    let mut changed = params.clone();
    c.apply_to(&mut changed);
    assert_eq!(Controls::of(&changed), c);
    assert_ne!(Controls::of(&params), c);
    // What is not a control stays as it was.
    assert_eq!(changed.particle_radius, params.particle_radius);
    assert_eq!(changed.dt_max, params.dt_max);
    assert_eq!(changed.materials[0].fluid, params.materials[0].fluid);
    assert_eq!(changed.materials[0].heat, params.materials[0].heat);
    assert_eq!(
        changed.materials[0].solid.clusters,
        params.materials[0].solid.clusters
    );
    // Back again.
    c0.apply_to(&mut changed);
    assert_eq!(Controls::of(&changed), c0);
}

/// Each control out of its rules is refused with its scene-file key;
/// absolute zero itself is not a temperature, just above it is.
#[test]
fn out_of_range_controls_are_refused_by_key() {
    type Case = (fn(&mut Controls), &'static str);
    let cases: [Case; 16] = [
        (|c| c.air_temperature = -274.0, "air.temperature"),
        (|c| c.air_temperature = -273.15, "air.temperature"),
        (|c| c.air_temperature = f64::NAN, "air.temperature"),
        (|c| c.air_temperature = f64::INFINITY, "air.temperature"),
        (|c| c.air_heat_transfer = -1.0, "air.heat_transfer"),
        (
            |c| c.body_temperature[2] = Some(-300.0),
            "container.floor_temperature",
        ),
        (
            |c| c.body_temperature[1] = Some(f64::NAN),
            "container.x_max_temperature",
        ),
        (
            |c| c.body_temperature[6] = Some(-500.0),
            "obstacle[1].temperature",
        ),
        (
            |c| {
                c.body_temperature.pop();
            },
            "body_temperature",
        ),
        (|c| c.gravity.y = f32::NAN, "simulation.gravity"),
        (|c| c.thermal_time_scale = 0.0, "thermal.time_scale"),
        (|c| c.materials.clear(), "materials"),
        (|c| c.materials[0].stiffness = 1.5, "materials[0].stiffness"),
        (|c| c.materials[0].damping = -1.0, "materials[0].damping"),
        (
            |c| c.materials[0].friction = f32::NAN,
            "materials[0].friction",
        ),
        // A step at rest below dt_min: gravity's reach needs 4.5e-7 s.
        (|c| c.gravity.y = -1.0e9, "simulation.gravity"),
    ];
    let params = with_obstacle();
    for (break_it, key) in cases {
        let mut c = Controls::of(&params);
        break_it(&mut c);
        assert_eq!(check(&c, &params), Err(key.to_string()), "{c:?}");
    }
    // Heat exchange sped up until its step is below dt_min.
    let mut c = Controls::of(&params);
    c.thermal_time_scale = 1e12;
    assert_eq!(check(&c, &params), Err("thermal.time_scale".into()));
    let mut c = Controls::of(&params);
    c.air_temperature = -273.0;
    c.body_temperature[0] = Some(-273.0);
    assert_eq!(check(&c, &params), Ok(()));
}

/// A simulation takes valid controls and reports them back; a refused
/// change leaves it as it was.
#[test]
fn a_simulation_takes_controls_or_keeps_its_own() {
    let setup = Setup {
        params: Params {
            particle_radius: 0.05,
            ..Params::default()
        },
        liquids: vec![LiquidBlock {
            material: 0,
            shape: Shape::Box {
                min: Vec3::splat(0.2),
                max: Vec3::splat(0.5),
            },
            temperature: 20.0,
            velocity: Vec3::ZERO,
            settle: 0.0,
        }],
        ..Setup::default()
    };
    let mut sim = setup.build(None).unwrap();
    let mut c = sim.controls();
    c.air_temperature = 60.0;
    c.body_temperature[2] = Some(5.0);
    sim.set_controls(c.clone()).unwrap();
    assert_eq!(sim.controls(), c);
    assert_eq!(sim.params().air_temperature, 60.0);
    let mut bad = c.clone();
    bad.materials[0].stiffness = 0.0;
    let e = sim.set_controls(bad).unwrap_err();
    assert_eq!(e.key, "materials[0].stiffness");
    assert_eq!(sim.controls(), c);
}
