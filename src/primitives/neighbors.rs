//! Neighbour search after Ihmsen et al. 2011 ("A parallel SPH implementation on multi-core CPUs"):
//! a uniform cell grid with cell size = kernel support radius, stored **compactly** (only occupied
//! cells, found through a dense index over their bounding box, or a hash map where that box would
//! be mostly empty), particles sorted in z-order (Morton order of their cell) so
//! that a cell's particles are contiguous in memory, and neighbour lists in compressed sparse row
//! (CSR) form built once per time step and reused by every solver pass.
//!
//! Memory and time follow the particles: an empty domain costs nothing. Every list is produced in a
//! fixed order (cells in z-order, the 27 neighbour cells in a fixed order, particles in array
//! order), so the lists, and every sum over them, are identical at any thread count.

use crate::primitives::kernel::CubicSpline;
use crate::{Real, Vec3};
use glam::IVec3;
use rayon::prelude::*;
use rustc_hash::FxHashMap;

/// Offset added to cell coordinates before Morton interleaving (21 bits per axis).
const COORD_BIAS: i32 = 1 << 20;
const COORD_MAX: i32 = (1 << 21) - 1;

/// Integer cell coordinates of point `x` for cell size `cell` (m).
#[inline]
pub fn cell_of(x: Vec3, inv_cell: Real) -> IVec3 {
    IVec3::new(
        (x.x * inv_cell).floor() as i32,
        (x.y * inv_cell).floor() as i32,
        (x.z * inv_cell).floor() as i32,
    )
}

/// Spreads the low 21 bits of `v` so that two zero bits separate each bit.
#[inline]
fn spread(v: u64) -> u64 {
    let mut x = v & 0x1f_ffff;
    x = (x | (x << 32)) & 0x1f_0000_0000_ffff;
    x = (x | (x << 16)) & 0x1f_0000_ff00_00ff;
    x = (x | (x << 8)) & 0x100f_00f0_0f00_f00f;
    x = (x | (x << 4)) & 0x10c3_0c30_c30c_30c3;
    x = (x | (x << 2)) & 0x1249_2492_4924_9249;
    x
}

/// Morton (z-order) key of a cell. Coordinates are clamped to +-2^20 cells, far beyond any scene
/// domain (particles outside the declared domain are removed before they get there).
#[inline]
pub fn morton(c: IVec3) -> u64 {
    let k = clamped(c).as_u64vec3();
    spread(k.x) | (spread(k.y) << 1) | (spread(k.z) << 2)
}

/// The permutation that sorts `points` in z-order of their cells (ties kept in index order, so the
/// permutation is unique and an already sorted array maps to the identity).
pub fn z_order(points: &[Vec3], cell: Real) -> Vec<u32> {
    z_order_keyed(points, cell).0
}

/// [`z_order`] and the sorted Morton keys with it (`keys[k]` is the key of `points[perm[k]]`),
/// for [`Grid::from_sorted_keys`]. The sort is rayon's stable merge sort, which finds the runs
/// that are already in order: a simulation re-sorts every step an array it sorted the step
/// before, in which few particles changed cell. With the keys, it takes 0.20-0.21 s over 400
/// steps of the reference dam break, where the pattern-defeating quicksort took 0.22-0.27 s.
/// Stable by key on (key, index) pairs in index order is the same permutation as an unstable
/// sort of the pairs.
pub fn z_order_keyed(points: &[Vec3], cell: Real) -> (Vec<u32>, Vec<u64>) {
    let inv = 1.0 / cell;
    let mut keyed: Vec<(u64, u32)> = points
        .par_iter()
        .enumerate()
        .map(|(i, &x)| (morton(cell_of(x, inv)), i as u32))
        .collect();
    keyed.par_sort_by_key(|&(key, _)| key);
    keyed.into_par_iter().map(|(key, i)| (i, key)).unzip()
}

/// The key of a cell in the grid's lookup table: the three coordinates side by side, 21 bits
/// each, clamped as in [`morton`] (so that two cells share a key exactly when they share a
/// Morton key). Cheaper than the Morton key, which the lookups of [`Grid::around`] need 27
/// times per cell.
#[inline(always)]
fn lookup_key(c: IVec3) -> u64 {
    let k = clamped(c).as_u64vec3();
    k.x | (k.y << 21) | (k.z << 42)
}

/// The cell coordinates as [`lookup_key`] and [`morton`] see them: biased and clamped to 21 bits
/// per axis.
#[inline(always)]
fn clamped(c: IVec3) -> IVec3 {
    (c + IVec3::splat(COORD_BIAS)).clamp(IVec3::ZERO, IVec3::splat(COORD_MAX))
}

/// The dense cell index is used while its bounding box holds at most this many slots per
/// occupied cell (plus [`DENSE_MIN_SLOTS`]): 4 bytes per slot, so at most 32 bytes per occupied
/// cell, about 4 bytes per particle at the default support. A splash spread thin over a large
/// domain falls back to the hash map, whose memory follows the occupied cells alone.
const DENSE_SLOTS_PER_CELL: u64 = 8;
/// Slots the dense index may always use, whatever the number of occupied cells (16 KiB).
const DENSE_MIN_SLOTS: u64 = 4096;

/// How a grid finds the occupied cell at given coordinates. The dense form is an array lookup;
/// through the hash map, the 27 lookups per cell of `Grid::around` were 3.4 % of a step (perf,
/// reference dam break). Both give the same cell for the same coordinates.
#[derive(Clone, Debug)]
enum CellIndex {
    /// Cell numbers over the box `lo..lo + dims` of clamped coordinates ([`clamped`]), x
    /// fastest; `u32::MAX` where no cell is occupied.
    Dense {
        lo: IVec3,
        dims: IVec3,
        slots: Vec<u32>,
    },
    /// Cell numbers by [`lookup_key`].
    Hashed(FxHashMap<u64, u32>),
}

impl Default for CellIndex {
    fn default() -> Self {
        Self::Hashed(FxHashMap::default())
    }
}

impl CellIndex {
    /// The index of `cells`, dense when their bounding box is small enough.
    fn new(cells: &[Cell]) -> Self {
        let Some(first) = cells.first() else {
            return Self::default();
        };
        let (mut lo, mut hi) = (clamped(first.coord), clamped(first.coord));
        for c in cells {
            let k = clamped(c.coord);
            lo = lo.min(k);
            hi = hi.max(k);
        }
        let dims = hi - lo + IVec3::ONE;
        let volume = dims.x as u64 * dims.y as u64 * dims.z as u64;
        if volume <= DENSE_SLOTS_PER_CELL * cells.len() as u64 + DENSE_MIN_SLOTS {
            let mut slots = vec![u32::MAX; volume as usize];
            for (n, c) in cells.iter().enumerate() {
                slots[Self::slot(clamped(c.coord) - lo, dims)] = n as u32;
            }
            Self::Dense { lo, dims, slots }
        } else {
            Self::Hashed(
                cells
                    .iter()
                    .enumerate()
                    .map(|(n, c)| (lookup_key(c.coord), n as u32))
                    .collect(),
            )
        }
    }

