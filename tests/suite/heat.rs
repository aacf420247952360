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
    let w = Water::new();
    1000.0 * w.k_l / (w.rho * w.c_l)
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
        let m = sim.params().materials[0].heat.state.clone();
        let c = floe_core::Vec3::splat(0.12);
        let p = floe_core::bench::particles_mut(&mut sim);
        for i in 0..p.len() {
            let r2 = (p.x[i] - c).length_squared() as f64;
            let t = 20.0 + amp * (-r2 / (2.0 * sigma0 * sigma0)).exp();
            p.enthalpy[i] = m.enthalpy(t, Phase::Liquid);
            p.temperature[i] = m.temperature(p.enthalpy[i]);
        }
        sim.advance(t_end).unwrap();
        let s2 = sigma0 * sigma0 + 2.0 * diffusivity() * t_end;
        let a = amp * (sigma0 * sigma0 / s2).powf(1.5);
        let p = &sim.particles();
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
            floe_core::bench::step(&mut sim, 0.05);
        }
        let after = sim.measure();
        let t = &sim.particles().temperature;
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
        let dt = 0.9
            * floe_core::bench::heat_stable_dt(sim.params(), floe_core::bench::heat_kernel(&sim))
                as f32;
        let e0 = sim.measure().total_energy_j;
        let mut changes = 0;
        for _ in 0..steps {
            let r = floe_core::bench::step(&mut sim, dt);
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
        let p = &sim.particles();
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
    let w = Water::new();
    let (rho, c, l, h, s) = (w.rho, w.c_l, 0.1_f64, 25.0, 1000.0);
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

/// erfc(x), Abramowitz & Stegun 7.1.26 (|error| < 1.5e-7).
fn erfc(x: f64) -> f64 {
    if x < 0.0 {
        return 2.0 - erfc(-x);
    }
    let t = 1.0 / (1.0 + 0.3275911 * x);
    let poly = t
        * (0.254829592
            + t * (-0.284496736 + t * (1.421413741 + t * (-1.453152027 + t * 1.061405429))));
    poly * (-x * x).exp()
}

fn erf(x: f64) -> f64 {
    1.0 - erfc(x)
}

/// Particle spacing of the slab scenes (m).
const D: f64 = 0.01;

/// A slab `across × across` particles in section and `length` particles
/// long in x (1 cm spacing, from x = 0), thermal-only, no air, every face
/// insulated except x_min, held at `wall` °C; water with the `material`
/// overrides, all liquid at `temperature` °C (tests turn it to ice).
fn slab(across: usize, length: usize, wall: f64, temperature: f64, material: &str) -> String {
    let (x, w) = (length as f64 * D, across as f64 * D);
    format!(
        r#"
[simulation]
particle_radius = {r}
motion = false
dt_max = 1000.0
max_steps_per_frame = 1000000
[thermal]
time_scale = 1000.0
[air]
heat_transfer = 0.0
[materials.water]
{material}
[container]
min = [0.0, 0.0, 0.0]
max = [{x}, {w}, {w}]
x_min_temperature = {wall}
[[liquid]]
box = {{ min = [0.0, 0.0, 0.0], max = [{x}, {w}, {w}] }}
temperature = {temperature}
"#,
        r = 0.5 * D
    )
}

/// Water whose ice has the liquid's specific heat and conductivity: the
/// conduction time step stays that of water (ice conducts 7.3× faster).
const ICE_AS_WATER: &str = "specific_heat_solid = 4186.0\nconductivity_solid = 0.6";

/// Mean of `value` over each layer of a slab along x (layer k centred at
/// x = (k + ½) d).
fn layer_means(sim: &floe_core::Simulation, value: impl Fn(usize) -> f64) -> Vec<f64> {
    let p = &sim.particles();
    let n = (0..p.len())
        .map(|i| (p.x[i].x as f64 / D).floor() as usize + 1)
        .max()
        .unwrap_or(0);
    let mut sums = vec![(0.0, 0usize); n];
    for i in 0..p.len() {
        let k = (p.x[i].x as f64 / D).floor() as usize;
        sums[k].0 += value(i);
        sums[k].1 += 1;
    }
    sums.iter().map(|&(s, n)| s / n as f64).collect()
}

/// The minimiser of `f` on `[lo, hi]` (golden section; `f` unimodal).
fn golden(mut lo: f64, mut hi: f64, f: impl Fn(f64) -> f64) -> f64 {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..40 {
        let (a, b) = (hi - g * (hi - lo), lo + g * (hi - lo));
        if f(a) < f(b) {
            hi = b
        } else {
            lo = a
        }
    }
    0.5 * (lo + hi)
}

/// Conduction alone along a slab against a held wall, no phase change:
/// water at T₀ = 20 °C, the x_min face held at T_w = 60 °C from t = 0, the
/// other faces insulated, no air. The semi-infinite solid's solution is
/// `T = T_w + (T₀ − T_w) erf((x − x_w)/(2√(α t)))`.
///
/// Where the wall is: the held face is a layer of boundary particles one
/// radius outside the region (`x = −d/2`), on the liquid's lattice and with
/// its volume d³, conducting like particles at T_w. The kernel's support
/// `h = 2d` reaches, along x, only the next layer (a lattice point two
/// layers away is exactly `h` away, outside it), so for a temperature that
/// varies along x alone each layer exchanges heat with the layers either
/// side: a three-point difference scheme in x whose Dirichlet node is the
/// wall layer, i.e. `x_w = −d/2`, to second order in d. Measured: fitting
/// x_w and α together puts the wall at −0.49 … −0.55 d.
///
/// One exception, a boundary layer: the held plane extends one support past
/// the container's edges (`boundary.rs`), so a first-layer particle at a
/// side also conducts with the wall particles beyond the side, which no
/// particle of the second layer mirrors (9 wall neighbours against 6 in the
/// next layer; an edge particle 9 against 4). Those particles run hot, by
/// 2.4% of ΔT at √(α t) = 4 d and 1.2% at 8 d, falling as `d/√(α t)`.
/// The profile is therefore checked at √(α t) = 12 spacings (printed at 4
/// and 8 too), on slabs 4 × 4 and 8 × 8 particles across and 72 long (the
/// far end sees erfc(3) ≈ 2·10⁻⁵ of the step): every particle within 1% of
/// the temperature difference (measured 0.73% and 0.79%). The effective
/// diffusivity, a least squares fit of α on the layers' mean temperatures
/// with x_w = −d/2, is printed: measured 0.985–0.988 (4 × 4) and
/// 0.994–0.995 (8 × 8); with the earlier normalisation by the mean of the
/// three directions it was 1.105–1.120 and 1.055–1.065.
#[test]
fn conduction_from_a_held_wall_follows_the_erf_solution() {
    let (t0, tw) = (20.0_f64, 60.0_f64);
    let mut checked = Vec::new();
    for across in [4usize, 8] {
        let text = slab(across, 72, tw, t0, ICE_AS_WATER);
        let rows = with_threads(2, || {
            let mut sim = simulation(&text);
            let alpha = diffusivity();
            let mut rows = Vec::new();
            for spread in [4.0_f64, 8.0, 12.0] {
                let t = (spread * D).powi(2) / alpha;
                sim.advance(t - sim.time()).unwrap();
                let exact = |x: f64, xw: f64, a: f64| {
                    tw + (t0 - tw) * erf((x - xw) / (2.0 * (a * t).sqrt()))
                };
                let p = &sim.particles();
                let linf = (0..p.len())
                    .map(|i| (p.temperature[i] - exact(p.x[i].x as f64, -0.5 * D, alpha)).abs())
                    .fold(0.0, f64::max)
                    / (tw - t0);
                let layers = layer_means(&sim, |i| sim.particles().temperature[i]);
                let misfit = |xw: f64, a: f64| {
                    layers
                        .iter()
                        .enumerate()
                        .map(|(k, &t)| (t - exact((k as f64 + 0.5) * D, xw, a)).powi(2))
                        .sum::<f64>()
                };
                let ratio = golden(0.7, 1.3, |r| misfit(-0.5 * D, r * alpha));
                // Joint fit: the best wall position, each with its best α.
                let fit_a = |xw: f64| golden(0.7, 1.3, |r| misfit(xw, r * alpha));
                let xw = golden(-1.5 * D, 0.5 * D, |xw| misfit(xw, fit_a(xw) * alpha));
                rows.push((spread, linf, ratio, xw / D, fit_a(xw), sim.steps()));
            }
            rows
        });
        for (spread, linf, ratio, xw, joint, steps) in rows {
            eprintln!(
                "conduction {across}×{across}: √(αt) = {spread} d ({steps} steps): L∞ {:.2}% of ΔT, \
                 α_eff/α = {ratio:.4} (wall at −d/2); joint fit: wall at {xw:+.3} d, α_eff/α = {joint:.4}",
                linf * 100.0
            );
            if spread == 12.0 {
                checked.push((across, spread, linf));
            }
        }
    }
    for (across, spread, linf) in checked {
        assert!(
            linf <= 0.01,
            "{across}×{across} at √(αt) = {spread} d: L∞ error {:.2}% of ΔT",
            linf * 100.0
        );
    }
}

/// A slab melting from a hot wall: one case of the Stefan problem.
#[derive(Clone, Copy, Debug)]
struct Melt {
    /// The liquid's Stefan number `St_l = c_l (T_w − T_m)/L`; sets T_w.
    st: f64,
    /// Initial temperature of the ice (°C): 0 (the melting point) is the
    /// one-phase problem, below it the two-phase one.
    ice_at: f64,
    /// Water's own ice (c_s = 2100 J/(kg K), k_s = 2.2 W/(m K)); else ice
    /// with the liquid's c and k ([`ICE_AS_WATER`]).
    real_ice: bool,
    /// Particles across the square section.
    across: usize,
    /// Front positions to check, in spacings from the wall.
    fronts: &'static [f64],
}

/// Neumann's λ: the front is at `s = 2λ√(α_l t)`. The liquid (0 < x < s,
/// wall at T_w) is `T_w − (T_w − T_m) erf(x/(2√(α_l t)))/erf λ`, the solid
/// (x > s, initially T₀ ≤ T_m) `T₀ + (T_m − T₀) erfc(x/(2√(α_s t)))/erfc(νλ)`
/// with `ν = √(α_l/α_s)`, and the front's energy balance
/// `ρ L ds/dt = −k_l ∂_x T_l + k_s ∂_x T_s` gives
///
/// `St_l/(e^{λ²} erf λ) − St_s/(ν e^{ν²λ²} erfc(νλ)) = λ√π`,
/// `St_s = c_s (T_m − T₀)/L`
///
/// (the solid's flux, divided by `ρ L √(α_l/t)`, is
/// `k_s (T_m − T₀)/(ρ L √(π α_s α_l)) · e^{−ν²λ²}/erfc(νλ)` and
/// `k_s/(ρ √(α_s α_l)) = c_s/ν`: so `St_s/ν`, not `St_s ν`). Checked with a
/// 1-D difference model of the same enthalpy scheme
/// ([`neumanns_root_matches_a_one_dimensional_enthalpy_model`]). St_s = 0 is
/// the one-phase `λ e^{λ²} erf λ = St_l/√π`. The left side falls with λ, so
/// bisection finds the one root.
fn neumann_lambda(st_l: f64, st_s: f64, nu: f64) -> f64 {
    let f = |l: f64| {
        st_l / ((l * l).exp() * erf(l))
            - st_s / (nu * (nu * nu * l * l).exp() * erfc(nu * l))
            - l * std::f64::consts::PI.sqrt()
    };
    let (mut lo, mut hi) = (1e-9_f64, 3.0_f64);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > 0.0 {
            lo = mid
        } else {
            hi = mid
        }
    }
    0.5 * (lo + hi)
}

