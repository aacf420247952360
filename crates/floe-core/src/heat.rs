//! Stage 3 of the step (docs/design.md §2): heat conduction between particles,
//! the paper's eq. (1) (§2.4), and the phase changes it causes (§2.5).
//!
//! Eq. (1), `dT_i/dt = c_d Σ_j m_j (T_j − T_i)/ρ_j ∇²W(r_ij)`, with the
//! paper's coefficient `c_d` the thermal diffusivity `α = k/(ρ c)`, is used in
//! the pairwise-symmetric energy form
//!
//! `P_ij = s k_ij V_i V_j (T_j − T_i) ∇²W_v(r_ij) · ½ (1/c_i + 1/c_j)`  (W),
//!
//! the power particle `j` sends to particle `i` (`V = m/ρ`): `P_ji = −P_ij`
//! exactly, so conduction moves energy and never makes or loses any. `W_v`
//! is the viscosity kernel of Müller et al. 2003, whose Laplacian
//! `45 (h − r)/(π h⁶)` is positive on the whole support;
//! `k_ij = 2 k_i k_j/(k_i + k_j)` (the harmonic mean, right for heat crossing
//! an ice/water interface); `s` is the thermal time scale of the scene. The
//! continuum second moment of `∇²W_v` gives exactly `∇²T`; on the particle
//! lattice it is 1.2% short, and [`HeatKernel`] divides that out (computed
//! once for kernel and spacing).
//!
//! **Surfaces.** Near a surface a particle lacks neighbours and conducts too
//! little along it (a slab 4 particles wide, unnormalised, 25% too little).
//! For a temperature that varies along a unit direction `e`, particle i's
//! sum is `e·M_i·e` times the true Laplacian, with the second-moment tensor
//! `M_i = ½ Σ_j V_j r_ij r_ijᵀ ∇²W_v(r_ij)` over the neighbours that conduct
//! (liquid, solid, and the boundary particles of held walls): the identity
//! inside the lattice. `c_i` is its largest eigenvalue
//! ([`largest_eigenvalue`], closed form), the direction along the surface,
//! where the missing neighbours cost least: in a flat face
//! `M = diag(0.746, 0.746, 0.5)`, at an edge 0.553 along it. Conduction along
//! a surface so comes out right, and across it, where there is nothing to
//! conduct to, a little low. Each pair takes the mean of its particles'
//! `1/c` (each side normalised by its own), which is symmetric in i and j,
//! so `P_ji = −P_ij` bit for bit and energy stays exact; `c_i ≥ 0.25` (a
//! particle with a few neighbours: a lone lattice chain has 0.23), so no
//! pair conducts more than 4× its raw rate. Measured along slabs 4 × 4 and
//! 8 × 8 particles across, from a held wall (the erf solution;
//! `tests/suite/heat.rs`): effective diffusivity 0.985–0.988 and
//! 0.994–0.995, Stefan fronts −0.9% and −0.4%. The earlier normalisation by
//! the mean of the three directions, `tr M/3 = (1/6) Σ_j V_j r_ij² ∇²W_v`,
//! over-boosted conduction along a surface (0.746/0.664 = 1.12× along a face,
//! 1.28× along an edge): 1.105 and 1.055 in those slabs, fronts +4.7% and
//! +2.5%. Stability: the Gershgorin row sums of the normalised pairs stay
//! ≤ 4.6/d² on lattice blocks from 1 × 1 × 10 to 6³ (3.4/d² inside), below
//! the 10/d² the time step's bound ([`crate::timestep::heat_dt`]) allows.
//!
//! **Air** (§2.4): Newton's law `Q_i = s h (T_air − T_i) A_i` with the
//! exposed area estimated from the neighbour count, `A_i = a (N_max − N_i)`,
//! never negative. `N_max` is the neighbour count of a particle deep inside
//! the lattice (26 for `h = 2d`) and `a = d²/9` is calibrated so that a
//! particle in a flat face, which misses the 9 lattice points beyond it,
//! exposes exactly its `d²`. Edge and corner particles get 1.67 d² and 2.1 d²
//! (true: 2 d² and 3 d²), so a 10³ cube's area comes out 6.5% low.
//! Boundary particles count in `N_i`: touching a wall is not touching air.
//! **Walls and obstacles** held at a temperature `T_b` (a hot plate) conduct
//! like a layer of particles at `T_b`: `P_ib = s k_i V_i V_b (T_b − T_i)
//! ∇²W_v(r_ib)/c_i` over the boundary particles of held bodies, with `i`'s
//! own conductivity and normalisation; the others are insulated. (A
//! container face's layer runs one support past the box's edges, so a
//! particle at the edge of a held face also conducts with wall particles
//! beyond the neighbouring, insulated face: 9 wall neighbours where a
//! particle of the next layer has 6 of its own. Such particles run ahead of
//! the rest, by 2.4% of the temperature step at `√(α t)` = 4 spacings,
//! fading as `d/√(α t)`.)
//!
//! A scene in one thermal state (every particle of one material at one
//! enthalpy and phase, the air and held bodies at that temperature) has
//! nothing to conduct, and the stage returns at once (`isothermal`).
//!
//! The heat gained from the air and from held walls is booked
//! (`HeatReport::air_energy_j`, `wall_energy_j`) so that `E(t) − E(0)` equals
//! their sum to round-off.
//!
//! Each particle's enthalpy then moves by `Δt (Σ_j P_ij + Q_i) / m_i` (f64); its
//! temperature and latent fraction follow ([`crate::enthalpy`]), and its
//! phase flips at the ends of the latent band. Until the solid exists the
//! flip is all a phase change does.
//!
//! Stability: explicit diffusion needs `Δt ≤ 0.1 ρ c d² / (s k)`, and the air
//! term `Δt ≤ m c / (2 s h A_max)`; the time step is bounded by both
//! ([`crate::timestep`]) rather than sub-stepped, and the scene layer refuses
//! scenes whose bound would need more than `max_steps_per_frame` steps.
//!
//! Reads ([`View`], [`Surroundings`]): positions, masses, densities,
//! materials, phases, neighbour lists and counts, the boundary. Writes:
//! enthalpy, temperature, latent fraction, phase, and the step's events
//! ([`HeatScratch::events`]).

