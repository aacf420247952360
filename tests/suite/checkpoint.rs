//! Checkpoint and resume (issue 10): a stopped run goes on from its last
//! checkpoint and writes the frames an uninterrupted run writes, byte for
//! byte; what cannot be resumed is refused with what to do; Ctrl-C stops at
//! the end of a frame with a checkpoint (the output folder's rules are
//! `ownership.rs`'s).

use super::scratch_dir;
use floe::run::{run, RunOptions};
use std::path::{Path, PathBuf};

// Ice on a 90 °C floor under a 0.5 °C drop in −40 °C air: it melts and
// freezes at frames 3, 4, 5 and 10.
use super::determinism::MELT_AND_FREEZE;

fn scene_in(dir: &Path) -> PathBuf {
    let scene = dir.join("scene_in.toml");
    std::fs::write(&scene, MELT_AND_FREEZE).unwrap();
    scene
}

/// stats.jsonl without its wall times (which no two runs share).
fn stats(out: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(out.join("stats.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
            let m = v.as_object_mut().unwrap();
            m.remove("wall_ms");
            m.remove("topology_ms");
            m.remove("stage_ms");
            v
        })
        .collect()
}

fn opts(scene: Option<PathBuf>, out: &Path) -> RunOptions {
    RunOptions {
        scene,
        out: Some(out.to_path_buf()),
        formats: Some(vec!["vtu".into(), "ply".into()]),
        quiet: true,
        ..Default::default()
    }
}

#[test]
fn a_resumed_run_writes_the_frames_of_an_uninterrupted_one() {
    let dir = scratch_dir("checkpoint_resume");
    let scene = scene_in(&dir);
    let (full, part) = (dir.join("full"), dir.join("part"));
    run(&RunOptions {
        frames: Some(10),
        ..opts(Some(scene.clone()), &full)
    })
    .unwrap();
    // Stopped after frame 4, the last checkpoint at frame 3.
    run(&RunOptions {
        frames: Some(4),
        checkpoint_every: Some(3),
        ..opts(Some(scene), &part)
    })
    .unwrap();
    assert!(part.join("checkpoints/checkpoint_00003.bin").exists());
    let summary = run(&RunOptions {
        resume: Some(part.clone()),
        out: None,
        frames: Some(10),
        ..opts(None, &part)
    })
    .unwrap();
    assert_eq!(summary.frames_written, 7, "frames 4..=10");
    let events: Vec<(u64, u64)> = stats(&full)
        .iter()
        .map(|s| (s["melted"].as_u64().unwrap(), s["frozen"].as_u64().unwrap()))
        .collect();
    let busy =
        |r: std::ops::RangeInclusive<usize>| r.map(|f| events[f].0 + events[f].1).sum::<u64>();
    assert!(
        busy(0..=3) > 0 && busy(4..=10) > 0,
        "events on both sides: {events:?}"
    );
    for f in 0..=10 {
        for ext in ["vtu", "ply"] {
            let name = format!("frames/frame_{f:05}.{ext}");
            assert!(
                std::fs::read(full.join(&name)).unwrap()
                    == std::fs::read(part.join(&name)).unwrap(),
                "{name} differs after the resume"
            );
        }
    }
    assert_eq!(stats(&full), stats(&part));
    assert_eq!(
        std::fs::read(full.join("frames.pvd")).unwrap(),
        std::fs::read(part.join("frames.pvd")).unwrap()
    );
}

