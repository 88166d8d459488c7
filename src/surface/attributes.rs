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
use glam::IVec3;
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
    // The kernels in two layers by size, each with a grid whose cell spans the longest
    // semi-axis in it (with a margin for rounding), so the cells around a vertex hold every
    // kernel of the layer that reaches it. A few stretched kernels reach up to twice as far as
    // the rest; one grid sized for them would hand every vertex three to four times the
    // candidates. Per kernel, candidates beyond its own semi-axis are skipped before the kernel
    // is evaluated.
    let mut sorted = k.radius.clone();
    sorted.sort_unstable_by(|a, b| a.total_cmp(b));
    let split = sorted[sorted.len() / 2] * LARGE;
    let layers = [false, true].map(|large| {
        let members: Vec<u32> = (0..k.radius.len() as u32)
            .filter(|&j| (k.radius[j as usize] > split) == large)
            .collect();
        Layer::new(k, members)
    });
    let near = Near {
        layers,
        bound2: k.radius.iter().map(|&r| (r * MARGIN).powi(2)).collect(),
    };
    // Consecutive mesh vertices mostly share a grid cell (they come block by block), so each
    // task keeps the cells around the last one it looked up: the hash lookups of the 27 cells
    // were most of this stage.
    let values: Vec<(Vec3, Real)> = vertices
        .par_iter()
        .with_min_len(256)
        .map_init(
            || [CellCache::default(), CellCache::default()],
            |cache, v| {
                let x = Vec3::new(v[0] as Real, v[1] as Real, v[2] as Real);
                at_vertex(k, fields, &near, cache, x)
            },
        )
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

/// Relative margin on kernel radii: f32 rounding of |G r| near 1 is far below it.
const MARGIN: Real = 1.01;

/// Kernels with a semi-axis above this multiple of the median go into the second layer.
const LARGE: Real = 1.25;

/// Kernel centres of one size class arranged for queries around a vertex.
struct Layer {
    /// Kernel index of each slot of `centers`.
    order: Vec<u32>,
    /// Kernel centres in z-order (m).
    centers: Vec<Vec3>,
    /// Grid over `centers`, cell size `reach`.
    grid: Grid,
    /// Longest semi-axis in the layer, with the margin (m).
    reach: Real,
}

impl Layer {
    fn new(k: &ParticleKernels, members: Vec<u32>) -> Self {
        let reach = members
            .iter()
            .fold(Real::EPSILON, |a, &j| a.max(k.radius[j as usize]))
            * MARGIN;
        let points: Vec<Vec3> = members.iter().map(|&j| k.center[j as usize]).collect();
        let perm = neighbors::z_order(&points, reach);
        let centers = neighbors::permute(&points, &perm);
        let order = perm.iter().map(|&p| members[p as usize]).collect();
        let grid = Grid::build(&centers, reach);
        Self {
            order,
            centers,
            grid,
            reach,
        }
    }
}

/// The kernels arranged for queries around a vertex.
struct Near {
    /// Kernels up to [`LARGE`] times the median semi-axis, and the rest.
    layers: [Layer; 2],
    /// Per kernel, the squared semi-axis with the margin (m^2).
    bound2: Vec<Real>,
}

/// The occupied cells around the last cell looked up in one layer's grid.
#[derive(Clone, Copy, Debug, Default)]
struct CellCache {
    /// The cell; `None` before the first lookup.
    cell: Option<IVec3>,
    /// Particle ranges of the occupied cells around it.
    ranges: [(u32, u32); 27],
    /// How many of `ranges` are in use.
    n: usize,
}

/// (velocity, vorticity magnitude) at `x`: the weighted sum over the kernels reaching `x`, or
/// the nearest kernel centre's values when none does.
fn at_vertex(
    k: &ParticleKernels,
    fields: &ParticleFields,
    near: &Near,
    cache: &mut [CellCache; 2],
    x: Vec3,
) -> (Vec3, Real) {
    let (mut sw, mut sv, mut sw_omega) = (0.0 as Real, Vec3::ZERO, 0.0 as Real);
    let mut nearest = (Real::MAX, usize::MAX);
    for (layer, cache) in near.layers.iter().zip(cache.iter_mut()) {
        // An empty layer (every isotropic kernel has the same size) has no grid to look in.
        if layer.centers.is_empty() {
            continue;
        }
        let r2max = layer.reach * layer.reach;
        let cell = layer.grid.cell(x);
        if cache.cell != Some(cell) {
            cache.n = layer.grid.around(cell, &mut cache.ranges);
            cache.cell = Some(cell);
        }
        for &(s, e) in &cache.ranges[..cache.n] {
            for slot in s as usize..e as usize {
                let d = x - layer.centers[slot];
                let r2 = d.length_squared();
                if r2 >= r2max {
                    continue;
                }
                let j = layer.order[slot] as usize;
                if r2 < nearest.0 {
                    nearest = (r2, j);
                }
                if r2 >= near.bound2[j] {
                    continue;
                }
                let gd = match &k.g {
                    Some(g) => g[j] * d,
                    None => d * k.inv_h[j],
                };
                let q = gd.length();
                if q < 1.0 {
                    let w = k.volume[j] * k.det[j] * unit_cubic(q);
                    let u = fields.velocity[j];
                    sw += w;
                    sv += Vec3::new(u[0] as Real, u[1] as Real, u[2] as Real) * w;
                    sw_omega += fields.vorticity[j] as Real * w;
                }
            }
        }
    }
    if sw > 0.0 {
        return (sv / sw, sw_omega / sw);
    }
    // No kernel reaches x (smoothing moved the vertex out of all of them): the nearest centre
    // among those looked at, or, when none lay within a kernel radius, among all of them (a
    // vertex that far from the fluid is rare, so the scan is too).
    let j = if nearest.1 != usize::MAX {
        Some(nearest.1)
    } else {
        (0..k.center.len()).min_by(|&a, &b| {
            let (da, db) = (
                (k.center[a] - x).length_squared(),
                (k.center[b] - x).length_squared(),
            );
            da.total_cmp(&db)
        })
    };
    match j {
        Some(j) => {
            let u = fields.velocity[j];
            (
                Vec3::new(u[0] as Real, u[1] as Real, u[2] as Real),
                fields.vorticity[j] as Real,
            )
        }
        None => (Vec3::ZERO, 0.0),
    }
}
