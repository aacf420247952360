//! The output folder (issue 23, item 1): floe removes or overwrites only
//! files its `.floe-manifest.json` lists and that still match it; the
//! user's files, the input scene and anything behind a link stay as they
//! are, with `--force` too; a pass that fails leaves the previous outputs.

use super::scratch_dir;
use floe::io::out_dir::MANIFEST;
use floe::post::{render, RenderOptions, Style};
use floe::run::{run, RunOptions};
use std::path::{Path, PathBuf};

/// Eight water particles in a small box: each run takes milliseconds.
const TINY: &str = r#"
[simulation]
particle_radius = 0.02
frames = 2
[container]
min = [0.0, 0.0, 0.0]
max = [0.2, 0.2, 0.2]
[[liquid]]
box = { min = [0.04, 0.0, 0.04], max = [0.12, 0.08, 0.12] }
"#;

fn scene_in(dir: &Path) -> PathBuf {
    let scene = dir.join("tiny.toml");
    std::fs::write(&scene, TINY).unwrap();
    scene
}

fn opts(scene: &Path, out: &Path, force: bool) -> RunOptions {
    RunOptions {
        scene: Some(scene.to_path_buf()),
        out: Some(out.to_path_buf()),
        force,
        quiet: true,
        ..Default::default()
    }
}

/// The files the manifest of `out` lists.
fn listed(out: &Path) -> Vec<String> {
    floe::io::out_dir::listed(out).expect("a manifest")
}

/// Every file under `dir` with its bytes (paths relative to it).
fn contents(dir: &Path) -> Vec<(String, Vec<u8>)> {
    fn walk(dir: &Path, base: &Path, out: &mut Vec<(String, Vec<u8>)>) {
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let p = e.path();
            if e.file_type().unwrap().is_dir() {
                walk(&p, base, out);
            } else {
                let rel = p.strip_prefix(base).unwrap().display().to_string();
                out.push((rel, std::fs::read(&p).unwrap()));
            }
        }
    }
    let mut v = Vec::new();
    walk(dir, dir, &mut v);
    v.sort();
    v
}

#[test]
fn a_users_file_under_a_name_floe_writes_is_never_overwritten() {
    let dir = scratch_dir("own_users_names");
    let scene = scene_in(&dir);
    for rel in [
        "stats.jsonl",
        "frames.pvd",
        "frames/frame_00000.vtu",
        "checkpoints/checkpoint_00001.bin",
    ] {
        let out = dir.join("out");
        let _ = std::fs::remove_dir_all(&out);
        let file = out.join(rel);
        std::fs::create_dir_all(file.parent().unwrap()).unwrap();
        std::fs::write(&file, "the user's").unwrap();
        let with = |force| RunOptions {
            checkpoint_every: Some(1),
            ..opts(&scene, &out, force)
        };
        let e = run(&with(false)).unwrap_err().to_string();
        assert!(e.contains(rel) && e.contains("--force"), "{rel}: {e}");
        let e = run(&with(true)).unwrap_err().to_string();
        assert!(e.contains(rel) && e.contains("not floe's"), "{rel}: {e}");
        assert_eq!(std::fs::read_to_string(&file).unwrap(), "the user's");
        // Refused before anything was written.
        assert!(!out.join("frames/frame_00001.vtu").exists(), "{rel}");
    }
    // Files under other names: refused without --force, left as they are
    // with it.
    let out = dir.join("out");
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("thesis.tex"), "mine").unwrap();
    let e = run(&opts(&scene, &out, false)).unwrap_err().to_string();
    assert!(e.contains("thesis.tex") && e.contains("--force"), "{e}");
    run(&opts(&scene, &out, true)).unwrap();
    run(&opts(&scene, &out, false)).unwrap();
    assert_eq!(
        std::fs::read_to_string(out.join("thesis.tex")).unwrap(),
        "mine"
    );
    assert!(!listed(&out).contains(&"thesis.tex".to_string()));
    assert!(listed(&out).contains(&"frames/frame_00002.vtu".to_string()));
}

