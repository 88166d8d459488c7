//! Solids bounded by closed triangle meshes (OBJ files, or the zero level set of a VDB grid):
//! validation, placement, a signed distance grid for inside tests, and surface sampling into
//! boundary particles.
//!
//! Written here rather than taken from a crate: the mesh SDF crates on crates.io either need a
//! GPU, pull in a full geometry kernel, or give unsigned distances; we need a small, exact,
//! deterministic narrow-band SDF and a Poisson-disk surface sampler with a target density.

use crate::primitives::tri_mesh::TriMesh;
use crate::{vec3, Vec3};
use glam::DVec3;
use rayon::prelude::*;
use rustc_hash::FxHashMap;

/// A closed mesh with its signed distance grid (negative inside the mesh).
#[derive(Clone, Debug)]
pub struct SolidMesh {
    /// The surface (m).
    pub mesh: TriMesh,
    sdf: DistanceGrid,
}

impl SolidMesh {
    /// Builds the distance grid at spacing `cell` (m), exact within `band` (m) of the surface.
    /// The mesh must have passed [`TriMesh::check_closed`].
    pub fn new(mesh: TriMesh, cell: f64, band: f64) -> Self {
        let sdf = DistanceGrid::build(&mesh, cell, band);
        Self { mesh, sdf }
    }

    /// Signed distance to the surface (m), negative inside; exact to O(cell^2 curvature) within
    /// the band, clamped to +-band beyond it.
    pub fn signed_distance(&self, x: DVec3) -> f64 {
        self.sdf.at(x)
    }

    /// Bounds of the mesh (m).
    pub fn bounds(&self) -> (DVec3, DVec3) {
        self.mesh.bounds()
    }

    /// Boundary particles at about one per `s * s` of area (m) on the surface moved `offset`
    /// metres into the solid (or out of it, for a mesh that holds the fluid: `inward = false`).
    ///
    /// Poisson-disk sampling of the offset surface: dense candidates (centroids of a
    /// barycentric subdivision of every triangle, moved by `offset` along the triangle normal)
    /// are kept where they really lie `offset` from the surface (not near a convex edge, where
    /// the offset surface is narrower, nor inside an overlapping shell), then visited in a fixed
    /// pseudo-random order and kept when no kept point lies within d. d is bisected so that the
    /// count matches the offset surface's area / s^2 within 1 %; that area is the mesh's, less
    /// 2 offset tan(theta/2) per unit length of convex edge of dihedral angle theta, plus
    /// offset theta per unit length of concave edge. Every point is at least d from the others
    /// and every candidate within d of one.
    pub fn sample_surface(&self, s: f64, offset: f64, inward: bool) -> Vec<Vec3> {
        let m = &self.mesh;
        let sign = if inward { -1.0 } else { 1.0 };
        let fine = s / 3.0;
        let mut cand: Vec<(DVec3, DVec3)> = Vec::new();
        for t in 0..m.triangles.len() {
            let [a, b, c] = m.corners(t);
            let n = (b - a).cross(c - a).normalize_or_zero();
            let longest = (b - a).length().max((c - b).length()).max((a - c).length());
            let k = (longest / fine).ceil().max(1.0) as usize;
            let (u, v) = ((b - a) / k as f64, (c - a) / k as f64);
            for i in 0..k {
                for j in 0..k - i {
                    let base = a + u * i as f64 + v * j as f64;
                    cand.push((base + (u + v) / 3.0, n));
                    if i + j + 1 < k {
                        cand.push((base + (u + v) * (2.0 / 3.0), n));
                    }
                }
            }
        }
        // Offset positions that lie at the offset depth, on visible parts of the surface.
        let hidden = -0.1 * s;
        let depth = |q: DVec3| sign * self.sdf.at(q);
        let points: Vec<DVec3> = cand
            .par_iter()
            .filter(|(p, _)| self.sdf.at(*p) > hidden)
            .map(|&(p, n)| p + n * (sign * offset))
            .filter(|&q| offset <= 0.0 || depth(q) >= 0.8 * offset)
            .collect();
        let mut order: Vec<u32> = (0..points.len() as u32).collect();
        order.sort_by_key(|&i| (splitmix(i as u64), i));
        let area = m.area() + sign * offset * self.edge_area_change();
        let target = (area / (s * s)).round().max(1.0) as usize;
        let (mut lo, mut hi) = (0.3 * s, 1.5 * s);
        let mut best = Vec::new();
        for _ in 0..30 {
            let d = 0.5 * (lo + hi);
            let kept = poisson(&points, &order, d);
            let err = kept.len() as f64 / target as f64 - 1.0;
            best = kept;
            if err.abs() < 0.01 {
                break;
            }
            if err > 0.0 {
                lo = d;
            } else {
                hi = d;
            }
        }
        best.into_iter()
            .map(|i| vec3(points[i as usize].to_array()))
            .collect()
    }

