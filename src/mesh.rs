//! Closed triangle meshes (OBJ, PLY) for `[[solid]]` blocks: reading,
//! checking that they are closed, and filling them with lattice particles.
//!
//! A lattice point is inside when a ray from it along +x crosses the surface
//! an odd number of times. The rays of one lattice row share their
//! crossings, so a mesh of `T` triangles costs `O(T)` plus the points. Rays
//! run a small fraction of a spacing off the lattice rows so that they do not
//! graze the edges and vertices of meshes built on the same grid.
//!
//! A point cloud (`[[solid]] points = { file }`) is read the same way; its
//! vertices become the particles.
//!
//! Readers: OBJ (`v` and `f` lines; `f a/b/c …` index forms; negative
//! indices; polygons fanned into triangles) and PLY (ASCII and binary,
//! either byte order; a `vertex` element with `x y z` and a `face` element
//! with a `vertex_indices` or `vertex_index` list).

use floe_core::sampling::Lattice;
use floe_core::Vec3;
use std::collections::HashMap;
use std::path::Path;

/// A triangle mesh.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    pub vertices: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
}

impl Mesh {
    /// Read an `.obj` or `.ply` file with at least one face.
    pub fn load(path: &Path) -> Result<Self, String> {
        let mesh = Self::read(path)?;
        if mesh.triangles.is_empty() {
            return Err(format!("{}: the mesh has no faces", path.display()));
        }
        Ok(mesh)
    }

    /// Read the vertices (and faces, if any) of an `.obj` or `.ply` file:
    /// a point cloud needs no faces.
    pub fn read(path: &Path) -> Result<Self, String> {
        let bytes =
            std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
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
        if mesh.vertices.is_empty() {
            return Err(format!("{}: the file has no vertices", path.display()));
        }
        Ok(mesh)
    }

    /// Edges that do not belong to exactly two triangles (0 for a closed
    /// surface).
    pub fn open_edges(&self) -> usize {
        let mut count: HashMap<(u32, u32), u32> = HashMap::new();
        for t in &self.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                *count.entry((a.min(b), a.max(b))).or_default() += 1;
            }
        }
        count.values().filter(|&&c| c != 2).count()
    }

    /// Scale then translate every vertex.
    pub fn transform(&mut self, scale: f32, offset: Vec3) {
        for v in &mut self.vertices {
            *v = *v * scale + offset;
        }
    }

    /// Bounding box.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for v in &self.vertices {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
        (lo, hi)
    }

    /// The lattice points inside the (closed) mesh, in lattice order.
    pub fn lattice_points(&self, lattice: &Lattice) -> Vec<Vec3> {
        let (lo, hi) = self.bounds();
        let d = lattice.spacing;
        let o = lattice.origin;
        let row = |v: f32, a: usize| ((v - o[a]) / d).floor() as i64;
        // Rows of the lattice only: a mesh reaching far outside the
        // container costs no more than one that fits it.
        let (jn, kn) = (row(lattice.max.y, 1) + 1, row(lattice.max.z, 2) + 1);
        let (j0, j1) = (row(lo.y, 1).max(0), (row(hi.y, 1) + 1).min(jn));
        let (k0, k1) = (row(lo.z, 2).max(0), (row(hi.z, 2) + 1).min(kn));
        if j1 < j0 || k1 < k0 {
            return Vec::new();
        }
        let nk = (k1 - k0 + 1) as usize;
        let mut crossings: Vec<Vec<f32>> = vec![Vec::new(); (j1 - j0 + 1) as usize * nk];
        // Off-lattice ray offsets (fractions of d, irrational-looking on purpose).
        let (ey, ez) = (0.000_137 * d, 0.000_291 * d);
        for t in &self.triangles {
            let [a, b, c] = t.map(|v| self.vertices[v as usize]);
            let tlo = a.min(b).min(c);
            let thi = a.max(b).max(c);
            for j in row(tlo.y, 1).max(j0)..=row(thi.y, 1).min(j1) + 1 {
                for k in row(tlo.z, 2).max(k0)..=row(thi.z, 2).min(k1) + 1 {
                    if j > j1 || k > k1 {
                        continue;
                    }
                    let (y, z) = (o.y + j as f32 * d + ey, o.z + k as f32 * d + ez);
                    if let Some(x) = ray_x(a, b, c, y, z) {
                        crossings[(j - j0) as usize * nk + (k - k0) as usize].push(x);
                    }
                }
            }
        }
        let mut points = Vec::new();
        for k in k0..=k1 {
            for j in j0..=j1 {
                let xs = &mut crossings[(j - j0) as usize * nk + (k - k0) as usize];
                if xs.len() < 2 {
                    continue;
                }
                xs.sort_by(f32::total_cmp);
                for pair in xs.chunks_exact(2) {
                    let i0 = ((pair[0] - o.x) / d).ceil().max(0.0) as i64;
                    let i1 = ((pair[1] - o.x) / d).floor() as i64;
                    for i in i0..=i1 {
                        let p = o + Vec3::new(i as f32, j as f32, k as f32) * d;
                        if p.cmple(lattice.max + Vec3::splat(1e-4 * d)).all() {
                            points.push(p);
                        }
                    }
                }
            }
        }
        points.sort_by_key(|p| {
            let q = lattice.key(*p);
            (q[2], q[1], q[0])
        });
        points
    }
}

/// Where the line `(·, y, z)` along x crosses triangle `abc`, if it does.
fn ray_x(a: Vec3, b: Vec3, c: Vec3, y: f32, z: f32) -> Option<f32> {
    // Barycentric coordinates in the (y, z) projection.
    let det = (b.y - a.y) * (c.z - a.z) - (c.y - a.y) * (b.z - a.z);
    if det.abs() < 1e-20 {
        return None;
    }
    let u = ((y - a.y) * (c.z - a.z) - (c.y - a.y) * (z - a.z)) / det;
    let v = ((b.y - a.y) * (z - a.z) - (y - a.y) * (b.z - a.z)) / det;
    if u < 0.0 || v < 0.0 || u + v > 1.0 {
        return None;
    }
    Some(a.x + u * (b.x - a.x) + v * (c.x - a.x))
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
