mod bad_input;
mod checkpoint;
mod controls;
mod dam_break;
mod determinism;
mod docs;
mod films;
mod fuzz;
mod golden;
mod heat;
mod hydrostatic;
mod obstacles;
mod outputs;
mod ownership;
mod render;
mod rigid;
mod serve;
mod serve_scene;
mod solid;
mod surface_tension;
mod surfaces;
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

/// The scratch folder `name` (as [`scratch_dir`] made it), as it is.
pub fn scratch_dir_path(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(name)
}

/// A fresh, empty scratch folder under the target directory.
pub fn scratch_dir(name: &str) -> std::path::PathBuf {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch folder");
    dir
}

/// The lines of `out`'s stats.jsonl so far (a line per written frame).
pub fn stats_lines(out: &std::path::Path) -> usize {
    std::fs::read_to_string(out.join("stats.jsonl"))
        .map(|s| s.lines().count())
        .unwrap_or(0)
}

/// Start `floe run` on `scene` with `args` and `--out out` (stdout
/// dropped, stderr piped), and wait until it wrote `frames` frames. A
/// bounded wait: a run that ends first, or takes over 60 s, fails the
/// test instead of hanging it.
pub fn floe_running(
    scene: &std::path::Path,
    args: &[&str],
    out: &std::path::Path,
    frames: usize,
) -> std::process::Child {
    use std::process::{Command, Stdio};
    let mut child = Command::new(env!("CARGO_BIN_EXE_floe"))
        .arg(scene)
        .args(args)
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    while stats_lines(out) < frames {
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the run ended after {} frames: {status}", stats_lines(out));
        }
        assert!(
            start.elapsed().as_secs() < 60,
            "no {frames} frames within 60 s"
        );
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child
}

/// Largest distance (m) of a particle from the best rigid fit of the
/// positions `x` to the reference positions `x0` (both by id order).
pub fn rigid_fit_error(x0: &[floe_core::Vec3], x: &[floe_core::Vec3]) -> f32 {
    use floe_core::Vec3;
    let n = x.len() as f32;
    let c0 = x0.iter().sum::<Vec3>() / n;
    let c = x.iter().sum::<Vec3>() / n;
    let mut a = glam::Mat3::ZERO;
    for (p, q) in x.iter().zip(x0) {
        let (d, d0) = (*p - c, *q - c0);
        a += glam::Mat3::from_cols(d * d0.x, d * d0.y, d * d0.z);
    }
    let mut q = glam::DQuat::IDENTITY;
    floe_core::bench::extract_rotation(&a, &mut q, 200);
    let r = glam::DMat3::from_quat(q).as_mat3();
    x.iter()
        .zip(x0)
        .map(|(p, q)| (*p - (r * (*q - c0) + c)).length())
        .fold(0.0, f32::max)
}

/// The speed of the fastest particle (m/s).
pub fn max_speed(sim: &Simulation) -> f32 {
    sim.particles()
        .v
        .iter()
        .map(|v| v.length())
        .fold(0.0, f32::max)
}

/// Each particle's position, indexed by its id.
pub fn by_id(sim: &Simulation) -> Vec<floe_core::Vec3> {
    let p = &sim.particles();
    let mut x = vec![floe_core::Vec3::ZERO; p.len()];
    for i in 0..p.len() {
        x[p.id[i] as usize] = p.x[i];
    }
    x
}

/// The positions of the particles with ids `ids` (sorted), in that order.
pub fn positions(sim: &Simulation, ids: &[u32]) -> Vec<floe_core::Vec3> {
    let p = &sim.particles();
    let mut x = vec![floe_core::Vec3::ZERO; ids.len()];
    for i in 0..p.len() {
        if let Ok(k) = ids.binary_search(&p.id[i]) {
            x[k] = p.x[i];
        }
    }
    x
}

/// Linear and angular momentum (about the centre of mass) and mass.
pub fn momenta(sim: &Simulation) -> (glam::DVec3, glam::DVec3, f64) {
    let p = &sim.particles();
    let m: f64 = p.mass.iter().map(|&m| m as f64).sum();
    let at = |i: usize| (p.x[i].as_dvec3(), p.v[i].as_dvec3(), p.mass[i] as f64);
    let c = (0..p.len()).map(|i| at(i).0 * at(i).2).sum::<glam::DVec3>() / m;
    let (mut lin, mut ang) = (glam::DVec3::ZERO, glam::DVec3::ZERO);
    for i in 0..p.len() {
        let (x, v, mi) = at(i);
        lin += v * mi;
        ang += (x - c).cross(v) * mi;
    }
    (lin, ang, m)
}
