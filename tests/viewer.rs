//! The live viewer in a real browser: headless Chromium (Debian's
//! `chromium`) driven by `playwright-core` (npm, installed by `.ci/run`
//! into `target/browser-tools`). Its own test binary with one test, so it
//! runs alone. Skipped with a message when either tool is missing on a
//! developer's machine; a failure under CI (`CI=true`).

use std::path::{Path, PathBuf};
use std::process::Command;

#[path = "suite/serve_scene.rs"]
mod serve_scene;

fn chromium() -> Option<PathBuf> {
    ["/usr/bin/chromium", "/usr/bin/chromium-browser"]
        .iter()
        .map(PathBuf::from)
        .find(|p| p.exists())
}

fn tools() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("target/browser-tools/node_modules")
}

fn available() -> Option<PathBuf> {
    let chromium = chromium()?;
    let playwright = Command::new("node")
        .args(["-e", "require.resolve('playwright-core')"])
        .env("NODE_PATH", tools())
        .output()
        .is_ok_and(|o| o.status.success());
    playwright.then_some(chromium)
}

#[test]
fn the_viewer_draws_the_run_and_its_air_slider_warms_the_water() {
    let Some(chromium) = available() else {
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("chromium or playwright-core is missing: .ci/run should have installed them");
        }
        eprintln!("skipped: needs Debian's chromium and playwright-core (npm install --prefix target/browser-tools playwright-core)");
        return;
    };
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("viewer");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("pool.toml");
    std::fs::write(&scene, serve_scene::SCENE).unwrap();
    let server = floe::serve::start(&floe::serve::ServeOptions {
        scene: Some(scene),
        port: 0,
        quiet: true,
        ..Default::default()
    })
    .unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/browser/viewer.cjs");
    let out = Command::new("node")
        .arg(script)
        .arg(format!("http://{}/", server.address))
        .arg(&chromium)
        .env("NODE_PATH", tools())
        .output()
        .unwrap();
    server.stop();
    println!("{}", String::from_utf8_lossy(&out.stdout));
    assert!(
        out.status.success(),
        "the viewer test failed:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}
