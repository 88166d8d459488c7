//! Analytic solid shapes: signed distance to the fluid region (to seed fluid only where it
//! belongs) and surface sampling (to place boundary particles).
//!
//! Sign convention: `fluid_distance(x) > 0` in the fluid region (outside a solid, inside a
//! container), `< 0` inside solid material. All lengths in metres.

use crate::scene::Boundary;
use crate::{vec3, Real, Vec3};
use glam::DVec3;

/// A solid shape in simulation coordinates (f64 for exact setup geometry).
#[derive(Clone, Debug)]
pub enum Shape {
    /// Fluid inside `min..max`.
    Container { min: DVec3, max: DVec3 },
    /// Solid box.
    Box { min: DVec3, max: DVec3 },
    /// Solid ball.
    Sphere { center: DVec3, radius: f64 },
    /// Solid capped cylinder.
    Cylinder {
        base: DVec3,
        axis: DVec3,
        radius: f64,
        height: f64,
    },
    /// Square plate of side `size`, solid behind `normal`.
    Plane {
        point: DVec3,
        normal: DVec3,
        size: f64,
    },
}

fn d3(a: [f64; 3]) -> DVec3 {
    DVec3::from_array(a)
}

impl Shape {
    /// The shape of a scene boundary entry.
    pub fn from_scene(b: &Boundary) -> Self {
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
        }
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
            } => {
                let (t, b) = normal.any_orthonormal_pair();
                let n = (size / s).round().max(1.0) as usize;
                let step = size / n as f64;
                let origin = point - normal * offset - (t + b) * (size * 0.5);
                let mut v = Vec::with_capacity((n + 1) * (n + 1));
                for i in 0..=n {
                    for j in 0..=n {
                        v.push(origin + t * (i as f64 * step) + b * (j as f64 * step));
                    }
                }
                v
            }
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

/// The smallest distance from `x` to any shape's surface, positive on the fluid side.
pub fn fluid_distance(shapes: &[Shape], x: Vec3) -> Real {
    let p = DVec3::new(x.x as f64, x.y as f64, x.z as f64);
    shapes
        .iter()
        .map(|s| s.fluid_distance(p))
        .fold(f64::INFINITY, f64::min) as Real
}
