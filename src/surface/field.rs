//! The scalar field phi(x) = sum_j V_j W(x - x_bar_j, G_j) on a sparse, narrow-band grid.
//!
//! The grid is a set of dense blocks of 8^3 vertices (cube size c). Only **surface blocks**, those
//! reached by the kernel (plus one cube) of a particle near the surface, are sampled; blocks
//! reached only by interior particles are recorded as inside (phi = 1, the bulk value) without
//! storage, and every other vertex has phi = 0. Memory and time follow the fluid surface and the
//! particle count, never the domain's bounding box. Each surface block gathers the particles whose
//! support overlaps it through a cell grid of the kernel centres, in z-order, so the field is
//! identical at any thread count. Within a block, each particle's ellipsoid is scanned row by
//! row over the exact x interval where |G r| < 1.

use crate::primitives::neighbors::{self, Grid};
use crate::surface::anisotropy::ParticleKernels;
use crate::{Real, Vec3};
use glam::IVec3;
use rayon::prelude::*;
use rustc_hash::{FxHashMap, FxHashSet};

/// Vertices per block edge.
pub const B: i32 = 8;
/// Vertices per block.
pub const BLOCK_LEN: usize = (B * B * B) as usize;
/// Field value of vertices in interior blocks (the bulk value of the normalised field).
pub const INSIDE: Real = 1.0;

/// The sampled field.
pub struct Field {
    /// Position of vertex (0, 0, 0) (m).
    pub origin: Vec3,
    /// Cube size c (m).
    pub cube: Real,
    /// Coordinates of the sampled (surface) blocks, sorted.
    pub blocks: Vec<IVec3>,
    /// Field values, `BLOCK_LEN` per block, x fastest.
    pub values: Vec<Real>,
    index: FxHashMap<IVec3, u32>,
    interior: FxHashSet<IVec3>,
}

impl Field {
    /// Field value at global vertex `v`.
    #[inline]
    pub fn at(&self, v: IVec3) -> Real {
        let b = v.div_euclid(IVec3::splat(B));
        let l = v - b * B;
        self.block_values(b)
            .get((l.x + B * (l.y + B * l.z)) as usize)
    }

    /// The values of block `b`: sampled, inside or outside.
    #[inline]
    pub fn block_values(&self, b: IVec3) -> BlockValues<'_> {
        match self.index.get(&b) {
            Some(&k) => BlockValues::Sampled(self.block(k as usize)),
            None if self.interior.contains(&b) => BlockValues::Uniform(INSIDE),
            None => BlockValues::Uniform(0.0),
        }
    }

    /// World position of global vertex `v` (m).
    #[inline]
    pub fn position(&self, v: IVec3) -> Vec3 {
        self.origin + Vec3::new(v.x as Real, v.y as Real, v.z as Real) * self.cube
    }

    /// Values of sampled block `k`.
    pub fn block(&self, k: usize) -> &[Real] {
        &self.values[k * BLOCK_LEN..(k + 1) * BLOCK_LEN]
    }

    /// Number of interior (unsampled, inside) blocks.
    pub fn interior_blocks(&self) -> usize {
        self.interior.len()
    }

    /// Bytes held by the field.
    pub fn memory(&self) -> usize {
        self.values.len() * std::mem::size_of::<Real>()
            + (self.blocks.len() + self.interior.len()) * 32
    }

    /// Central-difference gradient of phi at vertex `v` (1/m). The block of `v` is looked up
    /// once; only neighbours across a block face take a lookup of their own.
    pub fn gradient(&self, v: IVec3) -> Vec3 {
        let b = v.div_euclid(IVec3::splat(B));
        let l = v - b * B;
        let own = self.block_values(b);
        let at = |a: IVec3| {
            let m = l + a;
            if m.cmpge(IVec3::ZERO).all() && m.cmplt(IVec3::splat(B)).all() {
                own.get((m.x + B * (m.y + B * m.z)) as usize)
            } else {
                self.at(v + a)
            }
        };
        let d = |a: IVec3| at(a) - at(-a);
        Vec3::new(d(IVec3::X), d(IVec3::Y), d(IVec3::Z)) * (0.5 / self.cube)
    }
}

