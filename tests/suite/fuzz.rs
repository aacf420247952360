//! Scene fuzzing (issue 10): random scenes from a fixed seed, some sane,
//! some not (NaN and infinite numbers, tiny and huge densities, radii,
//! velocities, temperatures, time scales). Each is resolved with a 64 MiB
//! memory budget; what is accepted must build and take two steps with
//! finite values and no particle caught by the container guard, and what
//! is refused must be refused with a message, never a panic. Mesh files the
//! same way: a closed cube as OBJ, ASCII PLY or binary PLY, cut short, with
//! bytes flipped or counts lied about, read for a `[[solid]]` mesh block.
//! 500 scenes and 100 mesh files in the suite; `cargo test --release --
//! --ignored fuzz` runs 10,000 and 2,000.

use floe::scene::{self, Source};

#[path = "../../crates/floe-core/tests/common/splitmix.rs"]
mod splitmix;
use splitmix::SplitMix as Rng;

/// A number of a scene file.
trait Draw {
    fn number(&mut self, lo: f64, hi: f64) -> String;
}

impl Draw for Rng {
    /// Usually a value in `[lo, hi]`; now and then one that breaks rules.
    fn number(&mut self, lo: f64, hi: f64) -> String {
        if self.chance(0.03) {
            let wild = [
                "nan", "inf", "-inf", "0.0", "-1.0", "1e30", "-1e30", "1e-30",
            ];
            wild[self.below(wild.len() as u64) as usize].to_string()
        } else {
            format!("{:?}", self.range(lo, hi))
        }
    }
}

fn scene(rng: &mut Rng) -> String {
    let radius = rng.range(0.008, 0.02);
    let r = if rng.chance(0.03) {
        rng.number(0.0, 0.0)
    } else {
        format!("{radius:?}")
    };
    let size = rng.range(0.15, 0.4);
    let mut s = format!(
        "[simulation]\nparticle_radius = {r}\ngravity = [{}, {}, {}]\ncfl = {}\nxsph = {}\n",
        rng.number(-2.0, 2.0),
        rng.number(-20.0, 0.0),
        rng.number(-2.0, 2.0),
        rng.number(0.1, 1.0),
        rng.number(0.0, 0.2),
    );
    if rng.chance(0.3) {
        s += &format!(
            "coupling = \"{}\"\n",
            if rng.chance(0.5) { "blend" } else { "coupled" }
        );
    }
    s += &format!(
        "[thermal]\ntime_scale = {}\n[air]\ntemperature = {}\nheat_transfer = {}\n",
        rng.number(1.0, 5000.0),
        rng.number(-50.0, 100.0),
        rng.number(0.0, 100.0)
    );
    s += &format!(
        "[container]\nmin = [0.0, 0.0, 0.0]\nmax = [{size}, {}, {size}]\n",
        size * rng.range(0.8, 1.5)
    );
    if rng.chance(0.3) {
        s += &format!("floor_temperature = {}\n", rng.number(-60.0, 100.0));
    }
    if rng.chance(0.5) {
        s += &format!(
            "[materials.water]\ndensity = {}\nviscosity = {}\nstiffness = {}\ncluster_depth = {}\n",
            rng.number(500.0, 2000.0),
            rng.number(0.0, 0.01),
            rng.number(0.1, 1.0),
            1 + rng.next() % 3
        );
    }
    if rng.chance(0.3) {
        let (lo, hi) = (rng.range(0.0, size * 0.5), rng.range(size * 0.5, size));
        s += &format!(
            "[[obstacle]]\nbox = {{ min = [{lo:?}, 0.0, {lo:?}], max = [{hi:?}, {:?}, {hi:?}] }}\n",
            size * 0.2
        );
        if rng.chance(0.5) {
            s += &format!("temperature = {}\n", rng.number(-60.0, 100.0));
        }
    }
    let blocks = 1 + rng.next() % 3;
    for _ in 0..blocks {
        let solid = rng.chance(0.5);
        // At least three spacings wide, inside the container.
        let w = rng.range(6.0 * radius, 0.4 * size);
        let a = rng.range(0.0, size - w);
        let b = a + w;
        let y = rng.range(0.0, 0.5 * size);
        s += if solid { "[[solid]]\n" } else { "[[liquid]]\n" };
        if rng.chance(0.8) {
            s += &format!(
                "box = {{ min = [{a:?}, {y:?}, {a:?}], max = [{b:?}, {:?}, {b:?}] }}\n",
                y + w
            );
        } else {
            s += &format!(
                "sphere = {{ center = [{:?}, {:?}, {:?}], radius = {} }}\n",
                a + w / 2.0,
                y + w / 2.0,
                a + w / 2.0,
                rng.number(0.4 * w, 0.5 * w)
            );
        }
        let t = if solid {
            rng.number(-40.0, -1.0)
        } else {
            rng.number(0.5, 60.0)
        };
        s += &format!(
            "temperature = {t}\nvelocity = [{}, {}, 0.0]\n",
            rng.number(-3.0, 3.0),
            rng.number(-3.0, 3.0)
        );
    }
    s
}

