//! `floe serve` (and `floe view`, which replays a recorded run in the same
//! page): the live viewer. One simulation runs on its own thread;
//! a small HTTP server on loopback serves the viewer's page (embedded in
//! the binary) and a WebSocket that streams frames to it and takes its
//! controls. Every tab shares the one run and its controls (the last
//! write wins).
//!
//! **Protocol** (`/ws`). The server sends a binary frame and a JSON text
//! line of stats, then waits until the page answers `{"type":"ack"}`
//! before it sends the next, so a slow page never backs up the run. The
//! page sends `play`, `pause`, `step` (`frames`), `reset` and `controls`
//! (`air_temperature` °C, `heat_transfer` W/(m²·K), `plate_temperature`
//! °C or null for an insulated floor, `time_scale`); the engine validates
//! controls (`Simulation::set_controls`) and a refused one comes back as
//! `{"type":"error","message":...}`. A binary frame is, little-endian:
//! `b"FLOE"`, u32 version (1), u32 particle count n, u32 frame, f64 time
//! (s), f32 × 6 the container's min and max (m), f32 × 2 the temperature
//! range (°C) of the quantisation, f32 the particle radius (m), then n × 3
//! u16 positions quantised over
//! the container, n u16 temperatures quantised over the range, n u8
//! phases (0 liquid, 1 solid) and n u8 blend weights β × 255.
//!
//! **Safety.** Only loopback unless `--host` says otherwise (with a
//! warning). A request is answered only when its `Host` names the server
//! itself and its `Origin`, if any, is the server's own page ([`http`]:
//! any web page could otherwise drive the socket, on a public interface
//! through DNS rebinding); a duplicate `Host` or `Origin` is refused as
//! malformed, and at most 16 connections are served at once. Only the
//! page's own assets are served (exact paths; anything else 404), a
//! request header over 8 KiB gets 431, a malformed one 400, a WebSocket
//! message over 64 KiB closes that socket; none of these stops the server.
//!
//! **`--out DIR`.** The live run writes through the same sinks as `floe
//! run` (`crate::run::Recorder`): the resolved scene, `stats.jsonl`, the
//! frames in the formats of the scene's `[output]` (with `frames.pvd`),
//! the surfaces when `[output.surface]` is on, all listed in the folder's
//! manifest; no checkpoints (the run is steered, so it could not be
//! resumed as it ran). The viewer's Reset starts the
//! folder again: frame, surface, stats and series files are removed (the
//! manifest records it) and frame 0 is written anew, so the folder always
//! holds what `floe run` would write for the frames since the last Reset.
//! A file that cannot be written is told of and ends the writing; the run
//! goes on in the page.

mod http;

use crate::error::Error;
use crate::io::out_dir::OutDir;
use crate::run::Recorder;
use crate::scene::{self, Source};
use floe_core::Simulation;
use http::{drain, respond};
use std::net::{TcpListener, TcpStream};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, RwLock};
use std::time::{Duration, Instant};

const INDEX_HTML: &str = include_str!("viewer/index.html");
const VIEWER_JS: &str = include_str!("viewer/viewer.js");

/// Largest WebSocket message the page may send (bytes).
const MAX_MESSAGE: usize = 64 * 1024;
/// The container's floor among the boundary bodies (and so in
/// `Controls::body_temperature`).
fn floor_body() -> usize {
    floe_core::CONTAINER_BODIES
        .iter()
        .position(|b| *b == floe_core::BodyKind::Floor)
        .expect("the container has a floor")
}

/// What `floe serve` was asked to do.
#[derive(Clone, Debug, Default)]
pub struct ServeOptions {
    /// Scene file; `None` runs the embedded default scene.
    pub scene: Option<PathBuf>,
    /// 0: any free port.
    pub port: u16,
    /// Address to listen on; default 127.0.0.1.
    pub host: Option<String>,
    /// Names the server answers to besides its own addresses (`Host`
    /// headers, [`http`]): those it is reached by on a public interface.
    pub allow_hosts: Vec<String>,
    /// Write frames of the live run here (as `floe run` does); default
    /// nothing on disk.
    pub out: Option<PathBuf>,
    /// Replay the run recorded in this output folder instead (`floe
    /// view`): its frames, its stats, no controls.
    pub replay: Option<PathBuf>,
    /// Write into an `out` folder that holds files floe did not write
    /// (beside them, never over them).
    pub force: bool,
    pub quiet: bool,
}

