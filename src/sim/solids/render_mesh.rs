//! Render meshes of the solids, in their rest placement (m), for the cache's `solids/` folder
//! and from there for Blender: the shape the simulation used, as triangles, so the fluid does
//! not float in the void. The pose rows of `solids.csv` map these rest positions to the world.
//!
//! Analytic shapes are triangulated here (48 segments around curved shapes, 24 rings over a
//! sphere; triangles counter-clockwise seen from the fluid side); the container becomes a tank
//! without its lid so that a camera can look in; mesh and VDB solids keep the surface the
//! simulation sampled (the OBJ with its transform, the VDB's zero level set).

use crate::primitives::tri_mesh::TriMesh;
use crate::scene::Boundary;
use crate::sim::solids::bodies::Bodies;
use crate::sim::solids::geometry::Shape;
use glam::DVec3;
use std::f64::consts::PI;

/// Segments around the axis of spheres, cylinders and hemispheres.
const SEGMENTS: usize = 48;
/// Rings from pole to pole of a sphere (half of them for a hemisphere).
const RINGS: usize = 24;

impl Shape {
    /// The shape's surface as a triangle mesh (m).
    pub fn render_mesh(&self) -> TriMesh {
        let mut m = Builder::default();
        match *self {
            Shape::Container { min, max } => {
                // Five inner faces, wound to face the fluid inside; no lid.
                let c = corners(min, max);
                for face in [
                    [0, 1, 3, 2],
                    [0, 4, 5, 1],
                    [1, 5, 7, 3],
                    [3, 7, 6, 2],
                    [2, 6, 4, 0],
                ] {
                    m.quad(face.map(|k| c[k]));
                }
            }
            Shape::Box { min, max } => {
                let c = corners(min, max);
                for face in [
                    [0, 2, 3, 1],
                    [4, 5, 7, 6],
                    [0, 1, 5, 4],
                    [1, 3, 7, 5],
                    [3, 2, 6, 7],
                    [2, 0, 4, 6],
                ] {
                    m.quad(face.map(|k| c[k]));
                }
            }
            Shape::Sphere { center, radius } => m.dome(center, DVec3::Z, radius, RINGS, true),
            Shape::Hemisphere {
                center,
                axis,
                radius,
            } => {
                m.dome(center, axis, radius, RINGS / 2, false);
                m.disc(center, -axis, radius);
            }
            Shape::Cylinder {
                base,
                axis,
                radius,
                height,
            } => {
                let (u, v) = frame(axis);
                let top = base + axis * height;
                for k in 0..SEGMENTS {
                    let (a, b) = (ring(u, v, radius, k), ring(u, v, radius, k + 1));
                    m.quad([base + a, base + b, top + b, top + a]);
                }
                m.disc(base, -axis, radius);
                m.disc(top, axis, radius);
            }
            Shape::Plane {
                point,
                normal,
                size,
            } => {
                let (u, v) = frame(normal);
                let (u, v) = (u * (0.5 * size), v * (0.5 * size));
                m.quad([point - u - v, point + u - v, point + u + v, point - u + v]);
            }
            Shape::Mesh(ref solid) => return solid.mesh.clone(),
        }
        m.mesh
    }
}

/// The render mesh of every solid of `scene` (built into `bodies`), with its file name.
pub fn all(scene: &crate::scene::Scene, bodies: &Bodies) -> Vec<(String, TriMesh)> {
    scene
        .boundary
        .iter()
        .zip(&bodies.shapes)
        .enumerate()
        .map(|(i, (b, shape))| (file_name(i, b), shape.render_mesh()))
        .collect()
}

