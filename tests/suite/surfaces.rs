//! Surface meshes (`floe run --surface`, `floe surface OUT_DIR`): closed
//! meshes of each part that hold its particles' volume, the same whether
//! made during the run or afterwards, in files other tools open.

use super::outputs::{has_meshio, run_python};
use super::scratch_dir;
use floe::post::surfaces;
use floe::run::{run, RunOptions};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// A resting ice block and, apart from it, a block of water, at 1 cm
/// particles; both keep their volume over the two frames.
const SCENE: &str = r#"
[simulation]
particle_radius = 0.01
frames = 2
[container]
min = [0.0, 0.0, 0.0]
max = [0.5, 0.3, 0.24]
[[solid]]
box = { min = [0.02, 0.0, 0.04], max = [0.18, 0.16, 0.2] }
temperature = -20.0
[[liquid]]
box = { min = [0.3, 0.0, 0.04], max = [0.46, 0.12, 0.2] }
temperature = 20.0
[air]
temperature = -20.0
"#;

fn run_scene(name: &str, surface: bool, formats: &[&str]) -> (PathBuf, usize) {
    let dir = scratch_dir(name);
    let scene = dir.join("blocks.toml");
    let mut text = SCENE.to_string();
    text += &format!(
        "[output.surface]\nformat = [{}]\n",
        formats
            .iter()
            .map(|f| format!("\"{f}\""))
            .collect::<Vec<_>>()
            .join(", ")
    );
    std::fs::write(&scene, text).unwrap();
    let out = dir.join("out");
    let summary = run(&RunOptions {
        scene: Some(scene),
        out: Some(out.clone()),
        surface,
        quiet: true,
        ..Default::default()
    })
    .unwrap();
    (out, summary.particles)
}

/// Every edge of `triangles` is used once each way.
fn closed(triangles: &[[u32; 3]]) -> bool {
    let mut edges = HashMap::new();
    for t in triangles {
        for k in 0..3 {
            *edges.entry((t[k], t[(k + 1) % 3])).or_insert(0) += 1;
        }
    }
    edges
        .iter()
        .all(|(&(a, b), &n)| n == 1 && edges.get(&(b, a)) == Some(&1))
}

fn volume(m: &floe::mesh::Mesh) -> f64 {
    let mesh = floe::surface::Mesh {
        vertices: m.vertices.iter().map(|v| v.to_array()).collect(),
        triangles: m.triangles.clone(),
    };
    mesh.volume()
}

fn path(out: &Path, part: &str, frame: u32, ext: &str) -> PathBuf {
    out.join(format!("surfaces/{part}_{frame:05}.{ext}"))
}

#[test]
fn a_run_with_surfaces_writes_a_closed_mesh_of_each_part_holding_its_volume() {
    let (out, _) = run_scene("surfaces_run", true, &["obj", "ply", "vtu"]);
    // Each particle has a lattice cell of (2 cm)³. A block's surface rounds
    // its edges and corners over about a particle radius, some 5% of an
    // 8-particle cube (a ball's surface holds its volume within 1%:
    // `floe::surface`'s unit test).
    let cell = 0.02f64.powi(3);
    for frame in 0..=2 {
        let points =
            floe::io::frames::read(&out.join(format!("frames/frame_{frame:05}.vtu"))).unwrap();
        let (liquid, solid) = floe::surface::split(&points.x, &points.beta);
        assert_eq!(
            (solid.len(), liquid.len()),
            (512, 384),
            "8³ ice, 8 × 6 × 8 water"
        );
        for (part, particles) in [
            ("solid", solid.len() as f64),
            ("liquid", liquid.len() as f64),
        ] {
            let obj = floe::mesh::read(&path(&out, part, frame, "obj")).unwrap();
            let ply = floe::mesh::read(&path(&out, part, frame, "ply")).unwrap();
            assert!(path(&out, part, frame, "vtu").exists());
            assert_eq!(obj.triangles, ply.triangles, "{part} {frame}");
            assert_eq!(obj.vertices.len(), ply.vertices.len());
            assert!(closed(&obj.triangles), "{part} {frame}: an open mesh");
            let v = volume(&obj) / (particles * cell);
            println!(
                "frame {frame} {part}: {} triangles, volume {v:.3} of its particles'",
                obj.triangles.len()
            );
            assert!(
                (0.9..1.1).contains(&v),
                "{part} {frame}: volume {v:.3} of its particles'"
            );
        }
    }
    // The time of the surfaces is in the frame's stats line.
    let stats = std::fs::read_to_string(out.join("stats.jsonl")).unwrap();
    for line in stats.lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        let ms = v["surface_ms"].as_f64().expect("surface_ms in every line");
        assert!(ms > 0.0 && ms < 60_000.0, "surface_ms {ms}");
    }
}

