//! Marching cubes by contour tracing on the cube faces, with the asymptotic decider on ambiguous
//! faces (Nielson & Hamann 1991).
//!
//! Instead of a 256-case triangle table, each cube's iso-contour is built from its faces: on every
//! face the crossing points are joined into directed segments that run along the boundary of the
//! inside region (value > iso), counter-clockwise as seen from outside the cube; a face with four
//! crossings joins them through or around its saddle according to the bilinear saddle value, which
//! both cubes sharing the face compute from the same four numbers. Segments chain into closed loops
//! (each crossing is the end of one segment and the start of the next), and each loop is
//! triangulated: as a fan, or around its centroid when the loop passes the same face twice (the
//! only case where a fan diagonal could coincide with a neighbouring cube's edge).
//!
//! Hence, by construction: every mesh edge on a cube face is shared by exactly the two cubes of
//! that face and every fan or centroid edge by two triangles of one cube, so the mesh is closed
//! and edge-manifold wherever the field is sampled; loops are oriented, so the mesh is
//! consistently oriented, with normals pointing out of the fluid (towards decreasing field).
//! Crossing points are kept at least 1 % of a cube from the cube corners, so no triangle is
//! degenerate.

use crate::surface::field::{BlockValues, Field, B, BLOCK_LEN};
use crate::{Real, Vec3};
use glam::IVec3;
use rayon::prelude::*;

/// Corner offsets, corner index c = x + 2y + 4z.
const CORNER: [IVec3; 8] = [
    IVec3::new(0, 0, 0),
    IVec3::new(1, 0, 0),
    IVec3::new(0, 1, 0),
    IVec3::new(1, 1, 0),
    IVec3::new(0, 0, 1),
    IVec3::new(1, 0, 1),
    IVec3::new(0, 1, 1),
    IVec3::new(1, 1, 1),
];

/// The four corners of each face, counter-clockwise seen from outside the cube.
const FACES: [[usize; 4]; 6] = [
    [0, 4, 6, 2],
    [1, 3, 7, 5],
    [0, 1, 5, 4],
    [2, 6, 7, 3],
    [0, 2, 3, 1],
    [4, 5, 7, 6],
];

/// Index (0..12) of the cube edge between corners `a` and `b` (adjacent).
fn edge_of(a: usize, b: usize) -> usize {
    let (lo, hi) = (a.min(b), a.max(b));
    let axis = (lo ^ hi).trailing_zeros() as usize; // 0 = x, 1 = y, 2 = z
                                                    // The four edges along an axis are told apart by the other two bits of the lower corner.
    let others = match axis {
        0 => (lo >> 1) & 3,
        1 => (lo & 1) | ((lo >> 2) << 1),
        _ => lo & 3,
    };
    axis * 4 + others
}

/// Lower corner and axis of each of the 12 edges.
fn edge_geometry() -> [(usize, usize); 12] {
    let mut out = [(0, 0); 12];
    for a in 0..8 {
        for axis in 0..3 {
            if a & (1 << axis) == 0 {
                out[edge_of(a, a | (1 << axis))] = (a, axis);
            }
        }
    }
    out
}

/// A mesh vertex before numbering: a crossing on a grid edge, or a loop centroid.
pub type VertexKey = u64;
const CENTROID: u64 = 1 << 63;

/// Key of the crossing on the grid edge from global vertex `v` along `axis`.
#[inline]
pub fn edge_key(v: IVec3, axis: usize) -> VertexKey {
    ((v.x as u64) << 42) | ((v.y as u64) << 22) | ((v.z as u64) << 2) | axis as u64
}

/// Global vertex and axis of an edge key.
#[inline]
pub fn decode_edge(k: VertexKey) -> (IVec3, usize) {
    let m = (1u64 << 20) - 1;
    (
        IVec3::new(
            ((k >> 42) & m) as i32,
            ((k >> 22) & m) as i32,
            ((k >> 2) & m) as i32,
        ),
        (k & 3) as usize,
    )
}

