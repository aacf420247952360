//! What `floe bench` refuses or fails at by itself: an option out of its
//! range (each message names the option and what it takes), the worker
//! pool, a fixed step that failed. What a scene or a run refuses comes
//! as the app's [`crate::error::Error`], into which this converts.

use super::options::{MAX_SECONDS, SIZES};
use std::fmt;
use std::path::PathBuf;

/// An error of `floe bench`.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum BenchError {
    /// `--sizes` names no count.
    NoSizes,
    /// A `--sizes` entry that is not a particle count.
    Size(String),
    /// A `--sizes` entry outside [`SIZES`].
    SizeRange(String),
    /// `--solver` is neither dfsph nor wcsph.
    Solver(String),
    /// `--fine` is not 0 or simulated seconds up to [`MAX_SECONDS`].
    Fine(f64),
    /// `--duration` is not positive simulated seconds up to [`MAX_SECONDS`].
    Duration(f64),
    /// `--runs 0`.
    Runs,
    /// More than four threads per core.
    Threads { asked: usize, cores: usize },
    /// `--dt` is not a time step within `--duration`.
    Dt { dt: f64, duration: f64 },
    /// An `--only` entry that is no table.
    Table(String),
    /// The worker threads could not be started.
    Pool(String),
    /// The fixed step `step` of `dt` (s) of `scene` did not converge
    /// (`rejected`) or made values that are not finite.
    FixedStep {
        scene: PathBuf,
        step: u64,
        dt: f64,
        rejected: bool,
    },
}

impl fmt::Display for BenchError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoSizes => write!(f, "--sizes: give at least one particle count"),
            Self::Size(s) => write!(
                f,
                "--sizes: \"{s}\" is not a particle count (e.g. 10k, 100000, 1m)"
            ),
            Self::SizeRange(s) => write!(
                f,
                "--sizes: {s} is outside what the benchmark takes ({} to {} particles)",
                SIZES.start(),
                SIZES.end()
            ),
            Self::Solver(s) => write!(f, "--solver: unknown solver \"{s}\": use dfsph or wcsph"),
            Self::Fine(v) => write!(
                f,
                "--fine must be 0 (skip) or simulated seconds up to {MAX_SECONDS}, got {v}"
            ),
            Self::Duration(v) => write!(
                f,
                "--duration must be a positive number of simulated seconds up to {MAX_SECONDS}, got {v}"
            ),
            Self::Runs => write!(f, "--runs must be at least 1"),
            Self::Threads { asked, cores } => write!(
                f,
                "--threads {asked}: this machine has {cores} cores; use at most {} (0 = one per core)",
                4 * cores
            ),
            Self::Dt { dt, duration } => write!(
                f,
                "--dt must be a time step in seconds, above 0 and at most --duration ({duration}), got {dt}"
            ),
            Self::Table(t) => write!(
                f,
                "--only: unknown table \"{t}\": use {}",
                super::options::TABLES.join(", ")
            ),
            Self::Pool(e) => write!(f, "cannot start worker threads: {e}"),
            Self::FixedStep {
                scene,
                step,
                dt,
                rejected,
            } => write!(
                f,
                "{}: the step {step} of {dt} s {} (a fixed step is not taken again shorter): give a shorter --dt",
                scene.display(),
                if *rejected {
                    "did not converge"
                } else {
                    "made values that are not finite"
                }
            ),
        }
    }
}

impl std::error::Error for BenchError {}

impl From<BenchError> for crate::error::Error {
    fn from(e: BenchError) -> Self {
        crate::error::Error(e.to_string())
    }
}
