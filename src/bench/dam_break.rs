//! The dam-break table: the classic DFSPH benchmark, a water column
//! `a × 2a × a` at the end of a `4a × 2.5a × a` closed tank, particle
//! radius 0.025 m, sized so that the column holds about the requested
//! number of particles. Each size runs `runs` times from the start for
//! `duration` simulated seconds; the table gives medians.

use super::{column_in_tank, median, peak_memory, pool, reset_peak_memory, resolved, BenchOptions};
use crate::error::Error;
use crate::scene;
use floe_core::Simulation;
use std::time::Instant;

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

/// The rows as a text table.
pub fn dam_break_table(rows: &[BenchRow], opts: &BenchOptions) -> String {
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