    /// Sum over edges of 2 tan(theta/2) l for convex and -theta l for concave edges (m), with
    /// theta the angle between the normals of the two triangles and l the edge length: the
    /// area an inward offset by one metre loses at sharp edges, to first order.
    fn edge_area_change(&self) -> f64 {
        let m = &self.mesh;
        let key = |v: DVec3| v.to_array().map(f64::to_bits);
        let mut faces: FxHashMap<([u64; 3], [u64; 3]), Vec<u32>> = FxHashMap::default();
        for (t, tri) in m.triangles.iter().enumerate() {
            for e in 0..3 {
                let (a, b) = (
                    key(m.vertices[tri[e] as usize]),
                    key(m.vertices[tri[(e + 1) % 3] as usize]),
                );
                faces
                    .entry(if a < b { (a, b) } else { (b, a) })
                    .or_default()
                    .push(t as u32);
            }
        }
        faces
            .iter()
            .filter(|(_, f)| f.len() == 2)
            .map(|((a, b), f)| {
                let (pa, pb) = (
                    DVec3::from_array(a.map(f64::from_bits)),
                    DVec3::from_array(b.map(f64::from_bits)),
                );
                let [t1, t2] = [f[0] as usize, f[1] as usize];
                let normal = |t: usize| {
                    let [a, b, c] = m.corners(t);
                    (b - a).cross(c - a).normalize_or_zero()
                };
                let (n1, n2) = (normal(t1), normal(t2));
                let theta = n1.dot(n2).clamp(-1.0, 1.0).acos().min(2.5);
                // Convex when the second triangle's far corner lies behind the first one.
                let far = m.corners(t2).into_iter().fold(pa, |acc, c| {
                    if (c - pa).length_squared() + (c - pb).length_squared()
                        > (acc - pa).length_squared() + (acc - pb).length_squared()
                    {
                        c
                    } else {
                        acc
                    }
                });
                let len = (pb - pa).length();
                if (far - pa).dot(n1) <= 0.0 {
                    2.0 * (0.5 * theta).tan() * len
                } else {
                    -theta * len
                }
            })
            .sum()
    }
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Greedy Poisson-disk selection with minimum distance `d` (m) in the given order.
fn poisson(cand: &[DVec3], order: &[u32], d: f64) -> Vec<u32> {
    let inv = 1.0 / d;
    let cell = |p: DVec3| (p * inv).floor().as_ivec3();
    let mut grid: FxHashMap<glam::IVec3, Vec<u32>> = FxHashMap::default();
    let mut kept = Vec::new();
    let d2 = d * d;
    for &i in order {
        let p = cand[i as usize];
        let c = cell(p);
        let mut free = true;
        'search: for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    if let Some(list) = grid.get(&(c + glam::IVec3::new(dx, dy, dz))) {
                        if list
                            .iter()
                            .any(|&j| (cand[j as usize] - p).length_squared() < d2)
                        {
                            free = false;
                            break 'search;
                        }
                    }
                }
            }
        }
        if free {
            grid.entry(c).or_default().push(i);
            kept.push(i);
        }
    }
    kept.sort_unstable();
    kept
}

/// Narrow-band signed distance on a regular grid (negative inside), trilinear between nodes.
#[derive(Clone, Debug)]
struct DistanceGrid {
    origin: DVec3,
    cell: f64,
    dims: [usize; 3],
    band: f32,
    values: Vec<f32>,
}

impl DistanceGrid {
    fn build(mesh: &TriMesh, cell: f64, band: f64) -> Self {
        let (lo, hi) = mesh.bounds();
        let pad = band + 2.0 * cell;
        let mut grid = Self {
            origin: lo - pad,
            cell,
            dims: [0, 1, 2].map(|k| ((hi[k] - lo[k] + 2.0 * pad) / cell).ceil() as usize + 1),
            band: band as f32,
            values: Vec::new(),
        };
        grid.values = grid.unsigned_distances(mesh, band);
        grid.mark_inside(mesh);
        grid
    }

    /// Position of node (i, j, k) (m).
    fn node(&self, i: usize, j: usize, k: usize) -> DVec3 {
        self.origin + DVec3::new(i as f64, j as f64, k as f64) * self.cell
    }

