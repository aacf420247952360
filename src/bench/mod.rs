//! `floe bench`: timed runs, a table per subject (a file each): the dam
//! break ([`dam_break`](mod@dam_break)), the heat stage ([`heat`]), shape matching
//! ([`solid`]), the paper's experiments ([`table1`](mod@table1)), their surfaces
//! ([`surface`]), melt events ([`melt`]), the fine dam break ([`fine`]),
//! and one scene as it is, for a comparison ([`compare`]). The options and their checks are in
//! [`options`], their errors in [`error`]; this file holds what the
//! subjects share (the generated scenes' set-up, the worker pool, medians,
//! peak memory).

pub mod compare;
pub mod dam_break;
pub mod error;
pub mod fine;
pub mod heat;
pub mod melt;
pub mod options;
pub mod solid;
pub mod surface;
pub mod table1;

pub use compare::*;
pub use dam_break::*;
pub use error::BenchError;
pub use fine::*;
pub use heat::*;
pub use melt::*;
pub use options::*;
pub use solid::*;
pub use surface::*;
pub use table1::*;

use crate::error::Error;
use crate::scene::{self, Source};

/// A box of liquid `column` (m) in the corner of a closed tank `tank` (m),
/// particle radius `r` (m), with `extra` lines for `[simulation]`.
fn column_in_tank(r: f64, extra: &str, tank: [f64; 3], column: [f64; 3]) -> String {
    let ([x, y, z], [a, h, c]) = (tank, column);
    format!(
        r#"[simulation]
particle_radius = {r}
{extra}
[container]
min = [0.0, 0.0, 0.0]
max = [{x}, {y}, {z}]
[[liquid]]
box = {{ min = [0.0, 0.0, 0.0], max = [{a}, {h}, {c}] }}
"#
    )
}

/// A generated scene named `name` (for errors), parsed and resolved.
fn resolved(name: &str, text: String) -> Result<(Source, scene::Scene), Error> {
    let src = Source {
        file: name.into(),
        text,
    };
    let scene = src.resolve(crate::run::available_memory())?;
    Ok((src, scene))
}

/// A pool of `threads` workers (0 = one per core).
fn pool(threads: usize) -> Result<rayon::ThreadPool, Error> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| BenchError::Pool(e.to_string()).into())
}

/// The number of workers `threads` (0 = one per core) stands for.
pub fn thread_count(threads: usize) -> usize {
    if threads == 0 {
        rayon::current_num_threads()
    } else {
        threads
    }
}

/// Peak resident memory of this process (bytes) since the last
/// [`reset_peak_memory`], from /proc/self/status (Linux); None elsewhere.
fn peak_memory() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Start measuring [`peak_memory`] afresh (Linux: writing 5 to
/// /proc/self/clear_refs resets the peak to the current size).
fn reset_peak_memory() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n == 0 {
        0.0
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The text of the table `table` (one of [`TABLES`]) for `opts`.
pub fn report(table: &str, opts: &BenchOptions) -> Result<String, Error> {
    let threads = thread_count(opts.threads);
    Ok(match table {
        "dam-break" => dam_break_table(&bench(opts)?, opts),
        "heat" => heat_report(opts)?,
        "solid" => format!("\n{}", solid_report(opts)?),
        "table1" => format!(
            "\n{}",
            table1_table(
                &table1(opts.duration, opts.threads)?,
                opts.duration,
                threads
            )
        ),
        "surface" => format!(
            "\n{}",
            surface_table(
                &surface_cost(opts.duration, opts.runs, opts.threads)?,
                opts.duration,
                threads
            )
        ),
        "melt" => format!("\n{}", melt_report(opts)?),
        "events" => frame_events_table(&frame_events(6.0, opts.threads)?, threads),
        other => return Err(BenchError::Table(other.into()).into()),
    })
}

/// `--fine`: the fine dam break at particle radius 0.71, 0.36 and 0.18
/// mm for `duration` simulated seconds, as text.
pub fn fine_report(duration: f64, threads: usize) -> Result<String, Error> {
    let radii = [0.71e-3, 0.36e-3, 0.18e-3];
    let rows = fine_resolution(&radii, duration, threads)?;
    Ok(format!(
        "\n{}",
        fine_table(&rows, duration, thread_count(threads))
    ))
}
