//! The `floe` command line: argument parsing and dispatch. `floe` with no
//! arguments is `floe run` on the embedded default scene.

use crate::bench::{self, BenchOptions};
use crate::run::{self, RunOptions};
use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "floe",
    version,
    about = "Particle simulation of melting and freezing (SPH liquid)."
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a scene (the embedded melting ice cube when no file is given).
    Run(RunArgs),
    /// Validate a scene file without running it.
    Check {
        /// The scene file (TOML).
        scene: PathBuf,
    },
    /// Time a dam break at several particle counts.
    Bench(BenchArgs),
}

#[derive(clap::Args, Debug, Default)]
struct RunArgs {
    /// The scene file (TOML); omitted: the embedded default scene.
    scene: Option<PathBuf>,
    /// Output folder [default: ./out/<scene file stem>].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Frames to write after the initial one (overrides the scene).
    #[arg(long)]
    frames: Option<u32>,
    /// Worker threads, 0 = one per core (overrides the scene).
    #[arg(long)]
    threads: Option<usize>,
    /// Frame formats, comma-separated: vtu, ply (overrides the scene).
    #[arg(long, value_delimiter = ',')]
    format: Option<Vec<String>>,
    /// Write a checkpoint every N frames (to OUT/checkpoints/, the last
    /// two kept); Ctrl-C always writes one.
    #[arg(long, value_name = "N")]
    checkpoint_every: Option<u32>,
    /// Go on with the stopped run in OUT_DIR from its newest checkpoint
    /// (no scene file: the run's own is used; --frames may extend it).
    #[arg(long, value_name = "OUT_DIR", conflicts_with_all = ["scene", "out"])]
    resume: Option<PathBuf>,
    /// Write into an output folder that holds files floe did not write
    /// (they stay; floe's own outputs there are replaced).
    #[arg(long)]
    force: bool,
}

#[derive(clap::Args, Debug)]
struct BenchArgs {
    /// Target particle counts, comma-separated (k = thousand).
    #[arg(long, value_delimiter = ',', default_value = "10k,100k")]
    sizes: Vec<String>,
    /// Runs per size; the table gives medians.
    #[arg(long, default_value_t = 3)]
    runs: usize,
    /// Simulated seconds per run.
    #[arg(long, default_value_t = 0.5)]
    duration: f64,
    /// Worker threads, 0 = one per core.
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Pressure solver: dfsph or wcsph.
    #[arg(long, default_value = "dfsph")]
    solver: String,
    /// Also run Martin & Moyce's column at particle radius 0.71, 0.36 and
    /// 0.18 mm (12k, 50k and 200k particles) for this many simulated
    /// seconds (0 = skip). 0.01 s takes about four minutes on 2 cores.
    #[arg(long, default_value_t = 0.0)]
    fine: f64,
}

fn parse_size(s: &str) -> Result<usize, run::Error> {
    let t = s.trim().to_ascii_lowercase();
    let (num, mult) = match t.strip_suffix('k') {
        Some(n) => (n, 1000.0),
        None => match t.strip_suffix('m') {
            Some(n) => (n, 1.0e6),
            None => (t.as_str(), 1.0),
        },
    };
    num.parse::<f64>()
        .ok()
        .filter(|v| *v > 0.0)
        .map(|v| (v * mult) as usize)
        .ok_or_else(|| {
            run::Error(format!(
                "--sizes: \"{s}\" is not a particle count (e.g. 10k, 100000)"
            ))
        })
}

/// `floe SCENE …` is `floe run SCENE …`: insert `run` when the first
/// argument is neither a command nor an option.
fn with_run_implied(mut args: Vec<std::ffi::OsString>) -> Vec<std::ffi::OsString> {
    let first = args.get(1).map(|a| a.to_string_lossy().into_owned());
    if let Some(first) = first {
        let command = ["run", "check", "bench", "help"].contains(&first.as_str());
        if !command && !first.starts_with('-') {
            args.insert(1, "run".into());
        }
    }
    args
}