use crate::boundary::Boundary;
use crate::density::EXPOSURE_RADIUS;
use crate::enthalpy::PhaseChange;
use crate::neighbors::Neighbours;
use crate::par::*;
use crate::params::{Params, PhaseBlend};
use crate::particles::{Particles, Phase};
use crate::reduce;
use std::f64::consts::PI;

/// The Laplacian of the viscosity kernel, normalised on the particle
/// lattice, and the lattice's calibration of the exposed surface.
#[derive(Clone, Copy, Debug)]
pub struct HeatKernel {
    h: f64,
    /// `45/(π h⁶)` divided by the lattice's second moment.
    scale: f64,
    /// Neighbours of a particle deep inside the lattice (26 for h = 2d).
    pub full_neighbours: usize,
    /// Area (m²) each missing neighbour stands for: a particle in a flat
    /// face misses the lattice points beyond it and has area d².
    pub area_per_missing: f64,
}

impl HeatKernel {
    /// For support `h` and particle spacing `d` (m).
    pub fn new(h: f32, d: f32) -> Self {
        let (h, d) = (h as f64, d as f64);
        let raw = 45.0 / (PI * h.powi(6));
        // (1/6) Σ_j d³ r_j² ∇²W(r_j) over the simple cubic lattice: 1 in the
        // continuum limit.
        let n = (h / d).ceil() as i64;
        let mut moment = 0.0;
        for i in -n..=n {
            for j in -n..=n {
                for k in -n..=n {
                    let r = d * ((i * i + j * j + k * k) as f64).sqrt();
                    if r > 0.0 && r < h {
                        moment += d * d * d * r * r * raw * (h - r);
                    }
                }
            }
        }
        // Neighbours of an interior lattice particle, and how many of them a
        // particle in a flat face (z = 0, liquid at z ≤ 0) lacks.
        let (mut full, mut beyond) = (0usize, 0usize);
        for i in -n..=n {
            for j in -n..=n {
                for k in -n..=n {
                    let r = d * ((i * i + j * j + k * k) as f64).sqrt();
                    if r > 0.0 && r < EXPOSURE_RADIUS as f64 * h {
                        full += 1;
                        beyond += (k > 0) as usize;
                    }
                }
            }
        }
        Self {
            h,
            scale: raw / (moment / 6.0),
            full_neighbours: full,
            area_per_missing: d * d / beyond as f64,
        }
    }

