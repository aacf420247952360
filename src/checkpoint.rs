//! Checkpoints: the whole state of a run at the end of a frame, so that a
//! run that was stopped (Ctrl-C, a crash, a full disk) goes on from there
//! and writes the same frames it would have written.
//!
//! A file `checkpoints/checkpoint_NNNNN.bin` (frame `NNNNN`) holds:
//!
//! | bytes | what |
//! |---|---|
//! | 8 | `FLOECKPT` |
//! | 4 | format ([`FORMAT`], little endian) |
//! | 4 + n | the floe version that wrote it |
//! | 4 | the frame |
//! | 8 | the payload's length |
//! | 8 | the payload's FNV-1a checksum |
//! | … | the payload: the scene file's path, the resolved scene (TOML, every default filled in), the checkpoint interval and the simulation's [`floe_core::State`], in postcard (serde's compact binary format) |
//!
//! The scene travels with the state: a resumed run builds its parameters,
//! boundary and kernel from the same resolved scene, then takes particles,
//! solid, clock and ledgers from the file. Files are written atomically and
//! the last two are kept, so a run killed while writing one still has the
//! one before.

use crate::error::Error;
use crate::io::{self, out_dir::OutDir};
use floe_core::{Simulation, State};
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"FLOECKPT";

/// The layout of the payload. Raise it whenever a type in
/// [`floe_core::State`] changes: a file of another format is refused.
pub const FORMAT: u32 = 5;

/// The folder of a run's checkpoints.
pub fn dir(out: &Path) -> PathBuf {
    out.join("checkpoints")
}

/// The checkpoint of frame `frame`, relative to the output folder.
pub(crate) fn file_of(frame: u32) -> String {
    format!("checkpoints/checkpoint_{frame:05}.bin")
}

/// The run a checkpoint belongs to, which it carries besides the state.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub(crate) struct Origin<'a> {
    /// The scene file's path (meshes and point clouds are found
    /// relative to it).
    pub(crate) scene_file: &'a str,
    /// The resolved scene (TOML).
    pub(crate) scene: &'a str,
    /// The run's `--checkpoint-every` (0: none).
    pub(crate) checkpoint_every: u32,
}

/// In postcard a struct is its fields in order, so the origin's fields
/// come first, as [`Loaded`] reads them.
#[derive(serde::Serialize)]
struct Saved<'a> {
    origin: Origin<'a>,
    state: State<'a>,
}

/// What a checkpoint gives back.
#[derive(serde::Deserialize)]
pub struct Loaded {
    /// The scene file the run was started from (meshes and point clouds
    /// are found relative to it).
    pub scene_file: String,
    /// The resolved scene.
    pub scene: String,
    /// The run's `--checkpoint-every` (0: none), which a resume keeps.
    pub checkpoint_every: u32,
    pub state: State<'static>,
}

/// 64-bit FNV-1a.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// Write the checkpoint of frame `frame` of the run `origin` into `out`
/// and keep only the last two; returns its path.
pub(crate) fn write(
    frame: u32,
    sim: &Simulation,
    out: &OutDir,
    origin: &Origin,
) -> Result<PathBuf, Error> {
    let rel = file_of(frame);
    out.reserve([rel.clone()])
        .map_err(|e| Error(format!("cannot write the checkpoint of frame {frame}: {e}")))?;
    let payload = postcard::to_stdvec(&Saved {
        origin: *origin,
        state: sim.state(),
    })
    .map_err(|e| {
        Error(format!(
            "cannot encode the checkpoint of frame {frame}: {e}"
        ))
    })?;
    let version = env!("CARGO_PKG_VERSION").as_bytes();
    out.write(&rel, |w| {
        w.write_all(MAGIC)?;
        w.write_all(&FORMAT.to_le_bytes())?;
        w.write_all(&(version.len() as u32).to_le_bytes())?;
        w.write_all(version)?;
        w.write_all(&frame.to_le_bytes())?;
        w.write_all(&(payload.len() as u64).to_le_bytes())?;
        w.write_all(&fnv1a(&payload).to_le_bytes())?;
        w.write_all(&payload)
    })
    .map_err(|(file, e)| {
        Error(format!(
            "cannot write the checkpoint {}: {e} (is the disk full?)",
            file.display()
        ))
    })?;
    for (old, _) in list(out.root()).iter().rev().skip(2) {
        out.remove(&file_of(*old));
    }
    Ok(out.path(&rel))
}

