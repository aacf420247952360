//! The documents stay true to the code: every source file is named in
//! ARCHITECTURE.md's code map, the README gives the two set-up commands,
//! the scene reference shows the defaults, every link between the documents
//! leads to a file, and every document the code cites exists.

use std::path::{Path, PathBuf};

/// Every `.rs` file under `dir`, in every folder below it.
fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut files = vec![];
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            files.extend(rust_files(&path));
        } else if path.extension().is_some_and(|e| e == "rs") {
            files.push(path);
        }
    }
    files
}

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

/// The scene reference (docs/scenes.md) shows the defaults a scene gets:
/// every key it gives under `[simulation]`, `[thermal]`, `[air]` and
/// `[materials.water]` has the value of the core's defaults (`Params`, the
/// water preset), so a default changed in the code cannot leave the
/// documented one behind.
#[test]
fn the_scene_reference_shows_the_defaults() {
    use floe::scene::{AirSection, MaterialSection, SimulationSection, ThermalSection};
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let reference = std::fs::read_to_string(root.join("docs/scenes.md")).unwrap();
    let section = &reference[reference.find("## Scene files").expect("a scene reference")..];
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
            assert!(same, "docs/scenes.md [{name}] {key} = {value}, default {d}");
            compared += 1;
        }
    }
    assert!(compared > 40, "only {compared} keys compared");
}

/// The reference's `[materials.water]` lines are the material key table
/// (`floe::scene::MATERIAL_KEYS`) as `material_reference` writes it: every
/// key, its value in the preset and its unit and meaning, so a key added to
/// the table (one line there) cannot be missing from the reference.
#[test]
fn the_scene_reference_lists_every_material_key() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let reference = std::fs::read_to_string(root.join("docs/scenes.md")).unwrap();
    let expected = floe::scene::material_reference();
    assert!(
        reference.contains(&expected),
        "docs/scenes.md's [materials.water] keys are not the key table's; they should read:\n{expected}"
    );
}

/// ARCHITECTURE.md's first invariant: the engine does no I/O. No print,
/// file or stdio call in `crates/floe-core/src` outside its test modules
/// (everything after a file's `#[cfg(test)]`).
#[test]
fn the_engine_does_no_io() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/floe-core/src");
    let files = rust_files(&root);
    assert!(files.len() > 10, "{files:?}");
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

/// Every relative link in README.md, ARCHITECTURE.md, DECISIONS.md and the
/// pages of `docs/` (`[text](target)` and `![alt](target)`, outside code
/// blocks) leads to a file or folder that exists, so moving a page cannot
/// leave a dead link behind. Web addresses and links within a page
/// (`#...`) are not checked; a `#fragment` after a path is ignored.
#[test]
fn every_link_between_the_documents_leads_to_a_file() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut pages: Vec<PathBuf> = ["README.md", "ARCHITECTURE.md", "DECISIONS.md"]
        .iter()
        .map(|name| root.join(name))
        .collect();
    for entry in std::fs::read_dir(root.join("docs")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "md") {
            pages.push(path);
        }
    }
    let mut checked = 0;
    let mut dead = vec![];
    for page in &pages {
        let text = std::fs::read_to_string(page).unwrap();
        let mut in_code = false;
        for (n, line) in text.lines().enumerate() {
            if line.trim_start().starts_with("```") {
                in_code = !in_code;
            }
            if in_code {
                continue;
            }
            let mut rest = line;
            while let Some(at) = rest.find("](") {
                rest = &rest[at + 2..];
                let Some(end) = rest.find(')') else { break };
                let target = rest[..end].split_whitespace().next().unwrap_or("");
                rest = &rest[end..];
                if target.is_empty()
                    || target.starts_with('#')
                    || target.starts_with("http://")
                    || target.starts_with("https://")
                    || target.starts_with("mailto:")
                {
                    continue;
                }
                let file = target.split('#').next().unwrap();
                checked += 1;
                if !page.parent().unwrap().join(file).exists() {
                    dead.push(format!("{}:{}: {target}", page.display(), n + 1));
                }
            }
        }
    }
    assert!(checked > 10, "only {checked} links found");
    assert!(dead.is_empty(), "links to no file:\n{}", dead.join("\n"));
}

/// Every Markdown document the Rust sources cite (a word ending in `.md`
/// in `crates/floe-core/src`, `src`, `tests` and `benches`, comments
/// included) is a file of the repository, named by its path from the
/// repository's root: "docs/design.md §2" is a citation a reader can
/// follow, a document that is not in the repository is not. Names that
/// start with a dot (temporary files in the output-folder tests) are file
/// names, not citations.
#[test]
fn every_document_the_code_cites_exists() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = vec![];
    for dir in ["crates/floe-core/src", "src", "tests", "benches"] {
        files.extend(rust_files(&root.join(dir)));
    }
    let in_name = |c: char| c.is_ascii_alphanumeric() || "_-./".contains(c);
    let mut cited = 0;
    let mut missing = vec![];
    for path in files {
        let text = std::fs::read_to_string(&path).unwrap();
        for (n, line) in text.lines().enumerate() {
            let mut from = 0;
            while let Some(at) = line[from..].find(".md") {
                let end = from + at + 3;
                from = end;
                let next = line[end..].chars().next();
                if next.is_some_and(|c| c.is_ascii_alphanumeric()) {
                    continue; // not a `.md` ending
                }
                let start = line[..end]
                    .char_indices()
                    .rev()
                    .take_while(|&(_, c)| in_name(c))
                    .last()
                    .map_or(end, |(i, _)| i);
                let name = &line[start..end];
                if name.starts_with('.') {
                    continue;
                }
                cited += 1;
                if !root.join(name).is_file() {
                    missing.push(format!("{}:{}: {name}", path.display(), n + 1));
                }
            }
        }
    }
    assert!(cited > 10, "only {cited} citations found");
    assert!(
        missing.is_empty(),
        "the code cites documents that are not in the repository:\n{}",
        missing.join("\n")
    );
}
