mod bad_input;
mod checkpoint;
mod controls;
mod dam_break;
mod determinism;
mod docs;
mod fuzz;
mod heat;
mod hydrostatic;
mod obstacles;
mod outputs;
mod rigid;
mod solid;
mod topology;

use floe::scene::{self, Source};
use floe_core::Simulation;

/// Build a simulation from scene text (panics with the scene error).
pub fn simulation(text: &str) -> Simulation {
    let src = Source {
        file: "<test scene>".into(),
        text: text.into(),
    };
    let resolved = src.resolve(16 << 30).unwrap_or_else(|e| panic!("{e}"));
    scene::build(&resolved, &src).unwrap_or_else(|e| panic!("{e}"))
}

/// Run `f` on a local rayon pool of `threads` threads.
pub fn with_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
        .install(f)
}

/// A fresh, empty scratch folder under the target directory.
pub fn scratch_dir(name: &str) -> std::path::PathBuf {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch folder");
    dir
}