/// The water preset's numbers the analytic solutions use.
struct Water {
    c_s: f64,
    c_l: f64,
    k_s: f64,
    k_l: f64,
    latent: f64,
    rho: f64,
}

impl Water {
    fn new() -> Self {
        let m = floe_core::Material::water();
        let t = &m.heat.state;
        Self {
            c_s: t.specific_heat_solid,
            c_l: t.specific_heat_liquid,
            k_s: m.heat.conductivity_solid,
            k_l: m.heat.conductivity_liquid,
            latent: t.latent_heat,
            rho: m.fluid.density as f64,
        }
    }
}

/// The front (m from the wall) of a 1-D difference model of the scheme
/// the particles use in a slab: layers of spacing d at (k + ½) d, the wall a
/// Dirichlet node at −d/2 conducting with the layer's own k, the harmonic
/// mean of k between layers, each layer's k that of its phase (solid until
/// it holds the whole latent heat), the enthalpy model of the engine, an
/// insulated far end `n` layers out. Explicit, at the stable time step.
fn one_dimensional_front(st_l: f64, ice_at: f64, real_ice: bool, n: usize, t_end: f64) -> f64 {
    let water = Water::new();
    let (c_l, k_l, latent, rho, s) = (water.c_l, water.k_l, water.latent, water.rho, 1000.0);
    let (c_s, k_s) = if real_ice {
        (water.c_s, water.k_s)
    } else {
        (c_l, k_l)
    };
    let m = floe_core::ThermalMaterial {
        specific_heat_solid: c_s,
        specific_heat_liquid: c_l,
        solidus: 0.0,
        liquidus: 0.0,
        latent_heat: latent,
    };
    let wall = st_l * latent / c_l;
    let mut h = vec![m.enthalpy(ice_at, Phase::Solid); n];
    let mut phase = vec![Phase::Solid; n];
    let stable = 0.1 * rho * c_s.min(c_l) * D * D / (s * k_s.max(k_l));
    let steps = (t_end / stable).ceil() as usize;
    let dt = t_end / steps as f64;
    let mut power = vec![0.0; n];
    for _ in 0..steps {
        let t: Vec<f64> = h.iter().map(|&h| m.temperature(h)).collect();
        let k: Vec<f64> = phase
            .iter()
            .map(|&p| if p == Phase::Solid { k_s } else { k_l })
            .collect();
        power.fill(0.0);
        power[0] = s * k[0] * (wall - t[0]) / D;
        for i in 0..n - 1 {
            let f = s * 2.0 * k[i] * k[i + 1] / (k[i] + k[i + 1]) * (t[i + 1] - t[i]) / D;
            power[i] += f;
            power[i + 1] -= f;
        }
        for i in 0..n {
            h[i] += dt * power[i] / (rho * D);
            phase[i] = m.next_phase(h[i], phase[i], false).0;
        }
    }
    let f: Vec<f64> = h.iter().map(|&h| m.latent_fraction(h)).collect();
    let k = f
        .iter()
        .position(|&v| v < 0.5)
        .expect("the front left the model");
    (k as f64 - 0.5) * D + (f[k - 1] - 0.5) / (f[k - 1] - f[k]) * D + 0.5 * D
}

