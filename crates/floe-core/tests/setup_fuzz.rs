//! The engine validates what it is given: random `Setup`s, built through
//! the public API only (no scene file), some sane and some not (NaN,
//! infinities, zeros, negatives, huge and tiny numbers in every field).
//! Each is refused by `Setup::check` (and then by `Setup::build`), or
//! builds and takes two steps in under 10 s; none panics. 1,000 setups here;
//! `cargo test --release -p floe-core --test setup_fuzz -- --ignored`
//! runs 10,000.

use floe_core::*;
use std::time::{Duration, Instant};

#[path = "common/splitmix.rs"]
mod splitmix;
use splitmix::SplitMix as Rng;

/// The draws of a random setup.
trait Draw {
    fn num(&mut self, lo: f64, hi: f64) -> f64;
    fn f(&mut self, lo: f64, hi: f64) -> f32;
    fn vec(&mut self, lo: f64, hi: f64) -> Vec3;
    fn count(&mut self, lo: u32, hi: u32) -> u32;
}

impl Draw for Rng {
    /// Usually a value in `[lo, hi]`; one time in `1 / WILD` a value that
    /// breaks a rule.
    fn num(&mut self, lo: f64, hi: f64) -> f64 {
        const WILD: [f64; 9] = [
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.0,
            -1.0,
            1e30,
            -1e30,
            1e-30,
            1e9,
        ];
        if self.chance(0.005) {
            WILD[self.below(WILD.len() as u64) as usize]
        } else {
            self.range(lo, hi)
        }
    }
    fn f(&mut self, lo: f64, hi: f64) -> f32 {
        self.num(lo, hi) as f32
    }
    fn vec(&mut self, lo: f64, hi: f64) -> Vec3 {
        Vec3::new(self.f(lo, hi), self.f(lo, hi), self.f(lo, hi))
    }
    fn count(&mut self, lo: u32, hi: u32) -> u32 {
        if self.chance(0.005) {
            [0, 1, u32::MAX, 1 << 20][self.below(4) as usize]
        } else {
            lo + self.below((hi - lo + 1) as u64) as u32
        }
    }
}

fn material(rng: &mut Rng) -> Material {
    let mut m = if rng.chance(0.5) {
        Material::water()
    } else {
        Material::wax()
    };
    let f = &mut m.fluid;
    f.density = rng.f(f.density as f64 * 0.5, f.density as f64 * 2.0);
    f.viscosity = rng.f(0.0, 1e-3);
    let h = &mut m.heat;
    h.conductivity_solid = rng.num(0.0, 3.0);
    h.conductivity_liquid = rng.num(0.0, 3.0);
    let s = &mut h.state;
    s.specific_heat_solid = rng.num(1000.0, 4000.0);
    s.specific_heat_liquid = rng.num(1000.0, 4000.0);
    s.solidus = rng.num(-5.0, 5.0);
    s.liquidus = s.solidus + rng.num(0.0, 5.0);
    s.latent_heat = rng.num(0.0, 4e5);
    let sm = &mut m.solid;
    sm.stiffness = rng.f(0.05, 1.0);
    sm.clusters.depth = rng.count(1, 3);
    sm.clusters.min = rng.count(1, 20);
    sm.clusters.max = rng.count(sm.clusters.min.min(60), 60);
    sm.damping = rng.f(0.0, 10.0);
    sm.friction = rng.f(0.0, 1.0);
    sm.linear = rng.f(0.0, 1.0);
    sm.plastic_yield = rng.f(0.0, 0.1);
    sm.plastic_creep = if rng.chance(0.2) {
        rng.f(0.0, 1.0)
    } else {
        0.0
    };
    sm.plastic_max = rng.f(0.0, 0.5);
    sm.rigid = rng.chance(0.2);
    m
}

fn shape(rng: &mut Rng, lo: Vec3, hi: Vec3) -> Shape {
    let size = hi - lo;
    let a = lo + size * Vec3::new(rng.f(0.0, 0.5), rng.f(0.0, 0.5), rng.f(0.0, 0.5));
    let b = a + size * Vec3::new(rng.f(0.3, 0.5), rng.f(0.3, 0.5), rng.f(0.3, 0.5));
    let room = (b - a).min_element() / 2.0;
    match rng.below(3) {
        0 => Shape::Box { min: a, max: b },
        1 => Shape::Sphere {
            center: (a + b) / 2.0,
            radius: room * rng.f(0.5, 1.0),
        },
        _ => Shape::Cylinder {
            center: (a + b) / 2.0,
            radius: room * rng.f(0.5, 1.0),
            height: 2.0 * room * rng.f(0.5, 1.0),
            axis: if rng.chance(0.95) {
                Vec3::Y
            } else {
                rng.vec(-1.0, 1.0)
            },
        },
    }
}