/// Parse the arguments and run; returns the process exit code.
pub fn main() -> i32 {
    let cli = Cli::parse_from(with_run_implied(std::env::args_os().collect()));
    let result = match cli.command.unwrap_or(Command::Run(RunArgs::default())) {
        Command::Run(a) => {
            let opts = RunOptions {
                scene: a.scene,
                out: a.out,
                frames: a.frames,
                threads: a.threads,
                formats: a.format,
                checkpoint_every: a.checkpoint_every,
                resume: a.resume,
                force: a.force,
                quiet: false,
            };
            run::interrupt::install();
            run::run(&opts).map(|s| {
                let out = s.out.display();
                println!(
                    "Done: {} frames of {} particles, {} steps in {:.1} s.\nOutput: {out}/\n  frames.pvd    open in ParaView (File > Open, Apply; colour by velocity or density; 'Point Gaussian' draws particles)\n  frames/       one .vtu per frame{}\n  stats.jsonl   one JSON line per frame\n  scene.toml    the scene with every default filled in",
                    s.frames_written,
                    s.particles,
                    s.steps,
                    s.wall_s,
                    if opts.formats.as_ref().is_some_and(|f| f.iter().any(|x| x == "ply")) { " (and .ply for Blender/Houdini)" } else { "" }
                );
            })
        }
        Command::Check { scene } => run::check(&scene).map(|s| println!("{s}")),
        Command::Bench(a) => {
            (|| {
                let sizes = a
                    .sizes
                    .iter()
                    .map(|s| parse_size(s))
                    .collect::<Result<Vec<_>, _>>()?;
                if a.solver != "dfsph" && a.solver != "wcsph" {
                    return Err(run::Error(format!(
                        "--solver: unknown solver \"{}\": use dfsph or wcsph",
                        a.solver
                    )));
                }
                if a.fine.is_nan() || a.fine < 0.0 {
                    return Err(run::Error(
                        "--fine must be 0 (skip) or positive (simulated seconds)".into(),
                    ));
                }
                if a.duration.is_nan() || a.duration <= 0.0 {
                    return Err(run::Error(
                        "--duration must be positive (simulated seconds)".into(),
                    ));
                }
                let opts = BenchOptions {
                    sizes,
                    runs: a.runs,
                    duration: a.duration,
                    threads: a.threads,
                    solver: a.solver,
                };
                let rows = bench::bench(&opts)?;
                print!("{}", bench::table(&rows, &opts));
                println!("\nheat stage (conduction, air, hot floor; thermal-only cube), median of {} runs", opts.runs.max(1));
                println!("particles  threads  ns per particle-step");
                for &size in &opts.sizes {
                    let steps = (2_000_000 / size.max(1)).clamp(5, 200);
                    let (n, ns) = bench::heat_cost(size, opts.runs, steps, opts.threads)?;
                    let threads = bench::thread_count(opts.threads);
                    println!("{n:>9}  {threads:>7}  {ns:>20.1}");
                }
                println!();
                let mut rows = Vec::new();
                for &size in &opts.sizes {
                    for kind in ["particle", "tet"] {
                        for depth in 1..=4 {
                            let steps = (200_000 / size.max(1)).clamp(3, 20);
                            rows.push(bench::solid_cost(
                                size,
                                depth,
                                kind,
                                opts.runs,
                                steps,
                                opts.threads,
                            )?);
                        }
                    }
                }
                print!(
                    "{}",
                    bench::solid_table(&rows, bench::thread_count(opts.threads))
                );
                println!();
                let rows = bench::table1(a.duration, opts.threads)?;
                print!(
                    "{}",
                    bench::table1_table(&rows, a.duration, bench::thread_count(opts.threads))
                );
                println!();
                // Default clusters at every size; deep ones (n = 1..4, up
                // to 1000 particles) at the smallest.
                let mut rows = opts
                    .sizes
                    .iter()
                    .map(|&size| bench::melt_cost(size, opts.runs.max(5), 2, 64))
                    .collect::<Result<Vec<_>, _>>()?;
                if let Some(&size) = opts.sizes.iter().min() {
                    for depth in 1..=4 {
                        rows.push(bench::melt_cost(size, opts.runs.max(5), depth, 1000)?);
                    }
                }
                print!("{}", bench::melt_table(&rows));
                let events = bench::frame_events(6.0, opts.threads)?;
                print!(
                    "{}",
                    bench::frame_events_table(&events, bench::thread_count(opts.threads))
                );
                if a.fine > 0.0 {
                    let radii = [0.71e-3, 0.36e-3, 0.18e-3];
                    let rows = bench::fine_resolution(&radii, a.fine, opts.threads)?;
                    println!();
                    print!(
                        "{}",
                        bench::fine_table(&rows, a.fine, bench::thread_count(opts.threads))
                    );
                }
                Ok(())
            })()
        }
    };
    match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e}");
            if run::interrupt::requested() {
                130
            } else {
                1
            }
        }
    }
}
