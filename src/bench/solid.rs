//! The solid table: shape matching's cost in the step on a resting ice
//! cube for each cluster depth and kind, and the sag of a cantilever with
//! the same clusters (what the stiffness costs and buys).

use super::{median, peak_memory, pool, reset_peak_memory, resolved, thread_count, BenchOptions};
use crate::error::Error;
use crate::scene;
use floe_core::Simulation;
use std::time::Instant;

/// A cube of about `particles` ice particles resting on the floor, with
/// clusters of depth `depth`, minimum size 4, of `kind` ("particle" or "tet").
pub fn ice_cube_scene(particles: usize, depth: u32, kind: &str) -> String {
    let r = 0.005_f64;
    let n = (particles as f64).cbrt().round().max(2.0);
    let a = n * 2.0 * r;
    format!(
        r#"[simulation]
particle_radius = {r}
frames = 1
[materials.water]
cluster_depth = {depth}
cluster_min = 4
clusters = "{kind}"
[container]
min = [0.0, 0.0, 0.0]
max = [{c}, {c}, {c}]
[[solid]]
box = {{ min = [0.0, 0.0, 0.0], max = [{a}, {a}, {a}] }}
"#,
        c = a + 0.05,
    )
}

/// One row of the shape-matching table.
#[derive(Clone, Debug)]
pub struct SolidRow {
    pub particles: usize,
    pub depth: u32,
    pub kind: &'static str,
    pub clusters: usize,
    pub mean_cluster_size: f64,
    /// Building tets and clusters (ms).
    pub build_ms: f64,
    /// The shape-matching stage (its sub-steps' contacts included) of one
    /// step of `dt_max` (ms, median).
    pub ms_per_step: f64,
    /// The same per sub-step.
    pub ms_per_substep: f64,
    /// Tip sag (m) of the cantilever of [`cantilever_scene`] with these clusters.
    pub cantilever_sag: f64,
    /// Peak resident memory of the process over the build and the steps,
    /// per particle (bytes); None where the system does not tell.
    pub peak_bytes_per_particle: Option<f64>,
}

/// Shape-matching cost on [`ice_cube_scene`]: the stage's wall time inside
/// real steps (after 0.1 s of settling), per step and per sub-step, median
/// of `runs` runs of `steps` steps.
pub fn solid_cost(
    particles: usize,
    depth: u32,
    kind: &'static str,
    runs: usize,
    steps: usize,
    threads: usize,
) -> Result<SolidRow, Error> {
    let pool = pool(threads)?;
    let (src, resolved) = resolved("<bench ice cube>", ice_cube_scene(particles, depth, kind))?;
    pool.install(|| {
        reset_peak_memory();
        let start = Instant::now();
        let mut sim = scene::build(&resolved, &src)?;
        let build_ms = start.elapsed().as_secs_f64() * 1e3;
        let stats = sim.solid_stats();
        sim.advance(0.1)?;
        let dt = sim.params().dt_max;
        let substeps = (dt / sim.params().solid_substep).ceil() as f64;
        let mut samples = Vec::new();
        for _ in 0..runs.max(1) {
            let mut total = 0.0;
            for _ in 0..steps {
                total += floe_core::bench::step(&mut sim, dt).times.shape_matching;
            }
            samples.push(total * 1e3 / steps as f64);
        }
        let ms_per_step = median(samples);
        let peak = peak_memory().map(|b| b as f64 / sim.particles().len().max(1) as f64);
        eprintln!(
            "  ice cube, {} particles, n = {depth}, {kind} clusters: built in {build_ms:.0} ms, shape matching {ms_per_step:.1} ms/step",
            sim.particles().len()
        );
        Ok(SolidRow {
            particles: sim.particles().len(),
            depth,
            kind,
            clusters: stats.clusters,
            mean_cluster_size: stats.mean_cluster_size,
            build_ms,
            ms_per_step,
            ms_per_substep: ms_per_step / substeps,
            cantilever_sag: cantilever_sag(depth, kind, 0.004)?,
            peak_bytes_per_particle: peak,
        })
    })
}