/// The values of one block of the grid.
#[derive(Clone, Copy, Debug)]
pub enum BlockValues<'a> {
    /// A sampled block: `BLOCK_LEN` values, x fastest.
    Sampled(&'a [Real]),
    /// An unsampled block: the same value everywhere ([`INSIDE`] or 0).
    Uniform(Real),
}

impl BlockValues<'_> {
    /// Value of local vertex `i` = x + B (y + B z).
    #[inline]
    pub fn get(&self, i: usize) -> Real {
        match self {
            BlockValues::Sampled(v) => v[i],
            BlockValues::Uniform(u) => *u,
        }
    }
}

/// Vertex range [lo, hi] covered by kernel `j`, expanded by one cube.
fn vertex_range(k: &ParticleKernels, j: usize, origin: Vec3, cube: Real) -> (IVec3, IVec3) {
    let lo = ((k.center[j] - k.extent[j] - origin) / cube).floor();
    let hi = ((k.center[j] + k.extent[j] - origin) / cube).ceil();
    (
        IVec3::new(lo.x as i32, lo.y as i32, lo.z as i32) - 1,
        IVec3::new(hi.x as i32, hi.y as i32, hi.z as i32) + 1,
    )
}

/// Blocks overlapped by a vertex range.
fn blocks_of((a, b): (IVec3, IVec3)) -> impl Iterator<Item = Key> {
    let (ba, bb) = (a.div_euclid(IVec3::splat(B)), b.div_euclid(IVec3::splat(B)));
    (ba.z..=bb.z).flat_map(move |z| {
        (ba.y..=bb.y).flat_map(move |y| (ba.x..=bb.x).map(move |x| Key(z, y, x)))
    })
}

/// Samples the field of `kernels` on a grid of cube size `cube` (m) for contouring at `iso`.
/// Refuses, with the number of blocks the narrow band needs, before allocating more than
/// `max_blocks` sampled blocks.
pub fn sample(
    k: &ParticleKernels,
    cube: Real,
    iso: Real,
    max_blocks: usize,
) -> Result<Field, usize> {
    let index = BlockIndex::new(k, cube);
    let (blocks, interior) = index.narrow_band(k);
    if blocks.len() > max_blocks {
        return Err(blocks.len());
    }
    let mut values = vec![0.0 as Real; blocks.len() * BLOCK_LEN];
    values
        .par_chunks_mut(BLOCK_LEN)
        .enumerate()
        .for_each(|(bi, out)| index.sample_block(k, blocks[bi], out));
    let mut field = Field {
        origin: index.origin,
        cube,
        index: blocks
            .iter()
            .enumerate()
            .map(|(i, &b)| (b, i as u32))
            .collect(),
        blocks,
        values,
        interior,
    };
    index.confirm_interior(k, &mut field, iso);
    Ok(field)
}

/// Which kernels reach which block of the grid: the kernels' vertex ranges, and their centres
/// in z-order on a grid whose cell holds the largest support, for block queries.
struct BlockIndex {
    /// Grid origin (m), aligned to multiples of the cube size so that the same particles give
    /// the same grid.
    origin: Vec3,
    /// Cube size (m).
    cube: Real,
    /// Vertex range of every kernel.
    ranges: Vec<(IVec3, IVec3)>,
    /// Kernels in z-order.
    order: Vec<u32>,
    /// Grid over the z-ordered centres.
    grid: Grid,
    /// Cell size of `grid` (m).
    reach: Real,
}

