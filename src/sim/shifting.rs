//! Particle shifting: after each step every fluid particle is moved a little down the gradient of
//! the particle concentration, so that the particles keep an even arrangement (Fickian form of
//! Lind, Xu, Stansby & Rogers 2012, with the speed-scaled coefficient of Skillen, Lind, Stansby &
//! Rogers 2013). Off unless the scene sets `solver.shifting`.
//!
//! Why: on a disordered particle set the kernel sums are biased (at the default support 4 r the
//! lattice sum of the kernel's Laplacian is 2.8 times the kernel sum per square spacing), and the
//! pressure solve, which holds every particle at rho0, turns that bias into particle noise that
//! viscosity then damps. On the Taylor-Green vortex plain IISPH loses most of the vortex that
//! way (docs/study.md, "Plain IISPH over-dissipates"); keeping the arrangement even keeps it.
//!
//! The displacement of fluid particle i in a step of dt seconds (m):
//!
//!   dr_i = -D_i grad C_i,
//!   grad C_i = sum_j (m / rho_j) grad W_ij + sum_b (Psi_b / rho0) grad W_ib   (1/m)
//!
//! with C the concentration (the volume-weighted kernel sum; fluid and boundary neighbours both
//! count, so that particles are not drawn into the walls) and the diffusion coefficient (m^2)
//!
//!   D_i = min(A d |v_i| dt, D_max)        (Skillen et al. 2013; d = 2r)
//!
//! where A (dimensionless) is `solver.shifting`. A d |v| dt makes the shift per second
//! independent of the time step. The cap D_max is this module's own: the shift is an explicit
//! diffusion step of the concentration, C <- C - D M C for a displacement mode of the seeding
//! lattice with the matrix M(k) = sum_y V H(y) (1 - cos k.y), H the Hessian of W (1/m^2 after
//! the volume V). It damps every mode without overshoot only while D max_k lambda(M(k)) <= 1, and
//! amplifies the lattice's checkerboard mode beyond 2 (measured: uncapped, the dam break's
//! impact, at up to 6.6 m/s and dt 1 ms, took D to 1.3 d^2 and raised its largest compression).
//! [`diffusion_limit`] computes 1 / max lambda when the world is built (0.235 d^2 at the default
//! support), and D_max is [`DIFFUSION_MARGIN`] of it.
//!
//! Where the concentration has a real gradient, at free surfaces and wall layers, the shift is
//! a drift of its own rather than a smoothing of disorder; it is held to [`DRIFT_LIMIT`] times
//! the particle's own displacement in the step.
//!
//! Velocities are not changed (the shift carries each particle's velocity with it), so momentum
//! is conserved exactly. A particle at rest is not shifted, so neither is a fluid at rest.

use crate::primitives::kernel::CubicSpline;
use crate::primitives::lattice::{largest_over_zone, SiteNeighbourhood};
use crate::sim::Neighborhood;
use crate::{Real, Vec3};
use glam::DMat3;

/// D_max over the lattice's monotone diffusion limit [`diffusion_limit`]. Measured on the
/// reference dam break (A = 4, before the drift limit was added; 2026-12-23): with D uncapped
/// (the shift only held below 0.1 d) the largest measured compression reached 5.4 % (4.3 %
/// without shifting), at half the limit 2.8 %, at a quarter 2.0 %; on the Taylor-Green vortex
/// (20 d cell, dt 2.5 ms) a quarter keeps 0.0987 of the energy at 1 s where the uncapped shift
/// keeps 0.1009 (docs/study.md, "Particle shifting").
pub const DIFFUSION_MARGIN: f64 = 0.25;

