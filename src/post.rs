//! Commands over the output folder of a finished run: `floe surface`
//! (surface meshes of every frame) and `floe render` (pictures and an
//! animation). Both read the run's resolved `scene.toml` and its frames
//! (`io::frames`); a frame that cannot be read is named and skipped, the
//! others are still made. Each makes its files in a staging folder and
//! swaps them in for the previous ones only when all are made
//! ([`crate::io::out_dir::Batch`]): a pass that fails leaves the previous
//! surfaces or pictures as they were.

use crate::io::{self, out_dir::OutDir};
use crate::render::{self, Camera, Canvas, ColourBy, RenderSettings};
use crate::run::{in_out_dir, io_error, tell_left, Error};
use crate::scene::{self, SceneFile};
use crate::sink;
use crate::surface::MeshFormat;
use floe_core::Vec3;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The resolved scene of the run in `out`.
pub(crate) fn run_scene(out: &Path) -> Result<SceneFile, Error> {
    let path = out.join("scene.toml");
    let text = std::fs::read_to_string(&path).map_err(|e| {
        Error(format!(
            "cannot read {}: {e} (give the output folder of a `floe run`)",
            path.display()
        ))
    })?;
    Ok(scene::parse(&text, &path.display().to_string())?)
}

/// The frames of the run in `out`, in order: its `.vtu` frames, or its
/// `.ply` ones when it wrote no `.vtu` (those its manifest lists; by name
/// in a folder from before manifests).
pub(crate) fn frame_files(out: &Path) -> Result<Vec<(u32, PathBuf)>, Error> {
    let dir = out.join("frames");
    let names = io::out_dir::files_in(out, "frames");
    let listed = |ext: &str| -> Vec<(u32, PathBuf)> {
        let mut v: Vec<(u32, PathBuf)> = names
            .iter()
            .filter_map(|rel| {
                let n = rel
                    .strip_prefix("frames/frame_")?
                    .strip_suffix(ext)?
                    .parse()
                    .ok()?;
                Some((n, out.join(rel)))
            })
            .collect();
        v.sort();
        v
    };
    let mut frames = listed(".vtu");
    if frames.is_empty() {
        frames = listed(".ply");
    }
    if frames.is_empty() {
        return Err(Error(format!(
            "no frames in {} (frame_NNNNN.vtu or .ply): give the output folder of a `floe run`",
            dir.display()
        )));
    }
    Ok(frames)
}

/// Read a frame, or name it in `skipped` (and say so unless `quiet`).
fn read_or_skip(
    path: &Path,
    skipped: &mut Vec<String>,
    quiet: bool,
) -> Option<io::frames::FramePoints> {
    match io::frames::read(path) {
        Ok(p) => Some(p),
        Err(e) => {
            if !quiet {
                eprintln!("warning: skipped {e}");
            }
            skipped.push(e);
            None
        }
    }
}

/// What `floe surface` did.
#[derive(Clone, Debug)]
pub struct SurfacesSummary {
    pub frames: usize,
    /// Median wall time per frame (ms), reconstruction and writing.
    pub median_ms: f64,
    /// The frames that could not be read, each with why.
    pub skipped: Vec<String>,
}

/// `floe surface OUT_DIR`: the surface meshes of every frame a run wrote
/// into `out` (its `.vtu` frames, or its `.ply` ones when it wrote no
/// `.vtu`), with the run's `[output.surface]` settings, `formats`
/// overriding its mesh formats. A frame that cannot be read is named and
/// skipped; the others are still made.
pub fn surfaces(
    out: &Path,
    formats: Option<&[String]>,
    quiet: bool,
) -> Result<SurfacesSummary, Error> {
    in_out_dir(out, Default::default(), quiet, |dir| {
        surfaces_in(dir, formats, quiet)
    })
}

