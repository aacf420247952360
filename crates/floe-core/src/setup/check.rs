//! [`Setup::check`]: every rule a setup must keep for the engine to build
//! and step it without a panic, a hang, a division by zero or an
//! allocation beyond what a machine can address. The rules are the
//! engine's; a scene file's layer maps the [`SetupError`]s to the file's
//! keys and does not repeat them.
//!
//! The rules of what may change while running are
//! [`crate::refusal::check_controlled`]'s, which this check and
//! [`crate::Controls::check`] both call.

use super::{Part, Setup, SetupError};
use crate::boundary::{BodyKind, CONTAINER_BODIES};
use crate::params::{Material, Params, PressureSolver};
use crate::refusal::{
    check_controlled, finite, non_negative, positive, refuse, temperature, Checked,
};
use crate::sampling::Shape;
use glam::Vec3;

/// Longest a liquid block may settle before the run (s).
pub const MAX_SETTLE: f64 = 60.0;

/// Most iterations a pressure solve may be allowed: beyond, one step
/// could take hours.
pub const MAX_ITERATIONS: u32 = 10_000;

/// Most particles in a cluster: beyond, growing one visits most of a
/// solid of millions of particles.
pub const MAX_CLUSTER: u32 = 100_000;

/// Most shape-matching sub-steps in one time step.
pub const MAX_SUBSTEPS: u32 = 1000;

/// Most cells of the neighbour grid (its offsets are 32-bit).
const MAX_CELLS: u64 = u32::MAX as u64 / 2;

/// Most particles (ids and indices are 32-bit).
const MAX_PARTICLES: u64 = u32::MAX as u64 / 2;

impl Setup {
    /// Whether this setup can be built: every parameter, material, block
    /// and obstacle within its rules, those of what a run may change
    /// included (the same [`crate::Controls::check`] keeps). The error
    /// names the part and its field.
    pub fn check(&self) -> Result<(), SetupError> {
        self.check_params()?;
        for (k, m) in self.params.materials.iter().enumerate() {
            check_material(k, m)?;
        }
        self.check_blocks()?;
        self.check_size()
    }

    fn check_params(&self) -> Checked {
        let p = &self.params;
        let param = |field, reason| refuse(Part::Params, field, reason);
        if !positive(p.particle_radius as f64) {
            return param(
                "particle_radius",
                format!("must be a positive length in m, got {}", p.particle_radius),
            );
        }
        if p.materials.is_empty() || p.materials.len() > u16::MAX as usize + 1 {
            return param(
                "materials",
                format!("need 1 to 65536 materials, got {}", p.materials.len()),
            );
        }
        if !(p.xsph >= 0.0 && p.xsph <= 0.5) {
            return param(
                "xsph",
                format!(
                    "is a smoothing factor in [0, 0.5] (0.02 is the default), got {}",
                    p.xsph
                ),
            );
        }
        if !non_negative(p.wall_friction as f64) {
            return param(
                "wall_friction",
                format!(
                    "is a rate in 1/s, zero or positive, got {}",
                    p.wall_friction
                ),
            );
        }
        check_container(p, CONTAINER_BODIES.len() + self.obstacles.len())?;
        // Before the solver's: its speed of sound may come from gravity.
        let obstacles = (0..self.obstacles.len()).map(|k| BodyKind::Obstacle(k as u16));
        let bodies: Vec<BodyKind> = CONTAINER_BODIES.into_iter().chain(obstacles).collect();
        check_controlled(p, &bodies)?;
        check_solver(p)?;
        check_steps(p)
    }

