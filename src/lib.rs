//! floe: the scene files, outputs and command line around [`floe_core`],
//! the engine (which does no I/O).
//!
//! - [`scene`] — TOML scene files: parse, resolve defaults, validate, build a [`floe_core::Simulation`]
//! - [`run`] — `floe run`/`floe check`: output folder, the frame loop, resume, Ctrl-C, progress
//! - [`sink`] — the frame loop's outputs (VTU + series, PLY, surfaces, stats)
//! - [`surface`] — surface meshes of the liquid and the solid (splashsurf_lib)
//! - [`post`] — `floe surface` and `floe render` over a finished run's folder
//! - [`render`] — a small software renderer (PNG, GIF)
//! - [`serve`] — `floe serve`: the live viewer (HTTP + WebSocket, WebGL2 page)
//! - [`checkpoint`] — checkpoint files
//! - [`error`] — the app's error type, shared by the commands
//! - [`mesh`] — OBJ/PLY readers for mesh and point-cloud blocks
//! - [`io`] — `.vtu`/`.pvd` (ParaView), `.ply` (Blender, Houdini), `stats.jsonl`
//! - [`bench`](mod@bench) — `floe bench`
//! - [`cli`] — argument parsing
//!
//! Embedding the engine directly:
//! ```no_run
//! let src = floe::scene::Source::default_scene();
//! let resolved = src.resolve(8 << 30).unwrap();
//! let mut sim = floe::scene::build(&resolved, &src).unwrap();
//! sim.advance(1.0 / 30.0).unwrap();
//! println!("{} particles at t = {} s", sim.particles().len(), sim.time());
//! ```

pub mod bench;
pub mod checkpoint;
pub mod cli;
pub mod error;
pub mod io;
pub mod mesh;
pub mod post;
pub mod render;
pub mod run;
pub mod scene;
pub mod serve;
pub mod sink;
pub mod surface;

pub use floe_core;

/// The README's library example, compiled and run as a doctest.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