    /// Distance from every node to the nearest triangle within `band` (m) of it, `band` beyond.
    fn unsigned_distances(&self, mesh: &TriMesh, band: f64) -> Vec<f32> {
        let ([nx, ny, nz], origin, cell) = (self.dims, self.origin, self.cell);
        // Triangles per z-layer of nodes they can reach within the band.
        let mut per_layer: Vec<Vec<u32>> = vec![Vec::new(); nz];
        let mut boxes = Vec::with_capacity(mesh.triangles.len());
        for t in 0..mesh.triangles.len() {
            let [a, b, c] = mesh.corners(t);
            let (tl, th) = (a.min(b).min(c) - band, a.max(b).max(c) + band);
            let i0 = ((tl - origin) / cell).floor().max(DVec3::ZERO).as_uvec3();
            let i1 = ((th - origin) / cell).ceil().as_uvec3();
            let i1 = [i1.x as usize, i1.y as usize, i1.z as usize];
            let i1 = [i1[0].min(nx - 1), i1[1].min(ny - 1), i1[2].min(nz - 1)];
            for layer in per_layer.iter_mut().take(i1[2] + 1).skip(i0.z as usize) {
                layer.push(t as u32);
            }
            boxes.push(([i0.x as usize, i0.y as usize], [i1[0], i1[1]]));
        }
        let mut values = vec![self.band; nx * ny * nz];
        values
            .par_chunks_mut(nx * ny)
            .enumerate()
            .for_each(|(k, layer)| {
                for &t in &per_layer[k] {
                    let tri = mesh.corners(t as usize);
                    let ([x0, y0], [x1, y1]) = boxes[t as usize];
                    for j in y0..=y1 {
                        for i in x0..=x1 {
                            let d = point_triangle_distance(self.node(i, j, k), tri) as f32;
                            let v = &mut layer[j * nx + i];
                            if d < *v {
                                *v = d;
                            }
                        }
                    }
                }
            });
        values
    }

    /// Makes the values of nodes inside the mesh negative: ray parity along +x through every
    /// row of nodes, counted per shell (a node is inside when it is inside any shell).
    fn mark_inside(&mut self, mesh: &TriMesh) {
        let ([nx, ny, nz], origin, cell) = (self.dims, self.origin, self.cell);
        // The rays are nudged off the node lattice by irrational fractions of a cell so that
        // they never graze a vertex or an edge of a mesh authored on the same lattice.
        let nudge = DVec3::new(0.0, 0.000_731_1 * cell, 0.000_417_3 * cell);
        let mut rows: FxHashMap<(usize, usize), Vec<u32>> = FxHashMap::default();
        for t in 0..mesh.triangles.len() {
            let [a, b, c] = mesh.corners(t);
            let (tl, th) = (a.min(b).min(c), a.max(b).max(c));
            let j0 = ((tl.y - origin.y - nudge.y) / cell).ceil().max(0.0) as usize;
            let j1 = ((th.y - origin.y - nudge.y) / cell).floor() as usize;
            let k0 = ((tl.z - origin.z - nudge.z) / cell).ceil().max(0.0) as usize;
            let k1 = ((th.z - origin.z - nudge.z) / cell).floor() as usize;
            for k in k0..=k1.min(nz - 1) {
                for j in j0..=j1.min(ny - 1) {
                    rows.entry((j, k)).or_default().push(t as u32);
                }
            }
        }
        let shell = mesh.shells();
        let row_keys: Vec<(usize, usize)> = rows.keys().copied().collect();
        let inside_runs: Vec<((usize, usize), Vec<f64>)> = row_keys
            .par_iter()
            .map(|&(j, k)| {
                let p = self.node(0, j, k) + nudge;
                let mut xs: Vec<(u32, f64)> = rows[&(j, k)]
                    .iter()
                    .filter_map(|&t| {
                        ray_x_crossing(p.y, p.z, mesh.corners(t as usize))
                            .map(|x| (shell[t as usize], x))
                    })
                    .collect();
                xs.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
                let runs = xs
                    .chunk_by(|a, b| a.0 == b.0)
                    .flat_map(|g| g.chunks_exact(2).flat_map(|p| [p[0].1, p[1].1]))
                    .collect();
                ((j, k), runs)
            })
            .collect();
        for ((j, k), xs) in inside_runs {
            for pair in xs.chunks_exact(2) {
                let i0 = ((pair[0] - origin.x) / cell).ceil().max(0.0) as usize;
                let i1 = (((pair[1] - origin.x) / cell).floor() as usize).min(nx - 1);
                for i in i0..=i1 {
                    let v = &mut self.values[(k * ny + j) * nx + i];
                    *v = -v.abs();
                }
            }
        }
    }