/// Largest shift per step as a fraction kappa of the particle's own displacement |v| dt.
/// Where C has a real gradient (a free surface, a wall layer: |grad C| d = 0.51 on a flat free
/// surface of the lattice at the default support) the shift A d |grad C| |v| is a drift of its
/// own, as fast as the particle at A d |grad C| = 1, and it lifts fluid against gravity without
/// work: uncapped, a hydrostatic column at A = 4 gained 900 times plain IISPH's kinetic energy
/// in 2 s (the settling motion feeds the shift, the shift feeds the motion). Below kappa the drift
/// stays a fraction of the motion that drives it; in the disordered interior the shift is
/// smaller than that anyway (measured, docs/study.md).
pub const DRIFT_LIMIT: Real = 0.5;

/// The shifting parameters of a run.
#[derive(Clone, Copy, Debug)]
pub struct Shifting {
    /// Skillen's coefficient A (dimensionless): D = A d |v| dt.
    pub coefficient: Real,
    /// Particle spacing d = 2r (m).
    pub spacing: Real,
    /// Largest diffusion coefficient D_max (m^2).
    pub max_diffusion: Real,
}

impl Shifting {
    /// Shifting with coefficient `a` for `kernel` on the seeding lattice of spacing `spacing` (m).
    pub fn new(a: f64, kernel: &CubicSpline, spacing: f64) -> Self {
        Self {
            coefficient: a as Real,
            spacing: spacing as Real,
            max_diffusion: (DIFFUSION_MARGIN * diffusion_limit(kernel, spacing)) as Real,
        }
    }

    /// The displacement dr_i = -min(A d |v_i| dt, D_max) grad C_i (m) of fluid particle `i`
    /// moving at `speed` = |v_i| (m/s, its new velocity) in a step of `dt` seconds, with the
    /// concentration gradient of `c` (the neighbour lists and densities of the step's start).
    #[inline]
    pub fn displacement(&self, i: usize, speed: Real, dt: Real, c: &Concentration) -> Vec3 {
        let step = speed * dt;
        let diffusion = (self.coefficient * self.spacing * step).min(self.max_diffusion);
        if diffusion <= 0.0 {
            return Vec3::ZERO;
        }
        let shift = c.gradient(i) * -diffusion;
        let (length, limit) = (shift.length(), DRIFT_LIMIT * step);
        if length > limit {
            shift * (limit / length)
        } else {
            shift
        }
    }
}

/// What the concentration gradient grad C_i reads: the neighbour lists and densities at x^n.
pub struct Concentration<'a> {
    /// Fluid densities rho_j (kg/m^3).
    pub rho: &'a [Real],
    /// Fluid particle mass m (kg).
    pub mass: Real,
    /// Rest density rho0 (kg/m^3).
    pub rho0: Real,
    /// Boundary masses Psi_b = rho0 V_b (kg).
    pub boundary_psi: &'a [Real],
    /// The step's neighbour lists.
    pub nb: &'a Neighborhood,
}

impl Concentration<'_> {
    /// grad C_i = sum_j (m / rho_j) grad W_ij + sum_b (Psi_b / rho0) grad W_ib (1/m).
    #[inline]
    pub fn gradient(&self, i: usize) -> Vec3 {
        let mut grad = Vec3::ZERO;
        for (j, g) in self.nb.fluid.pairs_of(i) {
            grad += g * (self.mass / self.rho[j]);
        }
        for (b, g) in self.nb.boundary.pairs_of(i) {
            grad += g * (self.boundary_psi[b] / self.rho0);
        }
        grad
    }
}

