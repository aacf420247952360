//! `cargo bench`: one DFSPH step of the benchmark dam break (10k particles),
//! after 20 warm-up steps, and one 5 ms step of a 10k ice cube resting on
//! the floor (shape matching in three sub-steps). `floe bench` gives the
//! whole tables.

fn main() {
    divan::main();
}

#[divan::bench(sample_count = 20)]
fn dfsph_step_10k(bencher: divan::Bencher) {
    let mut sim = floe::bench::dam_break(10_000, "dfsph").expect("benchmark scene");
    for _ in 0..20 {
        floe_core::bench::step(&mut sim, 0.003);
    }
    bencher.bench_local(|| floe_core::bench::step(&mut sim, 0.003));
}

#[divan::bench(sample_count = 20)]
fn ice_cube_step_10k(bencher: divan::Bencher) {
    let src = floe::scene::Source {
        file: "<bench ice cube>".into(),
        text: floe::bench::ice_cube_scene(10_000, 2, "particle"),
    };
    let scene = src.resolve(16 << 30).expect("benchmark scene");
    let mut sim = floe::scene::build(&scene, &src).expect("benchmark scene");
    for _ in 0..20 {
        floe_core::bench::step(&mut sim, 0.005);
    }
    bencher.bench_local(|| floe_core::bench::step(&mut sim, 0.005));
}