    fn check_blocks(&self) -> Checked {
        let p = &self.params;
        let materials = p.materials.len();
        let (cmin, cmax) = (p.container_min, p.container_max);
        let inside = |part: Part, (lo, hi): (Vec3, Vec3)| {
            let slack = Vec3::splat(1e-4 * p.spacing());
            if finite(lo)
                && finite(hi)
                && lo.cmpge(cmin - slack).all()
                && hi.cmple(cmax + slack).all()
            {
                Ok(())
            } else {
                refuse(
                    part,
                    "shape",
                    format!("the block ({lo}..{hi}) extends outside the container {cmin}..{cmax}: move or shrink it, or enlarge the container"),
                )
            }
        };
        // What a solid and a liquid block share: a material, a shape in
        // the container, a temperature and a velocity.
        let block = |part: Part, material: u16, shape: &Shape, t: f64, v: Vec3| {
            if material as usize >= materials {
                return refuse(
                    part,
                    "material",
                    format!("material {material} of {materials}"),
                );
            }
            check_shape(part.clone(), shape)?;
            inside(part.clone(), shape.bounds())?;
            temperature(part.clone(), "temperature", t)?;
            if !finite(v) {
                return refuse(
                    part,
                    "velocity",
                    "must be three finite numbers in m/s".into(),
                );
            }
            Ok(())
        };
        for (k, b) in self.solids.iter().enumerate() {
            let part = || Part::Solid(k);
            block(part(), b.material, &b.shape, b.temperature, b.velocity)?;
            let solidus = p.materials[b.material as usize].heat.state.solidus;
            if b.temperature > solidus {
                return refuse(part(), "temperature", format!("a solid block starts at or below its material's melting point ({solidus} °C), got {} °C: lower the temperature, or make it a liquid block", b.temperature));
            }
            if !finite(b.angular_velocity) {
                return refuse(
                    part(),
                    "angular_velocity",
                    "must be three finite numbers in rad/s".into(),
                );
            }
            if let Some((lo, hi)) = b.pinned_region {
                if !(finite(lo) && finite(hi) && lo.cmple(hi).all()) {
                    return refuse(
                        Part::PinnedRegion(k),
                        "pinned_region",
                        format!("needs min ≤ max on every axis, got min {lo} max {hi}"),
                    );
                }
            }
        }
        for (k, b) in self.liquids.iter().enumerate() {
            let part = || Part::Liquid(k);
            block(part(), b.material, &b.shape, b.temperature, b.velocity)?;
            if !(b.settle >= 0.0 && b.settle <= MAX_SETTLE) {
                return refuse(part(), "settle", format!("settle is how long (s) the block comes to rest before the run, from 0 to {MAX_SETTLE}; got {}", b.settle));
            }
        }
        for (k, &(lo, hi)) in self.obstacles.iter().enumerate() {
            if !(finite(lo) && finite(hi) && lo.cmplt(hi).all()) {
                return refuse(
                    Part::Obstacle(k),
                    "box",
                    format!("an obstacle needs min < max on every axis, got min {lo} max {hi}"),
                );
            }
        }
        Ok(())
    }

    /// The setup fits the engine's 32-bit indices and an address space.
    fn check_size(&self) -> Checked {
        let p = &self.params;
        let margin = Vec3::splat(2.0 * p.support());
        let cells = crate::neighbors::Grid::cell_count(
            p.container_min - margin,
            p.container_max + margin,
            p.support(),
        );
        let too_big = |what: String| {
            refuse(
                Part::Params,
                "particle_radius",
                format!("{what}: increase particle_radius or shrink the container"),
            )
        };
        if cells > MAX_CELLS {
            return too_big(format!(
                "the neighbour grid would have {cells} cells (at most {MAX_CELLS})"
            ));
        }
        let size = self.estimate();
        if size.particles.saturating_add(size.boundary) > MAX_PARTICLES {
            return too_big(format!(
                "the scene would have up to {} particles (at most {MAX_PARTICLES})",
                size.particles.saturating_add(size.boundary)
            ));
        }
        if size.bytes > isize::MAX as u64 / 2 {
            return too_big(format!("the simulation would need {} bytes", size.bytes));
        }
        Ok(())
    }
}

/// The pressure solver's tolerances and iteration limits.
fn check_solver(p: &Params) -> Checked {
    let param = |field, reason| refuse(Part::Params, field, reason);
    match &p.solver {
        PressureSolver::Dfsph(d) => {
            for (field, v) in [
                ("solver.density_tolerance", d.density_tolerance),
                ("solver.divergence_tolerance", d.divergence_tolerance),
            ] {
                if !(v > 0.0 && v < 1.0) {
                    return param(
                        field,
                        format!("is a fraction in (0, 1) (0.0005 = 0.05%), got {v}"),
                    );
                }
            }
            if d.max_iterations == 0
                || d.min_iterations > d.max_iterations
                || d.max_iterations > MAX_ITERATIONS
            {
                return param(
                    "solver.max_iterations",
                    format!(
                        "need 1 ≤ max_iterations ≤ {MAX_ITERATIONS} and min_iterations ≤ max_iterations, got min {} max {}",
                        d.min_iterations, d.max_iterations
                    ),
                );
            }
        }
        PressureSolver::Wcsph(w) => {
            if !positive(w.speed_of_sound as f64) {
                return param(
                    "solver.speed_of_sound",
                    format!("must be a positive speed in m/s, got {}", w.speed_of_sound),
                );
            }
        }
    }
    Ok(())
}