/// A running server (tests and embedders); `floe serve` waits on it.
pub struct Server {
    /// `host:port` it listens on.
    pub address: String,
    stop: Arc<AtomicBool>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl Server {
    /// Stop serving and running, and wait for both.
    pub fn stop(mut self) {
        self.stop.store(true, Ordering::SeqCst);
        // Wake the accept loop.
        let _ = TcpStream::connect(&self.address);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }

    /// Wait until the server stops (it does not on its own).
    pub fn wait(mut self) {
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// What the page asks of the run.
#[derive(Debug)]
enum Command {
    Play,
    Pause,
    Step(u32),
    Reset,
    Controls(serde_json::Value, mpsc::Sender<Result<(), String>>),
}

/// The newest frame, for every socket.
#[derive(Default)]
struct Published {
    number: u64,
    frame: Arc<Vec<u8>>,
    stats: Arc<String>,
}

/// Start the server and the run; returns once it listens.
pub fn start(opts: &ServeOptions) -> Result<Server, Error> {
    let run = match &opts.replay {
        Some(dir) => Run::replay(dir)?,
        None => Run::live(opts)?,
    };
    let host = opts.host.clone().unwrap_or_else(|| "127.0.0.1".into());
    let listener = TcpListener::bind((host.as_str(), opts.port)).map_err(|e| {
        Error(if e.kind() == std::io::ErrorKind::AddrInUse {
            format!(
                "port {} on {host} is in use: pass another with --port (e.g. --port {}), or --port 0 for any free one",
                opts.port,
                opts.port.wrapping_add(1).max(1024)
            )
        } else {
            format!("cannot listen on {host}:{}: {e}", opts.port)
        })
    })?;
    let local = listener
        .local_addr()
        .map_err(|e| Error(format!("cannot read the listening address: {e}")))?;
    let address = format!("{host}:{}", local.port());
    if !opts.quiet && !is_loopback(&host) {
        eprintln!(
            "warning: serving on {host}, not loopback: anyone who can reach this machine can drive the run (it answers to its IP addresses; name others with --allow-host NAME)"
        );
    }
    let stop = Arc::new(AtomicBool::new(false));
    let published = Arc::new(RwLock::new(Published::default()));
    let (commands, inbox) = mpsc::channel::<Command>();
    let sim_thread = {
        let (stop, published) = (stop.clone(), published.clone());
        // A live run steps on the scene's worker threads, as `floe run` does.
        std::thread::spawn(move || match run.pool() {
            Some(pool) => pool.install(|| run.serve(inbox, &published, &stop)),
            None => run.serve(inbox, &published, &stop),
        })
    };
    let rules = http::HostRules::new(&host, local.port(), &opts.allow_hosts);
    let accept_thread = {
        let stop = stop.clone();
        let slots = http::Slots::default();
        std::thread::spawn(move || {
            for stream in listener.incoming() {
                if stop.load(Ordering::SeqCst) {
                    break;
                }
                let Ok(stream) = stream else { continue };
                let Some(slot) = slots.take() else {
                    http::busy(stream);
                    continue;
                };
                let (rules, published, commands, stop) = (
                    rules.clone(),
                    published.clone(),
                    commands.clone(),
                    stop.clone(),
                );
                std::thread::spawn(move || {
                    let _slot = slot;
                    let _ = handle(stream, &rules, &published, &commands, &stop);
                });
            }
        })
    };
    Ok(Server {
        address,
        stop,
        threads: vec![accept_thread, sim_thread],
    })
}

fn is_loopback(host: &str) -> bool {
    host == "localhost"
        || host
            .parse::<std::net::IpAddr>()
            .is_ok_and(|a| a.is_loopback())
}

/// What the server shows: a live simulation, or a recorded run.
struct Run {
    kind: Kind,
    /// Frames follow one another (else only those asked for by `step`).
    playing: bool,
    rate: f64,
    bounds: [[f32; 3]; 2],
    radius: f32,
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
        out: Option<LiveOut>,
    },
    Replay {
        frames: Vec<(u32, PathBuf)>,
        /// stats.jsonl's line of each frame number.
        stats: std::collections::HashMap<u64, serde_json::Value>,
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
        dir: &std::path::Path,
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
    fn live(opts: &ServeOptions) -> Result<Self, Error> {
        let src = match &opts.scene {
            Some(p) => Source::read(p)?,
            None => Source::default_scene(),
        };
        let resolved = src.resolve(crate::run::available_memory())?;
        let pool = Arc::new(crate::run::pool(&resolved)?);
        let sim = pool.install(|| scene::build(&resolved, &src))?;
        let out = match &opts.out {
            Some(dir) => Some(LiveOut::open(opts, dir, &resolved, &src, &pool)?),
            None => None,
        };
        let f = &resolved.file;
        Ok(Self {
            playing: true,
            rate: f.simulation.frame_rate,
            bounds: [f.container.min, f.container.max],
            radius: f.simulation.particle_radius,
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

    fn replay(dir: &std::path::Path) -> Result<Self, Error> {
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
            bounds: [file.container.min, file.container.max],
            radius: file.simulation.particle_radius,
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
    fn pool(&self) -> Option<Arc<rayon::ThreadPool>> {
        match &self.kind {
            Kind::Live { pool, .. } => Some(pool.clone()),
            Kind::Replay { .. } => None,
        }
    }

    /// Publish the current frame and its stats.
    fn publish(&mut self, published: &RwLock<Published>, ms_per_step: f64, ratio: f64) {
        let (bytes, stats) = match &mut self.kind {
            Kind::Live { sim, .. } => {
                let p = sim.particles();
                let phase: Vec<u8> = p.phase.iter().map(|&ph| ph as u8).collect();
                let frame = (sim.time() * self.rate).round() as u32;
                let bytes = encode_frame(
                    Points {
                        x: &p.x,
                        temperature: &p.temperature,
                        phase: &phase,
                        beta: &p.beta,
                    },
                    frame,
                    sim.time(),
                    self.bounds,
                    self.radius,
                );
                let m = sim.measure();
                let stats = serde_json::json!({
                    "type": "stats",
                    "frame": frame,
                    "time": sim.time(),
                    "particles": m.particles,
                    "liquid": m.liquid,
                    "solid": m.solid,
                    "ms_per_step": ms_per_step,
                    "sim_to_wall": ratio,
                    "air_energy_j": sim.air_energy_j(),
                    "mean_temperature": m.mean_temperature,
                    "controls": controls_json(&sim.controls()),
                    "scene": self.scene,
                    "playing": self.playing,
                });
                (bytes, stats)
            }
            Kind::Replay {
                frames,
                stats,
                controls,
                at,
            } => {
                let (n, path) = &frames[*at];
                let Ok(points) = crate::io::frames::read(path) else {
                    return;
                };
                let time = *n as f64 / self.rate;
                let bytes = encode_frame(
                    Points {
                        x: &points.x,
                        temperature: &points.temperature,
                        phase: &points.phase,
                        beta: &points.beta,
                    },
                    *n,
                    time,
                    self.bounds,
                    self.radius,
                );
                let line = stats.get(&(*n as u64));
                let field = |k: &str| {
                    line.and_then(|l| l.get(k))
                        .cloned()
                        .unwrap_or(serde_json::json!(0))
                };
                let steps = line.and_then(|l| l["steps"].as_f64()).unwrap_or(0.0);
                let ms = line.and_then(|l| l["wall_ms"].as_f64()).unwrap_or(0.0) / steps.max(1.0);
                let stats = serde_json::json!({
                    "type": "stats",
                    "frame": n,
                    "time": time,
                    "particles": points.x.len(),
                    "liquid": field("liquid"),
                    "solid": field("solid"),
                    "ms_per_step": ms,
                    "sim_to_wall": ratio,
                    "air_energy_j": field("air_energy_j"),
                    "mean_temperature": field("mean_temperature"),
                    "controls": controls,
                    "scene": self.scene,
                    "playing": self.playing,
                    "last": *at + 1 == frames.len(),
                });
                (bytes, stats)
            }
        };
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
    fn serve(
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
                    Kind::Live { sim, .. } => apply_controls(sim, &v),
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

fn controls_json(c: &floe_core::Controls) -> serde_json::Value {
    serde_json::json!({
        "air_temperature": c.air_temperature,
        "heat_transfer": c.air_heat_transfer,
        "plate_temperature": c.body_temperature.get(floor_body()).copied().flatten(),
        "time_scale": c.thermal_time_scale,
    })
}

/// Set the controls the page sent (absent keys keep their values).
fn apply_controls(sim: &mut Simulation, v: &serde_json::Value) -> Result<(), String> {
    let mut c = sim.controls();
    let number = |key: &str| -> Result<Option<f64>, String> {
        match v.get(key) {
            None => Ok(None),
            Some(x) => x
                .as_f64()
                .map(Some)
                .ok_or_else(|| format!("{key} must be a number")),
        }
    };
    if let Some(t) = number("air_temperature")? {
        c.air_temperature = t;
    }
    if let Some(h) = number("heat_transfer")? {
        c.air_heat_transfer = h;
    }
    if let Some(s) = number("time_scale")? {
        c.thermal_time_scale = s;
    }
    if let Some(p) = v.get("plate_temperature") {
        let held = if p.is_null() {
            None
        } else {
            Some(
                p.as_f64()
                    .ok_or("plate_temperature must be a number or null")?,
            )
        };
        if let Some(slot) = c.body_temperature.get_mut(floor_body()) {
            *slot = held;
        }
    }
    sim.set_controls(c).map_err(|e| e.to_string())
}

/// A frame's particles, as the page draws them.
struct Points<'a> {
    x: &'a [floe_core::Vec3],
    temperature: &'a [f64],
    phase: &'a [u8],
    beta: &'a [f32],
}

/// The binary frame of the module doc.
fn encode_frame(p: Points, frame: u32, time: f64, bounds: [[f32; 3]; 2], radius: f32) -> Vec<u8> {
    let n = p.x.len();
    let (t0, t1) = p
        .temperature
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &t| {
            (a.min(t), b.max(t))
        });
    let (t0, t1) = if n == 0 {
        (0.0, 1.0)
    } else {
        (t0 as f32, (t1 as f32).max(t0 as f32 + 1e-3))
    };
    let mut b = Vec::with_capacity(60 + n * 10);
    b.extend_from_slice(b"FLOE");
    for v in [1u32, n as u32, frame] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b.extend_from_slice(&time.to_le_bytes());
    for v in bounds.iter().flatten().chain(&[t0, t1, radius]) {
        b.extend_from_slice(&v.to_le_bytes());
    }
    let q = |v: f32, lo: f32, hi: f32| {
        (((v - lo) / (hi - lo)).clamp(0.0, 1.0) * 65535.0).round() as u16
    };
    let [lo, hi] = bounds;
    for x in p.x {
        for k in 0..3 {
            b.extend_from_slice(&q(x[k], lo[k], hi[k]).to_le_bytes());
        }
    }
    for &t in p.temperature {
        b.extend_from_slice(&q(t as f32, t0, t1).to_le_bytes());
    }
    b.extend_from_slice(p.phase);
    b.extend(
        p.beta
            .iter()
            .map(|&v| (v.clamp(0.0, 1.0) * 255.0).round() as u8),
    );
    b
}

/// One connection: a page asset, a refusal, or a WebSocket.
fn handle(
    stream: TcpStream,
    rules: &http::HostRules,
    published: &RwLock<Published>,
    commands: &mpsc::Sender<Command>,
    stop: &AtomicBool,
) -> std::io::Result<()> {
    stream.set_read_timeout(Some(Duration::from_secs(5)))?;
    let head = match http::peek_head(&stream) {
        Ok(h) => h,
        Err(status) => {
            return respond(&stream, status, "text/plain", b"bad request\n");
        }
    };
    // The Host must name the server, and a page's Origin be that same
    // host: the page served from here, not another one (`http`).
    if let Err((status, text)) = rules.check(&head, stream.local_addr()?.ip()) {
        drain(&stream);
        return respond(&stream, status, "text/plain", text);
    }
    match head.path.as_str() {
        "/ws"
            if head
                .header("Upgrade")
                .is_some_and(|u| u.eq_ignore_ascii_case("websocket")) =>
        {
            socket(stream, published, commands, stop)
        }
        "/" | "/index.html" => {
            drain(&stream);
            respond(
                &stream,
                200,
                "text/html; charset=utf-8",
                INDEX_HTML.as_bytes(),
            )
        }
        "/viewer.js" => {
            drain(&stream);
            respond(
                &stream,
                200,
                "text/javascript; charset=utf-8",
                VIEWER_JS.as_bytes(),
            )
        }
        _ => {
            drain(&stream);
            respond(&stream, 404, "text/plain", b"not found\n")
        }
    }
}

/// A WebSocket: frames after acks, commands in.
fn socket(
    stream: TcpStream,
    published: &RwLock<Published>,
    commands: &mpsc::Sender<Command>,
    stop: &AtomicBool,
) -> std::io::Result<()> {
    let config = tungstenite::protocol::WebSocketConfig::default()
        .max_message_size(Some(MAX_MESSAGE))
        .max_frame_size(Some(MAX_MESSAGE));
    let mut ws = match tungstenite::accept_with_config(stream, Some(config)) {
        Ok(ws) => ws,
        Err(_) => return Ok(()),
    };
    ws.get_ref()
        .set_read_timeout(Some(Duration::from_millis(20)))?;
    // A page that stops reading loses its socket, not the server a thread.
    ws.get_ref()
        .set_write_timeout(Some(Duration::from_secs(10)))?;
    let mut acked = true;
    let mut sent = 0u64;
    use tungstenite::Message;
    while !stop.load(Ordering::SeqCst) {
        match ws.read() {
            Ok(Message::Text(text)) => {
                let reply = on_message(text.as_str(), commands, &mut acked);
                if let Some(r) = reply {
                    if ws.send(Message::text(r)).is_err() {
                        break;
                    }
                }
            }
            Ok(Message::Close(_)) => break,
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if e.kind() == std::io::ErrorKind::WouldBlock
                    || e.kind() == std::io::ErrorKind::TimedOut => {}
            Err(_) => break,
        }
        if acked {
            let (number, frame, stats) = {
                let p = published.read().unwrap_or_else(|e| e.into_inner());
                (p.number, p.frame.clone(), p.stats.clone())
            };
            if number > sent {
                if ws.send(Message::text(stats.as_str())).is_err()
                    || ws.send(Message::binary(frame.as_slice().to_vec())).is_err()
                {
                    break;
                }
                sent = number;
                acked = false;
            }
        }
    }
    let _ = ws.close(None);
    Ok(())
}

/// Act on one message of the page; the text to answer, if any.
fn on_message(text: &str, commands: &mpsc::Sender<Command>, acked: &mut bool) -> Option<String> {
    let error = |m: &str| Some(serde_json::json!({"type": "error", "message": m}).to_string());
    let Ok(v) = serde_json::from_str::<serde_json::Value>(text) else {
        return error("not JSON");
    };
    let command = match v.get("type").and_then(|t| t.as_str()) {
        Some("ack") => {
            *acked = true;
            return None;
        }
        Some("play") => Command::Play,
        Some("pause") => Command::Pause,
        Some("reset") => Command::Reset,
        Some("step") => Command::Step(v.get("frames").and_then(|f| f.as_u64()).unwrap_or(1) as u32),
        Some("controls") => {
            let (reply, answer) = mpsc::channel();
            if commands.send(Command::Controls(v.clone(), reply)).is_err() {
                return error("the run has stopped");
            }
            return match answer.recv_timeout(Duration::from_secs(30)) {
                Ok(Ok(())) => Some(r#"{"type":"controls_ok"}"#.into()),
                Ok(Err(m)) => error(&m),
                Err(_) => error("the run did not answer"),
            };
        }
        _ => return error("unknown message type: use ack, play, pause, step, reset or controls"),
    };
    if commands.send(command).is_err() {
        return error("the run has stopped");
    }
    None
}

/// `floe serve` and `floe view`: start and serve until Ctrl-C.
pub fn serve(opts: &ServeOptions) -> Result<(), Error> {
    let server = start(opts)?;
    println!(
        "floe viewer on http://{}/ ({}; Ctrl-C stops it){}",
        server.address,
        match &opts.replay {
            Some(dir) => format!("replaying {}", dir.display()),
            None => "a live run".into(),
        },
        opts.out
            .as_ref()
            .map(|o| format!("; frames into {}", o.display()))
            .unwrap_or_default()
    );
    server.wait();
    Ok(())
}
