//! `floe bench`: a dam break at several particle counts, timed.
//!
//! The scene is the classic DFSPH benchmark: a water column `a × 2a × a` at
//! the end of a `4a × 2.5a × a` closed tank, particle radius 0.025 m, sized so
//! that the column holds about the requested number of particles. Each size
//! runs `runs` times from the start for `duration` simulated seconds; the
//! table gives medians. With `--fine`, the experiment's own dam-break column
//! (Martin & Moyce, a = 0.057 m, quasi-2D as in the tests) runs once at
//! particle radius 0.71, 0.36 and 0.18 mm ([`fine_resolution`]).

use crate::error::Error;
use crate::scene::{self, Source};
use floe_core::Simulation;
use std::time::Instant;

/// Options of `floe bench`.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Target liquid particle counts.
    pub sizes: Vec<usize>,
    pub runs: usize,
    /// Simulated seconds per run.
    pub duration: f64,
    /// Worker threads; 0 = one per core.
    pub threads: usize,
    /// "dfsph" or "wcsph".
    pub solver: String,
}

/// A box of liquid `column` (m) in the corner of a closed tank `tank` (m),
/// particle radius `r` (m), with `extra` lines for `[simulation]`.
fn column_in_tank(r: f64, extra: &str, tank: [f64; 3], column: [f64; 3]) -> String {
    let ([x, y, z], [a, h, c]) = (tank, column);
    format!(
        r#"[simulation]
particle_radius = {r}
{extra}
[container]
min = [0.0, 0.0, 0.0]
max = [{x}, {y}, {z}]
[[liquid]]
box = {{ min = [0.0, 0.0, 0.0], max = [{a}, {h}, {c}] }}
"#
    )
}

/// The benchmark dam break with about `particles` liquid particles.
pub fn dam_break_scene(particles: usize, solver: &str) -> String {
    let r = 0.025_f64;
    let n = ((particles as f64 / 2.0).cbrt()).round().max(2.0);
    let a = n * 2.0 * r;
    column_in_tank(
        r,
        &format!("solver = \"{solver}\"\nframes = 1"),
        [4.0 * a, 2.5 * a, a],
        [a, 2.0 * a, a],
    )
}

/// A generated scene named `name` (for errors), parsed and resolved.
fn resolved(name: &str, text: String) -> Result<(Source, scene::Scene), Error> {
    let src = Source {
        file: name.into(),
        text,
    };
    let scene = src.resolve(crate::run::available_memory())?;
    Ok((src, scene))
}

/// A pool of `threads` workers (0 = one per core).
fn pool(threads: usize) -> Result<rayon::ThreadPool, Error> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error(format!("cannot start worker threads: {e}")))
}

/// The number of workers `threads` (0 = one per core) stands for.
pub fn thread_count(threads: usize) -> usize {
    if threads == 0 {
        rayon::current_num_threads()
    } else {
        threads
    }
}

/// Build the benchmark simulation.
pub fn dam_break(particles: usize, solver: &str) -> Result<Simulation, Error> {
    let (src, scene) = resolved("<bench dam break>", dam_break_scene(particles, solver))?;
    Ok(scene::build(&scene, &src)?)
}

/// One row of the table (medians over runs).
#[derive(Clone, Debug)]
pub struct BenchRow {
    pub particles: usize,
    pub threads: usize,
    pub steps: u64,
    pub ms_per_step: f64,
    pub ms_per_simulated_s: f64,
    pub pressure_iterations: f64,
    pub divergence_iterations: f64,
    /// The SPH stage's time per particle and solver iteration (both
    /// solves'), ns: what stays flat from 10k to 1M when the passes
    /// over the pairs stream.
    pub ns_per_particle_iteration: f64,
    /// The whole step's time per particle, ns.
    pub ns_per_particle_step: f64,
    /// Peak resident memory of the process over the size's runs, per
    /// particle (bytes); None where the system does not tell.
    pub peak_bytes_per_particle: Option<f64>,
}

