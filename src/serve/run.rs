//! The run `floe serve` shows, on its own thread: a live simulation
//! (stepped frame by frame while playing or asked to step, steered by the
//! page's commands, written to `--out` through `floe run`'s sinks), or a
//! recorded run replayed at its frame rate. Each frame it shows is
//! published for every socket ([`Published`]).

use super::protocol::{self, Command, Frame, Pace, Points};
use super::{Published, ServeOptions};
use crate::error::Error;
use crate::io::out_dir::OutDir;
use crate::run::Recorder;
use crate::scene::{self, Source};
use floe_core::Simulation;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, RwLock};
use std::time::{Duration, Instant};

/// What the server shows: a live simulation, or a recorded run.
pub(super) struct Run {
    kind: Kind,
    /// Frames follow one another (else only those asked for by `step`).
    playing: bool,
    rate: f64,
    view: Frame,
    /// The container's obstacles, the frame count and rate, for the page.
    scene: serde_json::Value,
    quiet: bool,
}

enum Kind {
    Live {
        sim: Box<Simulation>,
        resolved: Box<scene::Scene>,
        src: Source,
        /// The scene's worker threads, which the run and its surfaces use.
        pool: Arc<rayon::ThreadPool>,
        /// `--out`: the live run's outputs.
        out: Option<Box<LiveOut>>,
    },
    Replay {
        frames: Vec<(u32, PathBuf)>,
        /// stats.jsonl's line of each frame number.
        stats: HashMap<u64, serde_json::Value>,
        controls: serde_json::Value,
        at: usize,
    },
}

/// `--out`: the folder, and its outputs as `floe run` writes them.
struct LiveOut {
    dir: OutDir,
    recorder: Recorder,
}

impl LiveOut {
    /// Open `dir` for the live run of `resolved` ([`crate::run::prepare_out`]).
    fn open(
        opts: &ServeOptions,
        dir: &Path,
        resolved: &scene::Scene,
        src: &Source,
        pool: &Arc<rayon::ThreadPool>,
    ) -> Result<Self, Error> {
        let how = crate::io::out_dir::Open {
            create: true,
            force: opts.force,
            inputs: scene::input_files(&resolved.file, src),
        };
        let dir = crate::run::open_out(dir, how, opts.quiet)?;
        let (ahead, _) = crate::run::prepare_out(&dir, &resolved.file, None, opts.quiet)?;
        let recorder = Recorder::open(&dir, resolved, ahead, None, Vec::new(), pool.clone())?;
        Ok(Self { dir, recorder })
    }

    /// Write everything still in hand and record it in the manifest.
    fn finish(&mut self) -> Result<(), Error> {
        let sinks = self.recorder.finish();
        let manifest = self.dir.finish().map_err(Error);
        sinks.and(manifest)
    }
}

fn scene_json(file: &scene::SceneFile, replay: bool) -> serde_json::Value {
    serde_json::json!({
        "frames": file.simulation.frames,
        "frame_rate": file.simulation.frame_rate,
        "obstacles": file.obstacle.iter().map(|o| serde_json::json!({
            "min": o.box_.min, "max": o.box_.max, "temperature": o.temperature,
        })).collect::<Vec<_>>(),
        "replay": replay,
    })
}

impl Run {
    pub(super) fn live(opts: &ServeOptions) -> Result<Self, Error> {
        let src = match &opts.scene {
            Some(p) => Source::read(p)?,
            None => Source::default_scene(),
        };
        let resolved = src.resolve(crate::run::available_memory())?;
        let pool = Arc::new(crate::run::pool(&resolved)?);
        let sim = pool.install(|| scene::build(&resolved, &src))?;
        let out = match &opts.out {
            Some(dir) => Some(Box::new(LiveOut::open(opts, dir, &resolved, &src, &pool)?)),
            None => None,
        };
        let f = &resolved.file;
        Ok(Self {
            playing: true,
            rate: f.simulation.frame_rate,
            view: Frame {
                bounds: [f.container.min, f.container.max],
                radius: f.simulation.particle_radius,
            },
            scene: scene_json(f, false),
            quiet: opts.quiet,
            kind: Kind::Live {
                sim: Box::new(sim),
                resolved: Box::new(resolved),
                src,
                pool,
                out,
            },
        })
    }

