//! Divergence-free SPH (Bender & Koschier, "Divergence-free SPH for incompressible and viscous
//! fluids", IEEE TVCG 2017; SCA 2015), with Akinci 2012 boundaries.
//!
//! Two solvers share one stiffness factor per particle (Eq. 9 of the TVCG paper, written with the
//! rest volumes V_j = m_j / rho0 and V_b = Psi_b / rho0):
//!
//!   alpha_i = 1 / ( |sum_j V_j gradW_ij + sum_b V_b gradW_ib|^2 + sum_j |V_j gradW_ij|^2 )
//!
//! A pressure-like field kappa_i (m^2/s^2) acts on the velocity as
//!
//!   a^p_i = -sum_j V_j (kappa_i + kappa_j) gradW_ij - kappa_i sum_b V_b gradW_ib      (m/s^2)
//!
//! which, for a lone kappa_i, changes the predicted relative density by -dt^2 kappa_i / alpha_i.
//! Each iteration measures the predicted error e_i of the current velocity v = v0 + dt a^p and
//! adds kappa_i = e_i alpha_i / dt^2 (a Jacobi step; e_i is clamped at 0, so only compression
//! and expansion-free divergence are corrected, as in the paper):
//!
//! * **density solver** (before the position update): e_i = rho_i/rho0 - rho_t/rho0 + dt D_i
//!   (rho_t: rho0, or the mean density of a fluid sealed in its container,
//!   `pressure::target_density`), with the
//!   velocity divergence D_i = sum_j V_j (v_i - v_j) . gradW_ij + sum_b V_b (v_i - v_b) . gradW_ib
//!   (1/s); converged when the mean error over all particles is below the tolerance;
//! * **divergence solver** (on the velocity at the start of the step): e_i = dt D_i, for
//!   particles with at least 20 neighbours (the others sit at the free surface, where divergence
//!   is physical); converged when the mean is below its tolerance (fraction of rho0 per step).
//!
//! There is no warm start: the kappa increments are clamped at zero, so a warm-start push cannot
//! be taken back within the step, and it pumps energy into a resting column (hydrostatic scene
//! at r = 1 cm: kinetic energy 5e-3 J after 3 s with half the previous kappa, 4e-5 J without,
//! IISPH 2e-5 J). The kappa accumulated by both solves of a step (each carries part of the
//! load) is reported as the pressure p_i = kappa_i rho_i^2 / rho0 (Pa), which makes a^p the
//! same expression as IISPH's (-sum m (p_i/rho_i^2 + p_j/rho_j^2) gradW), so that frames and free
//! solids read one pressure field whichever solver ran.

use crate::sim::pressure::iisph::IisphParams;
use crate::sim::pressure::SolveStats;
use crate::sim::reduce;
use crate::sim::solids::boundary::BoundaryModel;
use crate::sim::Neighborhood;
use crate::{Real, Vec3};
use rayon::prelude::*;

/// Particles with fewer neighbours (fluid and boundary) are left out of the divergence solve.
const MIN_DIVERGENCE_NEIGHBOURS: usize = 20;

/// Solver parameters: the density solver shares IISPH's (rest density, mass, tolerances,
/// iteration bounds; the Jacobi factor is unused), plus the divergence solver's tolerance.
#[derive(Clone, Copy, Debug)]
pub struct DfsphParams {
    /// Rest density, mass, density-solver tolerances and iteration bounds.
    pub density: IisphParams,
    /// Divergence solver: tolerance on the mean density change per step (fraction of rho0);
    /// 0 switches the divergence solver off.
    pub divergence_tolerance: f64,
}

/// Scratch arrays of the solver, reused from step to step.
#[derive(Clone, Debug, Default)]
pub struct Dfsph {
    alpha: Vec<Real>,
    base: Vec<Real>,
    kappa: Vec<Real>,
    kappa_sum: Vec<Real>,
    /// Pressure acceleration a^p of the last density solve (m/s^2).
    pub a_p: Vec<Vec3>,
    /// Velocity correction of the last divergence solve, as an acceleration (m/s^2).
    a_div: Vec<Vec3>,
    /// Accumulated kappa of the last divergence solve (m^2/s^2).
    kappa_div: Vec<Real>,
}