#[test]
fn only_floes_own_temporary_files_are_cleaned_up() {
    let dir = scratch_dir("own_temporaries");
    let scene = scene_in(&dir);
    let out = dir.join("out");
    run(&opts(&scene, &out, false)).unwrap();
    // A killed run's temporary file (its process is gone), and the user's
    // drafts that merely look temporary.
    let ours = out.join("frames/.floe-tmp.4000000000.7.frame_00001.vtu");
    std::fs::write(&ours, "half a frame").unwrap();
    let drafts = [
        out.join(".draft.tmp.md"),
        out.join("frames/.frame_00001.vtu.tmp12345"),
    ];
    for d in &drafts {
        std::fs::write(d, "the user's").unwrap();
    }
    run(&opts(&scene, &out, false)).unwrap();
    assert!(!ours.exists());
    for d in &drafts {
        assert_eq!(std::fs::read_to_string(d).unwrap(), "the user's");
    }
    // Nothing of floe's left under a temporary name.
    assert!(contents(&out)
        .iter()
        .all(|(rel, _)| !rel.contains(".floe-tmp.") && !rel.contains(".floe-staging.")));
}

#[test]
fn the_input_scene_is_never_overwritten_even_with_force() {
    let dir = scratch_dir("own_input");
    // The scene sits in its output folder as scene.toml: the user's file.
    let inside = dir.join("inside");
    std::fs::create_dir_all(&inside).unwrap();
    std::fs::write(inside.join("scene.toml"), TINY).unwrap();
    for force in [false, true] {
        let e = run(&opts(&inside.join("scene.toml"), &inside, force))
            .unwrap_err()
            .to_string();
        assert!(e.contains("scene.toml"), "{e}");
        assert_eq!(
            std::fs::read_to_string(inside.join("scene.toml")).unwrap(),
            TINY
        );
    }
    // A run's own resolved scene.toml run again into its own folder: it is
    // floe's, but the input of this run.
    let scene = scene_in(&dir);
    let out = dir.join("out");
    run(&opts(&scene, &out, false)).unwrap();
    let resolved = std::fs::read_to_string(out.join("scene.toml")).unwrap();
    for force in [false, true] {
        let e = run(&opts(&out.join("scene.toml"), &out, force))
            .unwrap_err()
            .to_string();
        assert!(e.contains("input of this command"), "{e}");
        assert_eq!(
            std::fs::read_to_string(out.join("scene.toml")).unwrap(),
            resolved
        );
    }
}

#[cfg(unix)]
#[test]
fn nothing_is_removed_or_written_through_a_linked_folder() {
    let dir = scratch_dir("own_link");
    let scene = scene_in(&dir);
    let out = dir.join("out");
    run(&opts(&scene, &out, false)).unwrap();
    // frames/ replaced by a link to a folder of the user's that holds
    // floe-named files.
    let elsewhere = dir.join("elsewhere");
    std::fs::rename(out.join("frames"), &elsewhere).unwrap();
    std::os::unix::fs::symlink(&elsewhere, out.join("frames")).unwrap();
    let before = contents(&elsewhere);
    assert!(!before.is_empty());
    for force in [false, true] {
        let e = run(&opts(&scene, &out, force)).unwrap_err().to_string();
        assert!(e.contains("symbolic link"), "{e}");
        assert!(contents(&elsewhere) == before, "the linked folder changed");
    }
}

#[test]
fn a_failed_render_leaves_the_previous_pictures_as_they_were() {
    let dir = scratch_dir("own_render");
    let scene = scene_in(&dir);
    let out = dir.join("out");
    run(&opts(&scene, &out, false)).unwrap();
    let particles = RenderOptions {
        every: 1,
        size: Some([64, 48]),
        quiet: true,
        ..Default::default()
    };
    let first = render(&out, &particles).unwrap();
    assert_eq!(first.pictures, 3);
    let before = contents(&out.join("render"));
    let gif_and_png = |v: &[(String, Vec<u8>)]| v.iter().filter(|e| !e.0.ends_with(".mp4")).count();
    assert_eq!(gif_and_png(&before), 4, "three pictures and the animation");
    // No surfaces were made: a surface render fails at its first frame.
    let surface = RenderOptions {
        style: Style::Surface,
        ..particles.clone()
    };
    let e = render(&out, &surface).unwrap_err().to_string();
    assert!(e.contains("floe surface"), "{e}");
    assert!(
        contents(&out.join("render")) == before,
        "the pictures changed"
    );
    // A render of fewer frames replaces them all: no stale picture stays.
    let one = RenderOptions {
        frames: Some(vec![1]),
        ..particles
    };
    render(&out, &one).unwrap();
    let names: Vec<String> = contents(&out.join("render"))
        .into_iter()
        .map(|e| e.0)
        .filter(|n| !n.ends_with(".mp4"))
        .collect();
    assert_eq!(names, ["animation.gif", "frame_00001.png"]);
    assert!(listed(&out).contains(&"render/frame_00001.png".to_string()));
    assert!(!listed(&out).contains(&"render/frame_00000.png".to_string()));
}

