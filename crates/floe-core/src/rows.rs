//! Editable compressed rows: a list of `u32` per key (the tets around a
//! particle, the clusters a particle is a member of) in one shared buffer,
//! with O(1) edits.
//!
//! Each row owns a range of the buffer with room to spare (its capacity). A
//! push into a full row moves the row to the end of the buffer with twice
//! the room; the range it leaves is waste until the rows are packed
//! ([`Rows::pack_if_wasteful`], which the solid calls when the particles are
//! reordered: that costs a pass over everything anyway). So a local change to the
//! solid costs the size of the rows it touches, never a pass over all rows.

/// Rows of `u32`, one per key `0..len()`.
#[derive(Debug, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Rows {
    start: Vec<u32>,
    len: Vec<u32>,
    cap: Vec<u32>,
    data: Vec<u32>,
}

impl Clone for Rows {
    fn clone(&self) -> Self {
        let mut r = Self::default();
        r.clone_from(self);
        r
    }

    /// Field by field, into the memory these rows have (the derived one
    /// would allocate anew).
    fn clone_from(&mut self, o: &Rows) {
        let Rows {
            start,
            len,
            cap,
            data,
        } = o;
        self.start.clone_from(start);
        self.len.clone_from(len);
        self.cap.clone_from(cap);
        self.data.clone_from(data);
    }
}

impl Rows {
    /// Rows built from `(key, value)` pairs over `keys` keys, each row in
    /// the pairs' order, packed without spare room.
    pub fn from_pairs(keys: usize, pairs: impl Iterator<Item = (u32, u32)> + Clone) -> Self {
        let mut r = Self::default();
        r.refill(keys, pairs);
        r
    }

    /// The same, reusing this one's memory.
    pub fn refill(&mut self, keys: usize, pairs: impl Iterator<Item = (u32, u32)> + Clone) {
        self.len.clear();
        self.len.resize(keys, 0);
        for (k, _) in pairs.clone() {
            self.len[k as usize] += 1;
        }
        self.start.clear();
        let mut at = 0u32;
        for &l in &self.len {
            self.start.push(at);
            at += l;
        }
        self.data.clear();
        self.data.resize(at as usize, 0);
        // Fill with `cap` as the cursor, then set it to the length.
        self.cap.clone_from(&self.start);
        for (k, v) in pairs {
            let c = &mut self.cap[k as usize];
            self.data[*c as usize] = v;
            *c += 1;
        }
        self.cap.clone_from(&self.len);
    }

    /// The rows of each particle's tets: row `i` lists the tets (their
    /// indices in `tets`) that contain particle `i`, in increasing order.
    /// Tets marked dead (`u32::MAX` corners) are left out.
    pub fn incidence(particles: usize, tets: &[[u32; 4]]) -> Self {
        Self::from_pairs(
            particles,
            tets.iter()
                .enumerate()
                .filter(|(_, t)| t[0] != u32::MAX)
                .flat_map(|(k, t)| t.iter().map(move |&v| (v, k as u32))),
        )
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.len.len()
    }

    /// True when there are no rows.
    pub fn is_empty(&self) -> bool {
        self.len.is_empty()
    }

    /// Add empty rows up to `keys` rows.
    pub fn grow_to(&mut self, keys: usize) {
        while self.len.len() < keys {
            self.start.push(self.data.len() as u32);
            self.len.push(0);
            self.cap.push(0);
        }
    }

    /// Row `k`.
    #[inline]
    pub fn of(&self, k: usize) -> &[u32] {
        let s = self.start[k] as usize;
        &self.data[s..s + self.len[k] as usize]
    }

    /// Append `v` to row `k`.
    pub fn push(&mut self, k: usize, v: u32) {
        let (s, l, c) = (
            self.start[k] as usize,
            self.len[k] as usize,
            self.cap[k] as usize,
        );
        if l == c {
            // Move the row to the end with twice the room.
            let cap = (2 * c).max(4);
            let at = self.data.len();
            self.data.extend_from_within(s..s + l);
            self.data.resize(at + cap, 0);
            self.start[k] = at as u32;
            self.cap[k] = cap as u32;
        }
        let s = self.start[k] as usize;
        self.data[s + l] = v;
        self.len[k] += 1;
    }

