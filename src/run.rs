//! `floe run`: the frame loop around the engine — overrides, output folder,
//! frames, series file, stats and progress.

use crate::io::{self, stats::FrameStats};
use crate::scene::{self, SceneError, Source};
use floe_core::Simulation;
use indicatif::{ProgressBar, ProgressStyle};
use std::fmt;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// An error of the command line program: a message that says what to fix.
#[derive(Debug)]
pub struct Error(pub String);

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Error {}

impl From<floe_core::Unstable> for Error {
    fn from(e: floe_core::Unstable) -> Self {
        Error(e.to_string())
    }
}

impl From<SceneError> for Error {
    fn from(e: SceneError) -> Self {
        Error(e.to_string())
    }
}

/// What `floe run` was asked to do.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Scene file; `None` runs the embedded default scene.
    pub scene: Option<PathBuf>,
    /// Output folder; default `./out/<scene stem>`.
    pub out: Option<PathBuf>,
    pub frames: Option<u32>,
    pub threads: Option<usize>,
    pub formats: Option<Vec<String>>,
    /// No progress output at all (tests).
    pub quiet: bool,
}

/// What a finished run produced.
#[derive(Clone, Debug)]
pub struct RunSummary {
    pub out: PathBuf,
    pub frames_written: u32,
    pub particles: usize,
    pub steps: u64,
    pub wall_s: f64,
}

/// Memory the machine can give this process (bytes): `MemAvailable` of
/// /proc/meminfo, or 8 GiB where that cannot be read.
pub fn available_memory() -> u64 {
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|s| {
            let line = s.lines().find(|l| l.starts_with("MemAvailable:"))?;
            let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
            Some(kb * 1024)
        })
        .unwrap_or(8 << 30)
}

/// Load, override and resolve the scene of `opts`.
pub fn resolve_scene(opts: &RunOptions) -> Result<(Source, scene::SceneFile), Error> {
    let src = match &opts.scene {
        Some(p) => Source::read(p)?,
        None => Source::default_scene(),
    };
    let mut parsed = scene::parse(&src.text, &src.file)?;
    if let Some(f) = opts.frames {
        parsed.simulation.frames = f;
    }
    if let Some(t) = opts.threads {
        parsed.simulation.threads = t;
    }
    if let Some(f) = &opts.formats {
        if let Some(bad) = f.iter().find(|x| *x != "vtu" && *x != "ply") {
            return Err(Error(format!("--format: unknown output format \"{bad}\": use vtu and/or ply, e.g. --format vtu,ply")));
        }
        parsed.output.format = f.clone();
    }
    let resolved = scene::resolve(parsed, &src, available_memory())?;
    Ok((src, resolved))
}

fn io_error(what: &str, path: &Path, e: std::io::Error) -> Error {
    Error(format!(
        "cannot write {what} {}: {e} (choose a writable folder with --out)",
        path.display()
    ))
}

/// Run a scene to the end, writing every frame.
pub fn run(opts: &RunOptions) -> Result<RunSummary, Error> {
    let (src, resolved) = resolve_scene(opts)?;
    let out = opts
        .out
        .clone()
        .unwrap_or_else(|| scene::default_out_dir(opts.scene.as_deref()));
    let frames_dir = out.join("frames");
    std::fs::create_dir_all(&frames_dir)
        .map_err(|e| io_error("the output folder", &frames_dir, e))?;
    remove_stale_outputs(&out);
    let scene_copy = out.join("scene.toml");
    let text = scene::to_toml(&resolved);
    io::write_atomic(&scene_copy, |w| w.write_all(text.as_bytes()))
        .map_err(|e| io_error("the resolved scene", &scene_copy, e))?;

    let threads = resolved.simulation.threads;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error(format!("cannot start {threads} worker threads: {e}")))?;
    pool.install(|| {
        let settle = scene::settle_time(&resolved);
        if settle > 0.0 && !opts.quiet {
            eprintln!("settling the liquid for {settle} s (simulated) before the run starts");
        }
        // A line per tenth of the settling, with the time left.
        let start = std::time::Instant::now();
        let mut told = 0;
        let mut progress = |t: f64| {
            let tenth = (10.0 * t / settle).floor() as i32;
            if !opts.quiet && tenth > told && t < settle {
                told = tenth;
                let left = start.elapsed().as_secs_f64() * (settle - t) / t;
                eprintln!("settling: {t:.2} of {settle} s, about {left:.0} s left");
            }
        };
        let mut sim = scene::build_with(&resolved, &src, Some(&mut progress))?;
        frame_loop(&mut sim, &resolved, &out, opts.quiet)
    })
}

