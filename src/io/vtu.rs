//! VTK XML unstructured grid (`.vtu`) frames and the `.pvd` time series,
//! for ParaView. Data arrays are inline binary (base64 of a UInt32 byte
//! count followed by the little-endian values), the encoding every VTK
//! reader accepts. Each particle is a vertex cell, so ParaView's "Points"
//! and "Point Gaussian" representations both show it.
//!
//! Point data: `id` (UInt32), `velocity` (Float32 × 3, m/s), `density`
//! (kg/m³), `pressure` (Pa), `temperature` (Float64, °C), `latent_fraction`
//! (Float64, 0–1), `phase` (UInt8: 0 liquid, 1 solid), `beta` (Float32:
//! the blend weight, 0 moves as solid, 1 as liquid), `piece` (Int32: the
//! particle's piece of the solid, −1 for none).
//!
//! Surface meshes ([`write_mesh_to`]) are unstructured grids of triangles
//! (VTK cell type 5), points in m. `io::frames::read` reads back what
//! [`write_frame_to`] wrote.

use super::base64;
use floe_core::Particles;
use std::io::{self, Write};

fn array(
    w: &mut dyn Write,
    ty: &str,
    name: &str,
    components: usize,
    bytes: &[u8],
) -> io::Result<()> {
    let mut payload = Vec::with_capacity(bytes.len() + 4);
    payload.extend_from_slice(&(bytes.len() as u32).to_le_bytes());
    payload.extend_from_slice(bytes);
    let mut text = String::new();
    base64(&payload, &mut text);
    writeln!(
        w,
        r#"        <DataArray type="{ty}" Name="{name}" NumberOfComponents="{components}" format="binary">"#
    )?;
    writeln!(w, "          {text}")?;
    writeln!(w, "        </DataArray>")
}

fn bytes_of<T: Copy, const N: usize>(
    values: impl Iterator<Item = T>,
    to: impl Fn(T) -> [u8; N],
) -> Vec<u8> {
    values.flat_map(to).collect()
}

/// The file's opening up to its one piece of `points` points and `cells`
/// cells.
fn begin(w: &mut dyn Write, points: usize, cells: usize) -> io::Result<()> {
    writeln!(w, r#"<?xml version="1.0"?>"#)?;
    writeln!(
        w,
        r#"<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" header_type="UInt32">"#
    )?;
    writeln!(w, "  <UnstructuredGrid>")?;
    writeln!(
        w,
        r#"    <Piece NumberOfPoints="{points}" NumberOfCells="{cells}">"#
    )
}

/// Close the cells, the piece and the file.
fn end(w: &mut dyn Write) -> io::Result<()> {
    writeln!(w, "      </Cells>")?;
    writeln!(w, "    </Piece>")?;
    writeln!(w, "  </UnstructuredGrid>")?;
    writeln!(w, "</VTKFile>")
}

/// Write one frame to any writer.
pub fn write_frame_to(w: &mut dyn Write, p: &Particles, piece: &[i32]) -> io::Result<()> {
    let n = p.len();
    begin(w, n, n)?;
    writeln!(
        w,
        r#"      <PointData Scalars="density" Vectors="velocity">"#
    )?;
    let vec3 =
        |v: &[floe_core::Vec3]| bytes_of(v.iter().flat_map(|v| v.to_array()), f32::to_le_bytes);
    array(
        w,
        "UInt32",
        "id",
        1,
        &bytes_of(p.id.iter().copied(), u32::to_le_bytes),
    )?;
    array(w, "Float32", "velocity", 3, &vec3(&p.v))?;
    array(
        w,
        "Float32",
        "density",
        1,
        &bytes_of(p.density.iter().copied(), f32::to_le_bytes),
    )?;
    array(
        w,
        "Float32",
        "pressure",
        1,
        &bytes_of(p.pressure.iter().copied(), f32::to_le_bytes),
    )?;
    array(
        w,
        "Float64",
        "temperature",
        1,
        &bytes_of(p.temperature.iter().copied(), f64::to_le_bytes),
    )?;
    let latent = bytes_of(p.latent_fraction.iter().copied(), f64::to_le_bytes);
    array(w, "Float64", "latent_fraction", 1, &latent)?;
    array(
        w,
        "UInt8",
        "phase",
        1,
        &bytes_of(p.phase.iter().map(|&ph| ph as u8), u8::to_le_bytes),
    )?;
    let beta = bytes_of(p.beta.iter().copied(), f32::to_le_bytes);
    array(w, "Float32", "beta", 1, &beta)?;
    let piece = bytes_of(piece.iter().copied(), i32::to_le_bytes);
    array(w, "Int32", "piece", 1, &piece)?;
    writeln!(w, "      </PointData>")?;
    writeln!(w, "      <Points>")?;
    array(w, "Float32", "Points", 3, &vec3(&p.x))?;
    writeln!(w, "      </Points>")?;
    writeln!(w, "      <Cells>")?;
    array(
        w,
        "Int32",
        "connectivity",
        1,
        &bytes_of(0..n as i32, i32::to_le_bytes),
    )?;
    array(
        w,
        "Int32",
        "offsets",
        1,
        &bytes_of(1..=n as i32, i32::to_le_bytes),
    )?;
    array(w, "UInt8", "types", 1, &vec![1u8; n])?;
    end(w)
}

/// Write a surface mesh.
pub fn write_mesh_to(w: &mut dyn Write, mesh: &crate::surface::Mesh) -> io::Result<()> {
    let (n, m) = (mesh.vertices.len(), mesh.triangles.len());
    begin(w, n, m)?;
    writeln!(w, "      <Points>")?;
    let points = bytes_of(mesh.vertices.iter().flatten().copied(), f32::to_le_bytes);
    array(w, "Float32", "Points", 3, &points)?;
    writeln!(w, "      </Points>")?;
    writeln!(w, "      <Cells>")?;
    let connectivity = bytes_of(
        mesh.triangles.iter().flatten().map(|&k| k as i32),
        i32::to_le_bytes,
    );
    array(w, "Int32", "connectivity", 1, &connectivity)?;
    let offsets = bytes_of((1..=m as i32).map(|k| 3 * k), i32::to_le_bytes);
    array(w, "Int32", "offsets", 1, &offsets)?;
    array(w, "UInt8", "types", 1, &vec![5u8; m])?;
    end(w)
}

/// Write the ParaView series file listing `(time, relative file)` entries.
pub fn write_pvd_to(w: &mut dyn Write, entries: &[(f64, String)]) -> io::Result<()> {
    writeln!(w, r#"<?xml version="1.0"?>"#)?;
    writeln!(
        w,
        r#"<VTKFile type="Collection" version="1.0" byte_order="LittleEndian">"#
    )?;
    writeln!(w, "  <Collection>")?;
    for (t, file) in entries {
        writeln!(w, r#"    <DataSet timestep="{t}" part="0" file="{file}"/>"#)?;
    }
    writeln!(w, "  </Collection>")?;
    writeln!(w, "</VTKFile>")
}
