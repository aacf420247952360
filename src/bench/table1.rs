//! The paper's experiments (Table 1) as shipped in `scenes/`: the whole
//! pipeline's time per step and where it goes, stage by stage.

use super::{pool, resolved};
use crate::error::Error;
use crate::scene;
use std::time::Instant;

/// The paper's experiments (Table 1) as shipped in `scenes/`: name, file
/// text, the paper's simulation time per step and its rendering time per
/// frame (surface extraction included), ms.
pub const TABLE1_SCENES: [(&str, &str, f64, f64); 4] = [
    (
        "1: melting cube",
        include_str!("../../scenes/melting_cube.toml"),
        17.8,
        11.4,
    ),
    (
        "2: cube in warm water",
        include_str!("../../scenes/cube_in_warm_water.toml"),
        47.1,
        12.8,
    ),
    (
        "2: water freezing on cube",
        include_str!("../../scenes/water_freezing_on_cube.toml"),
        47.1,
        12.8,
    ),
    (
        "3: drop on cube",
        include_str!("../../scenes/drop_on_cube.toml"),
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
