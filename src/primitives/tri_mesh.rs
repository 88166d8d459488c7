//! Triangle meshes in metres: the type OBJ and VDB files load into and solids are built from,
//! with the checks a solid's surface must pass (closed, outward) and its closed shells.

use glam::{DAffine3, DVec3};
use rustc_hash::FxHashMap;

/// A triangle mesh in metres.
#[derive(Clone, Debug, Default)]
pub struct TriMesh {
    /// Vertex positions (m).
    pub vertices: Vec<DVec3>,
    /// Triangles (vertex indices).
    pub triangles: Vec<[u32; 3]>,
}

/// Why a mesh cannot bound a solid.
#[derive(Clone, Debug, thiserror::Error)]
pub enum MeshProblem {
    /// No triangles.
    #[error("has no triangles")]
    Empty,
    /// Zero-area triangles.
    #[error("has {count} degenerate (zero-area) triangle(s), the first is face {face} at {at:?} m. Fix: remove them (Blender: Mesh > Clean Up > Degenerate Dissolve) and export again")]
    Degenerate {
        /// How many.
        count: usize,
        /// Index of the first (0-based, in file order after triangulation).
        face: usize,
        /// One of its vertices (m).
        at: [f64; 3],
    },
    /// Edges not shared by exactly two triangles.
    #[error("is not closed: {count} edge(s) are not shared by exactly two triangles, e.g. near {at:?} m. A solid or a fluid volume needs a closed (watertight) mesh. Fix: close the holes (Blender: select the boundary, Face > Fill; or the 3D-Print toolbox's Make Manifold) and export again")]
    NotClosed {
        /// How many open or non-manifold edges.
        count: usize,
        /// Midpoint of one of them (m).
        at: [f64; 3],
    },
}

impl TriMesh {
    /// Applies the affine map `m` to every vertex.
    pub fn transformed(mut self, m: &DAffine3) -> Self {
        for v in &mut self.vertices {
            *v = m.transform_point3(*v);
        }
        self
    }

    /// The three corners of triangle `t` (m).
    pub fn corners(&self, t: usize) -> [DVec3; 3] {
        self.triangles[t].map(|i| self.vertices[i as usize])
    }

    /// Axis-aligned bounds (m).
    pub fn bounds(&self) -> (DVec3, DVec3) {
        self.vertices.iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), &v| (lo.min(v), hi.max(v)),
        )
    }

    /// Surface area (m^2).
    pub fn area(&self) -> f64 {
        (0..self.triangles.len())
            .map(|t| {
                let [a, b, c] = self.corners(t);
                0.5 * (b - a).cross(c - a).length()
            })
            .sum()
    }

    /// Enclosed volume (m^3), by the divergence theorem; positive for outward orientation.
    pub fn signed_volume(&self) -> f64 {
        (0..self.triangles.len())
            .map(|t| {
                let [a, b, c] = self.corners(t);
                a.dot(b.cross(c)) / 6.0
            })
            .sum()
    }

    /// Checks that the mesh has triangles, every edge shared by exactly two triangles and (when
    /// `authored`, i.e. not extracted from a level set, where slivers are harmless) no triangle
    /// of zero area (below 1e-9 of the squared bounding-box diagonal).
    pub fn check_closed(&self, authored: bool) -> Result<(), MeshProblem> {
        if self.triangles.is_empty() {
            return Err(MeshProblem::Empty);
        }
        let (lo, hi) = self.bounds();
        let tiny = (2e-9 * (hi - lo).length_squared()).powi(2);
        let degenerate: Vec<usize> = (0..self.triangles.len())
            .filter(|_| authored)
            .filter(|&t| {
                let [a, b, c] = self.corners(t);
                let [i, j, k] = self.triangles[t];
                i == j || j == k || i == k || (b - a).cross(c - a).length_squared() <= tiny
            })
            .collect();
        if let Some(&face) = degenerate.first() {
            return Err(MeshProblem::Degenerate {
                count: degenerate.len(),
                face,
                at: self.corners(face)[0].to_array(),
            });
        }
        // Edges are matched by position, not index.
        let (ids, _) = self.position_ids();
        let mut edges: FxHashMap<(u32, u32), u32> = FxHashMap::default();
        for tri in &self.triangles {
            for e in 0..3 {
                let (a, b) = (ids[tri[e] as usize], ids[tri[(e + 1) % 3] as usize]);
                *edges.entry((a.min(b), a.max(b))).or_insert(0) += 1;
            }
        }
        let mut open: Vec<(u32, u32)> = edges
            .iter()
            .filter(|(_, &n)| n != 2)
            .map(|(&e, _)| e)
            .collect();
        if !open.is_empty() {
            open.sort_unstable();
            let pos: FxHashMap<u32, DVec3> = ids
                .iter()
                .zip(&self.vertices)
                .map(|(&i, &v)| (i, v))
                .collect();
            let (a, b) = open[0];
            return Err(MeshProblem::NotClosed {
                count: open.len(),
                at: ((pos[&a] + pos[&b]) * 0.5).to_array(),
            });
        }
        Ok(())
    }
}

impl TriMesh {
    /// One id per distinct vertex position (so that OBJ files with split vertices, from
    /// per-face normals or UVs, connect), and the number of distinct positions.
    fn position_ids(&self) -> (Vec<u32>, u32) {
        let mut key_of: FxHashMap<[u64; 3], u32> = FxHashMap::default();
        let ids = self
            .vertices
            .iter()
            .map(|v| {
                let n = key_of.len() as u32;
                *key_of.entry(v.to_array().map(f64::to_bits)).or_insert(n)
            })
            .collect();
        (ids, key_of.len() as u32)
    }

    /// Flips every closed shell whose triangles wind inwards (negative enclosed volume), so that
    /// triangle normals point out of the solid whatever the exporter did.
    pub fn orient_outward(&mut self) {
        let shell = self.shells();
        let shells = shell.iter().copied().max().map_or(0, |m| m as usize + 1);
        let mut volume = vec![0.0; shells];
        for (t, &k) in shell.iter().enumerate() {
            let [a, b, c] = self.corners(t);
            volume[k as usize] += a.dot(b.cross(c)) / 6.0;
        }
        for (tri, &k) in self.triangles.iter_mut().zip(&shell) {
            if volume[k as usize] < 0.0 {
                tri.swap(1, 2);
            }
        }
    }

    /// Connected component (closed shell) of every triangle, vertices matched by position.
    /// Shells may overlap (a propeller's hub and blades); the solid is their union.
    pub fn shells(&self) -> Vec<u32> {
        let (ids, unique) = self.position_ids();
        let mut parent: Vec<u32> = (0..unique).collect();
        fn root(p: &mut [u32], mut i: u32) -> u32 {
            while p[i as usize] != i {
                p[i as usize] = p[p[i as usize] as usize];
                i = p[i as usize];
            }
            i
        }
        for t in &self.triangles {
            let a = root(&mut parent, ids[t[0] as usize]);
            for &v in &t[1..] {
                let b = root(&mut parent, ids[v as usize]);
                parent[b as usize] = a;
            }
        }
        let mut number: FxHashMap<u32, u32> = FxHashMap::default();
        self.triangles
            .iter()
            .map(|t| {
                let r = root(&mut parent, ids[t[0] as usize]);
                let n = number.len() as u32;
                *number.entry(r).or_insert(n)
            })
            .collect()
    }
}
