//! Implicit incompressible SPH (Ihmsen, Cornelis, Solenthaler, Horvath, Teschner 2014), with
//! Akinci 2012 boundaries, relaxed Jacobi, pressure clamping and a warm start.
//!
//! The pressure Poisson equation is solved in its "pressure acceleration" form:
//!
//!   a^p_i  = -sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2) gradW_ij - sum_b Psi_b (p_i/rho_i^2) gradW_ib
//!   (Ap)_i = dt^2 [ sum_j m_j (a^p_i - a^p_j) . gradW_ij + sum_b Psi_b a^p_i . gradW_ib ]
//!   rho*_i = rho^adv_i + (Ap)_i                                  (predicted density, kg/m^3)
//!   p_i   <- max(0, p_i + omega / a_ii (rho_t - rho*_i))          (relaxed Jacobi, clamped)
//!
//! with the diagonal (IISPH paper, Eq. 12 and Akinci's boundary term)
//!
//!   d_ii = -dt^2 sum_j m_j/rho_i^2 gradW_ij - dt^2 sum_b Psi_b/rho_i^2 gradW_ib
//!   a_ii = sum_j m_j (d_ii - d_ji) . gradW_ij + sum_b Psi_b d_ii . gradW_ib,
//!   d_ji = -dt^2 m_i/rho_i^2 gradW_ji
//!
//! and the advected density (IISPH Eq. 4, boundary velocity v_b for moving solids)
//!
//!   rho^adv_i = rho_i + dt sum_j m_j (v^adv_i - v^adv_j) . gradW_ij + dt sum_b Psi_b (v^adv_i - v_b) . gradW_ib.
//!
//! The target density rho_t is rho0, or the mean density of a fluid sealed in its container
//! (`pressure::target_density`). Convergence is tested on the **true** average compression over
//! all fluid particles, mean_i max(0, rho*_i - rho_t) / rho0, reduced deterministically; a particle with zero pressure
//! counts too, so the solver cannot stop while some particles are still compressed. A second,
//! optional test bounds the largest single compression (`solver.peak_density_error`), so that an
//! impact on a few particles is resolved rather than averaged away.

use crate::primitives::kernel::CubicSpline;
use crate::primitives::lattice::{largest_over_zone, SiteNeighbourhood};
use crate::sim::pressure::SolveStats;
use crate::sim::reduce;
use crate::sim::solids::boundary::BoundaryModel;
use crate::sim::Neighborhood;
use crate::{Real, Vec3};
use glam::DVec3;
use rayon::prelude::*;

/// Share of the relaxed Jacobi's stability limit ([`jacobi_limit`]) the solver uses at most:
/// IISPH's customary omega = 0.5 is 0.70 of the limit at the default support (4 r) and has run
/// every shipped scene; the lattice bound ignores walls and disorder, so the margin stays.
pub const JACOBI_MARGIN: f64 = 0.75;

/// The relaxed Jacobi factor omega above which IISPH's iteration diverges in the bulk of the
/// seeding lattice (spacing `s`, m) for `kernel` (dimensionless).
///
/// For a pressure mode p_j = P exp(i k . x_j) over a uniform lattice, (Ap)_i / (a_ii p_i) is
///
///   lambda(k) = |sum_j sin(k . x_ij) gradW_ij|^2 / sum_j |gradW_ij|^2,
///
/// and the Jacobi error of that mode is multiplied by 1 - omega lambda(k) per iteration, so the
/// iteration converges only for omega < 2 / max_k lambda(k). On the lattice the limit is 0.71 at
/// a support of 4 r, 0.46 at 5 r and 0.27 at 6 r: the paper's 0.5 diverges from about 5 r on
/// (a hydrostatic column then blew up within 8 steps). The maximum is searched on a 25^3 grid
/// over the Brillouin zone [0, pi/s]^3 ([`largest_over_zone`]; lambda is even in each component
/// of k), on the lattice neighbourhood the Rankine gain analysis uses ([`SiteNeighbourhood`];
/// its pairs on the support sphere have zero gradient and add nothing).
pub fn jacobi_limit(kernel: &CubicSpline, s: f64) -> f64 {
    let site = SiteNeighbourhood::new(kernel, s);
    let diagonal: f64 = site.grad.iter().map(|g| g.length_squared()).sum();
    if diagonal <= 0.0 {
        return 1.0;
    }
    let largest = largest_over_zone(s, |k| {
        let sum = site
            .offsets
            .iter()
            .zip(&site.grad)
            .fold(DVec3::ZERO, |acc, (x, g)| acc + *g * k.dot(*x).sin());
        sum.length_squared() / diagonal
    });
    if largest > 0.0 {
        2.0 / largest
    } else {
        1.0
    }
}