/// Remove frames and stats of an earlier run in the same folder, so that a
/// shorter run does not leave stale frames behind.
fn remove_stale_outputs(out: &Path) {
    if let Ok(entries) = std::fs::read_dir(out.join("frames")) {
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with("frame_") && (name.ends_with(".vtu") || name.ends_with(".ply")) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
    let _ = std::fs::remove_file(out.join("stats.jsonl"));
    let _ = std::fs::remove_file(out.join("frames.pvd"));
}

struct Writer<'a> {
    out: &'a Path,
    vtu: bool,
    ply: bool,
    series: Vec<(f64, String)>,
    stats: String,
    /// Each particle's piece of the solid, for the frame being written.
    piece: Vec<i32>,
}

impl Writer<'_> {
    fn frame(
        &mut self,
        sim: &mut Simulation,
        frame: u32,
        time: f64,
        stats: FrameStats,
    ) -> Result<(), Error> {
        let p = &sim.particles;
        sim.solid.piece_labels(p.len(), &mut self.piece);
        if self.vtu {
            let rel = format!("frames/frame_{frame:05}.vtu");
            let path = self.out.join(&rel);
            io::vtu::write_frame(&path, p, &self.piece).map_err(|e| io_error("frame", &path, e))?;
            self.series.push((time, rel));
            let pvd = self.out.join("frames.pvd");
            io::vtu::write_pvd(&pvd, &self.series)
                .map_err(|e| io_error("the series file", &pvd, e))?;
        }
        if self.ply {
            let path = self.out.join(format!("frames/frame_{frame:05}.ply"));
            io::ply::write_frame(&path, p, &self.piece).map_err(|e| io_error("frame", &path, e))?;
        }
        self.stats.push_str(&stats.to_line());
        self.stats.push('\n');
        let path = self.out.join("stats.jsonl");
        io::write_atomic(&path, |w| w.write_all(self.stats.as_bytes()))
            .map_err(|e| io_error("stats", &path, e))
    }
}

fn frame_loop(
    sim: &mut Simulation,
    scene: &scene::SceneFile,
    out: &Path,
    quiet: bool,
) -> Result<RunSummary, Error> {
    let frames = scene.simulation.frames;
    let rate = scene.simulation.frame_rate;
    let formats = &scene.output.format;
    let mut w = Writer {
        out,
        vtu: formats.iter().any(|f| f == "vtu"),
        ply: formats.iter().any(|f| f == "ply"),
        series: Vec::new(),
        stats: String::new(),
        piece: Vec::new(),
    };
    let progress = Progress::new(frames, quiet);
    let start = Instant::now();
    let mut last = Instant::now();
    let mut report = floe_core::FrameReport::default();
    for frame in 0..=frames {
        if frame > 0 {
            report = sim.advance(1.0 / rate).map_err(|e| {
                Error(format!(
                    "{e}; frames up to {} are in {}",
                    frame - 1,
                    out.display()
                ))
            })?;
        }
        let wall_ms = last.elapsed().as_secs_f64() * 1e3;
        last = Instant::now();
        let m = sim.measure();
        let solid = sim.solid_stats();
        let per_step = |n: u64| {
            if report.steps > 0 {
                n as f64 / report.steps as f64
            } else {
                0.0
            }
        };
        let time = frame as f64 / rate;
        let stats = FrameStats {
            frame,
            time,
            steps: report.steps,
            particles: m.particles,
            liquid: m.liquid,
            solid: m.solid,
            max_speed: m.max_speed,
            mean_density_error: m.mean_density_error,
            max_density_error: m.max_density_error,
            solver_iterations: per_step(report.pressure_iterations),
            divergence_iterations: per_step(report.divergence_iterations),
            kinetic_energy: m.kinetic_energy,
            wall_ms,
            topology_ms: report.topology_s * 1e3,
            dt_min: report.min_dt,
            dt_max: report.max_dt,
            clamped: report.clamped,
            total_energy_j: m.total_energy_j,
            air_energy_j: sim.air_energy_j(),
            wall_energy_j: sim.wall_energy_j(),
            mean_temperature: m.mean_temperature,
            melted: report.melted,
            frozen: report.frozen,
            tets: solid.tets,
            clusters: solid.clusters,
            mean_cluster_size: solid.mean_cluster_size,
            solid_pieces: solid.pieces,
            contacts: report.contacts,
            retried_steps: report.retried,
        };
        w.frame(sim, frame, time, stats)?;
        progress.frame(
            frame,
            time,
            wall_ms,
            report.steps,
            start.elapsed().as_secs_f64(),
        );
    }
    progress.finish();
    Ok(RunSummary {
        out: out.to_path_buf(),
        frames_written: frames + 1,
        particles: sim.particles.len(),
        steps: sim.steps(),
        wall_s: start.elapsed().as_secs_f64(),
    })
}