    /// Remove one `v` from row `k` (the last value takes its place); false
    /// when the row does not hold it.
    pub fn remove(&mut self, k: usize, v: u32) -> bool {
        let s = self.start[k] as usize;
        let l = self.len[k] as usize;
        let Some(at) = self.data[s..s + l].iter().position(|&x| x == v) else {
            return false;
        };
        self.data[s + at] = self.data[s + l - 1];
        self.len[k] -= 1;
        true
    }

    /// Keep in row `k` only the values `keep` accepts, in their order.
    pub fn retain(&mut self, k: usize, mut keep: impl FnMut(u32) -> bool) {
        let s = self.start[k] as usize;
        let mut kept = 0;
        for r in 0..self.len[k] as usize {
            let v = self.data[s + r];
            if keep(v) {
                self.data[s + kept] = v;
                kept += 1;
            }
        }
        self.len[k] = kept as u32;
    }

    /// Permute the keys (row `k` becomes that of key `order[k]`), leaving
    /// the values where they are: only the rows' ranges move, so this
    /// allocates nothing and holds one copy of the values. `scratch` is
    /// reused.
    pub fn permute_keys(&mut self, order: &[u32], scratch: &mut Vec<u32>) {
        for header in [&mut self.start, &mut self.len, &mut self.cap] {
            scratch.clear();
            scratch.extend(order.iter().map(|&old| header[old as usize]));
            std::mem::swap(header, scratch);
        }
    }

    /// When more than a quarter of the buffer lies outside the rows (left
    /// behind by rows that moved, or spare room), move the rows down over
    /// it, in the order they lie in, and give back what lies beyond a quarter
    /// more. `scratch` is
    /// reused.
    pub fn pack_if_wasteful(&mut self, scratch: &mut Vec<u32>) {
        let live: usize = self.len.iter().map(|&l| l as usize).sum();
        if self.data.len() <= live + live / 4 {
            return;
        }
        scratch.clear();
        scratch.extend(0..self.len.len() as u32);
        scratch.sort_unstable_by_key(|&k| self.start[k as usize]);
        let mut at = 0usize;
        for &k in scratch.iter() {
            let (s, l) = (
                self.start[k as usize] as usize,
                self.len[k as usize] as usize,
            );
            self.data.copy_within(s..s + l, at);
            self.start[k as usize] = at as u32;
            self.cap[k as usize] = l as u32;
            at += l;
        }
        self.data.truncate(at);
        self.data.shrink_to(at + at / 4);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edits_and_permutations_keep_every_row_and_packing_keeps_them_too() {
        let mut r = Rows::from_pairs(3, [(0, 5), (2, 7), (0, 6)].into_iter());
        assert_eq!(r.of(0), &[5, 6]);
        assert_eq!(r.of(1), &[] as &[u32]);
        for v in 0..10 {
            r.push(1, v);
        }
        r.push(0, 8);
        assert!(r.remove(0, 5));
        assert!(!r.remove(0, 5));
        let row0 = r.of(0).to_vec();
        let mut sorted = row0.clone();
        sorted.sort();
        assert_eq!(sorted, [6, 8]);
        assert_eq!(r.of(1), &(0..10).collect::<Vec<_>>()[..]);
        assert_eq!(r.of(2), &[7]);
        let mut scratch = Vec::new();
        r.permute_keys(&[2, 0, 1], &mut scratch);
        assert_eq!(r.of(0), &[7]);
        assert_eq!(r.of(1), &row0[..]);
        assert_eq!(r.of(2), &(0..10).collect::<Vec<_>>()[..]);
        // Packed: the rows end to end, nothing between them.
        r.pack_if_wasteful(&mut scratch);
        assert_eq!(r.data.len(), 13);
        assert_eq!(r.of(0), &[7]);
        assert_eq!(r.of(1), &row0[..]);
        assert_eq!(r.of(2), &(0..10).collect::<Vec<_>>()[..]);
        r.push(0, 9);
        assert_eq!(r.of(0), &[7, 9]);
    }
}