/// Solver parameters.
#[derive(Clone, Copy, Debug)]
pub struct IisphParams {
    /// Rest density rho0 (kg/m^3).
    pub rho0: Real,
    /// Fluid particle mass m (kg).
    pub mass: Real,
    /// Convergence threshold on the average compression (fraction of rho0).
    pub tolerance: f64,
    /// Convergence threshold on the largest compression (fraction of rho0); 0 = off.
    pub peak_tolerance: f64,
    /// Minimum iterations.
    pub min_iterations: u32,
    /// Maximum iterations.
    pub max_iterations: u32,
    /// Relaxed Jacobi factor: `solver.omega`, at most [`JACOBI_MARGIN`] times
    /// [`jacobi_limit`] for the kernel in use.
    pub omega: Real,
}

/// Scratch arrays of the solver, reused from step to step.
#[derive(Clone, Debug, Default)]
pub struct Iisph {
    a_ii: Vec<Real>,
    rho_adv: Vec<Real>,
    p_over_rho2: Vec<Real>,
    p_next: Vec<Real>,
    /// Pressure acceleration a^p of the accepted pressure field (m/s^2).
    pub a_p: Vec<Vec3>,
}

impl Iisph {
    /// Solves for the pressure `p` (Pa, warm-started from the previous step's values) given the
    /// densities `rho` and advected velocities `v_adv`, driving the predicted densities to
    /// `target` (kg/m^3, `pressure::target_density`); leaves the pressure acceleration in
    /// `self.a_p`.
    #[allow(clippy::too_many_arguments)]
    pub fn solve(
        &mut self,
        prm: &IisphParams,
        nb: &Neighborhood,
        bnd: &BoundaryModel,
        rho: &[Real],
        v_adv: &[Vec3],
        p: &mut Vec<Real>,
        dt: Real,
        target: Real,
    ) -> SolveStats {
        let n = rho.len();
        for a in [
            &mut self.a_ii,
            &mut self.rho_adv,
            &mut self.p_over_rho2,
            &mut self.p_next,
        ] {
            a.resize(n, 0.0);
        }
        self.a_p.resize(n, Vec3::ZERO);
        self.predict(prm, nb, bnd, rho, v_adv, p, dt);

        let mut stats = SolveStats::default();
        loop {
            self.pressure_acceleration(prm, nb, bnd, rho, p);
            let (sum, max) = self.jacobi_update(prm, nb, bnd, p, dt, target);
            stats.iterations += 1;
            stats.avg_error = if n > 0 { sum / n as f64 } else { 0.0 };
            stats.max_error = max;
            let converged = stats.iterations >= prm.min_iterations
                && stats.avg_error <= prm.tolerance
                && (prm.peak_tolerance <= 0.0 || stats.max_error <= prm.peak_tolerance);
            if converged || stats.iterations >= prm.max_iterations {
                // `a_p` belongs to the current `p`, which is accepted as is.
                return stats;
            }
            std::mem::swap(p, &mut self.p_next);
        }
    }

