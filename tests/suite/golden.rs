//! The frames of every shipped scene, byte for byte: frames 0–30 of each
//! scene in `scenes/` and 0–5 of each in `scenes/fine/`, against the
//! SHA-256 recorded in `tests/golden/frames.sha256` (recorded at a3e928e,
//! before the redesign of issue 24). A change that moves a frame on
//! purpose says so in its commit and records the new hashes:
//! `FLOE_GOLDEN_RECORD=1 cargo test --release golden -- --ignored`.
//!
//! Ignored tier: some 10 minutes on 2 cores. Run it with
//! `cargo test --release golden -- --ignored`.

use sha2::{Digest, Sha256};
use std::fmt::Write as _;
use std::path::Path;

/// `(scene folder, frames after the initial one)`.
const SETS: [(&str, usize); 2] = [("scenes", 30), ("scenes/fine", 5)];

fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .fold(String::new(), |mut s, b| {
            let _ = write!(s, "{b:02x}");
            s
        })
}

/// `sha256sum`-style lines (`<hash>  <scene>/frames/<file>`) of the frames
/// of every shipped scene, run now.
fn frame_hashes() -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out_root = super::scratch_dir("golden");
    let mut lines = String::new();
    for (folder, frames) in SETS {
        let mut scenes: Vec<_> = std::fs::read_dir(root.join(folder))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .collect();
        scenes.sort();
        for scene in scenes {
            let stem = scene.file_stem().unwrap().to_string_lossy();
            let name = match folder.strip_prefix("scenes/") {
                Some(sub) => format!("{sub}/{stem}"),
                None => stem.into_owned(),
            };
            let out = out_root.join(&name);
            let status = std::process::Command::new(env!("CARGO_BIN_EXE_floe"))
                .arg("run")
                .arg(&scene)
                .args(["--frames", &frames.to_string(), "--out"])
                .arg(&out)
                .stdout(std::process::Stdio::null())
                .status()
                .unwrap();
            assert!(status.success(), "{}: {status}", scene.display());
            let mut files: Vec<_> = std::fs::read_dir(out.join("frames"))
                .unwrap()
                .map(|e| e.unwrap().path())
                .collect();
            files.sort();
            assert_eq!(files.len(), frames + 1, "{name}: {files:?}");
            for file in files {
                let bytes = std::fs::read(&file).unwrap();
                let file = file.file_name().unwrap().to_string_lossy().into_owned();
                let _ = writeln!(lines, "{}  {name}/frames/{file}", sha256_hex(&bytes));
            }
        }
    }
    lines
}

#[test]
#[ignore = "golden tier: every shipped scene's frames, some 10 minutes"]
fn every_shipped_scene_writes_its_recorded_frames() {
    let recorded = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/frames.sha256");
    let now = frame_hashes();
    if std::env::var_os("FLOE_GOLDEN_RECORD").is_some() {
        std::fs::write(&recorded, &now).unwrap();
        return;
    }
    let before = std::fs::read_to_string(&recorded).unwrap();
    let differ: Vec<_> = before
        .lines()
        .zip(now.lines())
        .filter(|(a, b)| a != b)
        .map(|(a, _)| a.split_once("  ").map_or(a, |(_, f)| f))
        .collect();
    assert_eq!(
        before.lines().count(),
        now.lines().count(),
        "frames written"
    );
    assert!(differ.is_empty(), "frames that changed: {differ:#?}");
}
