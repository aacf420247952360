//! Controls (issue 10): what may change while a simulation runs, taken at
//! any step, checked by the core with the scene file's rules, refused with
//! the part and field when it would break them, and kept by a checkpoint.

use super::simulation;
use floe_core::{BodyKind, Controls, Part, Simulation, State, Vec3};

/// A 6³ block of 20 °C water in 20 °C air on an insulated floor, an
/// obstacle beside it.
const POOL: &str = r#"
[simulation]
particle_radius = 0.01
[thermal]
time_scale = 1000.0
[air]
temperature = 20.0
heat_transfer = 10.0
[container]
min = [0.0, 0.0, 0.0]
max = [0.12, 0.2, 0.12]
[[obstacle]]
box = { min = [0.1, 0.0, 0.0], max = [0.12, 0.06, 0.12] }
[[liquid]]
box = { min = [0.0, 0.0, 0.0], max = [0.1, 0.06, 0.12] }
temperature = 20.0
"#;

fn mean_temperature(sim: &Simulation) -> f64 {
    let t = &sim.particles().temperature;
    t.iter().sum::<f64>() / t.len() as f64
}

#[test]
fn controls_change_a_running_simulation_and_the_ledger_follows() {
    let mut sim = simulation(POOL);
    let e0 = sim.measure().total_energy_j;
    sim.advance(0.2).unwrap();
    let t0 = mean_temperature(&sim);
    assert!((t0 - 20.0).abs() < 1e-9, "nothing to exchange yet");
    assert_eq!(sim.wall_energy_j(), 0.0);
    // Hot air, and the floor switched from insulated to held at 80 °C.
    let mut c = sim.controls();
    c.air_temperature = 60.0;
    c.air_heat_transfer = 25.0;
    let floor = sim
        .bodies()
        .iter()
        .position(|b| *b == BodyKind::Floor)
        .unwrap();
    c.body_temperature[floor] = Some(80.0);
    sim.set_controls(c.clone()).unwrap();
    assert_eq!(sim.controls(), c);
    sim.advance(0.2).unwrap();
    let t1 = mean_temperature(&sim);
    let (air, wall) = (sim.air_energy_j(), sim.wall_energy_j());
    println!("{t0:.3} → {t1:.3} °C; from the air {air:.1} J, the floor {wall:.1} J");
    assert!(t1 > t0 + 0.1 && air > 0.0 && wall > 0.0);
    let ledger = (sim.measure().total_energy_j - e0 - air - wall).abs() / e0;
    assert!(ledger < 1e-9, "ledger off by {ledger:e}");
    // Insulated again: the floor stops giving heat.
    c.body_temperature[floor] = None;
    c.air_heat_transfer = 0.0;
    sim.set_controls(c).unwrap();
    sim.advance(0.1).unwrap();
    assert_eq!(sim.wall_energy_j(), wall);
    assert_eq!(sim.air_energy_j(), air);
}

