//! The documents stay true to the code: every source file is named in
//! ARCHITECTURE.md's code map, and the README gives the two set-up commands.

use std::path::Path;

#[test]
fn architecture_names_every_source_file() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let arch = std::fs::read_to_string(root.join("ARCHITECTURE.md")).unwrap();
    // Paths relative to each crate's `src/`, as the code map writes them,
    // in every folder below it.
    fn walk(dir: &Path, sub: &str, found: &mut Vec<String>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            if path.is_dir() {
                walk(&path, &format!("{sub}{name}/"), found);
            } else if path.extension().is_some_and(|e| e == "rs") {
                found.push(format!("{sub}{name}"));
            }
        }
    }
    for src in ["crates/floe-core/src", "src"] {
        let mut found = Vec::new();
        walk(&root.join(src), "", &mut found);
        assert!(found.len() > 10, "{src}: {found:?}");
        for rel in found {
            assert!(
                arch.contains(&format!("`{rel}`")),
                "ARCHITECTURE.md does not mention `{rel}` ({src})"
            );
        }
    }
}

#[test]
fn readme_gives_the_two_commands_and_ci_runs_the_tests() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    assert!(readme.contains("cargo run --release"));
    assert!(readme.contains("cargo test --release"));
    let ci = std::fs::read_to_string(root.join(".ci/run")).unwrap();
    assert!(ci.contains("cargo test --release"));
}

/// The README's scene reference shows the defaults a scene gets: every
/// key it gives under `[simulation]`, `[thermal]`, `[air]` and
/// `[materials.water]` has the value of the core's defaults (`Params`, the
/// water preset), so a default changed in the code cannot leave the
/// documented one behind.
#[test]
fn the_readme_scene_reference_shows_the_defaults() {
    use floe::scene::{AirSection, MaterialSection, SimulationSection, ThermalSection};
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let section = &readme[readme.find("## Scene files").expect("a scene reference")..];
    let start = section.find("```toml\n").expect("a toml block") + 8;
    let block = &section[start..start + section[start..].find("```").unwrap()];
    let documented: toml::Table = block.parse().expect("the reference parses as TOML");
    let table = |v: String| v.parse::<toml::Table>().unwrap();
    let defaults = [
        (
            "simulation",
            table(toml::to_string(&SimulationSection::default()).unwrap()),
        ),
        (
            "thermal",
            table(toml::to_string(&ThermalSection::default()).unwrap()),
        ),
        (
            "air",
            table(toml::to_string(&AirSection::default()).unwrap()),
        ),
        (
            "materials.water",
            table(toml::to_string(&MaterialSection::preset("water").unwrap()).unwrap()),
        ),
    ];
    let mut compared = 0;
    for (name, default) in defaults {
        let mut doc = &documented;
        for part in name.split('.') {
            doc = doc[part].as_table().unwrap();
        }
        for (key, value) in doc {
            let Some(d) = default.get(key) else { continue };
            // Integers and floats compare as numbers (`frame_rate = 30`).
            let number = |v: &toml::Value| v.as_float().or(v.as_integer().map(|i| i as f64));
            let same = match (number(value), number(d)) {
                (Some(a), Some(b)) => (a - b).abs() <= 1e-6 * b.abs(),
                _ => value == d,
            };
            assert!(same, "README [{name}] {key} = {value}, the default is {d}");
            compared += 1;
        }
    }
    assert!(compared > 40, "only {compared} keys compared");
}

/// ARCHITECTURE.md's first invariant: the engine does no I/O. No print,
/// file or stdio call in `crates/floe-core/src` outside its test modules
/// (everything after a file's `#[cfg(test)]`).
#[test]
fn the_engine_does_no_io() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/floe-core/src");
    let mut files = vec![];
    for dir in [root.clone(), root.join("sph")] {
        for e in std::fs::read_dir(dir).unwrap() {
            let path = e.unwrap().path();
            if path.extension().is_some_and(|x| x == "rs") {
                files.push(path);
            }
        }
    }
    let banned = [
        "println!",
        "eprintln!",
        "print!(",
        "eprint!(",
        "dbg!(",
        "std::fs",
        "std::io",
    ];
    let mut found = vec![];
    for path in files {
        let text = std::fs::read_to_string(&path).unwrap();
        let body = text.split("#[cfg(test)]").next().unwrap();
        for (n, line) in body.lines().enumerate() {
            let code = line.split("//").next().unwrap();
            if banned.iter().any(|b| code.contains(b)) {
                found.push(format!("{}:{}: {}", path.display(), n + 1, line.trim()));
            }
        }
    }
    assert!(found.is_empty(), "I/O in the engine:\n{}", found.join("\n"));
}
