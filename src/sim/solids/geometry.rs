//! Analytic solid shapes: signed distance to the fluid region (to seed fluid only where it
//! belongs) and surface sampling (to place boundary particles).
//!
//! Sign convention: `fluid_distance(x) > 0` in the fluid region (outside a solid, inside a
//! container), `< 0` inside solid material. All lengths in metres.

use crate::primitives::tri_mesh::{MeshProblem, TriMesh};
use crate::scene::{Boundary, Loaded, Transform};
use crate::sim::solids::solid_mesh::SolidMesh;
use crate::{vec3, Vec3};
use glam::{DAffine3, DVec3};
use std::path::PathBuf;
use std::sync::Arc;

/// A solid shape in simulation coordinates (f64 for exact setup geometry).
#[derive(Clone, Debug)]
pub enum Shape {
    /// Fluid inside `min..max`.
    Container {
        /// Minimum corner (m).
        min: DVec3,
        /// Maximum corner (m).
        max: DVec3,
    },
    /// Solid box.
    Box {
        /// Minimum corner (m).
        min: DVec3,
        /// Maximum corner (m).
        max: DVec3,
    },
    /// Solid ball.
    Sphere {
        /// Centre (m).
        center: DVec3,
        /// Radius (m).
        radius: f64,
    },
    /// Solid capped cylinder.
    Cylinder {
        /// Centre of the base disc (m).
        base: DVec3,
        /// Unit axis from the base to the top.
        axis: DVec3,
        /// Radius (m).
        radius: f64,
        /// Height along the axis (m).
        height: f64,
    },
    /// Square plate of side `size`, solid behind `normal`.
    Plane {
        /// Centre of the plate (m).
        point: DVec3,
        /// Unit normal, pointing into the fluid.
        normal: DVec3,
        /// Side length (m).
        size: f64,
    },
    /// Solid half ball on the `axis` side of `center`.
    Hemisphere {
        /// Centre of the flat face (m).
        center: DVec3,
        /// Unit axis towards the dome.
        axis: DVec3,
        /// Radius (m).
        radius: f64,
    },
    /// Solid bounded by a closed triangle mesh (OBJ file or VDB level set).
    Mesh(Arc<SolidMesh>),
}

fn d3(a: [f64; 3]) -> DVec3 {
    DVec3::from_array(a)
}

/// Cell of a mesh's distance grid (m): the particle radius, coarsened for very large meshes so
/// that the grid stays below about 2^25 nodes.
fn distance_cell(mesh: &TriMesh, r: f64, band: f64) -> f64 {
    let (lo, hi) = mesh.bounds();
    let ext = hi - lo + DVec3::splat(2.0 * band + 4.0 * r);
    let nodes = (ext.x / r) * (ext.y / r) * (ext.z / r);
    r * (nodes / 3.3e7).cbrt().max(1.0)
}

/// The map of a scene transform: scale, then rotation (Euler XYZ degrees), then translation.
pub fn placement(t: &Transform) -> DAffine3 {
    DAffine3::from_scale_rotation_translation(
        DVec3::splat(t.scale),
        crate::sim::solids::motion::euler_xyz_degrees(t.rotation),
        DVec3::from_array(t.translation),
    )
}

/// Validates and places the loaded mesh `file` (None: not loaded) with transform `t`, and builds
/// its distance grid for particle radius `r` and kernel support `h` (m). An `authored` mesh (an
/// OBJ file) is checked strictly; a surface we extracted (a VDB level set) is not.
pub fn solid_mesh(
    file: Option<&Loaded>,
    t: &Transform,
    r: f64,
    h: f64,
    authored: bool,
) -> Result<SolidMesh, GeometryError> {
    let file = file.ok_or(GeometryError::NotLoaded)?;
    let what = file.path.as_path();
    let mesh: TriMesh = (*file.mesh).clone();
    mesh.check_closed(authored)
        .map_err(|problem| GeometryError::Mesh {
            path: what.to_path_buf(),
            problem,
        })?;
    let mut mesh = mesh.transformed(&placement(t));
    mesh.orient_outward();
    let band = h + 2.0 * r;
    let cell = distance_cell(&mesh, r, band);
    let (lo, hi) = mesh.bounds();
    let ext = hi - lo;
    if ext.max_element() > 1.0e4 {
        return Err(GeometryError::TooLarge {
            path: what.to_path_buf(),
            extent: ext.max_element(),
        });
    }
    if ext.min_element() < r {
        return Err(GeometryError::TooThin {
            path: what.to_path_buf(),
            thickness: ext.min_element(),
            r,
        });
    }
    Ok(SolidMesh::new(mesh, cell, band))
}