/// A progress bar on a terminal, plain lines otherwise.
struct Progress {
    bar: Option<ProgressBar>,
    frames: u32,
    plain: bool,
}

impl Progress {
    fn new(frames: u32, quiet: bool) -> Self {
        let terminal = std::io::stderr().is_terminal();
        let bar = (!quiet && terminal).then(|| {
            let bar = ProgressBar::new(frames as u64);
            bar.set_style(
                ProgressStyle::with_template("{bar:30} frame {pos}/{len}  {msg}  ETA {eta}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            bar
        });
        Self {
            bar,
            frames,
            plain: !quiet && !terminal,
        }
    }

    fn frame(&self, frame: u32, time: f64, wall_ms: f64, steps: u32, elapsed: f64) {
        let ms_step = if steps > 0 {
            wall_ms / steps as f64
        } else {
            0.0
        };
        let eta = if frame > 0 {
            elapsed / frame as f64 * (self.frames - frame) as f64
        } else {
            0.0
        };
        if let Some(bar) = &self.bar {
            bar.set_position(frame as u64);
            bar.set_message(format!("t = {time:.3} s  {ms_step:.1} ms/step"));
        } else if self.plain {
            eprintln!("frame {frame}/{}  t = {time:.3} s  steps {steps}  {ms_step:.1} ms/step  ETA {eta:.0} s", self.frames);
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish();
        }
    }
}

/// `floe check`: validate a scene without running it; returns a summary.
pub fn check(path: &Path) -> Result<String, Error> {
    let opts = RunOptions {
        scene: Some(path.to_path_buf()),
        ..Default::default()
    };
    let (src, resolved) = resolve_scene(&opts)?;
    let sim = scene::build_with(&resolved, &src, None)?;
    let s = &resolved.simulation;
    let solid = sim
        .particles
        .phase
        .iter()
        .filter(|&&p| p == floe_core::Phase::Solid)
        .count();
    let stats = sim.solid_stats();
    let settle = scene::settle_time(&resolved);
    let settle = if settle > 0.0 {
        format!(", after the liquid settles for {settle} s")
    } else {
        String::new()
    };
    Ok(format!(
        "{}: ok — {} liquid and {} solid particles ({} tets, {} clusters of {:.1} on average), {} boundary particles, solver {}, {} frames at {} fps ({:.2} s simulated{settle})",
        src.file,
        sim.particles.len() - solid,
        solid,
        stats.tets,
        stats.clusters,
        stats.mean_cluster_size,
        sim.boundary.len(),
        s.solver,
        s.frames,
        s.frame_rate,
        s.frames as f64 / s.frame_rate
    ))
}