    /// The area (m²) a particle with `neighbours` neighbours (liquid, solid
    /// and boundary) exposes to the air; never negative.
    #[inline]
    pub fn exposed_area(&self, neighbours: usize) -> f64 {
        self.full_neighbours.saturating_sub(neighbours) as f64 * self.area_per_missing
    }

    /// `∇²W(r)` (1/m⁵), zero outside the support.
    #[inline]
    pub fn laplacian(&self, r: f32) -> f64 {
        let r = r as f64;
        if r < self.h {
            self.scale * (self.h - r)
        } else {
            0.0
        }
    }
}

/// The smallest normalisation a particle gets (a particle with a few
/// neighbours: one lattice neighbour on either side gives 0.23), so that no
/// pair conducts more than 4× its raw rate.
const MIN_MOMENT: f64 = 0.25;

/// The largest eigenvalue of the symmetric 3 × 3 matrix `[xx, yy, zz, xy,
/// xz, yz]`, in closed form (the trigonometric solution of its
/// characteristic cubic, Smith 1961): with `q = tr M / 3` and
/// `p² = tr((M − qI)²)/6`, the eigenvalues are `q + 2p cos(φ + 2πk/3)`,
/// `k = 0, 1, 2`, where `cos 3φ = det((M − qI)/p)/2` and `φ ∈ [0, π/3]`; the
/// largest is `k = 0`.
#[inline]
pub fn largest_eigenvalue(m: [f64; 6]) -> f64 {
    let [xx, yy, zz, xy, xz, yz] = m;
    let q = (xx + yy + zz) / 3.0;
    let (a, b, c) = (xx - q, yy - q, zz - q);
    let off = xy * xy + xz * xz + yz * yz;
    let p2 = (a * a + b * b + c * c + 2.0 * off) / 6.0;
    // Isotropic to round-off (a particle inside a resting lattice).
    if p2 <= 1e-24 * q * q {
        return q;
    }
    let p = p2.sqrt();
    let det = a * (b * c - yz * yz) - xy * (xy * c - yz * xz) + xz * (xy * yz - b * xz);
    let r = (det / (2.0 * p2 * p)).clamp(-1.0, 1.0);
    q + 2.0 * p * (r.acos() / 3.0).cos()
}

/// Phase changes and energy books of one heat step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HeatReport {
    pub melted: u32,
    pub frozen: u32,
    /// Heat the particles gained from the air in this step (J; < 0: lost).
    pub air_energy_j: f64,
    /// Heat they gained from held-temperature walls and obstacles (J).
    pub wall_energy_j: f64,
}

/// Per-particle powers (W) of the heat stage, reused across steps.
#[derive(Clone, Debug, Default)]
pub struct HeatScratch {
    /// Total.
    pub power: Vec<f64>,
    /// From the air.
    pub air: Vec<f64>,
    /// From held-temperature walls and obstacles.
    pub wall: Vec<f64>,
    /// Per particle volume `m/ρ` (m³).
    pub volume: Vec<f64>,
    /// Per particle `1/c_i`, `c_i` the largest eigenvalue of the
    /// Laplacian's second-moment tensor: the conduction pair's normalisation.
    pub norm: Vec<f64>,
    /// The phase change of each particle in the last step, if any.
    pub changed: Vec<Option<PhaseChange>>,
    /// The last step's phase changes as (particle index, change), in index
    /// order: the melt and freeze events the topology stage will consume.
    pub events: Vec<(u32, PhaseChange)>,
    /// Partial sums of the energy books.
    partials: Vec<f64>,
}