/// A solid's geometry cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum GeometryError {
    /// The entry's mesh file was not loaded before the world was built.
    #[error("its mesh file is not loaded. Fix (library use): load the scene's files with scene::Assets::load and build with World::with_assets")]
    NotLoaded,
    /// The mesh cannot bound a solid.
    #[error("{}: the mesh {problem}", path.display())]
    Mesh {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        #[source]
        problem: MeshProblem,
    },
    /// The placed mesh is implausibly large (units are metres).
    #[error("{}: the mesh spans {extent:.3e} m after its transform; units are metres. Fix: set transform.scale (e.g. 0.01 for centimetres)", path.display())]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its largest extent (m).
        extent: f64,
    },
    /// The placed mesh is thinner than a particle.
    #[error("{}: the mesh is {thickness:.3e} m thin along one axis, thinner than the particle radius ({r} m); SPH cannot resolve it. Fix: scale it up (transform.scale) or lower particle_radius", path.display())]
    TooThin {
        /// The file.
        path: PathBuf,
        /// Its smallest extent (m).
        thickness: f64,
        /// The particle radius (m).
        r: f64,
    },
}

impl Shape {
    /// The shape of scene boundary entry `b`; a mesh or VDB entry takes its triangles from
    /// `file` (loaded by `scene::Assets`), and its distance grid is built for particle radius
    /// `r` and support `h` (m).
    pub fn build(
        b: &Boundary,
        file: Option<&Loaded>,
        r: f64,
        h: f64,
    ) -> Result<Self, GeometryError> {
        let (transform, authored) = match b {
            Boundary::Mesh(m) => (&m.transform, true),
            Boundary::Vdb(v) => (&v.transform, false),
            Boundary::Hemisphere(c) => {
                return Ok(Shape::Hemisphere {
                    center: d3(c.center),
                    axis: d3(c.axis).normalize(),
                    radius: c.radius,
                })
            }
            other => return Ok(Self::analytic(other)),
        };
        let solid = solid_mesh(file, transform, r, h, authored)?;
        Ok(Shape::Mesh(Arc::new(solid)))
    }

    /// The shape of an analytic scene boundary entry.
    fn analytic(b: &Boundary) -> Self {
        match b {
            Boundary::Container(c) => Shape::Container {
                min: d3(c.min),
                max: d3(c.max),
            },
            Boundary::Box(c) => Shape::Box {
                min: d3(c.min),
                max: d3(c.max),
            },
            Boundary::Sphere(c) => Shape::Sphere {
                center: d3(c.center),
                radius: c.radius,
            },
            Boundary::Cylinder(c) => Shape::Cylinder {
                base: d3(c.base),
                axis: d3(c.axis).normalize(),
                radius: c.radius,
                height: c.height,
            },
            Boundary::Plane(c) => Shape::Plane {
                point: d3(c.point),
                normal: d3(c.normal).normalize(),
                size: c.size,
            },
            Boundary::Hemisphere(_) | Boundary::Mesh(_) | Boundary::Vdb(_) => {
                unreachable!("built by Shape::build")
            }
        }
    }

    /// Signed distance from `x` to the surface, positive on the fluid side (m).
    pub fn fluid_distance(&self, x: DVec3) -> f64 {
        match *self {
            Shape::Container { min, max } => (x - min).min(max - x).min_element(),
            Shape::Box { min, max } => box_sdf(x, min, max),
            Shape::Sphere { center, radius } => (x - center).length() - radius,
            Shape::Cylinder {
                base,
                axis,
                radius,
                height,
            } => {
                let rel = x - base;
                let along = rel.dot(axis);
                let radial = (rel - axis * along).length();
                let d =
                    glam::DVec2::new(radial - radius, (along - height * 0.5).abs() - height * 0.5);
                d.max(glam::DVec2::ZERO).length() + d.x.max(d.y).min(0.0)
            }
            Shape::Plane {
                point,
                normal,
                size,
            } => {
                let rel = x - point;
                let h = rel.dot(normal);
                let (t, b) = normal.any_orthonormal_pair();
                let inside = rel.dot(t).abs() <= size * 0.5 && rel.dot(b).abs() <= size * 0.5;
                if inside {
                    h
                } else {
                    f64::INFINITY
                }
            }
            Shape::Hemisphere {
                center,
                axis,
                radius,
            } => {
                let rel = x - center;
                ((rel).length() - radius).max(-rel.dot(axis))
            }
            Shape::Mesh(ref m) => m.signed_distance(x),
        }
    }