    /// The slot of box offset `k` (inside the box) in a dense index of `dims`.
    #[inline(always)]
    fn slot(k: IVec3, dims: IVec3) -> usize {
        ((k.z as usize * dims.y as usize) + k.y as usize) * dims.x as usize + k.x as usize
    }

    /// The dense slots, the box offset of cell `c` and the box's dimensions, when the whole
    /// 3 x 3 x 3 block of cells around `c` lies inside the dense box and away from the clamp
    /// ([`clamped`]), so that the block's cells are the slots at offsets -1..=1 from it on each
    /// axis.
    #[inline(always)]
    fn dense_block(&self, c: IVec3) -> Option<(&[u32], IVec3, IVec3)> {
        let Self::Dense { lo, dims, slots } = self else {
            return None;
        };
        let b = c + IVec3::splat(COORD_BIAS);
        let k = b - *lo;
        let inside = b.cmpge(IVec3::ONE).all()
            && b.cmplt(IVec3::splat(COORD_MAX)).all()
            && k.cmpge(IVec3::ONE).all()
            && (k + IVec3::ONE).cmplt(*dims).all();
        inside.then_some((slots.as_slice(), k, *dims))
    }

    /// The number of the occupied cell at coordinates `c`, if any.
    #[inline(always)]
    fn find(&self, c: IVec3) -> Option<u32> {
        match self {
            Self::Dense { lo, dims, slots } => {
                let k = clamped(c) - *lo;
                if k.cmplt(IVec3::ZERO).any() || k.cmpge(*dims).any() {
                    return None;
                }
                let n = slots[Self::slot(k, *dims)];
                (n != u32::MAX).then_some(n)
            }
            Self::Hashed(map) => map.get(&lookup_key(c)).copied(),
        }
    }
}

/// Applies a permutation: `out[k] = v[perm[k]]`.
pub fn permute<T: Copy + Send + Sync>(v: &[T], perm: &[u32]) -> Vec<T> {
    perm.par_iter().map(|&p| v[p as usize]).collect()
}

/// One occupied cell: its coordinates and the range of (sorted) particles inside it.
#[derive(Clone, Copy, Debug)]
struct Cell {
    coord: IVec3,
    start: u32,
    end: u32,
}

/// Compact cell grid over a point set that is already in z-order (see [`z_order`]).
#[derive(Clone, Debug, Default)]
pub struct Grid {
    inv_cell: Real,
    cells: Vec<Cell>,
    lookup: CellIndex,
}

impl Grid {
    /// Builds the grid; `points` must be sorted by [`z_order`] with the same `cell` size (m).
    pub fn build(points: &[Vec3], cell: Real) -> Self {
        let inv_cell = 1.0 / cell;
        let keys: Vec<u64> = points
            .iter()
            .map(|&x| morton(cell_of(x, inv_cell)))
            .collect();
        Self::from_sorted_keys(points, &keys, cell)
    }

    /// [`Grid::build`] from the Morton keys of the points as [`z_order_keyed`] returns them
    /// (`keys[i]` the key of `points[i]`, ascending), which spares computing them twice.
    pub fn from_sorted_keys(points: &[Vec3], keys: &[u64], cell: Real) -> Self {
        assert_eq!(points.len(), keys.len(), "one key per point");
        let inv_cell = 1.0 / cell;
        let mut cells: Vec<Cell> = Vec::new();
        let mut last_key = u64::MAX;
        for (i, &key) in keys.iter().enumerate() {
            if key != last_key {
                debug_assert!(
                    last_key == u64::MAX || key > last_key,
                    "points are not in z-order"
                );
                let c = cell_of(points[i], inv_cell);
                debug_assert_eq!(morton(c), key, "the key is not the point's");
                cells.push(Cell {
                    coord: c,
                    start: i as u32,
                    end: i as u32 + 1,
                });
                last_key = key;
            } else {
                cells.last_mut().expect("a cell was pushed").end = i as u32 + 1;
            }
        }
        let lookup = CellIndex::new(&cells);
        Self {
            inv_cell,
            cells,
            lookup,
        }
    }

    /// Calls `f(j, x - targets[j], |x - targets[j]|^2)` for every point `targets[j]` (the sorted
    /// set this grid was built on) closer than `sqrt(radius2)` to `x`, in index order within each
    /// cell; `radius2` must not exceed the squared cell size.
    #[inline]
    pub fn visit(
        &self,
        targets: &[Vec3],
        x: Vec3,
        radius2: Real,
        mut f: impl FnMut(usize, Vec3, Real),
    ) {
        let mut ranges = [(0u32, 0u32); 27];
        let n = self.around(cell_of(x, self.inv_cell), &mut ranges);
        for &(s, e) in &ranges[..n] {
            let s = s as usize;
            for (j, &t) in (s..).zip(&targets[s..e as usize]) {
                let d = x - t;
                let r2 = d.length_squared();
                if r2 < radius2 {
                    f(j, d, r2);
                }
            }
        }
    }

    /// The occupied cells: (cell coordinate, first particle, one past the last), in z-order.
    pub fn occupied(&self) -> impl Iterator<Item = (IVec3, usize, usize)> + '_ {
        self.cells
            .iter()
            .map(|c| (c.coord, c.start as usize, c.end as usize))
    }

    /// Whether the grid finds its cells through the dense index over their bounding box (false:
    /// through the hash map, for a point set spread thin).
    pub fn dense(&self) -> bool {
        matches!(self.lookup, CellIndex::Dense { .. })
    }

    /// The coordinate of the cell that holds `x` (the same as the grid's own).
    pub fn cell(&self, x: Vec3) -> IVec3 {
        cell_of(x, self.inv_cell)
    }

    /// Calls `f(start, end)` for the particle range of every occupied cell that intersects the
    /// axis-aligned box `lo..hi` (m), in z-order of the cells.
    pub fn visit_box(&self, lo: Vec3, hi: Vec3, mut f: impl FnMut(usize, usize)) {
        let (a, b) = (cell_of(lo, self.inv_cell), cell_of(hi, self.inv_cell));
        let mut found: Vec<(u32, u32)> = Vec::new();
        for z in a.z..=b.z {
            for y in a.y..=b.y {
                for x in a.x..=b.x {
                    if let Some(ci) = self.lookup.find(IVec3::new(x, y, z)) {
                        let c = self.cells[ci as usize];
                        found.push((c.start, c.end));
                    }
                }
            }
        }
        found.sort_unstable();
        for (s, e) in found {
            f(s as usize, e as usize);
        }
    }

    /// Particle ranges of the (up to 27) occupied cells around cell coordinate `c`, in a fixed
    /// order, each once. Returns how many were written into `out`.
    #[inline]
    pub fn around(&self, c: IVec3, out: &mut [(u32, u32); 27]) -> usize {
        let mut n = 0;
        let mut add = |ci: u32| {
            let cell = self.cells[ci as usize];
            out[n] = (cell.start, cell.end);
            n += 1;
        };
        if let Some((slots, k, dims)) = self.lookup.dense_block(c) {
            // Nine rows of three adjacent slots, without the clamp and the box test of each of
            // the 27 lookups (they were about 3 % of a step, perf, reference dam break): the
            // same cells in the same order as the lookups below.
            for dz in -1..=1 {
                for dy in -1..=1 {
                    let row = CellIndex::slot(k + IVec3::new(-1, dy, dz), dims);
                    for &ci in &slots[row..row + 3] {
                        if ci != u32::MAX {
                            add(ci);
                        }
                    }
                }
            }
        } else {
            for dz in -1..=1 {
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        if let Some(ci) = self.lookup.find(c + IVec3::new(dx, dy, dz)) {
                            add(ci);
                        }
                    }
                }
            }
        }
        // Ranges sorted by start so that neighbours appear in increasing index order, and each
        // cell once: at the clamp of the coordinates (2^20 cells from the origin) two offsets
        // reach the same cell. By insertion: the offsets run z, y, x from the most significant
        // of Morton's interleaved bits, so the ranges arrive nearly in order, and the library
        // sort's setup for 27 elements was 1.6 % of a step (perf, reference dam break).
        for k in 1..n {
            let range = out[k];
            let mut m = k;
            while m > 0 && out[m - 1] > range {
                out[m] = out[m - 1];
                m -= 1;
            }
            out[m] = range;
        }
        let mut unique = 0;
        for k in 0..n {
            if unique == 0 || out[k] != out[unique - 1] {
                out[unique] = out[k];
                unique += 1;
            }
        }
        unique
    }
}