/// What the stage reads of the particles, and the thermal state it writes.
pub struct View<'a> {
    pub x: &'a [glam::Vec3],
    pub mass: &'a [f32],
    pub density: &'a [f32],
    pub material: &'a [u16],
    pub enthalpy: &'a mut [f64],
    pub temperature: &'a mut [f64],
    pub latent_fraction: &'a mut [f64],
    pub phase: &'a mut [Phase],
}

impl<'a> View<'a> {
    /// The stage's view of `p`.
    pub fn of(p: &'a mut Particles) -> Self {
        Self {
            x: &p.x,
            mass: &p.mass,
            density: &p.density,
            material: &p.material,
            enthalpy: &mut p.enthalpy,
            temperature: &mut p.temperature,
            latent_fraction: &mut p.latent_fraction,
            phase: &mut p.phase,
        }
    }

    fn len(&self) -> usize {
        self.x.len()
    }
}

/// What the stage reads around the particles: the boundary, the step's
/// neighbour lists, and each particle's neighbour count (from the density
/// stage) for its exposed area.
#[derive(Clone, Copy)]
pub struct Surroundings<'a> {
    pub boundary: &'a Boundary,
    pub lists: Neighbours<'a>,
    pub neighbour_count: &'a [u32],
}

/// Conduct heat for `dt` (s), exchange it with the air, and apply the
/// phase changes. `moved`: positions, densities or neighbour lists changed
/// since the last call (always true with motion); when false, the
/// volumes and normalisations of the last call are reused.
pub fn conduct(
    p: View,
    params: &Params,
    kernel: &HeatKernel,
    around: Surroundings,
    moved: bool,
    dt: f32,
    scratch: &mut HeatScratch,
) -> HeatReport {
    if isothermal(&p, params) {
        scratch.events.clear();
        return HeatReport::default();
    }
    let held = params.body_temperature.iter().any(|t| t.is_some());
    // Volumes once per particle, not once per pair, and the per-particle
    // normalisation: 1 over the largest eigenvalue of the Laplacian's
    // second-moment tensor over the neighbours that conduct (1 inside the
    // lattice; near a surface, the direction along it). Both depend on
    // positions and densities only: a thermal-only scene computes them once.
    if moved || scratch.norm.len() != p.len() {
        volumes_and_norms(&p, params, kernel, around, held, scratch);
    }
    powers(&p, params, kernel, around, held, scratch);
    let HeatScratch {
        air,
        wall,
        partials,
        ..
    } = scratch;
    let air_energy_j = dt as f64 * reduce::sum(p.len(), partials, |i| air[i]);
    let wall_energy_j = if held {
        dt as f64 * reduce::sum(p.len(), partials, |i| wall[i])
    } else {
        0.0
    };
    let (melted, frozen) = change_phases(p, params, dt as f64, scratch);
    HeatReport {
        melted,
        frozen,
        air_energy_j,
        wall_energy_j,
    }
}

/// Each particle's volume `m/ρ`, and its conduction normalisation.
fn volumes_and_norms(
    p: &View,
    params: &Params,
    kernel: &HeatKernel,
    around: Surroundings,
    held: bool,
    scratch: &mut HeatScratch,
) {
    let Surroundings {
        boundary,
        lists: Neighbours {
            fluid,
            boundary: near_boundary,
        },
        ..
    } = around;
    let HeatScratch { volume, norm, .. } = scratch;
    volume.resize(p.len(), 0.0);
    volume
        .par_iter_mut()
        .enumerate()
        .with_min_len(1024)
        .for_each(|(i, v)| *v = p.mass[i] as f64 / p.density[i] as f64);
    norm.resize(p.len(), 0.0);
    let volume = &*volume;
    let pr = &p;
    norm.par_iter_mut()
        .enumerate()
        .with_min_len(256)
        .for_each(|(i, c)| {
            let xi = pr.x[i];
            // Σ V_j r_a r_b ∇²W as xx, yy, zz, xy, xz, yz.
            let mut m = [0.0; 6];
            let mut add = |r: glam::Vec3, v: f64| {
                let w = v * kernel.laplacian(r.length());
                let (x, y, z) = (r.x as f64, r.y as f64, r.z as f64);
                let (wx, wy) = (w * x, w * y);
                m[0] += wx * x;
                m[1] += wy * y;
                m[2] += w * z * z;
                m[3] += wx * y;
                m[4] += wx * z;
                m[5] += wy * z;
            };
            for &j in fluid.of(i) {
                let j = j as usize;
                add(xi - pr.x[j], volume[j]);
            }
            if held {
                for &b in near_boundary.of(i) {
                    let b = b as usize;
                    if params.body_temperature[boundary.body[b] as usize].is_some() {
                        add(xi - boundary.x[b], boundary.thermal_volume[b] as f64);
                    }
                }
            }
            *c = 1.0 / (0.5 * largest_eigenvalue(m)).max(MIN_MOMENT);
        });
}