    /// Axis-aligned bounds of the shape (m).
    pub fn bounds(&self) -> (DVec3, DVec3) {
        match *self {
            Shape::Container { min, max } | Shape::Box { min, max } => (min, max),
            Shape::Sphere { center, radius } => (center - radius, center + radius),
            Shape::Cylinder {
                base,
                axis,
                radius,
                height,
            } => {
                let top = base + axis * height;
                (base.min(top) - radius, base.max(top) + radius)
            }
            Shape::Plane { point, size, .. } => (point - size * 0.5, point + size * 0.5),
            Shape::Hemisphere { center, radius, .. } => (center - radius, center + radius),
            Shape::Mesh(ref m) => m.bounds(),
        }
    }

    /// Outward unit normal of the solid at `x` (m), from the gradient of the signed distance
    /// (central differences over `eps` m).
    pub fn normal(&self, x: DVec3, eps: f64) -> DVec3 {
        let d = |e: DVec3| self.fluid_distance(x + e) - self.fluid_distance(x - e);
        DVec3::new(d(DVec3::X * eps), d(DVec3::Y * eps), d(DVec3::Z * eps)).normalize_or_zero()
    }

    /// Points on the surface moved `offset` metres into the solid, at spacing about `s` (m).
    pub fn sample_surface(&self, s: f64, offset: f64) -> Vec<Vec3> {
        let pts: Vec<DVec3> = match *self {
            Shape::Container { min, max } => box_surface(min - offset, max + offset, s),
            Shape::Box { min, max } => {
                let c = (min + max) * 0.5;
                let half = ((max - min) * 0.5 - offset).max(DVec3::ZERO);
                box_surface(c - half, c + half, s)
            }
            Shape::Sphere { center, radius } => {
                let r = (radius - offset).max(0.0);
                let n = ((4.0 * std::f64::consts::PI * r * r) / (s * s))
                    .round()
                    .max(1.0) as usize;
                fibonacci_sphere(n)
                    .into_iter()
                    .map(|u| center + u * r)
                    .collect()
            }
            Shape::Cylinder {
                base,
                axis,
                radius,
                height,
            } => {
                let r = (radius - offset).max(0.0);
                let hgt = (height - 2.0 * offset).max(0.0);
                let (t, b) = axis.any_orthonormal_pair();
                let origin = base + axis * offset.min(height * 0.5);
                cylinder_surface(r, hgt, s)
                    .into_iter()
                    .map(|p| origin + t * p.x + b * p.y + axis * p.z)
                    .collect()
            }
            Shape::Plane {
                point,
                normal,
                size,
            } => plane_surface(point - normal * offset, normal, size, s),
            Shape::Hemisphere {
                center,
                axis,
                radius,
            } => hemisphere_surface(center, axis, radius, offset, s),
            Shape::Mesh(ref m) => return m.sample_surface(s, offset, true),
        };
        pts.into_iter().map(|p| vec3(p.to_array())).collect()
    }
}

fn box_sdf(x: DVec3, min: DVec3, max: DVec3) -> f64 {
    let c = (min + max) * 0.5;
    let half = (max - min) * 0.5;
    let q = (x - c).abs() - half;
    q.max(DVec3::ZERO).length() + q.max_element().min(0.0)
}

/// Points of a square of side `size` (m) centred on `center` with unit `normal`, at spacing
/// about `s` (m), corners included.
fn plane_surface(center: DVec3, normal: DVec3, size: f64, s: f64) -> Vec<DVec3> {
    let (t, b) = normal.any_orthonormal_pair();
    let n = (size / s).round().max(1.0) as usize;
    let step = size / n as f64;
    let origin = center - (t + b) * (size * 0.5);
    let mut v = Vec::with_capacity((n + 1) * (n + 1));
    for i in 0..=n {
        for j in 0..=n {
            v.push(origin + t * (i as f64 * step) + b * (j as f64 * step));
        }
    }
    v
}

