//! The engine's cargo features change what it may call, never what it
//! computes.
//!
//! - `frames_are_the_same_with_or_without_features`: a small scene of water
//!   and melting ice stepped through the public API gives frames whose
//!   digest is recorded in `tests/golden/features.txt`. CI runs this test in
//!   the default build (rayon, serde, timing) and again with
//!   `--no-default-features` (one thread, no serde, no clock): both must
//!   match the same record, so the two builds' frames are equal byte for
//!   byte. After a change of the physics, `FLOE_GOLDEN_RECORD=1` writes the
//!   record again (say why in the commit).
//! - `no_clock_threads_or_files_outside_their_features`: the engine's
//!   sources name `std::time`, `std::thread` and `std::fs` only in modules
//!   that a feature compiles in, or in tests.

use floe_core::*;
use std::path::Path;

/// 64-bit FNV-1a over the bytes of every field a frame writes.
struct Digest(u64);

impl Digest {
    fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
    fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 = (self.0 ^ x as u64).wrapping_mul(0x0100_0000_01b3);
        }
    }
    fn floats(&mut self, v: impl IntoIterator<Item = f32>) {
        for x in v {
            self.bytes(&x.to_bits().to_le_bytes());
        }
    }
}

fn frame_digest(sim: &Simulation) -> u64 {
    let p = sim.particles();
    let mut d = Digest::new();
    d.floats(p.x.iter().flat_map(|x| x.to_array()));
    d.floats(p.v.iter().flat_map(|v| v.to_array()));
    d.floats(p.density.iter().copied());
    d.floats(p.beta.iter().copied());
    for (t, h) in p.temperature.iter().zip(&p.enthalpy) {
        d.bytes(&t.to_bits().to_le_bytes());
        d.bytes(&h.to_bits().to_le_bytes());
    }
    d.bytes(&p.phase.iter().map(|&f| f as u8).collect::<Vec<_>>());
    d.bytes(
        &p.id
            .iter()
            .flat_map(|i| i.to_le_bytes())
            .collect::<Vec<_>>(),
    );
    d.0
}

/// Warm water poured onto a cube of ice at its melting point, in the
/// coupled mode: every stage runs (the solid melts in the first frames).
fn scene() -> Simulation {
    let box_of = |min: [f32; 3], max: [f32; 3]| Shape::Box {
        min: min.into(),
        max: max.into(),
    };
    let setup = Setup {
        params: Params {
            particle_radius: 0.01,
            container_max: Vec3::new(0.24, 0.4, 0.24),
            coupling: Coupling::Coupled,
            air_temperature: 60.0,
            // Heat runs 10⁵ times faster than the motion: melting
            // within the six frames.
            thermal_time_scale: 100_000.0,
            ..Params::default()
        },
        liquids: vec![LiquidBlock {
            material: 0,
            shape: box_of([0.02, 0.18, 0.02], [0.22, 0.3, 0.22]),
            temperature: 80.0,
            velocity: Vec3::new(0.0, -0.5, 0.0),
            settle: 0.0,
        }],
        solids: vec![SolidBlock {
            material: 0,
            shape: box_of([0.06, 0.0, 0.06], [0.18, 0.12, 0.18]),
            temperature: -0.01,
            velocity: Vec3::ZERO,
            angular_velocity: Vec3::ZERO,
            pinned: false,
            pinned_region: None,
        }],
        obstacles: vec![],
    };
    setup.build(None).expect("the scene builds")
}

const FRAMES: usize = 6;

#[test]
fn frames_are_the_same_with_or_without_features() {
    let mut sim = scene();
    let mut lines = vec![format!("0 {:016x}", frame_digest(&sim))];
    let mut melted = 0;
    for k in 1..FRAMES {
        let report = sim.advance(1.0 / 30.0).expect("the scene runs");
        melted += report.melted;
        lines.push(format!("{k} {:016x}", frame_digest(&sim)));
    }
    assert!(melted > 0, "the ice melts, so that stage 4 runs");
    let features: Vec<&str> = [
        cfg!(feature = "rayon").then_some("rayon"),
        cfg!(feature = "serde").then_some("serde"),
        cfg!(feature = "timing").then_some("timing"),
    ]
    .into_iter()
    .flatten()
    .collect();
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/features.txt");
    let header = "# Digests (FNV-1a) of frames 0-5 of tests/features.rs's scene, one per line.\n";
    let text = format!("{header}{}\n", lines.join("\n"));
    if std::env::var_os("FLOE_GOLDEN_RECORD").is_some() {
        std::fs::write(&path, &text).unwrap();
        eprintln!("recorded {} with features {features:?}", path.display());
        return;
    }
    let recorded = std::fs::read_to_string(&path).expect("tests/golden/features.txt");
    assert_eq!(
        recorded, text,
        "the frames with features {features:?} differ from the record \
         (FLOE_GOLDEN_RECORD=1 writes it again after a change of the physics)"
    );
}

/// A module is compiled only with a feature when lib.rs declares it under
/// `#[cfg(feature = "...")]`.
fn feature_modules(lib: &str) -> Vec<String> {
    let lines: Vec<&str> = lib.lines().collect();
    let mut out = Vec::new();
    for w in lines.windows(2) {
        if w[0].trim_start().starts_with("#[cfg(feature") {
            if let Some(name) = w[1].trim().strip_prefix("mod ") {
                out.push(name.trim_end_matches(';').to_string());
            }
        }
    }
    out
}

#[test]
fn no_clock_threads_or_files_outside_their_features() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let lib = std::fs::read_to_string(src.join("lib.rs")).unwrap();
    let gated = feature_modules(&lib);
    assert!(gated.contains(&"clock".to_string()), "{gated:?}");
    let mut files = Vec::new();
    let mut dirs = vec![src.clone()];
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                dirs.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                files.push(path);
            }
        }
    }
    assert!(files.len() > 20, "found the sources: {}", files.len());
    let mut found = Vec::new();
    for path in files {
        let module = path.file_stem().unwrap().to_string_lossy().to_string();
        if gated.contains(&module) {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        // Tests sit at the end of a file, in their own module.
        let code = text.split("#[cfg(test)]\nmod ").next().unwrap();
        // The allocation counter of the crate's tests lives in lib.rs.
        let code = code.split("#[cfg(test)]\npub(crate) mod ").next().unwrap();
        for (n, line) in code.lines().enumerate() {
            let line = line.split("//").next().unwrap();
            for name in ["std::time", "std::thread", "std::fs", "Instant"] {
                if line.contains(name) {
                    found.push(format!("{}:{}: {name}", path.display(), n + 1));
                }
            }
        }
    }
    assert!(found.is_empty(), "outside a feature's module: {found:?}");
}