/// floe's checkpoints in `out` (those its manifest lists; by name in a
/// folder from before manifests), oldest first: (frame, path).
pub fn list(out: &Path) -> Vec<(u32, PathBuf)> {
    let mut found: Vec<(u32, PathBuf)> = io::out_dir::files_in(out, "checkpoints")
        .iter()
        .filter_map(|rel| {
            let frame = rel
                .strip_prefix("checkpoints/checkpoint_")?
                .strip_suffix(".bin")?
                .parse()
                .ok()?;
            Some((frame, out.join(rel)))
        })
        .collect();
    found.sort();
    found
}

/// Read the checkpoint at `file`: its frame and contents, or what is wrong
/// with it.
pub fn read(file: &Path) -> Result<(u32, Loaded), String> {
    let bytes = std::fs::read(file).map_err(|e| format!("cannot be read: {e}"))?;
    let mut at = 0usize;
    let mut take = |n: usize| -> Result<&[u8], String> {
        let s = bytes
            .get(at..at + n)
            .ok_or("is cut short (the run was killed while writing it?)")?;
        at += n;
        Ok(s)
    };
    let u32_at = |b: &[u8]| u32::from_le_bytes(b.try_into().unwrap_or([0; 4]));
    let u64_at = |b: &[u8]| u64::from_le_bytes(b.try_into().unwrap_or([0; 8]));
    if take(8)? != MAGIC {
        return Err("is not a floe checkpoint".into());
    }
    let format = u32_at(take(4)?);
    let len = u32_at(take(4)?) as usize;
    if len > 64 {
        return Err("is not a floe checkpoint (its version is garbled)".into());
    }
    let version = String::from_utf8_lossy(take(len)?).into_owned();
    let ours = env!("CARGO_PKG_VERSION");
    if format != FORMAT || version != ours {
        return Err(format!(
            "was written by floe {version} (checkpoint format {format}); this is floe {ours} (format {FORMAT}), which cannot read it: run the scene again from the start"
        ));
    }
    let frame = u32_at(take(4)?);
    let size = u64_at(take(8)?);
    let sum = u64_at(take(8)?);
    let rest = bytes.len() - at;
    if size != rest as u64 {
        return Err(format!(
            "is damaged: it should hold {size} bytes of state and holds {rest} (the run was killed while writing it?)"
        ));
    }
    let payload = &bytes[at..];
    if fnv1a(payload) != sum {
        return Err("is damaged: its checksum does not match".into());
    }
    let loaded: Loaded =
        postcard::from_bytes(payload).map_err(|e| format!("cannot be decoded: {e}"))?;
    Ok((frame, loaded))
}

/// The newest readable checkpoint of `out`, telling on stderr about newer
/// ones that are damaged (when `quiet` is false).
pub fn latest(out: &Path, quiet: bool) -> Result<(u32, Loaded), Error> {
    let found = list(out);
    if found.is_empty() {
        return Err(Error(format!(
            "--resume: {} holds no checkpoint (checkpoints/checkpoint_NNNNN.bin): run with --checkpoint-every N to write them, or start the scene again",
            out.display()
        )));
    }
    let mut problems = Vec::new();
    for (_, file) in found.iter().rev() {
        match read(file) {
            Ok(ok) => {
                if !quiet {
                    for p in &problems {
                        eprintln!("warning: {p}; resuming from an older checkpoint");
                    }
                }
                return Ok(ok);
            }
            Err(why) => problems.push(format!("{} {why}", file.display())),
        }
    }
    Err(Error(format!(
        "--resume: no checkpoint can be used: {}",
        problems.join("; ")
    )))
}
