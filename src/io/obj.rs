//! Wavefront OBJ surface meshes (`v` and `f` lines, 1-based indices), for
//! Blender, Houdini and most other tools. Units: m.

use crate::surface::Mesh;
use std::io::{self, Write};

/// Write `mesh`.
pub fn write_mesh_to(w: &mut dyn Write, mesh: &Mesh) -> io::Result<()> {
    writeln!(w, "# floe surface mesh; units m")?;
    for v in &mesh.vertices {
        writeln!(w, "v {} {} {}", v[0], v[1], v[2])?;
    }
    for t in &mesh.triangles {
        writeln!(w, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1)?;
    }
    Ok(())
}
