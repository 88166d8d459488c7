//! Rankine vortex turbulence refinement (Wang, Liu, Ban, Xu, Zhou, Kosinka, The Visual Computer
//! 2020), Algorithm 1 lines 1-6.
//!
//! Each fluid particle j is the core of a Rankine vortex whose strength is the vorticity the flow
//! lost during the last step. Its induced velocity at a neighbour i (Eqs. 9, 13-15) is
//!
//!   dv_{j->i} = 1/2 dOmega_j x x_ij                  for r = |x_ij| <= r_c   (rigid core)
//!   dv_{j->i} = r_c^2 / (2 r) dOmega_j x e_ij         for r > r_c             (Eq. 15)
//!
//! i.e. dv_i = sum_j 1/2 min(1, r_c^2/r^2) dOmega_j x x_ij, with e_ij = x_ij / r the **radial**
//! unit vector from the vortex centre x_j to x_i (the velocity direction e' of Eq. 12 is then
//! perpendicular to both e_ij and dOmega_j as the paper requires), and the core radius
//!
//!   r_c = beta sqrt(4 alpha nu dt)                               (Eq. 11)
//!
//! The vorticity change fed back (Alg. 1 line 3) is by default the **dissipated** part: the
//! magnitude the last step lost, along the current vorticity,
//! dOmega = max(0, |omega^{n-1}| - |omega^n|) omega^n/|omega^n| (Fig. 8: "we refine the dissipated
//! vorticity field"; Sect. 4.1: the feedback is "negative wrt. the dissipated angular velocity",
//! i.e. it restores it). It never feeds back vorticity the flow gained, so the refinement cannot
//! amplify itself: the full-vector restoring form omega^{n-1} - omega^n (`"restoring"`) over-corrects
//! high-frequency modes step after step and blew up the reference dam break at t = 0.2 s
//! (BENCHMARKS.md); Eq. (7) as printed (`"literal"`) is available too. Only fluid particles carry
//! vorticity (Sect. 4.3). A uniform dOmega over a symmetric neighbourhood and a rigid rotation (dOmega = 0)
//! both add nothing; beta = 0 gives r_c = 0 and leaves the velocity bit for bit unchanged.

use crate::scene::{Turbulence, VorticityChange};
use crate::sim::Neighborhood;
use crate::{Real, Vec3};
use rayon::prelude::*;

/// The refinement's parameters.
#[derive(Clone, Copy, Debug)]
pub struct Rankine {
    /// Viscous-core control beta (0..1).
    pub beta: Real,
    /// Oseen parameter alpha.
    pub alpha: Real,
    /// Kinematic viscosity of the core nu (m^2/s).
    pub nu: Real,
    /// Which vorticity change is fed back.
    pub change: VorticityChange,
}

impl Rankine {
    /// From the scene's `[turbulence]` table.
    pub fn from_scene(t: &Turbulence) -> Self {
        Self {
            beta: t.beta as Real,
            alpha: t.alpha as Real,
            nu: t.nu as Real,
            change: t.vorticity_change,
        }
    }

    /// Viscous core radius r_c = beta sqrt(4 alpha nu dt) (m), Eq. (11).
    pub fn core_radius(&self, dt: Real) -> Real {
        self.beta * (4.0 * self.alpha * self.nu * dt).sqrt()
    }

    /// dOmega_i from the vorticity of the previous step and of this one (1/s), Alg. 1 line 3.
    #[inline]
    pub fn delta(&self, omega_prev: Vec3, omega: Vec3) -> Vec3 {
        match self.change {
            VorticityChange::Dissipated => {
                let (before, now) = (omega_prev.length(), omega.length());
                if before > now && now > 0.0 {
                    omega * ((before - now) / now)
                } else {
                    Vec3::ZERO
                }
            }
            VorticityChange::Restoring => omega_prev - omega,
            VorticityChange::Literal => omega - omega_prev,
        }
    }

    /// Algorithm 1, lines 3-6: v += dv with dv from the vorticity change between `omega_prev` and
    /// `omega`; afterwards `omega_prev` holds `omega` for the next step. Without a previous
    /// vorticity (the first step) no correction is applied.
    pub fn refine(
        &self,
        x: &[Vec3],
        v: &mut [Vec3],
        omega: &[Vec3],
        omega_prev: &mut [Vec3],
        has_prev: bool,
        nb: &Neighborhood,
        dt: Real,
    ) {
        if has_prev {
            let d_omega: Vec<Vec3> = omega_prev
                .par_iter()
                .zip(omega)
                .map(|(&p, &w)| self.delta(p, w))
                .collect();
            let rc2 = self.core_radius(dt).powi(2);
            v.par_iter_mut()
                .enumerate()
                .with_min_len(256)
                .for_each(|(i, vi)| {
                    *vi += velocity_correction(i, x, &d_omega, nb, rc2);
                });
        }
        omega_prev.copy_from_slice(omega);
    }
}

/// dv_i = sum_j 1/2 min(1, r_c^2 / r^2) dOmega_j x x_ij (m/s): the velocity induced at fluid
/// particle `i` by the Rankine vortices of its fluid neighbours, for core radius squared `rc2`.
#[inline]
pub fn velocity_correction(
    i: usize,
    x: &[Vec3],
    d_omega: &[Vec3],
    nb: &Neighborhood,
    rc2: Real,
) -> Vec3 {
    let mut dv = Vec3::ZERO;
    for &j in nb.fluid.of(i) {
        let j = j as usize;
        let xij = x[i] - x[j];
        let r2 = xij.length_squared();
        let f = if r2 <= rc2 { 0.5 } else { 0.5 * rc2 / r2 };
        dv += d_omega[j].cross(xij) * f;
    }
    dv
}
