//! PLY point clouds (`binary_little_endian`), for Blender and Houdini.
//!
//! Vertex properties: `x y z` (float, m), `velocity_x velocity_y velocity_z`
//! (float, m/s), `density` (float, kg/m³), `pressure` (float, Pa),
//! `temperature` (double, °C), `latent_fraction` (double, 0–1), `phase`
//! (uchar: 0 liquid, 1 solid), `id` (uint), `beta` (float: the blend
//! weight, 0 moves as solid, 1 as liquid), `piece` (int: the particle's
//! piece of the solid, −1 for none).
//! Blender imports the positions; Houdini keeps every property as an attribute.
//!
//! Surface meshes ([`write_mesh_to`]): a `vertex` element of `x y z` (float, m)
//! and a `face` element of `vertex_indices` (uchar count, int indices).

use floe_core::Particles;
use std::io::{self, Write};

/// Write one frame; `piece` is each particle's piece of the solid (−1:
/// none, [`floe_core::Simulation::piece_labels`]).
pub fn write_frame_to(w: &mut dyn Write, p: &Particles, piece: &[i32]) -> io::Result<()> {
    assert_eq!(piece.len(), p.len(), "one piece label per particle");
    writeln!(w, "ply")?;
    writeln!(w, "format binary_little_endian 1.0")?;
    writeln!(w, "comment floe particles; units m, m/s, kg/m^3, Pa, degC")?;
    writeln!(w, "element vertex {}", p.len())?;
    for name in [
        "x",
        "y",
        "z",
        "velocity_x",
        "velocity_y",
        "velocity_z",
        "density",
        "pressure",
    ] {
        writeln!(w, "property float {name}")?;
    }
    writeln!(w, "property double temperature")?;
    writeln!(w, "property double latent_fraction")?;
    writeln!(w, "property uchar phase")?;
    writeln!(w, "property uint id")?;
    writeln!(w, "property float beta")?;
    writeln!(w, "property int piece")?;
    writeln!(w, "end_header")?;
    let mut row = Vec::with_capacity(53);
    for (i, &piece) in piece.iter().enumerate() {
        row.clear();
        for v in p.x[i]
            .to_array()
            .into_iter()
            .chain(p.v[i].to_array())
            .chain([p.density[i], p.pressure[i]])
        {
            row.extend_from_slice(&v.to_le_bytes());
        }
        row.extend_from_slice(&p.temperature[i].to_le_bytes());
        row.extend_from_slice(&p.latent_fraction[i].to_le_bytes());
        row.push(p.phase[i] as u8);
        row.extend_from_slice(&p.id[i].to_le_bytes());
        row.extend_from_slice(&p.beta[i].to_le_bytes());
        row.extend_from_slice(&piece.to_le_bytes());
        w.write_all(&row)?;
    }
    Ok(())
}

/// Write a surface mesh.
pub fn write_mesh_to(w: &mut dyn Write, mesh: &crate::surface::Mesh) -> io::Result<()> {
    writeln!(w, "ply")?;
    writeln!(w, "format binary_little_endian 1.0")?;
    writeln!(w, "comment floe surface mesh; units m")?;
    writeln!(w, "element vertex {}", mesh.vertices.len())?;
    for name in ["x", "y", "z"] {
        writeln!(w, "property float {name}")?;
    }
    writeln!(w, "element face {}", mesh.triangles.len())?;
    writeln!(w, "property list uchar int vertex_indices")?;
    writeln!(w, "end_header")?;
    let mut bytes = Vec::with_capacity(12 * mesh.vertices.len() + 13 * mesh.triangles.len());
    for v in &mesh.vertices {
        for c in v {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
    }
    for t in &mesh.triangles {
        bytes.push(3);
        for &k in t {
            bytes.extend_from_slice(&(k as i32).to_le_bytes());
        }
    }
    w.write_all(&bytes)
}