/// Each particle's heat power (W): conduction from its neighbours, from
/// the air, and from held-temperature walls and obstacles.
fn powers(
    p: &View,
    params: &Params,
    kernel: &HeatKernel,
    around: Surroundings,
    held: bool,
    scratch: &mut HeatScratch,
) {
    let Surroundings {
        boundary,
        lists: Neighbours {
            fluid,
            boundary: near_boundary,
        },
        neighbour_count,
    } = around;
    let HeatScratch {
        power,
        air,
        wall,
        volume,
        norm,
        ..
    } = scratch;
    let conductivity = |i: usize, p: &View| {
        let m = &params.materials[p.material[i] as usize].heat;
        match p.phase[i] {
            Phase::Solid => m.conductivity_solid,
            Phase::Liquid => m.conductivity_liquid,
        }
    };
    let s = params.thermal_time_scale;
    power.resize(p.len(), 0.0);
    air.resize(p.len(), 0.0);
    wall.resize(p.len(), 0.0);
    let air_coefficient = s * params.air_heat_transfer;
    let (volume, norm) = (&*volume, &*norm);
    let pr = &p;
    power
        .par_iter_mut()
        .zip(air.par_iter_mut().zip(wall.par_iter_mut()))
        .enumerate()
        .with_min_len(256)
        .for_each(|(i, (out, (air, wall)))| {
            let (xi, ti) = (pr.x[i], pr.temperature[i]);
            let ki = conductivity(i, pr);
            let vi = volume[i];
            let mut sum = 0.0;
            for &j in fluid.of(i) {
                let j = j as usize;
                let kj = conductivity(j, pr);
                // (Same material and phase: the mean is k itself.)
                let kij = if ki == kj {
                    ki
                } else if ki + kj > 0.0 {
                    2.0 * ki * kj / (ki + kj)
                } else {
                    0.0
                };
                let vj = volume[j];
                // Written symmetrically in i and j, so that P_ji = −P_ij bit for bit.
                let nij = 0.5 * (norm[i] + norm[j]);
                sum += kij
                    * nij
                    * (vi * vj)
                    * (pr.temperature[j] - ti)
                    * kernel.laplacian((xi - pr.x[j]).length());
            }
            // Newton's law over the area the neighbour count says is
            // exposed (boundary particles count: a wall is not air).
            let n = neighbour_count[i] as usize;
            *air = air_coefficient * kernel.exposed_area(n) * (params.air_temperature - ti);
            // Walls and obstacles held at a temperature conduct like a
            // layer of particles at that temperature, with i's conductivity.
            let mut from_walls = 0.0;
            if held {
                for &b in near_boundary.of(i) {
                    let b = b as usize;
                    if let Some(tb) = params.body_temperature[boundary.body[b] as usize] {
                        let vb = boundary.thermal_volume[b] as f64;
                        from_walls += ki
                            * norm[i]
                            * (vi * vb)
                            * (tb - ti)
                            * kernel.laplacian((xi - boundary.x[b]).length());
                    }
                }
            }
            *wall = s * from_walls;
            *out = s * sum + *air + *wall;
        });
}