fn setup(rng: &mut Rng) -> Setup {
    let r = rng.f(0.012, 0.025);
    let lo = rng.vec(-1.0, 1.0);
    let hi = lo + rng.vec(0.25, 0.5);
    let materials: Vec<Material> = (0..1 + rng.below(2)).map(|_| material(rng)).collect();
    let n = materials.len() as u64;
    let pick = |rng: &mut Rng| {
        if rng.chance(0.02) {
            n as u16
        } else {
            rng.below(n) as u16
        }
    };
    let obstacles: Vec<(Vec3, Vec3)> = (0..rng.below(2))
        .map(|_| {
            let a = lo + (hi - lo) * 0.6;
            (a, a + Vec3::splat(rng.f(0.02, 0.1)))
        })
        .collect();
    let bodies = 6 + obstacles.len() + (rng.chance(0.02) as usize);
    let solver = if rng.chance(0.8) {
        let max = rng.count(5, 100);
        PressureSolver::Dfsph(DfsphParams {
            density_tolerance: rng.f(1e-4, 1e-2),
            divergence_tolerance: rng.f(1e-4, 1e-2),
            min_iterations: rng.count(0, max.min(5)),
            max_iterations: max,
        })
    } else {
        PressureSolver::Wcsph(WcsphParams {
            speed_of_sound: rng.f(10.0, 60.0),
        })
    };
    let dt_max = rng.f(1e-3, 5e-3);
    let params = Params {
        particle_radius: r,
        gravity: rng.vec(-10.0, 10.0),
        solver,
        materials,
        coupling: if rng.chance(0.5) {
            Coupling::Blend
        } else {
            Coupling::Coupled
        },
        solid_substep: rng.f(5e-4, 5e-3),
        thermal_time_scale: rng.num(0.1, 100.0),
        air_temperature: rng.num(-30.0, 60.0),
        air_heat_transfer: rng.num(0.0, 100.0),
        body_temperature: (0..bodies)
            .map(|_| rng.chance(0.3).then(|| rng.num(-30.0, 60.0)))
            .collect(),
        cfl: rng.f(0.1, 1.0),
        dt_min: rng.f(1e-7, 1e-5),
        dt_max,
        reorder_interval: rng.count(0, 32),
        container_min: lo,
        container_max: hi,
        container_lid: rng.chance(0.7),
        motion: rng.chance(0.9),
        xsph: rng.f(0.0, 0.5),
        wall_friction: rng.f(0.0, 10.0),
    };
    let solids = (0..rng.below(3))
        .map(|_| SolidBlock {
            material: pick(rng),
            shape: shape(rng, lo, hi),
            temperature: rng.num(-40.0, -6.0),
            velocity: rng.vec(-1.0, 1.0),
            angular_velocity: rng.vec(-2.0, 2.0),
            pinned: rng.chance(0.1),
            pinned_region: None,
        })
        .collect();
    let liquids = (0..rng.below(3))
        .map(|_| LiquidBlock {
            material: pick(rng),
            shape: shape(rng, lo, hi),
            temperature: rng.num(0.0, 60.0),
            velocity: rng.vec(-1.0, 1.0),
            settle: 0.0,
        })
        .collect();
    Setup {
        params,
        obstacles,
        solids,
        liquids,
    }
}

/// What became of a setup.
#[derive(Debug, Default)]
struct Outcomes {
    refused: usize,
    refused_by_build: usize,
    stepped: usize,
    unstable: usize,
}

fn run(cases: u64) -> Outcomes {
    let mut out = Outcomes::default();
    let from = std::env::var("FUZZ_FROM").map_or(0, |v| v.parse().unwrap());
    for case in from..cases {
        let mut rng = Rng(case);
        let s = setup(&mut rng);
        if std::env::var_os("FUZZ_SHOW").is_some() {
            eprintln!("CASE {case}: {s:?}");
        }
        let start = Instant::now();
        let checked = s.check();
        let built = s.build(None);
        match (checked, built) {
            (Err(e), Err(again)) => {
                assert_eq!(e, again, "case {case}: build refuses as check does");
                assert!(!e.to_string().is_empty());
                out.refused += 1;
                if std::env::var_os("FUZZ_SHOW").is_some() {
                    eprintln!("REFUSED {:?} {:?}", e.part, e.field);
                }
            }
            (Err(e), Ok(_)) => panic!("case {case}: check refused ({e}) what build built"),
            (Ok(()), Err(e)) => {
                // Sampling's own refusals: a block with no particles,
                // overlapping solids.
                assert!(!e.to_string().is_empty());
                out.refused_by_build += 1;
                if std::env::var_os("FUZZ_SHOW").is_some() {
                    eprintln!("BUILD {e}");
                }
            }
            (Ok(()), Ok(mut sim)) => {
                // Two frames of one step or more each.
                let frame = (sim.params().dt_max as f64).min(0.002);
                match sim.advance(frame).and_then(|_| sim.advance(frame)) {
                    Ok(r) => {
                        assert!(r.steps >= 1, "case {case}: {} steps", r.steps);
                        let p = sim.particles();
                        assert!(p.x.iter().all(|x| x.is_finite()), "case {case}");
                        out.stepped += 1;
                    }
                    Err(e) => {
                        assert!(!e.to_string().is_empty());
                        out.unstable += 1;
                    }
                }
            }
        }
        let took = start.elapsed();
        assert!(
            took < Duration::from_secs(10),
            "case {case} took {took:?}: {s:?}"
        );
    }
    out
}

#[test]
fn random_setups_are_refused_or_step() {
    let out = run(1000);
    // The generator is meant to give all three: a change that refuses
    // everything (or nothing) would make this test prove little.
    assert!(out.refused > 30, "{out:?}");
    assert!(out.stepped > 100, "{out:?}");
}

#[test]
#[ignore = "10,000 setups: minutes"]
fn many_random_setups_are_refused_or_step() {
    let out = run(10_000);
    assert!(out.stepped > 1000, "{out:?}");
}
