//! Pictures of a run (`floe render`): a small software renderer that draws
//! the particles as shaded spheres, or the surface meshes, coloured by
//! phase or temperature, over the container's floor, with a legend and the
//! time, into PNG frames and an animated GIF.
//!
//! Written here rather than taken from a crate: what it needs is a camera,
//! a depth buffer, sphere impostors, triangles and a few letters, some 600
//! lines; the general renderers on crates.io bring a GPU or a scene graph.
//! The PNG and GIF encoders are the `png` and `gif` crates.
//!
//! The picture is lit by one directional light and an ambient term; a
//! sphere's normal comes from where a pixel falls on its disk, a mesh's
//! from its area-weighted vertex normals (Gouraud shading).

use floe_core::Vec3;
use serde::{Deserialize, Serialize};

/// `[render]`: the camera and the picture's size (m, degrees, pixels).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RenderSettings {
    /// Where the camera is; default: in front of the container, to the
    /// right and above, far enough to see all of it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub eye: Option<[f32; 3]>,
    /// What it looks at; default: the container's centre.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target: Option<[f32; 3]>,
    /// Vertical field of view (degrees).
    pub fov: f32,
    /// Width and height (pixels).
    pub size: [u32; 2],
}

impl Default for RenderSettings {
    fn default() -> Self {
        Self {
            eye: None,
            target: None,
            fov: 40.0,
            size: [640, 480],
        }
    }
}

impl RenderSettings {
    /// What is wrong with these settings, naming the key, or `None`.
    pub fn problem(&self) -> Option<(&'static str, String)> {
        if !(self.fov > 5.0 && self.fov < 150.0) {
            return Some((
                "fov",
                format!("must be between 5 and 150 degrees, not {}", self.fov),
            ));
        }
        if self.size.iter().any(|&s| !(16..=8192).contains(&s)) {
            return Some((
                "size",
                format!("must be 16 to 8192 pixels each way, not {:?}", self.size),
            ));
        }
        let finite = |v: Option<[f32; 3]>| v.is_none_or(|v| v.iter().all(|c| c.is_finite()));
        if !finite(self.eye) {
            return Some(("eye", "must be a finite position in m".into()));
        }
        if !finite(self.target) {
            return Some(("target", "must be a finite position in m".into()));
        }
        if self.eye.is_some() && self.eye == self.target {
            return Some((
                "eye",
                "is where the target is: move the camera away from what it looks at".into(),
            ));
        }
        None
    }
}

/// A pinhole camera.
#[derive(Clone, Copy, Debug)]
pub struct Camera {
    pub eye: Vec3,
    forward: Vec3,
    right: Vec3,
    up: Vec3,
    focal: f32,
    pub width: u32,
    pub height: u32,
}

impl Camera {
    /// A camera at `eye` looking at `target`, y up.
    pub fn new(eye: Vec3, target: Vec3, fov_deg: f32, width: u32, height: u32) -> Self {
        let forward = (target - eye).normalize();
        let mut right = forward.cross(Vec3::Y);
        if right.length_squared() < 1e-8 {
            // Looking straight up or down: any horizontal right will do.
            right = Vec3::X;
        }
        let right = right.normalize();
        let up = right.cross(forward);
        let focal = 0.5 * height as f32 / (0.5 * fov_deg.to_radians()).tan();
        Self {
            eye,
            forward,
            right,
            up,
            focal,
            width,
            height,
        }
    }

    /// The camera of `settings` for a container `[lo, hi]`: its own eye and
    /// target where given, else looking at the container's centre from the
    /// front right, above, at a distance that shows all of it.
    pub fn for_scene(settings: &RenderSettings, lo: Vec3, hi: Vec3) -> Self {
        let [w, h] = settings.size;
        let centre = (lo + hi) * 0.5;
        let target = settings.target.map(Vec3::from).unwrap_or(centre);
        let eye = settings.eye.map(Vec3::from).unwrap_or_else(|| {
            let radius = 0.5 * (hi - lo).length();
            let fov = settings
                .fov
                .to_radians()
                .min(2.0 * ((0.5 * settings.fov.to_radians()).tan() * w as f32 / h as f32).atan());
            let distance = 1.1 * radius / (0.5 * fov).sin();
            target + Vec3::new(0.55, 0.45, 1.0).normalize() * distance
        });
        Self::new(eye, target, settings.fov, w, h)
    }

