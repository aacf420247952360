//! The melt and events tables: one melt event's local update against a
//! global relabelling of the solid's pieces, and the solid's changes frame
//! by frame in the shipped melting cube.

use super::{median, pool, resolved, BenchOptions};
use crate::error::Error;
use crate::scene;
use floe_core::Simulation;
use std::time::Instant;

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
        include_str!("../../scenes/melting_cube.toml").to_string(),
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

/// The melt table for `opts`: default clusters at every size; deep ones
/// (n = 1..4, up to 1000 particles) at the smallest.
pub fn melt_report(opts: &BenchOptions) -> Result<String, Error> {
    let runs = opts.runs.max(5);
    let mut rows = opts
        .sizes
        .iter()
        .map(|&size| melt_cost(size, runs, 2, 64))
        .collect::<Result<Vec<_>, _>>()?;
    if let Some(&size) = opts.sizes.iter().min() {
        for depth in 1..=4 {
            rows.push(melt_cost(size, runs, depth, 1000)?);
        }
    }
    Ok(melt_table(&rows))
}