impl BlockIndex {
    fn new(k: &ParticleKernels, cube: Real) -> Self {
        let n = k.center.len();
        let lo = (0..n)
            .map(|j| k.center[j] - k.extent[j])
            .fold(Vec3::splat(Real::MAX), |a, b| a.min(b));
        let origin = (lo / cube).floor() * cube - Vec3::splat(2.0 * B as Real * cube);
        let ranges: Vec<(IVec3, IVec3)> = (0..n)
            .into_par_iter()
            .map(|j| vertex_range(k, j, origin, cube))
            .collect();
        let reach = (0..n)
            .map(|j| k.extent[j].max_element())
            .fold(cube, Real::max)
            + 2.0 * cube;
        let order = neighbors::z_order(&k.center, reach);
        let centers = neighbors::permute(&k.center, &order);
        let grid = Grid::build(&centers, reach);
        Self {
            origin,
            cube,
            ranges,
            order,
            grid,
            reach,
        }
    }

    /// Kernels whose vertex range overlaps block `b`, in z-order, through `f`.
    #[inline(always)]
    fn overlapping(&self, b: IVec3, mut f: impl FnMut(usize)) {
        self.overlapping_while(b, |j| {
            f(j);
            true
        });
    }

    /// [`Self::overlapping`] until `f` returns false.
    #[inline(always)]
    fn overlapping_while(&self, b: IVec3, mut f: impl FnMut(usize) -> bool) {
        let (blo, bhi) = (b * B, b * B + IVec3::splat(B - 1));
        let lo = self.origin
            + Vec3::new((b.x * B) as Real, (b.y * B) as Real, (b.z * B) as Real) * self.cube;
        let (qlo, qhi) = (
            lo - Vec3::splat(self.reach),
            lo + Vec3::splat((B - 1) as Real * self.cube + self.reach),
        );
        let mut more = true;
        self.grid.visit_box(qlo, qhi, |s, e| {
            for &j in &self.order[s..e] {
                if !more {
                    return;
                }
                let (a, c) = self.ranges[j as usize];
                if a.cmple(bhi).all() && c.cmpge(blo).all() {
                    more = f(j as usize);
                }
            }
        });
    }

    /// Whether any kernel reaches block `b` (stops at the first).
    fn reached(&self, b: IVec3) -> bool {
        let mut hit = false;
        self.overlapping_while(b, |_| {
            hit = true;
            false
        });
        hit
    }

