//! Reading triangle meshes and point clouds (OBJ, PLY) for `[[solid]]`
//! blocks into the core's [`TriMesh`](floe_core::TriMesh), which the
//! engine fills with lattice particles when it builds the block.
//!
//! Readers: OBJ (`v` and `f` lines; `f a/b/c …` index forms; negative
//! indices; polygons fanned into triangles) and PLY (ASCII and binary,
//! either byte order; a `vertex` element with `x y z` and a `face` element
//! with a `vertex_indices` or `vertex_index` list). Counts a file claims
//! are checked against its size before anything is allocated for them.

pub use floe_core::TriMesh as Mesh;
use floe_core::Vec3;
use std::path::Path;

/// Read an `.obj` or `.ply` file with at least one face.
pub fn load(path: &Path) -> Result<Mesh, String> {
    let mesh = read(path)?;
    if mesh.triangles.is_empty() {
        return Err(format!("{}: the mesh has no faces", path.display()));
    }
    Ok(mesh)
}

/// Read the vertices (and faces, if any) of an `.obj` or `.ply` file:
/// a point cloud needs no faces.
pub fn read(path: &Path) -> Result<Mesh, String> {
    let mesh = read_maybe_empty(path)?;
    if mesh.vertices.is_empty() {
        return Err(format!("{}: the file has no vertices", path.display()));
    }
    Ok(mesh)
}

/// [`read`], where a file of no vertices is an empty mesh (a surface of a
/// part with no particles).
pub fn read_maybe_empty(path: &Path) -> Result<Mesh, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let mesh = match ext.as_str() {
        "obj" => parse_obj(&String::from_utf8_lossy(&bytes)),
        "ply" => parse_ply(&bytes),
        _ => Err(format!(
            "unknown mesh format \".{ext}\": use an .obj or .ply file"
        )),
    }
    .map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(mesh)
}

fn parse_obj(text: &str) -> Result<Mesh, String> {
    let mut m = Mesh::default();
    for (n, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => {
                let c: Vec<f32> = words
                    .take(3)
                    .map(|w| w.parse().unwrap_or(f32::NAN))
                    .collect();
                if c.len() < 3 || c.iter().any(|v| !v.is_finite()) {
                    return Err(format!("line {}: a vertex needs three numbers", n + 1));
                }
                m.vertices.push(Vec3::new(c[0], c[1], c[2]));
            }
            Some("f") => {
                let mut idx = Vec::new();
                for w in words {
                    let first = w.split('/').next().unwrap_or("");
                    let i: i64 = first
                        .parse()
                        .map_err(|_| format!("line {}: bad face index \"{w}\"", n + 1))?;
                    let count = m.vertices.len() as i64;
                    let i = if i < 0 { count + i } else { i - 1 };
                    if i < 0 || i >= count {
                        return Err(format!("line {}: face index {first} out of range", n + 1));
                    }
                    idx.push(i as u32);
                }
                if idx.len() < 3 {
                    return Err(format!("line {}: a face needs three vertices", n + 1));
                }
                for k in 1..idx.len() - 1 {
                    m.triangles.push([idx[0], idx[k], idx[k + 1]]);
                }
            }
            _ => {}
        }
    }
    Ok(m)
}

/// A PLY scalar type's size in bytes.
fn ply_size(t: &str) -> Option<usize> {
    Some(match t {
        "char" | "uchar" | "int8" | "uint8" => 1,
        "short" | "ushort" | "int16" | "uint16" => 2,
        "int" | "uint" | "float" | "int32" | "uint32" | "float32" => 4,
        "double" | "float64" => 8,
        _ => return None,
    })
}

fn ply_read(t: &str, b: &[u8], big: bool) -> f64 {
    macro_rules! get {
        ($ty:ty, $n:expr) => {{
            let a: [u8; $n] = b[..$n].try_into().unwrap();
            (if big {
                <$ty>::from_be_bytes(a)
            } else {
                <$ty>::from_le_bytes(a)
            }) as f64
        }};
    }
    match t {
        "char" | "int8" => b[0] as i8 as f64,
        "uchar" | "uint8" => b[0] as f64,
        "short" | "int16" => get!(i16, 2),
        "ushort" | "uint16" => get!(u16, 2),
        "int" | "int32" => get!(i32, 4),
        "uint" | "uint32" => get!(u32, 4),
        "float" | "float32" => get!(f32, 4),
        _ => get!(f64, 8),
    }
}

/// One property of a PLY element: a scalar, or a list (count type, item type).
enum Property {
    Scalar(String, String),
    List(String, String, String),
}