/// A kernel gradient as the lists store it: three packed components, 12 bytes in single
/// precision instead of the 16 of the SIMD vector the passes compute with. Every solver pass
/// streams the gradients of all pairs, so this is a fifth fewer bytes per pair and per pass, at
/// the same values ([`NeighborList::gradient`] widens them back exactly).
#[cfg(not(feature = "f64"))]
pub type PackedVec3 = glam::Vec3;
/// A kernel gradient as the lists store it (in double precision the vector is already packed).
#[cfg(feature = "f64")]
pub type PackedVec3 = glam::DVec3;

/// Neighbour lists in CSR form, with the kernel gradient of every pair evaluated once per step.
#[derive(Clone, Debug, Default)]
pub struct NeighborList {
    /// `offsets[i]..offsets[i + 1]` indexes the neighbours of query particle `i`.
    pub offsets: Vec<u32>,
    /// Neighbour indices (into the target set).
    pub index: Vec<u32>,
    /// grad_i W(x_i - x_j) per pair (1/m^4), packed; read it with [`NeighborList::gradient`].
    pub grad: Vec<PackedVec3>,
    /// W(|x_i - x_j|) per pair (1/m^3), the value `CubicSpline::w` gives, when the build was
    /// asked for it (the passes that smooth with W: micropolar spin, XSPH); empty otherwise, so
    /// its 4 bytes per pair (8 in double precision) are spent only where a scene uses them.
    pub w: Vec<Real>,
}

impl NeighborList {
    /// Range of pair slots of query particle `i`.
    #[inline(always)]
    pub fn range(&self, i: usize) -> std::ops::Range<usize> {
        self.offsets[i] as usize..self.offsets[i + 1] as usize
    }

    /// grad_i W(x_i - x_j) of pair slot `k` (1/m^4).
    #[inline(always)]
    pub fn gradient(&self, k: usize) -> Vec3 {
        Vec3::from(self.grad[k])
    }

    /// Neighbour indices of query particle `i`.
    #[inline(always)]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.index[self.range(i)]
    }

    /// The pairs of query particle `i`: (neighbour index j, grad_i W(x_i - x_j) in 1/m^4), in
    /// list order. The passes iterate over these two slices, cut once per particle: indexing
    /// both per pair through [`NeighborList::range`] made every pair reload the lists' pointers
    /// and lengths and test two bounds, a fifth of the instructions of the viscosity pass (perf).
    #[inline(always)]
    pub fn pairs_of(&self, i: usize) -> impl Iterator<Item = (usize, Vec3)> + '_ {
        let r = self.range(i);
        self.index[r.clone()]
            .iter()
            .zip(&self.grad[r])
            .map(|(&j, &g)| (j as usize, Vec3::from(g)))
    }

    /// Total number of pairs.
    pub fn pairs(&self) -> usize {
        self.index.len()
    }

    /// Number of query particles.
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// True when there are no query particles.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The target points of the (up to 27) cells around one query cell, gathered into one contiguous
/// structure-of-arrays buffer so that the distance filter of every query point in the cell is one
/// loop the compiler vectorises. Written by hand: the filter is the neighbour search's inner
/// loop, and with the points scanned in place, range by range, with a branch per candidate, it
/// was most of the search's cost (about one candidate in six is a neighbour, too irregular for the
/// branch predictor).
#[derive(Default)]
struct Candidates {
    /// Whether [`Candidates::within`] runs its AVX2 form (detected once per build; never in
    /// double precision, and read only on x86_64).
    #[cfg_attr(
        not(all(target_arch = "x86_64", not(feature = "f64"))),
        allow(dead_code)
    )]
    avx2: bool,
    /// How many candidates the buffers below hold: their first `len` elements. The buffers only
    /// grow, so that a gather writes each candidate once; a zero fill of the new length first
    /// (`Vec::resize` after `clear`) doubled the writes.
    len: usize,
    x: Vec<Real>,
    y: Vec<Real>,
    z: Vec<Real>,
    index: Vec<u32>,
    r2: Vec<Real>,
    /// The output of [`Candidates::within_portable`], one slot longer than the largest gather so
    /// far (empty until a gather finds a candidate).
    hits: Vec<u32>,
}

impl Candidates {
    /// Fills the buffer with the points of `ranges`, in order. Ranges that continue one another
    /// (one ends where the next starts: cells next to each other in z-order) are copied as one,
    /// in one loop over the four buffers' slices; the buffers grow only when a gather needs more
    /// than any before it. With four `Vec::extend` calls per cell range instead, the gather was
    /// 6 % of a step (perf, reference dam break, 1 thread), as much as the distance filter that
    /// reads it.
    fn gather(&mut self, targets: &[Vec3], ranges: &[(u32, u32)]) {
        let m: usize = ranges.iter().map(|&(s, e)| (e - s) as usize).sum();
        if self.index.len() < m {
            for buf in [&mut self.x, &mut self.y, &mut self.z, &mut self.r2] {
                buf.resize(m, 0.0);
            }
            self.index.resize(m, 0);
            self.hits.resize(m + 1, 0);
        }
        self.len = m;
        let (xs, ys, zs, index) = (
            &mut self.x[..m],
            &mut self.y[..m],
            &mut self.z[..m],
            &mut self.index[..m],
        );
        let mut k = 0;
        let mut rest = ranges;
        while let Some((&(s, mut e), tail)) = rest.split_first() {
            rest = tail;
            while let Some((&(s2, e2), tail)) = rest.split_first() {
                if s2 != e {
                    break;
                }
                e = e2;
                rest = tail;
            }
            let n = (e - s) as usize;
            let points = &targets[s as usize..e as usize];
            for ((((t, x), y), z), (slot, j)) in points
                .iter()
                .zip(&mut xs[k..k + n])
                .zip(&mut ys[k..k + n])
                .zip(&mut zs[k..k + n])
                .zip(index[k..k + n].iter_mut().zip(s..e))
            {
                *x = t.x;
                *y = t.y;
                *z = t.z;
                *slot = j;
            }
            k += n;
        }
    }

