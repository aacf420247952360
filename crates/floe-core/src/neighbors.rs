//! Stage 1 of the step (docs/design.md §2): neighbour search on a uniform grid.
//!
//! The grid's cell is the kernel's support radius `h`, so every neighbour of a
//! particle lies in the 27 cells around its own. The grid is dense over the
//! scene's fixed bounds (the container grown by one cell): particles are kept
//! inside the container, so every cell coordinate is in range. Building it is
//! a counting sort of particle indices by cell, O(N + cells), in index order
//! within a cell, hence deterministic.
//!
//! The grid keeps the points' positions in cell order too, so that a query
//! scans nine contiguous runs (rows of three cells) and keeps a candidate
//! without a branch. On a 19k-particle dam break this took the liquid's
//! lists from 12.6 to 7.0 ms on one thread (6.4 to 4.4–4.9 ms on two).
//!
//! Neighbour lists are stored once per step in compressed rows (CSR) and are
//! reused by every pass of the pressure solver. Every `reorder_interval`
//! steps the particles themselves are permuted along a Morton (Z-order) curve
//! of their cells so that neighbours sit close in memory; see
//! [`crate::step::reorder`] (`Particles::permute`, `Solid::remap`) for what
//! survives a reorder.
//!
//! Reads: positions. Writes: the grid, the fluid–fluid and fluid–boundary
//! neighbour lists, and (when reordering) the order of every particle array.

use crate::par::*;
use glam::Vec3;

/// Cells per search radius: a cell is `h / REACH` wide and a query scans
/// the `(2 REACH + 1)³` cells around its own. Cells of `h/2` (125 to scan,
/// 42% fewer candidates) were slower on a 19k-particle dam break: its
/// liquid lists took 9.3–9.9 ms on one thread against 7.0 with cells of
/// `h`, and the grid's rebuild twice as long; more, shorter rows cost more
/// than the candidates they save.
const REACH: i32 = 1;

/// A dense uniform grid over fixed bounds holding point indices per cell.
#[derive(Clone, Debug)]
pub struct Grid {
    origin: Vec3,
    inv_cell: f32,
    dims: [i32; 3],
    /// `cell_start[c]..cell_start[c + 1]` is the range of `sorted` in cell `c`.
    cell_start: Vec<u32>,
    /// Point indices ordered by cell, then by index.
    sorted: Vec<u32>,
    /// Their positions, in the same order: a candidate scan reads three
    /// contiguous runs of memory per row of cells.
    sorted_x: Vec<Vec3>,
    cell_of: Vec<u32>,
}

impl Grid {
    /// Number of cells a grid over `[min, max]` with cell size `cell` needs.
    pub fn cell_count(min: Vec3, max: Vec3, h: f32) -> u64 {
        let d = ((max - min) / (h / REACH as f32)).ceil();
        (d.x as u64 + 1) * (d.y as u64 + 1) * (d.z as u64 + 1)
    }

    /// An empty grid over `[min, max]`; points outside are clamped to the
    /// border cells (still correct, only slower).
    pub fn new(min: Vec3, max: Vec3, h: f32) -> Self {
        let cell = h / REACH as f32;
        let d = ((max - min) / cell).ceil();
        let dims = [d.x as i32 + 1, d.y as i32 + 1, d.z as i32 + 1];
        let cells = dims[0] as usize * dims[1] as usize * dims[2] as usize;
        Self {
            origin: min,
            inv_cell: 1.0 / cell,
            dims,
            cell_start: vec![0; cells + 1],
            sorted: Vec::new(),
            sorted_x: Vec::new(),
            cell_of: Vec::new(),
        }
    }

    /// Integer cell coordinates of `p`, clamped into the grid.
    #[inline]
    pub fn coords(&self, p: Vec3) -> [i32; 3] {
        let c = ((p - self.origin) * self.inv_cell).floor();
        [
            (c.x as i32).clamp(0, self.dims[0] - 1),
            (c.y as i32).clamp(0, self.dims[1] - 1),
            (c.z as i32).clamp(0, self.dims[2] - 1),
        ]
    }

    #[inline]
    fn linear(&self, c: [i32; 3]) -> usize {
        (c[0] as usize)
            + self.dims[0] as usize * (c[1] as usize + self.dims[1] as usize * c[2] as usize)
    }