#[test]
fn surfaces_made_after_a_run_match_those_made_during_it_and_a_bad_frame_is_named() {
    let (during, _) = run_scene("surfaces_during", true, &["obj"]);
    let (after, _) = run_scene("surfaces_after", false, &["obj"]);
    assert!(!after.join("surfaces").exists(), "no surfaces unless asked");
    // A corrupt frame: named and skipped, the others still made.
    std::fs::write(after.join("frames/frame_00001.vtu"), "not a frame").unwrap();
    let summary = surfaces(&after, None, true).unwrap();
    assert_eq!(summary.frames, 2);
    assert_eq!(summary.skipped.len(), 1);
    assert!(
        summary.skipped[0].contains("frame_00001.vtu"),
        "{:?}",
        summary.skipped
    );
    assert!(!path(&after, "solid", 1, "obj").exists());
    for frame in [0, 2] {
        for part in ["solid", "liquid"] {
            let a = floe::mesh::read(&path(&during, part, frame, "obj")).unwrap();
            let b = floe::mesh::read(&path(&after, part, frame, "obj")).unwrap();
            // The same particles: the same surface, whatever order the
            // reconstruction's threads put it together in.
            assert_eq!(a.triangles.len(), b.triangles.len(), "{part} {frame}");
            let (va, vb) = (volume(&a), volume(&b));
            assert!(
                (va - vb).abs() < 1e-6 * va,
                "{part} {frame}: {va} against {vb}"
            );
        }
    }
    // A folder that is not a run's: a message that says what to give.
    let e = surfaces(&after.join("surfaces"), None, true).unwrap_err();
    assert!(e.0.contains("output folder of a `floe run`"), "{e}");
    let e = surfaces(&after, Some(&["stl".to_string()]), true).unwrap_err();
    assert!(e.0.contains("obj, ply and/or vtu"), "{e}");
}

#[test]
fn meshio_opens_the_surface_meshes() {
    if !has_meshio() {
        return;
    }
    let (out, _) = run_scene("surfaces_meshio", true, &["obj", "ply", "vtu"]);
    let mut args = vec![out.display().to_string()];
    for part in ["liquid", "solid"] {
        let m = floe::mesh::read(&path(&out, part, 1, "obj")).unwrap();
        args.push(format!("{part}:{}:{}", m.vertices.len(), m.triangles.len()));
    }
    run_python("read_surfaces.py", &args, "the surfaces");
}

#[test]
fn surfaces_made_beside_a_run_of_one_thread_finish_with_it() {
    // The surfaces' worker shares the run's pool; with one thread the frame
    // loop must run the surfaces' work itself while it waits, or both wait
    // for ever.
    let (done, wait) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let dir = scratch_dir("surfaces_one_thread");
        let scene = dir.join("blocks.toml");
        std::fs::write(&scene, SCENE).unwrap();
        let out = dir.join("out");
        run(&RunOptions {
            scene: Some(scene),
            out: Some(out.clone()),
            threads: Some(1),
            surface: true,
            quiet: true,
            ..Default::default()
        })
        .unwrap();
        let _ = done.send(out);
    });
    let out = wait
        .recv_timeout(std::time::Duration::from_secs(120))
        .expect("the run with surfaces on one thread did not finish");
    for frame in 0..=2 {
        assert!(path(&out, "liquid", frame, "obj").exists());
        assert!(path(&out, "solid", frame, "obj").exists());
    }
    let lines = std::fs::read_to_string(out.join("stats.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), 3);
    assert!(lines.lines().all(|l| l.contains("surface_ms")));
}
