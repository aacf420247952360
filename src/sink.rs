//! Outputs as sinks: the frame loop hands every frame to the sinks the run
//! asked for (VTU frames with their series file, PLY frames, surface
//! meshes, the stats line), each of which writes it its own way, and
//! finishes them however the run ends. [`Outputs`] is the set a scene's
//! `[output]` asks for; `floe run` and `floe serve --out` both write
//! through it (`run.rs`'s `Recorder`). (Pictures are made afterwards from
//! the frames, `post.rs`.) Every file goes through the output folder
//! ([`crate::io::out_dir`]), which lists it as floe's.

use crate::io::{self, out_dir::OutDir, stats::FrameStats};
use crate::scene::{Format, SceneFile};
use crate::surface::{self, MeshFormat, SurfaceSettings};
use floe_core::{Particles, Vec3};
use std::collections::{BTreeMap, VecDeque};
use std::io::Write;
use std::path::PathBuf;
use std::sync::{mpsc, Arc, Mutex};

/// One frame, as every sink sees it.
pub struct Frame<'a> {
    pub index: u32,
    /// Simulated time (s).
    pub time: f64,
    pub particles: &'a Particles,
    /// Each particle's piece of the solid (−1: none).
    pub piece: &'a [i32],
    pub stats: &'a FrameStats,
}

/// An error of a sink: the file it could not write, and why.
pub type SinkError = (PathBuf, std::io::Error);

/// Where frames go. An error names the file it could not write. (`Send`:
/// the viewer's run writes from a thread of its own.)
pub trait Sink: Send {
    fn frame(&mut self, frame: &Frame) -> Result<(), SinkError>;
    /// Write what is still in hand (at the end of a run, or when it stops).
    fn finish(&mut self) -> Result<(), SinkError> {
        Ok(())
    }
}

/// The frame file `frames/frame_NNNNN.<ext>` of frame `index`.
pub fn frame_file(index: u32, ext: &str) -> String {
    format!("frames/frame_{index:05}.{ext}")
}

/// The series file of the `.vtu` frames.
pub const SERIES: &str = "frames.pvd";
/// The stats, a line per frame.
pub const STATS: &str = "stats.jsonl";

/// The files a run of `file` writes for frame `index` (its outputs' names,
/// which the run reserves ahead, [`OutDir::reserve_frames`]).
pub fn frame_files(file: &SceneFile, index: u32, names: &mut Vec<String>) {
    for format in &file.output.format {
        names.push(match format {
            Format::Vtu => frame_file(index, "vtu"),
            Format::Ply => frame_file(index, "ply"),
        });
    }
    let surface = &file.output.surface;
    if surface.enabled {
        for part in ["liquid", "solid"] {
            for &format in &surface.format {
                names.push(surface_file(part, index, format));
            }
        }
    }
}

/// The sinks a scene's `[output]` section asks for, in the order they
/// take a frame: VTU frames (and their series), PLY frames, the surface
/// meshes, then the stats line (last: with surfaces on, its line waits for
/// their `surface_ms`). `floe run` and `floe serve --out` both write
/// through this one set, so that they write the same files.
pub struct Outputs {
    sinks: Vec<Box<dyn Sink>>,
}

impl Outputs {
    /// Open the sinks of `file`'s `[output]` in `out`: the VTU series
    /// starts with `series` (a resumed run's frames so far), the surfaces
    /// of particles of radius `radius` (m) are made on `pool`.
    pub fn open(
        out: &OutDir,
        file: &SceneFile,
        radius: f32,
        series: Vec<(f64, String)>,
        pool: Arc<rayon::ThreadPool>,
    ) -> Result<Self, SinkError> {
        let formats = &file.output.format;
        let mut sinks: Vec<Box<dyn Sink>> = Vec::new();
        if formats.contains(&Format::Vtu) {
            sinks.push(Box::new(Vtu::new(out, series)));
        }
        if formats.contains(&Format::Ply) {
            sinks.push(Box::new(Ply::new(out)));
        }
        let surface = &file.output.surface;
        let times = surface.enabled.then(SurfaceTimes::default);
        if let Some(times) = &times {
            sinks.push(Box::new(Surface::new(
                out,
                radius,
                surface.clone(),
                pool,
                times.clone(),
            )));
        }
        sinks.push(Box::new(Stats::open(out, times)?));
        Ok(Self { sinks })
    }

    /// Hand `frame` to every sink, in order; the first error stops it.
    pub fn frame(&mut self, frame: &Frame) -> Result<(), SinkError> {
        self.sinks.iter_mut().try_for_each(|s| s.frame(frame))
    }