    /// Whether the last gather found no candidate.
    fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Appends to `out` every candidate closer to `p` than `sqrt(radius2)` except `skip` (the
    /// query point itself), in gathered order. The test is strict,
    /// `(dx dx + dy dy) + dz dz < radius2` with `d = p - x_j`, summed in that order: the order of
    /// glam's `length_squared`, which the kernel passes use, so the lists are the pairs whose
    /// squared distance, as every pass computes it, is below `radius2`. The AVX2 form packs the
    /// hits straight into `out`, with the query point masked out of its lane. The portable form
    /// collects them in [`Candidates::hits`]; they are strictly ascending (the ranges are
    /// disjoint, each once, gathered in order of their start; see [`Grid::around`]), so the
    /// query point is found by bisection and the rest copied around it.
    #[inline]
    fn append(&mut self, p: Vec3, skip: Option<usize>, radius2: Real, out: &mut Vec<u32>) {
        // A short buffer is not worth the call into the AVX2 form (it is not inlined).
        #[cfg(all(target_arch = "x86_64", not(feature = "f64")))]
        if self.avx2 && self.len >= 16 {
            let (len, m) = (out.len(), self.len);
            let skip = skip.map_or(u32::MAX, |s| s as u32);
            if out.capacity() - len >= m {
                // SAFETY: `avx2` is set only where the processor has AVX2 and POPCNT; `out` has
                // room for as many more indices as there are candidates, the most the filter
                // writes, and the first `found` of them are written.
                unsafe {
                    let found = self.within_avx2(p, radius2, skip, out.as_mut_ptr().add(len));
                    out.set_len(len + found);
                }
            } else {
                // Near the end of the buffer, whose size follows the pairs expected (reserving
                // room for every candidate there doubled the buffers: +35 B per particle at
                // 1 M), through `hits` and a copy.
                let hits = self.hits.as_mut_ptr();
                // SAFETY: as above, `hits` holding a slot per candidate and one more.
                let found = unsafe { self.within_avx2(p, radius2, skip, hits) };
                out.extend_from_slice(&self.hits[..found]);
            }
            debug_assert!(
                out[len..].windows(2).all(|w| w[0] < w[1]),
                "hits not ascending"
            );
            return;
        }
        let hits = self.within_portable(p, radius2);
        debug_assert!(hits.windows(2).all(|w| w[0] < w[1]), "hits not ascending");
        match skip.map(|s| hits.binary_search(&(s as u32))) {
            Some(Ok(own)) => {
                out.extend_from_slice(&hits[..own]);
                out.extend_from_slice(&hits[own + 1..]);
            }
            _ => out.extend_from_slice(hits),
        }
    }

    /// An empty buffer whose filter uses AVX2 when `avx2` says the processor has it.
    fn new(avx2: bool) -> Self {
        Self {
            avx2,
            ..Self::default()
        }
    }

    /// The indices of the candidates closer to `p` than `sqrt(radius2)`, in gathered order: a
    /// distance loop the compiler vectorises and a branch-free scalar compaction.
    #[inline]
    fn within_portable(&mut self, p: Vec3, radius2: Real) -> &[u32] {
        let m = self.len;
        let (x, y, z, r2) = (&self.x[..m], &self.y[..m], &self.z[..m], &mut self.r2[..m]);
        for k in 0..m {
            let (dx, dy, dz) = (p.x - x[k], p.y - y[k], p.z - z[k]);
            r2[k] = dx * dx + dy * dy + dz * dz;
        }
        // Every candidate is written, and the cursor advances only on a hit: no branch.
        let mut found = 0;
        for (&j, &d2) in self.index[..m].iter().zip(r2.iter()) {
            self.hits[found] = j;
            found += (d2 < radius2) as usize;
        }
        &self.hits[..found]
    }

    /// [`Candidates::within_portable`] eight candidates at a time, without the candidate `skip`
    /// (`u32::MAX` for none), written to `out`; returns how many indices it wrote. The squared
    /// distance is the portable form's, ((dx dx + dy dy) + dz dz) in the same order without fused
    /// multiply-adds, so the two forms find the same candidates; the compaction packs the indices
    /// that pass with one permutation per eight candidates ([`COMPACTION`]), where the portable
    /// form spends a dependent store and add on each. Written by hand: no compiler turns a
    /// compaction into a vector permutation, and it was a third of the neighbour search (perf,
    /// reference dam break).
    ///
    /// # Safety
    /// The processor must support AVX2 and POPCNT, and `out` must be valid for writes of as many
    /// `u32` as there are candidates.
    #[cfg(all(target_arch = "x86_64", not(feature = "f64")))]
    #[target_feature(enable = "avx2,popcnt")]
    unsafe fn within_avx2(&self, p: Vec3, radius2: Real, skip: u32, out: *mut u32) -> usize {
        use std::arch::x86_64::*;
        let m = self.len;
        let (x, y, z, index) = (&self.x[..m], &self.y[..m], &self.z[..m], &self.index[..m]);
        let (px, py, pz) = (
            _mm256_set1_ps(p.x),
            _mm256_set1_ps(p.y),
            _mm256_set1_ps(p.z),
        );
        let limit = _mm256_set1_ps(radius2);
        let own = _mm256_set1_epi32(skip as i32);
        let mut found = 0;
        let mut k = 0;
        while k + 8 <= m {
            // SAFETY: lanes k..k + 8 lie inside the four slices of length m, and the store
            // writes `out[found..found + 8]`, with found <= k, inside the m slots of `out`.
            unsafe {
                let dx = _mm256_sub_ps(px, _mm256_loadu_ps(x.as_ptr().add(k)));
                let dy = _mm256_sub_ps(py, _mm256_loadu_ps(y.as_ptr().add(k)));
                let dz = _mm256_sub_ps(pz, _mm256_loadu_ps(z.as_ptr().add(k)));
                let d2 = _mm256_add_ps(
                    _mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy)),
                    _mm256_mul_ps(dz, dz),
                );
                let indices = _mm256_loadu_si256(index.as_ptr().add(k) as *const __m256i);
                let near = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(d2, limit));
                let itself =
                    _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(indices, own)));
                let mask = (near & !itself) as usize;
                let lanes = _mm256_cvtepu8_epi32(_mm_loadl_epi64(
                    COMPACTION.as_ptr().add(mask) as *const __m128i
                ));
                let packed = _mm256_permutevar8x32_epi32(indices, lanes);
                _mm256_storeu_si256(out.add(found) as *mut __m256i, packed);
                found += mask.count_ones() as usize;
            }
            k += 8;
        }
        for k in k..m {
            let (dx, dy, dz) = (p.x - x[k], p.y - y[k], p.z - z[k]);
            // SAFETY: found <= k < m.
            unsafe { out.add(found).write(index[k]) };
            found += (dx * dx + dy * dy + dz * dz < radius2 && index[k] != skip) as usize;
        }
        found
    }
}

