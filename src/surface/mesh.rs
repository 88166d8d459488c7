//! Triangle meshes: assembly from the per-block contours, vertex normals from the field
//! gradient, optional Taubin smoothing and removal of tiny blobs, and the checks the tests and
//! `--check` use (closed, edge-manifold, consistently oriented, enclosed volume).

use crate::surface::field::Field;
use crate::surface::marching_cubes::{crossing, decode_edge, BlockMesh, VertexKey};
use crate::{Real, Vec3};
use glam::IVec3;
use rayon::prelude::*;
use rustc_hash::FxHashMap;

/// An indexed triangle mesh (m), counter-clockwise seen from outside.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SurfaceMesh {
    /// Vertex positions (m).
    pub vertices: Vec<[f32; 3]>,
    /// Unit vertex normals pointing out of the fluid (empty when not computed).
    pub normals: Vec<[f32; 3]>,
    /// Triangles as vertex indices.
    pub triangles: Vec<[u32; 3]>,
    /// Velocity, speed and vorticity per vertex, when asked for; computed last, after any
    /// smoothing and cleanup, for the final vertices.
    pub attributes: Option<crate::surface::attributes::VertexAttributes>,
}

/// Numbers the vertex keys of all blocks, places the vertices on their grid edges and, with
/// `normals`, gives each the outward normal -grad(phi)/|grad(phi)| interpolated along its edge.
pub fn assemble(field: &Field, iso: Real, blocks: Vec<BlockMesh>, normals: bool) -> SurfaceMesh {
    // Each block's vertex keys sorted and deduplicated in parallel first: a vertex is shared by
    // about six triangles, so the global sort then sees a sixth of the keys.
    let mut keys: Vec<VertexKey> = blocks
        .par_iter()
        .flat_map_iter(|b| {
            let mut own: Vec<VertexKey> = b.triangles.iter().flatten().copied().collect();
            own.sort_unstable();
            own.dedup();
            own
        })
        .collect();
    keys.par_sort_unstable();
    keys.dedup();
    let mut index: FxHashMap<VertexKey, u32> =
        FxHashMap::with_capacity_and_hasher(keys.len(), Default::default());
    index.extend(keys.iter().enumerate().map(|(i, &k)| (k, i as u32)));
    let centroids: FxHashMap<VertexKey, (Vec3, Vec<VertexKey>)> = blocks
        .iter()
        .flat_map(|b| b.centroids.iter().map(|(k, p, l)| (*k, (*p, l.clone()))))
        .collect();
    let edge_vertex = |k: VertexKey| -> (Vec3, Vec3) {
        let (v, axis) = decode_edge(k);
        let w = v + IVec3::AXES[axis];
        let t = crossing(field.at(v), field.at(w), iso);
        let p = field.position(v).lerp(field.position(w), t);
        let n = if normals {
            -(field.gradient(v).lerp(field.gradient(w), t))
        } else {
            Vec3::ZERO
        };
        (p, n)
    };
    let placed: Vec<(Vec3, Vec3)> = keys
        .par_iter()
        .map(|&k| match centroids.get(&k) {
            Some((p, ring)) => {
                let n = if normals {
                    ring.iter()
                        .map(|&e| edge_vertex(e).1)
                        .fold(Vec3::ZERO, |a, b| a + b)
                } else {
                    Vec3::ZERO
                };
                (*p, n)
            }
            None => edge_vertex(k),
        })
        .collect();
    let mut mesh = SurfaceMesh {
        vertices: placed
            .iter()
            .map(|(p, _)| [p.x as f32, p.y as f32, p.z as f32])
            .collect(),
        normals: Vec::new(),
        triangles: blocks
            .par_iter()
            .flat_map_iter(|b| b.triangles.iter().map(|t| t.map(|k| index[&k])))
            .collect(),
        attributes: None,
    };
    if normals {
        mesh.normals = placed
            .iter()
            .map(|(_, n)| unit(n.to_array().map(|c| c as f32)))
            .collect();
    }
    mesh
}

