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
    combine(&partials)
}

/// Runs `f(i, &mut out[i])` for every element of `out` in parallel; `f` updates the element and
/// returns a value. Returns the sum and maximum (0 for an empty slice) of those values,
/// deterministic: the solvers' convergence statistics gathered in the same pass as their update.
pub fn update_sum_max<T, F>(out: &mut [T], f: F) -> (f64, f64)
where
    T: Send,
    F: Fn(usize, &mut T) -> f64 + Sync,
{
    let partials: Vec<(f64, f64)> = out
        .par_chunks_mut(CHUNK)
        .enumerate()
        .map(|(c, chunk)| {
            let (mut s, mut m) = (0.0f64, 0.0f64);
            for (o, x) in chunk.iter_mut().enumerate() {
                let v = f(c * CHUNK + o, x);
                s += v;
                m = m.max(v);
            }
            (s, m)
        })
        .collect();
    combine(&partials)
}

/// The chunk partials (sum, max) added and maximised in index order.
fn combine(partials: &[(f64, f64)]) -> (f64, f64) {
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