/// Triangles of one block, in keys, plus its centroid vertices (key, position, loop keys).
#[derive(Default)]
pub struct BlockMesh {
    /// Triangles as vertex keys, outward winding.
    pub triangles: Vec<[VertexKey; 3]>,
    /// Centroid vertices: key, position (m) and the crossing keys of their loop.
    pub centroids: Vec<(VertexKey, Vec3, Vec<VertexKey>)>,
}

/// Crossing parameter along an edge from value `a` to `b` at `iso`, kept 1 % from the ends.
#[inline]
pub fn crossing(a: Real, b: Real, iso: Real) -> Real {
    ((iso - a) / (b - a)).clamp(0.01, 0.99)
}

/// Contours every cube whose lower corner lies in a block of `field`.
pub fn contour(field: &Field, iso: Real) -> Vec<BlockMesh> {
    let edges = edge_geometry();
    (0..field.blocks.len())
        .into_par_iter()
        .map(|bi| {
            let base = field.blocks[bi] * B;
            // Values of the block's vertices and of the +1 layer of its neighbours.
            const N: i32 = B + 1;
            let mut v = [0.0 as Real; (N * N * N) as usize];
            // The block itself and its seven neighbours on the + sides, each looked up once:
            // index (dx + 2 dy + 4 dz) for the offset (dx, dy, dz).
            let around: [BlockValues; 8] =
                std::array::from_fn(|c| field.block_values(field.blocks[bi] + CORNER[c]));
            debug_assert_eq!(field.block(bi).len(), BLOCK_LEN);
            for z in 0..N {
                for y in 0..N {
                    for x in 0..N {
                        let (dx, dy, dz) = ((x / B) as usize, (y / B) as usize, (z / B) as usize);
                        let local = (x % B) + B * ((y % B) + B * (z % B));
                        v[(x + N * (y + N * z)) as usize] =
                            around[dx + 2 * dy + 4 * dz].get(local as usize);
                    }
                }
            }
            // Inside bits per (y, z) row of the 9^3 values: bit x is v > iso. A run of cubes
            // along x whose four corner rows are all inside or all outside has no crossing, and
            // most rows of a block are such runs.
            let mut rows = [0u16; (N * N) as usize];
            for (r, m) in rows.iter_mut().enumerate() {
                let vals = &v[r * N as usize..(r + 1) * N as usize];
                *m = vals
                    .iter()
                    .enumerate()
                    .fold(0, |m, (x, &a)| m | (((a > iso) as u16) << x));
            }
            const FULL: u16 = (1 << N) - 1;
            let mut out = BlockMesh::default();
            for z in 0..B {
                for y in 0..B {
                    let r = |dy: i32, dz: i32| rows[((y + dy) + N * (z + dz)) as usize];
                    let corners = [r(0, 0), r(1, 0), r(0, 1), r(1, 1)];
                    let all = corners.iter().fold(FULL, |a, &m| a & m);
                    let any = corners.iter().fold(0, |a, &m| a | m);
                    if all == FULL || any == 0 {
                        continue;
                    }
                    for x in 0..B {
                        let pair = |m: u16| (m >> x) & 3;
                        if corners.iter().all(|&m| pair(m) == 3)
                            || corners.iter().all(|&m| pair(m) == 0)
                        {
                            continue;
                        }
                        let at = |c: usize| {
                            let o = CORNER[c];
                            v[((x + o.x) + N * ((y + o.y) + N * (z + o.z))) as usize]
                        };
                        let vals: [Real; 8] = std::array::from_fn(at);
                        let inside = vals.map(|a| a > iso);
                        cube(
                            base + IVec3::new(x, y, z),
                            &vals,
                            &inside,
                            iso,
                            &edges,
                            field,
                            &mut out,
                        );
                    }
                }
            }
            out
        })
        .collect()
}