    /// Sort the points `x` into the grid (counting sort; no allocation once warm).
    pub fn rebuild(&mut self, x: &[Vec3]) {
        let mut cell_of = std::mem::take(&mut self.cell_of);
        cell_of.clear();
        cell_of.par_extend(x.par_iter().map(|&p| self.linear(self.coords(p)) as u32));
        self.cell_start.fill(0);
        for &c in &cell_of {
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 1..self.cell_start.len() {
            self.cell_start[c] += self.cell_start[c - 1];
        }
        self.sorted.clear();
        self.sorted.resize(x.len(), 0);
        // Scatter with a moving cursor per cell; `cell_start` is restored after.
        for (i, &c) in cell_of.iter().enumerate() {
            let slot = &mut self.cell_start[c as usize];
            self.sorted[*slot as usize] = i as u32;
            *slot += 1;
        }
        for c in (1..self.cell_start.len()).rev() {
            self.cell_start[c] = self.cell_start[c - 1];
        }
        self.cell_start[0] = 0;
        self.cell_of = cell_of;
        self.sorted_x.clear();
        self.sorted_x
            .extend(self.sorted.iter().map(|&i| x[i as usize]));
    }

    /// Append to `out` every point `j ≠ skip` of the 27 cells around `p`
    /// closer to it than `√h2`, in cell order. Branch-free over the
    /// candidates: each is written, and kept by advancing the length only
    /// when it is close (about one candidate in seven is).
    #[inline]
    fn push_within(&self, p: Vec3, h2: f32, skip: u32, out: &mut Vec<u32>) {
        let c = self.coords(p);
        let k = REACH;
        for z in (c[2] - k).max(0)..=(c[2] + k).min(self.dims[2] - 1) {
            for y in (c[1] - k).max(0)..=(c[1] + k).min(self.dims[1] - 1) {
                let x0 = (c[0] - k).max(0);
                let x1 = (c[0] + k).min(self.dims[0] - 1);
                let a = self.cell_start[self.linear([x0, y, z])] as usize;
                let b = self.cell_start[self.linear([x1, y, z]) + 1] as usize;
                let (ids, xs) = (&self.sorted[a..b], &self.sorted_x[a..b]);
                let base = out.len();
                out.reserve(ids.len());
                let room = &mut out.spare_capacity_mut()[..ids.len()];
                let mut kept = 0;
                for (&j, &x) in ids.iter().zip(xs) {
                    room[kept].write(j);
                    kept += ((x - p).length_squared() < h2 && j != skip) as usize;
                }
                // SAFETY: the first `kept` spare slots were written above.
                unsafe { out.set_len(base + kept) };
            }
        }
    }
}

/// Neighbour lists in compressed rows: the neighbours of query point `i`
/// ([`NeighborLists::of`]) are pairs `offsets[i]..offsets[i + 1]`, in a
/// deterministic order.
#[derive(Clone, Debug, Default)]
pub struct NeighborLists {
    /// Where each row starts in the pairs (`offsets[i]..offsets[i + 1]`):
    /// the index of per-pair arrays such as the gradient cache. Private:
    /// [`NeighborLists::of`] reads the chunks unchecked, trusting that only
    /// [`NeighborLists::build`] wrote these (non-decreasing, each chunk's
    /// rows within its buffer).
    offsets: Vec<u32>,
    /// The rows themselves, one buffer per chunk of [`BUILD_CHUNK`] query
    /// points (reused across builds): chunk `c` holds the pairs from
    /// `offsets[c · BUILD_CHUNK]` on. Kept where the search wrote them
    /// rather than copied into one buffer: the copy was a pass of its own
    /// and, with the buffers kept for the next build, 4 more bytes per pair.
    chunks: Vec<Vec<u32>>,
}

/// Query points per parallel chunk of [`NeighborLists::build`].
const BUILD_CHUNK: usize = 512;

impl NeighborLists {
    /// The neighbours of query point `i`.
    #[inline]
    pub fn of(&self, i: usize) -> &[u32] {
        let (start, end) = (self.offsets[i], self.offsets[i + 1]);
        let c = i / BUILD_CHUNK;
        // SAFETY: `build` made `offsets` (a row of chunk c lies within
        // `chunks[c]`, from `offsets[c · BUILD_CHUNK]` on) and nothing else
        // writes either; `i + 1` was checked above, so `c` is in range.
        unsafe {
            let base = *self.offsets.get_unchecked(c * BUILD_CHUNK);
            self.chunks
                .get_unchecked(c)
                .get_unchecked((start - base) as usize..(end - base) as usize)
        }
    }

