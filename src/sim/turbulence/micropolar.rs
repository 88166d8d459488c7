//! Micropolar SPH (Bender, Koschier, Kugelstadt, Weiler, "Turbulent micropolar SPH fluids with
//! foam", IEEE TVCG 2018; SCA 2017): every particle carries its own angular velocity w (rad/s),
//! a state of its own beside the vorticity omega = curl v of the flow. The two exchange momentum
//! through the transfer coefficient nu_t:
//!
//!   a_i     += nu_t (1/rho_i) sum_j m_j (w_i - w_j) x gradW_ij                  (linear, m/s^2)
//!   alpha_i  = (1/Theta) [ nu_t (1/rho_i) sum_j m_j (v_i - v_j) x gradW_ij - 2 nu_t w_i ]
//!              - (zeta / (Theta dt)) sum_j (m_j/rho_j) (w_i - w_j) W_ij          (rad/s^2)
//!   w_i     += dt alpha_i
//!
//! Boundary particles enter the sums with mass Psi_b = rho0 V_b (Akinci 2012), velocity v_b and
//! zero angular velocity, and are left out of the zeta smoothing, as in SPlisHSPlasH's
//! `MicropolarModel_Bender2017`. The fixed point of the spin equation is w = omega / 2, the
//! fluid's own angular velocity; nu_t > 0 then drives the flow with the curl of the spin field.
//! Unlike the Rankine refinement, nothing bounds the energy this exchange adds.

use crate::sim::solids::boundary::BoundaryModel;
use crate::sim::Neighborhood;
use crate::{Real, Vec3};
use rayon::prelude::*;

/// Micropolar parameters (scene `[turbulence]`, `model = "micropolar"`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Micropolar {
    /// Transfer coefficient nu_t (m^2/s).
    pub nu_t: Real,
    /// Inverse micro-inertia 1/Theta (1/m^2).
    pub inverse_inertia: Real,
    /// Angular viscosity zeta (m^2): zeta/Theta is the fraction of the spin difference to the
    /// neighbours that is smoothed away per step.
    pub zeta: Real,
}

impl Micropolar {
    /// Adds the micropolar linear acceleration to `acc` (m/s^2) and advances the angular
    /// velocities `spin` (rad/s) by `dt` (s), both from the state at the start of the step. The
    /// fluid list must carry the kernel values W_ij of the zeta smoothing
    /// ([`crate::primitives::neighbors::NeighborList::w`]).
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &self,
        mass: Real,
        v: &[Vec3],
        rho: &[Real],
        nb: &Neighborhood,
        bnd: &BoundaryModel,
        spin: &mut [Vec3],
        acc: &mut [Vec3],
        dt: Real,
    ) {
        assert_eq!(
            nb.fluid.w.len(),
            nb.fluid.pairs(),
            "micropolar SPH needs the fluid list built with kernel values (neighbors::rebuild with kernel_values)"
        );
        let (nu_t, inv_theta, zeta) = (self.nu_t, self.inverse_inertia, self.zeta);
        let old: &[Vec3] = spin;
        // The neighbours' volumes m/rho_j (m^3), one division per particle instead of per pair
        // (the same quotient, so the same bits).
        let volume: Vec<Real> = rho.par_iter().map(|&r| mass / r).collect();
        let next: Vec<Vec3> = acc
            .par_iter_mut()
            .enumerate()
            .with_min_len(256)
            .map(|(i, a)| {
                let w_i = old[i];
                let mut spin_curl = Vec3::ZERO;
                let mut curl = Vec3::ZERO;
                let mut smooth = Vec3::ZERO;
                let vi = v[i];
                let values = &nb.fluid.w[nb.fluid.range(i)];
                for ((j, g), &w_ij) in nb.fluid.pairs_of(i).zip(values) {
                    let dw = w_i - old[j];
                    spin_curl += dw.cross(g) * mass;
                    curl += (vi - v[j]).cross(g) * mass;
                    smooth += dw * (volume[j] * w_ij);
                }
                for (b, g) in nb.boundary.pairs_of(i) {
                    spin_curl += w_i.cross(g) * bnd.psi[b];
                    curl += (vi - bnd.v[b]).cross(g) * bnd.psi[b];
                }
                let inv_rho = 1.0 / rho[i];
                *a += spin_curl * (nu_t * inv_rho);
                let alpha = (curl * (nu_t * inv_rho) - w_i * (2.0 * nu_t)) * inv_theta
                    - smooth * (zeta * inv_theta / dt);
                w_i + alpha * dt
            })
            .collect();
        spin.copy_from_slice(&next);
    }
}