/// [`surfaces`] in the opened folder `dir`.
fn surfaces_in(
    dir: &OutDir,
    formats: Option<&[String]>,
    quiet: bool,
) -> Result<SurfacesSummary, Error> {
    let out = dir.root();
    let file = run_scene(out)?;
    let mut settings = file.output.surface.clone();
    if let Some(f) = formats {
        settings.format = f
            .iter()
            .map(|x| match x.as_str() {
                "obj" => Ok(MeshFormat::Obj),
                "ply" => Ok(MeshFormat::Ply),
                "vtu" => Ok(MeshFormat::Vtu),
                other => Err(Error(format!(
                    "--format: unknown mesh format \"{other}\": use obj, ply and/or vtu, e.g. --format obj,ply"
                ))),
            })
            .collect::<Result<_, _>>()?;
    }
    if let Some((key, message)) = settings.problem() {
        return Err(Error(format!(
            "{}: [output.surface] {key} {message}",
            out.join("scene.toml").display()
        )));
    }
    let radius = file.simulation.particle_radius;
    let frames = frame_files(out)?;
    let mut times = Vec::new();
    let mut skipped = Vec::new();
    let batch = dir.batch().map_err(Error)?;
    for (n, path) in &frames {
        let Some(points) = read_or_skip(path, &mut skipped, quiet) else {
            continue;
        };
        let put: sink::Put = &|rel, f| batch.write(rel, f);
        let ms = sink::write_surfaces(put, *n, &points.x, &points.beta, radius, &settings)
            .map_err(|(p, e)| io_error("the surface", &out.join(p), e))?;
        if !quiet {
            eprintln!(
                "frame {n}: {} particles, surfaces in {ms:.0} ms",
                points.x.len()
            );
        }
        times.push(ms);
    }
    let left = batch.commit("surfaces/").map_err(Error)?;
    tell_left(&left, out, quiet);
    times.sort_by(f64::total_cmp);
    Ok(SurfacesSummary {
        frames: times.len(),
        median_ms: times.get(times.len() / 2).copied().unwrap_or(0.0),
        skipped,
    })
}

/// The animation of `floe render`, relative to the output folder.
const GIF: &str = "render/animation.gif";

/// How much of the liquid's surface covers what lies behind it
/// (`--style surface`).
const LIQUID_OPACITY: f32 = 0.55;

/// What the pictures show.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Style {
    /// Every particle as a shaded sphere of its radius.
    #[default]
    Particles,
    /// The surface meshes of `surfaces/` (`floe surface` makes them).
    Surface,
}

/// What `floe render` was asked for, beyond the scene's `[render]`.
#[derive(Clone, Debug, Default)]
pub struct RenderOptions {
    pub style: Style,
    /// Colour by temperature (else by phase).
    pub temperature: bool,
    /// Overrides of `[render]`.
    pub eye: Option<[f32; 3]>,
    pub target: Option<[f32; 3]>,
    pub fov: Option<f32>,
    pub size: Option<[u32; 2]>,
    /// Every how many frames to draw (1: all).
    pub every: u32,
    /// Only these frames (with `every`: those of them it keeps).
    pub frames: Option<Vec<u32>>,
    pub quiet: bool,
}

/// What `floe render` wrote.
#[derive(Clone, Debug)]
pub struct RenderSummary {
    pub pictures: usize,
    pub gif: PathBuf,
    /// With ffmpeg on the PATH.
    pub mp4: Option<PathBuf>,
    pub skipped: Vec<String>,
}

/// The colours of a mesh's vertices: its part's phase colour, or the
/// temperature of the part's particle nearest each vertex.
fn vertex_colours(
    vertices: &[Vec3],
    solid: bool,
    frame: &io::frames::FramePoints,
    by: ColourBy,
    cell: f32,
) -> Vec<[f32; 3]> {
    let ColourBy::Temperature(lo, hi) = by else {
        let c = if solid { render::SOLID } else { render::LIQUID };
        return vec![c; vertices.len()];
    };
    let key = |p: Vec3| (p / cell).floor().as_ivec3();
    let mut grid: std::collections::HashMap<glam::IVec3, Vec<usize>> = Default::default();
    for (i, (p, b)) in frame.x.iter().zip(&frame.beta).enumerate() {
        if crate::surface::is_solid(*b) == solid {
            grid.entry(key(*p)).or_default().push(i);
        }
    }
    vertices
        .iter()
        .map(|v| {
            let k = key(*v);
            let mut best = (f32::INFINITY, None);
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        for &i in grid
                            .get(&(k + glam::IVec3::new(dx, dy, dz)))
                            .into_iter()
                            .flatten()
                        {
                            let d = (frame.x[i] - *v).length_squared();
                            if d < best.0 {
                                best = (d, Some(i));
                            }
                        }
                    }
                }
            }
            let t = best.1.map_or(0.5 * (lo + hi), |i| frame.temperature[i]);
            render::temperature_colour(t, lo, hi)
        })
        .collect()
}

/// The surface mesh of `part` for frame `n`, from the first of its files
/// that exists (OBJ, then PLY).
fn surface_mesh(out: &Path, part: &str, n: u32) -> Result<crate::mesh::Mesh, Error> {
    for format in [MeshFormat::Obj, MeshFormat::Ply] {
        let path = out.join(sink::surface_file(part, n, format));
        if path.exists() {
            return crate::mesh::read_maybe_empty(&path).map_err(Error);
        }
    }
    Err(Error(format!(
        "no {part} surface for frame {n} in {}: make them with `floe surface {}` (or run with --surface), or render --style particles",
        out.join("surfaces").display(),
        out.display()
    )))
}

