//! The refinement's potential induction (`turbulence.induction = "potential"`): the velocity
//! of the Rankine cores superposed over the whole fluid instead of truncated at the kernel
//! support.
//!
//! The Rankine sum of Eq. (15) adds each core's induced velocity within one kernel support. Its
//! lattice gain therefore falls as k^2 towards long waves (0.05 for a 20 d Taylor-Green cell),
//! so the loss of a large vortex is hardly given back. Superposing the cores' far fields is the
//! Biot-Savart law, which this module evaluates through its Poisson equation:
//!
//!   dv = s beta^2 curl psi,   -lap psi = dOmega                                  (m/s; m^2/s)
//!
//! - lap is Brookshaw's SPH Laplacian, lap(A)_i = sum_j c_ij (A_j - A_i) with
//!   c_ij = -2 V x_ij . gradW_ij / (r^2 + 0.01 h^2) >= 0 (1/m^2), over fluid and boundary
//!   neighbours; psi = 0 on boundary particles, and the diagonal sum_j c_ij is raised to the full
//!   lattice sum where neighbours are missing, so psi = 0 also holds at the free surface (a
//!   zero-flux free surface let the river lose a fifth of its energy; docs/study.md).
//! - curl is Eq. (6)'s, curl(psi)_i = sum_j V (psi_i - psi_j) x gradW_ij, boundary neighbours
//!   with psi = 0.
//! - V is the particle's own volume m/rho_i for fluid pairs and Psi_b / rho0 for boundary pairs:
//!   every sum over the pairs is taken in pass 2 of the neighbour build
//!   ([`crate::primitives::neighbors::rebuild`], [`FluidPairs`], [`BoundaryPairs`]), which
//!   visits every pair and evaluates its gradient anyway but sums before the densities are
//!   known, as Eq. (6)'s curl of the velocity there does. The induction then has no pass over
//!   the pairs of its own ([`Potential::induce`] is per particle). The fluid pairs' weights
//!   c'_ij come from the pass, computed with the kernel's factors several pairs per vector
//!   ([`PairSum::laplacian_eta2`]). On the seeding lattice the volumes are all equal, so the
//!   analysis below is unchanged.
//! - psi is a per-particle state ([`crate::sim::particles::Fluid::psi`]). Each step does one
//!   relaxed Jacobi sweep, warm-started from the last step's psi, from the same sums that take
//!   the curl of the psi it starts from: psi lags dOmega by one step, which the analysis below
//!   includes.
//! - s = 1 / max_k g_P(k) ([`gain::potential_peak`]; 0.957 at the default support), so that the
//!   peak lattice gain is beta^2, as for the Rankine sum.
//! - dOmega is measured as for the Rankine sum, with the loss that the scene's physical
//!   viscosity accounts for kept back ([`Potential::induce`]): the refinement restores what
//!   the artificial viscosity and the discretisation take, not the physical decay.
//!
//! **Why it cannot amplify** (the linear analysis on the seeding lattice of [`gain`]). At
//! convergence the curl of dv over dOmega is g(k) = s beta^2 g_P(k) <= beta^2 for every mode.
//! The relaxed sweep multiplies a mode's error by rho = 1 - w lambda_B / D with w =
//! [`RELAXATION`]; lambda_B / D is at most 1.36 at the default support, so 0 <= rho < 1 and psi
//! follows dOmega as a first-order low-pass with unit gain at rest. For a mode that keeps the
//! factor s' of its refined vorticity per step, the loop with the one-step lag has the
//! characteristic polynomial z^2 - (s' + rho) z + s' rho - g (1 - rho)(1 - s'), whose roots are
//! real and lie in (-1, 1) for 0 <= g < 1: p(1) = (1 - s')(1 - rho)(1 - g) > 0 and
//! p(-1) = (1 + s')(1 + rho) - g (1 - rho)(1 - s') > 0.
//!
//! **Every k-th step** (`turbulence.interval` k, 3 by default). The loss is measured and psi is
//! relaxed on every step, as above; the velocity is corrected on every k-th step only, by
//! s beta^2 curl of the potentials that the steps since the last correction started from,
//! summed per particle ([`crate::sim::particles::Fluid::pending`]). The curl is linear, so that
//! is what k corrections of s beta^2 curl psi would have added, taken at once. Between
//! corrections the step's velocity is unchanged, so its refined vorticity is omega^n (the
//! viscosity pass copies it instead of summing the curl), and pass 2 takes the curl of the sum
//! on the correction steps only. (The kept-back Laplacian stays a per-step sum: measured on
//! correction steps only and kept per particle for the steps between, it let the column at
//! rest keep 3.1 times plain IISPH's energy, above the 3 times of its test; docs/study.md.)
//! Per lattice mode, a window of k steps maps (w~, Psi) at its start (the sum
//! zero there) to (w~, Psi) at its end, and the test `the_give_back_every_kth_step_cannot_amplify`
//! computes that map's spectral radius for every mode of the zone, every factor s' in [0, 1)
//! and intervals 1 to 64 at beta 1: at most 1 (up to rounding), reached only where g = 1 and at
//! the uniform mode (k = 0, where the sweep does not relax psi and g = 0).