    /// The field values of block `b` into `out`, with the widest vector instructions this CPU
    /// has (AVX2 where present: in single precision one instruction per row of 8 vertices;
    /// otherwise the SSE2 every x86-64 CPU has). Both compute the same IEEE operations without
    /// fused multiply-adds, so the field is the same to the bit on any machine.
    fn sample_block(&self, k: &ParticleKernels, b: IVec3, out: &mut [Real]) {
        let mut kernels = Vec::with_capacity(256);
        self.overlapping(b, |j| kernels.push(j as u32));
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, checked just above.
            unsafe { self.splat_all_avx2(k, &kernels, b, out) };
            return;
        }
        self.splat_all(k, &kernels, b, out);
    }

    /// [`Self::splat_all`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn splat_all_avx2(
        &self,
        k: &ParticleKernels,
        kernels: &[u32],
        b: IVec3,
        out: &mut [Real],
    ) {
        self.splat_all(k, kernels, b, out);
    }

    /// Adds `kernels` (in this order) to block `b`. Inlined into the AVX2 variant, which
    /// compiles it again for that instruction set.
    #[inline(always)]
    fn splat_all(&self, k: &ParticleKernels, kernels: &[u32], b: IVec3, out: &mut [Real]) {
        let base = b * B;
        for &j in kernels {
            let j = j as usize;
            splat(k, j, self.ranges[j], self.origin, self.cube, base, out);
        }
    }

    /// The blocks to sample (those of the surface kernels, in key order) and the shell of
    /// blocks around them that an (interior) kernel reaches, taken as inside; blocks further
    /// away are never looked up.
    fn narrow_band(&self, k: &ParticleKernels) -> (Vec<IVec3>, FxHashSet<IVec3>) {
        let mut surface_blocks: Vec<Key> = (0..k.center.len())
            .into_par_iter()
            .filter(|&j| k.surface[j])
            .flat_map_iter(|j| blocks_of(self.ranges[j]))
            .collect();
        surface_blocks.par_sort_unstable();
        surface_blocks.dedup();
        let sampled: FxHashSet<Key> = surface_blocks.iter().copied().collect();
        let mut shell: Vec<Key> = surface_blocks
            .par_iter()
            .flat_map_iter(|b| {
                let c = b.get();
                (-1..=1).flat_map(move |z| {
                    (-1..=1)
                        .flat_map(move |y| (-1..=1).map(move |x| Key::of(c + IVec3::new(x, y, z))))
                })
            })
            .filter(|b| !sampled.contains(b))
            .collect();
        shell.par_sort_unstable();
        shell.dedup();
        let interior: FxHashSet<IVec3> = shell
            .par_iter()
            .filter(|b| self.reached(b.get()))
            .map(|b| b.get())
            .collect();
        (surface_blocks.iter().map(|b| b.get()).collect(), interior)
    }

    /// Verifies the "inside" blocks: a sampled vertex next to one must be inside too (> iso),
    /// else the block is sampled after all, and its untouched neighbours join the shell.
    /// Repeats until every inside block is confirmed by all its sampled neighbours.
    fn confirm_interior(&self, k: &ParticleKernels, field: &mut Field, iso: Real) {
        loop {
            let mut promote: Vec<IVec3> = field
                .interior
                .par_iter()
                .filter(|&&b| !confirmed_inside(field, b, iso))
                .copied()
                .collect();
            if promote.is_empty() {
                return;
            }
            promote.sort_by_key(|b| Key::of(*b));
            log::debug!(
                "narrow band: sampling {} blocks that could not be confirmed inside",
                promote.len()
            );
            let fresh: Vec<Vec<Real>> = promote
                .par_iter()
                .map(|&b| {
                    let mut out = vec![0.0 as Real; BLOCK_LEN];
                    self.sample_block(k, b, &mut out);
                    out
                })
                .collect();
            for (b, vals) in promote.iter().zip(fresh) {
                field.interior.remove(b);
                field.index.insert(*b, field.blocks.len() as u32);
                field.blocks.push(*b);
                field.values.extend_from_slice(&vals);
            }
            for &b in &promote {
                for d in neighbours26() {
                    let nb = b + d;
                    if field.index.contains_key(&nb) || field.interior.contains(&nb) {
                        continue;
                    }
                    if self.reached(nb) {
                        field.interior.insert(nb);
                    }
                }
            }
        }
    }
}

/// The 26 neighbour offsets of a block.
fn neighbours26() -> impl Iterator<Item = IVec3> {
    (-1..=1)
        .flat_map(|z| (-1..=1).flat_map(move |y| (-1..=1).map(move |x| IVec3::new(x, y, z))))
        .filter(|d| *d != IVec3::ZERO)
}

/// An inside block is confirmed when every sampled vertex adjacent to it exceeds `iso`.
fn confirmed_inside(f: &Field, b: IVec3, iso: Real) -> bool {
    for d in neighbours26() {
        let Some(&k) = f.index.get(&(b + d)) else {
            continue;
        };
        let vals = &f.values[k as usize * BLOCK_LEN..(k as usize + 1) * BLOCK_LEN];
        // Vertices of the neighbour that touch block b: local coordinate 0 where the neighbour
        // lies on the + side, B - 1 on the - side, any along axes where d = 0.
        let span = |c: i32| {
            if c > 0 {
                0..=0
            } else if c < 0 {
                B - 1..=B - 1
            } else {
                0..=B - 1
            }
        };
        for z in span(d.z) {
            for y in span(d.y) {
                for x in span(d.x) {
                    if vals[(x + B * (y + B * z)) as usize] <= iso {
                        return false;
                    }
                }
            }
        }
    }
    true
}