/// The powers applied for `dt` (s) to the enthalpies, the thermal state
/// that follows, and the phase changes as the topology stage's events.
/// Returns how many particles melted and froze.
fn change_phases(p: View, params: &Params, dt: f64, scratch: &mut HeatScratch) -> (u32, u32) {
    let HeatScratch {
        power,
        changed,
        events,
        ..
    } = scratch;
    let View {
        enthalpy,
        temperature,
        latent_fraction,
        phase,
        mass,
        material,
        ..
    } = p;
    changed.resize(enthalpy.len(), None);
    enthalpy
        .par_iter_mut()
        .zip(temperature.par_iter_mut())
        .zip(latent_fraction.par_iter_mut())
        .zip(phase.par_iter_mut().zip(changed.par_iter_mut()))
        .enumerate()
        .for_each(|(i, (((h, t), f), (ph, change)))| {
            let m = &params.materials[material[i] as usize].heat.state;
            *h += dt * power[i] / mass[i] as f64;
            *t = m.temperature(*h);
            *f = m.latent_fraction(*h);
            let continuous =
                params.materials[material[i] as usize].solid.blend == PhaseBlend::Continuous;
            let (next, c) = m.next_phase(*h, *ph, continuous);
            *ph = next;
            *change = c;
        });
    // The events, in particle order, for the topology stage.
    events.clear();
    events.extend(
        changed
            .iter()
            .enumerate()
            .filter_map(|(i, c)| c.map(|c| (i as u32, c))),
    );
    let melted = events.iter().filter(|e| e.1 == PhaseChange::Melt).count() as u32;
    (melted, events.len() as u32 - melted)
}