/// Neumann's two-phase root against that 1-D model, 200 layers long, at a
/// front 25 spacings in: with the liquid's c and k for the ice (ν = 1) the
/// model lands within 1% of it (measured −0.3% and −0.5%); with water's
/// real ice (ν = 0.37) +1.7% at T₀ = −40 °C and +1.8% at 0 °C, the band
/// effect of the two-phase test. The root with `St_s ν` in place of
/// `St_s/ν` misses the real-ice model by 14% at T₀ = −40 °C.
#[test]
fn neumanns_root_matches_a_one_dimensional_enthalpy_model() {
    // Diffusivities s k / (ρ c) at the time scale s = 1000 of the model.
    let w = Water::new();
    let alpha_l = 1000.0 * w.k_l / (w.rho * w.c_l);
    let front = |st_l: f64, ice_at: f64, real_ice: bool, lambda: f64| {
        let exact = 25.0 * D;
        let t = (exact / (2.0 * lambda)).powi(2) / alpha_l;
        one_dimensional_front(st_l, ice_at, real_ice, 200, t) / exact - 1.0
    };
    let nu_ice = (alpha_l / (1000.0 * w.k_s / (w.rho * w.c_s))).sqrt();
    let mut rows = Vec::new();
    for (st_l, ice_at, real_ice) in [
        (0.5, -20.0, false),
        (2.0, -40.0, false),
        (2.0, 0.0, true),
        (2.0, -40.0, true),
    ] {
        let (c_s, nu) = if real_ice {
            (w.c_s, nu_ice)
        } else {
            (w.c_l, 1.0)
        };
        let st_s = c_s * -ice_at / w.latent;
        let rel = front(st_l, ice_at, real_ice, neumann_lambda(st_l, st_s, nu));
        eprintln!(
            "1-D model, St_l = {st_l}, ice at {ice_at} °C, ν = {nu:.2}: front {:+.2}% from Neumann's",
            rel * 100.0
        );
        rows.push((real_ice, rel));
    }
    // St_s ν instead of St_s/ν: the same λ with ν² St_s for St_s.
    let (st_s, nu) = (w.c_s * 40.0 / w.latent, nu_ice);
    let wrong = front(2.0, -40.0, true, neumann_lambda(2.0, st_s * nu * nu, nu));
    eprintln!(
        "1-D model against the root with St_s ν: {:+.1}%",
        wrong * 100.0
    );
    for (real_ice, rel) in rows {
        let bound = if real_ice { 0.03 } else { 0.01 };
        assert!(rel.abs() < bound, "1-D model {:+.2}% off", rel * 100.0);
    }
    assert!(wrong.abs() > 0.10, "St_s ν fits as well: {wrong}");
}