/// The monotone limit 1 / max_k lambda_max(M(k)) (m^2) of the shift as a diffusion step, for
/// `kernel` on the seeding lattice of spacing `s` (m): M(k) = sum_y V H(y) (1 - cos k.y), with H
/// the Hessian of W at the neighbour offset y and V the lattice volume. 0.235 s^2 at the default
/// support of 4 r, 0.440 s^2 at 4.5 r, 0.649 s^2 at 5 r. The maximum is searched on a 25^3 grid
/// over [0, pi/s]^3 (M is even in each component of k and symmetric under their permutations),
/// as for the Jacobi limit (`pressure::iisph::jacobi_limit`); at 4 r it lies at the zone
/// boundary, k = (pi/s, 0, 0).
pub fn diffusion_limit(kernel: &CubicSpline, s: f64) -> f64 {
    let site = SiteNeighbourhood::new(kernel, s);
    let hessians: Vec<DMat3> = site
        .offsets
        .iter()
        .zip(&site.edge)
        .map(|(&y, &edge)| {
            if edge {
                return DMat3::ZERO;
            }
            let r = y.length();
            let (d1, d2) = kernel.radial_derivatives(r);
            let e = y / r;
            let ee = DMat3::from_cols(e * e.x, e * e.y, e * e.z);
            (ee * d2 + (DMat3::IDENTITY - ee) * (d1 / r)) * site.volume
        })
        .collect();
    let largest = largest_over_zone(s, |k| {
        let m = site
            .offsets
            .iter()
            .zip(&hessians)
            .fold(DMat3::ZERO, |acc, (y, h)| {
                acc + *h * (1.0 - k.dot(*y).cos())
            });
        largest_eigenvalue(&m)
    });
    1.0 / largest
}

/// The largest eigenvalue of a symmetric 3 x 3 matrix, in closed form (the trigonometric
/// solution of the characteristic cubic; Smith 1961). Written here because glam has no
/// eigen-solver and a linear-algebra crate for one 3 x 3 at start-up is not worth the dependency.
fn largest_eigenvalue(m: &DMat3) -> f64 {
    let (a, b, c) = (m.x_axis, m.y_axis, m.z_axis);
    let off = b.x * b.x + c.x * c.x + c.y * c.y;
    let q = (a.x + b.y + c.z) / 3.0;
    let p2 = (a.x - q).powi(2) + (b.y - q).powi(2) + (c.z - q).powi(2) + 2.0 * off;
    if p2 <= 1e-300 {
        return q;
    }
    let p = (p2 / 6.0).sqrt();
    let shifted = (*m - DMat3::IDENTITY * q) * (1.0 / p);
    let half_det = (shifted.determinant() / 2.0).clamp(-1.0, 1.0);
    q + 2.0 * p * (half_det.acos() / 3.0).cos()
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    #[test]
    fn largest_eigenvalue_of_known_matrices() {
        let diag = DMat3::from_diagonal(DVec3::new(-1.0, 3.0, 2.0));
        assert!((largest_eigenvalue(&diag) - 3.0).abs() < 1e-12);
        // [[2, 1, 0], [1, 2, 0], [0, 0, 1]]: eigenvalues 3, 1, 1.
        let m = DMat3::from_cols(
            DVec3::new(2.0, 1.0, 0.0),
            DVec3::new(1.0, 2.0, 0.0),
            DVec3::new(0.0, 0.0, 1.0),
        );
        assert!((largest_eigenvalue(&m) - 3.0).abs() < 1e-12);
    }

    /// The limits quoted in the module, computed independently in numpy (the same 25^3 grid, the
    /// analytic Hessian of the cubic spline, eigvalsh): 1/4.2609, 1/2.2732 and 1/1.5415 of s^2
    /// at supports 4, 4.5 and 5 r (a 49^3 grid gives 4.2609, 2.2732, 1.5434). The tolerance,
    /// 0.1 %, covers the single-precision support radius the kernel is built from.
    #[test]
    fn diffusion_limit_matches_the_lattice_spectrum() {
        let s = 0.01;
        for (support, mu) in [(4.0, 4.2609), (4.5, 2.2732), (5.0, 1.5415)] {
            let kernel = CubicSpline::new((support * 0.5 * s) as Real);
            let limit = diffusion_limit(&kernel, s) / (s * s);
            assert!(
                (1.0 / limit - mu).abs() < 1e-3 * mu,
                "support {support} r: 1/limit {} s^-2, numpy {mu}",
                1.0 / limit
            );
        }
    }
}