    /// The pairs (the range of any per-pair array) that belong to `i`.
    #[inline]
    pub fn range(&self, i: usize) -> std::ops::Range<usize> {
        self.offsets[i] as usize..self.offsets[i + 1] as usize
    }

    /// Total number of pairs.
    pub fn pairs(&self) -> usize {
        self.offsets.last().map_or(0, |&n| n as usize)
    }

    /// For every query point `query[i]`, the points `j` of `grid` (built
    /// over the points) with `|query[i] − x_j| < h`, skipping `j == i` when
    /// `same_set`.
    pub fn build(&mut self, query: &[Vec3], grid: &Grid, h: f32, same_set: bool) {
        let h2 = h * h;
        let n = query.len();
        // One pass over the candidates: each chunk of query points collects
        // its rows into its own buffer and records each row's length; the
        // lengths, summed, are the rows' offsets.
        self.chunks.resize_with(n.div_ceil(BUILD_CHUNK), Vec::new);
        self.offsets.clear();
        self.offsets.resize(n + 1, 0);
        self.offsets[1..]
            .par_chunks_mut(BUILD_CHUNK)
            .zip(self.chunks.par_iter_mut())
            .enumerate()
            .for_each(|(c, (counts, buf))| {
                buf.clear();
                let first = c * BUILD_CHUNK;
                for (k, count) in counts.iter_mut().enumerate() {
                    let i = first + k;
                    let start = buf.len();
                    let skip = if same_set { i as u32 } else { u32::MAX };
                    grid.push_within(query[i], h2, skip, buf);
                    *count = (buf.len() - start) as u32;
                }
            });
        for i in 1..=n {
            self.offsets[i] += self.offsets[i - 1];
        }
    }

    /// A per-pair array (`data.len() == self.pairs()`) cut into the rows of
    /// the query points, as a parallel iterator of `&mut` rows in query
    /// order: for a pass that writes each point's pairs. An empty `data`
    /// gives every point an empty row (a pass that keeps no per-pair data).
    pub fn par_rows_mut<'a, T: Send>(&'a self, data: &'a mut [T]) -> Rows<'a, T> {
        Rows::from(self.rows_mut(data))
    }

    fn rows_mut<'a, T: Send>(&'a self, data: &'a mut [T]) -> RowsMut<'a, T> {
        let queries = self.offsets.len().saturating_sub(1);
        if data.is_empty() {
            return RowsMut {
                offsets: &[],
                empty: queries,
                data,
            };
        }
        assert_eq!(data.len(), self.pairs(), "one value per pair");
        RowsMut {
            offsets: &self.offsets,
            empty: 0,
            data,
        }
    }
}

/// The rows of a per-pair array ([`NeighborLists::par_rows_mut`]). Safe
/// code throughout: a split at a query point splits the array at that
/// point's offset, so the two halves cannot overlap.
pub struct RowsMut<'a, T> {
    /// `offsets[k]..offsets[k + 1]` (less `offsets[0]`) is row `k` of `data`.
    offsets: &'a [u32],
    /// Rows when `data` is empty and `offsets` unused: all of them empty.
    empty: usize,
    data: &'a mut [T],
}

impl<'a, T: Send> RowsMut<'a, T> {
    fn rows(&self) -> usize {
        self.offsets.len().saturating_sub(1).max(self.empty)
    }
}

/// [`RowsMut`] taken in sequence, within one thread's share.
pub struct RowIter<'a, T>(RowsMut<'a, T>);

/// What [`NeighborLists::par_rows_mut`] gives: a parallel iterator with
/// the `rayon` feature, a sequential one without.
#[cfg(feature = "rayon")]
pub type Rows<'a, T> = RowsMut<'a, T>;
/// What [`NeighborLists::par_rows_mut`] gives: a parallel iterator with
/// the `rayon` feature, a sequential one without.
#[cfg(not(feature = "rayon"))]
pub type Rows<'a, T> = RowIter<'a, T>;

impl<'a, T> From<RowsMut<'a, T>> for RowIter<'a, T> {
    fn from(rows: RowsMut<'a, T>) -> Self {
        RowIter(rows)
    }
}

impl<'a, T: Send> Iterator for RowIter<'a, T> {
    type Item = &'a mut [T];

    fn next(&mut self) -> Option<&'a mut [T]> {
        let s = &mut self.0;
        if s.empty > 0 {
            s.empty -= 1;
            return Some(&mut []);
        }
        let [start, end, ..] = *s.offsets else {
            return None;
        };
        let (row, rest) = std::mem::take(&mut s.data).split_at_mut((end - start) as usize);
        s.data = rest;
        s.offsets = &s.offsets[1..];
        Some(row)
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        (self.0.rows(), Some(self.0.rows()))
    }
}

