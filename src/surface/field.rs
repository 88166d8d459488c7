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
use crate::surface::anisotropy::{unit_cubic, ParticleKernels};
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
        match self.index.get(&b) {
            Some(&k) => {
                let l = v - b * B;
                self.values[k as usize * BLOCK_LEN + (l.x + B * (l.y + B * l.z)) as usize]
            }
            None if self.interior.contains(&b) => INSIDE,
            None => 0.0,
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

    /// Central-difference gradient of phi at vertex `v` (1/m).
    pub fn gradient(&self, v: IVec3) -> Vec3 {
        let d = |a: IVec3| self.at(v + a) - self.at(v - a);
        Vec3::new(d(IVec3::X), d(IVec3::Y), d(IVec3::Z)) * (0.5 / self.cube)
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
    fn overlapping(&self, b: IVec3, f: &mut dyn FnMut(usize)) {
        let (blo, bhi) = (b * B, b * B + IVec3::splat(B - 1));
        let lo = self.origin
            + Vec3::new((b.x * B) as Real, (b.y * B) as Real, (b.z * B) as Real) * self.cube;
        let (qlo, qhi) = (
            lo - Vec3::splat(self.reach),
            lo + Vec3::splat((B - 1) as Real * self.cube + self.reach),
        );
        self.grid.visit_box(qlo, qhi, |s, e| {
            for &j in &self.order[s..e] {
                let (a, c) = self.ranges[j as usize];
                if a.cmple(bhi).all() && c.cmpge(blo).all() {
                    f(j as usize);
                }
            }
        });
    }

    /// Whether any kernel reaches block `b`.
    fn reached(&self, b: IVec3) -> bool {
        let mut hit = false;
        self.overlapping(b, &mut |_| hit = true);
        hit
    }

    /// The field values of block `b` into `out`.
    fn sample_block(&self, k: &ParticleKernels, b: IVec3, out: &mut [Real]) {
        let base = b * B;
        self.overlapping(b, &mut |j| {
            splat(k, j, self.ranges[j], self.origin, self.cube, base, out)
        });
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
        let mut shell: Vec<Key> = surface_blocks
            .par_iter()
            .flat_map_iter(|b| {
                let c = b.get();
                (-1..=1).flat_map(move |z| {
                    (-1..=1)
                        .flat_map(move |y| (-1..=1).map(move |x| Key::of(c + IVec3::new(x, y, z))))
                })
            })
            .filter(|b| surface_blocks.binary_search(b).is_err())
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

/// Adds kernel `j` to the block at vertex `base`: for every (y, z) row, only the x interval inside
/// the ellipsoid |G r| < 1 is evaluated, with |G r|^2 = |a + x b|^2 a quadratic in x.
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
    let inv_h = k.det[j].cbrt();
    let gx = |v: Vec3| match &k.g {
        Some(g) => g[j] * v,
        None => v * inv_h,
    };
    let step = gx(Vec3::new(cube, 0.0, 0.0));
    let (dy, dz) = (gx(Vec3::new(0.0, cube, 0.0)), gx(Vec3::new(0.0, 0.0, cube)));
    // G r at vertex (0, 0, 0) of the block; G r is linear in the vertex index.
    let corner = gx(origin + Vec3::new(base.x as Real, base.y as Real, base.z as Real) * cube - c);
    let bb = step.length_squared();
    let inv_bb = 1.0 / bb;
    for z in a.z..=b.z {
        for y in a.y..=b.y {
            let row = (B * (y + B * z)) as usize;
            let a0 = corner + dy * y as Real + dz * z as Real;
            let (ab, aa) = (a0.dot(step), a0.length_squared());
            let disc = ab * ab - bb * (aa - 1.0);
            if disc <= 0.0 {
                continue;
            }
            let root = disc.sqrt();
            let x_lo = (((-ab - root) * inv_bb).ceil() as i32).max(a.x);
            let x_hi = (((-ab + root) * inv_bb).floor() as i32).min(b.x);
            for x in x_lo..=x_hi {
                let xf = x as Real;
                let q2 = aa + xf * (2.0 * ab + xf * bb);
                if q2 < 1.0 {
                    out[row + x as usize] += scale * unit_cubic(q2.max(0.0).sqrt());
                }
            }
        }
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