/// Which error a solve drives to zero.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Target {
    Density,
    Divergence,
}

impl Dfsph {
    /// The factors alpha_i of the current neighbourhood (call once per step, before either
    /// solve).
    pub fn prepare(&mut self, prm: &DfsphParams, nb: &Neighborhood, bnd: &BoundaryModel) {
        let v_fluid = prm.density.mass / prm.density.rho0;
        let rho0 = prm.density.rho0;
        let n = nb.fluid.len();
        self.alpha.resize(n, 0.0);
        self.alpha
            .par_iter_mut()
            .enumerate()
            .with_min_len(256)
            .for_each(|(i, alpha)| {
                let mut sum = Vec3::ZERO;
                let mut sq = 0.0;
                for (_, g) in nb.fluid.pairs_of(i) {
                    let g = g * v_fluid;
                    sum += g;
                    sq += g.length_squared();
                }
                for (b, g) in nb.boundary.pairs_of(i) {
                    sum += g * (bnd.psi[b] / rho0);
                }
                let d = sum.length_squared() + sq;
                *alpha = if d > 1e-30 { 1.0 / d } else { 0.0 };
            });
    }

    /// Divergence solve: corrects `v` (m/s) in place so that its divergence vanishes.
    pub fn solve_divergence(
        &mut self,
        prm: &DfsphParams,
        nb: &Neighborhood,
        bnd: &BoundaryModel,
        v: &mut [Vec3],
        dt: Real,
    ) -> SolveStats {
        self.kappa_div.clear();
        if prm.divergence_tolerance <= 0.0 {
            return SolveStats::default();
        }
        let n = v.len();
        self.base.clear();
        self.base.resize(n, 0.0);
        let stats = self.iterate(
            prm,
            nb,
            bnd,
            v,
            dt,
            Target::Divergence,
            (prm.divergence_tolerance, 0.0, 1),
        );
        std::mem::swap(&mut self.a_div, &mut self.a_p);
        std::mem::swap(&mut self.kappa_div, &mut self.kappa_sum);
        v.par_iter_mut()
            .zip(&self.a_div)
            .with_min_len(1024)
            .for_each(|(v, a)| *v += *a * dt);
        stats
    }

    /// Density solve: finds the pressure acceleration `self.a_p` that makes the density
    /// predicted from `v_adv + dt a_p` match `target` (kg/m^3, rho0 or the mean density of a
    /// sealed fluid, `pressure::target_density`); writes this step's pressure to `p` (Pa).
    #[allow(clippy::too_many_arguments)]
    pub fn solve_density(
        &mut self,
        prm: &DfsphParams,
        nb: &Neighborhood,
        bnd: &BoundaryModel,
        rho: &[Real],
        v_adv: &[Vec3],
        p: &mut [Real],
        dt: Real,
        target: Real,
    ) -> SolveStats {
        let rho0 = prm.density.rho0;
        self.base.clear();
        let t = target / rho0;
        self.base.extend(rho.iter().map(|&r| r / rho0 - t));
        let stats = self.iterate(
            prm,
            nb,
            bnd,
            v_adv,
            dt,
            Target::Density,
            (
                prm.density.tolerance,
                prm.density.peak_tolerance,
                prm.density.min_iterations,
            ),
        );
        p.par_iter_mut()
            .enumerate()
            .with_min_len(1024)
            .for_each(|(i, p)| {
                let k = self.kappa_sum[i] + self.kappa_div.get(i).copied().unwrap_or(0.0);
                *p = k * rho[i] * rho[i] / rho0
            });
        stats
    }

