//! Deterministic parallel reductions.
//!
//! Any sum that steers the run or is written to disk (solver convergence error, energies, density
//! statistics) is computed in fixed-size chunks, each summed sequentially in `f64`, and the chunk
//! partials are then added in index order. The result is bit-identical for any thread count and
//! for a resumed run, unlike a work-stealing `sum()` whose association order varies.

use rayon::prelude::*;

/// Elements per chunk of a deterministic reduction.
pub const CHUNK: usize = 1024;

/// Sum of `f(i)` for `i in 0..n`, evaluated in parallel, deterministic.
pub fn sum<F>(n: usize, f: F) -> f64
where
    F: Fn(usize) -> f64 + Sync,
{
    let partials: Vec<f64> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut s = 0.0;
            for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                s += f(i);
            }
            s
        })
        .collect();
    partials.iter().sum()
}

/// Sum and maximum of `f(i)` for `i in 0..n` in one pass, deterministic. The maximum of an
/// empty range is 0.
pub fn sum_max<F>(n: usize, f: F) -> (f64, f64)
where
    F: Fn(usize) -> f64 + Sync,
{
    let partials: Vec<(f64, f64)> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let (mut s, mut m) = (0.0, 0.0f64);
            for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                let v = f(i);
                s += v;
                m = m.max(v);
            }
            (s, m)
        })
        .collect();
    partials
        .iter()
        .fold((0.0, 0.0), |(s, m), &(ps, pm)| (s + ps, m.max(pm)))
}

/// Maximum of `f(i)` over `0..n` (0 for an empty range). Max is exact in any order.
pub fn max<F>(n: usize, f: F) -> f64
where
    F: Fn(usize) -> f64 + Sync,
{
    (0..n).into_par_iter().map(&f).reduce(|| 0.0, f64::max)
}
