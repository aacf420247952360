//! Where a scene error is in the file, and the engine's errors in the
//! file's words: [`Key`] paths, located in the scene text, and the map
//! from a [`SetupError`]'s part and field to the scene key it is about.

use super::{Scene, SceneError, SceneFile, Source};
use floe_core::{Part, SetupError};

impl Source {
    /// An error at the key path `at` of this scene's text.
    pub(super) fn error(&self, at: &[Key], message: impl Into<String>) -> SceneError {
        let (line, column) = match locate(&self.text, at) {
            Some((l, c)) => (Some(l), Some(c)),
            None => (None, None),
        };
        SceneError {
            file: self.file.clone(),
            line,
            column,
            message: message.into(),
        }
    }
}

/// A refusal of the engine ([`floe_core::Setup::build`]) at the scene key
/// of the block, material or control it is about.
pub(super) fn engine_error(scene: &Scene, src: &Source, e: SetupError) -> SceneError {
    let field = e.field.map(scene_key);
    let mut at = match &e.part {
        Part::Params => {
            let table = match e.field {
                Some("thermal_time_scale") => "thermal",
                Some("container_max" | "body_temperature") => "container",
                Some("materials") => "materials",
                _ => "simulation",
            };
            vec![Key::Table(table)]
        }
        Part::Material(k) => match scene.file.materials.keys().nth(*k) {
            Some(name) => vec![Key::Table("materials"), Key::Table(name)],
            None => vec![Key::Table("materials")],
        },
        Part::Obstacle(k) => vec![Key::Element("obstacle", *k)],
        Part::Solid(k) => vec![Key::Element("solid", *k)],
        Part::PinnedRegion(k) => vec![Key::Element("solid", *k), Key::Field("pinned_region")],
        Part::Liquid(k) => vec![Key::Element("liquid", *k)],
        Part::Control(key) => control_key(&scene.file, key),
        Part::Settle => vec![Key::Table("liquid")],
        _ => Vec::new(),
    };
    at.extend(field.map(Key::Field));
    let message = match field {
        Some(key) if !e.reason.starts_with(key) => format!("{key}: {}", e.reason),
        _ => e.reason,
    };
    src.error(&at, message)
}

/// One step of a key path: a table, an element of an array of tables, a key.
#[derive(Clone, Copy, Debug)]
pub enum Key<'a> {
    Table(&'a str),
    Element(&'a str, usize),
    Field(&'a str),
}

/// Best-effort line and column of a key path in scene text: finds the
/// table header (the `k`-th `[[name]]` for an element), then the key's line
/// inside it; falls back to the header.
fn locate(text: &str, at: &[Key]) -> Option<(usize, usize)> {
    let mut header: Option<String> = None;
    let mut nth = 0;
    let mut field = None;
    for k in at {
        match *k {
            Key::Table(t) => {
                header = Some(match header {
                    Some(h) => format!("{h}.{t}"),
                    None => t.to_string(),
                })
            }
            Key::Element(t, i) => {
                header = Some(t.to_string());
                nth = i;
            }
            Key::Field(f) => field = Some(f),
        }
    }
    let mut found_header = None;
    let mut seen = 0;
    let lines: Vec<&str> = text.lines().collect();
    let mut in_table = header.is_none();
    for (n, line) in lines.iter().enumerate() {
        let t = line.trim();
        if t.starts_with('[') {
            let name = t
                .trim_start_matches('[')
                .split(']')
                .next()
                .unwrap_or("")
                .trim();
            in_table = false;
            if Some(name) == header.as_deref() {
                if seen == nth {
                    found_header = Some(n);
                    in_table = true;
                }
                seen += 1;
            }
            continue;
        }
        if in_table {
            if let Some(f) = field {
                let key = t.split(['=', '.']).next().unwrap_or("").trim();
                if key == f {
                    let col = line.find(f).unwrap_or(0) + 1;
                    return Some((n + 1, col));
                }
            }
        }
    }
    found_header.map(|n| (n + 1, 1))
}

pub(super) fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before
        .rfind('\n')
        .map(|n| before.len() - n)
        .unwrap_or(before.len() + 1);
    (line, col)
}

/// The scene file's key for a field the engine names (`"solver.density_tolerance"`
/// is `density_tolerance`, `"heat.state.solidus"` is `solidus`,
/// `"thermal_time_scale"` is `time_scale`, a block's `"shape"` its `box`).
fn scene_key(field: &'static str) -> &'static str {
    match field {
        "thermal_time_scale" => "time_scale",
        "container_max" => "max",
        "shape" => "box",
        "solid.clusters" => "cluster_max",
        _ => field.rsplit('.').next().unwrap_or(field),
    }
}

/// The scene key path of a control's key (`air.temperature`,
/// `obstacle[2].temperature`, `materials[0].stiffness`).
fn control_key<'a>(scene: &'a SceneFile, key: &'a str) -> Vec<Key<'a>> {
    let (head, field) = key.split_once('.').unwrap_or((key, ""));
    let indexed = head
        .strip_suffix(']')
        .and_then(|h| h.split_once('['))
        .and_then(|(name, k)| Some((name, k.parse::<usize>().ok()?)));
    let mut at = match indexed {
        Some(("materials", k)) => match scene.materials.keys().nth(k) {
            Some(name) => vec![Key::Table("materials"), Key::Table(name)],
            None => vec![Key::Table("materials")],
        },
        Some((name, k)) => vec![Key::Element(name, k.saturating_sub(1))],
        None => vec![Key::Table(head)],
    };
    if !field.is_empty() {
        at.push(Key::Field(field));
    }
    at
}

/// Why `t` (°C) given for `what` is not a temperature.
pub(super) fn not_a_temperature(what: &str, t: f64) -> String {
    if t.is_nan() {
        format!("{what} must be a number in °C, got nan")
    } else if t.is_infinite() {
        format!("{what} must be finite, got {t}")
    } else {
        format!("{what} {t} °C is below absolute zero (−273.15 °C)")
    }
}