    pub(super) fn replay(dir: &Path) -> Result<Self, Error> {
        let file = crate::post::run_scene(dir)?;
        let frames = crate::post::frame_files(dir)?;
        let stats = std::fs::read_to_string(dir.join("stats.jsonl"))
            .unwrap_or_default()
            .lines()
            .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
            .filter_map(|v| Some((v.get("frame")?.as_u64()?, v)))
            .collect();
        let controls = serde_json::json!({
            "air_temperature": file.air.temperature,
            "heat_transfer": file.air.heat_transfer,
            "plate_temperature": file.container.floor_temperature,
            "time_scale": file.thermal.time_scale,
        });
        Ok(Self {
            playing: true,
            rate: file.simulation.frame_rate,
            view: Frame {
                bounds: [file.container.min, file.container.max],
                radius: file.simulation.particle_radius,
            },
            scene: scene_json(&file, true),
            quiet: true,
            kind: Kind::Replay {
                frames,
                stats,
                controls,
                at: 0,
            },
        })
    }

    /// The live run's worker threads (a replay has none).
    pub(super) fn pool(&self) -> Option<Arc<rayon::ThreadPool>> {
        match &self.kind {
            Kind::Live { pool, .. } => Some(pool.clone()),
            Kind::Replay { .. } => None,
        }
    }

    /// Publish the current frame and its stats (`ms_per_step`: its wall
    /// time per step; `sim_to_wall`: simulated over wall time).
    fn publish(&mut self, published: &RwLock<Published>, ms_per_step: f64, sim_to_wall: f64) {
        let pace = Pace {
            ms_per_step,
            sim_to_wall,
            playing: self.playing,
            scene: &self.scene,
        };
        let shown = match &mut self.kind {
            Kind::Live { sim, .. } => Some(live_frame(sim, self.rate, self.view, &pace)),
            Kind::Replay {
                frames,
                stats,
                controls,
                at,
            } => replay_frame(frames, *at, stats, controls, self.rate, self.view, &pace),
        };
        // A recorded frame that cannot be read is skipped.
        let Some((bytes, stats)) = shown else { return };
        let mut p = published.write().unwrap_or_else(|e| e.into_inner());
        p.number += 1;
        p.frame = Arc::new(bytes);
        p.stats = Arc::new(stats.to_string());
    }

    /// Write the live frame into `--out`, if asked: `report` ended it
    /// after `wall_ms` (the default report for the initial state). A
    /// frame that cannot be written is told of, and ends the writing
    /// (the run goes on in the page).
    fn write(&mut self, report: &floe_core::FrameReport, wall_ms: f64) {
        let Kind::Live { sim, out, .. } = &mut self.kind else {
            return;
        };
        let Some(o) = out else { return };
        let frame = (sim.time() * self.rate).round() as u32;
        let stats = crate::run::frame_stats(sim, frame, frame as f64 / self.rate, report, wall_ms);
        if let Err(e) = o.recorder.frame(sim, &stats) {
            let finished = o.finish();
            if !self.quiet {
                eprintln!("warning: {e}; no more frames are written to --out");
                if let Err(e) = finished {
                    eprintln!("warning: {e}");
                }
            }
            *out = None;
        }
    }

    /// The page's Reset: the scene built again from its start with its
    /// own controls, and with `--out`, that folder started again
    /// ([`Recorder::restart`]); frame 0 published and written.
    fn reset(&mut self, published: &RwLock<Published>) {
        match &mut self.kind {
            Kind::Live {
                sim,
                resolved,
                src,
                pool,
                out,
            } => {
                if let Ok(fresh) = pool.install(|| scene::build(resolved, src)) {
                    **sim = fresh;
                }
                if let Some(o) = out {
                    if let Err(e) = o.recorder.restart() {
                        if !self.quiet {
                            eprintln!("warning: {e}");
                        }
                    }
                }
            }
            Kind::Replay { at, .. } => *at = 0,
        }
        self.publish(published, 0.0, 0.0);
        self.write(&floe_core::FrameReport::default(), 0.0);
    }

