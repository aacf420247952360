//! Resolution of a parsed scene file: defaults filled in, the scene's own
//! rules checked, meshes read and blocks placed, into the engine's
//! [`Setup`]. One function per section of the file, called in its order.

use super::errors::{not_a_temperature, Key};
use super::material::validate_material;
use super::{mesh_path, MaterialSection, Scene, SceneError, Source};
use super::{
    MeshShape, SceneFile, SimulationSection, SolidBlock, Solver, ABSOLUTE_ZERO, MAX_SETTLE,
};
use crate::mesh::{self, Mesh};
use floe_core::{
    DfsphParams, LiquidBlock as LiquidSpec, Material, Params, PressureSolver, Setup, Shape,
    SolidBlock as SolidSpec, Vec3, WcsphParams, PRESETS,
};
use std::collections::BTreeMap;

/// Fill defaults and validate. Every error names the key and the fix.
pub fn resolve(
    mut scene: SceneFile,
    src: &Source,
    available_memory: u64,
) -> Result<Scene, SceneError> {
    simulation(&mut scene.simulation, src)?;
    thermal(&scene, src)?;
    air(&scene, src)?;
    container(&scene, src)?;
    speed_of_sound(&mut scene, src)?;
    materials(&mut scene, src)?;
    if scene.liquid.is_empty() && scene.solid.is_empty() {
        return Err(src.error(&[], "the scene has no [[liquid]] or [[solid]] block: add one, e.g. [[liquid]] with box = { min = [..], max = [..] }"));
    }
    let liquids = liquids(&scene, src)?;
    let solids = solids(&mut scene, src)?;
    obstacles(&scene, src)?;
    output(&scene, src)?;
    let setup = setup(&scene, liquids, solids);
    heat_step(&scene, &setup, src)?;
    memory(&setup, src, available_memory)?;
    Ok(Scene { file: scene, setup })
}

type Checked = Result<(), SceneError>;