    /// Pixel coordinates and depth (m along the view) of `p`, or `None`
    /// behind the camera.
    pub fn project(&self, p: Vec3) -> Option<(f32, f32, f32)> {
        let d = p - self.eye;
        let z = d.dot(self.forward);
        if z <= 1e-4 {
            return None;
        }
        let x = 0.5 * self.width as f32 + self.focal * d.dot(self.right) / z;
        let y = 0.5 * self.height as f32 - self.focal * d.dot(self.up) / z;
        Some((x, y, z))
    }
}

/// An RGB picture with a depth buffer.
pub struct Canvas {
    pub width: u32,
    pub height: u32,
    rgb: Vec<[f32; 3]>,
    depth: Vec<f32>,
}

/// Towards the light (world), and the ambient share.
const LIGHT: Vec3 = Vec3::new(-0.35, 0.85, 0.4);
const AMBIENT: f32 = 0.3;

fn shade(colour: [f32; 3], normal: Vec3, view: Vec3) -> [f32; 3] {
    let l = LIGHT.normalize();
    let diffuse = normal.dot(l).max(0.0);
    let half = (l + view).normalize();
    let specular = 0.25 * normal.dot(half).max(0.0).powi(24);
    colour.map(|c| (c * (AMBIENT + (1.0 - AMBIENT) * diffuse) + specular).min(1.0))
}

impl Canvas {
    /// A canvas with a soft vertical gradient behind everything.
    pub fn new(width: u32, height: u32) -> Self {
        let mut rgb = Vec::with_capacity((width * height) as usize);
        for y in 0..height {
            let t = y as f32 / height as f32;
            let top = [0.93, 0.95, 0.98];
            let bottom = [0.78, 0.8, 0.84];
            let c = [0, 1, 2].map(|k| top[k] * (1.0 - t) + bottom[k] * t);
            rgb.extend(std::iter::repeat_n(c, width as usize));
        }
        Self {
            width,
            height,
            rgb,
            depth: vec![f32::INFINITY; (width * height) as usize],
        }
    }

    fn plot(&mut self, x: i32, y: i32, z: f32, c: [f32; 3]) {
        if x < 0 || y < 0 || x >= self.width as i32 || y >= self.height as i32 {
            return;
        }
        let k = (y as u32 * self.width + x as u32) as usize;
        if z < self.depth[k] {
            self.depth[k] = z;
            self.rgb[k] = c;
        }
    }

    /// Colour over whatever is there (overlays: legend, text).
    fn paint(&mut self, x: i32, y: i32, c: [f32; 3]) {
        if x >= 0 && y >= 0 && x < self.width as i32 && y < self.height as i32 {
            let k = (y as u32 * self.width + x as u32) as usize;
            self.rgb[k] = c;
        }
    }

    /// Pixels drawn by geometry (not the background).
    pub fn covered(&self) -> usize {
        self.depth.iter().filter(|d| d.is_finite()).count()
    }