/// The time step's bounds and the sub-steps it is split into.
fn check_steps(p: &Params) -> Checked {
    let param = |field, reason| refuse(Part::Params, field, reason);
    if !(p.dt_min > 0.0 && p.dt_min <= p.dt_max && p.dt_max.is_finite()) {
        return param(
            "dt_max",
            format!(
                "need 0 < dt_min ≤ dt_max (s), got dt_min {} dt_max {}",
                p.dt_min, p.dt_max
            ),
        );
    }
    // (Nothing moves in thermal-only mode: no sub-steps to bound.)
    let substeps = p.dt_max / p.solid_substep;
    if !(positive(p.solid_substep as f64) && (!p.motion || substeps <= MAX_SUBSTEPS as f32)) {
        return param(
            "solid_substep",
            format!(
                "must be a duration in s of at least dt_max / {MAX_SUBSTEPS} ({} s; a step is split into sub-steps this long), got {}",
                p.dt_max / MAX_SUBSTEPS as f32,
                p.solid_substep
            ),
        );
    }
    if !(p.cfl > 0.0 && p.cfl <= 1.0) {
        return param(
            "cfl",
            format!("must be in (0, 1], got {} (0.4 is the default)", p.cfl),
        );
    }
    Ok(())
}

/// The container, and one held temperature entry per body of it
/// (`bodies`: its six faces, then the obstacles).
fn check_container(p: &Params, bodies: usize) -> Checked {
    let param = |field, reason| refuse(Part::Params, field, reason);
    if p.body_temperature.len() != bodies {
        return param(
            "body_temperature",
            format!(
                "needs one entry per body (the six container faces, then each obstacle: {bodies}), got {}",
                p.body_temperature.len()
            ),
        );
    }
    let (lo, hi) = (p.container_min, p.container_max);
    if !(finite(lo) && finite(hi) && lo.cmplt(hi).all()) {
        return param(
            "container_max",
            format!("the container needs min < max on every axis, got min {lo} max {hi}"),
        );
    }
    let spacing = p.spacing();
    if (hi - lo).min_element() < 2.0 * spacing {
        return param(
            "container_max",
            format!("the container is thinner than two particle spacings ({spacing} m): enlarge it or decrease particle_radius"),
        );
    }
    Ok(())
}

fn check_material(k: usize, m: &Material) -> Checked {
    let part = || Part::Material(k);
    let f = &m.fluid;
    if !positive(f.density as f64) {
        return refuse(
            part(),
            "fluid.density",
            format!("must be a positive density in kg/m³, got {}", f.density),
        );
    }
    if !non_negative(f.viscosity as f64) {
        return refuse(
            part(),
            "fluid.viscosity",
            format!(
                "must be zero or a positive viscosity in m²/s, got {}",
                f.viscosity
            ),
        );
    }
    let h = &m.heat;
    let s = &h.state;
    for (field, v) in [
        ("heat.state.specific_heat_solid", s.specific_heat_solid),
        ("heat.state.specific_heat_liquid", s.specific_heat_liquid),
    ] {
        if !positive(v) {
            return refuse(
                part(),
                field,
                format!("must be a positive heat capacity in J/(kg·K), got {v}"),
            );
        }
    }
    temperature(part(), "heat.state.solidus", s.solidus)?;
    temperature(part(), "heat.state.liquidus", s.liquidus)?;
    if s.solidus > s.liquidus {
        return refuse(
            part(),
            "heat.state.liquidus",
            format!(
                "need solidus ≤ liquidus, got {} and {}",
                s.solidus, s.liquidus
            ),
        );
    }
    if !non_negative(s.latent_heat) {
        return refuse(
            part(),
            "heat.state.latent_heat",
            format!("must be zero or positive (J/kg), got {}", s.latent_heat),
        );
    }
    for (field, v) in [
        ("heat.conductivity_solid", h.conductivity_solid),
        ("heat.conductivity_liquid", h.conductivity_liquid),
    ] {
        if !non_negative(v) {
            return refuse(
                part(),
                field,
                format!("must be zero or a positive conductivity in W/(m·K), got {v}"),
            );
        }
    }
    let sm = &m.solid;
    let c = sm.clusters;
    if c.depth == 0 || c.min == 0 || c.min > c.max || c.max > MAX_CLUSTER {
        return refuse(
            part(),
            "solid.clusters",
            format!(
                "need depth ≥ 1 and 1 ≤ min ≤ max ≤ {MAX_CLUSTER}, got depth {} min {} max {}",
                c.depth, c.min, c.max
            ),
        );
    }
    for (field, v) in [
        ("solid.plastic_yield", sm.plastic_yield),
        ("solid.plastic_creep", sm.plastic_creep),
        ("solid.plastic_max", sm.plastic_max),
    ] {
        if !non_negative(v as f64) {
            return refuse(part(), field, format!("must be zero or positive, got {v}"));
        }
    }
    if !(sm.linear >= 0.0 && sm.linear <= 1.0) {
        return refuse(
            part(),
            "solid.linear",
            format!("is a fraction in [0, 1], got {}", sm.linear),
        );
    }
    Ok(())
}