/// ceil(x) for |x| < 2^31, as a float, without a libm call (SSE2 has no rounding
/// instruction): the truncation plus one where it fell below x. Vectorises.
#[inline(always)]
fn ceil_f(x: Real) -> Real {
    let t = (x as i32) as Real; // towards zero
    t + ((t < x) as i32) as Real
}

/// floor(x) for |x| < 2^31, as a float; see [`ceil_f`].
#[inline(always)]
fn floor_f(x: Real) -> Real {
    let t = (x as i32) as Real;
    t - ((t > x) as i32) as Real
}

/// Adds kernel `j` to the block at vertex `base`: for every (y, z) row, only the x interval inside
/// the ellipsoid |G r| < 1 is evaluated, with |G r|^2 = |a + x b|^2 a quadratic in x.
///
/// A row is evaluated at all [`B`] vertices at once, without branches, and only the vertices of
/// the interval add their value: the compiler vectorises that loop, where the per-vertex branch
/// between the spline's two pieces mispredicted about every other vertex. Each vertex's value is
/// the same arithmetic as before, so the field is the same to the bit.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn splat(
    k: &ParticleKernels,
    j: usize,
    (a, b): (IVec3, IVec3),
    origin: Vec3,
    cube: Real,
    base: IVec3,
    out: &mut [Real],
) {
    let (a, b) = (
        (a - base).max(IVec3::ZERO),
        (b - base).min(IVec3::splat(B - 1)),
    );
    if a.x > b.x || a.y > b.y || a.z > b.z {
        return;
    }
    let c = k.center[j];
    let scale = k.volume[j] * k.det[j];
    let gx = |v: Vec3| match &k.g {
        Some(g) => g[j] * v,
        None => v * k.inv_h[j],
    };
    let step = gx(Vec3::new(cube, 0.0, 0.0));
    let (dy, dz) = (gx(Vec3::new(0.0, cube, 0.0)), gx(Vec3::new(0.0, 0.0, cube)));
    // G r at vertex (0, 0, 0) of the block; G r is linear in the vertex index.
    let corner = gx(origin + Vec3::new(base.x as Real, base.y as Real, base.z as Real) * cube - c);
    let bb = step.length_squared();
    let inv_bb = 1.0 / bb;
    const N: usize = B as usize;
    let (ax_lo, ax_hi) = (a.x as Real, b.x as Real);
    for z in a.z..=b.z {
        // The quadratic |a0 + x step|^2 = aa + x (2 ab + x bb) of every row of this z layer
        // and its x interval inside the ellipsoid, for all B rows in one loop the compiler
        // vectorises (the square root and the roundings were most of a row's cost). The same
        // arithmetic, in the same order, as glam's a0 = corner + dy y + dz z, a0.step and
        // a0.a0 per row; rows outside the kernel's range or missing the ellipsoid get an
        // empty interval.
        let zf = z as Real;
        let (mut aa, mut ab) = ([0.0 as Real; N], [0.0 as Real; N]);
        let (mut lo, mut hi) = ([0.0 as Real; N], [0.0 as Real; N]);
        for y in 0..N {
            let yf = y as Real;
            let ax = (corner.x + dy.x * yf) + dz.x * zf;
            let ay = (corner.y + dy.y * yf) + dz.y * zf;
            let az = (corner.z + dy.z * yf) + dz.z * zf;
            ab[y] = (ax * step.x + ay * step.y) + az * step.z;
            aa[y] = (ax * ax + ay * ay) + az * az;
            let disc = ab[y] * ab[y] - bb * (aa[y] - 1.0);
            let root = disc.max(0.0).sqrt();
            let row_in = disc > 0.0 && yf >= a.y as Real && yf <= b.y as Real;
            let l = ceil_f((-ab[y] - root) * inv_bb).max(ax_lo);
            let h = floor_f((-ab[y] + root) * inv_bb).min(ax_hi);
            lo[y] = if row_in { l } else { B as Real };
            hi[y] = if row_in { h } else { -1.0 };
        }
        for y in a.y as usize..=b.y as usize {
            let (lo, hi) = (lo[y], hi[y]);
            if lo > hi {
                continue;
            }
            let (aa, ab) = (aa[y], ab[y]);
            let row = N * (y + N * z as usize);
            let out: &mut [Real; N] = (&mut out[row..row + N])
                .try_into()
                .expect("a row has B vertices");
            for (x, o) in out.iter_mut().enumerate() {
                let xf = x as Real;
                let q2 = aa + xf * (2.0 * ab + xf * bb);
                let w = scale * unit_cubic_branchless(q2.max(0.0).sqrt());
                let inside = xf >= lo && xf <= hi && q2 < 1.0;
                *o += if inside { w } else { 0.0 };
            }
        }
    }
}

