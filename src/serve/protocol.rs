//! The viewer's wire format (`/ws`): what the page sends, and the frames
//! and stats lines the server sends it.
//!
//! The server sends a JSON text line of stats and then a binary frame,
//! then waits until the page answers `{"type":"ack"}` before it sends the
//! next, so a slow page never backs up the run. The page sends `play`,
//! `pause`, `step` (`frames`), `reset` and `controls` (`air_temperature`
//! °C, `heat_transfer` W/(m²·K), `plate_temperature` °C or null for an
//! insulated floor, `time_scale`); the engine validates controls
//! (`Simulation::set_controls`) and a refused one comes back as
//! `{"type":"error","message":...}`, an accepted one as
//! `{"type":"controls_ok"}`. Every command is followed by a stats line
//! (and its frame) that shows its effect; the stats say among other
//! things whether the run plays (`playing`).
//!
//! A binary frame is, little-endian: `b"FLOE"`, u32 version (1), u32
//! particle count n, u32 frame, f64 time (s), f32 × 6 the container's min
//! and max (m), f32 × 2 the temperature range (°C) of the quantisation,
//! f32 the particle radius (m), then n × 3 u16 positions quantised over
//! the container, n u16 temperatures quantised over the range, n u8
//! phases (0 liquid, 1 solid) and n u8 blend weights β × 255.

use floe_core::Simulation;
use serde_json::{json, Value};
use std::sync::mpsc;

/// What the page asks of the run.
#[derive(Debug)]
pub(super) enum Command {
    Play,
    Pause,
    Step(u32),
    Reset,
    /// New controls, and where to answer whether the engine took them.
    Controls(Value, mpsc::Sender<Result<(), String>>),
}

/// A message of the page, read.
pub(super) enum Incoming {
    /// The page drew the last frame.
    Ack,
    /// A command without an answer.
    Command(Command),
    /// Controls to set (their answer is [`controls_answer`]).
    Controls(Value),
}

/// Read one text message of the page, or the error to answer.
pub(super) fn parse(text: &str) -> Result<Incoming, String> {
    let v: Value = serde_json::from_str(text).map_err(|_| "not JSON".to_string())?;
    Ok(match v.get("type").and_then(|t| t.as_str()) {
        Some("ack") => Incoming::Ack,
        Some("play") => Incoming::Command(Command::Play),
        Some("pause") => Incoming::Command(Command::Pause),
        Some("reset") => Incoming::Command(Command::Reset),
        Some("step") => Incoming::Command(Command::Step(
            v.get("frames").and_then(|f| f.as_u64()).unwrap_or(1) as u32,
        )),
        Some("controls") => Incoming::Controls(v),
        _ => {
            return Err(
                "unknown message type: use ack, play, pause, step, reset or controls".into(),
            )
        }
    })
}

/// The error line for `message`.
pub(super) fn error(message: &str) -> String {
    json!({"type": "error", "message": message}).to_string()
}

/// The answer to `controls`: taken, or why not.
pub(super) fn controls_answer(result: Result<(), String>) -> String {
    match result {
        Ok(()) => r#"{"type":"controls_ok"}"#.into(),
        Err(m) => error(&m),
    }
}

/// The container's floor among the simulation's boundary bodies (and so
/// its slot in `Controls::body_temperature`), if it has one: found by its
/// kind, not by where the container puts it.
fn floor_body(sim: &Simulation) -> Option<usize> {
    sim.bodies()
        .iter()
        .position(|b| *b == floe_core::BodyKind::Floor)
}

/// The controls of `sim` as the page shows them (the plate: the floor's
/// held temperature, null when insulated or without a floor).
pub(super) fn controls_json(sim: &Simulation) -> Value {
    let c = sim.controls();
    let plate = floor_body(sim).and_then(|f| c.body_temperature.get(f).copied().flatten());
    json!({
        "air_temperature": c.air_temperature,
        "heat_transfer": c.air_heat_transfer,
        "plate_temperature": plate,
        "time_scale": c.thermal_time_scale,
    })
}