fn unit(n: [f32; 3]) -> [f32; 3] {
    let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    if l > 0.0 {
        [n[0] / l, n[1] / l, n[2] / l]
    } else {
        [0.0, 0.0, 1.0]
    }
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f64; 3] {
    [
        (a[0] - b[0]) as f64,
        (a[1] - b[1]) as f64,
        (a[2] - b[2]) as f64,
    ]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Result of [`SurfaceMesh::check`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MeshReport {
    /// Edges used by one triangle only (holes).
    pub boundary_edges: usize,
    /// Edges used by more than two triangles.
    pub non_manifold_edges: usize,
    /// Edges whose two triangles run them in the same direction (inconsistent orientation).
    pub misoriented_edges: usize,
    /// Triangles with zero area.
    pub degenerate_triangles: usize,
    /// Enclosed volume by the divergence theorem (m^3); positive for outward orientation.
    pub volume: f64,
    /// Connected components.
    pub components: usize,
}

impl MeshReport {
    /// Closed, edge-manifold, consistently oriented, no degenerate triangle.
    pub fn is_watertight(&self) -> bool {
        self.boundary_edges == 0
            && self.non_manifold_edges == 0
            && self.misoriented_edges == 0
            && self.degenerate_triangles == 0
    }
}

impl SurfaceMesh {
    /// Topology and volume of the mesh.
    pub fn check(&self) -> MeshReport {
        let mut r = MeshReport::default();
        // Directed edge counts per undirected edge: (a->b with a<b, b->a).
        let mut edges: FxHashMap<(u32, u32), (u32, u32)> = FxHashMap::default();
        for t in &self.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                let e = edges.entry((a.min(b), a.max(b))).or_insert((0, 0));
                if a < b {
                    e.0 += 1;
                } else {
                    e.1 += 1;
                }
            }
            let (p0, p1, p2) = (
                self.vertices[t[0] as usize],
                self.vertices[t[1] as usize],
                self.vertices[t[2] as usize],
            );
            let c = cross(sub(p1, p0), sub(p2, p0));
            if c[0] == 0.0 && c[1] == 0.0 && c[2] == 0.0 {
                r.degenerate_triangles += 1;
            }
            let p = [p0[0] as f64, p0[1] as f64, p0[2] as f64];
            let q = cross(
                [p1[0] as f64, p1[1] as f64, p1[2] as f64],
                [p2[0] as f64, p2[1] as f64, p2[2] as f64],
            );
            r.volume += (p[0] * q[0] + p[1] * q[1] + p[2] * q[2]) / 6.0;
        }
        for &(f, b) in edges.values() {
            match f + b {
                1 => r.boundary_edges += 1,
                2 if f != 1 => r.misoriented_edges += 1,
                2 => {}
                _ => r.non_manifold_edges += 1,
            }
        }
        r.components = self.components().1;
        r
    }

    /// Component label of every triangle and the number of components (union-find over shared
    /// vertices).
    fn components(&self) -> (Vec<u32>, usize) {
        let mut parent: Vec<u32> = (0..self.vertices.len() as u32).collect();
        fn find(p: &mut [u32], mut x: u32) -> u32 {
            while p[x as usize] != x {
                p[x as usize] = p[p[x as usize] as usize];
                x = p[x as usize];
            }
            x
        }
        for t in &self.triangles {
            let a = find(&mut parent, t[0]);
            for &v in &t[1..] {
                let b = find(&mut parent, v);
                if a != b {
                    parent[b as usize] = a;
                }
            }
        }
        let mut label = FxHashMap::default();
        let labels: Vec<u32> = self
            .triangles
            .iter()
            .map(|t| {
                let root = find(&mut parent, t[0]);
                let n = label.len() as u32;
                *label.entry(root).or_insert(n)
            })
            .collect();
        (labels, label.len())
    }

    /// Removes connected components with fewer than `min_triangles` triangles (isolated droplets
    /// below the size the user cares about); closed components stay closed.
    pub fn remove_small_components(&mut self, min_triangles: usize) {
        if min_triangles == 0 || self.triangles.is_empty() {
            return;
        }
        let (labels, n) = self.components();
        let mut size = vec![0usize; n];
        for &l in &labels {
            size[l as usize] += 1;
        }
        let keep: Vec<[u32; 3]> = self
            .triangles
            .iter()
            .zip(&labels)
            .filter(|(_, &l)| size[l as usize] >= min_triangles)
            .map(|(t, _)| *t)
            .collect();
        self.triangles = keep;
        self.compact();
    }

    /// Drops unreferenced vertices.
    fn compact(&mut self) {
        let mut map = vec![u32::MAX; self.vertices.len()];
        let mut vertices = Vec::new();
        let mut normals = Vec::new();
        for t in &mut self.triangles {
            for v in t.iter_mut() {
                if map[*v as usize] == u32::MAX {
                    map[*v as usize] = vertices.len() as u32;
                    vertices.push(self.vertices[*v as usize]);
                    if !self.normals.is_empty() {
                        normals.push(self.normals[*v as usize]);
                    }
                }
                *v = map[*v as usize];
            }
        }
        self.vertices = vertices;
        self.normals = normals;
    }

    /// Taubin smoothing (lambda = 0.5, mu = -0.53) with the uniform Laplacian, `iterations`
    /// times: removes staircase noise without shrinking the mesh like plain Laplacian smoothing.
    /// Normals, if present, are recomputed from the smoothed faces.
    pub fn taubin_smooth(&mut self, iterations: usize) {
        if iterations == 0 {
            return;
        }
        let n = self.vertices.len();
        let mut adj: Vec<Vec<u32>> = vec![Vec::new(); n];
        for t in &self.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                adj[a as usize].push(b);
                adj[b as usize].push(a);
            }
        }
        for a in adj.iter_mut() {
            a.sort_unstable();
            a.dedup();
        }
        for _ in 0..iterations {
            for factor in [0.5f32, -0.53] {
                let old = self.vertices.clone();
                self.vertices.par_iter_mut().enumerate().for_each(|(i, p)| {
                    if adj[i].is_empty() {
                        return;
                    }
                    let mut c = [0.0f32; 3];
                    for &j in &adj[i] {
                        for k in 0..3 {
                            c[k] += old[j as usize][k];
                        }
                    }
                    for k in 0..3 {
                        p[k] += factor * (c[k] / adj[i].len() as f32 - old[i][k]);
                    }
                });
            }
        }
        if !self.normals.is_empty() {
            self.normals = self.face_normals_at_vertices();
        }
    }

    /// Area-weighted vertex normals from the faces.
    pub fn face_normals_at_vertices(&self) -> Vec<[f32; 3]> {
        let mut acc = vec![[0.0f64; 3]; self.vertices.len()];
        for t in &self.triangles {
            let c = cross(
                sub(self.vertices[t[1] as usize], self.vertices[t[0] as usize]),
                sub(self.vertices[t[2] as usize], self.vertices[t[0] as usize]),
            );
            for &v in t {
                for k in 0..3 {
                    acc[v as usize][k] += c[k];
                }
            }
        }
        acc.into_iter()
            .map(|a| unit([a[0] as f32, a[1] as f32, a[2] as f32]))
            .collect()
    }
}
