//! The options of `floe bench` and their checks: particle counts, run
//! lengths, threads, the tables to print.

use super::error::BenchError;

/// Options of `floe bench`.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Target liquid particle counts.
    pub sizes: Vec<usize>,
    pub runs: usize,
    /// Simulated seconds per run.
    pub duration: f64,
    /// Worker threads; 0 = one per core.
    pub threads: usize,
    /// "dfsph" or "wcsph".
    pub solver: String,
}

/// The tables of `floe bench`, in the order they print.
pub const TABLES: [&str; 7] = [
    "dam-break",
    "heat",
    "solid",
    "table1",
    "surface",
    "melt",
    "events",
];

/// Particle counts `floe bench` takes: a dam break of 100 particles is
/// mostly walls, and 20 million would not fit this kind of machine.
pub const SIZES: std::ops::RangeInclusive<usize> = 100..=20_000_000;

/// The longest run `floe bench` takes (simulated s): a 10k dam break
/// runs about 4 s per simulated second here.
pub const MAX_SECONDS: f64 = 3600.0;

impl BenchOptions {
    /// Refuse what the benchmark cannot run: an unknown solver, a
    /// duration out of range, no runs, more than four threads per core.
    pub fn check(&self) -> Result<(), BenchError> {
        if self.sizes.is_empty() {
            return Err(BenchError::NoSizes);
        }
        if self.solver != "dfsph" && self.solver != "wcsph" {
            return Err(BenchError::Solver(self.solver.clone()));
        }
        let d = self.duration;
        if !d.is_finite() || d <= 0.0 || d > MAX_SECONDS {
            return Err(BenchError::Duration(d));
        }
        if self.runs == 0 {
            return Err(BenchError::Runs);
        }
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        if self.threads > 4 * cores {
            return Err(BenchError::Threads {
                asked: self.threads,
                cores,
            });
        }
        Ok(())
    }
}

/// `--fine`: 0 (skip) or simulated seconds up to [`MAX_SECONDS`].
pub fn check_fine(fine: f64) -> Result<(), BenchError> {
    if !fine.is_finite() || !(0.0..=MAX_SECONDS).contains(&fine) {
        return Err(BenchError::Fine(fine));
    }
    Ok(())
}

/// `--dt`, when given: a time step above 0 and at most `duration`.
pub fn check_dt(dt: Option<f64>, duration: f64) -> Result<(), BenchError> {
    match dt {
        Some(dt) if !(dt.is_finite() && dt > 0.0 && dt <= duration) => {
            Err(BenchError::Dt { dt, duration })
        }
        _ => Ok(()),
    }
}

/// The particle counts of `--sizes` (`10k`, `100000`, `1m`).
pub fn parse_sizes(sizes: &[String]) -> Result<Vec<usize>, BenchError> {
    sizes.iter().map(|s| parse_size(s)).collect()
}

/// One particle count: a number, `k` thousands or `m` millions, within
/// [`SIZES`].
fn parse_size(s: &str) -> Result<usize, BenchError> {
    let t = s.trim().to_ascii_lowercase();
    let (num, mult) = match t.strip_suffix('k') {
        Some(n) => (n, 1000.0),
        None => match t.strip_suffix('m') {
            Some(n) => (n, 1.0e6),
            None => (t.as_str(), 1.0),
        },
    };
    let n = num
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite() && *v > 0.0)
        .map(|v| (v * mult).round())
        .ok_or_else(|| BenchError::Size(s.to_string()))?;
    if n < *SIZES.start() as f64 || n > *SIZES.end() as f64 {
        return Err(BenchError::SizeRange(s.to_string()));
    }
    Ok(n as usize)
}

/// The tables `--only` asks for (every one without it), in [`TABLES`]'
/// order.
pub fn tables(only: Option<&[String]>) -> Result<Vec<&'static str>, BenchError> {
    let Some(list) = only else {
        return Ok(TABLES.to_vec());
    };
    if let Some(t) = list.iter().find(|t| !TABLES.contains(&t.as_str())) {
        return Err(BenchError::Table(t.clone()));
    }
    Ok(TABLES
        .into_iter()
        .filter(|t| list.iter().any(|x| x == t))
        .collect())
}