fn parse_ply(bytes: &[u8]) -> Result<Mesh, String> {
    let end = b"end_header";
    let at = bytes
        .windows(end.len())
        .position(|w| w == end)
        .ok_or("not a PLY file (no end_header)")?;
    let mut body = at + end.len();
    while body < bytes.len() && (bytes[body] == b'\r' || bytes[body] == b'\n') {
        body += 1;
        if bytes[body - 1] == b'\n' {
            break;
        }
    }
    let header = String::from_utf8_lossy(&bytes[..at]);
    let mut format = "";
    let mut elements: Vec<(String, usize, Vec<Property>)> = Vec::new();
    for line in header.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.as_slice() {
            ["format", f, ..] => format = f,
            ["element", name, n] => {
                let n = n
                    .parse()
                    .map_err(|_| format!("bad element count \"{n}\""))?;
                elements.push((name.to_string(), n, Vec::new()));
            }
            ["property", "list", c, t, name] => elements
                .last_mut()
                .ok_or("a property before any element")?
                .2
                .push(Property::List(
                    c.to_string(),
                    t.to_string(),
                    name.to_string(),
                )),
            ["property", t, name] => elements
                .last_mut()
                .ok_or("a property before any element")?
                .2
                .push(Property::Scalar(t.to_string(), name.to_string())),
            _ => {}
        }
    }
    let (ascii, big) = match format {
        "ascii" => (true, false),
        "binary_little_endian" => (false, false),
        "binary_big_endian" => (false, true),
        f => return Err(format!("unknown PLY format \"{f}\"")),
    };
    let mut m = Mesh::default();
    let text = String::from_utf8_lossy(&bytes[body..]);
    let mut words = text.split_whitespace();
    let mut pos = body;
    let short = || "the file ends before its elements do".to_string();
    for (name, count, props) in &elements {
        for _ in 0..*count {
            let mut xyz = [f64::NAN; 3];
            for p in props {
                let mut scalar = |t: &str| -> Result<f64, String> {
                    if ascii {
                        words.next().and_then(|w| w.parse().ok()).ok_or_else(short)
                    } else {
                        let n = ply_size(t).ok_or(format!("unknown PLY type \"{t}\""))?;
                        let b = bytes.get(pos..pos + n).ok_or_else(short)?;
                        pos += n;
                        Ok(ply_read(t, b, big))
                    }
                };
                match p {
                    Property::Scalar(t, pname) => {
                        let v = scalar(t)?;
                        if let Some(k) = ["x", "y", "z"].iter().position(|a| a == pname) {
                            xyz[k] = v;
                        }
                    }
                    Property::List(c, t, pname) => {
                        let n = scalar(c)? as usize;
                        // A count is not trusted with memory: the file
                        // runs out first if it lies.
                        let mut idx = Vec::with_capacity(n.min(64));
                        for _ in 0..n {
                            idx.push(scalar(t)? as u32);
                        }
                        if name == "face" && (pname == "vertex_indices" || pname == "vertex_index")
                        {
                            if n < 3 {
                                return Err("a face needs three vertices".into());
                            }
                            for k in 1..n - 1 {
                                m.triangles.push([idx[0], idx[k], idx[k + 1]]);
                            }
                        }
                    }
                }
            }
            if name == "vertex" {
                if xyz.iter().any(|v| !v.is_finite()) {
                    return Err("a vertex lacks x, y or z".into());
                }
                m.vertices
                    .push(Vec3::new(xyz[0] as f32, xyz[1] as f32, xyz[2] as f32));
            }
        }
    }
    let nv = m.vertices.len() as u32;
    if m.triangles.iter().flatten().any(|&i| i >= nv) {
        return Err("a face refers to a vertex that does not exist".into());
    }
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use floe_core::bench::Lattice;

    /// Hostile files are refused, never allocated for or looped over on
    /// their word: a binary PLY face claiming four billion vertices, and a
    /// mesh reaching 10⁷ m out of a 1 m container (10¹⁶ rays without a bound).
    #[test]
    fn hostile_files_are_refused_without_allocating_what_they_claim() {
        let mut ply = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uint uint vertex_indices\nend_header\n".to_vec();
        for v in [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] {
            ply.extend_from_slice(&v.to_le_bytes());
        }
        ply.extend_from_slice(&u32::MAX.to_le_bytes());
        ply.extend_from_slice(&[0, 0, 0, 0, 1, 0, 0, 0]);
        let err = parse_ply(&ply).unwrap_err();
        assert!(err.contains("ends before"), "{err}");
        let far = format!("{CUBE_OBJ}v 1e7 1e7 1e7\nv -1e7 -1e7 -1e7\nv 1e7 -1e7 1e7\nf 9 10 11\n");
        let mesh = parse_obj(&far).unwrap();
        let lattice = Lattice::new(Vec3::ZERO, Vec3::ONE, 0.05);
        let start = std::time::Instant::now();
        let _ = mesh.lattice_points(&lattice);
        assert!(start.elapsed().as_secs_f64() < 5.0);
    }

    /// A closed cube `[0, 1]³` as OBJ text.
    pub(crate) const CUBE_OBJ: &str =
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n\
f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n";

    #[test]
    fn a_cube_mesh_is_closed_and_holds_the_lattice_points_inside_it() {
        let mesh = parse_obj(CUBE_OBJ).unwrap();
        assert_eq!(mesh.triangles.len(), 12);
        assert_eq!(mesh.open_edges(), 0);
        let lattice = Lattice::new(Vec3::splat(-1.0), Vec3::splat(2.0), 0.05);
        let pts = mesh.lattice_points(&lattice);
        // Points at -0.95 + 0.1 k inside [0, 1]: k = 10..=19 → 10 per axis.
        assert_eq!(pts.len(), 1000);
        assert!(pts
            .iter()
            .all(|p| p.cmpge(Vec3::ZERO).all() && p.cmple(Vec3::ONE).all()));
        // The same cube written as ASCII PLY reads the same.
        let ply = "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\nelement face 6\nproperty list uchar int vertex_indices\nend_header\n\
0 0 0\n1 0 0\n1 1 0\n0 1 0\n0 0 1\n1 0 1\n1 1 1\n0 1 1\n4 0 3 2 1\n4 4 5 6 7\n4 0 1 5 4\n4 1 2 6 5\n4 2 3 7 6\n4 3 0 4 7\n";
        let from_ply = parse_ply(ply.as_bytes()).unwrap();
        assert_eq!(from_ply.triangles, mesh.triangles);
        assert_eq!(from_ply.lattice_points(&lattice).len(), 1000);
        // Without its top face the surface is open.
        let mut open = mesh.clone();
        open.triangles.truncate(10);
        assert!(open.open_edges() > 0);
    }
}
