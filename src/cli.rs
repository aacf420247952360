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
    /// Surface meshes of the liquid and the solid for every frame of a
    /// finished run (into OUT_DIR/surfaces/), with the run's
    /// [output.surface] settings.
    Surface {
        /// The output folder of a `floe run`.
        out_dir: PathBuf,
        /// Mesh formats, comma-separated: obj, ply, vtu (overrides the
        /// scene's [output.surface] format).
        #[arg(long, value_delimiter = ',')]
        format: Option<Vec<String>>,
    },
    /// The live viewer: run a scene and watch it in a browser
    /// (http://127.0.0.1:PORT/), changing the air, the hot plate and the
    /// time scale as it runs.
    Serve {
        /// The scene file (TOML); omitted: the embedded default scene.
        scene: Option<PathBuf>,
        /// Port, 0 = any free one.
        #[arg(long, default_value_t = 8080)]
        port: u16,
        /// Address to listen on (loopback unless you say otherwise).
        #[arg(long, default_value = "127.0.0.1")]
        host: String,
        /// A name the viewer is reached by (besides its IP addresses), for
        /// the Host check; repeat for more.
        #[arg(long = "allow-host", value_name = "NAME")]
        allow_host: Vec<String>,
        /// Also write the live run's outputs into this folder, as `floe
        /// run` does (the scene's output section); Reset starts it again.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Write into an --out folder that holds files floe did not write
        /// (beside them: floe never overwrites or removes those).
        #[arg(long)]
        force: bool,
    },
    /// Replay a finished run in the live viewer's page (its conditions
    /// fixed: the sliders are greyed out).
    View {
        /// The output folder of a `floe run`.
        out_dir: PathBuf,
        /// Port, 0 = any free one.
        #[arg(long, default_value_t = 8080)]
        port: u16,
        /// Address to listen on (loopback unless you say otherwise).
        #[arg(long, default_value = "127.0.0.1")]
        host: String,
        /// A name the viewer is reached by (besides its IP addresses), for
        /// the Host check; repeat for more.
        #[arg(long = "allow-host", value_name = "NAME")]
        allow_host: Vec<String>,
    },
    /// Pictures of a finished run: a PNG per frame into OUT_DIR/render/
    /// and an animated GIF (and an MP4 where ffmpeg is installed).
    Render(RenderArgs),
    /// Time the dam break, the heat stage, shape matching and the paper's
    /// experiments (see --only).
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
    /// (beside them: floe never overwrites or removes a file it did not
    /// write, as its .floe-manifest.json records).
    #[arg(long)]
    force: bool,
    /// Also write each frame's surface meshes (OUT/surfaces/; settings in
    /// the scene's [output.surface]).
    #[arg(long)]
    surface: bool,
}

#[derive(clap::Args, Debug)]
struct RenderArgs {
    /// The output folder of a `floe run`.
    out_dir: PathBuf,
    /// What to draw: particles (shaded spheres) or surface (the meshes of
    /// OUT_DIR/surfaces/, from `floe surface` or `run --surface`).
    #[arg(long, default_value = "particles")]
    style: String,
    /// Colour by phase or temperature (with a legend).
    #[arg(long, default_value = "phase")]
    color: String,
    /// Camera position x,y,z in m (overrides the scene's [render] eye).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    eye: Option<Vec<f32>>,
    /// Point the camera looks at, x,y,z in m ([render] target).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    target: Option<Vec<f32>>,
    /// Vertical field of view, degrees ([render] fov).
    #[arg(long)]
    fov: Option<f32>,
    /// Picture size WIDTHxHEIGHT in pixels ([render] size), e.g. 800x600.
    #[arg(long)]
    size: Option<String>,
    /// Draw every Nth frame.
    #[arg(long, default_value_t = 1)]
    every: u32,
    /// Draw only these frames, comma-separated (e.g. 0,90,180).
    #[arg(long, value_delimiter = ',')]
    frames: Option<Vec<u32>>,
}