/// Resolve `src` with a 64 MiB budget and, when accepted, take two steps:
/// whether it ran (`false`: refused, saying why), or what went wrong.
fn resolve_and_step(src: &Source) -> Result<bool, String> {
    let resolved = match src.resolve(64 << 20) {
        Ok(r) => r,
        Err(e) if e.message.is_empty() => return Err("refused without a message".into()),
        Err(_) => return Ok(false),
    };
    let Ok(mut sim) = scene::build_with(&resolved, src, None) else {
        return Ok(false);
    };
    for _ in 0..2 {
        let (dt, _) = floe_core::bench::stable_dt(
            sim.particles(),
            sim.params(),
            floe_core::bench::heat_kernel(&sim),
        );
        let dt = dt.clamp(sim.params().dt_min, sim.params().dt_max);
        let r = floe_core::bench::step(&mut sim, dt);
        if r.clamped > 0 {
            return Err(format!(
                "{} particles caught by the container guard",
                r.clamped
            ));
        }
    }
    if !floe_core::bench::all_finite(sim.particles()) {
        return Err("non-finite values after two steps".into());
    }
    Ok(true)
}

/// What went wrong with case `k` (its scene text included), if anything;
/// `ran` counts the cases that were accepted and stepped.
fn case(seed: u64, k: usize, ran: &mut usize) -> Option<String> {
    let mut rng = Rng(seed ^ (k as u64).wrapping_mul(0x2545_f491_4f6c_dd1d));
    let text = scene(&mut rng);
    let src = Source {
        file: format!("fuzz_{k}.toml"),
        text: text.clone(),
    };
    let outcome = std::panic::catch_unwind(|| resolve_and_step(&src));
    match outcome {
        Ok(Ok(stepped)) => {
            *ran += stepped as usize;
            None
        }
        Ok(Err(why)) => Some(format!("case {k}: {why}\n{text}")),
        Err(_) => Some(format!("case {k}: panicked\n{text}")),
    }
}

/// A closed unit cube (0.1 m) in one of three formats.
fn cube_file(rng: &mut Rng) -> (&'static str, Vec<u8>) {
    let v: [[f32; 3]; 8] = [
        [0.0, 0.0, 0.0],
        [0.1, 0.0, 0.0],
        [0.1, 0.1, 0.0],
        [0.0, 0.1, 0.0],
        [0.0, 0.0, 0.1],
        [0.1, 0.0, 0.1],
        [0.1, 0.1, 0.1],
        [0.0, 0.1, 0.1],
    ];
    let f: [[u32; 4]; 6] = [
        [0, 3, 2, 1],
        [4, 5, 6, 7],
        [0, 1, 5, 4],
        [1, 2, 6, 5],
        [2, 3, 7, 6],
        [3, 0, 4, 7],
    ];
    let header = |format: &str, faces: usize| {
        format!("ply\nformat {format} 1.0\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\nelement face {faces}\nproperty list uchar int vertex_indices\nend_header\n")
    };
    match rng.next() % 3 {
        0 => {
            let mut t = String::new();
            for p in v {
                t += &format!("v {} {} {}\n", p[0], p[1], p[2]);
            }
            for q in f {
                t += &format!("f {} {} {} {}\n", q[0] + 1, q[1] + 1, q[2] + 1, q[3] + 1);
            }
            ("obj", t.into_bytes())
        }
        1 => {
            let mut t = header("ascii", 6);
            for p in v {
                t += &format!("{} {} {}\n", p[0], p[1], p[2]);
            }
            for q in f {
                t += &format!("4 {} {} {} {}\n", q[0], q[1], q[2], q[3]);
            }
            ("ply", t.into_bytes())
        }
        _ => {
            let mut b = header("binary_little_endian", 6).into_bytes();
            for p in v {
                for c in p {
                    b.extend_from_slice(&c.to_le_bytes());
                }
            }
            for q in f {
                b.push(4);
                for i in q {
                    b.extend_from_slice(&(i as i32).to_le_bytes());
                }
            }
            ("ply", b)
        }
    }
}