/// [`unit_cubic`](crate::surface::anisotropy::unit_cubic) for q >= 0 with both pieces
/// evaluated and one selected (the same arithmetic per piece, so the same values), for
/// vectorised loops.
#[inline(always)]
fn unit_cubic_branchless(q: Real) -> Real {
    const K: Real = 8.0 / std::f64::consts::PI as Real;
    let inner = K * (6.0 * q * q * q - 6.0 * q * q + 1.0);
    let t = 1.0 - q;
    let outer = 2.0 * K * t * t * t;
    if q <= 0.5 {
        inner
    } else if q < 1.0 {
        outer
    } else {
        0.0
    }
}

/// A block coordinate ordered (z, y, x) for sorting.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
struct Key(i32, i32, i32);

impl Key {
    fn of(v: IVec3) -> Self {
        Key(v.z, v.y, v.x)
    }
    fn get(self) -> IVec3 {
        IVec3::new(self.2, self.1, self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::{anisotropy, SurfaceParams};

    /// A jittered lattice block with a free surface on every side, in z-order.
    fn block() -> Vec<Vec3> {
        let mut s = 7u32;
        let mut rnd = move || {
            s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (s >> 8) as Real / (1u32 << 24) as Real - 0.5
        };
        let mut pts = Vec::new();
        for k in 0..8 {
            for j in 0..8 {
                for i in 0..8 {
                    let p = Vec3::new(i as Real, j as Real, k as Real) * 0.02;
                    pts.push(p + Vec3::new(rnd(), rnd(), rnd()) * 0.004);
                }
            }
        }
        let cell = SurfaceParams::default().anisotropy_radius() as Real;
        neighbors::permute(&pts, &neighbors::z_order(&pts, cell))
    }

    /// The AVX2 build of the splatting loop gives the portable build's field to the bit, for
    /// isotropic and anisotropic kernels (the claim in `BlockIndex::sample_block`).
    #[test]
    fn avx2_and_portable_fields_are_identical() {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            for anisotropic in [false, true] {
                let p = SurfaceParams {
                    anisotropic,
                    ..Default::default()
                };
                let k = anisotropy::kernels(&block(), &p);
                let cube = p.cube() as Real;
                let index = BlockIndex::new(&k, cube);
                let (blocks, _) = index.narrow_band(&k);
                assert!(blocks.len() > 8, "the block has a surface band");
                let mut touched = 0;
                for &b in &blocks {
                    let mut kernels = Vec::new();
                    index.overlapping(b, |j| kernels.push(j as u32));
                    let mut portable = vec![0.0; BLOCK_LEN];
                    let mut avx2 = vec![0.0; BLOCK_LEN];
                    index.splat_all(&k, &kernels, b, &mut portable);
                    // SAFETY: AVX2 support was checked above.
                    unsafe { index.splat_all_avx2(&k, &kernels, b, &mut avx2) };
                    assert!(
                        portable
                            .iter()
                            .zip(&avx2)
                            .all(|(a, b)| a.to_bits() == b.to_bits()),
                        "block {b}: the two builds differ"
                    );
                    touched += portable.iter().filter(|&&v| v > 0.0).count();
                }
                assert!(touched > 1000, "the compared blocks hold field values");
            }
        }
    }
}