/// `floe render`: check the options, then draw.
fn render_command(a: RenderArgs) -> Result<(), run::Error> {
    let style = match a.style.as_str() {
        "particles" => crate::post::Style::Particles,
        "surface" => crate::post::Style::Surface,
        other => {
            return Err(run::Error(format!(
                "--style: \"{other}\" is not a style: use particles or surface"
            )))
        }
    };
    let temperature = match a.color.as_str() {
        "phase" => false,
        "temperature" => true,
        other => {
            return Err(run::Error(format!(
                "--color: \"{other}\" is not a colouring: use phase or temperature"
            )))
        }
    };
    let three = |v: Option<Vec<f32>>, flag: &str| -> Result<Option<[f32; 3]>, run::Error> {
        v.map(|v| {
            <[f32; 3]>::try_from(v).map_err(|_| run::Error(format!("--{flag}: give x,y,z in m")))
        })
        .transpose()
    };
    let size = a
        .size
        .map(|s| {
            let parsed = s
                .split_once(['x', 'X'])
                .and_then(|(w, h)| Some([w.trim().parse().ok()?, h.trim().parse().ok()?]));
            parsed.ok_or_else(|| {
                run::Error(format!("--size: \"{s}\" is not WIDTHxHEIGHT, e.g. 800x600"))
            })
        })
        .transpose()?;
    if a.every == 0 {
        return Err(run::Error("--every: give 1 or more".into()));
    }
    let opts = crate::post::RenderOptions {
        style,
        temperature,
        eye: three(a.eye, "eye")?,
        target: three(a.target, "target")?,
        fov: a.fov,
        size,
        every: a.every,
        frames: a.frames,
        quiet: false,
    };
    let s = crate::post::render(&a.out_dir, &opts)?;
    println!(
        "{} pictures in {}/render/ (frame_NNNNN.png), the animation {}{}",
        s.pictures,
        a.out_dir.display(),
        s.gif.display(),
        s.mp4
            .as_ref()
            .map(|p| format!(" and {}", p.display()))
            .unwrap_or_else(|| " (no ffmpeg on the PATH: no MP4)".into())
    );
    if s.skipped.is_empty() {
        Ok(())
    } else {
        Err(run::Error(format!(
            "{} frame(s) could not be read and have no picture: {}",
            s.skipped.len(),
            s.skipped.join("; ")
        )))
    }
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
    /// Only these tables, comma-separated: dam-break, heat, solid, table1,
    /// surface, melt, events [default: all].
    #[arg(long, value_delimiter = ',', value_name = "TABLES")]
    only: Option<Vec<String>>,
    /// Time this scene file instead of the tables: --runs runs of
    /// --duration simulated seconds, each printed as a JSON line (steps,
    /// wall time of the steps, iterations, the fastest particle's speed at
    /// every frame).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["only", "fine"])]
    scene: Option<PathBuf>,
    /// With --scene: every step exactly this long (s) instead of the
    /// scene's own time step.
    #[arg(long, value_name = "SECONDS", requires = "scene")]
    dt: Option<f64>,
}

/// `floe bench`: check the options, then print the tables asked for (or
/// time the one scene of `--scene`).
fn bench_command(a: BenchArgs) -> Result<(), run::Error> {
    let opts = BenchOptions {
        sizes: bench::parse_sizes(&a.sizes)?,
        runs: a.runs,
        duration: a.duration,
        threads: a.threads,
        solver: a.solver,
    };
    opts.check()?;
    bench::check_fine(a.fine)?;
    if let Some(scene) = &a.scene {
        bench::check_dt(a.dt, a.duration)?;
        for r in bench::scene_runs(scene, a.duration, a.runs, a.threads, a.dt)? {
            let line = serde_json::to_string(&r).map_err(|e| run::Error(e.to_string()))?;
            println!("{line}");
        }
        return Ok(());
    }
    for table in bench::tables(a.only.as_deref())? {
        print!("{}", bench::report(table, &opts)?);
    }
    if a.fine > 0.0 {
        print!("{}", bench::fine_report(a.fine, opts.threads)?);
    }
    Ok(())
}

/// The subcommands, as typed.
const COMMANDS: [&str; 8] = [
    "run", "check", "surface", "render", "serve", "view", "bench", "help",
];