use crate::primitives::kernel::CubicSpline;
use crate::primitives::neighbors::PairSum;
use crate::sim::turbulence::rankine::{gain, Rankine};
use crate::{Real, Vec3};
use rayon::prelude::*;

/// Relaxation w of the Jacobi sweep (dimensionless). The sweep's factor 1 - w lambda_B / D must
/// stay at or above 0 for the analysis above; lambda_B / D is at most 1.36 at the default
/// support (tested for every support factor the scene accepts).
pub const RELAXATION: Real = 0.5;

/// The potential induction's parameters, fixed when the world is built.
#[derive(Clone, Copy, Debug)]
pub struct Potential {
    /// s = 1 / max_k g_P(k) (dimensionless).
    pub scale: Real,
    /// The full lattice sum of Brookshaw's weights, sum_y c(y) (1/m^2): the sweep's smallest
    /// diagonal, so that psi = 0 where neighbours are missing.
    pub diagonal: Real,
    /// eta^2 = 0.01 h^2 (m^2), the Laplacian's regularisation.
    pub eta2: Real,
    /// The physical kinematic viscosity nu (m^2/s) whose loss is kept back.
    pub physical_nu: Real,
}

impl Potential {
    /// For `kernel` on the seeding lattice of spacing `spacing` (m), keeping back the loss of
    /// `physical_nu` (m^2/s).
    pub fn new(kernel: &CubicSpline, spacing: f64, physical_nu: f64) -> Self {
        let h = kernel.support();
        Self {
            scale: (1.0 / gain::potential_peak(kernel, spacing)) as Real,
            diagonal: gain::potential_diagonal(kernel, spacing) as Real,
            eta2: 0.01 * h * h,
            physical_nu: physical_nu as Real,
        }
    }