fn check_shape(part: Part, shape: &Shape) -> Checked {
    let bad = |reason: String| refuse(part.clone(), "shape", reason);
    match shape {
        Shape::Box { min, max } => {
            if !(finite(*min) && finite(*max) && min.cmplt(*max).all()) {
                return bad(format!(
                    "the box needs min < max on every axis, got min {min} max {max}"
                ));
            }
        }
        Shape::Sphere { center, radius } => {
            if !finite(*center) || !positive(*radius as f64) {
                return bad(format!("the sphere needs a finite centre and a positive radius (m), got {center} and {radius}"));
            }
        }
        Shape::Cylinder {
            center,
            radius,
            height,
            axis,
        } => {
            if !finite(*center) || !positive(*radius as f64) || !positive(*height as f64) {
                return bad(format!("the cylinder needs a finite centre, a positive radius and height (m), got {center}, {radius}, {height}"));
            }
            if !finite(*axis) || (axis.length() - 1.0).abs() > 1e-3 {
                return bad(format!(
                    "the cylinder's axis must be a unit vector, got {axis}"
                ));
            }
        }
        Shape::Mesh(mesh) => {
            if mesh.triangles.is_empty() || !mesh.vertices.iter().all(|v| finite(*v)) {
                return bad("the mesh needs triangles and finite vertices".into());
            }
            let n = mesh.vertices.len();
            if mesh.triangles.iter().flatten().any(|&v| v as usize >= n) {
                return bad(format!("a triangle names a vertex beyond the mesh's {n}"));
            }
        }
        Shape::Points(points) => {
            if !points.iter().all(|v| finite(*v)) {
                return bad("every point of the cloud must be finite".into());
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use crate::*;

    fn water_block() -> Setup {
        let shape = Shape::Box {
            min: Vec3::splat(0.1),
            max: Vec3::splat(0.3),
        };
        Setup {
            params: Params {
                particle_radius: 0.02,
                ..Params::default()
            },
            liquids: vec![LiquidBlock {
                material: 0,
                shape,
                temperature: 20.0,
                velocity: Vec3::ZERO,
                settle: 0.0,
            }],
            ..Setup::default()
        }
    }

    /// A change that breaks a rule, and the part and field it breaks.
    type Case = (fn(&mut Setup), Part, &'static str);

    /// Each refusal names the part and the field it is about, and
    /// `build` refuses with the same error before sampling anything.
    #[test]
    fn refusals_name_the_part_and_the_field() {
        assert_eq!(water_block().check(), Ok(()));
        let cases: [Case; 7] = [
            (
                |s| s.params.particle_radius = 0.0,
                Part::Params,
                "particle_radius",
            ),
            (|s| s.params.dt_min = 1.0, Part::Params, "dt_max"),
            (
                |s| s.params.solid_substep = 1e-30,
                Part::Params,
                "solid_substep",
            ),
            (
                |s| s.params.materials[0].fluid.density = f32::NAN,
                Part::Material(0),
                "fluid.density",
            ),
            (|s| s.liquids[0].material = 1, Part::Liquid(0), "material"),
            (
                |s| s.liquids[0].temperature = -300.0,
                Part::Liquid(0),
                "temperature",
            ),
            (
                |s| s.params.container_max.x = 1e9,
                Part::Params,
                "particle_radius",
            ),
        ];
        for (break_it, part, field) in cases {
            let mut setup = water_block();
            break_it(&mut setup);
            let e = setup.check().unwrap_err();
            assert_eq!((&e.part, e.field), (&part, Some(field)), "{e}");
            assert_eq!(setup.build(None).err(), Some(e));
        }
    }
}