/// Whether this processor runs the AVX2 forms of the filter and the pair kernel.
fn avx2_available() -> bool {
    #[cfg(all(target_arch = "x86_64", not(feature = "f64")))]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("popcnt")
    }
    #[cfg(not(all(target_arch = "x86_64", not(feature = "f64"))))]
    {
        false
    }
}

/// For each 8-bit mask, the lanes whose bit is set, in increasing order, one byte each (the
/// rest zero): the permutation that packs the selected lanes of eight to the front.
#[cfg(all(target_arch = "x86_64", not(feature = "f64")))]
static COMPACTION: [u64; 256] = {
    let mut table = [0u64; 256];
    let mut mask = 0;
    while mask < 256 {
        let (mut packed, mut n, mut lane) = (0u64, 0, 0);
        while lane < 8 {
            if mask & (1 << lane) != 0 {
                packed |= (lane as u64) << (8 * n);
                n += 1;
            }
            lane += 1;
        }
        table[mask] = packed;
        mask += 1;
    }
    table
};

/// Query cells handled by one parallel task.
const CELLS_PER_TASK: usize = 16;

/// For every point of `queries` (sorted, with grid `qgrid`) finds all points of `targets` (sorted,
/// with grid `tgrid`) closer than the kernel support (strict `|x_ij|^2 < h^2`). With `same_set`
/// the two sets are the same and a point is not its own neighbour.
///
/// The same pass returns, per query point, the kernel sum `sum_j weight_j W(|x_ij|)` (1/m^3 times
/// the weight's unit; weight 1 when `weights` is `None`): the SPH density summation, done here
/// because the pair distances are at hand; and, when `velocities` are given, the curl sum
/// `sum_j (v_i - v_j) x gradW_ij` (1/(m^3 s)) of Eq. (6) of the Rankine paper, which saves the
/// refinement a pass over all pairs. [`rebuild`] can carry any other such sum ([`PairSum`]).
///
/// Two passes: the first finds every point's neighbours (indices only, 4 bytes per pair, in one
/// buffer per parallel task); the task buffers are then copied into the final index array at the
/// offsets the counts give and freed, and the second pass evaluates the kernel for each pair and
/// writes its gradient straight into the final array. Collecting whole pairs (20 bytes) per task
/// and concatenating them held those buffers and the lists at once and copied every pair: on the
/// reference dam break this is 12 % faster and at 75,000 particles takes a third less peak
/// memory, with the same lists. [`rebuild`] writes into the last step's allocations, which stay
/// resident through pass 1; its task buffers are therefore sized from that list's pairs per
/// point (4 bytes per pair on top of the lists' 16, or 20 with kernel values, at the peak; in
/// single precision).
#[allow(clippy::too_many_arguments)]
pub fn build(
    kernel: &CubicSpline,
    queries: &[Vec3],
    qgrid: &Grid,
    targets: &[Vec3],
    tgrid: &Grid,
    same_set: bool,
    weights: Option<&[Real]>,
    velocities: Option<&[Vec3]>,
) -> (NeighborList, Vec<Real>, Vec<Vec3>) {
    let (list, sums, curls, _) = rebuild(
        NeighborList::default(),
        kernel,
        queries,
        qgrid,
        targets,
        tgrid,
        same_set,
        weights,
        velocities,
        false,
        None::<&NoPairSum>,
    );
    (list, sums, curls)
}

/// A sum over every query point's pairs that rides in pass 2 of [`rebuild`], beside the
/// kernel and curl sums. The pass has each pair's offset, distance and gradient at hand, so a sum
/// that needs only those and per-point data costs no pass over the lists of its own.
pub trait PairSum: Sync {
    /// The per-point sum (zero is `Default`).
    type Sum: Copy + Default + Send;
    /// Adds the pair of query point `i` and target `j`, with x_ij = `d` (m), |x_ij|^2 = `r2`
    /// (m^2) and grad_i W_ij = `g` = `f` x_ij (1/m^4; `f` in 1/m^5) for r > 1e-9 m; below,
    /// `g` is zero and `f` need not be finite.
    ///
    /// `c` is the pair's regularised Laplacian weight -2 x_ij . gradW_ij / (r^2 + eta^2)
    /// (1/m^5) for the eta^2 of [`PairSum::laplacian_eta2`], zero for r^2 <= 1e-18 m^2; zero when
    /// that is `None`.
    #[allow(clippy::too_many_arguments)]
    fn add(
        &self,
        sum: &mut Self::Sum,
        i: usize,
        j: usize,
        d: Vec3,
        r2: Real,
        f: Real,
        g: Vec3,
        c: Real,
    );

    /// The regularisation eta^2 (m^2) of the Laplacian weight `c` that [`PairSum::add`] is
    /// given, or `None` for a sum that needs none. The pass then computes the weights with the
    /// kernel's factors, eight pairs per vector with AVX2 and four without, instead of one
    /// division per pair in `add`.
    fn laplacian_eta2(&self) -> Option<Real> {
        None
    }
}

/// No sum in pass 2 (for [`rebuild`] callers that need none).
pub struct NoPairSum;

impl PairSum for NoPairSum {
    type Sum = ();
    #[inline(always)]
    fn add(&self, _: &mut (), _: usize, _: usize, _: Vec3, _: Real, _: Real, _: Vec3, _: Real) {}
}