/// Run one melting case; returns (front in spacings, Neumann's, relative
/// error) at each of `case.fronts`, and the steps taken.
///
/// The slab is 10 spacings longer than the farthest front checked; its last
/// layer is held at Neumann's solid temperature (the semi-infinite ice's,
/// T_m in the one-phase cases) by resetting its enthalpy after every step.
/// Without that the ice's thermal layer, `√(α_s t)` = 45–160 spacings at a
/// front 25 spacings in for real ice, would need a slab 100–400 long (a
/// 1-D difference model of the same scheme: the front moves by 0.03% between
/// this and a 200-long insulated slab). Time steps are the stable step,
/// equal sub-steps to each check, as in `Simulation::advance`.
///
/// The front is where the layers' mean latent fraction crosses ½,
/// interpolated between layer centres, measured from the wall at `x = −d/2`
/// (see [`conduction_from_a_held_wall_follows_the_erf_solution`]).
fn melt(case: Melt) -> (Vec<(f64, f64, f64)>, u64) {
    let material = if case.real_ice { "" } else { ICE_AS_WATER };
    let w = Water::new();
    let wall_temperature = case.st * w.latent / w.c_l;
    let length = case.fronts.iter().cloned().fold(0.0, f64::max).ceil() as usize + 10;
    let text = slab(case.across, length, wall_temperature, 0.0, material);
    with_threads(2, || {
        let mut sim = simulation(&text);
        let heat = &sim.params().materials[0].heat;
        let m = heat.state.clone();
        let s = sim.params().thermal_time_scale;
        let rho = sim.params().materials[0].fluid.density as f64;
        // Water's numbers, pinned: the analytic solutions take them from the preset.
        assert_eq!((m.solidus, m.latent_heat), (0.0, 334_000.0));
        assert_eq!(m.specific_heat_liquid, 4186.0);
        let alpha_l = s * heat.conductivity_liquid / (rho * m.specific_heat_liquid);
        let alpha_s = s * heat.conductivity_solid / (rho * m.specific_heat_solid);
        let nu = (alpha_l / alpha_s).sqrt();
        let st_s = m.specific_heat_solid * (m.solidus - case.ice_at) / m.latent_heat;
        let lambda = neumann_lambda(case.st, st_s, nu);
        let wall = -0.5 * D;
        // Neumann's solid temperature at x (m) and t (s).
        let ice = |x: f64, t: f64| {
            let z = (x - wall) / (2.0 * (alpha_s * t).sqrt());
            case.ice_at + (m.solidus - case.ice_at) * erfc(z) / erfc(nu * lambda)
        };
        let far: Vec<usize> = (0..sim.particles().len())
            .filter(|&i| sim.particles().x[i].x as f64 > (length as f64 - 1.0) * D)
            .collect();
        let set = |p: &mut floe_core::Particles, i: usize, t: f64| {
            p.phase[i] = Phase::Solid;
            p.enthalpy[i] = m.enthalpy(t, Phase::Solid);
            p.temperature[i] = m.temperature(p.enthalpy[i]);
            p.latent_fraction[i] = m.latent_fraction(p.enthalpy[i]);
        };
        for i in 0..sim.particles().len() {
            set(floe_core::bench::particles_mut(&mut sim), i, case.ice_at);
        }
        let stable =
            floe_core::bench::heat_stable_dt(sim.params(), floe_core::bench::heat_kernel(&sim));
        let mut out = Vec::new();
        for &spacings in case.fronts {
            let exact = spacings * D;
            let t_end = (exact / (2.0 * lambda)).powi(2) / alpha_l;
            let n = ((t_end - sim.time()) / stable).ceil().max(1.0) as usize;
            let dt = ((t_end - sim.time()) / n as f64) as f32;
            for _ in 0..n {
                floe_core::bench::step(&mut sim, dt);
                let t = sim.time();
                for &i in &far {
                    let x = sim.particles().x[i].x as f64;
                    set(floe_core::bench::particles_mut(&mut sim), i, ice(x, t));
                }
            }
            let f = layer_means(&sim, |i| sim.particles().latent_fraction[i]);
            let k = f
                .iter()
                .position(|&v| v < 0.5)
                .expect("the front left the slab");
            assert!(k > 0, "nothing melted");
            let x = |k: usize| (k as f64 + 0.5) * D;
            let front = x(k - 1) + (f[k - 1] - 0.5) / (f[k - 1] - f[k]) * D - wall;
            out.push((front / D, spacings, front / exact - 1.0));
        }
        (out, sim.steps())
    })
}