#[test]
fn a_file_changed_since_floe_wrote_it_is_the_users() {
    let dir = scratch_dir("own_changed");
    let scene = scene_in(&dir);
    let out = dir.join("out");
    run(&opts(&scene, &out, false)).unwrap();
    // An edited frame that a shorter run would remove as stale stays.
    std::fs::write(out.join("frames/frame_00002.vtu"), "annotated").unwrap();
    run(&RunOptions {
        frames: Some(1),
        ..opts(&scene, &out, false)
    })
    .unwrap();
    assert_eq!(
        std::fs::read_to_string(out.join("frames/frame_00002.vtu")).unwrap(),
        "annotated"
    );
    assert!(!listed(&out).contains(&"frames/frame_00002.vtu".to_string()));
    // An edited file the run must write again stops it, before anything
    // of the earlier run is removed.
    let stats = std::fs::read_to_string(out.join("stats.jsonl")).unwrap() + "my note\n";
    std::fs::write(out.join("stats.jsonl"), &stats).unwrap();
    let e = run(&opts(&scene, &out, true)).unwrap_err().to_string();
    assert!(
        e.contains("stats.jsonl") && e.contains("changed since floe wrote it"),
        "{e}"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("stats.jsonl")).unwrap(),
        stats
    );
    assert!(out.join("frames/frame_00001.vtu").exists());
}

/// An output folder of a floe from before manifests: its files are taken
/// over once, with a warning that names them; the user's stay the user's.
#[test]
fn a_folder_of_an_earlier_floe_is_taken_over_with_a_warning() {
    let dir = scratch_dir("own_take_over");
    let scene = scene_in(&dir);
    let out = dir.join("out");
    run(&opts(&scene, &out, false)).unwrap();
    std::fs::remove_file(out.join(MANIFEST)).unwrap();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let result = std::process::Command::new(env!("CARGO_BIN_EXE_floe"))
        .arg("run")
        .arg(&scene)
        .arg("--out")
        .arg(&out)
        .args(["--frames", "1"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert!(result.status.success(), "{stderr}");
    assert!(
        stderr.contains("taking over")
            && stderr.contains("stats.jsonl")
            && stderr.contains("frames/frame_00002.vtu"),
        "{stderr}"
    );
    // The earlier run's frame 2 went as stale; the notes stayed.
    assert!(!out.join("frames/frame_00002.vtu").exists());
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );
    let files = listed(&out);
    assert!(files.contains(&"frames/frame_00001.vtu".to_string()));
    assert!(!files.contains(&"notes.txt".to_string()));
    // Taken over once: the next run warns no more.
    let again = std::process::Command::new(env!("CARGO_BIN_EXE_floe"))
        .arg("run")
        .arg(&scene)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(again.status.success());
    assert!(!String::from_utf8_lossy(&again.stderr).contains("taking over"));
    // A folder of floe-named files without a scene.toml is not a run of
    // floe's: refused.
    let other = dir.join("other");
    std::fs::create_dir_all(other.join("frames")).unwrap();
    std::fs::write(other.join("frames/frame_00000.vtu"), "the user's").unwrap();
    let e = run(&opts(&scene, &other, false)).unwrap_err().to_string();
    assert!(
        e.contains("frame_00000.vtu") && e.contains("--force"),
        "{e}"
    );
}

/// A run killed (SIGKILL, no chance to tidy up) leaves nothing that the
/// next command takes for the user's: it resumes, and a new run replaces
/// every file it wrote.
#[cfg(unix)]
#[test]
fn a_killed_run_leaves_only_files_floe_knows_are_its_own() {
    let dir = scratch_dir("own_killed");
    let scene = scene_in(&dir);
    let out = dir.join("out");
    let args = ["--frames", "100000", "--checkpoint-every", "2"];
    let mut child = super::floe_running(&scene, &args, &out, 40);
    let lines = || super::stats_lines(&out);
    child.kill().unwrap();
    child.wait().unwrap();
    let frames = lines() as u32 + 4;
    run(&RunOptions {
        resume: Some(out.clone()),
        frames: Some(frames),
        quiet: true,
        ..Default::default()
    })
    .unwrap();
    assert_eq!(lines() as u32, frames + 1, "frames 0..={frames} once each");
    // Every file a frame left is floe's: a fresh, shorter run removes them.
    run(&RunOptions {
        frames: Some(1),
        ..opts(&scene, &out, false)
    })
    .unwrap();
    let left: Vec<String> = contents(&out.join("frames"))
        .into_iter()
        .map(|e| e.0)
        .collect();
    assert_eq!(left, ["frame_00000.vtu", "frame_00001.vtu"]);
}