/// Peak resident memory of this process (bytes) since the last
/// [`reset_peak_memory`], from /proc/self/status (Linux); None elsewhere.
fn peak_memory() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Start measuring [`peak_memory`] afresh (Linux: writing 5 to
/// /proc/self/clear_refs resets the peak to the current size).
fn reset_peak_memory() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n == 0 {
        0.0
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Run the benchmark; prints progress to stderr and returns the rows.
pub fn bench(opts: &BenchOptions) -> Result<Vec<BenchRow>, Error> {
    let pool = pool(opts.threads)?;
    let threads = pool.current_num_threads();
    let mut rows = Vec::new();
    for &size in &opts.sizes {
        let (mut ms_step, mut ms_sim, mut pit, mut dit) = (vec![], vec![], vec![], vec![]);
        let (mut per_iteration, mut per_step) = (vec![], vec![]);
        let mut steps = 0;
        let mut particles = 0;
        reset_peak_memory();
        for run in 0..opts.runs.max(1) {
            let (s, wall, pi, di, sph) = pool.install(|| -> Result<_, Error> {
                let mut sim = dam_break(size, &opts.solver)?;
                particles = sim.particles().len();
                let start = Instant::now();
                let r = sim.advance(opts.duration)?;
                Ok((
                    r.steps as u64,
                    start.elapsed().as_secs_f64(),
                    r.pressure_iterations,
                    r.divergence_iterations,
                    r.times.sph,
                ))
            })?;
            let particle_steps = (particles as f64 * s.max(1) as f64).max(1.0);
            per_iteration
                .push(sph * 1e9 / (particle_steps * ((pi + di) as f64 / s.max(1) as f64).max(1.0)));
            per_step.push(wall * 1e9 / particle_steps);
            eprintln!(
                "  {particles} particles, run {}/{}: {s} steps in {wall:.2} s",
                run + 1,
                opts.runs.max(1)
            );
            steps = s;
            ms_step.push(wall * 1e3 / s.max(1) as f64);
            ms_sim.push(wall * 1e3 / opts.duration);
            pit.push(pi as f64 / s.max(1) as f64);
            dit.push(di as f64 / s.max(1) as f64);
        }
        rows.push(BenchRow {
            particles,
            threads,
            steps,
            ms_per_step: median(ms_step),
            ms_per_simulated_s: median(ms_sim),
            pressure_iterations: median(pit),
            divergence_iterations: median(dit),
            ns_per_particle_iteration: median(per_iteration),
            ns_per_particle_step: median(per_step),
            peak_bytes_per_particle: peak_memory().map(|b| b as f64 / particles.max(1) as f64),
        });
    }
    Ok(rows)
}

/// One run of `floe bench --scene`: what was timed and the fastest
/// particle at every frame time, for a side by side with another program
/// (`benches/splishsplash/compare.sh` reads it as a JSON line).
#[derive(Clone, Debug, serde::Serialize)]
pub struct SceneRun {
    pub program: &'static str,
    pub particles: usize,
    pub threads: usize,
    pub steps: u64,
    pub simulated_s: f64,
    /// Wall time of the steps (s): the frames' `advance` calls (each with
    /// its density refresh at the frame's end), or the fixed steps; the
    /// set-up and the readouts left out.
    pub wall_s: f64,
    pub ms_per_step: f64,
    pub s_per_simulated_s: f64,
    /// Mean iterations per step of the density and divergence solves.
    pub pressure_iterations: f64,
    pub divergence_iterations: f64,
    /// (time s, fastest particle's speed m/s) at t = 0 and every frame
    /// (with a fixed step: at the step nearest each frame time).
    pub max_speed: Vec<(f64, f32)>,
}

/// `floe bench --scene FILE`: run the scene `path` for `duration`
/// simulated seconds, `runs` times from its start on `threads` workers
/// (0: one per core): by its own time step in frames of its frame rate,
/// or with `dt` (s) every step exactly that long.
pub fn scene_runs(
    path: &std::path::Path,
    duration: f64,
    runs: usize,
    threads: usize,
    dt: Option<f64>,
) -> Result<Vec<SceneRun>, Error> {
    let src = Source::read(path)?;
    let resolved = src.resolve(crate::run::available_memory())?;
    let rate = resolved.file.simulation.frame_rate;
    let pool = pool(threads)?;
    let threads = pool.current_num_threads();
    (0..runs.max(1))
        .map(|_| {
            pool.install(|| {
                let mut sim = scene::build(&resolved, &src)?;
                let mut run = SceneRun {
                    program: "floe",
                    particles: sim.particles().len(),
                    threads,
                    steps: 0,
                    simulated_s: duration,
                    wall_s: 0.0,
                    ms_per_step: 0.0,
                    s_per_simulated_s: 0.0,
                    pressure_iterations: 0.0,
                    divergence_iterations: 0.0,
                    max_speed: vec![(0.0, sim.measure().max_speed)],
                };
                let (mut pressure, mut divergence) = (0u64, 0u64);
                let frames = (duration * rate).round().max(1.0) as u64;
                match dt {
                    None => {
                        for f in 1..=frames {
                            let start = Instant::now();
                            let r = sim.advance(1.0 / rate)?;
                            run.wall_s += start.elapsed().as_secs_f64();
                            run.steps += r.steps as u64;
                            pressure += r.pressure_iterations;
                            divergence += r.divergence_iterations;
                            run.max_speed.push((f as f64 / rate, sim.measure().max_speed));
                        }
                    }
                    Some(dt) => {
                        let steps = (duration / dt).round().max(1.0) as u64;
                        let mut next = 1;
                        for k in 1..=steps {
                            let start = Instant::now();
                            let r = floe_core::bench::step(&mut sim, dt as f32);
                            run.wall_s += start.elapsed().as_secs_f64();
                            if r.rejected || r.non_finite {
                                return Err(Error(format!(
                                    "{}: the step {k} of {dt} s {} (a fixed step is not taken again shorter): give a shorter --dt",
                                    path.display(),
                                    if r.rejected { "did not converge" } else { "made values that are not finite" }
                                )));
                            }
                            run.steps += 1;
                            pressure += r.solver.pressure_iterations as u64;
                            divergence += r.solver.divergence_iterations as u64;
                            // The step nearest each frame time.
                            let t = k as f64 * dt;
                            if next <= frames && (t - next as f64 / rate).abs() <= 0.5 * dt {
                                run.max_speed.push((t, sim.measure().max_speed));
                                next += 1;
                            }
                        }
                    }
                }
                let steps = run.steps.max(1) as f64;
                run.ms_per_step = run.wall_s * 1e3 / steps;
                run.s_per_simulated_s = run.wall_s / duration;
                run.pressure_iterations = pressure as f64 / steps;
                run.divergence_iterations = divergence as f64 / steps;
                Ok(run)
            })
        })
        .collect()
}

/// The column of Martin & Moyce (1952) as the dam-break test runs it: base
/// `a`, height `2a`, at the end of a `6a × 2.5a` closed tank four particles
/// deep (quasi-2D), particle radius `r` (m).
pub fn martin_moyce_scene(a: f64, r: f64) -> String {
    let z = 8.0 * r;
    column_in_tank(r, "", [6.0 * a, 2.5 * a, z], [a, 2.0 * a, z])
}

/// The experiment's own column (a = 2.25 in).
pub const MARTIN_MOYCE_A: f64 = 0.057;

/// One run of the experiment's column at a fine resolution.
#[derive(Clone, Debug)]
pub struct FineRow {
    /// Particle radius (m).
    pub radius: f64,
    pub particles: usize,
    pub steps: u64,
    /// Steps taken again shorter because their density solve failed.
    pub retried: u64,
    /// Shortest and longest step (s).
    pub min_dt: f32,
    pub max_dt: f32,
    pub ms_per_step: f64,
    pub pressure_iterations: f64,
    /// Largest mean compression at a frame's end, and the largest speed.
    pub max_mean_density_error: f64,
    pub max_speed: f32,
    /// `None` when the run went the whole way, else why it stopped.
    pub stopped: Option<String>,
}

/// Run the experiment's column at each radius in `radii` (m) for
/// `duration` simulated seconds in frames of 1/100 s, one run each.
pub fn fine_resolution(
    radii: &[f64],
    duration: f64,
    threads: usize,
) -> Result<Vec<FineRow>, Error> {
    let pool = pool(threads)?;
    let mut rows = Vec::new();
    for &r in radii {
        let (src, resolved) = resolved(
            "<bench fine dam break>",
            martin_moyce_scene(MARTIN_MOYCE_A, r),
        )?;
        let row = pool.install(|| -> Result<FineRow, Error> {
            let mut sim = scene::build(&resolved, &src)?;
            let mut row = FineRow {
                radius: r,
                particles: sim.particles().len(),
                steps: 0,
                retried: 0,
                min_dt: f32::INFINITY,
                max_dt: 0.0,
                ms_per_step: 0.0,
                pressure_iterations: 0.0,
                max_mean_density_error: 0.0,
                max_speed: 0.0,
                stopped: None,
            };
            let frame = 0.01;
            let frames = (duration / frame).ceil().max(1.0) as usize;
            let (mut iterations, mut wall) = (0u64, 0.0);
            for f in 0..frames {
                let start = Instant::now();
                let report = sim.advance(frame);
                wall += start.elapsed().as_secs_f64();
                match report {
                    Ok(rep) => {
                        row.steps += rep.steps as u64;
                        row.retried += rep.retried;
                        row.min_dt = row.min_dt.min(rep.min_dt);
                        row.max_dt = row.max_dt.max(rep.max_dt);
                        iterations += rep.pressure_iterations;
                        let m = sim.measure();
                        row.max_mean_density_error =
                            row.max_mean_density_error.max(m.mean_density_error);
                        row.max_speed = row.max_speed.max(m.max_speed);
                    }
                    Err(e) => {
                        row.stopped = Some(e.to_string());
                        break;
                    }
                }
                eprintln!(
                    "  radius {:.2} mm, {} particles: frame {}/{frames}, {} steps, {wall:.1} s",
                    r * 1e3,
                    row.particles,
                    f + 1,
                    row.steps
                );
            }
            row.ms_per_step = wall * 1e3 / row.steps.max(1) as f64;
            row.pressure_iterations = iterations as f64 / row.steps.max(1) as f64;
            Ok(row)
        })?;
        rows.push(row);
    }
    Ok(rows)
}

/// The fine-resolution rows as a text table.
pub fn fine_table(rows: &[FineRow], duration: f64, threads: usize) -> String {
    let mut s = format!(
        "dam break of Martin & Moyce's column (a = {MARTIN_MOYCE_A} m, quasi-2D), {duration} simulated s, one run each, {threads} threads\n"
    );
    s.push_str("radius mm  particles  steps  retried  dt ms (min-max)  ms/step  pressure it/step  max mean density error  max speed m/s  result\n");
    // A particle faster than twice the free fall over the column's height
    // was thrown by the solver, not by the flow.
    let free_fall = (2.0 * 9.81 * 2.0 * MARTIN_MOYCE_A).sqrt() as f32;
    for r in rows {
        let result = match &r.stopped {
            Some(why) => format!("stopped: {why}"),
            None if r.max_speed > 2.0 * free_fall => format!(
                "particles thrown: {:.1}× the free-fall speed {free_fall:.2} m/s",
                r.max_speed / free_fall
            ),
            None => "stable".into(),
        };
        s.push_str(&format!(
            "{:>9.2}  {:>9}  {:>5}  {:>7}  {:>6.3}-{:<8.3}  {:>7.1}  {:>16.1}  {:>21.3}%  {:>13.2}  {}\n",
            r.radius * 1e3,
            r.particles,
            r.steps,
            r.retried,
            r.min_dt * 1e3,
            r.max_dt * 1e3,
            r.ms_per_step,
            r.pressure_iterations,
            r.max_mean_density_error * 100.0,
            r.max_speed,
            result
        ));
    }
    s
}

/// A cube of about `particles` water particles in warm air, thermal-only
/// (`motion = false`): after the first step, a step is the heat stage alone.
pub fn thermal_cube_scene(particles: usize) -> String {
    let r = 0.005_f64;
    let n = (particles as f64).cbrt().round().max(2.0);
    let a = n * 2.0 * r;
    format!(
        r#"[simulation]
particle_radius = {r}
motion = false
dt_max = 1000.0
max_steps_per_frame = 100000000
frames = 1
[thermal]
time_scale = 100.0
[air]
temperature = 40.0
[container]
min = [0.0, 0.0, 0.0]
max = [{c}, {c}, {c}]
floor_temperature = 60.0
[[liquid]]
box = {{ min = [{lo}, 0.0, {lo}], max = [{hi}, {a}, {hi}] }}
temperature = 0.5
"#,
        c = a + 0.1,
        lo = 0.05,
        hi = 0.05 + a,
    )
}

/// The heat stage's cost (ns per particle-step, median over `runs` runs of
/// `steps` steps) on [`thermal_cube_scene`]; returns (particles, ns).
pub fn heat_cost(
    particles: usize,
    runs: usize,
    steps: usize,
    threads: usize,
) -> Result<(usize, f64), Error> {
    let pool = pool(threads)?;
    let (src, resolved) = resolved("<bench thermal cube>", thermal_cube_scene(particles))?;
    let mut samples = Vec::new();
    let mut n = 0;
    for _ in 0..runs.max(1) {
        let ns = pool.install(|| -> Result<f64, Error> {
            let mut sim = scene::build(&resolved, &src)?;
            n = sim.particles().len();
            let dt = 0.9
                * floe_core::bench::heat_stable_dt(
                    sim.params(),
                    floe_core::bench::heat_kernel(&sim),
                ) as f32;
            floe_core::bench::step(&mut sim, dt); // builds the neighbour lists once
            let start = Instant::now();
            for _ in 0..steps {
                floe_core::bench::step(&mut sim, dt);
            }
            Ok(start.elapsed().as_secs_f64() * 1e9 / (steps * n) as f64)
        })?;
        samples.push(ns);
    }
    Ok((n, median(samples)))
}

/// The rows as a text table.
pub fn table(rows: &[BenchRow], opts: &BenchOptions) -> String {
    let mut s = format!(
        "dam break, solver {}, particle radius 0.025 m, {} simulated s per run, median of {} runs\n",
        opts.solver,
        opts.duration,
        opts.runs.max(1)
    );
    s.push_str("particles  threads  steps  ms/step  ms/simulated s  pressure it/step  divergence it/step  ns/particle-step  SPH ns/particle-iteration  peak bytes/particle\n");
    for r in rows {
        let peak = r
            .peak_bytes_per_particle
            .map_or("n/a".to_string(), |b| format!("{b:.0}"));
        s.push_str(&format!(
            "{:>9}  {:>7}  {:>5}  {:>7.2}  {:>14.0}  {:>16.2}  {:>18.2}  {:>16.0}  {:>25.1}  {:>19}\n",
            r.particles,
            r.threads,
            r.steps,
            r.ms_per_step,
            r.ms_per_simulated_s,
            r.pressure_iterations,
            r.divergence_iterations,
            r.ns_per_particle_step,
            r.ns_per_particle_iteration,
            peak
        ));
    }
    s
}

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

/// The paper's experiments (Table 1) as shipped in `scenes/`: name, file
/// text, the paper's simulation time per step and its rendering time per
/// frame (surface extraction included), ms.
pub const TABLE1_SCENES: [(&str, &str, f64, f64); 4] = [
    (
        "1: melting cube",
        include_str!("../scenes/melting_cube.toml"),
        17.8,
        11.4,
    ),
    (
        "2: cube in warm water",
        include_str!("../scenes/cube_in_warm_water.toml"),
        47.1,
        12.8,
    ),
    (
        "2: water freezing on cube",
        include_str!("../scenes/water_freezing_on_cube.toml"),
        47.1,
        12.8,
    ),
    (
        "3: drop on cube",
        include_str!("../scenes/drop_on_cube.toml"),
        18.4,
        9.1,
    ),
];

/// One row of the Table-1 table.
#[derive(Clone, Debug)]
pub struct Table1Row {
    pub name: &'static str,
    pub particles: usize,
    pub steps: u64,
    pub ms_per_step: f64,
    /// Wall time per simulated 1/30 s (ms).
    pub ms_per_frame: f64,
    pub paper_ms_per_step: f64,
    /// Wall time of each stage (s), summed over the run's steps.
    pub stages: floe_core::StageTimes,
    /// Pressure and divergence iterations per step.
    pub iterations: (f64, f64),
}

/// Run each of [`TABLE1_SCENES`] for `duration` simulated seconds from its
/// start (the whole pipeline, at the scene's own time step).
pub fn table1(duration: f64, threads: usize) -> Result<Vec<Table1Row>, Error> {
    let pool = pool(threads)?;
    let mut rows = Vec::new();
    for (name, text, paper, _) in TABLE1_SCENES {
        let (src, resolved) = resolved(name, text.to_string())?;
        let row = pool.install(|| -> Result<Table1Row, Error> {
            let mut sim = scene::build(&resolved, &src)?;
            let frames = (duration * 30.0).ceil().max(1.0) as usize;
            let start = Instant::now();
            let (mut steps, mut pressure, mut divergence) = (0u64, 0u64, 0u64);
            let mut stages = floe_core::StageTimes::default();
            for _ in 0..frames {
                let r = sim.advance(1.0 / 30.0)?;
                steps += r.steps as u64;
                pressure += r.pressure_iterations;
                divergence += r.divergence_iterations;
                stages.add(&r.times);
            }
            let ms = start.elapsed().as_secs_f64() * 1e3;
            let per_step = |n: u64| n as f64 / steps.max(1) as f64;
            eprintln!("  {name}: {steps} steps in {:.1} s", ms / 1e3);
            Ok(Table1Row {
                name,
                particles: sim.particles().len(),
                steps,
                ms_per_step: ms / steps.max(1) as f64,
                ms_per_frame: ms / frames as f64,
                paper_ms_per_step: paper,
                stages,
                iterations: (per_step(pressure), per_step(divergence)),
            })
        })?;
        rows.push(row);
    }
    Ok(rows)
}

/// The Table-1 rows as text.
pub fn table1_table(rows: &[Table1Row], duration: f64, threads: usize) -> String {
    let mut s = format!(
        "the paper's experiments (Table 1), first {duration} simulated s of each shipped scene, whole pipeline, {threads} threads\n"
    );
    s.push_str(
        "experiment                  particles  steps  ms/step  ms per 1/30 s  paper ms/step\n",
    );
    for r in rows {
        s.push_str(&format!(
            "{:<26}  {:>9}  {:>5}  {:>7.1}  {:>13.1}  {:>13.1}\n",
            r.name, r.particles, r.steps, r.ms_per_step, r.ms_per_frame, r.paper_ms_per_step
        ));
    }
    s.push_str("where a step's time goes (ms per step; stats.jsonl's stage_ms), and the pressure solve's iterations
");
    s.push_str("experiment                  neighbours  density   heat  topology    sph  shape matching  integrate  iterations
");
    for r in rows {
        let t = &r.stages;
        let ms = |v: f64| 1e3 * v / r.steps.max(1) as f64;
        s.push_str(&format!(
            "{:<26}  {:>10.2}  {:>7.2}  {:>5.2}  {:>8.2}  {:>5.2}  {:>14.2}  {:>9.2}  {:>5.1} + {:.1}\n",
            r.name,
            ms(t.neighbours),
            ms(t.density),
            ms(t.heat),
            ms(t.topology),
            ms(t.sph),
            ms(t.shape_matching),
            ms(t.integrate),
            r.iterations.0,
            r.iterations.1
        ));
    }
    s
}

/// One row of the surface table: one experiment's surfaces at one cube size.
#[derive(Clone, Debug)]
pub struct SurfaceRow {
    pub name: &'static str,
    pub particles: usize,
    /// Marching-cubes edge (× particle radius).
    pub cube_size: f32,
    /// Both parts' reconstruction and smoothing (no file written), ms,
    /// median.
    pub ms: f64,
    pub triangles: usize,
    pub paper_ms: f64,
}

/// Cube sizes the surface table times (× particle radius; 0.75 is the
/// default, `SurfaceSettings`).
pub const SURFACE_CUBES: [f32; 3] = [0.5, 0.75, 1.0];

/// The surfaces of each of [`TABLE1_SCENES`] after `duration` simulated
/// seconds, at each of [`SURFACE_CUBES`], median of `runs`.
pub fn surface_cost(duration: f64, runs: usize, threads: usize) -> Result<Vec<SurfaceRow>, Error> {
    let pool = pool(threads)?;
    let mut rows = Vec::new();
    for (name, text, _, paper_ms) in TABLE1_SCENES {
        let (src, resolved) = resolved(name, text.to_string())?;
        let settings = resolved.file.output.surface.clone();
        let radius = resolved.setup.params.particle_radius;
        pool.install(|| -> Result<(), Error> {
            let mut sim = scene::build(&resolved, &src)?;
            let frames = (duration * 30.0).ceil().max(1.0) as usize;
            for _ in 0..frames {
                sim.advance(1.0 / 30.0)?;
            }
            let p = sim.particles();
            let (liquid, solid) = crate::surface::split(&p.x, &p.beta);
            for cube_size in SURFACE_CUBES {
                let s = crate::surface::SurfaceSettings {
                    cube_size,
                    ..settings.clone()
                };
                let mut times = Vec::new();
                let mut triangles = 0;
                for _ in 0..runs.max(1) {
                    let start = Instant::now();
                    triangles = 0;
                    for part in [&liquid, &solid] {
                        let mesh = crate::surface::reconstruct(part, radius, &s).map_err(Error)?;
                        triangles += mesh.triangles.len();
                    }
                    times.push(start.elapsed().as_secs_f64() * 1e3);
                }
                times.sort_by(f64::total_cmp);
                eprintln!(
                    "  {name}, cube {cube_size}: {:.1} ms",
                    times[times.len() / 2]
                );
                rows.push(SurfaceRow {
                    name,
                    particles: p.len(),
                    cube_size,
                    ms: times[times.len() / 2],
                    triangles,
                    paper_ms,
                });
            }
            Ok(())
        })?;
    }
    Ok(rows)
}

/// The surface rows as text.
pub fn surface_table(rows: &[SurfaceRow], duration: f64, threads: usize) -> String {
    let mut s = format!(
        "surface meshes of the liquid and the solid (splashsurf_lib, smoothed; no file written) of the paper's experiments at {duration} simulated s, {threads} threads, median\n"
    );
    s.push_str("experiment                  particles  cube (r)  ms/frame  triangles  paper rendering ms\n");
    for r in rows {
        s.push_str(&format!(
            "{:<26}  {:>9}  {:>8.2}  {:>8.1}  {:>9}  {:>18.1}\n",
            r.name, r.particles, r.cube_size, r.ms, r.triangles, r.paper_ms
        ));
    }
    s
}

/// One row of the melt-event table.
#[derive(Clone, Debug)]
pub struct MeltRow {
    pub particles: usize,
    /// The clusters: layers of tets `n`, largest size, mean size.
    pub depth: u32,
    pub cluster_max: u32,
    pub mean_cluster: f64,
    /// One melt's local update at a top corner and at a top face's centre
    /// (µs, median), and the elements each touched.
    pub corner_us: f64,
    pub face_us: f64,
    pub corner_work: u64,
    pub face_work: u64,
    /// A global pass that relabels every solid particle's piece (union–find
    /// over all tets, the approach of Uchida et al. 2010), µs, median.
    pub global_us: f64,
}

/// The cost of one melt event in an ice cube of about `particles`
/// particles with clusters of `depth` layers and at most `cluster_max`
/// particles, against a global relabelling pass, median of `runs` (the
/// events melt one after another from one copy of the solid).
pub fn melt_cost(
    particles: usize,
    runs: usize,
    depth: u32,
    cluster_max: u32,
) -> Result<MeltRow, Error> {
    let r = 0.005_f64;
    let n = (particles as f64).cbrt().round().max(4.0);
    let a = n * 2.0 * r;
    let text = format!(
        "[simulation]\nparticle_radius = {r}\n[container]\nmin = [0.0, 0.0, 0.0]\nmax = [{c}, {c}, {c}]\n[materials.water]\ncluster_depth = {depth}\ncluster_max = {cluster_max}\n[[solid]]\nbox = {{ min = [0.0, 0.0, 0.0], max = [{a}, {a}, {a}] }}\n",
        c = a + 0.05
    );
    let (src, resolved) = resolved("<bench melt>", text)?;
    let sim = scene::build_with(&resolved, &src, None)?;
    let p = sim.particles();
    let top = p.x.iter().map(|x| x.y).fold(f32::MIN, f32::max);
    // The particle of the top face nearest `target` still in the solid.
    let pick = |solid: &floe_core::bench::Solid, target: glam::Vec3| {
        (0..p.len())
            .filter(|&i| (p.x[i].y - top).abs() < 1e-6 && !solid.tets_of(i).is_empty())
            .min_by(|&i, &j| {
                (p.x[i] - target)
                    .length()
                    .total_cmp(&(p.x[j] - target).length())
            })
            .unwrap() as u32
    };
    // Events far apart on the top face of one copy of the solid (warmed by
    // a melt at the bottom): the four corners, and four points a quarter
    // of the way in (face-centre-like: a full neighbourhood on the face).
    let a = a as f32;
    let corners = [(0.0, 0.0), (a, 0.0), (0.0, a), (a, a)];
    let inner = [(0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)];
    let mut solid = floe_core::bench::solid(&sim).clone();
    solid.remove(p.into(), &sim.params().materials, &[0]);
    let mut time = |points: &[(f32, f32)], scale: f32| -> (f64, u64) {
        let mut samples = Vec::new();
        let mut work = Vec::new();
        for _ in 0..runs.max(1).div_ceil(points.len()) {
            for &(x, z) in points {
                let i = pick(&solid, glam::Vec3::new(x * scale, top, z * scale));
                let start = Instant::now();
                let change = solid.remove(p.into(), &sim.params().materials, &[i]);
                samples.push(start.elapsed().as_secs_f64() * 1e6);
                work.push(change.work as f64);
                // Nothing is put back: the next round melts next to it.
            }
        }
        (median(samples), median(work) as u64)
    };
    let (corner_us, corner_work) = time(&corners, 1.0);
    let (face_us, face_work) = time(&inner, a);
    Ok(MeltRow {
        particles: p.len(),
        depth,
        cluster_max,
        mean_cluster: floe_core::bench::solid(&sim).mean_cluster_size(),
        corner_us,
        face_us,
        corner_work,
        face_work,
        global_us: global_relabel_us(&sim, runs),
    })
}

/// Median µs of a global pass relabelling every solid particle's piece.
fn global_relabel_us(sim: &Simulation, runs: usize) -> f64 {
    let mut samples = Vec::new();
    for _ in 0..runs.max(1) {
        let start = Instant::now();
        std::hint::black_box(floe_core::bench::solid(sim).pieces(sim.particles().len()));
        samples.push(start.elapsed().as_secs_f64() * 1e6);
    }
    median(samples)
}

/// The melt-event rows as text.
pub fn melt_table(rows: &[MeltRow]) -> String {
    let mut s =
        String::from("one melt event's local update, 1 thread, median of runs (cluster_min 8)\n");
    s.push_str("particles  n  max  mean size  corner µs  (elements)  face centre µs  (elements)  global relabel µs  global / face\n");
    for r in rows {
        s.push_str(&format!(
            "{:>9}  {}  {:>4}  {:>9.1}  {:>9.0}  {:>10}  {:>14.0}  {:>10}  {:>17.0}  {:>13.1}\n",
            r.particles,
            r.depth,
            r.cluster_max,
            r.mean_cluster,
            r.corner_us,
            r.corner_work,
            r.face_us,
            r.face_work,
            r.global_us,
            r.global_us / r.face_us
        ));
    }
    s
}

/// A shipped melting cube's frames against global relabels.
#[derive(Clone, Debug)]
pub struct FrameEventsRow {
    pub particles: usize,
    /// Frames run, and those in which something melted or froze.
    pub frames: usize,
    pub frames_with_events: usize,
    /// Events (melted + frozen) in the busiest frame.
    pub most_events: u64,
    /// Wall time of the solid's changes in a frame with events: median and
    /// largest (µs).
    pub median_us: f64,
    pub max_us: f64,
    /// One global relabel of the cube's solid at the end (µs, median).
    pub global_us: f64,
}

/// Run `scenes/melting_cube.toml` for `duration` simulated seconds on
/// `threads` threads and time the solid's changes frame by frame.
pub fn frame_events(duration: f64, threads: usize) -> Result<FrameEventsRow, Error> {
    let (src, resolved) = resolved(
        "scenes/melting_cube.toml",
        include_str!("../scenes/melting_cube.toml").to_string(),
    )?;
    pool(threads)?.install(|| {
        let mut sim = scene::build(&resolved, &src)?;
        let frames = (duration * 30.0).ceil().max(1.0) as usize;
        let (mut times, mut most) = (Vec::new(), 0);
        for _ in 0..frames {
            let r = sim.advance(1.0 / 30.0)?;
            if r.melted + r.frozen > 0 {
                times.push(r.times.topology * 1e6);
                most = most.max(r.melted + r.frozen);
            }
        }
        let max_us = times.iter().copied().fold(0.0, f64::max);
        Ok(FrameEventsRow {
            particles: sim.particles().len(),
            frames,
            frames_with_events: times.len(),
            most_events: most,
            median_us: if times.is_empty() { 0.0 } else { median(times) },
            max_us,
            global_us: global_relabel_us(&sim, 21),
        })
    })
}

/// The frame-events row as text.
pub fn frame_events_table(r: &FrameEventsRow, threads: usize) -> String {
    format!(
        "the melting cube ({} particles, {threads} threads): {} of {} frames melt or freeze something (at most {} events); \
         the solid's changes take {:.0} µs per such frame (median), {:.0} µs at most; one global relabel {:.0} µs\n",
        r.particles, r.frames_with_events, r.frames, r.most_events, r.median_us, r.max_us, r.global_us
    )
}