    /// Finish every sink (each, even after one fails); the first error.
    pub fn finish(&mut self) -> Result<(), SinkError> {
        let mut first = Ok(());
        for s in &mut self.sinks {
            let done = s.finish();
            if first.is_ok() {
                first = done;
            }
        }
        first
    }
}

/// `frames/frame_NNNNN.vtu` and the series `frames.pvd` that lists them.
pub struct Vtu {
    out: OutDir,
    series: Vec<(f64, String)>,
}

impl Vtu {
    /// A VTU sink writing into `out`, its series starting with `series`
    /// (the frames of a run it goes on with).
    pub fn new(out: &OutDir, series: Vec<(f64, String)>) -> Self {
        Self {
            out: out.clone(),
            series,
        }
    }
}

impl Sink for Vtu {
    fn frame(&mut self, f: &Frame) -> Result<(), SinkError> {
        let rel = frame_file(f.index, "vtu");
        self.out
            .write(&rel, |w| io::vtu::write_frame_to(w, f.particles, f.piece))?;
        self.series.push((f.time, rel));
        self.out
            .write(SERIES, |w| io::vtu::write_pvd_to(w, &self.series))
    }
}

/// `frames/frame_NNNNN.ply`.
pub struct Ply {
    out: OutDir,
}

impl Ply {
    pub fn new(out: &OutDir) -> Self {
        Self { out: out.clone() }
    }
}

impl Sink for Ply {
    fn frame(&mut self, f: &Frame) -> Result<(), SinkError> {
        self.out.write(&frame_file(f.index, "ply"), |w| {
            io::ply::write_frame_to(w, f.particles, f.piece)
        })
    }
}

/// The surfaces' wall time (ms) of each frame, from the surface sink's
/// worker to the stats sink.
pub type SurfaceTimes = Arc<Mutex<BTreeMap<u32, f64>>>;

/// `stats.jsonl`, a line appended per frame. With surfaces on, a frame's
/// line waits until its surfaces are made, to carry their `surface_ms`;
/// lines are written in frame order.
pub struct Stats {
    path: PathBuf,
    file: std::fs::File,
    surfaces: Option<SurfaceTimes>,
    waiting: VecDeque<FrameStats>,
}

impl Stats {
    /// Append to `out/stats.jsonl` (created when missing).
    pub fn open(out: &OutDir, surfaces: Option<SurfaceTimes>) -> Result<Self, SinkError> {
        let path = out.path(STATS);
        let file = out.append(STATS)?;
        Ok(Self {
            path,
            file,
            surfaces,
            waiting: VecDeque::new(),
        })
    }

    /// Write the waiting lines whose surfaces are done (all of them when
    /// `all`).
    fn flush(&mut self, all: bool) -> Result<(), SinkError> {
        while let Some(next) = self.waiting.front() {
            let ms = match &self.surfaces {
                Some(t) => {
                    let done = t
                        .lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .remove(&next.frame);
                    if done.is_none() && !all {
                        break;
                    }
                    done
                }
                None => None,
            };
            let mut line = self.waiting.pop_front().expect("a waiting line");
            line.surface_ms = ms;
            let text = format!("{}\n", line.to_line());
            self.file
                .write_all(text.as_bytes())
                .and_then(|_| self.file.flush())
                .map_err(|e| (self.path.clone(), e))?;
        }
        Ok(())
    }
}

impl Sink for Stats {
    fn frame(&mut self, f: &Frame) -> Result<(), SinkError> {
        self.waiting.push_back(f.stats.clone());
        self.flush(false)
    }

    fn finish(&mut self) -> Result<(), SinkError> {
        self.flush(true)
    }
}

/// A frame for the surface worker: its number, positions and β.
type SurfaceJob = (u32, Vec<Vec3>, Vec<f32>);

/// `surfaces/liquid_NNNNN.<ext>` and `surfaces/solid_NNNNN.<ext>`: the
/// surface meshes of the liquid and of the solid ([`crate::surface`]),
/// made on a thread of their own while the next frame is simulated: the
/// step's threads only copy the positions. At most one frame waits
/// behind the one being made (a slow surface slows the run down rather
/// than piling up copies). The reconstruction runs on the run's worker
/// threads (`pool`), so `--threads` holds for it too.
pub struct Surface {
    jobs: Option<mpsc::SyncSender<SurfaceJob>>,
    errors: mpsc::Receiver<SinkError>,
    worker: Option<std::thread::JoinHandle<()>>,
}

