//! Akinci et al. 2012 boundary particles ("Versatile rigid-fluid coupling for incompressible
//! SPH"): solid surfaces sampled with one layer of particles whose contribution to a fluid
//! particle's density is weighted by their volume, so that irregular sampling does not matter:
//!
//!   V_b = 1 / sum_k W_bk   (k over the boundary particles of the same body, self included)
//!   Psi_b = rho0 V_b        (kg), rho_i += sum_b Psi_b W_ib
//!
//! Volumes are computed once per body, at rest: a rigid motion does not change them. Each
//! particle carries a velocity `v` (zero for static solids); moving bodies update `x` and `v`
//! every step from their pose, v_b = dP/dt x_rest, which enters the density change, the
//! pressure solve and the boundary friction.

use crate::primitives::kernel::CubicSpline;
use crate::primitives::neighbors::{self, Grid};
use crate::sim::solids::bodies::Bodies;
use crate::sim::solids::geometry::Shape;
use crate::{Real, Vec3};
use rayon::prelude::*;

/// All boundary particles of a scene, in z-order.
#[derive(Clone, Debug, Default)]
pub struct BoundaryModel {
    /// Positions (m).
    pub x: Vec<Vec3>,
    /// Velocities (m/s).
    pub v: Vec<Vec3>,
    /// Psi_b = rho0 V_b (kg).
    pub psi: Vec<Real>,
    /// Index of the scene `[[boundary]]` entry each particle belongs to.
    pub body: Vec<u32>,
    /// Positions in the body's rest placement (m), for moving bodies.
    pub rest: Vec<Vec3>,
    /// Index of each particle in the initial sampling: ties in the z-order of moving
    /// boundaries are broken by it, so that the order (and with it every neighbour sum) depends
    /// only on the time, not on the history, and a resumed run matches an uninterrupted one.
    pub id: Vec<u32>,
    /// Cell grid over `x` (cell = kernel support).
    pub grid: Grid,
    /// Largest boundary particle speed of the current pose (m/s).
    pub max_speed: f64,
}

impl BoundaryModel {
    /// Samples `shapes` at spacing `spacing`, each surface moved `offset` into its solid (m), and
    /// computes the Akinci volumes for rest density `rho0` (kg/m^3).
    pub fn new(
        shapes: &[Shape],
        kernel: &CubicSpline,
        spacing: f64,
        offset: f64,
        rho0: Real,
    ) -> Self {
        let mut x = Vec::new();
        let mut body = Vec::new();
        for (i, s) in shapes.iter().enumerate() {
            let pts = s.sample_surface(spacing, offset);
            body.extend(std::iter::repeat_n(i as u32, pts.len()));
            x.extend(pts);
        }
        let perm = neighbors::z_order(&x, kernel.support());
        let x = neighbors::permute(&x, &perm);
        let body = neighbors::permute(&body, &perm);
        let grid = Grid::build(&x, kernel.support());
        let (list, _, _) = neighbors::build(kernel, &x, &grid, &x, &grid, true, None, None);
        let psi = (0..x.len())
            .into_par_iter()
            .map(|b| {
                let mut sum = kernel.w_zero();
                for &k in list.of(b) {
                    if body[k as usize] == body[b] {
                        sum += kernel.w((x[b] - x[k as usize]).length());
                    }
                }
                rho0 / sum
            })
            .collect();
        let v = vec![Vec3::ZERO; x.len()];
        Self {
            id: (0..x.len() as u32).collect(),
            rest: x.clone(),
            x,
            v,
            psi,
            body,
            grid,
            max_speed: 0.0,
        }
    }