    fn at(&self, x: DVec3) -> f64 {
        let g = (x - self.origin) / self.cell;
        let [nx, ny, nz] = self.dims;
        let outside = g.x < 0.0
            || g.y < 0.0
            || g.z < 0.0
            || g.x >= (nx - 1) as f64
            || g.y >= (ny - 1) as f64
            || g.z >= (nz - 1) as f64;
        if outside {
            return self.band as f64;
        }
        let base = g.floor();
        let f = g - base;
        let (i, j, k) = (base.x as usize, base.y as usize, base.z as usize);
        let v = |di: usize, dj: usize, dk: usize| {
            self.values[((k + dk) * ny + j + dj) * nx + i + di] as f64
        };
        let lerp = |a: f64, b: f64, t: f64| a + (b - a) * t;
        let x00 = lerp(v(0, 0, 0), v(1, 0, 0), f.x);
        let x10 = lerp(v(0, 1, 0), v(1, 1, 0), f.x);
        let x01 = lerp(v(0, 0, 1), v(1, 0, 1), f.x);
        let x11 = lerp(v(0, 1, 1), v(1, 1, 1), f.x);
        lerp(lerp(x00, x10, f.y), lerp(x01, x11, f.y), f.z)
    }
}

/// x-coordinate where the ray (y, z) along +x crosses the triangle, if it does.
fn ray_x_crossing(y: f64, z: f64, [a, b, c]: [DVec3; 3]) -> Option<f64> {
    let e = |p: DVec3, q: DVec3| (q.y - p.y) * (z - p.z) - (q.z - p.z) * (y - p.y);
    let (w0, w1, w2) = (e(b, c), e(c, a), e(a, b));
    let same = (w0 >= 0.0 && w1 >= 0.0 && w2 >= 0.0) || (w0 <= 0.0 && w1 <= 0.0 && w2 <= 0.0);
    let sum = w0 + w1 + w2;
    if !same || sum == 0.0 {
        return None;
    }
    Some((w0 * a.x + w1 * b.x + w2 * c.x) / sum)
}

/// Distance from `p` to the triangle (m) (closest-point regions, Ericson 2005, Sect. 5.1.5).
fn point_triangle_distance(p: DVec3, [a, b, c]: [DVec3; 3]) -> f64 {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return ap.length();
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return bp.length();
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (p - (a + ab * v)).length();
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return cp.length();
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (p - (a + ac * w)).length();
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (p - (b + (c - b) * w)).length();
    }
    let denom = 1.0 / (va + vb + vc);
    let (v, w) = (vb * denom, vc * denom);
    (p - (a + ab * v + ac * w)).length()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives::tri_mesh::MeshProblem;

    fn cube(side: f64) -> TriMesh {
        let h = side / 2.0;
        let vertices = (0..8)
            .map(|i| {
                DVec3::new(
                    if i & 1 == 0 { -h } else { h },
                    if i & 2 == 0 { -h } else { h },
                    if i & 4 == 0 { -h } else { h },
                )
            })
            .collect();
        let q = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let triangles = q
            .iter()
            .flat_map(|f: &[u32; 4]| [[f[0], f[1], f[2]], [f[0], f[2], f[3]]])
            .collect();
        TriMesh {
            vertices,
            triangles,
        }
    }

    #[test]
    fn cube_distance_and_volume() {
        let m = cube(0.2);
        m.check_closed(true).expect("closed");
        assert!((m.signed_volume() - 0.008).abs() < 1e-12);
        let s = SolidMesh::new(m, 0.005, 0.03);
        assert!(
            (s.signed_distance(DVec3::ZERO) + 0.03).abs() < 1e-6,
            "deep inside: -band"
        );
        assert!((s.signed_distance(DVec3::new(0.09, 0.0, 0.0)) + 0.01).abs() < 1e-3);
        assert!((s.signed_distance(DVec3::new(0.11, 0.0, 0.0)) - 0.01).abs() < 1e-3);
    }

    #[test]
    fn open_mesh_is_refused() {
        let mut m = cube(0.2);
        m.triangles.pop();
        assert!(matches!(
            m.check_closed(true),
            Err(MeshProblem::NotClosed { .. })
        ));
    }
}
