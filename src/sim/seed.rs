//! Seeding fluid blocks on a cubic lattice of spacing 2r.
//!
//! A block's lattice starts one radius inside its minimum corner, so that a box of fluid holds
//! exactly its volume (each particle owns a (2r)^3 cube). Sites closer than one radius to a solid
//! surface, or inside a solid, are dropped: fluid declared flush against a wall starts one radius
//! from it, and the boundary particles sit behind the surface at the calm distance (see
//! `boundary::calm_wall_distance`), so the first step is at rest density. Sites already covered by
//! an earlier block are skipped.

use crate::scene::FluidBlock;
use crate::sim::solids::solid_mesh::SolidMesh;
use crate::{vec3, Vec3};
use std::sync::Arc;

/// Positions and velocities of the seeded particles, block by block. `meshes[b]` is the loaded
/// mesh of a `shape = "mesh"` block; `solid_distance(x)` is the signed distance (m) from `x` to
/// the nearest solid, positive on the fluid side.
pub fn seed(
    blocks: &[FluidBlock],
    meshes: &[Option<Arc<SolidMesh>>],
    solid_distance: &dyn Fn(Vec3) -> f64,
    r: f64,
) -> (Vec<Vec3>, Vec<Vec3>, Vec<usize>) {
    let in_block = |b: usize, p: [f64; 3]| match &meshes[b] {
        Some(m) => m.signed_distance(glam::DVec3::from_array(p)) <= 0.0,
        None => inside(&blocks[b], p),
    };
    let mut x = Vec::new();
    let mut v = Vec::new();
    let mut per_block = Vec::with_capacity(blocks.len());
    let d = 2.0 * r;
    for (b, block) in blocks.iter().enumerate() {
        let (min, max, vel) = match block {
            FluidBlock::Box(f) => (f.min, f.max, f.velocity),
            FluidBlock::Sphere(f) => (
                f.center.map(|c| c - f.radius),
                f.center.map(|c| c + f.radius),
                f.velocity,
            ),
            FluidBlock::Mesh(f) => {
                let (lo, hi) = meshes[b].as_ref().expect("mesh blocks are loaded").bounds();
                (lo.to_array(), hi.to_array(), f.velocity)
            }
        };
        let n = [0, 1, 2].map(|k| (((max[k] - min[k]) / d) + 1e-6).floor() as usize);
        let before = x.len();
        for k in 0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    let p = [
                        min[0] + r + d * i as f64,
                        min[1] + r + d * j as f64,
                        min[2] + r + d * k as f64,
                    ];
                    if !in_block(b, p) || (0..b).any(|e| in_block(e, p)) {
                        continue;
                    }
                    let pv = vec3(p);
                    // A site of a block declared flush against a wall lies exactly r from it;
                    // its single-precision position can sit up to ~1e-5 r closer at fine
                    // resolutions (r = 2.5 mm at 0.2 m from the origin lost a whole layer with
                    // 1e-6 of slack). 1e-3 r keeps those sites and still drops any that overlap.
                    if solid_distance(pv) < r * (1.0 - 1e-3) {
                        continue;
                    }
                    x.push(pv);
                    v.push(vec3(vel));
                }
            }
        }
        per_block.push(x.len() - before);
    }
    (x, v, per_block)
}

fn inside(block: &FluidBlock, p: [f64; 3]) -> bool {
    match block {
        FluidBlock::Mesh(_) => unreachable!("mesh blocks are tested against their mesh"),
        FluidBlock::Box(f) => (0..3).all(|k| p[k] >= f.min[k] && p[k] <= f.max[k]),
        FluidBlock::Sphere(f) => {
            (0..3).map(|k| (p[k] - f.center[k]).powi(2)).sum::<f64>() <= f.radius * f.radius
        }
    }
}