/// The file name of the render mesh of `[[boundary]]` entry `index`: `NN_NAME.obj`, with NN the
/// index (two digits or more, the `solid` column of `solids.csv`) and NAME the shape (`container`,
/// `box`, ...) or the stem of its OBJ or VDB file, kept to letters, digits, `-` and `_`.
pub fn file_name(index: usize, b: &Boundary) -> String {
    let stem = |path: &str| {
        std::path::Path::new(path)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
    let name = match b {
        Boundary::Container(_) => "container".to_string(),
        Boundary::Box(_) => "box".into(),
        Boundary::Sphere(_) => "sphere".into(),
        Boundary::Cylinder(_) => "cylinder".into(),
        Boundary::Plane(_) => "plane".into(),
        Boundary::Hemisphere(_) => "hemisphere".into(),
        Boundary::Mesh(m) => stem(&m.path),
        Boundary::Vdb(v) => stem(&v.path),
    };
    let safe: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("{index:02}_{safe}.obj")
}

/// The eight corners of the box `min..max`, corner k at (x, y, z) = bits (1, 2, 4) of k.
fn corners(min: DVec3, max: DVec3) -> [DVec3; 8] {
    std::array::from_fn(|k| {
        DVec3::new(
            if k & 1 == 0 { min.x } else { max.x },
            if k & 2 == 0 { min.y } else { max.y },
            if k & 4 == 0 { min.z } else { max.z },
        )
    })
}

/// Two unit vectors (u, v) with (u, v, axis) right-handed.
fn frame(axis: DVec3) -> (DVec3, DVec3) {
    let u = axis.any_orthonormal_vector();
    (u, axis.cross(u))
}

/// Point `k` of a circle of `radius` in the plane of (u, v), counter-clockwise about u x v.
fn ring(u: DVec3, v: DVec3, radius: f64, k: usize) -> DVec3 {
    let a = 2.0 * PI * (k % SEGMENTS) as f64 / SEGMENTS as f64;
    (u * a.cos() + v * a.sin()) * radius
}

#[derive(Default)]
struct Builder {
    mesh: TriMesh,
}

impl Builder {
    fn vertex(&mut self, p: DVec3) -> u32 {
        self.mesh.vertices.push(p);
        (self.mesh.vertices.len() - 1) as u32
    }

    /// Two triangles of the quad a b c d (counter-clockwise seen from its front).
    fn quad(&mut self, [a, b, c, d]: [DVec3; 4]) {
        let k = [a, b, c, d].map(|p| self.vertex(p));
        self.mesh.triangles.push([k[0], k[1], k[2]]);
        self.mesh.triangles.push([k[0], k[2], k[3]]);
    }

    /// A flat disc of `radius` at `center` facing `normal`.
    fn disc(&mut self, center: DVec3, normal: DVec3, radius: f64) {
        let (u, v) = frame(normal);
        let c = self.vertex(center);
        let first = self.mesh.vertices.len() as u32;
        for k in 0..SEGMENTS {
            self.vertex(center + ring(u, v, radius, k));
        }
        for k in 0..SEGMENTS as u32 {
            let next = first + (k + 1) % SEGMENTS as u32;
            self.mesh.triangles.push([c, first + k, next]);
        }
    }

    /// The cap of a sphere of `radius` at `center` from the pole on `axis` down `rings` rings
    /// (to the equator for half the sphere's rings, to the other pole for all of them),
    /// facing outward.
    fn dome(&mut self, center: DVec3, axis: DVec3, radius: f64, rings: usize, full: bool) {
        let (u, v) = frame(axis);
        let total = if full { rings } else { 2 * rings };
        let point = |ring_k: usize, k: usize| {
            let polar = PI * ring_k as f64 / total as f64;
            center + axis * (radius * polar.cos()) + ring(u, v, radius * polar.sin(), k)
        };
        for r in 0..rings {
            for k in 0..SEGMENTS {
                let (a, b) = (point(r, k), point(r, k + 1));
                let (c, d) = (point(r + 1, k + 1), point(r + 1, k));
                // Seen from outside: down the meridian, then around.
                if r == 0 {
                    let t = [a, d, c].map(|p| self.vertex(p));
                    self.mesh.triangles.push(t);
                } else if full && r + 1 == rings {
                    let t = [a, d, b].map(|p| self.vertex(p));
                    self.mesh.triangles.push(t);
                } else {
                    self.quad([a, d, c, b]);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Closed shapes enclose their analytic volume (signed, so also outward-facing): 0.3 % for
    /// the 48-segment, 24-ring tessellation (the polygon's area deficit 1 - sin(2 pi/n)/(2 pi/n)
    /// is 0.29 % at n = 48); the box exactly.
    #[test]
    fn closed_shapes_enclose_their_volume_facing_out() {
        let r = 0.3;
        let cases = [
            (
                Shape::Box {
                    min: DVec3::ZERO,
                    max: DVec3::new(1.0, 2.0, 3.0),
                },
                6.0,
            ),
            (
                Shape::Sphere {
                    center: DVec3::new(1.0, 0.0, 0.0),
                    radius: r,
                },
                4.0 / 3.0 * PI * r.powi(3),
            ),
            (
                Shape::Hemisphere {
                    center: DVec3::ZERO,
                    axis: DVec3::new(0.0, 1.0, 1.0).normalize(),
                    radius: r,
                },
                2.0 / 3.0 * PI * r.powi(3),
            ),
            (
                Shape::Cylinder {
                    base: DVec3::ZERO,
                    axis: DVec3::X,
                    radius: r,
                    height: 2.0,
                },
                PI * r * r * 2.0,
            ),
        ];
        for (shape, volume) in cases {
            let m = shape.render_mesh();
            let got = m.signed_volume();
            assert!(
                (got / volume - 1.0).abs() < 0.01,
                "{shape:?}: {got} against {volume}"
            );
        }
    }

    /// The tank has no lid: its bounding box is the container's, and no triangle lies on the
    /// top face.
    #[test]
    fn the_container_is_an_open_tank() {
        let (min, max) = (DVec3::ZERO, DVec3::new(0.5, 0.4, 0.3));
        let m = Shape::Container { min, max }.render_mesh();
        assert_eq!(m.bounds(), (min, max));
        assert_eq!(m.triangles.len(), 10);
        for t in 0..m.triangles.len() {
            assert!(m.corners(t).iter().any(|c| c.z < max.z));
        }
    }
}
