//! The heat table: the heat stage's cost per particle-step on a
//! thermal-only cube (no motion: after the first step a step is the heat
//! stage alone).

use super::{median, pool, resolved, thread_count, BenchOptions};
use crate::error::Error;
use crate::scene;
use std::time::Instant;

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

/// The heat table for `opts`: a row per size, each of `runs` runs of
/// enough steps to time (fewer at larger sizes).
pub fn heat_report(opts: &BenchOptions) -> Result<String, Error> {
    let threads = thread_count(opts.threads);
    let mut s = format!(
        "\nheat stage (conduction, air, hot floor; thermal-only cube), median of {} runs\n",
        opts.runs
    );
    s.push_str("particles  threads  ns per particle-step\n");
    for &size in &opts.sizes {
        let steps = (2_000_000 / size.max(1)).clamp(5, 200);
        let (n, ns) = heat_cost(size, opts.runs, steps, opts.threads)?;
        s.push_str(&format!("{n:>9}  {threads:>7}  {ns:>20.1}\n"));
    }
    Ok(s)
}
