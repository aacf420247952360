//! Surface meshes of a frame: the liquid's and the solid's, each a closed
//! triangle mesh (issue 12; the paper counts its surface extraction in the
//! rendering column of its Table 1).
//!
//! Each part is reconstructed on its own by marching cubes over an SPH
//! density of its particles (splashsurf_lib: Löschner et al.,
//! "Weighted Laplacian smoothing for surface reconstruction of particle-based
//! fluids", 2023), then smoothed by Laplacian iterations. Which part a
//! particle belongs to follows its blend weight β: a particle that moves
//! mostly as a solid (β ≤ 0.5, so softening wax stays with the solid until
//! it is half liquid) belongs to the solid's surface, every other one
//! (liquid, and a solid particle in no cluster, which moves with the
//! liquid) to the liquid's.
//!
//! Lengths in the settings are multiples of the particle radius `r`. The
//! reconstruction takes each particle's volume to be that of its lattice
//! cell, `(2r)³`, so the density inside a part is its rest density and the
//! iso level is a fraction of it.

use floe_core::Vec3;
use serde::{Deserialize, Serialize};
use splashsurf_lib::mesh::Mesh3d;
use splashsurf_lib::nalgebra::Vector3;

/// `[output.surface]`: whether each frame gets its surfaces, and how they
/// are made.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SurfaceSettings {
    /// Write `surfaces/liquid_NNNNN.*` and `surfaces/solid_NNNNN.*` with
    /// every frame (`floe run --surface` sets it).
    pub enabled: bool,
    /// Mesh formats: "obj", "ply" and/or "vtu".
    pub format: Vec<MeshFormat>,
    /// Density level of the surface, a fraction of the rest density.
    pub iso_level: f32,
    /// Edge of the marching cubes (× particle radius): smaller is finer
    /// and slower.
    pub cube_size: f32,
    /// Smoothing length of the density kernel (× particle radius; the
    /// kernel reaches twice as far).
    pub smoothing_length: f32,
    /// Laplacian smoothing iterations of the mesh (0: none).
    pub smoothing_iterations: u32,
}

impl Default for SurfaceSettings {
    fn default() -> Self {
        Self {
            enabled: false,
            format: vec![MeshFormat::Obj],
            iso_level: 0.6,
            cube_size: 0.75,
            smoothing_length: 2.0,
            smoothing_iterations: 10,
        }
    }
}

impl SurfaceSettings {
    /// What is wrong with these settings, naming the key, or `None`.
    pub fn problem(&self) -> Option<(&'static str, String)> {
        if !(self.iso_level.is_finite() && self.iso_level > 0.0 && self.iso_level < 1.0) {
            return Some((
                "iso_level",
                format!(
                    "must be between 0 and 1 (a fraction of the rest density), not {}",
                    self.iso_level
                ),
            ));
        }
        for (key, v, usual) in [
            ("cube_size", self.cube_size, "0.5–1"),
            ("smoothing_length", self.smoothing_length, "1.5–2.5"),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= 10.0) {
                return Some((
                    key,
                    format!(
                        "must be above 0 and at most 10 particle radii, not {v} ({usual} is usual)"
                    ),
                ));
            }
        }
        if self.smoothing_iterations > 1000 {
            return Some((
                "smoothing_iterations",
                format!("must be at most 1000, not {}", self.smoothing_iterations),
            ));
        }
        if self.format.is_empty() {
            return Some((
                "format",
                "must name at least one of \"obj\", \"ply\", \"vtu\"".to_string(),
            ));
        }
        None
    }
}

/// A surface mesh file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum MeshFormat {
    /// Wavefront OBJ (Blender, Houdini, most tools).
    Obj,
    /// Binary PLY with faces.
    Ply,
    /// VTK unstructured grid of triangles (ParaView).
    Vtu,
}

impl MeshFormat {
    pub fn extension(self) -> &'static str {
        match self {
            MeshFormat::Obj => "obj",
            MeshFormat::Ply => "ply",
            MeshFormat::Vtu => "vtu",
        }
    }
}

/// A triangle mesh: vertex positions (m) and counter-clockwise triangles
/// seen from outside.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    pub vertices: Vec<[f32; 3]>,
    pub triangles: Vec<[u32; 3]>,
}

impl Mesh {
    /// The enclosed volume (m³, divergence theorem; positive for a closed
    /// mesh whose triangles face out).
    pub fn volume(&self) -> f64 {
        let v = |k: u32| {
            let p = self.vertices[k as usize];
            [p[0] as f64, p[1] as f64, p[2] as f64]
        };
        self.triangles
            .iter()
            .map(|t| {
                let (a, b, c) = (v(t[0]), v(t[1]), v(t[2]));
                (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                    + a[2] * (b[0] * c[1] - b[1] * c[0]))
                    / 6.0
            })
            .sum()
    }
}

/// Which surface a particle of blend weight `beta` belongs to.
pub fn is_solid(beta: f32) -> bool {
    beta <= 0.5
}

/// The positions of the liquid's and the solid's particles, by [`is_solid`].
pub fn split(x: &[Vec3], beta: &[f32]) -> (Vec<Vec3>, Vec<Vec3>) {
    let (mut liquid, mut solid) = (Vec::new(), Vec::new());
    for (p, &b) in x.iter().zip(beta) {
        if is_solid(b) {
            solid.push(*p);
        } else {
            liquid.push(*p);
        }
    }
    (liquid, solid)
}

