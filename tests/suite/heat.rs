//! Heat conduction (paper eq. (1)) against the heat equation, and its
//! energy conservation.
//!
//! Resolution: particle radius 0.005 m, a cube of 24³ = 13,824 particles in
//! thermal-only mode (`motion = false`) with insulated walls and no air; a
//! Gaussian of initial width σ₀ = 3 spacings, enough particles across it
//! for the SPH Laplacian, spreading to about twice its variance.

use super::{simulation, with_threads};
use floe_core::Phase;

const SCENE: &str = r#"
[simulation]
particle_radius = 0.005
motion = false
dt_max = 0.05
[thermal]
time_scale = 1000.0
[air]
heat_transfer = 0.0
[container]
min = [0.0, 0.0, 0.0]
max = [0.24, 0.24, 0.24]
[[liquid]]
box = { min = [0.0, 0.0, 0.0], max = [0.24, 0.24, 0.24] }
temperature = 20.0
"#;

/// Thermal diffusivity α = s k / (ρ c) of the scene's water (m²/s).
fn diffusivity() -> f64 {
    1000.0 * 0.6 / (1000.0 * 4186.0)
}

#[test]
fn a_gaussian_spreads_as_the_heat_equation_says() {
    let (sigma0, amp, t_end) = (
        0.03_f64,
        10.0_f64,
        3.0_f64 / 4.0 * 0.03 * 0.03 / diffusivity(),
    );
    let result = with_threads(2, || {
        let mut sim = simulation(SCENE);
        let m = sim.params.heat[0].state.clone();
        let c = floe_core::Vec3::splat(0.12);
        let p = &mut sim.particles;
        for i in 0..p.len() {
            let r2 = (p.x[i] - c).length_squared() as f64;
            let t = 20.0 + amp * (-r2 / (2.0 * sigma0 * sigma0)).exp();
            p.enthalpy[i] = m.enthalpy(t, Phase::Liquid);
            p.temperature[i] = m.temperature(p.enthalpy[i]);
        }
        sim.advance(t_end).unwrap();
        let s2 = sigma0 * sigma0 + 2.0 * diffusivity() * t_end;
        let a = amp * (sigma0 * sigma0 / s2).powf(1.5);
        let p = &sim.particles;
        let mut worst: f64 = 0.0;
        for i in 0..p.len() {
            let r2 = (p.x[i] - c).length_squared() as f64;
            // Away from the insulated faces: within 2.5 σ₀ of the centre.
            if r2.sqrt() < 2.5 * sigma0 {
                let exact = 20.0 + a * (-r2 / (2.0 * s2)).exp();
                worst = worst.max((p.temperature[i] - exact).abs());
            }
        }
        (worst / amp, sim.steps())
    });
    let (linf, steps) = result;
    assert!(steps >= 20, "only {steps} steps");
    eprintln!(
        "Gaussian: L∞ error {:.3}% of the amplitude after {steps} steps",
        linf * 100.0
    );
    assert!(
        linf <= 0.01,
        "L∞ error {:.3}% of the amplitude",
        linf * 100.0
    );
}

#[test]
fn conduction_conserves_energy_in_a_closed_box() {
    // 2,000 steps of a hot half against a cold half, insulated, no air:
    // the total enthalpy may change only by round-off.
    let text = SCENE.replace("particle_radius = 0.005", "particle_radius = 0.012").replace(
        "temperature = 20.0",
        "temperature = 5.0\n[[liquid]]\nbox = { min = [0.12, 0.0, 0.0], max = [0.24, 0.24, 0.24] }\ntemperature = 80.0",
    );
    let (e0, e1, t0, t1, spread) = with_threads(2, || {
        let mut sim = simulation(&text.replace(
            "max = [0.24, 0.24, 0.24] }\ntemperature = 5.0",
            "max = [0.12, 0.24, 0.24] }\ntemperature = 5.0",
        ));
        let before = sim.measure();
        for _ in 0..2000 {
            sim.step(0.05);
        }
        let after = sim.measure();
        let t = &sim.particles.temperature;
        let spread =
            t.iter().cloned().fold(f64::MIN, f64::max) - t.iter().cloned().fold(f64::MAX, f64::min);
        (
            before.total_energy_j,
            after.total_energy_j,
            before.mean_temperature,
            after.mean_temperature,
            spread,
        )
    });
    assert!(
        ((e1 - e0) / e0).abs() < 1e-12,
        "energy drifted by {:e} of {e0} J",
        (e1 - e0) / e0
    );
    eprintln!(
        "closed box: relative energy change {:e}, temperature spread 75 K → {spread:.2} K",
        (e1 - e0) / e0
    );
    // Heat did flow (the 75 K step has spread out), the mean stayed.
    assert!(spread < 60.0, "temperature spread still {spread} K");
    assert!(
        (t1 - t0).abs() < 1e-6 && (t0 - 42.5).abs() < 1e-6,
        "mean temperature {t0} → {t1}"
    );
}