#[test]
fn a_control_that_breaks_the_rules_is_refused_and_changes_nothing() {
    let mut sim = simulation(POOL);
    let before = sim.controls();
    let obstacle = sim
        .bodies()
        .iter()
        .position(|b| matches!(b, BodyKind::Obstacle(_)))
        .unwrap();
    type Change = Box<dyn Fn(&mut Controls)>;
    let cases: Vec<((Part, &str), Change)> = vec![
        (
            (Part::Material(0), "solid.stiffness"),
            Box::new(|c| c.materials[0].stiffness = 0.0),
        ),
        (
            (Part::Material(0), "solid.stiffness"),
            Box::new(|c| c.materials[0].stiffness = 1.5),
        ),
        (
            (Part::Material(0), "solid.damping"),
            Box::new(|c| c.materials[0].damping = -1.0),
        ),
        (
            (Part::Material(0), "solid.friction"),
            Box::new(|c| c.materials[0].friction = f32::NAN),
        ),
        (
            (Part::Params, "air_temperature"),
            Box::new(|c| c.air_temperature = -300.0),
        ),
        (
            (Part::Params, "air_temperature"),
            Box::new(|c| c.air_temperature = f64::NAN),
        ),
        (
            (Part::Params, "air_heat_transfer"),
            Box::new(|c| c.air_heat_transfer = -1.0),
        ),
        (
            (Part::Params, "thermal_time_scale"),
            Box::new(|c| c.thermal_time_scale = 0.0),
        ),
        // Conduction this fast needs steps far below dt_min.
        (
            (Part::Params, "thermal_time_scale"),
            Box::new(|c| c.thermal_time_scale = 1e12),
        ),
        // So does gravity this strong.
        (
            (Part::Params, "gravity"),
            Box::new(|c| c.gravity = Vec3::new(0.0, -1e9, 0.0)),
        ),
        (
            (Part::Params, "gravity"),
            Box::new(|c| c.gravity = Vec3::new(0.0, f32::INFINITY, 0.0)),
        ),
        (
            (Part::Body(BodyKind::Obstacle(0)), "temperature"),
            Box::new(move |c| c.body_temperature[obstacle] = Some(-280.0)),
        ),
        (
            (Part::Params, "body_temperature"),
            Box::new(|c| c.body_temperature.pop().map(|_| ()).unwrap()),
        ),
        (
            (Part::Params, "materials"),
            Box::new(|c| c.materials.clear()),
        ),
    ];
    for (key, change) in cases {
        let mut c = before.clone();
        change(&mut c);
        let e = sim.set_controls(c).unwrap_err();
        assert_eq!(
            (e.part.clone(), e.field),
            (key.0.clone(), Some(key.1)),
            "{e}"
        );
        assert!(!e.reason.is_empty());
        assert_eq!(sim.controls(), before, "a refused change changed {key:?}");
    }
    // The NaN temperature is called NaN, not "below absolute zero".
    let mut c = before.clone();
    c.air_temperature = f64::NAN;
    let e = sim.set_controls(c).unwrap_err().to_string();
    assert!(e.contains("NaN") && !e.contains("below"), "{e}");
    // The scene file is held to the same rule, with the key's line.
    let strong = POOL.replace("[thermal]", "gravity = [0.0, -1e9, 0.0]\n[thermal]");
    let src = floe::scene::Source {
        file: "strong.toml".into(),
        text: strong,
    };
    let resolved = src.resolve(16 << 30).unwrap();
    let e = match floe::scene::build(&resolved, &src) {
        Ok(_) => panic!("a scene whose gravity pins the step below dt_min was built"),
        Err(e) => e.to_string(),
    };
    assert!(
        e.starts_with("strong.toml:4:") && e.contains("gravity") && e.contains("dt_min"),
        "{e}"
    );
}

/// A simulation restored from another's state (as a checkpoint does) takes
/// its controls and goes on exactly as it would have.
#[test]
fn a_restored_state_keeps_the_controls_in_effect() {
    let mut a = simulation(POOL);
    a.advance(0.1).unwrap();
    let mut c = a.controls();
    c.air_temperature = 70.0;
    c.gravity = Vec3::new(1.0, -5.0, 0.0);
    a.set_controls(c.clone()).unwrap();
    a.advance(0.05).unwrap();
    let bytes = postcard::to_stdvec(&a.state()).unwrap();
    let mut b = simulation(POOL);
    b.restore(postcard::from_bytes::<State>(&bytes).unwrap())
        .unwrap();
    assert_eq!(b.controls(), c);
    a.advance(0.1).unwrap();
    b.advance(0.1).unwrap();
    assert_eq!(a.particles().x, b.particles().x);
    assert_eq!(a.particles().enthalpy, b.particles().enthalpy);
    assert_eq!(a.air_energy_j(), b.air_energy_j());
    // A state that does not fit is refused and leaves the simulation as it was.
    let mut small = simulation(&POOL.replace("max = [0.1, 0.06, 0.12]", "max = [0.1, 0.04, 0.12]"));
    let n = small.particles().len();
    let e = small
        .restore(postcard::from_bytes::<State>(&bytes).unwrap())
        .unwrap_err();
    assert!(e.to_string().contains("particles"), "{e}");
    assert_eq!(small.particles().len(), n);
}