    /// Moves the particles of moving bodies to their pose at time `t` (s), with velocities
    /// from each body's velocity field, and rebuilds the z-order and the cell grid of cell
    /// size `cell` (m).
    pub fn move_to(&mut self, bodies: &Bodies, t: f64, cell: Real) {
        let kinematics = bodies.kinematics(t);
        let to_real = |p: glam::DVec3| Vec3::new(p.x as Real, p.y as Real, p.z as Real);
        (&mut self.x, &mut self.v)
            .into_par_iter()
            .zip(&self.rest)
            .zip(&self.body)
            .for_each(|(((x, v), rest), &k)| {
                if let Some((pose, a, b)) = &kinematics[k as usize] {
                    let r = glam::DVec3::new(rest.x as f64, rest.y as f64, rest.z as f64);
                    let w = pose.transform_point3(r);
                    *x = to_real(w);
                    *v = to_real(*a * w + *b);
                }
            });
        self.max_speed = crate::sim::diagnostics::max_speed(&self.v);
        let inv = 1.0 / cell;
        let mut keyed: Vec<(u64, u32, u32)> = self
            .x
            .par_iter()
            .zip(&self.id)
            .enumerate()
            .map(|(i, (&x, &id))| (neighbors::morton(neighbors::cell_of(x, inv)), id, i as u32))
            .collect();
        keyed.par_sort_unstable();
        let perm: Vec<u32> = keyed.into_iter().map(|(_, _, i)| i).collect();
        if perm.iter().enumerate().any(|(k, &p)| p as usize != k) {
            self.id = neighbors::permute(&self.id, &perm);
            self.x = neighbors::permute(&self.x, &perm);
            self.v = neighbors::permute(&self.v, &perm);
            self.psi = neighbors::permute(&self.psi, &perm);
            self.body = neighbors::permute(&self.body, &perm);
            self.rest = neighbors::permute(&self.rest, &perm);
        }
        self.grid = Grid::build(&self.x, cell);
    }

    /// Number of boundary particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True when the scene has no solid.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
}

/// Kernel sum over a square lattice layer of spacing `s` at distance `d` (m) from a point,
/// in 1/m^3.
fn layer_sum(kernel: &CubicSpline, s: f64, d: f64) -> f64 {
    let h = kernel.support() as f64;
    let n = (h / s).ceil() as i64 + 1;
    let mut sum = 0.0;
    for i in -n..=n {
        for j in -n..=n {
            let l2 = ((i * i + j * j) as f64) * s * s;
            sum += kernel.w((d * d + l2).sqrt() as Real) as f64;
        }
    }
    sum
}

/// Kernel sum over a cubic lattice of spacing `s` around one of its sites, self included (1/m^3).
/// The fluid particle mass m = rho0 / lattice_sum makes a seeded lattice start at rest density.
pub fn lattice_sum(kernel: &CubicSpline, s: f64) -> f64 {
    let h = kernel.support() as f64;
    let n = (h / s).ceil() as i64;
    (-n..=n)
        .map(|k| layer_sum(kernel, s, (k as f64 * s).abs()))
        .sum()
}

/// The fraction of rho0 that a particle on a flat free surface of a fluid lattice (spacing `s`)
/// lacks: the kernel sum of the lattice layers that would lie beyond the surface (0.15 at the
/// default support of 4 r). A free surface as large as the kernel leaves some particle at least
/// this short.
pub fn free_surface_deficit(kernel: &CubicSpline, s: f64) -> f64 {
    let h = kernel.support() as f64;
    (1..=((h / s).ceil() as i64))
        .map(|k| layer_sum(kernel, s, k as f64 * s))
        .sum::<f64>()
        / lattice_sum(kernel, s)
}

/// Distance (m) between a flat Akinci boundary layer (sampled at spacing `s`) and the first layer
/// of a fluid lattice (spacing `s`) at which the fluid particle's density is exactly rho0.
///
/// A fluid lattice particle next to a wall lacks the lattice layers behind the wall; the Akinci
/// layer, weighted by V_b = 1/(layer sum), must supply exactly what they would have. At a distance
/// of one spacing Akinci's single layer over-supplies (about 6 % for a support of 4r), so the calm
/// distance is slightly larger (about 1.1 s); it is found by bisection since it depends on the
/// kernel support.
pub fn calm_wall_distance(kernel: &CubicSpline, s: f64) -> f64 {
    let layer0 = layer_sum(kernel, s, 0.0);
    // Contribution the missing fluid layers would give (as a fraction of rho0): layers at s, 2s, ...
    let h = kernel.support() as f64;
    let missing = free_surface_deficit(kernel, s);
    let akinci = |d: f64| layer_sum(kernel, s, d) / layer0;
    let (mut lo, mut hi) = (0.25 * s, h);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if akinci(mid) > missing {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}