/// A 10 × 10 × 10 cube of water (1 cm spacing) in the middle of a larger
/// box, so that all its faces see the air; thermal-only.
fn cube_in_air(temperature: f64, air: f64, extra_material: &str) -> String {
    format!(
        r#"
[simulation]
particle_radius = 0.005
motion = false
dt_max = 1000.0
max_steps_per_frame = 1000000
[thermal]
time_scale = 1000.0
[air]
temperature = {air}
heat_transfer = 25.0
[materials.water]
{extra_material}
[container]
min = [0.0, 0.0, 0.0]
max = [0.3, 0.3, 0.3]
[[liquid]]
box = {{ min = [0.1, 0.1, 0.1], max = [0.2, 0.2, 0.2] }}
temperature = {temperature}
"#
    )
}

/// Run `steps` steps at 0.9 of the stable time step; returns
/// (E(0), E(end), heat from the air and the walls, melted + frozen).
fn ledger(text: &str, steps: usize) -> (f64, f64, f64, u64) {
    with_threads(2, || {
        let mut sim = simulation(text);
        let dt = 0.9 * floe_core::heat::stable_dt(&sim.params, sim.heat_kernel()) as f32;
        let e0 = sim.measure().total_energy_j;
        let mut changes = 0;
        for _ in 0..steps {
            let r = sim.step(dt);
            changes += (r.heat.melted + r.heat.frozen) as u64;
        }
        (
            e0,
            sim.measure().total_energy_j,
            sim.air_energy_j() + sim.wall_energy_j(),
            changes,
        )
    })
}

#[test]
fn the_energy_ledger_closes_over_ten_thousand_steps() {
    // Warmed by air, no phase change.
    let (e0, e1, air, changes) = ledger(&cube_in_air(10.0, 40.0, ""), 10_000);
    assert_eq!(changes, 0);
    assert!(air > 0.0);
    let gap = (e1 - e0 - air).abs() / e0;
    assert!(gap < 1e-9, "ledger off by {gap:e} of E(0) (gained {air} J)");
    // Frozen by air: every particle releases its latent heat and turns solid.
    let (e0, e1, air, changes) = ledger(&cube_in_air(1.0, -30.0, ""), 10_000);
    assert!(changes >= 1000, "only {changes} particles froze");
    let gap = (e1 - e0 - air).abs() / e0;
    assert!(gap < 1e-9, "ledger off by {gap:e} of E(0) (lost {air} J)");
    // On a plate held at 80 °C, in 0 °C air, melting from ice-cold water
    // that first freezes: both books, and phase changes both ways.
    let plate = cube_in_air(0.5, -5.0, "").replace(
        "min = [0.0, 0.0, 0.0]\nmax = [0.3, 0.3, 0.3]",
        "min = [0.0, 0.1, 0.0]\nmax = [0.3, 0.3, 0.3]\nfloor_temperature = 80.0",
    );
    assert!(plate.contains("floor_temperature"));
    let (e0, e1, books, changes) = ledger(&plate, 10_000);
    assert!(changes > 0);
    let gap = (e1 - e0 - books).abs() / e0;
    assert!(gap < 1e-9, "ledger with a hot plate off by {gap:e} of E(0)");
}