/// `floe SCENE …` is `floe run SCENE …`, and `floe --frames 10` is `floe
/// run --frames 10`: insert `run` when the first argument is neither a
/// command nor a request for help.
fn with_run_implied(mut args: Vec<std::ffi::OsString>) -> Vec<std::ffi::OsString> {
    let first = args.get(1).map(|a| a.to_string_lossy().into_owned());
    if let Some(first) = first {
        let command = COMMANDS.contains(&first.as_str());
        let help = ["-h", "--help"].contains(&first.as_str());
        if !command && !help {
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
                surface: a.surface,
                quiet: false,
            };
            run::interrupt::install();
            run::run(&opts).map(|s| {
                let out = s.out.display();
                // What this run wrote: frames as .vtu (with the series) or
                // .ply or both, as the formats asked.
                let has = |name: &str| s.out.join(name).exists();
                let mut files = String::new();
                if has(crate::sink::SERIES) {
                    files += "\n  frames.pvd    open in ParaView (File > Open, Apply; colour by velocity or density; 'Point Gaussian' draws particles)";
                }
                let kinds: Vec<&str> = [("vtu", ".vtu"), ("ply", ".ply for Blender/Houdini")]
                    .into_iter()
                    .filter(|(ext, _)| has(&format!("frames/frame_00000.{ext}")))
                    .map(|(_, what)| what)
                    .collect();
                if !kinds.is_empty() {
                    files += &format!("\n  frames/       one {} per frame", kinds.join(" and one "));
                }
                println!(
                    "Done: {} frames of {} particles, {} steps in {:.1} s.\nOutput: {out}/{files}\n  stats.jsonl   one JSON line per frame\n  scene.toml    the scene with every default filled in\nNext: `floe render {out}` for pictures and a GIF, `floe surface {out}` for meshes (Blender, Houdini), `floe view {out}` to replay it in a browser",
                    s.frames_written, s.particles, s.steps, s.wall_s,
                );
            })
        }
        Command::Check { scene } => run::check(&scene).map(|s| println!("{s}")),
        Command::Surface { out_dir, format } => {
            crate::post::surfaces(&out_dir, format.as_deref(), false).and_then(|s| {
                println!(
                    "Surfaces of {} frames in {}/surfaces/ (median {:.0} ms a frame): liquid_NNNNN and solid_NNNNN, for Blender (File > Import), Houdini or ParaView",
                    s.frames,
                    out_dir.display(),
                    s.median_ms
                );
                if s.skipped.is_empty() {
                    Ok(())
                } else {
                    Err(run::Error(format!(
                        "{} frame(s) could not be read and have no surfaces: {}",
                        s.skipped.len(),
                        s.skipped.join("; ")
                    )))
                }
            })
        }
        Command::Render(a) => render_command(a),
        Command::Serve {
            scene,
            port,
            host,
            allow_host,
            out,
            force,
        } => crate::serve::serve(&crate::serve::ServeOptions {
            scene,
            port,
            host: Some(host),
            allow_hosts: allow_host,
            out,
            force,
            replay: None,
            quiet: false,
        }),
        Command::View {
            out_dir,
            port,
            host,
            allow_host,
        } => {
            crate::serve::serve(&crate::serve::ServeOptions {
                port,
                host: Some(host),
                allow_hosts: allow_host,
                replay: Some(out_dir),
                ..Default::default()
            })
        }
        Command::Bench(a) => bench_command(a),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scene_or_an_option_first_means_run_and_every_command_is_known() {
        let args = |v: &[&str]| -> Vec<String> {
            with_run_implied(v.iter().map(|a| a.into()).collect())
                .into_iter()
                .map(|a| a.to_string_lossy().into_owned())
                .collect()
        };
        assert_eq!(args(&["floe", "dam.toml"]), ["floe", "run", "dam.toml"]);
        assert_eq!(
            args(&["floe", "--frames", "2"]),
            ["floe", "run", "--frames", "2"]
        );
        assert_eq!(args(&["floe", "--help"]), ["floe", "--help"]);
        assert_eq!(args(&["floe"]), ["floe"]);
        // Every subcommand clap knows is in COMMANDS.
        use clap::CommandFactory;
        for sub in Cli::command().get_subcommands() {
            assert!(
                COMMANDS.contains(&sub.get_name()),
                "{} is not in COMMANDS",
                sub.get_name()
            );
            assert_eq!(args(&["floe", sub.get_name()])[1], sub.get_name());
        }
    }
}
