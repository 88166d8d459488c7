//! Per-vertex attributes of the surface mesh: the particles' velocity and vorticity carried to
//! the mesh vertices with the surface's own kernels, for motion blur and shading in Blender.
//!
//! At a vertex x the attribute a of the particles j is the normalised (Shepard) sum
//!
//!   a(x) = sum_j w_j(x) a_j / sum_j w_j(x),   w_j(x) = V_j det(G_j) P(|G_j (x - x_bar_j)|)
//!
//! with the kernels of the field (`anisotropy`: volume V_j, centre x_bar_j, G_j, unit cubic
//! spline P): the weights are the terms of the field phi(x) = sum_j w_j(x) itself, so every
//! vertex, where phi is the iso value > 0, has a positive weight sum, and a uniform velocity is
//! reproduced exactly (a rigidly moving block gives its own velocity at every vertex). A vertex
//! that smoothing moved out of every kernel takes the value of the nearest kernel centre.
//!
//! Attributes: `velocity` (m/s, the vector sum), `speed` (m/s, |velocity| of the interpolated
//! vector) and `vorticity` (1/s, the interpolated magnitudes |omega_j|).

use crate::primitives::neighbors::{self, Grid};
use crate::surface::anisotropy::{unit_cubic, ParticleKernels};
use crate::{Real, Vec3};
use rayon::prelude::*;

/// Particle quantities to carry onto the mesh, in the order of the particles.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ParticleFields {
    /// Velocity per particle (m/s).
    pub velocity: Vec<[f32; 3]>,
    /// Vorticity magnitude |omega| per particle (1/s).
    pub vorticity: Vec<f32>,
}

/// Per-vertex attributes, one entry per mesh vertex.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VertexAttributes {
    /// Fluid velocity (m/s).
    pub velocity: Vec<[f32; 3]>,
    /// |velocity| (m/s).
    pub speed: Vec<f32>,
    /// Vorticity magnitude (1/s).
    pub vorticity: Vec<f32>,
}

/// The attributes at `vertices` (m) from `fields` of the particles whose kernels are `k`
/// (both in the kernels' particle order).
pub fn interpolate(
    k: &ParticleKernels,
    fields: &ParticleFields,
    vertices: &[[f32; 3]],
) -> VertexAttributes {
    if k.center.is_empty() {
        return VertexAttributes {
            velocity: vec![[0.0; 3]; vertices.len()],
            speed: vec![0.0; vertices.len()],
            vorticity: vec![0.0; vertices.len()],
        };
    }
    // One grid cell spans the half-diagonal of the largest kernel box, which bounds a tilted
    // ellipsoid's longest semi-axis, so the cells around a vertex hold every kernel that
    // reaches it.
    let reach = k
        .extent
        .iter()
        .map(|e| e.length())
        .fold(Real::EPSILON, Real::max);
    let order = neighbors::z_order(&k.center, reach);
    let centers = neighbors::permute(&k.center, &order);
    let grid = Grid::build(&centers, reach);
    let values: Vec<(Vec3, Real)> = vertices
        .par_iter()
        .with_min_len(256)
        .map(|v| {
            let x = Vec3::new(v[0] as Real, v[1] as Real, v[2] as Real);
            at_vertex(k, fields, &order, &centers, &grid, reach, x)
        })
        .collect();
    VertexAttributes {
        velocity: values
            .iter()
            .map(|(u, _)| [u.x as f32, u.y as f32, u.z as f32])
            .collect(),
        speed: values.iter().map(|(u, _)| u.length() as f32).collect(),
        vorticity: values.iter().map(|&(_, w)| w as f32).collect(),
    }
}

/// (velocity, vorticity magnitude) at `x`: the weighted sum over the kernels reaching `x`, or
/// the nearest kernel centre's values when none does.
fn at_vertex(
    k: &ParticleKernels,
    fields: &ParticleFields,
    order: &[u32],
    centers: &[Vec3],
    grid: &Grid,
    reach: Real,
    x: Vec3,
) -> (Vec3, Real) {
    let (mut sw, mut sv, mut sw_omega) = (0.0 as Real, Vec3::ZERO, 0.0 as Real);
    let mut nearest = (Real::MAX, usize::MAX);
    grid.visit(centers, x, reach * reach, |slot, d, r2| {
        let j = order[slot] as usize;
        if r2 < nearest.0 {
            nearest = (r2, j);
        }
        let gd = match &k.g {
            Some(g) => g[j] * d,
            None => d * k.det[j].cbrt(),
        };
        let q = gd.length();
        if q < 1.0 {
            let w = k.volume[j] * k.det[j] * unit_cubic(q);
            let u = fields.velocity[j];
            sw += w;
            sv += Vec3::new(u[0] as Real, u[1] as Real, u[2] as Real) * w;
            sw_omega += fields.vorticity[j] as Real * w;
        }
    });
    if sw > 0.0 {
        (sv / sw, sw_omega / sw)
    } else if nearest.1 != usize::MAX {
        let u = fields.velocity[nearest.1];
        (
            Vec3::new(u[0] as Real, u[1] as Real, u[2] as Real),
            fields.vorticity[nearest.1] as Real,
        )
    } else {
        (Vec3::ZERO, 0.0)
    }
}