#[test]
fn a_hot_plate_heats_the_water_on_it() {
    let text = cube_in_air(10.0, 10.0, "").replace(
        "min = [0.0, 0.0, 0.0]\nmax = [0.3, 0.3, 0.3]",
        "min = [0.0, 0.1, 0.0]\nmax = [0.3, 0.3, 0.3]\nfloor_temperature = 60.0",
    );
    let (bottom, top, wall) = with_threads(2, || {
        let mut sim = simulation(&text);
        sim.advance(2.0).unwrap();
        let p = &sim.particles;
        let layer = |y: f32| {
            let t: Vec<f64> = (0..p.len())
                .filter(|&i| (p.x[i].y - y).abs() < 0.001)
                .map(|i| p.temperature[i])
                .collect();
            t.iter().sum::<f64>() / t.len() as f64
        };
        (layer(0.105), layer(0.195), sim.wall_energy_j())
    });
    assert!(wall > 0.0, "no heat from the plate: {wall} J");
    assert!(
        bottom > top + 1.0 && bottom > 12.0 && bottom < 60.0,
        "bottom {bottom} °C, top {top} °C"
    );
}

#[test]
fn a_small_cube_cools_as_a_lumped_body() {
    // Biot number h L / k = 25 · 0.1 / 100 = 0.025: the cube stays nearly
    // isothermal and its mean temperature follows
    // T_air + (T₀ − T_air) exp(−t/τ), τ = ρ c V / (s h A), A = 6 L².
    let text = cube_in_air(60.0, 20.0, "conductivity_liquid = 100.0");
    let (rho, c, l, h, s) = (1000.0, 4186.0, 0.1_f64, 25.0, 1000.0);
    let tau = rho * c * l.powi(3) / (s * h * 6.0 * l * l);
    let (m1, m2) = with_threads(2, || {
        let mut sim = simulation(&text);
        sim.advance(0.5 * tau).unwrap();
        let m1 = sim.measure().mean_temperature;
        sim.advance(0.5 * tau).unwrap();
        (m1, sim.measure().mean_temperature)
    });
    for (t, measured) in [(0.5_f64, m1), (1.0, m2)] {
        let expected = 20.0 + 40.0 * (-t).exp();
        let rel = (measured - 20.0) / (expected - 20.0) - 1.0;
        eprintln!(
            "lumped cooling at t = {t} τ: {measured:.3} °C, expected {expected:.3} °C ({:+.1}%)",
            rel * 100.0
        );
        assert!(
            rel.abs() <= 0.10,
            "at t = {t} τ: {measured} °C vs {expected} °C"
        );
    }
}

/// erf(x), Abramowitz & Stegun 7.1.26 (|error| < 1.5e-7).
fn erf(x: f64) -> f64 {
    let t = 1.0 / (1.0 + 0.3275911 * x.abs());
    let poly = t
        * (0.254829592
            + t * (-0.284496736 + t * (1.421413741 + t * (-1.453152027 + t * 1.061405429))));
    let y = 1.0 - poly * (-x * x).exp();
    if x >= 0.0 {
        y
    } else {
        -y
    }
}