    /// The pair sums of the fluid neighbours for pass 2 of the neighbour build, which visits
    /// every pair anyway ([`crate::primitives::neighbors::rebuild`]): `psi` is the potential of
    /// the last step, `refined` the refined vorticity of the last step (omega~^{n-1}, 1/s), and
    /// on a give-back step `curl_of` the potential whose curl the step adds (psi with `interval`
    /// 1, else the summed potentials of [`crate::sim::particles::Fluid::pending`]; `None`
    /// between give-backs). All in the order of the build's query points.
    pub fn fluid_pairs<'a>(
        &self,
        psi: &'a [Vec3],
        curl_of: Option<&'a [Vec3]>,
        refined: &'a [Vec3],
    ) -> FluidPairs<'a> {
        FluidPairs {
            psi,
            curl_of,
            refined,
            eta2: self.eta2,
        }
    }

    /// The pair sums of the boundary neighbours, for the boundary list's pass 2: `boundary_psi`
    /// holds Psi_b (kg), which `rho0` (kg/m^3) turns into volumes.
    pub fn boundary_pairs<'a>(&self, boundary_psi: &'a [Real], rho0: Real) -> BoundaryPairs<'a> {
        BoundaryPairs {
            boundary_psi,
            inv_rho0: 1.0 / rho0,
            eta2: self.eta2,
        }
    }

    /// One step of the induction from the pair sums of pass 2 ([`FluidSums`],
    /// [`BoundarySums`]), per particle and with no pass over the pairs of its own: psi advanced
    /// by one relaxed Jacobi sweep of -lap psi = dOmega, and on a `give_back` step
    /// v_i += s beta^2 curl(psi)_i with the psi this step started from (`summed` false:
    /// `interval` 1), or with the potentials of the steps since the last give-back summed in
    /// `pending` (`summed`: `interval` k > 1; each step adds the psi it ends with, a give-back
    /// starts the sum again), which by linearity adds what k steps of curl(psi) would have added.
    ///
    /// dOmega_i is measured from this step's vorticity `omega` (Eq. 6, 1/s) and the refined
    /// vorticity of the last step `omega_prev` ([`Rankine::dissipated_keeping`]), with the
    /// magnitude the physical viscosity removed from it kept back:
    /// nu dt max(0, -omega~^_i . lap(omega~)_i), the Laplacian of the last step's refined
    /// vorticity with the sweep's weights c_ij (the viscous change over a step is nu lap(omega)
    /// at its start). It is scaled by this step's `dt` (s), although it was lost over the step
    /// that just ended: where dt changes between steps (the adaptive step, a retake of the
    /// impact guard at half the step) the kept-back loss is off by their ratio. The fluid sums
    /// carry the particle's own volume m/rho_i (m^3), from the particle mass `mass` (kg) and the
    /// densities `rho` (kg/m^3): pass 2 sums before the densities are known, as Eq. (6)'s curl
    /// there does.
    #[allow(clippy::too_many_arguments)]
    pub fn induce(
        &self,
        beta: Real,
        dt: Real,
        give_back: bool,
        summed: bool,
        v: &mut [Vec3],
        psi: &mut [Vec3],
        pending: &mut [Vec3],
        omega: &[Vec3],
        omega_prev: &[Vec3],
        mass: Real,
        rho: &[Real],
        fluid: &[FluidSums],
        boundary: &[BoundarySums],
    ) {
        let gain = self.scale * beta * beta;
        let keep = self.physical_nu * dt;
        let n = v.len();
        debug_assert!(
            [
                psi.len(),
                pending.len(),
                omega.len(),
                omega_prev.len(),
                rho.len(),
                fluid.len(),
                boundary.len()
            ]
            .iter()
            .all(|&len| len == n),
            "the induction's fields and pair sums disagree in length"
        );
        v.par_iter_mut()
            .zip(psi.par_iter_mut().zip(pending.par_iter_mut()))
            .zip(omega.par_iter().zip(omega_prev))
            .zip(rho.par_iter().zip(fluid.par_iter().zip(boundary)))
            .with_min_len(1024)
            .for_each(|(((vi, (pi, qi)), (&wi, &prev)), (&rho, (f, b)))| {
                let vol = mass / rho;
                if give_back {
                    let source = if summed { *qi } else { *pi };
                    *vi += (f.curl * vol + source.cross(b.gradient)) * gain;
                }
                let lap = (f.lap - prev * f.diagonal) * vol;
                let before = prev.length();
                let kept = if keep == 0.0 || before == 0.0 {
                    0.0
                } else {
                    (-keep * prev.dot(lap) / before).max(0.0)
                };
                let d_omega = Rankine::dissipated_keeping(prev, wi, kept);
                let diagonal = (f.diagonal * vol + b.diagonal).max(self.diagonal);
                *pi += ((f.sum * vol + d_omega) / diagonal - *pi) * RELAXATION;
                if summed {
                    *qi = if give_back { *pi } else { *qi + *pi };
                }
            });
    }
}

/// What pass 2 sums over a particle's fluid neighbours for the induction, each without the
/// volume factor m/rho_i (pass 2 sums before the densities are known).
#[derive(Clone, Copy, Debug, Default)]
pub struct FluidSums {
    /// sum_j c'_ij psi_j (m^2/s / m^5), c'_ij = -2 x_ij . gradW_ij / (r^2 + eta^2) (1/m^5).
    pub sum: Vec3,
    /// sum_j c'_ij (1/m^5).
    pub diagonal: Real,
    /// sum_j (psi_i - psi_j) x gradW_ij (m^2/s / m^4), psi the potential whose curl the step
    /// adds; zero between give-backs.
    pub curl: Vec3,
    /// sum_j c'_ij omega~_j (1/s / m^5): with `diagonal`, the Laplacian's
    /// sum_j c'_ij (omega~_j - omega~_i).
    pub lap: Vec3,
}

/// [`FluidSums`]' pair terms ([`Potential::fluid_pairs`]).
pub struct FluidPairs<'a> {
    psi: &'a [Vec3],
    /// On a give-back step, the potential whose curl is taken.
    curl_of: Option<&'a [Vec3]>,
    refined: &'a [Vec3],
    eta2: Real,
}

impl PairSum for FluidPairs<'_> {
    type Sum = FluidSums;

    /// c'_ij comes with the pair ([`PairSum::laplacian_eta2`]): the pass computes the weights
    /// several pairs per vector, the same bits as [`CubicSpline::laplacian_weight`] with unit volume.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn add(
        &self,
        s: &mut FluidSums,
        i: usize,
        j: usize,
        _: Vec3,
        _: Real,
        _: Real,
        g: Vec3,
        c: Real,
    ) {
        s.sum += self.psi[j] * c;
        s.diagonal += c;
        if let Some(source) = self.curl_of {
            s.curl += (source[i] - source[j]).cross(g);
        }
        s.lap += self.refined[j] * c;
    }

    fn laplacian_eta2(&self) -> Option<Real> {
        Some(self.eta2)
    }
}

