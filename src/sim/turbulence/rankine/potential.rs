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
//!   c_ij = -2 (m/rho_j) x_ij . gradW_ij / (r^2 + 0.01 h^2) >= 0 (1/m^2), over fluid and boundary
//!   neighbours; psi = 0 on boundary particles, and the diagonal sum_j c_ij is raised to the full
//!   lattice sum where neighbours are missing, so psi = 0 also holds at the free surface (a
//!   zero-flux free surface let the river lose a fifth of its energy; docs/study.md).
//! - curl is Eq. (6)'s, curl(psi)_i = sum_j (m/rho_j) (psi_i - psi_j) x gradW_ij, boundary
//!   neighbours with psi = 0.
//! - psi is a per-particle state ([`crate::sim::particles::Fluid::psi`]). Each step does one
//!   relaxed Jacobi sweep, warm-started from the last step's psi, in the same pass that takes the
//!   curl of the psi it starts from: psi lags dOmega by one step, which the analysis below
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

use crate::primitives::kernel::CubicSpline;
use crate::sim::solids::boundary::BoundaryModel;
use crate::sim::turbulence::rankine::{gain, Rankine};
use crate::sim::Neighborhood;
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

    /// One step of the induction, in one pass over the pairs: v_i += s beta^2 curl(psi)_i with
    /// the psi of the last step, and psi advanced by one relaxed Jacobi sweep of
    /// -lap psi = dOmega. dOmega_i is measured from this step's vorticity `omega` (Eq. 6, 1/s)
    /// and the refined vorticity of the last step `omega_prev` ([`Rankine::dissipated_keeping`]),
    /// with the magnitude the physical viscosity removed in a step of `dt` s kept back:
    /// nu dt max(0, -omega^_i . lap(omega)_i), the Laplacian of the same weights c_ij over the
    /// fluid neighbours. `volume` holds m/rho per fluid particle (m^3), `rho0` the rest density
    /// (kg/m^3) that turns the boundary's Psi_b into volumes.
    #[allow(clippy::too_many_arguments)]
    pub fn induce(
        &self,
        beta: Real,
        dt: Real,
        x: &[Vec3],
        v: &mut [Vec3],
        psi: &mut [Vec3],
        omega: &[Vec3],
        omega_prev: &[Vec3],
        volume: &[Real],
        nb: &Neighborhood,
        bnd: &BoundaryModel,
        rho0: Real,
    ) {
        let gain = self.scale * beta * beta;
        let keep = self.physical_nu * dt;
        let old: &[Vec3] = psi;
        let out: Vec<(Vec3, Vec3)> = (0..old.len())
            .into_par_iter()
            .with_min_len(256)
            .map(|i| {
                let (xi, pi, wi) = (x[i], old[i], omega[i]);
                let (mut sum, mut diagonal, mut curl) = (Vec3::ZERO, 0.0, Vec3::ZERO);
                let mut lap = Vec3::ZERO;
                for (j, g) in nb.fluid.pairs_of(i) {
                    let xij = xi - x[j];
                    let c = -2.0 * volume[j] * xij.dot(g) / (xij.length_squared() + self.eta2);
                    sum += old[j] * c;
                    diagonal += c;
                    curl += (pi - old[j]).cross(g) * volume[j];
                    lap += (wi - omega[j]) * -c;
                }
                for (b, g) in nb.boundary.pairs_of(i) {
                    let xib = xi - bnd.x[b];
                    let vb = bnd.psi[b] / rho0;
                    diagonal += -2.0 * vb * xib.dot(g) / (xib.length_squared() + self.eta2);
                    curl += pi.cross(g) * vb;
                }
                let now = wi.length();
                let kept = if keep == 0.0 || now == 0.0 {
                    0.0
                } else {
                    (-keep * wi.dot(lap) / now).max(0.0)
                };
                let d_omega = Rankine::dissipated_keeping(omega_prev[i], wi, kept);
                let diagonal = diagonal.max(self.diagonal);
                let next = pi + ((sum + d_omega) / diagonal - pi) * RELAXATION;
                (curl * gain, next)
            })
            .collect();
        v.par_iter_mut()
            .zip(psi.par_iter_mut())
            .zip(out.into_par_iter())
            .for_each(|((vi, p), (dv, next))| {
                *vi += dv;
                *p = next;
            });
    }
}