impl Surface {
    /// A surface sink writing into `out/surfaces` for particles of radius
    /// `radius` (m); each frame's time goes into `times`.
    pub fn new(
        out: &OutDir,
        radius: f32,
        settings: SurfaceSettings,
        pool: Arc<rayon::ThreadPool>,
        times: SurfaceTimes,
    ) -> Self {
        let (jobs, inbox) = mpsc::sync_channel::<SurfaceJob>(1);
        let (report, errors) = mpsc::channel();
        let out = out.clone();
        let worker = std::thread::spawn(move || {
            for (index, x, beta) in inbox {
                let made = pool.install(|| {
                    let put: Put = &|rel, f| out.write(rel, f);
                    write_surfaces(put, index, &x, &beta, radius, &settings)
                });
                match made {
                    Ok(ms) => {
                        times
                            .lock()
                            .unwrap_or_else(|e| e.into_inner())
                            .insert(index, ms);
                    }
                    Err(e) => {
                        let _ = report.send(e);
                        break;
                    }
                }
            }
        });
        Self {
            jobs: Some(jobs),
            errors,
            worker: Some(worker),
        }
    }
}

impl Sink for Surface {
    fn frame(&mut self, f: &Frame) -> Result<(), SinkError> {
        if let Ok(e) = self.errors.try_recv() {
            return Err(e);
        }
        let p = f.particles;
        let mut job = (f.index, p.x.clone(), p.beta.clone());
        while let Some(jobs) = &self.jobs {
            match jobs.try_send(job) {
                Ok(()) => break,
                Err(mpsc::TrySendError::Full(back)) => {
                    job = back;
                    help_the_pool();
                }
                // The worker stopped: its error says why.
                Err(mpsc::TrySendError::Disconnected(_)) => return self.finish(),
            }
        }
        Ok(())
    }

    fn finish(&mut self) -> Result<(), SinkError> {
        self.jobs = None;
        if let Some(worker) = self.worker.take() {
            while !worker.is_finished() {
                help_the_pool();
            }
            let _ = worker.join();
        }
        match self.errors.try_recv() {
            Ok(e) => Err(e),
            Err(_) => Ok(()),
        }
    }
}

/// Wait a moment without holding up the pool: the frame loop runs on one
/// of the pool's threads, which the surfaces' work may need (with
/// `--threads 1`, it is the only one), so it runs pool work meanwhile.
fn help_the_pool() {
    if rayon::yield_now() != Some(rayon::Yield::Executed) {
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
}

/// The surface file `surfaces/<part>_NNNNN.<ext>` of frame `index`.
pub fn surface_file(part: &str, index: u32, format: MeshFormat) -> String {
    format!("surfaces/{part}_{index:05}.{}", format.extension())
}

/// How a file is written: `put(rel, write)` writes the file `rel`
/// (relative to the output folder) with `write`, straight into the
/// folder (a run: [`OutDir::write`]) or into a staging folder swapped in
/// at the end (`floe surface`: `Batch::write`).
pub type Put<'a> = &'a dyn Fn(
    &str,
    &mut dyn FnMut(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), SinkError>;

/// The frame of a file name floe writes into `surfaces/`, or `None`.
pub fn surface_frame(name: &str) -> Option<u32> {
    let (stem, ext) = name.rsplit_once('.')?;
    if !["obj", "ply", "vtu"].contains(&ext) {
        return None;
    }
    let n = stem
        .strip_prefix("liquid_")
        .or_else(|| stem.strip_prefix("solid_"))?;
    (n.len() == 5).then(|| n.parse().ok()).flatten()
}

/// Reconstruct and write the liquid's and the solid's surfaces of one
/// frame (positions `x`, blend weights `beta`) in every format asked for;
/// returns the wall time (ms), reconstruction and writing together.
pub fn write_surfaces(
    put: Put,
    index: u32,
    x: &[floe_core::Vec3],
    beta: &[f32],
    radius: f32,
    settings: &SurfaceSettings,
) -> Result<f64, SinkError> {
    let start = std::time::Instant::now();
    let (liquid, solid) = surface::split(x, beta);
    for (part, points) in [("liquid", liquid), ("solid", solid)] {
        let mesh = surface::reconstruct(&points, radius, settings).map_err(|e| {
            let rel = surface_file(part, index, settings.format[0]);
            (PathBuf::from(rel), std::io::Error::other(e))
        })?;
        for &format in &settings.format {
            put(&surface_file(part, index, format), &mut |w| match format {
                MeshFormat::Obj => io::obj::write_mesh_to(w, &mesh),
                MeshFormat::Ply => io::ply::write_mesh_to(w, &mesh),
                MeshFormat::Vtu => io::vtu::write_mesh_to(w, &mesh),
            })?;
        }
    }
    Ok(start.elapsed().as_secs_f64() * 1e3)
}