    /// a_ii, rho^adv and the warm start p = 0.5 p_prev.
    #[allow(clippy::too_many_arguments)]
    fn predict(
        &mut self,
        prm: &IisphParams,
        nb: &Neighborhood,
        bnd: &BoundaryModel,
        rho: &[Real],
        v_adv: &[Vec3],
        p: &mut [Real],
        dt: Real,
    ) {
        let m = prm.mass;
        let dt2 = dt * dt;
        (&mut self.a_ii, &mut self.rho_adv, p)
            .into_par_iter()
            .enumerate()
            .with_min_len(256)
            .for_each(|(i, (a_ii, rho_adv, p_i))| {
                let inv_rho2 = 1.0 / (rho[i] * rho[i]);
                let mut d_ii = Vec3::ZERO;
                let mut div = 0.0;
                let vi = v_adv[i];
                for (j, g) in nb.fluid.pairs_of(i) {
                    d_ii -= g * (m * inv_rho2);
                    div += m * (vi - v_adv[j]).dot(g);
                }
                for (b, g) in nb.boundary.pairs_of(i) {
                    d_ii -= g * (bnd.psi[b] * inv_rho2);
                    div += bnd.psi[b] * (vi - bnd.v[b]).dot(g);
                }
                d_ii *= dt2;
                let mut a = 0.0;
                for (_, g) in nb.fluid.pairs_of(i) {
                    let d_ji = g * (dt2 * m * inv_rho2);
                    a += m * (d_ii - d_ji).dot(g);
                }
                for (b, g) in nb.boundary.pairs_of(i) {
                    a += bnd.psi[b] * d_ii.dot(g);
                }
                *a_ii = a;
                *rho_adv = rho[i] + dt * div;
                *p_i *= 0.5;
            });
    }

    /// a^p from the current pressure field.
    fn pressure_acceleration(
        &mut self,
        prm: &IisphParams,
        nb: &Neighborhood,
        bnd: &BoundaryModel,
        rho: &[Real],
        p: &[Real],
    ) {
        let pr = &mut self.p_over_rho2;
        pr.par_iter_mut()
            .enumerate()
            .with_min_len(1024)
            .for_each(|(i, q)| *q = p[i] / (rho[i] * rho[i]));
        let pr = &self.p_over_rho2;
        let m = prm.mass;
        self.a_p
            .par_iter_mut()
            .enumerate()
            .with_min_len(256)
            .for_each(|(i, a)| {
                let mut acc = Vec3::ZERO;
                let pi = pr[i];
                for (j, g) in nb.fluid.pairs_of(i) {
                    acc -= g * (m * (pi + pr[j]));
                }
                for (b, g) in nb.boundary.pairs_of(i) {
                    acc -= g * (bnd.psi[b] * pi);
                }
                *a = acc;
            });
    }

    /// Predicted density of the current `p`, its compression above `target` (sum, max over
    /// particles, deterministic, fraction of rho0) and the next Jacobi iterate in `p_next`.
    fn jacobi_update(
        &mut self,
        prm: &IisphParams,
        nb: &Neighborhood,
        bnd: &BoundaryModel,
        p: &[Real],
        dt: Real,
        target: Real,
    ) -> (f64, f64) {
        let (a_p, a_ii, rho_adv) = (&self.a_p, &self.a_ii, &self.rho_adv);
        let m = prm.mass;
        let dt2 = dt * dt;
        let rho0 = prm.rho0;
        reduce::update_sum_max(&mut self.p_next, |i, out| {
            let ai = a_p[i];
            let mut ap = 0.0;
            for (j, g) in nb.fluid.pairs_of(i) {
                ap += m * (ai - a_p[j]).dot(g);
            }
            for (b, g) in nb.boundary.pairs_of(i) {
                ap += bnd.psi[b] * ai.dot(g);
            }
            let rho_star = rho_adv[i] + dt2 * ap;
            *out = if a_ii[i].abs() > 1.0e-30 {
                (p[i] + prm.omega / a_ii[i] * (target - rho_star)).max(0.0)
            } else {
                0.0
            };
            ((rho_star - target) / rho0).max(0.0) as f64
        })
    }
}