/// Mesh case `k`: a cube file spoilt at random, in `dir`.
fn mesh_case(seed: u64, k: usize, dir: &std::path::Path, ran: &mut usize) -> Option<String> {
    let mut rng = Rng(seed ^ 0x6d65_7368 ^ (k as u64).wrapping_mul(0x9e37_79b9));
    let (ext, mut bytes) = cube_file(&mut rng);
    let how = rng.next() % 5;
    match how {
        0 => {} // intact
        1 => {
            let cut = (rng.next() as usize) % bytes.len();
            bytes.truncate(cut);
        }
        2 => {
            for _ in 0..1 + rng.next() % 8 {
                let at = (rng.next() as usize) % bytes.len();
                bytes[at] ^= 1 << (rng.next() % 8);
            }
        }
        3 => {
            // Counts that lie.
            let text = String::from_utf8_lossy(&bytes).into_owned();
            let lie = ["4000000000", "18446744073709551615", "-3", "999999999"]
                [(rng.next() % 4) as usize];
            let text = text
                .replacen("element vertex 8", &format!("element vertex {lie}"), 1)
                .replacen("element face 6", &format!("element face {lie}"), 1)
                .replacen("f 1 4 3 2", &format!("f 1 4 {lie} 2"), 1);
            bytes = text.into_bytes();
        }
        _ => {
            bytes = (0..(rng.next() % 300)).map(|_| rng.next() as u8).collect();
        }
    }
    let file = dir.join(format!("mesh_{k}.{ext}"));
    std::fs::write(&file, &bytes).unwrap();
    let text = format!(
        "[simulation]\nparticle_radius = 0.01\n[container]\nmin = [0.0, 0.0, 0.0]\nmax = [0.3, 0.3, 0.3]\n[[solid]]\nmesh = {{ file = \"mesh_{k}.{ext}\", offset = [0.05, 0.0, 0.05] }}\n"
    );
    let src = Source {
        file: dir
            .join(format!("mesh_{k}.toml"))
            .to_string_lossy()
            .into_owned(),
        text,
    };
    let outcome = std::panic::catch_unwind(|| resolve_and_step(&src));
    match outcome {
        Ok(Ok(stepped)) => {
            *ran += stepped as usize;
            None
        }
        Ok(Err(why)) => Some(format!("mesh case {k} ({how}): {why}")),
        Err(_) => Some(format!(
            "mesh case {k} ({how}): panicked reading {}",
            file.display()
        )),
    }
}

fn fuzz(cases: usize) {
    let mut ran = 0;
    let mut failures: Vec<String> = (0..cases)
        .filter_map(|k| case(0x5eed_f10e, k, &mut ran))
        .collect();
    let dir = super::scratch_dir(&format!("fuzz_meshes_{cases}"));
    let mut meshes = 0;
    failures.extend((0..cases / 5).filter_map(|k| mesh_case(0x5eed_f10e, k, &dir, &mut meshes)));
    println!("{} mesh files: {meshes} built and stepped", cases / 5);
    assert!(meshes > 0, "no intact mesh was built");
    println!(
        "{cases} cases: {ran} accepted and stepped, {} failed",
        failures.len()
    );
    assert!(
        failures.is_empty(),
        "{} of {cases} cases failed; the first:\n{}",
        failures.len(),
        failures[0]
    );
    // Not a test of the refusals alone: most cases are sane.
    assert!(ran * 3 >= cases, "only {ran} of {cases} cases ran");
}

#[test]
fn five_hundred_random_scenes_are_refused_or_run() {
    fuzz(500);
}

#[test]
#[ignore = "10,000 cases: minutes"]
fn ten_thousand_random_scenes_are_refused_or_run() {
    fuzz(10_000);
}