impl<'a, T: Send> ExactSizeIterator for RowIter<'a, T> {}

impl<'a, T: Send> DoubleEndedIterator for RowIter<'a, T> {
    fn next_back(&mut self) -> Option<&'a mut [T]> {
        let s = &mut self.0;
        if s.empty > 0 {
            s.empty -= 1;
            return Some(&mut []);
        }
        let n = s.offsets.len();
        if n < 2 {
            return None;
        }
        let len = (s.offsets[n - 1] - s.offsets[n - 2]) as usize;
        let data = std::mem::take(&mut s.data);
        let (rest, row) = data.split_at_mut(data.len() - len);
        s.data = rest;
        s.offsets = &s.offsets[..n - 1];
        Some(row)
    }
}

#[cfg(feature = "rayon")]
impl<'a, T: Send> rayon::iter::plumbing::Producer for RowsMut<'a, T> {
    type Item = &'a mut [T];
    type IntoIter = RowIter<'a, T>;

    fn into_iter(self) -> RowIter<'a, T> {
        RowIter(self)
    }

    fn split_at(self, k: usize) -> (Self, Self) {
        if self.offsets.is_empty() {
            let left = RowsMut {
                offsets: &[],
                empty: k,
                data: &mut [],
            };
            let right = RowsMut {
                offsets: &[],
                empty: self.empty - k,
                data: self.data,
            };
            return (left, right);
        }
        let cut = (self.offsets[k] - self.offsets[0]) as usize;
        let (a, b) = self.data.split_at_mut(cut);
        (
            RowsMut {
                offsets: &self.offsets[..=k],
                empty: 0,
                data: a,
            },
            RowsMut {
                offsets: &self.offsets[k..],
                empty: 0,
                data: b,
            },
        )
    }
}

#[cfg(feature = "rayon")]
impl<'a, T: Send> ParallelIterator for RowsMut<'a, T> {
    type Item = &'a mut [T];

    fn drive_unindexed<C>(self, consumer: C) -> C::Result
    where
        C: rayon::iter::plumbing::UnindexedConsumer<Self::Item>,
    {
        rayon::iter::plumbing::bridge(self, consumer)
    }

    fn opt_len(&self) -> Option<usize> {
        Some(self.rows())
    }
}

#[cfg(feature = "rayon")]
impl<'a, T: Send> IndexedParallelIterator for RowsMut<'a, T> {
    fn len(&self) -> usize {
        self.rows()
    }

    fn drive<C: rayon::iter::plumbing::Consumer<Self::Item>>(self, consumer: C) -> C::Result {
        rayon::iter::plumbing::bridge(self, consumer)
    }

    fn with_producer<CB: rayon::iter::plumbing::ProducerCallback<Self::Item>>(
        self,
        callback: CB,
    ) -> CB::Output {
        callback.callback(self)
    }
}

/// Interleave the low 21 bits of three coordinates into a Morton code.
fn morton(c: [i32; 3]) -> u64 {
    fn spread(v: u32) -> u64 {
        let mut x = (v as u64) & 0x1f_ffff;
        x = (x | x << 32) & 0x1f00000000ffff;
        x = (x | x << 16) & 0x1f0000ff0000ff;
        x = (x | x << 8) & 0x100f00f00f00f00f;
        x = (x | x << 4) & 0x10c30c30c30c30c3;
        x = (x | x << 2) & 0x1249249249249249;
        x
    }
    spread(c[0] as u32) | spread(c[1] as u32) << 1 | spread(c[2] as u32) << 2
}

/// The order of the points `x` along the Morton curve of their grid cells
/// (ties by index: deterministic). `keys` is scratch.
pub fn morton_order(x: &[Vec3], grid: &Grid, keys: &mut Vec<(u64, u32)>, order: &mut Vec<u32>) {
    keys.clear();
    keys.par_extend(
        x.par_iter()
            .enumerate()
            .map(|(i, &p)| (morton(grid.coords(p)), i as u32)),
    );
    keys.par_sort_unstable();
    order.clear();
    order.extend(keys.iter().map(|&(_, i)| i));
}

