//! Reading back the particle frames floe wrote (`frames/frame_NNNNN.vtu`
//! or `.ply`), for the commands that work over a finished run
//! (`floe surface`, `floe render`): each particle's position, blend weight
//! β, temperature and phase.
//!
//! Only floe's own layouts are read: a VTU of inline base64 arrays with a
//! UInt32 header ([`super::vtu`]), a binary little-endian PLY whose first
//! element is `vertex` with scalar properties ([`super::ply`]). Anything
//! else is an error that names the file and what was missing.

use floe_core::Vec3;
use std::path::Path;

/// The particles of one frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FramePoints {
    pub x: Vec<Vec3>,
    pub beta: Vec<f32>,
    /// °C.
    pub temperature: Vec<f64>,
    /// 0 liquid, 1 solid.
    pub phase: Vec<u8>,
}

/// Read the frame at `path` (`.vtu` or `.ply`).
pub fn read(path: &Path) -> Result<FramePoints, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let parsed = match path.extension().and_then(|e| e.to_str()) {
        Some("vtu") => parse_vtu(&bytes),
        Some("ply") => parse_ply(&bytes),
        _ => Err("not a .vtu or .ply frame".to_string()),
    };
    parsed.map_err(|e| format!("{}: {e}", path.display()))
}

/// The values of the inline binary `DataArray` named `name`, of `size`
/// bytes each.
fn vtu_array(text: &str, name: &str, size: usize) -> Result<Vec<u8>, String> {
    let key = format!(r#"Name="{name}""#);
    let at = text.find(&key).ok_or_else(|| format!("no {name} array"))?;
    let start = at
        + text[at..]
            .find('>')
            .ok_or("a DataArray tag is not closed")?
        + 1;
    let end = start
        + text[start..]
            .find("</DataArray>")
            .ok_or_else(|| format!("the {name} array is not closed"))?;
    let data = super::unbase64(text[start..end].trim())
        .ok_or_else(|| format!("the {name} array is not base64"))?;
    if data.len() < 4 {
        return Err(format!("the {name} array is empty"));
    }
    let count = u32::from_le_bytes([data[0], data[1], data[2], data[3]]) as usize;
    if data.len() < 4 + count || !count.is_multiple_of(size) {
        return Err(format!("the {name} array is cut short"));
    }
    Ok(data[4..4 + count].to_vec())
}

fn parse_vtu(bytes: &[u8]) -> Result<FramePoints, String> {
    let text = std::str::from_utf8(bytes).map_err(|_| "not a text file")?;
    if !text.contains(r#"type="UnstructuredGrid""#) {
        return Err("not a VTK unstructured grid".into());
    }
    let f32s = |b: Vec<u8>| -> Vec<f32> {
        b.chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect()
    };
    let points = f32s(vtu_array(text, "Points", 12)?);
    let beta = f32s(vtu_array(text, "beta", 4)?);
    let temperature: Vec<f64> = vtu_array(text, "temperature", 8)?
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
        .collect();
    let phase = vtu_array(text, "phase", 1)?;
    let x: Vec<Vec3> = points
        .chunks_exact(3)
        .map(|c| Vec3::new(c[0], c[1], c[2]))
        .collect();
    if beta.len() != x.len() || temperature.len() != x.len() || phase.len() != x.len() {
        return Err(format!(
            "{} positions but {} blend weights, {} temperatures and {} phases",
            x.len(),
            beta.len(),
            temperature.len(),
            phase.len()
        ));
    }
    Ok(FramePoints {
        x,
        beta,
        temperature,
        phase,
    })
}

fn parse_ply(bytes: &[u8]) -> Result<FramePoints, String> {
    let end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .ok_or("no end_header")?;
    let header = std::str::from_utf8(&bytes[..end]).map_err(|_| "the header is not text")?;
    let mut lines = header.lines();
    if lines.next() != Some("ply") {
        return Err("not a PLY file".into());
    }
    let (mut count, mut row, mut offsets) = (None, 0usize, Vec::new());
    let mut binary = false;
    for line in lines {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words[..] {
            ["format", f, _] => binary = f == "binary_little_endian",
            ["element", "vertex", n] if count.is_none() => {
                count = Some(n.parse::<usize>().map_err(|_| "a bad vertex count")?)
            }
            ["element", ..] => break,
            ["property", ty, name] => {
                let size = match ty {
                    "char" | "uchar" | "int8" | "uint8" => 1,
                    "short" | "ushort" | "int16" | "uint16" => 2,
                    "int" | "uint" | "float" | "int32" | "uint32" | "float32" => 4,
                    "double" | "float64" => 8,
                    _ => return Err(format!("property {name} has type {ty}")),
                };
                offsets.push((name.to_string(), ty.to_string(), row));
                row += size;
            }
            ["property", "list", ..] => return Err("the vertex element holds a list".into()),
            _ => {}
        }
    }
    if !binary {
        return Err("not binary_little_endian (floe writes that)".into());
    }
    let count = count.ok_or("no vertex element")?;
    let body = &bytes[end + 11..];
    if body.len() < count * row {
        return Err(format!(
            "{count} vertices of {row} bytes claimed, {} bytes there",
            body.len()
        ));
    }
    let at = |name: &str, types: &[&str]| -> Result<usize, String> {
        match offsets.iter().find(|o| o.0 == name) {
            Some((_, ty, at)) if types.contains(&ty.as_str()) => Ok(*at),
            Some((_, ty, _)) => Err(format!("property {name} is {ty}, not {}", types[0])),
            None => Err(format!("no property {name}")),
        }
    };
    let float = ["float", "float32"];
    let (ox, oy, oz) = (at("x", &float)?, at("y", &float)?, at("z", &float)?);
    let ob = at("beta", &float)?;
    let ot = at("temperature", &["double", "float64"])?;
    let op = at("phase", &["uchar", "uint8"])?;
    let bytes = |i: usize, at: usize, n: usize| &body[i * row + at..i * row + at + n];
    let f32_at = |i: usize, at: usize| f32::from_le_bytes(bytes(i, at, 4).try_into().expect("4"));
    Ok(FramePoints {
        x: (0..count)
            .map(|i| Vec3::new(f32_at(i, ox), f32_at(i, oy), f32_at(i, oz)))
            .collect(),
        beta: (0..count).map(|i| f32_at(i, ob)).collect(),
        temperature: (0..count)
            .map(|i| f64::from_le_bytes(bytes(i, ot, 8).try_into().expect("8")))
            .collect(),
        phase: (0..count).map(|i| bytes(i, op, 1)[0]).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use floe_core::{Material, Particles, Phase};

    #[test]
    fn frames_read_back_as_written() {
        let mut p = Particles::default();
        let state = Material::water().heat.state;
        for k in 0..5 {
            let x = Vec3::new(k as f32, 0.5 * k as f32, -0.25);
            p.push(x, Vec3::ONE, 1.0, 1.0, 0, &state, 5.0, Phase::Liquid);
            p.beta[k] = 0.2 * k as f32;
        }
        p.phase[1] = Phase::Solid;
        p.temperature[2] = -3.5;
        let piece = vec![-1; 5];
        let (mut vtu, mut ply) = (Vec::new(), Vec::new());
        super::super::vtu::write_frame_to(&mut vtu, &p, &piece).unwrap();
        super::super::ply::write_frame_to(&mut ply, &p, &piece).unwrap();
        let want = FramePoints {
            x: p.x.clone(),
            beta: p.beta.clone(),
            temperature: p.temperature.clone(),
            phase: p.phase.iter().map(|&ph| ph as u8).collect(),
        };
        assert_eq!(parse_vtu(&vtu).unwrap(), want);
        assert_eq!(parse_ply(&ply).unwrap(), want);
        // Cut short: an error, not a panic.
        assert!(parse_ply(&ply[..ply.len() - 3])
            .unwrap_err()
            .contains("claimed"));
        let cut = String::from_utf8(vtu[..vtu.len() / 2].to_vec()).unwrap();
        assert!(parse_vtu(cut.as_bytes()).is_err());
    }
}
