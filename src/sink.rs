//! Outputs as sinks: the frame loop hands every frame to the sinks the run
//! asked for (VTU frames with their series file, PLY frames, surface
//! meshes, the stats line), each of which writes it its own way. Pictures
//! and the live viewer come as more sinks, without touching the loop.

use crate::io::{self, stats::FrameStats};
use crate::surface::{self, MeshFormat, SurfaceSettings};
use floe_core::Particles;
use std::cell::Cell;
use std::io::Write;
use std::path::{Path, PathBuf};

/// One frame, as every sink sees it.
pub struct Frame<'a> {
    pub index: u32,
    /// Simulated time (s).
    pub time: f64,
    pub particles: &'a Particles,
    /// Each particle's piece of the solid (−1: none).
    pub piece: &'a [i32],
    pub stats: &'a FrameStats,
    /// Set by the surface sink: its wall time for this frame (ms), which
    /// the stats sink, last, writes as `surface_ms`.
    pub surface_ms: Cell<Option<f64>>,
}

/// Where frames go. An error names the file it could not write.
pub trait Sink {
    fn frame(&mut self, frame: &Frame) -> Result<(), (PathBuf, std::io::Error)>;
}

/// `frames/frame_NNNNN.vtu` and the series `frames.pvd` that lists them.
pub struct Vtu {
    out: PathBuf,
    series: Vec<(f64, String)>,
}

impl Vtu {
    /// A VTU sink writing into `out`, its series starting with `series`
    /// (the frames of a run it goes on with).
    pub fn new(out: &Path, series: Vec<(f64, String)>) -> Self {
        Self {
            out: out.to_path_buf(),
            series,
        }
    }
}

impl Sink for Vtu {
    fn frame(&mut self, f: &Frame) -> Result<(), (PathBuf, std::io::Error)> {
        let rel = format!("frames/frame_{:05}.vtu", f.index);
        let path = self.out.join(&rel);
        io::vtu::write_frame(&path, f.particles, f.piece).map_err(|e| (path, e))?;
        self.series.push((f.time, rel));
        let pvd = self.out.join("frames.pvd");
        io::vtu::write_pvd(&pvd, &self.series).map_err(|e| (pvd, e))
    }
}

/// `frames/frame_NNNNN.ply`.
pub struct Ply {
    out: PathBuf,
}

impl Ply {
    pub fn new(out: &Path) -> Self {
        Self {
            out: out.to_path_buf(),
        }
    }
}

impl Sink for Ply {
    fn frame(&mut self, f: &Frame) -> Result<(), (PathBuf, std::io::Error)> {
        let path = self.out.join(format!("frames/frame_{:05}.ply", f.index));
        io::ply::write_frame(&path, f.particles, f.piece).map_err(|e| (path, e))
    }
}

/// `stats.jsonl`, a line appended per frame.
pub struct Stats {
    path: PathBuf,
    file: std::fs::File,
}

impl Stats {
    /// Append to `out/stats.jsonl` (created when missing).
    pub fn open(out: &Path) -> Result<Self, (PathBuf, std::io::Error)> {
        let path = out.join("stats.jsonl");
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(|e| (path.clone(), e))?;
        Ok(Self { path, file })
    }
}

impl Sink for Stats {
    fn frame(&mut self, f: &Frame) -> Result<(), (PathBuf, std::io::Error)> {
        let line = match f.surface_ms.get() {
            Some(ms) => {
                let mut stats = f.stats.clone();
                stats.surface_ms = Some(ms);
                format!("{}\n", stats.to_line())
            }
            None => format!("{}\n", f.stats.to_line()),
        };
        self.file
            .write_all(line.as_bytes())
            .and_then(|_| self.file.flush())
            .map_err(|e| (self.path.clone(), e))
    }
}

/// `surfaces/liquid_NNNNN.<ext>` and `surfaces/solid_NNNNN.<ext>`: the
/// surface meshes of the liquid and of the solid ([`crate::surface`]).
pub struct Surface {
    out: PathBuf,
    radius: f32,
    settings: SurfaceSettings,
}

impl Surface {
    /// A surface sink writing into `out/surfaces` for particles of radius
    /// `radius` (m).
    pub fn new(out: &Path, radius: f32, settings: SurfaceSettings) -> Self {
        Self {
            out: out.to_path_buf(),
            radius,
            settings,
        }
    }
}

impl Sink for Surface {
    fn frame(&mut self, f: &Frame) -> Result<(), (PathBuf, std::io::Error)> {
        let p = f.particles;
        let ms = write_surfaces(
            &self.out,
            f.index,
            &p.x,
            &p.beta,
            self.radius,
            &self.settings,
        )?;
        f.surface_ms.set(Some(ms));
        Ok(())
    }
}

/// The surface file `surfaces/<part>_NNNNN.<ext>` of frame `index`.
pub fn surface_path(out: &Path, part: &str, index: u32, format: MeshFormat) -> PathBuf {
    out.join(format!("surfaces/{part}_{index:05}.{}", format.extension()))
}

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
    out: &Path,
    index: u32,
    x: &[floe_core::Vec3],
    beta: &[f32],
    radius: f32,
    settings: &SurfaceSettings,
) -> Result<f64, (PathBuf, std::io::Error)> {
    let start = std::time::Instant::now();
    let dir = out.join("surfaces");
    std::fs::create_dir_all(&dir).map_err(|e| (dir.clone(), e))?;
    let (liquid, solid) = surface::split(x, beta);
    for (part, points) in [("liquid", liquid), ("solid", solid)] {
        let path = surface_path(out, part, index, settings.format[0]);
        let mesh = surface::reconstruct(&points, radius, settings)
            .map_err(|e| (path, std::io::Error::other(e)))?;
        for &format in &settings.format {
            let path = surface_path(out, part, index, format);
            let written = match format {
                MeshFormat::Obj => io::obj::write_mesh(&path, &mesh),
                MeshFormat::Ply => io::ply::write_mesh(&path, &mesh),
                MeshFormat::Vtu => io::vtu::write_mesh(&path, &mesh),
            };
            written.map_err(|e| (path, e))?;
        }
    }
    Ok(start.elapsed().as_secs_f64() * 1e3)
}