/// A cantilever: a 0.3 × 0.06 × 0.06 m beam of ice (15 × 3 × 3 particles)
/// clamped over its first 0.05 m, in zero gravity (the load is applied by
/// [`cantilever_sag`]), clusters of depth `depth` and minimum size 4 (so
/// that the depth, not the minimum, sets the clusters), of `kind`.
pub fn cantilever_scene(depth: u32, kind: &str, dt_max: f64) -> String {
    format!(
        r#"
[simulation]
particle_radius = 0.01
dt_max = {dt_max}
gravity = [0.0, 0.0, 0.0]
[materials.water]
cluster_depth = {depth}
cluster_min = 4
cluster_max = 1000
clusters = "{kind}"
[container]
min = [0.0, 0.0, 0.0]
max = [0.4, 0.6, 0.2]
[[solid]]
box = {{ min = [0.0, 0.4, 0.06], max = [0.3, 0.46, 0.12] }}
pinned_region = {{ min = [0.0, 0.3, 0.0], max = [0.05, 0.5, 0.2] }}
"#
    )
}

/// Tip deflection (m) of [`cantilever_scene`] under gravity ramped up over
/// 2 s (slowly against the beam's own period, so that it bends
/// quasi-statically) and held for 1 s more, averaged over that last second.
pub fn cantilever_sag(depth: u32, kind: &str, dt_max: f64) -> Result<f64, Error> {
    let (src, scene) = resolved("<cantilever>", cantilever_scene(depth, kind, dt_max))?;
    let mut sim = scene::build(&scene, &src)?;
    let p = sim.particles();
    let x_tip = p.x.iter().map(|x| x.x).fold(0.0, f32::max);
    let tip: Vec<u32> = (0..p.len())
        .filter(|&i| p.x[i].x > x_tip - 1e-4)
        .map(|i| p.id[i])
        .collect();
    let height = |sim: &Simulation| {
        let p = sim.particles();
        let ys: Vec<f32> = (0..p.len())
            .filter(|&i| tip.contains(&p.id[i]))
            .map(|i| p.x[i].y)
            .collect();
        ys.iter().sum::<f32>() as f64 / ys.len() as f64
    };
    let start = height(&sim);
    let ramp = 40;
    for k in 1..=ramp {
        let mut c = sim.controls();
        c.gravity = floe_core::Vec3::new(0.0, -9.81 * k as f32 / ramp as f32, 0.0);
        sim.set_controls(c).map_err(|e| Error(e.to_string()))?;
        sim.advance(2.0 / ramp as f64)?;
    }
    let mut sum = 0.0;
    for _ in 0..20 {
        sim.advance(0.05)?;
        sum += start - height(&sim);
    }
    Ok(sum / 20.0)
}

/// The shape-matching rows as a text table.
pub fn solid_table(rows: &[SolidRow], threads: usize) -> String {
    let mut s = format!(
        "shape matching in the step (ice cube resting on the floor, 5 ms steps of 3 sub-steps, contacts included), {threads} threads, median\n"
    );
    s.push_str("particles  n      kind  clusters/particle  mean size  build ms  ms/step  ms/sub-step  ns/particle-sub-step  cantilever sag m  peak bytes/particle\n");
    for r in rows {
        let peak = r
            .peak_bytes_per_particle
            .map_or("n/a".to_string(), |b| format!("{b:.0}"));
        s.push_str(&format!(
            "{:>9}  {}  {:>8}  {:>17.2}  {:>9.1}  {:>8.0}  {:>7.2}  {:>11.2}  {:>20.0}  {:>16.4}  {:>19}\n",
            r.particles,
            r.depth,
            r.kind,
            r.clusters as f64 / r.particles as f64,
            r.mean_cluster_size,
            r.build_ms,
            r.ms_per_step,
            r.ms_per_substep,
            r.ms_per_substep * 1e6 / r.particles as f64,
            r.cantilever_sag,
            peak
        ));
    }
    s
}

/// Above this particle count the solid table times only the default
/// clusters (n = 2 over particles): the other seven rows would take hours.
pub const SOLID_SWEEP_MAX: usize = 200_000;

/// The solid table for `opts`: at each size, particle and tet clusters of
/// depth 1 to 4 (only the default above [`SOLID_SWEEP_MAX`]).
pub fn solid_report(opts: &BenchOptions) -> Result<String, Error> {
    let mut rows = Vec::new();
    for &size in &opts.sizes {
        let sweep: Vec<(&'static str, u32)> = if size <= SOLID_SWEEP_MAX {
            ["particle", "tet"]
                .into_iter()
                .flat_map(|k| (1..=4).map(move |d| (k, d)))
                .collect()
        } else {
            vec![("particle", 2)]
        };
        for (kind, depth) in sweep {
            let steps = (200_000 / size.max(1)).clamp(3, 20);
            rows.push(solid_cost(
                size,
                depth,
                kind,
                opts.runs,
                steps,
                opts.threads,
            )?);
        }
    }
    Ok(solid_table(&rows, thread_count(opts.threads)))
}
