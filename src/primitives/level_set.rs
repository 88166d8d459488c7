//! The zero level set of a sparse narrow-band signed distance grid (a VDB obstacle) as a closed
//! triangle mesh, by marching tetrahedra.
//!
//! Every cube of eight active voxels is split into six tetrahedra around its main diagonal
//! (the same split in every cube, so faces match), and each tetrahedron whose corners change
//! sign contributes one or two triangles. Vertices sit on grid edges and are shared between
//! neighbouring cells, so a level set that closes inside its band gives a closed mesh. Written
//! by hand: it is thirty lines, and the solid needs a mesh for the same sampler and inside test
//! that OBJ obstacles use.

use crate::primitives::tri_mesh::TriMesh;
use glam::{DVec3, IVec3};
use rustc_hash::FxHashMap;

/// Offset of cube corner `k` (bit 0: x, bit 1: y, bit 2: z).
fn corner(k: usize) -> IVec3 {
    IVec3::new((k & 1) as i32, ((k >> 1) & 1) as i32, (k >> 2) as i32)
}

/// Six tetrahedra sharing the diagonal 0-7 (Kuhn triangulation).
const TETS: [[usize; 4]; 6] = [
    [0, 7, 1, 3],
    [0, 7, 3, 2],
    [0, 7, 2, 6],
    [0, 7, 6, 4],
    [0, 7, 4, 5],
    [0, 7, 5, 1],
];

/// The surface value = 0 of the voxels (index, signed distance in m; negative inside), with
/// voxel centres at `translation + voxel_size * index` (m). Triangles face the positive side.
pub fn zero_surface(voxels: &[([i32; 3], f32)], voxel_size: f64, translation: [f64; 3]) -> TriMesh {
    // A value of exactly zero would put the vertices of several edges at the same corner and
    // pinch the surface there; moving it a millionth of a voxel outwards keeps them apart.
    let eps = (1e-6 * voxel_size) as f32;
    let values: FxHashMap<IVec3, f32> = voxels
        .iter()
        .map(|&(i, v)| (IVec3::from_array(i), if v == 0.0 { eps } else { v }))
        .collect();
    let origin = DVec3::from_array(translation);
    let world = |i: IVec3| origin + i.as_dvec3() * voxel_size;
    let mut cells: Vec<IVec3> = values.keys().copied().collect();
    cells.sort_unstable_by_key(|c| (c.z, c.y, c.x));
    let mut mesh = TriMesh::default();
    let mut on_edge: FxHashMap<(IVec3, IVec3), u32> = FxHashMap::default();
    for c in cells {
        let mut v = [0f32; 8];
        let mut complete = true;
        for (k, value) in v.iter_mut().enumerate() {
            match values.get(&(c + corner(k))) {
                Some(&x) => *value = x,
                None => {
                    complete = false;
                    break;
                }
            }
        }
        if !complete {
            continue;
        }
        for tet in TETS {
            let inside: Vec<usize> = tet.iter().copied().filter(|&k| v[k] < 0.0).collect();
            let outside: Vec<usize> = tet.iter().copied().filter(|&k| v[k] >= 0.0).collect();
            if inside.is_empty() || outside.is_empty() {
                continue;
            }
            let mut vertex = |a: usize, b: usize| {
                let (ia, ib) = (c + corner(a), c + corner(b));
                let key = if (ia.z, ia.y, ia.x) < (ib.z, ib.y, ib.x) {
                    (ia, ib)
                } else {
                    (ib, ia)
                };
                *on_edge.entry(key).or_insert_with(|| {
                    let t = (v[a] / (v[a] - v[b])) as f64;
                    mesh.vertices.push(world(ia).lerp(world(ib), t));
                    mesh.vertices.len() as u32 - 1
                })
            };
            let polygon: Vec<u32> = match (inside.len(), outside.len()) {
                (1, 3) => outside.iter().map(|&o| vertex(inside[0], o)).collect(),
                (3, 1) => inside.iter().map(|&i| vertex(i, outside[0])).collect(),
                _ => vec![
                    vertex(inside[0], outside[0]),
                    vertex(inside[0], outside[1]),
                    vertex(inside[1], outside[1]),
                    vertex(inside[1], outside[0]),
                ],
            };
            // Orient towards the positive (outside) corners.
            let centroid = |ks: &[usize]| {
                ks.iter().map(|&k| world(c + corner(k))).sum::<DVec3>() / ks.len() as f64
            };
            let up = centroid(&outside) - centroid(&inside);
            for k in 1..polygon.len() - 1 {
                let mut tri = [polygon[0], polygon[k], polygon[k + 1]];
                let [a, b, cc] = tri.map(|i| mesh.vertices[i as usize]);
                if (b - a).cross(cc - a).dot(up) < 0.0 {
                    tri.swap(1, 2);
                }
                mesh.triangles.push(tri);
            }
        }
    }
    mesh
}