/// The step's two neighbour lists: liquid and solid particles around each
/// particle, and the boundary particles around it.
#[derive(Clone, Copy, Debug)]
pub struct Neighbours<'a> {
    pub fluid: &'a NeighborLists,
    pub boundary: &'a NeighborLists,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute(query: &[Vec3], points: &[Vec3], h: f32, same: bool) -> Vec<Vec<u32>> {
        query
            .iter()
            .enumerate()
            .map(|(i, &p)| {
                let mut v: Vec<u32> = (0..points.len() as u32)
                    .filter(|&j| {
                        !(same && j as usize == i)
                            && (points[j as usize] - p).length_squared() < h * h
                    })
                    .collect();
                v.sort();
                v
            })
            .collect()
    }

    fn check(query: &[Vec3], points: &[Vec3], h: f32, same: bool) {
        let mut grid = Grid::new(Vec3::splat(-1.0), Vec3::splat(1.0), h);
        grid.rebuild(points);
        let mut lists = NeighborLists::default();
        lists.build(query, &grid, h, same);
        let expected = brute(query, points, h, same);
        // Rows live in the chunks' buffers; the per-pair ranges must match.
        let total: usize = expected.iter().map(Vec::len).sum();
        assert_eq!(lists.pairs(), total);
        // A per-pair array cut into rows: row i is the pairs `range(i)`.
        let mut owner = vec![u32::MAX; lists.pairs()];
        lists
            .par_rows_mut(&mut owner)
            .enumerate()
            .with_max_len(7)
            .for_each(|(i, row)| row.fill(i as u32));
        for (i, e) in expected.iter().enumerate() {
            assert!(owner[lists.range(i)].iter().all(|&o| o == i as u32));
            assert_eq!(lists.range(i).len(), lists.of(i).len(), "query {i}");
            let mut got = lists.of(i).to_vec();
            got.sort();
            assert_eq!(&got, e, "query {i}");
        }
    }

    /// A deterministic pseudo-random point cloud in [-0.9, 0.9]³.
    fn cloud(n: usize, seed: u64) -> Vec<Vec3> {
        let mut s = seed;
        let mut next = move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 40) as f32 / (1u64 << 24) as f32) * 1.8 - 0.9
        };
        (0..n).map(|_| Vec3::new(next(), next(), next())).collect()
    }

    #[test]
    fn grid_search_equals_brute_force() {
        let pts = cloud(3000, 7);
        check(&pts, &pts, 0.1, true);
        let other = cloud(500, 11);
        check(&other, &pts, 0.1, false);
        // Points clustered in one cell and outside the grid's bounds.
        let mut odd = cloud(200, 3);
        odd.extend([
            Vec3::splat(5.0),
            Vec3::splat(-5.0),
            Vec3::new(0.95, 0.99, -0.99),
        ]);
        check(&odd, &odd, 0.25, true);
    }

    #[test]
    fn pairs_just_inside_and_just_outside_the_support() {
        let h = 0.1_f32;
        for dir in [
            Vec3::X,
            Vec3::Y,
            Vec3::Z,
            Vec3::ONE.normalize(),
            Vec3::new(-1.0, 0.5, 0.2).normalize(),
        ] {
            let a = Vec3::new(0.013, -0.021, 0.047);
            let pts = vec![
                a,
                a + dir * (0.9999 * h),
                a - dir * (1.0001 * h),
                a + dir * (0.5 * h),
            ];
            let mut grid = Grid::new(Vec3::splat(-1.0), Vec3::splat(1.0), h);
            grid.rebuild(&pts);
            let mut lists = NeighborLists::default();
            lists.build(&pts, &grid, h, true);
            let mut n0 = lists.of(0).to_vec();
            n0.sort();
            assert_eq!(n0, vec![1, 3], "direction {dir}");
            check(&pts, &pts, h, true);
        }
    }

    #[test]
    fn morton_order_is_a_permutation_that_groups_cells() {
        let pts = cloud(1000, 5);
        let grid = Grid::new(Vec3::splat(-1.0), Vec3::splat(1.0), 0.2);
        let (mut keys, mut order) = (Vec::new(), Vec::new());
        morton_order(&pts, &grid, &mut keys, &mut order);
        let mut seen = order.clone();
        seen.sort();
        assert_eq!(seen, (0..1000).collect::<Vec<u32>>());
        for w in keys.windows(2) {
            assert!(w[0] < w[1]);
        }
        assert_eq!(morton([1, 0, 0]), 1);
        assert_eq!(morton([0, 1, 0]), 2);
        assert_eq!(morton([0, 0, 1]), 4);
        assert_eq!(morton([3, 3, 3]), 63);
    }
}
