//! `--fine`: the experiment's own dam-break column (Martin & Moyce, a =
//! 0.057 m, quasi-2D as in the tests) run once at each of a few fine
//! particle radii, to see where the solver holds.

use super::{column_in_tank, pool, resolved};
use crate::error::Error;
use crate::scene;
use std::time::Instant;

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