/// `floe render OUT_DIR`: a PNG per frame into `OUT_DIR/render/`, and
/// `render/animation.gif` of them (and `animation.mp4` where ffmpeg is
/// installed).
pub fn render(out: &Path, o: &RenderOptions) -> Result<RenderSummary, Error> {
    in_out_dir(out, Default::default(), o.quiet, |dir| render_in(dir, o))
}

/// [`render`] in the opened folder `out_dir`.
fn render_in(out_dir: &OutDir, o: &RenderOptions) -> Result<RenderSummary, Error> {
    let out = out_dir.root();
    let file = run_scene(out)?;
    let mut settings: RenderSettings = file.render.clone();
    settings.eye = o.eye.or(settings.eye);
    settings.target = o.target.or(settings.target);
    settings.fov = o.fov.unwrap_or(settings.fov);
    settings.size = o.size.unwrap_or(settings.size);
    if let Some((key, message)) = settings.problem() {
        return Err(Error(format!(
            "render {key} {message} (--{key} or [render] {key})"
        )));
    }
    let (lo, hi) = (
        Vec3::from(file.container.min),
        Vec3::from(file.container.max),
    );
    let cam = Camera::for_scene(&settings, lo, hi);
    let [w, h] = settings.size;
    let rate = file.simulation.frame_rate as f32;
    let every = o.every.max(1);
    let frames: Vec<(u32, PathBuf)> = frame_files(out)?
        .into_iter()
        .filter(|(n, _)| n % every == 0)
        .filter(|(n, _)| o.frames.as_ref().is_none_or(|f| f.contains(n)))
        .collect();
    if frames.is_empty() {
        return Err(Error(format!(
            "no frame of {} is among those asked for (--frames, --every)",
            out.join("frames").display()
        )));
    }
    let mut skipped = Vec::new();
    let by = if o.temperature {
        temperature_range(&frames)
    } else {
        ColourBy::Phase
    };
    camera_sees_particles(&frames, &cam, &settings, (lo, hi))?;
    // Everything is made in a staging folder, then swapped in for the
    // pictures of an earlier render: the animation is of these.
    let batch = out_dir.batch().map_err(Error)?;
    let gif_path = out.join(GIF);
    let gif_file = batch
        .path(GIF)
        .and_then(std::fs::File::create)
        .map_err(|e| io_error("the animation", &gif_path, e))?;
    let mut gif = gif::Encoder::new(std::io::BufWriter::new(gif_file), w as u16, h as u16, &[])
        .map_err(|e| Error(format!("cannot start {}: {e}", gif_path.display())))?;
    gif.set_repeat(gif::Repeat::Infinite)
        .map_err(|e| Error(e.to_string()))?;
    let delay = ((100.0 * every as f64 / rate as f64).round() as u16).max(2);
    let mut pictures = 0;
    let start = Instant::now();
    for (n, path) in &frames {
        let Some(frame) = read_or_skip(path, &mut skipped, o.quiet) else {
            continue;
        };
        let mut canvas = Canvas::new(w, h);
        draw(&mut canvas, &file, &cam, (&frame, *n), by, o.style, out)?;
        render::overlay(&mut canvas, by, *n as f64 / rate as f64);
        let rel = format!("render/frame_{n:05}.png");
        let png_path = out.join(&rel);
        let png = canvas
            .png()
            .map_err(|e| Error(format!("{}: {e}", png_path.display())))?;
        batch
            .write(&rel, |w| w.write_all(&png))
            .map_err(|(p, e)| io_error("the picture", &p, e))?;
        let rgb = canvas.rgb8();
        let mut gif_frame = gif::Frame::from_rgb_speed(w as u16, h as u16, &rgb, 10);
        gif_frame.delay = delay;
        gif.write_frame(&gif_frame)
            .map_err(|e| Error(format!("{}: {e}", gif_path.display())))?;
        pictures += 1;
        if !o.quiet {
            eprintln!(
                "frame {n}: {} ({:.1} s so far)",
                png_path.display(),
                start.elapsed().as_secs_f64()
            );
        }
    }
    gif.into_inner()
        .map_err(std::io::Error::other)
        .and_then(|mut w| w.flush())
        .map_err(|e| io_error("the animation", &gif_path, e))?;
    let mp4 = batch
        .path("render")
        .ok()
        .and_then(|staged| mp4(&staged, rate as f64 / every as f64))
        .map(|_| out.join("render/animation.mp4"));
    let left = batch.commit("render/").map_err(Error)?;
    tell_left(&left, out, o.quiet);
    Ok(RenderSummary {
        pictures,
        gif: gif_path,
        mp4,
        skipped,
    })
}