    /// Spheres of radius `radius` at `centres`, each its colour.
    pub fn spheres(&mut self, cam: &Camera, centres: &[Vec3], radius: f32, colours: &[[f32; 3]]) {
        for (p, c) in centres.iter().zip(colours) {
            let Some((sx, sy, z)) = cam.project(*p) else {
                continue;
            };
            let rad = radius * cam.focal / z;
            if sx + rad < 0.0
                || sy + rad < 0.0
                || sx - rad > cam.width as f32
                || sy - rad > cam.height as f32
            {
                continue;
            }
            let view = (cam.eye - *p).normalize();
            let (x0, x1) = ((sx - rad).floor() as i32, (sx + rad).ceil() as i32);
            let (y0, y1) = ((sy - rad).floor() as i32, (sy + rad).ceil() as i32);
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let u = (x as f32 + 0.5 - sx) / rad.max(0.5);
                    let v = (sy - (y as f32 + 0.5)) / rad.max(0.5);
                    let d2 = u * u + v * v;
                    if d2 > 1.0 {
                        continue;
                    }
                    let w = (1.0 - d2).sqrt();
                    let normal = cam.right * u + cam.up * v - cam.forward * w;
                    self.plot(x, y, z - radius * w, shade(*c, normal, view));
                }
            }
        }
    }

    /// A triangle mesh, each vertex its colour, shaded by its vertex
    /// normals. With `opacity` below 1 it is see-through: only the faces
    /// towards the camera are drawn, blended over what is already there
    /// and in front of it, without hiding what comes after.
    pub fn mesh(
        &mut self,
        cam: &Camera,
        vertices: &[Vec3],
        triangles: &[[u32; 3]],
        colours: &[[f32; 3]],
        opacity: f32,
    ) {
        let mut normals = vec![Vec3::ZERO; vertices.len()];
        for t in triangles {
            let [a, b, c] = t.map(|k| vertices[k as usize]);
            let n = (b - a).cross(c - a);
            for &k in t {
                normals[k as usize] += n;
            }
        }
        let lit: Vec<[f32; 3]> = vertices
            .iter()
            .zip(&normals)
            .zip(colours)
            .map(|((p, n), c)| shade(*c, n.normalize_or_zero(), (cam.eye - *p).normalize()))
            .collect();
        let projected: Vec<Option<(f32, f32, f32)>> =
            vertices.iter().map(|p| cam.project(*p)).collect();
        for t in triangles {
            let (Some(a), Some(b), Some(c)) = (
                projected[t[0] as usize],
                projected[t[1] as usize],
                projected[t[2] as usize],
            ) else {
                continue;
            };
            let cols = t.map(|k| lit[k as usize]);
            if opacity < 1.0 {
                let [p, q, r] = t.map(|k| vertices[k as usize]);
                if (q - p).cross(r - p).dot(cam.eye - p) <= 0.0 {
                    continue;
                }
            }
            self.triangle([a, b, c], cols, opacity);
        }
    }

    /// One screen triangle (pixel x, y, depth), colours interpolated.
    fn triangle(&mut self, v: [(f32, f32, f32); 3], c: [[f32; 3]; 3], opacity: f32) {
        let area = (v[1].0 - v[0].0) * (v[2].1 - v[0].1) - (v[2].0 - v[0].0) * (v[1].1 - v[0].1);
        if area.abs() < 1e-9 {
            return;
        }
        // The pixel box the triangle covers, inside the canvas.
        let span = |c: [f32; 3], size: u32| {
            let lo = c.iter().copied().fold(f32::INFINITY, f32::min);
            let hi = c.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            (
                lo.floor().max(0.0) as i32,
                hi.ceil().min(size as f32 - 1.0) as i32,
            )
        };
        let (x0, x1) = span(v.map(|p| p.0), self.width);
        let (y0, y1) = span(v.map(|p| p.1), self.height);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (px, py) = (x as f32 + 0.5, y as f32 + 0.5);
                let edge = |a: (f32, f32, f32), b: (f32, f32, f32)| {
                    (b.0 - a.0) * (py - a.1) - (px - a.0) * (b.1 - a.1)
                };
                let w = [
                    edge(v[1], v[2]) / area,
                    edge(v[2], v[0]) / area,
                    edge(v[0], v[1]) / area,
                ];
                if w.iter().any(|&k| k < 0.0) {
                    continue;
                }
                let z = w[0] * v[0].2 + w[1] * v[1].2 + w[2] * v[2].2;
                let col = [0, 1, 2].map(|k| w[0] * c[0][k] + w[1] * c[1][k] + w[2] * c[2][k]);
                if opacity >= 1.0 {
                    self.plot(x, y, z, col);
                } else {
                    let k = (y as u32 * self.width + x as u32) as usize;
                    if z < self.depth[k] {
                        let under = self.rgb[k];
                        self.rgb[k] =
                            [0, 1, 2].map(|i| opacity * col[i] + (1.0 - opacity) * under[i]);
                    }
                }
            }
        }
    }

    /// The container's floor as a checkered quad (tiles of `tile` m) and
    /// its edges as lines.
    pub fn container(&mut self, cam: &Camera, lo: Vec3, hi: Vec3, tile: f32) {
        let n = |a: f32, b: f32| (((b - a) / tile).ceil() as i32).clamp(1, 200);
        let (nx, nz) = (n(lo.x, hi.x), n(lo.z, hi.z));
        let (dx, dz) = ((hi.x - lo.x) / nx as f32, (hi.z - lo.z) / nz as f32);
        for i in 0..nx {
            for k in 0..nz {
                let g = if (i + k) % 2 == 0 { 0.72 } else { 0.64 };
                let c = shade([g, g, g * 1.02], Vec3::Y, Vec3::Y);
                let corner =
                    |a: i32, b: i32| Vec3::new(lo.x + a as f32 * dx, lo.y, lo.z + b as f32 * dz);
                let q = [
                    corner(i, k),
                    corner(i + 1, k),
                    corner(i + 1, k + 1),
                    corner(i, k + 1),
                ];
                let p = q.map(|p| cam.project(p));
                if let [Some(a), Some(b), Some(c2), Some(d)] = p {
                    // A hair behind anything resting on it.
                    let back = |v: (f32, f32, f32)| (v.0, v.1, v.2 + 1e-4);
                    self.triangle([back(a), back(b), back(c2)], [c; 3], 1.0);
                    self.triangle([back(a), back(c2), back(d)], [c; 3], 1.0);
                }
            }
        }
        let corners: Vec<Vec3> = (0..8)
            .map(|k| {
                Vec3::new(
                    if k & 1 == 0 { lo.x } else { hi.x },
                    if k & 2 == 0 { lo.y } else { hi.y },
                    if k & 4 == 0 { lo.z } else { hi.z },
                )
            })
            .collect();
        for a in 0..8 {
            for bit in [1, 2, 4] {
                if a & bit == 0 {
                    self.line(cam, corners[a], corners[a | bit], [0.35, 0.37, 0.42]);
                }
            }
        }
    }

    /// A solid box `[lo, hi]` (an obstacle), flat-shaded.
    pub fn solid_box(&mut self, cam: &Camera, lo: Vec3, hi: Vec3, colour: [f32; 3]) {
        let corner = |k: usize| {
            Vec3::new(
                if k & 1 == 0 { lo.x } else { hi.x },
                if k & 2 == 0 { lo.y } else { hi.y },
                if k & 4 == 0 { lo.z } else { hi.z },
            )
        };
        // Each face: four corners and its outward normal.
        let faces = [
            ([0, 2, 6, 4], -Vec3::X),
            ([1, 5, 7, 3], Vec3::X),
            ([0, 4, 5, 1], -Vec3::Y),
            ([2, 3, 7, 6], Vec3::Y),
            ([0, 1, 3, 2], -Vec3::Z),
            ([4, 6, 7, 5], Vec3::Z),
        ];
        for (q, normal) in faces {
            let c = shade(colour, normal, (cam.eye - corner(q[0])).normalize());
            if let [Some(a), Some(b), Some(d), Some(e)] = q.map(|k| cam.project(corner(k))) {
                self.triangle([a, b, d], [c; 3], 1.0);
                self.triangle([a, d, e], [c; 3], 1.0);
            }
        }
    }

    /// A depth-tested line between two points.
    fn line(&mut self, cam: &Camera, a: Vec3, b: Vec3, c: [f32; 3]) {
        let steps = 400;
        for s in 0..=steps {
            let p = a + (b - a) * (s as f32 / steps as f32);
            if let Some((x, y, z)) = cam.project(p) {
                self.plot(x as i32, y as i32, z - 1e-3, c);
            }
        }
    }

    /// A filled rectangle (overlay).
    pub fn rect(&mut self, x: i32, y: i32, w: i32, h: i32, c: [f32; 3]) {
        for yy in y..y + h {
            for xx in x..x + w {
                self.paint(xx, yy, c);
            }
        }
    }

    /// `text` at (x, y) (top left), `scale` pixels per font dot.
    pub fn text(&mut self, x: i32, y: i32, text: &str, scale: i32, c: [f32; 3]) {
        let mut at = x;
        for ch in text.chars() {
            let rows = glyph(ch);
            for (r, bits) in rows.iter().enumerate() {
                for col in 0..5 {
                    if bits & (0x10 >> col) != 0 {
                        self.rect(at + col * scale, y + r as i32 * scale, scale, scale, c);
                    }
                }
            }
            at += 6 * scale;
        }
    }

    /// The picture as 8-bit RGB rows.
    pub fn rgb8(&self) -> Vec<u8> {
        self.rgb
            .iter()
            .flat_map(|c| c.map(|v| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8))
            .collect()
    }

    /// Encode as PNG.
    pub fn png(&self) -> Result<Vec<u8>, String> {
        let mut bytes = Vec::new();
        let mut encoder = png::Encoder::new(&mut bytes, self.width, self.height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().map_err(|e| e.to_string())?;
        writer
            .write_image_data(&self.rgb8())
            .map_err(|e| e.to_string())?;
        writer.finish().map_err(|e| e.to_string())?;
        Ok(bytes)
    }
}