/// [`build`] into the allocations of `stale`, the list of the last step; with `kernel_values`
/// the list also keeps W per pair ([`NeighborList::w`]); with `pair_sum`, its sum per query
/// point is the fourth output (empty without; pass `None::<&NoPairSum>`).
#[allow(clippy::too_many_arguments)]
pub fn rebuild<S: PairSum>(
    stale: NeighborList,
    kernel: &CubicSpline,
    queries: &[Vec3],
    qgrid: &Grid,
    targets: &[Vec3],
    tgrid: &Grid,
    same_set: bool,
    weights: Option<&[Real]>,
    velocities: Option<&[Vec3]>,
    kernel_values: bool,
    pair_sum: Option<&S>,
) -> (NeighborList, Vec<Real>, Vec<Vec3>, Vec<S::Sum>) {
    let NeighborList {
        mut offsets,
        mut index,
        mut grad,
        w: mut values,
    } = stale;
    let h2 = kernel.support() * kernel.support();
    let avx2 = avx2_available();
    // The query point itself, which is not its own neighbour when the sets are the same.
    let own = |i: usize| same_set.then_some(i);
    let tasks: Vec<&[Cell]> = qgrid.cells.chunks(CELLS_PER_TASK).collect();
    // The first query point of every task, and one past the last.
    let bounds: Vec<usize> = tasks
        .iter()
        .map(|c| c[0].start as usize)
        .chain(std::iter::once(queries.len()))
        .collect();

    // Pass 1: the neighbours of every query point, each task's in one index buffer of its own.
    let mut counts = vec![0u32; queries.len()];
    // Each task's buffer is sized for the pairs its query points had in the stale list, plus a
    // margin: the step's sort moves few points across task bounds. Sized for the average pairs
    // per point, the buffers of the bulk, which has more, grew by copying; that and candidate
    // buffers allocated anew for every task took 5-8 % of the stage (reference dam break).
    // Points the stale list does not cover get 40 pairs each; a buffer that fills up grows.
    let stale_offsets = &offsets;
    let capacity = |lo: usize, hi: usize| match stale_offsets.get(hi) {
        Some(&end) => {
            let pairs = (end - stale_offsets[lo]) as usize;
            pairs + pairs / 32 + 64
        }
        None => (hi - lo) * 40,
    };
    let found: Vec<Vec<u32>> = tasks
        .par_iter()
        .zip(split_at_bounds(&mut counts, &bounds))
        // The candidate buffers are reused by every task of a rayon job.
        .map_init(
            || Candidates::new(avx2),
            |near, (cells, out)| {
                let mut ranges = [(0u32, 0u32); 27];
                let base = cells[0].start as usize;
                let mut found = Vec::with_capacity(capacity(base, base + out.len()));
                for cell in *cells {
                    let n = tgrid.around(cell.coord, &mut ranges);
                    near.gather(targets, &ranges[..n]);
                    if near.is_empty() {
                        // No target near this cell (most cells, for the boundary list): the counts
                        // stay zero.
                        continue;
                    }
                    for i in cell.start as usize..cell.end as usize {
                        let before = found.len();
                        near.append(queries[i], own(i), h2, &mut found);
                        out[i - base] = (found.len() - before) as u32;
                    }
                }
                found
            },
        )
        .collect();
    offsets.clear();
    offsets.reserve_exact(queries.len() + 1);
    offsets.push(0u32);
    for &c in &counts {
        let last = *offsets.last().expect("starts with 0");
        offsets.push(last + c);
    }
    let total = *offsets.last().expect("starts with 0") as usize;

    // The task buffers into the final index array, each into its own slice; then they go.
    let pair_bounds: Vec<usize> = bounds.iter().map(|&q| offsets[q] as usize).collect();
    // Into the spare capacity: a zero fill first was 3 MB per step at 22,500 particles.
    reuse(&mut index, total);
    split_at_bounds(&mut index.spare_capacity_mut()[..total], &pair_bounds)
        .into_par_iter()
        .zip(found)
        .for_each(|(slice, found)| {
            slice.write_copy_of_slice(&found);
        });
    // SAFETY: the task slices partition the first `total` elements of the spare capacity, and
    // each was written whole (`write_copy_of_slice` panics on a length mismatch).
    unsafe {
        index.set_len(total);
    }

    // Pass 2: the gradients, the kernel sums and the curl sums, each task into its own slices.
    reuse(&mut grad, total);
    let value_len = if kernel_values {
        reuse(&mut values, total);
        total
    } else {
        values = Vec::new();
        0
    };
    // Without kernel values every task gets an empty slice, as for the curls below.
    let value_bounds: Vec<usize> = pair_bounds.iter().map(|&b| b.min(value_len)).collect();
    let mut sums = vec![0.0; queries.len()];
    // Without velocities there are no curls: every task gets an empty slice.
    let curl_len = if velocities.is_some() {
        queries.len()
    } else {
        0
    };
    let mut curls = vec![Vec3::ZERO; curl_len];
    let curl_bounds: Vec<usize> = bounds.iter().map(|&b| b.min(curl_len)).collect();
    // The same for the caller's pair sum.
    let extra_len = if pair_sum.is_some() { queries.len() } else { 0 };
    let mut extras = vec![S::Sum::default(); extra_len];
    let extra_bounds: Vec<usize> = bounds.iter().map(|&b| b.min(extra_len)).collect();
    tasks
        .par_iter()
        .zip(split_at_bounds(&mut index, &pair_bounds))
        .zip(split_at_bounds(
            &mut grad.spare_capacity_mut()[..total],
            &pair_bounds,
        ))
        .zip(split_at_bounds(&mut sums, &bounds))
        .zip(split_at_bounds(&mut curls, &curl_bounds))
        .zip(split_at_bounds(
            &mut values.spare_capacity_mut()[..value_len],
            &value_bounds,
        ))
        .zip(split_at_bounds(&mut extras, &extra_bounds))
        .for_each(
            |((((((cells, index), grad), sums), curls), values), extras)| {
                let base = cells[0].start as usize;
                let end = cells[cells.len() - 1].end as usize;
                let mut slot = 0;
                let mut pairs = PairKernel {
                    avx2,
                    laplacian_eta2: pair_sum.and_then(|p| p.laplacian_eta2()),
                    ..PairKernel::default()
                };
                for i in base..end {
                    let xi = queries[i];
                    let near = &index[slot..slot + counts[i] as usize];
                    pairs.evaluate(kernel, xi, targets, near);
                    let mut sum = 0.0;
                    let mut curl = Vec3::ZERO;
                    let n = near.len();
                    // The pair slices cut once per point: indexed per pair, every pair tested five
                    // bounds and reloaded the buffers' pointers.
                    let (d, r, w, f, c) = (
                        &pairs.d[..n],
                        &pairs.r[..n],
                        &pairs.w[..n],
                        &pairs.f[..n],
                        &pairs.c[..n],
                    );
                    let out = &mut grad[slot..slot + n];
                    if kernel_values {
                        for ((value, &r), &w) in values[slot..slot + n].iter_mut().zip(r).zip(w) {
                            value.write(kernel.w_from_factors(r, w));
                        }
                    }
                    let vi = velocities.map(|v| v[i]);
                    let r2 = &pairs.r2[..n];
                    let mut extra = S::Sum::default();
                    for (((((((&j, &d), &r), &r2), &w), &f), &c), out) in near
                        .iter()
                        .zip(d)
                        .zip(r)
                        .zip(r2)
                        .zip(w)
                        .zip(f)
                        .zip(c)
                        .zip(out)
                    {
                        let j = j as usize;
                        let g = CubicSpline::gradient_from(d, r, f);
                        out.write(PackedVec3::from(g));
                        sum += w * weights.map_or(1.0, |w| w[j]);
                        if let (Some(v), Some(vi)) = (velocities, vi) {
                            curl += (vi - v[j]).cross(g);
                        }
                        if let Some(p) = pair_sum {
                            p.add(&mut extra, i, j, d, r2, f, g, c);
                        }
                    }
                    slot += n;
                    sums[i - base] = sum;
                    if velocities.is_some() {
                        curls[i - base] = curl;
                    }
                    if pair_sum.is_some() {
                        extras[i - base] = extra;
                    }
                }
                // The counts of pass 1 are its buffer's lengths, so every slot was written once.
                assert!(
                    slot == index.len()
                        && slot == grad.len()
                        && (!kernel_values || slot == values.len()),
                    "the neighbour passes disagree"
                );
            },
        );
    // SAFETY: the task slices partition the first `total` elements of the gradients' (and, with
    // kernel values, the values') spare capacity, and every task wrote each of its slots (the
    // assertion above).
    unsafe {
        grad.set_len(total);
        values.set_len(value_len);
    }
    (
        NeighborList {
            offsets,
            index,
            grad,
            w: values,
        },
        sums,
        curls,
        extras,
    )
}

/// Empties `buffer` for `len` elements. Its allocation is kept when it is large enough: the lists
/// of a 200,000-particle scene are 90 MB, and allocating them anew every step made the kernel
/// map and zero 17,000 pages per step (14 % of the run's processor time). A buffer that is too
/// small is freed before the new one, 1/64 larger than asked, is allocated, so growing never
/// holds both.
fn reuse<T>(buffer: &mut Vec<T>, len: usize) {
    buffer.clear();
    if buffer.capacity() < len {
        *buffer = Vec::new();
        buffer.reserve_exact(len + len / 64);
    }
}