    /// Frames while playing (or while steps are asked for), the page's
    /// commands between them. A live run goes on past the scene's last
    /// frame; a replay plays at the run's frame rate and stops at its last.
    pub(super) fn serve(
        mut self,
        inbox: mpsc::Receiver<Command>,
        published: &RwLock<Published>,
        stop: &AtomicBool,
    ) {
        let mut steps_left = 0u32;
        let mut wall = Instant::now();
        self.publish(published, 0.0, 0.0);
        self.write(&floe_core::FrameReport::default(), 0.0);
        while !stop.load(Ordering::SeqCst) {
            let wait = if self.playing || steps_left > 0 {
                Duration::ZERO
            } else {
                Duration::from_millis(50)
            };
            match inbox.recv_timeout(wait) {
                Ok(command) => {
                    self.obey(command, &mut steps_left, published);
                    continue;
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            }
            if !(self.playing || steps_left > 0) {
                wall = Instant::now();
                continue;
            }
            match self.advance(wall) {
                Some(ms) => {
                    steps_left = steps_left.saturating_sub(1);
                    let ratio = (1.0 / self.rate) / wall.elapsed().as_secs_f64().max(1e-9);
                    wall = Instant::now();
                    self.publish(published, ms, ratio);
                }
                None => {
                    self.playing = false;
                    steps_left = 0;
                }
            }
        }
        if let Kind::Live { out: Some(o), .. } = &mut self.kind {
            if let Err(e) = o.finish() {
                if !self.quiet {
                    eprintln!("warning: {e}");
                }
            }
        }
    }

    /// Act on one command of the page. A change of state is published
    /// (the stats say whether the run plays), so the page sees it take
    /// effect.
    fn obey(&mut self, command: Command, steps_left: &mut u32, published: &RwLock<Published>) {
        match command {
            Command::Play => self.playing = true,
            Command::Pause => self.playing = false,
            Command::Step(n) => {
                self.playing = false;
                *steps_left = steps_left.saturating_add(n.min(10_000));
            }
            Command::Reset => return self.reset(published),
            Command::Controls(v, reply) => {
                let result = match &mut self.kind {
                    Kind::Live { sim, .. } => protocol::apply_controls(sim, &v),
                    Kind::Replay { .. } => {
                        Err("a recorded run: its conditions are those it ran with".into())
                    }
                };
                let _ = reply.send(result);
            }
        }
        self.publish(published, 0.0, 0.0);
    }

    /// The next frame: the live run advanced one frame (and written to
    /// `--out`), or the replay's next frame at the run's own pace (`wall`:
    /// when the last was shown). The wall time per step (ms), or `None`
    /// when there is no next frame (the run stopped, or the replay is at
    /// its end).
    fn advance(&mut self, wall: Instant) -> Option<f64> {
        let start = Instant::now();
        let (ms, report) = match &mut self.kind {
            Kind::Live { sim, .. } => match sim.advance(1.0 / self.rate) {
                Ok(r) => (
                    start.elapsed().as_secs_f64() * 1e3 / r.steps.max(1) as f64,
                    r,
                ),
                Err(e) => {
                    if !self.quiet {
                        eprintln!("the run stopped: {e}; reset it from the page");
                    }
                    return None;
                }
            },
            Kind::Replay { frames, at, .. } => {
                if *at + 1 >= frames.len() {
                    return None;
                }
                let due = Duration::from_secs_f64(1.0 / self.rate);
                std::thread::sleep(due.saturating_sub(wall.elapsed()));
                *at += 1;
                return Some(0.0);
            }
        };
        self.write(&report, start.elapsed().as_secs_f64() * 1e3);
        Some(ms)
    }
}

/// The live run's current frame: its binary frame and stats line.
fn live_frame(
    sim: &mut Simulation,
    rate: f64,
    view: Frame,
    pace: &Pace,
) -> (Vec<u8>, serde_json::Value) {
    let frame = (sim.time() * rate).round() as u32;
    let p = sim.particles();
    let phase: Vec<u8> = p.phase.iter().map(|&ph| ph as u8).collect();
    let points = Points {
        x: &p.x,
        temperature: &p.temperature,
        phase: &phase,
        beta: &p.beta,
    };
    let bytes = protocol::encode_frame(points, frame, sim.time(), view);
    (bytes, protocol::live_stats(sim, frame, pace))
}

/// The recorded frame `frames[at]`, read from its file, and its stats
/// line (from the run's `stats`); `None` when it cannot be read.
fn replay_frame(
    frames: &[(u32, PathBuf)],
    at: usize,
    stats: &HashMap<u64, serde_json::Value>,
    controls: &serde_json::Value,
    rate: f64,
    view: Frame,
    pace: &Pace,
) -> Option<(Vec<u8>, serde_json::Value)> {
    let (n, path) = &frames[at];
    let points = crate::io::frames::read(path).ok()?;
    let time = *n as f64 / rate;
    let shown = Points {
        x: &points.x,
        temperature: &points.temperature,
        phase: &points.phase,
        beta: &points.beta,
    };
    let bytes = protocol::encode_frame(shown, *n, time, view);
    let line = stats.get(&(*n as u64));
    let last = at + 1 == frames.len();
    let stats = protocol::replay_stats(line, (*n, time, points.x.len()), controls, last, pace);
    Some((bytes, stats))
}
