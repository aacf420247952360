//! Output files: one writer per format, each into any `Write`; the output
//! folder ([`out_dir`]) writes every file atomically (a temporary name,
//! then a rename, so a reader or a crash never sees half a frame) and
//! records it as floe's.

pub mod frames;
pub mod obj;
pub mod out_dir;
pub mod ply;
pub mod stats;
pub mod vtu;

/// Standard base64 (RFC 4648) of `data`, appended to `out`.
pub fn base64(data: &[u8], out: &mut String) {
    const TABLE: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    out.reserve(data.len().div_ceil(3) * 4);
    for chunk in data.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        let chars = [n >> 18, n >> 12, n >> 6, n].map(|v| TABLE[(v & 63) as usize] as char);
        let keep = chunk.len() + 1;
        for (k, c) in chars.iter().enumerate() {
            out.push(if k < keep { *c } else { '=' });
        }
    }
}

/// The bytes of standard base64 `text` (padding optional), or `None` when
/// it is not base64.
pub fn unbase64(text: &str) -> Option<Vec<u8>> {
    let value = |c: u8| -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return None,
        } as u32)
    };
    let text = text.trim_end_matches('=').as_bytes();
    let mut out = Vec::with_capacity(text.len() * 3 / 4);
    for chunk in text.chunks(4) {
        if chunk.len() == 1 {
            return None;
        }
        let mut n = 0u32;
        for (k, &c) in chunk.iter().enumerate() {
            n |= value(c)? << (18 - 6 * k);
        }
        out.extend_from_slice(&n.to_be_bytes()[1..chunk.len()]);
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    #[test]
    fn base64_matches_rfc4648_vectors_both_ways() {
        for (input, expected) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            let mut s = String::new();
            super::base64(input.as_bytes(), &mut s);
            assert_eq!(s, expected);
            assert_eq!(super::unbase64(&s).unwrap(), input.as_bytes());
        }
    }
}
