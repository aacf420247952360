//! `controls.rs`: what may change while a simulation runs, and its checks.

use super::params;
use crate::boundary::{BodyKind, Side, CONTAINER_BODIES};
use crate::controls::Controls;
use crate::heat::HeatKernel;
use crate::params::Params;
use crate::setup::Part;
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

/// The part and field a refusal names.
fn check(c: &Controls, params: &Params) -> Result<(), (Part, &'static str)> {
    let heat = HeatKernel::new(params.support(), params.spacing());
    c.check(params, &bodies(), &heat).map_err(|e| {
        assert!(!e.reason.is_empty());
        (e.part, e.field.expect("a field"))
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

/// Each control out of its rules is refused, naming the part and field
/// of the parameters it sets;
/// absolute zero itself is not a temperature, just above it is.
#[test]
fn out_of_range_controls_are_refused_by_key() {
    type Case = (fn(&mut Controls), (Part, &'static str));
    let cases: [Case; 16] = [
        (
            |c| c.air_temperature = -274.0,
            (Part::Params, "air_temperature"),
        ),
        (
            |c| c.air_temperature = -273.15,
            (Part::Params, "air_temperature"),
        ),
        (
            |c| c.air_temperature = f64::NAN,
            (Part::Params, "air_temperature"),
        ),
        (
            |c| c.air_temperature = f64::INFINITY,
            (Part::Params, "air_temperature"),
        ),
        (
            |c| c.air_heat_transfer = -1.0,
            (Part::Params, "air_heat_transfer"),
        ),
        (
            |c| c.body_temperature[2] = Some(-300.0),
            (Part::Body(BodyKind::Floor), "temperature"),
        ),
        (
            |c| c.body_temperature[1] = Some(f64::NAN),
            (Part::Body(BodyKind::Wall(Side::XMax)), "temperature"),
        ),
        (
            |c| c.body_temperature[6] = Some(-500.0),
            (Part::Body(BodyKind::Obstacle(0)), "temperature"),
        ),
        (
            |c| {
                c.body_temperature.pop();
            },
            (Part::Params, "body_temperature"),
        ),
        (|c| c.gravity.y = f32::NAN, (Part::Params, "gravity")),
        (
            |c| c.thermal_time_scale = 0.0,
            (Part::Params, "thermal_time_scale"),
        ),
        (|c| c.materials.clear(), (Part::Params, "materials")),
        (
            |c| c.materials[0].stiffness = 1.5,
            (Part::Material(0), "solid.stiffness"),
        ),
        (
            |c| c.materials[0].damping = -1.0,
            (Part::Material(0), "solid.damping"),
        ),
        (
            |c| c.materials[0].friction = f32::NAN,
            (Part::Material(0), "solid.friction"),
        ),
        // A step at rest below dt_min: gravity's reach needs 4.5e-7 s.
        (|c| c.gravity.y = -1.0e9, (Part::Params, "gravity")),
    ];
    let params = with_obstacle();
    for (break_it, key) in cases {
        let mut c = Controls::of(&params);
        break_it(&mut c);
        assert_eq!(check(&c, &params), Err(key), "{c:?}");
    }
    // Heat exchange sped up until its step is below dt_min.
    let mut c = Controls::of(&params);
    c.thermal_time_scale = 1e12;
    assert_eq!(
        check(&c, &params),
        Err((Part::Params, "thermal_time_scale"))
    );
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
    assert_eq!(
        (e.part, e.field),
        (Part::Material(0), Some("solid.stiffness"))
    );
    assert_eq!(sim.controls(), c);
}