/// Contour of one cube with lower corner at global vertex `g`.
#[allow(clippy::too_many_arguments)]
fn cube(
    g: IVec3,
    vals: &[Real; 8],
    inside: &[bool; 8],
    iso: Real,
    edges: &[(usize, usize); 12],
    field: &Field,
    out: &mut BlockMesh,
) {
    // next[e] = edge where the segment leaving crossing e ends; face[e] = its face.
    let mut next = [usize::MAX; 12];
    let mut seg_face = [usize::MAX; 12];
    for (f, q) in FACES.iter().enumerate() {
        let mut exits = [0usize; 2];
        let mut entries = [0usize; 2];
        let (mut ne, mut nn) = (0, 0);
        let mut exit_pos = [0usize; 2];
        let mut entry_pos = [0usize; 2];
        for k in 0..4 {
            let (a, b) = (q[k], q[(k + 1) % 4]);
            if inside[a] && !inside[b] {
                exits[ne] = edge_of(a, b);
                exit_pos[ne] = k;
                ne += 1;
            } else if !inside[a] && inside[b] {
                entries[nn] = edge_of(a, b);
                entry_pos[nn] = k;
                nn += 1;
            }
        }
        match ne {
            0 => {}
            1 => {
                next[exits[0]] = entries[0];
                seg_face[exits[0]] = f;
            }
            _ => {
                // Four crossings: inside corners q[k] and q[k+2] are joined through the face when
                // the bilinear saddle lies inside.
                let r = |c: usize| vals[q[c]] - iso;
                let connected =
                    (r(0) * r(2) - r(1) * r(3) > 0.0) == (r(0) + r(2) - r(1) - r(3) > 0.0);
                for i in 0..2 {
                    // Entries in CCW order after (connected) or before (separated) this exit.
                    let k = exit_pos[i];
                    let target = (0..2)
                        .min_by_key(|&m| {
                            let d = (entry_pos[m] + 4 - k) % 4;
                            if connected {
                                d
                            } else {
                                4 - d
                            }
                        })
                        .expect("two entries");
                    next[exits[i]] = entries[target];
                    seg_face[exits[i]] = f;
                }
            }
        }
    }
    let key = |e: usize| {
        let (c, axis) = edges[e];
        edge_key(g + CORNER[c], axis)
    };
    let mut seen = [false; 12];
    let mut loop_index = 0u64;
    for start in 0..12 {
        if next[start] == usize::MAX || seen[start] {
            continue;
        }
        let mut ring = Vec::with_capacity(8);
        let mut faces_used = 0u8;
        let mut twice = false;
        let mut e = start;
        while !seen[e] {
            seen[e] = true;
            ring.push(e);
            let bit = 1u8 << seg_face[e];
            twice |= faces_used & bit != 0;
            faces_used |= bit;
            e = next[e];
        }
        debug_assert_eq!(e, start, "contour segments must close into loops");
        // Reverse the loop so that the triangle winding points out of the fluid.
        let keys: Vec<VertexKey> = ring.iter().rev().map(|&e| key(e)).collect();
        if keys.len() == 3 {
            out.triangles.push([keys[0], keys[1], keys[2]]);
        } else if !twice {
            for i in 1..keys.len() - 1 {
                out.triangles.push([keys[0], keys[i], keys[i + 1]]);
            }
        } else {
            let cube_id = ((g.x as u64) << 42) | ((g.y as u64) << 22) | ((g.z as u64) << 2);
            let ck = CENTROID | cube_id | loop_index;
            let mut c = Vec3::ZERO;
            for &e in &ring {
                let (corner, axis) = edges[e];
                let a = g + CORNER[corner];
                let b = a + IVec3::AXES[axis];
                let t = crossing(vals[corner], vals[corner | (1 << axis)], iso);
                c += field.position(a).lerp(field.position(b), t);
            }
            c /= ring.len() as Real;
            for i in 0..keys.len() {
                out.triangles
                    .push([ck, keys[i], keys[(i + 1) % keys.len()]]);
            }
            out.centroids.push((ck, c, keys));
        }
        loop_index += 1;
    }
}
