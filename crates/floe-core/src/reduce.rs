//! Deterministic parallel reductions.
//!
//! Floating-point addition is not associative, and rayon's reduction tree
//! depends on how work was split, hence on the thread count. These helpers sum
//! fixed-size chunks in parallel and the chunk sums in order, so the result is
//! bit-identical for any number of threads (docs/design.md §3).

use crate::par::*;

/// Chunk length of every reduction.
const CHUNK: usize = 2048;

/// `Σ f(i)` for `i` in `0..n`, in f64, with a fixed summation order.
/// `partials` is scratch reused across calls.
pub fn sum(n: usize, partials: &mut Vec<f64>, f: impl Fn(usize) -> f64 + Sync) -> f64 {
    let chunks = n.div_ceil(CHUNK);
    partials.resize(chunks, 0.0);
    partials.par_iter_mut().enumerate().for_each(|(c, out)| {
        let end = ((c + 1) * CHUNK).min(n);
        *out = (c * CHUNK..end).map(&f).sum();
    });
    partials.iter().sum()
}

/// `max f(i)` for `i` in `0..n` (order-independent; 0 when `n == 0`).
pub fn max(n: usize, f: impl Fn(usize) -> f32 + Sync + Send) -> f32 {
    #[cfg(feature = "rayon")]
    return (0..n).into_par_iter().map(f).reduce(|| 0.0, f32::max);
    #[cfg(not(feature = "rayon"))]
    (0..n).map(f).fold(0.0, f32::max)
}

#[cfg(test)]
mod tests {
    #[test]
    #[cfg(feature = "rayon")]
    fn sum_is_the_same_for_any_pool() {
        let f = |i: usize| ((i as f64) * 0.37).sin() * 1e-3 + 1.0 / (i as f64 + 1.0);
        let mut p = Vec::new();
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let three = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        let a = one.install(|| super::sum(100_000, &mut p, f));
        let b = three.install(|| super::sum(100_000, &mut p, f));
        assert_eq!(a.to_bits(), b.to_bits());
        let direct: f64 = (0..100_000).map(f).sum();
        assert!((a - direct).abs() < 1e-9 * direct.abs());
    }
}
