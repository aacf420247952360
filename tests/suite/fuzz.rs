//! Scene fuzzing (issue 10): random scenes from a fixed seed, some sane,
//! some not (NaN and infinite numbers, tiny and huge densities, radii,
//! velocities, temperatures, time scales). Each is resolved with a 64 MiB
//! memory budget; what is accepted must build and take two steps with
//! finite values and no particle caught by the container guard, and what
//! is refused must be refused with a message, never a panic. 500 cases in
//! the suite; `cargo test --release -- --ignored fuzz` runs 10,000.

use floe::scene::{self, Source};

/// A small deterministic generator (SplitMix64).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
    /// Usually a value in `[lo, hi]`; now and then one that breaks rules.
    fn number(&mut self, lo: f64, hi: f64) -> String {
        if self.chance(0.03) {
            let wild = [
                "nan", "inf", "-inf", "0.0", "-1.0", "1e30", "-1e30", "1e-30",
            ];
            wild[(self.next() % wild.len() as u64) as usize].to_string()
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

/// What went wrong with case `k` (its scene text included), if anything;
/// `ran` counts the cases that were accepted and stepped.
fn case(seed: u64, k: usize, ran: &mut usize) -> Option<String> {
    let mut rng = Rng(seed ^ (k as u64).wrapping_mul(0x2545_f491_4f6c_dd1d));
    let text = scene(&mut rng);
    let src = Source {
        file: format!("fuzz_{k}.toml"),
        text: text.clone(),
    };
    let outcome = std::panic::catch_unwind(|| -> Result<bool, String> {
        let resolved = match src.resolve(64 << 20) {
            Ok(r) => r,
            Err(e) if e.message.is_empty() => return Err("refused without a message".into()),
            Err(_) => return Ok(false), // refused, saying why: fine
        };
        let Ok(mut sim) = scene::build_with(&resolved, &src, None) else {
            return Ok(false);
        };
        for _ in 0..2 {
            let (dt, _) =
                floe_core::timestep::stable_dt(&sim.particles, &sim.params, sim.heat_kernel());
            let dt = dt.clamp(sim.params.dt_min, sim.params.dt_max);
            let r = sim.step(dt);
            if r.clamped > 0 {
                return Err(format!(
                    "{} particles caught by the container guard",
                    r.clamped
                ));
            }
        }
        if !floe_core::step::all_finite(&sim.particles) {
            return Err("non-finite values after two steps".into());
        }
        Ok(true)
    });
    match outcome {
        Ok(Ok(stepped)) => {
            *ran += stepped as usize;
            None
        }
        Ok(Err(why)) => Some(format!("case {k}: {why}\n{text}")),
        Err(_) => Some(format!("case {k}: panicked\n{text}")),
    }
}

fn fuzz(cases: usize) {
    let mut ran = 0;
    let failures: Vec<String> = (0..cases)
        .filter_map(|k| case(0x5eed_f10e, k, &mut ran))
        .collect();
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