/// Phase colours: liquid water, solid ice.
pub const LIQUID: [f32; 3] = [0.16, 0.42, 0.85];
pub const SOLID: [f32; 3] = [0.86, 0.93, 0.98];

/// A particle's phase colour: ice, water, and in between by β for a
/// softening solid (wax in its range).
pub fn phase_colour(phase: u8, beta: f32) -> [f32; 3] {
    if phase == 0 {
        LIQUID
    } else {
        let b = beta.clamp(0.0, 1.0);
        [0, 1, 2].map(|k| SOLID[k] * (1.0 - b) + LIQUID[k] * b)
    }
}

/// The range (°C) of `temperatures` that colours and quantisation span:
/// theirs, at least 1 mK wide; 0 to 1 when there are none.
pub fn temperature_span(temperatures: impl IntoIterator<Item = f64>) -> (f64, f64) {
    let (t0, t1) = temperatures
        .into_iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| {
            (a.min(t), b.max(t))
        });
    if t0 > t1 {
        return (0.0, 1.0);
    }
    (t0, t1.max(t0 + 1e-3))
}

/// Temperature colour of `t` in `[lo, hi]` (°C): blue, cyan, white,
/// yellow, red.
pub fn temperature_colour(t: f64, lo: f64, hi: f64) -> [f32; 3] {
    const STOPS: [[f32; 3]; 5] = [
        [0.15, 0.25, 0.85],
        [0.2, 0.75, 0.9],
        [0.95, 0.95, 0.95],
        [0.98, 0.8, 0.2],
        [0.85, 0.15, 0.1],
    ];
    let s = if hi > lo {
        ((t - lo) / (hi - lo)).clamp(0.0, 1.0)
    } else {
        0.5
    } as f32
        * 4.0;
    let k = (s.floor() as usize).min(3);
    let f = s - k as f32;
    [0, 1, 2].map(|c| STOPS[k][c] * (1.0 - f) + STOPS[k + 1][c] * f)
}

