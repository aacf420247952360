//! The surface table: the surface meshes of the liquid and the solid of
//! the paper's experiments at a few marching-cubes sizes (no file
//! written).

use super::{pool, resolved, TABLE1_SCENES};
use crate::error::Error;
use crate::scene;
use std::time::Instant;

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
