//! Data parallelism. With the `rayon` feature (the default) this is
//! rayon's prelude and every stage runs on its thread pool. Without it, the
//! same calls (`par_iter`, `par_iter_mut`, `into_par_iter`,
//! `par_chunks_mut`, `par_extend`, `par_sort_unstable`, `with_min_len`, `with_max_len`,
//! `collect_into_vec`)
//! are the standard library's iterators, run in order on the calling
//! thread. The results are the same bit for bit: no stage's result depends
//! on how its work is split (sums go through `reduce`, which fixes their
//! order).

#[cfg(feature = "rayon")]
pub use rayon::prelude::*;

#[cfg(not(feature = "rayon"))]
pub use serial::*;

#[cfg(not(feature = "rayon"))]
mod serial {
    /// `par_iter` of a slice, in order.
    pub trait ParallelSlice<T> {
        fn par_iter(&self) -> std::slice::Iter<'_, T>;
    }

    impl<T> ParallelSlice<T> for [T] {
        fn par_iter(&self) -> std::slice::Iter<'_, T> {
            self.iter()
        }
    }

    /// `par_iter_mut`, `par_chunks_mut` and `par_sort_unstable` of a
    /// slice, in order.
    pub trait ParallelSliceMut<T> {
        fn par_iter_mut(&mut self) -> std::slice::IterMut<'_, T>;
        fn par_chunks_mut(&mut self, size: usize) -> std::slice::ChunksMut<'_, T>;
        fn par_sort_unstable(&mut self)
        where
            T: Ord;
    }

    impl<T> ParallelSliceMut<T> for [T] {
        fn par_iter_mut(&mut self) -> std::slice::IterMut<'_, T> {
            self.iter_mut()
        }
        fn par_chunks_mut(&mut self, size: usize) -> std::slice::ChunksMut<'_, T> {
            self.chunks_mut(size)
        }
        fn par_sort_unstable(&mut self)
        where
            T: Ord,
        {
            self.sort_unstable()
        }
    }

    /// `into_par_iter` of a range of indices.
    pub trait IntoParallelIterator {
        type Iter: Iterator;
        fn into_par_iter(self) -> Self::Iter;
    }

    impl IntoParallelIterator for std::ops::Range<usize> {
        type Iter = Self;
        fn into_par_iter(self) -> Self {
            self
        }
    }

    /// rayon's splitting hints, which mean nothing on one thread.
    pub trait ParallelIterator: Iterator + Sized {
        fn with_min_len(self, _len: usize) -> Self {
            self
        }
        #[cfg_attr(not(test), allow(dead_code))]
        fn with_max_len(self, _len: usize) -> Self {
            self
        }
    }

    impl<I: Iterator> ParallelIterator for I {}

    /// `collect_into_vec`: the items, in order, into `out`.
    pub trait IndexedParallelIterator: Iterator + Sized {
        fn collect_into_vec(self, out: &mut Vec<Self::Item>) {
            out.clear();
            out.extend(self);
        }
    }

    impl<I: Iterator> IndexedParallelIterator for I {}

    /// `par_extend` of a vector: `extend`.
    pub trait ParallelExtend<T> {
        fn par_extend<I: IntoIterator<Item = T>>(&mut self, items: I);
    }

    impl<T> ParallelExtend<T> for Vec<T> {
        fn par_extend<I: IntoIterator<Item = T>>(&mut self, items: I) {
            self.extend(items)
        }
    }
}