#[test]
fn a_slab_melts_from_a_hot_wall_as_the_stefan_problem_says() {
    // One-phase Stefan problem: ice at its melting point, the wall at x = 0
    // held at 50 °C. Neumann's solution puts the front at s = 2λ√(α t), with
    // λ e^{λ²} erf λ = St/√π and St = c_l ΔT / L. The solid's specific heat
    // and conductivity are set to the liquid's: they do not enter the
    // one-phase solution, and the conduction time step stays that of water.
    // Resolution: a 60 × 8 × 8 slab (1 cm spacing, 3,840 particles) with
    // insulated sides; the front is checked once it has advanced 40, 45 and
    // 50 spacings (measured: +2.4%, +2.6%, +2.6%; a 4 × 4 slab, where every
    // particle is next to a side, ran 4.5% ahead).
    let text = r#"
[simulation]
particle_radius = 0.005
motion = false
dt_max = 1000.0
max_steps_per_frame = 1000000
[thermal]
time_scale = 1000.0
[air]
heat_transfer = 0.0
[materials.water]
specific_heat_solid = 4186.0
conductivity_solid = 0.6
[container]
min = [0.0, 0.0, 0.0]
max = [0.6, 0.08, 0.08]
x_min_temperature = 50.0
[[liquid]]
box = { min = [0.0, 0.0, 0.0], max = [0.6, 0.08, 0.08] }
temperature = 0.0
"#;
    let (d, dt_wall) = (0.01_f64, 50.0);
    let alpha = 1000.0 * 0.6 / (1000.0 * 4186.0);
    let st = 4186.0 * dt_wall / 334_000.0;
    // Solve λ e^{λ²} erf λ = St/√π by bisection.
    let target = st / std::f64::consts::PI.sqrt();
    let (mut lo, mut hi) = (0.0_f64, 2.0_f64);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if mid * (mid * mid).exp() * erf(mid) < target {
            lo = mid
        } else {
            hi = mid
        }
    }
    let lambda = 0.5 * (lo + hi);
    let wall = -0.5 * d; // the held wall's particle layer
    let fronts = with_threads(2, || {
        let mut sim = simulation(text);
        let m = sim.params.heat[0].state.clone();
        let p = &mut sim.particles;
        for i in 0..p.len() {
            p.phase[i] = Phase::Solid;
            p.enthalpy[i] = m.enthalpy(0.0, Phase::Solid);
            p.temperature[i] = m.temperature(p.enthalpy[i]);
            p.latent_fraction[i] = m.latent_fraction(p.enthalpy[i]);
        }
        let mut out = Vec::new();
        for s_target in [40.0, 45.0, 50.0] {
            let s = s_target * d;
            let t = (s / (2.0 * lambda)).powi(2) / alpha;
            sim.advance(t - sim.time()).unwrap();
            // Mean latent fraction of each layer along x; the front is where
            // it crosses 1/2, interpolated between layer centres.
            let p = &sim.particles;
            let mut layers = vec![(0.0, 0); 60];
            for i in 0..p.len() {
                let k = ((p.x[i].x as f64 - 0.5 * d) / d).round() as usize;
                layers[k].0 += p.latent_fraction[i];
                layers[k].1 += 1;
            }
            let f: Vec<f64> = layers.iter().map(|&(s, n)| s / n as f64).collect();
            let k = f
                .iter()
                .position(|&v| v < 0.5)
                .expect("the front left the slab");
            let x = |k: usize| 0.5 * d + k as f64 * d;
            let front = x(k - 1) + (f[k - 1] - 0.5) / (f[k - 1] - f[k]) * d;
            out.push((s, front - wall));
        }
        out
    });
    for (exact, measured) in fronts {
        let rel = measured / exact - 1.0;
        eprintln!(
            "Stefan front: Neumann {exact:.4} m, floe {measured:.4} m ({:+.2}%)",
            rel * 100.0
        );
        assert!(rel.abs() <= 0.03, "front {measured} m vs {exact} m");
    }
}

#[test]
fn freezing_emits_one_event_per_particle_that_turned_solid() {
    use floe_core::enthalpy::PhaseChange;
    with_threads(2, || {
        let mut sim = simulation(&cube_in_air(0.1, -30.0, ""));
        let dt = 0.9 * floe_core::heat::stable_dt(&sim.params, sim.heat_kernel()) as f32;
        let mut seen = 0;
        for _ in 0..3000 {
            let r = sim.step(dt);
            let events = sim.last_phase_changes();
            assert_eq!(events.len() as u32, r.heat.frozen + r.heat.melted);
            assert!(
                events.windows(2).all(|w| w[0].0 < w[1].0),
                "events not in particle order"
            );
            for &(i, change) in events {
                assert_eq!(change, PhaseChange::Freeze);
                assert_eq!(sim.particles.phase[i as usize], Phase::Solid);
                assert_eq!(sim.particles.latent_fraction[i as usize], 0.0);
            }
            seen += events.len();
        }
        let solid = sim
            .particles
            .phase
            .iter()
            .filter(|p| **p == Phase::Solid)
            .count();
        assert!(seen > 0);
        assert_eq!(
            seen, solid,
            "every solid particle froze through exactly one event"
        );
    });
}