/// The kernel of one query point's pairs, evaluated together so that the square roots, the
/// spline and the divisions run as vector operations ([`CubicSpline::w_and_grad_factors`]);
/// pair by pair they were most of the second pass.
#[derive(Default)]
struct PairKernel {
    /// Whether the kernel runs in its AVX2 form (detected once per build; never in double
    /// precision, and read only on x86_64).
    #[cfg_attr(
        not(all(target_arch = "x86_64", not(feature = "f64"))),
        allow(dead_code)
    )]
    avx2: bool,
    /// x_i - x_j (m).
    d: Vec<Vec3>,
    /// |x_i - x_j|^2 (m^2).
    r2: Vec<Real>,
    /// |x_i - x_j| (m).
    r: Vec<Real>,
    /// W(|x_ij|) (1/m^3).
    w: Vec<Real>,
    /// grad_i W = f x_ij (1/m^5).
    f: Vec<Real>,
    /// The pair sum's eta^2 (m^2), if it asks for Laplacian weights ([`PairSum::laplacian_eta2`]).
    laplacian_eta2: Option<Real>,
    /// -2 x_ij . gradW_ij / (r^2 + eta^2) = -2 f r^2 / (r^2 + eta^2) (1/m^5), zero for
    /// r^2 <= 1e-18 m^2; all zero without `laplacian_eta2` (only ever resized with zeros then).
    c: Vec<Real>,
}

impl PairKernel {
    /// Evaluates the pairs of query point `xi` with the points `targets[near]`.
    #[inline]
    fn evaluate(&mut self, kernel: &CubicSpline, xi: Vec3, targets: &[Vec3], near: &[u32]) {
        let n = near.len();
        if n == 0 {
            return;
        }
        self.d.clear();
        self.d
            .extend(near.iter().map(|&j| xi - targets[j as usize]));
        self.r2.clear();
        self.r2.extend(self.d.iter().map(|d| d.length_squared()));
        if self.r.len() < n {
            for buf in [&mut self.r, &mut self.w, &mut self.f, &mut self.c] {
                buf.resize(n, 0.0);
            }
        }
        let (r2, r, w, f) = (&self.r2, &mut self.r, &mut self.w, &mut self.f);
        #[cfg(all(target_arch = "x86_64", not(feature = "f64")))]
        if self.avx2 && n >= 8 {
            // SAFETY: `avx2` is set only where the processor has AVX2.
            unsafe {
                factors_avx2(kernel, r2, r, w, f);
                if let Some(eta2) = self.laplacian_eta2 {
                    laplacian_weights_avx2(r2, f, eta2, &mut self.c);
                }
            }
            return;
        }
        kernel.w_and_grad_factors(r2, r, w, f);
        if let Some(eta2) = self.laplacian_eta2 {
            laplacian_weights(r2, f, eta2, &mut self.c);
        }
    }
}

/// The pairs' Laplacian weights [`CubicSpline::laplacian_weight`] with unit volume (1/m^5),
/// from their |x_ij|^2 = `r2` (m^2) and gradient factors `f` (1/m^5), for `eta2` = eta^2 (m^2).
/// In a loop of its own, after the kernel's, so that the divisions run as vector operations
/// (one per pair in the pair loop was a quarter of what the potential induction's sums add to
/// the pass); each weight is the same correctly rounded division as the scalar form, so the
/// same bits.
#[inline(always)]
fn laplacian_weights(r2: &[Real], f: &[Real], eta2: Real, c: &mut [Real]) {
    let n = r2.len();
    let (f, c) = (&f[..n], &mut c[..n]);
    for t in 0..n {
        c[t] = CubicSpline::laplacian_weight(1.0, r2[t], f[t], eta2);
    }
}

/// [`laplacian_weights`] compiled for AVX2 (eight pairs per vector; the same bits).
///
/// # Safety
/// The processor must support AVX2.
#[cfg(all(target_arch = "x86_64", not(feature = "f64")))]
#[target_feature(enable = "avx2")]
unsafe fn laplacian_weights_avx2(r2: &[Real], f: &[Real], eta2: Real, c: &mut [Real]) {
    laplacian_weights(r2, f, eta2, c);
}

/// [`CubicSpline::w_and_grad_factors`] compiled for AVX2: eight pairs per vector instead of four,
/// with the same correctly rounded operations, so the same bits.
///
/// # Safety
/// The processor must support AVX2.
#[cfg(all(target_arch = "x86_64", not(feature = "f64")))]
#[target_feature(enable = "avx2")]
unsafe fn factors_avx2(
    kernel: &CubicSpline,
    r2: &[Real],
    r: &mut [Real],
    w: &mut [Real],
    f: &mut [Real],
) {
    kernel.w_and_grad_factors(r2, r, w, f);
}

/// `v` cut at `bounds` (ascending, the first 0 and the last `v.len()`) into disjoint slices, one
/// per consecutive pair of bounds.
fn split_at_bounds<'a, T>(mut v: &'a mut [T], bounds: &[usize]) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(bounds.len().saturating_sub(1));
    for w in bounds.windows(2) {
        let (a, b) = std::mem::take(&mut v).split_at_mut(w[1] - w[0]);
        out.push(a);
        v = b;
    }
    out
}

/// Grid and list for a point set against itself, for callers that do not keep a grid (setup,
/// tests). `points` must be in z-order for the support radius of `kernel`.
pub fn self_neighbors(kernel: &CubicSpline, points: &[Vec3]) -> NeighborList {
    let grid = Grid::build(points, kernel.support());
    build(kernel, points, &grid, points, &grid, true, None, None).0
}

#[cfg(all(test, target_arch = "x86_64", not(feature = "f64")))]
mod tests {
    use super::*;

