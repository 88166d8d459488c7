//! Rankine vortex turbulence refinement (Wang, Liu, Ban, Xu, Zhou, Kosinka, The Visual Computer
//! 2020), Algorithm 1 lines 1-6.
//!
//! Each fluid particle j is the core of a Rankine vortex whose strength is the vorticity change
//! dOmega_j of the last step. Its induced velocity at a neighbour i (Eqs. 9, 13-15) is
//!
//!   dv_{j->i} = 1/2 dOmega_j x x_ij                  for r = |x_ij| <= r_c   (rigid core)
//!   dv_{j->i} = r_c^2 / (2 r) dOmega_j x e_ij         for r > r_c             (Eq. 15)
//!
//! i.e. dv_i = sum_j 1/2 min(1, r_c^2/r^2) dOmega_j x x_ij, with e_ij = x_ij / r the **radial**
//! unit vector from the vortex centre x_j to x_i (the velocity direction e' of Eq. 12 is then
//! perpendicular to both e_ij and dOmega_j, as the paper requires), gathered over fluid
//! neighbours only (boundary particles carry no vorticity, Sect. 4.3), and the core radius
//!
//!   r_c = beta sqrt(4 alpha nu dt)                               (Eq. 11)
//!
//! **Which vorticity change** (Alg. 1 line 3, `vorticity_change`): by default the restoring
//! difference dOmega = omega^{n-1} - omega^n, which gives back what the step dissipated (Sect. 4.1:
//! the feedback is "negative wrt. the dissipated angular velocity"); `"dissipated"` keeps only the
//! magnitude lost, along omega^n; `"literal"` is Eq. (7) as printed.
//!
//! **Energy budget** (`energy_budget`, on by default). The paper's principle is a conversion: the
//! angular kinetic energy the particles lost becomes linear kinetic energy of their neighbours,
//! "without introducing external sources" (Sects. 1, 4.3). With Omega = omega/2 on a particle of
//! the simulation's spacing d = 2r (moment of inertia I = m d^2 / 6), the step lost
//!
//!   B = sum_i 1/2 I (|Omega_i^{n-1}|^2 - |Omega_i^n|^2)               (J)
//!
//! and the correction is scaled by the largest s in [0, 1] with
//! dE(s) = sum_i m (s v_i . dv_i + s^2 |dv_i|^2 / 2) <= max(B, 0). So linear plus rotational kinetic
//! energy never grows through the refinement. Without the budget, the literal Algorithm 1 is
//! unstable in our measurements: the restoring difference over-corrects high-frequency modes and
//! blew up the reference dam break at t = 0.2 s, and the dissipated-magnitude form rectifies SPH
//! noise and pumped a closed sloshing tank from rest to 27 % of its peak energy (BENCHMARKS.md).
//!
//! A uniform dOmega over a symmetric neighbourhood and a rigid rotation (dOmega = 0) both add
//! nothing; beta = 0 gives r_c = 0 and leaves the velocity bit for bit unchanged.

use crate::scene::{Turbulence, VorticityChange};
use crate::sim::reduce;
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
    /// Limit the added energy to the rotational energy lost.
    pub energy_budget: bool,
}

/// What one refinement did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RefineReport {
    /// Rotational kinetic energy the step lost, B (J).
    pub budget: f64,
    /// Kinetic energy the correction added (J).
    pub added: f64,
    /// Scale applied to the correction (1 = none).
    pub scale: f64,
}

impl Rankine {
    /// From the scene's `[turbulence]` table.
    pub fn from_scene(t: &Turbulence) -> Self {
        Self {
            beta: t.beta as Real,
            alpha: t.alpha as Real,
            nu: t.nu as Real,
            change: t.vorticity_change,
            energy_budget: t.energy_budget,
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
            VorticityChange::Restoring => omega_prev - omega,
            VorticityChange::Literal => omega - omega_prev,
            VorticityChange::Dissipated => {
                let (before, now) = (omega_prev.length(), omega.length());
                if before > now && now > 0.0 {
                    omega * ((before - now) / now)
                } else {
                    Vec3::ZERO
                }
            }
        }
    }

    /// Algorithm 1, lines 3-6: v += s dv with dv from the vorticity change between `omega_prev`
    /// and `omega` and s from the energy budget; afterwards `omega_prev` holds `omega`. Without a
    /// previous vorticity (the first step) nothing is added. `mass` (kg) and `spacing` (m) give the
    /// particles' moment of inertia m spacing^2 / 6.
    #[allow(clippy::too_many_arguments)]
    pub fn refine(
        &self,
        x: &[Vec3],
        v: &mut [Vec3],
        omega: &[Vec3],
        omega_prev: &mut [Vec3],
        has_prev: bool,
        nb: &Neighborhood,
        dt: Real,
        mass: Real,
        spacing: Real,
    ) -> RefineReport {
        let mut report = RefineReport::default();
        if has_prev {
            let d_omega: Vec<Vec3> = omega_prev
                .par_iter()
                .zip(omega)
                .map(|(&p, &w)| self.delta(p, w))
                .collect();
            let rc2 = self.core_radius(dt).powi(2);
            let dv: Vec<Vec3> = (0..x.len())
                .into_par_iter()
                .with_min_len(256)
                .map(|i| velocity_correction(i, x, &d_omega, nb, rc2))
                .collect();
            let m = mass as f64;
            let a = m * reduce::sum(v.len(), |i| v[i].dot(dv[i]) as f64);
            let c = 0.5 * m * reduce::sum(v.len(), |i| dv[i].length_squared() as f64);
            report.scale = 1.0;
            if self.energy_budget {
                // 1/2 I |Omega|^2 with Omega = omega / 2 and I = m d^2 / 6.
                let inertia = m * (spacing as f64).powi(2) / 6.0;
                report.budget = 0.125
                    * inertia
                    * reduce::sum(omega.len(), |i| {
                        (omega_prev[i].length_squared() - omega[i].length_squared()) as f64
                    });
                report.scale = energy_scale(a, c, report.budget.max(0.0));
            }
            let s = report.scale as Real;
            report.added = a * report.scale + c * report.scale * report.scale;
            v.par_iter_mut().zip(&dv).for_each(|(vi, &d)| *vi += d * s);
        }
        omega_prev.copy_from_slice(omega);
        report
    }
}

/// The largest s in [0, 1] with a s + c s^2 <= budget (c >= 0, budget >= 0): the energy the
/// correction s dv adds stays within the budget.
fn energy_scale(a: f64, c: f64, budget: f64) -> f64 {
    if a + c <= budget {
        return 1.0;
    }
    if c <= 0.0 {
        return if a > 0.0 { (budget / a).min(1.0) } else { 1.0 };
    }
    let s = (-a + (a * a + 4.0 * c * budget).sqrt()) / (2.0 * c);
    s.clamp(0.0, 1.0)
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

#[cfg(test)]
mod tests {
    use super::energy_scale;

    #[test]
    fn energy_scale_respects_the_budget() {
        assert_eq!(energy_scale(1.0, 1.0, 5.0), 1.0);
        let s = energy_scale(1.0, 1.0, 0.5);
        assert!((s + s * s - 0.5).abs() < 1e-12 && s > 0.0 && s < 1.0);
        assert_eq!(energy_scale(1.0, 1.0, 0.0), 0.0);
        // A correction that removes energy is always accepted.
        assert_eq!(energy_scale(-3.0, 1.0, 0.0), 1.0);
    }
}