/// What pass 2 sums over a particle's boundary neighbours (psi = 0 there), with the boundary
/// volumes V_b = Psi_b / rho0.
#[derive(Clone, Copy, Debug, Default)]
pub struct BoundarySums {
    /// sum_b V_b c'_ib (1/m^2): the boundary's part of the sweep's diagonal.
    pub diagonal: Real,
    /// sum_b V_b gradW_ib (1/m): curl(psi)_i gains psi_i x this.
    pub gradient: Vec3,
}

/// [`BoundarySums`]' pair terms ([`Potential::boundary_pairs`]).
pub struct BoundaryPairs<'a> {
    boundary_psi: &'a [Real],
    inv_rho0: Real,
    eta2: Real,
}

impl PairSum for BoundaryPairs<'_> {
    type Sum = BoundarySums;

    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn add(
        &self,
        s: &mut BoundarySums,
        _: usize,
        b: usize,
        _: Vec3,
        r2: Real,
        f: Real,
        g: Vec3,
        _: Real,
    ) {
        let vb = self.boundary_psi[b] * self.inv_rho0;
        s.diagonal += CubicSpline::laplacian_weight(vb, r2, f, self.eta2);
        s.gradient += g * vb;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The spectral radius of the lattice mode's map over one window of `interval` steps
    /// (module docs, "Every k-th step"): the refined vorticity w~ and the normalised potential
    /// Psi at the window's start, the summed potentials zero there. Each step keeps `s` of w~,
    /// measures the loss (1 - s) w~, adds the potential it starts from to the sum and relaxes
    /// Psi towards the loss with the factor `rho`; the last step adds `g` times the sum to w~.
    fn window_radius(s: f64, rho: f64, g: f64, interval: u32) -> f64 {
        let column = |w0: f64, p0: f64| {
            let (mut w, mut psi, mut sum) = (w0, p0, 0.0);
            for step in 1..=interval {
                let loss = (1.0 - s) * w;
                sum += psi;
                psi = rho * psi + (1.0 - rho) * loss;
                w = s * w + if step == interval { g * sum } else { 0.0 };
            }
            (w, psi)
        };
        let ((a, c), (b, d)) = (column(1.0, 0.0), column(0.0, 1.0));
        let (trace, det) = (a + d, a * d - b * c);
        let disc = trace * trace - 4.0 * det;
        if disc >= 0.0 {
            let root = disc.sqrt();
            (0.5 * (trace + root))
                .abs()
                .max((0.5 * (trace - root)).abs())
        } else {
            det.sqrt()
        }
    }

    /// The give-back every k-th step cannot amplify: for every lattice mode of the zone at the
    /// default support and at beta 1 (the largest gain, g = g_P / max g_P <= 1), every factor
    /// s in [0, 1) the mode may keep per step, and intervals from 1 to the scene's largest, the
    /// window's map has spectral radius at most 1. At interval 1 this is the analysis above.
    #[test]
    fn the_give_back_every_kth_step_cannot_amplify() {
        let kernel = CubicSpline::new(0.04);
        let spacing = 0.01;
        let peak = gain::potential_peak(&kernel, spacing);
        let modes = gain::potential_modes(&kernel, spacing);
        assert!(modes.len() > 1000, "{} modes", modes.len());
        let mut largest = 0.0f64;
        for interval in [1, 2, 3, 4, 7, 16, 64] {
            for &(g_p, ratio) in &modes {
                let (g, rho) = (g_p / peak, 1.0 - RELAXATION as f64 * ratio);
                assert!((0.0..=1.0 + 1e-12).contains(&g) && (0.0..=1.0).contains(&rho));
                for k in 0..50 {
                    let s = k as f64 / 50.0;
                    largest = largest.max(window_radius(s, rho, g, interval));
                }
            }
        }
        assert!(largest <= 1.0 + 1e-9, "spectral radius {largest}");
    }

    /// Two coincident particles (r = 0, where the kernel's gradient factor is not finite) add
    /// nothing to the sweep's weights; any other pair gets its weight.
    #[test]
    fn coincident_particles_add_no_weight() {
        let kernel = CubicSpline::new(0.04);
        let (mut r, mut w, mut f) = ([0.0; 2], [0.0; 2], [0.0; 2]);
        kernel.w_and_grad_factors(&[0.0, 1.0e-4], &mut r, &mut w, &mut f);
        let eta2 = 0.01 * 0.04 * 0.04;
        assert_eq!(CubicSpline::laplacian_weight(1.0, 0.0, f[0], eta2), 0.0);
        assert_eq!(
            CubicSpline::laplacian_weight(1.0, 0.0, Real::NAN, eta2),
            0.0
        );
        let c = CubicSpline::laplacian_weight(1.0, 1.0e-4, f[1], eta2);
        assert!(c.is_finite() && c > 0.0, "c' = {c}");
    }
}
