//! `--scene FILE`: one scene timed as it is, each run a JSON line, for a
//! side by side with another program (`benches/splishsplash/`).

use super::{pool, BenchError};
use crate::error::Error;
use crate::scene::{self, Source};
use floe_core::Simulation;
use std::path::Path;
use std::time::Instant;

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
    path: &Path,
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
                let frames = (duration * rate).round().max(1.0) as u64;
                let iterations = match dt {
                    None => by_frames(&mut sim, &mut run, frames, rate)?,
                    Some(dt) => by_fixed_steps(&mut sim, &mut run, (frames, rate), dt, path)?,
                };
                let steps = run.steps.max(1) as f64;
                run.ms_per_step = run.wall_s * 1e3 / steps;
                run.s_per_simulated_s = run.wall_s / duration;
                run.pressure_iterations = iterations.0 as f64 / steps;
                run.divergence_iterations = iterations.1 as f64 / steps;
                Ok(run)
            })
        })
        .collect()
}

/// `frames` frames of 1/`rate` s by the scene's own time step, timed into
/// `run`; the pressure and divergence iterations, summed.
fn by_frames(
    sim: &mut Simulation,
    run: &mut SceneRun,
    frames: u64,
    rate: f64,
) -> Result<(u64, u64), Error> {
    let (mut pressure, mut divergence) = (0u64, 0u64);
    for f in 1..=frames {
        let start = Instant::now();
        let r = sim.advance(1.0 / rate)?;
        run.wall_s += start.elapsed().as_secs_f64();
        run.steps += r.steps as u64;
        pressure += r.pressure_iterations;
        divergence += r.divergence_iterations;
        run.max_speed
            .push((f as f64 / rate, sim.measure().max_speed));
    }
    Ok((pressure, divergence))
}

/// Steps of exactly `dt` (s) over the `frames` frames of 1/`rate` s,
/// timed into `run` (the fastest particle at the step nearest each frame
/// time); the pressure and divergence iterations, summed. A step that
/// fails stops the run: a fixed step is not taken again shorter.
fn by_fixed_steps(
    sim: &mut Simulation,
    run: &mut SceneRun,
    (frames, rate): (u64, f64),
    dt: f64,
    path: &Path,
) -> Result<(u64, u64), Error> {
    let (mut pressure, mut divergence) = (0u64, 0u64);
    let steps = (run.simulated_s / dt).round().max(1.0) as u64;
    let mut next = 1;
    for k in 1..=steps {
        let start = Instant::now();
        let r = floe_core::bench::step(sim, dt as f32);
        run.wall_s += start.elapsed().as_secs_f64();
        if r.rejected || r.non_finite {
            return Err(BenchError::FixedStep {
                scene: path.to_path_buf(),
                step: k,
                dt,
                rejected: r.rejected,
            }
            .into());
        }
        run.steps += 1;
        pressure += r.solver.pressure_iterations as u64;
        divergence += r.solver.divergence_iterations as u64;
        let t = k as f64 * dt;
        if next <= frames && (t - next as f64 / rate).abs() <= 0.5 * dt {
            run.max_speed.push((t, sim.measure().max_speed));
            next += 1;
        }
    }
    Ok((pressure, divergence))
}
