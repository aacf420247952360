//! Outputs as sinks: the frame loop hands every frame to the sinks the run
//! asked for (VTU frames with their series file, PLY frames, the stats
//! line), each of which writes it its own way. Surfaces, pictures and the
//! live viewer come as more sinks, without touching the loop.

use crate::io::{self, stats::FrameStats};
use floe_core::Particles;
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
        let line = format!("{}\n", f.stats.to_line());
        self.file
            .write_all(line.as_bytes())
            .and_then(|_| self.file.flush())
            .map_err(|e| (self.path.clone(), e))
    }
}
