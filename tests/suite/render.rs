//! `floe render`: pictures that show what the scene holds where it holds
//! it, an animation of them, and clear refusals.

use super::scratch_dir;
use floe::post::{render, RenderOptions, Style};
use floe::run::{run, RunOptions};
use std::path::{Path, PathBuf};

/// Ice at −20 °C on the left, water at 60 °C on the right, seen from the
/// front at the blocks' height (the floor edge-on).
const SCENE: &str = r#"
[simulation]
particle_radius = 0.01
frames = 2
[container]
min = [0.0, 0.0, 0.0]
max = [0.5, 0.3, 0.2]
[[solid]]
box = { min = [0.04, 0.0, 0.04], max = [0.2, 0.16, 0.16] }
temperature = -20.0
[[liquid]]
box = { min = [0.3, 0.0, 0.04], max = [0.46, 0.16, 0.16] }
temperature = 60.0
[render]
eye = [0.25, 0.08, 1.2]
target = [0.25, 0.08, 0.1]
fov = 30.0
size = [320, 200]
"#;

fn run_scene(name: &str) -> PathBuf {
    let dir = scratch_dir(name);
    let scene = dir.join("two_blocks.toml");
    std::fs::write(&scene, SCENE).unwrap();
    let out = dir.join("out");
    run(&RunOptions {
        scene: Some(scene),
        out: Some(out.clone()),
        quiet: true,
        ..Default::default()
    })
    .unwrap();
    out
}

/// The picture's pixels (RGB, 0–1) and its width.
fn pixels(path: &Path) -> (Vec<[f32; 3]>, usize) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    let px = buf[..info.buffer_size()]
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]].map(|v| v as f32 / 255.0))
        .collect();
    (px, info.width as usize)
}

/// Pixels of the left and right halves (the blocks' rows only) that `is`
/// picks.
fn halves(px: &[[f32; 3]], width: usize, is: impl Fn([f32; 3]) -> bool) -> (usize, usize) {
    let (mut left, mut right) = (0, 0);
    for (k, &c) in px.iter().enumerate() {
        let (x, y) = (k % width, k / width);
        if !(60..180).contains(&y) || !is(c) {
            continue;
        }
        if x < width / 2 {
            left += 1;
        } else {
            right += 1;
        }
    }
    (left, right)
}

#[test]
fn pictures_show_the_phases_and_temperatures_where_the_scene_puts_them() {
    let out = run_scene("render_two_blocks");
    let mut opts = RenderOptions {
        quiet: true,
        ..Default::default()
    };
    let summary = render(&out, &opts).unwrap();
    assert_eq!(summary.pictures, 3);
    assert!(summary.skipped.is_empty());
    let (px, w) = pixels(&out.join("render/frame_00000.png"));
    assert_eq!((w, px.len() / w), (320, 200), "the [render] size");
    // Water is blue: on the right, not on the left.
    let blue = |c: [f32; 3]| c[2] > c[0] + 0.3 && c[2] > c[1] + 0.15;
    let (l, r) = halves(&px, w, blue);
    println!("phase: blue pixels left {l}, right {r}");
    assert!(r > 800 && l < r / 50, "blue left {l}, right {r}");
    // By temperature: the cold ice blue, the hot water red.
    opts.temperature = true;
    render(&out, &opts).unwrap();
    let (px, w) = pixels(&out.join("render/frame_00000.png"));
    let red = |c: [f32; 3]| c[0] > c[2] + 0.3 && c[0] > c[1] + 0.2;
    let (cold, hot) = (halves(&px, w, blue), halves(&px, w, red));
    println!(
        "temperature: blue left {} right {}, red left {} right {}",
        cold.0, cold.1, hot.0, hot.1
    );
    assert!(cold.0 > 800 && cold.1 < cold.0 / 50, "blue {cold:?}");
    assert!(hot.1 > 800 && hot.0 < hot.1 / 50, "red {hot:?}");
    // The animation holds every picture.
    let decoder = gif::DecodeOptions::new()
        .read_info(std::fs::File::open(&summary.gif).unwrap())
        .unwrap();
    assert_eq!(decoder.into_iter().count(), 3);
}

#[test]
fn a_camera_that_sees_nothing_and_bad_frames_are_named() {
    let out = run_scene("render_refusals");
    let away = RenderOptions {
        eye: Some([5.0, 5.0, 5.0]),
        target: Some([6.0, 6.0, 6.0]),
        quiet: true,
        ..Default::default()
    };
    let e = render(&out, &away).unwrap_err();
    assert!(e.0.contains("sees none of the"), "{e}");
    assert!(!out.join("render").exists(), "nothing written");
    let e = render(
        &out,
        &RenderOptions {
            style: Style::Surface,
            quiet: true,
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(e.0.contains("floe surface"), "{e}");
    std::fs::write(out.join("frames/frame_00001.vtu"), "<VTKFile").unwrap();
    let summary = render(
        &out,
        &RenderOptions {
            quiet: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(summary.pictures, 2);
    assert!(
        summary.skipped[0].contains("frame_00001.vtu"),
        "{:?}",
        summary.skipped
    );
    let e = render(
        &out,
        &RenderOptions {
            fov: Some(200.0),
            quiet: true,
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(e.0.contains("fov"), "{e}");
}