/// One temperature range (°C) over every frame, for the whole animation.
fn temperature_range(frames: &[(u32, PathBuf)]) -> ColourBy {
    let frames = frames
        .iter()
        .filter_map(|(_, path)| io::frames::read(path).ok());
    let (t0, t1) = render::temperature_span(frames.flat_map(|p| p.temperature));
    ColourBy::Temperature(t0, t1)
}

/// A camera that sees none of the first frame's particles is refused
/// before anything is written.
fn camera_sees_particles(
    frames: &[(u32, PathBuf)],
    cam: &Camera,
    settings: &RenderSettings,
    (lo, hi): (Vec3, Vec3),
) -> Result<(), Error> {
    let Some(first) = frames.iter().find_map(|(_, p)| io::frames::read(p).ok()) else {
        return Ok(());
    };
    let [w, h] = settings.size;
    let inside = |(x, y, _): (f32, f32, f32)| x >= 0.0 && y >= 0.0 && x < w as f32 && y < h as f32;
    let seen = (first.x.iter())
        .filter(|p| cam.project(**p).is_some_and(inside))
        .count();
    if seen == 0 && !first.x.is_empty() {
        let centre = ((lo + hi) * 0.5).to_array();
        return Err(Error(format!(
            "the camera at {:?} looking at {:?} sees none of the {} particles: point it at the container (its centre is {centre:?}), or leave eye and target out for the default view",
            cam.eye.to_array(),
            settings.target.unwrap_or(centre),
            first.x.len(),
        )));
    }
    Ok(())
}

/// Frame `n` of the run in `out` on `canvas`: the container, the
/// obstacles, then the particles or the surfaces in `style`.
fn draw(
    canvas: &mut Canvas,
    file: &SceneFile,
    cam: &Camera,
    (frame, n): (&io::frames::FramePoints, u32),
    by: ColourBy,
    style: Style,
    out: &Path,
) -> Result<(), Error> {
    let (lo, hi) = (
        Vec3::from(file.container.min),
        Vec3::from(file.container.max),
    );
    let radius = file.simulation.particle_radius;
    canvas.container(cam, lo, hi, 4.0 * 2.0 * radius);
    for o in &file.obstacle {
        // Held hot or cold, or insulated: reddish, bluish, grey.
        let colour = match o.temperature {
            Some(t) if t > 30.0 => [0.75, 0.45, 0.38],
            Some(t) if t < 0.0 => [0.45, 0.55, 0.75],
            _ => [0.55, 0.56, 0.6],
        };
        canvas.solid_box(cam, Vec3::from(o.box_.min), Vec3::from(o.box_.max), colour);
    }
    match style {
        Style::Particles => {
            let colours: Vec<[f32; 3]> = (0..frame.x.len())
                .map(|i| match by {
                    ColourBy::Phase => render::phase_colour(frame.phase[i], frame.beta[i]),
                    ColourBy::Temperature(t0, t1) => {
                        render::temperature_colour(frame.temperature[i], t0, t1)
                    }
                })
                .collect();
            canvas.spheres(cam, &frame.x, radius, &colours);
        }
        Style::Surface => {
            // The solid first and opaque, the liquid over it see-through,
            // so that ice under water shows.
            for (part, solid, opacity) in [("solid", true, 1.0), ("liquid", false, LIQUID_OPACITY)]
            {
                let mesh = surface_mesh(out, part, n)?;
                let colours = vertex_colours(&mesh.vertices, solid, frame, by, 4.0 * radius);
                canvas.mesh(cam, &mesh.vertices, &mesh.triangles, &colours, opacity);
            }
        }
    }
    Ok(())
}

/// `render/animation.mp4` from the PNGs, when ffmpeg is installed.
fn mp4(dir: &Path, fps: f64) -> Option<PathBuf> {
    let path = dir.join("animation.mp4");
    let status = std::process::Command::new("ffmpeg")
        .args(["-y", "-loglevel", "error", "-framerate", &format!("{fps}")])
        .args(["-pattern_type", "glob", "-i"])
        .arg(dir.join("frame_*.png"))
        .args([
            "-pix_fmt",
            "yuv420p",
            "-vf",
            "pad=ceil(iw/2)*2:ceil(ih/2)*2",
        ])
        .arg(&path)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .ok()?;
    status.success().then_some(path)
}