/// Set the controls the page sent (absent keys keep their values).
pub(super) fn apply_controls(sim: &mut Simulation, v: &Value) -> Result<(), String> {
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
        let slot = floor_body(sim).and_then(|f| c.body_temperature.get_mut(f));
        match slot {
            Some(slot) => *slot = held,
            None => return Err("plate_temperature: this container has no floor".into()),
        }
    }
    sim.set_controls(c).map_err(|e| e.to_string())
}

/// What every stats line says of the run besides the frame: its pace,
/// whether it plays, and the scene (obstacles, frames, rate) for the page.
pub(super) struct Pace<'a> {
    /// Wall time per simulation step (ms); 0 for a frame not stepped to.
    pub ms_per_step: f64,
    /// Simulated over wall time of the last frame.
    pub sim_to_wall: f64,
    pub playing: bool,
    pub scene: &'a Value,
}

/// The stats line of the live run's frame `frame`.
pub(super) fn live_stats(sim: &mut Simulation, frame: u32, pace: &Pace) -> Value {
    let m = sim.measure();
    json!({
        "type": "stats",
        "frame": frame,
        "time": sim.time(),
        "particles": m.particles,
        "liquid": m.liquid,
        "solid": m.solid,
        "ms_per_step": pace.ms_per_step,
        "sim_to_wall": pace.sim_to_wall,
        "air_energy_j": sim.air_energy_j(),
        "mean_temperature": m.mean_temperature,
        "controls": controls_json(sim),
        "scene": pace.scene,
        "playing": pace.playing,
    })
}

/// The stats line of a recorded frame `frame` at `time` (s) of
/// `particles` particles, from its line of the run's stats.jsonl (if
/// any); `last`: the run's last frame.
pub(super) fn replay_stats(
    recorded: Option<&Value>,
    (frame, time, particles): (u32, f64, usize),
    controls: &Value,
    last: bool,
    pace: &Pace,
) -> Value {
    let field = |k: &str| recorded.and_then(|l| l.get(k)).cloned().unwrap_or(json!(0));
    let number = |k: &str| recorded.and_then(|l| l[k].as_f64()).unwrap_or(0.0);
    json!({
        "type": "stats",
        "frame": frame,
        "time": time,
        "particles": particles,
        "liquid": field("liquid"),
        "solid": field("solid"),
        "ms_per_step": number("wall_ms") / number("steps").max(1.0),
        "sim_to_wall": pace.sim_to_wall,
        "air_energy_j": field("air_energy_j"),
        "mean_temperature": field("mean_temperature"),
        "controls": controls,
        "scene": pace.scene,
        "playing": pace.playing,
        "last": last,
    })
}

/// A frame's particles, as the page draws them.
pub(super) struct Points<'a> {
    pub x: &'a [floe_core::Vec3],
    pub temperature: &'a [f64],
    pub phase: &'a [u8],
    pub beta: &'a [f32],
}

/// Where a frame is drawn: the container's min and max (m), and the
/// particle radius (m).
#[derive(Clone, Copy)]
pub(super) struct Frame {
    pub bounds: [[f32; 3]; 2],
    pub radius: f32,
}

/// The binary frame of the module doc: frame `frame` at `time` (s).
pub(super) fn encode_frame(p: Points, frame: u32, time: f64, view: Frame) -> Vec<u8> {
    let n = p.x.len();
    let (t0, t1) = temperature_range(p.temperature);
    let mut b = Vec::with_capacity(60 + n * 10);
    b.extend_from_slice(b"FLOE");
    for v in [1u32, n as u32, frame] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b.extend_from_slice(&time.to_le_bytes());
    for v in view.bounds.iter().flatten().chain(&[t0, t1, view.radius]) {
        b.extend_from_slice(&v.to_le_bytes());
    }
    let q = |v: f32, lo: f32, hi: f32| {
        (((v - lo) / (hi - lo)).clamp(0.0, 1.0) * 65535.0).round() as u16
    };
    let [lo, hi] = view.bounds;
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

/// The temperature range (°C) a frame's temperatures are quantised over
/// (`render::temperature_span`).
fn temperature_range(temperature: &[f64]) -> (f32, f32) {
    let (t0, t1) = crate::render::temperature_span(temperature.iter().copied());
    (t0 as f32, (t1 as f32).max(t0 as f32 + 1e-3))
}