fn positive(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

const SIM: Key = Key::Table("simulation");

/// `[simulation]`.
fn simulation(s: &mut SimulationSection, src: &Source) -> Checked {
    use Key::Field;
    let sim = SIM;
    if !positive(s.particle_radius as f64) {
        return Err(src.error(
            &[sim, Field("particle_radius")],
            format!(
                "particle_radius must be a positive length in m, got {}",
                s.particle_radius
            ),
        ));
    }
    if !positive(s.frame_rate) {
        return Err(src.error(
            &[sim, Field("frame_rate")],
            format!(
                "frame_rate must be positive (frames per simulated second), got {}",
                s.frame_rate
            ),
        ));
    }
    if s.gravity.iter().any(|g| !g.is_finite()) {
        return Err(src.error(
            &[sim, Field("gravity")],
            "gravity must be three finite numbers in m/s²",
        ));
    }
    for (key, v) in [
        ("density_tolerance", s.density_tolerance),
        ("divergence_tolerance", s.divergence_tolerance),
    ] {
        if !(v > 0.0 && v < 1.0) {
            return Err(src.error(
                &[sim, Field(key)],
                format!("{key} is a fraction in (0, 1) (0.0005 = 0.05%), got {v}"),
            ));
        }
    }
    if s.max_iterations == 0 || s.min_iterations > s.max_iterations {
        return Err(src.error(
            &[sim, Field("max_iterations")],
            format!(
                "need 1 ≤ max_iterations and min_iterations ≤ max_iterations, got min {} max {}",
                s.min_iterations, s.max_iterations
            ),
        ));
    }
    if !(s.cfl > 0.0 && s.cfl <= 1.0) {
        return Err(src.error(
            &[sim, Field("cfl")],
            format!("cfl must be in (0, 1], got {} (0.4 is the default)", s.cfl),
        ));
    }
    if !(s.dt_min > 0.0 && s.dt_min <= s.dt_max && s.dt_max.is_finite()) {
        return Err(src.error(
            &[sim, Field("dt_max")],
            format!(
                "need 0 < dt_min ≤ dt_max (s), got dt_min {} dt_max {}",
                s.dt_min, s.dt_max
            ),
        ));
    }
    if !(s.xsph >= 0.0 && s.xsph <= 0.5) {
        return Err(src.error(
            &[sim, Field("xsph")],
            format!(
                "xsph is a smoothing factor in [0, 0.5] (0.02 is the default), got {}",
                s.xsph
            ),
        ));
    }
    if !(s.wall_friction >= 0.0 && s.wall_friction.is_finite()) {
        return Err(src.error(
            &[sim, Field("wall_friction")],
            format!(
                "wall_friction is a rate in 1/s, zero or positive, got {}",
                s.wall_friction
            ),
        ));
    }
    if s.threads > 4096 {
        return Err(src.error(
            &[sim, Field("threads")],
            format!(
                "threads = {} is more than any machine has; use 0 for one per core",
                s.threads
            ),
        ));
    }
    let substep = s.solid_substep;
    if !(substep > 0.0 && substep <= 0.1) {
        return Err(src.error(
            &[sim, Field("solid_substep")],
            format!("solid_substep is a time in (0, 0.1] s (0.002 is the default), got {substep}"),
        ));
    }
    Ok(())
}

/// `[thermal]`.
fn thermal(scene: &SceneFile, src: &Source) -> Checked {
    use Key::{Field, Table};
    if !positive(scene.thermal.time_scale) {
        return Err(src.error(
            &[Table("thermal"), Field("time_scale")],
            format!(
                "time_scale must be positive (1 = real time), got {}",
                scene.thermal.time_scale
            ),
        ));
    }
    Ok(())
}

/// `[air]`.
fn air(scene: &SceneFile, src: &Source) -> Checked {
    use Key::{Field, Table};
    if scene.air.temperature < ABSOLUTE_ZERO || !scene.air.temperature.is_finite() {
        return Err(src.error(
            &[Table("air"), Field("temperature")],
            not_a_temperature("air temperature", scene.air.temperature),
        ));
    }
    if !(scene.air.heat_transfer >= 0.0 && scene.air.heat_transfer.is_finite()) {
        return Err(src.error(
            &[Table("air"), Field("heat_transfer")],
            format!(
                "heat_transfer is in W/(m²·K) and cannot be negative, got {}",
                scene.air.heat_transfer
            ),
        ));
    }
    Ok(())
}

/// `[container]`.
fn container(scene: &SceneFile, src: &Source) -> Checked {
    use Key::{Field, Table};
    let spacing = 2.0 * scene.simulation.particle_radius;
    let c = &scene.container;
    let (cmin, cmax) = (Vec3::from(c.min), Vec3::from(c.max));
    if !(cmin.cmplt(cmax).all()) || !cmin.is_finite() || !cmax.is_finite() {
        return Err(src.error(
            &[Table("container"), Field("max")],
            format!(
                "the container needs min < max on every axis, got min {:?} max {:?}",
                c.min, c.max
            ),
        ));
    }
    let faces = [
        ("floor_temperature", c.floor_temperature),
        ("walls_temperature", c.walls_temperature),
        ("x_min_temperature", c.x_min_temperature),
        ("x_max_temperature", c.x_max_temperature),
        ("z_min_temperature", c.z_min_temperature),
        ("z_max_temperature", c.z_max_temperature),
        ("lid_temperature", c.lid_temperature),
    ];
    for (key, t) in faces {
        if let Some(t) = t {
            if t < ABSOLUTE_ZERO || !t.is_finite() {
                return Err(src.error(&[Table("container"), Field(key)], not_a_temperature(key, t)));
            }
        }
    }
    if (cmax - cmin).min_element() < 2.0 * spacing {
        return Err(src.error(&[Table("container"), Field("max")], format!("the container is thinner than two particle spacings ({spacing} m): enlarge it or decrease particle_radius")));
    }
    Ok(())
}

/// WCSPH's speed of sound: by default 10 √(2 |g| H), H the container's
/// height.
fn speed_of_sound(scene: &mut SceneFile, src: &Source) -> Checked {
    use Key::Field;
    let sim = SIM;
    let (cmin, cmax) = (
        Vec3::from(scene.container.min),
        Vec3::from(scene.container.max),
    );
    let s = &mut scene.simulation;
    if s.speed_of_sound.is_none() && s.solver == Solver::Wcsph {
        let g = Vec3::from(s.gravity).length();
        s.speed_of_sound = Some((10.0 * (2.0 * g * (cmax.y - cmin.y)).sqrt()).max(1.0));
    }
    if let Some(c) = s.speed_of_sound {
        if !positive(c as f64) {
            return Err(src.error(
                &[sim, Field("speed_of_sound")],
                format!("speed_of_sound must be positive (m/s), got {c}"),
            ));
        }
    }
    Ok(())
}

/// `[materials]`: the tables given, over their presets, plus the presets
/// the blocks use by name.
fn materials(scene: &mut SceneFile, src: &Source) -> Checked {
    use Key::{Element, Field, Table};
    let mut materials = BTreeMap::new();
    for (name, m) in std::mem::take(&mut scene.materials) {
        let at = [Table("materials"), Table(&name)];
        let preset_name = m.preset.clone().unwrap_or_else(|| name.clone());
        let base = match MaterialSection::preset(&preset_name) {
            Some(base) => base,
            // A material of its own: every key given, no preset needed.
            None if m.preset.is_none() => {
                let missing = m.missing_keys();
                if !missing.is_empty() {
                    return Err(src.error(&at, format!("material \"{name}\" is not a preset, so it needs every key; missing: {}. Give them, or add preset = \"water\" or \"wax\" to its table (known presets: {})", missing.join(", "), PRESETS.join(", "))));
                }
                MaterialSection::own_defaults()
            }
            None => {
                return Err(src.error(
                    &[Table("materials"), Table(&name), Field("preset")],
                    format!(
                        "unknown preset \"{preset_name}\" (known presets: {})",
                        PRESETS.join(", ")
                    ),
                ));
            }
        };
        let mut base = base;
        if m.melting_point.is_some() {
            base.solidus = None;
            base.liquidus = None;
        }
        if m.solidus.is_some() || m.liquidus.is_some() {
            base.melting_point = None;
        }
        let preset = m.preset.clone();
        let mut full = m.over(base);
        full.preset = preset;
        validate_material(&full, src, &name)?;
        materials.insert(name, full);
    }
    let used = scene
        .liquid
        .iter()
        .enumerate()
        .map(|(k, b)| ("liquid", k, &b.material))
        .chain(
            scene
                .solid
                .iter()
                .enumerate()
                .map(|(k, b)| ("solid", k, &b.material)),
        );
    for (table, k, name) in used {
        if !materials.contains_key(name) {
            match MaterialSection::preset(name) {
                Some(p) => {
                    materials.insert(name.clone(), p);
                }
                None => {
                    let mut known: Vec<String> = materials.keys().cloned().collect();
                    known.extend(PRESETS.iter().map(|s| s.to_string()));
                    known.sort();
                    known.dedup();
                    return Err(src.error(&[Element(table, k), Field("material")], format!("unknown material \"{name}\": known materials are {} (define others under [materials.NAME])", known.join(", "))));
                }
            }
        }
    }
    scene.materials = materials;
    Ok(())
}

/// `[[liquid]]`: each block's shape, inside the container.
fn liquids(scene: &SceneFile, src: &Source) -> Result<Vec<Shape>, SceneError> {
    use Key::{Element, Field};
    let c = &scene.container;
    let (cmin, cmax) = (Vec3::from(c.min), Vec3::from(c.max));
    let eps = 1.0e-5 * (cmax - cmin).max_element();
    let mut liquids = Vec::with_capacity(scene.liquid.len());
    for (k, b) in scene.liquid.iter().enumerate() {
        let at = |f| [Element("liquid", k), Field(f)];
        if b.temperature < ABSOLUTE_ZERO || !b.temperature.is_finite() {
            return Err(src.error(
                &at("temperature"),
                not_a_temperature("temperature", b.temperature),
            ));
        }
        if b.velocity.iter().any(|v| !v.is_finite()) {
            return Err(src.error(
                &at("velocity"),
                "velocity must be three finite numbers in m/s",
            ));
        }
        if let Some(m) = too_fast(Vec3::from(b.velocity).length() as f64, &scene.simulation) {
            return Err(src.error(&at("velocity"), m));
        }
        if !(b.settle >= 0.0 && b.settle <= MAX_SETTLE) {
            return Err(src.error(
                &at("settle"),
                format!("settle is how long (s) the block comes to rest before the run, from 0 to {MAX_SETTLE}; got {}", b.settle),
            ));
        }
        // Nothing but the container holds a settling block in place.
        let fills = b.box_.is_some_and(|bx| {
            [0, 2]
                .iter()
                .all(|&a| bx.min[a] <= c.min[a] + eps && bx.max[a] >= c.max[a] - eps)
        });
        if b.settle > 0.0 && !fills {
            return Err(src.error(
                &at("settle"),
                "only a box block that fills the container in x and z can settle (nothing else holds it while it comes to rest): remove settle or widen the box to the container",
            ));
        }
        let shape = match (&b.box_, &b.sphere) {
            (Some(bx), None) => {
                let (lo, hi) = (Vec3::from(bx.min), Vec3::from(bx.max));
                if !lo.cmplt(hi).all() {
                    return Err(src.error(&at("box"), format!("the box needs min < max on every axis, got min {:?} max {:?}", bx.min, bx.max)));
                }
                Shape::Box { min: lo, max: hi }
            }
            (None, Some(sp)) => {
                if sp.radius.is_nan() || sp.radius <= 0.0 {
                    return Err(src.error(&at("sphere"), format!("the sphere's radius must be positive (m), got {}", sp.radius)));
                }
                Shape::Sphere { center: Vec3::from(sp.center), radius: sp.radius }
            }
            (Some(_), Some(_)) => return Err(src.error(&at("sphere"), "a block has either box = {..} or sphere = {..}, not both")),
            (None, None) => return Err(src.error(&[Element("liquid", k)], "the block needs a shape: box = { min = [..], max = [..] } or sphere = { center = [..], radius = .. }")),
        };
        let (lo, hi) = shape.bounds();
        if lo.cmplt(cmin - Vec3::splat(eps)).any() || hi.cmpgt(cmax + Vec3::splat(eps)).any() {
            let key = if b.box_.is_some() { "box" } else { "sphere" };
            return Err(src.error(&at(key), format!("the block ({lo}..{hi}) extends outside the container {:?}..{:?}: move or shrink it, or enlarge [container]", c.min, c.max)));
        }
        liquids.push(shape);
    }
    Ok(liquids)
}

/// `[[solid]]`: each block's temperature (by default below its
/// material's solidus) and shape, its mesh read, inside the container.
fn solids(scene: &mut SceneFile, src: &Source) -> Result<Vec<Shape>, SceneError> {
    use Key::{Element, Field};
    let c = scene.container.clone();
    let (cmin, cmax) = (Vec3::from(c.min), Vec3::from(c.max));
    let eps = 1.0e-5 * (cmax - cmin).max_element();
    let mut solids = Vec::with_capacity(scene.solid.len());
    for k in 0..scene.solid.len() {
        let solidus = {
            let m = &scene.materials[&scene.solid[k].material];
            m.melting_point.or(m.solidus).unwrap_or(0.0)
        };
        let b = &mut scene.solid[k];
        let at = |f| [Element("solid", k), Field(f)];
        let t = *b.temperature.get_or_insert(solidus - 10.0);
        if t < ABSOLUTE_ZERO || !t.is_finite() {
            return Err(src.error(&at("temperature"), not_a_temperature("temperature", t)));
        }
        if t > solidus {
            return Err(src.error(&at("temperature"), format!("a solid block starts at or below its material's melting point ({solidus} °C), got {t} °C: lower the temperature, or make it a [[liquid]] block")));
        }
        if b.velocity
            .iter()
            .chain(&b.angular_velocity)
            .any(|v| !v.is_finite())
        {
            return Err(src.error(
                &at("velocity"),
                "velocity (m/s) and angular_velocity (rad/s) must be three finite numbers each",
            ));
        }
        // The fastest point of a turning block is at most the container's
        // diagonal from its centre.
        let reach = (Vec3::from(scene.container.max) - Vec3::from(scene.container.min)).length();
        let speed =
            Vec3::from(b.velocity).length() + Vec3::from(b.angular_velocity).length() * reach;
        if let Some(m) = too_fast(speed as f64, &scene.simulation) {
            return Err(src.error(&at("velocity"), m));
        }
        if let Some(p) = &b.pinned_region {
            if !Vec3::from(p.min).cmplt(Vec3::from(p.max)).all() {
                return Err(src.error(
                    &at("pinned_region"),
                    format!(
                        "the pinned region needs min < max on every axis, got min {:?} max {:?}",
                        p.min, p.max
                    ),
                ));
            }
        }
        let shapes = b.shapes();
        if shapes.len() != 1 {
            let message = if shapes.is_empty() {
                "the block needs a shape: box = { min, max }, sphere = { center, radius }, cylinder = { center, radius, height, axis } or mesh = { file }".to_string()
            } else {
                format!(
                    "a block has one shape, this one has {}: keep one",
                    shapes.join(" and ")
                )
            };
            return Err(src.error(&[Element("solid", k)], message));
        }
        let shape = solid_shape(b, src).map_err(|m| src.error(&at(shapes[0]), m))?;
        let (lo, hi) = shape.bounds();
        if !lo.cmplt(hi).all() {
            return Err(src.error(
                &at(shapes[0]),
                "the shape is empty: give it a positive size on every axis",
            ));
        }
        if lo.cmplt(cmin - Vec3::splat(eps)).any() || hi.cmpgt(cmax + Vec3::splat(eps)).any() {
            return Err(src.error(&at(shapes[0]), format!("the block ({lo}..{hi}) extends outside the container {:?}..{:?}: move or shrink it, or enlarge [container]", c.min, c.max)));
        }
        solids.push(shape);
    }
    Ok(solids)
}

/// `[[obstacle]]`.
fn obstacles(scene: &SceneFile, src: &Source) -> Checked {
    use Key::{Element, Field};
    for (k, o) in scene.obstacle.iter().enumerate() {
        let (lo, hi) = (Vec3::from(o.box_.min), Vec3::from(o.box_.max));
        if !lo.cmplt(hi).all() {
            return Err(src.error(
                &[Element("obstacle", k), Field("box")],
                format!(
                    "the box needs min < max on every axis, got min {:?} max {:?}",
                    o.box_.min, o.box_.max
                ),
            ));
        }
        let (cmin, cmax) = (
            Vec3::from(scene.container.min),
            Vec3::from(scene.container.max),
        );
        if !(lo.cmplt(cmax).all() && hi.cmpgt(cmin).all()) {
            return Err(src.error(
                &[Element("obstacle", k), Field("box")],
                format!(
                    "the obstacle lies outside the container (min {:?}, max {:?}): move it inside, where the liquid can meet it",
                    scene.container.min, scene.container.max
                ),
            ));
        }
        if let Some(t) = o.temperature {
            if t < ABSOLUTE_ZERO || !t.is_finite() {
                return Err(src.error(
                    &[Element("obstacle", k), Field("temperature")],
                    not_a_temperature("temperature", t),
                ));
            }
        }
    }
    Ok(())
}

/// `[output]` and `[render]`.
fn output(scene: &SceneFile, src: &Source) -> Checked {
    use Key::{Field, Table};
    if scene.output.format.is_empty() {
        return Err(src.error(
            &[Table("output"), Field("format")],
            "format is empty: list at least one of \"vtu\", \"ply\"",
        ));
    }

    if let Some((key, message)) = scene.render.problem() {
        return Err(src.error(&[Table("render"), Field(key)], format!("{key} {message}")));
    }
    if let Some((key, message)) = scene.output.surface.problem() {
        return Err(src.error(
            &[Table("output"), Table("surface"), Field(key)],
            format!("{key} {message}"),
        ));
    }
    Ok(())
}

/// Explicit conduction bounds the time step: refuse a scene it would
/// stall (more than `max_steps_per_frame` steps per frame, or steps below
/// `dt_min`), blaming the time scale or the material that bounds it.
fn heat_step(scene: &SceneFile, setup: &Setup, src: &Source) -> Checked {
    use Key::{Field, Table};
    let r = scene.simulation.particle_radius;
    let heat_dt = setup.params.heat_dt();
    let frame = 1.0 / scene.simulation.frame_rate;
    let per_frame = (frame / heat_dt).ceil();
    if heat_dt < scene.simulation.dt_min as f64
        || per_frame > scene.simulation.max_steps_per_frame as f64
    {
        // Blame the time scale only if real time would do; otherwise the
        // material that bounds the step (a tiny density or heat capacity,
        // a huge conductivity).
        let at_real_time = floe_core::Params {
            thermal_time_scale: 1.0,
            ..setup.params.clone()
        };
        let at_real_time = at_real_time.heat_dt();
        let stalls = |dt: f64| {
            dt < scene.simulation.dt_min as f64
                || (frame / dt).ceil() > scene.simulation.max_steps_per_frame as f64
        };
        if stalls(at_real_time) {
            let bound = |m: &Material| {
                floe_core::Params {
                    materials: vec![m.clone()],
                    ..setup.params.clone()
                }
                .heat_dt()
            };
            let worst = (setup.params.materials.iter().enumerate())
                .min_by(|a, b| bound(a.1).total_cmp(&bound(b.1)))
                .map_or(0, |(k, _)| k);
            let name = scene
                .materials
                .keys()
                .nth(worst)
                .cloned()
                .unwrap_or_default();
            return Err(src.error(&[Table("materials"), Table(&name)], format!(
                "material \"{name}\" needs heat time steps of at most {at_real_time:.3e} s even in real time ({} per frame; the cap is max_steps_per_frame = {}, the floor dt_min = {} s): its density, specific heats or conductivities are far from any real material's; check their units (kg/m³, J/(kg·K), W/(m·K))",
                (frame / at_real_time).ceil(),
                scene.simulation.max_steps_per_frame, scene.simulation.dt_min
            )));
        }
        return Err(src.error(&[Table("thermal"), Field("time_scale")], format!(
            "heat conduction at particle_radius = {r} m needs time steps of at most {heat_dt:.3e} s ({per_frame} per frame; the cap is max_steps_per_frame = {}, the floor dt_min = {} s): lower [thermal] time_scale or the conductivities, increase particle_radius, or raise [simulation] max_steps_per_frame",
            scene.simulation.max_steps_per_frame, scene.simulation.dt_min
        )));
    }
    Ok(())
}

/// The particle count fits the memory available, checked before anything
/// is allocated.
fn memory(setup: &Setup, src: &Source, available_memory: u64) -> Checked {
    use Key::Field;
    let sim = SIM;
    let size = setup.estimate();
    if size.particles > u32::MAX as u64 / 2 || size.bytes > available_memory {
        let gib = |b: u64| b as f64 / (1u64 << 30) as f64;
        return Err(src.error(&[sim, Field("particle_radius")], format!(
            "this scene needs about {} particles and {} boundary particles (about {:.1} GiB), more than the {:.1} GiB available: increase particle_radius (doubling it needs 8× fewer particles) or shrink the liquid blocks",
            size.particles, size.boundary, gib(size.bytes), gib(available_memory)
        )));
    }
    Ok(())
}

/// The file of a `mesh` or `points` key (`key` names it in errors), read
/// and placed: scaled, then offset. A mesh must be closed; a point cloud
/// needs no faces.
fn load_placed(m: &MeshShape, src: &Source, key: &str) -> Result<Mesh, String> {
    if !(m.scale > 0.0 && m.scale.is_finite()) || m.offset.iter().any(|v| !v.is_finite()) {
        return Err(format!(
            "{key} scale must be positive and offset finite, got scale {} offset {:?}",
            m.scale, m.offset
        ));
    }
    let path = mesh_path(src, &m.file);
    let hint = |e: String| {
        format!("{e} (check {key}.file; a relative path is relative to the scene file)")
    };
    let mut mesh = if key == "mesh" {
        let mesh = mesh::load(&path).map_err(hint)?;
        let open = mesh.open_edges();
        if open > 0 {
            return Err(format!("{}: the mesh is not closed ({open} edges do not belong to exactly two faces): a solid needs a watertight surface; close its holes in a mesh editor", path.display()));
        }
        mesh
    } else {
        mesh::read(&path).map_err(hint)?
    };
    mesh.transform(m.scale, Vec3::from(m.offset));
    Ok(mesh)
}

/// The shape of a solid block (which has exactly one), its file read.
fn solid_shape(b: &SolidBlock, src: &Source) -> Result<Shape, String> {
    if let Some(bx) = &b.box_ {
        return Ok(Shape::Box {
            min: Vec3::from(bx.min),
            max: Vec3::from(bx.max),
        });
    }
    if let Some(sp) = &b.sphere {
        if sp.radius.is_nan() || sp.radius <= 0.0 {
            return Err(format!(
                "the sphere's radius must be positive (m), got {}",
                sp.radius
            ));
        }
        return Ok(Shape::Sphere {
            center: Vec3::from(sp.center),
            radius: sp.radius,
        });
    }
    if let Some(cy) = &b.cylinder {
        let axis = Vec3::from(cy.axis);
        if !(cy.radius > 0.0 && cy.height > 0.0 && axis.length() > 0.0 && axis.is_finite()) {
            return Err(format!("the cylinder needs a positive radius and height (m) and a non-zero axis, got radius {} height {} axis {:?}", cy.radius, cy.height, cy.axis));
        }
        return Ok(Shape::Cylinder {
            center: Vec3::from(cy.center),
            radius: cy.radius,
            height: cy.height,
            axis: axis.normalize(),
        });
    }
    if let Some(m) = &b.mesh {
        return Ok(Shape::Mesh(load_placed(m, src, "mesh")?));
    }
    if let Some(m) = &b.points {
        return Ok(Shape::Points(load_placed(m, src, "points")?.vertices));
    }
    Err("no shape".into())
}

/// The engine's setup of a scene whose keys are checked and filled in,
/// with the shapes of its blocks (in the file's order).
fn setup(scene: &SceneFile, liquids: Vec<Shape>, solids: Vec<Shape>) -> Setup {
    let s = &scene.simulation;
    let solver = match s.solver {
        Solver::Wcsph => PressureSolver::Wcsph(WcsphParams {
            speed_of_sound: s.speed_of_sound.expect("filled in for wcsph"),
        }),
        Solver::Dfsph => PressureSolver::Dfsph(DfsphParams {
            density_tolerance: s.density_tolerance,
            divergence_tolerance: s.divergence_tolerance,
            min_iterations: s.min_iterations,
            max_iterations: s.max_iterations,
        }),
    };
    let params = Params {
        particle_radius: s.particle_radius,
        gravity: Vec3::from(s.gravity),
        solver,
        materials: scene
            .materials
            .values()
            .map(MaterialSection::material)
            .collect(),
        coupling: s.coupling,
        solid_substep: s.solid_substep,
        thermal_time_scale: scene.thermal.time_scale,
        air_temperature: scene.air.temperature,
        air_heat_transfer: scene.air.heat_transfer,
        // Bodies in the order `Boundary::sample` makes them: the container's
        // faces, then the obstacles.
        body_temperature: scene
            .container
            .face_temperatures()
            .into_iter()
            .chain(scene.obstacle.iter().map(|o| o.temperature))
            .collect(),
        cfl: s.cfl,
        dt_min: s.dt_min,
        dt_max: s.dt_max,
        reorder_interval: s.reorder_interval,
        container_min: Vec3::from(scene.container.min),
        container_max: Vec3::from(scene.container.max),
        container_lid: !scene.container.open_top,
        motion: s.motion,
        xsph: s.xsph,
        wall_friction: s.wall_friction,
    };
    // Materials are indexed in the (sorted) order of their names.
    let index = |name: &String| {
        scene
            .materials
            .keys()
            .position(|n| n == name)
            .expect("every block's material is resolved") as u16
    };
    Setup {
        params,
        obstacles: scene
            .obstacle
            .iter()
            .map(|o| (Vec3::from(o.box_.min), Vec3::from(o.box_.max)))
            .collect(),
        solids: scene
            .solid
            .iter()
            .zip(solids)
            .map(|(b, shape)| SolidSpec {
                material: index(&b.material),
                shape,
                temperature: b.temperature.expect("filled in"),
                velocity: Vec3::from(b.velocity),
                angular_velocity: Vec3::from(b.angular_velocity),
                pinned: b.pinned,
                pinned_region: b
                    .pinned_region
                    .map(|p| (Vec3::from(p.min), Vec3::from(p.max))),
            })
            .collect(),
        liquids: scene
            .liquid
            .iter()
            .zip(liquids)
            .map(|(b, shape)| LiquidSpec {
                material: index(&b.material),
                shape,
                temperature: b.temperature,
                velocity: Vec3::from(b.velocity),
                settle: b.settle,
            })
            .collect(),
    }
}

/// Why a block starting at `speed` (m/s) cannot run: the first step would
/// have to be shorter than `dt_min` (`Δt ≤ cfl · spacing / speed`).
fn too_fast(speed: f64, s: &SimulationSection) -> Option<String> {
    let limit = s.cfl as f64 * 2.0 * s.particle_radius as f64 / s.dt_min as f64;
    (speed > limit).then(|| {
        format!(
            "a block starting at {speed:.3e} m/s needs time steps below dt_min = {:.1e} s: at this spacing it may start at up to {limit:.3e} m/s (cfl · spacing / dt_min); lower the velocity, or lower dt_min",
            s.dt_min
        )
    })
}