    /// The AVX2 filter must find exactly the candidates of the portable one, in the same order,
    /// at every buffer length (full vectors and the scalar tail) and for points at the radius.
    #[test]
    fn avx2_and_portable_filters_find_the_same_candidates() {
        if !avx2_available() {
            return;
        }
        let radius = 0.04 as Real;
        let mut seed = 0x9e37_79b9_u32;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            (seed as Real / u32::MAX as Real) * 2.0 - 1.0
        };
        for m in [0usize, 1, 7, 8, 9, 16, 17, 63, 216, 301] {
            let mut targets: Vec<Vec3> = (0..m)
                .map(|_| Vec3::new(next(), next(), next()) * (1.5 * radius))
                .collect();
            // Some candidates exactly on the support radius, along an axis.
            for t in targets.iter_mut().step_by(5) {
                *t = Vec3::new(radius, 0.0, 0.0);
            }
            let mut near = Candidates::new(true);
            near.gather(&targets, &[(0, m as u32)]);
            for _ in 0..20 {
                let p = Vec3::new(next(), next(), next()) * (0.5 * radius);
                for r2 in [
                    radius * radius,
                    (p - Vec3::new(radius, 0.0, 0.0)).length_squared(),
                ] {
                    let portable = near.within_portable(p, r2).to_vec();
                    let mut out = vec![0u32; m];
                    // SAFETY: checked above; `out` has a slot per candidate.
                    let found = unsafe { near.within_avx2(p, r2, u32::MAX, out.as_mut_ptr()) };
                    assert_eq!(&out[..found], &portable[..], "m = {m}");
                    // With a candidate to skip, every one of the hits in turn.
                    for &own in &portable {
                        // SAFETY: as above.
                        let found = unsafe { near.within_avx2(p, r2, own, out.as_mut_ptr()) };
                        let rest: Vec<u32> =
                            portable.iter().copied().filter(|&j| j != own).collect();
                        assert_eq!(&out[..found], &rest[..], "m = {m}, skipping {own}");
                    }
                    let exact: Vec<u32> = (0..m as u32)
                        .filter(|&j| (p - targets[j as usize]).length_squared() < r2)
                        .collect();
                    assert_eq!(portable, exact, "m = {m}: the filter is glam's strict test");
                }
            }
        }
    }

    /// The AVX2 build of the batched kernel must give the bits of the portable build.
    #[test]
    fn avx2_and_portable_kernel_factors_are_identical() {
        if !avx2_available() {
            return;
        }
        let kernel = CubicSpline::new(0.04);
        let r2: Vec<Real> = (0..1001)
            .map(|k| {
                let r = 0.04 * k as Real / 1000.0;
                r * r
            })
            .collect();
        let n = r2.len();
        let mut portable = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let mut avx2 = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        kernel.w_and_grad_factors(&r2, &mut portable.0, &mut portable.1, &mut portable.2);
        // SAFETY: checked above.
        unsafe { factors_avx2(&kernel, &r2, &mut avx2.0, &mut avx2.1, &mut avx2.2) };
        let bits = |v: &[Real]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&portable.0), bits(&avx2.0), "r");
        assert_eq!(bits(&portable.1), bits(&avx2.1), "W");
        assert_eq!(bits(&portable.2), bits(&avx2.2), "gradient factor");
    }
}

/// Tests of the parts every build has (the module above is for the AVX2 forms).
#[cfg(test)]
mod portable_tests {
    use super::*;

    /// Points in a box of `side` (m) from a fixed xorshift sequence.
    fn points(n: usize, side: Real, mut seed: u32) -> Vec<Vec3> {
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            seed as Real / u32::MAX as Real
        };
        (0..n)
            .map(|_| Vec3::new(next(), next(), next()) * side)
            .collect()
    }

    /// The gather holds the points of its ranges in order, ranges that continue one another
    /// merged or not, in buffers reused by larger and smaller gathers (only their first `len`
    /// elements count).
    #[test]
    fn gather_holds_the_ranges_in_order_in_reused_buffers() {
        let targets: Vec<Vec3> = (0..40)
            .map(|k| Vec3::new(k as Real, 100.0 + k as Real, 200.0 + k as Real))
            .collect();
        let mut near = Candidates::new(false);
        let cases: [&[(u32, u32)]; 5] = [
            &[(0, 3), (3, 7), (9, 12), (12, 12), (12, 20), (30, 40)],
            &[(5, 6)],
            &[],
            &[(0, 40)],
            &[(2, 4), (4, 5), (7, 9)],
        ];
        for ranges in cases {
            near.gather(&targets, ranges);
            let expected: Vec<u32> = ranges.iter().flat_map(|&(s, e)| s..e).collect();
            assert_eq!(near.len, expected.len());
            assert_eq!(near.is_empty(), expected.is_empty());
            assert_eq!(&near.index[..near.len], &expected[..]);
            for (k, &j) in expected.iter().enumerate() {
                let t = targets[j as usize];
                assert_eq!(
                    (near.x[k], near.y[k], near.z[k]),
                    (t.x, t.y, t.z),
                    "{ranges:?}"
                );
            }
        }
    }

    /// After a large gather, a smaller one finds exactly what a fresh buffer finds: nothing
    /// past the last gather's candidates is read, by the portable filter and (where the
    /// processor has it) the AVX2 one.
    #[test]
    fn a_smaller_gather_reads_nothing_of_a_larger_one() {
        let radius2 = (0.3 * 0.3) as Real;
        let targets = points(400, 1.0, 0x2545_f491);
        let queries = points(30, 1.0, 0x9e37_79b9);
        for avx2 in [false, avx2_available()] {
            let mut reused = Candidates::new(avx2);
            reused.gather(&targets, &[(0, 400)]);
            for ranges in [
                &[(10u32, 30u32), (30, 47)][..],
                &[(100, 101)],
                &[(200, 220)],
            ] {
                reused.gather(&targets, ranges);
                let mut fresh = Candidates::new(avx2);
                fresh.gather(&targets, ranges);
                for (q, &p) in queries.iter().enumerate() {
                    let skip = Some(ranges[0].0 as usize + q % 3);
                    let (mut a, mut b) = (Vec::with_capacity(400), Vec::with_capacity(400));
                    reused.append(p, skip, radius2, &mut a);
                    fresh.append(p, skip, radius2, &mut b);
                    assert_eq!(a, b, "avx2 {avx2}, ranges {ranges:?}");
                    let exact: Vec<u32> = ranges
                        .iter()
                        .flat_map(|&(s, e)| s..e)
                        .filter(|&j| {
                            Some(j as usize) != skip
                                && (p - targets[j as usize]).length_squared() < radius2
                        })
                        .collect();
                    assert_eq!(a, exact, "avx2 {avx2}, ranges {ranges:?}");
                }
            }
        }
    }

    /// `Grid::around` gives the occupied cells within one cell on every axis, sorted, for
    /// cells inside the dense box, on its edges and outside it, and through the hash map.
    #[test]
    fn around_finds_the_occupied_cells_of_the_block_in_order() {
        let cell = 0.1 as Real;
        // A compact block (dense index) and the same count spread thin (hash map).
        for (side, dense) in [(0.6 as Real, true), (400.0, false)] {
            let raw = points(3000, side, 0x1234_5678);
            let sorted = permute(&raw, &z_order(&raw, cell));
            let grid = Grid::build(&sorted, cell);
            assert_eq!(grid.dense(), dense);
            let cells: Vec<(IVec3, (u32, u32))> = grid
                .occupied()
                .map(|(c, s, e)| (c, (s as u32, e as u32)))
                .collect();
            let probes: Vec<IVec3> = if dense {
                (-2..9)
                    .flat_map(|z| {
                        (-2..9).flat_map(move |y| (-2..9).map(move |x| IVec3::new(x, y, z)))
                    })
                    .collect()
            } else {
                cells.iter().map(|&(c, _)| c).collect()
            };
            let mut out = [(0u32, 0u32); 27];
            for c in probes {
                let n = grid.around(c, &mut out);
                let mut expected: Vec<(u32, u32)> = cells
                    .iter()
                    .filter(|&&(k, _)| (k - c).abs().max_element() <= 1)
                    .map(|&(_, r)| r)
                    .collect();
                expected.sort_unstable();
                assert_eq!(&out[..n], &expected[..], "cell {c}, dense {dense}");
            }
        }
    }
}