#[test]
fn what_cannot_be_resumed_is_refused_and_nothing_is_lost() {
    let dir = scratch_dir("checkpoint_refused");
    let scene = scene_in(&dir);
    let out = dir.join("out");
    let resume = |frames: u32| {
        run(&RunOptions {
            resume: Some(out.clone()),
            out: None,
            frames: Some(frames),
            ..opts(None, &out)
        })
    };
    // No checkpoint yet.
    run(&RunOptions {
        frames: Some(2),
        ..opts(Some(scene.clone()), &out)
    })
    .unwrap();
    let e = resume(4).unwrap_err().to_string();
    assert!(
        e.contains("holds no checkpoint") && e.contains("--checkpoint-every"),
        "{e}"
    );
    // Two checkpoints (frames 2 and 4); the newest cut short: the older one
    // is used.
    run(&RunOptions {
        frames: Some(5),
        checkpoint_every: Some(2),
        ..opts(Some(scene.clone()), &out)
    })
    .unwrap();
    let newest = out.join("checkpoints/checkpoint_00004.bin");
    let bytes = std::fs::read(&newest).unwrap();
    let cut = &bytes[..bytes.len() / 2];
    std::fs::write(&newest, cut).unwrap();
    // It changed since floe wrote it, so it is not floe's to replace: the
    // resumed run, which would write it again, says so and writes nothing.
    let e = resume(6).unwrap_err().to_string();
    assert!(
        e.contains("checkpoint_00004.bin") && e.contains("changed since"),
        "{e}"
    );
    assert_eq!(std::fs::read(&newest).unwrap(), cut);
    std::fs::rename(&newest, dir.join("damaged.bin")).unwrap();
    resume(6).unwrap();
    let lines = std::fs::read_to_string(out.join("stats.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), 7, "frames 0..=6 once each");
    // Every checkpoint damaged or of another format: refused, and the
    // frames written so far stay.
    let frames_before: Vec<_> = std::fs::read_dir(out.join("frames")).unwrap().collect();
    for (_, file) in floe::checkpoint::list(&out) {
        let mut b = std::fs::read(&file).unwrap();
        b[8] ^= 0xff; // the format
        std::fs::write(&file, b).unwrap();
    }
    let e = resume(8).unwrap_err().to_string();
    assert!(
        e.contains("format") && e.contains("run the scene again"),
        "{e}"
    );
    for (_, file) in floe::checkpoint::list(&out) {
        let mut b = std::fs::read(&file).unwrap();
        b[8] ^= 0xff;
        let last = b.len() - 1;
        b[last] ^= 0x01; // one bit of the state
        std::fs::write(&file, b).unwrap();
    }
    let e = resume(8).unwrap_err().to_string();
    assert!(e.contains("checksum"), "{e}");
    assert_eq!(
        std::fs::read_dir(out.join("frames")).unwrap().count(),
        frames_before.len(),
        "a refused resume removed frames"
    );
    // A checkpoint copied from the run of another scene.
    let other = dir.join("other");
    let other_scene = dir.join("other.toml");
    std::fs::write(
        &other_scene,
        MELT_AND_FREEZE.replace(
            "temperature = -40.0\nheat_transfer",
            "temperature = -30.0\nheat_transfer",
        ),
    )
    .unwrap();
    run(&RunOptions {
        frames: Some(3),
        checkpoint_every: Some(2),
        ..opts(Some(other_scene), &other)
    })
    .unwrap();
    let good = dir.join("good");
    run(&RunOptions {
        frames: Some(3),
        checkpoint_every: Some(2),
        ..opts(Some(scene.clone()), &good)
    })
    .unwrap();
    std::fs::copy(
        other.join("checkpoints/checkpoint_00002.bin"),
        good.join("checkpoints/checkpoint_00002.bin"),
    )
    .unwrap();
    let e = run(&RunOptions {
        resume: Some(good.clone()),
        out: None,
        ..opts(None, &good)
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("another scene"), "{e}");
    // A resume needs no scene file.
    let e = run(&RunOptions {
        resume: Some(out.clone()),
        ..opts(Some(scene), &out)
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("give no scene file"), "{e}");
}

/// Ctrl-C (SIGINT, sent by the shell's `kill`) stops `floe run` at the end
/// of a frame: exit code 130, every frame in the series complete, a
/// checkpoint, and a message that says how to go on.
#[cfg(unix)]
#[test]
fn ctrl_c_stops_at_the_end_of_a_frame_with_a_checkpoint() {
    use std::process::Command;
    let dir = scratch_dir("checkpoint_ctrl_c");
    let scene = scene_in(&dir);
    let out = dir.join("out");
    // A few frames of 100,000 (bounded waits: a run that ignores Ctrl-C
    // fails the test instead of hanging it).
    let mut child = super::floe_running(&scene, &["--frames", "100000"], &out, 3);
    let pid = child.id().to_string();
    let sent = Command::new("sh")
        .args(["-c", &format!("kill -INT {pid}")])
        .status()
        .unwrap();
    assert!(sent.success());
    let stopping = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if stopping.elapsed().as_secs() > 60 {
            child.kill().unwrap();
            panic!("Ctrl-C did not stop the run within 60 s");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let result = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("--resume"), "{stderr}");
    let checkpoints = floe::checkpoint::list(&out);
    let &(frame, _) = checkpoints.last().expect("a checkpoint");
    assert_eq!(
        super::stats_lines(&out) as u32,
        frame + 1,
        "stats up to the checkpoint's frame"
    );
    for f in 0..=frame {
        let name = out.join(format!("frames/frame_{f:05}.vtu"));
        let text = std::fs::read_to_string(&name).unwrap();
        assert!(
            text.trim_end().ends_with("</VTKFile>"),
            "{} incomplete",
            name.display()
        );
    }
}