/// Run the cases, print each front, and check every one within 3%.
fn check(cases: &[Melt]) {
    let mut failures = Vec::new();
    for &case in cases {
        let start = std::time::Instant::now();
        let (fronts, steps) = melt(case);
        for (measured, exact, rel) in fronts {
            eprintln!(
                "Stefan St_l = {}, ice at {} °C ({}), {}×{}: front {measured:.2} d, Neumann {exact} d ({:+.2}%) [{steps} steps, {:.1} s]",
                case.st,
                case.ice_at,
                if case.real_ice { "real ice" } else { "ice as water" },
                case.across,
                case.across,
                rel * 100.0,
                start.elapsed().as_secs_f64()
            );
            if rel.abs() > 0.03 {
                failures.push(format!("{case:?}: front {measured:.2} d vs {exact} d"));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// One-phase: the ice at its melting point (its c and k do not enter
/// Neumann's solution; they are the liquid's, which keeps water's time step).
fn one(st: f64, across: usize, fronts: &'static [f64]) -> Melt {
    Melt {
        st,
        ice_at: 0.0,
        real_ice: false,
        across,
        fronts,
    }
}

/// Two-phase: water's real ice (ν = √(α_l/α_s) = 0.37), subcooled.
fn two(st: f64, ice_at: f64, across: usize, fronts: &'static [f64]) -> Melt {
    Melt {
        st,
        ice_at,
        real_ice: true,
        across,
        fronts,
    }
}

/// One-phase Stefan problem over St_l = 0.1 … 2 (the wall at 8 … 160 °C),
/// on a 4 × 4 slab (every particle next to a side): fronts within 3% of
/// Neumann's once 20 spacings in.
#[test]
fn a_slab_melts_from_a_hot_wall_as_the_stefan_problem_says() {
    check(&[
        one(0.1, 4, &[20.0, 22.0]),
        one(0.5, 4, &[20.0, 25.0]),
        one(1.0, 4, &[20.0, 25.0]),
        one(2.0, 4, &[20.0, 25.0]),
    ]);
}

/// The one-phase front at a second resolution and a wider slab. The problem
/// has no length scale, so the same slab checked at twice the distance in
/// spacings is the same physical front at half the spacing (40 and 50
/// spacings); and 8 × 8, where a quarter of the particles are not next to a
/// side.
#[test]
fn the_stefan_front_holds_at_a_finer_resolution_and_a_wider_slab() {
    check(&[one(2.0, 4, &[40.0, 50.0]), one(2.0, 8, &[20.0, 25.0])]);
}

/// Two-phase Stefan problem with water's real ice (c_s = 2100 J/(kg K),
/// k_s = 2.2 W/(m K) against the liquid's 4186 and 0.6; the harmonic mean
/// of the conductivities across the front), subcooled to −20 °C
/// (St_s = 0.126) under a wall at St_l = 2: fronts within 3% once 20
/// spacings in (measured +1.5% at 20, +1.0% at 25). A melting particle
/// conducts as ice until it holds the whole latent heat (its phase flips
/// at the band's end), 3.7× better than the water behind it, which puts
/// the front ahead: +2.2% at 20 spacings and +1.8% at 25 in a 1-D difference
/// model of the same scheme (with or without subcooling), falling as d/s;
/// the slab's 0.985 diffusivity takes 0.7% off. Ice conducts 7.3× faster
/// than water, so the time step is 7.3× shorter than in the one-phase
/// cases; the other Stefan numbers are in
/// [`the_stefan_front_holds_over_the_whole_range`].
#[test]
fn a_subcooled_slab_melts_as_the_two_phase_stefan_problem_says() {
    check(&[two(2.0, -20.0, 4, &[20.0, 25.0])]);
}

/// The whole range: both problems over St_l = 0.1 … 2, on 4 × 4 and 8 × 8,
/// at 20–25 spacings, and at 40–50 (half the spacing) on 4 × 4, for every
/// one-phase case and the two-phase St_l = 2 (measured: one-phase −0.36% …
/// −0.95%, two-phase +0.26% … +1.90%). Ignored: about 3 minutes on 2 threads
/// (the two-phase St_l = 0.1 alone takes 260,000 steps to 25 spacings).
/// Run with `cargo test --release --test main -- --ignored whole_range`.
#[test]
#[ignore]
fn the_stefan_front_holds_over_the_whole_range() {
    let mut cases = Vec::new();
    for st in [0.1, 0.5, 1.0, 2.0] {
        cases.push(one(st, 4, &[20.0, 25.0]));
        cases.push(one(st, 8, &[20.0, 25.0]));
        cases.push(one(st, 4, &[40.0, 50.0]));
    }
    for (st, ice_at) in [(0.1, -2.0), (0.5, -10.0), (1.0, -10.0), (2.0, -20.0)] {
        cases.push(two(st, ice_at, 4, &[20.0, 25.0]));
        cases.push(two(st, ice_at, 8, &[20.0, 25.0]));
    }
    cases.push(two(2.0, -20.0, 4, &[40.0, 50.0]));
    check(&cases);
}

#[test]
fn freezing_emits_one_event_per_particle_that_turned_solid() {
    use floe_core::PhaseChange;
    with_threads(2, || {
        let mut sim = simulation(&cube_in_air(0.1, -30.0, ""));
        let dt = 0.9
            * floe_core::bench::heat_stable_dt(sim.params(), floe_core::bench::heat_kernel(&sim))
                as f32;
        let mut seen = 0;
        for _ in 0..3000 {
            let r = floe_core::bench::step(&mut sim, dt);
            let events = sim.last_phase_changes();
            assert_eq!(events.len() as u32, r.heat.frozen + r.heat.melted);
            assert!(
                events.windows(2).all(|w| w[0].0 < w[1].0),
                "events not in particle order"
            );
            for &(i, change) in events {
                assert_eq!(change, PhaseChange::Freeze);
                assert_eq!(sim.particles().phase[i as usize], Phase::Solid);
                assert_eq!(sim.particles().latent_fraction[i as usize], 0.0);
            }
            seen += events.len();
        }
        let solid = sim
            .particles()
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