/// Every particle of one material in one thermal state (the same enthalpy,
/// phase, temperature and latent fraction: written by this stage, or set
/// consistently by the caller), with no phase change due, and the air (when
/// it exchanges heat) and every held body at that temperature: nothing
/// flows and nothing changes, and the stage has nothing to do. One pass over
/// the particles instead of the stage's three over the pairs: the default
/// dam break spent 12% of its step here. (A particle whose enthalpy was set
/// alone, as a test melts part of a bar, is not in that state.)
fn isothermal(p: &View, params: &Params) -> bool {
    let Some(&h0) = p.enthalpy.first() else {
        return true;
    };
    let (m0, ph0) = (p.material[0], p.phase[0]);
    let material = &params.materials[m0 as usize];
    let state = &material.heat.state;
    let (t0, f0) = (state.temperature(h0), state.latent_fraction(h0));
    let continuous = material.solid.blend == PhaseBlend::Continuous;
    if state.next_phase(h0, ph0, continuous) != (ph0, None) {
        return false;
    }
    let air =
        params.thermal_time_scale * params.air_heat_transfer == 0.0 || params.air_temperature == t0;
    let bodies = params
        .body_temperature
        .iter()
        .all(|t| t.is_none_or(|t| t == t0));
    air && bodies
        && (0..p.len()).into_par_iter().with_min_len(4096).all(|i| {
            p.material[i] == m0
                && p.enthalpy[i] == h0
                && p.phase[i] == ph0
                && p.temperature[i] == t0
                && p.latent_fraction[i] == f0
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lattice_laplacian_is_normalised() {
        // Σ_j d³ (T_j − T_i) ∇²W for T = x² (∇²T = 2) on the lattice.
        let d = 0.01_f32;
        let k = HeatKernel::new(2.0 * d, d);
        let mut sum = 0.0;
        for i in -3i32..=3 {
            for j in -3i32..=3 {
                for l in -3i32..=3 {
                    let x = (i as f64) * d as f64;
                    let r = d * ((i * i + j * j + l * l) as f32).sqrt();
                    sum += (d as f64).powi(3) * x * x * k.laplacian(r);
                }
            }
        }
        assert!((sum - 2.0).abs() < 1e-6, "∇²(x²) = {sum}");
        assert!(k.laplacian(0.019) > 0.0 && k.laplacian(0.02) == 0.0);
        // 26 neighbours inside, 9 of them beyond a flat face: a face particle
        // exposes exactly d².
        assert_eq!(k.full_neighbours, 26);
        assert!((k.exposed_area(26 - 9) / (d as f64 * d as f64) - 1.0).abs() < 1e-9);
        assert_eq!(k.exposed_area(40), 0.0);
    }

    #[test]
    fn the_largest_eigenvalue_is_found_in_closed_form() {
        use glam::{DMat3, DVec3, EulerRot};
        let rot = DMat3::from_euler(EulerRot::XYZ, 0.3, -1.1, 2.0);
        for (ev, largest) in [
            ([1.0, 1.0, 1.0], 1.0),
            ([3.0, 2.0, 1.0], 3.0),
            ([0.746, 0.746, 0.5], 0.746),
            ([0.5, 0.5, 0.746], 0.746),
            ([2.0, -1.0, 0.5], 2.0),
            ([1e-3, 0.0, 0.0], 1e-3),
            ([0.0, 0.0, 0.0], 0.0),
        ] {
            for r in [DMat3::IDENTITY, rot] {
                let m = r * DMat3::from_diagonal(DVec3::from(ev)) * r.transpose();
                let got = largest_eigenvalue([
                    m.x_axis.x, m.y_axis.y, m.z_axis.z, m.y_axis.x, m.z_axis.x, m.z_axis.y,
                ]);
                // A double largest root costs accuracy (acos near −1): ~2·10⁻⁹.
                assert!((got - largest).abs() < 1e-8, "{ev:?}: {got}");
            }
        }
    }

    /// The second-moment tensor `½ Σ_j d³ r_a r_b ∇²W` of a lattice particle
    /// that has only the neighbours `keep` allows.
    fn lattice_moment(keep: impl Fn(i32, i32, i32) -> bool) -> [f64; 6] {
        let d = 0.01_f32;
        let k = HeatKernel::new(2.0 * d, d);
        let mut m = [0.0; 6];
        for i in -2i32..=2 {
            for j in -2i32..=2 {
                for l in -2i32..=2 {
                    if !keep(i, j, l) {
                        continue;
                    }
                    let r = d * ((i * i + j * j + l * l) as f32).sqrt();
                    let w = 0.5 * (d as f64).powi(3) * k.laplacian(r);
                    let (x, y, z) = (
                        i as f64 * d as f64,
                        j as f64 * d as f64,
                        l as f64 * d as f64,
                    );
                    for (c, v) in m.iter_mut().zip([x * x, y * y, z * z, x * y, x * z, y * z]) {
                        *c += w * v;
                    }
                }
            }
        }
        m
    }

    #[test]
    fn the_normalisation_is_the_conduction_along_a_surface() {
        // Inside the lattice M = I; in a flat face (neighbours at z ≤ 0 only)
        // M = diag(0.746, 0.746, 0.5): along the face the particle conducts
        // 0.746 of the full rate, and the largest eigenvalue is that, where
        // the mean of the three (0.664) would boost it 1.12×. At an edge
        // (y, z ≤ 0) the largest is 0.553, along the edge, the mean 0.433.
        let inside = lattice_moment(|_, _, _| true);
        assert!(
            (largest_eigenvalue(inside) - 1.0).abs() < 1e-6,
            "{inside:?}"
        );
        let face = lattice_moment(|_, _, z| z <= 0);
        let (along, mean) = (face[0], (face[0] + face[1] + face[2]) / 3.0);
        assert!((along - 0.746).abs() < 5e-4 && (face[2] - 0.5).abs() < 5e-4);
        assert!((largest_eigenvalue(face) - along).abs() < 1e-8);
        assert!((mean - 0.664).abs() < 5e-4, "{mean}");
        let edge = lattice_moment(|_, y, z| y <= 0 && z <= 0);
        assert!((largest_eigenvalue(edge) - edge[0]).abs() < 1e-8);
        assert!((edge[0] - 0.553).abs() < 5e-4, "{}", edge[0]);
    }
}