/// The surface around `points` (particles of radius `radius`, m); an empty
/// mesh for no points.
pub fn reconstruct(points: &[Vec3], radius: f32, s: &SurfaceSettings) -> Result<Mesh, String> {
    if points.is_empty() {
        return Ok(Mesh::default());
    }
    let positions: Vec<Vector3<f32>> = points.iter().map(|p| Vector3::new(p.x, p.y, p.z)).collect();
    // A sphere of the lattice cell's volume (2r)³.
    let volume_radius = 2.0 * radius * (3.0 / (4.0 * std::f32::consts::PI)).cbrt();
    let mut params = splashsurf_lib::Parameters::new(
        volume_radius,
        2.0 * s.smoothing_length * radius,
        s.cube_size * radius,
    );
    params.iso_surface_threshold = s.iso_level;
    let reconstruction = splashsurf_lib::reconstruct_surface::<i64, f32>(&positions, &params)
        .map_err(|e| {
            let mut message = format!("surface reconstruction failed: {e}");
            let mut source = std::error::Error::source(&e);
            while let Some(cause) = source {
                message += &format!(": {cause}");
                source = cause.source();
            }
            message
        })?;
    let mut mesh = reconstruction.mesh;
    if s.smoothing_iterations > 0 && !mesh.vertices.is_empty() {
        let connectivity = mesh.vertex_vertex_connectivity();
        let weights = vec![1.0f32; mesh.vertices.len()];
        splashsurf_lib::postprocessing::par_laplacian_smoothing_inplace(
            &mut mesh,
            &connectivity,
            s.smoothing_iterations as usize,
            0.5,
            &weights,
        );
    }
    Ok(Mesh {
        vertices: mesh.vertices.iter().map(|v| [v.x, v.y, v.z]).collect(),
        triangles: mesh.triangles.iter().map(|t| t.map(|k| k as u32)).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Lattice points of spacing `2r` inside a sphere of radius `big`.
    fn ball(r: f32, big: f32) -> Vec<Vec3> {
        let n = (big / (2.0 * r)).ceil() as i32;
        let mut v = Vec::new();
        for i in -n..=n {
            for j in -n..=n {
                for k in -n..=n {
                    let p = Vec3::new(i as f32, j as f32, k as f32) * 2.0 * r;
                    if p.length() <= big {
                        v.push(p);
                    }
                }
            }
        }
        v
    }

    #[test]
    fn a_ball_of_particles_gets_a_closed_surface_of_its_volume() {
        let r = 0.01;
        let points = ball(r, 0.1);
        let mesh = reconstruct(&points, r, &SurfaceSettings::default()).unwrap();
        // Closed and orientable: every edge in exactly two triangles, once
        // each way; one piece of genus 0 (V − E + F = 2).
        let mut edges = std::collections::HashMap::new();
        for t in &mesh.triangles {
            for k in 0..3 {
                *edges.entry((t[k], t[(k + 1) % 3])).or_insert(0) += 1;
            }
        }
        for (&(a, b), &n) in &edges {
            assert_eq!(n, 1, "edge {a}-{b} used {n} times one way");
            assert_eq!(edges.get(&(b, a)), Some(&1), "edge {a}-{b} is open");
        }
        let euler =
            mesh.vertices.len() as i64 - edges.len() as i64 / 2 + mesh.triangles.len() as i64;
        assert_eq!(euler, 2);
        // The particles' volume is that of their cells, (2r)³ each.
        let cells = points.len() as f64 * (2.0 * r as f64).powi(3);
        let v = mesh.volume();
        println!(
            "{} particles: {} vertices, {} triangles, volume {v:.6} m³ ({:.3} of the cells')",
            points.len(),
            mesh.vertices.len(),
            mesh.triangles.len(),
            v / cells
        );
        assert!(
            (v / cells - 1.0).abs() < 0.1,
            "volume {v} against {cells} m³"
        );
        // The surface lies near the ball's surface: the lattice's outer
        // particles are at most one spacing inside 0.1 m.
        for p in &mesh.vertices {
            let d = Vec3::from(*p).length();
            assert!(
                (0.08..0.13).contains(&d),
                "a vertex at {d} m from the centre"
            );
        }
    }

    #[test]
    fn particles_go_to_the_surface_their_blend_weight_says() {
        let x = [Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z];
        let (liquid, solid) = split(&x, &[1.0, 0.51, 0.5, 0.0]);
        assert_eq!(liquid, vec![Vec3::ZERO, Vec3::X]);
        assert_eq!(solid, vec![Vec3::Y, Vec3::Z]);
        let none = reconstruct(&[], 0.01, &SurfaceSettings::default()).unwrap();
        assert!(none.vertices.is_empty() && none.triangles.is_empty());
    }

    #[test]
    fn settings_out_of_range_name_their_key() {
        let bad = |f: fn(&mut SurfaceSettings)| {
            let mut s = SurfaceSettings::default();
            f(&mut s);
            s.problem().map(|p| p.0)
        };
        assert_eq!(bad(|_| {}), None);
        assert_eq!(bad(|s| s.iso_level = 1.5), Some("iso_level"));
        assert_eq!(bad(|s| s.cube_size = 0.0), Some("cube_size"));
        assert_eq!(
            bad(|s| s.smoothing_length = f32::NAN),
            Some("smoothing_length")
        );
        assert_eq!(
            bad(|s| s.smoothing_iterations = 5000),
            Some("smoothing_iterations")
        );
        assert_eq!(bad(|s| s.format.clear()), Some("format"));
    }
}