    /// Jacobi iterations on `target` from the velocity `v0`. Leaves the acceleration in `self.a_p` and the accumulated kappa
    /// in `self.kappa_sum`.
    #[allow(clippy::too_many_arguments)]
    fn iterate(
        &mut self,
        prm: &DfsphParams,
        nb: &Neighborhood,
        bnd: &BoundaryModel,
        v0: &[Vec3],
        dt: Real,
        target: Target,
        (tolerance, peak, min_iterations): (f64, f64, u32),
    ) -> SolveStats {
        let n = v0.len();
        self.a_p.clear();
        self.a_p.resize(n, Vec3::ZERO);
        self.kappa_sum.clear();
        self.kappa_sum.resize(n, 0.0);
        self.kappa.clear();
        self.kappa.resize(n, 0.0);
        let mut stats = SolveStats::default();
        if n == 0 {
            return stats;
        }
        loop {
            let (sum, max) = self.measure(prm, nb, bnd, v0, dt, target);
            stats.avg_error = sum / n as f64;
            stats.max_error = max;
            let converged = stats.iterations >= min_iterations
                && stats.avg_error <= tolerance
                && (peak <= 0.0 || stats.max_error <= peak);
            if converged || stats.iterations >= prm.density.max_iterations {
                return stats;
            }
            self.apply_kappa(prm, nb, bnd);
            stats.iterations += 1;
        }
    }

    /// Predicted error of the velocity v0 + dt a^p: sets kappa_i = e_i alpha_i / dt^2 and
    /// returns the sum and the maximum of e_i (deterministic).
    #[allow(clippy::too_many_arguments)]
    fn measure(
        &mut self,
        prm: &DfsphParams,
        nb: &Neighborhood,
        bnd: &BoundaryModel,
        v0: &[Vec3],
        dt: Real,
        target: Target,
    ) -> (f64, f64) {
        let v_fluid = prm.density.mass / prm.density.rho0;
        let rho0 = prm.density.rho0;
        let (a, alpha, base) = (&self.a_p, &self.alpha, &self.base);
        let inv_dt2 = 1.0 / (dt * dt);
        reduce::update_sum_max(&mut self.kappa, |i, kappa| {
            let vi = v0[i] + a[i] * dt;
            let count = nb.fluid.range(i).len() + nb.boundary.range(i).len();
            if target == Target::Divergence && count < MIN_DIVERGENCE_NEIGHBOURS {
                *kappa = 0.0;
                return 0.0;
            }
            let mut div = 0.0;
            for (j, g) in nb.fluid.pairs_of(i) {
                div += (vi - v0[j] - a[j] * dt).dot(g);
            }
            div *= v_fluid;
            for (b, g) in nb.boundary.pairs_of(i) {
                div += (vi - bnd.v[b]).dot(g) * (bnd.psi[b] / rho0);
            }
            let e = (base[i] + dt * div).max(0.0);
            *kappa = e * alpha[i] * inv_dt2;
            e as f64
        })
    }

    /// Adds the acceleration of the current `kappa` to `a_p` and `kappa` to `kappa_sum`.
    fn apply_kappa(&mut self, prm: &DfsphParams, nb: &Neighborhood, bnd: &BoundaryModel) {
        let v_fluid = prm.density.mass / prm.density.rho0;
        let rho0 = prm.density.rho0;
        let kappa = &self.kappa;
        (&mut self.a_p, &mut self.kappa_sum)
            .into_par_iter()
            .enumerate()
            .with_min_len(256)
            .for_each(|(i, (a, ks))| {
                let ki = kappa[i];
                let mut acc = Vec3::ZERO;
                for (j, g) in nb.fluid.pairs_of(i) {
                    acc -= g * (v_fluid * (ki + kappa[j]));
                }
                if ki != 0.0 {
                    for (b, g) in nb.boundary.pairs_of(i) {
                        acc -= g * (ki * bnd.psi[b] / rho0);
                    }
                }
                *a += acc;
                *ks += ki;
            });
    }
}
