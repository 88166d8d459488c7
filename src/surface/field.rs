//! The scalar field phi(x) = sum_j V_j W(x - x_bar_j, G_j) on a sparse grid.
//!
//! The grid is a set of dense blocks of 8^3 vertices (cube size c), allocated only where some
//! particle's kernel support reaches (plus one cube), so memory and time follow the particles,
//! never the domain's bounding box: a thin sheet across a big tank allocates a sheet of blocks.
//! Vertices outside every block have phi = 0. Each block gathers the particles whose support
//! overlaps it (found by sorting (block, particle) pairs), in particle order, so the field is
//! identical at any thread count.

use crate::surface::anisotropy::{unit_cubic, Kernels};
use crate::{Real, Vec3};
use glam::IVec3;
use rayon::prelude::*;
use rustc_hash::FxHashMap;

/// Vertices per block edge.
pub const B: i32 = 8;
/// Vertices per block.
pub const BLOCK_LEN: usize = (B * B * B) as usize;

/// The sampled field.
pub struct Field {
    /// Position of vertex (0, 0, 0) (m).
    pub origin: Vec3,
    /// Cube size c (m).
    pub cube: Real,
    /// Block coordinates, sorted.
    pub blocks: Vec<IVec3>,
    /// Field values, `BLOCK_LEN` per block, x fastest.
    pub values: Vec<Real>,
    index: FxHashMap<IVec3, u32>,
}

impl Field {
    /// Field value at global vertex `v` (0 outside every block).
    #[inline]
    pub fn at(&self, v: IVec3) -> Real {
        let b = v.div_euclid(IVec3::splat(B));
        match self.index.get(&b) {
            Some(&k) => {
                let l = v - b * B;
                self.values[k as usize * BLOCK_LEN + (l.x + B * (l.y + B * l.z)) as usize]
            }
            None => 0.0,
        }
    }

    /// World position of global vertex `v` (m).
    #[inline]
    pub fn position(&self, v: IVec3) -> Vec3 {
        self.origin + Vec3::new(v.x as Real, v.y as Real, v.z as Real) * self.cube
    }

    /// Values of block `k`.
    pub fn block(&self, k: usize) -> &[Real] {
        &self.values[k * BLOCK_LEN..(k + 1) * BLOCK_LEN]
    }

    /// Bytes held by the field.
    pub fn memory(&self) -> usize {
        self.values.len() * std::mem::size_of::<Real>() + self.blocks.len() * 32
    }

    /// Central-difference gradient of phi at vertex `v` (1/m).
    pub fn gradient(&self, v: IVec3) -> Vec3 {
        let d = |a: IVec3| self.at(v + a) - self.at(v - a);
        Vec3::new(d(IVec3::X), d(IVec3::Y), d(IVec3::Z)) * (0.5 / self.cube)
    }
}

/// Vertex range [lo, hi] covered by kernel `j`, expanded by one cube.
fn vertex_range(k: &Kernels, j: usize, origin: Vec3, cube: Real) -> (IVec3, IVec3) {
    let lo = ((k.center[j] - k.extent[j] - origin) / cube).floor();
    let hi = ((k.center[j] + k.extent[j] - origin) / cube).ceil();
    (
        IVec3::new(lo.x as i32, lo.y as i32, lo.z as i32) - 1,
        IVec3::new(hi.x as i32, hi.y as i32, hi.z as i32) + 1,
    )
}

/// Samples the field of `kernels` on a grid of cube size `cube` (m).
pub fn sample(k: &Kernels, cube: Real) -> Field {
    let n = k.center.len();
    let lo = (0..n)
        .map(|j| k.center[j] - k.extent[j])
        .fold(Vec3::splat(Real::MAX), |a, b| a.min(b));
    // Align the grid to multiples of the cube size so that the same particles give the same grid.
    let origin = (lo / cube).floor() * cube - Vec3::splat(2.0 * B as Real * cube);
    // (block, particle) pairs for every block a kernel reaches.
    let mut pairs: Vec<(IVec3Key, u32)> = (0..n)
        .into_par_iter()
        .flat_map_iter(|j| {
            let (a, b) = vertex_range(k, j, origin, cube);
            let (ba, bb) = (a.div_euclid(IVec3::splat(B)), b.div_euclid(IVec3::splat(B)));
            let mut out = Vec::new();
            for z in ba.z..=bb.z {
                for y in ba.y..=bb.y {
                    for x in ba.x..=bb.x {
                        out.push((IVec3Key::new(IVec3::new(x, y, z)), j as u32));
                    }
                }
            }
            out
        })
        .collect();
    pairs.par_sort_unstable();
    let mut starts = Vec::new();
    for (i, p) in pairs.iter().enumerate() {
        if i == 0 || pairs[i - 1].0 != p.0 {
            starts.push(i);
        }
    }
    starts.push(pairs.len());
    let blocks: Vec<IVec3> = starts[..starts.len() - 1]
        .iter()
        .map(|&s| pairs[s].0.get())
        .collect();
    let mut values = vec![0.0 as Real; blocks.len() * BLOCK_LEN];
    values
        .par_chunks_mut(BLOCK_LEN)
        .enumerate()
        .for_each(|(bi, out)| {
            let base = blocks[bi] * B;
            for &(_, j) in &pairs[starts[bi]..starts[bi + 1]] {
                let j = j as usize;
                let (a, b) = vertex_range(k, j, origin, cube);
                let (a, b) = (
                    (a - base).max(IVec3::ZERO),
                    (b - base).min(IVec3::splat(B - 1)),
                );
                let c = k.center[j];
                let scale = k.volume[j] * k.det[j];
                let inv_h = k.det[j].cbrt();
                for z in a.z..=b.z {
                    for y in a.y..=b.y {
                        let row = (B * (y + B * z)) as usize;
                        for x in a.x..=b.x {
                            let p = origin
                                + Vec3::new(
                                    (base.x + x) as Real,
                                    (base.y + y) as Real,
                                    (base.z + z) as Real,
                                ) * cube;
                            let r = p - c;
                            let q = match &k.g {
                                Some(g) => (g[j] * r).length(),
                                None => r.length() * inv_h,
                            };
                            if q < 1.0 {
                                out[row + x as usize] += scale * unit_cubic(q);
                            }
                        }
                    }
                }
            }
        });
    let index = blocks
        .iter()
        .enumerate()
        .map(|(i, &b)| (b, i as u32))
        .collect();
    Field {
        origin,
        cube,
        blocks,
        values,
        index,
    }
}

/// A block coordinate ordered in z-order-like fashion (z, y, x) for sorting.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
struct IVec3Key(i32, i32, i32);

impl IVec3Key {
    fn new(v: IVec3) -> Self {
        Self(v.z, v.y, v.x)
    }
    fn get(self) -> IVec3 {
        IVec3::new(self.2, self.1, self.0)
    }
}