/// A 5 × 7 dot glyph (rows top to bottom, 5 bits, high bit left); an
/// unknown character is blank.
fn glyph(c: char) -> [u8; 7] {
    match c.to_ascii_uppercase() {
        '0' => [0x0e, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0e],
        '1' => [0x04, 0x0c, 0x04, 0x04, 0x04, 0x04, 0x0e],
        '2' => [0x0e, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1f],
        '3' => [0x1f, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0e],
        '4' => [0x02, 0x06, 0x0a, 0x12, 0x1f, 0x02, 0x02],
        '5' => [0x1f, 0x10, 0x1e, 0x01, 0x01, 0x11, 0x0e],
        '6' => [0x06, 0x08, 0x10, 0x1e, 0x11, 0x11, 0x0e],
        '7' => [0x1f, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
        '8' => [0x0e, 0x11, 0x11, 0x0e, 0x11, 0x11, 0x0e],
        '9' => [0x0e, 0x11, 0x11, 0x0f, 0x01, 0x02, 0x0c],
        '.' => [0, 0, 0, 0, 0, 0x0c, 0x0c],
        '-' => [0, 0, 0, 0x1f, 0, 0, 0],
        '=' => [0, 0, 0x1f, 0, 0x1f, 0, 0],
        '°' => [0x0c, 0x12, 0x12, 0x0c, 0, 0, 0],
        'A' => [0x0e, 0x11, 0x11, 0x1f, 0x11, 0x11, 0x11],
        'C' => [0x0e, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0e],
        'D' => [0x1e, 0x11, 0x11, 0x11, 0x11, 0x11, 0x1e],
        'E' => [0x1f, 0x10, 0x10, 0x1e, 0x10, 0x10, 0x1f],
        'I' => [0x0e, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0e],
        'L' => [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1f],
        'M' => [0x11, 0x1b, 0x15, 0x15, 0x11, 0x11, 0x11],
        'O' => [0x0e, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0e],
        'P' => [0x1e, 0x11, 0x11, 0x1e, 0x10, 0x10, 0x10],
        'Q' => [0x0e, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0d],
        'R' => [0x1e, 0x11, 0x11, 0x1e, 0x14, 0x12, 0x11],
        'S' => [0x0f, 0x10, 0x10, 0x0e, 0x01, 0x01, 0x1e],
        'T' => [0x1f, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04],
        'U' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0e],
        _ => [0; 7],
    }
}