/// Points of a hemisphere (dome on `center` towards unit `axis`, radius `radius`, m) with its
/// flat face, moved `offset` (m) inwards, at spacing about `s` (m): the dome shrinks to radius
/// R - offset about the same centre, cut by the flat face moved `offset` up the axis.
fn hemisphere_surface(center: DVec3, axis: DVec3, radius: f64, offset: f64, s: f64) -> Vec<DVec3> {
    let r = (radius - offset).max(0.0);
    let cut = if r > 0.0 { (offset / r).min(1.0) } else { 1.0 };
    let n = ((4.0 * std::f64::consts::PI * r * r) / (s * s))
        .round()
        .max(2.0) as usize;
    let (t, b) = axis.any_orthonormal_pair();
    let mut v: Vec<DVec3> = fibonacci_sphere(n)
        .into_iter()
        .filter(|u| u.z >= cut)
        .map(|u| center + (t * u.x + b * u.y + axis * u.z) * r)
        .collect();
    // The flat face: the centre and concentric rings out to the rim.
    let origin = center + axis * offset.min(radius);
    let rim = (r * r - offset * offset).max(0.0).sqrt();
    v.push(origin);
    let rings = ((rim / s).round() as usize).max(1);
    for k in 1..=rings {
        let rad = rim * k as f64 / rings as f64;
        let m = ((2.0 * std::f64::consts::PI * rad / s).round() as usize).max(1);
        for i in 0..m {
            let a = 2.0 * std::f64::consts::PI * i as f64 / m as f64;
            v.push(origin + (t * a.cos() + b * a.sin()) * rad);
        }
    }
    v
}

/// Lattice points on the surface of the box `min..max`, spacing fitted to each side (about `s`),
/// every point once (edges and corners are not duplicated).
fn box_surface(min: DVec3, max: DVec3, s: f64) -> Vec<DVec3> {
    let ext = max - min;
    let n = [0, 1, 2].map(|k| ((ext[k] / s).round() as usize).max(1));
    let at = |i: usize, j: usize, k: usize| {
        min + DVec3::new(
            ext.x * i as f64 / n[0] as f64,
            ext.y * j as f64 / n[1] as f64,
            ext.z * k as f64 / n[2] as f64,
        )
    };
    let mut v = Vec::new();
    for i in 0..=n[0] {
        let on_x = i == 0 || i == n[0];
        for j in 0..=n[1] {
            let on_y = j == 0 || j == n[1];
            if on_x || on_y {
                for k in 0..=n[2] {
                    v.push(at(i, j, k));
                }
            } else {
                v.push(at(i, j, 0));
                v.push(at(i, j, n[2]));
            }
        }
    }
    v
}

/// `n` nearly uniform unit vectors (golden-angle spiral).
fn fibonacci_sphere(n: usize) -> Vec<DVec3> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let rho = (1.0 - z * z).max(0.0).sqrt();
            let phi = golden * i as f64;
            DVec3::new(rho * phi.cos(), rho * phi.sin(), z)
        })
        .collect()
}

/// Surface of a capped cylinder of radius `r` and height `h` along +z from the origin.
fn cylinder_surface(r: f64, h: f64, s: f64) -> Vec<DVec3> {
    let mut v = Vec::new();
    let ring = |rad: f64, z: f64, v: &mut Vec<DVec3>| {
        let m = ((2.0 * std::f64::consts::PI * rad / s).round() as usize).max(1);
        for k in 0..m {
            let a = 2.0 * std::f64::consts::PI * k as f64 / m as f64;
            v.push(DVec3::new(rad * a.cos(), rad * a.sin(), z));
        }
    };
    let layers = ((h / s).round() as usize).max(1);
    for l in 0..=layers {
        ring(r, h * l as f64 / layers as f64, &mut v);
    }
    let rings = (r / s).round() as usize;
    for z in [0.0, h] {
        v.push(DVec3::new(0.0, 0.0, z));
        for k in 1..rings {
            ring(r * k as f64 / rings as f64, z, &mut v);
        }
    }
    v
}