/// What the pictures are coloured by.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ColourBy {
    Phase,
    /// Over a fixed range (°C), the same in every frame.
    Temperature(f64, f64),
}

/// The legend (top left) and the time (top right).
pub fn overlay(canvas: &mut Canvas, by: ColourBy, time: f64) {
    let dark = [0.12, 0.13, 0.16];
    let s = if canvas.height >= 400 { 2 } else { 1 };
    match by {
        ColourBy::Phase => {
            for (k, (label, c)) in [("LIQUID", LIQUID), ("SOLID", SOLID)]
                .into_iter()
                .enumerate()
            {
                let y = 8 * s + k as i32 * 12 * s;
                canvas.rect(8 * s, y, 9 * s, 9 * s, dark);
                canvas.rect(9 * s, y + s, 7 * s, 7 * s, c);
                canvas.text(22 * s, y + s, label, s, dark);
            }
        }
        ColourBy::Temperature(lo, hi) => {
            let (x, y, w, h) = (8 * s, 8 * s, 100 * s, 9 * s);
            canvas.rect(x - s, y - s, w + 2 * s, h + 2 * s, dark);
            for i in 0..w {
                let t = lo + (hi - lo) * i as f64 / (w - 1) as f64;
                canvas.rect(x + i, y, 1, h, temperature_colour(t, lo, hi));
            }
            canvas.text(x, y + h + 3 * s, &format!("{lo:.1}°C"), s, dark);
            let right = format!("{hi:.1}°C");
            canvas.text(
                x + w - 6 * s * right.chars().count() as i32,
                y + h + 3 * s,
                &right,
                s,
                dark,
            );
        }
    }
    let label = format!("T = {time:.2} S");
    let x = canvas.width as i32 - 8 * s - 6 * s * label.chars().count() as i32;
    canvas.text(x, 8 * s, &label, s, dark);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_temperature_span_is_the_data_s_at_least_a_millikelvin_wide() {
        assert_eq!(temperature_span([3.0, -2.0, 7.5]), (-2.0, 7.5));
        assert_eq!(temperature_span([]), (0.0, 1.0));
        let (t0, t1) = temperature_span([20.0, 20.0]);
        assert_eq!(t0, 20.0);
        assert!((t1 - 20.001).abs() < 1e-12, "{t1}");
    }

    #[test]
    fn a_point_in_front_projects_to_the_centre_and_one_behind_does_not() {
        let cam = Camera::new(Vec3::new(0.0, 0.0, 5.0), Vec3::ZERO, 40.0, 200, 100);
        let (x, y, z) = cam.project(Vec3::ZERO).unwrap();
        assert!((x - 100.0).abs() < 1e-3 && (y - 50.0).abs() < 1e-3 && (z - 5.0).abs() < 1e-5);
        // Up is up, right is right.
        let (x2, y2, _) = cam.project(Vec3::new(1.0, 1.0, 0.0)).unwrap();
        assert!(x2 > 100.0 && y2 < 50.0);
        assert!(cam.project(Vec3::new(0.0, 0.0, 6.0)).is_none());
    }

    #[test]
    fn the_nearer_sphere_hides_the_farther_one() {
        let cam = Camera::new(Vec3::new(0.0, 0.0, 5.0), Vec3::ZERO, 40.0, 64, 64);
        let mut canvas = Canvas::new(64, 64);
        let red = [1.0, 0.0, 0.0];
        let green = [0.0, 1.0, 0.0];
        canvas.spheres(
            &cam,
            &[Vec3::new(0.0, 0.0, 1.0), Vec3::ZERO],
            0.5,
            &[red, green],
        );
        let centre = canvas.rgb[(32 * 64 + 32) as usize];
        assert!(centre[0] > 0.3 && centre[1] < 0.3, "{centre:?}");
        assert!(canvas.covered() > 100);
    }
}
